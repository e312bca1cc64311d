"""The ``modal`` kind: the modes of a scene's own (prestressed) state (:mod:`tensfem.modal`, docs/physics.md §11)
— summary.json, modes.csv, a VTU per mode with the modes.pvd that walks them, mode animations on request,
spectrum.png and the lowest elastic mode's picture."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..documents import Document, Value
from ..formats.files import write_csv, write_json, write_text
from ..formats.vtu import PvdSeries
from ..modal import DENSE_MODAL_LIMIT, Modes, modes
from ..reports.markdown import environment, footer, md_table
from ..scene.kinds import RunRequest, SceneResult
from ..scene.model import Scene
from ..selfstress import DENSE_LIMIT, analyze_equilibrium
from ..structure import Structure

__all__ = ["describe", "member_masses", "run", "scene_modes", "solve_scene"]

ANIMATION_FRAMES = 24  # frames over one period of an animated mode
ANIMATION_AMPLITUDE = 0.1  # of the structure's size


def member_masses(s: Structure, modal: Mapping[str, Value]) -> np.ndarray:
    """The members' own masses from ``[modal] bar_mass`` and ``cable_mass`` [kg per member]."""
    return np.where(s.is_bar, float(modal["bar_mass"]), float(modal["cable_mass"]))


def scene_modes(scene: Scene, s: Structure) -> Modes:
    """The modes a scene's ``[modal]`` table asks for, of its composed structure."""
    m = scene.sections["modal"]
    return modes(s, n_modes=m["n_modes"], shift=m.get("shift"), mass=m["mass"], member_mass=member_masses(s, m),
                 method=m["method"])


def _self_stress_counts(s: Structure, md: Modes) -> Document | None:
    """The self-stress analysis' count of zero modes (rigid motions + mechanisms of the equilibrium matrix) beside
    the modal count: the difference is what the prestress stabilises (docs/physics.md §11)."""
    if md.n_free > DENSE_MODAL_LIMIT or s.n_members ** 2 > DENSE_LIMIT:
        return None
    an = analyze_equilibrium(s)
    out = {"n_mechanisms": an.n_mechanisms, "n_rigid_body_modes": an.n_rigid,
           "n_stabilised_by_prestress": None}
    if md.zero_count_complete:
        out["n_stabilised_by_prestress"] = an.n_mechanisms + an.n_rigid - md.n_zero
    return out


def _summary(scene: Scene, s: Structure, md: Modes, wall_s: float) -> Document:
    f = md.frequency_hz
    frac = md.effective_mass.sum(axis=0) / np.where(md.total_mass > 0, md.total_mass, 1.0)
    return {
        "scene": scene.name, "status": 0, "success": True,
        "message": f"{f.size} modes" + (f" ({md.n_zero} zero)" if md.n_zero else ""),
        "n_members": s.n_members, "n_nodes": s.n_nodes, "dim": s.dim, "n_free_dofs": md.n_free,
        "method": md.method, "n_modes": int(f.size), "frequencies_hz": f.tolist(),
        "n_zero_modes": md.n_zero, "n_rigid_zero_modes": md.n_rigid, "n_mechanism_zero_modes": md.n_zero - md.n_rigid,
        "zero_count_complete": md.zero_count_complete, "n_unstable_modes": md.kinds.count("unstable"),
        "zero_tolerance_rad2_s2": md.zero_tol, "equilibrium_residual": md.residual,
        "total_mass_kg": md.total_mass.tolist(), "effective_mass_fraction": frac.tolist(),
        "self_stress": _self_stress_counts(s, md),
        "units": "Hz for frequencies, rad/s for omega, kg for masses", "wall_s": wall_s,
        "environment": environment(),
    }


def _modes_csv(out: Path, md: Modes) -> Path:
    cols: Document = {"mode": np.arange(1, md.eigenvalues.size + 1), "frequency_hz": md.frequency_hz,
                            "omega_rad_s": md.omega, "omega2_rad2_s2": md.eigenvalues, "kind": list(md.kinds)}
    for a, axis in enumerate("xyz"[:md.shapes.shape[2]]):
        cols[f"effective_mass_{axis}_kg"] = md.effective_mass[:, a]
    return write_csv(out / "modes.csv", cols, comment="modes of the scene's state, lowest first (docs/physics.md "
                     "§11); kind: rigid, mechanism (zero modes), elastic, unstable (omega2 < 0)")


