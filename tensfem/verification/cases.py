"""The verification catalogue (docs/verification.md): each case's reference is a closed form, a published value
or an independent implementation, never a number tensfem computed before."""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from ..analysis import fit_windows, nesterenko
from ..assembly import Assembler
from ..bloch import cell, dispersion
from ..builders.prism import prism, twist_angle
from ..builders.two_string import two_string
from ..builders.von_mises import von_mises
from ..dynamics import Damping, Recorder, Striker, TrussModel, simulate, with_striker
from ..dynamics.drives import Actuator, Sine
from ..laws import BucklingBar, YieldingBar
from ..modal import modes
from ..selfstress import analyze_equilibrium, super_stability
from ..statics import ArcLength, DisplacementReaches, LoadControl, StaticProblem, settled, trace_path, trace_schedule
from ..statics.relax import relax
from ..structure import Structure
from ..studies.cases import PrismCurve, trace_prism, trace_two_string
from ..studies.dynamics_convergence import smooth_case
from ..studies.reference import NESTERENKO_WIDTHS, PRISM_FITS, PRISM_WINDOWS
from . import Check, case

DOC = "docs/verification.md"
#: a published two-parameter fit to a curve sampled at strains the paper does not give: tensfem's own c on the
#: first window moves by 5 % between sampling steps of 0.001 and 0.01, its n by 0.6 % (docs/verification.md §14)
FIT_TOL_C, FIT_TOL_N = 0.03, 0.015


# ---------------------------------------------------------------------------- statics
@case("two_string_cubic", "statics", f"the exact two-string law, eq. 6 of the seed paper ({DOC} §1)")
def two_string_cubic() -> list[Check]:
    curve = trace_two_string(two_string(), "transverse")
    return [Check("max relative error of F(u) along the path", 0.0, curve.max_relative_error, 1e-9, False)]


@case("von_mises_snap_through", "statics: arc-length, limit points",
      f"the von Mises truss's closed-form P(w) and limit load ({DOC} §2)")
def von_mises_snap_through() -> list[Check]:
    vm = von_mises()
    load = np.zeros((3, 2))
    load[2, 1] = -1.0
    path = trace_path(StaticProblem(vm.structure, load=load), ArcLength(step=0.005, max_step=0.02),
                      stop=lambda x, lam: vm.h - x[2, 1] > 2.2 * vm.h, max_steps=400)
    w = vm.h - path.x[:, 2, 1]
    p_max = float(vm.load_exact(vm.limit_points()[0]))
    limits = [e.load_factor for e in path.events if e.kind == "limit_point"]
    return [Check("max |λ − P(w)| / P_max along the path", 0.0,
                  float(np.abs(path.load_factor - vm.load_exact(w)).max()) / p_max, 1e-9, False),
            Check("first limit load [N]", p_max, limits[0] if limits else math.nan, 1e-8),
            Check("second limit load [N]", -p_max, limits[1] if len(limits) > 1 else math.nan, 1e-8)]


@case("star_dome_critical_points", "statics: bifurcations and limit points",
      f"Levy & Spillers' 24-member star dome against an independent symmetric model with its full Hessian "
      f"(tensfem/verification/dome.py; {DOC} §3)")
def star_dome_critical_points() -> list[Check]:
    from . import dome as ref

    s = Structure(ref.NODES, ref.MEMBERS, "bar", axial_stiffness=ref.EA,
                  fixed=np.r_[np.zeros((7, 3)), np.ones((6, 3))].astype(bool))
    f = np.zeros((13, 3))
    f[0, 2] = -1.0
    stop = DisplacementReaches(0, 2, -2.2 * ref.H_APEX - ref.H_APEX, terminal=True)
    path = trace_path(StaticProblem(s, load=f), ArcLength(step=0.25, max_step=1.0), events=[stop], max_steps=2000)
    crit = [e for e in path.events if e.kind in ("limit_point", "bifurcation")]
    expected = ref.critical_points()
    K = Assembler(s).tangent_stiffness_dense(s.nodes, reduced=True)
    linear = float(np.linalg.solve(K, f.ravel()[~s.fixed.ravel()])[2])
    out = [Check("linear apex deflection under a unit load [in/lbf]", ref.linear_apex_deflection(), linear, 1e-10),
           Check("critical points found", float(len(expected)), float(len(crit)), 0.0, False)]
    for i, (e, (lam, kind, _)) in enumerate(zip(crit, expected, strict=False)):
        out.append(Check(f"λ of critical point {i + 1} ({kind})", lam, e.load_factor if e.kind == kind else math.nan,
                         1e-6))
    return out


