"""The fused evaluation of the statics (tensfem.statics.fused): the numpy path's bits, for every law, controller
and kind of loading it covers, and one-line refusals for what it does not cover."""

from __future__ import annotations

import numpy as np
import pytest

import tensfem as tf
from tensfem.errors import ValidationError
from tensfem.laws import LinearElastic, YieldingCable
from tensfem.statics import (
    ArcLength,
    DisplacementControl,
    LoadControl,
    StaticProblem,
    fused,
    trace_path,
    trace_schedule,
)
from tensfem.statics.path import _Tracer
from tensfem.verification import dome

pytest.importorskip("numba")


def same_path(a: tf.statics.EquilibriumPath, b: tf.statics.EquilibriumPath) -> None:
    """Every array of two paths equal, bit for bit, and the same events at the same load factors."""
    assert a.status == b.status and a.message == b.message
    for name in ("load_factor", "x", "reactions", "member_force", "iterations", "lowest_eigenvalue",
                 "negative_pivots"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.law_state is None) == (b.law_state is None)
    if a.law_state is not None:
        assert np.array_equal(a.law_state, b.law_state)
    assert [(e.kind, e.step, e.load_factor) for e in a.events] == [(e.kind, e.step, e.load_factor) for e in b.events]


def both(problem: StaticProblem, controller, **kw) -> tf.statics.EquilibriumPath:
    ref = trace_path(problem, controller, backend="numpy", **kw)
    out = trace_path(problem, controller, backend="numba", **kw)
    same_path(ref, out)
    return out


def star_dome() -> StaticProblem:
    s = tf.Structure(dome.NODES, dome.MEMBERS, "bar", axial_stiffness=dome.EA,
                     fixed=np.r_[np.zeros((7, 3)), np.ones((6, 3))].astype(bool))
    return StaticProblem(s, loads={0: [0.0, 0.0, -1.0]})


def test_the_star_dome_traced_through_its_critical_points_with_the_same_bits():
    path = both(star_dome(), ArcLength(step=0.5), max_steps=120)
    assert sum(e.kind in ("limit_point", "bifurcation") for e in path.events) >= 4  # located by bisection
    assert path.factorizations_by_method == {"dense": path.n_factorizations}


def test_a_compressed_prism_with_slack_cables_and_a_prescribed_motion_has_the_same_bits():
    p = tf.builders.prism()
    d = np.zeros((p.structure.n_nodes, 3))
    d[p.top, 2] = -p.height
    path = both(StaticProblem(p.structure, prescribed=d), LoadControl(step=0.02, max_step=0.02), lam_max=0.6)
    assert path.success and path.member_force[-1][p.structure.is_cable].min() >= 0.0


@pytest.mark.parametrize("controller", [ArcLength(step=5e-4, psi=1e-3), ArcLength(step=5e-4, variant="riks"),
                                        DisplacementControl(step=5e-4, node=1, axis=1)],
                         ids=["spherical", "riks", "displacement"])
def test_the_two_string_from_its_zero_stiffness_start_has_the_same_bits(controller):
    ts = tf.builders.two_string()
    both(StaticProblem(ts.structure, loads={1: [0.0, 1.0]}), controller, max_steps=40)


def test_a_yielding_cable_loaded_unloaded_and_reloaded_under_a_dead_load_has_the_same_bits():
    s = tf.Structure([[0.0], [0.0], [1.0]], [[0, 2], [1, 2]], ["bar", "cable"], axial_stiffness=[100.0, 300.0],
                     rest_length=[1, 1], fixed=[[True], [True], [False]])
    s = s.with_law(YieldingCable(yield_strain=0.01), [1])
    problem = tf.statics.settle(StaticProblem(s, loads={2: [10.0]}, dead_load={2: [0.5]}))
    ref = trace_schedule(problem, [0.0, 1.0, 0.5, 1.5], 0.07, backend="numpy")
    same_path(ref, trace_schedule(problem, [0.0, 1.0, 0.5, 1.5], 0.07, backend="numba"))
    assert "yield" in [e.kind for e in ref.events]


class Stiffening(LinearElastic):
    """A user's own law: t = k s + k₃ s³ (runs as numpy computes it, on either backend)."""

    type_name = "stiffening_test"

    def force(self, stretch, rest, k, state):
        return k * stretch + 1e6 * stretch ** 3, k + 3e6 * stretch ** 2, state


