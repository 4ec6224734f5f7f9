"""The circular channel through the Python API: the wall keeps every particle, momentum is
accounted for to machine precision, density and temperature stay uniform (issue 3)."""

import numpy as np
import pytest

import mpcflow
from mpcflow import Fluid, Params


def channel(bounce="exact", ghosts=True, dt=0.1, g=2e-3, seed=4, radius=4.0, length=6.0, n=10,
            **kw):
    return Fluid.channel(Params(lc=1.0, n=n, dt=dt), radius=radius, length=length, seed=seed,
                         body_force=g, bounce=bounce, ghosts=ghosts, **kw)


def radii(fl):
    x = fl.positions()
    return np.hypot(x[:, 0], x[:, 1])


@pytest.mark.parametrize("bounce", ["exact", "halves"])
@pytest.mark.parametrize("ghosts", [True, False])
@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_no_particle_ever_outside_the_wall(bounce, ghosts, dt):
    # dt = 1 gives a mean free path of one cell: many particles cross the wall every step.
    fl = channel(bounce, ghosts, dt=dt)
    worst = 0.0
    for _ in range(150):
        fl.step(1)
        worst = max(worst, radii(fl).max())
    assert worst <= fl.radius
    z = fl.positions()[:, 2]
    assert z.min() >= 0 and z.max() < fl.length


@pytest.mark.parametrize("bounce", ["exact", "halves"])
@pytest.mark.parametrize("ghosts", [True, False])
def test_fluid_plus_wall_momentum_equals_the_force_impulse(bounce, ghosts):
    fl = channel(bounce, ghosts)
    p0 = fl.momentum()
    steps = 200
    fl.step(steps)
    up = fl.wall_uptake()
    force_impulse = np.array([0, 0, fl.particle_count * fl.params.m * fl.body_force[2] * fl.params.dt * steps])
    balance = fl.momentum() + up["bounce"] + up["ghosts"] - p0 - force_impulse
    scale = fl.particle_count * np.sqrt(fl.params.kbt / fl.params.m)
    assert np.linalg.norm(balance) <= 1e-9 * scale
    assert up["steps"] == steps
    if not ghosts:
        assert np.all(up["ghosts"] == 0)


def profile_sums(fl, bins, samples, every):
    acc = np.zeros((bins, 4))
    for _ in range(samples):
        fl.step(every)
        acc += fl.radial_profile(bins)
    return acc


@pytest.mark.parametrize("bounce", ["exact", "halves"])
def test_density_near_the_wall_matches_the_bulk(bounce):
    # An ideal gas between reflecting walls is uniform; the bounce-back rule must not pile
    # particles up on the surface or deplete the layer next to it.
    fl = channel(bounce, ghosts=True, g=0.0, radius=5.0, length=8.0)
    fl.step(50)
    bins = 10
    samples = 60
    acc = profile_sums(fl, bins, samples, every=10)
    edges = np.linspace(0, fl.radius, bins + 1)
    area = np.pi * np.diff(edges**2)
    density = acc[:, 0] / (samples * area * fl.length)
    # Counts of an ideal gas are Poisson; snapshots 10 steps apart (1 time unit) decorrelate the
    # outer bin only partly, so the error allows a factor 3 in variance.
    err = density * np.sqrt(3.0 / acc[:, 0])
    bulk = density[:-1].mean()
    assert abs(density[-1] / bulk - 1) < 0.03
    assert abs(density[-1] - bulk) < 4 * err[-1] + 0.01 * bulk


@pytest.mark.parametrize("ghosts", [True, False])
def test_temperature_profile_is_flat(ghosts):
    fl = channel("exact", ghosts=ghosts, g=1e-3, radius=5.0, length=8.0)
    fl.step(100)
    bins = 5
    samples = 60
    acc = profile_sums(fl, bins, samples, every=10)
    count, svz, svz2, sperp = acc.T
    # Local temperature about the local mean axial flow, per bin.
    temp = (sperp + svz2 - svz**2 / count) / (3 * count)
    # Equipartition: the error of a mean of m v²/3 over count samples, inflated for correlation.
    err = np.sqrt(2.0 / 3.0 / count) * 2.0
    assert np.all(np.abs(temp - fl.params.kbt) < 4 * err + 2e-3), (temp, err)


def test_same_seed_same_channel_for_one_and_two_threads():
    a = channel(threads=1)
    b = channel(threads=2)
    a.step(40)
    b.step(40)
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.velocities(), b.velocities())
    assert np.array_equal(a.wall_uptake()["ghosts"], b.wall_uptake()["ghosts"])


def test_tiny_and_large_drives_stay_finite():
    for g in (1e-9, 5e-2):
        fl = channel(g=g)
        fl.step(100)
        assert np.all(np.isfinite(fl.velocities()))
        assert radii(fl).max() <= fl.radius


def test_few_particles_per_cell_near_the_wall():
    fl = channel(n=3, radius=4.0)
    p0 = fl.momentum()
    fl.step(200)
    up = fl.wall_uptake()
    impulse = fl.particle_count * fl.body_force[2] * fl.params.dt * 200
    total = fl.momentum() + up["bounce"] + up["ghosts"] - p0
    assert abs(total[2] - impulse) < 1e-9 * fl.particle_count
    assert radii(fl).max() <= fl.radius


def test_bad_channel_input_raises_clear_errors():
    p = Params(lc=1.25, n=10, dt=0.1)
    with pytest.raises(mpcflow.ParameterError, match=r"length.*multiple of lc = 1.25.*12.5.*13.75"):
        Fluid.channel(p, radius=10.0, length=13.0, seed=1)
    with pytest.raises(mpcflow.ParameterError, match="radius"):
        Fluid.channel(p, radius=0.5, length=12.5, seed=1)
    with pytest.raises(mpcflow.ParameterError, match="bounce"):
        Fluid.channel(p, radius=5.0, length=12.5, seed=1, bounce="specular")
    with pytest.raises(mpcflow.ParameterError, match="body_force"):
        Fluid.channel(p, radius=5.0, length=12.5, seed=1, body_force=float("nan"))
    box = Fluid.periodic_box(p, box=(5, 5, 5), seed=1)
    with pytest.raises(mpcflow.StateError, match="channel"):
        box.radial_profile(4)
    fl = Fluid.channel(p, radius=5.0, length=12.5, seed=1)
    with pytest.raises(mpcflow.ParameterError, match="bins"):
        fl.radial_profile(0)
