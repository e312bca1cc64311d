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
    [laws.NAME]      type = "linear" | "cable" | "yielding_cable" | "yielding_bar" | "breaking_cable" |
                     "buckling_bar" | "tabulated" | "prism_curve" (+ its parameters);
                     members = "SET" assigns it; damping = c [N·s/m] adds a dashpot to its members (dynamic);
                     [[laws.NAME.compare]] alternatives rerun the dynamics with it
    [analysis]       type = "dynamic" (default) | "static" | "self_stress" | "modal" | "dispersion" |
                     "form_finding", and what to analyse
    [form_finding]   rtol, max_steps, polish: the shape the rest lengths take (dynamic relaxation)
    [[target_force]] form finding: members = "SET" (or indices), force [N]: their rest lengths become unknowns,
                     found with the shape so that they carry it (Levenberg–Marquardt)
    [[support]]      nodes = "SET" (or indices), fix = ["x", "y", "z"]
    [[cluster]]      nodes = [path], axial_stiffness, rest_length | prestrain, friction (0), name: one cable through
                     the path's inner nodes as pulleys, with capstan friction μ (docs/physics.md §15)
    [[load]]         nodes, force = [fx, fy, fz] per node [N] (static: scaled by λ; dynamic: constant);
                     dead = true: not scaled by λ (static), settled under with initial = "static" (dynamic);
                     dynamic: history = { t, value } or sine = { amplitude, frequency }, a factor in time
    [gravity]        g = [gx, gy, gz] [m/s²] on every node's mass (a dead load in statics)
    [damping]        dynamic: mass = α [1/s], stiffness = β [s] (Rayleigh; β through taut members only)
    [ground]         dynamic: point, normal, stiffness [N/m], friction, regularization [m/s]
    [[striker]]      dynamic: mass, v0 = [vx, vy, vz], nodes it strikes, stiffness, face = "plane" | "sphere",
                     normal, radius, gap (its face's distance from the nearest node at the start)
    [[prescribed]]   static: nodes + displacement = [dx, dy, dz] [m] scaled by λ, or pattern = "NAME" of the builder;
                     dynamic: nodes + displacement, or acceleration [m/s²] (from rest), times history =
                     { t, value } or sine (base excitation)
    [[actuator]]     members (a set or indices); static: strain (rest lengths l̄ (1 + λ strain)); dynamic:
                     rest_length = { t, value } or sine = { amplitude, frequency } (a factor on l̄ in time)
    [impact]         dynamic, optional: v0 [m/s] on nodes (default "impact") along direction; mode = "double" also
                     strikes "impact_opposite" with −v0 (a table, or [[impact]] tables)
    [integrator]     dynamic: method, dt, safety, t_end, allow_unstable, max_drift, backend, initial = "given" |
                     "static" (settle under the dead loads first)
    [controller]     static: type = "load" | "displacement" | "arc_length", step, bounds, node/axis, variant, psi;
                     schedule = [0, λ1, λ2, …]: load control through those load factors in turn
    [stop]           static: load_factor, max_steps, displacement = {node, axis, value}
    [[event]]        static: type = "cable_slack" | "member_force" | "reaction" | "displacement" | "load_factor",
                     terminal, direction
    [solver]         static: linear, rtol, stability, branch_switch, locate_events, backend
    [output]         what to write (see OUTPUT_SCHEMA)
"""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..bloch import POINT_NAMES, q_path
from ..builders.chain import chain
from ..dynamics import INTEGRATORS, Damping, Ground, Recorder, simulate
from ..errors import ValidationError
from ..linalg import METHODS
from ..modal import MASS_KINDS, modes, path_modes
from ..statics import ArcLength, Controller, trace_path
from ..statics.fused import BACKENDS as STATIC_BACKENDS
from ..statics.relax import relax
from .kinds import COMMON_SECTIONS, AnalysisKind, Section, analysis_kind, analysis_kinds, register
from .registry import BUILDERS, LAW_SPECS, cross_check
from .schema import (
    NUM,
    OPTIONAL,
    SceneError,
    Spec,
    default_of,
    finite,
    fraction,
    int_at_least,
    int_between,
    node_ref,
    nonblank,
    nonneg,
    nonzero,
    numbers,
    one_of,
    positive,
    section,
    strings,
    tables,
    time_step,
)

__all__ = ["Scene", "SceneError", "load_scene", "parse_scene", "shipped_scene"]

#: the most steps a static scene's path may take (``[stop] max_steps``)
MAX_PATH_STEPS = 1_000_000

#: the scenes shipped inside the package (package data; ``scenes/`` at the repository root links here)
SCENES_DIR = Path(str(resources.files("tensfem") / "scenes"))


AXES = ("x", "y", "z")
DYNAMIC_FIELDS = ("x", "v", "strain", "member_energy")
VTU_FIELDS = ("displacement", "velocity", "kinetic_energy", "kind", "axial_force", "strain", "energy_fraction",
              "slack", "law_state")


# ---------------------------------------------------------------------------- schemas
HEAD_SCHEMA: Spec = {"name": ((str,), None, nonblank), "description": ((str,), "", None),
                     "reference": ((str,), "none", one_of("none", "paper"))}
ANALYSIS_SCHEMA: Spec = {
    "type": ((str,), "dynamic", lambda v: _known_kind(v)),
    "wave": ((str,), "auto", one_of("auto", "chain", "ccw", "none")),
    "part2_start": (NUM, OPTIONAL, nonneg), "spacing": (NUM, OPTIONAL, positive),
    "sample_times": ((list,), [], numbers(check=nonneg)),
    "report": ((str,), "auto", one_of("auto", "path", "prism", "two_string")),
    "windows": ((list,), [0, 0.05, 0.10, 0.20, 0.30, 0.40], numbers(check=nonneg)),
    "chain_mass": (NUM, default_of(chain, "disc_mass"), positive), "eps0": (NUM, 0.01, nonneg),
}
SUPPORT_SCHEMA: Spec = {"nodes": ((str, int, list), None, node_ref), "fix": ((list,), OPTIONAL, strings(AXES))}


def _path(v: Any) -> str | None:
    """An ordered path of node indices: a list of at least three, no node twice in a row."""
    if not (isinstance(v, list) and len(v) >= 3 and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0
                                                        for i in v)):
        return "must list the cable's path: at least three node indices (≥ 0), in order"
    return None if all(a != b for a, b in zip(v, v[1:], strict=False)) else "a node follows itself in the path"


def _set_name(v: Any) -> str | None:
    return None if v.strip() else "must not be empty (it names the cluster's member set)"


CLUSTER_SCHEMA: Spec = {"nodes": ((list,), None, _path), "axial_stiffness": (NUM, OPTIONAL, positive),
                        "rest_length": (NUM, OPTIONAL, positive), "prestrain": (NUM, OPTIONAL, finite),
                        "friction": (NUM, 0.0, nonneg), "name": ((str,), OPTIONAL, _set_name)}


def _history(v: Any) -> str | None:
    """A table {t = [...], value = [...]} (t increasing) or, with ``sine``, {amplitude, frequency[, phase]}."""
    if set(v) == {"t", "value"}:
        t, val = v["t"], v["value"]
        ok = all(isinstance(a, list) and a and all(isinstance(i, NUM) and not isinstance(i, bool) for i in a)
                 for a in (t, val))
        if not ok or len(t) != len(val):
            return "t and value must be lists of numbers of one length"
        return None if all(b > a for a, b in zip(t, t[1:], strict=False)) else "t must increase"
    return "expected { t = [...], value = [...] }"


def _sine(v: Any) -> str | None:
    keys = set(v)
    if not {"amplitude", "frequency"} <= keys <= {"amplitude", "frequency", "phase", "offset"}:
        return "expected { amplitude = ..., frequency = ... } (and phase [rad], offset)"
    if not all(isinstance(x, NUM) and not isinstance(x, bool) for x in v.values()):
        return "its values must be numbers"
    return None if v["frequency"] > 0 else "frequency must be positive [Hz]"


LOAD_SCHEMA: Spec = {"nodes": ((str, int, list), None, node_ref), "force": ((list,), None, numbers()),
                     "dead": ((bool,), False, None), "history": ((dict,), OPTIONAL, _history),
                     "sine": ((dict,), OPTIONAL, _sine)}
GRAVITY_SCHEMA: Spec = {"g": ((list,), None, numbers())}
MOTION_SCHEMA: Spec = {"nodes": ((str, int, list), None, node_ref), "displacement": ((list,), OPTIONAL, numbers()),
                       "acceleration": ((list,), OPTIONAL, numbers()),
                       "history": ((dict,), OPTIONAL, _history), "sine": ((dict,), OPTIONAL, _sine)}
STRIKER_SCHEMA: Spec = {"mass": (NUM, None, positive), "v0": ((list,), None, numbers()),
                        "nodes": ((str, int, list), None, node_ref), "stiffness": (NUM, None, positive),
                        "face": ((str,), "plane", one_of("plane", "sphere")), "normal": ((list,), OPTIONAL, numbers()),
                        "radius": (NUM, OPTIONAL, positive), "gap": (NUM, 0.0, nonneg)}
ACTUATOR_SCHEMA: Spec = {"members": ((str, int, list), None, None), "strain": (NUM, OPTIONAL, nonzero),
                         "rest_length": ((dict,), OPTIONAL, _history), "sine": ((dict,), OPTIONAL, _sine)}
DAMPING_SCHEMA: Spec = {"mass": (NUM, default_of(Damping, "mass"), nonneg),
                        "stiffness": (NUM, default_of(Damping, "stiffness"), nonneg)}
GROUND_SCHEMA: Spec = {"point": ((list,), None, numbers()), "normal": ((list,), None, numbers()),
                       "stiffness": (NUM, None, positive), "friction": (NUM, default_of(Ground, "friction"), nonneg),
                       "regularization": (NUM, default_of(Ground, "regularization"), positive)}
PRESCRIBED_SCHEMA: Spec = {"nodes": ((str, int, list), OPTIONAL, node_ref),
                           "displacement": ((list,), OPTIONAL, numbers()), "pattern": ((str,), OPTIONAL, None)}
IMPACT_SCHEMA: Spec = {"v0": (NUM, None, finite), "nodes": ((str, int, list), "impact", node_ref),
                       "direction": ((list,), [1.0, 0.0, 0.0], numbers()),
                       "mode": ((str,), "single", one_of("single", "double")),
                       "opposite": ((str, int, list), "impact_opposite", node_ref)}
INTEGRATOR_SCHEMA: Spec = {
    "method": ((str,), default_of(simulate, "integrator"), one_of(*INTEGRATORS)),
    "dt": ((str, int, float), "auto", time_step), "safety": (NUM, default_of(simulate, "safety"), fraction),
    "t_end": (NUM, None, positive), "allow_unstable": ((bool,), default_of(simulate, "allow_unstable"), None),
    "max_drift": (NUM, default_of(simulate, "max_drift"), positive),
    "backend": ((str,), default_of(simulate, "backend"), one_of("auto", "numpy", "numba")),
    "check_every": ((int,), default_of(simulate, "check_every"), int_at_least(1)),
    "max_steps": ((int,), default_of(simulate, "max_steps"), int_at_least(1)),
    "initial": ((str,), "given", one_of("given", "static"))}
CONTROLLER_SCHEMA: Spec = {
    "type": ((str,), None, one_of("load", "displacement", "arc_length")), "step": (NUM, None, nonzero),
    "min_step": (NUM, OPTIONAL, positive), "max_step": (NUM, OPTIONAL, positive),
    "target_iterations": ((int,), default_of(Controller, "target_iterations"), int_at_least(1)),
    "max_iterations": ((int,), default_of(Controller, "max_iterations"), int_at_least(2)),
    "node": ((str, int), OPTIONAL, node_ref), "axis": ((str,), OPTIONAL, one_of(*AXES)),
    "variant": ((str,), default_of(ArcLength, "variant"), one_of("crisfield", "riks")),
    "psi": (NUM, default_of(ArcLength, "psi"), nonneg), "schedule": ((list,), OPTIONAL, numbers())}
TARGET_SCHEMA: Spec = {"node": ((str, int), None, node_ref), "axis": ((str,), None, one_of(*AXES)),
                       "value": (NUM, None, finite)}
STOP_SCHEMA: Spec = {"load_factor": (NUM, OPTIONAL, positive),
                     "max_steps": ((int,), default_of(trace_path, "max_steps"),
                                   int_between(1, MAX_PATH_STEPS, " (a path that long takes hours; the limit of "
                                               "static scenes)")),
                     "displacement": ((dict,), OPTIONAL, None)}
EVENT_SCHEMA: Spec = {
    "type": ((str,), None, one_of("cable_slack", "member_force", "reaction", "displacement", "load_factor")),
    "member": ((int, str), OPTIONAL, None), "nodes": ((str, int, list), OPTIONAL, node_ref),
    "axis": ((str,), OPTIONAL, one_of(*AXES)), "value": (NUM, OPTIONAL, finite),
    "terminal": ((bool,), False, None), "direction": ((int,), 0, one_of(-1, 0, 1)), "name": ((str,), "", None)}
DYNAMIC_EVENT_SCHEMA: Spec = {
    "type": ((str,), None, one_of("cable_slack", "cable_taut", "member_force", "displacement", "kinetic_energy")),
    "member": ((int, str), OPTIONAL, None), "nodes": ((str, int, list), OPTIONAL, node_ref),
    "axis": ((str,), OPTIONAL, one_of(*AXES)), "value": (NUM, OPTIONAL, finite),
    "terminal": ((bool,), False, None), "direction": ((int,), 0, one_of(-1, 0, 1)), "name": ((str,), "", None)}
SOLVER_SCHEMA: Spec = {"linear": ((str,), default_of(trace_path, "solver"), one_of(*METHODS)),
                       "rtol": (NUM, default_of(trace_path, "rtol"), positive),
                       "stability": ((bool,), default_of(trace_path, "stability"), None),
                       "branch_switch": ((bool,), default_of(trace_path, "branch_switch"), None),
                       "locate_events": ((bool,), default_of(trace_path, "locate_events"), None),
                       "backend": ((str,), default_of(trace_path, "backend"), one_of(*STATIC_BACKENDS))}
DYNAMIC_OUTPUT_SCHEMA: Spec = {
    "every": ((int,), default_of(Recorder, "every"), int_at_least(1)), "fields": ((list,), [], strings(DYNAMIC_FIELDS)),
    "waveplot": ((bool,), True, None), "vtu": ((bool,), False, None), "vtu_every": ((int,), 0, int_at_least(0)),
    "vtu_fields": ((list,), list(VTU_FIELDS), strings(VTU_FIELDS)), "snapshots": ((list,), [], numbers(
        check=nonneg)), "plots": ((bool,), True, None), "animation": ((bool,), False, None),
    "histories": ((list,), [], strings()), "vtu_points": ((str,), "deformed", one_of("deformed", "reference"))}
STATIC_OUTPUT_SCHEMA: Spec = {
    "nodes": ((list,), [], strings()), "reactions": ((list,), [], strings()),
    "member_forces": ((list,), [], strings()), "vtu": ((bool,), False, None), "vtu_every": ((int,), 1,
                                                                                         int_at_least(1)),
    "vtu_points": ((str,), "deformed", one_of("deformed", "reference")), "plots": ((bool,), True, None)}
def _numeric(v: Any) -> str | None:
    """A number or a (nested) list of numbers: no strings, no booleans."""
    if isinstance(v, bool) or isinstance(v, str):
        return f"expected numbers, got {v!r}"
    if isinstance(v, list):
        for item in v:
            problem = _numeric(item)
            if problem:
                return problem
        return None
    return None if isinstance(v, NUM) else f"expected numbers, got {type(v).__name__} {v!r}"


def _positive_numbers(v: Any) -> str | None:
    problem = _numeric(v)
    if problem:
        return problem
    flat = v if isinstance(v, list) else [v]
    bad = [x for x in flat if not (isinstance(x, NUM) and x > 0)]
    return f"must be positive, got {bad[0]!r}" if bad else None


INLINE_SCHEMA: Spec = {
    "nodes": ((list,), None, _numeric), "members": ((list,), None, None), "kind": ((str, list), None, None),
    "axial_stiffness": ((int, float, list), OPTIONAL, _numeric),
    "youngs_modulus": ((int, float, list), OPTIONAL, _positive_numbers),
    "area": ((int, float, list), OPTIONAL, _positive_numbers), "rest_length": ((int, float, list), OPTIONAL, _numeric),
    "prestrain": ((int, float, list), OPTIONAL, _numeric), "prestress": ((int, float, list), OPTIONAL, _numeric),
    "node_mass": ((int, float, list), 0.0, _numeric), "node_sets": ((dict,), {}, None),
    "member_sets": ((dict,), {}, None), "allow_duplicate_members": ((bool,), False, None)}
FILE_SCHEMA: Spec = {"file": ((str,), None, None), "dim": ((int,), OPTIONAL, one_of(1, 2, 3)),
                     "allow_duplicate_members": ((bool,), False, None)}

SELF_STRESS_OUTPUT_SCHEMA: Spec = {"plots": ((bool,), True, None)}


def _mode_numbers(v: Any) -> str | None:
    if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 1 for i in v):
        return "expected a list of mode numbers (1 for the lowest)"
    return None


MODAL_SCHEMA: Spec = {
    "n_modes": ((int,), default_of(modes, "n_modes"), int_at_least(1)),
    "shift": (NUM, OPTIONAL, nonneg), "mass": ((str,), default_of(modes, "mass"), one_of(*MASS_KINDS)),
    "bar_mass": (NUM, 0.0, nonneg), "cable_mass": (NUM, 0.0, nonneg),
    "method": ((str,), default_of(modes, "method"), one_of(*METHODS)),
    "along_path": ((bool,), False, None), "every": ((int,), default_of(path_modes, "every"), int_at_least(1))}
def _vector_list(v: Any) -> str | None:
    if not (v and all(isinstance(r, list) and r and all(isinstance(i, NUM) and not isinstance(i, bool) for i in r)
                      for r in v)):
        return "expected a list of vectors, each a list of numbers"
    return None


def _pair_list(v: Any) -> str | None:
    if not all(isinstance(r, list) and len(r) == 3 and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0
                                                          for i in r) for r in v):
        return "expected a list of [image, node, vector_index] triples of indices"
    return None


PERIODICITY_SCHEMA: Spec = {
    "vectors": ((list,), None, _vector_list), "unit": ((str,), "m", one_of("m", "spacing")),
    "pairs": ((list,), OPTIONAL, _pair_list), "from_lattice": ((bool,), False, None)}
DISPERSION_SCHEMA: Spec = {
    "q_path": ((list,), ["G", "X"], strings(list(POINT_NAMES))), "n_q": ((int,), default_of(q_path, "n_q"),
                                                                     int_at_least(2)),
    "points": ((list,), OPTIONAL, _vector_list), "n_bands": ((int,), OPTIONAL, int_at_least(1)),
    "mass": ((str,), default_of(modes, "mass"), one_of(*MASS_KINDS)), "bar_mass": (NUM, 0.0, nonneg),
    "cable_mass": (NUM, 0.0, nonneg), "strain": ((int, float, list), OPTIONAL, None)}
DISPERSION_OUTPUT_SCHEMA: Spec = {"plots": ((bool,), True, None)}
FORM_FINDING_SCHEMA: Spec = {"rtol": (NUM, default_of(relax, "rtol"), positive),
                             "max_steps": ((int,), default_of(relax, "max_steps"), int_at_least(1)),
                             "polish": ((bool,), default_of(relax, "polish"), None)}
TARGET_FORCE_SCHEMA: Spec = {"members": ((str, int, list), None, None), "force": (NUM, None, finite)}
FORM_FINDING_OUTPUT_SCHEMA: Spec = {"plots": ((bool,), True, None)}
MODAL_OUTPUT_SCHEMA: Spec = {"vtu": ((bool,), True, None), "plots": ((bool,), True, None),
                             "animate": ((list,), [], _mode_numbers)}


def _known_kind(v: Any) -> str | None:
    kinds = analysis_kinds()
    return None if v in kinds else f"must be one of {', '.join(map(repr, kinds))}, got {v!r}"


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
    #: every table of the kind's own (``AnalysisKind.sections``), parsed: a mapping, or a tuple for ``[[name]]``
    sections: Mapping[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> AnalysisKind:
        """The scene's kind of analysis, from the registry (:mod:`.kinds`)."""
        return analysis_kind(self.analysis["type"])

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
                      "compare": ((list,), [], None), "damping": (NUM, 0.0, nonneg), **LAW_SPECS[kind].params}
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


