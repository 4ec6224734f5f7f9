"""Tests of mpcflow.kde: bandwidths against R, invariances, accuracy of the binned KDE, the radial
distribution on samples from a known annulus density, and input validation.

Tolerances are derived from the quantity's statistical or numerical error, stated at each test.
"""

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from mpcflow import kde

REF_DIR = Path(__file__).resolve().parents[2] / "shared" / "reference" / "kde"
if not REF_DIR.exists():  # the shared directory next to the repository
    REF_DIR = Path("/work/shared/reference/kde")


def _load(name):
    return np.loadtxt(REF_DIR / name, skiprows=1)


def _r_reference():
    with open(REF_DIR / "r_bw_reference.csv") as fh:
        return {row["name"]: float(row["bandwidth"]) for row in csv.DictReader(fh)}


DATASETS = {"precip": "precip.csv", "eruptions": "faithful_eruptions.csv"}


# ----------------------------------------------------------------------------------------------
# bandwidths against R 4.2.2


@pytest.mark.parametrize("dataset", sorted(DATASETS))
@pytest.mark.parametrize("method", ["ste", "dpi"])
@pytest.mark.parametrize("pairwise", ["exact", "binned"])
def test_sj_matches_r_bw_sj(dataset, method, pairwise):
    # R sums the pairs on 1000 bins (README: ~0.25% on precip) and stops its root search at
    # tol = 0.01·hmax; the issue asks for agreement within 1%.
    x = _load(DATASETS[dataset])
    ref = _r_reference()[f"{dataset}_{method}"]
    h = kde.bw_sj(x, method=method, pairwise=pairwise)
    assert abs(h / ref - 1) < 0.01


@pytest.mark.parametrize("dataset", sorted(DATASETS))
def test_silverman_matches_r_bw_nrd0(dataset):
    # bw.nrd0 has no binning or root search: agreement to the 10 digits R printed.
    x = _load(DATASETS[dataset])
    ref = _r_reference()[f"{dataset}_nrd0"]
    assert kde.bw_silverman(x) == pytest.approx(ref, rel=1e-8)


def test_binned_and_exact_pair_sums_agree():
    # The binned functional estimates resolve the smallest pilot bandwidth with >= 100 nodes; their
    # relative error is O((Δ/g)²) ≈ 1e-4, i.e. ≈ 2e-5 in h.  Allow 1e-3.
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0, 1, 700), rng.normal(4, 0.3, 300)])
    w = rng.uniform(0.2, 3.0, x.size)
    for method in ("ste", "dpi"):
        exact = kde.bw_sj(x, w, method=method, pairwise="exact")
        binned = kde.bw_sj(x, w, method=method, pairwise="binned")
        assert binned == pytest.approx(exact, rel=1e-3)


def test_equal_weights_are_the_classical_method():
    x = _load("precip.csv")
    for method in ("ste", "dpi"):
        h0 = kde.bw_sj(x, method=method)
        assert kde.bw_sj(x, np.full(x.size, 0.37), method=method) == pytest.approx(h0, rel=1e-12)
    assert kde.bw_silverman(x, np.full(x.size, 5.0)) == pytest.approx(kde.bw_silverman(x), rel=1e-12)


def test_weighted_quantile_is_type7_for_equal_weights():
    rng = np.random.default_rng(0)
    x = rng.normal(size=57)
    q = np.linspace(0, 1, 21)
    np.testing.assert_allclose(kde.weighted_quantile(x, q, np.full(57, 2.0)), np.quantile(x, q),
                               rtol=0, atol=1e-13)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), factor=st.floats(1e-6, 1e6))
def test_weight_scaling_changes_nothing(seed, factor):
    rng = np.random.default_rng(seed)
    x = rng.gamma(3.0, 1.0, 120)
    w = rng.uniform(0.1, 2.0, x.size)
    for method in ("ste", "dpi"):
        assert kde.bw_sj(x, w * factor, method=method) == pytest.approx(
            kde.bw_sj(x, w, method=method), rel=1e-9)
    pts = np.linspace(x.min(), x.max(), 7)
    np.testing.assert_allclose(kde.kde_exact(pts, x, 0.3, w * factor), kde.kde_exact(pts, x, 0.3, w),
                               rtol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(1e-3, 1e3), shift=st.floats(-1e3, 1e3),
       flip=st.booleans())
