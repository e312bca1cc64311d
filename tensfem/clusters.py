"""Clustered cables: one cable running through several nodes as frictionless pulleys (docs/physics.md §15).

A cluster is an ordered chain of cable members (its *segments*) that share one rest length l̄_c = Σ l̄_s and one
axial stiffness EA. Its tension follows its law at the cluster's strain (L_c − l̄_c)/l̄_c, L_c = Σ l_s, and every
segment carries that tension along its own direction; the nodes inside the chain are frictionless pulleys.

The member arrays keep one entry per segment. :meth:`ClusterMap.pool` gives each segment the share
l̄_s/l̄_c of its cluster's elongation: the segment's strain is then the cluster's, so any law of the strain gives
every segment the cluster's tension, the segment tangent k̃_c l̄_c/l̄_s (the segments' series stiffness sums to the
cluster's: Σ l̄_s/(k̃_c l̄_c) = 1/k̃_c) and the share l̄_s/l̄_c of the cluster's energy. Only the tangent is not
member by member: its material part is the rank-one k̃_c g gᵀ, g = ∂L_c/∂x = Σ_s ±e_s at the segments' ends
(:meth:`ClusterMap.material_tangent`), in place of the segments' own k̃ e eᵀ blocks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["ClusterMap"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class ClusterMap:
    """The clusters of a structure as flat arrays.

    ``members``: every clustered member, cluster by cluster, each cluster in path order; ``owner``: the cluster of
    each; ``first``: the position in ``members`` of each cluster's first segment.
    """

    members: IntArray
    owner: IntArray
    first: IntArray
    n_members: int

    @classmethod
    def of(cls, clusters: Sequence[IntArray], n_members: int) -> ClusterMap:
        sizes = np.array([c.size for c in clusters], dtype=np.int64)
        members = np.concatenate(clusters).astype(np.int64) if clusters else np.zeros(0, dtype=np.int64)
        owner = np.repeat(np.arange(sizes.size), sizes)
        first = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if sizes.size else sizes
        for a in (members, owner, first):
            a.setflags(write=False)
        return cls(members, owner, first, n_members)

    @property
    def n_clusters(self) -> int:
        return int(self.first.size)

    @cached_property
    def mask(self) -> NDArray[np.bool_]:
        """True for the clustered members, shape (n_members,)."""
        m = np.zeros(self.n_members, dtype=bool)
        m[self.members] = True
        return m

    @cached_property
    def index(self) -> IntArray:
        """The cluster of every member, −1 for a member in none, shape (n_members,)."""
        out = np.full(self.n_members, -1, dtype=np.int64)
        out[self.members] = self.owner
        return out

    def totals(self, v: FloatArray) -> FloatArray:
        """Σ over each cluster's segments of a per-member quantity, shape (n_clusters,) (summed in path order)."""
        return np.asarray(np.bincount(self.owner, v[self.members], self.n_clusters), dtype=np.float64)

    def shares(self, rest: FloatArray) -> FloatArray:
        """Each segment's share l̄_s/l̄_c of its cluster's rest length, in the order of ``members``."""
        return np.asarray(rest[self.members] / self.totals(rest)[self.owner], dtype=np.float64)

    def pool(self, v: FloatArray, rest: FloatArray, shares: FloatArray | None = None) -> FloatArray:
        """A copy of the per-member ``v`` in which each segment holds the share l̄_s/l̄_c of its cluster's total
        (``rest``: the members' rest lengths; ``shares``: their :meth:`shares`, when known)."""
        out = v.copy()
        out[self.members] = (self.shares(rest) if shares is None else shares) * self.totals(v)[self.owner]
        return out

    def cluster_tangent(self, k_eff: FloatArray, rest: FloatArray) -> FloatArray:
        """k̃_c = dt_c/dL_c of each cluster from its first segment's tangent k̃_c l̄_c/l̄_s (see the module)."""
        s = self.members[self.first]
        return np.asarray(k_eff[s] * rest[s] / self.totals(rest), dtype=np.float64)

    def gradient(self, direction: FloatArray, ends: IntArray, n_nodes: int) -> sp.csr_matrix:
        """G = ∂L_c/∂x (n_clusters × n_nodes·dim): +e_s at each segment's end 1, −e_s at its end 0."""
        dim = direction.shape[1]
        m = self.members
        e = direction[m]
        rows = np.repeat(self.owner, 2 * dim)
        cols = ((ends[m][:, ::-1, None] * dim + np.arange(dim)).reshape(m.size, 2 * dim)).ravel()
        data = np.concatenate([e, -e], axis=1).ravel()
        return sp.csr_matrix((data, (rows, cols)), shape=(self.n_clusters, n_nodes * dim))

    def material_tangent(self, k_c: FloatArray, G: sp.csr_matrix, dofs: IntArray | None = None) -> sp.csr_matrix:
        """Σ_c k̃_c g_c g_cᵀ (on the DOFs ``dofs`` only, when given)."""
        g = G if dofs is None else G[:, dofs]
        return (g.T @ sp.diags(k_c) @ g).tocsr()
