"""Write the 24-member shallow star dome as a VTU structure file (run: python make_dome.py [OUT.vtu]).

Any mesh of line cells that meshio reads works the same way: cell data ``kind`` (0 bar, 1 cable) and
``axial_stiffness`` (or ``youngs_modulus`` and ``area``), point data ``node_mass``, and named node/member sets.
"""

import sys
from pathlib import Path

import numpy as np

import tensfem as tf
from tensfem.formats import write_structure

out = np.deg2rad(np.arange(6) * 60.0)  # the base ring, pinned in the scene
ring = out + np.pi / 6  # the upper ring, rotated by 30°
nodes = np.vstack([[[0.0, 0.0, 0.08216]],  # apex [m]
                   np.column_stack([0.25 * np.cos(ring), 0.25 * np.sin(ring), np.full(6, 0.06216)]),
                   np.column_stack([0.5 * np.cos(out), 0.5 * np.sin(out), np.zeros(6)])])
members = ([[0, 1 + i] for i in range(6)] + [[1 + i, 1 + (i + 1) % 6] for i in range(6)]
           + [[1 + i, 7 + i] for i in range(6)] + [[1 + i, 7 + (i + 1) % 6] for i in range(6)])
dome = tf.Structure(nodes, members, "bar", axial_stiffness=1e6,
                    node_sets={"apex": [0], "ring": range(1, 7), "base": range(7, 13)})
target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("dome.vtu")
write_structure(dome, target)
print(f"wrote {target}: {dome}")
