"""``tensfem export``: a scene's structure as an OpenSees (openseespy) script or a MuJoCo MJCF model
(docs/interop.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..formats.mujoco import write_mjcf
from ..formats.opensees import write_opensees
from ..loading import gravity_force
from ..scene.compose import compose, scene_loads
from ..scene.model import Scene

__all__ = ["TARGETS", "export_scene"]

TARGETS = ("opensees", "mujoco")


def export_scene(scene: Scene, to: str, out: Path) -> str:
    """Write the scene's composed structure (its laws, supports, clusters) to ``out`` in the format ``to``;
    returns what was written."""
    c = compose(scene)
    s = c.structure
    g = scene.sections.get("gravity") or {}
    gravity = np.asarray(g["g"], dtype=np.float64) if "g" in g else None
    if to == "opensees":
        load = scene_loads(c)
        if gravity is not None:  # the weights join the scene's loads in pattern 1
            load = load + np.where(s.fixed, 0.0, gravity_force(s, gravity))
        write_opensees(s, out, load, title=scene.name)
        return (f"export {scene.name}: an openseespy script of {s.n_nodes} nodes and {s.n_members} corotTruss "
                f"members, {int(np.any(load != 0, axis=1).sum())} loaded nodes in pattern 1 (no analysis)")
    write_mjcf(s, out, gravity=gravity, title=scene.name)
    n_cl = len(s.clusters)
    return (f"export {scene.name}: an MJCF model of {s.n_nodes} nodes and {s.n_members} members as tendons"
            + (f" ({n_cl} cluster{'s' if n_cl != 1 else ''}, one tendon each)" if n_cl else "")
            + ("; gravity on" if gravity is not None else "; gravity off")
            + "; loads are not part of MJCF (apply them as xfrc_applied)")
