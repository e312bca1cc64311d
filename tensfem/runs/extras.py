"""Optional dependencies: which extra provides what, checked before any work starts."""

from __future__ import annotations

import importlib.util

from ..errors import ValidationError

__all__ = ["EXTRAS", "require"]

#: module → the tensfem extra that installs it
EXTRAS = {"pyvista": "render", "numba": "fast", "distributed": "dist", "sksparse": "cholmod"}


def require(module: str, what: str) -> None:
    """Raise a one-line error naming the extra to install when ``module`` is missing (``what`` needs it)."""
    if importlib.util.find_spec(module) is None:
        raise ValidationError(what, f"needs {module}, which is not installed: pip install 'tensfem[{EXTRAS[module]}]'")
