"""
The t-prism's force–strain curve and its power-law fits
=======================================================

The paper's t-prism (docs/physics.md §2) compressed by displacement control of its three top nodes up to a
strain of 0.8, and the power law F = c εⁿ fitted by least squares on each strain window.
"""

import matplotlib.pyplot as plt
import numpy as np

import tensfem as tf
from tensfem.analysis.powerlaw import fit_windows
from tensfem.studies.cases import trace_prism

curve = trace_prism(tf.builders.prism(), eps_max=0.8, step=0.005)
fits = fit_windows(curve.eps, curve.force, [0, 0.05, 0.1, 0.2, 0.3, 0.4])

fig, ax = plt.subplots(figsize=(6.4, 4.2))
ax.plot(curve.eps, curve.force, "k-", lw=1.2, label="traced F(ε)")
for f in fits:
    e = np.linspace(max(f.eps_lo, 1e-4), f.eps_hi, 50)
    ax.plot(e, f.c * e**f.n, "--", lw=2, label=f"[{f.eps_lo:g}, {f.eps_hi:g}]: c = {f.c:.3g} N, n = {f.n:.2f}")
ax.set_xlabel("strain ε")
ax.set_ylabel("force F [N]")
ax.set_title("t-prism: force against strain, with windowed power-law fits")
ax.grid(alpha=0.3)
ax.legend(fontsize=7)
print(f"peak force {curve.force.max():.4g} N at ε = {curve.eps[np.argmax(curve.force)]:.3f}")
