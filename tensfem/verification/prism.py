"""An independent reference for the t-prism compressed along its axis (the seed paper's Sect. 2.1 curve).

Nothing of tensfem's assembly or solvers is used. Compressed by its top nodes, with its base free to expand
radially, the regular 3-prism stays a regular prism: three unknowns for a given height h, the base and top radii
r_b, r_t and the twist α between the rings. Its energy is Σ 3 · ½ (EA/l̄)(l − l̄)² over the four kinds of
members (bars, cross cables, bottom and top ring cables; a cable carries no compression), with

    l_bar² = r_b² + r_t² − 2 r_b r_t cos α + h²,   l_cross² = r_b² + r_t² − 2 r_b r_t cos(α − 2π/3) + h²,
    l_ring = √3 r,

and the equilibrium ∂E/∂(r_b, r_t, α) = 0 is solved by scipy's fsolve, continued in h from the prism as built.
The compressive force is F = −∂E/∂h.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping

import numpy as np
from scipy.optimize import fsolve

__all__ = ["PrismMembers", "compressed"]

KINDS = ("bars", "cross", "bottom", "top")

PrismMembers = Mapping[str, tuple[float, float]]  # kind → (EA [N], rest length [m])


def _lengths(q: np.ndarray, h: float) -> dict[str, float]:
    rb, rt, a = (float(v) for v in q)
    return {"bars": math.sqrt(rb * rb + rt * rt - 2 * rb * rt * math.cos(a) + h * h),
            "cross": math.sqrt(rb * rb + rt * rt - 2 * rb * rt * math.cos(a - 2 * math.pi / 3) + h * h),
            "bottom": math.sqrt(3) * rb, "top": math.sqrt(3) * rt}


def _gradient(q: np.ndarray, h: float, members: PrismMembers) -> tuple[np.ndarray, float]:
    """∂E/∂(r_b, r_t, α) and ∂E/∂h."""
    rb, rt, a = (float(v) for v in q)
    out = np.zeros(3)
    dh = 0.0
    for kind, length in _lengths(q, h).items():
        ea, rest = members[kind]
        t = ea * (length - rest) / rest
        t = 3 * (t if kind == "bars" or t > 0 else 0.0)
        if kind in ("bars", "cross"):
            ph = a if kind == "bars" else a - 2 * math.pi / 3
            out += t * np.array([rb - rt * math.cos(ph), rt - rb * math.cos(ph), rb * rt * math.sin(ph)]) / length
            dh += t * h / length
        else:
            out[0 if kind == "bottom" else 1] += t * math.sqrt(3)
    return out, dh


def compressed(members: PrismMembers, radius: float, height: float, twist: float, strains: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compressive force [N], twist [rad] and base radius [m] at each strain ε = (h0 − h)/h0 of
    ``strains`` (increasing, from above 0), continued from the prism of ``radius``, ``height`` and ``twist``."""
    q = np.array([radius, radius, twist])
    scale = np.array([1.0 / radius, 1.0 / radius, 1.0])  # the equations in comparable units
    force, alpha, base = [], [], []
    for eps in strains:
        h = height * (1.0 - float(eps))
        with warnings.catch_warnings():  # fsolve says when it cannot improve on the last bits
            warnings.simplefilter("ignore", RuntimeWarning)
            q = fsolve(lambda qq, h=h: _gradient(qq, h, members)[0] / scale / height, q, xtol=1e-14)
        force.append(-_gradient(q, h, members)[1])
        alpha.append(float(q[2]))
        base.append(float(q[0]))
    return np.array(force), np.array(alpha), np.array(base)
