"""Campaigns: the sweeps a set of figures needs, as data, run by one command until each point is good enough.

    mpcflow reproduce CAMPAIGN [--out DIR] [--results DIR] [--max-hours H] [--workers W]
                      [--threads T] [--dask ADDRESS] [--only SWEEP[:POINT] ...] [--plan]

``CAMPAIGN`` is a TOML file or the name of a shipped campaign (``mpcflow/campaigns/*.toml``;
``mpcflow reproduce --list`` lists them). A campaign names sweeps (:mod:`mpcflow.sweep`): a base scene,
fixed overrides, a grid, the most runs per point, the least runs per point, and a target error per
point. Runs go to ``--out`` (scratch: HDF5 run files and checkpoints, default
``campaign-<name>/``); what each finished run measured goes to ``--results`` (default
``results/<name>/``), the folder that is committed to the repository and that the reproduction
report (:mod:`mpcflow.reproduction`) is built from, without simulating.

Campaign file format::

    name = "reduced"                      # [A-Za-z0-9._-]+
    description = "..."

    [defaults]                            # optional; each sweep may override these
    runs = 4                              # the most runs per point, >= 1
    min_runs = 2                          # runs before the target is looked at, in [1, runs]

    [[sweep]]
    name = "lift-re20-a0.3"               # names the folders; unique in the campaign
    scene = "reduced12-constrained"       # a shipped scene or a TOML path (relative to the file)
    figures = ["fig09", "fig10"]          # what the sweep is for (free text list)
    runs = 6
    priority = 0                          # lower first; sweeps of one priority share out their
                                          # points in turn (first points, second points, ...)
    [sweep.set]                           # fixed overrides of the base scene (TOML paths)
    "flow.reynolds" = 20.0
    [sweep.grid]                          # the points: Cartesian product, last key fastest
    "colloid.r_over_R" = [0.0, 0.2, 0.4]
    [sweep.target]                        # optional: stop adding runs to a point when reached
    quantity = "lift_force_scaled"        # a result of the runs (runs.csv column)
    error = 0.1                           # absolute target of the error of the mean
    relative = 0.1                        # and/or relative to |mean|: reached if error <= either

Order: points are taken by priority (sweeps of one priority in turn, point by point); every point
gets its first run before any point gets its second, and its first ``min_runs`` runs before any
point gets an extra run towards its target (coverage before precision).

Stopping rule (the report's ``--target-error`` applied while running): a point is finished when it
has ``runs`` complete runs, or at least ``min_runs`` and the error of the mean of the target
quantity is at most the target. The error of the mean used here pools the runs' own blocking errors
(:func:`run_error`: for a held sphere's lift and axial velocity, from the run's series),
ε = (Σ εᵢ²)^½ / N (it uses every sample, where the spread over two runs has one degree of freedom);
with three runs or more the larger of ε and the spread's σ/√N is used, so that runs that disagree
beyond their own errors keep the point open.

What is done is read from ``--results`` (``runs.csv``), not from the scratch folder: a run whose row
is there (same sweep, point, run index and scene hash) is skipped, so a fresh clone with committed
results continues where the campaign stopped. An interrupted run resumes from its checkpoint in
``--out`` if that is still there, and starts afresh otherwise. ``--max-hours`` stops cleanly: a fresh run
starts only if it is predicted to finish in the time left (at this campaign's measured rate, with
10 % margin), the running runs checkpoint and stop at the limit, and the exit code is 3 (as ``--max-seconds``
of ``mpcflow run``). SIGINT (Ctrl-C) and SIGTERM end the running runs (they lose at most their
``run.checkpoint_every_seconds``) and exit with 130 / 143; the next call resumes them.

Results folder (``--results``), one set per campaign::

    campaign.toml                 the campaign file as run (its scene references as given)
    runs.csv                      one row per complete run (columns below)
    series/<sweep>/<label>__run000.csv   the run's main series (constrained: lift_force and
                                  axial_velocity per block; free: r, phi, v_z; poiseuille: the profile)

``runs.csv`` columns: ``sweep``, ``label``, ``run``, ``kind``, ``scene_sha`` (first 16 hex digits of
SHA-256 of the run's scene TOML), ``seed``, ``mpcflow_version``, the point's keys (``point.<path>``),
``recorded`` (1, 2, …: the order in which the runs were recorded), ``finished_utc``,
``steps`` (engine steps, warm-up included), ``warmup``, ``samples``, ``sample_every``,
``cpu_seconds``, ``wall_seconds``, ``calibration_seconds`` (wall) and ``calibration_cpu_seconds``
of the viscosity calibration (paid by the first run of a process that needs that fluid, 0 for the
others; :func:`row_cpu_hours`), ``particles``, the flow (``nu``, ``nu_error``, ``nu_formula``,
``nu_source``, ``body_force``, ``u_max_design``, ``reynolds``, ``mach``, ``schmidt``, ``density``), the scene (``scene.<path>`` for the keys of :data:`SCENE_COLUMNS`) and every numeric result of the run (``mpcflow.sweep.run_values``: e.g.
``lift_force_scaled`` with ``lift_force_scaled_error`` from the run's blocking analysis).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import dataclasses
import hashlib
import io
import math
import multiprocessing
import os
import re
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import MpcflowError, ParameterError, StateError
from .scene import Scene, dict_to_toml, load_scene, tomllib
from .stats import blocking_analysis
from .sweep import Sweep, _check_manifest, _dask_client, run_values

CAMPAIGN_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "campaigns")
RUNS_CSV = "runs.csv"
SERIES_DIR = "series"
CAMPAIGN_COPY = "campaign.toml"
EXIT_STOPPED = 3
_NAME = re.compile(r"^[A-Za-z0-9._-]+$")
SWEEP_KEYS = ("name", "scene", "figures", "runs", "min_runs", "priority", "set", "grid", "target")
TARGET_KEYS = ("quantity", "error", "relative")
#: scene keys copied into every runs.csv row as ``scene.<key>``
SCENE_COLUMNS = ("fluid.lc", "fluid.n", "fluid.dt", "fluid.rule", "channel.radius", "channel.length",
                 "channel.bounce", "flow.reynolds", "flow.viscosity", "colloid.a_over_R",
                 "colloid.r_over_R", "colloid.neutral_buoyancy", "colloid.axial_force", "run.steps",
                 "run.warmup", "run.sample_every")


# ----------------------------------------------------------------------------------------------
# the campaign as data


@dataclasses.dataclass(frozen=True)
class Target:
    """Stop adding runs to a point once the error of the mean of `quantity` is at most
    max(error, relative * |mean|) (either may be 0 = unused)."""

    quantity: str
    error: float = 0.0
    relative: float = 0.0

    def reached(self, mean: float, error: float) -> bool:
        if not (math.isfinite(mean) and math.isfinite(error)):
            return False
        return error <= max(self.error, self.relative * abs(mean))

    def describe(self) -> str:
        parts = []
        if self.error > 0:
            parts.append(f"{self.error:g}")
        if self.relative > 0:
            parts.append(f"{100 * self.relative:g} % of |mean|")
        return f"error of {self.quantity} <= " + " or ".join(parts)


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """One sweep of a campaign: the base scene (fixed overrides applied), the grid, run counts."""

    name: str
    scene: Scene
    grid: Dict[str, List[Any]]
    runs: int
    min_runs: int
    target: Optional[Target]
    figures: Tuple[str, ...]
    scene_ref: str
    fixed: Dict[str, Any]
    priority: int = 0

    def sweep(self, out: str):
        """The :class:`mpcflow.sweep.Sweep` of this spec, run into ``out/<name>``."""

        return Sweep(self.scene, self.grid, runs=self.runs, out=os.path.join(out, self.name))


@dataclasses.dataclass(frozen=True)
class Campaign:
    name: str
    description: str
    sweeps: Tuple[SweepSpec, ...]
    source: Optional[str] = None

    def sweep(self, name: str) -> SweepSpec:
        for s in self.sweeps:
            if s.name == name:
                return s
        raise ParameterError(f"campaign {self.name!r} has no sweep {name!r}: its sweeps are "
                             f"{', '.join(s.name for s in self.sweeps)}")

    def to_toml(self) -> str:
        """The campaign as TOML with every scene reference kept (read back by :func:`load_campaign`)."""
        out = [f'name = "{self.name}"']
        if self.description:
            out.append(dict_to_toml({"description": self.description}).strip())
        for s in self.sweeps:
            out.append("")
            out.append("[[sweep]]")
            body = {"name": s.name, "scene": s.scene_ref, "figures": list(s.figures), "runs": s.runs,
                    "min_runs": s.min_runs, "priority": s.priority}
            out.append(dict_to_toml(body).strip())
            for title, table in (("set", s.fixed), ("grid", s.grid)):
                if table:
                    out.append(f"[sweep.{title}]")
                    out.extend(f'"{k}" = ' + dict_to_toml({"v": v}).strip()[4:] for k, v in table.items())
            if s.target is not None:
                out.append("[sweep.target]")
                out.append(dict_to_toml(dataclasses.asdict(s.target)).strip())
        return "\n".join(out) + "\n"


def _fail(where, value, valid):
    raise ParameterError(f"invalid campaign key {where} = {value!r}: {valid}")


def _count(where, value, lo):
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        _fail(where, value, f"an integer >= {lo}")
    return value


def _nonneg(where, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        _fail(where, value, "a finite number >= 0")
    return float(value)


def _campaign_from_dict(data: Dict[str, Any], source: Optional[str]) -> Campaign:
    data = dict(data)
    base_dir = os.path.dirname(os.path.abspath(source)) if source and os.path.isfile(source) else None
    name = data.pop("name", None)
    if not isinstance(name, str) or not _NAME.match(name):
        _fail("name", name, "a string of letters, digits, '.', '_', '-'")
    description = data.pop("description", "")
    if not isinstance(description, str):
        _fail("description", description, "a string")
    defaults = dict(data.pop("defaults", {}))
    d_runs = _count("defaults.runs", defaults.pop("runs", 1), 1)
    d_min = _count("defaults.min_runs", defaults.pop("min_runs", 1), 1)
    for key in defaults:
        raise ParameterError(f"unknown campaign key defaults.{key}: the keys of [defaults] are runs, min_runs")
    sweeps_raw = data.pop("sweep", [])
    for key in data:
        raise ParameterError(f"unknown campaign key {key}: the top-level keys are name, description, "
                             "defaults, sweep")
    if not isinstance(sweeps_raw, list) or not sweeps_raw:
        raise ParameterError(f"campaign {name!r} has no [[sweep]] tables")
    sweeps, names = [], set()
    for i, raw in enumerate(sweeps_raw):
        raw = dict(raw)
        sname = raw.pop("name", None)
        where = f"sweep[{i}]"
        if not isinstance(sname, str) or not _NAME.match(sname):
            _fail(f"{where}.name", sname, "a string of letters, digits, '.', '_', '-'")
        if sname in names:
            _fail(f"{where}.name", sname, "a name not used by another sweep of the campaign")
        names.add(sname)
        where = f"sweep {sname!r}"
        ref = raw.pop("scene", None)
        if not isinstance(ref, str):
            _fail(f"{where} scene", ref, "a shipped scene name or a TOML path")
        path = ref
        if base_dir and (ref.endswith(".toml") or os.sep in ref) and not os.path.isabs(ref):
            path = os.path.join(base_dir, ref)
        fixed = raw.pop("set", {})
        grid = raw.pop("grid", {})
        if not isinstance(fixed, dict):
            _fail(f"{where} set", fixed, "a table of TOML paths and values")
        if not isinstance(grid, dict) or any(not isinstance(v, list) or not v for v in grid.values()):
            _fail(f"{where} grid", grid, "a table of TOML paths and non-empty lists of values")
        try:
            scene = load_scene(path).with_overrides(fixed) if fixed else load_scene(path)
        except ParameterError as e:
            raise ParameterError(f"{where}: {e}") from None
        runs = _count(f"{where} runs", raw.pop("runs", d_runs), 1)
        min_runs = _count(f"{where} min_runs", raw.pop("min_runs", min(d_min, runs)), 1)
        if min_runs > runs:
            _fail(f"{where} min_runs", min_runs, f"an integer in [1, runs = {runs}]")
        priority = raw.pop("priority", 0)
        if isinstance(priority, bool) or not isinstance(priority, int):
            _fail(f"{where} priority", priority, "an integer (lower runs first)")
        figures = raw.pop("figures", [])
        if not isinstance(figures, list) or not all(isinstance(f, str) for f in figures):
            _fail(f"{where} figures", figures, "a list of strings")
        target = None
        t = raw.pop("target", None)
        if t is not None:
            t = dict(t)
            q = t.pop("quantity", None)
            if not isinstance(q, str) or not q:
                _fail(f"{where} target.quantity", q, "the name of a result (a runs.csv column)")
            target = Target(q, _nonneg(f"{where} target.error", t.pop("error", 0.0)),
                            _nonneg(f"{where} target.relative", t.pop("relative", 0.0)))
            if target.error == 0 and target.relative == 0:
                _fail(f"{where} target", "error = relative = 0", "error > 0 or relative > 0")
            for key in t:
                raise ParameterError(f"unknown campaign key {where} target.{key}: the keys of a target are "
                                     f"{', '.join(TARGET_KEYS)}")
        for key in raw:
            raise ParameterError(f"unknown campaign key {where} {key}: the keys of a sweep are "
                                 f"{', '.join(SWEEP_KEYS)}")
        spec = SweepSpec(name=sname, scene=scene, grid={k: list(v) for k, v in grid.items()}, runs=runs,
                         min_runs=min_runs, target=target, figures=tuple(figures), scene_ref=ref,
                         fixed=dict(fixed), priority=priority)
        try:
            spec.sweep("campaign")            # validates every point's scene
        except ParameterError as e:
            raise ParameterError(f"{where}: {e}") from None
        sweeps.append(spec)
    return Campaign(name=name, description=description, sweeps=tuple(sweeps), source=source)


def campaign_names() -> List[str]:
    """The shipped campaigns (file stems of ``mpcflow/campaigns/*.toml``)."""
    if not os.path.isdir(CAMPAIGN_DIR):
        return []
    return sorted(f[:-5] for f in os.listdir(CAMPAIGN_DIR) if f.endswith(".toml"))


def load_campaign(ref) -> Campaign:
    """A :class:`Campaign` from a TOML path or a shipped campaign's name."""
    if isinstance(ref, Campaign):
        return ref
    text = os.fspath(ref)
    if not os.path.isfile(text):
        if text.endswith(".toml") or os.sep in text:
            raise ParameterError(f"campaign file {text} does not exist")
        if text not in campaign_names():
            raise ParameterError(f"no shipped campaign named {text!r}: the shipped ones are "
                                 f"{', '.join(campaign_names()) or 'none'}; or give a TOML path")
        text = os.path.join(CAMPAIGN_DIR, text + ".toml")
    with open(text, "rb") as f:
        raw = f.read()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ParameterError(f"campaign {text} is not valid TOML: {e}") from None
    return _campaign_from_dict(data, source=text)


# ----------------------------------------------------------------------------------------------
# the results folder


def scene_sha(scene: Scene) -> str:
    return hashlib.sha256(scene.to_toml().encode("utf-8")).hexdigest()[:16]


def read_runs(results: str) -> List[Dict[str, Any]]:
    """The rows of ``runs.csv`` (values parsed as numbers where they are numbers)."""
    path = os.path.join(results, RUNS_CSV)
    if not os.path.isfile(path):
        return []
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return [{k: _parse(v) for k, v in row.items()} for row in rows]


def _parse(text):
    if text is None:
        return None
    if text in ("True", "False", "true", "false"):
        return text.lower() == "true"
    try:
        if re.fullmatch(r"[-+]?\d+", text):
            return int(text)
        return float(text)
    except ValueError:
        return text


def _fmt_cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return "" if v is None else str(v)


def write_runs(results: str, rows: List[Dict[str, Any]]) -> None:
    """Rewrite ``runs.csv`` atomically (columns: the leading ones in order, then sorted)."""
    lead = ["sweep", "label", "run", "kind", "scene_sha", "seed", "mpcflow_version"]
    cols = lead + sorted({k for r in rows for k in r} - set(lead))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in sorted(rows, key=lambda r: (r["sweep"], r["label"], r["run"])):
        w.writerow([_fmt_cell(r.get(c)) for c in cols])
    os.makedirs(results, exist_ok=True)
    path = os.path.join(results, RUNS_CSV)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(buf.getvalue())
    os.replace(tmp, path)


def series_path(results: str, sweep: str, label: str, run: int) -> str:
    return os.path.join(results, SERIES_DIR, sweep, f"{label}__run{run:03d}.csv")


def _series_of(data) -> Tuple[List[str], np.ndarray]:
    s, kind = data.samples, data.scene.kind
    if kind == "constrained":
        return ["step", "lift_force", "axial_velocity"], np.column_stack(
            [s["step"], s["lift_force"], s["axial_velocity"]])
    if kind == "free":
        v = np.asarray(s["velocity"])
        return ["step", "r", "phi", "v_z"], np.column_stack([s["step"], s["r"], s["phi"], v[:, 2]])
    if kind == "poiseuille":
        res = data.results
        edges = np.asarray(res["edges"])
        return (["r_inner", "r_outer", "velocity", "velocity_error", "temperature", "temperature_error",
                 "density", "density_error"],
                np.column_stack([edges[:-1], edges[1:], res["velocity"], res["velocity_error"],
                                 res["temperature"], res["temperature_error"], res["density"],
                                 res["density_error"]]))
    return ["step"], np.asarray(s["step"])[:, None]


def write_series(path: str, cols: List[str], table: np.ndarray) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(",".join(cols) + "\n")
        for row in table:
            f.write(",".join(str(int(x)) if c == "step" else f"{x:.9g}" for c, x in zip(cols, row)) + "\n")
    os.replace(tmp, path)


def read_series(path: str) -> Dict[str, np.ndarray]:
    """A series CSV as ``{column: array}``."""
    with open(path, encoding="utf-8") as f:
        cols = f.readline().strip().split(",")
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    return {c: data[:, i] for i, c in enumerate(cols)}


#: results whose error the analysis takes from the run's committed series, not from the run file:
#: a held sphere's samples are block means over sample_every = 1000 steps, uncorrelated (lag-1
#: autocorrelation -0.02 and -0.05 in the first runs); the Lee criterion of the run file then picks
#: 12 blocks of 8 out of 100 and its error is itself 20 % uncertain, where Jonsson's criterion keeps
#: all 100 blocks when they are uncorrelated (7 %), and blocks them when they are not
SERIES_ERRORS = {"lift_force_scaled": "lift_force", "lift_force": "lift_force",
                 "axial_velocity": "axial_velocity", "axial_velocity_ratio": "axial_velocity"}


def run_error(results: str, row: Dict[str, Any], quantity: str) -> float:
    """The error of one run's `quantity` used by the stopping rule and the report: for the held
    sphere's lift and axial velocity the Jonsson blocking error of the run's series
    (:data:`SERIES_ERRORS`), else the run's own ``<quantity>_error``."""
    col = SERIES_ERRORS.get(quantity)
    if col is None or row.get("kind") != "constrained":
        return float(row.get(quantity + "_error", math.nan))
    path = series_path(results, row["sweep"], row["label"], int(row["run"]))
    if not os.path.isfile(path):
        return float(row.get(quantity + "_error", math.nan))
    err = _series_error(path, col)
    if quantity == "lift_force_scaled":
        err /= float(row["density"]) * float(row["nu"]) ** 2
    elif quantity == "axial_velocity_ratio":
        err /= abs(float(row["local_flow_velocity"]))
    return err


_SERIES_ERROR_CACHE: Dict[Tuple[str, str, float], float] = {}


def _series_error(path: str, col: str) -> float:

    key = (path, col, os.path.getmtime(path))
    if key not in _SERIES_ERROR_CACHE:
        _SERIES_ERROR_CACHE[key] = float(blocking_analysis(read_series(path)[col], criterion="jonsson",
                                                           warn=False).error)
    return _SERIES_ERROR_CACHE[key]


def run_record(spec: SweepSpec, task, data) -> Dict[str, Any]:
    """The ``runs.csv`` row of one complete run."""

    a = data.attrs
    d = data.design
    kind = data.scene.kind
    row = {"sweep": spec.name, "label": task.label, "run": task.run, "kind": kind,
           "scene_sha": scene_sha(task.scene), "seed": task.seed,
           "mpcflow_version": a.get("mpcflow_version", ""),
           "steps": int(a["steps_done"]), "warmup": int(a["warmup_steps"]), "samples": int(a["samples"]),
           "sample_every": int(a["sample_every"]), "cpu_seconds": float(a["cpu_seconds"]),
           "wall_seconds": float(a["wall_seconds"]),
           "calibration_seconds": float(a.get("calibration_wall_seconds", 0.0)),
           "calibration_cpu_seconds": float(a.get("calibration_cpu_seconds", 0.0)),
           "particles": int(a["particle_count"])}
    for k, v in task.point.items():
        row[f"point.{k}"] = v
    # the physical scene, so that the report can group runs into curves without the campaign file
    flat = task.scene.flat()
    for k in SCENE_COLUMNS:
        if k in flat:
            row[f"scene.{k}"] = flat[k]
    for key, name in (("viscosity", "nu"), ("viscosity_error", "nu_error"), ("viscosity_source", "nu_source"),
                      ("viscosity_formula", "nu_formula"), ("body_force", "body_force"),
                      ("max_velocity", "u_max_design"), ("reynolds", "reynolds"), ("mach", "mach"),
                      ("schmidt", "schmidt"), ("density", "density")):
        if key in d:
            v = d[key]
            row[name] = v if isinstance(v, str) else float(v)
    for k, v in run_values(data).items():
        row[k] = v
    return row


# ----------------------------------------------------------------------------------------------
# planning: what is done, what runs next


@dataclasses.dataclass
class PointState:
    spec: SweepSpec
    label: str
    tasks: list                     # the sweep's tasks of this point, by run index
    done: Dict[int, Dict[str, Any]]  # run index -> runs.csv row
    results: str = ""               # the results folder (for the runs' series)
    failed: bool = False            # a run failed in this call: no more runs of this point

    def error_of_mean(self) -> Tuple[float, float]:
        """(mean, error) of the target quantity (module docstring), NaN without a target or runs."""
        t = self.spec.target
        if t is None or not self.done:
            return math.nan, math.nan
        vals = np.array([float(r.get(t.quantity, math.nan)) for r in self.done.values()])
        errs = np.array([run_error(self.results, r, t.quantity) for r in self.done.values()])
        n = vals.size
        mean = float(vals.mean())
        pooled = float(math.sqrt(np.sum(errs**2)) / n) if np.all(np.isfinite(errs)) else math.nan
        if n >= 3:
            spread = float(vals.std(ddof=1) / math.sqrt(n))
            pooled = max(pooled, spread) if math.isfinite(pooled) else spread
        return mean, pooled

    @property
    def finished(self) -> bool:
        n = len(self.done)
        if n >= self.spec.runs:
            return True
        if n < self.spec.min_runs or self.spec.target is None:
            return False
        mean, err = self.error_of_mean()
        return self.spec.target.reached(mean, err)

    def next_runs(self, running: set) -> list:
        """Tasks that may start now: runs below min_runs all at once, then one at a time."""
        if self.finished or self.failed:
            return []
        limit = max(self.spec.min_runs, len(self.done) + 1)
        busy = sum(1 for t in self.tasks if t.path in running)
        out = []
        for t in self.tasks:
            if t.run in self.done or t.path in running:
                continue
            if len(self.done) + busy + len(out) >= limit:
                break
            out.append(t)
        return out


def selection(campaign: Campaign, out: str, only: Optional[Sequence[str]]) -> Optional[Dict[str, Optional[set]]]:
    """``--only`` entries as {sweep: None (all its points) or the set of point labels}; an entry is
    ``SWEEP`` or ``SWEEP:LABEL`` with the label as ``--plan`` prints it (``r_over_R=0.3``)."""
    if not only:
        return None
    out_sel: Dict[str, Optional[set]] = {}
    for entry in only:
        name, _, label = str(entry).partition(":")
        spec = campaign.sweep(name)          # names the sweep and the valid ones if unknown
        if not label:
            out_sel[name] = None
            continue
        labels = [t.label for t in spec.sweep(out).tasks]
        if label not in labels:
            raise ParameterError(f"invalid parameter only = {entry!r}: sweep {name!r} has no point {label!r}; "
                                 f"its points are {', '.join(dict.fromkeys(labels))}")
        if name not in out_sel or out_sel[name] is not None:
            out_sel.setdefault(name, set()).add(label)
    return out_sel


def plan(campaign: Campaign, out: str, results: str, only: Optional[Sequence[str]] = None):
    """The points of the campaign with their committed runs: a list of :class:`PointState`."""
    rows = read_runs(results)
    by_key = {(r["sweep"], r["label"], int(r["run"])): r for r in rows}
    sel = selection(campaign, out, only)
    states = []
    for spec in campaign.sweeps:
        if sel is not None and spec.name not in sel:
            continue
        sw = spec.sweep(out)
        points: Dict[str, list] = {}
        for t in sw.tasks:
            points.setdefault(t.label, []).append(t)
        for label, tasks in points.items():
            if sel is not None and sel[spec.name] is not None and label not in sel[spec.name]:
                continue
            done = {}
            for t in tasks:
                row = by_key.get((spec.name, label, t.run))
                if row is not None and row.get("scene_sha") == scene_sha(t.scene):
                    done[t.run] = row
            states.append(PointState(spec, label, sorted(tasks, key=lambda t: t.run), done, results))
    # the order in which points get runs: by priority, then point by point across the sweeps of one
    # priority (their first points, then their second points, ...), then in the file's order
    order = {spec.name: i for i, spec in enumerate(campaign.sweeps)}
    index: Dict[str, int] = {}
    keyed = []
    for st in states:
        i = index.get(st.spec.name, 0)
        index[st.spec.name] = i + 1
        keyed.append(((st.spec.priority, i, order[st.spec.name]), st))
    return [st for _, st in sorted(keyed, key=lambda x: x[0])]


# ----------------------------------------------------------------------------------------------
# running


def _run_one(scene_toml: str, path: str, threads: Optional[int], max_seconds: Optional[float]) -> Dict[str, Any]:
    """Run or resume one task (picklable: the pool's and Dask's task function)."""
    import warnings

    from .run import run_scene

    scene = Scene.from_toml(scene_toml, source=path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = run_scene(scene, out=path, resume=True, threads=threads, progress=False,
                      max_seconds=max_seconds, keep_checkpoint=False)
    return {"path": path, "status": s.status, "samples": s.samples, "planned": s.planned_samples,
            "cpu_seconds": s.cpu_seconds, "wall_seconds": s.wall_seconds}


def _lock(out: str):
    """An exclusive lock on the scratch folder: two campaigns writing the same run files would
    corrupt them. Released when the returned file is closed (or the process ends)."""
    import fcntl

    f = open(os.path.join(out, ".lock"), "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise StateError(f"another campaign is running into {out} (it holds {os.path.join(out, '.lock')}); "
                         "wait for it, stop it, or use another --out") from None
    return f


class _Interrupted(BaseException):
    # not an Exception: the per-run `except Exception` (a failed run is reported, the others go
    # on) must not take a signal for one failed run
    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


def _raise_interrupted(signum, frame):
    raise _Interrupted(signum)


def _catch_signals():
    """SIGINT and SIGTERM stop the campaign cleanly (main thread only); returns the old handlers."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}


def _restore_signals(handlers):
    import signal

    for s, h in handlers.items():
        signal.signal(s, h)


def _worker_init():
    """Pool workers leave Ctrl-C to the campaign process, which ends them."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_inline(*args) -> cf.Future:
    """Run a task in this process (workers = 1) and hand back a finished future."""
    fut: cf.Future = cf.Future()
    try:
        fut.set_result(_run_one(*args))
    except Exception as e:  # noqa: BLE001 - reported per task like the pool's
        fut.set_exception(e)
    return fut


@dataclasses.dataclass
class CampaignReport:
    """What :func:`run_campaign` did."""

    finished_points: int
    total_points: int
    ran: List[str]
    failed: Dict[str, str]
    stopped: bool
    wall_seconds: float
    signal: Optional[int] = None    #: the signal that stopped the call (SIGINT, SIGTERM) or None


def _hours(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    h, rem = divmod(int(round(seconds)), 3600)
    return f"{h}:{rem // 60:02d}"


def run_campaign(campaign, out: Optional[str] = None, results: Optional[str] = None, *,
                 max_hours: Optional[float] = None, max_seconds: Optional[float] = None,
                 workers: Optional[int] = None,
                 threads: Optional[int] = None, dask=None, only: Optional[Sequence[str]] = None,
                 log=sys.stderr) -> CampaignReport:
    """Run what the campaign still needs (module docstring) and record each finished run in `results`.

    Args:
        campaign: a :class:`Campaign`, a TOML path or a shipped campaign's name.
        out: scratch folder of the run files (default ``campaign-<name>``).
        results: the results folder (default ``results/<name>``).
        max_hours: stop cleanly after this wall time (running runs checkpoint; resume later).
        max_seconds: the same limit in seconds (the smaller of the two applies).
        workers: runs at a time on this machine (default: the CPU count); ignored with `dask`.
        threads: engine threads per run (default: CPUs // workers).
        dask: a ``dask.distributed`` Client or scheduler address: the runs go to that cluster
            (the workers must see `out`; records are written here as runs finish).
        only: sweeps to run, ``SWEEP`` or one point of one, ``SWEEP:LABEL`` (default: all, in the
            file's order).
        log: a text stream for the progress lines (None: quiet).
    """
    campaign = load_campaign(campaign)
    out = os.fspath(out) if out is not None else f"campaign-{campaign.name}"
    results = os.fspath(results) if results is not None else os.path.join("results", campaign.name)
    sel = selection(campaign, out, only)
    if max_hours is not None and (isinstance(max_hours, bool) or not isinstance(max_hours, (int, float))
                                  or not max_hours > 0):
        raise ParameterError(f"invalid parameter max_hours = {max_hours!r}: a number of hours > 0 (--max-hours)")
    if max_seconds is not None and (isinstance(max_seconds, bool) or not isinstance(max_seconds, (int, float))
                                    or not max_seconds > 0):
        raise ParameterError(f"invalid parameter max_seconds = {max_seconds!r}: a number of seconds > 0")
    limits = [x for x in (None if max_hours is None else 3600.0 * max_hours, max_seconds) if x is not None]
    ncpu = os.cpu_count() or 1
    for name, v in (("workers", workers), ("threads", threads)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ParameterError(f"invalid parameter {name} = {v!r}: an integer >= 1 (--{name})")
    workers = workers or ncpu
    threads = threads or max(1, ncpu // workers)
    os.makedirs(results, exist_ok=True)
    os.makedirs(out, exist_ok=True)
    lock = _lock(out)
    with open(os.path.join(results, CAMPAIGN_COPY), "w", encoding="utf-8") as f:
        f.write(campaign.to_toml())
    t0 = time.perf_counter()
    deadline = t0 + min(limits) if limits else None
    rows = read_runs(results)
    states = plan(campaign, out, results, only)
    specs = {s.name: s for s in campaign.sweeps}
    for spec in campaign.sweeps:
        if sel is not None and spec.name not in sel:
            continue
        _check_manifest(spec.sweep(out))
    task_state = {t.path: (st, t) for st in states for t in st.tasks}

    def say(text):
        if log is not None:
            log.write(f"mpcflow reproduce {campaign.name}: {text}\n")
            log.flush()

    cpu_spent = sum(float(r.get("cpu_seconds", 0.0)) for r in rows if r["sweep"] in specs)
    run_cpu = {}  # sweep -> list of cpu seconds of its runs (for the prediction)
    for r in rows:
        run_cpu.setdefault(r["sweep"], []).append(float(r.get("cpu_seconds", 0.0)))

    def progress(running):
        fin = sum(st.finished for st in states)
        left_runs, left_cpu = 0, 0.0
        for st in states:
            if st.finished:
                continue
            # at most the runs up to `runs`; the target may stop a point sooner
            n_left = st.spec.runs - len(st.done)
            per = (np.mean(run_cpu[st.spec.name]) if run_cpu.get(st.spec.name)
                   else predicted_cpu_seconds(st.tasks[0].scene, rates))
            left_runs += n_left
            left_cpu += n_left * per if math.isfinite(per) else 0.0
        unknown = any(not run_cpu.get(st.spec.name) and not rates for st in states if not st.finished)
        eta = left_cpu / (workers * threads) if left_cpu or not left_runs else math.nan
        say(f"{fin}/{len(states)} points finished, {len(running)} runs running, at most {left_runs} runs "
            f"left; {cpu_spent / 3600:.2f} CPU-h recorded; at most {_hours(eta)} h left on "
            f"{workers * threads} cores" + (" (sweeps without a finished run not counted)" if unknown else ""))

    rates = reference_rates(results)

    def fits_in(task, seconds_left):
        """With a time limit, a fresh run starts only if it is predicted to finish within it (at the
        rates of :func:`reference_rates`, 10 % margin): a run cut short by the limit is lost
        whenever its scratch folder does not survive until the next call. A run with a checkpoint
        always continues."""
        if os.path.isdir(task.path + ".checkpoint"):
            return True
        wall = predicted_cpu_seconds(task.scene, rates) / max(threads, 1)
        if not math.isfinite(wall) or 1.1 * wall <= seconds_left:
            return True
        skipped_for_time.add(task.path)
        return False

    def ready(running):
        # coverage before precision: every point's first min_runs runs come before any point's
        # extra runs towards its target, and among those every point's first run (in plan order)
        # before any point's second, so that a session cut short has looked at every point once
        todo = []
        for i, st in enumerate(states):
            todo.extend((t.run >= st.spec.min_runs, t.run, i, t) for t in st.next_runs(running))
        return [t for *_, t in sorted(todo, key=lambda x: x[:3])]

    def record(task, result):
        nonlocal cpu_spent, rows
        from .run import load_run

        st, _ = task_state[task.path]
        data = load_run(task.path)
        row = run_record(st.spec, task, data)
        row["recorded"] = 1 + max((int(r.get("recorded", 0) or 0) for r in rows), default=0)
        row["finished_utc"] = data.attrs.get("updated_utc", "")
        cols, table = _series_of(data)
        write_series(series_path(results, st.spec.name, task.label, task.run), cols, table)
        rows = [r for r in rows if (r["sweep"], r["label"], int(r["run"])) !=
                (st.spec.name, task.label, task.run)] + [row]
        write_runs(results, rows)
        rates.update(measured_rates([results]))  # this folder's own runs rule their kind's rate
        st.done[task.run] = row
        cpu_spent += row["cpu_seconds"]
        run_cpu.setdefault(st.spec.name, []).append(row["cpu_seconds"])
        extra = ""
        if st.spec.target is not None:
            mean, err = st.error_of_mean()
            extra = f"; {st.spec.target.quantity} = {mean:.4g} +- {err:.2g} over {len(st.done)} runs"
            if st.finished:
                extra += " (point finished)"
        say(f"{st.spec.name} {task.label} run {task.run}: recorded ({row['samples']} samples, "
            f"{row['cpu_seconds'] / 3600:.2f} CPU-h){extra}")

    ran, failed, stopped, interrupted = [], {}, False, None
    skipped_for_time: set = set()
    progress(set())
    client = own_client = None
    if dask is not None:

        client, own_client = _dask_client(dask if not isinstance(dask, str) else None,
                                          dask if isinstance(dask, str) else None)
        capacity = max(1, sum(client.nthreads().values()) // max(threads, 1)) if hasattr(client, "nthreads") else workers
        submit = lambda *a: client.submit(_run_one, *a, pure=False)  # noqa: E731
        pool = None
    elif workers == 1:
        capacity, pool = 1, None
        submit = _run_inline
    else:
        capacity = workers
        ctx = multiprocessing.get_context("spawn")
        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        submit = lambda *a: pool.submit(_run_one, *a)  # noqa: E731
    running: Dict[Any, Any] = {}
    handlers = _catch_signals()
    try:
        while True:
            now = time.perf_counter()
            if deadline is not None and now >= deadline:
                stopped = True
            if not stopped:
                for task in ready({t.path for t in running.values()}):
                    if len(running) >= capacity:
                        break
                    left = None if deadline is None else max(deadline - time.perf_counter(), 0.01)
                    if left is not None and not fits_in(task, left):
                        continue
                    # said before the submit: with one worker the run happens inside it
                    say(f"{task_state[task.path][0].spec.name} {task.label} run {task.run}: started")
                    fut = submit(task.scene.to_toml(), task.path, threads, left)
                    running[fut] = task
            if not running:
                if skipped_for_time:
                    stopped = True
                    say(f"{len(skipped_for_time)} runs not started: predicted to take longer than the time left")
                break
            if client is not None:
                from dask.distributed import wait

                finished = wait(list(running), return_when="FIRST_COMPLETED").done
            else:
                finished, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                task = running.pop(fut)
                name = f"{task_state[task.path][0].spec.name} {task.label} run {task.run}"
                try:
                    result = fut.result()
                except Exception as e:  # noqa: BLE001 - a failed run is reported, the others go on
                    failed[task.path] = f"{type(e).__name__}: {e}"
                    task_state[task.path][0].failed = True
                    say(f"{name}: FAILED: {type(e).__name__}: {e}")
                    continue
                if result["status"] == "complete":
                    record(task, result)
                    ran.append(task.path)
                else:
                    stopped = True
                    say(f"{name}: stopped at {result['samples']}/{result['planned']} samples "
                        f"(checkpoint in {task.path}.checkpoint; run the command again to resume)")
            if failed and not running and not ready(set()):
                break
            progress({t.path for t in running.values()})
    except _Interrupted as e:
        # the runs lose at most their checkpoint interval; the next call resumes them
        interrupted = e.signum
        stopped = True
        say(f"stopped by signal {e.signum}: {len(running)} running runs ended; run the command again "
            "to resume them from their last checkpoints")
        for child in multiprocessing.active_children():
            child.terminate()
    finally:
        _restore_signals(handlers)
        if pool is not None:
            pool.shutdown(wait=interrupted is None, cancel_futures=True)
        if own_client:
            client.close()
        lock.close()
    fin = sum(st.finished for st in states)
    return CampaignReport(finished_points=fin, total_points=len(states), ran=ran, failed=failed,
                          stopped=stopped and fin < len(states), wall_seconds=time.perf_counter() - t0,
                          signal=interrupted)


# ----------------------------------------------------------------------------------------------
# the command line


def measured_rates(results_dirs: Sequence[str]) -> Dict[str, float]:
    """CPU seconds per particle-step by kind, the median over the recorded runs of the given results
    folders (what a new campaign's cost is predicted from)."""
    per: Dict[str, List[float]] = {}
    for d in results_dirs:
        for r in read_runs(d):
            try:
                per.setdefault(r["kind"], []).append(float(r["cpu_seconds"]) / (float(r["steps"]) * float(r["particles"])))
            except (KeyError, TypeError, ValueError, ZeroDivisionError):
                continue
    return {k: float(np.median(v)) for k, v in per.items() if v}


def reference_rates(results: str) -> Dict[str, float]:
    """The rates a campaign's cost is predicted from: this results folder's own runs for the kinds
    they measured, the median over its sibling folders' runs (other campaigns on this machine) for
    the rest."""
    here = os.path.abspath(results)
    parent = os.path.dirname(here)
    siblings = [os.path.join(parent, d) for d in sorted(os.listdir(parent))] if os.path.isdir(parent) else []
    others = measured_rates([d for d in siblings if d != here and os.path.isfile(os.path.join(d, RUNS_CSV))])
    return {**others, **measured_rates([results])}


def predicted_cpu_seconds(scene: Scene, rates: Dict[str, float]) -> float:
    """CPU seconds of one run of `scene` at the measured rate of its kind (NaN without one)."""
    # a kind not measured yet takes the slowest measured rate (a sphere adds little to the fluid's)
    rate = rates.get(scene.kind) or (max(rates.values()) if rates else math.nan)
    steps = scene.warmup_steps(None if scene.flow is None or not isinstance(scene.flow.viscosity, str)
                               or scene.flow.viscosity != "calibrate" else _nu_guess(scene)) + scene.run.steps
    return rate * steps * scene.particle_estimate()


def _nu_guess(scene: Scene) -> float:
    # a calibrated nu is a few per cent below the formula (SPEC §2); the warm-up only needs its size
    return 0.96 * scene.params().kinematic_viscosity(scene.fluid.rule)


@dataclasses.dataclass
class PlanTotals:
    """What a campaign has spent and still needs, in CPU hours at the measured rates."""

    points: int
    finished: int
    spent: float          # CPU hours of the recorded runs
    left_min: float       # if every open point stops at its min_runs
    left_max: float       # if none reaches its target
    rates: Dict[str, float]
    #: per sweep with open points: (its figures, open points, left_min, left_max), in plan order
    open_sweeps: Dict[str, Tuple[Tuple[str, ...], int, float, float]] = dataclasses.field(default_factory=dict)


def row_cpu_hours(row: Dict[str, Any]) -> float:
    """CPU hours of one recorded run: its process time and the CPU time of its viscosity
    calibration; rows recorded before that was kept have only the calibration's wall time, which is
    taken at the run's own CPU per wall second (the same threads ran both)."""

    def number(key):
        value = row.get(key, "")
        return math.nan if value in ("", None) else float(value)

    cpu, cal_cpu = number("cpu_seconds"), number("calibration_cpu_seconds")
    cpu = 0.0 if math.isnan(cpu) else cpu
    if math.isnan(cal_cpu):
        cal_wall, wall = number("calibration_seconds"), number("wall_seconds")
        cal_wall = 0.0 if math.isnan(cal_wall) else cal_wall
        cal_cpu = cal_wall * (cpu / wall if wall > 0 else 1.0)
    return (cpu + cal_cpu) / 3600.0


def plan_totals(campaign: Campaign, out: str, results: str, only=None, lines: Optional[List[str]] = None
                ) -> PlanTotals:
    """Sum the plan over its points; with `lines`, append one line per point (``--plan``)."""
    rates = reference_rates(results)
    states = plan(campaign, out, results, only)
    left_min = left_max = spent = 0.0
    open_sweeps: Dict[str, Tuple[Tuple[str, ...], int, float, float]] = {}
    for st in states:
        one = predicted_cpu_seconds(st.tasks[0].scene, rates) / 3600.0
        spent += sum(row_cpu_hours(r) for r in st.done.values())
        if not st.finished:
            lo = max(st.spec.min_runs - len(st.done), 0) * one
            hi = (st.spec.runs - len(st.done)) * one
            left_min, left_max = left_min + lo, left_max + hi
            _, n, a, b = open_sweeps.get(st.spec.name, (st.spec.figures, 0, 0.0, 0.0))
            open_sweeps[st.spec.name] = (st.spec.figures, n + 1, a + lo, b + hi)
        if lines is not None:
            mean, err = st.error_of_mean()
            tgt = f"; {st.spec.target.quantity} = {mean:.4g} +- {err:.2g}" if st.done and st.spec.target else ""
            lines.append(f"  {st.spec.name:28s} {st.label:24s} {len(st.done)}/{st.spec.runs} runs "
                         f"{'finished' if st.finished else 'open':8s} {one:7.2f} CPU-h a run{tgt}")
    return PlanTotals(len(states), sum(1 for st in states if st.finished), spent, left_min, left_max, rates,
                      open_sweeps)


def describe_plan(campaign: Campaign, out: str, results: str, only=None) -> str:
    """What is done and open per point, and the CPU hours still needed at the measured rates (from
    the runs of this results folder and of its sibling folders)."""
    lines = [f"campaign {campaign.name}: {campaign.description}".rstrip(": ")]
    t = plan_totals(campaign, out, results, only, lines)
    rate_txt = ", ".join(f"{k} {v * 1e9:.1f} ns" for k, v in sorted(t.rates.items())) or "none recorded yet"
    lines.append(f"spent {t.spent:.1f} CPU-h; left: {t.left_min:.1f} CPU-h if every open point stops at its "
                 f"min_runs, {t.left_max:.1f} if none reaches its target (CPU seconds per particle-step "
                 f"measured in the recorded runs: {rate_txt}); wall hours = CPU hours / cores, here or "
                 "over a --dask cluster")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mpcflow reproduce", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("campaign", nargs="?", help="a shipped campaign's name or a campaign TOML file")
    ap.add_argument("--out", default=None, help="scratch folder of run files (default campaign-NAME)")
    ap.add_argument("--results", default=None, help="results folder (default results/NAME)")
    ap.add_argument("--max-hours", type=float, default=None,
                    help="stop cleanly after this many hours (exit code 3; run again to resume)")
    ap.add_argument("--workers", type=int, default=None, help="runs at a time (default: CPU count)")
    ap.add_argument("--threads", type=int, default=None, help="engine threads per run (default CPUs // workers)")
    ap.add_argument("--dask", default=None, metavar="ADDRESS", help="run on this dask.distributed scheduler")
    ap.add_argument("--only", action="extend", nargs="+", default=None, metavar="SWEEP[:POINT]",
                    help="run only these sweeps, or points of them as --plan labels them (one or more; "
                         "the flag may be repeated)")
    ap.add_argument("--plan", action="store_true", help="print what is done and what is open, run nothing")
    ap.add_argument("--list", action="store_true", help="list the shipped campaigns")
    args = ap.parse_args(argv)
    try:
        if args.list:
            for name in campaign_names():
                c = load_campaign(name)
                print(f"{name}: {c.description} ({len(c.sweeps)} sweeps)")
            return 0
        if not args.campaign:
            ap.print_usage(sys.stderr)
            print("mpcflow reproduce: error: name a campaign (--list shows the shipped ones)", file=sys.stderr)
            return 2
        c = load_campaign(args.campaign)
        out = args.out or f"campaign-{c.name}"
        results = args.results or os.path.join("results", c.name)
        if args.plan:
            print(describe_plan(c, out, results, args.only))
            return 0
        rep = run_campaign(c, out, results, max_hours=args.max_hours, workers=args.workers,
                           threads=args.threads, dask=args.dask, only=args.only)
    except MpcflowError as e:
        print(f"mpcflow reproduce: error: {e}", file=sys.stderr)
        return 2
    print(f"mpcflow reproduce {c.name}: {rep.finished_points}/{rep.total_points} points finished, "
          f"{len(rep.ran)} runs recorded in {results}, {len(rep.failed)} failed, "
          f"{rep.wall_seconds / 3600:.2f} h wall")
    if rep.signal is not None:
        return 128 + int(rep.signal)
    if rep.failed:
        return 1
    return EXIT_STOPPED if rep.stopped else 0
