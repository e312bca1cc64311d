"""The jitted Newton corrector of :mod:`tensfem.statics.fused` for Crisfield's arc-length and load control (imports
numba; loaded only when a path takes the compiled corrector).

:func:`crisfield_newton` runs the whole corrector of one step, the loop of ``_Tracer.correct`` with
``ArcLength.correction`` (variant "crisfield") or ``LoadControl.correction``, in one call: the kinematics and
force kernels of :mod:`tensfem.statics._fused_kernels`, the member laws whose exact type it knows (:data:`LAW_LINEAR`,
:data:`LAW_CABLE`), the Bunch–Kaufman factorization of K_ff and its solves through the very LAPACK routines that
``scipy.linalg.lapack.dsytrf`` and ``dsytrs`` call (scipy's ``cython_lapack``, with the same work size: the
unblocked factorization), and numpy's dot products (BLAS ``ddot``, which numpy's ``@`` of two vectors calls). Each
operation is the Python loop's, in its order, so a path has the same bits either way (tests/test_fused_statics.py).

Where the Python loop would leave Crisfield's update (a singular K_ff takes the bordered solve), or might (a 2×2
pivot block near singular, see :func:`_factorized`), the kernel stops with :data:`FALLBACK`, and the caller runs
the Python loop on the step from its start: both repeat the same operations, so the step's bits do not depend on
where it ran.
"""

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ._fused_kernels import forces_and_tangent, kinematics

__all__ = ["CONVERGED", "FAILED", "FALLBACK", "LAW_CABLE", "LAW_LINEAR", "crisfield_newton"]

CONVERGED, FAILED, FALLBACK = 0, 1, 2
LAW_LINEAR, LAW_CABLE = 0, 1
_EPS = float(np.finfo(float).eps)


def _caller(returns_double):
    """A numba intrinsic that calls the C function at ``address`` (an integer) with the pointers of the tuple
    ``pointers`` (integers), as Fortran LAPACK and BLAS are called: every argument by reference; no result, or a
    double (BLAS ``ddot``). The address is an argument, not a constant, so the functions that call it can be cached
    across processes."""
    result = ir.DoubleType() if returns_double else ir.VoidType()

    @intrinsic
    def call(typingctx, address, pointers):  # pragma: no cover - compiled
        if not isinstance(pointers, types.UniTuple):
            return None

        def codegen(context, builder, signature, args):
            ptr = ir.IntType(8).as_pointer()
            fn = builder.inttoptr(args[0], ir.FunctionType(result, [ptr] * pointers.count).as_pointer())
            out = builder.call(fn, [builder.inttoptr(builder.extract_value(args[1], i), ptr)
                                    for i in range(pointers.count)])
            return out if returns_double else context.get_dummy_value()

        return (types.float64 if returns_double else types.void)(address, pointers), codegen

    return call


_call, _call_double = _caller(False), _caller(True)


@numba.njit(cache=True)
def _dot(address, x, y, ints):  # pragma: no cover - jitted
    """x·y by BLAS ``ddot`` (what numpy's ``@`` of two vectors calls); ``ints`` is int32 [n, 1], n set here."""
    ints[0] = x.shape[0]
    return _call_double(address, (ints[0:1].ctypes.data, x.ctypes.data,  # type: ignore[call-arg]  # (an intrinsic)
                                  ints[1:2].ctypes.data, y.ctypes.data, ints[1:2].ctypes.data))


@numba.njit(cache=True)
def _finite(v):  # pragma: no cover - jitted
    """Whether every entry of v is finite (``np.isfinite(v).all()``)."""
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return False
    return True


@numba.njit(cache=True)
def _dsytrf(address, a, ipiv, work, ints):  # pragma: no cover - jitted
    """dsytrf("L") of the Fortran matrix in ``a``'s buffer (a C array holding its transpose); ``ints`` is int32
    [uplo, n, lda, lwork, info]. Returns info."""
    _call(address, (ints[0:1].ctypes.data, ints[1:2].ctypes.data, a.ctypes.data,  # type: ignore[call-arg]
                    ints[2:3].ctypes.data, ipiv.ctypes.data, work.ctypes.data, ints[3:4].ctypes.data,
                    ints[4:5].ctypes.data))
    return ints[4]


