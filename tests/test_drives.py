"""Loads in time and actuated rest lengths in dynamics (docs/physics.md §13), against closed forms."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import tensfem as tf
from tensfem.dynamics import Checkpointer, Damping, Recorder, TrussModel, simulate
from tensfem.dynamics.drives import Actuator, Motion, Sine, Table, TimedLoad

K, M, L = 100.0, 2.0, 1.0


def bar() -> tf.Structure:
    return tf.Structure([[0.0], [L]], [[0, 1]], ["bar"], axial_stiffness=[K * L], rest_length=[L],
                        node_mass=[0.0, M], fixed=[[True], [False]])


def test_table_and_sine_factors():
    tab = Table([0.0, 1.0, 3.0], [0.0, 2.0, 1.0])
    assert [tab(t) for t in (-1.0, 0.5, 1.0, 2.0, 5.0)] == [0.0, 1.0, 2.0, 1.5, 1.0]
    assert [tab.rate(t) for t in (-1.0, 0.5, 2.0, 5.0)] == [0.0, 2.0, -0.5, 0.0]
    sine = Sine(2.0, 0.5, phase=0.3)
    h = 1e-6
    assert sine.rate(0.7) == pytest.approx((sine(0.7 + h) - sine(0.7 - h)) / (2 * h), rel=1e-8)
    with pytest.raises(tf.ValidationError, match="history t: must increase"):
        Table([0.0, 0.0], [1.0, 2.0])


def _harmonically_driven(model: TrussModel, x0: np.ndarray, amplitude: float, w_drive: float, backend: str
                         ) -> list[tuple[Any, float, float, float]]:
    """Runs of 3 s at dt = 1e-3 and 5e-4 s of the oscillator (mass M on stiffness K, node 1 at rest length L, from
    rest) driven at w_drive: each trajectory, its largest departure from the closed form
    u = A (sin w_d t − (w_d/ω) sin ω t), the largest |u|, and its largest audit error."""
    w = math.sqrt(K / M)
    out = []
    for dt in (1e-3, 5e-4):
        tr = simulate(model, x0, None, 3.0, dt=dt, record=Recorder(10, ("x",)), backend=backend)
        u = amplitude * (np.sin(w_drive * tr.t) - w_drive / w * np.sin(w * tr.t))
        out.append((tr, float(np.abs(tr.x[:, 1, 0] - L - u).max()), float(np.abs(u).max()),
                    float(np.abs(tr.energy[:, 2] - tr.energy[0, 2]).max())))
    return out


def test_a_harmonic_load_drives_the_oscillator_as_its_closed_form_and_the_audit_closes_at_second_order():
    s = bar()
    f0, w_load = 1.0, 3.0
    force = np.zeros((2, 1))
    force[1, 0] = f0
    model = TrussModel(s, timed_loads=[TimedLoad(force, Sine(1.0, w_load / (2 * math.pi)))])
    w = math.sqrt(K / M)
    amplitude = f0 / M / (w * w - w_load ** 2)
    runs = _harmonically_driven(model, s.nodes, amplitude, w_load, "numpy")
    for _, error, u_max, _ in runs:
        assert error < 1e-10 * u_max
    tr = runs[-1][0]
    audits = [a for *_, a in runs]
    assert 3.5 < audits[0] / audits[1] < 4.5  # the trapezoidal rule on ∂E/∂t: second order
    assert audits[1] < 1e-4 * np.abs(tr.energy[:, 0]).max()


def test_a_slowly_shortened_bar_pulls_its_node_to_the_new_rest_length():
    s = bar()
    model = TrussModel(s, actuators=[Actuator([0], Table([0.0, 10.0], [1.0, 0.9]))], damping=Damping(mass=5.0))
    tr = simulate(model, s.nodes, None, 12.0, dt=1e-3, record=Recorder(100, ("x",)), backend="numpy")
    assert tr.x[-1, 1, 0] == pytest.approx(0.9 * L, abs=1e-4)
    # the actuator's work went into the damping (and what is left stored and moving)
    e = tr.energy[-1]
    assert e[8] == pytest.approx(e[5] + e[4] + e[0], rel=1e-3) and abs(e[2]) < 1e-4 * e[8]


def _driven_prism() -> tuple[TrussModel, tf.Structure, np.ndarray]:
    s = tf.builders.prism(prestrain=1e-3).structure
    top = s.node_set("top")
    force = np.zeros((s.n_nodes, 3))
    force[top, 2] = -0.2
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81], damping=Damping(mass=300.0, stiffness=2e-7, members=1e-3),
                       timed_loads=[TimedLoad(force, Sine(1.0, 2e3))],
                       actuators=[Actuator(s.member_set("cross_cables"), Sine(0.002, 3e3, offset=1.0))])
    v0 = np.zeros((s.n_nodes, 3))
    v0[top, 2] = -0.02
    return model, s, v0


def _both_backends(model: TrussModel, x0: np.ndarray, v0: Any, t_end: float, fields: tuple[str, ...] = ("x", "v"),
                   **kw: Any) -> list[Any]:
    """The run on the numpy stepper and on the fused kernel: the kernel ran it, and gave the same bits in every
    recorded field and the audit."""
    runs = [simulate(model, x0, v0, t_end, backend=b, check_every=7, record=Recorder(20, fields), **kw)
            for b in ("numpy", "numba")]
    assert runs[1].backend == "numba"
    for name in (*("law_states" if f == "law_state" else f for f in fields if f != "strain_peak"), "energy"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name
    return runs


def test_energy_balance_of_a_damped_loaded_actuated_prism_holds_to_1e_6():
    model, s, v0 = _driven_prism()
    tr = simulate(model, s.nodes, v0, 1e-3, safety=0.05, check_every=20, backend="auto")
    assert tr.status == 0
    e = tr.energy
    scale = np.abs(e[:, [0, 4, 5, 6, 8]]).max()  # kinetic, stored, damped, work, drives
    assert e[-1, 5] > 0.01 * scale and np.abs(e[-1, 8]) > 0.01 * scale  # every part at work
    assert np.abs(e[:, 2] - e[0, 2]).max() < 1e-6 * scale


def test_a_driven_run_resumed_from_a_checkpoint_is_bit_identical():
    model, s, v0 = _driven_prism()
    kept: list = []
    kw = dict(safety=0.1, check_every=50, record=Recorder(25, ("x", "v")))
    full = simulate(model, s.nodes, v0, 2e-4, observers=[Checkpointer(200, kept.append)], **kw)
    resumed = simulate(model, s.nodes, v0, 2e-4, resume=kept[0], **kw)
    assert kept[0].state.driven != 0
    assert np.array_equal(full.x, resumed.x) and np.array_equal(full.energy, resumed.energy)


def test_numba_runs_actuators_with_the_numpy_bits():
    """Sine and Table actuators on cables and on a bar, under gravity, a load history and mass damping: the fused
    kernel's positions, velocities, strain peaks and audit (the drives' work included) are the numpy stepper's."""
    pytest.importorskip("numba")
    s = tf.builders.prism(prestrain=1e-3).structure
    top = s.node_set("top")
    force = np.zeros((s.n_nodes, 3))
    force[top, 2] = -0.2
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81], damping=Damping(mass=300.0),
                       timed_loads=[TimedLoad(force, Sine(1.0, 2e3))],
                       actuators=[Actuator(s.member_set("cross_cables"), Sine(0.002, 3e3, offset=1.0)),
                                  Actuator(s.member_set("top_cables"), Table([0.0, 2e-4, 5e-4], [1.0, 0.97, 0.98])),
                                  Actuator(s.member_set("bars")[:1], Sine(0.001, 2e3, offset=1.0))])
    runs = _both_backends(model, s.nodes, None, 5e-4, ("x", "v", "strain_peak"))
    assert np.abs(runs[0].energy[-1, 8]) > 0  # the drives did work
    assert np.array_equal(runs[0].recorded("strain_peak"), runs[1].recorded("strain_peak"))


