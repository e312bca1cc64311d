"""The ``dispersion`` kind: Bloch–Floquet bands of a periodic cell along a path of wave vectors
(:mod:`tensfem.bloch`, docs/physics.md §12) — dispersion.csv, summary.json (band gaps, long-wave speeds),
dispersion.png and report.md."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..assembly import Assembler
from ..bloch import Cell, Dispersion, StrainedCell, cell, dispersion, lattice_cell, long_wave_speeds, q_path, strained
from ..documents import Document, Value
from ..errors import ValidationError
from ..formats.files import write_csv, write_json, write_text
from ..reports.markdown import environment, footer, md_table
from ..scene.compose import Composed
from ..scene.kinds import RunRequest, SceneResult
from ..scene.model import Scene
from .modal import member_masses

__all__ = ["describe", "run", "scene_cell", "solve_scene"]


def scene_cell(c: Composed) -> Cell:
    """The periodic cell a scene's ``[periodicity]`` describes: its structure with image nodes, or cut from the
    interior of a finite lattice (``from_lattice``); vectors in metres, or in the builder's lattice period
    (``unit = "spacing"``)."""
    p, s = c.scene.sections["periodicity"], c.structure
    scale = 1.0
    if p["unit"] == "spacing":
        if c.built.spacing is None:
            raise c.scene.error("[periodicity] unit", "\"spacing\" needs a builder with a lattice period (strip2d, "
                                                      "beam3d, chain)")
        scale = float(c.built.spacing)
    vectors = np.asarray(p["vectors"], dtype=np.float64) * scale
    if p["from_lattice"]:
        if "pairs" in p:
            raise c.scene.error("[periodicity] pairs", "a cell cut from a lattice finds its own pairs")
        return lattice_cell(s, vectors)
    return cell(s, vectors, p.get("pairs"))


def _strained(c: Composed, pc: Cell) -> tuple[Cell, StrainedCell | None]:
    """The cell under ``[dispersion] strain`` (the static solve of its periodic equilibrium), or as it is."""
    d = c.scene.sections["dispersion"]
    if "strain" not in d:
        return pc, None
    try:
        sc = strained(pc, d["strain"])
    except ValidationError as exc:
        raise c.scene.error("[dispersion] strain", exc.problem) from None
    return sc.cell, sc


def _wave_vectors(c: Composed, pc: Cell) -> tuple[np.ndarray, tuple[tuple[int, str], ...]]:
    d = c.scene.sections["dispersion"]
    if "points" in d:
        q = np.asarray(d["points"], dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != pc.structure.dim:
            raise c.scene.error("[dispersion] points", f"expected wave vectors of {pc.structure.dim} components")
        return q, ()
    return q_path(pc, d["q_path"], d["n_q"])


def _speeds(pc: Cell, q: np.ndarray, kw: Mapping[str, Value]) -> list[float]:
    """The long-wave speeds along the path's first direction out of Γ (none when the path does not start at Γ)."""
    if q.shape[0] < 2 or np.linalg.norm(q[0]) > 0:
        return []
    return sorted(long_wave_speeds(pc, q[1] - q[0], **kw).tolist())


def _summary(c: Composed, pc: Cell, d: Dispersion, speeds: list[float], wall_s: float) -> Document:
    s = pc.structure
    return {
        "scene": c.scene.name, "status": 0, "success": True,
        "message": f"{d.frequency_hz.shape[1]} bands at {d.q.shape[0]} wave vectors",
        "n_nodes": s.n_nodes, "n_members": s.n_members, "n_cell_nodes": int(pc.masters.size),
        "n_image_nodes": len(pc.pairs()), "lattice_vectors_m": pc.vectors.tolist(),
        "n_bands": int(d.frequency_hz.shape[1]), "n_q": int(d.q.shape[0]),
        "labels": [[i, name] for i, name in d.labels], "band_gaps_hz": [list(g) for g in d.band_gaps()],
        "long_wave_speeds_m_s": speeds, "n_zero_at_first_q": int(np.sum(d.frequency_hz[0] == 0)),
        "units": "Hz for frequencies, rad/m for wave vectors, m/s for speeds", "wall_s": wall_s,
        "environment": environment(),
    }


