"""Matplotlib figures for the static reports (imported lazily; the Agg backend, no display needed)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import NDArray

from ..documents import Document, Value
from ..formats.files import atomic_path

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D

    from ..analysis.powerlaw import PowerLawFit
    from ..bloch import Dispersion
    from ..modal import FrequencyPath
    from ..studies.cases import PrismCurve

#: one line of a panel: x, y, matplotlib style, legend label
Series = tuple[NDArray[np.float64], NDArray[np.float64], str, str | None]

__all__ = ["plot_fits", "plot_mode", "plot_panels", "plot_prism", "plot_prism_sequence", "plot_work_precision",
           "plot_xy"]


class _Figures:
    """pyplot's figure constructors without pyplot: Figure objects on their own Agg canvas, so that a plot neither
    switches the user's backend nor registers figures in pyplot's global state."""

    @property
    def cm(self) -> ModuleType:
        import matplotlib.cm

        return matplotlib.cm

    @staticmethod
    def figure(figsize: tuple[float, float] | None = None) -> Figure:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig

    def subplots(self, figsize: tuple[float, float] | None = None) -> tuple[Figure, Axes]:
        """A figure with one axes."""
        fig = self.figure(figsize)
        return fig, fig.subplots()

    def grid(self, nrows: int, ncols: int, figsize: tuple[float, float] | None = None, *, sharex: bool = False,
             width_ratios: Sequence[float] | None = None, height_ratios: Sequence[float] | None = None
             ) -> tuple[Figure, NDArray[np.object_]]:
        """A figure with an (nrows, ncols) array of axes."""
        fig = self.figure(figsize)
        return fig, fig.subplots(nrows, ncols, squeeze=False, sharex=sharex, width_ratios=width_ratios,
                                 height_ratios=height_ratios)


def energy_cmap() -> Colormap:
    """inferno without its palest end, so that the most energetic members stay visible on a light background."""
    import matplotlib
    from matplotlib.colors import ListedColormap

    return ListedColormap(matplotlib.colormaps["inferno"](np.linspace(0.0, 0.85, 256)), name="inferno_dark")


def _plt() -> _Figures:
    return _Figures()


def _save(fig: Figure, path: str | os.PathLike[str], margins: dict[str, float] | None = None) -> Path:
    """Write the PNG atomically. Without ``margins`` the picture is cropped to its content (the tight bounding
    box, which costs a second layout pass); figures whose layout is fixed give their margins instead (a third to
    a half of a small figure's saving time; measured on the prism's figures)."""
    if margins is not None:
        fig.subplots_adjust(**margins)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=130, bbox_inches=None if margins is not None else "tight")
    return Path(path)


def _plain_log_labels(*axes: Axis) -> None:
    """Decade labels of a log axis as plain numbers (0.01, 1e+04) instead of mathtext 10⁻²: the first mathtext
    label costs a tenth of a second of parser set-up, a third of a small figure's drawing time."""
    from matplotlib.ticker import FuncFormatter, LogFormatter

    for axis in axes:  # minor ticks labelled (plainly) only where an axis spans less than about a decade
        axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        axis.set_minor_formatter(LogFormatter(labelOnlyBase=False))


