"""Path-following: one Newton corrector shared by every controller, adaptive steps, stability and events.

:func:`trace_path` takes a :class:`~tensfem.statics.controllers.Controller` object (predictor and constraint) and
event objects (:mod:`tensfem.statics.events`, located by bisection like :func:`scipy.integrate.solve_ivp`'s
events, with ``terminal`` and ``direction``), and returns an :class:`EquilibriumPath` of arrays.

Zero-stiffness starts. The arc-length and displacement controllers solve the bordered system
[[K, −q], [aᵀ, b]] whenever K alone is singular; at a sonic-vacuum start (two-string with l̄ = l0, zero
self-stress prism) that system is regular because q is not orthogonal to K's null vector. The first predictor is
then K's null vector (oriented so that the load does positive work) instead of K⁻¹q. No offset of the state is
ever placed by hand.

Laws with an internal state (yielding cables) are evaluated from the state committed at the start of each step;
a converged step commits its trial state.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..assembly import MemberState
from ..errors import SolverError, ValidationError
from ..linalg import DENSE_LIMIT, METHODS, lowest_eigenvalue, lowest_eigenvalue_only
from ..loading import gravity_force
from ..structure import Structure
from .controllers import ArcLength, Controller, DisplacementControl, LoadControl, Refused, StepStart, psi_norm
from .events import Event, LoadFactorReaches, PathEvent, PathPoint, check_event, crossed
from .fused import Corrected, FusedCorrector, FusedEvaluator, check_backend, corrector_gap, fused_gap, wants_fused
from .linear import Linear, SolverCounter, negative_count
from .problem import StaticProblem

__all__ = ["ArcLength", "DisplacementControl", "EquilibriumPath", "LoadControl", "PathEvent", "trace_path"]

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]
SOLVERS = METHODS


def _began(old: FloatArray, new: FloatArray, n_members: int) -> NDArray[np.bool_]:
    """The members whose internal state left zero (a yield of either sign, a rupture), in their own slots."""
    return (new[:n_members] != old[:n_members]) & (old[:n_members] == 0)


@dataclass(frozen=True)
class EquilibriumPath:
    """Every converged state of a traced path, with counters, events, status and message.

    Arrays have one row per converged point: ``load_factor`` (n,), ``x`` and ``reactions`` (n, n_nodes, dim)
    [m, N], ``member_force`` (n, n_members) [N], ``iterations``, ``lowest_eigenvalue`` [N/m] and
    ``negative_pivots`` of K_ff (n,), ``law_state`` (n, the laws' state size: a slot per member, then two-part laws'
    second parts) or None for elastic laws.
    ``factorizations_by_method``: how many factorizations each method made ("dense", "pardiso", "cholmod",
    "superlu"; "pardiso" hands an indefinite tangent to an L D Lᵀ).
    ``status`` as scipy's ``solve_ivp``: 0 reached its end (``lam_max``, the ``stop`` condition, or ``max_steps``
    when there is no other stop rule), 1 a terminal event, −1 failed (no convergence, or ``max_steps`` reached
    short of its stop rule; see ``message``); ``success`` is ``status >= 0``.
    """

    load_factor: FloatArray
    x: FloatArray
    reactions: FloatArray
    member_force: FloatArray
    iterations: NDArray[np.int64]
    lowest_eigenvalue: FloatArray
    negative_pivots: NDArray[np.int64]
    law_state: FloatArray | None
    events: tuple[PathEvent, ...]
    status: int
    message: str
    n_factorizations: int = 0
    n_rejected: int = 0
    wall_s: float = 0.0
    factorizations_by_method: dict[str, int] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """True when the path reached its end or a terminal event (``status`` ≥ 0)."""
        return self.status >= 0

    @property
    def n_points(self) -> int:
        return int(self.load_factor.size)


@dataclass
class _Points:
    """The converged points so far (lists, frozen into an EquilibriumPath at the end)."""

    lam: list[float] = field(default_factory=list)
    x: list[FloatArray] = field(default_factory=list)
    reactions: list[FloatArray] = field(default_factory=list)
    member_force: list[FloatArray] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    lowest_eigenvalue: list[float] = field(default_factory=list)
    negative_pivots: list[int] = field(default_factory=list)
    law_state: list[FloatArray] = field(default_factory=list)
    events: list[PathEvent] = field(default_factory=list)

    def pop(self) -> None:
        for name in ("lam", "x", "reactions", "member_force", "iterations", "lowest_eigenvalue",
                     "negative_pivots", "law_state"):
            lst = getattr(self, name)
            if lst:
                lst.pop()


@dataclass
class _Step:
    """A converged step: the new point, its Newton iterations, forces, member state and tangent."""

    start: StepStart
    iterations: int
    f_full: FloatArray
    st: MemberState
    lin: Linear
    ds: float


@dataclass(frozen=True)
class _Jump(Refused):
    """A step refused as a jump: the corrector's distance over the predictor's, and the point it reached."""

    ratio: float = 0.0
    point: _Step | None = None


def _l2(v: FloatArray) -> float:
    """‖v‖₂ of a 1-D array, as numpy's ``norm`` computes it (√(v·v)), without its dispatch (the Newton loop's
    every iteration takes several)."""
    return math.sqrt(float(v @ v))


def _force_scale(t: FloatArray, lam: float, f_ref: FloatArray) -> float:
    return _l2(t) + abs(lam) * _l2(f_ref)


def _compiled_step(c: Corrected | None, ds: float) -> _Step | None:
    """The step the compiled corrector converged (None where Newton failed)."""
    return None if c is None else _Step(c.start, c.iterations, c.f_full, c.state, c.lin, ds)


class _Tracer:
    """Predictor + corrector + event detection for one controller."""

    def __init__(self, problem: StaticProblem, controller: Controller, *, rtol: float, jump_factor: float,
                 lam_max: float | None, solver: str, stability: bool, locate_events: bool, branch_switch: bool,
                 events: Sequence[Event], backend: str = "auto") -> None:
        self.problem = problem
        self.controller = controller
        self.rtol = rtol
        self.jump_factor = jump_factor
        self.lam_max = lam_max
        self.counter = SolverCounter(solver)
        n_free = problem.assembler.free_dofs.size  # a tangent that will be factorized densely is built dense
        self.dense = solver == "dense" or (solver == "auto" and n_free <= DENSE_LIMIT)
        check_backend(backend, problem, self.dense)
        self.backend = backend
        self.fusable = backend != "numpy" and fused_gap(problem, self.dense) is None
        self.fused: FusedEvaluator | None = None
        self.compiled: FusedCorrector | None = None
        # pulleys with friction make the tangent not symmetric: no inertia, hence no stability analysis
        self.symmetric = problem.assembler.capstan is None
        self.stability = stability and self.symmetric
        self.locate_events = locate_events
        self.branch_switch = branch_switch
        self.events = tuple(events)
        st = problem.assembler.structure
        self.cables = st.is_cable
        self.ea_max = float(st.axial_stiffness.max())
        self._k_max = float(np.max(st.axial_stiffness / st.rest_length))
        self._l_max = float(st.rest_length.max())  # (rest lengths are positive)
        self._ref_norm = _l2(problem.f_ref)
        self._sqrt_n = math.sqrt(st.n_members)
        self.has_state = problem.assembler.has_state  # a law's, or the slid lengths of pulleys with friction
        # the members whose own law has a state (yield and rupture events; not a pulley's slid length)
        self.stateful = np.array([law.has_state for law in st.laws], dtype=bool)[st.law]
        self.psi2 = controller.psi2()
        self.points = _Points()
        self.n_rejected = 0
        self.prev_slack: NDArray[np.bool_] = np.zeros(0, dtype=bool)
        self.terminal_name = ""
        self.has_target = lam_max is not None or any(ev.terminal for ev in self.events)
        self.dead_scale = float(np.linalg.norm(problem.f_dead))

    # ------------------------------------------------------------------ Newton
    def floor(self, u: FloatArray, lam: float, u_max: float | None = None) -> float:
        """Round-off floor of the residual norm at (u, λ).

        The stretches come from displacements (:meth:`Assembler.member_state`), so each member force carries an
        error ~ ε_mach k̃ (L + |ΔU|); summed in quadrature over the members. On large, lightly prestressed
        lattices (k̃ ~ 1e7 N/m, 1e5 members, forces ~ 3e-4 N) it lies above rtol × the forces, and without it
        Newton would never stop. Never below the historical 1e-15 × max EA.
        """
        if u_max is None:  # (max abs(U), when the evaluation at (u, λ) has not given it)
            u_max = float(np.abs(self.problem.displacement(u, lam)).max(initial=0.0))
        noise = np.finfo(float).eps * self._k_max * (self._l_max + u_max) * self._sqrt_n
        return max(noise, 1e-15 * self.ea_max)

    def evaluate(self, u: FloatArray, lam: float, law_state: FloatArray
                 ) -> tuple[FloatArray, FloatArray, MemberState, Linear, float | None]:
        """R(u, λ), the full internal force, the member state, K_ff with q factorized, and max abs(U) (None where
        the numpy path has not computed it)."""
        if self.fused is None and self.fusable and wants_fused(self.backend):
            self.fused = FusedEvaluator(self.problem)
            if corrector_gap(self.problem, self.controller) is None:
                self.compiled = FusedCorrector(self.fused, self.controller, self._consts(), self.counter)
        if self.fused is not None:  # the same bits, in two compiled passes (tensfem.statics.fused)
            e = self.fused.evaluate(u, lam, law_state)
            q = self.problem.load_derivative(e.x, lam, e.state, e.blocks)
            return e.R, e.f_full, e.state, Linear(e.K, q, self.counter, self.symmetric), e.u_max
        R, f_full, st = self.problem.residual(u, lam, law_state)
        K, q = self.problem.tangent(u, lam, st, dense=self.dense)
        return R, f_full, st, Linear(K, q, self.counter, self.symmetric), None

    def _consts(self) -> tuple[float, ...]:
        """The compiled corrector's constants (:class:`FusedCorrector`)."""
        return (self.rtol, self._ref_norm, self._k_max, self._l_max, self._sqrt_n, self.ea_max, self._l_max,
                self.dead_scale)

    def correct(self, start: StepStart, pred: FloatArray, ds: float) -> _Step | None:
        """Newton corrector from the predicted point; None when it does not converge. The compiled corrector
        takes the step where it may (the same bits), the Python loop below otherwise."""
        if self.compiled is not None:
            c = self.compiled.correct(start, pred, ds)
            if not isinstance(c, int):  # (an int: the compiled corrector handed the step back)
                return _compiled_step(c, ds)
        u = start.u + pred[:-1]
        lam = start.lam + float(pred[-1])
        lscale = self._l_max
        for it in range(1, self.controller.max_iterations + 1):
            R, f_full, st, lin, u_max = self.evaluate(u, lam, start.law_state)
            rn = _l2(R)
            if not math.isfinite(rn) and not np.isfinite(R).all():  # (a finite norm: every entry is finite)
                return None
            scale = _l2(st.force) + abs(lam) * self._ref_norm + self.dead_scale
            if it > 1 and rn <= self.rtol * scale + self.floor(u, lam, u_max):
                return _Step(StepStart(u, lam, st.law_state), it - 1, f_full, st, lin, ds)
            try:
                du, dl = self.controller.correction(self.problem, lin, R, u, lam, start, pred, ds)
            except SolverError:
                return None
            if not (np.isfinite(du).all() and math.isfinite(dl)):
                return None
            u, lam = u + du, lam + dl
            if it > 1 and _l2(du) <= 1e-14 * lscale and rn <= 1e-6 * scale:
                _, f_full, st, lin, _ = self.evaluate(u, lam, start.law_state)
                return _Step(StepStart(u, lam, st.law_state), it, f_full, st, lin, ds)
        return None

    def step(self, start: StepStart, lin: Linear, t_new: FloatArray, ds: float) -> _Step | Refused:
        """One predictor–corrector step, or why it failed."""
        pred = self.controller.predict(self.problem, start, lin, t_new, ds, self.lam_max)
        if isinstance(pred, Refused):
            return pred
        res = self.correct(start, pred, ds)
        if res is None:
            return Refused("Newton did not converge")
        if lin.fact is not None and self.controller.rejects_jumps and not self._broke(start, res):
            corr = _l2(res.start.u - start.u - pred[:-1])
            size = _l2(pred[:-1])
            if corr > self.jump_factor * size and corr > 1e-12:
                return _Jump("the corrector jumped to a distant branch", ratio=float(corr / max(size, 1e-300)),
                             point=res)
        inc = np.append(res.start.u - start.u, res.start.lam - start.lam)
        if float(inc[:-1] @ t_new[:-1]) + self.psi2 * float(inc[-1] * t_new[-1]) < 0:
            return Refused("the corrector turned back along the path")  # e.g. on an earlier point: retried smaller
        return res

    def _broke(self, start: StepStart, res: _Step) -> bool:
        """Whether a member broke in the step (its law's state event is a rupture): the path jumps there, and the
        jump is the structure's, not the corrector's."""
        if not self.has_state:
            return False
        s = self.problem.assembler.structure
        began = np.flatnonzero(_began(start.law_state, res.start.law_state, s.n_members) & self.stateful)
        return any(s.laws[int(s.law[m])].state_event == "rupture" for m in began)

    def step_with_cutbacks(self, start: StepStart, lin: Linear, t_new: FloatArray, ds: float, ds_min: float
                           ) -> _Step | Refused:
        jump: _Jump | None = None
        while True:
            result = self.step(start, lin, t_new, ds)
            if isinstance(result, _Step) or result.fatal:
                return result
            if isinstance(result, _Jump):
                # a jump to another branch corrects by a distance that does not shrink with the step, so its ratio
                # to the predictor grows as the step is cut back; a kink of the path at the start (a cable going
                # slack or yielding right there: the tangent is the stiffer side's) corrects in proportion, and
                # the ratio stays: that step is the path's
                if jump is not None and result.ratio <= 1.05 * jump.ratio and result.point is not None:
                    return result.point
                jump = result
            self.n_rejected += 1
            log.info("step at λ = %.6g: %s; cut back to %.4g", start.lam, result.reason, 0.5 * ds)
            ds *= 0.5
            if not abs(ds) >= max(ds_min, np.finfo(float).tiny):  # (halving a subnormal step ends at 0)
                return Refused(f"step size fell below its minimum {ds_min:.3g} at λ = {start.lam:.6g} "
                               f"({result.reason}); {self.controller.failure_hint}", fatal=True)

    def bracket(self, start: StepStart, lin: Linear, t_new: FloatArray, lo: float, hi: float,
                same: Callable[[_Step], bool], scale: float, n_bisect: int = 60) -> tuple[_Step | None, _Step | None]:
        """Bisect the step length in [lo, hi] for the first point where ``same(point)`` turns false (the inertia of
        K_ff, the slack pattern of the cables, the sign of an event function differs from the start's). Returns
        the last point still the same (None: the bracket's start) and the first that is not, to 1e-10 ``scale``."""
        last: _Step | None = None
        first: _Step | None = None
        for _ in range(n_bisect):
            mid = 0.5 * (lo + hi)
            r = self.step(start, lin, t_new, mid)
            if not isinstance(r, _Step):
                break
            if same(r):
                lo, last = mid, r
            else:
                hi, first = mid, r
            if abs(hi - lo) <= 1e-10 * abs(scale):
                break
        return last, first

    def locate(self, start: StepStart, lin: Linear, t_new: FloatArray, ds: float, same: Callable[[_Step], bool]
               ) -> _Step | None:
        """The first point of the step where ``same`` turns false (see :meth:`bracket`)."""
        return self.bracket(start, lin, t_new, 0.0, ds, same, ds)[1]

    # ------------------------------------------------------------------ recording and events
    def positions(self, r: _Step) -> FloatArray:
        """The node positions (n_nodes, dim) [m] of a converged point."""
        return self.problem.positions(r.start.u, r.start.lam)

    def point(self, r: _Step) -> PathPoint:
        p = self.problem
        u, lam = r.start.u, r.start.lam
        return PathPoint(lam, p.positions(u, lam), p.displacement(u, lam), p.reactions(r.f_full), r.st.force,
                         r.st.stretch)

    def record(self, r: _Step) -> None:
        pts, p = self.points, self.problem
        u, lam = r.start.u, r.start.lam
        pts.lam.append(lam)
        pts.x.append(p.positions(u, lam))
        pts.reactions.append(p.reactions(r.f_full))
        pts.member_force.append(r.st.force.copy())
        pts.iterations.append(r.iterations)
        if self.has_state:
            pts.law_state.append(r.start.law_state.copy())
        if self.stability:
            pts.lowest_eigenvalue.append(lowest_eigenvalue_only(r.lin.K) if r.lin.K.shape[0] else math.nan)
            pts.negative_pivots.append(negative_count(r.lin))

    def load_measure(self, i: int) -> float:
        """Generalized force conjugate to λ: f_ref·u-work plus reaction work on the prescribed pattern."""
        r = self.points.reactions[i]
        return float(np.sum(r * self.problem.prescribed)) + self.points.lam[i] * float(
            self.problem.f_ref @ self.problem.f_ref)

    def _lam_sign(self, r: _Step | None, t_new: FloatArray) -> float:
        """Sign of dλ/ds at a point (the step's start when None)."""
        if r is None:
            return float(np.sign(t_new[-1]))
        try:
            return float(np.sign(self.controller.tangent(self.problem, r.lin, t_new)[-1]))
        except SolverError:
            return 0.0

    def _count_changes(self, start: StepStart, lin: Linear, t_new: FloatArray, result: _Step, neg_before: int,
                       n_sub: int) -> list[tuple[_Step | None, float, float, int, int]]:
        """Sub-steps (point at a, a, b, count at a, count at b) in which the number of negative eigenvalues
        changes, from the count at ``n_sub`` equally spaced points of the step."""
        ds = result.ds
        marks: list[tuple[_Step | None, float, int]] = [(None, 0.0, neg_before)]
        for j in range(1, n_sub):
            r = self.step(start, lin, t_new, ds * j / n_sub)
            if isinstance(r, _Step):
                marks.append((r, ds * j / n_sub, negative_count(r.lin)))
        marks.append((result, ds, negative_count(result.lin)))
        return [(pa, a, b, ca, cb) for (pa, a, ca), (_, b, cb) in zip(marks, marks[1:], strict=False) if ca != cb]

    def _changes_in(self, start: StepStart, lin: Linear, t_new: FloatArray, scale: float,
                    span: tuple[_Step | None, float, float, int, int]) -> list[tuple[_Step, int, int]]:
        """Each change of the inertia between a and b, located by bisection: (point, count before, count after)."""
        _, a, b, count, target = span
        found: list[tuple[_Step, int, int]] = []
        while count != target and len(found) < 64:
            def same(r: _Step, c: int = count) -> bool:
                return negative_count(r.lin) == c

            hi = self.bracket(start, lin, t_new, a, b, same, scale)[1]
            if hi is None:
                break
            new = negative_count(hi.lin)
            found.append((hi, count, new))
            a, count = hi.ds, new
        return found

    def _critical_points(self, start: StepStart, lin: Linear, t_new: FloatArray, result: _Step,
                         changes: list[tuple[_Step, int, int]]) -> list[tuple[_Step, int, int, bool]]:
        """Merge changes that are one point (a multiple eigenvalue that round-off split by < 1e-7 in λ), and label
        each: a limit point when dλ/ds has opposite signs a little before and a little after it (at a quarter of
        the distance to its neighbours, at most 1e-3 of the step: far enough for the sign to mean something)."""
        merged: list[tuple[_Step, int, int]] = []
        for hi, before, after in changes:
            if merged and abs(hi.start.lam - merged[-1][0].start.lam) <= 1e-7 * max(abs(hi.start.lam), 1e-300) \
                    and abs(hi.ds - merged[-1][0].ds) <= 1e-5 * abs(result.ds):
                merged[-1] = (merged[-1][0], merged[-1][1], after)
            else:
                merged.append((hi, before, after))
        ds = result.ds
        sig = [0.0] + [m[0].ds for m in merged] + [ds]
        out = []
        for i, (at, before, after) in enumerate(merged, start=1):
            d = min(0.25 * abs(sig[i] - sig[i - 1]), 0.25 * abs(sig[i + 1] - sig[i]), 1e-3 * abs(ds))
            signs = []
            for probe in (sig[i] - np.copysign(d, ds), sig[i] + np.copysign(d, ds)):
                r = self.step(start, lin, t_new, probe) if d > 0 else at
                signs.append(self._lam_sign(r if isinstance(r, _Step) else at, t_new))
            out.append((at, before, after, signs[0] * signs[1] < 0))
        return out

    def stability_events(self, k: int, start: StepStart, lin: Linear, t_new: FloatArray, result: _Step,
                         neg_before: int) -> tuple[_Step, FloatArray | None]:
        """Every limit point and bifurcation inside the step, each located where the inertia of K_ff changes and
        labelled by whether dλ/ds changes sign across it; returns the point to continue from and a
        branch-switching predictor (or None). A step in which the count changes by more than one, dλ/ds turns
        without a change of the count, or the labels found do not account for the turn of dλ/ds, is subdivided
        (8, then 64 sub-steps) so that critical points inside one step cannot hide each other."""
        neg_after = negative_count(result.lin)
        flip = self._lam_sign(result, t_new) * self._lam_sign(None, t_new) < 0
        if neg_after == neg_before and not flip:
            return result, None
        found = self._locate_critical(start, lin, t_new, result, neg_before, neg_after, flip)
        if not found:
            self.points.events.append(PathEvent("limit_point" if flip else "bifurcation", k, result.start.lam,
                                                f"det K_ff = 0 (negative eigenvalues {neg_before} → {neg_after}) "
                                                "somewhere in the step (not located)",
                                                negative_eigenvalues=(neg_before, neg_after),
                                                x=self.positions(result)))
        switch = self._report_critical(k, t_new, found)
        return switch if switch is not None else (result, None)

    def _locate_critical(self, start: StepStart, lin: Linear, t_new: FloatArray, result: _Step, neg_before: int,
                         neg_after: int, flip: bool) -> list[tuple[_Step, int, int, bool]]:
        """The critical points of a step: bisected directly when the count changes by one, else (or when the
        labels do not account for the turn of dλ/ds) over 8, then 64 sub-steps."""
        found: list[tuple[_Step, int, int, bool]] = []
        if abs(neg_after - neg_before) == 1:
            found = self._critical_points(start, lin, t_new, result, self._changes_in(
                start, lin, t_new, result.ds, (None, 0.0, result.ds, neg_before, neg_after)))
        for n_sub in (8, 64):
            if found and (sum(f[3] for f in found) % 2 == 1) == flip:
                break
            found = self._critical_points(start, lin, t_new, result, [
                f for span in self._count_changes(start, lin, t_new, result, neg_before, n_sub)
                for f in self._changes_in(start, lin, t_new, result.ds, span)])
        return found

    def _report_critical(self, k: int, t_new: FloatArray, found: list[tuple[_Step, int, int, bool]]
                         ) -> tuple[_Step, FloatArray] | None:
        """One event per located critical point; the branch switch at the first bifurcation, when asked for."""
        switch: tuple[_Step, FloatArray] | None = None
        for at, before, after, is_limit in found:
            detail = (f"det K_ff = 0 (negative eigenvalues {before} → {after}); "
                      + ("dλ/ds changes sign: load-factor extremum" if is_limit
                         else "no load-factor extremum: bifurcation"))
            self.points.events.append(PathEvent("limit_point" if is_limit else "bifurcation", k, at.start.lam,
                                                detail, located=True, negative_eigenvalues=(before, after),
                                                x=self.positions(at)))
            if not is_limit and switch is None and self.branch_switch and isinstance(self.controller, ArcLength):
                switch = (at, self._switch_direction(k, at, t_new))
        return switch

    def _switch_direction(self, k: int, at: _Step, t_new: FloatArray) -> FloatArray:
        """The critical eigenvector (made orthogonal to the path), the predictor that leaves for the other branch."""
        self.branch_switch = False  # once
        _, phi = lowest_eigenvalue(at.lin.K)
        tu = t_new[:-1]
        phi = phi - (phi @ tu) * tu / max(float(tu @ tu), 1e-300)
        self.points.events.append(PathEvent("branch_switch", k, at.start.lam,
                                            "next predictor along the critical eigenvector", located=True,
                                            x=self.positions(at)))
        return np.append(phi / np.linalg.norm(phi), 0.0)

    def switch_events(self, k: int, start: StepStart, lin: Linear, t_new: FloatArray, result: _Step,
                      prev_slack: NDArray[np.bool_], bisect: bool) -> NDArray[np.bool_]:
        """Cables that went slack or taut inside the step (the kink located by bisection)."""
        slack = result.st.slack[self.cables]
        if not np.any(slack != prev_slack):
            return prev_slack
        idx = np.flatnonzero(self.cables)
        loc = (self.locate(start, lin, t_new, result.ds,
                           lambda r: bool(np.array_equal(r.st.slack[self.cables], prev_slack)))
               if self.locate_events and bisect else None)
        at, where = (loc, "located by bisection") if loc is not None else (result, "at the end of the step")
        for kind, word, sel in (("slack", "went slack", slack & ~prev_slack), ("taut", "became taut",
                                                                        ~slack & prev_slack)):
            if sel.any():
                self.points.events.append(PathEvent(kind, k, at.start.lam,  # type: ignore[arg-type]
                                                    f"cables {idx[sel].tolist()} {word} ({where})",
                                                    located=loc is not None, members=tuple(idx[sel].tolist()),
                                                    x=self.positions(at)))
        return slack.copy()

    def yield_events(self, k: int, start: StepStart, lin: Linear, t_new: FloatArray, result: _Step) -> None:
        """Members whose internal state (permanent elongation) began to grow in this step (located by
        bisection)."""
        if not self.has_state:
            return
        s = self.problem.assembler.structure
        began = _began(start.law_state, result.start.law_state, s.n_members) & self.stateful
        if not began.any():
            return
        loc = (self.locate(start, lin, t_new, result.ds,
                           lambda r: not np.any(_began(start.law_state, r.start.law_state, s.n_members)
                                                & self.stateful))
               if self.locate_events else None)
        at, where = (loc, "located by bisection") if loc is not None else (result, "at the end of the step")
        for kind in dict.fromkeys(s.laws[int(i)].state_event for i in s.law[began]):
            members = [int(m) for m in np.flatnonzero(began) if s.laws[int(s.law[m])].state_event == kind]
            what = "broke" if kind == "rupture" else "began to yield"
            self.points.events.append(PathEvent(kind, k, at.start.lam,  # type: ignore[arg-type]
                                                f"members {members} {what} ({where})", located=loc is not None,
                                                members=tuple(members), x=self.positions(at)))

    def user_events(self, k: int, start: StepStart, lin: Linear, t_new: FloatArray, before: PathPoint,
                    result: _Step) -> _Step | None:
        """Events whose value changed sign in the step, located; the located point of a terminal one."""
        after = self.point(result)
        for ev in self.events:
            v0 = ev.value(before)
            if not crossed(ev, v0, ev.value(after)):
                continue
            def same(r: _Step, e: Event = ev, a: float = v0) -> bool:
                return not crossed(e, a, e.value(self.point(r)))

            loc = self.locate(start, lin, t_new, result.ds, same) if self.locate_events else None
            at = loc if loc is not None else result
            self.points.events.append(PathEvent("event", k, at.start.lam, f"{ev.name} ("
                                                + ("located by bisection" if loc else "at the end of the step")
                                                + ")", ev.name, located=loc is not None, x=self.positions(at)))
            if ev.terminal:
                self.terminal_name = ev.name
                return at
        return None


