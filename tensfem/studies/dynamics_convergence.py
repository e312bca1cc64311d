"""Work–precision of the explicit integrators against scipy's RK45 (MATLAB ode45's analogue) and DOP853.

Done the way DiffEqDevTools does it:

* every case has a reference independent of the methods measured — the exact solution, or DOP853 at a tight
  rtol checked against PEFRL at 1 % of its critical step; their difference is the case's *floor*, below which no
  error can be resolved. The tightest affordable rtol depends on the force's smoothness: the chain's C¹ PCHIP law
  allows 1e-12, the lattice's slack cables (kinks in the force) cost DOP853 ×10 evaluations per decade of rtol
  beyond 1e-10 (measured: 4e4 evaluations at 1e-10, 4e5 at 1e-11, 4e6 at 1e-12), so its reference stops at 1e-10;
* the observable is the full state (all positions) at fixed sample times, a smooth function of the state: the
  error is max over nodes and sample times of |x − x_ref|, divided by the largest displacement of the reference
  (relative, dimensionless); the energy error max |E − E0| / |E0| is reported beside it;
* timing is the minimum of several runs, the maximum shown beside it;
* orders are fitted for the fixed-step schemes only, in dt, over the asymptotic range (error above 10 × the floor and
  below 1e-2) with at least 4 points, with the standard error and R² of the fit; adaptive schemes are shown as
  error against rtol and against force evaluations, with no "order".

Cases: (a) the lowest mode of a fixed–fixed linear mass–spring chain (exact solution); (b) a 150-disc tensegrity
chain struck at 1 m/s (the tabulated t-prism law: C¹ PCHIP pieces); (c) a 3×6 strip of X-modules struck at 5 m/s
(cables that go slack: a force with kinks).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..builders import chain
from ..dynamics import INTEGRATORS, Recorder, Trajectory, TrussModel, critical_time_step, simulate, simulate_reference
from ..progress import Task, task
from ..structure import Structure
from .cases import prism_law

__all__ = ["ADAPTIVE", "FIXED_STEP", "OrderFit", "WorkPrecisionCase", "WorkPrecisionRow", "chain_wave_case",
           "fitted_order", "lattice_case", "smooth_case", "work_precision"]

FIXED_STEP = ("verlet", "yoshida4", "pefrl")
ADAPTIVE = ("RK45", "DOP853")
FloatArray = NDArray[np.float64]
ERROR_LABEL = "max |x − x_ref| over nodes and sample times / max |x_ref − x0| (relative)"


@dataclass
class WorkPrecisionCase:
    """A model, its initial state, sample times and the reference positions at them."""

    name: str
    tag: str
    model: TrussModel
    x0: FloatArray
    v0: FloatArray
    t_end: float
    samples: int
    reference: str = ""  # what the reference is
    x_ref: FloatArray = field(default_factory=lambda: np.zeros(0))  # (samples + 1, n_nodes, dim)
    ref_rtol: float = 0.0  # the reference's rtol (0: exact); no adaptive run goes tighter than 10 × this
    floor: float = 0.0  # the smallest error the reference resolves
    floor_note: str = ""

    @property
    def times(self) -> FloatArray:
        return np.linspace(0.0, self.t_end, self.samples + 1)

    @property
    def scale(self) -> float:
        return float(np.abs(self.x_ref - self.x_ref[0][None]).max())

    def error(self, x: FloatArray) -> float:
        return float(np.abs(x - self.x_ref).max() / self.scale)


@dataclass(frozen=True)
class WorkPrecisionRow:
    case: str  # the case's tag (smooth, chain, lattice)
    method: str
    dt: float  # nan for the adaptive schemes
    rtol: float  # nan for the fixed-step schemes
    error: float
    energy_error: float
    wall_min_s: float
    wall_max_s: float
    force_evaluations: int
    status: int


@dataclass(frozen=True)
class OrderFit:
    """Slope of log error against log dt over the asymptotic range, its standard error, R² and points used."""

    order: float
    stderr: float
    r2: float
    n_points: int


def _fixed(case: WorkPrecisionCase, method: str, dt: float, backend: str = "numpy") -> Trajectory:
    every_t = case.t_end / case.samples
    per = max(1, math.ceil(every_t / dt - 1e-9))
    return simulate(case.model, case.x0, case.v0, case.t_end, integrator=method, dt=every_t / per,
                    record=Recorder(every=per, fields=("x",)), max_drift=10.0, backend=backend)


def _adaptive(case: WorkPrecisionCase, method: str, rtol: float) -> Trajectory:
    scale = float(np.abs(case.x0).max()) or 1.0
    return simulate_reference(case.model, case.x0, case.v0, case.t_end, method=method, rtol=rtol,
                              atol=rtol * 1e-3 * scale, t_eval=case.times, fields=("x",))


def _numerical_reference(case: WorkPrecisionCase, rtol: float) -> WorkPrecisionCase:
    """DOP853 at ``rtol``, checked against PEFRL at 1 % of its critical step (numba when installed)."""
    ref = _adaptive(case, "DOP853", rtol)
    case.x_ref = ref.recorded("x")
    case.ref_rtol = rtol
    case.reference = f"DOP853 at rtol {rtol:g} ({ref.n_force} force evaluations)"
    crit = critical_time_step(case.model, case.x0, INTEGRATORS["pefrl"]).critical
    check = _fixed(case, "pefrl", 0.01 * crit, backend="auto")
    case.floor = case.error(check.recorded("x"))
    case.floor_note = (f"DOP853 (rtol {rtol:g}) and PEFRL at 1 % of its critical step differ by {case.floor:.2g}: "
                       "errors below that are not resolved")
    return case


def smooth_case(n: int = 12, k: float = 1000.0, m: float = 0.01, a: float = 0.01, amp: float = 1e-4
                ) -> WorkPrecisionCase:
    """The lowest mode of a fixed–fixed mass–spring chain, two periods: exact solution."""
    X = np.arange(n + 2, dtype=float)[:, None] * a
    C = np.c_[np.arange(n + 1), np.arange(1, n + 2)]
    fixed = np.zeros((n + 2, 1), bool)
    fixed[[0, -1]] = True
    model = TrussModel(Structure(X, C, "bar", stiffness=k, node_mass=m, fixed=fixed))
    shape = np.sin(np.pi * np.arange(n + 2) / (n + 1))[:, None]
    w1 = 2 * math.sqrt(k / m) * math.sin(math.pi / (2 * (n + 1)))
    case = WorkPrecisionCase("smooth oscillation (lowest mode of a 12-mass chain)", "smooth", model,
                             X + amp * shape, np.zeros_like(X), 2 * 2 * math.pi / w1, 32, "the exact solution")
    case.x_ref = X[None] + amp * shape[None] * np.cos(w1 * case.times)[:, None, None]
    # round-off: positions of up to 0.13 m carry a motion of 1e-4 m, and thousands of steps add up
    case.floor = 50 * np.finfo(float).eps * float(np.abs(case.x_ref).max()) / case.scale
    case.floor_note = (f"the exact solution; the floor is round-off ({case.floor:.1g}: 50 ε_mach × max |x| over the "
                       f"amplitude {amp:g} m)")
    return case


def chain_wave_case(n_discs: int = 150, v0: float = 1.0, t_end: float = 0.08, ref_rtol: float = 1e-12
                    ) -> WorkPrecisionCase:
    """A tensegrity chain struck at v0: the leading wave through the tabulated t-prism law."""
    law, _ = prism_law(regularization="lock")  # the kinked lock at eps_cut, as this study always used
    ch = chain(law, n_discs=n_discs)
    model = TrussModel(ch.structure, ch.external_force)
    v = np.zeros_like(ch.x0)
    v[0, 0] = v0
    return _numerical_reference(WorkPrecisionCase(f"tensegrity chain ({n_discs} discs, v0 = {v0:g} m/s)", "chain",
                                                  model, ch.x0, v, t_end, 16), ref_rtol)


def lattice_case(rows: int = 3, cols: int = 6, v0: float = 5.0, t_end: float = 0.005, ref_rtol: float = 1e-10
                 ) -> WorkPrecisionCase:
    """A small 2D strip (docs/physics.md §5) struck at its central left cell, right base fixed."""
    from ..builders.strip2d import strip2d

    st = strip2d(rows, cols)
    fixed = np.zeros_like(st.structure.fixed)
    fixed[st.structure.node_set("right_base")] = True
    s = st.structure.replace(fixed=fixed)
    v = np.zeros_like(s.nodes)
    v[s.node_set("impact"), 0] = v0
    return _numerical_reference(WorkPrecisionCase(f"lattice ({rows}×{cols} strip, v0 = {v0:g} m/s)", "lattice",
                                                  TrussModel(s), s.nodes, v, t_end, 10), ref_rtol)


def _timed(run: Callable[[], Trajectory], repeats: int) -> tuple[Trajectory, float, float]:
    walls = []
    tr: Trajectory | None = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        tr = run()
        walls.append(time.perf_counter() - t0)
    assert tr is not None
    return tr, min(walls), max(walls)


def work_precision(case: WorkPrecisionCase,
                   fractions: Sequence[float] = (0.8, 0.4, 0.2, 0.1, 0.05, 0.025, 0.0125),
                   rtols: Sequence[float] = (1e-3, 1e-5, 1e-7, 1e-9, 1e-11, 1e-12), repeats: int = 3,
                   progress: Callable[[str], None] | None = None) -> list[WorkPrecisionRow]:
    """Each fixed-step scheme at ``fractions`` of its own critical step, each adaptive one at ``rtols``."""
    rows: list[WorkPrecisionRow] = []
    adaptive_rtols = [r for r in rtols if r >= 10 * case.ref_rtol]
    n_runs = len(FIXED_STEP) * len(fractions) + len(ADAPTIVE) * len(adaptive_rtols)
    with task(f"convergence {case.tag}", n_runs, "runs") as bar:
        for name in FIXED_STEP:
            crit = critical_time_step(case.model, case.x0, INTEGRATORS[name]).critical
            for f in fractions:
                def fixed(h: float = f * crit, name: str = name) -> Trajectory:
                    return _fixed(case, name, h)

                tr, lo, hi = _timed(fixed, repeats)
                rows.append(WorkPrecisionRow(case.tag, name, tr.dt, math.nan, case.error(tr.recorded("x")),
                                             tr.energy_drift, lo, hi, tr.n_force, tr.status))
                _told(bar, progress, f"{case.tag}: {name} dt = {tr.dt:.3g} s")
        for name in ADAPTIVE:
            for r in adaptive_rtols:
                def adaptive(rtol: float = r, name: str = name) -> Trajectory:
                    return _adaptive(case, name, rtol)

                tr, lo, hi = _timed(adaptive, repeats)
                rows.append(WorkPrecisionRow(case.tag, name, math.nan, r, case.error(tr.recorded("x")),
                                             tr.energy_drift, lo, hi, tr.n_force, tr.status))
                _told(bar, progress, f"{case.tag}: {name} rtol = {r:g}")
    return rows


def _told(bar: Task, progress: Callable[[str], None] | None, what: str) -> None:
    bar.advance(1, what)
    if progress:
        progress(what)


def fitted_order(dt: FloatArray, err: FloatArray, floor: float) -> OrderFit | None:
    """The order in dt over the asymptotic range (10 × floor < error < 1e-2), or None with fewer than 4 points."""
    m = np.isfinite(err) & (err > 10 * floor) & (err < 1e-2)
    if m.sum() < 4:
        return None
    x, y = np.log(dt[m]), np.log(err[m])
    (p, c), cov = np.polyfit(x, y, 1, cov=True)
    r2 = 1 - float(np.sum((y - (p * x + c)) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300))
    return OrderFit(float(p), float(math.sqrt(cov[0, 0])), r2, int(m.sum()))
