"""Member force laws beyond the linear bar/cable of :mod:`members`: the tabulated spring of the 1D chain.

A :class:`TabulatedLaw` maps the compressive strain ε = (l̄ − l)/l̄ of a member to a compressive force F(ε) ≥ 0
(PHYSICS.md §4): monotone PCHIP interpolation of a traced static curve on [0, ε_cut], zero force for ε ≤ 0
(unilateral contact, no tension), and an explicit, documented regularisation beyond ε_cut, where the static
curve of the t-prism falls after its maximum and an explicit run would blow up:

* ``"lock"``: a stiff contact lock, F = F(ε_cut) + k_lock (ε − ε_cut), with k_lock = ``lock_factor`` × the
  largest slope of the tabulated curve (the bars touching, modelled as a stiff linear contact);
* ``"linear"``: the curve continued with the slope it has at ε_cut (C¹), floored at ``min_slope_factor`` × its
  largest slope so that it keeps rising.

The axial force of the member is t = −F(ε) (compression negative), consistent with :mod:`members`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from .errors import ValidationError

__all__ = ["TabulatedLaw"]

FloatArray = NDArray[np.float64]
Regularization = Literal["lock", "linear"]


@dataclass(frozen=True)
class TabulatedLaw:
    """Compression-only tabulated law F(ε) [N] of strain ε (dimensionless).

    Parameters
    ----------
    strain, force : samples of the static curve, strain increasing from 0, force(0) = 0
    eps_cut : where the tabulated curve stops and the regularisation starts (default 0.45, before the t-prism's
        force maximum near 0.5)
    regularization : "lock" or "linear" (see module docstring)
    lock_factor : k_lock / max slope for "lock"
    min_slope_factor : lower bound of the continuation slope for "linear", relative to the max slope
    """

    strain: FloatArray
    force: FloatArray
    eps_cut: float = 0.45
    regularization: Regularization = "lock"
    lock_factor: float = 20.0
    min_slope_factor: float = 0.1
    _pchip: PchipInterpolator = field(init=False, repr=False, compare=False)
    _energy: PchipInterpolator = field(init=False, repr=False, compare=False)
    f_cut: float = field(init=False)
    slope: float = field(init=False)
    max_slope: float = field(init=False)

    def __post_init__(self) -> None:
        e = np.asarray(self.strain, dtype=np.float64)
        f = np.asarray(self.force, dtype=np.float64)
        if e.ndim != 1 or e.shape != f.shape or e.size < 4:
            raise ValidationError("TabulatedLaw.strain", "strain and force must be 1D, equal length, ≥ 4 samples")
        if not np.all(np.isfinite(e)) or not np.all(np.isfinite(f)):
            raise ValidationError("TabulatedLaw.force", "non-finite samples")
        if np.any(np.diff(e) <= 0) or abs(e[0]) > 1e-12:
            raise ValidationError("TabulatedLaw.strain", "must start at 0 and increase strictly")
        if not (e[0] < self.eps_cut <= e[-1]):
            raise ValidationError("TabulatedLaw.eps_cut", f"must lie in (0, {e[-1]:g}], got {self.eps_cut!r}")
        if self.regularization not in ("lock", "linear"):
            raise ValidationError("TabulatedLaw.regularization",
                                  f"unknown regularization {self.regularization!r}; use 'lock' or 'linear'")
        keep = e <= self.eps_cut
        e_t, f_t = np.append(e[keep], self.eps_cut), np.append(f[keep], np.interp(self.eps_cut, e, f))
        e_t, idx = np.unique(e_t, return_index=True)
        f_t = f_t[idx]
        f_t[0] = 0.0
        if np.any(np.diff(f_t) < -1e-12 * np.abs(f_t).max()):
            raise ValidationError("TabulatedLaw.force", f"must not decrease on [0, eps_cut = {self.eps_cut:g}]")
        p = PchipInterpolator(e_t, f_t, extrapolate=False)
        slopes = p.derivative()(e_t)
        max_slope = float(np.nanmax(slopes))
        if self.regularization == "lock":
            slope = self.lock_factor * max_slope
        else:
            slope = max(float(slopes[-1]), self.min_slope_factor * max_slope)
        object.__setattr__(self, "_pchip", p)
        object.__setattr__(self, "_energy", p.antiderivative())
        object.__setattr__(self, "f_cut", float(f_t[-1]))
        object.__setattr__(self, "slope", float(slope))
        object.__setattr__(self, "max_slope", max_slope)

    def __call__(self, eps: ArrayLike) -> FloatArray:
        """Compressive force F(ε) [N] ≥ 0."""
        e = np.asarray(eps, dtype=np.float64)
        inside = np.clip(e, 0.0, self.eps_cut)
        f = np.asarray(self._pchip(inside), dtype=np.float64)
        f = np.where(e > self.eps_cut, self.f_cut + self.slope * (e - self.eps_cut), f)
        return np.where(e > 0, f, 0.0)

    def tangent(self, eps: ArrayLike) -> FloatArray:
        """dF/dε [N]."""
        e = np.asarray(eps, dtype=np.float64)
        d = np.asarray(self._pchip.derivative()(np.clip(e, 0.0, self.eps_cut)), dtype=np.float64)
        return np.where(e > self.eps_cut, self.slope, np.where(e > 0, d, 0.0))

    def energy(self, eps: ArrayLike) -> FloatArray:
        """∫₀^ε F dε' [N] (multiply by l̄ for joules)."""
        e = np.asarray(eps, dtype=np.float64)
        inside = np.clip(e, 0.0, self.eps_cut)
        w = np.asarray(self._energy(inside), dtype=np.float64)
        d = np.maximum(e - self.eps_cut, 0.0)
        w = w + self.f_cut * d + 0.5 * self.slope * d * d
        return np.where(e > 0, w, 0.0)

    def inverse(self, force: float) -> float:
        """ε with F(ε) = force (bisection; the law is monotone)."""
        if force <= 0:
            return 0.0
        lo, hi = 0.0, self.eps_cut
        if force > self.f_cut:
            return self.eps_cut + (force - self.f_cut) / self.slope
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if float(self(mid)) < force:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)
