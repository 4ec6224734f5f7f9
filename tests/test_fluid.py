"""The MPCD fluid in a periodic box through the Python API: conservation laws, thermostat,
determinism, bad input (issue 2)."""

import numpy as np
import pytest

import mpcflow
from mpcflow import Fluid, Params


def small_fluid(rule="at+a", seed=7, box=(5.0, 5.0, 5.0), **kw):
    return Fluid.periodic_box(Params(lc=1.0, n=10, dt=0.1), box=box, seed=seed, rule=rule, **kw)


@pytest.mark.parametrize("rule", ["at+a", "at-a"])
def test_collision_and_streaming_conserve_momentum(rule):
    fl = small_fluid(rule)
    v = fl.velocities()
    v += np.array([0.5, -0.3, 0.2])  # a net drift so that the momentum is not zero
    fl.set_velocities(v)
    p0 = fl.momentum()
    fl.step(200)
    p1 = fl.momentum()
    assert np.linalg.norm(p1 - p0) <= 1e-9 * np.linalg.norm(p0)


@pytest.mark.parametrize("rule", ["at+a", "at-a"])
def test_body_force_adds_exactly_n_m_g_dt_per_step(rule):
    g = np.array([1e-3, 0.0, -2e-3])
    fl = small_fluid(rule, body_force=g)
    p0 = fl.momentum()
    steps = 150
    fl.step(steps)
    expect = p0 + fl.particle_count * fl.params.m * g * fl.params.dt * steps
    assert np.linalg.norm(fl.momentum() - expect) <= 1e-9 * np.linalg.norm(expect)


def test_temperature_stays_at_kbt_within_error():
    # 1e4 steps; the error of the mean temperature comes from a blocking analysis of the series.
    fl = small_fluid("at+a", box=(6.0, 6.0, 6.0), seed=3)
    temps = []
    for _ in range(10_000):
        fl.step(1)
        temps.append(fl.temperature())
    temps = np.asarray(temps)
    mean, err = blocked_mean_error(temps)
    assert abs(mean - fl.params.kbt) < 4.0 * err, (mean, err)
    # The error is that of ~N·steps thermal samples, not vanishingly small nor huge.
    assert 0.2 * np.sqrt(2 / 3 / fl.particle_count / temps.size) < err < 0.05


