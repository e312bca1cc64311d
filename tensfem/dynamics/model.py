"""Dynamic models: the same member kernels as the statics, driven by the lumped mass (PHYSICS.md §1, §4).

A model turns positions into member states (lengths, directions, axial forces, effective stiffness) and from
them into nodal forces with :func:`tensfem.members.nodal_force` — the very routine the static solver uses.
:class:`TrussModel` uses the linear bar / unilateral cable law of :mod:`tensfem.members`; :class:`ChainModel`
uses a tabulated compression-only law (:class:`tensfem.laws.TabulatedLaw`) for the 1D chain. The tangent is
assembled only for the stable-time-step estimate, never inside the time loop.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .. import members as mk
from ..assembly import Assembler, MemberState
from ..errors import ValidationError
from ..laws import TabulatedLaw
from ..structure import Structure

__all__ = ["ChainModel", "Model", "TrussModel"]

FloatArray = NDArray[np.float64]


class Model:
    """Base class: lumped mass, constant external load, energies, force, stiffness bounds."""

    structure: Structure
    assembler: Assembler

    def __init__(self, structure: Structure, external_force: ArrayLike | None = None) -> None:
        self.structure = structure
        self.assembler = Assembler(structure)
        n, d = structure.n_nodes, structure.dim
        self.shape = (n, d)
        free = ~structure.fixed
        massless = free.any(axis=1) & (structure.node_mass <= 0)
        if massless.any():
            i = int(np.flatnonzero(massless)[0])
            raise ValidationError("Structure.node_mass", f"node {i} has free degrees of freedom but no mass; "
                                  "give it a mass or fix it (an explicit run needs mass on every free DOF)", i)
        m = np.where(structure.node_mass > 0, structure.node_mass, 1.0)
        self.inv_mass: FloatArray = np.where(free, 1.0 / m[:, None], 0.0)
        if external_force is None:
            self.f_ext: FloatArray = np.zeros((n, d))
        else:
            fe = np.array(external_force, dtype=np.float64)
            if fe.shape != (n, d) or not np.all(np.isfinite(fe)):
                raise ValidationError("external_force", f"expected finite values of shape {(n, d)}")
            self.f_ext = np.where(free, fe, 0.0)
        self._members = structure.members
        self._rest = structure.rest_length
        self._free = free

    # ---------------------------------------------------------------- per model
    def member_state(self, x: FloatArray) -> MemberState:
        raise NotImplementedError

    def member_energy(self, x: FloatArray, st: MemberState | None = None) -> FloatArray:
        raise NotImplementedError

    def strain(self, x: FloatArray, st: MemberState | None = None) -> FloatArray:
        """Engineering strain (l − l̄)/l̄ of every member (negative in compression)."""
        length = self.member_state(x).length if st is None else st.length
        return (length - self._rest) / self._rest

    def check_state(self, x: FloatArray) -> str | None:
        """A reason to stop the run at state x (None: carry on)."""
        return None

    # ---------------------------------------------------------------- shared
    def force(self, x: FloatArray) -> FloatArray:
        """Total nodal force f_ext − f_int [N], zero on fixed DOFs, shape (n_nodes, dim)."""
        st = self.member_state(x)
        return np.where(self._free, self.f_ext - mk.nodal_force(st.force, st.direction, self._members,
                                                                 self.shape[0]), 0.0)

    def acceleration(self, x: FloatArray) -> FloatArray:
        return self.inv_mass * self.force(x)

    def kinetic_energy(self, v: FloatArray) -> float:
        return float(0.5 * np.sum(self.structure.node_mass[:, None] * v * v))

    def potential_energy(self, x: FloatArray, x_ref: FloatArray, member_energy: FloatArray | None = None) -> float:
        """Elastic energy plus the potential −f_ext·(x − x_ref) of the constant external load."""
        e = self.member_energy(x) if member_energy is None else member_energy
        return float(e.sum() - np.sum(self.f_ext * (x - x_ref)))

    def stiffest_state(self, x: FloatArray) -> MemberState:
        """Member state with every member at the largest stiffness its law can reach and no stress: the
        material tangent with all cables taut (truss) or the law's steepest slope (chain). Its highest frequency
        bounds the linearised frequencies of every state reached without large geometric stiffness."""
        raise NotImplementedError

    def omega_bound(self, x: FloatArray, st: MemberState | None = None) -> float:
        """Upper bound of the highest natural frequency [rad/s] by block Gershgorin on M^-1/2 K M^-1/2."""
        st = self.member_state(x) if st is None else st
        norm = np.maximum(np.abs(st.k_eff), np.abs(st.force) / st.length)  # spectral norm of k_m
        m = np.maximum(self.structure.node_mass, 1e-300)
        a, b = self._members[:, 0], self._members[:, 1]
        fa, fb = ~self.structure.fixed[a].all(axis=1), ~self.structure.fixed[b].all(axis=1)
        n = self.shape[0]
        row = (np.bincount(a, norm * (1 / m[a] + fb / np.sqrt(m[a] * m[b])) * fa, n)
               + np.bincount(b, norm * (1 / m[b] + fa / np.sqrt(m[a] * m[b])) * fb, n))
        return float(np.sqrt(max(row.max(initial=0.0), 0.0)))

    def tangent(self, x: FloatArray, st: MemberState | None = None) -> sp.csr_matrix:
        """Reduced tangent (free DOFs) at x, for the time-step estimate only."""
        st = self.member_state(x) if st is None else st
        return self.assembler.tangent_stiffness(x, reduced=True, state=st)

    @cached_property
    def free_mass(self) -> FloatArray:
        return np.repeat(self.structure.node_mass, self.shape[1])[self.assembler.free_dofs]


class TrussModel(Model):
    """Bars and unilateral cables with the linear law t = k̃ (l − l̄) (paper eq. 9)."""

    def member_state(self, x: FloatArray) -> MemberState:
        return self.assembler.member_state(x)

    def member_energy(self, x: FloatArray, st: MemberState | None = None) -> FloatArray:
        s = self.member_state(x) if st is None else st
        return mk.elastic_energy(s.length, self._rest, s.k_eff)

    def stiffest_state(self, x: FloatArray) -> MemberState:
        length, direction = mk.kinematics(x, self._members)
        return MemberState(length, direction, self.structure.stiffness.copy(), np.zeros_like(length))


class ChainModel(Model):
    """Discs (masses) joined by massless springs with a tabulated compression-only law (PHYSICS.md §4).

    The member "strain" reported by :meth:`compressive_strain` is ε = (l̄ − l)/l̄ (positive in compression), the
    variable of the law and of the paper's wave plots.
    """

    def __init__(self, structure: Structure, law: TabulatedLaw, external_force: ArrayLike | None = None) -> None:
        super().__init__(structure, external_force)
        self.law = law

    def compressive_strain(self, length: FloatArray) -> FloatArray:
        return (self._rest - length) / self._rest

    def member_state(self, x: FloatArray) -> MemberState:
        length, direction = mk.kinematics(x, self._members)
        eps = self.compressive_strain(length)
        return MemberState(length, direction, self.law.tangent(eps) / self._rest, -self.law(eps))

    def member_energy(self, x: FloatArray, st: MemberState | None = None) -> FloatArray:
        length = self.member_state(x).length if st is None else st.length
        return self.law.energy(self.compressive_strain(length)) * self._rest

    def check_state(self, x: FloatArray) -> str | None:
        gap = x[self._members[:, 1], 0] - x[self._members[:, 0], 0]
        bad = np.flatnonzero(gap <= 0)
        if bad.size:
            i = int(bad[0])
            return f"discs {i} and {i + 1} met or crossed (prism {i} crushed to ε ≥ 1)"
        return None

    def stiffest_state(self, x: FloatArray) -> MemberState:
        length, direction = mk.kinematics(x, self._members)
        k = self.law.stiffest_slope / self._rest
        return MemberState(length, direction, k, np.zeros_like(length))
