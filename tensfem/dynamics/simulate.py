"""Explicit time integration: a short loop over a stepper and observers (docs/design.md: ``simulate``).

``simulate`` advances a :mod:`stepper <tensfem.dynamics.steppers>` (numpy or numba behind one interface) to the
next step at which some observer is due, lets every due observer look at the state, and stops when one of them
gives a reason. Observers say when they are next due:

* :class:`Recorder` – the fields a run keeps (positions, velocities, member strains, member energies);
* the energy audit (always on, every ``check_every`` steps): kinetic + stored + dissipated − external work, and
  a stop when its relative drift exceeds ``max_drift``; the guard beside it stops on a crushed member or when
  growing member forces push the step past its stable limit;
* :class:`FrameWriter` (streamed output such as VTU frames), :class:`Checkpointer`, :class:`Progress`.

``simulate`` never raises for a diverging run: it stops, keeps what it has recorded, and says when and why in
``status``/``message`` (NaN or infinite state, energy drift above its threshold, time step above the stable
limit as member forces grow, a member crushed). Invalid input (a requested time step above the critical one
without ``allow_unstable``) is refused with a :class:`~tensfem.errors.ValidationError` before any work.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol, TypedDict, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..assembly import MemberState
from ..errors import ValidationError
from ..loading import NodeRef, node_vectors
from .events import DynamicEvent, EventWatch, TrajectoryEvent
from .integrators import REFERENCE_METHODS, SplitScheme, State, get_integrator
from .model import TrussModel
from .steppers import Stepper, make_stepper
from .timestep import TimeStepEstimate, critical_time_step

log = logging.getLogger(__name__)

__all__ = ["ENERGY_COLUMNS", "FIELDS", "Checkpoint", "Checkpointer", "FrameWriter", "Observer", "Progress", "Recorder",
           "Trajectory", "simulate", "simulate_reference"]

FloatArray = NDArray[np.float64]

FIELDS = ("x", "v", "strain", "member_energy", "law_state", "strain_peak")
# the columns of Trajectory.energy [J]: potential = stored + dissipated − work + contact; dissipated = by the laws
# (yielding) + damping (and friction); work: f(t)·(x − x0) of the loads and gravity; contact: the ground's penalty
# energy; drives: ∫ ∂E/∂t dt of the load histories and actuators (docs/physics.md §13), subtracted from the total
ENERGY_COLUMNS = ("kinetic", "potential", "total", "dissipated", "stored", "damping", "work", "contact", "drives")


# ---------------------------------------------------------------------------- observers
class Observer(Protocol):
    """Something that looks at the state every ``every`` steps (and at the last step); a string it returns
    stops the run with that reason. ``output`` observers count towards the run's ``output_s``."""

    every: int
    output: bool

    def next_due(self, k: int) -> int: ...

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None: ...


def _check_every(every: object, name: str) -> None:
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ValidationError(f"{name}.every", f"must be a positive integer, got {every!r}")


