"""Structures from and to mesh files with meshio (VTU, Gmsh ``.msh``, ... — anything meshio reads with line cells).

Read (:func:`read_structure`):

* points → nodes (dim 3, or 2 / 1 when every z / y and z is 0, unless ``dim`` is given); ``line`` cells → members;
* cell data ``kind`` (0 bar, 1 cable; default bar), ``axial_stiffness`` EA [N] or ``youngs_modulus`` [Pa] ×
  ``area`` [m²]; optional ``rest_length`` [m], ``prestrain`` or ``prestress`` [N]; optional ``law`` (index into
  the laws given);
* point data ``node_mass`` [kg] and ``fixed`` (n, 3) of 0/1;
* meshio point sets and cell sets → node and member sets; Gmsh physical groups of ``vertex`` cells → node sets;
  data arrays named ``set:NAME`` (0/1 per point or per line cell, as :func:`write_structure` writes them — VTU has
  no sets, and meshio's own conversion cannot keep overlapping sets) → node or member sets.

Errors name the file and the field; a file without line cells, or with a member field of the wrong length, is
refused before anything is built.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError
from ..laws import MemberLaw
from ..structure import Structure
from .files import atomic_path

if TYPE_CHECKING:
    from meshio import Mesh

AnyArray = NDArray[np.generic]
# named node or member sets: each name to its indices
IndexSets = dict[str, ArrayLike]

__all__ = ["read_structure", "structure_from_arrays", "write_structure"]

SET_PREFIX = "set:"


def _line_blocks(mesh: Mesh, where: str) -> tuple[NDArray[np.int64], list[int]]:
    blocks = [i for i, c in enumerate(mesh.cells) if c.type == "line"]
    if not blocks:
        types = sorted({c.type for c in mesh.cells}) or ["none"]
        raise ValidationError(where, f"has no line cells (cell types: {', '.join(types)}); members are lines")
    return np.vstack([mesh.cells[i].data for i in blocks]).astype(np.int64), blocks


def _cell_field(mesh: Mesh, name: str, blocks: list[int], n: int, where: str) -> AnyArray | None:
    if name not in mesh.cell_data:
        return None
    data = mesh.cell_data[name]
    arr = np.concatenate([np.asarray(data[i]).reshape(len(mesh.cells[i].data), -1)[:, 0] for i in blocks])
    if arr.shape != (n,):
        raise ValidationError(f"{where}: cell data {name!r}", f"expected {n} values (one per line cell)")
    return arr


def _block(per_block: Sequence[NDArray[np.int64] | None], i: int) -> NDArray[np.int64] | None:
    """The cell indices of block i in a meshio cell set (None when the set has none there)."""
    block = per_block[i] if i < len(per_block) else None
    if block is None or not len(block):
        return None
    return np.asarray(block, dtype=np.int64)


def _cell_sets(mesh: Mesh, blocks: list[int]) -> tuple[IndexSets, IndexSets]:
    """meshio cell sets: their line cells become member sets, their vertex cells node sets (Gmsh physical
    groups)."""
    node_sets: IndexSets = {}
    member_sets: IndexSets = {}
    offsets = np.cumsum([0] + [len(mesh.cells[i].data) for i in blocks])
    vertex_blocks = [i for i, c in enumerate(mesh.cells) if c.type == "vertex"]
    for name, per_block in (mesh.cell_sets or {}).items():
        if name.startswith("gmsh:"):
            continue
        lines = [offsets[j] + b for j, i in enumerate(blocks) if (b := _block(per_block, i)) is not None]
        if lines:
            member_sets[name] = np.concatenate(lines)
        verts = [mesh.cells[i].data[b].ravel() for i in vertex_blocks if (b := _block(per_block, i)) is not None]
        if verts:
            node_sets[name] = np.concatenate(verts)
    return node_sets, member_sets


def _sets(mesh: Mesh, blocks: list[int], n_members: int) -> tuple[IndexSets, IndexSets]:
    node_sets: IndexSets = {k: np.asarray(v) for k, v in (mesh.point_sets or {}).items()}
    from_cells, member_sets = _cell_sets(mesh, blocks)
    node_sets.update(from_cells)
    for key, values in mesh.point_data.items():
        if key.startswith(SET_PREFIX):
            node_sets[key[len(SET_PREFIX):]] = np.flatnonzero(np.asarray(values).ravel() != 0)
    for key in mesh.cell_data:
        if key.startswith(SET_PREFIX):
            mask = _cell_field(mesh, key, blocks, n_members, "")
            assert mask is not None
            member_sets[key[len(SET_PREFIX):]] = np.flatnonzero(mask != 0)
    return node_sets, member_sets


def _integers(arr: AnyArray | None, where: str) -> NDArray[np.int64] | None:
    """Integer data (some formats, Gmsh among them, store every field as floats)."""
    if arr is None:
        return None
    if arr.dtype.kind == "f":
        f = arr.astype(np.float64)
        if not np.all(f == np.round(f)):
            raise ValidationError(where, "must hold integers")
    return np.asarray(arr).astype(np.int64)


def _infer_dim(points: NDArray[np.float64], dim: int | None, where: str = "structure file") -> int:
    if dim is not None:
        beyond = points[:, dim:]
        if beyond.size and np.any(beyond != 0):
            i, a = (int(v) for v in np.argwhere(beyond != 0)[0])
            raise ValidationError(f"{where}: dim", f"is {dim}, but point {i} has {'xyz'[dim + a]} = "
                                                   f"{beyond[i, a]:g} (the structure would be flattened)")
        return dim
    if points.shape[1] < 3 or np.all(points[:, 2] == 0):
        return 1 if np.all(points[:, 1:] == 0) else 2
    return 3


def _stiffness(mesh: Mesh, blocks: list[int], n: int, where: str) -> dict[str, object]:
    ea = _cell_field(mesh, "axial_stiffness", blocks, n, where)
    e = _cell_field(mesh, "youngs_modulus", blocks, n, where)
    a = _cell_field(mesh, "area", blocks, n, where)
    if ea is not None:
        if e is not None or a is not None:
            raise ValidationError(f"{where}: cell data", "give axial_stiffness or youngs_modulus and area, not both")
        return {"axial_stiffness": ea}
    if e is None or a is None:
        raise ValidationError(f"{where}: cell data", "needs axial_stiffness [N], or youngs_modulus [Pa] and area "
                                                     "[m²]")
    return {"axial_stiffness": np.asarray(e, float) * np.asarray(a, float)}


def read_structure(path: str | os.PathLike[str], dim: int | None = None,
                   laws: Sequence[MemberLaw] | None = None, allow_duplicate_members: bool = False) -> Structure:
    """Read a structure from a mesh file (see the module docstring for the fields); two line cells between the
    same two points are refused unless ``allow_duplicate_members``."""
    import meshio

    p = Path(path)
    where = str(p)
    if not p.is_file():
        raise ValidationError(where, "no such file")
    chatter = io.StringIO()
    try:  # meshio prints its own complaints and, for some, calls sys.exit: keep both to one clear error
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            mesh = meshio.read(str(p))
    except (Exception, SystemExit) as exc:  # meshio raises many kinds: ReadError, KeyError, ValueError, ...
        said = chatter.getvalue().strip().splitlines()
        reason = said[0] if said else f"{type(exc).__name__}: {exc}"
        raise ValidationError(where, f"meshio cannot read it ({reason})") from None
    members, blocks = _line_blocks(mesh, where)
    n = members.shape[0]
    points = np.asarray(mesh.points, dtype=np.float64)
    d = _infer_dim(points, dim, where)
    fields = _stiffness(mesh, blocks, n, where)
    for name in ("rest_length", "prestrain", "prestress"):
        v = _cell_field(mesh, name, blocks, n, where)
        if v is not None:
            fields[name] = v
    kind = _integers(_cell_field(mesh, "kind", blocks, n, where), f"{where}: cell data 'kind'")
    law = _integers(_cell_field(mesh, "law", blocks, n, where), f"{where}: cell data 'law'")
    mass = mesh.point_data.get("node_mass")
    if mass is not None and np.ndim(mass) == 2 and np.shape(mass)[1] == 1:  # NumberOfComponents="1": a column
        mass = np.asarray(mass).ravel()
    fixed = mesh.point_data.get("fixed")
    node_sets, member_sets = _sets(mesh, blocks, n)
    clusters = _clusters(_integers(_cell_field(mesh, "cluster", blocks, n, where), f"{where}: cell data 'cluster'"),
                         _integers(_cell_field(mesh, "cluster_place", blocks, n, where),
                                   f"{where}: cell data 'cluster_place'"), where)
    mu = _cell_field(mesh, "cluster_friction", blocks, n, where)
    if mu is not None and clusters:  # each cluster's μ: that of its first segment
        fields["cluster_friction"] = [float(np.asarray(mu)[c[0]]) for c in clusters]
    return structure_from_arrays(
        points[:, :d], members, kind if kind is not None else "bar", node_mass=0.0 if mass is None else mass,
        fixed=None if fixed is None else np.asarray(fixed).reshape(len(points), -1)[:, :d] != 0, laws=laws,
        law=law, node_sets=node_sets, member_sets=member_sets, clusters=clusters,
        where=where, allow_duplicate_members=allow_duplicate_members, **fields)


def _clusters(cluster: NDArray[np.int64] | None, place: NDArray[np.int64] | None, where: str
              ) -> list[NDArray[np.int64]] | None:
    """The clusters of a file's cell data 'cluster' (−1: none) and 'cluster_place' (the place along its path)."""
    if cluster is None:
        return None
    c = np.asarray(cluster, dtype=np.int64)
    order = np.arange(c.size) if place is None else np.asarray(place, dtype=np.int64)
    return [np.flatnonzero(c == k)[np.argsort(order[c == k], kind="stable")] for k in np.unique(c[c >= 0])]


