"""Run one scene (:mod:`mpcflow.scene`): warm-up, sampling, progress on stderr, HDF5 results that a
killed run leaves readable, atomic checkpoints and an exact ``resume``.

    >>> from mpcflow.run import run_scene                       # doctest: +SKIP
    >>> summary = run_scene("quick-constrained", out="lift.h5")  # doctest: +SKIP
    >>> summary = run_scene("quick-constrained", out="lift.h5", resume=True)   # after a crash

The run
-------
1. The scene is validated (before anything is computed); ``flow.viscosity = "calibrate"`` then
   measures ν (:func:`mpcflow.params.calibrate_viscosity`, seed 1) and uses it for g.
2. Set-up exactly as the existing runners: the channel fluid gets the design parabola
   u_max (1 − r²/R²) (:func:`mpcflow.poiseuille.run_poiseuille`); a colloid is put at
   (r, 0, L/2) with the local flow velocity, force M g along z if ``neutral_buoyancy`` plus
   ``axial_force`` (:func:`mpcflow.colloid.run_constrained` / ``run_free``).
3. Warm-up: ``run.warmup`` steps, by default (``"auto"``) three relaxation times of the slowest
   viscous mode of the pipe, ceil(3 R² / (j₀² ν Δt)) (0 for a box): the warm-up of the existing
   runners, so results agree bit for bit with them. Whether it was long enough is checked afterwards:
   ``/results`` carries ``drift_z``, the difference between the means of the second and first halves
   of the main observable in units of its (blocking) error, and ``stationary = |drift_z| < 3``.
4. Sampling: ``run.steps // run.sample_every`` samples, one every ``sample_every`` steps. At the
   start of sampling the wall-uptake and colloid records are reset, as in the existing runners.
5. At the end the results are computed from the samples (blocking errors) and written to
   ``/results``; a final checkpoint is kept (unless ``keep_checkpoint=False``) so that a finished
   run can be extended with a larger ``steps`` and ``resume=True``.

HDF5 file format (``format = "mpcflow.run"``, ``format_version = 1``; MPCD units: m = kBT = 1,
lengths in the simulation's unit, time in its unit, Δt = ``fluid.dt``)
------------------------------------------------------------------------------------------------
Root attributes::

    format, format_version     "mpcflow.run", 1
    mpcflow_version            package version that wrote the file
    scene_name, kind           the scene's name and kind
    scene_toml                 the complete resolved scene as TOML (Scene.from_toml reads it)
    seed                       run.seed
    status                     "running" | "stopped" (clean stop at a limit, resumable) |
                               "interrupted" (SIGINT/SIGTERM, resumable) | "complete"
    warmup_steps               warm-up steps actually used
    sample_every               steps per sample
    planned_samples            run.steps // run.sample_every
    samples                    samples written so far (= length of every /samples dataset)
    particle_count             fluid particles
    sampling_start_step        engine step at which sampling began (= warmup_steps)
    steps_done                 engine steps behind the samples written
    wall_seconds, cpu_seconds  time spent on the kept work (all segments, calibration excluded;
                               CPU = process time of all threads)
    calibration_wall_seconds, calibration_cpu_seconds
                               time of the viscosity calibration (0 without, and 0 where this
                               process had calibrated the same fluid before: it is paid once)
    started_utc, updated_utc   ISO 8601 times
    resumes                    how many times the run was resumed
    checkpoint_step, checkpoint_samples   the last checkpoint (-1 if none yet)
    outside_bounds             "" or why the parameters are outside the method's bounds (a run
                               allowed with run.allow_outside_bounds; ChannelDesign.bounds_violation)
    initial_z                  free only: the colloid's z at the start of sampling

``/scene`` attributes: every resolved scene key by TOML path (``"fluid.lc"``, ``"run.seed"``, …;
``flow.viscosity`` as given, a string or a number).

``/design`` attributes (channel kinds): the scalar fields of
:class:`mpcflow.params.ChannelDesign` (reynolds, viscosity, viscosity_error, viscosity_source,
viscosity_formula, body_force g, max_velocity u_max, mach, schmidt, density ρ, …). Box: lc, n, dt,
rule, viscosity and self_diffusion (kinetic theory), density.

``/colloid`` attributes (constrained, free): radius a, mass M, inertia I, mode, force_z (the
external axial force on the sphere), start_r.

``/samples``: one resizable dataset per sampled quantity, axis 0 = sample index, chunked by
``output.chunk_samples``, each with attributes ``units`` and ``description``::

    all kinds   step (S,) int64 [steps]      engine step after the sample
                time (S,) float64 [time]     simulated time after the sample
    box         temperature (S,)  [kBT]      kinetic temperature of the fluid
                momentum (S, 3)   [m l/t]    total fluid momentum
    poiseuille  count (S, B)      [1]        particles per radial bin (B = output.profile_bins,
                                             bins of width R/B)
                velocity_z (S, B) [l/t]      mean axial velocity per bin
                temperature (S, B) [kBT]     (Σ v⊥² + Σ v_z² − (Σ v_z)²/N) / (3N) per bin
                wall_uptake_z (S,) [m l/t per step]  axial momentum taken by the wall per step,
                                             averaged over the sampling interval
    constrained radial_impulse (S,) [m l/t]  radial momentum the fluid gave the sphere in the block
                axial_displacement (S,) [l]  Δz of the sphere in the block
                lift_force (S,)   [m l/t²]   radial_impulse / (sample_every Δt)
                axial_velocity (S,) [l/t]    axial_displacement / (sample_every Δt)
                omega (S, 3)      [1/t]      angular velocity at the end of the block
    free        r (S,), phi (S,)  [l], [rad] radial and azimuthal position of the sphere
                z (S,)            [l]        unwrapped axial position (initial_z + displacement)
                velocity (S, 3)   [l/t]      sphere velocity V
                omega (S, 3)      [1/t]      angular velocity ω

``/bin_edges`` (poiseuille): the B + 1 radial bin edges, 0 … R.

``/results`` (written when the run completes; removed again on resume): attributes ``drift_z``,
``stationary``, ``observable`` (the quantity of the drift check) and per kind

* box: temperature, temperature_error (blocking), momentum_final (3).
* poiseuille: datasets density, density_error, velocity, velocity_error, temperature,
  temperature_error (per bin, blocking errors; density in particles per volume); groups ``fit``
  (:class:`mpcflow.profile.ParabolaFit` scalars: max_velocity, viscosity, slip_fraction, chi2, …),
  ``momentum`` (:class:`mpcflow.profile.MomentumBalance`), ``density_flatness`` and
  ``temperature_flatness`` (:class:`mpcflow.profile.FlatnessCheck`), each ± error as attributes.
* constrained: lift_force, lift_force_error, lift_force_scaled, lift_force_scaled_error
  (f / (ρ ν²)), axial_velocity, axial_velocity_error, lift_converged, axial_converged (blocking
  plateau found), angular_velocity (3, mean over blocks), local_flow_velocity u(r).
* free: mean_r, mean_r_error (blocking), mean_r_converged (blocking plateau found), min_r, max_r,
  mean_velocity (3).

Robustness
----------
Samples are kept in memory and appended to the datasets in chunks (every ``output.chunk_samples``
samples, at least every ``output.flush_every_seconds`` and at every checkpoint); the file is opened
only for these appends and closed (hence flushed) after each, so between appends it is complete
and readable. The writer opens it with HDF5 file locking off, so a reader (a report) that holds it
open does not stop the run.

Checkpoints go to the directory ``<out>.checkpoint/``, every ``run.checkpoint_every_steps`` steps
or ``run.checkpoint_every_seconds`` seconds, at sample boundaries (any step during the warm-up), in
this order: (1) the pending samples are appended to the HDF5 file; (2) ``samples.npz``, all samples
so far and the sampler's state (JSON ``meta``: scene, step, ν, times, …), is written atomically
(temporary file, fsync, rename); (3) ``fluid.ckpt``, the engine state, with
:meth:`mpcflow.Fluid.save_checkpoint` (atomic). A kill at any moment leaves the previous or the new
pair. ``resume`` loads the engine from ``fluid.ckpt`` (its step S decides), takes the samples up to
S from ``samples.npz``, cuts the HDF5 datasets back to that count (or rebuilds the file from the
checkpoint if it cannot be opened) and continues; the samples after S are recomputed and come out
bit for bit as in an uninterrupted run. At most one checkpoint interval of work is lost.
"""

