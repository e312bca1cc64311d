"""What the 3D beams' time step costs and buys (issue 14, item 2); a section of benchmarks/run.py.

1. The critical step of a 12-cell beam for junction masses from 2 mg to 10 g: the light junction nodes do not set
   it, the bars do, so neither massless junctions nor mass scaling can raise it.
2. The energy error of that beam at 0.05 and 0.25 × critical for three junction masses: at 0.25 it does not
   depend on the junction mass either (it is the bounded oscillation of the modified energy of the stiff bar
   modes, of order (h ω)⁴, not a drift).
3. The two beam scenes at fractions of the critical step: wall time, speed-up against 0.05 × critical (the safety
   the scenes used before), the largest relative energy error, and the wave statistics the reports use, with
   their change against the 0.05 run. A second run at 0.25 with v0 changed by one part in 1e12 shows how much
   of that change is the dynamics' own sensitivity to round-off (the slack/taut switching of the cables makes
   the beams' trajectories chaotic): a change below that floor is no change at all.
"""

from __future__ import annotations

import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from tensfem.builders.beam3d import beam3d
from tensfem.dynamics import INTEGRATORS, TrussModel, critical_time_step, simulate
from tensfem.io.runner import run_scene
from tensfem.io.scene import parse_scene
from tensfem.structure import Structure

ROOT = Path(__file__).resolve().parents[1]
BEFORE = 0.05  # the scenes' safety before issue 14
PERTURBATION = 1e-12

# the statistics each report prints (summary key, label)
STATS = {
    "beam2x2x30_single": [("ccw_speed_fit_m_per_s", "V_ccw [m/s]"),
                          ("ccw_energy_fraction_t_a", "Ê_ccw(t_a)"),
                          ("ccw_energy_fraction_t_b", "Ê_ccw(t_b)"),
                          ("ccw_energy_fraction_at.0.086", "Ê_ccw(0.086 s)"),
                          ("ccw_energy_fraction_at.0.191", "Ê_ccw(0.191 s)"),
                          ("ccw_energy_fraction_at.0.29", "Ê_ccw(0.29 s)"),
                          ("ccw_energy_fraction_at.0.4", "Ê_ccw(0.4 s)")],
    "beam2x2x30_double": [("ccw_speed_before_collision_m_per_s", "V_ccw before [m/s]"),
                          ("ccw_energy_fraction_before_collision", "Ê_ccw before"),
                          ("ccw_speed_before_collision_m_per_s_left_going", "V_ccw before, left-going [m/s]"),
                          ("ccw_energy_fraction_before_collision_left_going", "Ê_ccw before, left-going"),
                          ("ccw_speed_after_collision_m_per_s", "V_ccw after [m/s]"),
                          ("ccw_energy_fraction_after_collision", "Ê_ccw after")],
}


def _get(summary: dict[str, Any], key: str) -> float:
    value: Any = summary
    for part in key.split(".", 1) if key.startswith("ccw_energy_fraction_at.") else [key]:
        value = value[part]
    return float(value)


def small_beam(junction_mass: float) -> tuple[Structure, np.ndarray]:
    """The 12-cell 2×2 beam, right base fixed, first layer struck at 1.25 m/s."""
    s = beam3d(12, 2, 2, junction_mass=junction_mass).structure
    fixed = np.zeros_like(s.nodes, dtype=bool)
    fixed[s.node_sets["right_base"]] = True
    s = s.replace(fixed=fixed)
    v = np.zeros_like(s.nodes)
    v[s.node_sets["impact"], 0] = 1.25
    return s, v


def junction_rows(t_end: float) -> list[list[Any]]:
    """(junction mass, critical step, energy error at 0.05 and at 0.25 × critical) on the 12-cell beam."""
    rows = []
    for jm in (2e-6, 2e-5, 2e-4, 1e-2):
        s, v = small_beam(jm)
        model = TrussModel(s)
        crit = critical_time_step(model, s.nodes, INTEGRATORS["pefrl"]).critical
        errs: list[Any] = [simulate(model, s.nodes, v, t_end, integrator="pefrl", safety=sf,
                                    backend="auto").energy_drift if jm < 1e-2 else "not run" for sf in (BEFORE, 0.25)]
        rows.append([jm * 1e6, crit, *errs])
    return rows


def _run(name: str, safety: float, t_end: float | None, perturb: bool) -> dict[str, Any]:
    d = tomllib.loads((ROOT / "tensfem" / "scenes" / f"{name}.toml").read_text())
    d["integrator"]["safety"] = safety
    if t_end is not None:
        d["integrator"]["t_end"] = t_end
    if perturb:
        d["impact"]["v0"] *= 1 + PERTURBATION
    d["output"].update(vtu=False, snapshots=[], plots=False)
    with tempfile.TemporaryDirectory(prefix="tensfem-bench-") as tmp:
        t0 = time.perf_counter()
        summary = run_scene(parse_scene(d, f"{name} (benchmark, safety {safety})"), tmp)
        summary["process_s"] = time.perf_counter() - t0
        e = np.loadtxt(Path(tmp) / "energy.csv", delimiter=",", skiprows=2)
    err = np.abs(e[:, 3] - e[0, 3]) / abs(e[0, 3])
    summary["early_error"] = float(err[: max(len(err) // 10, 1)].max())  # the first tenth of the run
    return summary


def scene_rows(name: str, safeties: tuple[float, ...], t_end: float | None) -> list[list[Any]]:
    """Per safety (and the perturbed rerun): wall, speed-up, energy error, then each statistic and its change."""
    runs = [(f"{sf:g}", _run(name, sf, t_end, False)) for sf in safeties]
    runs.insert(safeties.index(0.25) + 1 if 0.25 in safeties else len(runs),
                (f"0.25, v0 × (1 + {PERTURBATION:g})", _run(name, 0.25, t_end, True)))
    base = dict(runs)[f"{BEFORE:g}"]
    rows = []
    for label, r in runs:
        row: list[Any] = [label, r["wall_s"], base["wall_s"] / r["wall_s"], r["energy_drift"], r["early_error"]]
        for key, _ in STATS[name]:
            try:
                value, ref = _get(r, key), _get(base, key)
            except (KeyError, TypeError):
                row += ["–", "–"]
                continue
            row += [value, f"{100 * (value / ref - 1):+.2f} %"]
        rows.append(row)
    return rows


def scene_header(name: str) -> list[str]:
    cols = ["dt / critical", "wall [s]", f"speed-up vs {BEFORE}", "largest relative energy error",
            "… in the first tenth of the run"]
    for _, label in STATS[name]:
        cols += [label, "change"]
    return cols
