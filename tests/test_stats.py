"""Tests of mpcflow.stats: errors over runs (paper eq. 11), blocking on AR(1) series of known
correlation, the autocorrelation time, power-law fits and their covariance, input validation.

Tolerances follow from the statistical error of each estimate, stated at each test.
"""

import math

import numpy as np
import pytest
from scipy import signal
from scipy.stats import binom

from mpcflow import stats


def _ar1(rng, n, phi):
    """Stationary AR(1) x_t = φ x_{t−1} + ε_t, ε ~ N(0, 1): var x = 1/(1 − φ²)."""
    eps = rng.normal(size=n)
    x0 = rng.normal() / math.sqrt(1 - phi * phi)
    return signal.lfilter([1.0], [1.0, -phi], eps, zi=[phi * x0])[0]


def _ar1_error_of_mean(n, phi):
    """Exact standard error of the mean of n consecutive AR(1) values."""
    t = np.arange(1, n)
    var = (1 / (1 - phi * phi)) / n * (1 + 2 * np.sum((1 - t / n) * phi**t))
    return math.sqrt(var)


# ----------------------------------------------------------------------------------------------
# independent runs


def test_mean_over_runs_reports_spread_and_error_of_mean():
    res = stats.mean_over_runs([1.0, 2.0, 3.0, 4.0])
    assert res.mean == pytest.approx(2.5)
    assert res.spread == pytest.approx(math.sqrt(5 / 3))  # eq. (11): 1/(N−1) Σ (f_i − f̄)²
    assert res.error_of_mean == pytest.approx(math.sqrt(5 / 3) / 2)
    assert res.n_runs == 4


def test_mean_over_runs_profiles():
    rng = np.random.default_rng(0)
    prof = rng.normal(size=(6, 11))
    res = stats.mean_over_runs(prof)
    np.testing.assert_allclose(res.error_of_mean, prof.std(axis=0, ddof=1) / math.sqrt(6))


def test_error_of_mean_has_nominal_coverage():
    # For N = 5 Gaussian runs, |f̄ − μ| < t_{0.8413,4} σ/√N in 68.27% of repetitions; with 4000
    # repetitions the fraction must lie within 4 binomial standard deviations.
    from scipy.stats import t as student_t

    rng = np.random.default_rng(1)
    reps, n = 4000, 5
    k = student_t.ppf(0.5 + 0.6827 / 2, n - 1)
    data = rng.normal(3.0, 2.0, size=(reps, n))
    hits = 0
    for row in data:
        res = stats.mean_over_runs(row)
        hits += abs(res.mean - 3.0) < k * res.error_of_mean
    p = 0.6827
    assert abs(hits / reps - p) < 4 * math.sqrt(p * (1 - p) / reps)


# ----------------------------------------------------------------------------------------------
# blocking and autocorrelation time


@pytest.mark.parametrize("phi", [0.5, 0.9, 0.97])
@pytest.mark.parametrize("seed", range(3))
def test_blocking_recovers_ar1_error(phi, seed):
    # The blocking error must agree with the exact AR(1) error of the mean within 3 of its own
    # standard errors (error_err = error/√(2(n_k − 1))) plus the blocking bias, which for the chosen
    # block length B is about τ_exp/B relative in the variance (half that in the error).
    n = 2**17
    x = _ar1(np.random.default_rng(seed), n, phi)
    res = stats.blocking_analysis(x)
    assert res.converged
    truth = _ar1_error_of_mean(n, phi)
    tau_exp = -1 / math.log(phi)
    bias = 0.5 * tau_exp / res.block_sizes[res.level] * truth
    assert abs(res.error - truth) < 3 * res.error_err + bias
    tau_true = (1 + phi) / (2 * (1 - phi))
    assert abs(res.tau_int - tau_true) < 3 * res.tau_int_err + 2 * bias / truth * tau_true
    assert res.error > res.naive_error


def test_blocking_white_noise():
    n = 2**16
    x = np.random.default_rng(5).normal(size=n)
    res = stats.blocking_analysis(x)
    truth = 1 / math.sqrt(n)
    assert abs(res.error - truth) < 3 * res.error_err
    assert abs(res.tau_int - 0.5) < 3 * res.tau_int_err
    jon = stats.blocking_analysis(x, criterion="jonsson")
    assert abs(jon.error - truth) < 3 * jon.error_err


