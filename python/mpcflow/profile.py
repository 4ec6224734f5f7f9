r"""Analysis of radial profiles from a channel run (SPEC §1, §3, §7; paper eq. 1, Fig. 2).

The engine bins the channel cross-section into K annuli with edges 0 = r_0 < r_1 < … < r_K = R and
reports per bin the particle count, the mean axial velocity and its standard error, the mean number
(or mass) density and the temperature.  Everything here works on plain NumPy arrays of those
quantities.  Units: MPCD units (lengths as R, velocities as u, g an acceleration, momenta in m·u).

Parabolic fit (paper eq. 1, SPEC §3)
------------------------------------
Hagen–Poiseuille flow driven by a body force g per unit mass, with a possible slip velocity u_s at
the wall:

    u(r) = A − B r²,   A = u_max,   B = g / (4ν),   u_s = A − B R².

A bin holds the particles of an annulus; at uniform areal density their mean velocity is exactly
A − B ⟨r²⟩_i with the area average ⟨r²⟩_i = (r_i² + r_{i+1}²)/2, so the fit uses x_i = ⟨r²⟩_i and has no
binning bias for a parabola.  Weighted least squares with weights w_i = 1/σ_i²: with the design
matrix X = [1, −x], the estimate is θ = (A, B) = (Xᵀ W X)⁻¹ Xᵀ W u and its covariance C = (Xᵀ W X)⁻¹
(errors taken as given; optionally scaled by χ²/dof).  Derived quantities and first-order errors:

    u_max = A,                 σ² = C_AA
    ν_eff = g / (4B),          σ = g σ_B / (4B²)
    u_s   = A − B R²,          σ² = C_AA + R⁴ C_BB − 2R² C_AB
    u_s/u_max = 1 − B R²/A,    σ² = J C Jᵀ, J = (B R²/A², −R²/A)

Goodness of fit: χ² = Σ w_i (u_i − A + B x_i)² with dof = K_fit − 2; the profile is called parabolic
when the p-value P(χ²_dof ≥ χ²) is at least α (default 0.01).  The errors σ_i must be honest
standard errors of the bin means (from a blocking analysis of the time series,
`time_average_profile`); bins are assumed independent.

Flatness (SPEC §3, issue 3: density near the wall within 3 % of the bulk, temperature flat)
---------------------------------------------------------------------------------------------
For a profile v_i ± σ_i: the bulk value is the inverse-variance weighted mean over the bins with
r_{i+1} ≤ r_bulk (default 0.8 R), the wall value the weighted mean of the outermost `wall_bins`
bins, their ratio ρ_w/ρ_b with σ_ratio = ratio · ((σ_w/v_w)² + (σ_b/v_b)²)^½ (disjoint bins,
independent), and the χ² of a constant fit over all bins, dof = K − 1.

Profiles from engine snapshots
------------------------------
`profile_from_snapshots` takes T snapshots of `Fluid.radial_profile(K)` — per bin the count N, Σ v_z,
Σ v_z² and Σ (v_x² + v_y²) over the particles in the annulus (bins of width R/K) — and returns per
bin (ratio-of-sums estimators over all snapshots, errors by blocking of their linearised series
y_t = (S_t − θ̂ N_t)/N̄, which handles bins that are empty in some snapshots; the blocking errors
themselves scatter by 1/(2(n_b − 1))^½ with n_b the number of blocks at the plateau — about 18 % for
128 independent snapshots, 9 % for 1024 — which widens the tail of the fits' χ² a little):

    u_i = Σ_t S_z / Σ_t N                                    mean axial velocity
    n_i = ⟨N_t⟩ / (A_i L)                                    number density (mass density m n_i)
    T_i = Σ_t m (S_zz − S_z²/N + S_⊥) / Σ_t (3N − 1)          temperature

T_i counts 3N − 1 degrees of freedom per snapshot: the bin's mean v_z is subtracted, the mean
radial and azimuthal velocities are taken as zero (no secondary flow).  The shear across one bin
adds m B² var(r²) to T_i, negligible for fine bins (R = 25, K = 25, Re = 40: 5e-5 kBT).

Momentum balance (issue 3)
--------------------------
In steady state the body force puts N m g Δt of axial momentum into the fluid per step; the wall
(bounce-back and the collisions with its ghost particles) must take up the same amount.  The helper
compares the two: difference = input − uptake with the error of the uptake (from its time series by
blocking, or given), and the z-score difference/σ.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy import stats as _sstats

from .checks import positive as _positive
from .errors import ParameterError
from .stats import blocking_analysis

__all__ = [
    "bin_mean_square_radius",
    "annulus_areas",
    "ParabolaFit",
    "fit_parabolic_profile",
    "FlatnessCheck",
    "flatness_check",
    "MomentumBalance",
    "momentum_balance",
    "time_average_profile",
    "RadialProfile",
    "profile_from_snapshots",
]


# ----------------------------------------------------------------------------------------------
# input checks


def _edges(edges) -> np.ndarray:
    try:
        e = np.asarray(edges, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter edges = {edges!r}: a 1-D array of radii") from None
    if e.ndim != 1 or e.size < 2:
        raise ParameterError(f"invalid parameter edges: shape {e.shape}; a 1-D array of K + 1 >= 2 "
                             "radii 0 = r_0 < r_1 < ... < r_K = R")
    bad = np.flatnonzero(~np.isfinite(e))
    if bad.size:
        raise ParameterError(f"invalid parameter edges: edges[{bad[0]}] = {e[bad[0]]!r}; all edges "
                             "must be finite")
    if e[0] < 0:
        raise ParameterError(f"invalid parameter edges: edges[0] = {e[0]!r}; radii must be >= 0")
    steps = np.diff(e)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"invalid parameter edges: edges[{i}] = {e[i]!r} >= edges[{i + 1}] = "
                             f"{e[i + 1]!r}; edges must be strictly increasing")
    return e


def _values(name: str, values, size: int) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter {name} = {values!r}: an array of {size} numbers") from None
    if v.ndim != 1 or v.size != size:
        raise ParameterError(f"invalid parameter {name}: shape {v.shape}, but the edges define {size} "
                             f"bins; {name} needs one value per bin (length {size})")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise ParameterError(f"invalid parameter {name}: {name}[{bad[0]}] = {v[bad[0]]!r}; all values "
                             f"must be finite ({bad.size} are not); drop empty bins or merge them")
    return v


def _errors(name: str, errors, size: int) -> np.ndarray:
    s = _values(name, errors, size)
    bad = np.flatnonzero(s <= 0)
    if bad.size:
        raise ParameterError(f"invalid parameter {name}: {name}[{bad[0]}] = {s[bad[0]]!r}; standard "
                             "errors must be > 0 (a zero error would give the bin infinite weight)")
    return s


def _real(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ParameterError(f"invalid parameter {name} = {value!r}: a finite number")
    return float(value)


def _alpha(alpha) -> float:
    a = _positive("alpha", alpha)
    if not a < 1:
        raise ParameterError(f"invalid parameter alpha = {alpha!r}: a significance level in (0, 1)")
    return a


# ----------------------------------------------------------------------------------------------
# geometry of the bins


def bin_mean_square_radius(edges) -> np.ndarray:
    """Area average of r² over each annulus, ⟨r²⟩_i = (r_i² + r_{i+1}²)/2.

    Args:
        edges: K + 1 strictly increasing radii.

    Returns:
        Array of K values.
    """
    e = _edges(edges)
    return 0.5 * (e[:-1] ** 2 + e[1:] ** 2)


def annulus_areas(edges) -> np.ndarray:
    """Cross-sectional areas π (r_{i+1}² − r_i²) of the bins (multiply by L for volumes).

    Args:
        edges: K + 1 strictly increasing radii.

    Returns:
        Array of K areas.
    """
    e = _edges(edges)
    return math.pi * (e[1:] ** 2 - e[:-1] ** 2)


# ----------------------------------------------------------------------------------------------
# parabolic fit


@dataclass(frozen=True)
class ParabolaFit:
    """Weighted least-squares fit u(r) = A − B r² of an axial velocity profile.

    Attributes:
        intercept: A; curvature: B (u = A − B r²); covariance: 2×2 covariance of (A, B).
        max_velocity, max_velocity_error: u_max = A.
        viscosity, viscosity_error: ν_eff = g/(4B) (NaN if no body force was given).
        slip_velocity, slip_velocity_error: u_s = A − B R².
        slip_fraction, slip_fraction_error: u_s / u_max.
        chi2, dof, reduced_chi2, p_value: goodness of fit (p = P(χ²_dof ≥ χ²); NaN if dof = 0).
        parabolic: p_value ≥ alpha (False if dof = 0: nothing to test).
        alpha: the significance level used.
        errors_scaled: whether the covariance was multiplied by χ²/dof.
        radius: R (wall radius used for the slip); fit_radius: largest outer edge used.
        body_force: g (or None).
        used: boolean mask of the bins in the fit; mean_square_radius: ⟨r²⟩ of every bin.
        residuals: u_i − (A − B⟨r²⟩_i) for every bin; pulls: residuals / σ_i.
    """

    intercept: float
    curvature: float
    covariance: np.ndarray = field(repr=False)
    max_velocity: float = math.nan
    max_velocity_error: float = math.nan
    viscosity: float = math.nan
    viscosity_error: float = math.nan
    slip_velocity: float = math.nan
    slip_velocity_error: float = math.nan
    slip_fraction: float = math.nan
    slip_fraction_error: float = math.nan
    chi2: float = math.nan
    dof: int = 0
    reduced_chi2: float = math.nan
    p_value: float = math.nan
    parabolic: bool = False
    alpha: float = 0.01
    errors_scaled: bool = False
    radius: float = math.nan
    fit_radius: float = math.nan
    body_force: Optional[float] = None
    used: np.ndarray = field(repr=False, default=None)
    mean_square_radius: np.ndarray = field(repr=False, default=None)
    residuals: np.ndarray = field(repr=False, default=None)
    pulls: np.ndarray = field(repr=False, default=None)

    def velocity(self, r):
        """The fitted profile A − B r² at radii r."""
        r = np.asarray(r, dtype=float)
        return self.intercept - self.curvature * r * r

    def summary(self) -> str:
        nu = (f", nu_eff = {self.viscosity:.4g} +- {self.viscosity_error:.2g}"
              if math.isfinite(self.viscosity) else "")
        return (f"u_max = {self.max_velocity:.5g} +- {self.max_velocity_error:.2g}{nu}, "
                f"u_s = {self.slip_velocity:.3g} +- {self.slip_velocity_error:.2g} "
                f"({100 * self.slip_fraction:.2f} +- {100 * self.slip_fraction_error:.2f} % of u_max), "
                f"chi2/dof = {self.chi2:.1f}/{self.dof} (p = {self.p_value:.3g}): "
                f"{'parabolic' if self.parabolic else 'NOT parabolic'}")


def fit_parabolic_profile(edges, velocity, velocity_error, body_force: Optional[float] = None,
                          radius: Optional[float] = None, fit_radius: Optional[float] = None,
                          alpha: float = 0.01, scale_errors: bool = False) -> ParabolaFit:
    """Fit u(r) = A − B r² to a binned axial velocity profile (module docstring).

    Args:
        edges: K + 1 strictly increasing bin edges, r_0 ≥ 0 (normally 0 … R).
        velocity: K mean axial velocities.
        velocity_error: K standard errors (> 0).
        body_force: g per unit mass; gives ν_eff = g/(4B) (None: ν not reported).
        radius: wall radius R for the slip velocity (default edges[-1]).
        fit_radius: use only bins with outer edge ≤ fit_radius (default: all).
        alpha: significance level of the parabola test.
        scale_errors: multiply the covariance by χ²/dof (for errors known only up to a factor).

    Returns:
        A `ParabolaFit`.

    Raises:
        ParameterError: mismatched lengths, non-finite values, non-increasing edges, errors ≤ 0,
            fewer than 2 bins in the fit, or a bad g, R, r_fit or α.
    """
    e = _edges(edges)
    k = e.size - 1
    u = _values("velocity", velocity, k)
    s = _errors("velocity_error", velocity_error, k)
    alpha = _alpha(alpha)
    wall = float(e[-1]) if radius is None else _positive("radius", radius)
    g = None if body_force is None else _real("body_force", body_force)
    x = 0.5 * (e[:-1] ** 2 + e[1:] ** 2)
    if fit_radius is None:
        used = np.ones(k, dtype=bool)
    else:
        rf = _positive("fit_radius", fit_radius)
        used = e[1:] <= rf * (1 + 1e-12)
    n_used = int(used.sum())
    if n_used < 2 or np.unique(x[used]).size < 2:
        raise ParameterError(
            f"invalid parameter fit_radius = {fit_radius!r}: it leaves {n_used} bin(s) with outer "
            f"edge <= fit_radius; the parabola needs at least 2 (3 to test its shape)")
    w = 1.0 / s[used] ** 2
    xu, uu = x[used], u[used]
    # normal equations of u = A − B x in the basis (1, −x)
    s0, s1, s2 = w.sum(), (w * xu).sum(), (w * xu * xu).sum()
    t0, t1 = (w * uu).sum(), (w * xu * uu).sum()
    fisher = np.array([[s0, -s1], [-s1, s2]])
    cov = np.linalg.inv(fisher)
    a, b = cov @ np.array([t0, -t1])
    residuals = u - (a - b * x)
    chi2 = float(np.sum((residuals[used] / s[used]) ** 2))
    dof = n_used - 2
    reduced = chi2 / dof if dof > 0 else math.nan
    p_value = float(_sstats.chi2.sf(chi2, dof)) if dof > 0 else math.nan
    if scale_errors:
        if dof == 0:
            raise ParameterError("invalid parameter scale_errors = True: needs at least 3 bins (dof >= 1)")
        cov = cov * reduced
    var_a, var_b, cov_ab = cov[0, 0], cov[1, 1], cov[0, 1]
    r2 = wall * wall
    slip = a - b * r2
    slip_err = math.sqrt(max(var_a + r2 * r2 * var_b - 2.0 * r2 * cov_ab, 0.0))
    if a != 0:
        jac = np.array([b * r2 / a**2, -r2 / a])
        frac = slip / a
        frac_err = math.sqrt(max(float(jac @ cov @ jac), 0.0))
    else:
        frac, frac_err = math.nan, math.nan
    if g is not None and b != 0:
        nu = g / (4.0 * b)
        nu_err = abs(g) * math.sqrt(var_b) / (4.0 * b * b)
    else:
        nu, nu_err = math.nan, math.nan
    return ParabolaFit(
        intercept=float(a), curvature=float(b), covariance=cov, max_velocity=float(a),
        max_velocity_error=math.sqrt(var_a), viscosity=float(nu), viscosity_error=float(nu_err),
        slip_velocity=float(slip), slip_velocity_error=slip_err, slip_fraction=float(frac),
        slip_fraction_error=float(frac_err), chi2=chi2, dof=dof, reduced_chi2=reduced,
        p_value=p_value, parabolic=bool(dof > 0 and p_value >= alpha), alpha=alpha,
        errors_scaled=bool(scale_errors), radius=wall, fit_radius=float(e[1:][used].max()),
        body_force=g, used=used, mean_square_radius=x, residuals=residuals, pulls=residuals / s,
    )


# ----------------------------------------------------------------------------------------------
# flatness of density and temperature


@dataclass(frozen=True)
class FlatnessCheck:
    """Near-wall versus bulk comparison and constant fit of a profile (density, temperature).

    Attributes:
        bulk_value, bulk_error: weighted mean over the bulk bins.
        wall_value, wall_error: weighted mean over the outermost `wall_bins` bins.
        ratio, ratio_error: wall_value / bulk_value.
        deviation: ratio − 1.
        mean, mean_error: weighted mean over all bins (the constant fit).
        chi2, dof, reduced_chi2, p_value: χ² of the constant fit (dof = K − 1).
        flat: p_value ≥ alpha.
        alpha: significance level.
        bulk_bins, wall_bins: boolean masks of the bins used.
        pulls: (v_i − mean)/σ_i.
    """

    bulk_value: float
    bulk_error: float
    wall_value: float
    wall_error: float
    ratio: float
    ratio_error: float
    deviation: float
    mean: float
    mean_error: float
    chi2: float
    dof: int
    reduced_chi2: float
    p_value: float
    flat: bool
    alpha: float
    bulk_bins: np.ndarray = field(repr=False)
    wall_bins: np.ndarray = field(repr=False)
    pulls: np.ndarray = field(repr=False)

    def summary(self, name: str = "profile") -> str:
        return (f"{name}: wall/bulk = {self.ratio:.4f} +- {self.ratio_error:.4f} "
                f"({100 * self.deviation:+.2f} %), constant fit chi2/dof = {self.chi2:.1f}/{self.dof}"
                f" (p = {self.p_value:.3g}): {'flat' if self.flat else 'NOT flat'}")


def _weighted_mean(v, s):
    """Inverse-variance mean of v and its error. The weights 1/s² are scaled by the smallest s first
    (to (s_min/s)² in (0, 1]): 1/s² overflows for errors below about 1e-154."""
    s_min = s.min()
    w = (s_min / s) ** 2
    return float((w * v).sum() / w.sum()), float(s_min / math.sqrt(w.sum()))


def flatness_check(edges, values, errors, bulk_radius: Optional[float] = None, wall_bins: int = 1,
                   alpha: float = 0.01) -> FlatnessCheck:
    """Compare the near-wall bin(s) of a profile with the bulk and test it for constancy.

    Args:
        edges: K + 1 strictly increasing bin edges (0 … R).
        values: K bin values (e.g. number density or temperature).
        errors: K standard errors (> 0).
        bulk_radius: bins with outer edge ≤ this form the bulk (default 0.8 · edges[-1]).
        wall_bins: how many outermost bins form the near-wall value (default 1).
        alpha: significance level of the constancy test.

    Returns:
        A `FlatnessCheck`.

    Raises:
        ParameterError: bad arrays, an empty bulk, wall bins overlapping the bulk, a zero bulk.
    """
    e = _edges(edges)
    k = e.size - 1
    v = _values("values", values, k)
    s = _errors("errors", errors, k)
    alpha = _alpha(alpha)
    if k < 2:
        raise ParameterError(f"invalid parameter edges: {k} bin; need at least 2 (bulk and wall)")
    if isinstance(wall_bins, bool) or not isinstance(wall_bins, numbers.Integral) or not 1 <= wall_bins < k:
        raise ParameterError(f"invalid parameter wall_bins = {wall_bins!r}: an integer in [1, {k - 1}]")
    r_bulk = 0.8 * float(e[-1]) if bulk_radius is None else _positive("bulk_radius", bulk_radius)
    bulk = e[1:] <= r_bulk * (1 + 1e-12)
    wall = np.zeros(k, dtype=bool)
    wall[k - int(wall_bins):] = True
    if not bulk.any():
        raise ParameterError(f"invalid parameter bulk_radius = {r_bulk!r}: no bin has its outer edge "
                             f"below it (first outer edge {e[1]!r})")
    if np.any(bulk & wall):
        raise ParameterError(f"invalid parameter bulk_radius = {r_bulk!r}: the bulk bins overlap the "
                             f"{wall_bins} wall bin(s); use a smaller bulk_radius or fewer wall_bins")
    bulk_v, bulk_e = _weighted_mean(v[bulk], s[bulk])
    wall_v, wall_e = _weighted_mean(v[wall], s[wall])
    if bulk_v == 0:
        raise ParameterError("invalid parameter values: the bulk mean is 0; the wall/bulk ratio is undefined")
    ratio = wall_v / bulk_v
    ratio_err = abs(ratio) * math.sqrt((bulk_e / bulk_v) ** 2 + (wall_e / wall_v) ** 2) if wall_v != 0 \
        else abs(wall_e / bulk_v)
    mean, mean_e = _weighted_mean(v, s)
    pulls = (v - mean) / s
    chi2 = float(np.sum(pulls**2))
    dof = k - 1
    p_value = float(_sstats.chi2.sf(chi2, dof))
    return FlatnessCheck(
        bulk_value=bulk_v, bulk_error=bulk_e, wall_value=wall_v, wall_error=wall_e, ratio=ratio,
        ratio_error=ratio_err, deviation=ratio - 1.0, mean=mean, mean_error=mean_e, chi2=chi2,
        dof=dof, reduced_chi2=chi2 / dof, p_value=p_value, flat=bool(p_value >= alpha), alpha=alpha,
        bulk_bins=bulk, wall_bins=wall, pulls=pulls,
    )


# ----------------------------------------------------------------------------------------------
# momentum balance


@dataclass(frozen=True)
class MomentumBalance:
    """Body-force momentum input versus the wall's momentum uptake, per step.

    Attributes:
        force_input: N m g Δt (exact).
        wall_uptake, wall_uptake_error: mean axial momentum taken up by the wall per step.
        difference, difference_error: force_input − wall_uptake.
        ratio, ratio_error: wall_uptake / force_input.
        z_score: difference / difference_error.
        consistent: |z_score| < sigmas.
        sigmas: the threshold used.
        blocking: the blocking result when the uptake came as a series, else None.
    """

    force_input: float
    wall_uptake: float
    wall_uptake_error: float
    difference: float
    difference_error: float
    ratio: float
    ratio_error: float
    z_score: float
    consistent: bool
    sigmas: float
    blocking: object = field(repr=False, default=None)


def momentum_balance(particle_count: int, body_force: float, dt: float, wall_uptake_per_step,
                     wall_uptake_error: Optional[float] = None, mass: float = 1.0,
                     sigmas: float = 3.0) -> MomentumBalance:
    """Compare the body-force input N m g Δt per step with the wall's momentum uptake per step.

    Sign convention: the uptake is the axial momentum the fluid gives to the wall (bounce-back
    reversals plus the momentum change of the wall's ghost particles in collisions), positive along
    the flow; in steady state it equals the input.

    Args:
        particle_count: N, the number of fluid particles (ghosts excluded).
        body_force: g per unit mass along the axis.
        dt: collision time step Δt.
        wall_uptake_per_step: either the mean uptake per step (with `wall_uptake_error`) or a 1-D
            time series of per-step (or per-interval-averaged) uptakes, whose mean and error are
            taken by blocking (`mpcflow.stats.blocking_analysis`).
        wall_uptake_error: standard error of a given mean (required with a scalar).
        mass: particle mass m.
        sigmas: |difference| < sigmas · error counts as consistent.

    Returns:
        A `MomentumBalance`.
    """
    if isinstance(particle_count, bool) or not isinstance(particle_count, numbers.Integral) or particle_count < 1:
        raise ParameterError(f"invalid parameter particle_count = {particle_count!r}: an integer >= 1")
    g = _real("body_force", body_force)
    dt = _positive("dt", dt)
    mass = _positive("mass", mass)
    sigmas = _positive("sigmas", sigmas)
    block = None
    series = np.asarray(wall_uptake_per_step, dtype=float) if not np.isscalar(wall_uptake_per_step) \
        else None
    if series is not None and series.ndim == 1 and series.size > 1:
        if wall_uptake_error is not None:
            raise ParameterError("invalid parameter wall_uptake_error: give it only with a scalar mean "
                                 "uptake; a series gets its error from blocking")
        bad = np.flatnonzero(~np.isfinite(series))
        if bad.size:
            raise ParameterError(f"invalid parameter wall_uptake_per_step: element {bad[0]} is "
                                 f"{series[bad[0]]!r}; all must be finite")
        if series.size < 16:
            raise ParameterError(f"invalid parameter wall_uptake_per_step: {series.size} values; a "
                                 "series needs at least 16 for the blocking analysis")

        block = blocking_analysis(series)  # warns if the series is too short for its correlations
        uptake, uptake_err = block.mean, block.error
    else:
        uptake = _real("wall_uptake_per_step", float(np.asarray(wall_uptake_per_step).reshape(-1)[0])
                       if series is not None and series.size == 1 else wall_uptake_per_step)
        if wall_uptake_error is None:
            raise ParameterError("invalid parameter wall_uptake_error = None: a scalar mean uptake "
                                 "needs its standard error (or pass the time series)")
        uptake_err = _positive("wall_uptake_error", wall_uptake_error, allow_zero=True)
    force_input = particle_count * mass * g * dt
    diff = force_input - uptake
    z = diff / uptake_err if uptake_err > 0 else (0.0 if diff == 0 else math.copysign(math.inf, diff))
    if force_input != 0:
        ratio, ratio_err = uptake / force_input, uptake_err / abs(force_input)
    else:
        ratio, ratio_err = math.nan, math.nan
    return MomentumBalance(
        force_input=force_input, wall_uptake=float(uptake), wall_uptake_error=float(uptake_err),
        difference=float(diff), difference_error=float(uptake_err), ratio=float(ratio),
        ratio_error=float(ratio_err), z_score=float(z), consistent=bool(abs(z) < sigmas),
        sigmas=sigmas, blocking=block,
    )


# ----------------------------------------------------------------------------------------------
# time averages of sampled profiles


def time_average_profile(samples):
    """Mean and standard error per bin of a time series of profiles, by blocking.

    Args:
        samples: array (T, K): T successive samples of a K-bin profile (T ≥ 16).

    Returns:
        (mean, error): two arrays of K values; error from `mpcflow.stats.blocking_analysis` of each
        column (correlations in time accounted for; bins treated separately).

    Raises:
        ParameterError: wrong shape, non-finite values, or a constant column (error undefined).
    """

    try:
        x = np.asarray(samples, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter samples = {samples!r}: a (T, K) array") from None
    if x.ndim != 2 or x.shape[0] < 16 or x.shape[1] < 1:
        raise ParameterError(f"invalid parameter samples: shape {x.shape}; a (T, K) array with T >= 16")
    if not np.all(np.isfinite(x)):
        t, j = np.argwhere(~np.isfinite(x))[0]
        raise ParameterError(f"invalid parameter samples: samples[{t}, {j}] = {x[t, j]!r}; all values "
                             "must be finite")
    mean = np.empty(x.shape[1])
    err = np.empty(x.shape[1])
    for j in range(x.shape[1]):
        if np.all(x[:, j] == x[0, j]):
            raise ParameterError(f"invalid parameter samples: bin {j} is constant ({x[0, j]!r}) over "
                                 f"all {x.shape[0]} samples; its error is undefined (empty bin?)")
        res = blocking_analysis(x[:, j])
        mean[j], err[j] = res.mean, res.error
    return mean, err


# ----------------------------------------------------------------------------------------------
# profiles from engine snapshots


@dataclass(frozen=True)
class RadialProfile:
    """Time-averaged radial profile of a channel run, per bin, with standard errors.

    Attributes:
        edges: K + 1 bin edges 0 … R.
        count: mean number of particles per bin and snapshot.
        velocity, velocity_error: mean axial velocity u_i.
        density, density_error: number density n_i (particles per volume; ρ = m n).
        temperature, temperature_error: kinetic temperature T_i (energy units, kBT).
        samples: number of snapshots T.
        length: channel length L; mass: m.
        converged: per bin, whether all three blocking analyses reached a plateau.  Errors that
            cannot be estimated (a bin occupied in only one snapshot, a constant count) are NaN,
            which the fits reject by name: use fewer bins or more snapshots.
    """

    edges: np.ndarray = field(repr=False)
    count: np.ndarray = field(repr=False)
    velocity: np.ndarray = field(repr=False)
    velocity_error: np.ndarray = field(repr=False)
    density: np.ndarray = field(repr=False)
    density_error: np.ndarray = field(repr=False)
    temperature: np.ndarray = field(repr=False)
    temperature_error: np.ndarray = field(repr=False)
    samples: int = 0
    length: float = math.nan
    mass: float = 1.0
    converged: np.ndarray = field(repr=False, default=None)

    def fit(self, body_force: Optional[float] = None, **kwargs) -> ParabolaFit:
        """`fit_parabolic_profile` of the velocity profile (kwargs passed on)."""
        return fit_parabolic_profile(self.edges, self.velocity, self.velocity_error,
                                     body_force=body_force, **kwargs)

    def density_flatness(self, **kwargs) -> FlatnessCheck:
        """`flatness_check` of the density profile."""
        return flatness_check(self.edges, self.density, self.density_error, **kwargs)

    def temperature_flatness(self, **kwargs) -> FlatnessCheck:
        """`flatness_check` of the temperature profile."""
        return flatness_check(self.edges, self.temperature, self.temperature_error, **kwargs)


def _ratio_error(numerator, denominator, ratio):
    """Standard error of Σ numerator / Σ denominator by blocking of the linearised series."""

    mean_den = denominator.mean()
    y = (numerator - ratio * denominator) / mean_den
    if np.all(y == y[0]):
        return math.nan, False  # e.g. a bin occupied in a single snapshot: error not estimable
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # one summary warning instead
        res = blocking_analysis(y)
    return res.error, res.converged


def profile_from_snapshots(snapshots, radius: float, length: float, mass: float = 1.0,
                           edges=None) -> RadialProfile:
    """Per-bin mean axial velocity, density and temperature with errors from profile snapshots.

    Args:
        snapshots: array (T, K, 4) of T successive `Fluid.radial_profile(K)` results: per bin the
            count, Σ v_z, Σ v_z², Σ (v_x² + v_y²) (T ≥ 16; snapshots may be correlated).
        radius: channel radius R (the bins are R/K wide unless `edges` is given).
        length: channel length L (for the density).
        mass: particle mass m.
        edges: optional K + 1 bin edges (default linspace(0, R, K + 1)).

    Returns:
        A `RadialProfile` (formulas in the module docstring).

    Raises:
        ParameterError: wrong shape, non-finite or negative counts, a bin empty in every
            snapshot, or bad R, L, m, edges.
    """
    try:
        x = np.asarray(snapshots, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter snapshots = {snapshots!r}: a (T, K, 4) array") from None
    if x.ndim != 3 or x.shape[2] != 4 or x.shape[0] < 16 or x.shape[1] < 1:
        raise ParameterError(f"invalid parameter snapshots: shape {x.shape}; a (T, K, 4) array of "
                             "radial_profile rows (count, sum v_z, sum v_z^2, sum v_perp^2) with T >= 16")
    if not np.all(np.isfinite(x)):
        t, j, c = np.argwhere(~np.isfinite(x))[0]
        raise ParameterError(f"invalid parameter snapshots: snapshots[{t}, {j}, {c}] = {x[t, j, c]!r}; "
                             "all values must be finite")
    radius = _positive("radius", radius)
    length = _positive("length", length)
    mass = _positive("mass", mass)
    k = x.shape[1]
    e = np.linspace(0.0, radius, k + 1) if edges is None else _edges(edges)
    if e.size != k + 1:
        raise ParameterError(f"invalid parameter edges: {e.size} edges for {k} bins; need {k + 1}")
    counts, s_z, s_zz, s_perp = (x[:, :, c] for c in range(4))
    if np.any(counts < 0) or np.any(s_zz < 0) or np.any(s_perp < 0):
        raise ParameterError("invalid parameter snapshots: counts and sums of squares must be >= 0")
    volume = math.pi * (e[1:] ** 2 - e[:-1] ** 2) * length

    out = {name: np.empty(k) for name in ("u", "ue", "n", "ne", "t", "te", "c")}
    converged = np.ones(k, dtype=bool)
    for j in range(k):
        n_t = counts[:, j]
        total = n_t.sum()
        if total == 0:
            raise ParameterError(f"invalid parameter snapshots: bin {j} ([{e[j]:g}, {e[j + 1]:g}]) is "
                                 "empty in every snapshot; use fewer bins")
        occupied = n_t > 0
        u = s_z[:, j].sum() / total
        u_err, ok_u = _ratio_error(s_z[:, j], n_t, u)
        safe_n = np.where(occupied, n_t, 1.0)
        kinetic = mass * np.where(occupied, s_zz[:, j] - s_z[:, j] ** 2 / safe_n + s_perp[:, j], 0.0)
        dof = np.where(occupied, 3.0 * n_t - 1.0, 0.0)
        temp = kinetic.sum() / dof.sum()
        t_err, ok_t = _ratio_error(kinetic, dof, temp)
        if np.all(n_t == n_t[0]):
            n_err, ok_n = math.nan, False
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                res = blocking_analysis(n_t / volume[j])
            n_err, ok_n = res.error, res.converged
        out["u"][j], out["ue"][j] = u, u_err
        out["t"][j], out["te"][j] = temp, t_err
        out["n"][j], out["ne"][j] = n_t.mean() / volume[j], n_err
        out["c"][j] = n_t.mean()
        converged[j] = ok_u and ok_t and ok_n
    if not converged.all():
        warnings.warn(
            f"profile_from_snapshots: the blocking analysis found no plateau in bins "
            f"{np.flatnonzero(~converged).tolist()} ({x.shape[0]} snapshots are too few for their "
            "correlation time, or too few particles); those errors are lower bounds, or NaN where "
            "they cannot be estimated — take more or sparser snapshots, or fewer bins",
            RuntimeWarning, stacklevel=2)
    return RadialProfile(
        edges=e, count=out["c"], velocity=out["u"], velocity_error=out["ue"], density=out["n"],
        density_error=out["ne"], temperature=out["t"], temperature_error=out["te"],
        samples=int(x.shape[0]), length=length, mass=mass, converged=converged,
    )
