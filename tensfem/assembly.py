"""Assembler: DOF map, fixed sparsity pattern, internal force, tangent stiffness, lumped mass, energies.

DOFs are node-major: dof = node · dim + axis. The sparsity pattern of K and the scatter map from the member
blocks into CSR storage are computed once per Assembler; every later tangent only fills the data array.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from . import members as mk
from .clusters import SlipRun, slip_tangent
from .errors import ValidationError
from .structure import Structure

__all__ = ["Assembler", "MemberState"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MemberState:
    """Member quantities at one configuration (all shape (n_members,) except ``direction``).

    ``k_eff`` is the material tangent dt/dl of each member's law, ``force`` its axial force (tension positive),
    ``stretch`` l − l̄ and ``law_state`` the trial internal state of the laws (the permanent elongation of
    yielding cables; zeros otherwise).
    """

    length: FloatArray
    direction: FloatArray
    k_eff: FloatArray
    force: FloatArray
    stretch: FloatArray
    law_state: FloatArray
    rest: FloatArray | None = None  # the rest lengths it was computed with, when not the structure's
    slips: tuple[SlipRun, ...] = ()  # the runs of clustered segments slipping through pulleys with friction

    @property
    def slack(self) -> NDArray[np.bool_]:
        """Members that carry nothing and have no stiffness: slack cables, springs out of contact."""
        return (self.k_eff == 0.0) & (self.force == 0.0)


@dataclass(frozen=True)
class _Pattern:
    """The CSR pattern of an assembled tangent and the map from the member blocks to its values.

    ``gather`` is a sparse (nnz × n_members·dim²) matrix of ±1: K's data = gather @ blocks.ravel(), the blocks
    k_m of :func:`tensfem.members.tangent_blocks`. Entry (a, a) and (b, b) of member m get +k_m, (a, b) and (b, a)
    get −k_m; where several members share an entry, their terms are summed in member order, as a scatter-add
    would. One sparse product replaces forming the 2·dim × 2·dim member matrices and scattering them.
    """

    indptr: NDArray[np.int32]
    indices: NDArray[np.int32]
    gather: sp.csr_matrix
    shape: tuple[int, int]
    flat: NDArray[np.int64]  # row · n + column of each stored entry, in CSR order

    def build(self, blocks: FloatArray) -> sp.csr_matrix:
        data = self.gather @ blocks.ravel()
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)

    def build_dense(self, blocks: FloatArray) -> FloatArray:
        """The same matrix as a dense array (the same values, bit for bit): for small systems, whose dense
        factorization would convert the CSR matrix anyway, this skips building it."""
        K = np.zeros(self.shape[0] * self.shape[1])
        K[self.flat] = self.gather @ blocks.ravel()
        return K.reshape(self.shape)


def _pattern(rows: NDArray[np.int64], cols: NDArray[np.int64], n: int, dim: int,
             keep: NDArray[np.bool_] | None) -> _Pattern:
    """rows, cols: the COO entries of every member's 2·dim × 2·dim matrix, member-major (Assembler._coo), with
    ``keep`` those that stay (the reduced pattern) or None for all."""
    e = np.arange(rows.size) if keep is None else np.flatnonzero(keep)
    r_e, c_e = rows[e], cols[e]
    key = r_e * n + c_e
    uniq, scatter = np.unique(key, return_inverse=True)
    r = uniq // n
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=n), out=indptr[1:])
    side = 2 * dim
    member, local = np.divmod(e, side * side)
    p, q = np.divmod(local, side)  # row and column within the member's matrix
    sign = np.where(p // dim == q // dim, 1.0, -1.0)
    column = member * dim * dim + (p % dim) * dim + q % dim  # the entry of k_m it takes
    n_blocks = int(rows.size // (side * side)) * dim * dim
    gather = sp.csr_matrix((sign, (scatter.ravel(), column)), shape=(int(uniq.size), n_blocks))
    return _Pattern(indptr.astype(np.int32), (uniq % n).astype(np.int32), gather, (n, n), uniq)


class Assembler:
    """Assembles a :class:`~tensfem.structure.Structure`'s internal forces and tangent stiffness.

    Parameters
    ----------
    structure : Structure

    Examples
    --------
    >>> asm = Assembler(s)
    >>> f = asm.internal_force(x)            # (n_nodes, dim)
    >>> K = asm.tangent_stiffness(x)         # scipy.sparse CSR, (n_dofs, n_dofs)
    """

    def __init__(self, structure: Structure) -> None:
        self.structure = structure
        s = structure
        self.dim = s.dim
        self.n_nodes = s.n_nodes
        self.n_dofs = s.n_dofs
        self._k = s.stiffness
        self._rest = s.rest_length
        self._members = s.members
        self.laws = s.law_set
        self.clusters = None if s.cluster_map is None else s.cluster_map.frictionless()  # pooled (frictionless)
        self.capstan = None if s.cluster_map is None else s.cluster_map.capstan(s.axial_stiffness)  # with friction
        self._shares = None if self.clusters is None else self.clusters.shares(s.rest_length)  # the structure's own
        # reference member vectors and lengths, for stretches computed from displacements (member_state)
        self._ref_vec = s.nodes[s.members[:, 1]] - s.nodes[s.members[:, 0]]
        self._ref_len = np.sqrt(np.einsum("ij,ij->i", self._ref_vec, self._ref_vec))
        self._ref_stretch = self._ref_len - s.rest_length  # L − l̄, once
        self._zero_state = np.zeros(s.law_set.state_size)  # one slot per member, and the two-part laws' second
        self._zero_state.setflags(write=False)
        fixed = s.fixed.ravel()
        self.free_dofs: NDArray[np.int64] = np.flatnonzero(~fixed)
        self.fixed_dofs: NDArray[np.int64] = np.flatnonzero(fixed)

    @property
    def initial_law_state(self) -> FloatArray:
        """The laws' internal state of the unloaded structure (zeros), shape (``laws.state_size``,): a slot per
        member, then the second parts of two-part laws (:attr:`tensfem.laws.LawSet.second`)."""
        return self._zero_state.copy()

    # ------------------------------------------------------------------ helpers
    def positions(self, x: ArrayLike) -> FloatArray:
        """Validate and return positions as an (n_nodes, dim) float array."""
        X = np.asarray(x, dtype=np.float64)
        if X.shape != (self.n_nodes, self.dim):
            if X.shape == (self.n_dofs,):
                return X.reshape(self.n_nodes, self.dim)
            raise ValidationError("x", f"expected positions of shape {(self.n_nodes, self.dim)}, got {X.shape}")
        return X

    def member_state(self, x: ArrayLike, displacement: ArrayLike | None = None,
                     law_state: ArrayLike | None = None, rest: FloatArray | None = None) -> MemberState:
        """Lengths, directions, axial forces and tangents of every member at positions ``x``, through its law.

        With ``displacement`` (U = x − the structure's nodes, known without cancellation, as in the statics) the
        stretch is computed as l − l̄ = (2 D·ΔU + ΔU·ΔU)/(l + L) + (L − l̄) from the reference member vector D and
        length L instead of as the difference of two nearly equal lengths, so its round-off scales with the
        displacement, not with the coordinates: very stiff bars (k̃ ~ 1e7 N/m at ‖x‖ ~ 1 m) and bar/cable
        stiffness ratios of 1e10 and more keep their digits. ``law_state`` is the committed internal state of
        the laws (default: the unloaded state); the result carries the trial state. ``rest``: rest lengths that
        replace the structure's (an actuated member's, :class:`~tensfem.statics.StaticProblem` ``actuation``), with
        the stiffness EA/l̄ of each.
        """
        X = self.positions(x)
        length, direction = mk.kinematics(X, self._members)
        own = rest is None
        rest_l = self._rest if rest is None else rest
        k = self._k if rest is None else self.structure.axial_stiffness / rest
        if displacement is None:
            stretch = length - rest_l
        else:
            U = self.positions(displacement)
            dU = mk.member_vectors(U, self._members)
            stretch = ((2.0 * np.einsum("ij,ij->i", self._ref_vec, dU) + np.einsum("ij,ij->i", dU, dU))
                       / (length + self._ref_len) + (self._ref_stretch if own else self._ref_len - rest_l))
        if self.clusters is not None:  # each segment takes its share of its cluster's elongation
            stretch = self.clusters.pool(stretch, rest_l, self._shares if own else None)
        state = self._zero_state if law_state is None else np.asarray(law_state, dtype=np.float64)
        slips: tuple[SlipRun, ...] = ()
        if self.capstan is not None:  # the pulleys' return mapping: the segments' rest lengths and slid lengths
            stretch, rest_l, state, slips = self.capstan.apply(length, direction, stretch, rest_l, state)
            k, own = self.structure.axial_stiffness / rest_l, False
        t, k_t, new_state = self.laws.force(stretch, rest_l, k, state)
        return MemberState(length, direction, k_t, t, stretch, new_state, None if own else rest_l, slips)

    @property
    def has_state(self) -> bool:
        """True when the member state carries an internal state: a law's, or the slid lengths of pulleys with
        friction."""
        return self.laws.has_state or self.capstan is not None

    # ------------------------------------------------------------------ forces and energies
    def internal_force(self, x: ArrayLike, state: MemberState | None = None) -> FloatArray:
        """Internal nodal forces f_int = ∂E/∂x [N], shape (n_nodes, dim)."""
        st = self.member_state(x) if state is None else state
        return mk.nodal_force(st.force, st.direction, self._members, self.n_nodes)

    def member_energy(self, x: ArrayLike, state: MemberState | None = None, rest: FloatArray | None = None
                      ) -> FloatArray:
        """Stored elastic energy of each member [J], shape (n_members,); ``rest`` as in :meth:`member_state`."""
        st = self.member_state(x, rest=rest) if state is None else state
        rest = rest if st.rest is None else st.rest  # the state's own: over pulleys with friction, the slid ones
        if rest is None:
            return self.laws.energy(st.stretch, self._rest, self._k, st.law_state)
        return self.laws.energy(st.stretch, rest, self.structure.axial_stiffness / rest, st.law_state)

    def dissipated_energy(self, state: MemberState) -> FloatArray:
        """Work dissipated so far by each member [J] (yielding cables; the friction of a cluster's pulleys at its
        last segment), shape (n_members,)."""
        out = self.laws.dissipated(self._rest, self._k, state.law_state)
        return out if self.capstan is None else out + self.capstan.dissipated(state.law_state)

    def elastic_energy(self, x: ArrayLike) -> float:
        return float(self.member_energy(x).sum())

    def kinetic_energy(self, v: ArrayLike) -> float:
        V = np.asarray(v, dtype=np.float64).reshape(self.n_nodes, self.dim)
        return float(0.5 * np.sum(self.structure.node_mass[:, None] * V * V))

    def lumped_mass(self) -> FloatArray:
        """Diagonal of the lumped mass matrix [kg], shape (n_dofs,), node-major."""
        return np.repeat(self.structure.node_mass, self.dim)

    # ------------------------------------------------------------------ tangent
    @cached_property
    def _coo(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        d = self.dim
        ends = self._members  # (m, 2)
        dofs = (ends[:, :, None] * d + np.arange(d)[None, None, :]).reshape(-1, 2 * d)  # (m, 2d)
        rows = np.repeat(dofs, 2 * d, axis=1).ravel()
        cols = np.tile(dofs, (1, 2 * d)).ravel()
        return rows, cols

    @cached_property
    def _full_pattern(self) -> _Pattern:
        rows, cols = self._coo
        return _pattern(rows, cols, self.n_dofs, self.dim, None)

    @cached_property
    def _reduced_pattern(self) -> _Pattern:
        rows, cols = self._coo
        red = np.full(self.n_dofs, -1, dtype=np.int64)
        red[self.free_dofs] = np.arange(self.free_dofs.size)
        keep = (red[rows] >= 0) & (red[cols] >= 0)
        return _pattern(red[rows], red[cols], int(self.free_dofs.size), self.dim, keep)

    def tangent_blocks(self, state: MemberState, geometric: bool = True) -> FloatArray:
        """The member blocks k_m of the tangent at a member state, shape (n_members, dim, dim)
        (:func:`tensfem.members.tangent_blocks`); computed once, they serve both ``tangent_stiffness`` and
        ``tangent_matvec``. A clustered segment's block is its geometric part only: the cluster's material
        stiffness is the rank-one term of :meth:`cluster_tangent`."""
        k = state.k_eff if self.clusters is None else np.where(self.clusters.mask, 0.0, state.k_eff)
        if state.slips:  # a slipping run's material stiffness couples its segments (slip_tangent)
            k = k.copy()
            for run in state.slips:
                k[run.members] = 0.0
        return mk.tangent_blocks(state.length, state.direction, state.force, k, geometric)

    def cluster_tangent(self, state: MemberState, reduced: bool = False) -> sp.csr_matrix | None:
        """The clusters' material stiffness Σ_c k̃_c g_c g_cᵀ (docs/physics.md §15) at a member state, on the free
        DOFs with ``reduced``; None for a structure without clusters. k̃_c is read back from the segments'
        tangents k̃_c l̄_c/l̄_s with the rest lengths the state was computed with (an actuated state's own)."""
        c = self.clusters
        slip = None
        if state.slips:  # pulleys with friction that slip: not symmetric
            slip = slip_tangent(state.slips, self.n_nodes, self.dim)
            slip = slip[self.free_dofs][:, self.free_dofs] if reduced else slip
        if c is None:
            return slip
        G = c.gradient(state.direction, self._members, self.n_nodes)
        rest = self._rest if state.rest is None else state.rest
        pooled = c.material_tangent(c.cluster_tangent(state.k_eff, rest), G, self.free_dofs if reduced else None)
        return pooled if slip is None else (pooled + slip).tocsr()

    def tangent_stiffness(self, x: ArrayLike, *, reduced: bool = False, geometric: bool = True,
                          state: MemberState | None = None, blocks: FloatArray | None = None) -> sp.csr_matrix:
        """Tangent stiffness K = K_material + K_geometric [N/m], scipy CSR.

        Parameters
        ----------
        x : (n_nodes, dim) positions
        reduced : bool
            If True, only the free DOFs (rows and columns of ``free_dofs``), shape (n_free, n_free).
        geometric : bool
            Include the geometric (stress) stiffness; False only for diagnostics.
        state : the member state at x, when it is at hand
        blocks : the member blocks of :meth:`tangent_blocks`, when they are at hand (then x, state and geometric
            are not used)
        """
        pattern = self._reduced_pattern if reduced else self._full_pattern
        b, st = self._tangent_parts(x, state, blocks, geometric)
        K = pattern.build(b)
        extra = None if st is None else self.cluster_tangent(st, reduced)
        return K if extra is None else (K + extra).tocsr()

    def _tangent_parts(self, x: ArrayLike, state: MemberState | None, blocks: FloatArray | None,
                       geometric: bool = True) -> tuple[FloatArray, MemberState | None]:
        """The member blocks and the member state a tangent needs: those given, or those at x (no state when the
        blocks are given and the structure has no clusters)."""
        if state is None and (blocks is None or self.clusters is not None or self.capstan is not None):
            state = self.member_state(x)
        if blocks is None:
            assert state is not None
            blocks = self.tangent_blocks(state, geometric)
        return blocks, state

    def tangent_stiffness_dense(self, x: ArrayLike, *, reduced: bool = False, geometric: bool = True,
                                state: MemberState | None = None, blocks: FloatArray | None = None) -> FloatArray:
        """:meth:`tangent_stiffness` as a dense array (the same values, bit for bit), for small systems."""
        pattern = self._reduced_pattern if reduced else self._full_pattern
        b, st = self._tangent_parts(x, state, blocks, geometric)
        K = pattern.build_dense(b)
        extra = None if st is None else self.cluster_tangent(st, reduced)
        return K if extra is None else K + extra.toarray()

    def material_stiffness(self, x: ArrayLike) -> sp.csr_matrix:
        return self.tangent_stiffness(x, geometric=False)

    def geometric_stiffness(self, x: ArrayLike) -> sp.csr_matrix:
        st = self.member_state(x)
        return self.tangent_stiffness(x, state=st) - self.tangent_stiffness(x, geometric=False, state=st)

    def tangent_matvec(self, x: ArrayLike, v: ArrayLike, state: MemberState | None = None,
                       blocks: FloatArray | None = None) -> FloatArray:
        """K(x) v for v of shape (n_nodes, dim), without assembling K."""
        b, st = self._tangent_parts(x, state, blocks)
        V = self.positions(v)
        Kv = mk.tangent_matvec(b, V, self._members, self.n_nodes)
        extra = None if st is None else self.cluster_tangent(st)
        return Kv if extra is None else Kv + (extra @ V.ravel()).reshape(V.shape)