def known_sections(source: str, data: Mapping[str, Any]) -> None:
    """Refuse a table (or top-level key) that no kind of analysis knows, with a did-you-mean."""
    _no_unknown_section(source, data, list(dict.fromkeys([*COMMON_SECTIONS, *(
        n for k in analysis_kinds().values() for n in k.sections)])))


def _check_sections(source: str, data: Mapping[str, Any], kind: AnalysisKind) -> None:
    """Unknown tables (with a did-you-mean), the kind's required tables, and tables of another kind."""
    kinds = analysis_kinds()
    known_sections(source, data)
    _required_sections(source, data, kind)
    foreign = [key for key in data if key not in COMMON_SECTIONS and key not in kind.sections]
    if foreign:
        owners = [k.name for k in kinds.values() if foreign[0] in k.sections]
        raise SceneError(source, f"[{foreign[0]}]", f"belongs to {' and '.join(owners)} scenes; this one is "
                                                    f"{kind.name} ([analysis] type)")


def _no_unknown_section(source: str, data: Mapping[str, Any], known: list[str]) -> None:
    unknown = [key for key in data if key not in known]
    if unknown:
        close = difflib.get_close_matches(unknown[0], known, n=1)
        hint = f"; did you mean [{close[0]}]?" if close else f"; known sections: {', '.join(known)}"
        raise SceneError(source, f"[{unknown[0]}]", "unknown section" + hint)