def test_numba_damps_actuated_structures_through_their_members_with_the_numpy_bits():
    pytest.importorskip("numba")
    model, s, v0 = _driven_prism()  # β and dashpots with actuators: each half stage at its own time
    runs = _both_backends(model, s.nodes, v0, 5e-4)
    assert runs[0].energy[-1, 5] > 0  # the members damped


def test_numba_runs_motions_with_damping_friction_actuators_and_stateful_laws_with_the_numpy_bits():
    """A free prism on a moving table: member dashpots and Rayleigh damping, a ground with friction under it,
    yielding bars and breaking cables, and an actuator on the cables the table's nodes hold (its rest lengths
    enter the drivers' f_int). The drivers' power is a member pass on a copy of the law state: it commits none."""
    pytest.importorskip("numba")
    from tensfem.dynamics import Ground
    from tensfem.laws import BreakingCable, YieldingBar

    plain = tf.builders.prism(prestrain=1e-3, supports="none").structure
    stateful = plain.with_law(YieldingBar(yield_strain=2e-5), plain.member_set("bars"))
    stateful = stateful.with_law(BreakingCable(rupture_strain=2.5e-3), plain.member_set("cross_cables"))
    bottom = plain.node_set("bottom")
    d = np.zeros((plain.n_nodes, 3))
    d[bottom, 2], d[bottom, 0] = 1e-5, 3e-6
    ground = Ground(point=[0.0, 0.0, -2e-6], normal=[0.0, 0.0, 1.0], stiffness=1e4, friction=0.3)
    cases = {"damped through the members, on a frictional ground":
             (plain, dict(damping=Damping(mass=50.0, stiffness=1e-7, members=1e-3), ground=ground)),
             "yielding, breaking, actuated at the table":
             (stateful, dict(damping=Damping(mass=50.0), actuators=[
                 Actuator(plain.member_set("bottom_cables"), Table([0.0, 1e-3], [1.0, 0.99]))]))}
    for s, extra in cases.values():  # (the keys say what each case holds)
        model = TrussModel(s, gravity=[0.0, 0.0, -9.81], motions=[Motion(d, Sine(1.0, 2e3))], **extra)
        runs = _both_backends(model, s.nodes, None, 1e-3, ("x", "v", "law_state"))
    assert np.any(runs[0].law_state[:plain.n_members] != 0)  # the laws' state moved


