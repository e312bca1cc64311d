"""Damping, gravity, dead loads and the ground against closed forms (docs/physics.md §13).

Every expected value is computed here from the closed form of the damped oscillator, of Rayleigh damping's modal
ratios, of the hanging mass and of the resting node; none is typed in from a run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

import tensfem as tf
from tensfem.dynamics import Checkpointer, Damping, Ground, Recorder, TrussModel, simulate, simulate_reference
from tensfem.statics import DisplacementReaches, LoadControl, StaticProblem, settle, settled, trace_path

K, M, L, G = 100.0, 2.0, 1.0, 9.81


def bar_oscillator(kind: str = "bar", dim: int = 1) -> tf.Structure:
    """A mass M on a member of stiffness K and length L (node 0 held; in 2D the mass hangs below it on y)."""
    nodes = [[0.0], [L]] if dim == 1 else [[0.0, 0.0], [0.0, -L]]
    fixed = [[True], [False]] if dim == 1 else [[True, True], [True, False]]
    return tf.Structure(nodes, [[0, 1]], [kind], axial_stiffness=[K * L], rest_length=[L], node_mass=[0.0, M],
                        fixed=fixed)


def damped_response(t: np.ndarray, u0: float, omega: float, zeta_omega: float) -> np.ndarray:
    """u(t) of u'' + 2ζω u' + ω² u = 0 from u(0) = u0 at rest."""
    wd = math.sqrt(omega ** 2 - zeta_omega ** 2)
    return u0 * np.exp(-zeta_omega * t) * (np.cos(wd * t) + zeta_omega / wd * np.sin(wd * t))


CASES = [(Damping(mass=0.4), 0.2), (Damping(members=0.8), 0.8 / (2 * M)), (Damping(stiffness=4e-3), 4e-3 * K / (2 * M))]


@pytest.mark.parametrize("damping, zeta_omega", CASES, ids=["mass", "dashpot", "stiffness"])
def test_damped_oscillator_converges_at_second_order_to_the_closed_form(damping, zeta_omega):
    s = bar_oscillator()
    model = TrussModel(s, damping=damping)
    u0, omega = 0.01, math.sqrt(K / M)
    x0 = s.nodes.copy()
    x0[1, 0] += u0
    errors = []
    for dt in (2e-3, 1e-3):
        tr = simulate(model, x0, None, 3.0, dt=dt, record=Recorder(10, ("x",)), backend="numpy")
        errors.append(np.abs(tr.x[:, 1, 0] - L - damped_response(tr.t, u0, omega, zeta_omega)).max())
        # the audit closes: kinetic + stored + damped stays the initial energy (to the conservative error)
        assert np.abs(tr.energy[:, 2] - tr.energy[0, 2]).max() < 1e-9 * tr.energy[0, 2]
        assert tr.energy[-1, 5] > 0.4 * tr.energy[0, 2]  # most of it damped away: the audit's damping column
    assert errors[1] < 1e-7 * u0 * 1e3 and 3.6 < errors[0] / errors[1] < 4.4  # order 2 (Strang splitting)


def test_logarithmic_decrement_of_the_dashpot_oscillator():
    s = bar_oscillator()
    c = 0.8
    tr = simulate(TrussModel(s, damping=Damping(members=c)), s.nodes + [[0.0], [0.01]], None, 2.0, dt=1e-4,
                  record=Recorder(1, ("x",)), backend="numpy")
    u = tr.x[:, 1, 0] - L
    peaks = [i for i in range(1, u.size - 1) if u[i] > u[i - 1] and u[i] >= u[i + 1]]
    zeta = c / (2 * math.sqrt(K * M))
    delta = np.log(u[peaks[0]] / u[peaks[1]])
    period = tr.t[peaks[1]] - tr.t[peaks[0]]
    assert delta == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta ** 2), rel=1e-3)
    assert period == pytest.approx(2 * math.pi / (math.sqrt(K / M) * math.sqrt(1 - zeta ** 2)), rel=1e-3)


