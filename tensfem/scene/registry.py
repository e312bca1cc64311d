"""What scenes can name: structure builders and member laws, each registered once with its parameter schema.

A new builder is a module in :mod:`tensfem.builders` plus one :class:`BuilderSpec` here; a new law is a class in
:mod:`tensfem.laws` plus one :class:`LawSpec` here. Nothing else in the scene pipeline names them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..builders.beam3d import beam3d
from ..builders.chain import chain
from ..builders.prism import prism
from ..builders.strip2d import strip2d
from ..builders.two_string import two_string
from ..builders.von_mises import von_mises
from ..laws import MemberLaw, TabulatedLaw, make_law
from ..structure import Structure
from .schema import NUM, OPTIONAL, SceneError, Spec, default_of, int_at_least, nonneg, numbers, one_of, positive

if TYPE_CHECKING:
    from .model import Scene

__all__ = ["BUILDERS", "LAW_SPECS", "BuilderSpec", "Built", "LawSpec", "build_law"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Built:
    """A built structure and what the analyses of its scene need.

    x0 / external_force : initial positions and a constant load the builder prescribes (the chain's
        precompression), or None; spacing : lattice unit a [m] for wave analyses; node_col / n_cols : the lattice
        column of each node; patterns : named load or displacement patterns (name → ("prescribed" | "load",
        (n_nodes, dim) array)); payload : the builder's own result (Prism, Chain, Strip2D, ...).
    """

    structure: Structure
    x0: FloatArray | None = None
    external_force: FloatArray | None = None
    spacing: float | None = None
    node_col: NDArray[np.int64] | None = None
    n_cols: int | None = None
    patterns: Mapping[str, tuple[str, FloatArray]] = field(default_factory=dict)
    payload: Any = None


@dataclass(frozen=True)
class BuilderSpec:
    """A builder as scenes see it: its parameters, how to build, and the default wave analysis and report."""

    params: Spec
    build: Callable[[Mapping[str, Any], Mapping[str, MemberLaw]], Built]
    wave: str = "none"
    report: str = "path"
    validate: Callable[[str, Mapping[str, Any]], None] | None = None
    #: the number of members the parameters give (an estimate, checked against MAX_MEMBERS before building)
    size: Callable[[Mapping[str, Any]], float] | None = None

    def check(self, source: str, params: Mapping[str, Any]) -> None:
        if self.validate is not None:
            self.validate(source, params)
        if self.size is not None:
            n = float(self.size(params))
            limit = max_members()
            if n > limit:
                raise SceneError(source, "[structure]", f"these sizes give about {n:.3g} members, more than the limit "
                                                        f"of {limit:.3g} (about {n * 400 / 2**30:.3g} GiB to build "
                                                        "and run); set TENSFEM_MAX_MEMBERS to raise it")


MAX_MEMBERS = 5e7  # about 20 GiB to build and run; TENSFEM_MAX_MEMBERS raises it


def max_members() -> float:
    import os

    try:
        return float(os.environ.get("TENSFEM_MAX_MEMBERS", MAX_MEMBERS))
    except ValueError:
        return MAX_MEMBERS


# ---------------------------------------------------------------------------- builders
def _prism(p: Mapping[str, Any], laws: Mapping[str, MemberLaw]) -> Built:
    pr = prism(n=p["n"], radius=p["radius"], height=p["height"], twist_deg=p.get("twist_deg"),
               bar_diameter=p["bar_diameter"], cable_diameter=p["cable_diameter"], bar_E=p["bar_E"],
               cable_E=p["cable_E"], bar_rho=p["bar_rho"], cable_rho=p["cable_rho"], prestrain=p["prestrain"],
               supports=p["supports"])
    d = np.zeros((pr.structure.n_nodes, 3))
    d[pr.top, 2] = -pr.height  # λ = ε: the top nodes share the height h0 (1 − ε)
    return Built(pr.structure, spacing=pr.height, patterns={"compression": ("prescribed", d)}, payload=pr)


def _two_string(p: Mapping[str, Any], laws: Mapping[str, MemberLaw]) -> Built:
    ts = two_string(k=p["k"], l0=p["l0"], prestrain=p["prestrain"], kind=p["kind"], node_mass=p["node_mass"])
    patterns = {}
    for name, axis in (("transverse", 1), ("horizontal", 0)):
        d = np.zeros((3, 2))
        d[ts.centre, axis] = 1.0
        patterns[name] = ("prescribed", d)
    return Built(ts.structure, patterns=patterns, payload=ts)


def _von_mises(p: Mapping[str, Any], laws: Mapping[str, MemberLaw]) -> Built:
    vm = von_mises(a=p["a"], h=p["h"], EA=p["EA"], spring_k=p.get("spring_k"))
    f = np.zeros((vm.structure.n_nodes, 2))
    f[vm.top if vm.top is not None else vm.apex, 1] = -1.0
    return Built(vm.structure, patterns={"apex_load": ("load", f)}, payload=vm)


def _chain(p: Mapping[str, Any], laws: Mapping[str, MemberLaw]) -> Built:
    ch = chain(laws[p["law"]], n_discs=p["n_discs"], disc_mass=p["disc_mass"], spacing=p["spacing"],
               precompression=p["precompression"])
    s = ch.structure.with_sets({"impact": ch.structure.node_set("first")})
    return Built(s, x0=ch.x0, external_force=ch.external_force, spacing=ch.spacing, payload=ch)


def _strip2d(p: Mapping[str, Any], laws: Mapping[str, MemberLaw]) -> Built:
    st = strip2d(p["rows"], p["cols"], prestrain=p["prestrain"], handedness=p["handedness"],
                 overlap_cables=p["overlap_cables"])
    return Built(st.structure, spacing=st.spacing, node_col=st.node_col, n_cols=st.cols, payload=st)


def _beam3d(p: Mapping[str, Any], laws: Mapping[str, MemberLaw]) -> Built:
    bm = beam3d(p["nx"], p["ny"], p["nz"], interface=p["interface"], prestrain=p["prestrain"])
    return Built(bm.structure, spacing=bm.spacing, node_col=bm.node_col, n_cols=bm.shape[0], payload=bm)


def _chain_check(source: str, p: Mapping[str, Any]) -> None:
    if not isinstance(p.get("law"), str):
        raise SceneError(source, "[structure] law", "the chain's springs need a law: law = \"NAME\" of a "
                                                    "[laws.NAME] table")


OWN = object()  # in a builder's spec: the builder function's own default for that key


def _own(fn: Callable[..., Any], spec: Spec) -> Spec:
    """``spec`` with each ``OWN`` default replaced by the default of ``fn``'s parameter of that name."""
    return {k: (t, default_of(fn, k) if d is OWN else d, c) for k, (t, d, c) in spec.items()}


