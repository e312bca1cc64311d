"""Self-stress states, mechanisms, feasible prestress and prestress stability (tensfem/selfstress.py).

Every expected count or stiffness is derived here from first principles, not typed in from a run."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tensfem as tf
from tensfem.builders import chain, prism
from tensfem.builders.beam3d import beam3d
from tensfem.builders.strip2d import strip2d
from tensfem.builders.two_string import two_string
from tensfem.builders.von_mises import von_mises
from tensfem.dynamics import Recorder, TrussModel, simulate
from tensfem.laws import LinearElastic
from tensfem.selfstress import (
    analyze_equilibrium,
    equilibrium_matrix,
    feasible_self_stress,
    force_density_shape,
    prestress_stability,
    prestressed,
    stress_stiffness,
)
from tensfem.statics import LoadControl, StaticProblem, trace_path


def free(s: tf.Structure) -> tf.Structure:
    return s.replace(fixed=np.zeros_like(s.fixed))


def counts(s: tf.Structure) -> tuple[int, int]:
    an = analyze_equilibrium(s)
    lhs, rhs = an.maxwell_calladine()
    assert lhs == rhs, (lhs, rhs)
    return an.n_self_stress, an.n_mechanisms


@pytest.mark.parametrize("make", [
    lambda: prism().structure, lambda: free(prism().structure), lambda: free(prism(n=5, twist_deg=126).structure),
    lambda: two_string().structure, lambda: von_mises().structure, lambda: strip2d(2, 3).structure,
    lambda: free(strip2d(1, 4).structure), lambda: beam3d(2, 1, 1).structure,
    lambda: chain(LinearElastic(), n_discs=6).structure, lambda: free(chain(LinearElastic(), n_discs=6).structure),
])
def test_maxwell_calladine_on_the_builders(make):
    counts(make())


@settings(max_examples=40, deadline=None)
@given(dim=st.sampled_from([2, 3]), n=st.integers(3, 9), data=st.data())
def test_maxwell_calladine_on_random_frameworks(dim, n, data):
    seed = data.draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, dim))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    k = data.draw(st.integers(1, len(pairs)))
    members = np.array([pairs[i] for i in rng.choice(len(pairs), size=k, replace=False)])
    fixed = rng.random((n, dim)) < data.draw(st.sampled_from([0.0, 0.2]))
    kinds = ["bar" if rng.random() < 0.5 else "cable" for _ in range(k)]
    s = tf.Structure(X, members, kinds, axial_stiffness=1.0, fixed=fixed)
    an = analyze_equilibrium(s)
    assert an.maxwell_calladine()[0] == an.maxwell_calladine()[1]
    # the subspaces are what they claim: A t = 0, Aᵀ m = 0, mechanisms ⟂ rigid motions
    assert np.abs(an.A @ an.self_stress).max(initial=0) < 1e-10
    assert np.abs(an.A.T @ an.mechanisms).max(initial=0) < 1e-10
    assert np.abs(an.rigid.T @ an.mechanisms).max(initial=0) < 1e-10


def test_two_string_system_one_mechanism_stabilised_by_prestress():
    """Planar: the centre node (2 DOFs) held by two collinear strings: rank 1, so s = 2 − 1 = 1 (equal tensions)
    and m = 2 − 1 = 1 (the transverse motion). Tension t in strings of length l gives the centre a transverse
    stiffness 2t/l; compression the opposite sign."""
    ts = two_string(k=1000.0, l0=0.01, prestrain=0.02)
    s = ts.structure
    an = analyze_equilibrium(s)
    assert (an.n_self_stress, an.n_mechanisms) == (1, 1)
    assert np.allclose(np.abs(an.mechanisms[:, 0]), [0, 1])  # the centre's (x, y): the transverse motion
    A = tf.Assembler(s)
    stt = A.member_state(s.nodes)
    t, l0 = float(stt.force[0]), 0.01
    r = prestress_stability(s, A.tangent_stiffness(s.nodes, reduced=True), stt.force, analysis=an)
    assert r.stable and r.lowest_stress_stiffness == pytest.approx(2 * t / l0, rel=1e-12)
    flipped = prestress_stability(s, A.tangent_stiffness(s.nodes, reduced=True), -stt.force, analysis=an)
    assert not flipped.stable and flipped.lowest_stress_stiffness == pytest.approx(-2 * t / l0, rel=1e-12)


def _prism_sigma_min(twist):
    return analyze_equilibrium(free(prism(twist_deg=twist).structure)).singular_values.min()


def test_prism_self_stress_only_at_its_twist():
    """b = 4n members, j = 2n nodes: b − 3j + 6 = 6 − 2n; for n = 3 that is 0, so s = m. A regular prism
    holds a self-stress only at the twist where A drops rank: found here by minimising its smallest singular value,
    and checked to be 90° + 180°/n."""
    from scipy.optimize import minimize_scalar

    found = minimize_scalar(_prism_sigma_min, bounds=(120, 175), method="bounded", options={"xatol": 1e-10}).x
    assert found == pytest.approx(90 + 180 / 3, abs=1e-6)
    assert counts(free(prism(twist_deg=150.0).structure)) == (1, 1)
    assert counts(free(prism(twist_deg=140.0).structure)) == (0, 0)


def test_prism_prestress_is_stable_and_its_reverse_is_not():
    s = prism().structure
    fs = feasible_self_stress(free(s))
    assert fs.feasible and np.all(fs.t[s.is_bar] < 0) and np.all(fs.t[s.is_cable] > 0)
    ps = prestressed(s, cable_prestrain=1e-3)
    A = tf.Assembler(ps)
    stt = A.member_state(ps.nodes)
    K = A.tangent_stiffness(ps.nodes, reduced=True)
    good = prestress_stability(ps, K, stt.force)
    bad = prestress_stability(ps, K, -stt.force)
    assert good.stable and good.lowest_stress_stiffness > 0
    assert not bad.stable and bad.lowest_stress_stiffness == pytest.approx(-good.lowest_stress_stiffness)
    # the mode is the mechanism: the twist-and-drop of the top, which no member resists to first order
    an = analyze_equilibrium(ps)
    assert np.abs(an.A.T @ good.stress_mode).max() < 1e-10
    # the stress stiffness on that mode equals mᵀ G m
    G = stress_stiffness(ps, stt.force)
    m = good.stress_mode
    assert m @ G @ m == pytest.approx(good.lowest_stress_stiffness, rel=1e-10)


@pytest.mark.parametrize("radius,height", [(0.1, 0.15), (5e-3, 5.41e-3)])
def test_a_users_prism_with_a_target_prestrain_starts_in_equilibrium(radius, height):
    p = prism(radius=radius, height=height, prestrain=1e-3)
    s = p.structure
    A = tf.Assembler(s)
    stt = A.member_state(s.nodes)
    strain = stt.stretch / s.rest_length
    assert strain[s.is_cable].max() == pytest.approx(1e-3, rel=1e-12)
    assert np.all(stt.force[s.is_bar] < 0) and np.all(stt.force[s.is_cable] > 0)
    # to round-off: the bars' force comes from l − l̄ ≈ 1e-5 l, so about eps / 1e-5 relative
    assert np.abs(A.internal_force(s.nodes)).max() < 1e-9 * np.abs(stt.force).max()
    # the statics accept it: a small push on the top is traced from the unloaded equilibrium
    f = np.zeros_like(s.nodes)
    f[p.top, 2] = -1e-3 * np.abs(stt.force).max()
    path = trace_path(StaticProblem(s, f), LoadControl(0.25), lam_max=1.0)
    assert path.success and path.load_factor[-1] == pytest.approx(1.0)
    # the dynamics keep it at rest: no motion, no energy change
    traj = simulate(TrussModel(s), s.nodes, np.zeros_like(s.nodes), 1e-4, integrator="verlet",
                    record=Recorder(1000, ("x",)))
    assert traj.success and np.abs(traj.x[-1] - s.nodes).max() < 1e-9 * radius


def test_prestrain_off_the_self_stressed_twist_is_refused():
    with pytest.raises(tf.ValidationError, match=r"prism.prestrain.*150"):
        prism(twist_deg=140.0, prestrain=1e-3)


def test_builders_own_self_stress_is_a_feasible_state():
    """The strip's superposed X-module stress and the beam's per-cell stress lie in the null space of A, with
    cables in tension and bars in compression: special cases of the feasible self-stress."""
    for s in (strip2d(2, 4).structure, beam3d(2, 1, 1).structure):
        s = free(s)
        t = tf.Assembler(s).member_state(s.nodes).force
        an = analyze_equilibrium(s)
        assert np.abs(an.A @ t).max() < 1e-6 * np.abs(t).max()  # round-off of l − l̄ in the stiff bars
        proj = an.self_stress @ (an.self_stress.T @ t)
        assert np.abs(proj - t).max() < 1e-6 * np.abs(t).max()
        assert np.all(t[s.is_cable] >= 0) and np.all(t[s.is_bar] <= 0)
        fs = feasible_self_stress(s, an)
        # the beam's interface cables can carry no self-stress at all (they start unstressed): no state puts them
        # in tension, so only the strip's stress is strictly feasible
        assert set(fs.unstressable) == set(np.flatnonzero(t == 0))
        assert fs.feasible == (not fs.unstressable.size)


def test_a_structure_without_self_stress_cannot_be_prestressed():
    s = tf.Structure([[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 2], [2, 0]], ["cable", "cable", "bar"],
                     axial_stiffness=1.0)
    with pytest.raises(tf.ValidationError, match="no state of self-stress"):
        prestressed(s, cable_prestrain=1e-3)
    assert math.isclose(feasible_self_stress(s).margin, 0.0)


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_self_stressed_twist_of_regular_prisms(n):
    """Found by scanning the smallest singular value of A over the twist; the classical result is 90° + 180°/n."""
    from tensfem.builders.prism import self_stressed_twist

    tw = self_stressed_twist(n)
    assert tw == pytest.approx(90 + 180 / n, abs=1e-5)
    assert counts(free(prism(n=n, twist_deg=90 + 180 / n).structure))[0] == 1


def test_force_density_single_node_is_the_weighted_centroid():
    corners = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    q = np.array([1.0, 2.0, 3.0, 4.0])
    X = force_density_shape([[4, 0], [4, 1], [4, 2], [4, 3]], q, [0, 1, 2, 3], corners, 5)
    assert np.allclose(X[4], q @ corners / q.sum(), rtol=0, atol=1e-14)  # Σ q (x_i − x) = 0


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_force_density_shape_is_in_equilibrium(seed):
    """Random 3D cable net: with t = q l, the equilibrium matrix at the found shape balances the loads, A t = p."""
    rng = np.random.default_rng(seed)
    n_fixed, n_free = 4, 5
    n = n_fixed + n_free
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if j >= n_fixed]
    members = np.array(pairs)
    q = rng.uniform(0.5, 2.0, len(pairs))
    loads = np.zeros((n, 3))
    loads[n_fixed:] = rng.normal(size=(n_free, 3))
    xf = rng.normal(size=(n_fixed, 3)) * 3
    X = force_density_shape(members, q, np.arange(n_fixed), xf, n, loads)
    fixed = np.zeros((n, 3), dtype=bool)
    fixed[:n_fixed] = True
    s = tf.Structure(X, members, "cable", axial_stiffness=1.0, fixed=fixed)
    an = analyze_equilibrium(s)
    assert np.allclose(an.A @ (q * s.lengths()), loads[n_fixed:].ravel(), atol=1e-9)


def test_force_density_refuses_an_unheld_node():
    with pytest.raises(tf.ValidationError, match="singular"):
        force_density_shape([[0, 1]], [1.0], [0], [[0.0, 0.0]], 3)


def test_analyze_command_on_a_shipped_scene(tmp_path):
    from tensfem.cli import main
    from tensfem.formats.vtu import read_frame

    out = tmp_path / "a"
    assert main(["analyze", "prism", "--out", str(out)]) == 0
    s = json.loads((out / "analysis.json").read_text())
    assert (s["n_self_stress"], s["n_mechanisms"], s["rank"], s["n_free_dofs"]) == (1, 1, 11, 12)
    assert s["prestress_stable"] and s["lowest_stress_stiffness"] > 0 and s["feasible_prestress"]
    mc = s["maxwell_calladine"]
    assert mc["b - n_free + r"] == mc["s - m"] == 0
    m = read_frame(out / "analysis.vtu")
    assert {"mechanism_1", "stress_mode", "tangent_mode"} <= set(m.point_data)
    assert {"self_stress_1", "feasible_self_stress"} <= set(m.cell_data)
    assert (out / "mode.png").stat().st_size > 10_000 and "mode.png" in (out / "report.md").read_text()


def test_scene_prestress_key_starts_in_equilibrium_and_runs(tmp_path, capsys):
    from tensfem.cli import main

    from .scenes_helper import edited_scene

    scene = edited_scene(tmp_path, "prism", {"twist_deg = 150.0\n": "twist_deg = 150.0\n"
                                             "prestress = { self_stress = \"feasible\", cable_prestrain = 1e-3 }\n"})
    out = tmp_path / "a"
    assert main(["analyze", str(scene), "--out", str(out)]) == 0
    s = json.loads((out / "analysis.json").read_text())
    assert s["prestress_tested"] == "the structure's own prestress" and s["prestress_stable"]
    assert main(["run", str(scene), "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    bad = edited_scene(tmp_path, "prism", {"twist_deg = 150.0\n": "twist_deg = 140.0\n"
                                           "prestress = { cable_prestrain = 1e-3 }\n"})
    capsys.readouterr()
    assert main(["analyze", str(bad), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[structure] prestress" in err and "self-stress" in err
    both = edited_scene(tmp_path, "prism", {"twist_deg = 150.0\n": "twist_deg = 150.0\n"
                                            "prestress = { cable_prestrain = 1e-3, cable_force = 1.0 }\n"})
    assert main(["analyze", str(both), "--out", str(tmp_path / "c")]) == 2


def test_a_tiny_prestress_against_stiff_bars_is_still_judged_by_the_stress_stiffness():
    """The strip's prestress (cable prestrain 1e-5, bars ~1e4 × stiffer than cables) gives stress stiffnesses ~1e-9
    of the tangent's largest eigenvalue: the verdict must come from the stress stiffness on the mechanisms, not
    from comparing the tangent's smallest eigenvalue with its largest."""
    s = strip2d(2, 4).structure
    a = tf.Assembler(s)
    t = a.member_state(s.nodes).force
    K = a.tangent_stiffness(s.nodes, reduced=True)
    r = prestress_stability(s, K, t)
    assert r.lowest_stress_stiffness is not None and r.lowest_stress_stiffness > 0
    assert r.lowest_tangent < 1e-8 * np.abs(np.linalg.eigvalsh(K.toarray())).max()
    assert r.stable and not prestress_stability(s, K, -t).stable