from __future__ import annotations

import dataclasses
import datetime
import io
import json
import math
import os
import shutil
import sys
import time
import warnings
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

from .errors import OutsideBoundsWarning, ParameterError, StateError
from .params import colloid_mass
from .fluid import atomic_write_bytes
from .scene import Scene, load_scene
from .fluid import Fluid
from .params import calibrate_viscosity
from .poiseuille import parabolic_velocities
from .stats import blocking_analysis, equilibration_start

FORMAT = "mpcflow.run"
FORMAT_VERSION = 1
CHECKPOINT_SUFFIX = ".checkpoint"
#: scene keys a resumed run may change (length, cadence and output), all others must match
RESUMABLE_CHANGES = ("name", "description", "run.steps", "run.checkpoint_every_steps",
                     "run.checkpoint_every_seconds", "run.allow_outside_bounds", "output.path", "output.chunk_samples",
                     "output.flush_every_seconds")
#: the seed of the viscosity calibration (fixed: all runs of a sweep get the same ν and g)
CALIBRATION_SEED = 1
#: calibrations done in this process, by (lc, n, dt, rule): a sweep's runs in one worker share one
_CALIBRATIONS: Dict[Any, Any] = {}


def _utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


# ----------------------------------------------------------------------------------------------
# what each kind samples


@dataclasses.dataclass(frozen=True)
class Field:
    """One sampled quantity: per-sample shape, dtype, units, description."""

    name: str
    shape: Tuple[int, ...]
    dtype: str
    units: str
    description: str


class _Observer:
    """Sampling of one kind: the fields, the per-sample measurement, the results."""

    def __init__(self, scene: Scene, design, fluid):
        self.scene = scene
        self.design = design
        self.every = scene.run.sample_every
        self.dt = scene.fluid.dt
        self.particle_count = fluid.particle_count

    def fields(self) -> List[Field]:
        return [Field("step", (), "int64", "steps", "engine step after the sample"),
                Field("time", (), "float64", "time", "simulated time after the sample")]

    def start(self, fluid) -> Dict[str, Any]:
        """Called once when sampling begins (after the warm-up); returns state to keep."""
        return {}

    def resume(self, fluid, state: Dict[str, Any]) -> None:
        """Restore the sampler at a checkpoint (a sample boundary)."""

    def sample(self, fluid) -> Dict[str, Any]:
        return {"step": fluid.steps_done, "time": fluid.time}

    def observable(self, samples) -> Tuple[str, np.ndarray]:
        """The main observable of the stationarity (drift) check."""
        raise NotImplementedError

    def results(self, samples) -> Tuple[Dict[str, np.ndarray], Dict[str, Any], Dict[str, Dict[str, Any]]]:
        """(datasets, attributes, subgroups of attributes) of ``/results``."""
        raise NotImplementedError


def _blocked(series):
    """Blocking mean and error of a 1-D series (a missing plateau is reported as a flag)."""

    return blocking_analysis(series, warn=False)


class _BoxObserver(_Observer):
    def fields(self):
        return super().fields() + [
            Field("temperature", (), "float64", "kBT", "kinetic temperature of the fluid"),
            Field("momentum", (3,), "float64", "mass*length/time", "total fluid momentum")]

    def sample(self, fluid):
        d = super().sample(fluid)
        d["temperature"] = fluid.temperature()
        d["momentum"] = fluid.momentum()
        return d

    def observable(self, samples):
        return "temperature", samples["temperature"]

    def results(self, samples):
        t = samples["temperature"]
        if t.size >= 16 and np.ptp(t) > 0:
            b = _blocked(t)
            mean, err = b.mean, b.error
        else:
            mean, err = float(t.mean()), float(t.std(ddof=1) / math.sqrt(t.size))
        return {}, {"temperature": mean, "temperature_error": err,
                    "momentum_final": samples["momentum"][-1]}, {}


class _PoiseuilleObserver(_Observer):
    def __init__(self, scene, design, fluid):
        super().__init__(scene, design, fluid)
        self.bins = scene.output.profile_bins
        self.last_uptake = 0.0

    def fields(self):
        b = (self.bins,)
        return super().fields() + [
            Field("count", b, "float64", "1", "particles per radial bin"),
            Field("velocity_z", b, "float64", "length/time", "mean axial velocity per radial bin"),
            Field("temperature", b, "float64", "kBT", "kinetic temperature per radial bin"),
            Field("wall_uptake_z", (), "float64", "mass*length/time per step",
                  "axial momentum taken up by the wall per step, mean over the sampling interval")]

    @staticmethod
    def _uptake(fluid):
        up = fluid.wall_uptake()
        return up["bounce"][2] + up["ghosts"][2]

    def start(self, fluid):
        fluid.reset_wall_uptake()
        self.last_uptake = 0.0
        return {}

    def resume(self, fluid, state):
        self.last_uptake = self._uptake(fluid)

    def sample(self, fluid):
        d = super().sample(fluid)
        h = fluid.radial_profile(self.bins)
        c = np.maximum(h[:, 0], 1.0)
        d["count"] = h[:, 0]
        d["velocity_z"] = h[:, 1] / c
        d["temperature"] = (h[:, 3] + h[:, 2] - h[:, 1] ** 2 / c) / (3.0 * c)
        total_z = self._uptake(fluid)
        d["wall_uptake_z"] = (total_z - self.last_uptake) / self.every
        self.last_uptake = total_z
        return d

    def edges(self):
        return np.linspace(0.0, self.scene.channel.radius, self.bins + 1)

    def observable(self, samples):
        count = samples["count"]
        flux = (count * samples["velocity_z"]).sum(axis=1) / np.maximum(count.sum(axis=1), 1.0)
        return "mean axial velocity of all particles", flux

    def results(self, samples):
        from . import profile as prof

        edges = self.edges()
        radius, length = self.scene.channel.radius, self.scene.channel.length
        volume = np.pi * np.diff(edges**2) * length
        out = {"edges": edges}
        for name, series in (("density", samples["count"] / volume), ("velocity", samples["velocity_z"]),
                             ("temperature", samples["temperature"])):
            means = np.empty(series.shape[1])
            errors = np.empty(series.shape[1])
            for b in range(series.shape[1]):
                res = _blocked(series[:, b])
                means[b], errors[b] = res.mean, res.error
            out[name], out[name + "_error"] = means, errors
        d = self.design
        fit = prof.fit_parabolic_profile(edges, out["velocity"], out["velocity_error"],
                                         body_force=d.body_force, radius=radius)
        up = _blocked(samples["wall_uptake_z"])
        balance = prof.momentum_balance(self.particle_count, d.body_force, self.dt, up.mean, up.error, mass=1.0)
        groups = {"fit": _scalars(fit), "momentum": _scalars(balance),
                  "density_flatness": _scalars(prof.flatness_check(edges, out["density"], out["density_error"])),
                  "temperature_flatness": _scalars(prof.flatness_check(edges, out["temperature"],
                                                                       out["temperature_error"]))}
        return out, {}, groups


