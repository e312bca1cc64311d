"""Power-law fits F = c εⁿ: exact recovery, agreement with scipy's curve_fit (an independent optimizer), optimality."""

import numpy as np
import pytest
from scipy.optimize import curve_fit

from tensfem.analysis import fit_power_law, fit_windows
from tensfem.errors import ValidationError


@pytest.mark.parametrize("method", ["linear", "loglog"])
@pytest.mark.parametrize(("c", "n"), [(2.5, 1.7), (2199.0, 2.7), (63.0, 0.83), (1e-3, 4.0)])
def test_exact_power_law_is_recovered(method, c, n):
    x = np.linspace(0.0, 0.4, 161)
    fit = fit_power_law(x, c * x**n, 0.0, 0.4, method)
    assert fit.c == pytest.approx(c, rel=1e-9) and fit.n == pytest.approx(n, rel=1e-9)
    assert fit.max_rel_residual < 1e-9


def _noisy(seed: int, c: float, n: float, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.linspace(lo, hi, 41)
    return x, c * x**n * (1 + 0.05 * rng.standard_normal(x.size)) + 0.02 * c * hi**n * rng.standard_normal(x.size)


@pytest.mark.parametrize("seed", range(6))
def test_least_squares_agrees_with_curve_fit(seed):
    x, y = _noisy(seed, 850.0, 2.4, 0.05, 0.10)
    fit = fit_power_law(x, y, 0.05, 0.10)
    popt, _ = curve_fit(lambda e, c, n: c * e**n, x, y, p0=(800.0, 2.0), xtol=1e-14, ftol=1e-14, gtol=1e-14,
                        maxfev=100000)
    assert fit.c == pytest.approx(popt[0], rel=1e-6) and fit.n == pytest.approx(popt[1], rel=1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_least_squares_is_a_minimum(seed):
    x, y = _noisy(seed, 64.0, 0.8, 0.3, 0.4)
    fit = fit_power_law(x, y, 0.3, 0.4)

    def ss(c: float, n: float) -> float:
        return float(np.sum((y - c * x**n) ** 2))

    best = ss(fit.c, fit.n)
    assert best == pytest.approx(fit.rms_residual**2 * x.size, rel=1e-12)
    for dc, dn in [(1e-4, 0), (-1e-4, 0), (0, 1e-4), (0, -1e-4), (1e-4, 1e-4), (-1e-4, 1e-4)]:
        assert ss(fit.c * (1 + dc), fit.n + dn) > best


def test_windows_and_bad_input():
    x = np.linspace(0, 0.4, 81)
    fits = fit_windows(x, 3 * x**2, [0, 0.1, 0.4])
    assert [(f.eps_lo, f.eps_hi) for f in fits] == [(0, 0.1), (0.1, 0.4)]
    with pytest.raises(ValidationError, match=r"fit\.windows"):
        fit_windows(x, x, [0.2, 0.1])
    with pytest.raises(ValidationError, match=r"fit\.windows"):
        fit_power_law(x, x, 0.5, 0.6)
    with pytest.raises(ValidationError, match=r"fit\.method"):
        fit_power_law(x, x, 0.0, 0.4, "cubic")  # type: ignore[arg-type]