def test_super_stability_of_prisms_and_of_what_is_not():
    """Connelly: the regular n-prisms at their self-stressed twist are super-stable; reversed (bars pulled, cables
    pushed) they are not; a taut string (its nodes on a line) is not either."""
    from tensfem.selfstress import super_stability

    for n in (3, 4, 5):
        s = tf.builders.prism(n=n, prestrain=1e-3).structure
        t = tf.Assembler(s).member_state(s.nodes).force
        sup = super_stability(s, t)
        assert sup.super_stable and sup.nullity == 4 and sup.positive_semidefinite and sup.conic_free
        flipped = super_stability(s, -t)
        assert not flipped.super_stable and not flipped.positive_semidefinite
    ts = tf.builders.two_string(prestrain=0.01).structure
    string = super_stability(ts, tf.Assembler(ts).member_state(ts.nodes).force)
    assert not string.super_stable and not string.affine_span and string.nullity == 1


def test_analyze_reports_super_stability(tmp_path):
    from tensfem.cli import main

    assert main(["analyze", "prism_modes", "--out", str(tmp_path / "a"), "--no-plots"]) == 0
    import json

    summary = json.loads((tmp_path / "a" / "analysis.json").read_text())
    assert summary["super_stable"] is True and summary["force_density_nullity"] == 4


