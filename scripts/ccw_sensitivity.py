"""What the paper's compact-wave numbers depend on: write docs/ccw_sensitivity.md (generated, never typed).

Usage: python scripts/ccw_sensitivity.py [--docs docs]
Runs the 3×50 strip of scenes/strip3x50_v5.toml under each model variant of
:data:`tensfem.studies.ccw_sensitivity.MODEL_VARIANTS` and at the other speeds of Table 2, evaluates every reading
of the paper's definitions on the baseline run, and reports which readings bring s_V, δÊ_ccw and ε_m closest to
the paper while V̄_ccw stays within 1 %. About a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from tensfem import progress
from tensfem.analysis.ccw import ccw_statistics, track_ccw
from tensfem.formats.files import write_text
from tensfem.reports import plots
from tensfem.reports.markdown import footer, md_table
from tensfem.studies.ccw_sensitivity import Sensitivity, StripRun, VariantRow, closest, sensitivity
from tensfem.studies.reference import STRIP_EHAT_DROPS, STRIP_TABLE2

ROOT = Path(__file__).resolve().parents[1]
QUANTITIES = (("V_std", "s_V [m/s]", 1.0), ("dE", "δÊ_ccw [%]", 100.0), ("eps_m", "ε_m [%]", 100.0))


def _pct(v: float | None, scale: float = 100.0) -> str:
    return "–" if v is None else f"{scale * v:.4g}"


def _row_cells(r: VariantRow) -> list[str]:
    return [r.choice + (" **(default)**" if r.default else ""), _pct(r.V_mean, 1.0), _pct(r.V_std, 1.0),
            _pct(r.dE), _pct(r.eps_m), _pct(r.t_a, 1.0), _pct(r.t_b, 1.0), r.note]


def _readings(res: Sensitivity) -> list[str]:
    V, sV, em, dE = STRIP_TABLE2[5.0]
    head = ["reading", "V̄_ccw [m/s]", "s_V [m/s]", "δÊ_ccw [%]", "ε_m [%]", "t_a [s]", "t_b [s]", "note"]
    out = []
    for group in dict.fromkeys(r.group for r in res.rows if r.group not in ("model", "speed")):
        rows = [["**paper, Table 2**", f"{V:g}", f"{sV:g}", f"{dE:g}", f"{em:g}", "", "", ""]]
        rows += [_row_cells(r) for r in res.rows if r.group == group]
        out += [f"\n### {group}\n", md_table(head, rows)]
    return out


def _models(res: Sensitivity) -> str:
    V, sV, em, dE = STRIP_TABLE2[5.0]
    rows = [["**paper, Table 2**", f"{V:g}", f"{sV:g}", f"{dE:g}", f"{em:g}", "", ""]]
    for r, run in zip([r for r in res.rows if r.group == "model"], [u for u in res.runs if u.variant.v0 == 5.0],
                      strict=True):
        rows.append(_row_cells(r)[:5] + [f"{run.energy_drift:.2g}", f"{run.wall_s:.3g}"])
    return md_table(["model (v0 = 5 m/s, default readings)", "V̄_ccw [m/s]", "s_V [m/s]", "δÊ_ccw [%]", "ε_m [%]",
                     "energy drift", "run [s]"], rows)


def _speeds(res: Sensitivity) -> str:
    rows = []
    for u in _baseline(res):
        V, sV, em, dE = STRIP_TABLE2[u.variant.v0]
        en = u.energies
        st = ccw_statistics(track_ccw(en.t, en.fractions, u.position), u.spacing, u.part2_start, u.n_cols - 0.5)
        p = u.peaks
        rows.append([f"{u.variant.v0:g}", f"{V:g} / {st.V_mean:.4g}", f"{dE:g} / {100 * st.dE_rel:.3g}",
                     f"{100 * (st.E_a - st.E_b):.3g}", f"{em:g}", f"{100 * p.all_cables:.4g}",
                     f"{100 * p.without_struck_cell:.4g}", _pct(p.in_window)])
    table = md_table(["v0 [m/s]", "V̄_ccw paper / tensfem", "δÊ paper / tensfem [%]", "Ê_a − Ê_b [pts]",
                      "ε_m paper [%]", "ε_m all cables", "ε_m w/o struck cell", "ε_m over [t_a, t_b]"], rows)
    exps = ", ".join(f"{k}: {v:.2f}" for k, v in res.scaling.items())
    return table + f"\n\nExponent p of ε_m ∝ v0^p (least squares over the three speeds): {exps}.\n"


def _drops(res: Sensitivity) -> str:
    rows = []
    for run in res.runs:  # the paper's times are those of its 5 m/s figure
        if run.variant.v0 == 5.0:
            d = res.drops[run.variant.label]
            rows.append([run.variant.label] + [_pct(d.get(f"{a:g}-{b:g}")) for a, b in STRIP_EHAT_DROPS])
    rows.insert(0, ["**paper, Sect. 5.1**"] + [f"{v:g}" for v in STRIP_EHAT_DROPS.values()])
    return md_table(["run"] + [f"Ê drop {a:g} → {b:g} s [%]" for a, b in STRIP_EHAT_DROPS], rows)


def _verdicts(res: Sensitivity) -> list[str]:
    best = closest(res.rows)
    paper = dict(zip(("V_mean", "V_std", "eps_m", "dE"), STRIP_TABLE2[5.0], strict=True))
    default = {r.group: r for r in res.rows if r.default and r.group == "window"}["window"]
    lines = []
    for k, name, scale in QUANTITIES:
        r = best[k]
        if r is None:
            lines.append(f"* {name}: no reading keeps V̄_ccw within 1 %.")
            continue
        val, ref, dflt = scale * getattr(r, k), paper[k], scale * getattr(default, k)
        verdict = "closes the gap (within 25 %)" if abs(val / ref - 1) <= 0.25 else "does not close the gap"
        lines.append(f"* {name}: paper {ref:g}, default reading {dflt:.3g}; closest with V̄_ccw within 1 %: "
                     f"{val:.3g} ({r.group}: {r.choice}; run: {r.run}) — {verdict}.")
    return lines + _across_speeds(res)


def _baseline(res: Sensitivity) -> list[StripRun]:
    return sorted((u for u in res.runs if u.variant.safety == 0.2 and u.variant.handedness == 1
                   and u.variant.overlap_cables == 2), key=lambda u: -u.variant.v0)


def _across_speeds(res: Sensitivity) -> list[str]:
    runs = _baseline(res)
    if len(runs) < 2:
        return []
    rel, diff, paper = [], [], []
    for u in runs:
        en = u.energies
        st = ccw_statistics(track_ccw(en.t, en.fractions, u.position), u.spacing, u.part2_start, u.n_cols - 0.5)
        rel.append(100 * st.dE_rel)
        diff.append(100 * (st.E_a - st.E_b))
        paper.append(STRIP_TABLE2[u.variant.v0][3])
    speeds = " / ".join(f"{u.variant.v0:g}" for u in runs)

    def fmt(v: list[float]) -> str:
        return " / ".join(f"{x:.3g}" for x in v)

    worst = max(abs(d / p - 1) for d, p in zip(diff, paper, strict=True))
    out = [f"* δÊ_ccw at v0 = {speeds} m/s: paper {fmt(paper)} %; the relative change the text defines "
           f"{fmt(rel)} %; the difference Ê_a − Ê_b {fmt(diff)} points (at most {100 * worst:.0f} % from the paper's "
           "values). Table 2 heads its column ΔÊ_ccw while the text defines δÊ_ccw as a relative change; its numbers "
           "behave like the difference."]
    sc = res.scaling
    ours = [v for k, v in sc.items() if not k.startswith("paper")]
    if "paper (Table 2)" in sc and ours:
        out.append(f"* ε_m against v0: the paper's grows as v0^{sc['paper (Table 2)']:.2f}, every definition here "
                   f"as v0^{min(ours):.2f}–v0^{max(ours):.2f}; no reading of \"maximum cable strain\" changes how it "
                   "scales. The gap lies in the model (the reconstructed cell, docs/physics.md §5) or in what the "
                   "paper measured, not in which cables or which interval one takes.")
    return out


def _figure(run: StripRun, out: Path) -> Path:
    en = run.energies
    series = []
    for hw, style in ((1.5, ":"), (2.5, "-")):
        for k, centring in enumerate(("centroid", "peak", "front")):
            tr = track_ccw(en.t, en.fractions, run.position, half_width=hw, centring=centring)
            sep = np.where(np.isfinite(tr.centre) & (tr.centre >= 6), 100 * tr.energy_fraction, np.nan)
            series.append((en.t, sep, f"C{k}{style}", f"{2 * hw:g} spaces, {centring}"))
    st = ccw_statistics(track_ccw(en.t, en.fractions, run.position), run.spacing, run.part2_start,
                        run.n_cols - 0.5)
    return plots.plot_xy(series, out, "t [s]", "Ê_ccw [%]", "3×50 strip, 5 m/s: Ê_ccw under each window reading",
                         marks=[(st.t_a, "t_a"), (st.t_b, "t_b")])


def write_report(docs: Path) -> Sensitivity:
    """Run the study, write ``docs``/ccw_sensitivity.md and its figure, return the results."""
    t0 = time.perf_counter()
    res = sensitivity()
    fig = _figure(res.runs[0], docs / "figures" / "ccw_sensitivity_windows.png")
    md = ["# What the paper's compact-wave numbers depend on\n",
          "Generated by `python scripts/ccw_sensitivity.py` "
          f"({time.perf_counter() - t0:.0f} s on this machine); every tensfem number below was computed by that run. "
          "The 3×50 strip of `scenes/strip3x50_v5.toml` (docs/physics.md §5, §7) is run once per model variant; "
          "every reading of the paper's definitions (docs/physics.md §8) is evaluated on the same recorded frames of "
          "the baseline run, one group at a time with the others at their defaults "
          "(`tensfem/studies/ccw_sensitivity.py`). ε_m is the maximum over every step, whatever the cadence.\n",
          "## Verdict\n", *_verdicts(res),
          "\nThe defaults follow the paper's words literally (five lattice spaces; t_a when the whole window is in "
          "Part 2, t_b when its front reaches the base; the relative change the text defines); the text fixes neither "
          "the window's centring nor the sampling behind s_V, so no other reading is adopted.\n",
          "## Model variants\n", _models(res),
          "\n## Readings of the definitions (baseline run, v0 = 5 m/s)\n", *_readings(res),
          f"\n![Ê_ccw by window reading](figures/{fig.name})\n",
          "## Across the speeds of Table 2\n", _speeds(res),
          "\n## Ê_ccw sampled at the paper's snapshot times (wave followed through its reflection)\n", _drops(res),
          footer()]
    write_text(docs / "ccw_sensitivity.md", "\n".join(md))
    print(f"wrote {docs / 'ccw_sensitivity.md'}")
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quiet", action="store_true", help="no progress bars or lines")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    a = ap.parse_args()
    progress.configure("off" if a.quiet else "auto", quiet=a.quiet)
    write_report(a.docs)


if __name__ == "__main__":
    main()
