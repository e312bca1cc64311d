"""Linear solves and inertia of symmetric tangents.

``factorize(K)`` picks, in order: a dense LAPACK factorization for small systems (where sparse overhead
dominates), CHOLMOD when scikit-sparse is installed, and scipy's SuperLU with symmetric ordering otherwise. Every
path reports the inertia (counts of negative, zero and positive pivots) by Sylvester's law of inertia: a
congruence P K Pᵀ = L D Lᵀ keeps the signs of the eigenvalues.

With CHOLMOD, a :class:`SymbolicCache` (one per equilibrium path: the tangent's pattern never changes) keeps the
fill-reducing ordering and symbolic analysis of the simplicial LDLᵀ, so each factorization is numeric only; large
systems are ordered by nested dissection, which factorizes 2D lattice tangents faster than AMD. CHOLMOD's
supernodal L Lᵀ was slower than the simplicial LDLᵀ on these tangents on a 2-core machine, so it is not used;
``benchmarks/run.py`` times every ordering and mode ("Sparse factorization of a lattice tangent").
"""

from __future__ import annotations

import functools
import logging
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .errors import SolverError, ValidationError

__all__ = ["Factorization", "Inertia", "SymbolicCache", "factorize", "have_cholmod", "lowest_eigenvalue"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
Method = Literal["auto", "dense", "cholmod", "superlu"]
DENSE_LIMIT = 400  # below this many unknowns a dense factorization is faster than any sparse one
NESDIS_LIMIT = 20_000  # from this many unknowns up, the cached CHOLMOD analyses order by nested dissection


@functools.cache
def have_cholmod() -> bool:
    """True when scikit-sparse's CHOLMOD wrapper imports."""
    try:
        import sksparse.cholmod  # noqa: F401
    except Exception:  # ImportError, or a broken build against the system SuiteSparse
        return False
    return True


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
    _solve: Any
    pivots: FloatArray

    def solve(self, b: FloatArray) -> FloatArray:
        x = np.asarray(self._solve(np.asarray(b, dtype=np.float64)), dtype=np.float64)
        if not np.all(np.isfinite(x)):
            raise SolverError(f"{self.method}: solve produced non-finite values (matrix numerically singular)")
        return x

    @property
    def inertia(self) -> Inertia:
        p = self.pivots
        tol = 1e-13 * max(float(np.abs(p).max(initial=0.0)), 1e-300)
        neg = int(np.sum(p < -tol))
        zero = int(np.sum(np.abs(p) <= tol))
        return Inertia(neg, zero, int(p.size - neg - zero))


def _dense(K: FloatArray) -> Factorization:
    n = K.shape[0]
    if n == 0:  # no unknowns (every DOF held or prescribed): nothing to solve
        return Factorization("dense", 0, lambda b: np.zeros(0), np.zeros(0))
    lu, piv, info = sla.lapack.dsytrf(K, lower=1)
    if info < 0:
        raise SolverError(f"dsytrf failed (info={info})")
    # Bunch-Kaufman LDLᵀ: D has 1×1 and 2×2 blocks; inertia from their eigenvalues.
    pivots: list[float] = []
    i = 0
    while i < n:
        if piv[i] > 0:
            pivots.append(lu[i, i])
            i += 1
        else:
            blk = np.array([[lu[i, i], lu[i + 1, i]], [lu[i + 1, i], lu[i + 1, i + 1]]])
            pivots.extend(np.linalg.eigvalsh(blk))
            i += 2
    pv = np.asarray(pivots)
    if info > 0 or np.any(pv == 0.0):
        raise SolverError("matrix is exactly singular (zero pivot in dense LDLᵀ)")

    def solve(b: FloatArray) -> FloatArray:
        x, _info = sla.lapack.dsytrs(lu, piv, b, lower=1)
        return np.asarray(x)

    return Factorization("dense", n, solve, pv)


class SymbolicCache:
    """CHOLMOD's symbolic analysis of one sparsity pattern, made on first use and reused while the pattern stays
    the same; a different pattern replaces it."""

    def __init__(self) -> None:
        self.key: tuple[Any, ...] | None = None
        self.analyses: dict[str, Any] = {}
        self.n_analyses = 0

    def analysis(self, K: sp.csc_matrix, mode: str) -> Any:
        from sksparse.cholmod import analyze

        key = (K.shape, K.nnz, hash(K.indptr.tobytes()), hash(K.indices.tobytes()))
        if key != self.key:
            self.key, self.analyses = key, {}
        if mode not in self.analyses:
            self.analyses[mode] = analyze(K, mode=mode, ordering_method=self.ordering(K.shape[0]))
            self.n_analyses += 1
        return self.analyses[mode]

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


def factorize(K: Any, method: Method = "auto", cache: SymbolicCache | None = None) -> Factorization:
    """Factorize a symmetric (possibly indefinite) matrix.

    Parameters
    ----------
    K : (n, n) scipy sparse matrix or ndarray
    method : {"auto", "dense", "cholmod", "superlu"}
        "auto": dense below ``DENSE_LIMIT`` unknowns, else CHOLMOD when installed, else SuperLU.
    cache : CHOLMOD's symbolic analysis of K's pattern, reused across calls; see :class:`SymbolicCache`

    Raises
    ------
    SolverError
        If the matrix is exactly singular or the factorization fails.
    """
    if K.shape[0] != K.shape[1]:
        raise ValidationError("K", f"must be square, got shape {K.shape}")
    n = K.shape[0]
    if method == "auto":
        method = "dense" if n <= DENSE_LIMIT else ("cholmod" if have_cholmod() else "superlu")
    if method == "dense":
        A = K.toarray() if sp.issparse(K) else np.asarray(K, dtype=np.float64)
        return _dense(np.array(A, dtype=np.float64))
    if method == "cholmod":
        if not have_cholmod():
            raise ValidationError("method", "'cholmod' requested but scikit-sparse is not installed")
        return _cholmod(sp.csc_matrix(K), cache)
    if method == "superlu":
        return _superlu(sp.csc_matrix(K))
    raise ValidationError("method", f"unknown method {method!r}; use auto, dense, cholmod or superlu")


def lowest_eigenvalue(K: Any) -> tuple[float, FloatArray]:
    """Lowest eigenvalue and its eigenvector of a symmetric matrix (dense for small, Lanczos otherwise)."""
    n = K.shape[0]
    if n <= 2000:
        A = K.toarray() if sp.issparse(K) else np.asarray(K, dtype=np.float64)
        w, V = np.linalg.eigh(A)
        return float(w[0]), V[:, 0]
    w, V = spla.eigsh(sp.csr_matrix(K), k=1, which="SA", tol=1e-8, v0=np.random.default_rng(0).uniform(0.5, 1.5, n))
    return float(w[0]), V[:, 0]
