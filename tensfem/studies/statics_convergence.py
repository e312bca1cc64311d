"""Error against run time for the static solvers (two-string and von Mises, exact curves known).

Two kinds of error are measured, both **relative** to the largest |force| on the traced range:

* *pointwise*: the converged points against the exact law, which only the Newton tolerance controls;
* *curve*: the piecewise-linear curve through the converged points against the exact curve on a dense grid,
  which the step size controls (second order).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..builders import two_string, von_mises
from ..documents import Document
from ..statics import ArcLength, StaticProblem, trace_path
from .cases import trace_two_string

__all__ = ["statics_work_precision"]


def _curve_error(u: np.ndarray, f: np.ndarray, exact: Callable[[np.ndarray], np.ndarray], u_max: float,
                 f_max: float) -> float:
    grid = np.linspace(0, u_max, 4001)
    return float(np.max(np.abs(np.interp(grid, u, f) - exact(grid))) / f_max)


def statics_work_precision(repeats: int = 3) -> list[Document]:
    """Rows of (case, controller, step, rtol, errors, wall time, steps, factorizations)."""
    rows: list[Document] = []
    ts = two_string()
    u_max = 0.5 * ts.l0
    f_max = float(np.abs(ts.k * 2 * (np.hypot(ts.l0, u_max) - ts.lbar) * u_max / np.hypot(ts.l0, u_max)))

    def exact_ts(y: np.ndarray) -> np.ndarray:
        from ..builders.two_string import exact_force

        return exact_force(y, ts.k, ts.l0, ts.lbar)

    for n_steps in (5, 10, 20, 40, 80, 160):
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            c = trace_two_string(ts, "transverse", u_max=u_max, step=u_max / n_steps)
            best = min(best, time.perf_counter() - t0)
        rows.append(dict(case="two-string", controller="displacement", step=u_max / n_steps, rtol=1e-11,
                         pointwise_error=float(np.max(np.abs(c.force - c.exact)) / f_max),
                         curve_error=_curve_error(c.displacement, c.force, exact_ts, u_max, f_max),
                         wall_s=best, steps=c.path.n_points - 1, factorizations=c.path.n_factorizations))
    vm = von_mises()
    f = np.zeros((3, 2))
    f[2, 1] = -1.0
    pb = StaticProblem(vm.structure, load=f)
    w_max = 2.0 * vm.h
    p_max = float(vm.load_exact(vm.limit_points()[0]))
    for variant in ("crisfield", "riks"):
        for ds in (0.04, 0.02, 0.01, 0.005, 0.0025):
            for rtol in (1e-4, 1e-11):
                best = np.inf
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    path = trace_path(pb, ArcLength(step=ds, max_step=ds, variant=variant, target_iterations=50),
                                      stop=lambda x, lam: vm.h - x[2, 1] >= w_max, max_steps=2000, rtol=rtol,
                                      stability=False)
                    best = min(best, time.perf_counter() - t0)
                w = vm.h - np.array([x[2, 1] for x in path.x])
                lam = path.load_factor
                rows.append(dict(case="von Mises", controller=f"arc-length ({variant})", step=ds, rtol=rtol,
                                 pointwise_error=float(np.max(np.abs(lam - vm.load_exact(w))) / p_max),
                                 curve_error=_curve_error(w, lam, vm.load_exact, w_max, p_max),
                                 wall_s=best, steps=path.n_points - 1, factorizations=path.n_factorizations))
    return rows
