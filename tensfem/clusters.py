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

A cluster with friction μ > 0 at its pulleys (:class:`Capstan`) is not pooled: each segment is a cable of its own
rest length l̄_s, and rest length slides through a pulley only where the capstan (Euler–Eytelwein) bound
e^(−μθ) ≤ t_(j+1)/t_j ≤ e^(μθ) would be broken, θ the angle the cable turns through there. The slid lengths are the
cluster's internal state; :meth:`Capstan.apply` is their return mapping at given node positions.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["Capstan", "ClusterMap", "SlipRun", "path_nodes", "slip_tangent"]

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
    paths: tuple[IntArray, ...] = ()
    ends: IntArray | None = None  # the structure's member ends (n_members, 2)
    friction: FloatArray | None = None  # μ of each cluster's pulleys (None: all frictionless)

    @classmethod
    def of(cls, clusters: Sequence[IntArray], n_members: int, ends: IntArray | None = None,
           friction: FloatArray | None = None) -> ClusterMap:
        sizes = np.array([c.size for c in clusters], dtype=np.int64)
        members = np.concatenate(clusters).astype(np.int64) if clusters else np.zeros(0, dtype=np.int64)
        owner = np.repeat(np.arange(sizes.size), sizes)
        first = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if sizes.size else sizes
        for a in (members, owner, first):
            a.setflags(write=False)
        return cls(members, owner, first, n_members, tuple(clusters), ends, friction)

    def frictionless(self) -> ClusterMap | None:
        """The map of the clusters without friction (pooled), None when every cluster has friction."""
        if self.friction is None or not np.any(self.friction > 0):
            return self
        keep = [c for c, mu in zip(self.paths, self.friction, strict=True) if mu == 0]
        return ClusterMap.of(keep, self.n_members, self.ends, np.zeros(len(keep))) if keep else None

    def capstan(self, axial_stiffness: FloatArray) -> Capstan | None:
        """The clusters with friction as a :class:`Capstan` (None without any); ``axial_stiffness``: EA of every
        member."""
        if self.friction is None or self.ends is None or not np.any(self.friction > 0):
            return None
        on = np.flatnonzero(self.friction > 0)
        paths = tuple(self.paths[i] for i in on)
        nodes = tuple(path_nodes(p, self.ends) for p in paths)
        # +1 for a segment whose end 0 → end 1 runs along the path, −1 for one that runs against it
        signs = tuple(np.where(self.ends[p, 0] == n[:-1], 1.0, -1.0) for p, n in zip(paths, nodes, strict=True))
        return Capstan(paths, signs, nodes, self.friction[on],
                       np.array([float(axial_stiffness[p[0]]) for p in paths]), self.n_members)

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


def path_nodes(path: IntArray, ends: IntArray) -> IntArray:
    """The nodes a chain of members (a cluster's segments, in path order) runs through, in order; ``ends``: the
    structure's member ends (n_members, 2)."""
    a, b = (int(v) for v in ends[path[0]])
    nodes = [a, b] if b in ends[path[1]] else [b, a]
    for m in path[1:]:
        e0, e1 = (int(v) for v in ends[m])
        nodes.append(e1 if e0 == nodes[-1] else e0)
    return np.array(nodes, dtype=np.int64)


#: relative tolerance on the capstan bound: a pulley at the bound (where the return mapping put it) sticks
CONE_RTOL = 1e-12
#: from this many clusters with friction on, those that stick are settled in one vectorised pass (below, its
#: fixed cost exceeds what it saves; either way the same bits)
STICK_TOGETHER = 4


