"""The reproduction report: built from campaign results alone, and the committed one is current."""

import math
import os
import re

import numpy as np
import pytest

from mpcflow import reproduction as rp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "results")
DOCS = os.path.join(ROOT, "docs")


def test_zero_crossing_interpolates_and_propagates_the_neighbours_errors():
    r = np.array([0.0, 0.2, 0.4, 0.6])
    f = np.array([0.0, 1.0, -1.0, -3.0])
    e = np.array([0.1, 0.2, 0.2, 0.3])
    r0, s, i = rp.zero_crossing(r, f, e)
    assert i == 1 and r0 == pytest.approx(0.3)
    # r0 = r1 + f1 (r2 - r1)/(f1 - f2): derivatives -f2 dr/d^2 and f1 dr/d^2 with dr = 0.2, d = 2
    assert s == pytest.approx(math.hypot(0.2 * 1.0 / 4 * 0.2, 0.2 * 1.0 / 4 * 0.2))
    # no + -> - change: None (an inward force everywhere; an outward one everywhere)
    assert rp.zero_crossing(r, -np.abs(f) - 0.1, e) is None
    assert rp.zero_crossing(r, np.abs(f) + 0.1, e) is None


def test_point_estimates_pool_the_runs_blocking_errors_and_give_the_eq11_spread():
    rows = [{"kind": "constrained", "x": 1.0, "x_error": 0.3, "cpu_seconds": 3600.0},
            {"kind": "constrained", "x": 2.0, "x_error": 0.4, "cpu_seconds": 3600.0}]
    p = rp.Point(key=None, rows=rows, results_dirs=["", ""])
    e = p.est("x")
    assert e.mean == 1.5 and e.n == 2
    chi2 = (0.5 / 0.3) ** 2 + (0.5 / 0.4) ** 2
    assert e.chi2 == pytest.approx(chi2)
    # (0.3² + 0.4²)^½ / N, scaled by sqrt(chi2 / (N - 1)) as the runs scatter more than their errors
    assert e.error == pytest.approx(0.5 / 2 * math.sqrt(chi2))
    assert e.spread == pytest.approx(math.sqrt(0.5))      # eq. 11: σ of single runs, N - 1 = 1
    assert e.cpu_hours == pytest.approx(2.0)
    # runs that agree within their errors keep the pooled error
    rows[1]["x"], rows[1]["x_error"] = 1.1, 0.4
    e = p.est("x")
    assert e.chi2 < 1 and e.error == pytest.approx(0.5 / 2)


def test_the_pool_of_a_kind_and_size_scales_every_point_by_one_factor():
    def point(x2):
        rows = [{"kind": "constrained", "x": 1.0, "x_error": 0.1, "cpu_seconds": 1.0},
                {"kind": "constrained", "x": x2, "x_error": 0.1, "cpu_seconds": 1.0}]
        return rp.Point(key=None, rows=rows, results_dirs=["", ""])

    honest, scattered, single = point(1.1), point(1.5), point(1.0)
    single.rows.pop()
    pool = [honest, scattered, single]
    for p in pool:
        p.pool = pool
    # each point of two runs d apart: Σ ((x - x̄)/ε)² = 2 (d/2 / 0.1)²; the single run adds nothing
    chi2 = 2 * (0.05 / 0.1) ** 2 + 2 * (0.25 / 0.1) ** 2
    assert honest.pooled_chi2("x") == pytest.approx((chi2, 2))
    k = math.sqrt(chi2 / 2)
    for p in pool:   # the single run, which has no χ² of its own, gets the pool's factor too
        assert p.inflation("x") == pytest.approx(k)
        assert p.est("x").error == pytest.approx(math.sqrt(sum(0.1**2 for _ in p.rows)) / p.n * k)
    # a pool whose runs agree within their errors scales nothing
    honest.pool = scattered.pool = single.pool = [honest, single]
    assert honest.inflation("x") == 1.0 and honest.est("x").error == pytest.approx(0.1 * math.sqrt(2) / 2)


def test_the_resampled_crossing_error_grows_past_first_order_where_the_lifts_are_weak():
    r = np.array([0.0, 0.2, 0.4, 0.6])
    e = np.array([0.0, 0.1, 0.1, 0.1])
    strong = np.array([0.0, 2.0, -2.0, -6.0])
    s_lin = rp.zero_crossing(r, strong, e)[1]
    s_mc, frac = rp.resampled_crossing(r, strong, e, draws=20000)
    assert frac == 1.0 and s_mc == pytest.approx(s_lin, rel=0.1)   # resolved: first order holds
    weak = np.array([0.0, 0.1, -0.1, -0.6])
    s_lin = rp.zero_crossing(r, weak, e)[1]
    s_mc, frac = rp.resampled_crossing(r, weak, e, draws=20000)
    assert frac < 0.9 and s_mc > 0                                  # draws without a crossing exist
    # deterministic: the same seed gives the same error
    assert rp.resampled_crossing(r, weak, e) == rp.resampled_crossing(r, weak, e)


