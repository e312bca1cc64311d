"""Nonlinear form-finding by dynamic relaxation with kinetic damping (Barnes; docs/physics.md §16).

Given a structure's connectivity, its members' rest lengths and stiffnesses, its supports and any loads, find the
shape in which it is in equilibrium: the positions where the residual R = f_ext − f_int vanishes on the free
DOFs. Dynamic relaxation integrates the fictitious motion M ẍ = R by leapfrog with unit step and masses chosen
from the stiffness so that the step is stable, and removes the kinetic energy at each of its peaks: there the
potential energy of the fictitious motion is at a minimum along its path. The few steps of Newton's method that
follow take the residual to round-off (least-squares steps, since a structure without supports has rigid-body
motions and its tangent is singular).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from .. import members as mk
from ..assembly import Assembler, MemberState
from ..errors import ValidationError
from ..laws import Cable, LinearElastic
from ..structure import Structure

__all__ = ["Relaxed", "relax"]

FloatArray = NDArray[np.float64]

#: the dense least-squares polish is used up to this many free DOFs (beyond: dynamic relaxation alone)
POLISH_LIMIT = 3000
#: with the polish, dynamic relaxation first stops at this residual (relative to the force scale): Newton's basin
NEWTON_START = 1e-4
#: residual evaluations of the Levenberg–Marquardt solve for target forces, per free DOF
LM_EVALUATIONS = 100
#: the round-off floor of the residual, in units of ε max(abs(x)) k_max (no smaller residual is resolved)
ROUNDOFF = 16


@dataclass(frozen=True)
class Relaxed:
    """A form-finding result: ``structure`` has the found shape as its nodes (rest lengths, stiffnesses, supports
    and sets unchanged), in equilibrium under the load to ``residual`` [N] (the largest free-DOF residual), after
    ``n_steps`` relaxation steps with ``n_peaks`` kinetic-energy peaks and ``n_newton`` Newton steps.
    ``history``: the largest residual at every peak."""

    structure: Structure
    x: FloatArray
    success: bool
    message: str
    residual: float
    force_scale: float
    n_steps: int
    n_peaks: int
    n_newton: int
    history: FloatArray


def _masses(asm: Assembler, st: MemberState, dim: int) -> FloatArray:
    """Fictitious masses per DOF: each node's block-Gershgorin row sum Σ 2 max(k̃, |t|/l) of its members (and its
    clusters' rank-one terms), so that the unit step is stable with a margin of two (ω_max ≤ 1)."""
    s = asm.structure
    k = np.maximum(s.law_set.max_tangent(s.rest_length, s.stiffness), np.abs(st.k_eff))
    norm = np.maximum(k, np.abs(st.force) / st.length)
    row = np.bincount(s.members[:, 0], 2 * norm, s.n_nodes) + np.bincount(s.members[:, 1], 2 * norm, s.n_nodes)
    m = np.repeat(np.maximum(row, 1e-300), dim)
    return np.asarray(m, dtype=np.float64)


class _Fictitious:
    """The residual of the fictitious motion M ẍ = R(x), its force scale and its round-off floor."""

    def __init__(self, asm: Assembler, f_ext: FloatArray, x0: FloatArray) -> None:
        self.asm, self.f_ext = asm, f_ext
        self.free = asm.free_dofs
        self.dim = asm.dim
        s = asm.structure
        # the residual's round-off: positions known to ε |x| move a member of stiffness k by k ε |x|
        k = float(s.law_set.max_tangent(s.rest_length, s.stiffness).max(initial=0.0))
        self.floor = ROUNDOFF * np.finfo(float).eps * float(np.abs(x0).max(initial=0.0)) * k

    def tolerance(self, rtol: float, st: MemberState) -> float:
        """The residual [N] that counts as equilibrium: ``rtol`` of the force scale, or the round-off floor."""
        return max(rtol * self.scale(st), self.floor)

    def measure(self, x: FloatArray) -> tuple[float, float]:
        """The largest free-DOF residual at x and the force scale (the largest member force or load) [N]."""
        r, st = self.residual(x)
        return float(np.abs(r).max(initial=0.0)), self.scale(st)

    def scale(self, st: MemberState) -> float:
        return max(float(np.abs(st.force).max(initial=0.0)), float(np.abs(self.f_ext).max(initial=0.0)), 1e-300)

    def state(self, x: FloatArray) -> MemberState:
        return self.asm.member_state(x)

    def residual(self, x: FloatArray) -> tuple[FloatArray, MemberState]:
        st = self.state(x)
        r = self.f_ext - self.asm.internal_force(x, st).ravel()
        out = np.zeros_like(r)
        out[self.free] = r[self.free]
        return out, st


