"""Bloch–Floquet dispersion of a periodic cell: K(q) u = ω² M(q) u along a path of wave vectors
(docs/physics.md §12).

The cell is a :class:`~tensfem.structure.Structure` whose members may end on *image* nodes: copies of a cell node
shifted by a lattice vector combination n·A. A Bloch wave has u_image = u_node e^{i q·(n·A)}, so the cell's real
tangent K and mass M reduce to the Hermitian K(q) = Tᴴ K T and M(q) = Tᴴ M T over the *master* nodes (an image's
mass adds to its node's). The pairs are found from the geometry (every node that lies on another shifted by
−1, 0 or +1 of each lattice vector) or given.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .assembly import Assembler
from .errors import SolverError, ValidationError
from .modal import MassKind, mass_matrix
from .structure import Structure

__all__ = ["BRAVAIS", "NAMED_POINTS", "POINT_NAMES", "Cell", "Dispersion", "StrainedCell", "cell", "dispersion",
           "lattice_cell", "lattice_kind", "long_wave_speeds", "q_path", "strained"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
PAIR_RTOL = 1e-9  # of the cell's size: a node this close to another's shifted copy is its image
ZERO_RTOL = 1e-6  # a frequency at or below this of the largest counts as zero (the acoustic branches at Γ)


@dataclass(frozen=True)
class Cell:
    """A periodic cell: the structure, its lattice vectors (rows of ``vectors``), and for every node the master it
    is merged into and the lattice shift n (integers per vector) with X_node = X_master + n·A (a master: itself,
    n = 0)."""

    structure: Structure
    vectors: FloatArray
    master: IntArray
    shift: IntArray

    @property
    def masters(self) -> IntArray:
        return np.flatnonzero(self.master == np.arange(self.master.size))

    @property
    def reciprocal(self) -> FloatArray:
        """Reciprocal vectors b_k (rows), b_k · a_l = 2π δ_kl, in the span of the lattice vectors."""
        A = self.vectors
        return 2 * np.pi * np.linalg.solve(A @ A.T, A)

    def pairs(self) -> list[tuple[int, int, tuple[int, ...]]]:
        """(image, node, shift) for every image node."""
        return [(int(j), int(self.master[j]), tuple(int(v) for v in self.shift[j]))
                for j in range(self.master.size) if self.master[j] != j]


def _vectors(structure: Structure, vectors: ArrayLike) -> FloatArray:
    if structure.clusters:
        raise ValidationError("periodicity", "a structure with clustered cables has no Bloch cell yet (a cluster "
                                             "would have to close across the cell's faces)")
    A = np.atleast_2d(np.asarray(vectors, dtype=np.float64))
    d = structure.dim
    if A.ndim != 2 or A.shape[1] != d or not 1 <= A.shape[0] <= d:
        raise ValidationError("periodicity.vectors", f"expected 1 to {d} lattice vectors of {d} components, got "
                              f"shape {A.shape}")
    if not np.all(np.isfinite(A)) or np.linalg.matrix_rank(A) < A.shape[0]:
        raise ValidationError("periodicity.vectors", "must be finite and linearly independent")
    return A


def _found_pairs(X: FloatArray, A: FloatArray, tol: float) -> list[tuple[int, int, IntArray]]:
    """(image, node, n) for every node lying on another node shifted by n·A, n ∈ {−1, 0, 1}^k, n ≠ 0."""
    tree = cKDTree(X)
    k = A.shape[0]
    found = []
    for n in np.array(np.meshgrid(*[[-1, 0, 1]] * k, indexing="ij")).reshape(k, -1).T:
        if not n.any():
            continue
        dist, j = tree.query(X + n @ A, distance_upper_bound=tol)
        for i in np.flatnonzero(np.isfinite(dist)):
            found.append((int(j[i]), int(i), n.astype(np.int64)))
    return found


def _masters(n_nodes: int, pairs: Sequence[tuple[int, int, IntArray]], k: int) -> tuple[IntArray, IntArray]:
    """Each node's master (the lowest index of its class) and its shift from it, from (image, node, n) pairs."""
    master, shift = np.arange(n_nodes), np.zeros((n_nodes, k), dtype=np.int64)
    adj: dict[int, list[tuple[int, IntArray]]] = {}
    for j, i, n in pairs:
        adj.setdefault(i, []).append((j, n))
        adj.setdefault(j, []).append((i, -n))
    seen = np.zeros(n_nodes, dtype=bool)
    for root in range(n_nodes):
        if seen[root]:
            continue
        seen[root], stack = True, [root]
        while stack:  # X_j = X_root + shift_j · A over the class, walked from its lowest index
            i = stack.pop()
            for j, n in adj.get(i, ()):
                if not seen[j]:
                    seen[j], master[j], shift[j] = True, root, shift[i] + n
                    stack.append(j)
    return master, shift