def test_affine_equivariance(seed, scale, shift, flip):
    s = -scale if flip else scale
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.normal(0, 1, 150), rng.normal(3, 0.5, 50)])
    w = rng.uniform(0.1, 2.0, x.size)
    for rule in ("sj-ste", "sj-dpi", "silverman", "scott"):
        h = kde.select_bandwidth(x, w, rule)
        assert kde.select_bandwidth(s * x + shift, w, rule) == pytest.approx(abs(s) * h, rel=1e-9)


def test_affine_equivariance_binned_large_sample():
    rng = np.random.default_rng(11)
    x = rng.standard_t(5, 5000)
    w = rng.uniform(0.5, 1.5, x.size)
    h = kde.bw_sj(x, w)
    assert kde.bw_sj(-250.0 * x + 1e4, w) == pytest.approx(250.0 * h, rel=1e-9)


def test_weighted_sj_behaves_like_classical_sj_of_effective_size():
    # Importance weights w = g/f turn N(0,1) samples into a weighted sample of g = N(0, 0.6²).  The
    # AMISE-optimal bandwidth is h* = (4/3)^{1/5} σ_g n_e^{-1/5}.  The weighted SJ must be no more
    # biased relative to h* than the classical SJ on an unweighted sample of size n_e (up to 3
    # combined standard errors of the seed means), and scatter comparably (ratio of spreads within
    # [0.5, 2], the 99.9% range of an F ratio with 11, 11 degrees of freedom being [0.2, 5] in
    # variance, i.e. [0.45, 2.2] in spread).
    sigma_g, n, seeds = 0.6, 20000, 12
    ratio_w, ratio_u = [], []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        x = rng.normal(size=n)
        w = np.exp(0.5 * x**2 * (1 - 1 / sigma_g**2))
        n_e = kde.effective_sample_size(w)
        ratio_w.append(kde.bw_sj(x, w) / ((4 / 3) ** 0.2 * sigma_g * n_e**-0.2))
        y = rng.normal(scale=sigma_g, size=int(round(n_e)))
        ratio_u.append(kde.bw_sj(y) / ((4 / 3) ** 0.2 * sigma_g * y.size**-0.2))
    sd_w, sd_u = np.std(ratio_w, ddof=1), np.std(ratio_u, ddof=1)
    sem = math.hypot(sd_w, sd_u) / math.sqrt(seeds)
    assert abs(np.mean(ratio_w) - 1) <= abs(np.mean(ratio_u) - 1) + 3 * sem
    assert 0.45 < sd_w / sd_u < 2.2


# ----------------------------------------------------------------------------------------------
# KDE evaluation


@pytest.mark.parametrize("support", [None, (0.0, 6.0)])
@pytest.mark.parametrize("accuracy", [1e-3, 1e-5])
def test_binned_kde_within_stated_bound(support, accuracy):
    rng = np.random.default_rng(5)
    x = np.clip(np.concatenate([rng.exponential(1.0, 3000), rng.normal(4, 0.2, 1000)]), 0, 6)
    w = rng.uniform(0.1, 1.0, x.size)
    h = 0.05
    binned = kde.kde_binned(x, h, w, support=support, accuracy=accuracy)
    assert binned.error_bound == pytest.approx(accuracy / (h * math.sqrt(2 * math.pi)), rel=0.05)
    lo, hi = binned.grid[0], binned.grid[-1]
    pts = np.sort(np.concatenate([rng.uniform(lo, hi, 400), binned.grid[::97]]))
    exact = kde.kde_exact(pts, x, h, w, support=support)
    assert np.max(np.abs(binned(pts) - exact)) <= binned.error_bound


