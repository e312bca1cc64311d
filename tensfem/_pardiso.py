"""MKL PARDISO's sparse Cholesky factorization (L Lᵀ) of symmetric positive definite matrices.

The library is MKL's runtime, ``libmkl_rt`` (``pip install tensfem[pardiso]`` installs the ``mkl`` wheel).
Python wrappers such as pypardiso keep one factorization per solver object and redo the symbolic analysis on each
factorization; a path tracer needs the analysis once per path and several factorizations alive at a time (a
step's start point and each Newton iterate). So this module calls MKL's ``pardiso()`` through ctypes, on
:class:`Handle` objects that each analyse one pattern once (phase 11) and then factorize new values numerically
only (phase 22). A :class:`Pattern` keeps the free handles of one pattern; a factorization borrows one and gives
it back when it is garbage-collected.

Settings (MKL's iparm, 1-based in MKL's documentation): nested dissection (METIS) ordering; no scaling, matching
or iterative refinement (none is needed on a positive definite matrix); the diagonal of the factor kept (56) so
that the pivots are read back (``pardiso_getdiag``: the D of L D Lᵀ, i.e. the squared diagonal of L); conditional
numerical reproducibility for the thread count (34), so that the same matrix gives the same bits run after run;
one thread unless $TENSFEM_PARDISO_THREADS says otherwise (:func:`threads`).
A matrix that is not positive definite fails with PARDISO's error −4 (a non-positive pivot), raised as
:class:`NotPositiveDefinite`; tensfem.linalg then factorizes it as L D Lᵀ.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import glob
import os
import sys
import weakref
from collections.abc import Callable, Iterator

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .errors import SolverError

FloatArray = NDArray[np.float64]
_P = ctypes.POINTER
_I32 = ctypes.c_int32
_SPD = 2  # PARDISO's matrix type: real symmetric positive definite
_DOMAIN_PARDISO = 4  # MKL_DOMAIN_PARDISO in mkl_types.h


class NotPositiveDefinite(SolverError):
    """PARDISO's Cholesky met a non-positive pivot."""


def _candidates() -> Iterator[str]:
    """Where MKL's runtime library may be: $TENSFEM_MKL_RT alone where it is set (set empty: run without PARDISO),
    else the environment's lib (the mkl wheel puts it there), then the system's search path."""
    if "TENSFEM_MKL_RT" in os.environ:
        if os.environ["TENSFEM_MKL_RT"]:
            yield os.environ["TENSFEM_MKL_RT"]
        return
    lib = os.path.join(sys.prefix, "lib")
    yield from sorted(glob.glob(os.path.join(lib, "libmkl_rt.so*")) + glob.glob(os.path.join(lib, "libmkl_rt*.dylib")),
                      key=len)
    system = ctypes.util.find_library("mkl_rt")
    if system:
        yield system


@functools.cache
def library() -> ctypes.CDLL:
    """MKL's runtime library with ``pardiso`` and ``pardiso_getdiag`` typed; OSError when it is not there."""
    for path in _candidates():
        try:
            lib = ctypes.CDLL(path)
            break
        except OSError:
            continue
    else:
        raise OSError("MKL's runtime library (libmkl_rt) not found: pip install tensfem[pardiso]")
    lib.pardiso.argtypes = [_P(ctypes.c_int64), _P(_I32), _P(_I32), _P(_I32), _P(_I32), _P(_I32), ctypes.c_void_p,
                            _P(_I32), _P(_I32), _P(_I32), _P(_I32), _P(_I32), _P(_I32), ctypes.c_void_p,
                            ctypes.c_void_p, _P(_I32)]
    lib.pardiso.restype = None
    lib.pardiso_getdiag.argtypes = [_P(ctypes.c_int64), ctypes.c_void_p, ctypes.c_void_p, _P(_I32), _P(_I32)]
    lib.pardiso_getdiag.restype = None
    lib.MKL_Domain_Set_Num_Threads.argtypes = [ctypes.c_int, ctypes.c_int]
    lib.MKL_Domain_Set_Num_Threads(threads(), _DOMAIN_PARDISO)
    return lib


def _threads_from_environment() -> int:
    value = os.environ.get("TENSFEM_PARDISO_THREADS", "1")
    return int(value) if value.isdigit() and int(value) > 0 else 1


_THREADS = [_threads_from_environment()]


def threads() -> int:
    """PARDISO's thread count: $TENSFEM_PARDISO_THREADS, else 1, or what :func:`set_threads` set. On this project's
    2-core machines a second thread shortened one factorization of a 1e5-DOF tangent but not the static push
    around it, where the Newton loop's own numpy work takes the time between factorizations (both rows in
    benchmarks/README.md); one thread leaves the second core to the rest of the process."""
    return _THREADS[0]


def set_threads(n: int) -> None:
    """PARDISO's thread count from now on (handles made before keep their reproducibility setting)."""
    _THREADS[0] = max(int(n), 1)
    library().MKL_Domain_Set_Num_Threads(_THREADS[0], _DOMAIN_PARDISO)


def available() -> bool:
    try:
        library()
    except Exception:  # not installed, or an mkl_rt without pardiso
        return False
    return True


