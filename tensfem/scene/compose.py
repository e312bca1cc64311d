"""Build: a validated :class:`~tensfem.scene.model.Scene` → the structure (laws assigned, supports applied) and the
problem its analysis solves — a :class:`DynamicSetup` (model, initial state, integrator settings) or a
:class:`StaticSetup` (static problem, controller, events, stop rules).

Set names are resolved here, against the structure that was built; an unknown name is a
:class:`~tensfem.scene.model.SceneError` naming the table, the key and the sets that exist.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..dynamics import Damping, Ground, Striker, TrussModel
from ..dynamics.drives import Actuator, Factor, Motion, Sine, Table, TimedLoad, Twice
from ..dynamics.events import CableSlack as DynCableSlack
from ..dynamics.events import (
    DynamicEvent,
    KineticEnergyBelow,
    NodeDisplacementReaches,
)
from ..dynamics.events import MemberForceReaches as DynMemberForceReaches
from ..errors import ValidationError
from ..formats.structure_file import read_structure, structure_from_arrays
from ..laws import MemberLaw
from ..loading import axes_of, node_indices, vector
from ..selfstress import prestressed
from ..statics import (
    ArcLength,
    CableSlack,
    Controller,
    DisplacementControl,
    DisplacementReaches,
    Event,
    LoadControl,
    LoadFactorReaches,
    MemberForceReaches,
    ReactionReaches,
    StaticProblem,
    settled,
)
from ..structure import Structure
from .model import AXES, Scene
from .registry import BUILDERS, Built, build_law

__all__ = ["Composed", "DynamicSetup", "StaticSetup", "compose", "dynamic_setup", "scene_loads", "static_setup"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Composed:
    """The built structure of a scene (laws assigned, supports applied), with the builder's extras."""

    scene: Scene
    built: Built
    structure: Structure
    laws: Mapping[str, MemberLaw]

    @property
    def wave(self) -> str:
        """The dynamic wave analysis: the scene's, or the builder's default."""
        w = self.scene.analysis["wave"]
        if w != "auto":
            return str(w)
        st = self.scene.structure
        return BUILDERS[st["builder"]].wave if st["source"] == "builder" else "none"

    @property
    def report(self) -> str:
        """The static report: the scene's, or the builder's default. The prism's study report needs the prism
        compressed by its pattern; a prism scene loaded or actuated otherwise gets the path report."""
        r = self.scene.analysis["report"]
        if r != "auto":
            return str(r)
        st = self.scene.structure
        if st["source"] != "builder":
            return "path"
        own = BUILDERS[st["builder"]].report
        if own == "prism" and not any(p.get("pattern") == "compression" for p in self.scene.prescribed):
            return "path"
        return own

    def nodes(self, ref: Any, key: str) -> IntArray:
        """Node indices of a set name, an index or a list of indices (a SceneError naming ``key`` otherwise)."""
        return _resolve(self.scene, self.structure, ref, key, "node")

    def members(self, ref: Any, key: str) -> IntArray:
        return _resolve(self.scene, self.structure, ref, key, "member")


def _resolve(scene: Scene, s: Structure, ref: Any, key: str, what: str) -> IntArray:
    if what == "node":
        return _scene_error(scene, node_indices, s, ref, key)
    if isinstance(ref, str):
        try:
            return s.member_set(ref)
        except ValidationError as exc:
            raise scene.error(key, exc.problem) from None
    idx = np.atleast_1d(np.asarray(ref, dtype=np.int64))
    bad = idx[(idx < 0) | (idx >= s.n_members)]
    if bad.size:
        raise scene.error(key, f"member index {int(bad[0])} out of range 0..{s.n_members - 1}")
    return idx