class _ConstrainedObserver(_Observer):
    def __init__(self, scene, design, fluid):
        super().__init__(scene, design, fluid)
        self.last_radial = 0.0
        self.last_z = 0.0

    def fields(self):
        return super().fields() + [
            Field("radial_impulse", (), "float64", "mass*length/time",
                  "radial momentum the fluid gave the sphere in the block (streaming and collision)"),
            Field("axial_displacement", (), "float64", "length", "axial displacement of the sphere in the block"),
            Field("lift_force", (), "float64", "mass*length/time^2", "radial_impulse / (sample_every dt)"),
            Field("axial_velocity", (), "float64", "length/time", "axial_displacement / (sample_every dt)"),
            Field("omega", (3,), "float64", "1/time", "angular velocity at the end of the block")]

    def start(self, fluid):
        fluid.reset_colloid_record()
        self.last_radial, self.last_z = 0.0, 0.0
        return {}

    def resume(self, fluid, state):
        rec = fluid.colloid_record()
        self.last_radial, self.last_z = rec["radial"], rec["displacement"][2]

    def sample(self, fluid):
        d = super().sample(fluid)
        rec = fluid.colloid_record()
        block_time = self.every * self.dt
        impulse = rec["radial"] - self.last_radial
        dz = rec["displacement"][2] - self.last_z
        d["radial_impulse"], d["axial_displacement"] = impulse, dz
        d["lift_force"], d["axial_velocity"] = impulse / block_time, dz / block_time
        self.last_radial, self.last_z = rec["radial"], rec["displacement"][2]
        d["omega"] = fluid.colloid()["omega"]
        return d

    def observable(self, samples):
        return "lift_force", samples["lift_force"]

    def results(self, samples):
        d = self.design
        lift, axial = _blocked(samples["lift_force"]), _blocked(samples["axial_velocity"])
        scale = d.density * d.viscosity**2
        r = self.scene.colloid.r_over_R
        return {}, {
            "lift_force": lift.mean, "lift_force_error": lift.error,
            "lift_force_scaled": lift.mean / scale, "lift_force_scaled_error": lift.error / scale,
            "lift_converged": lift.converged,
            "axial_velocity": axial.mean, "axial_velocity_error": axial.error,
            "axial_converged": axial.converged,
            "angular_velocity": samples["omega"].mean(axis=0),
            "local_flow_velocity": d.max_velocity * (1.0 - r**2)}, {}


class _FreeObserver(_Observer):
    def __init__(self, scene, design, fluid):
        super().__init__(scene, design, fluid)
        self.z0 = 0.0

    def fields(self):
        return super().fields() + [
            Field("r", (), "float64", "length", "radial position of the sphere"),
            Field("phi", (), "float64", "rad", "azimuthal position of the sphere"),
            Field("z", (), "float64", "length", "unwrapped axial position (initial_z + displacement)"),
            Field("velocity", (3,), "float64", "length/time", "sphere velocity V"),
            Field("omega", (3,), "float64", "1/time", "sphere angular velocity")]

    def start(self, fluid):
        fluid.reset_colloid_record()
        self.z0 = fluid.colloid()["position"][2]
        return {"initial_z": self.z0}

    def resume(self, fluid, state):
        self.z0 = state["initial_z"]

    def sample(self, fluid):
        d = super().sample(fluid)
        c = fluid.colloid()
        x = c["position"]
        d["r"] = np.hypot(x[0], x[1])
        d["phi"] = np.arctan2(x[1], x[0])
        d["z"] = self.z0 + fluid.colloid_record()["displacement"][2]
        d["velocity"] = c["velocity"]
        d["omega"] = c["omega"]
        return d

    def observable(self, samples):
        return "r", samples["r"]

    def results(self, samples):
        r = samples["r"]
        # the samples are correlated (tau_int of r is many samples): blocking error, with a flag
        # for a missing plateau (then the error is a lower bound)
        if r.size >= 16 and np.ptp(r) > 0:
            b = _blocked(r)
            err, converged = float(b.error), bool(b.converged)
        else:
            err, converged = math.nan, False
        return {}, {"mean_r": float(r.mean()), "mean_r_error": err, "mean_r_converged": converged,
                    "min_r": float(r.min()), "max_r": float(r.max()),
                    "mean_velocity": samples["velocity"].mean(axis=0)}, {}


OBSERVERS = {"box": _BoxObserver, "poiseuille": _PoiseuilleObserver,
             "constrained": _ConstrainedObserver, "free": _FreeObserver}


