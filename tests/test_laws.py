"""Member laws: tangents and energies, and the statics and dynamics of structures whose members carry them, checked
against hand-derived answers."""

import logging
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

import tensfem as tf
from tensfem.dynamics import Recorder, TrussModel, simulate, simulate_reference
from tensfem.laws import Cable, LinearElastic, MemberLaw, TabulatedLaw, YieldingCable, make_law
from tensfem.statics import LoadControl, StaticProblem, trace_path


def cubic_law(**kw):
    """A tabulated compression law F = 800 ε + 5000 ε³ on [0, 0.6] (its own PCHIP is the reference)."""
    e = np.linspace(0, 0.6, 121)
    return TabulatedLaw(e, 800 * e + 5000 * e**3, eps_cut=0.5, **kw)


LAWS = [LinearElastic(), Cable(), YieldingCable(0.02), cubic_law(regularization="linear", lock_strain=0.55)]


@pytest.mark.parametrize("law", LAWS, ids=lambda law: law.type_name)
def test_tangent_and_energy_are_the_derivatives_of_the_law(law):
    """Central differences of t(s) give the returned tangent, and of the stored energy give t, away from kinks
    (state 0; the yielding cable also from a permanent elongation p and on its yield plateau)."""
    rest, k = np.full(7, 0.1), np.full(7, 2e3)
    s = np.array([-0.03, -0.012, -0.004, 0.0007, 0.0013, 0.0019, 0.004])  # slack/compressed, elastic, flowing
    states = [np.zeros(7)] + ([np.full(7, 0.0005)] if law.has_state else [])
    h = 1e-9
    for p in states:
        t, kt, new = law.force(s, rest, k, p)
        tp = law.force(s + h, rest, k, p)[0]
        tm = law.force(s - h, rest, k, p)[0]
        assert np.allclose((tp - tm) / (2 * h), kt, rtol=1e-5, atol=1e-6 * k[0])
        if not law.has_state:
            ep, em = law.energy(s + h, rest, k, p), law.energy(s - h, rest, k, p)
            assert np.allclose((ep - em) / (2 * h), t, rtol=1e-5, atol=1e-9)
        elastic = np.asarray(new) == p  # where the state did not move, the stored energy is ½ t²/k (linear laws)
        if law.type_name in ("linear", "cable", "yielding_cable"):
            assert np.allclose(law.energy(s, rest, k, new)[elastic], 0.5 * t[elastic] ** 2 / k[elastic])


def test_yielding_cable_flows_at_its_yield_force_and_keeps_the_permanent_set():
    law = YieldingCable(0.02)
    rest, k = np.array([0.1]), np.array([2e3])  # t_y = k l̄ ε_y = 4 N at s_y = 2 mm
    t, kt, p = law.force(np.array([0.005]), rest, k, np.zeros(1))
    assert t[0] == pytest.approx(4.0) and kt[0] == 0.0 and p[0] == pytest.approx(0.003)
    t, kt, p2 = law.force(np.array([0.004]), rest, k, p)  # unloading: elastic from the permanent set
    assert t[0] == pytest.approx(2e3 * 0.001) and kt[0] == 2e3 and p2[0] == p[0]
    t, kt, _ = law.force(np.array([0.002]), rest, k, p)  # below the permanent set: slack
    assert t[0] == 0.0 and kt[0] == 0.0
    assert law.dissipated(rest, k, p)[0] == pytest.approx(4.0 * 0.003)
    with pytest.raises(tf.ValidationError, match="yield_strain: must be positive"):
        YieldingCable(-1.0)
    with pytest.raises(tf.ValidationError, match="unknown law 'rubber'"):
        make_law("rubber")


def series_1d(laws, law_index, rest=(0.1, 0.15), stiffness=(2e3, 5e3)):
    X = np.array([[0.0], [rest[0]], [rest[0] + rest[1]]])
    fixed = np.array([[True], [False], [False]])
    return tf.Structure(X, [[0, 1], [1, 2]], ["cable", "bar"], stiffness=list(stiffness), laws=laws, law=law_index,
                        fixed=fixed, node_mass=[0.0, 0.1, 0.1])


