"""Steppers: ``init(x, v) -> State`` and ``advance(state, n, h) -> State`` over a frozen state (JAX-MD style),
with numpy and numba behind the one interface.

* :class:`NumpyStepper` – the reference: the split scheme's kicks and drifts with the model's vectorised force
  routine (:meth:`TrussModel.accelerate`).
* :class:`NumbaStepper` – a fused kernel (:mod:`._numba_kernels`, optional ``fast`` extra): one pass over the
  members computes the axial forces through their laws and scatters them to the nodes, one pass over the DOFs
  applies a kick or a drift; no array is allocated per step. The operation order reproduces the numpy path
  (kinematics → law → nodal forces as one ordered sum per node → f_ext − f_int → kick/drift), so both give the
  same bits.
  ``parallel=True`` uses numba threads (owner computes: each thread adds the forces of the nodes it owns, its
  members in index order: also the same bits).

Energies are not computed here: ``simulate``'s observers evaluate them only when they are due.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Protocol

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from .. import members as mk
from ..clusters import Capstan
from ..errors import ValidationError
from ..laws import (
    BREAKING,
    BUCKLING,
    CABLE,
    HELD_INTACT,
    KERNEL_LAWS,
    LINEAR,
    TABULATED,
    YIELDING,
    YIELDING_BAR,
    BreakingCable,
    MemberLaw,
    describe_type,
    elastica_constants,
)
from ..structure import Structure
from .drives import Factor, Sine, Table, Twice
from .integrators import SplitScheme, State
from .model import TrussModel

__all__ = ["BACKENDS", "NumbaStepper", "NumpyStepper", "Stepper", "fused_available", "make_stepper"]

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]
# arguments of the jitted kernels (arrays, flags and numbers), only ever unpacked into a kernel call
KernelArgs = tuple[object, ...]
BACKENDS = ("numpy", "numba", "numba-parallel", "auto")


@functools.cache
def fused_available() -> bool:
    try:
        import numba  # noqa: F401
    except Exception:
        return False
    return True


class Stepper(Protocol):
    name: str

    def init(self, x: FloatArray, v: FloatArray, law_state: FloatArray) -> State: ...

    def load(self) -> None: ...

    def advance(self, s: State, n_steps: int, h: float) -> State: ...


def _advance_time(t: float, n_steps: int, h: float) -> float:
    for _ in range(n_steps):  # accumulate time step by step, as a step-by-step loop does
        t += h
    return t


class _LocatedBreaks:
    """Steps that locate a breaking cable's rupture inside them (both steppers: the same algorithm on their own
    one-step routine ``_step``, so the same bits)."""

    model: TrussModel

    def _step(self, s: State, h: float) -> State:
        raise NotImplementedError

    def _advance_plain(self, s: State, n_steps: int, h: float) -> State:
        raise NotImplementedError

    def advance(self, s: State, n_steps: int, h: float) -> State:
        if self._breaking is None or n_steps == 0:
            return self._advance_plain(s, n_steps, h)
        for _ in range(n_steps):
            peak = None if s.peak is None else s.peak.copy()  # the step may be redone: its strain peak with it
            s = self._located_breaks(s, self._step(s, h), h, peak)
        return s

    @cached_property
    def _breaking(self) -> tuple[NDArray[np.int64], FloatArray] | None:
        """The members of breaking-cable laws and every member's rupture stretch ε_r l̄ (nan for the others);
        None without any."""
        s = self.model.structure
        eps = np.array([law.rupture_strain if isinstance(law, BreakingCable) else np.nan for law in s.laws])[s.law]
        m = np.flatnonzero(np.isfinite(eps))
        return (m, eps * s.rest_length) if m.size else None

    def _located_breaks(self, s0: State, s1: State, h: float, peak: FloatArray | None, depth: int = 0) -> State:
        """Where cables broke inside the step s0 → s1, the step again in two (docs/physics.md §14): to the moment
        the first of them reaches its rupture stretch (Brent's method on the fraction θ of the step, each trial
        one step of length θh with those cables held intact), where they break, releasing ½ k (ε_r l̄)², then the
        rest of the step. The audit then closes across the break to the scheme's own error. A cable that breaks
        only at a stage inside the step, its stretch below ε_r l̄ again at both ends, keeps that break."""
        assert self._breaking is not None
        m, sr = self._breaking
        new = m[(s1.law_state[m] > 0) & (s0.law_state[m] == 0)]
        if not new.size or depth > m.size:
            return s1
        keep = s0.law_state.copy()
        keep[new] = HELD_INTACT
        held = replace(s0, law_state=keep, peak=None)
        rest_length = self.model.structure.rest_length[new]

        def excess(theta: float) -> float:
            x = self._step(held, theta * h).x if theta > 0 else s0.x
            return float(np.max(np.sqrt(self.model.squared_lengths(x)[new]) - rest_length - sr[new]))

        if not excess(1.0) > 0:
            return s1
        theta = float(scipy.optimize.brentq(excess, 0.0, 1.0, xtol=1e-14, rtol=4 * np.finfo(float).eps))
        if peak is not None:
            s0.peak[:] = peak  # type: ignore[index]  # undo the first try's end
        sb = self._step(replace(held, peak=s0.peak), theta * h)
        e = np.sqrt(self.model.squared_lengths(sb.x)[new]) - rest_length - sr[new]
        first = int(new[int(np.argmax(e))])  # the one that reached ε_r l̄ there; the others may break later
        state = sb.law_state.copy()
        state[new] = s0.law_state[new]
        state[first] = 0.5 * self.model.structure.stiffness[first] * sr[first] ** 2  # the energy it held, released
        sb = replace(sb, law_state=state, a=None)
        rest = self._step(sb, h - theta * h)
        rest = self._located_breaks(sb, rest, h - theta * h, None if sb.peak is None else sb.peak.copy(), depth + 1)
        return replace(rest, t=_advance_time(s0.t, 1, h))



class _DriveWork:
    """The drives' work ∫ ∂E/∂t dt over a step, the same rule and operations on both steppers (the numpy stepper's
    every step, the fused one's over pulleys with friction, between its two kernel calls)."""

    model: TrussModel
    x_ref: FloatArray | None
    _rate: tuple[float, object, float, FloatArray] | None  # (t, x, ∂E/∂t, G) at the last step's end

    def _drive_rate(self, s: State) -> tuple[float, FloatArray]:
        """∂E/∂t at the state and each drive's G (``TrussModel.drive_terms``; kept from the step that ended
        there); the model's clock set to its time."""
        self.model.set_time(s.t)
        if self._rate is not None and self._rate[0] == s.t and self._rate[1] is s.x:
            return self._rate[2], self._rate[3]
        x_ref = self.x_ref if self.x_ref is not None else self.model.structure.nodes
        g, G = self.model.drive_terms(s.x, x_ref, s.law_state, s.t)
        self._rate = (s.t, s.x, g, G)
        return g, G

    def _drive_work(self, s: State, t0: float, h: float, start: tuple[float, FloatArray]) -> State:
        """``s`` (a step's end) with the step's drives' work added: the trapezoidal rule from ``start`` (the rate
        and G where the step began), split at a table's knots (``TrussModel.kink_work``)."""
        g1, G1 = self._drive_rate(s)
        return replace(s, driven=self.model.kink_work(s.driven + 0.5 * h * (start[0] + g1), t0, s.t, start[1], G1))


