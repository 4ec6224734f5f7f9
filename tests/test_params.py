"""Parameter design for the channel (mpcflow.params; SPEC §1–2, paper sect. 2.3, Table 1, Fig. 3).

Long runs: ``pytest -m validate tests/test_params.py``.
"""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpcflow import Params
from mpcflow.errors import ParameterError
from mpcflow import params as design

# The paper's Table 1: (dt, lc, n, m, kBT, Re, Ma, Sc, nu) with the digits printed.
TABLE1 = [
    (0.1, 1.25, 10, 1, 1, 10, "0.10", "8.3", "0.62"),
    (0.1, 1.25, 10, 1, 1, 20, "0.19", "8.3", "0.62"),
    (0.1, 1.25, 10, 1, 1, 30, "0.29", "8.3", "0.62"),
    (0.1, 1.00, 10, 1, 1, 40, "0.26", "5.6", "0.42"),
]
R_PAPER = 25.0


@pytest.mark.parametrize("dt, lc, n, m, kbt, reynolds, ma, sc, nu", TABLE1)
def test_table1_digits(dt, lc, n, m, kbt, reynolds, ma, sc, nu):
    d = design.evaluate_parameters(reynolds, R_PAPER, lc, dt, n=n, m=m, kbt=kbt)
    assert f"{d.mach:.2f}" == ma
    assert f"{d.schmidt:.1f}" == sc
    assert f"{d.viscosity:.2f}" == nu
    assert d.admissible
    assert d.viscosity_source == "formula"


@pytest.mark.parametrize("dt, lc, n, m, kbt, reynolds, ma, sc, nu", TABLE1)
def test_table1_mach_is_u_max_over_c_s_and_equals_eq6(dt, lc, n, m, kbt, reynolds, ma, sc, nu):
    # Ma = u_max / c_s with u_max = Re nu / (2R) (paper sect. 2.3) ...
    d = design.evaluate_parameters(reynolds, R_PAPER, lc, dt, n=n, m=m, kbt=kbt)
    p = Params(lc=lc, n=n, dt=dt, m=m, kbt=kbt)
    u_max = reynolds * p.kinematic_viscosity() / (2 * R_PAPER)
    assert d.max_velocity == pytest.approx(u_max, rel=1e-12)
    assert d.mach == pytest.approx(u_max / math.sqrt(5 / 3), rel=1e-12)
    # ... which is the paper's eq. (6) written with the occupation factors (m = kBT = 1).
    c, s, dn = p.occupation_factors()
    lam = dt
    eq6 = math.sqrt(3 / 20) * reynolds / R_PAPER * (lam * (1 / c - 0.5) + lc**2 / lam * dn / 24)
    assert d.mach == pytest.approx(eq6, rel=1e-12)
    # Sc = nu/D; the printed eq. (7) lacks the 1/(1/s - 1/2) of its first term.
    sigma = 1 / s - 0.5
    corrected = (2 / c - 1) / (2 / s - 1) + lc**2 / lam**2 * dn / 24 / sigma
    printed = lc**2 / lam**2 * dn / 24 + (2 / c - 1) / (2 / s - 1)
    assert d.schmidt == pytest.approx(corrected, rel=1e-12)
    assert f"{printed:.1f}" != sc


@pytest.mark.parametrize("reynolds, lc", [(0.1, 1.25), (1, 1.25), (10, 1.25), (20, 1.25), (30, 1.25),
                                          (40, 1.0)])
def test_default_choice_reproduces_the_papers_parameters(reynolds, lc):
    d = design.design_channel(reynolds)
    assert (d.lc, d.dt, d.n) == (lc, 0.1, 10)
    assert d.admissible and d.mach < 0.3 and d.schmidt > 5
    assert d.body_force == pytest.approx(2 * d.viscosity**2 * reynolds / R_PAPER**3, rel=1e-12)
    # the cheaper candidate it passed over violates a bound
    if lc == 1.0:
        bigger = design.evaluate_parameters(reynolds, R_PAPER, 1.25, 0.1)
        assert not bigger.mach_ok and bigger.schmidt_ok


def test_default_candidates_divide_the_channel():
    assert design.default_cell_sizes(25.0) == (1.25, 1.0, 0.5, 0.25)
    for lc in design.default_cell_sizes(12.0, 120.0, min_cells_per_radius=10):
        assert (12.0 / lc) % 1 == 0 and (120.0 / lc) % 1 == 0 and 12.0 / lc >= 10


