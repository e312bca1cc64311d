"""Form finding by dynamic relaxation (docs/physics.md §16): shapes that follow from rest lengths alone, against
closed forms (the n-prisms' twist, the expanded octahedron's proportions) and an independent energy minimum."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

import tensfem as tf
from tensfem.builders.prism import prism, twist_angle
from tensfem.errors import ValidationError
from tensfem.selfstress import analyze_equilibrium, super_stability
from tensfem.statics.relax import relax
from tensfem.verification.cases import octahedron


@pytest.mark.parametrize("n", [3, 4, 5])
def test_the_n_prism_twists_to_its_self_stressed_angle_from_its_rest_lengths(n: int) -> None:
    target = 90.0 + 180.0 / n
    rest = prism(n, prestrain=1e-3, supports="none").structure.rest_length  # at the self-stressed twist
    start = prism(n, twist_deg=target - 20.0, supports="none")
    guess = start.structure.replace(rest_length=rest)
    r = relax(guess)
    assert r.success, r.message
    assert twist_angle(guess.nodes, start) == pytest.approx(target - 20.0)
    assert abs(twist_angle(r.x, start) - target) < 1e-8


def test_the_expanded_octahedron_takes_its_proportions_from_equal_cable_rest_lengths() -> None:
    s = octahedron(0.12, 0.2)  # a guess: the equilibrium has the pairs b apart, not 1.2 b
    assert s.n_members == 30 and int(s.is_cable.sum()) == 24
    r = relax(s)
    assert r.success, r.message
    L = r.structure.lengths()
    assert np.ptp(L[:6]) < 1e-12 and np.ptp(L[6:]) < 1e-12
    assert L[6] / L[0] == pytest.approx(math.sqrt(6) / 4, abs=1e-8)
    an = analyze_equilibrium(r.structure)
    assert (an.n_self_stress, an.n_mechanisms) == (1, 1)
    t = tf.Assembler(r.structure).member_state(r.x).force
    assert (t[6:] > 0).all() and (t[:6] < 0).all()
    q = t / L
    assert q[0] / q[6] == pytest.approx(-1.5, rel=1e-8)  # the force densities' ratio, −3/2
    assert super_stability(r.structure, t).super_stable


def test_a_loaded_cable_hangs_in_the_shape_of_the_potential_minimum() -> None:
    # a cable of six segments between two supports, loaded at its inner nodes, relaxed from a straight line (a
    # start whose tangent is singular: Newton alone could not begin); the minimum of its potential energy is
    # found here by scipy's BFGS, without tensfem
    n, EA, rest = 6, 1e3, 0.19
    X = np.column_stack([np.linspace(0, 1, n + 1), np.zeros(n + 1)])
    fixed = np.zeros((n + 1, 2), dtype=bool)
    fixed[[0, -1]] = True
    C = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    s = tf.Structure(X, C, "cable", axial_stiffness=EA, rest_length=rest, fixed=fixed)
    P = np.array([0.0, -1.0, -2.0, -0.5, -1.5, -1.0, 0.0])
    load = np.column_stack([np.zeros(n + 1), P])
    r = relax(s, load=load)
    assert r.success, r.message

    def potential(z: np.ndarray) -> tuple[float, np.ndarray]:
        Y = X.copy()
        Y[1:-1] = z.reshape(-1, 2)
        d = np.diff(Y, axis=0)
        l = np.linalg.norm(d, axis=1)
        s_ = np.maximum(l - rest, 0.0)
        t = EA / rest * s_
        g = np.zeros_like(Y)
        g[1:] += (t / l)[:, None] * d  # ∂E/∂x of each segment's far end, and its negative at the near end
        g[:-1] -= (t / l)[:, None] * d
        g[:, 1] -= P
        return float(0.5 * EA / rest * np.sum(s_ * s_) - np.sum(P[1:-1] * Y[1:-1, 1])), g[1:-1].ravel()

    start = X[1:-1].copy()
    start[:, 1] = -0.1  # a sagged start: the straight line is a saddle for BFGS
    best = minimize(potential, start.ravel(), jac=True, method="BFGS", options={"gtol": 1e-11})
    assert np.allclose(r.x[1:-1].ravel(), best.x, atol=1e-7)


def test_relax_reports_a_run_that_runs_out_of_steps_and_refuses_bad_input() -> None:
    n = 3
    rest = prism(n, prestrain=1e-3, supports="none").structure.rest_length
    guess = prism(n, twist_deg=120.0, supports="none").structure.replace(rest_length=rest)
    r = relax(guess, max_steps=5, polish=False)
    assert not r.success and "not in equilibrium after 5 relaxation steps" in r.message
    with pytest.raises(ValidationError, match=r"relax\.x0"):
        relax(guess, np.zeros((2, 3)))
    with pytest.raises(ValidationError, match=r"relax\.max_steps"):
        relax(guess, max_steps=0)


def test_the_form_finding_scene_writes_a_structure_in_equilibrium(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tensfem.formats.structure_file import read_structure

    res = tf.run_scene("tensfem/scenes/octahedron_form_finding.toml", out=tmp_path / "f", plots_enabled=False)
    assert res.summary["success"] and res.summary["self_stress"] == {"n_self_stress": 1, "n_mechanisms": 1}
    back = read_structure(tmp_path / "f" / "structure.vtu")
    f = tf.Assembler(back).internal_force(back.nodes)
    t = tf.Assembler(back).member_state(back.nodes).force
    assert np.abs(f).max() < 1e-9 * np.abs(t).max()  # read back, the found shape is in equilibrium
    L = back.lengths()
    assert L[6] / L[0] == pytest.approx(math.sqrt(6) / 4, abs=1e-8)