def plot_fits(x: np.ndarray, y: np.ndarray, fits: Sequence[PowerLawFit], path: str | os.PathLike[str],
              xlabel: str = "strain ε", ylabel: str = "force F [N]", loglog: bool = False,
              title: str = "", c_unit: str = "N", sample_label: str = "tensfem") -> Path:
    """Samples with each window's power law c xⁿ overlaid (window shaded); ``c_unit`` labels c."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    sel = x > 0 if loglog else np.ones_like(x, dtype=bool)
    ax.plot(x[sel], y[sel], "k.", ms=2.5, label=sample_label)
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(fits), 1)))
    for f, col in zip(fits, colors, strict=False):
        lo = max(f.eps_lo, float(x[x > 0].min())) if loglog else f.eps_lo
        xx = np.geomspace(lo, f.eps_hi, 100) if loglog else np.linspace(lo, f.eps_hi, 100)
        ax.plot(xx, f.c * xx**f.n, "-", color=col, lw=2,
                label=f"[{f.eps_lo:g}, {f.eps_hi:g}]: c = {f.c:.4g}{' ' + c_unit if c_unit else ''}, n = {f.n:.3f}")
        ax.axvspan(f.eps_lo, f.eps_hi, color=col, alpha=0.07)
    if loglog:
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_labels(ax.xaxis, ax.yaxis)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or ("power-law fits, log–log axes" if loglog else "power-law fits (least squares on F)"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left")
    return _save(fig, path, dict(left=0.12, right=0.97, bottom=0.11, top=0.93))


def plot_prism(curve: PrismCurve, folder: str | os.PathLike[str]) -> dict[str, Path]:
    """Twist / base radius and member-group forces / lowest eigenvalue against ε."""
    plt = _plt()
    out: dict[str, Path] = {}
    folder = Path(folder)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(curve.eps, curve.twist_deg, "C0-")
    ax.set_xlabel("strain ε")
    ax.set_ylabel("twist angle [deg]", color="C0")
    ax.axhline(180, color="C0", ls=":", lw=1)
    ax2 = ax.twinx()
    ax2.plot(curve.eps, curve.base_radius * 1e3, "C1--")
    ax2.set_ylabel("base circumradius [mm]", color="C1")
    ax.set_title("t-prism: twist and base expansion under uniform compression")
    ax.grid(True, alpha=0.3)
    out["twist"] = _save(fig, folder / "twist.png", dict(left=0.1, right=0.89, bottom=0.12, top=0.92))
    fig, grid = plt.grid(2, 1, figsize=(6.4, 6.0), sharex=True)
    ax, axb = grid[:, 0]
    ax.plot(curve.eps, curve.bar_force, label="bars")
    ax.plot(curve.eps, curve.cross_cable_force, label="cross cables")
    ax.plot(curve.eps, curve.base_cable_force, label="base cables")
    ax.plot(curve.eps, curve.force, "k--", label="applied force F")
    ax.set_ylabel("axial force [N] (tension > 0)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title("member-group forces (mean per group)")
    axb.semilogy(curve.eps, np.maximum(curve.lowest_eigenvalue, 1e-300), "C3-")
    _plain_log_labels(axb.yaxis)
    axb.set_xlabel("strain ε")
    axb.set_ylabel("lowest eigenvalue of K_ff [N/m]")
    axb.grid(True, which="both", alpha=0.3)
    out["member_forces"] = _save(fig, folder / "member_forces.png",
                                 dict(left=0.12, right=0.97, bottom=0.08, top=0.95, hspace=0.12))
    out["deformation"] = plot_prism_sequence(curve, folder / "deformation.png")
    return out


def view_projection(elev_deg: float = 12.0, azim_deg: float = -60.0) -> np.ndarray:
    """The 3×2 orthographic projection of matplotlib's 3D view (elevation, azimuth): screen x, screen y."""
    el, az = math.radians(elev_deg), math.radians(azim_deg)
    return np.array([[-math.sin(az), -math.cos(az) * math.sin(el)],
                     [math.cos(az), -math.sin(az) * math.sin(el)],
                     [0.0, math.cos(el)]])


