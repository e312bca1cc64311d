"""Linear solves and inertia of symmetric tangents.

``factorize(K)`` picks, in order: a dense LAPACK factorization for small systems (where sparse overhead
dominates); MKL PARDISO's Cholesky L Lᵀ when MKL is installed (``tensfem[pardiso]``), whose success proves
every eigenvalue positive, and an L D Lᵀ where the matrix is not positive definite; CHOLMOD's simplicial L D Lᵀ
when scikit-sparse is installed; scipy's SuperLU with symmetric ordering otherwise. Every path reports the
inertia (counts of negative, zero and positive pivots) by Sylvester's law of inertia: a congruence
P K Pᵀ = L D Lᵀ keeps the signs of the eigenvalues. A tangent that is not symmetric (pulleys slipping with
friction) takes ``factorize_lu`` instead, which solves but gives no inertia.

A :class:`SymbolicCache` (one per equilibrium path: the tangent's pattern never changes) keeps the symbolic
analyses of the pattern, so that each factorization is numeric only: PARDISO's analysed handles
(:mod:`tensfem._pardiso`) and CHOLMOD's fill-reducing ordering; large systems are ordered by nested dissection,
which factorizes 2D lattice tangents faster than AMD. CHOLMOD's supernodal L Lᵀ was slower than its simplicial
L D Lᵀ on these tangents on a 2-core machine (with the reference BLAS; a trial with OpenBLAS did no better), so
it is not used; PARDISO's supernodal Cholesky runs on MKL's own BLAS. ``benchmarks/run.py`` times every method,
ordering and mode ("Sparse factorization of a lattice tangent").
"""

from __future__ import annotations

import functools
import logging
import math
import warnings
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, TypeAlias

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .errors import SolverError, ValidationError

__all__ = ["Factorization", "Inertia", "SymbolicCache", "factorize", "factorize_lu", "have_cholmod", "have_pardiso",
           "lowest_eigenvalue", "lowest_eigenvalue_only"]

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from sksparse.cholmod import Factor

    from . import _pardiso

FloatArray = NDArray[np.float64]
#: a matrix the factorizations and eigensolvers take: scipy sparse or a dense array
Matrix: TypeAlias = "sp.spmatrix | sp.sparray | FloatArray"
Method = Literal["auto", "dense", "pardiso", "cholmod", "superlu"]
METHODS: tuple[str, ...] = ("auto", "dense", "pardiso", "cholmod", "superlu")
DENSE_LIMIT = 400  # below this many unknowns a dense factorization is faster than any sparse one
PARDISO_LIMIT = 10_000  # from this many unknowns up, "auto" prefers PARDISO's Cholesky to CHOLMOD's L D Lᵀ
NESDIS_LIMIT = 20_000  # from this many unknowns up, the cached CHOLMOD analyses order by nested dissection


@functools.cache
def have_cholmod() -> bool:
    """True when scikit-sparse's CHOLMOD wrapper imports."""
    try:
        import sksparse.cholmod  # noqa: F401
    except Exception:  # ImportError, or a broken build against the system SuiteSparse
        return False
    return True


@functools.cache
def have_pardiso() -> bool:
    """True when MKL PARDISO loads (the mkl wheel of ``tensfem[pardiso]``, or $TENSFEM_MKL_RT)."""
    from . import _pardiso

    return _pardiso.available()


@dataclass(frozen=True)
class Inertia:
    """Numbers of negative, (numerically) zero and positive eigenvalues of a symmetric matrix."""

    negative: int
    zero: int
    positive: int


@dataclass
class Factorization:
    """A factorized symmetric matrix: ``solve(b)`` and its ``inertia``."""

    method: str
    n: int
    _solve: Callable[[FloatArray], FloatArray]
    pivots: FloatArray

    def solve(self, b: FloatArray) -> FloatArray:
        x = np.asarray(self._solve(np.asarray(b, dtype=np.float64)), dtype=np.float64)
        flat = x.reshape(-1)  # (a right-hand side may have columns)
        if not math.isfinite(float(flat @ flat)) and not np.isfinite(x).all():  # (x·x finite: every entry is)
            raise SolverError(f"{self.method}: solve produced non-finite values (matrix numerically singular)")
        return x

    @property
    def inertia(self) -> Inertia:
        p = self.pivots
        tol = 1e-13 * max(float(np.abs(p).max(initial=0.0)), 1e-300)
        neg = int(np.sum(p < -tol))
        zero = int(np.sum(np.abs(p) <= tol))
        return Inertia(neg, zero, int(p.size - neg - zero))


