"""States of self-stress, mechanisms, feasible prestress and prestress stability (docs/physics.md §9).

The equilibrium matrix A (n_free_dofs × n_members) maps member tensions t (positive in tension) to the nodal
forces they balance at the free degrees of freedom, ``A t = f``; its transpose maps free displacements d to member
elongations, ``Aᵀ d = δl`` (Pellegrino & Calladine 1986). Its four subspaces, from one SVD:

* states of self-stress: the null space of A (``A t = 0``), s = n_members − rank;
* inextensional mechanisms: the null space of Aᵀ less the rigid-body motions the supports allow,
  m = n_free_dofs − rank − r; so that b − n_free + r = s − m (Maxwell–Calladine; b − 3j + 6 in free 3D).

A *feasible* prestress is a self-stress with every cable in tension and every bar in compression, found by linear
programming over the self-stress states (scipy's HiGHS); :func:`prestressed` sets the rest lengths from it so that
the structure starts in exact equilibrium. The prestress is *stable* (Connelly; Pellegrino–Calladine) when the
stress (geometric) stiffness is positive definite on the mechanisms; the full tangent, material + geometric, is
checked too, modulo rigid-body motions. The SVD and the eigenproblems are dense (numpy/scipy LAPACK): fine up to
a few thousand members; beyond ``DENSE_LIMIT`` entries of A the functions refuse with a message.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import members as mk
from .errors import ValidationError
from .interrupt import interruptible
from .structure import Structure

log = logging.getLogger(__name__)

__all__ = [
    "DENSE_LIMIT",
    "EquilibriumAnalysis",
    "FeasibleStress",
    "PrestressStability",
    "SuperStability",
    "analyze_equilibrium",
    "clustering_matrix",
    "equilibrium_matrix",
    "feasible_self_stress",
    "force_density_shape",
    "prestress_stability",
    "prestressed",
    "rigid_body_modes",
    "stress_stiffness",
    "super_stability",
]

FloatArray = NDArray[np.float64]
DENSE_LIMIT = 40_000_000  # entries of A (n_free × n_members) the dense SVD is allowed


def _positions(s: Structure, x: ArrayLike | None) -> FloatArray:
    X = s.nodes if x is None else np.asarray(x, dtype=np.float64)
    if X.shape != s.nodes.shape:
        raise ValidationError("x", f"expected positions of shape {s.nodes.shape}, got {X.shape}")
    return np.asarray(X, dtype=np.float64)


def equilibrium_matrix(structure: Structure, x: ArrayLike | None = None) -> tuple[FloatArray, NDArray[np.int64]]:
    """A (n_free × n_members), dense, and the free DOF indices (node·dim + axis): column i holds −e_i at the free
    DOFs of member i's first node and +e_i at its second's, e_i the unit vector from first to second."""
    s = structure
    X = _positions(s, x)
    _, e = mk.kinematics(X, s.members)
    d = s.dim
    free = np.flatnonzero(~s.fixed.ravel())
    if free.size * s.n_members > DENSE_LIMIT:
        raise ValidationError("equilibrium_matrix", f"{free.size} free DOFs × {s.n_members} members exceeds the "
                              f"dense limit of {DENSE_LIMIT:.0e} entries; analyse a smaller piece of the lattice")
    full = np.zeros((s.n_nodes * d, s.n_members))
    cols = np.arange(s.n_members)
    for a in range(d):
        full[s.members[:, 0] * d + a, cols] -= e[:, a]
        full[s.members[:, 1] * d + a, cols] += e[:, a]
    return full[free], free


def clustering_matrix(structure: Structure) -> FloatArray:
    """The clustering matrix (n_members × n_elements) of 0/1 entries: the members that are in no cluster first (one
    element each, in index order), then one element per cluster, holding its segments (docs/physics.md §15). The
    clustered equilibrium matrix is A times it, and a clustered force set t_e gives the members t = it @ t_e."""
    s = structure
    c = s.cluster_map
    if c is None:
        return np.eye(s.n_members)
    own = np.flatnonzero(~c.mask)
    E = np.zeros((s.n_members, own.size + c.n_clusters))
    E[own, np.arange(own.size)] = 1.0
    E[c.members, own.size + c.owner] = 1.0
    return E


def _full_svd(M: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    u, sv, vt = np.linalg.svd(M, full_matrices=True)
    return u, sv, vt


def _thin_svd(M: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    u, sv, vt = np.linalg.svd(M, full_matrices=False)
    return u, sv, vt


def _orthonormal(M: FloatArray, rtol: float = 1e-10) -> FloatArray:
    """An orthonormal basis of the column space of M (columns below rtol of the largest dropped)."""
    if M.size == 0 or M.shape[1] == 0:
        return np.zeros((M.shape[0], 0))
    u, sv, _ = interruptible(_thin_svd, M)
    keep = sv > rtol * max(float(sv[0]), 1e-300)
    return np.asarray(u[:, keep], dtype=np.float64)


def rigid_body_modes(structure: Structure, x: ArrayLike | None = None) -> FloatArray:
    """Orthonormal basis (n_free × r) of the rigid-body motions that leave every fixed DOF at rest."""
    s = structure
    X = _positions(s, x)
    d, n = s.dim, s.n_nodes
    c = X - X.mean(axis=0)
    modes = []
    for a in range(d):  # translations
        u = np.zeros((n, d))
        u[:, a] = 1.0
        modes.append(u.ravel())
    if d == 2:
        modes.append(np.column_stack([-c[:, 1], c[:, 0]]).ravel())
    elif d == 3:
        for w in np.eye(3):
            modes.append(np.cross(w, c).ravel())
    R = np.column_stack(modes)
    fixed = s.fixed.ravel()
    if fixed.any():  # the combinations that vanish on the fixed DOFs
        _, sv, vt = np.linalg.svd(R[fixed], full_matrices=True)
        rank = int(np.sum(sv > 1e-10 * max(float(np.abs(R).max()), 1e-300)))
        R = R @ vt[rank:].T
    return _orthonormal(R[~fixed])


@dataclass(frozen=True)
class EquilibriumAnalysis:
    """The four subspaces of A (n_free × elements: the members, or with clusters the clustered elements of
    :func:`clustering_matrix`): ``self_stress`` (n_members × s, orthonormal), ``mechanisms`` (n_free × m,
    orthonormal, orthogonal to ``rigid``, the n_free × r admissible rigid-body motions), the singular values, the
    rank and the tolerance it was counted with (σ > tol)."""

    A: FloatArray
    free_dofs: NDArray[np.int64]
    singular_values: FloatArray
    tol: float
    rank: int
    self_stress: FloatArray
    mechanisms: FloatArray
    rigid: FloatArray

    @property
    def n_self_stress(self) -> int:
        return int(self.self_stress.shape[1])

    @property
    def n_mechanisms(self) -> int:
        return int(self.mechanisms.shape[1])

    @property
    def n_rigid(self) -> int:
        return int(self.rigid.shape[1])

    def maxwell_calladine(self) -> tuple[int, int]:
        """(b − n_free + r, s − m): equal for every framework."""
        b, n_free = self.A.shape[1], self.A.shape[0]
        return b - n_free + self.n_rigid, self.n_self_stress - self.n_mechanisms


def analyze_equilibrium(structure: Structure, x: ArrayLike | None = None, tol: float | None = None
                        ) -> EquilibriumAnalysis:
    """Rank, self-stress states and mechanisms of ``structure`` at positions ``x`` (default its nodes) by SVD.

    ``tol``: singular values above it count towards the rank; default σ_max · max(A.shape) · machine epsilon
    (numpy's ``matrix_rank`` rule), with A in the unit-vector form above (σ_max is of order 1).

    A structure with clusters is analysed with its clustered equilibrium matrix A E (:func:`clustering_matrix`):
    ``A`` holds one column per element (a member in no cluster, or a whole cluster), so that Maxwell–Calladine
    counts elements; the self-stress states are given per member, equal along each cluster.
    """
    A, free = equilibrium_matrix(structure, x)
    E = clustering_matrix(structure) if structure.clusters else None
    if E is not None:  # one column per element: each cluster's is the sum of its segments' columns
        A = A @ E
    n_free, b = A.shape
    if A.size == 0:
        return EquilibriumAnalysis(A, free, np.zeros(0), 0.0, 0, np.eye(b) if E is None else _orthonormal(E),
                                   np.zeros((n_free, 0)),
                                   np.zeros((n_free, 0)))
    big = max(n_free, b)
    if big * big > DENSE_LIMIT:  # the full SVD holds an n_free × n_free and a b × b factor
        raise ValidationError("analyze_equilibrium", f"the full SVD of the {n_free} × {b} equilibrium matrix needs "
                              f"a {big} × {big} factor ({big * big:.2g} entries), above the dense limit of "
                              f"{DENSE_LIMIT:.0e}; analyse a smaller piece of the structure")
    log.info("SVD of the %d × %d equilibrium matrix", n_free, b)
    u, sv, vt = interruptible(_full_svd, A)
    t = float(sv.max() * max(A.shape) * np.finfo(float).eps) if tol is None else float(tol)
    rank = int(np.sum(sv > t))
    rigid = rigid_body_modes(structure, x)
    left = u[:, rank:]  # null space of Aᵀ: rigid motions and mechanisms
    m = left.shape[1] - rigid.shape[1]
    mech = np.zeros((n_free, 0))
    if m > 0:  # the part of that null space orthogonal to the rigid motions: exactly m directions
        um, _, _ = interruptible(_thin_svd, left - rigid @ (rigid.T @ left))
        mech = np.asarray(um[:, :m], dtype=np.float64)
    states = vt[rank:].T.copy()
    if E is not None:  # back to one force per member, orthonormal again
        states = _orthonormal(E @ states)
    return EquilibriumAnalysis(A, free, sv, t, rank, states, mech, rigid)


@dataclass(frozen=True)
class FeasibleStress:
    """A self-stress t (n_members, tension positive) with every cable in tension and every bar in compression
    when ``feasible``; ``margin`` is the smallest abs(t) over the members with the largest abs(t) = 1; ``unstressable``
    lists the members that carry no force in any self-stress state."""

    t: FloatArray
    feasible: bool
    margin: float
    unstressable: NDArray[np.int64]


def feasible_self_stress(structure: Structure, analysis: EquilibriumAnalysis | None = None,
                         x: ArrayLike | None = None) -> FeasibleStress:
    """The self-stress maximising the smallest member force magnitude, with cables in tension and bars in
    compression, normalised to max abs(t) = 1.

    A linear programme in the element forces t_e (a member's, or a whole cluster's) and the margin μ: maximise μ
    subject to the sparse equilibrium A t_e = 0 (A of the analysis), sign_j (E t_e)_j ≥ μ for every member j
    (E: :func:`clustering_matrix`) and −1 ≤ t_e ≤ 1. Posed in the self-stress states' coordinates instead, the
    programme is dense (an orthonormal basis has no zeros): 26 s for a 10 × 40 strip against 0.07 s sparse. The
    solution, feasible to the solver's tolerance, is projected onto the self-stress states (exact equilibrium to
    round-off)."""
    an = analyze_equilibrium(structure, x) if analysis is None else analysis
    S = an.self_stress
    b = structure.n_members
    if S.shape[1] == 0:
        return FeasibleStress(np.zeros(b), False, 0.0, np.arange(b))
    import scipy.sparse as sp
    from scipy.optimize import linprog

    sign = np.where(structure.is_cable, 1.0, -1.0)  # wanted sign of t
    E = sp.csr_matrix(clustering_matrix(structure)) if structure.clusters else sp.eye(b, format="csr")
    n_el, n_free = E.shape[1], an.A.shape[0]
    A_eq = sp.hstack([sp.csr_matrix(an.A), sp.csr_matrix((n_free, 1))], format="csr")
    A_ub = sp.hstack([-(sp.diags(sign) @ E), sp.csr_matrix(np.ones((b, 1)))], format="csr")
    c = np.zeros(n_el + 1)
    c[-1] = -1.0
    res = interruptible(functools.partial(linprog, c, A_ub=A_ub, b_ub=np.zeros(b), A_eq=A_eq, b_eq=np.zeros(n_free),
                                          bounds=[(-1.0, 1.0)] * n_el + [(None, 1.0)], method="highs"),
                        size=A_eq.nnz + A_ub.nnz)
    if not res.success:  # pragma: no cover - the programme is bounded and always has t = 0
        raise ValidationError("feasible_self_stress", f"linear programme failed: {res.message}")
    t = E @ res.x[:-1]
    t = S @ (S.T @ t)  # onto the self-stress states: equilibrium to round-off, not to the solver's tolerance
    top = float(np.abs(t).max())
    t = t / top if top > 0 else t
    margin = float(np.min(sign * t))
    unstressable = np.flatnonzero(np.abs(S).max(axis=1) < 1e-9)
    return FeasibleStress(t, margin > 1e-9, margin, unstressable)


def prestressed(structure: Structure, *, cable_prestrain: float | None = None, cable_force: float | None = None,
                t: ArrayLike | None = None) -> Structure:
    """``structure`` with rest lengths l̄ = EA l / (EA + t) from a feasible self-stress t (or the given ``t``),
    scaled so that the most strained cable has prestrain ``cable_prestrain`` (or the largest cable force is
    ``cable_force`` [N]). It starts in exact equilibrium under no load."""
    s = structure
    if (cable_prestrain is None) == (cable_force is None):
        raise ValidationError("prestress", "give exactly one of cable_prestrain or cable_force")
    target = cable_prestrain if cable_prestrain is not None else cable_force
    assert target is not None
    if not np.isfinite(target) or target <= 0:
        raise ValidationError("prestress", f"the target must be a positive number, got {target!r}")
    if t is None:
        fs = feasible_self_stress(s)
        if not fs.feasible:
            why = ("it has no state of self-stress" if not np.any(fs.t) else
                   "no self-stress puts every cable in tension and every bar in compression")
            raise ValidationError("prestress", f"this structure cannot be prestressed: {why} (tensfem analyze "
                                  "reports its self-stress states)")
        unit = fs.t
    else:
        unit = np.asarray(t, dtype=np.float64)
    cab = s.is_cable
    if not cab.any() or np.max(unit[cab]) <= 0:
        raise ValidationError("prestress", "no cable is in tension in the given self-stress")
    EA, L = s.axial_stiffness, s.lengths()
    per = unit[cab] / EA[cab] if cable_prestrain is not None else unit[cab]
    force = unit * (target / float(per.max()))
    return s.replace(rest_length=EA * L / (EA + force))


def stress_stiffness(structure: Structure, t: ArrayLike, x: ArrayLike | None = None) -> FloatArray:
    """The stress (geometric) stiffness Σ (t_i / l_i)(I − e eᵀ) at the free DOFs, dense (n_free × n_free)."""
    s = structure
    X = _positions(s, x)
    L, e = mk.kinematics(X, s.members)
    blocks = mk.tangent_blocks(L, e, np.asarray(t, dtype=np.float64), np.zeros(s.n_members))
    d, n = s.dim, s.n_nodes
    K = np.zeros((n * d, n * d))
    for i, (a, b) in enumerate(s.members):
        ia, ib = slice(a * d, a * d + d), slice(b * d, b * d + d)
        K[ia, ia] += blocks[i]
        K[ib, ib] += blocks[i]
        K[ia, ib] -= blocks[i]
        K[ib, ia] -= blocks[i]
    free = np.flatnonzero(~s.fixed.ravel())
    return K[np.ix_(free, free)]


@dataclass(frozen=True)
class PrestressStability:
    """Connelly's test: the stress stiffness on the mechanisms (its smallest eigenvalue [N/m], None without
    mechanisms, and its mode, n_free), and the full tangent modulo rigid-body motions (smallest eigenvalue [N/m]
    and mode). ``stable``: the first above ``tol`` × the largest eigenvalue of the stress stiffness, and the second
    not negative beyond ``tangent_resolution`` (n·ε·‖K‖, what its eigenvalues are resolved to)."""

    lowest_stress_stiffness: float | None
    stress_mode: FloatArray | None
    lowest_tangent: float
    tangent_mode: FloatArray
    stable: bool
    tol: float
    tangent_resolution: float = 0.0


def prestress_stability(structure: Structure, tangent: ArrayLike, t: ArrayLike, x: ArrayLike | None = None,
                        analysis: EquilibriumAnalysis | None = None, tol: float = 1e-9) -> PrestressStability:
    """Stability of ``structure`` under member forces ``t`` [N], given its full ``tangent`` stiffness at the free
    DOFs (n_free × n_free: material + geometric, as :meth:`tensfem.Assembler.tangent_stiffness` with
    ``reduced=True`` gives it)."""
    an = analyze_equilibrium(structure, x) if analysis is None else analysis
    K = np.asarray(tangent.toarray() if hasattr(tangent, "toarray") else tangent, dtype=np.float64)
    if K.shape != (an.A.shape[0],) * 2:
        raise ValidationError("tangent", f"expected the free-DOF tangent of shape {(an.A.shape[0],) * 2}")
    n_free = K.shape[0]
    P = _complement(an.rigid)
    w, v = interruptible(np.linalg.eigh, K if P is None else P.T @ K @ P)
    scale = max(float(np.abs(w).max()), 1e-300)
    low_s, mode_s, ok_s = None, None, True
    if an.n_mechanisms:
        G = stress_stiffness(structure, t, x)
        ws, vs = interruptible(np.linalg.eigh, an.mechanisms.T @ G @ an.mechanisms)
        low_s, mode_s = float(ws[0]), an.mechanisms @ vs[:, 0]
        ok_s = low_s > tol * max(float(np.abs(interruptible(np.linalg.eigvalsh, G)).max()), 1e-300)
    # the tangent mixes the material stiffness with a stress stiffness that may be 1e-9 of it: its smallest
    # eigenvalue is resolved only down to n·ε·‖K‖, so it may only not be negative beyond that
    resolved = n_free * np.finfo(float).eps * scale
    stable = bool(ok_s and w[0] > -resolved)
    return PrestressStability(low_s, mode_s, float(w[0]), v[:, 0] if P is None else P @ v[:, 0], stable, tol,
                              float(resolved))


def _complement(basis: FloatArray) -> FloatArray | None:
    """An orthonormal basis of the orthogonal complement of the orthonormal columns ``basis`` (None where there are
    none: the whole space), from the complete QR factorization of ``basis``: O(n² r) for r columns, where the SVD of
    the projector I − B Bᵀ costs O(n³)."""
    if basis.shape[1] == 0:
        return None
    q, _ = np.linalg.qr(basis, mode="complete")
    return np.asarray(q[:, basis.shape[1]:], dtype=np.float64)


def force_density_shape(members: ArrayLike, force_density: ArrayLike, fixed_nodes: ArrayLike, x_fixed: ArrayLike,
                        n_nodes: int, loads: ArrayLike | None = None) -> FloatArray:
    """Form-finding by the linear force-density method (Schek 1974): the equilibrium shape of a network whose
    member i carries t_i = q_i l_i, given the force densities q [N/m] (positive in tension), the positions of the
    fixed nodes and the loads on the free ones. Solves D_ff x_f = p_f − D_fx x_x, D = Cᵀ diag(q) C, one sparse
    factorisation for all coordinates. Returns the positions (n_nodes, dim)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    C_idx = np.asarray(members, dtype=np.int64)
    q = np.broadcast_to(np.asarray(force_density, dtype=np.float64), (C_idx.shape[0],))
    fixed = np.asarray(fixed_nodes, dtype=np.int64)
    xf = np.atleast_2d(np.asarray(x_fixed, dtype=np.float64))
    if xf.shape[0] != fixed.size:
        raise ValidationError("x_fixed", f"expected one position per fixed node ({fixed.size}), got {xf.shape[0]}")
    dim = xf.shape[1]
    rows = np.repeat(np.arange(C_idx.shape[0]), 2)
    C = sp.csr_matrix((np.tile([1.0, -1.0], C_idx.shape[0]), (rows, C_idx.ravel())), shape=(C_idx.shape[0], n_nodes))
    D = (C.T @ sp.diags(q) @ C).tocsc()
    free = np.setdiff1d(np.arange(n_nodes), fixed)
    p = np.zeros((n_nodes, dim)) if loads is None else np.asarray(loads, dtype=np.float64)
    X = np.zeros((n_nodes, dim))
    X[fixed] = xf
    try:
        lu = splu(D[free][:, free].tocsc())
    except RuntimeError:
        raise ValidationError("force_density", "D_ff is singular: a free node is not held by members with "
                              "nonzero force density, or the network needs more fixed nodes") from None
    X[free] = lu.solve(p[free] - D[free][:, fixed] @ xf)
    return X