def test_statics_traces_two_springs_with_a_tabulated_law_in_series():
    """Both springs carry the same force, so with one law the compressive strain is uniform: ε = δ / (l̄1 + l̄2), the
    reaction F(ε) and the middle node at l̄1 (1 − ε) — the tabulated law's own values, at every point of the path."""
    law = cubic_law()
    s = series_1d([law], [0, 0])
    d = np.zeros((3, 1))
    d[2, 0] = -1.0
    path = trace_path(StaticProblem(s, prescribed=d), LoadControl(step=0.01), lam_max=0.1)
    assert path.success, path.message
    eps = path.load_factor / 0.25
    assert np.allclose(-path.reactions[:, 2, 0], law(eps), rtol=1e-10, atol=1e-12)
    assert np.allclose(path.x[:, 1, 0], 0.1 * (1 - eps), rtol=1e-12)
    assert path.load_factor[-1] == pytest.approx(0.1)


def test_statics_traces_a_yielding_cable_in_series_with_an_elastic_bar():
    """Hand-derived: before yield t = δ / (1/k1 + 1/k2); after, t = t_y, the bar keeps t_y/k2 and the cable's
    permanent set is δ − t_y/k2 − t_y/k1."""
    k1, k2, eps_y = 2e3, 5e3, 0.02
    t_y = k1 * 0.1 * eps_y
    s = series_1d([YieldingCable(eps_y), LinearElastic()], [0, 1], stiffness=(k1, k2))
    d = np.zeros((3, 1))
    d[2, 0] = 1.0
    path = trace_path(StaticProblem(s, prescribed=d), LoadControl(step=2.5e-4), lam_max=0.006)
    assert path.success, path.message
    delta = path.load_factor
    exact = np.minimum(delta / (1 / k1 + 1 / k2), t_y)
    assert np.allclose(path.reactions[:, 2, 0], exact, rtol=1e-9, atol=1e-12)
    assert np.allclose(path.member_force, exact[:, None], rtol=1e-9, atol=1e-12)
    assert path.law_state is not None
    assert np.allclose(path.law_state[:, 0], np.maximum(delta - t_y / k2 - t_y / k1, 0.0), atol=1e-12)
    assert [e.kind for e in path.events] == ["yield"]
    assert path.events[0].load_factor == pytest.approx(t_y * (1 / k1 + 1 / k2), rel=1e-8)  # located
    assert path.events[0].members == (0,) and path.events[0].located


def test_dynamics_of_a_mass_on_a_yielding_cable_matches_the_energy_balance():
    """A mass thrown away from its anchor on a yielding cable: ½ m v0² = ½ k s_y² + t_y (s_max − s_y) gives the
    permanent set p = s_max − s_y; the cable unloads elastically and goes slack at s = p, where the mass has the
    speed s_y √(k/m); the audited energy (kinetic + stored + dissipated) is conserved."""
    k, rest, eps_y, m, v0 = 2e3, 0.1, 0.02, 0.05, 1.0
    s_y, t_y = eps_y * rest, k * eps_y * rest
    s = tf.Structure([[0.0], [rest]], [[0, 1]], "cable", stiffness=k, laws=[YieldingCable(eps_y)],
                     fixed=[[True], [False]], node_mass=[0.0, m])
    s_max = s_y + (0.5 * m * v0**2 - 0.5 * k * s_y**2) / t_y
    omega = math.sqrt(k / m)
    t_end = m * v0 / t_y + 3.0 / omega  # past the plastic stop (t_y decelerates the mass) and the unloading
    errors = {}
    for backend, safety in (("numpy", 0.02), ("numpy", 0.005), ("numba", 0.005)):
        if backend == "numba":
            pytest.importorskip("numba")
        tr = simulate(TrussModel(s), s.nodes, np.array([[0.0], [v0]]), t_end, integrator="verlet", safety=safety,
                      record=Recorder(every=1, fields=("x", "v")), backend=backend, check_every=20)
        assert tr.success, tr.message
        assert tr.law_state is not None and tr.x is not None and tr.v is not None
        errors[backend, safety] = abs(tr.law_state[0] / (s_max - s_y) - 1)
        if safety == 0.02:
            continue
        assert errors[backend, safety] < 1e-4
        assert tr.x[:, 1, 0].max() - rest == pytest.approx(s_max, rel=1e-4)
        assert tr.v[-1, 1, 0] == pytest.approx(-s_y * omega, rel=1e-3)  # flying back, slack
        assert tr.energy_drift < 1e-4
        assert tr.energy[-1, 3] == pytest.approx(t_y * (s_max - s_y), rel=1e-4)  # the dissipated work
    # the permanent set converges faster than first order with Verlet (PEFRL's inner force evaluations commit
    # plastic flow at its substep positions and drop it to first order: docs/physics.md §1)
    assert errors["numpy", 0.02] / errors["numpy", 0.005] > 6


