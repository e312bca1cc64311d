"""Small vibrations about an equilibrium: K_t φ = ω² M φ over the free DOFs (docs/physics.md §11).

K_t = K_m + K_g is the tangent of the member forces at the state (its geometric part gives the frequencies of
strings and of the mechanisms a prestress stabilises); M is the mass matrix, lumped (the node masses, and half of
each member's mass at either end) or consistent (each member's mass spread as a uniform rod's,
m/6 [[2I, I], [I, 2I]]). Small systems are solved in full by LAPACK (``eigh``); large ones by shift-invert Lanczos
(scipy's ``eigsh``) with tensfem's own factorization of K_t − σM as the inverse operator (:mod:`tensfem.linalg`:
PARDISO, CHOLMOD or SuperLU).

Eigenvalues |ω²| ≤ ``zero_tol`` count as zero modes. Their space is split, M-orthogonally, into the rigid-body
motions the supports allow and mechanisms (the rest); a negative ω² is an unstable direction of the state.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from .assembly import Assembler
from .errors import ValidationError
from .linalg import METHODS, Method, factorize
from .selfstress import rigid_body_modes
from .structure import Structure

__all__ = ["DENSE_MODAL_LIMIT", "Modes", "mass_matrix", "modes"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
MassKind = Literal["lumped", "consistent"]
MASS_KINDS = ("lumped", "consistent")
DENSE_MODAL_LIMIT = 2000  # free DOFs up to which every mode is computed by dense LAPACK
ZERO_RTOL = 1e-9  # |ω²| ≤ ZERO_RTOL · max(diag K / diag M) counts as a zero mode
RIGID_COS = 1 - 1e-6  # a zero-mode direction this close (cosine of the principal angle) to a rigid motion is one


@dataclass(frozen=True)
class Modes:
    """The modes of one state, lowest first (or nearest the shift).

    Attributes
    ----------
    eigenvalues : (k,) ω² [rad²/s²], ascending; negative: an unstable direction
    shapes : (k, n_nodes, dim) mode shapes, M-orthonormal over the free DOFs, zero at the fixed ones
    kinds : (k,) "rigid", "mechanism" (zero modes), "elastic" or "unstable" (ω² < 0)
    effective_mass : (k, dim) effective modal mass along each axis [kg]: (φᵀ M r_a)², r_a a unit translation
    total_mass : (dim,) the mass that moves along each axis (free DOFs) [kg]; Σ over all modes of
        ``effective_mass`` equals it
    zero_tol : |ω²| at or below it counts as zero [rad²/s²]
    residual : largest free-DOF internal force over the largest member force at the state (0 in equilibrium)
    method : "dense" or "eigsh/<factorization>"
    n_free : free DOFs (the number of modes there are)
    """

    eigenvalues: FloatArray
    shapes: FloatArray
    kinds: tuple[str, ...]
    effective_mass: FloatArray
    total_mass: FloatArray
    zero_tol: float
    residual: float
    method: str
    n_free: int

    @property
    def omega(self) -> FloatArray:
        """Angular frequencies [rad/s]: sign(ω²)·√|ω²| (negative for an unstable direction), 0 for the zero modes
        (their round-off ω² stays in ``eigenvalues``)."""
        w = np.sign(self.eigenvalues) * np.sqrt(np.abs(self.eigenvalues))
        return np.where(np.isin(self.kinds, ("rigid", "mechanism")), 0.0, w)

    @property
    def frequency_hz(self) -> FloatArray:
        return self.omega / (2 * np.pi)

    @property
    def n_zero(self) -> int:
        return sum(k in ("rigid", "mechanism") for k in self.kinds)

    @property
    def n_rigid(self) -> int:
        return self.kinds.count("rigid")

    @property
    def zero_count_complete(self) -> bool:
        """Whether every zero mode is among those computed (a nonzero mode above them was found, or all were)."""
        return len(self.kinds) == self.n_free or any(k in ("elastic",) for k in self.kinds)


def _member_mass(structure: Structure, member_mass: ArrayLike | None) -> FloatArray:
    if member_mass is None:
        return np.zeros(structure.n_members)
    m = np.broadcast_to(np.asarray(member_mass, dtype=np.float64), (structure.n_members,)).copy()
    if not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValidationError("member_mass", "must be finite and not negative")
    return m


def mass_matrix(structure: Structure, member_mass: ArrayLike | None = None, mass: MassKind = "lumped"
                ) -> sp.csr_matrix:
    """The (n_dofs × n_dofs) mass matrix [kg]: the node masses, plus each member's mass (``member_mass``, kg per
    member, scalar or (n_members,)) lumped half at either end or spread consistently."""
    if mass not in MASS_KINDS:
        raise ValidationError("mass", f"unknown mass matrix {mass!r}; use 'lumped' or 'consistent'")
    s, d = structure, structure.dim
    mm = _member_mass(s, member_mass)
    node = s.node_mass.astype(np.float64).copy()
    i, j = s.members[:, 0], s.members[:, 1]
    if mass == "lumped":
        np.add.at(node, i, mm / 2)
        np.add.at(node, j, mm / 2)
        return sp.diags(np.repeat(node, d)).tocsr()
    rows, cols, vals = [np.arange(s.n_dofs)], [np.arange(s.n_dofs)], [np.repeat(node, d)]
    for a in range(d):  # m/6 [[2, 1], [1, 2]] on each axis
        for p, q, c in ((i, i, 2), (j, j, 2), (i, j, 1), (j, i, 1)):
            rows.append(p * d + a)
            cols.append(q * d + a)
            vals.append(mm * c / 6)
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(s.n_dofs, s.n_dofs))


def _check_mass(structure: Structure, M: sp.csr_matrix, free: NDArray[np.int64]) -> None:
    massless = free[M.diagonal() <= 0]  # M: the free rows and columns
    if massless.size:
        node = int(massless[0] // structure.dim)
        raise ValidationError("Structure.node_mass", f"node {node} has free degrees of freedom but no mass; give it "
                              "a mass (or its members one) or fix it: a modal analysis needs mass on every free "
                              "DOF", node)


def _dense_eigs(K: sp.spmatrix, M: sp.spmatrix, k: int, sigma: float | None, lumped: bool
                ) -> tuple[FloatArray, FloatArray]:
    Kd, n = K.toarray(), K.shape[0]
    if lumped:
        r = 1 / np.sqrt(M.diagonal())
        w, V = sla.eigh(r[:, None] * Kd * r[None, :])
        V = r[:, None] * V
    else:
        w, V = sla.eigh(Kd, M.toarray())
    if sigma is not None and k < n:  # the k nearest the shift
        pick = np.sort(np.argsort(np.abs(w - sigma), kind="stable")[:k])
        return w[pick], V[:, pick]
    return w[:k], V[:, :k]


def _sparse_eigs(K: sp.spmatrix, M: sp.spmatrix, k: int, sigma: float, method: Method
                 ) -> tuple[FloatArray, FloatArray, str]:
    fac = factorize(sp.csr_matrix(K - sigma * M), method)
    n = K.shape[0]
    op = spla.LinearOperator((n, n), matvec=fac.solve, dtype=np.float64)
    v0 = np.random.default_rng(0).uniform(0.5, 1.5, n)
    w, V = spla.eigsh(sp.csr_matrix(K), k=k, M=sp.csr_matrix(M), sigma=sigma, which="LM", OPinv=op, v0=v0,
                      tol=1e-10)
    order = np.argsort(w)
    return w[order], V[:, order], f"eigsh/{fac.method}"


def _split_zero_space(Z: FloatArray, R: FloatArray, M: sp.spmatrix) -> tuple[FloatArray, int]:
    """An M-orthonormal basis of span(Z) (itself M-orthonormal) with the rigid motions (columns of R) it holds
    first, and their number."""
    if Z.shape[1] == 0 or R.shape[1] == 0:
        return Z, 0
    G = R.T @ (M @ R)
    w, U = np.linalg.eigh(G)
    RM = R @ (U / np.sqrt(w))  # M-orthonormal rigid motions
    C = Z.T @ (M @ RM)
    Uc, sv, _ = np.linalg.svd(C, full_matrices=True)
    return Z @ Uc, int(np.sum(sv >= RIGID_COS))


def _effective_mass(Phi: FloatArray, M: sp.spmatrix, free: NDArray[np.int64], dim: int
                    ) -> tuple[FloatArray, FloatArray]:
    r = np.zeros((free.size, dim))
    r[np.arange(free.size), free % dim] = 1.0  # unit translation along each axis, on the free DOFs
    Mr = M @ r
    return (Phi.T @ Mr) ** 2, np.einsum("ia,ia->a", r, Mr)


def _kinds(w: FloatArray, zero: NDArray[np.bool_], n_rigid: int) -> tuple[str, ...]:
    kinds = np.where(w < 0, "unstable", "elastic").astype(object)
    z = np.flatnonzero(zero)
    kinds[z] = "mechanism"
    kinds[z[:n_rigid]] = "rigid"
    return tuple(str(k) for k in kinds)


def _residual(asm: Assembler, X: FloatArray, force: FloatArray, state: object) -> float:
    f = asm.internal_force(X, state).ravel()[asm.free_dofs]  # type: ignore[arg-type]
    scale = float(np.abs(force).max(initial=0.0))
    return float(np.abs(f).max(initial=0.0) / scale) if scale > 0 else 0.0


def _check_args(n_modes: int | None, shift: float | None, method: str) -> None:
    if n_modes is not None and (isinstance(n_modes, bool) or int(n_modes) != n_modes or n_modes < 1):
        raise ValidationError("n_modes", f"must be a positive integer or None (all), got {n_modes!r}")
    if shift is not None and not (np.isfinite(shift) and shift >= 0):
        raise ValidationError("shift", f"must be a frequency ≥ 0 [Hz] or None (the lowest modes), got {shift!r}")
    if method not in METHODS:
        raise ValidationError("method", f"unknown method {method!r}; use {', '.join(METHODS)}")


def modes(structure: Structure, x: ArrayLike | None = None, *, n_modes: int | None = 12, shift: float | None = None,
          mass: MassKind = "lumped", member_mass: ArrayLike | None = None, law_state: ArrayLike | None = None,
          geometric: bool = True, method: Method = "auto") -> Modes:
    """The ``n_modes`` lowest modes (or the nearest ``shift``) of ``structure`` about positions ``x``.

    Parameters
    ----------
    structure : its laws, rest lengths (prestress), node masses and supports (``fixed``)
    x : (n_nodes, dim) the state; default the structure's nodes
    n_modes : how many modes; None: all of them (dense only)
    shift : [Hz] the modes nearest this frequency; None: the lowest (zero and unstable ones included)
    mass : "lumped" or "consistent" (matters only where members carry mass)
    member_mass : [kg] per member (scalar or (n_members,)); default none
    law_state : the laws' internal state at x (yielding laws); default the virgin state
    geometric : include the geometric stiffness K_g (False: the material stiffness only, for diagnostics)
    method : "auto" (dense up to ``DENSE_MODAL_LIMIT`` free DOFs, else shift-invert Lanczos on the ``auto``
        factorization), "dense", or the factorization of K_t − σM: "pardiso", "cholmod", "superlu"
    """
    _check_args(n_modes, shift, method)
    s = structure
    X = s.nodes if x is None else np.asarray(x, dtype=np.float64)
    asm = Assembler(s)
    state = asm.member_state(X) if law_state is None else asm.member_state(X, np.asarray(law_state, dtype=float))
    K = asm.tangent_stiffness(X, reduced=True, state=state, geometric=geometric)
    free = asm.free_dofs
    M = mass_matrix(s, member_mass, mass)[free][:, free]
    _check_mass(s, M, free)
    n = int(free.size)
    if n == 0:
        raise ValidationError("Structure.fixed", "every DOF is fixed: there is nothing to vibrate")
    dense = method == "dense" or (method == "auto" and n <= DENSE_MODAL_LIMIT)
    if n_modes is None and not dense:
        raise ValidationError("n_modes", f"all {n} modes are computed only densely (≤ {DENSE_MODAL_LIMIT} free DOFs "
                              "or method='dense'); give a number")
    k = n if n_modes is None else min(int(n_modes), n)
    scale = float(np.max(K.diagonal() / M.diagonal(), initial=0.0))
    zero_tol = ZERO_RTOL * max(scale, 1e-300)
    sigma = None if shift is None else float((2 * np.pi * shift) ** 2)
    if dense or k >= n - 1:
        w, Phi = _dense_eigs(K, M, k, sigma, mass == "lumped")
        how = "dense"
    else:
        w, Phi, how = _sparse_eigs(K, M, k, -1e3 * zero_tol if sigma is None else sigma,
                                   "auto" if method in ("auto", "dense") else method)
    zero = np.abs(w) <= zero_tol
    Z, n_rigid = _split_zero_space(Phi[:, zero], rigid_body_modes(s, X), M)
    Phi[:, zero] = Z
    w = w.copy()
    w[zero] = np.einsum("ij,ij->j", Z, K @ Z)  # the split basis keeps the (round-off) sizes of its own ω²
    m_eff, total = _effective_mass(Phi, M, free, s.dim)
    shapes = np.zeros((k, s.n_nodes * s.dim))
    shapes[:, free] = Phi.T
    res = _residual(asm, X, state.force, state)
    if res > 1e-6:
        log.warning("the state is not in equilibrium (free-DOF force %.3g of the largest member force): its "
                    "modes describe vibrations about a point that is not at rest", res)
    return Modes(w, shapes.reshape(k, s.n_nodes, s.dim), _kinds(w, zero, n_rigid), m_eff, total, zero_tol, res,
                 how, n)
