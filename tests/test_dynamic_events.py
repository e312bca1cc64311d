"""Events of explicit runs (tensfem.dynamics.events), located inside the step against closed forms."""

import math

import numpy as np
import pytest

import tensfem as tf
from tensfem.cli import main
from tensfem.dynamics.events import CableSlack, KineticEnergyBelow, MemberForceReaches, NodeDisplacementReaches

K, M, LBAR, DELTA = 2e3, 0.01, 0.1, 1e-4  # N/m, kg, m, m


def _mass_on_a_cable():
    """A mass at the end of a taut cable, released at rest with stretch δ: s(t) = δ cos(ωt) while taut, ω² = k/m,
    so the cable goes slack at t* = π / (2ω)."""
    s = tf.Structure([[0.0], [LBAR + DELTA]], [[0, 1]], "cable", stiffness=K, rest_length=LBAR,
                     fixed=[[True], [False]], node_mass=[0.0, M])
    return s, math.pi / 2 / math.sqrt(K / M)


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_a_terminal_slack_event_stops_the_run_at_the_closed_form_time(backend):
    s, t_star = _mass_on_a_cable()
    tr = tf.simulate(tf.TrussModel(s), s.nodes, None, 3 * t_star, dt=t_star / 50, backend=backend,
                     events=[CableSlack(0, terminal=True)], record=tf.Recorder(every=10, fields=("x", "v")))
    assert tr.status == 1 and tr.success and "cable 0 slack" in tr.message
    (ev,) = tr.events
    assert ev.terminal and ev.t == pytest.approx(t_star, rel=1e-9)  # PEFRL at ωh = π/100: error ~ (ωh)⁴
    assert tr.t[-1] == ev.t and tr.t_energy[-1] == ev.t  # the last frame and audit are the located state
    assert tr.x[-1, 1, 0] - LBAR == pytest.approx(0.0, abs=1e-12 * DELTA / 1e-4)
    assert tr.v[-1, 1, 0] == pytest.approx(-DELTA * math.sqrt(K / M), rel=1e-8)  # the speed s'(t*) = −δω
    assert abs(tr.energy[-1, 2] - tr.energy[0, 2]) < 1e-8 * tr.energy[0, 2]  # PEFRL's energy error at ωh = π/100


def test_the_located_time_converges_at_the_schemes_order():
    """Halving the step divides the located slack time's error by about 2⁴ with PEFRL and 2² with Verlet."""
    s, t_star = _mass_on_a_cable()
    for scheme, order in (("pefrl", 4), ("verlet", 2)):
        errs = []
        for n in (10, 20, 40):
            tr = tf.simulate(tf.TrussModel(s), s.nodes, None, 2 * t_star, dt=t_star / n, integrator=scheme,
                             backend="numpy", events=[CableSlack(0, terminal=True)])
            errs.append(abs(tr.events[0].t - t_star))
        rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all(rates > order - 0.3), (scheme, rates)


def test_non_terminal_events_are_recorded_in_order_and_the_run_goes_on():
    """A mass released slack (l = l̄ − δ) moving out at u: the cable becomes taut at t₁ = δ/u, then
    s(t) = (u/ω) sin ω(t − t₁), so the force rises through half its peak at t₁ + π/(6ω) and the cable goes slack
    again at t₁ + π/ω; the run reaches t_end (status 0) with the three events in time order."""
    w, u, gap = math.sqrt(K / M), 0.01, 0.37e-4
    s = tf.Structure([[0.0], [LBAR - gap]], [[0, 1]], "cable", stiffness=K, rest_length=LBAR,
                     fixed=[[True], [False]], node_mass=[0.0, M])
    t1 = gap / u
    v0 = np.array([[0.0], [u]])
    tr = tf.simulate(tf.TrussModel(s), s.nodes, v0, t1 + 1.5 * math.pi / w, dt=math.pi / w / 200, backend="numpy",
                     events=[CableSlack(0), CableSlack(0, direction=1),
                             MemberForceReaches(0, K * u / w / 2, direction=1)])
    assert tr.status == 0
    assert [e.name for e in tr.events] == ["cable 0 taut", f"member 0 force = {K * u / w / 2:g} N",
                                           "cable 0 slack"]
    # the kink of the cable law inside the step at t₁ costs the scheme its order there: the phase after it is
    # right to ~(ωh)², not (ωh)⁴
    assert [e.t for e in tr.events] == pytest.approx([t1, t1 + math.pi / 6 / w, t1 + math.pi / w], rel=2e-6)
    assert not any(e.terminal for e in tr.events)


