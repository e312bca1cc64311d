"""What sets the time step of the 3D beams (issue 14, item 2): a study to rerun, not a benchmark of speed.

On a 12-cell 2×2 beam (docs/physics.md §6, "cross" interfaces, right base fixed, first layer struck at 1.25 m/s,
0.12 s) it prints
1. the critical step for junction masses from 2 mg to 10 g (is the light junction node the limit?), and
2. for PEFRL at several fractions of the critical step (and heavier junctions): the energy error, the wall time
   and the largest difference of the cell nodes' positions at the end from the 0.05 × critical run.

Usage: python benchmarks/beam_step_study.py
"""

from __future__ import annotations

import time

import numpy as np

from tensfem.builders.beam3d import beam3d
from tensfem.dynamics import INTEGRATORS, Recorder, TrussModel, critical_time_step, simulate
from tensfem.structure import Structure


def beam(junction_mass: float) -> tuple[Structure, np.ndarray, np.ndarray]:
    s = beam3d(12, 2, 2, junction_mass=junction_mass).structure
    fixed = np.zeros_like(s.nodes, dtype=bool)
    fixed[s.node_sets["right_base"]] = True
    s = s.replace(fixed=fixed)
    v = np.zeros_like(s.nodes)
    v[s.node_sets["impact"], 0] = 1.25
    return s, v, np.setdiff1d(np.arange(s.n_nodes), s.node_sets["junctions"])


def run(junction_mass: float, safety: float) -> tuple[Structure, object, float, np.ndarray]:
    s, v, cells = beam(junction_mass)
    t0 = time.perf_counter()
    tr = simulate(TrussModel(s), s.nodes, v, 0.12, integrator="pefrl", safety=safety, backend="auto",
                  record=Recorder(2000, ("x",)))
    return s, tr, time.perf_counter() - t0, cells


def main() -> None:
    print("junction mass [kg] | critical step [s]")
    for jm in (2e-6, 2e-5, 2e-4, 1e-2):
        s, _, _ = beam(jm)
        print(f"{jm:g} | {critical_time_step(TrussModel(s), s.nodes, INTEGRATORS['pefrl']).critical:.4g}")
    s, ref, w_ref, cells = run(2e-6, 0.05)
    x_ref = ref.recorded("x")[-1]  # type: ignore[attr-defined]
    u = np.abs(x_ref - s.nodes)[cells].max()
    print("\njunction mass | dt / critical | energy error | speed-up vs 0.05 | cell-node x difference / max |u|")
    print(f"2e-06 | 0.05 | {ref.energy_drift:.3g} | 1 | 0")  # type: ignore[attr-defined]
    for jm, safety in ((2e-6, 0.1), (2e-6, 0.2), (2e-5, 0.2), (2e-4, 0.2), (2e-4, 0.5)):
        _, tr, w, _ = run(jm, safety)
        d = np.abs(tr.recorded("x")[-1] - x_ref)[cells].max() / u  # type: ignore[attr-defined]
        print(f"{jm:g} | {safety} | {tr.energy_drift:.3g} | {w_ref / w:.2f} | {d:.3g}")  # type: ignore[attr-defined]


if __name__ == "__main__":
    main()
