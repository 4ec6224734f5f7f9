"""docs/statistics.md against the code: every `mpcflow.…` name it gives exists in the installed
package, it names every public function of mpcflow.stats and every verdict the tests on correlated
runs give, each "`name` = value" is the value in the code, and it uses one way of naming (the full
dotted path). Fast: imports only, no simulation."""

import importlib
import inspect
import math
import os
import re

import pytest

import mpcflow

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(ROOT, "docs", "statistics.md")

#: a code span holding a dotted name (no spaces, slashes or file extensions)
_SPAN = re.compile(r"`([A-Za-z_][\w]*(?:\.[A-Za-z_]\w*)+)`")
#: "`mpcflow.x.NAME` = number", the number possibly on the next line
_VALUE = re.compile(r"`(mpcflow(?:\.[A-Za-z_]\w*)+)`\s*=\s*(-?\d+(?:\.\d+)?)")
#: the package's own modules, to catch a short form such as `stats.block_length`
_SHORT_ROOTS = {"stats", "kde", "boltzmann", "sweep", "report", "reproduction", "campaign", "run",
                "results", "text", "lift", "velocity", "distribution", "convergence", "overview"}


def _doc() -> str:
    with open(DOC, encoding="utf-8") as f:
        return f.read()


def _resolve(dotted: str):
    """The object a full dotted name points at: attributes first, submodules imported when needed."""
    parts = dotted.split(".")
    assert parts[0] == "mpcflow", dotted
    obj = mpcflow
    for i, part in enumerate(parts[1:], start=1):
        if hasattr(obj, part):
            obj = getattr(obj, part)
            continue
        if inspect.ismodule(obj):
            try:
                obj = importlib.import_module(".".join(parts[: i + 1]))
                continue
            except ImportError:
                pass
        raise AttributeError(f"{'.'.join(parts[:i])} has no {part!r}")
    return obj


def _named() -> set:
    return {m for m in _SPAN.findall(_doc()) if m.startswith("mpcflow.")}


def test_every_named_function_exists():
    names = _named()
    assert len(names) >= 60, f"only {len(names)} mpcflow names found: the pattern or the page changed"
    missing = {}
    for name in sorted(names):
        try:
            _resolve(name)
        except (AttributeError, ImportError) as exc:
            missing[name] = str(exc)
    assert not missing, "names in docs/statistics.md that the package lacks: " + "; ".join(
        f"{k} ({v})" for k, v in missing.items())


def test_one_naming_convention():
    """Names are written in full (`mpcflow.stats.block_length`), never as `stats.block_length`."""
    short = sorted({m for m in _SPAN.findall(_doc()) if m.split(".")[0] in _SHORT_ROOTS})
    assert not short, f"write these as full paths starting with mpcflow.: {short}"


def _public_functions(module):
    return {name for name, obj in vars(module).items()
            if not name.startswith("_") and inspect.isfunction(obj) and obj.__module__ == module.__name__}


def test_every_public_function_of_stats_is_named():
    import mpcflow.stats as stats

    public = _public_functions(stats)
    assert {"blocking_analysis", "block_length", "mean_autocorrelation_time"} <= public
    named = _named()
    unnamed = sorted(f for f in public if f"mpcflow.stats.{f}" not in named)
    assert not unnamed, f"public functions of mpcflow.stats that docs/statistics.md does not name: {unnamed}"


@pytest.mark.parametrize("cls", ["DistributionComparison", "AnnulusTest"])
def test_every_verdict_of_the_correlated_run_tests_is_named(cls):
    """The public methods and properties of the two tests' results are how their verdicts are read."""
    import mpcflow.boltzmann as bz

    klass = getattr(bz, cls)
    readers = {n for n, v in vars(klass).items()
               if not n.startswith("_") and (inspect.isfunction(v) or isinstance(v, property))}
    # the mean and spread of the null are summaries, not verdicts
    readers -= {"l1_null_mean", "l1_null_std"}
    assert readers
    named = _named()
    unnamed = sorted(r for r in readers if f"mpcflow.boltzmann.{cls}.{r}" not in named)
    assert not unnamed, f"{cls} readers that docs/statistics.md does not name: {unnamed}"


def test_the_functions_that_make_the_reported_errors_are_named():
    """The brief of the page: each error kind and verdict with the function that makes it."""
    required = [
        "mpcflow.stats.mean_over_runs", "mpcflow.sweep.Estimate", "mpcflow.sweep.combine",
        "mpcflow.reproduction.results.Point.est", "mpcflow.reproduction.results.Point.pooled_chi2",
        "mpcflow.reproduction.results.Point.inflation", "mpcflow.campaign.run_error",
        "mpcflow.kde.radial_kde", "mpcflow.kde.bw_sj", "mpcflow.kde.analysed_radii",
        "mpcflow.kde.peak_features", "mpcflow.kde.radial_kde_band", "mpcflow.kde.radial_histogram",
        "mpcflow.report._histogram_errors", "mpcflow.sweep.free_peak_bootstrap",
        "mpcflow.reproduction.results.zero_crossing", "mpcflow.reproduction.results.resampled_crossing",
        "mpcflow.boltzmann.LiftForceTable", "mpcflow.boltzmann.LiftForceInterpolant",
        "mpcflow.boltzmann.boltzmann_uncertainty", "mpcflow.boltzmann.CrossSectionLangevin",
        "mpcflow.boltzmann.compare_with_samples", "mpcflow.boltzmann.annulus_test",
        "mpcflow.reproduction.text.Z_RESOLVED", "mpcflow.reproduction.text.resolved",
        "mpcflow.reproduction.text.agreement", "mpcflow.report.error_vs_time",
        "mpcflow.reproduction.convergence.error_against_time",
    ]
    named = _named()
    assert not [r for r in required if r not in named]


def test_stated_values_are_the_code_values():
    """Each "`mpcflow.X` = v" on the page equals the code's value to the digits written."""
    found = _VALUE.findall(_doc())
    assert len(found) >= 4
    for name, text in found:
        value = _resolve(name)
        decimals = len(text.split(".")[1]) if "." in text else 0
        assert isinstance(value, (int, float)) and not isinstance(value, bool), name
        assert math.isclose(value, float(text), abs_tol=0.5 * 10.0 ** -decimals + 1e-12), (
            f"docs/statistics.md says {name} = {text}; the code has {value!r}")


def test_the_paper_equations_cited_are_the_ones_the_page_means():
    """Eq. (9) is the weighted KDE, eq. (10) the width, eq. (11) the spread, eqs. 13–15 the
    Boltzmann route: the page ties each to its section."""
    doc = _doc()
    sections = re.split(r"^## ", doc, flags=re.M)
    by_title = {s.split("\n", 1)[0]: s for s in sections}
    assert "eq. (11)" in by_title["1. Error kinds and how a point's runs are merged"]
    radial = by_title["3. The radial distribution P(r)"]
    assert "eq. 9" in radial and "eq. 10" in radial and "eq. 8" in radial
    assert "eq. 12" in by_title["4. Power-law fits"]
    assert any(t.startswith("6. The Boltzmann route (paper eqs. 13–15)") for t in by_title)