def test_analyze_does_not_test_an_own_prestress_out_of_equilibrium():
    """Cross cables made slack (longer rest lengths) leave the prism's own forces unbalanced (issue 34: analyze
    tested them as a prestress without a word): the feasible self-stress is tested instead, and the summary
    says why."""
    from tensfem.runs.self_stress import _stability, own_residual

    s = tf.builders.prism(prestrain=1e-3).structure
    rest = s.rest_length.copy()
    rest[s.member_set("cross_cables")] *= 1.01
    slack = s.replace(rest_length=rest)
    residual, top = own_residual(slack)
    assert residual > 1e-3 * top
    _, source, st = _stability(slack, tf.selfstress.analyze_equilibrium(slack))
    assert source.startswith(f"its own forces are out of equilibrium by {residual:.3g} N, so its feasible")
    assert st is not None and st.stable
    _, source, _ = _stability(s, tf.selfstress.analyze_equilibrium(s))
    assert source == "the structure's own prestress" and own_residual(s)[0] < 1e-8 * own_residual(s)[1]


def test_few_members_on_many_free_dofs_are_refused_before_the_svd():
    """30,000 nodes and 4 members ran out of memory in the full SVD (an n_free × n_free factor, issue 34)."""
    n = 30_000
    nodes = np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)])
    s = tf.Structure(nodes, [[0, 1], [1, 2], [2, 3], [3, 4]], "bar", axial_stiffness=1.0)
    with pytest.raises(tf.ValidationError, match=r"analyze_equilibrium: the full SVD of the 90000 × 4 .* needs a "
                                                 r"90000 × 90000 factor"):
        tf.selfstress.analyze_equilibrium(s)


