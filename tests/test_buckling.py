"""Bars that buckle: Euler's load and the exact elastica of a pinned–pinned strut (docs/physics.md §14)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ellipe, ellipk

import tensfem as tf
from tensfem.dynamics import Recorder, TrussModel, simulate
from tensfem.laws import ELASTICA_SERIES_LIMIT, BucklingBar, elastica_constants, elastica_series_modulus
from tensfem.statics import LoadControl, StaticProblem, trace_path

EI, EA, L = 0.01, 1e4, 1.0
M_VALUES = np.array([1e-6, 0.01, 0.1, 0.5, 0.9, 0.99])


def _law_arrays(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.full(n, L), np.full(n, EA / L), np.zeros(n)


def test_the_post_buckling_branch_is_the_elastica():
    law = BucklingBar(EI)
    rest, k, state = _law_arrays(M_VALUES.size)
    pcr = np.pi ** 2 * EI / L ** 2
    K, E = ellipk(M_VALUES), ellipe(M_VALUES)
    p = (2 * K / np.pi) ** 2  # P/P_cr
    delta = 2 * (1 - E / K)  # the elastica's end-shortening over L
    short = p * pcr / k + L * delta  # with the bar's own axial shortening
    t, _, _ = law.force(-short, rest, k, state)
    assert np.abs(-t / (p * pcr) - 1).max() < 1e-12
    # and back: the shortening the law's force implies is the elastica's, to 1e-6 of L
    assert np.abs((short - (-t) / k) / L - delta).max() < 1e-6


def test_below_euler_load_and_in_tension_the_bar_is_linear_and_the_branches_meet():
    law = BucklingBar(EI)
    rest, k, state = _law_arrays(4)
    pcr = np.pi ** 2 * EI / L ** 2
    s0 = -pcr / k[0]
    s = np.array([1e-3, -0.5 * pcr / k[0], s0 * (1 - 1e-12), s0 * (1 + 1e-12)])
    t, kt, _ = law.force(s, rest, k, state)
    assert t[:3] == pytest.approx(k[:3] * s[:3], rel=1e-15) and kt[:3] == pytest.approx(k[:3])
    assert t[3] == pytest.approx(-pcr, rel=1e-9)  # continuous at the critical load
    assert kt[3] == pytest.approx(1 / (1 / k[0] + 2 * L / pcr), rel=1e-6)  # the initial post-buckling stiffness


def test_tangent_and_energy_are_the_derivatives_of_the_law():
    law = BucklingBar(EI)
    rest, k, state = _law_arrays(M_VALUES.size)
    pcr = np.pi ** 2 * EI / L ** 2
    K, E = ellipk(M_VALUES), ellipe(M_VALUES)
    s = -((2 * K / np.pi) ** 2 * pcr / k + L * 2 * (1 - E / K))
    t, kt, _ = law.force(s, rest, k, state)
    errors = []
    for h in (1e-6, 1e-7):
        tp, tm = law.force(s + h, rest, k, state)[0], law.force(s - h, rest, k, state)[0]
        up, um = law.energy(s + h, rest, k, state), law.energy(s - h, rest, k, state)
        errors.append((np.abs((tp - tm) / (2 * h) / kt - 1).max(), np.abs((up - um) / (2 * h) / t - 1).max()))
    assert errors[1][0] < 1e-5 and errors[1][1] < 1e-6


def _slender_prism() -> tuple[tf.Structure, np.ndarray, float]:
    pr = tf.builders.prism(prestrain=1e-3)
    s = pr.structure
    ei = 9.3e-5  # N·m²: Euler's load ≈ 7.5 N, below what the compressed prism's bars would carry
    d = np.zeros((s.n_nodes, 3))
    d[pr.top, 2] = -pr.height
    return s.with_law(BucklingBar(ei), s.member_set("bars")), d, ei


def test_the_prism_is_traced_past_its_bars_critical_load():
    s, d, ei = _slender_prism()
    path = trace_path(StaticProblem(s, prescribed=d), LoadControl(step=0.01), lam_max=0.3)
    bars = s.member_set("bars")
    pcr = np.pi ** 2 * ei / s.rest_length[bars] ** 2
    ratio = -path.member_force[:, bars] / pcr
    assert path.success and ratio.max() > 1.0  # past Euler's load, on the post-buckling branch
    assert ratio.max() < 1.05  # which rises only slowly: P/P_cr = (2K/π)²
    linear = trace_path(StaticProblem(s.replace(law=None, laws=None), prescribed=d), LoadControl(step=0.01),
                        lam_max=0.3)
    assert -linear.member_force[:, bars].min() > 3 * pcr.max()  # the same prism with linear bars would not


def test_a_struck_prism_with_buckling_bars_keeps_its_energy():
    s, _, _ = _slender_prism()
    model = TrussModel(s)
    v0 = np.zeros((s.n_nodes, 3))
    v0[s.node_set("top"), 2] = -3.0
    drifts = []
    for safety in (0.1, 0.025):
        tr = simulate(model, s.nodes, v0, 2e-4, safety=safety, record=Recorder(20, ("x",)))
        drifts.append(tr.energy_drift)
    bars = s.member_set("bars")
    st = model.member_state(tr.x[np.argmin(tr.x[:, s.node_set("top"), 2].mean(axis=1))])
    assert tr.success
    assert (-st.force[bars]).max() > np.pi ** 2 * 9.3e-5 / s.rest_length[bars].max() ** 2  # it buckled
    # an elastic law: the energy error shrinks with the step (slowly: the tangent drops at Euler's load)
    assert drifts[1] < 1e-4 and drifts[1] < drifts[0] / 5


def test_the_law_in_a_scene_and_its_errors(tmp_path):
    from tensfem.scene.registry import build_law

    law = build_law({"type": "buckling_bar", "bending_stiffness": 2e-3})
    assert isinstance(law, BucklingBar) and law.describe() == {"type": "buckling_bar", "bending_stiffness": 2e-3}
    with pytest.raises(tf.ValidationError, match=r"BucklingBar\.bending_stiffness: must be positive"):
        BucklingBar(-1.0)


def test_the_buckling_scene_levels_off_past_the_euler_load(tmp_path):
    res = tf.run_scene("tensfem/scenes/prism_buckling.toml", out=tmp_path / "b", plots_enabled=False)
    path = res.path
    s = tf.builders.prism(prestrain=1e-3).structure
    bars = s.member_set("bars")
    pcr = np.pi ** 2 * 9.3e-5 / s.rest_length[bars] ** 2
    assert res.summary["success"] and (-path.member_force[-1, bars] / pcr).max() > 1.0


def _guesses(model: TrussModel, xs: np.ndarray) -> np.ndarray:
    """The small-m guess of every buckled bar in every frame (which picks the series or the mean)."""
    s = model.structure
    bars = s.member_set("bars")
    rest, k = s.rest_length[bars], s.stiffness[bars]
    law = s.laws[-1]
    assert isinstance(law, BucklingBar)
    pcr = law.critical_load(rest)
    out = []
    for x in xs:
        short = rest - model.member_state(x).length[bars]
        out.append(((short - pcr / k) / (rest + 0.5 * pcr / k))[short * k > pcr])
    return np.concatenate(out)


@pytest.mark.parametrize("speed", [3.0, 10.0])
def test_the_fused_kernel_runs_buckling_bars_with_the_numpy_bits(speed):
    """Struck hard enough that its bars pass Euler's load and go back: both backends, every bit the same (the
    elliptic integrals by the same arithmetic–geometric mean, the elastica's Newton steps member by member; at
    3 m/s every buckled bar takes the series, at 10 m/s some take the mean)."""
    pytest.importorskip("numba")
    s, _, ei = _slender_prism()
    model = TrussModel(s)
    v0 = np.zeros((s.n_nodes, 3))
    v0[s.node_set("top"), 2] = -speed
    runs = [simulate(model, s.nodes, v0, 2e-4, safety=0.1, backend=b, record=Recorder(every=5, fields=("x", "v")))
            for b in ("numpy", "numba", "numba-parallel")]
    assert [r.backend for r in runs[1:]] == ["numba", "numba-parallel"]
    for run in runs[1:]:
        for f in ("x", "v", "energy"):
            assert np.array_equal(getattr(runs[0], f), getattr(run, f)), f
    guesses = _guesses(model, runs[0].x)  # the run went past Euler's load: the elastica branch ran in both
    assert np.any(guesses < ELASTICA_SERIES_LIMIT) and (speed < 5 or np.any(guesses >= ELASTICA_SERIES_LIMIT))


def test_the_fused_kernel_runs_buckling_bars_in_2d_with_the_numpy_bits():
    """The member pass's 2D loop (the prism is 3D): a small struck strip whose bars are elastica bars slender
    enough that its prestress buckles them, on the three backends, every bit the same."""
    pytest.importorskip("numba")
    from tensfem.builders.strip2d import strip2d

    st = strip2d(2, 6)
    s = st.structure.with_law(BucklingBar(bending_stiffness=4e-9), st.structure.member_set("bars"))
    model = TrussModel(s)
    v0 = np.zeros((s.n_nodes, 2))
    v0[st.node_col == 0, 0] = 5.0
    runs = [simulate(model, s.nodes, v0, 2e-5, dt=2e-7, backend=b, record=Recorder(every=10, fields=("x", "v")))
            for b in ("numpy", "numba", "numba-parallel")]
    for run in runs[1:]:
        for f in ("x", "v", "energy"):
            assert np.array_equal(getattr(runs[0], f), getattr(run, f)), f
    assert _guesses(model, runs[0].x).size > 0  # buckled bars, in some frames at least


def test_the_series_branch_is_the_elastica_to_the_last_bits():
    """Below ELASTICA_SERIES_LIMIT, against the elastica's series summed to 40 terms in 50 decimal digits and
    solved there by Newton's method for the same shortening: P and the stored energy to a few ulps (by the mean,
    E − (1 − m)K cancels: the stored energy at the smallest m was off by 4e-6)."""
    from decimal import Decimal, getcontext
    from fractions import Fraction
    from math import factorial

    getcontext().prec = 50
    r_n = [Fraction(factorial(2 * n), 4 ** n * factorial(n) ** 2) ** 2 for n in range(40)]
    s_n = [r_n[j + 1] * Fraction(2 * (j + 1), 2 * j + 1) for j in range(39)]
    R_, S_ = ([Decimal(c.numerator) / Decimal(c.denominator) for c in cs] for cs in (r_n, s_n))

    def poly(c: list[Decimal], m: Decimal, der: bool = False) -> Decimal:
        return sum((i * ci * m ** (i - 1) if der else ci * m ** i) for i, ci in enumerate(c) if i or not der)

    pi = Decimal("3.14159265358979323846264338327950288419716939937510")
    law = BucklingBar(EI)
    for q in (1e-10, 1e-3, 0.3):  # P_cr/(k l̄): slender to stubby
        pcr = np.pi ** 2 * EI / L ** 2
        k = pcr / (q * L)
        pk, rest = Decimal(pcr) / Decimal(k), Decimal(L)
        short = []
        for m in np.logspace(-14, np.log10(0.99e-3), 12):
            md = Decimal(m)
            short.append(float(pk * poly(R_, md) ** 2 + rest * 2 * md * poly(S_, md) / poly(R_, md)))
        n = len(short)
        t, _, _ = law.force(-np.array(short), np.full(n, L), np.full(n, k), np.zeros(n))
        u = law.energy(-np.array(short), np.full(n, L), np.full(n, k), np.zeros(n))
        for sh, ti, ui in zip(short, t, u, strict=True):
            m = Decimal(sh) / rest  # Newton's method in 50 digits on the shortening's residual
            for _ in range(40):
                r, s_ = poly(R_, m), poly(S_, m)
                g = pk * r ** 2 + rest * 2 * m * s_ / r - Decimal(sh)
                dr, ds = poly(R_, m, True), poly(S_, m, True)
                m -= g / (pk * 2 * r * dr + rest * 2 * ((s_ + m * ds) / r - m * s_ * dr / r ** 2))
            r, s_ = poly(R_, m), poly(S_, m)
            P = Decimal(pcr) * r ** 2
            U = P ** 2 / (2 * Decimal(k)) + 2 * pi ** 2 * Decimal(EI) / rest * r * m * (r - s_)
            assert abs(float((Decimal(-ti) - P) / P)) < 2e-15
            assert abs(float((Decimal(ui) - U) / U)) < 2e-15


def test_the_series_and_the_mean_meet_at_the_limit():
    law = BucklingBar(EI)
    rest, k, _ = _law_arrays(3)
    pcr = law.critical_load(rest)
    pk = pcr / k
    guess = ELASTICA_SERIES_LIMIT * np.array([0.999, 0.9999, 0.99999])
    short = guess * (rest + 0.5 * pk) + pk
    m, r = elastica_series_modulus(short, rest, pk, guess, elastica_constants(pcr, rest, k)[2])
    by_series = law._series_elastica(m, r, rest, k, pcr)
    by_mean = law._elastica(law._modulus(short, rest, k, pcr), rest, k, pcr)
    # P, the tangent and the bending energy; by the mean, E − (1 − m)K and the derivatives of K and E lose 1e-13
    # and 1e-12 to cancellation here
    for a, b in zip(by_series, by_mean, strict=True):
        assert np.abs(a / b - 1).max() < 1e-11


def test_the_elliptic_integrals_by_the_mean_are_scipys():
    from tensfem.laws import ellipke

    m = np.r_[0.0, 1e-300, 1e-12, 1e-8, 1e-4, np.linspace(0.01, 0.99, 99), 1 - 1e-6, 1 - 1e-10, 1 - 1e-15]
    K, E = ellipke(m)
    assert np.abs(K / ellipk(m) - 1).max() < 4 * np.finfo(float).eps
    assert np.abs(E / ellipe(m) - 1).max() < 32 * np.finfo(float).eps  # 1 − Σ cancels as m → 1


def test_the_mean_of_an_array_is_the_mean_of_each_of_its_numbers_bit_for_bit():
    """Each value stops at its own converged step (a and b can swap a ulp apart for ever: m = 1e-8, 0.5), so the
    numpy law, which takes the buckled bars together, and the fused kernel, which takes them one by one, agree."""
    from tensfem.laws import AGM_STEPS, AGM_TOLERANCE, ellipke, ellipke_of_a_number

    rng = np.random.default_rng(3)
    m = np.r_[1e-8, 0.5, 0.0, 1 - 1e-15, rng.uniform(0, 1, 400), 10 ** rng.uniform(-300, -1, 400),
              1 - 10 ** rng.uniform(-15, -1, 400)]
    K, E = ellipke(m)
    each = np.array([ellipke_of_a_number(float(v)) for v in m])
    assert np.array_equal(K, each[:, 0]) and np.array_equal(E, each[:, 1])
    a, b = 1.0, np.sqrt(1 - 1e-8)  # (a value whose a and b never meet: the tolerance, not a = b, stops it)
    for _ in range(AGM_STEPS):
        a, b = 0.5 * (a + b), np.sqrt(a * b)
    assert a != b and a - b <= AGM_TOLERANCE * a