@dataclass(frozen=True, eq=False)
class Capstan:
    """Clusters with capstan friction at their pulleys (docs/physics.md §15), as independent cable segments whose
    rest lengths trade through the pulleys.

    The internal state of a cluster of S segments lives in its members' law state: at segment j < S − 1 the rest
    length u_j [m] that has slid from segment j into segment j + 1 through the pulley between them, and at the last
    segment the work W [J] friction has dissipated in the cluster. Segment j's rest length is
    l̄_j = l̄⁰_j − u_j + u_(j−1), so the cluster's rest length Σ l̄_j stays l̄⁰_c.
    """

    paths: tuple[IntArray, ...]
    signs: tuple[FloatArray, ...]
    nodes: tuple[IntArray, ...]  # each cluster's path of nodes
    friction: FloatArray
    axial_stiffness: FloatArray
    n_members: int

    @cached_property
    def members(self) -> IntArray:
        return np.concatenate(self.paths)

    @cached_property
    def work_slots(self) -> IntArray:
        """The member of each cluster whose law state holds the work dissipated (its last segment)."""
        return np.array([p[-1] for p in self.paths], dtype=np.int64)

    def dissipated(self, state: FloatArray) -> FloatArray:
        """The work dissipated by friction [J] per member (at each cluster's last segment), shape (n_members,)."""
        out = np.zeros(self.n_members)
        out[self.work_slots] = state[self.work_slots]
        return out

    def apply(self, length: FloatArray, direction: FloatArray, stretch: FloatArray, rest: FloatArray,
              state: FloatArray, runs: bool = True) -> tuple[FloatArray, FloatArray, FloatArray, tuple[SlipRun, ...]]:
        """The return mapping at given member lengths and directions: from the committed state, the segments'
        stretches l − l̄ and rest lengths, the trial state (``stretch``, ``rest``: those for the structure's own
        rest lengths l̄⁰; every array of shape (n_members,) but ``direction``), and the taut runs that slip, for
        the consistent tangent (:func:`slip_tangent`; none without ``runs``: an explicit step needs no tangent)."""
        trial = stretch, rest, state
        stretch, rest, state = stretch.copy(), rest.copy(), state.copy()
        slips: list[SlipRun] = []
        members, *_, open_path = self._layout
        bound, ratio = self._bounds(direction)
        stuck = (self._stick(stretch, rest, state, ratio) if len(self.paths) >= STICK_TOGETHER
                 else np.zeros(len(self.paths), dtype=bool))
        todo = np.flatnonzero(~stuck & open_path)  # (every pulley of a stuck one within its bound: set by _stick)
        mode, slack = np.zeros(bound.size, dtype=np.int64), np.zeros(bound.size, dtype=bool)
        if todo.size:  # the open chains, all in one call
            _chain_functions(todo.size)["slide_open_chains"](todo, self._start, members, self.axial_stiffness,
                                                             bound, ratio, length, stretch, rest, state, mode, slack)
        for c in np.flatnonzero(~stuck & ~open_path):
            slips.extend(_loop(self.paths[c], self.signs[c], self.nodes[c], float(self.friction[c]),
                               float(self.axial_stiffness[c]), length, direction, stretch, rest, state, runs))
        if runs:  # the taut runs that slip, for the statics' tangent
            for c in todo:
                slips.extend(self._open_runs(int(c), length, direction, trial, rest, bound, mode, slack))
        return stretch, rest, state, tuple(slips)

    @cached_property
    def _start(self) -> IntArray:
        """Where each cluster's segments start in :attr:`members`, and their end."""
        return np.cumsum([0] + [p.size for p in self.paths]).astype(np.int64)

    def _open_runs(self, c: int, length: FloatArray, direction: FloatArray,
                   trial: tuple[FloatArray, FloatArray, FloatArray], rest: FloatArray, bound: FloatArray,
                   mode: NDArray[np.int64], slack: NDArray[np.bool_]) -> list[SlipRun]:
        """Open cluster c's taut runs that slip, at the rest lengths ``rest`` its return mapping found from the
        ``trial`` stretches, rest lengths and state, with the bounds of :meth:`_bounds`."""
        path, nodes, mu = self.paths[c], self.nodes[c], self.friction[c]
        at = slice(int(self._start[c]) - c, int(self._start[c + 1]) - c - 1)
        seg = _Segments(length[path], trial[1][path], trial[0][path], float(self.axial_stiffness[c]), bound[at])
        d = self.signs[c][:, None] * direction[path]
        return seg.slip_runs(np.where(slack[at], 0, mode[at]), rest[path], path, nodes, d, mu)

    def _bounds(self, direction: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Each pulley's bound μθ, θ its wrap angle from its two segments' path directions, and the tension ratio
        e^(μθ) (1 + ``CONE_RTOL``) it allows, for every cluster at once (a loop's closing pulley aside)."""
        members, signs, a, b, _, _, _, mu, *_ = self._layout
        d = signs[:, None] * direction[members]
        bound = mu * np.arccos(np.clip(np.einsum("ij,ij->i", d[a], d[b]), -1.0, 1.0))
        return bound, np.exp(bound) * (1.0 + CONE_RTOL)

    @cached_property
    def _layout(self) -> tuple[IntArray, FloatArray, IntArray, IntArray, IntArray, IntArray, FloatArray, FloatArray,
                               IntArray, IntArray, NDArray[np.bool_]]:
        """Every cluster's segments end to end (members, signs), each pulley's two segments (positions in that
        list), the segments after and before a pulley, each segment's EA and each pulley's μ, each pulley's
        cluster, each segment's cluster, and which clusters are open paths (a loop takes its own mapping)."""
        members = np.concatenate(self.paths)
        signs = np.concatenate(self.signs)
        start = np.cumsum([0] + [p.size for p in self.paths])
        before = np.concatenate([np.arange(a, b - 1) for a, b in zip(start[:-1], start[1:], strict=True)])
        owner = np.repeat(np.arange(len(self.paths)), [p.size - 1 for p in self.paths])
        ea = np.repeat(self.axial_stiffness, [p.size for p in self.paths])
        return (members, signs, before, before + 1, np.flatnonzero(~np.isin(np.arange(members.size), start[1:] - 1)),
                np.flatnonzero(~np.isin(np.arange(members.size), start[:-1])), ea, self.friction[owner], owner,
                np.repeat(np.arange(len(self.paths)), [p.size for p in self.paths]),
                np.array([n[0] != n[-1] for n in self.nodes], dtype=bool))

    def _stick(self, stretch: FloatArray, rest: FloatArray, state: FloatArray, ratio: FloatArray
               ) -> NDArray[np.bool_]:
        """Which clusters stick at every pulley (the first pass of :func:`slide_chain`, for all clusters at once,
        element for element as it computes it, with the ratios of :meth:`_bounds`); their segments' stretches and
        rest lengths are set in ``stretch`` and ``rest`` here, and their state stays (no slide, no work)."""
        members, signs, a, b, leaves, enters, ea, mu, owner, segment_owner, open_path = self._layout
        u = state[members[a]]  # the slid length at each pulley
        rest0, stretch0 = rest[members], stretch[members]
        lbar = rest0.copy()
        lbar[leaves] -= u  # as _Segments.rests: first what slid out, then what slid in
        lbar[enters] += u
        s = stretch0 - (lbar - rest0)
        t = np.where(s > 0, ea * s / lbar, 0.0)
        out = (t[b] > ratio * t[a]) | (t[a] > ratio * t[b]) | ~np.isfinite(t[a]) | ~np.isfinite(t[b])
        stuck = open_path.copy()  # (a loop takes its own mapping)
        stuck[owner[out]] = False
        on = stuck[segment_owner]
        stretch[members[on]], rest[members[on]] = s[on], lbar[on]
        return stuck


def _loop(path: IntArray, sign: FloatArray, nodes: IntArray, mu: float, ea: float, length: FloatArray,
          direction: FloatArray, stretch: FloatArray, rest: FloatArray, state: FloatArray, runs: bool = True
          ) -> list[SlipRun]:
    """The return mapping of a closed loop of S segments, in place (docs/physics.md §15). Pulley j joins segment j
    to segment j + 1 (mod S); the slid lengths keep a gauge (adding one length to all of them moves no rest
    length), fixed by u_(S−1) = 0, so the last segment's slot holds the work W as on an open path. A loop cannot
    slip all the way round (the capstan ratios would multiply to one), so one pulley holds: the mapping tries each
    pulley as the one that holds, by its margin in the trial state (:func:`_anchors`), solves the others as the
    open chain from the segment after it round to it, and takes the first whose own bound holds. Returns the taut
    runs that slip (with ``runs``)."""
    d = sign[:, None] * direction[path]
    theta = np.arccos(np.clip(np.einsum("ij,ij->i", d, np.roll(d, -1, axis=0)), -1.0, 1.0))
    u_old = np.append(state[path[:-1]], 0.0)
    bound = np.exp(mu * theta) * (1.0 + CONE_RTOL)
    best: tuple[float, _Held] | None = None
    for anchor in _anchors(path, rest, stretch, u_old, ea, mu * theta):
        held = _anchored(anchor, path, length, rest, stretch, u_old, ea, mu * theta)
        t = held.seg.tensions(held.seg.rests(held.u))
        excess = max(t[0] - bound[anchor] * t[-1], t[-1] - bound[anchor] * t[0])
        if best is None or excess < best[0]:
            best = (excess, held)
        if not excess > 0:
            break
    assert best is not None
    seg, u, mode, slack, r = best[1]
    free = r[:-1]
    lbar = seg.rests(u)
    q = seg.conjugate(lbar)
    state[path[-1]] += float(np.sum((q[1:] - q[:-1]) * (u - u_old[free])))
    u_all = u_old.copy()
    u_all[free] = u
    state[path[:-1]] = u_all[:-1] - u_all[-1]  # back to the gauge
    stretch[path[r]] = seg.excess(lbar)
    rest[path[r]] = lbar
    if not runs:
        return []
    return seg.slip_runs(np.where(slack, 0, mode), lbar, path[r], nodes[np.append(r, r[0])], d[r], mu)


def _anchors(path: IntArray, rest: FloatArray, stretch: FloatArray, u_old: FloatArray, ea: float,
             bound: FloatArray) -> list[int]:
    """The loop's pulleys in the order :func:`_loop` tries them as the one that holds: by their margin in the
    trial state (every pulley stuck at the committed slid lengths), the bound μθ less abs(log) of the tension ratio
    across them, widest first (a pulley beside a slack segment has the whole bound)."""
    lbar = rest[path] - u_old + np.roll(u_old, 1)
    s = stretch[path] - (lbar - rest[path])
    t = np.where(s > 0, ea * s / lbar, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        skew = np.abs(np.log(np.roll(t, -1) / t))
    margin = bound - np.where(np.isfinite(skew), skew, 0.0)
    return [int(j) for j in np.argsort(-margin, kind="stable")]


class _Held(NamedTuple):
    """A loop held at one pulley, solved as an open chain: the chain, its slid lengths, modes and slack flags,
    and the order of the loop's segments in it."""

    seg: _Segments
    u: FloatArray
    mode: NDArray[np.int64]
    slack: NDArray[np.bool_]
    order: IntArray


def _anchored(anchor: int, path: IntArray, length: FloatArray, rest: FloatArray, stretch: FloatArray,
              u_old: FloatArray, ea: float, bound: FloatArray) -> _Held:
    """The loop held at pulley ``anchor``, solved as the open chain of its segments from the one after the anchor
    round to it."""
    S = path.size
    r = (anchor + 1 + np.arange(S)) % S
    shift = np.zeros(S)
    shift[0], shift[-1] = u_old[anchor], -u_old[anchor]  # what slid through the anchor, held there
    seg = _Segments(length[path[r]], rest[path[r]] + shift, stretch[path[r]] - shift, ea, bound[r[:-1]])
    u, mode, slack = seg.slide(u_old[r[:-1]])
    return _Held(seg, u, mode, slack, r)


@dataclass
class _Segments:
    """One cluster's segments at given positions: lengths l, initial rest lengths l̄⁰, stretches l − l̄⁰, EA, and
    the friction bound μθ of each pulley."""

    length: FloatArray
    rest0: FloatArray
    stretch0: FloatArray
    ea: float
    bound: FloatArray

    def rests(self, u: FloatArray) -> FloatArray:
        lbar = self.rest0.copy()
        lbar[:-1] -= u
        lbar[1:] += u
        return lbar

    def excess(self, lbar: FloatArray) -> FloatArray:
        """l − l̄ of each segment, from the stretch for l̄⁰ (no cancellation of l against l̄)."""
        return self.stretch0 - (lbar - self.rest0)

    def tensions(self, lbar: FloatArray) -> FloatArray:
        s = self.excess(lbar)
        return np.where(s > 0, self.ea * s / lbar, 0.0)

    def conjugate(self, lbar: FloatArray) -> FloatArray:
        """q = −∂E_s/∂l̄_s = t (1 + ε/2) of each segment: the force that does work on its rest length."""
        t = self.tensions(lbar)
        return t + t * t / (2.0 * self.ea)

    def slide(self, u_old: FloatArray) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_]]:
        """The slid lengths after the return mapping (an active set: each pulley sticks, or slips forward or
        back with its tensions at the capstan bound; a few passes settle it), each pulley's mode (0 stuck, ±1
        slipping) and which slipping ones are in a slack run (:func:`slide_chain`)."""
        ratio = np.exp(self.bound) * (1.0 + CONE_RTOL)  # as Capstan._stick computes it
        return _slide_chain()(self.length, self.rest0, self.stretch0, self.ea, self.bound, ratio,
                              np.ascontiguousarray(u_old, dtype=np.float64))

    def slip_runs(self, mode: NDArray[np.int64], lbar: FloatArray, path: IntArray, nodes: IntArray, d: FloatArray,
                  mu: float) -> list[SlipRun]:
        """The taut runs of segments joined by slipping pulleys (``mode`` ±1), with what their tangent needs."""
        out = []
        t = self.tensions(lbar)
        for j, b in _slipping(mode):
            seg = slice(j, b + 1)
            c = np.exp(np.concatenate([[0.0], np.cumsum(mode[j:b] * self.bound[j:b])]))
            out.append(SlipRun(path[seg], nodes[j:b + 2], d[seg], self.length[seg], lbar[seg], c, float(t[j]),
                               self.ea, np.asarray(mu * mode[j:b], dtype=np.float64)))
        return out


def _slipping(mode: NDArray[np.int64]) -> list[tuple[int, int]]:
    """The runs of slipping pulleys (``mode`` ≠ 0) as (first, one past the last): pulleys j..b−1 join segments
    j..b."""
    runs = []
    j, n = 0, mode.size
    while j < n:
        if mode[j] == 0:
            j += 1
            continue
        b = j
        while b < n and mode[b] != 0:
            b += 1
        runs.append((j, b))
        j = b
    return runs


def slide_chain(length: FloatArray, rest0: FloatArray, stretch0: FloatArray, ea: float, bound: FloatArray,
                ratio: FloatArray, u_old: FloatArray) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_]]:
    """The return mapping of an open chain of S segments (:meth:`_Segments.slide`): lengths l, initial rest lengths
    l̄⁰, stretches l − l̄⁰, EA, each pulley's bound μθ and the tension ratio e^(μθ) (1 + ``CONE_RTOL``) it allows, and
    the committed slid lengths. Returns the slid lengths u, each pulley's mode (0 stuck, ±1 slipping forward or
    back) and which slipping pulleys are in a slack run.

    An active set: from every pulley stuck, a stuck pulley whose tensions break its bound slips, a slipping pulley
    that slid against its tensions sticks, and the runs of slipping pulleys are solved (:func:`_slide_run`) until
    no mode changes. Written element by element with the ``math`` module, so that numba compiles it as it stands
    and the compiled and the interpreted function give the same bits (tests/test_capstan.py compares them), which
    lets a run switch from one to the other (``COMPILE_AFTER``)."""
    n = u_old.shape[0]
    mode = np.zeros(n, dtype=np.int64)
    new = np.zeros(n, dtype=np.int64)
    u = u_old.copy()
    slack = np.zeros(n, dtype=np.bool_)
    t = np.empty(n + 1)
    for _ in range(3 * n + 3):
        _chain_tensions(stretch0, rest0, ea, u, t)
        same = True
        for j in range(n):
            m = mode[j]
            if m == 0:
                m = 1 if t[j + 1] > ratio[j] * t[j] else 0  # the far side pulls harder: rest length slides in
                m = -1 if t[j] > ratio[j] * t[j + 1] else m
            elif not slack[j] and m * (u[j] - u_old[j]) < 0:  # slid against its tensions: sticks
                m = 0
            new[j] = m
            same = same and m == mode[j]
        if same:
            break
        mode[:] = new
        u[:] = u_old
        slack[:] = False
        for j, b in _slipping(mode):  # pulleys j..b−1 join segments j..b, which slip together
            _slide_run(j, b, length, rest0, ea, bound, mode, u_old, u, slack)
    return u, mode, slack


