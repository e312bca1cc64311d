"""Member force laws beyond the linear bar/cable of :mod:`members`: the tabulated spring of the 1D chain.

A :class:`TabulatedLaw` maps the compressive strain ε = (l̄ − l)/l̄ of a member to a compressive force F(ε) ≥ 0
(PHYSICS.md §4): monotone PCHIP interpolation of a traced static curve on [0, ε_cut], zero force for ε ≤ 0
(unilateral contact, no tension), and an explicit, documented regularisation beyond ε_cut, where the static
curve of the t-prism falls after its maximum and an explicit run would blow up:

* ``"lock"``: a stiff contact lock, F = F(ε_cut) + k_lock (ε − ε_cut), with k_lock = ``lock_factor`` × the
  largest slope of the tabulated curve (the bars touching, modelled as a stiff linear contact);
* ``"linear"``: the curve continued with the slope it has at ε_cut (C¹), floored at ``min_slope_factor`` × its
  largest slope so that it keeps rising; optionally followed, beyond ``lock_strain``, by the stiff lock
  (slope ``lock_factor`` × the largest slope added): the snapped-through prism keeps a soft positive stiffness
  until it is nearly flat and its bars touch.

Why the choice matters, and how to tell (PHYSICS.md §4): a steady wave of speed c in the chain of masses m and
unit length a lies on the Rayleigh line F = F(ε0) + k_R (ε − ε0), k_R = m c²/a. When the regularised branch
rises more steeply than k_R of the fastest wave the traced curve supports (the flat-topped limiting wave), a new,
faster family of waves living in the regularised range exists and a strong impact feeds it: the lock at ε_cut does
that. A continuation softer than k_R cannot carry a steady wave, and the leading wave stays on the traced curve.
:meth:`TabulatedLaw.branch_slopes` gives the slopes to compare.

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
    lock_strain : for "linear" only, where the stiff lock starts (None: never); must exceed eps_cut
    """

    strain: FloatArray
    force: FloatArray
    eps_cut: float = 0.45
    regularization: Regularization = "lock"
    lock_factor: float = 20.0
    min_slope_factor: float = 0.1
    lock_strain: float | None = None
    _pchip: PchipInterpolator = field(init=False, repr=False, compare=False)
    _energy: PchipInterpolator = field(init=False, repr=False, compare=False)
    f_cut: float = field(init=False)
    slope: float = field(init=False)
    max_slope: float = field(init=False)
    lock_slope: float = field(init=False)  # extra slope beyond lock_strain (0 without one)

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
        if self.lock_strain is not None:
            if self.regularization != "linear":
                raise ValidationError("TabulatedLaw.lock_strain",
                                      "only the 'linear' regularization takes a lock_strain (the 'lock' locks at "
                                      "eps_cut)")
            if not (np.isfinite(self.lock_strain) and self.eps_cut < self.lock_strain < 1.0):
                raise ValidationError("TabulatedLaw.lock_strain",
                                      f"must lie in (eps_cut = {self.eps_cut:g}, 1), got {self.lock_strain!r}")
        for name in ("lock_factor", "min_slope_factor"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValidationError(f"TabulatedLaw.{name}", f"must be positive and finite, got {v!r}")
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
        object.__setattr__(self, "lock_slope",
                           self.lock_factor * max_slope if self.lock_strain is not None else 0.0)

    @property
    def stiffest_slope(self) -> float:
        """The largest dF/dε anywhere (for the critical time step)."""
        return max(self.max_slope, self.slope + self.lock_slope)

    def _beyond(self, e: FloatArray) -> FloatArray:
        """Force on the regularised branch (valid for e > eps_cut)."""
        f = self.f_cut + self.slope * (e - self.eps_cut)
        if self.lock_strain is not None:
            f = f + self.lock_slope * np.maximum(e - self.lock_strain, 0.0)
        return f

    def __call__(self, eps: ArrayLike) -> FloatArray:
        """Compressive force F(ε) [N] ≥ 0."""
        e = np.asarray(eps, dtype=np.float64)
        inside = np.clip(e, 0.0, self.eps_cut)
        f = np.asarray(self._pchip(inside), dtype=np.float64)
        f = np.where(e > self.eps_cut, self._beyond(e), f)
        return np.where(e > 0, f, 0.0)

    def tangent(self, eps: ArrayLike) -> FloatArray:
        """dF/dε [N]."""
        e = np.asarray(eps, dtype=np.float64)
        d = np.asarray(self._pchip.derivative()(np.clip(e, 0.0, self.eps_cut)), dtype=np.float64)
        beyond = self.slope + (self.lock_slope * (e > self.lock_strain) if self.lock_strain is not None else 0.0)
        return np.where(e > self.eps_cut, beyond, np.where(e > 0, d, 0.0))

    def energy(self, eps: ArrayLike) -> FloatArray:
        """∫₀^ε F dε' [N] (multiply by l̄ for joules)."""
        e = np.asarray(eps, dtype=np.float64)
        inside = np.clip(e, 0.0, self.eps_cut)
        w = np.asarray(self._energy(inside), dtype=np.float64)
        d = np.maximum(e - self.eps_cut, 0.0)
        w = w + self.f_cut * d + 0.5 * self.slope * d * d
        if self.lock_strain is not None:
            d2 = np.maximum(e - self.lock_strain, 0.0)
            w = w + 0.5 * self.lock_slope * d2 * d2
        return np.where(e > 0, w, 0.0)

    def inverse(self, force: float) -> float:
        """ε with F(ε) = force (bisection; the law is monotone)."""
        if force <= 0:
            return 0.0
        lo, hi = 0.0, self.eps_cut
        if force > self.f_cut:
            e = self.eps_cut + (force - self.f_cut) / self.slope
            if self.lock_strain is not None and e > self.lock_strain:
                f_lock = float(self._beyond(np.array(self.lock_strain)))
                e = self.lock_strain + (force - f_lock) / (self.slope + self.lock_slope)
            return e
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if float(self(mid)) < force:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)
