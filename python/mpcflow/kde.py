r"""Weighted Gaussian kernel density estimates, plug-in bandwidths and the radial distribution P(r).

This module turns samples of the colloid's radial position r_i (sect. 2.4 of Prohm, Gierlak & Stark,
Eur. Phys. J. E 35, 80 (2012), called "the paper" below; SPEC §5) into the radial probability density
P(r) per unit cross-sectional area, W(r) = 2πr P(r) (paper eq. 8), and their features r_max and the
full width at half maximum b (paper eq. 10).

Weighted kernel density estimate (paper eq. 9)
----------------------------------------------
With normalised weights p_i = w_i / Σ_j w_j,

    f̂(x) = Σ_i p_i K_h(x − x_i),   K_h(u) = exp(−u²/2h²) / (h √(2π)).

Two evaluations are provided:

* exact: the sum above, O(n·m) for m evaluation points (chunked);
* binned: linear binning of the samples onto an equispaced grid of spacing Δ (each sample's weight is
  split between its two neighbouring nodes in proportion to proximity), then a discrete convolution
  with the sampled kernel by FFT, O(n + M log M) (Wand & Jones, "Kernel Smoothing", 1995, App. D;
  Fan & Marron, J. Comput. Graph. Stat. 3, 35 (1994)).  Off-grid values are linear interpolations.
  Stated accuracy (a bound, not an estimate): for every x in the grid range

      |f̂_binned(x) − f̂_exact(x)| ≤ (Δ/h)² / 4 · K_h(0),   K_h(0) = 1/(h√(2π)),

  because linear binning replaces s ↦ K_h(x − s) by its linear interpolant between nodes (error
  ≤ Δ²/8 · max|K_h''| = (Δ/h)²/8 · K_h(0) per unit weight) and the final linear interpolation in x
  adds at most the same again.  The grid spacing is chosen from the requested `accuracy` ε as
  Δ = 2h√ε, so that the bound equals ε · K_h(0).  Kernel tails beyond 8.6 h (relative size 1e−16)
  are dropped.

Boundaries (reflection)
-----------------------
On a bounded support [lo, hi] every sample gets mirror images at 2·lo − x_i and 2·hi − x_i with the
same weight, and the estimate is restricted to [lo, hi] (Silverman 1986, sect. 2.10; Schuster 1985).
This keeps all probability inside the support.  For the radial distribution this is the natural
correction at r = 0: P is the density of a smooth axisymmetric 2-D distribution, hence an even function
of r with P'(0) = 0, which is exactly what the reflected estimate has; its bias there stays O(h²).  At
the accessible wall r = R − a the reflected estimate forces P' = 0; its bias is O(h·|P'(R−a)|), small
because the lift force diverges at the wall and drives P(r) and P'(r) to zero there.  Images of order
two (reflected twice) are omitted; their relative weight is below Φ(−(hi − lo)/h).

Bandwidths
----------
* Sheather & Jones (1991), J. R. Stat. Soc. B 53, 683, plug-in: "ste" (solve-the-equation, their
  eq. 12) and "dpi" (direct plug-in; Wand & Jones 1995, sect. 3.6.1), in the variant of R's
  ``stats::bw.SJ`` (normal-reference pilot bandwidths scaled by min(sd, IQR/1.349)).  With
  R(K) = 1/(2√π), μ₂(K) = 1 and φ the standard normal density, the functional estimates are

      ψ̂_r(g) = [Σ_i Σ_j p_i p_j g^{−r−1} φ^{(r)}((x_i − x_j)/g)] / (1 − Σ_i p_i²),    r = 4, 6,

  (diagonal terms included), the pilot bandwidths (AMSE-optimal for a normal reference of scale s)

      a = [2·φ^{(4)}(0) / (−ψ₆^N n_e)]^{1/7} = 1.2406 s n_e^{−1/7},
      b = [−2·φ^{(6)}(0) / (ψ₈^N n_e)]^{1/9} = 1.2302 s n_e^{−1/9},

  TD = −ψ̂₆(b), and h solves  h = [R(K) / (n_e ψ̂₄(α₂(h)))]^{1/5}  with
  α₂(h) = [2φ^{(4)}(0)/R(K)]^{1/7} (ψ̂₄(a)/TD)^{1/7} h^{5/7} = 1.3573 (ψ̂₄(a)/TD)^{1/7} h^{5/7}
  (ste), or  h = [R(K)/(n_e ψ̂₄(g))]^{1/5}  with  g = [2φ^{(4)}(0)/(n_e TD)]^{1/7} (dpi).
  R rounds these constants to 1.24, 1.23, 1.357, 2.394; the exact values are used here (the change
  in h is below 1e−4 relative).
* Weighted data (the paper's ref. [38], which SPEC identifies as B. Wang & X. Wang, "Bandwidth
  selection for weighted kernel density estimation", arXiv:0709.1616 (2007)).  The weighted
  formulation used here: normalised weights p_i; the sample size n is replaced by Kish's effective
  size n_e = 1/Σ p_i² wherever it enters through the variance (c1 = R(K)Σp_i², the pilot and hmax
  rules); the pairwise sums are normalised by 1/(1 − Σ p_i²) as above; the scale s uses the weighted
  standard deviation (reliability weights, also normalised by 1/(1 − Σp²)) and the weighted IQR (the
  type-7 quantile generalised by midpoint plotting positions, see `weighted_quantile`).  Reason for
  n_e: for a weighted estimate the integrated variance is R(K)/(n h) · E[w²]/E[w]² to leading order
  ≈ R(K) Σ p_i² / h, so the AMISE is that of an unweighted sample of size n_e, while the pairwise sum
  estimates ∫ f^{(r)} f with the weighted target density f.  For equal weights every expression is
  the classical one, so ``bw_sj`` reproduces R's ``bw.SJ`` (which sums pairs on 1000 bins; the
  difference is a few tenths of a percent, see the tests).
* Silverman's rule (R's ``bw.nrd0``): 0.9 min(sd, IQR/1.34) n_e^{−1/5}; Scott's variant (R's
  ``bw.nrd``): 1.06 min(sd, IQR/1.34) n_e^{−1/5}.

The pairwise sums of ψ̂_r are exact (O(n²), for n ≤ `SJ_EXACT_MAX_N` by default) or binned: the
samples are linearly binned on M nodes, the autocorrelation A_m = Σ_k c_k c_{k+m} of the node masses
is taken once by FFT, and ψ̂_r(g) ≈ Σ_m A_m φ_g^{(r)}(mΔ), which costs O(M) per evaluation.  The grid
is refined until the smallest pilot bandwidth spans ≥ 100 nodes (relative error of ψ̂ ≈ 1e−4, of h
≈ 2e−5).

Radial distribution (paper eqs. 8–10)
-------------------------------------
Samples r_i ∈ (0, R − a] get weights w_i = 1/(2π r_i): a sample at radius r represents a ring of
circumference 2πr, so the weighted estimate of the r-density estimates the per-area density P(r)
(up to normalisation), E[Σ w_i K_h(r − r_i)]/N = ∫ K_h(r − s) P(s) ds.  The estimate is reflected at
r = 0 and r = R − a and normalised so that ∫₀^{R−a} P(r) 2πr dr = 1 (the normalisation integral is
evaluated in closed form for the Gaussian kernel and its images).  The histogram divides the count
of each annulus [r_k, r_{k+1}) by N·π(r_{k+1}² − r_k²), its exact area, rather than by 2π r_centre·dr.

Caveat near the axis: the variance of Σ w_i K_h(r − r_i) at r → 0 is ∝ ∫ K_h(s)²/s ds, which
diverges logarithmically when P(0) > 0.  The estimate stays consistent, but its distribution is
skewed: a typical sample lacks the rare very heavy points with r_i ≲ R/√N, so P̂(0) is typically low
by a relative amount of order (R − a)/(h√N) (about 15% for a uniform disc, N = 2·10⁴, h = 0.06(R − a)).
For the annulus-shaped distributions of the paper, P(r) ≈ 0 near the axis and this does not matter.

Features: r_max is the maximum of P (refined by a parabola through the three highest nodes); r_±½
are the half-maximum crossings next to the peak, found by linear interpolation, and b = r₊½ − r₋½.
Errors come from a bootstrap over independent runs (or over samples if only one run is given).
Kernel smoothing biases r_max and b by O(h²); `radial_peak_features` removes the leading term by
Richardson extrapolation in h²: b₀ = 2 b(h) − b(√2 h), because b(h) = b₀ + c h² + O(h⁴), and the
estimate at √2·h is the estimate at h smoothed once more with K_h.

Joint distribution P(r, v_z): a product-kernel estimate (reflection in r only), normalised by
∫∫ P(r, v) 2πr dr dv = 1.  The conditional mean v̄_z(r) = ∫ v P(r, v) dv / ∫ P(r, v) dv is, for a
Gaussian kernel in v, exactly the weighted Nadaraya–Watson mean Σ p_i K_h(r − r_i) v_i / Σ p_i
K_h(r − r_i); its standard error is the delta-method (sandwich) value for independent samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple, Union

import numpy as np
from scipy import fft as _fft
from scipy import optimize as _optimize
from scipy import signal as _signal
from scipy import special as _special

from .stats import moving_block_indices

__all__ = [
    "SJ_EXACT_MAX_N",
    "effective_sample_size",
    "weighted_mean",
    "weighted_std",
    "weighted_quantile",
    "bw_silverman",
    "bw_scott",
    "bw_sj",
    "select_bandwidth",
    "kde_exact",
    "kde_binned",
    "BinnedKDE",
    "radial_weights",
    "radial_kde",
    "radial_kde_band",
    "radial_histogram",
    "radial_kde_replicates",
    "RadialDistribution",
    "RadialHistogram",
    "peak_features",
    "PeakShape",
    "radial_peak_features",
    "PeakFeatures",
    "joint_radial_velocity_kde",
    "JointDistribution",
    "conditional_mean_kde",
    "ConditionalMean",
    "conditional_mean_histogram",
    "isotropy_test",
]

SQRT_2PI = math.sqrt(2.0 * math.pi)
SQRT_PI = math.sqrt(math.pi)
#: Up to this many samples `bw_sj` sums the pairs exactly (n(n−1)/2 pairs); above it, binned.
SJ_EXACT_MAX_N = 1500
# Kernel support used for convolutions: φ(8.6)/φ(0) ≈ 9e−17, below double rounding of the sum.
_KERNEL_CUTOFF = 8.6
# Cut-off for the derivative kernels in ψ̂_r: u⁶ φ(u) at u = 13 is ≈ 1e−27 relative.
_DERIVATIVE_CUTOFF = 13.0
# Nodes per smallest pilot bandwidth in the binned functional estimates.
_SJ_NODES_PER_PILOT = 100.0
_SJ_MAX_GRID = 1 << 22
_BINNED_MAX_GRID = 1 << 23

# Exact normal-reference constants of the SJ method (R rounds them, see the module docstring).
_PHI4_0 = 3.0 / SQRT_2PI  # φ⁽⁴⁾(0)
_PHI6_0 = -15.0 / SQRT_2PI  # φ⁽⁶⁾(0)
_RK = 1.0 / (2.0 * SQRT_PI)  # R(K) = ∫K² for the Gaussian kernel
# ψ₆ and ψ₈ of the standard normal density: ψ_r = (−1)^{r/2} r! / ((2σ)^{r+1} (r/2)! √π).
_PSI6_NORMAL = -15.0 / (16.0 * SQRT_PI)
_PSI8_NORMAL = 105.0 / (32.0 * SQRT_PI)
_PILOT_A = (2.0 * _PHI4_0 / (-_PSI6_NORMAL)) ** (1.0 / 7.0)  # 1.2406
_PILOT_B = (-2.0 * _PHI6_0 / _PSI8_NORMAL) ** (1.0 / 9.0)  # 1.2302
_ALPHA2 = (2.0 * _PHI4_0 / _RK) ** (1.0 / 7.0)  # 1.3573
_DPI_CONST = 2.0 * _PHI4_0  # 2.3937
# hmax of R's bw.SJ: 1.144 s n^{-1/5} (the normal-reference oversmoothed bound), R's own constant.
_HMAX_CONST = 1.144


# ----------------------------------------------------------------------------------------------
# input validation


def _as_samples(values, name: str, *, min_size: int = 1) -> np.ndarray:
    """Return a finite, non-empty 1-D float array or raise ValueError naming the parameter."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of real numbers, got {values!r}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got an array of shape {arr.shape}")
    if arr.size < min_size:
        raise ValueError(
            f"{name} must hold at least {min_size} value(s), got {arr.size}"
            + (" (empty array)" if arr.size == 0 else "")
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} must be finite; {name}[{i}] = {arr[i]!r} ({int(bad.sum())} non-finite value(s))"
        )
    return arr


