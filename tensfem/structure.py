"""Frozen, validated description of a pin-jointed network of bars and cables (docs/physics.md §1).

Arrays follow the struct-of-arrays convention: nodes ``(n_nodes, dim)``, members ``(n_members, 2)`` and one
entry per member in ``kind``, ``axial_stiffness``, ``rest_length`` and ``law``. Named node and member sets (like
meshio's point and cell sets) map a name to an index array; builders fill them and scenes address supports,
loads, impacts and outputs by set name. Units are SI (m, N, kg).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from functools import cached_property
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .clusters import ClusterMap
from .errors import ValidationError
from .laws import Cable, LawSet, MemberLaw, default_laws, law_index_for

__all__ = ["MemberKind", "Structure"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
Sets = Mapping[str, IntArray]


class MemberKind(enum.IntEnum):
    """Kind of a member: a bar carries tension and compression, a cable carries tension only."""

    BAR = 0
    CABLE = 1


def _kind_value(item: object, i: int) -> int:
    if isinstance(item, MemberKind):
        return int(item)
    if isinstance(item, str) and item.strip().lower() in ("bar", "cable"):
        return int(MemberKind.BAR if item.strip().lower() == "bar" else MemberKind.CABLE)
    if isinstance(item, (int, np.integer)) and not isinstance(item, bool) and int(item) in (0, 1):
        return int(item)
    raise ValidationError("Structure.kind", f"unknown member kind {item!r}; use 'bar' or 'cable'", i)


def _parse_kinds(kind: object, n_members: int) -> NDArray[np.int8]:
    field = "Structure.kind"
    if isinstance(kind, (str, MemberKind)):
        kind = [kind] * n_members
    try:
        items = list(kind)  # type: ignore[call-overload]  # (anything a user gave: a TypeError is refused below)
    except TypeError:
        raise ValidationError(field, f"expected a sequence of 'bar'/'cable', got {type(kind).__name__}") from None
    if len(items) != n_members:
        raise ValidationError(field, f"expected {n_members} entries (one per member), got {len(items)}")
    return np.array([_kind_value(item, i) for i, item in enumerate(items)], dtype=np.int8)


def _first_non_number(value: object) -> tuple[object, tuple[int, ...]] | None:
    """The first entry of nested lists that is a string or a boolean (numpy would read "1.5" as 1.5 and True as 1:
    a scene's typo would pass as a number), as (entry, index...); None where there is none or ``value`` is an
    array (whose dtype speaks for itself)."""
    if isinstance(value, (str, bool, np.bool_)):
        return value, ()
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            hit = _first_non_number(v)
            if hit is not None:
                return hit[0], (i, *hit[1])
    return None


def _numbers_only(value: object, field: str, what: str = "numbers") -> None:
    """Refuse strings and booleans among the entries of ``value`` (lists), naming the first."""
    hit = _first_non_number(value)
    if hit is not None:
        entry, at = hit
        raise ValidationError(field, f"must hold {what}, got {entry!r}", None if not at else at[0] if len(at) == 1
                              else at)


def _float_array(value: ArrayLike, field: str, shape: tuple[int, ...]) -> FloatArray:
    _numbers_only(value, field)
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(field, "must be numeric") from None
    if arr.ndim == 0 and len(shape) == 1:
        arr = np.full(shape, float(arr))
    if arr.shape != shape:
        raise ValidationError(field, f"expected shape {shape}, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise ValidationError(field, f"non-finite value {float(arr[tuple(idx)])!r}", tuple(int(i) for i in idx)
                              if arr.ndim > 1 else int(idx[0]))
    return arr


def _require_positive(arr: FloatArray, field: str) -> None:
    bad = np.flatnonzero(~(arr > 0))
    if bad.size:
        raise ValidationError(field, f"must be positive, got {float(arr[bad[0]])!r}", int(bad[0]))


def _parse_nodes(nodes: ArrayLike) -> FloatArray:
    _numbers_only(nodes, "Structure.nodes", "coordinates (numbers)")
    try:
        X = np.array(nodes, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("Structure.nodes", "must be a numeric array of shape (n_nodes, dim)") from None
    if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] not in (1, 2, 3):
        raise ValidationError("Structure.nodes", f"expected shape (n_nodes, dim) with dim 1, 2 or 3, got {X.shape}")
    return _float_array(X, "Structure.nodes", X.shape)


def _parse_members(members: ArrayLike, X: FloatArray, allow_duplicates: bool) -> tuple[IntArray, FloatArray]:
    """Member connectivity (validated) and reference lengths."""
    C = _connectivity(members, X.shape[0])
    lengths, scale = _member_lengths(C, X)
    zero = np.flatnonzero(lengths <= 1e-12 * scale)
    if zero.size:
        i = int(zero[0])
        raise ValidationError("Structure.members", f"ends (nodes {C[i, 0]} and {C[i, 1]}) coincide: zero length", i)
    if not allow_duplicates:
        _reject_duplicates(C)
    return C, lengths


def _connectivity(members: ArrayLike, n_nodes: int) -> IntArray:
    """Member connectivity: an integer (n_members, 2) array of distinct nodes within 0..n_nodes-1."""
    _numbers_only(members, "Structure.members", "node indices (whole numbers)")
    try:
        C_raw = np.array(members)
    except (TypeError, ValueError):
        raise ValidationError("Structure.members", "must be an integer array of shape (n_members, 2)") from None
    if C_raw.size == 0:
        C_raw = C_raw.reshape(0, 2)
    if C_raw.ndim != 2 or C_raw.shape[1] != 2:
        raise ValidationError("Structure.members", f"expected shape (n_members, 2), got {C_raw.shape}")
    integral = C_raw.dtype.kind in "iu" or (C_raw.dtype.kind == "f" and bool(np.all(np.isfinite(C_raw)))
                                            and bool(np.all(C_raw == np.round(C_raw))))
    if not integral:
        raise ValidationError("Structure.members", f"node indices must be integers, got dtype {C_raw.dtype}")
    C = C_raw.astype(np.int64)
    bad = np.argwhere((C < 0) | (C >= n_nodes))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise ValidationError("Structure.members", f"refers to node {C[i, j]}, but node indices run 0..{n_nodes - 1}",
                              i)
    same = np.flatnonzero(C[:, 0] == C[:, 1])
    if same.size:
        raise ValidationError("Structure.members", f"both ends are node {C[same[0], 0]}", int(same[0]))
    return C


def _member_lengths(C: IntArray, X: FloatArray) -> tuple[FloatArray, float]:
    """Reference lengths and the structure's size, refused when they overflow float64."""
    n_nodes = X.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):  # coordinates near the float64 limit: said below
        lengths = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
        scale = max(float(np.ptp(X, axis=0).max()) if n_nodes > 1 else 0.0, 1e-300)
    huge = np.flatnonzero(~np.isfinite(lengths))
    if huge.size or not math.isfinite(scale):
        i = int(huge[0]) if huge.size else 0
        raise ValidationError("Structure.members", f"the length between nodes {C[i, 0]} and {C[i, 1]} overflows "
                                                   f"float64 (coordinates up to {float(np.abs(X).max()):.3g}): "
                                                   "express the structure in other units", i)
    return lengths, scale


