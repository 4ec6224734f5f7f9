"""Tests of mpcflow.boltzmann: potential, Boltzmann P(r), errors, Langevin dynamics, comparison.

Analytic model: f(r) = k r (1 - r/r_eq) - A/(c - r) + A/c with c = r_wall + ε, a lift force that
points outwards near the axis, has one stable zero and diverges (at r = c, just beyond the wall)
near the wall, as in the paper's Fig. 9. Units: M = kBT = 1 unless stated.
"""

import math
import warnings

import numpy as np
import pytest
from scipy import integrate, stats

from mpcflow.boltzmann import (
    BoltzmannDistribution,
    CrossSectionLangevin,
    LiftForceInterpolant,
    LiftForceTable,
    accessible_radius,
    annulus_test,
    boltzmann_distribution,
    boltzmann_uncertainty,
    colloid_mass,
    compare_with_density,
    compare_with_samples,
    initial_positions_at_radius,
    integrated_autocorrelation_time,
    overdamped_mean_first_passage_time,
    plot_boltzmann_comparison,
    stokes_friction,
)

K, R_EQ, A_WALL, EPS, R_WALL = 50.0, 0.6, 0.5, 0.05, 1.0
C_POLE = R_WALL + EPS


def force_exact(r):
    return K * r * (1.0 - r / R_EQ) - A_WALL / (C_POLE - r) + A_WALL / C_POLE


def force_second_derivative(r):
    return -2.0 * K / R_EQ - 2.0 * A_WALL / (C_POLE - r) ** 3


def potential_exact(r):
    return -(K * r**2 / 2 - K * r**3 / (3 * R_EQ) - A_WALL * np.log(C_POLE / (C_POLE - r)) + A_WALL * r / C_POLE)


def table_with(n_intervals, sigma=0.0):
    r = np.linspace(0.0, R_WALL, n_intervals + 1)
    return LiftForceTable(r, force_exact(r), np.full(r.size, sigma))


def exact_log_normalization(kBT):
    r_star = optimize_root()
    value, _ = integrate.quad(
        lambda r: np.exp(-(potential_exact(r) - potential_exact(r_star)) / kBT) * 2 * np.pi * r,
        0.0, R_WALL, points=[r_star], limit=400, epsabs=0, epsrel=1e-13,
    )
    return math.log(value) - potential_exact(r_star) / kBT


def optimize_root():
    from scipy.optimize import brentq

    return brentq(force_exact, 0.3, 0.9, xtol=1e-15)


# ------------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "r, f, sigma, match",
    [
        ([0.0, 0.5, 0.4, 1.0], [0, 1, 2, 3], None, "unsorted"),
        ([0.0, 0.5, 0.5, 1.0], [0, 1, 2, 3], None, "duplicate"),
        ([0.1, 0.5, 1.0], [0, 1, 2], None, r"start at r = 0.*0\.1"),
        ([0.0, np.nan, 1.0], [0, 1, 2], None, r"r\[1\]"),
        ([0.0, 0.5, 1.0], [0, np.nan, 2], None, r"f\[1\]"),
        ([0.0, 0.5, 1.0], [0, np.inf, 2], None, r"f\[1\]"),
        ([0.0, 0.5, 1.0], [0, 1, 2], [0.1, -0.1, 0.1], r"sigma\[1\] = -0\.1"),
        ([0.0, 0.5, 1.0], [0, 1, 2], [0.1, np.nan, 0.1], r"sigma\[1\]"),
        ([0.0, 0.5, 1.0], [0, 1], None, "same length"),
        ([0.0], [0.0], None, "at least 2"),
        ([[0.0, 1.0]], [[0.0, 1.0]], None, "one-dimensional"),
    ],
)
def test_bad_tables_raise_clear_errors(r, f, sigma, match):
    with pytest.raises(ValueError, match=match):
        LiftForceTable(r, f, sigma)


def test_bad_physical_parameters_raise():
    table = table_with(10)
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="kBT"):
            boltzmann_distribution(table, bad, R_WALL)
        with pytest.raises(ValueError, match="r_wall"):
            boltzmann_distribution(table, 1.0, bad)
        for name in ("mass", "friction", "kBT", "dt"):
            kwargs = dict(mass=1.0, friction=1.0, kBT=1.0, r_wall=R_WALL, dt=1e-3)
            kwargs[name] = bad
            with pytest.raises(ValueError, match=name):
                CrossSectionLangevin(table.with_zero_axis_force(), **kwargs)
    with pytest.raises(ValueError, match=r"R - a must be > 0.*R = 1\.0, a = 1\.0"):
        accessible_radius(1.0, 1.0)
    with pytest.raises(ValueError, match="colloid_radius"):
        accessible_radius(1.0, -0.1)
    assert accessible_radius(25.0, 5.0) == 20.0
    with pytest.raises(ValueError, match="beyond the accessible radius"):
        boltzmann_distribution(table, 1.0, 0.9)
    with pytest.raises(ValueError, match="method"):
        boltzmann_distribution(table, 1.0, R_WALL, method="spline")
    with pytest.raises(ValueError, match="f\\(0\\) must vanish"):
        CrossSectionLangevin(LiftForceTable([0, 1], [1, 0]), mass=1, friction=1, kBT=1, r_wall=1, dt=0.01)


def test_mass_and_stokes_friction():
    assert colloid_mass(10.0, 5.0) == pytest.approx(4 / 3 * math.pi * 125 * 10)
    assert stokes_friction(10.0, 0.42, 5.0) == pytest.approx(6 * math.pi * 10 * 0.42 * 5)
    with pytest.raises(ValueError, match="kinematic_viscosity"):
        stokes_friction(10.0, 0.0, 5.0)


# ------------------------------------------------------------------------------------------------
# Potential and its interpolation accuracy
# ------------------------------------------------------------------------------------------------


