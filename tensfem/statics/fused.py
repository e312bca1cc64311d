"""The fused evaluation of a static problem: residual, member state and dense tangent in two compiled passes.

On a small structure (the 24-member star dome has 21 unknowns) the path's time goes into the Python and numpy
dispatch of the thirty-odd array operations of one evaluation, not into arithmetic. :class:`FusedEvaluator`
replaces them by two numba kernels (:mod:`tensfem.statics._fused_kernels`): positions, displacements, member
lengths, directions and stretches; then, after the member laws (numpy, so that every law, a user's own included,
runs as it does elsewhere), the nodal forces, the member blocks and K_ff. Both kernels repeat the numpy path's
operations in its order, so a path traced either way has the same bits; the backend changes the speed only.

``trace_path(..., backend=...)``: "numpy" never fuses; "numba" fuses from the first evaluation (refused in one line
where numba is missing or the problem has what the kernels do not cover: clusters, actuation, a tangent too large
to be dense); "auto" (the default) fuses where it may once numba is already imported in the process or the
process has made ``FUSED_AFTER`` evaluations on the numpy path, so that one short trace does not pay numba's
import (about half a second) while a sweep or a long path gets the fused speed.
"""

from __future__ import annotations

import functools
import sys
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..assembly import MemberState
from ..errors import SolverError, ValidationError
from ..laws import Cable, LinearElastic, MemberLaw
from ..linalg import dense_factorization
from .controllers import ArcLength, Controller, LoadControl, StepStart
from .linear import Linear, SolverCounter

if TYPE_CHECKING:
    from .problem import StaticProblem

__all__ = ["BACKENDS", "FUSED_AFTER", "Corrected", "Evaluation", "FusedCorrector", "FusedEvaluator", "corrector_gap",
           "fused_gap"]

FloatArray = NDArray[np.float64]
BACKENDS = ("auto", "numpy", "numba")
#: numpy-path evaluations in this process after which ``backend="auto"`` takes the fused one (a few tenths of a
#: second of small evaluations: about numba's import)
FUSED_AFTER = 2000
_numpy_evaluations = 0
#: the laws the compiled corrector evaluates itself, by exact type, with their kernel codes
_COMPILED_LAWS: dict[type[MemberLaw], int] = {LinearElastic: 0, Cable: 1}


@functools.cache
def numba_installed() -> bool:
    try:
        import numba  # noqa: F401
    except Exception:
        return False
    return True


def numba_imported() -> bool:
    """Whether this process has imported numba already (then the fused evaluation costs no import)."""
    return "numba" in sys.modules


def fused_gap(problem: StaticProblem, dense: bool) -> str | None:
    """What keeps ``problem`` from the fused evaluation (a phrase), or None when it may take it."""
    asm = problem.assembler
    if asm.clusters is not None or asm.capstan is not None:
        return "clustered cables"
    if problem.actuation is not None:
        return "actuation"
    if not dense:
        return "a tangent factorized sparse"
    return None


def check_backend(backend: str, problem: StaticProblem, dense: bool) -> None:
    """Refuse an unknown backend, or "numba" where it cannot run, in one line."""
    if backend not in BACKENDS:
        raise ValidationError("backend", f"unknown backend {backend!r}; use {', '.join(BACKENDS)}")
    if backend != "numba":
        return
    if not numba_installed():
        raise ValidationError("backend", "'numba' needs numba (pip install tensfem[fast]); use 'auto' or 'numpy'")
    gap = fused_gap(problem, dense)
    if gap is not None:
        raise ValidationError("backend", f"the fused evaluation does not cover {gap}; use 'auto' or 'numpy'")


def wants_fused(backend: str) -> bool:
    """Whether an evaluation now, of a problem the kernels cover, should be the fused one (see the module
    docstring); counts the numpy ones."""
    global _numpy_evaluations
    if backend == "numba":
        return True
    if numba_imported() or _numpy_evaluations >= FUSED_AFTER:
        return numba_installed()
    _numpy_evaluations += 1
    return False