def _reject_duplicates(C: IntArray) -> None:
    if C.shape[0] < 2:
        return
    key = np.sort(C, axis=1)
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        pair = key[first[np.argmax(counts > 1)]]
        dup = np.flatnonzero((key == pair).all(axis=1))
        raise ValidationError("Structure.members", f"duplicates member {int(dup[0])} (nodes {pair[0]}-{pair[1]}); "
                              "pass allow_duplicate_members=True if this is intended", int(dup[1]))


def _stiffness_and_rest(lengths: FloatArray, axial_stiffness: ArrayLike | None, stiffness: ArrayLike | None,
                        rest_length: ArrayLike | None, prestrain: ArrayLike | None, prestress: ArrayLike | None
                        ) -> tuple[FloatArray, FloatArray]:
    """EA [N] and l̄ [m] from one stiffness measure and at most one of rest length, prestrain, prestress."""
    n = lengths.size
    given = [name for name, v in (("rest_length", rest_length), ("prestrain", prestrain),
                                  ("prestress", prestress)) if v is not None]
    if len(given) > 1:
        raise ValidationError("Structure." + given[1], f"give only one of rest_length, prestrain, prestress "
                                                       f"(got {given})")
    if (axial_stiffness is None) == (stiffness is None):
        raise ValidationError("Structure.axial_stiffness", "give exactly one of axial_stiffness (EA) or stiffness (k)")
    if prestress is not None and axial_stiffness is None:
        raise ValidationError("Structure.prestress", "needs axial_stiffness (EA), not stiffness (k)")
    EA = None
    if axial_stiffness is not None:
        EA = _float_array(axial_stiffness, "Structure.axial_stiffness", (n,))
        _require_positive(EA, "Structure.axial_stiffness")
    L0 = _rest_lengths(lengths, EA, rest_length, prestrain, prestress)
    _require_positive(L0, "Structure.rest_length")
    if stiffness is not None:
        k = _float_array(stiffness, "Structure.stiffness", (n,))
        _require_positive(k, "Structure.stiffness")
        EA = k * L0
    assert EA is not None
    return EA, L0


