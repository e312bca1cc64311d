"""What drives a structure in time: load histories and actuated rest lengths (docs/physics.md §13).

A :class:`Table` (piecewise linear, held at its end values outside its times) or a :class:`Sine` is a factor
φ(t). A :class:`TimedLoad` is a force pattern F times φ(t); an :class:`Actuator` gives its members the rest length
l̄₀ φ(t) (a factor on the initial rest length, and the stiffness EA/l̄ follows). The model evaluates them at the
time of every kick of the split scheme.

Both make the energy E = kinetic + stored − f(t)·(x − x₀) + … depend on time explicitly: along the motion
dE/dt = ∂E/∂t = −φ'(t) F·(x − x₀) + Σ_e (∂U_e/∂l̄_e) l̄_e'(t). The stepper integrates that rate over every step
by the trapezoidal rule (split at a table's knots: :func:`kink_work`) and the audit subtracts it, so the audit's
total stays constant up to second order in the step. For a law of the strain alone (U_e = l̄ Ψ(ε)), ∂U/∂l̄ = U/l̄ − t l/l̄.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError

__all__ = ["Actuator", "Factor", "Motion", "Sine", "Table", "TimedLoad", "Twice", "deviation", "kink_work"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Factor(Protocol):
    def __call__(self, t: float) -> float: ...

    def rate(self, t: float) -> float: ...


@dataclass(frozen=True)
class Table:
    """φ(t) piecewise linear through (t_i, value_i), t increasing; the end values outside [t_0, t_n]."""

    t: ArrayLike
    value: ArrayLike

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=np.float64).ravel()
        v = np.array(self.value, dtype=np.float64).ravel()
        if t.size < 1 or t.size != v.size or not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValidationError("history", f"t and value must be finite and of one length ≥ 1, got {t.size} and "
                                             f"{v.size}")
        if np.any(np.diff(t) <= 0):
            raise ValidationError("history t", "must increase strictly")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "value", v)

    def _piece(self, t: float) -> int:
        tt: FloatArray = self.t  # type: ignore[assignment]
        i = int(np.searchsorted(tt, t, side="right")) - 1
        return min(max(i, 0), tt.size - 2)

    def __call__(self, t: float) -> float:
        tt: FloatArray = self.t  # type: ignore[assignment]
        vv: FloatArray = self.value  # type: ignore[assignment]
        if tt.size == 1 or t <= tt[0]:
            return float(vv[0])
        if t >= tt[-1]:
            return float(vv[-1])
        i = self._piece(t)
        return float(vv[i] + (t - tt[i]) * (vv[i + 1] - vv[i]) / (tt[i + 1] - tt[i]))

    def rate(self, t: float) -> float:
        tt: FloatArray = self.t  # type: ignore[assignment]
        vv: FloatArray = self.value  # type: ignore[assignment]
        if tt.size == 1 or t < tt[0] or t >= tt[-1]:
            return 0.0
        i = self._piece(t)
        return float((vv[i + 1] - vv[i]) / (tt[i + 1] - tt[i]))


@dataclass(frozen=True)
class Sine:
    """φ(t) = offset + amplitude · sin(2π frequency t + phase)."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency", "phase", "offset"):
            if not math.isfinite(getattr(self, name)):
                raise ValidationError(f"sine {name}", f"must be finite, got {getattr(self, name)!r}")
        if not self.frequency > 0:
            raise ValidationError("sine frequency", f"must be positive [Hz], got {self.frequency!r}")

    def __call__(self, t: float) -> float:
        return self.offset + self.amplitude * math.sin(2 * math.pi * self.frequency * t + self.phase)

    def rate(self, t: float) -> float:
        w = 2 * math.pi * self.frequency
        return self.amplitude * w * math.cos(w * t + self.phase)