def test_linear_interpolation_is_the_trapezoid_rule():
    # for f with constant f'' the trapezoid error per interval is exactly -f'' h³/12
    r = np.array([0.0, 0.1, 0.25, 0.5, 0.8])
    curvature = -3.0
    f = 2.0 + 0.5 * r + 0.5 * curvature * r**2
    lift = LiftForceInterpolant(LiftForceTable(r, f), r_wall=0.8, method="linear")
    exact = -(2.0 * r + 0.25 * r**2 + curvature * r**3 / 6)
    trapezoid_error = np.concatenate([[0.0], np.cumsum(curvature * np.diff(r) ** 3 / 12)])
    # U_lin - U = ∫f - T = -(Σ f'' h³/12)
    np.testing.assert_allclose(lift.potential(r), exact - trapezoid_error, rtol=0, atol=1e-14)
    # a linear force is reproduced exactly by every method
    for method in ("linear", "pchip", "cubic"):
        lift = LiftForceInterpolant(LiftForceTable(r, 1.0 - 2.0 * r), 1.0, method)
        x = np.linspace(0, 1.0, 57)  # includes the linear continuation beyond r = 0.8
        np.testing.assert_allclose(lift.potential(x), -(x - x**2), atol=1e-13)
        np.testing.assert_allclose(lift.force(x), 1.0 - 2.0 * x, atol=1e-13)


def test_linear_continuation_to_the_wall():
    r = np.array([0.0, 0.5, 1.0])
    lift = LiftForceInterpolant(LiftForceTable(r, [0.0, 1.0, -2.0]), r_wall=1.5, method="linear")
    np.testing.assert_allclose(lift.force([1.25, 1.5]), [-3.5, -5.0])
    assert lift.max_stiffness() == pytest.approx(6.0)


def linear_error_bound(r_nodes, x):
    """Rigorous bound of |U_lin - U| at x: Σ h³/12 max|f''| over full intervals + h³/8 max|f''|."""
    h = np.diff(r_nodes)
    per_interval = np.array(
        [np.max(np.abs(force_second_derivative(np.linspace(a, b, 50)))) for a, b in zip(r_nodes[:-1], r_nodes[1:])]
    )
    cumulative = np.concatenate([[0.0], np.cumsum(h**3 / 12 * per_interval)])
    index = np.clip(np.searchsorted(r_nodes, x, side="right") - 1, 0, h.size - 1)
    return cumulative[index] + h[index] ** 3 / 8 * per_interval[index]


def convergence_orders(method, sizes, quantity):
    x = np.linspace(0.0, R_WALL, 4001)
    errors = []
    for n in sizes:
        lift = LiftForceInterpolant(table_with(n), R_WALL, method)
        if quantity == "U":
            errors.append(np.max(np.abs(lift.potential(x) - potential_exact(x))))
        else:
            dist = BoltzmannDistribution(lift, 1.0)
            exact = -potential_exact(x) - exact_log_normalization(1.0)
            errors.append(np.max(np.abs(dist.log_pdf(x) - exact)))
    errors = np.array(errors)
    return errors, np.log2(errors[:-1] / errors[1:])


def test_potential_within_the_linear_interpolation_bound():
    for n in (10, 40, 160):
        table = table_with(n)
        lift = LiftForceInterpolant(table, R_WALL, "linear")
        x = np.linspace(0.0, R_WALL, 3001)
        error = np.abs(lift.potential(x) - potential_exact(x))
        assert np.all(error <= linear_error_bound(table.r, x) * (1 + 1e-9) + 1e-14)
        # P(r) then satisfies |log P_lin - log P| <= 2 max|ΔU| / kBT (U and the normalisation)
        dist = BoltzmannDistribution(lift, 1.0)
        log_p_error = np.abs(dist.log_pdf(x) - (-potential_exact(x) - exact_log_normalization(1.0)))
        assert np.max(log_p_error) <= 2.0 * np.max(linear_error_bound(table.r, x))


@pytest.mark.parametrize(
    "method, quantity, expected_order, tolerance",
    [
        ("linear", "U", 2.0, 0.1),   # trapezoid rule: O(h²)
        ("linear", "P", 2.0, 0.1),
        ("pchip", "U", 3.0, None),   # Hermite cubic with O(h²) slopes: at least O(h³)
        ("cubic", "U", 4.0, None),   # cubic spline: O(h⁴)
    ],
)
def test_error_shrinks_at_the_expected_order(method, quantity, expected_order, tolerance):
    errors, orders = convergence_orders(method, [20, 40, 80, 160, 320], quantity)
    assert np.all(np.diff(errors) < 0)
    asymptotic = orders[-2:]
    if tolerance is None:  # the smooth methods are still pre-asymptotic: require at least the order
        assert np.all(asymptotic >= expected_order - 0.2), orders
    else:
        np.testing.assert_allclose(asymptotic, expected_order, atol=tolerance)


# ------------------------------------------------------------------------------------------------
# Error propagation
# ------------------------------------------------------------------------------------------------


def test_potential_error_of_linear_interpolation_is_exact():
    rng = np.random.default_rng(4)
    r = np.sort(np.concatenate([[0.0], rng.uniform(0, 1, 7)]))
    sigma = rng.uniform(0.1, 0.5, r.size)
    lift = LiftForceInterpolant(LiftForceTable(r, rng.normal(size=r.size), sigma), 1.0, "linear")
    h = np.diff(r)
    # U(r_j) = -Σ_{k<j} h_k (f_k + f_k+1)/2: weights of f_k at node j
    weights = np.zeros((r.size, r.size))
    for j in range(1, r.size):
        weights[j] = weights[j - 1]
        weights[j, j - 1] -= h[j - 1] / 2
        weights[j, j] -= h[j - 1] / 2
    np.testing.assert_allclose(lift.potential_jacobian(r), weights, atol=1e-14)
    np.testing.assert_allclose(lift.potential_covariance(r), (weights * sigma**2) @ weights.T, atol=1e-14)
    np.testing.assert_allclose(lift.potential_error(r), np.sqrt(np.sum((weights * sigma) ** 2, axis=1)), atol=1e-14)


