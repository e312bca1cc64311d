"""The scene language's schema toolkit, its lowest module: a table's spec (key → types, default, check), the
checks, and the validation of one table or array of tables with errors that name the file, the table and the key
(with a "did you mean" for misspelt keys). Analysis kinds and builders declare their tables with it.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

from ..errors import ValidationError

__all__ = ["NUM", "OPTIONAL", "Check", "SceneError", "Spec", "default_of", "finite", "fraction", "int_at_least",
           "node_ref", "nonneg", "nonzero", "numbers", "one_of", "positive", "section", "strings", "tables",
           "time_step"]


class SceneError(ValidationError):
    """A scene file that cannot be used; the message names file, key and reason."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        super().__init__(f"{source}: {key}", problem)


Check = Callable[[Any], str | None]
# key -> (types, default (None: required; REQUIRED_NONE: optional without a value), check)
Spec = dict[str, tuple[tuple[type, ...], Any, Check | None]]
NUM = (int, float)


class _Optional:
    """Default of an optional key that has no value (left out of the parsed table)."""

    def __repr__(self) -> str:
        return "OPTIONAL"


OPTIONAL = _Optional()


def default_of(obj: Any, name: str) -> Any:
    """The default of parameter ``name`` of a function, or of field ``name`` of a dataclass: a scene key that
    stands for a library parameter takes its default from there, so that a scene and the Python call mean the
    same (tests/test_defaults.py)."""
    if dataclasses.is_dataclass(obj):
        f = {f.name: f for f in dataclasses.fields(obj)}[name]
        if f.default is dataclasses.MISSING:
            raise TypeError(f"{obj!r}.{name} has no default")
        return f.default
    p = inspect.signature(obj).parameters[name]
    if p.default is inspect.Parameter.empty:
        raise TypeError(f"{obj!r}({name}) has no default")
    return p.default


# ---------------------------------------------------------------------------- checks
def positive(v: Any) -> str | None:
    return None if v > 0 and math.isfinite(v) else f"must be positive and finite, got {v!r}"


def nonneg(v: Any) -> str | None:
    return None if v >= 0 and math.isfinite(v) else f"must be ≥ 0 and finite, got {v!r}"


def finite(v: Any) -> str | None:
    return None if math.isfinite(v) else f"must be finite, got {v!r}"


def nonzero(v: Any) -> str | None:
    return None if v != 0 and math.isfinite(v) else f"must be non-zero and finite (its sign: the direction), got {v!r}"


def nonblank(v: Any) -> str | None:
    return None if v.strip() else "must not be empty (it names the run's files and reports)"


def one_of(*options: Any) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else f"must be one of {', '.join(map(repr, options))}, got {v!r}"

    return check


def int_at_least(n: int) -> Check:
    def check(v: Any) -> str | None:
        return None if v >= n else f"must be an integer ≥ {n}, got {v!r}"

    return check


def int_between(lo: int, hi: int, why: str = "") -> Check:
    def check(v: Any) -> str | None:
        return None if lo <= v <= hi else f"must be an integer from {lo} to {hi:,}{why}, got {v!r}"

    return check


def fraction(v: Any) -> str | None:
    return None if 0 < v <= 1 else f"must lie in (0, 1], got {v!r}"


def time_step(v: Any) -> str | None:
    if v == "auto":
        return None
    if isinstance(v, str):
        return f"must be \"auto\" or a time step in seconds, got {v!r}"
    return positive(v)


def numbers(n: int | None = None, check: Check | None = None) -> Check:
    """A list of numbers (of length n), each passing ``check``."""

    def c(v: Any) -> str | None:
        if not all(isinstance(i, NUM) and not isinstance(i, bool) for i in v):
            return "expected a list of numbers"
        if n is not None and len(v) != n:
            return f"expected {n} numbers, got {len(v)}"
        for i in v:
            problem = (check or finite)(i)
            if problem:
                return problem
        return None

    return c


def strings(allowed: Sequence[str] | None = None) -> Check:
    def c(v: Any) -> str | None:
        if not all(isinstance(i, str) for i in v):
            return "expected a list of strings"
        bad = [i for i in v if allowed is not None and i not in allowed]
        return None if not bad else f"unknown entry {bad[0]!r}; use {', '.join(allowed or ())}"

    return c


def node_ref(v: Any) -> str | None:
    """A set name, one node index, or a list of node indices."""
    if isinstance(v, str):
        return None if v.strip() else "must be a set name or node indices"
    if isinstance(v, int) and not isinstance(v, bool):
        return None if v >= 0 else f"node indices must be ≥ 0, got {v}"
    if isinstance(v, list) and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in v):
        return None if v else "must name at least one node (an empty list selects nothing)"
    return "must be a set name, a node index or a list of node indices"


def section(source: str, name: str, table: Any, spec: Spec) -> dict[str, Any]:
    """Validate one table against its spec: unknown keys (with a did-you-mean), types, checks, defaults."""
    if not isinstance(table, dict):
        raise SceneError(source, f"[{name}]", f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in spec:
            close = difflib.get_close_matches(key, list(spec), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(spec)}"
            raise SceneError(source, f"[{name}] {key}", "unknown key" + hint)
    out: dict[str, Any] = {}
    for key, (types, default, check) in spec.items():
        if key not in table:
            if default is None:
                raise SceneError(source, f"[{name}] {key}", "required key is missing")
            if default is not OPTIONAL:
                out[key] = default
            continue
        out[key] = _value(source, name, key, table[key], types, check)
    return out


def _value(source: str, name: str, key: str, v: Any, types: tuple[type, ...], check: Check | None) -> Any:
    if isinstance(v, bool) and bool not in types:
        raise SceneError(source, f"[{name}] {key}", f"expected {_names(types)}, got a boolean")
    if not isinstance(v, types):
        raise SceneError(source, f"[{name}] {key}", f"expected {_names(types)}, got {type(v).__name__} {v!r}")
    if check is not None:
        problem = check(v)
        if problem:
            raise SceneError(source, f"[{name}] {key}", problem)
    return v


def _names(types: tuple[type, ...]) -> str:
    return " or ".join(dict.fromkeys({"int": "integer", "float": "number", "str": "string", "bool": "boolean",
                                      "list": "list", "dict": "table"}[t.__name__] for t in types))


def tables(source: str, name: str, value: Any, spec: Spec, allow_single: bool = False) -> tuple[Mapping[str,
                                                                                                        Any], ...]:
    if value is None:
        return ()
    if isinstance(value, dict) and allow_single:
        return (MappingProxyType(section(source, name, value, spec)),)
    if not isinstance(value, list):
        raise SceneError(source, f"[[{name}]]", f"must be an array of tables ([[{name}]]), got a "
                                                f"{type(value).__name__}")
    return tuple(MappingProxyType(section(source, f"{name} #{i + 1}", t, spec)) for i, t in enumerate(value))