def cell(structure: Structure, vectors: ArrayLike, pairs: Sequence[Sequence[int]] | None = None) -> Cell:
    """The periodic cell of ``structure`` under the lattice ``vectors`` (rows); ``pairs``: explicit
    ``[image, node, vector_index]`` triples (X_image = X_node + a_vector_index) instead of finding them."""
    s = structure
    A = _vectors(s, vectors)
    size = float(np.ptp(s.nodes, axis=0).max()) or 1.0
    if pairs is None:
        found = _found_pairs(s.nodes, A, PAIR_RTOL * size)
    else:
        found = []
        for p in pairs:
            if len(p) != 3 or not all(isinstance(v, (int, np.integer)) for v in p):
                raise ValidationError("periodicity.pairs", f"expected [image, node, vector_index], got {p!r}")
            j, i, v = (int(t) for t in p)
            if not (0 <= i < s.n_nodes and 0 <= j < s.n_nodes and 0 <= v < A.shape[0]):
                raise ValidationError("periodicity.pairs", f"index out of range in {list(p)!r}")
            n = np.zeros(A.shape[0], dtype=np.int64)
            n[v] = 1
            found.append((j, i, n))
    master, shift = _masters(s.n_nodes, found, A.shape[0])
    off = np.abs(s.nodes - s.nodes[master] - shift @ A).max(initial=0.0)
    if off > 1e-6 * size:
        raise ValidationError("periodicity.pairs", f"an image does not lie on its node shifted by the lattice "
                              f"vectors (off by {off:.3g} m)")
    return Cell(s, A, master, shift)


def _representatives(X: FloatArray, master: IntArray) -> IntArray:
    """For each node, the node of its translation class nearest the lattice's centroid (an interior one)."""
    d2 = np.sum((X - X.mean(axis=0)) ** 2, axis=1)
    order = np.lexsort((d2, master))  # by class, nearest first
    first = order[np.r_[True, master[order][1:] != master[order][:-1]]]
    rep = np.empty(X.shape[0], dtype=np.int64)
    rep[master[first]] = first
    return rep[master]


def _cell_members(s: Structure, master: IntArray, shift: IntArray, rep: IntArray) -> tuple[IntArray, IntArray]:
    """The members of one cell (their indices, and their (start, end) nodes of the lattice): every member oriented
    from its lower class (a member joining two nodes of one class: along its lattice shift) that starts at its class's
    representative node, so that coincident members (two cells' shares of one segment) keep their multiplicity.
    Classes and shifts are integers, so no rounding of coordinates enters."""
    p, q = s.members[:, 0], s.members[:, 1]
    dn = shift[q] - shift[p]
    first_nonzero = dn[np.arange(dn.shape[0]), np.argmax(dn != 0, axis=1)]
    flip = (master[q] < master[p]) | ((master[q] == master[p]) & (first_nonzero < 0))
    a, b = np.where(flip, q, p), np.where(flip, p, q)
    keep = np.flatnonzero(rep[a] == a)
    return keep, np.column_stack([a[keep], b[keep]])


def _stars(s: Structure, nodes: IntArray, grain: float) -> list[list[tuple[int, ...]]]:
    """Each node's members, as sorted (vector to the far end, kind, law) tuples on a grid of ``grain`` metres."""
    stars: list[list[tuple[int, ...]]] = [[] for _ in nodes]
    where = {int(n): k for k, n in enumerate(nodes)}
    for m, (p, q) in enumerate(s.members):
        for a, b in ((p, q), (q, p)):
            k = where.get(int(a))
            if k is not None:
                d = np.round((s.nodes[b] - s.nodes[a]) / grain).astype(np.int64)
                stars[k].append((*d.tolist(), int(s.kind[m]), int(s.law[m])))
    return [sorted(v) for v in stars]


