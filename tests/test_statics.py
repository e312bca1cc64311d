import numpy as np
import pytest

import tensfem as tf
from tensfem.analysis import fit_windows
from tensfem.statics import ArcLength, DisplacementControl, LoadControl, LoadFactorReaches, StaticProblem, trace_path
from tensfem.studies.cases import pushed_strip, trace_prism, trace_two_string, two_string_exact

PAPER_FITS = [(0.00, 0.05, 2199, 2.70), (0.05, 0.10, 848, 2.37), (0.10, 0.20, 269, 1.85),
              (0.20, 0.30, 113, 1.31), (0.30, 0.40, 63, 0.83)]  # paper Sect. 2.1


@pytest.fixture(scope="module")
def prism_curve():
    return trace_prism(tf.builders.prism(), eps_max=0.95, step=0.0025)


# ---------------------------------------------------------------------------- two-string (exact law, eq. 6)
@pytest.mark.parametrize("prestrain", [0.0, 0.01, 0.2])
def test_two_string_transverse_exact_from_y0(prestrain):
    c = trace_two_string(tf.builders.two_string(prestrain=prestrain), "transverse")
    assert c.path.status == 0, c.path.message
    assert c.displacement[0] == 0.0 and c.displacement[-1] == pytest.approx(0.5 * c.system.l0)
    assert c.max_relative_error < 1e-9


def test_two_string_zero_prestress_is_cubic_at_start():
    ts = tf.builders.two_string()
    c = trace_two_string(ts, "transverse", u_max=0.02 * ts.l0, step=0.002 * ts.l0)
    y, f = c.displacement[1:], c.force[1:]
    slope = np.polyfit(np.log(y), np.log(f), 1)[0]
    assert slope == pytest.approx(3.0, abs=0.01)  # no linear term when l̄ = l0
    assert f == pytest.approx(ts.k * ts.lbar / ts.l0**3 * y**3, rel=1e-3)  # leading Taylor term, eq. 7


@pytest.mark.parametrize("prestrain", [0.0, 0.01])
def test_two_string_horizontal_bilinear_with_slack_kink(prestrain):
    ts = tf.builders.two_string(prestrain=prestrain)
    c = trace_two_string(ts, "horizontal", u_max=0.1 * ts.l0, step=0.001 * ts.l0)
    assert c.path.status == 0, c.path.message
    assert np.allclose(c.force, c.exact, rtol=1e-10, atol=1e-12 * ts.k * ts.l0)
    slack = [e for e in c.path.events if e.kind == "slack"]
    assert len(slack) == 1 and slack[0].members == (1,) and slack[0].located
    assert slack[0].x is not None and slack[0].x.shape == ts.structure.nodes.shape
    kink = ts.l0 - ts.lbar  # the right string goes slack once the shift exceeds l0 − l̄
    assert c.displacement[slack[0].step - 1] <= kink + 1e-15 < c.displacement[slack[0].step] + 1e-15
    assert slack[0].load_factor == pytest.approx(kink, abs=1e-10 * ts.l0)  # the kink itself, not the step's end


@pytest.mark.parametrize("controller", [ArcLength(step=1e-4), ArcLength(step=1e-4, variant="riks"),
                                        ArcLength(step=1e-4, psi=1e-3)], ids=["cylindrical", "riks", "spherical"])
def test_arc_length_under_load_from_singular_start(controller):
    ts = tf.builders.two_string()
    f = np.zeros((3, 2))
    f[1, 1] = 1.0
    path = trace_path(StaticProblem(ts.structure, load=f), controller,
                      stop=lambda x, lam: x[1, 1] > 0.5 * ts.l0, max_steps=500)
    assert path.status == 0, path.message
    y = np.array([x[1, 1] for x in path.x])
    assert np.all(np.diff(y) > 0)
    exact = two_string_exact(y, ts, "transverse")
    assert np.allclose(path.load_factor, exact, rtol=1e-9, atol=0)


