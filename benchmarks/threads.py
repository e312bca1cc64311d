"""What two threads can give on this machine (issue 14, item 5); part of benchmarks/run.py's throughput section.

Two kernels, each run with one and with two numba threads, in pairs back to back:

* **arithmetic**: a chain of square roots and divisions per thread on one number, with no memory traffic: how
  far the cores themselves scale;
* **streaming**: x += c v over arrays of a given size (three doubles moved per element): how far the memory
  system scales, with the arrays inside a core's L2, in L3, and beyond.

The threaded member kernel does some of each: its force pass gathers and scatters the member ends (memory) and
takes a square root and divisions per member (arithmetic); its kick and drift passes stream the node arrays.
Its ratio to the serial kernel lies between the two kernels' ratios at its working set: the streaming one's
where its passes wait on memory, the arithmetic one's where they wait on the divisions.

A last row runs two whole simulations of the 3D beam (serial kernel) one after the other and then at once in two
Python threads of the same process: the kernel releases the GIL, so the two runs integrate side by side (as in a
Dask worker with more than one thread). Its ratio is the time of the two runs in turn over the time at once.
"""

from __future__ import annotations

import time
from typing import Any

import numba
import numpy as np


@numba.njit(parallel=True, cache=True)
def _arithmetic(out, n):  # pragma: no cover - jitted
    for p in numba.prange(out.shape[0]):
        acc = 1.0 + p
        for _ in range(n):
            acc = np.sqrt(acc * 1.0000001 + 1.0) / 1.0000003 + 0.5
        out[p] = acc


@numba.njit(parallel=True, cache=True)
def _stream(x, v, c, reps):  # pragma: no cover - jitted
    for _ in range(reps):
        for q in numba.prange(x.shape[0]):
            x[q] += c * v[q]


def _paired(run: Any, rounds: int) -> tuple[float, float]:
    """(median rate with one thread, median ratio of two threads to one over the pairs)."""
    threads = numba.get_num_threads()
    ones, ratios = [], []
    try:
        for _ in range(rounds):
            rates = []
            for t in (1, 2):
                numba.set_num_threads(t)
                rates.append(run())
            ones.append(rates[0])
            ratios.append(rates[1] / rates[0])
    finally:
        numba.set_num_threads(threads)
    return float(np.median(ones)), float(np.median(ratios))


def _two_runs_row(rounds: int, quick: bool) -> list[Any]:
    """(label, working set [MB], one run's member updates / s, two runs in turn / two runs at once), median of
    ``rounds`` pairs."""
    from concurrent.futures import ThreadPoolExecutor

    from tensfem.builders.beam3d import beam3d
    from tensfem.dynamics import TrussModel, simulate

    s = beam3d(30, 2, 2).structure
    v = np.zeros_like(s.nodes)
    v[s.node_sets["impact"], 0] = 1.25
    model = TrussModel(s)
    t_end = 0.005 if quick else 0.02

    def one(_: object = None) -> float:
        tr = simulate(model, s.nodes, v, t_end, integrator="pefrl", safety=0.25, backend="numba")
        return float(tr.n_force * s.n_members / tr.wall_s)

    one()
    rates, ratios = [], []
    with ThreadPoolExecutor(2) as pool:
        for _ in range(rounds):
            t0 = time.perf_counter()
            rates += [one(), one()]
            t1 = time.perf_counter()
            list(pool.map(one, range(2)))
            ratios.append((t1 - t0) / (time.perf_counter() - t1))
    mb = (s.n_nodes * s.dim * 8 * 6 + s.n_members * 8 * 6) / 1e6  # node arrays and member data, roughly
    return ["two beam runs in two Python threads [upd/s]", mb, float(np.median(rates)), float(np.median(ratios))]


def scaling_rows(rounds: int = 5, quick: bool = False) -> list[list[Any]]:
    """(kernel, working set [MB], one thread's rate, two threads / one) for the arithmetic and streaming
    kernels; empty where numba has fewer than two threads."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        return []
    out = np.zeros(2)
    _arithmetic(out, 10)
    n_ops = 2_000_000 if quick else 20_000_000

    def arithmetic() -> float:
        t0 = time.perf_counter()
        _arithmetic(out, n_ops)
        return 2 * n_ops / (time.perf_counter() - t0)

    rows: list[list[Any]] = [["arithmetic (√ and ÷ per step, no memory)", 0.0, *_paired(arithmetic, rounds)]]
    for n in (150_000, 1_500_000) if quick else (150_000, 1_500_000, 10_000_000):
        x, v = np.zeros(n), np.ones(n)
        _stream(x, v, 1e-9, 1)
        reps = max(1, (20_000_000 if quick else 200_000_000) // n)

        def stream(x: np.ndarray = x, v: np.ndarray = v, reps: int = reps) -> float:
            t0 = time.perf_counter()
            _stream(x, v, 1e-9, reps)
            return 24 * x.size * reps / (time.perf_counter() - t0)

        rows.append(["streaming x += c v [B/s]", 16 * n / 1e6, *_paired(stream, rounds)])
    rows.append(_two_runs_row(rounds, quick))
    return rows