BUILDERS: dict[str, BuilderSpec] = {
    "prism": BuilderSpec(_own(prism, {
        "n": ((int,), OWN, int_at_least(3)), "radius": (NUM, OWN, positive), "height": (NUM, OWN, positive),
        "twist_deg": (NUM, OPTIONAL, None), "bar_diameter": (NUM, OWN, positive),
        "cable_diameter": (NUM, OWN, positive), "bar_E": (NUM, OWN, positive), "cable_E": (NUM, OWN, positive),
        "bar_rho": (NUM, OWN, positive), "cable_rho": (NUM, OWN, positive), "prestrain": (NUM, OWN, nonneg),
        "supports": ((str,), OWN, one_of("base", "none"))}), _prism, report="prism"),
    "two_string": BuilderSpec(_own(two_string, {
        "k": (NUM, OWN, positive), "l0": (NUM, OWN, positive), "prestrain": (NUM, OWN, None),
        "kind": ((str,), OWN, one_of("cable", "bar")), "node_mass": (NUM, OWN, positive)}),
        _two_string, report="two_string"),
    "von_mises": BuilderSpec(_own(von_mises, {
        "a": (NUM, OWN, positive), "h": (NUM, OWN, positive), "EA": (NUM, OWN, positive),
        "spring_k": (NUM, OPTIONAL, positive)}), _von_mises),
    "chain": BuilderSpec(_own(chain, {
        "n_discs": ((int,), OWN, int_at_least(3)), "disc_mass": (NUM, OWN, positive), "spacing": (NUM, OWN, positive),
        "precompression": (NUM, OWN, nonneg), "law": ((str,), None, None)}),
        _chain, wave="chain", validate=_chain_check, size=lambda p: p["n_discs"]),
    "strip2d": BuilderSpec(_own(strip2d, {
        "rows": ((int,), None, int_at_least(1)), "cols": ((int,), None, int_at_least(2)),
        "prestrain": (NUM, OWN, nonneg), "handedness": ((int,), OWN, one_of(1, -1)),
        "overlap_cables": ((int,), OWN, one_of(1, 2))}),
        _strip2d, wave="ccw", size=lambda p: 10.0 * p["rows"] * p["cols"]),
    "beam3d": BuilderSpec(_own(beam3d, {  # nx, ny, nz have no default in Python; a scene's beam is 2 × 2 across
        "nx": ((int,), None, int_at_least(2)), "ny": ((int,), 2, int_at_least(1)), "nz": ((int,), 2, int_at_least(1)),
        "interface": ((str,), OWN, one_of("cross", "diamond")), "prestrain": (NUM, OWN, nonneg)}),
        _beam3d, wave="ccw", size=lambda p: 40.0 * p["nx"] * p["ny"] * p["nz"]),
}


