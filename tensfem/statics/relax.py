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

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..assembly import Assembler, MemberState
from ..errors import ValidationError
from ..structure import Structure

__all__ = ["Relaxed", "relax"]

FloatArray = NDArray[np.float64]

#: the dense least-squares polish is used up to this many free DOFs (beyond: dynamic relaxation alone)
POLISH_LIMIT = 3000
#: with the polish, dynamic relaxation first stops at this residual (relative to the force scale): Newton's basin
NEWTON_START = 1e-4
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

    def residual(self, x: FloatArray) -> tuple[FloatArray, MemberState]:
        st = self.asm.member_state(x)
        r = self.f_ext - self.asm.internal_force(x, st).ravel()
        out = np.zeros_like(r)
        out[self.free] = r[self.free]
        return out, st


def relax(structure: Structure, x0: ArrayLike | None = None, *, load: ArrayLike | None = None, rtol: float = 1e-12,
          max_steps: int = 200_000, polish: bool = True) -> Relaxed:
    """The equilibrium shape of ``structure`` (its members' rest lengths and stiffnesses, its supports) under
    ``load`` [N] (n_nodes × dim; default none), relaxed from ``x0`` (default: its nodes) by kinetic damping.

    Converged when the largest free-DOF residual is below ``rtol`` times the force scale (the largest member force
    or load), or below its round-off, ``ROUNDOFF`` ε max(abs(x)) k_max with k_max the stiffest member's largest
    tangent. ``polish``: finish with Newton least-squares steps (structures up to ``POLISH_LIMIT`` free DOFs),
    which take the residual to round-off. ``max_steps`` bounds the relaxation steps; a run that reaches it
    returns with ``success`` False and says so.

    Examples
    --------
    >>> found = relax(guess)                       # doctest: +SKIP
    >>> found.success, found.structure.lengths()   # doctest: +SKIP
    """
    s = structure
    X, f = _checked(s, x0, load, rtol, max_steps)
    asm = Assembler(s)
    fic = _Fictitious(asm, np.where(s.fixed.ravel(), 0.0, f), X)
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
    res, scale = fic.measure(x)
    ok = res <= max(rtol * scale, fic.floor)
    msg = (f"in equilibrium to {res:.3g} N ({res / scale:.2g} of the largest force) after {n_steps} relaxation "
           f"steps ({n_peaks} kinetic-energy peaks) and {n_newton} Newton steps" if ok else
           f"not in equilibrium after {n_steps} relaxation steps: the largest residual is {res:.3g} N "
           f"({res / scale:.2g} of the largest force; max_steps = {max_steps})")
    xs = x.reshape(s.nodes.shape)
    return Relaxed(s.replace(nodes=xs), xs, bool(ok), msg, res, scale, n_steps, n_peaks, n_newton,
                   np.asarray(history, dtype=np.float64))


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