def _check_inputs(problem: StaticProblem, controller: Controller, max_steps: int, solver: str,
                  events: Sequence[Event]) -> None:
    if not isinstance(controller, Controller):
        raise ValidationError("controller", f"must be a tensfem.statics Controller, got {type(controller).__name__}")
    controller.check(problem)
    if max_steps < 1:
        raise ValidationError("max_steps", f"must be ≥ 1, got {max_steps!r}")
    if solver not in SOLVERS:
        raise ValidationError("solver", f"unknown solver {solver!r}; use {', '.join(SOLVERS)}")
    for ev in events:
        check_event(ev, problem.structure, problem.structure.fixed | (problem.prescribed != 0))


#: the name of the terminal event that lands a path on ``lam_max`` (any controller but load control, which steps
#: onto it exactly)
LAM_MAX_EVENT = "λ reaches lam_max"


def _with_lam_max(controller: Controller, lam_max: float | None, events: Sequence[Event]) -> tuple[Event, ...]:
    if lam_max is None:
        return tuple(events)
    if not (math.isfinite(lam_max) and lam_max > 0):
        raise ValidationError("lam_max", f"must be positive and finite (λ grows from 0), got {lam_max!r}")
    if isinstance(controller, LoadControl):
        return tuple(events)
    return (*events, LoadFactorReaches(lam_max, terminal=True, direction=1, name=LAM_MAX_EVENT))


