"""
The two-string system against its exact law
===========================================

Two unilateral strings in line, their common node pushed transversally from the exact, zero-stiffness start:
the traced force follows the exact law, cubic in u for a zero prestress (docs/physics.md §3), and stiffer and
nearly linear at first with a prestress.
"""

import matplotlib.pyplot as plt

import tensfem as tf
from tensfem.studies.cases import trace_two_string

fig, ax = plt.subplots(figsize=(6.4, 4.2))
for prestrain, style in ((0.0, "o"), (0.01, "s")):
    c = trace_two_string(tf.builders.two_string(k=1000.0, l0=0.01, prestrain=prestrain), "transverse")
    ax.plot(1e3 * c.displacement, c.force, style, ms=3, label=f"tensfem, prestrain {prestrain:g}")
    ax.plot(1e3 * c.displacement, c.exact, "k-", lw=0.8)
    print(f"prestrain {prestrain:g}: largest relative error {c.max_relative_error:.1e}")
ax.set_xlabel("transverse displacement u [mm]")
ax.set_ylabel("force F [N]")
ax.set_title("two-string system: traced (markers) and exact (lines)")
ax.grid(alpha=0.3)
ax.legend()