def test_a_users_own_law_runs_as_numpy_computes_it():
    s = tf.Structure([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [[0, 1], [1, 2]], "bar", axial_stiffness=1e3,
                     fixed=[[True, True], [False, True], [True, True]])
    s = s.with_law(Stiffening(), [0, 1])
    path = both(StaticProblem(s, loads={1: [50.0, 0.0]}), LoadControl(step=0.1), lam_max=1.0)
    u = path.x[-1, 1, 0] - 1.0
    assert 2 * (1e3 * u + 1e6 * u ** 3) == pytest.approx(50.0, rel=1e-10)  # both bars: k u + k₃ u³ each


def test_backend_numba_is_refused_where_the_kernels_do_not_reach():
    p = tf.builders.prism()
    with pytest.raises(ValidationError, match="backend"):
        trace_path(star_dome(), ArcLength(step=0.1), backend="fortran")
    ring = StaticProblem(p.structure.with_cluster([3, 4, 5, 3]), loads={3: [0.0, 0.0, -1.0]})
    with pytest.raises(ValidationError, match="does not cover clustered cables"):
        trace_path(ring, ArcLength(step=1e-4), backend="numba", max_steps=2)
    acted = StaticProblem(p.structure, actuation=np.where(p.structure.is_cable, -0.1, 0.0))
    with pytest.raises(ValidationError, match="does not cover actuation"):
        trace_path(acted, LoadControl(step=0.1), lam_max=0.2, backend="numba")
    with pytest.raises(ValidationError, match="does not cover a tangent factorized sparse"):
        trace_path(star_dome(), ArcLength(step=0.1), backend="numba", solver="superlu", max_steps=2)
    # "auto" takes the numpy path where the kernels do not reach
    assert trace_path(star_dome(), ArcLength(step=0.1), solver="superlu", max_steps=2).success


def test_auto_switches_to_the_fused_evaluation_after_its_count_without_a_change_of_bits(monkeypatch):
    made: list[int] = []
    original = fused.FusedEvaluator.__init__

    def counting(self, problem):
        made.append(1)
        original(self, problem)

    monkeypatch.setattr(fused.FusedEvaluator, "__init__", counting)
    monkeypatch.setattr(fused, "_numpy_evaluations", 0)
    monkeypatch.setattr(fused, "FUSED_AFTER", 25)  # the switch inside the path, after a few steps
    monkeypatch.setattr(fused, "numba_imported", lambda: False)  # as in a process that has not imported numba
    ref = trace_path(star_dome(), ArcLength(step=0.5), max_steps=60, backend="numpy")
    assert not made
    auto = trace_path(star_dome(), ArcLength(step=0.5), max_steps=60)
    assert made and fused._numpy_evaluations == 25
    same_path(ref, auto)


def test_the_tracer_takes_the_fused_evaluation_only_where_asked():
    problem = star_dome()
    kw = dict(rtol=1e-11, jump_factor=1.0, lam_max=None, solver="auto", stability=False, locate_events=False,
              branch_switch=False, events=())
    assert not _Tracer(problem, ArcLength(step=0.1), backend="numpy", **kw).fusable
    assert _Tracer(problem, ArcLength(step=0.1), backend="auto", **kw).fusable


def corrected(monkeypatch) -> list[str]:
    """Record what each call of the compiled corrector returned: "step", "failed" or "fallback"."""
    seen: list[str] = []
    original = fused.FusedCorrector.correct

    def recording(self, start, pred, ds):
        out = original(self, start, pred, ds)
        seen.append("failed" if out is None else "fallback" if isinstance(out, int) else "step")
        return out

    monkeypatch.setattr(fused.FusedCorrector, "correct", recording)
    return seen


def same_counts(a: tf.statics.EquilibriumPath, b: tf.statics.EquilibriumPath) -> None:
    assert (a.n_factorizations, a.n_rejected, a.factorizations_by_method) == (b.n_factorizations, b.n_rejected,
                                                                             b.factorizations_by_method)


def test_the_compiled_corrector_takes_crisfields_steps_with_the_same_bits_and_counts(monkeypatch):
    seen = corrected(monkeypatch)
    dome_problem = star_dome()
    dead = StaticProblem(dome_problem.structure, loads={0: [0.0, 0.0, -1.0]}, dead_load={0: [0.0, 0.0, -20.0]})
    for problem in (dome_problem, dead):
        ref = trace_path(problem, ArcLength(step=0.5), max_steps=60, backend="numpy")
        out = trace_path(problem, ArcLength(step=0.5), max_steps=60, backend="numba")
        same_path(ref, out)
        same_counts(ref, out)
    assert seen.count("step") >= 100 and "fallback" not in seen
    # cables going slack under a compressive arc-length (the cable law's branch in the kernel), and a spherical
    # constraint (ψ > 0)
    seen.clear()
    p = tf.builders.prism()
    top = {int(n): [0.0, 0.0, -1.0] for n in p.top}
    problem = StaticProblem(p.structure, loads=top)
    ref = trace_path(problem, ArcLength(step=2e-3, psi=1e-3), max_steps=60, backend="numpy")
    out = trace_path(problem, ArcLength(step=2e-3, psi=1e-3), max_steps=60, backend="numba")
    same_path(ref, out)
    same_counts(ref, out)
    assert seen.count("step") >= 50
    assert (out.member_force[:, p.structure.is_cable] == 0.0).any()  # some cable went slack


def test_load_control_takes_the_compiled_corrector_with_the_same_bits(monkeypatch):
    seen = corrected(monkeypatch)
    dome_problem = star_dome()
    dead = tf.statics.settle(StaticProblem(dome_problem.structure, loads={0: [0.0, 0.0, -1.0]},
                                           dead_load={0: [0.0, 0.0, -50.0]}))
    for problem, lam_max in ((dome_problem, 200.0), (dead, 150.0)):  # (its first limit point: λ ≈ 316)
        ref = trace_path(problem, LoadControl(step=lam_max / 10), lam_max=lam_max, backend="numpy")
        out = trace_path(problem, LoadControl(step=lam_max / 10), lam_max=lam_max, backend="numba")
        same_path(ref, out)
        same_counts(ref, out)
        assert out.load_factor[-1] == pytest.approx(lam_max)
    assert seen.count("step") >= 15


def test_a_newton_failure_in_the_compiled_corrector_cuts_the_step_back_as_the_python_loop_does(monkeypatch):
    seen = corrected(monkeypatch)
    controller = ArcLength(step=2.0, max_iterations=2)  # large steps, two iterations: some fail and are halved
    ref = trace_path(star_dome(), controller, max_steps=40, backend="numpy")
    out = trace_path(star_dome(), controller, max_steps=40, backend="numba")
    same_path(ref, out)
    same_counts(ref, out)
    assert "failed" in seen and ref.n_rejected > 0


def test_a_singular_tangent_hands_the_step_to_the_python_loop_with_the_same_bits(monkeypatch):
    seen = corrected(monkeypatch)
    ts = tf.builders.two_string(prestrain=-0.01)  # slack strings, K_ff = 0 until they tighten: bordered solves
    problem = StaticProblem(ts.structure, loads={1: [0.0, 1.0]})
    ref = trace_path(problem, ArcLength(step=5e-4, psi=1e-3), max_steps=40, backend="numpy")
    out = trace_path(problem, ArcLength(step=5e-4, psi=1e-3), max_steps=40, backend="numba")
    same_path(ref, out)
    same_counts(ref, out)
    assert "fallback" in seen and "step" in seen


def test_the_compiled_corrector_is_for_the_laws_and_controllers_it_knows():
    problem = star_dome()
    assert fused.corrector_gap(problem, ArcLength(step=0.1)) is None
    assert "controller" in fused.corrector_gap(problem, ArcLength(step=0.1, variant="riks"))
    assert fused.corrector_gap(problem, LoadControl(step=0.1)) is None
    assert "controller" in fused.corrector_gap(problem, DisplacementControl(step=0.1, node=0, axis=2))
    own = StaticProblem(problem.structure.with_law(Stiffening(), [0]), loads={0: [0.0, 0.0, -1.0]})
    assert "law" in fused.corrector_gap(own, ArcLength(step=0.1))  # a subclass is not its parent's physics
    p = tf.builders.prism()
    d = np.zeros((p.structure.n_nodes, 3))
    d[p.top, 2] = -p.height
    assert "prescribed" in fused.corrector_gap(StaticProblem(p.structure, prescribed=d), ArcLength(step=0.1))


def test_the_compiled_correctors_lapack_and_blas_calls_give_scipys_and_numpys_bits():
    """The kernel calls dsytrf, dsytrs (scipy's LAPACK, as ``scipy.linalg.lapack`` does) and ddot (for numpy's ``@``
    of two vectors) by address; here against those Python calls on indefinite matrices, 2×2 pivots included."""
    import scipy.linalg as sla
    from numba.extending import get_cython_function_address

    from tensfem.statics import _corrector_kernel as kern

    trf, trs = (get_cython_function_address("scipy.linalg.cython_lapack", n) for n in ("dsytrf", "dsytrs"))
    ddot = get_cython_function_address("scipy.linalg.cython_blas", "ddot")
    rng = np.random.default_rng(7)
    two_by_two = 0
    for n in (1, 2, 5, 21, 64, 150):
        for _ in range(5):
            A = rng.standard_normal((n, n))
            A = A + A.T
            lu, piv, info = sla.lapack.dsytrf(A, lower=1)
            mine, ipiv = np.empty((n, n)), np.empty(n, dtype=np.int32)
            status = kern._factorized((np.array([trf, trs, ddot]), np.array([76, n, n, n, 0], dtype=np.int32)),
                                      A, mine, ipiv, np.empty(n))
            two_by_two += int((piv < 0).any())
            assert info == 0 and status in (0, 2) and np.array_equal(ipiv, piv)
            assert np.array_equal(np.tril(mine.T), np.tril(lu))
            b = rng.standard_normal(n)
            x = b.copy()
            kern._dsytrs(trs, mine, ipiv, x, np.array([76, n, 1, n, n, 0], dtype=np.int32))
            assert np.array_equal(x, sla.lapack.dsytrs(lu, piv, b, lower=1)[0])
            assert kern._dot(ddot, b, x, np.array([0, 1], dtype=np.int32)) == b @ x
    assert two_by_two > 0
