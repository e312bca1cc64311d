"""Run every scene of the paper that tensfem has and write docs/reproduction.md (generated, never typed).

Usage: python scripts/reproduce.py [--out out/reproduction] [--docs docs]
Two tables: every number the paper reports, beside tensfem's and their difference (with a line on what was tried
wherever they differ by more than 10 %), and the checks of tensfem's own that have no paper value. Also writes
docs/ccw_sensitivity.md (scripts/ccw_sensitivity.py), which the notes cite. Figures are copied to docs/figures/.
About 10 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ccw_sensitivity import write_report  # scripts/ccw_sensitivity.py, beside this file

from tensfem import progress
from tensfem.analysis.nesterenko import nesterenko
from tensfem.builders import prism
from tensfem.cli import main as cli
from tensfem.formats.files import read_csv, write_text
from tensfem.reports import plots
from tensfem.reports.markdown import footer, md_table
from tensfem.reports.static import write_prism_report
from tensfem.runs.runner import run_scene
from tensfem.scene.model import load_scene
from tensfem.studies.cases import trace_prism
from tensfem.studies.ccw_sensitivity import Sensitivity
from tensfem.studies.reference import (
    BEAM3D_EHAT,
    BEAM3D_EHAT_DROPS,
    CHAIN_WAVE_SUPPORT_UNITS,
    NESTERENKO_WIDTHS,
    PRISM_FITS,
    STRIP_COLLISION_EHAT_DROP,
    STRIP_EHAT_AT_0073,
    STRIP_EHAT_DROPS,
    STRIP_TABLE2,
    STRIP3x80_V_BEFORE_AFTER,
)

ROOT = Path(__file__).resolve().parents[1]
LARGE = 0.10  # a relative difference above this gets a line on what was tried
BEAM_DRIFT_WHY = ("PEFRL at 0.25 × critical: the bounded (h ω)⁴ oscillation of the stiff bar modes, not a drift; "
                  "benchmarks/README.md, 3D beams")


def rel(ours: float | None, paper: float) -> str:
    return "–" if ours is None else f"{100 * (ours / paper - 1):+.2f} %"


def large(ours: float | None, paper: float) -> bool:
    return ours is not None and abs(ours / paper - 1) > LARGE


@dataclass
class Report:
    """The two tables being filled: paper rows (quantity, paper, tensfem, difference, run time, source, what
    was tried) and own checks (quantity, value, what it is checked against, run time)."""

    out: Path
    figs: Path
    paper: list[list[Any]] = field(default_factory=list)
    own: list[list[Any]] = field(default_factory=list)
    times: dict[str, float] = field(default_factory=dict)  # whole-scene wall time of each scene run

    def compare(self, quantity: str, paper: float, ours: float | None, wall: float, source: str,
                tried: str = "", scale: float = 1.0) -> None:
        """A paper row; ``ours`` is None when tensfem has no value (the source then says why)."""
        val = None if ours is None else scale * ours
        self.paper.append([quantity, paper, "–" if val is None else val, rel(val, paper), wall, source,
                           tried if large(val, paper) or val is None else ""])

    def drift(self, name: str, summary: dict[str, Any], target: float, wall: float, why: str = "conservative"
              ) -> None:
        """An own-check row: the run's largest relative energy error against its target, met or not."""
        e = summary["energy_drift"]
        self.own.append([f"{name}: largest relative energy error", e,
                         f"target < {target:g} ({why}): {'met' if e < target else '**not met**'}", wall])

    def run(self, name: str) -> tuple[dict[str, Any], float]:
        t0 = time.perf_counter()
        r = dict(run_scene(load_scene(ROOT / "scenes" / f"{name}.toml"), self.out / name).summary)
        self.times[name] = time.perf_counter() - t0
        return r, self.times[name]

    def figure(self, name: str, png: str) -> None:
        if (self.out / name / png).exists():
            shutil.copy(self.out / name / png, self.figs / f"{name}_{png}")


