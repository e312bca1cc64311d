"""The ``form_finding`` kind: the equilibrium shape of a scene's structure from its rest lengths, stiffnesses,
supports and loads, by dynamic relaxation (:func:`tensfem.statics.relax`, docs/physics.md §16) — structure.vtu
(the found structure, readable back by ``[structure] file``), summary.json, report.md and shape.png."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..assembly import Assembler
from ..documents import Document, Value
from ..errors import ValidationError
from ..formats.files import write_json, write_text
from ..formats.structure_file import write_structure
from ..reports.markdown import environment, footer, md_table
from ..scene.kinds import RunRequest, SceneResult
from ..scene.model import Scene
from ..selfstress import DENSE_LIMIT, analyze_equilibrium
from ..statics.relax import Relaxed, relax
from ..structure import Structure

__all__ = ["describe", "relaxed_forces", "run", "solve_scene", "target_forces"]


def _loads(req: RunRequest) -> np.ndarray:
    from ..scene.compose import scene_loads

    return scene_loads(req.composed)


def _lengths(s: Structure, which: np.ndarray) -> dict[str, float] | None:
    if not which.any():
        return None
    L = s.lengths()[which]
    return {"min": float(L.min()), "max": float(L.max())}


def _summary(scene: Scene, start: Structure, r: Relaxed, targets: np.ndarray | None, wall_s: float
             ) -> Document:
    s = r.structure
    free = int((~s.fixed).sum())
    counts = None
    if max(free, s.n_members) ** 2 <= DENSE_LIMIT:  # the full SVD's factors
        an = analyze_equilibrium(s)
        counts = {"n_self_stress": an.n_self_stress, "n_mechanisms": an.n_mechanisms}
    force = np.asarray(relaxed_forces(r))
    return {
        "scene": scene.name, "status": 0 if r.success else 1, "success": r.success, "message": r.message,
        "n_members": s.n_members, "n_nodes": s.n_nodes, "dim": s.dim, "n_free_dofs": free,
        "residual_N": r.residual, "relative_residual": r.residual / r.force_scale, "n_relaxation_steps": r.n_steps,
        "n_kinetic_energy_peaks": r.n_peaks, "n_newton_steps": r.n_newton,
        "max_node_move_m": float(np.abs(r.x - start.nodes).max(initial=0.0)),
        "bar_lengths_m": _lengths(s, s.is_bar), "cable_lengths_m": _lengths(s, s.is_cable),
        "member_force_N": {"min": float(force.min(initial=0.0)), "max": float(force.max(initial=0.0))},
        "slack_cables": int(np.sum(s.is_cable & (force <= 0))),
        **_target_summary(targets, force),
        "self_stress": counts, "wall_s": wall_s, "environment": environment(),
    }


def _target_summary(targets: np.ndarray | None, force: np.ndarray) -> Document:
    """The members with target forces and the largest miss [N]."""
    given = np.zeros(force.size, dtype=bool) if targets is None else ~np.isnan(targets)
    miss = float(np.abs(force[given] - targets[given]).max(initial=0.0)) if targets is not None else 0.0
    return {"n_target_forces": int(given.sum()), "target_force_miss_N": miss}


def relaxed_forces(r: Relaxed) -> np.ndarray:
    """The members' axial forces in the found shape [N]."""
    return np.asarray(Assembler(r.structure).member_state(r.x).force)


def target_forces(req: RunRequest) -> np.ndarray | None:
    """The [[target_force]] tables as relax's ``forces`` (NaN where the rest length governs), or None."""
    tables = req.scene.sections["target_force"]
    if not tables:
        return None
    out = np.full(req.composed.structure.n_members, np.nan)
    for i, t in enumerate(tables):
        key = f"[[target_force]] #{i + 1} members"
        idx = req.composed.members(t["members"], key)
        if not np.isnan(out[idx]).all():
            raise req.scene.error(key, f"member {int(idx[~np.isnan(out[idx])][0])} already has a target force")
        out[idx] = t["force"]
    return out


def solve_scene(req: RunRequest) -> SceneResult:
    """The ``form_finding`` kind without files."""
    t0 = time.perf_counter()
    s = req.composed.structure
    ff = req.scene.sections["form_finding"]
    forces = target_forces(req)
    try:
        r = relax(s, load=_loads(req), forces=forces, rtol=ff["rtol"], max_steps=ff["max_steps"],
                  polish=ff["polish"])
    except ValidationError as exc:
        if exc.field != "relax.forces":
            raise
        raise req.scene.error("[[target_force]]", exc.problem) from None
    summary = _summary(req.scene, s, r, forces, time.perf_counter() - t0 + req.build_s)
    return SceneResult(req.scene, "form_finding", summary, structure=r.structure)


def _report(summary: Mapping[str, Value], pictures: list[str]) -> str:
    rows = [[k, summary[k]] for k in ("residual_N", "relative_residual", "n_relaxation_steps",
                                      "n_kinetic_energy_peaks", "n_newton_steps", "max_node_move_m")]
    if summary["n_target_forces"]:
        rows += [[k, summary[k]] for k in ("n_target_forces", "target_force_miss_N")]
    for key in ("bar_lengths_m", "cable_lengths_m", "member_force_N"):
        if summary[key] is not None:
            rows.append([key, f"{summary[key]['min']:.9g} … {summary[key]['max']:.9g}"])
    if summary["self_stress"] is not None:
        rows.append(["self-stress states, mechanisms", f"{summary['self_stress']['n_self_stress']}, "
                                                       f"{summary['self_stress']['n_mechanisms']}"])
    return "\n".join([
        f"# Form finding: {summary['scene']}\n",
        ("Levenberg–Marquardt on the equilibrium with the target forces held (docs/physics.md §16): "
         if summary["n_target_forces"] else
         "Dynamic relaxation with kinetic damping, then Newton's method (docs/physics.md §16): ")
        + f"**{summary['message']}**. `structure.vtu` holds the found structure (read it back with `[structure] "
        "file`).\n", md_table(["quantity", "value"], rows, ".6g"), "",
        *[f"![{p}]({p})\n" for p in pictures], footer()])


def run(req: RunRequest) -> SceneResult:
    """The ``form_finding`` kind's run (:mod:`.kinds`)."""
    assert req.out is not None
    res = solve_scene(req)
    out: Path = req.out
    found = res.structure
    assert found is not None
    write_structure(found, out / "structure.vtu")
    pictures = []
    if req.plots_enabled and req.scene.output["plots"]:
        from ..reports.plots import plot_mode

        start = req.composed.structure
        move = found.nodes - start.nodes
        size = float(np.ptp(start.nodes, axis=0).max()) or 1.0
        plot_mode(start.nodes, start.members, start.is_bar, move, out / "shape.png",
                  f"{req.scene.name}: the found shape", amplitude=float(np.abs(move).max()) / size,
                  reference="start")
        pictures.append("shape.png")
    write_json(out / "summary.json", res.summary)
    write_text(out / "report.md", _report(res.summary, pictures))
    return res


def describe(scene: Scene, s: Mapping[str, Value]) -> str:
    """The CLI's line about a finished form-finding run."""
    return f"{s['message']}; moved nodes by up to {s['max_node_move_m']:.4g} m"
