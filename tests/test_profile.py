"""Analysis of radial channel profiles (mpcflow.profile): parabolic fit with errors, flatness,
momentum balance, profiles from snapshots. Synthetic data with known truth and noise; tolerances
follow from the number of trials (binomial / normal sampling errors), not from a run."""

import math

import numpy as np
import pytest
from scipy import stats

from mpcflow.errors import ParameterError
from mpcflow import profile as prof

R = 25.0
K = 25
EDGES = np.linspace(0.0, R, K + 1)
AREAS = np.pi * np.diff(EDGES**2)
NU, RE = 0.6, 20.0
G = 2 * NU**2 * RE / R**3  # g = 2 nu^2 Re / R^3
B_TRUE = G / (4 * NU)
SLIP = 0.01 * B_TRUE * R**2  # 1 % of the no-slip u_max
A_TRUE = B_TRUE * R**2 + SLIP
# errors like those of bin means: sigma ~ 1/sqrt(particles in the bin); centre bin noisiest
SIGMA = 0.004 / np.sqrt(AREAS / AREAS[0])
TRIALS = 400


def truth_bin_means(a=A_TRUE, b=B_TRUE):
    # exact annulus average of a - b r^2 (∫ u 2 pi r dr / area)
    return a - b * 0.5 * (EDGES[:-1] ** 2 + EDGES[1:] ** 2)


def within_binomial(k, trials, p, z=4.0):
    return abs(k / trials - p) <= z * math.sqrt(p * (1 - p) / trials)


def test_noiseless_bin_averages_are_fitted_exactly():
    fit = prof.fit_parabolic_profile(EDGES, truth_bin_means(), SIGMA, body_force=G)
    assert fit.max_velocity == pytest.approx(A_TRUE, rel=1e-12)
    assert fit.viscosity == pytest.approx(NU, rel=1e-10)
    assert fit.slip_velocity == pytest.approx(SLIP, rel=1e-8)
    assert fit.slip_fraction == pytest.approx(SLIP / A_TRUE, rel=1e-8)
    assert fit.chi2 == pytest.approx(0, abs=1e-12) and fit.parabolic
    # with the bin centres instead of <r^2> the bin means would sit B dr^2/4 below the model in
    # every bin (uniform bins): that would bias u_max and the slip by 4 % of the slip here
    centres = 0.5 * (EDGES[:-1] + EDGES[1:])
    offset = (A_TRUE - B_TRUE * centres**2) - truth_bin_means()
    assert np.allclose(offset, B_TRUE * (R / K) ** 2 / 4, rtol=1e-9)
    assert offset[0] > 0.03 * SLIP


def test_coverage_of_reported_errors_across_seeds():
    rng = np.random.default_rng(2024)
    pulls = {"u_max": [], "nu": [], "u_s": [], "frac": []}
    p_values = []
    for _ in range(TRIALS):
        u = truth_bin_means() + rng.normal(0, SIGMA)
        fit = prof.fit_parabolic_profile(EDGES, u, SIGMA, body_force=G)
        pulls["u_max"].append((fit.max_velocity - A_TRUE) / fit.max_velocity_error)
        pulls["nu"].append((fit.viscosity - NU) / fit.viscosity_error)
        pulls["u_s"].append((fit.slip_velocity - SLIP) / fit.slip_velocity_error)
        pulls["frac"].append((fit.slip_fraction - SLIP / A_TRUE) / fit.slip_fraction_error)
        p_values.append(fit.p_value)
        assert fit.dof == K - 2
    for name, values in pulls.items():
        z = np.asarray(values)
        # mean 0 +- 1/sqrt(N), sd 1 +- 1/sqrt(2N), 1-sigma coverage 0.683 (binomial)
        assert abs(z.mean()) < 3.5 / math.sqrt(TRIALS), name
        assert abs(z.std(ddof=1) - 1) < 3.5 / math.sqrt(2 * TRIALS), name
        assert within_binomial(int(np.sum(np.abs(z) < 1)), TRIALS, 0.6827), name
    # chi^2 p-values are uniform for a true parabola; false alarms at rate alpha
    assert stats.kstest(p_values, "uniform").pvalue > 1e-3
    assert within_binomial(int(np.sum(np.asarray(p_values) < 0.01)), TRIALS, 0.01)


