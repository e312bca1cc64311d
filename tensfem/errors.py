"""Exception types raised by tensfem.

Invalid input is an exception (a :class:`TensfemError` subclass naming the offending field); a solver that
does not converge returns a result with a ``status`` and a ``message`` instead.
"""

from __future__ import annotations


class TensfemError(Exception):
    """Base class of every error tensfem raises on purpose."""


class ValidationError(TensfemError, ValueError):
    """Input that violates a documented requirement.

    Parameters
    ----------
    field : str
        Dotted name of the offending input, e.g. ``"Structure.members"``.
    problem : str
        What is wrong, in words.
    index : int or tuple of int, optional
        Position of the first offending entry, when the field is an array.
    """

    def __init__(self, field: str, problem: str, index: int | tuple[int, ...] | None = None) -> None:
        self.field = field
        self.problem = problem
        self.index = index
        #: the field with its entry's index, as the message names it ("Structure.members[1, 0]")
        self.where = field if index is None else f"{field}[{_fmt_index(index)}]"
        super().__init__(f"{self.where}: {problem}")


class SolverError(TensfemError, RuntimeError):
    """A linear solve that cannot proceed (e.g. an exactly singular matrix)."""


def _fmt_index(index: int | tuple[int, ...]) -> str:
    if isinstance(index, tuple):
        return ", ".join(str(int(i)) for i in index)
    return str(int(index))
