"""A fused explicit step for truss models (numba, optional ``fast`` extra) with a numpy fallback.

One pass over the members computes the axial forces and scatters them to the nodes, one pass over the DOFs
applies a kick or a drift; no array is allocated per step. The operation order reproduces the numpy path
(`members.kinematics` → `nodal_force` as two ordered sums → `f_ext − f_int` → kick/drift), so both agree to
round-off. Energies are not computed here: ``simulate`` evaluates them only at its audit steps.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["fused_available", "make_fused_stepper"]

FloatArray = NDArray[np.float64]


@functools.cache
def fused_available() -> bool:
    try:
        import numba  # noqa: F401
    except Exception:
        return False
    return True


@functools.cache
def _length_force() -> Any:
    """Shared jitted member law: length l and axial force t = k̃ (l − l̄) of member m (slack cables: 0)."""
    import numba

    @numba.njit(cache=True, fastmath=False, inline="always")
    def length_force(x, m, i, j, k, rest, is_cable):  # pragma: no cover - jitted
        ll = 0.0
        for d in range(x.shape[1]):
            dd = x[j, d] - x[i, d]
            ll += dd * dd
        ll = np.sqrt(ll)
        ke = k[m]
        if is_cable[m] and ll < rest[m]:
            ke = 0.0
        return ll, ke * (ll - rest[m])

    return length_force


@functools.cache
def _kernels() -> Any:
    import numba

    length_force = _length_force()

    @numba.njit(cache=True, fastmath=False)
    def accel(x, a, b0, b1, members, k, rest, is_cable, f_ext, inv_m, free):  # pragma: no cover - jitted
        n_nodes, dim = x.shape
        b0[:] = 0.0
        b1[:] = 0.0
        if dim == 2:  # the lattice case, written out (same operation order as the general loop)
            for m in range(members.shape[0]):
                i = members[m, 0]
                j = members[m, 1]
                d0 = x[j, 0] - x[i, 0]
                d1 = x[j, 1] - x[i, 1]
                ll = np.sqrt(d0 * d0 + d1 * d1)
                r = rest[m]
                t = 0.0 if (is_cable[m] and ll < r) else k[m] * (ll - r)
                w0 = t * (d0 / ll)
                w1 = t * (d1 / ll)
                b1[j, 0] += w0
                b0[i, 0] += w0
                b1[j, 1] += w1
                b0[i, 1] += w1
        else:
            for m in range(members.shape[0]):
                i = members[m, 0]
                j = members[m, 1]
                ll, t = length_force(x, m, i, j, k, rest, is_cable)
                for d in range(dim):
                    w = t * ((x[j, d] - x[i, d]) / ll)
                    b1[j, d] += w
                    b0[i, d] += w
        for n in range(n_nodes):
            for d in range(dim):
                if free[n, d]:
                    a[n, d] = inv_m[n, d] * (f_ext[n, d] - (b1[n, d] - b0[n, d]))
                else:
                    a[n, d] = 0.0

    @numba.njit(cache=True, fastmath=False)
    def run(x, v, a, a_valid, n_steps, h, kinds, coefs, b0, b1, members, k, rest, is_cable, f_ext, inv_m,
            free):  # pragma: no cover - jitted
        n_eval = 0
        valid = a_valid
        for _ in range(n_steps):
            for o in range(kinds.shape[0]):
                c = coefs[o] * h
                if kinds[o] == 0:  # drift
                    for n in range(x.shape[0]):
                        for d in range(x.shape[1]):
                            x[n, d] += c * v[n, d]
                    valid = False
                else:  # kick
                    if not valid:
                        accel(x, a, b0, b1, members, k, rest, is_cable, f_ext, inv_m, free)
                        n_eval += 1
                        valid = True
                    for n in range(x.shape[0]):
                        for d in range(x.shape[1]):
                            v[n, d] += c * a[n, d]
        return n_eval, valid

    return run


@functools.cache
def _parallel_kernels() -> Any:
    """Threaded variant: member forces in parallel into a per-member buffer, then each node gathers its members
    in increasing member order (the order of ``np.bincount``), so the result is still bit-identical."""
    import numba

    length_force = _length_force()

    @numba.njit(parallel=True, cache=True, fastmath=False)
    def accel(x, a, w, members, k, rest, is_cable, f_ext, inv_m, free, p1, i1, p0, i0):  # pragma: no cover
        n_nodes, dim = x.shape
        for m in numba.prange(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            ll, t = length_force(x, m, i, j, k, rest, is_cable)
            for d in range(dim):
                w[m, d] = t * ((x[j, d] - x[i, d]) / ll)
        for n in numba.prange(n_nodes):
            for d in range(dim):
                s1 = 0.0
                for q in range(p1[n], p1[n + 1]):
                    s1 += w[i1[q], d]
                s0 = 0.0
                for q in range(p0[n], p0[n + 1]):
                    s0 += w[i0[q], d]
                a[n, d] = inv_m[n, d] * (f_ext[n, d] - (s1 - s0)) if free[n, d] else 0.0

    @numba.njit(parallel=True, cache=True, fastmath=False)
    def run(x, v, a, a_valid, n_steps, h, kinds, coefs, w, members, k, rest, is_cable, f_ext, inv_m, free,
            p1, i1, p0, i0):  # pragma: no cover - jitted
        n_eval = 0
        valid = a_valid
        for _ in range(n_steps):
            for o in range(kinds.shape[0]):
                c = coefs[o] * h
                if kinds[o] == 0:
                    for n in numba.prange(x.shape[0]):
                        for d in range(x.shape[1]):
                            x[n, d] += c * v[n, d]
                    valid = False
                else:
                    if not valid:
                        accel(x, a, w, members, k, rest, is_cable, f_ext, inv_m, free, p1, i1, p0, i0)
                        n_eval += 1
                        valid = True
                    for n in numba.prange(x.shape[0]):
                        for d in range(x.shape[1]):
                            v[n, d] += c * a[n, d]
        return n_eval, valid

    return run


def _incidence(end: NDArray[np.int64], n_nodes: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    order = np.argsort(end, kind="stable")  # members of each node in increasing index order
    ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(end, minlength=n_nodes), out=ptr[1:])
    return ptr, order.astype(np.int64)


def make_fused_stepper(model: Any, scheme: Any, parallel: bool = False) -> Callable[..., tuple[int, bool]]:
    """``step(x, v, a, a_valid, n_steps, h) -> (force evaluations, a_valid)``, advancing x, v, a in place.

    ``parallel=True`` uses numba threads (member loop and node gather); results are identical.
    """
    s = model.structure
    members = np.ascontiguousarray(s.members)
    k = np.ascontiguousarray(s.stiffness)
    rest = np.ascontiguousarray(s.rest_length)
    is_cable = np.ascontiguousarray(s.is_cable)
    f_ext = np.ascontiguousarray(model.f_ext)
    inv_m = np.ascontiguousarray(model.inv_mass)
    free = np.ascontiguousarray(~s.fixed)
    kinds = np.array([0 if kind == "drift" else 1 for kind, _ in scheme.ops], dtype=np.int64)
    coefs = np.array([c for _, c in scheme.ops], dtype=np.float64)
    if parallel:
        prun = _parallel_kernels()
        w = np.zeros((members.shape[0], model.shape[1]))
        p1, i1 = _incidence(members[:, 1], model.shape[0])
        p0, i0 = _incidence(members[:, 0], model.shape[0])

        def pstep(x: FloatArray, v: FloatArray, a: FloatArray, a_valid: bool, n_steps: int, h: float
                  ) -> tuple[int, bool]:
            n, valid = prun(x, v, a, a_valid, n_steps, h, kinds, coefs, w, members, k, rest, is_cable, f_ext,
                            inv_m, free, p1, i1, p0, i0)
            return int(n), bool(valid)

        return pstep
    b0 = np.zeros(model.shape)
    b1 = np.zeros(model.shape)
    run = _kernels()

    def step(x: FloatArray, v: FloatArray, a: FloatArray, a_valid: bool, n_steps: int, h: float
             ) -> tuple[int, bool]:
        n, valid = run(x, v, a, a_valid, n_steps, h, kinds, coefs, b0, b1, members, k, rest, is_cable, f_ext,
                       inv_m, free)
        return int(n), bool(valid)

    return step
