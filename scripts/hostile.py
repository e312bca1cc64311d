"""The hostile-input campaign (issue 34, item 2): generated bad input on every surface a user writes, run through the
command line as a user would, each case classified.

Each case starts from one of six small valid scenes (a static von Mises truss of inline arrays, a struck
four-node chain with a yielding cable law, a prism's `tensfem analyze`, a dynamic frame with the devices and
member kinds (a breaking cable, a damped and actuated cable, buckling bars, Rayleigh damping, gravity and a ground
with friction), a static cable over a pulley with friction, loaded and let go, a damped Atwood machine over two
pulleys with friction on the fused kernel), from the static one reading its
structure from a VTU file, or from a sweep of the dynamic one. Hypothesis draws one or two mutations: a value
replaced by a hostile one (NaN, ±inf, a string, a boolean, a list, 0, a negative, 1e308, 1e-300, an index out of
range ...), an unknown key or section, a required key removed, a member duplicated, a damaged structure file (NaN
coordinates, an unknown member kind, a negative stiffness or mass), or a sweep with bad values, keys or options.
Every replacement knows whether the docs call it invalid: an "invalid" mutation must be refused; the others
("maybe": 1e308, 0, ...) may run or be refused, but cleanly.

A case runs in this process (``tensfem.cli.main``, pictures off) under a time budget. Its outcome is one of:

* clean: ``accepted`` (exit 0, input valid), ``refused`` (exit 2, one line), ``stopped`` (exit 3, one line);
* defects: ``silent accept`` (exit 0 on invalid input), ``traceback`` (exit 1, or an exception escaped),
  ``past budget`` (the case ran past its budget), ``not one line`` (a refusal of several lines), ``numpy warning``
  (a RuntimeWarning a user would see beside the line).

Usage: python scripts/hostile.py [--cases N] [--budget S] (writes docs/reliability.md; N = 10000 by default).
tests/test_hostile_campaign.py runs a short form in the default test run and the long one under ``-m slow``.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import math
import signal
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
INVALID, MAYBE = "invalid", "maybe"
NAN, INF = float("nan"), float("inf")

STATIC: dict[str, Any] = {
    "scene": {"name": "st"},
    "structure": {"nodes": [[0.0, 0.0], [1.0, 0.2], [2.0, 0.0]], "members": [[0, 1], [1, 2]],
                  "kind": ["bar", "bar"], "axial_stiffness": [100.0, 100.0],
                  "node_sets": {"ends": [0, 2], "apex": [1]}},
    "analysis": {"type": "static"},
    "support": [{"nodes": "ends"}],
    "load": [{"nodes": "apex", "force": [0.0, -1.0]}],
    "controller": {"type": "arc_length", "step": 0.01},
    "stop": {"max_steps": 30},
    "solver": {"backend": "auto"},
}
DYNAMIC: dict[str, Any] = {
    "scene": {"name": "dy"},
    "structure": {"nodes": [[0.0], [1.0], [2.0], [3.0]], "members": [[0, 1], [1, 2], [2, 3]],
                  "kind": ["bar", "cable", "bar"], "axial_stiffness": [100.0, 50.0, 100.0],
                  "node_mass": [1.0, 1.0, 1.0, 1.0], "node_sets": {"left": [0], "right": [3]},
                  "member_sets": {"middle": [1]}},
    "laws": {"soft": {"type": "yielding_cable", "yield_strain": 0.05, "members": "middle"}},
    "analysis": {"type": "dynamic"},
    "impact": {"nodes": "left", "v0": 1.0},
    "integrator": {"t_end": 0.5, "safety": 0.5, "max_steps": 100_000},
    "output": {"every": 10},
}
DEVICES: dict[str, Any] = {  # a dynamic scene of the devices and member kinds (issues 31 and 32)
    "scene": {"name": "dv"},
    "structure": {"nodes": [[0.0, 0.05], [1.0, 0.05], [0.5, 0.6], [1.5, 0.6]],
                  "members": [[0, 1], [1, 2], [0, 2], [2, 3], [1, 3]], "kind": ["cable", "bar", "bar", "cable", "bar"],
                  "axial_stiffness": [1000.0, 2000.0, 2000.0, 1000.0, 2000.0], "node_mass": [1.0, 1.0, 1.0, 1.0],
                  "node_sets": {"feet": [0, 1], "top": [2], "tip": [3]},
                  "member_sets": {"tie": [0], "guy": [3], "struts": [1, 2, 4]}},
    "laws": {"tie": {"type": "breaking_cable", "rupture_strain": 0.2, "members": "tie"},
             "guy": {"type": "cable", "damping": 0.05, "members": "guy"},
             "struts": {"type": "buckling_bar", "bending_stiffness": 50.0, "members": "struts"}},
    "analysis": {"type": "dynamic"},
    "damping": {"mass": 0.1},
    "gravity": {"g": [0.0, -9.81]},
    "ground": {"point": [0.0, 0.0], "normal": [0.0, 1.0], "stiffness": 1e5, "friction": 0.3},
    "actuator": [{"members": "guy", "rest_length": {"t": [0.0, 0.05], "value": [1.0, 0.95]}}],
    "integrator": {"t_end": 0.05, "safety": 0.5, "max_steps": 100_000},
    "output": {"every": 10},
}
CLUSTER: dict[str, Any] = {  # a static scene of a cable over a pulley with friction, loaded and let go
    "scene": {"name": "cl"},
    "structure": {"nodes": [[0.0, -1.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], "members": [[0, 1], [1, 2], [2, 3]],
                  "kind": ["cable", "cable", "bar"], "axial_stiffness": [100.0, 100.0, 20.0],
                  "node_sets": {"anchors": [0, 3], "pulley": [1], "end": [2]}},
    "cluster": [{"nodes": [0, 1, 2], "friction": 0.3, "name": "cable"}],
    "analysis": {"type": "static"},
    "support": [{"nodes": "anchors"}, {"nodes": "pulley"}, {"nodes": "end", "fix": ["y"]}],
    "load": [{"nodes": "end", "force": [3.0, 0.0]}],
    "controller": {"type": "load", "step": 0.05, "schedule": [0.0, 1.0, 0.0]},
}
PULLEYS: dict[str, Any] = {  # a mass-damped Atwood machine over two pulleys with friction, on the fused kernel
    "scene": {"name": "pu"},
    "structure": {"nodes": [[-0.05, -1.0], [-0.05, 0.0], [0.05, 0.0], [0.05, -1.0]],
                  "members": [[0, 1], [1, 2], [2, 3]], "kind": "cable", "axial_stiffness": 1e5,
                  "node_mass": [1.0, 0.0, 0.0, 3.0], "node_sets": {"pulleys": [1, 2], "masses": [0, 3]}},
    "cluster": [{"nodes": [0, 1, 2, 3], "prestrain": 1e-4, "friction": 0.2, "name": "rope"}],
    "support": [{"nodes": "pulleys"}, {"nodes": "masses", "fix": ["x"]}],
    "gravity": {"g": [0.0, -9.81]},
    "damping": {"mass": 0.5},
    "analysis": {"type": "dynamic", "wave": "none"},
    "integrator": {"method": "verlet", "t_end": 0.02, "max_steps": 100_000, "backend": "numba"},
    "output": {"every": 50},
}
ANALYZE: dict[str, Any] = {
    "scene": {"name": "an"},
    "structure": {"builder": "prism", "radius": 0.1, "height": 0.15},
}
BASES = {"static": STATIC, "dynamic": DYNAMIC, "devices": DEVICES, "cluster": CLUSTER, "pulleys": PULLEYS,
         "analyze": ANALYZE, "file": None, "sweep": DYNAMIC}

#: replacements by what the docs say the key takes; each knows whether it is invalid there
HOSTILE: dict[str, list[tuple[Any, str]]] = {
    "finite": [(NAN, INVALID), (INF, INVALID), (-INF, INVALID), ("x", INVALID), (True, INVALID), ([], INVALID),
               ({}, INVALID), (1e300, MAYBE), (-1e300, MAYBE), (1e-300, MAYBE), (0.0, MAYBE)],
    "positive": [(0.0, INVALID), (-1.0, INVALID), (NAN, INVALID), (INF, INVALID), ("1", INVALID), (True, INVALID),
                 ([1.0], INVALID), (1e308, MAYBE), (1e-300, MAYBE), (7, MAYBE)],
    "step": [(0.0, INVALID), (NAN, INVALID), (INF, INVALID), ("0.1", INVALID), (True, INVALID), (-0.01, MAYBE),
             (1e300, MAYBE), (5e-324, MAYBE)],
    "count": [(0, INVALID), (-1, INVALID), (0.5, INVALID), ("3", INVALID), (True, INVALID), (NAN, INVALID),
              (10**30, MAYBE), (1, MAYBE)],
    "node": [(-1, INVALID), (99, INVALID), (0.5, INVALID), ("0", INVALID), (True, INVALID), (NAN, INVALID),
             (10**20, INVALID)],
    "kind": [("rope", INVALID), (1, MAYBE), (7, INVALID), ("", INVALID), (True, INVALID), (["bar"], INVALID)],
    "set": [("nosuch", INVALID), (1, MAYBE), (99, INVALID), ("", INVALID), ([], INVALID), (True, INVALID),
            ([0, 0], MAYBE), ([0.5], INVALID)],
    "enum": [("bogus", INVALID), (1, INVALID), ("", INVALID), (True, INVALID), (["static"], INVALID)],
    "name": [("", INVALID), (1, INVALID), ("a/b", MAYBE), ("x" * 300, MAYBE), ("ünïcode", MAYBE)],
    "index_list": [([0, 0], MAYBE), ([99], INVALID), ([-1], INVALID), (["a"], INVALID), ([0.5], INVALID),
                   ([True], INVALID), ([], MAYBE)],
    "nonneg": [(-1.0, INVALID), (NAN, INVALID), (INF, INVALID), ("0.1", INVALID), (True, INVALID), ([0.1], INVALID),
               (0.0, MAYBE), (1e308, MAYBE), (1e-300, MAYBE)],
    "path": [([0, 1], INVALID), ([0, 1, 99], INVALID), ([0, -1, 2], INVALID), ([0, 1, 1], INVALID),
             (["a", 1, 2], INVALID), ([0.5, 1, 2], INVALID), ([True, 1, 2], INVALID), ([], INVALID),
             ([2, 1, 0], MAYBE), ([0, 1, 2, 3], MAYBE), ([0, 1, 2, 0], MAYBE)],
    "schedule": [([], INVALID), ([0.0, NAN], INVALID), ([0.0, INF], INVALID), (["x"], INVALID), ([True], INVALID),
                 (0.5, INVALID), ([0.0, 1.0, 1.0], MAYBE), ([0.0], MAYBE), ([0.0, -1.0, 2.0], MAYBE),
                 ([1.0, 0.0], MAYBE), ([0.0, 1e300], MAYBE)],
    "table": [({"t": [0.0, 1.0]}, INVALID), ({"t": [1.0, 0.0], "value": [1.0, 0.9]}, INVALID),
              ({"t": [0.0, NAN], "value": [1.0, 0.9]}, INVALID), ({"t": [0.0, 1.0], "value": [1.0]}, INVALID),
              ({"t": [0.0, 1.0], "value": [1.0, "x"]}, INVALID), ({"t": [], "value": []}, INVALID),
              ({"t": [0.0, 1.0], "value": [1.0, 0.9], "x": 1}, INVALID), ("fast", INVALID),
              ({"t": [0.0, 1.0], "value": [1.0, -1.0]}, MAYBE), ({"t": [0.0, 1e-300], "value": [1.0, 0.5]}, MAYBE)],
}
#: numbers drawn from a type's whole range, and the docs' rule for a valid one (None: any number may be valid)
RULES: dict[str, tuple[type, Any]] = {
    "finite": (float, math.isfinite), "positive": (float, lambda v: math.isfinite(v) and v > 0),
    "step": (float, lambda v: math.isfinite(v) and v != 0),  # (its sign: the direction)
    "node": (int, lambda v: 0 <= v <= 3), "count": (int, lambda v: v >= 1),  # (nodes: the bases have 3 or 4)
    "nonneg": (float, lambda v: math.isfinite(v) and v >= 0),
}
#: (base, path to a value, what it takes)
TARGETS: list[tuple[str, tuple[Any, ...], str]] = [
    ("static", ("scene", "name"), "name"),
    ("static", ("structure", "nodes", 1, 0), "finite"), ("static", ("structure", "nodes", 2, 1), "finite"),
    ("static", ("structure", "members", 0, 1), "node"), ("static", ("structure", "members", 1, 0), "node"),
    ("static", ("structure", "kind", 0), "kind"), ("static", ("structure", "axial_stiffness", 1), "positive"),
    ("static", ("structure", "node_sets", "apex"), "index_list"),
    ("static", ("support", 0, "nodes"), "set"), ("static", ("load", 0, "nodes"), "set"),
    ("static", ("load", 0, "force", 1), "finite"), ("static", ("controller", "type"), "enum"),
    ("static", ("controller", "step"), "step"), ("static", ("stop", "max_steps"), "count"),
    ("static", ("analysis", "type"), "enum"),
    ("dynamic", ("structure", "nodes", 3, 0), "finite"), ("dynamic", ("structure", "members", 2, 1), "node"),
    ("dynamic", ("structure", "kind", 1), "kind"), ("dynamic", ("structure", "axial_stiffness", 0), "positive"),
    ("dynamic", ("structure", "node_mass", 2), "positive"),
    ("dynamic", ("structure", "member_sets", "middle"), "index_list"),
    ("dynamic", ("laws", "soft", "type"), "enum"), ("dynamic", ("laws", "soft", "yield_strain"), "positive"),
    ("dynamic", ("laws", "soft", "members"), "set"), ("dynamic", ("impact", "nodes"), "set"),
    ("dynamic", ("impact", "v0"), "finite"), ("dynamic", ("integrator", "t_end"), "positive"),
    ("dynamic", ("integrator", "safety"), "positive"), ("dynamic", ("output", "every"), "count"),
    ("static", ("solver", "backend"), "enum"),
    ("devices", ("laws", "tie", "rupture_strain"), "positive"), ("devices", ("laws", "guy", "damping"), "nonneg"),
    ("devices", ("laws", "struts", "bending_stiffness"), "positive"), ("devices", ("laws", "struts", "type"), "enum"),
    ("devices", ("damping", "mass"), "nonneg"), ("devices", ("gravity", "g", 1), "finite"),
    ("devices", ("ground", "stiffness"), "positive"), ("devices", ("ground", "friction"), "nonneg"),
    ("devices", ("ground", "normal", 1), "finite"), ("devices", ("ground", "point", 1), "finite"),
    ("devices", ("actuator", 0, "members"), "set"), ("devices", ("actuator", 0, "rest_length"), "table"),
    ("devices", ("actuator", 0, "rest_length", "value", 1), "positive"),
    ("devices", ("integrator", "backend"), "enum"),
    ("cluster", ("cluster", 0, "nodes"), "path"), ("cluster", ("cluster", 0, "friction"), "nonneg"),
    ("cluster", ("cluster", 0, "name"), "name"), ("cluster", ("controller", "schedule"), "schedule"),
    ("cluster", ("structure", "axial_stiffness", 0), "positive"), ("cluster", ("support", 2, "nodes"), "set"),
    ("pulleys", ("cluster", 0, "friction"), "nonneg"), ("pulleys", ("cluster", 0, "nodes"), "path"),
    ("pulleys", ("cluster", 0, "prestrain"), "finite"), ("pulleys", ("integrator", "method"), "enum"),
    ("pulleys", ("integrator", "backend"), "enum"), ("pulleys", ("structure", "node_mass", 3), "positive"),
    ("pulleys", ("damping", "mass"), "nonneg"), ("pulleys", ("structure", "axial_stiffness"), "positive"),
    ("analyze", ("structure", "builder"), "enum"), ("analyze", ("structure", "radius"), "positive"),
    ("analyze", ("structure", "height"), "positive"),
]
#: required keys whose removal the docs say is an error
REQUIRED = {"static": [("structure", "members"), ("structure", "nodes"), ("load", 0, "force"), ("scene",)],
            "dynamic": [("impact", "v0"), ("structure", "axial_stiffness"), ("laws", "soft", "yield_strain")],
            "devices": [("ground", "stiffness"), ("laws", "tie", "rupture_strain"),
                        ("laws", "struts", "bending_stiffness"), ("actuator", 0, "members"), ("ground", "normal")],
            "cluster": [("cluster", 0, "nodes")],
            "pulleys": [("cluster", 0, "nodes"), ("integrator", "t_end")],
            "analyze": [("structure",)]}
#: sweeps of the dynamic scene: (--set, more options, verdict)
SWEEPS: list[tuple[str, tuple[str, ...], str]] = [
    ("impact.v0=nan,1", (), INVALID), ("impact.v0=abc", (), INVALID), ("impact.v0=", (), INVALID),
    ("impact.v0=1,1", (), INVALID), ("impact.v0=1,1.0", (), INVALID), ("impact.v0=1e400", (), INVALID),
    ("integrator.t_end=-1,0.1", (), INVALID), ("integrator.t_end=0", (), INVALID),
    ("nosuch.key=1,2", (), INVALID), ("impact=1,2", (), INVALID), ("impact.v0.x=1", (), INVALID),
    ("impact.nodes=nosuch", (), INVALID), ("integrator.safety=2", (), INVALID),
    ("impact.v0=" + ",".join(str(1 + i) for i in range(10_001)), (), INVALID),
    ("impact.v0=1,2", ("--workers", "0"), INVALID), ("impact.v0=1,2", ("--workers", "-1"), INVALID),
    ("impact.v0=1,2", ("--threads-per-worker", "0"), INVALID), ("impact.v0=1,2", ("--memory-limit", "lots"), INVALID),
    ("impact.v0=1,2", ("--workers", "100"), INVALID), ("impact.v0=1,2", ("--plot", "nosuch_value"), INVALID),
    ("impact.v0=0.5,1.5", ("--workers", "1"), MAYBE),
]
#: damaged structure files: (point or cell field, value, verdict)
FILE_DAMAGE: list[tuple[str, Any, str]] = [
    ("points", NAN, INVALID), ("points", INF, INVALID), ("kind", 7, INVALID), ("kind", -1, INVALID),
    ("axial_stiffness", -1.0, INVALID), ("axial_stiffness", NAN, INVALID), ("axial_stiffness", 0.0, INVALID),
    ("node_mass", -1.0, INVALID), ("node_mass", NAN, INVALID), ("none", None, MAYBE), ("truncated", None, INVALID),
]


@dataclass(frozen=True)
class Case:
    base: str
    mutations: tuple[tuple[Any, ...], ...]  # (what, where, value) each
    verdict: str
    field: str  # the key an invalid value sits at ("" where no single key is to blame)


def _get(tree: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        tree = tree[p]
    return tree


def _apply(scene: dict[str, Any], mutation: tuple[Any, ...]) -> None:
    what, path, value = mutation
    parent = _get(scene, path[:-1]) if path else scene
    if what == "set":
        parent[path[-1]] = value
    elif what == "drop":
        del parent[path[-1]]
    elif what == "extra":  # a key in the table at ``path`` (the scene's top level for ())
        _get(scene, path)[value] = 1.0
    elif what == "duplicate":
        s = scene["structure"]
        s["members"].append(list(s["members"][0]))
        for key in ("kind", "axial_stiffness"):
            if isinstance(s.get(key), list):
                s[key].append(s[key][0])


# ---------------------------------------------------------------------------- TOML out
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _table_lines(name: str, table: dict[str, Any]) -> Iterator[str]:
    """``[name]`` with its plain keys, then its sub-tables ``[name.key]`` (inline tables stay inline only for sets:
    node_sets, member_sets)."""
    yield f"[{name}]"
    subs = []
    for k, v in table.items():
        if isinstance(v, dict) and k not in ("node_sets", "member_sets"):
            subs.append((k, v))
        else:
            yield f"{json.dumps(str(k))} = {_toml_value(v)}"
    for k, v in subs:
        yield from _table_lines(f"{name}.{json.dumps(str(k))}", v)


def to_toml(scene: dict[str, Any]) -> str:
    out: list[str] = []  # plain keys of the top level first: after a table header they would belong to it
    scene = {**{k: v for k, v in scene.items() if not isinstance(v, dict) and not _is_table_list(v)},
             **{k: v for k, v in scene.items() if isinstance(v, dict) or _is_table_list(v)}}
    for name, v in scene.items():
        if _is_table_list(v):
            for t in v:
                out.append(f"[[{name}]]")
                out += [f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in t.items()]
        elif isinstance(v, dict):
            out += list(_table_lines(name, v))
        else:
            out.append(f"{json.dumps(str(name))} = {_toml_value(v)}")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------- cases
def strategy() -> Any:
    """Hypothesis's strategy of cases."""
    from hypothesis import strategies as st

    def drawn(t: tuple[str, tuple[Any, ...], str]) -> Any:
        """A number drawn from the whole range of its type, judged by the docs' rule for the key."""
        base, path, domain = t
        rule = RULES.get(domain)
        if rule is None:
            return st.nothing()
        kind, ok = rule
        # (whole numbers up to 10⁴: a valid count above makes a long run, not a hostile one; 10³⁰ is sampled above)
        numbers = st.floats(allow_nan=True, allow_infinity=True) if kind is float else st.integers(-10**12, 10**4)
        return numbers.map(lambda v: (base, ("set", path, v), MAYBE if ok(v) else INVALID,
                                      "" if ok(v) else str(path[-1])))

    def replacement(t: tuple[str, tuple[Any, ...], str]) -> Any:
        base, path, domain = t
        return st.sampled_from(HOSTILE[domain]).map(
            lambda hv: (base, ("set", path, hv[0]), hv[1], str(path[-1]) if hv[1] == INVALID else ""))

    value = st.one_of(st.sampled_from(TARGETS).flatmap(replacement), st.sampled_from(TARGETS).flatmap(drawn))
    extra = st.tuples(st.sampled_from(["static", "dynamic", "devices", "cluster", "pulleys", "analyze"]),
                      st.sampled_from(["structure", "scene", "x"]),
                      st.sampled_from(["bogus_key", "Nodes", ""])).map(
        lambda t: (t[0], ("extra", (t[1],) if t[1] != "x" else (), t[2]), INVALID, t[2]))
    drop = st.sampled_from([(b, p) for b, ps in REQUIRED.items() for p in ps]).map(
        lambda bp: (bp[0], ("drop", bp[1], None), INVALID, str(bp[1][-1])))
    dup = st.sampled_from(["static", "dynamic"]).map(lambda b: (b, ("duplicate", (), None), INVALID, "members"))
    one = st.one_of(value, value, value, extra, drop, dup)
    scene_case = st.lists(one, min_size=1, max_size=2, unique_by=lambda m: repr(m[1][1])).filter(
        lambda ms: len({m[0] for m in ms}) == 1).map(
        lambda ms: Case(ms[0][0], tuple(m[1] for m in ms), INVALID if any(m[2] == INVALID for m in ms) else MAYBE,
                        next((m[3] for m in ms if m[2] == INVALID), "")))
    file_case = st.sampled_from(FILE_DAMAGE).map(
        lambda d: Case("file", (("file", d[0], d[1]),), d[2], "" if d[0] in ("none", "truncated") else d[0]))
    sweep_case = st.sampled_from(SWEEPS).map(lambda w: Case("sweep", (("sweep", w[0], w[1]),), w[2], ""))
    return st.one_of(scene_case, scene_case, scene_case, scene_case, scene_case, scene_case, file_case, sweep_case)