class NumpyStepper(_LocatedBreaks, _DriveWork):
    """The scheme's kicks and drifts with the model's numpy force routine."""

    name = "numpy"

    def __init__(self, model: TrussModel, scheme: SplitScheme) -> None:
        self.model = model
        self.scheme = scheme
        #: positions the drives' work is measured from (the run's start; ``simulate`` sets it)
        self.x_ref: FloatArray | None = None
        self._rate = None  # (_DriveWork)

    def init(self, x: FloatArray, v: FloatArray, law_state: FloatArray) -> State:
        s = self.scheme.init(0.0, x, v, law_state)
        if self.model.motions:
            self.model.place(s.x, s.v, 0.0)
        return s

    def load(self) -> None:
        """Nothing to load (the numpy path)."""

    def _advance_plain(self, s: State, n_steps: int, h: float) -> State:
        for _ in range(n_steps):
            s = self._step(s, h)
        return s

    def _step(self, s: State, h: float) -> State:
        """One step of the scheme (with its velocity stages and the drives' work)."""
        accel = self.model.accelerate
        driven = self.model.is_driven
        place = self.model.place if self.model.motions else None
        t0 = s.t
        start = self._drive_rate(s) if driven else None
        if self.model.has_velocity_stage:  # Strang: half a velocity stage, the symplectic step, half a stage
            s = self._stage(s, 0.5 * h, True)
            s = self.scheme.step(s, h, accel, driven, place)
            if driven:  # the closing half stage is at the step's end: actuated rest lengths of that time
                self.model.set_time(s.t)
            s = self._stage(s, 0.5 * h, False)
        else:
            s = self.scheme.step(s, h, accel, driven, place)
        if start is not None:  # ∂E/∂t over the step
            s = self._drive_work(s, t0, h, start)
        if s.peak is not None:  # every step's end: the largest squared length so far (the kernel's operations)
            np.maximum(s.peak, self.model.squared_lengths(s.x), out=s.peak)
        return s

    def _stage(self, s: State, tau: float, first: bool) -> State:
        v, removed = self.model.velocity_stage(s.x, s.v, s.law_state, tau, first)
        return replace(s, v=v, damped=removed if s.damped is None else s.damped + removed)


