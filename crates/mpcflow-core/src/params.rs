//! MPCD parameters (SPEC §2) as a validated value type, and the quantities derived from them.
//!
//! Units: MPCD units (lengths in the unit of the simulation box, masses in units of m, energies in
//! units of kBT unless kBT is set otherwise). Derived quantities are methods, never stored.
//!
//! Transport coefficients follow the kinetic theory of Noguchi & Gompper, Phys. Rev. E 78, 016706
//! (2008) ("Transport coefficients of off-lattice mesoscale-hydrodynamics simulation techniques"),
//! as used in the paper's eqs. (4)–(5):
//!
//!   ν = (kBT Δt / m) (1/c(n) − 1/2) + (lc² / (24 Δt)) d(n)      (MPC-AT+a)
//!   ν = (kBT Δt / m) (1/c(n) − 1/2) + (lc² / (12 Δt)) d(n)      (MPC-AT−a)
//!   D = (kBT Δt / m) (1/s(n) − 1/2)
//!
//! where 1 − c and 1 − s are the fractions of the stress and of a particle's velocity that survive
//! one collision, averaged over the Poisson distribution of the particle number in a cell. The
//! closed forms used here were derived for this code along the lines of that paper (the text of its
//! eqs. (35), (36) was not available here); they reproduce the paper's values at n = 10
//! (c = 0.87, s = 0.80, d = 0.86) and its Table 1. The derivation, per cell of N particles whose
//! velocities are projected onto the 3 translations and 3 rigid rotations (AT+a) or the 3
//! translations only (AT−a):
//!
//! * s (self-diffusion): a tagged particle keeps the fraction 1/N of its velocity through u_c and,
//!   with +a, another (rank Θ)/(3N) through the rotation; rank Θ = 3 for N ≥ 3, 2 for N = 2
//!   (pseudo-inverse), 0 for N = 1 (the cell is left unchanged). Averaged over N − 1 ~ Poisson(n):
//!   AT−a: 1 − s = (1 − e⁻ⁿ)/n;  AT+a: 1 − s = (2 − e⁻ⁿ(2 + n + n²/6))/n.
//! * c (kinetic viscosity): the stress Σ v_x v_y of a cell keeps 1/N through u_c and, with +a, a
//!   further ρ_N/N through the rotation. For an isotropic cloud of particles ρ_N = 1/4 (N ≥ 3); for
//!   N = 2 with isotropic orientation ρ_2 = 7/15; ρ_1 = 0. Averaged over the cell occupation:
//!   AT−a: 1 − c = (1 − e⁻ⁿ)/n;  AT+a: 1 − c = (5/4 − e⁻ⁿ(5/4 + n/4 − 13n²/120))/n.
//!   The isotropic-cloud value of ρ_N is an approximation (small cells are anisotropic).
//! * d (collisional viscosity): AT+a: d = 1 − (7/5 − e⁻ⁿ(7/5 + 2n/5 + n²/30))/n, the paper's eq. (4)
//!   abbreviation with the sign of the e⁻ⁿ term that a Poisson average gives (the paper's printed
//!   "+" is a typesetting artefact; at n = 10 the term is 4e-4 either way);
//!   AT−a: d = (n − 1 + e⁻ⁿ)/n.
//!
//! All of these neglect correlations between collisions; measured MPC-AT+a viscosities lie a few
//! percent below them at Δt = 0.1 (SPEC §2), so the channel design measures ν instead of trusting it.

use crate::error::{invalid, Result};

/// Collision rule of the Andersen-thermostat MPCD (SPEC §2, paper eqs. (2)–(3)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CollisionRule {
    /// MPC-AT+a: the Andersen thermostat with the angular-momentum correction.
    AtPlusA,
    /// MPC-AT−a: the Andersen thermostat without it (conserves linear momentum only).
    AtMinusA,
}

impl CollisionRule {
    /// Parse "at+a" / "at-a" (case-insensitive): the spellings of `mpcflow.rules.RULES`, no others,
    /// so that the engine and the package take the same names.
    pub fn parse(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "at+a" => Ok(Self::AtPlusA),
            "at-a" => Ok(Self::AtMinusA),
            _ => Err(invalid("rule", s, "one of \"at+a\", \"at-a\"")),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::AtPlusA => "at+a",
            Self::AtMinusA => "at-a",
        }
    }
}

/// The MPCD parameters: cell size `lc`, mean number of particles per cell `n`, collision time step
/// `dt`, particle mass `m` and thermal energy `kbt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    pub lc: f64,
    pub n: f64,
    pub dt: f64,
    pub m: f64,
    pub kbt: f64,
}

impl Default for Params {
    /// The paper's Table 1 fluid at Re ≤ 30: lc = 1.25, n = 10, Δt = 0.1, m = kBT = 1.
    fn default() -> Self {
        Self {
            lc: 1.25,
            n: 10.0,
            dt: 0.1,
            m: 1.0,
            kbt: 1.0,
        }
    }
}

fn positive_finite(name: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, v, "a finite number > 0"))
    }
}

impl Params {
    /// Validated constructor.
    pub fn new(lc: f64, n: f64, dt: f64, m: f64, kbt: f64) -> Result<Self> {
        let p = Self { lc, n, dt, m, kbt };
        p.validate()?;
        Ok(p)
    }

    pub fn validate(&self) -> Result<()> {
        positive_finite("lc", self.lc)?;
        positive_finite("dt", self.dt)?;
        positive_finite("m", self.m)?;
        positive_finite("kbt", self.kbt)?;
        if !(self.n.is_finite() && self.n >= 1.0 && self.n <= 1000.0) {
            return Err(invalid("n", self.n, "mean particles per cell in [1, 1000]"));
        }
        Ok(())
    }

