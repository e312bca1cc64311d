"""Explicit time integration with energy audit, observers and clean stops (DESIGN.md: `simulate`).

``simulate`` never raises for a diverging run: it stops, keeps what it has recorded, and says when and why in
``status``/``message`` (NaN or infinite state, energy drift above its threshold, time step above the stable
limit as member forces grow). Invalid input (a requested time step above the critical one without
``allow_unstable``) is refused with a :class:`~tensfem.errors.ValidationError` before any work.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError
from .integrators import REFERENCE_METHODS, SplitScheme, State, get_integrator
from .model import Model
from .timestep import TimeStepEstimate, critical_time_step

__all__ = ["FIELDS", "Checkpoint", "Observer", "Trajectory", "simulate", "simulate_reference"]

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

FIELDS = ("x", "v", "strain", "member_energy", "energy")


@dataclass(frozen=True)
class Observer:
    """Record ``fields`` every ``every`` steps (and at the start and the end).

    fields : subset of ``FIELDS``: positions ``x``, velocities ``v``, member ``strain``, ``member_energy``
        (elastic, per member), ``energy`` (kinetic, potential, total).
    """

    every: int = 100
    fields: tuple[str, ...] = ("energy",)

    def __post_init__(self) -> None:
        if not isinstance(self.every, int) or self.every < 1:
            raise ValidationError("Observer.every", f"must be a positive integer, got {self.every!r}")
        bad = [f for f in self.fields if f not in FIELDS]
        if bad:
            raise ValidationError("Observer.fields", f"unknown field {bad[0]!r}; use {', '.join(FIELDS)}")


@dataclass(frozen=True)
class Checkpoint:
    """Everything a run needs to continue exactly where it was (taken right after a recorded step)."""

    k: int
    t: float
    x: FloatArray
    v: FloatArray
    a: FloatArray | None
    n_force: int
    dt: float
    scheme: str
    n_steps_total: int
    data: dict[str, list[Any]]
    times: dict[str, list[float]]
    energy0: float
    energy_drift: float


@dataclass
class Trajectory:
    """Recorded frames and counters of one run. ``status``: 0 finished, −1 stopped early (see message).

    Each field has its own record times (``times[name]``); ``t`` are those of the energy audit.
    """

    data: dict[str, list[Any]] = field(default_factory=dict)
    times: dict[str, list[float]] = field(default_factory=dict)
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
    output_s: float = 0.0  # part of wall_s spent recording fields and in on_frame callbacks

    @property
    def t(self) -> list[float]:
        return self.times.get("energy", [])

    def array(self, name: str) -> NDArray[Any]:
        return np.array(self.data[name])

    def time(self, name: str) -> NDArray[np.float64]:
        return np.array(self.times[name])


def _record(traj: Trajectory, model: Model, t: float, x: FloatArray, v: FloatArray, x_ref: FloatArray,
            fields: Sequence[str]) -> float | None:
    st = model.member_state(x) if any(f in fields for f in ("strain", "member_energy", "energy")) else None
    me = model.member_energy(x, st) if any(f in fields for f in ("member_energy", "energy")) else None
    total = None
    for f in fields:
        if f == "x":
            value: Any = x.copy()
        elif f == "v":
            value = v.copy()
        elif f == "strain":
            value = model.strain(x, st)
        elif f == "member_energy":
            value = me
        else:
            kin = model.kinetic_energy(v)
            pot = model.potential_energy(x, x_ref, me)
            total = kin + pot
            value = (kin, pot, total)
        traj.data.setdefault(f, []).append(value)
        traj.times.setdefault(f, []).append(t)
    return total


def simulate(model: Model, x0: ArrayLike, v0: ArrayLike, t_end: float, *, integrator: str | SplitScheme = "verlet",
             dt: float | None = None, safety: float = 0.5, allow_unstable: bool = False,
             observers: Sequence[Observer] = (Observer(),), max_drift: float = 0.5, check_every: int = 100,
             progress: Callable[[float], None] | None = None,
             on_frame: tuple[int, Callable[[float, FloatArray, FloatArray], None]] | None = None,
             checkpoint: tuple[int, Callable[[Checkpoint], None]] | None = None,
             resume: Checkpoint | None = None, backend: str = "numpy") -> Trajectory:
    """Integrate M ẍ = f_ext − f_int(x) from (x0, v0) to ``t_end``.

    Parameters
    ----------
    model : TrussModel or ChainModel
    x0, v0 : (n_nodes, dim) initial positions [m] and velocities [m/s]
    t_end : end time [s]
    integrator : "verlet", "yoshida4", "pefrl" or a SplitScheme
    dt : time step [s]; default ``safety`` × the critical step
    safety : fraction of the critical step used when ``dt`` is None
    allow_unstable : run a ``dt`` above the critical step instead of refusing it
    observers : what to record and how often; energy is always audited at ``check_every``
    max_drift : stop when the relative energy error |E − E0| / |E0| exceeds this (energy blow-up); a
        symplectic run keeps it bounded, typically far below the default
    check_every : steps between NaN / energy / stability checks
    checkpoint : ``(every, callback)``: ``callback(Checkpoint)`` every ``every`` steps, to save the run
    resume : a :class:`Checkpoint` of this very run (same model, x0, v0 and settings) to continue from; the
        continued run's results equal the uninterrupted run's bit for bit
    backend : "numpy" (reference), "numba" (fused kernel of :mod:`tensfem.dynamics.fused` for TrussModel and
        ChainModel; bit-identical to numpy), "numba-parallel" (threaded, TrussModel only, also identical) or
        "auto" (numba when installed and the model is one of those two)
    on_frame : ``(every, callback)``: ``callback(t, x, v)`` at step 0 and every ``every`` steps (streamed output,
        e.g. VTU frames), only for finite states

    Returns
    -------
    Trajectory
    """
    scheme = get_integrator(integrator)
    x = np.array(x0, dtype=np.float64)
    v = np.array(v0, dtype=np.float64)
    if x.shape != model.shape or v.shape != model.shape:
        raise ValidationError("x0/v0", f"expected shape {model.shape}, got {x.shape} and {v.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValidationError("x0/v0", "initial state has non-finite values")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValidationError("t_end", f"must be positive and finite, got {t_end!r}")
    if not 0 < safety <= 1:
        raise ValidationError("safety", f"must lie in (0, 1], got {safety!r}")
    v = np.where(model.structure.fixed, 0.0, v)
    est = critical_time_step(model, x, scheme)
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
    traj = Trajectory(dt=dt, timestep=est, method=scheme.name)
    n_steps = math.ceil(t_end / dt - 1e-9)
    fields = sorted({f for o in observers for f in o.fields} | {"energy"}, key=FIELDS.index)
    cadences = [(o.every, set(o.fields)) for o in observers]
    x_ref = x.copy()
    bound0 = est.omega_bound  # Gershgorin bound at the state the estimate used
    accel = model.acceleration
    frame_every, frame_cb = on_frame if on_frame is not None else (0, None)
    ckpt_every, ckpt_cb = checkpoint if checkpoint is not None else (0, None)
    if ckpt_cb is not None and (ckpt_every < 1 or ckpt_every % check_every):
        raise ValidationError("checkpoint_every", f"must be a positive multiple of check_every = {check_every}, "
                                                  f"got {ckpt_every}")
    if resume is None:
        e0 = _record(traj, model, 0.0, x, v, x_ref, fields)
        assert e0 is not None
        traj.energy0 = e0
        state: State = scheme.init(0.0, x, v)
        if frame_cb is not None:
            frame_cb(0.0, x, v)
        k = 0
    else:
        if resume.dt != dt or resume.scheme != scheme.name or resume.n_steps_total != n_steps:
            raise ValidationError("resume", f"the checkpoint (dt {resume.dt:.6g}, {resume.scheme}, "
                                            f"{resume.n_steps_total} steps) is not of this run (dt {dt:.6g}, "
                                            f"{scheme.name}, {n_steps} steps)")
        state = State(resume.t, resume.x.copy(), resume.v.copy(),
                      None if resume.a is None else resume.a.copy(), resume.n_force)
        k = resume.k
        traj.data = {f: list(vals) for f, vals in resume.data.items()}
        traj.times = {f: list(vals) for f, vals in resume.times.items()}
        traj.energy0, traj.energy_drift = resume.energy0, resume.energy_drift
    e0 = traj.energy0
    escale = max(abs(e0), 1e-300)
    fused = _fused_stepper(model, scheme, backend)
    periods = [e for e in ([every for every, _ in cadences] + [check_every, frame_every, ckpt_every]) if e > 0]
    t0 = time.perf_counter()
    while k < n_steps:
        if fused is None or k == n_steps - 1:
            h = min(dt, t_end - state.t) if k == n_steps - 1 else dt
            state = scheme.step(state, h, accel)
            k += 1
        else:  # advance to the next step at which something is due, in one fused call
            nxt = min([(k // p + 1) * p for p in periods] + [n_steps - 1])
            m = nxt - k
            xs, vs = state.x.copy(), state.v.copy()
            a_arr = state.a.copy() if state.a is not None else np.zeros_like(xs)
            n_ev, valid = fused(xs, vs, a_arr, state.a is not None, m, dt)
            t_new = state.t
            for _ in range(m):  # accumulate time exactly as the step-by-step path does
                t_new += dt
            state = State(t_new, xs, vs, a_arr if valid else None, state.n_force + n_ev)
            k = nxt
        last = k == n_steps
        due = [f for every, fs in cadences if k % every == 0 or last for f in fs]
        check = k % check_every == 0 or last
        frame = frame_cb is not None and k % frame_every == 0
        if not (due or check or frame):
            continue
        if not (np.all(np.isfinite(state.x)) and np.all(np.isfinite(state.v))):
            traj.status, traj.message = -1, f"stopped at t = {state.t:.6g} s (step {k}): non-finite state (NaN/inf)"
            break
        if check:
            reason = model.check_state(state.x)
            if reason is not None:
                traj.status, traj.message = -1, f"stopped at t = {state.t:.6g} s (step {k}): {reason}"
                break
            wb = model.omega_bound(state.x)
            omega_now = est.omega_max * wb / bound0 if bound0 > 0 else wb
            if wb > bound0 and dt * omega_now > scheme.stability_limit * 1.05 and not allow_unstable:
                traj.status = -1
                traj.message = (f"stopped at t = {state.t:.6g} s (step {k}): member forces grew and dt = {dt:.4g} s "
                                f"now exceeds the estimated stable limit {scheme.stability_limit / omega_now:.4g} s")
                break
        t_out = time.perf_counter()
        if frame and frame_cb is not None:
            frame_cb(state.t, state.x, state.v)
        if not (due or check):
            traj.output_s += time.perf_counter() - t_out
            continue
        rec_fields = sorted(set(due) | {"energy"}, key=FIELDS.index)
        e = _record(traj, model, state.t, state.x, state.v, x_ref, rec_fields)
        traj.output_s += time.perf_counter() - t_out
        assert e is not None
        drift = abs(e - e0) / escale
        traj.energy_drift = max(traj.energy_drift, drift)
        if not math.isfinite(e) or drift > max_drift:
            traj.status = -1
            traj.message = (f"stopped at t = {state.t:.6g} s (step {k}): relative energy drift {drift:.3g} exceeds "
                            f"{max_drift:g} (energy blow-up, or a step too close to the stability limit)")
            break
        if progress is not None:
            progress(state.t)
        if ckpt_cb is not None and k % ckpt_every == 0 and not last:
            ckpt_cb(Checkpoint(k, state.t, state.x.copy(), state.v.copy(),
                               None if state.a is None else state.a.copy(), state.n_force, dt, scheme.name,
                               n_steps, {f: list(v_) for f, v_ in traj.data.items()},
                               {f: list(v_) for f, v_ in traj.times.items()}, traj.energy0, traj.energy_drift))
    traj.wall_s = time.perf_counter() - t0
    traj.n_steps = k
    traj.n_force = state.n_force
    if traj.status == 0:
        traj.message = f"reached t = {state.t:.6g} s in {k} steps of {dt:.4g} s ({scheme.name})"
    return traj


def _fused_stepper(model: Model, scheme: SplitScheme, backend: str) -> Callable[..., tuple[int, bool]] | None:
    from .fused import fused_available, make_fused_stepper
    from .model import ChainModel, TrussModel

    if backend not in ("numpy", "numba", "numba-parallel", "auto"):
        raise ValidationError("backend", f"unknown backend {backend!r}; use numpy, numba, numba-parallel or auto")
    if backend == "numpy":
        return None
    ok = (fused_available() and type(model) in (TrussModel, ChainModel)
          and type(model).acceleration is Model.acceleration)
    if backend in ("numba", "numba-parallel") and not ok:
        raise ValidationError("backend", "numba is not installed or the model is not a plain TrussModel/ChainModel")
    return make_fused_stepper(model, scheme, parallel=backend == "numba-parallel") if ok else None


def simulate_reference(model: Model, x0: ArrayLike, v0: ArrayLike, t_end: float, *, method: str = "RK45",
                       rtol: float = 1e-6, atol: float | None = None, t_eval: ArrayLike | None = None,
                       fields: Sequence[str] = ("x", "energy")) -> Trajectory:
    """scipy ``solve_ivp`` (RK45 is MATLAB's ode45 analogue, or DOP853) on the same force routine."""
    from scipy.integrate import solve_ivp

    if method not in REFERENCE_METHODS:
        raise ValidationError("method", f"unknown reference method {method!r}; use {', '.join(REFERENCE_METHODS)}")
    x = np.array(x0, dtype=np.float64)
    v = np.where(model.structure.fixed, 0.0, np.array(v0, dtype=np.float64))
    n = x.size
    shape = model.shape

    def rhs(_t: float, y: FloatArray) -> FloatArray:
        return np.concatenate([y[n:], model.acceleration(y[:n].reshape(shape)).ravel()])

    scale = float(np.abs(x).max()) or 1.0
    if atol is None:
        atol = rtol * scale
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([x.ravel(), v.ravel()]), method=method, rtol=rtol,
                    atol=atol, t_eval=None if t_eval is None else np.asarray(t_eval))
    wall = time.perf_counter() - t0
    traj = Trajectory(method=method, wall_s=wall, n_force=int(sol.nfev), n_steps=int(sol.t.size - 1))
    for i, t in enumerate(sol.t):
        _record(traj, model, float(t), sol.y[:n, i].reshape(shape), sol.y[n:, i].reshape(shape), x, fields)
    if traj.data.get("energy"):
        e = np.array(traj.data["energy"])[:, 2]
        traj.energy0 = float(e[0])
        traj.energy_drift = float(np.max(np.abs(e - e[0])) / max(abs(e[0]), 1e-300))
    traj.status = 0 if sol.success else -1
    traj.message = sol.message
    return traj