def _required_sections(source: str, data: Mapping[str, Any], kind: AnalysisKind) -> None:
    required = ("scene", "structure", *(n for n, sec in kind.sections.items() if sec.required))
    missing = [key for key in required if key not in data]
    if missing:
        why = f" (a {kind.name} scene needs it)" if missing[0] not in ("scene", "structure") else ""
        raise SceneError(source, f"[{missing[0]}]", "required section is missing" + why)


def _kind_sections(source: str, data: Mapping[str, Any], kind: AnalysisKind) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, sec in kind.sections.items():
        if sec.array:
            out[name] = tables(source, name, data.get(name), sec.spec, allow_single=sec.single)
        elif sec.switch and name not in data:
            out[name] = MappingProxyType({})
        else:
            out[name] = MappingProxyType(section(source, name, data.get(name, {}), sec.spec))
    return out


def parse_scene(data: Mapping[str, Any], source: str = "<scene>") -> Scene:
    """Validate a parsed TOML mapping into a :class:`Scene`."""
    analysis = section(source, "analysis", data.get("analysis", {}), ANALYSIS_SCHEMA)
    kind = analysis_kind(analysis["type"])
    _check_sections(source, data, kind)
    head = section(source, "scene", data["scene"], HEAD_SCHEMA)
    structure = _structure(source, data["structure"])
    laws = _laws(source, data.get("laws"))
    own = _kind_sections(source, data, kind)
    own["cluster"] = tables(source, "cluster", data.get("cluster"), CLUSTER_SCHEMA)
    for i, cl in enumerate(own["cluster"]):
        if "rest_length" in cl and "prestrain" in cl:
            raise SceneError(source, f"[[cluster]] #{i + 1}", "give rest_length or prestrain, not both")
    empty: Mapping[str, Any] = MappingProxyType({})
    scene = Scene(
        source, head["name"], head["description"], head["reference"], MappingProxyType(structure), laws,
        MappingProxyType(analysis), tables(source, "support", data.get("support"), SUPPORT_SCHEMA),
        tables(source, "load", data.get("load"), LOAD_SCHEMA), own.get("prescribed", ()), own.get("impact", ()),
        own.get("integrator", empty), own.get("controller", empty), own.get("stop", empty), own.get("event", ()),
        own.get("solver", empty), MappingProxyType(section(source, "output", data.get("output", {}), kind.output)),
        MappingProxyType(own))
    _cross_checks(scene)
    return scene


