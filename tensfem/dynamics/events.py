"""Events of an explicit run, as in scipy's ``solve_ivp``: an event function of the state changes sign, in a
``direction``, and a ``terminal`` one stops the run there (docs/physics.md, events).

Every event function is evaluated after every step. Where it crosses zero inside a step from state s₀ (time t₀)
to s₁ (t₀ + h), the crossing is located by Brent's method on θ ∈ (0, 1], each trial state being one step of the
run's own scheme of length θh from s₀: the located state is a state of the same integrator, as accurate as the run
(no interpolation of lower order). A terminal event ends the run at the located state: its last frame, energy
and status (1) are those of that state.

* :class:`MemberForceReaches` – the axial force of a member reaches ``force`` [N];
* :class:`CableSlack` – a member's stretch l − l̄ falls through zero (``direction`` −1: goes slack; +1: becomes
  taut);
* :class:`NodeDisplacementReaches` – the displacement of a node along an axis reaches ``displacement`` [m];
* :class:`KineticEnergyBelow` – the kinetic energy falls below ``level`` [J] (the structure has come to rest).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from ..assembly import MemberState
from ..crossing import CableSlackLevel, DisplacementLevel, MemberForceLevel, crossed, named
from ..errors import ValidationError
from .integrators import State
from .model import TrussModel

__all__ = ["CableSlack", "DynamicEvent", "KineticEnergyBelow", "MemberForceReaches", "NodeDisplacementReaches",
           "TrajectoryEvent"]

FloatArray = NDArray[np.float64]


class DynamicEvent(Protocol):
    """An event function of the state, zero at the event; ``terminal`` stops the run; ``direction`` as in
    ``solve_ivp``."""

    @property
    def name(self) -> str: ...

    @property
    def terminal(self) -> bool: ...

    @property
    def direction(self) -> int: ...

    def value(self, model: TrussModel, s: State, st: MemberState | None) -> float:
        """The event function at state ``s``; ``st`` is its member state when the event's class sets
        ``needs_members`` (computed once per state for all the events that need it), else None."""

    def check(self, model: TrussModel) -> None: ...


def _index(value: int, n: int, field_name: str) -> None:
    if not isinstance(value, (int, np.integer)) or not 0 <= value < n:
        raise ValidationError(field_name, f"must be an index 0..{n - 1}, got {value!r}")


class MemberForceReaches(MemberForceLevel):
    """The axial force of ``member`` reaches ``force`` [N]."""

    needs_members: ClassVar[bool] = True

    def check(self, model: TrussModel) -> None:
        _index(self.member, model.structure.n_members, "MemberForceReaches.member")

    def value(self, model: TrussModel, s: State, st: MemberState | None) -> float:
        assert st is not None
        return float(st.force[self.member] - self.force)


class CableSlack(CableSlackLevel):
    """Member ``member`` goes slack (``direction`` −1, the default), taut (+1) or either (0)."""

    needs_members: ClassVar[bool] = True

    def check(self, model: TrussModel) -> None:
        _index(self.member, model.structure.n_members, "CableSlack.member")
        st = model.structure
        if st.laws[int(st.law[self.member])].carries_compression:
            raise ValidationError("CableSlack.member", f"member {self.member} carries compression (a bar): it never "
                                                       "goes slack or taut")

    def value(self, model: TrussModel, s: State, st: MemberState | None) -> float:
        assert st is not None
        return float(st.stretch[self.member])


class NodeDisplacementReaches(DisplacementLevel):
    """The displacement of ``node`` along ``axis`` reaches ``displacement`` [m]."""

    def check(self, model: TrussModel) -> None:
        _index(self.node, model.structure.n_nodes, "NodeDisplacementReaches.node")
        _index(self.axis, model.structure.dim, "NodeDisplacementReaches.axis")

    def value(self, model: TrussModel, s: State, st: MemberState | None) -> float:
        u = s.x[self.node, self.axis] - model.structure.nodes[self.node, self.axis]
        return float(u - self.displacement)


@dataclass(frozen=True)
class KineticEnergyBelow:
    level: float
    terminal: bool = False
    direction: int = -1
    name: str = ""

    def __post_init__(self) -> None:
        named(self, f"kinetic energy below {self.level:g} J")

    def check(self, model: TrussModel) -> None:
        if not self.level > 0:
            raise ValidationError("KineticEnergyBelow.level", f"must be positive, got {self.level!r}")

    def value(self, model: TrussModel, s: State, st: MemberState | None) -> float:
        return float(0.5 * np.sum(model.structure.node_mass[:, None] * s.v * s.v) - self.level)


@dataclass(frozen=True)
class TrajectoryEvent:
    """An event that happened: its name, the located time [s], the step it fell in, whether it ended the run,
    and the state there (positions [m] and velocities [m/s], (n_nodes, dim))."""

    name: str
    t: float
    step: int
    terminal: bool
    x: FloatArray = field(repr=False, compare=False)
    v: FloatArray = field(repr=False, compare=False)


def locate(g: Callable[[State], float], advance: Callable[[State, float], State], before: State, after: State,
           g0: float, g1: float) -> State:
    """The state where ``g`` crosses zero in the step from ``before`` (g = g0) to ``after`` (g = g1), by Brent's
    method on the fraction θ of the step, each trial one step of length θh from ``before``."""
    h = after.t - before.t
    if g1 == 0.0 or not (h > 0 and np.isfinite(g0) and np.isfinite(g1)) or np.sign(g1) == np.sign(g0):
        return after

    def at(theta: float) -> float:
        return g(advance(before, theta * h))

    theta = scipy.optimize.brentq(at, 0.0, 1.0, xtol=1e-14, rtol=4 * np.finfo(float).eps, maxiter=100)
    return advance(before, float(theta) * h)


class EventWatch:
    """The observer that evaluates the events after every step (``every`` = 1), locates crossings, and stops the
    run at a terminal one (its located state in ``stopped_at``)."""

    every = 1
    output = False

    def __init__(self, events: Sequence[DynamicEvent], model: TrussModel, advance: Callable[[State, float], State],
                 start: State) -> None:
        for e in events:
            e.check(model)
        self.events = tuple(events)
        self.model = model
        self.advance = advance
        self.members = any(getattr(e, "needs_members", False) for e in self.events)
        self.before = start
        self.values = self._values(start)
        self.found: list[TrajectoryEvent] = []
        self.stopped_at: State | None = None

    def next_due(self, k: int) -> int:
        return k + 1

    def _member_state(self, s: State) -> MemberState | None:
        return self.model.member_state(s.x, s.law_state) if self.members else None

    def _values(self, s: State) -> list[float]:
        """Every event's value at ``s``, the member state computed once for those that need it."""
        st = self._member_state(s)
        return [e.value(self.model, s, st) for e in self.events]

    def _of(self, e: DynamicEvent) -> Callable[[State], float]:
        return lambda s: e.value(self.model, s, self._member_state(s))

    def __call__(self, run: object, k: int, s: State, last: bool) -> str | None:
        now = self._values(s)
        located = [(locate(self._of(e), self.advance, self.before, s, self.values[i], now[i]), e)
                   for i, e in enumerate(self.events) if crossed(e.direction, self.values[i], now[i])]
        located.sort(key=lambda p: p[0].t)  # the earliest first: a terminal one ends the run before the others
        for at, e in located:
            self.found.append(TrajectoryEvent(e.name, at.t, k, e.terminal, at.x.copy(), at.v.copy()))
            if e.terminal:
                self.stopped_at = at
                return f"terminal event {e.name!r} at t = {at.t:.9g} s"
        self.before, self.values = s, now
        return None
