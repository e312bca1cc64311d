"""Export to OpenSees: a Python script for openseespy that builds a structure's model (docs/interop.md).

The script defines the nodes (tags: tensfem's node indices + 1) with their masses and supports, one
``corotTruss`` element per member (tags: member indices + 1) of unit area, and one load pattern (tag 1, a linear
time series) holding the given loads at λ = 1. It runs no analysis: a user adds theirs.

Each member's material reproduces tensfem's force law t = EA (l − l̄)/l̄ exactly. OpenSees measures the strain from
the initial length L, ε = (l − L)/L, so the material is ``Elastic`` with modulus EA L/l̄, wrapped in an
``InitStrainMaterial`` with the initial strain 1 − l̄/L (the prestrain): EA (L/l̄)(ε + 1 − l̄/L) = EA (l/l̄ − 1).
A cable's ``Elastic`` material has no stiffness in compression (its ``Eneg`` is zero): it carries tension only.
Only the linear and cable laws export; clustered cables do not (OpenSees has no cable sliding through nodes).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ValidationError
from ..laws import Cable, LinearElastic
from ..structure import Structure
from .files import write_text

__all__ = ["opensees_script", "write_opensees"]


def _check(s: Structure) -> None:
    if s.dim == 1:
        raise ValidationError("export", "OpenSees' corotTruss needs 2 or 3 dimensions; this structure is 1D")
    if s.clusters:
        raise ValidationError("export", "clustered cables do not export to OpenSees (no cable sliding through "
                                        "nodes there)")
    for law, _ in s.law_set.groups:
        if type(law) not in (LinearElastic, Cable):
            raise ValidationError("export", f"law {law.type_name!r} does not export to OpenSees (the linear and "
                                            "cable laws do)")


def _materials(s: Structure) -> list[str]:
    L = s.lengths()
    tension_only = np.array([isinstance(s.laws[i], Cable) for i in s.law])
    lines = []
    for m in range(s.n_members):
        E = float(s.axial_stiffness[m] * L[m] / s.rest_length[m])
        eps0 = float(1.0 - s.rest_length[m] / L[m])
        neg = ", 0.0, 0.0" if tension_only[m] else ""  # Elastic E eta Eneg: no stiffness in compression
        lines.append(f"ops.uniaxialMaterial('Elastic', {s.n_members + m + 1}, {E!r}{neg})")
        lines.append(f"ops.uniaxialMaterial('InitStrainMaterial', {m + 1}, {s.n_members + m + 1}, {eps0!r})")
    return lines


def opensees_script(structure: Structure, load: ArrayLike | None = None, title: str = "") -> str:
    """The openseespy script of ``structure`` with ``load`` [N] (n_nodes × dim) in pattern 1 at λ = 1."""
    s = structure
    _check(s)
    f = np.zeros(s.nodes.shape) if load is None else np.asarray(load, dtype=np.float64)
    if f.shape != s.nodes.shape or not np.all(np.isfinite(f)):
        raise ValidationError("export load", f"expected finite forces of shape {s.nodes.shape}")
    d = s.dim
    head = [f'"""OpenSees model{": " + title if title else ""}, exported by tensfem (docs/interop.md).',
            "", "Node tags are tensfem's node indices + 1, element tags its member indices + 1; pattern 1 holds the",
            'loads at λ = 1. No analysis is defined: add yours after these lines."""', "",
            "import openseespy.opensees as ops", "", "ops.wipe()", f"ops.model('basic', '-ndm', {d}, '-ndf', {d})"]
    elements = [f"ops.element('corotTruss', {m + 1}, {a + 1}, {b + 1}, 1.0, {m + 1})"
                for m, (a, b) in enumerate(s.members)]
    loads = [f"ops.load({i + 1}, {_numbers(row)})" for i, row in enumerate(f) if row.any()]
    body: Sequence[str] = [*head, "", "# nodes, masses, supports", *_nodes(s), "",
                           "# materials: EA L/l̄ with the initial strain 1 − l̄/L; cables carry no compression",
                           *_materials(s), "", "# members", *elements, "",
                           "# the loads at λ = 1", "ops.timeSeries('Linear', 1)", "ops.pattern('Plain', 1, 1)", *loads]
    return "\n".join(body) + "\n"


def _numbers(v: ArrayLike) -> str:
    return ", ".join(repr(float(c)) for c in np.ravel(v))


def _nodes(s: Structure) -> list[str]:
    """The node, mass and fix commands."""
    nodes = [f"ops.node({i + 1}, {_numbers(x)})" for i, x in enumerate(s.nodes)]
    mass = [f"ops.mass({i + 1}, {_numbers([m] * s.dim)})" for i, m in enumerate(s.node_mass) if m > 0]
    fix = [f"ops.fix({i + 1}, {', '.join(str(int(b)) for b in row)})" for i, row in enumerate(s.fixed) if row.any()]
    return [*nodes, *mass, *fix]


def write_opensees(structure: Structure, path: str | os.PathLike[str], load: ArrayLike | None = None,
                   title: str = "") -> Path:
    """Write :func:`opensees_script` to ``path`` (atomically)."""
    return write_text(path, opensees_script(structure, load, title))
