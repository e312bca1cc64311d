"""The 1D chain's wave analysis as a scene output (docs/physics.md §4): the leading wave, Nesterenko's
predictions from the spring law, the Rayleigh-line check, and the regularisation check over the
``[[laws.NAME.compare]]`` alternatives. Computations are :mod:`tensfem.analysis` functions; this module formats.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..analysis import ChainWaveAnalysis, analyse_chain_wave
from ..analysis.nesterenko import law_predictions, rayleigh_check
from ..documents import Document, Value
from ..dynamics import Trajectory
from ..laws import MemberLaw, TabulatedLaw
from ..scene.compose import Composed
from ..studies.reference import PRISM_WINDOWS
from .markdown import md_table

__all__ = ["ChainContext", "chain_context", "chain_results", "chain_summary"]

# the paper's fit windows of the t-prism curve (Sect. 2.1), for the Nesterenko predictions
PAPER_WINDOWS = tuple(zip(PRISM_WINDOWS[:-1], PRISM_WINDOWS[1:], strict=True))


class ChainContext:
    """What the chain analysis needs from the scene: precompression, disc mass, unit length, the spring law."""

    def __init__(self, c: Composed) -> None:
        s = c.structure
        if s.dim != 1:
            raise c.scene.error("[analysis] wave", f"\"chain\" analyses 1D chains; this structure is {s.dim}D")
        payload = c.built.payload
        self.eps0 = float(getattr(payload, "precompression", 0.0))
        self.mass = float(getattr(payload, "disc_mass", float(np.mean(s.node_mass[s.node_mass > 0]))))
        spacing = c.scene.analysis.get("spacing", c.built.spacing)
        self.a = float(spacing if spacing is not None else np.mean(s.rest_length))
        self.law: MemberLaw = s.laws[int(s.law[0])]
        self.n_units = s.n_members
        self.law_name = next((k for k, v in c.laws.items() if v is self.law), None)


def chain_context(c: Composed) -> ChainContext:
    return ChainContext(c)


def chain_results(ctx: ChainContext, traj: Trajectory) -> ChainWaveAnalysis:
    return analyse_chain_wave(traj.t, -traj.recorded("strain"), ctx.eps0, ctx.n_units)


def _branch(law: MemberLaw, wave: ChainWaveAnalysis, k_rayleigh: float, table: Mapping[str, Value]
            ) -> Document:
    """What the regularised branch looks like, and whether the run reached it (see :mod:`tensfem.laws`)."""
    row = {k: v for k, v in table.items() if k not in ("type", "members", "compare")}
    if not isinstance(law, TabulatedLaw):
        return row
    lock = law.eps_cut if law.regularization == "lock" else law.lock_strain  # where the stiff lock starts
    top = wave.max_strain
    return {**row, "lock_strain": law.lock_strain, "branch_slope_N": law.slope,
            "lock_slope_N": law.slope + law.lock_slope if law.lock_strain is not None else None,
            "branch_below_rayleigh_line": bool(law.slope < k_rayleigh) if math.isfinite(k_rayleigh) else None,
            "max_strain": top, "entered_regularised_range": bool(top > law.eps_cut),
            "reached_lock": bool(top > lock) if lock is not None else False}


def _nesterenko(ctx: ChainContext, wave: ChainWaveAnalysis, speed_m_s: float) -> Document:
    """Eqs. 1–3 with power laws fitted to the spring law: on the paper's windows and on [ε0, ε_m]."""
    law, eps_m = ctx.law, wave.amplitude
    out: Document = {"eps_m": eps_m, "eps0": ctx.eps0, "windows": []}
    if not isinstance(law, TabulatedLaw):
        out["note"] = "the spring law is not a tabulated compression law: no power-law predictions"
        return out
    if not (math.isfinite(eps_m) and eps_m <= law.eps_cut):
        out["note"] = (f"the leading-wave amplitude ε = {eps_m:.3g} lies beyond eps_cut = {law.eps_cut:g}, in the "
                       "regularised part of the law: fits of the static curve do not describe it")
        return out
    for p in law_predictions(law, PAPER_WINDOWS, ctx.mass, ctx.a, eps_m, ctx.eps0):
        row: Document = {"window": list(p.window), "c_N": p.c, "n": p.n, "wave_range": p.wave_range}
        if p.chain is not None:
            row.update(L_n_units=p.chain.wave_width_units, V_s_m_per_s=p.chain.solitary_speed,
                       V_s_units_per_s=p.chain.solitary_speed / ctx.a, c0_m_per_s=p.chain.sound_speed)
        out["windows"].append(row)
    if math.isfinite(speed_m_s):
        r = rayleigh_check(law, ctx.mass, ctx.a, speed_m_s, eps_m, ctx.eps0)
        out["rayleigh"] = {"slope_from_speed_N": r.slope_from_speed, "chord_of_traced_curve_N": r.chord,
                           "relative_difference": r.relative_difference}
    return out