def test_reflected_kde_integrates_to_one():
    # Trapezoid rule on 20001 nodes: error ≤ (Δ²/12)∫|f''| ≈ 1e-7 here.
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 1, 500) ** 2
    pts = np.linspace(0, 1, 20001)
    f = kde.kde_exact(pts, x, 0.05, support=(0, 1))
    assert np.trapezoid(f, pts) == pytest.approx(1.0, abs=1e-6)
    fb = kde.kde_binned(x, 0.05, support=(0, 1))
    assert np.trapezoid(fb.density, fb.grid) == pytest.approx(1.0, abs=1e-5)


def test_kde_is_unbiased_for_a_smooth_density_at_small_bandwidth():
    # E f̂(x) = (K_h * f)(x); for f = N(0,1): N(0, 1 + h²).  With n = 1e5, the relative standard error
    # of f̂ at the centre is sqrt(R(K)/(n h f)) ≈ 0.6%; test at 4 sigma.
    rng = np.random.default_rng(8)
    x = rng.normal(size=100_000)
    h = 0.2
    est = kde.kde_binned(x, h)(np.array([0.0]))[0]
    truth = 1 / math.sqrt(2 * math.pi * (1 + h * h))
    sigma = math.sqrt(truth / (2 * math.sqrt(math.pi) * x.size * h))
    assert abs(est - truth) < 4 * sigma


# ----------------------------------------------------------------------------------------------
# radial distribution on a known annulus density

R_OUTER = 0.8  # R − a with R = 1
RING_R0, RING_SIGMA = 0.5, 0.05


def _ring_density(r):
    """Per-area density ∝ exp(−(r − r0)²/2σ²) on [0, R − a], normalised with ∫P 2πr dr = 1."""
    a, b = -RING_R0 / RING_SIGMA, (R_OUTER - RING_R0) / RING_SIGMA
    norm = 2 * math.pi * RING_SIGMA * (
        RING_R0 * math.sqrt(2 * math.pi) * (special.ndtr(b) - special.ndtr(a))
        + RING_SIGMA * (math.exp(-0.5 * a * a) - math.exp(-0.5 * b * b))
    )
    return np.exp(-0.5 * ((r - RING_R0) / RING_SIGMA) ** 2) / norm


RING_B = 2 * RING_SIGMA * math.sqrt(2 * math.log(2))  # FWHM of the Gaussian ring


def _ring_samples(rng, n):
    """Radii with density 2πr P(r), by rejection from the Gaussian (acceptance ∝ r)."""
    out, total = [], 0
    while total < n:
        r = rng.normal(RING_R0, RING_SIGMA, 2 * n)
        r = r[(r > 0) & (r <= R_OUTER)]
        r = r[rng.random(r.size) < r / R_OUTER]
        out.append(r)
        total += r.size
    return np.concatenate(out)[:n]


def test_analysed_radii_clips_at_the_wall_and_drops_the_axis():
    # a sample a few ulp beyond R − a is the wall itself; r = 0 has an infinite weight 1/(2πr)
    r_outer = 8.4
    r = np.array([0.0, 1.0, np.nextafter(r_outer, 9.0), 3.0, 0.0, r_outer])
    out = kde.analysed_radii(r, r_outer)
    np.testing.assert_array_equal(out, [1.0, r_outer, 3.0, r_outer])
    assert np.all(out > 0) and out.max() <= r_outer
    P = kde.radial_kde(out, r_outer)  # what the radial KDE accepts
    assert np.isfinite(P.P).all()


def test_radial_kde_normalisation_and_w():
    rng = np.random.default_rng(1)
    r = _ring_samples(rng, 3000)
    dist = kde.radial_kde(r, R_OUTER)
    # closed-form normalisation; the trapezoid check is limited by Δ² P''·R ≈ 1e-9
    assert np.trapezoid(dist.P * 2 * np.pi * dist.r, dist.r) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(dist.W, 2 * np.pi * dist.r * dist.P)
    assert np.trapezoid(dist.W, dist.r) == pytest.approx(1.0, abs=1e-6)
    assert dist.r[0] == 0.0 and dist.r[-1] == pytest.approx(R_OUTER)
    exact = kde.radial_kde(r, R_OUTER, bandwidth=dist.bandwidth, grid=dist.r[::50])
    assert np.max(np.abs(exact.P - dist.P[::50])) <= dist.P_error_bound