def test_numba_runs_prescribed_motions_with_the_numpy_bits():
    """Two motions (a Sine on the bottom's z, a Table on its x) with a load history and gravity on a free prism:
    the fused kernel places the moved DOFs after every drift and integrates the drivers' power as numpy does."""
    pytest.importorskip("numba")
    s = tf.builders.prism(prestrain=1e-3, supports="none").structure
    bottom, top = s.node_set("bottom"), s.node_set("top")
    dz, dx, force = (np.zeros((s.n_nodes, 3)) for _ in range(3))
    dz[bottom, 2], dx[bottom, 0], force[top, 2] = 1e-5, 2e-6, -0.1
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81], timed_loads=[TimedLoad(force, Sine(1.0, 1e3))],
                       motions=[Motion(dz, Sine(1.0, 2e3)), Motion(dx, Table([0.0, 2e-4, 5e-4], [0.0, 1.0, 0.5]))])
    runs = _both_backends(model, s.nodes, None, 5e-4)
    assert np.abs(runs[0].energy[-1, 8]) > 0  # the drivers did work


def test_numba_runs_load_histories_with_the_numpy_bits():
    pytest.importorskip("numba")
    s = tf.builders.prism(prestrain=1e-3).structure
    top = s.node_set("top")
    down, side = np.zeros((s.n_nodes, 3)), np.zeros((s.n_nodes, 3))
    down[top, 2], side[top, 0] = -0.2, 0.05
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81], damping=Damping(mass=100.0, members=1e-3),
                       timed_loads=[TimedLoad(down, Sine(1.0, 2e3, phase=0.3)),
                                    TimedLoad(side, Table([0.0, 1e-4, 3e-4], [0.0, 1.0, -0.5]))])
    a, b = (simulate(model, s.nodes, None, 5e-4, backend=backend, check_every=7, record=Recorder(20, ("x", "v")))
            for backend in ("numpy", "numba"))
    assert b.backend == "numba" and a.energy[:, 8].max() != 0
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v) and np.array_equal(a.energy, b.energy)


