"""A dynamic scene: solve (``simulate`` with the observers the scene asks for), analyse (the chain's leading wave,
the lattice's compact wave, or nothing but the energy audit), write (summary, energy history, requested fields,
node-set histories, VTU frames, report, pictures)."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..documents import Document, Value
from ..dynamics import FrameWriter, Progress, Recorder, State, Trajectory, simulate
from ..dynamics.simulate import ENERGY_COLUMNS, Observer
from ..formats.files import atomic_path, write_csv, write_json, write_text
from ..formats.vtu import PvdSeries
from ..progress import task
from ..reports.markdown import environment, footer, format_keys
from ..reports.painter import Painter, picture_libraries
from ..scene.compose import Composed, DynamicSetup, compose, dynamic_setup, striker_name
from ..scene.kinds import RunRequest, SceneResult
from ..scene.model import Scene
from .checkpoint import Checkpoints
from .extras import require

if TYPE_CHECKING:
    from ..analysis.chainwave import ChainWaveAnalysis
    from ..dynamics import TrussModel
    from ..laws import MemberLaw

__all__ = ["check_extras", "describe", "estimate", "run", "run_dynamic", "solve_scene"]

RECORDED_BY_WAVE = {"chain": ("strain",), "ccw": ("x", "v", "strain_peak"), "none": ()}


def _fields(c: Composed, setup: DynamicSetup) -> tuple[str, ...]:
    op = c.scene.output
    need = list(RECORDED_BY_WAVE[c.wave]) + list(op["fields"]) + (["x", "v"] if _histories(c) else [])
    if setup.model.has_law_state and ("x" in need or "v" in need):
        need.append("law_state")  # member quantities of recorded frames need the laws' state
    return tuple(dict.fromkeys(need))


def _histories(c: Composed) -> list[str]:
    """The node sets of histories.csv: the scene's, and every striker's (its position and contact force)."""
    names = list(c.scene.output["histories"])
    return names + [striker_name(i) for i in range(len(c.scene.sections.get("striker", ())))
                    if striker_name(i) not in names]


def _vtu_observer(c: Composed, setup: DynamicSetup, out: Path, ck: Checkpoints | None) -> tuple[list[Observer],
                                                                                               PvdSeries | None]:
    op = c.scene.output
    if not op["vtu"]:
        return [], None
    model, s = setup.model, c.structure
    series = PvdSeries(out, "frames", op["vtu_points"], s.nodes)
    if ck is not None and ck.loaded is not None:
        series.entries = list(ck.frames)
    wanted = set(op["vtu_fields"]) - (set() if model.has_law_state else {"law_state"})
    X0 = s.nodes

    def frame(st: State) -> None:
        with np.errstate(over="ignore", invalid="ignore"):  # the last frame of a run that blew up holds inf/nan:
            _frame(st)  # it is written as it is, and the summary says when and why the run stopped

    def _frame(st: State) -> None:
        from ..analysis.ccw import member_energies

        mst = model.member_state(st.x, st.law_state)
        el = model.member_energy(st.x, mst)
        ke = 0.5 * s.node_mass * np.sum(st.v * st.v, axis=1)
        me = member_energies(el, ke, s.members, s.is_bar)
        point = {"displacement": lambda: st.x - X0, "velocity": lambda: st.v, "kinetic_energy": lambda: ke}
        cell = {"kind": lambda: s.kind.astype(np.int32), "axial_force": lambda: mst.force,
                "strain": lambda: mst.stretch / (s.rest_length if mst.rest is None else mst.rest),
                "energy_fraction": lambda: me / max(me.sum(), 1e-300), "slack": lambda: mst.slack.astype(np.int32),
                "law_state": lambda: st.law_state[:s.n_members]}  # each member's own slot
        cd = {k: f() for k, f in cell.items() if k in wanted}
        if "kind" in cd and s.cluster_map is not None:  # each segment's cluster (−1: none)
            cd["cluster"] = s.cluster_map.index.astype(np.int32)
        series.add(st.t, st.x, s.members, {k: f() for k, f in point.items() if k in wanted}, cd)

    return [FrameWriter(op["vtu_every"] or op["every"], frame)], series


def solve(c: Composed, out: Path | None, progress: Callable[[float], None] | None = None, ck: Checkpoints | None = None,
          stream: bool = True, label: str = "") -> tuple[DynamicSetup, Trajectory, PvdSeries | None]:
    """Integrate the scene; ``stream=False`` leaves out VTU frames and checkpoints (the compare reruns).
    ``progress`` gets the time every recorded frame; without it the run reports to :mod:`tensfem.progress`."""
    setup = dynamic_setup(c)
    ig, op = setup.integrator, c.scene.output
    vtu, series = _vtu_observer(c, setup, out, ck) if stream and out is not None else ([], None)
    with task(f"run {c.scene.name}{label}", ig["t_end"], "s") as bar:
        cb = progress if progress is not None else (lambda t: bar.update_to(t)) if bar.how != "off" else None
        obs: list[Observer] = [*vtu, *([Progress(op["every"], cb)] if cb is not None else [])]
        if stream and ck is not None:
            obs += ck.observers((lambda: list(series.entries)) if series is not None else None)
        traj = simulate(setup.model, setup.x0, setup.v0, ig["t_end"], integrator=ig["method"],
                        dt=None if ig["dt"] == "auto" else float(ig["dt"]), safety=ig["safety"],
                        allow_unstable=ig["allow_unstable"], max_drift=ig["max_drift"], backend=ig["backend"],
                        max_steps=ig["max_steps"],
                        check_every=ig["check_every"], record=Recorder(op["every"], _fields(c, setup)),
                        observers=obs, resume=ck.loaded if stream and ck is not None else None,
                        events=setup.events)
        t_end = traj.t_energy[-1] if traj.t_energy.size else 0.0
        bar.update_to(t_end, f"{traj.n_steps} steps, dt = {traj.dt:.3g} s, {traj.backend}")
    return setup, traj, series


def _common(c: Composed, traj: Trajectory, build_s: float) -> Document:
    s = c.structure
    return {
        "scene": c.scene.name, "source": c.scene.source, "analysis": "dynamic", "wave_analysis": c.wave,
        "status": traj.status, "success": traj.success, "message": traj.message,
        "events": [{"name": e.name, "t": e.t, "step": e.step, "terminal": e.terminal} for e in traj.events],
        "n_members": s.n_members, "n_nodes": s.n_nodes,
        "laws": [dict(law.describe(), members=int(np.sum(s.law == i))) for i, law in enumerate(s.laws)],
        "n_steps": traj.n_steps, "dt": traj.dt, "integrator": traj.method, "backend": traj.backend,
        "critical_dt": traj.timestep.critical if traj.timestep else None,
        "critical_dt_method": traj.timestep.method if traj.timestep else None,
        "wall_s": traj.wall_s, "build_wall_s": build_s, "n_force_evaluations": traj.n_force,
        "output_s": traj.output_s, "output_share": traj.output_s / traj.wall_s if traj.wall_s > 0 else 0.0,
        "energy_drift": traj.energy_drift, "energy0_J": traj.energy0,
        "dissipated_J": float(traj.energy[-1, 3]) if traj.energy.size else 0.0,
        "impact": [dict(i) for i in c.scene.impacts], "devices": _devices(c),
        "units": "SI (m, N, kg, s)", "environment": environment()}


def _devices(c: Composed) -> Document:
    """What besides the members acts on the structure (the scene's tables, as given)."""
    own = c.scene.sections
    return {"initial": c.scene.integrator["initial"], "gravity": dict(own["gravity"]) if own.get("gravity") else None,
            "damping": dict(own["damping"]) if own.get("damping") else None,
            "dashpots": {n: t["damping"] for n, t in c.scene.laws.items() if t["damping"] > 0},
            "ground": dict(own["ground"]) if own.get("ground") else None}


def _write_records(c: Composed, setup: DynamicSetup, traj: Trajectory, out: Path) -> list[str]:
    """energy.csv always; fields.npz and histories.csv when asked for."""
    write_csv(out / "energy.csv", {"t_s": traj.t_energy} | {f"{name}_J": traj.energy[:, j]
                                                             for j, name in enumerate(ENERGY_COLUMNS)},
              comment="energy audit: kinetic, potential (stored + dissipated - work of the constant loads and "
                      "gravity + contact), total, dissipated (by yielding, damping and friction), and the parts: "
                      "stored, damping, work, contact; SI units (J, s)")
    files = ["energy.csv"]
    requested = c.scene.output["fields"]
    if requested:
        arrays = {f: traj.recorded(f) for f in requested} | {f"t_{f}": traj.t for f in requested}
        with atomic_path(out / "fields.npz") as tmp:
            with tmp.open("wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        files.append("fields.npz")
    if _histories(c):
        X, V = traj.recorded("x"), traj.recorded("v")
        cols: Document = {"t_s": traj.t}
        for name in _histories(c):
            idx = c.nodes(name, "[output] histories")
            for a in range(c.structure.dim):
                cols[f"{name}_u{'xyz'[a]}_m"] = (X[:, idx, a] - c.structure.nodes[idx, a]).mean(axis=1)
                cols[f"{name}_v{'xyz'[a]}_m_per_s"] = V[:, idx, a].mean(axis=1)
        ground = setup.model.ground
        if ground is not None:  # the ground's total contact force along its normal
            cols["ground_force_N"] = np.array([ground.stiffness * ground.depth(x).sum() for x in X])
        for i, sk in enumerate(setup.model.strikers):
            cols[f"{striker_name(i)}_force_N"] = np.array([sk.force(x) for x in X])
        write_csv(out / "histories.csv", cols, comment="mean displacement and velocity of each named node set (and "
                                                      "the ground's and strikers' contact forces); SI units (m, m/s, "
                                                      "s, N)")
        files.append("histories.csv")
    return files


def _chain(c: Composed, traj: Trajectory, out: Path, painter: Painter | None) -> tuple[Document, list[str]]:
    from ..reports import plots
    from ..reports.chain import chain_context, chain_markdown, chain_results, chain_summary

    ctx = chain_context(c)
    wave = chain_results(ctx, traj)
    alts: list[tuple[Mapping[str, Value], MemberLaw, ChainWaveAnalysis, Trajectory]] = []
    name = ctx.law_name
    table: Mapping[str, Value] = c.scene.laws[name] if name else {"type": ctx.law.type_name}
    for alt in table.get("compare", ()):
        c2 = compose(c.scene, {name: alt} if name else None)
        _, tr2, _ = solve(c2, out, stream=False, label=f" (compare {len(alts) + 1})")
        ctx2 = chain_context(c2)
        alts.append((alt, ctx2.law, chain_results(ctx2, tr2), tr2))
    summary = chain_summary(ctx, wave, table, alts)
    md = chain_markdown(summary, wave)
    if painter is not None and c.scene.output["waveplot"]:
        painter.draw(plots.plot_waveplot, wave.times, -traj.recorded("strain"), out / "waveplot.png",
                     title=f"{c.scene.name}: compressive strain of each spring (offset per time)")
        md.append("\n![waveplot](waveplot.png)\n")
    return summary, md


def _lattice(c: Composed, model: TrussModel, traj: Trajectory, out: Path, painter: Painter | None
             ) -> tuple[Document, list[str]]:
    from ..reports.lattice import lattice_results

    return lattice_results(c, model, traj, out, painter)


def _energy_plot(traj: Trajectory, out: Path, name: str, painter: Painter) -> list[str]:
    from ..reports import plots

    e = traj.energy
    series = [(traj.t_energy, e[:, 0], "C0-", "kinetic"), (traj.t_energy, e[:, 1], "C1-", "potential"),
              (traj.t_energy, e[:, 2], "k--", "total")]
    if np.any(e[:, 3]):
        series.append((traj.t_energy, e[:, 3], "C3:", "dissipated"))
    if np.any(e[:, 6]):
        series.append((traj.t_energy, e[:, 6], "C2-.", "work of the loads"))
    if np.any(e[:, 8]):  # what load histories, actuators and prescribed motions put in (docs/physics.md §13)
        series.append((traj.t_energy, e[:, 8], "C4--", "work of the drives"))
    painter.draw(plots.plot_xy, series, out / "energy.png", "t [s]", "energy [J]", f"{name}: energy audit")
    return ["![energy](energy.png)\n"]


def _history_plots(c: Composed, setup: DynamicSetup, traj: Trajectory, out: Path, painter: Painter) -> list[str]:
    """histories.png: each named set's mean displacement along every axis it moves on; contact_force.png with a
    ground or strikers."""
    from ..reports import plots

    X, s = traj.recorded("x"), c.structure
    series = []
    for j, name in enumerate(_histories(c)):
        idx = c.nodes(name, "[output] histories")
        for a in range(s.dim):
            u = (X[:, idx, a] - s.nodes[idx, a]).mean(axis=1)
            if np.abs(u).max(initial=0.0) > 1e-3 * max(np.abs(X - s.nodes).max(initial=0.0), 1e-300):
                series.append((traj.t, u, f"C{j}{('-', ':', '--')[a]}", f"{name} u{'xyz'[a]}"))
    md = []
    if series:
        painter.draw(plots.plot_xy, series, out / "histories.png", "t [s]", "mean displacement [m]",
                     f"{c.scene.name}: node sets")
        md.append("![histories](histories.png)\n")
    ground = setup.model.ground
    contact = [(traj.t, np.array([ground.stiffness * ground.depth(x).sum() for x in X]), "C3-", "ground")] \
        if ground is not None else []
    contact += [(traj.t, np.array([sk.force(x) for x in X]), f"C{i}--", striker_name(i))
                for i, sk in enumerate(setup.model.strikers)]
    if contact:
        painter.draw(plots.plot_xy, contact, out / "contact_force.png", "t [s]", "contact force [N]",
                     f"{c.scene.name}: contact (at the recorded frames)")
        md.append("![contact force](contact_force.png)\n")
    return md


def run_dynamic(c: Composed, out: Path, progress: Callable[[float], None] | None, plots_enabled: bool,
                ck: Checkpoints | None, build_s: float) -> tuple[Document, Trajectory]:
    """Solve, analyse and write a dynamic scene; returns the summary it wrote and the trajectory. The pictures'
    helper processes (:class:`.painter.Painter`) get ready while the scene integrates."""
    libraries = picture_libraries(c, plots_enabled)
    with Painter(libraries) if libraries else nullcontext() as painter:
        setup, traj, series = solve(c, out, progress, ck)
        if traj.success:
            return _analyse_and_write(c, setup, traj, series, out, painter, build_s), traj
        # a run that stopped (it may have blown up): its report says why; overflow warnings of its last frames are
        # expected and not repeated to the user
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return _analyse_and_write(c, setup, traj, series, out, painter, build_s), traj


def _analyse_and_write(c: Composed, setup: DynamicSetup, traj: Trajectory, series: PvdSeries | None, out: Path,
                       painter: Painter | None, build_s: float) -> Document:
    t0 = time.perf_counter()
    summary = _common(c, traj, build_s)
    summary["files"] = _write_records(c, setup, traj, out)
    head = [f"# Scene `{c.scene.name}`: {c.scene.description or 'explicit dynamics'}\n",
            f"{traj.message}; {c.structure.n_members} members, {c.structure.n_nodes} nodes. Critical step "
            f"{summary['critical_dt']:.4g} s ({summary['critical_dt_method']}), dt = {traj.dt:.4g} s, integration "
            f"loop {traj.wall_s:.2f} s, relative energy drift {traj.energy_drift:.2e}.\n"]
    if c.scene.reference == "paper" and c.wave == "ccw":
        head.append("Topology reconstructed (docs/physics.md §5–6): differences from the paper may come from it.\n")
    body: list[str] = []
    energy_md = (_energy_plot(traj, out, c.scene.name, painter)  # first: a helper draws it during the analysis
                 if painter is not None and c.scene.output["plots"] else [])
    if c.wave == "chain":
        part, body = _chain(c, traj, out, painter)
        summary.update(part)
    elif c.wave == "ccw":
        part, body = _lattice(c, setup.model, traj, out, painter)
        summary.update(part)
    body += energy_md
    if painter is not None and c.scene.output["plots"] and _histories(c):
        body += _history_plots(c, setup, traj, out, painter)
    if series is not None:
        body.append(f"\nVTU series: `{series.index.name}` ({len(series.entries)} frames) — open in ParaView.\n")
    if painter is not None:
        painter.finish()  # every picture drawn before the report that shows them
    summary["analysis_wall_s"] = time.perf_counter() - t0
    write_json(out / "summary.json", summary)
    write_text(out / "report.md", "\n".join([*head, *body, footer()]))
    return summary


def run(req: RunRequest) -> SceneResult:
    """The ``dynamic`` kind's run (:mod:`.kinds`): the progress callback gets the time [s]."""
    assert req.out is not None
    summary, traj = run_dynamic(req.composed, req.out, req.progress, req.plots_enabled, req.checkpoints,
                                req.build_s)
    return SceneResult(req.scene, "dynamic", summary, trajectory=traj, out=req.out)


def solve_scene(req: RunRequest) -> SceneResult:
    """The ``dynamic`` kind without files: the trajectory (the frames its analyses record) and the summary of the
    run (less the wave analyses, which write their reports)."""
    _, traj, _ = solve(req.composed, None, req.progress, None, stream=False)
    return SceneResult(req.scene, "dynamic", _common(req.composed, traj, req.build_s), trajectory=traj)


def describe(scene: Scene, s: Mapping[str, Value]) -> str:
    """The CLI's line about a finished dynamic run."""
    keys = ("n_members", "n_steps", "dt", "wall_s", "energy_drift",
            *{"chain": ("wave_speed_units_per_s", "wave_speed_m_per_s", "wave_support_units"),
              "ccw": ("ccw_speed_mean_m_per_s", "ccw_energy_fraction_t_b", "output_share")}.get(
                s.get("wave_analysis", ""), ("dissipated_J", "output_share")))
    events = "; events: " + ", ".join(f"{e['name']} at t = {e['t']:.6g} s" for e in s["events"]) \
        if s.get("events") else ""
    return f"{s['message']}{events}\n  " + format_keys(s, keys)


def estimate(c: Composed) -> dict[str, float]:
    """Expected memory [bytes] and time [s] of the run, from its structure and step count (for sweeps)."""
    from ..dynamics import INTEGRATORS, TrussModel, critical_time_step

    s = c.structure
    ig = c.scene.integrator
    if ig["dt"] == "auto":
        dt = ig["safety"] * critical_time_step(TrussModel(s), s.nodes, INTEGRATORS[ig["method"]]).critical
    else:
        dt = float(ig["dt"])
    n_steps = ig["t_end"] / dt
    frames = n_steps / c.scene.output["every"] + 1
    return {"memory": 2e3 * s.n_members + 8.0 * frames * (3 * s.n_nodes * s.dim + s.n_members),
            "seconds": 4 * n_steps * s.n_members / 5e7}


def check_extras(c: Composed, plots_enabled: bool) -> None:
    """What the scene asks for that an optional extra provides, before any work starts."""
    if c.scene.integrator.get("backend") in ("numba", "numba-parallel"):
        require("numba", f"{c.scene.source}: [integrator] backend = {c.scene.integrator['backend']!r}")
    if "pyvista" in picture_libraries(c, plots_enabled):
        require("pyvista", f"{c.scene.source}: the 3D picture of [output] plots (or run with --no-plots)")