def _check_periodic(s: Structure, A: FloatArray, rep: IntArray, tol: float) -> None:
    """Each node of the cut cell has the same members as one of its translates by ±a_k at least (else the vectors
    are not periods of the lattice's interior: a supercell's may be, or the lattice is too small)."""
    reps = np.unique(rep)
    tree = cKDTree(s.nodes)
    grain = 1e-6 * (float(np.ptp(s.nodes, axis=0).max()) or 1.0)
    translates = []
    for a in (*A, *(-A)):
        dist, j = tree.query(s.nodes[reps] + a, distance_upper_bound=tol)
        translates.append(np.where(np.isfinite(dist), j, -1))
    T = np.array(translates)
    own = _stars(s, reps, grain)
    others = _stars(s, np.unique(T[T >= 0]), grain)
    index = {int(n): k for k, n in enumerate(np.unique(T[T >= 0]))}
    for k, r in enumerate(reps):
        if not any(t >= 0 and others[index[int(t)]] == own[k] for t in T[:, k]):
            raise ValidationError("periodicity.vectors", f"node {int(r)} of the cell has other members than its "
                                  "translates by the lattice vectors: they are not periods of the lattice (a "
                                  "supercell's may be), or the lattice is too small for an interior cell")


def lattice_cell(structure: Structure, vectors: ArrayLike) -> Cell:
    """The periodic cell of a finite lattice (two or more cells along each vector, three for an interior cell):
    one node per translation class of the nodes and one member per class of the members, each the one nearest the
    lattice's centroid, with the members that start there (so that boundary cells, with their halved masses or
    missing members, are not used); a member's far end that is not its class's node becomes an image node
    (massless: its mass is its master's)."""
    s = structure
    A = _vectors(s, vectors)
    size = float(np.ptp(s.nodes, axis=0).max()) or 1.0
    tol = PAIR_RTOL * size
    master, shift = _masters(s.n_nodes, _found_pairs(s.nodes, A, tol), A.shape[0])
    if np.unique(master).size == s.n_nodes:
        raise ValidationError("periodicity.vectors", "no node of the lattice lies on another shifted by a lattice "
                              "vector: is it a lattice of these vectors?")
    rep = _representatives(s.nodes, master)
    _check_periodic(s, A, rep, tol)
    keep, ends = _cell_members(s, master, shift, rep)
    reps = np.unique(rep)
    index = {int(r): i for i, r in enumerate(reps)}
    nodes = [*s.nodes[reps]]
    images: dict[tuple[int, ...], int] = {}
    members = []
    for a, b in ends:
        target = s.nodes[b]
        j = index[int(rep[b])]
        n = shift[b] - shift[rep[b]]  # the far end's lattice shift from its class's node
        if n.any():  # an image of that node
            key = (j, *n.tolist())
            if key not in images:
                images[key] = len(nodes)
                nodes.append(target)
            j = images[key]
        members.append((index[int(a)], j))
    mass = np.concatenate([s.node_mass[reps], np.zeros(len(nodes) - reps.size)])
    cell_s = Structure(np.array(nodes), np.array(members), s.kind[keep], axial_stiffness=s.axial_stiffness[keep],
                       rest_length=s.rest_length[keep], node_mass=mass, laws=s.laws, law=s.law[keep],
                       allow_duplicate_members=True)
    return cell(cell_s, A)


@dataclass(frozen=True)
class StrainedCell:
    """A cell in equilibrium under a macroscopic deformation: ``cell`` has the deformed lattice vectors (I + H) a
    and its nodes where the cell's members balance (its images on their nodes shifted by the new vectors);
    ``residual`` [N] is the largest out-of-balance force of a cell node after ``n_newton`` Newton steps."""

    cell: Cell
    gradient: FloatArray
    residual: float
    n_newton: int


#: Newton steps of the strained cell's equilibrium
STRAIN_NEWTON = 50


def _gradient(d: int, strain: ArrayLike) -> FloatArray:
    H = np.asarray(strain, dtype=np.float64)
    if H.ndim == 0 and not float(H) > -1:
        raise ValidationError("dispersion.strain", f"a number must be above −1 (the cell shrunk to nothing or "
                              f"turned inside out), got {float(H)!r}")
    H = H * np.eye(d) if H.ndim == 0 else H
    if H.shape != (d, d) or not np.all(np.isfinite(H)):
        raise ValidationError("dispersion.strain", f"expected a number or a finite {d} × {d} displacement gradient, "
                              f"got shape {H.shape}")
    if np.linalg.det(np.eye(d) + H) <= 0:
        raise ValidationError("dispersion.strain", "I + H must keep the orientation (det(I + H) > 0)")
    return H