def _rest_lengths(lengths: FloatArray, EA: FloatArray | None, rest_length: ArrayLike | None,
                  prestrain: ArrayLike | None, prestress: ArrayLike | None) -> FloatArray:
    """l̄ from the one of rest length, prestrain or prestress given (the reference length when none is)."""
    n = lengths.size
    if rest_length is not None:
        return _float_array(rest_length, "Structure.rest_length", (n,))
    if prestrain is not None:
        p = _float_array(prestrain, "Structure.prestrain", (n,))
        badp = np.flatnonzero(p <= -1)
        if badp.size:
            raise ValidationError("Structure.prestrain", f"must exceed -1, got {float(p[badp[0]])!r}", int(badp[0]))
        return lengths / (1.0 + p)
    if prestress is not None:
        assert EA is not None
        t = _float_array(prestress, "Structure.prestress", (n,))
        badt = np.flatnonzero(EA + t <= 0)
        if badt.size:
            raise ValidationError("Structure.prestress", f"compression {float(t[badt[0]])!r} N reaches EA",
                                  int(badt[0]))
        return EA * lengths / (EA + t)
    return lengths.copy()


def _parse_mass_and_fixed(node_mass: ArrayLike, fixed: ArrayLike | None, shape: tuple[int, int]
                          ) -> tuple[FloatArray, BoolArray]:
    m = _float_array(node_mass, "Structure.node_mass", (shape[0],))
    neg = np.flatnonzero(m < 0)
    if neg.size:
        raise ValidationError("Structure.node_mass", f"must not be negative, got {float(m[neg[0]])!r}", int(neg[0]))
    if fixed is None:
        return m, np.zeros(shape, dtype=bool)
    F = np.array(fixed)
    if F.shape != shape:
        raise ValidationError("Structure.fixed", f"expected shape {shape}, got {F.shape}")
    if F.dtype != np.bool_:
        if not np.isin(F, (0, 1)).all():
            raise ValidationError("Structure.fixed", "must be boolean (True where a DOF is held)")
        F = F.astype(bool)
    return m, F


