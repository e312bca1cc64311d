"""Path controllers as objects: each gives the path tangent, the predictor and the constraint of the corrector.

* :class:`LoadControl` – λ is stepped (the classic load control; with a ``prescribed`` pattern in the problem this
  is displacement control of a DOF group).
* :class:`DisplacementControl` – one free DOF (a node and an axis) is stepped and λ becomes an unknown
  (Batoz–Dhatt).
* :class:`ArcLength` – Crisfield's spherical (ψ > 0) / cylindrical (ψ = 0) constraint ‖Δu‖² + ψ² Δλ² = Δs² with
  root selection by the angle to the previous increment, or Riks' normal plane (``variant="riks"``).

A new controller subclasses :class:`Controller` and implements :meth:`~Controller.tangent`,
:meth:`~Controller.predict` and :meth:`~Controller.correction`; :func:`~tensfem.statics.trace_path` calls nothing
else.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import SolverError, ValidationError
from .linear import Linear, null_direction
from .problem import StaticProblem

__all__ = ["ArcLength", "Controller", "DisplacementControl", "LoadControl", "Refused", "StepStart"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepStart:
    """The converged point a step starts from: free displacements u, load factor λ, committed law state."""

    u: FloatArray
    lam: float
    law_state: FloatArray


@dataclass(frozen=True)
class Controller(abc.ABC):
    """Step size settings shared by every controller: the initial ``step``, its bounds, and how the step adapts
    (towards ``target_iterations`` Newton iterations; a step needing more than ``max_iterations`` is cut back)."""

    step: float
    min_step: float | None = None
    max_step: float | None = None
    target_iterations: int = 4
    max_iterations: int = 25

    name = "controller"
    #: reject a converged step whose correction exceeds jump_factor × its predictor (a jump to another branch)
    rejects_jumps = True
    failure_hint = "a snap-back or limit point this controller cannot pass — try ArcLength"

    def bounds(self) -> tuple[float, float]:
        lo = self.min_step if self.min_step is not None else abs(self.step) * 1e-6
        hi = self.max_step if self.max_step is not None else abs(self.step) * 10
        return lo, hi

    def psi2(self) -> float:
        """Weight ψ² of λ in the step metric (1 for controllers that only need a direction)."""
        return 1.0

    def check(self, problem: StaticProblem) -> None:
        """Raise a ValidationError when the controller does not fit the problem."""
        if self.step == 0 or not math.isfinite(self.step):
            raise ValidationError(f"{type(self).__name__}.step", f"must be non-zero and finite, got {self.step!r}")
        if self.min_step is not None and self.max_step is not None and self.min_step > self.max_step:
            raise ValidationError(f"{type(self).__name__}.min_step", f"{self.min_step!r} exceeds max_step = "
                                                                     f"{self.max_step!r}")

    @abc.abstractmethod
    def tangent(self, problem: StaticProblem, lin: Linear, prev: FloatArray | None) -> FloatArray:
        """Unit path tangent (du, dλ) at the current point, oriented by the controller."""

    @abc.abstractmethod
    def predict(self, problem: StaticProblem, start: StepStart, lin: Linear, t: FloatArray, ds: float,
                lam_max: float | None) -> FloatArray | Refused:
        """Predicted increment (du, dλ), or why there is none (a fatal :class:`Refused` stops the trace)."""

    @abc.abstractmethod
    def correction(self, problem: StaticProblem, lin: Linear, R: FloatArray, u: FloatArray, lam: float,
                   start: StepStart, pred: FloatArray, ds: float) -> tuple[FloatArray, float]:
        """Newton correction (δu, δλ) of the residual R with the controller's constraint."""


@dataclass(frozen=True)
class Refused:
    """A predictor or a step that gave no point: why, and whether the trace must stop (``fatal``: a smaller step
    cannot help) or may cut the step back and retry."""

    reason: str
    fatal: bool = False


