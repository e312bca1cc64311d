"""Export to MuJoCo: an MJCF model of a structure (docs/interop.md).

Every node is a body at its position, with one slide joint along each free axis and its lumped mass (a point
mass: its inertia is negligible), and a site at its centre; a node held along every axis is a site of the world
body. Every member is a spatial tendon between its end sites, with the stiffness EA/l̄ of tensfem's member and
the spring length l̄: a bar's spring acts both ways; a cable's has the dead band [0, l̄] (``springlength="0 l̄"``),
so that it pulls only when longer than its rest length. A clustered cable is one tendon through the sites of its
path, MuJoCo's frictionless pulley. The tendon forces are then tensfem's, exactly: t = (EA/l̄)(l − l̄). Gravity is
off unless given. Only the linear and cable laws export.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..clusters import path_nodes
from ..errors import ValidationError
from ..laws import Cable, LinearElastic
from ..structure import Structure
from .files import write_text

__all__ = ["mjcf", "write_mjcf"]

AXES = ("1 0 0", "0 1 0", "0 0 1")
#: the nodes' rotational inertia [kg·m²] (MuJoCo needs one; a node has only slide joints, so it never acts)
NODE_INERTIA = 1e-12


def _fmt(v: ArrayLike) -> str:
    return " ".join(repr(float(c)) for c in np.atleast_1d(np.asarray(v, dtype=np.float64)))


def _check(s: Structure) -> None:
    for law, _ in s.law_set.groups:
        if type(law) not in (LinearElastic, Cable):
            raise ValidationError("export", f"law {law.type_name!r} does not export to MuJoCo (the linear and "
                                            "cable laws do)")
    if np.any(s.cluster_friction > 0):
        raise ValidationError("export", "a cluster with friction at its pulleys does not export to MuJoCo (its "
                                        "tendons slide without friction); export it with friction = 0")
    free = ~s.fixed
    massless = np.flatnonzero(free.any(axis=1) & (s.node_mass <= 0))
    if massless.size:
        raise ValidationError("export", f"node {int(massless[0])} has free degrees of freedom but no mass; MuJoCo "
                                        "needs a mass on every moving body")


def _nodes(world: ET.Element, s: Structure) -> None:
    X = np.zeros((s.n_nodes, 3))
    X[:, :s.dim] = s.nodes
    size = float(np.ptp(X, axis=0).max()) or 1.0
    for i in range(s.n_nodes):
        free = [a for a in range(s.dim) if not s.fixed[i, a]]
        if not free:
            ET.SubElement(world, "site", name=f"n{i}", pos=_fmt(X[i]), size=repr(0.01 * size))
            continue
        body = ET.SubElement(world, "body", name=f"node{i}", pos=_fmt(X[i]))
        for a in free:
            ET.SubElement(body, "joint", name=f"node{i}_{'xyz'[a]}", type="slide", axis=AXES[a])
        ET.SubElement(body, "inertial", pos="0 0 0", mass=repr(float(s.node_mass[i])),
                      diaginertia=_fmt([NODE_INERTIA] * 3))
        ET.SubElement(body, "site", name=f"n{i}", size=repr(0.01 * size))


def _tendon(parent: ET.Element, name: str, sites: list[int], k: float, rest: float, cable: bool) -> None:
    t = ET.SubElement(parent, "spatial", name=name, stiffness=repr(k),
                      springlength=f"0 {rest!r}" if cable else repr(rest), width="0.0005")
    for n in sites:
        ET.SubElement(t, "site", site=f"n{n}")


def _tendons(parent: ET.Element, s: Structure) -> None:
    cable = np.array([isinstance(s.laws[i], Cable) for i in s.law])
    c = s.cluster_map
    for m in range(s.n_members):
        if c is None or not c.mask[m]:
            _tendon(parent, f"m{m}", [int(v) for v in s.members[m]], float(s.stiffness[m]),
                    float(s.rest_length[m]), bool(cable[m]))
    for k, path in enumerate(s.clusters):  # one tendon through the sites of the cluster's path
        rest = float(s.rest_length[path].sum())
        _tendon(parent, f"cluster{k}", [int(v) for v in path_nodes(path, s.members)],
                float(s.axial_stiffness[path[0]]) / rest, rest, bool(cable[path[0]]))


def mjcf(structure: Structure, gravity: ArrayLike | None = None, timestep: float | None = None,
         title: str = "tensfem") -> str:
    """The MJCF (XML) text of ``structure``; ``gravity`` [m/s²] (default none), ``timestep`` [s] (MuJoCo's
    default when None; RK4)."""
    s = structure
    _check(s)
    g = np.zeros(3)
    if gravity is not None:
        gv = np.asarray(gravity, dtype=np.float64).ravel()
        g[:gv.size] = gv
    root = ET.Element("mujoco", model=title)
    ET.SubElement(root, "compiler", angle="radian")
    opt = ET.SubElement(root, "option", gravity=_fmt(g), integrator="RK4")
    if timestep is not None:
        opt.set("timestep", repr(float(timestep)))
    _nodes(ET.SubElement(root, "worldbody"), s)
    _tendons(ET.SubElement(root, "tendon"), s)
    ET.indent(root)
    comment = (f"<!-- {title}: exported by tensfem (docs/interop.md). Bodies node<i> are tensfem's nodes, "
               "tendons m<j> its members, cluster<k> its clustered cables; stiffness EA/l̄, springlength l̄ "
               "(cables: the dead band 0 l̄). -->\n")
    return comment + ET.tostring(root, encoding="unicode") + "\n"


def write_mjcf(structure: Structure, path: str | os.PathLike[str], gravity: ArrayLike | None = None,
               timestep: float | None = None, title: str = "tensfem") -> Path:
    """Write :func:`mjcf` to ``path`` (atomically)."""
    return write_text(path, mjcf(structure, gravity, timestep, title))
