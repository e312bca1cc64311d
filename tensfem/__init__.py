"""tensfem: nonlinear statics and impact dynamics of tensegrity structures.

Only numpy and scipy are imported here; meshio, matplotlib, pyvista, numba and scikit-sparse are imported
lazily by the modules that need them.
"""

from __future__ import annotations

from . import builders
from .assembly import Assembler, MemberState
from .errors import SolverError, TensfemError, ValidationError
from .linalg import Factorization, Inertia, factorize, have_cholmod, lowest_eigenvalue
from .structure import MemberKind, Structure

__version__ = "0.1.0"

__all__ = [
    "Assembler",
    "Factorization",
    "Inertia",
    "MemberKind",
    "MemberState",
    "SolverError",
    "Structure",
    "TensfemError",
    "ValidationError",
    "builders",
    "factorize",
    "have_cholmod",
    "lowest_eigenvalue",
]
