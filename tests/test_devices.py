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
from tensfem.builders.strip2d import strip2d
from tensfem.dynamics import (
    Checkpointer,
    Damping,
    Ground,
    Recorder,
    Striker,
    TrussModel,
    simulate,
    simulate_reference,
    with_striker,
)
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


@pytest.mark.parametrize("devices", [
    dict(gravity=[0.0, 0.0, -9.81]),
    dict(damping=Damping(mass=300.0, stiffness=3e-7, members=2e-3)),
    dict(gravity=[0.0, 0.0, -9.81], damping=Damping(members=1e-3), ground=Ground([0, 0, 1e-5], [0.2, 0.1, 1.0], 2e4)),
    dict(gravity=[0.0, 0.0, -9.81], ground=Ground([0, 0, 1e-5], [0.2, 0.1, 1.0], 2e4, friction=0.4)),
], ids=["gravity", "rayleigh+dashpots", "ground", "friction"])
def test_numba_runs_the_devices_with_the_numpy_bits(devices):
    pytest.importorskip("numba")
    s = tf.builders.prism(prestrain=1e-3, supports="none").structure
    model = TrussModel(s, **devices)
    v0 = np.zeros((s.n_nodes, 3))
    v0[s.node_set("top"), 2] = -0.05
    runs = [simulate(model, s.nodes, v0, 2e-4, backend=b, check_every=7, record=Recorder(50, ("x", "v")))
            for b in ("numpy", "numba")]
    a, b = runs
    assert b.backend == "numba" and a.n_steps == b.n_steps > 100
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v) and np.array_equal(a.energy, b.energy)
    if "damping" in devices:
        assert a.energy[-1, 5] > 0
    if "ground" in devices:
        assert a.energy[:, 7].max() > 0  # in contact


def test_numba_damps_a_struck_strip_with_the_numpy_bits():
    """The 2D member damping pass (written out for 2D: the lattice case), with cables going slack under the wave."""
    pytest.importorskip("numba")
    st = strip2d(2, 8)
    s = st.structure
    model = TrussModel(s, damping=Damping(mass=50.0, stiffness=2e-7, members=1e-3))
    v0 = np.zeros((s.n_nodes, 2))
    v0[st.node_col == 0, 0] = 5.0
    runs = [simulate(model, s.nodes, v0, 4e-4, backend=b, check_every=7, record=Recorder(20, ("x", "v")))
            for b in ("numpy", "numba")]
    a, b = runs
    assert b.backend == "numba" and a.n_steps == b.n_steps > 50
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v) and np.array_equal(a.energy, b.energy)
    assert a.energy[-1, 5] > 0
    assert np.any(model.member_state(a.x[-1]).slack[~s.is_bar])  # the wave slackened some cables


def test_numba_declines_what_its_kernel_lacks():
    pytest.importorskip("numba")
    s = tf.builders.prism(prestrain=1e-3, supports="none").structure
    with pytest.raises(tf.ValidationError, match="threaded kernel has no damping"):
        simulate(TrussModel(s, damping=Damping(mass=1.0)), s.nodes, None, 1e-5, backend="numba-parallel")
    yielding = s.with_law(tf.laws.YieldingCable(yield_strain=0.01), s.member_set("cables"))
    damped = TrussModel(yielding, damping=Damping(stiffness=1e-7))
    with pytest.raises(tf.ValidationError, match="damps linear members and cables only"):
        simulate(damped, s.nodes, None, 1e-5, backend="numba")
    assert simulate(damped, s.nodes, None, 1e-5, backend="auto").backend == "numpy"