def test_load_control_refuses_singular_start():
    ts = tf.builders.two_string()
    f = np.zeros((3, 2))
    f[1, 1] = 1.0
    path = trace_path(StaticProblem(ts.structure, load=f), LoadControl(step=0.1), lam_max=1.0)
    assert path.status == -1
    assert "K_ff is singular" in path.message and "ArcLength" in path.message


# ---------------------------------------------------------------------------- von Mises truss (snap-through)
def von_mises_load():
    vm = tf.builders.von_mises()
    f = np.zeros((3, 2))
    f[2, 1] = -1.0
    return vm, StaticProblem(vm.structure, load=f)


@pytest.mark.parametrize("variant", ["crisfield", "riks"])
def test_von_mises_snap_through_by_arc_length(variant):
    vm, pb = von_mises_load()
    path = trace_path(pb, ArcLength(step=0.005, max_step=0.02, variant=variant),
                      stop=lambda x, lam: vm.h - x[2, 1] > 2.2 * vm.h, max_steps=400)
    assert path.status == 0, path.message
    w = vm.h - np.array([x[2, 1] for x in path.x])
    p_exact = vm.load_exact(w)
    p_max = float(vm.load_exact(vm.limit_points()[0]))
    assert np.max(np.abs(path.load_factor - p_exact)) < 1e-9 * p_max
    assert np.all(np.diff(w) > 0)  # the path never turns back
    limits = [e for e in path.events if e.kind == "limit_point"]
    assert [np.sign(e.load_factor) for e in limits] == [1, -1]
    for e, sign in zip(limits, (1, -1), strict=True):
        assert e.load_factor == pytest.approx(sign * p_max, rel=1e-8)
    assert not [e for e in path.events if e.kind == "bifurcation"]


def test_von_mises_load_control_stops_at_limit_point():
    vm, pb = von_mises_load()
    path = trace_path(pb, LoadControl(step=5.0), lam_max=40.0)
    p_max = float(vm.load_exact(vm.limit_points()[0]))
    assert path.status == -1 and "try ArcLength" in path.message
    assert path.load_factor[-1] == pytest.approx(p_max, rel=1e-3) and path.load_factor[-1] < p_max


def test_displacement_control_of_free_dof_passes_snap_through():
    vm, pb = von_mises_load()
    path = trace_path(pb, DisplacementControl(step=-0.01, node=2, axis="y"), stop=lambda x, lam: x[2, 1] < -0.2,
                      max_steps=200)
    assert path.status == 0, path.message
    w = vm.h - np.array([x[2, 1] for x in path.x])
    assert np.allclose(path.load_factor, vm.load_exact(w), rtol=0, atol=1e-9 * 30)
    assert [e.kind for e in path.events if e.kind == "limit_point"] == ["limit_point"] * 2


# ---------------------------------------------------------------------------- snap-back
def test_snap_back_arc_length_traces_it_and_displacement_control_fails():
    ks = 300.0
    vm = tf.builders.von_mises(spring_k=ks)
    f = np.zeros((4, 2))
    f[3, 1] = -1.0
    path = trace_path(StaticProblem(vm.structure, load=f), ArcLength(step=0.01),
                      stop=lambda x, lam: vm.h - x[2, 1] > 2.2 * vm.h, max_steps=400)
    assert path.status == 0, path.message
    X = np.array(path.x)
    w, v = vm.h - X[:, 2, 1], (vm.h + 0.5) - X[:, 3, 1]
    lam = path.load_factor
    assert np.max(np.abs(lam - vm.load_exact(w))) < 1e-9 * 30
    assert np.allclose(v, w + lam / ks, atol=1e-12)
    assert np.any(np.diff(v) < 0), "the load point must move back: a snap-back"
    d = np.zeros((4, 2))
    d[3, 1] = -1.0
    disp = trace_path(StaticProblem(vm.structure, prescribed=d), LoadControl(step=0.01), lam_max=0.6)
    assert disp.status == -1 and "step size fell below its minimum" in disp.message
    assert disp.load_factor[-1] < v.max()


