"""What the paper's compact-wave numbers depend on (docs/physics.md §5, §8; docs/ccw_sensitivity.md).

The paper defines Ê_ccw, V_ccw, s_V, δÊ_ccw and ε_m in words (Sect. 5.1): "five lattice spaces embracing the
current configuration of the ccw", "t_a: the ccw has fully entered Part 2, t_b: it reaches the fixed base",
"maximum cable strain". Each phrase admits several readings, and the 2D cell is a reconstruction. This study
runs the 3×50 strip once per model variant (time step, handedness, overlap cables, v0) and evaluates every
reading of the definitions on the same recorded frames, so that the effect of each choice is measured apart from
the others. Nothing here is tuned: each row is one reading, computed the same way as the scene reports do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numpy.typing import NDArray

from ..analysis.ccw import (
    CENTRINGS,
    ENTRIES,
    EXITS,
    SPEED_SAMPLES,
    CcwStatistics,
    LatticeEnergies,
    PeakStrain,
    ccw_statistics,
    follow_from_end,
    peak_strains,
    track_ccw,
    trajectory_energies,
)
from ..builders.strip2d import strip2d
from ..dynamics import Recorder, TrussModel, simulate
from ..errors import ValidationError
from ..progress import task
from .reference import STRIP_EHAT_DROPS, STRIP_TABLE2

__all__ = ["MODEL_VARIANTS", "SPEEDS", "ModelVariant", "Sensitivity", "StripRun", "VariantRow", "analysis_rows",
           "closest", "peak_strain_scaling", "run_strip", "sampled_drops", "sensitivity"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ModelVariant:
    """One run of the strip: impact speed, the fraction of the critical step, the cell's handedness and the
    number of cables kept on the segment two cells share."""

    label: str
    v0: float = 5.0
    safety: float = 0.2
    handedness: int = 1
    overlap_cables: int = 2


@dataclass(frozen=True)
class StripRun:
    """The recorded frames of one run, with what the analyses need."""

    variant: ModelVariant
    energies: LatticeEnergies
    position: FloatArray  # member mid-points in lattice units
    n_cols: int
    spacing: float
    part2_start: float
    peaks: PeakStrain  # ε_m variants over the whole run (the [t_a, t_b] one over the default interval)
    energy_drift: float
    wall_s: float


def run_strip(variant: ModelVariant, *, rows: int = 3, cols: int = 50, part2_start: float = 18, t_end: float = 0.30,
              every: int = 100, backend: str = "auto") -> StripRun:
    """Run the 3×50 strip of scenes/strip3x50_v5.toml (right base fixed, the central left cell struck along +x)
    with ``variant``, recording positions, velocities and per-step strain peaks every ``every`` steps."""
    t0 = time.perf_counter()
    st = strip2d(rows, cols, handedness=variant.handedness, overlap_cables=variant.overlap_cables)
    s = st.structure
    fixed = s.fixed.copy()
    fixed[s.node_set("right_base")] = True
    s = s.replace(fixed=fixed)
    model = TrussModel(s)
    v = np.zeros_like(s.nodes)
    impact = s.node_set("impact")
    v[impact, 0] = variant.v0
    traj = simulate(model, s.nodes, v, t_end, integrator="pefrl", safety=variant.safety, backend=backend,
                    record=Recorder(every, ("x", "v", "strain_peak")))
    if not traj.success:
        raise ValidationError("run_strip", f"{variant.label}: {traj.message}")
    en = trajectory_energies(model, traj)
    position = 0.5 * (s.nodes[s.members[:, 0], 0] + s.nodes[s.members[:, 1], 0]) / st.spacing
    struck: NDArray[np.bool_] = np.asarray(np.isin(s.members, impact).any(axis=1))
    default = ccw_statistics(track_ccw(en.t, en.fractions, position), st.spacing, part2_start, cols - 0.5)
    assert traj.strain_peak is not None
    peaks = peak_strains(traj.t, traj.strain_peak, s.is_cable, struck, s.rest_length, s.lengths(),
                         (default.t_a, default.t_b))
    return StripRun(variant, en, position, cols, st.spacing, part2_start, peaks, traj.energy_drift,
                    time.perf_counter() - t0)


@dataclass(frozen=True)
class VariantRow:
    """One reading of the definitions on one run: V̄_ccw, s_V [m/s], δÊ_ccw and ε_m (fractions), with the
    interval [t_a, t_b] it used; ``note`` says why a value is missing."""

    group: str
    choice: str
    run: str
    V_mean: float | None = None
    V_std: float | None = None
    dE: float | None = None
    eps_m: float | None = None
    t_a: float | None = None
    t_b: float | None = None
    note: str = ""
    default: bool = False

    def distances(self, v0: float) -> dict[str, float | None]:
        """Relative distance to the paper's Table 2 row of ``v0`` for each quantity (None when missing)."""
        paper = dict(zip(("V_mean", "V_std", "eps_m", "dE"), STRIP_TABLE2[v0], strict=True))
        scale = {"V_mean": 1.0, "V_std": 1.0, "eps_m": 0.01, "dE": 0.01}  # Table 2 gives ε_m and δÊ in %
        out: dict[str, float | None] = {}
        for k, ref in paper.items():
            val = getattr(self, k)
            out[k] = None if val is None else abs(val - ref * scale[k]) / (ref * scale[k])
        return out