def _dense_margin(s: tf.Structure) -> float:
    """The feasible self-stress's margin by the programme in the self-stress states' coordinates α (dense):
    maximise μ with sign_j (S α)_j ≥ μ and abs(S α)_j ≤ 1, an independent statement of what the sparse one solves."""
    from scipy.optimize import linprog

    S = analyze_equilibrium(s).self_stress
    b = s.n_members
    sign = np.where(s.is_cable, 1.0, -1.0)
    A_ub = np.vstack([np.column_stack([-sign[:, None] * S, np.ones(b)]), np.column_stack([S, np.zeros(b)]),
                      np.column_stack([-S, np.zeros(b)])])
    c = np.r_[np.zeros(S.shape[1]), -1.0]
    res = linprog(c, A_ub=A_ub, b_ub=np.r_[np.zeros(b), np.ones(2 * b)],
                  bounds=[(None, None)] * S.shape[1] + [(None, 1.0)], method="highs")
    return float(-res.fun)


def test_the_sparse_feasible_self_stress_matches_the_dense_programme():
    """The programme posed on the sparse equilibrium matrix gives the dense programme's margin, and a member force
    set in exact equilibrium with cables in tension and bars in compression (a free prism, a strip, a beam whose
    interface cables cannot be stressed, a clustered prism)."""
    from .test_clusters import _clustered_prism

    for s in (free(prism().structure), free(strip2d(3, 4).structure), free(beam3d(2, 1, 1).structure),
              _clustered_prism()):
        fs = feasible_self_stress(s)
        assert fs.margin == pytest.approx(_dense_margin(s), abs=1e-8)
        t = fs.t
        A, _ = equilibrium_matrix(s)
        assert np.abs(A @ t).max() < 1e-12
        assert np.abs(t).max() == pytest.approx(1.0)
        if fs.feasible:
            assert np.all(t[s.is_cable] > 0) and np.all(t[s.is_bar] < 0)
