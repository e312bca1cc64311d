"""Supports, loads, prescribed motions and impacts by set name or node indices: one meaning for scenes and Python.

A node reference is a set name of the structure (``"base"``), one node index, or a sequence of indices. Scenes
(``[[support]]``, ``[[load]]``, ``[[prescribed]]``, ``[impact]``) and the Python API
(``StaticProblem(structure, supports=["base"], loads={"apex": [0, 0, -1.0]})``,
``simulate(model, x0, None, t_end, impacts={"impact": [5.0, 0.0]})``) both go through these functions, so that
a set name means the same nodes, and a vector the same force, displacement or velocity per node, in both.

Every error is a :class:`~tensfem.errors.ValidationError` naming the field it was given (``field``): the scene
reader passes its table and key, Python callers get the argument's name.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ValidationError
from .structure import Structure

__all__ = ["AXES", "NodeRef", "axes_of", "gravity_force", "node_indices", "node_vectors", "supported", "vector"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
NodeRef = str | int | Sequence[int]
AXES = ("x", "y", "z")


def node_indices(structure: Structure, ref: NodeRef, field: str = "nodes") -> IntArray:
    """The node indices of a set name, one index or a sequence of indices."""
    if isinstance(ref, str):
        try:
            return structure.node_set(ref)
        except ValidationError as exc:
            raise ValidationError(field, exc.problem) from None
    idx = np.atleast_1d(np.asarray(ref))
    if idx.dtype.kind not in "iu" and idx.size:
        raise ValidationError(field, f"expected a set name or node indices, got {ref!r}")
    idx = idx.astype(np.int64)
    bad = idx[(idx < 0) | (idx >= structure.n_nodes)]
    if bad.size:
        raise ValidationError(field, f"node index {int(bad[0])} out of range 0..{structure.n_nodes - 1}")
    return idx


def vector(v: ArrayLike, dim: int, field: str, pad: bool = False) -> FloatArray:
    """A per-node vector of the structure's dimension; ``pad``: a longer vector whose extra components are zero
    (a default 3D direction on a 2D structure) is cut to ``dim``."""
    arr = np.asarray(v, dtype=np.float64).ravel()
    if pad and arr.size > dim:
        if np.any(arr[dim:] != 0):
            raise ValidationError(field, f"has components beyond the structure's {dim} dimensions: {arr.tolist()}")
        arr = arr[:dim]
    if arr.size != dim:
        raise ValidationError(field, f"expected {dim} components (the structure is {dim}D), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(field, f"must be finite, got {arr.tolist()}")
    return arr


def axes_of(names: Iterable[str] | str, dim: int, field: str) -> IntArray:
    """Axis indices of axis names ("x", "y", "z", or a string such as "xz")."""
    out = []
    for a in names:
        if a not in AXES:
            raise ValidationError(field, f"unknown axis {a!r}; use x, y or z")
        i = AXES.index(a)
        if i >= dim:
            raise ValidationError(field, f"axis {a!r} does not exist in a {dim}D structure")
        out.append(i)
    return np.array(out, dtype=np.int64)


def supported(structure: Structure, supports: Iterable[NodeRef] | Mapping[str, Iterable[str] | str],
              field: str = "supports") -> Structure:
    """The structure with the DOFs of ``supports`` fixed (added to those it has).

    ``supports`` : node references, each fixed along every axis (``["base", 0]``), or a mapping from a set name
    to the axes it is fixed along (``{"base": "xyz", "rollers": ["z"]}``).
    """
    s = structure
    fixed = s.fixed.copy()
    if isinstance(supports, (str, int)):  # one set name or one node, not an iterable of its characters
        supports = [supports]
    items = supports.items() if isinstance(supports, Mapping) else ((ref, AXES[:s.dim]) for ref in supports)
    for ref, axes in items:
        idx = node_indices(s, ref, f"{field} {ref!r}")
        fixed[np.ix_(idx, axes_of(axes, s.dim, f"{field} {ref!r} axes"))] = True
    return s.replace(fixed=fixed)


def node_vectors(structure: Structure, values: Mapping[NodeRef, ArrayLike] | Iterable[tuple[NodeRef, ArrayLike]],
                 field: str, pad: bool = False) -> FloatArray:
    """An (n_nodes, dim) array with each reference's vector added on each of its nodes (forces [N] per node,
    displacements [m], velocities [m/s]); a node named twice gets the sum."""
    s = structure
    out = np.zeros((s.n_nodes, s.dim))
    items = values.items() if isinstance(values, Mapping) else values
    for ref, v in items:
        name = f"{field} {ref!r}"
        out[node_indices(s, ref, name)] += vector(v, s.dim, name, pad=pad)
    return out


def gravity_force(structure: Structure, g: ArrayLike) -> FloatArray:
    """The weight m g of each node's lumped mass [N], shape (n_nodes, dim), zero on fixed DOFs."""
    gv = np.asarray(g, dtype=np.float64).ravel()
    if gv.size != structure.dim or not np.all(np.isfinite(gv)):
        raise ValidationError("gravity", f"expected {structure.dim} finite components [m/s²], got {gv.tolist()}")
    return np.where(structure.fixed, 0.0, structure.node_mass[:, None] * gv[None, :])
