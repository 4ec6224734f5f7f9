"""The Poiseuille scene (SPEC §1, §3; paper Fig. 2): the channel without colloid, driven by a body
force g along the axis, and its measured flow profile.

The run starts from the parabola u(r) = u_max (1 − r²/R²) of the design viscosity (so that the
warm-up only has to remove the difference between the design and the true viscosity), warms up for
``warmup`` steps (default: three relaxation times of the slowest mode, 3 R² / (5.78 ν), in steps),
then samples the radial profile every ``sample_every`` steps. Per radial bin it reports density,
axial velocity and temperature with errors from a blocking analysis of their time series; the
velocity profile is fitted by the parabola A − B r² (:func:`mpcflow.profile.fit_parabolic_profile`)
giving u_max, the effective viscosity g/(4B) and the slip velocity at r = R. The momentum balance
compares the body-force input per step, N m g Δt, with the wall's uptake.

Example:
    >>> from mpcflow.poiseuille import run_poiseuille
    >>> res = run_poiseuille(reynolds=5, radius=4, length=4, lc=1.0, dt=0.1, steps=200, warmup=50)
    >>> res.fit.max_velocity > 0
    True
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import params as design
from . import profile as prof
from .errors import ParameterError
from .fluid import Fluid
from .stats import blocking_analysis

# First zero of the Bessel function J0: the slowest viscous mode of a pipe decays at ν (j0/R)².
J0_FIRST_ZERO = 2.404825557695773


@dataclasses.dataclass
class PoiseuilleResult:
    """Measured profile of a Poiseuille run (all arrays per radial bin; MPCD units)."""

    design: object  #: the :class:`mpcflow.params.ChannelDesign` used (g, u_max, Ma, Sc, ν)
    edges: np.ndarray
    density: np.ndarray
    density_error: np.ndarray
    velocity: np.ndarray
    velocity_error: np.ndarray
    temperature: np.ndarray
    temperature_error: np.ndarray
    fit: object  #: :class:`mpcflow.profile.ParabolaFit`
    density_flatness: object  #: :class:`mpcflow.profile.FlatnessCheck`
    temperature_flatness: object
    momentum: object  #: :class:`mpcflow.profile.MomentumBalance`
    bounce: str
    ghosts: bool
    rule: str
    seed: int
    particle_count: int
    warmup_steps: int
    sampled_steps: int
    samples: int
    wall_seconds: float
    cpu_seconds: float

    @property
    def particle_steps_per_second(self):
        return self.particle_count * (self.warmup_steps + self.sampled_steps) / self.wall_seconds

    def summary(self):
        f = self.fit
        return (
            f"Poiseuille Re = {self.design.reynolds:g}, R = {self.design.radius:g}, L = {self.design.length:g},"
            f" lc = {self.design.lc:g}, dt = {self.design.dt:g}, bounce = {self.bounce},"
            f" ghosts = {self.ghosts}\n"
            f"  u_max = {f.max_velocity:.5f} +- {f.max_velocity_error:.5f} (design {self.design.max_velocity:.5f})\n"
            f"  nu_eff = {f.viscosity:.5f} +- {f.viscosity_error:.5f} (design {self.design.viscosity:.5f})\n"
            f"  slip u(R)/u_max = {f.slip_fraction:+.4f} +- {f.slip_fraction_error:.4f}\n"
            f"  parabola chi2/dof = {f.chi2:.1f}/{f.dof} (p = {f.p_value:.3g})\n"
            f"  wall uptake / force input = {self.momentum.ratio:.4f} +- {self.momentum.ratio_error:.4f}\n"
            f"  {self.samples} samples over {self.sampled_steps} steps after {self.warmup_steps} warm-up;"
            f" {self.particle_count} particles; {self.wall_seconds:.1f} s wall, {self.cpu_seconds:.1f} s CPU"
        )


def _positive_int(name, value, allow_zero=False):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (0 if allow_zero else 1):
        raise ParameterError(f"invalid parameter {name} = {value!r}: an integer >= {0 if allow_zero else 1}")
    return int(value)


def parabolic_velocities(fluid, max_velocity):
    """Velocities of `fluid` with u(r) = u_max (1 − r²/R²) added along z."""
    x = fluid.positions()
    r2 = x[:, 0] ** 2 + x[:, 1] ** 2
    v = fluid.velocities()
    v[:, 2] += max_velocity * (1.0 - r2 / fluid.radius**2)
    return v


def run_poiseuille(reynolds, radius, length, lc=1.0, dt=0.1, n=10.0, rule="at+a", viscosity=None,
                   seed=1, steps=20000, warmup=None, sample_every=10, bins=None, bounce="exact",
                   ghosts=True, threads=None, start="parabola", progress=None):
    """Run the channel without colloid at Reynolds number `reynolds` and measure its profile.

    Args:
        reynolds: Re = 2 R u_max / ν; sets g = 2 ν² Re / R³.
        radius, length: channel radius R and periodic length L (a multiple of lc).
        lc, dt, n: MPCD cell size, time step and particles per cell (m = kBT = 1).
        rule: "at+a" or "at-a".
        viscosity: ν used to turn Re into g: None for the kinetic-theory formula, a number for a
            measured value (e.g. from :func:`mpcflow.params.calibrate_viscosity`).
        seed: random seed.
        steps: sampled steps after the warm-up.
        warmup: warm-up steps (default three times the relaxation time of the slowest mode).
        sample_every: steps between profile samples.
        bins: radial bins (default one per cell, R / lc rounded).
        bounce, ghosts: wall treatment (see :meth:`mpcflow.Fluid.channel`).
        threads: worker threads.
        start: "parabola" (start from the design profile) or "rest".
        progress: optional callable(steps_done, steps_total).

    Returns:
        PoiseuilleResult
    """
    d = design.evaluate_parameters(reynolds, radius=radius, lc=lc, dt=dt, n=n, rule=rule,
                                   viscosity=viscosity, length=length)
    steps = _positive_int("steps", steps)
    sample_every = _positive_int("sample_every", sample_every)
    if steps // sample_every < 16:
        raise ParameterError(
            f"invalid parameter steps = {steps}: at least 16 samples needed (steps >= 16 * sample_every"
            f" = {16 * sample_every})")
    if warmup is None:
        warmup = int(np.ceil(3.0 * radius**2 / (J0_FIRST_ZERO**2 * d.viscosity) / dt))
    warmup = _positive_int("warmup", warmup, allow_zero=True)
    if bins is None:
        bins = max(int(round(radius / lc)), 2)
    bins = _positive_int("bins", bins)
    if start not in ("parabola", "rest"):
        raise ParameterError(f"invalid parameter start = {start!r}: 'parabola' or 'rest'")

    fluid = Fluid.channel(design_params(d), radius=radius, length=length, seed=seed, rule=rule,
                          body_force=d.body_force, bounce=bounce, ghosts=ghosts, threads=threads)
    if start == "parabola":
        fluid.set_velocities(parabolic_velocities(fluid, d.max_velocity))
    wall0, cpu0 = time.perf_counter(), time.process_time()
    done = 0
    while done < warmup:
        chunk = min(1000, warmup - done)
        fluid.step(chunk)
        done += chunk
        if progress:
            progress(done, warmup + steps)
    samples = steps // sample_every
    count = np.empty((samples, bins))
    mean_vz = np.empty((samples, bins))
    temp = np.empty((samples, bins))
    uptake_z = np.empty(samples)
    fluid.reset_wall_uptake()
    last = 0.0
    for s in range(samples):
        fluid.step(sample_every)
        h = fluid.radial_profile(bins)
        c = np.maximum(h[:, 0], 1.0)
        count[s] = h[:, 0]
        mean_vz[s] = h[:, 1] / c
        temp[s] = (h[:, 3] + h[:, 2] - h[:, 1] ** 2 / c) / (3.0 * c)
        up = fluid.wall_uptake()
        total_z = up["bounce"][2] + up["ghosts"][2]
        uptake_z[s] = (total_z - last) / sample_every
        last = total_z
        if progress and (s % 100 == 0 or s == samples - 1):
            progress(warmup + (s + 1) * sample_every, warmup + steps)
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0

    edges = np.linspace(0.0, radius, bins + 1)
    volume = np.pi * np.diff(edges**2) * length
    dens, dens_err = _blocked(count / volume)
    vel, vel_err = _blocked(mean_vz)
    tmp, tmp_err = _blocked(temp)
    fit = prof.fit_parabolic_profile(edges, vel, vel_err, body_force=d.body_force, radius=radius)
    up = blocking_analysis(uptake_z)
    balance = prof.momentum_balance(fluid.particle_count, d.body_force, dt, up.mean, up.error,
                                    mass=1.0)
    return PoiseuilleResult(
        design=d, edges=edges, density=dens, density_error=dens_err, velocity=vel,
        velocity_error=vel_err, temperature=tmp, temperature_error=tmp_err, fit=fit,
        density_flatness=prof.flatness_check(edges, dens, dens_err),
        temperature_flatness=prof.flatness_check(edges, tmp, tmp_err),
        momentum=balance, bounce=bounce, ghosts=bool(ghosts), rule=rule, seed=seed,
        particle_count=fluid.particle_count, warmup_steps=warmup, sampled_steps=samples * sample_every,
        samples=samples, wall_seconds=wall, cpu_seconds=cpu)


def design_params(d):
    """The :class:`mpcflow.Params` of a :class:`mpcflow.params.ChannelDesign`."""
    from . import Params

    return Params(lc=d.lc, n=d.n, dt=d.dt, m=d.m, kbt=d.kbt)


def _blocked(series):
    """Per-column mean and blocking error of a (samples, bins) series."""
    means = np.empty(series.shape[1])
    errors = np.empty(series.shape[1])
    for b in range(series.shape[1]):
        res = blocking_analysis(series[:, b])
        means[b], errors[b] = res.mean, res.error
    return means, errors