def test_non_parabolic_profile_is_detected_at_the_predicted_rate():
    # add c (r/R)^4: its part orthogonal to the parabola gives the chi^2 a non-centrality lam;
    # choose c for lam = 40 and compare the detection rate with the non-central chi^2 power
    quartic = 0.5 * (EDGES[:-1] ** 4 + EDGES[1:] ** 4) / R**4  # any shape not in span(1, r^2)
    unit = prof.fit_parabolic_profile(EDGES, truth_bin_means() + quartic, SIGMA)
    c = math.sqrt(40.0 / unit.chi2)
    lam = prof.fit_parabolic_profile(EDGES, truth_bin_means() + c * quartic, SIGMA).chi2
    assert lam == pytest.approx(40.0, rel=1e-9)
    dof = K - 2
    power = stats.ncx2.sf(stats.chi2.isf(0.01, dof), dof, lam)
    rng = np.random.default_rng(5)
    detected = sum(
        not prof.fit_parabolic_profile(EDGES, truth_bin_means() + c * quartic + rng.normal(0, SIGMA),
                                       SIGMA).parabolic
        for _ in range(TRIALS))
    assert within_binomial(detected, TRIALS, power)
    assert power > 0.9


def test_plug_like_profile_is_not_parabolic():
    r = 0.5 * (EDGES[:-1] + EDGES[1:])
    u = A_TRUE * (1 - (r / R) ** 6) + np.random.default_rng(1).normal(0, SIGMA)
    fit = prof.fit_parabolic_profile(EDGES, u, SIGMA, body_force=G)
    assert not fit.parabolic and fit.reduced_chi2 > 10
    assert "NOT parabolic" in fit.summary()


def test_fit_radius_excludes_a_distorted_wall_layer():
    u = truth_bin_means().copy()
    u[-3:] -= 20 * SIGMA[-3:]  # a depleted layer near the wall
    u += np.random.default_rng(9).normal(0, SIGMA)
    full = prof.fit_parabolic_profile(EDGES, u, SIGMA, body_force=G)
    inner = prof.fit_parabolic_profile(EDGES, u, SIGMA, body_force=G, fit_radius=22.0)
    assert not full.parabolic
    assert inner.parabolic and inner.used.sum() == 22 and inner.fit_radius == 22.0
    assert abs(inner.viscosity - NU) < 4 * inner.viscosity_error
    assert abs(inner.slip_velocity - SLIP) < 4 * inner.slip_velocity_error


def test_scaled_errors():
    rng = np.random.default_rng(3)
    u = truth_bin_means() + rng.normal(0, 2 * SIGMA)  # errors under-stated by 2
    plain = prof.fit_parabolic_profile(EDGES, u, SIGMA)
    scaled = prof.fit_parabolic_profile(EDGES, u, SIGMA, scale_errors=True)
    assert scaled.errors_scaled
    assert np.allclose(scaled.covariance, plain.covariance * plain.reduced_chi2)
    assert scaled.max_velocity == plain.max_velocity


