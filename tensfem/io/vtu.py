"""VTU frames and a PVD index for ParaView, written with meshio.

Each frame is a meshio ``Mesh`` of line cells (one per member) with point data (displacement, velocity,
kinetic energy) and cell data (kind, axial force, strain, energy fraction, slack flag) — only the fields asked
for. Frames and the ``.pvd`` index are written atomically, and the index is rewritten after every frame, so a
killed run leaves a valid series of the frames it finished.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from .files import atomic_path, write_text

__all__ = ["PvdSeries", "read_frame", "write_frame"]


def _points3(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.column_stack([x, np.zeros((x.shape[0], 3 - x.shape[1]))]) if x.shape[1] < 3 else x


def write_frame(path: str | Path, x: NDArray[np.float64], members: NDArray[np.int64],
                point_data: Mapping[str, NDArray[Any]] | None = None,
                cell_data: Mapping[str, NDArray[Any]] | None = None) -> Path:
    """One VTU file (XML, binary) of the members as line cells."""
    import meshio

    pd = {k: (_points3(v) if v.ndim == 2 and v.shape[1] in (1, 2) else v) for k, v in (point_data or {}).items()}
    cd = {k: [np.asarray(v)] for k, v in (cell_data or {}).items()}
    mesh = meshio.Mesh(_points3(x), [("line", np.asarray(members, dtype=np.int64))], point_data=pd, cell_data=cd)
    with atomic_path(path) as tmp:
        meshio.write(str(tmp), mesh, file_format="vtu")
    return Path(path)


def read_frame(path: str | Path) -> Any:
    import meshio

    return meshio.read(str(path), file_format="vtu")


class PvdSeries:
    """A ``.pvd`` collection of VTU frames in one folder; ``add`` writes a frame and rewrites the index."""

    def __init__(self, folder: str | Path, name: str = "frames") -> None:
        self.folder = Path(folder)
        self.name = name
        self.entries: list[tuple[float, str]] = []

    @property
    def index(self) -> Path:
        return self.folder / f"{self.name}.pvd"

    def add(self, t: float, x: NDArray[np.float64], members: NDArray[np.int64],
            point_data: Mapping[str, NDArray[Any]] | None = None,
            cell_data: Mapping[str, NDArray[Any]] | None = None) -> Path:
        fname = f"{self.name}_{len(self.entries):05d}.vtu"
        write_frame(self.folder / fname, x, members, point_data, cell_data)
        self.entries.append((float(t), fname))
        body = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(f)}/>'
                         for t, f in self.entries)
        write_text(self.index, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                   f"{body}\n  </Collection>\n</VTKFile>\n")
        return self.folder / fname
