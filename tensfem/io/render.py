"""Off-screen 3D pictures with pyvista (imported lazily; no display needed)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .files import atomic_path

__all__ = ["render_members"]


def render_members(x: NDArray[np.float64], members: NDArray[np.int64], path: str | os.PathLike[str],
                   scalars: NDArray[np.float64] | None = None, scalar_name: str = "energy fraction",
                   window_size: tuple[int, int] = (1200, 500), log_scale: bool = False) -> Path:
    """PNG of the members as lines (tubes are costly) coloured by a per-member scalar."""
    import pyvista as pv

    pv.OFF_SCREEN = True
    pts = np.column_stack([x, np.zeros((x.shape[0], 3 - x.shape[1]))]) if x.shape[1] < 3 else np.asarray(x)
    lines = np.column_stack([np.full(members.shape[0], 2), members]).ravel()
    mesh = pv.PolyData(pts, lines=lines)
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))  # type: ignore[call-arg]
    if scalars is not None:
        mesh.cell_data[scalar_name] = np.asarray(scalars, dtype=np.float64)
        plotter.add_mesh(mesh, scalars=scalar_name, cmap="inferno", line_width=2, log_scale=log_scale)
    else:
        plotter.add_mesh(mesh, color="black", line_width=2)
    plotter.view_isometric()  # type: ignore[call-arg]
    with atomic_path(path) as tmp:
        plotter.screenshot(str(tmp.with_suffix(".png")))
        os.replace(tmp.with_suffix(".png"), tmp)
    plotter.close()
    return Path(path)