def test_a_damped_run_resumed_from_a_checkpoint_is_bit_identical():
    s = bar_oscillator()
    model = TrussModel(s, damping=Damping(mass=0.4, members=0.3))
    x0 = s.nodes + [[0.0], [0.01]]
    kept = []
    full = simulate(model, x0, None, 1.0, dt=1e-3, check_every=50, observers=[Checkpointer(200, kept.append)],
                    record=Recorder(25, ("x", "v")))
    resumed = simulate(model, x0, None, 1.0, dt=1e-3, check_every=50, resume=kept[1], record=Recorder(25, ("x", "v")))
    assert kept[1].state.damped is not None and kept[1].state.damped.sum() > 0
    assert np.array_equal(full.x, resumed.x) and np.array_equal(full.energy, resumed.energy)


@pytest.mark.parametrize("kw, pattern", [
    (dict(mass=-1.0), r"Damping.mass: must be ≥ 0"),
    (dict(members=[1.0, -2.0]), r"Damping.members: dashpot coefficients must be ≥ 0"),
])
def test_bad_damping_is_refused(kw, pattern):
    with pytest.raises(tf.ValidationError, match=pattern):
        Damping(**kw)


def test_bad_ground_is_refused():
    with pytest.raises(tf.ValidationError, match=r"Ground\.normal: must not be zero"):
        Ground([0.0, 0.0], [0.0, 0.0], 1.0)
    with pytest.raises(tf.ValidationError, match=r"Ground\.stiffness: must be positive"):
        Ground([0.0, 0.0], [0.0, 1.0], 0.0)
    with pytest.raises(tf.ValidationError, match=r"Ground\.point: expected 1 components"):
        TrussModel(bar_oscillator(), ground=Ground([0.0, 0.0], [0.0, 1.0], 1.0))


# ---------------------------------------------------------------------------- scenes
HANGING = """
[scene]
name = "hanging"

[structure]
nodes = [[0.0, 0.0], [0.0, -1.0]]
members = [[0, 1]]
kind = ["cable"]
axial_stiffness = [100.0]
node_mass = [0.0, 2.0]
node_sets = {{ top = [0], mass = [1] }}

[[support]]
nodes = "top"

[[support]]
nodes = "mass"
fix = ["x"]

[gravity]
g = [0.0, -9.81]

{rest}
"""


def _scene(tmp_path, rest: str):
    from tensfem.scene.model import load_scene

    p = tmp_path / "hanging.toml"
    p.write_text(HANGING.format(rest=rest))
    return load_scene(p)


def test_a_dynamic_scene_settled_under_gravity_then_struck_oscillates_about_the_sag(tmp_path):
    sag = M * G / K
    res = tf.run_scene(_scene(tmp_path, """
[impact]
nodes = "mass"
v0 = 0.1
direction = [0.0, -1.0]

[integrator]
t_end = 2.0
dt = 1e-3
initial = "static"
backend = "numpy"

[output]
every = 1
fields = ["x"]
"""), out=tmp_path / "run")
    tr = res.trajectory
    u = -(tr.x[:, 1, 1] + L)  # displacements stay relative to the structure as given: the sag shows
    amplitude = 0.1 / math.sqrt(K / M)
    assert u[0] == pytest.approx(sag, rel=1e-12)
    assert u.max() == pytest.approx(sag + amplitude, rel=1e-4) and u.min() == pytest.approx(sag - amplitude, rel=1e-4)
    assert res.summary["devices"]["initial"] == "static" and res.summary["devices"]["gravity"] == {"g": [0.0, -G]}
    import csv

    rows = list(csv.DictReader(line for line in (tmp_path / "run/energy.csv").open() if not line.startswith("#")))
    assert {"stored_J", "damping_J", "work_J", "contact_J"} <= set(rows[0])


def test_a_static_scene_under_gravity_starts_from_the_sag(tmp_path):
    res = tf.run_scene(_scene(tmp_path, """
[analysis]
type = "static"

[[load]]
nodes = "mass"
force = [0.0, -1.0]

[[load]]
nodes = "mass"
force = [0.0, -3.0]
dead = true

[controller]
type = "load"
step = 0.5

[stop]
load_factor = 2.0
"""), out=None)
    path = res.path
    assert -(path.x[0, 1, 1] + L) == pytest.approx((M * G + 3.0) / K, rel=1e-12)
    assert -(path.x[-1, 1, 1] + L) == pytest.approx((M * G + 3.0 + 2.0) / K, rel=1e-12)


