r"""Parameter design for the Poiseuille channel (SPEC §1–§2; paper sect. 2.1, 2.3, eqs. 4–7, Table 1,
Fig. 3).

Units: MPCD units — lengths in the unit of the simulation (the paper's R = 25), masses in units of
the fluid particle mass m, energies in units of kBT (the paper sets m = kBT = 1). Every function
takes m and kBT explicitly so that other choices stay consistent.

Formulas
--------
Hagen–Poiseuille flow in a channel of radius R driven by a body force g per unit mass (paper eq. 1,
sect. 2.1): u(r) = u_max (1 − r²/R²), u_max = g R² / (4ν).  With the Reynolds number
Re = 2 R u_max / ν this gives

    u_max = Re ν / (2R),        g = 2 ν² Re / R³,        Re = g R³ / (2 ν²).

Fluid numbers (paper sect. 2.3):

    c_s = (5 kBT / (3 m))^½          speed of sound of the ideal MPCD gas
    Ma  = u_max / c_s                Mach number, bound Ma < 0.3
    Sc  = ν / D                      Schmidt number, bound Sc > 5
    λ   = Δt (kBT / m)^½             mean free path

ν and D are the kinetic-theory values of Noguchi & Gompper (2008) used as the paper's eqs. (4)–(5),
evaluated by the engine (:class:`mpcflow.Params`, whose module documents c(n), s(n), d(n)):

    ν = (kBT Δt / m)(1/c − 1/2) + (lc² / (24 Δt)) d     (MPC-AT+a; 12 instead of 24 for MPC-AT−a)
    D = (kBT Δt / m)(1/s − 1/2).

Both are linear in the two "shapes" Δt and lc²/Δt, so with v_th = (kBT/m)^½ and λ = v_th Δt

    ν = v_th (α λ + β lc² / λ),     D = v_th σ λ,     Sc = (α + β lc²/λ²) / σ,

with α = 1/c − 1/2, β = d/24 (d/12 for AT−a) and σ = 1/s − 1/2.  Here α, β, σ are read off the
engine's own ν and D at two reference points (`transport_coefficients`), so the rule-dependent
prefactors live in one place only.  In these variables the paper's eq. (6) reads
Ma = (3/20)^½ (Re/R) [λ(1/c − 1/2) + (lc²/λ)(d/24)] (for m = kBT = 1).  The paper's eq. (7), as
printed (Sc = (lc²/λ²)(d/24) + (2c⁻¹ − 1)/(2s⁻¹ − 1)), lacks the factor 1/σ on its first term
(extraction or typesetting); with it, Sc = 8.3 at lc = 1.25, Δt = 0.1 as in Table 1, without it 6.5.
This module uses Sc = ν/D directly.

How Table 1 is reproduced.  Table 1's Ma is u_max/c_s with u_max = Re ν/(2R) (the paper's
"v_max = Re ν / 2R") and ν the *formula* value (eq. 4) printed in the table; e.g. Re = 30, lc = 1.25:
ν = 0.6242, u_max = 0.3745, Ma = 0.290.  A measured ν (a few per cent lower, SPEC §2) would lower
Ma by the same fraction (Re = 30 with the measured ν = 0.59: Ma = 0.27).  `evaluate_parameters`
reproduces the table to its digits.

Admissible region (Fig. 3).  For fixed Re, R and n, Ma < Ma_max is ν < ν_max = 2 R c_s Ma_max / Re,
i.e. α λ² − w λ + β lc² < 0 with w = ν_max / v_th, so for each lc

    λ₋(lc) < λ < λ₊(lc),    λ± = (w ± (w² − 4αβ lc²)^½) / (2α),

and Sc > Sc_min is λ < κ lc with κ = (β / (σ Sc_min − α))^½ (no bound if σ Sc_min ≤ α).  The region
is a wedge at the origin of the (lc, λ) plane; its largest cell size is where the Sc line meets the
lower Ma branch, lc* = w / (α κ + β / κ) at λ* = κ lc*.  For Re = 40, n = 10, R = 25 (Fig. 3):
lc* = 1.20 at λ* = 0.129; at λ = 0.1 the admissible lc lie in (0.93, 1.08), which contains the
paper's lc = 1 but not 1.25 (Ma = 0.39 there).  The region is never empty in the continuum of
(lc, λ) — lc → 0, λ ∝ lc always satisfies both bounds — so "no admissible parameters" means none
among the candidate (lc, Δt) that a run can use (cell size dividing R and L, resolution, Δt list).

Choice among admissible parameters (`design_channel`)
-----------------------------------------------------
Candidates: Δt from `dt_candidates` (default (0.1,), the paper's value for all Re; sect. 2.3); lc
from `lc_candidates`, by default the cell sizes that are multiples of `lc_step` = 0.25 (round
numbers), divide R and L into whole cells, and resolve the channel with at least
`min_cells_per_radius` = 20 cells across R (so that the smallest colloid of the paper, a = 0.2 R,
spans at least 4 cells).  For R = 25, L = 250 these are lc ∈ {1.25, 1.0, 0.5, 0.25}.

Rule: among the admissible candidates take the cheapest, i.e. the one with the fewest particle-steps
per viscous time R²/ν,

    cost = N · (R²/ν) / Δt,     N = n π R² L / lc³,

(at fixed Re the advective time R/u_max = 2R²/(Re ν) is proportional to it).  This favours large cells
(N ∝ lc⁻³) and, at fixed Re, a large ν (a fast flow) — up to the Ma bound.  With the default
candidates it gives the paper's choices: lc = 1.25, Δt = 0.1 for Re ≤ 30 (Re = 30: Ma = 0.290) and
lc = 1.0, Δt = 0.1 for Re = 40 (lc = 1.25 there has Ma = 0.387).

Viscosity source.  The bounds and g are computed from the formula ν (default), from a measured ν
passed in (a callable or a mapping), or from a short calibration run per candidate
(`calibrate_viscosity`: steady Kolmogorov flow in a small periodic box, ν = F / (k² A)).  D, hence the
denominator of Sc, is always the formula value (the bound Sc > 5 is the paper's, defined through
eqs. 4–5; at λ = 0.1 lc a measured D is raised by collective diffusion, see tests/test_transport.py).
When ν carries an error σ_ν, the design reports the uncertainty of the flow that the chosen g will
produce: σ(u_max)/u_max = σ(Ma)/Ma = σ_ν/ν and σ(Re)/Re = 2σ_ν/ν.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .checks import positive as _positive
from .errors import ParameterError
from .rules import RULES, check_rule
from .stats import blocking_analysis

__all__ = [
    "MACH_MAX",
    "SCHMIDT_MIN",
    "RULES",
    "check_rule",
    "colloid_mass",
    "sound_speed",
    "mean_free_path",
    "max_velocity_from_reynolds",
    "body_force_from_reynolds",
    "reynolds_from_body_force",
    "reynolds_from_max_velocity",
    "TransportCoefficients",
    "transport_coefficients",
    "ChannelDesign",
    "evaluate_parameters",
    "design_channel",
    "default_cell_sizes",
    "AdmissibleRegion",
    "admissible_region",
    "plot_admissible_region",
    "ViscosityCalibration",
    "calibrate_viscosity",
]

MACH_MAX = 0.3  # paper sect. 2.3, refs. [26, 27]
SCHMIDT_MIN = 5.0  # paper sect. 2.3, ref. [36]


# ----------------------------------------------------------------------------------------------
# validation helpers


def colloid_mass(density: float, colloid_radius: float) -> float:
    """Mass of a sphere of the fluid's density, ``M = (4/3) π a³ ρ`` (SPEC §1): the one formula of it
    in the package (the engine computes the same for the sphere it adds).

    Args:
        density: mass density ρ (> 0); in MPCD units ``n m / lc³``.
        colloid_radius: sphere radius a (> 0).

    Returns:
        M in mass units.
    """
    rho = _positive("density", density)
    a = _positive("colloid_radius", colloid_radius)
    return 4.0 / 3.0 * math.pi * a**3 * rho


def _particles_per_cell(n) -> float:
    v = _positive("n", n)
    if not 1.0 <= v <= 1000.0:
        raise ParameterError(f"invalid parameter n = {n!r}: mean particles per cell in [1, 1000]")
    return v


def _bounds(ma_max, sc_min) -> Tuple[float, float]:
    return _positive("ma_max", ma_max), _positive("sc_min", sc_min, allow_zero=True)


# ----------------------------------------------------------------------------------------------
# elementary relations (SPEC §1–2)


def sound_speed(kbt: float = 1.0, m: float = 1.0) -> float:
    """Speed of sound of the ideal MPCD gas, c_s = (5 kBT / (3 m))^½ (paper sect. 2.3).

    Args:
        kbt: thermal energy kBT.
        m: particle mass.

    Returns:
        c_s in MPCD velocity units.
    """
    return math.sqrt(5.0 * _positive("kbt", kbt) / (3.0 * _positive("m", m)))


def mean_free_path(dt: float, kbt: float = 1.0, m: float = 1.0) -> float:
    """Mean free path λ = Δt (kBT/m)^½ (paper below eq. 7).

    Args:
        dt: collision time step Δt.
        kbt: thermal energy.
        m: particle mass.

    Returns:
        λ in MPCD length units.
    """
    return _positive("dt", dt) * math.sqrt(_positive("kbt", kbt) / _positive("m", m))


def max_velocity_from_reynolds(reynolds: float, viscosity: float, radius: float) -> float:
    """Centre-line velocity u_max = Re ν / (2R) of the Poiseuille flow at Reynolds number Re.

    Args:
        reynolds: Re = 2 R u_max / ν (≥ 0).
        viscosity: kinematic viscosity ν.
        radius: channel radius R.

    Returns:
        u_max.
    """
    return (_positive("reynolds", reynolds, allow_zero=True) * _positive("viscosity", viscosity)
            / (2.0 * _positive("radius", radius)))


def body_force_from_reynolds(reynolds: float, viscosity: float, radius: float) -> float:
    """Body force per unit mass g = 2 ν² Re / R³ that drives the flow at Reynolds number Re.

    From u_max = g R² / (4ν) and Re = 2 R u_max / ν (SPEC §1).

    Args:
        reynolds: Re (≥ 0).
        viscosity: kinematic viscosity ν.
        radius: channel radius R.

    Returns:
        g (an acceleration, MPCD length / time²).
    """
    nu = _positive("viscosity", viscosity)
    return 2.0 * nu * nu * _positive("reynolds", reynolds, allow_zero=True) / _positive("radius", radius) ** 3


def reynolds_from_body_force(body_force: float, viscosity: float, radius: float) -> float:
    """Reynolds number Re = g R³ / (2 ν²) of the flow driven by the body force g (inverse of
    `body_force_from_reynolds`).

    Args:
        body_force: g per unit mass (≥ 0).
        viscosity: kinematic viscosity ν.
        radius: channel radius R.

    Returns:
        Re.
    """
    nu = _positive("viscosity", viscosity)
    return _positive("body_force", body_force, allow_zero=True) * _positive("radius", radius) ** 3 / (2.0 * nu * nu)


def reynolds_from_max_velocity(max_velocity: float, viscosity: float, radius: float) -> float:
    """Re = 2 R u_max / ν.

    Args:
        max_velocity: centre-line velocity u_max (≥ 0).
        viscosity: kinematic viscosity ν.
        radius: channel radius R.

    Returns:
        Re.
    """
    return (2.0 * _positive("radius", radius) * _positive("max_velocity", max_velocity, allow_zero=True)
            / _positive("viscosity", viscosity))


# ----------------------------------------------------------------------------------------------
# transport coefficients as functions of (lc, λ), vectorised


@dataclass(frozen=True)
class TransportCoefficients:
    """Kinetic-theory transport coefficients at fixed n, rule, m, kBT as functions of lc and Δt.

    ν = v_th (α λ + β lc²/λ), D = v_th σ λ with λ = v_th Δt, v_th = (kBT/m)^½ (module docstring).

    Attributes:
        n, rule, m, kbt: the fixed parameters.
        alpha: α = 1/c − 1/2 (kinetic part of ν).
        beta: β = d/24 (AT+a) or d/12 (AT−a) (collisional part of ν).
        sigma: σ = 1/s − 1/2 (self-diffusion).
    """

    n: float
    rule: str
    m: float
    kbt: float
    alpha: float
    beta: float
    sigma: float

    @property
    def thermal_velocity(self) -> float:
        """v_th = (kBT/m)^½."""
        return math.sqrt(self.kbt / self.m)

    def viscosity(self, lc, dt):
        """Kinematic viscosity ν(lc, Δt) (paper eq. 4); broadcasts over arrays."""
        lc = np.asarray(lc, dtype=float)
        dt = np.asarray(dt, dtype=float)
        return (self.kbt / self.m) * self.alpha * dt + self.beta * lc * lc / dt

    def self_diffusion(self, dt):
        """Self-diffusion constant D(Δt) (paper eq. 5); broadcasts over arrays."""
        return (self.kbt / self.m) * self.sigma * np.asarray(dt, dtype=float)

    def schmidt(self, lc, dt):
        """Sc = ν/D; broadcasts over arrays."""
        return self.viscosity(lc, dt) / self.self_diffusion(dt)


def transport_coefficients(n: float = 10.0, rule: str = "at+a", kbt: float = 1.0,
                           m: float = 1.0) -> TransportCoefficients:
    """The coefficients α, β, σ of ν and D, read off the engine's :class:`mpcflow.Params`.

    ν(lc, Δt) = (kBT/m) α Δt + β lc²/Δt is evaluated by the engine at (lc, Δt) = (1, 1) and (2, 1):
    ν₁ = (kBT/m)α + β, ν₂ = (kBT/m)α + 4β, so β = (ν₂ − ν₁)/3; σ = m D(Δt = 1)/kBT.

    Args:
        n: mean particles per cell.
        rule: "at+a" or "at-a".
        kbt: thermal energy.
        m: particle mass.

    Returns:
        A `TransportCoefficients`.
    """
    from ._core import Params

    n = _particles_per_cell(n)
    rule = check_rule(rule)
    kbt = _positive("kbt", kbt)
    m = _positive("m", m)
    p1 = Params(lc=1.0, n=n, dt=1.0, m=m, kbt=kbt)
    p2 = Params(lc=2.0, n=n, dt=1.0, m=m, kbt=kbt)
    nu1 = p1.kinematic_viscosity(rule)
    nu2 = p2.kinematic_viscosity(rule)
    beta = (nu2 - nu1) / 3.0
    alpha = (nu1 - beta) * m / kbt
    sigma = p1.self_diffusion(rule) * m / kbt
    return TransportCoefficients(n=n, rule=rule, m=m, kbt=kbt, alpha=alpha, beta=beta, sigma=sigma)


# ----------------------------------------------------------------------------------------------
# one parameter set


@dataclass(frozen=True)
class ChannelDesign:
    """MPCD parameters and the resulting flow for a Poiseuille channel (one (lc, Δt) choice).

    Attributes:
        reynolds: requested Re.
        radius, length: channel radius R and length L.
        lc, dt, n, m, kbt, rule: the MPCD parameters.
        viscosity: ν used for g and the bounds; viscosity_error its standard error (0 for the
            formula); viscosity_source: "formula", "measured" or "calibrated".
        viscosity_formula: the kinetic-theory ν (paper eq. 4), always reported.
        self_diffusion: D (formula, eq. 5).
        schmidt: Sc = ν/D.
        mean_free_path: λ = Δt (kBT/m)^½.
        sound_speed: c_s.
        max_velocity: u_max = Re ν / (2R); max_velocity_error: σ_ν/ν · u_max (module docstring).
        mach: Ma = u_max / c_s; mach_error likewise.
        body_force: g = 2 ν² Re / R³ (per unit mass).
        reynolds_error: spread of the Re that g produces if ν is uncertain, 2 Re σ_ν/ν.
        density: ρ = n m / lc³.
        particle_count: expected number of fluid particles n π R² L / lc³.
        cost_per_viscous_time: particle-steps per viscous time R²/ν, N R² / (ν Δt).
        ma_max, sc_min: the bounds used.
        mach_ok, schmidt_ok, admissible: whether the bounds hold.
        calibration: the `ViscosityCalibration` if ν was calibrated, else None.
    """

    reynolds: float
    radius: float
    length: float
    lc: float
    dt: float
    n: float
    m: float
    kbt: float
    rule: str
    viscosity: float
    viscosity_error: float
    viscosity_source: str
    viscosity_formula: float
    self_diffusion: float
    schmidt: float
    mean_free_path: float
    sound_speed: float
    max_velocity: float
    max_velocity_error: float
    mach: float
    mach_error: float
    body_force: float
    reynolds_error: float
    density: float
    particle_count: float
    cost_per_viscous_time: float
    ma_max: float
    sc_min: float
    mach_ok: bool
    schmidt_ok: bool
    admissible: bool
    calibration: Optional["ViscosityCalibration"] = field(default=None, repr=False, compare=False)

    def params(self):
        """The :class:`mpcflow.Params` (lc, n, dt, m, kbt) of this design."""
        from ._core import Params

        return Params(lc=self.lc, n=self.n, dt=self.dt, m=self.m, kbt=self.kbt)

    def bounds_violation(self) -> str:
        """Why these parameters are outside the method's bounds, with what would be valid; "" when
        they are inside (Ma < ma_max: compressibility; Sc > sc_min: a liquid's momentum transport)."""
        why = []
        if not self.mach_ok:
            # Ma = Re ν / (2 R c_s): it holds below Re* or above R*
            re_max = self.ma_max * 2.0 * self.radius * self.sound_speed / self.viscosity
            r_min = self.reynolds * self.viscosity / (2.0 * self.sound_speed * self.ma_max)
            why.append(f"Ma = {self.mach:.3g} is not below {self.ma_max:g} (Ma = Re nu / (2 R c_s) with "
                       f"nu = {self.viscosity:.4g}): valid for Re < {re_max:.3g} at R = {self.radius:g}, "
                       f"or R > {r_min:.3g} at Re = {self.reynolds:g}")
        if not self.schmidt_ok:
            why.append(f"Sc = {self.schmidt:.3g} is not above {self.sc_min:g} (a gas-like fluid: lower "
                       f"the mean free path lambda = {self.mean_free_path:.3g}, i.e. fluid.dt = {self.dt:g}, "
                       f"relative to fluid.lc = {self.lc:g})")
        return "; ".join(why)

    def summary(self) -> str:
        """One line in the layout of the paper's Table 1, plus g and u_max."""
        err = f" +- {self.viscosity_error:.2g}" if self.viscosity_error > 0 else ""
        return (f"dt={self.dt:g} lc={self.lc:g} n={self.n:g} m={self.m:g} kBT={self.kbt:g} "
                f"Re={self.reynolds:g}: Ma={self.mach:.2f} Sc={self.schmidt:.1f} "
                f"nu={self.viscosity:.3f}{err} ({self.viscosity_source}; formula "
                f"{self.viscosity_formula:.3f}) g={self.body_force:.4g} u_max={self.max_velocity:.4g}"
                f" [{'admissible' if self.admissible else 'violates bounds'}]")


def _viscosity_pair(value, what: str) -> Tuple[float, float]:
    """(ν, σ_ν) from a number or a pair."""
    if isinstance(value, (tuple, list, np.ndarray)) and len(value) == 2:
        nu, err = value
    else:
        nu, err = value, 0.0
    return _positive(what, nu), _positive(f"{what} error", err, allow_zero=True)


def evaluate_parameters(reynolds: float, radius: float, lc: float, dt: float, n: float = 10.0,
                        m: float = 1.0, kbt: float = 1.0, rule: str = "at+a",
                        viscosity: Optional[float] = None, viscosity_error: float = 0.0,
                        length: Optional[float] = None, ma_max: float = MACH_MAX,
                        sc_min: float = SCHMIDT_MIN, viscosity_source: Optional[str] = None,
                        calibration: Optional["ViscosityCalibration"] = None) -> ChannelDesign:
    """Flow and fluid numbers of one parameter set (a row of the paper's Table 1).

    Args:
        reynolds: Re = 2 R u_max / ν (≥ 0).
        radius: channel radius R.
        lc, dt, n, m, kbt: MPCD parameters.
        rule: "at+a" (default) or "at-a".
        viscosity: measured ν; None uses the formula (paper eq. 4, as Table 1 does).
        viscosity_error: standard error of a measured ν.
        length: channel length L (default 10 R, the paper's).
        ma_max, sc_min: the bounds Ma < ma_max, Sc > sc_min.
        viscosity_source: label stored in the result (default "formula" or "measured").
        calibration: the calibration run behind `viscosity`, stored in the result.

    Returns:
        A `ChannelDesign` (whether or not it satisfies the bounds; see its `admissible`).
    """
    re = _positive("reynolds", reynolds, allow_zero=True)
    radius = _positive("radius", radius)
    length = 10.0 * radius if length is None else _positive("length", length)
    lc = _positive("lc", lc)
    dt = _positive("dt", dt)
    rule = check_rule(rule)
    ma_max, sc_min = _bounds(ma_max, sc_min)
    tc = transport_coefficients(n, rule, kbt, m)
    with np.errstate(over="ignore"):
        nu_formula = float(tc.viscosity(lc, dt))
        diff = float(tc.self_diffusion(dt))
    if not (math.isfinite(nu_formula) and math.isfinite(diff)):
        raise ParameterError(
            f"invalid parameters lc = {lc!r}, dt = {dt!r}: the kinetic-theory viscosity and diffusion "
            "constant (paper eqs. 4-5) overflow; MPCD needs a mean free path dt (kBT/m)^1/2 of the order "
            "of the cell size lc")
    if viscosity is None:
        nu, nu_err = nu_formula, _positive("viscosity_error", viscosity_error, allow_zero=True)
        source = viscosity_source or "formula"
    else:
        nu = _positive("viscosity", viscosity)
        nu_err = _positive("viscosity_error", viscosity_error, allow_zero=True)
        source = viscosity_source or "measured"
    sc = nu / diff
    cs = sound_speed(tc.kbt, tc.m)
    u_max = re * nu / (2.0 * radius)
    ma = u_max / cs
    rel = nu_err / nu
    # Powers by multiplication: float ** raises OverflowError where * gives inf; both are refused
    # here with a message instead of an exception from deep inside.
    lc3 = lc * lc * lc
    r2 = radius * radius
    r3 = r2 * radius
    count = tc.n * math.pi * r2 * length / lc3 if lc3 > 0 else math.inf
    body_force = 2.0 * nu * nu * re / r3 if r3 > 0 else math.inf
    if not all(math.isfinite(x) and x > 0 for x in (lc3, r3, count)) or not math.isfinite(body_force):
        raise ParameterError(
            f"invalid parameters radius = {radius!r}, length = {length!r}, lc = {lc!r}: outside the range "
            "in which the channel's particle count and body force are finite numbers "
            "(radius³, lc³ and n π R² L / lc³ must lie within about 1e-300 … 1e300)")
    return ChannelDesign(
        reynolds=re, radius=radius, length=length, lc=lc, dt=dt, n=tc.n, m=tc.m, kbt=tc.kbt,
        rule=rule, viscosity=nu, viscosity_error=nu_err, viscosity_source=source,
        viscosity_formula=nu_formula, self_diffusion=diff, schmidt=sc,
        mean_free_path=dt * tc.thermal_velocity, sound_speed=cs, max_velocity=u_max,
        max_velocity_error=u_max * rel, mach=ma, mach_error=ma * rel,
        body_force=body_force, reynolds_error=2.0 * re * rel,
        density=tc.n * tc.m / lc3, particle_count=count,
        cost_per_viscous_time=count * r2 / (nu * dt), ma_max=ma_max, sc_min=sc_min,
        mach_ok=ma < ma_max, schmidt_ok=sc > sc_min, admissible=(ma < ma_max and sc > sc_min),
        calibration=calibration,
    )


# ----------------------------------------------------------------------------------------------
# choosing (lc, Δt)


def _divides(length: float, lc: float, tol: float = 1e-9) -> bool:
    q = length / lc
    return abs(q - round(q)) <= tol * max(1.0, q)


def default_cell_sizes(radius: float, length: Optional[float] = None, min_cells_per_radius: float = 20,
                       lc_step: float = 0.25) -> Tuple[float, ...]:
    """Candidate cell sizes: multiples of `lc_step` that divide R and L into whole cells and give at
    least `min_cells_per_radius` cells across R, largest first.

    Args:
        radius: channel radius R.
        length: channel length L (default 10 R).
        min_cells_per_radius: resolution bound R/lc ≥ this (20: the paper's smallest colloid,
            a = 0.2 R, spans ≥ 4 cells).
        lc_step: granularity of the cell size.

    Returns:
        Tuple of cell sizes (possibly empty).
    """
    radius = _positive("radius", radius)
    length = 10.0 * radius if length is None else _positive("length", length)
    min_cells = _positive("min_cells_per_radius", min_cells_per_radius)
    step = _positive("lc_step", lc_step)
    top = int(math.floor(radius / (min_cells * step) + 1e-9))
    if top > 10**6:
        raise ParameterError(
            f"invalid parameter radius = {radius!r}: at most {10**6 * min_cells * step:g} for cell sizes in "
            f"steps of lc_step = {step:g} (a channel this large has more than 10^6 candidate cell sizes and "
            "far more particles than the engine holds, 2^32)")
    sizes = []
    for j in range(top, 0, -1):
        lc = j * step
        if _divides(radius, lc) and _divides(length, lc):
            sizes.append(lc)
    return tuple(sizes)


ViscositySource = Union[str, Callable, Mapping]


def _viscosity_lookup(source: ViscositySource, rule: str, calibration_options: Optional[dict]):
    """A function (lc, dt, n, m, kbt) -> (ν, σ_ν, label, calibration or None), or None for the
    formula."""
    if isinstance(source, str):
        if source == "formula":
            return None
        if source == "calibrate":
            opts = dict(calibration_options or {})

            def run(lc, dt, n, m, kbt):
                from ._core import Params

                cal = calibrate_viscosity(Params(lc=lc, n=n, dt=dt, m=m, kbt=kbt), rule=rule, **opts)
                return cal.viscosity, cal.viscosity_error, "calibrated", cal

            return run
        raise ParameterError(f"invalid parameter viscosity = {source!r}: 'formula', 'calibrate', "
                             "a callable params -> nu or (nu, error), or a mapping {(lc, dt): nu}")
    if callable(source):
        def call(lc, dt, n, m, kbt):
            from ._core import Params

            nu, err = _viscosity_pair(source(Params(lc=lc, n=n, dt=dt, m=m, kbt=kbt)),
                                      f"viscosity(lc={lc}, dt={dt})")
            return nu, err, "measured", None

        return call
    if isinstance(source, Mapping):
        table = {}
        for key, value in source.items():
            try:
                klc, kdt = (float(x) for x in key)
            except (TypeError, ValueError):
                raise ParameterError(f"invalid parameter viscosity: key {key!r} is not (lc, dt)") from None
            table[(round(klc, 12), round(kdt, 12))] = _viscosity_pair(value, f"viscosity[{key!r}]")

        def look(lc, dt, n, m, kbt):
            hit = table.get((round(lc, 12), round(dt, 12)))
            if hit is None:
                return None
            return hit[0], hit[1], "measured", None

        return look
    raise ParameterError(f"invalid parameter viscosity = {source!r}: 'formula', 'calibrate', "
                         "a callable params -> nu or (nu, error), or a mapping {(lc, dt): nu}")


def design_channel(reynolds: float, radius: float = 25.0, n: float = 10.0, kbt: float = 1.0,
                   m: float = 1.0, rule: str = "at+a", *, length: Optional[float] = None,
                   dt_candidates: Sequence[float] = (0.1,),
                   lc_candidates: Optional[Sequence[float]] = None,
                   min_cells_per_radius: float = 20, lc_step: float = 0.25,
                   ma_max: float = MACH_MAX, sc_min: float = SCHMIDT_MIN,
                   viscosity: ViscositySource = "formula",
                   calibration_options: Optional[dict] = None,
                   calibration_slack: float = 0.15) -> ChannelDesign:
    """Admissible (lc, Δt) for a channel flow at Reynolds number Re, with g and u_max.

    Candidates and the rule that picks one are in the module docstring (cheapest admissible
    candidate in particle-steps per viscous time; the defaults reproduce the paper's Table 1
    choices).  Candidates are ranked by the formula ν; with a measured or calibrated ν they are
    then checked in that order and the first admissible one is returned (each calibration is run
    only when its candidate is reached).

    Args:
        reynolds: Re = 2 R u_max / ν (≥ 0).
        radius: channel radius R (default 25, the paper's).
        n, kbt, m: particles per cell, thermal energy, mass.
        rule: "at+a" (default) or "at-a".
        length: channel length L (default 10 R).
        dt_candidates: collision time steps to consider.
        lc_candidates: cell sizes to consider (default `default_cell_sizes`); each must divide R
            and L into whole cells.
        min_cells_per_radius, lc_step: passed to `default_cell_sizes`.
        ma_max, sc_min: the bounds Ma < ma_max, Sc > sc_min.
        viscosity: "formula" (paper eq. 4), "calibrate" (a `calibrate_viscosity` run per
            candidate tried), a callable ``f(params) -> nu`` or ``-> (nu, error)``, or a mapping
            ``{(lc, dt): nu or (nu, error)}`` (candidates missing from it are skipped).
        calibration_options: keyword arguments for `calibrate_viscosity` (seed, cells, …).
        calibration_slack: with "calibrate", candidates whose formula Ma exceeds ma_max, or whose
            formula Sc falls below sc_min, by more than this fraction are skipped without a run
            (the measured AT+a ν lies a few per cent from the formula, SPEC §2).

    Returns:
        The chosen `ChannelDesign`.

    Raises:
        ParameterError: bad input, or no candidate satisfies both bounds (the message says which
            bound fails, by how much, and what would help).
    """
    re = _positive("reynolds", reynolds, allow_zero=True)
    radius = _positive("radius", radius)
    length = 10.0 * radius if length is None else _positive("length", length)
    rule = check_rule(rule)
    tc = transport_coefficients(n, rule, kbt, m)
    ma_max, sc_min = _bounds(ma_max, sc_min)
    try:
        dts = tuple(_positive("dt_candidates", x) for x in dt_candidates)
    except TypeError:
        raise ParameterError(f"invalid parameter dt_candidates = {dt_candidates!r}: "
                             "a sequence of numbers > 0") from None
    if not dts:
        raise ParameterError("invalid parameter dt_candidates = (): at least one time step")
    if lc_candidates is None:
        lcs = default_cell_sizes(radius, length, min_cells_per_radius, lc_step)
        if not lcs:
            raise ParameterError(
                f"no candidate cell size for radius = {radius:g}, length = {length:g}: none of the "
                f"multiples of lc_step = {lc_step:g} up to R/{min_cells_per_radius:g} = "
                f"{radius / min_cells_per_radius:g} divides both R and L into whole cells; pass "
                "lc_candidates, a smaller lc_step or min_cells_per_radius, or an R and L that are "
                "multiples of lc_step")
    else:
        try:
            lcs = tuple(_positive("lc_candidates", x) for x in lc_candidates)
        except TypeError:
            raise ParameterError(f"invalid parameter lc_candidates = {lc_candidates!r}: "
                                 "a sequence of numbers > 0") from None
        if not lcs:
            raise ParameterError("invalid parameter lc_candidates = (): at least one cell size")
        for lc in lcs:
            if not (_divides(radius, lc) and _divides(length, lc)):
                raise ParameterError(
                    f"invalid parameter lc_candidates: lc = {lc:g} does not divide radius = "
                    f"{radius:g} and length = {length:g} into whole cells (R/lc = {radius / lc:g}, "
                    f"L/lc = {length / lc:g})")

    formula = [evaluate_parameters(re, radius, lc, dt, tc.n, tc.m, tc.kbt, rule, length=length,
                                   ma_max=ma_max, sc_min=sc_min) for lc in lcs for dt in dts]
    formula.sort(key=lambda d: d.cost_per_viscous_time)
    lookup = _viscosity_lookup(viscosity, rule, calibration_options)
    slack = _positive("calibration_slack", calibration_slack, allow_zero=True)
    tried = []
    for cand in formula:
        if viscosity == "calibrate" and (cand.mach > ma_max * (1 + slack)
                                         or cand.schmidt < sc_min * (1 - slack)):
            tried.append(cand)  # reported with its formula numbers
            continue
        if lookup is None:
            design = cand
        else:
            got = lookup(cand.lc, cand.dt, tc.n, tc.m, tc.kbt)
            if got is None:
                continue
            nu, err, label, cal = got
            design = evaluate_parameters(re, radius, cand.lc, cand.dt, tc.n, tc.m, tc.kbt, rule,
                                         viscosity=nu, viscosity_error=err, length=length,
                                         ma_max=ma_max, sc_min=sc_min, viscosity_source=label,
                                         calibration=cal)
        tried.append(design)
        if design.admissible:
            return design
    if not tried:
        raise ParameterError(
            f"invalid parameter viscosity: the mapping holds no entry for any candidate (lc, dt) "
            f"in {[(c.lc, c.dt) for c in formula]}")
    raise ParameterError(_no_admissible_message(re, radius, length, tc, tried, ma_max, sc_min))


def _no_admissible_message(re, radius, length, tc, tried, ma_max, sc_min) -> str:
    lines = [f"no admissible MPCD parameters for Re = {re:g}, R = {radius:g}, L = {length:g}, "
             f"n = {tc.n:g}, rule = {tc.rule} among lc in {sorted({d.lc for d in tried}, reverse=True)}"
             f", dt in {sorted({d.dt for d in tried})} (need Ma < {ma_max:g} and Sc > {sc_min:g}):"]
    for d in tried:
        fails = []
        if not d.mach_ok:
            fails.append(f"Ma = {d.mach:.3g} >= {ma_max:g}")
        if not d.schmidt_ok:
            fails.append(f"Sc = {d.schmidt:.3g} <= {sc_min:g}")
        lines.append(f"  lc = {d.lc:g}, dt = {d.dt:g} (nu = {d.viscosity:.4g}, {d.viscosity_source}): "
                     + "; ".join(fails))
    sc_pass = [d for d in tried if d.schmidt_ok]
    helps = []
    if sc_pass:
        best = min(sc_pass, key=lambda d: d.mach)
        helps.append(
            f"Ma fails for every candidate with Sc > {sc_min:g}; Ma = Re nu / (2 R c_s), so at "
            f"lc = {best.lc:g}, dt = {best.dt:g} it would hold for R > {radius * best.mach / ma_max:.4g} "
            f"or Re < {re * ma_max / best.mach:.4g}")
    else:
        best = max(tried, key=lambda d: d.schmidt)
        sc_bound = _RegionBounds(tc, re, radius, ma_max, sc_min)
        if math.isfinite(sc_bound.kappa):
            helps.append(
                f"Sc fails for every candidate (Sc = nu/D does not depend on Re or R): at lc = "
                f"{best.lc:g} it needs dt < {sc_bound.kappa * best.lc / tc.thermal_velocity:.4g} "
                "(Sc grows as lc^2/dt^2), or a larger n")
    corner = _RegionBounds(tc, re, radius, ma_max, sc_min)
    if corner.largest_cell_size > 0:
        helps.append(
            f"the admissible region for these Re, R, n extends up to lc = "
            f"{corner.largest_cell_size:.4g} (at dt = {corner.mean_free_path_at_largest / tc.thermal_velocity:.4g});"
            " smaller cells with a dt inside the window of admissible_region() work, at a higher"
            " cost; pass such lc_candidates / dt_candidates")
    return "\n".join(lines + ["what would help: " + "; ".join(helps)])


# ----------------------------------------------------------------------------------------------
# admissible region (Fig. 3)


class _RegionBounds:
    """Analytic boundaries of the admissible (lc, λ) region (module docstring)."""

    def __init__(self, tc: TransportCoefficients, reynolds, radius, ma_max, sc_min):
        self.tc = tc
        v_th = tc.thermal_velocity
        cs = math.sqrt(5.0 * tc.kbt / (3.0 * tc.m))
        # ν < ν_max  ⇔  α λ + β lc²/λ < w
        self.viscosity_max = math.inf if reynolds == 0 else 2.0 * radius * cs * ma_max / reynolds
        self.w = self.viscosity_max / v_th
        excess = tc.sigma * sc_min - tc.alpha
        self.kappa = math.sqrt(tc.beta / excess) if excess > 0 else math.inf

    def mach_interval(self, lc):
        """(λ₋, λ₊) of the Ma bound for each lc; NaN where no λ satisfies it."""
        lc = np.asarray(lc, dtype=float)
        a, b, w = self.tc.alpha, self.tc.beta, self.w
        if math.isinf(w):
            return np.zeros_like(lc), np.full_like(lc, np.inf)
        disc = w * w - 4.0 * a * b * lc * lc
        root = np.sqrt(np.where(disc >= 0, disc, np.nan))
        low = 2.0 * b * lc * lc / (w + root)  # = (w − root)/(2a), without cancellation
        high = (w + root) / (2.0 * a)
        return low, high

    def schmidt_max(self, lc):
        """Largest λ with Sc > sc_min for each lc (inf if unbounded)."""
        return self.kappa * np.asarray(lc, dtype=float)

    @property
    def largest_cell_size(self) -> float:
        a, b, w = self.tc.alpha, self.tc.beta, self.w
        if math.isinf(w):
            return math.inf
        if math.isinf(self.kappa):
            return w / (2.0 * math.sqrt(a * b))
        return w / (a * self.kappa + b / self.kappa)

    @property
    def mean_free_path_at_largest(self) -> float:
        a, b = self.tc.alpha, self.tc.beta
        if math.isinf(self.kappa):
            return self.largest_cell_size * math.sqrt(b / a)
        return self.kappa * self.largest_cell_size


@dataclass(frozen=True)
class AdmissibleRegion:
    """The (lc, λ) plane for given Re, R, n (paper Fig. 3).

    Arrays of shape (len(mean_free_path), len(lc)) — rows are λ, columns lc, as for
    ``matplotlib.contour(lc, mean_free_path, mach)``.

    Attributes:
        reynolds, radius, n, m, kbt, rule, ma_max, sc_min: inputs.
        lc: cell sizes (1-D); mean_free_path: λ values (1-D); dt: λ / (kBT/m)^½.
        viscosity, mach, schmidt: ν, Ma, Sc on the grid (formula ν).
        mach_ok, schmidt_ok, admissible: boolean masks Ma < ma_max, Sc > sc_min, both.
        lambda_mach_low, lambda_mach_high: per lc, the Ma bound holds for λ₋ < λ < λ₊ (NaN: nowhere).
        lambda_schmidt_max: per lc, the Sc bound holds for λ below it.
        largest_cell_size: the largest admissible lc (corner of the region) and
            mean_free_path_at_largest the λ there.
    """

    reynolds: float
    radius: float
    n: float
    m: float
    kbt: float
    rule: str
    ma_max: float
    sc_min: float
    lc: np.ndarray = field(repr=False)
    mean_free_path: np.ndarray = field(repr=False)
    dt: np.ndarray = field(repr=False)
    viscosity: np.ndarray = field(repr=False)
    mach: np.ndarray = field(repr=False)
    schmidt: np.ndarray = field(repr=False)
    mach_ok: np.ndarray = field(repr=False)
    schmidt_ok: np.ndarray = field(repr=False)
    admissible: np.ndarray = field(repr=False)
    lambda_mach_low: np.ndarray = field(repr=False)
    lambda_mach_high: np.ndarray = field(repr=False)
    lambda_schmidt_max: np.ndarray = field(repr=False)
    largest_cell_size: float = 0.0
    mean_free_path_at_largest: float = 0.0

    def contains(self, lc: float, mean_free_path: float) -> bool:
        """Whether (lc, λ) satisfies both bounds (evaluated exactly, not on the grid)."""
        tc = transport_coefficients(self.n, self.rule, self.kbt, self.m)
        dt = _positive("mean_free_path", mean_free_path) / tc.thermal_velocity
        d = evaluate_parameters(self.reynolds, self.radius, _positive("lc", lc), dt, self.n, self.m,
                                self.kbt, self.rule, ma_max=self.ma_max, sc_min=self.sc_min)
        return d.admissible

    def plot(self, ax=None, **kwargs):
        """Plot the region (see `plot_admissible_region`)."""
        return plot_admissible_region(self, ax=ax, **kwargs)


def admissible_region(reynolds: float, radius: float = 25.0, n: float = 10.0, kbt: float = 1.0,
                      m: float = 1.0, rule: str = "at+a", lc=None, mean_free_path=None,
                      ma_max: float = MACH_MAX, sc_min: float = SCHMIDT_MIN) -> AdmissibleRegion:
    """Ma, Sc and the admissible masks on an (lc, λ) grid (paper Fig. 3), with the analytic
    boundaries.

    Args:
        reynolds: Re (≥ 0).
        radius: channel radius R.
        n, kbt, m, rule: fluid parameters.
        lc: 1-D array of cell sizes (default 0.2 … 2.0, 181 values).
        mean_free_path: 1-D array of λ (default 0.01 … 0.5, 246 values).
        ma_max, sc_min: the bounds.

    Returns:
        An `AdmissibleRegion`.
    """
    re = _positive("reynolds", reynolds, allow_zero=True)
    radius = _positive("radius", radius)
    ma_max, sc_min = _bounds(ma_max, sc_min)
    tc = transport_coefficients(n, rule, kbt, m)
    lc_axis = np.linspace(0.2, 2.0, 181) if lc is None else _axis("lc", lc)
    lam_axis = np.linspace(0.01, 0.5, 246) if mean_free_path is None else _axis("mean_free_path", mean_free_path)
    v_th = tc.thermal_velocity
    dt_axis = lam_axis / v_th
    lc_grid, dt_grid = np.meshgrid(lc_axis, dt_axis)
    nu = tc.viscosity(lc_grid, dt_grid)
    mach = re * nu / (2.0 * radius) / sound_speed(tc.kbt, tc.m)
    sc = nu / tc.self_diffusion(dt_grid)
    mach_ok = mach < ma_max
    sc_ok = sc > sc_min
    bounds = _RegionBounds(tc, re, radius, ma_max, sc_min)
    low, high = bounds.mach_interval(lc_axis)
    return AdmissibleRegion(
        reynolds=re, radius=radius, n=tc.n, m=tc.m, kbt=tc.kbt, rule=tc.rule, ma_max=ma_max,
        sc_min=sc_min, lc=lc_axis, mean_free_path=lam_axis, dt=dt_axis, viscosity=nu, mach=mach,
        schmidt=sc, mach_ok=mach_ok, schmidt_ok=sc_ok, admissible=mach_ok & sc_ok,
        lambda_mach_low=low, lambda_mach_high=high, lambda_schmidt_max=bounds.schmidt_max(lc_axis),
        largest_cell_size=bounds.largest_cell_size,
        mean_free_path_at_largest=bounds.mean_free_path_at_largest,
    )


def _axis(name, values) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter {name} = {values!r}: a 1-D array of numbers > 0") from None
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ParameterError(f"invalid parameter {name}: a non-empty 1-D array of finite numbers > 0")
    return arr


def plot_admissible_region(region: AdmissibleRegion, ax=None, mach_levels=(0.1, 0.2, 0.4, 0.5),
                           schmidt_levels=(2, 10, 20), points: Optional[Mapping[str, Tuple[float, float]]] = None):
    """Draw Fig. 3: thin lines of constant Ma and Sc, the bounds as solid lines, the admissible region
    in grey. matplotlib is imported here, not at module import.

    Args:
        region: an `AdmissibleRegion`.
        ax: matplotlib axes (default: a new figure).
        mach_levels, schmidt_levels: extra iso-lines.
        points: optional labelled (lc, λ) points to mark, e.g. {"paper Re=40": (1.0, 0.1)}.

    Returns:
        The axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    ax.contourf(region.lc, region.mean_free_path, region.admissible.astype(float), levels=[0.5, 1.5],
                colors=["0.8"])
    cm = ax.contour(region.lc, region.mean_free_path, region.mach, levels=sorted(mach_levels),
                    colors="tab:blue", linewidths=0.6, linestyles="dashed")
    ax.clabel(cm, fmt="Ma=%.2g", fontsize=7)
    cs = ax.contour(region.lc, region.mean_free_path, region.schmidt, levels=sorted(schmidt_levels),
                    colors="tab:red", linewidths=0.6, linestyles="dashed")
    ax.clabel(cs, fmt="Sc=%g", fontsize=7)
    ax.contour(region.lc, region.mean_free_path, region.mach, levels=[region.ma_max], colors="tab:blue",
               linewidths=1.5)
    ax.contour(region.lc, region.mean_free_path, region.schmidt, levels=[region.sc_min], colors="tab:red",
               linewidths=1.5)
    for label, (x, y) in (points or {}).items():
        ax.plot([x], [y], "ko", ms=4)
        ax.annotate(label, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel(r"$l_c$")
    ax.set_ylabel(r"$\lambda$")
    ax.set_title(f"Re = {region.reynolds:g}, n = {region.n:g}, R = {region.radius:g}: "
                 f"Ma < {region.ma_max:g}, Sc > {region.sc_min:g}", fontsize=9)
    return ax


# ----------------------------------------------------------------------------------------------
# viscosity calibration (Kolmogorov flow)


@dataclass(frozen=True)
class ViscosityCalibration:
    """Kinematic viscosity measured from steady Kolmogorov flow.

    Attributes:
        viscosity: measured ν = F / (k² A); viscosity_error: its standard error (blocking).
        viscosity_formula: the kinetic-theory ν (paper eq. 4) of the same parameters.
        relative_deviation: ν / ν_formula − 1.
        amplitude, amplitude_error: the measured mode amplitude A and its error.
        force_amplitude: F; wavenumber: k = 2π / L_y.
        box: the periodic box; particle_count: N.
        steps: MPCD steps run (warm-up + sampling); samples: number of amplitude samples.
        cpu_seconds: process CPU time (all threads); wall_seconds: elapsed time.
        converged: whether the blocking analysis reached its plateau (if not, the error is a lower
            bound: run longer).
        blocking: the `mpcflow.stats.BlockingResult` of the amplitude series.
    """

    viscosity: float
    viscosity_error: float
    viscosity_formula: float
    relative_deviation: float
    amplitude: float
    amplitude_error: float
    force_amplitude: float
    wavenumber: float
    box: Tuple[float, float, float]
    particle_count: int
    steps: int
    samples: int
    cpu_seconds: float
    wall_seconds: float
    converged: bool
    blocking: object = field(repr=False, compare=False, default=None)


def calibrate_viscosity(params, rule: str = "at+a", seed: int = 1, *, cells=(6, 16, 6),
                        amplitude: float = 0.3, relaxation_times: float = 400.0,
                        warmup_relaxation_times: float = 5.0, sample_every: Optional[int] = None,
                        blocking_criterion: str = "lee",
                        threads: Optional[int] = None) -> ViscosityCalibration:
    """Measure ν of the MPCD fluid from steady Kolmogorov flow in a small periodic box.

    An acceleration F sin(k y) along x, k = 2π/L_y, drives the exact steady solution
    u_x = (F / (ν k²)) sin(k y) (its nonlinear term vanishes).  The amplitude A of the mode is
    sampled (Fluid.shear_mode) every `sample_every` steps over `relaxation_times` relaxation times
    τ = 1/(ν k²) after `warmup_relaxation_times` of warm-up, and ν = F / (k² A), with the error of A
    from a blocking analysis (relative error of ν = relative error of A).  F is chosen so that
    A ≈ `amplitude` (in units of (kBT/m)^½) with the formula ν.

    Cost and precision: the mode's fluctuations have variance 2 kBT/(m N) and relax in τ, so the
    relative error is about 2 (τ / T)^½ (kBT/(m N))^½ / A with N the particle count and T the
    sampling time; with the defaults (lc = 1.25, Δt = 0.1, n = 10: N = 5760, 400 τ ≈ 66 000 steps)
    it is 0.45 %, in ≈ 40 s on two cores.  Sampling faster than τ/16 adds nothing, hence the default
    `sample_every`.  The blocking analysis needs T ≈ 400 τ to reach its plateau reliably with the
    "lee" criterion (it warns otherwise): at 150 τ one run in six did not, at 200 τ 6 of 24 (12
    seeds in a 4 × 16 × 4 box, with each of two random-number generators), at 400 τ none of 12.  L_y = 16 cells keeps
    k lc ≈ 0.4 small enough for the hydrodynamic (k → 0) viscosity.  Measured with the defaults: AT+a at lc = 1.25, Δt = 0.1,
    n = 10 gives ν ≈ 0.59, about 5 % below the formula 0.624, independent of A in 0.15–0.45.

    Args:
        params: :class:`mpcflow.Params`.
        rule: "at+a" or "at-a".
        seed: random seed of the run.
        cells: box size in cells (x, y, z); the flow varies along y.
        amplitude: target mode amplitude A (keep the Mach number of the mode ≲ 0.3).
        relaxation_times: sampling length in units of τ = 1/(ν k²).
        warmup_relaxation_times: warm-up before sampling, in τ.
        sample_every: steps between samples (default: τ/16 in steps, at least 1).
        blocking_criterion: plateau criterion of `mpcflow.stats.blocking_analysis`.
        threads: worker threads (None: the engine's default).

    Returns:
        A `ViscosityCalibration`.
    """
    from ._core import Params
    from .fluid import Fluid

    if not isinstance(params, Params):
        raise ParameterError(f"invalid parameter params = {params!r}: an mpcflow.Params")
    rule = check_rule(rule)
    try:
        cells = tuple(int(c) for c in cells)
    except (TypeError, ValueError):
        raise ParameterError(f"invalid parameter cells = {cells!r}: three integers >= 1") from None
    if len(cells) != 3 or min(cells) < 1:
        raise ParameterError(f"invalid parameter cells = {cells!r}: three integers >= 1")
    amplitude = _positive("amplitude", amplitude)
    relaxation_times = _positive("relaxation_times", relaxation_times)
    warmup = _positive("warmup_relaxation_times", warmup_relaxation_times, allow_zero=True)
    if blocking_criterion not in ("lee", "jonsson"):
        raise ParameterError(f"invalid parameter blocking_criterion = {blocking_criterion!r}: "
                             "'lee' or 'jonsson'")
    lc, dt = params.lc, params.dt
    nu_formula = params.kinematic_viscosity(rule)
    box = tuple(c * lc for c in cells)
    k = 2.0 * math.pi / box[1]
    force = amplitude * nu_formula * k * k
    tau_steps = max(1, int(math.ceil(1.0 / (nu_formula * k * k) / dt)))
    if sample_every is None:
        sample_every = max(1, tau_steps // 16)
    if isinstance(sample_every, bool) or not isinstance(sample_every, numbers.Integral) or sample_every < 1:
        raise ParameterError(f"invalid parameter sample_every = {sample_every!r}: an integer >= 1")
    samples_wanted = int(math.ceil(relaxation_times * tau_steps / sample_every))
    if samples_wanted < 64:
        raise ParameterError(
            f"invalid parameter relaxation_times = {relaxation_times!r}: gives {samples_wanted} "
            f"samples at sample_every = {sample_every}; need >= 64 for the blocking analysis")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    fluid = Fluid.periodic_box(params, box=box, seed=seed, rule=rule, kolmogorov=(force, k),
                               threads=threads)
    warm_steps = int(math.ceil(warmup * tau_steps))
    fluid.step(warm_steps)
    series = np.empty(samples_wanted)
    for i in range(samples_wanted):
        fluid.step(sample_every)
        series[i] = fluid.shear_mode(k)[0]
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    block = blocking_analysis(series, criterion=blocking_criterion)
    a, a_err = block.mean, block.error
    if not a > 0:
        raise ParameterError(f"calibration failed: mode amplitude {a!r} <= 0; increase amplitude")
    nu = force / (k * k * a)
    return ViscosityCalibration(
        viscosity=nu, viscosity_error=nu * a_err / a, viscosity_formula=nu_formula,
        relative_deviation=nu / nu_formula - 1.0, amplitude=a, amplitude_error=a_err,
        force_amplitude=force, wavenumber=k, box=box, particle_count=fluid.particle_count,
        steps=warm_steps + samples_wanted * sample_every, samples=samples_wanted,
        cpu_seconds=cpu, wall_seconds=wall, converged=block.converged, blocking=block,
    )
