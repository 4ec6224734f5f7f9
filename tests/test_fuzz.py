"""Fuzzing of the public Python API (issue 9): random and absurd parameters and arrays either run
and give results of the right size, or raise a documented exception (ParameterError, StateError,
ValueError, NumericalError; TypeError only for arguments of a non-numeric type). Never a crash, an
InternalError (a caught Rust panic), a hang (every example has a deadline; sizes are small) or a
silent wrong size.

Each of the 12 targets runs twice: 30 examples in the default suite (360 in all), and 1000 each
(12 000 in all) under ``pytest -m stability``. The default suite's examples are derandomized (the
same ones every run, so that CI does not fail at random on a new finding); the long run draws new
ones each time, and what it finds is pinned here. Set MPCFLOW_FUZZ_STATS=path to write the outcome
counts per target as JSON.

What the fuzzing found is pinned by the regression tests at the end (``xfail(strict=True)``: they
turn into failures once fixed, so that the marker is removed); the strategies keep clear of those
known inputs so that the fuzz targets stay meaningful.
"""

from __future__ import annotations

import collections
import json
import math
import os
import subprocess
import sys
import warnings
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import mpcflow
from mpcflow import Fluid, Params, boltzmann as bz, kde, params as design, stats

QUICK, LONG = 30, 1000
DEADLINE = timedelta(seconds=10)
OK_ERRORS = (mpcflow.ParameterError, mpcflow.StateError, mpcflow.NumericalError, ValueError)
MAX_FUZZ_PARTICLES = 20000
ENGINE_MAX_PARTICLES = 2**32 - 2

STATS = collections.defaultdict(collections.Counter)


@pytest.fixture(scope="module", autouse=True)
def _write_stats():
    # a runaway allocation becomes a MemoryError (a failing example) instead of the OOM killer
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = 8 * 2**30 if hard == resource.RLIM_INFINITY else min(hard, 8 * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (cap if soft == resource.RLIM_INFINITY else min(soft, cap), hard))
    yield
    resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
    path = os.environ.get("MPCFLOW_FUZZ_STATS")
    if path:
        with open(path, "w") as f:
            json.dump({k: dict(v) for k, v in STATS.items()}, f, indent=1, sort_keys=True)