def test_blocking_flags_too_short_series():
    x = _ar1(np.random.default_rng(2), 256, 0.995)
    with pytest.warns(RuntimeWarning, match="no plateau"):
        res = stats.blocking_analysis(x)
    assert not res.converged


@pytest.mark.parametrize("phi", [0.0, 0.8, 0.95])
def test_autocorrelation_time_ar1(phi):
    # Sokal's windowed estimator; its standard error is √(2(2M+1)/N) τ.  Allow 3 of them plus the
    # truncation bias of the window, τ·φ^M/(1 − φ)·(1/τ) relative (the neglected tail Σ_{t>M} φ^t).
    n = 2**17
    x = _ar1(np.random.default_rng(7), n, phi)
    res = stats.autocorrelation_time(x)
    tau_true = (1 + phi) / (2 * (1 - phi))
    tail = phi ** (res.window + 1) / (1 - phi) if phi > 0 else 0.0
    assert abs(res.tau_int - tau_true) < 3 * res.tau_int_err + tail
    assert res.error_of_mean == pytest.approx(_ar1_error_of_mean(n, phi), rel=6 * res.tau_int_err / res.tau_int)


def test_mean_autocorrelation_time_of_runs_and_its_block():
    # four AR(1) runs of different length: the mean of their Sokal estimates is the true τ within the
    # error of a mean of four; runs too short or constant are left out, none usable gives NaN
    phi, rng = 0.9, np.random.default_rng(11)
    runs = [_ar1(rng, n, phi) for n in (2**14, 2**14, 2**15, 2**13)]
    tau_true = (1 + phi) / (2 * (1 - phi))
    each = [stats.autocorrelation_time(x) for x in runs]
    err = math.sqrt(sum(e.tau_int_err**2 for e in each)) / len(each)
    tau = stats.mean_autocorrelation_time(runs + [np.ones(100), np.arange(10.0)])
    assert tau == pytest.approx(np.mean([e.tau_int for e in each]), rel=1e-15)
    assert abs(tau - tau_true) < 3 * err
    assert math.isnan(stats.mean_autocorrelation_time([np.ones(100)]))
    # blocks of 2 τ: whole samples, at least one, one without a measured correlation
    assert stats.block_length(tau) == math.ceil(2 * tau)
    assert stats.block_length(0.2) == 1
    assert stats.block_length(math.nan) == 1
    assert stats.block_length(tau, n_samples=40) == 10 < math.ceil(2 * tau)  # four blocks at least


def test_inverse_sqrt_regime_of_blocking_errors_against_time():
    # the blocking error of growing prefixes of one long AR(1) series falls as t^-1/2 once the
    # prefixes span many τ_int, and not (too slowly) while they span few
    x = _ar1(np.random.default_rng(5), 2**16, 0.95)

    def slope(lengths):
        err = [stats.blocking_analysis(x[:n], warn=False).error for n in lengths]
        fit = np.polyfit(np.log(lengths), np.log(err), 1, cov=True)
        return fit[0][0], math.sqrt(fit[1][0, 0])

    assert stats.in_inverse_sqrt_regime(*slope([2**12, 2**13, 2**14, 2**15, 2**16]))
    assert not stats.in_inverse_sqrt_regime(-0.2, 0.02)
    assert stats.in_inverse_sqrt_regime(-0.6, 0.01) and not stats.in_inverse_sqrt_regime(-0.7, 0.05)


# ----------------------------------------------------------------------------------------------
# power laws


def _scaling_grid():
    a_over_r = np.repeat([0.2, 0.3, 0.4, 0.5], 4)
    re = np.tile([10.0, 20.0, 30.0, 40.0], 4)
    return a_over_r, re


def test_power_law_exact_data():
    a, re = _scaling_grid()
    y = 7.84 * a**-1.75 * re**-0.92
    fit = stats.fit_power_law(y, a, re)
    assert fit.prefactor == pytest.approx(7.84, rel=1e-10)
    np.testing.assert_allclose(fit.exponents, [-1.75, -0.92], rtol=1e-10)
    np.testing.assert_allclose(fit.predict(a, re), y, rtol=1e-10)