def test_actuator_errors():
    s = bar()
    with pytest.raises(tf.ValidationError, match="member 0 has two actuators"):
        TrussModel(s, actuators=[Actuator([0], Sine(0.1, 1.0, offset=1.0))] * 2)
    yielding = s.with_law(tf.laws.YieldingCable(yield_strain=0.01), [0])
    with pytest.raises(tf.ValidationError, match="cannot be actuated"):
        TrussModel(yielding, actuators=[Actuator([0], Sine(0.1, 1.0, offset=1.0))])


def _rod(name: str) -> str:
    """A 1 m rod of 100 N/m from a massless base node to a 2 kg tip: the scenes below add what drives it."""
    return f"""
[scene]
name = "{name}"

[structure]
nodes = [[0.0], [1.0]]
members = [[0, 1]]
kind = ["bar"]
axial_stiffness = [100.0]
node_mass = [0.0, 2.0]
node_sets = {{ base = [0], tip = [1] }}
member_sets = {{ rod = [0] }}
"""


SCENE = _rod("driven") + """
[[support]]
nodes = "base"

{rest}

[integrator]
t_end = 3.0
dt = 5e-4
backend = "numpy"

[output]
every = 10
fields = ["x"]
"""


def _scene(tmp_path, rest: str):
    from tensfem.scene.model import load_scene

    p = tmp_path / "driven.toml"
    p.write_text(SCENE.replace("{rest}", rest))
    return load_scene(p)


def test_a_scene_with_a_sine_load_runs_the_closed_form(tmp_path):
    res = tf.run_scene(_scene(tmp_path, '[[load]]\nnodes = "tip"\nforce = [1.0]\n'
                                        'sine = { amplitude = 1.0, frequency = 0.477464829275686 }'), out=None)
    tr = res.trajectory
    w, wl = math.sqrt(50.0), 3.0
    u = 1.0 / 2.0 / (w * w - wl ** 2) * (np.sin(wl * tr.t) - wl / w * np.sin(w * tr.t))
    assert np.abs(tr.x[:, 1, 0] - 1.0 - u).max() < 1e-9 * np.abs(u).max()


def test_a_scene_actuator_shortens_its_member(tmp_path):
    res = tf.run_scene(_scene(tmp_path, '[[actuator]]\nmembers = "rod"\nrest_length = { t = [0.0, 1.0], value = '
                                        '[1.0, 0.95] }\n[damping]\nmass = 14.0'), out=None)
    assert res.trajectory.x[-1, 1, 0] == pytest.approx(0.95, abs=1e-4)


@pytest.mark.parametrize("rest, pattern", [
    ('[[load]]\nnodes = "tip"\nforce = [1.0]\nsine = { amplitude = 1.0 }', r"\[load #1\] sine: expected"),
    ('[[load]]\nnodes = "tip"\nforce = [1.0]\nhistory = { t = [1.0, 0.0], value = [0.0, 1.0] }',
     r"\[load #1\] history: t must increase"),
    ('[[actuator]]\nmembers = "rod"\nstrain = 0.1', r"\[\[actuator\]\] #1: a dynamic actuator needs rest_length"),
    ('[[load]]\nnodes = "tip"\nforce = [1.0]\ndead = true\nsine = { amplitude = 1.0, frequency = 1.0 }',
     r"\[\[load\]\] #1 dead: a dead load is constant"),
])
def test_drive_tables_are_checked_in_one_line(tmp_path, rest, pattern):
    from tensfem.scene.model import SceneError

    with pytest.raises(SceneError, match=pattern):
        _scene(tmp_path, rest)


