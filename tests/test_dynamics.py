import math
from typing import Any

import numpy as np
import pytest

import tensfem as tf
from tensfem.builders import chain
from tensfem.dynamics import (
    INTEGRATORS,
    Recorder,
    TrussModel,
    critical_time_step,
    get_integrator,
    simulate,
    simulate_reference,
)
from tensfem.laws import TabulatedLaw
from tensfem.studies.cases import prism_law


def linear_chain(n=12, k=1000.0, m=0.01, a=0.01):
    """Fixed-fixed mass-spring chain of 1D bars with its exact lowest mode."""
    X = np.arange(n + 2, dtype=float)[:, None] * a
    C = np.c_[np.arange(n + 1), np.arange(1, n + 2)]
    fixed = np.zeros((n + 2, 1), bool)
    fixed[[0, -1]] = True
    s = tf.Structure(X, C, "bar", stiffness=k, node_mass=m, fixed=fixed)
    j = np.arange(n + 2)
    shape = np.sin(np.pi * j / (n + 1))[:, None]
    omega1 = 2 * math.sqrt(k / m) * math.sin(math.pi / (2 * (n + 1)))
    omega_max = 2 * math.sqrt(k / m) * math.sin(n * math.pi / (2 * (n + 1)))
    return TrussModel(s), X, shape, omega1, omega_max


def mode_error(traj, X, shape, omega1, amp):
    t = traj.t
    x = traj.recorded("x")
    exact = X[None] + amp * shape[None] * np.cos(omega1 * t)[:, None, None]
    return float(np.max(np.abs(x - exact)) / amp)


@pytest.mark.parametrize("name,order,tol", [("verlet", 2, 0.1), ("yoshida4", 4, 0.3), ("pefrl", 4, 0.3)])
def test_convergence_orders(name, order, tol):
    model, X, shape, w1, _ = linear_chain()
    amp = 1e-4
    T = 2 * math.pi / w1
    dts, errs = [], []
    for frac in (0.1, 0.05, 0.025, 0.0125):
        dt = frac / w1
        tr = simulate(model, X + amp * shape, np.zeros_like(X), 2 * T, integrator=name, dt=dt,
                      record=Recorder(every=5, fields=("x",)))
        assert tr.status == 0, tr.message
        dts.append(dt)
        errs.append(mode_error(tr, X, shape, w1, amp))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(order, abs=tol)


def test_critical_step_matches_analytic_highest_mode():
    model, X, _, _, w_max = linear_chain(n=40)
    for name, s in INTEGRATORS.items():
        est = critical_time_step(model, X, s)
        assert est.omega_max == pytest.approx(w_max, rel=1e-8), name
        assert est.critical == pytest.approx(s.stability_limit / w_max, rel=1e-8)
        assert est.omega_bound >= est.omega_max * (1 - 1e-12)  # Gershgorin is an upper bound
    assert INTEGRATORS["verlet"].stability_limit == pytest.approx(2.0, abs=1e-9)


def test_stability_limit_is_sharp():
    model, X, _, _, _ = linear_chain(n=6)
    x0 = X + 1e-5 * np.random.default_rng(1).normal(size=X.shape) * (~model.structure.fixed)
    est = critical_time_step(model, X, get_integrator("verlet"))
    ok = simulate(model, x0, np.zeros_like(X), 2000 * est.critical, integrator="verlet",
                  dt=0.98 * est.critical, max_drift=100.0)
    assert ok.status == 0 and ok.energy_drift < 100.0  # bounded (large: the highest mode near its limit)
    bad = simulate(model, x0, np.zeros_like(X), 2000 * est.critical, integrator="verlet",
                   dt=1.05 * est.critical, allow_unstable=True,
                   max_drift=100.0)
    assert bad.status == -1 and "energy blow-up" in bad.message
    assert len(bad.t_energy) >= 2  # what was recorded before the stop is kept


def test_dt_above_critical_is_refused():
    model, X, _, _, _ = linear_chain()
    est = critical_time_step(model, X, get_integrator("verlet"))
    with pytest.raises(tf.ValidationError, match=r"dt: .* exceeds the critical time step"):
        simulate(model, X, np.zeros_like(X), 1.0, integrator="verlet", dt=1.1 * est.critical)


