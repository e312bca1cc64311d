"""Path-following: one Newton corrector, several controllers, adaptive steps, stability and events.

Controllers (all share :func:`_correct` and the core's linear solver):

* :class:`LoadControl` – λ is stepped (the classic load- or prescribed-displacement control; with a
  ``prescribed`` pattern in the problem this is displacement control of a DOF group).
* :class:`DisplacementControl` – one free DOF is stepped and λ becomes an unknown (Batoz–Dhatt).
* :class:`ArcLength` – Crisfield's spherical (ψ > 0) / cylindrical (ψ = 0) constraint
  |Δu|² + ψ² Δλ² = Δs² with root selection by the angle to the previous increment, or Riks' normal plane
  (``variant="riks"``).

Zero-stiffness starts. The arc-length and displacement controllers solve the bordered system
[[K, −q], [aᵀ, b]] whenever K alone is singular; at a sonic-vacuum start (two-string with l̄ = l0, zero
self-stress prism) that system is regular because q is not orthogonal to K's null vector. The first predictor is
then K's null vector (oriented so that the load does positive work) instead of K⁻¹q. No offset of the state is
ever placed by hand.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from ..errors import SolverError, ValidationError
from ..linalg import Factorization, factorize, lowest_eigenvalue
from .problem import StaticProblem

__all__ = ["ArcLength", "DisplacementControl", "EquilibriumPath", "LoadControl", "PathEvent", "trace_path"]

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------- controllers
@dataclass(frozen=True)
class _Steps:
    step: float
    min_step: float | None = None
    max_step: float | None = None
    target_iterations: int = 4
    max_iterations: int = 25

    def bounds(self) -> tuple[float, float]:
        lo = self.min_step if self.min_step is not None else abs(self.step) * 1e-6
        hi = self.max_step if self.max_step is not None else abs(self.step) * 10
        return lo, hi


@dataclass(frozen=True)
class LoadControl(_Steps):
    """Step λ by ``step`` (adapted). Needs a regular K_ff; lands exactly on ``lam_max``."""

    name: str = "load"


@dataclass(frozen=True)
class DisplacementControl(_Steps):
    """Step free DOF ``dof`` (index into the problem's unknowns) by ``step``; λ is an unknown."""

    dof: int = 0
    name: str = "displacement"


@dataclass(frozen=True)
class ArcLength(_Steps):
    """Arc-length control with arc increment ``step`` [m of free-DOF displacement].

    variant : "crisfield" (spherical if ``psi`` > 0, cylindrical if 0) or "riks" (normal plane).
    psi : scale turning λ into the displacement units of the arc length.
    """

    variant: Literal["crisfield", "riks"] = "crisfield"
    psi: float = 0.0
    name: str = "arc-length"


Controller = LoadControl | DisplacementControl | ArcLength


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PathEvent:
    """Something that happened between two converged points ``step − 1`` and ``step``."""

    kind: Literal["limit_point", "load_maximum", "bifurcation", "slack", "taut", "branch_switch"]
    step: int
    lam: float
    detail: str


@dataclass
class EquilibriumPath:
    """Every converged state of a traced path, with counters, events, status and message.

    ``status``: 0 reached the target, 1 stopped at ``max_steps``, −1 failed (see ``message``).
    """

    lam: list[float] = field(default_factory=list)
    x: list[FloatArray] = field(default_factory=list)
    reactions: list[FloatArray] = field(default_factory=list)
    member_force: list[FloatArray] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    lowest_eigenvalue: list[float] = field(default_factory=list)
    negative_pivots: list[int] = field(default_factory=list)
    events: list[PathEvent] = field(default_factory=list)
    status: int = 0
    message: str = ""
    n_factorizations: int = 0
    n_rejected: int = 0
    wall_s: float = 0.0

    @property
    def n_points(self) -> int:
        return len(self.lam)

    def as_arrays(self) -> dict[str, NDArray[Any]]:
        return {"lam": np.array(self.lam), "x": np.array(self.x), "reactions": np.array(self.reactions),
                "member_force": np.array(self.member_force), "iterations": np.array(self.iterations),
                "lowest_eigenvalue": np.array(self.lowest_eigenvalue),
                "negative_pivots": np.array(self.negative_pivots)}


# ---------------------------------------------------------------------------- linear algebra helpers
@dataclass
class _Solver:
    """Which sparse factorization the tracer uses, and how many it made."""

    method: str = "auto"
    n: int = 0


class _Linear:
    """K_ff factorized once per iteration, with a bordered fallback when K is singular."""

    def __init__(self, K: sp.csr_matrix, q: FloatArray, counter: _Solver) -> None:
        self.K = K
        self.q = q
        self.fact: Factorization | None
        try:
            self.fact = factorize(K, method=counter.method)  # type: ignore[arg-type]
            counter.n += 1
        except SolverError:
            self.fact = None
        self._Kq: FloatArray | None = None

    @property
    def Kq(self) -> FloatArray:
        assert self.fact is not None
        if self._Kq is None:
            self._Kq = self.fact.solve(self.q)
        return self._Kq

    def bordered(self, a: FloatArray, b: float, r1: FloatArray, r2: float) -> tuple[FloatArray, float]:
        """Solve [[K, −q], [aᵀ, b]] [x; y] = [r1; r2]."""
        if self.fact is not None:
            y1 = self.fact.solve(r1)
            den = float(a @ self.Kq) + b
            if den != 0.0 and math.isfinite(den):
                y = (r2 - float(a @ y1)) / den
                return y1 + y * self.Kq, y
        n = self.K.shape[0]
        if n <= 400:
            A = np.zeros((n + 1, n + 1))
            A[:n, :n] = self.K.toarray()
            A[:n, n] = -self.q
            A[n, :n] = a
            A[n, n] = b
            try:
                sol = sla.solve(A, np.append(r1, r2))
            except (sla.LinAlgError, ValueError) as exc:
                raise SolverError(f"bordered system singular: {exc}") from exc
        else:
            A = sp.bmat([[self.K, sp.csr_matrix(-self.q[:, None])], [sp.csr_matrix(a[None, :]), b]], format="csc")
            sol = spla.spsolve(A, np.append(r1, r2))
        if not np.all(np.isfinite(sol)):
            raise SolverError("bordered system singular")
        return sol[:n], float(sol[n])

    def solve(self, r: FloatArray) -> FloatArray:
        if self.fact is None:
            raise SolverError("tangent K_ff is singular")
        return self.fact.solve(r)


def _null_direction(K: sp.csr_matrix, q: FloatArray) -> FloatArray:
    """Unit null vector of a singular K, oriented so that the load pattern q does positive work."""
    _, phi = lowest_eigenvalue(K)
    if float(phi @ q) < 0:
        phi = -phi
    return phi / np.linalg.norm(phi)


# ---------------------------------------------------------------------------- the tracer
@dataclass
class _State:
    u: FloatArray
    lam: float


def trace_path(problem: StaticProblem, controller: Controller, *, lam_max: float | None = None,
               max_steps: int = 1000, stop: Callable[[FloatArray, float], bool] | None = None,
               rtol: float = 1e-11, stability: bool = True, locate_events: bool = True,
               branch_switch: bool = False, jump_factor: float = 1.0,
               progress: Callable[[int, float], None] | None = None, solver: str = "auto") -> EquilibriumPath:
    """Trace the equilibrium path of ``problem`` from λ = 0 at ``problem.x0``.

    Parameters
    ----------
    problem : StaticProblem
    controller : LoadControl, DisplacementControl or ArcLength
    lam_max : stop once λ reaches this value (parameter control lands on it exactly)
    max_steps : bound on converged steps
    stop : optional ``stop(x, lam) -> bool`` evaluated after each converged step
    rtol : Newton tolerance, relative to the size of the member forces and applied loads
    stability : record the lowest eigenvalue and inertia of K_ff at every converged point
    locate_events : bisect a step in which the inertia of K_ff changes so that the reported limit point or
        bifurcation lies where det K_ff = 0 (to ~1e-10 of the step), not at the end of the step; likewise a step
        in which cables go slack or taut, so that the event's λ is the kink of the path
    branch_switch : at the first bifurcation, perturb along the critical eigenvector and follow that branch
        (arc-length only)
    jump_factor : a converged step whose correction exceeds ``jump_factor`` × its predictor is rejected as a
        jump to another branch (how displacement control fails at a snap-back instead of silently jumping)
    progress : optional callback ``progress(step, lam)``
    solver : sparse factorization of K_ff, as :func:`tensfem.factorize` (``"auto"``, ``"cholmod"``, ``"superlu"``,
        ``"dense"``)

    Returns
    -------
    EquilibriumPath
        Non-convergence is reported by ``status`` and ``message``, never raised.
    """
    if controller.step == 0 or not math.isfinite(controller.step):
        raise ValidationError("controller.step", f"must be non-zero and finite, got {controller.step!r}")
    if max_steps < 1:
        raise ValidationError("max_steps", f"must be ≥ 1, got {max_steps!r}")
    n = problem.n_free
    if isinstance(controller, DisplacementControl) and not 0 <= controller.dof < n:
        raise ValidationError("DisplacementControl.dof", f"must index the {n} unknowns, got {controller.dof}")
    t0 = time.perf_counter()
    if solver not in ("auto", "dense", "cholmod", "superlu"):
        raise ValidationError("solver", f"unknown solver {solver!r}; use auto, dense, cholmod or superlu")
    tr = _Tracer(problem, controller, rtol, jump_factor, lam_max, solver)
    path = EquilibriumPath()
    cables = problem.assembler.structure.is_cable
    state = _State(np.zeros(n), 0.0)
    R, f_full, st = problem.residual(state.u, 0.0)
    if np.linalg.norm(R) > 1e-8 * _force_scale(st.force, 0.0, problem.f_ref) + 1e-12 * tr.ea_max:
        path.status, path.message = -1, f"the start is not an equilibrium (|R| = {np.linalg.norm(R):.3e} N)"
        return path
    lin = _Linear(*problem.tangent(state.u, 0.0, st), tr.counter)
    _record(path, problem, state, f_full, st, 0, lin, stability)
    prev_slack = st.slack[cables].copy()
    ds_min, ds_max = controller.bounds()
    ds = float(controller.step)
    tangent: FloatArray | None = None  # unit secant of the last step (u part, λ part)
    perturb: FloatArray | None = None
    switched = False
    k = 0
    while True:
        if lam_max is not None and state.lam >= lam_max * (1 - 1e-12):
            break
        if k >= max_steps:
            path.status, path.message = 1, f"reached max_steps = {max_steps}"
            break
        try:
            t_new = perturb if perturb is not None else tr.tangent(lin, tangent)
        except SolverError as exc:
            path.status, path.message = -1, f"step {k + 1}: no path tangent ({exc})"
            break
        perturb = None
        # ---------------------------------------------------------------- predictor-corrector with cut-backs
        result: _Step | str = "no step"
        while True:
            result = tr.step(state, lin, t_new, ds)
            if isinstance(result, _Step):
                break
            if result.startswith("fatal:"):
                break
            path.n_rejected += 1
            ds *= 0.5
            if abs(ds) < ds_min:
                break
        if not isinstance(result, _Step):
            path.status = -1
            if result.startswith("fatal:"):
                path.message = f"step {k + 1}: {result[6:]}"
            else:
                hint = ("a snap-back or limit point this controller cannot pass — try ArcLength"
                        if not isinstance(controller, ArcLength) else "arc-length failed after its cut-backs")
                path.message = (f"step {k + 1}: step size fell below its minimum {ds_min:.3g} at "
                                f"λ = {state.lam:.6g} ({result}); {hint}")
            break
        k += 1
        neg_before = path.negative_pivots[-1] if path.negative_pivots else None
        # ---------------------------------------------------------------- events inside the step
        new_lin = result.lin
        neg_after = _negative_count(new_lin)
        if stability and locate_events and neg_before is not None and neg_after != neg_before:
            loc = tr.locate(state, lin, t_new, result.ds,
                            lambda r, nb=neg_before: _negative_count(r.lin) == nb)  # type: ignore[misc]
            at = loc if loc is not None else result
            t_end = tr.tangent_or_none(new_lin, t_new)
            is_limit = t_end is not None and t_end[-1] * t_new[-1] < 0
            kind: Literal["limit_point", "bifurcation"] = "limit_point" if is_limit else "bifurcation"
            detail = (f"det K_ff = 0 (negative eigenvalues {neg_before} → {neg_after}); "
                      + ("dλ/ds changes sign: load-factor extremum" if is_limit
                         else "no load-factor extremum: bifurcation"))
            path.events.append(PathEvent(kind, k, at.state.lam, detail))
            if kind == "bifurcation" and branch_switch and not switched and isinstance(controller, ArcLength):
                _, phi = lowest_eigenvalue(at.lin.K)
                tu = t_new[:-1]
                phi = phi - (phi @ tu) * tu / max(float(tu @ tu), 1e-300)
                perturb = np.append(phi / np.linalg.norm(phi), 0.0)
                switched = True
                result = at  # restart from the located bifurcation point
                path.events.append(PathEvent("branch_switch", k, at.state.lam,
                                             "next predictor along the critical eigenvector"))
        start, start_lin = state, lin  # the step's start, for locating slack/taut switches inside it
        inc = np.append(result.state.u - state.u, result.state.lam - state.lam)
        if np.linalg.norm(inc) > 0:
            tangent = inc / max(_norm(inc, tr.psi2), float(np.linalg.norm(inc)) * 1e-300, 1e-300)
        state, lin = result.state, result.lin
        load_prev = _load_measure(path, problem, -1)
        _record(path, problem, state, result.f_full, result.st, result.iterations, lin, stability)
        if len(path.lam) >= 3 and np.any(problem.prescribed):
            l0, l1 = _load_measure(path, problem, -3), load_prev
            if l1 > l0 and l1 > _load_measure(path, problem, -1):
                path.events.append(PathEvent("load_maximum", k - 1, path.lam[-2],
                                             f"maximum of the generalized reaction dE/dλ = {l1:.6g} (N·m per unit λ)"))
        slack = result.st.slack[cables]
        if np.any(slack != prev_slack):
            idx = np.flatnonzero(cables)
            lam_at, where = state.lam, "at the end of the step"
            if locate_events and perturb is None:  # bisect the step for the switch (a kink of the path)
                loc = tr.locate(start, start_lin, t_new, result.ds,
                                lambda r, b=prev_slack: bool(np.array_equal(r.st.slack[cables], b)))  # type: ignore[misc]
                if loc is not None:
                    lam_at, where = loc.state.lam, "located by bisection"
            for kind2, sel in (("slack", slack & ~prev_slack), ("taut", ~slack & prev_slack)):
                if sel.any():
                    word = "went slack" if kind2 == "slack" else "became taut"
                    path.events.append(PathEvent(kind2, k, lam_at,  # type: ignore[arg-type]
                                                 f"cables {idx[sel].tolist()} {word} ({where})"))
            prev_slack = slack.copy()
        factor = float(np.clip(math.sqrt(controller.target_iterations / max(result.iterations, 1)), 0.5, 2.0))
        ds = float(np.clip(abs(ds) * factor, ds_min, ds_max)) * (1 if ds > 0 else -1)
        if progress is not None:
            progress(k, state.lam)
        if stop is not None and stop(problem.positions(state.u, state.lam), state.lam):
            path.message = f"stop condition met at step {k}"
            break
    if path.status == 0 and not path.message:
        path.message = f"reached λ = {state.lam:.6g} in {k} steps"
    path.n_factorizations = tr.counter.n
    path.wall_s = time.perf_counter() - t0
    return path


@dataclass
class _Step:
    state: _State
    iterations: int
    f_full: FloatArray
    st: Any
    lin: _Linear
    ds: float


class _Tracer:
    """Predictor + corrector for one controller; ``step`` returns a converged _Step or a reason string."""

    def __init__(self, problem: StaticProblem, controller: Controller, rtol: float, jump_factor: float,
                 lam_max: float | None, solver: str = "auto") -> None:
        self.problem = problem
        self.controller = controller
        self.rtol = rtol
        self.jump_factor = jump_factor
        self.lam_max = lam_max
        self.counter = _Solver(solver)
        st = problem.assembler.structure
        self.ea_max = float(st.axial_stiffness.max())
        self._k_max = float(np.max(st.axial_stiffness / st.rest_length))
        self._l_max = float(st.rest_length.max())
        self._sqrt_n = math.sqrt(st.n_members)
        # arc-length measures steps in displacement (ψ scales λ); the other controllers only need a direction
        self.psi2 = controller.psi**2 if isinstance(controller, ArcLength) else 1.0

    def floor(self, u: FloatArray, lam: float) -> float:
        """Round-off floor of the residual norm at (u, λ).

        The stretches come from displacements (:meth:`Assembler.member_state`), so each member force carries an
        error ~ ε_mach k̃ (L + |ΔU|); summed in quadrature over the members. On large, lightly prestressed
        lattices (k̃ ~ 1e7 N/m, 1e5 members, forces ~ 3e-4 N) it lies above rtol × the forces, and without it
        Newton would never stop. Never below the historical 1e-15 × max EA.
        """
        u_max = float(np.abs(self.problem.displacement(u, lam)).max(initial=0.0))
        noise = np.finfo(float).eps * self._k_max * (self._l_max + u_max) * self._sqrt_n
        return max(noise, 1e-15 * self.ea_max)

    def tangent(self, lin: _Linear, prev: FloatArray | None) -> FloatArray:
        """Path tangent oriented by the controller: the controlled DOF (displacement control), λ (load
        control), or continuation of the previous tangent in the arc-length metric."""
        c = self.controller
        n = lin.K.shape[0]
        if isinstance(c, DisplacementControl):
            a = np.zeros(n)
            a[c.dof] = 1.0 if c.step > 0 else -1.0
            du, dl = lin.bordered(a, 0.0, np.zeros(n), 1.0)
            t = np.append(du, dl)
            return t / float(np.linalg.norm(t))
        if isinstance(c, LoadControl):
            t = np.append(lin.Kq, 1.0) if lin.fact is not None else np.append(np.zeros(n), 1.0)
            return t / float(np.linalg.norm(t))
        return _path_tangent(lin, prev, self.psi2)

    def tangent_or_none(self, lin: _Linear, prev: FloatArray | None) -> FloatArray | None:
        try:
            return self.tangent(lin, prev)
        except SolverError:
            return None

    def predict(self, state: _State, lin: _Linear, t_new: FloatArray, ds: float) -> FloatArray | str:
        c = self.controller
        n = state.u.size
        if isinstance(c, LoadControl):
            dlam = ds if self.lam_max is None else min(ds, self.lam_max - state.lam)
            if lin.fact is not None:
                return np.append(lin.Kq * dlam, dlam)
            if np.any(self.problem.prescribed):
                # singular K_ff (e.g. a zero-prestress start): move only the prescribed DOFs and let the
                # corrector work on the tangent at the new λ, which the prescribed motion stiffens
                return np.append(np.zeros(n), dlam)
            return f"fatal:K_ff is singular at λ = {state.lam:.6g}; load control cannot start here (use ArcLength)"
        if isinstance(c, DisplacementControl):
            tu = t_new[c.dof]
            if abs(tu) < 1e-14 * np.linalg.norm(t_new):
                return "fatal:the controlled DOF does not move along the path"
            return t_new * (ds / tu)
        return t_new * ds

    def step(self, state: _State, lin: _Linear, t_new: FloatArray, ds: float) -> _Step | str:
        pred = self.predict(state, lin, t_new, ds)
        if isinstance(pred, str):
            return pred
        res = _correct(self.problem, self.controller, state, pred, ds, self.psi2, self.rtol, self.floor,
                       self.counter)
        if res is None:
            return "Newton did not converge"
        new_state, iters, f_full, st, lin_new = res
        if lin.fact is not None and not isinstance(self.controller, ArcLength):
            corr = np.linalg.norm(new_state.u - state.u - pred[:-1])
            if corr > self.jump_factor * np.linalg.norm(pred[:-1]) and corr > 1e-12:
                return "the corrector jumped to a distant branch"
        return _Step(new_state, iters, f_full, st, lin_new, ds)

    def locate(self, state: _State, lin: _Linear, t_new: FloatArray, ds: float, same: Callable[[_Step], bool],
               n_bisect: int = 40) -> _Step | None:
        """Bisect the step length for the first point where ``same(point)`` turns false (the inertia of K_ff,
        or the slack pattern of the cables, differs from the start's)."""
        lo, hi = 0.0, ds
        best: _Step | None = None
        for _ in range(n_bisect):
            mid = 0.5 * (lo + hi)
            r = self.step(state, lin, t_new, mid)
            if not isinstance(r, _Step):
                return best
            if same(r):
                lo = mid
            else:
                hi, best = mid, r
            if abs(hi - lo) <= 1e-10 * abs(ds):
                break
        return best


def _negative_count(lin: _Linear) -> int:
    if lin.fact is not None:
        return lin.fact.inertia.negative
    ev = np.linalg.eigvalsh(lin.K.toarray()) if lin.K.shape[0] <= 2000 else np.array([lowest_eigenvalue(lin.K)[0]])
    return int(np.sum(ev < -1e-12 * max(float(np.abs(ev).max()), 1e-300)))


def _norm(v: FloatArray, psi2: float) -> float:
    return math.sqrt(float(v[:-1] @ v[:-1]) + psi2 * float(v[-1]) ** 2)


def _force_scale(t: FloatArray, lam: float, f_ref: FloatArray) -> float:
    return float(np.linalg.norm(t) + abs(lam) * np.linalg.norm(f_ref))


def _load_measure(path: EquilibriumPath, problem: StaticProblem, i: int) -> float:
    """Generalized force conjugate to λ: f_ref·u-work plus reaction work on the prescribed pattern."""
    r = path.reactions[i]
    return float(np.sum(r * problem.prescribed)) + path.lam[i] * float(problem.f_ref @ problem.f_ref)


def _path_tangent(lin: _Linear, prev: FloatArray | None, psi2: float) -> FloatArray:
    """Unit tangent (du, dλ) of the path at the current point, continuing the previous direction."""
    n = lin.K.shape[0]
    if prev is None:
        if lin.fact is not None:
            t = np.append(lin.Kq, 1.0)
        else:
            t = np.append(_null_direction(lin.K, lin.q), 0.0)
        return t / _norm_unit(t, psi2)
    # border with the previous tangent in the arc-length metric: (t_u, ψ² t_λ)·t = 1 keeps the direction
    du, dl = lin.bordered(prev[:-1].copy(), psi2 * float(prev[-1]), np.zeros(n), 1.0)
    t = np.append(du, dl)
    return t / _norm_unit(t, psi2)


def _norm_unit(t: FloatArray, psi2: float) -> float:
    nrm = _norm(t, psi2)
    return nrm if nrm > 0 else float(np.linalg.norm(t))


def _record(path: EquilibriumPath, problem: StaticProblem, state: _State, f_full: FloatArray, st: Any,
            iters: int, lin: _Linear, stability: bool) -> None:
    path.lam.append(state.lam)
    path.x.append(problem.positions(state.u, state.lam))
    path.reactions.append(problem.reactions(f_full))
    path.member_force.append(st.force.copy())
    path.iterations.append(iters)
    if stability:
        path.lowest_eigenvalue.append(lowest_eigenvalue(lin.K)[0] if lin.K.shape[0] else math.nan)
        path.negative_pivots.append(_negative_count(lin))


def _correct(problem: StaticProblem, controller: Controller, start: _State, pred: FloatArray, ds: float,
             psi2: float, rtol: float, floor: Callable[[FloatArray, float], float], counter: _Solver
             ) -> tuple[_State, int, FloatArray, Any, _Linear] | None:
    """Newton corrector from the predicted point; None when it does not converge."""
    n = start.u.size
    u = start.u + pred[:-1]
    lam = start.lam + float(pred[-1])
    fixed_lam = isinstance(controller, LoadControl)
    lscale = float(np.abs(problem.assembler.structure.rest_length).max())
    for it in range(1, controller.max_iterations + 1):
        R, f_full, st = problem.residual(u, lam)
        if not np.all(np.isfinite(R)):
            return None
        K, q = problem.tangent(u, lam, st)
        lin = _Linear(K, q, counter)
        scale = _force_scale(st.force, lam, problem.f_ref)
        rn = float(np.linalg.norm(R))
        if it > 1 and rn <= rtol * scale + floor(u, lam):
            return _State(u, lam), it - 1, f_full, st, lin
        try:
            if fixed_lam:
                du, dl = lin.solve(-R), 0.0
            elif isinstance(controller, DisplacementControl):
                a = np.zeros(n)
                a[controller.dof] = 1.0
                g = (u[controller.dof] - start.u[controller.dof]) - float(pred[controller.dof])
                du, dl = lin.bordered(a, 0.0, -R, -g)
            elif not isinstance(controller, ArcLength):
                raise SolverError(f"unknown controller {controller!r}")
            elif controller.variant == "riks" or lin.fact is None:
                a = pred[:-1]
                b = psi2 * float(pred[-1]) if psi2 > 0 else 0.0
                g = float(a @ (u - start.u - pred[:-1])) + b * (lam - start.lam - float(pred[-1]))
                if controller.variant != "riks":  # spherical constraint linearized (singular K)
                    Du, Dl = u - start.u, lam - start.lam
                    a, b = 2 * Du, 2 * psi2 * Dl
                    g = float(Du @ Du) + psi2 * Dl * Dl - ds * ds
                du, dl = lin.bordered(a, b, -R, -g)
            else:
                du, dl = _crisfield(lin, R, u - start.u, lam - start.lam, ds, psi2)
        except SolverError:
            return None
        if not (np.all(np.isfinite(du)) and math.isfinite(dl)):
            return None
        u = u + du
        lam = lam + dl
        if it > 1 and np.linalg.norm(du) <= 1e-14 * lscale and rn <= 1e-6 * scale:
            R, f_full, st = problem.residual(u, lam)
            K, q = problem.tangent(u, lam, st)
            return _State(u, lam), it, f_full, st, _Linear(K, q, counter)
    return None


def _crisfield(lin: _Linear, R: FloatArray, Du: FloatArray, Dl: float, ds: float, psi2: float
               ) -> tuple[FloatArray, float]:
    """One Crisfield iteration: δu = δu_R + δλ δu_q on the sphere |Δu|² + ψ²Δλ² = Δs²."""
    duR = lin.solve(-R)
    duq = lin.Kq
    w = Du + duR
    a1 = float(duq @ duq) + psi2
    a2 = 2 * float(duq @ w) + 2 * psi2 * Dl
    a3 = float(w @ w) + psi2 * Dl * Dl - ds * ds
    disc = a2 * a2 - 4 * a1 * a3
    if disc < 0:
        raise SolverError("complex roots in the arc-length constraint")
    sq = math.sqrt(disc)
    best: tuple[float, float] | None = None
    for dl in ((-a2 + sq) / (2 * a1), (-a2 - sq) / (2 * a1)):
        new_u = w + dl * duq
        cos = float(new_u @ Du) + psi2 * (Dl + dl) * Dl  # angle with the current increment (Crisfield)
        if best is None or cos > best[0]:
            best = (cos, dl)
    assert best is not None
    return duR + best[1] * duq, best[1]
