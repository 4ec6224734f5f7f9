"""From a measured lift force to the radial distribution of the colloid (SPEC §6, paper sect. 3.3).

Prohm, Gierlak & Stark, Eur. Phys. J. E 35, 80 (2012) ("the paper") measure the radial lift force
``f_lift(r_k) ± σ_k`` on a colloid held at a few radial positions ``r_k`` and show (their Fig. 12)
that the Boltzmann distribution of the integrated force reproduces the simulated radial
distribution. This module provides the three pieces of that argument.

1. **Potential and Boltzmann distribution** (paper eqs. 14 and 15).
   ``U(r) = -∫_0^r f_lift(r') dr'`` with the force interpolated between the table points, either
   linearly (``method="linear"``, the paper's choice; U is then the cumulative trapezoid rule and
   piecewise quadratic), by monotone cubic Hermite interpolation (``"pchip"``, Fritsch–Carlson; no
   overshoot between noisy points) or by a not-a-knot cubic spline (``"cubic"``, smoothest, may
   overshoot). Beyond the last table point and up to the accessible radius ``r_wall = R - a`` the
   force is continued linearly with the interpolant's end slope (a force that diverges at the wall
   then keeps growing in magnitude). All interpolants are exact piecewise polynomials
   (``scipy.interpolate.PPoly``), so U is integrated exactly, not by quadrature.

   The spatial part of eq. (15), ``P(r) = exp(-U(r)/kBT) / Z``, is a probability density *per unit
   cross-sectional area*, normalised as ``∫_0^{r_wall} P(r) 2πr dr = 1``; ``W(r) = 2πr P(r)`` is the
   density of the radial coordinate (SPEC §5). ``Z`` is computed on a grid that is refined around
   the minima of U until the region ``U - U_min < 60 kBT`` is resolved by at least 200 points, and
   with U shifted by its minimum, so that a tiny ``kBT`` (a room-temperature, delta-like P(r)) neither
   overflows nor loses the peak between grid points. The remaining limit is double precision:
   ``log P = -U/kBT`` carries a rounding error of a few ``1e-16 |U| / kBT``, negligible down to
   ``kBT ~ 1e-10 |U|`` (room temperature is ``~1e-5`` of the MPCD temperature).

   Errors: the table errors ``σ_k`` are taken as independent Gaussian errors of the points
   (the paper's eq. 11 estimates each point from independent runs). U is linear in the ``f_k`` for
   linear and cubic-spline interpolation, so ``Cov[U(r), U(r')] = Σ_k J_k(r) J_k(r') σ_k²`` with
   ``J_k = ∂U/∂f_k`` is exact; for PCHIP (nonlinear in f) the same formula is the first-order
   (linearised) propagation with a finite-difference Jacobian. The errors of the peak position
   ``r_max`` and of the full width at half maximum ``b`` (of P(r), SPEC §5) are estimated by
   *sampling*: tables are drawn with ``f_k ~ N(f_k, σ_k²)`` and the spread of r_max and b is reported,
   which also covers the nonlinear dependence of the peak on the force.

2. **Langevin dynamics** of the cross-sectional position ``x`` (paper eq. 13):
   ``M ẍ + ξ ẋ = e_r f_lift(|x|) + Γ(t)``, ``<Γ_α(t) Γ_β(t')> = 2 ξ kBT δ_αβ δ(t - t')``, integrated
   with the BAOAB splitting of Leimkuhler & Matthews (Appl. Math. Res. Express 2013, 34; J. Chem.
   Phys. 138, 174102 (2013)):
   half kick (B), half drift (A), exact Ornstein–Uhlenbeck velocity update
   ``v <- c v + sqrt(1 - c²) sqrt(kBT/M) N(0, 1)`` with ``c = exp(-ξ Δt / M)`` (O), half drift, half
   kick. The O step is exact for any ξ, so the scheme works from the underdamped limit (c -> 1,
   velocity Verlet) to the overdamped one (c -> 0, the Leimkuhler–Matthews limit method, whose
   configurational sampling error is of higher order). The stationary distribution of the force
   interpolant is ``exp(-U/kBT) exp(-M v²/(2 kBT))``, the same U as in part 1, up to O(Δt²).

   *Wall rule*: the colloid centre moves in the disc ``|x| <= r_wall = R - a``; in each drift (A) step a
   centre that would cross the circle is reflected specularly at the exact crossing point and
   continues for the rest of the sub-step (a billiard flight). This map preserves phase-space volume
   and the Maxwellian, so it leaves the Boltzmann distribution invariant, and no trajectory can
   leave the disc. The diverging wall force is therefore never needed beyond the table.

   *Stability criterion*: for a harmonic force of stiffness k, BAOAB is stable if and only if
   ``Δt sqrt(k/M) < 2``, for every friction (the eigenvalues of the mean propagator have modulus
   < 1 exactly then; tested). The local stiffness of the 2-D force field ``e_r f(r)`` is the largest
   modulus of the eigenvalues of its Jacobian, ``max(|f'(r)|, |f(r)/r|)``; the integrator takes
   its maximum ``k_max`` over ``0 <= r <= r_wall`` (table, interpolant and linear continuation) and
   refuses ``Δt >= Δt_max = 2 sqrt(M / k_max)`` with a ValueError.

   Near the limit the scheme stays stable but its end-of-step velocity becomes a poor thermometer
   (``<v²> = (kBT/M)(1 - (ω dt)²/4)`` for a harmonic force) and states that are not drawn from
   its own invariant measure (e.g. a continuous Maxwellian start) are transiently amplified by up
   to ``1/(1 - (ω dt/2)²)`` in energy; for sampling accuracy keep ``ω_max dt`` well below 2
   (the tests use up to 0.16 for the physics checks and 1.96 for the stability checks). The
   velocities reported are those right after the O step, which are exactly Maxwellian for a
   harmonic force at any stable dt; positions are reported at the end of the step, where BAOAB
   samples a harmonic potential exactly.

   First passage (focusing) times to the annulus are measured per trajectory;
   :func:`overdamped_mean_first_passage_time` gives the Smoluchowski-limit reference value.

   Default friction: Stokes, ``ξ = 6π η a`` with dynamic viscosity ``η = ρ ν`` (SPEC §6); the mass
   is ``M = (4/3) π a³ ρ`` (SPEC §1). The paper does not state its ξ; Stokes drag ignores the wall
   correction of the friction (it grows near the wall), which changes the dynamics (first-passage
   times) but not the stationary distribution, which is independent of ξ.

3. **Comparison** of a Boltzmann P(r) with a simulated one: L1 distance and overlap coefficient of
   the bin probabilities, with bootstrap errors (moving-block bootstrap for correlated samples), a
   test of agreement whose noise level for correlated runs comes from model runs (Langevin runs of
   part 2 in the model's potential, as long as the simulated runs and calibrated to their τ_int)
   together with its power against no focusing, and a plot in the style of the paper's Fig. 12.

Units: any consistent set; in mpcflow the MPCD units of SPEC (m = 1, kBT = 1, MPCD unit length).
Forces in energy/length, U in energy, P in 1/length², times in the unit of ``length sqrt(M/energy)``.
Conversion to SI: :mod:`mpcflow.units`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple, Union

import numpy as np
from scipy import interpolate, optimize

from .checks import positive as _positive
from .params import colloid_mass  # noqa: F401 (part of this module's API)
from .kde import PeakShape, analysed_radii, radial_histogram
from .stats import autocorrelation_time, moving_block_indices, sokal_window

__all__ = [
    "INTERPOLATION_METHODS",
    "LiftForceTable",
    "LiftForceInterpolant",
    "BoltzmannDistribution",
    "BoltzmannUncertainty",
    "boltzmann_distribution",
    "boltzmann_uncertainty",
    "accessible_radius",
    "colloid_mass",
    "stokes_friction",
    "CrossSectionLangevin",
    "LangevinTrajectories",
    "FirstPassageResult",
    "initial_positions_at_radius",
    "integrated_autocorrelation_time",
    "overdamped_mean_first_passage_time",
    "DistributionComparison",
    "compare_with_samples",
    "AnnulusTest",
    "annulus_test",
    "compare_with_density",
    "plot_boltzmann_comparison",
]

INTERPOLATION_METHODS = ("linear", "pchip", "cubic")

# Region around the minima of U resolved by the normalisation grid: U - U_min < _TAIL_CUTOFF kBT.
# exp(-60) ~ 1e-26, far below double-precision relevance for the normalisation.
_TAIL_CUTOFF = 60.0
_MIN_POINTS_IN_PEAK = 200
_MAX_REFINEMENTS = 40


# --------------------------------------------------------------------------------------------------
# Input checking
# --------------------------------------------------------------------------------------------------


def _finite_1d(name: str, values) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a one-dimensional array, got shape {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} must be finite; {name}[{index}] = {float(array[index])!r} (NaN/inf are not valid)"
        )
    return array


def _method(method: str) -> str:
    if method not in INTERPOLATION_METHODS:
        raise ValueError(f"method must be one of {INTERPOLATION_METHODS}, got {method!r}")
    return method


def _generator(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, (int, np.integer)):
        return np.random.default_rng(rng)
    raise ValueError(f"rng must be a numpy Generator, an integer seed or None, got {rng!r}")


def accessible_radius(channel_radius: float, colloid_radius: float) -> float:
    """Largest radial position of the colloid centre, ``R - a``.

    Args:
        channel_radius: channel radius R (> 0).
        colloid_radius: colloid radius a (> 0).

    Returns:
        ``R - a``.

    Raises:
        ValueError: if R or a is not positive or ``R - a <= 0`` (the colloid does not fit).
    """
    radius = _positive("channel_radius", channel_radius)
    a = _positive("colloid_radius", colloid_radius)
    if radius - a <= 0.0:
        raise ValueError(
            f"R - a must be > 0 (the colloid must fit in the channel), got R = {radius!r}, "
            f"a = {a!r}, R - a = {radius - a!r}"
        )
    return radius - a


def stokes_friction(density: float, kinematic_viscosity: float, colloid_radius: float) -> float:
    """Stokes friction of a sphere, ``ξ = 6π η a`` with ``η = ρ ν`` (the default ξ of eq. 13).

    Args:
        density: fluid mass density ρ (> 0).
        kinematic_viscosity: ν (> 0).
        colloid_radius: sphere radius a (> 0).

    Returns:
        ξ in mass/time.
    """
    rho = _positive("density", density)
    nu = _positive("kinematic_viscosity", kinematic_viscosity)
    a = _positive("colloid_radius", colloid_radius)
    return 6.0 * math.pi * rho * nu * a


# --------------------------------------------------------------------------------------------------
# Lift-force table and its interpolant
# --------------------------------------------------------------------------------------------------


class LiftForceTable:
    """Measured radial lift force ``f_lift(r_k) ± σ_k`` at radii ``0 = r_0 < r_1 < ... < r_N``.

    Args:
        r: radial positions of the colloid centre; strictly increasing, starting at 0 (the potential
            is anchored at the axis, eq. 14).
        f: lift force at these positions (positive = pointing away from the axis).
        sigma: standard errors of ``f`` (>= 0); ``None`` means exact values (all zero).

    Raises:
        ValueError: for arrays of different length, fewer than two points, NaN or infinite entries,
            radii that are unsorted, duplicated, negative or do not start at 0, or negative sigma.
    """

    __slots__ = ("r", "f", "sigma")

    def __init__(self, r, f, sigma=None):
        radii = _finite_1d("r", r)
        force = _finite_1d("f", f)
        errors = np.zeros_like(force) if sigma is None else _finite_1d("sigma", sigma)
        if not (radii.size == force.size == errors.size):
            raise ValueError(
                "r, f and sigma must have the same length, got "
                f"len(r) = {radii.size}, len(f) = {force.size}, len(sigma) = {errors.size}"
            )
        if radii.size < 2:
            raise ValueError(f"the table needs at least 2 points, got {radii.size}")
        scale = float(np.max(np.abs(radii)))
        if abs(radii[0]) > 1e-12 * scale:
            raise ValueError(
                f"r must start at r = 0 (the potential is U(r) = -∫_0^r f dr'), got r[0] = {float(radii[0])!r}"
            )
        steps = np.diff(radii)
        if np.any(steps <= 0.0):
            index = int(np.flatnonzero(steps <= 0.0)[0])
            kind = "duplicate" if steps[index] == 0.0 else "unsorted"
            raise ValueError(
                f"r must be strictly increasing; {kind} radii r[{index}] = {float(radii[index])!r}, "
                f"r[{index + 1}] = {float(radii[index + 1])!r}"
            )
        if np.any(errors < 0.0):
            index = int(np.flatnonzero(errors < 0.0)[0])
            raise ValueError(f"sigma must be >= 0; sigma[{index}] = {float(errors[index])!r}")
        radii = radii.copy()
        radii[0] = 0.0
        for name, value in (("r", radii), ("f", force.copy()), ("sigma", errors.copy())):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value):
        raise AttributeError("LiftForceTable is immutable")

    def __repr__(self) -> str:
        return f"LiftForceTable(n_points={self.r.size}, r_last={float(self.r[-1])!r})"

    @property
    def n_points(self) -> int:
        """Number of table points."""
        return int(self.r.size)

    def perturbed(self, rng=None) -> "LiftForceTable":
        """A table with ``f_k`` drawn from independent ``N(f_k, σ_k²)`` (for error sampling).

        Args:
            rng: numpy Generator or seed.

        Returns:
            New table with the same radii and errors.
        """
        generator = _generator(rng)
        return LiftForceTable(self.r, self.f + self.sigma * generator.standard_normal(self.f.size),
                              self.sigma)

    def with_zero_axis_force(self) -> "LiftForceTable":
        """The table with ``f(0) = 0 ± 0``, the value required by the rotational symmetry."""
        force = self.f.copy()
        errors = self.sigma.copy()
        force[0] = 0.0
        errors[0] = 0.0
        return LiftForceTable(self.r, force, errors)


def _force_ppoly(r: np.ndarray, f: np.ndarray, r_wall: float, method: str) -> interpolate.PPoly:
    """Piecewise polynomial of the force on [0, r_wall] (interpolant plus linear continuation)."""
    if method == "linear":
        slopes = np.diff(f) / np.diff(r)
        coefficients = np.vstack([slopes, f[:-1]])
        breaks = r
    else:
        if method == "pchip":
            # scipy's harmonic mean of the secants overflows for secants near 1e-308 and then sets
            # that slope to 0, the right limit: the overflow itself is no error
            with np.errstate(over="ignore", divide="ignore"):
                spline = interpolate.PchipInterpolator(r, f, extrapolate=True)
        else:
            bc = "not-a-knot" if r.size >= 4 else "natural"
            spline = interpolate.CubicSpline(r, f, bc_type=bc, extrapolate=True)
        coefficients = np.asarray(spline.c, dtype=float)
        breaks = np.asarray(spline.x, dtype=float)
    if r_wall > r[-1] * (1.0 + 1e-12):
        degree = coefficients.shape[0] - 1
        # slope of the last piece at its right end
        last = coefficients[:, -1]
        h = r[-1] - r[-2]
        end_slope = sum((degree - j) * last[j] * h ** (degree - j - 1) for j in range(degree))
        extension = np.zeros((degree + 1, 1))
        extension[-1, 0] = f[-1]
        extension[-2, 0] = end_slope
        coefficients = np.hstack([coefficients, extension])
        breaks = np.append(breaks, r_wall)
    return interpolate.PPoly(coefficients, breaks, extrapolate=True)


class LiftForceInterpolant:
    """Interpolated lift force and its potential ``U(r) = -∫_0^r f dr'`` on ``[0, r_wall]``.

    Args:
        table: the measured lift force.
        r_wall: largest accessible radius ``R - a`` (> 0, >= the last table radius).
        method: ``"linear"`` (paper), ``"pchip"`` or ``"cubic"``; see the module docstring.

    Raises:
        ValueError: for an invalid method, r_wall <= 0 or a table extending beyond r_wall.
    """

    def __init__(self, table: LiftForceTable, r_wall: float, method: str = "linear"):
        if not isinstance(table, LiftForceTable):
            raise ValueError(f"table must be a LiftForceTable, got {type(table).__name__}")
        self.table = table
        self.method = _method(method)
        self.r_wall = _positive("r_wall (= R - a)", r_wall)
        if table.r[-1] > self.r_wall * (1.0 + 1e-12):
            raise ValueError(
                f"the table extends beyond the accessible radius: r[-1] = {float(table.r[-1])!r} > "
                f"r_wall = R - a = {self.r_wall!r}"
            )
        self._force = _force_ppoly(table.r, table.f, self.r_wall, self.method)
        self._force_derivative = self._force.derivative()
        self._force_integral = self._force.antiderivative()  # zero at r = 0

    def _check_domain(self, r) -> np.ndarray:
        radii = np.asarray(r, dtype=float)
        if np.any(~np.isfinite(radii)) or np.any(radii < 0.0) or np.any(
            radii > self.r_wall * (1.0 + 1e-9)
        ):
            raise ValueError(f"r must lie in [0, r_wall = {self.r_wall!r}], got values outside")
        return radii

    def force(self, r) -> np.ndarray:
        """Interpolated lift force f(r) (r in [0, r_wall])."""
        return self._force(self._check_domain(r))

    def force_derivative(self, r) -> np.ndarray:
        """df/dr of the interpolant (one-sided at the table points)."""
        return self._force_derivative(self._check_domain(r))

    def potential(self, r) -> np.ndarray:
        """Potential ``U(r) = -∫_0^r f(r') dr'`` (eq. 14), exact for the interpolant; U(0) = 0."""
        return -self._force_integral(self._check_domain(r))

    def _evaluate_with(self, force_values: np.ndarray, r: np.ndarray) -> np.ndarray:
        pp = _force_ppoly(self.table.r, force_values, self.r_wall, self.method)
        return -pp.antiderivative()(r)

    def potential_jacobian(self, r) -> np.ndarray:
        """Sensitivities ``J[i, k] = ∂U(r_i)/∂f_k`` of the potential to the table values.

        Exact for ``"linear"`` and ``"cubic"`` (U is linear in f); central finite differences for
        ``"pchip"`` (first-order linearisation).

        Args:
            r: evaluation radii (1-D).

        Returns:
            Array of shape ``(len(r), n_points)``.
        """
        radii = np.atleast_1d(self._check_domain(r))
        n = self.table.n_points
        jacobian = np.empty((radii.size, n))
        f0 = np.asarray(self.table.f, dtype=float)
        if self.method in ("linear", "cubic"):
            for k in range(n):
                unit = np.zeros(n)
                unit[k] = 1.0
                jacobian[:, k] = self._evaluate_with(unit, radii)
        else:
            scale = max(float(np.max(np.abs(f0))), 1e-300)
            for k in range(n):
                step = 1e-6 * scale
                up = f0.copy()
                down = f0.copy()
                up[k] += step
                down[k] -= step
                jacobian[:, k] = (self._evaluate_with(up, radii) - self._evaluate_with(down, radii)) / (
                    2.0 * step
                )
        return jacobian

    def potential_covariance(self, r) -> np.ndarray:
        """Covariance matrix of U at the radii ``r`` from independent table errors σ_k.

        ``Cov[U(r_i), U(r_j)] = Σ_k J_ik J_jk σ_k²`` (see :meth:`potential_jacobian`).
        """
        jacobian = self.potential_jacobian(r)
        return (jacobian * self.table.sigma**2) @ jacobian.T

    def potential_error(self, r) -> np.ndarray:
        """Standard error of U(r) propagated from the table errors (square root of the diagonal)."""
        jacobian = self.potential_jacobian(r)
        return np.sqrt(np.sum((jacobian * self.table.sigma) ** 2, axis=1))

    def max_stiffness(self, points_per_piece: int = 16) -> float:
        """Largest local stiffness ``max_r max(|f'(r)|, |f(r)/r|)`` of the field ``e_r f(r)``.

        The two terms are the radial and the tangential eigenvalue of the Jacobian of the 2-D force.
        Evaluated at the break points and ``points_per_piece`` interior points of every polynomial
        piece (exact for linear interpolation, where both terms are monotone on each piece).

        Returns:
            k_max in force/length.
        """
        breaks = self._force.x
        fractions = np.linspace(0.0, 1.0, points_per_piece + 1)
        radii = (breaks[:-1, None] + np.diff(breaks)[:, None] * fractions[None, :]).ravel()
        radii = np.unique(np.clip(radii, 0.0, self.r_wall))
        # one-sided derivatives at the break points: evaluate just left and right of them
        eps = 1e-9 * self.r_wall
        probe = np.unique(np.clip(np.concatenate([radii, breaks - eps, breaks + eps]), 0.0, self.r_wall))
        radial = np.abs(self._force_derivative(probe))
        positive = probe > 0.0
        tangential = np.zeros_like(probe)
        tangential[positive] = np.abs(self._force(probe[positive]) / probe[positive])
        # at r = 0 with f(0) = 0 the tangential eigenvalue is f'(0), already in `radial`
        return float(max(np.max(radial), np.max(tangential)))


# --------------------------------------------------------------------------------------------------
# Boltzmann distribution
# --------------------------------------------------------------------------------------------------


def _runs(mask: np.ndarray):
    """Start and end indices (inclusive) of the runs of True in a boolean array."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    changes = np.diff(padded)
    starts = np.flatnonzero(changes == 1)
    ends = np.flatnonzero(changes == -1) - 1
    return list(zip(starts, ends))


class BoltzmannDistribution:
    """Spatial part of the Boltzmann distribution, ``P(r) = exp(-U(r)/kBT) / Z`` (eq. 15).

    P is a density per unit cross-sectional area, ``∫_0^{r_wall} P(r) 2πr dr = 1``.

    Args:
        lift: the interpolated lift force (defines U and r_wall).
        kBT: thermal energy (> 0), in the energy unit of U.
        n_grid: points of the uniform base grid for the normalisation (>= 101).

    Raises:
        ValueError: if kBT <= 0 or n_grid < 101.
    """

    def __init__(self, lift: LiftForceInterpolant, kBT: float, n_grid: int = 2001):
        if not isinstance(lift, LiftForceInterpolant):
            raise ValueError(f"lift must be a LiftForceInterpolant, got {type(lift).__name__}")
        self.lift = lift
        self.kBT = _positive("kBT", kBT)
        if int(n_grid) < 101:
            raise ValueError(f"n_grid must be >= 101, got {n_grid!r}")
        self.r_wall = lift.r_wall
        grid, beta_u = self._adaptive_grid(int(n_grid))
        self.r_grid = grid
        self._beta_u_min = float(np.min(beta_u))
        # integrand of Z with U shifted by its minimum: bounded by 2π r_wall, no overflow
        weight = np.exp(-(beta_u - self._beta_u_min)) * 2.0 * np.pi * grid
        cumulative = np.concatenate(
            [[0.0], np.cumsum(0.5 * (weight[1:] + weight[:-1]) * np.diff(grid))]
        )
        self.log_normalization = float(math.log(cumulative[-1]) - self._beta_u_min)
        self._cdf_grid = cumulative / cumulative[-1]
        self.log_pdf_grid = -beta_u - self.log_normalization
        self._peak: Optional[PeakShape] = None

    def _adaptive_grid(self, n_grid: int) -> Tuple[np.ndarray, np.ndarray]:
        """Uniform grid plus break points, refined where ``U - U_min < 60 kBT`` is under-resolved."""
        grid = np.unique(np.concatenate([np.linspace(0.0, self.r_wall, n_grid), self.lift._force.x]))
        grid = grid[(grid >= 0.0) & (grid <= self.r_wall)]
        for _ in range(_MAX_REFINEMENTS):
            beta_u = self.lift.potential(grid) / self.kBT
            inside = beta_u - beta_u.min() < _TAIL_CUTOFF
            # widen by one cell so that a peak narrower than a cell is bracketed
            inside = inside | np.roll(inside, 1) | np.roll(inside, -1)
            inside[0] = inside[0] or (beta_u[1] - beta_u.min() < _TAIL_CUTOFF)
            inside[-1] = inside[-1] or (beta_u[-2] - beta_u.min() < _TAIL_CUTOFF)
            new_points = []
            for start, end in _runs(inside):
                if end - start + 1 >= _MIN_POINTS_IN_PEAK:
                    continue
                lo, hi = grid[start], grid[end]
                if hi - lo <= 1e3 * np.finfo(float).eps * max(abs(hi), 1.0):
                    # Peak at the resolution limit of double precision (a tiny kBT): U is known
                    # there only to rounding, which kBT magnifies; finer points add nothing.
                    continue
                new_points.append(np.linspace(lo, hi, max(n_grid // 2, 4 * _MIN_POINTS_IN_PEAK)))
            if not new_points or grid.size > 50 * n_grid:
                return grid, beta_u
            grid = np.unique(np.concatenate([grid] + new_points))
        return grid, self.lift.potential(grid) / self.kBT

    def log_pdf(self, r) -> np.ndarray:
        """``log P(r)`` (per unit area), exact for the interpolated U."""
        return -self.lift.potential(r) / self.kBT - self.log_normalization

    def pdf(self, r) -> np.ndarray:
        """P(r), probability density per unit cross-sectional area."""
        return np.exp(self.log_pdf(r))

    def radial_pdf(self, r) -> np.ndarray:
        """``W(r) = 2πr P(r)``, probability density of the radial coordinate."""
        radii = np.asarray(r, dtype=float)
        return 2.0 * np.pi * radii * self.pdf(radii)

    def cdf(self, r) -> np.ndarray:
        """``F(r) = ∫_0^r P 2πr' dr'`` (linear interpolation on the refined grid)."""
        radii = self.lift._check_domain(r)
        return np.interp(radii, self.r_grid, self._cdf_grid)

    def bin_probabilities(self, edges) -> np.ndarray:
        """Probabilities of the radial bins ``[edges[i], edges[i+1])``."""
        edges = _finite_1d("edges", edges)
        if np.any(np.diff(edges) <= 0.0):
            raise ValueError("edges must be strictly increasing")
        return np.diff(self.cdf(np.clip(edges, 0.0, self.r_wall)))

    def sample_radii(self, n: int, rng=None) -> np.ndarray:
        """Radii drawn from W(r) by inverting the tabulated CDF."""
        generator = _generator(rng)
        keep = np.concatenate([[True], np.diff(self._cdf_grid) > 0.0])
        return np.interp(generator.random(int(n)), self._cdf_grid[keep], self.r_grid[keep])

    def sample_positions(self, n: int, rng=None) -> np.ndarray:
        """2-D positions (shape ``(n, 2)``) drawn from P with a uniform polar angle."""
        generator = _generator(rng)
        radii = self.sample_radii(n, generator)
        angle = generator.uniform(0.0, 2.0 * np.pi, radii.size)
        return np.column_stack([radii * np.cos(angle), radii * np.sin(angle)])

    def mean_radius(self) -> float:
        """``<r> = ∫ r W(r) dr`` (midpoint rule on the CDF increments)."""
        return float(np.sum(0.5 * (self.r_grid[1:] + self.r_grid[:-1]) * np.diff(self._cdf_grid)))

    @property
    def peak(self) -> PeakShape:
        """Peak position and FWHM of P(r) (computed once)."""
        if self._peak is None:
            self._peak = self._find_peak()
        return self._peak

    @property
    def r_max(self) -> float:
        """Position of the maximum of P(r) (the minimum of U)."""
        return self.peak.r_max

    @property
    def fwhm(self) -> float:
        """Full width at half maximum b of P(r) (2 r₊½ for a peak on the axis); NaN if P does not
        halve where it must."""
        return self.peak.b

    def _find_peak(self) -> PeakShape:
        grid = self.r_grid
        log_p = self.log_pdf_grid
        i = int(np.argmax(log_p))
        lo = grid[max(i - 1, 0)]
        hi = grid[min(i + 1, grid.size - 1)]
        force = self.lift._force
        r_max = float(grid[i])
        if 0 < i < grid.size - 1:
            f_lo, f_hi = float(force(lo)), float(force(hi))
            if f_lo > 0.0 > f_hi:  # U' = -f changes sign: the exact minimum of U
                r_max = float(optimize.brentq(lambda x: float(force(x)), lo, hi, xtol=1e-15 * hi + 1e-300))
            else:
                res = optimize.minimize_scalar(
                    lambda x: float(self.lift.potential(x)), bounds=(lo, hi), method="bounded",
                    options={"xatol": 1e-12 * max(hi, 1e-300)},
                )
                if res.fun < float(self.lift.potential(r_max)):
                    r_max = float(res.x)
        beta_u_peak = float(self.lift.potential(r_max)) / self.kBT
        half = math.log(2.0)

        def excess(x):  # log P(x) - log P_max + ln 2; positive inside the half-maximum region
            return half - (float(self.lift.potential(x)) / self.kBT - beta_u_peak)

        values = half - (self.lift.potential(grid) / self.kBT - beta_u_peak)
        below = np.flatnonzero((values[:i] < 0.0))
        if below.size:
            j = int(below[-1])
            r_low = float(optimize.brentq(excess, grid[j], grid[j + 1], xtol=1e-14 * self.r_wall))
        else:
            r_low = math.nan
        above = np.flatnonzero(values[i + 1:] < 0.0)
        if above.size:
            j = i + 1 + int(above[0])
            r_high = float(optimize.brentq(excess, grid[j - 1], grid[j], xtol=1e-14 * self.r_wall))
        else:
            r_high = math.nan
        # one convention with the KDE route (kde.peak_features): a peak on the axis is even in r
        # (P is a density per area), so its width is twice the outer half-maximum radius
        on_axis = i == 0 and grid[0] <= 0.0 and math.isnan(r_low)
        b = 2.0 * r_high if on_axis else r_high - r_low
        return PeakShape(r_max=r_max, P_max=float(self.pdf(r_max)), r_minus_half=r_low,
                         r_plus_half=r_high, b=b)


def boltzmann_distribution(
    table: LiftForceTable, kBT: float, r_wall: float, method: str = "linear", n_grid: int = 2001
) -> BoltzmannDistribution:
    """Boltzmann P(r) of the integrated lift force (eqs. 14, 15).

    Args:
        table: measured lift force ``f(r_k) ± σ_k``.
        kBT: thermal energy (> 0).
        r_wall: accessible radius ``R - a`` (> 0); see :func:`accessible_radius`.
        method: force interpolation, ``"linear"`` (paper), ``"pchip"`` or ``"cubic"``.
        n_grid: base grid size of the normalisation.

    Returns:
        The normalised distribution.
    """
    return BoltzmannDistribution(LiftForceInterpolant(table, r_wall, method), kBT, n_grid=n_grid)


@dataclass(frozen=True)
class BoltzmannUncertainty:
    """Boltzmann distribution with errors propagated from the lift-force table.

    ``r_max``, ``fwhm`` and ``pdf`` are the values of the unperturbed table; the ``*_error`` fields
    are standard deviations over ``n_samples`` tables drawn with independent ``N(f_k, σ_k²)``;
    ``potential_error`` is the linear propagation of :meth:`LiftForceInterpolant.potential_error`.
    """

    distribution: BoltzmannDistribution
    r_eval: np.ndarray
    pdf: np.ndarray
    pdf_error: np.ndarray
    potential: np.ndarray
    potential_error: np.ndarray
    r_max: float
    r_max_error: float
    fwhm: float
    fwhm_error: float
    r_max_samples: np.ndarray
    fwhm_samples: np.ndarray
    n_samples: int


def boltzmann_uncertainty(
    table: LiftForceTable,
    kBT: float,
    r_wall: float,
    method: str = "linear",
    n_samples: int = 400,
    r_eval=None,
    rng=None,
    n_grid: int = 1001,
) -> BoltzmannUncertainty:
    """P(r), r_max and FWHM with errors from the table errors (sampling; see module docstring).

    Args:
        table: lift force with errors σ_k (independent, Gaussian).
        kBT: thermal energy (> 0).
        r_wall: accessible radius ``R - a``.
        method: force interpolation.
        n_samples: number of perturbed tables (>= 2).
        r_eval: radii for P and U and their errors (default: 401 points on [0, r_wall]).
        rng: numpy Generator or seed.
        n_grid: base grid of each normalisation.

    Returns:
        :class:`BoltzmannUncertainty`. An FWHM that is undefined (NaN) in some samples is averaged
        over the others; if it is undefined in the central table its error is NaN.
    """
    if int(n_samples) < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples!r}")
    generator = _generator(rng)
    central = boltzmann_distribution(table, kBT, r_wall, method, n_grid)
    radii = np.linspace(0.0, central.r_wall, 401) if r_eval is None else central.lift._check_domain(
        np.atleast_1d(np.asarray(r_eval, dtype=float))
    )
    r_max_samples = np.empty(int(n_samples))
    fwhm_samples = np.empty(int(n_samples))
    pdf_samples = np.empty((int(n_samples), radii.size))
    for s in range(int(n_samples)):
        dist = boltzmann_distribution(table.perturbed(generator), kBT, r_wall, method, n_grid)
        r_max_samples[s] = dist.r_max
        fwhm_samples[s] = dist.fwhm
        pdf_samples[s] = dist.pdf(radii)
    finite = np.isfinite(fwhm_samples)
    fwhm_error = float(np.std(fwhm_samples[finite], ddof=1)) if finite.sum() >= 2 else math.nan
    return BoltzmannUncertainty(
        distribution=central,
        r_eval=radii,
        pdf=central.pdf(radii),
        pdf_error=np.std(pdf_samples, axis=0, ddof=1),
        potential=central.lift.potential(radii),
        potential_error=central.lift.potential_error(radii),
        r_max=central.r_max,
        r_max_error=float(np.std(r_max_samples, ddof=1)),
        fwhm=central.fwhm,
        fwhm_error=fwhm_error if math.isfinite(central.fwhm) else math.nan,
        r_max_samples=r_max_samples,
        fwhm_samples=fwhm_samples,
        n_samples=int(n_samples),
    )


# --------------------------------------------------------------------------------------------------
# Langevin dynamics in the cross-section (eq. 13)
# --------------------------------------------------------------------------------------------------


def initial_positions_at_radius(radius: float, n: int, rng=None) -> np.ndarray:
    """``n`` 2-D positions at distance ``radius`` from the axis with uniform random polar angles.

    Args:
        radius: radial position (>= 0).
        n: number of positions (>= 1).
        rng: numpy Generator or seed.

    Returns:
        Array of shape ``(n, 2)``.
    """
    radius = float(radius)
    if not math.isfinite(radius) or radius < 0.0:
        raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    angle = _generator(rng).uniform(0.0, 2.0 * np.pi, int(n))
    return radius * np.column_stack([np.cos(angle), np.sin(angle)])


def integrated_autocorrelation_time(series, window_factor: float = 5.0) -> float:
    """Integrated autocorrelation time ``τ_int = 1/2 + Σ_{t>=1} ρ(t)`` in units of the sampling step.

    Uses the FFT autocovariance and Sokal's automatic window (the smallest W with
    ``W >= window_factor τ_int(W)``). For several trajectories pass an array of shape
    ``(n_times, n_traj)``; the autocovariance is averaged over trajectories. Independent samples
    are ``2 τ_int`` steps apart.

    Args:
        series: samples, shape ``(n_times,)`` or ``(n_times, n_traj)``; n_times >= 4.
        window_factor: Sokal's c (default 5).

    Returns:
        τ_int (>= 0.5 for positively correlated data).
    """
    data = np.asarray(series, dtype=float)
    if data.ndim == 1:
        data = data[:, None]
    if data.ndim != 2 or data.shape[0] < 4:
        raise ValueError(f"series must have shape (n_times >= 4,) or (n_times >= 4, n_traj), got {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("series must be finite")
    n = data.shape[0]
    centred = data - data.mean(axis=0)
    spectrum = np.fft.rfft(centred, n=2 * n, axis=0)
    autocov = np.fft.irfft(spectrum * np.conj(spectrum), axis=0)[:n].mean(axis=1) / n
    if autocov[0] <= 0.0:
        return 0.5
    return sokal_window(autocov / autocov[0], window_factor)[0]


@dataclass(frozen=True)
class LangevinTrajectories:
    """Saved states of a Langevin run.

    Attributes:
        times: times of the saved states, shape ``(n_saved,)`` (t = 0 is the initial state).
        positions: end-of-step positions, shape ``(n_saved, n_traj, 2)``; for a harmonic force their
            BAOAB distribution is exact at any stable dt.
        velocities: velocities right after the O (thermostat) sub-step of each saved step, shape
            ``(n_saved, n_traj, 2)`` (index 0: the initial velocities). For a harmonic force they are
            exactly Maxwellian at any stable dt, whereas the end-of-step velocity has
            ``<v²> = (kBT/M)(1 - (ω dt)²/4)`` per component (Leimkuhler & Matthews).
        dt: time step.
        wall_reflections: number of specular reflections at ``r = r_wall`` during the run.
        final_positions, final_velocities: end-of-step state after the last step (to continue a
            run with ``x0=final_positions, v0=final_velocities``).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    dt: float
    wall_reflections: int
    final_positions: np.ndarray
    final_velocities: np.ndarray

    def radii(self) -> np.ndarray:
        """Radial positions, shape ``(n_saved, n_traj)``."""
        return np.hypot(self.positions[..., 0], self.positions[..., 1])

    def stationary_radii(self, t_min: float = 0.0, stride: int = 1) -> np.ndarray:
        """Radii at saved times ``>= t_min``, every ``stride``-th saved state, flattened."""
        if int(stride) < 1:
            raise ValueError(f"stride must be >= 1, got {stride!r}")
        selected = self.times >= t_min
        return self.radii()[selected][:: int(stride)].ravel()


@dataclass(frozen=True)
class FirstPassageResult:
    """First-passage (focusing) times to an annulus ``r_inner <= r <= r_outer``.

    Attributes:
        times: first-passage time per trajectory; NaN if the annulus was not reached by ``t_max``.
        reached_fraction: fraction of trajectories that reached the annulus.
        mean: mean over the trajectories that arrived (a lower bound if some did not).
        standard_error: standard error of that mean.
        annulus: ``(r_inner, r_outer)``.
    """

    times: np.ndarray
    reached_fraction: float
    mean: float
    standard_error: float
    annulus: Tuple[float, float]


class CrossSectionLangevin:
    """BAOAB integrator of ``M ẍ + ξ ẋ = e_r f_lift(r) + Γ`` in the disc ``|x| <= r_wall`` (eq. 13).

    See the module docstring for the splitting, the wall rule (specular reflection at r_wall) and
    the stability criterion ``dt < 2 sqrt(M / k_max)``.

    Args:
        table: lift force; ``f(0)`` must vanish (rotational symmetry; otherwise the force field
            ``e_r f`` is discontinuous on the axis), see :meth:`LiftForceTable.with_zero_axis_force`.
        mass: colloid mass M (> 0); e.g. :func:`colloid_mass`.
        friction: friction coefficient ξ (> 0); e.g. :func:`stokes_friction` (Stokes, 6π ρ ν a).
        kBT: thermal energy (> 0).
        r_wall: accessible radius ``R - a`` (> 0).
        dt: time step (> 0, below the stability limit).
        method: force interpolation (``"linear"``, ``"pchip"``, ``"cubic"``).

    Raises:
        ValueError: on nonpositive mass/friction/kBT/dt/r_wall, ``f(0) != 0`` or
            ``dt >= dt_max``.
    """

    def __init__(
        self,
        table: LiftForceTable,
        *,
        mass: float,
        friction: float,
        kBT: float,
        r_wall: float,
        dt: float,
        method: str = "linear",
    ):
        self.mass = _positive("mass", mass)
        self.friction = _positive("friction", friction)
        self.kBT = _positive("kBT", kBT)
        self.dt = _positive("dt", dt)
        self.lift = LiftForceInterpolant(table, r_wall, method)
        self.r_wall = self.lift.r_wall
        if not math.isfinite(self.r_wall * self.r_wall):
            raise ValueError(f"r_wall (= R - a) = {r_wall!r} is too large: r_wall² overflows a float "
                             f"(at most ~1.3e154)")
        force_scale = max(float(np.max(np.abs(table.f))), 1e-300)
        if abs(table.f[0]) > 1e-12 * force_scale:
            raise ValueError(
                f"f(0) must vanish by rotational symmetry for the Langevin force e_r f(r), got "
                f"f[0] = {float(table.f[0])!r}; use table.with_zero_axis_force()"
            )
        self.max_stiffness = self.lift.max_stiffness()
        self.dt_max = (
            math.inf if self.max_stiffness == 0.0 else 2.0 * math.sqrt(self.mass / self.max_stiffness)
        )
        if self.dt >= self.dt_max:
            raise ValueError(
                f"dt = {self.dt!r} is beyond the stable range of BAOAB: need dt < 2 sqrt(M / k_max) = "
                f"{self.dt_max!r} (M = {self.mass!r}, largest force stiffness k_max = max|f'|, |f/r| = "
                f"{self.max_stiffness!r})"
            )
        self.velocity_damping = math.exp(-self.friction * self.dt / self.mass)
        # sqrt(1 - c²) without cancellation for small ξ dt / M
        self.noise_amplitude = math.sqrt(-math.expm1(-2.0 * self.friction * self.dt / self.mass)) * math.sqrt(
            self.kBT / self.mass
        )

    # -- dynamics ----------------------------------------------------------------------------------

    def force(self, positions: np.ndarray) -> np.ndarray:
        """Force ``e_r f(|x|)`` on positions of shape ``(n, 2)``."""
        radius = np.hypot(positions[:, 0], positions[:, 1])
        f_over_r = np.zeros_like(radius)
        positive = radius > 0.0
        # rounding may put a reflected point a few ulp outside r_wall; evaluate the force at r_wall
        clipped = np.minimum(radius[positive], self.r_wall)
        f_over_r[positive] = self.lift._force(clipped) / radius[positive]
        return positions * f_over_r[:, None]

    def _drift(self, positions: np.ndarray, velocities: np.ndarray, duration: float) -> int:
        """Free flight for ``duration`` with specular reflection at |x| = r_wall (in place).

        Exact circular billiard: the flight to the first crossing is reflected there; every later
        chord has the same duration ``t_c`` and central angle ``φ`` (the angle between velocity and
        wall is conserved), so the ``k = floor(t_rest / t_c)`` whole chords that follow are one
        rotation of position and velocity by ``k φ``; the remaining flight is shorter than a chord.
        Grazing flights (many short chords) therefore cost no more than others.

        Returns:
            Number of reflections.
        """
        start = positions.copy()
        positions += velocities * duration
        r_wall = self.r_wall
        outside = np.flatnonzero(np.einsum("ij,ij->i", positions, positions) > r_wall**2)
        if outside.size == 0:
            return 0
        p = start[outside]
        u = velocities[outside]
        speed2 = np.einsum("ij,ij->i", u, u)
        # 1. first crossing: positive root of |p + u t|² = r_wall² (p inside or on the circle)
        b = np.einsum("ij,ij->i", p, u)
        c = np.minimum(np.einsum("ij,ij->i", p, p) - r_wall**2, 0.0)
        disc = np.sqrt(b * b - speed2 * c)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_first = np.where(b > 0.0, -c / (b + disc), (disc - b) / speed2)
        t_first = np.clip(np.nan_to_num(t_first, nan=0.0), 0.0, duration)
        hit = p + u * t_first[:, None]
        hit *= (r_wall / np.hypot(hit[:, 0], hit[:, 1]))[:, None]
        normal = hit / r_wall
        # reflect the outward normal component (an inward one can only be a rounding artefact)
        u_normal = np.einsum("ij,ij->i", u, normal)
        u = u - 2.0 * np.maximum(u_normal, 0.0)[:, None] * normal
        rest = duration - t_first
        # 2. whole chords as one rotation
        with np.errstate(divide="ignore", invalid="ignore"):
            t_chord = np.maximum(-2.0 * np.einsum("ij,ij->i", hit, u) / speed2, 0.0)
        chord_end = hit + u * t_chord[:, None]
        phi = np.arctan2(hit[:, 0] * chord_end[:, 1] - hit[:, 1] * chord_end[:, 0],
                         np.einsum("ij,ij->i", hit, chord_end))
        sliding = t_chord <= 1e-12 * np.maximum(rest, 1e-300)
        with np.errstate(divide="ignore", invalid="ignore"):
            n_chords = np.where(sliding, 0.0, np.floor(rest / t_chord))
        angular_momentum = hit[:, 0] * u[:, 1] - hit[:, 1] * u[:, 0]
        # tangential motion along the wall (limit of infinitely many vanishing chords)
        slide_angle = np.sign(angular_momentum) * np.sqrt(speed2) * rest / r_wall
        angle = np.where(sliding, slide_angle, n_chords * phi)
        rest = np.where(sliding, 0.0, rest - n_chords * np.where(sliding, 0.0, t_chord))
        cos, sin = np.cos(angle), np.sin(angle)
        hit = np.column_stack([cos * hit[:, 0] - sin * hit[:, 1], sin * hit[:, 0] + cos * hit[:, 1]])
        u = np.column_stack([cos * u[:, 0] - sin * u[:, 1], sin * u[:, 0] + cos * u[:, 1]])
        # 3. the rest of the flight ends before the next crossing (up to rounding: clamp)
        end = hit + u * rest[:, None]
        end_radius = np.hypot(end[:, 0], end[:, 1])
        end *= np.minimum(1.0, r_wall / np.maximum(end_radius, 1e-300))[:, None]
        positions[outside] = end
        velocities[outside] = u
        return int(outside.size + np.sum(n_chords))

    def _step(self, x: np.ndarray, v: np.ndarray, force: np.ndarray, rng: np.random.Generator,
              v_thermal: Optional[np.ndarray] = None) -> int:
        """One BAOAB step in place; the post-O velocity is copied to ``v_thermal`` if given."""
        half = 0.5 * self.dt
        v += (half / self.mass) * force                    # B
        reflections = self._drift(x, v, half)              # A
        v *= self.velocity_damping                         # O: exact Ornstein–Uhlenbeck step
        v += self.noise_amplitude * rng.standard_normal(v.shape)
        if v_thermal is not None:
            v_thermal[...] = v
        reflections += self._drift(x, v, half)             # A
        force[:] = self.force(x)
        v += (half / self.mass) * force                    # B
        return reflections

    def _initial_state(self, x0, v0, rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
        positions = np.array(x0, dtype=float, copy=True)
        if positions.ndim != 2 or positions.shape[1] != 2 or positions.shape[0] < 1:
            raise ValueError(f"x0 must have shape (n_traj, 2), got {positions.shape}")
        if not np.all(np.isfinite(positions)):
            raise ValueError("x0 must be finite")
        radius = np.hypot(positions[:, 0], positions[:, 1])
        if np.any(radius > self.r_wall * (1.0 + 1e-12)):
            raise ValueError(
                f"x0 must lie inside the disc |x| <= r_wall = {self.r_wall!r}; max |x0| = {float(radius.max())!r}"
            )
        if v0 is None:
            velocities = math.sqrt(self.kBT / self.mass) * rng.standard_normal(positions.shape)
        else:
            velocities = np.array(v0, dtype=float, copy=True)
            if velocities.shape != positions.shape or not np.all(np.isfinite(velocities)):
                raise ValueError(f"v0 must be finite with the shape of x0 {positions.shape}, got {velocities.shape}")
        return positions, velocities

    def run(self, n_steps: int, x0, v0=None, rng=None, save_every: int = 1) -> LangevinTrajectories:
        """Integrate ``n_steps`` steps of all trajectories at once.

        Args:
            n_steps: number of time steps (>= 0).
            x0: initial positions, shape ``(n_traj, 2)``, inside the disc.
            v0: initial velocities (default: Maxwellian with variance kBT/M per component).
            rng: numpy Generator or seed (the only source of randomness).
            save_every: save the state every this many steps (>= 1).

        Returns:
            :class:`LangevinTrajectories` with the initial and every ``save_every``-th state.
        """
        if int(n_steps) < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps!r}")
        if int(save_every) < 1:
            raise ValueError(f"save_every must be >= 1, got {save_every!r}")
        generator = _generator(rng)
        x, v = self._initial_state(x0, v0, generator)
        n_steps, save_every = int(n_steps), int(save_every)
        n_saved = n_steps // save_every + 1
        positions = np.empty((n_saved,) + x.shape)
        velocities = np.empty((n_saved,) + x.shape)
        positions[0], velocities[0] = x, v
        force = self.force(x)
        reflections = 0
        thermal = np.empty_like(v)
        for step in range(1, n_steps + 1):
            reflections += self._step(x, v, force, generator, thermal)
            if step % save_every == 0:
                positions[step // save_every] = x
                velocities[step // save_every] = thermal
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(velocities)) and np.all(np.isfinite(v))):
            raise FloatingPointError("non-finite state in the Langevin run")
        times = self.dt * save_every * np.arange(n_saved)
        return LangevinTrajectories(times, positions, velocities, self.dt, reflections, x.copy(), v.copy())

    def first_passage_times(
        self, x0, annulus: Tuple[float, float], t_max: float, v0=None, rng=None
    ) -> FirstPassageResult:
        """First time each trajectory is inside the annulus ``r_inner <= r <= r_outer``.

        The annulus is checked after every step (discrete monitoring: for diffusive motion this
        overestimates passage times by O(sqrt(dt))); a trajectory that starts inside has time 0.

        Args:
            x0: initial positions ``(n_traj, 2)``.
            annulus: ``(r_inner, r_outer)`` with ``0 <= r_inner < r_outer <= r_wall``; e.g. the
                half-maximum radii of the Boltzmann P(r) (the focusing annulus).
            t_max: longest simulated time (> 0).
            v0: initial velocities (default Maxwellian).
            rng: numpy Generator or seed.

        Returns:
            :class:`FirstPassageResult`.
        """
        r_inner, r_outer = (float(value) for value in annulus)
        if not (0.0 <= r_inner < r_outer <= self.r_wall * (1.0 + 1e-12)):
            raise ValueError(
                f"annulus must satisfy 0 <= r_inner < r_outer <= r_wall = {self.r_wall!r}, "
                f"got {annulus!r}"
            )
        t_max = _positive("t_max", t_max)
        generator = _generator(rng)
        x, v = self._initial_state(x0, v0, generator)
        times = np.full(x.shape[0], math.nan)

        def record(t: float) -> None:
            radius = np.hypot(x[:, 0], x[:, 1])
            arrived = np.isnan(times) & (radius >= r_inner) & (radius <= r_outer)
            times[arrived] = t

        record(0.0)
        force = self.force(x)
        n_steps = int(math.ceil(t_max / self.dt))
        for step in range(1, n_steps + 1):
            if not np.isnan(times).any():
                break
            self._step(x, v, force, generator)
            record(step * self.dt)
        reached = np.isfinite(times)
        n_reached = int(reached.sum())
        mean = float(np.mean(times[reached])) if n_reached else math.nan
        error = float(np.std(times[reached], ddof=1) / math.sqrt(n_reached)) if n_reached >= 2 else math.nan
        return FirstPassageResult(times, n_reached / times.size, mean, error, (r_inner, r_outer))

    def boltzmann(self, n_grid: int = 2001) -> BoltzmannDistribution:
        """The stationary distribution of this integrator's force in the limit dt -> 0."""
        return BoltzmannDistribution(self.lift, self.kBT, n_grid=n_grid)


def overdamped_mean_first_passage_time(
    distribution: BoltzmannDistribution, friction: float, r_start: float, r_target: float
) -> float:
    """Mean first-passage time of overdamped radial motion in 2-D (Smoluchowski limit of eq. 13).

    With ``D = kBT/ξ`` and ``p(r) = exp(-U(r)/kBT)``, reflecting at r = 0 and at r_wall:
    for ``r_start < r_target``: ``T = ∫_{r_start}^{r_target} dr / (D r p(r)) ∫_0^r r' p(r') dr'``;
    for ``r_start > r_target``: ``T = ∫_{r_target}^{r_start} dr / (D r p(r)) ∫_r^{r_wall} r' p(r') dr'``.
    Reference values for :meth:`CrossSectionLangevin.first_passage_times` when ``ξ² >> M k``.

    Args:
        distribution: Boltzmann distribution (gives U, kBT, r_wall).
        friction: ξ (> 0).
        r_start, r_target: radii in [0, r_wall].

    Returns:
        The mean first-passage time (0 if the radii coincide).
    """
    xi = _positive("friction", friction)
    r_start = float(distribution.lift._check_domain(r_start))
    r_target = float(distribution.lift._check_domain(r_target))
    if r_start == r_target:
        return 0.0
    diffusion = distribution.kBT / xi
    lo, hi = sorted((r_start, r_target))
    grid = np.unique(np.concatenate([distribution.r_grid, np.linspace(lo, hi, 4001)]))
    beta_u = distribution.lift.potential(grid) / distribution.kBT
    shift = beta_u.min()
    weight = grid * np.exp(-(beta_u - shift))
    inner = np.concatenate([[0.0], np.cumsum(0.5 * (weight[1:] + weight[:-1]) * np.diff(grid))])
    if r_start > r_target:
        inner = inner[-1] - inner
    outer = np.zeros_like(grid)
    positive = (grid > 0.0) & (inner > 0.0)
    outer[positive] = np.exp(beta_u[positive] - shift + np.log(inner[positive]) - np.log(grid[positive]))
    if r_start < r_target:
        # r -> 0 limit of inner/(r p): r/2
        outer[grid == 0.0] = 0.0
    select = (grid >= lo) & (grid <= hi)
    return float(np.trapezoid(outer[select], grid[select]) / diffusion)


# --------------------------------------------------------------------------------------------------
# Comparison of the Boltzmann P(r) with a simulated P(r) (paper Fig. 12)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DistributionComparison:
    """Distance between a Boltzmann P(r) and a simulated one, and what noise alone would give.

    ``l1 = Σ_i |p_i - q_i|`` (in [0, 2]) and ``overlap = Σ_i min(p_i, q_i)`` (in [0, 1]) of the bin
    probabilities p (model) and q (samples) — the L1 distance and overlap coefficient of the two
    densities ``P 2πr`` at the resolution of the bins; for normalised q, ``overlap = 1 - l1/2``.
    Errors are bootstrap standard deviations (moving blocks of ``block_size`` samples).

    The test: ``null_l1`` are L1 distances to the model of samples that *are* drawn from it (with
    the lift errors propagated: to a model redrawn within σ_k), as many and as correlated as the
    simulated ones; ``flat_l1`` the distances to the model of as many samples with no focusing at all
    (uniform over the accessible disc). ``null_kind`` says how they were drawn:
    ``"multinomial"`` (``n_effective`` independent draws; exact for independent samples) or
    ``"model runs"`` (Langevin runs in the model's potential with the runs' lengths and their τ_int,
    ``tau_model`` realised; each set's distance carried to the runs' τ_int estimate by the square
    root of its ratio to the set's own estimate, see :func:`compare_with_samples`). :meth:`verdict`
    reads them.
    """

    edges: np.ndarray
    model_probabilities: np.ndarray
    sample_probabilities: np.ndarray
    model_density: np.ndarray
    sample_density: np.ndarray
    l1: float
    l1_error: float
    overlap: float
    overlap_error: float
    n_samples: int
    n_effective: float
    null_l1: np.ndarray
    flat_l1: np.ndarray
    null_kind: str = "multinomial"
    tau_model: float = math.nan

    @property
    def l1_null_mean(self) -> float:
        """Mean L1 distance from noise alone."""
        return float(np.mean(self.null_l1))

    @property
    def l1_null_std(self) -> float:
        """Spread of the L1 distance from noise alone."""
        return float(np.std(self.null_l1, ddof=1))

    def threshold(self, level: float = 0.05) -> float:
        """The L1 distance that noise alone exceeds with probability ``level``."""
        return float(np.quantile(self.null_l1, 1.0 - level))

    def p_value(self) -> float:
        """Fraction of noise-alone distances at least as large as ``l1`` (counting ``l1`` itself)."""
        return float((1 + np.sum(self.null_l1 >= self.l1)) / (1 + self.null_l1.size))

    def power(self, level: float = 0.05) -> float:
        """Fraction of no-focusing samples the test at ``level`` tells from the model."""
        return float(np.mean(self.flat_l1 > self.threshold(level)))

    def verdict(self, level: float = 0.05, min_power: float = 0.8) -> str:
        """``"agree"`` (l1 below the noise threshold), ``"disagree"`` (above it), or ``"cannot tell"``
        when the test would miss even no focusing at all more often than ``1 - min_power``."""
        if self.power(level) < min_power:
            return "cannot tell"
        return "agree" if self.l1 <= self.threshold(level) else "disagree"


def _run_lengths(run_lengths, n_samples: int) -> np.ndarray:
    """The samples per run of a test on model runs: lengths >= 8 that add up to the samples."""
    lengths = np.array([n_samples] if run_lengths is None else run_lengths, dtype=int)
    if lengths.ndim != 1 or lengths.size < 1 or np.any(lengths < 8) or lengths.sum() != n_samples:
        raise ValueError(f"run_lengths must be lengths >= 8 that add up to len(radii) = {n_samples}, "
                         f"got {run_lengths!r}")
    return lengths


def _n_null(n_null) -> int:
    """The number of noise-alone draws of a test: at least 20."""
    if int(n_null) < 20:
        raise ValueError(f"n_null must be >= 20, got {n_null!r}")
    return int(n_null)


def _uniform_positions(r_wall: float, n: int, rng: np.random.Generator) -> np.ndarray:
    radii = r_wall * np.sqrt(rng.random(n))
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.column_stack([radii * np.cos(angle), radii * np.sin(angle)])


def _model_run_radii(table: LiftForceTable, kBT: float, r_wall: float, method: str, lengths: np.ndarray,
                     friction: float, tau_target: float, x0: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Radii, shape ``(max(lengths), len(x0))``, of Langevin runs from ``x0`` sampled once per unit
    time, with an inertial time M/ξ of 5 % of ``tau_target`` (overdamped) and dt at most M/ξ."""
    mass = friction * 0.05 * tau_target
    k_max = LiftForceInterpolant(table, r_wall, method).max_stiffness()
    dt_max = math.inf if k_max == 0.0 else 2.0 * math.sqrt(mass / k_max)
    save_every = int(math.ceil(1.0 / min(mass / friction, 0.5 * dt_max, 1.0)))
    langevin = CrossSectionLangevin(table, mass=mass, friction=friction, kBT=kBT, r_wall=r_wall,
                                    dt=1.0 / save_every, method=method)
    run = langevin.run((int(lengths.max()) - 1) * save_every, x0, rng=rng, save_every=save_every)
    return run.radii()


def _calibrated_model_runs(table: LiftForceTable, kBT: float, r_wall: float, method: str, lengths: np.ndarray,
                           tau_int: float, n_sets: int, start, variance: float,
                           rng: np.random.Generator) -> Tuple[np.ndarray, float, np.ndarray]:
    """``n_sets`` sets of model runs (columns, set j // len(lengths)) with their friction calibrated
    so that their mean τ_int is within 3 % of ``tau_int``; ``start(n, rng)`` draws n start positions,
    ``variance`` (of r in the model) sets the first guess τ ≈ ξ var(r) / kBT of overdamped relaxation.
    Returns ``(radii, friction, each set's mean τ_int)``."""
    friction = tau_int * kBT / max(variance, 1e-300)
    n_runs = lengths.size
    # τ ∝ ξ for overdamped motion; Sokal's error of one run's τ_int is ~100 % for runs of 20 τ, so the
    # mean over 1024 runs has ~3 % of noise
    n_cal = max(1, 1024 // n_runs)
    for _ in range(3):
        cal = _model_run_radii(table, kBT, r_wall, method, lengths, friction, tau_int, start(n_cal * n_runs, rng), rng)
        ratio = tau_int / float(np.mean(_set_taus(cal, lengths)))
        friction *= ratio
        if abs(ratio - 1.0) < 0.03:
            break
    radii = _model_run_radii(table, kBT, r_wall, method, lengths, friction, tau_int, start(n_sets * n_runs, rng), rng)
    return radii, friction, _set_taus(radii, lengths)


def _set_taus(radii: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Each set's mean τ_int (Sokal's window, :func:`mpcflow.stats.autocorrelation_time`) of its model
    runs, each cut to the length of its simulated run, as the runs' own τ_int is measured."""
    n_runs = lengths.size
    taus = [autocorrelation_time(radii[: lengths[j % n_runs], j]).tau_int for j in range(radii.shape[1])]
    return np.mean(np.reshape(taus, (-1, n_runs)), axis=1)


def _studentised(values: np.ndarray, centre, set_taus: np.ndarray, tau_int: float) -> np.ndarray:
    """Noise of model sets carried to the runs' own τ_int estimate: ``centre + (values - centre)
    sqrt(tau_int / τ̂_set)``. Sampling noise grows as sqrt(τ_int); scaled by each set's own estimate the
    statistic is nearly free of τ, so the test allows for the noise of the runs' τ_int (with the set's
    true τ in place of its estimate the null would be too narrow whenever the runs' τ_int came out low)."""
    return centre + (values - centre) * np.sqrt(tau_int / set_taus)


def _set_probabilities(radii: np.ndarray, lengths: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin probabilities of each set of model runs (column j belongs to set j // len(lengths))."""
    n_runs = lengths.size
    n_sets = radii.shape[1] // n_runs
    counts = np.zeros((n_sets, edges.size - 1))
    for j in range(radii.shape[1]):
        counts[j // n_runs] += np.histogram(radii[: lengths[j % n_runs], j], bins=edges)[0]
    return counts / lengths.sum()


def compare_with_samples(
    distribution: BoltzmannDistribution,
    radii,
    edges=None,
    n_bootstrap: int = 200,
    block_size: int = 1,
    n_effective: Optional[float] = None,
    propagate_force_errors: bool = False,
    rng=None,
    tau_int: Optional[float] = None,
    run_lengths: Optional[Sequence[int]] = None,
    n_null: int = 200,
) -> DistributionComparison:
    """Compare the Boltzmann P(r) with radial samples (e.g. colloid positions from a simulation).

    The noise level: without ``tau_int``, multinomial draws of ``n_effective`` independent samples
    (exact for independent samples, and only a rough guess for correlated ones: a histogram bin
    decorrelates on its own time, not on that of r). With ``tau_int`` (the runs' integrated
    autocorrelation time of r, in samples), *model runs*: Langevin runs (eq. 13,
    :class:`CrossSectionLangevin`) in the model's own potential, ``n_null`` sets of as many runs, as
    long, as the simulation had (``run_lengths``), started from the model, overdamped (M/ξ = 5 % of
    τ), with the friction calibrated (up to three times, on 1024 runs, τ ∝ ξ) so that their mean
    τ_int, measured run by run as the simulated runs' is, comes within 3 % of ``tau_int``; and as
    many runs with no lift at all (started uniform: no focusing), calibrated the same way, for the
    test's power. This follows the runs' correlations bin by bin.
    Sampling noise grows as sqrt(τ_int), and ``tau_int`` is itself an estimate from a few runs: each
    model set's distance is multiplied by sqrt(tau_int / its own τ_int estimate), which makes the
    test allow for that (its size checked in the ``validate`` tests); the share of the distance that
    comes from the redrawn lift errors does not grow with τ but is scaled with it (an approximation,
    small where sampling noise dominates).

    Args:
        distribution: the Boltzmann distribution (with ``tau_int``: its table's f(0) must vanish, as
            for :class:`CrossSectionLangevin`).
        radii: radial samples, in time order if correlated (1-D; several runs one after another).
        edges: bin edges (default: 40 equal bins on [0, r_wall]).
        n_bootstrap: bootstrap replicates (>= 2).
        block_size: moving-block length for correlated samples (about 2 τ_int; 1 = independent).
        n_effective: effective number of independent samples for the multinomial noise level
            (default ``len(radii) / block_size``).
        propagate_force_errors: also redraw the lift-force table within σ_k in every bootstrap
            replicate and every noise-alone draw, so that the uncertainty of the model counts.
        rng: numpy Generator or seed.
        tau_int: τ_int of the simulated runs, in samples (> 0): noise level from model runs.
        run_lengths: samples per simulated run, in the order of ``radii`` (default: one run).
        n_null: number of noise-alone (and no-focusing) draws (>= 20).

    Returns:
        :class:`DistributionComparison`.
    """
    samples = _finite_1d("radii", radii)
    if samples.size < 2:
        raise ValueError(f"radii needs at least 2 samples, got {samples.size}")
    if np.any(samples < 0.0) or np.any(samples > distribution.r_wall * (1.0 + 1e-9)):
        raise ValueError(f"radii must lie in [0, r_wall = {distribution.r_wall!r}]")
    edges = np.linspace(0.0, distribution.r_wall, 41) if edges is None else _finite_1d("edges", edges)
    if edges.size < 2 or np.any(np.diff(edges) <= 0.0) or edges[0] < 0.0:
        raise ValueError("edges must be strictly increasing, non-negative, with at least 2 entries")
    if int(n_bootstrap) < 2:
        raise ValueError(f"n_bootstrap must be >= 2, got {n_bootstrap!r}")
    n_null = _n_null(n_null)
    block_size = int(block_size)
    if not 1 <= block_size <= samples.size:
        raise ValueError(f"block_size must be in [1, len(radii) = {samples.size}], got {block_size!r}")
    lengths = _run_lengths(run_lengths, samples.size)
    if tau_int is not None:
        tau_int = _positive("tau_int", tau_int)
    generator = _generator(rng)
    n_eff = samples.size / block_size if n_effective is None else _positive("n_effective", n_effective)

    def sample_probabilities(values):
        return np.histogram(values, bins=edges)[0] / values.size

    lift = distribution.lift

    def model_probabilities(perturb: bool) -> np.ndarray:
        if not perturb:
            return distribution.bin_probabilities(edges)
        perturbed = LiftForceInterpolant(lift.table.perturbed(generator), lift.r_wall, lift.method)
        return BoltzmannDistribution(perturbed, distribution.kBT, n_grid=1001).bin_probabilities(edges)

    model = distribution.bin_probabilities(edges)
    observed = sample_probabilities(samples)
    l1 = float(np.sum(np.abs(model - observed)))
    overlap = float(np.sum(np.minimum(model, observed)))
    boot_l1 = np.empty(int(n_bootstrap))
    boot_overlap = np.empty(int(n_bootstrap))
    for b in range(int(n_bootstrap)):
        replicate = samples[moving_block_indices(samples.size, block_size, generator)]
        q = sample_probabilities(replicate)
        p = model_probabilities(propagate_force_errors)
        boot_l1[b] = np.sum(np.abs(p - q))
        boot_overlap[b] = np.sum(np.minimum(p, q))
    area = np.pi * np.diff(edges**2)
    uniform = area / (np.pi * distribution.r_wall**2)
    tau_model = math.nan
    if tau_int is None:
        draws = max(int(round(n_eff)), 1)
        null_q = generator.multinomial(draws, model / model.sum(), size=n_null) / draws
        flat_q = generator.multinomial(draws, uniform / uniform.sum(), size=n_null) / draws
        kind = "multinomial"
    else:
        if abs(lift.table.f[0]) > 0.0:
            raise ValueError("with tau_int the model's lift table must have f(0) = 0 (model runs need the "
                             "force e_r f(r) continuous on the axis); use table.with_zero_axis_force()")
        model_runs, _, null_taus = _calibrated_model_runs(
            lift.table, distribution.kBT, lift.r_wall, lift.method, lengths, tau_int, n_null,
            distribution.sample_positions, float(np.var(distribution.sample_radii(4000, generator))), generator)
        tau_model = float(np.mean(null_taus))
        null_q = _set_probabilities(model_runs, lengths, edges)
        # no focusing, as correlated: runs with no lift, started uniform, calibrated to tau_int as well
        flat_table = LiftForceTable(lift.table.r, np.zeros_like(lift.table.f))
        flat_runs, _, flat_taus = _calibrated_model_runs(
            flat_table, distribution.kBT, lift.r_wall, lift.method, lengths, tau_int, n_null,
            lambda n, g: _uniform_positions(lift.r_wall, n, g), lift.r_wall**2 / 18.0, generator)
        flat_q = _set_probabilities(flat_runs, lengths, edges)
        kind = "model runs"
    # one model (redrawn within the lift errors if asked) per draw, shared by the noise-alone and the
    # no-focusing draw of that index: each set of distances is still drawn as it should be
    models = [model_probabilities(propagate_force_errors) for _ in range(n_null)]
    null_l1 = np.array([np.sum(np.abs(q - p)) for q, p in zip(null_q, models)])
    flat_l1 = np.array([np.sum(np.abs(q - p)) for q, p in zip(flat_q, models)])
    if tau_int is not None:
        null_l1 = _studentised(null_l1, 0.0, null_taus, tau_int)
        flat_l1 = _studentised(flat_l1, 0.0, flat_taus, tau_int)
    return DistributionComparison(
        edges=edges,
        model_probabilities=model,
        sample_probabilities=observed,
        model_density=model / area,
        sample_density=observed / area,
        l1=l1,
        l1_error=float(np.std(boot_l1, ddof=1)),
        overlap=overlap,
        overlap_error=float(np.std(boot_overlap, ddof=1)),
        n_samples=int(samples.size),
        n_effective=float(n_eff),
        null_l1=null_l1,
        flat_l1=flat_l1,
        null_kind=kind,
        tau_model=tau_model,
    )


@dataclass(frozen=True)
class AnnulusTest:
    """Is the colloid depleted at the axis beyond chance, i.e. on an annulus (paper Figs. 5–7)?
    And, given the Boltzmann P(r) of its lift, does that predict the axis region right?

    The statistic is the fraction of samples within ``inner_radius`` ρ of the axis. Any P(r) per
    unit area that does not rise away from the axis (no annulus) puts at least the area fraction
    ``(ρ/r_wall)²`` there, uniform P exactly that, so uniform is the least favourable mean of "no
    annulus". ``null_fractions``: the fractions of model runs with no lift at all (uniform over the
    disc), as many and as long as the simulated runs, calibrated to their τ_int (``tau_model``
    realised; each set's deviation from the area fraction carried to the runs' τ_int estimate by
    the square root of its ratio to the set's own estimate, as in :func:`compare_with_samples`).
    A sphere with no lift decorrelates more slowly than a focused one of the same mobility, which
    widens the null; so with a ``reference`` Boltzmann distribution also ``mobility_fractions``:
    runs with no lift and the friction that gives the runs' τ_int in the reference's potential
    (not rescaled). ``p_value`` is the larger of the two one-sided p (share of null sets at most as
    small as ``fraction``): the conservative one. ``reference_fractions``: model runs in the
    reference's potential, calibrated and rescaled like the null, for the two-sided
    ``reference_p_value`` of the measured fraction against the Boltzmann prediction
    ``reference_fraction`` (NaN without a reference).
    """

    inner_radius: float
    r_wall: float
    fraction: float
    null_fractions: np.ndarray
    tau_model: float
    mobility_fractions: Optional[np.ndarray] = None
    reference_fraction: float = math.nan
    reference_fractions: Optional[np.ndarray] = None

    @property
    def uniform_fraction(self) -> float:
        """The area fraction ``(ρ/r_wall)²``: what no focusing puts within ρ."""
        return (self.inner_radius / self.r_wall) ** 2

    @property
    def depletion(self) -> float:
        """``fraction / uniform_fraction``: 1 for no focusing, 0 for an empty axis region."""
        return self.fraction / self.uniform_fraction

    @staticmethod
    def _lower_p(null: np.ndarray, value: float) -> float:
        return float((1 + np.sum(null <= value)) / (1 + null.size))

    @property
    def p_value(self) -> float:
        """One-sided p of no annulus: the larger over the τ_int-calibrated and the same-mobility null."""
        p = self._lower_p(self.null_fractions, self.fraction)
        if self.mobility_fractions is not None:
            p = max(p, self._lower_p(self.mobility_fractions, self.fraction))
        return p

    @property
    def reference_p_value(self) -> float:
        """Two-sided p of the measured fraction against the reference's model runs (NaN without)."""
        if self.reference_fractions is None:
            return math.nan
        low = self._lower_p(self.reference_fractions, self.fraction)
        high = float((1 + np.sum(self.reference_fractions >= self.fraction)) / (1 + self.reference_fractions.size))
        return min(1.0, 2.0 * min(low, high))

    def reference_power(self, level: float = 0.05) -> float:
        """If the reference's Boltzmann P(r) is right, the probability that runs like these show an
        annulus at ``level``: the share of its model runs whose :attr:`p_value` against no focusing
        is at most ``level`` (NaN without a reference). Low: the axis region cannot tell the
        reference from no focusing, so its agreement with the reference says little."""
        if self.reference_fractions is None:
            return math.nan
        p = [self._lower_p(self.null_fractions, v) if self.mobility_fractions is None else
             max(self._lower_p(self.null_fractions, v), self._lower_p(self.mobility_fractions, v))
             for v in self.reference_fractions]
        return float(np.mean(np.array(p) <= level))

    def resolved(self, level: float = 0.05) -> bool:
        """An annulus at this level: the axis region emptier than no focusing leaves it, p <= level."""
        return self.p_value <= level

    def runs_needed(self, n_runs: int, depletion: Optional[float] = None, level: float = 0.05,
                    power: float = 0.8) -> float:
        """Runs of the same length that would resolve a ``depletion`` (default: the measured one) at
        ``level`` with probability ``power``, if the null's spread falls as 1/√runs (normal
        approximation, one-sided, the τ_int-calibrated null); inf if ``depletion >= 1``."""
        from scipy.stats import norm

        d = self.depletion if depletion is None else float(depletion)
        spread = float(np.std(self.null_fractions, ddof=1))
        if d >= 1.0 or spread <= 0.0:
            return math.inf
        z = (1.0 - d) * self.uniform_fraction / spread
        return float(int(n_runs) * ((norm.isf(level) + norm.ppf(power)) / z) ** 2)


def _inner_fractions(radii: np.ndarray, lengths: np.ndarray, rho: float) -> np.ndarray:
    """Fraction of each set's samples (column j belongs to set j // len(lengths)) within ``rho``."""
    inside = np.zeros(radii.shape[1] // lengths.size)
    for j in range(radii.shape[1]):
        inside[j // lengths.size] += np.count_nonzero(radii[: lengths[j % lengths.size], j] < rho)
    return inside / lengths.sum()


def annulus_test(radii, r_wall: float, tau_int: float, run_lengths: Optional[Sequence[int]] = None,
                 inner_fraction: float = 0.25, n_null: int = 400, rng=None,
                 reference: Optional[BoltzmannDistribution] = None) -> AnnulusTest:
    """Test correlated radial samples for an annulus against no focusing, and, with a
    ``reference``, their axis region against its Boltzmann prediction (see :class:`AnnulusTest`).

    Args:
        radii: radial samples of the colloid centre, the runs one after another, each in time order.
        r_wall: accessible radius ``R - a`` (> 0).
        tau_int: τ_int of r of the runs, in samples (> 0), e.g. the mean over the runs.
        run_lengths: samples per run in the order of ``radii`` (default: one run).
        inner_fraction: ρ / r_wall of the axis region (in (0, 1); default 1/4, 1/16 of the area),
            to be fixed before looking at the data.
        n_null: number of model sets per null (>= 20).
        rng: numpy Generator or seed.
        reference: the Boltzmann distribution of the same point (its r_wall must be ``r_wall`` and
            its table's f(0) = 0), or None.

    Returns:
        :class:`AnnulusTest`.
    """
    r_wall = _positive("r_wall", r_wall)
    samples = _finite_1d("radii", radii)
    if np.any(samples < 0.0) or np.any(samples > r_wall * (1.0 + 1e-9)):
        raise ValueError(f"radii must lie in [0, r_wall = {r_wall!r}]")
    lengths = _run_lengths(run_lengths, samples.size)
    tau_int = _positive("tau_int", tau_int)
    if not 0.0 < inner_fraction < 1.0:
        raise ValueError(f"inner_fraction must lie in (0, 1), got {inner_fraction!r}")
    n_null = _n_null(n_null)
    if reference is not None and abs(reference.r_wall - r_wall) > 1e-9 * r_wall:
        raise ValueError(f"reference.r_wall = {reference.r_wall!r} must be r_wall = {r_wall!r}")
    generator = _generator(rng)
    rho = inner_fraction * r_wall
    uniform = inner_fraction**2
    flat = LiftForceTable([0.0, r_wall], [0.0, 0.0])

    def uniform_start(n, g):
        return _uniform_positions(r_wall, n, g)

    runs, _, set_taus = _calibrated_model_runs(flat, 1.0, r_wall, "linear", lengths, tau_int, n_null,
                                               uniform_start, r_wall**2 / 18.0, generator)  # var(r) of uniform
    null = _studentised(_inner_fractions(runs, lengths, rho), uniform, set_taus, tau_int)
    extra = {}
    if reference is not None:
        lift = reference.lift
        if abs(lift.table.f[0]) > 0.0:
            raise ValueError("the reference's lift table must have f(0) = 0; use table.with_zero_axis_force()")
        model, friction, model_taus = _calibrated_model_runs(
            lift.table, reference.kBT, r_wall, lift.method, lengths, tau_int, n_null, reference.sample_positions,
            float(np.var(reference.sample_radii(4000, generator))), generator)
        expected = float(reference.cdf(rho))
        # the same mobility with no lift: the friction found in the reference's potential, unscaled;
        # the inertial time kept at the model runs' (M/ξ = 5 % of tau_int)
        same = _model_run_radii(flat, reference.kBT, r_wall, "linear", lengths, friction, tau_int,
                                uniform_start(n_null * lengths.size, generator), generator)
        extra = dict(mobility_fractions=_inner_fractions(same, lengths, rho), reference_fraction=expected,
                     reference_fractions=_studentised(_inner_fractions(model, lengths, rho), expected,
                                                      model_taus, tau_int))
    return AnnulusTest(inner_radius=rho, r_wall=r_wall, fraction=float(np.mean(samples < rho)),
                       null_fractions=null, tau_model=float(np.mean(set_taus)), **extra)


def compare_with_density(
    distribution: BoltzmannDistribution, r_grid, density, density_replicates=None
) -> Tuple[float, float, float, float]:
    """L1 distance and overlap of the Boltzmann P(r) and a simulated density on a grid (e.g. a KDE).

    ``L1 = ∫ |P_B - P_sim| 2πr dr`` and ``overlap = ∫ min(P_B, P_sim) 2πr dr`` by the trapezoid rule
    on ``r_grid``.

    Args:
        distribution: the Boltzmann distribution.
        r_grid: radii (strictly increasing, in [0, r_wall]).
        density: simulated P(r) per unit area on ``r_grid``.
        density_replicates: optional array ``(n_rep, len(r_grid))`` of bootstrap replicates of the
            simulated density; their spread gives the errors.

    Returns:
        ``(l1, l1_error, overlap, overlap_error)``; the errors are NaN without replicates.
    """
    grid = _finite_1d("r_grid", r_grid)
    values = _finite_1d("density", density)
    if grid.size != values.size or grid.size < 2:
        raise ValueError(f"r_grid and density must have the same length >= 2, got {grid.size}, {values.size}")
    if np.any(np.diff(grid) <= 0.0):
        raise ValueError("r_grid must be strictly increasing")
    model = distribution.pdf(grid)
    jacobian = 2.0 * np.pi * grid

    def distances(p_sim):
        return (float(np.trapezoid(np.abs(model - p_sim) * jacobian, grid)),
                float(np.trapezoid(np.minimum(model, p_sim) * jacobian, grid)))

    l1, overlap = distances(values)
    if density_replicates is None:
        return l1, math.nan, overlap, math.nan
    replicates = np.asarray(density_replicates, dtype=float)
    if replicates.ndim != 2 or replicates.shape[1] != grid.size or replicates.shape[0] < 2:
        raise ValueError(f"density_replicates must have shape (n_rep >= 2, {grid.size}), got {replicates.shape}")
    pairs = np.array([distances(row) for row in replicates])
    return l1, float(np.std(pairs[:, 0], ddof=1)), overlap, float(np.std(pairs[:, 1], ddof=1))


SimulatedCurve = Union[np.ndarray, Tuple[np.ndarray, np.ndarray]]


def plot_boltzmann_comparison(
    distributions: Union[BoltzmannDistribution, Sequence[BoltzmannDistribution]],
    simulated: Union[SimulatedCurve, Sequence[SimulatedCurve]],
    labels: Optional[Sequence[str]] = None,
    ax=None,
    length_unit: float = 1.0,
    bins: int = 40,
):
    """Plot Boltzmann P(r) (solid) against simulated P(r) (dashed), as in the paper's Fig. 12.

    Symbols on the solid lines mark the radii where the lift force is known.

    Args:
        distributions: one or several Boltzmann distributions.
        simulated: for each distribution, either radial samples (1-D array, shown as a histogram
            density per unit area) or a pair ``(r_grid, density)`` (e.g. a KDE).
        labels: legend labels (e.g. ``"a/R = 0.3"``).
        ax: matplotlib Axes to draw in (default: a new figure).
        length_unit: radii are plotted as ``r / length_unit`` (e.g. the channel radius R), densities
            as ``P length_unit²``.
        bins: histogram bins for sample input.

    Returns:
        The matplotlib Figure.
    """
    import matplotlib.pyplot as plt  # optional dependency, imported only for plotting

    if isinstance(distributions, BoltzmannDistribution):
        distributions = [distributions]
        simulated = [simulated]
    distributions = list(distributions)
    simulated = list(simulated)
    if len(simulated) != len(distributions):
        raise ValueError(
            f"simulated needs one entry per distribution, got {len(simulated)} for {len(distributions)}"
        )
    if labels is not None and len(labels) != len(distributions):
        raise ValueError(f"labels needs one entry per distribution, got {len(labels)}")
    scale = _positive("length_unit", length_unit)
    if ax is None:
        figure, ax = plt.subplots(figsize=(5.0, 3.6))
    else:
        figure = ax.figure
    for index, (dist, sim) in enumerate(zip(distributions, simulated)):
        label = None if labels is None else labels[index]
        radii = np.linspace(0.0, dist.r_wall, 801)
        radii = np.unique(np.concatenate([radii, dist.r_grid[np.abs(dist.r_grid - dist.r_max) < 0.05 * dist.r_wall]]))
        line, = ax.plot(radii / scale, dist.pdf(radii) * scale**2, "-", label=label)
        colour = line.get_color()
        nodes = dist.lift.table.r
        ax.plot(nodes / scale, dist.pdf(nodes) * scale**2, "o", color=colour, markersize=4)
        if isinstance(sim, tuple):
            r_sim, p_sim = (np.asarray(item, dtype=float) for item in sim)
        else:
            hist = radial_histogram(analysed_radii(sim, dist.r_wall), dist.r_wall, bins=int(bins))
            r_sim, p_sim = hist.centres, hist.P
        ax.plot(r_sim / scale, p_sim * scale**2, "--", color=colour)
    ax.set_xlabel("r" if scale == 1.0 else "r / R")
    ax.set_ylabel("P(r)" if scale == 1.0 else "P(r) R²")
    if labels is not None:
        ax.legend(frameon=False)
    ax.set_title("Boltzmann (solid) vs simulation (dashed)", fontsize="small")
    return figure