@case("star_dome_step_sizes", "statics: coarse arc-length steps",
      f"the star dome's 14 critical points (tensfem/verification/dome.py) found with arc-length steps of 0.1, 0.5 "
      f"and 1 in ({DOC} §3)", quick=False)
def star_dome_step_sizes() -> list[Check]:
    from . import dome as ref

    s = Structure(ref.NODES, ref.MEMBERS, "bar", axial_stiffness=ref.EA,
                  fixed=np.r_[np.zeros((7, 3)), np.ones((6, 3))].astype(bool))
    f = np.zeros((13, 3))
    f[0, 2] = -1.0
    expected = ref.critical_points()
    out = []
    for step in (0.1, 0.5, 1.0):
        stop = DisplacementReaches(0, 2, -2.2 * ref.H_APEX - ref.H_APEX, terminal=True)
        path = trace_path(StaticProblem(s, load=f), ArcLength(step=step, max_step=1.0), events=[stop],
                          max_steps=2000)
        crit = [e for e in path.events if e.kind in ("limit_point", "bifurcation")]
        worst = max((abs(e.load_factor / lam - 1) if e.kind == kind else math.inf
                     for e, (lam, kind, _) in zip(crit, expected, strict=False)), default=math.inf)
        out.append(Check(f"step {step:g} in: critical points found", float(len(expected)), float(len(crit)), 0.0,
                         False))
        out.append(Check(f"step {step:g} in: largest relative error of their λ", 0.0, worst, 1e-6, False))
    return out


@functools.cache
def _paper_prism_curve() -> PrismCurve:
    """The seed's t-prism traced to ε = 0.95 in steps of 0.0025 (as docs/reproduction.md traces it), once for the
    curve and the fits."""
    return trace_prism(prism(), eps_max=0.95, step=0.0025)


@case("t_prism_curve", "statics: the seed's t-prism",
      f"the t-prism compressed along its axis against an independent reduced model of three unknowns "
      f"(tensfem/verification/prism.py; {DOC} §14)")
def t_prism_curve() -> list[Check]:
    from . import prism as ref

    curve = _paper_prism_curve()
    p = curve.prism
    s = p.structure
    members = {kind: (float(s.axial_stiffness[idx[0]]), float(s.rest_length[idx[0]])) for kind, idx in
               (("bars", p.bars), ("cross", p.cross_cables), ("bottom", p.bottom_cables), ("top", p.top_cables))}
    F, alpha, base = ref.compressed(members, p.radius, p.height, math.radians(p.twist_deg), curve.eps[1:])
    at = [int(np.argmin(np.abs(curve.eps[1:] - e))) for e in (0.05, 0.1, 0.2, 0.4, 0.6, 0.9)]
    out = [Check(f"F at ε = {curve.eps[1 + i]:.2f} [N]", float(F[i]), float(curve.force[1 + i]), 1e-8) for i in at]
    i = at[2]
    out.append(Check("twist at ε = 0.2 [°]", math.degrees(float(alpha[i])), float(curve.twist_deg[1 + i]), 1e-10))
    out.append(Check("base radius at ε = 0.2 [m]", float(base[i]), float(curve.base_radius[1 + i]), 1e-10))
    return out


@case("t_prism_fits", "statics: the seed's t-prism fits (a reproduction)",
      f"the seed paper's power laws F = c εⁿ fitted to the t-prism's curve on five strain windows (Sect. 2.1; "
      f"{DOC} §14)")
def t_prism_fits() -> list[Check]:
    curve = _paper_prism_curve()  # the windows go to ε = 0.4
    out = []
    for fit, (lo, hi, c, n) in zip(fit_windows(curve.eps, curve.force, PRISM_WINDOWS, "linear"), PRISM_FITS,
                                   strict=True):
        out.append(Check(f"c on [{lo:g}, {hi:g}] [N]", c, fit.c, FIT_TOL_C))
        out.append(Check(f"n on [{lo:g}, {hi:g}]", n, fit.n, FIT_TOL_N))
    return out