def test_design_cost_rule_prefers_cheapest_admissible():
    # with two time steps, the cheapest admissible candidate in particle-steps per viscous time wins
    d = design.design_channel(20, dt_candidates=(0.05, 0.1, 0.12))
    for lc in design.default_cell_sizes(R_PAPER):
        for dt in (0.05, 0.1, 0.12):
            other = design.evaluate_parameters(20, R_PAPER, lc, dt)
            if other.admissible:
                assert d.cost_per_viscous_time <= other.cost_per_viscous_time * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.01, 1000), st.floats(0.01, 10), st.floats(1, 1000))
def test_reynolds_body_force_round_trip(reynolds, nu, radius):
    g = design.body_force_from_reynolds(reynolds, nu, radius)
    assert design.reynolds_from_body_force(g, nu, radius) == pytest.approx(reynolds, rel=1e-12)
    u_max = design.max_velocity_from_reynolds(reynolds, nu, radius)
    assert g * radius**2 / (4 * nu) == pytest.approx(u_max, rel=1e-12)  # u_max = g R^2 / (4 nu)
    assert design.reynolds_from_max_velocity(u_max, nu, radius) == pytest.approx(reynolds, rel=1e-12)


def test_elementary_relations():
    assert design.sound_speed(2.0, 3.0) == pytest.approx(math.sqrt(10 / 9))
    assert design.mean_free_path(0.1, 4.0, 1.0) == pytest.approx(0.2)
    assert design.body_force_from_reynolds(0.0, 0.6, 25) == 0.0


@pytest.mark.parametrize("rule", ["at+a", "at-a"])
@pytest.mark.parametrize("n, kbt, m", [(10, 1, 1), (3.5, 2.0, 0.5), (40, 0.3, 2.0)])
def test_vectorised_transport_matches_engine(rule, n, kbt, m):
    tc = design.transport_coefficients(n, rule, kbt, m)
    rng = np.random.default_rng(7)
    for lc, dt in zip(rng.uniform(0.2, 3, 20), rng.uniform(0.01, 2, 20)):
        p = Params(lc=lc, n=n, dt=dt, m=m, kbt=kbt)
        assert tc.viscosity(lc, dt) == pytest.approx(p.kinematic_viscosity(rule), rel=1e-12)
        assert tc.self_diffusion(dt) == pytest.approx(p.self_diffusion(rule), rel=1e-12)
        assert tc.schmidt(lc, dt) == pytest.approx(p.schmidt(rule), rel=1e-12)


# ---------------------------------------------------------------------------- region (Fig. 3)


@pytest.mark.parametrize("reynolds", [10, 40])
def test_region_boundaries_inside_outside(reynolds):
    region = design.admissible_region(reynolds, R_PAPER)
    eps = 1e-6

    def numbers(lc, lam):
        d = design.evaluate_parameters(reynolds, R_PAPER, lc, lam)  # m = kBT = 1: dt = lambda
        return d.mach, d.schmidt

    checked = 0
    for lc, low, high, sc_max in zip(region.lc, region.lambda_mach_low, region.lambda_mach_high,
                                     region.lambda_schmidt_max):
        assert numbers(lc, sc_max * (1 - eps))[1] > 5 > numbers(lc, sc_max * (1 + eps))[1]
        if np.isfinite(low):
            assert numbers(lc, low * (1 + eps))[0] < 0.3 < numbers(lc, low * (1 - eps))[0]
            assert numbers(lc, high * (1 - eps))[0] < 0.3 < numbers(lc, high * (1 + eps))[0]
            checked += 1
        else:
            # no lambda satisfies Ma < 0.3: its minimum over lambda, 2 lc (alpha beta)^1/2, is above
            tc = design.transport_coefficients()
            nu_min = 2 * lc * math.sqrt(tc.alpha * tc.beta)
            assert reynolds * nu_min / (2 * R_PAPER) / math.sqrt(5 / 3) >= 0.3
    assert checked > 0


def test_region_masks_agree_with_pointwise_evaluation():
    region = design.admissible_region(40, R_PAPER)
    rng = np.random.default_rng(3)
    for _ in range(300):
        j, i = rng.integers(region.mean_free_path.size), rng.integers(region.lc.size)
        d = design.evaluate_parameters(40, R_PAPER, region.lc[i], region.dt[j])
        assert region.mach[j, i] == pytest.approx(d.mach, rel=1e-12)
        assert region.schmidt[j, i] == pytest.approx(d.schmidt, rel=1e-12)
        assert bool(region.admissible[j, i]) == d.admissible
    assert region.admissible.any() and not region.admissible.all()