def test_base_excitation_drives_the_mass_as_its_closed_form_and_the_driver_work_closes_the_audit():
    from tensfem.dynamics.drives import Motion

    s = tf.Structure([[0.0], [1.0]], [[0, 1]], ["bar"], axial_stiffness=[K], rest_length=[1.0],
                     node_mass=[0.1, M], fixed=[[False], [False]])
    amp, w_base = 0.01, 3.0
    d = np.zeros((2, 1))
    d[0, 0] = amp
    model = TrussModel(s, motions=[Motion(d, Sine(1.0, w_base / (2 * math.pi)))])
    w = math.sqrt(K / M)
    runs = _harmonically_driven(model, s.nodes, amp * w * w / (w * w - w_base ** 2), w_base, "auto")
    for tr, error, _, _ in runs:
        assert error < 1e-10 * amp
        assert np.abs(tr.x[:, 0, 0] - amp * np.sin(w_base * tr.t)).max() < 1e-15
    tr = runs[-1][0]
    audits = [a for *_, a in runs]
    assert tr.status == 0 and tr.t_energy[-1] == pytest.approx(3.0)  # on the fused kernel where numba is
    assert audits[1] < audits[0] / 3.5 and audits[1] < 1e-4 * np.abs(tr.energy[:, 8]).max()


BASE = _rod("shaken") + """
[[prescribed]]
nodes = "base"
displacement = [0.01]
sine = { amplitude = 1.0, frequency = 0.477464829275686 }

[integrator]
t_end = 3.0
dt = 5e-4

[output]
every = 10
fields = ["x"]
histories = ["base", "tip"]
"""


def test_a_scene_shakes_its_base(tmp_path):
    from tensfem.scene.model import load_scene

    (tmp_path / "shaken.toml").write_text(BASE)
    res = tf.run_scene(load_scene(tmp_path / "shaken.toml"), out=tmp_path / "run", plots_enabled=False)
    tr = res.trajectory
    w, wb = math.sqrt(50.0), 3.0
    u = 0.01 * w * w / (w * w - wb ** 2) * (np.sin(wb * tr.t) - wb / w * np.sin(w * tr.t))
    assert np.abs(tr.x[:, 1, 0] - 1.0 - u).max() < 1e-9 * 0.01
    assert (tmp_path / "run/histories.csv").exists() and res.summary["success"]
    (tmp_path / "bad.toml").write_text(BASE.replace("sine = { amplitude = 1.0, frequency = 0.477464829275686 }", ""))
    from tensfem.scene.model import SceneError

    with pytest.raises(SceneError, match=r"\[\[prescribed\]\] #1: a dynamic motion needs history"):
        load_scene(tmp_path / "bad.toml")


def test_the_shaker_scene_moves_the_top_with_the_table_and_closes_its_audit(tmp_path):
    res = tf.run_scene("tensfem/scenes/prism_shaker.toml", out=tmp_path / "sh", plots_enabled=False)
    tr, s = res.trajectory, res.summary
    assert s["success"] and s["energy_drift"] < 1e-4
    st = tf.builders.prism(prestrain=1e-3).structure
    bottom, top = st.node_set("bottom"), st.node_set("top")
    base = tr.x[:, bottom, 2].mean(axis=1)
    assert np.abs(base - 1e-5 * np.sin(2 * math.pi * 2000.0 * tr.t)).max() < 1e-15  # the table's motion, exactly
    lift = tr.x[:, top, 2].mean(axis=1) - st.nodes[top, 2].mean()
    assert 0.5e-5 < np.abs(lift).max() < 1.5e-5  # the top follows the table, with the prism's dynamics on top
    assert tr.energy[-1, 5] > 0 and tr.energy[:, 8].max() > 0  # the dashpots took some of the shaker's work