def _solve(req: RunRequest) -> tuple[Cell, Dispersion, Document]:
    t0 = time.perf_counter()
    c = req.composed
    pc, sc = _strained(c, scene_cell(c))
    q, labels = _wave_vectors(c, pc)
    m = c.scene.sections["dispersion"]
    kw = {"mass": m["mass"], "member_mass": member_masses(pc.structure, m)}
    d = dispersion(pc, q, n_bands=m.get("n_bands"), labels=labels, **kw)
    summary = _summary(c, pc, d, _speeds(pc, q, kw), time.perf_counter() - t0 + req.build_s)
    if sc is not None:
        force = Assembler(pc.structure).member_state(pc.structure.nodes).force
        summary |= {"strain": sc.gradient.tolist(), "cell_residual_N": sc.residual, "strain_newton_steps": sc.n_newton,
                    "member_force_N": {"min": float(force.min(initial=0.0)), "max": float(force.max(initial=0.0))}}
    return pc, d, summary


def solve_scene(req: RunRequest) -> SceneResult:
    """The ``dispersion`` kind without files."""
    _, d, summary = _solve(req)
    return SceneResult(req.scene, "dispersion", summary, dispersion=d)


def _csv(out: Path, d: Dispersion) -> Path:
    q = np.zeros((d.q.shape[0], 3))
    q[:, :d.q.shape[1]] = d.q
    cols: Document = {"q_index": np.arange(d.q.shape[0]), "q_norm": d.q_norm, "q_x": q[:, 0],
                            "q_y": q[:, 1], "q_z": q[:, 2]}
    for j in range(d.frequency_hz.shape[1]):
        cols[f"band_{j + 1}_hz"] = d.frequency_hz[:, j]
    named = ", ".join(f"{n} at q_index {i}" for i, n in d.labels)
    return write_csv(out / "dispersion.csv", cols, comment="Bloch–Floquet bands (docs/physics.md §12); wave vectors "
                     f"in rad/m, q_norm the distance along the path{'; ' + named if named else ''}")


def _strain_line(summary: Mapping[str, Value]) -> str:
    """What the macroscopic strain did to the cell, when the scene gave one."""
    if "strain" not in summary:
        return ""
    f = summary["member_force_N"]
    return (f"\nThe cell was first brought into periodic equilibrium under the macroscopic displacement gradient "
            f"H = {summary['strain']} ({summary['strain_newton_steps']} Newton steps, largest residual "
            f"{summary['cell_residual_N']:.3g} N); its member forces then lie in {f['min']:.6g} … {f['max']:.6g} N.\n")


def _report(summary: Mapping[str, Value], pictures: list[str]) -> str:
    gaps = [[lo, hi, hi - lo] for lo, hi in summary["band_gaps_hz"]]
    return "\n".join([
        f"# Dispersion: {summary['scene']}\n",
        f"K(q) u = ω² M(q) u over a cell of {summary['n_cell_nodes']} nodes ({summary['n_image_nodes']} image "
        f"nodes merged into them), {summary['n_bands']} bands at {summary['n_q']} wave vectors "
        "(docs/physics.md §12). Gaps are complete gaps along this path.\n",
        "## Band gaps\n", md_table(["lower [Hz]", "upper [Hz]", "width [Hz]"], gaps, ".6g") if gaps else "none\n",
        _strain_line(summary),
        "\nLong-wave speeds of the acoustic branches (m/s): "
        + (", ".join(f"{v:.5g}" for v in summary["long_wave_speeds_m_s"]) or "—") + "\n",
        *[f"![{p}]({p})\n" for p in pictures], footer()])


def run(req: RunRequest) -> SceneResult:
    """The ``dispersion`` kind's run (:mod:`.kinds`)."""
    assert req.out is not None
    pc, d, summary = _solve(req)
    _csv(req.out, d)
    pictures = []
    if req.plots_enabled and req.scene.output["plots"]:
        from ..reports.plots import plot_dispersion

        pictures.append(plot_dispersion(d, req.out / "dispersion.png", f"{req.scene.name}: dispersion").name)
    write_json(req.out / "summary.json", summary)
    write_text(req.out / "report.md", _report(summary, pictures))
    return SceneResult(req.scene, "dispersion", summary, dispersion=d, out=req.out)


def describe(scene: Scene, s: Mapping[str, Value]) -> str:
    """The CLI's line about a finished dispersion run."""
    gaps = ", ".join(f"{lo:.4g}–{hi:.4g}" for lo, hi in s["band_gaps_hz"]) or "none"
    return f"{s['message']}; band gaps [Hz]: {gaps}"
