"""
A first scene of your own: one X-module struck at a corner
==========================================================

The README's first scene, run from Python: a square X-module (two bars, four cables) written inline,
prestressed by its feasible self-stress, struck at a corner. The energy audit shows kinetic energy turning into
elastic energy and back, with the total conserved.
"""

import tempfile
import tomllib

import matplotlib.pyplot as plt

from tensfem.formats.files import read_csv
from tensfem.runs.runner import run_scene
from tensfem.scene.model import parse_scene

SCENE = """
# my_module.toml: one square X-module (two bars, four cables), written inline, struck at a corner
[scene]
name = "my_module"
[structure]
nodes = [[0.0, 0.0], [0.02, 0.0], [0.02, 0.02], [0.0, 0.02]]   # m
members = [[0, 2], [1, 3], [0, 1], [1, 2], [2, 3], [3, 0]]
kind = ["bar", "bar", "cable", "cable", "cable", "cable"]
axial_stiffness = [3.0e5, 3.0e5, 25.0, 25.0, 25.0, 25.0]   # N
node_mass = 0.0008                                        # kg
node_sets = { struck = [0], opposite = [2] }
prestress = { cable_prestrain = 1e-3 }                   # the feasible self-stress, cables at 0.1 %
[analysis]
type = "dynamic"
[impact]
nodes = "struck"
v0 = 1.0              # m/s along +x
[integrator]
t_end = 0.02          # s
[output]
histories = ["struck", "opposite"]
vtu = true
vtu_every = 1000
"""

with tempfile.TemporaryDirectory() as out:
    summary = run_scene(parse_scene(tomllib.loads(SCENE), "my_module.toml"), out, plots_enabled=False).summary
    e = read_csv(f"{out}/energy.csv")
    h = read_csv(f"{out}/histories.csv")

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
for col, label in (("kinetic_J", "kinetic"), ("potential_J", "elastic"), ("total_J", "total")):
    a1.plot(1e3 * e["t_s"], 1e6 * e[col], label=label)
a1.set_xlabel("t [ms]")
a1.set_ylabel("energy [µJ]")
a1.set_title("my_module: energy audit")
a1.legend()
for name in ("struck", "opposite"):
    a2.plot(1e3 * h["t_s"], 1e6 * h[f"{name}_ux_m"], label=f"{name} node")
a2.set_xlabel("t [ms]")
a2.set_ylabel("x displacement [µm]")
a2.set_title("my_module: motion of the named node sets")
a2.legend()
fig.tight_layout()
print(summary["message"], f"; relative energy drift {summary['energy_drift']:.1e}")