def test_an_empty_node_set_in_histories_is_refused_before_the_run(tmp_path):
    from tensfem.scene.compose import compose, dynamic_setup
    from tensfem.scene.model import SceneError, load_scene

    (tmp_path / "empty.toml").write_text(BASE.replace('node_sets = { base = [0], tip = [1] }',
                                                      'node_sets = { base = [0], tip = [1], none = [] }')
                                         .replace('histories = ["base", "tip"]', 'histories = ["none"]'))
    with pytest.raises(SceneError, match=r"\[output\] histories: the node set 'none' is empty"):
        dynamic_setup(compose(load_scene(tmp_path / "empty.toml")))


def test_twice_integrates_an_acceleration_record_and_a_sine_exactly():
    from scipy.integrate import cumulative_trapezoid

    from tensfem.dynamics.drives import Twice

    ts = np.linspace(0.0, 0.6, 120001)
    for phi in (Table([0.0, 0.1, 0.3, 0.4], [0.0, 2.0, -1.0, 0.5]), Table([0.05, 0.2], [1.0, -3.0]),
                Sine(3.0, 5.0, phase=0.4, offset=0.2)):
        a = np.array([phi(t) for t in ts])
        v = cumulative_trapezoid(a, ts, initial=0.0)  # independent: the trapezoid rule on a fine grid
        d = cumulative_trapezoid(v, ts, initial=0.0)
        tw = Twice(phi)
        got_v = np.array([tw.rate(t) for t in ts[::200]])
        got_d = np.array([tw(t) for t in ts[::200]])
        assert np.abs(got_v - v[::200]).max() < 1e-8 and np.abs(got_d - d[::200]).max() < 1e-9
    with pytest.raises(tf.ValidationError, match="Table or a Sine"):
        Twice(lambda t: t)  # type: ignore[arg-type]


def test_a_base_driven_by_its_acceleration_moves_the_mass_as_its_closed_form():
    from tensfem.dynamics.drives import Twice

    k, m, amp, f = 400.0, 1.0, 2.0, 3.0
    s = tf.Structure([[0.0], [1.0]], [[0, 1]], "bar", axial_stiffness=k, node_mass=[1.0, m],
                     fixed=[[False], [False]])
    pattern = np.array([[1.0], [0.0]])
    drive = Twice(Sine(amp, f))
    w0, w = math.sqrt(k / m), 2 * math.pi * f
    errors = []
    for dt in (2e-4, 1e-4):
        tr = simulate(TrussModel(s, motions=[Motion(pattern, drive)]), s.nodes, None, 1.0, integrator="verlet",
                      dt=dt, record=Recorder(every=round(1e-3 / dt), fields=("x",)))
        # relative to the base, z'' + w0² z = −a_base(t) from rest: z = −A/(w0² − w²) (sin wt − (w/w0) sin w0 t)
        z = -amp / (w0 ** 2 - w ** 2) * (np.sin(w * tr.t) - w / w0 * np.sin(w0 * tr.t))
        base = np.array([drive(t) for t in tr.t])
        assert np.abs(tr.x[:, 0, 0] - base).max() == 0.0  # the base where the record puts it, exactly
        errors.append(np.abs(tr.x[:, 1, 0] - 1.0 - base - z).max() / np.abs(z).max())
        assert tr.energy_drift < 1e-8
    assert errors[1] < 5e-6 and 3.5 < errors[0] / errors[1] < 4.5  # Verlet's second order