def _pivots(lu: FloatArray, piv: NDArray[np.int32]) -> FloatArray:
    """The pivots of a Bunch–Kaufman LDLᵀ: D has 1×1 and 2×2 blocks, each 2×2 block giving its two eigenvalues
    (the inertia is theirs). Without 2×2 blocks (every piv > 0), D's diagonal."""
    if (piv > 0).all():
        return np.diagonal(lu).copy()
    pivots: list[float] = []
    i, n = 0, lu.shape[0]
    while i < n:
        if piv[i] > 0:
            pivots.append(lu[i, i])
            i += 1
        else:
            blk = np.array([[lu[i, i], lu[i + 1, i]], [lu[i + 1, i], lu[i + 1, i + 1]]])
            pivots.extend(np.linalg.eigvalsh(blk))
            i += 2
    return np.asarray(pivots)


def _dense(K: FloatArray) -> Factorization:
    n = K.shape[0]
    if n == 0:  # no unknowns (every DOF held or prescribed): nothing to solve
        return Factorization("dense", 0, lambda b: np.zeros(0), np.zeros(0))
    lu, piv, info = sla.lapack.dsytrf(K, lower=1, overwrite_a=1)
    if info < 0:
        raise SolverError(f"dsytrf failed (info={info})")
    return dense_factorization(lu, piv, info)


def dense_factorization(lu: FloatArray, piv: NDArray[np.int32], info: int = 0) -> Factorization:
    """The Factorization of a Bunch–Kaufman L D Lᵀ made by LAPACK's ``dsytrf`` ("L"): its factor ``lu`` (a
    Fortran-ordered array, or the transpose of a C-ordered one), ``piv`` and ``info``."""
    if piv.min() > 0:  # 1×1 pivots only: D is lu's diagonal, and info > 0 says where one is zero
        pv = np.diagonal(lu)
        singular = info > 0
    else:
        pv = _pivots(lu, piv)
        singular = info > 0 or bool((pv == 0.0).any())
    if singular:
        raise SolverError("matrix is exactly singular (zero pivot in dense LDLᵀ)")

    def solve(b: FloatArray) -> FloatArray:
        x, _info = sla.lapack.dsytrs(lu, piv, b, lower=1)
        return np.asarray(x)

    return Factorization("dense", lu.shape[0], solve, pv)


def factorize_lu(K: sp.spmatrix | FloatArray) -> Factorization:
    """LU with partial pivoting of a matrix that need not be symmetric (the tangent of pulleys that slip with
    friction, docs/physics.md §15): dense LAPACK below ``DENSE_LIMIT`` unknowns, SuperLU above. It has no inertia
    (its ``pivots`` are empty): Sylvester's law is for symmetric matrices."""
    n = K.shape[0]
    if n == 0:
        return Factorization("lu", 0, lambda b: np.zeros(0), np.zeros(0))
    if isinstance(K, np.ndarray) or n <= DENSE_LIMIT:
        A = np.asarray(K if isinstance(K, np.ndarray) else K.toarray(), dtype=np.float64)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            lu, piv = sla.lu_factor(A, check_finite=False)
        if not np.all(np.isfinite(lu)) or np.any(np.diagonal(lu) == 0.0):
            raise SolverError("matrix is exactly singular (zero pivot in dense LU)")
        return Factorization("dense-lu", n, lambda b: sla.lu_solve((lu, piv), b, check_finite=False), np.zeros(0))
    try:
        lu_sparse = spla.splu(sp.csc_matrix(K))
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SolverError(f"SuperLU: {exc}") from None
    return Factorization("superlu-lu", n, lu_sparse.solve, np.zeros(0))


