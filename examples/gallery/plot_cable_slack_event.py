"""
A terminal event: a mass on a cable, stopped when the cable goes slack
======================================================================

A mass m released at rest at the end of a cable (stiffness k) stretched by δ moves as s(t) = δ cos ωt,
ω² = k/m, while the cable is taut; the cable goes slack at t* = π/(2ω). The scene's ``[[event]]`` of type
``"cable_slack"`` is located inside the step (docs/physics.md §10) and, being terminal, ends the run there. The
picture shows the recorded stretch against the closed form and the located event against t*.
"""

import math
import tomllib

import matplotlib.pyplot as plt
import numpy as np

import tensfem as tf
from tensfem.scene import parse_scene

K, M, LBAR, DELTA = 2e3, 0.01, 0.1, 1e-4  # N/m, kg, m, m
W = math.sqrt(K / M)
T_STAR = math.pi / 2 / W

SCENE = f"""
[scene]
name = "mass_on_a_cable"
[structure]
nodes = [[0.0], [{LBAR + DELTA!r}]]
members = [[0, 1]]
kind = "cable"
axial_stiffness = {K * LBAR!r}   # N: k = EA / l̄
rest_length = {LBAR!r}
node_mass = [0.0, {M!r}]
node_sets = {{ wall = [0], mass = [1] }}
[[support]]
nodes = "wall"
[analysis]
type = "dynamic"
[impact]
nodes = "mass"
v0 = 0.0
[integrator]
t_end = {3 * T_STAR!r}
dt = {T_STAR / 25!r}
[[event]]
type = "cable_slack"
member = 0
terminal = true
[output]
every = 1
fields = ["x"]
"""

result = tf.run_scene(parse_scene(tomllib.loads(SCENE), "mass_on_a_cable.toml"), out=None)
traj = result.trajectory
(event,) = traj.events
stretch = traj.x[:, 1, 0] - LBAR

fig, ax = plt.subplots(figsize=(7, 3.8))
t = np.linspace(0.0, 1.15 * T_STAR, 300)
ax.plot(1e3 * t, 1e6 * DELTA * np.cos(W * t), "k-", lw=1, label="closed form δ cos ωt")
ax.plot(1e3 * traj.t, 1e6 * stretch, "o", ms=4, label="PEFRL steps (the last: the located event)")
ax.axvline(1e3 * T_STAR, color="C3", ls=":", label="t* = π / (2ω)")
ax.axhline(0.0, color="0.6", lw=0.8)
ax.set_xlabel("t [ms]")
ax.set_ylabel("cable stretch l − l̄ [µm]")
ax.set_title("mass_on_a_cable: the run stops where the cable goes slack")
ax.legend()
fig.tight_layout()
print(f"{traj.message}; located t = {event.t:.9g} s, closed form {T_STAR:.9g} s, "
      f"relative difference {abs(event.t - T_STAR) / T_STAR:.1e}")