def _cross_checks(scene: Scene) -> None:
    """Checks that involve several tables."""
    for i, p in enumerate(scene.prescribed):
        if scene.kind.name == "dynamic":  # a motion: checked with the other drives
            continue
        if ("pattern" in p) == ("displacement" in p):
            raise scene.error(f"[prescribed #{i + 1}]", "give either pattern = \"NAME\" or nodes + displacement")
        if "displacement" in p and "nodes" not in p:
            raise scene.error(f"[prescribed #{i + 1}] nodes", "required with displacement")
    c = scene.controller
    if c and c["type"] == "displacement" and not ("node" in c and "axis" in c):
        raise scene.error("[controller]", "type = \"displacement\" needs node and axis")
    if scene.kind.check is not None:
        scene.kind.check(scene)
    cross_check(scene)


def _static_check(scene: Scene) -> None:
    if not (scene.loads or scene.prescribed or scene.sections["actuator"]):
        raise scene.error("[[load]]", "a static scene needs a [[load]], a [[prescribed]] pattern or an [[actuator]]")
    for i, ld in enumerate(scene.loads):
        if "history" in ld or "sine" in ld:
            raise scene.error(f"[[load]] #{i + 1}", "history and sine belong to dynamic scenes (a static load is "
                                                    "scaled by λ; use a [controller] schedule)")
    for i, a in enumerate(scene.sections["actuator"]):
        if "strain" not in a or "rest_length" in a or "sine" in a:
            raise scene.error(f"[[actuator]] #{i + 1}", "a static actuator takes strain (its rest length l̄ (1 + λ "
                                                        "strain)), not rest_length or sine")
    _schedule_check(scene)
    _along_path_check(scene)
    report, st = scene.analysis["report"], scene.structure
    if report in ("prism", "two_string") and st.get("builder") != report:
        raise scene.error("[analysis] report", f"the {report!r} report studies the {report!r} builder's structure; "
                                               f"this one is {st.get('builder') or st['source']!r}: use \"path\"")