class SymbolicCache:
    """The symbolic analyses of one sparsity pattern, made on first use and reused while the pattern stays the
    same; a different pattern replaces them. ``n_analyses`` counts them (CHOLMOD's per mode, PARDISO's per
    handle). ``indefinite``: the last factorization of this pattern found the matrix not positive definite, so the
    next goes to L D Lᵀ directly instead of trying the Cholesky first; an L D Lᵀ without negative or zero pivots
    clears it."""

    def __init__(self) -> None:
        self.key: tuple[object, ...] | None = None
        self.analyses: dict[str, object] = {}
        self.n_analyses = 0
        self.indefinite = False

    def check(self, K: sp.spmatrix) -> None:
        """A new pattern drops the analyses. K: CSC or CSR with sorted indices; for a symmetric pattern the two
        have the same index arrays, so one key serves CHOLMOD (CSC) and PARDISO (CSR)."""
        key = (K.shape, K.nnz, hash(K.indptr.tobytes()), hash(K.indices.tobytes()))
        if key != self.key:
            self.key, self.analyses, self.indefinite = key, {}, False

    def analysis(self, K: sp.csc_matrix, mode: str) -> Factor:
        """CHOLMOD's analysis of K's pattern in ``mode`` ("simplicial")."""
        from sksparse.cholmod import analyze

        self.check(K)
        if mode not in self.analyses:
            self.analyses[mode] = analyze(K, mode=mode, ordering_method=self.ordering(K.shape[0]))
            self.n_analyses += 1
        return self.analyses[mode]  # (a CHOLMOD Factor: this mode's entry)

    def pardiso(self, K: sp.csr_matrix) -> _pardiso.Pattern:
        """PARDISO's analysed handles of K's pattern (CSR, sorted indices), once :meth:`check` has seen K (the
        caller checks first: the ``indefinite`` flag it reads belongs to the pattern)."""
        from . import _pardiso

        if "pardiso" not in self.analyses:
            self.analyses["pardiso"] = _pardiso.Pattern(K)
        pattern = self.analyses["pardiso"]
        assert isinstance(pattern, _pardiso.Pattern)
        return pattern

    @staticmethod
    def ordering(n: int) -> str:
        """Nested dissection for large systems (its analysis costs more, once per path; lattice tangents then
        factorize faster than with AMD, benchmarks/README.md), CHOLMOD's default below."""
        return "nesdis" if n >= NESDIS_LIMIT else "default"


def _cholmod(K: sp.spmatrix, cache: SymbolicCache | None = None) -> Factorization:
    from sksparse.cholmod import CholmodError, cholesky

    A = sp.csc_matrix(K)
    A.sort_indices()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            F = cache.analysis(A, "simplicial").cholesky(A) if cache is not None else cholesky(A, mode="simplicial")
    except (CholmodError, Warning) as exc:  # CholmodNotPositiveDefiniteError is not raised in LDL' mode
        raise SolverError(f"CHOLMOD LDLᵀ failed: {exc}") from exc
    D = np.asarray(F.D(), dtype=np.float64)
    if np.any(D == 0.0) or not np.all(np.isfinite(D)):
        raise SolverError("matrix is exactly singular (zero pivot in CHOLMOD LDLᵀ)")
    return Factorization("cholmod", A.shape[0], F, D)


def _pardiso_cholesky(A: sp.csr_matrix, cache: SymbolicCache | None) -> Factorization:
    """PARDISO's L Lᵀ of A (CSR, sorted indices); raises _pardiso.NotPositiveDefinite where A is not positive
    definite."""
    from . import _pardiso

    pattern = cache.pardiso(A) if cache is not None else _pardiso.Pattern(A)
    n_before = pattern.n_analyses
    solve, pivots, handle = pattern.factorize(A)
    if cache is not None:
        cache.n_analyses += pattern.n_analyses - n_before
    F = Factorization("pardiso", A.shape[0], solve, pivots)
    weakref.finalize(F, pattern.give_back, handle)  # the handle serves the next factorization once F is gone
    return F


def _pardiso_or_ldl(K: Matrix, cache: SymbolicCache | None) -> Factorization:
    """Cholesky where K is positive definite (PARDISO), else CHOLMOD's (or SuperLU's) L D Lᵀ."""
    from ._pardiso import NotPositiveDefinite

    A = sp.csr_matrix(K)
    if not A.has_sorted_indices:
        A = A.sorted_indices()
    if cache is not None:
        cache.check(A)
    if cache is None or not cache.indefinite:
        try:
            return _pardiso_cholesky(A, cache)
        except NotPositiveDefinite:
            if cache is not None:
                cache.indefinite = True
    F = _cholmod(A, cache) if have_cholmod() else _superlu(A)
    if cache is not None and F.inertia.negative == 0 and F.inertia.zero == 0:
        cache.indefinite = False
    return F


