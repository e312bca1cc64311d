"""What the 3D beams' time step costs and buys (issue 14, item 2); a section of benchmarks/run.py.

1. The critical step of a 12-cell beam for junction masses from 2 mg to 10 g: the light junction nodes do not set
   it, the bars do, so neither massless junctions nor mass scaling can raise it.
2. The energy error of that beam at 0.05 × critical and at the scenes' safety for three junction masses: at the
   latter it does not depend on the junction mass either (it is the bounded oscillation of the modified energy
   of the stiff bar modes, of order (h ω)⁴, not a drift).
3. The two beam scenes at fractions of the critical step: wall time, speed-up against 0.05 × critical (the safety
   the scenes used before), the largest relative energy error (against the 1e-3 that tensfem's stability study
   calls accurate), and the wave statistics the reports use, with their change against the 0.05 reference. The
   reference is three runs at 0.05, with v0 as given and changed by ± one part in 1e12: their spread is how much
   the statistics move under round-off alone (the slack/taut switching of the cables makes the beams'
   trajectories chaotic), and the changes are taken against their mean. Two more runs at the scenes' own
   safety, with v0 perturbed the same way, show that spread at the step the scenes use: a change below it is
   no change at all.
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
from tensfem.runs.runner import run_scene
from tensfem.scene.model import parse_scene
from tensfem.structure import Structure
from tensfem.studies.stability import ENERGY_TOLERANCE

ROOT = Path(__file__).resolve().parents[1]
BEFORE = 0.05  # the scenes' safety before issue 14
PERTURBATIONS = (1e-12, -1e-12)  # relative changes of v0 that show the statistics' round-off spread
SAFETIES = (0.25, 0.3, 0.35, 0.4, 0.5)  # the fractions of the critical step compared with the reference


def scene_safety(name: str) -> float:
    """The safety the shipped scene runs at (read from its file, so that the tables follow the scene)."""
    return float(tomllib.loads((ROOT / "tensfem" / "scenes" / f"{name}.toml").read_text())["integrator"]["safety"])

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
    """(junction mass, critical step, energy error at 0.05 and at the scenes' safety) on the 12-cell beam."""
    rows = []
    used = scene_safety("beam2x2x30_single")
    for jm in (2e-6, 2e-5, 2e-4, 1e-2):
        s, v = small_beam(jm)
        model = TrussModel(s)
        crit = critical_time_step(model, s.nodes, INTEGRATORS["pefrl"]).critical
        errs: list[Any] = [simulate(model, s.nodes, v, t_end, integrator="pefrl", safety=sf,
                                    backend="auto").energy_drift if jm < 1e-2 else "not run" for sf in (BEFORE, used)]
        rows.append([jm * 1e6, crit, *errs])
    return rows


def _run(name: str, safety: float, t_end: float | None, perturb: float = 0.0) -> dict[str, Any]:
    d = tomllib.loads((ROOT / "tensfem" / "scenes" / f"{name}.toml").read_text())
    d["integrator"]["safety"] = safety
    if t_end is not None:
        d["integrator"]["t_end"] = t_end
    d["impact"]["v0"] *= 1 + perturb
    d["output"].update(vtu=False, snapshots=[], plots=False)
    with tempfile.TemporaryDirectory(prefix="tensfem-bench-") as tmp:
        t0 = time.perf_counter()
        summary = dict(run_scene(parse_scene(d, f"{name} (benchmark, safety {safety})"), tmp).summary)
        summary["process_s"] = time.perf_counter() - t0
        e = np.loadtxt(Path(tmp) / "energy.csv", delimiter=",", skiprows=2)
    err = np.abs(e[:, 3] - e[0, 3]) / abs(e[0, 3])
    summary["early_error"] = float(err[: max(len(err) // 10, 1)].max())  # the first tenth of the run
    return summary


def _label(safety: float, perturb: float) -> str:
    return f"{safety:g}" + (f", v0 × (1 {'+' if perturb > 0 else '−'} {abs(perturb):g})" if perturb else "")


def _stat(r: dict[str, Any], key: str) -> float | None:
    try:
        return _get(r, key)
    except (KeyError, TypeError):
        return None


def scene_rows(name: str, safeties: tuple[float, ...], t_end: float | None,
               perturbations: tuple[float, ...] = PERTURBATIONS) -> list[list[Any]]:
    """Per run: wall, speed-up, energy error and whether it is below the tolerance, then each statistic and its
    change against the mean of the reference runs (0.05 × critical, v0 as given and perturbed); a first row
    gives the reference runs' spread, (max − min) / mean of each statistic."""
    used = scene_safety(name)
    plan = [(BEFORE, p) for p in (0.0, *perturbations)]
    for sf in safeties:
        plan += [(sf, 0.0)] + ([(sf, p) for p in perturbations] if sf == used else [])
    runs = [(sf, p, _run(name, sf, t_end, p)) for sf, p in plan]
    refs = [r for sf, _, r in runs if sf == BEFORE]
    spread: list[Any] = [f"reference: spread of the {len(refs)} runs at {BEFORE:g}", "", "", "", "", ""]
    means = {}
    for key, _ in STATS[name]:
        vals = [v for v in (_stat(r, key) for r in refs) if v is not None]
        means[key] = float(np.mean(vals)) if vals else None
        spread += ["", f"{100 * (max(vals) - min(vals)) / abs(means[key]):.2f} %" if vals else "–"]
    rows = [spread]
    base_wall = refs[0]["wall_s"]
    for sf, p, r in runs:
        row: list[Any] = [_label(sf, p) + (" (the scenes)" if sf == used and not p else ""), r["wall_s"],
                          base_wall / r["wall_s"], r["energy_drift"], "yes" if r["energy_drift"] < ENERGY_TOLERANCE
                          else "no", r["early_error"]]
        for key, _ in STATS[name]:
            value, ref = _stat(r, key), means[key]
            row += ["–", "–"] if value is None or ref is None else [value, f"{100 * (value / ref - 1):+.2f} %"]
        rows.append(row)
    return rows


def verdict(name: str, rows: list[list[Any]]) -> str:
    """Which fractions of the critical step kept the energy error below the tolerance in every run (from the
    table's rows), and the one the scene uses."""
    worst: dict[str, float] = {}
    for r in rows[1:]:
        sf = str(r[0]).split(",")[0].split(" ")[0]
        worst[sf] = max(worst.get(sf, 0.0), float(r[3]))
    ok = [sf for sf, e in worst.items() if e < ENERGY_TOLERANCE]
    bad = [sf for sf, e in worst.items() if e >= ENERGY_TOLERANCE]
    return (f"Energy error below {ENERGY_TOLERANCE:g} in every run at {', '.join(ok) or 'none'} × critical"
            + (f", not at {', '.join(bad)}" if bad else "") + f"; the scene runs at {scene_safety(name):g}.")


def scene_header(name: str) -> list[str]:
    cols = ["dt / critical", "wall [s]", f"speed-up vs {BEFORE}", "largest relative energy error",
            f"below {ENERGY_TOLERANCE:g}", "… in the first tenth of the run"]
    for _, label in STATS[name]:
        cols += [label, "change"]
    return cols