def trace_path(problem: StaticProblem, controller: Controller, *, lam_max: float | None = None,
               max_steps: int = 1000, stop: Callable[[FloatArray, float], bool] | None = None,
               events: Sequence[Event] = (), rtol: float = 1e-11, stability: bool = True,
               locate_events: bool = True, branch_switch: bool = False, jump_factor: float = 1.0,
               progress: Callable[[int, float], None] | None = None, solver: str = "auto",
               backend: str = "auto") -> EquilibriumPath:
    """Trace the equilibrium path of ``problem`` from λ = 0 at ``problem.x0``.

    Parameters
    ----------
    problem : StaticProblem
    controller : LoadControl, DisplacementControl, ArcLength (or another :class:`Controller`)
    lam_max : stop once λ reaches this value (> 0): load control steps onto it, any other controller locates it by
        bisection inside the step that crosses it
    max_steps : bound on converged steps
    stop : optional ``stop(x, lam) -> bool`` evaluated after each converged step
    events : event objects (:mod:`tensfem.statics.events`), located by bisection; a terminal one ends the path at
        the located point
    rtol : Newton tolerance, relative to the size of the member forces and applied loads
    stability : record the lowest eigenvalue and inertia of K_ff at every converged point
    locate_events : bisect a step in which the inertia of K_ff changes so that the reported limit point or
        bifurcation lies where det K_ff = 0 (to ~1e-10 of the step), not at the end of the step; likewise a step
        in which cables go slack or taut, so that the event's λ is the kink of the path, and user events
    branch_switch : at the first bifurcation, perturb along the critical eigenvector and follow that branch
        (arc-length only)
    jump_factor : a converged step whose correction exceeds ``jump_factor`` × its predictor is rejected as a
        jump to another branch (how displacement control fails at a snap-back instead of silently jumping)
    progress : optional callback ``progress(step, lam)``
    solver : sparse factorization of K_ff, as :func:`tensfem.factorize` (``"auto"``, ``"cholmod"``, ``"superlu"``,
        ``"dense"``)
    backend : the evaluation of residual and tangent: ``"numpy"``, ``"numba"`` (two compiled passes, the same
        bits; for a problem whose tangent is dense, without clusters or actuation) or ``"auto"`` (numba once the
        process has imported it or made a few thousand evaluations, where it covers the problem; see
        :mod:`tensfem.statics.fused`)

    Returns
    -------
    EquilibriumPath
        Non-convergence is reported by ``status`` and ``message``, never raised.
    """
    _check_inputs(problem, controller, max_steps, solver, events)
    events = _with_lam_max(controller, lam_max, events)
    t0 = time.perf_counter()
    tr = _Tracer(problem, controller, rtol=rtol, jump_factor=jump_factor, lam_max=lam_max, solver=solver,
                 stability=stability, locate_events=locate_events, branch_switch=branch_switch, events=events,
                 backend=backend)
    log.info("trace_path: %s, step %.4g, %d free DOFs, linear solver %s (dense below %d unknowns), up to %d steps",
             type(controller).__name__, controller.step, problem.n_free, solver, DENSE_LIMIT, max_steps)
    status, message = _run(tr, max_steps, stop, progress)
    if stability and not tr.stability:
        message += " (no stability analysis: the tangent of pulleys slipping with friction is not symmetric)"
    log.info("trace_path: %s; %d points, %d rejected steps, %.3g s", message, len(tr.points.lam), tr.n_rejected,
             time.perf_counter() - t0)
    pts = tr.points
    return EquilibriumPath(
        np.array(pts.lam), np.array(pts.x), np.array(pts.reactions), np.array(pts.member_force),
        np.array(pts.iterations, dtype=np.int64), np.array(pts.lowest_eigenvalue),
        np.array(pts.negative_pivots, dtype=np.int64), np.array(pts.law_state) if tr.has_state else None,
        tuple(pts.events), status, message, tr.counter.n, tr.n_rejected, time.perf_counter() - t0,
        dict(tr.counter.by_method))