def test_radial_kde_reflection_keeps_zero_slope_at_axis():
    # P is even in r; the reflected estimate has P'(0) = 0, so P(δ) − P(0) = O(δ²): shrinking δ ten
    # times shrinks the difference a hundred times (a non-zero slope would give ten).
    rng = np.random.default_rng(4)
    r = R_OUTER * np.sqrt(rng.random(20000))
    d = kde.radial_kde(r, R_OUTER, bandwidth=0.05, grid=[0.0, 1e-3, 1e-4])
    ratio = (d.P[1] - d.P[0]) / (d.P[2] - d.P[0])
    assert ratio == pytest.approx(100.0, rel=0.01)
    # (The level P(0) itself is not tested: with P(0) > 0 the weights 1/(2π r_i) give the estimate
    # at r = 0 a log-divergent variance; see the caveat in the module docstring.)


def test_radial_ise_falls_with_sample_size():
    # ISE = ∫ (P̂ − P)² 2πr dr with the SJ bandwidth decays like n^{-4/5}: a factor 0.025 for a
    # 100-fold larger sample.  Require the ordering of the seed-averaged ISE and a factor < 0.1.
    ise = {}
    for n in (500, 5000, 50000):
        vals = []
        for seed in range(3):
            r = _ring_samples(np.random.default_rng(100 * seed + 7), n)
            dist = kde.radial_kde(r, R_OUTER)
            err2 = (dist.P - _ring_density(dist.r)) ** 2
            vals.append(np.trapezoid(err2 * 2 * np.pi * dist.r, dist.r))
        ise[n] = np.mean(vals)
    assert ise[500] > ise[5000] > ise[50000]
    assert ise[50000] / ise[500] < 0.1


@pytest.mark.parametrize("seed", range(5))
def test_peak_features_within_reported_errors(seed):
    # r_max = r0 and b = 2σ√(2 ln 2) of the true P(r); the bootstrap errors must cover them at 3σ.
    rng = np.random.default_rng(seed)
    r = _ring_samples(rng, 20000)
    feats = kde.radial_peak_features(r, R_OUTER, n_resamples=60, seed=seed)
    assert feats.resampled == "samples"
    assert abs(feats.r_max - RING_R0) < 3 * feats.r_max_err
    assert abs(feats.b - RING_B) < 3 * feats.b_err
    assert 0 < feats.b_err < 0.05 * RING_B


def test_peak_features_bootstrap_over_runs():
    # With N = 10 runs the bootstrap error is itself estimated from 10 clusters, so the z-score is
    # Student-t distributed with N − 1 degrees of freedom: the 3-sigma (99.73%) level is t = 4.09.
    from scipy.stats import t as student_t

    n_runs = 10
    limit = student_t.ppf(1 - 0.0027 / 2, n_runs - 1)
    rng = np.random.default_rng(21)
    runs = [_ring_samples(rng, 2000) for _ in range(n_runs)]
    feats = kde.radial_peak_features(runs, R_OUTER, n_resamples=60, seed=1)
    assert feats.resampled == "runs"
    assert abs(feats.r_max - RING_R0) < limit * feats.r_max_err
    assert abs(feats.b - RING_B) < limit * feats.b_err


def test_peak_features_of_a_known_curve():
    r = np.linspace(0, 1, 4001)
    shape = kde.peak_features(r, np.exp(-0.5 * ((r - 0.4) / 0.07) ** 2))
    assert shape.r_max == pytest.approx(0.4, abs=1e-6)
    assert shape.b == pytest.approx(2 * 0.07 * math.sqrt(2 * math.log(2)), rel=1e-5)
    axis = kde.peak_features(r, np.exp(-0.5 * (r / 0.1) ** 2))
    assert axis.r_max == 0.0
    assert axis.b == pytest.approx(2 * 0.1 * math.sqrt(2 * math.log(2)), rel=1e-5)


