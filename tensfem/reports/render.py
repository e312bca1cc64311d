"""Off-screen 3D pictures with pyvista (imported lazily; no display needed)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..formats.files import atomic_path

if TYPE_CHECKING:
    import pyvista as pv
    from pyvista.plotting._typing import ScalarBarArgs

__all__ = ["render_members"]


def render_members(x: NDArray[np.float64], members: NDArray[np.int64], path: str | os.PathLike[str],
                   scalars: NDArray[np.float64] | None = None, scalar_name: str = "member energy fraction [%]",
                   width: int = 1400, log_scale: bool = False, label: str = "",
                   clim: tuple[float, float] | None = None) -> Path:
    """PNG of the members as lines (tubes are costly) coloured by a per-member scalar, framed on the structure.

    The view looks at the structure from its long side, a little from above, so that its longest extent runs
    across the picture; ``label`` (e.g. the case and time) is written in the upper-left corner; the colour bar
    stands at the right, its title above its labels; ``clim`` fixes the colour range (default: the data's)."""
    import pyvista as pv

    from .plots import energy_cmap

    pv.OFF_SCREEN = True
    _quiet_vtk()
    pts = np.column_stack([x, np.zeros((x.shape[0], 3 - x.shape[1]))]) if x.shape[1] < 3 else np.asarray(x)
    lines = np.column_stack([np.full(members.shape[0], 2), members]).ravel()
    mesh = pv.PolyData(pts, lines=lines)
    plotter = pv.Plotter(off_screen=True, window_size=list(_window(pts, width)))  # type: ignore[call-arg]
    plotter.set_background("#f4f4f4")  # type: ignore[arg-type]
    if scalars is not None:
        mesh.cell_data[scalar_name] = np.asarray(scalars, dtype=np.float64)
        bar: ScalarBarArgs = {"title": scalar_name, "vertical": True, "position_x": 0.90, "position_y": 0.08,
                              "width": 0.035, "height": 0.70, "title_font_size": 16, "label_font_size": 14,
                              "n_labels": 5, "fmt": "%.3g", "color": "black"}
        plotter.add_mesh(mesh, scalars=scalar_name, cmap=energy_cmap(), line_width=2, log_scale=log_scale,
                         clim=list(clim) if clim is not None else None, scalar_bar_args=bar)
    else:
        plotter.add_mesh(mesh, color="black", line_width=2)
    _frame(plotter, pts)
    if label:
        plotter.add_text(label, position="upper_left", font_size=11, color="black")
    with atomic_path(path) as tmp:
        plotter.screenshot(str(tmp.with_suffix(".png")))
        os.replace(tmp.with_suffix(".png"), tmp)
    plotter.close()
    return Path(path)


def _quiet_vtk() -> None:
    """VTK's own log lines (e.g. "bad X server connection" while rendering off-screen) off stderr."""
    try:
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject
    except ImportError:
        return
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    vtkObject.GlobalWarningDisplayOff()


def _view(pts: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Camera axes looking across the points' longest extent (from the side, 30° above), and the half-extents
    of the points on the picture's horizontal and vertical axes."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, ext = 0.5 * (lo + hi), hi - lo
    order = np.argsort(ext)[::-1]  # longest, middle, shortest extent
    long_ax, side_ax = np.eye(3)[order[0]], np.eye(3)[order[1]]
    up = np.cross(long_ax, side_ax)
    view = -side_ax * np.cos(np.radians(30)) + up * np.sin(np.radians(30)) + 0.12 * long_ax
    view /= np.linalg.norm(view)
    right = np.cross(up, view)
    right /= np.linalg.norm(right)
    cam_up = np.cross(view, right)
    rel = pts - centre
    half = np.array([np.abs(rel @ right).max(), np.abs(rel @ cam_up).max(), float(np.linalg.norm(ext))])
    return centre, view, cam_up, half


def _window(pts: NDArray[np.float64], width: int, width_share: float = 0.84) -> tuple[int, int]:
    """A window ``width`` wide whose height fits the structure's projected aspect (360 … 900 px)."""
    _, _, _, half = _view(pts)
    h = width * width_share * half[1] / max(half[0], 1e-300) * 1.5
    return width, int(np.clip(h, 360, 900))


def _frame(plotter: pv.Plotter, pts: NDArray[np.float64], width_share: float = 0.84, margin: float = 1.06) -> None:
    """Parallel projection along :func:`_view`, scaled so that the points fill ``width_share`` of the picture's
    width or its height, whichever binds."""
    centre, view, cam_up, (half_w, half_h, size) = _view(pts)
    w, h = plotter.window_size
    dist = 4.0 * size
    plotter.camera_position = [tuple(centre + dist * view), tuple(centre), tuple(cam_up)]
    plotter.enable_parallel_projection()
    plotter.camera.parallel_scale = margin * max(half_h, half_w * h / (w * width_share))
    plotter.camera.clipping_range = (0.01 * dist, 10 * dist)