def test_power_law_errors_have_nominal_coverage():
    # b/R = 7.84 (a/R)^−1.75 Re^−0.92 with 4% log-normal errors: over 400 noisy repetitions each
    # parameter must lie within its 1σ error in 68.27% ± 4 binomial sd of the fits, and the mean χ²
    # must equal dof within 4 standard errors (√(2 dof/400)).
    a, re = _scaling_grid()
    truth = np.array([math.log(7.84), -1.75, -0.92])
    rel = 0.04
    rng = np.random.default_rng(3)
    reps = 400
    inside = np.zeros(3)
    chis = []
    for _ in range(reps):
        y = 7.84 * a**-1.75 * re**-0.92 * np.exp(rng.normal(0, rel, a.size))
        fit = stats.fit_power_law(y, a, re, y_err=rel * y)
        est = np.array([math.log(fit.prefactor), *fit.exponents])
        inside += np.abs(est - truth) < np.sqrt(np.diag(fit.covariance))
        chis.append(fit.chi2)
    p = 0.6827
    lo, hi = binom.ppf([3e-5, 1 - 3e-5], reps, p) / reps
    assert np.all((inside / reps >= lo) & (inside / reps <= hi))
    dof = a.size - 3
    assert abs(np.mean(chis) - dof) < 4 * math.sqrt(2 * dof / reps)


def test_power_law_unweighted_scale_from_residuals():
    a, re = _scaling_grid()
    rng = np.random.default_rng(4)
    y = 7.84 * a**-1.75 * re**-0.92 * np.exp(rng.normal(0, 0.03, a.size))
    fit = stats.fit_power_law(y, a, re)
    assert fit.scaled
    assert abs(fit.exponents[0] + 1.75) < 4 * fit.exponents_err[0]
    weighted = stats.fit_power_law(y, a, re, y_err=0.03 * y, absolute_sigma=False)
    np.testing.assert_allclose(weighted.covariance, fit.covariance, rtol=1e-8,
                               atol=1e-12 * np.abs(fit.covariance).max())


def test_power_law_fixed_exponent():
    # f_lift/(ρν²) = c Re² (a/R)^m with the Re² fixed: only c and m are fitted.
    a, re = _scaling_grid()
    rng = np.random.default_rng(6)
    y = 0.3 * re**2 * a**3.13 * np.exp(rng.normal(0, 0.05, a.size))
    fit = stats.fit_power_law(y, re, a, y_err=0.05 * y, fixed_exponents={0: 2.0})
    assert fit.exponents[0] == 2.0 and fit.exponents_err[0] == 0.0
    assert abs(fit.exponents[1] - 3.13) < 4 * fit.exponents_err[1]
    assert fit.covariance.shape == (2, 2)
    assert fit.dof == a.size - 2


# ----------------------------------------------------------------------------------------------
# equilibration detection


def test_equilibration_start_removes_an_initial_transient():
    """AR(1) (φ = 0.8) plus a relaxing offset 10 e^(−t/200): the mean of the whole series is biased by
    several standard errors; after dropping the detected start the bias is within the statistical error,
    and on the stationary series alone (almost) nothing is dropped."""
    n, phi, tau = 4000, 0.8, 200.0
    z_full, z_kept, starts, starts_stationary = [], [], [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        x = _ar1(rng, n, phi)
        starts_stationary.append(stats.equilibration_start(x).start)
        y = x + 10.0 * np.exp(-np.arange(n) / tau)
        eq = stats.equilibration_start(y)
        k = eq.start
        z_full.append(y.mean() / _ar1_error_of_mean(n, phi))          # true mean 0
        z_kept.append(y[k:].mean() / _ar1_error_of_mean(n - k, phi))
        starts.append(k)
        assert eq.n_effective == pytest.approx((n - k) / eq.inefficiency)
        assert eq.n_effective == pytest.approx(eq.n_effective_curve.max())
    assert min(z_full) > 3.0                       # the transient biases the plain mean
    assert max(abs(z) for z in z_kept) < 3.0       # the detected start removes the bias ...
    assert np.mean(z_kept) < 1.5                   # ... up to a fraction of the error on average
    assert min(starts) > 1.5 * tau and max(starts) <= n // 2
    assert np.median(starts_stationary) == 0 and max(starts_stationary) <= n // 10


# ----------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    "call, fragment",
    [
        (lambda: stats.mean_over_runs([]), "empty"),
        (lambda: stats.mean_over_runs([1.0]), "at least 2"),
        (lambda: stats.mean_over_runs([1.0, float("nan")]), "finite"),
        (lambda: stats.blocking_analysis(np.ones(100)), "equal"),
        (lambda: stats.blocking_analysis(np.arange(5.0)), "at least"),
        (lambda: stats.blocking_analysis(np.arange(100.0), criterion="guess"), "criterion"),
        (lambda: stats.autocorrelation_time([1.0, 2.0, np.inf] * 4), "finite"),
        (lambda: stats.fit_power_law([1.0, -2.0, 3.0], [1.0, 2.0, 3.0]), "positive"),
        (lambda: stats.fit_power_law([1.0, 2.0, 3.0], [1.0, 0.0, 3.0]), "positive"),
        (lambda: stats.fit_power_law([1.0, 2.0, 3.0], [1.0, 2.0]), "same length"),
        (lambda: stats.fit_power_law([1.0, 2.0], [1.0, 2.0]), "at least 3"),
        (lambda: stats.fit_power_law([1.0, 2.0, 3.0], [2.0, 2.0, 2.0]), "degenerate"),
        (lambda: stats.fit_power_law([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], y_err=[1, 0, 1]), "y_err"),
        (lambda: stats.equilibration_start(np.arange(40.0)), "at least 64"),
        (lambda: stats.equilibration_start(np.arange(100.0), max_fraction=1.0), "max_fraction"),
        (lambda: stats.equilibration_start(np.arange(100.0), candidates=1), "candidates"),
    ],
)
def test_bad_input_raises_clear_value_error(call, fragment):
    with pytest.raises(ValueError, match=fragment):
        call()