def prism_rows(rep: Report) -> None:
    t0 = time.perf_counter()
    curve = trace_prism(prism(), eps_max=0.95, step=0.0025)
    s = write_prism_report(curve, rep.out / "prism", [0, 0.05, 0.1, 0.2, 0.3, 0.4])
    wall = rep.times["prism"] = time.perf_counter() - t0
    for fit, (lo, hi, c, n) in zip(s["fits"], PRISM_FITS, strict=True):
        rep.compare(f"t-prism fit [{lo:g}, {hi:g}]: c [N]", c, fit["c"], wall, "Sect. 2.1")
        rep.compare(f"t-prism fit [{lo:g}, {hi:g}]: n", n, fit["n"], wall, "Sect. 2.1")
    for png in ("force_fits.png", "deformation.png"):
        if (rep.out / "prism" / png).exists():
            shutil.copy(rep.out / "prism" / png, rep.figs / f"prism_{png}")
    for n, paper in NESTERENKO_WIDTHS:
        rep.compare(f"Nesterenko L_n / a for n = {n:g}", paper,
                    nesterenko(1.0, n, 1.0, 1.0, 0.1).wave_width_units, 0.0, "Sect. 2, eq. 2")


def two_string_rows(rep: Report) -> None:
    """The paper's two-string figure (Sect. 3): the cubic law of the unprestressed transverse push beside its
    Taylor form, the prestressed push with its initial slope, the horizontal push with its slack kink."""
    cases = (("transverse", 0.0, "sonic vacuum: cubic law"), ("transverse", 0.01, "prestressed: initial slope"),
             ("horizontal", 0.01, "along the strings: slack kink"))
    panels = []
    for direction, P, title in cases:
        folder = rep.out / f"two_string_{direction}_{P:g}"
        t0 = time.perf_counter()
        cli(["two-string", "--out", str(folder), "--prestrain", str(P), "--direction", direction, "--no-plots"])
        wall = rep.times[folder.name] = time.perf_counter() - t0
        c, summ = read_csv(folder / "curve.csv"), json.loads((folder / "summary.json").read_text())
        k, l0, lbar = summ["k_N_per_m"], summ["l0_m"], summ["lbar_m"]
        u = c["y_m" if direction == "transverse" else "x_m"]
        series = [(1e3 * u, c["force_N"], "k.", "tensfem"), (1e3 * u, c["exact_N"], "C1-", "exact")]
        marks = []
        if direction == "transverse":  # docs/physics.md §3: 2k(l0 − l̄)/l0 · y + k l̄/l0³ · y³
            series.append((1e3 * u, 2 * k * (l0 - lbar) / l0 * u + k * lbar / l0**3 * u**3, "C0--", "Taylor to y³"))
        else:
            marks.append((1e3 * (l0 - lbar), "one string slack"))
        panels.append(dict(series=series, xlabel=f"{'y' if direction == 'transverse' else 'x'} [mm]",
                           ylabel="force on the centre node [N]", title=f"{title} (P = {P:g})", marks=marks))
        rep.own.append([f"two-string, {direction}, P = {P:g}: max relative error against the exact law",
                        summ["max_relative_error"], "exact law (docs/physics.md §3)", wall])
    plots.plot_panels(panels, rep.figs / "two_string_composite.png", "two-string system (k = 1000 N/m, l0 = 10 mm)")