def test_nan_state_stops_cleanly():
    model, X, shape, _, _ = linear_chain()
    calls = {"n": 0}
    real = model.accelerate

    def poisoned(x, law_state):
        calls["n"] += 1
        a, law_state = real(x, law_state)
        return (a * np.nan if calls["n"] > 250 else a), law_state

    model.accelerate = poisoned  # type: ignore[method-assign]
    tr = simulate(model, X + 1e-4 * shape, np.zeros_like(X), 1.0, integrator="verlet", check_every=50)
    assert tr.status == -1 and "non-finite state" in tr.message and "t = " in tr.message
    assert tr.n_steps <= 300 and len(tr.t_energy) >= 2


def test_energy_drift_smooth_case_short():
    """PEFRL at 0.5 × critical on a smooth (lowest-mode) oscillation: relative drift < 1e-6 (2·10⁴ steps here,
    10⁵ in the slow test)."""
    model, X, shape, _, _ = linear_chain(n=30)
    est = critical_time_step(model, X, get_integrator("pefrl"))
    tr = simulate(model, X + 1e-4 * shape, np.zeros_like(X), 2e4 * 0.5 * est.critical, integrator="pefrl",
                  safety=0.5, record=Recorder(every=100))
    assert tr.n_steps == 20000 and tr.energy_drift < 1e-6


@pytest.mark.slow
def test_energy_drift_smooth_case_1e5_steps():
    model, X, shape, _, _ = linear_chain(n=30)
    est = critical_time_step(model, X, get_integrator("pefrl"))
    tr = simulate(model, X + 1e-4 * shape, np.zeros_like(X), 1e5 * 0.5 * est.critical, integrator="pefrl",
                  safety=0.5, record=Recorder(every=1000))
    assert tr.n_steps == 100000 and tr.energy_drift < 1e-6


def test_reference_solvers_agree_with_exact():
    model, X, shape, w1, _ = linear_chain()
    amp = 1e-4
    for method in ("RK45", "DOP853"):
        tr = simulate_reference(model, X + amp * shape, np.zeros_like(X), 2 * math.pi / w1, method=method,
                                rtol=1e-9, atol=1e-14)
        assert tr.status == 0
        assert mode_error(tr, X, shape, w1, amp) < 1e-5
        assert tr.n_force > 0


def test_free_body_conserves_momentum_and_fixed_dofs_stay():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, size=(6, 2))
    C = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [0, 3]])
    L = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
    s = tf.Structure(X, C, ["bar", "cable"] * 3 + ["bar"], axial_stiffness=50.0, rest_length=L * 0.97,
                     node_mass=rng.uniform(0.5, 1.0, 6))
    model = TrussModel(s)
    v0 = rng.normal(size=X.shape)
    tr = simulate(model, X, v0, 0.5, integrator="verlet", record=Recorder(every=10, fields=("v",)))
    p = np.einsum("n,tnd->td", s.node_mass, tr.recorded("v"))
    assert np.allclose(p, p[0], atol=1e-10)
    held = s.replace(fixed=np.array([[True, True]] + [[False, False]] * 5))
    tr2 = simulate(TrussModel(held), X, v0, 0.2, integrator="verlet", record=Recorder(every=10, fields=("x", "v")))
    assert np.all(tr2.recorded("x")[:, 0] == X[0]) and np.all(tr2.recorded("v")[:, 0] == 0)


def test_massless_free_node_is_rejected():
    s = tf.Structure([[0.0], [1.0]], [[0, 1]], "bar", stiffness=1.0, node_mass=[1.0, 0.0])
    with pytest.raises(tf.ValidationError, match=r"node 1 has free degrees of freedom but no mass"):
        TrussModel(s)


# ---------------------------------------------------------------------------- tabulated law and chain
@pytest.fixture(scope="module")
def laws():
    return {f: prism_law(regularization="lock", lock_factor=f)[0] for f in (20.0, 5.0)}, prism_law()[1]