# ---------------------------------------------------------------------------- laws
def _lock_strain(v: Any) -> str | None:
    if v == "none":
        return None
    if isinstance(v, str):
        return f"must be \"none\" or a strain in (eps_cut, 1), got {v!r}"
    return None if 0 < v < 1 else f"must lie in (eps_cut, 1), got {v!r}"


REGULARISATION: Spec = {  # TabulatedLaw's parameters and defaults; lock_strain None is "none" in a scene
    "eps_cut": (NUM, default_of(TabulatedLaw, "eps_cut"), positive),
    "regularization": ((str,), default_of(TabulatedLaw, "regularization"), one_of("lock", "linear")),
    "min_slope_factor": (NUM, default_of(TabulatedLaw, "min_slope_factor"), positive),
    "lock_strain": ((str, int, float), "none", _lock_strain),
    "lock_factor": (NUM, default_of(TabulatedLaw, "lock_factor"), positive)}


def _check_regularisation(source: str, where: str, law: Mapping[str, Any]) -> None:
    ls = law["lock_strain"]
    if ls != "none" and law["regularization"] != "linear":
        raise SceneError(source, f"[{where}] lock_strain",
                         "only regularization = \"linear\" takes a lock_strain (\"lock\" locks at eps_cut)")
    if ls != "none" and ls <= law["eps_cut"]:
        raise SceneError(source, f"[{where}] lock_strain", f"must exceed eps_cut = {law['eps_cut']:g}, got {ls!r}")


def _check_prism_curve(source: str, where: str, law: Mapping[str, Any]) -> None:
    if law["eps_cut"] >= 0.95:
        raise SceneError(source, f"[{where}] eps_cut", f"must be below 0.95 (the traced range), got "
                                                       f"{law['eps_cut']!r}")
    from ..studies.cases import MAX_PRISM_STEPS

    if 0.95 / law["prism_step"] > MAX_PRISM_STEPS:
        raise SceneError(source, f"[{where}] prism_step", f"{law['prism_step']!r} gives {0.95 / law['prism_step']:.3g} "
                         f"steps of the traced curve, above the limit of {MAX_PRISM_STEPS}; take a prism_step of at "
                         f"least {0.95 / MAX_PRISM_STEPS:.3g}")
    _check_regularisation(source, where, law)