@dataclass(frozen=True)
class Twice:
    """D(t) = ∫₀ᵗ ∫₀^τ φ(σ) dσ dτ, from rest at t = 0, of a :class:`Table` or :class:`Sine` φ: the displacement factor
    of a base whose acceleration is φ(t) times its pattern (an acceleration record, base excitation; docs/physics.md
    §13). Exact: a table's linear pieces integrate to cubics, a sine to its closed form. ``rate`` is the velocity
    factor ∫₀ᵗ φ."""

    acceleration: Table | Sine

    def __post_init__(self) -> None:
        if not isinstance(self.acceleration, (Table, Sine)):
            raise ValidationError("Twice.acceleration", "must be a Table or a Sine")

    @cached_property
    def _knots(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Knots from t = 0 (the table's times after 0), φ there, and ∫φ and ∫∫φ up to each."""
        a = self.acceleration
        assert isinstance(a, Table)
        t = np.concatenate([[0.0], np.asarray(a.t)[np.asarray(a.t) > 0]])
        phi = np.array([a(float(v)) for v in t])
        h = np.diff(t)
        v = np.concatenate([[0.0], np.cumsum(0.5 * (phi[:-1] + phi[1:]) * h)])
        d = np.zeros(t.size)
        for k in range(1, t.size):  # over a linear piece: V_k h + h² (2 φ_k + φ_(k+1))/6
            d[k] = d[k - 1] + v[k - 1] * h[k - 1] + h[k - 1] ** 2 * (2 * phi[k - 1] + phi[k]) / 6
        return t, phi, v, d

    def _piece(self, t: float) -> tuple[float, float, float, float, float]:
        """τ from the knot before t, φ there, the slope after it, ∫φ and ∫∫φ at the knot."""
        kt, phi, v, d = self._knots
        k = max(int(np.searchsorted(kt, t, side="right")) - 1, 0)
        slope = (phi[k + 1] - phi[k]) / (kt[k + 1] - kt[k]) if k + 1 < kt.size else 0.0
        return t - float(kt[k]), float(phi[k]), float(slope), float(v[k]), float(d[k])

    def __call__(self, t: float) -> float:
        return self._at(t, False)

    def rate(self, t: float) -> float:
        return self._at(t, True)

    def _at(self, t: float, rate: bool) -> float:
        """D(t), or D'(t) with ``rate`` (the fused kernel's ``twice_value`` has the same operations)."""
        a = self.acceleration
        if t <= 0:
            return 0.0
        if isinstance(a, Sine):
            w = 2 * math.pi * a.frequency
            if rate:
                return a.offset * t + a.amplitude / w * (math.cos(a.phase) - math.cos(w * t + a.phase))
            return (0.5 * a.offset * t * t + a.amplitude / w * t * math.cos(a.phase)
                    - a.amplitude / (w * w) * (math.sin(w * t + a.phase) - math.sin(a.phase)))
        tau, phi, slope, v, d = self._piece(t)
        if rate:
            return v + phi * tau + 0.5 * slope * tau * tau
        return d + v * tau + 0.5 * phi * tau * tau + slope * tau * tau * tau / 6


def table_kink_work(tt: FloatArray, vv: FloatArray, t0: float, t1: float, g0: float, g1: float) -> float:
    """What the trapezoidal rule misses of ∫ φ'(t) G(t) dt over a step [t0, t1] across the knots of a table φ (its
    times ``tt``, values ``vv``) in (t0, t1], 0 where there is none: the integral with G linear from g0 to g1 and φ'
    the slope of each piece between the knots, less the trapezoid (t1 − t0)/2 (φ'(t0) g0 + φ'(t1) g1) with the
    slopes after t0 and t1 (:meth:`Table.rate`). The rule is then exact for a linear G, and the audit closes at
    second order across a kink (docs/physics.md §13). Element by element, so that the fused kernel compiles it as
    it stands (the same bits)."""
    n = tt.shape[0]
    k = np.searchsorted(tt, t0, side="right")  # the first knot after t0 (a bisection: a record can be long)
    if k == n or tt[k] > t1:
        return 0.0
    first = k
    h = t1 - t0
    exact = 0.0
    a = t0
    while a < t1:  # piece [a, b] within the table's interval k − 1 (before its start or after its end: slope 0)
        b = tt[k] if k < n and tt[k] < t1 else t1
        slope = (vv[k] - vv[k - 1]) / (tt[k] - tt[k - 1]) if 0 < k < n else 0.0
        ga = g0 + (g1 - g0) * ((a - t0) / h)
        gb = g0 + (g1 - g0) * ((b - t0) / h)
        exact = exact + slope * (b - a) * (0.5 * (ga + gb))
        a = b
        k += 1
    r0 = (vv[first] - vv[first - 1]) / (tt[first] - tt[first - 1]) if 0 < first < n else 0.0  # the slope after t0
    k = np.searchsorted(tt, t1, side="right")
    r1 = (vv[k] - vv[k - 1]) / (tt[k] - tt[k - 1]) if 0 < k < n else 0.0  # and after t1
    return exact - 0.5 * h * (r0 * g0 + r1 * g1)


def kink_work(factor: Factor, t0: float, t1: float, g0: float, g1: float) -> float:
    """:func:`table_kink_work` of a :class:`Table` factor (0 for a factor of another kind: a sine has no kink, and
    a record integrated twice has a continuous rate)."""
    if not isinstance(factor, Table):
        return 0.0
    return table_kink_work(factor.t, factor.value, t0, t1, g0, g1)  # type: ignore[arg-type]


def deviation(factor: Factor, about: float) -> float:
    """The largest |φ(t) − about| over all t (1 for a factor of another kind): the energy audit's scale."""
    if isinstance(factor, Table):
        return float(np.abs(np.asarray(factor.value) - about).max())
    if isinstance(factor, Sine):
        return abs(factor.offset - about) + abs(factor.amplitude)
    return 1.0


@dataclass(frozen=True)
class TimedLoad:
    """A force pattern [N per node, shape (n_nodes, dim)] times φ(t)."""

    force: ArrayLike
    factor: Factor

    def __post_init__(self) -> None:
        f = np.array(self.force, dtype=np.float64)
        if f.ndim != 2 or not np.all(np.isfinite(f)):
            raise ValidationError("TimedLoad.force", "expected finite forces of shape (n_nodes, dim)")
        object.__setattr__(self, "force", f)


@dataclass(frozen=True)
class Actuator:
    """Members whose rest length is l̄₀ φ(t) (φ > 0; 1 at the start for a structure that starts at rest)."""

    members: ArrayLike
    factor: Factor

    def __post_init__(self) -> None:
        m = np.atleast_1d(np.asarray(self.members, dtype=np.int64))
        if m.ndim != 1 or m.size == 0:
            raise ValidationError("Actuator.members", "give one member index or more")
        object.__setattr__(self, "members", m)


@dataclass(frozen=True)
class Motion:
    """Prescribed motion: the DOFs where ``displacement`` [m per node, shape (n_nodes, dim)] is non-zero are held
    and moved to X + φ(t) d (base excitation of a node set, a shaker, a driven support). Their driver does the
    work ∫ f_int·v dt on them (a massless driver: their own kinetic energy is not counted)."""

    displacement: ArrayLike
    factor: Factor

    def __post_init__(self) -> None:
        d = np.array(self.displacement, dtype=np.float64)
        if d.ndim != 2 or not np.all(np.isfinite(d)) or not np.any(d != 0):
            raise ValidationError("Motion.displacement", "expected finite displacements of shape (n_nodes, dim), "
                                                         "not all zero")
        object.__setattr__(self, "displacement", d)
