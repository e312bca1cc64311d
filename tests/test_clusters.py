"""Clustered cables (docs/physics.md §15): one tension along a cable through frictionless pulley nodes, in the
tangent, the statics, the dynamics, the modes and the tensegrity analysis, each against a closed form or an
independent computation made here."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq, minimize

import tensfem as tf
from tensfem.assembly import Assembler
from tensfem.builders.prism import prism
from tensfem.dynamics import Recorder, TrussModel, simulate, simulate_reference
from tensfem.errors import ValidationError
from tensfem.modal import modes
from tensfem.scene.schema import SceneError
from tensfem.selfstress import analyze_equilibrium, clustering_matrix
from tensfem.statics import LoadControl, StaticProblem, trace_path


def _clustered_prism(supports: str = "base") -> tf.Structure:
    s = prism(3, twist_deg=150.0, prestrain=1e-3, supports=supports).structure
    return s.with_cluster([3, 4, 5, 3], name="ring")


def test_tangent_passes_the_taylor_test_and_is_symmetric() -> None:
    # a ring loop and an open cluster through a bottom node, at a random configuration off the self-stress
    s = _clustered_prism().with_cluster([3, 1, 2], axial_stiffness=300.0, prestrain=0.02)
    asm = Assembler(s)
    rng = np.random.default_rng(3)
    x = s.nodes + 2e-4 * rng.standard_normal(s.nodes.shape)
    f = asm.internal_force(x).ravel()
    K = asm.tangent_stiffness(x).toarray()
    assert np.allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())
    assert np.allclose(asm.tangent_stiffness_dense(x), K, rtol=0, atol=1e-12 * np.abs(K).max())
    v = rng.standard_normal(x.size)
    assert np.allclose(asm.tangent_matvec(x, v.reshape(x.shape)).ravel(), K @ v, rtol=1e-12, atol=1e-9)
    errs = [np.linalg.norm(asm.internal_force(x + h * v.reshape(x.shape)).ravel() - f - h * K @ v)
            for h in (1e-6, 1e-7)]
    assert errs[1] < errs[0] / 50  # second order: the tangent is the derivative, rank-one part included
    # without the rank-one material term the remainder is first order
    blocks = asm.tangent_blocks(asm.member_state(x))
    K_members = asm._full_pattern.build(blocks).toarray()
    errs_b = [np.linalg.norm(asm.internal_force(x + h * v.reshape(x.shape)).ravel() - f - h * K_members @ v)
              for h in (1e-6, 1e-7)]
    assert errs_b[1] > errs_b[0] / 20


def test_every_segment_carries_the_cluster_tension_from_its_total_length() -> None:
    s = _clustered_prism()
    x = s.nodes + 1e-4 * np.random.default_rng(0).standard_normal(s.nodes.shape)
    st = Assembler(s).member_state(x)
    ring = s.member_set("ring")
    L = np.linalg.norm(x[s.members[ring, 1]] - x[s.members[ring, 0]], axis=1).sum()
    rest, EA = s.rest_length[ring].sum(), s.axial_stiffness[ring[0]]
    assert np.allclose(st.force[ring], EA * (L - rest) / rest, rtol=1e-12)
    energy = Assembler(s).member_energy(x, st)[ring].sum()
    assert energy == pytest.approx(0.5 * EA / rest * (L - rest) ** 2, rel=1e-12)


def _rail_ring(a: float, h: float, EA: float, prestrain: float) -> tf.Structure:
    """A cable from (0, 0) over a ring at (a, −h) to (2a, 0): the ring slides along x (held in y)."""
    s = tf.Structure([[0, 0], [a, -h], [2 * a, 0]], [[0, 1], [1, 2]], "cable", axial_stiffness=EA, node_mass=1.0,
                     fixed=[[1, 1], [0, 1], [1, 1]])
    return s.with_cluster([0, 1, 2], prestrain=prestrain)


def test_a_frictionless_pulley_slides_to_its_closed_form_place() -> None:
    a, h, EA, eps, P = 1.0, 0.3, 1000.0, 0.01, 20.0
    s = _rail_ring(a, h, EA, eps)
    path = trace_path(StaticProblem(s, loads={1: [P, 0.0]}), LoadControl(0.25), lam_max=1.0)
    assert path.success
    x, t, R = path.x[-1], path.member_force[-1], path.reactions[-1]
    rest = 2 * np.hypot(a, h) / (1 + eps)

    def horizontal(xr: float) -> float:  # the ring's horizontal balance, T from the total length
        l1, l2 = np.hypot(xr, h), np.hypot(2 * a - xr, h)
        return EA * (l1 + l2 - rest) / rest * ((2 * a - xr) / l2 - xr / l1) + P

    xr = brentq(horizontal, a, 2 * a - 1e-9)
    assert x[1, 0] == pytest.approx(xr, rel=1e-9)
    assert t[0] == pytest.approx(t[1], rel=1e-12)  # one tension on both sides
    # the cable's pull on the ring, t (u1 + u2), bisects the angle between the segments; with the rail's
    # reaction it balances the load: the resultant of load and reaction lies along the bisector
    u1, u2 = (s.nodes[0] - x[1]), (s.nodes[2] - x[1])
    bisector = u1 / np.linalg.norm(u1) + u2 / np.linalg.norm(u2)
    applied = np.array([P, 0.0]) + R[1]  # R: the internal force on the held DOF, the rail's push negated
    assert abs(applied[0] * bisector[1] - applied[1] * bisector[0]) < 1e-9 * P
    assert np.linalg.norm(applied) == pytest.approx(t[0] * np.linalg.norm(bisector), rel=1e-9)
    # an unclustered cable does not let the ring slide as far
    plain = tf.Structure(s.nodes, s.members, "cable", axial_stiffness=EA, node_mass=1.0, fixed=s.fixed,
                         rest_length=s.rest_length)
    p2 = trace_path(StaticProblem(plain, loads={1: [P, 0.0]}), LoadControl(0.25), lam_max=1.0)
    assert p2.x[-1][1, 0] < x[1, 0] - 0.1


def test_a_shoelace_through_rings_on_rails_against_the_potential_minimum() -> None:
    # a cable laced through four rings on alternate rails (y = ±h, held in y), pushed along x by given loads:
    # the equilibrium minimises ½ k (L − l̄)² − Σ P x, minimised here by scipy on the ring abscissae alone
    h, EA, n = 0.2, 500.0, 4
    xs = np.linspace(0.0, 1.0, n + 2)
    ys = np.array([h * (-1) ** (i + 1) for i in range(n + 2)])  # every segment of one slope: at rest unloaded
    nodes = np.column_stack([xs, ys])
    fixed = np.ones((n + 2, 2), dtype=bool)
    fixed[1:-1, 0] = False
    C = np.column_stack([np.arange(n + 1), np.arange(1, n + 2)])
    s = tf.Structure(nodes, C, "cable", axial_stiffness=EA, node_mass=1.0, fixed=fixed)
    s = s.with_cluster(np.arange(n + 2), prestrain=0.02)
    P = np.array([3.0, -1.0, 2.0, 0.5])
    loads = np.zeros((n + 2, 2))
    loads[1:-1, 0] = P
    path = trace_path(StaticProblem(s, load=loads), LoadControl(0.25), lam_max=1.0)
    assert path.success
    rest = s.rest_length.sum()

    def potential(xr: np.ndarray) -> float:
        X = np.concatenate([[xs[0]], xr, [xs[-1]]])
        L = np.hypot(np.diff(X), np.diff(ys)).sum()
        return 0.5 * EA / rest * (L - rest) ** 2 - float(P @ xr)

    best = minimize(potential, xs[1:-1], method="BFGS", options={"gtol": 1e-12})
    assert np.allclose(path.x[-1][1:-1, 0], best.x, atol=1e-7)
    assert np.ptp(path.member_force[-1]) < 1e-10 * path.member_force[-1].max()


def _rank_counts(A: np.ndarray, n_rigid: int) -> tuple[int, int]:
    r = np.linalg.matrix_rank(A)
    return A.shape[1] - r, A.shape[0] - r - n_rigid


def test_clustered_prism_counts_against_the_clustered_equilibrium_matrix() -> None:
    s = _clustered_prism("none")
    X, C = s.nodes, s.members
    A = np.zeros((18, s.n_members))  # columns: ∂l/∂x of each member, built here
    for k, (i, j) in enumerate(C):
        e = (X[j] - X[i]) / np.linalg.norm(X[j] - X[i])
        A[3 * i:3 * i + 3, k] -= e
        A[3 * j:3 * j + 3, k] += e
    ring = s.member_set("ring")
    others = [k for k in range(s.n_members) if k not in ring]
    S = np.zeros((s.n_members, len(others) + 1))
    S[others, np.arange(len(others))] = 1.0
    S[ring, -1] = 1.0
    expected = _rank_counts(A @ S, 6)
    an = analyze_equilibrium(s)
    assert (an.n_self_stress, an.n_mechanisms) == expected == (1, 3)
    assert np.array_equal(clustering_matrix(s), S)
    plain = analyze_equilibrium(prism(3, twist_deg=150.0, prestrain=1e-3, supports="none").structure)
    assert (plain.n_self_stress, plain.n_mechanisms) == _rank_counts(A, 6) == (1, 1)
    lhs, rhs = an.maxwell_calladine()
    assert lhs == rhs == 10 - 18 + 6
    t = an.self_stress[:, 0]  # per member, equal along the ring
    assert np.ptp(t[ring]) < 1e-12 and np.allclose(A @ t, 0, atol=1e-12)


def test_a_ring_on_a_straight_cluster_slides_freely_and_swings_at_the_string_frequency() -> None:
    a, EA, m, eps = 0.5, 100.0, 0.2, 0.01
    s = tf.Structure([[0, 0], [a, 0], [2 * a, 0]], [[0, 1], [1, 2]], "cable", axial_stiffness=EA, node_mass=m,
                     fixed=[[1, 1], [0, 0], [1, 1]], prestrain=eps)
    T = EA * eps
    w2 = np.sort(modes(s.with_cluster([0, 1, 2]), n_modes=None).omega ** 2)
    assert w2[0] == pytest.approx(0.0, abs=1e-9) and w2[1] == pytest.approx(2 * T / (m * a), rel=1e-10)
    w2_plain = np.sort(modes(s, n_modes=None).omega ** 2)
    assert w2_plain == pytest.approx([2 * T / (m * a), 2 * EA * (1 + eps) / (a * m)], rel=1e-10)


def test_dynamics_of_a_clustered_prism_conserve_energy_and_match_dop853() -> None:
    s = _clustered_prism("none")
    model = TrussModel(s)
    v0 = np.zeros((6, 3))
    v0[3:, 2], v0[:3, 2], v0[3, 0] = -0.5, 0.5, 0.3
    T = 1e-3
    tr = simulate(model, s.nodes, v0, T, dt=1e-7, record=Recorder(every=10**6, fields=("x",)))
    E = tr.energy[:, 2]
    assert np.abs(E - E[0]).max() < 1e-5 * abs(E[0])
    ref = simulate_reference(model, s.nodes, v0, T, method="DOP853", rtol=1e-11, t_eval=[T])
    assert tr.x is not None and ref.x is not None
    moved = np.abs(tr.x[-1] - s.nodes).max()
    assert np.abs(ref.x[-1] - tr.x[-1]).max() < 1e-6 * moved
    ring = s.member_set("ring")
    st = model.member_state(tr.x[-1])
    assert np.ptp(st.force[ring]) <= 1e-12 * max(st.force[ring].max(), 1e-300)


def test_the_fused_kernel_runs_clusters_with_the_numpy_bits() -> None:
    pytest.importorskip("numba")
    s = _clustered_prism("none").with_cluster([3, 1, 2], name="open")  # a loop and an open cluster
    model = TrussModel(s)
    clustered = np.concatenate([s.member_set("ring"), s.member_set("open")])
    for sign in (1.0, -1.0):  # both ways, the clusters go slack and taut again
        v0 = np.zeros((6, 3))
        v0[3:, 2], v0[:3, 2], v0[3, 0] = -0.5 * sign, 0.5 * sign, 0.3
        runs = [simulate(model, s.nodes, v0, 1e-3, dt=1e-7, backend=b, record=Recorder(every=100, fields=("x", "v")))
                for b in ("numpy", "numba")]
        assert runs[1].backend == "numba"
        for f in ("x", "v", "energy"):
            assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f)), f
        assert any(model.member_state(x).slack[clustered].any() for x in runs[0].x)  # type: ignore[union-attr]
    with pytest.raises(ValidationError, match="clustered cables"):
        simulate(model, s.nodes, v0, 1e-5, backend="numba-parallel")
    yielding = s.with_law(tf.laws.YieldingCable(yield_strain=0.05), s.member_set("ring"))
    with pytest.raises(ValidationError, match="clustered cables of the linear and cable laws"):
        simulate(TrussModel(yielding), s.nodes, v0, 1e-5, backend="numba")
    assert simulate(TrussModel(yielding), s.nodes, v0, 1e-5, backend="auto").backend == "numpy"


def test_stiffness_damping_on_a_cluster_is_refused() -> None:
    from tensfem.dynamics import Damping

    with pytest.raises(ValidationError, match="clustered"):
        TrussModel(_clustered_prism("none"), damping=Damping(stiffness=1e-6))
    TrussModel(_clustered_prism("none"), damping=Damping(mass=1.0))  # mass damping is fine


def test_actuating_a_cluster_has_the_tangent_of_its_load_factor() -> None:
    s = _clustered_prism()
    act = np.zeros(s.n_members)
    act[s.member_set("ring")] = -0.08
    prob = StaticProblem(s, actuation=act)
    u = 1e-5 * np.random.default_rng(1).standard_normal(prob.assembler.free_dofs.size)
    lam, h = 0.4, 1e-6
    _, _, st = prob.residual(u, lam)
    _, q = prob.tangent(u, lam, st)
    dR = (prob.residual(u, lam + h)[0] - prob.residual(u, lam - h)[0]) / (2 * h)
    assert np.allclose(-q, dR, rtol=1e-6, atol=1e-6 * np.abs(dR).max())
    path = trace_path(prob, LoadControl(0.1), lam_max=1.0)
    assert path.success
    ring = s.member_set("ring")
    assert np.all(np.ptp(path.member_force[:, ring], axis=1) < 1e-10 * path.member_force[:, ring].max())


def test_a_dynamically_actuated_cluster_closes_its_energy_audit() -> None:
    from tensfem.dynamics.drives import Actuator, Sine

    # an open cluster of unequal segments (a cross cable and a bottom cable), one segment's rest length driven
    s = _clustered_prism("none").with_cluster([3, 1, 2], name="open")
    model = TrussModel(s, actuators=[Actuator(s.member_set("open")[:1], Sine(amplitude=0.02, frequency=2000.0,
                                                                          offset=1.0))])
    tr = simulate(model, s.nodes, np.zeros((6, 3)), 1e-3, dt=1e-7)
    total, drives = tr.energy[:, 2], tr.energy[:, 8]  # total: the energy less the drives' work ∫ ∂E/∂t dt
    assert np.abs(drives).max() > 1e-5 * total[0]  # the actuator did work
    assert np.abs(total - total[0]).max() < 1e-4 * np.abs(drives).max()


def test_the_fused_kernel_actuates_clusters_with_the_numpy_bits() -> None:
    pytest.importorskip("numba")
    from tensfem.dynamics import Damping
    from tensfem.dynamics.drives import Actuator, Sine, Table

    # the ring drawn in as a whole, one segment of an open cluster driven alone, and a plain cable actuated too
    s = _clustered_prism("base").with_cluster([3, 1, 2], name="open")
    plain = np.setdiff1d(s.member_set("cables"), np.concatenate(s.clusters))[:1]
    model = TrussModel(s, gravity=[0.0, 0.0, -9.81], damping=Damping(mass=100.0),
                       actuators=[Actuator(s.member_set("ring"), Table([0.0, 5e-4], [1.0, 0.96])),
                                  Actuator(s.member_set("open")[:1], Sine(0.02, 2000.0, offset=1.0)),
                                  Actuator(plain, Sine(0.01, 3000.0, offset=1.0))])
    runs = [simulate(model, s.nodes, None, 5e-4, backend=b, check_every=7, record=Recorder(20, ("x", "v")))
            for b in ("numpy", "numba")]
    assert runs[1].backend == "numba" and np.abs(runs[0].energy[-1, 8]) > 0  # the actuators did work
    for field in ("x", "v", "energy"):
        assert np.array_equal(getattr(runs[0], field), getattr(runs[1], field)), field


@pytest.mark.parametrize(("path", "problem"), [
    ([0, 3, 4], "joined by a bar"), ([0, 0, 1], "follows itself"), ([0, 1], "at least three"),
])
def test_with_cluster_refuses_bad_paths(path: list[int], problem: str) -> None:
    s = prism(3, twist_deg=150.0, prestrain=1e-3).structure
    with pytest.raises(ValidationError, match=problem):
        s.with_cluster(path)


def test_structure_refuses_bad_clusters() -> None:
    s = prism(3, twist_deg=150.0, prestrain=1e-3).structure
    for clusters, problem in (([[6, 10]], "share no node"), ([[0, 3]], "bar"), ([[9, 10], [10, 11]], "two clusters"),
                              ([[9]], "at least two")):
        with pytest.raises(ValidationError, match=problem):
            s.replace(clusters=clusters)
    ea = s.axial_stiffness.copy()
    ea[9] *= 2
    with pytest.raises(ValidationError, match="one EA"):
        s.replace(axial_stiffness=ea, clusters=[[9, 10]])


def test_a_structure_file_keeps_its_clusters(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tensfem.formats.structure_file import read_structure, write_structure

    s = _clustered_prism().with_cluster([2, 0, 1], axial_stiffness=300.0)  # reuses 8 then 6: not index order
    back = read_structure(write_structure(s, tmp_path / "s.vtu"))
    assert len(back.clusters) == 2
    for a, b in zip(s.clusters, back.clusters, strict=True):
        assert np.array_equal(a, b)


def test_the_clustered_prism_scene_draws_its_ring_in_with_one_tension(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import meshio

    res = tf.run_scene("tensfem/scenes/prism_clustered.toml", out=tmp_path / "c", plots_enabled=False)
    path = res.path
    assert res.summary["success"] and path.load_factor[-1] == pytest.approx(1.0)
    s = _clustered_prism()
    ring = s.member_set("ring")
    assert np.all(np.ptp(path.member_force[:, ring], axis=1) <= 1e-10 * path.member_force[:, ring].max())
    # an independent check: the ring's rest length shortened by 8 % by hand, its total length then gives the force
    L = np.linalg.norm(path.x[-1][s.members[ring, 1]] - path.x[-1][s.members[ring, 0]], axis=1).sum()
    rest = 0.92 * s.rest_length[ring].sum()
    assert path.member_force[-1, ring[0]] == pytest.approx(s.axial_stiffness[ring[0]] * (L - rest) / rest, rel=1e-9)
    last = sorted((tmp_path / "c").glob("path_*.vtu"))[-1]
    assert np.array_equal(meshio.read(last).cell_data["cluster"][0], s.cluster_map.index)  # type: ignore[union-attr]


def test_cluster_tables_are_checked(tmp_path) -> None:  # type: ignore[no-untyped-def]
    base = (tmp_path / "prism_clustered.toml")
    text = open("tensfem/scenes/prism_clustered.toml").read()
    for change, problem in ((('name = "ring"', 'name = "ring"\nprestrain = 0.01\nrest_length = 0.02'), "not both"),
                            (("nodes = [3, 4, 5, 3]", "nodes = [3, 0, 5]"), "joined by a bar"),
                            (("nodes = [3, 4, 5, 3]", "nodes = [3, 4]"), "at least three")):
        base.write_text(text.replace(*change))
        with pytest.raises(SceneError, match=problem):
            tf.run_scene(str(base), out=tmp_path / "x", plots_enabled=False)
