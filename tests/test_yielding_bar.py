"""Bars that yield in tension and in compression (docs/physics.md §14): a cycled bar against a return mapping
written in the test, the dissipated work of the loop, the first yield located, a struck prism on both backends
bit for bit, and the energy audit across reversed plastic flow."""

from __future__ import annotations

import numpy as np
import pytest

import tensfem as tf
from tensfem.dynamics import Recorder, TrussModel, simulate
from tensfem.dynamics.steppers import fused_available
from tensfem.laws import YieldingBar
from tensfem.statics import StaticProblem, trace_schedule

K, L, EY = 1000.0, 1.0, 1e-3  # k = EA/l̄ [N/m], l̄ [m], ε_y


def _bar() -> tf.Structure:
    s = tf.Structure([[0.0], [L]], [[0, 1]], "bar", axial_stiffness=K * L, fixed=[[True], [False]])
    return s.with_law(YieldingBar(yield_strain=EY), [0])


def _elastoplastic(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Independent of tensfem: the force, permanent elongation and dissipated work of an elastic–perfectly-plastic
    spring along the elongations ``u``, by the scalar return mapping."""
    p, w, ty = 0.0, 0.0, K * EY * L
    force, perm = [], []
    for x in u:
        trial = K * (x - p)
        if abs(trial) > ty:
            q = x - np.sign(trial) * EY * L
            w += ty * abs(q - p)
            p = q
        force.append(K * (x - p))
        perm.append(p)
    return np.array(force), np.array(perm), w


def test_a_cycled_bar_draws_the_perfectly_plastic_loop_and_dissipates_its_area() -> None:
    s = _bar()
    pres = np.array([[0.0], [3 * EY * L]])
    path = trace_schedule(StaticProblem(s, prescribed=pres), [0.0, 1.0, -1.0, 1.0], 0.05)
    assert path.success and path.law_state is not None
    u = path.x[:, 1, 0] - L
    force, perm, work = _elastoplastic(u)
    assert path.member_force[:, 0] == pytest.approx(force, abs=1e-12)
    assert path.law_state[:, 0] == pytest.approx(perm, abs=1e-15)
    assert path.member_force[:, 0].min() == pytest.approx(-K * EY * L) and path.member_force[:, 0].max() == \
        pytest.approx(K * EY * L)
    # the loop's area: the first loading flows 2 ε_y l̄, each reversal 4 ε_y l̄, at t_y
    assert path.law_state[-1, 1] == pytest.approx(work, rel=1e-12)
    assert work == pytest.approx(10 * K * (EY * L) ** 2, rel=1e-12)


def test_a_bar_pushed_first_yields_in_compression_at_its_located_load() -> None:
    s = _bar()
    pres = np.array([[0.0], [-2 * EY * L]])
    path = trace_schedule(StaticProblem(s, prescribed=pres), [0.0, 1.0], 0.15)
    ev = next(e for e in path.events if e.kind == "yield")
    assert ev.located and ev.members == (0,) and ev.load_factor == pytest.approx(0.5, rel=1e-8)
    assert path.law_state is not None and path.law_state[-1, 0] == pytest.approx(-EY * L, rel=1e-12)


def _struck_vee() -> tuple[tf.Structure, np.ndarray]:
    """Two yielding bars and a yielding cable meeting at a struck node: one bar stretches and the other shortens,
    and both flow back on the rebound (the second slots of the two bars sit after the cable's own)."""
    s = tf.Structure([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [1.0, -1.0]], [[0, 2], [3, 2], [1, 2]],
                     ["bar", "cable", "bar"], axial_stiffness=K, node_mass=1.0, fixed=[[1, 1], [1, 1], [0, 0], [1, 1]],
                     prestrain=[0.0, 0.002, 0.0])
    s = s.with_law(YieldingBar(yield_strain=EY), [0, 2]).with_law(tf.laws.YieldingCable(yield_strain=3 * EY), [1])
    v0 = np.zeros_like(s.nodes)
    v0[2] = [0.2, 0.1]
    return s, v0


def _reversed(p: np.ndarray) -> bool:
    return bool(np.any(np.diff(p) > 0) and np.any(np.diff(p) < 0))


@pytest.mark.skipif(not fused_available(), reason="numba is not installed")
def test_the_fused_kernel_yields_bars_both_ways_with_the_numpy_bits() -> None:
    s, v0 = _struck_vee()
    assert list(s.law_set.second) == [3, -1, 4]
    runs = [simulate(TrussModel(s), s.nodes, v0, 1.0, safety=0.05, backend=b,
                     record=Recorder(every=1, fields=("x", "v", "law_state"))) for b in ("numpy", "numba")]
    assert [r.backend for r in runs] == ["numpy", "numba"]
    p = runs[0].law_states
    assert p[:, 0].max() > 0 > p[:, 2].min() and _reversed(p[:, 0])  # tension, compression, and flow back
    for name in ("x", "v", "law_states", "energy"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name


def test_the_audit_closes_across_reversed_flow_at_verlets_order() -> None:
    s, v0 = _struck_vee()
    drift = [simulate(TrussModel(s), s.nodes, v0, 1.0, safety=sf, integrator="verlet", check_every=1).energy_drift
             for sf in (0.05, 0.00625)]
    assert drift[1] < 2e-5 and drift[0] / drift[1] > 30  # 8 times the step: 64 at second order, 8 at first


def test_the_law_and_its_scene_table() -> None:
    with pytest.raises(tf.ValidationError, match=r"YieldingBar\.yield_strain: must be positive"):
        YieldingBar(0.0)
    res = tf.run_scene("tensfem/scenes/bar_cycle.toml", out=None, plots_enabled=False)
    assert res.summary["success"] and res.path.law_state is not None
    assert res.path.law_state[-1, 1] == pytest.approx(10 * 1000.0 * 1e-3 ** 2, rel=1e-12)


def test_a_schedule_of_elastic_laws_has_no_law_state():
    # every leg's law_state is None without a stateful law: joining them failed (issue 34's campaign, session 18)
    s = tf.Structure([[0.0], [L]], [[0, 1]], "bar", axial_stiffness=K * L, fixed=[[True], [False]])
    path = trace_schedule(StaticProblem(s, prescribed=np.array([[0.0], [1e-3]])), [0.0, 1.0, -1.0], 0.25)
    assert path.success and path.law_state is None
    assert path.member_force[-1, 0] == pytest.approx(-K * 1e-3, rel=1e-12)