def test_tabulated_law_properties(laws):
    law = laws[0][20.0]
    e = np.linspace(-0.1, 0.8, 2001)
    F = law(e)
    assert np.all(F[e <= 0] == 0) and np.all(np.diff(F) >= -1e-12)
    assert float(law(law.eps_cut + 0.01)) == pytest.approx(law.f_cut + 0.01 * law.slope)
    h = 1e-6  # energy is the antiderivative of the force
    mid = np.array([0.02, 0.2, 0.44, 0.5, 0.7])
    dW = (law.strain_energy(mid + h) - law.strain_energy(mid - h)) / (2 * h)
    assert np.allclose(dW, law(mid), rtol=1e-5)
    assert law.inverse(float(law(0.3))) == pytest.approx(0.3, abs=1e-9)
    with pytest.raises(tf.ValidationError, match="regularization"):
        TabulatedLaw(law.strain, law.force_samples, regularization="spline")  # type: ignore[arg-type]


def test_precompressed_chain_rests_in_equilibrium(laws):
    law = laws[0][20.0]
    ch = chain(law, n_discs=50)
    model = TrussModel(ch.structure, ch.external_force)
    f = model.force(ch.x0)
    assert np.max(np.abs(f)) < 1e-9 * ch.precompression_force + 1e-15
    tr = simulate(model, ch.x0, np.zeros_like(ch.x0), 0.01, integrator="verlet",
                  record=Recorder(every=50, fields=("v",)))
    assert np.max(np.abs(tr.recorded("v"))) < 1e-9


def test_leading_wave_independent_of_lock_at_low_impact(laws):
    """At v0 = 0.5 m/s the leading wave stays on the traced curve: the lock stiffness does not change it."""
    from tensfem.analysis import track_leading_wave, wave_speed

    speeds = []
    for law in laws[0].values():
        ch = chain(law, n_discs=200)
        model = TrussModel(ch.structure, ch.external_force)
        v0 = np.zeros_like(ch.x0)
        v0[0, 0] = 0.5
        tr = simulate(model, ch.x0, v0, 0.2, integrator="pefrl", safety=0.3,
                      record=Recorder(every=100, fields=("strain",)))
        waves = track_leading_wave(-tr.recorded("strain"), 0.01)
        pos = [w.position if w else np.nan for w in waves]
        speeds.append(wave_speed(tr.t, pos, 20, 180).units_per_s)
        assert max(w.amplitude for w in waves if w) < law.eps_cut
    assert speeds[0] == pytest.approx(speeds[1], rel=0.02)


def test_linear_continuation_with_lock_strain(laws):
    law0 = laws[0][20.0]
    law = TabulatedLaw(law0.strain, law0.force_samples, regularization="linear", min_slope_factor=0.5, lock_strain=0.9)
    assert law.slope == pytest.approx(0.5 * law.max_slope) and law.lock_slope == pytest.approx(20 * law.max_slope)
    assert law.stiffest_slope == pytest.approx(law.slope + law.lock_slope)
    e = np.linspace(0.3, 0.99, 3001)
    assert np.all(np.diff(law(e)) > 0)  # keeps rising through both kinks
    mid = np.array([0.44, 0.6, 0.89, 0.95])
    h = 1e-6
    assert np.allclose((law(mid + h) - law(mid - h)) / (2 * h), law.tangent(mid), rtol=1e-6)
    assert np.allclose((law.strain_energy(mid + h) - law.strain_energy(mid - h)) / (2 * h), law(mid), rtol=1e-6)
    for x in (0.3, 0.6, 0.95):
        assert law.inverse(float(law(x))) == pytest.approx(x, abs=1e-9)
    with pytest.raises(tf.ValidationError, match="lock_strain: only the 'linear'"):
        TabulatedLaw(law0.strain, law0.force_samples, regularization="lock", lock_strain=0.9)
    with pytest.raises(tf.ValidationError, match=r"lock_strain: must lie in \(eps_cut = 0.45, 1\)"):
        TabulatedLaw(law0.strain, law0.force_samples, regularization="linear", lock_strain=0.4)