@dataclass(frozen=True)
class _Devices:
    """The damping and ground arrays the serial kernel takes (dummies when the model has none)."""

    stage: bool
    has_mass: bool
    alpha: float
    visc: bool
    dash: FloatArray
    beta: float
    dof_mass: FloatArray
    blank: FloatArray
    scratch: tuple[FloatArray, ...]
    ground: bool
    gp: FloatArray
    gn: FloatArray
    gk: float
    friction: bool
    mu: float
    reg: float
    strikers: KernelArgs


def _device_arrays(model: TrussModel) -> _Devices:
    s, d, g = model.structure, model.damping, model.ground
    shape = model.shape
    alpha = d.mass if d is not None else 0.0
    beta = d.stiffness if d is not None else 0.0
    dash = np.ascontiguousarray(model.dashpots)
    visc = bool(beta > 0 or np.any(dash > 0))
    stage = model.has_velocity_stage
    n = s.n_members if visc else 1
    scratch = (*(np.zeros(shape if stage else (1, shape[1])) for _ in range(4)), np.zeros((n, shape[1])),
               np.zeros(n))  # ke, a0, a1, vt; the members' directions and viscous coefficients
    return _Devices(stage, alpha > 0, float(alpha), visc, dash, float(beta),
                    np.ascontiguousarray(np.repeat(s.node_mass[:, None], shape[1], axis=1)), np.zeros((1, shape[1])),
                    scratch, g is not None,
                    np.ascontiguousarray(g.point if g is not None else np.zeros(shape[1]), dtype=np.float64),
                    np.ascontiguousarray(g.unit_normal if g is not None else np.zeros(shape[1])),
                    float(g.stiffness) if g is not None else 0.0, g is not None and g.friction > 0,
                    float(g.friction) if g is not None else 0.0, float(g.regularization) if g is not None else 1.0,
                    _striker_arrays(model))


def _factor_row(f: Factor) -> tuple[int, list[float], FloatArray, FloatArray]:
    """A Table's or a Sine's kind (0, 1), sine parameters and table (times, values) for the kernel; a Twice's
    kind 2 (of a table: its knots, and φ, ∫φ, ∫∫φ there end to end) or 3 (of a sine)."""
    if isinstance(f, Twice):
        a = f.acceleration
        if isinstance(a, Sine):
            return 3, [a.amplitude, a.frequency, a.phase, a.offset], np.zeros(1), np.zeros(1)
        knots, phi, v, d = f._knots
        return 2, [0.0] * 4, np.asarray(knots), np.concatenate([phi, v, d])
    if isinstance(f, Sine):
        return 1, [f.amplitude, f.frequency, f.phase, f.offset], np.zeros(1), np.zeros(1)
    assert isinstance(f, Table)  # (the kernel takes these three kinds: ``_why_not_fused`` keeps others on numpy)
    return 0, [0.0] * 4, np.asarray(f.t, dtype=np.float64), np.asarray(f.value, dtype=np.float64)


def _timed_arrays(model: TrussModel) -> KernelArgs:
    """The Table and Sine load histories as flat arrays: forces (n_loads, n_nodes, dim), factor kinds (0 table,
    1 sine), sine parameters (amplitude, frequency, phase, offset), table offsets (CSR), times and values."""
    tls = [tl for tl in model.timed_loads if isinstance(tl.factor, (Table, Sine))]
    n, dim = model.shape
    rows = [_factor_row(tl.factor) for tl in tls]
    ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum([r[2].size for r in rows], out=ptr[1:])
    return (np.ascontiguousarray(np.array([np.asarray(tl.force) for tl in tls]).reshape(-1, n, dim)),
            np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1] for r in rows]).reshape(-1, 4),
            ptr, np.concatenate([r[2] for r in rows] + [np.zeros(0)]), np.concatenate([r[3] for r in rows] +
                                                                                     [np.zeros(0)]))