def _scalars(obj) -> Dict[str, Any]:
    """The scalar (number, bool, str) fields of a dataclass."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (bool, np.bool_, int, float, np.number, str)) and v is not None:
            out[f.name] = v
    return out


def drift_check(series) -> float:
    """(mean of the second half − mean of the first half) / combined blocking error; NaN when a
    half has fewer than 16 values or is constant."""
    x = np.asarray(series, dtype=float)
    half = x.size // 2
    if half < 16:
        return math.nan
    a, b = x[:half], x[x.size - half:]
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return math.nan
    ra, rb = _blocked(a), _blocked(b)
    err = math.hypot(ra.error, rb.error)
    return (rb.mean - ra.mean) / err if err > 0 else math.nan


# ----------------------------------------------------------------------------------------------
# building the fluid (as the existing runners do)


def _build_fluid(scene: Scene, design, threads):

    if scene.kind == "box":
        return Fluid.periodic_box(scene.params(), box=scene.box.size, seed=scene.run.seed,
                                  rule=scene.fluid.rule, body_force=scene.box.body_force, threads=threads), {}
    ch = scene.channel
    fluid = Fluid.channel(design.params(), radius=ch.radius, length=ch.length, seed=scene.run.seed,
                          rule=scene.fluid.rule, body_force=design.body_force, bounce=ch.bounce, ghosts=ch.ghosts,
                          threads=threads)
    fluid.set_velocities(parabolic_velocities(fluid, design.max_velocity))
    info = {}
    if scene.colloid is not None:
        col = scene.colloid
        a = col.a_over_R * ch.radius
        mass = colloid_mass(design.params().density, a)
        force_z = (mass * design.body_force if col.neutral_buoyancy else 0.0) + float(col.axial_force)
        fluid.add_colloid(a, position=(col.r_over_R * ch.radius, 0.0, 0.5 * ch.length), mode=col.mode,
                          force=(0.0, 0.0, force_z))
        fluid.set_colloid_motion((0.0, 0.0, design.max_velocity * (1.0 - col.r_over_R**2)))
        c = fluid.colloid()
        info = {"radius": c["radius"], "mass": c["mass"], "inertia": c["inertia"], "mode": col.mode,
                "force_z": force_z, "start_r": col.r_over_R * ch.radius}
    return fluid, info


def _design_attrs(scene, design):
    if design is None:
        p = scene.params()
        return {"lc": p.lc, "n": p.n, "dt": p.dt, "rule": scene.fluid.rule,
                "viscosity": p.kinematic_viscosity(scene.fluid.rule),
                "self_diffusion": p.self_diffusion(scene.fluid.rule), "density": p.density}
    return _scalars(design)


# ----------------------------------------------------------------------------------------------
# files


def checkpoint_dir(out) -> str:
    """The checkpoint directory of the output file `out`."""
    return os.fspath(out) + CHECKPOINT_SUFFIX


def _h5open(path, mode):
    import h5py

    try:
        return h5py.File(path, mode, locking=False)
    except TypeError:  # h5py < 3.5 has no locking argument
        return h5py.File(path, mode)


def _set_attr(node, key, value):
    if value is None:
        return
    if isinstance(value, (list, tuple)):
        value = np.asarray(value)
    node.attrs[key] = value


class _ResultsFile:
    """The HDF5 output: created once, then opened only for short appends."""

    def __init__(self, path, fields: List[Field]):
        self.path = path
        self.fields = fields
        self.written = 0

    def create(self, scene: Scene, root_attrs, design_attrs, colloid_attrs, static, chunk):
        with _h5open(self.path, "w") as f:
            for k, v in root_attrs.items():
                _set_attr(f, k, v)
            g = f.create_group("scene")
            for k, v in scene.flat().items():
                _set_attr(g, k, v)
            if design_attrs:
                g = f.create_group("design")
                for k, v in design_attrs.items():
                    _set_attr(g, k, v)
            if colloid_attrs:
                g = f.create_group("colloid")
                for k, v in colloid_attrs.items():
                    _set_attr(g, k, v)
            for k, v in static.items():
                f.create_dataset(k, data=v)
            s = f.create_group("samples")
            for fld in self.fields:
                ds = s.create_dataset(fld.name, shape=(0,) + fld.shape, maxshape=(None,) + fld.shape,
                                      dtype=fld.dtype, chunks=(chunk,) + fld.shape)
                ds.attrs["units"] = fld.units
                ds.attrs["description"] = fld.description
        self.written = 0

    def sync(self, rows: Dict[str, list], count: int, attrs: Dict[str, Any]):
        """Make the datasets hold exactly the first `count` samples of `rows` (append, or cut back
        on resume) and update the root attributes; the file is closed afterwards."""
        with _h5open(self.path, "r+") as f:
            s = f["samples"]
            for fld in self.fields:
                ds = s[fld.name]
                have = ds.shape[0]
                if have != count:
                    ds.resize((count,) + fld.shape)
                if have < count:
                    ds[have:count] = np.asarray(rows[fld.name][have:count], dtype=fld.dtype)
            for k, v in attrs.items():
                _set_attr(f, k, v)
            if "results" in f and attrs.get("status", "complete") != "complete":
                del f["results"]
        self.written = count

    def write_results(self, datasets, attrs, groups, root_attrs):
        with _h5open(self.path, "r+") as f:
            if "results" in f:
                del f["results"]
            g = f.create_group("results")
            for k, v in datasets.items():
                g.create_dataset(k, data=v)
            for k, v in attrs.items():
                _set_attr(g, k, v)
            for name, values in groups.items():
                sub = g.create_group(name)
                for k, v in values.items():
                    _set_attr(sub, k, v)
            for k, v in root_attrs.items():
                _set_attr(f, k, v)


def _samples_to_arrays(rows, fields, count):
    return {f.name: np.asarray(rows[f.name][:count], dtype=f.dtype).reshape((count,) + f.shape)
            for f in fields}


# ----------------------------------------------------------------------------------------------
# progress


class ProgressBar:
    """A one-line progress bar with steps/s and ETA on a stream (stderr by default). On a terminal it
    redraws in place at most twice a second; otherwise it writes a line every `log_interval` s."""

    def __init__(self, label, total, initial=0, stream=None, log_interval=10.0, width=24):
        self.label = label
        self.total = max(int(total), 1)
        self.initial = int(initial)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = 0.5 if self.tty else log_interval
        self.width = width
        self.t0 = time.perf_counter()
        self.last_draw = -math.inf
        self.done = self.initial

    def line(self, done, phase):
        frac = min(max(done / self.total, 0.0), 1.0)
        filled = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        rate = (done - self.initial) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else math.inf
        eta_text = "--:--" if not math.isfinite(eta) else str(datetime.timedelta(seconds=int(eta)))
        return (f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {100 * frac:5.1f}% "
                f"{done}/{self.total} steps  {phase:<9} {rate:8.1f} steps/s  ETA {eta_text}")

    def update(self, done, phase, force=False):
        self.done = done
        now = time.perf_counter()
        if not force and now - self.last_draw < self.interval:
            return
        self.last_draw = now
        text = self.line(done, phase)
        if self.tty:
            self.stream.write("\r" + text + "\x1b[K")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def note(self, text):
        if self.tty:
            self.stream.write("\r\x1b[K")
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self, phase="done"):
        self.update(self.done, phase, force=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


class _NoProgress:
    def update(self, done, phase, force=False):
        pass

    def note(self, text):
        pass

    def close(self, phase="done"):
        pass


# ----------------------------------------------------------------------------------------------
# the run


@dataclasses.dataclass
class RunSummary:
    """What :func:`run_scene` did.

    Attributes:
        path: the HDF5 file.
        scene: the scene run (with any ``steps`` override).
        status: "complete", "stopped" (stopped cleanly after a checkpoint by `stop_after_steps` or
            `max_seconds`; resume to continue) or "interrupted" (likewise, by SIGINT/SIGTERM with
            `handle_signals`).
        samples: samples in the file; planned_samples: samples of the complete run.
        steps_done: engine steps behind them (warm-up included).
        resumed_from_step: the checkpoint step this segment started from (None for a fresh run).
        wall_seconds, cpu_seconds: time of the kept work (all segments).
        results: the ``/results`` attributes (empty unless complete).
        signal: the signal that interrupted the run, or None.
    """

    path: str
    scene: Scene
    status: str
    samples: int
    planned_samples: int
    steps_done: int
    resumed_from_step: Optional[int]
    wall_seconds: float
    cpu_seconds: float
    results: Dict[str, Any]
    signal: Optional[int] = None


def _resolve_viscosity(scene, threads, progress):
    """(viscosity or None, error, source, calibration, its wall seconds, its CPU seconds) for a fresh run."""
    if scene.kind == "box":
        return None, 0.0, None, None, 0.0, 0.0
    nu = scene.flow.viscosity
    if nu == "formula":
        return None, 0.0, "formula", None, 0.0, 0.0
    if nu == "calibrate":

        key = (scene.fluid.lc, scene.fluid.n, scene.fluid.dt, scene.fluid.rule)
        if key in _CALIBRATIONS:
            # the same fluid was calibrated in this process: the same seed gives the same bits
            cal = _CALIBRATIONS[key]
            progress.note(f"{scene.name}: nu = {cal.viscosity:.5f} +- {cal.viscosity_error:.5f} "
                          "(calibrated earlier in this process)")
            return cal.viscosity, cal.viscosity_error, "calibrated", cal, 0.0, 0.0
        progress.note(f"{scene.name}: calibrating the viscosity (Kolmogorov flow, seed {CALIBRATION_SEED}) ...")
        t0 = time.perf_counter()
        cal = calibrate_viscosity(scene.params(), rule=scene.fluid.rule, seed=CALIBRATION_SEED,
                                  threads=threads)
        seconds = time.perf_counter() - t0
        _CALIBRATIONS[key] = cal
        progress.note(f"{scene.name}: nu = {cal.viscosity:.5f} +- {cal.viscosity_error:.5f} "
                      f"(formula {cal.viscosity_formula:.5f}) in {seconds:.1f} s")
        return cal.viscosity, cal.viscosity_error, "calibrated", cal, seconds, cal.cpu_seconds
    return float(nu), 0.0, "measured", None, 0.0, 0.0


def check_bounds(scene: Scene, design) -> str:
    """"" when the design is inside the method's bounds (Ma, Sc); otherwise a ParameterError, or,
    when the scene sets ``run.allow_outside_bounds``, one OutsideBoundsWarning and the reason
    (recorded in the file as ``outside_bounds``)."""
    if design is None:
        return ""
    why = design.bounds_violation()
    if not why:
        return ""
    if not scene.run.allow_outside_bounds:
        raise ParameterError(f"scene {scene.name} is outside the method's bounds: {why}. To run it anyway, "
                             "set run.allow_outside_bounds = true (command line: --allow-outside-bounds)")
    warnings.warn(f"scene {scene.name} runs outside the method's bounds (run.allow_outside_bounds): {why}",
                  OutsideBoundsWarning, stacklevel=3)
    return why


def _precheck_bounds(scene: Scene) -> None:
    """Refuse a "calibrate" scene before the calibration when the formula ν already puts it clearly
    outside the bounds (the measured ν differs from the formula by a few per cent)."""
    if scene.kind == "box" or scene.flow.viscosity != "calibrate" or scene.run.allow_outside_bounds:
        return
    d = scene.design(viscosity=scene.params().kinematic_viscosity(scene.fluid.rule))
    if d.mach > 1.15 * d.ma_max or d.schmidt < d.sc_min / 1.15:
        check_bounds(scene, d)


class _Interrupt:
    """SIGINT/SIGTERM handlers for a run in the main thread: the first signal asks the run to stop
    at the next sample boundary with a checkpoint (status "interrupted"); a second one quits at once."""

    def __init__(self, enabled: bool, note):
        self.enabled = enabled
        self.note = note
        self.signum: Optional[int] = None
        self.old: Dict[int, Any] = {}

    def __enter__(self):
        import signal
        import threading

        if self.enabled and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.signum is not None:
            self.__exit__(None, None, None)
            raise KeyboardInterrupt
        self.signum = signum
        self.note("signal received: stopping at the next sample boundary with a checkpoint "
                  "(a second signal quits at once and loses the work since the last checkpoint)")

    def __exit__(self, *exc):
        import signal

        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        self.old = {}
        return False


def _comparable(scene: Scene) -> Dict[str, Any]:
    return {k: v for k, v in scene.flat().items() if k not in RESUMABLE_CHANGES}


class _Runner:
    def __init__(self, scene: Scene, out: str, threads, progress, stop_after_steps, max_seconds,
                 keep_checkpoint):
        self.scene = scene
        self.out = out
        self.ckdir = checkpoint_dir(out)
        self.threads = threads
        self.stop_after_steps = stop_after_steps
        self.max_seconds = max_seconds
        self.keep_checkpoint = keep_checkpoint
        self.progress = progress
        self.every = scene.run.sample_every
        self.planned = scene.run.samples
        self.interrupt = _Interrupt(False, progress.note)

    # -- set-up --------------------------------------------------------------------------------

    def fresh(self):
        scene = self.scene
        self.resumed_from = None
        self.meta = {"resumes": 0, "started_utc": _utc_now(), "wall_base": 0.0, "cpu_base": 0.0}
        _precheck_bounds(scene)
        nu, nu_err, source, cal, cal_seconds, cal_cpu = _resolve_viscosity(scene, self.threads, self.progress)
        self.design = None if scene.kind == "box" else scene.design(
            viscosity=nu, viscosity_error=nu_err, viscosity_source=source, calibration=cal)
        self.outside_bounds = check_bounds(scene, self.design)
        self.meta.update(outside_bounds=self.outside_bounds,
                         viscosity=None if self.design is None else self.design.viscosity,
                         viscosity_error=0.0 if self.design is None else self.design.viscosity_error,
                         viscosity_source=source, calibration_wall_seconds=cal_seconds,
                         calibration_cpu_seconds=cal_cpu)
        self.warmup = scene.warmup_steps(None if self.design is None else self.design.viscosity)
        self.fluid, self.colloid_info = _build_fluid(scene, self.design, self.threads)
        self.observer = OBSERVERS[scene.kind](scene, self.design, self.fluid)
        self.fields = self.observer.fields()
        self.rows = {f.name: [] for f in self.fields}
        self.sampler_state = None
        if os.path.isdir(self.ckdir):
            shutil.rmtree(self.ckdir)
        self.file = _ResultsFile(self.out, self.fields)
        self.file.create(scene, self._root_attrs("running"), _design_attrs(scene, self.design),
                         self.colloid_info, self._static(), scene.output.chunk_samples)
        if self.warmup == 0:
            self._start_sampling()

    def resume_from_checkpoint(self):

        with np.load(os.path.join(self.ckdir, "samples.npz"), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in z.files if k != "meta"}
        if meta.get("format") != FORMAT:
            raise StateError(f"{self.ckdir}/samples.npz is not an mpcflow run checkpoint")
        stored = Scene.from_toml(meta["scene_toml"], source=f"{self.ckdir}/samples.npz")
        old, new = _comparable(stored), _comparable(self.scene)
        changed = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        if changed:
            k = changed[0]
            raise ParameterError(
                f"cannot resume {self.out}: scene key {k} was {old.get(k)!r} and is now {new.get(k)!r} "
                f"(a resumed run may change only {', '.join(RESUMABLE_CHANGES)}); start a new run "
                "(force=True / --force) instead")
        self.fluid = Fluid.load_checkpoint(os.path.join(self.ckdir, "fluid.ckpt"), threads=self.threads)
        step = self.fluid.steps_done
        if meta["step"] < step:
            raise StateError(f"{self.ckdir}: samples.npz (step {meta['step']}) is older than fluid.ckpt "
                             f"(step {step}); the checkpoint is damaged, start a new run")
        self.meta = meta
        self.meta["checkpoint_step"] = step
        self.resumed_from = step
        self.meta["resumes"] = int(meta.get("resumes", 0)) + 1
        self.warmup = int(meta["warmup_steps"])
        self.design = None if self.scene.kind == "box" else self.scene.design(
            viscosity=meta["viscosity"] if meta["viscosity_source"] != "formula" else None,
            viscosity_error=meta["viscosity_error"], viscosity_source=meta["viscosity_source"])
        self.colloid_info = meta.get("colloid_info", {})
        self.observer = OBSERVERS[self.scene.kind](self.scene, self.design, self.fluid)
        self.fields = self.observer.fields()
        keep = 0 if step < self.warmup else (step - self.warmup) // self.every
        if step >= self.warmup and (step - self.warmup) % self.every:
            raise StateError(f"{self.ckdir}: checkpoint step {step} is not at a sample boundary")
        have = int(arrays["step"].shape[0])
        if have < keep:
            raise StateError(f"{self.ckdir}: samples.npz holds {have} samples, fluid.ckpt needs {keep}")
        if keep > self.planned:
            raise ParameterError(
                f"cannot resume {self.out} with run.steps = {self.scene.run.steps}: the checkpoint already "
                f"holds {keep} samples ({keep * self.every} steps); give steps >= {keep * self.every}")
        self.rows = {f.name: list(arrays[f.name][:keep]) for f in self.fields}
        self.meta["checkpoint_samples"] = keep
        self.sampler_state = meta.get("sampler_state")
        if self.sampler_state is not None:
            self.observer.resume(self.fluid, self.sampler_state)
        self.file = _ResultsFile(self.out, self.fields)
        try:
            self.file.sync(self.rows, keep, self._root_attrs("running"))
        except (OSError, KeyError):
            damaged = self.out + ".damaged"
            if os.path.exists(self.out):
                os.replace(self.out, damaged)
            self.progress.note(f"{self.out} could not be opened; rebuilt from the checkpoint "
                               f"(old file kept as {damaged})")
            self.file.create(self.scene, self._root_attrs("running"), _design_attrs(self.scene, self.design),
                             self.colloid_info, self._static(), self.scene.output.chunk_samples)
            self.file.sync(self.rows, keep, self._root_attrs("running"))
        if self.sampler_state is not None:
            self.file.sync(self.rows, keep, self._sampler_attrs())

    def _static(self):
        if self.scene.kind == "poiseuille":
            return {"bin_edges": self.observer.edges()}
        return {}

    # -- bookkeeping ---------------------------------------------------------------------------

    def _times(self):
        return (self.meta["wall_base"] + time.perf_counter() - self.t0,
                self.meta["cpu_base"] + time.process_time() - self.c0)

    def _root_attrs(self, status):
        from . import __version__

        s = self.scene
        attrs = {
            "format": FORMAT, "format_version": FORMAT_VERSION, "mpcflow_version": __version__,
            "scene_name": s.name, "kind": s.kind, "scene_toml": s.to_toml(), "seed": s.run.seed,
            "status": status, "warmup_steps": self.warmup, "sample_every": self.every,
            "planned_samples": self.planned, "samples": len(self.rows["step"]) if hasattr(self, "rows") else 0,
            "particle_count": self.fluid.particle_count, "sampling_start_step": self.warmup,
            "steps_done": self.fluid.steps_done, "started_utc": self.meta["started_utc"],
            "updated_utc": _utc_now(), "resumes": self.meta["resumes"],
            "calibration_wall_seconds": self.meta.get("calibration_wall_seconds", 0.0),
            "calibration_cpu_seconds": self.meta.get("calibration_cpu_seconds", 0.0),
            "checkpoint_step": self.meta.get("checkpoint_step", -1),
            "checkpoint_samples": self.meta.get("checkpoint_samples", -1),
            "outside_bounds": self.meta.get("outside_bounds", ""),
        }
        if hasattr(self, "t0"):
            attrs["wall_seconds"], attrs["cpu_seconds"] = self._times()
        else:
            attrs["wall_seconds"], attrs["cpu_seconds"] = self.meta["wall_base"], self.meta["cpu_base"]
        return attrs

    def _sampler_attrs(self):
        return {k: v for k, v in (self.sampler_state or {}).items()}

    def _start_sampling(self):
        self.sampler_state = self.observer.start(self.fluid)
        if self.sampler_state:
            self.file.sync(self.rows, self.file.written, self._sampler_attrs())

    def _flush(self, status="running"):
        count = len(self.rows["step"])
        self.file.sync(self.rows, count, self._root_attrs(status))
        self.last_flush = time.perf_counter()

    def _checkpoint(self, status="running"):
        self._flush(status)
        count = len(self.rows["step"])
        step = self.fluid.steps_done
        wall, cpu = self._times()
        meta = dict(self.meta)
        meta.update(format=FORMAT, format_version=FORMAT_VERSION, scene_toml=self.scene.to_toml(),
                    step=step, samples=count, warmup_steps=self.warmup, wall_base=wall, cpu_base=cpu,
                    sampler_state=self.sampler_state, colloid_info=_jsonable(self.colloid_info))
        meta.pop("checkpoint_step", None)
        meta.pop("checkpoint_samples", None)
        buf = io.BytesIO()
        np.savez(buf, meta=np.array(json.dumps(meta)), **_samples_to_arrays(self.rows, self.fields, count))
        os.makedirs(self.ckdir, exist_ok=True)
        for name in os.listdir(self.ckdir):  # leftovers of a write that was killed
            if name.startswith(".tmp-") or name.startswith(".ckpt-"):
                os.unlink(os.path.join(self.ckdir, name))
        atomic_write_bytes(os.path.join(self.ckdir, "samples.npz"), buf.getvalue())
        self.fluid.save_checkpoint(os.path.join(self.ckdir, "fluid.ckpt"))
        self.meta["checkpoint_step"], self.meta["checkpoint_samples"] = step, count
        self.file.sync(self.rows, count, {"checkpoint_step": step, "checkpoint_samples": count})
        self.last_ckpt_step, self.last_ckpt_time = step, time.perf_counter()

    def _checkpoint_due(self):
        r = self.scene.run
        if r.checkpoint_every_steps and self.fluid.steps_done - self.last_ckpt_step >= r.checkpoint_every_steps:
            return True
        return bool(r.checkpoint_every_seconds) and \
            time.perf_counter() - self.last_ckpt_time >= r.checkpoint_every_seconds

    def _stop_due(self):
        if self.interrupt.signum is not None:
            return True
        if self.stop_after_steps is not None and self.fluid.steps_done >= self.stop_after_steps:
            return True
        return self.max_seconds is not None and time.perf_counter() - self.t0 >= self.max_seconds

    def _advance(self, steps, phase):
        """Step `steps` in chunks of about a second, updating the progress bar in between."""
        left = steps
        while left > 0:
            chunk = max(1, min(left, int(self.rate)))
            t = time.perf_counter()
            self.fluid.step(chunk)
            elapsed = time.perf_counter() - t
            if elapsed > 0:
                self.rate = max(1.0, 0.5 * self.rate + 0.5 * chunk / elapsed)
            left -= chunk
            self.bar.update(self.fluid.steps_done, phase)

    # -- the loop ------------------------------------------------------------------------------

    def loop(self):
        total = self.warmup + self.planned * self.every
        self.t0, self.c0 = time.perf_counter(), time.process_time()
        self.last_ckpt_step = self.fluid.steps_done
        self.last_ckpt_time = self.last_flush = self.t0
        self.rate = 10.0
        self.bar = self.progress if isinstance(self.progress, _NoProgress) else \
            ProgressBar(self.scene.name, total, initial=self.fluid.steps_done, stream=self.progress.stream)
        self.bar.update(self.fluid.steps_done, "start", force=True)
        while self.fluid.steps_done < self.warmup:
            self._advance(min(self.warmup - self.fluid.steps_done, max(1, int(self.rate))), "warm-up")
            if self.fluid.steps_done == self.warmup:
                self._start_sampling()
            if self._stop_due():
                return self._stop()
            if self._checkpoint_due():
                self._checkpoint()
        chunk = self.scene.output.chunk_samples
        flush_every = self.scene.output.flush_every_seconds
        while len(self.rows["step"]) < self.planned:
            self._advance(self.every, "sampling")
            for k, v in self.observer.sample(self.fluid).items():
                self.rows[k].append(v)
            pending = len(self.rows["step"]) - self.file.written
            if self._stop_due():
                return self._stop()
            if self._checkpoint_due():
                self._checkpoint()
            elif pending >= chunk or (flush_every and time.perf_counter() - self.last_flush >= flush_every):
                self._flush()
        return self._finish()

    def _stop(self):
        status = "stopped" if self.interrupt.signum is None else "interrupted"
        self._checkpoint(status)
        self.bar.close(status)
        return self._summary(status, {})

    def _finish(self):
        count = len(self.rows["step"])
        samples = _samples_to_arrays(self.rows, self.fields, count)
        datasets, attrs, groups = self.observer.results(samples)
        name, series = self.observer.observable(samples)
        z = drift_check(series)
        attrs.update(observable=name, drift_z=z, drift_checked=bool(math.isfinite(z)),
                     stationary=bool(math.isfinite(z) and abs(z) < 3.0))
        if self.keep_checkpoint:
            self._checkpoint("complete")
        else:
            self._flush("complete")
        self.file.write_results(datasets, attrs, groups, self._root_attrs("complete"))
        if not self.keep_checkpoint and os.path.isdir(self.ckdir):
            shutil.rmtree(self.ckdir)
        self.bar.close("complete")
        return self._summary("complete", attrs)

    def _summary(self, status, results):
        wall, cpu = self._times()
        return RunSummary(path=self.out, scene=self.scene, status=status, samples=len(self.rows["step"]),
                          planned_samples=self.planned, steps_done=self.fluid.steps_done,
                          resumed_from_step=self.resumed_from, wall_seconds=wall, cpu_seconds=cpu,
                          results=results, signal=self.interrupt.signum)


def _jsonable(d):
    out = {}
    for k, v in (d or {}).items():
        out[k] = v.tolist() if isinstance(v, np.ndarray) else (v.item() if isinstance(v, np.generic) else v)
    return out


class _StreamProgress:
    def __init__(self, stream):
        self.stream = stream

    def note(self, text):
        self.stream.write(text + "\n")
        self.stream.flush()


def run_scene(scene: Union[Scene, str, os.PathLike, dict], out: Optional[str] = None, *, resume: bool = False,
              force: bool = False, steps: Optional[int] = None, threads: Optional[int] = None,
              progress: Union[bool, Any] = True, stop_after_steps: Optional[int] = None,
              max_seconds: Optional[float] = None, keep_checkpoint: bool = True,
              handle_signals: bool = False) -> RunSummary:
    """Run a scene to its HDF5 file (module docstring), or resume it.

    Args:
        scene: a :class:`mpcflow.scene.Scene`, a TOML path, a shipped scene name or a dict.
        out: HDF5 path (default ``output.path`` or ``<name>.h5``); checkpoints go to ``out.checkpoint/``.
        resume: continue from the last checkpoint (bit for bit); without one, start afresh. Without
            `steps` the run keeps the length it was started with; a complete run is returned as it
            is, unless `steps` asks for more.
        force: overwrite an existing output file (otherwise an existing file is an error unless
            `resume`).
        steps: override ``run.steps`` (sampled steps); with `resume` it may extend a run.
        threads: engine threads (results do not depend on it).
        progress: True for a bar on stderr, False for none, or a text stream to write it to.
        stop_after_steps: stop cleanly (checkpoint, status "stopped") once the engine has done this
            many steps (warm-up included); resume later.
        max_seconds: stop cleanly after this much wall time in this call (a batch-queue limit).
        keep_checkpoint: keep the final checkpoint of a complete run (allows extending it).
        handle_signals: in the main thread, let SIGINT and SIGTERM stop the run as `max_seconds`
            does (checkpoint, status "interrupted"; a second signal quits at once). The command
            line sets it.

    Returns:
        RunSummary

    Raises:
        ParameterError: a bad scene or option (before any computation), or a resume with a scene that
            differs in more than ``RESUMABLE_CHANGES``.
        StateError: the output exists (and neither `resume` nor `force`), or a damaged checkpoint.
    """
    scene = load_scene(scene)
    if steps is not None:
        scene = scene.with_overrides({"run.steps": steps})
    if stop_after_steps is not None and (isinstance(stop_after_steps, bool) or
                                         not isinstance(stop_after_steps, int) or stop_after_steps < 1):
        raise ParameterError(f"invalid parameter stop_after_steps = {stop_after_steps!r}: an integer >= 1")
    if max_seconds is not None and not (isinstance(max_seconds, (int, float)) and max_seconds > 0):
        raise ParameterError(f"invalid parameter max_seconds = {max_seconds!r}: a number > 0")
    out = os.fspath(out) if out is not None else scene.output_path()
    if progress is True:
        prog = _StreamProgress(sys.stderr)
    elif progress is False or progress is None:
        prog = _NoProgress()
    else:
        prog = _StreamProgress(progress)
    directory = os.path.dirname(os.path.abspath(out))
    os.makedirs(directory, exist_ok=True)
    has_ckpt = os.path.isfile(os.path.join(checkpoint_dir(out), "fluid.ckpt")) and \
        os.path.isfile(os.path.join(checkpoint_dir(out), "samples.npz"))
    if resume and has_ckpt and steps is None:
        # without a new length, a resumed run keeps the length it was started with
        planned_steps = _checkpoint_scene(out).run.steps
        if planned_steps != scene.run.steps:
            scene = scene.with_overrides({"run.steps": planned_steps})
    runner = _Runner(scene, out, threads, prog, stop_after_steps, max_seconds, keep_checkpoint)
    runner.interrupt.enabled = handle_signals
    if resume and has_ckpt:
        done = _complete_run(out)
        if done is not None and done.get("planned_samples") == scene.run.samples \
                and done.get("scene_toml") and _comparable(Scene.from_toml(done["scene_toml"])) == _comparable(scene):
            prog.note(f"{out}: already complete ({done['samples']} samples)")
            return _summary_from_file(out, scene)
        runner.resume_from_checkpoint()
        prog.note(f"{scene.name}: resuming {out} from step {runner.fluid.steps_done} "
                  f"({len(runner.rows['step'])} samples kept)")
    else:
        if resume:
            done = _complete_run(out)
            if done is not None and done.get("planned_samples") == scene.run.samples:
                prog.note(f"{out}: already complete ({done['samples']} samples)")
                return _summary_from_file(out, scene)
            if done is not None:
                raise StateError(f"cannot extend {out}: it has no checkpoint (it was finished with "
                                 "keep_checkpoint=False)")
            if os.path.exists(out):
                prog.note(f"{out}: no checkpoint to resume from; starting afresh")
        elif os.path.exists(out) and not force:
            raise StateError(f"output file {out} exists: resume it (resume=True / --resume) or overwrite it "
                             "(force=True / --force)")
        with runner.interrupt:
            runner.fresh()
            return runner.loop()
    with runner.interrupt:
        return runner.loop()


def _checkpoint_scene(out) -> Scene:
    """The scene stored in the checkpoint of `out`."""
    path = os.path.join(checkpoint_dir(out), "samples.npz")
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
    return Scene.from_toml(meta["scene_toml"], source=path)


def _complete_run(out):
    """Root attributes of a complete run file, or None."""
    if not os.path.exists(out):
        return None
    try:
        with _h5open(out, "r") as f:
            attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    except OSError:
        return None
    return attrs if attrs.get("status") == "complete" else None


def _summary_from_file(out, scene):
    data = load_run(out)
    a = data.attrs
    return RunSummary(path=out, scene=scene, status=a["status"], samples=int(a["samples"]),
                      planned_samples=int(a["planned_samples"]), steps_done=int(a["steps_done"]),
                      resumed_from_step=None, wall_seconds=float(a["wall_seconds"]),
                      cpu_seconds=float(a["cpu_seconds"]), results=data.results_attrs)


# ----------------------------------------------------------------------------------------------
# reading a run file


@dataclasses.dataclass
class RunData:
    """A run file read back (:func:`load_run`).

    Attributes:
        path: the file; attrs: root attributes (str, numbers); scene: the :class:`Scene`;
        design, colloid: the ``/design`` and ``/colloid`` attributes (empty dicts if absent);
        samples: name → array (S, ...) of ``/samples``; bin_edges: poiseuille bin edges or None;
        results_attrs: ``/results`` attributes; results: ``/results`` datasets;
        results_groups: ``/results`` subgroup name → attributes. Empty unless complete.
    """

    path: str
    attrs: Dict[str, Any]
    scene: Scene
    design: Dict[str, Any]
    colloid: Dict[str, Any]
    samples: Dict[str, np.ndarray]
    bin_edges: Optional[np.ndarray]
    results_attrs: Dict[str, Any]
    results: Dict[str, np.ndarray]
    results_groups: Dict[str, Dict[str, Any]]

    @property
    def complete(self) -> bool:
        return self.attrs.get("status") == "complete"


def _attrs(node):
    out = {}
    for k, v in node.attrs.items():
        if isinstance(v, bytes):
            v = v.decode()
        elif isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    return out


def load_run(path) -> RunData:
    """Read a run file (complete or not) into memory."""
    with _h5open(path, "r") as f:
        attrs = _attrs(f)
        if attrs.get("format") != FORMAT:
            raise StateError(f"{path} is not an mpcflow run file (format {attrs.get('format')!r})")
        scene = Scene.from_toml(attrs["scene_toml"], source=str(path))
        samples = {k: f["samples"][k][()] for k in f["samples"]}
        res = f.get("results")
        return RunData(
            path=str(path), attrs=attrs, scene=scene,
            design=_attrs(f["design"]) if "design" in f else {},
            colloid=_attrs(f["colloid"]) if "colloid" in f else {},
            samples=samples, bin_edges=f["bin_edges"][()] if "bin_edges" in f else None,
            results_attrs=_attrs(res) if res is not None else {},
            results={k: res[k][()] for k in res if hasattr(res[k], "shape")} if res is not None else {},
            results_groups={k: _attrs(res[k]) for k in res if not hasattr(res[k], "shape")} if res is not None else {})


def summarize(data: RunData) -> str:
    """A few lines on a run file: scene, progress, and the main results with their errors."""
    a, r = data.attrs, data.results_attrs
    lines = [f"{data.path}: {a['scene_name']} ({a['kind']}), status {a['status']}, {a['samples']}/"
             f"{a['planned_samples']} samples every {a['sample_every']} steps after {a['warmup_steps']} "
             f"warm-up; {a['particle_count']} particles; {a['wall_seconds']:.1f} s wall, "
             f"{a['cpu_seconds']:.1f} s CPU"]
    if not r:
        return "\n".join(lines)
    kind = a["kind"]
    if kind == "box":
        lines.append(f"  temperature {r['temperature']:.5f} +- {r['temperature_error']:.5f}")
    elif kind == "poiseuille":
        fit = data.results_groups.get("fit", {})
        lines.append(f"  u_max = {fit.get('max_velocity', math.nan):.5f} +- "
                     f"{fit.get('max_velocity_error', math.nan):.5f} (design {data.design['max_velocity']:.5f});"
                     f" nu_eff = {fit.get('viscosity', math.nan):.4f} +- {fit.get('viscosity_error', math.nan):.4f};"
                     f" slip u(R)/u_max = {fit.get('slip_fraction', math.nan):+.4f} +- "
                     f"{fit.get('slip_fraction_error', math.nan):.4f}")
    elif kind == "constrained":
        lines.append(f"  f_lift = {r['lift_force']:.5g} +- {r['lift_force_error']:.2g} (f/(rho nu^2) = "
                     f"{r['lift_force_scaled']:.4g} +- {r['lift_force_scaled_error']:.2g}); v_z = "
                     f"{r['axial_velocity']:.5f} +- {r['axial_velocity_error']:.5f} (u(r) = "
                     f"{r['local_flow_velocity']:.5f})")
    else:
        R = data.scene.channel.radius
        err = r.get("mean_r_error", math.nan) / R
        how = "blocking error" if r.get("mean_r_converged") else \
            "blocking error, no plateau: a lower bound, run longer"
        lines.append(f"  <r>/R = {r['mean_r'] / R:.4f} +- {err:.4f} ({how}), r/R in "
                     f"[{r['min_r'] / R:.3f}, {r['max_r'] / R:.3f}]")
    if r.get("drift_checked"):
        hint = "" if r["stationary"] else \
            "  (NOT stationary: drop the start with mpcflow report --discard, or run longer)"
        lines.append(f"  stationarity ({r['observable']}): second - first half = {r['drift_z']:+.2f} sigma{hint}")
    else:
        lines.append(f"  stationarity ({r['observable']}): too few samples to check (< 32)")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# dropping the initial part of a run in the analysis


@dataclasses.dataclass(frozen=True)
class Discard:
    """Which initial part of each run the analysis drops (``mpcflow report --discard``).

    ``mode`` is ``"none"``, ``"steps"`` (``value`` engine steps counted from the start of the run,
    step 0, when the colloid is released; the warm-up counts towards them), ``"fraction"``
    (``value`` in [0, 1) of each run's samples) or ``"auto"`` (per run, the start of the stationary
    part of its main observable by :func:`mpcflow.stats.equilibration_start`, at most half the
    samples; a run with fewer than 64 samples is kept whole). A sample is dropped when its block of
    ``sample_every`` steps begins before the cut.
    """

    mode: str = "none"
    value: float = 0.0

    #: at least this many samples of every run are kept
    MIN_KEEP = 16

    @classmethod
    def parse(cls, spec, option: str = "--discard") -> "Discard":
        """``None``/``0`` → none; an integer or ``"5000"`` → steps; ``"20%"`` → fraction; ``"auto"``.

        Raises:
            ParameterError: anything else (naming `option`, the value and the valid forms).
        """
        if isinstance(spec, Discard):
            return spec
        valid = ("STEPS (an integer >= 0, engine steps from the start of the run), X% (0 <= X < 100, "
                 "of each run's samples) or auto")
        if spec is None:
            return cls()
        if isinstance(spec, bool):
            raise ParameterError(f"invalid option {option} {spec!r}: {valid}")
        if isinstance(spec, (int, np.integer)):
            text = str(int(spec))
        elif isinstance(spec, str):
            text = spec.strip()
        else:
            raise ParameterError(f"invalid option {option} {spec!r}: {valid}")
        if text.lower() == "auto":
            return cls("auto", math.nan)
        if text.endswith("%"):
            try:
                x = float(text[:-1])
            except ValueError:
                x = math.nan
            if not (math.isfinite(x) and 0 <= x < 100):
                raise ParameterError(f"invalid option {option} {spec!r}: {valid}")
            return cls("fraction", x / 100.0) if x > 0 else cls()
        try:
            x = float(text)                       # "5000", "1e5", "2.5e4"
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x == int(x)):
            raise ParameterError(f"invalid option {option} {spec!r}: {valid}")
        steps = int(x)
        if steps < 0:
            raise ParameterError(f"invalid option {option} {spec!r}: {valid}")
        return cls("steps", float(steps)) if steps > 0 else cls()

    def describe(self) -> str:
        if self.mode == "none":
            return "none"
        if self.mode == "steps":
            return f"the first {int(self.value)} steps of each run (from its start, warm-up included)"
        if self.mode == "fraction":
            return f"the first {100 * self.value:g}% of each run's samples"
        return "auto (per run: start of the stationary part, Chodera 2016)"

    def samples_of(self, data: "RunData", option: str = "--discard") -> int:
        """How many initial samples of the run `data` to drop.

        Raises:
            ParameterError: fewer than MIN_KEEP samples would remain (naming `option` and the run).
        """
        n = int(np.asarray(data.samples["step"]).size)
        if self.mode == "none" or n == 0:
            return 0
        every = int(data.attrs["sample_every"])
        if self.mode == "steps":
            block_start = np.asarray(data.samples["step"], dtype=np.int64) - every
            k = int(np.count_nonzero(block_start < self.value))
        elif self.mode == "fraction":
            k = int(math.floor(self.value * n))
        else:

            name, series = _observer_for(data).observable(data.samples)
            series = np.asarray(series, dtype=float)
            if series.size < 2 * 32 or not np.all(np.isfinite(series)) or np.ptp(series) == 0:
                return 0
            return equilibration_start(series).start
        if n - k < self.MIN_KEEP:
            steps_done = int(data.attrs["steps_done"])
            start = int(data.attrs["sampling_start_step"])
            most = start + (n - self.MIN_KEEP) * every
            raise ParameterError(
                f"invalid option {option} {int(self.value) if self.mode == 'steps' else f'{100 * self.value:g}%'}: "
                f"it would leave {n - k} of the {n} samples of {data.path} (steps {start}-{steps_done}); "
                f"at least {self.MIN_KEEP} must remain, i.e. at most {most} steps or "
                f"{100 * (n - self.MIN_KEEP) / n:.0f}% for this run")
        return k


def _observer_for(data: "RunData"):
    """The sampler of the run's kind, rebuilt from a run file (for the analysis of its samples)."""
    from types import SimpleNamespace

    fluid = SimpleNamespace(particle_count=int(data.attrs["particle_count"]))
    design = SimpleNamespace(**data.design) if data.design else None
    return OBSERVERS[data.scene.kind](data.scene, design, fluid)


