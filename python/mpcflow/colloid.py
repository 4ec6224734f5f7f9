"""The colloid scenes (SPEC §1, §4; paper sect. 3): one rigid sphere of radius a in the channel of
radius R under Poiseuille flow at Reynolds number Re.

* :func:`run_constrained`: the sphere is held at radial position r (its radial and azimuthal motion
  removed), free along the axis and in rotation. It measures the lift force
  f_lift = ⟨Δp_r / Δt⟩, the radial momentum the fluid gives the sphere per unit time (streaming and
  collision), and the axial velocity v̄_z = ⟨Δz / Δt⟩, each with its error from a blocking analysis
  of the block means, and the time it cost.
* :func:`run_free`: the sphere moves in 3-D; it records r, φ, z, V and ω every ``sample_every``
  steps after the warm-up (the paper samples every 1000 steps), for the radial distribution P(r).

The paper's sphere feels no external force ("neutral buoyancy" only in density); true neutral
buoyancy adds the force M g that the displaced fluid would feel (``neutral_buoyancy=True``), and an
extra axial force can be applied (``axial_force``; the Saffman-force case the paper names as the next
step). The fluid starts from the design parabola and the sphere with the local flow velocity.

Example:
    >>> from mpcflow.colloid import run_constrained
    >>> res = run_constrained(reynolds=10, a_over_R=0.3, r_over_R=0.4, radius=5, length=10,
    ...                       steps=400, warmup=100, sample_every=20)
    >>> res.samples
    20
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from . import params as design
from .errors import ParameterError
from .fluid import Fluid
from .poiseuille import J0_FIRST_ZERO, design_params, parabolic_velocities
from .stats import blocking_analysis


def _fraction(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not np.isfinite(value) \
            or not lo <= value < hi:
        raise ParameterError(f"invalid parameter {name} = {value!r}: a number in [{lo}, {hi})")
    return float(value)


def _count(name, value, minimum=1):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ParameterError(f"invalid parameter {name} = {value!r}: an integer >= {minimum}")
    return int(value)


@dataclasses.dataclass
class ColloidRunSetup:
    """The channel, fluid and sphere of a colloid run."""

    design: object
    a_over_R: float
    colloid_radius: float
    mass: float
    neutral_buoyancy: bool
    axial_force: float
    seed: int
    particle_count: int


def _build(reynolds, a_over_R, r_over_R, radius, length, lc, dt, n, rule, viscosity, seed, mode,
           neutral_buoyancy, axial_force, threads):
    a_over_R = _fraction("a_over_R", a_over_R, 1e-6, 1.0)
    r_over_R = _fraction("r_over_R", r_over_R, 0.0, 1.0)
    if r_over_R > 1.0 - a_over_R:
        raise ParameterError(
            f"invalid parameter r_over_R = {r_over_R}: at most 1 - a/R = {1 - a_over_R:g} (the sphere "
            "may not overlap the wall)")
    if length is None:
        length = 10.0 * radius
    d = design.evaluate_parameters(reynolds, radius=radius, lc=lc, dt=dt, n=n, rule=rule,
                                   viscosity=viscosity, length=length)
    if not d.admissible:
        warnings.warn(f"parameters outside the paper's bounds (Ma = {d.mach:.3f}, Sc = {d.schmidt:.2f})")
    fluid = Fluid.channel(design_params(d), radius=radius, length=length, seed=seed, rule=rule,
                          body_force=d.body_force, threads=threads)
    fluid.set_velocities(parabolic_velocities(fluid, d.max_velocity))
    a = a_over_R * radius
    mass = design.colloid_mass(design_params(d).density, a)
    force_z = (mass * d.body_force if neutral_buoyancy else 0.0) + float(axial_force)
    fluid.add_colloid(a, position=(r_over_R * radius, 0.0, 0.5 * length), mode=mode,
                      force=(0.0, 0.0, force_z))
    u_local = d.max_velocity * (1.0 - r_over_R**2)
    fluid.set_colloid_motion((0.0, 0.0, u_local))
    setup = ColloidRunSetup(design=d, a_over_R=a_over_R, colloid_radius=a, mass=mass,
                            neutral_buoyancy=bool(neutral_buoyancy), axial_force=float(axial_force),
                            seed=seed, particle_count=fluid.particle_count)
    return fluid, setup


def _default_warmup(d, radius):
    # Three relaxation times of the slowest viscous mode of the pipe, R² / (j0² ν).
    return int(np.ceil(3.0 * radius**2 / (J0_FIRST_ZERO**2 * d.viscosity) / d.dt))


def _steps(fluid, steps, progress, done, total):
    left = steps
    while left > 0:
        chunk = min(left, 1000)
        fluid.step(chunk)
        left -= chunk
        done += chunk
        if progress:
            progress(done, total)
    return done


@dataclasses.dataclass
class ConstrainedResult:
    """Lift force and axial velocity of a sphere held at radius r (MPCD units)."""

    setup: ColloidRunSetup
    r_over_R: float
    lift_force: float
    lift_force_error: float
    axial_velocity: float
    axial_velocity_error: float
    angular_velocity: np.ndarray
    lift_series: np.ndarray  #: radial force per block of `sample_every` steps
    axial_series: np.ndarray  #: Δz/Δt per block
    samples: int
    sample_every: int
    warmup_steps: int
    wall_seconds: float
    cpu_seconds: float

    @property
    def lift_force_scaled(self):
        """f_lift / (ρ ν²) (paper Fig. 9), with its error."""
        d = self.setup.design
        scale = design_params(d).density * d.viscosity**2
        return self.lift_force / scale, self.lift_force_error / scale

    def summary(self):
        d = self.setup.design
        fs, fe = self.lift_force_scaled
        u_local = d.max_velocity * (1 - self.r_over_R**2)
        return (f"constrained sphere a/R = {self.setup.a_over_R:g} at r/R = {self.r_over_R:g}, Re = {d.reynolds:g}"
                f" (R = {d.radius:g}, L = {d.length:g}, lc = {d.lc:g})\n"
                f"  f_lift = {self.lift_force:.5g} +- {self.lift_force_error:.2g}"
                f"  (f_lift / rho nu^2 = {fs:.4g} +- {fe:.2g})\n"
                f"  v_z = {self.axial_velocity:.5f} +- {self.axial_velocity_error:.5f}"
                f"  (v_z / u(r) = {self.axial_velocity / u_local:.4f}, u_max = {d.max_velocity:.4f})\n"
                f"  {self.samples} blocks of {self.sample_every} steps after {self.warmup_steps} warm-up; "
                f"{self.setup.particle_count} particles; {self.wall_seconds:.1f} s wall, {self.cpu_seconds:.1f} s CPU")


def run_constrained(reynolds, a_over_R, r_over_R, radius=25.0, length=None, lc=1.25, dt=0.1, n=10.0,
                    rule="at+a", viscosity=None, seed=1, steps=50000, warmup=None, sample_every=100,
                    neutral_buoyancy=False, axial_force=0.0, threads=None, progress=None):
    """Measure the lift force and the axial velocity of a sphere held at r (paper Figs. 9–11).

    Args:
        reynolds: Re = 2 R u_max / ν.
        a_over_R: sphere radius over channel radius.
        r_over_R: radial position of the centre over R (≤ 1 − a/R).
        radius, length: channel radius R and length L (default 10 R).
        lc, dt, n: MPCD cell size, time step, particles per cell.
        rule: collision rule.
        viscosity: ν for Re → g (None: formula; pass a measured value, see
            :func:`mpcflow.params.calibrate_viscosity`).
        seed: random seed.
        steps: measured steps after the warm-up.
        warmup: warm-up steps (default three slowest-mode relaxation times).
        sample_every: steps per block of the force and velocity series.
        neutral_buoyancy: apply M g along z to the sphere.
        axial_force: extra axial force on the sphere.
        threads: worker threads.
        progress: optional callable(steps_done, steps_total).

    Returns:
        ConstrainedResult
    """
    steps = _count("steps", steps)
    sample_every = _count("sample_every", sample_every)
    blocks = steps // sample_every
    if blocks < 16:
        raise ParameterError(f"invalid parameter steps = {steps}: at least 16 blocks of sample_every = "
                             f"{sample_every} steps needed")
    fluid, setup = _build(reynolds, a_over_R, r_over_R, radius, length, lc, dt, n, rule, viscosity, seed,
                          "constrained", neutral_buoyancy, axial_force, threads)
    d = setup.design
    warmup = _default_warmup(d, radius) if warmup is None else _count("warmup", warmup, 0)
    total = warmup + blocks * sample_every
    wall0, cpu0 = time.perf_counter(), time.process_time()
    done = _steps(fluid, warmup, progress, 0, total)
    fluid.reset_colloid_record()
    lift = np.empty(blocks)
    axial = np.empty(blocks)
    omega = np.zeros(3)
    last_radial, last_z = 0.0, 0.0
    for b in range(blocks):
        fluid.step(sample_every)
        done += sample_every
        rec = fluid.colloid_record()
        lift[b] = (rec["radial"] - last_radial) / (sample_every * dt)
        axial[b] = (rec["displacement"][2] - last_z) / (sample_every * dt)
        last_radial, last_z = rec["radial"], rec["displacement"][2]
        omega += fluid.colloid()["omega"]
        if progress and b % 50 == 0:
            progress(done, total)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fl_b = blocking_analysis(lift)
        ax_b = blocking_analysis(axial)
    return ConstrainedResult(setup=setup, r_over_R=float(r_over_R), lift_force=fl_b.mean,
                             lift_force_error=fl_b.error, axial_velocity=ax_b.mean,
                             axial_velocity_error=ax_b.error, angular_velocity=omega / blocks,
                             lift_series=lift, axial_series=axial, samples=blocks,
                             sample_every=sample_every, warmup_steps=warmup, wall_seconds=wall,
                             cpu_seconds=cpu)


@dataclasses.dataclass
class FreeResult:
    """Trajectory samples of a free sphere (MPCD units)."""

    setup: ColloidRunSetup
    time: np.ndarray
    r: np.ndarray
    phi: np.ndarray
    z: np.ndarray  #: unwrapped axial position
    velocity: np.ndarray  #: (samples, 3)
    omega: np.ndarray  #: (samples, 3)
    sample_every: int
    warmup_steps: int
    wall_seconds: float
    cpu_seconds: float

    def summary(self):
        d = self.setup.design
        return (f"free sphere a/R = {self.setup.a_over_R:g}, Re = {d.reynolds:g} (R = {d.radius:g}, "
                f"L = {d.length:g}, lc = {d.lc:g}): {self.r.size} samples every {self.sample_every} steps "
                f"after {self.warmup_steps} warm-up\n"
                f"  <r>/R = {self.r.mean() / d.radius:.4f}, r/R in [{self.r.min() / d.radius:.3f}, "
                f"{self.r.max() / d.radius:.3f}]; <v_z> = {self.velocity[:, 2].mean():.5f}\n"
                f"  {self.setup.particle_count} particles; {self.wall_seconds:.1f} s wall, {self.cpu_seconds:.1f} s CPU")


def run_free(reynolds, a_over_R, r_over_R, radius=25.0, length=None, lc=1.25, dt=0.1, n=10.0,
             rule="at+a", viscosity=None, seed=1, steps=100000, warmup=None, sample_every=1000,
             neutral_buoyancy=False, axial_force=0.0, threads=None, progress=None):
    """Let a sphere started at r move freely and sample r, φ, z, V, ω (paper Figs. 4–8).

    Args: as :func:`run_constrained`; ``r_over_R`` is the starting position and ``sample_every``
    the sampling interval in steps (the paper: 1000).

    Returns:
        FreeResult
    """
    steps = _count("steps", steps)
    sample_every = _count("sample_every", sample_every)
    samples = steps // sample_every
    if samples < 1:
        raise ParameterError(f"invalid parameter steps = {steps}: at least sample_every = {sample_every}")
    fluid, setup = _build(reynolds, a_over_R, r_over_R, radius, length, lc, dt, n, rule, viscosity, seed,
                          "free", neutral_buoyancy, axial_force, threads)
    d = setup.design
    warmup = _default_warmup(d, radius) if warmup is None else _count("warmup", warmup, 0)
    total = warmup + samples * sample_every
    wall0, cpu0 = time.perf_counter(), time.process_time()
    done = _steps(fluid, warmup, progress, 0, total)
    fluid.reset_colloid_record()
    z0 = fluid.colloid()["position"][2]
    t = np.empty(samples)
    r = np.empty(samples)
    phi = np.empty(samples)
    z = np.empty(samples)
    vel = np.empty((samples, 3))
    om = np.empty((samples, 3))
    for s in range(samples):
        fluid.step(sample_every)
        done += sample_every
        c = fluid.colloid()
        x = c["position"]
        t[s] = fluid.time
        r[s] = np.hypot(x[0], x[1])
        phi[s] = np.arctan2(x[1], x[0])
        z[s] = z0 + fluid.colloid_record()["displacement"][2]
        vel[s] = c["velocity"]
        om[s] = c["omega"]
        if progress:
            progress(done, total)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return FreeResult(setup=setup, time=t, r=r, phi=phi, z=z, velocity=vel, omega=om,
                      sample_every=sample_every, warmup_steps=warmup, wall_seconds=wall, cpu_seconds=cpu)