def _chain_tensions(stretch0: FloatArray, rest0: FloatArray, ea: float, u: FloatArray, t: FloatArray) -> None:
    """t = the segments' tensions at the slid lengths u: l̄_s = l̄⁰_s − u_s + u_(s−1), t_s = EA (l − l̄)/l̄ where
    taut (l − l̄ from the stretch for l̄⁰: no cancellation of l against l̄)."""
    n = u.shape[0]
    for s in range(n + 1):
        lbar = rest0[s] - u[s] if s < n else rest0[s]
        if s > 0:
            lbar = lbar + u[s - 1]
        x = stretch0[s] - (lbar - rest0[s])
        t[s] = ea * x / lbar if x > 0 else 0.0


def _slide_run(a: int, b: int, length: FloatArray, rest0: FloatArray, ea: float, bound: FloatArray,
               mode: NDArray[np.int64], u_old: FloatArray, u: FloatArray, slack: NDArray[np.bool_]) -> None:
    """Segments a..b that slide together: their tensions t_s = τ c_s in the capstan ratios, c_s = e^(±Σ μθ), τ from
    their conserved rest length; sets the slid lengths of pulleys a..b−1 in u, and in ``slack`` whether the run
    is slack."""
    S = b - a + 1
    c = np.empty(S)
    c[0] = 1.0
    acc = 0.0
    for s in range(a, b):
        acc = acc + mode[s] * bound[s]
        c[s - a + 1] = math.exp(acc)
    total = 0.0
    for s in range(a, b + 1):
        total = total + rest0[s]
    into = u_old[a - 1] if a > 0 else 0.0
    total = total + into - (u_old[b] if b < u_old.shape[0] else 0.0)
    lbar = rest_at_ratios(length[a:b + 1], c, ea, total)
    acc = 0.0
    for s in range(a, b):
        acc = acc + (rest0[s] - lbar[s - a])
        u[s] = into + acc
        slack[s] = lbar[0] >= length[a]