def _start(tr: _Tracer) -> _Step | str:
    p = tr.problem
    start = StepStart(np.zeros(p.n_free), 0.0, p.start_law_state)
    R, f_full, st, lin, _ = tr.evaluate(start.u, 0.0, start.law_state)
    if np.linalg.norm(R) > 1e-8 * (_force_scale(st.force, 0.0, p.f_ref) + tr.dead_scale) + 1e-12 * tr.ea_max:
        hint = (": the path starts from x0, which must be the equilibrium under the dead load (settle the problem "
                "first: tensfem.statics.settle)" if p.has_dead_load else "")
        return f"the start is not an equilibrium (|R| = {np.linalg.norm(R):.3e} N){hint}"
    return _Step(start, 0, f_full, st, lin, 0.0)


def _run(tr: _Tracer, max_steps: int, stop: Callable[[FloatArray, float], bool] | None,
         progress: Callable[[int, float], None] | None) -> tuple[int, str]:
    """The path-following loop; returns (status, message)."""
    first = _start(tr)
    if isinstance(first, str):
        return -1, first
    tr.record(first)
    cur, lin = first.start, first.lin
    tr.prev_slack = first.st.slack[tr.cables].copy()
    before = tr.point(first) if tr.events else None  # what the user events' functions read at a step's start
    ds_min, ds_max = tr.controller.bounds()
    ds = float(tr.controller.step)
    tangent: FloatArray | None = None  # unit secant of the last step (u part, λ part)
    perturb: FloatArray | None = None
    k = 0
    while True:
        limit = _limit_reached(tr, k, cur.lam, max_steps, stop is not None)
        if limit is not None:
            return limit
        try:
            t_new = perturb if perturb is not None else tr.controller.tangent(tr.problem, lin, tangent)
        except SolverError as exc:
            return -1, f"step {k + 1}: no path tangent ({exc})"
        perturb = None
        result = tr.step_with_cutbacks(cur, lin, t_new, ds, ds_min)
        if isinstance(result, Refused):
            return -1, f"step {k + 1}: {result.reason}"
        k += 1
        ds = result.ds  # the step that converged, after any cut-backs
        n_events = len(tr.points.events)
        result, perturb, terminal = _detect(tr, k, cur, lin, t_new, result, before)
        _log_step(tr, k, result, ds, n_events)
        tangent = _secant(tr, cur, result, tangent)
        tr.record(terminal if terminal is not None else result)
        _load_maximum(tr, k)
        if terminal is not None:
            if tr.terminal_name == LAM_MAX_EVENT:  # the stop rule, located by bisection
                return 0, f"reached λ = {terminal.start.lam:.6g} in {k} steps (located by bisection)"
            return 1, f"terminal event {tr.terminal_name!r} at step {k}"
        cur, lin, before = result.start, result.lin, tr.point(result) if tr.events else None
        ds = _next_step(tr, ds, result.iterations, ds_min, ds_max)
        if progress is not None:
            progress(k, cur.lam)
        if stop is not None and stop(tr.problem.positions(cur.u, cur.lam), cur.lam):
            return 0, f"stop condition met at step {k}"


