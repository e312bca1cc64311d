"""The lattice's compact-wave analysis as a scene output (docs/physics.md §5–8): member energy fractions, the
compact-wave track and Ê_ccw, V_ccw statistics over Part 2, the energy correlation of Part 1 and Part 2, the
double-impact collision, and the pictures. Computations are :mod:`tensfem.analysis` functions; this module
formats.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..analysis.ccw import (
    CcwTrack,
    LatticeEnergies,
    ccw_statistics,
    collision,
    energy_correlation,
    follow_from_end,
    peak_strains,
    track_ccw,
    trajectory_energies,
)
from ..documents import Document, Value
from ..dynamics import Trajectory, TrussModel
from ..errors import ValidationError
from ..formats.files import write_csv
from ..scene.compose import Composed
from . import plots
from .markdown import md_table

if TYPE_CHECKING:
    from .painter import Painter

__all__ = ["LatticeContext", "lattice_results"]


@dataclass(frozen=True)
class LatticeContext:
    """What the ccw analysis needs: the lattice unit a, the number of columns, each node's column, where Part 2
    starts (single impacts), the impact mode and a line of nodes for velocity profiles."""

    spacing: float
    n_cols: int
    node_col: NDArray[np.int64]
    member_position: NDArray[np.float64]  # reference member mid-points in lattice units
    part2_start: float | None
    double: bool
    line: NDArray[np.int64]


def lattice_context(c: Composed) -> LatticeContext:
    s, scene = c.structure, c.scene
    a = scene.analysis.get("spacing", c.built.spacing)
    if a is None:
        raise scene.error("[analysis] spacing", "the ccw analysis needs the lattice unit a [m] (the builder does "
                                                "not give one)")
    node_col = c.built.node_col if c.built.node_col is not None else np.floor(
        (s.nodes[:, 0] - s.nodes[:, 0].min()) / a + 0.5).astype(np.int64)
    n_cols = c.built.n_cols if c.built.n_cols is not None else int(node_col.max()) + 1
    p2 = scene.analysis.get("part2_start")
    if p2 is not None and p2 >= n_cols:
        raise scene.error("[analysis] part2_start", f"must be below the number of columns {n_cols}")
    pos = 0.5 * (s.nodes[s.members[:, 0], 0] + s.nodes[s.members[:, 1], 0]) / a
    line_name = next((n for n in ("middle_line", "bottom_line") if n in s.node_sets), None)
    line = s.node_sets[line_name] if line_name else np.zeros(0, dtype=np.int64)
    line = line[np.argsort(s.nodes[line, 0], kind="stable")]  # along x (a structure keeps its sets by index)
    double = any(i["mode"] == "double" for i in scene.impacts)
    return LatticeContext(float(a), int(n_cols), node_col, pos, p2, double, line)


def _statistics(ctx: LatticeContext, en: LatticeEnergies, track: CcwTrack, out: Path) -> Document:
    if ctx.part2_start is None:
        return {"ccw_note": "no [analysis] part2_start: no V_ccw statistics over Part 2"}
    try:
        st = ccw_statistics(track, ctx.spacing, float(ctx.part2_start), ctx.n_cols - 0.5)
    except ValidationError as exc:
        return {"ccw_note": str(exc)}
    p1 = ctx.node_col < ctx.part2_start
    tc1, c1 = energy_correlation(en.t, en.nodal[:, p1], 0.0)
    tc2, c2 = energy_correlation(en.t, en.nodal[:, ~p1], st.t_a)
    write_csv(out / "correlation.csv", {"t_s": tc1, "C_part1": c1, "C_part2": np.interp(tc1, tc2, c2, left=np.nan)},
              comment="energy correlation C(t, t0): Part 1 with t0 = 0, Part 2 with t0 = t_a")
    res = dict(ccw_speed_mean_m_per_s=st.V_mean, ccw_speed_std_m_per_s=st.V_std, ccw_speed_fit_m_per_s=st.V_fit,
               ccw_t_a=st.t_a, ccw_t_b=st.t_b, ccw_energy_fraction_t_a=st.E_a, ccw_energy_fraction_t_b=st.E_b,
               ccw_energy_change=st.dE_rel, correlation_file="correlation.csv")
    # the paper's point C: the reflected wave, followed from the impacted end, leaves Part 2
    ft = follow_from_end(en.t, en.fractions, ctx.member_position, ctx.n_cols, "left")
    if ft is not None:
        back = np.flatnonzero((en.t > st.t_b) & np.isfinite(ft.centre) & (ft.centre < ctx.part2_start))
        if back.size:
            res["ccw_t_c"] = float(en.t[back[0]])
    return res


COLLISION_KEYS = (("energy_before", "ccw_energy_fraction_before_collision"),
                  ("energy_after", "ccw_energy_fraction_after_collision"),
                  ("energy_drop", "ccw_energy_drop_in_collision"),
                  ("speed_before", "ccw_speed_before_collision_m_per_s"),
                  ("speed_after", "ccw_speed_after_collision_m_per_s"), ("time", "collision_time_s"))


def _collision(ctx: LatticeContext, en: LatticeEnergies) -> tuple[Document, dict[str, CcwTrack]]:
    """Both waves of a double impact, each followed from its own end through the collision: summary keys (the
    right-going wave's under the plain names, the left-going one's with ``_left_going``) and the tracks."""
    res: Document = {}
    tracks: dict[str, CcwTrack] = {}
    for end, wave, suffix in (("left", "right-going", ""), ("right", "left-going", "_left_going")):
        col = collision(en.t, en.fractions, ctx.member_position, ctx.n_cols, ctx.spacing, end=end)
        if col.note:
            res["collision_note" + suffix] = col.note
        for attr, key in COLLISION_KEYS:
            if getattr(col, attr) is not None:
                res[key + suffix] = getattr(col, attr)
        if col.track is not None:
            tracks[wave] = col.track
    return res, tracks


def _track_csv(en: LatticeEnergies, tracks: dict[str, CcwTrack], out: Path) -> None:
    cols: Document = {"t_s": en.t}
    if set(tracks) == {"ccw"}:
        cols.update(centre_lattice_units=tracks["ccw"].centre, ccw_energy_fraction=tracks["ccw"].energy_fraction)
    for name, tr in tracks.items():
        if name != "ccw":
            tag = name.replace("-", "_")
            cols.update({f"centre_{tag}": tr.centre, f"ccw_energy_fraction_{tag}": tr.energy_fraction})
    write_csv(out / "ccw_energy_fraction.csv", cols,
              comment="compact-wave track(s): centre (x / a, from the left end) and Ê_ccw, the energy fraction within "
                      "±2.5 a; a double impact has one track per wave, each followed from its own impacted end")


def _peak_strain(c: Composed, traj: Trajectory, summary: Document) -> Document:
    s = c.structure
    impact = np.zeros(s.n_nodes, dtype=bool)
    for i in c.scene.impacts:
        impact[c.nodes(i["nodes"], "[impact] nodes")] = True
    struck: NDArray[np.bool_] = np.asarray(impact[s.members].any(axis=1))
    window = (summary["ccw_t_a"], summary["ccw_t_b"]) if "ccw_t_a" in summary else None
    assert traj.strain_peak is not None
    p = peak_strains(traj.t, traj.strain_peak, s.is_cable, struck, s.rest_length, s.lengths(), window)
    return {"max_cable_strain": p.all_cables, "max_cable_strain_variants": {
        "all cables, whole run (every step)": p.all_cables,
        "cables not attached to the struck nodes, whole run": p.without_struck_cell,
        "all cables, [t_a, t_b]": p.in_window,
        "all cables, whole run, from the initial length": p.from_initial_length}}


def _samples(ctx: LatticeContext, en: LatticeEnergies, times: list[float]) -> dict[str, float | None]:
    """Ê_ccw at the given times of the wave followed from the impacted end by continuity, through its reflection
    at the fixed end (None outside the track)."""
    ft = follow_from_end(en.t, en.fractions, ctx.member_position, ctx.n_cols, "left")
    if ft is None or not np.isfinite(ft.centre).any():
        return {f"{t:g}": None for t in times}
    ok = np.isfinite(ft.centre)
    lo, hi = en.t[ok].min(), en.t[ok].max()
    return {f"{t:g}": float(np.interp(t, en.t[ok], ft.energy_fraction[ok])) if lo <= t <= hi else None
            for t in times}


def _collision_table(summary: Document) -> str:
    rows = []
    for wave, sfx in (("right-going", ""), ("left-going", "_left_going")):
        row: list[Value] = [wave]
        for attr, key in COLLISION_KEYS:
            v = summary.get(key + sfx)
            row.append("–" if v is None else (100 * v if attr.startswith("energy") else v))
        rows.append(row)
    return md_table(["wave", "Ê before [%]", "Ê after [%]", "drop [%]", "V before [m/s]", "V after [m/s]",
                     "collision at [s]"], rows)


def lattice_results(c: Composed, model: TrussModel, traj: Trajectory, out: Path, painter: Painter | None
                    ) -> tuple[Document, list[str]]:
    """Summary keys and report lines of the ccw analysis; writes its CSV files, and hands its pictures to
    ``painter`` (none without one)."""
    ctx = lattice_context(c)
    en = trajectory_energies(model, traj)
    summary: Document = {"max_cable_strain": en.max_cable_strain, "lattice_spacing_m": ctx.spacing}
    if ctx.double:
        part, tracks = _collision(ctx, en)
    else:
        tracks = {"ccw": track_ccw(en.t, en.fractions, ctx.member_position)}
    pictures = painter if c.scene.output["plots"] else None
    if pictures is not None:  # the slowest picture first: a helper draws the snapshots while the statistics are taken
        frames, snapshots_md = _snapshots(c, ctx, en, tracks, traj, out, pictures)
    if not ctx.double:
        part = _statistics(ctx, en, tracks["ccw"], out)
    summary.update(part)
    if traj.strain_peak is not None:  # ε_m at every step, whatever the cadence of the frames
        summary.update(_peak_strain(c, traj, summary))
    if c.scene.analysis["sample_times"] and not ctx.double:
        summary["ccw_energy_fraction_at"] = _samples(ctx, en, c.scene.analysis["sample_times"])
    _track_csv(en, tracks, out)
    summary["ccw_energy_fraction"] = "ccw_energy_fraction.csv"
    md = [f"Max cable strain {100 * summary['max_cable_strain']:.2f} %"
          + (" (over every step)" if traj.strain_peak is not None else " (at the recorded frames)") + ".\n"]
    if "ccw_speed_mean_m_per_s" in summary:
        md.append(md_table(["V̄_ccw [m/s]", "s_V [m/s]", "V fit [m/s]", "ε_m [%]", "δÊ_ccw [%]", "t_a [s]",
                            "t_b [s]"],
                           [[summary["ccw_speed_mean_m_per_s"], summary["ccw_speed_std_m_per_s"],
                             summary["ccw_speed_fit_m_per_s"], 100 * summary["max_cable_strain"],
                             100 * summary["ccw_energy_change"], summary["ccw_t_a"], summary["ccw_t_b"]]]))
    if ctx.double:
        md.append(_collision_table(summary))
    if pictures is not None:
        md += snapshots_md + _pictures(c, ctx, en, tracks, traj, out, summary, pictures, frames)
    return summary, md


def _marks(summary: Document, labels: tuple[str, ...]) -> list[tuple[float, str]]:
    """t_a, t_b (and t_c) as labelled marks: the paper's A (t_a), B (t_b) and C (the reflected wave leaves
    Part 2) on the correlation plot."""
    keys = ("ccw_t_a", "ccw_t_b", "ccw_t_c")
    return [(summary[k], lab) for k, lab in zip(keys, labels, strict=False) if k in summary]


def _snapshots(c: Composed, ctx: LatticeContext, en: LatticeEnergies, tracks: dict[str, CcwTrack], traj: Trajectory,
               out: Path, painter: Painter) -> tuple[list[int], list[str]]:
    """The snapshots' frames (the scene's times, or four evenly spaced) and their picture."""
    T, Xs = en.t, traj.recorded("x")
    times = c.scene.output["snapshots"] or list(np.linspace(0, T[-1], 5)[1:])
    frames = [int(np.argmin(np.abs(T - tp))) for tp in times]
    snaps = [dict(t=float(T[i]), x=Xs[i], fraction=en.fractions[i],
                  boxes=[(float(tr.centre[i]), float(tr.energy_fraction[i])) for tr in tracks.values()])
             for i in frames]
    painter.draw(plots.plot_lattice_snapshots, snaps, c.structure.members, out / "snapshots.png", ctx.spacing,
                 title=f"{c.scene.name}: member energy fractions", line=ctx.line)
    return frames, ["\n![snapshots](snapshots.png)\n"]


def _pictures(c: Composed, ctx: LatticeContext, en: LatticeEnergies, tracks: dict[str, CcwTrack], traj: Trajectory,
              out: Path, summary: Document, painter: Painter, frames: list[int]) -> list[str]:
    """The pictures after the snapshots: Ê_ccw, velocity profiles, animation, 3D render, correlation."""
    s, op, name = c.structure, c.scene.output, c.scene.name
    T, Xs, Vs = en.t, traj.recorded("x"), traj.recorded("v")
    series = []
    for k, (wave, tr) in enumerate(tracks.items()):
        # from its impacted end: the left end for the single impact and the right-going wave, else the right end
        dist = tr.centre if wave != "left-going" else (ctx.n_cols - 1) - tr.centre
        sep = np.isfinite(tr.centre) & (dist >= 6)
        if wave == "ccw" and "ccw_t_b" in summary:  # single impact: the front-most packet up to t_b only
            sep &= T <= summary["ccw_t_b"]
        label = "Ê_ccw" if wave == "ccw" else f"Ê_ccw, {wave} wave"
        series.append((T, np.where(sep, 100 * tr.energy_fraction, np.nan), f"C{3 + k}-",
                       f"{label} (once ≥ 6 columns from its impacted end)"))
    if "ccw_t_b" in summary and not ctx.double:  # then the wave followed through its reflection, up to C
        ft = follow_from_end(T, en.fractions, ctx.member_position, ctx.n_cols, "left")
        if ft is not None:
            keep = (T >= summary["ccw_t_b"]) & (T <= summary.get("ccw_t_c", T[-1])) & np.isfinite(ft.centre)
            series.append((T, np.where(keep, 100 * ft.energy_fraction, np.nan), "C3--",
                           "after t_b: followed through the reflection, until it leaves Part 2"))
    painter.draw(plots.plot_xy, series, out / "ccw_energy.png", "t [s]", "Ê_ccw [%]",
                 f"{name}: energy fraction carried by the compact wave" + ("s" if len(tracks) > 1 else ""),
                 marks=_marks(summary, ("t_a", "t_b")))
    md = ["![Ê_ccw](ccw_energy.png)\n"]
    if ctx.line.size:
        x0 = s.nodes[ctx.line, 0]
        prof = [(x0, Vs[i][ctx.line, 0], "-", f"t = {T[i]:.3f} s") for i in frames]
        painter.draw(plots.plot_xy, prof, out / "velocity_profiles.png", "x [m]", "horizontal velocity [m/s]",
                     f"{name}: nodal velocity profiles along a longitudinal line of nodes")
        md.append("![velocity profiles](velocity_profiles.png)\n")
    if op["animation"]:
        painter.draw(plots.animate_lattice, T, Xs, en.fractions, s.members, out / "animation.gif", ctx.spacing)
        md.append("![animation](animation.gif)\n")
    if s.dim == 3:
        from .render import render_members

        i = frames[len(frames) // 2]
        pct = 100 * en.fractions[i]
        top = float(pct.max())
        painter.draw(render_members, Xs[i], s.members, out / "render3d.png", scalars=np.maximum(pct, top * 1e-4),
                     log_scale=True, clim=(top * 1e-4, top),
                     label=f"{c.scene.name}: member energy fraction at t = {T[i]:.3f} s")
        md.append("![3D](render3d.png)\n")
    if (out / "correlation.csv").exists():
        from ..formats.files import read_csv

        cc = read_csv(out / "correlation.csv")
        painter.draw(plots.plot_xy, [(cc["t_s"], cc["C_part1"], "C0--", "Part 1 (t0 = 0)"),
                                     (cc["t_s"], cc["C_part2"], "C3-", "Part 2 (t0 = t_a)")],
                     out / "correlation.png", "t [s]", "C(t, t0)", "energy correlation",
                     marks=_marks(summary, ("A", "B", "C")))
        md.append("![correlation](correlation.png)\n")
    return md
