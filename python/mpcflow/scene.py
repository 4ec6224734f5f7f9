"""Scenes as data: what one mpcflow run contains, as a validated :class:`Scene` and as a TOML file.

A scene says what it contains and nothing else (DESIGN.md): its ``kind`` decides which sections it
may name, and the runner (:mod:`mpcflow.run`) runs only what the kind needs.

Kinds and their sections (``[fluid]``, ``[run]`` and ``[output]`` are optional everywhere)::

    kind          required sections       optional sections
    "box"         box                     fluid, run, output
    "poiseuille"  channel, flow           fluid, run, output
    "constrained" channel, flow, colloid  fluid, run, output
    "free"        channel, flow, colloid  fluid, run, output

TOML file format (MPCD units: m = kBT = 1, lengths in the simulation's length unit)::

    name = "quick-constrained"      # [A-Za-z0-9._-]+, names the output file by default
    kind = "constrained"            # box | poiseuille | constrained | free
    description = "..."             # optional free text

    [fluid]
    lc = 1.0                        # cell size, (0, 100]                         default 1.0
    n = 10.0                        # mean particles per cell, [1, 1000]          default 10.0
    dt = 0.1                        # collision time step, (0, 10]                default 0.1
    rule = "at+a"                   # "at+a" | "at-a"                             default "at+a"

    [box]                           # kind "box" only
    size = [20.0, 20.0, 20.0]       # edge lengths, each a multiple of lc in (0, 1e5]   required
    body_force = [0.0, 0.0, 0.0]    # acceleration g of every fluid particle      default 0

    [channel]                       # channel kinds only
    radius = 8.0                    # R in [lc, 1e4]                              required
    length = 16.0                   # L, a multiple of lc in (0, 1e5]             default 10 R
    bounce = "exact"                # "exact" | "halves" (the paper's)           default "exact"
    ghosts = true                   # wall ghost particles                        default true

    [flow]                          # channel kinds only
    reynolds = 10.0                 # Re = 2 R u_max / nu in [0, 1000]            required
    viscosity = "formula"           # "formula" | "calibrate" | nu in (0, 100]    default "formula"

    [colloid]                       # constrained and free only
    a_over_R = 0.3                  # sphere radius / R in (0, 1)                 required
    r_over_R = 0.4                  # (start) radial position / R, [0, 1 - a/R]   required
    mode = "constrained"            # must equal kind if given                    default kind
    neutral_buoyancy = false        # apply M g along z (SPEC §1)                 default false
    axial_force = 0.0               # extra axial force on the sphere             default 0

    [run]
    seed = 1                        # integer in [0, 2^64)                        default 1
    steps = 20000                   # sampled steps after the warm-up, [1, 1e12]  default per kind
    warmup = "auto"                 # "auto" | steps in [0, 1e12]                 default "auto"
    sample_every = 100              # steps per sample, [1, steps]                default per kind
    checkpoint_every_steps = 0      # 0 = off, else [1, 1e12]                     default 0
    checkpoint_every_seconds = 600  # wall seconds, 0 = off, [0, 1e7]             default 600

    [output]
    path = ""                       # HDF5 file; "" = "<name>.h5"                 default ""
    chunk_samples = 64              # samples per HDF5 append (and chunk)         default 64
    flush_every_seconds = 60.0      # append at least this often, [0, 1e6]       default 60
    profile_bins = 8                # poiseuille only: radial bins, [2, 1e4]      default R / lc

Per-kind defaults of ``[run]`` (those of :func:`mpcflow.poiseuille.run_poiseuille`,
:func:`mpcflow.colloid.run_constrained` and :func:`mpcflow.colloid.run_free`): steps 2000 / 20000 /
50000 / 100000 and sample_every 10 / 10 / 100 / 1000 for box / poiseuille / constrained / free.
Poiseuille and constrained runs need at least 16 samples (their errors come from a blocking analysis).

``warmup = "auto"`` means three relaxation times of the slowest viscous mode of the pipe,
3 R² / (j₀² ν Δt) steps (j₀ = 2.405, the first zero of J₀), the warm-up of the existing runners; for a
box it is 0 (the fluid starts in equilibrium). ``viscosity = "calibrate"`` measures ν before the run
(:func:`mpcflow.params.calibrate_viscosity`, seed 1, so that all runs of a sweep share the same g).

Every violation raises :class:`mpcflow.ParameterError` naming the key by its TOML path, the value
and the valid range, e.g. ``invalid scene key colloid.a_over_R = 1.2: a number in (0, 1)``; a key
that the kind does not use is an error too (``colloid`` in a poiseuille scene), as is an unknown key.

Shipped scenes (``mpcflow scenes`` lists them; :func:`load_scene` takes a name or a path):

* ``quick-box``, ``quick-poiseuille``, ``quick-constrained``, ``quick-free``: TOML files in
  ``mpcflow/scenes/``; laptop-sized (R = 8, L = 2 R), one to three minutes on two cores.
* ``paper-poiseuille-re{Re}``, ``paper-constrained-re{Re}-a{a/R}``, ``paper-free-re{Re}-a{a/R}``:
  the paper's scenes (SPEC §1: R = 25, L = 10 R, n = 10, Δt = 0.1, lc = 1.25 for Re ≤ 30 and 1.0 for
  Re = 40 as in Table 1, measured ν) for Re in :data:`PAPER_REYNOLDS` and a/R in
  :data:`PAPER_A_OVER_R`, generated from :data:`PAPER_TABLE` (one table, not 54 hand-written files).
* ``reduced-…``: the same grid at R = 10, L = 3 R, lc = 1, formula ν (minutes each); for Re ≥ 20 these
  exceed Ma = 0.3 (Ma ∝ 1/R at fixed Re and ν), which ``mpcflow scenes`` marks.

A constrained scene holds the sphere at one r; the lift-force curve f(r) of Fig. 9 is a sweep over
``colloid.r_over_R`` (:meth:`Scene.with_overrides`). ``mpcflow scenes --export DIR`` writes any of
them as TOML files to edit.

Example:
    >>> from mpcflow.scene import load_scene
    >>> s = load_scene("quick-constrained")
    >>> s.kind, s.colloid.a_over_R
    ('constrained', 0.3)
    >>> s.with_overrides({"run.seed": 7}).run.seed
    7
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import re
import sys
from typing import Any, Dict, Optional, Tuple, Union

from .errors import ParameterError
from .rules import check_rule
from .params import evaluate_parameters

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.9/3.10 (needs the 'tomli' dependency)
    import tomli as tomllib

KINDS = ("box", "poiseuille", "constrained", "free")
CHANNEL_KINDS = ("poiseuille", "constrained", "free")
COLLOID_KINDS = ("constrained", "free")
BOUNCES = ("exact", "halves")
J0_FIRST_ZERO = 2.404825557695773

#: default sampled steps and sampling interval per kind (those of the existing run functions)
DEFAULT_STEPS = {"box": 2000, "poiseuille": 20000, "constrained": 50000, "free": 100000}
DEFAULT_SAMPLE_EVERY = {"box": 10, "poiseuille": 10, "constrained": 100, "free": 1000}
#: poiseuille and constrained errors come from a blocking analysis of the samples
MIN_SAMPLES = {"box": 2, "poiseuille": 16, "constrained": 16, "free": 1}

MAX_STEPS = 10**12
SCENE_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenes")
_NAME = re.compile(r"^[A-Za-z0-9._-]+$")
_REQUIRED = object()


# ----------------------------------------------------------------------------------------------
# the sections


@dataclasses.dataclass(frozen=True)
class FluidSpec:
    """MPCD fluid: cell size lc, mean particles per cell n, time step dt, collision rule."""

    lc: float = 1.0
    n: float = 10.0
    dt: float = 0.1
    rule: str = "at+a"


@dataclasses.dataclass(frozen=True)
class BoxSpec:
    """Periodic box: edge lengths and a constant body force per unit mass."""

    size: Tuple[float, float, float]
    body_force: Tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class ChannelSpec:
    """Circular channel along z, periodic in z: radius R, length L, wall treatment."""

    radius: float
    length: float
    bounce: str = "exact"
    ghosts: bool = True


@dataclasses.dataclass(frozen=True)
class FlowSpec:
    """Poiseuille drive: Reynolds number and the source of ν used to turn it into g."""

    reynolds: float
    viscosity: Union[str, float] = "formula"


@dataclasses.dataclass(frozen=True)
class ColloidSpec:
    """The sphere: radius and (start) radial position over R, mode, external forces."""

    a_over_R: float
    r_over_R: float
    mode: str
    neutral_buoyancy: bool = False
    axial_force: float = 0.0


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """Seed, sampled steps, warm-up, sampling interval, checkpoint cadence."""

    seed: int = 1
    steps: int = 20000
    warmup: Union[str, int] = "auto"
    sample_every: int = 10
    checkpoint_every_steps: int = 0
    checkpoint_every_seconds: float = 600.0
    #: run even if Ma or Sc is outside the method's bounds (ChannelDesign.bounds_violation); off by
    #: default: such a run is refused
    allow_outside_bounds: bool = False

    @property
    def samples(self) -> int:
        """Number of samples the run takes: steps // sample_every."""
        return self.steps // self.sample_every