# ---------------------------------------------------------------------------- bifurcation
def column(k_bar=1e6, k_s=1.0):
    """Vertical bar 0-1 pinned at 0, top node 1 held laterally by two horizontal springs to fixed nodes."""
    X = np.array([[0.0, 0.0], [0.0, 1.0], [-1.0, 1.0], [1.0, 1.0]])
    fixed = np.array([[True, True], [False, False], [True, True], [True, True]])
    s = tf.Structure(X, [[0, 1], [1, 2], [1, 3]], "bar", axial_stiffness=[k_bar, k_s, k_s], fixed=fixed)
    f = np.zeros((4, 2))
    f[1, 1] = -1.0
    return StaticProblem(s, load=f), 2 * k_s * 1.0 / (1 + 2 * k_s / k_bar)


def test_bifurcation_detected_and_located():
    pb, p_cr = column()
    path = trace_path(pb, ArcLength(step=1e-7), stop=lambda x, lam: lam > 1.5 * p_cr, max_steps=200)
    assert path.status == 0, path.message
    bif = [e for e in path.events if e.kind == "bifurcation"]
    assert len(bif) == 1 and not [e for e in path.events if e.kind == "limit_point"]
    assert bif[0].load_factor == pytest.approx(p_cr, rel=1e-6)
    assert path.negative_pivots[0] == 0 and path.negative_pivots[-1] == 1
    assert max(abs(x[1, 0]) for x in path.x) < 1e-12  # without switching, the path stays straight


def test_branch_switching_follows_the_buckled_branch():
    pb, p_cr = column()
    path = trace_path(pb, ArcLength(step=1e-7, max_step=0.05), branch_switch=True,
                      stop=lambda x, lam: abs(x[1, 0]) > 0.2, max_steps=400)
    assert path.status == 0, path.message
    kinds = [e.kind for e in path.events]
    assert "bifurcation" in kinds and "branch_switch" in kinds
    X = np.array(path.x)
    assert abs(X[-1, 1, 0]) > 0.2
    # on the buckled branch the load stays near P_cr (rigid bar + springs: P = 2 k_s L cos θ-ish, > 0)
    after = path.load_factor[np.abs(X[:, 1, 0]) > 0.05]
    assert np.all(after > 0) and np.all(after < 1.2 * p_cr)


# ---------------------------------------------------------------------------- the t-prism
def test_prism_reproduces_paper_fits(prism_curve):
    c = prism_curve
    assert c.path.status == 0, c.path.message
    assert c.eps[-1] == pytest.approx(0.95)
    edges = [0, 0.05, 0.10, 0.20, 0.30, 0.40]
    for fit, (lo, hi, c_paper, n_paper) in zip(fit_windows(c.eps, c.force, edges), PAPER_FITS, strict=True):
        assert fit.eps_lo == lo and fit.eps_hi == hi
        assert abs(fit.n - n_paper) <= 0.02, (lo, hi, fit.n)
        assert abs(fit.c / c_paper - 1) <= 0.03, (lo, hi, fit.c)


def test_prism_shape_of_curve(prism_curve):
    c = prism_curve
    i_max = int(np.argmax(c.force))
    assert 0.45 <= c.eps[i_max] <= 0.55  # stiffening, then softening past a maximum near ε ≈ 0.5
    assert c.twist_deg[0] == pytest.approx(150.0)
    assert c.twist_deg[i_max] == pytest.approx(180.0, abs=1.0)
    assert np.all(np.diff(c.twist_deg) >= -1e-9)
    maxima = [e for e in c.path.events if e.kind == "load_maximum"]
    slack = [e for e in c.path.events if e.kind == "slack"]
    assert len(maxima) == 1 and abs(maxima[0].load_factor - c.eps[i_max]) < 1e-12
    assert slack and slack[0].members == (3, 4, 5) and slack[0].located  # the cross cables
    assert abs(c.force[0]) < 1e-12 and c.force[1] > 0
    e = c.eps[1:9]  # F ∝ ε³ at the very start (zero prestress)
    assert np.polyfit(np.log(e), np.log(c.force[1:9]), 1)[0] == pytest.approx(3.0, abs=0.15)
    assert np.all(c.lowest_eigenvalue > 0)  # stable under displacement control all the way