def test_rayleigh_damping_ratios_on_a_two_mode_system():
    # held - m1 - m2 in 1D: two modes, each decaying with ζ_i = α/(2ω_i) + βω_i/2 (classical damping)
    k1, k2, m1, m2 = 300.0, 100.0, 1.0, 0.5
    s = tf.Structure([[0.0], [1.0], [2.0]], [[0, 1], [1, 2]], "bar", axial_stiffness=[k1, k2], rest_length=[1, 1],
                     node_mass=[0.0, m1, m2], fixed=[[True], [False], [False]])
    Kd = np.array([[k1 + k2, -k2], [-k2, k2]])
    Md = np.diag([m1, m2])
    w2, phi = sla.eigh(Kd, Md)
    omega = np.sqrt(w2)
    alpha, beta = 0.6, 2e-3
    zeta = alpha / (2 * omega) + beta * omega / 2
    q0 = np.array([1e-3, 2e-3])
    x0 = s.nodes.copy()
    x0[1:, 0] += phi @ q0
    tr = simulate(TrussModel(s, damping=Damping(mass=alpha, stiffness=beta)), x0, None, 2.0, dt=2e-4,
                  record=Recorder(5, ("x",)), backend="numpy")
    q = (tr.x[:, 1:, 0] - s.nodes[1:, 0]) @ Md @ phi  # modal coordinates (φ is M-orthonormal)
    for i in range(2):
        expected = damped_response(tr.t, q0[i], omega[i], zeta[i] * omega[i])
        assert np.abs(q[:, i] - expected).max() < 1e-5 * q0[i]


def test_a_slack_cable_carries_no_damping_force():
    s = tf.Structure([[0.0], [1.0]], [[0, 1]], ["cable"], axial_stiffness=[K], rest_length=[2.0],
                     node_mass=[0.0, M], fixed=[[True], [False]])
    model = TrussModel(s, damping=Damping(stiffness=0.1, members=5.0))
    tr = simulate(model, s.nodes, [[0.0], [0.1]], 1.0, dt=1e-3, backend="numpy")  # slack all the way (l < 2)
    assert tr.energy[-1, 5] == 0.0 and tr.energy[-1, 0] == tr.energy[0, 0]


def test_hanging_mass_released_from_the_unstretched_length_peaks_at_twice_the_static_sag():
    s = bar_oscillator("cable", dim=2)
    model = TrussModel(s, gravity=[0.0, -G])
    tr = simulate(model, s.nodes, None, math.pi * math.sqrt(M / K) * 1.2, dt=1e-4, record=Recorder(1, ("x",)),
                  backend="numpy")
    extension = -(tr.x[:, 1, 1] + L)
    assert extension.max() == pytest.approx(2 * M * G / K, rel=1e-6)
    assert np.abs(tr.energy[:, 2]).max() < 1e-9 * M * G * 2 * M * G / K  # E0 = 0: work of gravity = kin + stored


def test_settled_structure_sags_by_mg_over_k_and_stays_at_rest():
    s = bar_oscillator("cable", dim=2)
    x = settled(s, None, [0.0, -G])
    assert -(x[1, 1] + L) == pytest.approx(M * G / K, rel=1e-12)
    tr = simulate(TrussModel(s, gravity=[0.0, -G]), x, None, 1.0, record=Recorder(10, ("v",)))
    assert np.abs(tr.v).max() < 1e-9


def _first_limit(problem: StaticProblem) -> float:
    stop = DisplacementReaches(2, 1, -0.3, terminal=True)
    path = trace_path(problem, tf.ArcLength(step=0.002, max_step=0.01), events=[stop], max_steps=2000)
    return next(e for e in path.events if e.kind == "limit_point").load_factor


