"""3D beams of expanded-octahedron cells (docs/physics.md §6, reconstructed topology; weaker evidence).

A cell is a 20 mm cube holding 6 bars of 20 mm parallel to the axes in pairs 10 mm apart and 12 nodes on the cube
faces, joined by the 24 cables of length a√6 (a = 5 mm). Cells sit on a simple cubic lattice of period 20 mm;
cells with i + j + k odd are rotated by 90° about x, so that the two node pairs on a shared face form a "+".
Interfaces: ``"cross"`` — the two face cables cross at the face centre through a light junction node (its mass
``junction_mass``), i.e. four 5 mm cables from the junction to the four face nodes; ``"diamond"`` — each face node
joined to both face nodes of the other cell. Each cell carries its own self-stress (the cell's one state of
self-stress, scaled to the cable prestrain); interface cables start unstressed, so the prestressed beam is in
exact equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from ..selfstress import analyze_equilibrium
from ..structure import MemberKind, Structure
from .lattice import column_sets

__all__ = ["Beam3D", "beam3d", "cell_geometry"]


@dataclass(frozen=True)
class Beam3D:
    structure: Structure
    shape: tuple[int, int, int]
    spacing: float
    node_cell: NDArray[np.int64]  # −1 for junction nodes
    member_cell: NDArray[np.int64]  # −1 for interface members
    node_col: NDArray[np.int64]  # cell index i along x (junctions: the lower one)
    member_col: NDArray[np.int64]

    def layer_nodes(self, i: int) -> NDArray[np.int64]:
        return np.flatnonzero((self.node_col == i) & (self.node_cell >= 0))


def cell_geometry(side: float = 20e-3) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Nodes (12, 3), bars (6, 2) and cables (24, 2) of one cell centred at the origin."""
    h, q = side / 2, side / 4
    nodes: list[NDArray[np.float64]] = []
    bars: list[tuple[int, int]] = []
    for axis in range(3):
        for s in (+1, -1):  # the two parallel bars of this axis, offset ±q along the next-next axis
            off = np.zeros(3)
            off[(axis + 2) % 3] = s * q
            a, b = off.copy(), off.copy()
            a[axis], b[axis] = -h, +h
            bars.append((len(nodes), len(nodes) + 1))
            nodes += [a, b]
    X = np.array(nodes)
    d = np.linalg.norm(X[:, None] - X[None], axis=2)
    target = q * math.sqrt(6)
    i, j = np.nonzero(np.triu(np.isclose(d, target, rtol=1e-9)))
    return X, np.array(bars), np.column_stack([i, j])


def _cell_self_stress(Xc: NDArray[np.float64], C: NDArray[np.int64]) -> NDArray[np.float64]:
    """The one state of self-stress of a free cell (:func:`tensfem.selfstress.analyze_equilibrium`), unit norm,
    cables in tension."""
    kinds = [MemberKind.BAR if i < 6 else MemberKind.CABLE for i in range(C.shape[0])]
    S = analyze_equilibrium(Structure(Xc, C, kinds, axial_stiffness=1.0)).self_stress
    if S.shape[1] != 1:
        raise ValidationError("beam3d", f"cell has {S.shape[1]} states of self-stress, expected 1")  # pragma: no cover
    return np.asarray(S[:, 0] * np.sign(S[6, 0]))


@dataclass
class _Parts:
    """Nodes and members as they are appended (lists), with their cells and reference self-stress."""

    nodes: list[NDArray[np.float64]]
    members: list[tuple[int, int]]
    kinds: list[MemberKind]
    member_cell: list[int]
    node_cell: list[int]
    t_ref: list[float]


def _cells(shape: tuple[int, int, int], side: float) -> tuple[_Parts, dict[tuple[int, int, int], int]]:
    Xc, bars_c, cables_c = cell_geometry(side)
    if cables_c.shape[0] != 24:
        raise ValidationError("beam3d", f"cell has {cables_c.shape[0]} cables, expected 24")  # pragma: no cover
    C = np.vstack([bars_c, cables_c])
    s_vec = _cell_self_stress(Xc, C)
    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)  # 90° about x
    parts = _Parts([], [], [], [], [], [])
    cell_index: dict[tuple[int, int, int], int] = {}
    for i in range(shape[0]):
        for j in range(shape[1]):
            for k in range(shape[2]):
                c = len(cell_index)
                cell_index[i, j, k] = c
                R = rot if (i + j + k) % 2 else np.eye(3)
                base = len(parts.nodes)
                parts.nodes += list(Xc @ R.T + np.array([i, j, k]) * side)
                parts.node_cell += [c] * 12
                parts.members += [(base + a, base + b) for a, b in C]
                parts.kinds += [MemberKind.BAR] * 6 + [MemberKind.CABLE] * 24
                parts.member_cell += [c] * 30
                parts.t_ref += list(s_vec)
    return parts, cell_index


def _interfaces(parts: _Parts, cell_index: dict[tuple[int, int, int], int], side: float, interface: str
                ) -> NDArray[np.float64]:
    """Append the interface cables between neighbouring cells (and the junction nodes of "cross")."""
    X = np.array(parts.nodes)
    for (i, j, k), c in cell_index.items():
        for axis, (di, dj, dk) in enumerate(((1, 0, 0), (0, 1, 0), (0, 0, 1))):
            nb = cell_index.get((i + di, j + dj, k + dk))
            if nb is None:
                continue
            centre = (np.array([i, j, k]) + 0.5 * np.array([di, dj, dk])) * side
            own = [n for n in range(12 * c, 12 * c + 12) if abs(X[n, axis] - centre[axis]) < 1e-9 * side]
            oth = [n for n in range(12 * nb, 12 * nb + 12) if abs(X[n, axis] - centre[axis]) < 1e-9 * side]
            if len(own) != 2 or len(oth) != 2:
                raise ValidationError("beam3d", "face without two nodes per cell")  # pragma: no cover
            if interface == "cross":
                junction = len(X)
                X = np.vstack([X, centre])
                parts.node_cell.append(-1)
                pairs = [(junction, n) for n in own + oth]
            else:
                pairs = [(a, b) for a in own for b in oth]
            parts.members += pairs
            parts.kinds += [MemberKind.CABLE] * len(pairs)
            parts.member_cell += [-1] * len(pairs)
            parts.t_ref += [0.0] * len(pairs)
    return X