def psi_norm(v: FloatArray, psi2: float) -> float:
    """√(‖u‖² + ψ² λ²) of an increment (u, λ) (inf, not OverflowError, past the float range: a float's ** 2
    raises)."""
    lam = float(v[-1])
    return math.sqrt(float(v[:-1] @ v[:-1]) + psi2 * (lam * lam))


def _unit(t: FloatArray, psi2: float) -> FloatArray:
    nrm = psi_norm(t, psi2)
    return t / (nrm if nrm > 0 else float(np.linalg.norm(t)))


@dataclass(frozen=True)
class LoadControl(Controller):
    """Step λ by ``step`` (adapted). Needs a regular K_ff unless λ scales a prescribed pattern; lands exactly on
    ``lam_max``."""

    name = "load"

    def tangent(self, problem: StaticProblem, lin: Linear, prev: FloatArray | None) -> FloatArray:
        n = lin.K.shape[0]
        t = np.append(lin.Kq, 1.0) if lin.fact is not None else np.append(np.zeros(n), 1.0)
        return t / float(np.linalg.norm(t))

    def predict(self, problem: StaticProblem, start: StepStart, lin: Linear, t: FloatArray, ds: float,
                lam_max: float | None) -> FloatArray | Refused:
        dlam = ds if lam_max is None else min(ds, lam_max - start.lam)
        if lin.fact is not None:
            return np.append(lin.Kq * dlam, dlam)
        if problem.has_prescribed:
            # singular K_ff (e.g. a zero-prestress start): move only the prescribed DOFs and let the corrector
            # work on the tangent at the new λ, which the prescribed motion stiffens
            return np.append(np.zeros(start.u.size), dlam)
        return Refused(f"K_ff is singular at λ = {start.lam:.6g}; load control cannot start here (use ArcLength)",
                       fatal=True)

    def correction(self, problem: StaticProblem, lin: Linear, R: FloatArray, u: FloatArray, lam: float,
                   start: StepStart, pred: FloatArray, ds: float) -> tuple[FloatArray, float]:
        return lin.solve(-R), 0.0


@dataclass(frozen=True)
class DisplacementControl(Controller):
    """Step the displacement of ``node`` along ``axis`` (0/1/2 or "x"/"y"/"z") by ``step`` [m], its sign the
    direction (positive: along +axis); λ is an unknown."""

    node: int = 0
    axis: int | str = 0
    name = "displacement"

    def check(self, problem: StaticProblem) -> None:
        super().check(problem)
        problem.unknown_index(self.node, self.axis)

    def _dof(self, problem: StaticProblem) -> int:
        return problem.unknown_index(self.node, self.axis)

    def tangent(self, problem: StaticProblem, lin: Linear, prev: FloatArray | None) -> FloatArray:
        n = lin.K.shape[0]
        a = np.zeros(n)
        a[self._dof(problem)] = 1.0 if self.step > 0 else -1.0
        du, dl = lin.bordered(a, 0.0, None, 1.0)
        t = np.append(du, dl)
        return t / float(np.linalg.norm(t))

    def predict(self, problem: StaticProblem, start: StepStart, lin: Linear, t: FloatArray, ds: float,
                lam_max: float | None) -> FloatArray | Refused:
        tu = t[self._dof(problem)]
        if abs(tu) < 1e-14 * np.linalg.norm(t):
            return Refused("the controlled DOF does not move along the path", fatal=True)
        return t * (ds / tu)

    def correction(self, problem: StaticProblem, lin: Linear, R: FloatArray, u: FloatArray, lam: float,
                   start: StepStart, pred: FloatArray, ds: float) -> tuple[FloatArray, float]:
        dof = self._dof(problem)
        a = np.zeros(u.size)
        a[dof] = 1.0
        g = (u[dof] - start.u[dof]) - float(pred[dof])
        return lin.bordered(a, 0.0, -R, -g)


#: the largest ψ an arc-length controller takes (ψ² must be a finite float)
MAX_PSI = 1e150


