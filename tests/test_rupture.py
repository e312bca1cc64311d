"""Cables that break (docs/physics.md §14)."""

from __future__ import annotations

import numpy as np
import pytest

import tensfem as tf
from tensfem.builders.prism import prism
from tensfem.dynamics import Recorder, TrussModel, simulate
from tensfem.dynamics.steppers import fused_available
from tensfem.laws import BreakingCable
from tensfem.statics import LoadControl, StaticProblem, trace_path

KB, KC, ER = 100.0, 300.0, 0.01


def pair(mass: float = 0.0) -> tf.Structure:
    """A bar and a breaking cable side by side from two anchors to one node (1D)."""
    s = tf.Structure([[0.0], [0.0], [1.0]], [[0, 2], [1, 2]], ["bar", "cable"], axial_stiffness=[KB, KC],
                     rest_length=[1, 1], node_mass=[0.0, 0.0, mass], fixed=[[True], [True], [False]])
    return s.with_law(BreakingCable(rupture_strain=ER), [1])


def test_a_static_path_locates_the_break_and_jumps_to_the_bar_alone():
    P = 10.0
    path = trace_path(StaticProblem(pair(), loads={2: [P]}), LoadControl(step=0.05), lam_max=1.0)
    assert path.success
    rupture = next(e for e in path.events if e.kind == "rupture")
    assert rupture.located and rupture.members == (1,)
    assert rupture.load_factor == pytest.approx((KB + KC) * ER / P, rel=1e-8)  # where the cable reaches ε_r
    assert path.x[-1, 2, 0] - 1.0 == pytest.approx(P / KB, rel=1e-12)  # then the bar carries it all
    assert path.law_state[-1, 1] == pytest.approx(0.5 * KC * (ER * 1.0) ** 2, rel=1e-6)  # the energy released
    assert np.all(path.member_force[path.load_factor > rupture.load_factor + 1e-9, 1] == 0.0)  # broken for good


def test_a_dynamic_break_is_located_in_its_step_and_the_audit_closes_at_the_schemes_order():
    s = pair(mass=1.0)
    model = TrussModel(s)
    drifts, released = [], []
    for safety in (0.05, 0.025, 0.0125):
        tr = simulate(model, s.nodes, [[0.0], [0.0], [1.0]], 0.5, safety=safety, check_every=1)
        drifts.append(tr.energy_drift)
        released.append(float(tr.law_state[1]))
        assert tr.status == 0
        assert tr.energy[-1, 3] == pytest.approx(released[-1])  # the released energy is the audit's dissipated
    # the step is redone in two at the moment the cable reaches ε_r l̄: it releases ½ k (ε_r l̄)², and the audit
    # closes across the break to PEFRL's fourth order (each halving of the step divides the drift by about 16)
    assert released == pytest.approx([0.5 * KC * ER ** 2] * 3, rel=1e-12)
    assert drifts[0] < 1e-6 and all(9 < a / b < 25 for a, b in zip(drifts, drifts[1:], strict=False))


def test_two_cables_that_break_in_one_step_are_located_one_after_the_other():
    # two breaking cables of rupture strains 1 % and 1.0001 % beside a bar: at this step both pass theirs in one
    # step; each is located at its own moment, and the audit still closes
    s = tf.Structure([[0.0], [0.0], [0.0], [1.0]], [[0, 3], [1, 3], [2, 3]], ["bar", "cable", "cable"],
                     axial_stiffness=[KB, KC, KC], rest_length=[1, 1, 1], node_mass=[0.0, 0.0, 0.0, 1.0],
                     fixed=[[True], [True], [True], [False]])
    s = s.with_law(BreakingCable(rupture_strain=ER), [1]).with_law(BreakingCable(rupture_strain=ER * 1.0001), [2])
    tr = simulate(TrussModel(s), s.nodes, [[0.0], [0.0], [0.0], [1.0]], 0.3, safety=0.05, check_every=1)
    assert tr.law_state[1:] == pytest.approx([0.5 * KC * ER ** 2, 0.5 * KC * (ER * 1.0001) ** 2], rel=1e-12)
    assert tr.energy_drift < 1e-6


@pytest.mark.skipif(not fused_available(), reason="numba is not installed")
def test_the_fused_kernel_breaks_cables_with_the_numpy_bits():
    # a struck prism whose cables break: the kernel runs step by step and redoes each breaking step as numpy does
    s = prism(3, prestrain=1e-3).structure
    s = s.with_law(BreakingCable(rupture_strain=3e-3), s.member_set("cables"))
    v0 = np.zeros_like(s.nodes)
    v0[s.node_set("top")] = [0.7, 0.0, -2.0]
    runs = [simulate(TrussModel(s), s.nodes, v0, 2e-3, backend=b, record=Recorder(every=5, fields=("x", "v",
                                                                                                   "law_state")))
            for b in ("numpy", "numba")]
    assert [r.backend for r in runs] == ["numpy", "numba"] and np.count_nonzero(runs[0].law_state > 0) >= 2
    for name in ("x", "v", "law_states", "energy"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name


def test_rupture_errors():
    with pytest.raises(tf.ValidationError, match=r"BreakingCable\.rupture_strain: must be positive"):
        BreakingCable(0.0)
    from tensfem.scene.registry import build_law

    assert isinstance(build_law({"type": "breaking_cable", "rupture_strain": 0.02}), BreakingCable)