@case("nesterenko_widths", "wave theory: Nesterenko's solitary-wave width",
      f"eq. 2 of the seed paper, L_n/a = π/(n − 1) √(n(n + 1)/6), as the paper evaluates it ({DOC} §14)")
def nesterenko_widths() -> list[Check]:
    # the paper prints the widths to two decimals: half a unit of the last digit is the tolerance
    return [Check(f"L_n / a for n = {n:g}", paper, nesterenko(1.0, n, 1.0, 1.0, 0.1).wave_width_units, 0.005,
                  False) for n, paper in NESTERENKO_WIDTHS]


@case("n_prism_twist", "form finding; self-stress",
      f"the regular n-prism's self-stressed twist 90° + 180°/n and force densities q_bar = −q_vertical, "
      f"q_ring = q_vertical/(2 sin(π/n)) (Kenner; {DOC} §4)")
def n_prism_twist() -> list[Check]:
    out = []
    for n in (3, 4, 5, 6):
        target = 90.0 + 180.0 / n
        rest = prism(n, prestrain=1e-3, supports="none").structure.rest_length
        start = prism(n, twist_deg=target - 20.0, supports="none")
        r = relax(start.structure.replace(rest_length=rest))
        out.append(Check(f"{n}-prism twist found from its rest lengths [°]", target, twist_angle(r.x, start), 1e-8,
                         False))
        q = Assembler(r.structure).member_state(r.x).force / r.structure.lengths()
        vertical = q[start.cross_cables].mean()
        out.append(Check(f"{n}-prism bar / vertical cable force density", -1.0, float(q[start.bars].mean() / vertical),
                         1e-8))
        out.append(Check(f"{n}-prism ring / vertical cable force density", 1 / (2 * math.sin(math.pi / n)),
                         float(np.r_[q[start.top_cables], q[start.bottom_cables]].max() / vertical), 1e-8))
        free = prism(n, supports="none").structure
        out.append(Check(f"{n}-prism self-stress states at that twist", 1.0,
                         float(analyze_equilibrium(free).n_self_stress), 0.0, False))
        off = prism(n, twist_deg=target - 10.0, supports="none").structure
        out.append(Check(f"{n}-prism self-stress states 10° off it", 0.0,
                         float(analyze_equilibrium(off).n_self_stress), 0.0, False))
    return out