@pytest.mark.parametrize("method", ["pchip", "cubic"])
def test_linearised_potential_error_matches_sampling(method):
    table = table_with(12, sigma=0.05)
    lift = LiftForceInterpolant(table, R_WALL, method)
    x = np.array([0.2, 0.5, 0.8, 1.0])
    predicted = lift.potential_error(x)
    rng = np.random.default_rng(11)
    n = 2000
    samples = np.array([LiftForceInterpolant(table.perturbed(rng), R_WALL, method).potential(x) for _ in range(n)])
    measured = samples.std(axis=0, ddof=1)
    # relative standard error of a sample standard deviation: 1/sqrt(2(n-1)); 4 sigma
    np.testing.assert_allclose(measured, predicted, rtol=4 / math.sqrt(2 * (n - 1)))


def test_a_peak_on_the_axis_has_the_width_of_the_kde_route():
    """f = -k r: P per unit area is a Gaussian centred on the axis, even in r, so its FWHM is
    2 r₊½ (the convention of kde.peak_features, which gives the same on the tabulated curve)."""
    from mpcflow.kde import peak_features

    k, kBT = 40.0, 0.2
    r = np.linspace(0.0, 1.0, 11)
    dist = boltzmann_distribution(LiftForceTable(r, -k * r), kBT, 1.0)
    r_plus = math.sqrt(2 * math.log(2) * kBT / k)
    assert dist.r_max == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(dist.peak.r_minus_half)
    assert dist.peak.r_plus_half == pytest.approx(r_plus, abs=1e-10)
    assert dist.fwhm == pytest.approx(2 * r_plus, abs=1e-10)
    grid = np.linspace(0.0, 1.0, 4001)
    sampled = peak_features(grid, dist.pdf(grid))
    assert sampled.b == pytest.approx(dist.fwhm, rel=1e-3)
    assert sampled.P_max == pytest.approx(dist.peak.P_max, rel=1e-6)


def test_peak_position_and_width_are_exact_for_a_linear_force():
    # f = -k (r - r0): P is exactly Gaussian about r0 per unit area
    k, r0, kBT = 40.0, 0.55, 0.2
    r = np.linspace(0.0, 1.0, 11)
    dist = boltzmann_distribution(LiftForceTable(r, -k * (r - r0)), kBT, 1.0)
    assert dist.r_max == pytest.approx(r0, abs=1e-12)
    half_width = math.sqrt(2 * math.log(2) * kBT / k)
    assert dist.peak.r_minus_half == pytest.approx(r0 - half_width, abs=1e-10)
    assert dist.fwhm == pytest.approx(2 * half_width, abs=1e-10)
    assert float(dist.cdf(1.0)) == pytest.approx(1.0, abs=1e-14)


def test_peak_errors_by_sampling_match_the_delta_method():
    k, r0, kBT, sigma = 40.0, 0.55, 0.2, 0.05
    r = np.linspace(0.0, 1.0, 11)
    table = LiftForceTable(r, -k * (r - r0), np.full(r.size, sigma))
    n = 400
    result = boltzmann_uncertainty(table, kBT, 1.0, n_samples=n, rng=3)
    # zero crossing between r_a = 0.5 and r_b = 0.6: r* = r_a + h f_a / (f_a - f_b)
    f_a, f_b, h = k * 0.05, -k * 0.05, 0.1
    gradient = np.array([-h * f_b, h * f_a]) / (f_a - f_b) ** 2
    expected = sigma * np.linalg.norm(gradient)
    assert result.r_max == pytest.approx(r0, abs=1e-12)
    assert result.r_max_error == pytest.approx(expected, rel=4 / math.sqrt(2 * (n - 1)) + 0.02)
    assert np.isfinite(result.fwhm_error) and result.fwhm_error > 0
    assert np.all(result.potential_error >= 0) and result.potential_error[0] == 0.0
    assert result.pdf_error.shape == result.r_eval.shape


