"""Scene files (TOML) read into frozen, validated objects (docs/scenes.md).

A scene states what to build, how to load or strike it, how to solve, and what to record; nothing else is
computed or written. Scenes are data: parsed with :mod:`tomllib`, never executed. Every error names the file, the
table and the key, with a "did you mean" for misspelt keys. Units are SI (m, N, kg, s).

Layout::

    [scene]          name, description, reference ("paper": compare with the paper's numbers)
    [structure]      builder = "prism" | "two_string" | "von_mises" | "chain" | "strip2d" | "beam3d" (+ its
                     parameters), or file = "PATH" (any meshio-readable mesh of line cells), or inline arrays:
                     nodes, members, kind, axial_stiffness | youngs_modulus + area, rest_length | prestrain |
                     prestress, node_mass, node_sets, member_sets
    [laws.NAME]      type = "linear" | "cable" | "yielding_cable" | "tabulated" | "prism_curve" (+ its parameters);
                     members = "SET" assigns it; [[laws.NAME.compare]] alternatives rerun the dynamics with it
    [analysis]       type = "dynamic" (default) | "static", and what to analyse
    [[support]]      nodes = "SET" (or indices), fix = ["x", "y", "z"]
    [[load]]         nodes, force = [fx, fy, fz] per node [N] (static: scaled by λ; dynamic: constant)
    [[prescribed]]   static: nodes + displacement = [dx, dy, dz] [m] scaled by λ, or pattern = "NAME" of the builder
    [impact]         dynamic: v0 [m/s] on nodes (default "impact") along direction; mode = "double" also strikes
                     "impact_opposite" with −v0 (a table, or [[impact]] tables)
    [integrator]     dynamic: method, dt, safety, t_end, allow_unstable, max_drift, backend
    [controller]     static: type = "load" | "displacement" | "arc_length", step, bounds, node/axis, variant, psi
    [stop]           static: load_factor, max_steps, displacement = {node, axis, value}
    [[event]]        static: type = "cable_slack" | "member_force" | "reaction" | "displacement" | "load_factor",
                     terminal, direction
    [solver]         static: linear, rtol, stability, branch_switch
    [output]         what to write (see OUTPUT_SCHEMA)
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import ValidationError
from ..linalg import METHODS

__all__ = ["Scene", "SceneError", "load_scene", "parse_scene", "shipped_scene"]

#: the scenes shipped inside the package (package data; ``scenes/`` at the repository root links here)
SCENES_DIR = Path(str(resources.files("tensfem") / "scenes"))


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


# ---------------------------------------------------------------------------- checks
def positive(v: Any) -> str | None:
    return None if v > 0 and math.isfinite(v) else f"must be positive and finite, got {v!r}"


def nonneg(v: Any) -> str | None:
    return None if v >= 0 and math.isfinite(v) else f"must be ≥ 0 and finite, got {v!r}"


def finite(v: Any) -> str | None:
    return None if math.isfinite(v) else f"must be finite, got {v!r}"


def nonzero(v: Any) -> str | None:
    return None if v != 0 and math.isfinite(v) else f"must be non-zero and finite (its sign: the direction), got {v!r}"


def one_of(*options: Any) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else f"must be one of {', '.join(map(repr, options))}, got {v!r}"

    return check


def int_at_least(n: int) -> Check:
    def check(v: Any) -> str | None:
        return None if v >= n else f"must be an integer ≥ {n}, got {v!r}"

    return check


def fraction(v: Any) -> str | None:
    return None if 0 < v <= 1 else f"must lie in (0, 1], got {v!r}"


def _dt(v: Any) -> str | None:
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
        return None
    return "must be a set name, a node index or a list of node indices"


AXES = ("x", "y", "z")
DYNAMIC_FIELDS = ("x", "v", "strain", "member_energy")
VTU_FIELDS = ("displacement", "velocity", "kinetic_energy", "kind", "axial_force", "strain", "energy_fraction",
              "slack", "law_state")


# ---------------------------------------------------------------------------- schemas
HEAD_SCHEMA: Spec = {"name": ((str,), None, None), "description": ((str,), "", None),
                     "reference": ((str,), "none", one_of("none", "paper"))}
ANALYSIS_SCHEMA: Spec = {
    "type": ((str,), "dynamic", one_of("dynamic", "static")),
    "wave": ((str,), "auto", one_of("auto", "chain", "ccw", "none")),
    "part2_start": (NUM, OPTIONAL, nonneg), "spacing": (NUM, OPTIONAL, positive),
    "sample_times": ((list,), [], numbers(check=nonneg)),
    "report": ((str,), "auto", one_of("auto", "path", "prism", "two_string")),
    "windows": ((list,), [0, 0.05, 0.10, 0.20, 0.30, 0.40], numbers(check=nonneg)),
    "chain_mass": (NUM, 24.82e-3, positive), "eps0": (NUM, 0.01, nonneg),
}
SUPPORT_SCHEMA: Spec = {"nodes": ((str, int, list), None, node_ref), "fix": ((list,), OPTIONAL, strings(AXES))}
LOAD_SCHEMA: Spec = {"nodes": ((str, int, list), None, node_ref), "force": ((list,), None, numbers())}
PRESCRIBED_SCHEMA: Spec = {"nodes": ((str, int, list), OPTIONAL, node_ref),
                           "displacement": ((list,), OPTIONAL, numbers()), "pattern": ((str,), OPTIONAL, None)}
IMPACT_SCHEMA: Spec = {"v0": (NUM, None, finite), "nodes": ((str, int, list), "impact", node_ref),
                       "direction": ((list,), [1.0, 0.0, 0.0], numbers()),
                       "mode": ((str,), "single", one_of("single", "double")),
                       "opposite": ((str, int, list), "impact_opposite", node_ref)}
INTEGRATOR_SCHEMA: Spec = {
    "method": ((str,), "pefrl", one_of("verlet", "yoshida4", "pefrl")), "dt": ((str, int, float), "auto", _dt),
    "safety": (NUM, 0.1, fraction), "t_end": (NUM, None, positive), "allow_unstable": ((bool,), False, None),
    "max_drift": (NUM, 0.5, positive), "backend": ((str,), "auto", one_of("auto", "numpy", "numba")),
    "check_every": ((int,), 100, int_at_least(1)), "max_steps": ((int,), 10**9, int_at_least(1))}
CONTROLLER_SCHEMA: Spec = {
    "type": ((str,), None, one_of("load", "displacement", "arc_length")), "step": (NUM, None, nonzero),
    "min_step": (NUM, OPTIONAL, positive), "max_step": (NUM, OPTIONAL, positive),
    "target_iterations": ((int,), 4, int_at_least(1)), "max_iterations": ((int,), 25, int_at_least(2)),
    "node": ((str, int), OPTIONAL, node_ref), "axis": ((str,), OPTIONAL, one_of(*AXES)),
    "variant": ((str,), "crisfield", one_of("crisfield", "riks")), "psi": (NUM, 0.0, nonneg)}
TARGET_SCHEMA: Spec = {"node": ((str, int), None, node_ref), "axis": ((str,), None, one_of(*AXES)),
                       "value": (NUM, None, finite)}
STOP_SCHEMA: Spec = {"load_factor": (NUM, OPTIONAL, finite), "max_steps": ((int,), 1000, int_at_least(1)),
                     "displacement": ((dict,), OPTIONAL, None)}
EVENT_SCHEMA: Spec = {
    "type": ((str,), None, one_of("cable_slack", "member_force", "reaction", "displacement", "load_factor")),
    "member": ((int, str), OPTIONAL, None), "nodes": ((str, int, list), OPTIONAL, node_ref),
    "axis": ((str,), OPTIONAL, one_of(*AXES)), "value": (NUM, OPTIONAL, finite),
    "terminal": ((bool,), False, None), "direction": ((int,), 0, one_of(-1, 0, 1)), "name": ((str,), "", None)}
SOLVER_SCHEMA: Spec = {"linear": ((str,), "auto", one_of(*METHODS)),
                       "rtol": (NUM, 1e-11, positive), "stability": ((bool,), True, None),
                       "branch_switch": ((bool,), False, None), "locate_events": ((bool,), True, None)}
DYNAMIC_OUTPUT_SCHEMA: Spec = {
    "every": ((int,), 100, int_at_least(1)), "fields": ((list,), [], strings(DYNAMIC_FIELDS)),
    "waveplot": ((bool,), True, None), "vtu": ((bool,), False, None), "vtu_every": ((int,), 0, int_at_least(0)),
    "vtu_fields": ((list,), list(VTU_FIELDS), strings(VTU_FIELDS)), "snapshots": ((list,), [], numbers(
        check=nonneg)), "plots": ((bool,), True, None), "animation": ((bool,), False, None),
    "histories": ((list,), [], strings()), "vtu_points": ((str,), "deformed", one_of("deformed", "reference"))}
STATIC_OUTPUT_SCHEMA: Spec = {
    "nodes": ((list,), [], strings()), "reactions": ((list,), [], strings()),
    "member_forces": ((list,), [], strings()), "vtu": ((bool,), False, None), "vtu_every": ((int,), 1,
                                                                                         int_at_least(1)),
    "vtu_points": ((str,), "deformed", one_of("deformed", "reference")), "plots": ((bool,), True, None)}
INLINE_SCHEMA: Spec = {
    "nodes": ((list,), None, None), "members": ((list,), None, None), "kind": ((str, list), None, None),
    "axial_stiffness": ((int, float, list), OPTIONAL, None), "youngs_modulus": ((int, float, list), OPTIONAL, None),
    "area": ((int, float, list), OPTIONAL, None), "rest_length": ((int, float, list), OPTIONAL, None),
    "prestrain": ((int, float, list), OPTIONAL, None), "prestress": ((int, float, list), OPTIONAL, None),
    "node_mass": ((int, float, list), 0.0, None), "node_sets": ((dict,), {}, None),
    "member_sets": ((dict,), {}, None), "allow_duplicate_members": ((bool,), False, None)}
FILE_SCHEMA: Spec = {"file": ((str,), None, None), "dim": ((int,), OPTIONAL, one_of(1, 2, 3))}

SECTIONS = ("scene", "structure", "laws", "analysis", "support", "load", "prescribed", "impact", "integrator",
            "controller", "stop", "event", "solver", "output")
TABLE_ARRAYS = ("support", "load", "prescribed", "event")


# ---------------------------------------------------------------------------- the scene
@dataclass(frozen=True)
class Scene:
    """A validated scene: one mapping of values per section, defaults filled in.

    ``structure`` has ``source`` ("builder", "file" or "inline") and its keys; ``laws`` maps a law name to its
    table (``type``, parameters, ``members``, ``compare``); the table arrays are tuples of mappings.
    """

    source: str
    name: str
    description: str
    reference: str
    structure: Mapping[str, Any]
    laws: Mapping[str, Mapping[str, Any]]
    analysis: Mapping[str, Any]
    supports: tuple[Mapping[str, Any], ...]
    loads: tuple[Mapping[str, Any], ...]
    prescribed: tuple[Mapping[str, Any], ...]
    impacts: tuple[Mapping[str, Any], ...]
    integrator: Mapping[str, Any]
    controller: Mapping[str, Any]
    stop: Mapping[str, Any]
    events: tuple[Mapping[str, Any], ...]
    solver: Mapping[str, Any]
    output: Mapping[str, Any]

    @property
    def is_static(self) -> bool:
        return self.analysis["type"] == "static"

    @property
    def folder(self) -> Path:
        """Where relative paths in the scene (a structure file) are resolved: the scene file's folder."""
        p = Path(self.source)
        return p.parent if p.is_file() else Path.cwd()

    def error(self, key: str, problem: str) -> SceneError:
        return SceneError(self.source, key, problem)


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


