"""What the 3D beam's compact-wave numbers depend on: regenerates docs/ccw_sensitivity_3d.md (issue 35, item 4).

The paper's Sect. 6 reports, for the 2×2×30 beam struck at 1.25 m/s, the compact wave's energy Ê_ccw "before the
fixed end" (≈ 38 %) and its drops over three time windows. Like docs/ccw_sensitivity.md for the strip, this study
runs the beam once per model variant (interface, time step) and evaluates every reading of the definitions on the
same recorded frames: the tracking window's width and centring, where Part 2 starts, and whether the kinetic
energy of the cross interface's junction nodes counts (the paper's member energy gives bars their end nodes'
kinetic energy; a junction joins cables only, so by default its kinetic energy counts nowhere). Nothing is tuned:
each row is one reading, computed as the scene reports compute it. Usage: python scripts/ccw_sensitivity_3d.py
[--quick] [--quiet] (--quick: a shorter run, written to out/ccw_sensitivity_3d.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from tensfem import progress
from tensfem.analysis.ccw import (
    CENTRINGS,
    LatticeEnergies,
    ccw_statistics,
    follow_from_end,
    lattice_energies,
    track_ccw,
)
from tensfem.dynamics import Recorder, simulate
from tensfem.errors import ValidationError
from tensfem.formats.files import write_text
from tensfem.reports.lattice import lattice_context
from tensfem.reports.markdown import footer, md_table
from tensfem.scene.compose import compose, dynamic_setup
from tensfem.scene.model import load_scene
from tensfem.studies.reference import BEAM3D_EHAT, BEAM3D_EHAT_DROPS

ROOT = Path(__file__).resolve().parents[1]
RUNS = (("cross, dt = 0.25 × critical (the shipped scene)", "beam2x2x30_single", 0.25),
        ("cross, dt = 0.125 × critical", "beam2x2x30_single", 0.125),
        ("diamond, dt = 0.25 × critical", "beam2x2x30_single_diamond", 0.25))


def run(scene_name: str, safety: float, t_end: float | None) -> dict[str, Any]:
    """One beam run recording positions and velocities every 200 steps, with what the readings need."""
    t0 = time.perf_counter()
    c = compose(load_scene(ROOT / "scenes" / f"{scene_name}.toml"))
    setup = dynamic_setup(c)
    ig = setup.integrator
    traj = simulate(setup.model, setup.x0, setup.v0, t_end or ig["t_end"], integrator=ig["method"], safety=safety,
                    record=Recorder(200, ("x", "v")))
    s = setup.model.structure
    X, V = traj.recorded("x"), traj.recorded("v")
    el = np.array([setup.model.member_energy(x) for x in X])
    ke = 0.5 * s.node_mass[None, :] * np.sum(V * V, axis=2)
    return {"c": c, "traj": traj, "el": el, "ke": ke, "ctx": lattice_context(c), "wall": time.perf_counter() - t0}


def energies(r: dict[str, Any], junctions: bool) -> LatticeEnergies:
    """The member energy fractions; ``junctions``: each junction node's kinetic energy shared by its cables."""
    s = r["c"].structure
    el = r["el"].copy()
    if junctions and "junctions" in s.node_sets:
        for j in s.node_sets["junctions"]:
            attached = np.flatnonzero((s.members == j).any(axis=1))
            el[:, attached] += r["ke"][:, [j]] / attached.size
    strain = np.zeros_like(el)
    return lattice_energies(r["traj"].t, el, r["ke"], strain, s.members, s.is_bar)


def reading(label: str, group: str, r: dict[str, Any], en: LatticeEnergies, half_width: float = 2.5,
            centring: str = "centroid", part2: float | None = None) -> list[Any]:
    """One row: V̄_ccw, t_b, Ê_ccw at t_b, and the paper's drops on the wave followed from the struck end."""
    ctx = r["ctx"]
    p2 = ctx.part2_start if part2 is None else part2
    tr = track_ccw(en.t, en.fractions, ctx.member_position, half_width=half_width, centring=centring)
    try:
        st = ccw_statistics(tr, ctx.spacing, float(p2), ctx.n_cols - 0.5)
        stats = [st.V_mean, st.t_b, 100 * st.E_b]
    except ValidationError as exc:
        stats = [f"– ({exc.problem})", "–", "–"]
    ft = follow_from_end(en.t, en.fractions, ctx.member_position, ctx.n_cols, "left")
    drops = []
    for a, b in list(BEAM3D_EHAT_DROPS)[:2]:
        ok = None if ft is None else np.isfinite(ft.centre)
        if ft is None or not (en.t[ok].min() <= a and b <= en.t[ok].max()):
            drops.append("–")
            continue
        ea, eb = (float(np.interp(t, en.t[ok], ft.energy_fraction[ok])) for t in (a, b))
        drops.append(100 * (ea - eb) / ea)
    return [group, label, *stats, *drops]


