"""Small statics against OpenSees: the 24-member star dome traced by arc-length, per converged step.

tensfem's arc-length (fixed steps of 0.1 in, Newton to rtol 1e-11) with its stability analysis and event location
off, on the numpy evaluation and on the fused one (numba, the same bits: tensfem.statics.fused, whose compiled
corrector runs each step's Newton loop in one call), then fused with the stability analysis (the inertia and lowest
eigenvalue of K_ff at every point), then with both;
openseespy on the same model (corotTruss elements, Newton, BandGeneral, its ArcLength integrator with the same
step, NormDispIncr 1e-10). The rounds are interleaved in one process and each entry is the median over them of
the wall time per converged step, with its ratio to OpenSees's median. Newton iterations per step are given
for tensfem (OpenSees does not report them). Usage: python benchmarks/small_statics.py [--quick] (writes
benchmarks/small_statics.md, or out/benchmarks_quick/small_statics.md).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from tensfem.reports.markdown import md_table
from tensfem.statics import ArcLength, StaticProblem, fused, trace_path
from tensfem.structure import Structure
from tensfem.verification import dome

STEP = 0.1  # arc-length step [in]


def _dome() -> tuple[Structure, np.ndarray]:
    s = Structure(dome.NODES, dome.MEMBERS, "bar", axial_stiffness=dome.EA,
                  fixed=np.r_[np.zeros((7, 3)), np.ones((6, 3))].astype(bool))
    f = np.zeros((13, 3))
    f[0, 2] = -1.0
    return s, f


def _tensfem(n: int, stability: bool, locate: bool, backend: str) -> Callable[[], tuple[int, float]]:
    s, f = _dome()

    def run() -> tuple[int, float]:
        p = trace_path(StaticProblem(s, load=f), ArcLength(step=STEP, max_step=STEP, min_step=STEP),
                       max_steps=n, stability=stability, locate_events=locate, backend=backend)
        return p.n_points - 1, float(p.iterations[1:].mean())
    return run


def _opensees(n: int) -> Callable[[], tuple[int, float]] | None:
    try:
        import openseespy.opensees as ops
    except ImportError:
        return None

    def run() -> tuple[int, float]:
        ops.wipe()
        ops.model("basic", "-ndm", 3, "-ndf", 3)
        for i, x in enumerate(dome.NODES):
            ops.node(i + 1, *map(float, x))
        for i in range(7, 13):
            ops.fix(i + 1, 1, 1, 1)
        ops.uniaxialMaterial("Elastic", 1, 1.0)
        for j, (a, b) in enumerate(dome.MEMBERS):
            ops.element("corotTruss", j + 1, int(a) + 1, int(b) + 1, dome.EA, 1)
        ops.timeSeries("Linear", 1)
        ops.pattern("Plain", 1, 1)
        ops.load(1, 0.0, 0.0, -1.0)
        for cmd in (("system", "BandGeneral"), ("numberer", "RCM"), ("constraints", "Plain")):
            getattr(ops, cmd[0])(cmd[1])
        ops.test("NormDispIncr", 1e-10, 50)
        ops.algorithm("Newton")
        ops.integrator("ArcLength", STEP, 1.0)
        ops.analysis("Static")
        done = 0
        while done < n and ops.analyze(1) == 0:
            done += 1
        return done, float("nan")
    return run


def section(quick: bool) -> list[str]:
    n, rounds = (100, 3) if quick else (400, 7)
    runs: dict[str, Callable[[], tuple[int, float]]] = {
        "tensfem numpy, stability and event location off": _tensfem(n, False, False, "numpy")}
    if fused.numba_installed():
        runs.update({"tensfem numba (fused), stability and event location off": _tensfem(n, False, False, "numba"),
                     "tensfem numba, stability on": _tensfem(n, True, False, "numba"),
                     "tensfem numba, stability and event location on": _tensfem(n, True, True, "numba")})
    ref = _opensees(n)
    if ref is not None:
        runs["OpenSees (corotTruss, Newton, BandGeneral, ArcLength)"] = ref
    times: dict[str, list[float]] = {k: [] for k in runs}
    iters: dict[str, float] = {}
    for run in runs.values():  # warm: imports, first factorizations
        run()
    for _ in range(rounds):
        for name, run in runs.items():
            t0 = time.perf_counter()
            steps, it = run()
            times[name].append((time.perf_counter() - t0) / max(steps, 1))
            iters[name] = it
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med.get("OpenSees (corotTruss, Newton, BandGeneral, ArcLength)")
    rows = [[k, 1e3 * m, "–" if base is None else m / base, "–" if np.isnan(iters[k]) else iters[k]]
            for k, m in med.items()]
    return ["\n## Small statics against OpenSees\n",
            __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip() + "\n",
            f"The star dome (21 unknowns), {n} arc-length steps of {STEP:g} in, medians of {rounds} interleaved "
            "rounds.\n",
            md_table(["run", "ms per converged step", "× OpenSees", "Newton iterations per step"], rows, ".3g"),
            "" if base is not None else "\nopenseespy is not installed here (`pip install tensfem[export]`): no "
            "OpenSees column.\n",
            "" if fused.numba_installed() else "\nnumba is not installed here (`pip install tensfem[fast]`): no "
            "fused rows.\n"]


if __name__ == "__main__":
    import standalone

    standalone.main("small_statics", "Small statics against OpenSees", section, "fewer steps and rounds")
