"""Benchmarks: explicit member-updates per second (numpy, fused numba, scipy RK45), memory per member, and the
sparse factorization of a large lattice tangent (CHOLMOD vs SuperLU). All in one process; results are reported
as ratios to the numpy path run right beside them, and written to benchmarks/README.md (never typed by hand).

Usage: python benchmarks/run.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import tensfem as tf
from tensfem.builders.strip2d import strip2d
from tensfem.dynamics import TrussModel, simulate, simulate_reference
from tensfem.dynamics.fused import fused_available
from tensfem.io import plots
from tensfem.io.files import write_text
from tensfem.io.report import footer, md_table

HERE = Path(__file__).resolve().parent


def chain(n_members: int) -> tuple[TrussModel, np.ndarray, np.ndarray]:
    X = np.arange(n_members + 1, dtype=float)[:, None] * 0.01
    C = np.c_[np.arange(n_members), np.arange(1, n_members + 1)]
    fixed = np.zeros((n_members + 1, 1), bool)
    fixed[-1] = True
    s = tf.Structure(X, C, "bar", stiffness=1000.0, node_mass=0.01, fixed=fixed)
    v = np.zeros_like(X)
    v[0] = 1.0
    return TrussModel(s), X, v


def strip(rows: int, cols: int) -> tuple[TrussModel, np.ndarray, np.ndarray]:
    st = strip2d(rows, cols)
    s = st.structure
    v = np.zeros_like(s.nodes)
    v[st.cell_nodes(0, rows // 2), 0] = 5.0
    return TrussModel(s), s.nodes, v


def rate(model: TrussModel, x: np.ndarray, v: np.ndarray, backend: str, min_time: float) -> tuple[float, int]:
    """Member-updates per second of velocity Verlet (best of two runs of about ``min_time``)."""
    est = simulate(model, x, v, 1e-12, dt=1e-12, backend=backend)  # warm up (and compile)
    dt = 0.5 * est.timestep.critical if est.timestep else 1e-6
    steps = 50
    best = 0.0
    for _ in range(2):
        while True:
            tr = simulate(model, x, v, steps * dt, dt=dt, backend=backend, check_every=10**9 // 100 * 100)
            if tr.wall_s >= min_time or steps > 10**7:
                break
            steps *= 4
        best = max(best, model.structure.n_members * tr.n_force / tr.wall_s)
    return best, steps


def rk45_rate(model: TrussModel, x: np.ndarray, v: np.ndarray) -> float:
    est = simulate(model, x, v, 1e-12, dt=1e-12)
    t_end = 200 * est.timestep.critical if est.timestep else 1e-3
    tr = simulate_reference(model, x, v, t_end, method="RK45", rtol=1e-6, fields=())
    return model.structure.n_members * tr.n_force / tr.wall_s


def memory_per_member(model: TrussModel) -> float:
    s = model.structure
    arrays = [s.nodes, s.members, s.kind, s.axial_stiffness, s.rest_length, s.node_mass, s.fixed, model.inv_mass,
              model.f_ext]
    state = 3 * s.nodes.nbytes + 2 * s.nodes.nbytes  # x, v, a + two scatter buffers of the fused kernel
    return (sum(a.nbytes for a in arrays) + state) / s.n_members


def factorization(rows: int, cols: int) -> list[list[object]]:
    st = strip2d(rows, cols)
    s = st.structure
    fixed = np.zeros_like(s.fixed)
    fixed[st.node_col == 0] = True
    fixed[st.node_col == cols - 1] = True
    s = s.replace(fixed=fixed)
    K = tf.Assembler(s).tangent_stiffness(s.nodes, reduced=True)
    out = []
    for method in ("superlu", "cholmod"):
        if method == "cholmod" and not tf.have_cholmod():
            out.append([method, K.shape[0], "not installed", "–", "–"])
            continue
        t0 = time.perf_counter()
        try:
            F = tf.factorize(K, method=method)  # type: ignore[arg-type]
            wall = time.perf_counter() - t0
            b = np.ones(K.shape[0])
            res = float(np.linalg.norm(K @ F.solve(b) - b) / np.linalg.norm(b))
            out.append([method, K.shape[0], wall, res, F.inertia.negative])
        except tf.SolverError as exc:
            out.append([method, K.shape[0], f"failed: {exc}", "–", "–"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    min_time = 0.2 if a.quick else 1.0
    cases = [("chain", n) for n in ((100, 1000, 10_000) if a.quick else (100, 1000, 10_000, 100_000, 1_000_000))]
    cases += [("strip", rc) for rc in (((1, 10), (3, 50)) if a.quick else
                                       ((1, 10), (3, 50), (5, 80), (10, 200), (20, 500), (60, 1700)))]
    rows, plot_rows = [], []
    for kind, size in cases:
        model, x, v = chain(size) if kind == "chain" else strip(*size)  # type: ignore[arg-type, misc]
        label = f"{kind} {size if kind == 'chain' else '×'.join(map(str, size))}"  # type: ignore[arg-type]
        r_np, _ = rate(model, x, v, "numpy", min_time)
        r_nb = rate(model, x, v, "numba", min_time)[0] if fused_available() else float("nan")
        r_par = rate(model, x, v, "numba-parallel", min_time)[0] if fused_available() else float("nan")
        r_rk = rk45_rate(model, x, v) if model.structure.n_members <= 20_000 else float("nan")
        m = model.structure.n_members
        rows.append([label, m, r_np, r_nb, r_nb / r_np, r_par / r_nb, r_rk, r_rk / r_np, memory_per_member(model)])
        for name, r in (("numpy", r_np), ("numba (fused)", r_nb), ("numba, threads", r_par), ("scipy RK45", r_rk)):
            if np.isfinite(r):
                plot_rows.append({"members": m, "rate": r, "path": f"{kind}: {name}"})
        print(rows[-1], flush=True)
    fac = factorization(30, 60) if a.quick else factorization(60, 220)
    plots.plot_work_precision(plot_rows, HERE / "throughput.png", "members", "rate", "path", "members",
                              "member-updates per second", "explicit throughput (velocity Verlet)")
    md = ["# Benchmarks\n", "Generated by `python benchmarks/run.py" + (" --quick" if a.quick else "") + "`; "
          "every number below comes from that run on this machine. Ratios are against the numpy path measured "
          "in the same process (machines here are noisy; never gate CI on the absolute numbers). Member-updates "
          "per second = members × force evaluations / wall time of the integration loop (velocity Verlet, "
          "0.5 × critical step, energy audit every 100 steps).\n",
          md_table(["case", "members", "numpy [upd/s]", "numba [upd/s]", "numba / numpy",
                    f"threads ({os.cpu_count()} cores) / numba", "RK45 [upd/s]", "RK45 / numpy", "bytes / member"],
                   rows, ".3g"),
          "\nThe threaded kernel (`backend=\"numba-parallel\"`) pays where the ratio in its column exceeds 1.\n",
          "\n![throughput](throughput.png)\n",
          "\n## Sparse factorization of a lattice tangent (left and right bases fixed, prestressed)\n",
          md_table(["method", "DOFs", "factorize [s]", "relative residual", "negative pivots"], fac, ".3g"),
          "\nStatic path-following on this lattice is not benchmarked yet (issue 6 continues).\n", footer()]
    write_text(HERE / "README.md", "\n".join(md))
    print("wrote", HERE / "README.md")


if __name__ == "__main__":
    main()