def _along_path_check(scene: Scene) -> None:
    modal = scene.sections["modal"]
    if not modal["along_path"] and dict(modal) != section(scene.source, "modal", {}, MODAL_SCHEMA):
        raise scene.error("[modal] along_path", "a static scene's [modal] table needs along_path = true (the "
                                                "frequencies along its path)")
    if modal["along_path"] and "shift" in modal:
        raise scene.error("[modal] shift", "along a path the lowest modes are followed; remove shift")
    if modal["along_path"] and scene.sections["actuator"]:
        raise scene.error("[modal] along_path", "the frequencies along a rest-length-controlled path are not computed "
                                                "yet; remove along_path or the [[actuator]]")


def _schedule_check(scene: Scene) -> None:
    ctl = scene.controller
    if "schedule" not in ctl:
        return
    if ctl["type"] != "load":
        raise scene.error("[controller] schedule", "a schedule of λ is traced by load control: type = \"load\"")
    if "load_factor" in scene.stop:
        raise scene.error("[stop] load_factor", "a [controller] schedule ends at its last load factor; remove it")
    v = ctl["schedule"]
    if len(v) < 2 or v[0] != 0 or any(a == b for a, b in zip(v, v[1:], strict=False)):
        raise scene.error("[controller] schedule", f"must start at 0 and change at every entry, got {v}")