def test_region_corner_is_the_largest_admissible_cell():
    region = design.admissible_region(40, R_PAPER)
    lc_star, lam_star = region.largest_cell_size, region.mean_free_path_at_largest
    # below the corner an admissible lambda exists, above it none (Sc needs lambda < kappa lc,
    # Ma needs lambda > lambda_-(lc)); the grid agrees
    for lc, expect in [(lc_star * (1 - 1e-4), True), (lc_star * (1 + 1e-4), False)]:
        r = design.admissible_region(40, R_PAPER, lc=[lc], mean_free_path=[1.0])
        lam_lo, lam_sc = r.lambda_mach_low[0], r.lambda_schmidt_max[0]
        assert (lam_lo < lam_sc) == expect
        probe = np.sqrt(lam_lo * lam_sc)
        assert r.contains(lc, probe) == expect
    assert region.lc[region.admissible.any(axis=0)].max() <= lc_star
    # Fig. 3 (Re = 40): the paper's lc = 1, lambda = 0.1 is inside, lc = 1.25 is not
    assert region.contains(1.0, 0.1) and not region.contains(1.25, 0.1)
    assert design.admissible_region(30, R_PAPER).contains(1.25, 0.1)
    assert 0 < lam_star < 1


def test_region_grows_as_reynolds_falls():
    big = design.admissible_region(10, R_PAPER).admissible
    small = design.admissible_region(40, R_PAPER).admissible
    assert np.all(big[small]) and big.sum() > small.sum()
    zero = design.admissible_region(0, R_PAPER)
    assert zero.mach_ok.all() and np.array_equal(zero.admissible, zero.schmidt_ok)