def test_statics_of_one_yielding_cable_pulled_by_its_end():
    """One member, one free end pulled along it: the reaction is EA min(ε, ε_y) and the permanent elongation
    l̄ (ε − ε_y) once it yields — by hand, at every point of the path."""
    ea, rest, eps_y = 500.0, 0.2, 0.01
    s = tf.Structure([[0.0], [rest]], [[0, 1]], "cable", axial_stiffness=ea, laws=[YieldingCable(eps_y)],
                     fixed=[[True], [False]])
    d = np.array([[0.0], [1.0]])
    path = trace_path(StaticProblem(s, prescribed=d), LoadControl(step=2e-4, max_step=2e-4), lam_max=0.006)
    eps = path.load_factor / rest
    assert path.success and eps[-1] == pytest.approx(0.03)
    assert np.allclose(path.reactions[:, 1, 0], ea * np.minimum(eps, eps_y), rtol=1e-12, atol=1e-12)
    assert path.law_state is not None
    assert np.allclose(path.law_state[:, 0], rest * np.maximum(eps - eps_y, 0), rtol=1e-12, atol=1e-15)


@dataclass(frozen=True)
class StiffeningBar(LinearElastic):
    """t = k s + k3 s³: a user's law written as a subclass of a kernel law (issue 29)."""

    k3: float = 4e9
    type_name: ClassVar[str] = "stiffening_bar"

    def force(self, stretch, rest, k, state):
        return k * stretch + self.k3 * stretch**3, k + 3 * self.k3 * stretch**2, state

    def energy(self, stretch, rest, k, state):
        return 0.5 * k * stretch**2 + 0.25 * self.k3 * stretch**4

    def max_tangent(self, rest, k):
        return k + 3 * self.k3 * (0.02 * rest) ** 2


class OwnLaw(MemberLaw):
    """The same law subclassing MemberLaw directly, with no kernel code of its own."""

    type_name: ClassVar[str] = "own"
    force = StiffeningBar.force
    energy = StiffeningBar.energy
    max_tangent = StiffeningBar.max_tangent
    k3 = 4e9


def _stiffening_run(law, backend):
    s = tf.Structure([[0.0], [0.1]], [[0, 1]], "bar", stiffness=2e3, laws=[law], fixed=[[True], [False]],
                     node_mass=[0.0, 0.01])
    v0 = np.array([[0.0], [0.5]])
    return simulate(TrussModel(s), s.nodes, v0, 0.01, integrator="pefrl", dt=2e-5, backend=backend,
                    record=Recorder(every=500, fields=("x",)))


@pytest.mark.parametrize("law", [StiffeningBar(), OwnLaw()], ids=["subclass", "own"])
def test_a_user_law_runs_its_own_physics_on_every_backend(law, caplog):
    """A law the fused kernel does not implement by exact type runs on the numpy stepper under ``auto`` (saying
    why) and is refused under ``numba``; never the parent's linear law. The numpy run agrees with DOP853 on the same
    force routine, and differs from the linear bar by far more than that agreement."""
    pytest.importorskip("numba")
    reference = _stiffening_run(law, "numpy")
    with caplog.at_level(logging.INFO, logger="tensfem.dynamics.steppers"):
        auto = _stiffening_run(law, "auto")
    assert auto.backend == "numpy" and "does not implement law" in caplog.text
    assert np.array_equal(auto.x, reference.x)
    for backend in ("numba", "numba-parallel"):
        with pytest.raises(tf.ValidationError, match="does not implement law") as err:
            _stiffening_run(law, backend)
        assert "\n" not in str(err.value)
    s = tf.Structure([[0.0], [0.1]], [[0, 1]], "bar", stiffness=2e3, laws=[law], fixed=[[True], [False]],
                     node_mass=[0.0, 0.01])
    dop = simulate_reference(TrussModel(s), s.nodes, np.array([[0.0], [0.5]]), 0.01, method="DOP853", rtol=1e-11,
                             atol=1e-14, t_eval=reference.t)
    assert np.allclose(reference.x[:, 1, 0], dop.x[:, 1, 0], rtol=0, atol=1e-9)
    linear = _stiffening_run(LinearElastic(), "auto")
    assert abs(linear.x[-1, 1, 0] - reference.x[-1, 1, 0]) > 1e-5