def test_prism_extreme_stiffness_ratios():
    """Bars 10^4, 10^6 and 10^8 times stiffer (in k) than the cables: every path is traced, and F converges to
    the rigid-bar limit like 1/ratio."""
    base = tf.builders.prism()
    k = base.structure.stiffness
    current = k[base.bars].mean() / k[base.cross_cables].mean()
    forces = []
    for ratio in (1e4, 1e6, 1e8):
        c = trace_prism(tf.builders.prism(bar_E=120e9 * ratio / current), eps_max=0.9, step=0.01)
        assert c.path.status == 0, c.path.message
        assert max(c.path.iterations) <= 10
        forces.append(c.force[np.searchsorted(c.eps, 0.3)])
    d1, d2 = abs(forces[1] - forces[0]), abs(forces[2] - forces[1])
    assert d2 == pytest.approx(0.01 * d1, rel=0.05)  # 1/ratio convergence (2.3e-5 vs 2.7e-5 before the stretch
    # was computed from displacements; at 1e10 and more the 53-bit stretch of ~1e-13 l̄ limits any formulation)


@pytest.mark.parametrize("solver", ["superlu", "cholmod", "pardiso"])
def test_lightly_prestressed_lattice_push_converges_with_either_solver(solver):
    """Regression: Newton stalled at step 1 because the residual could not reach rtol × the 3e-4 N prestress forces
    (round-off of stiff bars from absolute positions); the tolerance now has a round-off floor."""
    if solver == "cholmod" and not tf.have_cholmod():
        pytest.skip("scikit-sparse not installed")
    if solver == "pardiso" and not tf.linalg.have_pardiso():
        pytest.skip("MKL (tensfem[pardiso]) not installed")
    problem, pushed = pushed_strip(5, 20)
    path = trace_path(problem, LoadControl(step=1e-3), lam_max=5e-3, stability=False, solver=solver)
    assert path.status == 0, path.message
    assert path.factorizations_by_method == {solver: path.n_factorizations}  # stable: "pardiso" never hands over
    assert path.load_factor[-1] == pytest.approx(5e-3)
    ref = trace_path(problem, LoadControl(step=1e-3), lam_max=5e-3, stability=False, solver="superlu")
    force = [-float(np.sum(r[pushed, 0])) for r in path.reactions]
    force_ref = [-float(np.sum(r[pushed, 0])) for r in ref.reactions]
    assert force[-1] > 0 and np.all(np.diff(force) > 0)  # the pushed lattice resists, more with more push
    assert np.allclose(force, force_ref, rtol=1e-5, atol=1e-9 * max(force_ref))
    free = problem.assembler.free_dofs
    s = problem.structure
    for x, lam in zip(path.x, path.load_factor, strict=True):  # every point is an equilibrium (independent re-check)
        U = np.asarray(x) - s.nodes
        floor = np.finfo(float).eps * np.max(s.axial_stiffness / s.rest_length) * (
            s.rest_length.max() + np.abs(U).max()) * np.sqrt(s.n_members)  # round-off of the member forces
        R, _, st = problem.residual(U.ravel()[free], lam)
        assert np.linalg.norm(R) <= max(1e-9 * np.linalg.norm(st.force), 1.5 * floor)  # U re-derived from x
    # the floor is 30× below the one of forces from absolute coordinates (ε k̃ |x| √n) that this test first had
    assert floor < np.finfo(float).eps * np.max(s.axial_stiffness / s.rest_length) * np.abs(
        s.nodes).max() * np.sqrt(s.n_members) / 10
    with pytest.raises(tf.ValidationError, match="solver: unknown solver 'lu'"):
        trace_path(problem, LoadControl(step=1e-3), lam_max=1e-3, solver="lu")