@dataclass(frozen=True)
class ArcLength(Controller):
    """Arc-length control with arc increment ``step`` [m of free-DOF displacement].

    variant : "crisfield" (spherical if ``psi`` > 0, cylindrical if 0) or "riks" (normal plane).
    psi : scale turning λ into the displacement units of the arc length.
    """

    variant: Literal["crisfield", "riks"] = "crisfield"
    psi: float = 0.0
    name = "arc-length"
    rejects_jumps = False
    failure_hint = "arc-length failed after its cut-backs"

    def check(self, problem: StaticProblem) -> None:
        super().check(problem)
        if self.variant not in ("crisfield", "riks"):
            raise ValidationError("ArcLength.variant", f"must be 'crisfield' or 'riks', got {self.variant!r}")
        if not (math.isfinite(self.psi) and 0 <= self.psi <= MAX_PSI):
            raise ValidationError("ArcLength.psi", f"must lie in [0, {MAX_PSI:g}] (ψ² must stay finite), got "
                                                   f"{self.psi!r}")

    def psi2(self) -> float:
        return self.psi**2

    def tangent(self, problem: StaticProblem, lin: Linear, prev: FloatArray | None) -> FloatArray:
        psi2 = self.psi2()
        if prev is None:
            t = np.append(lin.Kq, 1.0) if lin.fact is not None else np.append(null_direction(lin.K, lin.q), 0.0)
            return _unit(t, psi2)
        # border with the previous tangent in the arc-length metric: (t_u, ψ² t_λ)·t = 1 keeps the direction
        du, dl = lin.bordered(prev[:-1].copy(), psi2 * float(prev[-1]), None, 1.0)
        return _unit(np.append(du, dl), psi2)

    def predict(self, problem: StaticProblem, start: StepStart, lin: Linear, t: FloatArray, ds: float,
                lam_max: float | None) -> FloatArray | Refused:
        return t * ds

    def correction(self, problem: StaticProblem, lin: Linear, R: FloatArray, u: FloatArray, lam: float,
                   start: StepStart, pred: FloatArray, ds: float) -> tuple[FloatArray, float]:
        psi2 = self.psi2()
        Du, Dl = u - start.u, lam - start.lam
        if self.variant == "crisfield" and lin.fact is not None:
            return _crisfield(lin, R, Du, Dl, ds, psi2)
        if self.variant == "riks":  # normal plane through the predictor
            a = pred[:-1]
            b = psi2 * float(pred[-1]) if psi2 > 0 else 0.0
            g = float(a @ (Du - pred[:-1])) + b * (Dl - float(pred[-1]))
        else:  # spherical constraint linearized (singular K)
            a, b = 2 * Du, 2 * psi2 * Dl
            g = float(Du @ Du) + psi2 * Dl * Dl - ds * ds
        return lin.bordered(a, b, -R, -g)


def _crisfield(lin: Linear, R: FloatArray, Du: FloatArray, Dl: float, ds: float, psi2: float
               ) -> tuple[FloatArray, float]:
    """One Crisfield iteration: δu = δu_R + δλ δu_q on the sphere ‖Δu‖² + ψ²Δλ² = Δs²."""
    duR = lin.solve(-R)
    duq = lin.Kq
    w = Du + duR
    a1 = float(duq @ duq) + psi2
    a2 = 2 * float(duq @ w) + 2 * psi2 * Dl
    a3 = float(w @ w) + psi2 * Dl * Dl - ds * ds
    disc = a2 * a2 - 4 * a1 * a3
    if not a1 > 0:  # the load's response underflowed (a load near 1e-300 N) and ψ = 0
        raise SolverError("the load's displacement response is too small to measure an arc length by; scale the load "
                          "up or give psi")
    if disc < 0:
        raise SolverError("complex roots in the arc-length constraint")
    sq = math.sqrt(disc)
    best: tuple[float, float] | None = None
    for dl in ((-a2 + sq) / (2 * a1), (-a2 - sq) / (2 * a1)):
        new_u = w + dl * duq
        cos = float(new_u @ Du) + psi2 * (Dl + dl) * Dl  # angle with the current increment (Crisfield)
        if best is None or cos > best[0]:
            best = (cos, dl)
    assert best is not None
    return duR + best[1] * duq, best[1]