def test_rest_and_displacement_events():
    """On a bar, s(t) = δ cos ωt and KE = ½ m (δω)² sin² ωt: the displacement reaches −δ/2 at ωt = π/3 and the
    kinetic energy falls below a quarter of its peak at ωt = 5π/6 (after the peak at π/2)."""
    w = math.sqrt(K / M)
    s = tf.Structure([[0.0], [LBAR + DELTA]], [[0, 1]], "bar", stiffness=K, rest_length=LBAR,
                     fixed=[[True], [False]], node_mass=[0.0, M])
    ke_peak = 0.5 * M * (DELTA * w) ** 2
    tr = tf.simulate(tf.TrussModel(s), s.nodes, None, math.pi / w, dt=math.pi / w / 200, backend="numpy",
                     events=[NodeDisplacementReaches(1, 0, -DELTA / 2), KineticEnergyBelow(ke_peak / 4)])
    assert [e.t for e in tr.events] == pytest.approx([math.pi / 3 / w, 5 * math.pi / 6 / w], rel=1e-8)
    with pytest.raises(tf.ValidationError, match=r"KineticEnergyBelow\.level"):
        tf.simulate(tf.TrussModel(s), s.nodes, None, 0.01, events=[KineticEnergyBelow(0.0)])
    with pytest.raises(tf.ValidationError, match=r"CableSlack\.member"):
        tf.simulate(tf.TrussModel(s), s.nodes, None, 0.01, events=[CableSlack(3)])


def test_a_dynamic_scene_stopped_by_a_terminal_event(tmp_path, capsys):
    """[[event]] in a dynamic scene: the run stops when the cable goes slack, exits 0, and its summary says when."""
    import json

    s, t_star = _mass_on_a_cable()
    scene = tmp_path / "cable.toml"
    scene.write_text(f"""
[scene]
name = "mass_on_a_cable"
[structure]
nodes = [[0.0], [{LBAR + DELTA!r}]]
members = [[0, 1]]
kind = "cable"
axial_stiffness = {K * LBAR!r}
rest_length = {LBAR!r}
node_mass = [0.0, {M!r}]
node_sets = {{ wall = [0], mass = [1] }}
[[support]]
nodes = "wall"
[analysis]
type = "dynamic"
[impact]
nodes = "mass"
v0 = 0.0
[integrator]
t_end = {3 * t_star!r}
dt = {t_star / 50!r}
[[event]]
type = "cable_slack"
member = 0
terminal = true
""")
    assert main(["--quiet", "run", str(scene), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == 1 and summary["success"]
    (ev,) = summary["events"]
    assert ev["name"] == "cable 0 slack" and ev["terminal"] and ev["t"] == pytest.approx(t_star, rel=1e-9)


def test_the_recorder_passed_in_holds_the_runs_frames():
    """issue 29: a Recorder passed to simulate used to stay empty; it now holds this run's frames, and a second
    run replaces them (never mixes)."""
    s, t_star = _mass_on_a_cable()
    rec = tf.Recorder(every=5, fields=("x",))
    tr = tf.simulate(tf.TrussModel(s), s.nodes, None, t_star, dt=t_star / 50, record=rec)
    assert rec.t == list(tr.t) and np.array_equal(np.array(rec.frames["x"]), tr.x)
    tr2 = tf.simulate(tf.TrussModel(s), s.nodes, None, t_star / 2, dt=t_star / 50, record=rec)
    assert len(rec.t) == len(tr2.t) < len(tr.t)


def test_a_cable_event_on_a_bar_is_refused():
    from tensfem.dynamics.events import CableSlack

    s = tf.Structure([[0.0], [1.0]], [[0, 1]], ["bar"], axial_stiffness=[1.0], node_mass=[0.0, 1.0],
                     fixed=[[True], [False]])
    with pytest.raises(tf.ValidationError, match=r"CableSlack\.member: member 0 carries compression"):
        tf.simulate(tf.TrussModel(s), s.nodes, [[0.0], [1.0]], 1.0, events=[CableSlack(0)])