def plot_prism_sequence(curve: PrismCurve, path: str | os.PathLike[str],
                        strains: Sequence[float] = (0.0, 0.2, 0.4, 0.6, 0.8)) -> Path:
    """The prism's deformed shapes along its traced path (paper Fig. Prism_deformation): bars thick, cables thin
    (dashed: carrying no tension), at the traced points nearest to ``strains`` that the path reached.

    Drawn as orthographic projections (``view_projection``: elevation 12°, azimuth −60°) side by side on one 2D
    axes, with a 1 mm scale bar: the same picture as five 3D axes, in about a tenth of their drawing time."""
    from matplotlib.collections import LineCollection

    plt = _plt()
    pr = curve.prism
    s = pr.structure
    picks = sorted({int(np.argmin(np.abs(curve.eps - e))) for e in strains if e <= curve.eps.max() + 1e-9})
    P = view_projection()
    shapes = [curve.path.x[i] @ P * 1e3 for i in picks]  # mm, screen coordinates
    width = max(float(np.ptp(xy[:, 0])) for xy in shapes)
    bottom = min(float(xy[:, 1].min()) for xy in shapes)
    fig, ax = plt.subplots(figsize=(2.2 * len(picks), 3.0))
    members = np.asarray(s.members)
    for k, (i, xy) in enumerate(zip(picks, shapes, strict=True)):
        centre = 1.4 * width * k  # shapes side by side, each centred on its own slot
        placed = xy - [xy[:, 0].mean() - centre, 0.0]
        slack = ~s.is_bar & (curve.path.member_force[i] <= 0)
        for sel, color, lw, ls in ((s.is_bar, "k", 2.4, "-"), (~s.is_bar & ~slack, "C3", 1.0, "-"),
                                   (slack, "C3", 1.0, "--")):
            ax.add_collection(LineCollection(placed[members[sel]], colors=color, linewidths=lw, linestyles=ls))
        ax.text(centre, bottom - 0.9, f"ε = {curve.eps[i]:.2f}", ha="center", va="top", fontsize=9)
    y0 = bottom - 2.4
    ax.plot([-0.5 * width, -0.5 * width + 1.0], [y0, y0], "k-", lw=1.5)
    ax.text(-0.5 * width + 0.5, y0 - 0.4, "1 mm", ha="center", va="top", fontsize=8)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title("t-prism under uniform compression: bars black, cables red (dashed: no tension)", fontsize=9)
    return _save(fig, path)  # cropped: the equal aspect leaves a margin that depends on the shapes


def plot_mode(x: np.ndarray, members: np.ndarray, is_bar: np.ndarray, u: np.ndarray, path: str | os.PathLike[str],
              title: str = "", amplitude: float = 0.15, reference: str = "reference") -> Path:
    """A displacement mode drawn on the structure: the reference shape in grey (named ``reference`` in the
    title), the displaced one (u scaled to ``amplitude`` × the structure's size) with bars black and cables red."""
    plt = _plt()
    X = np.column_stack([x, np.zeros((x.shape[0], max(0, 2 - x.shape[1])))])
    U = np.column_stack([u, np.zeros((u.shape[0], X.shape[1] - u.shape[1]))])
    size = float(np.ptp(X, axis=0).max()) or 1.0
    Y = X + amplitude * size * U / max(float(np.abs(U).max()), 1e-300)
    three = X.shape[1] == 3
    fig = plt.figure(figsize=(5.6, 4.6))
    ax = fig.add_subplot(projection="3d") if three else fig.add_subplot()
    for m, (a, b) in enumerate(members):
        ax.plot(*X[[a, b]].T, color="0.75", lw=0.8)
        ax.plot(*Y[[a, b]].T, color="k" if is_bar[m] else "C3", lw=2.2 if is_bar[m] else 1.0)
    if three:
        cast("Axes3D", ax).set_box_aspect(tuple(np.maximum(np.ptp(Y, axis=0), 1e-3 * size)))
    else:
        ax.set_aspect("equal")
    ax.set_title(title + f" (grey: {reference})", fontsize=9)
    return _save(fig, path)