def _damaged_file(folder: Path, field: str, value: Any) -> Path:
    """The static scene's structure as a VTU, damaged in ``field``."""
    import meshio
    import numpy as np

    import tensfem as tf
    from tensfem.formats.structure_file import structure_from_arrays

    s = STATIC["structure"]
    st = structure_from_arrays(s["nodes"], s["members"], s["kind"], where="hostile",
                               axial_stiffness=s["axial_stiffness"], node_mass=[1.0, 1.0, 1.0],
                               node_sets=s["node_sets"])
    path = folder / "s.vtu"
    tf.write_structure(st, path)
    if field == "truncated":
        path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
        return path
    if field == "none":
        return path
    mesh = meshio.read(path)
    if field == "points":
        mesh.points = mesh.points.copy()
        mesh.points[1, 0] = value
    elif field in mesh.point_data:
        mesh.point_data[field] = np.full_like(mesh.point_data[field], value)
    else:
        mesh.cell_data[field] = [np.full_like(a, value) for a in mesh.cell_data[field]]
    meshio.write(path, mesh)
    return path


def _scene_text(case: Case, folder: Path) -> tuple[str, list[str]]:
    """(the scene's text, the command line after ``--quiet``, with SCENE and OUT for the scene and the folder)."""
    if case.base == "file":
        _, field, value = case.mutations[0]
        _damaged_file(folder, field, value)
        scene = copy.deepcopy(STATIC)
        scene["structure"] = {"file": "s.vtu", "dim": 2}  # its node sets come with the file
        return to_toml(scene), ["run", "SCENE", "--out", "OUT", "--no-plots"]
    if case.base == "sweep":
        _, setting, more = case.mutations[0]
        return to_toml(DYNAMIC), ["sweep", "SCENE", "--set", setting, *more, "--out", "OUT"]
    scene = copy.deepcopy(BASES[case.base])
    for m in case.mutations:
        with contextlib.suppress(KeyError, IndexError, TypeError):  # a second mutation on what the first removed
            _apply(scene, m)
    return to_toml(scene), ["analyze" if case.base == "analyze" else "run", "SCENE", "--out", "OUT", "--no-plots"]