def chain_rows(rep: Report) -> None:
    ch, wall = rep.run("chain1d")
    lo, hi = CHAIN_WAVE_SUPPORT_UNITS
    sup = ch["wave_support_units"]
    rep.paper.append(["chain: leading-wave support [units]", f"{lo:g}–{hi:g}", sup,
                      "within" if lo <= sup <= hi else f"{sup - (lo if sup < lo else hi):+g} units", wall,
                      "Sect. 4; flat-topped wave of the traced curve, 1 % of the peak", ""])
    rep.own.append(["chain: leading-wave speed [m/s] (a = h0)", ch["wave_speed_m_per_s"], "–", wall])
    rep.own.append(["chain: leading-wave amplitude ε", ch["wave_amplitude_strain"],
                    "on the traced curve" if ch["wave_on_traced_curve"] else "beyond eps_cut (regularised)", wall])
    ray = ch["nesterenko"].get("rayleigh")
    if ray:
        rep.own.append(["chain: Rayleigh slope m c²/a from the speed [N]", ray["slope_from_speed_N"],
                        f"chord of the traced F(ε): {ray['chord_of_traced_curve_N']:.4g} N "
                        f"({100 * ray['relative_difference']:+.2f} %), a steady wave's identity", wall])
    for w in ch["nesterenko"].get("windows", []):
        if w["window"] == [0.2, 0.3] and "L_n_units" in w:
            rep.own.append(["chain: Nesterenko L_n of the [0.2, 0.3] fit [units]", w["L_n_units"],
                            f"the measured support {sup:g} units", wall])
    rc = ch.get("regularization_check")
    if rc:
        rep.own.append(["chain: leading-wave speed across regularisations (max rel. difference)",
                        rc["max_relative_speed_difference"],
                        f"independent of the law past eps_cut ({len(rc['alternatives']) + 1} laws, docs/physics.md §4)",
                        wall])
    rep.drift("chain1d", ch, 1e-4, wall, "PEFRL on a C¹ law")
    rep.figure("chain1d", "waveplot.png")


def _tried(sens: Sensitivity) -> dict[str, str]:
    """One line per Table 2 quantity on what the sensitivity study tried (docs/ccw_sensitivity.md)."""
    def span(group: str, attr: str, scale: float) -> str:
        vals = [scale * getattr(r, attr) for r in sens.rows if r.group == group and getattr(r, attr) is not None]
        return f"{min(vals):.3g}–{max(vals):.3g}"

    diff = next(r for r in sens.rows if r.group == "δÊ definition" and not r.default)
    one = next((r for r in sens.rows if r.group == "model" and "one cable" in r.choice), None)
    sc = sens.scaling
    ours = [v for k, v in sc.items() if not k.startswith("paper")]
    return {
        "V_std": f"sampling {span('s_V sampling', 'V_std', 1)} m/s, window readings {span('window', 'V_std', 1)} m/s; "
                 "the paper does not say how it sampled V_ccw (docs/ccw_sensitivity.md)",
        "dE": f"windows of 3–5 spaces on the centroid, peak or front: {span('window', 'dE', 100)} %; t_a/t_b rules: "
              f"{span('interval', 'dE', 100)} %; dt, handedness: no effect; read as the difference Ê_a − Ê_b it is "
              f"{100 * (diff.dE or 0):.3g} points at 5 m/s, within 25 % of Table 2 at all three speeds "
              "(docs/ccw_sensitivity.md)",
        "eps_m": "four definitions (cables, interval, reference length), every step: "
                 f"{span('ε_m', 'eps_m', 100)} % at 5 m/s; the paper's ε_m grows as "
                 f"v0^{sc.get('paper (Table 2)', float('nan')):.2f}, ours as v0^{min(ours, default=float('nan')):.2f}–"
                 f"{max(ours, default=float('nan')):.2f} under every definition"
                 + (f"; one overlap cable gives {100 * (one.eps_m or 0):.3g} % but V̄ {one.V_mean:.3g} m/s" if one and
                    one.V_mean else "") + " (docs/ccw_sensitivity.md)",
        "drops": "the same steady loss as δÊ; dt, handedness: no effect (docs/ccw_sensitivity.md)",
    }


