"""A static scene: solve (``trace_path`` with the scene's controller, events and stop rules), write (path.csv with
the load factor, the requested node displacements, reactions and member forces, the lowest eigenvalue and the
inertia of K_ff; the events; VTU frames of the path; summary and report), and the reports of the paper's static
cases (the prism's force–strain fits, the two-string system against its exact law)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..documents import Document, Value
from ..formats.files import write_csv, write_json, write_text
from ..formats.vtu import PvdSeries
from ..modal import FrequencyPath, path_modes
from ..progress import task
from ..reports.markdown import environment, footer, format_keys, md_table
from ..scene.compose import Composed, StaticSetup, static_setup
from ..scene.kinds import RunRequest, SceneResult
from ..scene.model import Scene
from ..statics import EquilibriumPath, settle, trace_path, trace_schedule
from .modal import member_masses

__all__ = ["describe", "estimate", "frequencies", "run", "run_static", "solve_scene"]


def solve(c: Composed, progress: Callable[[int, float], None] | None = None) -> tuple[StaticSetup, EquilibriumPath]:
    """Trace the scene's path; ``progress(step, λ)`` is called after every step (without it the run reports to
    :mod:`tensfem.progress`)."""
    setup = static_setup(c)
    if setup.problem.has_dead_load:  # the path starts from the equilibrium under the dead loads and gravity
        setup = replace(setup, problem=settle(setup.problem, solver=setup.solver["linear"]))
    sv = setup.solver
    with task(f"run {c.scene.name}", setup.lam_max, "λ") as bar:
        cb = progress if progress is not None else (lambda k, lam: bar.update_to(abs(lam), f"step {k}"))
        options = dict(max_steps=setup.max_steps, events=setup.events, rtol=sv["rtol"], stability=sv["stability"],
                       locate_events=sv["locate_events"], progress=cb, solver=sv["linear"], backend=sv["backend"])
        schedule = c.scene.controller.get("schedule")
        if schedule:  # load, unload, reload: legs of load control
            path = trace_schedule(setup.problem, schedule, abs(setup.controller.step), **options)
        else:
            path = trace_path(setup.problem, setup.controller, lam_max=setup.lam_max,
                              branch_switch=sv["branch_switch"], **options)
    return setup, path


def frequencies(c: Composed, setup: StaticSetup, path: EquilibriumPath) -> FrequencyPath | None:
    """The frequencies along the path that ``[modal] along_path`` asks for (None when it does not)."""
    m = c.scene.sections["modal"]
    if not m["along_path"] or not path.n_points:
        return None
    return path_modes(setup.problem, path, every=m["every"], n_modes=m["n_modes"], mass=m["mass"],
                      member_mass=member_masses(c.structure, m), method=m["method"])


def _frequency_summary(fp: FrequencyPath) -> Document:
    plain = [r for r, e in enumerate(fp.event) if not e]
    return {"n_states": int(fp.point.size), "lowest_frequency_hz_first": float(fp.lowest_hz[plain[0]]),
            "critical": [{"kind": e, "step": int(fp.point[r]), "load_factor": float(fp.load_factor[r]),
                          "n_zero_modes": int(fp.n_zero[r]), "frequency_nearest_zero_hz": float(fp.nearest_zero_hz[r])}
                         for r, e in enumerate(fp.event) if e]}


def _write_frequencies(c: Composed, fp: FrequencyPath, out: Path, plots_enabled: bool) -> list[str]:
    cols: Document = {"step": fp.point, "event": list(fp.event), "load_factor": fp.load_factor,
                            "n_zero_modes": fp.n_zero}
    for j in range(fp.frequency_hz.shape[1]):
        cols[f"f_{j + 1}_hz"] = fp.frequency_hz[:, j]
    write_csv(out / "frequency_path.csv", cols, comment="the lowest frequencies along the static path "
              "(docs/physics.md §11): every [modal] every-th point, the last, and the located limit points and "
              "bifurcations (event); negative: an unstable direction, sign(ω²)√|ω²|/2π")
    if not (plots_enabled and c.scene.output["plots"]):
        return []
    from ..reports.plots import plot_frequency_path

    png = plot_frequency_path(fp, out / "frequency_path.png", f"{c.scene.name}: frequencies along the path")
    return [f"\n![frequencies along the path]({png.name})\n"]


def _named(refs: list[Value]) -> list[str]:
    return list(dict.fromkeys(r for r in refs if isinstance(r, str)))


def _columns(c: Composed, setup: StaticSetup, path: EquilibriumPath) -> Document:
    """path.csv: λ, the requested (or loaded / held) node sets' mean displacement and summed reaction, the requested
    member sets' mean axial force, Newton iterations, lowest eigenvalue and negative pivots of K_ff."""
    s, op, scene = c.structure, c.scene.output, c.scene
    nodes = op["nodes"] or _named([ld["nodes"] for ld in scene.loads] + [p.get("nodes") for p in scene.prescribed])
    reactions = op["reactions"] or _named([sp["nodes"] for sp in scene.supports]
                                          + [p.get("nodes") for p in scene.prescribed])
    cols: Document = {"step": np.arange(path.n_points), "load_factor": path.load_factor}
    U = path.x - s.nodes[None]
    for name in nodes:
        idx = c.nodes(name, "[output] nodes")
        for a in range(s.dim):
            cols[f"{name}_u{'xyz'[a]}_m"] = U[:, idx, a].mean(axis=1)
    for name in reactions:
        idx = c.nodes(name, "[output] reactions")
        for a in range(s.dim):
            cols[f"{name}_r{'xyz'[a]}_N"] = path.reactions[:, idx, a].sum(axis=1)
    for name in op["member_forces"]:
        idx = c.members(name, "[output] member_forces")
        cols[f"{name}_mean_force_N"] = path.member_force[:, idx].mean(axis=1)
    cols["iterations"] = path.iterations
    if path.lowest_eigenvalue.size:
        cols["lowest_eigenvalue_N_per_m"] = path.lowest_eigenvalue
        cols["negative_pivots"] = path.negative_pivots
    return cols