def chain_summary(ctx: ChainContext, wave: ChainWaveAnalysis, law_table: Mapping[str, Value],
                  alternatives: Sequence[tuple[Mapping[str, Value], MemberLaw, ChainWaveAnalysis, Trajectory]]
                  ) -> Document:
    """The summary keys of the chain analysis (with the regularisation check over ``alternatives``)."""
    sp, a = wave.speed, ctx.a
    speed_m_s = sp.units_per_s * a if sp else math.nan
    k_r = ctx.mass * speed_m_s**2 / a
    cut = getattr(ctx.law, "eps_cut", math.inf)
    out: Document = {
        "wave_speed_units_per_s": sp.units_per_s if sp else None,
        "wave_speed_stderr_units_per_s": sp.stderr_units_per_s if sp else None,
        "wave_speed_m_per_s": speed_m_s if sp else None,
        "wave_speed_note": (f"units/s counts chain units (springs); m/s multiplies by the unit length a = {a:g} m "
                            "(the springs' rest length: the prism height h0 in the paper's chain), as the paper's "
                            "eqs. 1-3 do" + (f"; {wave.speed_error}" if wave.speed_error else "")),
        "wave_window_units": list(wave.window), "wave_support_units": wave.support,
        "wave_support_units_threshold_1e-3": wave.support_1e3, "wave_amplitude_strain": wave.amplitude,
        "wave_on_traced_curve": bool(wave.amplitude <= cut), "max_strain": wave.max_strain,
        "regularization": _branch(ctx.law, wave, k_r, law_table), "rayleigh_slope_N": k_r,
        "nesterenko": _nesterenko(ctx, wave, speed_m_s)}
    if alternatives:
        rows: list[Document] = []
        for table, law, alt, traj in alternatives:
            s2 = alt.speed
            rel = abs(s2.units_per_s / sp.units_per_s - 1) if (sp and s2) else math.nan
            rows.append({"law": _branch(law, alt, k_r, table), "wave_speed_units_per_s": s2.units_per_s if s2 else None,
                         "wave_amplitude_strain": alt.amplitude, "wave_support_units": alt.support,
                         "relative_speed_difference": rel, "status": traj.status, "message": traj.message})
        rels = [float(r["relative_speed_difference"]) for r in rows]
        out["regularization_check"] = {"alternatives": rows, "max_relative_speed_difference": max(rels),
                                       "independent": bool(all(math.isfinite(r) and r < 0.02 for r in rels))}
    return out


def _law_name(d: Mapping[str, Value]) -> str:
    if "regularization" not in d:
        return str(d.get("type", "law"))
    txt = f"{d['regularization']}, eps_cut {d['eps_cut']:g}, slope {d.get('branch_slope_N', math.nan):.3g} N"
    if d.get("lock_slope_N") is not None:
        txt += f", lock at {d['lock_strain']:g}"
    return txt


def chain_markdown(summary: Mapping[str, Value], wave: ChainWaveAnalysis) -> list[str]:
    md = ["## Leading wave\n",
          md_table(["quantity", "value"], [
              ["speed [units/s]", summary["wave_speed_units_per_s"] or "–"],
              ["speed [m/s] (a = unit length)", summary["wave_speed_m_per_s"] or "–"],
              ["support [units] (1 % of peak)", wave.support], ["support [units] (0.1 % of peak)", wave.support_1e3],
              ["amplitude ε", wave.amplitude], ["max strain anywhere", wave.max_strain]]),
          f"\n{summary['wave_speed_note']}.\n", "\n## Nesterenko (eqs. 1–3)\n"]
    ns = summary["nesterenko"]
    if "note" in ns:
        md.append(ns["note"] + ".\n")
    else:
        md += [f"Power laws F = c εⁿ fitted to the spring law; predictions at the measured amplitude "
               f"ε_m = {ns['eps_m']:.4g} (ε0 = {ns['eps0']:g}).\n",
               md_table(["fit window", "c [N]", "n", "L_n [units]", "V_s [units/s]"],
                        [[f"[{w['window'][0]:.3g}, {w['window'][1]:.3g}]" + (" (the wave's range)"
                                                                            if w["wave_range"] else ""),
                          w["c_N"], w["n"], w.get("L_n_units", "n ≤ 1"), w.get("V_s_units_per_s", "–")]
                         for w in ns["windows"]])]
        if "rayleigh" in ns:
            r = ns["rayleigh"]
            md.append("\nA steady wave lies on the Rayleigh line through (ε0, F0) and (ε_m, F(ε_m)), slope m c²/a: "
                      f"from the measured speed {r['slope_from_speed_N']:.4g} N, chord of the spring law "
                      f"{r['chord_of_traced_curve_N']:.4g} N (relative difference {r['relative_difference']:.2g}).\n")
    if "regularization_check" in summary:
        rc, reg = summary["regularization_check"], summary["regularization"]
        md += ["\n## Does the leading wave depend on the regularisation?\n",
               f"Rayleigh slope of the leading wave m c²/a = {summary['rayleigh_slope_N']:.4g} N.\n",
               md_table(["law past eps_cut", "speed [units/s]", "amplitude ε", "support [units]", "max strain",
                         "branch below Rayleigh line"],
                        [[_law_name(reg), summary["wave_speed_units_per_s"] or "–", wave.amplitude, wave.support,
                          reg.get("max_strain", "–"), reg.get("branch_below_rayleigh_line", "–")]]
                        + [[_law_name(r["law"]), r["wave_speed_units_per_s"] or "–", r["wave_amplitude_strain"],
                            r["wave_support_units"], r["law"].get("max_strain", "–"),
                            r["law"].get("branch_below_rayleigh_line", "–")] for r in rc["alternatives"]]),
               f"\nLargest relative speed difference {rc['max_relative_speed_difference']:.3g}: "
               + ("**independent** of the regularisation (< 2 %)." if rc["independent"] else
                  "**the leading wave depends on the regularisation**: a regularised branch steeper than the "
                  "Rayleigh line carries a faster family of waves that the static curve says nothing about "
                  "(see tensfem.laws).") + "\n"]
    return md
