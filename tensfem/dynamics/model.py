"""The dynamic model: the statics' member kernels and laws, driven by the lumped mass (docs/physics.md §1, §4).

A :class:`TrussModel` turns positions into member states (lengths, directions, axial forces through each member's
law, tangents) and from them into nodal forces with :func:`tensfem.members.nodal_force` — the very routine the
static solver uses. Bars, cables, yielding cables and the chain's tabulated t-prism springs are all members with
a law (:mod:`tensfem.laws`); the 1D chain is a 1D structure whose springs carry the tabulated law. The tangent is
assembled only for the stable-time-step estimate, never inside the time loop.

Laws with an internal state (yielding cables) take it as an explicit argument: :meth:`TrussModel.accelerate`
returns the trial state of the evaluation, which an explicit run commits at every force evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .. import members as mk
from ..assembly import Assembler, MemberState
from ..errors import ValidationError
from ..loading import gravity_force
from ..structure import Structure
from .devices import Damping, Ground, Striker
from .drives import Actuator, Motion, TimedLoad, deviation, kink_work

__all__ = ["TrussModel"]

FloatArray = NDArray[np.float64]


class TrussModel:
    """Lumped masses joined by members with any law, with an optional constant external load, gravity, damping
    and a ground (:mod:`.devices`).

    Parameters
    ----------
    structure : Structure
        Every free degree of freedom needs mass.
    external_force : (n_nodes, dim) array, optional
        Constant external load f_ext [N] (zero on fixed DOFs).
    damping : Damping, optional
        Mass- and stiffness-proportional (Rayleigh) damping and member dashpots, integrated in the velocity stage
        of every step (docs/physics.md §13).
    gravity : (dim,) vector [m/s²], optional
        Adds the weight m g of every node to the external load.
    ground : Ground, optional
        A penalty half-space with regularised friction.
    timed_loads : TimedLoad sequence, optional
        Force patterns times a factor of time (:mod:`.drives`), added to the constant load at every kick.
    actuators : Actuator sequence, optional
        Members whose rest length is l̄₀ φ(t) (one actuator per member).
    motions : Motion sequence, optional
        Prescribed motions in time: their DOFs are held and moved to X + φ(t) d at every drift.
    strikers : Striker sequence, optional
        Rigid strikers (nodes of the structure, :func:`~tensfem.dynamics.devices.with_striker`) pushing on sets of
        nodes with penalty contact.

    A model with timed loads, actuators or motions is *driven*: its forces depend on time, and its member quantities are
    those at the model's clock (:meth:`set_time`; the steppers and ``simulate`` keep it at the state they look at).
    """

    def __init__(self, structure: Structure, external_force: ArrayLike | None = None, *,
                 damping: Damping | None = None, gravity: ArrayLike | None = None,
                 ground: Ground | None = None, timed_loads: Sequence[TimedLoad] = (),
                 actuators: Sequence[Actuator] = (), strikers: Sequence[Striker] = (),
                 motions: Sequence[Motion] = ()) -> None:
        n, d = structure.n_nodes, structure.dim
        self.motions = tuple(motions)
        self.moved = self._moved(structure)
        if self.motions:  # the moved DOFs are held (their drivers move them): the model's structure holds them
            structure = structure.replace(fixed=structure.fixed | self.moved)
        self.structure = structure
        self.assembler = Assembler(structure)
        self.shape = (n, d)
        free = ~structure.fixed
        massless = free.any(axis=1) & (structure.node_mass <= 0)
        if massless.any():
            i = int(np.flatnonzero(massless)[0])
            raise ValidationError("Structure.node_mass", f"node {i} has free degrees of freedom but no mass; "
                                  "give it a mass or fix it (an explicit run needs mass on every free DOF)", i)
        m = np.where(structure.node_mass > 0, structure.node_mass, 1.0)
        tiny = free.any(axis=1) & (m < np.finfo(float).tiny)  # a subnormal mass: 1/m overflows
        if tiny.any():
            i = int(np.flatnonzero(tiny)[0])
            raise ValidationError("Structure.node_mass", f"node {i}'s mass {float(m[i])!r} kg is too small for an "
                                  "explicit run (its inverse overflows); give it at least 2.3e-308 kg or fix it", i)
        self.inv_mass: FloatArray = np.where(free, 1.0 / m[:, None], 0.0)
        if external_force is None:
            self.f_ext: FloatArray = np.zeros((n, d))
        else:
            fe = np.array(external_force, dtype=np.float64)
            if fe.shape != (n, d) or not np.all(np.isfinite(fe)):
                raise ValidationError("external_force", f"expected finite values of shape {(n, d)}")
            self.f_ext = np.where(free, fe, 0.0)
        self.gravity = None if gravity is None else np.asarray(gravity, dtype=np.float64).ravel()
        if self.gravity is not None:
            self.f_ext = self.f_ext + gravity_force(structure, self.gravity)
        self.damping = damping if damping is not None and damping.active else None
        self._dashpot = (self.damping.dashpots(structure.n_members) if self.damping is not None
                         else np.zeros(structure.n_members))
        self._check_cluster_damping(structure)
        if ground is not None:
            ground.check_dim(d)
        self.ground = ground
        for st in strikers:
            st.check(n, d)
        self.strikers = tuple(strikers)
        self.timed_loads = tuple(self._timed(tl, free) for tl in timed_loads)
        self.actuators = tuple(actuators)
        self._check_actuators()
        self._clock = 0.0
        self._members = structure.members
        self._rest = structure.rest_length
        self._free = free
        self._ref_sign = np.sign(structure.nodes[self._members[:, 1], 0] - structure.nodes[self._members[:, 0], 0])

    @property
    def has_law_state(self) -> bool:
        """True when some member law has an internal state (yielding cables), or a cluster's pulleys friction."""
        return self.assembler.has_state

    def initial_law_state(self) -> FloatArray:
        return self.assembler.initial_law_state

    # ---------------------------------------------------------------- drives
    def _moved(self, structure: Structure) -> NDArray[np.bool_]:
        shape = (structure.n_nodes, structure.dim)
        moved = np.zeros(shape, dtype=bool)
        for mo in self.motions:
            disp = np.asarray(mo.displacement)
            if disp.shape != shape:
                raise ValidationError("Motion.displacement", f"expected shape {shape}, got {disp.shape}")
            if np.any((disp != 0) & (structure.fixed | moved)):
                raise ValidationError("Motion.displacement", "moves a DOF that is fixed or moved by another motion")
            moved |= disp != 0
        return moved

    def _timed(self, tl: TimedLoad, free: NDArray[np.bool_]) -> TimedLoad:
        f = np.asarray(tl.force)
        if f.shape != self.shape:
            raise ValidationError("TimedLoad.force", f"expected shape {self.shape}, got {f.shape}")
        return TimedLoad(np.where(free, f, 0.0), tl.factor)

    def _check_cluster_damping(self, structure: Structure) -> None:
        """β K_m and member dashpots act member by member: not on a clustered cable, whose segments' stretch rates
        are not its material's (docs/physics.md §15)."""
        c = structure.cluster_map
        if c is None or self.damping is None:
            return
        if self.damping.stiffness > 0 or np.any(self._dashpot[c.members] > 0):
            raise ValidationError("Damping", "stiffness damping and member dashpots do not act on clustered cables "
                                             "yet; use mass damping, or damp members outside the clusters")

    def _check_actuators(self) -> None:
        s = self.structure
        seen = np.zeros(s.n_members, dtype=bool)
        for a in self.actuators:
            m = np.asarray(a.members)
            if np.any((m < 0) | (m >= s.n_members)):
                raise ValidationError("Actuator.members", f"member index out of range 0..{s.n_members - 1}")
            if np.any(seen[m]):
                raise ValidationError("Actuator.members", f"member {int(m[seen[m]][0])} has two actuators")
            if any(s.laws[i].has_state for i in np.unique(s.law[m])):
                raise ValidationError("Actuator.members", "members of a yielding law cannot be actuated (their "
                                                          "force is not a function of the strain alone)")
            seen[m] = True

    @property
    def is_driven(self) -> bool:
        """True with timed loads, actuators or prescribed motions: the forces depend on time."""
        return bool(self.timed_loads or self.actuators or self.motions)

    def place(self, x: FloatArray, v: FloatArray, t: float) -> None:
        """Put the moved DOFs where their motions have them at time t (positions and velocities, in place)."""
        X = self.structure.nodes
        for mo in self.motions:
            d = np.asarray(mo.displacement)
            on = d != 0
            x[on] = X[on] + mo.factor(t) * d[on]
            v[on] = mo.factor.rate(t) * d[on]

    def set_time(self, t: float) -> None:
        """The time at which member quantities and loads are evaluated when no time is given."""
        self._clock = float(t)

    def rest_at(self, t: float | None = None) -> FloatArray | None:
        """The rest lengths at time t under the actuators (None without any: the structure's)."""
        if not self.actuators:
            return None
        tt = self._clock if t is None else t
        rest = self._rest.copy()
        for a in self.actuators:
            m = np.asarray(a.members)
            rest[m] = self._rest[m] * a.factor(tt)
        if np.any(rest <= 0):
            raise ValidationError("Actuator", f"a rest length reaches zero at t = {tt:.6g} s")
        return rest

    def f_ext_at(self, t: float | None = None) -> FloatArray:
        """The external load at time t: the constant part plus every timed load [N]."""
        if not self.timed_loads:
            return self.f_ext
        tt = self._clock if t is None else t
        f = self.f_ext.copy()
        for tl in self.timed_loads:
            f += tl.factor(tt) * np.asarray(tl.force)
        return f

    def drive_rate(self, x: FloatArray, x_ref: FloatArray, law_state: FloatArray, t: float) -> float:
        """∂E/∂t at (x, t) [W]: −φ'(t) F·(x − x_ref) of the timed loads, plus Σ (∂U/∂l̄) l̄'(t) of the actuated
        members, ∂U/∂l̄ = U/l̄ − t_axial l/l̄ for a law of the strain alone (:meth:`drive_terms`)."""
        return self.drive_terms(x, x_ref, law_state, t)[0]

    def drive_terms(self, x: FloatArray, x_ref: FloatArray, law_state: FloatArray, t: float
                    ) -> tuple[float, FloatArray]:
        """∂E/∂t at (x, t) [W] and what each drive's φ'(t) multiplies in it, G_d: −F·(x − x_ref) of a timed load,
        f_int·d of a motion, Σ (∂U/∂l̄) l̄⁰ of an actuator's members (in that order; :meth:`kink_work`)."""
        rate = 0.0
        g = np.zeros(len(self.timed_loads) + len(self.motions) + len(self.actuators))
        for j, tl in enumerate(self.timed_loads):  # each dot product summed in order, as the fused kernel sums it
            dot = float(np.add.accumulate((np.asarray(tl.force) * (x - x_ref)).ravel())[-1])
            rate -= tl.factor.rate(t) * dot
            g[j] = -dot
        if not (self.motions or self.actuators):
            return rate, g
        rest = self.rest_at(t)
        st = self.assembler.member_state(x, law_state=law_state, rest=rest)
        j = len(self.timed_loads)
        if self.motions:  # the drivers' power f_int·v on the moved DOFs
            f_int = mk.nodal_force(st.force, st.direction, self._members, self.shape[0])
            for mo in self.motions:  # each dot product summed in order, as the fused kernel sums it
                d = np.asarray(mo.displacement)
                g[j] = float(np.add.accumulate((f_int * d).ravel())[-1])
                rate += mo.factor.rate(t) * g[j]
                j += 1
        if rest is not None:
            u = self.assembler.member_energy(x, st, rest=rest)
            eff = rest if st.rest is None else st.rest  # over pulleys with friction: less what slid out, plus in
            c = self.assembler.clusters  # a segment's ratio l/l̄ is its cluster's, L_c/l̄_c
            length = st.length if c is None else c.pool(st.length, eff)
            du = u / eff - st.force * length / eff  # ∂U/∂l̄ at the slid lengths held: their change is friction's
            for a in self.actuators:  # each sum in the members' order, as the fused kernel sums it
                m = np.asarray(a.members)
                terms = du[m] * self._rest[m]
                g[j] = float(np.add.accumulate(terms)[-1] if terms.size else 0.0)
                rate += g[j] * a.factor.rate(t)
                j += 1
        return rate, g

    def kink_work(self, driven: float, t0: float, t1: float, g0: FloatArray, g1: FloatArray) -> float:
        """``driven`` plus what the trapezoidal rule missed of each drive's ∫ φ' G dt over the step [t0, t1] across
        its table's knots (:func:`~tensfem.dynamics.drives.kink_work`; G from :meth:`drive_terms` at both ends),
        drive by drive in :meth:`drive_terms`' order, as the fused kernel adds them."""
        factors = [*(d.factor for d in self.timed_loads), *(d.factor for d in self.motions),
                   *(d.factor for d in self.actuators)]
        for j, factor in enumerate(factors):
            driven = driven + kink_work(factor, t0, t1, float(g0[j]), float(g1[j]))
        return driven

    # ---------------------------------------------------------------- member quantities
    def member_state(self, x: FloatArray, law_state: FloatArray | None = None, t: float | None = None
                     ) -> MemberState:
        """Member lengths, directions, forces and tangents at x (at time t, or the model's clock, when driven)."""
        return self.assembler.member_state(x, law_state=law_state, rest=self.rest_at(t))

    def member_energy(self, x: FloatArray, st: MemberState | None = None) -> FloatArray:
        """Stored elastic energy of each member [J] (at the model's clock when actuated)."""
        s = self.member_state(x) if st is None else st
        return self.assembler.member_energy(x, s, rest=self.rest_at())

    def dissipated_energy(self, st: MemberState) -> float:
        """Work dissipated so far by all members [J]."""
        return float(self.assembler.dissipated_energy(st).sum())

    def strain(self, x: FloatArray, st: MemberState | None = None) -> FloatArray:
        """Engineering strain (l − l̄)/l̄ of every member (negative in compression)."""
        s = self.member_state(x) if st is None else st
        rest = self.rest_at() if s.rest is None else s.rest
        return s.stretch / (self._rest if rest is None else rest)

    def squared_lengths(self, x: FloatArray) -> FloatArray:
        """Squared member lengths l² [m²] (the strain peak's running maximum is kept in these)."""
        return mk.squared_lengths(x, self._members)

    def strain_of_squared(self, sq: FloatArray) -> FloatArray:
        """The strain (l − l̄)/l̄ of members of squared length ``sq``: the operations of :meth:`strain`."""
        return (np.sqrt(sq) - self._rest) / self._rest

    def check_state(self, x: FloatArray, st: MemberState | None = None) -> str | None:
        """A reason to stop the run at state x (None: carry on): a member crushed to zero length or, in 1D,
        its two nodes crossed. ``st``: the member state at x when the caller has it (its lengths are used)."""
        if x.shape[1] == 1:
            d = mk.member_vectors(x, self._members)
            bad = np.flatnonzero(d[:, 0] * self._ref_sign <= 0)
        else:
            length = self.member_state(x).length if st is None else st.length
            bad = np.flatnonzero(length <= 1e-9 * self._rest)
        if bad.size:
            i = int(bad[0])
            a, b = (int(v) for v in self._members[i])
            return f"nodes {a} and {b} met or crossed (member {i} crushed to zero length)"
        return None

    # ---------------------------------------------------------------- forces and energies
    def accelerate(self, x: FloatArray, law_state: FloatArray | None = None, t: float | None = None
                   ) -> tuple[FloatArray, FloatArray]:
        """Accelerations M⁻¹ (f_ext − f_int) (zero on fixed DOFs) and the laws' trial state at x (at time t when
        the model is driven)."""
        st = self.member_state(x, law_state, t)
        f = mk.nodal_force(st.force, st.direction, self._members, self.shape[0])
        if self.ground is not None:
            f = f - self.ground.force(x)
        for sk in self.strikers:
            f = f - sk.forces(x)
        return self.inv_mass * np.where(self._free, self.f_ext_at(t) - f, 0.0), st.law_state

    def force(self, x: FloatArray, law_state: FloatArray | None = None) -> FloatArray:
        """Total nodal force f_ext − f_int [N], zero on fixed DOFs, shape (n_nodes, dim)."""
        st = self.member_state(x, law_state)
        f = self.f_ext_at() - mk.nodal_force(st.force, st.direction, self._members, self.shape[0])
        if self.ground is not None:
            f = f + self.ground.force(x)
        for sk in self.strikers:
            f = f + sk.forces(x)
        return np.where(self._free, f, 0.0)

    def acceleration(self, x: FloatArray) -> FloatArray:
        """Accelerations of a structure without law state (for scipy's integrators and tests)."""
        return self.inv_mass * self.force(x)

    def kinetic_energy(self, v: FloatArray) -> float:
        """½ Σ m v² of the free DOFs [J] (moved DOFs belong to their massless drivers)."""
        vv = np.where(self.moved, 0.0, v) if self.motions else v
        with np.errstate(over="ignore"):  # a run that blew up: inf, which the energy audit reports by name
            return float(0.5 * np.sum(self.structure.node_mass[:, None] * vv * vv))

    def potential_energy(self, x: FloatArray, x_ref: FloatArray, member_energy: FloatArray | None = None,
                         st: MemberState | None = None) -> float:
        """Stored elastic energy, plus the work dissipated by the laws, plus the potential −f_ext·(x − x_ref) of
        the constant external load (gravity included), plus the ground's penalty energy: with the kinetic energy
        (and the energy the damping removed, which the integrator books), a conserved total."""
        stored, yielded, work, contact = self.energy_parts(x, x_ref, member_energy, st)
        return float(stored + yielded - work) + contact

    def energy_parts(self, x: FloatArray, x_ref: FloatArray, member_energy: FloatArray | None = None,
                     st: MemberState | None = None) -> tuple[float, float, float, float]:
        """The parts of the potential energy [J]: stored elastic energy, work dissipated by the laws (yielding),
        work f_ext·(x − x_ref) of the constant loads (gravity included), and the ground's penalty energy."""
        s = self.member_state(x) if st is None else st
        e = self.member_energy(x, s) if member_energy is None else member_energy
        contact = self.ground.energy(x) if self.ground is not None else 0.0
        for sk in self.strikers:
            contact += sk.energy(x)
        return float(e.sum()), self.dissipated_energy(s), float(np.sum(self.f_ext_at() * (x - x_ref))), contact

    @property
    def dashpots(self) -> FloatArray:
        """The dashpot coefficient c of every member [N·s/m] (zeros without)."""
        return self._dashpot

    def load_energy_scale(self) -> float:
        """The sum of abs(f_ext) (the timed loads at their largest) times the diagonal of the structure's bounding
        box, plus EA l̄ δ² of the actuated members (δ their largest change of rest length), plus the sum of k D² of
        the prescribed motions (D their largest displacement) [J]: the work the loads, actuators and motions could
        do, the energy audit's scale when a run starts at rest with no energy (E0 = 0); zero without any."""
        X, s = self.structure.nodes, self.structure
        size = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0))) if X.size else 0.0
        f64 = np.float64  # numpy floats: a scale past the largest float is inf, not an OverflowError
        with np.errstate(over="ignore", invalid="ignore"):
            loads = f64(np.abs(self.f_ext).sum()) + sum(f64(np.abs(np.asarray(tl.force)).sum()) *
                                                        f64(deviation(tl.factor, 0.0)) for tl in self.timed_loads)
            # an actuator changing rest lengths by a fraction δ against forces up to EA δ does work ≲ EA l̄ δ²
            actuated = sum(f64(np.sum(s.axial_stiffness[np.asarray(a.members)] * s.rest_length[np.asarray(a.members)]))
                           * f64(deviation(a.factor, 1.0)) ** 2 for a in self.actuators)
            # a motion of amplitude D stretches the members by up to D: work ≲ Σ k D²
            moved = sum(f64(np.sum(s.stiffness)) * (f64(np.abs(np.asarray(mo.displacement)).max()) *
                                                    f64(deviation(mo.factor, 0.0))) ** 2 for mo in self.motions)
            return float(loads * size + actuated + moved)

    # ---------------------------------------------------------------- velocity-dependent forces
    @property
    def has_velocity_stage(self) -> bool:
        """True when damping or friction act: each step then has a velocity stage (:mod:`.devices`)."""
        return self.damping is not None or (self.ground is not None and self.ground.friction > 0)

    def _viscosity(self, st: MemberState) -> FloatArray:
        """Each member's viscous coefficient β k_e + c_e [N·s/m], zero where it is slack."""
        beta = self.damping.stiffness if self.damping is not None else 0.0
        return np.where(st.slack, 0.0, beta * np.abs(st.k_eff) + self._dashpot)

    def _member_damping(self, v: FloatArray, c: FloatArray, st: MemberState) -> FloatArray:
        """Nodal damping forces −Σ_e c_e (e·Δv) e of the members (zero on fixed DOFs); e·Δv summed axis by axis, in
        the fused kernel's order."""
        dv, e = mk.member_vectors(v, self._members), st.direction
        rate = dv[:, 0] * e[:, 0]
        for a in range(1, e.shape[1]):
            rate = rate + dv[:, a] * e[:, a]
        return np.where(self._free, -mk.nodal_force(c * rate, e, self._members, self.shape[0]), 0.0)

    def damping_force(self, x: FloatArray, v: FloatArray, law_state: FloatArray | None = None) -> FloatArray:
        """All velocity-dependent forces at (x, v) [N]: −α M v, the members' dashpots and β K_m through the taut
        members, and the ground's friction (for scipy's reference integrators and tests)."""
        st = self.member_state(x, law_state)
        f = self._member_damping(v, self._viscosity(st), st)
        if self.damping is not None and self.damping.mass > 0:
            f = f - self.damping.mass * self.structure.node_mass[:, None] * np.where(self._free, v, 0.0)
        if self.ground is not None and self.ground.friction > 0:
            f = f + np.where(self._free, self.ground.friction_force(x, v), 0.0)
        return f

    def velocity_stage(self, x: FloatArray, v: FloatArray, law_state: FloatArray, tau: float, first: bool
                       ) -> tuple[FloatArray, FloatArray]:
        """The velocities after a time ``tau`` of the damping and friction forces alone at fixed positions, and
        the kinetic energy that removed from each DOF [J]. ``first``: the stage before the symplectic step (mass
        damping last; after it: mass damping first, so that the whole step is a symmetric composition)."""
        before = self._dof_kinetic(v)
        parts = [self._stage_mass, self._stage_members, self._stage_friction]
        for part in (parts[::-1] if first else parts):
            v = part(x, v, law_state, tau)
        return v, before - self._dof_kinetic(v)

    def _dof_kinetic(self, v: FloatArray) -> FloatArray:
        """½ m v² of every DOF (the fused kernel's operations, in its order)."""
        return 0.5 * self._dof_mass * v * v

    @cached_property
    def _dof_mass(self) -> FloatArray:
        return np.repeat(self.structure.node_mass[:, None], self.shape[1], axis=1)

    def _stage_mass(self, x: FloatArray, v: FloatArray, law_state: FloatArray, tau: float) -> FloatArray:
        if self.damping is None or self.damping.mass == 0:
            return v
        return v * math.exp(-self.damping.mass * tau)  # exact: v' = −α v

    def _stage_members(self, x: FloatArray, v: FloatArray, law_state: FloatArray, tau: float) -> FloatArray:
        """Heun's rule on v' = −M⁻¹ C(x) v (second order; stable for τ λ_max(M⁻¹C) ≤ 2)."""
        if self.damping is None or not (self.damping.stiffness > 0 or np.any(self._dashpot > 0)):
            return v
        st = self.member_state(x, law_state)
        c = self._viscosity(st)
        a0 = self.inv_mass * self._member_damping(v, c, st)
        a1 = self.inv_mass * self._member_damping(v + tau * a0, c, st)
        return v + (0.5 * tau) * (a0 + a1)

    def _stage_friction(self, x: FloatArray, v: FloatArray, law_state: FloatArray, tau: float) -> FloatArray:
        """Each node's tangential velocity divided by 1 + τ μ f_n / (m √(|v_t|² + v_reg²)): implicit Euler on the
        friction law with its rate frozen over the stage (first order; never reverses the sliding, stable for any
        τ; only +, ×, ÷ and √, so the fused kernel repeats it bit for bit)."""
        g = self.ground
        if g is None or g.friction == 0:
            return v
        n = g.unit_normal
        fn = g.stiffness * g.depth(x)
        vn = v[:, 0] * n[0]
        for a in range(1, n.size):
            vn = vn + v[:, a] * n[a]
        vt = v - vn[:, None] * n[None, :]
        ss = vt[:, 0] * vt[:, 0]
        for a in range(1, n.size):
            ss = ss + vt[:, a] * vt[:, a]
        speed = np.sqrt(ss + g.regularization * g.regularization)
        m = np.where(self.structure.node_mass > 0, self.structure.node_mass, 1.0)
        factor = 1.0 / (1.0 + tau * g.friction * fn / (m * speed))
        return np.where(self._free, vn[:, None] * n[None, :] + factor[:, None] * vt, 0.0)

    def velocity_stage_rate(self, x: FloatArray) -> float:
        """Upper bound of λ_max(M⁻¹ C) of the member dashpots and β K_m with every member at its stiffest
        [1/s] (the velocity stage's Heun rule is stable for h/2 · this ≤ 2)."""
        if self.damping is None:
            return 0.0
        st = self.stiffest_state(x)
        c = self.damping.stiffness * np.abs(st.k_eff) + self._dashpot
        ca, cb = self._gershgorin_weights
        a, b = self._members[:, 0], self._members[:, 1]
        n = self.shape[0]
        row = np.bincount(a, c * ca, n) + np.bincount(b, c * cb, n)
        return float(max(row.max(initial=0.0), 0.0))

    # ---------------------------------------------------------------- stiffness bounds
    def stiffest_state(self, x: FloatArray) -> MemberState:
        """Member state with every member at the largest tangent its law can reach and no stress (all cables
        taut, the chain law at its steepest). Its highest frequency bounds the linearised frequencies of every
        state reached without large geometric stiffness."""
        length, direction = mk.kinematics(x, self._members)
        k = self.assembler.laws.max_tangent(self._rest, self.structure.stiffness)
        zero = np.zeros_like(length)
        return MemberState(length, direction, k, zero, zero, zero)

    def omega_bound(self, x: FloatArray, st: MemberState | None = None) -> float:
        """Upper bound of the highest natural frequency [rad/s] by block Gershgorin on M^-1/2 K M^-1/2."""
        st = self.member_state(x) if st is None else st
        norm = np.maximum(np.abs(st.k_eff), np.abs(st.force) / st.length)  # spectral norm of k_m
        ca, cb = self._gershgorin_weights
        a, b = self._members[:, 0], self._members[:, 1]
        n = self.shape[0]
        row = np.bincount(a, norm * ca, n) + np.bincount(b, norm * cb, n)
        return float(np.sqrt(max(row.max(initial=0.0), 0.0)))

    @cached_property
    def _gershgorin_weights(self) -> tuple[FloatArray, FloatArray]:
        """Each member's weights in the Gershgorin rows of its two ends (the masses and supports do not change
        during a run; computed once): (1/m_a + 1/√(m_a m_b)) at end a, zero where an end is held."""
        m = np.maximum(self.structure.node_mass, 1e-300)
        a, b = self._members[:, 0], self._members[:, 1]
        fa, fb = ~self.structure.fixed[a].all(axis=1), ~self.structure.fixed[b].all(axis=1)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # held massless ends: weight 0
            wa = np.where(fa, 1 / m[a] + np.where(fb, 1 / np.sqrt(m[a] * m[b]), 0.0), 0.0)
            wb = np.where(fb, 1 / m[b] + np.where(fa, 1 / np.sqrt(m[a] * m[b]), 0.0), 0.0)
        return wa, wb

    def tangent(self, x: FloatArray, st: MemberState | None = None) -> sp.csr_matrix:
        """Reduced tangent (free DOFs) at x, for the time-step estimate only."""
        st = self.member_state(x) if st is None else st
        return self.assembler.tangent_stiffness(x, reduced=True, state=st)

    @cached_property
    def free_mass(self) -> FloatArray:
        return np.repeat(self.structure.node_mass, self.shape[1])[self.assembler.free_dofs]