def _chain_wave(law, v0=5.0, n=300, t_end=0.15):
    from tensfem.analysis import track_leading_wave, wave_speed

    ch = chain(law, n_discs=n)
    model = TrussModel(ch.structure, ch.external_force)
    v = np.zeros_like(ch.x0)
    v[0, 0] = v0
    tr = simulate(model, ch.x0, v, t_end, integrator="pefrl", safety=0.1,
                  record=Recorder(every=100, fields=("strain",)))
    assert tr.status == 0, tr.message
    eps = -tr.recorded("strain")
    waves = track_leading_wave(eps, 0.01)
    pos = np.array([w.position if w else np.nan for w in waves])
    inside = [w for w, p in zip(waves, pos, strict=True) if w and 30 <= p <= 0.9 * n]
    return (wave_speed(tr.t, pos, 30, 0.9 * n).units_per_s,
            float(np.median([w.amplitude for w in inside])), float(np.median([w.support for w in inside])),
            float(eps.max()))


def test_5ms_leading_wave_is_the_flat_topped_wave_of_the_traced_curve(laws):
    """docs/physics.md §4 at v0 = 5 m/s. With soft continuations past eps_cut (below the Rayleigh line) the leading wave
    is the same for every regularisation: amplitude on the traced curve, 6–7 units wide (the paper's support), and
    on the Rayleigh line m c²/a = chord of the traced curve. A stiff lock at eps_cut carries a different, faster
    and narrower wave that lives in the lock: the check that would catch a regularisation-dependent result."""
    law0 = laws[0][20.0]
    m, a = 24.82e-3, laws[1]
    soft = [TabulatedLaw(law0.strain, law0.force_samples, eps_cut=cut, regularization="linear", min_slope_factor=f,
                         lock_strain=ls) for cut, f, ls in ((0.45, 0.5, 0.9), (0.45, 0.25, 0.9), (0.40, 0.5, 0.8))]
    res = [_chain_wave(law) for law in soft]
    c, amp = res[0][0], res[0][1]
    assert amp < 0.45  # on the traced curve (with eps_cut = 0.40 it reaches 0.457, 5 % higher, same speed)
    for speed, amp_i, support, _ in res:
        assert speed == pytest.approx(c, rel=0.01) and amp_i == pytest.approx(amp, rel=0.06)
        assert 6 <= support <= 7.5
    k_r = m * (c * a) ** 2 / a
    chord = float((law0(amp) - law0(0.01)) / (amp - 0.01))
    assert k_r == pytest.approx(chord, rel=0.02)
    assert all(law.slope < k_r for law in soft)
    speed, amp_lock, support, _ = _chain_wave(law0)  # "lock" at eps_cut: steeper than the Rayleigh line
    assert law0.slope > k_r and amp_lock > law0.eps_cut
    assert speed > 1.3 * c and support < 6


def _struck_strip(rows: int, cols: int, struck: dict[tuple[int, int], float]) -> tuple[Any, TrussModel, np.ndarray]:
    """A strip2d structure, its model, and v0 with the cells ``struck`` {(column, row): vx} moving."""
    from tensfem.builders.strip2d import strip2d

    s = strip2d(rows, cols)
    v0 = np.zeros_like(s.structure.nodes)
    for (col, row), vx in struck.items():
        v0[s.cell_nodes(col, row), 0] = vx
    return s.structure, TrussModel(s.structure), v0