@pytest.mark.parametrize("rest, pattern", [
    ("[integrator]\nt_end = 1.0\ninitial = \"static\"\n[ground]\npoint = [0.0, -2.0]\nnormal = [0.0, 1.0]\n"
     "stiffness = 1e4", r"\[integrator\] initial: \"static\" settles without contact"),
    ("[integrator]\nt_end = 1.0\n[ground]\npoint = [0.0, -2.0]\nnormal = [0.0, 0.0]\nstiffness = 1e4",
     r"\[ground\] normal: must not be zero"),
    ("[integrator]\nt_end = 1.0\n[ground]\npoint = [0.0, -2.0, 0.0, 1.0]\nnormal = [0.0, 1.0]\nstiffness = 1e4",
     r"\[ground\] point: has components beyond"),
    ("[integrator]\nt_end = 1.0\n[damping]\nmass = -1.0", r"\[damping\] mass: must be ≥ 0"),
    ("[integrator]\nt_end = 1.0\n[damping]\nmas = 1.0", r"\[damping\] mas: unknown key; did you mean 'mass'"),
    ("[analysis]\ntype = \"modal\"\n", r"\[gravity\]: belongs to static and dynamic scenes"),
])
def test_device_tables_are_checked_in_one_line(tmp_path, rest, pattern):
    from tensfem.scene.model import SceneError

    with pytest.raises(SceneError, match=pattern):
        s = _scene(tmp_path, rest)
        from tensfem.scene.compose import compose, dynamic_setup

        dynamic_setup(compose(s))


def test_the_lander_scene_comes_to_rest_on_the_ground_with_its_audit_closed(tmp_path):
    pytest.importorskip("numba")  # 240 000 steps: about 2 s fused, a minute on the numpy stepper
    res = tf.run_scene("tensfem/scenes/prism_lander.toml", out=tmp_path / "lander", plots_enabled=False)
    tr, s = res.trajectory, res.summary
    assert s["success"] and s["backend"] == "numba" and s["energy_drift"] < 1e-5
    e = tr.energy
    assert e[-1, 0] < 1e-6 * e[-1, 6]  # at rest: the kinetic energy is gone
    assert e[-1, 3] == pytest.approx(e[-1, 6], rel=2e-2)  # the work of gravity went into damping and friction
    bottom = tr.t.size and res.trajectory.x[-1][:3, 2]
    assert np.all(np.abs(bottom + 2e-3) < 1e-6)  # resting on the ground plane, 2 mm below the start


# ---------------------------------------------------------------------------- strikers
def _wall_struck(face: str = "plane", radius: float = 0.0) -> tuple[TrussModel, tf.Structure, np.ndarray, Striker]:
    """A held node (a wall) struck along x by a striker of mass 0.5 kg at 1 m/s, 1 cm away."""
    s = tf.Structure([[0.0, 0.0], [1.0, 0.0]], [[0, 1]], ["bar"], axial_stiffness=[1.0],
                     fixed=[[True, True], [True, True]])
    s2 = with_striker(s, 0.5, [-0.01 - radius, 0.0])
    sk = Striker(2, [0], 2e3, normal=[1.0, 0.0], face=face, radius=radius)
    v0 = np.zeros((3, 2))
    v0[2, 0] = 1.0
    return TrussModel(s2, strikers=[sk]), s2, v0, sk