# ---------------------------------------------------------------------------- the star dome with coarse steps
@pytest.mark.parametrize(("step", "solver"), [(0.1, "auto"), (0.25, "auto"), (0.5, "auto"), (1.0, "auto"),
                                              (0.25, "pardiso")])
def test_star_dome_coarse_arc_length_finds_every_critical_point(step, solver):
    """Coarse arc-length steps (0.1–1 in) reach full inversion of the dome without turning back, and report every
    limit point and bifurcation of an independent reference (tensfem/verification/dome.py), each to 1e-6 and with
    its label and multiplicity. With "pardiso" the tangents beyond the first limit point are indefinite: the
    Cholesky hands them to an L D Lᵀ, whose inertia locates the same points."""
    from tensfem.statics import DisplacementReaches
    from tensfem.verification import dome as ref

    if solver == "pardiso" and not tf.linalg.have_pardiso():
        pytest.skip("MKL (tensfem[pardiso]) not installed")
    s = tf.Structure(ref.NODES, ref.MEMBERS, "bar", axial_stiffness=ref.EA,
                     fixed=np.r_[np.zeros((7, 3)), np.ones((6, 3))].astype(bool))
    f = np.zeros((13, 3))
    f[0, 2] = -1.0
    stop = DisplacementReaches(0, 2, -2.2 * ref.H_APEX - ref.H_APEX, terminal=True)
    path = trace_path(StaticProblem(s, load=f), ArcLength(step=step, max_step=1.0), events=[stop], max_steps=2000,
                      solver=solver)
    assert path.success and "terminal event" in path.message, path.message
    if solver == "pardiso":
        assert set(path.factorizations_by_method) == {"pardiso", "cholmod" if tf.have_cholmod() else "superlu"}
    X = path.x.reshape(path.n_points, -1)
    secants = np.diff(np.column_stack([X, path.load_factor * 1e-4]), axis=0)
    assert np.all(np.sum(secants[1:] * secants[:-1], axis=1) > 0)  # never turns back
    crit = [(e.load_factor, e.kind, abs(e.negative_eigenvalues[1] - e.negative_eigenvalues[0]))
            for e in path.events if e.kind in ("limit_point", "bifurcation")]
    expected = ref.critical_points()
    assert len(expected) == 14
    assert [c[1:] for c in crit] == [e[1:] for e in expected]
    for (lam, _, _), (lam_ref, _, _) in zip(crit, expected, strict=True):
        assert lam == pytest.approx(lam_ref, rel=1e-6)


def test_path_status_follows_solve_ivp():
    """0 reached the end, 1 a terminal event, −1 failed — short of its stop rule at max_steps is a failure;
    success is status ≥ 0."""
    vm, pb = von_mises_load()
    short = trace_path(pb, ArcLength(step=0.005), lam_max=1e9, max_steps=5)
    assert short.status == -1 and not short.success and "before the stop rule" in short.message
    only = trace_path(pb, ArcLength(step=0.005), max_steps=5)  # max_steps is its only stop rule
    assert only.status == 0 and only.success and only.n_points == 6
    target = 0.5 * (only.load_factor[2] + only.load_factor[3])  # inside step 3
    stop = LoadFactorReaches(target, terminal=True)
    hit = trace_path(pb, ArcLength(step=0.005), max_steps=50, events=[stop])
    assert hit.status == 1 and hit.success and "terminal event" in hit.message
    assert hit.events[-1].kind == "event" and hit.events[-1].located
    assert hit.load_factor[-1] == pytest.approx(target, rel=1e-8) and hit.n_points == 4