def _stats_row(group: str, choice: str, run: StripRun, compute: Callable[[], CcwStatistics],
               eps_m: float | None = None, default: bool = False) -> VariantRow:
    try:
        st = compute()
    except ValidationError as exc:
        return VariantRow(group, choice, run.variant.label, note=str(exc))
    return VariantRow(group, choice, run.variant.label, st.V_mean, st.V_std, st.dE_rel,
                      run.peaks.all_cables if eps_m is None else eps_m, st.t_a, st.t_b, default=default)


def _windows(run: StripRun, half_widths: Sequence[float]) -> list[VariantRow]:
    en, base = run.energies, run.n_cols - 0.5
    rows = []
    for hw in half_widths:
        for centring in CENTRINGS:
            tr = track_ccw(en.t, en.fractions, run.position, half_width=hw, centring=centring)
            rows.append(_stats_row("window", f"{2 * hw:g} lattice spaces, on the {centring}", run,
                                   partial(ccw_statistics, tr, run.spacing, run.part2_start, base),
                                   default=(hw == 2.5 and centring == "centroid")))
    return rows


def _intervals(run: StripRun) -> list[VariantRow]:
    en, base = run.energies, run.n_cols - 0.5
    tr = track_ccw(en.t, en.fractions, run.position)
    what = {"window": "whole window in Part 2", "centre": "centre in Part 2", "front": "front at the base",
            "farthest": "turning point"}
    rows = []
    for entry in ENTRIES:
        for exit in EXITS:
            label = f"t_a: {what[entry]}; t_b: {'centre at the base' if exit == 'centre' else what[exit]}"
            rows.append(_stats_row("interval", label, run, partial(
                ccw_statistics, tr, run.spacing, run.part2_start, base, entry=entry, exit=exit),
                default=(entry == "window" and exit == "front")))
    return rows


def _speeds(run: StripRun) -> list[VariantRow]:
    en, base = run.energies, run.n_cols - 0.5
    tr = track_ccw(en.t, en.fractions, run.position)
    what = {"passage": "slopes over one lattice passage (a / V)", "frames": "central differences of frames "
            "(every 100 steps)", "crossings": "a / time between arrivals at successive columns"}
    return [_stats_row("s_V sampling", what[how], run, partial(
        ccw_statistics, tr, run.spacing, run.part2_start, base, speed_samples=how), default=(how == "passage"))
        for how in SPEED_SAMPLES]


def _strains(run: StripRun) -> list[VariantRow]:
    p = run.peaks
    defs = (("all cables, whole run, from the rest length", p.all_cables),
            ("cables not attached to the struck nodes", p.without_struck_cell),
            ("all cables over [t_a, t_b]", p.in_window),
            ("all cables, from the initial length", p.from_initial_length))
    base = _stats_row("ε_m", "", run, lambda: ccw_statistics(
        track_ccw(run.energies.t, run.energies.fractions, run.position), run.spacing, run.part2_start,
        run.n_cols - 0.5))
    return [VariantRow("ε_m", label, run.variant.label, base.V_mean, base.V_std, base.dE, val, base.t_a, base.t_b,
                       default=(i == 0)) for i, (label, val) in enumerate(defs)]


def _differences(run: StripRun) -> list[VariantRow]:
    """δÊ as the text defines it, (Ê_a − Ê_b)/Ê_a, and as the difference Ê_a − Ê_b (Table 2 heads the column
    ΔÊ_ccw, in %)."""
    en = run.energies
    st = ccw_statistics(track_ccw(en.t, en.fractions, run.position), run.spacing, run.part2_start, run.n_cols - 0.5)
    def row(choice: str, dE: float, default: bool) -> VariantRow:
        return VariantRow("δÊ definition", choice, run.variant.label, st.V_mean, st.V_std, dE,
                          run.peaks.all_cables, st.t_a, st.t_b, default=default)

    return [row("relative: (Ê_a − Ê_b) / Ê_a (the text)", st.dE_rel, True),
            row("difference: Ê_a − Ê_b, in points of Ê", st.E_a - st.E_b, False)]


def analysis_rows(run: StripRun, half_widths: Sequence[float] = (1.5, 2.0, 2.5)) -> list[VariantRow]:
    """Every reading of the definitions on one run, one group at a time, the others at their defaults."""
    return _windows(run, half_widths) + _intervals(run) + _speeds(run) + _strains(run) + _differences(run)