def octahedron(a: float, b: float) -> Structure:
    """Three orthogonal pairs of parallel struts (half-length b, the pairs 2a apart) and the 24 cables along the
    icosahedron's edges between different pairs; struts 0.4 m at rest, cables 0.24 m."""
    def nodes(a: float, b: float) -> np.ndarray:
        out = []
        for j, k in ((1, 2), (2, 0), (0, 1)):
            for sa in (1, -1):
                for sb in (-1, 1):
                    p = np.zeros(3)
                    p[j], p[k] = sa * a, sb * b
                    out.append(p)
        return np.array(out)

    ico = nodes(1.0, (1 + 5 ** 0.5) / 2)
    pairs = [(i, j) for i, j in itertools.combinations(range(12), 2) if i // 4 != j // 4]
    d = min(np.linalg.norm(ico[i] - ico[j]) for i, j in pairs)
    cables = [[i, j] for i, j in pairs if np.linalg.norm(ico[i] - ico[j]) < d * (1 + 1e-9)]
    struts = [[4 * f + 2 * q, 4 * f + 2 * q + 1] for f in range(3) for q in range(2)]
    return Structure(nodes(a, b), struts + cables, ["bar"] * 6 + ["cable"] * len(cables),
                     axial_stiffness=[2e6] * 6 + [2e3] * len(cables), rest_length=[0.4] * 6 + [0.24] * len(cables))


@case("expanded_octahedron", "form finding; self-stress; super-stability",
      f"the expanded octahedron: cable/strut √6/4, force densities −3/2, s = m = 1, super-stable ({DOC} §5)")
def expanded_octahedron() -> list[Check]:
    r = relax(octahedron(0.12, 0.2))
    L = r.structure.lengths()
    t = Assembler(r.structure).member_state(r.x).force
    an = analyze_equilibrium(r.structure)
    q = t / L
    return [Check("cable length / strut length", math.sqrt(6) / 4, float(L[6] / L[0]), 1e-8, False),
            Check("spread of the 24 cable lengths [m]", 0.0, float(np.ptp(L[6:])), 1e-12, False),
            Check("strut / cable force density", -1.5, float(q[0] / q[6]), 1e-8),
            Check("self-stress states", 1.0, float(an.n_self_stress), 0.0, False),
            Check("mechanisms", 1.0, float(an.n_mechanisms), 0.0, False),
            Check("super-stable (1 = yes)", 1.0, float(super_stability(r.structure, t).super_stable), 0.0, False)]


@case("octahedron_target_forces", "form finding with target forces",
      f"the expanded octahedron from its struts' rest length and one tension t in all 24 cables: struts −√6 t, "
      f"0.4 (1 − √6 t/EA) long, cables √6/4 of that ({DOC} §5)")
def octahedron_target_forces() -> list[Check]:
    t, EA = 10.0, 2e6
    s = octahedron(0.12, 0.2)
    r = relax(s, forces=np.where(s.is_cable, t, np.nan))
    L = r.structure.lengths()
    force = Assembler(r.structure).member_state(r.x).force
    strut = 0.4 * (1 - math.sqrt(6) * t / EA)
    return [Check("strut length [m]", strut, float(L[0]), 1e-12),
            Check("cable length [m]", math.sqrt(6) / 4 * strut, float(L[6:].max()), 1e-10),
            Check("strut force [N]", -math.sqrt(6) * t, float(force[:6].min()), 1e-10),
            Check("largest miss of a cable's target [N]", 0.0, float(np.abs(force[6:] - t).max()), 1e-10, False)]


@case("frictionless_pulley", "clustered cables",
      f"a ring on a rail under a sideways load: its horizontal balance with one tension from the total length "
      f"({DOC} §6)")
def frictionless_pulley() -> list[Check]:
    a, h, EA, eps, P = 1.0, 0.3, 1000.0, 0.01, 20.0
    s = Structure(np.array([[0, 0], [a, -h], [2 * a, 0]]), [[0, 1], [1, 2]], "cable", axial_stiffness=EA,
                  fixed=[[1, 1], [0, 1], [1, 1]]).with_cluster([0, 1, 2], prestrain=eps)
    path = trace_path(StaticProblem(s, loads={1: [P, 0.0]}), LoadControl(0.25), lam_max=1.0)
    rest = 2 * math.hypot(a, h) / (1 + eps)

    def balance(xr: float) -> float:
        l1, l2 = math.hypot(xr, h), math.hypot(2 * a - xr, h)
        return EA * (l1 + l2 - rest) / rest * ((2 * a - xr) / l2 - xr / l1) + P

    t = path.member_force[-1]
    return [Check("ring position [m]", brentq(balance, a, 2 * a - 1e-9), float(path.x[-1][1, 0]), 1e-9),
            Check("tension on the far side / near side", 1.0, float(t[1] / t[0]), 1e-12)]


@case("capstan_atwood", "clustered cables: capstan friction",
      f"an Atwood machine over pulleys with friction: a = g (m₂ − e^(μπ) m₁)/(m₂ + e^(μπ) m₁) ({DOC} §15)")
def capstan_atwood() -> list[Check]:
    g, mu, m1, m2 = 9.81, 0.2, 1.0, 3.0
    s = Structure(np.array([[-0.05, -1.0], [-0.05, 0.0], [0.05, 0.0], [0.05, -1.0]]), [[0, 1], [1, 2], [2, 3]],
                  "cable", axial_stiffness=1e5, node_mass=[m1, 0.0, 0.0, m2],
                  fixed=np.array([[1, 0], [1, 1], [1, 1], [1, 0]], dtype=bool)).with_cluster(
        [0, 1, 2, 3], prestrain=1e-4, friction=mu)
    model = TrussModel(s, gravity=[0.0, -g])
    tr = simulate(model, s.nodes, None, 0.5, dt=2.5e-4, integrator="verlet",
                  record=Recorder(every=40, fields=("x", "law_state")))
    assert tr.x is not None and tr.law_states is not None
    late = tr.t >= 0.1  # past the first elastic transient
    fit = np.polyfit(tr.t[late], tr.x[late, 3, 1], 2)
    e = math.exp(mu * math.pi)
    t = model.member_state(tr.x[-1], tr.law_states[-1]).force
    total = tr.energy[:, 2]
    return [Check("heavy mass's acceleration [m/s²]", g * (m2 - e * m1) / (m2 + e * m1), float(-2 * fit[0]), 2e-4),
            Check("end tensions' ratio at the last frame", e, float(t[2] / t[0]), 1e-9),
            Check("audit's largest miss / work dissipated", 0.0,
                  float(np.abs(total - total[0]).max() / tr.energy[-1, 3]), 1e-3, False)]


@case("capstan_winch", "clustered cables: capstan friction, actuated",
      f"a winch between two pulleys with friction: the masses' end states from the cable's rest length and the two "
      f"slip tensions e^(μπ/2) m₁g and m₂g/e^(μπ/2) ({DOC} §18)")
def capstan_winch() -> list[Check]:
    g, mu, m1, m2, ea, pre = 9.81, 0.5, 1.0, 1.5, 1e5, 1e-4
    s = Structure(np.array([[-0.05, -1.0], [-0.05, 0.0], [0.05, 0.0], [0.05, -1.0]]), [[0, 1], [1, 2], [2, 3]],
                  "cable", axial_stiffness=ea, node_mass=[m1, 0.0, 0.0, m2],
                  fixed=np.array([[1, 0], [1, 1], [1, 1], [1, 0]], dtype=bool)).with_cluster(
        [0, 1, 2, 3], prestrain=pre, friction=mu)
    winch = Actuator([1], Sine(0.1, 0.25, math.pi / 2, 0.9))  # the middle segment in by 20 % over 2 s, then out
    model = TrussModel(s, gravity=[0.0, -g], damping=Damping(mass=5.0), actuators=[winch])
    tr = simulate(model, s.nodes, None, 4.0, integrator="verlet", record=Recorder(every=100, fields=("x",)))
    assert tr.x is not None
    r = math.exp(mu * math.pi / 2)
    rest = np.array([1.0, 0.1, 1.0]) / (1 + pre)
    slid = 0.1 / (1 + r * m1 * g / ea) - 0.8 * rest[1]  # through the first pulley while drawn in
    third = rest.sum() - (rest[0] - slid) - 0.1 / (1 + m2 * g / r / ea)  # through the second while paid out
    hauled = int(np.argmin(np.abs(tr.t - 2.0)))
    total = tr.energy[:, 2]
    return [Check("light mass hauled in [m]", -(rest[0] - slid) * (1 + m1 * g / ea), float(tr.x[hauled, 0, 1]),
                  1e-6, False),
            Check("heavy mass paid out [m]", -third * (1 + m2 * g / ea), float(tr.x[-1, 3, 1]), 1e-6, False),
            Check("light mass held while paid out [m]", float(tr.x[hauled, 0, 1]), float(tr.x[-1, 0, 1]), 1e-6,
                  False),
            Check("audit's largest miss / winch's largest work", 0.0,
                  float(np.abs(total - total[0]).max() / np.abs(tr.energy[:, 8]).max()), 1e-4, False)]


@case("belt", "clustered cables: capstan friction on a closed loop",
      f"a belt round five pulleys, one pulled out: each slipping run's tensions τ c_s from its conserved rest "
      f"length, solved here by brentq ({DOC} §17)")
def belt() -> list[Check]:
    ea, mu = 100.0, 0.3
    nodes = np.array([[0.0, 0.0], [2.0, -0.3], [3.0, 1.0], [1.5, 2.0], [-0.5, 1.2]])
    s = Structure(nodes, [[i, (i + 1) % 5] for i in range(5)], "cable", axial_stiffness=ea,
                  fixed=np.ones((5, 2), dtype=bool)).with_cluster([0, 1, 2, 3, 4, 0], prestrain=0.01, friction=mu)
    x = nodes.copy()
    x[4] += [-0.3, 0.1]  # the free pulley pulled out (the mapping from the unslid state at these positions)
    t = Assembler(s).member_state(x).force
    d = np.roll(x, -1, axis=0) - x
    length = np.linalg.norm(d, axis=1)
    d /= length[:, None]
    bound = np.exp(mu * np.arccos(np.clip(np.sum(d * np.roll(d, -1, axis=0), axis=1), -1.0, 1.0)))
    ratio = np.roll(t, -1) / t  # across pulley j, after segment j
    slips = np.isclose(np.maximum(ratio, 1 / ratio), bound, rtol=1e-6)
    held = np.flatnonzero(~slips)
    worst = 0.0
    for a, b in zip(held, np.roll(held, -1), strict=True):  # the run of segments between two held pulleys
        run = (a + 1 + np.arange((b - a) % 5 or 5)) % 5
        c = np.cumprod(np.r_[1.0, np.where(ratio[run[:-1]] > 1, bound[run[:-1]], 1 / bound[run[:-1]])])
        tau = brentq(_run_excess, 0.0, 1e3 * ea, args=(ea * length[run], ea, c, float(s.rest_length[run].sum())),
                     xtol=1e-15, rtol=1e-15)
        worst = max(worst, float(np.max(np.abs(t[run] / (tau * c) - 1))))
    return [Check("some pulley slips (1: yes)", 1.0, float(min(slips.sum(), 1)), 0.0, False),
            Check("some pulley holds (1: yes; a loop cannot slip all round)", 1.0, float(min(held.size, 1)), 0.0,
                  False),
            Check("largest abs(t / (τ c) − 1) over the runs", 0.0, worst, 1e-10, False)]


def _run_excess(tau: float, eal: np.ndarray, ea: float, c: np.ndarray, total: float) -> float:
    """Σ EA l_s/(EA + τ c_s) − the run's rest length: zero at the run's tension level τ."""
    return float(np.sum(eal / (ea + tau * c))) - total


@case("yielding_bar_cycle", "yielding bars",
      f"an elastic–perfectly-plastic bar cycled to ±3 ε_y l̄: its loop's force, set and area ({DOC} §16)")
def yielding_bar_cycle() -> list[Check]:
    k, ey = 1000.0, 1e-3
    s = Structure(np.array([[0.0], [1.0]]), [[0, 1]], "bar", axial_stiffness=k,
                  fixed=[[True], [False]]).with_law(YieldingBar(yield_strain=ey), [0])
    path = trace_schedule(StaticProblem(s, prescribed=np.array([[0.0], [3 * ey]])), [0.0, 1.0, -1.0, 1.0], 0.05)
    assert path.law_state is not None
    ty = k * ey
    return [Check("largest tension [N]", ty, float(path.member_force[:, 0].max()), 1e-12),
            Check("largest compression [N]", -ty, float(path.member_force[:, 0].min()), 1e-12),
            Check("permanent elongation at the end [m]", 2 * ey, float(path.law_state[-1, 0]), 1e-12),
            Check("work dissipated over the cycle [J]", 10 * ty * ey, float(path.law_state[-1, 1]), 1e-12)]


@case("elastica", "buckling bars",
      f"the pinned–pinned elastica: P/P_cr = (2K(m)/π)², Δ/L = 2(1 − E(m)/K(m)) ({DOC} §7)")
def elastica() -> list[Check]:
    EI, L, EA = 2.0, 1.0, 1e12  # nearly inextensible: the shortening is the elastica's
    law = BucklingBar(bending_stiffness=EI)
    pcr = math.pi ** 2 * EI / L ** 2
    out = []
    for m in (1e-4, 0.1, 0.5, 0.9):
        K, E = float(ellipk(m)), float(ellipe(m))
        P = pcr * (2 * K / math.pi) ** 2
        shortening = P / (EA / L) + 2 * L * (1 - E / K)
        t, _, _ = law.force(np.array([-shortening]), np.array([L]), np.array([EA / L]), np.zeros(1))
        out.append(Check(f"P/P_cr at m = {m:g}", P / pcr, float(-t[0]) / pcr, 1e-9))
    return out


# ---------------------------------------------------------------------------- dynamics
def _order(errors: list[float], ratio: float) -> float:
    return math.log(errors[0] / errors[1]) / math.log(ratio)


@case("integrator_orders", "explicit dynamics",
      f"the lowest mode of a fixed–fixed chain, an exact solution: Verlet's order 2, Yoshida's and PEFRL's 4 "
      f"({DOC} §8)")
def integrator_orders() -> list[Check]:
    c = smooth_case()
    out = []
    for method, order, dts in (("verlet", 2.0, (2e-4, 1e-4)), ("yoshida4", 4.0, (8e-4, 4e-4)),
                               ("pefrl", 4.0, (8e-4, 4e-4))):
        errs, used = [], []
        for dt in dts:  # steps that land on the samples: dt rounded down to t_end / (samples · per)
            per = max(1, math.ceil(c.t_end / c.samples / dt - 1e-9))
            used.append(c.t_end / c.samples / per)
            tr = simulate(c.model, c.x0, c.v0, c.t_end, integrator=method, dt=used[-1],
                          record=Recorder(every=per, fields=("x",)), backend="numpy")
            errs.append(c.error(tr.recorded("x")))
        out.append(Check(f"{method}: order of the error", order, _order(errs, used[0] / used[1]), 0.15, False))
    tr = simulate(c.model, c.x0, c.v0, c.t_end, integrator="pefrl", dt=4e-4, backend="numpy")
    e = tr.energy[:, 2]
    out.append(Check("PEFRL at dt = 4e-4 s: relative energy drift", 0.0, float(np.abs(e - e[0]).max() / e[0]), 1e-8,
                     False))
    return out


@case("struck_lattice_against_dop853", "explicit dynamics: slack cables",
      f"a struck 3×6 strip integrated by scipy's DOP853 at rtol 1e-10 on the same forces, an independent "
      f"integrator ({DOC} §8)", quick=False)
def struck_lattice_against_dop853() -> list[Check]:
    from ..dynamics import INTEGRATORS
    from ..dynamics.timestep import critical_time_step
    from ..studies.dynamics_convergence import lattice_case

    c = lattice_case()
    crit = critical_time_step(c.model, c.x0, INTEGRATORS["pefrl"]).critical
    errs = []
    for f in (0.2, 0.1):
        per = max(1, math.ceil(c.t_end / c.samples / (f * crit) - 1e-9))
        tr = simulate(c.model, c.x0, c.v0, c.t_end, integrator="pefrl", dt=c.t_end / c.samples / per,
                      record=Recorder(every=per, fields=("x",)), backend="numpy")
        errs.append(c.error(tr.recorded("x")))
    return [Check("PEFRL at 0.1 of its critical step: error over the motion", 0.0, errs[1], 1e-6, False),
            Check("the error falls when the step is halved (ratio)", 4.0, errs[0] / errs[1], 2.5, False)]


K_OSC, M_OSC, L_OSC = 100.0, 2.0, 1.0


def _oscillator(kind: str = "bar", dim: int = 1) -> Structure:
    nodes = [[0.0], [L_OSC]] if dim == 1 else [[0.0, 0.0], [0.0, -L_OSC]]
    fixed = [[True], [False]] if dim == 1 else [[True, True], [True, False]]
    return Structure(nodes, [[0, 1]], [kind], axial_stiffness=[K_OSC * L_OSC], rest_length=[L_OSC],
                     node_mass=[0.0, M_OSC], fixed=fixed)


@case("damped_oscillator", "damping", f"the damped oscillator's logarithmic decrement and period ({DOC} §9)")
def damped_oscillator() -> list[Check]:
    c = 0.8
    s = _oscillator()
    tr = simulate(TrussModel(s, damping=Damping(members=c)), s.nodes + [[0.0], [0.01]], None, 2.0, dt=1e-4,
                  record=Recorder(1, ("x",)), backend="numpy")
    u = tr.recorded("x")[:, 1, 0] - L_OSC
    peaks = [i for i in range(1, u.size - 1) if u[i] > u[i - 1] and u[i] >= u[i + 1]]
    zeta = c / (2 * math.sqrt(K_OSC * M_OSC))
    return [Check("logarithmic decrement", 2 * math.pi * zeta / math.sqrt(1 - zeta ** 2),
                  float(np.log(u[peaks[0]] / u[peaks[1]])), 1e-3),
            Check("damped period [s]", 2 * math.pi / (math.sqrt(K_OSC / M_OSC) * math.sqrt(1 - zeta ** 2)),
                  float(tr.t[peaks[1]] - tr.t[peaks[0]]), 1e-3)]


@case("gravity_sag", "gravity, dead loads", f"a mass hanging on a cable: sag m g/k, released: 2 m g/k ({DOC} §10)")
def gravity_sag() -> list[Check]:
    g = 9.81
    s = _oscillator("cable", dim=2)
    x = settled(s, None, [0.0, -g])
    tr = simulate(TrussModel(s, gravity=[0.0, -g]), s.nodes, None, math.pi * math.sqrt(M_OSC / K_OSC) * 1.2, dt=1e-4,
                  record=Recorder(1, ("x",)), backend="numpy")
    return [Check("static sag [m]", M_OSC * g / K_OSC, float(-(x[1, 1] + L_OSC)), 1e-12),
            Check("peak extension released from the unstretched length [m]", 2 * M_OSC * g / K_OSC,
                  float((-(tr.recorded("x")[:, 1, 1] + L_OSC)).max()), 1e-6)]


@case("striker_contact", "strikers and contact",
      f"a striker on a penalty spring: contact for π√(M/k), rebound at the impact speed ({DOC} §11)")
def striker_contact() -> list[Check]:
    M, k, dt = 0.5, 2e3, 2e-6
    s = with_striker(Structure([[0.0, 0.0], [1.0, 0.0]], [[0, 1]], ["bar"], axial_stiffness=[1.0],
                               fixed=[[True, True], [True, True]]), M, [-0.01, 0.0])
    sk = Striker(2, [0], k, normal=[1.0, 0.0])
    v0 = np.zeros((3, 2))
    v0[2, 0] = 1.0
    tr = simulate(TrussModel(s, strikers=[sk]), s.nodes, v0, 0.065, dt=dt, record=Recorder(1, ("x", "v")),
                  backend="numpy")
    force = np.array([sk.force(x) for x in tr.recorded("x")])
    touching = tr.t[force > 0]
    return [Check("contact duration [s]", math.pi * math.sqrt(M / k), float(touching[-1] - touching[0]), 2 * dt,
                  False),
            Check("rebound velocity / impact velocity", -1.0, float(tr.recorded("v")[-1, 2, 0]), 1e-6)]


# ---------------------------------------------------------------------------- vibrations
@case("string_modes", "modes; clustered cables",
      f"a mass on a taut string: ω² = 2T/(m a) across it, 2EA/(l̄ m) along it, 0 when it slides ({DOC} §12)")
def string_modes() -> list[Check]:
    a, EA, m, eps = 0.5, 100.0, 0.2, 0.01
    s = Structure(np.array([[0, 0], [a, 0], [2 * a, 0]]), [[0, 1], [1, 2]], "cable", axial_stiffness=EA, node_mass=m,
                  fixed=[[1, 1], [0, 0], [1, 1]], prestrain=eps)
    T = EA * eps
    plain = np.sort(modes(s, n_modes=None).omega ** 2)
    slid = np.sort(modes(s.with_cluster([0, 1, 2]), n_modes=None).omega ** 2)
    return [Check("ω² across [rad²/s²]", 2 * T / (m * a), float(plain[0]), 1e-10),
            Check("ω² along [rad²/s²]", 2 * EA * (1 + eps) / (a * m), float(plain[1]), 1e-10),
            Check("ω² along, through a frictionless ring [rad²/s²]", 0.0, float(slid[0]), 1e-9, False)]


@case("chain_dispersion", "Bloch–Floquet bands",
      f"the monatomic chain: ω(q) = 2√(k/m)|sin(qa/2)| ({DOC} §13)")
def chain_dispersion() -> list[Check]:
    k, m, a = 400.0, 0.05, 0.02
    s = Structure([[0.0], [a]], [[0, 1]], "bar", stiffness=k, node_mass=[m, 0.0])
    q = np.linspace(0.1, 1.0, 4)[:, None] * math.pi / a
    f = dispersion(cell(s, [[a]]), q).frequency_hz[:, 0]
    exact = 2 * np.sqrt(k / m) * np.abs(np.sin(q[:, 0] * a / 2)) / (2 * math.pi)
    return [Check(f"f at q a/π = {q[i, 0] * a / math.pi:.2f} [Hz]", float(exact[i]), float(f[i]), 1e-10)
            for i in range(q.shape[0])]
