"""Ready-made static cases of the paper: the t-prism under uniform compression and the two-string system.

Both start from the exact zero-stiffness state and are traced by displacement control of a DOF group
(docs/physics.md §2–3): the prism's three top heights move together (every horizontal coordinate free, only the
planar rigid motions removed), the two-string's centre node moves transversally or horizontally.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..builders.prism import Prism, base_radius, prism, twist_angle
from ..builders.two_string import TwoString, exact_force
from ..documents import Document
from ..errors import ValidationError
from ..laws import TabulatedLaw
from ..statics import EquilibriumPath, LoadControl, StaticProblem, trace_path

__all__ = ["PrismCurve", "TwoStringCurve", "prism_curve", "prism_law", "pushed_strip", "trace_prism",
           "trace_two_string", "two_string_curve", "two_string_exact"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PrismCurve:
    """Force–strain response of a prism under uniform compression; arrays share the length of ``eps``."""

    prism: Prism
    path: EquilibriumPath
    eps: FloatArray
    force: FloatArray  # total compressive force on the top nodes [N]
    twist_deg: FloatArray
    base_radius: FloatArray  # [m]
    bar_force: FloatArray  # mean axial force per group [N], tension positive
    cross_cable_force: FloatArray
    base_cable_force: FloatArray
    lowest_eigenvalue: FloatArray

    def columns(self) -> dict[str, FloatArray]:
        return {"eps": self.eps, "force_N": self.force, "twist_deg": self.twist_deg,
                "lowest_eigenvalue": self.lowest_eigenvalue, "bar_force_N": self.bar_force,
                "cross_cable_force_N": self.cross_cable_force, "base_cable_force_N": self.base_cable_force,
                "base_radius_m": self.base_radius}


#: the most uniform steps a traced prism curve may take (about 15 s here; the default step takes 380)
MAX_PRISM_STEPS = 20_000


def trace_prism(p: Prism, eps_max: float = 0.95, step: float = 0.0025) -> PrismCurve:
    """Trace F(ε) of ``p`` with ε = (h0 − h)/h0 stepped uniformly by ``step`` up to ``eps_max``."""
    if not (0 < eps_max < 1):
        raise ValidationError("eps_max", f"must lie in (0, 1), got {eps_max!r}")
    if not (0 < step <= eps_max):
        raise ValidationError("step", f"must lie in (0, eps_max], got {step!r}")
    if eps_max / step > MAX_PRISM_STEPS:
        least = eps_max / MAX_PRISM_STEPS
        raise ValidationError("step", f"{step!r} gives {eps_max / step:.3g} steps to eps_max = {eps_max:g}, above "
                                      f"the limit of {MAX_PRISM_STEPS} (a step of at least {least:.3g})")
    s = p.structure
    d = np.zeros((s.n_nodes, 3))
    d[p.top, 2] = -p.height  # λ = ε: top nodes share the height h0 (1 − ε)
    # uniform steps (cut back only on failure): the fits depend on the sampling, so keep it on the grid
    fixed = LoadControl(step=step, max_step=step, target_iterations=25)
    path = trace_path(StaticProblem(s, prescribed=d), fixed, lam_max=eps_max,
                      max_steps=int(np.ceil(eps_max / step * 2)) + 10)
    return prism_curve(p, path)


def prism_curve(p: Prism, path: EquilibriumPath) -> PrismCurve:
    """The force–strain curve of a path along which λ = ε (the top nodes pushed down by λ h0 together)."""
    X = path.x
    t = path.member_force
    return PrismCurve(
        p, path, path.load_factor, -path.reactions[:, p.top, 2].sum(axis=1),
        np.array([twist_angle(x, p) for x in X]), np.array([base_radius(x, p) for x in X]),
        t[:, p.bars].mean(axis=1), t[:, p.cross_cables].mean(axis=1),
        t[:, np.r_[p.bottom_cables, p.top_cables]].mean(axis=1), path.lowest_eigenvalue)


#: TabulatedLaw's regularisation defaults, which prism_law forwards
_TAB: Document = {f.name: f.default for f in dataclasses.fields(TabulatedLaw)
                        if f.name in ("eps_cut", "regularization", "lock_factor", "min_slope_factor", "lock_strain")}


def prism_law(eps_max: float = 0.95, step: float = 0.0025, eps_cut: float = _TAB["eps_cut"],
              regularization: str = _TAB["regularization"], lock_factor: float = _TAB["lock_factor"],
              min_slope_factor: float = _TAB["min_slope_factor"], lock_strain: float | None = _TAB["lock_strain"]
              ) -> tuple[TabulatedLaw, float]:
    """The paper's t-prism F(ε), traced by the statics, as a tabulated chain law; returns (law, h0).

    The regularisation keywords are those of :class:`~tensfem.laws.TabulatedLaw`.
    """
    eps, force, height = _prism_samples(float(eps_max), float(step))
    law = TabulatedLaw(eps, force, eps_cut=eps_cut, regularization=regularization,  # type: ignore[arg-type]
                       lock_factor=lock_factor, min_slope_factor=min_slope_factor, lock_strain=lock_strain)
    return law, height


@functools.lru_cache(maxsize=16)
def _prism_samples(eps_max: float, step: float) -> tuple[FloatArray, FloatArray, float]:
    """The traced t-prism curve's samples (ε, F) and the prism's height, traced once per process for each
    (ε_max, step) and shared, read-only, by every scene and study that takes the law (composing a chain scene
    traced it each time: 0.2 s; issue 29)."""
    p = prism()
    c = trace_prism(p, eps_max=eps_max, step=step)
    if c.path.status != 0:
        raise ValidationError("chain.law", f"the prism curve could not be traced: {c.path.message}")
    eps, force = np.array(c.eps, dtype=np.float64), np.array(c.force, dtype=np.float64)
    eps.setflags(write=False)
    force.setflags(write=False)
    return eps, force, float(p.height)


@dataclass(frozen=True)
class TwoStringCurve:
    system: TwoString
    path: EquilibriumPath
    direction: str
    displacement: FloatArray  # y (transverse) or x (horizontal) of the centre node [m]
    force: FloatArray  # force on the centre node along the direction [N]
    exact: FloatArray

    @property
    def max_relative_error(self) -> float:
        m = np.abs(self.exact) > 0
        return float(np.max(np.abs(self.force[m] - self.exact[m]) / np.abs(self.exact[m]))) if m.any() else 0.0


def two_string_exact(u: FloatArray, ts: TwoString, direction: str) -> FloatArray:
    """Exact force for a centre displacement u: eq. 6 (transverse) or the bilinear horizontal law."""
    if direction == "transverse":
        return exact_force(u, ts.k, ts.l0, ts.lbar)
    left = ts.l0 + u  # left string stretched, right string shortened by a horizontal shift u
    right = ts.l0 - u
    t_left = np.where(left >= ts.lbar, ts.k * (left - ts.lbar), 0.0)
    t_right = np.where(right >= ts.lbar, ts.k * (right - ts.lbar), 0.0)
    return t_left - t_right


def trace_two_string(ts: TwoString, direction: Literal["transverse", "horizontal"] = "transverse",
                     u_max: float | None = None, step: float | None = None) -> TwoStringCurve:
    """Trace the two-string response from u = 0 (the exact, possibly zero-stiffness, start)."""
    if direction not in ("transverse", "horizontal"):
        raise ValidationError("direction", f"must be 'transverse' or 'horizontal', got {direction!r}")
    u_max = 0.5 * ts.l0 if u_max is None else float(u_max)
    step = u_max / 100 if step is None else float(step)
    d = np.zeros((3, 2))
    d[ts.centre, 1 if direction == "transverse" else 0] = 1.0
    fixed = LoadControl(step=step, max_step=step, target_iterations=25)
    path = trace_path(StaticProblem(ts.structure, prescribed=d), fixed, lam_max=u_max,
                      max_steps=int(np.ceil(u_max / step * 2)) + 10)
    return two_string_curve(ts, path, direction)


def two_string_curve(ts: TwoString, path: EquilibriumPath, direction: str) -> TwoStringCurve:
    """The force–displacement curve of a path along which λ is the centre node's displacement."""
    u = path.load_factor
    f = path.reactions[:, ts.centre, 1 if direction == "transverse" else 0]
    return TwoStringCurve(ts, path, direction, u, f, two_string_exact(u, ts, direction))


def pushed_strip(rows: int, cols: int, prestrain: float = 1e-5) -> tuple[StaticProblem, NDArray[np.bool_]]:
    """A strip of docs/physics.md §5 compressed along its length: the W corners of the first column held, the E corners
    of the last column pushed together along −x by λ [m] (a prescribed group), their y held.

    Returns the problem and the mask of the pushed nodes; the compressive reaction at λ is
    ``-path.reactions[i][pushed, 0].sum()``.
    """
    from ..builders.strip2d import strip2d

    st = strip2d(rows, cols, prestrain=prestrain)
    s = st.structure
    fixed = np.zeros_like(s.fixed)
    pushed = (st.node_col == cols - 1) & (st.corner == 3)
    fixed[(st.node_col == 0) & (st.corner == 1)] = True
    fixed[pushed, 1] = True
    d = np.zeros_like(s.nodes)
    d[pushed, 0] = -1.0
    return StaticProblem(s.replace(fixed=fixed), prescribed=d), pushed