def relax(structure: Structure, x0: ArrayLike | None = None, *, load: ArrayLike | None = None,
          forces: ArrayLike | None = None, rtol: float = 1e-12, max_steps: int = 200_000, polish: bool = True
          ) -> Relaxed:
    """The equilibrium shape of ``structure`` (its members' rest lengths and stiffnesses, its supports) under
    ``load`` [N] (n_nodes × dim; default none), relaxed from ``x0`` (default: its nodes) by kinetic damping.

    Converged when the largest free-DOF residual is below ``rtol`` times the force scale (the largest member force
    or load), or below its round-off, ``ROUNDOFF`` ε max(abs(x)) k_max with k_max the stiffest member's largest
    tangent. ``polish``: finish with Newton least-squares steps (structures up to ``POLISH_LIMIT`` free DOFs),
    which take the residual to round-off. ``max_steps`` bounds the relaxation steps; a run that reaches it
    returns with ``success`` False and says so.

    ``forces``: target axial forces [N] (n_members; NaN where the member's rest length governs) for members of a
    linear law (bars, cables). Their rest lengths are then unknowns: the shape is the one in which they carry
    those forces while the other members keep their rest lengths, and the result's structure has the rest
    lengths that give them (docs/physics.md §16). Such an equilibrium is often unstable at constant force (a
    saddle of the energy, which dynamic relaxation cannot find), so Levenberg–Marquardt finds it from ``x0``.

    Examples
    --------
    >>> found = relax(guess)                       # doctest: +SKIP
    >>> found.success, found.structure.lengths()   # doctest: +SKIP
    """
    s = structure
    if np.any(s.cluster_friction > 0):
        raise ValidationError("relax.structure", "friction at a cluster's pulleys makes the shape depend on the "
                                                 "history: relax frictionless clusters (friction = 0)")
    X, f = _checked(s, x0, load, rtol, max_steps)
    target, goal = _targets(s, forces, polish)
    if target.any():
        x, n_newton = _at_target_forces(s, X, f, target, goal)
        n_steps, n_peaks, history = 0, 0, list[float]()
        s = s.replace(rest_length=_rest_for(s, target, goal, _lengths(s, x.reshape(s.nodes.shape))))
    else:
        x, n_steps, n_peaks, n_newton, history = _relax(s, X, f, rtol, max_steps, polish)
    fic = _Fictitious(Assembler(s), np.where(s.fixed.ravel(), 0.0, f), X)
    res, scale = fic.measure(x)
    miss = float(np.abs(fic.state(x).force - goal)[target].max(initial=0.0))
    ok = res <= max(rtol * scale, fic.floor) and miss <= max(rtol * scale, fic.floor)
    how = (f"{n_newton} Levenberg–Marquardt iterations, {int(target.sum())} members at their target forces to "
           f"{miss:.3g} N" if target.any() else
           f"{n_steps} relaxation steps ({n_peaks} kinetic-energy peaks) and {n_newton} Newton steps")
    msg = (f"in equilibrium to {res:.3g} N ({res / scale:.2g} of the largest force) after {how}" if ok else
           f"not in equilibrium after {how}: the largest residual is {res:.3g} N ({res / scale:.2g} of the "
           f"largest force" + ("" if target.any() else f"; max_steps = {max_steps}") + ")")
    xs = x.reshape(s.nodes.shape)
    return Relaxed(s.replace(nodes=xs), xs, bool(ok), msg, res, scale, n_steps, n_peaks, n_newton,
                   np.asarray(history, dtype=np.float64))


def _relax(s: Structure, X: FloatArray, f: FloatArray, rtol: float, max_steps: int, polish: bool
           ) -> tuple[FloatArray, int, int, int, list[float]]:
    """Kinetic damping (and Newton's finish) from X: positions (flat), steps, peaks, Newton steps, history."""
    fic = _Fictitious(Assembler(s), np.where(s.fixed.ravel(), 0.0, f), X)
    newton = polish and fic.free.size <= POLISH_LIMIT
    x, n_steps, n_peaks, n_newton = X.ravel(), 0, 0, 0
    history: list[float] = []
    # with Newton's finish, relax only into its basin first; relax to rtol itself where Newton stalls
    for tol in ((max(rtol, NEWTON_START), rtol) if newton else (rtol,)):
        x, k, p, h = _kinetic_damping(fic, x, tol, max_steps - n_steps)
        n_steps, n_peaks, history = n_steps + k, n_peaks + p, history + h
        if newton:
            x, i = _polish(fic, x, rtol)
            n_newton += i
        res, scale = fic.measure(x)
        if res <= max(rtol * scale, fic.floor) or n_steps >= max_steps:
            break
    return x, n_steps, n_peaks, n_newton, history