def rows(runs: dict[str, dict[str, Any]]) -> list[list[Any]]:
    out = []
    for label, r in runs.items():
        en = energies(r, junctions=False)
        out.append(reading(label, "model", r, en))
    base_label = RUNS[0][0]
    base = runs[base_label]
    en = energies(base, junctions=False)
    for hw in (1.5, 2.0, 2.5):
        for centring in CENTRINGS:
            out.append(reading(f"{2 * hw:g} lattice spaces, on the {centring}", "window", base, en, hw, centring))
    for p2 in (4.0, 6.0, 8.0):
        out.append(reading(f"Part 2 from column {p2:g}", "Part 2", base, en, part2=p2))
    out.append(reading("junction kinetic energy shared by its cables", "junctions", base,
                       energies(base, junctions=True)))
    return out


def summary(table: list[list[Any]]) -> str:
    """One generated line: how far each group moves Ê_ccw at t_b and the first drop, against the paper's."""
    def span(group: str, col: int) -> str:
        vals = [r[col] for r in table if r[0] == group and isinstance(r[col], float)]
        return f"{min(vals):.3g}–{max(vals):.3g} %" if vals else "–"

    return (f"Ê_ccw at t_b over the model variants: {span('model', 4)}; over the window readings "
            f"{span('window', 4)}, over Part 2's start {span('Part 2', 4)}, with the junctions' kinetic energy "
            f"{span('junctions', 4)}; the "
            f"drop over [0.086, 0.29] s over the model variants: {span('model', 5)} (paper: "
            f"{BEAM3D_EHAT_DROPS[(0.086, 0.290)]:g} %, Ê ≈ {100 * BEAM3D_EHAT:g} %).")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a shorter run (to 0.3 s), written to out/")
    ap.add_argument("--quiet", action="store_true", help="no progress bars or lines")
    a = ap.parse_args()
    progress.configure("off" if a.quiet else "auto", quiet=a.quiet)
    t0 = time.perf_counter()
    runs = {label: run(name, safety, 0.3 if a.quick else None) for label, name, safety in RUNS}
    table = rows(runs)
    paper = [f"paper (Sect. 6): Ê_ccw ≈ {100 * BEAM3D_EHAT:g} % before the fixed end; drops "
             + ", ".join(f"{v:g} % over [{lo:g}, {hi:g}] s" for (lo, hi), v in list(BEAM3D_EHAT_DROPS.items())[:2])]
    md = ["# What the 3D beam's compact-wave numbers depend on\n",
          f"Generated by `python scripts/ccw_sensitivity_3d.py{' --quick' if a.quick else ''}` "
          f"({time.perf_counter() - t0:.0f} s on this machine); every tensfem number below was computed by that run.",
          __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip() + "\n", *paper, "",
          "Each group varies one reading on the shipped scene's run (the first row), the others at their "
          "defaults. Ê_ccw at t_b: the tracked window's share when its front reaches the fixed end; the drops: "
          "the wave followed from the struck end, through the reflection.\n",
          md_table(["group", "reading", "V̄_ccw [m/s]", "t_b [s]", "Ê_ccw at t_b [%]",
                    "drop over [0.086, 0.29] s [%]", "drop over [0.191, 0.29] s [%]"], table, ".4g"),
          "\n" + summary(table) + "\n",
          "Run times: " + ", ".join(f"{k}: {r['wall']:.0f} s" for k, r in runs.items()) + ".\n", footer()]
    out = ROOT / ("out" if a.quick else "docs") / "ccw_sensitivity_3d.md"
    write_text(out, "\n".join(md))
    print("wrote", out)


if __name__ == "__main__":
    main()
