"""The seed's periodic systems through the Bloch analysis (docs/bands.md, docs/physics.md §12): the prism chain's
band against its precompression, the 2D strip cell's and the 3D beam cell's gaps against their prestrain."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..dynamics.integrators import State

from ..bloch import Cell, Dispersion, dispersion, lattice_cell, q_path
from ..builders.beam3d import beam3d
from ..builders.chain import chain
from ..builders.strip2d import strip2d
from ..laws import MemberLaw
from .cases import prism_law

__all__ = ["BandSweep", "WaveSpectrum", "beam_cell", "beam_path", "chain_cell", "chain_cutoff", "chain_wave_spectra",
           "gap_sweep", "square_path",
           "strip_cell"]

FloatArray = NDArray[np.float64]


def chain_cell(law: MemberLaw, precompression: float) -> tuple[Cell, float, float]:
    """The chain's cell (one disc, one prism spring) cut from a short chain at ``precompression``; with the disc
    mass and the spring's tangent dF/dδ there, from the law's force by a central difference of 10⁻⁹ in strain
    (independent of the assembler's tangent; small, because the table's knots, where F'' jumps, make the
    difference's error proportional to its step)."""
    ch = chain(law, n_discs=9, precompression=precompression)
    a = ch.spacing * (1 - precompression)
    c = lattice_cell(ch.structure, [[a]])
    h = 1e-9 * ch.spacing
    rest, one, zero = np.array([ch.spacing]), np.ones(1), np.zeros(1)
    stretch = -ch.spacing * precompression
    f = [law.force(np.array([stretch + d]), rest, one, zero)[0][0] for d in (h, -h)]
    return c, ch.disc_mass, float((f[0] - f[1]) / (2 * h))


def chain_cutoff(precompressions: Sequence[float]) -> tuple[FloatArray, FloatArray]:
    """The top of the chain's band (at X) by Bloch, and 2√(k_t/m)/2π from the law's own slope."""
    law, _ = prism_law()
    bloch, exact = [], []
    for e in precompressions:
        c, m, kt = chain_cell(law, e)
        d = dispersion(c, [[np.pi / c.vectors[0, 0]]])
        bloch.append(d.frequency_hz[0, 0])
        exact.append(2 * np.sqrt(kt / m) / (2 * np.pi))
    return np.array(bloch), np.array(exact)


def strip_cell(prestrain: float = 1e-5) -> Cell:
    """The 2D strip's cell at ``prestrain`` (its builder's default: the paper's), cut from a 3 × 3 strip."""
    st = strip2d(3, 3, prestrain=prestrain)
    return lattice_cell(st.structure, np.eye(2) * st.spacing)


def beam_cell(prestrain: float = 0.01) -> Cell:
    """The 3D beam's primitive cell (face-centred cubic: its cells alternate in orientation) at ``prestrain``, cut
    from a 4 × 4 × 4 beam."""
    bm = beam3d(4, 4, 4, prestrain=prestrain)
    return lattice_cell(bm.structure, np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]]) * bm.spacing)


def beam_path(c: Cell, n_q: int = 60) -> tuple[FloatArray, tuple[tuple[int, str], ...]]:
    """X → Γ → L of the face-centred cubic zone (cube side 2a): X = (π/a)(1, 0, 0), L = (π/2a)(1, 1, 1)."""
    a = float(np.abs(c.vectors).max())
    X, L = np.pi / a * np.array([1.0, 0, 0]), np.pi / (2 * a) * np.ones(3)
    n = n_q // 2
    t = np.linspace(0, 1, n)[:, None]
    q = np.vstack([X * (1 - t), L * t[1:]])
    return q, ((0, "X"), (n - 1, "G"), (q.shape[0] - 1, "L"))


@dataclass(frozen=True)
class BandSweep:
    """Band gaps of a cell against a parameter: ``gaps[i]`` the [lower, upper] pairs at ``values[i]``, and the
    dispersion at each value."""

    values: FloatArray
    gaps: tuple[tuple[tuple[float, float], ...], ...]
    dispersions: tuple[Dispersion, ...]


Path = Callable[[Cell], tuple[FloatArray, tuple[tuple[int, str], ...]]]


def gap_sweep(make: Callable[[float], Cell], values: Sequence[float], path: Path) -> BandSweep:
    """``make(value)`` → a Cell, ``path(cell)`` → (q, labels): the gaps at each value."""
    ds = []
    for v in values:
        c = make(v)
        q, labels = path(c)
        ds.append(dispersion(c, q, labels=labels))
    return BandSweep(np.asarray(values, dtype=np.float64), tuple(tuple(d.band_gaps()) for d in ds), tuple(ds))