def strained(c: Cell, strain: ArrayLike, *, rtol: float = 1e-12) -> StrainedCell:
    """The cell in equilibrium under the macroscopic displacement gradient ``strain`` H (a number e: H = e I; a
    symmetric H is a small strain): every lattice vector a becomes (I + H) a, the nodes start at (I + H) x and move
    until the cell's nodes balance, each image kept on its node shifted by the new vectors (a static solve with
    periodic boundary conditions: the Bloch reduction at q = 0). Its members keep their rest lengths, so a cell
    stretched by H carries the prestress that H gives it (the paper's chain at a global precompression: H = −0.01).
    Newton's method with least-squares steps (the cell's rigid translations are free)."""
    s = c.structure
    H = _gradient(s.dim, strain)
    F = np.eye(s.dim) + H
    A = c.vectors @ F.T
    col, _, n = _reduction(c)
    rows = np.flatnonzero(col >= 0)
    asm = Assembler(s)
    X = s.nodes @ F.T
    u = X[c.masters].copy()

    def place(u_m: FloatArray) -> FloatArray:
        Y = X.copy()
        Y[c.masters] = u_m
        return np.asarray(Y[c.master] + c.shift @ A, dtype=np.float64)

    def residual(Y: FloatArray) -> tuple[FloatArray, float]:
        st = asm.member_state(Y)
        r = np.zeros(n)
        np.add.at(r, col[rows], -asm.internal_force(Y, st).ravel()[rows])  # Tᵀ R at q = 0
        return r, max(float(np.abs(st.force).max(initial=0.0)), 1e-300)

    k = float(s.law_set.max_tangent(s.rest_length, s.stiffness).max(initial=0.0))
    floor = 16 * np.finfo(float).eps * float(np.abs(X).max(initial=1.0)) * k
    Y = place(u)
    r, scale = residual(Y)
    i = 0
    for i in range(STRAIN_NEWTON + 1):
        if float(np.abs(r).max(initial=0.0)) <= max(rtol * scale, floor) or i == STRAIN_NEWTON:
            break
        K = np.real(_reduced(_entries(asm.tangent_stiffness(Y)), col, np.zeros((s.n_dofs, s.dim)), n,
                             np.zeros(s.dim)))
        du = np.linalg.lstsq(K, r, rcond=None)[0]
        step = np.zeros(s.n_dofs)
        step[rows] = du[col[rows]]
        u = u + step.reshape(-1, s.dim)[c.masters]
        Y = place(u)
        r, scale = residual(Y)
    res = float(np.abs(r).max(initial=0.0))
    if res > max(rtol * scale, floor) * 1e3:
        raise SolverError(f"the cell under the macroscopic strain found no equilibrium in {STRAIN_NEWTON} Newton "
                          f"steps (largest residual {res:.3g} N)")
    out = Cell(s.replace(nodes=Y), A, c.master, c.shift)
    return StrainedCell(out, H, res, i)


@dataclass(frozen=True)
class Dispersion:
    """Bands along a path of wave vectors.

    Attributes
    ----------
    q : (n_q, dim) wave vectors [rad/m]
    q_norm : (n_q,) distance along the path [rad/m]
    frequency_hz : (n_q, n_bands) ascending at each q (sign(ω²)·√|ω²|/2π)
    labels : [(q_index, name)] the named points of the path
    """

    q: FloatArray
    q_norm: FloatArray
    frequency_hz: FloatArray
    labels: tuple[tuple[int, str], ...]

    def band_gaps(self, min_width: float = 1e-3) -> list[tuple[float, float]]:
        """[lower, upper] of every complete gap along the path: the highest that bands 1..j reach, below the bottom
        of band j+1, when wider than ``min_width`` of its upper edge; none below the lowest nonzero band (flat
        zero bands are mechanisms, not a gap)."""
        f = self.frequency_hz
        top, bottom = f.max(axis=0), f.min(axis=0)
        below = np.maximum.accumulate(top)  # the highest any band below reaches
        return [(float(below[j]), float(bottom[j + 1])) for j in range(f.shape[1] - 1)
                if below[j] > 0 and bottom[j + 1] - below[j] > min_width * bottom[j + 1]]


