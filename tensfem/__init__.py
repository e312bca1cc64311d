"""tensfem: nonlinear statics and impact dynamics of tensegrity structures.

``import tensfem as tf`` imports only numpy and the core (structure, laws, assembly, factorizations); the solvers,
the scene runner and their names are loaded on first use (PEP 562 ``__getattr__``), so ``tf.trace_path``,
``tf.simulate`` or ``tf.run_scene`` work without a separate import and ``import tensfem`` stays fast. meshio,
matplotlib, pyvista, numba and scikit-sparse are imported only by the modules that need them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from . import builders
from .assembly import Assembler, MemberState
from .errors import SolverError, TensfemError, ValidationError
from .linalg import Factorization, Inertia, factorize, have_cholmod, lowest_eigenvalue
from .structure import MemberKind, Structure

if TYPE_CHECKING:
    from . import bloch, dynamics, laws, modal, statics
    from .dynamics import Damping, Ground, Recorder, TrussModel
    from .dynamics.simulate import simulate
    from .formats.structure_file import read_structure, write_structure
    from .modal import FrequencyPath, Modes, mass_matrix, modes, path_modes
    from .runs.runner import run_scene
    from .scene.model import load_scene
    from .statics import ArcLength, DisplacementControl, LoadControl, StaticProblem, trace_path

__version__ = "0.1.0"

#: name → module it is loaded from on first use (a module itself when the name is a subpackage)
_LAZY: dict[str, str] = {
    "statics": "tensfem.statics", "dynamics": "tensfem.dynamics", "laws": "tensfem.laws",
    "StaticProblem": "tensfem.statics", "trace_path": "tensfem.statics", "ArcLength": "tensfem.statics",
    "LoadControl": "tensfem.statics", "DisplacementControl": "tensfem.statics",
    "simulate": "tensfem.dynamics", "Recorder": "tensfem.dynamics", "TrussModel": "tensfem.dynamics",
    "read_structure": "tensfem.formats.structure_file", "write_structure": "tensfem.formats.structure_file",
    "load_scene": "tensfem.scene.model", "run_scene": "tensfem.runs.runner",
    "modal": "tensfem.modal", "modes": "tensfem.modal", "Modes": "tensfem.modal", "mass_matrix": "tensfem.modal",
    "path_modes": "tensfem.modal", "FrequencyPath": "tensfem.modal", "bloch": "tensfem.bloch",
    "Damping": "tensfem.dynamics", "Ground": "tensfem.dynamics",
}

__all__ = [
    "ArcLength",
    "Assembler",
    "Damping",
    "DisplacementControl",
    "Factorization",
    "FrequencyPath",
    "Ground",
    "Inertia",
    "LoadControl",
    "MemberKind",
    "MemberState",
    "Modes",
    "Recorder",
    "SolverError",
    "StaticProblem",
    "Structure",
    "TensfemError",
    "TrussModel",
    "ValidationError",
    "bloch",
    "builders",
    "dynamics",
    "factorize",
    "have_cholmod",
    "laws",
    "load_scene",
    "lowest_eigenvalue",
    "mass_matrix",
    "modal",
    "modes",
    "path_modes",
    "read_structure",
    "run_scene",
    "simulate",
    "statics",
    "trace_path",
    "write_structure",
]


def __getattr__(name: str) -> object:
    """Load a lazy name (see ``_LAZY``) on first use and keep it in the module's namespace."""
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module 'tensfem' has no attribute {name!r}")
    module = importlib.import_module(where)
    value = module if where == f"tensfem.{name}" else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