def test_region_plot(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    region = design.admissible_region(40, R_PAPER)
    ax = region.plot(points={"paper Re=40": (1.0, 0.1)})
    ax.figure.savefig(tmp_path / "fig3.png")
    assert (tmp_path / "fig3.png").stat().st_size > 0


# ------------------------------------------------------------------------ nothing admissible


def test_no_admissible_schmidt_message():
    with pytest.raises(ParameterError) as info:
        design.design_channel(40, radius=10)  # lc <= 0.5 at dt = 0.1: Sc too small
    msg = str(info.value)
    assert "Sc" in msg and "dt <" in msg and "Re = 40" in msg
    # the suggested dt does work for Sc at that lc
    lc, dt_max = (float(x) for x in re.search(r"at lc = ([0-9.]+) it needs dt < ([0-9.e-]+)", msg).groups())
    assert design.evaluate_parameters(40, 10, lc, 0.99 * dt_max).schmidt > 5


def test_no_admissible_mach_message_and_suggested_radius_works():
    with pytest.raises(ParameterError) as info:
        design.design_channel(40, radius=10, min_cells_per_radius=10, dt_candidates=(0.1, 0.05))
    msg = str(info.value)
    assert "Ma" in msg
    lc, dt, r_need, re_max = (float(x) for x in re.search(
        r"at lc = ([0-9.]+), dt = ([0-9.]+) it would hold for R > ([0-9.]+) or Re < ([0-9.]+)",
        msg).groups())
    assert not design.evaluate_parameters(40, 10, lc, dt).admissible
    assert design.evaluate_parameters(40, r_need * 1.001, lc, dt).admissible
    assert design.evaluate_parameters(re_max * 0.999, 10, lc, dt).admissible


def test_no_candidate_cell_size():
    with pytest.raises(ParameterError, match="lc_step"):
        design.design_channel(10, radius=10.1)
    with pytest.raises(ParameterError, match="does not divide"):
        design.design_channel(10, lc_candidates=(1.3,))


@pytest.mark.parametrize("kwargs, name", [
    (dict(reynolds=-1), "reynolds"), (dict(reynolds=float("nan")), "reynolds"),
    (dict(reynolds=10, radius=0), "radius"), (dict(reynolds=10, rule="srd"), "rule"),
    (dict(reynolds=10, n=0.5), "n"), (dict(reynolds=10, dt_candidates=()), "dt_candidates"),
    (dict(reynolds=10, dt_candidates=(-0.1,)), "dt_candidates"), (dict(reynolds=10, ma_max=0), "ma_max"),
    (dict(reynolds=10, viscosity="guess"), "viscosity"), (dict(reynolds=10, viscosity={(1.3, 0.1): 0.6}), "viscosity"),
    (dict(reynolds=10, viscosity={(1.25, 0.1): -0.6}), "viscosity"),
])
def test_bad_input(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        design.design_channel(**kwargs)


# ------------------------------------------------------------------------- measured viscosity


def test_measured_viscosity_mapping_and_error_propagation():
    nu, err = 0.59, 0.004
    d = design.design_channel(30, viscosity={(1.25, 0.1): (nu, err), (1.0, 0.1): 0.41})
    f = design.evaluate_parameters(30, R_PAPER, 1.25, 0.1)
    assert (d.lc, d.viscosity_source, d.viscosity) == (1.25, "measured", nu)
    assert d.viscosity_formula == pytest.approx(f.viscosity)
    assert d.mach == pytest.approx(f.mach * nu / f.viscosity, rel=1e-12)
    assert d.mach_error / d.mach == pytest.approx(err / nu)
    assert d.reynolds_error / d.reynolds == pytest.approx(2 * err / nu)
    assert d.body_force == pytest.approx(design.body_force_from_reynolds(30, nu, R_PAPER))
    assert d.schmidt == pytest.approx(nu / f.self_diffusion)


def test_measured_viscosity_callable_can_change_the_choice():
    # a fluid 10 % more viscous than the formula pushes Re = 30 at lc = 1.25 over Ma = 0.3
    d = design.design_channel(30, viscosity=lambda p: 1.1 * p.kinematic_viscosity())
    assert d.lc == 1.0 and d.mach < 0.3
    assert design.evaluate_parameters(30, R_PAPER, 1.25, 0.1, viscosity=1.1 * 0.6242).mach > 0.3


def test_design_params_object():
    d = design.design_channel(20)
    p = d.params()
    assert (p.lc, p.n, p.dt, p.m, p.kbt) == (d.lc, d.n, d.dt, d.m, d.kbt)
    assert d.particle_count == pytest.approx(10 * math.pi * 25**2 * 250 / 1.25**3)
    assert "Ma=0.19" in d.summary()


# ------------------------------------------------------------------------------- calibration


def test_calibration_at_minus_a_agrees_with_kinetic_theory():
    # For MPC-AT-a the kinetic theory holds to about 1 % at these parameters (README validation);
    # the calibration must agree within 3 % plus its own error, and that error must be small.
    p = Params(lc=1.25, n=10, dt=0.1)
    cal = design.calibrate_viscosity(p, rule="at-a", seed=11, cells=(4, 16, 4))
    assert cal.converged
    assert cal.viscosity_error < 0.02 * cal.viscosity
    assert abs(cal.relative_deviation) < 0.03 + 3 * cal.viscosity_error / cal.viscosity_formula
    assert cal.viscosity_formula == pytest.approx(p.kinematic_viscosity("at-a"))
    assert cal.particle_count == 10 * 4 * 16 * 4
    assert cal.cpu_seconds > 0 and cal.steps > 0
    assert cal.amplitude == pytest.approx(0.3, rel=0.1)


def test_calibration_bad_input():
    p = Params(lc=1.25, n=10, dt=0.1)
    with pytest.raises(ParameterError, match="relaxation_times"):
        design.calibrate_viscosity(p, relaxation_times=1)
    with pytest.raises(ParameterError, match="cells"):
        design.calibrate_viscosity(p, cells=(4, 0, 4))
    with pytest.raises(ParameterError, match="params"):
        design.calibrate_viscosity("lc=1")


@pytest.mark.validate
def test_calibration_at_plus_a_errors_are_honest_and_nu_below_formula():
    # Several seeds: the spread must match the reported errors (chi^2 test), and AT+a must lie a
    # few per cent below the kinetic theory (SPEC §2).
    from scipy import stats

    p = Params(lc=1.25, n=10, dt=0.1)
    cals = [design.calibrate_viscosity(p, seed=s, cells=(4, 16, 4)) for s in range(1, 7)]
    nu = np.array([c.viscosity for c in cals])
    err = np.array([c.viscosity_error for c in cals])
    w = 1 / err**2
    mean = np.sum(w * nu) / np.sum(w)
    chi2 = np.sum(w * (nu - mean) ** 2)
    print(f"\nAT+a nu = {mean:.4f} +- {1 / np.sqrt(w.sum()):.4f}, formula {cals[0].viscosity_formula:.4f};"
          f" chi2 = {chi2:.1f} / {nu.size - 1}")
    assert stats.chi2.sf(chi2, nu.size - 1) > 0.001
    assert -0.10 < mean / cals[0].viscosity_formula - 1 < 0


@pytest.mark.validate
def test_design_with_calibration():
    d = design.design_channel(30, viscosity="calibrate", calibration_options=dict(cells=(4, 16, 4)))
    assert d.viscosity_source == "calibrated" and d.calibration is not None
    assert d.lc == 1.25 and d.mach < 0.3
    assert d.viscosity_error == d.calibration.viscosity_error


@pytest.mark.validate
def test_design_with_calibration_skips_hopeless_candidates():
    # Re = 40: lc = 1.25 misses Ma by 29 % on the formula, beyond the slack: no run for it
    d = design.design_channel(40, viscosity="calibrate", calibration_options=dict(cells=(4, 16, 4)))
    assert d.lc == 1.0 and d.viscosity_source == "calibrated" and d.mach < 0.3
