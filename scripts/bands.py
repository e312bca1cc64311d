"""The seed's periodic systems through the Bloch analysis: write docs/bands.md and its figures (generated, never
typed).

Usage: python scripts/bands.py [--docs docs] [--quiet]
The prism chain's band against its precompression (against 2√(k_t/m) from the law's own slope), the 2D strip
cell's and the 3D beam cell's bands at the paper's prestrain and their gaps against the prestrain
(docs/physics.md §12), and the struck chain's and strips' compact waves against their bands. About forty
seconds.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from tensfem import progress
from tensfem.bloch import dispersion, long_wave_speeds, q_path
from tensfem.formats.files import write_text
from tensfem.reports import plots
from tensfem.reports.markdown import footer, md_table
from tensfem.studies import bands
from tensfem.studies.cases import prism_law

ROOT = Path(__file__).resolve().parents[1]
PRECOMPRESSIONS = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
STRIP_PRESTRAINS = (1e-5, 1e-4, 1e-3, 1e-2)
BEAM_PRESTRAINS = (1e-3, 3e-3, 1e-2, 3e-2)


def _chain(figs: Path) -> list[str]:
    bloch, exact = bands.chain_cutoff(PRECOMPRESSIONS)
    law, _ = prism_law()
    c, m, kt = bands.chain_cell(law, 0.01)
    c0 = float(long_wave_speeds(c, [1.0])[0])
    series = []
    for e in (0.005, 0.01, 0.05):
        ce, _, _ = bands.chain_cell(law, e)
        q, _ = q_path(ce, ["G", "X"], 60)
        series.append((q[:, 0] * ce.vectors[0, 0] / np.pi, dispersion(ce, q).frequency_hz[:, 0], "-", f"ε0 = {e:g}"))
    plots.plot_panels([
        {"series": series, "xlabel": "q a / π", "ylabel": "frequency [Hz]", "title": "the chain's band"},
        {"series": [(np.array(PRECOMPRESSIONS), bloch, "o", "Bloch (top of the band, at X)"),
                    (np.array(PRECOMPRESSIONS), exact, "k-", "2√(k_t/m)/2π, k_t from the law")],
         "xlabel": "precompression ε0", "ylabel": "cut-off frequency [Hz]", "title": "cut-off against ε0"}],
        figs / "bands_chain.png", "prism chain (docs/physics.md §4, §12)")
    rows = [[e, b, x, abs(b / x - 1)] for e, b, x in zip(PRECOMPRESSIONS, bloch, exact, strict=True)]
    return ["## The prism chain\n",
            "One disc and one prism spring, cut from a short chain at each precompression ε0. The chain is "
            "monatomic, so it has one band and no gap: ω = 2√(k_t/m)|sin(qa/2)|. Its top, the cut-off frequency "
            "above which no linear wave travels, is checked against the law's own slope k_t = dF/dδ at ε0 (a "
            "central difference of the tabulated F, independent of the assembler).\n",
            md_table(["ε0", "Bloch cut-off [Hz]", "2√(k_t/m)/2π [Hz]", "relative difference"], rows, ".6g"),
            f"\nAt the paper's ε0 = 0.01 the long-wave (sound) speed is a√(k_t/m) = {c0:.4g} m/s (disc mass "
            f"{m:.4g} kg, k_t = {kt:.4g} N/m): the speed the nonlinear runs' leading waves are to be set against "
            "(docs/reproduction.md).\n",
            "![the chain's band](figures/bands_chain.png)\n"]


WAVE_SPEEDS = (0.001, 0.01, 0.1, 1.0, 5.0)  # impact speeds of the struck chain [m/s]


def _compact_waves(figs: Path) -> list[str]:
    """Where the struck chain's leading waves sit against its band (docs/physics.md §12)."""
    spectra, cutoff, c0 = bands.chain_wave_spectra(WAVE_SPEEDS)
    plots.plot_panels([
        {"series": [(w.frequency_hz, w.power, "-", f"v0 = {w.v0:g} m/s") for w in spectra],
         "marks": [(cutoff, "band top")], "xlabel": "frequency [Hz]", "ylabel": "power (normalised)",
         "title": "velocity pulse of disc 150", "xscale": "log", "yscale": "log", "ylim": (1e-8, 2.0)},
        {"series": [(np.array(WAVE_SPEEDS), np.array([w.speed / c0 for w in spectra]), "o-", "V / c0"),
                    (np.array(WAVE_SPEEDS), np.array([w.median_hz / cutoff for w in spectra]), "s-",
                     "median frequency / band top")],
         "xlabel": "impact speed v0 [m/s]", "ylabel": "ratio", "title": "speed and spectrum against the band",
         "xscale": "log"}], figs / "bands_compact_waves.png", "the struck chain's leading wave against its band")
    rows = [[w.v0, w.speed, w.speed / c0, 1e3 * w.duration, w.median_hz, w.median_hz / cutoff, w.above_cutoff]
            for w in spectra]
    return ["## Compact waves against the band\n",
            f"The chain at ε0 = 0.01 (1200 discs, so that no reflection from its wall reaches the probes) struck "
            f"on its first disc at {', '.join(f'{v:g}' for v in WAVE_SPEEDS)} m/s. The leading wave's speed V is "
            "timed between the velocity peaks of discs 100 and 200. The velocity pulse of disc 150 is cut where its "
            "speed exceeds 1 % of its peak, and its power spectrum is set against the band of the cell (its top "
            f"{cutoff:.4g} Hz, its sound speed c0 = {c0:.4g} m/s).\n",
            md_table(["v0 [m/s]", "V [m/s]", "V / c0", "pulse [ms]", "median frequency [Hz]",
                      "median / band top", "power above the band top"], rows, ".3g"),
            "\nA weak impact sends a linear wave: at the sound speed, a long dispersive pulse whose power lies "
            "inside the band. The stronger the impact, the faster and shorter the wave, and the more of its power "
            f"lies above the band's top ({100 * spectra[-2].above_cutoff:.0f} % at {spectra[-2].v0:g} m/s). Such a "
            "wave is supersonic and made mostly of frequencies that no linear wave of the chain carries, so little "
            "of its energy can leak into dispersing linear waves behind it: that is what keeps it compact. At "
            f"{spectra[-1].v0:g} m/s the wave reaches the regularised part of the prism law beyond the traced "
            "curve: it is the flat-topped wave of docs/physics.md §4, longer, with its power back towards the "
            "band.\n",
            "![compact waves against the band](figures/bands_compact_waves.png)\n"]