def plot_panels(panels: Sequence[Document], path: str | os.PathLike[str], title: str = "") -> Path:
    """Side-by-side line plots; each panel: ``series`` [(x, y, style, label)], ``xlabel``, ``ylabel``, ``title``
    and optional ``marks`` [(x, label)] (labelled vertical lines), ``xscale``, ``yscale`` ("linear", "log") and
    ``ylim``."""
    plt = _plt()
    fig, axes = plt.grid(1, len(panels), figsize=(4.4 * len(panels), 3.8))
    for ax, p in zip(axes[0], panels, strict=True):
        for x, y, style, label in p["series"]:
            ax.plot(x, y, style, label=label, ms=3)
        for xm, label in p.get("marks", ()):
            ax.axvline(xm, color="0.4", ls=":", lw=1)
            ax.annotate(label, (xm, 0.03), xycoords=("data", "axes fraction"), xytext=(3, 0),
                        textcoords="offset points", fontsize=8, color="0.25")
        ax.set_xlabel(p["xlabel"])
        ax.set_ylabel(p["ylabel"])
        ax.set_title(p["title"], fontsize=9)
        ax.set_xscale(p.get("xscale", "linear"))
        ax.set_yscale(p.get("yscale", "linear"))
        if "ylim" in p:
            ax.set_ylim(*p["ylim"])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _finish(fig: Figure, ax: Axes, path: str | os.PathLike[str], xlabel: str, ylabel: str, title: str,
            legend_outside: bool = False) -> Path:
    """Labels, grid and legend of a line plot (beside the axes with ``legend_outside``), then save."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if legend_outside:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    else:
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_xy(series: Sequence[tuple[np.ndarray, np.ndarray, str, str]], path: str | os.PathLike[str],
            xlabel: str, ylabel: str, title: str = "", logx: bool = False, logy: bool = False,
            marks: Sequence[tuple[float, str]] = ()) -> Path:
    """Generic line plot: series of (x, y, style, label); ``marks``: labelled vertical lines (x, label)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for x, y, style, label in series:
        ax.plot(x, y, style, label=label, ms=3)
    for xm, label in marks:
        ax.axvline(xm, color="0.4", ls=":", lw=1)
        ax.annotate(label, (xm, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -12),
                    textcoords="offset points", fontsize=8, color="0.25")
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    return _finish(fig, ax, path, xlabel, ylabel, title)


