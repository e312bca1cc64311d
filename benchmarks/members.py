"""New member kinds: what clustered cables, pulleys with friction and buckling bars cost per member in the
explicit loop.

The struck 2D strip (the paper's lattice) integrated by velocity Verlet with its cables gathered into clusters
(chains of up to eight cables that share nodes, walked greedily) against the same strip unclustered, in the same
process: the rounds are interleaved and each entry is the median over them of the loop's member force evaluations
per second, with the median over them of its ratio to the plain strip's rate of the same round, same backend. The
last column spreads the loop's extra time over the members of the new kind alone: what one of them costs, counted
in plain members (1 + (1/ratio − 1) × all members / those members). A clustered segment costs one more pass
(its length and its cluster's sums, in path order); the member pass then takes its share of the elongation. Buckling
bars (the elastica law: a buckled bar solves for its elastica's parameter m at every evaluation) are timed against
linear bars on both backends, slender enough that the strip's prestress buckles them (the table says how many are at
their critical load at the end). Just past buckling (m below 10⁻³, as the strip's prestress leaves them) that is
the series of the complete elliptic integrals and one Newton step; "far past" gives the bars rest lengths 0.5 %
longer, so that they start at m ≈ 0.005, where it is Newton's method on the integrals by the arithmetic–geometric
mean (that strip is out of equilibrium: it is timed, not studied); "below P_cr" gives them a thousand times
the bending stiffness, so that few buckle (the law's test against Euler's load alone, for most). Pulleys with
friction: a few of those chains with μ = 0.2 at their pulleys, or many, the rest of the strip plain; their return
mapping is the same code on both backends (the open chains that do not stick settled in one call, compiled by
numba, the rest numpy), between the kernel's drift and its force pass on the fused one, and under the wave they
slip. With a few, the step's fixed cost of handing the pulleys to the kernel dominates; with many, their return
mapping. Usage: python
benchmarks/members.py [--quick] (writes benchmarks/members.md, or out/benchmarks_quick/members.md).
"""

from __future__ import annotations

import statistics
from typing import Any

import numpy as np

from tensfem.builders.strip2d import strip2d
from tensfem.dynamics import Recorder, TrussModel, fused_available, simulate
from tensfem.laws import BucklingBar
from tensfem.reports.markdown import md_table
from tensfem.structure import Structure

#: EI of the strip's bars as elastica bars [N·m²]: a critical load of about 0.05 mN, below the bars' prestress
BENDING = 4e-9
#: clusters with friction μ = 0.2 in the strip (their return mapping: the same code on both backends), a few and many
PULLEY_CLUSTERS = 8
MANY_PULLEY_CLUSTERS = 512


def chains(s: Structure, longest: int = 8) -> list[np.ndarray]:
    """Disjoint chains of cables sharing nodes, each of two to ``longest`` members, walked greedily."""
    cables = set(np.flatnonzero(s.is_cable).tolist())
    at: dict[int, list[int]] = {}
    for m in cables:
        for n in s.members[m]:
            at.setdefault(int(n), []).append(m)
    used: set[int] = set()
    out = []
    for m in sorted(cables):
        if m in used:
            continue
        path, nodes, end = [m], set(s.members[m].tolist()), int(s.members[m, 1])
        while len(path) < longest:
            nxt = [c for c in at[end] if c not in used and c not in path
                   and int(s.members[c][s.members[c] != end][0]) not in nodes]
            if not nxt:
                break
            path.append(nxt[0])
            end = int(s.members[nxt[0]][s.members[nxt[0]] != end][0])
            nodes.add(end)
        if len(path) >= 2:
            used.update(path)
            out.append(np.array(path))
    return out


def _rate(model: TrussModel, x0: np.ndarray, v0: np.ndarray, steps: int, dt: float, backend: str
          ) -> tuple[float, np.ndarray]:
    """Member evaluations per second, and the positions at the end."""
    tr = simulate(model, x0, v0, steps * dt, dt=dt, backend=backend, check_every=steps, allow_unstable=True,
                  integrator="verlet", record=Recorder(every=steps, fields=("x",)))
    assert tr.x is not None
    return float(tr.n_force * model.structure.n_members / tr.wall_s), tr.x[-1]


def _buckled(model: TrussModel, x: np.ndarray) -> int:
    """How many elastica bars are past their critical load at x."""
    s = model.structure
    law = s.laws[-1]
    assert isinstance(law, BucklingBar)
    bars = s.member_set("bars")
    return int(np.sum(-model.member_state(x).force[bars] >= law.critical_load(s.rest_length[bars]) * (1 - 1e-12)))