STRIP_SCENES = ("strip3x50_v2p5", "strip3x50_v3p75", "strip3x50_v5")  # the paper's struck strips (prestrain 1e-5)


def _strip_waves() -> list[str]:
    """The strip's compact waves against its cell's two acoustic branches along x."""
    from tensfem.runs.runner import run_scene
    from tensfem.scene.model import load_scene

    speeds = [np.sort(long_wave_speeds(bands.strip_cell(p), [1.0, 0.0])) for p in STRIP_PRESTRAINS]
    rows = [[p, v[0], v[1], v[1] / v[0] if v[0] > 0 else float("inf")] for p, v in zip(STRIP_PRESTRAINS, speeds,
                                                                                          strict=True)]
    waves = []
    for name in STRIP_SCENES:
        sc = load_scene(ROOT / "scenes" / f"{name}.toml")
        with tempfile.TemporaryDirectory() as tmp:  # the wave analysis is part of a run's outputs
            r = run_scene(sc, Path(tmp) / name, plots_enabled=False).summary
        waves.append([sc.impacts[0]["v0"], r["ccw_speed_mean_m_per_s"], r["ccw_speed_mean_m_per_s"] / speeds[0][0],
                      r["ccw_speed_mean_m_per_s"] / speeds[0][1]])
    soft, stiff = speeds[0]
    return ["## The strip's compact waves against its acoustic branches\n",
            "The strip cell has two acoustic branches along x. One is held by the cables' prestress alone: a "
            "mechanism of the X-module lattice that the geometric stiffness stiffens, with a long-wave speed that "
            "grows as the square root of the prestrain. The other runs through the members' axial stiffness and "
            "hardly depends on it (`long_wave_speeds`, the probe extrapolated to q → 0).\n",
            md_table(["cable prestrain", "soft branch [m/s]", "stiff branch [m/s]", "stiff / soft"], rows, ".4g"),
            "\nThe paper's struck 3 × 50 strips (prestrain 10⁻⁵, `scenes/strip3x50_v*.toml`, run here into a "
            "temporary folder) carry their compact waves at the ccw tracker's mean speed:\n",
            md_table(["v0 [m/s]", "V_ccw [m/s]", "V_ccw / soft branch", "V_ccw / stiff branch"], waves, ".4g"),
            f"\nThe compact waves travel between the two branches: {waves[0][2]:.0f}–{waves[-1][2]:.0f} times "
            f"the soft branch's long waves ({soft:.3g} m/s), and below the stiff branch ({stiff:.3g} m/s). On the "
            "branch that the prestress alone holds, a small prestress leaves the strip nearly a sonic vacuum, as "
            "for the chain's compact waves above its band: no linear wave of that branch keeps up with them. "
            "Faster linear precursors (through the stiff branch and the bars' axial bands) run ahead of them, so a "
            "node's first velocity peak does not time them; the ccw tracker follows the wave's energy.\n"]


