"""Stable time step of an explicit scheme: h_crit = (scheme stability limit) / ω_max.

ω_max is the highest natural frequency of the linearised system, found by Lanczos (scipy ``eigsh``) on the
mass-scaled tangent M^-1/2 K M^-1/2 of the free DOFs; when Lanczos fails (or ``method="bound"``) the block
Gershgorin bound of :meth:`Model.omega_bound` is used instead (an upper bound, so the step is conservative).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from ..errors import ValidationError
from .integrators import SplitScheme
from .model import TrussModel

__all__ = ["TimeStepEstimate", "critical_time_step", "highest_frequency"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TimeStepEstimate:
    omega_max: float  # rad/s
    method: str  # "lanczos", "dense" or "bound"
    omega_bound: float  # Gershgorin bound at the same state
    critical: float  # s, for the scheme
    scheme: str


def highest_frequency(model: TrussModel, x: NDArray[np.float64],
                      method: Literal["auto", "lanczos", "bound"] = "auto", stiffest: bool = False
                      ) -> tuple[float, str]:
    """ω_max at state x, or with every member at its stiffest (``stiffest=True``, see Model.stiffest_state)."""
    st = model.stiffest_state(x) if stiffest else model.member_state(x)
    bound = model.omega_bound(x, st)
    if method == "bound":
        return bound, "bound"
    K = model.tangent(x, st)
    n = K.shape[0]
    if n == 0:
        return 0.0, "dense"
    s = sp.diags(1.0 / np.sqrt(model.free_mass))
    D = (s @ K @ s).tocsr()
    _check_finite(D, model)
    if n <= 300:
        w = np.linalg.eigvalsh(D.toarray())
        return math.sqrt(max(float(w[-1]), 0.0)), "dense"
    try:
        # a fixed start vector: ARPACK's default is random, which would make dt (and the run) irreproducible
        start = np.random.default_rng(0).uniform(0.5, 1.5, n)
        w = spla.eigsh(D, k=1, which="LA", tol=1e-4, maxiter=5000, v0=start, return_eigenvectors=False)
        return math.sqrt(max(float(w[0]), 0.0)), "lanczos"
    except (spla.ArpackNoConvergence, spla.ArpackError) as exc:
        log.warning("Lanczos did not converge (%s); using the Gershgorin bound", exc)
        return bound, "bound"


def _check_finite(D: sp.csr_matrix, model: TrussModel) -> None:
    """Refuse a mass-scaled tangent M^-1/2 K M^-1/2 that overflows (a mass of 1e-308 kg under a stiffness of
    100 N/m): no step is stable there, and the eigensolver would fail inside."""
    if np.isfinite(D.data).all():
        return
    entry = int(np.flatnonzero(~np.isfinite(D.data))[0])
    row = int(np.searchsorted(D.indptr, entry, side="right")) - 1  # the free DOF whose row holds it
    node = int(np.flatnonzero(~model.structure.fixed.ravel())[row] // model.structure.dim)
    raise ValidationError("Structure.node_mass", f"node {node}'s stiffness over its mass overflows (k/m above "
                          "1.8e308 s⁻²): no explicit step is stable; give the light nodes more mass or fix them", node)


def critical_time_step(model: TrussModel, x: NDArray[np.float64], scheme: SplitScheme,
                       method: Literal["auto", "lanczos", "bound"] = "auto", stiffest: bool = True
                       ) -> TimeStepEstimate:
    """Largest stable step of ``scheme`` (inf for a structure with no stiffness).

    With ``stiffest=True`` (the default) the estimate holds for every state the run can reach while the
    geometric stiffness stays small against the material one: all cables taut, the chain law at its steepest
    (its contact lock). ``simulate`` re-checks the actual state during the run.
    """
    w, how = highest_frequency(model, x, method, stiffest)
    if model.ground is not None:  # a node pressed into the ground adds k_c/m to its row (Weyl: ω² ≤ ω_K² + k_c/m)
        m = model.structure.node_mass[~model.structure.fixed.all(axis=1)]
        w = math.sqrt(w * w + model.ground.stiffness / float(m.min(initial=math.inf)))
        how += " + ground"
    for sk in model.strikers:  # the striker's node against all its targets at once, a target against the face
        nodes = np.append(np.asarray(sk.targets), sk.node)
        m = model.structure.node_mass[nodes]
        m = m[m > 0]
        w = math.sqrt(w * w + sk.stiffness * (nodes.size - 1) / float(m.min(initial=math.inf)))
        how += " + striker"
    crit = scheme.stability_limit / w if w > 0 else math.inf
    rate = model.velocity_stage_rate(x)
    if rate > 0:  # the velocity stage's Heun rule over h/2 is stable for h/2 · λ_max(M⁻¹C) ≤ 2
        crit = min(crit, 4.0 / rate)
    st = model.stiffest_state(x) if stiffest else model.member_state(x)
    return TimeStepEstimate(w, how + (" (stiffest members)" if stiffest else ""), model.omega_bound(x, st), crit,
                            scheme.name)
