"""Regular minimal n-prism (t-prism for n = 3), docs/physics.md §2.

Bottom nodes 0..n−1 at z = 0 on a circle of radius r, top nodes n..2n−1 at z = h rotated by the twist α.
Bars join bottom i to top i; cross cables join bottom i to top i−1 (the shorter diagonal for α > 120° when
n = 3); base cables form the two n-gons. Defaults: the paper's small-scale prism with r = 5.0 mm (the radius
that reproduces the published fits, docs/physics.md §2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from ..selfstress import analyze_equilibrium, prestressed
from ..structure import MemberKind, Structure

__all__ = ["SPECTRA", "TI6AL4V", "Prism", "prism", "self_stressed_twist"]

TI6AL4V = {"E": 120e9, "rho": 4420.0}  # Pa, kg/m³ (docs/physics.md §1)
SPECTRA = {"E": 5.48e9, "rho": 980.0}


@dataclass(frozen=True)
class Prism:
    """A prism and its member/node groups."""

    structure: Structure
    n: int
    radius: float
    height: float
    twist_deg: float
    bottom: NDArray[np.int64]
    top: NDArray[np.int64]
    bars: NDArray[np.int64]
    cross_cables: NDArray[np.int64]
    bottom_cables: NDArray[np.int64]
    top_cables: NDArray[np.int64]
    mass: float  # total member mass [kg]


def prism(n: int = 3, radius: float = 5.0e-3, height: float = 5.41e-3, twist_deg: float | None = None,
          bar_diameter: float = 0.8e-3, cable_diameter: float = 0.28e-3,
          bar_E: float = TI6AL4V["E"], bar_rho: float = TI6AL4V["rho"],
          cable_E: float = SPECTRA["E"], cable_rho: float = SPECTRA["rho"],
          prestrain: float = 0.0, supports: str = "base") -> Prism:
    """Build a regular minimal n-prism.

    Parameters
    ----------
    n : number of bars (3 for the t-prism)
    radius : base circumradius r [m]
    height : initial height h0 [m]
    twist_deg : twist of the top polygon relative to the bottom [deg]; default (None) 90° + 180°/n, the twist that
        holds a self-stress (150° for the t-prism)
    bar_diameter, cable_diameter : [m]
    bar_E, cable_E : Young's moduli [Pa]; bar_rho, cable_rho: densities [kg/m³]
    prestrain : the largest cable prestrain (l − l̄)/l̄ of the prism's feasible self-stress
        (:func:`tensfem.selfstress.prestressed`: bars compressed, cables tensioned, so the prism starts in exact
        equilibrium); 0 is the paper's zero self-stress. Only a self-stressed twist (90° + 180°/n) admits one.
    supports : "base" (the bottom nodes held in z, the planar rigid motions removed, as below) or "none" (a free
        body: a lander dropped on a ground, a robot)

    Notes
    -----
    Named sets: nodes ``bottom``, ``top``; members ``cross_cables``, ``bottom_cables``, ``top_cables``,
    ``base_cables`` (and the built-in ``bars``, ``cables``). The lowest bottom edge (nodes 0 → 1) is parallel to
    x, so the three planar rigid motions can be removed by fixing x, y of node 0 and y of node 1. Masses are the
    bar masses lumped at the bar ends (cables massless).
    """
    if not isinstance(n, (int, np.integer)) or n < 3:
        raise ValidationError("prism.n", f"must be an integer ≥ 3, got {n!r}")
    for name, v in (("radius", radius), ("height", height), ("bar_diameter", bar_diameter),
                    ("cable_diameter", cable_diameter), ("bar_E", bar_E), ("cable_E", cable_E)):
        if not (np.isfinite(v) and v > 0):
            raise ValidationError(f"prism.{name}", f"must be positive and finite, got {v!r}")
    if twist_deg is None:
        twist_deg = 90.0 + 180.0 / n
    i = np.arange(n)
    phi = -np.pi / 2 - np.pi / n + 2 * np.pi * i / n  # node 0 → 1 edge parallel to x
    alpha = np.deg2rad(twist_deg)
    bottom = np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.zeros(n)])
    top = np.column_stack([radius * np.cos(phi + alpha), radius * np.sin(phi + alpha), np.full(n, height)])
    nodes = np.vstack([bottom, top])
    bars = np.column_stack([i, n + i])
    cross = np.column_stack([i, n + (i - 1) % n])
    bcab = np.column_stack([i, (i + 1) % n])
    tcab = np.column_stack([n + i, n + (i + 1) % n])
    members = np.vstack([bars, cross, bcab, tcab])
    kinds = [MemberKind.BAR] * n + [MemberKind.CABLE] * (3 * n)
    A_bar = np.pi * bar_diameter**2 / 4
    A_cab = np.pi * cable_diameter**2 / 4
    EA = np.array([bar_E * A_bar] * n + [cable_E * A_cab] * (3 * n))
    with np.errstate(over="ignore", invalid="ignore"):  # a radius or height near the float64 limit: Structure says
        lengths = np.linalg.norm(nodes[members[:, 1]] - nodes[members[:, 0]], axis=1)
    bar_mass = bar_rho * A_bar * lengths[:n]
    cable_mass = float(cable_rho * A_cab * lengths[n:].sum())
    node_mass = np.zeros(2 * n)
    np.add.at(node_mass, bars[:, 0], bar_mass / 2)
    np.add.at(node_mass, bars[:, 1], bar_mass / 2)
    if supports not in ("base", "none"):
        raise ValidationError("prism.supports", f"must be \"base\" or \"none\", got {supports!r}")
    fixed = np.zeros((2 * n, 3), dtype=bool)
    if supports == "base":
        fixed[:n, 2] = True
        fixed[0, :2] = True
        fixed[1, 1] = True
    m = 4 * n
    idx = np.arange(m)
    if not (np.isfinite(prestrain) and prestrain >= 0):
        raise ValidationError("prism.prestrain", f"must be ≥ 0 and finite, got {prestrain!r}")
    s = Structure(nodes, members, kinds, axial_stiffness=EA, node_mass=node_mass, fixed=fixed,
                  node_sets={"bottom": i, "top": n + i},
                  member_sets={"cross_cables": idx[n:2 * n], "bottom_cables": idx[2 * n:3 * n],
                               "top_cables": idx[3 * n:], "base_cables": idx[2 * n:]})
    if prestrain > 0:
        try:
            s = prestressed(s, cable_prestrain=prestrain)
        except ValidationError as exc:
            raise ValidationError("prism.prestrain", f"{exc.problem}; the twist {twist_deg:g}° is not the "
                                  f"self-stressed one, {90 + 180 / n:g}°") from None
    return Prism(s, int(n), float(radius), float(height), float(twist_deg), i.copy(), n + i,
                 idx[:n], idx[n:2 * n], idx[2 * n:3 * n], idx[3 * n:], float(bar_mass.sum() + cable_mass))


def twist_angle(x: np.ndarray, p: Prism) -> float:
    """Mean twist [deg] of the top polygon relative to the bottom, about the polygons' centroids."""
    b = x[p.bottom, :2] - x[p.bottom, :2].mean(axis=0)
    t = x[p.top, :2] - x[p.top, :2].mean(axis=0)
    ang = np.arctan2(t[:, 1], t[:, 0]) - np.arctan2(b[:, 1], b[:, 0])
    return float(np.rad2deg(np.mod(ang, 2 * np.pi)).mean())


def base_radius(x: np.ndarray, p: Prism) -> float:
    """Mean circumradius of the bottom polygon [m]."""
    b = x[p.bottom, :2] - x[p.bottom, :2].mean(axis=0)
    return float(np.linalg.norm(b, axis=1).mean())


def self_stressed_twist(n: int = 3, radius: float = 5.0e-3, height: float = 5.41e-3) -> float:
    """The twist [deg] at which a regular n-prism holds a state of self-stress, found numerically: where the
    smallest singular value of its (free) equilibrium matrix vanishes (docs/physics.md §9). Theory: 90° + 180°/n."""
    from scipy.optimize import minimize_scalar

    def sigma_min(twist: float) -> float:
        s = prism(n, radius, height, twist).structure
        return float(analyze_equilibrium(s.replace(fixed=np.zeros_like(s.fixed))).singular_values.min())

    grid = np.linspace(90.5, 179.5, 179)  # scan, then refine around the smallest value
    k = int(np.argmin([sigma_min(g) for g in grid]))
    res = minimize_scalar(sigma_min, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]),
                          method="bounded", options={"xatol": 1e-10})
    return float(res.x)
