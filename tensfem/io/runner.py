"""``tensfem run SCENE --out DIR``: build, integrate, analyse and write what the scene asks for."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import fit_power_law, nesterenko, track_leading_wave, wave_speed
from ..builders import chain, prism_law
from ..dynamics import ChainModel, Observer, simulate
from ..dynamics.simulate import Trajectory
from ..errors import ValidationError
from .files import atomic_path, write_json, write_text
from .report import environment, footer, md_table
from .scene import Scene

__all__ = ["run_chain", "run_scene"]


def run_scene(scene: Scene, out: str | Path, progress: Callable[[float], None] | None = None,
              plots_enabled: bool = True) -> dict[str, Any]:
    if scene.structure == "chain":
        return run_chain(scene, out, progress, plots_enabled)
    raise ValidationError(f"{scene.source}: [scene] structure", f"no runner for {scene.structure!r}")


def _chain_once(scene: Scene, law_kw: Mapping[str, Any], progress: Callable[[float], None] | None,
                record_fields: tuple[str, ...]) -> dict[str, Any]:
    sp, lw, ig = scene.structure_params, scene.law, scene.integrator
    t0 = time.perf_counter()
    law, h0 = prism_law(step=lw["prism_step"], eps_cut=lw["eps_cut"], **law_kw)
    t_law = time.perf_counter() - t0
    ch = chain(law, n_discs=sp["n_discs"], disc_mass=sp["disc_mass"], spacing=sp["spacing"],
               precompression=sp["precompression"])
    model = ChainModel(ch.structure, law, ch.external_force)
    v0 = np.zeros_like(ch.x0)
    v0[0, 0] = scene.impact["v0"]
    fields = tuple(dict.fromkeys(("strain", *record_fields)))
    traj = simulate(model, ch.x0, v0, ig["t_end"], integrator=ig["method"],
                    dt=None if ig["dt"] == "auto" else float(ig["dt"]), safety=ig["safety"],
                    allow_unstable=ig["allow_unstable"], max_drift=ig["max_drift"],
                    observers=[Observer(every=scene.output["every"], fields=fields)], progress=progress)
    eps = -traj.array("strain")  # compressive strain of each prism
    times = traj.time("strain")
    waves = track_leading_wave(eps, sp["precompression"])
    pos = np.array([w.position if w is not None else np.nan for w in waves])
    n_units = sp["n_discs"] - 1
    lo, hi = min(50.0, 0.1 * n_units), 0.9 * n_units
    try:
        speed = wave_speed(times, pos, lo, hi)
    except ValidationError as exc:
        speed, speed_error = None, str(exc)
    else:
        speed_error = ""
    inside = [w for w, p in zip(waves, pos, strict=True) if w is not None and lo <= p <= hi]
    support = float(np.median([w.support for w in inside])) if inside else math.nan
    amplitude = float(np.median([w.amplitude for w in inside])) if inside else math.nan
    return dict(law=law, h0=h0, chain=ch, traj=traj, eps=eps, times=times, waves=waves, position=pos, speed=speed,
                speed_error=speed_error, support=support, amplitude=amplitude, law_s=t_law, window=(lo, hi),
                support_1e3=float(np.median([_support(e, sp["precompression"], 1e-3) for e in eps[-3:]]))
                if inside else math.nan)


def _support(e: np.ndarray, eps0: float, fraction: float) -> int:
    from ..analysis import leading_wave

    w = leading_wave(e, eps0, support_fraction=fraction)
    return 0 if w is None else w.support


def run_chain(scene: Scene, out: str | Path, progress: Callable[[float], None] | None = None,
              plots_enabled: bool = True) -> dict[str, Any]:
    """The 1D chain of PHYSICS.md §4; summary.json, requested fields (fields.npz), waveplot, report.md."""
    out = Path(out)
    lw = scene.law
    requested = tuple(scene.output["fields"])
    main = _chain_once(scene, {"regularization": lw["regularization"], "lock_factor": lw["lock_factor"]},
                       progress, requested)
    traj: Trajectory = main["traj"]
    a = float(scene.structure_params["spacing"])
    sp_ = main["speed"]
    summary: dict[str, Any] = {
        "scene": scene.name, "source": scene.source, "status": traj.status, "message": traj.message,
        "n_members": int(main["chain"].structure.n_members), "n_nodes": int(main["chain"].structure.n_nodes),
        "n_steps": traj.n_steps, "dt": traj.dt, "integrator": traj.method,
        "critical_dt": traj.timestep.critical if traj.timestep else None,
        "critical_dt_method": traj.timestep.method if traj.timestep else None,
        "wall_s": traj.wall_s, "law_wall_s": main["law_s"], "n_force_evaluations": traj.n_force,
        "energy_drift": traj.energy_drift, "energy0_J": traj.energy0,
        "wave_speed_units_per_s": sp_.units_per_s if sp_ else None,
        "wave_speed_stderr_units_per_s": sp_.stderr_units_per_s if sp_ else None,
        "wave_speed_m_per_s": sp_.units_per_s * a if sp_ else None,
        "wave_speed_note": ("units/s counts chain units (springs); m/s multiplies by the unit length a = h0 = "
                            f"{a:g} m, as the paper's eqs. 1-3 do" + (f"; {main['speed_error']}"
                                                                        if main["speed_error"] else "")),
        "wave_window_units": list(main["window"]),
        "wave_support_units": main["support"], "wave_support_units_threshold_1e-3": main["support_1e3"],
        "wave_amplitude_strain": main["amplitude"],
        "regularization": {"kind": lw["regularization"], "lock_factor": lw["lock_factor"], "eps_cut": lw["eps_cut"]},
        "units": "SI (m, N, kg, s)", "environment": environment(),
    }
    # Nesterenko prediction at the measured amplitude (only where the amplitude lies on the traced curve)
    law = main["law"]
    em = main["amplitude"]
    if math.isfinite(em) and em <= lw["eps_cut"]:
        e = np.linspace(max(0.5 * em, 1e-4), em, 50)
        fit = fit_power_law(e, law(e), float(e[0]), float(e[-1]))
        ch_ = nesterenko(fit.c, fit.n, scene.structure_params["disc_mass"], a, eps_m=em,
                         eps0=scene.structure_params["precompression"]) if fit.n > 1 else None
        summary["nesterenko"] = {"fit_window": [float(e[0]), float(e[-1])], "c_N": fit.c, "n": fit.n,
                                 **({"V_s_m_per_s": ch_.solitary_speed, "V_s_units_per_s": ch_.solitary_speed / a,
                                     "L_n_units": ch_.wave_width_units, "c0_m_per_s": ch_.sound_speed}
                                    if ch_ else {"note": "n ≤ 1: no solitary-wave prediction"})}
    else:
        summary["nesterenko"] = {"note": f"the leading-wave amplitude ε = {em:.3g} lies beyond eps_cut = "
                                         f"{lw['eps_cut']:g}, in the regularised part of the law: eqs. 1-3 "
                                         "(fitted on the static curve) do not apply"}
    if lw["compare_regularization"] != "none":
        alt = _chain_once(scene, {"regularization": lw["compare_regularization"],
                                  "lock_factor": lw["compare_lock_factor"]}, None, ())
        s1, s2 = main["speed"], alt["speed"]
        rel = abs(s2.units_per_s / s1.units_per_s - 1) if (s1 and s2) else math.nan
        summary["regularization_check"] = {
            "alternative": {"kind": lw["compare_regularization"], "lock_factor": lw["compare_lock_factor"]},
            "wave_speed_units_per_s": s2.units_per_s if s2 else None,
            "wave_amplitude_strain": alt["amplitude"], "wave_support_units": alt["support"],
            "relative_speed_difference": rel,
            "independent": bool(rel < 0.02) if math.isfinite(rel) else False,
            "max_strain": float(alt["eps"].max()),
        }
    summary["max_strain"] = float(main["eps"].max())
    # requested fields only
    if requested:
        arrays = {f"{f}": traj.array(f) for f in requested}
        arrays.update({f"t_{f}": traj.time(f) for f in requested})
        with atomic_path(out / "fields.npz") as tmp:
            with tmp.open("wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    write_json(out / "summary.json", summary)
    md = [f"# Scene `{scene.name}`: 1D chain of {scene.structure_params['n_discs']} discs and t-prisms\n",
          f"{traj.message}. Critical step {summary['critical_dt']:.4g} s ({summary['critical_dt_method']}), "
          f"dt = {traj.dt:.4g} s, integration loop {traj.wall_s:.2f} s, relative energy drift "
          f"{traj.energy_drift:.2e}.\n",
          "## Leading wave\n",
          md_table(["quantity", "value"], [
              ["speed [units/s]", summary["wave_speed_units_per_s"] or "–"],
              ["speed [m/s] (a = h0)", summary["wave_speed_m_per_s"] or "–"],
              ["support [units] (1 % of peak)", main["support"]],
              ["support [units] (0.1 % of peak)", main["support_1e3"]],
              ["amplitude ε", main["amplitude"]], ["max strain anywhere", summary["max_strain"]]]),
          f"\n{summary['wave_speed_note']}.\n",
          "\n## Nesterenko (eqs. 1–3)\n", "```\n" + "\n".join(f"{k}: {v}" for k, v in summary["nesterenko"].items())
          + "\n```\n"]
    if "regularization_check" in summary:
        rc = summary["regularization_check"]
        md += ["\n## Does the leading wave depend on the regularisation?\n",
               md_table(["law past eps_cut", "speed [units/s]", "amplitude ε", "support [units]"], [
                   [f"{lw['regularization']} (×{lw['lock_factor']:g})", summary["wave_speed_units_per_s"] or "–",
                    main["amplitude"], main["support"]],
                   [f"{rc['alternative']['kind']} (×{rc['alternative']['lock_factor']:g})",
                    rc["wave_speed_units_per_s"] or "–", rc["wave_amplitude_strain"], rc["wave_support_units"]]]),
               f"\nRelative speed difference {rc['relative_speed_difference']:.3g}: "
               + ("**independent** of the regularisation (< 2 %)." if rc["independent"] else
                  "**the leading wave depends on the regularisation**: its amplitude lies in the crushed range "
                  f"beyond eps_cut = {lw['eps_cut']:g}, where the static curve gives no information.") + "\n"]
    if plots_enabled and scene.output["waveplot"]:
        from .plots import plot_waveplot

        png = plot_waveplot(main["times"], main["eps"], out / "waveplot.png",
                            title=f"{scene.name}: compressive strain of each prism (offset per time)")
        md.append(f"\n![waveplot]({png.name})\n")
    md.append(footer())
    write_text(out / "report.md", "\n".join(md))
    return summary