def test_radial_histogram_on_given_edges_is_density_per_area():
    # counts over the annulus areas, normalised by all samples (also those beyond the last edge)
    r = np.array([0.5, 1.5, 1.5, 1.9, 2.5])
    h = kde.radial_histogram(r, 3.0, edges=[0.0, 1.0, 2.0])
    np.testing.assert_allclose(h.P, [0.2 / np.pi, 0.6 / (3 * np.pi)], rtol=1e-15)
    np.testing.assert_allclose(h.P_err * np.pi * np.array([1.0, 3.0]), np.sqrt([0.2 * 0.8 / 5, 0.6 * 0.4 / 5]))
    with pytest.raises(ValueError, match="edges must be strictly increasing within"):
        kde.radial_histogram(r, 3.0, edges=[0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="edges must be strictly increasing within"):
        kde.radial_histogram(r, 3.0, edges=[0.0, 4.0])
    with pytest.raises(ValueError, match="one of bin_width, bins and edges"):
        kde.radial_histogram(r, 3.0, bins=4, edges=[0.0, 1.0])


def test_radial_histogram_matches_truth_by_chi2():
    # The histogram's bins are exact annulus areas; compare with the bin-averaged true P by χ².
    rng = np.random.default_rng(9)
    r = _ring_samples(rng, 20000)
    hist = kde.radial_histogram(r, R_OUTER, bin_width=0.02)
    area = np.pi * np.diff(hist.edges**2)
    assert np.sum(hist.P * area) == pytest.approx(1.0, rel=1e-12)
    fine = np.linspace(0, R_OUTER, 40001)
    cum = np.concatenate([[0], np.cumsum(np.diff(fine) * 0.5 * (
        (_ring_density(fine) * 2 * np.pi * fine)[1:] + (_ring_density(fine) * 2 * np.pi * fine)[:-1]))])
    prob = np.diff(np.interp(hist.edges, fine, cum))
    expected = prob * r.size
    used = expected > 5
    chi2 = np.sum((hist.counts[used] - expected[used]) ** 2 / expected[used])
    from scipy.stats import chi2 as chi2_dist

    assert chi2 < chi2_dist.ppf(0.999, used.sum())


def test_conditional_mean_and_joint_distribution():
    # v = 1 − r² + noise(0.1): the conditional mean must be within 4 standard errors plus the
    # smoothing bias h²|m''|/2 = h² at radii with many samples.
    rng = np.random.default_rng(12)
    r = _ring_samples(rng, 20000)
    v = 1 - r**2 + rng.normal(0, 0.1, r.size)
    cm = kde.conditional_mean_kde(r, v, R_OUTER)
    sel = np.abs(cm.r - RING_R0) < 1.5 * RING_SIGMA
    truth = 1 - cm.r[sel] ** 2
    assert np.all(np.abs(cm.mean[sel] - truth) < 4 * cm.err[sel] + cm.bandwidth**2)
    # the error is the local standard deviation 0.1 over the local effective count
    np.testing.assert_allclose(cm.err[sel], 0.1 / np.sqrt(cm.n_local[sel]), rtol=0.1)
    joint = kde.joint_radial_velocity_kde(r, v, R_OUTER, n_r=200, n_v=200)
    integrate = np.trapezoid
    total = integrate(integrate(joint.P, joint.v, axis=1) * 2 * np.pi * joint.r, joint.r)
    assert total == pytest.approx(1.0, abs=2e-3)
    marg = joint.marginal_P()
    radial = kde.radial_kde(r, R_OUTER, bandwidth=joint.bandwidth_r)
    np.testing.assert_allclose(marg, radial(joint.r), atol=0.01 * marg.max())
    cmj = joint.conditional_mean()
    sel_j = np.abs(joint.r - RING_R0) < RING_SIGMA
    assert np.all(np.abs(cmj[sel_j] - (1 - joint.r[sel_j] ** 2)) < 0.02)


def test_isotropy_test():
    rng = np.random.default_rng(0)
    z, p = kde.isotropy_test(rng.uniform(0, 2 * np.pi, 5000))
    assert p > 1e-3
    z, p = kde.isotropy_test(rng.vonmises(0.0, 0.5, 5000))
    assert p < 1e-10


# ----------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    "call, fragment",
    [
        (lambda: kde.bw_sj([]), "empty"),
        (lambda: kde.bw_sj([1.0, np.nan, 2.0]), "finite"),
        (lambda: kde.bw_sj([2.0, 2.0, 2.0]), "equal"),
        (lambda: kde.bw_sj([1.0, 2.0, 3.0], [1.0, 0.0, 1.0]), "strictly positive"),
        (lambda: kde.bw_sj([1.0, 2.0, 3.0], [1.0, -1.0, 1.0]), "strictly positive"),
        (lambda: kde.bw_sj([1.0, 2.0, 3.0], [1.0, 1.0]), "same length"),
        (lambda: kde.bw_sj([1.0, 2.0, 3.0], method="lscv"), "method"),
        (lambda: kde.bw_silverman([1.0]), "at least 2"),
        (lambda: kde.kde_exact([0.0], [1.0, 2.0], -0.1), "bandwidth"),
        (lambda: kde.kde_exact([0.0], [1.0, 2.0], 0.1, support=(1.5, 3.0)), "inside the support"),
        (lambda: kde.radial_kde([0.1, -0.2, 0.3], 0.8), "strictly positive radii"),
        (lambda: kde.radial_kde([0.1, 0.0, 0.3], 0.8), "strictly positive radii"),
        (lambda: kde.radial_kde([0.1, 0.9, 0.3], 0.8), "r_outer"),
        (lambda: kde.radial_kde([0.1, 0.2], float("nan")), "r_outer"),
        (lambda: kde.radial_kde([0.3, 0.3, 0.3], 0.8), "equal"),
        (lambda: kde.radial_histogram([], 0.8), "empty"),
        (lambda: kde.conditional_mean_kde([0.1, 0.2, 0.3], [1.0, 2.0], 0.8), "same length"),
        (lambda: kde.select_bandwidth([1.0, 2.0], None, "magic"), "bandwidth"),
    ],
)
def test_bad_input_raises_clear_value_error(call, fragment):
    with pytest.raises(ValueError, match=fragment):
        call()