def test_a_load_factor_stop_lands_on_it_with_any_controller():
    """issue 34: arc-length with lam_max = 1 used to stop at λ = 56 after one step; it now locates λ = lam_max
    inside the step by bisection (status 0, the end reached), as load control steps onto it; lam_max ≤ 0 is
    refused instead of giving a 0-step path."""
    vm, pb = von_mises_load()
    for controller in (ArcLength(step=0.05), ArcLength(step=0.005), LoadControl(step=7.0)):
        path = trace_path(pb, controller, lam_max=10.0, max_steps=200)
        assert path.status == 0 and path.success, path.message
        assert path.load_factor[-1] == pytest.approx(10.0, rel=1e-9)
        assert path.load_factor.max() <= 10.0 * (1 + 1e-9)
    with pytest.raises(tf.ValidationError, match="lam_max: must be positive"):
        trace_path(pb, ArcLength(step=0.05), lam_max=-1.0)


def test_events_and_step_bounds_that_cannot_apply_are_refused_in_one_line():
    vm = tf.builders.von_mises()
    p = StaticProblem(vm.structure, loads={"apex": [0.0, -1.0]})
    with pytest.raises(tf.ValidationError, match=r"member 0 carries compression \(a bar\): it never goes slack"):
        trace_path(p, tf.LoadControl(step=1.0), events=[tf.statics.CableSlack(0)], lam_max=1.0)
    with pytest.raises(tf.ValidationError, match=r"node 2 is not held along y: it has no reaction there"):
        trace_path(p, tf.LoadControl(step=1.0), events=[tf.statics.ReactionReaches((2,), 1, 1.0)], lam_max=1.0)
    with pytest.raises(tf.ValidationError, match=r"LoadControl\.min_step: 2\.0 exceeds max_step = 1\.0"):
        trace_path(p, tf.LoadControl(step=1.0, min_step=2.0, max_step=1.0), lam_max=1.0)


def test_a_structure_free_to_move_as_a_rigid_body_is_refused_before_any_step():
    """A loaded tetrahedron without supports (issue 34: it drifted to 1e12 m and blamed a branch jump); held
    along three DOFs of one node it can still turn: refused too, naming how many motions are free."""
    nodes = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    members = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    s = tf.Structure(nodes, members, "bar", axial_stiffness=1e4)
    f = np.zeros((4, 3))
    f[3, 2] = -1.0
    with pytest.raises(tf.ValidationError, match=r"supports: .*\(6 rigid-body motions not held\)"):
        StaticProblem(s, load=f)
    pinned = s.replace(fixed=np.array([[1, 1, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0]], dtype=bool))
    with pytest.raises(tf.ValidationError, match=r"\(3 rigid-body motions not held\)"):
        StaticProblem(pinned, load=f)
    held = s.replace(fixed=np.array([[1, 1, 1], [0, 1, 1], [0, 0, 1], [0, 0, 0]], dtype=bool))
    path = trace_path(StaticProblem(held, load=f), LoadControl(step=0.5), lam_max=1.0)
    assert path.success and np.abs(path.x[-1] - s.nodes).max() < 1e-3


def test_a_vanishing_load_and_an_overflowing_psi_are_refused_by_name():
    """A load of 1e-300 N (issue 34: a ZeroDivisionError in the arc-length constraint) and ψ = 1e308 (an
    OverflowError in ψ²) are refused in one line each."""
    vm = tf.builders.von_mises()
    f = np.zeros((3, 2))
    f[2, 1] = -1e-300
    with pytest.raises(tf.ValidationError, match=r"StaticProblem\.load: its largest entry, 1e-300, is too small"):
        StaticProblem(vm.structure, load=f)
    f[2, 1] = -1.0
    with pytest.raises(tf.ValidationError, match=r"ArcLength\.psi: must lie in \[0, 1e\+150\]"):
        trace_path(StaticProblem(vm.structure, load=f), ArcLength(step=0.01, psi=1e308), lam_max=1.0)
