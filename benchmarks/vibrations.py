"""Vibrations: the lowest modes of a large lattice, and a dispersion diagram of a 3D cell.

The 20 lowest modes of a prestressed 2D strip (its first and last columns held) by shift-invert Lanczos with each
of tensfem's factorizations of K − σM as the inverse operator (`tf.modes(method=...)`), against scipy's default
`eigsh(K, 20, M, sigma=σ)` (which factorizes K − σM with SuperLU itself), in the same process and the same shift:
wall times, their ratio to scipy's, and the largest relative difference of the eigenvalues from scipy's. Then the
bands of the 3D beam's primitive cell (90 DOFs) at 50 wave vectors, with and without cutting the cell from its
lattice. Usage: python benchmarks/vibrations.py [--quick] (writes benchmarks/vibrations.md, or
out/benchmarks_quick/vibrations.md).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import tensfem as tf
from tensfem.builders.strip2d import strip2d
from tensfem.linalg import have_cholmod, have_pardiso
from tensfem.modal import LOW_SHIFT, ZERO_RTOL, mass_matrix
from tensfem.reports.markdown import md_table
from tensfem.studies import bands

N_MODES = 20


def _lattice(rows: int, cols: int) -> tf.Structure:
    st = strip2d(rows, cols)
    fixed = np.zeros_like(st.structure.fixed)
    fixed[(st.node_col == 0) | (st.node_col == cols - 1)] = True
    return st.structure.replace(fixed=fixed)


def mode_rows(rows: int, cols: int) -> list[list[Any]]:
    """One row per method: name, free DOFs, wall [s], wall / scipy's, eigenvalue difference from scipy's."""
    s = _lattice(rows, cols)
    asm = tf.Assembler(s)
    K = asm.tangent_stiffness(s.nodes, reduced=True)
    free = asm.free_dofs
    M = mass_matrix(s)[free][:, free]
    sigma = -LOW_SHIFT * ZERO_RTOL * float(np.max(K.diagonal() / M.diagonal()))  # the shift tf.modes takes
    t0 = time.perf_counter()
    w_ref = np.sort(spla.eigsh(sp.csc_matrix(K), k=N_MODES, M=sp.csc_matrix(M), sigma=sigma, which="LM",
                               v0=np.random.default_rng(0).uniform(0.5, 1.5, K.shape[0]), tol=1e-10)[0])
    ref_s = time.perf_counter() - t0
    out: list[list[Any]] = [["scipy eigsh, its own SuperLU (the reference)", K.shape[0], ref_s, 1.0, 0.0]]
    methods = ["superlu", *(["cholmod"] if have_cholmod() else []), *(["pardiso"] if have_pardiso() else [])]
    for method in methods:
        t0 = time.perf_counter()
        md = tf.modes(s, n_modes=N_MODES, method=method)  # type: ignore[arg-type]
        wall = time.perf_counter() - t0
        diff = float(np.max(np.abs(md.eigenvalues - w_ref) / np.abs(w_ref).max()))
        out.append([f"tf.modes, {md.method}", K.shape[0], wall, wall / ref_s, diff])
    return out


def dispersion_rows(n_q: int = 50) -> list[list[Any]]:
    """The beam cell's bands at ``n_q`` wave vectors: cut and bands, and bands alone (best of three)."""
    t0 = time.perf_counter()
    c = bands.beam_cell()
    cut_s = time.perf_counter() - t0
    q, labels = bands.beam_path(c, n_q)
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        d = tf.bloch.dispersion(c, q, labels=labels)
        walls.append(time.perf_counter() - t0)
    return [["3D beam primitive cell", 3 * int(c.masters.size), q.shape[0], d.frequency_hz.shape[1], cut_s,
             min(walls)]]


def section(quick: bool) -> list[str]:
    size = (20, 120) if quick else (60, 210)
    return ["\n## Vibrations: modes of a large lattice, bands of a 3D cell\n",
            __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip() + "\n",
            md_table(["method", "free DOFs", "wall [s]", "/ scipy's", "eigenvalues vs scipy's (max, relative)"],
                     mode_rows(*size), ".3g"),
            "\n" + md_table(["cell", "DOFs", "wave vectors", "bands", "cut from a 4×4×4 beam [s]",
                             "bands [s] (best of three)"], dispersion_rows(), ".3g")]


if __name__ == "__main__":
    import standalone

    standalone.main("vibrations", "Vibrations benchmark", section, "a smaller lattice")