def test_numbers_are_printed_to_the_precision_of_their_error():
    assert rp.pm(0.0198, 0.22) == "0.02 ± 0.22"
    assert rp.pm(-1.966, 0.2) == "-1.97 ± 0.20"
    assert rp.pm(0.2954, 0.0011) == "0.2954 ± 0.0011"
    assert rp.pm(1234.0, 56.0) == "1234 ± 56"
    assert rp.pm(12362.0, 560.0) == "12360 ± 560"
    assert rp.sigmas(1.97) == "+2.0 σ" and rp.sigmas(-0.84, signed=False) == "-0.8 σ"


@pytest.mark.skipif(not rp.find_results([RESULTS]), reason="no committed campaign results")
def test_the_committed_reproduction_report_is_what_the_committed_results_give(tmp_path):
    pytest.importorskip("matplotlib")
    path = rp.make_reproduction([RESULTS], str(tmp_path))
    with open(path, encoding="utf-8") as f:
        fresh = f.read()
    with open(os.path.join(DOCS, rp.REPORT), encoding="utf-8") as f:
        committed = f.read()
    assert fresh == committed, ("docs/reproduction.md is stale: run `mpcflow report results/ --out docs/` "
                                "and commit it with the results")
    figs = sorted(os.listdir(os.path.join(tmp_path, rp.FIG_DIR)))
    assert figs == sorted(os.listdir(os.path.join(DOCS, rp.FIG_DIR)))
    for name in figs:
        assert f"({rp.FIG_DIR}/{name})" in committed


@pytest.mark.skipif(not rp.find_results([RESULTS]), reason="no committed campaign results")
def test_what_is_left_counts_the_recorded_runs_of_each_campaign():
    # the report's last table: each campaign's "CPU h spent" is the process time of its runs.csv rows
    from mpcflow.campaign import read_runs, row_cpu_hours

    with open(os.path.join(DOCS, rp.REPORT), encoding="utf-8") as f:
        text = f.read()
    assert "## What is left, and the paper at its own size" in text
    table = text[text.index("| campaign | what it runs |"):]
    table = table[:table.index("\n\n")].splitlines()
    for d in rp.find_results([RESULTS]):
        name = os.path.basename(d)
        row = [line for line in table if line.startswith(f"| `{name}` |")]
        assert len(row) == 1, name
        spent = float(row[0].split("|")[4])
        hours = sum(row_cpu_hours(r) for r in read_runs(d))
        assert spent == pytest.approx(hours, abs=0.05), name