def _frames(c: Composed, path: EquilibriumPath, out: Path) -> PvdSeries:
    """One VTU frame per ``vtu_every`` path points and the last point (the PVD 'time' is the point index; λ is a
    field)."""
    s = c.structure
    series = PvdSeries(out, "path", c.scene.output["vtu_points"], s.nodes)
    for i in sorted({*range(0, path.n_points, c.scene.output["vtu_every"]), path.n_points - 1}):
        cell = {"kind": s.kind.astype(np.int32), "axial_force": path.member_force[i]}
        if path.law_state is not None:
            cell["law_state"] = path.law_state[i][:s.n_members]  # each member's own slot
        if s.cluster_map is not None:  # each segment's cluster (−1: none)
            cell["cluster"] = s.cluster_map.index.astype(np.int32)
        series.add(float(i), path.x[i], s.members, {"displacement": path.x[i] - s.nodes,
                                                     "reaction": path.reactions[i]}, cell)
    return series


def _summary(c: Composed, setup: StaticSetup, path: EquilibriumPath, build_s: float) -> Document:
    s = c.structure
    U = path.x - s.nodes[None] if path.n_points else np.zeros((0, s.n_nodes, s.dim))
    return {
        "scene": c.scene.name, "source": c.scene.source, "analysis": "static", "reference": c.scene.reference,
        "status": path.status, "success": path.success, "message": path.message, "n_points": path.n_points,
        "n_nodes": s.n_nodes, "n_members": s.n_members, "n_free_dofs": setup.problem.n_free,
        "laws": [dict(law.describe(), members=int(np.sum(s.law == i))) for i, law in enumerate(s.laws)],
        "controller": {"type": setup.controller.name, "step": setup.controller.step},
        "load_factor_final": float(path.load_factor[-1]) if path.n_points else None,
        "max_displacement_m": float(np.abs(U).max()) if U.size else 0.0,
        "min_lowest_eigenvalue_N_per_m": float(np.nanmin(path.lowest_eigenvalue))
        if np.isfinite(path.lowest_eigenvalue).any() else None,  # none without free DOFs (all prescribed)
        "events": [dict(kind=e.kind, step=e.step, load_factor=e.load_factor, detail=e.detail, name=e.name)
                   for e in path.events],
        "n_factorizations": path.n_factorizations, "factorizations_by_method": path.factorizations_by_method,
        "n_rejected": path.n_rejected, "wall_s": path.wall_s,
        "build_wall_s": build_s, "units": "SI (m, N, kg, s)", "environment": environment()}


def _path_markdown(c: Composed, path: EquilibriumPath, cols: Document, out: Path, plots_enabled: bool,
                   events: bool = True) -> list[str]:
    md = [f"# Scene `{c.scene.name}`: {c.scene.description or 'static path'}\n",
          f"**{path.message}** — {path.n_points} converged points, {path.n_factorizations} factorizations "
          f"({', '.join(f'{k} {v}' for k, v in path.factorizations_by_method.items()) or 'none'}), "
          f"{path.n_rejected} rejected steps, {path.wall_s:.3g} s; `path.csv` holds every point.\n"]
    if events:
        md += ["## Events\n", md_table(["kind", "step", "λ", "detail"], [[e.kind, e.step, e.load_factor, e.detail]
                                                                        for e in path.events])
               if path.events else "none\n"]
    disp = [k for k in cols if k.endswith("_m") and "_u" in k]
    if plots_enabled and c.scene.output["plots"] and disp and path.n_points > 1:
        md.append(f"\n![path]({_path_plot(c, path, cols, disp, out)})\n")
    return md


def _largest(cols: Document, keys: list[str]) -> str:
    return max(keys, key=lambda k: float(np.abs(cols[k]).max()))


