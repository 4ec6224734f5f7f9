"""The paper's figures, a table of every number with its error and cost, and the error against run
time, from saved run files (:mod:`mpcflow.run`, :mod:`mpcflow.sweep`).

    mpcflow report DIR_OR_FILES... --out REPORTDIR [--target-error X] [--target-error NAME=X] ...
                   [--discard STEPS|X%|auto]

    >>> from mpcflow.report import make_report                     # doctest: +SKIP
    >>> rep = make_report(["lift", "free"], "report", target_error=["lift_force=0.5", "5%"], discard="auto")

Inputs are run files (format "mpcflow.run"), folders (searched recursively; checkpoint folders and
other HDF5 files are ignored) and sweep summaries (``summary.h5``: the run files it lists are used).
Complete runs are grouped into points exactly as :func:`mpcflow.sweep.group_runs` does (same scene up
to name, seed and output), and every number of a point is combined over its runs by
:func:`mpcflow.sweep.combine`: mean, error of the mean σ/√N (reported) and the paper's eq. (11)
spread σ (in the CSV); with one run the run's own blocking error is used (``error_kind``).

The start of each run can be left out of the whole analysis (``--discard``, :class:`mpcflow.run.Discard`):
``STEPS`` drops the samples whose block of ``sample_every`` steps begins before engine step STEPS
(counted from step 0, the release of the sphere; the warm-up counts towards it), ``X%`` the first X %
of each run's samples, ``auto`` per run the start found by :func:`mpcflow.stats.equilibration_start`
on the run's main observable (the one of its drift check: r, the lift force, the temperature, the
mean axial velocity), at most half the run. The ``/results`` of each run are then recomputed from the
kept samples by the run's own code (:func:`mpcflow.run.discard_initial`), so every figure and number
below uses only them; at least 16 samples of every run must remain (else a ParameterError).

Figures (PNG, matplotlib with the Agg backend; each only when its inputs exist; r in units of R)
-----------------------------------------------------------------------------------------------
=================  ========================================================================  ============
file               content                                                                   needs
=================  ========================================================================  ============
trace_r            r(t)/R of every free run against the engine step, one panel per point;    free
                   the part dropped by ``--discard`` in grey
fig02_poiseuille   u(r)/u_max per radial bin (± error) and the fit u = A − B r²              poiseuille
                   (:func:`mpcflow.profile.fit_parabolic_profile` with the design g, so
                   ν_eff = g/4B); inset: wall slip u(R)/u_max against Re
fig04_histogram    P(r) R² of the most-sampled free point: histogram and the weighted        free
                   reflected KDE (:func:`mpcflow.kde.radial_kde`); histogram errors by batch
                   means over blocks of 2 τ_int of each run (the samples are correlated;
                   multinomial errors would be too small), or the multinomial error × √(2τ_int)
                   with fewer than 8 blocks
fig06_P_of_r       P(r) R² (KDE of the pooled runs) of every free point, with a 68 % band    free
                   from a moving-block bootstrap of each run (blocks of 2 τ_int)
fig07_peak         r_max/R and b/R (FWHM) against a/R and against Re, ± error over runs;     2 free pts
                   with ≥ 3 points (≥ 4 without errors) spanning 2 values of a/R and 2 of
                   Re, the fit b/R = A (a/R)^α Re^β (weighted by the points' errors, scaled
                   by √(χ²/dof) when > 1; dashed), and r_max/R = c0 + c1 a/R per Re; when a
                   fit is impossible a note says why
fig08_joint        joint P(r, v_z) (:func:`mpcflow.kde.joint_radial_velocity_kde`) of the     free
                   most-sampled free point, its conditional mean v̄_z(r) ± error where
                   sampled (≥ 10 samples under the kernel, inside the sampled range) and u(r)
fig09_lift         f_lift/(ρν²) against r/R, one curve per (Re, a/R), ± error; the zero      constrained
                   crossing r_eq (linear interpolation) goes to the table
fig10_lift_re2     f_lift/(ρν² Re²) against r/R: the Re² scaling                              constrained
fig11_axial        v̄_z/u(r) of the held sphere against r/R, u(r) = u_max (1 − r²/R²)         constrained
fig12_boltzmann    Boltzmann P(r) from the lift-force table (kBT = 1, f(0) = 0 added when    constrained
                   the axis is not in the table; :mod:`mpcflow.boltzmann`) against the        + free
                   simulated P(r) (KDE) of the free point with the same Re, a/R and channel,
                   each with its band (lift errors propagated; block bootstrap); the table's L1 distance is bootstrapped in blocks of 2 τ_int of r with the
                   lift-force errors propagated, next to the distance from noise alone
error_vs_time      standard error of each observable against the sampled wall time and      any run
                   the σ ∝ t^(−1/2) fit (below)
=================  ========================================================================  ============

Tables
------
``table.csv`` and ``report.md``: one row per number: ``figure, quantity, point, value, error, unit,
spread, error_kind, n_runs, cpu_seconds`` (the headline numbers first: a free sphere's ⟨r⟩/R, a
box's temperature) (cpu_seconds = the CPU time of the runs behind the number,
summed over them). ``report.md`` also lists every figure with the CPU time of its inputs, notes (figures or fits that
could not be made and why; runs that fail the drift check) and one row per run (also ``runs.csv``:
point, file, seed, samples, discarded_samples, analysis_start_step, steps_done, observable, drift_z,
stationary; the drift check is recomputed on the kept samples).

Error against run time
----------------------
For each observable x of a point (box: temperature; poiseuille: the mean axial velocity of all
particles; constrained: lift_force, axial_velocity; free: r, the mean radial position) and each of
its runs, the standard error of the mean of the first n samples is computed by blocking
(:func:`mpcflow.stats.blocking_analysis`) for n = S, S/2, S/4, … ≥ 32 (S = samples of the run); the
squared errors are averaged over the runs (one run's error). The sampled time of n samples is
t = n · sample_every · τ_step, with τ_step the run's wall (or CPU) seconds per engine step. The law
σ(t) = A t^(−1/2) is fitted (:func:`mpcflow.stats.fit_power_law`, exponent fixed, weights from the
blocking errors' errors), and also with a free exponent, reported as a check (−0.5 for a stationary
series whose correlation time is resolved). The predicted time to reach a target error σ* is then

    t* = (A / σ*)²      (sampling wall time of one run; + the warm-up and any discarded start, reported
                         separately as warmup_wall_seconds),

which N independent runs reach together with t*/N each (σ_mean = σ/√N). ``--target-error X``
takes ``X`` (absolute, every observable, in its units), ``X%`` (relative to |mean|), ``NAME=X`` or
``NAME=X%`` for one observable (repeatable). ``error_vs_time.csv``: ``point, observable, samples,
steps, wall_seconds, cpu_seconds, error`` per prefix; the fit rows go to ``error_fits.csv`` (point,
observable, mean, error now, A_wall, A_wall_error, exponent, exponent_error, target, steps, wall and
CPU seconds to target, and a note: "ok" when the free exponent agrees with −1/2 within three
standard errors (or 0.15), otherwise a warning that the series is not yet in the t^(−1/2) regime).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
import textwrap
import warnings
from typing import Any, Dict, List, Optional

import numpy as np

from .errors import MpcflowError, ParameterError, StateError
from .plotting import legend_below, pyplot
from .sweep import SUMMARY_FORMAT, Point, _h5open, find_run_files, group_runs, point_estimates
from .profile import fit_parabolic_profile
from .reproduction import is_results_input, make_reproduction
from .reproduction.results import resampled_crossing, zero_crossing
from .stats import (autocorrelation_time, block_length, blocking_analysis, fit_power_law,
                    in_inverse_sqrt_regime, mean_autocorrelation_time)

MIN_PREFIX = 32
#: the observables of the error-against-time analysis per kind: name → how to get the series
OBSERVABLES = {"box": ("temperature",), "poiseuille": ("flux",), "constrained": ("lift_force", "axial_velocity"),
               "free": ("r",)}
#: their units (MPCD: m = kBT = lc = 1) and how the error-against-time figure names them
OBSERVABLE_UNITS = {"temperature": "kBT", "flux": "l/t", "lift_force": "m l/t²", "axial_velocity": "l/t",
                    "r": "l"}
OBSERVABLE_NAMES = {"temperature": "temperature", "flux": "mean axial velocity", "lift_force": "lift force",
                    "axial_velocity": "axial velocity v_z", "r": "the mean radial position r"}
#: units of the numbers of the table, by quantity (the rest are dimensionless)
_UNITS = {"u_max": "l/t", "nu_eff": "l²/t", "temperature": "kBT", "<r>/R": "R", "r_max/R": "R", "b/R": "R",
          "KDE bandwidth h/R": "R", "r_eq/R (f_lift = 0)": "R", "Boltzmann r_max/R": "R"}


def _unit_of(quantity: str) -> str:
    return _UNITS.get(quantity, "1")


# ----------------------------------------------------------------------------------------------
# error against run time


@dataclasses.dataclass
class ErrorScaling:
    """Standard error of one observable against the sampled time (module docstring).

    Attributes:
        samples, steps, seconds, errors, errors_err: per prefix (largest first).
        prefactor, prefactor_err: A of σ = A t^(−1/2), t in the unit of `seconds`.
        exponent, exponent_err: the free-exponent fit (NaN with fewer than 3 prefixes).
        seconds_per_step: τ_step.
    """

    samples: np.ndarray
    steps: np.ndarray
    seconds: np.ndarray
    errors: np.ndarray
    errors_err: np.ndarray
    prefactor: float
    prefactor_err: float
    exponent: float
    exponent_err: float
    seconds_per_step: float

    def time_to(self, target: float) -> float:
        """Sampled time t* = (A/σ*)² to reach the error `target`."""
        return (self.prefactor / target) ** 2

    def steps_to(self, target: float) -> float:
        """Sampled engine steps to reach `target`."""
        return self.time_to(target) / self.seconds_per_step


def _blocking_error(x):

    b = blocking_analysis(x, warn=False)
    return b.error, b.error_err


def error_vs_time(series, sample_every: int, seconds_per_step: float, min_samples: int = MIN_PREFIX) -> ErrorScaling:
    """Error of the mean against the sampled time from blocking on growing prefixes (module docstring).

    Args:
        series: one 1-D series, or a list of series of independent runs (their squared errors are
            averaged per prefix length; each prefix uses the first n samples of every run).
        sample_every: engine steps per sample.
        seconds_per_step: wall (or CPU) seconds per engine step.
        min_samples: the shortest prefix (>= 32).

    Raises:
        ParameterError: a series shorter than 2·min_samples, constant, or bad numbers.
    """
    runs = [np.asarray(s, dtype=float).ravel() for s in (series if isinstance(series, (list, tuple)) else [series])]
    if not runs:
        raise ParameterError("invalid parameter series: no series given")
    if isinstance(sample_every, bool) or not isinstance(sample_every, (int, np.integer)) or sample_every < 1:
        raise ParameterError(f"invalid parameter sample_every = {sample_every!r}: an integer >= 1")
    if not (isinstance(seconds_per_step, (int, float, np.number)) and seconds_per_step > 0
            and math.isfinite(seconds_per_step)):
        raise ParameterError(f"invalid parameter seconds_per_step = {seconds_per_step!r}: a number > 0")
    min_samples = max(int(min_samples), MIN_PREFIX)
    n_max = min(r.size for r in runs)
    if n_max < 2 * min_samples:
        raise ParameterError(f"invalid parameter series: {n_max} samples; the error against time needs "
                             f"at least {2 * min_samples}")
    for r in runs:
        if not np.all(np.isfinite(r)) or np.ptp(r[:n_max]) == 0:
            raise ParameterError("invalid parameter series: non-finite or constant values")
    ns = []
    n = n_max
    while n >= min_samples:
        ns.append(n)
        n //= 2
    errs, errs_err = [], []
    for n in ns:
        e = [_blocking_error(r[:n]) for r in runs]
        var = np.mean([x[0] ** 2 for x in e])
        errs.append(math.sqrt(var))
        # relative error of the variance mean ~ relative error of one, shrunk by sqrt(runs)
        rel = np.mean([x[1] / x[0] for x in e if x[0] > 0]) / math.sqrt(len(runs))
        errs_err.append(errs[-1] * rel if math.isfinite(rel) and rel > 0 else 0.1 * errs[-1])
    ns_a = np.array(ns)
    steps = ns_a * sample_every
    t = steps * float(seconds_per_step)
    err = np.array(errs)
    err_e = np.array(errs_err)

    ok = err > 0
    if ok.sum() < 1:
        raise ParameterError("invalid parameter series: all errors vanish")
    fix = fit_power_law(err[ok], t[ok], y_err=err_e[ok], absolute_sigma=False, fixed_exponents={0: -0.5}) \
        if ok.sum() >= 2 else None
    if fix is None:
        A, A_err = float(err[0] * math.sqrt(t[0])), float(err_e[0] * math.sqrt(t[0]))
    else:
        A, A_err = fix.prefactor, fix.prefactor_err
    expo, expo_err = math.nan, math.nan
    if ok.sum() >= 3:
        free = fit_power_law(err[ok], t[ok], y_err=err_e[ok], absolute_sigma=False)
        expo, expo_err = float(free.exponents[0]), float(free.exponents_err[0])
    return ErrorScaling(samples=ns_a, steps=steps, seconds=t, errors=err, errors_err=err_e, prefactor=float(A),
                        prefactor_err=float(A_err), exponent=expo, exponent_err=expo_err,
                        seconds_per_step=float(seconds_per_step))


def observable_series(data, name: str) -> np.ndarray:
    """The sample series of an observable of a run (OBSERVABLES)."""
    s = data.samples
    if name == "flux":
        count = s["count"]
        return (count * s["velocity_z"]).sum(axis=1) / np.maximum(count.sum(axis=1), 1.0)
    return np.asarray(s[name], dtype=float)


@dataclasses.dataclass
class Target:
    """A requested error: value, relative (fraction of |mean|) or absolute, for one name or all."""

    name: Optional[str]
    value: float
    relative: bool

    def absolute(self, mean: float) -> float:
        return self.value * abs(mean) if self.relative else self.value


def parse_targets(items) -> List[Target]:
    """``["0.1", "5%", "lift_force=0.5", "r=1%"]`` → targets (module docstring)."""
    if items is None:
        return []
    if isinstance(items, (str, int, float)):
        items = [items]
    out = []
    for item in items:
        text = str(item).strip()
        name, _, val = text.rpartition("=")
        name = name.strip() or None
        rel = val.endswith("%")
        try:
            x = float(val[:-1] if rel else val)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x > 0):
            raise ParameterError(f"invalid option --target-error {item!r}: a number > 0, optionally with % "
                                 "(relative) or NAME= (one observable), e.g. 0.01, 5%, lift_force=0.5")
        out.append(Target(name, x / 100.0 if rel else x, rel))
    return out


def _target_for(targets: List[Target], name: str) -> Optional[Target]:
    named = [t for t in targets if t.name == name]
    if named:
        return named[-1]
    general = [t for t in targets if t.name is None]
    return general[-1] if general else None


# ----------------------------------------------------------------------------------------------
# the report


@dataclasses.dataclass
class Report:
    """What :func:`make_report` wrote: figures (name → path), rows of the table, error fits."""

    out: str
    figures: Dict[str, str]
    figure_cpu: Dict[str, float]
    rows: List[Dict[str, Any]]
    fits: List[Dict[str, Any]]
    markdown: str
    csv: str
    notes: List[str] = dataclasses.field(default_factory=list)
    runs: List[Dict[str, Any]] = dataclasses.field(default_factory=list)
    #: name → the open matplotlib figure (only with ``keep_figures=True``)
    figure_objects: Dict[str, Any] = dataclasses.field(default_factory=dict)


class _Builder:
    def __init__(self, points: List[Point], out: str, targets: List[Target], discard=None, originals=None):
        from .run import Discard

        self.points = points
        self.out = out
        self.targets = targets
        self.discard = discard if discard is not None else Discard()
        self.notes: List[str] = []
        #: run path → the run as read (before --discard), for the trace figure
        self.originals = originals or {}
        self.rows: List[Dict[str, Any]] = []
        self.figures: Dict[str, str] = {}
        self.figure_cpu: Dict[str, float] = {}
        self.figure_what: Dict[str, str] = {}
        self.fits: List[Dict[str, Any]] = []
        self.prefix_rows: List[Dict[str, Any]] = []
        self.plt = pyplot()
        import matplotlib.ticker

        self.ticker = matplotlib.ticker
        self.est = {id(p): point_estimates(p) for p in points}
        self.keep_figures = False
        self.bands: Dict[Any, Any] = {}
        self.figure_objects: Dict[str, Any] = {}

    def of_kind(self, kind):
        return [p for p in self.points if p.kind == kind]

    def row(self, figure, quantity, point, value, error, spread=math.nan, error_kind="", n_runs=1, cpu=0.0,
            unit=None):
        if unit is None:
            unit = _unit_of(quantity)
        self.rows.append({"figure": figure, "quantity": quantity, "point": point, "value": float(value),
                          "error": float(error), "spread": float(spread), "error_kind": error_kind,
                          "unit": unit, "n_runs": int(n_runs), "cpu_seconds": float(cpu)})

    def est_row(self, figure, quantity, p: Point, name, scale=1.0, unit=None):
        e = self.est[id(p)].get(name)
        if e is None:
            return None
        kind = "error of the mean over runs" if e.n > 1 else "blocking error (1 run)"
        if e.n == 1 and not math.isfinite(e.error):
            kind = "none (1 run)"
        if e.kind:
            kind = e.kind
        if e.n < len(p.runs):
            # some runs have no value (e.g. b when P(r) stays above half its maximum at the wall or axis)
            kind = (f"{kind.split(' (')[0]} ({e.n} of {len(p.runs)} runs have a value; "
                    f"undefined in the others)") if e.n > 0 else f"undefined in all {len(p.runs)} runs"
        self.row(figure, quantity, p.label, e.mean * scale, abs(e.error * scale), abs(e.spread * scale), kind,
                 e.n, p.cpu_seconds, unit)
        return e

    def save(self, fig, name, what, pts):
        path = os.path.join(self.out, f"{name}.png")
        fig.savefig(path, dpi=110, bbox_inches="tight")
        if self.keep_figures:
            self.figure_objects[name] = fig
        else:
            self.plt.close(fig)
        self.figures[name] = path
        self.figure_cpu[name] = float(sum(p.cpu_seconds for p in pts))
        self.figure_what[name] = what

    # -- helpers -------------------------------------------------------------------------------

    @staticmethod
    def R(p):
        return p.scene.channel.radius

    @staticmethod
    def r_outer(p):
        return p.scene.channel.radius * (1.0 - p.scene.colloid.a_over_R)

    def run_radii(self, p):
        """Each run's radial samples as analysed (:func:`mpcflow.kde.analysed_radii`)."""
        from .kde import analysed_radii

        return [analysed_radii(d.samples["r"], self.r_outer(p)) for d in p.runs]

    def pooled_r(self, p):
        return np.concatenate(self.run_radii(p))

    @staticmethod
    def tag(p):
        s = p.scene
        t = f"Re={s.flow.reynolds:g}"
        if s.colloid is not None:
            t += f", a/R={s.colloid.a_over_R:g}"
        return t

    def headline(self):
        """The main number of each run kind that no figure reports: a free sphere's <r>/R, a box's
        temperature (the lift and the Poiseuille fit come with their figures)."""
        for p in self.of_kind("free"):
            self.est_row("free", "<r>/R", p, "mean_r_over_R")
        for p in self.of_kind("box"):
            self.est_row("box", "temperature", p, "temperature")

    # -- figures -------------------------------------------------------------------------------

    def fig02(self):

        pts = [p for p in self.of_kind("poiseuille") if "velocity" in self.est[id(p)]]
        if not pts:
            return
        plt = self.plt
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        slips = []
        for p in pts:
            e = self.est[id(p)]["velocity"]
            edges = p.runs[0].bin_edges
            R = self.R(p)
            u, err = np.asarray(e.mean, float), np.asarray(e.error, float)
            bad = ~(np.isfinite(err) & (err > 0))
            if bad.all():
                continue
            err = np.where(bad, np.nanmax(np.where(bad, np.nan, err)), err)
            g = p.runs[0].design.get("body_force")
            fit = fit_parabolic_profile(edges, u, err, body_force=g, radius=R)
            umax = fit.max_velocity
            mid = np.sqrt(fit.mean_square_radius)
            line = ax.errorbar(mid / R, u / umax, yerr=err / abs(umax), fmt="o", ms=3, label=self.tag(p))
            rr = np.linspace(0, R, 200)
            ax.plot(rr / R, fit.velocity(rr) / umax, "-", color=line[0].get_color(), lw=1)
            cpu = p.cpu_seconds
            n = len(p.runs)
            k = "fit of the run-averaged profile" if n > 1 else "fit of the blocking-error profile"
            self.row("fig02", "u_max", p.label, fit.max_velocity, fit.max_velocity_error, math.nan, k, n, cpu)
            self.row("fig02", "u_max / u_max(design)", p.label, fit.max_velocity / p.runs[0].design["max_velocity"],
                     fit.max_velocity_error / p.runs[0].design["max_velocity"], math.nan, k, n, cpu)
            if math.isfinite(fit.viscosity):
                self.row("fig02", "nu_eff", p.label, fit.viscosity, fit.viscosity_error, math.nan, k, n, cpu)
            self.row("fig02", "slip u(R)/u_max", p.label, fit.slip_fraction, fit.slip_fraction_error, math.nan,
                     k, n, cpu)
            self.row("fig02", "chi2/dof", p.label, fit.reduced_chi2, math.nan, math.nan, f"p = {fit.p_value:.3g}",
                     n, cpu)
            slips.append((p.scene.flow.reynolds, fit.slip_fraction, fit.slip_fraction_error))
        ax.set_xlabel("r / R")
        ax.set_ylabel("u_z(r) / u_max")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(bottom=0)
        legend_below(ax)
        ax.set_title("Fig. 2: Poiseuille profile and parabola fit", fontsize="small")
        if slips:
            ins = ax.inset_axes([0.62, 0.6, 0.35, 0.33])
            s = np.array(slips)
            ins.errorbar(s[:, 0], 100 * s[:, 1], yerr=100 * s[:, 2], fmt="s", ms=3)
            ins.axhline(0, color="grey", lw=0.5)
            ins.set_xlabel("Re", fontsize="x-small")
            ins.set_ylabel("slip %", fontsize="x-small")
            ins.tick_params(labelsize="x-small")
        self.save(fig, "fig02_poiseuille", "Poiseuille profile, parabola fit, wall slip", pts)

    def run_rows(self) -> List[Dict[str, Any]]:
        """One row per run: samples kept and dropped, where the analysis starts, the drift check."""
        rows = []
        for p in self.points:
            for d in p.runs:
                r = d.results_attrs
                k = int(d.attrs.get("discarded_samples", 0))
                rows.append({"point": p.label, "file": os.path.basename(d.path), "seed": int(d.attrs["seed"]),
                             "samples": int(d.attrs["samples"]) + k, "discarded_samples": k,
                             "analysis_start_step": int(d.attrs.get("analysis_start_step", d.attrs["warmup_steps"])),
                             "steps_done": int(d.attrs["steps_done"]), "observable": r.get("observable", ""),
                             "drift_z": float(r.get("drift_z", math.nan)),
                             "stationary": bool(r.get("stationary", False))})
        return rows

    def trace(self):
        """r(t)/R of every free run against the engine step; the part left out by --discard in grey."""
        pts = self.of_kind("free")
        if not pts:
            return
        plt = self.plt
        ncol = min(len(pts), 4)
        nrow = -(-len(pts) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol + 0.6, 2.4 * nrow + 0.9), squeeze=False,
                                 sharex=True, sharey=True, layout="constrained")
        for ax in axes.ravel()[len(pts):]:
            ax.set_axis_off()
        for ax, p in zip(axes.ravel(), pts):
            R = self.R(p)
            ax.set_title(f"{self.tag(p)}, {len(p.runs)} run(s)", fontsize="x-small")
            for i, d in enumerate(p.runs):
                full = self.originals.get(d.path, d)
                step = np.asarray(full.samples["step"], float)
                r = np.asarray(full.samples["r"], float) / R
                k = int(d.attrs.get("discarded_samples", 0))
                start_r = d.colloid.get("start_r")
                if start_r is not None and step.size:
                    # the release point (step 0); the warm-up is never part of the analysis
                    ax.plot([0.0, step[0]], [start_r / R, r[0]], ":", lw=0.7, color="0.6")
                line = ax.plot(step[k:], r[k:], "-", lw=0.7)[0]
                if k:
                    ax.plot(step[:k + 1], r[:k + 1], "-", lw=0.7, color="0.7")
                    ax.axvline(d.attrs["analysis_start_step"], color=line.get_color(), lw=0.5, ls=":")
            ax.set_ylim(0, 1)
            ax.tick_params(labelsize="x-small")
            ax.xaxis.set_major_locator(self.ticker.MaxNLocator(4))
            ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0), useMathText=True)
        for ax in axes[-1]:
            ax.set_xlabel("engine step (0 = release)", fontsize="small")
        for ax in axes[:, 0]:
            ax.set_ylabel("r / R", fontsize="small")
        what = f"grey: discarded, {self.discard.describe()}" if self.discard.mode != "none" else \
            "all samples after the warm-up used (mpcflow report --discard to drop an initial drift)"
        width = int(14 * fig.get_figwidth())  # characters of small text that fit the figure
        fig.suptitle(textwrap.fill(f"Radial position of the free sphere, one line per run; {what}", width),
                     fontsize="small")
        self.save(fig, "trace_r", "r(t) of every free run, the discarded start in grey", pts)

    def _most_sampled_free(self):
        pts = self.of_kind("free")
        return max(pts, key=lambda p: sum(d.samples["r"].size for d in p.runs)) if pts else None

    def fig04(self):
        from . import kde

        p = self._most_sampled_free()
        if p is None:
            return
        r = self.pooled_r(p)
        if r.size < 16 or np.ptp(r) == 0:
            return
        R, ro = self.R(p), self.r_outer(p)
        plt = self.plt
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        bins = int(np.clip(np.sqrt(r.size), 8, 60))
        h = kde.radial_histogram(r, ro, bins=bins)
        # the samples of a run are correlated: multinomial errors would be too small by about
        # sqrt(2 tau_int); use batch means over blocks of 2 tau_int (or inflate, with too few blocks)
        series = self.run_radii(p)
        err, how = _histogram_errors(series, h, ro)
        block = _block_length(series)
        n_eff = r.size / block
        area = math.pi * (h.edges[1:] ** 2 - h.edges[:-1] ** 2)
        full = h.counts > 0
        ax.errorbar(h.centres[full] / R, h.P[full] * R**2, yerr=err[full] * R**2, fmt="s", ms=3, color="grey",
                    label=f"histogram, {bins} bins (error: {how})")
        P = kde.radial_kde(r, ro)
        ax.plot(P.r / R, P.P * R**2, "-", label=f"weighted KDE, h/R = {P.bandwidth / R:.3g}")
        top = 1.25 * float(np.max(np.r_[h.P[full] + err[full], P.P]) * R**2)
        if (~full).any():
            # an empty bin has no spread to measure: its 68 % upper limit, -ln(0.32) = 1.14 expected
            # counts among N_eff = N / (2 tau_int) independent samples (arrows; clipped at the top)
            upper = np.minimum(1.14 / (n_eff * area[~full]) * R**2, 0.9 * top)
            ax.errorbar(h.centres[~full] / R, upper, yerr=0.06 * top, uplims=True, fmt="none", ecolor="0.4",
                        color="0.4", lw=0.8, label=f"empty bin: 68 % upper limit for N_eff = {n_eff:.0f} "
                                                  "independent samples (arrows; clipped at the top)")
        ax.set_xlabel("r / R")
        ax.set_ylabel("P(r) R²")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, top)
        legend_below(ax)
        ax.set_title(f"Fig. 4: histogram vs KDE ({self.tag(p)}, {r.size} samples)", fontsize="small")
        self.row("fig04", "KDE bandwidth h/R", p.label, P.bandwidth / R, math.nan, math.nan,
                 "Sheather-Jones (weighted)", len(p.runs), p.cpu_seconds)
        self.save(fig, "fig04_histogram", "histogram vs weighted KDE of r", [p])

    def fig06_07(self):
        from . import kde

        pts = [p for p in self.of_kind("free") if self.pooled_r(p).size >= 16]
        if not pts:
            return
        plt = self.plt
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        for p in pts:
            r = self.pooled_r(p)
            if np.ptp(r) == 0:
                continue
            P = kde.radial_kde(r, self.r_outer(p))
            R = self.R(p)
            lo, hi, block, blocks = self._kde_band(p, P)
            line = ax.plot(P.r / R, P.P * R**2, "-", label=f"{self.tag(p)}: KDE of {r.size} samples, "
                                                           f"h/R = {P.bandwidth / R:.3g}")[0]
            few = " (fewer than 8 blocks: too narrow)" if blocks < 8 else ""
            ax.fill_between(P.r / R, lo * R**2, hi * R**2, color=line.get_color(), alpha=0.25, lw=0,
                            label=f"68 % band: block bootstrap, {blocks} blocks of 2τ_int = {block} samples{few}")
            for q, name in (("r_max/R", "r_max_over_R"), ("b/R", "b_over_R")):
                self.est_row("fig06/07", q, p, name)
        ax.set_xlabel("r / R")
        ax.set_ylabel("P(r) R²")
        ax.set_xlim(0, 1)
        ax.set_ylim(bottom=0)
        legend_below(ax)
        ax.set_title("Figs. 5-6: radial distribution P(r) of the free sphere", fontsize="small")
        self.save(fig, "fig06_P_of_r", "P(r) of every free point", pts)
        if len(pts) < 2:
            self.notes.append(f"fig07 (r_max and b against a/R and Re) needs at least 2 free points (scenes that "
                              f"differ in a/R or Re); there is {len(pts)}")
            return
        data = []
        for p in pts:
            e = self.est[id(p)]
            rm, b = e.get("r_max_over_R"), e.get("b_over_R")
            # a point stays when one of the two is defined (b is undefined when P(r) stays above half
            # its maximum at the axis or the wall; r_max is still meaningful)
            if rm is None or b is None or not (math.isfinite(rm.mean) or math.isfinite(b.mean)):
                continue
            data.append((p.scene.flow.reynolds, p.scene.colloid.a_over_R, rm.mean, rm.error, b.mean, b.error))
        if len(data) < 2:
            self.notes.append("fig07 needs r_max and b of at least 2 free points; the KDE peak was found for "
                              f"{len(data)}")
            return
        d = np.array(data, dtype=float)
        fit = self._fit_b(d, pts)
        fig, axes = plt.subplots(2, 2, figsize=(8, 6), sharey="row")
        for col, (xi, gi, xl, gl) in enumerate(((1, 0, "a/R", "Re"), (0, 1, "Re", "a/R"))):
            for gv in np.unique(d[:, gi]):
                sel = d[d[:, gi] == gv]
                sel = sel[np.argsort(sel[:, xi])]
                for row, (vi, ei, yl) in enumerate(((2, 3, "r_max / R"), (4, 5, "b / R"))):
                    yerr = np.where(np.isfinite(sel[:, ei]), sel[:, ei], 0)
                    axes[row, col].errorbar(sel[:, xi], sel[:, vi], yerr=yerr, fmt="o-", ms=3,
                                            label=f"{gl} = {gv:g}")
                    axes[row, col].set_ylabel(yl)
                if fit is not None and sel.shape[0]:
                    # the fitted law b/R = A (a/R)^alpha Re^beta along this curve (dashed)
                    xs = np.linspace(sel[:, xi].min(), sel[:, xi].max(), 50) if sel.shape[0] > 1 else sel[:, xi]
                    ar, re_ = (xs, np.full_like(xs, gv)) if xi == 1 else (np.full_like(xs, gv), xs)
                    axes[1, col].plot(xs, fit.predict(ar, re_), "--", lw=0.8, color="grey")
            axes[1, col].set_xlabel(xl)
            # the legend of each column under its lower panel, covering no data
            handles, labels = axes[0, col].get_legend_handles_labels()
            if handles:
                axes[1, col].legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False,
                                    fontsize="x-small")
        no_err = int(np.sum(~np.all(np.isfinite(d[:, [3, 5]]), axis=1)))
        if no_err:
            self.notes.append(f"fig07: {no_err} of {d.shape[0]} points have no error bar on r_max or b: the error "
                              "is the spread over independent runs, and fewer than 2 of their runs have a value "
                              "(run more: --runs N; b is undefined in a run whose P(r) stays above half its "
                              "maximum at the axis or the wall)")
        law = "" if fit is None else (f"; dashed: b/R = {fit.prefactor:.3g} (a/R)^{fit.exponents[0]:.2f} "
                                      f"Re^{fit.exponents[1]:.2f}")
        fig.suptitle(f"Fig. 7: peak position r_max and width b (FWHM), ± error of the mean over runs{law}",
                     fontsize="small")
        self._fit_rmax(d, pts)
        self.save(fig, "fig07_peak", "r_max and b against a/R and Re", pts)

    def _kde_band(self, p, P, n_boot: int = 100):
        """Pointwise 16-84 % band of the KDE `P` of point `p`: moving-block bootstrap of each run's
        correlated r series (blocks of 2 tau_int, :func:`_block_length`), bandwidth kept fixed.
        Returns (lower, upper, block length, number of independent blocks)."""
        from . import kde

        key = (id(p), P.bandwidth)
        if key in self.bands:  # fig06 and fig12 draw the same point's band
            return self.bands[key]
        ro = self.r_outer(p)
        series = self.run_radii(p)
        total = sum(x.size for x in series)
        block = _block_length(series)
        lo, hi, used = kde.radial_kde_band(series, ro, P.bandwidth, block, P.r, n_boot=n_boot, seed=0)
        if not used:
            return P.P, P.P, block, 0
        self.bands[key] = (lo, hi, block, total // block)
        return self.bands[key]

    def _fit_b(self, d, pts):

        ok = np.isfinite(d[:, 4]) & (d[:, 4] > 0) & (d[:, 0] > 0)
        d = d[ok]
        # a weighted fit on the points that have an error, if they still span 2 x 2 values; else unweighted
        has_err = np.isfinite(d[:, 5]) & (d[:, 5] > 0)
        left_out = 0
        if 0 < has_err.sum() < d.shape[0]:
            w = d[has_err]
            if w.shape[0] >= 3 and np.unique(w[:, 0]).size >= 2 and np.unique(w[:, 1]).size >= 2:
                left_out = int(d.shape[0] - w.shape[0])
                d = w
        n_re, n_a = np.unique(d[:, 0]).size, np.unique(d[:, 1]).size
        err = d[:, 5] if d.shape[0] and np.all(np.isfinite(d[:, 5]) & (d[:, 5] > 0)) else None
        need = 3 if err is not None else 4
        if d.shape[0] < need or n_re < 2 or n_a < 2:
            why = "3 parameters; with errors of the points" if err is not None else \
                "3 parameters and one degree of freedom for the error, as the points have no errors (1 run each)"
            self.notes.append(
                f"fig07: no fit of b/R = A (a/R)^alpha Re^beta: it needs at least {need} free points ({why}) "
                f"with at least 2 values of a/R and 2 of Re (Re > 0); there are {d.shape[0]} point(s) with "
                f"{n_a} value(s) of a/R and {n_re} of Re")
            return None
        try:
            f = fit_power_law(d[:, 4], d[:, 1], d[:, 0], y_err=err, absolute_sigma=err is not None)
        except ValueError as e:
            self.notes.append(f"fig07: the fit of b/R failed: {e}")
            return None
        red = f.chi2 / f.dof if f.dof > 0 else math.nan
        scale = math.sqrt(red) if err is not None and math.isfinite(red) and red > 1 else 1.0
        if scale > 1:
            # the points scatter more than their errors say (PDG practice: inflate by sqrt(chi2/dof))
            f.prefactor_err *= scale
            f.exponents_err = f.exponents_err * scale
        cpu = sum(p.cpu_seconds for p in pts)
        self.row("fig07", "b/R = A (a/R)^alpha Re^beta: A", "fit", f.prefactor, f.prefactor_err, math.nan,
                 "fit (paper: 7.84)", sum(len(p.runs) for p in pts), cpu)
        self.row("fig07", "alpha", "fit", f.exponents[0], f.exponents_err[0], math.nan, "fit (paper: -1.75)",
                 sum(len(p.runs) for p in pts), cpu)
        self.row("fig07", "beta", "fit", f.exponents[1], f.exponents_err[1], math.nan, "fit (paper: -0.92)",
                 sum(len(p.runs) for p in pts), cpu)
        kind = f"{d.shape[0]} points, {f.dof} dof; " + (
            "unweighted, error from the scatter (the points have no errors)" if err is None else
            f"weighted by the points' errors{'; errors scaled by sqrt(chi2/dof)' if scale > 1 else ''}") + (
            f"; {left_out} point(s) without an error left out" if left_out else "")
        self.row("fig07", "b/R fit: chi2/dof", "fit", red if err is not None else math.nan, math.nan, math.nan,
                 kind, sum(len(p.runs) for p in pts), cpu)
        return f

    def _fit_rmax(self, d, pts):
        """r_max/R = c0 + c1 a/R per Re (weighted least squares; the paper: about linear in a/R)."""
        cpu = sum(p.cpu_seconds for p in pts)
        for re_ in np.unique(d[:, 0]):
            sel = d[(d[:, 0] == re_) & np.isfinite(d[:, 2])]
            if np.unique(sel[:, 1]).size < 2:
                continue
            err = sel[:, 3]
            weighted = bool(np.all(np.isfinite(err) & (err > 0)))
            w = 1.0 / err**2 if weighted else np.ones(sel.shape[0])
            X = np.column_stack([np.ones(sel.shape[0]), sel[:, 1]])
            cov = np.linalg.inv(X.T @ (w[:, None] * X))
            c = cov @ (X.T @ (w * sel[:, 2]))
            dof = sel.shape[0] - 2
            chi2 = float(np.sum(w * (sel[:, 2] - X @ c) ** 2))
            if not weighted:
                cov = cov * (chi2 / dof) if dof > 0 else np.full((2, 2), math.nan)
            kind = ("weighted least squares, errors from the points" if weighted
                    else "unweighted least squares" + ("" if dof > 0 else " through 2 points: no error"))
            self.row("fig07", "r_max/R = c0 + c1 a/R: c1 (slope)", f"Re={re_:g}", c[1], math.sqrt(cov[1, 1]),
                     math.nan, kind, sum(len(p.runs) for p in pts), cpu)
            self.row("fig07", "r_max/R = c0 + c1 a/R: c0", f"Re={re_:g}", c[0], math.sqrt(cov[0, 0]),
                     math.nan, kind, sum(len(p.runs) for p in pts), cpu)

    def fig08(self):
        from . import kde

        p = self._most_sampled_free()
        if p is None:
            return
        R, ro = self.R(p), self.r_outer(p)
        r = np.concatenate([np.asarray(d.samples["r"], float) for d in p.runs])
        vz = np.concatenate([np.asarray(d.samples["velocity"], float)[:, 2] for d in p.runs])
        keep = r > 0
        r, vz = np.clip(r[keep], None, ro), vz[keep]
        if r.size < 16 or np.ptp(r) == 0 or np.ptp(vz) == 0:
            return
        umax = p.runs[0].design.get("max_velocity", 1.0) or 1.0
        J = kde.joint_radial_velocity_kde(r, vz, ro, n_r=128, n_v=128)
        cm = kde.conditional_mean_kde(r, vz, ro, n_r=128)
        plt = self.plt
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        im = ax.pcolormesh(J.r / R, J.v / umax, (J.P * R**2 * umax).T, shading="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label="P(r, v_z) R² u_max  (∫∫ P 2πr dr dv_z = 1)")
        # the conditional mean only where there are samples: inside the sampled range of r and where
        # the kernel holds at least 10 samples; its error (delta method for independent samples)
        # times sqrt(2 tau_int) of v_z, as the samples are correlated

        tau = max(autocorrelation_time(vz).tau_int, 0.5) if vz.size >= 16 else 0.5
        inflate = math.sqrt(2.0 * tau)
        where = (cm.r >= r.min()) & (cm.r <= r.max()) & (cm.n_local >= 10) & np.isfinite(cm.mean)
        m, e = np.where(where, cm.mean, np.nan), np.where(where, cm.err * inflate, np.nan)
        ax.fill_between(cm.r / R, (m - e) / umax, (m + e) / umax, color="white", alpha=0.35, lw=0,
                        label=f"± error (delta method × √(2τ_int) = ×{inflate:.1f})")
        ax.plot(cm.r / R, m / umax, "w-", lw=1.2, label="conditional mean v̄_z(r), where sampled")
        rr = np.linspace(0, ro, 100)
        ax.plot(rr / R, 1 - (rr / R) ** 2, "r--", lw=1, label="flow u(r) = u_max (1 − r²/R²) (design)")
        ax.set_xlabel("r / R")
        ax.set_ylabel("v_z / u_max")
        legend_below(ax, frameon=True, facecolor="0.3", edgecolor="0.3", labelcolor="white")
        ax.set_title(f"Fig. 8: joint P(r, v_z) ({self.tag(p)}, {r.size} samples)", fontsize="small")
        self.save(fig, "fig08_joint", "joint P(r, v_z) and its conditional mean", [p])

    def _lift_curves(self):
        """Constrained points grouped into curves: key (everything but r_over_R) → sorted points."""
        curves: Dict[str, List[Point]] = {}
        for p in self.of_kind("constrained"):
            flat = {k: v for k, v in p.scene.flat().items()
                    if k not in ("name", "description", "run.seed", "colloid.r_over_R") and not k.startswith("output.")}
            curves.setdefault(json.dumps(flat, sort_keys=True), []).append(p)
        for k in curves:
            curves[k].sort(key=lambda p: p.scene.colloid.r_over_R)
        return curves

    def fig09_11(self):
        curves = self._lift_curves()
        if not curves:
            return
        plt = self.plt
        pts = self.of_kind("constrained")
        figs = {name: plt.subplots(figsize=(5.2, 3.8)) for name in ("fig09", "fig10", "fig11")}
        for key, cps in curves.items():
            x = np.array([p.scene.colloid.r_over_R for p in cps])
            tag = self.tag(cps[0])
            re_ = cps[0].scene.flow.reynolds
            f = [self.est_row("fig09", "f_lift/(rho nu^2)", p, "lift_force_scaled") for p in cps]
            y = np.array([e.mean for e in f])
            ye = np.array([e.error if math.isfinite(e.error) else 0.0 for e in f])
            figs["fig09"][1].errorbar(x, y, yerr=ye, fmt="o-", ms=3, label=tag)
            if re_ > 0:
                figs["fig10"][1].errorbar(x, y / re_**2, yerr=ye / re_**2, fmt="o-", ms=3, label=tag)
            a = [self.est_row("fig11", "v_z/u(r)", p, "axial_velocity_ratio") for p in cps]
            figs["fig11"][1].errorbar(x, [e.mean for e in a],
                                      yerr=[e.error if math.isfinite(e.error) else 0 for e in a],
                                      fmt="o-", ms=3, label=tag)
            # the stable equilibrium r_eq: the first + → − crossing, with f(0) = 0 ± 0 by the rotational
            # symmetry (the measured f(0) is the check), as in the reproduction report
            fs, es = np.where(x == 0, 0.0, y), np.where(x == 0, 0.0, ye)
            crossing = zero_crossing(x, fs, es)
            if crossing is not None:
                err, share = resampled_crossing(x, fs, es)
                self.row("fig09", "r_eq/R (f_lift = 0)", tag, crossing[0], err, math.nan,
                         f"linear interpolation; σ from the lifts drawn within their errors ({100 * share:.0f} % "
                         "of the draws cross)", min(len(p.runs) for p in cps), sum(p.cpu_seconds for p in cps))
        labels = {"fig09": ("f_lift / (ρν²)", "Fig. 9: lift force", "fig09_lift", "lift force against r"),
                  "fig10": ("f_lift / (ρν² Re²)", "Fig. 10: lift force over Re²", "fig10_lift_re2",
                            "lift force scaled by Re²"),
                  "fig11": ("v̄_z / u(r)", "Fig. 11: axial velocity of the held sphere", "fig11_axial",
                            "axial velocity over the local flow")}
        for name, (fig, ax) in figs.items():
            yl, title, fname, what = labels[name]
            if not ax.lines and not ax.collections:
                plt.close(fig)
                continue
            ax.axhline(0 if name != "fig11" else 1, color="grey", lw=0.5)
            ax.set_xlabel("r / R")
            ax.set_ylabel(yl)
            legend_below(ax)
            ax.set_title(title, fontsize="small")
            self.save(fig, fname, what, pts)

    def fig12(self):
        from . import boltzmann

        free = self.of_kind("free")
        if not free:
            return
        dists, sims, labels, used = [], [], [], []
        for key, cps in self._lift_curves().items():
            flat = json.loads(key)
            match = [p for p in free if all(p.scene.flat().get(k) == v for k, v in flat.items()
                                            if k.split(".")[0] in ("fluid", "channel", "flow")
                                            or k == "colloid.a_over_R")]
            if not match or len(cps) < 2:
                continue
            fp = match[0]
            R = self.R(cps[0])
            rk = np.array([p.scene.colloid.r_over_R * R for p in cps])
            fk = np.array([self.est[id(p)]["lift_force"].mean for p in cps])
            sk = np.array([self.est[id(p)]["lift_force"].error for p in cps])
            sk = np.where(np.isfinite(sk), sk, 0.0)
            if rk[0] > 0:
                rk, fk, sk = np.r_[0.0, rk], np.r_[0.0, fk], np.r_[0.0, sk]
            ro = self.r_outer(fp)
            # f(0) = 0 by the rotational symmetry
            table = boltzmann.LiftForceTable(rk, fk, sk).with_zero_axis_force()
            try:
                dist = boltzmann.boltzmann_distribution(table, kBT=1.0, r_wall=ro)
            except (ValueError, ArithmeticError):
                continue
            series = self.run_radii(fp)
            r = np.concatenate(series)
            # the samples are correlated: moving blocks of 2 tau_int for the bootstrap, and the noise
            # level from model runs as many, as long and as correlated as the free runs; the lift-force
            # errors are propagated into the model
            block = _block_length(series)
            tau = mean_autocorrelation_time(series)
            lengths = [x.size for x in series]
            model_runs = math.isfinite(tau) and min(lengths) >= 8
            cmp_ = boltzmann.compare_with_samples(dist, r, n_bootstrap=50, block_size=block,
                                                  propagate_force_errors=True, rng=0,
                                                  tau_int=tau if model_runs else None,
                                                  run_lengths=lengths if model_runs else None)
            cpu = fp.cpu_seconds + sum(p.cpu_seconds for p in cps)
            tag = self.tag(fp)
            noise = (f"model runs of tau_int {cmp_.tau_model:.1f} samples" if model_runs else
                     f"multinomial of {cmp_.n_effective:.0f} draws")
            self.row("fig12", "L1 distance Boltzmann vs simulated", tag, cmp_.l1, cmp_.l1_error, math.nan,
                     f"block bootstrap ({block} samples = 2 tau_int, lift-force errors propagated); noise "
                     f"alone ({noise}) below {cmp_.threshold():.3f} in 95 %, p = {cmp_.p_value():.2f}, no "
                     f"focusing told in {100 * cmp_.power():.0f} %: {cmp_.verdict()}", len(fp.runs), cpu)
            unc = boltzmann.boltzmann_uncertainty(table, kBT=1.0, r_wall=ro,
                                                  n_samples=100, rng=0)
            self.row("fig12", "Boltzmann r_max/R", tag, dist.r_max / R, unc.r_max_error / R, math.nan,
                     f"from the lift force at {len(cps)} positions (kBT = 1); error: the lift-force errors "
                     f"propagated (100 perturbed tables)", sum(len(p.runs) for p in cps), cpu)
            dists.append((dist, unc, fp))
            sims.append(r)
            labels.append(tag)
            used += [fp] + cps
        if not dists:
            return
        from . import kde

        fig, ax = self.plt.subplots(figsize=(5.2, 3.8))
        for k, ((dist, unc, fp), r, tag) in enumerate(zip(dists, sims, labels)):
            R = self.R(fp)
            line = ax.plot(unc.r_eval / R, unc.pdf * R**2, "-",
                           label=f"{tag}: Boltzmann from the lift (band: lift errors propagated)")[0]
            c = line.get_color()
            ax.fill_between(unc.r_eval / R, (unc.pdf - unc.pdf_error) * R**2, (unc.pdf + unc.pdf_error) * R**2,
                            color=c, alpha=0.2, lw=0)
            nodes = dist.lift.table.r
            ax.plot(nodes / R, dist.pdf(nodes) * R**2, "o", color=c, ms=4, label="radii of the held-sphere runs" if k == 0 else None)
            P = kde.radial_kde(r, self.r_outer(fp))
            lo, hi, block, blocks = self._kde_band(fp, P)
            ax.plot(P.r / R, P.P * R**2, "--", color=c,
                    label=f"{tag}: free sphere, KDE of {r.size} samples (band: block bootstrap, {blocks} blocks)")
            ax.fill_between(P.r / R, lo * R**2, hi * R**2, color=c, alpha=0.12, lw=0, hatch="///")
        ax.set_xlabel("r / R")
        ax.set_ylabel("P(r) R²")
        ax.set_xlim(0, 1)
        ax.set_ylim(bottom=0)
        ax.set_title("Fig. 12: Boltzmann P(r) of the lift (solid) vs the free sphere (dashed)",
                     fontsize="small")
        legend_below(ax)
        self.save(fig, "fig12_boltzmann", "Boltzmann P(r) from the lift force vs simulated P(r)", used)

    # -- error against time -------------------------------------------------------------------

    def error_time(self):
        plt = self.plt
        curves = []
        for p in self.points:
            for name in OBSERVABLES.get(p.kind, ()):
                series = [observable_series(d, name) for d in p.runs]
                every = p.scene.run.sample_every
                steps = np.array([float(d.attrs["steps_done"]) for d in p.runs])
                if np.any(steps <= 0):
                    continue
                wall = float(np.mean([d.attrs["wall_seconds"] for d in p.runs] / steps))
                cpu = float(np.mean([d.attrs["cpu_seconds"] for d in p.runs] / steps))
                try:
                    sw = error_vs_time(series, every, max(wall, 1e-12))
                except ParameterError:
                    continue
                mean = float(np.mean(np.concatenate(series)))
                # steps before the first analysed sample: the warm-up plus what --discard dropped
                warm = float(np.mean([d.attrs.get("analysis_start_step", d.attrs["warmup_steps"]) for d in p.runs]))
                for i in range(sw.samples.size):
                    self.prefix_rows.append({"point": p.label, "observable": name, "samples": int(sw.samples[i]),
                                             "steps": int(sw.steps[i]), "wall_seconds": float(sw.seconds[i]),
                                             "cpu_seconds": float(sw.steps[i] * cpu), "error": float(sw.errors[i])})
                t = _target_for(self.targets, name)
                fit = {"point": p.label, "observable": name, "mean": mean, "error_now": float(sw.errors[0]),
                       "A_wall": sw.prefactor, "A_wall_error": sw.prefactor_err, "exponent": sw.exponent,
                       "exponent_error": sw.exponent_err, "warmup_wall_seconds": warm * wall,
                       "target": math.nan, "steps_to_target": math.nan, "wall_seconds_to_target": math.nan,
                       "cpu_seconds_to_target": math.nan,
                       "note": _regime_note(sw)}
                if t is not None:
                    target = t.absolute(mean)
                    if target > 0:
                        secs = sw.time_to(target)
                        fit.update(target=target, steps_to_target=sw.steps_to(target), wall_seconds_to_target=secs,
                                   cpu_seconds_to_target=sw.steps_to(target) * cpu)
                self.fits.append(fit)
                curves.append((p, name, sw, fit))
        if not curves:
            return
        names = sorted({c[1] for c in curves})
        fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 3.8), squeeze=False)
        any_target = False
        for ax, name in zip(axes[0], names):
            for p, n, sw, fit in curves:
                if n != name:
                    continue
                # r is shown in units of R; the other observables in MPCD units
                scale = 1.0 / self.R(p) if name == "r" else 1.0
                ok = fit["note"] == "ok"
                line = ax.errorbar(sw.seconds, sw.errors * scale, yerr=sw.errors_err * scale, fmt="o", ms=3,
                                   label=f"{p.label}: blocking error of prefixes")
                color = line[0].get_color()
                t_end = fit["wall_seconds_to_target"] if math.isfinite(fit["wall_seconds_to_target"]) else 0
                tt = np.geomspace(sw.seconds.min(), max(sw.seconds.max(), t_end), 50)
                expo = (f"free exponent {sw.exponent:+.2f} ± {sw.exponent_err:.2f}"
                        if math.isfinite(sw.exponent) else "exponent not checked")
                ax.plot(tt, sw.prefactor * scale / np.sqrt(tt), "-" if ok else "--", lw=1, color=color,
                        label=f"fit σ = A t^-½, A = {sw.prefactor * scale:.3g} s^½ ({expo}"
                              + ("" if ok else ": not yet ∝ t^-½, unreliable") + ")")
                if math.isfinite(fit["target"]):
                    any_target = True
                    ax.plot([fit["wall_seconds_to_target"]], [fit["target"] * scale], "*", ms=9, color=color,
                            label=f"target {fit['target'] * scale:.3g} after {fit['wall_seconds_to_target']:.3g} s")
            ax.set_xscale("log")
            ax.set_yscale("log")
            for axis in (ax.xaxis, ax.yaxis):
                # labels at 1, 2, 5 × 10^k, so that an axis spanning less than a decade has some
                axis.set_major_locator(self.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
                axis.set_major_formatter(self.ticker.FuncFormatter(lambda v, _: f"{v:.3g}"))
                axis.set_minor_formatter(self.ticker.NullFormatter())
            unit = "R" if name == "r" else OBSERVABLE_UNITS.get(name, "")
            ax.set_xlabel("sampled wall time of one run [s]")
            ax.set_ylabel(f"standard error of {OBSERVABLE_NAMES.get(name, name)} [{unit}]")
            legend_below(ax, fontsize="x-small")
        fig.suptitle("Error against run time: blocking errors of prefixes and σ = A t^(-1/2)"
                     + (" (★: the target)" if any_target else ""), fontsize="small")
        self.save(fig, "error_vs_time", "standard error against sampled time, sigma ~ t^-1/2", self.points)

    # -- writing -------------------------------------------------------------------------------

    def write_tables(self):
        path = os.path.join(self.out, "table.csv")
        cols = ["figure", "quantity", "point", "value", "error", "unit", "spread", "error_kind", "n_runs",
                "cpu_seconds"]
        _write_csv(path, cols, self.rows)
        _write_csv(os.path.join(self.out, "error_vs_time.csv"),
                   ["point", "observable", "samples", "steps", "wall_seconds", "cpu_seconds", "error"],
                   self.prefix_rows)
        fit_cols = ["point", "observable", "mean", "error_now", "A_wall", "A_wall_error", "exponent",
                    "exponent_error", "warmup_wall_seconds", "target", "steps_to_target",
                    "wall_seconds_to_target", "cpu_seconds_to_target", "note"]
        _write_csv(os.path.join(self.out, "error_fits.csv"), fit_cols, self.fits)
        runs = self.run_rows()
        run_cols = ["point", "file", "seed", "samples", "discarded_samples", "analysis_start_step", "steps_done",
                    "observable", "drift_z", "stationary"]
        _write_csv(os.path.join(self.out, "runs.csv"), run_cols, runs)
        drifting = [r for r in runs if not r["stationary"] and math.isfinite(r["drift_z"])]
        if drifting:
            self.notes.append(
                f"{len(drifting)} of {len(runs)} runs fail the drift check (the means of the second and first "
                f"halves of the analysed samples differ by 3 sigma or more: "
                + ", ".join(f"{r['file']} {r['drift_z']:+.1f}" for r in drifting[:6])
                + (", ..." if len(drifting) > 6 else "") + "); their start may not be stationary: drop it with "
                "--discard STEPS|X%|auto, or run longer")
        lines = ["# mpcflow report", "",
                 f"{sum(len(p.runs) for p in self.points)} complete runs in {len(self.points)} points; "
                 f"{sum(p.cpu_seconds for p in self.points):.1f} s CPU in total. Discarded at the start of each "
                 f"run: {self.discard.describe()}.", ""]
        if self.notes:
            lines += ["## Notes", ""] + [f"- {n}" for n in self.notes] + [""]
        lines += ["## Figures", "", "| figure | content | CPU s of its inputs |", "|---|---|---|"]
        for name, fpath in self.figures.items():
            lines.append(f"| [{name}]({os.path.basename(fpath)}) | {self.figure_what[name]} | "
                         f"{self.figure_cpu[name]:.1f} |")
        lines += ["", "## Numbers", "", "Units: R = channel radius; MPCD units m = kBT = lc = 1 (l, t) otherwise.", "",
                  "| figure | quantity | point | value | error | unit | error kind | runs | CPU s |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in self.rows:
            lines.append(f"| {r['figure']} | {r['quantity']} | {r['point']} | {_g(r['value'])} | {_g(r['error'])} | "
                         f"{r['unit']} | {r['error_kind']} | {r['n_runs']} | {r['cpu_seconds']:.1f} |")
        lines += ["", "## Error against run time", "",
                  "σ(t) = A t^(−1/2) fitted to blocking errors of prefixes (t = sampled wall time of one run); "
                  "free exponent as a check; time to target t* = (A/σ*)² (plus the warm-up).", "",
                  "| point | observable [unit] | mean | error now | A [unit s^½] | exponent | target | steps | wall s | "
                  "CPU s | note |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for f in self.fits:
            lines.append(f"| {f['point']} | {f['observable']} [{OBSERVABLE_UNITS.get(f['observable'], '')}] | "
                         f"{_g(f['mean'])} | {_g(f['error_now'])} | "
                         f"{_g(f['A_wall'])} ± {_g(f['A_wall_error'])} | {_g(f['exponent'])} ± {_g(f['exponent_error'])} | "
                         f"{_g(f['target'])} | {_g(f['steps_to_target'])} | {_g(f['wall_seconds_to_target'])} | "
                         f"{_g(f['cpu_seconds_to_target'])} | {f['note']} |")
        lines += ["", "## Runs", "",
                  "Samples analysed per run (`runs.csv`): the analysis starts at `start step` (the warm-up plus "
                  "what `--discard` dropped); drift z = (mean of the second half − mean of the first half) / "
                  "error, of the analysed samples.", "",
                  "| point | file | seed | samples | discarded | start step | steps | drift z | stationary |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in runs:
            lines.append(f"| {r['point']} | {r['file']} | {r['seed']} | {r['samples']} | {r['discarded_samples']} | "
                         f"{r['analysis_start_step']} | {r['steps_done']} | {_g(r['drift_z'])} | "
                         f"{'yes' if r['stationary'] else 'NO'} |")
        md = os.path.join(self.out, "report.md")
        with open(md, "w", encoding="utf-8") as fh:
            fh.write("\n".join(lines) + "\n")
        return md, path


def _block_length(series) -> int:
    """The bootstrap block of a free point's runs (their analysed r series): 2 τ_int with the mean
    τ_int over the runs, at most a quarter of the samples (:func:`mpcflow.stats.block_length`)."""
    return block_length(mean_autocorrelation_time(series), sum(np.asarray(x).size for x in series))


def _histogram_errors(series, hist, r_outer, min_batches: int = 8):
    """Errors of a radial histogram of correlated runs: batch means (blocks of L = ceil(2 τ_int)
    samples within each run, τ_int of r the mean over the runs, :func:`mpcflow.stats.mean_autocorrelation_time`,
    as the band and the tests of the reproduction use it; error = spread of the blocks' histograms /
    √blocks) with at least `min_batches` blocks, else the multinomial error times √(2 τ_int).
    Returns (errors of hist.P, a short description)."""

    edges = hist.edges
    area = math.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    runs = [x for x in series if x.size >= 16 and np.ptp(x) > 0]
    tau = max(mean_autocorrelation_time(runs), 0.5) if runs else math.nan
    L = block_length(tau)
    batches = []
    for x in runs:
        for b in range(x.size // L):
            seg = x[b * L:(b + 1) * L]
            counts, _ = np.histogram(seg, bins=edges)
            batches.append(counts / seg.size / area)
    if len(batches) >= min_batches:
        Pb = np.asarray(batches)
        return Pb.std(axis=0, ddof=1) / math.sqrt(len(batches)), f"batch means, {len(batches)} blocks of 2τ_int"
    g = 2.0 * tau if math.isfinite(tau) else 1.0
    return hist.P_err * math.sqrt(max(g, 1.0)), f"multinomial × √(2τ_int) = ×{math.sqrt(max(g, 1.0)):.1f}"


def _regime_note(sw: ErrorScaling) -> str:
    """"ok" if the free exponent agrees with −1/2 (:func:`mpcflow.stats.in_inverse_sqrt_regime`), else a
    warning."""
    if not math.isfinite(sw.exponent):
        return "too few prefixes to check the exponent"
    if in_inverse_sqrt_regime(sw.exponent, sw.exponent_err):
        return "ok"
    return "NOT in the t^-1/2 regime (correlation time not resolved or not stationary): prediction unreliable"


def _g(x):
    if isinstance(x, float) and not math.isfinite(x):
        return "–"
    return f"{x:.4g}"


def _write_csv(path, cols, rows):
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def _expand_inputs(inputs) -> List[str]:
    """Run files from files, folders and summary files."""
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    inputs = [os.fspath(i) for i in inputs]
    if not inputs:
        raise ParameterError("invalid input DIR_OR_FILES: give at least one run file or folder")
    files = []
    for i in inputs:
        if os.path.isfile(i):
            try:
                with _h5open(i) as f:
                    fmt = f.attrs.get("format")
                    fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
                    listed = [json.loads(g.attrs["files"]) for g in f["points"].values()] \
                        if fmt == SUMMARY_FORMAT else None
            except OSError:
                raise ParameterError(f"invalid input {i}: not an HDF5 file") from None
            if fmt == SUMMARY_FORMAT:
                base = os.path.dirname(os.path.abspath(i))
                files += [os.path.join(base, x) for lst in listed for x in lst]
            elif fmt == "mpcflow.run":
                files.append(i)
            else:
                raise ParameterError(f"invalid input {i}: not an mpcflow run or sweep summary file "
                                     f"(format {fmt!r})")
        elif os.path.isdir(i):
            files += find_run_files(i)
        else:
            raise ParameterError(f"invalid input {i}: no such file or folder")
    return sorted(set(os.path.abspath(f) for f in files))


#: the list of files the last report wrote into its folder (removed before the next report there)
REPORT_MANIFEST = ".mpcflow-report.json"
_TABLES = ("report.md", "table.csv", "error_vs_time.csv", "error_fits.csv", "runs.csv")


def _clear_previous_report(out: str) -> List[str]:
    """Remove what an earlier report wrote into `out` (its manifest; for a folder written before
    manifests, the PNGs and tables beside a report.md of mpcflow report); other files stay."""
    path = os.path.join(out, REPORT_MANIFEST)
    names: List[str] = []
    if os.path.isfile(path):
        try:
            with open(path, encoding="utf-8") as fh:
                names = list(json.load(fh).get("files", []))
        except (OSError, ValueError):
            names = []
    else:
        md = os.path.join(out, "report.md")
        try:
            with open(md, encoding="utf-8") as fh:
                ours = fh.readline().startswith("# mpcflow report")
        except OSError:
            ours = False
        if ours:
            names = [f for f in os.listdir(out) if f.endswith(".png") or f in _TABLES]
    removed = []
    for name in names:
        if os.path.basename(name) != name:
            continue  # only plain names inside the folder
        target = os.path.join(out, name)
        if os.path.isfile(target):
            os.unlink(target)
            removed.append(name)
    return removed


def make_report(inputs, out, target_error=None, discard=None, keep_figures=False) -> Report:
    """Write the figures and tables of the module docstring to folder `out`.

    Args:
        inputs: run files, folders or sweep summaries.
        out: the report folder (created).
        target_error: ``--target-error`` values (module docstring), or None.
        discard: the initial part of every run to leave out of the analysis (``--discard``):
            None or 0 (nothing), an integer number of engine steps from the start of the run
            (warm-up included), ``"X%"`` of each run's samples, or ``"auto"``
            (:class:`mpcflow.run.Discard`).
        keep_figures: keep the matplotlib figures open in ``Report.figure_objects`` (for tests
            that look at what was drawn); otherwise they are closed once saved.

    The folder then holds only what this report wrote: the files of an earlier report there (listed
    in its ``.mpcflow-report.json``) are removed first; other files are left alone.

    Raises:
        ParameterError: bad inputs or targets (named), before any figure is drawn.
        StateError: no complete runs among the inputs.
    """
    from .run import Discard, discard_initial

    targets = parse_targets(target_error)
    disc = Discard.parse(discard)
    files = _expand_inputs(inputs)
    if not files:
        raise StateError(f"no mpcflow run files in {inputs!r}")
    points = group_runs(files)
    if not points:
        raise StateError(f"none of the {len(files)} run file(s) is complete (status 'complete'): nothing to report")
    observables = {n for p in points for n in OBSERVABLES.get(p.kind, ())}
    for t in targets:
        if t.name is not None and t.name not in observables:
            raise ParameterError(f"invalid option --target-error {t.name}=...: no observable {t.name!r} in these "
                                 f"runs; they have {', '.join(sorted(observables))}")
    os.makedirs(out, exist_ok=True)
    _clear_previous_report(out)
    originals = {d.path: d for p in points for d in p.runs}
    for p in points:
        p.runs = [discard_initial(d, disc) for d in p.runs]
    b = _Builder(points, out, targets, disc, originals)
    b.keep_figures = keep_figures
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for step in (b.headline, b.fig02, b.trace, b.fig04, b.fig06_07, b.fig08, b.fig09_11, b.fig12,
                     b.error_time):
            step()
    md, csv_path = b.write_tables()
    written = [os.path.basename(f) for f in b.figures.values()] + list(_TABLES)
    with open(os.path.join(out, REPORT_MANIFEST), "w", encoding="utf-8") as fh:
        json.dump({"format": "mpcflow.report", "files": written}, fh, indent=1)
    return Report(out=out, figures=b.figures, figure_cpu=b.figure_cpu, rows=b.rows, fits=b.fits, markdown=md,
                  csv=csv_path, notes=b.notes, runs=b.run_rows(), figure_objects=b.figure_objects)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="mpcflow report",
                                     description="The paper's figures, a table of every number with its error and "
                                                 "CPU time, and the error against run time, from saved runs.")
    parser.add_argument("inputs", nargs="+", metavar="DIR_OR_FILES", help="run files, folders, sweep summaries")
    parser.add_argument("--out", default=None, metavar="REPORTDIR",
                        help="folder for the PNGs and tables (required for run files; for campaign results "
                             "folders, with a runs.csv, the default is docs: docs/reproduction.md)")
    parser.add_argument("--target-error", action="append", default=None, metavar="[NAME=]X[%]",
                        help="predict the run time to reach this error (absolute, or X%% relative; repeatable)")
    parser.add_argument("--discard", default=None, metavar="STEPS|X%|auto",
                        help="leave the start of every run out of the analysis: the samples of the first STEPS "
                             "engine steps (counted from the release at step 0, warm-up included), the first X%% "
                             "of each run's samples, or auto (per run, the start of the stationary part of its "
                             "main observable); default: none")
    args = parser.parse_args(argv)

    try:
        if is_results_input(args.inputs):
            if args.target_error or args.discard:
                parser.error("--target-error and --discard apply to run files, not to campaign results "
                             "(the campaign's targets are in its file)")
            path = make_reproduction(args.inputs, args.out or "docs")
            print(f"mpcflow report: the reproduction report {path} and its figures in "
                  f"{os.path.join(args.out or 'docs', 'reproduction')}/")
            return 0
        if args.out is None:
            parser.error("--out REPORTDIR is required for run files")
        rep = make_report(args.inputs, args.out, args.target_error, discard=args.discard)
    except MpcflowError as e:
        print(f"mpcflow report: error: {e}", file=sys.stderr)
        return 2
    print(f"mpcflow report: {len(rep.figures)} figure(s), {len(rep.rows)} number(s) in {args.out}")
    for name, path in rep.figures.items():
        print(f"  {path}  ({rep.figure_cpu[name]:.1f} s CPU behind it)")
    print(f"  {rep.markdown}, {rep.csv}")
    dropped = [r for r in rep.runs if r["discarded_samples"]]
    if dropped:
        print(f"  discarded: {sum(r['discarded_samples'] for r in dropped)} samples of {len(dropped)} run(s) "
              f"(per run in runs.csv)")
    for n in rep.notes:
        print(f"  note: {n}")
    for f in rep.fits:
        if math.isfinite(f["target"]):
            print(f"  {f['point']} {f['observable']}: error {f['error_now']:.3g} now; {f['target']:.3g} after "
                  f"~{f['wall_seconds_to_target']:.3g} s sampling ({f['steps_to_target']:.3g} steps)")
    return 0
