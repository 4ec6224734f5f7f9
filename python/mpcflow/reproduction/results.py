"""Campaign results as points, curves and flows: loading ``runs.csv``, grouping runs by their
physical scene, pooled χ², and the zero crossing r_eq of a lift curve."""

from __future__ import annotations

import dataclasses
import glob
import math
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..campaign import RUNS_CSV, read_runs, read_series, row_cpu_hours, run_error, series_path
from ..params import sound_speed
from .text import pm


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

    def setting(self) -> Tuple:
        """The curve without the kind of run: a free point and the held-sphere curve it is compared with
        share it."""
        return self.curve()[1:]

    def pool(self) -> Tuple:
        """The runs whose scatter tests the blocking errors together: one kind at one size."""
        return (self.kind, self.R, self.L, self.lc)

    def channel(self) -> Tuple:
        return (self.R, self.L, self.lc, self.re)

    def size(self) -> str:
        return size_text(self.R, self.L, self.lc)

    def force(self) -> str:
        return force_text(self.mg)


def force_text(mg: bool) -> str:
    """The force convention of a held or free sphere."""
    return "with M g" if mg else "force-free"


def size_text(R: float, L: float, lc: float) -> str:
    return f"R = {R:g}, L = {L / R:g} R, lc = {lc:g}"


def key_of(row) -> Key:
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
    results_dirs: List[str]   # the results folder of each row (its series live there)
    #: the points whose runs test the blocking errors together with this one's (same kind and size);
    #: empty: this point alone
    pool: List["Point"] = dataclasses.field(default_factory=list, repr=False, compare=False)

    @property
    def cpu_hours(self) -> float:
        return sum(row_cpu_hours(r) for r in self.rows)

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def force_unit(self) -> float:
        """ρν² of the point's fluid (measured ν): the unit of the lift f/(ρν²)."""
        return float(self.rows[0]["density"]) * float(self.rows[0]["nu"]) ** 2

    def _runs(self, name: str, scale: float = 1.0) -> Tuple[np.ndarray, np.ndarray]:
        vals = np.array([float(r.get(name, math.nan)) for r in self.rows]) * scale
        errs = np.array([run_error(self.results_dirs[i], r, name) for i, r in enumerate(self.rows)]) * abs(scale)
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
        return read_series(series_path(self.results_dirs[i], row["sweep"], row["label"], int(row["run"])))


def load_points(inputs: Sequence[str]) -> List[Point]:
    """Every point of the campaign results under `inputs`, grouped by :class:`Key`."""
    groups: Dict[Key, Point] = {}
    for d in find_results(inputs):
        for row in read_runs(d):
            k = key_of(row)
            p = groups.setdefault(k, Point(k, [], []))
            p.results_dirs.append(d)
            p.rows.append(row)
    pools: Dict[Tuple, List[Point]] = {}
    for p in groups.values():
        pools.setdefault(p.key.pool(), []).append(p)
    for pool in pools.values():
        for p in pool:
            p.pool = pool
    return sorted(groups.values(), key=lambda p: (p.key.kind, p.key.R, p.key.lc, p.key.L, p.key.re,
                                                  p.key.mg, nan_last(p.key.a), nan_last(p.key.r)))


def nan_last(x):
    return (1, 0.0) if not math.isfinite(x) else (0, x)


def weighted_mean(items: Sequence[Tuple[float, float]]) -> Tuple[float, float]:
    """The inverse-variance weighted mean of (value, error) pairs and its error."""
    w = np.array([1 / e**2 for _, e in items])
    return (float(np.sum(w * np.array([x for x, _ in items])) / np.sum(w)), float(1 / math.sqrt(np.sum(w))))


#: draws of the lift curve behind σ(r_eq), and their seed (the report is the same at every call)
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
        if f[i] > 0 >= f[i + 1]:
            d = f[i] - f[i + 1]
            r0 = r[i] + f[i] * (r[i + 1] - r[i]) / d
            # first order in both neighbours: ∂r0/∂f_i = −Δr f_{i+1}/d², ∂r0/∂f_{i+1} = Δr f_i/d²
            dr = r[i + 1] - r[i]
            d_fi = dr * (-f[i + 1]) / d**2
            d_fj = dr * f[i] / d**2
            sig = math.hypot(d_fi * err[i], d_fj * err[i + 1])
            return float(r0), float(sig), i
    return None


#: the radii nearest r_eq that the parabola of :func:`parabola_crossing` is fitted to
PARABOLA_RADII = 4


def parabola_crossing(r, f, err, near: float) -> float:
    """The + → − zero of the weighted parabola through the (up to) PARABOLA_RADII radii off the axis
    nearest ``near`` (the linear r_eq), or NaN with fewer than 3 such radii or no such zero among
    them. Beside the linear interpolation it measures how much r_eq depends on the interpolant: the
    lift is curved (steeply so towards the wall), and two interpolants through the same points
    differ by about what the curvature between them does."""
    r, f, err = (np.asarray(x, dtype=float) for x in (r, f, err))
    off = (r > 0) & (err > 0)
    r, f, err = r[off], f[off], err[off]
    if r.size < 3:
        return math.nan
    idx = np.sort(np.argsort(np.abs(r - near))[:PARABOLA_RADII])
    x, y, w = r[idx], f[idx], 1.0 / err[idx]
    design = np.vstack([np.ones_like(x), x, x * x]).T
    c0, c1, c2 = np.linalg.lstsq(design * w[:, None], y * w, rcond=None)[0]
    roots = [z.real for z in np.roots([c2, c1, c0]) if abs(z.imag) < 1e-12]
    # a stable zero (the lift falls through it) within the radii fitted
    roots = [z for z in roots if x.min() <= z <= x.max() and c1 + 2 * c2 * z < 0]
    return float(min(roots, key=lambda z: abs(z - near))) if roots else math.nan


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
        out[p.key.channel()] = Flow(p, umax, A, B, slip, nu, nu_err, re, re_err, umax.mean / sound_speed())
    return out