# ----------------------------------------------------------------------------------------------
# one curve as a multiple of another


def _lift_like(r):
    return 3.0 * r * (0.45 - r) / (0.75 - r)


def test_fit_scale_interval_covers_at_its_nominal_rate():
    # a lift-like curve at 5 radii and a quarter of it (Re halved), both noisy, errors of the
    # size the campaign has (the lower curve's relative errors large): the Δχ² = 1 interval holds the
    # true 1/4 in 68.3 % of 2000 fits (within 3 binomial σ), and the shape test rejects at its level
    rng = np.random.default_rng(3)
    r = np.array([0.15, 0.3, 0.4, 0.5, 0.6])
    x_true = _lift_like(r) * 4
    ex, ey = np.full(5, 0.15) + 0.1 * np.abs(x_true), np.full(5, 0.12)
    hits, rejected, n = 0, 0, 2000
    for _ in range(n):
        x = x_true + ex * rng.normal(size=5)
        y = 0.25 * x_true + ey * rng.normal(size=5)
        fit = stats.fit_scale(x, ex, y, ey)
        hits += fit.lower <= 0.25 <= fit.upper
        rejected += fit.p_value < 0.05
        assert fit.sigmas_from(fit.scale) == 0.0
    cover = 3 * math.sqrt(0.683 * 0.317 / n)
    assert abs(hits / n - 0.683) < cover
    assert abs(rejected / n - 0.05) < 3 * math.sqrt(0.05 * 0.95 / n)


def test_fit_scale_tells_a_wrong_scale_and_a_wrong_shape():
    r = np.linspace(0.1, 0.6, 6)
    x = _lift_like(r) * 4
    e = np.full(6, 0.02)
    exact = stats.fit_scale(x, e, 0.25 * x, e)
    assert exact.scale == pytest.approx(0.25, abs=1e-9) and exact.chi2 == pytest.approx(0.0, abs=1e-12)
    # the Δχ² = 1 bounds: χ² is 1 above the least there, and sigmas_from counts from the least
    for b in (exact.lower, exact.upper):
        assert exact.sigmas_from(b) == pytest.approx(1.0, rel=1e-6)
    assert exact.sigmas_from(0.5) > 10
    # another shape (a constant offset): no scale fits
    assert stats.fit_scale(x, e, 0.25 * x + 0.3, e).p_value < 1e-6