def _actuator_arrays(model: TrussModel) -> KernelArgs:
    """The actuators for the kernel: a flag, their members (CSR by actuator), factor kinds, sine parameters, table
    offsets, times and values (as the load histories'), and the structure's own rest lengths and EA."""
    s = model.structure
    acts = model.actuators
    members = [np.asarray(a.members, dtype=np.int64) for a in acts]
    ptr = np.zeros(len(acts) + 1, dtype=np.int64)
    np.cumsum([m.size for m in members], out=ptr[1:])
    rows = [_factor_row(a.factor) for a in acts]
    tptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum([r[2].size for r in rows], out=tptr[1:])
    return (bool(acts), np.concatenate(members + [np.zeros(0, dtype=np.int64)]), ptr,
            np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1] for r in rows]).reshape(-1, 4), tptr,
            np.concatenate([r[2] for r in rows] + [np.zeros(0)]), np.concatenate([r[3] for r in rows] + [np.zeros(0)]),
            np.ascontiguousarray(s.rest_length), np.ascontiguousarray(s.axial_stiffness))


def _motion_arrays(model: TrussModel) -> KernelArgs:
    """The prescribed motions for the kernel: a flag, their displacement patterns (n_motions, n_nodes, dim), factor
    kinds, sine parameters, table offsets, times and values, the reference positions and a scratch array for the
    drivers' f_int."""
    n, dim = model.shape
    mos = model.motions
    rows = [_factor_row(mo.factor) for mo in mos]
    tptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum([r[2].size for r in rows], out=tptr[1:])
    d = np.ascontiguousarray(np.array([np.asarray(mo.displacement, dtype=np.float64) for mo in mos]).reshape(-1, n,
                                                                                                           dim))
    return (bool(mos), d, np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1] for r in rows]).reshape(-1, 4),
            tptr, np.concatenate([r[2] for r in rows] + [np.zeros(0)]),
            np.concatenate([r[3] for r in rows] + [np.zeros(0)]), np.ascontiguousarray(model.structure.nodes),
            np.zeros((n, dim)))


def _striker_arrays(model: TrussModel) -> KernelArgs:
    """The strikers as flat arrays: nodes, target offsets and targets (CSR), stiffness, plane normals, sphere flags,
    radii."""
    sks, dim = model.strikers, model.shape[1]
    ptr = np.zeros(len(sks) + 1, dtype=np.int64)
    np.cumsum([np.asarray(sk.targets).size for sk in sks], out=ptr[1:])
    targets = np.concatenate([np.asarray(sk.targets) for sk in sks]) if sks else np.zeros(0, dtype=np.int64)
    normals = np.array([sk.unit_normal if sk.face == "plane" else np.zeros(dim) for sk in sks]).reshape(-1, dim)
    return (np.array([sk.node for sk in sks], dtype=np.int64), ptr, targets.astype(np.int64),
            np.array([sk.stiffness for sk in sks], dtype=np.float64), np.ascontiguousarray(normals),
            np.array([sk.face == "sphere" for sk in sks], dtype=np.bool_),
            np.array([sk.radius for sk in sks], dtype=np.float64))


#: the kernel's code of a clustered segment (its length and force come from ``given_force``)
CLUSTERED = 4


def _cluster_arrays(s: Structure, code: NDArray[np.int64], actuated: NDArray[np.int64]
                    ) -> tuple[NDArray[np.int64], KernelArgs]:
    """The member codes with clustered segments marked CLUSTERED, and the clusters for the kernel: their members
    in path order, the offsets of each cluster (CSR), each member's share l̄_s/l̄_c of its cluster (the operation
    :meth:`~tensfem.clusters.ClusterMap.pool` does; where an actuator moves a clustered segment the kernel computes
    the shares of the rest lengths of each moment there instead, and the last entry says so), whether each
    cluster's law is a cable's (else linear), each member's cluster (−1: none), the clusters' elongations
    (scratch) and that flag.
    Clusters with friction are not pooled: their segments' forces come from :class:`_Pulleys`."""
    c = None if s.cluster_map is None else s.cluster_map.frictionless()
    owner = np.full(s.n_members, -1, dtype=np.int64)
    if c is None:
        return code, (np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64), np.zeros(0),
                      np.zeros(0, dtype=np.bool_), owner, np.zeros(0), False)
    marked = code.copy()
    marked[c.members] = CLUSTERED
    ptr = np.append(c.first, c.members.size).astype(np.int64)
    owner[c.members] = c.owner
    share = np.zeros(s.n_members)  # (scratch where an actuator moves a cluster: the kernel's shares of each moment)
    dynamic = bool(np.any(c.mask[actuated]))
    if not dynamic:
        share[c.members] = c.shares(s.rest_length)
    return np.ascontiguousarray(marked), (np.ascontiguousarray(c.members), ptr, share,
                                          np.ascontiguousarray(code[c.members[c.first]] == CABLE), owner,
                                          np.zeros(c.first.size), dynamic)


