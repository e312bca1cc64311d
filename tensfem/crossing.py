"""Event functions change sign: the one rule of statics' path events and dynamics' trajectory events, as in
scipy's ``solve_ivp`` (``direction`` > 0: only rising through zero, < 0: only falling, 0: either)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CableSlackLevel", "DisplacementLevel", "MemberForceLevel", "crossed", "named"]


def crossed(direction: int, before: float, after: float) -> bool:
    """True when an event function goes from ``before`` to ``after`` through zero in ``direction``; a value that
    reaches zero counts as crossed, one that starts at zero does not (it crossed before)."""
    if not (math.isfinite(before) and math.isfinite(after)):
        return False
    if direction >= 0 and before < 0 <= after:
        return True
    return direction <= 0 and before > 0 >= after


def named(event: object, name: str) -> None:
    """Give a frozen event its default name when none was given."""
    if not getattr(event, "name"):  # noqa: B009 - the dataclasses below declare it
        object.__setattr__(event, "name", name)


# The levels that statics' path events and dynamics' trajectory events share: what reaches what, and the default
# name. Each side adds its own ``value`` (of a converged point, of a state) and checks.

@dataclass(frozen=True)
class MemberForceLevel:
    """The axial force of ``member`` reaches ``force`` [N]."""

    member: int
    force: float
    terminal: bool = False
    direction: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        named(self, f"member {self.member} force = {self.force:g} N")


@dataclass(frozen=True)
class CableSlackLevel:
    """Member ``member`` goes slack (``direction`` −1), taut (+1) or either (0): its stretch l − l̄ crosses 0."""

    member: int
    terminal: bool = False
    direction: int = -1
    name: str = ""

    def __post_init__(self) -> None:
        what = "slack" if self.direction < 0 else "taut" if self.direction > 0 else "slack or taut"
        named(self, f"cable {self.member} {what}")


@dataclass(frozen=True)
class DisplacementLevel:
    """The displacement of ``node`` along ``axis`` reaches ``displacement`` [m]."""

    node: int
    axis: int
    displacement: float
    terminal: bool = False
    direction: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        named(self, f"node {self.node} u{'xyz'[self.axis]} = {self.displacement:g} m")
