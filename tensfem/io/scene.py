"""Scene files (TOML) read into frozen, validated objects.

A scene states what to build, how to load it, how to integrate, and what to record; nothing else is computed
or written. Scenes are data: parsed with :mod:`tomllib`, never executed. Every error names the file, the key and
the reason, with a "did you mean" for misspelt keys. Units are SI (m, N, kg, s).

Layout (``scenes/chain1d.toml``)::

    [scene]       name, structure ("chain")
    [structure]   builder parameters (chain: n_discs, disc_mass, spacing, precompression)
    [law]         chain law: prism_step, eps_cut, regularization ("linear" or "lock"), min_slope_factor,
                  lock_strain (number or "none"), lock_factor
    [[law.compare]]  optional, repeatable: the same law keys (bar prism_step) overriding [law] for a second
                  run that checks the leading wave against the regularisation
    [impact]      v0 (m/s, on the first disc)
    [integrator]  method, dt ("auto" or seconds), safety, t_end, allow_unstable, max_drift
    [output]      every (steps), fields, waveplot
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import ValidationError

__all__ = ["Scene", "SceneError", "law_kwargs", "load_scene", "parse_scene"]


class SceneError(ValidationError):
    """A scene file that cannot be used; the message names file, key and reason."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        super().__init__(f"{source}: {key}", problem)


Check = Callable[[Any], str | None]


def _positive(v: Any) -> str | None:
    return None if v > 0 and math.isfinite(v) else f"must be positive and finite, got {v!r}"


def _nonneg(v: Any) -> str | None:
    return None if v >= 0 and math.isfinite(v) else f"must be ≥ 0 and finite, got {v!r}"


def _finite(v: Any) -> str | None:
    return None if math.isfinite(v) else f"must be finite, got {v!r}"