def _dynamic_check(scene: Scene) -> None:
    own = scene.sections
    drivers = (scene.impacts, own.get("gravity"), scene.loads, own["actuator"], own["striker"], scene.prescribed)
    if not any(drivers):
        raise scene.error("[impact]", "a dynamic scene needs something to drive it: an [impact], [gravity], a "
                                      "[[load]], a [[prescribed]] motion, an [[actuator]] or a [[striker]]")
    _drive_tables_check(scene)
    if scene.integrator["initial"] == "static" and own.get("ground"):
        raise scene.error("[integrator] initial", "\"static\" settles without contact (the static problem has no "
                                                  "ground); start the structure above the [ground] instead")
    if scene.integrator["initial"] == "static" and not (own.get("gravity") or any(ld["dead"] for ld in
                                                                                   scene.loads)):
        raise scene.error("[integrator] initial", "\"static\" settles under the dead loads: give [gravity] or a "
                                                  "[[load]] with dead = true")


def _drive_tables_check(scene: Scene) -> None:
    """A dynamic scene's load histories, motions, actuators and strikers: one factor each, none on a dead load, a
    sphere's radius."""
    for i, sk in enumerate(scene.sections["striker"]):
        if sk["face"] == "sphere" and "radius" not in sk:
            raise scene.error(f"[[striker]] #{i + 1} radius", "a sphere face needs its radius [m]")
    for i, ld in enumerate(scene.loads):
        if "history" in ld and "sine" in ld:
            raise scene.error(f"[[load]] #{i + 1}", "give history or sine, not both")
        if ld["dead"] and ("history" in ld or "sine" in ld):
            raise scene.error(f"[[load]] #{i + 1} dead", "a dead load is constant; remove history or sine")
    for i, mo in enumerate(scene.prescribed):
        _motion_check(scene, i, mo)
    for i, a in enumerate(scene.sections["actuator"]):
        if ("rest_length" in a) == ("sine" in a) or "strain" in a:
            raise scene.error(f"[[actuator]] #{i + 1}", "a dynamic actuator needs rest_length = { t, value } or "
                                                        "sine = { amplitude, frequency } (a factor on the rest "
                                                        "length), not strain")