def sampled_drops(run: StripRun, times: Sequence[float] = (0.073, 0.151, 0.210)) -> dict[str, float | None]:
    """The paper's two Ê_ccw drops (Sect. 5.1): between the first two and the last two of ``times``, on the wave
    followed from the impacted end through its reflection (None when the track does not cover a time)."""
    en = run.energies
    ft = follow_from_end(en.t, en.fractions, run.position, run.n_cols, "left")
    if ft is None:
        return {f"{a:g}-{b:g}": None for a, b in STRIP_EHAT_DROPS}
    ok = np.isfinite(ft.centre)
    at = {t: float(np.interp(t, en.t[ok], ft.energy_fraction[ok])) if en.t[ok].min() <= t <= en.t[ok].max()
          else None for t in times}
    out: dict[str, float | None] = {}
    for a, b in zip(times, times[1:], strict=False):
        ea, eb = at[a], at[b]
        out[f"{a:g}-{b:g}"] = None if ea is None or eb is None else (ea - eb) / ea
    return out


def peak_strain_scaling(runs: Sequence[StripRun]) -> dict[str, float]:
    """Exponent p of ε_m ∝ v0^p (least squares in log–log) for each ε_m definition, and for the paper's Table 2."""
    v = np.log([r.variant.v0 for r in runs])
    defs = {"all cables, whole run": lambda r: r.peaks.all_cables,
            "cables not attached to the struck nodes": lambda r: r.peaks.without_struck_cell,
            "all cables over [t_a, t_b]": lambda r: r.peaks.in_window,
            "paper (Table 2)": lambda r: STRIP_TABLE2[r.variant.v0][2]}
    out = {}
    for name, get in defs.items():
        vals = [get(r) for r in runs]
        if all(x is not None and x > 0 for x in vals):
            out[name] = float(np.polyfit(v, np.log(np.asarray(vals, dtype=np.float64)), 1)[0])
    return out


@dataclass
class Sensitivity:
    """The whole study: the runs, every reading on the 5 m/s runs, the drops and the ε_m scaling."""

    runs: list[StripRun] = field(default_factory=list)
    rows: list[VariantRow] = field(default_factory=list)
    drops: dict[str, dict[str, float | None]] = field(default_factory=dict)
    scaling: dict[str, float] = field(default_factory=dict)


MODEL_VARIANTS = (ModelVariant("docs/physics.md §5 (dt = 0.2 × critical)"),
                  ModelVariant("dt = 0.1 × critical", safety=0.1),
                  ModelVariant("mirror-image cell (handedness −1)", handedness=-1),
                  ModelVariant("one cable on each shared segment", overlap_cables=1))
SPEEDS = (ModelVariant("v0 = 3.75 m/s", v0=3.75), ModelVariant("v0 = 2.5 m/s", v0=2.5))


def sensitivity(variants: Sequence[ModelVariant] = MODEL_VARIANTS, speeds: Sequence[ModelVariant] = SPEEDS,
                progress: Callable[[str], None] | None = None, **run_kw: object) -> Sensitivity:
    """Run every model variant (and the baseline at the other speeds of Table 2) and evaluate every reading.

    The first variant is the baseline: all analysis readings are evaluated on it; the other model variants and
    the speeds are evaluated with the default readings only (their rows are the "model" group).
    """
    out = Sensitivity()
    todo = list(variants) + list(speeds)
    with task("ccw sensitivity", len(todo), "runs") as bar:
        for var in todo:
            if progress:
                progress(var.label)
            out.runs.append(run_strip(var, **run_kw))  # type: ignore[arg-type]
            bar.advance(1, var.label)
    for i, var in enumerate(todo):
        run = out.runs[i]
        out.drops[var.label] = sampled_drops(run)
        if i == 0:
            out.rows += analysis_rows(run)
        default = _strains(run)[0]
        out.rows.append(VariantRow("model" if var.v0 == 5.0 else "speed", var.label, var.label, default.V_mean,
                                   default.V_std, default.dE, default.eps_m, default.t_a, default.t_b,
                                   default=(i == 0)))
    baseline = [r for r in out.runs if r.variant.safety == 0.2 and r.variant.handedness == 1
                and r.variant.overlap_cables == 2]
    if len({r.variant.v0 for r in baseline}) >= 2:
        out.scaling = peak_strain_scaling(baseline)
    return out


def closest(rows: Sequence[VariantRow], v0: float = 5.0, speed_tolerance: float = 0.01
            ) -> dict[str, VariantRow | None]:
    """Per quantity (s_V, δÊ, ε_m): the row closest to the paper among those whose V̄_ccw stays within
    ``speed_tolerance`` of the paper's; on a tie the default reading."""
    def dist(r: VariantRow, k: str) -> float:
        d = r.distances(v0)[k]
        return math.inf if d is None else d

    ok = [r for r in rows if dist(r, "V_mean") <= speed_tolerance]
    out: dict[str, VariantRow | None] = {}
    for k in ("V_std", "dE", "eps_m"):
        cand = [r for r in ok if math.isfinite(dist(r, k))]
        # ties (to 0.1 % of the paper's value) go to the default reading
        out[k] = min(cand, key=lambda r: (round(dist(r, k), 3), not r.default)) if cand else None
    return out
