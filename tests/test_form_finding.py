"""Form finding by dynamic relaxation (docs/physics.md §16): shapes that follow from rest lengths alone, against
closed forms (the n-prisms' twist, the expanded octahedron's proportions) and an independent energy minimum."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

import tensfem as tf
from tensfem.builders.prism import prism, twist_angle
from tensfem.errors import TensfemError, ValidationError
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


# ---------------------------------------------------------------------------- target forces
def test_target_forces_give_the_octahedron_its_closed_form_shape() -> None:
    # the struts keep their rest length 0.4 m; the 24 cables must carry t = 10 N. The expanded octahedron's force
    # densities are −3/2 (strut over cable) and its cable/strut length ratio √6/4, so a strut carries −√6 t and is
    # 0.4 (1 − √6 t/EA) long; a cable's rest length is what gives it t at its length
    t, s = 10.0, octahedron(0.12, 0.2)
    r = relax(s, forces=np.where(s.is_cable, t, np.nan))
    assert r.success, r.message
    assert r.n_steps == 0 and "24 members at their target forces" in r.message
    L = r.structure.lengths()
    strut = 0.4 * (1 - math.sqrt(6) * t / 2e6)
    assert L[:6] == pytest.approx(strut, rel=1e-12)
    assert L[6:] == pytest.approx(math.sqrt(6) / 4 * strut, rel=1e-10)
    force = tf.Assembler(r.structure).member_state(r.x).force  # the returned structure's own laws
    assert force[6:] == pytest.approx(t, rel=1e-12)
    assert force[:6] == pytest.approx(-math.sqrt(6) * t, rel=1e-10)
    assert r.structure.rest_length[6:] == pytest.approx(2e3 * L[6:] / (2e3 + t), rel=1e-14)
    assert (r.structure.rest_length[:6] == 0.4).all()


@pytest.mark.parametrize("twist", [100.0, 130.0, 200.0])
def test_target_forces_twist_the_prism_to_its_self_stressed_angle_from_far_starts(twist: float) -> None:
    # the cables' forces of a self-stressed 3-prism and its bars' rest lengths give back that prism exactly, from
    # starts 50° off either side: an equilibrium that is unstable at constant cable forces (dynamic relaxation
    # cannot reach it; Levenberg–Marquardt does)
    own = prism(3, prestrain=1e-2, supports="none").structure
    t = tf.Assembler(own).member_state(own.nodes).force
    start = prism(3, twist_deg=twist, supports="none")
    guess = start.structure.replace(rest_length=np.where(own.is_bar, own.rest_length, 1.0))
    r = relax(guess, forces=np.where(own.is_cable, t, np.nan))
    assert r.success, r.message
    assert abs(twist_angle(r.x, start) - 150.0) < 1e-8
    assert np.abs(r.structure.lengths() - own.lengths()).max() < 1e-12 * own.lengths().max()
    assert r.structure.rest_length == pytest.approx(own.rest_length, rel=1e-10)


def test_a_node_hung_from_two_cables_at_given_tensions_sits_where_the_force_triangle_puts_it() -> None:
    # a load P hangs from two fixed points by cables at tensions t1, t2 (a statically determinate node): the
    # directions e1, e2 follow from t1 e1 + t2 e2 = P (the triangle of forces), the node lies where the rays from
    # the supports along −e1, −e2 meet
    A, B, P, t1, t2 = np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, -3.0]), 2.0, 2.5
    c1 = (t1 ** 2 + 9.0 - t2 ** 2) / (2 * t1 * 3.0)  # the angle between e1 and −P, by the law of cosines
    e1 = np.array([-math.sqrt(1 - c1 ** 2), c1])  # from the node towards A (up and left)
    e2 = (-P - t1 * e1) / t2
    # the node x = A − a e1 = B − b e2: two equations for the distances a, b
    a, b = np.linalg.solve(np.column_stack([-e1, e2]), B - A)
    s = tf.Structure(np.array([[0.0, 0.0], [1.0, 0.0], [0.4, -0.5]]), [[0, 2], [1, 2]], "cable",
                     axial_stiffness=100.0, rest_length=0.5, fixed=[[1, 1], [1, 1], [0, 0]])
    r = relax(s, load=np.array([[0, 0], [0, 0], P]), forces=[t1, t2])
    assert r.success, r.message
    assert a > 0 and b > 0
    assert r.x[2] == pytest.approx(A - a * e1, abs=1e-12)


def test_target_forces_are_refused_where_they_cannot_hold() -> None:
    s = octahedron(0.12, 0.2)
    bad = (([1.0] * 3, "expected 30 forces"), (np.where(s.is_cable, -1.0, np.nan), "must be a tension"),
           (np.where(s.is_bar, -3e6, np.nan), "compression of EA or more"),
           (np.where(s.is_cable, np.inf, np.nan), "finite or NaN"))
    for forces, match in bad:
        with pytest.raises(ValidationError, match=match):
            relax(s, forces=forces)
    with pytest.raises(ValidationError, match="polish = true"):
        relax(s, forces=np.where(s.is_cable, 1.0, np.nan), polish=False)
    law = s.with_law(tf.laws.YieldingCable(0.01), s.is_cable)
    with pytest.raises(ValidationError, match="nonlinear law"):
        relax(law, forces=np.where(s.is_cable, 1.0, np.nan))


def test_the_target_force_scene_finds_the_octahedron_and_refuses_a_member_given_twice(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tensfem.formats.structure_file import read_structure

    res = tf.run_scene("tensfem/scenes/octahedron_target_forces.toml", out=tmp_path / "t", plots_enabled=False)
    assert res.summary["success"] and res.summary["n_target_forces"] == 24
    assert res.summary["target_force_miss_N"] < 1e-10
    back = read_structure(tmp_path / "t" / "structure.vtu")
    t = tf.Assembler(back).member_state(back.nodes).force
    assert t[6:] == pytest.approx(10.0, rel=1e-10) and t[:6] == pytest.approx(-math.sqrt(6) * 10.0, rel=1e-10)
    text = open("tensfem/scenes/octahedron_target_forces.toml").read()
    twice = tmp_path / "twice.toml"
    twice.write_text(text + '\n[[target_force]]\nmembers = [6]\nforce = 5.0\n')
    with pytest.raises(TensfemError, match=r"\[\[target_force\]\] #2 members: member 6 already has a target"):
        tf.run_scene(twice, out=None)