def _synthetic_results(root, m=3.13, lag=1.68, noise=1e-3):
    """A results folder written by hand: a Poiseuille flow, held-sphere curves for three sizes with
    f/(ρν²) = Re² (a/R)^m r (0.5 - r) 40 (one of them also at Re/2), v̄_z(0) = u_max (1 - 0.5 (a/R)^lag),
    a free point."""
    from mpcflow.campaign import series_path, write_runs, write_series

    res = os.path.join(root, "synthetic")
    rng = np.random.default_rng(5)
    R, re, nu, rho = 10.0, 20.0, 0.41, 10.0
    umax, slip = 0.3, 0.01
    base = {"scene.channel.radius": R, "scene.channel.length": 4 * R, "scene.fluid.lc": 1.0,
            "scene.flow.reynolds": re, "nu": nu, "nu_error": 0.002, "nu_formula": 0.4226, "density": rho,
            "mach": 0.23, "cpu_seconds": 1800.0, "calibration_seconds": 0.0, "steps": 10000,
            "sample_every": 100, "particles": 12566}
    rows = []
    for run in range(2):
        row = dict(base, sweep="flow", label="base", run=run, kind="poiseuille", seed=run)
        row.update({"fit.max_velocity": umax, "fit.max_velocity_error": 1e-3, "fit.slip_fraction": slip,
                    "fit.slip_fraction_error": 1e-3, "fit.intercept": umax,
                    "fit.curvature": umax * (1 - slip) / R**2, "fit.reduced_chi2": 1.0})
        rows.append(row)
        edges = np.linspace(0, R, 11)
        rms = np.sqrt(0.5 * (edges[:-1] ** 2 + edges[1:] ** 2))
        u = umax - umax * (1 - slip) / R**2 * rms**2
        write_series(series_path(res, "flow", "base", run),
                     ["r_inner", "r_outer", "velocity", "velocity_error", "temperature", "temperature_error",
                      "density", "density_error"],
                     np.column_stack([edges[:-1], edges[1:], u, 0 * u + 1e-3, 0 * u + 1, 0 * u + 1e-3,
                                      0 * u + rho, 0 * u + 0.01]))
    for re_, a in ((re, 0.2), (re, 0.3), (re, 0.4), (re / 2, 0.3)):
        sweep = f"lift-a{a:g}" + ("" if re_ == re else f"-re{re_:g}")
        for r in (0.0, 0.1, 0.2, 0.4, 0.55):
            f = re_**2 * a**m * r * (0.5 - r) * 40
            for run in range(2):
                sign = 1 if run == 0 else -1
                label = f"r_over_R={r:g}"
                row = dict(base, sweep=sweep, label=label, run=run, kind="constrained", seed=run)
                row["scene.flow.reynolds"] = re_
                v = umax * (1 - 0.5 * a**lag) * (1 - r * r) + sign * 1e-6
                row.update({"scene.colloid.a_over_R": a, "scene.colloid.r_over_R": r,
                            "scene.colloid.neutral_buoyancy": True,
                            "lift_force_scaled": f + sign * noise, "lift_force_scaled_error": 2 * noise,
                            "axial_velocity": v, "axial_velocity_error": 1e-5, "local_flow_velocity": umax})
                rows.append(row)
                # the series behind the row: white block means whose error of the mean is about the row's
                lift = (f + rng.normal(0, 20 * noise, 100)) * rho * nu**2
                vz = v + rng.normal(0, 1e-4, 100)
                write_series(series_path(res, sweep, label, run), ["step", "lift_force", "axial_velocity"],
                             np.column_stack([np.arange(1, 101) * 100, lift, vz]))
    for run in range(2):
        row = dict(base, sweep="free", label="base", run=run, kind="free", seed=run)
        row.update({"scene.colloid.a_over_R": 0.3, "scene.colloid.r_over_R": 0.4,
                    "scene.colloid.neutral_buoyancy": True, "r_max": 4.8, "b": 1.2, "mean_r": 4.7})
        rows.append(row)
        r = np.clip(rng.normal(4.8, 0.5, 600), 0.05, 6.9)
        write_series(series_path(res, "free", "base", run), ["step", "r", "phi", "v_z"],
                     np.column_stack([np.arange(1, 601) * 500, r, 0 * r, 0 * r + 0.2]))
    write_runs(res, rows)
    return res


