"""Benchmarks: explicit member-updates per second (numpy, fused numba, scipy RK45) for truss chains, lattices and
the tabulated-law chain of docs/physics.md §4, memory per member, the share of run time spent writing output, and
static path-following on a 2D lattice of 1e5 DOFs (CHOLMOD vs SuperLU). All in one process; results are reported
as ratios to a baseline run right beside them, and written to benchmarks/README.md (never typed by hand).

Usage: python benchmarks/run.py [--quick] [--out DIR] [--quiet]
(``--quick`` writes to out/benchmarks_quick unless --out says otherwise; only the full run writes benchmarks/.)
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import tensfem as tf
from tensfem import progress
from tensfem.builders.chain import chain as build_chain
from tensfem.builders.strip2d import strip2d
from tensfem.dynamics import TrussModel, fused_available, get_integrator, make_stepper, simulate, simulate_reference
from tensfem.formats.files import write_text
from tensfem.laws import TabulatedLaw
from tensfem.linalg import SymbolicCache, have_pardiso
from tensfem.reports import plots
from tensfem.reports.markdown import footer, md_table
from tensfem.runs.runner import run_scene
from tensfem.scene.model import parse_scene
from tensfem.statics.path import LoadControl, trace_path
from tensfem.studies.cases import prism_law, pushed_strip

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the section modules beside this file
import beams
import devices
import loop
import members
import pictures
import process
import small_statics
import threads
import vibrations

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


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


def law_chain(n_discs: int) -> tuple[TrussModel, np.ndarray, np.ndarray]:
    """The 1D chain of scenes/chain1d.toml (tabulated t-prism law), first disc struck at 5 m/s."""
    law = _chain_law()
    ch = build_chain(law, n_discs=n_discs)
    v = np.zeros_like(ch.x0)
    v[0, 0] = 5.0
    return TrussModel(ch.structure, ch.external_force), ch.x0, v


@functools.cache
def _chain_law() -> TabulatedLaw:
    return prism_law(regularization="linear", min_slope_factor=0.5, lock_strain=0.9)[0]


def rate(model: TrussModel, x: np.ndarray, v: np.ndarray, backend: str, min_time: float) -> tuple[float, int]:
    """Member-updates per second of velocity Verlet (best of two runs of about ``min_time``)."""
    est = simulate(model, x, v, 1e-12, dt=1e-12, integrator="verlet", backend=backend)  # warm up (and compile)
    dt = 0.5 * est.timestep.critical if est.timestep else 1e-6
    steps = 50
    best = 0.0
    for _ in range(2):
        while True:
            tr = simulate(model, x, v, steps * dt, dt=dt, integrator="verlet", backend=backend,
                          check_every=10**9 // 100 * 100)
            if tr.wall_s >= min_time or steps > 10**7:
                break
            steps *= 4
        best = max(best, model.structure.n_members * tr.n_force / tr.wall_s)
    return best, steps


def thread_ratio(model: TrussModel, x: np.ndarray, v: np.ndarray, steps: int, rounds: int = 5
                 ) -> tuple[float, float, float]:
    """threads / serial of the fused kernel from ``rounds`` pairs of runs of ``steps`` steps (the count ``rate``
    found for the serial kernel), serial then threaded back to back: the median of the pairs' ratios, and their
    smallest and largest. A pair sees the same phase of a noisy machine; two best-of rates taken a minute apart
    need not (their ratio swung by ±0.25 here)."""
    # compile and start the threads
    est = simulate(model, x, v, 1e-12, dt=1e-12, integrator="verlet", backend="numba-parallel")
    dt = 0.5 * est.timestep.critical if est.timestep else 1e-6
    ratios = []
    for _ in range(rounds):
        pair = [simulate(model, x, v, steps * dt, dt=dt, integrator="verlet", backend=b,
                         check_every=10**9 // 100 * 100)
                for b in ("numba", "numba-parallel")]
        ratios.append((pair[1].n_force / pair[1].wall_s) / (pair[0].n_force / pair[0].wall_s))
    return float(np.median(ratios)), min(ratios), max(ratios)


def rk45_rate(model: TrussModel, x: np.ndarray, v: np.ndarray) -> float:
    est = simulate(model, x, v, 1e-12, dt=1e-12, integrator="verlet")
    t_end = 200 * est.timestep.critical if est.timestep else 1e-3
    tr = simulate_reference(model, x, v, t_end, method="RK45", rtol=1e-6, fields=())
    return model.structure.n_members * tr.n_force / tr.wall_s


def memory_per_member(model: TrussModel) -> float:
    s = model.structure
    arrays: list[np.ndarray] = [s.nodes, s.members, s.kind, s.axial_stiffness, s.rest_length, s.node_mass, s.fixed,
                                model.inv_mass, model.f_ext]
    state = 3 * s.nodes.nbytes + s.nodes.nbytes  # x, v, a + the fused kernel's nodal-force array
    return (sum(a.nbytes for a in arrays) + state) / s.n_members


@contextlib.contextmanager
def _no_symbolic_cache() -> Iterator[None]:
    """The statics as before the symbolic cache: every factorization analyses the pattern afresh (CHOLMOD's
    simplicial LDLᵀ) — the baseline of the cached path, run in the same process."""
    import tensfem.statics.linear as lin

    real = lin.factorize
    lin.factorize = lambda K, method="auto", cache=None: real(K, method)  # type: ignore[assignment]
    try:
        yield
    finally:
        lin.factorize = real  # type: ignore[assignment]


PUSH_SOLVERS = (("superlu", "superlu", False), ("cholmod, LDLᵀ analysed every step (before)", "cholmod", False),
                ("cholmod, LDLᵀ analysed once per path (nested dissection)", "cholmod", True),
                ("pardiso, Cholesky analysed once per path (MKL, 1 thread)", "pardiso", True),
                ("pardiso, the same with 2 threads", "pardiso-2", True))
AVAILABLE = {"cholmod": tf.have_cholmod, "pardiso": have_pardiso}


@contextlib.contextmanager
def _pardiso_threads(n: int) -> Iterator[None]:
    """PARDISO on n threads inside the block (tensfem's default is one)."""
    from tensfem import _pardiso

    before = _pardiso.threads()
    _pardiso.set_threads(n)
    try:
        yield
    finally:
        _pardiso.set_threads(before)


def static_push(rows: int, cols: int, push: float, step: float) -> tuple[list[list[object]], dict[str, Any]]:
    """Path-following on a strip (docs/physics.md §5, prestrain 1e-5): the W corners of the first column held, the
    E corners of the last column pushed together along −x by λ (load control of the prescribed group), y of
    the pushed corners held. The same path with each sparse solver; the curves must agree."""
    problem, pushed = pushed_strip(rows, cols)
    s = problem.structure
    rows_out: list[list[object]] = []
    curves: dict[str, Any] = {}
    walls: dict[str, float] = {}
    for label, solver, cached in PUSH_SOLVERS:
        method, _, n_threads = solver.partition("-")
        if method in AVAILABLE and not AVAILABLE[method]():
            rows_out.append([label, problem.n_free, s.n_members, "not installed", *["–"] * 6])
            continue
        with (_pardiso_threads(int(n_threads)) if n_threads else contextlib.nullcontext(),
              contextlib.nullcontext() if cached else _no_symbolic_cache()):
            path = trace_path(problem, LoadControl(step=step, max_step=step), lam_max=push, stability=False,
                              locate_events=False, solver=method)
        force = np.array([-float(np.sum(r[pushed, 0])) for r in path.reactions])  # compressive reaction [N]
        curves[label] = (path.load_factor, force)
        walls[label] = path.wall_s
        n_it = int(np.sum(path.iterations))
        base = walls.get(PUSH_SOLVERS[1][0], math.nan)
        rows_out.append([label, problem.n_free, s.n_members, path.wall_s, base / path.wall_s,
                         len(path.load_factor) - 1, n_it, path.n_factorizations,
                         path.wall_s / max(path.n_factorizations, 1), path.status == 0])
    before = curves.get(PUSH_SOLVERS[1][0])
    for row in rows_out:  # each path's reactions against the uncached CHOLMOD path's
        row.append(_difference(curves[row[0]], before) if row[0] in curves and before is not None else "–")
    return rows_out, {"curves": curves, "agreement": _agreement(curves), "dofs": problem.n_free}


def _difference(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float | str:
    """Largest difference of two reaction curves relative to the largest reaction; "–" off the same load factors."""
    if a[0].shape != b[0].shape or not np.allclose(a[0], b[0]):
        return "–"
    return float(np.max(np.abs(a[1] - b[1])) / max(np.abs(b[1]).max(), 1e-300))


def _agreement(curves: dict[str, Any]) -> float | None:
    """Largest relative difference of the reaction curves from the SuperLU one (same load factors)."""
    if "superlu" not in curves or len(curves) < 2:
        return None
    diffs = [d for k, c in curves.items() if k != "superlu"
             if isinstance(d := _difference(c, curves["superlu"]), float)]
    return max(diffs) if diffs else None


def output_share(t_end: float) -> list[list[object]]:
    """The 3×50 strip scene for ``t_end`` with no frames, VTU frames of every field at the scene's cadence, and a
    VTU frame every 200 steps: loop time, time spent writing output, its share, bytes written."""
    import copy
    import shutil
    import tempfile
    import tomllib

    base = tomllib.loads((ROOT / "scenes" / "strip3x50_v5.toml").read_text())
    base["integrator"]["t_end"] = t_end
    base["output"].update(snapshots=[], plots=False)
    out_rows: list[list[object]] = []
    for label, vtu, every in (("no VTU", False, 0), ("VTU every 2000 steps (scene)", True, 2000),
                              ("VTU every 200 steps", True, 200)):
        d = copy.deepcopy(base)
        d["output"].update(vtu=vtu, vtu_every=every)
        tmp = Path(tempfile.mkdtemp(prefix="tensfem-bench-"))
        try:
            r = dict(run_scene(parse_scene(d, "strip3x50_v5 (benchmark)"), tmp).summary)
            size = sum(f.stat().st_size for f in tmp.rglob("*") if f.is_file())
            n_vtu = len(list(tmp.rglob("*.vtu")))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        out_rows.append([label, r["n_steps"], n_vtu, r["wall_s"], r["output_s"], r["output_share"], size / 1e6])
    return out_rows


def factorization(rows: int, cols: int) -> list[list[object]]:
    """One factorization of a prestressed lattice tangent by each solver, and CHOLMOD's numeric factorization
    alone after one symbolic analysis (AMD or nested dissection; simplicial LDLᵀ or supernodal L Lᵀ): the
    numbers behind the choice in tensfem.linalg (simplicial LDLᵀ, nested dissection, analysed once per path)."""
    st = strip2d(rows, cols)
    s = st.structure
    fixed = np.zeros_like(s.fixed)
    fixed[st.node_col == 0] = True
    fixed[st.node_col == cols - 1] = True
    s = s.replace(fixed=fixed)
    K = tf.Assembler(s).tangent_stiffness(s.nodes, reduced=True)
    out: list[list[object]] = []
    for method in ("superlu", "cholmod", "pardiso"):
        if method in AVAILABLE and not AVAILABLE[method]():
            out.append([method, K.shape[0], "not installed", "–", "–"])
            continue
        t0 = time.perf_counter()
        try:
            F = tf.factorize(K, method=method)  # type: ignore[arg-type]
            wall = time.perf_counter() - t0
            b = np.ones(K.shape[0])
            res = float(np.linalg.norm(K @ F.solve(b) - b) / np.linalg.norm(b))
            out.append([method + " (analysed afresh)", K.shape[0], wall, res, F.inertia.negative])
        except tf.SolverError as exc:
            out.append([method, K.shape[0], f"failed: {exc}", "–", "–"])
    return out + (_cholmod_numeric(K) if tf.have_cholmod() else []) + (_pardiso_numeric(K) if have_pardiso() else [])


def _pardiso_numeric(K: Any) -> list[list[object]]:
    """PARDISO's numeric Cholesky after one analysis, on 1 and 2 threads (best of three, the pattern's gather
    included): what tensfem.linalg does inside a path."""
    rows: list[list[object]] = []
    for n_threads in (1, 2):
        with _pardiso_threads(n_threads):
            cache = SymbolicCache()
            F = tf.factorize(K, "pardiso", cache=cache)
            walls = []
            for _ in range(3):
                del F
                t0 = time.perf_counter()
                F = tf.factorize(K, "pardiso", cache=cache)
                walls.append(time.perf_counter() - t0)
            b = np.ones(K.shape[0])
            res = float(np.linalg.norm(K @ F.solve(b) - b) / np.linalg.norm(b))
            rows.append([f"pardiso Cholesky (L Lᵀ), nested dissection, numeric only, {n_threads} thread"
                         + ("s" if n_threads > 1 else ""), K.shape[0], min(walls), res, F.inertia.negative])
            del F
    return rows


def _cholmod_numeric(K: Any) -> list[list[object]]:
    """CHOLMOD's numeric factorization after one analysis, per ordering and mode (best of three)."""
    import scipy.sparse as sp
    from sksparse.cholmod import CholmodNotPositiveDefiniteError, analyze

    A = sp.csc_matrix(K)
    A.sort_indices()
    rows: list[list[object]] = []
    for mode in ("simplicial", "supernodal"):
        for order in ("amd", "nesdis"):
            an = analyze(A, mode=mode, ordering_method=order)
            walls = []
            try:
                for _ in range(3):
                    t0 = time.perf_counter()
                    an.cholesky(A)
                    walls.append(time.perf_counter() - t0)
            except CholmodNotPositiveDefiniteError:
                rows.append([f"cholmod {mode}, {order}, numeric only", A.shape[0], "not positive definite", "–",
                             "–"])
                continue
            rows.append([f"cholmod {mode} ({'LDLᵀ' if mode == 'simplicial' else 'L Lᵀ'}), {order}, numeric only",
                         A.shape[0], min(walls), "–", "–"])
    return rows


def throughput(cases: list[tuple[str, Any]], min_time: float) -> tuple[list[list[Any]], list[dict[str, Any]]]:
    """Member-updates per second of each case on every path (numpy, fused numba, threads, RK45)."""
    rows: list[list[Any]] = []
    plot_rows: list[dict[str, Any]] = []
    with progress.task("benchmarks: throughput", len(cases), "cases") as bar:
        for kind, size in cases:
            model: TrussModel
            if kind == "chain":
                model, x, v = chain(size)  # type: ignore[arg-type]
            elif kind == "strip":
                model, x, v = strip(*size)  # type: ignore[misc]
            else:
                model, x, v = law_chain(size)  # type: ignore[arg-type]
            label = f"{kind} {'×'.join(map(str, size)) if isinstance(size, tuple) else size}"
            r_np, _ = rate(model, x, v, "numpy", min_time)
            r_nb, steps = rate(model, x, v, "numba", min_time) if fused_available() else (float("nan"), 0)
            par = (thread_ratio(model, x, v, steps, 3 if min_time < 1 else 5) if fused_available()
                   and isinstance(model, TrussModel) else (float("nan"),) * 3)
            r_rk = rk45_rate(model, x, v) if model.structure.n_members <= 20_000 else float("nan")
            m = model.structure.n_members
            auto = make_stepper(model, get_integrator("verlet"), "auto").name if fused_available() else "numpy"
            rows.append([label, m, r_np, r_nb, r_nb / r_np, par[0], f"{par[1]:.3g}–{par[2]:.3g}", auto, r_rk,
                         r_rk / r_np, memory_per_member(model)])
            for name, r in (("numpy", r_np), ("numba (fused)", r_nb), ("numba, threads", par[0] * r_nb),
                            ("scipy RK45", r_rk)):
                if np.isfinite(r):
                    plot_rows.append({"members": m, "rate": r, "path": f"{kind}: {name}"})
            bar.advance(1, label)
    return rows, plot_rows


def _thread_summary(rows: list[list[Any]]) -> str:
    """The best threads / serial ratio (median of the pairs) of each family of cases with at least 1e5 members
    (from the table)."""
    best: dict[str, float] = {}
    for r in rows:
        if isinstance(r[5], float) and math.isfinite(r[5]) and r[1] >= 100_000:
            family = str(r[0]).rsplit(" ", 1)[0]
            best[family] = max(best.get(family, 0.0), r[5])
    if not best:
        return ""
    return ("From 1e5 members on, the best threads / serial ratio (median of the pairs) is " + ", ".join(
        f"{v:.3g} for the {k}" for k, v in best.items()) + f" ({os.cpu_count()} cores). The table below "
            "measures what two threads give this machine's arithmetic and its memory system: the member kernel "
            "needs both, and from 1e5 members on its arrays outgrow a core's L2.")


def sections(quick: bool) -> list[str]:
    """The sections of issue 14: the loop against this machine's limit, the beams' step, whole-process times."""
    md = ["\n## The explicit loop against this machine's limit\n",
          loop.__doc__.split("\n\n", 1)[1].strip() + "\n",
          md_table(["path", "member updates / s (median)", "/ fused reference (median within a round)", "includes"],
                   loop.loop_rates(0.01 if quick else 0.03, 3 if quick else 7), ".3g")]
    md += ["\n## 3D beams: what sets the step, and what it costs and buys\n",
           beams.__doc__.split("\n\n", 1)[1].strip() + "\n",
           md_table(["junction mass [mg]", "critical step [s]", f"energy error at {beams.BEFORE} × critical",
                     f"energy error at {beams.scene_safety('beam2x2x30_single'):g} × critical (the scenes)"],
                    beams.junction_rows(0.02 if quick else 0.06), ".3g")]
    safeties = (beams.scene_safety("beam2x2x30_single"),) if quick else beams.SAFETIES
    for name in beams.STATS:
        rows = beams.scene_rows(name, safeties, 0.05 if quick else None)
        md += [f"\n{name}" + (" (t_end 0.05 s)" if quick else "") + ":\n",
               md_table(beams.scene_header(name), rows, ".4g"), "\n" + beams.verdict(name, rows) + "\n"]
    md += pictures.section(quick)
    md += vibrations.section(quick)
    md += devices.section(quick)
    md += members.section(quick)
    md += small_statics.section(quick)
    md += ["\n## Whole-process times\n", process.__doc__.split("\n\n", 1)[1].strip() + "\n",
           md_table(["command", "wall [s] (median)", "/ interpreter start"], process.process_rows(5), ".3g")]
    return md


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller cases; written to out/benchmarks_quick")
    ap.add_argument("--out", type=Path, default=None, help="folder of the report (default: benchmarks/, or "
                                                           "out/benchmarks_quick with --quick)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars or lines")
    a = ap.parse_args()
    progress.configure("off" if a.quiet else "auto", quiet=a.quiet)
    out: Path = a.out or (ROOT / "out" / "benchmarks_quick" if a.quick else HERE)
    min_time = 0.2 if a.quick else 1.0
    sizes = (100, 1000, 10_000) if a.quick else (100, 1000, 10_000, 100_000, 1_000_000)
    cases: list[tuple[str, Any]] = [("chain", n) for n in sizes]
    cases += [("strip", rc) for rc in (((1, 10), (3, 50)) if a.quick else
                                       ((1, 10), (3, 50), (5, 80), (10, 200), (20, 500), (60, 1700)))]
    cases += [("prism-law chain", n) for n in ((700,) if a.quick else (700, 10_000))]
    rows, plot_rows = throughput(cases, min_time)
    fac = factorization(30, 60) if a.quick else factorization(60, 220)
    push_mm, step_mm = (10, 2) if a.quick else (50, 5)
    push_rows, push = static_push(*((5, 40) if a.quick else (40, 320)), push=push_mm / 1e3, step=step_mm / 1e3)
    if push["curves"]:
        plots.plot_xy([(1e3 * lam, force, "o-" if m == "superlu" else "x--", m)
                       for m, (lam, force) in push["curves"].items()], out / "static_push.png",
                      "push of the right base [mm]", "compressive reaction [N]",
                      f"strip path-following, {push['dofs']} DOFs: the same path with every solver")
    out_rows = output_share(0.01 if a.quick else 0.05)
    extra = sections(a.quick)
    plots.plot_work_precision(plot_rows, out / "throughput.png", "members", "rate", "path", "members",
                              "member-updates per second", "explicit throughput (velocity Verlet)")
    md = ["# Benchmarks\n", "Generated by `python benchmarks/run.py" + (" --quick" if a.quick else "") + "`; "
          "every number below comes from that run on this machine. Ratios are against the numpy path measured "
          "in the same process (machines here are noisy; never gate CI on the absolute numbers). Member-updates "
          "per second = members × force evaluations / wall time of the integration loop (velocity Verlet, "
          "0.5 × critical step, energy audit every 100 steps).\n",
          md_table(["case", "members", "numpy [upd/s]", "numba [upd/s]", "numba / numpy",
                    f"threads ({os.cpu_count()} cores) / numba, median of the pairs", "range of the pairs",
                    "backend auto runs", "RK45 [upd/s]", "RK45 / numpy", "bytes / member"],
                   rows, ".3g"),
          "\nThe threaded kernel (`backend=\"numba-parallel\"`) pays where the ratio in its column exceeds 1; "
          "`backend=\"auto\"` runs it from `AUTO_THREADS_MIN_MEMBERS` members on (tensfem/dynamics/steppers.py). "
          "Each thread owns a contiguous range of nodes and adds the forces of the members touching them, in "
          "index order (the same bits as the serial kernel). The ratio is measured in pairs of runs of the same "
          "steps, serial then threaded back to back (five pairs; three with --quick): the median of the pairs and "
          "their range. " + _thread_summary(rows) + "\n",
          "\n![throughput](throughput.png)\n",
          "\n### What two threads can give here\n",
          threads.__doc__.split("\n\n", 1)[1].strip() + "\n",
          md_table(["kernel", "working set [MB]", "one thread [/s]", "two threads / one (median of the pairs)"],
                   threads.scaling_rows(3 if a.quick else 5, a.quick), ".3g"),
          "\n## Sparse factorization of a lattice tangent (left and right bases fixed, prestressed)\n",
          md_table(["method", "DOFs", "factorize [s]", "relative residual", "negative pivots"], fac, ".3g"),
          "\n## Static path-following on a 2D lattice\n",
          "The strip of docs/physics.md §5 (prestrain 1e-5) with the W corners of its first column held and the E "
          f"corners of its last column pushed together along −x, {push_mm} mm in steps of {step_mm} mm (load control "
          "of the prescribed group; Newton to the default tolerance, with a round-off floor ε k̃ (L + |U|) √n). Same "
          "path with each solver; "
          + (f"the reaction curves agree with SuperLU's to {push['agreement']:.2g} relative (the soft modes of a "
             "lattice held by a 1e-5 prestrain amplify the residual's round-off)."
             if push["agreement"] is not None else "only one solver was available.")
          + " The speed-ups are against CHOLMOD's simplicial LDLᵀ analysed afresh (AMD) at every factorization, "
            "run just before (the statics before issue 14). The cached CHOLMOD path analyses the tangent's pattern "
            "once per path (nested dissection); PARDISO's Cholesky (MKL, `tensfem[pardiso]`, what `solver=\"auto\"` "
            "picks at this size when installed) analyses it once per handle and keeps a handle per live "
            "factorization, and hands the tangent to CHOLMOD's LDLᵀ where it is not positive definite. The "
            "factorization table above times each method, ordering and mode on its own.\n",
          md_table(["solver", "DOFs", "members", "wall [s]", "speed-up vs the uncached CHOLMOD", "steps",
                    "Newton iterations", "factorizations", "wall / factorization [s]", f"reached {push_mm} mm",
                    "reactions vs the uncached CHOLMOD (max, relative)"],
                   push_rows, ".3g"),
          "\n![static push](static_push.png)\n",
          "\n## Output cost\n",
          "The 3×50 strip scene (PEFRL, t_end shortened) with and without VTU frames (every field); `output_s` is "
          "the time inside the loop spent recording and writing, `output_share` = output_s / loop wall time.\n",
          md_table(["output", "steps", "VTU frames", "loop wall [s]", "output [s]", "output share", "MB written"],
                   out_rows, ".3g"), *extra, "\n", footer()]
    write_text(out / "README.md", "\n".join(md))
    print("wrote", out / "README.md")


if __name__ == "__main__":
    main()