@pytest.mark.parametrize("face, radius", [("plane", 0.0), ("sphere", 0.02)])
def test_a_striker_on_a_penalty_spring_touches_for_half_a_period_and_rebounds_at_its_speed(face, radius):
    model, s, v0, sk = _wall_struck(face, radius)
    dt = 2e-6
    tr = simulate(model, s.nodes, v0, 0.065, dt=dt, record=Recorder(1, ("x", "v")))  # contact ends at 0.060 s
    force = np.array([sk.force(x) for x in tr.x])
    touching = tr.t[force > 0]
    assert touching[0] == pytest.approx(0.01, abs=2 * dt)  # 1 cm at 1 m/s
    assert touching[-1] - touching[0] == pytest.approx(math.pi * math.sqrt(0.5 / 2e3), abs=2 * dt)
    assert tr.v[-1, 2, 0] == pytest.approx(-1.0, rel=1e-6)
    assert force.max() == pytest.approx(math.sqrt(0.5 * 2e3), rel=1e-4)  # k d_max = v √(M k)
    assert np.abs(tr.energy[:, 2] - tr.energy[0, 2]).max() < 1e-9 * tr.energy[0, 2]


def test_striker_errors():
    with pytest.raises(tf.ValidationError, match=r"Striker\.face"):
        Striker(0, [1], 1.0, face="cube")
    with pytest.raises(tf.ValidationError, match=r"Striker\.radius: a sphere needs"):
        Striker(0, [1], 1.0, face="sphere")
    with pytest.raises(tf.ValidationError, match=r"striker mass: must be positive"):
        with_striker(bar_oscillator(), 0.0, [2.0])
    with pytest.raises(tf.ValidationError, match=r"Striker: node and targets must be distinct"):
        TrussModel(bar_oscillator(), strikers=[Striker(1, [1], 1.0, normal=[1.0])])


def test_the_striker_scene_parts_with_the_prism_and_books_the_contact(tmp_path):
    res = tf.run_scene("tensfem/scenes/prism_striker.toml", out=tmp_path / "s", plots_enabled=False)
    tr, s = res.trajectory, res.summary
    assert s["success"] and s["energy_drift"] < 1e-4
    import csv

    rows = list(csv.DictReader(line for line in (tmp_path / "s/histories.csv").open() if not line.startswith("#")))
    force = np.array([float(r["striker_force_N"]) for r in rows])
    vz = np.array([float(r["striker_vz_m_per_s"]) for r in rows])
    assert force.max() > 0 and force[-1] == 0.0  # they touched, and parted
    assert vz[0] == pytest.approx(-0.5) and vz[-1] > 0  # the prism pushed the striker back up
    assert tr.energy[:, 7].max() > 0  # the contact's penalty energy in the audit


@pytest.mark.parametrize("face", ["plane", "sphere"])
def test_numba_runs_strikers_with_the_numpy_bits(face):
    pytest.importorskip("numba")
    s = tf.builders.prism(prestrain=1e-3).structure
    top = s.node_set("top")
    radius = 0.02
    lateral = float(np.linalg.norm(s.nodes[top[0], :2] - s.nodes[top].mean(axis=0)[:2]))  # the top's circumradius
    lift = math.sqrt((radius + 2e-4) ** 2 - lateral ** 2) if face == "sphere" else 2e-4  # 0.2 mm off the top
    centre = s.nodes[top].mean(axis=0) + [0.0, 0.0, lift]
    s2 = with_striker(s, 1e-3, centre)
    sk = Striker(s.n_nodes, top, 1e5, normal=[0.0, 0.0, -1.0], face=face, radius=radius)
    model = TrussModel(s2, gravity=[0.0, 0.0, -9.81], strikers=[sk])
    v0 = np.zeros((s2.n_nodes, 3))
    v0[s.n_nodes, 2] = -0.5
    a, b = (simulate(model, s2.nodes, v0, 1.5e-3, backend=backend, check_every=7, record=Recorder(50, ("x", "v")))
            for backend in ("numpy", "numba"))
    assert b.backend == "numba" and a.energy[:, 7].max() > 0  # they touched
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v) and np.array_equal(a.energy, b.energy)
