r"""Errors of means and power-law fits for the analysis of mpcflow runs.

Errors over independent runs (paper eq. 11)
-------------------------------------------
Prohm, Gierlak & Stark, Eur. Phys. J. E 35, 80 (2012) ("the paper") average the time averages f̂_i of
N_sim independent runs and quote the "standard error" of eq. (11),

    σ² = 1/(N_sim − 1) Σ_i (f̂_i − f̄)²,

which, as printed, is the spread of a single run's time average about the mean (SPEC §5).  The error
of the mean f̄ is σ/√N_sim.  `mean_over_runs` reports both, named `spread` and `error_of_mean`.

Blocking analysis within one correlated series
----------------------------------------------
Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989): the series is repeatedly replaced by the means
of neighbouring pairs, x'_i = (x_{2i−1} + x_{2i})/2 (an odd last element is dropped).  The mean is
unchanged; at level k with n_k values and biased variance σ̂_k² = (1/n_k) Σ (x_i − x̄)², the estimate
of var(x̄) is σ̂_k²/(n_k − 1), with relative standard error 1/√(2(n_k − 1)) (their eqs. 27–30).  It
rises with k until the blocks are longer than the correlation time and then stays on a plateau.

Choice of the plateau level.  Two criteria are offered:

* "lee" (default): the smallest block length B = 2^k with B³ ≥ 2 N (ε_k/ε_0)⁴, where ε_k is the
  level-k error estimate (R. M. Lee, G. J. Conduit, N. Nemec, P. López Ríos & N. D. Drummond,
  Phys. Rev. E 83, 066706 (2011); also used by J. Spencer's pyblock).  Reason: the relative bias of
  the level-k variance estimate falls like τ/B while its relative statistical error grows like
  √(2B/N); with (ε_k/ε_0)² = 2τ on the plateau, balancing the two gives B³ ∝ N (ε_k/ε_0)⁴, and the
  factor 2 errs on the side of longer blocks, so that the remaining bias is a fraction of the
  statistical error.
* "jonsson": the hypothesis test of M. Jonsson, Phys. Rev. E 98, 043304 (2018).  Once blocks are
  uncorrelated, the lag-one autocorrelation of the blocked series satisfies √n_k (ρ̂_k + 1/n_k) ~
  N(0, 1) (1/n_k is the bias of ρ̂ for white noise), so M_j = Σ_{k ≥ j} n_k (ρ̂_k + 1/n_k)² ~ χ² with
  one degree of freedom per level; the first level j whose M_j lies below the 99% quantile is taken.
  It picks shorter blocks, with a residual bias comparable to the statistical error (a correlation
  that the test cannot detect biases the variance by about the same relative amount).

Integrated autocorrelation time, in Sokal's convention τ_int = ½ + Σ_{t ≥ 1} ρ(t), so that
var(x̄) = 2 τ_int σ²/N (τ_int = ½ for uncorrelated data; (1 + φ)/(2(1 − φ)) for an AR(1) process
with coefficient φ): from blocking as τ_int = N var(x̄) / (2 σ²), and directly from the
autocorrelation function with the automatic window of A. D. Sokal, "Monte Carlo methods in statistical
mechanics" (1997), sect. 3 (the smallest window M with M ≥ c τ_int(M), c = 5), whose variance is
var(τ_int) ≈ 2(2M + 1) τ_int²/N (Madras & Sokal, J. Stat. Phys. 50, 109 (1988), eq. 2.19).

Start of the stationary part (equilibration detection)
-------------------------------------------------------
A run that starts away from its stationary state (a free colloid released at some r drifts to its
annulus first) biases every average that includes its first part.  `equilibration_start` picks the
number t₀ of initial samples to drop by the rule of J. D. Chodera, "A simple method for automated
equilibration detection in molecular simulations", J. Chem. Theory Comput. 12, 1799 (2016): for each
candidate t₀ the statistical inefficiency g(t₀) = 2 τ_int of the remaining series x[t₀:] is measured
(Sokal window, above; g = 1 for uncorrelated data), and t₀ maximises the number of effectively
uncorrelated samples N_eff(t₀) = (N − t₀)/g(t₀).  An initial transient inflates g (the drift looks
like a long correlation), so dropping it raises N_eff; dropping stationary data only lowers it.
Here t₀ is searched on a grid of at most ``candidates`` values in [0, max_fraction·N] (at most half
the series by default, and at least 32 samples are always kept).

Power-law fits
--------------
Scaling laws such as b/R = A (a/R)^α Re^β (paper sect. 3.1), f_lift ∝ Re² (a/R)^m near the axis
and 1 − v̄_z(0)/u_max ∝ (a/R)^γ are fitted as linear models in logarithms,

    ln y = ln A + Σ_j α_j ln x_j,

by weighted least squares with weights 1/σ_ln y², σ_ln y = σ_y / y (first-order error propagation).
The covariance of (ln A, α) is (Xᵀ W X)⁻¹ for absolute errors, or that matrix times χ²/dof when the
errors are only relative or not given (then s² = RSS/dof with unit weights); the error of A is
A·σ_ln A.  Exponents can be held fixed (e.g. the Re² of the lift force).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np
from scipy import stats as _sstats

from .errors import ParameterError

__all__ = [
    "RunStatistics",
    "mean_over_runs",
    "BlockingResult",
    "blocking_analysis",
    "AutocorrelationTime",
    "autocorrelation_time",
    "moving_block_indices",
    "PowerLawFit",
    "fit_power_law",
    "Equilibration",
    "equilibration_start",
    "ScaleFit",
    "fit_scale",
    "PowerProfileFit",
    "fit_power_profile",
]


def _as_finite(values, name: str, min_size: int = 1, ndim: Optional[int] = 1) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of real numbers, got {values!r}") from exc
    if ndim == 1:
        if arr.ndim == 0:
            arr = arr.reshape(1)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got an array of shape {arr.shape}")
    if arr.ndim == 0:
        arr = arr.reshape(1)
    n = arr.shape[0]
    if n < min_size:
        raise ValueError(
            f"{name} must hold at least {min_size} value(s), got {n}"
            + (" (empty array)" if arr.size == 0 else "")
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        where = int(idx[0]) if idx.size == 1 else tuple(int(i) for i in idx)
        raise ValueError(
            f"{name} must be finite; {name}[{where}] = {arr[tuple(idx)]!r} "
            f"({int(bad.sum())} non-finite value(s))"
        )
    return arr


# ----------------------------------------------------------------------------------------------
# independent runs


@dataclass
class RunStatistics:
    """Mean over independent runs with the paper's eq. (11) spread and the error of the mean.

    Attributes:
        mean: f̄ = (1/N) Σ f̂_i (elementwise for profiles).
        spread: σ of eq. (11), the standard deviation of one run's value (ddof = 1).
        error_of_mean: σ/√N, the standard error of f̄.
        n_runs: N.
    """

    mean: np.ndarray
    spread: np.ndarray
    error_of_mean: np.ndarray
    n_runs: int


def mean_over_runs(values) -> RunStatistics:
    """Mean over N ≥ 2 independent runs, eq. (11) spread σ, and error of the mean σ/√N.

    Args:
        values: one time average per run, shape (N,), or per-run profiles, shape (N, ...).

    Returns:
        A `RunStatistics` (scalars become 0-d values, profiles stay arrays).
    """
    arr = _as_finite(values, "values", min_size=2, ndim=None)
    n = arr.shape[0]
    # In units of the largest magnitude, so that the sums cannot overflow: two runs of 9e307 have
    # the mean 9e307, not inf. (A spread beyond the largest float is still inf.)
    scale = np.max(np.abs(arr), axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    unit = arr / scale
    mean = unit.mean(axis=0) * scale
    with np.errstate(over="ignore"):
        spread = unit.std(axis=0, ddof=1) * scale
    err = spread / math.sqrt(n)
    if arr.ndim == 1:
        return RunStatistics(float(mean), float(spread), float(err), n)
    return RunStatistics(mean, spread, err, n)


# ----------------------------------------------------------------------------------------------
# blocking


@dataclass
class BlockingResult:
    """Flyvbjerg–Petersen blocking analysis of one series.

    Attributes:
        mean: the series mean.
        error: standard error of the mean at the plateau level.
        error_err: standard error of `error` (error / √(2(n_k − 1))).
        tau_int: integrated autocorrelation time N·error² / (2σ²) (Sokal convention, ½ for white
            noise), in units of the sampling interval.
        tau_int_err: its standard error.
        level: chosen blocking level k (block length 2^k).
        converged: False if no level passed the plateau test (the series is too short compared with
            its correlation time; `error` is then the largest estimate, a lower bound at best).
        naive_error: σ/√N ignoring correlations.
        block_sizes, n_blocks, errors, errors_err, lag1_autocorr: per-level arrays.
    """

    mean: float
    error: float
    error_err: float
    tau_int: float
    tau_int_err: float
    level: int
    converged: bool
    naive_error: float
    block_sizes: np.ndarray = field(repr=False)
    n_blocks: np.ndarray = field(repr=False)
    errors: np.ndarray = field(repr=False)
    errors_err: np.ndarray = field(repr=False)
    lag1_autocorr: np.ndarray = field(repr=False)


def blocking_analysis(
    series, criterion: str = "lee", confidence: float = 0.99, min_blocks: int = 8, warn: bool = True
) -> BlockingResult:
    """Error of the mean of a correlated stationary series by blocking (module docstring).

    Args:
        series: the time series (at least 2·min_blocks values, not constant).
        criterion: plateau criterion, "lee" or "jonsson" (module docstring).
        confidence: quantile of the χ² plateau test of the "jonsson" criterion.
        min_blocks: levels with fewer blocks are not used (their variance estimate is too noisy).
        warn: a RuntimeWarning when no level passes the plateau test; False for callers that report
            `BlockingResult.converged` themselves.

    Returns:
        A `BlockingResult`.
    """
    x = _as_finite(series, "series", min_size=2 * max(int(min_blocks), 2))
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    if criterion not in ("lee", "jonsson"):
        raise ValueError(f"criterion must be 'lee' or 'jonsson', got {criterion!r}")
    if np.all(x == x[0]):
        raise ValueError(
            f"all {x.size} values of series are equal ({x[0]!r}); its error is not defined"
        )
    n0 = x.size
    # Work in standardised units so that neither a tiny spread (variance underflow) nor values near
    # the float limit (sum overflow) lose the result: x = mean + spread · z with |z| ≤ 1.
    magnitude = float(np.max(np.abs(x)))
    y = x / magnitude
    y_mean = float(y.mean())
    spread = float(np.max(np.abs(y - y_mean)))
    z = (y - y_mean) / spread
    mean = y_mean * magnitude
    unit = spread * magnitude  # may overflow to inf only if the errors themselves do
    var0 = float(z.var(ddof=1))
    sizes, counts, errs, errs_err, rho = [], [], [], [], []
    level_data = z.copy()
    block = 1
    while level_data.size >= min_blocks:
        n = level_data.size
        dev = level_data - level_data.mean()
        var_b = float(np.dot(dev, dev) / n)
        gamma = float(np.dot(dev[:-1], dev[1:]) / n)
        err = math.sqrt(var_b / (n - 1)) if var_b > 0 else 0.0
        sizes.append(block)
        counts.append(n)
        errs.append(err)
        errs_err.append(err / math.sqrt(2.0 * (n - 1)))
        rho.append(gamma / var_b if var_b > 0 else 0.0)
        m = n - (n % 2)
        level_data = 0.5 * (level_data[0:m:2] + level_data[1:m:2])
        block *= 2
    counts_a = np.array(counts, dtype=float)
    rho_a = np.array(rho)
    errs_a = np.array(errs)
    if criterion == "jonsson":
        terms = counts_a * (rho_a + 1.0 / counts_a) ** 2
        tail = np.cumsum(terms[::-1])[::-1]  # M_j = Σ_{k ≥ j} terms_k
        dof = np.arange(len(terms), 0, -1)
        passed = np.flatnonzero(tail <= _sstats.chi2.ppf(confidence, dof))
    else:
        sizes_a = np.array(sizes, dtype=float)
        passed = np.flatnonzero(sizes_a**3 >= 2.0 * n0 * (errs_a / errs_a[0]) ** 4)
    if passed.size:
        level = int(passed[0])
        converged = True
    else:
        level = int(np.argmax(errs_a))
        converged = False
        if warn:
            warnings.warn(
                "blocking analysis found no plateau: the series is too short for its correlation "
                f"time (N = {n0}); the reported error is the largest level estimate",
                RuntimeWarning,
                stacklevel=2,
            )
    error_z = float(errs_a[level])
    error_err_z = float(errs_err[level])
    tau = n0 * error_z**2 / (2.0 * var0)
    tau_err = tau * 2.0 * error_err_z / error_z if error_z > 0 else 0.0
    error = error_z * unit
    error_err = error_err_z * unit
    return BlockingResult(
        mean=mean,
        error=error,
        error_err=error_err,
        tau_int=float(tau),
        tau_int_err=float(tau_err),
        level=level,
        converged=converged,
        naive_error=math.sqrt(var0 / n0),
        block_sizes=np.array(sizes),
        n_blocks=np.array(counts),
        errors=errs_a,
        errors_err=np.array(errs_err),
        lag1_autocorr=rho_a,
    )


@dataclass
class AutocorrelationTime:
    """Integrated autocorrelation time from the autocorrelation function (Sokal windowing).

    Attributes:
        tau_int: ½ + Σ_{t=1}^{M} ρ(t).
        tau_int_err: √(2(2M + 1)/N) τ_int.
        window: M.
        error_of_mean: √(2 τ_int σ²/N).
        acf: ρ(t) for t = 0 … M.
    """

    tau_int: float
    tau_int_err: float
    window: int
    error_of_mean: float
    acf: np.ndarray = field(repr=False)


def moving_block_indices(n: int, block_size: int, generator: np.random.Generator) -> np.ndarray:
    """Indices of one moving-block bootstrap replicate of a correlated series of length n: ceil(n/L)
    blocks of L = `block_size` consecutive samples with uniformly drawn starts in [0, n − L],
    concatenated and cut to n (Künsch 1989; L ≈ 2 τ_int keeps the correlation within blocks)."""
    n_blocks = -(-n // block_size)
    starts = generator.integers(0, n - block_size + 1, n_blocks)
    return (starts[:, None] + np.arange(block_size)[None, :]).ravel()[:n]


def sokal_window(acf: np.ndarray, c: float = 5.0) -> Tuple[float, int]:
    """τ_int = ½ + Σ_{t=1}^{M} ρ(t) at Sokal's window M, the smallest with M ≥ c τ_int(M) (the
    longest, n − 1, if none is), from the normalised autocorrelation ρ(0 … n−1); returns (τ_int, M).
    The one windowing of the package (also for several trajectories at once, see
    :func:`mpcflow.boltzmann.integrated_autocorrelation_time`)."""
    n = acf.size
    tau_running = 0.5 + np.cumsum(acf[1:])  # τ(M) for M = 1 … n−1
    windows = np.arange(1, n)
    ok = np.flatnonzero(windows >= c * tau_running)
    m = int(windows[ok[0]]) if ok.size else n - 1
    return float(tau_running[m - 1]), m


def autocorrelation_time(series, c: float = 5.0) -> AutocorrelationTime:
    """Integrated autocorrelation time with Sokal's automatic window (module docstring).

    Args:
        series: the time series (at least 8 values, not constant).
        c: window factor; the window M is the smallest with M ≥ c τ_int(M).

    Returns:
        An `AutocorrelationTime`.
    """
    x = _as_finite(series, "series", min_size=8)
    if np.all(x == x[0]):
        raise ValueError(f"all {x.size} values of series are equal ({x[0]!r})")
    if not c > 0:
        raise ValueError(f"c must be positive, got {c!r}")
    n = x.size
    dev = x - x.mean()
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    spec = np.fft.rfft(dev, nfft)
    acov = np.fft.irfft(spec * np.conj(spec), nfft)[:n] / n
    acf = acov / acov[0]
    tau, m = sokal_window(acf, c)
    tau_err = math.sqrt(2.0 * (2 * m + 1) / n) * abs(tau)
    var = float(x.var(ddof=1))
    return AutocorrelationTime(
        tau_int=tau,
        tau_int_err=tau_err,
        window=m,
        error_of_mean=math.sqrt(max(2.0 * tau, 0.0) * var / n),
        acf=acf[: m + 1],
    )


def mean_autocorrelation_time(runs, min_size: int = 16) -> float:
    """Mean τ_int (:func:`autocorrelation_time`, in samples) over the runs of a point that have at
    least ``min_size`` samples and are not constant; NaN if none has. The one τ_int of a set of runs
    (their lengths differ little, so the plain mean serves)."""
    taus = [autocorrelation_time(x).tau_int for x in (np.asarray(r, dtype=float) for r in runs)
            if x.size >= min_size and np.ptp(x) > 0]
    return float(np.mean(taus)) if taus else math.nan


def block_length(tau_int: float, n_samples: Optional[int] = None) -> int:
    """Moving-block (and batch) length of a bootstrap of a series with integrated autocorrelation
    time ``tau_int`` samples: ceil(2 τ_int), at least 1 (1 for NaN: no correlation measured), and
    with ``n_samples`` at most a quarter of them (a bootstrap needs a few blocks); blocks of 2 τ_int
    are about independent."""
    length = max(1, int(math.ceil(2.0 * tau_int))) if math.isfinite(tau_int) else 1
    return length if n_samples is None else min(length, max(1, int(n_samples) // 4))


def correlation_score(x, y) -> Tuple[float, float]:
    """(r, z): the correlation coefficient of two equally long series and its Fisher score
    z = atanh(r) √(n_eff − 3), about N(0, 1) if they are independent. Each series is correlated in
    time, which widens the spread of r (Bartlett: var r ≈ Σ_k ρ_x(k) ρ_y(k) / n); n_eff = n / (2 τ_max),
    with τ_max the larger τ_int (at least ½), bounds that from below (at least 4, so that z is defined)."""
    a = _as_finite(x, "x", min_size=16)
    b = _as_finite(y, "y", min_size=16)
    if a.size != b.size:
        raise ValueError(f"x and y must be equally long, got {a.size} and {b.size} values")
    tau = max(0.5, autocorrelation_time(a).tau_int, autocorrelation_time(b).tau_int)
    r = float(np.corrcoef(a, b)[0, 1])
    return r, float(math.atanh(r) * math.sqrt(max(a.size / (2.0 * tau) - 3.0, 1.0)))


def in_inverse_sqrt_regime(exponent: float, exponent_error: float) -> bool:
    """Whether a free fit σ ∝ t^exponent of an error against run time agrees with the t^−½ of
    independent blocks: within 3 of its standard errors or 0.15, whichever is larger (the prefixes
    of one set of runs are correlated, so their fit's error is itself an estimate)."""
    return abs(exponent + 0.5) <= max(3.0 * exponent_error, 0.15)


# ----------------------------------------------------------------------------------------------
# equilibration detection


@dataclass
class Equilibration:
    """Result of `equilibration_start`.

    Attributes:
        start: t₀, the number of initial samples to drop.
        n_effective: N_eff(t₀) = (N − t₀)/g(t₀).
        inefficiency: g(t₀) = 2 τ_int of x[t₀:] (at least 1).
        candidates, n_effective_curve: the t₀ grid and N_eff on it.
    """

    start: int
    n_effective: float
    inefficiency: float
    candidates: np.ndarray = field(repr=False)
    n_effective_curve: np.ndarray = field(repr=False)


def equilibration_start(series, max_fraction: float = 0.5, candidates: int = 100,
                        min_keep: int = 32) -> Equilibration:
    """The number of initial samples to drop so that the rest is stationary (module docstring).

    Args:
        series: the time series (at least 2·min_keep finite values).
        max_fraction: the largest fraction of the series that may be dropped (0 < f < 1).
        candidates: at most this many values of t₀ are tried (evenly spaced, including 0).
        min_keep: at least this many samples are kept (>= 8).

    Returns:
        An `Equilibration`.
    """
    x = _as_finite(series, "series", min_size=16)
    if not (isinstance(max_fraction, (int, float)) and 0 < max_fraction < 1):
        raise ParameterError(f"invalid parameter max_fraction = {max_fraction!r}: a number in (0, 1)")
    if isinstance(candidates, bool) or not isinstance(candidates, (int, np.integer)) or candidates < 2:
        raise ParameterError(f"invalid parameter candidates = {candidates!r}: an integer >= 2")
    if isinstance(min_keep, bool) or not isinstance(min_keep, (int, np.integer)) or min_keep < 8:
        raise ParameterError(f"invalid parameter min_keep = {min_keep!r}: an integer >= 8")
    n = x.size
    if n < 2 * min_keep:
        raise ParameterError(f"invalid parameter series: {n} values; equilibration detection needs at least "
                         f"{2 * min_keep}")
    last = min(int(max_fraction * n), n - min_keep)
    grid = np.unique(np.linspace(0, last, min(int(candidates), last + 1)).astype(int))
    neff = np.empty(grid.size)
    ineff = np.empty(grid.size)
    for i, t0 in enumerate(grid):
        rest = x[t0:]
        if np.all(rest == rest[0]):
            g = 1.0
        else:
            g = max(2.0 * autocorrelation_time(rest).tau_int, 1.0)
        ineff[i] = g
        neff[i] = (n - t0) / g
    best = int(np.argmax(neff))
    return Equilibration(start=int(grid[best]), n_effective=float(neff[best]), inefficiency=float(ineff[best]),
                         candidates=grid, n_effective_curve=neff)


# ----------------------------------------------------------------------------------------------
# power laws


@dataclass
class PowerLawFit:
    """Result of y = A Π_j x_j^{α_j}.

    Attributes:
        prefactor: A.
        prefactor_err: A·σ_ln A.
        exponents: α_j (fixed ones included).
        exponents_err: their standard errors (0 for fixed exponents).
        covariance: covariance of (ln A, free α_j) in that order.
        free: indices of the fitted exponents.
        chi2: Σ weighted squared residuals in ln y.
        dof: n − number of fitted parameters.
        p_value: P(χ²_dof ≥ chi2) (meaningful for absolute errors).
        scaled: whether the covariance was scaled by chi2/dof.
    """

    prefactor: float
    prefactor_err: float
    exponents: np.ndarray
    exponents_err: np.ndarray
    covariance: np.ndarray
    free: np.ndarray
    chi2: float
    dof: int
    p_value: float
    scaled: bool

    def predict(self, *x) -> np.ndarray:
        """A Π x_j^{α_j} at the given x_j."""
        if len(x) != self.exponents.size:
            raise ValueError(f"predict needs {self.exponents.size} variable(s), got {len(x)}")
        out = self.prefactor * np.ones(np.broadcast(*[np.asarray(v) for v in x]).shape)
        for xj, aj in zip(x, self.exponents):
            out = out * np.asarray(xj, dtype=float) ** aj
        return out


def fit_power_law(
    y,
    *x,
    y_err=None,
    absolute_sigma: bool = True,
    fixed_exponents: Optional[Dict[int, float]] = None,
) -> PowerLawFit:
    """Fit y = A Π_j x_j^{α_j} by weighted least squares in logarithms (module docstring).

    Args:
        y: positive observations.
        *x: one or more arrays of positive variables, each the length of y.
        y_err: standard errors of y (positive); None for an unweighted fit with the scale from the
            residuals.
        absolute_sigma: with y_err, take the errors as absolute (True) or scale the covariance by
            χ²/dof (False).
        fixed_exponents: {j: α_j} exponents held fixed.

    Returns:
        A `PowerLawFit`.
    """
    yv = _as_finite(y, "y")
    if not x:
        raise ValueError("fit_power_law needs at least one variable x")
    n = yv.size
    if np.any(yv <= 0):
        i = int(np.flatnonzero(yv <= 0)[0])
        raise ValueError(f"y must be positive for a power-law fit; y[{i}] = {yv[i]!r}")
    logs = []
    for j, xj in enumerate(x):
        xa = _as_finite(xj, f"x[{j}]")
        if xa.size != n:
            raise ValueError(f"x[{j}] must have the same length as y ({n}), got {xa.size}")
        if np.any(xa <= 0):
            i = int(np.flatnonzero(xa <= 0)[0])
            raise ValueError(f"x[{j}] must be positive for a power-law fit; x[{j}][{i}] = {xa[i]!r}")
        logs.append(np.log(xa))
    fixed = dict(fixed_exponents or {})
    for j in fixed:
        if not (isinstance(j, (int, np.integer)) and 0 <= j < len(x)):
            raise ValueError(f"fixed_exponents keys must be variable indices 0…{len(x) - 1}, got {j!r}")
        if not math.isfinite(float(fixed[j])):
            raise ValueError(f"fixed exponent for x[{j}] must be finite, got {fixed[j]!r}")
    free = np.array([j for j in range(len(x)) if j not in fixed], dtype=int)
    target = np.log(yv)
    for j, aj in fixed.items():
        target = target - float(aj) * logs[j]
    design = np.column_stack([np.ones(n)] + [logs[j] for j in free])
    n_par = design.shape[1]
    dof = n - n_par
    if y_err is None:
        sigma_log = np.ones(n)
        scaled = True
    else:
        ye = _as_finite(y_err, "y_err")
        if ye.size != n:
            raise ValueError(f"y_err must have the same length as y ({n}), got {ye.size}")
        if np.any(ye <= 0):
            i = int(np.flatnonzero(ye <= 0)[0])
            raise ValueError(f"y_err must be positive; y_err[{i}] = {ye[i]!r}")
        sigma_log = ye / yv
        scaled = not absolute_sigma
    if dof < (1 if scaled else 0):
        raise ValueError(
            f"a power-law fit with {n_par} parameter(s) needs at least {n_par + (1 if scaled else 0)} "
            f"data points here, got {n}"
        )
    sw = 1.0 / sigma_log
    a_w = design * sw[:, None]
    b_w = target * sw
    coef, _, rank, _ = np.linalg.lstsq(a_w, b_w, rcond=None)
    if rank < n_par:
        raise ValueError(
            "the variables are degenerate (constant or collinear in logarithms); the exponents "
            "cannot be determined"
        )
    resid = b_w - a_w @ coef
    chi2 = float(np.dot(resid, resid))
    cov = np.linalg.inv(a_w.T @ a_w)
    if scaled:
        cov = cov * (chi2 / dof)
    p_value = float(_sstats.chi2.sf(chi2, dof)) if dof > 0 else math.nan
    exps = np.zeros(len(x))
    exps_err = np.zeros(len(x))
    for j, aj in fixed.items():
        exps[j] = float(aj)
    exps[free] = coef[1:]
    exps_err[free] = np.sqrt(np.diag(cov)[1:])
    if not coef[0] < math.log(np.finfo(float).max):
        raise ValueError(f"the fitted prefactor exp({coef[0]:.6g}) overflows a float; rescale y or x")
    prefactor = float(math.exp(coef[0]))
    return PowerLawFit(
        prefactor=prefactor,
        prefactor_err=prefactor * math.sqrt(cov[0, 0]),
        exponents=exps,
        exponents_err=exps_err,
        covariance=cov,
        free=free,
        chi2=chi2,
        dof=int(dof),
        p_value=p_value,
        scaled=scaled,
    )


# ----------------------------------------------------------------------------------------------
# one-parameter profile likelihoods: one curve as a multiple of another, a power law in y


class _DeltaChi2Interval:
    """What the Δχ² = 1 fits below share: ``lower``/``upper`` bounds and their half width."""

    lower: float
    upper: float

    @property
    def error(self) -> float:
        """Half the width of the Δχ² = 1 interval (inf if it is unbounded)."""
        return 0.5 * (self.upper - self.lower)


def _least_on_grid(chi2, grid: np.ndarray, values: np.ndarray, xatol: float) -> Tuple[float, float]:
    """(parameter, χ²) at the least χ²: the grid's least value refined between its neighbours."""
    from scipy import optimize

    k = int(np.argmin(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best = optimize.minimize_scalar(chi2, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
    return float(best.x), float(best.fun)


def _chi2_p_value(chi2: float, dof: int) -> float:
    return float(_sstats.chi2.sf(chi2, dof)) if dof > 0 else math.nan


@dataclass(frozen=True)
class ScaleFit(_DeltaChi2Interval):
    """Result of y = s x with errors in both (:func:`fit_scale`).

    Attributes:
        scale: s at the least χ².
        lower, upper: where χ² is 1 above its least value (±inf where it never is: x consistent
            with zero leaves s unbounded).
        chi2, dof, p_value: the least χ², n − 1, and P(χ²_dof ≥ chi2): whether y is a multiple of x
            at all (the shapes agree).
        x, x_err, y, y_err: the data.
    """

    scale: float
    lower: float
    upper: float
    chi2: float
    dof: int
    p_value: float
    x: np.ndarray = field(repr=False)
    x_err: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    y_err: np.ndarray = field(repr=False)

    def sigmas_from(self, scale: float) -> float:
        """√(χ²(scale) − χ²_min): how many σ (profile likelihood) the data put ``scale`` away."""
        return math.sqrt(max(_scale_chi2(scale, self.x, self.x_err, self.y, self.y_err) - self.chi2, 0.0))


def _scale_data(x, x_err, y, y_err):
    x = _as_finite(x, "x")
    y = _as_finite(y, "y")
    ex = _as_finite(x_err, "x_err")
    ey = _as_finite(y_err, "y_err")
    if not x.size == y.size == ex.size == ey.size:
        raise ValueError(f"x, x_err, y and y_err must have the same length, got {x.size}, {ex.size}, "
                         f"{y.size}, {ey.size}")
    if np.any(ex < 0) or np.any(ey <= 0):
        raise ValueError("x_err must be >= 0 and y_err > 0")
    return x, ex, y, ey


def _scale_chi2(s: float, x, ex, y, ey) -> float:
    return float(np.sum((y - s * x) ** 2 / (ey**2 + (s * ex) ** 2)))


def fit_scale(x, x_err, y, y_err) -> ScaleFit:
    """Fit y = s x (one curve a multiple of another, e.g. a lift curve at two Re) with errors in
    both: the least χ²(s) = Σ (y_i − s x_i)² / (σ_y,i² + s² σ_x,i²), which for Gaussian errors is
    the profile likelihood of s with the true x_i as nuisance parameters; its Δχ² = 1 interval.

    Args:
        x, x_err: the reference curve and its errors (>= 0).
        y, y_err: the other curve at the same abscissae and its errors (> 0).

    Returns:
        A :class:`ScaleFit`.
    """
    from scipy import optimize

    x, ex, y, ey = _scale_data(x, x_err, y, y_err)
    w = 1.0 / ey**2
    sxx = float(np.sum(w * x * x))
    if sxx == 0.0:
        raise ValueError("x is zero everywhere: no scale can be fitted")
    s0 = float(np.sum(w * x * y)) / sxx

    def chi2(s):
        return _scale_chi2(s, x, ex, y, ey)

    e0 = 1.0 / math.sqrt(float(np.sum(x * x / (ey**2 + (s0 * ex) ** 2))))
    grid = s0 + e0 * np.linspace(-20.0, 20.0, 401)
    values = np.array([chi2(s) for s in grid])
    s_min, c_min = _least_on_grid(chi2, grid, values, 1e-9 * e0)
    target = c_min + 1.0

    def bound(direction: float) -> float:
        step = e0
        for _ in range(80):
            s = s_min + direction * step
            if chi2(s) > target:
                return float(optimize.brentq(lambda t: chi2(t) - target, *sorted((s_min, s)), xtol=1e-9 * e0))
            step *= 2.0
        return direction * math.inf

    dof = x.size - 1
    return ScaleFit(scale=s_min, lower=bound(-1.0), upper=bound(1.0), chi2=c_min, dof=dof,
                    p_value=_chi2_p_value(c_min, dof), x=x, x_err=ex, y=y, y_err=ey)


@dataclass(frozen=True)
class PowerProfileFit(_DeltaChi2Interval):
    """Result of y = A x^m fitted in y itself (:func:`fit_power_profile`).

    Attributes:
        exponent: m at the least χ².
        lower, upper: where χ²(m), minimised over A, is 1 above its least value (±inf where it never
            is within |m| <= 50).
        prefactor: A at the least χ².
        chi2, dof, p_value: the least χ², n − 2, and P(χ²_dof ≥ chi2) (NaN without dof).
        x, y, y_err: the data.
    """

    exponent: float
    lower: float
    upper: float
    prefactor: float
    chi2: float
    dof: int
    p_value: float
    x: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    y_err: np.ndarray = field(repr=False)

    def sigmas_from(self, exponent: float) -> float:
        """Signed √(χ²(exponent) − χ²_min): positive where the fit lies above ``exponent``."""
        distance = math.sqrt(max(_power_profile_chi2(exponent, self.x, self.y, self.y_err)[0] - self.chi2, 0.0))
        return math.copysign(distance, self.exponent - exponent)


def _power_profile_chi2(m: float, x, y, ey) -> Tuple[float, float]:
    """(χ², A) of y = A x^m at exponent m, with A at its least-squares value (linear in A)."""
    w = 1.0 / ey**2
    g = x**m
    gg = float(np.sum(w * g * g))
    if not (math.isfinite(gg) and gg > 0):
        return math.inf, math.nan
    a = float(np.sum(w * y * g)) / gg
    return float(np.sum(w * (y - a * g) ** 2)), a


def fit_power_profile(x, y, y_err) -> PowerProfileFit:
    """Fit y = A x^m by least squares in y (not in ln y), with the interval of m from its profile
    likelihood: χ²(m) minimised over A (linear, in closed form) and Δχ² = 1. Unlike a fit in
    logarithms (:func:`fit_power_law`) it needs no y > 0 and stays right where the relative errors
    of y are large (a point of 1 σ moves ln y by far more than its first-order σ/y).

    Args:
        x: abscissae (> 0), at least two distinct.
        y, y_err: values and their errors (> 0).

    Returns:
        A :class:`PowerProfileFit`.
    """
    from scipy import optimize

    x = _as_finite(x, "x")
    y = _as_finite(y, "y")
    ey = _as_finite(y_err, "y_err")
    if not x.size == y.size == ey.size:
        raise ValueError(f"x, y and y_err must have the same length, got {x.size}, {y.size}, {ey.size}")
    if np.any(x <= 0) or np.unique(x).size < 2:
        raise ValueError(f"x must be > 0 with at least two distinct values, got {x.tolist()!r}")
    if np.any(ey <= 0):
        raise ValueError("y_err must be > 0")

    def chi2(m):
        return _power_profile_chi2(m, x, y, ey)[0]

    # χ²(m) on a grid (all at once), refined at its least value; the Δχ² = 1 bounds between the grid
    # points that bracket them
    grid = np.linspace(-50.0, 50.0, 2001)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        g = x[None, :] ** grid[:, None]
        w = 1.0 / ey**2
        gg = np.sum(w * g * g, axis=1)
        a = np.sum(w * y * g, axis=1) / gg
        values = np.sum(w * (y - a[:, None] * g) ** 2, axis=1)
    values = np.where(np.isfinite(values) & (gg > 0), values, np.inf)
    m_min, c_min = _least_on_grid(chi2, grid, values, 1e-10)
    target = c_min + 1.0

    def bound(direction: float) -> float:
        side = np.flatnonzero((grid - m_min) * direction > 0)
        side = side[np.argsort(np.abs(grid[side] - m_min))]
        above = side[values[side] > target]
        if above.size == 0:
            return direction * math.inf
        return float(optimize.brentq(lambda t: chi2(t) - target, *sorted((m_min, float(grid[above[0]]))),
                                     xtol=1e-10))

    dof = x.size - 2
    return PowerProfileFit(exponent=m_min, lower=bound(-1.0), upper=bound(1.0),
                           prefactor=_power_profile_chi2(m_min, x, y, ey)[1], chi2=c_min, dof=dof,
                           p_value=_chi2_p_value(c_min, dof), x=x, y=y, y_err=ey)