def _limit_reached(tr: _Tracer, k: int, lam: float, max_steps: int, has_stop: bool) -> tuple[int, str] | None:
    """The outcome when the load-factor limit or the step budget is reached before step k + 1, else None."""
    if tr.lam_max is not None and lam >= tr.lam_max * (1 - 1e-12):
        return 0, f"reached λ = {lam:.6g} in {k} steps"
    if k >= max_steps:
        if tr.has_target or has_stop:
            return -1, f"reached max_steps = {max_steps} before the stop rule"
        return 0, f"reached max_steps = {max_steps} (the only stop rule)"
    return None


def _log_step(tr: _Tracer, k: int, result: _Step, ds: float, n_events: int) -> None:
    log.debug("step %d: λ = %.6g, %d Newton iterations, step length %.4g", k, result.start.lam,
              result.iterations, abs(ds))
    for ev in tr.points.events[n_events:]:
        log.info("step %d: %s at λ = %.6g: %s", k, ev.kind, ev.load_factor, ev.detail)


def _secant(tr: _Tracer, cur: StepStart, result: _Step, tangent: FloatArray | None) -> FloatArray | None:
    """The unit secant of the step just taken (u part, λ part); the previous one when the step did not move."""
    inc = np.append(result.start.u - cur.u, result.start.lam - cur.lam)
    norm = _l2(inc)  # (numpy's norm of a vector, √(v·v))
    if norm > 0:
        return inc / max(psi_norm(inc, tr.psi2), norm * 1e-300, 1e-300)
    return tangent