#: named points of the Brillouin zone of an orthogonal lattice, in fractions of the reciprocal vectors
NAMED_POINTS: dict[str, tuple[float, float, float]] = {
    "G": (0, 0, 0), "X": (0.5, 0, 0), "Y": (0, 0.5, 0), "Z": (0, 0, 0.5), "M": (0.5, 0.5, 0), "R": (0.5, 0.5, 0.5)}

_S3 = 3 ** 0.5
#: the lattices that are not orthogonal and have named points: a standard primitive basis (rows, unit scale) and
#: the points in Cartesian coordinates of that basis, in units of 2π (its cube side or spacing = 1)
BRAVAIS: dict[str, tuple[tuple[tuple[float, ...], ...], dict[str, tuple[float, ...]]]] = {
    "hexagonal": (((1.0, 0.0), (0.5, _S3 / 2)),
                  {"G": (0.0, 0.0), "M": (0.0, 1 / _S3), "K": (2 / 3, 0.0)}),
    "fcc": (((0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0)),
            {"G": (0, 0, 0), "X": (0, 1, 0), "L": (0.5, 0.5, 0.5), "W": (0.5, 1, 0), "K": (0.75, 0.75, 0),
             "U": (0.25, 1, 0.25)}),
    "bcc": (((-0.5, 0.5, 0.5), (0.5, -0.5, 0.5), (0.5, 0.5, -0.5)),
            {"G": (0, 0, 0), "H": (0, 0, 1), "N": (0, 0.5, 0.5), "P": (0.25, 0.25, 0.25)}),
}
#: every name a path may use (each lattice accepts its own)
POINT_NAMES: tuple[str, ...] = tuple(dict.fromkeys([*NAMED_POINTS, *(n for _, pts in BRAVAIS.values() for n in pts)]))
GRAM_RTOL = 1e-9  # two lattices' Gram matrices this close (relative) are the same lattice


@functools.cache
def _unimodular(k: int) -> NDArray[np.int64]:
    """Every k × k matrix of entries −1, 0, 1 with determinant ±1 (recombinations of a basis into another); made
    once per k (read-only)."""
    Ms = np.array(list(itertools.product((-1, 0, 1), repeat=k * k)), dtype=np.int64).reshape(-1, k, k)
    out = Ms[np.abs(np.round(np.linalg.det(Ms))) == 1]
    out.setflags(write=False)
    return out


def lattice_kind(c: Cell) -> tuple[str, FloatArray]:
    """The kind of the cell's lattice ("orthogonal", "hexagonal", "fcc", "bcc", or "other") and the basis (rows,
    integer recombinations of its vectors) in which its named points are read: the vectors themselves for an
    orthogonal lattice, else a basis with the standard one's Gram matrix (up to scale), so that the two differ by a
    rotation (or reflection) and a scale only."""
    A = c.vectors
    G = A @ A.T
    k = A.shape[0]
    off = G - np.diag(np.diag(G))
    if np.abs(off).max(initial=0.0) <= GRAM_RTOL * np.abs(G).max():
        return "orthogonal", A
    Ms = _unimodular(k)
    Gs = np.einsum("nij,jk,nlk->nil", Ms, G, Ms)
    for kind, (basis, _) in BRAVAIS.items():
        S = np.array(basis)
        if S.shape[0] != k:
            continue
        Gstd = S @ S.T
        scale = np.trace(Gs, axis1=1, axis2=2) / np.trace(Gstd)
        ok = np.abs(Gs - scale[:, None, None] * Gstd).max(axis=(1, 2)) <= GRAM_RTOL * np.abs(G).max()
        if ok.any():
            return kind, np.asarray(Ms[int(np.argmax(ok))] @ A, dtype=np.float64)
    return "other", A