def _release(pt: NDArray[np.int64], n: int, ia: NDArray[np.int32], ja: NDArray[np.int32]) -> None:
    """Free MKL's memory of one handle (phase −1); a finalizer, so it never raises."""
    if not np.any(pt):
        return
    err = _I32(0)
    one, zero = _I32(1), np.zeros(1)
    iparm = np.zeros(64, dtype=np.int32)
    try:
        library().pardiso(pt.ctypes.data_as(_P(ctypes.c_int64)), ctypes.byref(one), ctypes.byref(one),
                          ctypes.byref(_I32(_SPD)), ctypes.byref(_I32(-1)), ctypes.byref(_I32(n)), zero.ctypes.data,
                          ia.ctypes.data_as(_P(_I32)), ja.ctypes.data_as(_P(_I32)), None, ctypes.byref(one),
                          iparm.ctypes.data_as(_P(_I32)), ctypes.byref(_I32(0)), zero.ctypes.data, zero.ctypes.data,
                          ctypes.byref(err))
    except Exception:  # interpreter shutdown
        pass


class Handle:
    """One PARDISO handle that has analysed one pattern (the upper triangle's ia, ja, 1-based)."""

    def __init__(self, n: int, ia: NDArray[np.int32], ja: NDArray[np.int32], values: FloatArray) -> None:
        self.n, self.ia, self.ja = n, ia, ja
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        for i, v in ((1, 1), (2, 2), (8, 0), (10, 13), (11, 0), (13, 0), (34, threads()), (56, 1)):
            self.iparm[i - 1] = v
        weakref.finalize(self, _release, self.pt, n, ia, ja)
        self.values = values
        self._call(11, values)

    def _call(self, phase: int, values: FloatArray, b: FloatArray | None = None) -> FloatArray:
        err = _I32(0)
        rhs = np.zeros(1) if b is None else np.asfortranarray(b, dtype=np.float64)
        x = np.zeros_like(rhs)
        nrhs = 1 if rhs.ndim == 1 else rhs.shape[1]
        library().pardiso(self.pt.ctypes.data_as(_P(ctypes.c_int64)), ctypes.byref(_I32(1)), ctypes.byref(_I32(1)),
                          ctypes.byref(_I32(_SPD)), ctypes.byref(_I32(phase)), ctypes.byref(_I32(self.n)),
                          values.ctypes.data, self.ia.ctypes.data_as(_P(_I32)), self.ja.ctypes.data_as(_P(_I32)),
                          None, ctypes.byref(_I32(nrhs)), self.iparm.ctypes.data_as(_P(_I32)), ctypes.byref(_I32(0)),
                          rhs.ctypes.data, x.ctypes.data, ctypes.byref(err))
        if err.value == -4:
            raise NotPositiveDefinite("PARDISO Cholesky: the matrix is not positive definite (error -4)")
        if err.value != 0:
            raise SolverError(f"PARDISO failed in phase {phase} with error {err.value}")
        return np.ascontiguousarray(x)

    def factorize(self, values: FloatArray) -> FloatArray:
        """Numeric factorization of new values on the analysed pattern; returns the pivots (D of L D Lᵀ)."""
        self.values = values  # kept alive: the solves read the matrix's pointer
        self._call(22, values)
        df, da, err = np.zeros(self.n), np.zeros(self.n), _I32(0)
        library().pardiso_getdiag(self.pt.ctypes.data_as(_P(ctypes.c_int64)), df.ctypes.data, da.ctypes.data,
                                  ctypes.byref(_I32(1)), ctypes.byref(err))
        if err.value != 0:
            raise SolverError(f"PARDISO could not return the factor's diagonal (error {err.value})")
        return df

    def solve(self, b: FloatArray) -> FloatArray:
        return self._call(33, self.values, b)


class Pattern:
    """The analysed handles of one symmetric pattern; ``n_analyses`` counts the handles made (each analysed once).

    A : the full symmetric matrix as CSR with sorted indices. PARDISO reads its upper triangle: the positions of
    those entries in A's data are found once, so a new matrix of the same pattern costs one gather.
    Raises NotPositiveDefinite where a diagonal entry is not stored (it is zero, and PARDISO requires every
    diagonal entry in the pattern).
    """

    def __init__(self, A: sp.csr_matrix) -> None:
        self.n = n = A.shape[0]
        rows = np.repeat(np.arange(n), np.diff(A.indptr))
        self.sel = np.flatnonzero(A.indices >= rows)
        counts = np.bincount(rows[self.sel], minlength=n)
        indptr = np.concatenate([[0], np.cumsum(counts)])
        cols = A.indices[self.sel]
        if np.any(counts == 0) or not np.array_equal(cols[indptr[:-1]], np.arange(n)):
            raise NotPositiveDefinite("a diagonal entry is not stored (zero): not positive definite")
        self.ia = (indptr + 1).astype(np.int32)
        self.ja = (cols + 1).astype(np.int32)
        self.free: list[Handle] = []
        self.n_analyses = 0

    def factorize(self, A: sp.csr_matrix) -> tuple[Callable[[FloatArray], FloatArray], FloatArray, Handle]:
        """(solve, pivots, handle) of A's values; the caller gives the handle back with :meth:`give_back` once the
        factorization is no longer used (tensfem.linalg does it when its Factorization is collected)."""
        values = np.ascontiguousarray(A.data[self.sel], dtype=np.float64)
        if self.free:
            h = self.free.pop()
        else:
            h = Handle(self.n, self.ia, self.ja, values)
            self.n_analyses += 1
        try:
            pivots = h.factorize(values)
        except SolverError:
            self.free.append(h)
            raise
        return h.solve, pivots, h

    def give_back(self, h: Handle) -> None:
        self.free.append(h)
