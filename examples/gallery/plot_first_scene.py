"""
A first scene of your own: one X-module struck at a corner
==========================================================

The README's first scene, run from Python: a square X-module (two bars, four cables) written inline,
prestressed by its feasible self-stress, struck at a corner. The energy audit shows kinetic energy turning into
elastic energy and back, with the total conserved. ``tf.run_scene(scene, out=None)`` writes no file: the
trajectory it returns holds the energy history and the recorded frames, and its structure the named node sets.
"""

import tomllib

import matplotlib.pyplot as plt

import tensfem as tf
from tensfem.scene import parse_scene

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

result = tf.run_scene(parse_scene(tomllib.loads(SCENE), "my_module.toml"), out=None)
traj, structure, summary = result.trajectory, result.structure, result.summary

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
for col, label in ((0, "kinetic"), (1, "elastic"), (2, "total")):  # energy columns: kinetic, potential, total
    a1.plot(1e3 * traj.t_energy, 1e6 * traj.energy[:, col], label=label)
a1.set_xlabel("t [ms]")
a1.set_ylabel("energy [µJ]")
a1.set_title("my_module: energy audit")
a1.legend()
for name in ("struck", "opposite"):  # the mean x displacement of each named node set (histories.csv, in a run)
    nodes = structure.node_set(name)
    ux = traj.x[:, nodes, 0].mean(axis=1) - structure.nodes[nodes, 0].mean()
    a2.plot(1e3 * traj.t, 1e6 * ux, label=f"{name} node")
a2.set_xlabel("t [ms]")
a2.set_ylabel("x displacement [µm]")
a2.set_title("my_module: motion of the named node sets")
a2.legend()
fig.tight_layout()
print(summary["message"], f"; relative energy drift {summary['energy_drift']:.1e}")
