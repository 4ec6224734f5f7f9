"""Mapping MPCD results to physical (SI) units (SPEC §6, paper sect. 3.4).

Principle (dynamic similarity). The flow of the colloid is fixed by the dimensionless numbers
``Re = 2 R u_max / ν`` and ``a / R``; in the continuum limit the lift force then has the form
``f_lift = ρ ν² F(r / R; Re, a/R)`` (paper eq. 12 and Fig. 9, force scale ``ρ ν²``), with the same
dimensionless F in the MPCD simulation and in the physical channel. Matching the channel radius
``R_phys = R_mpcd · ℓ`` fixes one MPCD length unit to ``ℓ`` metres; matching ρ and ν fixes mass and
time. The conversion factors from MPCD units (length unit, mass m = 1 units, kBT_mpcd energy) to SI
are therefore

    length   ℓ = R_phys / R_mpcd                                   [m]
    mass     m₀ = (ρ_phys / ρ_mpcd) ℓ³                              [kg]       (ρ_mpcd = n m / lc³)
    time     τ₀ = (ν_mpcd / ν_phys) ℓ²                              [s]
    velocity ℓ / τ₀ = (ν_phys / ν_mpcd) / ℓ                         [m/s]
    force    m₀ ℓ / τ₀² = (ρ_phys ν_phys²) / (ρ_mpcd ν_mpcd²)       [N]        (independent of ℓ)
    energy   E₀ = force · ℓ = (ρ_phys ν_phys² ℓ) / (ρ_mpcd ν_mpcd²) [J]

so a lift force in units of ``ρν²`` is the same number in both systems, and a potential U (force ×
length) in units of ``ρ ν² ℓ`` likewise. The MPCD thermal energy ``kBT_mpcd`` (= 1 in SPEC units)
corresponds to ``kB T_mpcd_SI = kBT_mpcd E₀``; the paper's example (Table 1, Re = 40: n = 10,
lc = 1, ν = 0.42, so ρν² = 1.8; water ρ = 10³ kg/m³, ν = 10⁻⁶ m²/s, ρν² = 1 nN; ℓ = 1 µm, R = 25 µm)
gives ``E₀ = 1 nN µm / 1.8`` and ``T_mpcd_SI ≈ 4 × 10⁷ K``, about 10⁵ times room temperature.

Room temperature without new simulations: assuming the mean lift force does not depend on the
temperature (it is a mean hydrodynamic force; thermal noise only samples it), the Boltzmann
distribution at a physical temperature T follows from the *same* U(r) with the thermal energy
``kB T / E₀`` in MPCD energy units, i.e. ``kBT_mpcd · T / T_mpcd_SI``
(:meth:`PhysicalUnits.thermal_energy_mpcd`, :func:`room_temperature_distribution`). A probability
density per unit area converts as ``P_SI = P_mpcd / ℓ²``.

Inputs are SI numbers (kg/m³, m²/s, m, K) on the physical side and MPCD numbers on the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import constants

from .checks import positive as _positive
from .boltzmann import BoltzmannDistribution, LiftForceTable, boltzmann_distribution

__all__ = [
    "BOLTZMANN_CONSTANT",
    "WATER_DENSITY",
    "WATER_KINEMATIC_VISCOSITY",
    "ROOM_TEMPERATURE",
    "mpcd_density",
    "PhysicalUnits",
    "room_temperature_distribution",
]

BOLTZMANN_CONSTANT = constants.k  # J/K (exact in the 2019 SI)
WATER_DENSITY = 1.0e3  # kg/m³, the paper's value
WATER_KINEMATIC_VISCOSITY = 1.0e-6  # m²/s, the paper's value (water at about 20 °C)
ROOM_TEMPERATURE = 293.15  # K (20 °C, consistent with ν = 1.0e-6 m²/s of water)


def mpcd_density(n: float, lc: float, m: float = 1.0) -> float:
    """MPCD mass density ``ρ = n m / lc³`` (SPEC §1).

    Args:
        n: mean number of fluid particles per collision cell (> 0).
        lc: collision cell size in MPCD length units (> 0).
        m: fluid particle mass (> 0, default 1).

    Returns:
        ρ in MPCD units.
    """
    return _positive("n", n) * _positive("m", m) / _positive("lc", lc) ** 3


@dataclass(frozen=True)
class PhysicalUnits:
    """Conversion of MPCD quantities to SI by matching R, ρ and ν (see the module docstring).

    Args:
        rho_mpcd: MPCD fluid density ``n m / lc³`` (:func:`mpcd_density`).
        nu_mpcd: MPCD kinematic viscosity (measured, or from the Noguchi–Gompper formula).
        channel_radius_mpcd: channel radius R in MPCD length units.
        channel_radius_si: physical channel radius [m].
        rho_si: physical fluid density [kg/m³] (default water, 10³).
        nu_si: physical kinematic viscosity [m²/s] (default water, 10⁻⁶).
        kBT_mpcd: thermal energy of the simulation in MPCD units (default 1).

    Raises:
        ValueError: if any argument is not a positive finite number.
    """

    rho_mpcd: float
    nu_mpcd: float
    channel_radius_mpcd: float
    channel_radius_si: float
    rho_si: float = WATER_DENSITY
    nu_si: float = WATER_KINEMATIC_VISCOSITY
    kBT_mpcd: float = 1.0

    def __post_init__(self):
        for name in ("rho_mpcd", "nu_mpcd", "channel_radius_mpcd", "channel_radius_si", "rho_si",
                     "nu_si", "kBT_mpcd"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    # -- conversion factors (SI value of one MPCD unit) ---------------------------------------------

    @property
    def length(self) -> float:
        """One MPCD length unit in metres, ``ℓ = R_SI / R_mpcd``."""
        return self.channel_radius_si / self.channel_radius_mpcd

    @property
    def mass(self) -> float:
        """One MPCD mass unit in kg, ``(ρ_SI / ρ_mpcd) ℓ³``."""
        return self.rho_si / self.rho_mpcd * self.length**3

    @property
    def time(self) -> float:
        """One MPCD time unit in s, ``(ν_mpcd / ν_SI) ℓ²``."""
        return self.nu_mpcd / self.nu_si * self.length**2

    @property
    def velocity(self) -> float:
        """One MPCD velocity unit in m/s."""
        return self.length / self.time

    @property
    def force(self) -> float:
        """One MPCD force unit in N, ``ρ_SI ν_SI² / (ρ_mpcd ν_mpcd²)`` (independent of ℓ)."""
        return self.mass * self.length / self.time**2

    @property
    def energy(self) -> float:
        """One MPCD energy unit in J, ``ρ_SI ν_SI² ℓ / (ρ_mpcd ν_mpcd²)``."""
        return self.force * self.length

    @property
    def force_scale_si(self) -> float:
        """Physical force scale ``ρ ν²`` [N] (1 nN for water)."""
        return self.rho_si * self.nu_si**2

    @property
    def force_scale_mpcd(self) -> float:
        """MPCD force scale ``ρ ν²`` (1.8 for the paper's Re = 40 parameters)."""
        return self.rho_mpcd * self.nu_mpcd**2

    # -- temperature -------------------------------------------------------------------------------

    @property
    def mpcd_temperature_si(self) -> float:
        """Temperature [K] the simulation corresponds to, ``kBT_mpcd E₀ / kB``."""
        return self.kBT_mpcd * self.energy / BOLTZMANN_CONSTANT

    def temperature_ratio(self, temperature_si: float = ROOM_TEMPERATURE) -> float:
        """``T_mpcd_SI / T``: how much hotter the simulation is than the physical system."""
        return self.mpcd_temperature_si / _positive("temperature_si", temperature_si)

    def thermal_energy_mpcd(self, temperature_si: float = ROOM_TEMPERATURE) -> float:
        """``kB T`` of a physical temperature T [K] in MPCD energy units, ``kB T / E₀``."""
        return BOLTZMANN_CONSTANT * _positive("temperature_si", temperature_si) / self.energy

    # -- conversions -------------------------------------------------------------------------------

    _DIMENSIONS = (
        "length", "mass", "time", "velocity", "force", "energy", "area_density", "friction",
        "diffusion", "kinematic_viscosity", "density",
    )

    def factor(self, dimension: str) -> float:
        """SI value of one MPCD unit of ``dimension`` (see :meth:`to_si` for the names)."""
        length, mass, time = self.length, self.mass, self.time
        factors = {
            "length": length,
            "mass": mass,
            "time": time,
            "velocity": length / time,
            "force": mass * length / time**2,
            "energy": mass * length**2 / time**2,
            "area_density": 1.0 / length**2,
            "friction": mass / time,
            "diffusion": length**2 / time,
            "kinematic_viscosity": length**2 / time,
            "density": mass / length**3,
        }
        if dimension not in factors:
            raise ValueError(f"dimension must be one of {sorted(factors)}, got {dimension!r}")
        return factors[dimension]

    def to_si(self, value, dimension: str):
        """Convert an MPCD quantity to SI.

        Args:
            value: number or array in MPCD units.
            dimension: one of ``"length"``, ``"mass"``, ``"time"``, ``"velocity"``, ``"force"``,
                ``"energy"``, ``"area_density"`` (1/length², e.g. P(r)), ``"friction"``
                (mass/time), ``"diffusion"`` (length²/time), ``"kinematic_viscosity"``
                (length²/time), ``"density"`` (mass/length³).

        Returns:
            The value in SI units (float for scalar input, array otherwise).
        """
        factor = self.factor(dimension)
        return np.asarray(value, dtype=float) * factor if np.ndim(value) else float(value) * factor

    def from_si(self, value, dimension: str):
        """Convert an SI quantity to MPCD units (inverse of :meth:`to_si`)."""
        factor = self.factor(dimension)
        return np.asarray(value, dtype=float) / factor if np.ndim(value) else float(value) / factor


def room_temperature_distribution(
    table: LiftForceTable,
    units: PhysicalUnits,
    r_wall: float,
    temperature_si: float = ROOM_TEMPERATURE,
    method: str = "linear",
) -> BoltzmannDistribution:
    """Boltzmann P(r) at a physical temperature from the lift force measured at the MPCD temperature.

    Uses the same U(r) (MPCD units) with ``kBT = units.thermal_energy_mpcd(T)``; no new simulation.
    Radii and P stay in MPCD units; convert with ``units.to_si(r, "length")`` and
    ``units.to_si(P, "area_density")``.

    Args:
        table: lift force in MPCD units.
        units: the unit mapping.
        r_wall: accessible radius ``R - a`` in MPCD length units.
        temperature_si: physical temperature [K] (default 293.15 K).
        method: force interpolation (see :mod:`mpcflow.boltzmann`).

    Returns:
        The distribution at the physical temperature (nearly delta-like for the paper's parameters).
    """
    if not isinstance(units, PhysicalUnits):
        raise ValueError(f"units must be a PhysicalUnits, got {type(units).__name__}")
    return boltzmann_distribution(table, units.thermal_energy_mpcd(temperature_si), r_wall, method)
