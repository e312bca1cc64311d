"""A schedule of the load factor: load, unload, reload (docs/physics.md §13).

``trace_schedule(problem, [0, 1, 0.2, 1.5], step)`` takes λ through the listed values in turn. Each leg from a to
b is a path of its own, traced by load control from the end of the previous leg (its positions and the laws'
committed state: yielding cables keep their permanent elongation): the load already reached, a f_ref, becomes a
dead load, the leg's live load is (b − a) f_ref, and its prescribed pattern (b − a) d_ref, so a prescribed
displacement reverses when b < a. The legs are joined into one :class:`~.path.EquilibriumPath` whose load
factor is the schedule's λ, with every event at its place on the joined path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import cast

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from .controllers import LoadControl
from .events import Event, PathEvent
from .path import EquilibriumPath, trace_path
from .problem import StaticProblem

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: a path's progress callback: (step, λ)
Progress = Callable[[int, float], None]

__all__ = ["trace_schedule"]


def _check(schedule: Sequence[float], step: float) -> list[float]:
    values = [float(v) for v in schedule]
    if len(values) < 2 or values[0] != 0.0:
        raise ValidationError("schedule", f"must start at 0 and name at least one more load factor, got {values}")
    if not all(math.isfinite(v) for v in values):
        raise ValidationError("schedule", f"must hold finite load factors, got {values}")
    same = [i for i in range(1, len(values)) if values[i] == values[i - 1]]
    if same:
        raise ValidationError("schedule", f"entry {same[0] + 1} repeats the load factor before it ({values[same[0]]})")
    if not (math.isfinite(step) and step > 0):
        raise ValidationError("schedule step", f"must be positive and finite, got {step!r}")
    return values


def _leg(problem: StaticProblem, a: float, b: float, x0: FloatArray, law_state: FloatArray | None) -> StaticProblem:
    """The leg from λ = a to λ = b as a problem of its own, λ_leg ∈ [0, 1]. An actuation starts the leg from the
    rest lengths of λ = a, l̄ (1 + a α), and drives them on by (b − a) α/(1 + a α): l̄ (1 + (a + (b − a) λ_leg) α)."""
    leg = replace(problem, load=(b - a) * problem.load, prescribed=(b - a) * problem.prescribed,
                  dead_load=problem.dead_load + a * problem.load, x0=x0, law_state=law_state)
    if problem.actuation is None:
        return leg
    start = 1.0 + a * problem.actuation
    s = problem.structure
    return replace(leg, structure=s.replace(rest_length=s.rest_length * start),
                   actuation=(b - a) * problem.actuation / start)


def trace_schedule(problem: StaticProblem, schedule: Sequence[float], step: float, *,
                   events: Sequence[Event] = (), max_steps: int = 1000, **options: object) -> EquilibriumPath:
    """Trace λ through ``schedule`` (0, then the load factors to reach in turn) by load control in steps of
    ``step`` (in λ; cut back where Newton needs it, never larger). ``options`` go to :func:`~.path.trace_path`
    for every leg (``solver``, ``rtol``, ``stability``, …); ``events`` are watched on every leg. The trace stops
    at the first leg that does not reach its end (a limit point load control cannot pass, a terminal event), with
    its message."""
    values = _check(schedule, step)
    legs: list[tuple[float, float, EquilibriumPath]] = []
    x0, law_state = problem.x0, problem.law_state
    progress = cast("Progress | None", options.pop("progress", None))
    for a, b in zip(values, values[1:], strict=False):
        leg = _leg(problem, a, b, x0, law_state)
        h = step / abs(b - a)  # the leg's λ runs 0 → 1: steps of ``step`` in the schedule's λ, never larger
        told = _told(progress, a, b)  # the progress callback gets the schedule's λ, not the leg's
        path = trace_path(leg, LoadControl(step=h, max_step=h), lam_max=1.0, events=events, max_steps=max_steps,
                          progress=told, **options)  # type: ignore[arg-type]  # (trace_path checks them)
        legs.append((a, b, path))
        if path.status != 0 or not path.n_points or abs(path.load_factor[-1] - 1.0) > 1e-9:
            break
        x0 = path.x[-1]
        law_state = path.law_state[-1] if path.law_state is not None else None
    return _joined(legs, values)


def _told(progress: Progress | None, a: float, b: float) -> Progress | None:
    if progress is None:
        return None
    return lambda k, lam: progress(k, a + (b - a) * lam)


def _joined(legs: list[tuple[float, float, EquilibriumPath]], values: list[float]) -> EquilibriumPath:
    """The legs as one path: each leg's first point (the previous leg's last) dropped, λ mapped to the schedule's;
    a leg that stopped before its first point (its start no equilibrium) adds none, only its message."""
    traced = [leg for leg in legs if leg[2].n_points]
    if not traced:
        return legs[0][2]
    keep = [slice(None)] + [slice(1, None)] * (len(traced) - 1)

    def cat(name: str) -> FloatArray:
        parts = [getattr(p, name) for _, _, p in traced]
        return np.concatenate([v[k] for v, k in zip(parts, keep, strict=True)])

    lam = np.concatenate([a + (b - a) * p.load_factor[k] for (a, b, p), k in zip(traced, keep, strict=True)])
    last = legs[-1][2]
    done = len(legs) == len(values) - 1 and last.status == 0
    message = (f"went through the schedule {values} in {len(legs)} legs" if done else
               f"leg {len(legs)} of {len(values) - 1} (λ {legs[-1][0]:g} → {legs[-1][1]:g}): {last.message}")
    note = " (no stability analysis: "
    if done and note in last.message:  # friction at pulleys: said once, for the whole schedule
        message += note + last.message.split(note, 1)[1]
    return EquilibriumPath(lam, cat("x"), cat("reactions"), cat("member_force"), cast("IntArray", cat("iterations")),
                           cat("lowest_eigenvalue"), cast("IntArray", cat("negative_pivots")),
                           None if traced[0][2].law_state is None else cat("law_state"), _events(traced),
                           0 if done else (last.status if last.status != 0 else -1), message,
                           sum(p.n_factorizations for _, _, p in legs), sum(p.n_rejected for _, _, p in legs),
                           sum(p.wall_s for _, _, p in legs), _by_method(legs))


def _events(legs: list[tuple[float, float, EquilibriumPath]]) -> tuple[PathEvent, ...]:
    """Every leg's events at their step of the joined path and their load factor of the schedule."""
    out, offset = [], 0
    for i, (a, b, p) in enumerate(legs):
        shift = offset - (0 if i == 0 else 1)  # a leg's point k ≥ 1 is the joined path's offset + k − 1
        out += [replace(e, step=int(e.step + shift), load_factor=a + (b - a) * e.load_factor) for e in p.events]
        offset += p.n_points - (0 if i == 0 else 1)
    return tuple(out)


def _by_method(legs: list[tuple[float, float, EquilibriumPath]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for _, _, p in legs:
        for k, v in p.factorizations_by_method.items():
            out[k] = out.get(k, 0) + v
    return out
