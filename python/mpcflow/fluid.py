"""The MPCD fluid in a periodic box (SPEC §2): build, step, read and set the particle state.

Example:
    >>> import mpcflow
    >>> fl = mpcflow.Fluid.periodic_box(mpcflow.Params(lc=1.0, n=10, dt=0.1), box=(4, 4, 4), seed=1)
    >>> fl.step(10)
    >>> fl.positions().shape
    (640, 3)
"""

from __future__ import annotations

import numbers

import numpy as np

from . import _core
from .errors import ParameterError
from .rules import check_rule



def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**64:
        raise ParameterError(f"invalid parameter seed = {seed!r}: an integer in [0, 2^64)")
    return int(seed)


def _check_vector(name, value):
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter {name} = {value!r}: three numbers") from None
    if arr.shape != (3,):
        raise ParameterError(f"invalid parameter {name} = {value!r}: three numbers")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"invalid parameter {name} = {value!r}: three finite numbers")
    return [float(x) for x in arr]


def atomic_write_bytes(path, data, prefix=".tmp-"):
    """Write `data` to `path` atomically: a temporary file in the same directory is written, flushed
    to disk and renamed over `path` (then the directory is synced), so a crash leaves the old or the
    new content, never a partial file. `prefix` names the temporary file."""
    import os
    import tempfile

    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=prefix, dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def _check_threads(threads):
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or not 1 <= threads <= 1024:
        raise ParameterError(f"invalid parameter threads = {threads!r}: an integer in [1, 1024] or None")
    return int(threads)