def _point(c: Cell, name: str, lattice: tuple[str, FloatArray]) -> FloatArray:
    """The named point ``name`` of the cell's zone; ``lattice``: the cell's :func:`lattice_kind`."""
    kind, A = lattice
    if kind in BRAVAIS:  # the standard point, carried by the rotation that takes the standard basis onto A
        basis, points = BRAVAIS[kind]
        if name not in points:
            raise ValidationError("dispersion.q_path", f"point {name!r} is not a named point of the {kind} lattice; "
                                  f"use {', '.join(points)}")
        S = np.array(basis)
        frac = S @ np.array(points[name])  # q = Σ f_k b_k has a_k · q = 2π f_k
        return np.asarray(frac @ (2 * np.pi * np.linalg.solve(A @ A.T, A)), dtype=np.float64)
    if name not in NAMED_POINTS:
        raise ValidationError("dispersion.q_path", f"point {name!r} is not a named point of an orthogonal lattice; "
                              f"use {', '.join(NAMED_POINTS)}" if name in POINT_NAMES else
                              f"unknown point {name!r}; use {', '.join(POINT_NAMES)}")
    if kind == "other":
        raise ValidationError("dispersion.q_path", "the lattice vectors are neither orthogonal nor hexagonal, "
                              "face- or body-centred cubic: give the wave vectors as [dispersion] points")
    B = c.reciprocal
    frac = np.array(NAMED_POINTS[name], dtype=np.float64)
    if np.any(frac[B.shape[0]:] != 0):
        raise ValidationError("dispersion.q_path", f"point {name!r} needs {int(np.flatnonzero(frac)[-1]) + 1} "
                              f"lattice vectors; this cell has {B.shape[0]}")
    return np.asarray(frac[:B.shape[0]] @ B, dtype=np.float64)


def q_path(c: Cell, names: Sequence[str] = ("G", "X"), n_q: int = 50
           ) -> tuple[FloatArray, tuple[tuple[int, str], ...]]:
    """About ``n_q`` wave vectors [rad/m] along straight segments through the named points of the Brillouin zone
    (:data:`NAMED_POINTS`), spaced evenly by length, every named point on the path; and (index, name) of those."""
    if len(names) < 2:
        raise ValidationError("dispersion.q_path", "needs two named points or more")
    lattice = lattice_kind(c)
    pts = np.array([_point(c, n, lattice) for n in names])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    at = np.concatenate([[0.0], np.cumsum(seg)])
    if at[-1] == 0:
        raise ValidationError("dispersion.q_path", "the path has zero length")
    s = np.unique(np.concatenate([np.linspace(0, at[-1], max(int(n_q), 2)), at]))
    i = np.minimum(np.searchsorted(at, s, side="right") - 1, seg.size - 1)
    t = np.where(seg[i] > 0, (s - at[i]) / np.where(seg[i] > 0, seg[i], 1.0), 0.0)
    q = pts[i] + t[:, None] * (pts[i + 1] - pts[i])
    return q, tuple((int(np.argmin(np.abs(s - a))), n) for a, n in zip(at, names, strict=True))


def _reduction(c: Cell) -> tuple[IntArray, FloatArray, int]:
    """For every DOF of the cell: its column among the reduced unknowns, the free DOFs of the masters (−1: its
    master's DOF is held), the lattice offset n·A of its node [m] (its Bloch phase is e^{i q·offset}), and the
    number of unknowns."""
    s, d = c.structure, c.structure.dim
    own = (c.master[:, None] * d + np.arange(d)).ravel()  # each DOF's master DOF
    is_master = np.repeat(c.master == np.arange(s.n_nodes), d)
    free = np.flatnonzero(is_master & ~s.fixed.ravel())
    pos = np.full(s.n_dofs, -1, dtype=np.int64)
    pos[free] = np.arange(free.size)
    return pos[own], np.repeat(c.shift @ c.vectors, d, axis=0), int(free.size)


def _reduced(entries: tuple[IntArray, IntArray, FloatArray], col: IntArray, offset: FloatArray, n: int,
             q: FloatArray) -> NDArray[np.complex128]:
    """Tᴴ A T at wave vector q for a real symmetric A given by its (row, column, value) entries."""
    r, cc, v = entries
    ok = (col[r] >= 0) & (col[cc] >= 0)
    r, cc, v = r[ok], cc[ok], v[ok]
    phase = np.exp(1j * ((offset[cc] - offset[r]) @ q))
    return np.asarray(sp.coo_matrix((v * phase, (col[r], col[cc])), shape=(n, n)).toarray())


def _entries(A: sp.spmatrix) -> tuple[IntArray, IntArray, FloatArray]:
    coo = sp.coo_matrix(A)
    return coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data.astype(np.float64)