def rest_at_ratios(length: FloatArray, c: FloatArray, ea: float, total: float) -> FloatArray:
    """Rest lengths l̄_s = EA l_s/(EA + τ c_s) of cables whose tensions are τ c_s, with Σ l̄_s = ``total``
    (Newton on the convex decreasing Σ l̄_s(τ) from τ = 0: monotone); all slack in proportion to l when the
    run is longer than the segments."""
    S = length.shape[0]
    out = np.empty(S)
    whole = 0.0
    for s in range(S):
        whole = whole + length[s]
    if whole <= total:
        for s in range(S):
            out[s] = length[s] * (total / whole)
        return out
    tau = 0.0
    for _ in range(100):
        g = 0.0
        dg = 0.0
        for s in range(S):
            den = ea + tau * c[s]
            g = g + ea * length[s] / den
            dg = dg + ea * length[s] * c[s] / (den * den)
        g = g - total
        if not dg > 0:  # den² overflowed (an EA near the float range): no Newton step to take
            break
        step = g / dg
        if step <= 1e-15 * tau:  # converged (round-off may leave a step of either sign)
            break
        tau = tau + step
    for s in range(S):
        out[s] = ea * length[s] / (ea + tau * c[s])
    return out


def slide_open_chains(todo: IntArray, start: IntArray, members: IntArray, ea: FloatArray, bound: FloatArray,
                      ratio: FloatArray, length: FloatArray, stretch: FloatArray, rest: FloatArray, state: FloatArray,
                      mode: NDArray[np.int64], slack: NDArray[np.bool_]) -> None:
    """The return mapping of the open clusters ``todo`` (:meth:`Capstan.apply`'s, for each of them): cluster c's
    segments are ``members[start[c]:start[c + 1]]`` in path order, and its pulley j's bound μθ and tension ratio
    e^(μθ) (1 + ``CONE_RTOL``) are ``bound`` and ``ratio`` at position ``start[c] − c + j``; :func:`slide_chain`
    settles each. The segments' stretches and rest lengths at the slid lengths, the slid lengths and the work of
    friction (the jump of q = t (1 + ε/2) across each pulley times its slip, summed in path order) go into
    ``stretch``, ``rest`` and ``state`` in place, each pulley's mode and slack flag into ``mode`` and ``slack``.
    Written element by element with the ``math`` module, as :func:`slide_chain` is: numba compiles it as it
    stands, with the same bits, and one call settles every cluster (a Python call per cluster cost more than its
    return mapping)."""
    for q in range(todo.shape[0]):
        c = todo[q]
        a = start[c]
        n = start[c + 1] - a - 1  # its pulleys
        p = a - c  # its first pulley's position
        seg_l = np.empty(n + 1)
        rest0 = np.empty(n + 1)
        stretch0 = np.empty(n + 1)
        u_old = np.empty(n)
        for s in range(n + 1):
            m = members[a + s]
            seg_l[s] = length[m]
            rest0[s] = rest[m]
            stretch0[s] = stretch[m]
            if s < n:
                u_old[s] = state[m]
        u, mo, sl = slide_chain(seg_l, rest0, stretch0, ea[c], bound[p:p + n], ratio[p:p + n], u_old)
        work = 0.0
        q_before = 0.0
        for s in range(n + 1):
            lbar = rest0[s] - u[s] if s < n else rest0[s]
            if s > 0:
                lbar = lbar + u[s - 1]
            x = stretch0[s] - (lbar - rest0[s])
            t = ea[c] * x / lbar if x > 0 else 0.0
            qs = t + t * t / (2.0 * ea[c])
            if s > 0:
                work = work + (qs - q_before) * (u[s - 1] - u_old[s - 1])
            q_before = qs
            m = members[a + s]
            stretch[m] = x
            rest[m] = lbar
        last = members[a + n]
        state[last] = state[last] + work
        for j in range(n):
            state[members[a + j]] = u[j]
            mode[p + j] = mo[j]
            slack[p + j] = sl[j]