def _buckling_constants(code: NDArray[np.int64], lid: NDArray[np.int64], prm: FloatArray, k: FloatArray,
                        rest: FloatArray) -> FloatArray:
    """Each buckling bar's P_cr = π² EI/l̄² and :func:`~tensfem.laws.elastica_constants`, with the numpy law's
    operations, for the fused kernel (NaN in the other members' rows). The kernel actuates linear members and
    cables only (:func:`_why_not_fused_actuators`), so these stay those of every evaluation."""
    out = np.full((code.size, 4), np.nan)
    b = np.flatnonzero(code == BUCKLING)
    pcr = np.pi ** 2 * prm[lid[b], 0] / (rest[b] ** 2)  # (BucklingBar.critical_load)
    out[b] = np.column_stack([pcr, *elastica_constants(pcr, rest[b], k[b])])
    return out


GIVEN = 8  # members whose lengths and forces the stepper hands the kernel: the segments over pulleys with friction


@dataclass(frozen=True)
class _Pulleys:
    """The clusters with friction of a model on the fused kernel (docs/physics.md §15): their segments (marked
    GIVEN), whose return mapping the numpy stepper's :class:`~tensfem.clusters.Capstan` computes at each force
    evaluation on the segments alone, element for element as the numpy stepper computes it for every member, and
    hands to the kernel as lengths and forces."""

    segments: NDArray[np.int64]  # the segments' members, cluster by cluster in path order
    ends: NDArray[np.int64]  # their end nodes
    capstan: Capstan  # with paths into ``segments``
    rest: FloatArray
    ea: FloatArray
    law: MemberLaw  # the segments' (the cable law)

    @classmethod
    def of(cls, model: TrussModel) -> _Pulleys | None:
        cap = model.assembler.capstan
        if cap is None:
            return None
        s = model.structure
        seg = np.concatenate(cap.paths).astype(np.int64)
        where = np.full(s.n_members, -1, dtype=np.int64)
        where[seg] = np.arange(seg.size)
        local = replace(cap, paths=tuple(where[p] for p in cap.paths), n_members=int(seg.size))
        return cls(seg, np.ascontiguousarray(s.members[seg]), local, s.rest_length[seg], s.axial_stiffness[seg],
                   s.laws[int(s.law[seg[0]])])

    def hand_over(self, x: FloatArray, law_state: FloatArray, t: FloatArray, ll: FloatArray,
                  actuated: FloatArray | None = None) -> FloatArray:
        """The segments' forces and lengths at x into ``t`` and ``ll`` (the kernel's arrays), from the committed
        ``law_state``, whose segments' slots then take the trial state (committed at this evaluation, as the numpy
        stepper commits it), in place; returns ``law_state``. ``actuated``: every member's rest length at this
        evaluation's time under the actuators (``TrussModel.rest_at``; None without actuators)."""
        seg = self.segments
        rest0 = self.rest if actuated is None else actuated[seg]
        length, direction = mk.kinematics(x, self.ends)
        stretch, rest, state, _ = self.capstan.apply(length, direction, length - rest0, rest0, law_state[seg],
                                                     runs=False)
        force, _, _ = self.law.force(stretch, rest, self.ea / rest, state)
        t[seg], ll[seg] = force, length
        law_state[seg] = state
        return law_state


