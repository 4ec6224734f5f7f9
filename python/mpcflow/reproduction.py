"""The reproduction report: the paper's numbers beside mpcflow's, built from committed campaign results alone.

    mpcflow report results/ [--out docs/]

reads every campaign results folder under the inputs (a folder with a ``runs.csv``, written by
``mpcflow reproduce``, :mod:`mpcflow.campaign`) and writes ``OUT/reproduction.md`` with its figures
in ``OUT/reproduction/``. Nothing is simulated: every number comes from the ``runs.csv`` rows and
the series CSVs next to them, and the same results give the same text (the Boltzmann error sampling
uses a fixed seed; no dates are written).

How runs become numbers
-----------------------
Runs are grouped into points by their physical scene (kind, R, L, lc, Re, a/R, r/R, M g on the
sphere or not), whatever sweep or campaign they came from. For a quantity x of a point with N runs:

* the mean x̄ = (1/N) Σ x̂ᵢ;
* the **error of the mean** σ_x̄ = (Σ εᵢ²)^½ / N from the runs' own blocking errors εᵢ (every
  sample enters; the kind is written "σ_mean"); for a held sphere's lift and axial velocity εᵢ is
  the Jonsson blocking error of the run's committed series (:func:`mpcflow.campaign.run_error`);
* the paper's **eq. (11) spread** σ = [Σ (x̂ᵢ − x̄)² / (N − 1)]^½, the spread of single runs
  (written "σ eq. 11", N ≥ 2), and the χ² of the runs about their mean against their own errors,
  which says whether the blocking errors are honest. A point has N − 1 dof (one, for two runs), so
  χ² is summed over the pool of all points of one kind and size (:meth:`Point.pooled_chi2`); where
  the pool's χ²/dof is above 1, σ_x̄ of each of its points is scaled by √(χ²/dof).

Figures use σ_x̄ for error bars unless a label says otherwise. The CPU hours of a number are those
of the runs behind it (calibration of ν included).

Derived numbers
---------------
* r_eq: the first sign change of f_lift from + to − at r > 0, by linear interpolation between the
  two bracketing points, with f(0) = 0 exact by symmetry (the measured f(0) is the check of it);
  σ(r_eq) from drawing every lift of the curve from N(f, σ_x̄) (:func:`resampled_crossing`, which
  also gives the fraction of draws that cross at all), the first-order σ of the two points beside
  it. A curve without such a change is reported as "no off-axis zero" with the largest f/σ found.
* the exponent m of f ∝ (a/R)^m: weighted fit of log f against log(a/R) at each r/R ≤ 0.2 that has
  a positive lift at two sizes or more (:func:`mpcflow.stats.fit_power_law`).
* v̄_z/u(r): u(r) = A − B r² from the parabola fits of the Poiseuille runs of the same channel and Re
  (slip included), not the design formula; the lag exponent from 1 − v̄_z(0)/u_max against a/R.
* Boltzmann P(r): U(r) = −∫ f, P ∝ exp(−U/kBT), kBT = 1, linear interpolation (the paper's choice)
  of the lift with f(0) = 0,
  errors by sampling the lift table (:func:`mpcflow.boltzmann.boltzmann_uncertainty`); r_max, b.
* free runs: the weighted KDE P(r) of the pooled r series (:func:`mpcflow.kde.radial_kde`); r_max, b
  per run and their spread; the L1 distance to the Boltzmann P(r) with its block-bootstrap error
  and the distance that sampling noise alone gives (:func:`mpcflow.boltzmann.compare_with_samples`).
"""

from __future__ import annotations

import dataclasses
import glob
import math
import os
import shutil
import warnings
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.stats import chi2 as chi2_dist

from . import kde
from .campaign import RUNS_CSV, read_runs, read_series, run_error, series_path
from .plotting import pyplot
from .errors import ParameterError
from .stats import autocorrelation_time, blocking_analysis, fit_power_law

#: the paper's numbers that a reproduction is compared with (text, Table 1 and figure captions)
PAPER = {
    "slip": "about 1 % of u_max for all Re (Fig. 2 inset)",
    "m": 3.13, "m_fe": 3.28, "m_asymptotic": 4.0,
    "lag_exponent": 1.68,
    "b_exponent_a": -1.75, "b_exponent_re": -0.92, "b_prefactor_printed": 7.84,
    "b_prefactor_read": 0.314,   # 7.84 / 25: the printed b read in the paper's length unit (SPEC §8)
    "table1": [  # dt, lc, n, Re, Ma, Sc, nu (formula ν)
        (0.1, 1.25, 10, 10, 0.10, 8.3, 0.62), (0.1, 1.25, 10, 20, 0.19, 8.3, 0.62),
        (0.1, 1.25, 10, 30, 0.29, 8.3, 0.62), (0.1, 1.00, 10, 40, 0.26, 5.6, 0.42)],
}
#: the paper's fluid at Re = 10-30 (Table 1): cell size, particles per cell, channel radius, formula ν
PAPER_FLUID = {"lc": 1.25, "n": 10.0, "R": 25.0, "nu_formula": 0.62}
#: the paper's Ma per Re (Table 1)
PAPER_MACH = {float(row[3]): row[4] for row in PAPER["table1"]}
FIG_DIR = "reproduction"
REPORT = "reproduction.md"
SOUND_SPEED = math.sqrt(5.0 / 3.0)  # (5 kBT / 3m)^½ with kBT = m = 1
BOLTZMANN_SEED = 20120080
BOLTZMANN_SAMPLES = 400


# ----------------------------------------------------------------------------------------------
# loading and grouping


def find_results(inputs: Sequence[str]) -> List[str]:
    """Campaign results folders (those holding a runs.csv) under the given paths, sorted."""
    found = []
    for p in inputs:
        p = os.fspath(p)
        if os.path.isfile(os.path.join(p, RUNS_CSV)):
            found.append(p)
        elif os.path.isdir(p):
            found.extend(os.path.dirname(f) for f in glob.glob(os.path.join(p, "**", RUNS_CSV), recursive=True))
    return sorted(set(os.path.normpath(f) for f in found))


def is_results_input(inputs: Sequence[str]) -> bool:
    """True if the inputs hold campaign results (and should get this report)."""
    return bool(find_results(inputs))


@dataclasses.dataclass(frozen=True)
class Key:
    """What makes a point: the physical scene."""

    kind: str
    R: float
    L: float
    lc: float
    re: float
    a: float      # a/R (nan without a colloid)
    r: float      # r/R of a held sphere; start r/R of a free one
    mg: bool      # M g applied to the sphere

    def curve(self) -> Tuple:
        return (self.kind, self.R, self.L, self.lc, self.re, self.a, self.mg)

    def channel(self) -> Tuple:
        return (self.R, self.L, self.lc, self.re)

    def size(self) -> str:
        return size_text(self.R, self.L, self.lc)

    def force(self) -> str:
        return "with M g" if self.mg else "force-free"


def size_text(R: float, L: float, lc: float) -> str:
    return f"R = {R:g}, L = {L / R:g} R, lc = {lc:g}"


def _key(row) -> Key:
    g = lambda k, d=math.nan: row.get(f"scene.{k}", d)  # noqa: E731
    mg = g("colloid.neutral_buoyancy", False)
    return Key(kind=row["kind"], R=float(g("channel.radius")), L=float(g("channel.length")),
               lc=float(g("fluid.lc")), re=float(g("flow.reynolds")),
               a=float(g("colloid.a_over_R")) if row["kind"] in ("constrained", "free") else math.nan,
               r=float(g("colloid.r_over_R")) if row["kind"] in ("constrained", "free") else math.nan,
               mg=bool(mg) if isinstance(mg, bool) else str(mg).lower() == "true")


@dataclasses.dataclass
class Est:
    """A number with its error of the mean, eq. 11 spread, runs, χ² of the runs and CPU hours."""

    mean: float
    error: float
    spread: float
    n: int
    chi2: float
    cpu_hours: float
    inflation: float = 1.0   # the factor σ_mean was scaled by (the pool's √(χ²/dof) where above 1)

    def fmt(self) -> str:
        return pm(self.mean, self.error)


@dataclasses.dataclass
class Point:
    key: Key
    rows: List[Dict[str, Any]]
    results_dir: Dict[int, str]
    #: the points whose runs test the blocking errors together with this one's (same kind and size);
    #: empty: this point alone
    pool: List["Point"] = dataclasses.field(default_factory=list, repr=False, compare=False)

    @property
    def cpu_hours(self) -> float:
        return sum(float(r.get("cpu_seconds", 0.0)) + float(r.get("calibration_seconds", 0.0))
                   for r in self.rows) / 3600.0

    @property
    def n(self) -> int:
        return len(self.rows)

    def _runs(self, name: str, scale: float = 1.0) -> Tuple[np.ndarray, np.ndarray]:
        vals = np.array([float(r.get(name, math.nan)) for r in self.rows]) * scale
        errs = np.array([run_error(self.results_dir[i], r, name) for i, r in enumerate(self.rows)]) * abs(scale)
        ok = np.isfinite(vals)
        return vals[ok], errs[ok]

    def chi2(self, name: str) -> Tuple[float, int]:
        """χ² of the runs about their mean against their blocking errors, and its N − 1 dof."""
        vals, errs = self._runs(name)
        if vals.size < 2 or not np.all(np.isfinite(errs) & (errs > 0)):
            return math.nan, 0
        return float(np.sum(((vals - vals.mean()) / errs) ** 2)), int(vals.size - 1)

    def pooled_chi2(self, name: str) -> Tuple[float, int]:
        """χ² and dof summed over the pool: with 2 runs a point has one dof, the pool has many."""
        total, dof = 0.0, 0
        for p in self.pool or [self]:
            c, d = p.chi2(name)
            if d:
                total, dof = total + c, dof + d
        return total, dof

    def inflation(self, name: str) -> float:
        chi2, dof = self.pooled_chi2(name)
        # the runs scatter more than their blocking errors say (a correlation longer than the blocks):
        # σ_mean of every point in the pool is scaled by √(χ²/dof) (PDG practice); one factor per pool,
        # as one dof per point would scale errors up at random
        return math.sqrt(chi2 / dof) if dof and chi2 > dof else 1.0

    def est(self, name: str, scale: float = 1.0) -> Est:
        vals, errs = self._runs(name, scale)
        n = vals.size
        if n == 0:
            return Est(math.nan, math.nan, math.nan, 0, math.nan, self.cpu_hours)
        mean = float(vals.mean())
        err = float(math.sqrt(np.sum(errs**2)) / n) if np.all(np.isfinite(errs)) else math.nan
        spread = float(vals.std(ddof=1)) if n >= 2 else math.nan
        chi2 = self.chi2(name)[0]
        k = self.inflation(name)
        return Est(mean, err * k, spread, n, chi2, self.cpu_hours, k)

    def series(self, i: int) -> Dict[str, np.ndarray]:
        row = self.rows[i]
        return read_series(series_path(self.results_dir[i], row["sweep"], row["label"], int(row["run"])))


def load_points(inputs: Sequence[str]) -> List[Point]:
    """Every point of the campaign results under `inputs`, grouped by :class:`Key`."""
    groups: Dict[Key, Point] = {}
    for d in find_results(inputs):
        for row in read_runs(d):
            k = _key(row)
            p = groups.setdefault(k, Point(k, [], {}))
            p.results_dir[len(p.rows)] = d
            p.rows.append(row)
    pools: Dict[Tuple, List[Point]] = {}
    for p in groups.values():
        pools.setdefault((p.key.kind,) + p.key.channel()[:3], []).append(p)
    for pool in pools.values():
        for p in pool:
            p.pool = pool
    return sorted(groups.values(), key=lambda p: (p.key.kind, p.key.R, p.key.lc, p.key.L, p.key.re,
                                                  p.key.mg, _nan_last(p.key.a), _nan_last(p.key.r)))


def _nan_last(x):
    return (1, 0.0) if not math.isfinite(x) else (0, x)