def _scene_error(scene: Scene, fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
    """``fn(*args, field=key)`` of :mod:`tensfem.loading`, its error as the scene's (file, table and key)."""
    try:
        return fn(*args, **kw)
    except ValidationError as exc:
        raise scene.error(exc.where, exc.problem) from None


def _axes(scene: Scene, names: Any, dim: int, key: str) -> IntArray:
    return _scene_error(scene, axes_of, names, dim, key)  # type: ignore[no-any-return]


def _vector(scene: Scene, v: Any, dim: int, key: str, pad: bool = False) -> FloatArray:
    return _scene_error(scene, vector, v, dim, key, pad=pad)  # type: ignore[no-any-return]


# ---------------------------------------------------------------------------- structure
def _laws(scene: Scene, override: Mapping[str, Mapping[str, Any]]) -> dict[str, MemberLaw]:
    out = {}
    for name, table in scene.laws.items():
        try:
            out[name] = build_law(override.get(name, table))
        except ValidationError as exc:
            raise scene.error(f"[laws.{name}]", str(exc)) from None
    return out


def _inline(scene: Scene) -> Structure:
    st = dict(scene.structure)
    fields: dict[str, Any] = {k: st[k] for k in ("axial_stiffness", "rest_length", "prestrain", "prestress")
                              if k in st}
    if "youngs_modulus" in st or "area" in st:
        if "axial_stiffness" in st or not ("youngs_modulus" in st and "area" in st):
            raise scene.error("[structure]", "give axial_stiffness, or youngs_modulus and area")
        fields["axial_stiffness"] = np.asarray(st["youngs_modulus"], float) * np.asarray(st["area"], float)
    if "axial_stiffness" not in fields:
        raise scene.error("[structure] axial_stiffness", "required key is missing (or youngs_modulus and area)")
    try:
        return structure_from_arrays(st["nodes"], st["members"], st["kind"], node_mass=st["node_mass"],
                                     node_sets=st["node_sets"], member_sets=st["member_sets"],
                                     where=f"{scene.source}: [structure]",
                                     allow_duplicate_members=st["allow_duplicate_members"], **fields)
    except ValidationError as exc:  # its field already names the scene and the table: not twice
        where = f"{scene.source}: [structure]"
        raise scene.error(f"[structure] {exc.where.removeprefix(where).lstrip(': ')}".rstrip(), exc.problem) from None
    except (TypeError, ValueError) as exc:
        raise scene.error("[structure]", str(exc)) from None


def _build(scene: Scene, laws: Mapping[str, MemberLaw]) -> Built:
    st = scene.structure
    if st["source"] == "builder":
        spec = BUILDERS[st["builder"]]
        try:
            return spec.build({k: v for k, v in st.items() if k not in ("source", "builder", "feasible_prestress")},
                              laws)
        except ValidationError as exc:
            raise scene.error(f"[structure] ({st['builder']})", str(exc)) from None
    if st["source"] == "file":
        p = Path(st["file"])
        path = p if p.is_absolute() else scene.folder / p
        try:
            return Built(read_structure(path, dim=st.get("dim"),
                                        allow_duplicate_members=st["allow_duplicate_members"]))
        except ValidationError as exc:
            raise scene.error("[structure] file", str(exc)) from None
    return Built(_inline(scene))


def compose(scene: Scene, override: Mapping[str, Mapping[str, Any]] | None = None) -> Composed:
    """Build the scene's structure; ``override`` replaces [laws.NAME] tables (the compare alternatives)."""
    laws = _laws(scene, override or {})
    built = _build(scene, laws)
    s = built.structure
    comp = Composed(scene, built, s, laws)
    for name, table in scene.laws.items():
        if "members" in table:
            s = s.with_law(laws[name], comp.members(table["members"], f"[laws.{name}] members"))
    for i, cl in enumerate(scene.sections.get("cluster", ())):
        s = _cluster(scene, s, i, cl)
    fixed = s.fixed.copy()
    for i, sup in enumerate(scene.supports):
        key = f"[[support]] #{i + 1}"
        idx = _resolve(scene, s, sup["nodes"], f"{key} nodes", "node")
        axes = _axes(scene, sup.get("fix", AXES[:s.dim]), s.dim, f"{key} fix")
        fixed[np.ix_(idx, axes)] = True
    if scene.supports:
        s = s.replace(fixed=fixed)
    for i, sk in enumerate(scene.sections.get("striker", ())):  # a striker is one more node, of its mass
        s = _striker_body(scene, s, i, sk)
    ps = scene.structure.get("feasible_prestress")
    if ps:  # a feasible self-stress of the supported structure, scaled to the target
        try:
            s = prestressed(s, cable_prestrain=ps.get("cable_prestrain"), cable_force=ps.get("cable_force"))
        except ValidationError as exc:
            raise scene.error("[structure] prestress", exc.problem) from None
    return Composed(scene, built, s, laws)


def _cluster(scene: Scene, s: Structure, i: int, cl: Mapping[str, Any]) -> Structure:
    """The structure with the [[cluster]] table's clustered cable (its segments' member set: ``name``, default
    ``cluster_<i>``)."""
    try:
        return s.with_cluster(cl["nodes"], axial_stiffness=cl.get("axial_stiffness"),
                              rest_length=cl.get("rest_length"), prestrain=cl.get("prestrain"), name=cl.get("name"),
                              friction=cl.get("friction", 0.0))
    except ValidationError as exc:
        raise scene.error(f"[[cluster]] #{i + 1}", exc.problem) from None


def striker_name(i: int) -> str:
    """The node set of the i-th [[striker]] (0-based): "striker", "striker_2", …"""
    return "striker" if i == 0 else f"striker_{i + 1}"


def _striker_face(scene: Scene, s: Structure, i: int, sk: Mapping[str, Any]) -> FloatArray:
    """The face's unit normal (towards the struck nodes): the scene's, or the direction of v0."""
    key = f"[[striker]] #{i + 1}"
    n = _vector(scene, sk.get("normal", sk["v0"]), s.dim, f"{key} {'normal' if 'normal' in sk else 'v0'}", pad=True)
    if not np.linalg.norm(n) > 0:
        raise scene.error(f"{key} normal", "must not be zero (nor v0, when normal is left out)")
    return n / np.linalg.norm(n)


def _striker_body(scene: Scene, s: Structure, i: int, sk: Mapping[str, Any]) -> Structure:
    """The structure with the striker's node, placed ``gap`` behind the struck node nearest it along its face's
    normal (a sphere: its surface that far from that node)."""
    from ..dynamics.devices import with_striker

    key = f"[[striker]] #{i + 1}"
    idx = _resolve(scene, s, sk["nodes"], f"{key} nodes", "node")
    n = _striker_face(scene, s, i, sk)
    proj = s.nodes[idx] @ n
    near = s.nodes[idx[int(np.argmin(proj))]]
    back = sk["gap"] + (sk["radius"] if sk["face"] == "sphere" else 0.0)
    try:
        return with_striker(s, sk["mass"], near - back * n, name=striker_name(i))
    except ValidationError as exc:
        raise scene.error(key, exc.problem) from None


def _strikers(c: Composed) -> list[Striker]:
    s = c.structure
    out = []
    for i, sk in enumerate(c.scene.sections.get("striker", ())):
        key = f"[[striker]] #{i + 1}"
        out.append(Striker(int(s.node_set(striker_name(i))[0]), c.nodes(sk["nodes"], f"{key} nodes"),
                           sk["stiffness"], _striker_face(c.scene, s, i, sk), sk["face"], sk.get("radius", 0.0)))
    return out


# ---------------------------------------------------------------------------- dynamics
@dataclass(frozen=True)
class DynamicSetup:
    model: TrussModel
    x0: FloatArray
    v0: FloatArray
    integrator: Mapping[str, Any]
    events: tuple[DynamicEvent, ...] = ()


def _need(c: Composed, key: str, e: Mapping[str, Any], names: Sequence[str]) -> None:
    """The keys an [[event]] table's type requires (static and dynamic events alike)."""
    for n in names:
        if n not in e:
            raise c.scene.error(f"{key} {n}", f"required for type = {e['type']!r}")


def _dynamic_event(c: Composed, i: int, e: Mapping[str, Any]) -> list[DynamicEvent]:
    """One [[event]] table of a dynamic scene: its events (one per member of a member set)."""
    key = f"[[event]] #{i + 1}"
    kind = e["type"]
    _need(c, key, e, {"cable_slack": ("member",), "cable_taut": ("member",), "member_force": ("member", "value"),
                      "displacement": ("nodes", "axis", "value"), "kinetic_energy": ("value",)}[kind])
    common = {"terminal": e["terminal"], "name": e["name"]}
    if kind == "kinetic_energy":
        if not e["value"] > 0:
            raise c.scene.error(f"{key} value", f"must be a positive energy [J], got {e['value']!r}")
        return [KineticEnergyBelow(e["value"], **common)]
    if kind == "displacement":
        axis = int(_axes(c.scene, [e["axis"]], c.structure.dim, f"{key} axis")[0])
        return [NodeDisplacementReaches(_one_node(c, e["nodes"], f"{key} nodes"), axis, e["value"],
                                        direction=e["direction"], **common)]
    ms = c.members(e["member"], f"{key} member")
    one = {**common, "name": e["name"] if ms.size == 1 else ""}
    if kind == "member_force":
        return [DynMemberForceReaches(int(m), e["value"], direction=e["direction"], **one) for m in ms]
    return [DynCableSlack(int(m), direction=-1 if kind == "cable_slack" else 1, **one) for m in ms]


def _per_node(c: Composed, table: Mapping[str, Any], key: str, name: str) -> FloatArray:
    """An (n_nodes, dim) array holding the table's vector ``name`` (a force, a displacement) on its ``nodes``."""
    s = c.structure
    out = np.zeros((s.n_nodes, s.dim))
    out[c.nodes(table["nodes"], f"{key} nodes")] += _vector(c.scene, table[name], s.dim, f"{key} {name}")
    return out


def _load(c: Composed, i: int, ld: Mapping[str, Any]) -> FloatArray:
    return _per_node(c, ld, f"[[load]] #{i + 1}", "force")


def _loads(c: Composed, dead: bool | None = None) -> FloatArray:
    """The constant [[load]] tables (only those with ``dead`` = that value, unless None) as an (n_nodes, dim)
    array of forces per node."""
    s = c.structure
    f = np.zeros((s.n_nodes, s.dim))
    for i, ld in enumerate(c.scene.loads):
        if (dead is not None and ld["dead"] != dead) or "history" in ld or "sine" in ld:
            continue
        f += _load(c, i, ld)
    return f


def scene_loads(c: Composed) -> FloatArray:
    """The scene's constant [[load]] tables (dead or not) as an (n_nodes, dim) array of forces per node [N]."""
    return _loads(c)


def _factor(c: Composed, table: Mapping[str, Any], key: str) -> Factor:
    t = table.get("history", table.get("rest_length"))
    try:
        return Table(t["t"], t["value"]) if t is not None else Sine(**table["sine"])
    except ValidationError as exc:
        raise c.scene.error(key, exc.problem) from None


def _motion(c: Composed, i: int, mo: Mapping[str, Any]) -> Motion:
    """A dynamic [[prescribed]] table: its displacement pattern times its factor, or its acceleration pattern
    times the factor integrated twice from rest (base excitation by an acceleration record)."""
    key = f"[[prescribed]] #{i + 1}"
    factor = _factor(c, mo, key)
    name = "acceleration" if "acceleration" in mo else "displacement"
    pattern = _per_node(c, mo, key, name)
    if not np.any(pattern != 0):
        raise c.scene.error(f"{key} {name}", "must not be zero on every node it names")
    return Motion(pattern, Twice(factor) if name == "acceleration" else factor)  # type: ignore[arg-type]


def _drives(c: Composed) -> tuple[list[TimedLoad], list[Actuator]]:
    """The [[load]] tables with a history or a sine, and the dynamic [[actuator]] tables."""
    timed = [TimedLoad(_load(c, i, ld), _factor(c, ld, f"[[load]] #{i + 1}")) for i, ld in enumerate(c.scene.loads)
             if "history" in ld or "sine" in ld]
    acts = [Actuator(c.members(a["members"], f"[[actuator]] #{i + 1} members"),
                     _factor(c, a, f"[[actuator]] #{i + 1}")) for i, a in enumerate(c.scene.sections["actuator"])]
    return timed, acts


def _gravity(c: Composed) -> FloatArray | None:
    g = c.scene.sections.get("gravity")
    return _vector(c.scene, g["g"], c.structure.dim, "[gravity] g", pad=True) if g else None


def _damping(c: Composed) -> Damping | None:
    """[damping] and the dashpots of the [laws.NAME] tables with ``damping`` (on the members that follow the law)."""
    s = c.structure
    dash = np.zeros(s.n_members)
    for name, table in c.scene.laws.items():
        if table["damping"] > 0:
            law = c.laws[name]
            dash[np.array([s.laws[j] is law for j in s.law], dtype=bool)] = table["damping"]
    d = c.scene.sections.get("damping") or {}
    damping = Damping(mass=float(d.get("mass", 0.0)), stiffness=float(d.get("stiffness", 0.0)), members=dash)
    return damping if damping.active else None


def _ground(c: Composed) -> Ground | None:
    g = c.scene.sections.get("ground")
    if not g:
        return None
    dim = c.structure.dim
    try:
        return Ground(_vector(c.scene, g["point"], dim, "[ground] point", pad=True),
                      _vector(c.scene, g["normal"], dim, "[ground] normal", pad=True), g["stiffness"], g["friction"],
                      g["regularization"])
    except ValidationError as exc:
        raise c.scene.error(f"[ground] {exc.field.removeprefix('Ground').lstrip('.')}", exc.problem) from None


def dynamic_setup(c: Composed) -> DynamicSetup:
    s = c.structure
    x0 = c.built.x0 if c.built.x0 is not None else s.nodes.copy()
    v0 = np.zeros((s.n_nodes, s.dim))
    for i, imp in enumerate(c.scene.impacts):
        key = "[impact]" if len(c.scene.impacts) == 1 else f"[[impact]] #{i + 1}"
        d = _vector(c.scene, imp["direction"], s.dim, f"{key} direction", pad=True)
        if not np.linalg.norm(d) > 0:
            raise c.scene.error(f"{key} direction", "must not be zero")
        d = d / np.linalg.norm(d)
        v0[c.nodes(imp["nodes"], f"{key} nodes")] += imp["v0"] * d
        if imp["mode"] == "double":
            v0[c.nodes(imp["opposite"], f"{key} opposite")] -= imp["v0"] * d
    dead = _loads(c, dead=True)
    if c.built.external_force is not None:
        dead = dead + c.built.external_force
    gravity = _gravity(c)
    timed, actuators = _drives(c)
    motions = [_motion(c, i, mo) for i, mo in enumerate(c.scene.prescribed)]
    strikers = _strikers(c)
    for i, (sk, table) in enumerate(zip(strikers, c.scene.sections.get("striker", ()), strict=True)):
        v0[sk.node] = _vector(c.scene, table["v0"], s.dim, f"[[striker]] #{i + 1} v0", pad=True)
    try:
        model = TrussModel(s, dead + _loads(c, dead=False), damping=_damping(c), gravity=gravity, ground=_ground(c),
                           timed_loads=timed, actuators=actuators, strikers=strikers, motions=motions)
    except ValidationError as exc:
        raise c.scene.error("[structure]", str(exc)) from None
    for name in c.scene.output["histories"]:  # before the run: a set that names no node has no history
        if c.nodes(name, "[output] histories").size == 0:
            raise c.scene.error("[output] histories", f"the node set {name!r} is empty")
    if c.scene.integrator["initial"] == "static":
        x0 = settled(s, dead, gravity, x0)
    events = tuple(ev for i, e in enumerate(c.scene.sections.get("event", ())) for ev in _dynamic_event(c, i, e))
    return DynamicSetup(model, x0, v0, c.scene.integrator, events)


# ---------------------------------------------------------------------------- statics
@dataclass(frozen=True)
class StaticSetup:
    problem: StaticProblem
    controller: Controller
    events: tuple[Event, ...]
    lam_max: float | None
    max_steps: int
    solver: Mapping[str, Any] = field(default_factory=dict)


def _one_node(c: Composed, ref: Any, key: str) -> int:
    idx = c.nodes(ref, key)
    if idx.size != 1:
        raise c.scene.error(key, f"must name exactly one node, got {idx.size}")
    return int(idx[0])


def _patterns(c: Composed) -> tuple[FloatArray, FloatArray]:
    s, scene = c.structure, c.scene
    load = _loads(c, dead=False)
    pres = np.zeros((s.n_nodes, s.dim))
    for i, p in enumerate(scene.prescribed):
        key = f"[[prescribed]] #{i + 1}"
        if "pattern" in p:
            if p["pattern"] not in c.built.patterns:
                raise scene.error(f"{key} pattern", f"unknown pattern {p['pattern']!r}; the builder has "
                                                    f"{', '.join(c.built.patterns) or 'none'}")
            kind, arr = c.built.patterns[p["pattern"]]
            (pres if kind == "prescribed" else load)[...] += arr
        else:
            pres += _per_node(c, p, key, "displacement")
    return load, pres


def _controller(c: Composed) -> Controller:
    t = c.scene.controller
    common = {k: t[k] for k in ("step", "min_step", "max_step", "target_iterations", "max_iterations") if k in t}
    if t["type"] == "load":
        return LoadControl(**common)
    if t["type"] == "displacement":
        return DisplacementControl(**common, node=_one_node(c, t["node"], "[controller] node"), axis=t["axis"])
    return ArcLength(**common, variant=t["variant"], psi=t["psi"])


def _event(c: Composed, i: int, e: Mapping[str, Any]) -> list[Event]:
    key = f"[[event]] #{i + 1}"
    common = {"terminal": e["terminal"], "direction": e["direction"], "name": e["name"]}

    def need(*names: str) -> None:
        _need(c, key, e, names)

    kind = e["type"]
    if kind == "load_factor":
        need("value")
        return [LoadFactorReaches(e["value"], **common)]
    if kind in ("cable_slack", "member_force"):
        need("member", *(("value",) if kind == "member_force" else ()))
        ms = c.members(e["member"], f"{key} member")
        if kind == "cable_slack":
            return [CableSlack(int(m), terminal=e["terminal"], name=e["name"] if ms.size == 1 else "") for m in ms]
        return [MemberForceReaches(int(m), e["value"], **common) for m in ms]
    need("nodes", "axis", "value")
    axis = _axes(c.scene, [e["axis"]], c.structure.dim, f"{key} axis")[0]
    if kind == "reaction":
        return [ReactionReaches(tuple(int(n) for n in c.nodes(e["nodes"], f"{key} nodes")), axis, e["value"],
                                **common)]
    return [DisplacementReaches(_one_node(c, e["nodes"], f"{key} nodes"), axis, e["value"], **common)]


def _actuation(c: Composed) -> FloatArray | None:
    """The [[actuator]] tables as an actuation strain per member (None without any)."""
    tables = c.scene.sections.get("actuator", ())
    if not tables:
        return None
    a = np.zeros(c.structure.n_members)
    for i, t in enumerate(tables):
        a[c.members(t["members"], f"[[actuator]] #{i + 1} members")] += t["strain"]
    return a


def static_setup(c: Composed) -> StaticSetup:
    scene = c.scene
    load, pres = _patterns(c)
    try:
        problem = StaticProblem(c.structure, load=load, prescribed=pres, dead_load=_loads(c, dead=True),
                                gravity=_gravity(c), actuation=_actuation(c))
    except ValidationError as exc:
        if exc.field == "supports":
            raise scene.error("[[support]]", exc.problem) from None
        raise scene.error("[[load]] / [[prescribed]]", str(exc)) from None
    events: list[Event] = [ev for i, e in enumerate(scene.events) for ev in _event(c, i, e)]
    stop = scene.stop
    if "displacement" in stop:
        from .model import TARGET_SCHEMA, section

        t = section(scene.source, "stop.displacement", stop["displacement"], TARGET_SCHEMA)
        axis = _axes(scene, [t["axis"]], c.structure.dim, "[stop.displacement] axis")[0]
        events.append(DisplacementReaches(_one_node(c, t["node"], "[stop.displacement] node"), axis, t["value"],
                                          terminal=True, name="stop: displacement reached"))
    lam = stop.get("load_factor")
    return StaticSetup(problem, _controller(c), tuple(events), None if lam is None else float(lam),
                       int(stop["max_steps"]), dict(scene.solver))