def _detect(tr: _Tracer, k: int, cur: StepStart, lin: Linear, t_new: FloatArray, result: _Step,
            before: PathPoint | None) -> tuple[_Step, FloatArray | None, _Step | None]:
    """Events inside a converged step: stability (and a branch switch), user events, yielding, slack/taut.
    Returns the point to continue from, a branch-switching predictor, and the point of a terminal event."""
    perturb = None
    if tr.stability and tr.locate_events and tr.points.negative_pivots:
        result, perturb = tr.stability_events(k, cur, lin, t_new, result, tr.points.negative_pivots[-1])
    terminal = tr.user_events(k, cur, lin, t_new, before, result) if before is not None else None
    tr.yield_events(k, cur, lin, t_new, result)
    tr.prev_slack = tr.switch_events(k, cur, lin, t_new, result, tr.prev_slack, bisect=perturb is None)
    return result, perturb, terminal


def _next_step(tr: _Tracer, ds: float, iterations: int, ds_min: float, ds_max: float) -> float:
    """Adapt the step towards the controller's target number of Newton iterations (×0.5 … ×2)."""
    factor = min(max(math.sqrt(tr.controller.target_iterations / max(iterations, 1)), 0.5), 2.0)
    return float(min(max(abs(ds) * factor, ds_min), ds_max)) * (1 if ds > 0 else -1)


