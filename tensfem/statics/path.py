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
class _Linear:
    """K_ff factorized once per iteration, with a bordered fallback when K is singular."""

    def __init__(self, K: sp.csr_matrix, q: FloatArray, counter: list[int]) -> None:
        self.K = K
        self.q = q
        self.fact: Factorization | None
        try:
            self.fact = factorize(K)
            counter[0] += 1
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
               rtol: float = 1e-11, stability: bool = True, branch_switch: bool = False,
               jump_factor: float = 20.0, progress: Callable[[int, float], None] | None = None) -> EquilibriumPath:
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
    branch_switch : at the first bifurcation, perturb along the critical eigenvector and follow that branch
        (arc-length only)
    jump_factor : a converged step whose increment exceeds ``jump_factor`` × its predictor is rejected as a
        jump to another branch (how displacement control fails at a snap-back instead of silently jumping)
    progress : optional callback ``progress(step, lam)``

    Returns
    -------
    EquilibriumPath
        Non-convergence is reported by ``status`` and ``message``, never raised.
    """
    if lam_max is None and stop is None and max_steps is None:
        raise ValidationError("trace_path", "give lam_max, stop or max_steps")
    if controller.step == 0 or not math.isfinite(controller.step):
        raise ValidationError("controller.step", f"must be non-zero and finite, got {controller.step!r}")
    n = problem.n_free
    if isinstance(controller, DisplacementControl) and not 0 <= controller.dof < n:
        raise ValidationError("DisplacementControl.dof", f"must index the {n} unknowns, got {controller.dof}")
    t0 = time.perf_counter()
    path = EquilibriumPath()
    counter = [0]
    asm = problem.assembler
    ea_max = float(asm.structure.axial_stiffness.max())
    cables = asm.structure.is_cable
    state = _State(np.zeros(n), 0.0)
    # converge the start (it is an equilibrium for a self-stressed structure; check it)
    R, f_full, st = problem.residual(state.u, 0.0)
    scale = _force_scale(st.force, 0.0, problem.f_ref)
    if np.linalg.norm(R) > 1e-8 * scale + 1e-12 * ea_max:
        path.status, path.message = -1, f"the start is not an equilibrium (|R| = {np.linalg.norm(R):.3e} N)"
        return path
    lin = _Linear(*problem.tangent(state.u, 0.0, st), counter)
    _record(path, problem, state, f_full, st, 0, lin, stability)
    prev_slack = st.slack[cables].copy()

    ds_min, ds_max = controller.bounds()
    ds = float(controller.step)
    psi2 = controller.psi**2 if isinstance(controller, ArcLength) else 0.0
    tangent: FloatArray | None = None  # (n+1,) previous path tangent (u part, λ part)
    prev_step: FloatArray | None = None
    switched = False
    perturb: FloatArray | None = None
    k = 0
    while k < max_steps:
        if lam_max is not None and state.lam >= lam_max * (1 - 1e-12):
            break
        # ---------------------------------------------------------------- predictor
        try:
            t_new = _path_tangent(lin, tangent, psi2, perturb)
        except SolverError as exc:
            path.status, path.message = -1, f"step {k + 1}: no path tangent ({exc})"
            break
        perturb = None
        step_ok = False
        while not step_ok:
            if isinstance(controller, LoadControl):
                dlam = ds
                if lam_max is not None:
                    dlam = min(dlam, lam_max - state.lam)
                if lin.fact is None:
                    path.status, path.message = -1, (f"step {k + 1}: K_ff is singular at λ = {state.lam:.6g}; "
                                                     "load control cannot start here (use arc-length)")
                    break
                pred = np.append(lin.Kq * dlam, dlam)
            elif isinstance(controller, DisplacementControl):
                tu = t_new[controller.dof]
                if abs(tu) < 1e-14 * np.linalg.norm(t_new):
                    path.status, path.message = -1, f"step {k + 1}: controlled DOF does not move along the path"
                    break
                pred = t_new * (ds / tu)
            else:
                pred = t_new * ds
            res = _correct(problem, controller, state, pred, ds, psi2, rtol, ea_max, counter)
            if res is not None:
                new_state, iters, f_full, st, lin_new = res
                inc = np.append(new_state.u - state.u, new_state.lam - state.lam)
                big = np.linalg.norm(inc) > jump_factor * max(np.linalg.norm(pred), 1e-300)
                if big and not isinstance(controller, ArcLength):
                    res = None
                    reason = "jumped to a distant branch"
            else:
                reason = "Newton did not converge"
            if res is None:
                path.n_rejected += 1
                ds *= 0.5
                if abs(ds) < ds_min:
                    path.status = -1
                    path.message = (f"step {k + 1}: step size fell below its minimum {ds_min:.3g} at "
                                    f"λ = {state.lam:.6g} ({reason}); "
                                    + ("a snap-back or limit point the controller cannot pass — try ArcLength"
                                       if not isinstance(controller, ArcLength) else "arc-length failed"))
                    break
                continue
            step_ok = True
        if not step_ok:
            break
        k += 1
        inc = np.append(new_state.u - state.u, new_state.lam - state.lam)
        prev_tangent_lam = None if tangent is None else tangent[-1]
        tangent = inc / max(_norm(inc, psi2), 1e-300)
        prev_step = inc
        state = new_state
        lin = lin_new
        neg_before = path.negative_pivots[-1] if path.negative_pivots else None
        load_before = _load_measure(path, problem, -1)
        _record(path, problem, state, f_full, st, iters, lin, stability)
        # ---------------------------------------------------------------- events
        t_after = _path_tangent_safe(lin, tangent, psi2)
        if prev_tangent_lam is not None and t_after is not None and t_after[-1] * tangent[-1] < 0 < abs(tangent[-1]):
            path.events.append(PathEvent("limit_point", k, state.lam, "dλ/ds changes sign (load-factor extremum)"))
        if len(path.lam) >= 3:
            l0, l1, l2 = load_before_prev(path, problem), load_before, _load_measure(path, problem, -1)
            if l1 > l0 and l1 > l2 and np.any(problem.prescribed):
                path.events.append(PathEvent("load_maximum", k - 1, path.lam[-2],
                                             f"reaction maximum {l1:.6g} N·(unit pattern)"))
        if stability and neg_before is not None and path.negative_pivots[-1] != neg_before:
            is_limit = any(e.kind == "limit_point" and e.step == k for e in path.events)
            if not is_limit:
                path.events.append(PathEvent("bifurcation", k, state.lam,
                                             f"inertia of K_ff changed from {neg_before} to "
                                             f"{path.negative_pivots[-1]} negative eigenvalues"))
                if branch_switch and not switched and isinstance(controller, ArcLength):
                    _, phi = lowest_eigenvalue(lin.K)
                    phi = phi - (phi @ tangent[:-1]) * tangent[:-1] / max(tangent[:-1] @ tangent[:-1], 1e-300)
                    perturb = np.append(phi / np.linalg.norm(phi), 0.0)
                    switched = True
                    path.events.append(PathEvent("branch_switch", k, state.lam,
                                                 "predictor along the critical eigenvector"))
        slack = st.slack[cables]
        if np.any(slack != prev_slack):
            idx = np.flatnonzero(cables)
            went_slack = idx[slack & ~prev_slack]
            went_taut = idx[~slack & prev_slack]
            if went_slack.size:
                path.events.append(PathEvent("slack", k, state.lam, f"cables {went_slack.tolist()} went slack"))
            if went_taut.size:
                path.events.append(PathEvent("taut", k, state.lam, f"cables {went_taut.tolist()} became taut"))
            prev_slack = slack.copy()
        # ---------------------------------------------------------------- adapt and stop
        lo, hi = ds_min, ds_max
        ds = float(np.clip(ds * np.clip(math.sqrt(controller.target_iterations / max(iters, 1)), 0.5, 2.0), lo, hi))
        if progress is not None:
            progress(k, state.lam)
        if stop is not None and stop(problem.positions(state.u, state.lam), state.lam):
            path.message = f"stop condition met at step {k}"
            break
    else:
        path.status, path.message = 1, f"reached max_steps = {max_steps}"
    if path.status == 0 and not path.message:
        path.message = f"reached λ = {state.lam:.6g} in {k} steps"
    path.n_factorizations = counter[0]
    path.wall_s = time.perf_counter() - t0
    del prev_step
    return path


def _norm(v: FloatArray, psi2: float) -> float:
    return math.sqrt(float(v[:-1] @ v[:-1]) + psi2 * float(v[-1]) ** 2)


def _force_scale(t: FloatArray, lam: float, f_ref: FloatArray) -> float:
    return float(np.linalg.norm(t) + abs(lam) * np.linalg.norm(f_ref))


def _load_measure(path: EquilibriumPath, problem: StaticProblem, i: int) -> float:
    """Generalized force conjugate to λ: f_ref·u-work plus reaction work on the prescribed pattern."""
    r = path.reactions[i]
    return float(np.sum(r * problem.prescribed)) + path.lam[i] * float(problem.f_ref @ problem.f_ref)


def load_before_prev(path: EquilibriumPath, problem: StaticProblem) -> float:
    return _load_measure(path, problem, -3)


def _path_tangent(lin: _Linear, prev: FloatArray | None, psi2: float, perturb: FloatArray | None) -> FloatArray:
    """Unit tangent (du, dλ) of the path at the current point, continuing the previous direction."""
    n = lin.K.shape[0]
    if perturb is not None:
        return perturb
    if prev is None:
        if lin.fact is not None:
            t = np.append(lin.Kq, 1.0)
        else:
            t = np.append(_null_direction(lin.K, lin.q), 0.0)
        return t / _norm_unit(t, psi2)
    a = prev[:-1].copy()
    b = psi2 * float(prev[-1]) if psi2 > 0 else float(prev[-1])
    du, dl = lin.bordered(a, b, np.zeros(n), 1.0)
    t = np.append(du, dl)
    return t / _norm_unit(t, psi2)


def _path_tangent_safe(lin: _Linear, prev: FloatArray, psi2: float) -> FloatArray | None:
    try:
        return _path_tangent(lin, prev, psi2, None)
    except SolverError:
        return None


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
        w, _ = lowest_eigenvalue(lin.K) if lin.K.shape[0] else (math.nan, None)
        path.lowest_eigenvalue.append(w)
        if lin.fact is not None:
            path.negative_pivots.append(lin.fact.inertia.negative)
        else:
            ev = np.linalg.eigvalsh(lin.K.toarray()) if lin.K.shape[0] <= 2000 else np.array([w])
            path.negative_pivots.append(int(np.sum(ev < -1e-12 * max(abs(ev).max(), 1e-300))))


def _correct(problem: StaticProblem, controller: Controller, start: _State, pred: FloatArray, ds: float,
             psi2: float, rtol: float, ea_max: float, counter: list[int]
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
        if it > 1 and rn <= rtol * scale + 1e-15 * ea_max:
            return _State(u, lam), it - 1, f_full, st, lin
        try:
            if fixed_lam:
                du, dl = lin.solve(-R), 0.0
            elif isinstance(controller, DisplacementControl):
                a = np.zeros(n)
                a[controller.dof] = 1.0
                g = (u[controller.dof] - start.u[controller.dof]) - float(pred[controller.dof])
                du, dl = lin.bordered(a, 0.0, -R, -g)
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
