"""Report: PNG figures a user can open and the tables from tiny runs of every kind; the error against
run time recovers σ√t on white noise; bad input names the option."""

import csv
import math
import os
import warnings

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from mpcflow.errors import ParameterError, StateError
from mpcflow.report import error_vs_time, main, make_report, parse_targets
from mpcflow.run import run_scene
from mpcflow.scene import Scene

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _text(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def _rows(path):
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def _scene(kind, **extra):
    d = {"name": f"tiny-{kind}", "kind": kind, "channel": {"radius": 4.0, "length": 4.0},
         "flow": {"reynolds": 2.0}, "run": {"seed": 3, "warmup": 20}}
    if kind != "poiseuille":
        d["colloid"] = {"a_over_R": 0.3, "r_over_R": 0.2}
    for k, v in extra.items():
        sec, key = k.split("__")
        d.setdefault(sec, {})[key] = v
    return Scene.from_dict(d)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    scenes = [_scene("poiseuille", run__steps=640, run__sample_every=5)]
    scenes += [_scene("constrained", colloid__r_over_R=r, run__steps=1600, run__sample_every=25)
               .with_overrides({"name": f"lift-r{r}"}) for r in (0.0, 0.2, 0.4)]
    scenes += [_scene("free", run__steps=2560, run__sample_every=20).with_overrides({"run.seed": s, "name": f"free-{s}"})
               for s in (3, 4)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in scenes:
            run_scene(s, out=str(out / f"{s.name}.h5"), progress=False, keep_checkpoint=False)
    return out


def test_white_noise_recovers_sigma_sqrt_t():
    rng = np.random.default_rng(1)
    sigma, every, tau = 2.0, 10, 1e-3          # one sample costs every*tau = 0.01 s
    series = [rng.normal(5.0, sigma, 8192) for _ in range(4)]
    sw = error_vs_time(series, every, tau)
    # σ(t) = σ_x / sqrt(t / (every tau)) = σ_x sqrt(every tau) t^-1/2
    assert sw.prefactor == pytest.approx(sigma * math.sqrt(every * tau), rel=0.08)
    assert sw.exponent == pytest.approx(-0.5, abs=0.06)
    assert sw.samples[0] == 8192 and sw.samples[-1] >= 32
    np.testing.assert_allclose(sw.seconds, sw.samples * every * tau)
    target = 0.001
    assert sw.time_to(target) == pytest.approx((sw.prefactor / target) ** 2)
    assert sw.steps_to(target) == pytest.approx(sw.time_to(target) / tau)
    # an AR(1) series with tau_int ~ 10: same law, larger prefactor (blocking sees the correlation)
    x = np.empty(8192)
    x[0] = 0.0
    e = rng.normal(0, 1, 8192)
    for i in range(1, x.size):
        x[i] = 0.9 * x[i - 1] + e[i]
    corr = error_vs_time(x, every, tau)
    iid = math.sqrt(np.var(x) * every * tau)
    assert corr.prefactor > 3 * iid


def test_report_figures_and_tables(runs, tmp_path):
    out = tmp_path / "rep"
    rep = make_report([str(runs)], str(out), target_error=["10%", "lift_force=0.5"])
    expected = {"fig02_poiseuille", "fig04_histogram", "fig06_P_of_r", "fig08_joint", "fig09_lift",
                "fig10_lift_re2", "fig11_axial", "fig12_boltzmann", "error_vs_time"}
    assert expected <= set(rep.figures)
    assert "fig07_peak" not in rep.figures            # needs two free points; there is one
    for name, path in rep.figures.items():
        with open(path, "rb") as f:
            head = f.read(8)
        assert head == PNG_MAGIC and os.path.getsize(path) > 5000, name
        import matplotlib.image

        img = matplotlib.image.imread(path)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and np.ptp(img) > 0
        assert rep.figure_cpu[name] > 0
    rows = _rows(out / "table.csv")
    quantities = {(r["figure"], r["quantity"]) for r in rows}
    assert {("fig02", "u_max"), ("fig02", "slip u(R)/u_max"), ("fig09", "f_lift/(rho nu^2)"),
            ("fig11", "v_z/u(r)"), ("fig06/07", "r_max/R"), ("fig12", "L1 distance Boltzmann vs simulated")} \
        <= quantities
    for r in rows:
        assert float(r["cpu_seconds"]) > 0 and r["error_kind"] != "" or r["figure"] == "fig12"
    md = _text(out / "report.md")
    assert "fig09_lift.png" in md and "| fig02 | u_max |" in md and "Error against run time" in md
    fits = _rows(out / "error_fits.csv")
    lift = [f for f in fits if f["observable"] == "lift_force"]
    assert len(lift) == 3 and all(float(f["target"]) == 0.5 for f in lift)
    for f in fits:
        t = float(f["target"])
        assert t > 0 and float(f["wall_seconds_to_target"]) == pytest.approx((float(f["A_wall"]) / t) ** 2, rel=1e-4)
    assert {f["observable"] for f in fits} == {"flux", "lift_force", "axial_velocity", "r"}
    assert len(_rows(out / "error_vs_time.csv")) >= 2 * len(fits)


def test_fig12_comparison_treats_the_free_samples_as_correlated(runs, tmp_path):
    """Regression: the Boltzmann-vs-simulation distance was bootstrapped as if the r samples were
    independent (noise level too small, a false disagreement); now in blocks of 2 tau_int, with the
    lift-force errors propagated, and the noise level from model runs with the free runs' tau_int."""
    import re

    rep = make_report([str(runs)], str(tmp_path / "rep"))
    row = next(r for r in rep.rows if r["quantity"] == "L1 distance Boltzmann vs simulated")
    m = re.search(r"block bootstrap \((\d+) samples = 2 tau_int, lift-force errors propagated\); noise alone "
                  r"\(model runs of tau_int ([0-9.]+) samples\) below ([0-9.]+) in 95 %, p = ([0-9.]+), no "
                  r"focusing told in (\d+) %: (agree|disagree|cannot tell)", row["error_kind"])
    assert m, row["error_kind"]
    block, tau, threshold, p = int(m.group(1)), float(m.group(2)), float(m.group(3)), float(m.group(4))
    assert block > 1 and row["error"] > 0 and threshold > 0 and 0 < p <= 1
    # the model runs are as correlated as the free runs: block = ceil(2 tau_int) of their mean tau_int;
    # calibrated within Sokal's noise of short runs
    assert tau == pytest.approx(block / 2, rel=0.3), row["error_kind"]


def test_report_only_what_exists(runs, tmp_path):
    files = [str(runs / f) for f in os.listdir(runs) if f.startswith("lift-")]
    rep = make_report(files, str(tmp_path / "lift"))
    assert set(rep.figures) == {"fig09_lift", "fig10_lift_re2", "fig11_axial", "error_vs_time"}


def test_cli_and_bad_input(runs, tmp_path, capsys):
    assert main([str(runs), "--out", str(tmp_path / "r"), "--target-error", "r=5%"]) == 0
    assert "fig02_poiseuille.png" in capsys.readouterr().out
    assert main([str(runs), "--out", str(tmp_path / "r"), "--target-error", "-1"]) == 2
    assert "--target-error" in capsys.readouterr().err
    assert main([str(runs), "--out", str(tmp_path / "r"), "--target-error", "nonsense=1"]) == 2
    err = capsys.readouterr().err
    assert "--target-error" in err and "lift_force" in err
    assert main([str(tmp_path / "missing"), "--out", str(tmp_path / "r")]) == 2
    assert "no such file" in capsys.readouterr().err
    with pytest.raises(StateError, match="no mpcflow run files"):
        make_report([str(tmp_path / "r")], str(tmp_path / "r2"))
    with pytest.raises(ParameterError, match="--target-error"):
        parse_targets(["5%%"])
    with pytest.raises(ParameterError, match="sample_every"):
        error_vs_time(np.random.default_rng(0).normal(size=100), 0, 1.0)
    with pytest.raises(ParameterError, match="at least 64"):
        error_vs_time(np.arange(40.0), 1, 1.0)
    from mpcflow.cli import main as cli_main

    assert cli_main(["report", str(runs), "--out", str(tmp_path / "c")]) == 0


# ----------------------------------------------------------------------------------------------
# --discard: leaving the start of each run out of the analysis


def _files(runs, prefix):
    return sorted(str(runs / f) for f in os.listdir(runs) if f.startswith(prefix) and f.endswith(".h5"))


def test_results_rebuilt_from_the_samples_match_the_run(runs):
    """The analysis recomputes /results from the samples exactly as the run did at its end (every kind)."""
    from mpcflow.run import analysis_results, load_run

    for prefix in ("tiny-poiseuille", "lift-r0.2", "free-3"):
        d = load_run(_files(runs, prefix)[0])
        datasets, attrs, groups = analysis_results(d)
        for k, v in d.results_attrs.items():
            if isinstance(v, str):
                assert attrs[k] == v
            else:
                np.testing.assert_allclose(np.asarray(attrs[k], float), np.asarray(v, float), rtol=1e-12,
                                           err_msg=f"{prefix}: {k}")
        for k, v in d.results.items():
            np.testing.assert_allclose(datasets[k], v, rtol=1e-12, err_msg=f"{prefix}: {k}")
        for g, values in d.results_groups.items():
            for k, v in values.items():
                if not isinstance(v, str):
                    np.testing.assert_allclose(groups[g][k], v, rtol=1e-12, equal_nan=True, err_msg=f"{g}.{k}")


def test_discard_steps_fraction_and_bad_values(runs):
    from mpcflow.run import Discard, discard_initial, load_run

    d = load_run(_files(runs, "lift-r0.2")[0])
    n, every, warm = d.samples["step"].size, int(d.attrs["sample_every"]), int(d.attrs["warmup_steps"])
    # counted from step 0: the warm-up alone drops nothing, each further block one sample
    assert discard_initial(d, warm).attrs["discarded_samples"] == 0
    t = discard_initial(d, warm + 10 * every)
    assert t.attrs["discarded_samples"] == 10 and t.attrs["samples"] == n - 10
    assert t.attrs["analysis_start_step"] == warm + 10 * every
    assert discard_initial(d, warm + 10 * every + 1).attrs["discarded_samples"] == 11   # a partly dropped block
    np.testing.assert_array_equal(t.samples["lift_force"], d.samples["lift_force"][10:])
    # the results are those of the kept samples
    assert t.results_attrs["lift_force"] == pytest.approx(d.samples["lift_force"][10:].mean(), rel=1e-12)
    assert t.results_attrs["axial_velocity"] == pytest.approx(d.samples["axial_velocity"][10:].mean(), rel=1e-12)
    h = discard_initial(d, "50%")
    assert h.attrs["discarded_samples"] == n // 2
    assert h.results_attrs["lift_force"] == pytest.approx(d.samples["lift_force"][n // 2:].mean(), rel=1e-12)
    assert d.attrs.get("discarded_samples") is None and d.samples["step"].size == n      # input untouched
    assert Discard.parse("1e3") == Discard.parse(1000) == Discard("steps", 1000.0)
    assert Discard.parse("0") == Discard.parse("0%") == Discard.parse(None) == Discard()
    for bad in ("-5", -5, "100%", "-1%", "abc", "5e", "2.5", True, 2.5):
        with pytest.raises(ParameterError, match="--discard"):
            Discard.parse(bad)
    with pytest.raises(ParameterError, match=r"--discard .*at least 16 must remain.*at most"):
        discard_initial(d, int(d.attrs["steps_done"]))
    with pytest.raises(ParameterError, match=r"--discard 99%: it would leave"):
        discard_initial(d, "99%")


def test_discarded_start_does_not_reach_the_free_analysis(runs, tmp_path):
    """A free run whose first 40% is replaced by a sphere parked at the wall (an initial drift): without
    --discard the peak of P(r) moves; with --discard the report's numbers are those of the untouched run,
    and --discard auto finds the parked part."""
    import shutil

    import h5py

    src = _files(runs, "free-3")[0]
    orig = tmp_path / "orig" / "free.h5"
    bad = tmp_path / "bad" / "free.h5"
    for p in (orig, bad):
        p.parent.mkdir()
        shutil.copy(src, p)
    with h5py.File(bad, "r+") as f:
        r = f["samples/r"]
        n = r.shape[0]
        k = int(0.4 * n)
        R, a = 4.0, 0.3 * 4.0
        wall = (R - a) * (0.97 + 0.01 * np.sin(np.arange(k)))       # near contact with the wall
        r[:k] = wall
    n_keep = n - int(0.5 * n)

    def numbers(path, discard):
        rep = make_report([str(path)], str(path.parent / f"rep-{discard}"), discard=discard)
        return {(row["figure"], row["quantity"]): row["value"] for row in rep.rows}, rep

    plain_orig, _ = numbers(orig, None)
    plain_bad, _ = numbers(bad, None)
    cut_orig, rep_o = numbers(orig, "50%")
    cut_bad, rep_b = numbers(bad, "50%")
    # The parked start changes the free analysis (which way the peak of P(r) per unit area moves
    # depends on the run: samples near the wall weigh 1/r); with --discard it has no influence.
    assert all(plain_bad[k] != plain_orig[k] for k in plain_orig if k[0] == "fig06/07")
    assert cut_bad == cut_orig                               # dropped samples have no influence at all
    assert [r["discarded_samples"] for r in rep_b.runs] == [n - n_keep]
    assert "trace_r" in rep_b.figures
    md = _text(rep_b.markdown)
    assert "the first 50% of each run's samples" in md and "| free | free.h5 |" in md
    # auto: the sphere parked at the wall for 40% of the run, then a stationary AR(1) wander about 0.4 R
    # (the tiny run itself still migrates outwards over its whole length, so it has no stationary part)
    rng = np.random.default_rng(2)
    x = np.empty(n)
    x[0] = 0.0
    for i in range(1, n):
        x[i] = 0.7 * x[i - 1] + rng.normal(0.0, 0.05 * R)
    with h5py.File(bad, "r+") as f:
        f["samples/r"][k:] = 0.4 * R + x[k:]
    _, rep_auto = numbers(bad, "auto")
    assert k <= rep_auto.runs[0]["discarded_samples"] <= k + n // 10   # all of the parked part, little more
    assert rep_auto.runs[0]["stationary"]
    assert main([str(bad), "--out", str(tmp_path / "cli"), "--discard", "120%"]) == 2
    assert main([str(bad), "--out", str(tmp_path / "cli"), "--discard", "auto"]) == 0


# ----------------------------------------------------------------------------------------------
# Fig. 7: peak position and width against a/R and Re, and the fit b/R = A (a/R)^alpha Re^beta


def test_fig07_power_law_fit_recovers_the_exponents_and_says_when_it_cannot(tmp_path):
    """The fit of the report on points that follow b/R = 7.84 (a/R)^-1.75 Re^-0.92 with 3% noise returns
    those exponents within errors (a swap of a/R and Re would fail); too few points give a note."""
    from mpcflow.report import _Builder

    rng = np.random.default_rng(5)
    rows = []
    for re_ in (10.0, 20.0, 40.0):
        for a in (0.2, 0.3, 0.4, 0.5):
            b = 7.84 * a**-1.75 * re_**-0.92
            rm = 0.7 - 0.5 * a + 0.001 * re_
            rows.append((re_, a, rm * (1 + 0.01 * rng.normal()), 0.01 * rm, b * (1 + 0.03 * rng.normal()), 0.03 * b))
    d = np.array(rows)
    bld = _Builder([], str(tmp_path), [])
    fit = bld._fit_b(d, [])
    assert fit is not None
    got = {r["quantity"]: r for r in bld.rows}
    alpha, beta = got["alpha"], got["beta"]
    assert abs(alpha["value"] + 1.75) < 3 * alpha["error"] and alpha["error"] < 0.1
    assert abs(beta["value"] + 0.92) < 3 * beta["error"] and beta["error"] < 0.1
    A = got["b/R = A (a/R)^alpha Re^beta: A"]
    assert abs(A["value"] - 7.84) < 3 * A["error"]
    bld._fit_rmax(d, [])
    slopes = [r for r in bld.rows if r["quantity"].endswith("c1 (slope)")]
    assert len(slopes) == 3 and all(abs(r["value"] + 0.5) < 3 * r["error"] for r in slopes)
    # one Re only: no fit, and a note that says what is missing
    few = _Builder([], str(tmp_path), [])
    assert few._fit_b(d[d[:, 0] == 10.0], []) is None
    assert any("2 values of a/R and 2 of Re" in n and "1 of Re" in n for n in few.notes)


def test_fig07_from_free_runs_of_four_points(runs, tmp_path):
    """End to end on real (tiny) free runs: 2 values of a/R x 2 of Re, 2 runs each: Fig. 7 is drawn, the
    points carry errors over their runs, and the power-law fit and the r_max lines are in the table."""
    out = tmp_path / "free4"
    out.mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for re_ in (2.0, 4.0):
            for a in (0.2, 0.3):
                if re_ == 2.0 and a == 0.3:
                    continue                                   # the fixture's free runs are this point
                for seed in (3, 4):
                    s = _scene("free", run__steps=2560, run__sample_every=20, colloid__a_over_R=a,
                               flow__reynolds=re_).with_overrides({"run.seed": seed, "name": f"f-{re_}-{a}-{seed}"})
                    run_scene(s, out=str(out / f"{s.name}.h5"), progress=False, keep_checkpoint=False)
    rep = make_report([str(out)] + _files(runs, "free-"), str(tmp_path / "rep"))
    assert "fig07_peak" in rep.figures
    rows = {(r["figure"], r["quantity"], r["point"]): r for r in rep.rows}
    rmax = [r for k, r in rows.items() if k[:2] == ("fig06/07", "r_max/R")]
    assert len(rmax) == 4 and all(r["n_runs"] == 2 and r["error"] > 0 for r in rmax)
    fit = [r for k, r in rows.items() if k[0] == "fig07"]
    names = {r["quantity"] for r in fit}
    if "alpha" in names:
        for q in ("b/R = A (a/R)^alpha Re^beta: A", "alpha", "beta"):
            r = next(r for r in fit if r["quantity"] == q)
            assert math.isfinite(r["value"]) and r["error"] > 0 and r["n_runs"] == 8
    else:                                 # b undefined in too many of these short runs: said so
        assert any("fig07" in n and "b/R" in n for n in rep.notes)
    # r_max lines for both Re, also where b is undefined in every run of a point (regression: such a
    # point was dropped from Fig. 7 and from the r_max fit)
    slopes = [r for r in fit if r["quantity"].endswith("c1 (slope)")]
    assert len(slopes) == 2 and all(math.isfinite(r["value"]) and r["error"] > 0 for r in slopes)


def test_fig04_histogram_errors_account_for_correlated_samples():
    """The histogram's error bars on a correlated series (AR(1), phi = 0.9, 2 tau_int ~ 19) match the true
    spread of the bins over independent series; the multinomial error (independent samples) is too small."""
    from scipy import signal

    from mpcflow import kde
    from mpcflow.report import _histogram_errors

    def series(rng, n=2000, phi=0.9):
        eps = rng.normal(size=n) * math.sqrt(1 - phi * phi)
        x = signal.lfilter([1.0], [1.0, -phi], eps, zi=[phi * rng.normal()])[0]
        return np.clip(0.45 + 0.06 * x, 1e-3, 0.7)

    rng = np.random.default_rng(4)
    hists = [kde.radial_histogram(series(rng), 0.7, bins=20) for _ in range(150)]
    P = np.array([h.P for h in hists])
    central = (P.mean(axis=0) > 0.5 * P.mean(axis=0).max())           # bins well inside the peak
    true_err = P.std(axis=0, ddof=1)[central]
    est, multi = [], []
    for _ in range(6):
        x = series(rng)
        h = kde.radial_histogram(x, 0.7, bins=20)
        err, how = _histogram_errors([x], h, 0.7)
        assert how.startswith("batch means")
        est.append(err[central])
        multi.append(h.P_err[central])
    ratio = np.mean(est, axis=0) / true_err
    assert np.all((ratio > 0.6) & (ratio < 1.6)) and 0.75 < np.median(ratio) < 1.3, ratio
    assert np.median(np.mean(multi, axis=0) / true_err) < 0.65          # independent-sample errors: too small
    assert np.median(np.mean(est, axis=0) / np.mean(multi, axis=0)) > 1.4
    # too few blocks: the multinomial error inflated by sqrt(2 tau_int)
    x = series(rng, n=400)
    h = kde.radial_histogram(x, 0.7, bins=10)
    err, how = _histogram_errors([x], h, 0.7, min_batches=50)
    assert how.startswith("multinomial") and np.all(err >= 3 * h.P_err)


# ----------------------------------------------------------------------------------------------
# what the figures show (issue 32): looked at through their artists


def _labels(ax):
    return [t.get_text() for t in (ax.get_legend().get_texts() if ax.get_legend() else [])]


def _inside_axes(fig, ax, legend):
    """Whether the legend's box overlaps the axes' box (in display coordinates)."""
    fig.canvas.draw()
    a = ax.get_window_extent()
    b = legend.get_window_extent()
    return not (b.y1 <= a.y0 or b.y0 >= a.y1 or b.x1 <= a.x0 or b.x0 >= a.x1)


@pytest.fixture(scope="module")
def drawn(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("drawn")
    rep = make_report([str(runs)], str(out), target_error=["lift_force=0.5"], keep_figures=True)
    yield rep
    import matplotlib.pyplot as plt

    plt.close("all")


def test_every_figure_has_labelled_axes_and_a_legend_that_covers_no_data(drawn):
    for name, fig in drawn.figure_objects.items():
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>" or not ax.axison or ax.get_position().width < 0.2:
                continue  # colour bars, insets, empty panels
            assert ax.get_xlabel() and ax.get_ylabel() or name == "trace_r", (name, ax.get_title())
            leg = ax.get_legend()
            if leg is not None:
                assert not _inside_axes(fig, ax, leg), name
        # a title fits the width of its figure
        fig.canvas.draw()
        width = fig.get_window_extent().width
        for text in [fig._suptitle] + [ax.title for ax in fig.axes]:
            if text is not None and text.get_text():
                assert text.get_window_extent().width <= 1.02 * width, (name, text.get_text())


def test_radial_kde_has_an_uncertainty_band(drawn):
    ax = drawn.figure_objects["fig06_P_of_r"].axes[0]
    bands = [c for c in ax.collections if type(c).__name__ in ("PolyCollection", "FillBetweenPolyCollection")]
    assert len(bands) == len(ax.lines) >= 1
    labels = _labels(ax)
    assert any("68 % band: block bootstrap" in t and "2τ_int" in t for t in labels)
    # the band contains the estimate and has a width
    line = ax.lines[0]
    x, y = line.get_data()
    verts = bands[0].get_paths()[0].vertices
    assert np.ptp(verts[:, 1]) > 0 and np.max(verts[:, 1]) >= np.max(y)


def test_histogram_empty_bins_are_upper_limits_not_zero_error_bars(drawn):
    ax = drawn.figure_objects["fig04_histogram"].axes[0]
    labels = _labels(ax)
    assert any(t.startswith("histogram") for t in labels)
    containers = [c for c in ax.containers if type(c).__name__ == "ErrorbarContainer"]
    bars = containers[0]
    # no drawn histogram point sits at zero with a zero-length bar
    y = bars.lines[0].get_ydata()
    segs = bars.lines[2][0].get_segments()
    lengths = np.array([abs(s[1][1] - s[0][1]) for s in segs])
    assert np.all(y > 0) and np.all(lengths > 0)
    if len(containers) > 1:
        assert any("upper limit" in t for t in labels)


def test_conditional_mean_is_drawn_only_where_there_are_samples(drawn, runs):
    from mpcflow.run import load_run

    fig = drawn.figure_objects["fig08_joint"]
    ax = fig.axes[0]
    mean = next(line for line in ax.lines if "conditional mean" in line.get_label())
    x, y = mean.get_data()
    x = np.asarray(x)[np.isfinite(y)]
    r = np.concatenate([load_run(os.path.join(runs, f)).samples["r"] for f in os.listdir(runs)
                        if f.startswith("free-")])
    R = 4.0
    assert x.size > 0 and x.min() >= r.min() / R - 1e-9 and x.max() <= r.max() / R + 1e-9
    assert any("± error" in t for t in _labels(ax))
    cbar = [a for a in fig.axes if a is not ax][0]
    assert "∫∫" in cbar.get_ylabel()


def test_error_vs_time_shows_its_fit_and_target_in_the_legend(drawn):
    fig = drawn.figure_objects["error_vs_time"]
    for ax in fig.axes:
        labels = _labels(ax)
        assert any(t.startswith("fit σ = A t^-½, A = ") for t in labels)
        assert len(ax.yaxis.get_majorticklabels()) >= 2
    lift = [ax for ax in fig.axes if "lift force" in ax.get_ylabel()]
    assert lift and any(t.startswith("target") for t in _labels(lift[0]))
    assert "★" in fig._suptitle.get_text()


def test_numbers_table_leads_with_the_free_sphere_position(drawn):
    md = _text(drawn.markdown)
    table = md[md.index("## Numbers"):md.index("## Error against run time")]
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line][1:]
    first_free = next(line for line in rows if "free" in line.split("|")[3])
    assert "| free | <r>/R |" in first_free and "| R |" in first_free
    assert "| unit |" in table and "| r [l] |" in md


def test_a_report_folder_holds_only_what_this_report_wrote(runs, tmp_path):
    out = tmp_path / "rep"
    make_report([str(runs)], str(out))
    assert (out / "fig12_boltzmann.png").exists()
    (out / "notes.txt").write_text("mine")
    files = [str(runs / f) for f in os.listdir(runs) if f.startswith("lift-")]
    rep = make_report(files, str(out))
    pngs = {f for f in os.listdir(out) if f.endswith(".png")}
    assert pngs == {os.path.basename(p) for p in rep.figures.values()}
    assert (out / "notes.txt").read_text() == "mine"
