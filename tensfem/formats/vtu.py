"""VTU frames and a PVD index for ParaView, written with meshio.

Each frame is a meshio ``Mesh`` of line cells (one per member) with point data (displacement, velocity,
kinetic energy) and cell data (kind, axial force, strain, energy fraction, slack flag) — only the fields asked
for. Frames and the ``.pvd`` index are written atomically, and the index is rewritten after every frame, so a
killed run leaves a valid series of the frames it finished.

A series stores either the **deformed** points (the default: the motion shows as it is; the ``displacement``
array is for colouring, and ParaView's Warp By Vector must not be applied to it) or the **reference** points with
the ``displacement`` array (Warp By Vector, scale 1, gives the deformed shape). Every frame says which in its
field data: ``points_are_deformed`` = 1 or 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from .files import atomic_path, write_text

if TYPE_CHECKING:
    from meshio import Mesh

__all__ = ["PvdSeries", "read_frame", "write_frame"]


def _points3(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.column_stack([x, np.zeros((x.shape[0], 3 - x.shape[1]))]) if x.shape[1] < 3 else x


POINTS = ("deformed", "reference")


def write_frame(path: str | Path, x: NDArray[np.float64], members: NDArray[np.int64],
                point_data: Mapping[str, NDArray[np.generic]] | None = None,
                cell_data: Mapping[str, NDArray[np.generic]] | None = None,
                field_data: Mapping[str, NDArray[np.generic]] | None = None) -> Path:
    """One VTU file (XML, binary) of the members as line cells."""
    import meshio

    pd = {k: (_points3(np.asarray(v, dtype=np.float64)) if v.ndim == 2 and v.shape[1] in (1, 2) else v)
          for k, v in (point_data or {}).items()}
    cd = {k: [np.asarray(v)] for k, v in (cell_data or {}).items()}
    mesh = meshio.Mesh(_points3(x), [("line", np.asarray(members, dtype=np.int64))], point_data=pd, cell_data=cd)
    with atomic_path(path) as tmp:
        meshio.write(str(tmp), mesh, file_format="vtu")
        if field_data:
            _add_field_data(tmp, field_data)
    return Path(path)


def _add_field_data(path: Path, field_data: Mapping[str, NDArray[np.generic]]) -> None:
    """meshio's VTU writer leaves out field data (its reader reads it): add integer arrays as ASCII ``FieldData``
    at the head of the grid, where VTK and meshio look for it."""
    arrays = "".join(f'<DataArray type="Int32" Name={quoteattr(k)} NumberOfTuples="{np.size(v)}" format="ascii">'
                     f"{' '.join(str(int(a)) for a in np.ravel(v))}</DataArray>\n" for k, v in field_data.items())
    text = path.read_bytes()
    head = b"<UnstructuredGrid>\n"
    i = text.index(head) + len(head)
    path.write_bytes(text[:i] + f"<FieldData>\n{arrays}</FieldData>\n".encode() + text[i:])


def read_frame(path: str | Path) -> Mesh:
    import meshio

    return meshio.read(str(path), file_format="vtu")


class PvdSeries:
    """A ``.pvd`` collection of VTU frames in one folder; ``add`` writes a frame and rewrites the index.

    ``points``: "deformed" (frames hold the current positions) or "reference" (frames hold ``reference`` and the
    ``displacement`` array, which is then always written); see the module docstring."""

    def __init__(self, folder: str | Path, name: str = "frames", points: str = "deformed",
                 reference: NDArray[np.float64] | None = None) -> None:
        if points not in POINTS:
            raise ValueError(f"points must be one of {POINTS}, got {points!r}")
        if points == "reference" and reference is None:
            raise ValueError("points='reference' needs the reference positions")
        self.folder = Path(folder)
        self.name = name
        self.points, self.reference = points, reference
        self.entries: list[tuple[float, str]] = []

    @property
    def index(self) -> Path:
        return self.folder / f"{self.name}.pvd"

    def add(self, t: float, x: NDArray[np.float64], members: NDArray[np.int64],
            point_data: Mapping[str, NDArray[np.generic]] | None = None,
            cell_data: Mapping[str, NDArray[np.generic]] | None = None) -> Path:
        fname = f"{self.name}_{len(self.entries):05d}.vtu"
        pd = dict(point_data or {})
        if self.points == "reference":
            assert self.reference is not None
            pd["displacement"] = x - self.reference
            x = self.reference
        write_frame(self.folder / fname, x, members, pd, cell_data,
                    {"points_are_deformed": np.array([int(self.points == "deformed")], dtype=np.int32)})
        self.entries.append((float(t), fname))
        body = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(f)}/>'
                         for t, f in self.entries)
        write_text(self.index, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                   f"{body}\n  </Collection>\n</VTKFile>\n")
        return self.folder / fname