def _at_target_forces(s: Structure, X: FloatArray, f: FloatArray, target: NDArray[np.bool_], goal: FloatArray
                      ) -> tuple[FloatArray, int]:
    """The shape in which the ``target`` members carry ``goal`` and the others follow their laws: the residual
    with the targets as constant forces, driven to zero from X by scipy's Levenberg–Marquardt with the tangent
    as its Jacobian (least squares, so that rigid-body motions and unstable equilibria are no obstacle).
    Returns the positions (flat) and the Jacobian evaluations."""
    fic = _ConstantForce(Assembler(s), np.where(s.fixed.ravel(), 0.0, f), X.ravel(), target, goal)
    x0 = X.ravel().copy()
    free = fic.free
    if free.size == 0:  # every DOF held: the shape is the start's
        return x0, 0

    def positions(z: FloatArray) -> FloatArray:
        x = x0.copy()
        x[free] = z
        return x

    def residual(z: FloatArray) -> FloatArray:
        return fic.residual(positions(z))[0][free]

    def jacobian(z: FloatArray) -> FloatArray:
        x = positions(z)
        st = fic.state(x)
        return -fic.asm.tangent_stiffness_dense(x.reshape(-1, fic.dim), reduced=True, state=st)

    eps = float(np.finfo(float).eps)
    sol = least_squares(residual, x0[free], jac=jacobian, method="lm", xtol=eps, ftol=eps, gtol=eps,
                        max_nfev=LM_EVALUATIONS * max(free.size, 1))
    return positions(sol.x), int(sol.njev or 0)


def _lengths(s: Structure, X: FloatArray) -> FloatArray:
    return np.asarray(np.sqrt(mk.squared_lengths(X, s.members)), dtype=np.float64)


def _rest_for(s: Structure, target: NDArray[np.bool_], goal: FloatArray, length: FloatArray) -> FloatArray:
    """The structure's rest lengths, those in ``target`` replaced by the ones at which a linear member of length
    ``length`` carries ``goal``: t = EA (l − l̄)/l̄, so l̄ = EA l/(EA + t)."""
    EA = s.axial_stiffness
    with np.errstate(invalid="ignore", divide="ignore"):
        rest = np.where(target, EA * length / (EA + np.where(target, goal, 0.0)), s.rest_length)
    return np.asarray(rest, dtype=np.float64)


def _targets(s: Structure, forces: ArrayLike | None, polish: bool) -> tuple[NDArray[np.bool_], FloatArray]:
    """The members with a target force and the targets (NaN elsewhere), validated."""
    if forces is None:
        return np.zeros(s.n_members, dtype=bool), np.full(s.n_members, np.nan)
    goal = np.array(forces, dtype=np.float64).ravel()
    if goal.shape != (s.n_members,):
        raise ValidationError("relax.forces", f"expected {s.n_members} forces (NaN where the rest length governs), "
                                              f"got {goal.size}")
    target = ~np.isnan(goal)
    bad = np.flatnonzero(target & ~np.isfinite(goal))
    if bad.size:
        raise ValidationError("relax.forces", f"member {int(bad[0])}: the target force must be finite or NaN")
    linear = np.array([type(law) in (LinearElastic, Cable) for law in s.laws])[s.law]
    checks = ((target & ~linear, "has a nonlinear law: target forces need a linear bar or cable"),
              (target & s.is_cable & (goal <= 0), "is a cable: its target force must be a tension (> 0)"),
              (target & (goal <= -s.axial_stiffness), "cannot carry it: a compression of EA or more has no rest "
                                                      "length"))
    for bad_mask, problem in checks:
        if bad_mask.any():
            raise ValidationError("relax.forces", f"member {int(np.flatnonzero(bad_mask)[0])} {problem}")
    cm = s.cluster_map
    if cm is not None and (target & cm.mask).any():
        raise ValidationError("relax.forces", "a clustered cable's segments cannot take target forces")
    if target.any() and not (polish and int((~s.fixed).sum()) <= POLISH_LIMIT):
        raise ValidationError("relax.forces", f"target forces need Newton's method: polish = true and at most "
                                              f"{POLISH_LIMIT} free DOFs")
    return target, goal