def corrector_gap(problem: StaticProblem, controller: Controller) -> str | None:
    """What keeps a fused path from the compiled corrector (:class:`FusedCorrector`), or None."""
    crisfield = type(controller) is ArcLength and controller.variant == "crisfield"
    if type(controller) is not LoadControl and not crisfield:  # (exact types: a subclass corrects its own way)
        return "a controller other than Crisfield's arc-length or load control"
    if problem.has_prescribed:
        return "a prescribed motion"
    if problem.n_free == 0:
        return "no unknowns"
    s = problem.structure
    if any(type(law) not in _COMPILED_LAWS for law in s.laws):  # the exact type: never a subclass's physics
        return "a member law the compiled corrector does not know"
    return None


class Evaluation(NamedTuple):
    """R(u, λ) on the unknowns, the internal force on every DOF (flat), the member state, the member blocks
    (n_members, dim, dim), K_ff (dense), the positions (n_nodes, dim) and max abs(U) over the displacements."""

    R: FloatArray
    f_full: FloatArray
    state: MemberState
    blocks: FloatArray
    K: FloatArray
    x: FloatArray
    u_max: float


class FusedEvaluator:
    """The residual, full internal force, member state, member blocks and dense K_ff of one problem, through the
    compiled kernels, with the numpy path's bits (:meth:`StaticProblem.residual` and ``tangent``)."""

    def __init__(self, problem: StaticProblem) -> None:
        from . import _fused_kernels as kern

        self._kern = kern
        self.problem = p = problem
        asm = p.assembler
        s = asm.structure
        self._members = np.ascontiguousarray(s.members, dtype=np.int64)
        self._free = np.ascontiguousarray(asm.free_dofs, dtype=np.int64)
        self._red = np.full(s.n_dofs, -1, dtype=np.int64)
        self._red[self._free] = np.arange(self._free.size)
        self._ref = (np.ascontiguousarray(asm._ref_vec), asm._ref_len, asm._ref_stretch)
        self._flat = (p._x0_flat, p._prescribed_flat, p._offset_flat)
        self._rest, self._k, self._laws = s.rest_length, s.stiffness, s.law_set
        self._zero_state = asm.initial_law_state

    def evaluate(self, u: FloatArray, lam: float, law_state: FloatArray | None) -> Evaluation:
        """Everything the corrector needs at (u, λ) from the committed ``law_state``."""
        p, kern = self.problem, self._kern
        n_dofs, (n_m, dim) = self._red.size, self._ref[0].shape
        x, disp = np.empty(n_dofs), np.empty(n_dofs)
        length, direction, stretch = np.empty(n_m), np.empty((n_m, dim)), np.empty(n_m)
        u_max = kern.kinematics(u, float(lam), *self._flat, self._free, self._members, *self._ref, x, disp, length,
                                direction, stretch)
        state = self._zero_state if law_state is None else np.asarray(law_state, dtype=np.float64)
        t, k_t, new_state = self._laws.force(stretch, self._rest, self._k, state)
        f, blocks, K = np.empty(n_dofs), np.empty((n_m, dim, dim)), np.empty((self._free.size, self._free.size))
        kern.forces_and_tangent(t, k_t, length, direction, self._members, self._red, f, blocks, K)
        r = f[self._free] - lam * p.f_ref
        return Evaluation(r - p.f_dead if p.has_dead_load else r, f, MemberState(length, direction, k_t, t, stretch,
                                                                                 new_state),
                          blocks, K, x.reshape(p.x0.shape), u_max)


class Corrected(NamedTuple):
    """A step converged by the compiled corrector: the point, its Newton iterations, the full internal force, the
    member state and K_ff factorized."""

    start: StepStart
    iterations: int
    f_full: FloatArray
    state: MemberState
    lin: Linear


