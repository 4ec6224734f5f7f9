"""Ensembles and sweeps: a base scene, a grid of overrides, N independent runs per grid point.

    >>> from mpcflow.sweep import Sweep, run_sweep, merge_sweep            # doctest: +SKIP
    >>> sw = Sweep("quick-constrained", {"colloid.r_over_R": [0.0, 0.2, 0.4]}, runs=3, out="lift")
    >>> report = run_sweep(sw, workers=2)          # a local process pool   # doctest: +SKIP
    >>> report = run_sweep(sw, dask="tcp://host:8786")   # a Dask cluster   # doctest: +SKIP
    >>> merge_sweep("lift")                        # lift/summary.h5        # doctest: +SKIP

or from the shell::

    mpcflow sweep SCENE --set KEY=V1,V2,... [--set KEY2=...] --runs N --out DIR
                  [--workers W] [--threads T] [--dask ADDRESS] [--merge] [--keep-checkpoints]
    mpcflow sweep --merge-only DIR [--discard STEPS|X%|auto]

What a sweep is
---------------
The grid is the Cartesian product of the value lists, in the order the keys are given (the last key
varies fastest); every grid point is run ``runs`` times with different seeds. A *task* is one
(point, run index) pair; it is the base scene with the point's overrides, the derived seed and the
name ``<base>-<label>-run<i>``, written to its own HDF5 file (format of :mod:`mpcflow.run`)::

    DIR/sweep.json                          manifest (below)
    DIR/runs/<label>__run000.h5             one file per run (+ .checkpoint/ while it is unfinished)
    DIR/summary.h5                          the merge (below)

``<label>`` joins ``<key>=<value>`` for the grid keys with ``_`` (key = the last part of the TOML
path, e.g. ``reynolds=10_a_over_R=0.3``; the whole path if two keys share their last part; values as
``%g``); ``base`` for a sweep without a grid (an ensemble of one point).

Seeds
-----
run.seed of a task is derived from the base scene's seed, the run index and the point, so that a run
keeps its seed when the grid is extended, and different points never share random numbers::

    text = "mpcflow.sweep.seed/v1|<base seed>|<run index>|" + json.dumps(point, sort_keys=True,
                                                                        separators=(",", ":"))
    seed = int.from_bytes(sha256(text.encode("utf-8")).digest()[:8], "big")     # in [0, 2^64)

``point`` maps each grid key to its *resolved* value (after validation: ``flow.reynolds = 10`` is
the float 10.0), and JSON writes floats by their shortest round-trip repr, so the seed is the same
on every platform and Python version (``hashlib`` and ``json`` are deterministic; Python's
``hash()`` is not used). ``run.seed`` cannot itself be a grid key.

Execution
---------
Before anything runs, every task's scene is validated (a bad key or value is a ParameterError
naming it). A task whose file has ``status = "complete"`` and the same scene is skipped; the others
are handed to :func:`mpcflow.run.run_scene` with ``resume=True``, which continues an unfinished run
from its last checkpoint (bit for bit) or starts it afresh. By default the tasks run in a local
process pool (``concurrent.futures.ProcessPoolExecutor``, ``spawn`` start method, ``workers`` =
the number of CPUs; ``workers=1`` runs them one after the other in this process), each task with
``threads`` engine threads (default: CPUs // workers; results do not depend on it). With a
``dask.distributed`` client, or a scheduler address, the same task function is submitted to the
cluster instead (``pip install "mpcflow[dask]"``); the workers must see the output folder (a
shared file system) and have mpcflow installed. Either way a run's samples depend only on its
scene and seed, so a pool and a cluster produce identical files (except times).

Manifest ``sweep.json``: ``{"format": "mpcflow.sweep", "format_version": 1, "base_scene_toml",
"grid": {key: [values]}, "runs", "tasks": [{"label", "point", "run", "seed", "file"}]}``. Running a
different base scene into a folder whose manifest has another base scene is an error (use a new
folder); a larger grid or more runs extend the sweep.

Merge (``summary.h5``, format ``"mpcflow.sweep_summary"``, version 1)
----------------------------------------------------------------------
Run files are grouped into points by their scene with name, description, ``run.seed`` and
``output.*`` removed (so :func:`merge_runs` works on any collection of run files, not only on one
sweep's). Only complete runs are used. Per point the group ``/points/<label>`` holds

* attributes ``scene_toml`` (the first run's scene), ``kind``, ``override.<key>`` (the values of the
  keys that differ between the points of its kind; the label is built from them, prefixed by the kind
  when the files hold several kinds), ``n_runs``, ``seeds``, ``files``, ``cpu_seconds`` and
  ``wall_seconds`` (sums over the runs), ``steps`` (sum of engine steps), ``samples`` (sum);
* for every numeric scalar ``x`` of the runs' ``/results`` attributes (and the derived ones below):
  ``x`` = the mean over the N runs f̄ = (1/N) Σ f̂_i, ``x_error`` = the error of the mean σ/√N and
  ``x_spread`` = σ, the paper's eq. (11) σ² = 1/(N − 1) Σ (f̂_i − f̄)² (the spread of one run);
  datasets ``runs/x`` (N,) keep the per-run values. With N = 1, ``x_error`` is the run's own
  (blocking) error ``x_error`` if it has one, else NaN, and ``x_spread`` is NaN;
* for every results dataset ``y`` (profiles, e.g. the Poiseuille velocity per bin) datasets ``y``,
  ``y_error``, ``y_spread`` by the same rules, elementwise;
* free runs: derived per-run ``r_max``, ``b`` (peak position and FWHM of the weighted-KDE P(r),
  :func:`mpcflow.kde.radial_kde` and :func:`mpcflow.kde.peak_features`), ``r_max_over_R`` and
  ``b_over_R``; constrained runs additionally ``axial_velocity_ratio`` = v̄_z / u(r). A free point
  with a single run has no spread over runs; its ``r_max_error`` etc. are then the block-bootstrap
  errors of :func:`free_peak_bootstrap` (NaN when the run spans fewer than 8 correlation times).

Root attributes: ``format``, ``format_version``, ``mpcflow_version``, ``keys`` (the varying keys),
``n_points``, ``cpu_seconds``, ``wall_seconds``, ``created_utc``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import dataclasses
import datetime
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import sys
import time
import warnings
from typing import Any, Dict, List, Optional, Sequence, Union  # noqa: F401

import numpy as np

from .errors import MpcflowError, ParameterError, StateError
from .scene import Scene, load_scene
from .scene import tomllib
from .stats import autocorrelation_time, block_length, blocking_analysis, mean_over_runs, moving_block_indices

MANIFEST = "sweep.json"
SUMMARY = "summary.h5"
RUNS_DIR = "runs"
FORMAT = "mpcflow.sweep"
SUMMARY_FORMAT = "mpcflow.sweep_summary"
FORMAT_VERSION = 1
SEED_PREFIX = "mpcflow.sweep.seed/v1"
#: scene keys that do not define a point (they differ between the runs of one point)
NON_POINT_KEYS = ("name", "description", "run.seed")


# ----------------------------------------------------------------------------------------------
# the sweep


def derive_seed(base_seed: int, run_index: int, point: Dict[str, Any]) -> int:
    """The seed of run `run_index` at `point` (module docstring): 64 bits of SHA-256."""
    text = f"{SEED_PREFIX}|{int(base_seed)}|{int(run_index)}|" + json.dumps(
        point, sort_keys=True, separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "big")


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _short_keys(keys: Sequence[str]) -> Dict[str, str]:
    last = [k.split(".")[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last)}


@dataclasses.dataclass(frozen=True)
class Task:
    """One run of a sweep: its point, run index, seed, scene and output file."""

    label: str
    point: Dict[str, Any]
    run: int
    seed: int
    scene: Scene
    path: str


class Sweep:
    """A base scene, a grid of overrides and a number of independent runs per point.

    Args:
        base: a Scene, TOML path, shipped scene name or dict.
        grid: ``{TOML path: [values]}``; the Cartesian product in key order (may be empty).
        runs: independent runs per point (>= 1).
        out: the output folder.

    Raises:
        ParameterError: an empty value list, ``run.seed`` as a grid key, runs < 1, or any point whose
            scene does not validate (named by its TOML path) — before anything is run.
    """

    def __init__(self, base, grid: Optional[Dict[str, Sequence[Any]]] = None, runs: int = 1,
                 out: Union[str, os.PathLike] = "sweep"):
        self.base = load_scene(base)
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise ParameterError(f"invalid parameter runs = {runs!r}: an integer >= 1 (--runs)")
        self.runs = runs
        self.out = os.fspath(out)
        grid = dict(grid or {})
        for key, values in grid.items():
            if key in NON_POINT_KEYS:
                raise ParameterError(f"invalid grid key {key}: {'the seed is derived per run (module docstring)' if key == 'run.seed' else 'it does not define a point'}; "
                                     "set the base seed in the scene")
            if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
                raise ParameterError(f"invalid grid values for {key} = {values!r}: a list of values")
            values = list(values)
            if not values:
                raise ParameterError(f"invalid grid values for {key}: the list is empty")
            grid[key] = values
        self.grid = grid
        self.keys = list(grid)
        self.tasks = self._tasks()

    def points(self) -> List[Dict[str, Any]]:
        """The grid points, as override dicts with the values as given."""
        return [dict(zip(self.keys, combo)) for combo in itertools.product(*self.grid.values())]

    def _tasks(self) -> List[Task]:
        short = _short_keys(self.keys)
        tasks, labels = [], set()
        for point in self.points():
            scene = self.base.with_overrides(point)  # validates; ParameterError names the key
            flat = scene.flat()
            resolved = {k: flat.get(k) for k in self.keys}
            label = "_".join(f"{short[k]}={_fmt(v)}" for k, v in resolved.items()) or "base"
            if label in labels:
                raise ParameterError(f"invalid grid: two points have the same values {label} (a value "
                                     "is repeated in a --set list)")
            labels.add(label)
            safe = "".join(c if c.isalnum() or c in "._-" else "-" for c in label.replace("=", ""))
            for i in range(self.runs):
                seed = derive_seed(self.base.run.seed, i, resolved)
                s = scene.with_overrides({"run.seed": seed, "name": f"{self.base.name}-{safe}-run{i}"})
                tasks.append(Task(label=label, point=resolved, run=i, seed=seed, scene=s,
                                  path=os.path.join(self.out, RUNS_DIR, f"{label}__run{i:03d}.h5")))
        return tasks

    def manifest(self) -> Dict[str, Any]:
        return {"format": FORMAT, "format_version": FORMAT_VERSION,
                "base_scene_toml": self.base.to_toml(), "grid": self.grid, "runs": self.runs,
                "tasks": [{"label": t.label, "point": t.point, "run": t.run, "seed": t.seed,
                           "file": os.path.relpath(t.path, self.out)} for t in self.tasks]}


# ----------------------------------------------------------------------------------------------
# running


def _h5open(path, mode="r"):
    import h5py

    try:
        return h5py.File(path, mode, locking=False)
    except TypeError:  # pragma: no cover - h5py < 3.5
        return h5py.File(path, mode)


def _file_status(path: str, scene: Scene) -> str:
    """"complete" (same scene, finished), "partial" (a file or checkpoint exists) or "missing"."""
    if not os.path.exists(path):
        return "partial" if os.path.isdir(path + ".checkpoint") else "missing"
    try:
        with _h5open(path) as f:
            status = f.attrs.get("status")
            status = status.decode() if isinstance(status, bytes) else status
            toml = f.attrs.get("scene_toml")
            toml = toml.decode() if isinstance(toml, bytes) else toml
    except OSError:
        return "partial"
    if status == "complete" and toml is not None and Scene.from_toml(toml) == scene:
        return "complete"
    return "partial"


def _run_task(scene_toml: str, path: str, threads: Optional[int], keep_checkpoint: bool) -> Dict[str, Any]:
    """Run (or resume) one task; the function the pool and Dask workers execute (picklable)."""
    from .run import run_scene

    scene = Scene.from_toml(scene_toml, source=path)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = run_scene(scene, out=path, resume=True, threads=threads, progress=False,
                            keep_checkpoint=keep_checkpoint)
    return {"path": path, "status": summary.status, "samples": summary.samples,
            "wall_seconds": summary.wall_seconds, "cpu_seconds": summary.cpu_seconds,
            "call_seconds": time.perf_counter() - t0, "resumed_from_step": summary.resumed_from_step}


@dataclasses.dataclass
class SweepReport:
    """What :func:`run_sweep` did: per task "skipped", "ran" or "failed" (with the error)."""

    out: str
    tasks: List[Task]
    outcome: Dict[str, str]
    details: Dict[str, Dict[str, Any]]
    wall_seconds: float
    summary_path: Optional[str] = None

    @property
    def skipped(self) -> List[str]:
        return [p for p, o in self.outcome.items() if o == "skipped"]

    @property
    def ran(self) -> List[str]:
        return [p for p, o in self.outcome.items() if o == "ran"]

    @property
    def failed(self) -> List[str]:
        return [p for p, o in self.outcome.items() if o == "failed"]


def _check_manifest(sweep: Sweep):
    path = os.path.join(sweep.out, MANIFEST)
    if os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            try:
                old = json.load(f)
            except json.JSONDecodeError:
                old = {}
        if old.get("format") == FORMAT and old.get("base_scene_toml"):
            if Scene.from_toml(old["base_scene_toml"]) != sweep.base:
                raise StateError(f"output folder {sweep.out} holds a sweep of another base scene "
                                 f"({path}); use a new --out folder")
    os.makedirs(os.path.join(sweep.out, RUNS_DIR), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(sweep.manifest(), f, indent=1)
    os.replace(tmp, path)


def _dask_client(client, address):
    if client is not None:
        return client, False
    try:
        from dask.distributed import Client
    except ImportError:
        raise ParameterError("--dask / dask= needs dask.distributed, which is not installed: "
                             "pip install \"mpcflow[dask]\"") from None
    return Client(address), True


def run_sweep(sweep: Sweep, *, workers: Optional[int] = None, threads: Optional[int] = None,
              dask=None, merge: bool = False, keep_checkpoint: bool = False,
              log=None, discard=None) -> SweepReport:
    """Run every task of `sweep` that is not complete yet (module docstring).

    Args:
        sweep: the :class:`Sweep`.
        workers: local processes (default: the CPU count; 1 = in this process).
        threads: engine threads per run (default: CPUs // workers, at least 1).
        dask: a ``dask.distributed.Client`` or a scheduler address (``"tcp://host:8786"``); then the
            tasks go to that cluster instead of the local pool.
        merge: write ``summary.h5`` afterwards (:func:`merge_sweep`).
        keep_checkpoint: keep the final checkpoint of finished runs (lets them be extended later;
            costs a full fluid state per run on disk).
        log: a text stream for one line per task (default: none).
        discard: for the merge, the start of every run to leave out (:func:`merge_runs`); checked
            before anything runs.

    Returns:
        A :class:`SweepReport`. Failed tasks are reported, not raised (the others still run).
    """
    from .run import Discard

    Discard.parse(discard)                  # a bad value is refused before anything runs
    ncpu = os.cpu_count() or 1
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError(f"invalid parameter workers = {workers!r}: an integer >= 1 (--workers)")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise ParameterError(f"invalid parameter threads = {threads!r}: an integer >= 1 (--threads)")
    if dask is not None and not isinstance(dask, str) and not hasattr(dask, "submit"):
        raise ParameterError(f"invalid parameter dask = {dask!r}: a dask.distributed Client or a "
                             "scheduler address such as tcp://127.0.0.1:8786 (--dask)")
    workers = workers or ncpu
    threads = threads or max(1, ncpu // workers)
    t0 = time.perf_counter()
    _check_manifest(sweep)
    outcome, details, todo = {}, {}, []
    for task in sweep.tasks:
        if _file_status(task.path, task.scene) == "complete":
            outcome[task.path] = "skipped"
        else:
            todo.append(task)

    def note(text):
        if log is not None:
            log.write(text + "\n")
            log.flush()

    def done(task, result=None, error=None):
        if error is None:
            outcome[task.path] = "ran" if result["status"] == "complete" else "failed"
            details[task.path] = result
            note(f"{task.label} run {task.run}: {result['status']} ({result['samples']} samples, "
                 f"{result['wall_seconds']:.1f} s wall, {result['cpu_seconds']:.1f} s CPU)")
        else:
            outcome[task.path] = "failed"
            details[task.path] = {"error": f"{type(error).__name__}: {error}"}
            note(f"{task.label} run {task.run}: FAILED: {type(error).__name__}: {error}")

    note(f"sweep {sweep.base.name}: {len(sweep.tasks)} runs, {len(sweep.tasks) - len(todo)} complete "
         f"(skipped), {len(todo)} to run")
    args = [(t.scene.to_toml(), t.path, threads, keep_checkpoint) for t in todo]
    if todo and dask is not None:
        client, own = _dask_client(dask if not isinstance(dask, str) else None,
                                   dask if isinstance(dask, str) else None)
        try:
            from dask.distributed import as_completed

            futures = {client.submit(_run_task, *a, pure=False, key=f"mpcflow-{os.path.basename(t.path)}-"
                                     f"{time.time_ns()}"): t for a, t in zip(args, todo)}
            for fut in as_completed(list(futures)):
                task = futures[fut]
                try:
                    done(task, fut.result())
                except Exception as e:  # noqa: BLE001 - reported per task
                    done(task, error=e)
        finally:
            if own:
                client.close()
    elif todo and workers == 1:
        for a, t in zip(args, todo):
            try:
                done(t, _run_task(*a))
            except MpcflowError as e:
                done(t, error=e)
    elif todo:
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx) as pool:
            futures = {pool.submit(_run_task, *a): t for a, t in zip(args, todo)}
            for fut in cf.as_completed(futures):
                task = futures[fut]
                try:
                    done(task, fut.result())
                except Exception as e:  # noqa: BLE001 - reported per task
                    done(task, error=e)
    report = SweepReport(out=sweep.out, tasks=sweep.tasks, outcome=outcome, details=details,
                         wall_seconds=time.perf_counter() - t0)
    if merge:
        report.summary_path = merge_sweep(sweep.out, discard=discard)
    return report


# ----------------------------------------------------------------------------------------------
# merging


def find_run_files(paths) -> List[str]:
    """All ``*.h5`` files of format "mpcflow.run" under the given files and folders (sorted)."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    found = []
    for p in paths:
        p = os.fspath(p)
        if os.path.isdir(p):
            for root, dirs, files in os.walk(p):
                dirs[:] = sorted(d for d in dirs if not d.endswith(".checkpoint"))
                found.extend(os.path.join(root, f) for f in sorted(files) if f.endswith(".h5"))
        elif os.path.isfile(p):
            found.append(p)
        else:
            raise ParameterError(f"invalid input {p}: no such file or folder")
    out = []
    for f in found:
        try:
            with _h5open(f) as h:
                fmt = h.attrs.get("format")
        except OSError:
            continue
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        if fmt == "mpcflow.run":
            out.append(f)
    return sorted(out)


def _point_key(scene: Scene) -> str:
    flat = {k: v for k, v in scene.flat().items()
            if k not in NON_POINT_KEYS and not k.startswith("output.")}
    return json.dumps(flat, sort_keys=True)


@dataclasses.dataclass
class Point:
    """The complete runs of one point: label, varying overrides, the runs' data."""

    label: str
    overrides: Dict[str, Any]
    runs: list  # of mpcflow.run.RunData

    @property
    def scene(self) -> Scene:
        return self.runs[0].scene

    @property
    def kind(self) -> str:
        return self.scene.kind

    @property
    def cpu_seconds(self) -> float:
        return float(sum(r.attrs["cpu_seconds"] for r in self.runs))

    @property
    def wall_seconds(self) -> float:
        return float(sum(r.attrs["wall_seconds"] for r in self.runs))


def group_runs(files, complete_only: bool = True) -> List[Point]:
    """Group run files into points (same scene up to name, seed and output); label each point by
    the keys that differ between the points of the same kind, prefixed by the kind when several
    kinds are present (``constrained_r_over_R=0.2``)."""
    from .run import load_run

    groups: Dict[str, list] = {}
    for f in files:
        data = load_run(f)
        if complete_only and not data.complete:
            continue
        groups.setdefault(_point_key(data.scene), []).append(data)
    if not groups:
        return []
    flats = {k: json.loads(k) for k in groups}
    kinds = sorted({v["kind"] for v in flats.values()})
    points = []
    for kind in kinds:
        mine = {k: v for k, v in flats.items() if v["kind"] == kind}
        all_keys = sorted(set().union(*[set(v) for v in mine.values()]))
        varying = [k for k in all_keys if len({json.dumps(v.get(k)) for v in mine.values()}) > 1]
        short = _short_keys(varying)
        for key in mine:
            runs = groups[key]
            ov = {k: mine[key].get(k) for k in varying}
            label = "_".join(f"{short[k]}={_fmt(v)}" for k, v in ov.items())
            if len(kinds) > 1 or not label:
                label = f"{kind}_{label}" if label else kind
            runs.sort(key=lambda r: r.path)
            points.append(Point(label=label, overrides=ov, runs=runs))
    points.sort(key=lambda p: (p.kind, [(_sort_value(v)) for v in p.overrides.values()]))
    return points


def _sort_value(v):
    return (0, v, "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0, str(v))


def _free_derived(data) -> Dict[str, float]:
    """Per-run r_max, b (weighted KDE of the r samples) and their ratios to R."""
    from . import kde

    R = data.scene.channel.radius
    r_outer = R - data.scene.colloid.a_over_R * R
    r = kde.analysed_radii(data.samples["r"], r_outer)
    out = {"r_max": math.nan, "b": math.nan}
    if r.size >= 8 and np.ptp(r) > 0:
        try:
            P = kde.radial_kde(r, r_outer=r_outer)
            shape = kde.peak_features(P.r, P.P)
            out = {"r_max": float(shape.r_max), "b": float(shape.b)}
        except (ValueError, ArithmeticError):
            pass
    out["r_max_over_R"] = out["r_max"] / R
    out["b_over_R"] = out["b"] / R
    # <r>/R of the analysed samples with its blocking error (the samples are correlated)
    out["mean_r_over_R"], out["mean_r_over_R_error"] = math.nan, math.nan
    if r.size:
        out["mean_r_over_R"] = float(r.mean()) / R
    if r.size >= 16 and np.ptp(r) > 0:

        out["mean_r_over_R_error"] = float(blocking_analysis(r, warn=False).error) / R
    return out


#: block bootstrap of a single free run: replicates, and the least number of blocks for an error
BOOTSTRAP_RESAMPLES = 100
BOOTSTRAP_MIN_BLOCKS = 8


def free_peak_bootstrap(data, n_resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> Dict[str, Any]:
    """Errors of r_max and b of ONE free run from its own correlated r series, by a moving-block
    bootstrap (:func:`mpcflow.stats.moving_block_indices`): blocks of L = ceil(2 τ_int) samples
    (τ_int of r by Sokal's window, :func:`mpcflow.stats.autocorrelation_time`, in samples),
    the KDE bandwidth of the whole run kept fixed; error = spread of the replicates. With fewer than
    BOOTSTRAP_MIN_BLOCKS blocks (the run spans too few correlation times) the errors are NaN and
    ``reason`` says so. Returns ``{"r_max_error", "b_error", "blocks", "block_length", "reason"}``.
    """
    from . import kde

    R = data.scene.channel.radius
    r_outer = R - data.scene.colloid.a_over_R * R
    r = kde.analysed_radii(data.samples["r"], r_outer)
    out = {"r_max_error": math.nan, "b_error": math.nan, "blocks": 0, "block_length": 0, "reason": ""}
    if r.size < 16 or np.ptp(r) == 0:
        out["reason"] = "too few samples"
        return out
    tau = autocorrelation_time(r).tau_int
    L = block_length(tau)
    blocks = r.size // L
    out.update(blocks=blocks, block_length=L)
    if blocks < BOOTSTRAP_MIN_BLOCKS:
        out["reason"] = (f"the run spans {blocks} correlation times of r (2 tau_int = {L} samples); an error "
                         f"needs at least {BOOTSTRAP_MIN_BLOCKS}")
        return out
    try:
        h = kde.radial_kde(r, r_outer=r_outer).bandwidth
    except (ValueError, ArithmeticError):
        out["reason"] = "no KDE of the run"
        return out
    rng = np.random.default_rng(seed)
    reps = np.full((int(n_resamples), 2), np.nan)
    for i in range(reps.shape[0]):
        idx = moving_block_indices(r.size, L, rng)
        try:
            P = kde.radial_kde(r[idx], r_outer=r_outer, bandwidth=h)
            shape = kde.peak_features(P.r, P.P)
            reps[i] = shape.r_max, shape.b
        except (ValueError, ArithmeticError):
            continue
    for j, name in enumerate(("r_max_error", "b_error")):
        ok = np.isfinite(reps[:, j])
        if ok.sum() >= 0.8 * reps.shape[0]:
            out[name] = float(np.std(reps[ok, j], ddof=1))
        elif not out["reason"]:
            out["reason"] = f"{name[:-6]} undefined in {int((~ok).sum())} of {reps.shape[0]} replicates"
    return out


def run_values(data) -> Dict[str, Any]:
    """Numeric scalar results of one complete run, with the derived ones (module docstring)."""
    vals = {}
    for k, v in data.results_attrs.items():
        if isinstance(v, (bool, np.bool_)) or k == "drift_z":
            continue
        if isinstance(v, (int, float, np.number)):
            vals[k] = float(v)
    for g, attrs in data.results_groups.items():
        for k, v in attrs.items():
            if isinstance(v, (int, float, np.number)) and not isinstance(v, (bool, np.bool_)):
                vals[f"{g}.{k}"] = float(v)
    kind = data.scene.kind
    if kind == "free":
        vals.update(_free_derived(data))
    elif kind == "constrained" and vals.get("local_flow_velocity"):
        u = vals["local_flow_velocity"]
        vals["axial_velocity_ratio"] = vals["axial_velocity"] / u
        vals["axial_velocity_ratio_error"] = vals["axial_velocity_error"] / abs(u)
    return vals


@dataclasses.dataclass
class Estimate:
    """Mean over runs with the error of the mean and the eq. (11) spread (module docstring)."""

    mean: Any
    error: Any
    spread: Any
    n: int
    #: how `error` was obtained when it is not the error of the mean over runs ("" = the default rules)
    kind: str = ""


def combine(values, own_errors=None) -> Estimate:
    """Mean over runs (axis 0), error of the mean σ/√N, spread σ (eq. 11); N = 1: the run's own
    error (or NaN) and a NaN spread. NaN entries of a scalar series are left out."""

    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        ok = np.isfinite(arr)
        arr = arr[ok]
        if own_errors is not None:
            own_errors = np.asarray(own_errors, dtype=float)[ok]
    n = arr.shape[0]
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    if n == 1:
        err = np.asarray(own_errors, dtype=float)[0] if own_errors is not None else np.full(arr.shape[1:], np.nan)
        nan = np.full(arr.shape[1:], np.nan)
        return Estimate(_scalar(arr[0]), _scalar(err), _scalar(nan), 1)
    if arr.ndim > 1 and not np.all(np.isfinite(arr)):
        mean = np.nanmean(arr, axis=0)
        spread = np.nanstd(arr, axis=0, ddof=1)
        return Estimate(mean, spread / math.sqrt(n), spread, n)
    s = mean_over_runs(arr)
    return Estimate(s.mean, s.error_of_mean, s.spread, n)


def _scalar(x):
    x = np.asarray(x)
    return float(x) if x.ndim == 0 else x


def point_estimates(point: Point) -> Dict[str, Estimate]:
    """Every numeric result of a point combined over its runs (name → Estimate); results datasets
    (profiles) are included elementwise."""
    per_run = [run_values(r) for r in point.runs]
    names = [k for k in per_run[0] if not k.endswith("_error") and all(k in v for v in per_run)]
    out = {}
    for k in names:
        own = [v[k + "_error"] for v in per_run] if all(k + "_error" in v for v in per_run) else None
        out[k] = combine([v[k] for v in per_run], own)
    ds = point.runs[0].results
    for k in ds:
        if k.endswith("_error") or k == "edges" or not all(k in r.results for r in point.runs):
            continue
        shapes = {np.shape(r.results[k]) for r in point.runs}
        if len(shapes) != 1:
            continue
        own = [r.results[k + "_error"] for r in point.runs] if all(k + "_error" in r.results
                                                                    for r in point.runs) else None
        out[k] = combine([r.results[k] for r in point.runs], own)
    if point.kind == "free" and len(point.runs) == 1 and "r_max" in out:
        # one run: no spread over runs; the error of r_max and b from the run's own series
        bs = free_peak_bootstrap(point.runs[0])
        R = point.scene.channel.radius
        kind = (f"block bootstrap within the run (1 run, {bs['blocks']} blocks of {bs['block_length']} samples)"
                if not bs["reason"] else f"none (1 run; {bs['reason']})")
        for name, err in (("r_max", bs["r_max_error"]), ("b", bs["b_error"]),
                          ("r_max_over_R", bs["r_max_error"] / R), ("b_over_R", bs["b_error"] / R)):
            if name in out:
                e = out[name]
                out[name] = Estimate(e.mean, err if math.isfinite(e.mean) else math.nan, e.spread, e.n, kind)
    return out


def merge_runs(files, out: str, discard=None) -> str:
    """Merge complete run files (any collection) into a summary HDF5 file (module docstring).

    `discard` leaves the start of every run out, as ``mpcflow report --discard``
    (:class:`mpcflow.run.Discard`: None, STEPS, ``"X%"`` or ``"auto"``); the root attribute
    ``discard`` records it and each point's ``discarded_samples`` the samples left out of its runs."""
    from . import __version__
    from .run import Discard, discard_initial

    disc = Discard.parse(discard)
    files = list(files)
    points = group_runs(files)
    if not points:
        raise StateError(f"no complete mpcflow run files to merge (looked at {len(files)} file(s))")
    for p in points:
        p.runs = [discard_initial(d, disc) for d in p.runs]
    tmp = out + ".tmp"
    with _h5open(tmp, "w") as f:
        f.attrs.update(format=SUMMARY_FORMAT, format_version=FORMAT_VERSION, mpcflow_version=__version__,
                       keys=json.dumps(list(points[0].overrides)), n_points=len(points),
                       cpu_seconds=sum(p.cpu_seconds for p in points),
                       wall_seconds=sum(p.wall_seconds for p in points),
                       created_utc=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                       discard=disc.describe())
        grp = f.create_group("points")
        for p in points:
            g = grp.create_group(p.label)
            g.attrs.update(scene_toml=p.scene.to_toml(), kind=p.kind, n_runs=len(p.runs),
                           seeds=json.dumps([int(r.attrs["seed"]) for r in p.runs]),
                           files=json.dumps([os.path.relpath(r.path, os.path.dirname(os.path.abspath(out)))
                                             for r in p.runs]),
                           cpu_seconds=p.cpu_seconds, wall_seconds=p.wall_seconds,
                           steps=int(sum(int(r.attrs["steps_done"]) for r in p.runs)),
                           samples=int(sum(int(r.attrs["samples"]) for r in p.runs)),
                           discarded_samples=int(sum(int(r.attrs.get("discarded_samples", 0)) for r in p.runs)))
            for k, v in p.overrides.items():
                g.attrs[f"override.{k}"] = v if not isinstance(v, (list, tuple)) else json.dumps(v)
            runs_g = g.create_group("runs")
            per_run = [run_values(r) for r in p.runs]
            for name, est in point_estimates(p).items():
                if np.ndim(est.mean) == 0:
                    g.attrs[name] = est.mean
                    g.attrs[name + "_error"] = est.error
                    g.attrs[name + "_spread"] = est.spread
                    runs_g.create_dataset(name, data=np.array([v.get(name, math.nan) for v in per_run]))
                else:
                    g.create_dataset(name, data=np.asarray(est.mean))
                    g.create_dataset(name + "_error", data=np.asarray(est.error))
                    g.create_dataset(name + "_spread", data=np.asarray(est.spread))
            if p.runs[0].bin_edges is not None:
                g.create_dataset("bin_edges", data=p.runs[0].bin_edges)
    os.replace(tmp, out)
    return out


def merge_sweep(directory, discard=None) -> str:
    """Merge the complete runs under `directory` into ``directory/summary.h5``; returns its path.
    `discard`: as in :func:`merge_runs`."""
    directory = os.fspath(directory)
    if not os.path.isdir(directory):
        raise ParameterError(f"invalid sweep folder {directory}: it does not exist")
    return merge_runs(find_run_files(directory), os.path.join(directory, SUMMARY), discard=discard)


def load_summary(path) -> Dict[str, Dict[str, Any]]:
    """A summary file read back: label → {attribute or dataset name: value}."""
    out = {}
    with _h5open(path) as f:
        if (f.attrs.get("format") or b"") not in (SUMMARY_FORMAT, SUMMARY_FORMAT.encode()):
            raise StateError(f"{path} is not an mpcflow sweep summary")
        for label, g in f["points"].items():
            d = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
            for k, v in g.items():
                if hasattr(v, "shape"):
                    d[k] = v[()]
            d["runs"] = {k: v[()] for k, v in g["runs"].items()}
            out[label] = d
    return out


# ----------------------------------------------------------------------------------------------
# command line


def _parse_scalar(text: str):
    """A --set value: TOML syntax (numbers, true/false, quoted strings) or a bare string."""

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(items: Sequence[str]) -> Dict[str, List[Any]]:
    """``["flow.reynolds=1,10", "colloid.a_over_R=0.2,0.3"]`` → the grid (values as TOML)."""
    grid: Dict[str, List[Any]] = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"invalid option --set {item!r}: KEY=V1,V2,... (e.g. --set flow.reynolds=1,10)")
        key, _, values = item.partition("=")
        key = key.strip()
        if not key or not values.strip():
            raise ParameterError(f"invalid option --set {item!r}: KEY=V1,V2,... with at least one value")
        if key in grid:
            raise ParameterError(f"invalid option --set {item!r}: {key} is set twice")
        grid[key] = [_parse_scalar(v.strip()) for v in values.split(",") if v.strip()]
        if not grid[key]:
            raise ParameterError(f"invalid option --set {item!r}: no values")
    return grid


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="mpcflow sweep", description="Ensembles and sweeps: a base scene x a grid of overrides x N runs "
        "with derived seeds; finished runs are skipped, unfinished ones resumed.")
    parser.add_argument("scene", nargs="?", help="base scene: a TOML file or a shipped scene name")
    parser.add_argument("--set", action="append", metavar="KEY=V1,V2,...", default=[],
                        help="a grid axis, e.g. --set colloid.r_over_R=0,0.2,0.4 (repeatable)")
    parser.add_argument("--runs", type=int, default=1, help="independent runs per point (default 1)")
    parser.add_argument("--out", help="output folder")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: CPUs)")
    parser.add_argument("--threads", type=int, default=None, help="engine threads per run")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="run on this Dask scheduler (tcp://host:8786) instead of the local pool")
    parser.add_argument("--merge", action="store_true", help="write DIR/summary.h5 afterwards")
    parser.add_argument("--merge-only", metavar="DIR", default=None, help="only merge the runs in DIR")
    parser.add_argument("--discard", default=None, metavar="STEPS|X%|auto",
                        help="for --merge/--merge-only: leave the start of every run out, as mpcflow report "
                             "--discard")
    parser.add_argument("--keep-checkpoints", action="store_true",
                        help="keep final checkpoints (runs can then be extended with more steps)")
    parser.add_argument("--quiet", action="store_true", help="no per-run lines")
    parser.add_argument("--allow-outside-bounds", action="store_true",
                        help="run points even if Ma >= 0.3 or Sc <= 5 (refused otherwise; each file records it)")
    args = parser.parse_args(argv)
    try:
        if args.discard is not None and not (args.merge or args.merge_only):
            raise ParameterError(f"invalid option --discard {args.discard}: it applies to the merge; add --merge "
                                 "(or use --merge-only DIR), or give it to mpcflow report")
        if args.merge_only:
            path = merge_sweep(args.merge_only, discard=args.discard)
            print(f"mpcflow sweep: merged into {path}")
            return 0
        if not args.scene:
            raise ParameterError("missing SCENE: mpcflow sweep SCENE --set KEY=V1,V2 --runs N --out DIR")
        if not args.out:
            raise ParameterError("missing option --out DIR: the folder of the run files")
        if args.runs < 1:
            raise ParameterError(f"invalid option --runs {args.runs}: an integer >= 1")
        if args.workers is not None and args.workers < 1:
            raise ParameterError(f"invalid option --workers {args.workers}: an integer >= 1")
        if args.threads is not None and args.threads < 1:
            raise ParameterError(f"invalid option --threads {args.threads}: an integer >= 1")
        base = load_scene(args.scene)
        if args.allow_outside_bounds:
            base = base.with_overrides({"run.allow_outside_bounds": True},
                                       {"run.allow_outside_bounds": "--allow-outside-bounds"})
        sweep = Sweep(base, parse_set(args.set), runs=args.runs, out=args.out)
        rep = run_sweep(sweep, workers=args.workers, threads=args.threads, dask=args.dask,
                        merge=args.merge, keep_checkpoint=args.keep_checkpoints,
                        log=None if args.quiet else sys.stderr, discard=args.discard)
    except MpcflowError as e:
        print(f"mpcflow sweep: error: {e}", file=sys.stderr)
        return 2
    print(f"mpcflow sweep: {len(rep.tasks)} runs in {args.out}: {len(rep.ran)} ran, {len(rep.skipped)} "
          f"skipped (complete), {len(rep.failed)} failed; {rep.wall_seconds:.1f} s")
    for p in rep.failed:
        print(f"  failed: {p}: {rep.details.get(p, {}).get('error', 'not complete')}", file=sys.stderr)
    if rep.summary_path:
        print(f"  summary: {rep.summary_path}")
    return 1 if rep.failed else 0
