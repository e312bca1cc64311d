"""The linear algebra of one Newton iteration: K_ff factorized once, with a bordered solve when K is singular."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from ..errors import SolverError
from ..linalg import Factorization, SymbolicCache, factorize, factorize_lu, lowest_eigenvalue

__all__ = ["Linear", "SolverCounter", "negative_count", "null_direction"]

FloatArray = NDArray[np.float64]


@dataclass
class SolverCounter:
    """Which sparse factorization the tracer uses, how many it made (in all and per method: "pardiso" hands an
    indefinite tangent to an L D Lᵀ), and the symbolic analyses of the tangent's pattern (made once per path)."""

    method: str = "auto"
    n: int = 0
    cache: SymbolicCache = field(default_factory=SymbolicCache)
    by_method: dict[str, int] = field(default_factory=dict)  # factorizations per method that made them

    def count(self, method: str, made: int = 1) -> None:
        """Count ``made`` factorizations by ``method``."""
        self.n += made
        self.by_method[method] = self.by_method.get(method, 0) + made


class Linear:
    """K_ff (and the load-derivative vector q) at one point, factorized once."""

    def __init__(self, K: sp.csr_matrix | FloatArray, q: FloatArray, counter: SolverCounter,
                 symmetric: bool = True) -> None:
        self.K = K
        self.q = q
        self.fact: Factorization | None
        try:  # a tangent that is not symmetric (pulleys slipping with friction) takes an LU
            self.fact = (factorize(K, method=counter.method, cache=counter.cache) if symmetric  # type: ignore[arg-type]
                         else factorize_lu(K))
            counter.count(self.fact.method)
        except SolverError:
            self.fact = None
        self._Kq: FloatArray | None = None

    @classmethod
    def factorized(cls, K: FloatArray, q: FloatArray, fact: Factorization, counter: SolverCounter, made: int,
                   Kq: FloatArray | None = None) -> Linear:
        """K_ff with the factorization ``fact`` made elsewhere (the compiled corrector), which counts the ``made``
        factorizations of its step, and K⁻¹q where it has solved it."""
        lin = cls.__new__(cls)
        lin.K, lin.q, lin.fact, lin._Kq = K, q, fact, Kq
        counter.count(fact.method, made)
        return lin

    @property
    def Kq(self) -> FloatArray:
        """K⁻¹ q."""
        assert self.fact is not None
        if self._Kq is None:
            self._Kq = self.fact.solve(self.q)
        return self._Kq

    def bordered(self, a: FloatArray, b: float, r1: FloatArray | None, r2: float) -> tuple[FloatArray, float]:
        """Solve [[K, −q], [aᵀ, b]] [x; y] = [r1; r2] (r1 None: zeros, which need no solve of their own)."""
        n = self.K.shape[0]
        if self.fact is not None:
            den = float(a @ self.Kq) + b
            if den != 0.0 and math.isfinite(den):
                if r1 is None:  # K⁻¹ 0 = 0
                    y = r2 / den
                    return y * self.Kq, y
                y1 = self.fact.solve(r1)
                y = (r2 - float(a @ y1)) / den
                return y1 + y * self.Kq, y
        r1 = np.zeros(n) if r1 is None else r1
        if n <= 400:
            A = np.zeros((n + 1, n + 1))
            A[:n, :n] = as_dense(self.K)
            A[:n, n] = -self.q
            A[n, :n] = a
            A[n, n] = b
            try:
                with warnings.catch_warnings():  # a singular K at a limit point, or bar stiffnesses 1e14 apart:
                    warnings.simplefilter("ignore", sla.LinAlgWarning)  # the result is checked, Newton converges
                    sol = sla.solve(A, np.append(r1, r2))
            except (sla.LinAlgError, ValueError) as exc:
                raise SolverError(f"bordered system singular: {exc}") from exc
        else:
            A = sp.bmat([[self.K, sp.csr_matrix(-self.q[:, None])], [sp.csr_matrix(a[None, :]), b]], format="csc")
            sol = spla.spsolve(A, np.append(r1, r2))
        if not np.isfinite(sol).all():
            raise SolverError("bordered system singular")
        return sol[:n], float(sol[n])

    def solve(self, r: FloatArray) -> FloatArray:
        if self.fact is None:
            raise SolverError("tangent K_ff is singular")
        return self.fact.solve(r)


def as_dense(K: sp.csr_matrix | FloatArray) -> FloatArray:
    """K as a dense array (a sparse K converted; a small system's tangent is dense already)."""
    if isinstance(K, np.ndarray):
        return np.asarray(K, dtype=np.float64)
    return np.asarray(K.toarray(), dtype=np.float64)


def null_direction(K: sp.csr_matrix | FloatArray, q: FloatArray) -> FloatArray:
    """Unit null vector of a singular K, oriented so that the load pattern q does positive work."""
    _, phi = lowest_eigenvalue(K)
    if float(phi @ q) < 0:
        phi = -phi
    return phi / np.linalg.norm(phi)


def negative_count(lin: Linear) -> int:
    """Number of negative eigenvalues of K_ff (from the pivots, or from eigenvalues when K is singular)."""
    if lin.fact is not None:
        return lin.fact.inertia.negative
    ev = np.linalg.eigvalsh(as_dense(lin.K)) if lin.K.shape[0] <= 2000 else np.array([lowest_eigenvalue(lin.K)[0]])
    return int(np.sum(ev < -1e-12 * max(float(np.abs(ev).max()), 1e-300)))