def _as_weights(weights, n: int, name: str = "weights") -> np.ndarray:
    """Return positive finite weights of length n (ones if None) or raise ValueError."""
    if weights is None:
        return np.ones(n)
    w = _as_samples(weights, name)
    if w.size != n:
        raise ValueError(f"{name} must have the same length as the samples ({n}), got {w.size}")
    nonpos = w <= 0
    if nonpos.any():
        i = int(np.flatnonzero(nonpos)[0])
        raise ValueError(
            f"{name} must be strictly positive; {name}[{i}] = {w[i]!r} "
            f"({int(nonpos.sum())} value(s) ≤ 0)"
        )
    return w


def _require_spread(x: np.ndarray, name: str) -> None:
    if x.size < 2:
        raise ValueError(f"{name} must hold at least 2 samples for a bandwidth, got {x.size}")
    if np.all(x == x[0]):
        raise ValueError(
            f"all {x.size} values of {name} are equal ({x[0]!r}); a bandwidth needs samples "
            "with non-zero spread"
        )


def _positive_scalar(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a positive number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


# ----------------------------------------------------------------------------------------------
# weighted summaries


def _normalise(weights: np.ndarray) -> np.ndarray:
    """Positive finite weights divided by their sum. They are scaled by the largest one first,
    so that the sum cannot overflow (three weights of 1e308 sum to inf, and every p would be 0)."""
    scaled = weights / weights.max()
    return scaled / scaled.sum()


def effective_sample_size(weights) -> float:
    """Kish's effective sample size n_e = (Σw)² / Σw².

    Args:
        weights: positive weights.

    Returns:
        n_e, equal to the number of samples for equal weights.
    """
    w = _as_weights(weights, np.size(weights))
    p = _normalise(w)
    return float(1.0 / np.dot(p, p))


def weighted_mean(x, weights=None) -> float:
    """Weighted mean Σ p_i x_i.

    Args:
        x: samples.
        weights: positive weights (None: equal).

    Returns:
        The weighted mean.
    """
    x = _as_samples(x, "x")
    p = _normalise(_as_weights(weights, x.size))
    return float(np.dot(p, x))


def weighted_std(x, weights=None) -> float:
    """Weighted standard deviation with the unbiased reliability-weight normalisation.

    var = Σ p_i (x_i − x̄)² / (1 − Σ p_i²), which is the usual (n − 1)-normalised variance for equal
    weights.

    Args:
        x: samples (at least two).
        weights: positive weights (None: equal).

    Returns:
        The weighted standard deviation.
    """
    x = _as_samples(x, "x", min_size=2)
    p = _normalise(_as_weights(weights, x.size))
    return _weighted_std(x, p)


def _weighted_std(x: np.ndarray, p: np.ndarray) -> float:
    mean = np.dot(p, x)
    denom = 1.0 - np.dot(p, p)
    return float(math.sqrt(np.dot(p, (x - mean) ** 2) / denom))


def weighted_quantile(x, q, weights=None):
    """Weighted quantile that reduces to R's default (type 7) quantile for equal weights.

    The sorted samples x_(k) get plotting positions
    u_k = (C_k − p_k/2 − p_(1)/2) / (1 − p_(1)/2 − p_(n)/2), where C_k is the cumulative normalised
    weight and p_k the weight of x_(k); u runs from 0 to 1, and for p_k = 1/n it is (k − 1)/(n − 1),
    the type-7 positions.  The quantile is the linear interpolation of x_(k) at u = q.  The rule is
    equivariant under x → s·x + t for any s ≠ 0.

    Args:
        x: samples.
        q: probability or array of probabilities in [0, 1].
        weights: positive weights (None: equal).

    Returns:
        The quantile(s), a float for scalar q.
    """
    x = _as_samples(x, "x")
    p = _normalise(_as_weights(weights, x.size))
    qa = np.asarray(q, dtype=float)
    if not np.all(np.isfinite(qa)) or np.any((qa < 0) | (qa > 1)):
        raise ValueError(f"q must be probabilities in [0, 1], got {q!r}")
    out = _weighted_quantile(x, qa, p)
    return float(out) if np.ndim(out) == 0 else out


def _weighted_quantile(x: np.ndarray, q, p: np.ndarray):
    order = np.argsort(x, kind="stable")
    xs = x[order]
    ps = p[order]
    if xs.size == 1:
        return np.full(np.shape(q), xs[0]) if np.ndim(q) else xs[0]
    cum = np.cumsum(ps)
    positions = (cum - 0.5 * ps - 0.5 * ps[0]) / (1.0 - 0.5 * ps[0] - 0.5 * ps[-1])
    return _interpolate(q, positions, xs)


def _interpolate(q, positions, xs):
    """Linear interpolation of xs at q in positions (increasing, from 0 to 1).  Unlike np.interp,
    which forms the slope (x₁ − x₀)/(u₁ − u₀), it stays finite for finite data near the float limit."""
    qa = np.asarray(q, dtype=float)
    i = np.clip(np.searchsorted(positions, qa, side="right") - 1, 0, positions.size - 2)
    u0, u1 = positions[i], positions[i + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.where(u1 > u0, (qa - u0) / (u1 - u0), 0.0), 0.0, 1.0)
    x0, x1 = xs[i], xs[i + 1]
    with np.errstate(over="ignore", invalid="ignore"):
        step = x0 + t * (x1 - x0)
        convex = x0 * (1.0 - t) + x1 * t
    out = np.where(np.isfinite(x1 - x0), step, convex)
    out = np.where(x0 == x1, x0, out)
    return out if out.ndim else out[()]


def _sj_scale(x: np.ndarray, p: np.ndarray, iqr_factor: float) -> float:
    """min(sd, IQR/iqr_factor); the sd alone if the IQR vanishes (heavily tied data)."""
    sd = _weighted_std(x, p)
    q25, q75 = _weighted_quantile(x, np.array([0.25, 0.75]), p)
    iqr_scale = (q75 - q25) / iqr_factor
    if iqr_scale <= 0:
        return sd
    return min(sd, iqr_scale)


# ----------------------------------------------------------------------------------------------
# baseline bandwidths


def bw_silverman(x, weights=None) -> float:
    """Silverman's rule of thumb, R's ``bw.nrd0``: h = 0.9 min(sd, IQR/1.34) n_e^{−1/5}.

    Args:
        x: samples (at least two, not all equal).
        weights: positive weights (None: equal); weighted sd/IQR and n_e = 1/Σp² are used.

    Returns:
        The bandwidth.
    """
    x = _as_samples(x, "x")
    _require_spread(x, "x")
    p = _normalise(_as_weights(weights, x.size))
    n_eff = 1.0 / np.dot(p, p)
    return 0.9 * _sj_scale(x, p, 1.34) * n_eff ** (-0.2)


def bw_scott(x, weights=None) -> float:
    """Scott's normal-reference rule, R's ``bw.nrd``: h = 1.06 min(sd, IQR/1.34) n_e^{−1/5}.

    Args:
        x: samples (at least two, not all equal).
        weights: positive weights (None: equal).

    Returns:
        The bandwidth.
    """
    x = _as_samples(x, "x")
    _require_spread(x, "x")
    p = _normalise(_as_weights(weights, x.size))
    n_eff = 1.0 / np.dot(p, p)
    return 1.06 * _sj_scale(x, p, 1.34) * n_eff ** (-0.2)


# ----------------------------------------------------------------------------------------------
# Sheather–Jones


def _phi_derivative(u: np.ndarray, order: int) -> np.ndarray:
    """φ^{(order)}(u) for order 4 or 6 (Hermite polynomial times the normal density)."""
    u2 = u * u
    phi = np.exp(-0.5 * u2) / SQRT_2PI
    if order == 4:
        return (u2 * u2 - 6.0 * u2 + 3.0) * phi
    if order == 6:
        return ((u2 - 15.0) * u2 + 45.0) * u2 * phi - 15.0 * phi
    raise ValueError(f"order must be 4 or 6, got {order}")


class _PairSums:
    """Σ_i Σ_j p_i p_j φ_g^{(r)}(x_i − x_j) / (1 − Σp²), exact or on a linear-binned grid."""

    def __init__(self, x: np.ndarray, p: np.ndarray, mode: str, min_pilot: float):
        self.sum_p2 = float(np.dot(p, p))
        self.mode = mode
        self.x = x
        self.p = p
        if mode == "exact":
            iu, ju = np.triu_indices(x.size, k=1)
            self.diffs = x[iu] - x[ju]
            self.pair_weights = p[iu] * p[ju]
        else:
            self._build_grid(min_pilot)

    def _build_grid(self, min_pilot: float) -> None:
        lo, hi = float(self.x.min()), float(self.x.max())
        span = hi - lo
        m = int(math.ceil(span * _SJ_NODES_PER_PILOT / min_pilot)) + 1
        m = max(m, 512)
        if m > _SJ_MAX_GRID:
            m = _SJ_MAX_GRID
        self.grid_size = m
        self.delta = span / (m - 1)
        masses = _linear_bin(self.x, self.p, lo, self.delta, m)
        nfft = _fft.next_fast_len(2 * m, real=True)
        spec = _fft.rfft(masses, nfft)
        self.autocorr = _fft.irfft(spec * np.conj(spec), nfft)[:m]

    def resolves(self, g: float) -> bool:
        """True if the binned grid resolves bandwidth g (exact mode always does)."""
        if self.mode == "exact":
            return True
        return g / self.delta >= 0.99 * _SJ_NODES_PER_PILOT or self.grid_size >= _SJ_MAX_GRID

    def psi(self, order: int, g: float) -> float:
        if self.mode == "exact":
            off = np.dot(self.pair_weights, _phi_derivative(self.diffs / g, order))
            diag = self.sum_p2 * _phi_derivative(np.zeros(1), order)[0]
            total = 2.0 * off + diag
        else:
            n_lags = min(self.grid_size, int(_DERIVATIVE_CUTOFF * g / self.delta) + 2)
            kern = _phi_derivative(np.arange(n_lags) * (self.delta / g), order)
            total = self.autocorr[0] * kern[0] + 2.0 * np.dot(self.autocorr[1:n_lags], kern[1:])
        return float(total / ((1.0 - self.sum_p2) * g ** (order + 1)))


def bw_sj(x, weights=None, method: str = "ste", pairwise: str = "auto") -> float:
    """Sheather–Jones plug-in bandwidth for (weighted) data; R's ``bw.SJ`` for equal weights.

    See the module docstring for the equations (Sheather & Jones 1991, eq. 12; the weighted
    form with normalised weights, n → n_e = 1/Σp² and pairwise sums over 1 − Σp²).

    Args:
        x: samples (at least two, not all equal).
        weights: positive weights (None: equal); scaling all weights by a constant changes nothing.
        method: "ste" (solve-the-equation) or "dpi" (direct plug-in).
        pairwise: "exact" (O(n²) pair sums), "binned" (linear binning + FFT autocorrelation), or
            "auto" (exact for n ≤ SJ_EXACT_MAX_N).

    Returns:
        The bandwidth h (same units as x).

    Raises:
        ValueError: bad input, or a sample so sparse that the functional estimates are not positive.
    """
    x = _as_samples(x, "x")
    _require_spread(x, "x")
    w = _as_weights(weights, x.size)
    if method not in ("ste", "dpi"):
        raise ValueError(f"method must be 'ste' or 'dpi', got {method!r}")
    if pairwise not in ("auto", "exact", "binned"):
        raise ValueError(f"pairwise must be 'auto', 'exact' or 'binned', got {pairwise!r}")
    if pairwise == "auto":
        pairwise = "exact" if x.size <= SJ_EXACT_MAX_N else "binned"
    # Centre and scale first: the result is exactly equivariant under x → s·x + t and the binned
    # grid does not depend on the location of the data.
    centre = float(np.median(x))
    unit = float(np.max(np.abs(x - centre)))
    z = (x - centre) / unit
    p = _normalise(w)
    n_eff = 1.0 / np.dot(p, p)
    scale = _sj_scale(z, p, 1.349)
    pilot_a = _PILOT_A * scale * n_eff ** (-1.0 / 7.0)
    pilot_b = _PILOT_B * scale * n_eff ** (-1.0 / 9.0)
    hmax = _HMAX_CONST * scale * n_eff ** (-0.2)
    c1 = _RK / n_eff

    min_pilot = min(pilot_a, pilot_b, hmax)
    for _attempt in range(8):
        sums = _PairSums(z, p, pairwise, min_pilot)
        h, smallest_g = _solve_sj(sums, method, c1, n_eff, pilot_a, pilot_b, hmax)
        if sums.resolves(smallest_g):
            break
        min_pilot = smallest_g  # refine the grid to resolve the pilot actually used
    bandwidth = h * unit
    if not (np.isfinite(bandwidth) and bandwidth >= np.finfo(float).tiny):
        raise ValueError(f"the samples' spread ({unit!r}) is too close to the float limits for a bandwidth "
                         f"(got {bandwidth!r}); rescale x")
    return bandwidth


def _solve_sj(sums: _PairSums, method, c1, n_eff, pilot_a, pilot_b, hmax):
    td = -sums.psi(6, pilot_b)
    if not math.isfinite(td) or td <= 0:
        raise ValueError(
            f"sample too sparse for the Sheather–Jones bandwidth: −ψ̂₆(b) = {td:.3g} is not positive "
            f"(n_e = {n_eff:.1f}); use bw_silverman or a fixed bandwidth"
        )
    if method == "dpi":
        g = (_DPI_CONST / (n_eff * td)) ** (1.0 / 7.0)
        sd = sums.psi(4, g)
        if sd <= 0:
            raise ValueError(f"sample too sparse for the SJ bandwidth: ψ̂₄(g) = {sd:.3g} ≤ 0")
        return (c1 / sd) ** 0.2, min(g, pilot_b)
    sda = sums.psi(4, pilot_a)
    if sda <= 0:
        raise ValueError(f"sample too sparse for the SJ bandwidth: ψ̂₄(a) = {sda:.3g} ≤ 0")
    alpha2 = _ALPHA2 * (sda / td) ** (1.0 / 7.0)

    def fixed_point_gap(h: float) -> float:
        sd = sums.psi(4, alpha2 * h ** (5.0 / 7.0))
        if sd <= 0:
            # ψ₄ is positive for any density; a non-positive estimate means h is far too small
            return math.inf
        return (c1 / sd) ** 0.2 - h

    lower, upper = 0.1 * hmax, hmax
    f_lo, f_hi = fixed_point_gap(lower), fixed_point_gap(upper)
    tries = 0
    # widen the bracket as R does, alternately up by 1.2 and down by 1.2
    while f_lo * f_hi > 0:
        if tries >= 200:
            raise ValueError(
                "no solution of the Sheather–Jones equation found in "
                f"[{lower:.3g}, {upper:.3g}] (scaled units)"
            )
        if tries % 2 == 0:
            upper *= 1.2
            f_hi = fixed_point_gap(upper)
        else:
            lower /= 1.2
            f_lo = fixed_point_gap(lower)
        tries += 1
    if math.isinf(f_lo):
        # shrink the infinite end towards a finite value for brentq
        lo_ok = lower
        while math.isinf(fixed_point_gap(lo_ok)):
            lo_ok = 0.5 * (lo_ok + upper)
        lower = lo_ok
    h = _optimize.brentq(fixed_point_gap, lower, upper, xtol=1e-13 * hmax, rtol=1e-12)
    return h, min(alpha2 * h ** (5.0 / 7.0), pilot_a, pilot_b)


def select_bandwidth(x, weights=None, bandwidth: Union[str, float] = "sj") -> float:
    """Resolve a bandwidth specification to a number.

    Args:
        x: samples.
        weights: positive weights (None: equal).
        bandwidth: a positive number, or "sj"/"sj-ste", "sj-dpi", "silverman", "scott".

    Returns:
        The bandwidth.
    """
    if isinstance(bandwidth, str):
        key = bandwidth.lower()
        if key in ("sj", "sj-ste", "ste"):
            return bw_sj(x, weights, method="ste")
        if key in ("sj-dpi", "dpi"):
            return bw_sj(x, weights, method="dpi")
        if key in ("silverman", "nrd0"):
            return bw_silverman(x, weights)
        if key in ("scott", "nrd"):
            return bw_scott(x, weights)
        raise ValueError(
            f"bandwidth must be a positive number or one of 'sj', 'sj-ste', 'sj-dpi', 'silverman', "
            f"'scott'; got {bandwidth!r}"
        )
    return _positive_scalar(bandwidth, "bandwidth")


# ----------------------------------------------------------------------------------------------
# kernel density estimates


def _check_support(x: np.ndarray, support, name: str = "samples"):
    if support is None:
        return None
    try:
        lo, hi = (float(v) for v in support)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"support must be a pair (lo, hi), got {support!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"support must be finite with lo < hi, got {support!r}")
    outside = (x < lo) | (x > hi)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(
            f"{name} must lie inside the support [{lo}, {hi}]; {name}[{i}] = {x[i]!r} "
            f"({int(outside.sum())} value(s) outside)"
        )
    return lo, hi


def kde_exact(points, samples, bandwidth: float, weights=None, support=None, chunk: int = 1 << 22):
    """Exact weighted Gaussian KDE f̂(x) = Σ p_i K_h(x − x_i) (paper eq. 9).

    Args:
        points: evaluation points.
        samples: the samples x_i.
        bandwidth: kernel standard deviation h > 0.
        weights: positive weights (None: equal); they are normalised.
        support: optional (lo, hi); the estimate is reflected at both ends and zero outside.
        chunk: number of kernel evaluations per block (memory bound).

    Returns:
        Array of f̂ at `points`, a probability density in x (integrates to 1 over the line, or
        over the support when reflected).
    """
    x = _as_samples(samples, "samples")
    h = _positive_scalar(bandwidth, "bandwidth")
    p = _normalise(_as_weights(weights, x.size))
    pts = _as_samples(points, "points")
    bounds = _check_support(x, support)
    centres, masses = _with_images(x, p, bounds)
    out = np.empty(pts.size)
    step = max(1, chunk // max(centres.size, 1))
    for start in range(0, pts.size, step):
        u = (pts[start : start + step, None] - centres[None, :]) / h
        out[start : start + step] = np.exp(-0.5 * u * u) @ masses
    out /= h * SQRT_2PI
    if bounds is not None:
        out[(pts < bounds[0]) | (pts > bounds[1])] = 0.0
    return out


def _with_images(x, p, bounds):
    if bounds is None:
        return x, p
    lo, hi = bounds
    return np.concatenate([x, 2 * lo - x, 2 * hi - x]), np.concatenate([p, p, p])


def _linear_bin(x: np.ndarray, masses: np.ndarray, origin: float, delta: float, m: int) -> np.ndarray:
    """Split each mass between the two nodes origin + kΔ around it (linear binning)."""
    pos = (x - origin) / delta
    left = np.clip(np.floor(pos).astype(np.int64), 0, m - 2)
    frac = pos - left
    out = np.bincount(left, weights=masses * (1.0 - frac), minlength=m)
    out += np.bincount(left + 1, weights=masses * frac, minlength=m)
    return out[:m]


@dataclass
class BinnedKDE:
    """A binned KDE on an equispaced grid.

    Attributes:
        grid: node positions.
        density: f̂ at the nodes.
        bandwidth: h.
        error_bound: guaranteed bound on |f̂_binned(x) − f̂_exact(x)| for x in the grid range
            (linear interpolation between nodes included).
        support: the reflection support or None.
    """

    grid: np.ndarray
    density: np.ndarray
    bandwidth: float
    error_bound: float
    support: Optional[Tuple[float, float]] = None

    def __call__(self, points) -> np.ndarray:
        """Linear interpolation of the binned estimate; zero outside the grid range."""
        pts = np.asarray(points, dtype=float)
        return np.interp(pts, self.grid, self.density, left=0.0, right=0.0)


def kde_binned(
    samples,
    bandwidth: float,
    weights=None,
    support=None,
    grid_range: Optional[Tuple[float, float]] = None,
    accuracy: float = 1e-5,
    grid_size: Optional[int] = None,
) -> BinnedKDE:
    """Binned (linear binning + FFT) weighted Gaussian KDE with a guaranteed accuracy.

    Args:
        samples: the samples x_i.
        bandwidth: h > 0.
        weights: positive weights (None: equal).
        support: optional (lo, hi) for reflection; the grid then spans exactly [lo, hi].
        grid_range: (lo, hi) of the grid without reflection; default min − 4h … max + 4h.
        accuracy: ε; the grid spacing Δ = 2h√ε makes the bound (Δ/h)²/4 · K_h(0) = ε · K_h(0).
        grid_size: force the number of nodes instead (the bound is computed from it).

    Returns:
        A `BinnedKDE` with the grid, the density at the nodes and the error bound.
    """
    x = _as_samples(samples, "samples")
    h = _positive_scalar(bandwidth, "bandwidth")
    p = _normalise(_as_weights(weights, x.size))
    bounds = _check_support(x, support)
    if bounds is not None:
        lo, hi = bounds
    elif grid_range is not None:
        lo, hi = (float(v) for v in grid_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"grid_range must be finite with lo < hi, got {grid_range!r}")
    else:
        lo, hi = float(x.min()) - 4 * h, float(x.max()) + 4 * h
    if grid_size is None:
        eps = _positive_scalar(accuracy, "accuracy")
        delta_target = 2.0 * h * math.sqrt(eps)
        spans = (hi - lo) / delta_target  # inf when h is near the float limit
        if not spans + 1 <= _BINNED_MAX_GRID:
            count = f"{spans + 1:.3g}" if math.isfinite(spans) else "more than 1e308"
            raise ValueError(
                f"accuracy={accuracy} needs {count} grid nodes for bandwidth {h:.3g} on a range of "
                f"{hi - lo:.3g}; relax accuracy or pass grid_size ≤ {_BINNED_MAX_GRID}"
            )
        m = max(math.ceil(spans) + 1, 16)
    else:
        m = int(grid_size)
        if m < 3:
            raise ValueError(f"grid_size must be at least 3, got {grid_size!r}")
    delta = (hi - lo) / (m - 1)
    grid = lo + delta * np.arange(m)
    density = _binned_convolve(x, p, h, lo, delta, m, bounds is not None, grid_range is not None)
    bound = 0.25 * (delta / h) ** 2 / (h * SQRT_2PI)
    return BinnedKDE(grid, density, h, bound, bounds)


def _binned_convolve(x, masses, h, lo, delta, m, reflect: bool, clip_outside: bool) -> np.ndarray:
    """Σ masses K_h(grid − x) on the grid lo + kΔ, k < m, by linear binning and FFT convolution.

    Samples outside the grid (possible only with an explicit grid_range) are binned on an extended
    grid so that their kernel tails are still counted.
    """
    n_kernel = int(math.ceil(_KERNEL_CUTOFF * h / delta))
    kernel = np.exp(-0.5 * (np.arange(-n_kernel, n_kernel + 1) * (delta / h)) ** 2) / (h * SQRT_2PI)
    if reflect:
        counts = _linear_bin(x, masses, lo, delta, m)
        # images about lo and hi fall on nodes −k and 2(m−1) − k: mirror the node masses; the
        # boundary nodes are their own images, so their mass counts twice
        pad = min(n_kernel, m - 1)
        centre = counts.copy()
        centre[0] *= 2.0
        centre[-1] *= 2.0
        ext = np.concatenate([counts[1 : pad + 1][::-1], centre, counts[m - 1 - pad : m - 1][::-1]])
        conv = _signal.fftconvolve(ext, kernel, mode="full")
        start = n_kernel + pad
        result = conv[start : start + m]
        # a second reflection is needed only if the kernel is wider than the support
        if n_kernel > m - 1:
            result = _reflect_wide(x, masses, h, lo, delta, m)
        return result
    if clip_outside:
        ext_lo = min(lo, float(x.min()))
        ext_hi = max(lo + delta * (m - 1), float(x.max()))
        k_lo = int(math.floor((ext_lo - lo) / delta))
        k_hi = int(math.ceil((ext_hi - lo) / delta))
        m_ext = k_hi - k_lo + 1
        counts = _linear_bin(x, masses, lo + k_lo * delta, delta, m_ext)
        conv = _signal.fftconvolve(counts, kernel, mode="full")
        start = n_kernel - k_lo
        return conv[start : start + m]
    counts = _linear_bin(x, masses, lo, delta, m)
    conv = _signal.fftconvolve(counts, kernel, mode="full")
    return conv[n_kernel : n_kernel + m]


def _reflect_wide(x, masses, h, lo, delta, m):
    """Reflection when the kernel is wider than the support: direct sum over node masses."""
    counts = _linear_bin(x, masses, lo, delta, m)
    hi = lo + delta * (m - 1)
    nodes = lo + delta * np.arange(m)
    # a mass at a boundary node has its image on the same node (see _binned_convolve); the sum over
    # the three copies of each node mass below already counts it twice there
    centres = np.concatenate([nodes, 2 * lo - nodes, 2 * hi - nodes])
    weights3 = np.concatenate([counts, counts, counts])
    u = (nodes[:, None] - centres[None, :]) / h
    return np.exp(-0.5 * u * u) @ weights3 / (h * SQRT_2PI)


# ----------------------------------------------------------------------------------------------
# radial distribution


def _check_radii(r, r_outer, name: str = "r") -> Tuple[np.ndarray, float]:
    r = _as_samples(r, name)
    r_outer = _positive_scalar(r_outer, "r_outer")
    nonpos = r <= 0
    if nonpos.any():
        i = int(np.flatnonzero(nonpos)[0])
        raise ValueError(
            f"{name} must be strictly positive radii (the weight 1/(2πr) diverges at r = 0); "
            f"{name}[{i}] = {r[i]!r} ({int(nonpos.sum())} value(s) ≤ 0)"
        )
    beyond = r > r_outer
    if beyond.any():
        i = int(np.flatnonzero(beyond)[0])
        raise ValueError(
            f"{name} must not exceed r_outer = R − a = {r_outer}; {name}[{i}] = {r[i]!r} "
            f"({int(beyond.sum())} value(s) beyond)"
        )
    return r, r_outer


def analysed_radii(r, r_outer: float) -> np.ndarray:
    """The radial samples of a run as the radial analyses take them: clipped at ``r_outer`` = R − a
    (the centre cannot pass it; rounding at the bounce-back can put a sample a few ulp beyond) and
    r = 0 dropped (the weight 1/(2πr) diverges there), in time order."""
    r = np.clip(np.asarray(r, dtype=float), None, r_outer)
    return r[r > 0]


def radial_weights(r) -> np.ndarray:
    """The weights w_i = 1/(2π r_i) of the paper's sect. 2.4.

    Args:
        r: strictly positive radii.

    Returns:
        The weights.
    """
    r = _as_samples(r, "r")
    if np.any(r <= 0):
        i = int(np.flatnonzero(r <= 0)[0])
        raise ValueError(f"r must be strictly positive radii; r[{i}] = {r[i]!r}")
    return 1.0 / (2.0 * math.pi * r)


def _ring_integral(c: np.ndarray, h: float, upper: float) -> np.ndarray:
    """∫₀^upper r K_h(r − c) dr for each centre c (closed form for the Gaussian kernel)."""
    # For a bandwidth near the float limit (c − 0)/h or its square overflows to ±inf; the closed
    # form then takes its exact limits (ndtr(±inf) = 1 or 0, exp(−inf) = 0), so the overflow is
    # not an error.
    with np.errstate(over="ignore"):
        a = (0.0 - c) / h
        b = (upper - c) / h
        phi_a = np.exp(-0.5 * a * a) / SQRT_2PI
        phi_b = np.exp(-0.5 * b * b) / SQRT_2PI
        return c * (_special.ndtr(b) - _special.ndtr(a)) + h * (phi_a - phi_b)


def _radial_normalisation(r: np.ndarray, p: np.ndarray, h: float, r_outer: float) -> float:
    """Z = ∫₀^{R−a} f̂_reflected(r) 2πr dr for the reflected weighted estimate f̂."""
    total = _ring_integral(r, h, r_outer) + _ring_integral(-r, h, r_outer)
    total += _ring_integral(2 * r_outer - r, h, r_outer)
    return float(2.0 * math.pi * np.dot(p, total))


@dataclass
class RadialDistribution:
    """The radial distribution estimated by a reflected weighted KDE.

    Attributes:
        r: grid on [0, R − a].
        P: probability density per unit cross-sectional area, ∫ P 2πr dr = 1.
        W: 2πr P, the density of the radial coordinate (paper eq. 8).
        bandwidth: h.
        r_outer: R − a.
        n_samples: number of samples.
        n_eff: Kish effective size of the weights 1/(2π r_i).
        P_error_bound: bound on the binned-vs-exact error of P (0 for exact evaluation).
    """

    r: np.ndarray
    P: np.ndarray
    W: np.ndarray
    bandwidth: float
    r_outer: float
    n_samples: int
    n_eff: float
    P_error_bound: float

    def __call__(self, points) -> np.ndarray:
        """P at arbitrary radii (linear interpolation)."""
        return np.interp(np.asarray(points, dtype=float), self.r, self.P, left=0.0, right=0.0)


def radial_kde(
    r,
    r_outer: float,
    bandwidth: Union[str, float] = "sj",
    grid: Optional[Sequence[float]] = None,
    accuracy: float = 1e-5,
    exact: bool = False,
) -> RadialDistribution:
    """P(r) and W(r) = 2πr P(r) from radial samples by the weighted KDE of the paper (eq. 9).

    Weights w_i = 1/(2π r_i); reflection at r = 0 and r = R − a; normalised so that
    ∫₀^{R−a} P(r) 2πr dr = 1 (see the module docstring for why reflection is appropriate).

    Args:
        r: radial positions r_i ∈ (0, R − a] of the colloid centre (angles are not needed since
            the distribution is axisymmetric; test that with `isotropy_test`).
        r_outer: R − a, the largest accessible radius.
        bandwidth: a number or a rule for `select_bandwidth` applied to (r_i, w_i); default the
            weighted Sheather–Jones solve-the-equation bandwidth.
        grid: evaluation radii for the exact evaluation; default the binned grid.
        accuracy: ε of the binned evaluation (`kde_binned`).
        exact: evaluate the sum exactly at `grid` (or at 2001 equispaced radii) instead of binning.

    Returns:
        A `RadialDistribution`.
    """
    r, r_outer = _check_radii(r, r_outer)
    # Proportional to radial_weights(r) = 1/(2πr), scaled by the smallest radius so that they lie
    # in (0, 1]: 1/(2πr) overflows for r below about 1e-309, and the estimate depends on the
    # weights only through their normalisation.
    w = r.min() / r
    h = select_bandwidth(r, w, bandwidth)
    p = _normalise(w)
    z = _radial_normalisation(r, p, h, r_outer)
    if exact or grid is not None:
        pts = np.linspace(0.0, r_outer, 2001) if grid is None else _as_samples(grid, "grid")
        f = kde_exact(pts, r, h, weights=w, support=(0.0, r_outer))
        bound = 0.0
    else:
        binned = kde_binned(r, h, weights=w, support=(0.0, r_outer), accuracy=accuracy)
        pts, f, bound = binned.grid, binned.density, binned.error_bound / z
    P = f / z
    return RadialDistribution(
        r=pts,
        P=P,
        W=2.0 * math.pi * pts * P,
        bandwidth=h,
        r_outer=r_outer,
        n_samples=r.size,
        n_eff=float(1.0 / np.dot(p, p)),
        P_error_bound=bound,
    )


@dataclass
class RadialHistogram:
    """Histogram estimate of the radial distribution.

    Attributes:
        edges: bin edges r_0 = 0 < r_1 < … < r_K = R − a.
        centres: bin centres.
        counts: samples per annulus.
        P: counts / (N π (r_{k+1}² − r_k²)), so that Σ P·area = 1 exactly.
        P_err: multinomial standard error of P, sqrt(counts (1 − counts/N)) / (N·area).
        W: counts / (N (r_{k+1} − r_k)), the density of r.
        W_err: standard error of W.
    """

    edges: np.ndarray
    centres: np.ndarray
    counts: np.ndarray
    P: np.ndarray
    P_err: np.ndarray
    W: np.ndarray
    W_err: np.ndarray


def radial_kde_replicates(series: Sequence, r_outer: float, bandwidth: float, block: int, n_boot: int = 100,
                          seed: int = 0):
    """Moving-block bootstrap replicates of the radial KDE of correlated runs: each run's analysed r
    series (:func:`analysed_radii`) resampled in blocks of `block` samples (say 2 τ_int), the runs
    pooled, the bandwidth kept fixed; yields one `RadialDistribution` per usable replicate."""
    series = [x for x in (analysed_radii(x, r_outer) for x in series) if x.size]
    rng = np.random.default_rng(seed)
    for _ in range(n_boot):
        rs = np.concatenate([x[moving_block_indices(x.size, min(block, x.size), rng)] for x in series])
        if rs.size < 2 or np.ptp(rs) == 0:
            continue
        yield radial_kde(rs, r_outer, bandwidth=bandwidth)


def radial_kde_band(series: Sequence, r_outer: float, bandwidth: float, block: int, r_eval,
                    n_boot: int = 100, seed: int = 0) -> Tuple[np.ndarray, np.ndarray, int]:
    """Pointwise 16–84 % band of the radial KDE of correlated runs (:func:`radial_kde_replicates`),
    each replicate's P(r) read at `r_eval`. Returns (lower, upper, replicates used); with no usable
    replicate the band is empty (NaN)."""
    r_eval = np.asarray(r_eval, dtype=float)
    reps = [np.interp(r_eval, Q.r, Q.P)
            for Q in radial_kde_replicates(series, r_outer, bandwidth, block, n_boot=n_boot, seed=seed)]
    if not reps:
        nan = np.full(r_eval.shape, np.nan)
        return nan, nan, 0
    lo, hi = np.percentile(np.asarray(reps), [16, 84], axis=0)
    return lo, hi, len(reps)


def radial_histogram(r, r_outer: float, bin_width: Optional[float] = None, bins: Optional[int] = None,
                     edges=None):
    """Histogram of P(r) and W(r) on annuli of [0, R − a] (paper Fig. 4).

    Counts are divided by the number of all samples, also where ``edges`` cover only part of
    [0, R − a]; the errors are multinomial, for independent samples (for correlated ones scale them
    by about √(2 τ_int), or take batch means).

    Args:
        r: radial positions r_i ∈ (0, R − a].
        r_outer: R − a.
        bin_width: radial bin width dr (the last bin is shortened to end at R − a).
        bins: number of equal bins instead of bin_width (default 50 if none is given).
        edges: the bin edges instead (strictly increasing, within [0, R − a]).

    Returns:
        A `RadialHistogram`.
    """
    r, r_outer = _check_radii(r, r_outer)
    if sum(x is not None for x in (bin_width, bins, edges)) > 1:
        raise ValueError("give one of bin_width, bins and edges, not several")
    if edges is not None:
        edges = _as_samples(edges, "edges", min_size=2)
        if np.any(np.diff(edges) <= 0) or edges[0] < 0 or edges[-1] > r_outer:
            raise ValueError(f"edges must be strictly increasing within [0, r_outer = {r_outer}], got "
                             f"[{edges[0]!r} … {edges[-1]!r}] ({edges.size} edges)")
    elif bin_width is not None:
        dr = _positive_scalar(bin_width, "bin_width")
        edges = np.arange(0.0, r_outer, dr)
        edges = np.append(edges, r_outer) if edges[-1] < r_outer else edges
    else:
        k = 50 if bins is None else int(bins)
        if k < 1:
            raise ValueError(f"bins must be a positive integer, got {bins!r}")
        edges = np.linspace(0.0, r_outer, k + 1)
    counts, _ = np.histogram(r, bins=edges)
    n = r.size
    area = math.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    width = np.diff(edges)
    frac = counts / n
    frac_err = np.sqrt(frac * (1.0 - frac) / n)
    return RadialHistogram(
        edges=edges,
        centres=0.5 * (edges[1:] + edges[:-1]),
        counts=counts,
        P=frac / area,
        P_err=frac_err / area,
        W=frac / width,
        W_err=frac_err / width,
    )


# ----------------------------------------------------------------------------------------------
# peak features


@dataclass
class PeakShape:
    """Peak of a sampled curve: position, height and half-maximum crossings (paper eq. 10).

    Attributes:
        r_max: position of the maximum.
        P_max: the maximum.
        r_minus_half, r_plus_half: half-maximum crossings left and right of the peak (NaN if the curve
            does not fall to half its maximum on that side).
        b: FWHM r₊½ − r₋½; for a peak on the axis (r_max at the first node) the curve is even in r and
            b = 2 r₊½.
    """

    r_max: float
    P_max: float
    r_minus_half: float
    r_plus_half: float
    b: float


def peak_features(r, P) -> PeakShape:
    """Peak position r_max and FWHM b of a curve P(r) sampled on an increasing grid.

    Args:
        r: increasing grid.
        P: values on the grid (at least 3 points).

    Returns:
        A `PeakShape`.
    """
    r = _as_samples(r, "r", min_size=3)
    P = _as_samples(P, "P", min_size=3)
    if r.size != P.size:
        raise ValueError(f"r and P must have the same length, got {r.size} and {P.size}")
    if np.any(np.diff(r) <= 0):
        raise ValueError("r must be strictly increasing")
    k = int(np.argmax(P))
    p_max = float(P[k])
    if p_max <= 0:
        raise ValueError(f"P must have a positive maximum, got max(P) = {p_max!r}")
    r_peak = float(r[k])
    if 0 < k < r.size - 1:
        # parabola through the three nodes around the maximum
        y0, y1, y2 = P[k - 1], P[k], P[k + 1]
        denom = y0 - 2 * y1 + y2
        if denom < 0:
            shift = 0.5 * (y0 - y2) / denom
            step = 0.5 * (r[k + 1] - r[k - 1])
            r_peak = float(r[k] + shift * step)
            p_max = float(y1 - 0.25 * (y0 - y2) * shift)
    half = 0.5 * p_max
    right = np.flatnonzero(P[k:] < half)
    if right.size:
        j = k + int(right[0])
        r_plus = float(np.interp(half, [P[j], P[j - 1]], [r[j], r[j - 1]]))
    else:
        r_plus = math.nan
    left = np.flatnonzero(P[: k + 1] < half)
    if left.size:
        j = int(left[-1])
        r_minus = float(np.interp(half, [P[j], P[j + 1]], [r[j], r[j + 1]]))
    else:
        r_minus = math.nan
    if k == 0 and r[0] <= 0.0:
        b = 2.0 * r_plus
    else:
        b = r_plus - r_minus
    return PeakShape(r_peak, p_max, r_minus, r_plus, b)


@dataclass
class PeakFeatures:
    """r_max and FWHM b of P(r) with bootstrap errors.

    Attributes:
        r_max, b: estimates (smoothing-bias corrected if `bias_corrected`).
        r_max_err, b_err: bootstrap standard errors (spread of the bootstrap replicates).
        r_max_raw, b_raw: uncorrected values read off P̂ at bandwidth h.
        bandwidth: h.
        bias_corrected: whether the Richardson correction was applied.
        n_resamples: bootstrap replicates.
        resampled: "runs" or "samples".
        replicates: array (n_resamples, 2) of (r_max, b) replicates.
    """

    r_max: float
    r_max_err: float
    b: float
    b_err: float
    r_max_raw: float
    b_raw: float
    bandwidth: float
    bias_corrected: bool
    n_resamples: int
    resampled: str
    replicates: np.ndarray = field(repr=False)


def _features_at(r, h, r_outer, corrected: bool, accuracy: float):
    w = 1.0 / (2.0 * math.pi * r)
    grid_size = None
    res = []
    for hh in ((h, h * math.sqrt(2.0)) if corrected else (h,)):
        # the same grid for both bandwidths (set by the smaller one)
        binned = kde_binned(r, hh, weights=w, support=(0.0, r_outer), accuracy=accuracy,
                            grid_size=grid_size)
        grid_size = binned.grid.size
        shape = peak_features(binned.grid, binned.density)
        res.append((shape.r_max, shape.b))
    raw = res[0]
    if not corrected:
        return raw, raw
    corr = (2 * res[0][0] - res[1][0], 2 * res[0][1] - res[1][1])
    return corr, raw


def radial_peak_features(
    runs,
    r_outer: float,
    bandwidth: Union[str, float] = "sj",
    n_resamples: int = 200,
    bias_correction: bool = True,
    seed=None,
    accuracy: float = 1e-4,
) -> PeakFeatures:
    """Peak position r_max and FWHM b of P(r) with bootstrap errors.

    The bandwidth is selected once on all samples and kept fixed in the bootstrap, which then
    measures the sampling error at that smoothing; the O(h²) smoothing bias is removed by Richardson
    extrapolation (module docstring) in the estimate and in every replicate.

    Args:
        runs: one array of radii, or a sequence of arrays from independent runs.  With several runs
            the bootstrap resamples whole runs (honest when samples within a run are correlated);
            with one array it resamples the samples (assumes they are independent, as for the
            paper's records every 1000th step).
        r_outer: R − a.
        bandwidth: number or rule (see `select_bandwidth`).
        n_resamples: bootstrap replicates.
        bias_correction: apply the Richardson correction of the smoothing bias.
        seed: seed or numpy Generator for the bootstrap.
        accuracy: ε of the binned evaluations.

    Returns:
        A `PeakFeatures`.
    """
    if not _is_ragged(runs):
        run_list = [_check_radii(runs, r_outer)[0]]
    else:
        run_list = [_check_radii(rr, r_outer, name=f"runs[{i}]")[0] for i, rr in enumerate(runs)]
        if not run_list:
            raise ValueError("runs must contain at least one array of radii, got none")
    n_resamples = int(n_resamples)
    if n_resamples < 2:
        raise ValueError(f"n_resamples must be at least 2, got {n_resamples}")
    rng = np.random.default_rng(seed)
    r_all = np.concatenate(run_list)
    w_all = 1.0 / (2.0 * math.pi * r_all)
    h = select_bandwidth(r_all, w_all, bandwidth)
    (r_max, b), (r_max_raw, b_raw) = _features_at(r_all, h, r_outer, bias_correction, accuracy)
    reps = np.empty((n_resamples, 2))
    by_runs = len(run_list) > 1
    for k in range(n_resamples):
        if by_runs:
            pick = rng.integers(0, len(run_list), len(run_list))
            sample = np.concatenate([run_list[i] for i in pick])
        else:
            sample = r_all[rng.integers(0, r_all.size, r_all.size)]
        reps[k] = _features_at(sample, h, r_outer, bias_correction, accuracy)[0]
    err = np.nanstd(reps, axis=0, ddof=1)
    return PeakFeatures(
        r_max=float(r_max),
        r_max_err=float(err[0]),
        b=float(b),
        b_err=float(err[1]),
        r_max_raw=float(r_max_raw),
        b_raw=float(b_raw),
        bandwidth=h,
        bias_corrected=bias_correction,
        n_resamples=n_resamples,
        resampled="runs" if by_runs else "samples",
        replicates=reps,
    )


def _is_ragged(runs) -> bool:
    """True if `runs` is a sequence of arrays (several runs), False for one flat array."""
    if isinstance(runs, np.ndarray):
        return runs.ndim > 1 or runs.dtype == object
    try:
        return any(np.ndim(item) > 0 for item in runs)
    except TypeError:
        return False


# ----------------------------------------------------------------------------------------------
# joint distribution and conditional mean


@dataclass
class JointDistribution:
    """Joint density P(r, v) on a grid, ∫∫ P(r, v) 2πr dr dv = 1.

    Attributes:
        r: radial grid on [0, R − a].
        v: velocity grid.
        P: array (len(r), len(v)).
        bandwidth_r, bandwidth_v: kernel widths.
    """

    r: np.ndarray
    v: np.ndarray
    P: np.ndarray
    bandwidth_r: float
    bandwidth_v: float

    def marginal_P(self) -> np.ndarray:
        """∫ P(r, v) dv, the per-area radial density P(r)."""
        return np.trapezoid(self.P, self.v, axis=1) if hasattr(np, "trapezoid") else np.trapz(
            self.P, self.v, axis=1
        )

    def conditional_mean(self) -> np.ndarray:
        """v̄(r) = ∫ v P(r, v) dv / ∫ P(r, v) dv on the grid (NaN where P(r) vanishes)."""
        integrate = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
        num = integrate(self.P * self.v[None, :], self.v, axis=1)
        den = integrate(self.P, self.v, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, num / den, np.nan)


def _check_pairs(r, v, r_outer):
    r, r_outer = _check_radii(r, r_outer)
    v = _as_samples(v, "v")
    if v.size != r.size:
        raise ValueError(f"v must have the same length as r ({r.size}), got {v.size}")
    return r, v, r_outer


def joint_radial_velocity_kde(
    r,
    v,
    r_outer: float,
    bandwidth_r: Union[str, float] = "sj",
    bandwidth_v: Union[str, float] = "sj",
    n_r: int = 256,
    n_v: int = 256,
    v_range: Optional[Tuple[float, float]] = None,
) -> JointDistribution:
    """Joint distribution P(r, v_z) by a product-kernel weighted KDE.

    Weights 1/(2π r_i); reflection at r = 0 and r = R − a (v is unchanged under reflection through
    the axis); bandwidths selected on the weighted marginals; linear binning in 2-D and separable
    FFT convolution.

    Args:
        r: radii r_i ∈ (0, R − a].
        v: velocities v_z,i (same length).
        r_outer: R − a.
        bandwidth_r, bandwidth_v: numbers or rules (see `select_bandwidth`).
        n_r, n_v: grid nodes in r and v.
        v_range: velocity grid range (default min − 4h_v … max + 4h_v).

    Returns:
        A `JointDistribution`.
    """
    r, v, r_outer = _check_pairs(r, v, r_outer)
    w = 1.0 / (2.0 * math.pi * r)
    h_r = select_bandwidth(r, w, bandwidth_r)
    h_v = select_bandwidth(v, w, bandwidth_v)
    p = _normalise(w)
    if n_r < 3 or n_v < 3:
        raise ValueError(f"n_r and n_v must be at least 3, got {n_r} and {n_v}")
    if v_range is None:
        v_lo, v_hi = float(v.min()) - 4 * h_v, float(v.max()) + 4 * h_v
    else:
        v_lo, v_hi = (float(t) for t in v_range)
        if not v_lo < v_hi:
            raise ValueError(f"v_range must have lo < hi, got {v_range!r}")
    dr = r_outer / (n_r - 1)
    dv = (v_hi - v_lo) / (n_v - 1)
    # linear binning in both coordinates
    pr = r / dr
    ir = np.clip(np.floor(pr).astype(np.int64), 0, n_r - 2)
    fr = pr - ir
    pv = (v - v_lo) / dv
    iv = np.floor(pv).astype(np.int64)
    fv = pv - iv
    counts = np.zeros((n_r, n_v))
    for di, wr in ((0, 1 - fr), (1, fr)):
        for dj, wv in ((0, 1 - fv), (1, fv)):
            jj = iv + dj
            ok = (jj >= 0) & (jj < n_v)  # masses outside an explicit v_range are dropped
            np.add.at(counts, (ir[ok] + di, jj[ok]), (p * wr * wv)[ok])
    # r direction: reflection at both ends
    n_kr = int(math.ceil(_KERNEL_CUTOFF * h_r / dr))
    pad = min(n_kr, n_r - 1)
    centre = counts.copy()
    centre[0] *= 2.0  # boundary nodes are their own images
    centre[-1] *= 2.0
    ext = np.concatenate([counts[1 : pad + 1][::-1], centre, counts[n_r - 1 - pad : n_r - 1][::-1]])
    kr = np.exp(-0.5 * (np.arange(-n_kr, n_kr + 1) * (dr / h_r)) ** 2) / (h_r * SQRT_2PI)
    conv = _signal.fftconvolve(ext, kr[:, None], mode="full", axes=0)
    conv = conv[n_kr + pad : n_kr + pad + n_r]
    n_kv = int(math.ceil(_KERNEL_CUTOFF * h_v / dv))
    kv = np.exp(-0.5 * (np.arange(-n_kv, n_kv + 1) * (dv / h_v)) ** 2) / (h_v * SQRT_2PI)
    conv = _signal.fftconvolve(conv, kv[None, :], mode="full", axes=1)[:, n_kv : n_kv + n_v]
    r_grid = dr * np.arange(n_r)
    v_grid = v_lo + dv * np.arange(n_v)
    z = _radial_normalisation(r, p, h_r, r_outer)
    return JointDistribution(r_grid, v_grid, conv / z, h_r, h_v)


@dataclass
class ConditionalMean:
    """Conditional mean v̄(r) with its standard error.

    Attributes:
        r: radial grid.
        mean: v̄(r).
        err: delta-method standard error (independent samples).
        n_local: local effective number of samples (Σ p K)² / Σ p² K², for judging reliability.
        bandwidth: h_r.
    """

    r: np.ndarray
    mean: np.ndarray
    err: np.ndarray
    n_local: np.ndarray
    bandwidth: float


def conditional_mean_kde(
    r,
    v,
    r_outer: float,
    bandwidth: Union[str, float] = "sj",
    n_r: int = 512,
) -> ConditionalMean:
    """Conditional mean v̄_z(r) = ∫ v P(r, v) dv / ∫ P(r, v) dv of the joint KDE, with errors.

    For a Gaussian kernel in v this is exactly m(r) = Σ p_i K_h(r − r_i) v_i / Σ p_i K_h(r − r_i)
    (weights p_i ∝ 1/r_i, reflection in r).  Its delta-method variance for independent samples is
    Σ p_i² K_h(r − r_i)² (v_i − m(r))² / (Σ p_i K_h(r − r_i))²; K_h² = K_{h/√2}/(2h√π), so all sums
    are binned convolutions.

    Args:
        r: radii r_i ∈ (0, R − a].
        v: values v_i (same length), e.g. axial velocities.
        r_outer: R − a.
        bandwidth: h_r, a number or a rule applied to the weighted radii.
        n_r: grid nodes on [0, R − a].

    Returns:
        A `ConditionalMean`.
    """
    r, v, r_outer = _check_pairs(r, v, r_outer)
    w = 1.0 / (2.0 * math.pi * r)
    h = select_bandwidth(r, w, bandwidth)
    p = _normalise(w)
    n_r = int(n_r)
    if n_r < 3:
        raise ValueError(f"n_r must be at least 3, got {n_r}")
    dr = r_outer / (n_r - 1)

    def smooth(masses, hh):
        return _binned_convolve(r, masses, hh, 0.0, dr, n_r, True, False)

    s0 = smooth(p, h)
    s1 = smooth(p * v, h)
    h2 = h / math.sqrt(2.0)
    scale2 = 1.0 / (2.0 * h * SQRT_PI)
    q0 = smooth(p * p, h2) * scale2
    q1 = smooth(p * p * v, h2) * scale2
    q2 = smooth(p * p * v * v, h2) * scale2
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(s0 > 0, s1 / s0, np.nan)
        var = (q2 - 2 * mean * q1 + mean * mean * q0) / (s0 * s0)
        n_local = np.where(q0 > 0, s0 * s0 / q0, 0.0)
    err = np.sqrt(np.clip(var, 0.0, None))
    return ConditionalMean(dr * np.arange(n_r), mean, err, n_local, h)


def conditional_mean_histogram(r, v, r_outer: float, bins: int = 25):
    """Histogram version of v̄(r): mean of v_i in each annulus, with its standard error.

    Args:
        r: radii r_i ∈ (0, R − a].
        v: values v_i.
        r_outer: R − a.
        bins: number of equal annuli.

    Returns:
        (centres, mean, err, counts); mean and err are NaN in bins with fewer than 2 samples.
    """
    r, v, r_outer = _check_pairs(r, v, r_outer)
    bins = int(bins)
    if bins < 1:
        raise ValueError(f"bins must be a positive integer, got {bins}")
    edges = np.linspace(0.0, r_outer, bins + 1)
    idx = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, bins - 1)
    counts = np.bincount(idx, minlength=bins).astype(float)
    s1 = np.bincount(idx, weights=v, minlength=bins)
    s2 = np.bincount(idx, weights=v * v, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts > 1, s1 / counts, np.nan)
        var = np.where(counts > 1, (s2 - counts * mean * mean) / (counts - 1), np.nan)
        err = np.sqrt(np.clip(var, 0, None) / counts)
    return 0.5 * (edges[1:] + edges[:-1]), mean, err, counts


# ----------------------------------------------------------------------------------------------
# axisymmetry check


def isotropy_test(phi) -> Tuple[float, float]:
    """Rayleigh test of uniformity of the angular positions φ_i (axisymmetry of the samples).

    The weights 1/(2π r_i) assume that P depends on r only.  Z = n R̄² with R̄ the mean resultant
    length; p-value from the approximation in Zar ("Biostatistical Analysis", 4th ed., eq. 27.4),
    p ≈ exp(√(1 + 4n + 4(n² − R_n²)) − (1 + 2n)) with R_n = n R̄.

    Args:
        phi: angles in radians.

    Returns:
        (Z, p-value); small p (say < 0.01) means the angles are not uniform.
    """
    phi = _as_samples(phi, "phi", min_size=2)
    n = phi.size
    c, s = np.cos(phi).sum(), np.sin(phi).sum()
    resultant = math.hypot(c, s)
    z = resultant * resultant / n
    p = math.exp(math.sqrt(1.0 + 4.0 * n + 4.0 * (n * n - resultant * resultant)) - (1.0 + 2.0 * n))
    return z, min(1.0, p)