def square_path(c: Cell, n_q: int = 90) -> tuple[FloatArray, tuple[tuple[int, str], ...]]:
    return q_path(c, ["G", "X", "M", "G"], n_q)


@dataclass(frozen=True)
class WaveSpectrum:
    """A struck chain's leading wave against the chain's linear band: the impact speed ``v0`` [m/s]; the wave's
    speed ``speed`` [m/s] between two probe discs (the times of their velocity peaks); the middle probe's velocity
    pulse as the wave passes (from the first time its speed exceeds 1 % of its peak to the first time after the
    peak that it falls below, at most until the front reaches the far probe), its ``duration`` [s] and power
    spectrum (``frequency_hz``, ``power``: |FFT|², zero-padded, normalised to its largest value), the
    ``median_hz`` below which half its power lies, and ``above_cutoff``, the share of its power above the band's
    top."""

    v0: float
    speed: float
    duration: float
    frequency_hz: FloatArray
    power: FloatArray
    median_hz: float
    above_cutoff: float


@dataclass
class _Probe:
    """An observer that keeps, at every step, the time and the x-velocities of a few nodes only (a Recorder of
    "v" would keep every node's)."""

    nodes: tuple[int, ...]
    every: int = 1
    output: bool = False
    t: list[float] = field(default_factory=list)
    v: list[FloatArray] = field(default_factory=list)

    def next_due(self, k: int) -> int:
        return k + 1

    def __call__(self, run: object, k: int, s: State, last: bool) -> None:
        self.t.append(s.t)
        self.v.append(s.v[list(self.nodes), 0].copy())


def chain_wave_spectra(v0s: Sequence[float], precompression: float = 0.01, n_discs: int = 1200,
                       probes: tuple[int, int, int] = (100, 150, 200)) -> tuple[list[WaveSpectrum], float, float]:
    """The chain (the paper's, ``n_discs`` long: no reflection from its wall reaches the probes) struck at each of
    ``v0s``: the leading wave's speed between discs probes[0] and probes[2] and the velocity pulse of disc
    probes[1], against the cut-off frequency and the sound speed of the chain's cell at that precompression
    (returned with the spectra). Each run lasts until a front at the sound speed has passed the last probe."""
    from ..dynamics import TrussModel, simulate

    law, _ = prism_law()
    c, m, kt = chain_cell(law, precompression)
    a = float(c.vectors[0, 0])
    cutoff = 2 * np.sqrt(kt / m) / (2 * np.pi)
    c0 = a * np.sqrt(kt / m)
    ch = chain(law, n_discs=n_discs, precompression=precompression)
    model = TrussModel(ch.structure, ch.external_force)
    out = []
    for v0 in v0s:
        v = np.zeros_like(ch.x0)
        v[0, 0] = v0
        probe = _Probe(probes)
        simulate(model, ch.x0, v, 1.3 * probes[2] * a / c0, observers=[probe], safety=0.1)
        t, vel = np.asarray(probe.t), np.asarray(probe.v)
        hit = [int(np.argmax(np.abs(vel[:, i]))) for i in range(3)]
        speed = (probes[2] - probes[0]) * a / float(t[hit[2]] - t[hit[0]])
        out.append(_pulse_spectrum(v0, speed, t, vel[:, 1], hit[1], hit[2], cutoff))
    return out, float(cutoff), float(c0)


def _pulse_spectrum(v0: float, speed: float, t: FloatArray, v: FloatArray, peak: int, last: int, cutoff: float
                    ) -> WaveSpectrum:
    """The power spectrum of one disc's velocity pulse around index ``peak`` (uniform steps)."""
    small = np.abs(v) < 0.01 * abs(v[peak])
    start = int(np.flatnonzero(~small[:peak + 1])[0])
    after = np.flatnonzero(small[peak:last])
    end = peak + int(after[0]) if after.size else last
    pulse = v[start:end + 1]
    dt = float(np.mean(np.diff(t)))
    n = 16 * pulse.size
    p = np.abs(np.fft.rfft(pulse, n)) ** 2
    f = np.asarray(np.fft.rfftfreq(n, dt), dtype=np.float64)
    cum = np.cumsum(p) / p.sum()
    return WaveSpectrum(float(v0), float(speed), float(t[end] - t[start]), f, p / p.max(),
                        float(f[int(np.searchsorted(cum, 0.5))]), float(p[f > cutoff].sum() / p.sum()))
