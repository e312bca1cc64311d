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
from typing import TYPE_CHECKING, Literal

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

if TYPE_CHECKING:
    from .statics import EquilibriumPath, StaticProblem

__all__ = ["DENSE_MODAL_LIMIT", "FrequencyPath", "Modes", "mass_matrix", "modes", "path_modes"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
MassKind = Literal["lumped", "consistent"]
MASS_KINDS = ("lumped", "consistent")
DENSE_MODAL_LIMIT = 2000  # free DOFs up to which every mode is computed by dense LAPACK
# |ω²| ≤ ZERO_RTOL · max(diag K / diag M) counts as a zero mode: LAPACK's round-off is ~1e-16 of that scale (up to
# n·ε); the paper's strip at prestrain 1e-5 has modes near 1e-13 of it, which are counted as zero mechanisms
ZERO_RTOL = 1e-12
LOW_SHIFT = 10.0  # the lowest modes are sought about σ = −LOW_SHIFT · zero_tol: just below the zero modes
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


def _residual(asm: Assembler, X: FloatArray, force: FloatArray, state: object, f_ext: FloatArray | None) -> float:
    f = asm.internal_force(X, state).ravel()  # type: ignore[arg-type]
    if f_ext is not None:
        f = f - f_ext.ravel()
    f = f[asm.free_dofs]
    scale = float(np.abs(force).max(initial=0.0))
    return float(np.abs(f).max(initial=0.0) / scale) if scale > 0 else 0.0


def _eigs(K: sp.spmatrix, M: sp.spmatrix, n_modes: int | None, shift: float | None, mass: str, method: Method
          ) -> tuple[FloatArray, FloatArray, str, float]:
    """ω², the free-DOF mode shapes (columns), how they were found, and the zero tolerance."""
    n = K.shape[0]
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
    if dense or k >= n - 1:  # ARPACK finds at most n − 2 modes
        w, Phi = _dense_eigs(K, M, k, sigma, mass == "lumped")
        return w, Phi, "dense", zero_tol
    w, Phi, how = _sparse_eigs(K, M, k, -LOW_SHIFT * zero_tol if sigma is None else sigma,
                               "auto" if method in ("auto", "dense") else method)
    return w, Phi, how, zero_tol


def _check_args(n_modes: int | None, shift: float | None, method: str) -> None:
    if n_modes is not None and (isinstance(n_modes, bool) or int(n_modes) != n_modes or n_modes < 1):
        raise ValidationError("n_modes", f"must be a positive integer or None (all), got {n_modes!r}")
    if shift is not None and not (np.isfinite(shift) and shift >= 0):
        raise ValidationError("shift", f"must be a frequency ≥ 0 [Hz] or None (the lowest modes), got {shift!r}")
    if method not in METHODS:
        raise ValidationError("method", f"unknown method {method!r}; use {', '.join(METHODS)}")


def modes(structure: Structure, x: ArrayLike | None = None, *, n_modes: int | None = 12, shift: float | None = None,
          mass: MassKind = "lumped", member_mass: ArrayLike | None = None, law_state: ArrayLike | None = None,
          geometric: bool = True, method: Method = "auto", external_force: ArrayLike | None = None) -> Modes:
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
    external_force : (n_nodes, dim) [N] the dead load that holds the state in equilibrium (a static path's λ f),
        for the equilibrium check only: a dead load adds no stiffness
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
    w, Phi, how, zero_tol = _eigs(K, M, n_modes, shift, mass, method)
    k = w.size
    zero = np.abs(w) <= zero_tol
    Z, n_rigid = _split_zero_space(Phi[:, zero], rigid_body_modes(s, X), M)
    Phi[:, zero] = Z
    w = w.copy()
    w[zero] = np.einsum("ij,ij->j", Z, K @ Z)  # the split basis keeps the (round-off) sizes of its own ω²
    m_eff, total = _effective_mass(Phi, M, free, s.dim)
    shapes = np.zeros((k, s.n_nodes * s.dim))
    shapes[:, free] = Phi.T
    f_ext = None if external_force is None else np.asarray(external_force, dtype=np.float64)
    res = _residual(asm, X, state.force, state, f_ext)
    if res > 1e-6:
        log.warning("the state is not in equilibrium (free-DOF force %.3g of the largest member force): its "
                    "modes describe vibrations about a point that is not at rest", res)
    return Modes(w, shapes.reshape(k, s.n_nodes, s.dim), _kinds(w, zero, n_rigid), m_eff, total, zero_tol, res,
                 how, int(free.size))


#: the path events at which K_ff is singular: the lowest frequency vanishes there
CRITICAL_EVENTS = ("limit_point", "bifurcation")


@dataclass(frozen=True)
class FrequencyPath:
    """The lowest frequencies along a static path: one row per analysed point (every ``every``-th converged
    point, the last, and the located limit points and bifurcations, in path order).

    Attributes
    ----------
    point : (k,) the path point a row follows (an event's row: the point that ends its step)
    event : (k,) "" for a path point, else the event's kind ("limit_point", "bifurcation")
    load_factor : (k,) λ
    frequency_hz : (k, n_modes) lowest first (sign(ω²)·√|ω²|/2π, zero modes 0); NaN past a point's free DOFs
    n_zero : (k,) zero modes at each row
    residual : (k,) equilibrium residual of each state (:attr:`Modes.residual`)
    """

    point: NDArray[np.int64]
    event: tuple[str, ...]
    load_factor: FloatArray
    frequency_hz: FloatArray
    n_zero: NDArray[np.int64]
    residual: FloatArray

    @property
    def lowest_hz(self) -> FloatArray:
        return self.frequency_hz[:, 0]

    @property
    def nearest_zero_hz(self) -> FloatArray:
        """Each row's frequency of smallest magnitude: the one that vanishes at a limit point or bifurcation
        (below it, an unstable state's lowest frequencies are negative)."""
        f = np.where(np.isnan(self.frequency_hz), np.inf, self.frequency_hz)
        return np.take_along_axis(f, np.argmin(np.abs(f), axis=1)[:, None], axis=1)[:, 0]


def _check_path_modes(problem: StaticProblem, every: object) -> None:
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValidationError("every", f"must be a positive integer, got {every!r}")
    if problem.actuated:
        raise ValidationError("path_modes", "the frequencies along a rest-length-controlled path are not computed "
                                            "yet (the modes would use the structure's own rest lengths)")


def path_modes(problem: StaticProblem, path: EquilibriumPath, *, every: int = 1, n_modes: int = 6,
               mass: MassKind = "lumped", member_mass: ArrayLike | None = None, method: Method = "auto"
               ) -> FrequencyPath:
    """The ``n_modes`` lowest modes at every ``every``-th point of ``path`` (traced for ``problem``), at its last
    point and at its located limit points and bifurcations: vibrations about each state with the supports and
    the prescribed DOFs held, the load λ f a dead load (docs/physics.md §11)."""
    _check_path_modes(problem, every)
    s = problem.structure
    fixed = np.ones(s.n_dofs, dtype=bool)
    fixed[problem.assembler.free_dofs] = False
    held = s.replace(fixed=fixed.reshape(s.fixed.shape))
    rows: list[tuple[int, str, float, FloatArray, FloatArray | None]] = [
        (i, "", float(path.load_factor[i]), path.x[i], None if path.law_state is None else path.law_state[i])
        for i in sorted({*range(0, path.n_points, every), path.n_points - 1}) if path.n_points]
    for e in path.events:
        if e.kind in CRITICAL_EVENTS and e.x is not None:
            law = None if path.law_state is None else path.law_state[max(e.step - 1, 0)]
            rows.append((e.step, e.kind, e.load_factor, e.x, law))
    rows.sort(key=lambda r: (r[0], r[1] == ""))  # an event before the point that ends its step
    freq = np.full((len(rows), n_modes), np.nan)
    n_zero, res = np.zeros(len(rows), dtype=np.int64), np.zeros(len(rows))
    for r, (_, _, lam, x, law) in enumerate(rows):
        md = modes(held, x, n_modes=n_modes, mass=mass, member_mass=member_mass, law_state=law, method=method,
                   external_force=lam * problem.load + problem.dead_load)
        freq[r, :md.frequency_hz.size] = md.frequency_hz
        n_zero[r], res[r] = md.n_zero, md.residual
    return FrequencyPath(np.array([r[0] for r in rows], dtype=np.int64), tuple(r[1] for r in rows),
                         np.array([r[2] for r in rows]), freq, n_zero, res)