def _superlu(K: sp.spmatrix) -> Factorization:
    try:
        lu = spla.splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError as exc:
        raise SolverError(f"SuperLU failed: {exc}") from exc
    U = np.asarray(lu.U.diagonal())
    if np.array_equal(lu.perm_r, lu.perm_c):
        pivots = U  # symmetric permutation and no pivoting: U = D Lᵀ
    else:  # pivoting broke the congruence; fall back to counting by eigenvalues (dense, small only)
        log.debug("SuperLU pivoted off the diagonal; inertia via dense eigenvalues")
        pivots = np.linalg.eigvalsh(K.toarray()) if K.shape[0] <= 3000 else U
    return Factorization("superlu", K.shape[0], lu.solve, pivots)


def _auto(n: int) -> Method:
    """Dense up to DENSE_LIMIT unknowns; PARDISO from PARDISO_LIMIT on; CHOLMOD, then PARDISO, then SuperLU between
    (on the pushed strip of benchmarks/README.md PARDISO and CHOLMOD were even at a few thousand unknowns, and
    PARDISO ahead from about ten thousand)."""
    if n <= DENSE_LIMIT:
        return "dense"
    if n >= PARDISO_LIMIT and have_pardiso():
        return "pardiso"
    return "cholmod" if have_cholmod() else "pardiso" if have_pardiso() else "superlu"


def factorize(K: Matrix, method: Method = "auto", cache: SymbolicCache | None = None) -> Factorization:
    """Factorize a symmetric (possibly indefinite) matrix.

    Parameters
    ----------
    K : (n, n) scipy sparse matrix or ndarray
    method : {"auto", "dense", "pardiso", "cholmod", "superlu"}
        "auto": dense up to ``DENSE_LIMIT`` unknowns; "pardiso" from ``PARDISO_LIMIT`` on when installed;
        otherwise CHOLMOD, PARDISO or SuperLU, the first installed. "pardiso": PARDISO's Cholesky, and where K is
        not positive definite CHOLMOD's L D Lᵀ (SuperLU's without CHOLMOD); the Factorization's ``method`` says
        which one factorized it.
    cache : the symbolic analyses of K's pattern (CHOLMOD's, PARDISO's), reused across calls; see
        :class:`SymbolicCache`

    Raises
    ------
    SolverError
        If the matrix is exactly singular or the factorization fails.
    """
    if K.shape[0] != K.shape[1]:
        raise ValidationError("K", f"must be square, got shape {K.shape}")
    n = K.shape[0]
    if method == "auto":
        method = _auto(n)
    if method == "dense":  # (a copy: dsytrf factorizes in place)
        return _dense(np.array(K, dtype=np.float64) if isinstance(K, np.ndarray) else K.toarray())
    if method == "pardiso":
        if not have_pardiso():
            raise ValidationError("method", "'pardiso' requested but MKL is not installed "
                                            "(pip install tensfem[pardiso])")
        return _pardiso_or_ldl(K, cache) if n else _dense(np.zeros((0, 0)))
    if method == "cholmod":
        if not have_cholmod():
            raise ValidationError("method", "'cholmod' requested but scikit-sparse is not installed")
        return _cholmod(sp.csc_matrix(K), cache)
    if method == "superlu":
        return _superlu(sp.csc_matrix(K))
    raise ValidationError("method", f"unknown method {method!r}; use {', '.join(METHODS)}")


def lowest_eigenvalue_only(K: Matrix) -> float:
    """The lowest eigenvalue of a symmetric matrix, without its eigenvector: dense (LAPACK's eigenvalues-only
    path, which skips forming the vectors) up to 2000 unknowns, Lanczos above (as :func:`lowest_eigenvalue`)."""
    n = K.shape[0]
    if n <= 2000:
        A = np.asarray(K, dtype=np.float64) if isinstance(K, np.ndarray) else K.toarray()
        return float(np.linalg.eigvalsh(A)[0])
    return lowest_eigenvalue(K)[0]


def lowest_eigenvalue(K: Matrix) -> tuple[float, FloatArray]:
    """Lowest eigenvalue and its eigenvector of a symmetric matrix (dense for small, Lanczos otherwise)."""
    n = K.shape[0]
    if n <= 2000:
        A = np.asarray(K, dtype=np.float64) if isinstance(K, np.ndarray) else K.toarray()
        w, V = np.linalg.eigh(A)
        return float(w[0]), V[:, 0]
    w, V = spla.eigsh(sp.csr_matrix(K), k=1, which="SA", tol=1e-8, v0=np.random.default_rng(0).uniform(0.5, 1.5, n))
    return float(w[0]), V[:, 0]