# ---------------------------------------------------------------------------- running
class _Budget(BaseException):
    """The case ran past its time budget (raised by the alarm; no ``except Exception`` catches it)."""


def _alarm(signum: int, frame: Any) -> None:
    raise _Budget


@dataclass(frozen=True)
class Outcome:
    case: Case
    outcome: str
    code: int | None
    message: str
    seconds: float

    @property
    def defect(self) -> bool:
        return self.outcome not in ("accepted", "refused", "stopped")


def run_case(case: Case, budget: float = 20.0) -> Outcome:
    from tensfem import interrupt
    from tensfem.cli import main

    with tempfile.TemporaryDirectory(prefix="tensfem-hostile-") as tmp:
        folder = Path(tmp)
        text, tail = _scene_text(case, folder)
        (folder / "scene.toml").write_text(text, encoding="utf-8")
        where = {"SCENE": str(folder / "scene.toml"), "OUT": str(folder / "o")}
        argv = ["--quiet", *(where.get(a, a) for a in tail)]
        err, out, code, escaped = io.StringIO(), io.StringIO(), None, ""
        old = signal.signal(signal.SIGALRM, _alarm)
        t0 = time.perf_counter()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), \
                warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            signal.setitimer(signal.ITIMER_REAL, budget)
            try:
                code = main(argv)
            except _Budget:
                escaped = "budget"
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
            except BaseException as exc:  # an escaped exception is what the campaign looks for
                escaped = f"{type(exc).__name__}: {exc}"
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, old)
        seconds = time.perf_counter() - t0
        interrupt._abandoned.clear()  # an abandoned dense call (past budget) must not end a later case's process
        numeric = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    message = err.getvalue().strip()
    if code == 3 and not message:  # a run that stopped says so in its status line, on standard output
        message = out.getvalue().strip().split("\n", 1)[0]
    return Outcome(case, _classify(case, code, escaped, message, numeric), code, escaped or message, seconds)


