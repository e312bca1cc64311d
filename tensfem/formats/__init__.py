"""File formats and storage: structure files (meshio), VTU/PVD series, CSV/JSON/text written atomically, the
folder lock of a run, and stores (a folder or an fsspec URL) for sweeps. Imports nothing of the scene language."""

from .files import atomic_path, read_csv, write_csv, write_json, write_text
from .structure_file import read_structure, write_structure

__all__ = ["atomic_path", "read_csv", "read_structure", "write_csv", "write_json", "write_structure", "write_text"]