def dispersion(c: Cell, q: ArrayLike, *, x: ArrayLike | None = None, n_bands: int | None = None,
               mass: MassKind = "lumped", member_mass: ArrayLike | None = None,
               labels: Sequence[tuple[int, str]] = (), zero_rtol: float = ZERO_RTOL) -> Dispersion:
    """The bands ω(q) of the cell at the wave vectors ``q`` (n_q, dim) [rad/m]: K(q) u = ω² M(q) u, Hermitian,
    solved densely at each q (``n_bands`` lowest; default all). Frequencies at or below ``zero_rtol`` of the
    largest are set to 0 (the round-off of the zero branches at Γ)."""
    s = c.structure
    Q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    if Q.shape[1] != s.dim or not np.all(np.isfinite(Q)):
        raise ValidationError("dispersion.q", f"expected finite wave vectors of {s.dim} components, got {Q.shape}")
    X = s.nodes if x is None else np.asarray(x, dtype=np.float64)
    K = Assembler(s).tangent_stiffness(X)
    M = mass_matrix(s, member_mass, mass)
    col, offset, n = _reduction(c)
    if n == 0:
        raise ValidationError("Structure.fixed", "every DOF of the cell is held: there is nothing to vibrate")
    Ke = _entries(K)
    M0 = _reduced(_entries(M), col, offset, n, np.zeros(s.dim))
    m0 = np.real(np.diag(M0))
    if np.any(m0 <= 0):
        raise ValidationError("Structure.node_mass", "a node of the cell (with its images) has free DOFs but no mass")
    k = n if n_bands is None else min(int(n_bands), n)
    bands = np.empty((Q.shape[0], k))
    lumped = mass == "lumped"
    r = 1 / np.sqrt(m0)
    for i, qi in enumerate(Q):
        Kq = _reduced(Ke, col, offset, n, qi)
        if lumped:  # M(q) = M(0), diagonal: the masses of a node and its images
            w2 = sla.eigh(r[:, None] * Kq * r[None, :], eigvals_only=True, subset_by_index=[0, k - 1])
        else:
            w2 = sla.eigh(Kq, _reduced(_entries(M), col, offset, n, qi), eigvals_only=True,
                          subset_by_index=[0, k - 1])
        bands[i] = np.sign(w2) * np.sqrt(np.abs(w2)) / (2 * np.pi)
    scale = float(np.abs(bands).max(initial=0.0))
    bands[np.abs(bands) <= zero_rtol * scale] = 0.0  # round-off of the zero branches at Γ
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    return Dispersion(Q, dist, bands, tuple(labels))


def long_wave_speeds(c: Cell, direction: ArrayLike, *, x: ArrayLike | None = None, mass: MassKind = "lumped",
                     member_mass: ArrayLike | None = None) -> FloatArray:
    """Long-wave phase speeds [m/s] of the branches that vanish at Γ, along ``direction``: ω/|q| at |q| = h and
    2h, h = 10⁻² of the shortest reciprocal vector, extrapolated to q → 0 (Richardson: the speed's error is even in
    q, so (4 c(h) − c(2h))/3 is exact to O(h⁴)). A branch whose ω² at 2h lies below the round-off of the cell's
    largest eigenvalue, 100 ε λ_max (a mechanism's flat zero branch), gives 0. So a soft branch that only the
    prestress holds, many orders below the bars' bands, keeps its speed: the strip's, about 10⁻⁶ of its top band."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    h = 1e-2 * float(np.linalg.norm(c.reciprocal, axis=1).min())
    at_g = dispersion(c, np.zeros((1, d.size)), x=x, mass=mass, member_mass=member_mass).frequency_hz[0]
    zero = np.flatnonzero(at_g == 0)
    probe = dispersion(c, np.array([h * d, 2 * h * d]), x=x, mass=mass, member_mass=member_mass,
                       zero_rtol=0.0).frequency_hz[:, zero] * (2 * np.pi)
    resolved = probe[1] ** 2 > 100 * np.finfo(float).eps * (2 * np.pi * float(np.abs(at_g).max(initial=0.0))) ** 2
    speeds = (4 * probe[0] / h - probe[1] / (2 * h)) / 3
    return np.asarray(np.where(resolved, speeds, 0.0), dtype=np.float64)