def _check_tabulated(source: str, where: str, law: Mapping[str, Any]) -> None:
    if len(law["strain"]) != len(law["force"]):
        raise SceneError(source, f"[{where}] force", f"needs one value per strain sample ({len(law['strain'])}), "
                                                     f"got {len(law['force'])}")
    _check_regularisation(source, where, law)


def _regularisation_kwargs(law: Mapping[str, Any]) -> dict[str, Any]:
    kw = {k: law[k] for k in REGULARISATION}
    kw["lock_strain"] = None if kw["lock_strain"] == "none" else float(kw["lock_strain"])
    return kw


def _make_prism_curve(law: Mapping[str, Any]) -> MemberLaw:
    from ..studies.cases import prism_law

    return prism_law(step=law["prism_step"], **_regularisation_kwargs(law))[0]


def _make_tabulated(law: Mapping[str, Any]) -> MemberLaw:
    return TabulatedLaw(np.asarray(law["strain"], float), np.asarray(law["force"], float),
                        **_regularisation_kwargs(law))


@dataclass(frozen=True)
class LawSpec:
    params: Spec
    make: Callable[[Mapping[str, Any]], MemberLaw]
    validate: Callable[[str, str, Mapping[str, Any]], None] | None = None

    def check(self, source: str, where: str, law: Mapping[str, Any]) -> None:
        if self.validate is not None:
            self.validate(source, where, law)


LAW_SPECS: dict[str, LawSpec] = {
    "linear": LawSpec({}, lambda law: make_law("linear")),
    "cable": LawSpec({}, lambda law: make_law("cable")),
    "yielding_cable": LawSpec({"yield_strain": (NUM, None, positive)},
                              lambda law: make_law("yielding_cable", yield_strain=float(law["yield_strain"]))),
    "yielding_bar": LawSpec({"yield_strain": (NUM, None, positive)},
                            lambda law: make_law("yielding_bar", yield_strain=float(law["yield_strain"]))),
    "breaking_cable": LawSpec({"rupture_strain": (NUM, None, positive)},
                              lambda law: make_law("breaking_cable", rupture_strain=float(law["rupture_strain"]))),
    "buckling_bar": LawSpec({"bending_stiffness": (NUM, None, positive)},
                            lambda law: make_law("buckling_bar", bending_stiffness=float(law["bending_stiffness"]))),
    "tabulated": LawSpec({"strain": ((list,), None, numbers(check=nonneg)), "force": ((list,), None, numbers()),
                          **REGULARISATION}, _make_tabulated, _check_tabulated),
    "prism_curve": LawSpec({"prism_step": (NUM, 0.0025, positive), **REGULARISATION}, _make_prism_curve,
                           _check_prism_curve),
}


def build_law(table: Mapping[str, Any]) -> MemberLaw:
    """The law of a [laws.NAME] table (or one of its compare alternatives)."""
    return LAW_SPECS[table["type"]].make(table)


def cross_check(scene: Scene) -> None:
    """Checks between the structure, the laws and the analysis of a parsed scene."""
    st = scene.structure
    if st["source"] == "builder" and st["builder"] == "chain":
        name = st["law"]
        if name not in scene.laws:
            raise scene.error("[structure] law", f"no [laws.{name}] table (laws: {', '.join(scene.laws) or 'none'})")
        law = scene.laws[name]
        cut = law.get("eps_cut", math.inf)
        if st["precompression"] >= cut:
            raise scene.error("[structure] precompression", f"must be below [laws.{name}] eps_cut = {cut:g}, got "
                                                            f"{st['precompression']!r}")
        if any(i["mode"] != "single" for i in scene.impacts):
            raise scene.error("[impact] mode", "a chain is struck on its first disc only (mode = \"single\")")