def rows(size: tuple[int, int], steps: int, rounds: int) -> list[list[Any]]:
    st = strip2d(*size)
    s = st.structure
    v0 = np.zeros((s.n_nodes, 2))
    v0[st.node_col == 0, 0] = 5.0
    clustered = s.replace(clusters=chains(s))
    n_seg = sum(c.size for c in clustered.clusters)
    buckling = s.with_law(BucklingBar(bending_stiffness=BENDING), s.member_set("bars"))
    far = buckling.replace(rest_length=np.where(s.is_bar, 1.005, 1.0) * s.rest_length)
    below = s.with_law(BucklingBar(bending_stiffness=1000 * BENDING), s.member_set("bars"))
    few = chains(s)[:PULLEY_CLUSTERS]
    pulleys = s.replace(clusters=few, cluster_friction=[0.2] * len(few))
    many = chains(s)[:MANY_PULLEY_CLUSTERS]
    many_pulleys = s.replace(clusters=many, cluster_friction=[0.2] * len(many))
    cases = {("plain", "numba"): s, ("clustered", "numba"): clustered, ("buckling bars", "numba"): buckling,
             ("buckling bars, far past", "numba"): far, ("buckling bars, below P_cr", "numba"): below,
             ("pulleys with friction", "numba"): pulleys, ("pulleys with friction, many", "numba"): many_pulleys,
             ("plain", "numpy"): s, ("clustered", "numpy"): clustered, ("buckling bars", "numpy"): buckling,
             ("buckling bars, far past", "numpy"): far, ("buckling bars, below P_cr", "numpy"): below,
             ("pulleys with friction", "numpy"): pulleys, ("pulleys with friction, many", "numpy"): many_pulleys}
    if not fused_available():
        cases = {k: v for k, v in cases.items() if k[1] == "numpy"}
    models = {k: TrussModel(v) for k, v in cases.items()}
    dt = 2e-7
    rates: dict[tuple[str, str], list[float]] = {k: [] for k in models}
    last: dict[tuple[str, str], np.ndarray] = {}
    for _ in range(rounds):
        for key, model in models.items():
            rate, last[key] = _rate(model, s.nodes, v0, steps if key[1] == "numba" else steps // 10, dt, key[1])
            rates[key].append(rate)
    special = {"plain": 0, "clustered": n_seg, "buckling bars": int(s.is_bar.sum()),
               "buckling bars, far past": int(s.is_bar.sum()), "buckling bars, below P_cr": int(s.is_bar.sum()),
               "pulleys with friction": sum(c.size for c in few),
               "pulleys with friction, many": sum(c.size for c in many)}
    out = []
    for (name, backend), r in rates.items():
        # each round's rate over the plain strip's of the same round (the machine's speed drifts between rounds)
        ratio = statistics.median([a / b for a, b in zip(r, rates[("plain", backend)], strict=True)])
        # the loop's extra time, 1/ratio − 1 plain loops, spread over the special members alone
        each = 1.0 + (1.0 / ratio - 1.0) * s.n_members / special[name] if special[name] else 1.0
        what = (f"{len(clustered.clusters)} clusters, {n_seg} segments" if name == "clustered" else
                f"{len(few)} clusters with friction, {sum(c.size for c in few)} segments"
                if name == "pulleys with friction" else
                f"{len(many)} clusters with friction, {sum(c.size for c in many)} segments"
                if name == "pulleys with friction, many" else
                f"{int(s.is_bar.sum())} elastica bars, {_buckled(models[(name, backend)], last[(name, backend)])} "
                "buckled at the end" if name.startswith("buckling bars") else "")
        out.append([name, backend, what, s.n_members, statistics.median(r), ratio, each])
    return out


def atwood_rows(steps: int, rounds: int) -> list[list[Any]]:
    """The three-member capstan Atwood machine (tests/test_capstan.py's) on both backends: wall time per step of
    the loop, medians of interleaved rounds, and the ratio to the numpy stepper's (why ``backend="auto"`` keeps
    small models with pulleys with friction on numpy: ``steppers.AUTO_PULLEYS_MIN_MEMBERS``)."""
    nodes = np.array([[0.0, 1.0], [0.0, 2.0], [1.0, 2.0], [1.0, 1.0]])
    fixed = np.zeros((4, 2), dtype=bool)
    fixed[[1, 2]] = True
    s = Structure(nodes, [[0, 1], [1, 2], [2, 3]], "cable", axial_stiffness=1e5, node_mass=[1.0, 0, 0, 3.0],
                  fixed=fixed).with_cluster([0, 1, 2, 3], prestrain=1e-4, friction=0.2)
    model = TrussModel(s, gravity=[0.0, -9.81])
    backends = ["numpy", "numba"] if fused_available() else ["numpy"]
    walls: dict[str, list[float]] = {b: [] for b in backends}
    for _ in range(rounds):
        for b in backends:
            tr = simulate(model, s.nodes, None, steps * 2.5e-4, dt=2.5e-4, integrator="verlet", backend=b)
            walls[b].append(tr.wall_s / steps)
    base = statistics.median(walls["numpy"])
    return [[b, 1e6 * statistics.median(w), statistics.median(w) / base] for b, w in walls.items()]


def section(quick: bool) -> list[str]:
    size, steps, rounds = ((10, 100), 200, 3) if quick else ((20, 200), 200, 19)
    return ["\n## Member kinds: the cost of clustered cables, pulleys with friction and buckling bars\n",
            __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip() + "\n",
            md_table(["members", "backend", "of which", "members", "member evaluations per second (median)",
                      "/ plain, same backend", "one such member, in plain members"], rows(size, steps, rounds),
                     ".3g"),
            "\n" + " ".join(atwood_rows.__doc__.split()) + "\n",
            md_table(["backend", "µs per step (median)", "/ numpy"], atwood_rows(500 if quick else 2000, rounds),
                     ".3g")]


if __name__ == "__main__":
    import standalone

    standalone.main("members", "Member kinds benchmark", section, "a smaller strip")
