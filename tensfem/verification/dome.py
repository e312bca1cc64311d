"""An independent reference for the 24-member shallow star dome under an apex load (the geometry used in the
literature since Levy & Spillers: base ring radius 50 in at z = 0, upper ring radius 25 in at z = 6.216 in rotated by
30°, apex at 8.216 in; EA = 1e6 lbf here).

Nothing of tensfem is used: this is the reference that ``tensfem verify`` and the tests hold tensfem's path
against. The symmetric equilibrium path is traced by pseudo-arclength continuation of a 3-unknown model (apex
height, ring radius, ring height) with scipy's fsolve; along it, the full 21-DOF Hessian of Σ ½ k (l − l̄)²
(written out here) gives every critical point where one of its sorted eigenvalues crosses zero, located by brentq
and labelled by the sign change of dλ/ds (limit point) or its absence (bifurcation).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import brentq, fsolve

EA = 1.0e6
R, RHO, H_RING, H_APEX = 50.0, 25.0, 6.216, 8.216
C30 = np.cos(np.pi / 6)
_OUT = np.deg2rad(np.arange(6) * 60.0)
_RING = _OUT + np.pi / 6
NODES = np.vstack([[[0.0, 0.0, H_APEX]],
                   np.column_stack([RHO * np.cos(_RING), RHO * np.sin(_RING), np.full(6, H_RING)]),
                   np.column_stack([R * np.cos(_OUT), R * np.sin(_OUT), np.zeros(6)])])
MEMBERS = np.array([[0, 1 + i] for i in range(6)] + [[1 + i, 1 + (i + 1) % 6] for i in range(6)]
                   + [[1 + i, 7 + i] for i in range(6)] + [[1 + i, 7 + (i + 1) % 6] for i in range(6)])
_L0 = np.linalg.norm(NODES[MEMBERS[:, 1]] - NODES[MEMBERS[:, 0]], axis=1)
_SCALE = np.array([1.0, 1.0, 1.0, 1e-4])  # continuation metric: λ in units of 1e4 lbf


def _lengths(za: float, rho: float, zi: float) -> tuple[float, float, float]:
    return float(np.hypot(rho, za - zi)), rho, float(np.sqrt(rho**2 + R**2 - 2 * rho * R * C30 + zi**2))


_LA, _LR, _LD = _lengths(H_APEX, RHO, H_RING)


def residual(y: np.ndarray) -> np.ndarray:
    """Equilibrium of the symmetric model, y = (z_apex, ρ_ring, z_ring, λ), the apex load −λ ẑ."""
    za, rho, zi, lam = y
    la, lr, ld = _lengths(za, rho, zi)
    ta, tr, td = EA / _LA * (la - _LA), EA / _LR * (lr - _LR), EA / _LD * (ld - _LD)
    return np.array([6 * ta * (za - zi) / la + lam, 6 * ta * rho / la + 6 * tr + 12 * td * (rho - R * C30) / ld,
                     -6 * ta * (za - zi) / la + 12 * td * zi / ld])


def _tangent(y: np.ndarray, prev: np.ndarray) -> np.ndarray:
    h = 1e-7
    J = np.column_stack([(residual(y + h * e) - residual(y - h * e)) / (2 * h) for e in np.eye(4)]) / _SCALE
    t = np.linalg.svd(J)[2][-1]
    return t if t @ prev > 0 else -t


def _correct(y0: np.ndarray, t: np.ndarray, sigma: float) -> np.ndarray:
    target = y0 + sigma * t / _SCALE
    return fsolve(lambda y: np.append(residual(y), t @ ((y - target) * _SCALE)), target, xtol=1e-13)


def _positions(y: np.ndarray) -> np.ndarray:
    za, rho, zi, _ = y
    x = NODES.copy()
    x[0, 2] = za
    x[1:7] = np.column_stack([rho * np.cos(_RING), rho * np.sin(_RING), np.full(6, zi)])
    return x


def hessian(x: np.ndarray) -> np.ndarray:
    """The Hessian of Σ ½ (EA/l̄)(l − l̄)² over the 21 free DOFs (apex and ring)."""
    H = np.zeros((39, 39))
    d = x[MEMBERS[:, 1]] - x[MEMBERS[:, 0]]
    length = np.linalg.norm(d, axis=1)
    for m, (a, b) in enumerate(MEMBERS):
        e = d[m] / length[m]
        k = EA / _L0[m]
        block = k * np.outer(e, e) + k * (length[m] - _L0[m]) / length[m] * (np.eye(3) - np.outer(e, e))
        for i, j, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            H[3 * i:3 * i + 3, 3 * j:3 * j + 3] += sign * block
    return H[:21, :21]


def linear_apex_deflection() -> float:
    """The apex's vertical displacement under a unit downward apex load in linear (small-displacement) analysis:
    the unloaded Hessian (the stiffness) solved against the load [in per lbf]."""
    f = np.zeros(21)
    f[2] = -1.0
    return float(np.linalg.solve(hessian(NODES), f)[2])


@functools.cache
def critical_points(z_end: float = -2.2 * H_APEX, ds: float = 0.1) -> tuple[tuple[float, str, int], ...]:
    """(λ, "limit_point" or "bifurcation", multiplicity) of every critical point passed before the apex reaches
    z_end, in path order."""
    y = np.array([H_APEX, RHO, H_RING, 0.0])
    t = _tangent(y, np.array([-1.0, 0.0, 0.0, 0.0]))
    ys, ts = [y], [t]
    while y[0] > z_end:
        y = _correct(y, t, ds)
        t = _tangent(y, t)
        ys.append(y)
        ts.append(t)
    ev = [np.linalg.eigvalsh(hessian(_positions(q))) for q in ys]
    found: list[tuple[float, str]] = []
    for j in range(len(ys) - 1):
        for i in np.flatnonzero(ev[j] * ev[j + 1] < 0):
            def eig(sigma: float, j: int = j, i: int = int(i)) -> float:
                return float(np.linalg.eigvalsh(hessian(_positions(_correct(ys[j], ts[j], sigma))))[i])

            sigma = brentq(eig, 0.0, float(ts[j] @ ((ys[j + 1] - ys[j]) * _SCALE)), xtol=1e-14)
            lam = float(_correct(ys[j], ts[j], sigma)[3])
            found.append((lam, "limit_point" if ts[j][3] * ts[j + 1][3] < 0 else "bifurcation"))
    grouped: list[tuple[float, str, int]] = []
    for lam, kind in found:  # a double eigenvalue (symmetry) crosses twice at one point: one critical point
        if grouped and abs(grouped[-1][0] - lam) <= 1e-7 * abs(lam) and grouped[-1][1] == kind:
            grouped[-1] = (grouped[-1][0], kind, grouped[-1][2] + 1)
        else:
            grouped.append((lam, kind, 1))
    return tuple(grouped)