#: chains the return mapping settles in a process (:func:`slide_chain`'s calls, alone or in
#: :func:`slide_open_chains`) after which it runs compiled by numba, where numba is installed: a short run (a static
#: path, a small model's few steps) never pays numba's import and compilation (seconds the first time, half a second
#: from numba's cache), a long one pays it once; interpreted or compiled, the same bits
COMPILE_AFTER = 2000
_Slide = Callable[..., tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_]]]


class _Runs:
    """How many chains :func:`slide_chain` settled in this process, and the compiled forms of it and of
    :func:`slide_open_chains` once they have them."""

    calls = 0
    compiled: dict[str, Callable[..., object]] | None = None


def _chain_functions(chains: int = 1) -> dict[str, Callable[..., object]]:
    """:func:`slide_chain` and :func:`slide_open_chains` as they run now, about to settle ``chains`` chains:
    interpreted for the first ``COMPILE_AFTER`` chains, then compiled (:func:`compiled_chain_functions`) where
    numba is installed."""
    if _Runs.compiled is None:
        _Runs.calls += chains
        if _Runs.calls < COMPILE_AFTER:
            return {"slide_chain": slide_chain, "slide_open_chains": slide_open_chains}
        _Runs.compiled = compiled_chain_functions() or {"slide_chain": slide_chain,
                                                        "slide_open_chains": slide_open_chains}
    return _Runs.compiled