def _lattice(name: str, figs: Path, cell: bands.Cell, path: bands.Path, sweep: bands.BandSweep,
             label: str, what: str) -> list[str]:
    q, labels = path(cell)
    d = dispersion(cell, q, labels=labels)
    plots.plot_dispersion(d, figs / f"bands_{name}.png", f"{label}: bands at the paper's prestrain")
    rows = [[v, len(g), ", ".join(f"{lo:.4g}–{hi:.4g}" for lo, hi in g) or "none"]
            for v, g in zip(sweep.values, sweep.gaps, strict=True)]
    gaps = d.band_gaps()
    width = d.frequency_hz.max(axis=0) - d.frequency_hz.min(axis=0)
    return [f"## {label}\n", what,
            f"At the paper's prestrain: {len(gaps)} complete gaps along the path, "
            + (", ".join(f"{lo:.4g}–{hi:.4g} Hz" for lo, hi in gaps) or "none") + ". "
            f"The widest band spans {width.max():.4g} Hz along the path (band {int(np.argmax(width)) + 1} of "
            f"{width.size}).\n",
            f"![{label} bands](figures/bands_{name}.png)\n",
            md_table(["prestrain", "gaps", "gaps [Hz]"], rows, ".3g"), ""]


def _finite_beam() -> str:
    """How many modes of a finite 2 × 2 × 2 beam (all free) lie on a level of the cell's flat bands."""
    from tensfem.builders.beam3d import beam3d
    from tensfem.modal import modes

    levels = np.unique(dispersion(bands.beam_cell(), [np.zeros(3)]).frequency_hz[0])
    levels = levels[levels > 0]
    f = modes(beam3d(2, 2, 2, prestrain=0.01).structure, n_modes=None).frequency_hz
    f = f[f > 0]
    on = int(np.sum(np.min(np.abs(f[:, None] / levels[None, :] - 1), axis=1) < 1e-6))
    return (f"Of the {f.size} nonzero modes of a finite, free 2 × 2 × 2 beam (`tf.modes`), {on} lie on one of "
            "the cell's band levels (to 10⁻⁶); the others involve its free faces (every cell of so small a beam "
            "has one).")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quiet", action="store_true", help="no progress bars or lines")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    a = ap.parse_args()
    progress.configure("off" if a.quiet else "auto", quiet=a.quiet)
    figs = a.docs / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    strip = bands.gap_sweep(bands.strip_cell, STRIP_PRESTRAINS, bands.square_path)
    beam = bands.gap_sweep(bands.beam_cell, BEAM_PRESTRAINS, bands.beam_path)
    plots.plot_gap_sweep([(strip.values, strip.gaps, "cable prestrain", "2D strip cell, Γ–X–M–Γ"),
                          (beam.values, beam.gaps, "cable prestrain", "3D beam cell, X–Γ–L")],
                         figs / "bands_gaps.png", "complete band gaps against the prestrain")
    md = ["# Bands of the seed's periodic systems\n",
          "Generated by `python scripts/bands.py`; every number below was computed by that run (docs/physics.md "
          "§12 for the method and its checks).\n",
          *_chain(figs),
          *_lattice("strip", figs, bands.strip_cell(), bands.square_path, strip, "The 2D strip cell",
                    "One X-module with its interface cables, cut from the interior of a 3 × 3 strip "
                    "(`scenes/strip_cell_dispersion.toml` runs the same cell as a scene).\n"),
          *_lattice("beam", figs, bands.beam_cell(), bands.beam_path, beam, "The 3D beam cell",
                    "The beam's cells alternate in orientation, so its primitive cell holds two of them on a "
                    "face-centred cubic lattice; it is cut from a 4 × 4 × 4 beam. Path X–Γ–L of that zone. Its "
                    "bands are flat: at the paper's state the interface cables start unstressed, and a "
                    "\"cross\" junction holds one cell's pair of face cables at right angles to the other's, so "
                    "to first order it passes no force from one cell to the next (each pair resists the junction's "
                    "motion only along itself). Small-amplitude waves do not cross the cells; the beam's waves in "
                    "the nonlinear runs travel through the finite-amplitude stiffening of those cables. "
                    + _finite_beam() + "\n"),
          "## Gap edges against the prestrain\n",
          "![gaps against prestrain](figures/bands_gaps.png)\n",
          *_compact_waves(figs),
          *_strip_waves(),
          "What is not here yet: the spectra of the strip's waves against its gaps, and the beam's waves (its "
          "bands are flat at the paper's state).\n",
          footer()]
    write_text(a.docs / "bands.md", "\n".join(md))


if __name__ == "__main__":
    main()