def test_error_message_names_parameter_and_value():
    with pytest.raises(ValueError) as info:
        kde.bw_sj([1.0, 2.0, 3.0], [1.0, -4.5, 1.0])
    msg = str(info.value)
    assert "weights" in msg and "-4.5" in msg and "strictly positive" in msg
    with pytest.raises(ValueError) as info:
        kde.radial_kde([0.1, -0.25], 0.8)
    assert "r[1]" in str(info.value) and "-0.25" in str(info.value)


# ----------------------------------------------------------------------------------------------
# long validation (opt-in)


@pytest.mark.validate
def test_bootstrap_error_coverage_over_many_seeds():
    # The z-scores (estimate − truth)/error over 60 seeds must have rms ≈ 1: accept [0.75, 1.35]
    # (the rms of 60 unit normals lies in [0.83, 1.17] with 99% probability; the bootstrap is known
    # to be slightly optimistic for mode-like statistics, Romano 1988).
    z_r, z_b = [], []
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        feats = kde.radial_peak_features(_ring_samples(rng, 10000), R_OUTER, n_resamples=80,
                                         seed=seed)
        z_r.append((feats.r_max - RING_R0) / feats.r_max_err)
        z_b.append((feats.b - RING_B) / feats.b_err)
    for z in (np.array(z_r), np.array(z_b)):
        rms = math.sqrt(np.mean(z**2))
        assert 0.75 < rms < 1.35
        assert abs(z.mean()) < 3 / math.sqrt(z.size) * 1.35