def _parts(members: NDArray[np.int64], n_nodes: int, n_parts: int
           ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Owner-computes parts for the threaded kernel: ``n_parts`` contiguous node ranges of equal size (bounds) and,
    for each, the members with an end in it in increasing index order (CSR: mptr, mlist)."""
    bounds = np.linspace(0, n_nodes, n_parts + 1).round().astype(np.int64)
    part = np.searchsorted(bounds, np.arange(n_nodes), side="right") - 1
    p0, p1 = part[members[:, 0]], part[members[:, 1]]
    lists = [np.flatnonzero((p0 == p) | (p1 == p)) for p in range(n_parts)]
    mptr = np.zeros(n_parts + 1, dtype=np.int64)
    np.cumsum([len(x) for x in lists], out=mptr[1:])
    return bounds, mptr, np.concatenate(lists).astype(np.int64)


def _split_ops(kinds: NDArray[np.int64], coefs: FloatArray
               ) -> tuple[tuple[NDArray[np.int64], FloatArray], tuple[NDArray[np.int64], FloatArray]]:
    """A scheme's operations up to its last drift, and the kick after it (velocity Verlet's kick–drift and kick:
    the one scheme that runs pulleys with friction, whose force evaluation the stepper prepares between them)."""
    if not (kinds.size == 3 and list(kinds) == [1, 0, 1]):
        raise ValidationError("integrator", "pulleys with friction run with verlet only")
    return (kinds[:2].copy(), coefs[:2].copy()), (kinds[2:].copy(), coefs[2:].copy())


class NumbaStepper(_LocatedBreaks, _DriveWork):
    """The fused kernel (serial, or threaded with ``parallel=True``). With breaking cables it runs step by step,
    each step that breaks one redone as the numpy stepper redoes it."""

    def __init__(self, model: TrussModel, scheme: SplitScheme, parallel: bool = False) -> None:
        from . import _numba_kernels

        s = model.structure
        self.name = "numba-parallel" if parallel else "numba"
        self.scheme = scheme
        self._ops = (np.array([0 if kind == "drift" else 1 for kind, _ in scheme.ops], dtype=np.int64),
                     np.array([c for _, c in scheme.ops], dtype=np.float64))
        code, lid, prm, breaks, pc = s.law_set.kernel_arrays()
        members = np.ascontiguousarray(s.members)
        tab = np.flatnonzero(code == TABULATED).astype(np.int64)
        yl = np.flatnonzero(np.isin(code, (YIELDING, BREAKING, YIELDING_BAR))).astype(np.int64)  # stateful
        actuated = np.concatenate([np.asarray(a.members, dtype=np.int64) for a in model.actuators] +
                                  [np.zeros(0, dtype=np.int64)])
        marked, clusters = _cluster_arrays(s, code, actuated)
        self._pulleys = _Pulleys.of(model)
        if self._pulleys is not None:
            marked = marked.copy()
            marked[self._pulleys.segments] = GIVEN
            self._split = _split_ops(*self._ops)
        # actuated members: the kernel updates working copies of k and l̄ at every force evaluation
        # and each drive's G at the step's start and end (``drive_terms``), for the drives' work across a knot
        # (over pulleys with friction the drives' work is the numpy stepper's, integrated here between the kernel's
        # calls: ``_pulley_step``)
        n_drives = len(model.timed_loads) + len(model.motions) + len(model.actuators)
        self._act = (*_actuator_arrays(model), *_motion_arrays(model), np.zeros(n_drives), np.zeros(n_drives),
                     self._pulleys is None)
        self._rate = None  # (_DriveWork)
        self._model = self.model = model
        k_w, rest_w = np.array(s.stiffness, order="C"), np.array(s.rest_length, order="C")  # writable copies
        # (the buckling bars' forces: in the member pass itself, with their constants)
        self._laws: KernelArgs = (members, marked, k_w, rest_w, bool(tab.size or yl.size), tab, yl, lid, prm, breaks,
                                  pc, _buckling_constants(code, lid, prm, k_w, rest_w), *clusters)
        self._forces = (np.zeros(s.n_members), np.zeros(s.n_members))  # t and l of the tabulated / yielding
        self._no_peak = np.zeros(1)
        self._loads = (np.ascontiguousarray(model.f_ext), np.ascontiguousarray(model.inv_mass),
                       np.ascontiguousarray(~s.fixed))
        self._devices = _device_arrays(model)
        self._timed = _timed_arrays(model)
        self._has_timed = any(isinstance(tl.factor, (Table, Sine)) for tl in model.timed_loads)
        self._clock = model.set_time if model.is_driven else None  # observers see the loads at the state's time
        #: positions the drives' work is measured from (the run's start; ``simulate`` sets it)
        self.x_ref: FloatArray | None = None
        self._run: Callable[..., tuple[float, ...]]  # (steps evaluated, whether a is valid[, the drives' work])
        if parallel:
            self._run = _numba_kernels.run_parallel
            import numba

            n_parts = max(numba.get_num_threads(), 1)
            self._gather: KernelArgs = _parts(members, s.n_nodes, n_parts)
        else:
            self._run = _numba_kernels.run
            self._gather = ()
        # the nodal forces, cleared by the pass that consumes them; the threaded kernel adds a spare row per part
        spare = n_parts if parallel else 0
        self._scratch = (np.zeros((s.n_nodes + spare, s.dim)),)
        self._blank = State(0.0, s.nodes, np.zeros(model.shape), None, 0, model.initial_law_state())

    def init(self, x: FloatArray, v: FloatArray, law_state: FloatArray) -> State:
        s = self.scheme.init(0.0, x, v, law_state)
        if self._model.motions:  # as the numpy stepper starts: the moved DOFs where their motions have them
            self._model.place(s.x, s.v, 0.0)
        return s

    def load(self) -> None:
        """Load (or compile) the kernel now, by a call of zero steps, so that the first timed ``advance``
        measures the loop only (loading numba's cached machine code took ~0.5 s here)."""
        self.advance(self._blank, 0, 0.0)

    def _step(self, s: State, h: float) -> State:
        return self._advance_plain(s, 1, h)

    def _advance_plain(self, s: State, n_steps: int, h: float) -> State:
        if self._pulleys is None or n_steps == 0:  # (zero steps: ``load`` loads the kernel)
            return self._kernel(s, n_steps, h, self._ops)
        for _ in range(n_steps):
            s = self._pulley_step(s, h)
        return s

    def _pulley_step(self, s: State, h: float) -> State:
        """One step with pulleys with friction: the kernel's kicks and drift up to the step's force evaluation,
        the pulleys' return mapping at the drifted positions (the numpy stepper's), then the kernel's force pass and
        the closing kick (the numpy stepper's operations: the same bits)."""
        t0, p = s.t, self._pulleys
        assert p is not None
        t, ll = self._forces
        model = self._model
        start = self._drive_rate(s) if model.is_driven else None
        if s.a is None:  # the first kick needs the forces where the step starts (on a copy: the caller's state)
            s = replace(s, law_state=p.hand_over(s.x, s.law_state.copy(), t, ll, model.rest_at(t0)))
        s = self._kernel(s, 1, h, self._split[0], stages=1)  # (the velocity stages: the opening one here,)
        # the kernel's state between its two calls is this step's own: updated in place; the force evaluation's
        # time as the numpy scheme advances it over the drift
        t_eval = t0 + float(self._split[0][1][1]) * h
        s = replace(s, law_state=p.hand_over(s.x, s.law_state, t, ll, model.rest_at(t_eval)))
        # (this call starts at the evaluation's time, the step's end: its kick's loads and actuated rest lengths
        # are of that time, and so is its closing velocity stage)
        s = replace(self._kernel(s, 1, h, self._split[1], stages=2 | 4), t=_advance_time(t0, 1, h))
        # ∂E/∂t over the step: the numpy stepper's rule and operations, the same bits (and the model's clock at the
        # step's end: the closing call, which starts there, set it a step ahead)
        return s if start is None else self._drive_work(s, t0, h, start)

    def _kernel(self, s: State, n_steps: int, h: float, ops: tuple[NDArray[np.int64], FloatArray], stages: int = 3
                ) -> State:
        """``n_steps`` kernel steps of the operations ``ops``, with the velocity stages that ``stages`` asks for
        (1: the opening half stage, 2: the closing one, 3: both; where the model has them; 4 added: the call starts
        at the step's end, so its closing stage is at the state's time)."""
        x, v = s.x.copy(), s.v.copy()
        a = s.a.copy() if s.a is not None else np.zeros_like(x)
        plastic = np.ascontiguousarray(s.law_state, dtype=np.float64).copy()
        peak = s.peak if s.peak is not None else self._no_peak
        dev = self._devices
        damped = s.damped.copy() if s.damped is not None else dev.blank
        # the mass-damping factor of half a step, computed as the numpy path computes it
        factor = math.exp(-dev.alpha * (0.5 * h)) if dev.has_mass else 1.0
        stage = (stages if dev.stage else 0, dev.has_mass, factor, dev.visc, dev.dash, dev.beta, dev.dof_mass, damped,
                 *dev.scratch)
        ground = (dev.ground, dev.gp, dev.gn, dev.gk, dev.friction, dev.mu, dev.reg, *dev.strikers)
        timed = (self._has_timed, float(s.t),
                 np.ascontiguousarray(self.x_ref if self.x_ref is not None else s.x), np.zeros_like(x), *self._timed,
                 float(s.driven))
        out = self._run(x, v, a, s.a is not None, n_steps, h, *ops, *self._scratch, *self._forces, *self._laws,
                        plastic, s.peak is not None, peak, *self._loads,
                        *(() if self._gather else (*stage, *ground, *timed, *self._act)), *self._gather)
        n_ev, valid = out[0], out[1]
        driven = float(out[2]) if len(out) > 2 else s.driven
        t = _advance_time(s.t, n_steps, h)
        if self._clock is not None:
            self._clock(t)
        return State(t, x, v, a if valid else None, s.n_force + int(n_ev), plastic, s.peak,
                     damped if s.damped is not None else None, driven)


# "auto" runs the threaded kernel from this many members on (when numba has more than one thread); below it the
# measured gain is small or negative (benchmarks/README.md, throughput table: its "auto" column says which kernel
# auto runs for each case, beside the measured ratio)
AUTO_THREADS_MIN_MEMBERS = 100_000


# "auto" runs a model with pulleys with friction on the kernel from this many members on: each step hands the
# pulleys' return mapping to the kernel between two calls, which a small model pays for (benchmarks/members.py:
# the three-member Atwood machine runs at about the numpy stepper's speed on the kernel, a few per cent either
# way from run to run, so it would pay numba's import for nothing; the strip of about ten thousand members runs
# faster)
AUTO_PULLEYS_MIN_MEMBERS = 1000


def _has_devices(model: TrussModel) -> bool:
    """Whether the model has what the threaded kernel does not run: damping, contact, drives, clusters."""
    return (model.has_velocity_stage or model.ground is not None or bool(model.strikers) or model.is_driven
            or bool(model.structure.clusters))


def _pulleys_too_small(model: TrussModel) -> str | None:
    """Why "auto" keeps a model with pulleys with friction on the numpy stepper (None where the kernel pays)."""
    if model.assembler.capstan is None or model.structure.n_members >= AUTO_PULLEYS_MIN_MEMBERS:
        return None
    return (f"its pulleys with friction take two kernel calls a step, which pay from {AUTO_PULLEYS_MIN_MEMBERS} "
            "members on")


def _threads_pay(model: TrussModel) -> bool:
    import numba

    return model.structure.n_members >= AUTO_THREADS_MIN_MEMBERS and numba.get_num_threads() > 1


def _why_not_fused(model: TrussModel) -> str | None:
    """Why the fused kernel cannot run ``model`` (None when it can): numba missing, a model with its own forces,
    or a member law whose exact type the kernel does not implement (it would run another law's physics)."""
    if not fused_available():
        return "numba is not installed (pip install 'tensfem[fast]')"
    if getattr(model.accelerate, "__func__", None) is not TrussModel.accelerate:  # a subclass's, or an instance's
        return f"{type(model).__qualname__} computes its own forces (the kernel runs TrussModel's member laws)"
    factors = [tl.factor for tl in model.timed_loads] + [a.factor for a in model.actuators] + [
        mo.factor for mo in model.motions]
    if any(not isinstance(f, (Table, Sine, Twice)) for f in factors):
        return "the fused kernel runs Table, Sine and Twice histories only"
    return _why_not_fused_actuators(model) or _why_not_fused_laws(model)


def _why_not_fused_actuators(model: TrussModel) -> str | None:
    """Why the fused kernel cannot run ``model``'s actuators (None when it can)."""
    if not model.actuators:
        return None
    s = model.structure
    m = np.concatenate([np.asarray(a.members, dtype=np.int64) for a in model.actuators])
    if not np.all(np.isin(s.law_set.kernel_arrays()[0][m], (LINEAR, CABLE))):
        return "the fused kernel actuates members of the linear and cable laws only"
    return None


def _why_not_fused_laws(model: TrussModel) -> str | None:
    """Why the fused kernel cannot run ``model``'s member laws (None when it can)."""
    foreign = model.structure.law_set.foreign_laws()
    if foreign:
        return (f"the fused kernel does not implement law {describe_type(foreign[0])} (it implements "
                f"{', '.join(t.__qualname__ for t in KERNEL_LAWS)} by exact type)")
    c = model.structure.cluster_map
    if c is not None and not np.all(np.isin(model.structure.law_set.kernel_arrays()[0][c.members], (LINEAR, CABLE))):
        return "the fused kernel runs clustered cables of the linear and cable laws only"
    if model.damping is not None:
        special = np.isin(model.structure.law_set.kernel_arrays()[0], (TABULATED, YIELDING, BREAKING, BUCKLING,
                                                                       YIELDING_BAR))
        if special.any() and (model.damping.stiffness > 0 or np.any(model.dashpots[special] > 0)):
            return ("the fused kernel damps linear members and cables only (tabulated, yielding, breaking or buckling "
                    "laws are damped here)")
    return None


def make_stepper(model: TrussModel, scheme: SplitScheme, backend: str = "numpy") -> NumpyStepper | NumbaStepper:
    """The stepper for ``backend``: "numpy", "numba", "numba-parallel" or "auto" (numba when installed, threaded
    from ``AUTO_THREADS_MIN_MEMBERS`` members on; all give the same bits)."""
    if backend not in BACKENDS:
        raise ValidationError("backend", f"unknown backend {backend!r}; use {', '.join(BACKENDS)}")
    if backend == "numpy":
        return NumpyStepper(model, scheme)
    why_not = _why_not_fused(model) or (_pulleys_too_small(model) if backend == "auto" else None)
    if why_not is not None:
        if backend == "auto":
            log.info("backend auto: the numpy stepper, since %s", why_not)
            return NumpyStepper(model, scheme)
        raise ValidationError("backend", f"backend {backend!r} cannot run this model: {why_not}")
    devices = _has_devices(model)
    if backend == "numba-parallel" and devices:
        raise ValidationError("backend", "backend 'numba-parallel' cannot run this model: the threaded kernel has "
                                         "no damping, ground contact or clustered cables yet (use 'numba')")
    parallel = backend == "numba-parallel" or (backend == "auto" and _threads_pay(model) and not devices)
    return NumbaStepper(model, scheme, parallel=parallel)
