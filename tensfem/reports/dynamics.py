"""Writers for ``tensfem convergence`` (work–precision) and ``tensfem stability`` (extreme cases)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..documents import Document
from ..formats.files import write_csv, write_json, write_text
from ..studies.dynamics_convergence import ERROR_LABEL, OrderFit, WorkPrecisionCase, WorkPrecisionRow
from . import plots
from .markdown import environment, footer, md_table

__all__ = ["write_convergence", "write_stability"]


NOMINAL = {"verlet": 2, "yoshida4": 4, "pefrl": 4}
EVALS_PER_STEP = {"verlet": 1, "yoshida4": 3, "pefrl": 4}


def _winners(rows: Sequence[WorkPrecisionRow], floor: float) -> list[str]:
    """For each target above the floor: the method that reaches it in the least (minimum) wall time, and the one
    that needs the fewest force evaluations."""
    lines = []
    methods = list(dict.fromkeys(r.method for r in rows))
    for target in (1e-2, 1e-4, 1e-6, 1e-8, 1e-10):
        if target <= 10 * floor:
            lines.append(f"- error ≤ {target:g}: below what the reference resolves (floor {floor:.2g})")
            continue
        best: dict[str, tuple[float, int]] = {}
        for m in methods:
            ok = [(r.wall_min_s, r.force_evaluations) for r in rows if r.method == m and r.error <= target]
            if ok:
                best[m] = (min(w for w, _ in ok), min(n for _, n in ok))
        if not best:
            lines.append(f"- error ≤ {target:g}: reached by no method in this sweep")
            continue
        fast = min(best, key=lambda k: best[k][0])
        cheap = min(best, key=lambda k: best[k][1])
        others = ", ".join(f"{k} {v[0] * 1e3:.3g} ms / {v[1]} evaluations" for k, v in
                           sorted(best.items(), key=lambda kv: kv[1][0]))
        lines.append(f"- error ≤ {target:g}: fastest **{fast}**, fewest force evaluations **{cheap}** ({others})")
    return lines


def _why(orders: dict[str, OrderFit | None]) -> str:
    """What decides the ranking: the observed orders against the nominal ones, and the cost per step."""
    parts = []
    for m, fit in orders.items():
        if fit is None:
            parts.append(f"{m}: too few points in the asymptotic range for an order")
        else:
            low = fit.order < NOMINAL[m] - 0.5
            parts.append(f"{m} {fit.order:.2f} (nominal {NOMINAL[m]}, {EVALS_PER_STEP[m]} force evaluation"
                         f"{'s' if EVALS_PER_STEP[m] > 1 else ''} per step" + (", order lost: the force is not "
                                                                              "smooth enough" if low else "") + ")")
    return ("Why: a fixed-step scheme of order p needs ∝ e^(−1/p) steps for an error e, times its force evaluations "
            "per step, so the cheap Verlet wins at loose targets and a 4th-order scheme at tight ones — as long as it "
            "keeps its order. Observed orders: " + "; ".join(parts) + ". RK45 and DOP853 choose their steps "
            "themselves; they are not symplectic, so their energy error grows with time (the energy column).")


def _case_table(rows: Sequence[WorkPrecisionRow]) -> str:
    def f(v: float) -> object:
        return v if math.isfinite(v) else "–"

    return md_table(["method", "dt [s]", "rtol", "error (rel.)", "energy error (rel.)", "wall min [ms]",
                     "wall max [ms]", "force evaluations"],
                    [[r.method, f(r.dt), f(r.rtol), r.error, r.energy_error, r.wall_min_s * 1e3, r.wall_max_s * 1e3,
                      r.force_evaluations] for r in rows], ".3g")


def _order_table(orders: dict[str, OrderFit | None]) -> str:
    return md_table(["scheme", "order in dt", "± std. error", "R²", "points", "nominal"],
                    [[m, f.order if f else "–", f.stderr if f else "–", f.r2 if f else "–", f.n_points if f else 0,
                      NOMINAL[m]] for m, f in orders.items()], ".3g")


def _case_plots(case: WorkPrecisionCase, rows: Sequence[WorkPrecisionRow], out: Path) -> list[str]:
    dicts = [dict(vars(r)) for r in rows]
    ylabel = f"error: {ERROR_LABEL}"
    a = plots.plot_work_precision(dicts, out / f"{case.tag}_error_vs_time.png", "wall_min_s", "error", "method",
                                  "wall time [s] (minimum of the repeats)", ylabel, f"{case.name}: error vs time",
                                  floor=case.floor, order="force_evaluations")
    b = plots.plot_work_precision(dicts, out / f"{case.tag}_error_vs_work.png", "force_evaluations", "error",
                                  "method", "force evaluations", ylabel, f"{case.name}: error vs work",
                                  floor=case.floor)
    fixed = [d for d in dicts if d["method"] in NOMINAL]
    c = plots.plot_work_precision(fixed, out / f"{case.tag}_error_vs_dt.png", "dt", "error", "method",
                                  "time step dt [s]", ylabel, f"{case.name}: fixed-step schemes", floor=case.floor)
    adaptive = [d for d in dicts if d["method"] not in NOMINAL]
    e = plots.plot_work_precision(adaptive, out / f"{case.tag}_error_vs_rtol.png", "rtol", "error", "method",
                                  "rtol (atol = 1e-3 rtol × max |x0|)", ylabel, f"{case.name}: adaptive schemes",
                                  floor=case.floor)
    return [f"![error vs time]({a.name})\n", f"![error vs work]({b.name})\n", f"![error vs dt]({c.name})\n",
            f"![error vs rtol]({e.name})\n"]


def _case_section(ci: int, case: WorkPrecisionCase, rows: Sequence[WorkPrecisionRow], orders: dict[str, OrderFit |
                                                                                                       None],
                  out: Path, plots_enabled: bool) -> list[str]:
    md = [f"\n## ({'abc'[ci]}) {case.name}\n",
          f"Reference: {case.reference}; {case.floor_note}. Error: {ERROR_LABEL}, at {case.samples + 1} sample times "
          f"over {case.t_end:g} s; energy error: max |E − E0| / |E0| at the samples (fixed-step: at the audits).\n",
          _case_table(rows), "\nFixed-step orders, fitted in dt over the asymptotic range (error between 10 × the "
          "floor and 1e-2, at least 4 points):\n", _order_table(orders), "\nWho wins:\n", *_winners(rows, case.floor),
          "", _why(orders) + "\n"]
    if plots_enabled:
        md += _case_plots(case, rows, out)
    return md


def _cases(quick: bool) -> tuple[list[WorkPrecisionCase], dict[str, Document]]:
    from ..studies.dynamics_convergence import chain_wave_case, lattice_case, smooth_case

    if quick:
        cases = [smooth_case(), chain_wave_case(n_discs=60, t_end=0.03), lattice_case(cols=3, t_end=0.001)]
        sweeps: dict[str, Document] = {
            "smooth": dict(fractions=(0.8, 0.4, 0.2, 0.1, 0.05), rtols=(1e-4, 1e-7, 1e-10)),
            "chain": dict(fractions=(0.2, 0.1, 0.05, 0.025), rtols=(1e-4, 1e-7, 1e-10)),
            "lattice": dict(fractions=(0.2, 0.1, 0.05, 0.025), rtols=(1e-4, 1e-7, 1e-10))}
        return cases, sweeps
    return [smooth_case(), chain_wave_case(), lattice_case()], {}


def write_convergence(out: str | Path, repeats: int = 3, plots_enabled: bool = True, quick: bool = False,
                      progress: Callable[[str], None] | None = None) -> Document:
    """Work–precision report (see :mod:`tensfem.studies.dynamics_convergence`); ``quick``: smaller cases and
    sweeps (for tests)."""
    from ..studies.dynamics_convergence import FIXED_STEP, fitted_order, work_precision

    out = Path(out)
    t0 = time.perf_counter()
    cases, sweeps = _cases(quick)
    all_rows: list[WorkPrecisionRow] = []
    fits: dict[str, dict[str, OrderFit | None]] = {}
    md = ["# Explicit dynamics: error against run time (work–precision)\n",
          "Fixed-step symplectic schemes are swept in dt (fractions of each scheme's own critical step), scipy's RK45 "
          "(the analogue of MATLAB's ode45, used by the paper) and DOP853 in rtol, all on the same numpy force "
          f"routine in this process; wall times are the minimum and maximum of {repeats} run(s). Each case's "
          "reference is independent of the methods measured (the exact solution, or DOP853 at a tight rtol checked "
          "against PEFRL at a tiny step), and its floor says how small an error it resolves.\n"]
    for ci, case in enumerate(cases):
        rows = work_precision(case, repeats=repeats, progress=progress, **sweeps.get(case.tag, {}))
        all_rows += rows
        fits[case.tag] = {m: fitted_order(np.array([r.dt for r in rows if r.method == m]),
                                          np.array([r.error for r in rows if r.method == m]), case.floor)
                          for m in FIXED_STEP}
        md += _case_section(ci, case, rows, fits[case.tag], out, plots_enabled)
    _convergence_csv(out / "convergence.csv", all_rows)
    summary = _convergence_summary(cases, fits)
    summary["wall_s"] = time.perf_counter() - t0
    write_json(out / "convergence.json", summary)
    md.append(footer())
    write_text(out / "report.md", "\n".join(md))
    return summary


def _convergence_csv(path: Path, rows: Sequence[WorkPrecisionRow]) -> None:
    cols = ["case", "method", "dt", "rtol", "error", "energy_error", "wall_min_s", "wall_max_s", "force_evaluations",
            "status"]
    write_csv(path, {k: [getattr(r, k) for r in rows] for k in cols},
              comment=f"work-precision of the explicit integrators; error = {ERROR_LABEL}; energy_error = max "
                      "|E - E0|/|E0|; wall in s")


def _convergence_summary(cases: Sequence[WorkPrecisionCase], fits: Mapping[str, Mapping[str, OrderFit | None]]
                         ) -> Document:
    """The fitted orders (the smooth case's, and every case's with its fit), floors, references, environment."""
    return {"orders": {m: f.order for m, f in fits["smooth"].items() if f},
            "orders_by_case": {tag: {m: (vars(f) if f else None) for m, f in fs.items()} for tag, fs in fits.items()},
            "floors": {c.tag: c.floor for c in cases}, "references": {c.tag: c.reference for c in cases},
            "environment": environment()}


def write_stability(out: str | Path, quick: bool = False) -> Document:
    from ..studies.stability import ENERGY_TOLERANCE, stability_limits, stability_table

    out = Path(out)
    t0 = time.perf_counter()
    rows = stability_table(quick)
    limits = stability_limits(quick)
    keys = ["case", "detail", "integrator", "dt_factor", "dt", "critical_dt", "steps", "outcome", "energy_drift",
            "reason"]
    write_csv(out / "stability.csv", {k: [r.get(k, "") if not isinstance(r.get(k), str) else
                                          r[k].replace(",", ";") for r in rows] for k in keys},
              comment="stiff and extreme cases; energy_drift = max relative energy error at the audits")
    summary = {"rows": rows, "limits": limits, "energy_tolerance": ENERGY_TOLERANCE,
               "wall_s": time.perf_counter() - t0, "environment": environment()}
    write_json(out / "stability.json", summary)
    md = ["# Stability on stiff and extreme cases\n",
          "Each row is one `simulate` call. *refused*: rejected before any work (dt above the estimated critical "
          "step); "
          "*stopped*: the run ended early with the reason given; *inaccurate*: ran to its end with a relative energy "
          f"error above {ENERGY_TOLERANCE:g}; *accepted*: ran to its end with an energy error below "
          f"{ENERGY_TOLERANCE:g}.\n",
          md_table(["case", "detail", "dt / crit", "critical dt [s]", "steps", "outcome", "energy error", "why"],
                   [[r["case"], r["detail"], r["dt_factor"], r["critical_dt"], r["steps"], r["outcome"],
                     r["energy_drift"], r["reason"]] for r in rows], ".3g"),
          "\n## Where the limit really is\n",
          "The estimate takes every member at its stiffest in the initial state; a strike deforms the module and its "
          "geometric stiffness moves the true limit. Largest dt / estimated critical dt (bisection to 1 %, velocity "
          "Verlet, the table's run length) for which the run stays bounded (energy error ≤ 0.5) and for which it "
          f"stays accurate (≤ {ENERGY_TOLERANCE:g}):\n",
          md_table(["case", "bounded up to", "accurate up to"],
                   [[r["detail"], r["bounded"], r["accurate"]] for r in limits], ".3g"), footer()]
    write_text(out / "report.md", "\n".join(md))
    return summary
