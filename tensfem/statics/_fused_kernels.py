"""Jitted kernels of :mod:`tensfem.statics.fused` (imports numba; loaded only when a path takes the fused
evaluation).

Each kernel repeats, operation for operation and in the same order, what the numpy path computes
(:meth:`tensfem.statics.StaticProblem.positions`, ``displacement``, :meth:`tensfem.assembly.Assembler.member_state`,
:func:`tensfem.members.nodal_force`, :func:`tensfem.members.tangent_blocks` and the dense tangent of
``_Pattern.build_dense``), so a path traced either way has the same bits (tests/test_fused_statics.py):

* squared lengths are summed axis by axis from the first axis (``members._squared``), and the dot products of the
  stretch as numpy's ``einsum`` sums three axes: the first and the third product, then the second;
* each node's force sums its members in index order, end 1's +w before end 0's −w (numpy's ``bincount`` over the
  interleaved ends);
* each entry of K_ff sums its members' signed block entries in member order, from zero (the CSR product of the
  numpy path's gather matrix, whose columns are member-major).
"""

import numba
import numpy as np

__all__ = ["forces_and_tangent", "kinematics"]


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def row_dots(ref_vec, disp, m, a, b, dim):  # pragma: no cover - jitted
    """D·ΔU and ΔU·ΔU of member m, summed as numpy's ``einsum("ij,ij->i")`` sums them: the first and the third
    product, then the second, over three axes (tests/test_fused_statics.py checks the order)."""
    u0 = disp[b] - disp[a]
    if dim == 1:
        return ref_vec[m, 0] * u0, u0 * u0
    u1 = disp[b + 1] - disp[a + 1]
    if dim == 2:
        return ref_vec[m, 0] * u0 + ref_vec[m, 1] * u1, u0 * u0 + u1 * u1
    u2 = disp[b + 2] - disp[a + 2]
    return ((ref_vec[m, 0] * u0 + ref_vec[m, 2] * u2) + ref_vec[m, 1] * u1,
            (u0 * u0 + u2 * u2) + u1 * u1)


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def kinematics(u, lam, x0, pres, offset, free, members, ref_vec, ref_len, ref_stretch, x, disp, length,
               direction, stretch):  # pragma: no cover - jitted
    """Positions x = x0 + λ p (+ u on the free DOFs) and displacements U = (x0 − X) + λ p (+ u), both flat; each
    member's length, unit direction and stretch l − l̄ = (2 D·ΔU + ΔU·ΔU)/(l + L) + (L − l̄), into the arrays
    given. Returns max abs(U) (NaN where a displacement is: numpy's max)."""
    for i in range(x0.shape[0]):
        x[i] = x0[i] + lam * pres[i]
        disp[i] = offset[i] + lam * pres[i]
    for i in range(free.shape[0]):
        x[free[i]] += u[i]
        disp[free[i]] += u[i]
    u_max = 0.0
    for i in range(disp.shape[0]):
        v = abs(disp[i])
        if v > u_max or v != v:
            u_max = v
            if v != v:
                break
    dim = direction.shape[1]
    for m in range(members.shape[0]):
        a = members[m, 0] * dim
        b = members[m, 1] * dim
        sq = 0.0
        for k in range(dim):
            d = x[b + k] - x[a + k]
            direction[m, k] = d
            sq += d * d
        dots, dd = row_dots(ref_vec, disp, m, a, b, dim)
        ln = np.sqrt(sq)
        length[m] = ln
        for k in range(dim):
            direction[m, k] = direction[m, k] / ln
        stretch[m] = (2.0 * dots + dd) / (ln + ref_len[m]) + ref_stretch[m]
    return u_max


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def forces_and_tangent(t, k, length, direction, members, red, f, blocks, K):  # pragma: no cover - jitted
    """The internal forces f (flat, every DOF), the member blocks k_m = k̃ e eᵀ + (t/l)(I − e eᵀ) and the dense
    tangent K_ff on the free DOFs (``red``: each DOF's index among the unknowns, −1 where held), into the arrays
    given (f and K are cleared here)."""
    dim = direction.shape[1]
    f[:] = 0.0
    K[:, :] = 0.0
    for m in range(members.shape[0]):
        a = members[m, 0] * dim
        b = members[m, 1] * dim
        tm = t[m]
        for i in range(dim):
            w = tm * direction[m, i]
            f[b + i] += w
            f[a + i] += -w
        tl = tm / length[m]
        km = k[m]
        for i in range(dim):
            for j in range(dim):
                ee = direction[m, i] * direction[m, j]
                blocks[m, i, j] = km * ee + tl * ((1.0 if i == j else 0.0) - ee)
        for i in range(dim):
            ra, rb = red[a + i], red[b + i]
            for j in range(dim):
                ca, cb = red[a + j], red[b + j]
                v = blocks[m, i, j]
                if ra >= 0:
                    if ca >= 0:
                        K[ra, ca] += v
                    if cb >= 0:
                        K[ra, cb] += -v
                if rb >= 0:
                    if ca >= 0:
                        K[rb, ca] += -v
                    if cb >= 0:
                        K[rb, cb] += v
