import os
import subprocess
import sys

BLOCKED = ["meshio", "pyvista", "vtk", "matplotlib", "numba", "sksparse", "dask", "distributed", "rich"]


def test_import_without_optional_packages():
    """`import tensfem` and a linear solve work with every optional package blocked; the scipy path is used."""
    code = f"""
import sys
for name in {BLOCKED!r}:
    sys.modules[name] = None
import numpy as np, scipy.sparse as sp
import tensfem as tf
import tensfem.statics, tensfem.builders
assert not tf.have_cholmod() and not tf.linalg.have_pardiso()
F = tf.factorize(sp.identity(1000, format="csc"))
assert F.method == "superlu", F.method
p = tf.builders.prism()
tf.Assembler(p.structure).tangent_stiffness(p.structure.nodes)
loaded = [m for m in {BLOCKED!r} if sys.modules.get(m) is not None]
assert not loaded, loaded
print("ok")
"""
    env = {**os.environ, "TENSFEM_MKL_RT": ""}  # MKL is a shared library, not a module: blocked by its variable
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_prism_command_imports_no_plotting_or_output_package(tmp_path):
    """`tensfem prism` without --plots runs with matplotlib, pyvista, meshio, numba and dask blocked: a run
    imports only what it writes."""
    code = f"""
import sys
for name in {BLOCKED!r}:
    sys.modules[name] = None
from tensfem.cli import main
sys.exit(main(["--quiet", "prism", "--out", {str(tmp_path / "p")!r}, "--eps-max", "0.2", "--windows", "0,0.05,0.1"]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "no figures" in out.stdout and (tmp_path / "p" / "fits.csv").is_file()


def test_the_flat_namespace_is_lazy():
    """`import tensfem` loads neither the solvers nor the scene language; the first use of tf.trace_path,
    tf.simulate or tf.run_scene loads what it needs (PEP 562)."""
    code = """
import sys
import tensfem as tf
eager = [m for m in ("tensfem.statics", "tensfem.dynamics", "tensfem.scene", "tensfem.runs") if m in sys.modules]
assert not eager, eager
assert callable(tf.trace_path) and "tensfem.statics" in sys.modules and "tensfem.dynamics" not in sys.modules
assert callable(tf.simulate) and "tensfem.dynamics" in sys.modules
assert callable(tf.run_scene) and "tensfem.runs.runner" in sys.modules
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