class FusedCorrector:
    """The whole Newton corrector of a step of Crisfield's arc-length or of load control in one compiled call
    (:func:`tensfem.statics._corrector_kernel.crisfield_newton`), with the Python loop's bits.

    ``consts`` are the tracer's (rtol, ‖f_ref‖, k_max, l_max, √n_members, max EA, the length scale of a vanishing
    correction, the dead load's norm; the controller's ψ² goes first, and whether it is load control last).
    :meth:`correct` returns a :class:`Corrected` step, None where Newton failed, or ``FALLBACK`` (an int) where the
    step needs what only the Python loop does (a singular tangent's bordered solve) or might (a 2×2 pivot block near
    singular): the caller then runs that loop on the step from its start.
    """

    def __init__(self, evaluator: FusedEvaluator, controller: Controller, consts: tuple[float, ...],
                 counter: SolverCounter) -> None:
        from numba.extending import get_cython_function_address

        from . import _corrector_kernel as kern

        self._kern = kern
        self.FALLBACK = kern.FALLBACK
        ev, p = evaluator, evaluator.problem
        s = p.structure
        self.problem, self.counter, self.max_iterations = p, counter, controller.max_iterations
        load = 1.0 if isinstance(controller, LoadControl) else 0.0
        self.consts = np.array([controller.psi2(), *consts, load], dtype=np.float64)
        self._geo = (*ev._flat, ev._free, ev._members, *ev._ref, ev._red)
        self._codes = np.array([_COMPILED_LAWS[type(law)] for law in s.laws], dtype=np.int64)[s.law]
        self._loads = (np.ascontiguousarray(p.f_ref), np.ascontiguousarray(p.f_dead))
        self._flags = np.array([p.has_dead_load], dtype=np.int64)
        self._k = np.ascontiguousarray(s.stiffness, dtype=np.float64)
        self._zero_state = ev._zero_state
        addresses = np.array([get_cython_function_address(f"scipy.linalg.cython_{lib}", name)
                              for lib, name in (("lapack", "dsytrf"), ("lapack", "dsytrs"), ("blas", "ddot"))],
                             dtype=np.int64)
        n, n_dofs = p.n_free, ev._red.size
        self._work = (np.empty(n_dofs), *(np.empty(n) for _ in range(6)))
        lower = ord("L")
        self._lp = (addresses, np.array([lower, n, n, n, 0], dtype=np.int32),
                    np.array([lower, n, 1, n, n, 0], dtype=np.int32), np.array([0, 1], dtype=np.int32))

    def correct(self, start: StepStart, pred: FloatArray, ds: float) -> Corrected | int | None:
        p = self.problem
        n, n_dofs = p.n_free, self._work[0].size
        n_m, dim = self._geo[5].shape
        u, x, f = np.empty(n), np.empty(n_dofs), np.empty(n_dofs)
        length, direction, stretch, t, kt = np.empty(n_m), np.empty((n_m, dim)), np.empty(n_m), np.empty(n_m), \
            np.empty(n_m)
        blocks, K, lu = np.empty((n_m, dim, dim)), np.empty((n, n)), np.empty((n, n))
        ipiv, R, kq = np.empty(n, dtype=np.int32), np.empty(n), np.empty(n)
        status, its, lam, made, kq_finite = self._kern.crisfield_newton(
            start.u, float(start.lam), pred, float(ds), self.consts, self.max_iterations, self._geo, self._codes,
            self._k, self._loads, self._flags, self._lp,
            (u, x, f, length, direction, stretch, t, kt, blocks, K, lu, ipiv, R, kq), self._work)
        if status == self._kern.FALLBACK:
            return self.FALLBACK
        if status == self._kern.FAILED:  # (its factorizations count, as the Python loop's would)
            self.counter.count("dense", int(made))
            return None
        try:
            fact = dense_factorization(lu.T, ipiv)
        except SolverError:  # (the kernel has checked: not reached)
            return self.FALLBACK
        state = self._zero_state if start.law_state is None else np.asarray(start.law_state, dtype=np.float64)
        lin = Linear.factorized(K, p.f_ref.copy(), fact, self.counter, int(made), kq if kq_finite else None)
        return Corrected(StepStart(u, float(lam), state), int(its), f, MemberState(length, direction, kt, t, stretch,
                                                                                   state), lin)