def _check_count(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
        raise ParameterError(f"invalid parameter {name} = {value!r}: an integer in [{lo}, {hi}]")
    return int(value)


def _check_number(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise ParameterError(f"invalid parameter {name} = {value!r}: a finite number")
    return float(value)


class Fluid:
    """An MPCD fluid (MPC-AT+a or MPC-AT−a) in a periodic cuboid.

    Rows of every array are ordered by particle id; ids never change.
    """

    def __init__(self, sim):
        self._sim = sim

    @classmethod
    def periodic_box(cls, params, box, seed, rule="at+a", body_force=(0.0, 0.0, 0.0),
                     kolmogorov=None, threads=None):
        """A fluid at rest in a periodic box.

        Args:
            params: :class:`mpcflow.Params` (lc, n, dt, m, kbt).
            box: edge lengths (Lx, Ly, Lz), each a multiple of ``params.lc``.
            seed: integer in [0, 2^64); fixes the run bit for bit, for any thread count.
            rule: ``"at+a"`` (angular-momentum conserving, default) or ``"at-a"``.
            body_force: constant body force per unit mass (acceleration) on every particle.
            kolmogorov: optional ``(amplitude, wavenumber)``: extra acceleration
                ``amplitude * sin(wavenumber * y)`` along x.
            threads: worker threads for this fluid (None: all cores, or RAYON_NUM_THREADS).

        Returns:
            Fluid
        """
        if not isinstance(params, _core.Params):
            raise ParameterError(f"invalid parameter params = {params!r}: an mpcflow.Params")
        rule = check_rule(rule)
        box = _check_vector("box", box)
        body_force = _check_vector("body_force", body_force)
        if kolmogorov is not None:
            try:
                amp, k = (float(x) for x in kolmogorov)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"invalid parameter kolmogorov = {kolmogorov!r}: (amplitude, wavenumber) or None"
                ) from None
            kolmogorov = (amp, k)
        sim = _core.Simulation.periodic_box(params, rule.lower(), box, _check_seed(seed), body_force,
                                            kolmogorov, _check_threads(threads))
        return cls(sim)

    @classmethod
    def channel(cls, params, radius, length, seed, rule="at+a", body_force=0.0, bounce="exact", ghosts=True,
                threads=None):
        """A fluid at rest in the circular channel (axis z, periodic in z), driven along z.

        Args:
            params: :class:`mpcflow.Params`.
            radius: channel radius R (at least one cell).
            length: channel length L along z, a multiple of ``params.lc``.
            seed: integer in [0, 2^64).
            rule: ``"at+a"`` or ``"at-a"``.
            body_force: body force per unit mass g along z (Poiseuille drive; u_max = g R² / (4 ν)).
            bounce: ``"exact"`` (reflection at the exact crossing point, default) or ``"halves"``
                (the paper's two-halves procedure).
            ghosts: fill the wall-cut cells with ghost particles (Lamura et al. 2001).
            threads: worker threads (None: all cores, or RAYON_NUM_THREADS).

        Returns:
            Fluid
        """
        if not isinstance(params, _core.Params):
            raise ParameterError(f"invalid parameter params = {params!r}: an mpcflow.Params")
        rule = check_rule(rule)
        if bounce not in ("exact", "halves"):
            raise ParameterError(f"invalid parameter bounce = {bounce!r}: one of ('exact', 'halves')")
        radius = _check_number("radius", radius)
        length = _check_number("length", length)
        body_force = _check_number("body_force", body_force)
        sim = _core.Simulation.channel(params, rule.lower(), radius, length, _check_seed(seed), body_force,
                                       bounce, bool(ghosts), _check_threads(threads))
        return cls(sim)

    @classmethod
    def from_checkpoint(cls, data, threads=None):
        """Rebuild a fluid from :meth:`checkpoint` bytes; it continues bit for bit.

        Raises:
            StateError: the data is not a complete mpcflow checkpoint (bad magic, truncated,
                corrupted: a checksum guards the whole content).
        """
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise ParameterError(f"invalid parameter data: bytes, not {type(data).__name__}")
        return cls(_core.Simulation.from_checkpoint(bytes(data), _check_threads(threads)))

    @classmethod
    def load_checkpoint(cls, path, threads=None):
        """Read a checkpoint file written by :meth:`save_checkpoint`."""
        with open(path, "rb") as f:
            return cls.from_checkpoint(f.read(), threads=threads)

    def checkpoint(self):
        """The whole state (scene, parameters, seed, step, particles, colloid, records) as bytes."""
        return self._sim.checkpoint()

    def save_checkpoint(self, path):
        """Write :meth:`checkpoint` to `path` atomically: a temporary file in the same directory is
        written, flushed to disk and renamed over `path`, so a crash leaves either the old or the
        new checkpoint, never a partial one."""
        atomic_write_bytes(path, self.checkpoint(), prefix=".ckpt-")

    def step(self, steps=1):
        """Advance by ``steps`` MPCD steps. The passes of a step and their order (shift, stream,
        sort, cut, collide, record) are written once, in ``Simulation::step_once`` of
        ``crates/mpcflow-core/src/sim.rs``; docs/architecture.md shows them."""
        self._sim.run(_check_count("steps", steps, 0, 2**63 - 1))

    def positions(self):
        """Positions, an (N, 3) float64 array (a copy), wrapped into the box."""
        return self._sim.positions()

    def velocities(self):
        """Velocities, an (N, 3) float64 array (a copy)."""
        return self._sim.velocities()

    def set_velocities(self, v):
        """Replace all velocities by an (N, 3) array of finite numbers."""
        if np.iscomplexobj(v):
            raise ParameterError("invalid parameter velocities: complex numbers; real finite numbers, "
                                 f"shape ({self.particle_count}, 3)")
        try:
            arr = np.ascontiguousarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(
                f"invalid parameter velocities: not convertible to float64, shape ({self.particle_count}, 3)"
            ) from None
        if arr.ndim != 2:
            raise ParameterError(
                f"invalid parameter velocities = array of shape {arr.shape}: "
                f"shape ({self.particle_count}, 3)"
            )
        self._sim.set_velocities(arr)

    def momentum(self):
        """Total momentum Σ m v as a length-3 array."""
        return np.array(self._sim.momentum())

    def temperature(self):
        """Kinetic temperature m Σ |v − v̄|² / (3 (N − 1))."""
        return self._sim.temperature()

    def shear_mode(self, k):
        """``((2/N) Σ v_x sin(k y), (2/N) Σ v_x cos(k y))``: the amplitude of u_x = A sin(k y)."""
        return self._sim.shear_mode(float(k))

    def add_colloid(self, radius, position=(0.0, 0.0, 0.0), mode="free", force=(0.0, 0.0, 0.0)):
        """Put a rigid sphere into the fluid (before the first step); fluid inside it is removed.

        Args:
            radius: sphere radius a; its mass is (4/3) π a³ ρ with the fluid's density ρ = n m / lc³,
                its moment of inertia (2/5) M a².
            position: centre (x, y, z); in the channel r⊥ ≤ R − a.
            mode: ``"free"`` (3-D motion and rotation), ``"constrained"`` (moves only along z,
                rotates freely; the removed momentum is the lift force) or ``"fixed"``.
            force: external force on the sphere, e.g. ``M g`` for true neutral buoyancy in the
                channel (the paper has none) or an extra axial force.
        """
        if mode not in ("free", "constrained", "fixed"):
            raise ParameterError(f"invalid parameter mode = {mode!r}: one of ('free', 'constrained', 'fixed')")
        self._sim.add_colloid(_check_number("colloid radius", radius), _check_vector("position", position),
                              mode, _check_vector("force", force))

    def colloid(self):
        """The colloid's state (radius, mass, inertia, mode, position, velocity, omega, force) as a
        dict of floats and arrays, or None without colloid."""
        d = self._sim.colloid_state()
        if d is None:
            return None
        for k in ("position", "velocity", "omega", "force"):
            d[k] = np.array(d[k])
        return d

    def set_colloid_motion(self, velocity, omega=(0.0, 0.0, 0.0)):
        """Set the colloid's velocity and angular velocity."""
        self._sim.set_colloid_motion(_check_vector("velocity", velocity), _check_vector("omega", omega))

    def colloid_record(self):
        """What the colloid received since the last reset: momentum from streaming and from the
        collision, angular momentum about its centre, the momentum its constraint removed, the
        radial and azimuthal parts of the fluid's momentum transfer, its unwrapped displacement, the
        momentum its wall contacts gave the wall, ``reach_misses`` (fluid particles put out of the
        sphere without momentum exchange because it strayed beyond the margin of the particles
        streamed with it; zero in every test) and the number of steps."""
        d = self._sim.colloid_record()
        for k, v in d.items():
            if isinstance(v, (list, tuple)):
                d[k] = np.array(v)
        return d

    def reset_colloid_record(self):
        self._sim.reset_colloid_record()

    def radial_profile(self, bins):
        """Sums over the particles in ``bins`` radial bins of width R/bins (channel only).

        Returns:
            (bins, 4) array with columns count, Σ v_z, Σ v_z², Σ (v_x² + v_y²).
        """
        return self._sim.radial_profile(_check_count("bins", bins, 1, 10**6))

    def wall_uptake(self):
        """Momentum the wall took up since the last reset.

        Returns:
            dict with ``bounce`` and ``ghosts`` (length-3 arrays: by bounce-back in streaming and
            by ghost particles in the collision) and ``steps``.
        """
        bounce, ghosts, steps = self._sim.wall_uptake()
        return {"bounce": np.array(bounce), "ghosts": np.array(ghosts), "steps": steps}

    def reset_wall_uptake(self):
        self._sim.reset_wall_uptake()

    @property
    def scene(self):
        """``"box"`` or ``"channel"``."""
        return self._sim.scene

    @property
    def radius(self):
        geo = self._sim.channel_geometry
        return None if geo is None else geo[0]

    @property
    def length(self):
        geo = self._sim.channel_geometry
        return None if geo is None else geo[1]

    @property
    def bounce(self):
        geo = self._sim.channel_geometry
        return None if geo is None else geo[2]

    @property
    def ghosts(self):
        geo = self._sim.channel_geometry
        return False if geo is None else geo[3]

    @property
    def body_force(self):
        """The body force per unit mass on every fluid particle, (gx, gy, gz)."""
        return np.array(self._sim.body_force)

    def timings(self):
        """Wall seconds spent per pass so far: ``{"stream_and_bin", "sort", "collide", "steps"}``."""
        return dict(self._sim.timings())

    def reset_timings(self):
        self._sim.reset_timings()

    @property
    def params(self):
        return self._sim.params

    @property
    def rule(self):
        return self._sim.rule

    @property
    def box(self):
        b = self._sim.box_len
        return None if b is None else tuple(b)

    @property
    def seed(self):
        return self._sim.seed

    @property
    def steps_done(self):
        return self._sim.steps_done

    @property
    def time(self):
        return self._sim.time

    @property
    def particle_count(self):
        return self._sim.particle_count

    @property
    def cell_count(self):
        return self._sim.cell_count

    def __repr__(self):
        where = (f"box={self.box}" if self.scene == "box" else
                 f"channel R={self.radius} L={self.length} bounce={self.bounce!r} ghosts={self.ghosts}")
        return (f"Fluid(rule={self.rule!r}, {where}, N={self.particle_count}, "
                f"steps_done={self.steps_done}, {self.params!r})")
