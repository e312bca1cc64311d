"""Reports of the static studies: the prism and two-string reports of static scenes, ``fit`` and
``statics-convergence``.

Each writes CSV/JSON/Markdown/PNG atomically into its output folder and returns the summary it wrote.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

import numpy as np

from ..analysis import NesterenkoChain, fit_windows, nesterenko
from ..analysis.powerlaw import PowerLawFit
from ..builders.prism import Prism
from ..documents import Document, Value
from ..formats.files import write_csv, write_json, write_text
from ..studies.cases import PrismCurve, TwoStringCurve, trace_prism
from ..studies.reference import CHAIN_DISC_MASS_KG, CHAIN_PRECOMPRESSION, PRISM_FITS
from . import plots
from .markdown import axis_label, environment, footer, md_table, split_unit, unit_of

__all__ = ["prism_report", "two_string_report", "write_fit_report", "write_prism_report",
           "write_statics_convergence"]


def _fits_csv(path: Path, fits: Sequence[PowerLawFit], paper: Sequence[tuple[float, float, float, float]] | None,
              y_token: str = "N", law: str = "F = c eps^n; c in N", x: str = "eps") -> None:
    """The fits; windows in columns ``{x}_lo``, ``{x}_hi``; ``y_token`` is the unit suffix of the c and residual
    columns (``c_N``; "" gives ``c``)."""
    suffix = f"_{y_token}" if y_token else ""
    cols: Document = {
        f"{x}_lo": [f.eps_lo for f in fits], f"{x}_hi": [f.eps_hi for f in fits], f"c{suffix}": [f.c for f in fits],
        "n": [f.n for f in fits], "method": [f.method for f in fits], "n_samples": [f.n_samples for f in fits],
        f"rms_residual{suffix}": [f.rms_residual for f in fits]}
    if paper is not None:
        cols["paper_c_N"] = [p[2] for p in paper]
        cols["paper_n"] = [p[3] for p in paper]
    write_csv(path, cols, comment=f"power-law fits {law}; least squares in linear space unless method says loglog")


def prism_analysis(curve: PrismCurve, windows: Sequence[float], chain_mass: float, eps0: float, step: float
                   ) -> PrismAnalysis:
    """Fits, sampling sensitivity of the first window (re-traced at finer steps), and Nesterenko predictions."""
    fits = fit_windows(curve.eps, curve.force, windows, "linear")
    loglog = fit_windows(curve.eps, curve.force, windows, "loglog")
    w0, w1 = windows[0], windows[1]
    sampling = []
    for h in (0.005, 0.0025, 0.001, 0.0005):
        ratio = h / step
        if ratio >= 1 and abs(ratio - round(ratio)) < 1e-9:  # a subsample of the traced grid
            e, f = curve.eps[:: round(ratio)], curve.force[:: round(ratio)]
        else:
            fine = trace_prism(curve.prism, eps_max=w1, step=h)
            e, f = fine.eps, fine.force
        sampling.append((h, fit_windows(e, f, [w0, w1])[0]))
    chains = [nesterenko(fit.c, fit.n, chain_mass, curve.prism.height, eps_m=fit.eps_hi, eps0=eps0) if fit.n > 1
              else None for fit in fits]
    return PrismAnalysis(fits, loglog, sampling, chains, chain_mass, eps0, step)


@dataclass(frozen=True)
class PrismAnalysis:
    fits: list[PowerLawFit]
    loglog: list[PowerLawFit]
    sampling: list[tuple[float, PowerLawFit]]
    chains: list[NesterenkoChain | None]
    chain_mass: float
    eps0: float
    step: float


def _fit_rows(fits: Sequence[PowerLawFit], paper: Sequence[tuple[float, float, float, float]] | None
              ) -> list[list[Value]]:
    rows = []
    for i, fit in enumerate(fits):
        ref = paper[i] if paper else None
        rows.append([f"[{fit.eps_lo:g}, {fit.eps_hi:g}]", fit.c, fit.n, ref[2] if ref else "–", ref[3] if ref else "–",
                     f"{100 * (fit.c / ref[2] - 1):+.2f} %" if ref else "–", f"{fit.n - ref[3]:+.3f}" if ref else "–",
                     fit.n_samples, fit.rms_residual])
    return rows


def _chain_rows(an: PrismAnalysis, a: float) -> list[list[Value]]:
    rows: list[list[Value]] = []
    for fit, ch in zip(an.fits, an.chains, strict=True):
        w = f"[{fit.eps_lo:g}, {fit.eps_hi:g}]"
        rows.append([w, fit.c, fit.n, ch.c_n, ch.wave_width_units, ch.solitary_speed, ch.solitary_speed / a,
                     ch.sound_speed] if ch is not None else [w, fit.c, fit.n, "–", "– (n ≤ 1: no solitary wave)",
                                                             "–", "–", "–"])
    return rows


def _prism_markdown(curve: PrismCurve, an: PrismAnalysis, paper: Sequence[tuple[float, float, float, float]] | None,
                    figs: dict[str, str], events: Sequence[Document]) -> list[str]:
    p = curve.prism
    i_max = int(np.argmax(curve.force))
    w0, w1 = an.fits[0].eps_lo, an.fits[0].eps_hi
    md = ["# Prism under uniform compression\n",
          f"Status: **{curve.path.message}** ({curve.eps.size} converged points, ε step {an.step:g}, "
          f"{curve.path.wall_s:.3f} s wall time for the path, {curve.path.n_factorizations} factorizations).\n",
          f"Geometry: n = {p.n}, r = {p.radius * 1e3:g} mm, h0 = {p.height * 1e3:g} mm, twist {p.twist_deg:g}°, "
          f"prism mass {p.mass * 1e3:.4f} g (docs/physics.md §2). Bottom nodes at z = 0, the top nodes share one "
          "prescribed height (displacement control of the DOF group), every horizontal coordinate free except the "
          "three planar rigid motions. The path starts at ε = 0.\n",
          f"Peak force **{curve.force[i_max]:.4g} N at ε = {curve.eps[i_max]:.4g}** (twist "
          f"{curve.twist_deg[i_max]:.2f}°).\n", "## Power-law fits F = c εⁿ\n",
          "Least squares on F in linear space (what Mathematica's FindFit does), on the traced points with "
          f"lo ≤ ε ≤ hi (uniform sampling Δε = {an.step:g})"
          + (", beside the paper's values (Sect. 2.1).\n" if paper else ".\n"),
          md_table(["window", "c [N]", "n", "paper c [N]", "paper n", "Δc", "Δn", "samples", "rms residual [N]"]
                   if paper else ["window", "c [N]", "n", "samples", "rms residual [N]"],
                   _fit_rows(an.fits, paper) if paper else [[r[0], r[1], r[2], r[7], r[8]]
                                                            for r in _fit_rows(an.fits, None)])]
    if figs:
        md += [f"\n![F–ε with fits]({figs['fits']})\n", f"![log–log]({figs['loglog']})\n"]
    a = p.height
    md += ["\n### Log–log regression (labelled alternative, not the paper's method)\n",
           md_table(["window", "c [N]", "n"], [[f"[{f.eps_lo:g}, {f.eps_hi:g}]", f.c, f.n] for f in an.loglog]),
           f"\n### Sampling sensitivity of the first window [{w0:g}, {w1:g}]\n",
           md_table(["Δε", "samples", "c [N]", "n"], [[h, f.n_samples, f.c, f.n] for h, f in an.sampling]),
           "\n## Nesterenko predictions (eqs. 1–3) for a chain of these prisms\n",
           f"Disc mass m = {an.chain_mass * 1e3:g} g, spacing a = h0 = {a * 1e3:g} mm, precompression "
           f"ε0 = {an.eps0:g}; V_s evaluated at ε_m = the window's upper bound; speeds in m/s (unit length a) and "
           "units/s.\n",
           md_table(["window", "c [N]", "n", "c_n [m/s]", "L_n / a", "V_s [m/s]", "V_s [units/s]", "c0 [m/s]"],
                    _chain_rows(an, a))]
    if figs:
        md += ["\n## Twist, base radius, member forces and stability\n", f"![twist]({figs['twist']})\n",
               f"![member forces]({figs['member_forces']})\n", f"![deformed shapes]({figs['deformation']})\n"]
    md += ["\n## Events along the path\n",
           md_table(["kind", "step", "ε", "detail"], [[e["kind"], e["step"], e["eps"], e["detail"]] for e in events])
           if events else "none\n",
           "\nCaveat (docs/physics.md §2): the line model ignores bar–bar contact; real 0.8 mm bars would touch "
           "beyond ε ≈ 0.15.\n"]
    return md


def prism_report(curve: PrismCurve, out: str | Path, windows: Sequence[float], chain_mass: float =
                 CHAIN_DISC_MASS_KG, eps0: float = CHAIN_PRECOMPRESSION, step: float = 0.0025, paper: bool = True,
                 plots_enabled: bool = True) -> tuple[Document, list[str]]:
    """curve.csv, fits.csv and the PNGs of a traced prism; returns the summary and the report's lines.

    ``paper``: put the paper's fits (Sect. 2.1) beside tensfem's (only when the windows are the paper's).
    """
    out = Path(out)
    p: Prism = curve.prism
    write_csv(out / "curve.csv", curve.columns(), comment=(
        "prism under uniform compression (tensfem prism); SI units: force N, radius m; "
        "eps = (h0 - h)/h0; member forces are group means, tension positive; "
        "lowest_eigenvalue of the reduced tangent K_ff in N/m"))
    an = prism_analysis(curve, windows, chain_mass, eps0, step)
    same = [(f.eps_lo, f.eps_hi) for f in an.fits] == [(q[0], q[1]) for q in PRISM_FITS]
    ref = list(PRISM_FITS) if paper and same else None
    _fits_csv(out / "fits.csv", an.fits, ref)
    i_max = int(np.argmax(curve.force))
    events = [dict(kind=e.kind, step=e.step, eps=float(e.load_factor), detail=e.detail) for e in curve.path.events]
    summary: Document = {
        "case": "prism uniform compression", "reference": "paper" if ref else "none",
        "status": curve.path.status, "message": curve.path.message,
        "parameters": {"n": p.n, "radius_m": p.radius, "height_m": p.height, "twist_deg": p.twist_deg,
                       "eps_max": float(curve.eps[-1]), "step": step, "mass_kg": p.mass},
        "n_points": int(curve.eps.size), "wall_s": curve.path.wall_s,
        "n_factorizations": curve.path.n_factorizations,
        "peak_force_N": float(curve.force[i_max]), "peak_eps": float(curve.eps[i_max]),
        "twist_at_peak_deg": float(curve.twist_deg[i_max]),
        "fits": [f.as_dict() for f in an.fits], "fits_loglog": [f.as_dict() for f in an.loglog],
        "events": events, "units": "SI (m, N, kg, s)", "environment": environment()}
    figs: dict[str, str] = {}
    if plots_enabled:
        figs["fits"] = plots.plot_fits(curve.eps, curve.force, an.fits, out / "force_fits.png").name
        figs["loglog"] = plots.plot_fits(curve.eps, curve.force, an.fits, out / "force_loglog.png", loglog=True).name
        figs.update({k: v.name for k, v in plots.plot_prism(curve, out).items()})
    return summary, _prism_markdown(curve, an, ref, figs, events)


def write_prism_report(curve: PrismCurve, out: str | Path, windows: Sequence[float], chain_mass: float =
                       CHAIN_DISC_MASS_KG, eps0: float = CHAIN_PRECOMPRESSION, step: float = 0.0025,
                       plots_enabled: bool = True, paper: bool = True) -> Document:
    """curve.csv, fits.csv, summary.json, report.md (+ PNGs) for a traced prism."""
    summary, md = prism_report(curve, out, windows, chain_mass, eps0, step, paper, plots_enabled)
    write_json(Path(out) / "summary.json", summary)
    write_text(Path(out) / "report.md", "\n".join([*md, footer()]))
    return summary


def two_string_report(curve: TwoStringCurve, out: str | Path, prestrain: float, plots_enabled: bool = True
                      ) -> tuple[Document, list[str]]:
    """curve.csv (with the exact law) and a plot; returns the summary and the report's lines."""
    out = Path(out)
    ts = curve.system
    col = "y_m" if curve.direction == "transverse" else "x_m"
    write_csv(out / "curve.csv", {col: curve.displacement, "force_N": curve.force, "exact_N": curve.exact},
              comment=f"two-string system, {curve.direction} displacement of the centre node; SI units (m, N); "
                      "exact_N from docs/physics.md §3")
    summary = {"case": "two-string", "direction": curve.direction, "prestrain": prestrain,
               "k_N_per_m": ts.k, "l0_m": ts.l0, "lbar_m": ts.lbar,
               "max_relative_error": curve.max_relative_error,
               "status": curve.path.status, "message": curve.path.message, "n_points": int(curve.force.size),
               "wall_s": curve.path.wall_s,
               "events": [dict(kind=e.kind, step=e.step, u_m=float(e.load_factor), detail=e.detail)
                          for e in curve.path.events],
               "units": "SI (m, N)", "environment": environment()}
    md = [f"# Two-string system ({curve.direction})\n",
          f"k = {ts.k:g} N/m, l0 = {ts.l0:g} m, l̄ = {ts.lbar:.6g} m (prestrain {prestrain:g}). "
          f"Traced from the exact start u = 0 by displacement control of the centre node: {curve.path.message}.\n",
          f"Maximum relative error against the exact law: **{curve.max_relative_error:.3e}**.\n"]
    if plots_enabled:
        u = curve.displacement
        png = plots.plot_xy([(u, curve.force, "k.", "tensfem"),
                             (u, curve.exact, "C1-", "exact (docs/physics.md §3)")],
                            out / "two_string.png", f"{col[0]} [m]", "force [N]",
                            f"two-string, {curve.direction}, prestrain {prestrain:g}")
        md.append(f"![two-string]({png.name})\n")
    return summary, md


def write_fit_report(x: np.ndarray, y: np.ndarray, xname: str, yname: str, windows: Sequence[float], out: str | Path,
                     source: str, plots_enabled: bool = True, x_unit: str | None = None, y_unit: str | None = None
                     ) -> Document:
    """Power-law fits y = c xⁿ of any curve; units are read from the column names (``force_N``: N) unless given."""
    out = Path(out)
    xu, yu, c_unit, token = _units_of_fit(xname, yname, x_unit, y_unit)
    law = f"{yname} = c {xname}^n; c in {c_unit or 'the unit of ' + yname}"
    fits = fit_windows(x, y, windows, "linear")
    loglog = fit_windows(x, y, windows, "loglog")
    _fits_csv(out / "fits.csv", fits, None, token, law, xname)
    _fits_csv(out / "fits_loglog.csv", loglog, None, token, law + " (log-log)", xname)
    dx = np.diff(np.sort(x))
    min_dx, max_dx = (float(dx.min()), float(dx.max())) if dx.size else (float("nan"), float("nan"))
    summary: Document = {"source": source, "x": xname, "y": yname, "x_unit": xu, "y_unit": yu,
                               "c_unit": c_unit, "windows": list(windows),
                               "fits": [f.as_dict() for f in fits], "fits_loglog": [f.as_dict() for f in loglog],
                               "sampling": {"n": int(x.size), "min_dx": min_dx, "max_dx": max_dx}}
    write_json(out / "summary.json", summary)
    c_head = f"c [{c_unit}]" if c_unit else "c"
    md = [f"# Power-law fits {yname} = c · {xname}ⁿ\n", f"Source: `{source}`, {x.size} samples, spacing "
          f"{min_dx:.3g} … {max_dx:.3g}{f' {xu}' if xu else ''}.\n",
          f"## Least squares on {yname} in linear space (FindFit)\n",
          md_table(["window", c_head, "n", "samples", "rms residual", "max rel. residual"],
                   [[f"[{f.eps_lo:g}, {f.eps_hi:g}]", f.c, f.n, f.n_samples, f.rms_residual, f.max_rel_residual]
                    for f in fits]),
          "\n## Log–log regression (alternative)\n",
          md_table(["window", c_head, "n", "samples", "rms residual"],
                   [[f"[{f.eps_lo:g}, {f.eps_hi:g}]", f.c, f.n, f.n_samples, f.rms_residual] for f in loglog])]
    if plots_enabled:
        md += _fit_plots(x, y, fits, out, source, _FitLabels(xlabel=axis_label(xname, x_unit),
                                                              ylabel=axis_label(yname, y_unit), c_unit=c_unit,
                                                              sample_label=yname))
    md.append(footer())
    write_text(out / "report.md", "\n".join(md))
    return summary


class _FitLabels(TypedDict):
    """The labels of a fit report's figures (:func:`~tensfem.reports.plots.plot_fits`'s keywords)."""

    xlabel: str
    ylabel: str
    c_unit: str
    sample_label: str


def _fit_plots(x: np.ndarray, y: np.ndarray, fits: Sequence[PowerLawFit], out: Path, source: str,
               labels: _FitLabels) -> list[str]:
    """The fitted windows over the samples, linear and log–log axes; the report's lines that show them."""
    name = Path(source).name
    a = plots.plot_fits(x, y, fits, out / "fits.png", title=f"{name}: power-law fits (least squares)", **labels)
    b = plots.plot_fits(x, y, fits, out / "fits_loglog.png", loglog=True,
                        title=f"{name}: power-law fits, log–log axes", **labels)
    return [f"\n![fits]({a.name})\n", f"![log–log]({b.name})\n"]


def _units_of_fit(xname: str, yname: str, x_unit: str | None, y_unit: str | None) -> tuple[str, str, str, str]:
    """x's and y's units (read from the column names unless given), c's unit, and the token naming c's column."""
    xu = unit_of(xname) if x_unit is None else x_unit
    yu = unit_of(yname) if y_unit is None else y_unit
    c_unit = (f"{yu}/{xu}^n" if yu else f"1/{xu}^n") if xu else yu
    # c carries y's unit when x is dimensionless: name its column as y's (force_N → c_N)
    token = split_unit(yname)[1] if y_unit is None and not xu else ""
    return xu, yu, c_unit, token


def write_statics_convergence(out: str | Path, repeats: int = 3, plots_enabled: bool = True) -> Document:
    from ..studies.statics_convergence import statics_work_precision

    out = Path(out)
    t0 = time.perf_counter()
    rows = statics_work_precision(repeats)
    keys = list(rows[0])
    write_csv(out / "convergence.csv", {k: [r[k] for r in rows] for k in keys},
              comment="statics error against run time; errors relative to the max |force| on the range")
    orders = _curve_orders(rows)
    summary = {"orders_curve_error_vs_step": orders, "wall_s": time.perf_counter() - t0,
               "max_pointwise_error": max(r["pointwise_error"] for r in rows), "environment": environment()}
    write_json(out / "convergence.json", summary)
    md = ["# Statics: error against step size and run time\n",
          "Errors are **relative** to the largest |force| on the traced range. *Pointwise*: converged points "
          "against the exact law (controlled by the Newton tolerance). *Curve*: the piecewise-linear curve "
          "through the converged points against the exact curve on 4001 points (controlled by the step). Wall "
          f"time: best of {repeats} runs in this process.\n",
          md_table(["case", "controller", "step", "rtol", "pointwise err", "curve err", "wall [s]", "steps",
                    "factorizations"],
                   [[r["case"], r["controller"], r["step"], r["rtol"], r["pointwise_error"], r["curve_error"],
                     r["wall_s"], r["steps"], r["factorizations"]] for r in rows], ".3g"),
          "\nFitted order of the curve error in the step size: "
          + ", ".join(f"{k}: {v:.2f}" for k, v in orders.items()) + ".\n",
          "Newton converges quadratically, so the pointwise error sits at round-off for every tolerance tried "
          f"(max {summary['max_pointwise_error']:.2g}); the cost of accuracy is set by how finely the curve is "
          "sampled, which is second order in the step.\n"]
    if plots_enabled:
        md += _statics_convergence_plots(rows, out)
    md.append(footer())
    write_text(out / "report.md", "\n".join(md))
    return summary


def _curve_orders(rows: Sequence[Mapping[str, Value]]) -> dict[str, float]:
    """The fitted order of the curve error in the step, per case and controller, at the tightest tolerance."""
    orders = {}
    for g in dict.fromkeys(r["case"] + " / " + r["controller"] for r in rows):
        sel = [r for r in rows if r["case"] + " / " + r["controller"] == g and r["rtol"] == 1e-11]
        h = np.array([r["step"] for r in sel])
        e = np.array([r["curve_error"] for r in sel])
        orders[g] = float(np.polyfit(np.log(h), np.log(e), 1)[0])
    return orders


def _statics_convergence_plots(rows: Sequence[Mapping[str, Value]], out: Path) -> list[str]:
    sel = [dict(r, label=f"{r['case']} / {r['controller']}") for r in rows if r["rtol"] == 1e-11]
    a = plots.plot_work_precision(sel, out / "error_vs_step.png", "step", "curve_error", "label",
                                  "step (m of displacement or arc length)", "relative curve error",
                                  "statics: curve error against step size")
    b = plots.plot_work_precision(sel, out / "error_vs_time.png", "wall_s", "curve_error", "label",
                                  "wall time [s]", "relative curve error", "statics: error against run time "
                                  "(points joined in step size)", order="step")
    return [f"![error vs step]({a.name})\n", f"![error vs time]({b.name})\n"]