def strip_rows(rep: Report, sens: Sensitivity) -> None:
    tried = _tried(sens)
    for v0, name in ((5.0, "strip3x50_v5"), (3.75, "strip3x50_v3p75"), (2.5, "strip3x50_v2p5")):
        r, wall = rep.run(name)
        V, sV, em, dE = STRIP_TABLE2[v0]
        tag = f"3×50, v0 = {v0:g}"
        rep.compare(f"{tag}: V̄_ccw [m/s]", V, r.get("ccw_speed_mean_m_per_s"), wall, "Table 2", r.get("ccw_note", ""))
        rep.compare(f"{tag}: s_V [m/s]", sV, r.get("ccw_speed_std_m_per_s"), wall,
                    "Table 2; slopes over one lattice passage", tried["V_std"])
        var = r.get("max_cable_strain_variants", {})
        rep.compare(f"{tag}: ε_m [%]", em, r["max_cable_strain"], wall,
                    "Table 2; all cables, every step; other definitions: "
                    + ", ".join(f"{100 * v:.4g}" for v in var.values() if v is not None), tried["eps_m"], 100)
        de = r.get("ccw_energy_change")
        rep.compare(f"{tag}: δÊ_ccw = (Ê_a − Ê_b)/Ê_a [%]", dE, de, wall, "Table 2 (the text's definition)",
                    tried["dE"], 100)
        if "ccw_energy_fraction_t_a" in r:
            rep.compare(f"{tag}: ΔÊ_ccw read as Ê_a − Ê_b [points]", dE,
                        r["ccw_energy_fraction_t_a"] - r["ccw_energy_fraction_t_b"], wall,
                        "Table 2 (its column heading)", tried["dE"], 100)
        if v0 == 5.0:
            _strip5_rows(rep, r, wall, tried)
        rep.drift(name, r, 1e-5, wall)


def _strip5_rows(rep: Report, r: dict[str, Any], wall: float, tried: dict[str, str]) -> None:
    at = r.get("ccw_energy_fraction_at", {})
    rep.compare("3×50, v0 = 5: Ê_ccw at t = 0.073 s [%]", 100 * STRIP_EHAT_AT_0073, at.get("0.073"), wall,
                "Sect. 5.1, Fig. strip2a", "", 100)
    for (a, b), paper in STRIP_EHAT_DROPS.items():
        ea, eb = at.get(f"{a:g}"), at.get(f"{b:g}")
        drop = None if ea is None or eb is None else (ea - eb) / ea
        rep.compare(f"3×50, v0 = 5: drop of Ê_ccw from {a:g} to {b:g} s [%]", paper, drop, wall,
                    "Sect. 5.1; the wave followed from the struck end through its reflection", tried["drops"], 100)
    V = r.get("ccw_speed_mean_m_per_s")
    if V:
        rep.paper.append(["3×50: variation of V_ccw over [t_a, t_b] (s_V / V̄, 5 m/s)", "< 1 %",
                          f"{100 * r['ccw_speed_std_m_per_s'] / V:.3g} %", "–", wall, "Sect. 5.1", tried["V_std"]])
    for png in ("snapshots.png", "ccw_energy.png", "correlation.png", "velocity_profiles.png"):
        rep.figure("strip3x50_v5", png)


def double_rows(rep: Report) -> None:
    for size in ("1x80", "3x80", "5x80"):
        name = f"strip{size}_double"
        r, wall = rep.run(name)
        tag = size.replace("x", "×")
        for wave, sfx in (("right-going", ""), ("left-going", "_left_going")):
            rep.compare(f"{tag} double impact: drop of Ê_ccw in the collision, {wave} wave [%]",
                        STRIP_COLLISION_EHAT_DROP[size], r.get("ccw_energy_drop_in_collision" + sfx), wall,
                        "Sect. 5.2; Ê averaged 6–10 columns before/after mid-length",
                        r.get("collision_note" + sfx, "the averaging band is the only reading tried; the followed "
                              "wave's Ê before the collision: "
                              f"{100 * r.get('ccw_energy_fraction_before_collision' + sfx, float('nan')):.3g} %"),
                        100)
        if size == "3x80":
            for label, key, ref in (("before", "ccw_speed_before_collision_m_per_s", STRIP3x80_V_BEFORE_AFTER[0]),
                                    ("after", "ccw_speed_after_collision_m_per_s", STRIP3x80_V_BEFORE_AFTER[1])):
                rep.compare(f"3×80 double impact: V_ccw {label} the collision [m/s]", ref, r.get(key), wall,
                            "Sect. 5.2 (at t = 0.150 / 0.187 s); here: slopes 6–10 columns from mid-length")
        rep.drift(name, r, 1e-5, wall)
        rep.figure(name, "snapshots.png")
        rep.figure(name, "ccw_energy.png")