def test_dead_load_lowers_the_von_mises_limit_load_by_its_value():
    vm = tf.builders.von_mises(a=1.0, h=0.2, EA=1e4)
    live = {"apex": [0.0, -1.0]}
    limit = _first_limit(StaticProblem(vm.structure, loads=live))
    for W in (5.0, 15.0):
        p = settle(StaticProblem(vm.structure, loads=live, dead_load={"apex": [0.0, -W]}))
        assert p.x0[2, 1] < 0.2  # the path starts sagged, displacements from the structure as given
        assert _first_limit(p) == pytest.approx(limit - W, rel=1e-8)
    with pytest.raises(tf.SolverError, match="settling under the dead load stopped"):
        settle(StaticProblem(vm.structure, loads=live, dead_load={"apex": [0.0, -1.5 * limit]}))


def test_a_path_from_an_unsettled_start_says_to_settle():
    s = bar_oscillator("cable", dim=2)
    path = trace_path(StaticProblem(s, loads={1: [0.0, -1.0]}, gravity=[0.0, -G]), LoadControl(step=0.5),
                      lam_max=1.0)
    assert path.status == -1 and "settle" in path.message


def test_settled_static_path_carries_dead_and_live_loads():
    s = bar_oscillator("cable", dim=2)
    p = settle(StaticProblem(s, loads={1: [0.0, -1.0]}, gravity=[0.0, -G]))
    path = trace_path(p, LoadControl(step=0.5), lam_max=2.0)
    assert -(path.x[-1, 1, 1] + L) == pytest.approx((M * G + 2.0) / K, rel=1e-12)
    assert path.reactions[-1, 0, 1] == pytest.approx(M * G + 2.0, rel=1e-12)  # the held node carries both


def test_a_damped_node_dropped_on_the_ground_comes_to_rest_at_the_penalty_depth():
    kc = 1e4
    s = tf.Structure([[0.0, 0.0], [1.0, 0.5]], [[0, 1]], ["cable"], axial_stiffness=[1.0], rest_length=[5.0],
                     node_mass=[0.0, M], fixed=[[True, True], [False, False]])  # a slack tether: a free mass
    model = TrussModel(s, gravity=[0.0, -G], ground=Ground([0.0, 0.0], [0.0, 1.0], kc), damping=Damping(mass=3.0))
    audits = []
    for safety in (0.1, 0.05):
        tr = simulate(model, s.nodes, None, 12.0, safety=safety, check_every=10, record=Recorder(100, ("x",)))
        audits.append(np.abs(tr.energy[:, 2] - tr.energy[0, 2]).max() / tr.energy[-1, 6])
        assert tr.status == 0 and -tr.x[-1, 1, 1] == pytest.approx(M * G / kc, rel=1e-4)
        assert tr.energy[-1, 6] == pytest.approx(M * G * (0.5 + M * G / kc), rel=1e-4)  # work of gravity
    assert audits[1] < 1e-3 and audits[0] / audits[1] > 1.8  # closes as the step shrinks (slowly: the contact kink)


def test_ground_friction_stops_a_sliding_node_within_the_coulomb_distance():
    kc, mu, v0 = 1e5, 0.5, 1.0
    s = tf.Structure([[0.0, 0.0], [1.0, 0.0]], [[0, 1]], ["cable"], axial_stiffness=[1.0], rest_length=[5.0],
                     node_mass=[0.0, M], fixed=[[True, True], [False, False]])
    ground = Ground([0.0, 0.0], [0.0, 1.0], kc, friction=mu, regularization=1e-4)
    model = TrussModel(s, gravity=[0.0, -G], ground=ground, damping=Damping(mass=50.0))
    x0 = settled(s.replace(fixed=[[True, True], [True, True]]), None, None, s.nodes)
    x0[1, 1] = -M * G / kc  # at rest in the ground
    tr = simulate(model, x0, [[0.0, 0.0], [v0, 0.0]], 1.0, dt=5e-5, record=Recorder(20, ("x", "v")))
    slide = tr.x[-1, 1, 0] - 1.0
    # Coulomb: a = −μ g until rest, distance v0²/(2μg); the mass damping (acting on the vertical bounce, too)
    # only shortens it
    assert 0 < slide < v0 ** 2 / (2 * mu * G) and abs(tr.v[-1, 1, 0]) < 1e-3
    assert np.abs(tr.energy[:, 2] - tr.energy[0, 2]).max() < 1e-3 * tr.energy[0, 0]


