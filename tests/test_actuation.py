"""Rest-length control in statics: the load factor as the actuation (docs/physics.md §13)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tensfem as tf
from tensfem.statics import LoadControl, StaticProblem, settle, trace_path


def v_hang(k: float = 1e9) -> tf.Structure:
    """A node hanging from two anchors 2 m apart by two cables of rest length √2 (a right angle at the node)."""
    return tf.Structure([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0]], [[0, 2], [1, 2]], "cable", stiffness=[k, k],
                        rest_length=[math.sqrt(2)] * 2, fixed=[[True, True], [True, True], [False, False]])


def test_a_shortened_cable_moves_the_node_where_the_geometry_puts_it():
    # nearly inextensible cables under a 1 N weight: the node goes to the intersection of the two rest-length
    # circles about the anchors, the actuated one shrinking by 20 %
    p = settle(StaticProblem(v_hang(), actuation={1: -0.2}, dead_load={2: [0.0, -1.0]}))
    path = trace_path(p, LoadControl(step=0.1), lam_max=1.0)
    r1, r2 = math.sqrt(2), 0.8 * math.sqrt(2)
    x = (r1 ** 2 - r2 ** 2) / 4
    y = -math.sqrt(r1 ** 2 - (x + 1) ** 2)
    assert path.success and np.abs(path.x[-1, 2] - [x, y]).max() < 1e-8
    for lam, xn in zip(path.load_factor, path.x[:, 2], strict=True):  # every point on the way, too
        r2 = (1 - 0.2 * lam) * math.sqrt(2)
        xe = (r1 ** 2 - r2 ** 2) / 4
        assert np.abs(xn - [xe, -math.sqrt(r1 ** 2 - (xe + 1) ** 2)]).max() < 1e-8


def test_the_actuation_derivative_passes_a_taylor_test():
    s = tf.builders.prism(prestrain=1e-3).structure
    a = np.where(np.isin(np.arange(s.n_members), s.member_set("cross_cables")), -0.1, 0.0)
    p = StaticProblem(s, actuation=a)
    u = np.random.default_rng(3).normal(scale=1e-5, size=p.n_free)
    lam = 0.4
    R0, _, st = p.residual(u, lam)
    _, q = p.tangent(u, lam, st)
    errors = [np.linalg.norm((p.residual(u, lam + d)[0] - R0) / d + q) for d in (1e-3, 1e-4, 1e-5)]
    assert errors[0] / errors[1] == pytest.approx(10, rel=0.05) and errors[1] / errors[2] == pytest.approx(10, rel=0.05)


def test_the_morphing_prism_ends_in_equilibrium_with_its_shortened_rest_lengths(tmp_path):
    res = tf.run_scene("tensfem/scenes/prism_morphing.toml", out=tmp_path / "m", plots_enabled=False)
    path = res.path
    assert res.summary["success"] and path.load_factor[-1] == pytest.approx(1.0)
    s = tf.builders.prism(prestrain=1e-3).structure
    rest = s.rest_length.copy()
    rest[s.member_set("cross_cables")] *= 0.9
    # an independent check: the structure rebuilt with those rest lengths, through the assembler's own path
    shortened = s.replace(rest_length=rest)  # EA kept: the stiffness EA/l̄ follows
    f = tf.Assembler(shortened).internal_force(path.x[-1]).ravel()[~s.fixed.ravel()]
    assert np.abs(f).max() < 1e-9 * np.abs(path.member_force[-1]).max()
    assert path.x[-1, s.node_set("top"), 2].mean() < s.nodes[s.node_set("top"), 2].mean()  # the top came down


def test_actuation_errors_name_the_field():
    s = v_hang()
    with pytest.raises(tf.ValidationError, match=r"StaticProblem\.actuation: expected 2 finite"):
        StaticProblem(s, actuation=[0.1])
    yielding = s.with_law(tf.laws.YieldingCable(yield_strain=0.01), [0])
    with pytest.raises(tf.ValidationError, match=r"cannot be actuated"):
        StaticProblem(yielding, actuation={0: -0.1})
    p = StaticProblem(s, actuation={1: -2.0})
    with pytest.raises(tf.ValidationError, match=r"member 1's rest length reaches zero at λ = 0\.5"):
        p.rest_at(0.5)


def test_frequencies_along_an_actuated_path_are_refused_by_name():
    s = v_hang()
    p = settle(StaticProblem(s, actuation={1: -0.2}, dead_load={2: [0.0, -1.0]}))
    path = trace_path(p, LoadControl(step=0.5), lam_max=1.0)
    with pytest.raises(tf.ValidationError, match=r"path_modes: the frequencies along a rest-length-controlled"):
        tf.path_modes(p, path)