def blocked_mean_error(x):
    """Mean and its error by Flyvbjerg-Petersen blocking (largest error over the levels that keep
    at least 32 blocks)."""
    x = np.asarray(x, dtype=float)
    best = x.std(ddof=1) / np.sqrt(x.size)
    while x.size >= 64:
        x = 0.5 * (x[: x.size // 2 * 2 : 2] + x[1 : x.size // 2 * 2 : 2])
        best = max(best, x.std(ddof=1) / np.sqrt(x.size))
    return float(np.mean(x)), best


def test_same_seed_same_bits_for_one_and_two_threads():
    a = small_fluid(seed=11, threads=1, body_force=(1e-3, 0, 0))
    b = small_fluid(seed=11, threads=2, body_force=(1e-3, 0, 0))
    a.step(30)
    b.step(30)
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.velocities(), b.velocities())
    c = small_fluid(seed=12, threads=2, body_force=(1e-3, 0, 0))
    c.step(30)
    assert not np.array_equal(a.velocities(), c.velocities())


def test_stepping_in_pieces_equals_stepping_at_once():
    a = small_fluid(seed=5)
    b = small_fluid(seed=5)
    a.step(20)
    for _ in range(4):
        b.step(5)
    assert np.array_equal(a.velocities(), b.velocities())
    assert a.steps_done == b.steps_done == 20
    assert a.time == pytest.approx(2.0)


def test_arrays_have_id_order_and_stay_in_box():
    fl = small_fluid()
    x0 = fl.positions()
    fl.step(1)
    x1 = fl.positions()
    assert x1.shape == (fl.particle_count, 3) and x1.dtype == np.float64
    # Rows follow particles: one step moves each by about lambda = 0.1, not by the box size.
    d = np.abs(x1 - x0)
    d = np.minimum(d, 5.0 - d)
    assert np.max(np.linalg.norm(d, axis=1)) < 1.0
    fl.step(50)
    x = fl.positions()
    assert np.all(x >= 0) and np.all(x < 5.0)


def test_set_velocities_round_trip():
    fl = small_fluid()
    v = np.random.default_rng(0).normal(size=(fl.particle_count, 3))
    fl.set_velocities(v)
    assert np.array_equal(fl.velocities(), v)


def test_nearly_empty_cells_at_low_density():
    # n = 1: a third of the cells are empty, a third hold a single particle.
    fl = Fluid.periodic_box(Params(lc=1.0, n=1.0, dt=0.1), box=(8, 8, 8), seed=2)
    p0 = fl.momentum()
    fl.step(200)
    assert np.all(np.isfinite(fl.velocities()))
    assert np.linalg.norm(fl.momentum() - p0) < 1e-9 * fl.particle_count


@pytest.mark.parametrize(
    "kwargs, names",
    [
        (dict(lc=-1.0), "lc"),
        (dict(dt=0.0), "dt"),
        (dict(n=0.5), "n"),
        (dict(kbt=float("nan")), "kbt"),
        (dict(m=float("inf")), "m"),
    ],
)
def test_bad_params_name_the_parameter(kwargs, names):
    with pytest.raises(mpcflow.ParameterError, match=names):
        Params(**kwargs)


def test_bad_fluid_input_raises_clear_errors():
    p = Params(lc=1.25, n=10, dt=0.1)
    with pytest.raises(mpcflow.ParameterError, match=r"box\[1\].*multiple of lc"):
        Fluid.periodic_box(p, box=(5.0, 6.0, 5.0), seed=1)
    with pytest.raises(mpcflow.ParameterError, match="seed"):
        Fluid.periodic_box(p, box=(5.0, 5.0, 5.0), seed=-1)
    with pytest.raises(mpcflow.ParameterError, match="rule"):
        Fluid.periodic_box(p, box=(5.0, 5.0, 5.0), seed=1, rule="srd")
    with pytest.raises(mpcflow.ParameterError, match="body_force"):
        Fluid.periodic_box(p, box=(5.0, 5.0, 5.0), seed=1, body_force=(0, float("nan"), 0))
    with pytest.raises(mpcflow.ParameterError, match="threads"):
        Fluid.periodic_box(p, box=(5.0, 5.0, 5.0), seed=1, threads=0)
    fl = Fluid.periodic_box(p, box=(5.0, 5.0, 5.0), seed=1)
    with pytest.raises(mpcflow.ParameterError, match=r"velocities.*\(640, 3\)"):
        fl.set_velocities(np.zeros((10, 3)))
    bad = fl.velocities()
    bad[3, 1] = np.nan
    with pytest.raises(mpcflow.ParameterError, match="row 3"):
        fl.set_velocities(bad)
    with pytest.raises(mpcflow.ParameterError, match="steps"):
        fl.step(-1)
    # Nothing was changed by the failed calls.
    assert np.all(np.isfinite(fl.velocities()))


def test_errors_are_value_errors_too():
    with pytest.raises(ValueError):
        Params(lc=0)


def test_params_derived_quantities():
    p = Params(lc=1.25, n=10, dt=0.1)
    # Table 1 of the paper, to the digits printed.
    assert f"{p.kinematic_viscosity():.2f}" == "0.62"
    assert f"{p.schmidt():.1f}" == "8.3"
    p1 = Params(lc=1.0, n=10, dt=0.1)
    assert f"{p1.kinematic_viscosity():.2f}" == "0.42"
    assert f"{p1.schmidt():.1f}" == "5.6"
    c, s, d = p.occupation_factors("at+a")
    assert (round(c, 2), round(s, 2), round(d, 2)) in {(0.87, 0.8, 0.86), (0.88, 0.8, 0.86)}
    assert p.mean_free_path == pytest.approx(0.1)
    assert p.sound_speed == pytest.approx(np.sqrt(5 / 3))
    assert p.density == pytest.approx(10 / 1.25**3)
    assert p.kinematic_viscosity("at-a") > p.kinematic_viscosity("at+a")


def test_overflowing_collision_stops_with_a_numerical_error():
    # Regression (found by the stability matrix): velocities near the float limit overflow in the
    # collision; the step must stop with an error naming the step, the particle and the cell.
    fl = small_fluid()
    fl.set_velocities(np.full((fl.particle_count, 3), 1e308))
    with pytest.raises(mpcflow.NumericalError, match=r"step 0.*velocity of particle id \d+.*cell \d+"):
        fl.step(1)