@dataclasses.dataclass
class Curve:
    """The held-sphere points of one (channel, Re, a/R, force) sorted by r."""

    key: Key
    points: List[Point]
    _cache: Dict[str, Any] = dataclasses.field(default_factory=dict, repr=False, compare=False)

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

    def with_axis(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r, f, σ) of the symmetric lift with the axis point f(0) = 0 ± 0 included, whether or not
        the axis was run (symmetry fixes it; a run there only checks it): the Boltzmann route's table."""
        f, e = self.symmetric_lift()
        if self.r.size and self.r[0] == 0:
            return self.r, f, e
        return np.concatenate([[0.0], self.r]), np.concatenate([[0.0], f]), np.concatenate([[0.0], e])

    def crossing(self) -> Optional["Crossing"]:
        """r_eq of the symmetric lift, its first-order and its resampled error (computed once: the
        table, the verdicts and every panel of Figs. 9 and 10 ask for it)."""
        if "crossing" not in self._cache:
            self._cache["crossing"] = self._crossing()
        return self._cache["crossing"]

    def _crossing(self) -> Optional["Crossing"]:
        f, e = self.symmetric_lift()
        zc = zero_crossing(self.r, f, e)
        if zc is None:
            return None
        sigma, fraction = resampled_crossing(self.r, f, e)
        return Crossing(zc[0], sigma, zc[2], zc[1], fraction, parabola_crossing(self.r, f, e, zc[0]))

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
    parabola: float = math.nan   # r_eq of the parabola through the nearest radii (parabola_crossing)

    @property
    def interpolation_error(self) -> float:
        """|parabola − linear|: the systematic of the interpolant (NaN without a parabola's zero)."""
        return abs(self.parabola - self.r)

    def fmt(self) -> str:
        return f"{self.r:.3f} ± {self.error:.3f}"

    def fmt_with_systematic(self) -> str:
        """r_eq ± σ (statistical) and the interpolant's systematic, where a parabola gives one."""
        if not math.isfinite(self.parabola):
            return self.fmt() + " (no interpolation systematic: fewer than 3 radii or no parabola zero)"
        return f"{self.fmt()} (interpolation ± {self.interpolation_error:.3f})"


def curves(points: List[Point]) -> List[Curve]:
    groups: Dict[Tuple, List[Point]] = {}
    for p in points:
        if p.key.kind == "constrained":
            groups.setdefault(p.key.curve(), []).append(p)
    # a curve's key is its points' without the radius (r = nan: the points hold theirs)
    out = [Curve(dataclasses.replace(ps[0].key, r=math.nan), sorted(ps, key=lambda p: p.key.r))
           for ps in groups.values()]
    return sorted(out, key=lambda c: (c.key.R, c.key.lc, c.key.L, c.key.re, c.key.mg, c.key.a))


def same_point_pairs(points: List[Point], differ: str) -> List[Tuple[Point, Point]]:
    """Pairs of held-sphere points that differ only in `differ` ("L": the channel length;
    "resolution": R and lc, the reduced size against the paper's; "re"), the smaller value first."""
    held = [p for p in points if p.key.kind == "constrained"]
    out = []
    for i, p in enumerate(held):
        for q in held[i + 1:]:
            a, b = p.key, q.key
            if (a.a, a.r, a.mg) != (b.a, b.r, b.mg):
                continue
            if differ == "L" and (a.re, a.R, a.lc) == (b.re, b.R, b.lc) and a.L / a.R != b.L / b.R:
                out.append((p, q) if a.L < b.L else (q, p))
            if differ == "resolution" and a.re == b.re and (a.R, a.lc) != (b.R, b.lc):
                out.append((p, q) if a.R < b.R else (q, p))
            if differ == "re" and (a.R, a.L, a.lc) == (b.R, b.L, b.lc) and a.re != b.re:
                out.append((p, q) if a.re < b.re else (q, p))
    return out


def velocity_ratio(flows_by_channel: Dict[Tuple, Flow], p: Point, parts: bool = False):
    """v̄_z/u(r) of a held-sphere point with its error (u from the Poiseuille run of its channel;
    the error of u taken as that of u_max, relative), or None without that run. With `parts`:
    (ratio, its error from v̄_z alone, the relative error of u, which every radius of the channel
    shares)."""
    fl = flows_by_channel.get(p.key.channel())
    if fl is None:
        return None
    v = p.est("axial_velocity")
    u = float(fl.u(p.key.r * p.key.R))
    q, rel_u = v.mean / u, fl.u_max.error / fl.u_max.mean
    if parts:
        return q, v.error / u, rel_u
    return q, math.hypot(v.error / u, q * rel_u)