def _g(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def pm(mean: float, err: float) -> str:
    """mean ± err, the error to two significant digits and the mean to the same decimal place."""
    if not (math.isfinite(err) and err > 0 and math.isfinite(mean)):
        return f"{_g(mean)} ± {_g(err, 2)}"
    d = 1 - math.floor(math.log10(err))
    if d <= 0:
        return f"{round(mean, d):.0f} ± {round(err, d):.0f}"
    return f"{mean:.{d}f} ± {err:.{d}f}"


def weighted_mean(items: Sequence[Tuple[float, float]]) -> Tuple[float, float]:
    """The inverse-variance weighted mean of (value, error) pairs and its error."""
    w = np.array([1 / e**2 for _, e in items])
    return (float(np.sum(w * np.array([x for x, _ in items])) / np.sum(w)), float(1 / math.sqrt(np.sum(w))))


def _p_value(p: float) -> str:
    return f"{p:.3f}" if p >= 0.001 else f"{p:.1e}"


def sigmas(z: float, signed: bool = True) -> str:
    """A σ count to one decimal (verdicts that turn on the 2 σ line say so in words)."""
    return f"{z:{'+' if signed else ''}.1f} σ"


# ----------------------------------------------------------------------------------------------
# derived numbers


def legend_below(ax, handles=None) -> None:
    """The legend under the axes, where it covers no data; the figure grows to hold it. `handles`
    (artists with labels) fixes the order, else the axes' own."""
    n = len(handles) if handles is not None else len(ax.get_legend_handles_labels()[1])
    fig = ax.figure
    w, h = fig.get_size_inches()
    fig.set_size_inches(w, h + 0.17 * n + 0.2)
    kw = {} if handles is None else {"handles": handles}
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False, **kw)


CROSSING_DRAWS = 4000
CROSSING_SEED = 20120081


def resampled_crossing(r, f, err, draws: int = CROSSING_DRAWS, seed: int = CROSSING_SEED
                       ) -> Tuple[float, float]:
    """(σ of r_eq, fraction of draws with a crossing) when every lift is drawn from N(f, err).

    First-order propagation (:func:`zero_crossing`) holds only where both bracketing lifts are
    resolved; drawing the whole curve also counts draws whose crossing moves to another interval
    or vanishes (the fraction)."""
    r, f, err = (np.asarray(x, dtype=float) for x in (r, f, err))
    rng = np.random.default_rng(seed)
    F = f + rng.standard_normal((draws, f.size)) * err
    r0 = np.full(draws, np.nan)
    for i in range(r.size - 1):
        if r[i + 1] <= 0:
            continue
        a, b = F[:, i], F[:, i + 1]
        hit = np.isnan(r0) & (a > 0) & (b <= 0)
        r0[hit] = r[i] + a[hit] * (r[i + 1] - r[i]) / (a[hit] - b[hit])
    ok = np.isfinite(r0)
    return (float(np.std(r0[ok])) if ok.sum() > 1 else math.nan), float(ok.mean())


def zero_crossing(r, f, err) -> Optional[Tuple[float, float, int]]:
    """(r_eq, σ, index of the left point) of the first + → − sign change at r > 0, or None."""
    r, f, err = (np.asarray(x, dtype=float) for x in (r, f, err))
    for i in range(len(r) - 1):
        if r[i + 1] <= 0:
            continue
        if f[i] > 0 >= f[i + 1] and (r[i] > 0 or f[i] > 0):
            d = f[i] - f[i + 1]
            r0 = r[i] + f[i] * (r[i + 1] - r[i]) / d
            # ∂r0/∂f_i = (r1 - r0)/d ... first order in both neighbours
            dr = r[i + 1] - r[i]
            d_fi = dr * (-f[i + 1]) / d**2
            d_fj = dr * f[i] / d**2
            sig = math.hypot(d_fi * err[i], d_fj * err[i + 1])
            return float(r0), float(sig), i
    return None


@dataclasses.dataclass
class Flow:
    """The measured flow of one channel (Poiseuille runs of the same R, L, lc, Re)."""

    point: Point
    u_max: Est
    intercept: float
    curvature: float
    slip: Est
    nu: float
    nu_error: float
    reynolds_realised: float
    reynolds_realised_error: float
    mach: float

    def u(self, r):
        return self.intercept - self.curvature * np.asarray(r, dtype=float) ** 2


def flows(points: List[Point]) -> Dict[Tuple, Flow]:
    out = {}
    for p in points:
        if p.key.kind != "poiseuille":
            continue
        umax = p.est("fit.max_velocity")
        slip = p.est("fit.slip_fraction")
        A = float(np.mean([r["fit.intercept"] for r in p.rows]))
        B = float(np.mean([r["fit.curvature"] for r in p.rows]))
        nu = float(p.rows[0].get("nu", math.nan))
        nu_err = float(p.rows[0].get("nu_error", math.nan))
        R = p.key.R
        re = 2 * R * umax.mean / nu
        re_err = re * math.hypot(umax.error / umax.mean, nu_err / nu)
        out[p.key.channel()] = Flow(p, umax, A, B, slip, nu, nu_err, re, re_err, umax.mean / SOUND_SPEED)
    return out


@dataclasses.dataclass
class Curve:
    """The held-sphere points of one (channel, Re, a/R, force) sorted by r."""

    key: Key
    points: List[Point]

    @property
    def r(self):
        return np.array([p.key.r for p in self.points])

    def lift(self):
        """The measured lift of every point: means, errors, estimates."""
        e = [p.est("lift_force_scaled") for p in self.points]
        return np.array([x.mean for x in e]), np.array([x.error for x in e]), e

    def symmetric_lift(self):
        """The lift with f(0) = 0 ± 0 on the axis, exact by symmetry (the measured f(0) is the check of
        that, not an input): what r_eq and the Boltzmann route use."""
        f, e, _ = self.lift()
        on_axis = self.r == 0
        return np.where(on_axis, 0.0, f), np.where(on_axis, 0.0, e)

    def crossing(self) -> Optional["Crossing"]:
        """r_eq of the symmetric lift, its first-order and its resampled error."""
        f, e = self.symmetric_lift()
        zc = zero_crossing(self.r, f, e)
        if zc is None:
            return None
        sigma, fraction = resampled_crossing(self.r, f, e)
        return Crossing(zc[0], sigma, zc[2], zc[1], fraction)

    @property
    def cpu_hours(self):
        return sum(p.cpu_hours for p in self.points)

    def label(self) -> str:
        """The curve within one size (for tables that give the size in a column of its own)."""
        k = self.key
        return f"Re = {k.re:g}, a/R = {k.a:g}, {k.force()}"

    def name(self) -> str:
        """The curve among all sizes (for verdicts, legends and costs)."""
        return f"{self.label()} at {self.key.size()}"


@dataclasses.dataclass
class Crossing:
    """r_eq/R of a lift curve: linear interpolation of the means; σ from drawing every lift from
    N(f, σ_mean) (the error quoted), beside the first-order σ of the two bracketing points."""

    r: float
    error: float
    i: int             # the left bracketing point
    linear_error: float
    fraction: float    # of the draws that have a + → − crossing at all

    def fmt(self) -> str:
        return f"{self.r:.3f} ± {self.error:.3f}"


def curves(points: List[Point]) -> List[Curve]:
    groups: Dict[Tuple, List[Point]] = {}
    for p in points:
        if p.key.kind == "constrained":
            groups.setdefault(p.key.curve(), []).append(p)
    out = [Curve(ps[0].key, sorted(ps, key=lambda p: p.key.r)) for ps in groups.values()]
    return sorted(out, key=lambda c: (c.key.R, c.key.lc, c.key.L, c.key.re, c.key.mg, c.key.a))


