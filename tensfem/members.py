"""Pure array kernels shared by statics and dynamics (docs/physics.md §1).

Notation (``docs/notation.md``): for member i joining nodes a → b, ``d = x_b − x_a``, ``l = |d|``,
``e = d / l``; the axial force t and its material tangent k̃ = dt/dl come from the member's law
(:mod:`tensfem.laws`): ``t = k̃ (l − l̄)`` for a bar or a taut cable, 0 for a slack one (a cable at exactly
``l = l̄`` counts as taut, the paper's ``l ≥ l̄`` convention, so a zero-prestress cable contributes its material
stiffness at the start of a path).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def kinematics(x: FloatArray, members: NDArray[np.int64]) -> tuple[FloatArray, FloatArray]:
    """Member lengths and unit directions.

    The squared length is summed axis by axis, d₀² + d₁² (+ d₂²), in the order the fused kernels of
    :mod:`tensfem.dynamics` use, so both paths give the same bits in 1, 2 and 3 dimensions.

    Parameters
    ----------
    x : (n_nodes, dim) positions [m]
    members : (n_members, 2) node indices

    Returns
    -------
    length : (n_members,) [m]
    direction : (n_members, dim) unit vectors from end 0 to end 1
    """
    d = member_vectors(x, members)
    length = np.sqrt(_squared(d))
    return length, d / length[:, None]


def member_vectors(x: FloatArray, members: NDArray[np.int64]) -> FloatArray:
    """End 1 minus end 0 of each member, x_b − x_a, shape (n_members, dim).

    ``np.take`` on contiguous copies of the two index columns: the same values as ``x[members[:, 1]] −
    x[members[:, 0]]``, without the slow path numpy takes for a row gather by fancy indexing (the member state of
    the energy audit and the step guard, called every check of a run, gathers this way)."""
    ends0, ends1 = np.ascontiguousarray(members[:, 0]), np.ascontiguousarray(members[:, 1])
    return np.take(x, ends1, axis=0) - np.take(x, ends0, axis=0)


def _squared(d: FloatArray) -> FloatArray:
    sq = d[:, 0] * d[:, 0]
    for a in range(1, d.shape[1]):  # ≤ 3 axes
        sq = sq + d[:, a] * d[:, a]
    return sq


def squared_lengths(x: FloatArray, members: NDArray[np.int64]) -> FloatArray:
    """Squared member lengths, summed axis by axis as in :func:`kinematics` (whose lengths are their roots)."""
    return _squared(member_vectors(x, members))


def nodal_force(t: FloatArray, direction: FloatArray, members: NDArray[np.int64], n_nodes: int) -> FloatArray:
    """Internal nodal forces f = ∂E/∂x, shape (n_nodes, dim): +t e at end 1, −t e at end 0."""
    return nodal_force_from_vectors(t[:, None] * direction, members, n_nodes)


def tangent_blocks(length: FloatArray, direction: FloatArray, t: FloatArray, k_eff: FloatArray,
                   geometric: bool = True) -> FloatArray:
    """Member tangent blocks k_m = k̃ e eᵀ + (t / l)(I − e eᵀ), shape (n_members, dim, dim).

    The member's 2·dim × 2·dim stiffness is ``[[k_m, −k_m], [−k_m, k_m]]``. The first term is the material
    stiffness, the second the geometric (stress) stiffness. ``geometric=False`` drops the latter (used by the
    tests to show the Taylor test catches it).
    """
    dim = direction.shape[1]
    ee = direction[:, :, None] * direction[:, None, :]
    blocks = k_eff[:, None, None] * ee
    if geometric:
        blocks += (t / length)[:, None, None] * (np.eye(dim)[None] - ee)
    return blocks


def tangent_matvec(blocks: FloatArray, v: FloatArray, members: NDArray[np.int64], n_nodes: int) -> FloatArray:
    """K v without assembling K: member b gets k_m (v_b − v_a), member a its negative. v: (n_nodes, dim)."""
    w = np.einsum("mij,mj->mi", blocks, member_vectors(v, members))
    return nodal_force_from_vectors(w, members, n_nodes)


def nodal_force_from_vectors(w: FloatArray, members: NDArray[np.int64], n_nodes: int) -> FloatArray:
    """Scatter per-member vectors w (n_members, dim): +w to end 1, −w to end 0.

    Each node's sum runs over its members in index order, end 1's +w before end 0's −w within a member (one
    ``bincount`` over the interleaved ends), the order in which the fused kernels of :mod:`tensfem.dynamics`
    accumulate into one array: both paths give the same bits.
    """
    dim = w.shape[1]
    ends = members[:, ::-1].ravel()  # j0, i0, j1, i1, …
    f = np.empty((n_nodes, dim))
    pm = np.empty((w.shape[0], 2))  # +w, −w of each member, interleaved as the ends
    for a in range(dim):  # loop over ≤ 3 axes, not members
        pm[:, 0] = w[:, a]
        np.negative(w[:, a], out=pm[:, 1])
        f[:, a] = np.bincount(ends, pm.ravel(), n_nodes)
    return f