def test_the_quake_scene_moves_its_table_by_the_record_integrated_twice(tmp_path):
    from scipy.integrate import cumulative_trapezoid

    res = tf.run_scene("tensfem/scenes/prism_quake.toml", out=tmp_path / "q", plots_enabled=False)
    tr, s = res.trajectory, res.summary
    assert s["success"] and s["energy_drift"] < 1e-6
    st = tf.builders.prism(prestrain=1e-3).structure
    bottom, top = st.node_set("bottom"), st.node_set("top")
    ts = np.linspace(0.0, 2e-4, 20001)
    rec = Table([0.0, 5e-5, 1.5e-4, 2e-4], [0.0, 2e4, -2e4, 0.0])
    moved = cumulative_trapezoid(cumulative_trapezoid([rec(t) for t in ts], ts, initial=0.0), ts)[-1]
    base = tr.x[:, bottom, 0].mean(axis=1) - st.nodes[bottom, 0].mean()
    assert base[-1] == pytest.approx(moved, rel=1e-6)  # at rest after the pulse, where the record puts it
    sway = tr.x[:, top, 0].mean(axis=1) - st.nodes[top, 0].mean() - base
    assert np.abs(sway).max() > 0.1 * moved  # the top lags and rings


def test_a_motion_is_a_displacement_or_an_acceleration(tmp_path):
    from tensfem.scene.model import SceneError, load_scene

    both = BASE.replace("displacement = [0.01]", "displacement = [0.01]\nacceleration = [1.0]")
    neither = BASE.replace("displacement = [0.01]", "")
    for text in (both, neither):
        (tmp_path / "m.toml").write_text(text)
        with pytest.raises(SceneError, match=r"displacement = \[\.\.\.\] or acceleration"):
            load_scene(tmp_path / "m.toml")
    (tmp_path / "z.toml").write_text(BASE.replace("displacement = [0.01]", "acceleration = [0.0]"))
    with pytest.raises(SceneError, match=r"\[\[prescribed\]\] #1 acceleration: must not be zero"):
        tf.run_scene(str(tmp_path / "z.toml"), out=None, plots_enabled=False)


def test_numba_runs_acceleration_records_with_the_numpy_bits():
    pytest.importorskip("numba")
    from tensfem.dynamics.drives import Twice

    s = tf.builders.prism(prestrain=1e-3, supports="none").structure
    bottom = s.node_set("bottom")
    ax, az = np.zeros((s.n_nodes, 3)), np.zeros((s.n_nodes, 3))
    ax[bottom, 0], az[bottom, 2] = 1.0, 1.0
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81], damping=Damping(mass=50.0),
                       motions=[Motion(ax, Twice(Table([0.0, 5e-5, 1.5e-4, 2e-4], [0.0, 2e4, -2e4, 0.0]))),
                                Motion(az, Twice(Sine(5e3, 3e3, phase=0.2, offset=-100.0)))])
    runs = _both_backends(model, s.nodes, None, 6e-4)
    assert np.abs(runs[0].energy[-1, 8]) > 0  # the table did work


def test_the_audit_of_a_member_damped_actuated_prism_converges_at_second_order():
    # the closing half velocity stage takes the actuated rest lengths of the step's end
    model, s, v0 = _driven_prism()
    miss = []
    for safety in (0.1, 0.05):
        e = simulate(model, s.nodes, v0, 1e-3, safety=safety, check_every=1).energy
        miss.append(np.abs(e[:, 2] - e[0, 2]).max())
    assert 3.0 < miss[0] / miss[1] < 5.5


def test_a_huge_motion_stops_the_run_instead_of_overflowing_its_energy_scale():
    # the audit's scale Σ k (D max φ)² passed the largest float: an OverflowError before the run (issue 34)
    s = tf.Structure([[0.0], [1.0]], [[0, 1]], "bar", axial_stiffness=1.0, node_mass=[1.0, 1.0],
                     fixed=[[False], [False]])
    model = TrussModel(s, motions=[Motion(np.array([[1e300], [0.0]]), Sine(1.0, 1.0))])
    assert model.load_energy_scale() == math.inf
    tr = simulate(model, s.nodes, None, 1.0, dt=1e-3)
    assert tr.status == -1 and "non-finite" in tr.message