def _path_plot(c: Composed, path: EquilibriumPath, cols: Document, disp: list[str], out: Path) -> str:
    """path.png: the load factor against the largest displacement, or, for a path driven by a prescribed motion
    alone, its largest reaction; returns the file's name."""
    from ..reports import plots

    key = _largest(cols, disp)
    y, ylabel, what = path.load_factor, "load factor λ", "load factor"
    reactions = [k for k in cols if k.endswith("_N") and "_r" in k and np.any(cols[k])]
    if c.scene.prescribed and not c.scene.loads and reactions:  # driven by a motion: its reaction tells
        rkey = _largest(cols, reactions)
        y, ylabel, what = cols[rkey], rkey.replace("_N", " [N]"), f"reaction {rkey[:-2]}"
    png = plots.plot_xy([(cols[key], y, "k.-", "equilibrium path")], out / "path.png", key.replace("_m", " [m]"),
                        ylabel, f"{c.scene.name}: {what} against {key[:-2]}")
    return png.name


def _report(c: Composed, path: EquilibriumPath, out: Path, plots_enabled: bool) -> tuple[Document, list[str]]:
    """The study report of the scene's builder (prism, two-string) on top of the path's, if it has one."""
    from ..reports.static import prism_report, two_string_report
    from ..studies.cases import prism_curve, two_string_curve

    kind, an = c.report, c.scene.analysis
    if kind == "prism":
        ctl = c.scene.controller
        return prism_report(prism_curve(c.built.payload, path), out, an["windows"], an["chain_mass"], an["eps0"],
                            float(ctl["step"]), c.scene.reference == "paper", plots_enabled)
    if kind == "two_string":
        pattern = next((p["pattern"] for p in c.scene.prescribed if "pattern" in p), "transverse")
        ts = c.built.payload
        return two_string_report(two_string_curve(ts, path, pattern), out, float(c.scene.structure["prestrain"]),
                                 plots_enabled)
    return {}, []


def run_static(c: Composed, out: Path, progress: Callable[[int, float], None] | None, plots_enabled: bool,
               build_s: float) -> tuple[Document, EquilibriumPath, FrequencyPath | None]:
    """Solve and write a static scene; returns the summary it wrote and the path."""
    setup, path = solve(c, progress)
    fp = frequencies(c, setup, path)
    cols = _columns(c, setup, path)
    write_csv(out / "path.csv", cols, comment=f"static path of {c.scene.name}: load factor, mean node-set "
                                              "displacements [m], summed reactions [N], mean member forces [N], "
                                              "lowest eigenvalue of K_ff [N/m] and its negative pivots")
    summary = _summary(c, setup, path, build_s)
    extra, extra_md = _report(c, path, out, plots_enabled)
    md = _path_markdown(c, path, cols, out, plots_enabled and not extra_md, events=not extra_md)
    if c.scene.output["vtu"] and path.n_points:
        series = _frames(c, path, out)
        md.append(f"\nVTU series: `{series.index.name}` ({len(series.entries)} frames) — open in ParaView.\n")
    summary.update({k: v for k, v in extra.items() if k not in ("status", "message", "events")})
    if fp is not None:
        summary["frequency_path"] = _frequency_summary(fp)
        md += _write_frequencies(c, fp, out, plots_enabled)
    write_json(out / "summary.json", summary)
    write_text(out / "report.md", "\n".join([*extra_md, *(["\n---\n"] if extra_md else []), *md, footer()]))
    return summary, path, fp


def _step_progress(req: RunRequest) -> Callable[[int, float], None] | None:
    cb = req.progress
    return (lambda k, lam: cb(lam)) if cb is not None else None


def run(req: RunRequest) -> SceneResult:
    """The ``static`` kind's run (:mod:`.kinds`): the progress callback gets the load factor."""
    assert req.out is not None
    summary, path, fp = run_static(req.composed, req.out, _step_progress(req), req.plots_enabled, req.build_s)
    return SceneResult(req.scene, "static", summary, path=path, out=req.out, frequency_path=fp)


def solve_scene(req: RunRequest) -> SceneResult:
    """The ``static`` kind without files: the path and the summary (less what the prism and two-string reports,
    which write, add to it)."""
    setup, path = solve(req.composed, _step_progress(req))
    summary = _summary(req.composed, setup, path, req.build_s)
    fp = frequencies(req.composed, setup, path)
    if fp is not None:
        summary["frequency_path"] = _frequency_summary(fp)
    return SceneResult(req.scene, "static", summary, path=path, frequency_path=fp)


def describe(scene: Scene, s: Mapping[str, Value]) -> str:
    """The CLI's line about a finished static run."""
    extra = "; events: " + ", ".join(sorted({e["kind"] for e in s["events"]})) if s.get("events") else ""
    keys = ("n_members", "n_points", "load_factor_final", "max_displacement_m", "wall_s")
    return f"{s['message']}{extra}\n  " + format_keys(s, keys)


def estimate(c: Composed) -> dict[str, float]:
    """Expected memory [bytes] and time [s] of the run, from its structure and step limit (for sweeps)."""
    s = c.structure
    n_points = float(c.scene.stop.get("max_steps", 1000))
    return {"memory": 2e3 * s.n_members + 8.0 * n_points * (s.n_nodes * s.dim * 2 + s.n_members),
            "seconds": 1e-5 * n_points * s.n_members}