def test_damped_prism_matches_dop853_and_its_dissipated_energy():
    pr = tf.builders.prism(prestrain=1e-3)
    s = pr.structure
    model = TrussModel(s, damping=Damping(mass=200.0, stiffness=2e-7, members=1e-3))
    v0 = np.zeros((s.n_nodes, 3))
    v0[s.node_set("top"), 2] = -0.05
    t_end = 2e-4
    ref = simulate_reference(model, s.nodes, v0, t_end, method="DOP853", rtol=1e-11, atol=1e-16,
                             t_eval=[t_end], fields=("x",))
    errors = []
    for safety in (0.2, 0.1):
        tr = simulate(model, s.nodes, v0, t_end, safety=safety, record=Recorder(10 ** 6, ("x",)))
        errors.append(np.abs(tr.x[-1] - ref.x[-1]).max())
        assert tr.energy[-1, 5] == pytest.approx(ref.energy[-1, 5], rel=1e-3)
    assert errors[0] / errors[1] > 3.5  # second order


def test_numba_runs_gravity_with_the_numpy_bits_and_declines_damping():
    pytest.importorskip("numba")
    pr = tf.builders.prism(prestrain=1e-3)
    s = pr.structure
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81])
    v0 = np.zeros((s.n_nodes, 3))
    v0[s.node_set("top"), 2] = -0.05
    a = simulate(model, s.nodes, v0, 1e-4, backend="numpy", record=Recorder(50, ("x", "v")))
    b = simulate(model, s.nodes, v0, 1e-4, backend="numba", record=Recorder(50, ("x", "v")))
    assert b.backend == "numba" and np.array_equal(a.x, b.x) and np.array_equal(a.energy, b.energy)
    damped = TrussModel(s, damping=Damping(mass=1.0))
    with pytest.raises(tf.ValidationError, match="no damping, friction or ground contact yet"):
        simulate(damped, s.nodes, v0, 1e-4, backend="numba")
    assert simulate(damped, s.nodes, v0, 1e-5, backend="auto").backend == "numpy"


def test_a_damped_run_resumed_from_a_checkpoint_is_bit_identical():
    s = bar_oscillator()
    model = TrussModel(s, damping=Damping(mass=0.4, members=0.3))
    x0 = s.nodes + [[0.0], [0.01]]
    kept = []
    full = simulate(model, x0, None, 1.0, dt=1e-3, check_every=50, observers=[Checkpointer(200, kept.append)],
                    record=Recorder(25, ("x", "v")))
    resumed = simulate(model, x0, None, 1.0, dt=1e-3, check_every=50, resume=kept[1], record=Recorder(25, ("x", "v")))
    assert kept[1].state.damped > 0
    assert np.array_equal(full.x, resumed.x) and np.array_equal(full.energy, resumed.energy)


@pytest.mark.parametrize("kw, pattern", [
    (dict(mass=-1.0), r"Damping.mass: must be ≥ 0"),
    (dict(members=[1.0, -2.0]), r"Damping.members: dashpot coefficients must be ≥ 0"),
])
def test_bad_damping_is_refused(kw, pattern):
    with pytest.raises(tf.ValidationError, match=pattern):
        Damping(**kw)


def test_bad_ground_is_refused():
    with pytest.raises(tf.ValidationError, match="Ground.normal: must not be zero"):
        Ground([0.0, 0.0], [0.0, 0.0], 1.0)
    with pytest.raises(tf.ValidationError, match="Ground.stiffness: must be positive"):
        Ground([0.0, 0.0], [0.0, 1.0], 0.0)
    with pytest.raises(tf.ValidationError, match="Ground.point: expected 1 components"):
        TrussModel(bar_oscillator(), ground=Ground([0.0, 0.0], [0.0, 1.0], 1.0))