def _columns(X: NDArray[np.float64], M: NDArray[np.int64], node_cell: NDArray[np.int64],
             member_cell: NDArray[np.int64], cell_index: dict[tuple[int, int, int], int], side: float
             ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The layer (cell index i along x) of every node and member: a cell's own nodes and members are in its
    layer, whatever face they sit on (the −x face of layer i shares its x with the +x face of layer i − 1, so a
    position alone cannot say; issue 35); a junction node or an interface cable by position, the lower layer of
    the two it joins."""
    cell_i = np.zeros(max(cell_index.values()) + 1, dtype=np.int64)
    for (i, _, _), c in cell_index.items():
        cell_i[c] = i
    by_x = np.floor(X[:, 0] / side + 0.5 - 1e-9).astype(np.int64)
    mid = np.floor(0.5 * (X[M[:, 0], 0] + X[M[:, 1], 0]) / side + 0.5 - 1e-9).astype(np.int64)
    ncol = np.where(node_cell >= 0, cell_i[np.maximum(node_cell, 0)], by_x)
    mcol = np.where(member_cell >= 0, cell_i[np.maximum(member_cell, 0)], mid)
    return ncol, mcol


def beam3d(nx: int, ny: int, nz: int, interface: Literal["cross", "diamond"] = "cross", side: float = 20e-3,
           bar_diameter: float = 1.75e-3, cable_diameter: float = 0.25e-3, bar_E: float = 120e9,
           bar_rho: float = 4420.0, cable_E: float = 0.5e9, lump_mass: float = 4 / 3 * math.pi * 2.5e-3**3 * 11340,
           junction_mass: float = 2e-6, prestrain: float = 1e-5) -> Beam3D:
    """Build an nx × ny × nz beam (x longitudinal), SI units, docs/physics.md §6 defaults.

    Named sets: nodes ``impact`` and ``impact_opposite`` (every node of the cells of the first and the last layer,
    the struck faces x = min and x = max included),
    ``right_base`` and ``left_base`` (every node on the x = max and x = min faces), ``junctions``, ``bottom_line``
    (cell nodes on the y = min face), ``column_<i>``; members ``interfaces``, ``column_<i>``.
    """
    for name, v in (("nx", nx), ("ny", ny), ("nz", nz)):
        if not isinstance(v, (int, np.integer)) or v < 1:
            raise ValidationError(f"beam3d.{name}", f"must be a positive integer, got {v!r}")
    if interface not in ("cross", "diamond"):
        raise ValidationError("beam3d.interface", f"must be 'cross' or 'diamond', got {interface!r}")
    parts, cell_index = _cells((int(nx), int(ny), int(nz)), side)
    X = _interfaces(parts, cell_index, side, interface)
    M = np.array(parts.members)
    Lm = np.linalg.norm(X[M[:, 1]] - X[M[:, 0]], axis=1)
    kind_arr = np.array(parts.kinds, dtype=np.int8)
    A_bar = math.pi * bar_diameter**2 / 4
    A_cab = math.pi * cable_diameter**2 / 4
    EA = np.where(kind_arr == MemberKind.BAR, bar_E * A_bar, cable_E * A_cab)
    t_ref_arr = np.array(parts.t_ref)
    cab = kind_arr == MemberKind.CABLE
    scale = cable_E * A_cab * prestrain / np.abs(t_ref_arr[cab & (t_ref_arr != 0)]).mean()
    rest = EA * Lm / (EA + t_ref_arr * scale)
    node_cell_arr = np.array(parts.node_cell)
    mass = np.where(node_cell_arr >= 0, lump_mass + 0.5 * bar_rho * A_bar * side, junction_mass)
    s = Structure(X, M, kind_arr, axial_stiffness=EA, rest_length=rest, node_mass=mass)
    ncol, mcol = _columns(X, M, node_cell_arr, np.array(parts.member_cell), cell_index, side)
    mcell = np.array(parts.member_cell)
    bm = Beam3D(s, (int(nx), int(ny), int(nz)), float(side), node_cell_arr, mcell, ncol, mcol)
    return replace(bm, structure=s.with_sets(*_beam_sets(bm)))


def _beam_sets(bm: Beam3D) -> tuple[dict[str, NDArray[np.int64]], dict[str, NDArray[np.int64]]]:
    X = bm.structure.nodes
    tol = 1e-9 * bm.spacing
    line = np.flatnonzero((bm.node_cell >= 0) & (np.abs(X[:, 1] - X[:, 1].min()) < tol))
    nodes, members = column_sets(bm.node_col, bm.member_col, bm.shape[0])
    nodes.update(impact=bm.layer_nodes(0), impact_opposite=bm.layer_nodes(bm.shape[0] - 1),
                 right_base=np.flatnonzero(X[:, 0] >= X[:, 0].max() - tol),
                 left_base=np.flatnonzero(X[:, 0] <= X[:, 0].min() + tol),
                 junctions=np.flatnonzero(bm.node_cell < 0), bottom_line=line[np.argsort(X[line, 0])])
    members["interfaces"] = np.flatnonzero(bm.member_cell < 0)
    return nodes, members
