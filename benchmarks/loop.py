"""How close the explicit loop runs to this machine's limit (issue 14, item 1); a section of benchmarks/run.py.

Six rates on the 2D bar/cable network of the 5×80 strip scene (scenes/strip5x80_double.toml), all in member force
evaluations per second, measured one after the other in this process:

* **arithmetic bound**: the member arithmetic (length, law, force vector) over contiguous, pre-gathered
  differences, with no gather and no scatter: what the floating-point units allow;
* **memory bound**: the gather of both end nodes and the scatter of the force to them, with no square root and no
  division: what the loads and stores allow;
* **fused reference**: a hand-fused velocity-Verlet loop (one pass over the members into one force array; no
  energy audit, no output, no law dispatch; a slack cable's zero force as k s times the 0/1 of "taut", without a
  branch), the best a plain numba loop does on this network; and the same loop with the slack test as a branch,
  which the passing wave makes unpredictable (what tensfem's kernel did before this row existed);
* **tensfem**: ``simulate`` as the scene calls it (PEFRL at the scene's step, energy audit every 100 steps), and the
  scene itself through ``run_scene`` (its audit, observers and VTU frames; output time excluded).

Each member update reads two node indices and a law code (24 B), its stiffness and rest length (16 B), both end
positions (32 B) and updates both ends' forces (64 B read and written): about 136 B, all from the caches (the
network's arrays fit in L2), and takes about 17 floating-point operations, one square root and two divisions among
them. The fused reference is slower than either bound alone (the divisions and the scattered loads and stores
overlap only in part): it is the practical limit of a serial loop on this machine.
"""

from __future__ import annotations

import shutil
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import numba
import numpy as np

from tensfem.dynamics import INTEGRATORS, critical_time_step, simulate
from tensfem.laws import CABLE
from tensfem.runs.runner import run_scene
from tensfem.scene.compose import compose, dynamic_setup
from tensfem.scene.model import parse_scene

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "tensfem" / "scenes" / "strip5x80_double.toml"


@numba.njit(cache=True)
def fused_verlet(x, v, f, members, k, rest, cable, inv_m, free, n_steps, h, branch):  # pragma: no cover - jitted
    """Velocity Verlet, written by hand for a 2D network of bars and unilateral cables. ``branch``: the slack test
    as a branch (``0 if slack else k s``) instead of a product with its 0/1 (the tensfem kernel's form)."""
    nn = x.shape[0]
    for _ in range(n_steps):
        for i in range(nn):
            for d in range(2):
                v[i, d] += 0.5 * h * inv_m[i, d] * f[i, d]
                x[i, d] += h * v[i, d]
        f[:] = 0.0
        for m in range(members.shape[0]):
            a = members[m, 0]
            b = members[m, 1]
            d0 = x[b, 0] - x[a, 0]
            d1 = x[b, 1] - x[a, 1]
            ln = np.sqrt(d0 * d0 + d1 * d1)
            s = ln - rest[m]
            if branch:
                t = 0.0 if (cable[m] and s < 0.0) else k[m] * s
            else:
                t = (k[m] * s) * ((not cable[m]) | (s >= 0.0))
            q = t / ln
            f[a, 0] += q * d0
            f[a, 1] += q * d1
            f[b, 0] -= q * d0
            f[b, 1] -= q * d1
        for i in range(nn):
            for d in range(2):
                if free[i, d]:
                    v[i, d] += 0.5 * h * inv_m[i, d] * f[i, d]


@numba.njit(cache=True)
def arithmetic_only(d0, d1, k, rest, cable, w0, w1, n_passes):  # pragma: no cover - jitted
    """The member arithmetic of the kernel on contiguous arrays: no gather, no scatter."""
    for _ in range(n_passes):
        for m in range(d0.shape[0]):
            ln = np.sqrt(d0[m] * d0[m] + d1[m] * d1[m])
            s = ln - rest[m]
            t = (k[m] * s) * ((not cable[m]) | (s >= 0.0))
            w0[m] = t * (d0[m] / ln)
            w1[m] = t * (d1[m] / ln)
        d0[0] += 1e-300 * w0[-1]  # a dependence between passes, so that none is optimised away


@numba.njit(cache=True)
def memory_only(x, f, members, k, rest, n_passes):  # pragma: no cover - jitted
    """The gather of both ends and the scatter to them, with a multiply-add in place of the member law."""
    for _ in range(n_passes):
        f[:] = 0.0
        for m in range(members.shape[0]):
            a = members[m, 0]
            b = members[m, 1]
            w0 = k[m] * (x[b, 0] - x[a, 0]) - rest[m]
            w1 = k[m] * (x[b, 1] - x[a, 1]) - rest[m]
            f[a, 0] += w0
            f[a, 1] += w1
            f[b, 0] -= w0
            f[b, 1] -= w1
        x[0, 0] += 1e-300 * f[-1, 0]