def _slide_chain() -> _Slide:
    """:func:`slide_chain` as it runs now (:func:`_chain_functions`)."""
    return cast(_Slide, _chain_functions()["slide_chain"])


def compiled_slide_chain() -> _Slide | None:
    """:func:`slide_chain` compiled by numba (None where numba is not installed)."""
    compiled = compiled_chain_functions()
    return None if compiled is None else cast(_Slide, compiled["slide_chain"])


def compiled_chain_functions() -> dict[str, Callable[..., object]] | None:
    """:func:`slide_chain` and :func:`slide_open_chains` compiled by numba (None where numba is not installed):
    copies of the functions that call each other, sharing a namespace where each name is the compiled copy."""
    try:
        import numba
    except ImportError:
        return None
    jit = numba.njit(cache=True, fastmath=False, error_model="numpy")
    space = dict(globals())
    for fn in (rest_at_ratios, _chain_tensions, _slide_run, _slipping, slide_chain, slide_open_chains):
        space[fn.__name__] = jit(types.FunctionType(fn.__code__, space, fn.__name__))
    return {"slide_chain": space["slide_chain"], "slide_open_chains": space["slide_open_chains"]}


@dataclass(frozen=True)
class SlipRun:
    """Segments of one cluster that slip together through their pulleys, taut: their members and nodes in path
    order, path directions d_s, lengths l_s, rest lengths l̄_s, capstan factors c_s (tensions τ c_s), τ, EA,
    and ±μ of each pulley (the sign of its slip)."""

    members: IntArray
    nodes: IntArray
    d: FloatArray
    length: FloatArray
    rest: FloatArray
    c: FloatArray
    tau: float
    ea: float
    mu: FloatArray

    def rates(self) -> tuple[FloatArray, FloatArray]:
        """∂t_s/∂l_r (S × S) and ∂t_s/∂θ_j (S × (S − 1)), from the run's conserved rest length
        Σ EA l_s/(EA + τ c_s) (docs/physics.md §15)."""
        a = self.rest / self.length  # ∂(Σ l̄)/∂l_r = EA/(EA + τ c_r)
        e = self.rest * self.rest / (self.ea * self.length)  # EA l_s/(EA + τ c_s)²
        b = float(np.sum(e * self.c))
        tail = np.cumsum((e * self.c)[::-1])[::-1][1:]  # Σ_(s > j) e_s c_s for each pulley j
        s_after_j = np.arange(self.c.size)[:, None] > np.arange(self.mu.size)[None, :]
        dl = np.outer(self.c, a) / b
        dtheta = self.tau * self.mu[None, :] * self.c[:, None] * (s_after_j - tail[None, :] / b)
        return dl, dtheta

    def total_rate(self) -> FloatArray:
        """∂t_s/∂L̄, L̄ the run's conserved rest length (its segments' own, which an actuator changes): t_s = τ c_s
        with Σ EA l_s/(EA + τ c_s) = L̄, so ∂τ/∂L̄ = −1/Σ_s EA l_s c_s/(EA + τ c_s)² (docs/physics.md §15)."""
        e = self.rest * self.rest / (self.ea * self.length)  # EA l_s/(EA + τ c_s)²
        return np.asarray(-self.c / float(np.sum(e * self.c)), dtype=np.float64)

    def gradients(self) -> tuple[FloatArray, FloatArray]:
        """G (S × n_loc): ∂l_s/∂x, and H (S − 1 × n_loc): ∂θ_j/∂x, on the run's path nodes (local, node-major)."""
        S, dim = self.d.shape
        G = np.zeros((S, (S + 1) * dim))
        for s in range(S):
            G[s, s * dim:(s + 1) * dim] = -self.d[s]
            G[s, (s + 1) * dim:(s + 2) * dim] = self.d[s]
        H = np.zeros((S - 1, (S + 1) * dim))
        for j in range(S - 1):
            u, w = self.d[j], self.d[j + 1]
            cos = float(u @ w)
            sin = math.sqrt(max(1.0 - cos * cos, 0.0))
            if sin < 1e-9:  # straight through or turned back: θ has no gradient there
                continue
            first = -(w - cos * u) / self.length[j]
            last = (u - cos * w) / self.length[j + 1]
            H[j, j * dim:(j + 1) * dim] = -first / sin
            H[j, (j + 2) * dim:(j + 3) * dim] = -last / sin
            H[j, (j + 1) * dim:(j + 2) * dim] = (first + last) / sin
        return G, H


def slip_tangent(runs: tuple[SlipRun, ...], n_nodes: int, dim: int) -> sp.csr_matrix:
    """The material stiffness of the slipping runs, Gᵀ (∂t/∂l G + ∂t/∂θ H) on each run's nodes (not symmetric:
    friction has no potential), n_dofs × n_dofs."""
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    vals: list[FloatArray] = []
    for run in runs:
        dl, dtheta = run.rates()
        G, H = run.gradients()
        K = G.T @ (dl @ G + dtheta @ H)
        dofs = (run.nodes[:, None] * dim + np.arange(dim)).ravel()
        rows.append(np.repeat(dofs, dofs.size))
        cols.append(np.tile(dofs, dofs.size))
        vals.append(K.ravel())
    n = n_nodes * dim
    if not runs:
        return sp.csr_matrix((n, n))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