def _motion_check(scene: Scene, i: int, mo: Mapping[str, Any]) -> None:
    """A dynamic [[prescribed]] table: a displacement or an acceleration pattern, and one factor."""
    if ("displacement" in mo) == ("acceleration" in mo):
        raise scene.error(f"[[prescribed]] #{i + 1}", "a dynamic motion needs displacement = [...] or "
                                                      "acceleration = [...] (base excitation), not both")
    if ("history" in mo) == ("sine" in mo):
        raise scene.error(f"[[prescribed]] #{i + 1}", "a dynamic motion needs history = { t, value } or sine = "
                                                      "{ amplitude, frequency } (a factor on its displacement "
                                                      "or acceleration)")


def _modal_check(scene: Scene) -> None:
    if scene.sections["modal"]["along_path"]:
        raise scene.error("[modal] along_path", "belongs to static scenes (the frequencies along their path); a "
                                                "modal scene vibrates about its own state")
    if scene.loads or scene.prescribed:
        raise scene.error("[[load]]", "a modal scene vibrates about the scene's own (prestressed) state; remove "
                                      "the loads (the modes of a loaded state need its static path)")
    n = scene.sections["modal"]["n_modes"]
    over = [j for j in scene.output["animate"] if j > n]
    if over:
        raise scene.error("[output] animate", f"mode {over[0]} is above [modal] n_modes = {n}")


