"""A static problem: a structure, a reference load and a prescribed-displacement pattern, both scaled by λ, and a
dead load (weights, gravity) that stays as it is while λ changes.

With free DOFs u and load factor λ the residual is (paper eq. 8 without inertia)

    R(u, λ) = f_int(x(u, λ))_free − λ f_ref − f_dead,    x = X + u (free) + λ d_ref (prescribed DOFs),

so that ∂R/∂u = K_ff and ∂R/∂λ = K_fp d_ref − f_ref =: −q. Load control (f_ref ≠ 0), control of a group of
prescribed DOFs that move together (d_ref ≠ 0 on the group, e.g. all top nodes of a prism sharing one height),
and their combination are the same equations.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .. import members as mk
from ..assembly import Assembler, MemberState
from ..errors import ValidationError
from ..loading import NodeRef, gravity_force, node_vectors, supported
from ..structure import Structure

__all__ = ["StaticProblem"]

FloatArray = NDArray[np.float64]


def _check_supported(held: Structure, x0: FloatArray) -> None:
    """Refuse a structure that its supports and prescribed DOFs leave free to move as a rigid body: its tangent is
    singular along those motions at every load, and a path would drift along them (issue 34)."""
    from ..selfstress import rigid_body_modes

    if held.n_dofs > RIGID_CHECK_LIMIT:
        return
    r = rigid_body_modes(held, x0).shape[1]
    if r:
        raise ValidationError("supports", f"the supports leave the structure free to move as a rigid body ({r} "
                                          f"rigid-body motion{'s' if r > 1 else ''} not held): its stiffness is "
                                          "singular along them; fix more DOFs ([[support]] fix)")


#: a load or prescribed pattern whose largest entry is below this is refused (its response's squares underflow)
TINY_PATTERN = 1e-150
#: structures above this many DOFs are not checked for rigid-body motions (the check is dense in 6 columns)
RIGID_CHECK_LIMIT = 3_000_000


@dataclass(frozen=True)
class StaticProblem:
    """Structure + loading for path-following.

    Parameters
    ----------
    structure : Structure
        Its ``fixed`` DOFs stay at their reference position.
    load : (n_nodes, dim) array, or a mapping {node set name or indices: force per node}, optional
        Reference external load f_ref [N]; the applied load is λ f_ref.
    prescribed : (n_nodes, dim) array, or a mapping {node set name or indices: displacement per node}, optional
        Reference displacement d_ref [m] of prescribed DOFs; every DOF where it is non-zero is removed from the
        unknowns and moved by λ d_ref. A group of DOFs with equal entries moves together.
    x0 : (n_nodes, dim) array, optional
        Starting positions (the reference nodes when omitted).
    supports : node references fixed along every axis, or {set name: axes}, optional
        Added to the structure's own fixed DOFs (:func:`tensfem.loading.supported`); ``structure`` is then the
        supported structure.
    loads : mapping {node set name or indices: force per node [N]}, optional
        The same as a mapping ``load`` (the name scenes use: ``[[load]]``); give one of the two.
    dead_load : (n_nodes, dim) array, or a mapping {node set name or indices: force per node}, optional
        A load f_dead [N] that is not scaled by λ (a scene's ``[[load]] dead = true``). The path starts from
        ``x0``, which must then be the equilibrium under it: :func:`tensfem.statics.settle` finds it.
    actuation : (n_members,) array, or a mapping {member set name or indices: strain}, optional
        Rest-length control: member e's rest length is l̄_e (1 + λ a_e), so λ is the actuation (deployment,
        morphing: a cable shortened by 10 % at λ = 1 has a = −0.1) and its stiffness EA/l̄ follows. Laws whose
        force is a function of the strain (l − l̄)/l̄ only (linear, cable, tabulated); not yielding cables.
    law_state : (n_members,) array, optional
        The laws' committed internal state at ``x0`` (the permanent elongations of yielding cables; default: the
        unloaded state), for a path that continues another (:func:`tensfem.statics.trace_schedule`).
    gravity : (dim,) vector [m/s²], optional
        Adds the weight m g of every node's mass to the dead load (zero on held DOFs, which pass it to their
        reactions); once applied the field is None and the weights are in ``dead_load``.

    Examples
    --------
    >>> StaticProblem(dome, supports=["base"], loads={"apex": [0.0, 0.0, -1.0]})  # doctest: +SKIP
    """

    structure: Structure
    load: FloatArray = None  # type: ignore[assignment]
    prescribed: FloatArray = None  # type: ignore[assignment]
    x0: FloatArray = None  # type: ignore[assignment]
    supports: Iterable[NodeRef] | Mapping[str, Iterable[str] | str] = ()
    loads: Mapping[NodeRef, ArrayLike] | None = None
    dead_load: FloatArray = None  # type: ignore[assignment]
    gravity: ArrayLike | None = None
    law_state: FloatArray | None = None
    actuation: FloatArray | None = None  # (a mapping of member sets or indices to strains is taken too)

    def __post_init__(self) -> None:
        self._by_name()
        s = self.structure
        shape = (s.n_nodes, s.dim)
        for name in ("load", "prescribed", "x0", "dead_load"):
            v = getattr(self, name)
            if v is None:
                v = s.nodes.copy() if name == "x0" else np.zeros(shape)
            arr = np.array(v, dtype=np.float64)
            if arr.shape != shape:
                raise ValidationError(f"StaticProblem.{name}", f"expected shape {shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValidationError(f"StaticProblem.{name}", "non-finite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        pres = self.prescribed != 0
        self._check_held(pres)
        for name in ("load", "prescribed", "dead_load"):
            top = float(np.abs(getattr(self, name)).max(initial=0.0))
            if 0 < top < TINY_PATTERN:
                raise ValidationError(f"StaticProblem.{name}", f"its largest entry, {top:.3g}, is too small to trace "
                                      "(the squares of its response underflow); scale it up: λ scales it anyway")
        self._actuation()
        if not (np.any(self.load != 0) or np.any(pres) or self.actuated):
            raise ValidationError("StaticProblem", "give a non-zero load, prescribed displacement or actuation "
                                                   "pattern")
        if self.gravity is not None:
            weight = np.where(pres, 0.0, gravity_force(s, self.gravity))
            dead = self.dead_load + weight
            dead.setflags(write=False)
            object.__setattr__(self, "dead_load", dead)
            object.__setattr__(self, "gravity", None)  # applied: in the dead load (so dataclasses.replace works)
        held = s.replace(fixed=s.fixed | pres)
        _check_supported(held, self.x0)
        object.__setattr__(self, "_asm", Assembler(held))
        if self.law_state is not None:
            ls = np.array(self.law_state, dtype=np.float64)
            n = s.law_set.state_size
            if ls.shape != (n,) or not np.all(np.isfinite(ls)):
                raise ValidationError("StaticProblem.law_state", f"expected {n} finite numbers")
            ls.setflags(write=False)
            object.__setattr__(self, "law_state", ls)

    def _check_held(self, pres: NDArray[np.bool_]) -> None:
        """No prescribed motion on a support, no load on a held DOF."""
        fixed = self.structure.fixed
        for name, bad, why in (("prescribed", pres & fixed, "DOF is already fixed by a support"),
                               ("load", (self.load != 0) & (fixed | pres), "load on a fixed or prescribed DOF"),
                               ("dead_load", (self.dead_load != 0) & (fixed | pres),
                                "dead load on a fixed or prescribed DOF")):
            if np.any(bad):
                raise ValidationError(f"StaticProblem.{name}", why, tuple(np.argwhere(bad)[0]))

    def _actuation(self) -> None:
        s = self.structure
        a = self.actuation
        if a is None:
            return
        if isinstance(a, Mapping):
            arr = np.zeros(s.n_members)
            for ref, v in a.items():
                idx = s.member_set(ref) if isinstance(ref, str) else np.atleast_1d(np.asarray(ref, dtype=np.int64))
                arr[idx] += float(v)
            a = arr
        arr = np.array(a, dtype=np.float64)
        if arr.shape != (s.n_members,) or not np.all(np.isfinite(arr)):
            raise ValidationError("StaticProblem.actuation", f"expected {s.n_members} finite actuation strains")
        stateful = [i for i, law in enumerate(s.laws) if law.has_state and np.any(arr[s.law == i] != 0)]
        if stateful:
            raise ValidationError("StaticProblem.actuation", f"members of law {s.laws[stateful[0]].type_name!r} "
                                                             "cannot be actuated (their force is not a function of "
                                                             "the strain alone)")
        arr.setflags(write=False)
        object.__setattr__(self, "actuation", arr if np.any(arr != 0) else None)

    @property
    def actuated(self) -> bool:
        return self.actuation is not None

    def rest_at(self, lam: float) -> FloatArray | None:
        """The rest lengths at load factor λ under the actuation (None without one: the structure's)."""
        if self.actuation is None:
            return None
        rest = self.structure.rest_length * (1.0 + lam * self.actuation)
        if np.any(rest <= 0):
            i = int(np.flatnonzero(rest <= 0)[0])
            raise ValidationError("StaticProblem.actuation", f"member {i}'s rest length reaches zero at λ = {lam:.6g}")
        return rest

    @property
    def start_law_state(self) -> FloatArray:
        """The laws' committed state at ``x0``: ``law_state``, or the unloaded state."""
        return self.law_state if self.law_state is not None else self.assembler.initial_law_state

    def _by_name(self) -> None:
        """Supports, loads and prescribed motions given by set name (tensfem.loading) into arrays."""
        if self.supports:
            object.__setattr__(self, "structure", supported(self.structure, self.supports, "StaticProblem.supports"))
        if self.loads is not None and self.load is not None:
            raise ValidationError("StaticProblem.loads", "give load or loads, not both")
        for name, given in (("load", "loads" if self.loads is not None else "load"), ("prescribed", "prescribed"),
                            ("dead_load", "dead_load")):
            v = getattr(self, given)
            if isinstance(v, Mapping):
                v = node_vectors(self.structure, v, f"StaticProblem.{given}")
            object.__setattr__(self, name, v)
        # applied: the fields now hold arrays and the supported structure (so dataclasses.replace works)
        object.__setattr__(self, "supports", ())
        object.__setattr__(self, "loads", None)

    # ------------------------------------------------------------------ maps
    @property
    def assembler(self) -> Assembler:
        """Assembler whose free DOFs are the unknowns u (supports and prescribed DOFs removed)."""
        return self._asm  # type: ignore[attr-defined,no-any-return]

    @property
    def n_free(self) -> int:
        return int(self.assembler.free_dofs.size)

    def positions(self, u: FloatArray, lam: float) -> FloatArray:
        x = self._x0_flat + lam * self._prescribed_flat
        x[self.assembler.free_dofs] += u
        return x.reshape(self.x0.shape)

    def displacement(self, u: FloatArray, lam: float) -> FloatArray:
        """U = x − the structure's nodes, summed from its parts (no cancellation against the coordinates)."""
        d = self._offset_flat + lam * self._prescribed_flat
        d[self.assembler.free_dofs] += u
        return d.reshape(self.x0.shape)

    # the problem is frozen: what the path's every evaluation needs is computed once (read-only views)
    @cached_property
    def _x0_flat(self) -> FloatArray:
        return _frozen(self.x0.ravel())

    @cached_property
    def _prescribed_flat(self) -> FloatArray:
        return _frozen(self.prescribed.ravel())

    @cached_property
    def _offset_flat(self) -> FloatArray:
        return _frozen((self.x0 - self.structure.nodes).ravel())

    @cached_property
    def has_prescribed(self) -> bool:
        return bool(np.any(self.prescribed))

    @cached_property
    def f_ref(self) -> FloatArray:
        return _frozen(self.load.ravel()[self.assembler.free_dofs])

    @cached_property
    def f_dead(self) -> FloatArray:
        """The dead load on the unknowns [N] (zeros without one)."""
        return _frozen(self.dead_load.ravel()[self.assembler.free_dofs])

    @cached_property
    def has_dead_load(self) -> bool:
        return bool(np.any(self.dead_load != 0))

    # ------------------------------------------------------------------ residual and derivatives
    def unknown_index(self, node: int, axis: int | str) -> int:
        """Index into the unknowns u of the DOF of ``node`` along ``axis`` (a ValidationError when it is held)."""
        from .events import axis_index

        s = self.structure
        if not isinstance(node, (int, np.integer)) or not 0 <= node < s.n_nodes:
            raise ValidationError("DisplacementControl.node", f"must be a node index 0..{s.n_nodes - 1}, got {node!r}")
        a = axis_index(axis, s.dim, "DisplacementControl.axis")
        hit = np.flatnonzero(self.assembler.free_dofs == int(node) * s.dim + a)
        if not hit.size:
            raise ValidationError("DisplacementControl", f"node {node} is held along {'xyz'[a]} (a support or a "
                                                         "prescribed DOF): it cannot be the controlled DOF")
        return int(hit[0])

    def residual(self, u: FloatArray, lam: float, law_state: FloatArray | None = None
                 ) -> tuple[FloatArray, FloatArray, MemberState]:
        """R(u, λ), the full internal force vector, and the member state (laws from the committed
        ``law_state``; the member state carries the trial one)."""
        asm = self.assembler
        x = self.positions(u, lam)
        st = asm.member_state(x, displacement=self.displacement(u, lam), law_state=law_state, rest=self.rest_at(lam))
        f = asm.internal_force(x, st).ravel()
        r = f[asm.free_dofs] - lam * self.f_ref
        return (r - self.f_dead if self.has_dead_load else r), f, st

    def tangent(self, u: FloatArray, lam: float, st: MemberState, dense: bool = False
                ) -> tuple[sp.csr_matrix | FloatArray, FloatArray]:
        """K_ff and q = f_ref − K_fp d_ref (so that dR = K_ff du − q dλ); K_ff as a dense array with ``dense``
        (for a system small enough to be factorized densely)."""
        asm = self.assembler
        x = self.positions(u, lam)
        blocks = asm.tangent_blocks(st)
        K = (asm.tangent_stiffness_dense if dense else asm.tangent_stiffness)(x, reduced=True, state=st,
                                                                            blocks=blocks)
        return K, self.load_derivative(x, lam, st, blocks)

    def load_derivative(self, x: FloatArray, lam: float, st: MemberState, blocks: FloatArray) -> FloatArray:
        """q = f_ref − K_fp d_ref (− the actuation's ∂f/∂λ) at positions x, member state ``st`` and its member
        blocks: dR = K_ff du − q dλ."""
        asm = self.assembler
        q = self.f_ref.copy()
        if self.has_prescribed:
            q -= asm.tangent_matvec(x, self.prescribed, state=st, blocks=blocks).ravel()[asm.free_dofs]
        rest = self.rest_at(lam)
        if self.actuation is not None and rest is not None:  # ∂t/∂λ = −k_eff (l/l̄) dl̄/dλ, a law of the strain
            length, rate = st.length, self.structure.rest_length * self.actuation
            eff = rest if st.rest is None else st.rest  # over pulleys with friction: the slid rest lengths
            if asm.clusters is not None:  # a cluster's strain: its total length and its total change of l̄
                length, rate = asm.clusters.pool(length, eff), asm.clusters.pool(rate, eff)
            dt = -st.k_eff * (length / eff) * rate
            for run in st.slips:  # segments slipping together: τ c_s, τ set by their conserved rest length
                dt[run.members] = run.total_rate() * float(np.sum(rate[run.members]))
            q -= mk.nodal_force(dt, st.direction, self.structure.members, self.structure.n_nodes).ravel()[
                asm.free_dofs]
        return q

    def reactions(self, f_full: FloatArray) -> FloatArray:
        """Internal forces on the held DOFs (supports and prescribed), shape (n_nodes, dim), zero elsewhere."""
        r = f_full.reshape(self.x0.shape).copy()
        r.ravel()[self.assembler.free_dofs] = 0.0
        return r


def _frozen(a: FloatArray) -> FloatArray:
    """A read-only copy (a cached array that no caller may change in place)."""
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out
