"""Stiff and extreme cases for the explicit integrator: what is accepted, refused or stopped, and why.

Each case runs through :func:`simulate` exactly as a user would; the table is generated, never typed.
"""

from __future__ import annotations

import math

import numpy as np

from ..builders import chain
from ..documents import Document
from ..dynamics import Recorder, TrussModel, critical_time_step, get_integrator, simulate
from ..errors import ValidationError
from ..progress import Task, task
from ..structure import Structure
from .cases import prism_law

__all__ = ["ENERGY_TOLERANCE", "stability_limits", "stability_table", "true_limit", "x_module"]

# a run is "accepted" only when its relative energy error stays below this (a conservative system)
ENERGY_TOLERANCE = 1e-3

# docs/physics.md §5 corner coordinates of the rotated 20 mm square (mm), counter-clockwise from the top
_CORNERS = np.array([[4.4721, 13.4164], [-13.4164, 4.4721], [-4.4721, -13.4164], [13.4164, -4.4721]]) * 1e-3


def x_module(bar_cable_ratio: float | None = None, prestrain: float = 1e-5, slack: bool = False) -> Structure:
    """One X-module (docs/physics.md §5): bars N–S and W–E (Ti ⌀1.75 mm), side cables (Nylon ⌀0.25 mm), its own
    self-stress from the cable prestrain (bars −√2 t). ``bar_cable_ratio`` rescales the bars' k."""
    X = _CORNERS
    C = np.array([[0, 2], [1, 3], [0, 1], [1, 2], [2, 3], [3, 0]])
    L = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
    EA_bar = 120e9 * math.pi * 1.75e-3**2 / 4
    EA_cab = 0.5e9 * math.pi * 0.25e-3**2 / 4
    EA = np.array([EA_bar, EA_bar, EA_cab, EA_cab, EA_cab, EA_cab])
    if bar_cable_ratio is not None:
        k = EA / L
        EA[:2] = bar_cable_ratio * k[2] * L[:2]
    t_cable = EA_cab * prestrain
    t = np.array([-math.sqrt(2) * t_cable] * 2 + [t_cable] * 4)
    rest = EA * L / (EA + t)
    if slack:
        rest[2:] = 1.1 * L[2:]
    mass = np.full(4, 0.742e-3 + 0.5 * 4420 * math.pi * 1.75e-3**2 / 4 * L[0])
    return Structure(X, C, ["bar", "bar", "cable", "cable", "cable", "cable"], axial_stiffness=EA,
                     rest_length=rest, node_mass=mass)


