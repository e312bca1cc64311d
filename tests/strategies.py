"""Hypothesis strategies: random bar/cable structures with cables clearly taut or clearly slack."""

import numpy as np
from hypothesis import strategies as st

import tensfem as tf


@st.composite
def structures(draw, dims=(1, 2, 3), cable_state=("taut", "slack", "mixed")):
    dim = draw(st.sampled_from(dims))
    n = draw(st.integers(2, 7))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, size=(n, dim))
    if dim == 1:
        X = np.sort(X, axis=0) + np.arange(n)[:, None] * 0.3  # distinct 1D nodes
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    m = draw(st.integers(1, len(pairs)))
    idx = rng.choice(len(pairs), size=m, replace=False)
    C = np.array([pairs[k] for k in idx])
    L = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
    state = draw(st.sampled_from(cable_state))
    kinds = rng.choice(["bar", "cable"], size=m)
    # rest lengths 20-50 % away from the current length so that small perturbations never cross l = l̄
    factor = rng.uniform(1.25, 2.0, size=m)
    if state == "taut":
        taut = np.ones(m, dtype=bool)
    elif state == "slack":
        taut = np.zeros(m, dtype=bool)
    else:
        taut = rng.random(m) < 0.5
    rest = np.where(taut, L / factor, L * factor)
    EA = rng.uniform(1.0, 10.0, size=m)
    s = tf.Structure(X, C, list(kinds), axial_stiffness=EA, rest_length=rest, node_mass=rng.uniform(0.5, 1, n))
    return s, rng