def plot_work_precision(rows: Sequence[Document], path: str | os.PathLike[str], x: str, y: str,
                        group: str, xlabel: str, ylabel: str, title: str, floor: float | None = None,
                        order: str | None = None) -> Path:
    """Log–log scatter of y against x, one line per value of ``group`` (and the reference's floor, dotted).

    ``order``: the key the points of a line are joined in (the swept parameter, e.g. the step size), so that a
    measured x such as wall time, which need not be monotone in it, does not make the line double back; by
    default the points are joined in the order of x.

    Groups named "family: variant" share a marker per family and a colour per variant, so that more than ten
    lines stay distinguishable.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    groups = list(dict.fromkeys(r[group] for r in rows))
    styles = _family_styles(groups)
    for g in groups:
        sel = [r for r in rows if r[group] == g and r[y] > 0 and r[x] > 0]
        sel.sort(key=lambda r: r[order] if order else r[x])
        if sel:
            marker, colour = styles[g]
            ax.loglog([r[x] for r in sel], [r[y] for r in sel], marker=marker, ls="-", color=colour, label=str(g),
                      ms=4)
    if floor is not None and floor > 0:
        ax.axhline(floor, color="0.4", ls=":", lw=1, label=f"reference floor {floor:.1g}")
    ax.yaxis.label.set_fontsize(8)
    return _finish(fig, ax, path, xlabel, ylabel, title, legend_outside=len(groups) > 6)  # many lines: clear of them


def _family_styles(groups: Sequence[Value]) -> dict[Value, tuple[str, str]]:
    """(marker, colour) per group: groups named "family: variant" share a marker per family and a colour per
    variant; without families, one colour each."""
    families = list(dict.fromkeys(str(g).split(":")[0] for g in groups))
    variants = list(dict.fromkeys(str(g).split(":")[-1] for g in groups))
    markers = "os^vDP*X"
    if len(families) <= 1:
        return {g: ("o", f"C{i % 10}") for i, g in enumerate(groups)}
    return {g: (markers[families.index(str(g).split(":")[0]) % len(markers)],
                f"C{variants.index(str(g).split(':')[-1]) % 10}") for g in groups}


def plot_waveplot(times: np.ndarray, eps: np.ndarray, path: str | os.PathLike[str], n_curves: int = 8,
                  title: str = "") -> Path:
    """Strain profiles ε_i(t) at ``n_curves`` times, each offset vertically (the paper's waveplot).

    A prism that lost contact (ε < 0: the unilateral contact opened, e.g. the struck disc bouncing back) is drawn
    at 0; strains beyond 1 (a crushed prism of a run that stopped) and non-finite ones are drawn at 1. The offset is
    0.8 × the median of the per-frame maxima (the travelling wave), not the impact transient.
    """
    plt = _plt()
    idx = np.unique(np.linspace(0, len(times) - 1, n_curves).round().astype(int))
    fig, grid = plt.grid(1, 2, figsize=(10.5, 4.8), width_ratios=[2.3, 1])
    ax, az = grid[0]
    shown = np.clip(np.nan_to_num(eps, nan=1.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    amp = float(np.median(shown.max(axis=1))) if eps.size else 1.0
    off = 0.8 * amp if amp > 0 else 1.0
    for k, i in enumerate(idx):
        ax.plot(np.arange(eps.shape[1]), shown[i] + k * off, lw=1.0,
                color=plt.cm.viridis(k / max(len(idx) - 1, 1)))
        ax.text(eps.shape[1] * 1.005, k * off, f"t = {times[i]:.3f} s", fontsize=7, va="bottom")
    top = (len(idx) - 1) * off + max(float(shown.max()), off)
    ax.set_ylim(-0.05 * top, 1.08 * top)  # fixed: near-constant data (a run stopped at once) must not autoscale
    ax.set_xlabel("prism index (chain units)")
    ax.set_ylabel("compressive strain ε (offset per time; contact lost → 0)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    # right: the front-most pulse of each frame, centred on its peak, one marker per chain unit
    half = 12
    for k, i in enumerate(idx[1:], start=1):
        e = shown[i]
        front = np.flatnonzero(e > 0.5 * e.max()) if e.max() > 0 else np.array([], dtype=int)
        if front.size == 0:
            continue
        p = int(front.max())
        while p > 0 and e[p - 1] >= e[p]:
            p -= 1
        j = np.arange(max(p - half, 0), min(p + half + 1, e.size))
        az.plot(j - p, e[j], "o-", ms=3, lw=0.8, color=plt.cm.viridis(k / max(len(idx) - 1, 1)),
                label=f"{times[i]:.3f} s")
    az.set_xlabel("chain units from the peak")
    az.set_ylabel("compressive strain ε")
    az.set_title("leading wave, centred", fontsize=10)
    az.grid(True, alpha=0.3)
    if az.get_legend_handles_labels()[0]:
        az.legend(fontsize=6)
    else:
        az.text(0.5, 0.5, "no travelling pulse recorded", transform=az.transAxes, ha="center", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _finite(a: np.ndarray) -> np.ndarray:
    """Non-finite values (a run that blew up) drawn as 0."""
    return np.nan_to_num(np.asarray(a, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)


def _top(v: float) -> float:
    """The top of a colour scale: the data's, or 1 when the data hold nothing positive."""
    return v if math.isfinite(v) and v > 0 else 1.0


def plot_lattice_snapshots(snaps: Sequence[Document], members: np.ndarray, path: str | os.PathLike[str],
                           spacing: float, title: str = "", line: np.ndarray | None = None) -> Path:
    """Deformed 2D configurations coloured by member energy fraction (%), Ê_ccw annotated, window dashed.

    snaps : dicts with t, x (n_nodes, 2), fraction (n_members,), and optionally ``boxes``: (centre [lattice units],
        Ê_ccw) of each tracked wave (or a single ``centre`` and ``ehat``).
    line : nodes of the velocity profiles, marked on the first panel
    """
    plt = _plt()
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm

    n = len(snaps)
    x0 = snaps[0]["x"]
    aspect = (np.ptp(x0[:, 1]) + spacing) / (np.ptp(x0[:, 0]) + 2 * spacing)  # of each panel, equal axes
    fig, axes = plt.grid(n, 1, figsize=(11, n * (8.6 * aspect + 0.45) + 0.9), sharex=True)
    snaps = [dict(s, fraction=_finite(s["fraction"])) for s in snaps]
    vmax = _top(max(float(np.max(s["fraction"])) for s in snaps) * 100)
    norm = LogNorm(vmin=max(vmax * 1e-4, 1e-6), vmax=vmax)
    lc = None
    for ax, s in zip(axes[:, 0], snaps, strict=True):
        x = s["x"][:, :2]  # 3D: projection on the x–y plane
        seg = np.stack([x[members[:, 0]], x[members[:, 1]]], axis=1)
        order = np.argsort(s["fraction"])
        lc = LineCollection(list(seg[order]), array=np.maximum(s["fraction"][order] * 100, float(norm.vmin or 0)),
                            cmap=energy_cmap(), norm=norm, linewidths=0.8)
        ax.add_collection(lc)
        ax.set_xlim(x[:, 0].min() - spacing, x[:, 0].max() + spacing)
        ax.set_ylim(x[:, 1].min() - spacing * 0.5, x[:, 1].max() + spacing * 0.5)
        ax.set_aspect("equal")
        ax.set_yticks([])
        ax.set_facecolor("#f4f4f4")
        ax.set_title(f"t = {s['t']:.3f} s", fontsize=8, loc="left", pad=2)
        _wave_boxes(ax, s.get("boxes", [(s.get("centre"), s.get("ehat"))]), spacing)
        if line is not None and line.size and ax is axes[0, 0]:
            ax.plot(x[line, 0], x[line, 1], "o", color="C2", ms=1.8, label="nodes of the velocity profiles")
            ax.legend(fontsize=7, loc="lower right", framealpha=0.8)
    axes[-1, 0].set_xlabel("x [m]")
    fig.subplots_adjust(hspace=0.35)
    if lc is not None:
        fig.colorbar(lc, ax=axes[:, 0].tolist(), label="member energy fraction [%]", shrink=0.8, pad=0.015)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _wave_boxes(ax: Axes, boxes: Sequence[tuple[float | None, float | None]], spacing: float) -> None:
    """Each tracked wave's window (dashed) and its Ê_ccw, written above the panel (clear of the members and
    kept inside the panel's width)."""
    lo, hi = ax.get_xlim()
    labels: list[list[Value]] = []
    for centre, ehat in boxes:
        if centre is None or ehat is None or not np.isfinite(centre):
            continue
        c = centre * spacing
        ax.axvspan(c - 2.5 * spacing, c + 2.5 * spacing, fill=False, ls="--", ec="C0", lw=1)
        xt = float(np.clip(c, lo + 0.17 * (hi - lo), hi - 0.07 * (hi - lo)))  # clear of the time label
        labels.append([xt, "center", f"Ê_ccw = {100 * ehat:.1f} %"])
    labels.sort()
    for a, b in zip(labels, labels[1:], strict=False):  # two waves meeting: their labels side by side, not on top
        if b[0] - a[0] < 0.15 * (hi - lo):
            mid = 0.5 * (a[0] + b[0])
            a[:2], b[:2] = [mid - 0.005 * (hi - lo), "right"], [mid + 0.005 * (hi - lo), "left"]
    for xt, ha, text in labels:
        ax.annotate(text, (xt, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 2), textcoords="offset points",
                    ha=ha, va="bottom", fontsize=8, color="#1f3f8f", fontweight="bold", annotation_clip=False)


def animate_lattice(times: np.ndarray, xs: np.ndarray, fractions: np.ndarray, members: np.ndarray,
                    path: str | os.PathLike[str], spacing: float, max_frames: int = 60, fps: int = 10) -> Path:
    """GIF of the deformed lattice coloured by member energy fraction (Pillow writer, no external tools)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm

    idx = np.unique(np.linspace(0, len(times) - 1, min(max_frames, len(times))).round().astype(int))
    fractions = _finite(fractions)
    vmax = _top(float(fractions[idx].max()) * 100)
    norm = LogNorm(vmin=max(vmax * 1e-4, 1e-6), vmax=vmax)
    x0 = xs[0][:, :2]
    fig, ax = plt.subplots(figsize=(10, 2.2))
    ax.set_xlim(x0[:, 0].min() - spacing, x0[:, 0].max() + spacing)
    ax.set_ylim(x0[:, 1].min() - 0.5 * spacing, x0[:, 1].max() + 0.5 * spacing)
    ax.set_aspect("equal")
    ax.set_yticks([])
    lc = LineCollection([], cmap=energy_cmap(), norm=norm, linewidths=0.8)
    ax.add_collection(lc)
    title = ax.set_title("", fontsize=8, loc="left")
    fig.colorbar(lc, ax=ax, label="energy fraction [%]", shrink=0.8)

    def update(k: int) -> tuple[Artist, ...]:
        i = idx[k]
        x = xs[i][:, :2]
        lc.set_segments(list(np.stack([x[members[:, 0]], x[members[:, 1]]], axis=1)))
        lc.set_array(np.maximum(fractions[i] * 100, float(norm.vmin or 0)))
        title.set_text(f"t = {times[i]:.3f} s")
        return (lc, title)

    anim = FuncAnimation(fig, update, frames=len(idx), blit=False)
    with atomic_path(path) as tmp:
        gif = tmp.with_suffix(".gif")  # Pillow picks the format from the extension
        anim.save(str(gif), writer=PillowWriter(fps=fps))
        os.replace(gif, tmp)
    return Path(path)


#: marker and colour of each kind of mode in a spectrum
MODE_STYLES = {"elastic": ("o", "C0"), "rigid": ("s", "0.5"), "mechanism": ("D", "C1"), "unstable": ("v", "C3")}


def plot_spectrum(frequency_hz: np.ndarray, kinds: Sequence[str], path: str | os.PathLike[str],
                  title: str = "") -> Path:
    """Frequencies against mode number, one marker per kind of mode (zero modes at 0, unstable ones below);
    a symmetric-log axis when the nonzero frequencies span more than two decades."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    j = np.arange(1, len(kinds) + 1)
    k = np.asarray(kinds)
    for kind, (marker, colour) in MODE_STYLES.items():
        sel = k == kind
        if sel.any():
            ax.vlines(j[sel], 0, frequency_hz[sel], color=colour, lw=0.8)
            ax.plot(j[sel], frequency_hz[sel], marker, color=colour, ms=4, ls="none",
                    label=f"{kind} ({int(sel.sum())})")
    ax.axhline(0, color="0.3", lw=0.6)
    f = np.abs(frequency_hz[frequency_hz != 0])
    if f.size and f.max() > 100 * f.min():
        ax.set_yscale("symlog", linthresh=float(f.min()))
    if np.all(frequency_hz >= 0):
        ax.set_ylim(bottom=0)
    return _finish(fig, ax, path, "mode", "frequency [Hz]", title)


def plot_frequency_path(fp: FrequencyPath, path: str | os.PathLike[str], title: str = "") -> Path:
    """The lowest frequencies of a static path (a :class:`tensfem.modal.FrequencyPath`): against the load factor,
    and against the path step, with the located limit points and bifurcations marked (where the lowest one
    vanishes)."""
    plain = np.array([not e for e in fp.event])
    crit = ~plain
    f = fp.frequency_hz
    panels = []
    for x, xlabel in ((fp.load_factor, "load factor λ"), (fp.point, "path step")):
        lines: list[Series] = [(x[plain], f[plain, 0], "k.-", "lowest")]
        lines += [(x[plain], f[plain, j], "C0-", "higher" if j == 1 else None) for j in range(1, f.shape[1])]
        if crit.any():
            lines.append((x[crit], fp.nearest_zero_hz[crit], "rx", "limit point / bifurcation"))
        panels.append({"series": lines, "xlabel": xlabel, "ylabel": "frequency [Hz] (negative: unstable)",
                       "title": f"against the {xlabel.removesuffix(' λ')}"})
    return plot_panels(panels, path, title)


def _dispersion_axes(ax: Axes, d: Dispersion, bands: range, gaps: list[tuple[float, float]]) -> None:
    for j in bands:
        ax.plot(d.q_norm, d.frequency_hz[:, j], "-", color="C0", lw=1.0)
    for lo, hi in gaps:
        ax.axhspan(lo, hi, color="C1", alpha=0.25, lw=0)
    for i, _ in d.labels:
        ax.axvline(d.q_norm[i], color="0.4", lw=0.7)
    ax.set_xlim(float(d.q_norm[0]), float(d.q_norm[-1]))
    ax.grid(True, axis="y", alpha=0.3)


def plot_dispersion(d: Dispersion, path: str | os.PathLike[str], title: str = "") -> Path:
    """Bands against the distance along the wave-vector path (a :class:`tensfem.bloch.Dispersion`), the named
    points as vertical lines and the complete band gaps shaded. Where one gap spans more than half the range (the
    bars' axial bands far above the rest), the axis is broken there: the bands above it in a small upper panel."""
    plt = _plt()
    f, gaps = d.frequency_hz, d.band_gaps()
    span = float(f.max() - min(f.min(), 0.0)) or 1.0
    wide = max(gaps, key=lambda g: g[1] - g[0], default=None)
    n = f.shape[1]
    if wide is not None and wide[1] - wide[0] > 0.5 * span:
        split = int(np.sum(f.max(axis=0) <= wide[0]))
        fig, grid = plt.grid(2, 1, figsize=(6.4, 5.2), sharex=True, height_ratios=[1, 3])
        top, ax = grid[:, 0]
        _dispersion_axes(top, d, range(split, n), [g for g in gaps if g[0] >= wide[1]])
        _dispersion_axes(ax, d, range(split), [g for g in gaps if g[1] <= wide[0]])
        ax.set_ylim(top=wide[0] + 0.05 * (wide[0] - min(f.min(), 0.0)))
        top.set_title(title + f" (axis broken over the gap {wide[0]:.4g}–{wide[1]:.4g} Hz)", fontsize=9)
        top.set_ylabel("[Hz]")
    else:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        _dispersion_axes(ax, d, range(n), gaps)
        ax.set_title(title)
    if d.labels:
        ax.set_xticks([d.q_norm[i] for i, _ in d.labels], ["Γ" if n == "G" else n for _, n in d.labels])
        ax.set_xlabel("wave vector (named points of the Brillouin zone)")
    else:
        ax.set_xlabel("distance along the wave vectors [rad/m]")
    ax.set_ylabel("frequency [Hz]")
    return _save(fig, path)


def plot_gap_sweep(panels: Sequence[tuple[np.ndarray, Sequence[Sequence[tuple[float, float]]], str, str]],
                   path: str | os.PathLike[str], title: str = "") -> Path:
    """Band gaps against a parameter, one panel per (values, gaps per value, x label, panel title): each gap a
    vertical bar from its lower to its upper edge, log-scaled axes."""
    plt = _plt()
    fig, axes = plt.grid(1, len(panels), figsize=(4.6 * len(panels), 4.0))
    for ax, (values, gaps, xlabel, sub) in zip(axes[0], panels, strict=True):
        for v, gs in zip(values, gaps, strict=True):
            for lo, hi in gs:
                ax.plot([v, v], [lo, hi], "-", color="C1", lw=5, alpha=0.7, solid_capstyle="butt")
                ax.plot([v, v], [lo, hi], "_", color="k", ms=9)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("band gap [Hz] (lower to upper edge)")
        ax.set_title(sub, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)