def _load_maximum(tr: _Tracer, k: int) -> None:
    """A maximum of the generalized reaction at the previous point (prescribed-displacement problems)."""
    if len(tr.points.lam) >= 3 and tr.problem.has_prescribed:
        l0, l1, l2 = tr.load_measure(-3), tr.load_measure(-2), tr.load_measure(-1)
        if l1 > l0 and l1 > l2:
            tr.points.events.append(PathEvent("load_maximum", k - 1, tr.points.lam[-2],
                                              f"maximum of the generalized reaction dE/dλ = {l1:.6g} (N·m per unit λ)"))



def settle(problem: StaticProblem, *, steps: int = 10, max_steps: int = 1000, solver: str = "auto",
           rtol: float = 1e-11) -> StaticProblem:
    """The problem started from its equilibrium under the dead load (weights, gravity): :func:`settled` with the
    prescribed DOFs held where they are, the result replacing ``x0``. Displacements of the settled problem stay
    relative to the structure as given, so its path starts with the sag. A problem without a dead load is
    returned as it is."""
    if not problem.has_dead_load:
        return problem
    s = problem.structure
    held = s.replace(fixed=s.fixed | (problem.prescribed != 0))
    return replace(problem, x0=settled(held, problem.dead_load, None, problem.x0, steps=steps, max_steps=max_steps,
                                       solver=solver, rtol=rtol))