def _timed(fn: Any, updates: int) -> Any:
    """A callable giving the member updates per second of one call of ``fn``."""
    def run() -> float:
        t0 = time.perf_counter()
        fn()
        return updates / (time.perf_counter() - t0)
    return run


def _interleaved(paths: dict[str, Any], rounds: int) -> dict[str, np.ndarray]:
    """Each path's rate over ``rounds`` rounds, the paths run in turn within a round (this machine's speed
    drifts by ±30 % over seconds; a ratio taken within a round cancels most of that)."""
    for fn in paths.values():  # compile and warm up
        fn()
    rates: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(rounds):
        for name, fn in paths.items():
            rates[name].append(fn())
    return {name: np.array(r) for name, r in rates.items()}


def _scene(t_end: float) -> Any:
    """The scene with ``t_end`` shortened and no plots."""
    d = tomllib.loads(SCENE.read_text())
    d["integrator"]["t_end"] = t_end
    d["output"].update(snapshots=[], plots=False)
    return parse_scene(d, f"{SCENE.stem} (benchmark)")


def loop_rates(t_end: float, rounds: int) -> list[list[Any]]:
    """Rows: (path, median member updates per second, median ratio to the fused reference within a round, what
    it includes)."""
    scene = _scene(t_end)
    setup = dynamic_setup(compose(scene))
    model, x0, v0, integ = setup.model, setup.x0, setup.v0, setup.integrator
    s = model.structure
    members = np.ascontiguousarray(s.members)
    k, rest = np.ascontiguousarray(s.stiffness), np.ascontiguousarray(s.rest_length)
    cable = s.law_set.kernel_arrays()[0] == CABLE
    m = s.n_members
    d = x0[members[:, 1]] - x0[members[:, 0]]
    d0, d1 = np.ascontiguousarray(d[:, 0]), np.ascontiguousarray(d[:, 1])
    w0, w1 = np.zeros(m), np.zeros(m)
    xm, fm = x0.copy(), np.zeros_like(x0)
    # the same span of the same motion as the scene, in the scene's step (0.3 × velocity Verlet's critical one)
    h = integ["safety"] * critical_time_step(model, x0, INTEGRATORS[integ["method"]]).critical
    n_ref = int(t_end / h)
    inv_m, free = model.inv_mass, ~s.fixed
    passes = 4 * n_ref

    def sim() -> float:
        tr = simulate(model, x0, v0, t_end, integrator=integ["method"], safety=integ["safety"], backend="numba")
        return m * tr.n_force / tr.wall_s

    tmp = tempfile.mkdtemp(prefix="tensfem-bench-")

    def scene_loop() -> float:
        summ = run_scene(scene, tmp).summary
        return m * summ["n_force_evaluations"] / (summ["wall_s"] - summ["output_s"])

    paths = {
        "arithmetic": _timed(lambda: arithmetic_only(d0, d1, k, rest, cable, w0, w1, passes), m * passes),
        "memory": _timed(lambda: memory_only(xm, fm, members, k, rest, passes), m * passes),
        "reference": _timed(lambda: fused_verlet(x0.copy(), v0.copy(), np.zeros_like(x0), members, k, rest, cable,
                                                 inv_m, free, n_ref, h, False), m * n_ref),
        "branch": _timed(lambda: fused_verlet(x0.copy(), v0.copy(), np.zeros_like(x0), members, k, rest, cable,
                                              inv_m, free, n_ref, h, True), m * n_ref),
        "simulate": sim,
        "scene": scene_loop,
    }
    try:
        r = _interleaved(paths, rounds)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ratio = {name: float(np.median(v / r["reference"])) for name, v in r.items()}
    med = {name: float(np.median(v)) for name, v in r.items()}
    return [["arithmetic bound (no gather, no scatter)", med["arithmetic"], ratio["arithmetic"],
             "sqrt, 2 divisions, the law"],
            ["memory bound (gather and scatter only)", med["memory"], ratio["memory"],
             "the loads and stores, from the caches"],
            ["fused reference (velocity Verlet by hand)", med["reference"], 1.0,
             "no law dispatch, no audit, no output"],
            ["the reference with a branch for the slack test", med["branch"], ratio["branch"],
             "the slack test as a branch: what its misprediction costs"],
            [f"simulate ({integ['method']}, {integ['safety']} × critical step)", med["simulate"], ratio["simulate"],
             "energy audit every 100 steps"],
            [f"the scene {SCENE.stem} (t_end {t_end} s)", med["scene"], ratio["scene"],
             "audit, guards, VTU frames as the scene asks; output time excluded"]]