@pytest.mark.parametrize("drive", ["load", "actuator", "motion"])
def test_the_audit_closes_at_second_order_across_a_tables_kinks(drive: str) -> None:
    """A table's knots fall inside steps (none on the step grid): the drives' work is split there
    (drives.table_kink_work), and the audit's error falls as the step squared, not as the step (which the plain
    trapezoid gave: across a knot it is off by the step times the jump of φ'). Both backends, the same bits."""
    s = tf.Structure([[0.0], [L]], [[0, 1]], ["bar"], axial_stiffness=[K * L], rest_length=[L],
                     node_mass=[0.1, M], fixed=[[drive != "motion"], [False]])
    table = Table([0.0123, 0.1377, 0.2519, 0.3], [1.0, 0.9, 0.95, 0.93])
    pattern = np.zeros((2, 1))
    pattern[1 if drive == "load" else 0, 0] = 3.0 if drive == "load" else 0.05
    kw: dict[str, Any] = {"load": dict(timed_loads=[TimedLoad(pattern, table)]),
                          "actuator": dict(actuators=[Actuator([0], table)]),
                          "motion": dict(motions=[Motion(pattern, table)])}[drive]
    miss = []
    for dt in (4e-3, 5e-4):
        runs = _both_backends(TrussModel(s, **kw), s.nodes, None, 0.5, fields=("x",), dt=dt, integrator="verlet")
        e = runs[0].energy
        assert np.abs(e[:, 8]).max() > 1e-3  # the drive worked
        miss.append(np.abs(e[:, 2] - e[0, 2]).max())
    assert miss[0] / miss[1] > 30  # eight times smaller steps: 64 at second order, 8 at first


def test_the_split_rule_integrates_a_tables_rate_times_a_linear_function_exactly() -> None:
    """trapezoid + kink_work = ∫ φ'(t) G(t) dt for G linear, against scipy's quad split at the knots, over steps
    with knots inside, at their end, before the table and past it; and 0 where the step holds no knot."""
    from scipy.integrate import quad

    from tensfem.dynamics.drives import kink_work

    table = Table([0.1, 0.25, 0.3, 0.62], [1.0, 0.4, 1.3, 0.8])
    g0, g1 = 2.0, -3.0
    for t0, t1 in [(0.2, 0.35), (0.05, 0.12), (0.28, 0.3), (0.3, 0.31), (0.5, 0.9), (0.0, 1.0), (0.26, 0.29)]:

        def g(t: float, t0: float = t0, t1: float = t1) -> float:
            return g0 + (g1 - g0) * (t - t0) / (t1 - t0)

        trap = 0.5 * (t1 - t0) * (table.rate(t0) * g0 + table.rate(t1) * g1)
        inside = [k for k in np.asarray(table.t) if t0 < k <= t1]
        exact = quad(lambda t: table.rate(t) * g(t), t0, t1, points=inside or None, epsabs=1e-14)[0]
        work = kink_work(table, t0, t1, g0, g1)
        assert trap + work == pytest.approx(exact, abs=1e-12)
        assert (work == 0.0) == (not inside)
    assert kink_work(Sine(1.0, 2.0), 0.0, 1.0, 1.0, 2.0) == 0.0


def test_a_long_record_with_many_knots_a_step_drives_both_backends_alike() -> None:
    """A load and an actuator by tables of 20001 knots, about ten in every step: the kernel finds each piece by
    bisection, as numpy's searchsorted does, and splits the drives' work at every knot, with the numpy bits; the
    audit still closes."""
    pytest.importorskip("numba")
    s = bar()
    t = np.linspace(0.0, 0.2, 20001)
    force = np.zeros((2, 1))
    force[1, 0] = 2.0
    model = TrussModel(s, timed_loads=[TimedLoad(force, Table(t, np.sin(300.0 * t)))],
                       actuators=[Actuator([0], Table(t, 1.0 - 0.02 * np.sin(170.0 * t) ** 2))])
    runs = _both_backends(model, s.nodes, None, 0.25, dt=1e-4, integrator="verlet")
    e = runs[0].energy
    assert np.abs(e[:, 8]).max() > 1e-3 and np.abs(e[:, 2] - e[0, 2]).max() < 1e-4 * np.abs(e[:, 8]).max()