def structure_from_arrays(nodes: ArrayLike, members: ArrayLike, kind: object, *, where: str,
                          laws: Sequence[MemberLaw] | None = None, law: ArrayLike | None = None,
                          allow_duplicate_members: bool = False, **fields: object) -> Structure:
    """A Structure from file or scene arrays, with errors that name ``where``."""
    try:
        if law is not None and laws is None and np.max(np.asarray(law)) > 1:
            raise ValidationError("law", "law indices above 1 need the laws they refer to")
        return Structure(nodes, members, kind, laws=laws, law=law,  # type: ignore[arg-type]
                         allow_duplicate_members=allow_duplicate_members, **fields)  # type: ignore[arg-type]
    except ValidationError as exc:
        raise ValidationError(f"{where}: {exc.field}", exc.problem, exc.index) from None


def write_structure(structure: Structure, path: str | os.PathLike[str]) -> Path:
    """Write a structure as a mesh file (format from the suffix; VTU keeps every field and set), atomically."""
    import meshio

    s = structure
    pts = np.zeros((s.n_nodes, 3))
    pts[:, :s.dim] = s.nodes
    fixed = np.zeros((s.n_nodes, 3), dtype=np.int32)
    fixed[:, :s.dim] = s.fixed
    point_data: dict[str, AnyArray] = {"node_mass": s.node_mass, "fixed": fixed}
    cell_data: dict[str, list[AnyArray]] = {"kind": [s.kind.astype(np.int32)], "axial_stiffness": [s.axial_stiffness],
                                 "rest_length": [s.rest_length], "law": [s.law.astype(np.int32)]}
    for name, idx in s.node_sets.items():
        mask = np.zeros(s.n_nodes, dtype=np.int32)
        mask[idx] = 1
        point_data[SET_PREFIX + name] = mask
    if s.cluster_map is not None:  # the clusters: each segment's cluster (−1: none) and place along its path
        place = np.full(s.n_members, -1, dtype=np.int32)
        place[s.cluster_map.members] = np.arange(s.cluster_map.members.size) - s.cluster_map.first[
            s.cluster_map.owner]
        cell_data["cluster"] = [s.cluster_map.index.astype(np.int32)]
        cell_data["cluster_place"] = [place]
        if np.any(s.cluster_friction > 0):  # each segment with its cluster's friction coefficient μ
            mu = np.zeros(s.n_members)
            mu[s.cluster_map.members] = s.cluster_friction[s.cluster_map.owner]
            cell_data["cluster_friction"] = [mu]
    for name, idx in s.member_sets.items():
        mask = np.zeros(s.n_members, dtype=np.int32)
        mask[idx] = 1
        cell_data[SET_PREFIX + name] = [mask]
    mesh = meshio.Mesh(pts, [("line", s.members)], point_data=point_data, cell_data=cell_data)
    final = Path(path)
    suffix = "".join(final.suffixes[-2:]) if final.name.endswith(".gz") else final.suffix
    formats = meshio.extension_to_filetypes.get(suffix.lower())
    if not formats:
        raise ValidationError(str(final), f"unknown mesh format {suffix!r}; use .vtu, .msh, ... "
                                          "(meshio.extension_to_filetypes)")
    fmt = "gmsh" if "gmsh" in formats else formats[0]  # .msh: Gmsh before ANSYS
    with atomic_path(final) as tmp:
        meshio.write(str(tmp), mesh, file_format=fmt)
    return final