def _vtus(out: Path, s: Structure, md: Modes, animate: list[int]) -> None:
    """modes.pvd: one frame per mode (the time slider walks the modes; warp by ``shape``); an animation PVD of
    one period for each mode in ``animate``."""
    series = PvdSeries(out / "modes", "mode")
    cd = {"kind": s.kind.astype(np.int64)}
    for j in range(md.eigenvalues.size):
        series.add(j + 1, s.nodes, s.members, {"shape": md.shapes[j]}, cd)
    size = float(np.ptp(s.nodes, axis=0).max()) or 1.0
    for j in animate:
        phi = md.shapes[j - 1]
        amp = ANIMATION_AMPLITUDE * size / max(float(np.abs(phi).max()), 1e-300)
        period = 1 / abs(md.frequency_hz[j - 1]) if md.frequency_hz[j - 1] != 0 else 1.0
        anim = PvdSeries(out / "modes", f"mode_{j}_animation", points="reference", reference=s.nodes)
        for i in range(ANIMATION_FRAMES):
            ph = 2 * np.pi * i / ANIMATION_FRAMES
            anim.add(period * i / ANIMATION_FRAMES, s.nodes + amp * np.sin(ph) * phi, s.members, None, cd)


def _pictures(out: Path, scene: Scene, s: Structure, md: Modes) -> list[str]:
    from ..reports.plots import plot_mode, plot_spectrum

    pics = [plot_spectrum(md.frequency_hz, md.kinds, out / "spectrum.png", f"{scene.name}: spectrum").name]
    elastic = [j for j, k in enumerate(md.kinds) if k == "elastic"]
    if elastic:
        j = elastic[0]
        pics.append(plot_mode(s.nodes, s.members, s.is_bar, md.shapes[j], out / "mode.png",
                              f"{scene.name}: mode {j + 1}, {md.frequency_hz[j]:.4g} Hz").name)
    return pics


def _report(summary: Mapping[str, Value], md: Modes, pictures: list[str]) -> str:
    rows = [[j + 1, md.frequency_hz[j], md.kinds[j], *md.effective_mass[j]] for j in range(min(20, md.n_free,
                                                                                              md.kinds.__len__()))]
    axes = "xyz"[:md.shapes.shape[2]]
    ss = summary["self_stress"]
    check = ("" if ss is None else f" The self-stress analysis finds {ss['n_rigid_body_modes']} rigid motions and "
             f"{ss['n_mechanisms']} mechanisms; the prestress stabilises {ss['n_stabilised_by_prestress']} of them.")
    return "\n".join([
        f"# Modes: {summary['scene']}\n",
        f"K_t φ = ω² M φ about the scene's state (docs/physics.md §11), {summary['n_free_dofs']} free DOFs, by "
        f"{summary['method']}. {summary['n_zero_modes']} zero modes ({summary['n_rigid_zero_modes']} rigid, "
        f"{summary['n_mechanism_zero_modes']} mechanisms), |ω²| ≤ {summary['zero_tolerance_rad2_s2']:.3g} "
        f"rad²/s².{check}\n",
        md_table(["mode", "f [Hz]", "kind", *(f"m_eff,{a} [kg]" for a in axes)], rows, ".5g"),
        "\nmodes/mode.pvd walks the modes in ParaView (point data `shape`; Warp By Vector).\n",
        *[f"![{p}]({p})\n" for p in pictures], footer()])


def solve_scene(req: RunRequest) -> SceneResult:
    """The ``modal`` kind without files."""
    t0 = time.perf_counter()
    s = req.composed.structure
    md = scene_modes(req.scene, s)
    return SceneResult(req.scene, "modal", _summary(req.scene, s, md, time.perf_counter() - t0 + req.build_s),
                       modes=md)


def run(req: RunRequest) -> SceneResult:
    """The ``modal`` kind's run (:mod:`.kinds`)."""
    assert req.out is not None
    res = solve_scene(req)
    md, s, out = res.modes, req.composed.structure, req.out
    assert md is not None
    o = req.scene.output
    bad = [j for j in o["animate"] if j > md.eigenvalues.size]
    if bad:
        raise req.scene.error("[output] animate", f"mode {bad[0]} was not computed (n_modes = {md.eigenvalues.size})")
    _modes_csv(out, md)
    if o["vtu"]:
        _vtus(out, s, md, list(o["animate"]))
    pictures = _pictures(out, req.scene, s, md) if req.plots_enabled and o["plots"] else []
    write_json(out / "summary.json", res.summary)
    write_text(out / "report.md", _report(res.summary, md, pictures))
    return res


def describe(scene: Scene, s: Mapping[str, Value]) -> str:
    """The CLI's line about a finished modal run."""
    f = [x for x in s["frequencies_hz"]][:6]
    return (f"{s['n_modes']} modes of {s['n_free_dofs']} free DOFs ({s['method']}); {s['n_zero_modes']} zero "
            f"({s['n_rigid_zero_modes']} rigid, {s['n_mechanism_zero_modes']} mechanisms); lowest [Hz]: "
            + ", ".join(f"{x:.4g}" for x in f))