def test_the_report_recovers_the_equilibrium_and_the_exponents_of_synthetic_results(tmp_path):
    pytest.importorskip("matplotlib")
    res = _synthetic_results(str(tmp_path))
    text = open(rp.make_reproduction([res], str(tmp_path / "docs")), encoding="utf-8").read()
    # r_eq: linear interpolation between r/R = 0.4 (f ∝ 0.04) and 0.55 (f ∝ -0.0275)
    r_eq = 0.4 + 0.04 * 0.15 / (0.04 + 0.0275)
    assert f"r_eq/R at {r_eq:.3f}" in text and f"| {r_eq:.3f} ± " in text
    # m from three sizes at r/R = 0.1, fitted in f with its Δχ² = 1 interval
    assert re.search(r"\| R = 10, L = 4 R, lc = 1 \| 20 \| with M g \| 0\.1 \| 0\.2: [^|]*; 0\.3: [^|]*; 0\.4: [^|]* "
                     r"\| 3\.13 \(\+0\.00 −0\.00\) \|", text), "m row missing"
    # the lag exponent: v̄_z is nearly exact, so its error is the shared u_max's (σ = 0.001/√2 over two
    # runs) moving every lag together: shift u by ±σ and refit the three lags, weights 1/σ_ln l ∝ l
    lag = re.search(r"\(a/R\)\^([-0-9.]+) ± ([0-9.]+) from 3 sizes a/R \(σ_mean: ([0-9.]+) from v̄_z, "
                    r"([0-9.]+) from the u_max all of them share", text)
    assert lag, "lag exponent verdict missing"
    ex, exe, stat, shared = map(float, lag.groups())
    a = np.array([0.2, 0.3, 0.4])
    l0 = 0.5 * a**1.68
    su = 1e-3 / math.sqrt(2)
    slopes = [np.polyfit(np.log(a), np.log(1 - (1 - l0) * 0.3 / (0.3 + d)), 1, w=l0)[0] for d in (su, -su)]
    assert abs(ex - 1.68) < 0.01 and stat < 0.01
    assert shared == pytest.approx(abs(slopes[0] - slopes[1]) / 2, abs=0.01) and exe == pytest.approx(shared, abs=0.01)
    # f ∝ Re² by construction: the Re = 10 curve is a quarter of the Re = 20 one at every radius
    for where, radii in (("near the axis \\(the paper's claim\\)", "0.1, 0.2"),
                         ("over every radius run", "0.1, 0.2, 0.4, 0.55")):
        collapse = re.search(r"\*\*Verdict \(Re² collapse\), a/R = 0.3, with M g, [^*]*?, " + where
                             + r"\*\* \(r/R = ([0-9., ]+); share .*?\): the lower-Re lifts are t = ([0-9.]+) .*?"
                             r"n = ([0-9.]+) .*?: agrees", text)
        assert collapse, f"Re² collapse verdict {where} missing"
        assert collapse.group(1) == radii and float(collapse.group(2)) == pytest.approx(0.25, abs=1e-3)
        assert float(collapse.group(3)) == pytest.approx(2.0, abs=0.01)
    assert "slip u(R)/u_max" in text and "1.000 ± 0.071 %" in text
    # the summary at the top carries the sections' verdicts
    summary = text[text.index("## Summary"):text.index("Terms used throughout")]
    assert "| 11 | lag exponent" in summary and "| 10 | exponent m at r/R = 0.1" in summary
    assert "| 12 | free P(r) against Boltzmann" in summary and "| 9 | r_eq/R" in summary
    for fig in ("fig02_poiseuille", "fig09_lift", "fig10_collapse", "fig11_axial", "fig11_lag", "fig12_boltzmann",
                "error_vs_time"):
        assert os.path.isfile(tmp_path / "docs" / rp.FIG_DIR / f"{fig}.png"), fig
    assert "L1 distance of P(r) to Boltzmann" in text and "free − Boltzmann" in text
    # the free runs' r is N(4.8, 0.5) over R = 10: W(r) peaks at 4.8, P = W/(2πr) per unit area at the
    # root of r² − 4.8 r + 0.5² = 0; the pooled KDE finds it within its bootstrap σ and the smoothing
    peak = re.search(r"\| Re = 20, a/R = 0.3, with M g \| R = 10, L = 4 R, lc = 1 \| 2 \| ([0-9.]+) ± ([0-9.]+) ", text)
    assert peak, "free r_max row missing"
    r_pk, r_err = map(float, peak.groups())
    assert abs(r_pk - (4.8 + math.sqrt(4.8**2 - 4 * 0.5**2)) / 2 / 10) < 3 * r_err + 0.005 and r_err < 0.01
    assert "peaks at r/R = 0.4" in text and "**an annulus**" in text   # the free runs sit at r = 4.8 ± 0.5
    # a harmonic well of stiffness ∝ (a/R)^3.13 has the width ∝ (a/R)^(-3.13/2) (the paper's sect. 3.3)
    assert "b/R ∝ (a/R)^-1.57 ± 0.00" in text
    # the same zero crossing at every size (r_max unmoved), a stiffer well for the larger sphere (narrower)
    assert "a/R = 0.2 → 0.4: r_max/R 0.489 → 0.489" in text and "as the paper's, it narrows" in text
    # the paper's width law carried to R = 10 (ρ = 10, ν = 0.41) by (kBT/(ρν²R))^½, with Table 1's ν
    law = 0.314 * 0.3**-1.75 * 20**-0.92 * math.sqrt((10 / 1.25**3 * 0.62**2 * 25) / (10 * 0.41**2 * 10))
    assert f"| {law:.3f} (" in text and "Table 1's formula value" in text


def test_what_would_tell_m_is_the_fit_error_of_the_expected_lifts(tmp_path):
    # one size only: m cannot be fitted, and the report says how many runs per size would resolve it;
    # that number is checked against the weighted power-law fit of the expected lifts it lists
    from mpcflow import stats
    from mpcflow.reproduction.build import Reproduction
    from mpcflow.reproduction.lift import M_SIZES, M_TELL
    from mpcflow.reproduction.results import load_points

    res = _synthetic_results(str(tmp_path), noise=5.0)
    points = [p for p in load_points([res]) if p.key.kind != "constrained" or (p.key.a == 0.3 and p.key.re == 20)]
    rep = Reproduction(points, str(tmp_path / "docs"))
    rep.m_cost()
    row = [line for line in rep.lines if line.startswith("| R = 10")]
    assert len(row) == 1, rep.lines
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    f = np.array([float(x) for x in cells[4].split(",")])
    sig = np.array([float(x) for x in cells[5].split(",")])
    n = int(cells[7])
    assert cells[3].endswith("at r/R = 0.1")          # the first positive lift near the axis
    # the synthetic lift is Re² (a/R)^3.13 r (0.5 − r) 40: near the axis, linear in r, scaled by (a/R)^3.13
    np.testing.assert_allclose(f[1:] / f[0], (np.array(M_SIZES[1:]) / 0.3) ** 3.13, rtol=0.02)

    def sigma_m(runs):
        return stats.fit_power_law(f, np.array(M_SIZES), y_err=sig / math.sqrt(runs)).exponents_err[0]

    assert n > 1 and sigma_m(n) <= M_TELL * 1.05 and sigma_m(n - 1) > M_TELL * 0.95


