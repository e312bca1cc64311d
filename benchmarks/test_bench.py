"""pytest-benchmark cases, outside the default test run (testpaths = tests). Run with:

    .venv/bin/python -m pytest benchmarks/test_bench.py --benchmark-only
"""

import numpy as np
import pytest

from tensfem.builders import prism
from tensfem.builders.strip2d import strip2d
from tensfem.dynamics import TrussModel, simulate
from tensfem.studies.cases import trace_prism


@pytest.fixture(scope="module")
def strip():
    st = strip2d(5, 80)
    v = np.zeros_like(st.structure.nodes)
    v[st.cell_nodes(0, 2), 0] = 5.0
    return TrussModel(st.structure), st.structure.nodes, v


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_strip_5x80_1000_steps(benchmark, strip, backend):
    model, x, v = strip
    simulate(model, x, v, 1e-9, dt=1e-9, integrator="verlet", backend=backend)  # compile outside the timing
    tr = benchmark(lambda: simulate(model, x, v, 1000 * 6e-6, dt=6e-6, integrator="verlet", backend=backend))
    assert tr.status == 0


def test_prism_path(benchmark):
    c = benchmark(lambda: trace_prism(prism()))
    assert c.path.status == 0
