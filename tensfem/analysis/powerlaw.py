"""Power-law fits F = c εⁿ on strain windows (paper eq. 4).

The paper used Mathematica's FindFit, i.e. nonlinear least squares on F in linear space; that is the default
here. ``method="loglog"`` is the linear regression of log F on log ε, which weights small forces much more and
gives noticeably different numbers (docs/physics.md §2); it is offered and labelled, never silently substituted.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ValidationError

__all__ = ["PowerLawFit", "fit_power_law", "fit_windows"]


@dataclass(frozen=True)
class PowerLawFit:
    """Result of one window's fit, with the sampling it used."""

    eps_lo: float
    eps_hi: float
    c: float
    n: float
    method: str
    n_samples: int
    rms_residual: float  # in units of F
    max_rel_residual: float  # max |F − c εⁿ| / max |F| in the window

    def as_dict(self) -> dict[str, float | int | str]:
        return asdict(self)


def fit_power_law(x: ArrayLike, y: ArrayLike, lo: float, hi: float,
                  method: Literal["linear", "loglog"] = "linear") -> PowerLawFit:
    """Fit y = c xⁿ to the samples with lo ≤ x ≤ hi.

    Parameters
    ----------
    x, y : samples (e.g. strain and force [N])
    lo, hi : window bounds, inclusive (with a 1e-9 tolerance for accumulated step round-off)
    method : "linear" (least squares on y, like FindFit) or "loglog" (regression of log y on log x)
    """
    X = np.asarray(x, dtype=np.float64)
    Y = np.asarray(y, dtype=np.float64)
    if X.shape != Y.shape or X.ndim != 1:
        raise ValidationError("fit.x", f"x and y must be 1D of equal length, got {X.shape} and {Y.shape}")
    if not hi > lo:
        raise ValidationError("fit.windows", f"window [{lo}, {hi}] is empty")
    tol = 1e-9 * max(abs(hi), 1.0)
    m = (X >= lo - tol) & (X <= hi + tol) & np.isfinite(X) & np.isfinite(Y)
    pos = m & (X > 0) & (Y > 0)
    if pos.sum() < 3:
        raise ValidationError("fit.windows", f"window [{lo}, {hi}] holds {int(pos.sum())} usable samples; need ≥ 3")
    n0, logc0 = np.polyfit(np.log(X[pos]), np.log(Y[pos]), 1)
    if method == "loglog":
        c, n = math.exp(logc0), float(n0)
        used = pos
    elif method == "linear":
        used = m & (X >= 0)
        c, n = _least_squares(X[used], Y[used], float(n0))
    else:
        raise ValidationError("fit.method", f"unknown method {method!r}; use 'linear' or 'loglog'")
    r = Y[used] - c * np.power(X[used], n)
    return PowerLawFit(float(lo), float(hi), c, n, method, int(used.sum()), float(np.sqrt(np.mean(r * r))),
                       float(np.abs(r).max() / max(np.abs(Y[used]).max(), 1e-300)))


def _least_squares(x: np.ndarray, y: np.ndarray, n0: float, max_iter: int = 60) -> tuple[float, float]:
    """min over (c, n) of Σ (y − c xⁿ)², by variable projection (Golub & Pereyra): for a given n the best c is
    c(n) = (y·p)/(p·p) with p = xⁿ, so only n is searched, by Newton's method on φ(n) = log((y·p)² / (p·p)), whose
    maximum is the least-squares n. A Newton step that does not raise φ is halved; where φ is not concave the step
    is a gradient step. Samples at x = 0 contribute p = 0 (n > 0). Needs no scipy.optimize import (a fifth of
    ``tensfem prism --no-plots`` as a process); tests/test_powerlaw.py checks it against scipy's ``curve_fit``."""
    lx = np.log(np.where(x > 0, x, 1.0))
    l2 = lx * lx

    def phi(n: float) -> tuple[float, float, float, np.ndarray]:
        p = np.where(x > 0, np.exp(n * lx), 0.0)
        a, b = float(y @ p), float(p @ p)
        if not (a > 0 and b > 0):
            return -math.inf, 0.0, 0.0, p
        yp, pp = y * p, p * p
        a1, b1 = float(yp @ lx), 2.0 * float(pp @ lx)
        a2, b2 = float(yp @ l2), 4.0 * float(pp @ l2)
        d1 = 2.0 * a1 / a - b1 / b
        d2 = 2.0 * (a2 / a - (a1 / a) ** 2) - (b2 / b - (b1 / b) ** 2)
        return 2.0 * math.log(a) - math.log(b), d1, d2, p

    n = n0
    f, d1, d2, p = phi(n)
    if not math.isfinite(f):
        raise ValidationError("fit.windows", "the samples give no positive least-squares amplitude c")
    for _ in range(max_iter):
        step = -d1 / d2 if d2 < 0 else d1 * 0.1 / max(abs(d1), 1.0)
        for _ in range(60):
            f_new, d1_new, d2_new, p_new = phi(n + step)
            if f_new >= f:
                break
            step *= 0.5
        else:
            break
        n, f, d1, d2, p = n + step, f_new, d1_new, d2_new, p_new
        if abs(step) <= 1e-14 * (1.0 + abs(n)):
            break
    return float(y @ p) / float(p @ p), n


def fit_windows(x: ArrayLike, y: ArrayLike, edges: Sequence[float],
                method: Literal["linear", "loglog"] = "linear") -> list[PowerLawFit]:
    """Fits on consecutive windows [edges[i], edges[i+1]]."""
    e = [float(v) for v in edges]
    if len(e) < 2 or any(b <= a for a, b in itertools.pairwise(e)):
        raise ValidationError("fit.windows", f"need ≥ 2 increasing edges, got {list(edges)}")
    return [fit_power_law(x, y, a, b, method) for a, b in itertools.pairwise(e)]
