"""The reproduction report: built from campaign results alone, and the committed one is current."""

import math
import os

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
    p = rp.Point(key=None, rows=rows, results_dir={0: "", 1: ""})
    e = p.est("x")
    assert e.mean == 1.5 and e.n == 2
    assert e.error == pytest.approx(0.5 / 2)              # (0.3² + 0.4²)^½ / N
    assert e.spread == pytest.approx(math.sqrt(0.5))      # eq. 11: σ of single runs, N - 1 = 1
    assert e.chi2 == pytest.approx((0.5 / 0.3) ** 2 + (0.5 / 0.4) ** 2)
    assert e.cpu_hours == pytest.approx(2.0)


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