@numba.njit(cache=True)
def _dsytrs(address, a, ipiv, b, ints):  # pragma: no cover - jitted
    """dsytrs("L") of one right-hand side b, in place; ``ints`` is int32 [uplo, n, nrhs, lda, ldb, info]."""
    _call(address, (ints[0:1].ctypes.data, ints[1:2].ctypes.data, ints[2:3].ctypes.data,  # type: ignore[call-arg]
                    a.ctypes.data, ints[3:4].ctypes.data, ipiv.ctypes.data, b.ctypes.data, ints[4:5].ctypes.data,
                    ints[5:6].ctypes.data))


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _l2(lp, v):  # pragma: no cover - jitted
    """``path._l2``: √(v·v)."""
    return np.sqrt(_dot(lp[0][2], v, v, lp[3]))


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _solved(lp, lu, ipiv, rhs, out):  # pragma: no cover - jitted
    """out = K⁻¹ rhs; False where ``Factorization.solve`` would raise (a non-finite solution)."""
    for i in range(rhs.shape[0]):  # (a loop: a slice assignment compiles numba's string-formatting errors)
        out[i] = rhs[i]
    _dsytrs(lp[0][1], lu, ipiv, out, lp[2])
    if np.isfinite(_dot(lp[0][2], out, out, lp[3])):
        return True
    return _finite(out)


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _laws(code, k, stretch, t, kt):  # pragma: no cover - jitted
    """The laws ``LinearElastic`` (t = k s) and ``Cable`` (0 where s < 0), member by member."""
    for m in range(stretch.shape[0]):
        s = stretch[m]
        if code[m] == LAW_CABLE and s < 0:
            t[m] = 0.0
            kt[m] = 0.0
        else:
            t[m] = k[m] * s
            kt[m] = k[m]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _factorized(lp, K, lu, ipiv, work):  # pragma: no cover - jitted
    """Factorize K_ff into lu: 0 where it worked, 1 where ``linalg.dense_factorization`` would refuse it (a zero
    pivot), 2 where it might: a 2×2 pivot block whose smaller eigenvalue could round to zero.

    Bunch–Kaufman takes a 2×2 block only where its determinant is about minus its off-diagonal entry squared, so
    the blocks' eigenvalues (which the Python loop computes) are far from zero; the test here, abs(det) at most
    1e-12 of the block's squared Frobenius norm, holds wherever the smaller eigenvalue is below 1e-16 of the larger
    (each eigenvalue's round-off), with margin for the determinant's own."""
    n = K.shape[0]
    for i in range(n):
        for j in range(n):
            lu[j, i] = K[i, j]  # the Fortran matrix K itself, whichever triangle LAPACK reads
    lp[1][4] = 0
    info = _dsytrf(lp[0][0], lu, ipiv, work, lp[1])
    if info != 0:
        return 1
    i = 0
    while i < n:
        if ipiv[i] > 0:
            i += 1
            continue
        a, b, c = lu[i, i], lu[i, i + 1], lu[i + 1, i + 1]  # (lu[i, i + 1]: the Fortran factor's entry (i + 1, i))
        if not abs(a * c - b * b) > 1e-12 * (a * a + 2 * b * b + c * c):
            return 2
        i += 2
    return 0


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _evaluate(u, lam, geo, law_code, k, loads, flags, x, disp, length, direction, stretch, t, kt, f, blocks, K,
              R):  # pragma: no cover - jitted
    """``FusedEvaluator.evaluate`` with the laws compiled: R into ``R``; returns max abs(U)."""
    x0, pres, offset, free, members, ref_vec, ref_len, ref_stretch, red = geo
    f_ref, f_dead = loads
    u_max = kinematics(u, lam, x0, pres, offset, free, members, ref_vec, ref_len, ref_stretch, x, disp, length,
                       direction, stretch)
    _laws(law_code, k, stretch, t, kt)
    forces_and_tangent(t, kt, length, direction, members, red, f, blocks, K)
    for i in range(free.shape[0]):
        R[i] = f[free[i]] - lam * f_ref[i]
    if flags[0]:
        for i in range(free.shape[0]):
            R[i] = R[i] - f_dead[i]
    return u_max


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _crisfield(lp, lu, ipiv, R, q, Du, Dl, ds, psi2, duR, duq, w, du):  # pragma: no cover - jitted
    """``controllers._crisfield``: du and δλ into ``du`` and the result; status FAILED where it raises."""
    for i in range(R.shape[0]):
        w[i] = -R[i]
    if not _solved(lp, lu, ipiv, w, duR):
        return FAILED, 0.0
    if not _solved(lp, lu, ipiv, q, duq):
        return FAILED, 0.0
    for i in range(w.shape[0]):
        w[i] = Du[i] + duR[i]
    ddot, dints = lp[0][2], lp[3]
    a1 = _dot(ddot, duq, duq, dints) + psi2
    a2 = 2 * _dot(ddot, duq, w, dints) + 2 * psi2 * Dl
    a3 = _dot(ddot, w, w, dints) + psi2 * Dl * Dl - ds * ds
    disc = a2 * a2 - 4 * a1 * a3
    if not a1 > 0 or disc < 0:
        return FAILED, 0.0
    sq = np.sqrt(disc)
    best_cos, best = 0.0, 0.0
    for r in range(2):
        dl = (-a2 + sq) / (2 * a1) if r == 0 else (-a2 - sq) / (2 * a1)
        for i in range(w.shape[0]):
            du[i] = w[i] + dl * duq[i]
        cos = _dot(ddot, du, Du, dints) + psi2 * (Dl + dl) * Dl
        if r == 0 or cos > best_cos:
            best_cos, best = cos, dl
    for i in range(w.shape[0]):
        du[i] = duR[i] + best * duq[i]
    return CONVERGED, best


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _update(lp, lu, ipiv, R, q, u, start_u, lam, start_lam, ds, psi2, load, Du, duR, duq, w,
            du):  # pragma: no cover - jitted
    """One Newton update, checked finite, added to u (in place) and λ: Crisfield's correction of R at (u, λ), or
    with ``load`` load control's (``LoadControl.correction``: K⁻¹(−R), λ kept). Returns (status, the new λ)."""
    if load:
        for i in range(R.shape[0]):
            w[i] = -R[i]
        status, dl = (CONVERGED if _solved(lp, lu, ipiv, w, du) else FAILED), 0.0
    else:
        for i in range(u.shape[0]):
            Du[i] = u[i] - start_u[i]
        status, dl = _crisfield(lp, lu, ipiv, R, q, Du, lam - start_lam, ds, psi2, duR, duq, w, du)
    if status != CONVERGED or not (_finite(du) and np.isfinite(dl)):
        return FAILED, lam
    for i in range(u.shape[0]):
        u[i] = u[i] + du[i]
    return CONVERGED, lam + dl


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _floor(u_max, consts):  # pragma: no cover - jitted
    """``_Tracer.floor``: the residual's round-off floor at max abs(U) = u_max."""
    k_max, l_max, sqrt_n, ea_max = consts[3], consts[4], consts[5], consts[6]
    noise = _EPS * k_max * (l_max + u_max) * sqrt_n
    low = 1e-15 * ea_max
    return low if low > noise else noise


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def crisfield_newton(start_u, start_lam, pred, ds, consts, max_iterations, geo, law_code, k, loads, flags,
                     lp, out, work_arrays):  # pragma: no cover - jitted
    """The corrector of one step (``_Tracer.correct`` with Crisfield's update, or load control's) from the
    predicted increment ``pred``. ``consts`` = (ψ², rtol, ‖f_ref‖, k_max, l_max, √n_members, max EA, l_max again as
    the step's length scale, the dead load's norm, 1 for load control else 0). The converged point's state is left
    in ``out`` (u, x, f, length, direction, stretch, t, kt, blocks, K, lu, ipiv, R, and K⁻¹q as ``Linear.Kq``
    would solve it). ``lp`` holds the addresses of LAPACK's dsytrf and dsytrs and BLAS's ddot, and their integer
    arguments (:func:`_dsytrf`, :func:`_dsytrs`, :func:`_dot`). Returns (status, iterations, λ, factorizations
    made, whether that K⁻¹q is finite: where it is not, the Python solve raises as it would)."""
    psi2, rtol, ref_norm, lscale, dead_scale = consts[0], consts[1], consts[2], consts[7], consts[8]
    u, x, f, length, direction, stretch, t, kt, blocks, K, lu, ipiv, R, kq = out
    disp, Du, duR, duq, w, du, work = work_arrays
    q = loads[0]  # q = f_ref: no prescribed motion, no actuation
    n = u.shape[0]
    for i in range(n):
        u[i] = start_u[i] + pred[i]
    lam = start_lam + pred[n]
    n_fact = 0
    for it in range(1, max_iterations + 1):
        u_max = _evaluate(u, lam, geo, law_code, k, loads, flags, x, disp, length, direction, stretch, t, kt, f,
                          blocks, K, R)
        fs = _factorized(lp, K, lu, ipiv, work)
        if fs != 0:
            return FALLBACK, it, lam, n_fact, False
        n_fact += 1
        rn = _l2(lp, R)
        if not np.isfinite(rn) and not _finite(R):
            return FAILED, it, lam, n_fact, False
        scale = _l2(lp, t) + abs(lam) * ref_norm + dead_scale
        if it > 1 and rn <= rtol * scale + _floor(u_max, consts):
            return CONVERGED, it - 1, lam, n_fact, _solved(lp, lu, ipiv, q, kq)
        status, lam = _update(lp, lu, ipiv, R, q, u, start_u, lam, start_lam, ds, psi2, consts[9] > 0.0, Du, duR,
                              duq, w, du)
        if status != CONVERGED:
            return FAILED, it, lam, n_fact, False
        if it > 1 and _l2(lp, du) <= 1e-14 * lscale and rn <= 1e-6 * scale:
            _evaluate(u, lam, geo, law_code, k, loads, flags, x, disp, length, direction, stretch, t, kt, f, blocks,
                      K, R)
            if _factorized(lp, K, lu, ipiv, work) != 0:
                return FALLBACK, it, lam, n_fact, False
            return CONVERGED, it, lam, n_fact + 1, _solved(lp, lu, ipiv, q, kq)
    return FAILED, max_iterations, lam, n_fact, False