def analysis_results(data: "RunData", samples=None):
    """``/results`` computed from `samples` (default: all of the run's) exactly as the run computes
    them at its end: (datasets, attributes with the drift check, subgroups)."""
    samples = data.samples if samples is None else samples
    obs = _observer_for(data)
    datasets, attrs, groups = obs.results(samples)
    name, series = obs.observable(samples)
    z = drift_check(series)
    attrs.update(observable=name, drift_z=z, drift_checked=bool(math.isfinite(z)),
                 stationary=bool(math.isfinite(z) and abs(z) < 3.0))
    return datasets, attrs, groups


def discard_initial(data: "RunData", discard, option: str = "--discard") -> "RunData":
    """The run `data` without its initial part (:class:`Discard`): samples cut, ``/results``
    recomputed from the kept samples (:func:`analysis_results`), and the root attributes
    ``discarded_samples``, ``analysis_start_step`` (the engine step at which the block of the first
    kept sample begins; the warm-up when nothing is dropped) and ``samples`` (kept) set. A run that is
    not complete, or nothing to drop, is returned as it is (with ``discarded_samples = 0``)."""
    d = Discard.parse(discard, option)
    k = d.samples_of(data, option) if data.complete else 0
    attrs = dict(data.attrs)
    start = int(attrs.get("sampling_start_step", 0))
    if k == 0:
        attrs.update(discarded_samples=0, analysis_start_step=start)
        return dataclasses.replace(data, attrs=attrs)
    samples = {name: np.asarray(v)[k:] for name, v in data.samples.items()}
    datasets, res_attrs, groups = analysis_results(data, samples)
    datasets = {n: np.asarray(v) for n, v in datasets.items()}
    every = int(attrs["sample_every"])
    attrs.update(discarded_samples=k, analysis_start_step=start + k * every, samples=int(samples["step"].size))
    return dataclasses.replace(data, attrs=attrs, samples=samples, results_attrs=res_attrs, results=datasets,
                               results_groups=groups)