def _error_against_time(p: Point, col: str, scale: float):
    """(CPU seconds, error, A, free exponent, its error) of a point's error on growing parts of its
    data — the first k of its N runs, each cut to its first n samples — or None when too short."""

    runs = [p.series(i)[col] * scale for i in range(p.n)]
    S = min(r.size for r in runs)
    if S < 64:
        return None
    # the held sphere's errors use Jonsson's criterion, as its tables do (campaign.run_error)
    criterion = "jonsson" if p.key.kind == "constrained" else "lee"
    cpu_run = np.mean([float(r["cpu_seconds"]) for r in p.rows])
    ns = np.unique(np.geomspace(32, S, 4).astype(int))
    t, err, err_e = [], [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        blocked = {n: [blocking_analysis(r[:n], criterion=criterion) for r in runs] for n in ns}
        for k in range(1, len(runs) + 1):
            for n in ns:
                b = blocked[n][:k]
                e = math.sqrt(sum(x.error**2 for x in b)) / k
                t.append(k * n / S * cpu_run)
                err.append(e)
                rel = float(np.mean([x.error_err / x.error for x in b if x.error > 0]))
                err_e.append(e * rel / math.sqrt(k))
    order = np.argsort(t)
    t, err, err_e = np.array(t)[order], np.array(err)[order], np.array(err_e)[order]
    fix = fit_power_law(err, t, y_err=err_e, absolute_sigma=False, fixed_exponents={0: -0.5})
    free = fit_power_law(err, t, y_err=err_e, absolute_sigma=False) if len(t) >= 3 else None
    return (t, err, float(fix.prefactor), float(free.exponents[0]) if free else math.nan,
            float(free.exponents_err[0]) if free else math.nan, err_e)


# ----------------------------------------------------------------------------------------------
# the report


class _Report:
    def __init__(self, points: List[Point], out: str):
        self.points = points
        self.out = out
        self.fig_dir = os.path.join(out, FIG_DIR)
        self.lines: List[str] = []
        self.figures: List[str] = []
        self.cost_rows: List[Tuple[str, float]] = []
        self.flows = flows(points)
        self.curves = curves(points)
        self.free = [p for p in points if p.key.kind == "free"]
        self.boltzmann: Dict[Tuple, Any] = {}

    # -- helpers -------------------------------------------------------------------------------

    def w(self, text: str = ""):
        self.lines.append(text)

    def table(self, head: Sequence[str], rows: Sequence[Sequence[str]]):
        self.w("| " + " | ".join(head) + " |")
        self.w("|" + "|".join("---" for _ in head) + "|")
        for r in rows:
            self.w("| " + " | ".join(str(x) for x in r) + " |")
        self.w()

    def save(self, fig, name: str, caption: str):
        os.makedirs(self.fig_dir, exist_ok=True)
        path = os.path.join(self.fig_dir, name + ".png")
        fig.savefig(path, dpi=110, bbox_inches="tight", metadata={"Software": None})
        import matplotlib.pyplot as plt

        plt.close(fig)
        self.figures.append(name + ".png")
        self.w(f"![{caption}]({FIG_DIR}/{name}.png)")
        self.w()

    @staticmethod
    def plt():
        return pyplot()

    def flow_for(self, key: Key) -> Optional[Flow]:
        return self.flows.get(key.channel())

    # -- sections ------------------------------------------------------------------------------

    def header(self):
        cpu = sum(p.cpu_hours for p in self.points)
        n_runs = sum(p.n for p in self.points)
        self.w("# Reproduction of Prohm, Gierlak & Stark, Eur. Phys. J. E 35, 80 (2012)")
        self.w()
        self.w("Generated by `mpcflow report results/ --out docs/` from the committed campaign results "
               "alone (`results/*/runs.csv` and the series next to it; nothing is simulated). Do not edit "
               "by hand: run the campaign (`mpcflow reproduce reduced`) and regenerate.")
        self.w()
        self.w(f"Behind this report: {n_runs} runs at {len(self.points)} points, {cpu:.1f} CPU hours.")
        self.w()
        self.w("Error kinds used throughout: **σ_mean** is the error of the mean of a point, from the "
               "runs' own blocking errors pooled, (Σ εᵢ²)^½/N (for the held sphere: blocking with Jonsson's "
               "criterion of each run's series of 1000-step block means); **σ eq. 11** is the paper's eq. (11), the "
               "spread of single runs about their mean (σ, not σ/√N); it is what the paper's error bars "
               "show. The χ² of the runs about their mean against their blocking errors says whether those "
               "errors are honest; a point of 2 runs has one degree of freedom, so χ² is summed over every "
               "point of one kind and size (the pool below), and where χ²/dof of the pool is above 1 the "
               "σ_mean of each of its points is scaled up by √(χ²/dof) (the runs scatter more than their "
               "errors say).")
        self.w()
        self.honesty()

    #: the observables whose run-to-run scatter tests the blocking errors, per kind of run
    POOLED = {"constrained": (("lift_force_scaled", "f/(ρν²)"), ("axial_velocity", "v̄_z")),
              "poiseuille": (("fit.max_velocity", "u_max"), ("fit.slip_fraction", "slip"))}

    def honesty(self):
        rows, seen, seen_all, seen_tested = [], set(), set(), set()
        for p in self.points:
            pool_key = (p.key.kind,) + p.key.channel()[:3]
            if pool_key in seen or p.key.kind not in self.POOLED:
                continue
            seen.add(pool_key)
            seen_all.add(pool_key)
            for name, label in self.POOLED[p.key.kind]:
                c, dof = p.pooled_chi2(name)
                if not dof:
                    continue
                seen_tested.add(pool_key)
                kind = {"constrained": "held sphere", "poiseuille": "Poiseuille"}[p.key.kind]
                rows.append([kind, p.key.size(), label, len(p.pool or [p]), f"{c:.1f}", dof,
                             f"{c / dof:.2f}", _p_value(chi2_dist.sf(c, dof)), f"{p.inflation(name):.2f}"])
        if rows:
            self.table(["runs of", "size", "observable", "points", "χ² of the runs", "dof", "χ²/dof",
                        "p (χ² this large by chance)", "σ_mean scaled by"], rows)
        alone = sorted({f"{ {'constrained': 'held sphere', 'poiseuille': 'Poiseuille'}[k[0]] } at {size_text(*k[1:])}"
                        for k in seen_all - seen_tested})
        if alone:
            self.w("Pools with one run per point have no χ² and keep their blocking errors unscaled: "
                   + "; ".join(alone) + ". A factor from a pool of few dof is itself uncertain (one dof: "
                   "√(χ²/dof) is known to about ±70 %).")
            self.w()

    def units(self):
        self.w("## Units and conventions (SPEC §8)")
        self.w()
        self.w("- **Which ν sets the flow.** Every run here sets g = 2ν²Re/R³ from the *measured* "
               "viscosity of the fluid (Kolmogorov-flow calibration, `flow.viscosity = \"calibrate\"`), "
               "not the kinetic-theory formula the paper used; the realised Re from the Poiseuille runs' "
               "u_max is given beside the nominal one (Fig. 2). With the formula ν, as in the paper, the "
               "realised Re would exceed the nominal one by the fraction (ν_formula/ν)² − 1: SPEC §8 estimates 6–10 % for the "
               "paper's runs (an estimate, not the paper's statement)" + self._nu_ratio_note() + ".")
        self.w("- **Lift force unit** ρν² with the same measured ν. The paper's unit uses the formula ν, "
               "larger by the factor (ν_formula/ν)² above, but its flow also ran at a realised Re higher "
               "by that factor, and f ∝ Re² in ρν²: like with like (SPEC §8), the paper's Fig. 9 at a "
               "nominal Re is expected (ν_formula/ν)² above a curve here at the same nominal Re. kBT = 1 "
               "for the Boltzmann route. Positive f points away from the axis.")
        self.w("- **Resolution.** The paper's sphere at a/R = 0.3 has a = 0.3 × 25 = 7.5, i.e. 6 cells of "
               "lc = 1.25; here " + self._resolution_note() + ". SPEC §8 expects a lift about 10 % low at the "
               "coarser resolution; the paper-size anchors measure the bias (section below).")
        self.w("- **Lag** v̄_z/u(r) is normalised by the flow the channel really carries (parabola fit "
               "of the Poiseuille runs of the same channel and Re, slip included).")
        self.w("- **The width fit.** The paper prints b/R = 7.84 (a/R)^−1.75 Re^−0.92, which at a/R = 0.2, "
               "Re = 20 gives b/R = 8.3, wider than the channel. It is read here as b in the paper's "
               "length unit with R = 25: b/R = 0.314 (a/R)^−1.75 Re^−0.92. Exponents are compared; "
               "prefactors at a reduced R are not the paper's (thermal widths scale as "
               "(kBT/(ρν²R))^½).")
        self.w("- **Force on the sphere.** The paper lets the sphere move without external force in a "
               "body-force-driven fluid (\"force-free\"); a sphere in a real pressure-driven flow also "
               "feels M g (\"with M g\", `colloid.neutral_buoyancy = true`). Both are measured where "
               "the campaign holds both.")
        self.w()

    def _nu_ratio_note(self) -> str:
        rows = [r for p in self.points for r in p.rows if r.get("nu_formula") and r.get("nu")]
        if not rows:
            return ""
        by_lc = {}
        for r in rows:
            lc = float(r.get("scene.fluid.lc", math.nan))
            by_lc.setdefault(lc, (float(r["nu_formula"]), float(r["nu"]), float(r.get("nu_error", math.nan))))
        # δ[(ν_f/ν)²] = 2 (ν_f/ν)² δν/ν
        parts = [f"{pm(100 * ((nf / nu) ** 2 - 1), 200 * (nf / nu) ** 2 * ne / nu)} % at lc = {lc:g}"
                 for lc, (nf, nu, ne) in sorted(by_lc.items())]
        return "; for this campaign's measured ν: " + ", ".join(parts)

    def _resolution_note(self) -> str:
        sizes = sorted({(p.key.R, p.key.lc, p.key.a) for p in self.points if p.key.kind != "poiseuille"})
        if not sizes:
            return "no sphere has been run yet"
        return ", ".join(f"a/R = {a:g} at R = {R:g}, lc = {lc:g} is a = {a * R / lc:.1f} cells"
                         for R, lc, a in sizes)

    def sizes(self):
        self.w("## What was run")
        self.w()
        rows = []
        for p in self.points:
            k = p.key
            what = {"poiseuille": "Poiseuille", "constrained": f"held sphere a/R = {k.a:g} at r/R = {k.r:g}",
                    "free": f"free sphere a/R = {k.a:g} from r/R = {k.r:g}"}[k.kind]
            if k.kind != "poiseuille":
                what += f", {k.force()}"
            steps = sum(int(r["steps"]) for r in p.rows)
            rows.append([what, f"{k.re:g}", k.size(), p.n, f"{steps:.3g}", f"{p.cpu_hours:.2f}"])
        self.table(["point", "Re", "size", "runs", "engine steps", "CPU h"], rows)

    def fig02(self):
        self.w("## Fig. 2: Poiseuille flow, wall slip, realised Re and Ma")
        self.w()
        if not self.flows:
            self.w("No Poiseuille runs in the results yet: **cannot tell**. The campaign's `poiseuille-*` "
                   "sweeps give them.")
            self.w()
            return
        plt = self.plt()
        fig, (ax, axr) = plt.subplots(2, 1, figsize=(6, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
        # the wall, where the slip is: an inset in the corner the profile leaves empty
        axw = ax.inset_axes([0.63, 0.6, 0.35, 0.36])
        rows, verdicts = [], []
        for key, fl in sorted(self.flows.items()):
            p = fl.point
            R = p.key.R
            prof = [p.series(i) for i in range(p.n)]
            # each bin at its root-mean-square radius, where the fit u = A - B <r^2> evaluates it
            r_rms = np.sqrt(0.5 * (prof[0]["r_inner"] ** 2 + prof[0]["r_outer"] ** 2))
            u = np.mean([s["velocity"] for s in prof], axis=0)
            ue = np.sqrt(np.sum([s["velocity_error"] ** 2 for s in prof], axis=0)) / len(prof)
            um = fl.u_max.mean
            lab = f"Re = {p.key.re:g}, {p.key.size()} ({p.n} run{'s' if p.n != 1 else ''})"
            line = ax.errorbar(r_rms / R, u / um, ue / um, fmt="o", ms=3, label=lab + ": bins ± σ_mean")
            rr = np.linspace(0, r_rms.max(), 100)
            ax.plot(rr / R, fl.u(rr) / um, "-", color=line[0].get_color(), lw=1,
                    label=f"fit A − B r², Re = {p.key.re:g}, R = {R:g}: slip {100 * fl.slip.mean:.2f} % of u_max "
                          "(dashed: to the wall)")
            rw = np.linspace(r_rms.max(), R, 20)
            ax.plot(rw / R, fl.u(rw) / um, "--", color=line[0].get_color(), lw=1)
            axr.errorbar(r_rms / R, (u - fl.u(r_rms)) / ue, 1.0 + 0 * u, fmt="o", ms=3, color=line[0].get_color())
            color = line[0].get_color()
            near = r_rms / R > 0.9
            axw.errorbar(r_rms[near] / R, u[near] / um, ue[near] / um, fmt="o", ms=3, color=color)
            rz = np.linspace(0.9 * R, R, 30)
            axw.plot(rz / R, fl.u(rz) / um, "-", lw=1, color=color)
            axw.errorbar([1.0], [fl.slip.mean], [fl.slip.error], fmt="D", ms=4, mfc="white", color=color,
                         capsize=2)
            design_mach = float(p.rows[0].get("mach", math.nan))
            slip_len = 0.5 * R * fl.slip.mean / p.key.lc
            slip_len_err = 0.5 * R * fl.slip.error / p.key.lc
            rows.append([f"{p.key.re:g}", p.key.size(), f"{pm(100 * fl.slip.mean, 100 * fl.slip.error)} %",
                         pm(slip_len, slip_len_err), pm(fl.reynolds_realised, fl.reynolds_realised_error),
                         f"{fl.mach:.3f} (design {design_mach:.3f})", f"{fl.nu:.4f} ± {fl.nu_error:.4f}",
                         f"{float(p.rows[0].get('nu_formula', math.nan)):.4f}",
                         f"{np.mean([r['fit.reduced_chi2'] for r in p.rows]):.2f}", f"{p.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 2 Re = {p.key.re:g}, {p.key.size()}", p.cpu_hours))
            pct, err = 100 * fl.slip.mean, 100 * fl.slip.error
            paper_size = p.key.R == 25 and p.key.lc == 1.25
            verdicts.append((paper_size, p.key, pct, err, slip_len, slip_len_err))
        axw.axhline(0, color="k", lw=0.6)
        axw.set_xlim(0.9, 1.008)
        axw.set_ylim(-0.005, 0.14)
        axw.tick_params(labelsize=6)
        axw.text(0.04, 0.06, "at the wall\n◇: slip u(R)/u_max", transform=axw.transAxes, fontsize=6)
        ax.set_ylabel("u_z(r) / u_max (fit)")
        ax.set_title("Poiseuille profile of the campaign's channels", fontsize=10)
        ax.legend(fontsize=7, loc="lower left")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.08)
        axr.axhline(0, color="k", lw=0.6)
        axr.set_xlabel("r / R  (bins at their rms radius)")
        axr.set_ylabel("(u − fit) / σ")
        fig.tight_layout()
        self.save(fig, "fig02_poiseuille", "Poiseuille profile")
        self.table(["Re (nominal)", "size", "slip u(R)/u_max (σ_mean)", "slip length / lc",
                    "Re realised = 2R u_max/ν", "Ma = u_max/c_s", "ν measured (calibration)", "ν formula",
                    "χ²/dof of the parabola", "CPU h"], rows)
        self.w("Paper: slip " + PAPER["slip"] + "; Table 1 (R = 25, formula ν): Re = 10, 20, 30 at "
               "lc = 1.25 give Ma = 0.10, 0.19, 0.29, Sc = 8.3, ν = 0.62; Re = 40 at lc = 1 gives Ma = 0.26, "
               "Sc = 5.6, ν = 0.42. " + self._mach_note() + " The realised Re is above the nominal one by the "
               "slip (u_max includes it); with the formula ν, as in the paper, it would be a further "
               "(ν_formula/ν)² − 1 higher.")
        self.w()
        low = [f"{r[1]}, Re = {r[0]}" for r in rows if float(r[8]) < 0.5]
        if low:
            self.w("The parabola's χ²/dof (mean over the runs) is well below 1 at " + "; ".join(low) + ": the "
                   "profile bins scatter less about the parabola than their errors say, while the run-to-run "
                   "χ² of u_max is above its dof (header). A fluctuating total flow does both: it moves all "
                   "bins together, so the residuals about the fitted shape do not show it, and the fit's "
                   "u_max error, which treats the bins as independent, misses it; the header's factor "
                   "restores it in the errors of u_max and of the slip.")
            self.w()
        self.w(self._slip_verdict(verdicts))
        self.w()

    @staticmethod
    def _slip_verdict(items) -> str:
        """One verdict for all channels: the slip length in cells, and the slip at the paper's size
        (measured there, or carried there from the reduced size by a slip length fixed in cells)."""
        lengths = ", ".join(f"{pm(ls, lse)} ({k.size()}, Re = {k.re:g})" for _, k, _, _, ls, lse in items)
        text = f"- **Verdict (slip):** slip length u(R) R / (2 u_max lc) = {lengths} cells. "
        at_paper = [(k, pct, err) for paper, k, pct, err, _, _ in items if paper]
        if at_paper:
            parts = []
            for k, pct, err in at_paper:
                ok = 0.5 - 2 * err <= pct <= 1.5 + 2 * err
                parts.append(f"at the paper's size (Re = {k.re:g}) the slip is {pm(pct, err)} % of u_max: "
                             + ("agrees with the paper's ≈ 1 % (read as 0.5–1.5 %)" if ok else
                                "disagrees with the paper's ≈ 1 % (read as 0.5–1.5 %)"))
            return text + "; ".join(parts)[0].upper() + "; ".join(parts)[1:] + "."
        # the slip length in cells carries the slip to the paper's R = 25, lc = 1.25 (mean free paths
        # differ: λ/lc = 0.1/lc)
        _, k, _, _, ls, lse = items[0]
        pred, pred_err = 100 * 2 * ls * 1.25 / 25.0, 100 * 2 * lse * 1.25 / 25.0
        return (text + f"The same slip length in the paper's channel (R = 25, lc = 1.25) gives "
                f"{pm(pred, pred_err)} %: " + ("consistent with" if 0.5 <= pred <= 1.5 else "not") +
                " the paper's ≈ 1 %, if the slip length is fixed in cells; the campaign `anchors` measures "
                "it at the paper's size.")

    def _mach_note(self) -> str:
        notes, why = [], {}
        for key, fl in sorted(self.flows.items()):
            p = fl.point
            paper = PAPER_MACH.get(p.key.re)
            if paper is None or (p.key.R, p.key.lc) == (25.0, 1.25):
                continue
            nu_paper = [row[6] for row in PAPER["table1"] if row[3] == p.key.re][0]
            notes.append(f"at {p.key.size()}, Re = {p.key.re:g}, Ma = {fl.mach:.3f} is {fl.mach / paper:.2f} times "
                         f"the paper's {paper:g}")
            why[(p.key.R, round(fl.nu / nu_paper, 2))] = nu_paper
        if not notes:
            return ""
        reasons = "; ".join(f"at R = {R:g}, R is {R / 25:.2f} of the paper's 25, which raises Ma, and ν is "
                            f"{r:.2f} of its {nu:g}, which lowers it" for (R, r), nu in sorted(why.items()))
        text = "; ".join(notes) + f" (Ma = Re ν / (2 R c_s): {reasons})."
        return text[0].upper() + text[1:]

    def fig09(self):
        self.w("## Fig. 9: lift force f_lift/(ρν²) against r/R; r_eq")
        self.w()
        if not self.curves:
            self.w("No held-sphere runs in the results yet: cannot tell.")
            self.w()
            return
        plt = self.plt()
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        rows = []
        for c in self.curves:
            f, e, ests = c.lift()
            r = c.r
            ls = "-" if c.key.mg else "--"
            # the line is the symmetric lift (f(0) = 0) that r_eq and the Boltzmann route use; the
            # markers are the measured points, hollow where a single run has no run-to-run check
            fs, _ = c.symmetric_lift()
            line, = ax.plot(r, fs, ls, lw=1, label=c.name())
            bars = ax.errorbar(r, f, e, fmt="o", ms=4, capsize=2, lw=1, color=line.get_color())
            single = np.array([x.n == 1 for x in ests])
            if single.any():
                ax.plot(r[single], f[single], "o", ms=4, mfc="white", color=line.get_color(), zorder=4)
            zc = c.crossing()
            axis = [x for x, rr in zip(ests, r) if rr == 0]
            axis_txt = (f"{pm(axis[0].mean, axis[0].error)} ({abs(axis[0].mean) / axis[0].error:.1f} σ from 0)"
                        if axis and axis[0].error > 0 else "not run")
            if zc is not None:
                r_eq = f"{zc.fmt()} (a crossing in {100 * zc.fraction:.0f} % of the draws)"
                ax.errorbar([zc.r], [0.0], xerr=[zc.error], fmt="D", ms=6, mfc="white",
                            color=bars[0].get_color(), capsize=3, lw=1.5, zorder=5,
                            label=f"r_eq ± σ, {c.key.force()}, R = {c.key.R:g}")
            else:
                off = [(x.mean / x.error) for x, rr in zip(ests, r) if rr > 0 and x.error > 0]
                best = max(off) if off else math.nan
                r_eq = f"no off-axis zero (largest f/σ at r > 0: {best:+.1f})"
            ns = [x.n for x in ests]
            runs_txt = f"{min(ns)}" if min(ns) == max(ns) else f"{min(ns)}–{max(ns)}"
            spreads = [x.spread for x in ests if x.n >= 2 and math.isfinite(x.spread)]
            spread_txt = _g(float(np.median(spreads)), 2) if spreads else "— (single runs)"
            rows.append([c.label(), c.key.size(), len(r), f"{r.min():g}–{r.max():g}", runs_txt, spread_txt,
                         axis_txt, r_eq, f"{c.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 9 {c.name()}", c.cpu_hours))
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel("r / R")
        ax.set_ylabel("f_lift / (ρ ν²)   (> 0: away from the axis; ± σ_mean)")
        ax.set_title("Lift force on the held sphere (solid: with M g, dashed: force-free; lines through\n"
                     "f(0) = 0, the symmetry value; hollow: a single run)", fontsize=9)
        legend_below(ax)
        fig.tight_layout()
        self.save(fig, "fig09_lift", "Lift force against r/R")
        self.table(["curve", "size", "points", "r/R range", "runs per point",
                    "σ eq. 11 of f/(ρν²), median over points (the paper's error bars)", "f(0)/(ρν²) (must be 0; σ_mean)",
                    "r_eq/R (σ: the lifts drawn within their σ_mean)", "CPU h"], rows)
        self.w("Paper (Fig. 9, R = 25): f > 0 near the axis, one stable zero r_eq, negative and diverging "
               "towards the wall; magnitude grows with Re and a/R; r_eq agrees with r_max of P(r). The paper "
               "gives no number for r_eq in its text (only the curves).")
        self.w()
        for c in self.curves:
            f, e, ests = c.lift()
            zc = c.crossing()
            if zc is not None:
                i = zc.i
                inner, outer = f[i] / e[i], -f[i + 1] / e[i + 1]
                v = (f"{c.name()}: the mean lift crosses zero from + to − between r/R = {c.r[i]:g} "
                     f"({sigmas(inner)}) and {c.r[i + 1]:g} ({sigmas(-outer)}); linear interpolation puts r_eq/R "
                     f"at {zc.fmt()} (σ from drawing every lift within its error; {100 * zc.fraction:.0f} % of "
                     f"the draws cross; first-order σ of the two points alone {zc.linear_error:.3f})")
                # each branch on its own: the outward lift inside r_eq (which makes r_eq an off-axis zero)
                # and the inward lift outside it, by their strongest point
                z = np.where(e > 0, f / np.where(e > 0, e, 1), 0.0)
                out_z = [(zz, rr) for zz, rr in zip(z, c.r) if rr > 0 and zz > 0]
                in_z = [(-zz, rr) for zz, rr in zip(z, c.r) if rr > 0 and zz < 0]
                branch = []
                for name, items in (("outward", out_z), ("inward", in_z)):
                    zb, rb = max(items)
                    branch.append((zb >= 2.0, f"the {name} branch is " + (
                        f"established ({zb:.1f} σ at r/R = {rb:g})" if zb >= 2.0 else
                        f"not yet resolved (at most {zb:.1f} σ, at r/R = {rb:g}"
                        + (", just under 2 σ)" if zb >= 1.95 else ")"))))
                v += ". " + "; ".join(t for _, t in branch)[0].upper() + "; ".join(t for _, t in branch)[1:]
                if not branch[0][0]:
                    zb, rb = max(out_z)
                    pt = [q for q in c.points if q.key.r == rb][0]
                    # σ ∝ t^-½ at the present mean: 2 σ needs (2/z)² times the CPU time spent on the point
                    more = pt.cpu_hours * ((2.0 / zb) ** 2 - 1) if zb > 0 else math.inf
                    v += (", so the off-axis zero, which needs a resolved outward lift near the axis, is not "
                          f"established: at the present mean, 2 σ at r/R = {rb:g} needs about {_g(more, 2)} CPU h "
                          "more (if the mean holds)")
                elif not branch[1][0]:
                    v += ", so the sign change is not established: more runs outside r_eq would tell"
                elif len(c.r) < 4 or 0.0 not in c.r:
                    need = [x for x in (0.0, 0.15, 0.4, 0.6) if x not in c.r]
                    v += (f". The shape of the paper's Fig. 9 (zero on the axis, outward inside r_eq, steeply "
                          f"inward near the wall) cannot be told from {len(c.r)} points; the radii "
                          f"{', '.join(f'{x:g}' for x in need)} would tell")
                else:
                    v += (": a resolved outward lift inside r_eq and inward lift outside it, with the axis "
                          "point: the shape of the paper's Fig. 9")
            else:
                pos = [x.mean / x.error for x, rr in zip(ests, c.r) if rr > 0 and x.error > 0]
                v = (f"{c.name()}: no sign change from + to − at r > 0 in {len(c.r)} points; largest "
                     f"f/σ_mean at r > 0 is {max(pos):+.1f}" if pos else f"{c.name()}: too few points")
                v += (": the lift points to the axis (or is zero within errors) everywhere measured, so "
                      "this sphere focuses on the axis, not on an annulus" if pos and max(pos) < 2 else "")
            self.w(f"- **Verdict:** {v}.")
        self.w()

    def force_convention(self):
        pairs = {}
        for c in self.curves:
            pairs.setdefault((c.key.R, c.key.L, c.key.lc, c.key.re, c.key.a), {})[c.key.mg] = c
        both = {k: v for k, v in pairs.items() if len(v) == 2}
        self.w("## The force on the sphere: force-free (the paper's choice) against M g")
        self.w()
        if not both:
            self.w("No curve measured both ways yet: cannot tell.")
            self.w()
            return
        rows = []
        for (R, L, lc, re, a), d in sorted(both.items()):
            ff, mg = d[False], d[True]
            common = sorted(set(ff.r) & set(mg.r))
            for rr in common:
                qf = [p for p in ff.points if p.key.r == rr][0]
                qg = [p for p in mg.points if p.key.r == rr][0]
                pf, pg = qf.est("lift_force_scaled"), qg.est("lift_force_scaled")
                vf, vg = qf.est("axial_velocity"), qg.est("axial_velocity")
                diff = pg.mean - pf.mean
                de = math.hypot(pg.error, pf.error)
                rows.append([size_text(R, L, lc), f"{re:g}", f"{a:g}", f"{rr:g}", f"{pf.fmt()} ({pf.n})",
                             f"{pg.fmt()} ({pg.n})", f"{pm(diff, de)} ({sigmas(diff / de)})", vf.fmt(), vg.fmt(),
                             f"{qf.cpu_hours + qg.cpu_hours:.2f}"])
        self.table(["size", "Re", "a/R", "r/R", "f/(ρν²) force-free (runs)", "f/(ρν²) with M g (runs)",
                    "with M g − force-free", "v̄_z force-free", "v̄_z with M g", "CPU h"], rows)
        self.w("Errors are σ_mean; v̄_z in lattice units (lc per MPCD time unit). The two conventions run "
               "with the same seeds at each radius; the error of a difference assumes independent runs "
               "(their correlation is not measured).")
        self.w()
        for (R, L, lc, re, a), d in sorted(both.items()):
            zcs = {}
            txt = []
            for mg in (False, True):
                c = d[mg]
                zcs[mg] = c.crossing()
                zc = zcs[mg]
                txt.append(f"{c.key.force()}: " + (f"the mean lift crosses from + to − at r_eq/R = {zc.fmt()}"
                                                    if zc else "no + → − sign change at r > 0"))
            line = f"- Re = {re:g}, a/R = {a:g}, {size_text(R, L, lc)}: " + "; ".join(txt) + "."
            if zcs[False] and zcs[True]:
                dz = zcs[True].r - zcs[False].r
                dze = math.hypot(zcs[True].error, zcs[False].error)
                line += (f" The two r_eq differ by {dz:+.3f} ± {dze:.3f} ({abs(dz) / dze:.1f} σ)"
                         + (": not resolved." if abs(dz) < 2 * dze else "."))
            ff, mg = d[False], d[True]
            dv = []
            for rr in sorted(set(ff.r) & set(mg.r)):
                vf = [p for p in ff.points if p.key.r == rr][0].est("axial_velocity")
                vm = [p for p in mg.points if p.key.r == rr][0].est("axial_velocity")
                dv.append((vm.mean / vf.mean - 1, f"{100 * (vm.mean / vf.mean - 1):+.1f} % at r/R = {rr:g} "
                           f"({abs(vm.mean - vf.mean) / math.hypot(vm.error, vf.error):.0f} σ)"))
            if dv:
                how = ("faster" if all(x > 0 for x, _ in dv) else "slower" if all(x < 0 for x, _ in dv)
                       else "at a different speed")
                line += (f" With M g the held sphere moves {how} along the channel: v̄_z "
                         + ", ".join(t for _, t in dv) + ".")
            line += (" Whether each convention gives the paper's annulus is read off the free sphere's P(r) "
                     "(the annulus verdicts under Fig. 12), not off the held sphere's r_eq alone.")
            self.w(line)
        self.w()

    def fig10(self):
        self.w("## Fig. 10: the exponent m of f_lift ∝ (a/R)^m near the axis; the Re² collapse")
        self.w()

        rows, fits = [], []
        groups: Dict[Tuple, List[Tuple[float, Est]]] = {}
        for c in self.curves:
            for p in c.points:
                if 0 < p.key.r <= 0.2 + 1e-9:
                    groups.setdefault((c.key.R, c.key.L, c.key.lc, c.key.re, c.key.mg, p.key.r), []).append(
                        (c.key.a, p.est("lift_force_scaled"), p.cpu_hours))
        for k, items in sorted(groups.items()):
            items = [(a, e, h) for a, e, h in items if e.mean > 0 and e.error > 0]
            if len({a for a, _, _ in items}) < 2:
                continue
            a = np.array([x[0] for x in items])
            y = np.array([x[1].mean for x in items])
            ye = np.array([x[1].error for x in items])
            fit = fit_power_law(y, a, y_err=ye, absolute_sigma=True)
            fits.append((k, fit))
            cpu = sum(x[2] for x in items)
            rows.append([size_text(*k[:3]), f"{k[3]:g}", "with M g" if k[4] else "force-free", f"{k[5]:g}",
                         len(items),
                         f"{fit.exponents[0]:.2f} ± {fit.exponents_err[0]:.2f}", f"{PAPER['m']}",
                         f"{(fit.exponents[0] - PAPER['m']) / fit.exponents_err[0]:+.1f} σ", f"{cpu:.2f}"])
            self.cost_rows.append((f"Fig. 10 m at r/R = {k[5]:g}, Re = {k[3]:g}, {size_text(*k[:3])}", cpu))
        if rows:
            self.table(["size", "Re", "force", "r/R", "sizes", "m (fit, σ from σ_mean)", "paper m", "difference",
                        "CPU h"], rows)
        else:
            self.w("No held sphere has been run at 0 < r/R ≤ 0.2 with a positive mean lift at two a/R or more yet: "
                   "**cannot tell**. "
                   "It needs the held sphere at r/R = 0.1–0.2 for a/R = 0.3, 0.4, 0.5 at one Re "
                   "(paper: m = 3.13 from r/R ≤ 0.2; finite elements 3.28, Asmolov's asymptotics 4).")
            self.w()
        m = fits[0][1].exponents[0] if fits else PAPER["m"]
        have = [c for c in self.curves]
        if len({c.key.re for c in have}) >= 2 or len({c.key.a for c in have}) >= 2:
            plt = self.plt()
            fig, ax = plt.subplots(figsize=(6, 4))
            for c in have:
                f, e, _ = c.lift()
                s = c.key.re**2 * c.key.a**m
                ax.errorbar(c.r, f / s, e / s, fmt="o-" if c.key.mg else "s--", ms=3, lw=1, capsize=2,
                            label=c.name())
            ax.axhline(0, color="k", lw=0.6)
            ax.set_xlabel("r / R")
            ax.set_ylabel(f"f_lift / (ρν² Re² (a/R)^{m:.2f})")
            ax.set_title(f"Scaling collapse with m = {m:.2f} ({'fitted' if fits else 'paper'})", fontsize=9)
            legend_below(ax)
            fig.tight_layout()
            self.save(fig, "fig10_collapse", "Lift scaled by Re² (a/R)^m")
        self.re_collapse()
        self.w()

    def fig11(self):
        self.w("## Fig. 11: axial velocity v̄_z/u(r) and the lag exponent")
        self.w()
        rows, lag = [], {}
        self.ratio_rows, self.ratio_values = [], {}
        plt = self.plt()
        fig, ax = plt.subplots(figsize=(6, 4))
        drawn = False
        for c in self.curves:
            fl = self.flow_for(c.key)
            if fl is None:
                continue
            R = c.key.R
            ratio, err = [], []
            for p in c.points:
                v = p.est("axial_velocity")
                # the error of u(r) taken as that of u_max, relative (the intercept dominates A − B r²)
                q, qe_v, rel_u = self.lag_ratio(p, parts=True)
                qe = math.hypot(qe_v, q * rel_u)
                ratio.append(q)
                err.append(qe)
                self.ratio_rows.append([c.label(), c.key.size(), f"{p.key.r:g}", pm(q, qe), f"{v.n}",
                                        _g(v.chi2 / (v.n - 1) if v.n > 1 else math.nan, 2),
                                        f"{p.cpu_hours + fl.point.cpu_hours:.2f}"])
                self.ratio_values.setdefault(c.name(), []).append((p.key.r, q, qe, qe_v))
                if p.key.r == 0:
                    l = 1 - v.mean / fl.u_max.mean
                    le = math.hypot(v.error / fl.u_max.mean, v.mean * fl.u_max.error / fl.u_max.mean**2)
                    h = p.cpu_hours + fl.point.cpu_hours
                    lag[(c.key.channel(), c.key.mg, c.key.a)] = (l, le, h, v, fl.u_max)
                    rows.append([c.label(), c.key.size(), v.fmt(), fl.u_max.fmt(), pm(l, le), f"{h:.2f}"])
            ax.errorbar(c.r, ratio, err, fmt="o-" if c.key.mg else "s--", ms=3, lw=1, capsize=2,
                        label=c.name())
            drawn = True
            self.cost_rows.append((f"Fig. 11 {c.name()}", c.cpu_hours + fl.point.cpu_hours))
        if drawn:
            ax.axhline(1, color="k", lw=0.6)
            ax.set_xlabel("r / R")
            ax.set_ylabel("v̄_z / u(r)   (u: Poiseuille run, ± σ_mean)")
            ax.set_title("Axial velocity of the held sphere over the measured flow", fontsize=9)
            legend_below(ax)
            fig.tight_layout()
            self.save(fig, "fig11_axial", "Axial velocity over the local flow")
        else:
            plt.close(fig)
            self.w("No held sphere with a Poiseuille run of the same channel and Re yet: **cannot tell**.")
            self.w()
            return
        self.table(["curve", "size", "r/R", "v̄_z/u(r) (σ_mean of both)", "runs", "χ²/(N−1) of the runs",
                    "CPU h (with its Poiseuille run)"], self.ratio_rows)
        for label, vals in self.ratio_values.items():
            vals.sort()
            z_min = min((1 - v) / e for _, v, e, _ in vals)
            below = z_min > 2
            falling = len(vals) >= 2 and all(vals[i][1] - vals[i + 1][1] > 0 for i in range(len(vals) - 1))
            text = (f"- **Verdict:** {label}: v̄_z/u(r) = " + ", ".join(f"{pm(v, e)} at r/R = {r:g}" for r, v, e, _ in vals)
                    + (f": below 1 everywhere (by {z_min:.0f} σ or more)" if below else ": not below 1 everywhere")
                    + (" and falling towards the wall, as in the paper's Fig. 11" if falling and below else ""))
            near = [x for x in vals if x[0] <= 0.3 + 1e-9]
            if len(near) >= 2 and near[0][0] == 0:
                # the error of u is common to both radii (one Poiseuille run) and cancels in the difference
                (r0, v0, _, e0), (r1, v1, _, e1) = near[0], near[-1]
                d, de = v0 - v1, math.hypot(e0, e1)
                text += (f"; near the axis it falls by {pm(d, de)} from r/R = 0 to {r1:g} (the error of v̄_z "
                         "alone: that of u cancels) "
                         + ("— flat within 2 σ, as the paper's Fig. 11 near the axis" if abs(d) < 2 * de else
                            f"— {d / v0 * 100:.1f} % of its axis value, {sigmas(d / de)}: resolved, and "
                            + ("small, as the paper's nearly horizontal curves near the axis" if d / v0 < 0.05
                               else "larger than the paper's nearly horizontal curves near the axis")))
            elif 0.0 not in [x[0] for x in vals]:
                text += f" (from {len(vals)} radii; the flat part near the axis needs r/R = 0 and 0.15)"
            self.w(text + ".")
        self.w()
        if rows:
            self.table(["curve", "size", "v̄_z(0) (σ_mean)", "u_max of the Poiseuille fit (σ_mean)",
                        "lag 1 − v̄_z(0)/u_max", "CPU h (with its Poiseuille run)"], rows)
            self.w("Velocities in lattice units (lc per MPCD time unit).")
            self.w()

        done = False
        for (ch, mg) in sorted({(k[0], k[1]) for k in lag}):
            items = sorted((k[2], v) for k, v in lag.items() if k[0] == ch and k[1] == mg and v[0] > 0)
            if len(items) >= 2:
                a = np.array([x[0] for x in items])
                y = np.array([x[1][0] for x in items])
                # one Poiseuille run's u_max normalises every lag of the channel, so its error is shared:
                # the fit takes the errors of v̄_z alone, and u_max ± σ_u moves all lags together (the
                # exponent's shift is added as a second error, not fitted away through the power law)
                v = np.array([x[1][3].mean for x in items])
                sv = np.array([x[1][3].error for x in items])
                u = items[0][1][4]
                fit = fit_power_law(1 - v / u.mean, a, y_err=sv / u.mean, absolute_sigma=True)
                ex, stat = fit.exponents[0], fit.exponents_err[0]
                shifted = [fit_power_law(1 - v / (u.mean + d), a, y_err=sv / u.mean).exponents[0]
                           for d in (u.error, -u.error)]
                shared = abs(shifted[0] - shifted[1]) / 2
                exe = math.hypot(stat, shared)
                cpu = sum(x[1][2] for x in items) - (len(items) - 1) * self.flows[ch].point.cpu_hours
                self.w(f"- **Verdict (lag exponent):** Re = {ch[3]:g}, {'with M g' if mg else 'force-free'}, "
                       f"{size_text(*ch[:3])}: 1 − v̄_z(0)/u_max ∝ (a/R)^{ex:.2f} ± {exe:.2f} from {len(items)} "
                       f"sizes a/R (σ_mean: {stat:.2f} from v̄_z, {shared:.2f} from the u_max all of them share"
                       f"{f'; χ² {fit.chi2:.1f} for {fit.dof} dof' if fit.dof else ''}); paper 1.68: "
                       f"{'agrees' if abs(ex - 1.68) < 2 * exe else 'disagrees'} ({sigmas((ex - 1.68) / exe)}); "
                       f"{cpu:.2f} CPU h.")
                done = True
        if not done:
            self.w("**Lag exponent: cannot tell** — it needs the held sphere on the axis at two a/R or more "
                   "(paper: 1 − v̄_z(0)/u_max ∝ (a/R)^1.68).")
        self.w()
        self.w("Paper: v̄_z/u(r) < 1 everywhere, flat near the axis, falling towards the wall, more for larger "
               "spheres.")
        self.w()

    def fig12(self):
        from . import boltzmann as bz

        self.w("## Figs. 12 and 7: Boltzmann P(r) from the lift force; r_max and b")
        self.w()
        usable = []
        for c in self.curves:
            _, e, _ = c.lift()
            if c.r[0] != 0 or len(c.r) < 3 or not np.all(np.isfinite(e)):
                continue
            usable.append(c)
        if not usable:
            self.w("No lift curve that starts at the axis with three points or more yet: **cannot tell**.")
            self.w()
            return
        plt = self.plt()
        fig, ax = plt.subplots(figsize=(6, 4))
        rows = []
        for c in usable:
            R, a = c.key.R, c.key.a * c.key.R
            scale = np.array([float(p.rows[0]["density"]) * float(p.rows[0]["nu"]) ** 2 for p in c.points])
            f, e, _ = c.lift()
            # f(0) = 0 by symmetry (usable curves start on the axis)
            table = bz.LiftForceTable(c.r * R, f * scale, e * scale).with_zero_axis_force()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                unc = bz.boltzmann_uncertainty(table, 1.0, bz.accessible_radius(R, a), method="linear",
                                               n_samples=BOLTZMANN_SAMPLES, rng=BOLTZMANN_SEED)
            self.boltzmann[c.key.curve()] = unc
            rr = unc.r_eval
            W = unc.pdf * R**2
            line, = ax.plot(rr / R, W, "-" if c.key.mg else "--", lw=1.2, label=f"Boltzmann, {c.name()}")
            ax.fill_between(rr / R, np.maximum(unc.pdf - unc.pdf_error, 0) * R**2, (unc.pdf + unc.pdf_error) * R**2,
                            color=line.get_color(), alpha=0.2, lw=0)
            # the radii the lift was measured at: the curve between them is the linear interpolation
            # (one row of ticks per curve, so that none hides another's)
            ax.plot(c.r, np.full(c.r.shape, 0.03 + 0.045 * len(rows)), "|", ms=9, mew=1.5, color=line.get_color(),
                    transform=ax.get_xaxis_transform(), clip_on=False)
            law = self.paper_width(c)
            law_txt = "—"
            if math.isfinite(unc.fwhm) and unc.fwhm_error > 0:
                z = (unc.fwhm / R - law) / (unc.fwhm_error / R)
                rel = unc.fwhm_error / unc.fwhm
                law_txt = f"{law:.3f} ({sigmas(z)}: " + (
                    "disagrees" if abs(z) >= 2 else "agrees" if rel < 0.25 else
                    f"consistent, but b is known only to ± {100 * rel:.0f} %") + ")"
            rows.append([c.label(), c.key.size(), pm(unc.r_max / R, unc.r_max_error / R),
                         pm(unc.fwhm / R, unc.fwhm_error / R) if math.isfinite(unc.fwhm) else "—",
                         law_txt, f"{c.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 12 Boltzmann {c.name()}", c.cpu_hours))
        # the free runs next to them
        comp_rows, annuli = [], []
        for p in self.free:
            R, a = p.key.R, p.key.a * p.key.R
            # the centre cannot pass R − a; clipped as the run's own r_max and b are (sweep._free_derived)
            runs = [np.clip(p.series(i)["r"], None, R - a) for i in range(p.n)]
            r = np.concatenate(runs)
            P = kde.radial_kde(r[r > 0], r_outer=R - a)
            taus = [autocorrelation_time(x).tau_int for x in runs]
            block = max(1, int(math.ceil(2 * max(taus))))
            lo, hi, _ = kde.radial_kde_band(runs, R - a, P.bandwidth, block, P.r, seed=BOLTZMANN_SEED)
            line, = ax.plot(P.r / R, P.P * R**2, ":", lw=1.5,
                            label=f"free runs, Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}, "
                                  f"{p.key.size()} ({p.n} run{'s' if p.n != 1 else ''}; KDE, band: block "
                                  f"bootstrap, {r.size // block} blocks of 2 τ_int)")
            ax.fill_between(P.r / R, lo * R**2, hi * R**2, color=line.get_color(), alpha=0.12, lw=0,
                            hatch="..")
            rm, b = p.est("r_max", 1.0 / R), p.est("b", 1.0 / R)
            # an annulus: the pooled P(r) peaks off the axis, the band's lower edge at the peak above
            # its upper edge on the axis (Figs. 5-7 show one for every size and Re)
            k = int(np.argmax(P.P))
            annuli.append((p, P.r[k] / R, bool(P.r[k] > 0 and lo[k] > hi[0]), lo[k] * R**2, hi[0] * R**2))
            match = [c for c in usable if c.key.curve()[1:] == p.key.curve()[1:]]
            dist = "no lift curve of the same point"
            if match:
                unc = self.boltzmann[match[0].key.curve()]
                cmp = bz.compare_with_samples(unc.distribution, r[r > 0], block_size=block, rng=BOLTZMANN_SEED)
                dist = (f"L1 = {cmp.l1:.3f} ± {cmp.l1_error:.3f}; from noise alone "
                        f"{cmp.l1_null_mean:.3f} ± {cmp.l1_null_std:.3f}: "
                        + ("agree" if cmp.l1 <= cmp.l1_null_mean + 3 * cmp.l1_null_std + 2 * cmp.l1_error
                           else "disagree"))
            comp_rows.append([f"Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}", p.key.size(), p.n,
                              f"{rm.mean:.3f} (σ eq. 11 {_g(rm.spread, 2)})", f"{b.mean:.3f} (σ eq. 11 {_g(b.spread, 2)})",
                              dist, f"{p.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 12 free Re = {p.key.re:g} a/R = {p.key.a:g} {p.key.force()}", p.cpu_hours))
        ax.set_xlabel("r / R")
        ax.set_ylabel("P(r) R²  (per unit cross-section area)")
        ax.set_title("Boltzmann P(r) of the lift force, ∫ P 2πr dr = 1 (band: ± σ from σ_mean of the lift,\n"
                     "cut at 0; ticks: the radii the lift was measured at; P = 0 beyond R − a)", fontsize=9)
        legend_below(ax)
        ax.set_xlim(0, 1)
        fig.tight_layout()
        self.save(fig, "fig12_boltzmann", "Boltzmann P(r) and free runs")
        self.table(["lift curve", "size", "r_max/R (Boltzmann; σ: sampled lift errors)",
                    "b/R (Boltzmann FWHM; σ: sampled lift errors)",
                    "paper's b/R carried to this size", "CPU h"], rows)
        self.w("r_max of the Boltzmann P(r) is r_eq of Fig. 9 where the well is off the axis; its σ is "
               "larger because the draws whose lift has no off-axis zero (the fraction Fig. 9 gives) put the "
               "maximum on the axis, while the σ of r_eq is taken over the draws that cross. Beyond the last "
               "measured radius the lift is extrapolated linearly to R − a.")
        self.w()
        self.w("The paper's width law, b/R = 0.314 (a/R)^−1.75 Re^−0.92 at its size, is carried to another "
               "size by the thermal width of a well whose depth scales as ρν²R: b/R ∝ (kBT/(ρν²R))^½ "
               f"(SPEC §8), with the paper's ρ = n/lc³ = {PAPER_FLUID['n']:g}/{PAPER_FLUID['lc']:g}³, "
               f"R = {PAPER_FLUID['R']:g} and ν = {self.paper_nu():.4g} ("
               + ("measured at its resolution by the anchors; and, like with like, at the paper's nominal "
                  "Re = Re / (ν_formula/ν)², the Re its flow really had here" if self.paper_nu_measured() else
                  "Table 1's formula value; no anchor has measured it") + ").")
        self.w()
        if comp_rows:
            self.table(["free point", "size", "runs", "r_max/R (KDE)", "b/R (KDE)", "distance to Boltzmann", "CPU h"],
                       comp_rows)
        else:
            self.w("No free runs yet: the Boltzmann-versus-free comparison (paper Fig. 12) **cannot tell**.")
            self.w()
        self.w("Paper: the Boltzmann P(r) of the interpolated lift force reproduces the simulated P(r) "
               "(Fig. 12); b/R = 0.314 (a/R)^−1.75 Re^−0.92 at R = 25 (the printed 7.84 read as b in "
               "the paper's length unit, R = 25, see the conventions above).")
        self.w()
        self.annulus_verdict(annuli)
        self.width_exponents(usable)

    def paper_nu_measured(self) -> bool:
        return any(p.key.R == PAPER_FLUID["R"] and p.key.lc == PAPER_FLUID["lc"] for p in self.points)

    def paper_nu(self, formula: bool = False) -> float:
        """ν of the paper's fluid: measured where an anchor ran it, else Table 1's formula value
        (`formula`: the kinetic-theory value the anchors' runs give, else Table 1's)."""
        for p in self.points:
            if p.key.R == PAPER_FLUID["R"] and p.key.lc == PAPER_FLUID["lc"]:
                return float(p.rows[0]["nu_formula" if formula else "nu"])
        return PAPER_FLUID["nu_formula"]

    def paper_width(self, c: "Curve") -> float:
        """b/R of the paper's law (R = 25) carried to the size of curve `c` (SPEC §8)."""
        lc, n, R = PAPER_FLUID["lc"], PAPER_FLUID["n"], PAPER_FLUID["R"]
        depth_paper = n / lc**3 * self.paper_nu() ** 2 * R
        row = c.points[0].rows[0]
        depth_here = float(row["density"]) * float(row["nu"]) ** 2 * c.key.R
        # like with like: the paper's nominal Re ran at the realised Re × (ν_formula/ν)²; a curve here at
        # realised Re is set beside the paper's law at nominal Re / (ν_formula/ν)²
        re_paper = c.key.re / (self.paper_nu(formula=True) / self.paper_nu()) ** 2 \
            if self.paper_nu_measured() else c.key.re
        law = PAPER["b_prefactor_read"] * c.key.a ** PAPER["b_exponent_a"] * re_paper ** PAPER["b_exponent_re"]
        return law * math.sqrt(depth_paper / depth_here)

    def annulus_verdict(self, annuli):
        """Item 5 of issue 30: does each force convention give the paper's annulus (Figs. 5-7)?"""
        if not annuli:
            self.w("- **Annulus: cannot tell** — no free runs yet. The paper's Figs. 5–7 show the free sphere "
                   "on an annulus (P(r) peaked off the axis) at the sizes and Re they show (a/R = 0.2–0.5, "
                   "Re = 20 and 40); the campaign's free points tell which force convention gives one.")
            self.w()
            return
        found = {}
        for p, r_pk, ring, lo_pk, hi_0 in annuli:
            found.setdefault(p.key.mg, []).append(ring)
            self.w(f"- **Annulus** (free sphere, Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}, "
                   f"{p.key.size()}): the pooled P(r) peaks at r/R = {r_pk:.2f}; "
                   + (f"the lower edge of its band there ({lo_pk:.2f}) is above the upper edge on the axis "
                      f"({hi_0:.2f}): **an annulus**, as in the paper's Figs. 5–7." if ring else
                      f"the band at the peak (lower edge {lo_pk:.2f}) overlaps the band on the axis (upper "
                      f"edge {hi_0:.2f}): **no annulus resolved**" +
                      (" (P(r) is largest on the axis)." if r_pk == 0 else "; longer runs would tell.")))
        said = []
        for mg in sorted(found):
            name = "with M g" if mg else "force-free"
            rings = found[mg]
            said.append(f"{name}: " + ("an annulus at every free point run" if all(rings) else
                                       "no annulus at any free point run" if not any(rings) else
                                       f"an annulus at {sum(rings)} of {len(rings)} free points"))
        self.w("- **Which convention gives the paper's picture** (an annulus in Figs. 5–7, an off-axis "
               "r_eq in Fig. 9): " + "; ".join(said) + ". The r_eq of each convention is in the force "
               "section above.")
        self.w()

    def width_exponents(self, usable: List["Curve"]):
        """Fig. 7 from the Boltzmann route: b/R = A (a/R)^α Re^β per force convention and size."""

        groups: Dict[Tuple, List[Tuple[float, float, float, float]]] = {}
        for c in usable:
            unc = self.boltzmann[c.key.curve()]
            if math.isfinite(unc.fwhm) and math.isfinite(unc.fwhm_error) and unc.fwhm_error > 0:
                groups.setdefault((c.key.R, c.key.lc, c.key.mg), []).append(
                    (c.key.a, c.key.re, unc.fwhm / c.key.R, unc.fwhm_error / c.key.R))
        said = False
        for (R, lc, mg), items in sorted(groups.items()):
            a = np.array([x[0] for x in items])
            re = np.array([x[1] for x in items])
            b = np.array([x[2] for x in items])
            be = np.array([x[3] for x in items])
            n_a, n_re = len(set(a)), len(set(re))
            force = "with M g" if mg else "force-free"
            if n_a >= 2 and n_re >= 2 and len(items) >= 3:
                fit = fit_power_law(b, a, re, y_err=be, absolute_sigma=True)
                (al, be_), (ale, bee) = fit.exponents, fit.exponents_err
                self.w(f"- **Width exponents** (Boltzmann route, R = {R:g}, {force}, {len(items)} curves): "
                       f"b/R ∝ (a/R)^{al:.2f} ± {ale:.2f} Re^{be_:.2f} ± {bee:.2f}; paper −1.75 and −0.92: "
                       f"{(al + 1.75) / ale:+.1f} σ and {(be_ + 0.92) / bee:+.1f} σ.")
                said = True
            elif n_a >= 2:
                for r0 in sorted(set(re)):
                    m = re == r0
                    if len(set(a[m])) < 2:
                        continue
                    fit = fit_power_law(b[m], a[m], y_err=be[m], absolute_sigma=True)
                    al, ale = fit.exponents[0], fit.exponents_err[0]
                    self.w(f"- **Width exponent in a/R** (Boltzmann route, R = {R:g}, Re = {r0:g}, {force}, "
                           f"{int(m.sum())} sizes): b/R ∝ (a/R)^{al:.2f} ± {ale:.2f}; paper −1.75: "
                           f"{(al + 1.75) / ale:+.1f} σ. The Re exponent needs one size at two Re.")
                    said = True
        if not said:
            self.w("- **Width exponents: cannot tell yet** — they need lift curves with a finite Boltzmann width "
                   "at two sphere sizes or more (and two Re for the Re exponent).")
        self.w()

    def error_time(self):
        self.w("## Error against run time")
        self.w()
        self.w("For a point with N runs of S samples, the first n samples of each of its first k runs give the "
               "error of the mean (Σ εᵢ(n)²)^½/k (blocking) at the CPU time k·(n/S)·(CPU seconds of a run; the ν "
               "calibration, paid once per fluid and not per error, is left out), for "
               "k = 1 … N and four n from 32 to S (the parts overlap, so the points are correlated), times the "
               "factor the point's pool scales σ_mean by (header), so that the last point is the tables' "
               "σ_mean. The fit "
               "σ = A t^−½ predicts the CPU time a target error needs; the free exponent checks that the point "
               "is in the t^−½ regime (−0.5 within its error).")
        self.w()
        series = []
        for c in self.curves:
            for p in c.points:
                if p.key.r in (0.0, 0.3):
                    series.append((f"{c.name()}, r/R = {p.key.r:g}: f/(ρν²)", p, "lift_force",
                                   1.0 / (float(p.rows[0]["density"]) * float(p.rows[0]["nu"]) ** 2),
                                   p.inflation("lift_force_scaled")))
        for p in self.free:
            series.append((f"free Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}, {p.key.size()}: ⟨r⟩/R",
                           p, "r", 1.0 / p.key.R, 1.0))
        rows, handles = [], []
        plt = self.plt()
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for label, p, col, scale, k in series:
            sw = _error_against_time(p, col, scale)
            if sw is None:
                continue
            t, err, A, expo, expo_err, err_e = sw
            err, err_e, A = err * k, err_e * k, A * k
            pts = ax.errorbar(t / 3600, err, err_e, fmt="o", ms=4, capsize=2, label=label)
            handles.append(pts)
            color = pts[0].get_color()
            ok = math.isfinite(expo) and abs(expo + 0.5) <= max(2 * expo_err, 0.1)
            tt = np.geomspace(t.min(), t.max(), 20)
            # A in units of the observable × CPU h^½ (t is plotted in CPU hours)
            handles += ax.plot(tt / 3600, A / np.sqrt(tt), "-", lw=0.8, color=color,
                               label=f"    its fit σ = A t^−½, A = {A / 60:.3f} CPU h^½; free exponent "
                                     f"{expo:.2f} ± {expo_err:.2f}"
                                     + ("" if ok else " (not −½: the prediction is unreliable)"))
            tx = np.geomspace(t.max(), t.max() * 8, 10)
            ax.plot(tx / 3600, A / np.sqrt(tx), ":", lw=0.8, color=color)
            preds = []
            for target in (0.1, 0.05) if col == "lift_force" else (0.01, 0.005):
                pred = f"{target:g} in {(A / target) ** 2 / 3600:.2f}"
                if not ok and math.isfinite(expo) and expo < 0:
                    # the free fit's prediction beside it: err ∝ t^expo through the last point
                    t_free = t[-1] * (target / err[-1]) ** (1.0 / expo)
                    pred += f" (with the free exponent: {_g(t_free / 3600, 2)})"
                preds.append(pred)
            if not ok:
                preds[-1] += ("; the error has not settled into t^−½ on these few blocks, so the blocking "
                              "error of this point may itself be low")
            rows.append([label, f"{_g(err[-1], 2)} after {t[-1] / 3600:.2f} CPU h",
                         f"{expo:.2f} ± {expo_err:.2f}"] + preds)
        if not rows:
            plt.close(fig)
            self.w("No series long enough yet (32 samples a run at least).")
            self.w()
            return
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU hours spent on the point")
        ax.set_ylabel("σ_mean of f/(ρν²)" + (" or ⟨r⟩/R" if self.free else "")
                      + "  (bars: error of the blocking error)")
        ticks = [x for x in (0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50)
                 if ax.get_xlim()[0] <= x <= ax.get_xlim()[1]]
        ax.set_xticks(ticks, [f"{x:g}" for x in ticks])
        ax.yaxis.set_major_formatter(lambda y, _: f"{y:g}")
        ax.yaxis.set_minor_formatter(lambda y, _: f"{y:g}" if round(y / 10 ** math.floor(math.log10(y))) in (2, 5)
                                     else "")
        ax.set_title("Error of the main observables against CPU time (dotted: extrapolation)", fontsize=9)
        legend_below(ax, handles)
        fig.tight_layout()
        self.save(fig, "error_vs_time", "Error against CPU time")
        self.table(["observable", "σ_mean now", "free exponent (−0.5 expected)",
                    "CPU h to a target error (fit σ = A t^−½)", "CPU h to half that target"], rows)

    @staticmethod
    def spec_ratio(a_cells: float) -> float:
        """The lift ratio SPEC §8 expects of a sphere of `a_cells` cells against the paper's 6: 10 % low
        at 3.6 cells, 20 % at 2.4 (linear between, held at the ends)."""
        return float(np.clip(0.8 + (a_cells - 2.4) / 1.2 * 0.1, 0.8, 0.9))

    def _resolution_confounds(self, pairs) -> str:
        """What else differs between the two sizes of each pair than the cells per sphere."""
        small, big = pairs[0]
        parts = [f"the anchors ({big.key.size()}) differ from the reduced campaign ({small.key.size()}) in more "
                 f"than the cells per sphere (a = {small.key.a * small.key.R / small.key.lc:.1f} against "
                 f"{big.key.a * big.key.R / big.key.lc:.1f} lc)"]
        if small.key.L / small.key.R != big.key.L / big.key.R:
            parts.append(f"the channel is {small.key.L / small.key.R:g} R against {big.key.L / big.key.R:g} R long "
                         "(the paper's is 10 R)")
        fs, fb = self.flow_for(small.key), self.flow_for(big.key)
        if fs and fb:
            parts.append(f"Ma is {fs.mach:.2f} against {fb.mach:.2f}")
        gaps = sorted({(b.key.r, (1 - b.key.r - b.key.a) * s.key.R / s.key.lc,
                        (1 - b.key.r - b.key.a) * b.key.R / b.key.lc) for s, b in pairs})
        near = [g for g in gaps if g[1] < 2.0]
        if near:
            parts.append("near the wall the gap R − r − a is " + ", ".join(
                f"{gs:.1f} against {gb:.1f} cells at r/R = {r:g}" for r, gs, gb in near)
                + ", so a ratio there also measures how the thin gap is resolved, not only the a³ of SPEC §8")
        return "; ".join(parts)[0].upper() + "; ".join(parts)[1:] + ". A ratio is a measured bias only where both lifts are resolved (> 2 σ)."

    def lag_ratio(self, p: Point, parts: bool = False):
        """v̄_z/u(r) of a held-sphere point with its error (u from the Poiseuille run of its channel;
        the error of u taken as that of u_max, relative), or None without that run. With `parts`:
        (ratio, its error from v̄_z alone, the relative error of u, which every radius of the channel
        shares)."""
        fl = self.flow_for(p.key)
        if fl is None:
            return None
        v = p.est("axial_velocity")
        u = float(fl.u(p.key.r * p.key.R))
        q, rel_u = v.mean / u, fl.u_max.error / fl.u_max.mean
        if parts:
            return q, v.error / u, rel_u
        return q, math.hypot(v.error / u, q * rel_u)

    def same_point_pairs(self, differ: str):
        """Pairs of held-sphere points that differ only in `differ` ("L", "size": R and lc, or "re"),
        the smaller value first."""
        held = [p for p in self.points if p.key.kind == "constrained"]
        out = []
        for i, p in enumerate(held):
            for q in held[i + 1:]:
                a, b = p.key, q.key
                if (a.a, a.r, a.mg) != (b.a, b.r, b.mg):
                    continue
                if differ == "L" and (a.re, a.R, a.lc) == (b.re, b.R, b.lc) and a.L / a.R != b.L / b.R:
                    out.append((p, q) if a.L < b.L else (q, p))
                if differ == "size" and a.re == b.re and (a.R, a.lc) != (b.R, b.lc):
                    out.append((p, q) if a.R < b.R else (q, p))
                if differ == "re" and (a.R, a.L, a.lc) == (b.R, b.L, b.lc) and a.re != b.re:
                    out.append((p, q) if a.re < b.re else (q, p))
        return out

    def re_collapse(self):
        """The Re² scaling of Fig. 10: f(Re₂)/f(Re₁) = (Re₂/Re₁)^n with n = 2 expected, per point
        whose lift is resolved at both Re."""
        pairs = [(lo, hi) for lo, hi in self.same_point_pairs("re") if lo.key.r > 0]  # f(0) = 0 by symmetry
        if not pairs:
            self.w("**Verdict (Re² collapse): cannot tell** — it needs one a/R at two Re (the campaign's "
                   "Re = 10 sweeps).")
            return
        rows, ns = [], []
        for lo, hi in pairs:
            fl, fh = lo.est("lift_force_scaled"), hi.est("lift_force_scaled")
            resolved = abs(fl.mean) > 2 * fl.error and abs(fh.mean) > 2 * fh.error and fl.mean * fh.mean > 0
            q = fh.mean / fl.mean if fl.mean else math.nan
            if resolved:
                # n = ln(f_hi/f_lo)/ln(Re_hi/Re_lo); its error from the relative errors of both lifts
                n = math.log(q) / math.log(hi.key.re / lo.key.re)
                ne = math.hypot(fl.error / fl.mean, fh.error / fh.mean) / math.log(hi.key.re / lo.key.re)
                ns.append((n, ne))
                n_txt = f"{n:.2f} ± {ne:.2f} ({(n - 2) / ne:+.1f} σ from 2)"
            else:
                n_txt = "lift not resolved at both Re (or of opposite sign): cannot tell"
            rows.append([f"a/R = {lo.key.a:g}, r/R = {lo.key.r:g}, {lo.key.force()}", lo.key.size(),
                         f"Re = {lo.key.re:g}: {fl.fmt()}", f"Re = {hi.key.re:g}: {fh.fmt()}",
                         f"{q:.2f} (Re² gives {(hi.key.re / lo.key.re) ** 2:.2f})", n_txt,
                         f"{lo.cpu_hours + hi.cpu_hours:.2f}"])
        used = {id(p): p for pair in pairs for p in pair}
        self.cost_rows.append(("Fig. 10 Re² collapse", sum(p.cpu_hours for p in used.values())))
        self.table(["point", "size", "f/(ρν²) at the lower Re", "f/(ρν²) at the higher Re", "ratio",
                    "n of f ∝ Re^n", "CPU h"], rows)
        if ns:
            n, ne = weighted_mean(ns)
            self.w(f"**Verdict (Re² collapse):** n = {n:.2f} ± {ne:.2f} (weighted mean of {len(ns)} resolved "
                   f"point{'s' if len(ns) > 1 else ''}; paper: f ∝ Re², n = 2): "
                   + (f"agrees ({(n - 2) / ne:+.1f} σ)." if abs(n - 2) < 2 * ne else
                      f"disagrees by {(n - 2) / ne:+.1f} σ."))
        else:
            self.w("**Verdict (Re² collapse): cannot tell** — no point has its lift resolved (> 2 σ) at both Re; "
                   "more runs at the Re = 10 points would tell.")

    def length_check(self):
        self.w("## Channel length: L = 4 R against 10 R")
        self.w()
        pairs = self.same_point_pairs("L")
        if not pairs:
            self.w("No point run at two channel lengths yet: **cannot tell** whether L = 4 R (the reduced "
                   "campaign's, 2.5 times cheaper than the paper's 10 R) changes the lift. The campaign's "
                   "`length-check` sweep runs the largest sphere at L = 10 R.")
            self.w()
            return
        rows = []
        for short, long_ in pairs:
            fs, fl = short.est("lift_force_scaled"), long_.est("lift_force_scaled")
            d, de = fl.mean - fs.mean, math.hypot(fl.error, fs.error)
            rows.append([f"Re = {short.key.re:g}, a/R = {short.key.a:g}, r/R = {short.key.r:g}, {short.key.force()}",
                         f"{short.key.L / short.key.R:g} R: {fs.fmt()}", f"{long_.key.L / long_.key.R:g} R: {fl.fmt()}",
                         f"{d:+.3g} ± {de:.2g} ({abs(d) / de:.1f} σ)",
                         "harmless (within 2 σ)" if abs(d) < 2 * de else "NOT harmless",
                         f"{short.cpu_hours + long_.cpu_hours:.2f}"])
            self.cost_rows.append((f"length check a/R = {short.key.a:g}", short.cpu_hours + long_.cpu_hours))
        self.table(["point", "f/(ρν²) short", "f/(ρν²) long", "long − short", "verdict", "CPU h"], rows)

    def resolution(self):
        self.w("## Resolution bias: the reduced size against the paper's resolution")
        self.w()
        pairs = self.same_point_pairs("size")
        if not pairs:
            self.w("No held-sphere point at both sizes yet: the reduced campaign's resolution bias **cannot be "
                   "told** (SPEC §8 expects the lift 10–20 % low at a = 2.4–3.6 lc). The `anchors` campaign "
                   "runs a/R = 0.3 at R = 25, lc = 1.25 at three radii around r_eq.")
            self.w()
            return
        self.w(self._resolution_confounds(pairs))
        self.w()
        rows = []
        for small, big in pairs:
            fs, fb = small.est("lift_force_scaled"), big.est("lift_force_scaled")
            if abs(fb.mean) > 2.0 * fb.error and abs(fs.mean) > 2.0 * fs.error:
                ratio = fs.mean / fb.mean
                ratio_txt = pm(ratio, abs(ratio) * math.hypot(fs.error / fs.mean, fb.error / fb.mean))
            else:
                ratio_txt = "— (a lift below 2 σ)"
            qs, qb = self.lag_ratio(small), self.lag_ratio(big)
            lag_txt = (f"{pm(*qs)} / {pm(*qb)} (difference {sigmas((qs[0] - qb[0]) / math.hypot(qs[1], qb[1]))})"
                       if qs and qb else "— (no Poiseuille run of both channels)")
            rows.append([f"Re = {small.key.re:g}, a/R = {small.key.a:g}, r/R = {small.key.r:g}, {small.key.force()}",
                         f"{small.key.size()}: {fs.fmt()}", f"{big.key.size()}: {fb.fmt()}",
                         pm(fs.mean - fb.mean, math.hypot(fs.error, fb.error)),
                         ratio_txt, lag_txt, f"{small.cpu_hours + big.cpu_hours:.2f}"])
            self.cost_rows.append((f"resolution a/R = {small.key.a:g} r/R = {small.key.r:g}",
                                   small.cpu_hours + big.cpu_hours))
        self.table(["point", "f/(ρν²) reduced (σ_mean)", "f/(ρν²) paper resolution (σ_mean)",
                    "reduced − paper resolution", "ratio reduced / paper resolution",
                    "v̄_z/u(r) reduced / paper resolution", "CPU h"], rows)
        # A ratio is a measured bias only where the paper-size lift itself is resolved (> 2 σ);
        # elsewhere the difference says whether the two sizes agree, not by how much they differ.
        said, ratios = [], []
        for small, big in pairs:
            fs, fb = small.est("lift_force_scaled"), big.est("lift_force_scaled")
            diff, err = fs.mean - fb.mean, math.hypot(fs.error, fb.error)
            z = abs(diff) / err if err > 0 else math.inf
            where = f"r/R = {small.key.r:g}"
            if abs(fb.mean) > 2.0 * fb.error and abs(fs.mean) > 2.0 * fs.error:
                ratio = fs.mean / fb.mean
                rerr = abs(ratio) * math.hypot(fs.error / fs.mean, fb.error / fb.mean)
                ratios.append((ratio, rerr))
                said.append(f"{where}: the reduced lift is {pm(ratio, rerr)} times the one at the paper's resolution (the sizes "
                            f"differ by {z:.1f} σ)")
            else:
                weak, which = (fb, "at the paper's resolution") if abs(fb.mean) <= 2.0 * fb.error else (fs, "reduced")
                blind = 0.2 * abs(fb.mean) < err
                said.append(f"{where}: the sizes are consistent ({z:.1f} σ apart, difference {pm(diff, err)}), "
                            f"but the lift {which} ({weak.fmt()}) is not resolved, so no ratio is measured"
                            + (f"; a 10–20 % bias would be {0.1 * abs(fb.mean):.2g}–{0.2 * abs(fb.mean):.2g} "
                               "here, below the difference's error: this point cannot see it yet" if blind else ""))
        text = "- **Verdict (resolution):** " + "; ".join(said) + ". "
        if ratios:
            q, qe = weighted_mean(ratios)
            small = pairs[0][0]
            expect = self.spec_ratio(small.key.a * small.key.R / small.key.lc)
            from_one, from_spec = (q - 1) / qe, (q - expect) / qe
            text += (f"**Measured** ratio reduced / paper resolution: {pm(q, qe)} ({len(ratios)} point"
                     f"{'s' if len(ratios) > 1 else ''} with both lifts resolved), {sigmas(from_one)} from 1 "
                     f"(no bias) and {sigmas(from_spec)} from the {expect:.2f} that SPEC §8 expects at "
                     f"a = {small.key.a * small.key.R / small.key.lc:.1f} lc: "
                     + ("a bias, " + ("the reduced lift stronger" if q > 1 else "the reduced lift weaker")
                        if abs(from_one) >= 2 else
                        "no bias resolved; " + ("SPEC's expectation is excluded at 2 σ"
                                                 if abs(from_spec) >= 2 else
                                                 f"SPEC's expectation is not excluded either: an error of "
                                                 f"{(1 - expect) / 2:.2g} on the ratio would tell the two apart"))
                     + ".")
        else:
            text += ("**Cannot tell** the bias yet: it needs a point where the lift is resolved at both sizes "
                     "(nearer the wall, where the lift is stronger, or more runs; paper-size points so far: "
                     "r/R = " + ", ".join(f"{big.key.r:g}" for _, big in pairs) + ").")
        self.w(text)
        lags = [(self.lag_ratio(a, parts=True), self.lag_ratio(b, parts=True)) for a, b in pairs]
        lags = [(qs, qb) for qs, qb in lags if qs and qb]
        if lags:
            # the v̄_z errors average down over the radii; the two channels' u errors are common to all
            # radii, so they enter once, not averaged
            d, de_v = weighted_mean([(qs[0] - qb[0], math.hypot(qs[1], qb[1])) for qs, qb in lags])
            common = math.hypot(np.mean([qs[0] for qs, _ in lags]) * lags[0][0][2],
                                np.mean([qb[0] for _, qb in lags]) * lags[0][1][2])
            de = float(math.hypot(de_v, common))
            self.w(f"- **Verdict (resolution, axial velocity):** v̄_z/u(r) reduced − paper resolution = {pm(d, de)} "
                   f"(weighted over {len(lags)} radii, {sigmas(d / de)}): "
                   + ("the coarser sphere lags the flow " + ("less" if d > 0 else "more") + ", by "
                      f"{abs(d) * 100:.1f} % of u(r)" + (" — as a hydrodynamic radius a fraction of a cell "
                                                         "below a would make it (SPEC §8)" if d > 0 else "")
                      if abs(d) >= 2 * de else "no difference resolved") + ".")
        self.w()

    def costs(self):
        self.w("## What each figure cost")
        self.w()
        self.w(f"CPU hours of the runs behind each figure (calibration included). A run serves several "
               f"figures (a held sphere's run gives Figs. 9–12, a Poiseuille run Figs. 2 and 11), so the rows "
               f"add up to more than the {sum(p.cpu_hours for p in self.points):.2f} CPU h of all runs.")
        self.w()
        self.table(["figure / curve", "CPU h"], [[n, f"{h:.2f}"] for n, h in self.cost_rows])

    def build(self) -> str:
        self.header()
        self.units()
        self.sizes()
        self.fig02()
        self.fig09()
        self.force_convention()
        self.fig10()
        self.fig11()
        self.fig12()
        self.length_check()
        self.resolution()
        self.error_time()
        self.costs()
        return "\n".join(self.lines).rstrip() + "\n"


def make_reproduction(inputs: Sequence[str], out: str = "docs") -> str:
    """Write ``out/reproduction.md`` and ``out/reproduction/*.png`` from the results under `inputs`.

    The figure folder is emptied first, so that it holds only what this report drew.
    Returns the path of the markdown file.
    """

    points = load_points(inputs)
    if not points:
        raise ParameterError(f"invalid input {', '.join(map(str, inputs))}: no campaign results (runs.csv) "
                             "found; run `mpcflow reproduce CAMPAIGN` first")
    fig_dir = os.path.join(out, FIG_DIR)
    if os.path.isdir(fig_dir):
        shutil.rmtree(fig_dir)
    rep = _Report(points, out)
    text = rep.build()
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, REPORT)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path