def test_fused_numba_matches_numpy_bit_for_bit():
    pytest.importorskip("numba")
    s, model, v0 = _struck_strip(3, 20, {(0, 1): 5.0, (19, 1): -5.0})
    runs = {}
    for backend in ("numpy", "numba", "numba-parallel"):
        for name in ("verlet", "pefrl"):
            runs[backend, name] = simulate(model, s.nodes, v0, 0.004, integrator=name, backend=backend,
                                           record=Recorder(every=37, fields=("x", "v", "strain_peak")))
    for name in ("verlet", "pefrl"):
        for fast in ("numba", "numba-parallel"):
            a, b = runs["numpy", name], runs[fast, name]
            assert a.n_steps == b.n_steps and a.n_force == b.n_force and a.dt == b.dt
            assert np.array_equal(a.recorded("x"), b.recorded("x")) and np.array_equal(a.recorded("v"), b.recorded("v"))
            assert np.array_equal(a.recorded("strain_peak"), b.recorded("strain_peak"))
            assert np.any(np.diff(a.recorded("strain_peak"), axis=0) > 0)
            assert np.array_equal(a.t, b.t)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_strain_peak_is_the_largest_strain_of_every_step(backend):
    """strain_peak (kept as the largest squared length, turned into a strain at each frame) equals the largest of
    the strains recorded at every single step since the previous frame, bit for bit."""
    if backend == "numba":
        pytest.importorskip("numba")
    s, model, v0 = _struck_strip(2, 8, {(0, 0): 5.0})
    every = 23
    peaks = simulate(model, s.nodes, v0, 0.002, integrator="pefrl", backend=backend,
                     record=Recorder(every=every, fields=("strain_peak",)))
    steps = simulate(model, s.nodes, v0, 0.002, integrator="pefrl", backend=backend,
                     record=Recorder(every=1, fields=("strain",)))
    P, E = peaks.recorded("strain_peak"), steps.recorded("strain")
    assert np.array_equal(P[0], E[0])  # the first frame: the initial strain
    for f in range(1, P.shape[0]):
        lo, hi = (f - 1) * every + 1, min(f * every, E.shape[0] - 1)
        assert np.array_equal(P[f], E[lo:hi + 1].max(axis=0)), f
    assert np.any(P[1:] > P[:1])  # the wave did raise strains


def test_fused_chain_matches_numpy_bit_for_bit(laws):
    """The chain's tabulated law in the fused kernel (PCHIP, linear continuation, lock) equals ChainModel's."""
    pytest.importorskip("numba")
    law0 = laws[0][20.0]
    for law in (law0, TabulatedLaw(law0.strain, law0.force_samples, regularization="linear", min_slope_factor=0.25,
                                   lock_strain=0.7)):
        ch = chain(law, n_discs=80)
        model = TrussModel(ch.structure, ch.external_force)
        v0 = np.zeros_like(ch.x0)
        v0[0, 0] = 5.0
        runs = [simulate(model, ch.x0, v0, 0.03, integrator="pefrl", safety=0.1, backend=b,
                         record=Recorder(every=41, fields=("x", "v", "strain"))) for b in ("numpy", "numba")]
        a, b = runs
        assert a.status == b.status == 0 and a.n_force == b.n_force
        assert np.array_equal(a.recorded("x"), b.recorded("x")) and np.array_equal(a.recorded("v"), b.recorded("v"))
        assert float((-a.recorded("strain")).max()) > law.eps_cut  # the run exercised the regularised branch
    par = simulate(model, ch.x0, v0, 0.03, integrator="pefrl", safety=0.1, backend="numba-parallel",
                   record=Recorder(every=41, fields=("x", "v")))  # every law runs threaded too
    assert np.array_equal(a.recorded("x"), par.recorded("x"))


def test_backend_errors():
    model, X, _, _, _ = linear_chain()
    with pytest.raises(tf.ValidationError, match="backend: unknown backend 'gpu'"):
        simulate(model, X, np.zeros_like(X), 0.01, backend="gpu")


def test_auto_backend_threads_only_large_structures(monkeypatch):
    numba = pytest.importorskip("numba")
    from tensfem.dynamics import steppers

    small, _, _, _, _ = linear_chain()
    scheme = get_integrator("verlet")
    assert steppers.make_stepper(small, scheme, "auto").name == "numba"
    monkeypatch.setattr(steppers, "AUTO_THREADS_MIN_MEMBERS", small.structure.n_members)
    monkeypatch.setattr(numba, "get_num_threads", lambda: 2)
    assert steppers.make_stepper(small, scheme, "auto").name == "numba-parallel"
    monkeypatch.setattr(numba, "get_num_threads", lambda: 1)  # one thread: never the threaded kernel
    assert steppers.make_stepper(small, scheme, "auto").name == "numba"


