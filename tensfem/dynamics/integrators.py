"""Explicit symplectic integrators as (init, step) pairs over a frozen state (JAX-MD style), and the scipy
references.

A scheme is a sequence of drifts (x += c h v) and kicks (v += d h a(x)); the acceleration is evaluated lazily,
only when a kick follows a drift, and carried over between steps (first-same-as-last), so velocity Verlet
costs one force evaluation per step, Yoshida's triple jump three and PEFRL four.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError

__all__ = ["INTEGRATORS", "SplitScheme", "State", "get_integrator"]

FloatArray = NDArray[np.float64]
Op = tuple[Literal["drift", "kick"], float]


@dataclass(frozen=True)
class State:
    """Time, positions, velocities, the acceleration at x (or None), force evaluations so far, the member
    laws' internal state (committed at every force evaluation; zeros for elastic laws), and — when a run tracks
    them — each member's largest squared length l² at the end of any step since the recorder last read it (the
    recorder turns it into the largest strain (l − l̄)/l̄: the same bits, the map being monotone), and the energy
    the velocity stages (damping, friction) have removed so far from each DOF [J] (None without them: kept per
    DOF so that both steppers add the same numbers in the same order; the audit sums it), and the integral of
    ∂E/∂t of the drives (load histories, actuators: :mod:`.drives`) so far [J]."""

    t: float
    x: FloatArray
    v: FloatArray
    a: FloatArray | None
    n_force: int
    law_state: FloatArray
    peak: FloatArray | None = None
    damped: FloatArray | None = None
    driven: float = 0.0


Accelerate = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class SplitScheme:
    """A symmetric splitting scheme of the given ``order``."""

    name: str
    order: int
    ops: tuple[Op, ...]

    @property
    def force_evaluations_per_step(self) -> int:
        n, valid = 0, True
        for kind, _ in self.ops * 2:  # two steps: count the steady state
            if kind == "drift":
                valid = False
            elif not valid:
                n, valid = n + 1, True
        return n // 2

    def init(self, t: float, x: FloatArray, v: FloatArray, law_state: FloatArray) -> State:
        return State(t, x.copy(), v.copy(), None, 0, law_state.copy())

    def step(self, s: State, h: float, accel: Accelerate, timed: bool = False,
             place: Callable[[FloatArray, FloatArray, float], None] | None = None) -> State:
        """One step of length h; ``accel(x, law_state) -> (a, trial law_state)``, or with ``timed``
        ``accel(x, law_state, t)`` at the time of the kick (the drifts so far advance it); ``place(x, v, t)`` after
        every drift puts prescribed DOFs where their motion has them."""
        x, v, a, n, ls = s.x.copy(), s.v.copy(), s.a, s.n_force, s.law_state
        t = s.t
        for kind, c in self.ops:
            if kind == "drift":
                x += (c * h) * v
                t += c * h
                if place is not None:
                    place(x, v, t)
                a = None
            else:
                if a is None:
                    a, ls = accel(x, ls, t) if timed else accel(x, ls)  # type: ignore[call-arg]
                    n += 1
                v += (c * h) * a
        return State(s.t + h, x, v, a, n, ls, s.peak, s.damped, s.driven)

    @functools.cached_property
    def stability_limit(self) -> float:
        """Largest h·ω for which the scheme is stable on a harmonic oscillator (computed, not tabulated)."""
        def stable(hw: float) -> bool:
            A = np.eye(2)
            for kind, c in self.ops:  # state (x, v) with ω = 1, h = hw
                M = np.array([[1, c * hw], [0, 1]]) if kind == "drift" else np.array([[1, 0], [-c * hw, 1]])
                A = M @ A
            return abs(np.trace(A)) / 2 < 1 - 1e-12

        grid = np.linspace(1e-3, 6.0, 6000)
        ok = np.array([stable(g) for g in grid])
        first_bad = int(np.argmin(ok)) if not ok.all() else grid.size - 1
        lo, hi = grid[max(first_bad - 1, 0)], grid[first_bad]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        return float(lo)


def _verlet() -> SplitScheme:
    return SplitScheme("verlet", 2, (("kick", 0.5), ("drift", 1.0), ("kick", 0.5)))


def _yoshida4() -> SplitScheme:
    w1 = 1.0 / (2.0 - 2.0 ** (1 / 3))
    w0 = -(2.0 ** (1 / 3)) * w1
    ops: list[Op] = []
    for w in (w1, w0, w1):
        ops += [("kick", 0.5 * w), ("drift", w), ("kick", 0.5 * w)]
    return SplitScheme("yoshida4", 4, tuple(_merge(ops)))


def _pefrl() -> SplitScheme:
    """Omelyan, Mryglod & Folk (2002) position-extended Forest–Ruth-like, 4th order."""
    xi, lam, chi = 0.1786178958448091, -0.2123418310626054, -0.06626458266981849
    ops: list[Op] = [("drift", xi), ("kick", (1 - 2 * lam) / 2), ("drift", chi), ("kick", lam),
                     ("drift", 1 - 2 * (chi + xi)), ("kick", lam), ("drift", chi), ("kick", (1 - 2 * lam) / 2),
                     ("drift", xi)]
    return SplitScheme("pefrl", 4, tuple(ops))


def _merge(ops: Sequence[Op]) -> list[Op]:
    out: list[Op] = []
    for kind, c in ops:
        if out and out[-1][0] == kind:
            out[-1] = (kind, out[-1][1] + c)
        else:
            out.append((kind, c))
    return out


INTEGRATORS: dict[str, SplitScheme] = {s.name: s for s in (_verlet(), _yoshida4(), _pefrl())}
REFERENCE_METHODS = ("RK45", "DOP853")


def get_integrator(name: str | SplitScheme) -> SplitScheme:
    if isinstance(name, SplitScheme):
        return name
    key = name.lower().replace("-", "").replace("_", "")
    aliases = {"velocityverlet": "verlet", "leapfrog": "verlet", "centraldifference": "verlet",
               "yoshida": "yoshida4", "forestruth": "yoshida4"}
    key = aliases.get(key, key)
    if key not in INTEGRATORS:
        raise ValidationError("integrator.method", f"unknown integrator {name!r}; use one of "
                              f"{', '.join([*INTEGRATORS, *REFERENCE_METHODS])}")
    return INTEGRATORS[key]


def _check() -> None:  # the merged Yoshida scheme must keep its drift weights summing to 1
    for s in INTEGRATORS.values():
        assert math.isclose(sum(c for k, c in s.ops if k == "drift"), 1.0, rel_tol=1e-12), s.name
        assert math.isclose(sum(c for k, c in s.ops if k == "kick"), 1.0, rel_tol=1e-12), s.name


_check()
