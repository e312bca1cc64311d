"""Devices: what damping, gravity and a ground cost in the explicit loop.

The struck 2D strip (the paper's lattice, rows × cols cells) integrated on the fused kernel with each device
against the undamped run, in the same process: the rounds are interleaved (undamped, then each device, repeated)
and each entry is the median over them of the loop's member force evaluations per second, with its ratio to the
undamped median. Mass damping costs one pass over the DOFs per half stage; Rayleigh β (or member dashpots) adds
four damping passes over the members (Heun's rule in each half stage), the first of which also stores the members'
directions and coefficients for the other three; a ground adds a pass over the nodes at every force evaluation.
Usage: python benchmarks/devices.py [--quick] (writes benchmarks/devices.md, or out/benchmarks_quick/devices.md).
"""

from __future__ import annotations

import statistics
from typing import Any

import numpy as np

from tensfem.builders.strip2d import strip2d
from tensfem.dynamics import Damping, Ground, TrussModel, fused_available, simulate
from tensfem.reports.markdown import md_table

DEVICES: dict[str, dict[str, Any]] = {
    "undamped (baseline)": {},
    "gravity": {"gravity": [0.0, -9.81]},
    "mass damping α": {"damping": Damping(mass=10.0)},
    "Rayleigh α + β": {"damping": Damping(mass=10.0, stiffness=1e-7)},
    "member dashpots": {"damping": Damping(members=1e-3)},
    "gravity + ground with friction": {"gravity": [0.0, -9.81],
                                       "ground": Ground([0.0, -1e-4], [0.0, 1.0], 1e5, friction=0.3)},
}


def rows(size: tuple[int, int], steps: int, rounds: int) -> list[list[Any]]:
    st = strip2d(*size)
    s = st.structure
    v0 = np.zeros((s.n_nodes, 2))
    v0[st.node_col == 0, 0] = 5.0
    models = {name: TrussModel(s, **kw) for name, kw in DEVICES.items()}
    dt = 2e-7  # below every model's stable step (the same step for all: the same work per step)
    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(rounds):
        for name, model in models.items():
            tr = simulate(model, s.nodes, v0, steps * dt, dt=dt, backend="numba", check_every=steps)
            rates[name].append(tr.n_force * s.n_members / tr.wall_s)
    base = statistics.median(rates["undamped (baseline)"])
    return [[name, s.n_members, steps, statistics.median(r), statistics.median(r) / base] for name, r in rates.items()]


def section(quick: bool) -> list[str]:
    if not fused_available():
        return ["\n## Devices\n", "numba is not installed: the fused kernel's costs were not measured.\n"]
    size, steps, rounds = ((10, 100), 200, 3) if quick else ((20, 200), 400, 5)
    return ["\n## Devices: the cost of damping, gravity and a ground in the fused loop\n",
            __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip() + "\n",
            md_table(["device", "members", "steps", "member evaluations per second (median)", "/ undamped"],
                     rows(size, steps, rounds), ".3g")]


if __name__ == "__main__":
    import standalone

    standalone.main("devices", "Devices benchmark", section, "a smaller strip")