def _checked(s: Structure, x0: ArrayLike | None, load: ArrayLike | None, rtol: float, max_steps: int
             ) -> tuple[FloatArray, FloatArray]:
    """The start positions and the load (flat), validated with the other arguments."""
    X = s.nodes.copy() if x0 is None else np.array(x0, dtype=np.float64)
    if X.shape != s.nodes.shape or not np.all(np.isfinite(X)):
        raise ValidationError("relax.x0", f"expected finite positions of shape {s.nodes.shape}")
    f = np.zeros(s.n_dofs) if load is None else np.array(load, dtype=np.float64).ravel()
    if f.shape != (s.n_dofs,) or not np.all(np.isfinite(f)):
        raise ValidationError("relax.load", f"expected finite forces of shape {s.nodes.shape}")
    if not (isinstance(max_steps, int) and not isinstance(max_steps, bool) and max_steps >= 1):
        raise ValidationError("relax.max_steps", f"must be a positive integer, got {max_steps!r}")
    if not (isinstance(rtol, (int, float)) and rtol > 0):
        raise ValidationError("relax.rtol", f"must be positive, got {rtol!r}")
    return X, f


class _ConstantForce(_Fictitious):
    """The residual with the members in ``target`` at their target forces ``force`` whatever their length: their
    axial stiffness is gone, their geometric stiffness t/l stays (the tangent of a constant-force member)."""

    def __init__(self, asm: Assembler, f_ext: FloatArray, x0: FloatArray, target: NDArray[np.bool_],
                 force: FloatArray) -> None:
        super().__init__(asm, f_ext, x0)
        self.target, self.force = target, force

    def state(self, x: FloatArray) -> MemberState:
        st = self.asm.member_state(x)
        return replace(st, force=np.where(self.target, self.force, st.force),
                       k_eff=np.where(self.target, 0.0, st.k_eff))


def _kinetic_damping(fic: _Fictitious, x: FloatArray, rtol: float, max_steps: int
                     ) -> tuple[FloatArray, int, int, list[float]]:
    """Leapfrog with unit step until the residual is below ``rtol`` of the force scale. When the kinetic energy
    ½ Σ m v² of a half step falls below the previous one, its peak was near the middle of the last step: the
    positions go back there, x − v/2 (Barnes' correction), and the velocities to zero. Returns the positions, the
    steps, the peaks and the residual at each peak."""
    r, st = fic.residual(x)
    if float(np.abs(r).max(initial=0.0)) <= fic.tolerance(rtol, st) or max_steps <= 0:
        return x, 0, 0, []
    m = _masses(fic.asm, st, fic.dim)
    v = 0.5 * r / m  # a start from rest: the first half step
    ke_old = 0.0
    history: list[float] = []
    n_peaks = 0
    for step in range(1, max_steps + 1):
        x = x + v
        r_new, st = fic.residual(x)
        if float(np.abs(r_new).max(initial=0.0)) <= fic.tolerance(rtol, st):
            return x, step, n_peaks, history
        v_new = v + r_new / m
        ke = 0.5 * float(np.sum(m * v_new * v_new))
        if ke < ke_old:  # past the peak, which was near the middle of the last step: back to it, at rest
            x = x - 0.5 * v
            r, st = fic.residual(x)
            history.append(float(np.abs(r).max(initial=0.0)))
            m = _masses(fic.asm, st, fic.dim)
            v = 0.5 * r / m
            ke_old = 0.0
            n_peaks += 1
        else:
            v, ke_old = v_new, ke
    return x, max_steps, n_peaks, history


def _polish(fic: _Fictitious, x: FloatArray, rtol: float, max_newton: int = 20) -> tuple[FloatArray, int]:
    """Newton's method with least-squares steps on the free DOFs (the minimum-norm step: no rigid-body drift),
    while the residual falls, to well below ``rtol`` of the force scale."""
    free = fic.free
    r, st = fic.residual(x)
    best = float(np.abs(r).max(initial=0.0))
    for i in range(max_newton):
        if best <= max(1e-3 * rtol * fic.scale(st), fic.floor):
            return x, i
        K = fic.asm.tangent_stiffness_dense(x.reshape(-1, fic.dim), reduced=True, state=st)
        du = np.linalg.lstsq(K, r[free], rcond=None)[0]
        trial = x.copy()
        trial[free] += du
        r_t, st_t = fic.residual(trial)
        res = float(np.abs(r_t).max(initial=0.0))
        if not res < best:
            return x, i
        x, r, st, best = trial, r_t, st_t, res
    return x, max_newton