@dataclass(frozen=True)
class SuperStability:
    """Connelly's super-stability test of a stressed framework (docs/physics.md §9): the force-density matrix Ω is
    positive semidefinite with nullity d + 1 (its rank n − d − 1), the nodes span the d dimensions, and the member
    directions do not lie on a conic at infinity (their d(d+1)/2 quadratic forms have full rank). A super-stable
    framework is stable for any member stiffnesses and in every dimension."""

    super_stable: bool
    positive_semidefinite: bool
    nullity: int
    needed_nullity: int
    affine_span: bool
    conic_free: bool
    force_density_eigenvalues: FloatArray


def super_stability(structure: Structure, t: ArrayLike, x: ArrayLike | None = None, rtol: float = 1e-9
                    ) -> SuperStability:
    """Super-stability of ``structure`` under the axial forces ``t`` [N] at positions ``x`` (the whole framework,
    supports ignored). Ω = Σ_e q_e (e_i − e_j)(e_i − e_j)ᵀ with the force densities q = t/l; eigenvalues within
    ``rtol`` of the largest in magnitude count as zero."""
    if structure.clusters:
        raise ValidationError("super_stability", "not defined for clustered cables: the certificate bounds each "
                                                 "member's length, and a cluster's segments trade length")
    X = _positions(structure, x)
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (structure.n_members,) or not np.all(np.isfinite(t)):
        raise ValidationError("super_stability.t", f"expected {structure.n_members} finite member forces")
    length, direction = mk.kinematics(X, structure.members)
    q = t / length
    n, d = structure.n_nodes, structure.dim
    a, b = structure.members[:, 0], structure.members[:, 1]
    omega = np.zeros((n, n))
    np.add.at(omega, (a, a), q)
    np.add.at(omega, (b, b), q)
    np.add.at(omega, (a, b), -q)
    np.add.at(omega, (b, a), -q)
    eig: FloatArray = interruptible(np.linalg.eigvalsh, omega).astype(np.float64)
    tol = rtol * max(float(np.abs(eig).max(initial=0.0)), 1e-300)
    psd = bool(eig.min(initial=0.0) >= -tol)
    nullity = int(np.sum(np.abs(eig) <= tol))
    affine = int(np.linalg.matrix_rank(np.column_stack([X, np.ones(n)]))) == d + 1
    stressed = np.abs(q) > tol
    iu = np.triu_indices(d)
    forms = (direction[stressed][:, :, None] * direction[stressed][:, None, :])[:, iu[0], iu[1]]
    conic_free = bool(forms.size) and int(np.linalg.matrix_rank(forms)) == d * (d + 1) // 2
    return SuperStability(psd and nullity == d + 1 and affine and conic_free, psd, nullity, d + 1, affine, conic_free,
                          eig)