def _one_of(*options: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else f"must be one of {', '.join(map(repr, options))}, got {v!r}"

    return check


def _one_of_int(*options: int) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else f"must be one of {', '.join(map(str, options))}, got {v!r}"

    return check


def _int_at_least(n: int) -> Check:
    def check(v: Any) -> str | None:
        return None if v >= n else f"must be an integer ≥ {n}, got {v!r}"

    return check


def _fraction(v: Any) -> str | None:
    return None if 0 < v <= 1 else f"must lie in (0, 1], got {v!r}"


def _dt(v: Any) -> str | None:
    if v == "auto":
        return None
    if isinstance(v, str):
        return f"must be \"auto\" or a time step in seconds, got {v!r}"
    return _positive(v)


def _fields(v: Any) -> str | None:
    from ..dynamics.simulate import FIELDS

    if not all(isinstance(i, str) for i in v):
        return "expected a list of strings"
    bad = [f for f in v if f not in FIELDS]
    return None if not bad else f"unknown field {bad[0]!r}; use {', '.join(FIELDS)}"


VTU_FIELDS = ("displacement", "velocity", "kinetic_energy", "kind", "axial_force", "strain", "energy_fraction",
              "slack")


def _vtu_fields(v: Any) -> str | None:
    if not all(isinstance(i, str) for i in v):
        return "expected a list of strings"
    bad = [f for f in v if f not in VTU_FIELDS]
    return None if not bad else f"unknown field {bad[0]!r}; use {', '.join(VTU_FIELDS)}"


def _times(v: Any) -> str | None:
    if not all(isinstance(i, (int, float)) and not isinstance(i, bool) and i >= 0 for i in v):
        return "expected a list of non-negative times in seconds"
    return None


# key -> (types, default (None: required), check)
Spec = dict[str, tuple[tuple[type, ...], Any, Check | None]]
NUM = (int, float)
SCHEMA: dict[str, Spec] = {
    "scene": {"name": ((str,), None, None), "structure": ((str,), None, _one_of("chain", "strip2d", "beam3d")),
              "description": ((str,), "", None)},
    "impact": {"v0": (NUM, None, _finite), "mode": ((str,), "single", _one_of("single", "double"))},
    "integrator": {"method": ((str,), "pefrl", _one_of("verlet", "yoshida4", "pefrl")),
                   "dt": ((str, int, float), "auto", _dt), "safety": (NUM, 0.1, _fraction),
                   "t_end": (NUM, None, _positive), "allow_unstable": ((bool,), False, None),
                   "max_drift": (NUM, 0.5, _positive),
                   "backend": ((str,), "auto", _one_of("auto", "numpy", "numba"))},
    "output": {"every": ((int,), 100, _int_at_least(1)), "fields": ((list,), ["strain"], _fields),
               "waveplot": ((bool,), True, None), "vtu": ((bool,), False, None),
               "vtu_every": ((int,), 0, _int_at_least(0)), "vtu_fields": ((list,), list(VTU_FIELDS), _vtu_fields),
               "snapshots": ((list,), [], _times), "plots": ((bool,), True, None),
               "animation": ((bool,), False, None)},
}
STRUCTURE_SCHEMA: dict[str, Spec] = {
    "chain": {"n_discs": ((int,), 700, _int_at_least(3)), "disc_mass": (NUM, 24.82e-3, _positive),
              "spacing": (NUM, 5.41e-3, _positive), "precompression": (NUM, 0.01, _nonneg)},
    "strip2d": {"rows": ((int,), None, _int_at_least(1)), "cols": ((int,), None, _int_at_least(2)),
                "prestrain": (NUM, 1e-5, _nonneg), "handedness": ((int,), 1, _one_of_int(1, -1)),
                "part2_start": (NUM, 18.0, _nonneg)},
    "beam3d": {"nx": ((int,), None, _int_at_least(2)), "ny": ((int,), 2, _int_at_least(1)),
               "nz": ((int,), 2, _int_at_least(1)), "interface": ((str,), "cross", _one_of("cross", "diamond")),
               "prestrain": (NUM, 1e-5, _nonneg), "part2_start": (NUM, 6.0, _nonneg)},
}
def _lock_strain(v: Any) -> str | None:
    if v == "none":
        return None
    if isinstance(v, str):
        return f"must be \"none\" or a strain in (eps_cut, 1), got {v!r}"
    return None if 0 < v < 1 else f"must lie in (eps_cut, 1), got {v!r}"


LAW_SCHEMA: Spec = {
    "eps_cut": (NUM, 0.45, _positive), "regularization": ((str,), "linear", _one_of("lock", "linear")),
    "min_slope_factor": (NUM, 0.5, _positive), "lock_strain": ((str, int, float), "none", _lock_strain),
    "lock_factor": (NUM, 20.0, _positive), "prism_step": (NUM, 0.0025, _positive),
    "compare": ((list,), [], None),
}
LAW_KEYS = ("eps_cut", "regularization", "min_slope_factor", "lock_strain", "lock_factor")


def _law(source: str, table: Any) -> dict[str, Any]:
    """[law] and its [[law.compare]] alternatives (each inheriting what it does not override)."""
    law = _section(source, "law", table, LAW_SCHEMA)
    _check_law(source, "law", law)
    alternatives = []
    for i, alt in enumerate(law["compare"]):
        spec = {k: (LAW_SCHEMA[k][0], law[k], LAW_SCHEMA[k][2]) for k in LAW_KEYS}
        a = _section(source, f"law.compare #{i + 1}", alt, spec)
        _check_law(source, f"law.compare #{i + 1}", a)
        alternatives.append(MappingProxyType(a))
    law["compare"] = tuple(alternatives)
    return law


def _check_law(source: str, name: str, law: Mapping[str, Any]) -> None:
    if law["eps_cut"] >= 0.95:
        raise SceneError(source, f"[{name}] eps_cut", f"must be below 0.95 (the traced range), got {law['eps_cut']!r}")
    ls = law["lock_strain"]
    if ls != "none" and law["regularization"] != "linear":
        raise SceneError(source, f"[{name}] lock_strain",
                         "only regularization = \"linear\" takes a lock_strain (\"lock\" locks at eps_cut)")
    if ls != "none" and ls <= law["eps_cut"]:
        raise SceneError(source, f"[{name}] lock_strain", f"must exceed eps_cut = {law['eps_cut']:g}, got {ls!r}")


def law_kwargs(law: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword arguments of :class:`tensfem.laws.TabulatedLaw` from a [law] (or compare) mapping."""
    kw = {k: law[k] for k in LAW_KEYS}
    kw["lock_strain"] = None if kw["lock_strain"] == "none" else float(kw["lock_strain"])
    return kw


@dataclass(frozen=True)
class Scene:
    """A validated scene: one mapping of values per section (defaults filled in)."""

    source: str
    name: str
    structure: str
    description: str
    structure_params: Mapping[str, Any]
    law: Mapping[str, Any]
    impact: Mapping[str, Any]
    integrator: Mapping[str, Any]
    output: Mapping[str, Any]


def _section(source: str, name: str, table: Any, spec: Spec) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise SceneError(source, f"[{name}]", f"must be a table, got {type(table).__name__}")
    out: dict[str, Any] = {}
    for key in table:
        if key not in spec:
            close = difflib.get_close_matches(key, list(spec), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(spec)}"
            raise SceneError(source, f"[{name}] {key}", "unknown key" + hint)
    for key, (types, default, check) in spec.items():
        if key not in table:
            if default is None:
                raise SceneError(source, f"[{name}] {key}", "required key is missing")
            out[key] = default
            continue
        v = table[key]
        if isinstance(v, bool) and bool not in types:
            raise SceneError(source, f"[{name}] {key}", f"expected {_names(types)}, got a boolean")
        if not isinstance(v, types):
            raise SceneError(source, f"[{name}] {key}", f"expected {_names(types)}, got {type(v).__name__} {v!r}")
        if check is not None:
            problem = check(v)
            if problem:
                raise SceneError(source, f"[{name}] {key}", problem)
        out[key] = v
    return out


def _names(types: tuple[type, ...]) -> str:
    return " or ".join({"int": "integer", "float": "number", "str": "string", "bool": "boolean",
                        "list": "list"}[t.__name__] for t in types)


def parse_scene(data: Mapping[str, Any], source: str = "<scene>") -> Scene:
    """Validate a parsed TOML mapping into a :class:`Scene`."""
    known = ["scene", "structure", "law", "impact", "integrator", "output"]
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean [{close[0]}]?" if close else f"; known sections: {', '.join(known)}"
            raise SceneError(source, f"[{key}]", "unknown section" + hint)
    for key in ("scene", "impact", "integrator"):
        if key not in data:
            raise SceneError(source, f"[{key}]", "required section is missing")
    head = _section(source, "scene", data["scene"], SCHEMA["scene"])
    kind = head["structure"]
    struct = _section(source, "structure", data.get("structure", {}), STRUCTURE_SCHEMA[kind])
    law = _law(source, data.get("law", {})) if kind == "chain" else {}
    if kind != "chain" and "law" in data:
        raise SceneError(source, "[law]", f"only chain scenes have a [law] section (this is {kind!r})")
    if kind == "chain" and struct["precompression"] >= law["eps_cut"]:
        raise SceneError(source, "[structure] precompression",
                         f"must be below [law] eps_cut = {law['eps_cut']:g}, got {struct['precompression']!r}")
    sections = {k: _section(source, k, data.get(k, {}), SCHEMA[k]) for k in ("impact", "integrator", "output")}
    if kind == "chain" and sections["impact"]["mode"] != "single":
        raise SceneError(source, "[impact] mode", "a chain is struck on its first disc only (mode = \"single\")")
    n_long = struct.get("cols", struct.get("nx"))
    if kind != "chain" and struct["part2_start"] >= n_long:
        raise SceneError(source, "[structure] part2_start", f"must be below the number of columns {n_long}")
    return Scene(source, head["name"], kind, head["description"], MappingProxyType(struct), MappingProxyType(law),
                 *(MappingProxyType(sections[k]) for k in ("impact", "integrator", "output")))


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file."""
    p = Path(path)
    if not p.is_file():
        raise SceneError(str(p), "file", "does not exist")
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(p), "TOML", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SceneError(str(p), "file", "not UTF-8 text") from None
    return parse_scene(data, str(p))