def _impact(s: Structure, v0: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    v = np.zeros_like(s.nodes)
    v[1, 0] = v0  # the W corner pushed in +x
    return s.nodes.copy(), v


def _row(case: str, detail: str, model: TrussModel, x0: np.ndarray, v0: np.ndarray, t_end: float, dt_factor: float,
         allow: bool = False, integrator: str = "verlet", max_steps: int = 40000) -> Document:
    scheme = get_integrator(integrator)
    est = critical_time_step(model, x0, scheme)
    dt = dt_factor * est.critical
    t_end = min(t_end, max_steps * dt)
    row: Document = dict(case=case, detail=detail, integrator=integrator, dt_factor=dt_factor, dt=dt,
                               critical_dt=est.critical, t_end=t_end)
    try:
        tr = simulate(model, x0, v0, t_end, integrator=integrator, dt=dt, allow_unstable=allow,
                      record=Recorder(every=100, fields=("strain",)), max_drift=0.5)
    except ValidationError as exc:
        row.update(outcome="refused", steps=0, energy_drift=math.nan, reason=str(exc))
        return row
    strain = np.abs(tr.strain).max() if tr.strain is not None else math.nan
    outcome = "stopped" if tr.status != 0 else ("accepted" if tr.energy_drift <= ENERGY_TOLERANCE else "inaccurate")
    reason = tr.message if outcome != "inaccurate" else (f"ran to its end, but the energy error {tr.energy_drift:.2g} "
                                                         f"exceeds {ENERGY_TOLERANCE:g}")
    row.update(outcome=outcome, steps=tr.n_steps, energy_drift=tr.energy_drift, max_abs_strain=float(strain),
               reason=reason)
    return row


def _bounded(model: TrussModel, x0: np.ndarray, v0: np.ndarray, t_end: float, factor: float, crit: float,
             integrator: str, max_steps: int, tolerance: float) -> bool:
    dt = factor * crit
    tr = simulate(model, x0, v0, min(t_end, max_steps * dt), integrator=integrator, dt=dt, allow_unstable=True,
                  max_drift=10.0)
    return tr.status == 0 and tr.energy_drift <= tolerance


def true_limit(model: TrussModel, x0: np.ndarray, v0: np.ndarray, t_end: float, integrator: str = "verlet",
               max_steps: int = 40000, tolerance: float = 0.5) -> float:
    """The largest dt / (estimated critical dt) for which the run stays bounded (energy error ≤ ``tolerance`` to its
    end), by bisection over [0.005, 2] to 1 % (nan: not even at 0.005): where the limit really lies for this run."""
    crit = critical_time_step(model, x0, get_integrator(integrator)).critical
    lo, hi = 0.005, 2.0
    if not _bounded(model, x0, v0, t_end, lo, crit, integrator, max_steps, tolerance):
        return math.nan
    while hi - lo > 0.01 * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _bounded(model, x0, v0, t_end, mid, crit, integrator, max_steps, tolerance) else (lo, mid)
    return lo


def stability_table(quick: bool = False) -> list[Document]:
    with task("stability table", 16, "cases") as bar:
        rows = _Rows(bar)
        _table(rows, 5000 if quick else 40000)
    return rows


class _Rows(list[Document]):
    """The table's rows; each one appended advances the progress bar."""

    def __init__(self, bar: Task) -> None:
        super().__init__()
        self.bar = bar

    def append(self, row: Document) -> None:
        super().append(row)
        self.bar.advance(1, str(row.get("detail", "")))


def _table(rows: _Rows, steps: int) -> None:
    # 1. time step relative to the critical one (X-module, 5 m/s impact)
    s = x_module()
    x0, v0 = _impact(s)
    m = TrussModel(s)
    for f in (0.5, 0.9, 1.0, 1.1):
        rows.append(_row("dt / critical", f"X-module, v0 = 5 m/s, dt = {f:g} × critical", m, x0, v0, 1.0, f,
                         max_steps=steps))
    rows.append(_row("dt / critical", "X-module, dt = 1.1 × critical with allow_unstable", m, x0, v0, 1.0, 1.1,
                     allow=True, max_steps=steps))
    rows.append(_row("dt / critical", "X-module, v0 = 5 m/s, PEFRL, dt = 0.2 × critical", m, x0, v0, 1.0, 0.2,
                     integrator="pefrl", max_steps=steps))
    # 2. stiffness ratios (bar k / cable k), 3. zero prestress and 4. all cables slack: PEFRL at 0.2 × critical
    cases = [("stiffness ratio", f"X-module, bar/cable k = 1e{e}", x_module(bar_cable_ratio=10.0**e))
             for e in (2, 4, 6, 8)]
    cases += [("zero prestress", "X-module, rest lengths = lengths", x_module(prestrain=0.0)),
              ("all cables slack", "X-module, cable rest lengths 1.1 l", x_module(slack=True))]
    for case, detail, s in cases:
        rows.append(_row(case, detail, TrussModel(s), *_impact(s), 1.0, 0.2, integrator="pefrl", max_steps=steps))
    # 5. crushing chain impacts
    law, _ = prism_law(regularization="lock")  # the stiff lock at eps_cut: the extreme case
    ch = chain(law, n_discs=100)
    model = TrussModel(ch.structure, ch.external_force)
    for v in (5.0, 10.0, 20.0, 50.0):
        vel = np.zeros_like(ch.x0)
        vel[0, 0] = v
        rows.append(_row("chain impact", f"100 discs, lock ×20, v0 = {v:g} m/s, PEFRL", model, ch.x0, vel, 0.02,
                         0.1, integrator="pefrl", max_steps=steps))


def stability_limits(quick: bool = False) -> list[Document]:
    """Where the stability limit really lies, against the estimate, for the X-module cases of the table: the largest
    dt / critical that stays bounded (energy error ≤ 0.5) and the largest that stays accurate (≤ 1e-3)."""
    steps = 5000 if quick else 40000
    out: list[Document] = []
    with task("stability limits", 3, "cases") as bar:
        rows = _Rows(bar)
        for detail, s in (("X-module, v0 = 5 m/s", x_module()), ("X-module, bar/cable k = 1e8", x_module(1e8)),
                          ("X-module, cable rest lengths 1.1 l", x_module(slack=True))):
            model = TrussModel(s)
            x0, v0 = _impact(s)
            rows.append(dict(detail=detail, integrator="verlet",
                             bounded=true_limit(model, x0, v0, 1.0, max_steps=steps, tolerance=0.5),
                             accurate=true_limit(model, x0, v0, 1.0, max_steps=steps, tolerance=ENERGY_TOLERANCE)))
        out.extend(rows)
    return out
