"""Event functions change sign: the one rule of statics' path events and dynamics' trajectory events, as in
scipy's ``solve_ivp`` (``direction`` > 0: only rising through zero, < 0: only falling, 0: either)."""

from __future__ import annotations

import math

__all__ = ["crossed"]


def crossed(direction: int, before: float, after: float) -> bool:
    """True when an event function goes from ``before`` to ``after`` through zero in ``direction``; a value that
    reaches zero counts as crossed, one that starts at zero does not (it crossed before)."""
    if not (math.isfinite(before) and math.isfinite(after)):
        return False
    if direction >= 0 and before < 0 <= after:
        return True
    return direction <= 0 and before > 0 >= after