def beam_rows(rep: Report, interface: str = "cross") -> None:
    """The 2×2×30 beam's rows with the "cross" interface (the shipped scenes) or the "diamond" one (their
    ``_diamond`` twins, issue 35)."""
    sfx_scene = "" if interface == "cross" else "_diamond"
    beam = "2×2×30 beam" + ("" if interface == "cross" else " (diamond)")
    single, double = f"beam2x2x30_single{sfx_scene}", f"beam2x2x30_double{sfx_scene}"
    r, wall = rep.run(single)
    note = f"reconstructed 3D cell and '{interface}' interface (docs/physics.md §6): weak evidence"
    at = r.get("ccw_energy_fraction_at", {})
    kept = ", ".join(f"{100 * v:.0f} % at {t} s" for t, v in at.items() if v is not None)
    rep.compare(f"{beam}: Ê_ccw before the fixed end [%]", 100 * BEAM3D_EHAT, r.get("ccw_energy_fraction_t_b"),
                wall, "Sect. 6; at t_b",
                f"the followed wave keeps {kept}; the paper's 38 % would need most of the energy gone before "
                "0.086 s. Tried: the documented struck set (every node of the first layer, docs/physics.md §7) with "
                "the 'cross' and the 'diamond' interfaces (both rows); the readings of the definitions, window, "
                "centring, Part 2's start, the junctions' kinetic energy, dt: docs/ccw_sensitivity_3d.md", 100)
    t_b = r.get("ccw_t_b")
    for (a, b), paper in BEAM3D_EHAT_DROPS.items():
        ea, eb = at.get(f"{a:g}"), at.get(f"{b:g}")
        drop = None if ea is None or eb is None else (ea - eb) / ea
        past = t_b is not None and b > t_b
        rep.compare(f"{beam}: drop of Ê_ccw over [{a:g}, {b:g}] s [%]", paper, drop, wall,
                    "Sect. 6; the wave followed from the struck end",
                    f"the window ends past t_b = {t_b:.3g} s: it spans the reflection at the fixed end, where the "
                    "energy of the followed wave depends on how it is followed (docs/physics.md §8); " + note
                    if past else note, 100)
    rep.own.append([f"{beam}: V_ccw [m/s]", r.get("ccw_speed_mean_m_per_s", "–"), "not reported by the paper",
                    wall])
    rep.drift(single, r, 1e-3, wall, BEAM_DRIFT_WHY)
    rep.figure(single, "render3d.png")
    rep.figure(single, "ccw_energy.png")
    d, wall = rep.run(double)
    for wave, sfx in (("right-going", ""), ("left-going", "_left_going")):
        vb, va = d.get("ccw_speed_before_collision_m_per_s" + sfx), d.get("ccw_speed_after_collision_m_per_s" + sfx)
        ok = vb is not None and va is not None
        change = None if vb is None or va is None else va / vb - 1
        rep.paper.append([f"{beam} double impact: V_ccw of the {wave} wave, before → after the collision",
                          "≈ constant", f"{vb:.3g} → {va:.3g} m/s" if ok else "–",
                          f"{100 * change:+.2f} %" if change is not None else "–", wall, "Sect. 6",
                          d.get("collision_note" + sfx, "") if not ok else
                          ("followed through the merge at its own speed (tests/test_lattice.py); the two struck "
                           "ends carry equal momentum (tests/test_builder_sets.py), and both waves lose speed alike "
                           "in the collision" if abs(change or 0) > LARGE else "")])
        drop = d.get("ccw_energy_drop_in_collision" + sfx)
        rep.own.append([f"{beam} double impact: drop of Ê_ccw in the collision, {wave} wave",
                        drop if drop is not None else "–", "not reported by the paper", wall])
    rep.drift(double, d, 1e-3, wall, BEAM_DRIFT_WHY)
    rep.figure(double, "snapshots.png")