def test_fit_scale_unbounded_when_the_reference_is_noise_and_refuses_bad_input():
    fit = stats.fit_scale([0.01, -0.02], [1.0, 1.0], [0.3, 0.2], [0.1, 0.1])
    assert math.isinf(fit.upper) or math.isinf(fit.lower)
    assert math.isinf(fit.error)
    with pytest.raises(ValueError, match="same length"):
        stats.fit_scale([1.0, 2.0], [0.1], [1.0, 2.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="y_err > 0"):
        stats.fit_scale([1.0], [0.1], [1.0], [0.0])
    with pytest.raises(ValueError, match="zero everywhere"):
        stats.fit_scale([0.0, 0.0], [0.1, 0.1], [1.0, 2.0], [0.1, 0.1])


def test_fit_power_profile_covers_where_the_relative_errors_are_large():
    # three sphere sizes with the campaign's errors (the smallest lift about 1 σ): the Δχ² = 1
    # interval of m holds the true 3.13 in 68.3 % of 1000 fits (3 binomial σ), though a fit in
    # logarithms would need y > 0 and its first-order σ misstates so skewed an interval
    rng = np.random.default_rng(1)
    x, m0 = np.array([0.3, 0.4, 0.5]), 3.13
    y_true = 0.16 * (x / 0.3) ** m0
    ey = np.array([0.13, 0.27, 0.41])
    n, hits = 1000, 0
    for _ in range(n):
        fit = stats.fit_power_profile(x, y_true + ey * rng.normal(size=3), ey)
        hits += fit.lower <= m0 <= fit.upper
    assert abs(hits / n - 0.683) < 3 * math.sqrt(0.683 * 0.317 / n)


def test_fit_power_profile_matches_the_log_fit_for_precise_data_and_signs_its_distances():
    x = np.array([0.2, 0.3, 0.4, 0.5])
    y = 2.0 * x**3.13
    ey = 1e-4 * y
    fit = stats.fit_power_profile(x, y, ey)
    assert fit.exponent == pytest.approx(3.13, abs=1e-6) and fit.prefactor == pytest.approx(2.0, rel=1e-5)
    log = stats.fit_power_law(y, x, y_err=ey, absolute_sigma=True)
    assert fit.error == pytest.approx(log.exponents_err[0], rel=1e-3)   # σ/y small: the two agree
    assert fit.sigmas_from(fit.lower) == pytest.approx(1.0, rel=1e-6)
    assert fit.sigmas_from(fit.upper) == pytest.approx(-1.0, rel=1e-6)
    assert fit.sigmas_from(4.0) < -100 and fit.chi2 == pytest.approx(0.0, abs=1e-9) and fit.dof == 2


def test_fit_power_profile_unbounded_and_bad_input():
    # a lift consistent with zero at every size: m is not bounded above
    fit = stats.fit_power_profile([0.3, 0.4, 0.5], [0.01, -0.02, 0.03], [0.2, 0.2, 0.2])
    assert math.isinf(fit.error)
    with pytest.raises(ValueError, match="two distinct"):
        stats.fit_power_profile([0.3, 0.3], [1.0, 1.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="x must be > 0"):
        stats.fit_power_profile([0.0, 0.3], [1.0, 1.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="y_err must be > 0"):
        stats.fit_power_profile([0.2, 0.3], [1.0, 1.0], [0.1, 0.0])


def test_the_correlation_score_of_independent_correlated_series_is_standard_normal():
    """Pairs of independent AR(1) series (φ = 0.5, τ_int = 1.5): the Fisher scores with n/(2 τ_int)
    effective pairs have mean 0 and at most unit spread (n_eff bounds Bartlett's variance from below:
    for two equal AR(1) series Σ ρ² = (1 + φ²)/(1 − φ²) = 1.67 < 2 τ_int = 3); a shared component
    (r = 0.5) scores far beyond 2."""
    from mpcflow.stats import correlation_score

    rng = np.random.default_rng(5)
    scores = np.array([correlation_score(_ar1(rng, 400, 0.5), _ar1(rng, 400, 0.5))[1] for _ in range(400)])
    assert abs(scores.mean()) < 3 / math.sqrt(scores.size)
    # the spread: √(1.67 / 3) ≈ 0.75 of a unit normal, and not above 1 (within its 3.5 % error × 3)
    assert 0.6 < scores.std(ddof=1) < 1.1
    common = _ar1(rng, 400, 0.5)
    r, z = correlation_score(common + _ar1(rng, 400, 0.5), common + _ar1(rng, 400, 0.5))
    assert r == pytest.approx(0.5, abs=0.15) and z > 4
    with pytest.raises(ValueError, match="equally long"):
        correlation_score(np.arange(20.0), np.arange(21.0))