def _parse_sets(sets: Mapping[str, ArrayLike] | None, n: int, what: str) -> Sets:
    """Validated name → sorted unique index array (read-only)."""
    field = f"Structure.{what}_sets"
    out: dict[str, IntArray] = {}
    for name, idx in (sets or {}).items():
        if not isinstance(name, str) or not name.strip():
            raise ValidationError(field, f"set names must be non-empty strings, got {name!r}")
        arr = np.asarray(idx)
        if arr.dtype == np.bool_:
            if arr.shape != (n,):
                raise ValidationError(f"{field}[{name!r}]", f"a boolean mask needs {n} entries, got {arr.shape}")
            arr = np.flatnonzero(arr)
        arr = np.asarray(arr).ravel()
        if arr.size and arr.dtype.kind not in "iu":
            raise ValidationError(f"{field}[{name!r}]", f"indices must be integers, got dtype {arr.dtype}")
        arr = np.unique(arr.astype(np.int64))
        if arr.size and (arr[0] < 0 or arr[-1] >= n):
            bad = int(arr[0] if arr[0] < 0 else arr[-1])
            raise ValidationError(f"{field}[{name!r}]", f"index {bad} out of range 0..{n - 1}")
        arr.setflags(write=False)
        out[name] = arr
    return MappingProxyType(out)


def _parse_clusters(clusters: Sequence[ArrayLike] | None, C: IntArray, kinds: NDArray[np.int8], EA: FloatArray,
                    law: IntArray) -> tuple[IntArray, ...]:
    """Validated clusters: chains of at least two distinct cable members, consecutive ones sharing a node, of one
    EA and one law, no member in two clusters (docs/physics.md §15)."""
    out: list[IntArray] = []
    seen = np.zeros(C.shape[0], dtype=bool)
    for i, raw in enumerate(clusters or ()):
        field = f"Structure.clusters[{i}]"
        idx = np.asarray(raw)
        if idx.ndim != 1 or idx.size < 2 or (idx.size and idx.dtype.kind not in "iu"):
            raise ValidationError(field, "must list at least two member indices (integers), in path order")
        idx = idx.astype(np.int64)
        if idx.min() < 0 or idx.max() >= C.shape[0]:
            raise ValidationError(field, f"member index out of range 0..{C.shape[0] - 1}")
        if seen[idx].any() or np.unique(idx).size != idx.size:
            raise ValidationError(field, f"member {int(idx[seen[idx]][0]) if seen[idx].any() else int(idx[0])} is "
                                         "in two clusters (or twice in one)")
        seen[idx] = True
        _check_cluster(field, idx, C, kinds, EA, law)
        idx.setflags(write=False)
        out.append(idx)
    return tuple(out)