FIGURES = (("prism force fits", "prism_force_fits.png"), ("prism deformation", "prism_deformation.png"),
           ("two-string system", "two_string_composite.png"), ("chain waveplot", "chain1d_waveplot.png"),
           ("3×50 at 5 m/s", "strip3x50_v5_snapshots.png"), ("Ê_ccw with t_a, t_b", "strip3x50_v5_ccw_energy.png"),
           ("energy correlation with A, B, C", "strip3x50_v5_correlation.png"),
           ("velocity profiles", "strip3x50_v5_velocity_profiles.png"),
           ("3×80 double impact", "strip3x80_double_snapshots.png"),
           ("3×80 double impact: both waves", "strip3x80_double_ccw_energy.png"),
           ("2×2×30 beam", "beam2x2x30_single_render3d.png"), ("2×2×30 beam Ê_ccw", "beam2x2x30_single_ccw_energy.png"),
           ("2×2×30 double impact", "beam2x2x30_double_snapshots.png"),
           ("2×2×30 beam, diamond interface", "beam2x2x30_single_diamond_render3d.png"),
           ("2×2×30 beam, diamond interface: Ê_ccw", "beam2x2x30_single_diamond_ccw_energy.png"),
           ("2×2×30 double impact, diamond interface", "beam2x2x30_double_diamond_snapshots.png"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quiet", action="store_true", help="no progress bars or lines")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "reproduction")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    a = ap.parse_args()
    progress.configure("off" if a.quiet else "auto", quiet=a.quiet)
    rep = Report(a.out, a.docs / "figures")
    rep.figs.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    sens = write_report(a.docs)
    t_sens = time.perf_counter() - t_start
    steps: list[Callable[[], None]] = [lambda: prism_rows(rep), lambda: two_string_rows(rep), lambda: chain_rows(rep),
                                       lambda: strip_rows(rep, sens), lambda: double_rows(rep),
                                       lambda: beam_rows(rep), lambda: beam_rows(rep, "diamond")]
    for step in steps:
        step()
    n_large = sum(1 for row in rep.paper if row[6])
    total = time.perf_counter() - t_start
    slowest = max(rep.times, key=rep.times.__getitem__)
    md = ["# Reproduction of the paper's numbers\n",
          "Generated by `python scripts/reproduce.py`; every tensfem value below was computed by that run. Wall times "
          "are whole-scene times on this machine (2 cores).\n",
          "## Every number the paper reports\n",
          f"The paper column holds the paper's numbers only. A difference above {100 * LARGE:.0f} % carries a line "
          f"on what was tried ({n_large} rows); the study behind those lines is docs/ccw_sensitivity.md. The 2D and "
          "3D cells are reconstructions (docs/physics.md §5–6).\n",
          md_table(["quantity", "paper", "tensfem", "difference", "run time [s]", "source / definition",
                    "what was tried"], rep.paper, ".4g"),
          "\n## Checks of tensfem's own (no paper value)\n",
          md_table(["quantity", "tensfem", "checked against", "run time [s]"], rep.own, ".4g"), "\n",
          "## Run times\n",
          f"Each scene's whole run (build, integration or path, analysis, files and pictures) on this machine; the "
          f"slowest is {slowest} ({rep.times[slowest]:.3g} s). The whole script took {total:.0f} s, of which "
          f"{t_sens:.0f} s for the sensitivity study (docs/ccw_sensitivity.md).\n",
          md_table(["scene", "wall [s]", "within 60 s"], [[n, t, "yes" if t <= 60 else "**no**"]
                                                        for n, t in rep.times.items()], ".3g"), "\n",
          *[f"![{alt}](figures/{png})\n" for alt, png in FIGURES if (rep.figs / png).exists()],
          footer()]
    write_text(a.docs / "reproduction.md", "\n".join(md))
    print(f"wrote {a.docs / 'reproduction.md'}")


if __name__ == "__main__":
    main()