def test_fig09_panels_vary_one_thing_each_and_hold_every_curve():
    from mpcflow.reproduction.lift import fig09_panels
    from mpcflow.reproduction.results import Curve, Key

    def curve(re=20.0, a=0.3, mg=False, R=12.0, L=48.0, lc=1.0):
        return Curve(Key("constrained", R, L, lc, re, a, math.nan, mg), [])

    sizes = [curve(a=a) for a in (0.3, 0.4, 0.5)]
    mg, paper, longer = curve(mg=True), curve(R=25.0, L=125.0, lc=1.25), curve(a=0.5, L=120.0)
    re10 = [curve(re=10.0, a=0.3), curve(re=10.0, a=0.5)]
    panels = fig09_panels(sizes + [mg, paper, longer] + re10)
    (_, a, zoom_a, _), (_, b, zoom_b, _), (_, c, _, by_size_c), (_, d, zoom_d, _) = panels
    curves_of = lambda members: [m[0].key for m in members]  # noqa: E731
    keys = lambda *cs: {c.key for c in cs}  # noqa: E731
    # (a) and (b): the sizes at the reference channel, (b) zoomed
    assert curves_of(a) == curves_of(b) == [c.key for c in sizes] and not zoom_a and zoom_b and zoom_d
    # (c): M g, the paper's resolution, the longer channel, each beside the reference curve of its a/R
    assert set(curves_of(c)) == keys(sizes[0], sizes[2], mg, paper, longer) and not by_size_c
    assert {m[0].key for m in c if m[2]} == keys(sizes[0], sizes[2])
    # (d): Re = 10 beside Re = 20 of the same sizes
    assert set(curves_of(d)) == keys(sizes[0], sizes[2], *re10)
    assert all(m[1].startswith(f"Re = {m[0].key.re:g}") for m in d)


def test_the_lag_exponent_carried_to_the_hydrodynamic_radius_is_that_of_a_law_in_a_h():
    from mpcflow.reproduction.velocity import HYDRODYNAMIC_DEFICIT_LC, hydrodynamic_exponent

    R, lc, gamma = 12.0, 1.0, 1.6
    a_R = np.array([0.2, 0.5])
    a_h = a_R * R - HYDRODYNAMIC_DEFICIT_LC * lc
    lag = 0.9 * (a_h / R) ** gamma
    # the exponent a fit against a/R sees (two sizes: the slope between them) is steeper ...
    seen = math.log(lag[1] / lag[0]) / math.log(a_R[1] / a_R[0])
    assert seen > gamma
    # ... and carried to a_h it is the law's own
    assert hydrodynamic_exponent(seen, a_R, R, lc) == pytest.approx(gamma, rel=1e-12)
    # the finer the cells, the smaller the correction
    assert seen > hydrodynamic_exponent(seen, a_R, 25.0, 1.25) > hydrodynamic_exponent(seen, a_R, R, lc)


def test_the_parabola_crossing_finds_the_stable_zero_of_the_nearest_radii():
    from mpcflow.reproduction.results import parabola_crossing

    r = np.array([0.0, 0.15, 0.3, 0.4, 0.5, 0.6])
    err = np.where(r > 0, 0.1, 0.0)
    # a parabola with zeros at 0.1 (unstable: the lift rises through it) and 0.45 (stable)
    f = -8.0 * (r - 0.1) * (r - 0.45)
    assert parabola_crossing(r, f, err, near=0.44) == pytest.approx(0.45, abs=1e-12)
    # a straight line: its zero, whatever the interpolant
    line = 1.0 - r / 0.42
    assert parabola_crossing(r, line, err, near=0.42) == pytest.approx(0.42, abs=1e-12)
    # two radii off the axis, or a lift that rises through zero: no systematic
    assert math.isnan(parabola_crossing(r[:3], f[:3], err[:3], near=0.2))
    assert math.isnan(parabola_crossing(r, -line, err, near=0.42))