def _parse_friction(friction: ArrayLike | None, clusters: tuple[IntArray, ...],
                    laws: tuple[MemberLaw, ...], law: IntArray) -> FloatArray:
    """The friction coefficient μ ≥ 0 of each cluster's pulleys (docs/physics.md §15); μ > 0 needs the cable law,
    whose rest length the capstan's return mapping solves for."""
    n = len(clusters)
    try:
        mu = np.zeros(n) if friction is None else np.array(friction, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        mu = np.full(n + 1, np.nan)  # refused below
    if mu.size == 1 and n != 1:
        mu = np.full(n, float(mu[0]))
    if mu.shape != (n,) or not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ValidationError("Structure.cluster_friction", f"must be {n} finite numbers ≥ 0 (one per cluster)")
    for i, idx in enumerate(clusters):
        field, own = f"Structure.cluster_friction[{i}]", laws[law[idx[0]]]
        if mu[i] == 0:
            continue
        if type(own) is not Cable:
            raise ValidationError(field, f"friction at the pulleys needs the cable law (the cluster follows "
                                         f"{own.type_name})")
    mu.setflags(write=False)
    return mu


def _check_cluster(field: str, idx: IntArray, C: IntArray, kinds: NDArray[np.int8], EA: FloatArray,
                   law: IntArray) -> None:
    bars = idx[kinds[idx] != MemberKind.CABLE]
    if bars.size:
        raise ValidationError(field, f"member {int(bars[0])} is a bar: a cluster runs through cables only")
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        if not set(C[a].tolist()) & set(C[b].tolist()):
            raise ValidationError(field, f"members {int(a)} and {int(b)} follow each other but share no node")
    if not np.allclose(EA[idx], EA[idx[0]], rtol=1e-12, atol=0.0):
        raise ValidationError(field, "its segments have different axial_stiffness: a cluster is one cable, one EA")
    if np.any(law[idx] != law[idx[0]]):
        raise ValidationError(field, "its segments follow different laws: a cluster is one cable, one law")


@dataclasses.dataclass(frozen=True, eq=False)
class Structure:
    """A pin-jointed network in 1, 2 or 3 dimensions.

    Parameters
    ----------
    nodes : array_like, shape (n_nodes, dim)
        Reference node coordinates [m], dim in {1, 2, 3}.
    members : array_like of int, shape (n_members, 2)
        Node indices of the two ends of each member.
    kind : sequence of {"bar", "cable"} or MemberKind, or one value for all
        Member kinds.
    axial_stiffness : array_like, shape (n_members,) or scalar, optional
        EA [N]. Give this or ``stiffness``.
    stiffness : array_like, shape (n_members,) or scalar, optional
        Spring constant k = EA / rest_length [N/m]; converted to EA with the rest length.
    rest_length : array_like, shape (n_members,), optional
        Rest lengths l̄ [m]. At most one of ``rest_length``, ``prestrain``, ``prestress``; if none is given the
        rest length equals the reference length (zero prestress).
    prestrain : array_like, optional
        (l − l̄)/l̄ in the reference configuration, so l̄ = l / (1 + prestrain).
    prestress : array_like, optional
        Axial force t = EA (l − l̄)/l̄ [N] in the reference configuration, so l̄ = EA l / (EA + t).
    node_mass : array_like, shape (n_nodes,) or scalar
        Lumped node masses [kg]; zero is allowed (statics, massless junctions) but not negative.
    fixed : array_like of bool, shape (n_nodes, dim), optional
        True where a degree of freedom is held by a support.
    laws : sequence of MemberLaw, optional
        The member laws (:mod:`tensfem.laws`); default: a linear bar (kind 0) and a unilateral cable (kind 1).
    law : array_like of int, shape (n_members,), optional
        Index into ``laws`` of each member; default: the member kind (or 0 when one law is given).
    node_sets, member_sets : mapping of name → indices (or boolean masks), optional
        Named groups of nodes and members (``"top"``, ``"impact_cell"``, ``"cables"``, ...).
    allow_duplicate_members : bool
        Members joining the same pair of nodes are rejected unless this is True (the 2D lattice doubles the
        overlapping cable segments on purpose, docs/physics.md §5).
    clusters : sequence of member index arrays, optional
        Clustered cables (docs/physics.md §15): each a chain of cable members in path order, consecutive ones
        sharing a node (a frictionless pulley), of one EA and one law; the cluster's rest length is the sum of its
        segments'. :meth:`with_cluster` builds one along a path of nodes.
    cluster_friction : array_like, optional
        The friction coefficient μ ≥ 0 of each cluster's pulleys (capstan friction, docs/physics.md §15); default 0.
    """

    nodes: FloatArray
    members: IntArray
    kind: NDArray[np.int8]
    axial_stiffness: FloatArray
    rest_length: FloatArray
    node_mass: FloatArray
    fixed: BoolArray
    laws: tuple[MemberLaw, ...]
    law: IntArray
    node_sets: Sets
    member_sets: Sets
    clusters: tuple[IntArray, ...]
    cluster_friction: FloatArray

    def __init__(
        self,
        nodes: ArrayLike,
        members: ArrayLike,
        kind: Sequence[str | MemberKind] | str | MemberKind | ArrayLike,
        axial_stiffness: ArrayLike | None = None,
        rest_length: ArrayLike | None = None,
        node_mass: ArrayLike = 0.0,
        fixed: ArrayLike | None = None,
        *,
        stiffness: ArrayLike | None = None,
        prestrain: ArrayLike | None = None,
        prestress: ArrayLike | None = None,
        laws: Sequence[MemberLaw] | None = None,
        law: ArrayLike | None = None,
        node_sets: Mapping[str, ArrayLike] | None = None,
        member_sets: Mapping[str, ArrayLike] | None = None,
        allow_duplicate_members: bool = False,
        clusters: Sequence[ArrayLike] | None = None,
        cluster_friction: ArrayLike | None = None,
    ) -> None:
        X = _parse_nodes(nodes)
        C, lengths = _parse_members(members, X, allow_duplicate_members)
        kinds = _parse_kinds(kind, C.shape[0])
        EA, L0 = _stiffness_and_rest(lengths, axial_stiffness, stiffness, rest_length, prestrain, prestress)
        m, F = _parse_mass_and_fixed(node_mass, fixed, X.shape)
        law_tuple = tuple(laws) if laws is not None else default_laws()
        if not law_tuple or not all(isinstance(v, MemberLaw) for v in law_tuple):
            raise ValidationError("Structure.laws", "must be a non-empty sequence of tensfem.laws.MemberLaw")
        idx = law_index_for(law_tuple, law, kinds)
        for name, value in (("nodes", X), ("members", C), ("kind", kinds), ("axial_stiffness", EA),
                            ("rest_length", L0), ("node_mass", m), ("fixed", F), ("law", idx)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "laws", law_tuple)
        object.__setattr__(self, "node_sets", _parse_sets(node_sets, X.shape[0], "node"))
        object.__setattr__(self, "member_sets", _parse_sets(member_sets, C.shape[0], "member"))
        object.__setattr__(self, "clusters", _parse_clusters(clusters, C, kinds, EA, idx))
        object.__setattr__(self, "cluster_friction", _parse_friction(cluster_friction, self.clusters, law_tuple,
                                                                     idx))

    # ------------------------------------------------------------------ derived quantities
    @property
    def dim(self) -> int:
        """Spatial dimension (1, 2 or 3)."""
        return int(self.nodes.shape[1])

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_members(self) -> int:
        return int(self.members.shape[0])

    @property
    def n_dofs(self) -> int:
        return self.n_nodes * self.dim

    @property
    def stiffness(self) -> FloatArray:
        """Spring constants k = EA / l̄ [N/m], shape (n_members,)."""
        return self.axial_stiffness / self.rest_length

    @property
    def is_cable(self) -> BoolArray:
        return self.kind == MemberKind.CABLE

    @property
    def is_bar(self) -> BoolArray:
        return self.kind == MemberKind.BAR

    @cached_property
    def law_set(self) -> LawSet:
        """The members grouped by law, for evaluating forces (built once)."""
        return LawSet(self.laws, self.law)

    @cached_property
    def cluster_map(self) -> ClusterMap | None:
        """The clusters as flat arrays (:class:`~tensfem.clusters.ClusterMap`), None without any."""
        return (ClusterMap.of(self.clusters, self.n_members, self.members, self.cluster_friction) if self.clusters
                else None)

    def lengths(self, x: ArrayLike | None = None) -> FloatArray:
        """Member lengths [m] at positions ``x`` (reference nodes when omitted)."""
        X = self.nodes if x is None else np.asarray(x, dtype=np.float64)
        return np.linalg.norm(X[self.members[:, 1]] - X[self.members[:, 0]], axis=1)

    def node_set(self, name: str) -> IntArray:
        """The nodes of set ``name`` (a clear error naming the known sets otherwise)."""
        return _lookup(self.node_sets, name, "node")

    def member_set(self, name: str) -> IntArray:
        """The members of set ``name``; ``"bars"``, ``"cables"`` and ``"all"`` always exist."""
        if name not in self.member_sets:
            builtin = {"bars": np.flatnonzero(self.is_bar), "cables": np.flatnonzero(self.is_cable),
                       "all": np.arange(self.n_members)}
            if name in builtin:
                return builtin[name]
        return _lookup(self.member_sets, name, "member")

    def replace(self, **changes: object) -> Structure:
        """A copy with some fields changed (validated again), like :func:`dataclasses.replace`."""
        fields: dict[str, object] = dict(nodes=self.nodes, members=self.members, kind=self.kind,
                                      axial_stiffness=self.axial_stiffness, rest_length=self.rest_length,
                                      node_mass=self.node_mass, fixed=self.fixed, laws=self.laws, law=self.law,
                                      node_sets=self.node_sets, member_sets=self.member_sets,
                                      clusters=self.clusters, cluster_friction=self.cluster_friction)
        if "kind" in changes and "law" not in changes and self._law_follows_kind():
            fields["law"] = None  # the default laws follow the new kinds
        if "clusters" in changes and "cluster_friction" not in changes:
            fields["cluster_friction"] = None  # new clusters start frictionless
        fields.update(changes)
        return Structure(allow_duplicate_members=True, **fields)  # type: ignore[arg-type]  # (validated there)

    def _law_follows_kind(self) -> bool:
        return self.laws == default_laws() and bool(np.array_equal(self.law, self.kind))

    def with_sets(self, node_sets: Mapping[str, ArrayLike] | None = None,
                  member_sets: Mapping[str, ArrayLike] | None = None) -> Structure:
        """A copy with more named sets (existing names are replaced)."""
        return self.replace(node_sets={**self.node_sets, **(node_sets or {})},
                            member_sets={**self.member_sets, **(member_sets or {})})

    def with_law(self, law: MemberLaw, members: ArrayLike) -> Structure:
        """A copy in which ``members`` (indices or a mask) follow ``law``."""
        idx = self.law.copy()
        sel = np.asarray(members)
        idx[np.flatnonzero(sel) if sel.dtype == np.bool_ else sel.astype(np.int64)] = len(self.laws)
        return self.replace(laws=(*self.laws, law), law=idx)

    def with_cluster(self, nodes: ArrayLike, *, axial_stiffness: float | None = None,
                     rest_length: float | None = None, prestrain: float | None = None,
                     name: str | None = None, friction: float = 0.0) -> Structure:
        """A copy with one more clustered cable along the path ``nodes`` (docs/physics.md §15).

        Each pair of consecutive nodes is joined by the cable member that already joins them, or by a new cable
        member. ``axial_stiffness``: EA of the whole cable (default: that of the cables it reuses). The cluster's
        rest length: ``rest_length``, or its length over 1 + ``prestrain``, shared among the segments in proportion
        to their lengths; with neither, the segments keep theirs (a new one starts at zero prestress). ``name``:
        the member set of its segments (default ``cluster_<i>``). ``friction``: the coefficient μ of its pulleys
        (capstan friction; default 0, frictionless).
        """
        seg, new = self._cluster_segments(_cluster_path(nodes, self.n_nodes))
        members, kind, law = self.members, self.kind, self.law
        reused = [i for i in seg if i < self.n_members]
        EA = self._cluster_stiffness(axial_stiffness, reused)
        C = np.vstack([members, np.array(new, dtype=np.int64).reshape(-1, 2)])
        lengths = np.linalg.norm(self.nodes[C[:, 1]] - self.nodes[C[:, 0]], axis=1)
        ea = np.concatenate([self.axial_stiffness, np.full(len(new), EA)])
        ea[seg] = EA
        rest = np.concatenate([self.rest_length, lengths[self.n_members:]])
        rc = _cluster_rest(float(lengths[seg].sum()), rest_length, prestrain)
        if rc is not None:
            rest[seg] = rc * lengths[seg] / lengths[seg].sum()
        law_new = self._cluster_law(reused)
        laws = self.laws if law_new < len(self.laws) else (*self.laws, Cable())
        sets = {**self.member_sets, (name or f"cluster_{len(self.clusters)}"): np.array(seg)}
        return self.replace(members=C, kind=np.concatenate([kind, np.full(len(new), MemberKind.CABLE, np.int8)]),
                            axial_stiffness=ea, rest_length=rest, laws=laws,
                            law=np.concatenate([law, np.full(len(new), law_new, np.int64)]),
                            member_sets=sets, clusters=(*self.clusters, np.array(seg)),
                            cluster_friction=np.r_[self.cluster_friction, friction])

    def _cluster_segments(self, path: list[int]) -> tuple[list[int], list[tuple[int, int]]]:
        """The members along ``path``: each pair's cable, or the index of a new one (and the new ones' ends)."""
        members = self.members
        seg: list[int] = []
        new: list[tuple[int, int]] = []
        for a, b in zip(path[:-1], path[1:], strict=True):
            hit = np.flatnonzero(((members[:, 0] == a) & (members[:, 1] == b)) | ((members[:, 0] == b)
                                                                                  & (members[:, 1] == a)))
            if hit.size and self.kind[hit[0]] != MemberKind.CABLE:
                raise ValidationError("cluster nodes", f"nodes {a} and {b} are joined by a bar (member {hit[0]})")
            if hit.size:
                seg.append(int(hit[0]))
            else:
                seg.append(self.n_members + len(new))
                new.append((a, b))
        return seg, new

    def _cluster_stiffness(self, axial_stiffness: float | None, reused: list[int]) -> float:
        if axial_stiffness is not None:
            EA = float(axial_stiffness)
            if not (np.isfinite(EA) and EA > 0):
                raise ValidationError("cluster axial_stiffness", f"must be positive, got {axial_stiffness!r}")
            return EA
        if not reused:
            raise ValidationError("cluster axial_stiffness", "required: the path reuses no cable to take it from")
        return float(self.axial_stiffness[reused[0]])

    def _cluster_law(self, reused: list[int]) -> int:
        """The law index of a new segment: that of the cables reused, else the structure's cable law."""
        if reused:
            return int(self.law[reused[0]])
        if self._law_follows_kind():
            return int(MemberKind.CABLE)
        own = [i for i, v in enumerate(self.laws) if type(v) is Cable]
        return own[0] if own else len(self.laws)

    def __repr__(self) -> str:
        return (f"Structure(dim={self.dim}, n_nodes={self.n_nodes}, n_members={self.n_members}, "
                f"bars={int(self.is_bar.sum())}, cables={int(self.is_cable.sum())}, "
                f"fixed_dofs={int(self.fixed.sum())}, laws={[law.type_name for law in self.laws]}, "
                f"node_sets={len(self.node_sets)}, member_sets={len(self.member_sets)}"
                + (f", clusters={len(self.clusters)})" if self.clusters else ")"))


def _cluster_rest(length: float, rest_length: float | None, prestrain: float | None) -> float | None:
    """A cluster's rest length from one of ``rest_length`` or ``prestrain`` (None with neither)."""
    if rest_length is None and prestrain is None:
        return None
    if rest_length is not None and prestrain is not None:
        raise ValidationError("cluster", "give rest_length or prestrain, not both")
    rc = float(rest_length) if rest_length is not None else length / (1.0 + float(prestrain or 0.0))
    if not (np.isfinite(rc) and rc > 0):
        raise ValidationError("cluster rest_length", f"must be a positive length, got {rc!r}")
    return rc


def _cluster_path(nodes: ArrayLike, n_nodes: int) -> list[int]:
    try:
        path = np.asarray(nodes)
    except (TypeError, ValueError):
        path = np.zeros(0)
    if path.ndim != 1 or path.size < 3 or path.dtype.kind not in "iu":
        raise ValidationError("cluster nodes", "must list at least three node indices (integers), in path order")
    if path.min() < 0 or path.max() >= n_nodes:
        raise ValidationError("cluster nodes", f"node index out of range 0..{n_nodes - 1}")
    if np.any(path[1:] == path[:-1]):
        raise ValidationError("cluster nodes", "a node follows itself: consecutive nodes must differ")
    return [int(v) for v in path]


def _lookup(sets: Sets, name: str, what: str) -> IntArray:
    if name in sets:
        return sets[name]
    import difflib

    close = difflib.get_close_matches(name, list(sets), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else (f"; known: {', '.join(sorted(sets))}" if sets else
                                                           "; the structure has none")
    raise ValidationError(f"{what} set", f"no {what} set named {name!r}{hint}")