    /// Mass density ρ = n m / lc³.
    pub fn density(&self) -> f64 {
        self.n * self.m / self.lc.powi(3)
    }
    /// Mean free path λ = Δt (kBT/m)^½.
    pub fn mean_free_path(&self) -> f64 {
        self.dt * (self.kbt / self.m).sqrt()
    }
    /// Speed of sound of the ideal MPCD gas, c_s = (5 kBT / (3 m))^½.
    pub fn sound_speed(&self) -> f64 {
        (5.0 * self.kbt / (3.0 * self.m)).sqrt()
    }
    /// Kinematic viscosity ν from kinetic theory (module docs).
    pub fn kinematic_viscosity(&self, rule: CollisionRule) -> f64 {
        let kin = self.kbt * self.dt / self.m * (1.0 / stress_decay_c(self.n, rule) - 0.5);
        let col_prefactor = match rule {
            CollisionRule::AtPlusA => 24.0,
            CollisionRule::AtMinusA => 12.0,
        };
        kin + self.lc * self.lc / (col_prefactor * self.dt) * collisional_d(self.n, rule)
    }
    /// Dynamic viscosity η = ρ ν.
    pub fn dynamic_viscosity(&self, rule: CollisionRule) -> f64 {
        self.density() * self.kinematic_viscosity(rule)
    }
    /// Self-diffusion constant D (module docs).
    pub fn self_diffusion(&self, rule: CollisionRule) -> f64 {
        self.kbt * self.dt / self.m * (1.0 / velocity_decay_s(self.n, rule) - 0.5)
    }
    /// Schmidt number Sc = ν / D.
    pub fn schmidt(&self, rule: CollisionRule) -> f64 {
        self.kinematic_viscosity(rule) / self.self_diffusion(rule)
    }
}

/// c(n): one minus the fraction of the stress that survives a collision (module docs).
pub fn stress_decay_c(n: f64, rule: CollisionRule) -> f64 {
    let e = (-n).exp();
    match rule {
        CollisionRule::AtMinusA => 1.0 - (1.0 - e) / n,
        CollisionRule::AtPlusA => 1.0 - (1.25 - e * (1.25 + 0.25 * n - 13.0 * n * n / 120.0)) / n,
    }
}

/// s(n): one minus the fraction of a particle's velocity that survives a collision (module docs).
pub fn velocity_decay_s(n: f64, rule: CollisionRule) -> f64 {
    let e = (-n).exp();
    match rule {
        CollisionRule::AtMinusA => 1.0 - (1.0 - e) / n,
        CollisionRule::AtPlusA => 1.0 - (2.0 - e * (2.0 + n + n * n / 6.0)) / n,
    }
}

/// d(n): the occupation factor of the collisional viscosity (module docs).
pub fn collisional_d(n: f64, rule: CollisionRule) -> f64 {
    let e = (-n).exp();
    match rule {
        CollisionRule::AtMinusA => (n - 1.0 + e) / n,
        CollisionRule::AtPlusA => 1.0 - (1.4 - e * (1.4 + 0.4 * n + n * n / 30.0)) / n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_parser_takes_the_packages_two_spellings_only() {
        assert_eq!(
            CollisionRule::parse("AT+a").unwrap(),
            CollisionRule::AtPlusA
        );
        assert_eq!(
            CollisionRule::parse("at-a").unwrap(),
            CollisionRule::AtMinusA
        );
        for other in ["atpa", "atma", "mpc-at+a", "at+", ""] {
            let e = CollisionRule::parse(other).unwrap_err().to_string();
            assert!(e.contains("rule") && e.contains("at+a"), "{other}: {e}");
        }
    }

    #[test]
    fn paper_values_at_n10() {
        // The paper (below eq. (5)): d = 0.86, s = 0.80, c = 0.87 at n = 10.
        let r = CollisionRule::AtPlusA;
        assert!((collisional_d(10.0, r) - 0.86).abs() < 0.005);
        assert!((velocity_decay_s(10.0, r) - 0.80).abs() < 0.005);
        assert!((stress_decay_c(10.0, r) - 0.87).abs() < 0.0051);
    }

    #[test]
    fn table1_viscosity_and_schmidt() {
        let r = CollisionRule::AtPlusA;
        let p = Params::new(1.25, 10.0, 0.1, 1.0, 1.0).unwrap();
        assert_eq!(format!("{:.2}", p.kinematic_viscosity(r)), "0.62");
        assert_eq!(format!("{:.1}", p.schmidt(r)), "8.3");
        let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
        assert_eq!(format!("{:.2}", p.kinematic_viscosity(r)), "0.42");
        assert_eq!(format!("{:.1}", p.schmidt(r)), "5.6");
    }

    #[test]
    fn single_particle_cells_do_not_relax() {
        // n → small: almost every cell has one particle, nothing relaxes: c, s, d → 0 as n → 0.
        for r in [CollisionRule::AtPlusA, CollisionRule::AtMinusA] {
            assert!(stress_decay_c(1e-4, r).abs() < 1e-3);
            assert!(velocity_decay_s(1e-4, r).abs() < 1e-3);
            assert!(collisional_d(1e-4, r).abs() < 1e-3);
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = Params::new(-1.0, 10.0, 0.1, 1.0, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lc") && e.contains("-1"), "{e}");
        let e = Params::new(1.0, 0.5, 0.1, 1.0, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("n ="), "{e}");
        assert!(Params::new(1.0, 10.0, f64::NAN, 1.0, 1.0).is_err());
    }
}