def _form_finding_check(scene: Scene) -> None:
    for i, ld in enumerate(scene.loads):
        if "history" in ld or "sine" in ld:
            raise scene.error(f"[[load]] #{i + 1}", "a form-finding scene's loads are constant: remove history/sine")


def _dispersion_check(scene: Scene) -> None:
    if scene.loads or scene.prescribed:
        raise scene.error("[[load]]", "a dispersion scene vibrates about the cell's own (prestressed) state; remove "
                                      "the loads")
    d = scene.sections["dispersion"]
    if "points" in d and len(d["points"]) < 1:
        raise scene.error("[dispersion] points", "give one wave vector or more")


# ---------------------------------------------------------------------------- tensfem's own kinds of analysis
register(AnalysisKind(
    "static", "path-following by load, displacement or arc-length control, with events and stability",
    run="tensfem.runs.static:run", solve="tensfem.runs.static:solve_scene",
    describe="tensfem.runs.static:describe",
    estimate="tensfem.runs.static:estimate", progress="load factor", check=_static_check,
    sections={"controller": Section(CONTROLLER_SCHEMA, required=True), "stop": Section(STOP_SCHEMA),
              "prescribed": Section(PRESCRIBED_SCHEMA, array=True), "event": Section(EVENT_SCHEMA, array=True),
              "solver": Section(SOLVER_SCHEMA), "modal": Section(MODAL_SCHEMA),
              "gravity": Section(GRAVITY_SCHEMA, switch=True), "actuator": Section(ACTUATOR_SCHEMA, array=True)},
    output=STATIC_OUTPUT_SCHEMA))
register(AnalysisKind(
    "dynamic", "explicit impact dynamics, with the energy audit and the wave analysis",
    run="tensfem.runs.dynamic:run", solve="tensfem.runs.dynamic:solve_scene",
    describe="tensfem.runs.dynamic:describe",
    estimate="tensfem.runs.dynamic:estimate", extras="tensfem.runs.dynamic:check_extras",
    checkpoints=True, progress="time [s]",
    check=_dynamic_check,
    sections={"impact": Section(IMPACT_SCHEMA, array=True, single=True),
              "integrator": Section(INTEGRATOR_SCHEMA, required=True),
              "event": Section(DYNAMIC_EVENT_SCHEMA, array=True), "gravity": Section(GRAVITY_SCHEMA, switch=True),
              "damping": Section(DAMPING_SCHEMA, switch=True), "ground": Section(GROUND_SCHEMA, switch=True),
              "actuator": Section(ACTUATOR_SCHEMA, array=True), "striker": Section(STRIKER_SCHEMA, array=True),
              "prescribed": Section(MOTION_SCHEMA, array=True)},
    output=DYNAMIC_OUTPUT_SCHEMA))
register(AnalysisKind(
    "self_stress", "self-stress states, mechanisms and prestress stability (tensfem analyze)",
    run="tensfem.runs.self_stress:run", describe="tensfem.runs.self_stress:describe", output=SELF_STRESS_OUTPUT_SCHEMA))
register(AnalysisKind(
    "modal", "small vibrations about the scene's prestressed state: frequencies, zero modes, mode shapes",
    run="tensfem.runs.modal:run", solve="tensfem.runs.modal:solve_scene", describe="tensfem.runs.modal:describe",
    check=_modal_check, sections={"modal": Section(MODAL_SCHEMA)}, output=MODAL_OUTPUT_SCHEMA))
register(AnalysisKind(
    "dispersion", "Bloch–Floquet bands of a periodic cell along a path of wave vectors: band gaps, wave speeds",
    run="tensfem.runs.dispersion:run", solve="tensfem.runs.dispersion:solve_scene",
    describe="tensfem.runs.dispersion:describe", check=_dispersion_check,
    sections={"periodicity": Section(PERIODICITY_SCHEMA, required=True), "dispersion": Section(DISPERSION_SCHEMA)},
    output=DISPERSION_OUTPUT_SCHEMA))
register(AnalysisKind(
    "form_finding", "the equilibrium shape from the rest lengths (dynamic relaxation: kinetic damping + Newton), "
                    "or with target forces in chosen members (Levenberg–Marquardt)",
    run="tensfem.runs.form_finding:run", solve="tensfem.runs.form_finding:solve_scene",
    describe="tensfem.runs.form_finding:describe", check=_form_finding_check,
    sections={"form_finding": Section(FORM_FINDING_SCHEMA), "target_force": Section(TARGET_FORCE_SCHEMA, array=True)},
    output=FORM_FINDING_OUTPUT_SCHEMA))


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