def test_fused_numba_matches_numpy_bit_for_bit_in_3d_and_with_yielding_cables():
    """The 3D beam (lengths summed axis by axis in both paths) and a strip whose cables yield, through the serial
    and the threaded kernels: whole trajectories and the laws' internal state agree bit for bit."""
    pytest.importorskip("numba")
    from tensfem.builders.beam3d import beam3d
    from tensfem.builders.strip2d import strip2d
    from tensfem.laws import YieldingCable

    bm = beam3d(3, 2, 2)
    st = strip2d(3, 6)
    strip = st.structure.with_law(YieldingCable(2e-3), st.structure.is_cable)
    cases = [(bm.structure, 1.25, 0.002, "pefrl"), (strip, 5.0, 0.003, "verlet")]
    for s, speed, t_end, scheme in cases:
        v0 = np.zeros_like(s.nodes)
        v0[s.node_sets["impact"], 0] = speed
        model = TrussModel(s)
        runs = [simulate(model, s.nodes, v0, t_end, integrator=scheme, backend=b, safety=0.3,
                         record=Recorder(every=29, fields=("x", "v", "law_state")))
                for b in ("numpy", "numba", "numba-parallel")]
        for r in runs[1:]:
            assert r.n_force == runs[0].n_force and np.array_equal(r.t, runs[0].t)
            assert np.array_equal(r.recorded("x"), runs[0].recorded("x"))
            assert np.array_equal(r.recorded("v"), runs[0].recorded("v"))
            assert np.array_equal(r.recorded("law_state"), runs[0].recorded("law_state"))
            assert np.array_equal(r.energy, runs[0].energy)
    assert runs[0].law_state is not None and np.count_nonzero(runs[0].law_state) > 5  # cables did yield
    assert runs[0].energy[-1, 3] > 0  # and dissipated work


def test_members_whose_ends_meet_stop_every_backend_alike():
    """Two nodes driven exactly onto each other (0/0 in the member's direction): the numpy path and the fused
    kernels give NaN forces and stop with the same message at the same step (the kernels divide as numpy does;
    they used to raise ZeroDivisionError out of the kernel)."""
    pytest.importorskip("numba")
    X = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 5.0]])
    s = tf.Structure(X, np.array([[0, 1], [0, 2], [1, 2]]), "cable", stiffness=1.0, node_mass=1.0)
    v = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    model = TrussModel(s)
    runs = []
    for b in ("numpy", "numba", "numba-parallel"):
        with np.errstate(invalid="ignore"):
            runs.append(simulate(model, X, v, 3.0, integrator="verlet", dt=0.25, allow_unstable=True, backend=b,
                                 check_every=1))
    for r in runs:
        assert r.status == -1 and r.message == "stopped at t = 1 s (step 4): non-finite state (NaN/inf)"


def test_fused_kernel_releases_the_gil():
    """A Python thread keeps counting while one long call of the fused kernel runs (it holds no Python object
    and releases the GIL), so that runs in several threads of one process integrate side by side."""
    pytest.importorskip("numba")
    import threading
    import time

    from tensfem.builders.beam3d import beam3d
    from tensfem.dynamics.steppers import make_stepper

    s = beam3d(8, 2, 2).structure
    model = TrussModel(s)
    stepper = make_stepper(model, get_integrator("pefrl"), "numba")
    stepper.load()
    state = stepper.init(s.nodes, np.zeros_like(s.nodes), model.initial_law_state())
    count, stop = [0], threading.Event()

    def counter() -> None:
        while not stop.is_set():
            count[0] += 1

    th = threading.Thread(target=counter, daemon=True)
    th.start()
    try:
        c0, t0 = count[0], time.perf_counter()
        time.sleep(0.1)  # the counter's rate while this thread holds no GIL
        rate = (count[0] - c0) / (time.perf_counter() - t0)
        steps = 200
        while True:  # a call long enough (≥ 0.3 s) to dwarf the interpreter's 5 ms switch interval
            c0, t0 = count[0], time.perf_counter()
            stepper.advance(state, steps, 1e-7)
            wall, counted = time.perf_counter() - t0, count[0] - c0
            if wall >= 0.3:
                break
            steps *= 4
    finally:
        stop.set()
        th.join()
    assert counted > 0.2 * rate * wall, (counted, rate, wall)

