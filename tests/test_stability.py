"""The stability matrix of issue 9 under ``pytest -m stability`` (about 22 minutes on 2 cores).

The cases and their invariant checks live in benches/stability_report.py (which also writes
docs/stability.md); here every case is run once and each of its checks must pass, except the
engine findings listed in KNOWN, which are asserted separately as ``xfail(strict=True)`` so that
they turn into failures once the engine is fixed.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys

import pytest

pytestmark = pytest.mark.stability

_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benches",
                     "stability_report.py")
_spec = importlib.util.spec_from_file_location("mpcflow_stability_report", _PATH)
report = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = report  # dataclasses look the module up
_spec.loader.exec_module(report)

CASES = dict(report.all_cases())

# (case key, check-name prefix): why it fails today (engine, crates/; see docs/stability.md)
KNOWN = {
    # Every finding of docs/stability.md up to engine a569b94+ is fixed and covered by a regression
    # test named after it. Session 11's ("re1-free", "free sphere: P(r) uniform") -- a free sphere at
    # Re = 1 depleted next to the wall -- was an artefact of the case: all runs started at one radius
    # and their early samples over-weighted it (session 12; the case now starts its runs from
    # stratified radii and takes its errors from their spread, see _stratified_starts).
}


@functools.lru_cache(maxsize=None)
def result(key):
    return report.run_case(key, CASES[key])


def _known(key, name):
    return any(key == k and name.startswith(prefix) for (k, prefix) in KNOWN)


@pytest.mark.parametrize("key", list(CASES))
def test_stability_case(key):
    res = result(key)
    assert not (res.error and not res.expected_error), res.error
    bad = [f"{c.name}: {c.figure}" for c in res.checks if c.ok is False and not _known(key, c.name)]
    assert not bad, f"{res.title}: " + "; ".join(bad)
    assert res.checks, "a case without checks"


@pytest.mark.parametrize("key,prefix", [
    pytest.param(k, p, marks=pytest.mark.xfail(strict=True, reason=r), id=f"{k}:{p}")
    for (k, p), r in KNOWN.items()])
def test_known_engine_finding(key, prefix):
    res = result(key)
    checks = [c for c in res.checks if c.name.startswith(prefix)]
    assert checks, f"no check named {prefix!r} in {key}"
    assert all(c.ok is not False for c in checks), "; ".join(f"{c.name}: {c.figure}" for c in checks)