def outcome(target, fn, *args, junk=False, extra=(), **kwargs):
    """Call fn; return (True, result) or (False, documented exception); fail on anything else."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = fn(*args, **kwargs)
    except mpcflow.InternalError as e:
        STATS[target]["InternalError"] += 1
        raise AssertionError(f"{target}: engine panic (InternalError): {e}") from e
    except OK_ERRORS + tuple(extra) as e:
        STATS[target][type(e).__name__] += 1
        return False, e
    except TypeError as e:
        if junk:
            STATS[target]["TypeError (junk input)"] += 1
            return False, e
        raise AssertionError(f"{target}: TypeError on numeric input: {e}") from e
    STATS[target]["ran"] += 1
    return True, out


def fuzz_pair(body, **strategies):
    """The same property as a quick default-suite test and a long stability-marker test."""
    common = dict(deadline=DEADLINE, database=None, suppress_health_check=list(HealthCheck))
    quick = settings(max_examples=QUICK, derandomize=True, **common)(given(**strategies)(body))
    long = pytest.mark.stability(settings(max_examples=LONG, derandomize=False, **common)(
        given(**strategies)(body)))
    return quick, long


SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 1.7976931348623157e308,
           math.nan, math.inf, -math.inf, 2.0**53, 1e-12]
num = st.one_of(st.floats(), st.integers(-2**62, 2**62), st.sampled_from(SPECIAL),
                st.floats(0.01, 100.0))
junk = st.one_of(st.text(max_size=3), st.none(), st.booleans(), st.lists(st.floats(), max_size=4),
                 st.just(object()), st.just(1 + 2j))
maybe_junk = st.one_of(num, num, num, junk)


def is_junk(*values):
    def bad(v):
        if isinstance(v, bool) or v is None or isinstance(v, (str, complex, list, tuple, dict)):
            return True
        return not isinstance(v, (int, float, np.floating, np.integer))
    return any(bad(v) for v in values)


# ----------------------------------------------------------------------------------------------
# Params


def _params_body(lc, n, dt, m, kbt, rule):
    ok, p = outcome("Params", Params, lc=lc, n=n, dt=dt, m=m, kbt=kbt, junk=is_junk(lc, n, dt, m, kbt))
    if not ok:
        return
    for v, name in ((p.lc, "lc"), (p.dt, "dt"), (p.m, "m"), (p.kbt, "kbt")):
        assert math.isfinite(v) and v > 0, (name, v)
    assert 1 <= p.n <= 1000
    ok, nu = outcome("Params.kinematic_viscosity", p.kinematic_viscosity, rule, junk=not isinstance(rule, str))
    if ok:
        assert not math.isnan(nu) and nu > 0


test_fuzz_params, test_fuzz_params_long = fuzz_pair(
    _params_body, lc=maybe_junk, n=st.one_of(maybe_junk, st.floats(1, 1000)), dt=maybe_junk, m=maybe_junk,
    kbt=maybe_junk, rule=st.one_of(st.sampled_from(["at+a", "at-a", "AT+A", "x", ""]), junk))


# ----------------------------------------------------------------------------------------------
# Fluid constructors


small_lc = st.one_of(st.sampled_from([1.0, 0.5, 1.25, 2.0]), st.floats(0.2, 3.0))
jitter = st.sampled_from([0.0, 0.0, 0.0, 1e-13, 0.3, -0.5, math.nan, math.inf, -1e300, 1e300])


def _expected_count(n, volume, lc):
    c = n * volume / lc**3 if math.isfinite(volume) else math.inf
    return round(c) if math.isfinite(c) else math.inf


def _box_body(lc, n, cells, jit, seed, rule, force, kolmogorov, threads):
    P = Params(lc=lc, n=n, dt=0.1)
    box = tuple(c * lc + j for c, j in zip(cells, jit))
    volume = float(np.prod(box)) if all(math.isfinite(b) for b in box) else math.inf
    count = _expected_count(n, volume, lc) if all(b > 0 for b in box) else 0
    assume(not (MAX_FUZZ_PARTICLES < count <= ENGINE_MAX_PARTICLES))  # would allocate a lot
    ok, fl = outcome("Fluid.periodic_box", Fluid.periodic_box, P, box=box, seed=seed, rule=rule, body_force=force,
                     kolmogorov=kolmogorov, threads=threads, junk=True)
    if not ok:
        return
    N = fl.particle_count
    assert abs(N - count) <= 1, (N, count, box)
    assert fl.positions().shape == (N, 3) and fl.velocities().shape == (N, 3)
    ok, _ = outcome("Fluid.step (box)", fl.step, 2)
    if ok:
        x = fl.positions()
        assert np.isfinite(x).all() and np.all(x >= 0) and np.all(x < np.array(fl.box))
        assert fl.particle_count == N


test_fuzz_periodic_box, test_fuzz_periodic_box_long = fuzz_pair(
    _box_body, lc=small_lc, n=st.one_of(st.sampled_from([1.0, 2.5, 3.0, 10.0]), st.floats(1, 30)),
    cells=st.one_of(st.tuples(*[st.integers(1, 6)] * 3), st.tuples(*[st.integers(-1, 6)] * 3)),
    jit=st.one_of(st.just((0.0, 0.0, 0.0)), st.tuples(jitter, jitter, jitter)),
    # two valid branches against one absurd group, so that most examples get past the argument checks
    seed=st.one_of(st.integers(0, 1000), st.integers(0, 2**64 - 1),
                   st.one_of(st.integers(-5, -1), st.just(2**64), junk)),
    rule=st.sampled_from(["at+a", "at-a"] * 4 + ["bogus"]),
    force=st.one_of(st.just((0.0, 0.0, 0.0)), st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
                    st.one_of(st.tuples(num, num, num), junk)),
    kolmogorov=st.one_of(st.none(), st.tuples(st.floats(-1, 1), st.floats(0.1, 2)), st.one_of(st.tuples(num, num), junk)),
    threads=st.one_of(st.none(), st.integers(1, 2), st.one_of(st.just(0), st.just(2000), st.text(max_size=2))))



def _box_valid_body(lc, n, cells, seed, rule, force):
    """Valid arguments, random geometry and drive: the constructed fluid must have the right size."""
    _box_body(lc, n, cells, (0.0, 0.0, 0.0), seed, rule, force, None, None)


test_fuzz_periodic_box_valid, test_fuzz_periodic_box_valid_long = fuzz_pair(
    _box_valid_body, lc=small_lc, n=st.floats(1, 30), cells=st.tuples(*[st.integers(1, 6)] * 3),
    seed=st.integers(0, 2**64 - 1), rule=st.sampled_from(["at+a", "at-a"]),
    force=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)))

def _channel_body(lc, n, radius, length_cells, jit, g, bounce, ghosts, rule, seed):
    P = Params(lc=lc, n=n, dt=0.1)
    length = length_cells * lc + jit
    if isinstance(radius, (int, float)) and not isinstance(radius, bool) and math.isfinite(radius) \
            and math.isfinite(length) and radius > 0 and length > 0:
        count = _expected_count(n, math.pi * radius * radius * length, lc)
    else:
        count = 0
    assume(not (MAX_FUZZ_PARTICLES < count <= ENGINE_MAX_PARTICLES))
    ok, fl = outcome("Fluid.channel", Fluid.channel, P, radius=radius, length=length, seed=seed, rule=rule, g=g,
                     bounce=bounce, ghosts=ghosts, junk=True)
    if not ok:
        return
    N = fl.particle_count
    assert abs(N - count) <= 1, (N, count)
    ok, _ = outcome("Fluid.step (channel)", fl.step, 2)
    if ok:
        x = fl.positions()
        assert np.isfinite(x).all()
        assert np.hypot(x[:, 0], x[:, 1]).max() < fl.radius
        assert x[:, 2].min() >= 0 and x[:, 2].max() < fl.length
        up = fl.wall_uptake()
        assert up["steps"] == 2 and up["bounce"].shape == (3,)


test_fuzz_channel, test_fuzz_channel_long = fuzz_pair(
    _channel_body, lc=small_lc, n=st.one_of(st.sampled_from([1.0, 3.0, 10.0]), st.floats(1, 20)),
    radius=st.one_of(st.floats(0.0, 8.0), st.floats(1.0, 6.0), num, junk), length_cells=st.integers(-1, 6),
    jit=st.one_of(st.just(0.0), st.just(0.0), jitter),
    g=st.one_of(st.floats(-1.0, 1.0), st.just(0.0), num, junk),
    bounce=st.sampled_from(["exact", "halves"] * 3 + ["x", None]),
    ghosts=st.one_of(st.booleans(), st.none(), st.integers(0, 1)), rule=st.sampled_from(["at+a", "at-a"]),
    seed=st.integers(0, 2**64 - 1))


# ----------------------------------------------------------------------------------------------
# colloid


def _colloid_body(scene, radius, position, mode, force, steps):
    P = Params(lc=1.0, n=5.0, dt=0.1)
    fl = Fluid.periodic_box(P, box=(6, 6, 6), seed=1) if scene == "box" else \
        Fluid.channel(P, radius=4.0, length=6.0, seed=1, body_force=1e-3)
    n0 = fl.particle_count
    ok, _ = outcome("Fluid.add_colloid", fl.add_colloid, radius, position=position, mode=mode, force=force,
                    junk=True)
    if not ok:
        assert fl.colloid() is None and fl.particle_count == n0
        return
    c = fl.colloid()
    assert c is not None and c["mode"] == mode and c["position"].shape == (3,)
    assert fl.particle_count <= n0
    ok, _ = outcome("Fluid.step (colloid)", fl.step, steps)
    if not ok:
        return
    c = fl.colloid()
    a = c["radius"]
    x = fl.positions()
    d = x - c["position"]
    if fl.scene == "box":
        d -= 6.0 * np.round(d / 6.0)
    else:
        d[:, 2] -= 6.0 * np.round(d[:, 2] / 6.0)
    moderate = np.abs(np.asarray(force, dtype=float)).max() <= 10.0  # larger: regression test below
    if moderate:
        assert np.sqrt((d**2).sum(axis=1)).min() >= a * (1 - 1e-12), "fluid inside the sphere"
    if fl.scene == "channel" and moderate:
        assert np.hypot(*c["position"][:2]) <= fl.radius - a + 1e-9, "sphere outside the channel"
    rec = fl.colloid_record()
    assert rec["steps"] == steps


test_fuzz_colloid, test_fuzz_colloid_long = fuzz_pair(
    _colloid_body, scene=st.sampled_from(["box", "channel"]),
    radius=st.one_of(st.floats(0.0, 4.0), num, junk),
    position=st.one_of(st.tuples(st.floats(-4, 8), st.floats(-4, 8), st.floats(-4, 8)), st.tuples(num, num, num),
                       junk),
    mode=st.sampled_from(["free", "constrained", "fixed", "other"]),
    force=st.one_of(st.just((0.0, 0.0, 0.0)), st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10)),
                    st.tuples(num, num, num)),
    steps=st.integers(0, 4))


# ----------------------------------------------------------------------------------------------
# arrays into a fluid


_FLUID = {}


def small_fluid():
    # a NumericalError (e.g. after absurd velocities) leaves a non-finite state: start afresh
    if "fl" not in _FLUID or not np.isfinite(_FLUID["fl"].velocities()).all():
        _FLUID["fl"] = Fluid.channel(Params(lc=1.0, n=3.0, dt=0.1), radius=2.0, length=3.0, seed=4)
    return _FLUID["fl"]


dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint16, np.bool_, np.float16])


@st.composite
def velocity_arrays(draw):
    N = small_fluid().particle_count
    shape = draw(st.one_of(st.just((N, 3)), st.just((N, 3)), st.just((3, N)), st.just((N,)), st.just((N, 3, 1)),
                           st.just((N - 1, 3)), st.just((N + 1, 3)), st.just((3 * N,)), st.just((1, 3 * N)),
                           st.just((0, 3)), hnp.array_shapes(min_dims=0, max_dims=3, max_side=8)))
    dtype = draw(dtypes)
    arr = draw(hnp.arrays(dtype, shape, elements=None if dtype != np.float64 else
                          st.one_of(st.floats(-1e6, 1e6), st.sampled_from(SPECIAL))))
    if draw(st.booleans()) and arr.ndim == 2 and arr.shape[0] > 1:
        arr = np.asfortranarray(arr)
    return arr


def _set_velocities_body(v):
    fl = small_fluid()
    N = fl.particle_count
    before = fl.velocities()
    ok, _ = outcome("Fluid.set_velocities", fl.set_velocities, v)
    if ok:
        a = np.asarray(v, dtype=np.float64)
        assert a.shape == (N, 3), f"accepted an array of shape {a.shape} for {N} particles"
        assert np.array_equal(fl.velocities(), a)
    else:
        assert np.array_equal(fl.velocities(), before), "a refused array changed the state"


test_fuzz_set_velocities, test_fuzz_set_velocities_long = fuzz_pair(_set_velocities_body, v=velocity_arrays())


def _observables_body(bins, steps, k):
    fl = small_fluid()
    N = fl.particle_count
    ok, h = outcome("Fluid.radial_profile", fl.radial_profile, bins, junk=not isinstance(bins, int))
    if ok:
        assert h.shape == (bins, 4), h.shape
        assert h[:, 0].sum() == N
    ok, _ = outcome("Fluid.step", fl.step, steps, junk=not isinstance(steps, int))
    ok, s = outcome("Fluid.shear_mode", fl.shear_mode, k, junk=True)
    assert fl.momentum().shape == (3,) and math.isfinite(fl.temperature())


test_fuzz_observables, test_fuzz_observables_long = fuzz_pair(
    _observables_body,
    # negative and > 2^64 bins raise OverflowError: pinned by the regression tests below
    bins=st.one_of(st.integers(0, 50), st.integers(10**6 - 2, 10**6 + 2), st.integers(10**7, 2**63),
                   st.floats(0, 10), st.text(max_size=2), st.none(), st.booleans()),
    steps=st.one_of(st.integers(-3, 3), st.floats(0, 3), st.none(), st.booleans()),
    k=st.one_of(st.floats(-10, 10), st.text(max_size=2)))


def _checkpoint_body(data, flips):
    fl = small_fluid()
    if data is None:
        b = bytearray(fl.checkpoint())
        for pos, bit in flips:
            if b:
                b[pos % len(b)] ^= 1 << bit
        data = bytes(b)
        changed = bool(flips) and bytes(b) != fl.checkpoint()
    else:
        changed = True
    ok, f2 = outcome("Fluid.from_checkpoint", Fluid.from_checkpoint, data, junk=not isinstance(data, bytes))
    if ok:
        assert not changed or f2.positions().shape == (f2.particle_count, 3)
        assert not changed, "a corrupted checkpoint was accepted"


test_fuzz_checkpoint, test_fuzz_checkpoint_long = fuzz_pair(
    _checkpoint_body, data=st.one_of(st.none(), st.none(), st.binary(max_size=200), st.text(max_size=5)),
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 7)), max_size=3))


# ----------------------------------------------------------------------------------------------
# analysis modules


samples = st.one_of(
    hnp.arrays(np.float64, st.integers(0, 60), elements=st.floats(-1e3, 1e3)),
    hnp.arrays(np.float64, st.integers(0, 60), elements=st.one_of(st.floats(0, 1), st.sampled_from(SPECIAL))),
    hnp.arrays(np.float64, st.integers(2, 60), elements=st.floats(1e-3, 1.0)),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=2, max_side=6), elements=st.floats(0, 1)),
    st.lists(st.floats(0, 1), max_size=5), junk)


def _kde_body(r, r_outer, bandwidth, bins):
    ok, P = outcome("kde.radial_kde", kde.radial_kde, r, r_outer, bandwidth=bandwidth, junk=True)
    if ok:
        assert P.r.shape == P.P.shape == P.W.shape and np.isfinite(P.P).all() and P.bandwidth > 0
        norm = np.trapz(P.P * 2 * np.pi * P.r, P.r) if hasattr(np, "trapz") else np.trapezoid(P.P * 2 * np.pi * P.r, P.r)
        assert abs(norm - 1) < 0.05, norm
    ok, H = outcome("kde.radial_histogram", kde.radial_histogram, r, r_outer, bins=bins, junk=True)
    if ok:
        assert H.counts.sum() == np.asarray(r, dtype=float).size
        assert H.P.shape == H.counts.shape == (H.edges.size - 1,)
    ok, h = outcome("kde.bw_sj", kde.bw_sj, r, junk=True)
    if ok:  # a spread below 1e-200 gives h = 0 (pinned by a regression test below)
        assert math.isfinite(h) and (h > 0 or np.ptp(np.asarray(r, dtype=float)) < 1e-200)
    ok, q = outcome("kde.weighted_quantile", kde.weighted_quantile, r, 0.5, junk=True)
    if ok and np.abs(np.asarray(r, dtype=float)).max() < 1e300:  # near the float limit: regression test below
        assert math.isfinite(float(q))


test_fuzz_kde, test_fuzz_kde_long = fuzz_pair(
    # finite absurd r_outer/bandwidth pairs are left out: a long run with them grew to 24 GB (not isolated)
    _kde_body, r=samples, r_outer=st.one_of(st.floats(0.5, 2.0), st.sampled_from([0.0, -1.0, math.nan, math.inf]),
                                            junk),
    bandwidth=st.one_of(st.just("sj"), st.sampled_from(["silverman", "scott", "bogus", 0.0, -1.0, math.nan]),
                        st.floats(1e-3, 1.0)),
    bins=st.one_of(st.none(), st.integers(-2, 60), st.floats(0, 10)))


def _stats_body(x, y):
    ok, b = outcome("stats.blocking_analysis", stats.blocking_analysis, x, junk=True)
    if ok:
        assert np.all(np.isfinite(np.asarray(b.mean))) and np.all(np.asarray(b.error) >= 0)
    ok, t = outcome("stats.autocorrelation_time", stats.autocorrelation_time, x, junk=True)
    ok, m = outcome("stats.mean_over_runs", stats.mean_over_runs, x, junk=True)
    if ok:  # a 2-D input gives one mean per column
        assert np.all(np.isfinite(np.asarray(m.mean)))
    try:
        ya = np.asarray(y, dtype=float)
        tiny = bool(np.any((ya > 0) & (ya < 1e-100)))
    except (TypeError, ValueError):
        tiny = False
    if not tiny:  # positive y below 1e-100 overflow in the fit (regression test below)
        ok, f = outcome("stats.fit_power_law", stats.fit_power_law, y, x, junk=True)


# values on a grid of 0.01 up to 1e4 plus non-finite and junk input: finite values near the float limits
# and spreads of 1e-221 break blocking_analysis (pinned by the regression tests below)
stat_samples = st.one_of(
    hnp.arrays(np.float64, st.integers(0, 60), elements=st.integers(-10**6, 10**6).map(lambda i: i / 100)),
    hnp.arrays(np.float64, st.integers(0, 40), elements=st.sampled_from([0.0, 1.0, 2.5, math.nan, math.inf])),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=2, max_side=6), elements=st.floats(0, 1)),
    st.lists(st.floats(0, 1), max_size=5), junk)
test_fuzz_stats, test_fuzz_stats_long = fuzz_pair(_stats_body, x=stat_samples, y=stat_samples)


def _boltzmann_body(r, f, kbt, r_wall, method, dt):
    ok, table = outcome("boltzmann.LiftForceTable", bz.LiftForceTable, r, f, junk=True)
    if not ok:
        return
    ok, dist = outcome("boltzmann.boltzmann_distribution", bz.boltzmann_distribution, table, kbt, r_wall, method,
                       junk=True)
    if ok:  # the peak is found lazily
        ok, r_max = outcome("BoltzmannDistribution.r_max", lambda: dist.r_max)
        if ok:
            assert math.isfinite(r_max) and 0 <= r_max <= dist.r_wall
    if isinstance(r_wall, (int, float)) and abs(r_wall) > 1e150:
        return  # r_wall**2 overflows in the Langevin drift (regression test below)
    ok, table0 = outcome("LiftForceTable.with_zero_axis_force", table.with_zero_axis_force)
    if not ok:
        return
    ok, lg = outcome("boltzmann.CrossSectionLangevin", bz.CrossSectionLangevin, table0,
                     mass=1.0, friction=1.0, kBT=kbt, r_wall=r_wall, dt=dt, junk=True)
    if ok:
        x0 = np.zeros((3, 2))
        ok, run = outcome("CrossSectionLangevin.run", lg.run, 20, x0, rng=1, extra=(FloatingPointError,))
        if ok:
            assert run.positions.shape == (21, 3, 2)
            assert np.all(np.hypot(run.positions[..., 0], run.positions[..., 1]) <= lg.r_wall * (1 + 1e-9))


grid = st.integers(2, 12).flatmap(lambda k: st.tuples(
    hnp.arrays(np.float64, k, elements=st.floats(0, 1.5), unique=True).map(np.sort),
    hnp.arrays(np.float64, k, elements=st.floats(-1e3, 1e3))))
def _boltzmann_grid_body(rf, kbt, r_wall, method, dt):
    _boltzmann_body(rf[0], rf[1], kbt, r_wall, method, dt)


test_fuzz_boltzmann, test_fuzz_boltzmann_long = fuzz_pair(
    _boltzmann_grid_body,
    rf=st.one_of(grid, st.tuples(samples, samples)), kbt=st.one_of(st.floats(1e-6, 10), num),
    r_wall=st.one_of(st.floats(0.1, 1.5), num), method=st.sampled_from(["linear", "pchip", "cubic", "x"]),
    dt=st.one_of(st.floats(1e-4, 0.1), num))


def _design_body(re, radius, lc, dt, n, ma_max):
    for v in (radius, lc, dt):  # |log10| > 50 overflows in evaluate_parameters (regression tests below)
        if isinstance(v, (int, float)) and math.isfinite(v) and v != 0 and not 1e-50 < abs(v) < 1e50:
            return
    ok, d = outcome("params.evaluate_parameters", design.evaluate_parameters, re, radius, lc, dt, n=n,
                    ma_max=ma_max, junk=True)
    if ok:
        assert d.admissible == (d.mach < d.ma_max and d.schmidt > d.sc_min)
        assert not math.isnan(d.mach)
    if not (isinstance(radius, (int, float)) and abs(radius) <= 1e4):
        return  # larger radii: the candidate search is linear in R (pinned by the regression test below)
    ok, c = outcome("params.design_channel", design.design_channel, re, radius=radius, n=n, ma_max=ma_max,
                    junk=True)
    if ok:
        assert c.admissible and c.mach < c.ma_max


test_fuzz_design, test_fuzz_design_long = fuzz_pair(
    _design_body, re=st.one_of(st.floats(0, 100), num), radius=st.one_of(st.sampled_from([5.0, 10.0, 25.0]), num),
    lc=st.one_of(st.floats(0.1, 3), num), dt=st.one_of(st.floats(0.01, 2), num),
    n=st.one_of(st.floats(1, 100), num), ma_max=st.one_of(st.just(0.3), num))


# ----------------------------------------------------------------------------------------------
# regression tests for what the fuzzing found (Python wrappers in fluid.py, not ours to edit, and
# the engine): each fails today, marked xfail(strict=True)


def _fluid():
    return Fluid.channel(Params(lc=1.0, n=3.0, dt=0.1), radius=2.0, length=2.0, seed=1)


def test_radial_profile_negative_bins_raises_parameter_error():
    with pytest.raises(mpcflow.ParameterError):
        _fluid().radial_profile(-1)


def test_radial_profile_huge_bins_raises_parameter_error():
    with pytest.raises(mpcflow.ParameterError):
        _fluid().radial_profile(2**70)


@pytest.mark.parametrize("ctor", ["box", "channel", "checkpoint"])
def test_negative_threads_raises_parameter_error(ctor):
    P = Params(lc=1.0, n=3.0, dt=0.1)
    with pytest.raises(mpcflow.ParameterError):
        if ctor == "box":
            Fluid.periodic_box(P, box=(2, 2, 2), seed=1, threads=-1)
        elif ctor == "channel":
            Fluid.channel(P, radius=2.0, length=2.0, seed=1, threads=-1)
        else:
            Fluid.from_checkpoint(_fluid().checkpoint(), threads=-1)


def test_step_beyond_u64_raises_parameter_error():
    with pytest.raises(mpcflow.ParameterError):
        _fluid().step(2**64)


def test_complex_velocities_are_refused():
    fl = _fluid()
    v = fl.velocities().astype(complex) + 1j
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(mpcflow.ParameterError):
            fl.set_velocities(v)


def test_params_refuses_bool():
    with pytest.raises((mpcflow.ParameterError, TypeError)):
        Params(lc=1.0, n=True, dt=0.1)


def test_oversized_fluid_raises_instead_of_aborting():
    code = (
        "import resource\n"
        "resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))\n"
        "import mpcflow\n"
        "from mpcflow import Fluid, Params\n"
        "try:\n"
        "    Fluid.periodic_box(Params(lc=1.0, n=10, dt=0.1), box=(1000, 1000, 100), seed=1, threads=1)\n"
        "except (mpcflow.ParameterError, MemoryError) as e:\n"
        "    print('raised', type(e).__name__)\n"
    )
    env = dict(os.environ, RUST_BACKTRACE="0")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0 and "raised" in proc.stdout, (proc.returncode, proc.stderr[-300:])


def test_design_channel_with_a_huge_radius_returns_promptly():
    code = "import mpcflow.params as d\ntry:\n    d.design_channel(10, radius=1e12)\nexcept ValueError:\n    pass\n"
    try:
        subprocess.run([sys.executable, "-c", code], timeout=20, check=True)
    except subprocess.TimeoutExpired:
        raise AssertionError("design_channel(10, radius=1e12) still running after 20 s") from None


def test_blocking_analysis_with_a_tiny_spread_raises_value_error_or_runs():
    x = np.r_[0.0, np.full(15, 1.35928526e-221)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = stats.blocking_analysis(x)
    assert math.isfinite(b.mean) and math.isfinite(b.error)


def test_blocking_analysis_of_huge_finite_values_is_finite_or_refused():
    x = np.r_[0.0, np.full(15, 1.79769313e308)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            b = stats.blocking_analysis(x)
        except ValueError:
            return
    assert math.isfinite(b.mean) and b.error > 0


# fixed in 668b99d (evaluate_parameters: powers by multiplication, ParameterError when not finite)
@pytest.mark.parametrize("kw", [dict(radius=5e-291), dict(radius=5.6e102), dict(lc=5e-291), dict(lc=5.6e102),
                                dict(dt=5.4e307)],
                         ids=["tiny-radius", "huge-radius", "tiny-lc", "huge-lc", "huge-dt-nan-mach"])
def test_evaluate_parameters_with_extreme_lengths_raises_parameter_error(kw):
    args = dict(reynolds=0.0, radius=5.0, lc=1.0, dt=1.0, n=1.0)
    args.update(kw)
    try:
        d = design.evaluate_parameters(**args)
    except mpcflow.ParameterError:
        return
    assert all(math.isfinite(x) for x in (d.mach, d.body_force, d.particle_count))  # huge dt: Ma = NaN


def test_bw_sj_of_a_subnormal_spread_is_positive_or_refused():
    try:
        h = kde.bw_sj(np.array([5e-324, 0.0]))
    except ValueError:
        return
    assert h > 0


def test_fit_power_law_with_a_tiny_value_runs_or_raises_value_error():
    try:
        stats.fit_power_law([1e-300, 1.0, 1.0, 1.0], [0.125, 0.25, 0.25, 0.25])
    except ValueError:
        pass


def test_langevin_with_a_huge_wall_radius_runs_or_is_refused():
    table = bz.LiftForceTable([0.0, 1.0], [0.0, 0.0])
    try:
        lg = bz.CrossSectionLangevin(table, mass=1.0, friction=1.0, kBT=1.0, r_wall=1.35e154, dt=0.0625)
    except ValueError:
        return
    lg.run(20, np.zeros((3, 2)), rng=1)


def test_external_force_on_a_free_sphere_keeps_the_fluid_out():
    P = Params(lc=1.0, n=5.0, dt=0.1)
    worst = math.inf
    for seed in (1, 2, 3):
        fl = Fluid.periodic_box(P, box=(6, 6, 6), seed=seed)
        fl.add_colloid(1.0, position=(0.0, 0.0, 0.0), mode="free", force=(0.0, 0.0, 200.0))
        for _ in range(5):
            fl.step(1)
            d = fl.positions() - fl.colloid()["position"]
            d -= 6.0 * np.round(d / 6.0)
            worst = min(worst, float(np.sqrt((d**2).sum(axis=1)).min()))
    assert worst >= 1.0 - 1e-12, worst


def test_radial_kde_of_radii_near_the_float_limit_is_normalised():
    # Regression (fuzz_kde_long): at r = 2.2e-309 the weights 1/(2πr) are 7e307 each, three of them
    # summed to inf, every normalised weight was 0 and the normalisation divided by zero.
    P = kde.radial_kde(np.full(3, 2.22507386e-309), 1.0, bandwidth=1.0)
    assert np.isfinite(P.P).all() and P.n_eff == pytest.approx(3.0)
    trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2 has only trapz
    norm = trapezoid(P.P * 2 * np.pi * P.r, P.r)
    assert abs(norm - 1) < 1e-3, norm


def test_radial_kde_with_a_bandwidth_near_the_float_limit_is_refused():
    # Regression (fuzz_kde_long): the weights concentrate on r = 2.2e-313, Silverman's bandwidth is
    # 7e-309, and the binned grid's node count overflowed (OverflowError) instead of being refused.
    # The refusal comes without floating-point warnings on the way (the normalisation's overflow
    # to ±inf is its exact limit).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="grid nodes for bandwidth"):
            kde.radial_kde([1.0, 2.2250738585072014e-308, 2.2250738585e-313], 1.0, bandwidth="silverman")


def test_weights_summing_past_the_float_limit_normalise():
    w = np.full(4, 1e308)
    assert kde.effective_sample_size(w) == pytest.approx(4.0)
    assert kde.weighted_mean([1.0, 2.0, 3.0, 4.0], w) == pytest.approx(2.5)


def test_mean_over_runs_near_the_float_limit_is_finite():
    # Regression (fuzz_stats_long): the mean of two runs of 8.99e307 was inf (the sum overflowed).
    m = stats.mean_over_runs([8.988465674311579e307, 8.98846567431158e307])
    assert m.mean == pytest.approx(8.98846567431158e307, rel=1e-15)
    assert math.isfinite(m.spread) and math.isfinite(m.error_of_mean)


def test_weighted_quantile_of_huge_finite_values_is_finite():
    q = kde.weighted_quantile([0.0, 0.0, 5.992310449541053e307, 5.992310449541053e307], 0.5)
    assert math.isfinite(float(q))


def test_boltzmann_distribution_at_a_vanishing_temperature_is_fast():
    # Regression (fuzz_boltzmann_long): at kBT = 1e-300 the peak is far narrower than double
    # precision resolves; the grid refinement ran all 40 rounds on a growing grid (26 s) instead of
    # stopping at the resolution limit.
    table = bz.LiftForceTable([0.0, 0.15, 0.26259944, 0.3, 1.17915532], [0.0, 160.21022256, -970.49806222, 0.0, 0.0])
    dist = bz.boltzmann_distribution(table, 1e-300, 51.625930577304906, "linear")
    r_max = dist.r_max
    assert dist.r_grid.size < 100 * 2001  # was 2.1e6 points after 40 rounds of refinement
    # The zero of the force between 0.15 and 0.26 (linear interpolation), where the peak sits.
    r0 = 0.15 + 160.21022256 / (160.21022256 + 970.49806222) * (0.26259944 - 0.15)
    assert abs(r_max - r0) < 1e-9