def _tables(source: str, name: str, value: Any, spec: Spec, allow_single: bool = False) -> tuple[Mapping[str,
                                                                                                        Any], ...]:
    if value is None:
        return ()
    if isinstance(value, dict) and allow_single:
        return (MappingProxyType(section(source, name, value, spec)),)
    if not isinstance(value, list):
        raise SceneError(source, f"[[{name}]]", f"must be an array of tables ([[{name}]]), got a "
                                                f"{type(value).__name__}")
    return tuple(MappingProxyType(section(source, f"{name} #{i + 1}", t, spec)) for i, t in enumerate(value))


PRESTRESS_SCHEMA: Spec = {
    "self_stress": ((str,), "feasible", one_of("feasible")),
    "cable_prestrain": (NUM, OPTIONAL, positive), "cable_force": (NUM, OPTIONAL, positive),
}


def _prestress(source: str, table: Any) -> dict[str, Any]:
    p = section(source, "structure.prestress", table, PRESTRESS_SCHEMA)
    if ("cable_prestrain" in p) == ("cable_force" in p):
        raise SceneError(source, "[structure] prestress", "give exactly one of cable_prestrain or cable_force")
    return p


def _structure(source: str, table: Any) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise SceneError(source, "[structure]", "required table is missing" if table is None else
                         f"must be a table, got {type(table).__name__}")
    feasible = isinstance(table.get("prestress"), dict)  # a list is the inline per-member prestress [N]
    out = _structure_source(source, {k: v for k, v in table.items() if not (feasible and k == "prestress")})
    if feasible:
        out["feasible_prestress"] = _prestress(source, table["prestress"])
    return out