def _classify(case: Case, code: int | None, escaped: str, message: str, numeric: list[str]) -> str:
    if escaped == "budget":
        return "past budget"
    if escaped or code == 1 or "Traceback" in message:
        return "traceback"
    if code == 0 and case.verdict == INVALID:
        return "silent accept"
    if code in (2, 3) and len(message.splitlines()) != 1:
        return "not one line"
    if numeric:
        return "numpy warning"
    return {0: "accepted", 2: "refused", 3: "stopped"}.get(code or 0, f"exit {code}")


def campaign(n: int, budget: float = 20.0, progress: bool = False) -> list[Outcome]:
    """``n`` cases drawn by Hypothesis (derandomised: the same cases every time), each run and classified
    (``progress``: a line on standard error every 500 cases)."""
    from hypothesis import HealthCheck, given, settings

    results: list[Outcome] = []

    @settings(max_examples=n, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(strategy())
    def draw(case: Case) -> None:
        results.append(run_case(case, budget))
        if progress and len(results) % 500 == 0:
            bad = sum(o.defect for o in results)
            print(f"hostile: {len(results)} of {n} cases, {bad} defects", file=sys.stderr, flush=True)

    draw()
    return results


def named(o: Outcome) -> bool:
    """Whether a refusal names the field its invalid value sits at."""
    return not o.case.field or o.case.field.lower() in o.message.lower()


def report(results: list[Outcome], budget: float) -> str:
    from tensfem.reports.markdown import footer, md_table

    by = Counter(o.outcome for o in results)
    per = Counter((o.case.base, o.outcome) for o in results)
    bases = sorted({o.case.base for o in results})
    outcomes = sorted(by, key=lambda k: (k not in ("accepted", "refused", "stopped"), k))
    refusals = [o for o in results if o.outcome == "refused" and o.case.verdict == INVALID]
    defects = [o for o in results if o.defect]
    md = ["# Reliability: the hostile-input campaign\n",
          "Generated by `python scripts/hostile.py`; every number below comes from that run. "
          + __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip().replace("\n", " ") + "\n",
          f"{len(results)} cases, each with a budget of {budget:g} s; {len(defects)} defects "
          f"({sum(not o.defect for o in results) / max(len(results), 1):.2%} clean); the longest case took "
          f"{max((o.seconds for o in results), default=0.0):.2f} s.\n",
          md_table(["outcome", *bases, "all"], [[k, *(per[(b, k)] for b in bases), by[k]] for k in outcomes]),
          f"\nOf the {len(refusals)} refusals of invalid input, {sum(named(o) for o in refusals)} name the key the "
          "bad value sits at in their line (the others name its table or what it broke, e.g. a set of nodes).\n"]
    if defects:
        md += ["\n## Defects (the first 30)\n",
               md_table(["base", "mutations", "outcome", "message"],
                        [[o.case.base, repr(o.case.mutations)[:120], o.outcome, o.message[:160].replace("|", "/")]
                         for o in defects[:30]])]
    md += ["\nSome refusals, one per kind of case:\n",
           md_table(["base", "mutations", "line"],
                    [[o.case.base, repr(o.case.mutations)[:100], o.message[:200].replace("|", "/")]
                     for o in _samples(refusals)]),
           "\n", footer()]
    return "\n".join(md)


def _samples(refusals: list[Outcome]) -> list[Outcome]:
    seen, out = set(), []
    for o in refusals:
        key = (o.case.base, o.case.mutations[0][0], o.case.field)
        if key not in seen:
            seen.add(key)
            out.append(o)
    return out[:25]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=10_000, help="how many cases Hypothesis draws (default 10000)")
    ap.add_argument("--budget", type=float, default=20.0, help="seconds each case may take (default 20)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "reliability.md"), help="the report (docs/reliability.md)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    a = ap.parse_args()
    results = campaign(a.cases, a.budget, progress=not a.quiet)
    from tensfem.formats.files import write_text

    write_text(a.out, report(results, a.budget))
    bad = sum(o.defect for o in results)
    print(f"{len(results)} cases, {bad} defects; wrote {a.out}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