# ------------------------------------------------------------------------------------------------
# Normalisation and tiny kBT
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kBT", [3.0, 1.0, 1e-3, 1e-8, 1e-10])
def test_normalisation_is_stable_for_any_temperature(kBT):
    # below kBT ~ 1e-10 |U| the rounding of U (~1e-16 |U|) becomes visible in log P = -U/kBT
    table = table_with(40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dist = boltzmann_distribution(table, kBT, R_WALL)
        peak = dist.peak
    assert np.isfinite(dist.log_normalization)
    assert np.all(np.isfinite(dist.log_pdf_grid))
    # independent normalisation check by adaptive quadrature around the peak
    slope = abs(float(dist.lift.force_derivative(peak.r_max)))
    width = math.sqrt(kBT / slope)
    lo, hi = max(0.0, peak.r_max - 40 * width), min(R_WALL, peak.r_max + 40 * width)
    x = np.linspace(lo, hi, 400001)
    total = integrate.simpson(dist.radial_pdf(x), x=x)
    # quadrature accuracy plus the rounding of -U/kBT (a few ulp of |U|, divided by kBT)
    rounding = 20 * np.finfo(float).eps * abs(float(dist.lift.potential(peak.r_max))) / kBT
    assert total == pytest.approx(1.0, rel=1e-6 + rounding)
    if kBT <= 1e-3:
        # the peak lies inside one interval, where U is exactly quadratic: a Gaussian FWHM
        assert peak.b == pytest.approx(2 * math.sqrt(2 * math.log(2) * kBT / slope), rel=1e-7 + rounding)


def test_boltzmann_sampling_reproduces_the_distribution():
    dist = boltzmann_distribution(table_with(40), 1.0, R_WALL)
    radii = dist.sample_radii(20000, rng=5)
    assert stats.kstest(radii, dist.cdf).pvalue > 1e-3
    positions = dist.sample_positions(10, rng=6)
    assert positions.shape == (10, 2)
    assert dist.mean_radius() == pytest.approx(
        integrate.quad(lambda x: x * float(dist.radial_pdf(x)), 0, R_WALL, limit=200)[0], rel=1e-5
    )


# ------------------------------------------------------------------------------------------------
# Langevin dynamics
# ------------------------------------------------------------------------------------------------


def test_baoab_stability_limit_is_two_over_omega_for_any_friction():
    """Spectral radius of the mean BAOAB propagator for the force -k x: < 1 iff ω dt < 2."""
    for friction in (1e-3, 1.0, 1e3):
        for omega_dt in (0.5, 1.9, 1.999, 2.001, 2.2):
            dt = omega_dt  # ω = 1 (k = M = 1)
            c = math.exp(-friction * dt)
            kick = np.array([[1, 0], [-dt / 2, 1]])
            drift = np.array([[1, dt / 2], [0, 1]])
            damp = np.diag([1.0, c])
            radius = np.max(np.abs(np.linalg.eigvals(kick @ drift @ damp @ drift @ kick)))
            assert (radius < 1.0) == (omega_dt < 2.0), (friction, omega_dt, radius)


def harmonic_table(k, r_wall, n=5):
    r = np.linspace(0.0, r_wall, n)
    return LiftForceTable(r, -k * r)


def test_stability_criterion_and_harmonic_sampling_at_the_limit():
    k, mass = 4.0, 2.0
    dt_limit = 2 * math.sqrt(mass / k)
    # near ω dt = 2 the transient amplification of the (continuous-Maxwellian) initial state is
    # ~ 1/(1 - (ω dt/2)²) = 25 in energy: keep the wall out of reach (2000 thermal lengths)
    r_wall = 1000.0
    table = harmonic_table(k, r_wall)
    for friction in (0.05, 50.0):
        with pytest.raises(ValueError, match=r"dt = .* beyond the stable range"):
            CrossSectionLangevin(table, mass=mass, friction=friction, kBT=1.0, r_wall=r_wall, dt=1.001 * dt_limit)
        langevin = CrossSectionLangevin(table, mass=mass, friction=friction, kBT=1.0, r_wall=r_wall, dt=0.98 * dt_limit)
        assert langevin.dt_max == pytest.approx(dt_limit)
        n = 4000
        run = langevin.run(300, np.zeros((n, 2)), rng=7, save_every=100)
        assert np.all(np.isfinite(run.positions)) and run.wall_reflections == 0
        # BAOAB samples the harmonic position exactly at any stable dt: var x = kBT/k per component
        x = run.positions[-1].ravel()
        v = run.velocities[-1].ravel()
        tolerance = 4 * math.sqrt(2 / (x.size - 1))
        assert x.var() * k == pytest.approx(1.0, abs=tolerance)
        assert v.var() * mass == pytest.approx(1.0, abs=tolerance)


@pytest.mark.parametrize("friction_over_omega", [0.05, 2.0, 50.0])
def test_langevin_histogram_is_boltzmann_and_velocities_maxwellian(friction_over_omega):
    """From underdamped to overdamped; independent trajectories (final states) avoid correlations."""
    table = table_with(40).with_zero_axis_force()
    mass, kBT, dt = 1.0, 1.0, 0.01
    omega = math.sqrt(K / mass)  # curvature of U at the stable zero is about K
    friction = friction_over_omega * omega * mass
    langevin = CrossSectionLangevin(table, mass=mass, friction=friction, kBT=kBT, r_wall=R_WALL, dt=dt)
    # relaxation time of the Langevin equation: M/ξ (underdamped), ξ/k (overdamped); for ξ dt/M > 2
    # BAOAB relaxes faster (effective friction 2M/dt < ξ), so ξ/k is conservative
    relaxation_steps = max(mass / friction, friction / K) / dt
    n_steps = int(10 * relaxation_steps)
    n_traj = 6000
    run = langevin.run(n_steps, initial_positions_at_radius(0.3, n_traj, rng=1), rng=2, save_every=n_steps)
    radii = run.radii()[-1]
    assert np.all(radii <= R_WALL)
    dist = langevin.boltzmann()
    # chi-squared on 20 bins of equal Boltzmann probability
    edges = np.interp(np.linspace(0, 1, 21), dist.cdf(dist.r_grid), dist.r_grid)
    edges[0], edges[-1] = 0.0, R_WALL
    observed = np.histogram(radii, bins=edges)[0]
    expected = dist.bin_probabilities(edges) * n_traj
    assert stats.chisquare(observed, expected * observed.sum() / expected.sum()).pvalue > 1e-3
    assert stats.kstest(radii, dist.cdf).pvalue > 1e-3
    v = run.velocities[-1].ravel() / math.sqrt(kBT / mass)
    assert v.var() == pytest.approx(1.0, abs=4 * math.sqrt(2 / (v.size - 1)))
    assert stats.kstest(v, "norm").pvalue > 1e-3


def test_diverging_wall_force_at_the_stability_limit():
    eps = 0.01  # pole 0.01 beyond the wall: f(r_wall) = -50, f'(r_wall) = -5000
    r = np.concatenate([np.linspace(0, 0.9, 10), np.linspace(0.92, 1.0, 5)])
    f = K * r * (1 - r / R_EQ) - A_WALL / (1.0 + eps - r) + A_WALL / (1.0 + eps)
    table = LiftForceTable(r, f)
    probe = CrossSectionLangevin(table, mass=1.0, friction=1.0, kBT=1.0, r_wall=1.0, dt=1e-4)
    for friction in (0.1, 100.0):
        langevin = CrossSectionLangevin(table, mass=1.0, friction=friction, kBT=1.0, r_wall=1.0, dt=0.99 * probe.dt_max)
        n = 2000
        x0 = initial_positions_at_radius(0.99, n, rng=3)
        v0 = 30.0 * x0 / 0.99  # hurled at the wall with 30 thermal velocities
        run = langevin.run(400, x0, v0=v0, rng=4, save_every=10)
        assert np.all(np.isfinite(run.positions)) and np.all(np.isfinite(run.velocities))
        assert np.all(run.radii() <= 1.0 * (1 + 1e-12))
        assert run.wall_reflections >= n
    with pytest.raises(ValueError, match="stable range"):
        CrossSectionLangevin(table, mass=1.0, friction=1.0, kBT=1.0, r_wall=1.0, dt=1.01 * probe.dt_max)


def test_tiny_temperature_gives_a_delta_like_annulus():
    kBT = 1e-8
    table = table_with(40).with_zero_axis_force()
    langevin = CrossSectionLangevin(table, mass=1.0, friction=14.0, kBT=kBT, r_wall=R_WALL, dt=0.01)
    n = 2000
    run = langevin.run(2000, initial_positions_at_radius(0.3, n, rng=8), rng=9, save_every=2000)
    radii = run.radii()[-1]
    assert np.all(np.isfinite(radii))
    dist = langevin.boltzmann()
    width = math.sqrt(kBT / abs(float(dist.lift.force_derivative(dist.r_max))))
    assert np.mean(radii) == pytest.approx(dist.mean_radius(), abs=4 * width / math.sqrt(n))
    assert np.std(radii) == pytest.approx(width, rel=4 / math.sqrt(2 * n))


def test_overdamped_first_passage_time_matches_smoluchowski():
    table = table_with(40).with_zero_axis_force()
    friction, mass, dt = 200.0, 1.0, 0.002
    langevin = CrossSectionLangevin(table, mass=mass, friction=friction, kBT=1.0, r_wall=R_WALL, dt=dt)
    dist = langevin.boltzmann()
    annulus = (dist.peak.r_minus_half, dist.peak.r_plus_half)
    r_start = 0.1
    result = langevin.first_passage_times(initial_positions_at_radius(r_start, 1000, rng=10), annulus, t_max=200.0, rng=11)
    assert result.reached_fraction == 1.0
    expected = overdamped_mean_first_passage_time(dist, friction, r_start, annulus[0])
    # statistics + inertial lag (~ M/ξ) + discrete monitoring: the path moves ~ sqrt(kBT/M) dt per
    # step, an overshoot crossed at the drift speed |f(r_target)|/ξ
    overshoot = math.sqrt(1.0 / mass) * dt / (abs(float(dist.lift.force(annulus[0]))) / friction)
    tolerance = 4 * result.standard_error + mass / friction + overshoot
    assert abs(result.mean - expected) <= tolerance, (result.mean, expected, result.standard_error)
    # starting inside: time zero
    inside = langevin.first_passage_times(initial_positions_at_radius(dist.r_max, 3, rng=1), annulus, t_max=1.0)
    assert np.all(inside.times == 0.0)


def test_autocorrelation_time_of_an_ar1_process():
    rng = np.random.default_rng(12)
    phi, n = 0.9, 200000
    noise = rng.standard_normal(n)
    series = np.empty(n)
    series[0] = noise[0]
    for i in range(1, n):
        series[i] = phi * series[i - 1] + noise[i]
    expected = 0.5 + phi / (1 - phi)  # 1/2 + Σ φ^t
    assert integrated_autocorrelation_time(series) == pytest.approx(expected, rel=0.1)


# ------------------------------------------------------------------------------------------------
# Comparison and plot
# ------------------------------------------------------------------------------------------------


def test_comparison_with_samples_from_the_model_is_within_noise():
    dist = boltzmann_distribution(table_with(40), 1.0, R_WALL)
    radii = dist.sample_radii(20000, rng=13)
    same = compare_with_samples(dist, radii, n_bootstrap=100, rng=14)
    assert same.l1 <= same.l1_null_mean + 4 * same.l1_null_std
    assert same.overlap == pytest.approx(1 - same.l1 / 2, abs=1e-12)
    assert 0 < same.l1_error < 0.05 and 0 < same.overlap_error < 0.05
    hotter = boltzmann_distribution(table_with(40), 2.0, R_WALL)
    other = compare_with_samples(dist, hotter.sample_radii(20000, rng=15), n_bootstrap=50, rng=16)
    assert other.l1 > other.l1_null_mean + 10 * other.l1_null_std
    propagated = compare_with_samples(
        boltzmann_distribution(table_with(40, sigma=0.5), 1.0, R_WALL), radii, n_bootstrap=30,
        propagate_force_errors=True, rng=17,
    )
    assert propagated.l1_error > same.l1_error


def langevin_runs(kBT, n_runs, length, seed, friction=20.0):
    """Radii of ``n_runs`` Langevin runs (eq. 13, M = 1) in the analytic force at temperature kBT,
    started from their own stationary distribution, one sample every 8 steps (τ_int ≈ 19 samples)."""
    langevin = CrossSectionLangevin(table_with(40).with_zero_axis_force(), mass=1.0, friction=friction,
                                    kBT=kBT, r_wall=R_WALL, dt=0.005)
    rng = np.random.default_rng(seed)
    radii = langevin.run((length - 1) * 8, langevin.boltzmann().sample_positions(n_runs, rng), rng=rng,
                         save_every=8).radii()
    return [radii[:, j] for j in range(n_runs)]


def model_run_comparison(dist, runs, rng, n_null=100):
    from mpcflow.stats import autocorrelation_time

    tau = float(np.mean([autocorrelation_time(x).tau_int for x in runs]))
    comparison = compare_with_samples(dist, np.concatenate(runs), tau_int=tau, run_lengths=[x.size for x in runs],
                                      n_null=n_null, n_bootstrap=20, rng=rng)
    return comparison, tau


def test_model_runs_give_the_noise_of_correlated_runs():
    """Runs of inertial Langevin dynamics (M/ξ = 0.05 against τ ≈ 0.15 time units) agree with
    their own Boltzmann P(r); the model runs reach their τ_int; too short runs cannot tell."""
    dist = boltzmann_distribution(table_with(40).with_zero_axis_force(), 1.0, R_WALL)
    same, tau = model_run_comparison(dist, langevin_runs(1.0, 2, 400, seed=3), rng=4)
    assert same.null_kind == "model runs"
    # Sokal's error of one run's τ_int is ~100 % here: calibrated on 1024 runs (~3 %), checked on 200
    # sets of 2 (~5 %): 3 σ ≈ 15 %
    assert same.tau_model == pytest.approx(tau, rel=0.15)
    assert same.power() >= 0.8 and same.verdict() == "agree"
    assert 0.0 < same.p_value() <= 1.0 and same.threshold() > same.l1_null_mean
    # a much hotter sphere (kBT × 4: the P(r) twice as wide) is told apart
    hot, _ = model_run_comparison(dist, langevin_runs(4.0, 2, 400, seed=5), rng=6)
    assert hot.verdict() == "disagree" and hot.p_value() < 0.05
    # runs shorter than τ_int: the test would not even tell no focusing, and says so
    short, _ = model_run_comparison(dist, langevin_runs(1.0, 2, 16, seed=7), rng=8)
    assert short.power() < 0.8 and short.verdict() == "cannot tell"


def test_model_run_comparison_refuses_bad_input():
    dist = boltzmann_distribution(table_with(40), 1.0, R_WALL)
    radii = dist.sample_radii(100, rng=1)
    with pytest.raises(ValueError, match="run_lengths"):
        compare_with_samples(dist, radii, tau_int=5.0, run_lengths=[60, 30])
    with pytest.raises(ValueError, match="tau_int"):
        compare_with_samples(dist, radii, tau_int=-1.0)
    with pytest.raises(ValueError, match="n_null"):
        compare_with_samples(dist, radii, n_null=5)
    off_axis = boltzmann_distribution(LiftForceTable([0.0, 0.5, 1.0], [0.3, 0.0, -1.0]), 1.0, R_WALL)
    with pytest.raises(ValueError, match=r"f\(0\) = 0"):
        compare_with_samples(off_axis, radii, tau_int=5.0)


def free_langevin_runs(n_runs, length, seed):
    """Radii of Langevin runs with no lift at all (uniform over the disc, no focusing)."""
    langevin = CrossSectionLangevin(LiftForceTable([0.0, R_WALL], [0.0, 0.0]), mass=1.0, friction=20.0,
                                    kBT=1.0, r_wall=R_WALL, dt=0.005)
    rng = np.random.default_rng(seed)
    radius, angle = R_WALL * np.sqrt(rng.random(n_runs)), rng.uniform(0, 2 * np.pi, n_runs)
    x0 = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    radii = langevin.run((length - 1) * 8, x0, rng=rng, save_every=8).radii()
    return [radii[:, j] for j in range(n_runs)]


def run_annulus_test(runs, rng, n_null=200):
    from mpcflow.stats import autocorrelation_time

    tau = float(np.mean([autocorrelation_time(x).tau_int for x in runs]))
    return annulus_test(np.concatenate(runs), R_WALL, tau, run_lengths=[x.size for x in runs], n_null=n_null,
                        rng=rng), tau


def test_annulus_test_tells_an_annulus_from_no_focusing():
    """The analytic force focuses on r = 0.6 r_wall; at kBT = 0.3 its runs leave the axis region
    (U 4-10 kBT above the well) nearly empty; runs with no lift spend the area fraction there and show
    no annulus."""
    ring, _ = run_annulus_test(langevin_runs(0.3, 2, 400, seed=11), rng=12)
    assert ring.uniform_fraction == pytest.approx(1 / 16)
    assert ring.depletion < 0.2 and ring.resolved() and ring.p_value < 0.05
    flat, tau = run_annulus_test(free_langevin_runs(2, 400, seed=13), rng=14)
    assert flat.tau_model == pytest.approx(tau, rel=0.15)  # as in the test above
    assert not flat.resolved() and flat.p_value > 0.05
    assert abs(np.mean(flat.null_fractions) - 1 / 16) < 3 * np.std(flat.null_fractions) / math.sqrt(200)


def test_annulus_test_against_the_boltzmann_prediction():
    """Runs at kBT = 1 match their own Boltzmann P(r) in the axis region; runs at kBT = 0.3 (axis
    region empty) do not match the prediction of a lift 50 times weaker (P(r) nearly uniform). The
    same-mobility null is the wider one (a sphere with no lift decorrelates more slowly), and p
    takes the larger."""
    from mpcflow.boltzmann import AnnulusTest
    from mpcflow.stats import autocorrelation_time

    table = table_with(40).with_zero_axis_force()
    own = boltzmann_distribution(table, 1.0, R_WALL)
    weak = boltzmann_distribution(LiftForceTable(table.r, 0.02 * table.f), 1.0, R_WALL)
    for kBT, reference, agrees in ((1.0, own, True), (0.3, weak, False)):
        runs = langevin_runs(kBT, 2, 400, seed=21)
        tau = float(np.mean([autocorrelation_time(x).tau_int for x in runs]))
        test = annulus_test(np.concatenate(runs), R_WALL, tau, run_lengths=[400, 400], rng=22, n_null=200,
                            reference=reference)
        assert test.reference_fraction == pytest.approx(float(reference.cdf(0.25)))
        assert (test.reference_p_value > 0.05) == agrees, (kBT, test.fraction, test.reference_fraction, test.reference_p_value)
        assert np.std(test.mobility_fractions) > np.std(test.null_fractions)
        assert test.p_value >= AnnulusTest._lower_p(test.null_fractions, test.fraction)



def test_the_power_of_the_axis_region_against_no_focusing_under_the_reference():
    """If the reference is right, how often would runs like these show an annulus? For a P(r) that
    is nearly uniform (a lift 50 times weaker) no more often than no focusing does by chance (the
    level, 5 %; the p-value is the conservative one of two nulls); for the kBT = 0.3 well, whose axis
    region is empty, clearly more often (beyond 3 σ of 200 draws at the level)."""
    from mpcflow.stats import autocorrelation_time

    table = table_with(40).with_zero_axis_force()
    runs = langevin_runs(0.3, 2, 400, seed=21)
    tau = float(np.mean([autocorrelation_time(x).tau_int for x in runs]))
    power = {}
    for name, f in (("own", table.f), ("weak", 0.02 * table.f)):
        reference = boltzmann_distribution(LiftForceTable(table.r, f), 0.3, R_WALL)
        test = annulus_test(np.concatenate(runs), R_WALL, tau, run_lengths=[400, 400], rng=22, n_null=200,
                            reference=reference)
        power[name] = test.reference_power()
    noise = 3 * math.sqrt(0.05 * 0.95 / 200)
    assert power["weak"] <= 0.05 + noise < power["own"], power
    assert math.isnan(annulus_test(np.concatenate(runs), R_WALL, tau, run_lengths=[400, 400], rng=22,
                                   n_null=20).reference_power())


def test_annulus_runs_needed_scale_as_the_null_spread():
    """A depletion just at the 5 % point of the null needs the runs it has; a quarter of that excess
    needs 16 times as many; no depletion none."""
    from mpcflow.boltzmann import AnnulusTest

    null = 1 / 16 + 0.01 * np.random.default_rng(3).standard_normal(100000)
    spread = np.std(null, ddof=1)
    at_level = AnnulusTest(0.25, 1.0, 1 / 16 - 1.6448536 * spread, null, 10.0)
    assert at_level.p_value == pytest.approx(0.05, abs=0.003)
    # at 50 % power the runs it has; at 80 % power ((z_0.05 + z_0.8) / z_0.05)² as many
    assert at_level.runs_needed(4, power=0.5) == pytest.approx(4.0, rel=1e-6)
    assert at_level.runs_needed(4) == pytest.approx(4.0 * ((1.6448536 + 0.8416212) / 1.6448536) ** 2, rel=1e-6)
    quarter = 1 - 0.25 * (1 - at_level.depletion)
    assert at_level.runs_needed(4, quarter, power=0.5) == pytest.approx(64.0, rel=1e-6)
    assert at_level.runs_needed(4, 1.0) == math.inf


def test_annulus_test_refuses_bad_input():
    radii = np.linspace(0.1, 0.9, 100)
    with pytest.raises(ValueError, match="inner_fraction"):
        annulus_test(radii, R_WALL, 5.0, inner_fraction=1.0)
    with pytest.raises(ValueError, match="r_wall"):
        annulus_test(radii, 0.5, 5.0)
    with pytest.raises(ValueError, match="run_lengths"):
        annulus_test(radii, R_WALL, 5.0, run_lengths=[50, 40])


def test_comparison_with_a_density_on_a_grid():
    dist = boltzmann_distribution(table_with(40), 1.0, R_WALL)
    grid = np.linspace(0.0, R_WALL, 501)
    l1, l1_err, overlap, _ = compare_with_density(dist, grid, dist.pdf(grid))
    assert l1 == pytest.approx(0.0, abs=1e-12) and overlap == pytest.approx(1.0, abs=1e-4)
    assert math.isnan(l1_err)
    rng = np.random.default_rng(18)
    replicates = dist.pdf(grid) * (1 + 0.05 * rng.standard_normal((20, grid.size)))
    l1, l1_err, _, overlap_err = compare_with_density(dist, grid, 1.1 * dist.pdf(grid), replicates)
    assert l1 == pytest.approx(0.1, rel=1e-3) and l1_err > 0 and overlap_err > 0


def test_plot_mimics_figure_12():
    import matplotlib

    matplotlib.use("Agg")
    table = table_with(8)
    dist = boltzmann_distribution(table, 1.0, R_WALL)
    grid = np.linspace(0, R_WALL, 50)
    figure = plot_boltzmann_comparison(
        [dist, dist], [dist.sample_radii(2000, rng=1), (grid, dist.pdf(grid))], labels=["samples", "kde"],
        length_unit=1.25,
    )
    axes = figure.axes[0]
    assert len(axes.lines) == 6  # solid line, table symbols and dashed line per curve
    assert axes.get_xlabel() == "r / R"
    import matplotlib.pyplot as plt

    plt.close(figure)


# ------------------------------------------------------------------------------------------------
# Long validations (pytest -m validate)
# ------------------------------------------------------------------------------------------------


@pytest.mark.validate
def test_validate_model_run_test_has_its_nominal_size():
    """Over 200 independent pairs of correlated runs drawn from the model, the test at the 5 % level
    rejects about 5 % (binomial 3 σ: at most 9.6 %) and the p-values are about uniform."""
    dist = boltzmann_distribution(table_with(40).with_zero_axis_force(), 1.0, R_WALL)
    p_values = []
    for k in range(200):
        comparison, _ = model_run_comparison(dist, langevin_runs(1.0, 2, 400, seed=1000 + k), rng=k, n_null=200)
        p_values.append(comparison.p_value())
    p_values = np.array(p_values)
    print(f"L1 test on model samples: p <= 0.05 in {np.mean(p_values <= 0.05):.3f}, p <= 0.5 in "
          f"{np.mean(p_values <= 0.5):.3f} of 200")
    assert np.mean(p_values <= 0.05) <= 0.05 + 3 * math.sqrt(0.05 * 0.95 / 200)
    assert abs(np.mean(p_values <= 0.5) - 0.5) <= 3 * math.sqrt(0.25 / 200)


@pytest.mark.validate
def test_validate_annulus_test_has_its_nominal_size():
    """Over 200 pairs of correlated runs with no focusing, the test at 5 % finds an annulus in about
    5 % (binomial 3 σ: at most 9.6 %)."""
    found = [run_annulus_test(free_langevin_runs(2, 400, seed=3000 + k), rng=k)[0].resolved() for k in range(200)]
    print(f"annulus test on no focusing: resolved in {np.mean(found):.3f} of 200")
    assert np.mean(found) <= 0.05 + 3 * math.sqrt(0.05 * 0.95 / 200)


@pytest.mark.validate
@pytest.mark.parametrize("friction_over_omega", [0.02, 1.0, 100.0])
def test_validate_single_long_trajectories_subsampled_by_correlation_time(friction_over_omega):
    """Time series of a few long trajectories, thinned by 2 τ_int, against the Boltzmann P(r)."""
    table = table_with(40).with_zero_axis_force()
    omega = math.sqrt(K)
    dt = 0.005
    langevin = CrossSectionLangevin(table, mass=1.0, friction=friction_over_omega * omega, kBT=1.0, r_wall=R_WALL, dt=dt)
    dist = langevin.boltzmann()
    n_traj = 64
    run = langevin.run(200000, dist.sample_positions(n_traj, rng=20), rng=21, save_every=20)
    radii = run.radii()
    tau = integrated_autocorrelation_time(radii)
    stride = max(1, int(math.ceil(2 * tau)))
    samples = radii[::stride].ravel()
    edges = np.interp(np.linspace(0, 1, 31), dist.cdf(dist.r_grid), dist.r_grid)
    edges[0], edges[-1] = 0.0, R_WALL
    observed = np.histogram(samples, bins=edges)[0]
    expected = dist.bin_probabilities(edges)
    expected = expected * observed.sum() / expected.sum()
    assert stats.chisquare(observed, expected).pvalue > 1e-3, (tau, samples.size)
    comparison = compare_with_samples(dist, radii[:, 0], block_size=stride, rng=22)
    assert comparison.l1 <= comparison.l1_null_mean + 4 * comparison.l1_null_std + 4 * comparison.l1_error


@pytest.mark.validate
@pytest.mark.parametrize("friction_over_omega", [0.05, 2.0, 50.0])
def test_validate_large_ensemble_small_step(friction_over_omega):
    table = table_with(80, sigma=0.0).with_zero_axis_force()
    omega = math.sqrt(K)
    dt = 0.004
    friction = friction_over_omega * omega
    langevin = CrossSectionLangevin(table, mass=1.0, friction=friction, kBT=1.0, r_wall=R_WALL, dt=dt)
    relaxation_steps = max(1 / friction, friction / K) / dt
    n_steps = int(10 * relaxation_steps)
    n_traj = 20000
    run = langevin.run(n_steps, initial_positions_at_radius(0.8, n_traj, rng=30), rng=31, save_every=n_steps)
    radii = run.radii()[-1]
    dist = langevin.boltzmann()
    assert stats.kstest(radii, dist.cdf).pvalue > 1e-3
    v = run.velocities[-1].ravel()
    assert v.var() == pytest.approx(1.0, abs=4 * math.sqrt(2 / (v.size - 1)))
    assert stats.kstest(v, "norm").pvalue > 1e-3


@pytest.mark.validate
def test_validate_first_passage_from_the_wall_side():
    table = table_with(40).with_zero_axis_force()
    friction, dt = 300.0, 0.002
    langevin = CrossSectionLangevin(table, mass=1.0, friction=friction, kBT=1.0, r_wall=R_WALL, dt=dt)
    dist = langevin.boltzmann()
    annulus = (dist.peak.r_minus_half, dist.peak.r_plus_half)
    result = langevin.first_passage_times(initial_positions_at_radius(0.97, 4000, rng=40), annulus, t_max=500.0, rng=41)
    expected = overdamped_mean_first_passage_time(dist, friction, 0.97, annulus[1])
    assert result.reached_fraction == 1.0
    overshoot = dt / (abs(float(dist.lift.force(annulus[1]))) / friction)
    assert abs(result.mean - expected) <= 4 * result.standard_error + 1.0 / friction + overshoot


# ------------------------------------------------------------------------------------------------
# Property-based checks of the wall rule and the normalisation
# ------------------------------------------------------------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    speed=st.floats(0.01, 1e3),
    duration=st.floats(1e-4, 10.0),
)
def test_billiard_drift_stays_inside_preserves_speed_and_is_reversible(seed, speed, duration):
    rng = np.random.default_rng(seed)
    langevin = CrossSectionLangevin(harmonic_table(1.0, 1.0), mass=1.0, friction=1.0, kBT=1.0, r_wall=1.0, dt=0.1)
    n = 200
    radius = np.sqrt(rng.uniform(0, 1, n))
    radius[:10] = 1.0  # some start on the wall
    angle = rng.uniform(0, 2 * np.pi, n)
    x = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    v = speed * rng.standard_normal((n, 2))
    # a state on the wall moving outwards is the same as its reflection: start those moving inwards
    outward = np.einsum("ij,ij->i", x[:10], v[:10]) > 0
    v[:10][outward] *= -1
    x_start, v_start = x.copy(), v.copy()
    langevin._drift(x, v, duration)
    assert np.all(np.hypot(x[:, 0], x[:, 1]) <= 1.0 + 1e-12)
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), np.hypot(v_start[:, 0], v_start[:, 1]), rtol=1e-10)
    # time reversal: flying back with -v retraces the billiard path (volume-preserving, reversible)
    v_back = -v
    langevin._drift(x, v_back, duration)
    scale = 1e-9 * max(1.0, speed * duration)
    np.testing.assert_allclose(x, x_start, atol=scale)
    # (the flights that started on the wall return to it exactly at the end, where reflected and
    # unreflected velocities are the same state)
    np.testing.assert_allclose(-v_back[10:], v_start[10:], atol=scale * speed)


@settings(max_examples=40, deadline=None)
@given(
    forces=st.lists(st.floats(-100, 100), min_size=3, max_size=12),
    log_kbt=st.floats(-6, 2),
    method=st.sampled_from(["linear", "pchip", "cubic"]),
)
def test_any_valid_table_gives_a_normalised_distribution(forces, log_kbt, method):
    r = np.linspace(0.0, 1.0, len(forces))
    dist = boltzmann_distribution(LiftForceTable(r, forces), 10.0**log_kbt, 1.2, method=method)
    assert np.isfinite(dist.log_normalization)
    cdf = dist.cdf(dist.r_grid)
    assert cdf[0] == 0.0 and cdf[-1] == pytest.approx(1.0) and np.all(np.diff(cdf) >= 0)
    assert 0.0 <= dist.r_max <= 1.2
    # the maximum of P is the minimum of U
    grid_min = dist.r_grid[np.argmin(dist.lift.potential(dist.r_grid))]
    assert float(dist.lift.potential(dist.r_max)) <= float(dist.lift.potential(grid_min)) + 1e-12
