"""`tensfem analyze`: the self-stress states, mechanisms and prestress stability of a scene's structure
(docs/physics.md §9) — analysis.json, report.md, analysis.vtu (mechanisms as point data, self-stress states as
member data) and a picture of the first mechanism."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..assembly import Assembler
from ..documents import Document, Value
from ..formats.files import write_json, write_text
from ..formats.vtu import write_frame
from ..reports.markdown import environment, footer, md_table
from ..scene.kinds import RunRequest, SceneResult, analysis_kind
from ..scene.model import Scene
from ..selfstress import (
    EquilibriumAnalysis,
    FeasibleStress,
    PrestressStability,
    analyze_equilibrium,
    feasible_self_stress,
    prestress_stability,
    prestressed,
    super_stability,
)
from ..structure import Structure
from .runner import run_kind

__all__ = ["analyze_scene", "describe", "run"]

MAX_MODES = 10  # modes written to the VTU
NOMINAL_PRESTRAIN = 1e-4  # cable prestrain of the feasible self-stress tried on an unstressed structure


def _full(an: EquilibriumAnalysis, v: NDArray[np.float64], s: Structure) -> NDArray[np.float64]:
    """A free-DOF vector as (n_nodes, dim) displacements (zero at the fixed DOFs)."""
    u = np.zeros(s.n_nodes * s.dim)
    u[an.free_dofs] = v
    return u.reshape(s.n_nodes, s.dim)


#: the structure's own member forces count as a self-stress when the free-DOF residual they leave is below this
#: fraction of the largest of them
EQUILIBRIUM_RTOL = 1e-8


def own_residual(s: Structure) -> tuple[float, float]:
    """The largest free-DOF force the structure's own member forces leave unbalanced, and the largest of those
    forces [N] (zero, zero for an unstressed structure)."""
    asm = Assembler(s)
    st = asm.member_state(s.nodes)
    f = asm.internal_force(s.nodes, st).ravel()[asm.free_dofs]
    return float(np.abs(f).max(initial=0.0)), float(np.abs(st.force).max(initial=0.0))


def _stability(s: Structure, an: EquilibriumAnalysis, own: tuple[float, float] | None = None,
               feasible: FeasibleStress | None = None) -> tuple[Structure, str, PrestressStability | None]:
    """The structure's own prestress if it has one in equilibrium, else its feasible self-stress at a nominal
    prestrain (an own prestress out of equilibrium, such as one whose cables went slack, is not a self-stress).
    ``own``: :func:`own_residual` of the structure, and ``feasible``: its :func:`feasible_self_stress`, when known
    (the linear programme is most of what a large structure's analysis costs)."""
    residual, top = own_residual(s) if own is None else own
    if top > 0 and residual <= EQUILIBRIUM_RTOL * top:
        asm = Assembler(s)
        st = asm.member_state(s.nodes)
        return s, "the structure's own prestress", prestress_stability(
            s, asm.tangent_stiffness(s.nodes, reduced=True, state=st), st.force, analysis=an)
    why = (f"its own forces are out of equilibrium by {residual:.3g} N, so " if top > 0 else "")
    fs = feasible_self_stress(s, an) if feasible is None else feasible
    if not fs.feasible:
        return s, why + "none: no feasible self-stress", None
    ps = prestressed(s, cable_prestrain=NOMINAL_PRESTRAIN, t=fs.t)
    t = Assembler(ps).member_state(ps.nodes).force
    return ps, why + f"its feasible self-stress at cable prestrain {NOMINAL_PRESTRAIN:g}", prestress_stability(
        ps, Assembler(ps).tangent_stiffness(ps.nodes, reduced=True), t, analysis=an)


def _summary(scene: Scene, s: Structure, an: EquilibriumAnalysis, source: str, st: PrestressStability | None,
             residual: float, feasible: FeasibleStress) -> Document:
    lhs, rhs = an.maxwell_calladine()
    sv = np.sort(an.singular_values)
    return {
        "scene": scene.name, "status": 0, "message": "analysed",
        "n_members": s.n_members, "n_nodes": s.n_nodes, "dim": s.dim,
        "n_clusters": len(s.clusters), "n_elements": int(an.A.shape[1]),
        "n_free_dofs": int(an.A.shape[0]), "rank": an.rank, "rank_tolerance": an.tol,
        "n_self_stress": an.n_self_stress, "n_mechanisms": an.n_mechanisms, "n_rigid_body_modes": an.n_rigid,
        "maxwell_calladine": {"b - n_free + r": lhs, "s - m": rhs},
        "smallest_singular_values": sv[:5].tolist(),
        "feasible_prestress": bool(feasible.feasible), "feasible_margin": feasible.margin,
        "unstressable_members": feasible.unstressable.tolist(),
        "prestress_tested": source,
        "own_force_residual_N": residual,
        "prestress_stable": None if st is None else st.stable,
        "lowest_stress_stiffness": None if st is None else st.lowest_stress_stiffness,
        "lowest_tangent_eigenvalue": None if st is None else st.lowest_tangent,
        "tangent_eigenvalue_resolution": None if st is None else st.tangent_resolution,
        "units": "N/m for stiffnesses", "environment": environment(),
    }


def _super(ps: Structure, st: PrestressStability | None) -> Document:
    """Connelly's super-stability of the tested prestress (None without one)."""
    if st is None:
        return {"super_stable": None}
    if ps.clusters:  # Connelly's certificate bounds each member's length; a cluster's segments trade length
        return {"super_stable": None, "super_stability": "not defined for clustered cables"}
    sup = super_stability(ps, Assembler(ps).member_state(ps.nodes).force)
    return {"super_stable": sup.super_stable, "force_density_positive_semidefinite": sup.positive_semidefinite,
            "force_density_nullity": sup.nullity, "force_density_nullity_needed": sup.needed_nullity,
            "member_directions_conic_free": sup.conic_free}


def _vtu(out: Path, s: Structure, an: EquilibriumAnalysis, feasible: FeasibleStress, st: PrestressStability | None
         ) -> Path:
    pd = {f"mechanism_{k + 1}": _full(an, an.mechanisms[:, k], s) for k in range(min(an.n_mechanisms, MAX_MODES))}
    cd = {f"self_stress_{k + 1}": an.self_stress[:, k] for k in range(min(an.n_self_stress, MAX_MODES))}
    cd["feasible_self_stress"] = feasible.t
    cd["kind"] = s.kind.astype(np.int64)
    if st is not None:
        pd["tangent_mode"] = _full(an, st.tangent_mode, s)
        if st.stress_mode is not None:
            pd["stress_mode"] = _full(an, st.stress_mode, s)
    return write_frame(out / "analysis.vtu", s.nodes, s.members, point_data=pd, cell_data=cd)


def _report(summary: Document, pictures: list[str]) -> str:
    rows = [[k, summary[k]] for k in ("n_members", "n_nodes", "n_free_dofs", "rank", "n_self_stress",
                                      "n_mechanisms", "n_rigid_body_modes", "feasible_prestress",
                                      "prestress_tested", "prestress_stable", "lowest_stress_stiffness",
                                      "lowest_tangent_eigenvalue", "super_stable") if k in summary]
    mc = summary["maxwell_calladine"]
    return "\n".join([
        f"# Self-stress and mechanisms: {summary['scene']}\n",
        "From one SVD of the equilibrium matrix (docs/physics.md §9); rank counted above "
        f"{summary['rank_tolerance']:.3g}. Maxwell–Calladine: b − n_free + r = {mc['b - n_free + r']}, "
        f"s − m = {mc['s - m']}.\n", md_table(["quantity", "value"], rows, ".4g"),
        "\nanalysis.vtu holds the mechanisms (point data `mechanism_k`), the self-stress states (member data "
        "`self_stress_k`), the feasible self-stress and the stability modes, for ParaView.\n",
        *[f"![{p}]({p})\n" for p in pictures], footer()])


def analyze_scene(scene: Scene, out: str | Path, plots_enabled: bool = True) -> SceneResult:
    """Analyse the structure of a scene of any kind (its supports and prestress applied) into ``out``, which the
    analysis owns while it lasts (``tensfem analyze``: the ``self_stress`` kind run on any scene)."""
    return run_kind(scene, analysis_kind("self_stress"), out, plots_enabled=plots_enabled, fresh=False)


def run(req: RunRequest) -> Document:
    """The ``self_stress`` kind's run (:mod:`.kinds`)."""
    assert req.out is not None
    return _analyse(req.scene, req.composed.structure, req.out, req.plots_enabled)


def describe(scene: Scene, s: Mapping[str, Value]) -> str:
    """The CLI's line about a finished analysis."""
    stab = ("no feasible prestress" if s["prestress_stable"] is None else
            f"prestress {'stable' if s['prestress_stable'] else 'UNSTABLE'} ({s['prestress_tested']})")
    return (f"{s['n_members']} members, {s['n_free_dofs']} free DOFs, rank {s['rank']}: {s['n_self_stress']} "
            f"self-stress states, {s['n_mechanisms']} mechanisms; {stab}")


def _analyse(scene: Scene, s: Structure, out: Path, plots_enabled: bool) -> Document:
    an = analyze_equilibrium(s)
    feasible = feasible_self_stress(s, an)
    own = own_residual(s)
    ps, source, st = _stability(s, an, own, feasible)
    summary = _summary(scene, s, an, source, st, own[0], feasible)
    summary.update(_super(ps, st))
    _vtu(out, ps, an, feasible, st)
    pictures = []
    if plots_enabled and (an.n_mechanisms or st is not None):
        from ..reports.plots import plot_mode

        mode = an.mechanisms[:, 0] if an.n_mechanisms else st.tangent_mode  # type: ignore[union-attr]
        what = "first mechanism" if an.n_mechanisms else "softest mode of the tangent"
        pictures.append(plot_mode(s.nodes, s.members, s.is_bar, _full(an, mode, s), out / "mode.png",
                                  f"{scene.name}: {what}").name)
    write_json(out / "analysis.json", summary)
    write_text(out / "report.md", _report(summary, pictures))
    return summary
