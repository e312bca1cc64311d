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
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ..assembly import Assembler, MemberState
from ..errors import ValidationError
from ..loading import NodeRef, gravity_force, node_vectors, supported
from ..structure import Structure

__all__ = ["StaticProblem"]

FloatArray = NDArray[np.float64]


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
    supports: Iterable[NodeRef] | Mapping[str, Any] = ()
    loads: Mapping[NodeRef, Any] | None = None
    dead_load: FloatArray = None  # type: ignore[assignment]
    gravity: Any = None
    law_state: FloatArray | None = None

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
        if np.any(pres & s.fixed):
            i = np.argwhere(pres & s.fixed)[0]
            raise ValidationError("StaticProblem.prescribed", "DOF is already fixed by a support", tuple(i))
        if np.any((self.load != 0) & (s.fixed | pres)):
            i = np.argwhere((self.load != 0) & (s.fixed | pres))[0]
            raise ValidationError("StaticProblem.load", "load on a fixed or prescribed DOF", tuple(i))
        if np.any((self.dead_load != 0) & (s.fixed | pres)):
            i = np.argwhere((self.dead_load != 0) & (s.fixed | pres))[0]
            raise ValidationError("StaticProblem.dead_load", "dead load on a fixed or prescribed DOF", tuple(i))
        if not (np.any(self.load != 0) or np.any(pres)):
            raise ValidationError("StaticProblem", "give a non-zero load or prescribed displacement pattern")
        if self.gravity is not None:
            weight = np.where(pres, 0.0, gravity_force(s, self.gravity))
            dead = self.dead_load + weight
            dead.setflags(write=False)
            object.__setattr__(self, "dead_load", dead)
            object.__setattr__(self, "gravity", None)  # applied: in the dead load (so dataclasses.replace works)
        held = s.replace(fixed=s.fixed | pres)
        object.__setattr__(self, "_asm", Assembler(held))
        if self.law_state is not None:
            ls = np.array(self.law_state, dtype=np.float64)
            if ls.shape != (s.n_members,) or not np.all(np.isfinite(ls)):
                raise ValidationError("StaticProblem.law_state", f"expected {s.n_members} finite numbers")
            ls.setflags(write=False)
            object.__setattr__(self, "law_state", ls)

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
        x = self.x0.ravel() + lam * self.prescribed.ravel()
        x[self.assembler.free_dofs] += u
        return x.reshape(self.x0.shape)

    def displacement(self, u: FloatArray, lam: float) -> FloatArray:
        """U = x − the structure's nodes, summed from its parts (no cancellation against the coordinates)."""
        d = (self.x0 - self.structure.nodes).ravel() + lam * self.prescribed.ravel()
        d[self.assembler.free_dofs] += u
        return d.reshape(self.x0.shape)

    @property
    def f_ref(self) -> FloatArray:
        return self.load.ravel()[self.assembler.free_dofs]

    @property
    def f_dead(self) -> FloatArray:
        """The dead load on the unknowns [N] (zeros without one)."""
        return self.dead_load.ravel()[self.assembler.free_dofs]

    @property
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
        st = asm.member_state(x, displacement=self.displacement(u, lam), law_state=law_state)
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
        K = (asm.tangent_stiffness_dense if dense else asm.tangent_stiffness)(x, reduced=True, blocks=blocks)
        q = self.f_ref.copy()
        if np.any(self.prescribed):
            q -= asm.tangent_matvec(x, self.prescribed, blocks=blocks).ravel()[asm.free_dofs]
        return K, q

    def reactions(self, f_full: FloatArray) -> FloatArray:
        """Internal forces on the held DOFs (supports and prescribed), shape (n_nodes, dim), zero elsewhere."""
        r = f_full.reshape(self.x0.shape).copy()
        r.ravel()[self.assembler.free_dofs] = 0.0
        return r
