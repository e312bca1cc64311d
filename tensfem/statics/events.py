"""Events of a traced path, like :func:`scipy.integrate.solve_ivp`'s: a scalar function of a converged point
whose sign change inside a step is located by bisection, with ``terminal`` (stop there) and ``direction``
(+1: only when it rises through 0, −1: only when it falls, 0: both).

Ready-made events: :class:`CableSlack` ("when cable 7 goes slack"), :class:`ReactionReaches` ("when the
reaction of the supports reaches F"), :class:`DisplacementReaches`, :class:`LoadFactorReaches` and
:class:`MemberForceReaches`; any object with ``name``, ``terminal``, ``direction`` and ``value(point)`` works.

The tracer also reports what it detects on its own as :class:`PathEvent`\\ s: limit points and bifurcations
(the inertia of K_ff changes), maxima of the generalized reaction, cables going slack or taut, members yielding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from .. import crossing
from ..structure import Structure

__all__ = ["CableSlack", "DisplacementReaches", "Event", "LoadFactorReaches", "MemberForceReaches", "PathEvent",
           "PathPoint", "ReactionReaches", "axis_index"]

FloatArray = NDArray[np.float64]
EventKind = Literal["limit_point", "load_maximum", "bifurcation", "slack", "taut", "yield", "rupture", "branch_switch",
                    "event"]


def axis_index(axis: int | str, dim: int, field: str = "axis") -> int:
    """0, 1, 2 from an int or "x", "y", "z"."""
    from ..errors import ValidationError

    a = {"x": 0, "y": 1, "z": 2}.get(axis.lower(), -1) if isinstance(axis, str) else axis
    if not isinstance(a, (int, np.integer)) or isinstance(a, bool) or not 0 <= a < dim:
        raise ValidationError(field, f"must be one of {['x', 'y', 'z'][:dim]} (or 0..{dim - 1}), got {axis!r}")
    return int(a)


@dataclass(frozen=True)
class PathPoint:
    """A converged point as events see it: load factor, positions and displacements (n_nodes, dim), reactions on
    the held DOFs (n_nodes, dim), member axial forces and stretches (n_members,)."""

    load_factor: float
    x: FloatArray
    displacement: FloatArray
    reactions: FloatArray
    member_force: FloatArray
    stretch: FloatArray


class Event(Protocol):
    """What :func:`~tensfem.statics.trace_path` asks of an event (frozen dataclasses fit it)."""

    @property
    def name(self) -> str: ...

    @property
    def terminal(self) -> bool: ...

    @property
    def direction(self) -> int: ...

    def value(self, point: PathPoint) -> float: ...


@dataclass(frozen=True)
class PathEvent:
    """Something that happened between two converged points ``step − 1`` and ``step``, at load factor
    ``load_factor``: a typed record (``detail`` is the same in words, for reports).

    ``located``: found by bisection inside the step (else at its end); ``members``: the cables that went slack or
    taut, the members that began to yield; ``negative_eigenvalues``: the inertia of K_ff before and after a
    limit point or bifurcation; ``x``: the positions (n_nodes, dim) [m] at the event (None where the event has no
    single state, a load maximum between points).
    """

    kind: EventKind
    step: int
    load_factor: float
    detail: str
    name: str = ""
    located: bool = False
    members: tuple[int, ...] = ()
    negative_eigenvalues: tuple[int, int] | None = None
    x: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)


class CableSlack(crossing.CableSlackLevel):
    """Member ``member`` goes slack (``direction`` −1, the default), taut (+1) or either (0): its stretch l − l̄
    crosses 0."""

    def value(self, point: PathPoint) -> float:
        return float(point.stretch[self.member])


class MemberForceReaches(crossing.MemberForceLevel):
    """The axial force of ``member`` reaches ``force`` [N]."""

    def value(self, point: PathPoint) -> float:
        return float(point.member_force[self.member] - self.force)


@dataclass(frozen=True)
class ReactionReaches:
    """The summed reaction of ``nodes`` along ``axis`` reaches ``force`` [N]."""

    nodes: tuple[int, ...]
    axis: int
    force: float
    terminal: bool = False
    direction: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(int(n) for n in np.atleast_1d(self.nodes)))
        crossing.named(self, f"reaction {'xyz'[self.axis]} = {self.force:g} N")

    def value(self, point: PathPoint) -> float:
        return float(point.reactions[list(self.nodes), self.axis].sum() - self.force)


class DisplacementReaches(crossing.DisplacementLevel):
    """The displacement of ``node`` along ``axis`` reaches ``displacement`` [m]."""

    def value(self, point: PathPoint) -> float:
        return float(point.displacement[self.node, self.axis] - self.displacement)


@dataclass(frozen=True)
class LoadFactorReaches:
    """λ reaches ``load_factor``."""

    load_factor: float
    terminal: bool = False
    direction: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        crossing.named(self, f"load factor {self.load_factor:g}")

    def value(self, point: PathPoint) -> float:
        return point.load_factor - self.load_factor


def crossed(event: Event, before: float, after: float) -> bool:
    """True when the event's value changes sign from ``before`` to ``after`` in its direction."""
    return crossing.crossed(event.direction, before, after)


def check_event(event: Event, structure: Structure, held: NDArray[np.bool_] | None = None) -> None:
    """Raise a ValidationError for an event that cannot apply to the structure: a member out of range, a cable
    event on a bar (it never goes slack), a reaction of nodes that are not held along its axis (``held``: the
    problem's supports and prescribed DOFs)."""
    from ..errors import ValidationError

    for attr in ("member",):
        m = getattr(event, attr, None)
        if m is not None and not 0 <= int(m) < structure.n_members:
            raise ValidationError(f"event {event.name!r}", f"member {m} out of range 0..{structure.n_members - 1}")
    if getattr(event, "direction", 0) not in (-1, 0, 1):
        raise ValidationError(f"event {event.name!r}", f"direction must be -1, 0 or 1, got {event.direction!r}")
    if isinstance(event, CableSlack) and structure.laws[int(structure.law[event.member])].carries_compression:
        raise ValidationError(f"event {event.name!r}", f"member {event.member} carries compression (a bar): it "
                                                      "never goes slack")
    if isinstance(event, ReactionReaches) and held is not None:
        free = [n for n in event.nodes if not held[n, event.axis]]
        if free:
            raise ValidationError(f"event {event.name!r}", f"node {free[0]} is not held along {'xyz'[event.axis]}: "
                                                          "it has no reaction there")