@dataclasses.dataclass(frozen=True)
class OutputSpec:
    """HDF5 output: path, append chunk, flush interval, radial bins of the Poiseuille profile."""

    path: str = ""
    chunk_samples: int = 64
    flush_every_seconds: float = 60.0
    profile_bins: Optional[int] = None


# ----------------------------------------------------------------------------------------------
# checking values


def _fail(path, value, valid):
    raise ParameterError(f"invalid scene key {path} = {value!r}: {valid}")


def _interval(lo, hi, lo_open, hi_open):
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _number(path, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        _fail(path, value, f"a finite number in {_interval(lo, hi, lo_open, hi_open)}")
    v = float(value)
    if (v < lo or (lo_open and v == lo)) or (v > hi or (hi_open and v == hi)):
        _fail(path, value, f"a number in {_interval(lo, hi, lo_open, hi_open)}")
    return v


def _integer(path, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
        _fail(path, value, f"an integer in [{lo:g}, {hi:g}]" if hi < 2**63 else
              f"an integer in [{lo}, 2^64)")
    return int(value)


def _choice(path, value, choices):
    if not isinstance(value, str) or value not in choices:
        _fail(path, value, "one of " + ", ".join(repr(c) for c in choices))
    return value


def _boolean(path, value):
    if not isinstance(value, bool):
        _fail(path, value, "true or false")
    return value


def _string(path, value):
    if not isinstance(value, str):
        _fail(path, value, "a string")
    return value


def _vector(path, value, lo=-math.inf, hi=math.inf, lo_open=False):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        _fail(path, value, "a list of three numbers")
    return tuple(_number(f"{path}[{i}]", x, lo, hi, lo_open) for i, x in enumerate(value))


def _multiple_of_lc(path, value, lc):
    cells = value / lc
    if abs(cells - round(cells)) > 1e-9 * max(1.0, cells):
        _fail(path, value, f"a multiple of the cell size fluid.lc = {lc:g}")


def _table(path, value):
    if not isinstance(value, dict):
        _fail(path, value, "a table ([section])")
    return value


def _take(section, path, table, key, default=_REQUIRED):
    """Pop `key` from `table` (a copy), or the default; a missing required key is an error."""
    if key in table:
        return table.pop(key)
    if default is _REQUIRED:
        where = f"{section}.{key}" if section else key
        raise ParameterError(f"missing scene key {where} (required for this kind): {path}")
    return default


def _no_leftovers(section, table, known):
    for key in table:
        where = f"{section}.{key}" if section else key
        raise ParameterError(f"unknown scene key {where}: the keys of [{section or 'top level'}] "
                             f"are {', '.join(known)}")


SECTION_KEYS = {
    "fluid": ("lc", "n", "dt", "rule"),
    "box": ("size", "body_force"),
    "channel": ("radius", "length", "bounce", "ghosts"),
    "flow": ("reynolds", "viscosity"),
    "colloid": ("a_over_R", "r_over_R", "mode", "neutral_buoyancy", "axial_force"),
    "run": ("seed", "steps", "warmup", "sample_every", "checkpoint_every_steps",
            "checkpoint_every_seconds", "allow_outside_bounds"),
    "output": ("path", "chunk_samples", "flush_every_seconds", "profile_bins"),
}
TOP_KEYS = ("name", "kind", "description")
SECTIONS = {
    "box": ("fluid", "box", "run", "output"),
    "poiseuille": ("fluid", "channel", "flow", "run", "output"),
    "constrained": ("fluid", "channel", "flow", "colloid", "run", "output"),
    "free": ("fluid", "channel", "flow", "colloid", "run", "output"),
}
REQUIRED_SECTIONS = {"box": ("box",), "poiseuille": ("channel", "flow"),
                     "constrained": ("channel", "flow", "colloid"),
                     "free": ("channel", "flow", "colloid")}


# ----------------------------------------------------------------------------------------------
# the scene


@dataclasses.dataclass(frozen=True)
class Scene:
    """One validated run definition; build it with :meth:`from_dict`, :meth:`from_toml` or
    :func:`load_scene` (the constructor does not validate)."""

    name: str
    kind: str
    fluid: FluidSpec
    run: RunSpec
    output: OutputSpec
    description: str = ""
    box: Optional[BoxSpec] = None
    channel: Optional[ChannelSpec] = None
    flow: Optional[FlowSpec] = None
    colloid: Optional[ColloidSpec] = None
    source: Optional[str] = dataclasses.field(default=None, compare=False)  #: file it came from

    # -- building ----------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Dict[str, Any], source: Optional[str] = None) -> "Scene":
        """Validate a scene given as nested dicts (the parsed TOML) and build it.

        Raises:
            ParameterError: an unknown key, a wrong type, an out-of-range value or a missing
                required key, named by its TOML path.
        """
        where = f" in {source}" if source else ""
        try:
            return cls._build(data, source)
        except ParameterError as e:
            if where and where not in str(e):
                raise ParameterError(f"{e}{where}") from None
            raise

    @classmethod
    def _build(cls, data, source):
        data = dict(_table("scene", data))
        name = _take("", "the scene's name", data, "name")
        if not isinstance(name, str) or not _NAME.match(name):
            _fail("name", name, "a string of letters, digits, '.', '_', '-'")
        kind = _choice("kind", _take("", "one of " + ", ".join(KINDS), data, "kind"), KINDS)
        description = _string("description", data.pop("description", ""))
        sections = {}
        for key in list(data):
            if key in SECTION_KEYS:
                if key not in SECTIONS[kind]:
                    raise ParameterError(
                        f"invalid scene key {key}: a {kind!r} scene does not use [{key}] (its sections "
                        f"are {', '.join(SECTIONS[kind])})")
                sections[key] = dict(_table(key, data.pop(key)))
        _no_leftovers("", data, TOP_KEYS + tuple(SECTIONS[kind]))
        for key in REQUIRED_SECTIONS[kind]:
            if key not in sections:
                raise ParameterError(f"missing scene section [{key}] (required for kind {kind!r})")

        t = sections.get("fluid", {})
        fluid = FluidSpec(
            lc=_number("fluid.lc", t.pop("lc", 1.0), 0.0, 100.0, lo_open=True),
            n=_number("fluid.n", t.pop("n", 10.0), 1.0, 1000.0),
            dt=_number("fluid.dt", t.pop("dt", 0.1), 0.0, 10.0, lo_open=True),
            rule=check_rule(t.pop("rule", "at+a"), "fluid.rule", "scene key"))
        _no_leftovers("fluid", t, SECTION_KEYS["fluid"])
        lc = fluid.lc

        box = channel = flow = colloid = None
        if kind == "box":
            t = sections["box"]
            size = _vector("box.size", _take("box", "three edge lengths", t, "size"), 0.0, 1e5, True)
            for i, edge in enumerate(size):
                _multiple_of_lc(f"box.size[{i}]", edge, lc)
            box = BoxSpec(size=size, body_force=_vector("box.body_force", t.pop("body_force", [0.0, 0.0, 0.0])))
            _no_leftovers("box", t, SECTION_KEYS["box"])
        else:
            t = sections["channel"]
            radius = _number("channel.radius", _take("channel", "R", t, "radius"), 0.0, 1e4, True)
            if radius < lc:
                _fail("channel.radius", radius, f"at least one cell, fluid.lc = {lc:g}, and at most 1e4")
            length = _number("channel.length", t.pop("length", 10.0 * radius), 0.0, 1e5, True)
            _multiple_of_lc("channel.length", length, lc)
            channel = ChannelSpec(radius=radius, length=length,
                                  bounce=_choice("channel.bounce", t.pop("bounce", "exact"), BOUNCES),
                                  ghosts=_boolean("channel.ghosts", t.pop("ghosts", True)))
            _no_leftovers("channel", t, SECTION_KEYS["channel"])

            t = sections["flow"]
            reynolds = _number("flow.reynolds", _take("flow", "Re", t, "reynolds"), 0.0, 1000.0)
            nu = t.pop("viscosity", "formula")
            if isinstance(nu, str):
                nu = _choice("flow.viscosity", nu, ("formula", "calibrate"))
            elif isinstance(nu, bool) or not isinstance(nu, numbers.Real):
                _fail("flow.viscosity", nu, "'formula', 'calibrate' or a number in (0, 100]")
            else:
                nu = _number("flow.viscosity", nu, 0.0, 100.0, lo_open=True)
            flow = FlowSpec(reynolds=reynolds, viscosity=nu)
            _no_leftovers("flow", t, SECTION_KEYS["flow"])

            if kind in COLLOID_KINDS:
                t = sections["colloid"]
                a = _number("colloid.a_over_R", _take("colloid", "a/R", t, "a_over_R"), 0.0, 1.0,
                            lo_open=True, hi_open=True)
                r_given = _take("colloid", "r/R", t, "r_over_R")
                if isinstance(r_given, numbers.Real) and not isinstance(r_given, bool) and math.isfinite(r_given) \
                        and 0.0 <= r_given <= 1.0 and r_given > 1.0 - a:
                    # the sphere would cross the wall: name both keys, the range depends on a/R
                    _fail("colloid.r_over_R", r_given, f"a number in [0, 1 - colloid.a_over_R] = [0, {1.0 - a:g}] "
                          f"with colloid.a_over_R = {a:g} (the sphere must stay inside the channel)")
                r = _number("colloid.r_over_R", r_given, 0.0, 1.0 - a)
                mode = t.pop("mode", kind)
                if mode != kind:
                    _fail("colloid.mode", mode, f"{kind!r} in a {kind!r} scene (the kind decides the mode)")
                colloid = ColloidSpec(
                    a_over_R=a, r_over_R=r, mode=mode,
                    neutral_buoyancy=_boolean("colloid.neutral_buoyancy", t.pop("neutral_buoyancy", False)),
                    axial_force=_number("colloid.axial_force", t.pop("axial_force", 0.0)))
                _no_leftovers("colloid", t, SECTION_KEYS["colloid"])

        t = sections.get("run", {})
        steps = _integer("run.steps", t.pop("steps", DEFAULT_STEPS[kind]), 1, MAX_STEPS)
        every = _integer("run.sample_every", t.pop("sample_every", DEFAULT_SAMPLE_EVERY[kind]), 1, MAX_STEPS)
        need = MIN_SAMPLES[kind]
        if steps // every < need:
            _fail("run.steps", steps, f"at least {need} samples of run.sample_every = {every} steps, i.e. "
                  f"run.steps >= {need * every}" + (f" or run.sample_every <= {steps // need}" if steps >= need
                                                   else "") +
                  f" (a {kind} run estimates its errors from the samples)")
        warmup = t.pop("warmup", "auto")
        if isinstance(warmup, str):
            warmup = _choice("run.warmup", warmup, ("auto",))
        else:
            warmup = _integer("run.warmup", warmup, 0, MAX_STEPS)
        run = RunSpec(
            seed=_integer("run.seed", t.pop("seed", 1), 0, 2**64 - 1),
            steps=steps, warmup=warmup, sample_every=every,
            checkpoint_every_steps=_integer("run.checkpoint_every_steps",
                                            t.pop("checkpoint_every_steps", 0), 0, MAX_STEPS),
            checkpoint_every_seconds=_number("run.checkpoint_every_seconds",
                                             t.pop("checkpoint_every_seconds", 600.0), 0.0, 1e7),
            allow_outside_bounds=_boolean("run.allow_outside_bounds", t.pop("allow_outside_bounds", False)))
        _no_leftovers("run", t, SECTION_KEYS["run"])

        t = sections.get("output", {})
        bins = t.pop("profile_bins", None)
        if bins is not None and kind != "poiseuille":
            raise ParameterError(f"invalid scene key output.profile_bins: only a 'poiseuille' scene has a "
                                 f"radial profile, this is a {kind!r} scene")
        if kind == "poiseuille":
            default_bins = max(int(round(channel.radius / lc)), 2)
            bins = _integer("output.profile_bins", default_bins if bins is None else bins, 2, 10**4)
        output = OutputSpec(
            path=_string("output.path", t.pop("path", "")),
            chunk_samples=_integer("output.chunk_samples", t.pop("chunk_samples", 64), 1, 10**6),
            flush_every_seconds=_number("output.flush_every_seconds", t.pop("flush_every_seconds", 60.0),
                                        0.0, 1e6),
            profile_bins=bins)
        _no_leftovers("output", t, SECTION_KEYS["output"])
        return cls(name=name, kind=kind, description=description, fluid=fluid, box=box,
                   channel=channel, flow=flow, colloid=colloid, run=run, output=output, source=source)

    @classmethod
    def from_toml(cls, text: str, source: Optional[str] = None) -> "Scene":
        """Parse and validate TOML text."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ParameterError(f"scene{' ' + source if source else ''} is not valid TOML: {e}") from None
        return cls.from_dict(data, source=source)

    @classmethod
    def from_file(cls, path) -> "Scene":
        """Read and validate a TOML scene file."""
        with open(path, "rb") as f:
            raw = f.read()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ParameterError(f"scene {path} is not UTF-8 text") from None
        return cls.from_toml(text, source=str(path))

    # -- reading back --------------------------------------------------------------------------

    def to_dict(self) -> Dict[str, Any]:
        """The scene as nested dicts with every value resolved (defaults filled in); feeding it to
        :meth:`from_dict` gives an equal scene."""
        d: Dict[str, Any] = {"name": self.name, "kind": self.kind}
        if self.description:
            d["description"] = self.description
        for section in SECTIONS[self.kind]:
            spec = getattr(self, section)
            table = {}
            for f in dataclasses.fields(spec):
                value = getattr(spec, f.name)
                if value is None or (section == "run" and f.name == "allow_outside_bounds" and not value):
                    # (left out at its default, so that the text, and the hash of every scene
                    # written before the key existed, stay as they were)
                    continue
                table[f.name] = list(value) if isinstance(value, tuple) else value
            d[section] = table
        return d

    def to_toml(self) -> str:
        """The scene as TOML text (all values resolved); :meth:`from_toml` reads it back equal."""
        return dict_to_toml(self.to_dict())

    def flat(self) -> Dict[str, Any]:
        """``{"fluid.lc": 1.0, ..., "run.seed": 1}``: every resolved key by its TOML path."""
        out = {}
        for key, value in self.to_dict().items():
            if isinstance(value, dict):
                for k, v in value.items():
                    out[f"{key}.{k}"] = v
            else:
                out[key] = value
        return out

    def with_overrides(self, overrides: Dict[str, Any], origins: Optional[Dict[str, str]] = None) -> "Scene":
        """A new validated scene with keys replaced by TOML path, e.g.
        ``{"run.seed": 3, "colloid.r_over_R": 0.2, "name": "lift-r0.2"}``.

        A changed ``channel.radius`` keeps the resolved length (set ``channel.length`` too), and a
        Poiseuille scene keeps its resolved ``output.profile_bins``.

        Args:
            origins: key → where the user gave the value (e.g. ``"--set colloid.a_over_R=2"``); an
                error about that key names it instead of the scene's file.
        """
        origins = origins or {}

        def unknown(path, text):
            where = f" (given as {origins[path]})" if path in origins else ""
            raise ParameterError(f"unknown scene key {path}{where}: {text}")

        d = self.to_dict()
        for path, value in overrides.items():
            parts = path.split(".")
            if len(parts) == 1:
                if path not in TOP_KEYS:
                    unknown(path, f"the top-level keys are {', '.join(TOP_KEYS)}")
                d[path] = value
            elif len(parts) == 2 and parts[0] in SECTION_KEYS:
                if parts[1] not in SECTION_KEYS[parts[0]]:
                    unknown(path, f"the keys of [{parts[0]}] are {', '.join(SECTION_KEYS[parts[0]])}")
                d.setdefault(parts[0], {})[parts[1]] = value
            else:
                unknown(path, "use section.key, e.g. run.seed")
        try:
            return Scene._build(d, self.source)
        except ParameterError as e:
            text = str(e)
            # the error names the key it is about first (`invalid scene key colloid.a_over_R = 2`)
            # the keys the message names, first named first
            def where(k):
                sec = k.split(".")[0]
                hits = [text.find(w) for w in (f"{k} ", f"{k}:", f"scene key {sec}:") if w in text]
                return min(hits) if hits else -1

            named = sorted((where(k), k) for k in overrides if where(k) >= 0)
            given = [origins[k] for _, k in named if k in origins]
            if given:
                raise ParameterError(f"{text} (given as {', '.join(given)})") from None
            if self.source and self.source not in text:
                raise ParameterError(f"{text} in {self.source}") from None
            raise

    # -- derived quantities --------------------------------------------------------------------

    def params(self):
        """The :class:`mpcflow.Params` of ``[fluid]`` (m = kBT = 1)."""
        from . import Params

        return Params(lc=self.fluid.lc, n=self.fluid.n, dt=self.fluid.dt)

    def design(self, viscosity: Optional[float] = None, viscosity_error: float = 0.0,
               viscosity_source: Optional[str] = None, calibration=None):
        """The :class:`mpcflow.params.ChannelDesign` of a channel scene (g, u_max, Ma, Sc, ν).

        Args:
            viscosity: ν to use; default: the scene's number, or the formula for ``"formula"``.
                A ``"calibrate"`` scene needs the measured value passed here (the runner does it).
        """

        if self.channel is None:
            raise ParameterError(f"scene {self.name!r} of kind {self.kind!r} has no channel")
        if viscosity is None:
            if isinstance(self.flow.viscosity, float):
                viscosity = self.flow.viscosity
            elif self.flow.viscosity == "calibrate":
                raise ParameterError(f"scene {self.name!r} has flow.viscosity = 'calibrate': pass the "
                                     "measured viscosity (mpcflow.params.calibrate_viscosity)")
        return evaluate_parameters(self.flow.reynolds, radius=self.channel.radius, lc=self.fluid.lc,
                                   dt=self.fluid.dt, n=self.fluid.n, rule=self.fluid.rule,
                                   viscosity=viscosity, viscosity_error=viscosity_error,
                                   length=self.channel.length, viscosity_source=viscosity_source,
                                   calibration=calibration)

    def warmup_steps(self, viscosity: Optional[float] = None) -> int:
        """Warm-up in steps: the number given, or for ``"auto"`` three relaxation times of the
        slowest viscous mode, ceil(3 R² / (j₀² ν) / Δt) (0 for a box)."""
        if isinstance(self.run.warmup, int):
            return self.run.warmup
        if self.kind == "box":
            return 0
        if viscosity is None:
            viscosity = self.design().viscosity
        return int(math.ceil(3.0 * self.channel.radius**2 / (J0_FIRST_ZERO**2 * viscosity) / self.fluid.dt))

    def particle_estimate(self) -> float:
        """Expected number of fluid particles, n V / lc³."""
        if self.kind == "box":
            volume = math.prod(self.box.size)
        else:
            volume = math.pi * self.channel.radius**2 * self.channel.length
        return self.fluid.n * volume / self.fluid.lc**3

    def output_path(self) -> str:
        """``output.path`` or ``<name>.h5``."""
        return self.output.path or f"{self.name}.h5"

    def summary(self) -> str:
        """One line: name, kind, size, flow, colloid, steps."""
        parts = [f"{self.name}: {self.kind}"]
        if self.kind == "box":
            parts.append("box " + "x".join(f"{x:g}" for x in self.box.size))
        else:
            parts.append(f"R={self.channel.radius:g} L={self.channel.length:g}")
            parts.append(f"Re={self.flow.reynolds:g}")
        if self.colloid is not None:
            parts.append(f"a/R={self.colloid.a_over_R:g} r/R={self.colloid.r_over_R:g}")
        parts.append(f"lc={self.fluid.lc:g} N~{self.particle_estimate():.3g} steps={self.run.steps}")
        return "  ".join(parts)


# ----------------------------------------------------------------------------------------------
# TOML output (the subset a scene needs: strings, booleans, integers, floats, lists of numbers)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        v = float(value)
        if not math.isfinite(v):
            raise ParameterError(f"cannot write the non-finite number {v!r} to TOML")
        text = repr(v)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ParameterError(f"cannot write {value!r} ({type(value).__name__}) to TOML")


def dict_to_toml(data: Dict[str, Any]) -> str:
    """Nested dicts (one level of tables) as TOML text."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# the shipped scenes

#: the paper's sweep (SPEC §1)
PAPER_REYNOLDS = (0.1, 1.0, 10.0, 20.0, 30.0, 40.0)
PAPER_A_OVER_R = (0.2, 0.3, 0.4, 0.5)

#: One table for the generated scenes: per family the channel, fluid, flow source and run lengths.
#: ``lc`` is a function of Re (Table 1: 1.25 up to Re = 30, 1.0 at Re = 40, where lc = 1.25 gives
#: Ma = 0.39); run lengths follow the paper (2–5·10⁵ steps per free run, sampling every 1000 steps).
PAPER_TABLE = {
    "paper": {
        "radius": 25.0, "length": 250.0, "lc": lambda re: 1.0 if re > 30 else 1.25,
        "viscosity": "calibrate",
        "poiseuille": {"steps": 100000, "sample_every": 10},
        "constrained": {"steps": 200000, "sample_every": 100},
        "free": {"steps": 300000, "sample_every": 1000},
        "checkpoint_every_seconds": 900.0,
        "what": "the paper's scene (SPEC §1)",
    },
    "reduced": {
        "radius": 10.0, "length": 30.0, "lc": lambda re: 1.0,
        "viscosity": "formula",
        "poiseuille": {"steps": 20000, "sample_every": 10},
        "constrained": {"steps": 20000, "sample_every": 100},
        "free": {"steps": 40000, "sample_every": 100},
        "checkpoint_every_seconds": 300.0,
        "what": "laptop-sized version of the paper's scene (R = 10, L = 3 R, lc = 1)",
    },
}


def _fmt(x: float) -> str:
    return f"{x:g}"


def _start_position(a_over_R: float) -> float:
    """Default r/R of a generated colloid scene: the middle of the accessible range [0, 1 − a/R]."""
    return round(0.5 * (1.0 - a_over_R), 3)


def _generated_scene_dict(family: str, kind: str, reynolds: float, a_over_R: Optional[float]):
    row = PAPER_TABLE[family]
    lc = row["lc"](reynolds)
    name = f"{family}-{kind}-re{_fmt(reynolds)}" + ("" if a_over_R is None else f"-a{_fmt(a_over_R)}")
    d = {
        "name": name, "kind": kind,
        "description": f"{row['what']}: {kind}, Re = {_fmt(reynolds)}"
                       + ("" if a_over_R is None else f", a/R = {_fmt(a_over_R)}"),
        "fluid": {"lc": lc, "n": 10.0, "dt": 0.1, "rule": "at+a"},
        "channel": {"radius": row["radius"], "length": row["length"], "bounce": "exact", "ghosts": True},
        "flow": {"reynolds": reynolds, "viscosity": row["viscosity"]},
        "run": {"seed": 1, "warmup": "auto", **row[kind],
                "checkpoint_every_seconds": row["checkpoint_every_seconds"]},
    }
    if a_over_R is not None:
        d["colloid"] = {"a_over_R": a_over_R, "r_over_R": _start_position(a_over_R)}
    return d


def _generated() -> Dict[str, dict]:
    out = {}
    for family in PAPER_TABLE:
        for re_ in PAPER_REYNOLDS:
            d = _generated_scene_dict(family, "poiseuille", re_, None)
            out[d["name"]] = d
            for kind in COLLOID_KINDS:
                for a in PAPER_A_OVER_R:
                    d = _generated_scene_dict(family, kind, re_, a)
                    out[d["name"]] = d
    return out


def _file_scenes() -> Dict[str, str]:
    """Shipped TOML files: name (file stem) → path."""
    if not os.path.isdir(SCENE_DIR):
        return {}
    return {f[:-5]: os.path.join(SCENE_DIR, f) for f in sorted(os.listdir(SCENE_DIR)) if f.endswith(".toml")}


def scene_names():
    """Names of all shipped scenes: the TOML files first, then the generated paper grid."""
    return list(_file_scenes()) + list(_generated())


def shipped_scene(name: str) -> Scene:
    """A shipped scene by name."""
    files = _file_scenes()
    if name in files:
        return Scene.from_file(files[name])
    generated = _generated()
    if name in generated:
        return Scene.from_dict(generated[name], source=f"<shipped scene {name}>")
    close = [n for n in scene_names() if n.startswith(name.split("-")[0])][:5]
    hint = f" (e.g. {', '.join(close)})" if close else ""
    raise ParameterError(f"no shipped scene named {name!r}{hint}: `mpcflow scenes` lists them; or give "
                         "the path of a TOML file")


def load_scene(scene: Union[str, os.PathLike, Scene, dict]) -> Scene:
    """A :class:`Scene` from a Scene, a dict, a TOML file path or a shipped scene name."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, dict):
        return Scene.from_dict(scene)
    text = os.fspath(scene)
    if os.path.isfile(text):
        return Scene.from_file(text)
    if text.endswith(".toml") or os.sep in text:
        raise ParameterError(f"scene file {text} does not exist")
    return shipped_scene(text)


def export_scenes(directory, names=None):
    """Write shipped scenes (all, or those named) as TOML files into `directory`; returns the paths."""
    os.makedirs(directory, exist_ok=True)
    paths = []
    for name in names or scene_names():
        path = os.path.join(directory, f"{name}.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(shipped_scene(name).to_toml())
        paths.append(path)
    return paths