@pytest.mark.parametrize("call, match", [
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K - 1), SIGMA), "velocity"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K), SIGMA[:-1]), "velocity_error"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.r_[np.nan, np.ones(K - 1)], SIGMA), "velocity"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K), -SIGMA), "velocity_error"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K), 0 * SIGMA), "velocity_error"),
    (lambda: prof.fit_parabolic_profile(EDGES[::-1], np.ones(K), SIGMA), "edges"),
    (lambda: prof.fit_parabolic_profile(np.r_[0, 1, 1, 2], np.ones(3), np.ones(3)), "edges"),
    (lambda: prof.fit_parabolic_profile(np.r_[-1, 1, 2], np.ones(2), np.ones(2)), "edges"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K), SIGMA, fit_radius=1.5), "fit_radius"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K), SIGMA, body_force=np.inf), "body_force"),
    (lambda: prof.fit_parabolic_profile(EDGES, np.ones(K), SIGMA, alpha=1.5), "alpha"),
    (lambda: prof.flatness_check(EDGES, np.ones(K), np.ones(K), bulk_radius=0.5), "bulk_radius"),
    (lambda: prof.flatness_check(EDGES, np.ones(K), np.ones(K), wall_bins=K), "wall_bins"),
    (lambda: prof.flatness_check(EDGES, np.ones(K), np.ones(K), bulk_radius=R), "bulk_radius"),
    (lambda: prof.flatness_check(EDGES, np.ones(K + 1), np.ones(K)), "values"),
])
def test_bad_input(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


# ------------------------------------------------------------------------------------ flatness


def test_flat_profile_ratio_coverage_and_constant_fit():
    rng = np.random.default_rng(11)
    level, err = 10.0, 0.05 * np.sqrt(AREAS[0] / AREAS)
    z, p = [], []
    for _ in range(TRIALS):
        check = prof.flatness_check(EDGES, level + rng.normal(0, err), err)
        z.append((check.ratio - 1) / check.ratio_error)
        p.append(check.p_value)
    z = np.asarray(z)
    assert abs(z.mean()) < 3.5 / math.sqrt(TRIALS)
    assert abs(z.std(ddof=1) - 1) < 3.5 / math.sqrt(2 * TRIALS)
    assert stats.kstest(p, "uniform").pvalue > 1e-3


def test_depleted_wall_layer_is_seen():
    err = np.full(K, 0.005)
    values = np.ones(K)
    values[-1] = 0.95  # 5 % depletion in the wall bin at 0.5 % noise
    check = prof.flatness_check(EDGES, values + np.random.default_rng(2).normal(0, err), err)
    assert not check.flat
    assert abs(check.deviation + 0.05) < 4 * check.ratio_error
    assert check.wall_bins.sum() == 1 and check.bulk_bins.sum() == 20
    two = prof.flatness_check(EDGES, values, err, wall_bins=2, bulk_radius=20)
    assert two.wall_value == pytest.approx(0.975)
    assert "NOT flat" in check.summary("density")


def test_flatness_check_is_scale_invariant_down_to_tiny_errors():
    # The inverse-variance weights 1/s² overflowed for errors below ~1e-154: every mean was NaN.
    rng = np.random.default_rng(5)
    err = 0.05 * np.sqrt(AREAS[0] / AREAS)
    values = 10.0 + rng.normal(0, err)
    ref = prof.flatness_check(EDGES, values, err)
    for scale in (1e-170, 1e150):
        c = prof.flatness_check(EDGES, scale * values, scale * err)
        assert c.ratio == pytest.approx(ref.ratio, rel=1e-12)
        assert c.ratio_error == pytest.approx(ref.ratio_error, rel=1e-12)
        assert c.chi2 == pytest.approx(ref.chi2, rel=1e-9)
        assert c.mean == pytest.approx(scale * ref.mean, rel=1e-12)
        assert c.mean_error == pytest.approx(scale * ref.mean_error, rel=1e-12)


# ------------------------------------------------------------------------------ momentum balance


def ar1(rng, n, phi, sd):
    x = np.empty(n)
    x[0] = rng.normal(0, sd / math.sqrt(1 - phi**2))
    noise = rng.normal(0, sd, n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + noise[i]
    return x


def test_momentum_balance_from_correlated_series():
    n_part, g, dt = 50_000, 2e-4, 0.1
    expected = n_part * g * dt
    rng = np.random.default_rng(8)
    z = []
    for _ in range(60):
        series = expected + ar1(rng, 4096, 0.8, 0.5)
        z.append(prof.momentum_balance(n_part, g, dt, series).z_score)
    z = np.asarray(z)
    # blocking errors honest for an AR(1) series: z ~ N(0, 1) (sd within the 60-trial spread;
    # the blocking error itself scatters by ~10 %)
    assert abs(z.mean()) < 3.5 / math.sqrt(z.size)
    assert 0.7 < z.std(ddof=1) < 1.3
    off = prof.momentum_balance(n_part, g, dt, expected + 0.3 + ar1(rng, 4096, 0.8, 0.5))
    assert not off.consistent and off.ratio > 1


def test_momentum_balance_scalar_and_bad_input():
    bal = prof.momentum_balance(1000, 1e-3, 0.1, 0.1, wall_uptake_error=0.001, mass=1.0)
    assert bal.force_input == pytest.approx(0.1) and bal.consistent and bal.z_score == pytest.approx(0)
    assert bal.ratio == pytest.approx(1) and bal.ratio_error == pytest.approx(0.01)
    with pytest.raises(ParameterError, match="wall_uptake_error"):
        prof.momentum_balance(1000, 1e-3, 0.1, 0.1)
    with pytest.raises(ParameterError, match="particle_count"):
        prof.momentum_balance(0, 1e-3, 0.1, 0.1, 0.01)
    with pytest.raises(ParameterError, match="wall_uptake_per_step"):
        prof.momentum_balance(10, 1e-3, 0.1, [0.1, np.nan] * 10)
    with pytest.raises(ParameterError, match="wall_uptake_error"):
        prof.momentum_balance(10, 1e-3, 0.1, np.ones(32), wall_uptake_error=0.1)


def test_time_average_profile_error_matches_ar1_theory():
    rng = np.random.default_rng(4)
    phi, sd, n = 0.9, 1.0, 8192
    samples = np.column_stack([ar1(rng, n, phi, sd) for _ in range(8)])
    mean, err = prof.time_average_profile(samples)
    var_x = sd**2 / (1 - phi**2)
    theory = math.sqrt(var_x / n * (1 + phi) / (1 - phi))
    # blocking errors scatter by ~13 % here (level choice and block count), with a tail
    assert abs(np.mean(err / theory) - 1) < 0.2
    assert np.all((err / theory > 0.5) & (err / theory < 2))
    assert np.all(np.abs(mean) < 4 * theory)
    with pytest.raises(ParameterError, match="constant"):
        prof.time_average_profile(np.ones((32, 2)))


# ------------------------------------------------------------------- profiles from snapshots


def synthetic_snapshots(rng, snapshots, bins, radius, length, density, kbt, a, b, mass=1.0):
    """What Fluid.radial_profile would return for an ideal gas in Poiseuille flow u = a - b r^2:
    uniform positions, Maxwellian velocities about the local flow, independent snapshots."""
    out = np.zeros((snapshots, bins, 4))
    mean_n = density * math.pi * radius**2 * length
    sd = math.sqrt(kbt / mass)
    for t in range(snapshots):
        n = rng.poisson(mean_n)
        r = radius * np.sqrt(rng.uniform(size=n))
        vz = a - b * r**2 + rng.normal(0, sd, n)
        vperp2 = rng.normal(0, sd, n) ** 2 + rng.normal(0, sd, n) ** 2
        idx = np.minimum((r / radius * bins).astype(int), bins - 1)
        out[t, :, 0] = np.bincount(idx, minlength=bins)
        out[t, :, 1] = np.bincount(idx, vz, minlength=bins)
        out[t, :, 2] = np.bincount(idx, vz**2, minlength=bins)
        out[t, :, 3] = np.bincount(idx, vperp2, minlength=bins)
    return out


def test_profile_from_snapshots_recovers_flow_density_temperature():
    rng = np.random.default_rng(21)
    radius, length, density, kbt, mass, bins = 10.0, 4.0, 8.0, 1.3, 1.0, 10
    a, b = 0.3, 0.3 / radius**2
    # 1024 snapshots: the blocking errors then scatter by ~9 %, which barely inflates the chi^2
    snaps = synthetic_snapshots(rng, 1024, bins, radius, length, density, kbt, a, b, mass)
    p = prof.profile_from_snapshots(snaps, radius, length, mass=mass)
    truth_u = a - b * prof.bin_mean_square_radius(p.edges)
    # each quantity: chi^2 of the pulls against the truth over the bins is chi^2_K
    for values, errors, truth in [(p.velocity, p.velocity_error, truth_u),
                                  (p.density, p.density_error, density),
                                  (p.temperature, p.temperature_error, kbt)]:
        chi2 = np.sum(((values - truth) / errors) ** 2)
        assert stats.chi2.sf(chi2, bins) > 1e-3
    fit = p.fit(body_force=4 * b * 0.5)  # nu = g / (4B) = 0.5
    assert fit.parabolic
    assert abs(fit.viscosity - 0.5) < 4 * fit.viscosity_error
    assert abs(fit.slip_velocity) < 4 * fit.slip_velocity_error
    assert p.density_flatness().flat and p.temperature_flatness().flat
    assert p.samples == 1024 and p.count.sum() == pytest.approx(density * math.pi * radius**2 * length, rel=0.01)


def test_profile_from_snapshots_with_bins_sometimes_empty():
    rng = np.random.default_rng(6)
    snaps = synthetic_snapshots(rng, 512, 40, 5.0, 1.0, 0.5, 1.0, 0.1, 0.1 / 25)
    assert np.any(snaps[:, 0, 0] == 0) and np.sum(snaps[:, 0, 0] > 0) >= 2
    p = prof.profile_from_snapshots(snaps, 5.0, 1.0)
    assert np.all(np.isfinite(p.velocity)) and np.all(p.velocity_error > 0)
    # a bin occupied in one snapshot only has no error estimate: NaN, and the fit says so
    one = snaps.copy()
    one[:, 0, :] = 0
    one[3, 0, :] = [1, 0.2, 0.04, 1.5]
    with pytest.warns(RuntimeWarning, match="bins \\[0"):
        q = prof.profile_from_snapshots(one, 5.0, 1.0)
    assert math.isnan(q.velocity_error[0]) and not q.converged[0]
    with pytest.raises(ParameterError, match="velocity_error\\[0\\]"):
        q.fit()


def test_profile_from_snapshots_bad_input():
    good = synthetic_snapshots(np.random.default_rng(1), 16, 4, 3.0, 1.0, 5.0, 1.0, 0.1, 0.01)
    with pytest.raises(ParameterError, match="snapshots"):
        prof.profile_from_snapshots(good[:8], 3.0, 1.0)
    with pytest.raises(ParameterError, match="snapshots"):
        prof.profile_from_snapshots(good[..., :3], 3.0, 1.0)
    empty = good.copy()
    empty[:, 0, :] = 0
    with pytest.raises(ParameterError, match="bin 0"):
        prof.profile_from_snapshots(empty, 3.0, 1.0)
    with pytest.raises(ParameterError, match="length"):
        prof.profile_from_snapshots(good, 3.0, -1.0)
    with pytest.raises(ParameterError, match="edges"):
        prof.profile_from_snapshots(good, 3.0, 1.0, edges=[0, 1, 2])


def test_geometry_helpers():
    assert np.allclose(prof.annulus_areas([0, 1, 2]), [math.pi, 3 * math.pi])
    assert np.allclose(prof.bin_mean_square_radius([0, 1, 2]), [0.5, 2.5])
