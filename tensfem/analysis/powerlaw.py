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
        from scipy.optimize import curve_fit

        popt, _ = curve_fit(lambda e, c, n: c * np.power(e, n), X[used], Y[used], p0=(math.exp(logc0), n0),
                            maxfev=20000)
        c, n = float(popt[0]), float(popt[1])
    else:
        raise ValidationError("fit.method", f"unknown method {method!r}; use 'linear' or 'loglog'")
    r = Y[used] - c * np.power(X[used], n)
    return PowerLawFit(float(lo), float(hi), c, n, method, int(used.sum()), float(np.sqrt(np.mean(r * r))),
                       float(np.abs(r).max() / max(np.abs(Y[used]).max(), 1e-300)))


def fit_windows(x: ArrayLike, y: ArrayLike, edges: Sequence[float],
                method: Literal["linear", "loglog"] = "linear") -> list[PowerLawFit]:
    """Fits on consecutive windows [edges[i], edges[i+1]]."""
    e = [float(v) for v in edges]
    if len(e) < 2 or any(b <= a for a, b in itertools.pairwise(e)):
        raise ValidationError("fit.windows", f"need ≥ 2 increasing edges, got {list(edges)}")
    return [fit_power_law(x, y, a, b, method) for a, b in itertools.pairwise(e)]