def settled(structure: Structure, dead_load: ArrayLike | None, gravity: ArrayLike | None = None,
            x0: ArrayLike | None = None, *, steps: int = 10, max_steps: int = 1000, solver: str = "auto",
            rtol: float = 1e-11) -> FloatArray:
    """The positions at equilibrium under a dead load and/or gravity, traced by load control from ``x0`` (the
    structure's nodes when omitted) to the full load in ``steps`` steps.

    A :class:`~tensfem.errors.SolverError` says why when the structure cannot carry the load (a mechanism, a limit
    point below the full load), or when settling yields a member (the settled law state would be lost)."""
    if not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 1):
        raise ValidationError("settle.steps", f"must be a positive integer, got {steps!r}")
    shape = (structure.n_nodes, structure.dim)
    dead = np.zeros(shape) if dead_load is None else np.asarray(dead_load, dtype=np.float64)
    if gravity is not None:
        dead = dead + gravity_force(structure, gravity)
    start = structure.nodes if x0 is None else np.asarray(x0, dtype=np.float64)
    if not np.any(dead != 0):
        return start.copy()
    sub = StaticProblem(structure, load=np.where(structure.fixed, 0.0, dead), x0=start)
    path = trace_path(sub, LoadControl(step=1.0 / steps), lam_max=1.0, max_steps=max_steps, solver=solver,
                      rtol=rtol, stability=False, locate_events=False)
    if not path.success or not path.load_factor.size or abs(path.load_factor[-1] - 1.0) > 1e-9:
        reached = float(path.load_factor[-1]) if path.load_factor.size else 0.0
        raise SolverError(f"settling under the dead load stopped at {reached:.4g} of it: {path.message}")
    if path.law_state is not None and np.any(path.law_state[-1] != 0):
        raise SolverError("settling under the dead load yielded members; trace the dead load as a path of its own")
    return path.x[-1]