def _structure_source(source: str, table: dict[str, Any]) -> dict[str, Any]:
    from .registry import BUILDERS

    if "file" in table:
        return {"source": "file", **section(source, "structure", table, FILE_SCHEMA)}
    if "nodes" in table or "members" in table:
        return {"source": "inline", **section(source, "structure", table, INLINE_SCHEMA)}
    if "builder" not in table:
        raise SceneError(source, "[structure]", "give builder = \"NAME\", file = \"PATH\" or inline nodes/members "
                                                f"(builders: {', '.join(BUILDERS)})")
    name = table["builder"]
    if not isinstance(name, str) or name not in BUILDERS:
        close = difflib.get_close_matches(str(name), list(BUILDERS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise SceneError(source, "[structure] builder", f"unknown builder {name!r}{hint} (builders: "
                                                        f"{', '.join(BUILDERS)})")
    params = section(source, "structure", {k: v for k, v in table.items() if k != "builder"}, BUILDERS[name].params)
    BUILDERS[name].check(source, params)
    return {"source": "builder", "builder": name, **params}


def _laws(source: str, table: Any) -> dict[str, Mapping[str, Any]]:
    from .registry import LAW_SPECS

    if table is None:
        return {}
    if not isinstance(table, dict):
        raise SceneError(source, "[laws]", "must hold named tables, [laws.NAME]")
    out: dict[str, Mapping[str, Any]] = {}
    for name, t in table.items():
        where = f"laws.{name}"
        if not isinstance(t, dict):
            raise SceneError(source, f"[{where}]", "must be a table")
        kind = t.get("type")
        if not isinstance(kind, str) or kind not in LAW_SPECS:
            raise SceneError(source, f"[{where}] type", f"must be one of {', '.join(map(repr, LAW_SPECS))}, got "
                                                        f"{kind!r}")
        spec: Spec = {"type": ((str,), None, None), "members": ((str,), OPTIONAL, None),
                      "compare": ((list,), [], None), **LAW_SPECS[kind].params}
        law = section(source, where, t, spec)
        LAW_SPECS[kind].check(source, where, law)
        alternatives = []
        for i, alt in enumerate(law["compare"]):
            alt_spec = {k: (v[0], law.get(k, v[1]), v[2]) for k, v in LAW_SPECS[kind].params.items()}
            a = section(source, f"{where}.compare #{i + 1}", alt, alt_spec)
            LAW_SPECS[kind].check(source, f"{where}.compare #{i + 1}", a)
            alternatives.append(MappingProxyType({"type": kind, **a}))
        law["compare"] = tuple(alternatives)
        out[name] = MappingProxyType(law)
    return out


def _check_sections(source: str, data: Mapping[str, Any], static: bool) -> None:
    for key in data:
        if key not in SECTIONS:
            close = difflib.get_close_matches(key, SECTIONS, n=1)
            hint = f"; did you mean [{close[0]}]?" if close else f"; known sections: {', '.join(SECTIONS)}"
            raise SceneError(source, f"[{key}]", "unknown section" + hint)
    need = ("scene", "structure", "controller") if static else ("scene", "structure", "impact", "integrator")
    for key in need:
        if key not in data:
            raise SceneError(source, f"[{key}]", "required section is missing" + (
                f" (a {'static' if static else 'dynamic'} scene needs it)" if key not in ("scene", "structure")
                else ""))
    other = ("impact", "integrator") if static else ("controller", "stop", "event", "prescribed", "solver")
    for key in other:
        if key in data:
            raise SceneError(source, f"[{key}]", f"belongs to {'dynamic' if static else 'static'} scenes; this one "
                                                 f"is {'static' if static else 'dynamic'} ([analysis] type)")


def parse_scene(data: Mapping[str, Any], source: str = "<scene>") -> Scene:
    """Validate a parsed TOML mapping into a :class:`Scene`."""
    analysis = section(source, "analysis", data.get("analysis", {}), ANALYSIS_SCHEMA)
    static = analysis["type"] == "static"
    _check_sections(source, data, static)
    head = section(source, "scene", data["scene"], HEAD_SCHEMA)
    structure = _structure(source, data["structure"])
    laws = _laws(source, data.get("laws"))
    out_spec = STATIC_OUTPUT_SCHEMA if static else DYNAMIC_OUTPUT_SCHEMA
    scene = Scene(
        source, head["name"], head["description"], head["reference"], MappingProxyType(structure), laws,
        MappingProxyType(analysis), _tables(source, "support", data.get("support"), SUPPORT_SCHEMA),
        _tables(source, "load", data.get("load"), LOAD_SCHEMA),
        _tables(source, "prescribed", data.get("prescribed"), PRESCRIBED_SCHEMA),
        _tables(source, "impact", data.get("impact"), IMPACT_SCHEMA, allow_single=True),
        MappingProxyType(section(source, "integrator", data["integrator"], INTEGRATOR_SCHEMA) if not static
                         else {}),
        MappingProxyType(section(source, "controller", data["controller"], CONTROLLER_SCHEMA) if static else {}),
        MappingProxyType(section(source, "stop", data.get("stop", {}), STOP_SCHEMA) if static else {}),
        _tables(source, "event", data.get("event"), EVENT_SCHEMA),
        MappingProxyType(section(source, "solver", data.get("solver", {}), SOLVER_SCHEMA) if static else {}),
        MappingProxyType(section(source, "output", data.get("output", {}), out_spec)))
    _cross_checks(scene)
    return scene


def _cross_checks(scene: Scene) -> None:
    """Checks that involve several tables."""
    from .registry import cross_check

    for i, p in enumerate(scene.prescribed):
        if ("pattern" in p) == ("displacement" in p):
            raise scene.error(f"[prescribed #{i + 1}]", "give either pattern = \"NAME\" or nodes + displacement")
        if "displacement" in p and "nodes" not in p:
            raise scene.error(f"[prescribed #{i + 1}] nodes", "required with displacement")
    c = scene.controller
    if c and c["type"] == "displacement" and not ("node" in c and "axis" in c):
        raise scene.error("[controller]", "type = \"displacement\" needs node and axis")
    if scene.is_static and not (scene.loads or scene.prescribed):
        raise scene.error("[[load]]", "a static scene needs a [[load]] or a [[prescribed]] pattern")
    cross_check(scene)


#: limits checked before a scene is parsed (a hostile file must not exhaust the parser)
MAX_SCENE_BYTES = 16 * 2**20  # TENSFEM_MAX_SCENE_BYTES raises it
MAX_NESTING = 64  # arrays/tables inside one another
MAX_KEY_PARTS = 64  # parts of one dotted key or table header


def check_scene_text(text: str, source: str) -> None:
    """Refuse, before parsing, a scene nested deeper than ``MAX_NESTING`` or with a dotted key of more than
    ``MAX_KEY_PARTS`` parts (tomllib's time and memory grow fast with both)."""
    depth = deepest = 0
    quote = ""
    for ch in text:  # brackets outside strings (comments may count; the limit is generous)
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if deepest > MAX_NESTING:
                raise SceneError(source, "file", f"nested more than {MAX_NESTING} levels deep")
        elif ch in "]}":
            depth -= 1
        elif ch == "\n":
            quote = ""
    for line in text.splitlines():
        head = line.split("=", 1)[0] if "=" in line else line
        if head.count(".") >= MAX_KEY_PARTS and not head.lstrip().startswith("#"):
            raise SceneError(source, "file", f"a key with more than {MAX_KEY_PARTS} dotted parts")


def read_scene_data(path: str | Path) -> dict[str, Any]:
    """A scene file's TOML tables, after its size and structure limits (see :func:`check_scene_text`)."""
    import os

    p = Path(path)
    if not p.is_file():
        raise SceneError(str(p), "file", "does not exist")
    limit = int(os.environ.get("TENSFEM_MAX_SCENE_BYTES", MAX_SCENE_BYTES))
    if p.stat().st_size > limit:
        raise SceneError(str(p), "file", f"is {p.stat().st_size} bytes, more than the limit of {limit} (set "
                                         "TENSFEM_MAX_SCENE_BYTES to raise it, or put large arrays in a "
                                         "structure file)")
    try:
        text = p.read_bytes().decode("utf-8")
        check_scene_text(text, str(p))
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(p), "TOML", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SceneError(str(p), "file", "not UTF-8 text") from None
    except RecursionError:
        raise SceneError(str(p), "file", "nested too deeply to parse") from None


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file."""
    return parse_scene(read_scene_data(path), str(path))


def shipped_scenes() -> list[tuple[str, str]]:
    """(name, description) of every shipped scene."""
    out = []
    for p in sorted(SCENES_DIR.glob("*.toml")):
        head = tomllib.loads(p.read_text(encoding="utf-8")).get("scene", {})
        out.append((p.stem, str(head.get("description", ""))))
    return out


def shipped_scene(name: str) -> Path:
    """The path of a scene shipped with tensfem (``tensfem/scenes/NAME.toml``, found from any folder)."""
    p = SCENES_DIR / f"{name}.toml"
    if not p.is_file():
        known = sorted(q.stem for q in SCENES_DIR.glob("*.toml"))
        raise ValidationError("scene", f"no shipped scene {name!r}; shipped: {', '.join(known)}")
    return p