class _Periodic:
    """Due every ``self.every`` steps (a mixin: subclasses declare ``every`` and ``output``)."""

    def next_due(self, k: int) -> int:
        every: int = getattr(self, "every")  # noqa: B009 - declared by the dataclass subclasses
        return (k // every + 1) * every


@dataclass
class Recorder(_Periodic):
    """Record ``fields`` every ``every`` steps, at the start and at the end.

    fields : subset of ``FIELDS``: positions ``x``, velocities ``v``, member ``strain`` (l − l̄)/l̄,
        ``member_energy`` (stored elastic energy of each member), ``law_state`` (the laws' internal state, e.g.
        the permanent elongation of yielding cables), ``strain_peak`` (each member's largest strain at the end of
        any step since the previous frame: extrema at every step, whatever the cadence; the first frame holds the
        initial strain).
    """

    every: int = 100
    fields: tuple[str, ...] = ()
    output: bool = True
    t: list[float] = field(default_factory=list, repr=False)
    frames: dict[str, list[FloatArray]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        _check_every(self.every, "Recorder")
        bad = [f for f in self.fields if f not in FIELDS]
        if bad:
            raise ValidationError("Recorder.fields", f"unknown field {bad[0]!r}; use {', '.join(FIELDS)}")
        self.fields = tuple(self.fields)

    def record(self, model: TrussModel, s: State) -> None:
        self.t.append(s.t)
        st = model.member_state(s.x, s.law_state) if {"strain", "member_energy"} & set(self.fields) else None
        for f in self.fields:
            if f == "x":
                value = s.x.copy()
            elif f == "v":
                value = s.v.copy()
            elif f == "strain":
                value = model.strain(s.x, st)
            elif f == "law_state":
                value = s.law_state.copy()
            elif f == "strain_peak":  # s.peak holds each member's largest squared length since the last frame
                peak = s.peak  # None, or all −inf when no step was taken since the last frame
                value = model.strain(s.x, st) if peak is None or np.isneginf(peak).any() else \
                    model.strain_of_squared(peak)
                if s.peak is not None:
                    s.peak.fill(-np.inf)  # from here on: the steps up to the next frame
            else:
                value = model.member_energy(s.x, st)
            self.frames.setdefault(f, []).append(value)

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        self.record(run.model, s)
        return None


@dataclass
class FrameWriter(_Periodic):
    """Call ``callback(state)`` at step 0, every ``every`` steps and at the last step (streamed output, e.g. VTU
    frames: the final state is always in the series)."""

    every: int
    callback: Callable[[State], None]
    output: bool = True

    def __post_init__(self) -> None:
        _check_every(self.every, "FrameWriter")

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        if k % self.every == 0 or last:
            self.callback(s)
        return None


@dataclass
class Progress(_Periodic):
    """Call ``callback(t)`` every ``every`` steps."""

    every: int
    callback: Callable[[float], None]
    output: bool = False

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        self.callback(s.t)
        return None


@dataclass(frozen=True)
class Checkpoint:
    """Everything a run needs to continue exactly where it was (taken right after an audited step)."""

    k: int
    state: State
    dt: float
    scheme: str
    n_steps_total: int
    record_t: list[float]
    records: dict[str, list[FloatArray]]
    energy_t: list[float]
    energy: list[tuple[float, ...]]
    energy0: float
    energy_drift: float


@dataclass
class Checkpointer(_Periodic):
    """Call ``callback(Checkpoint)`` every ``every`` steps (a multiple of the audit's ``check_every``)."""

    every: int
    callback: Callable[[Checkpoint], None]
    output: bool = False

    def __post_init__(self) -> None:
        _check_every(self.every, "Checkpointer")

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        if not last and k % self.every == 0:
            self.callback(run.checkpoint(k, s))
        return None


@dataclass
class _Crushed(_Periodic):
    """Stops on a member crushed to zero length (in 1D: its nodes crossed)."""

    every: int
    output: bool = False

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        return run.model.check_state(s.x, run.member_state(k, s))


@dataclass
class _Guard(_Periodic):
    """Stops on a step that member-force growth made unstable."""

    every: int
    estimate: TimeStepEstimate
    scheme: SplitScheme
    dt: float
    allow_unstable: bool
    output: bool = False

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        bound0 = self.estimate.omega_bound  # Gershgorin bound at the state the estimate used
        wb = run.model.omega_bound(s.x, run.member_state(k, s))
        omega_now = self.estimate.omega_max * wb / bound0 if bound0 > 0 else wb
        if wb > bound0 and self.dt * omega_now > self.scheme.stability_limit * 1.05 and not self.allow_unstable:
            return (f"member forces grew and dt = {self.dt:.4g} s now exceeds the estimated stable limit "
                    f"{self.scheme.stability_limit / omega_now:.4g} s")
        return None


@dataclass
class _EnergyAudit(_Periodic):
    """The energies of ``ENERGY_COLUMNS`` (kinetic, potential = stored + dissipated − external work + contact,
    total, dissipated by the laws and the damping, and the parts); stops on drift."""

    every: int
    max_drift: float
    x_ref: FloatArray
    output: bool = False
    t: list[float] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)
    energy0: float = math.nan
    drift: float = 0.0
    scale: float = 0.0

    def measure(self, model: TrussModel, s: State, st: MemberState | None = None) -> float:
        st = model.member_state(s.x, s.law_state) if st is None else st
        kin = model.kinetic_energy(s.v)
        stored, yielded, work, contact = model.energy_parts(s.x, self.x_ref, st=st)
        damped = float(np.sum(s.damped)) if s.damped is not None else 0.0
        pot = float(stored + yielded - work) + contact + damped - s.driven
        self.t.append(s.t)
        self.values.append((kin, pot, kin + pot, yielded + damped, stored, damped, work, contact, s.driven))
        return kin + pot

    def __call__(self, run: _Run, k: int, s: State, last: bool) -> str | None:
        e = self.measure(run.model, s, run.member_state(k, s))
        drift = _drift(e, self.energy0, self.scale)
        self.drift = max(self.drift, drift)
        if not math.isfinite(e) or drift > self.max_drift:
            return (f"relative energy drift {drift:.3g} exceeds {self.max_drift:g} (energy blow-up, or a step too "
                    "close to the stability limit)")
        return None


def _drift(total: float, energy0: float, scale: float) -> float:
    """The energy error |E − E0| relative to the larger of |E0| and ``scale`` (:meth:`TrussModel.load_energy_scale`:
    a run that starts at rest and unstretched, E0 = 0, driven by gravity or loads, gets a meaningful ratio)."""
    return abs(total - energy0) / max(abs(energy0), scale, 1e-300)


# ---------------------------------------------------------------------------- result
@dataclass(frozen=True)
class Trajectory:
    """Recorded frames, the energy audit and the counters of one run.

    ``t`` are the record times of ``x``, ``v``, ``strain`` and ``member_energy`` (None when not recorded), shape
    (n_frames, ...); ``energy`` (n_audits, 8) holds the energies of ``ENERGY_COLUMNS`` [J] at ``t_energy``:
    kinetic, potential (stored + dissipated − external work + contact), total, dissipated (by the laws and the
    damping), then the parts stored, damping, work and contact. ``status`` as scipy's ``solve_ivp``: 0 reached
    ``t_end``, 1 a terminal event (the last frame and audit are the located state), −1 stopped early (see ``message``);
    ``success`` is ``status >= 0``. ``events``: every event that happened, located (:mod:`.events`).
    """

    t: FloatArray = field(default_factory=lambda: np.zeros(0))
    x: FloatArray | None = None
    v: FloatArray | None = None
    strain: FloatArray | None = None
    member_energy: FloatArray | None = None
    law_states: FloatArray | None = None
    strain_peak: FloatArray | None = None
    t_energy: FloatArray = field(default_factory=lambda: np.zeros(0))
    energy: FloatArray = field(default_factory=lambda: np.zeros((0, len(ENERGY_COLUMNS))))
    status: int = 0
    message: str = ""
    n_steps: int = 0
    n_force: int = 0
    dt: float = math.nan
    wall_s: float = 0.0
    energy0: float = math.nan
    energy_drift: float = 0.0
    timestep: TimeStepEstimate | None = None
    method: str = ""
    backend: str = ""
    output_s: float = 0.0  # part of wall_s spent in output observers
    law_state: FloatArray | None = None
    events: tuple[TrajectoryEvent, ...] = ()

    @property
    def success(self) -> bool:
        return self.status >= 0

    def recorded(self, name: str) -> FloatArray:
        """A recorded field by name (a clear error when the run did not record it)."""
        value = getattr(self, "law_states" if name == "law_state" else name, None) if name in FIELDS else None
        if value is None:
            raise ValidationError("Trajectory", f"field {name!r} was not recorded")
        return value  # type: ignore[no-any-return]


# ---------------------------------------------------------------------------- the loop
@dataclass
class _Run:
    """What the observers of one run share."""

    model: TrussModel
    scheme: SplitScheme
    dt: float
    n_steps: int
    recorder: Recorder
    audit: _EnergyAudit
    _state_at: tuple[int, MemberState | None] = (-1, None)

    def member_state(self, k: int, s: State) -> MemberState:
        """The member state at step k, computed once for all the observers due at k."""
        st = self._state_at[1]
        if self._state_at[0] != k or st is None:
            st = self.model.member_state(s.x, s.law_state)
            self._state_at = (k, st)
        return st

    def checkpoint(self, k: int, s: State) -> Checkpoint:
        rec = self.recorder
        return Checkpoint(k, _copy(s),
                          self.dt, self.scheme.name, self.n_steps, list(rec.t),
                          {f: list(v) for f, v in rec.frames.items()}, list(self.audit.t), list(self.audit.values),
                          self.audit.energy0, self.audit.drift)


def _validate(model: TrussModel, x0: ArrayLike, v0: ArrayLike | None, t_end: float, safety: float,
              impacts: Mapping[NodeRef, ArrayLike] | None = None) -> tuple[FloatArray, FloatArray]:
    x = np.array(x0, dtype=np.float64)
    v = np.zeros(model.shape) if v0 is None else np.array(v0, dtype=np.float64)
    if impacts is not None and v.shape == model.shape:
        v = v + node_vectors(model.structure, impacts, "impacts")
    if x.shape != model.shape or v.shape != model.shape:
        raise ValidationError("x0/v0", f"expected shape {model.shape}, got {x.shape} and {v.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValidationError("x0/v0", "initial state has non-finite values")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValidationError("t_end", f"must be positive and finite, got {t_end!r}")
    if not 0 < safety <= 1:
        raise ValidationError("safety", f"must lie in (0, 1], got {safety!r}")
    return x, np.where(model.structure.fixed, 0.0, v)


def _bounded_steps(t_end: float, h: float, max_steps: int) -> int:
    """The step count, refused above ``max_steps`` before any work starts (a huge t_end or a tiny dt)."""
    n = t_end / h
    if not math.isfinite(n) or n > max_steps:
        raise ValidationError("t_end", f"{t_end:.4g} s in steps of {h:.4g} s is {n:.3g} steps, more than "
                                       f"max_steps = {max_steps:.3g}; shorten t_end, or raise max_steps")
    return math.ceil(n - 1e-9)


def _check_memory(model: TrussModel, record: Recorder | None, n_steps: int) -> None:
    """Refuse, before it starts, a run whose recorded frames would not fit in this machine's memory."""
    if record is None or not record.fields:
        return
    s = model.structure
    per_node = {"x", "v"}
    frame = sum(8 * (s.n_nodes * s.dim if f in per_node else s.n_members) for f in record.fields)
    need = (n_steps // record.every + 2) * frame
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return
    if need > 0.8 * have:
        raise ValidationError("record.every", f"{n_steps // record.every + 2} recorded frames of {frame} bytes "
                                              f"need {need / 2**30:.3g} GiB, more than this machine's "
                                              f"{have / 2**30:.3g} GiB allow; record less often or fewer fields")


def _time_step(est: TimeStepEstimate, scheme: SplitScheme, dt: float | None, safety: float,
               allow_unstable: bool) -> float:
    if dt is None:
        if not math.isfinite(est.critical):
            raise ValidationError("dt", "the structure has no stiffness at the start; give dt explicitly")
        dt = safety * est.critical
    if not (math.isfinite(dt) and dt > 0):
        raise ValidationError("dt", f"must be positive and finite, got {dt!r}")
    if dt > est.critical * (1 + 1e-9) and not allow_unstable:
        raise ValidationError("dt", f"{dt:.4g} s exceeds the critical time step {est.critical:.4g} s of "
                                    f"{scheme.name} (ω_max = {est.omega_max:.4g} rad/s by {est.method}); "
                                    "lower it or pass allow_unstable=True")
    return dt


def _check_resumed_state(run: _Run, ck: Checkpoint) -> None:
    """A checkpoint's state must be of this model, at the time its step says, with finite values and energies (a
    damaged or edited checkpoint is refused, never resumed into a result that differs from the uninterrupted
    run's)."""
    s, model = ck.state, run.model
    n = model.structure.law_set.state_size
    problems = []
    if s.x.shape != model.shape or s.v.shape != model.shape:
        problems.append(f"state of shape {s.x.shape}, the model's is {model.shape}")
    elif not (np.all(np.isfinite(s.x)) and np.all(np.isfinite(s.v))):
        problems.append("non-finite positions or velocities")
    if s.law_state.shape != (n,) or not np.all(np.isfinite(s.law_state)):
        problems.append(f"a law state that is not {n} finite numbers")
    if not (math.isfinite(s.t) and abs(s.t - ck.k * run.dt) <= 1e-6 * max(abs(s.t), run.dt)):
        problems.append(f"t = {s.t!r} s at step {ck.k} of {run.dt:.6g} s")
    energies = np.array([ck.energy0, ck.energy_drift, *np.ravel(ck.energy)], dtype=float)
    if not np.all(np.isfinite(energies)) or ck.energy_drift < 0:
        problems.append("non-finite or negative energies")
    if problems:
        raise ValidationError("resume", "the checkpoint is damaged: " + "; ".join(problems))


def _resume(run: _Run, ck: Checkpoint) -> State:
    if ck.dt != run.dt or ck.scheme != run.scheme.name or ck.n_steps_total != run.n_steps:
        raise ValidationError("resume", f"the checkpoint (dt {ck.dt:.6g}, {ck.scheme}, {ck.n_steps_total} steps) is "
                                        f"not of this run (dt {run.dt:.6g}, {run.scheme.name}, {run.n_steps} steps)")
    _check_resumed_state(run, ck)
    run.model.set_time(ck.state.t)
    rec, audit = run.recorder, run.audit
    rec.t, rec.frames = list(ck.record_t), {f: list(v) for f, v in ck.records.items()}
    audit.t, audit.values = list(ck.energy_t), list(ck.energy)
    audit.energy0, audit.drift = ck.energy0, ck.energy_drift
    return _copy(ck.state)


def _copy(s: State) -> State:
    """A state that shares no array with ``s``."""
    return replace(s, x=s.x.copy(), v=s.v.copy(), a=None if s.a is None else s.a.copy(), law_state=s.law_state.copy(),
                   peak=None if s.peak is None else s.peak.copy(), damped=None if s.damped is None else s.damped.copy())


def _loop(run: _Run, stepper: Stepper, s: State, k: int, t_end: float, observers: Sequence[Observer]
          ) -> tuple[State, int, str, float]:
    """Advance to the next due step, let the due observers look; returns the state, step, stop reason, output s."""
    output_s = 0.0
    while k < run.n_steps:
        nxt = min([o.next_due(k) for o in observers] + [run.n_steps - 1]) if k < run.n_steps - 1 else run.n_steps
        if nxt == run.n_steps:  # the last step lands exactly on t_end
            s = stepper.advance(s, 1, min(run.dt, t_end - s.t))
        else:
            s = stepper.advance(s, nxt - k, run.dt)
        k = nxt
        last = k == run.n_steps
        due = [o for o in observers if last or k % o.every == 0]
        if not due:
            continue
        if not (np.all(np.isfinite(s.x)) and np.all(np.isfinite(s.v))):
            return s, k, "non-finite state (NaN/inf)", output_s
        for o in due:
            t0 = time.perf_counter()
            reason = o(run, k, s, last)
            if o.output:
                output_s += time.perf_counter() - t0
            if reason is not None:
                return s, k, reason, output_s
    return s, k, "", output_s


def simulate(model: TrussModel, x0: ArrayLike, v0: ArrayLike | None, t_end: float, *,
             integrator: str | SplitScheme = "pefrl", dt: float | None = None, safety: float = 0.2,
             allow_unstable: bool = False, record: Recorder | None = None, observers: Sequence[Observer] = (),
             max_drift: float = 0.5, check_every: int = 100, resume: Checkpoint | None = None,
             backend: str = "auto", max_steps: int = 10**9,
             impacts: Mapping[NodeRef, ArrayLike] | None = None, events: Sequence[DynamicEvent] = ()) -> Trajectory:
    """Integrate M ẍ = f_ext − f_int(x) from (x0, v0) to ``t_end``.

    Parameters
    ----------
    model : TrussModel
    x0, v0 : (n_nodes, dim) initial positions [m] and velocities [m/s] (v0 None: at rest, but for ``impacts``)
    t_end : end time [s]
    integrator : "verlet", "yoshida4", "pefrl" (default: fourth order, the accurate scheme; docs/physics.md) or a
        SplitScheme
    dt : time step [s]; default ``safety`` × the critical step
    safety : fraction of the scheme's own critical step used when ``dt`` is None (default 0.2, the lattices'
        value; the beams' step study in benchmarks/ shows how the energy error grows with it). A scene's
        ``[integrator]`` has the same defaults (tests/test_defaults.py)
    allow_unstable : run a ``dt`` above the critical step instead of refusing it
    record : what to record and how often (:class:`Recorder`); default: nothing but the energy audit. The run
        records into a recorder of its own (two runs given one Recorder never mix their frames) and, at the end,
        leaves its frames in ``record`` too (``record.t``, ``record.frames``), as in the Trajectory
    observers : more observers (:class:`FrameWriter`, :class:`Checkpointer`, :class:`Progress`, your own)
    max_drift : stop when the relative energy error exceeds this (energy blow-up): abs(E − E0) over the larger of
        abs(E0) and the work scale of the constant loads (``TrussModel.load_energy_scale``: a run from rest under
        gravity has E0 = 0); a symplectic run keeps it bounded, typically far below the default
    check_every : steps between the energy audit and the stability checks
    resume : a :class:`Checkpoint` of this very run (same model, x0, v0 and settings) to continue from; the
        continued run's results equal the uninterrupted run's bit for bit
    backend : "numpy" (reference), "numba" (fused kernel, the same bits), "numba-parallel" (threaded, the same
        bits) or "auto" (the default: numba when installed and the model's laws are the kernel's own, threaded on
        large structures, numpy otherwise; see ``make_stepper``)
    max_steps : refuse a run of more steps than this before it starts (a huge ``t_end`` or a tiny ``dt``); a
        run whose recorded frames would not fit in memory is refused too
    impacts : {node set name or indices: velocity per node [m/s]} added to ``v0``, e.g. ``{"impact": [5.0, 0.0]}``
        (:mod:`tensfem.loading`: the nodes a scene's ``[impact]`` strikes)
    events : event functions of the state (:mod:`.events`), evaluated after every step and located inside it; a
        terminal one ends the run at the located state (status 1)

    Returns
    -------
    Trajectory
    """
    scheme = get_integrator(integrator)
    _check_forward(model, scheme)
    x, v = _validate(model, x0, v0, t_end, safety, impacts)
    _check_every(check_every, "check")
    est = critical_time_step(model, x, scheme)
    h = _time_step(est, scheme, dt, safety, allow_unstable)
    n_steps = _bounded_steps(t_end, h, max_steps)
    _check_memory(model, record, n_steps)
    _check_checkpointers(observers, check_every)
    # a fresh recorder of the given cadence and fields (a Recorder passed to two runs must not mix them)
    recorder = Recorder(record.every, record.fields) if record is not None else Recorder(every=max(n_steps, 1))
    run = _Run(model, scheme, h, n_steps, recorder, _EnergyAudit(check_every, max_drift, x.copy(),
                                                                  scale=model.load_energy_scale()))
    stepper = make_stepper(model, scheme, backend)
    if model.is_driven:  # the drives' work is measured from the run's start
        stepper.x_ref = x.copy()
    s, k = _first_state(run, stepper, x, v, observers, resume)
    watch = EventWatch(events, model, lambda st, dt_: stepper.advance(st, 1, dt_), s) if events else None
    all_obs: list[Observer] = [_Guard(check_every, est, scheme, h, allow_unstable), *([watch] if watch else []), *[
        o for o in observers if isinstance(o, FrameWriter)], recorder, run.audit, _Crushed(check_every),
        *[o for o in observers if not isinstance(o, FrameWriter)]]
    log.info("simulate: %s, dt = %.4g s (%.3g × the critical %.4g s by %s), %d steps from step %d, backend %s, "
             "%d members", scheme.name, h, h / est.critical, est.critical, est.method, n_steps, k, stepper.name,
             model.structure.n_members)
    stepper.load()  # outside the timed loop: a one-off cost, not the loop's
    t0 = time.perf_counter()
    s, k, reason, output_s = _loop(run, stepper, s, k, t_end, all_obs)
    wall_s = time.perf_counter() - t0
    if watch is not None and watch.stopped_at is not None:  # the run ends at the located terminal event
        s = _final_state(run, watch.stopped_at, observers)
    if record is not None:  # the caller's recorder ends holding this run's frames (an earlier run's replaced)
        record.t, record.frames = recorder.t, recorder.frames
    traj = _trajectory(run, s, k, reason, est, stepper.name, wall_s, output_s,
                       tuple(watch.found) if watch is not None else (), watch is not None and watch.stopped_at
                       is not None)
    log.info("simulate: %s; %.3g s, %.3g member force evaluations per second, output %.1f %%", traj.message,
             traj.wall_s, traj.n_force * model.structure.n_members / max(traj.wall_s, 1e-300),
             100 * output_s / max(traj.wall_s, 1e-300))
    return traj


def _check_forward(model: TrussModel, scheme: SplitScheme) -> None:
    """Pulleys with friction slip by the history of each force evaluation: a scheme with a backward drift inside
    its step (pefrl, yoshida4) would slip them back and forth every step (docs/physics.md §15)."""
    if model.assembler.capstan is not None and any(kind == "drift" and c < 0 for kind, c in scheme.ops):
        raise ValidationError("integrator", f"{scheme.name} drifts backwards inside its step, which would slip the "
                                            "pulleys with friction back and forth: use verlet")


def _check_checkpointers(observers: Sequence[Observer], check_every: int) -> None:
    for o in observers:
        if isinstance(o, Checkpointer) and o.every % check_every:
            raise ValidationError("checkpoint_every", f"must be a positive multiple of check_every = {check_every}, "
                                                      f"got {o.every}")


def _first_state(run: _Run, stepper: Stepper, x: FloatArray, v: FloatArray, observers: Sequence[Observer],
                 resume: Checkpoint | None) -> tuple[State, int]:
    """The state and step the loop starts from: the initial state, recorded, audited and framed, or the
    checkpoint's."""
    if resume is not None:
        return _resume(run, resume), resume.k
    model = run.model
    model.set_time(0.0)
    s = stepper.init(x, v, model.initial_law_state())
    if model.has_velocity_stage:  # the energy the damping and friction remove, per DOF
        s = replace(s, damped=np.zeros(model.shape))
    if "strain_peak" in run.recorder.fields:  # track each member's largest strain at every step
        s = replace(s, peak=model.squared_lengths(x))
    run.audit.energy0 = run.audit.measure(model, s)
    run.recorder.record(model, s)
    for o in observers:
        if isinstance(o, FrameWriter):
            o.callback(s)
    return s, 0


def _final_state(run: _Run, s: State, observers: Sequence[Observer]) -> State:
    """A located terminal event's state becomes the run's last frame, audit and VTU frame."""
    run.recorder.record(run.model, s)
    run.audit.measure(run.model, s)
    for o in observers:
        if isinstance(o, FrameWriter):
            o.callback(s)
    return s


class _Frames(TypedDict, total=False):
    """The recorded frames' arrays, by the :class:`Trajectory` field each fills."""

    x: FloatArray
    v: FloatArray
    strain: FloatArray
    member_energy: FloatArray
    law_states: FloatArray
    strain_peak: FloatArray


def _arrays(rec: Recorder) -> _Frames:
    return cast(_Frames, {("law_states" if f == "law_state" else f): np.array(rec.frames[f]) for f in rec.fields
                          if rec.frames.get(f)})


def _trajectory(run: _Run, s: State, k: int, reason: str, est: TimeStepEstimate, backend: str, wall_s: float,
                output_s: float, events: tuple[TrajectoryEvent, ...], terminal: bool) -> Trajectory:
    rec = run.recorder
    if terminal:
        status, message = 1, f"{reason} (step {k})"
    elif reason:
        status, message = -1, f"stopped at t = {s.t:.6g} s (step {k}): {reason}"
    else:
        status, message = 0, f"reached t = {s.t:.6g} s in {k} steps of {run.dt:.4g} s ({run.scheme.name})"
    return Trajectory(t=np.array(rec.t), **_arrays(rec), t_energy=np.array(run.audit.t),
                      energy=np.array(run.audit.values).reshape(-1, len(ENERGY_COLUMNS)), status=status,
                      message=message, n_steps=k, n_force=s.n_force, dt=run.dt, wall_s=wall_s,
                      energy0=run.audit.energy0,
                      energy_drift=run.audit.drift, timestep=est, method=run.scheme.name, backend=backend,
                      output_s=output_s, law_state=s.law_state, events=events)


def simulate_reference(model: TrussModel, x0: ArrayLike, v0: ArrayLike, t_end: float, *, method: str = "RK45",
                       rtol: float = 1e-6, atol: float | None = None, t_eval: ArrayLike | None = None,
                       fields: Sequence[str] = ("x",)) -> Trajectory:
    """scipy ``solve_ivp`` (RK45 is MATLAB's ode45 analogue, or DOP853) on the same force routine, with the
    damping and friction forces (:meth:`TrussModel.damping_force`) in the right-hand side and the energy they
    remove integrated beside the state (one more component, ∫ −v·f_d dt).

    Elastic laws only (an internal law state would need committing at accepted steps, which scipy does not
    expose).
    """
    from scipy.integrate import solve_ivp

    if method not in REFERENCE_METHODS:
        raise ValidationError("method", f"unknown reference method {method!r}; use {', '.join(REFERENCE_METHODS)}")
    if model.has_law_state:
        raise ValidationError("method", f"{method} cannot integrate laws with an internal state (yielding cables)")
    x, v = _validate(model, x0, v0, t_end, 1.0)
    n = x.size
    shape = model.shape

    damped = model.has_velocity_stage

    def rhs(_t: float, y: FloatArray) -> FloatArray:
        xs, vs = y[:n].reshape(shape), y[n:2 * n].reshape(shape)
        f = model.force(xs)
        if not damped:
            return np.concatenate([y[n:2 * n], (model.inv_mass * f).ravel(), [0.0]])
        fd = model.damping_force(xs, vs)
        return np.concatenate([y[n:2 * n], (model.inv_mass * (f + fd)).ravel(), [-float(np.sum(vs * fd))]])

    scale = float(np.abs(x).max()) or 1.0
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([x.ravel(), v.ravel(), [0.0]]), method=method, rtol=rtol,
                    atol=rtol * scale if atol is None else atol, t_eval=None if t_eval is None else np.asarray(t_eval))
    wall = time.perf_counter() - t0
    rec = Recorder(every=1, fields=tuple(fields))
    audit = _EnergyAudit(1, math.inf, x)
    law0 = model.initial_law_state()
    for i, t in enumerate(sol.t):
        s = State(float(t), sol.y[:n, i].reshape(shape), sol.y[n:2 * n, i].reshape(shape), None, 0, law0,
                  damped=sol.y[2 * n, i:i + 1].copy())
        rec.record(model, s)
        audit.measure(model, s)
    e = np.array(audit.values).reshape(-1, len(ENERGY_COLUMNS))
    return Trajectory(t=np.array(rec.t), **_arrays(rec), t_energy=np.array(audit.t), energy=e,
                      status=0 if sol.success else -1, message=sol.message, n_steps=int(sol.t.size - 1),
                      n_force=int(sol.nfev), wall_s=wall, energy0=float(e[0, 2]) if e.size else math.nan,
                      energy_drift=max(_drift(row[2], float(e[0, 2]), model.load_energy_scale()) for row in e)
                      if e.size else 0.0,
                      method=method, backend="numpy")
