//! The rigid spherical colloid (SPEC §1, §4): radius a, mass M = (4/3)π a³ ρ, moment of inertia
//! I = (2/5) M a², centre X, velocity V, angular velocity ω; every point of its surface moves with
//! v_loc(r) = V + ω × (r − X).
//!
//! Coupling to the fluid:
//! * streaming: a fluid particle whose path (relative to the moving sphere) meets the surface is
//!   bounced back at the exact contact point and time: its velocity relative to the surface point
//!   is reversed counting the sphere's recoil, which for M → ∞ is the paper's v' = 2 v_loc − v and
//!   for finite M conserves energy ([`sphere_contact_time`], [`bounce_off_sphere`]); the momentum
//!   and angular momentum it loses go to the sphere;
//! * collision: ghost particles fill the part of each cell that lies inside the sphere (density n,
//!   Gaussian velocities about the surface velocity of the sphere's midpoint motion over the
//!   collision); their change of momentum and angular momentum goes to the sphere
//!   (`colloid_collide`).
//!
//! Within one step the sphere and the fluid particles that can reach it move together, event by
//! event in time order (`colloid_stream`); between events the centre moves ballistically,
//! X(t) = X(t_e) + V(t_e)(t − t_e) + ½ A (t − t_e)² (A: acceleration by the external force). No
//! fluid particle is left inside the sphere, and each event conserves momentum, angular momentum
//! about any fixed point and kinetic energy exactly. Together with the midpoint ghosts this gives
//! equipartition for a free sphere, ⟨M V²/2⟩ = ⟨I ω²/2⟩ = (3/2) kBT (validated).
//!
//! Colloid–wall contact (channel): the centre is confined to r⊥ ≤ R − a. When it reaches that circle
//! within a step, its radial velocity is reversed there (specular reflection, momentum 2 M V_r to
//! the wall; an event of the streaming). A sphere that would cross its whole room in one step is an
//! error (far beyond the stable time step).

#[cfg(test)]
use crate::cell::CellScratch;
use crate::error::{invalid, Result};
use crate::geometry::Wall;
use crate::rng::{CounterRng, Stream};

/// How the sphere may move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColloidMode {
    /// Free in 3-D: position and rotation follow the impulses.
    Free,
    /// Radial and azimuthal motion removed (about the channel axis, or in x and y in a box): free
    /// along z and in rotation; the removed momentum is the lift (radial) force.
    Constrained,
    /// Neither moves nor rotates: all impulses are recorded (drag).
    Fixed,
}

impl ColloidMode {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "free" => Ok(Self::Free),
            "constrained" => Ok(Self::Constrained),
            "fixed" => Ok(Self::Fixed),
            _ => Err(invalid(
                "mode",
                s,
                "one of \"free\", \"constrained\", \"fixed\"",
            )),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Constrained => "constrained",
            Self::Fixed => "fixed",
        }
    }
}

/// State of the sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Colloid {
    pub radius: f64,
    pub mass: f64,
    pub inertia: f64,
    pub mode: ColloidMode,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    /// External force on the sphere (e.g. M g for neutral buoyancy, or an axial force).
    pub force: [f64; 3],
}

impl Colloid {
    /// A sphere of radius `radius` of the fluid's mass density `density` (M = 4/3 π a³ ρ).
    pub fn new(radius: f64, density: f64, mode: ColloidMode, position: [f64; 3]) -> Result<Self> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(invalid("colloid radius", radius, "a finite number > 0"));
        }
        if position.iter().any(|x| !x.is_finite()) {
            return Err(invalid(
                "colloid position",
                format!("{position:?}"),
                "three finite numbers",
            ));
        }
        let mass = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * density;
        // a³ underflows below a ~ 1e-103 (the inertia a⁵ below 1e-62): the sphere would be
        // massless, its equations of motion 0/0.
        let inertia = 0.4 * mass * radius * radius;
        if !(inertia > 0.0 && inertia.is_finite()) {
            return Err(invalid(
                "colloid radius",
                radius,
                format!(
                    "large enough for a mass and moment of inertia > 0 (M = {mass}, I = {inertia})"
                ),
            ));
        }
        Ok(Self {
            radius,
            mass,
            inertia,
            mode,
            position,
            velocity: [0.0; 3],
            omega: [0.0; 3],
            force: [0.0; 3],
        })
    }

    /// Acceleration by the external force, restricted to the directions the mode lets move.
    #[inline(always)]
    pub fn acceleration(&self) -> [f64; 3] {
        match self.mode {
            ColloidMode::Free => self.force.map(|f| f / self.mass),
            ColloidMode::Constrained => [0.0, 0.0, self.force[2] / self.mass],
            ColloidMode::Fixed => [0.0; 3],
        }
    }

    /// Centre and velocity at time `t` into the step (ballistic path, module docs).
    #[inline(always)]
    pub fn path(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let a = self.acceleration();
        let x = [0, 1, 2].map(|k| self.position[k] + self.velocity[k] * t + 0.5 * a[k] * t * t);
        let v = [0, 1, 2].map(|k| self.velocity[k] + a[k] * t);
        (x, v)
    }
}

impl Colloid {
    /// Take an impulse from the fluid: V += ΔP/M, ω += ΔL/I, restricted to the motions the mode
    /// allows (constrained: along z and rotation; fixed: none).
    #[inline]
    pub fn receive(&mut self, imp: &Impulse) {
        match self.mode {
            ColloidMode::Fixed => {}
            ColloidMode::Free | ColloidMode::Constrained => {
                let free = if self.mode == ColloidMode::Free {
                    [true; 3]
                } else {
                    [false, false, true]
                };
                for k in 0..3 {
                    if free[k] {
                        self.velocity[k] += imp.momentum[k] / self.mass;
                    }
                    self.omega[k] += imp.angular[k] / self.inertia;
                }
            }
        }
    }
}

/// The sphere's surface as a [`Wall`] of the fluid at one instant: the fluid is outside the ball
/// |p − centre| ≤ a, the surface moves with V + ω × (p − centre). Points are given in a frame where
/// the periodic image nearest to the centre has been chosen (offsets from the centre when
/// `centre` = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereSurface {
    pub centre: [f64; 3],
    pub radius: f64,
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
}

impl Wall for SphereSurface {
    #[inline(always)]
    fn is_outside(&self, p: [f64; 3]) -> bool {
        let d = sub3(p, self.centre);
        dot(d, d) < self.radius * self.radius
    }
    /// Contact time of the straight path p + v t with the sphere at rest.
    #[inline]
    fn exit_time(&self, p: [f64; 3], v: [f64; 3]) -> Option<f64> {
        sphere_contact_time(
            sub3(p, self.centre),
            v,
            [0.0; 3],
            self.radius,
            f64::INFINITY,
        )
    }
    /// Unit normal pointing out of the fluid, i.e. into the sphere.
    #[inline]
    fn normal(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub3(p, self.centre);
        let r = dot(d, d).sqrt();
        if r == 0.0 {
            return [-1.0, 0.0, 0.0];
        }
        d.map(|x| -x / r)
    }
    #[inline(always)]
    fn surface_velocity(&self, p: [f64; 3]) -> [f64; 3] {
        add(self.velocity, cross(self.omega, sub3(p, self.centre)))
    }
    /// A point inside the ball is moved radially onto the surface (nudged into the fluid by a
    /// relative 1e-12); others stay.
    #[inline]
    fn project_inside(&self, p: [f64; 3]) -> [f64; 3] {
        if self.is_outside(p) {
            self.surface_point(p)
        } else {
            p
        }
    }
    #[inline]
    fn surface_point(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub3(p, self.centre);
        let r = dot(d, d).sqrt();
        let target = self.radius * (1.0 + 1e-12);
        if r == 0.0 {
            return add(self.centre, [target, 0.0, 0.0]);
        }
        add(self.centre, d.map(|x| x * target / r))
    }
}

impl Colloid {
    /// The surface at centre `centre` when the centre moves with `velocity`.
    #[inline(always)]
    pub fn surface(&self, centre: [f64; 3], velocity: [f64; 3]) -> SphereSurface {
        SphereSurface {
            centre,
            radius: self.radius,
            velocity,
            omega: self.omega,
        }
    }
}

#[inline(always)]
fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline(always)]
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[cfg(test)]
#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// First time τ in (0, horizon] at which a particle at offset `d0` from the centre, moving with
/// relative velocity `w` and relative acceleration `b`, reaches the sphere of radius `a` from
/// outside: |d0 + w τ + ½ b τ²| = a. The straight-path root is refined by Newton steps on the exact
/// quadratic path (b is the difference of the fluid drive and the sphere's acceleration, ≲ 1e-3).
#[inline]
pub fn sphere_contact_time(
    d0: [f64; 3],
    w: [f64; 3],
    b: [f64; 3],
    a: f64,
    horizon: f64,
) -> Option<f64> {
    let ww = dot(w, w);
    let dw = dot(d0, w);
    let c = dot(d0, d0) - a * a;
    if ww == 0.0 {
        return None;
    }
    let mut tau = if c <= 0.0 {
        // Already on or inside the surface (rounding): contact now if approaching.
        if dw < 0.0 {
            0.0
        } else {
            return None;
        }
    } else {
        if dw >= 0.0 && dot(b, b) == 0.0 {
            return None;
        }
        let disc = dw * dw - ww * c;
        if disc < 0.0 {
            return None;
        }
        // Entry root (−dw − √disc)/ww written without cancellation: c / (−dw + √disc).
        let denom = -dw + disc.sqrt();
        if denom <= 0.0 {
            return None;
        }
        c / denom
    };
    if tau > horizon * 1.01 + 1e-12 {
        return None;
    }
    if dot(b, b) > 0.0 && tau > 0.0 {
        for _ in 0..3 {
            let d = [0, 1, 2].map(|k| d0[k] + w[k] * tau + 0.5 * b[k] * tau * tau);
            let v = [0, 1, 2].map(|k| w[k] + b[k] * tau);
            let f = dot(d, d) - a * a;
            let fp = 2.0 * dot(d, v);
            if fp == 0.0 {
                break;
            }
            tau = (tau - f / fp).max(0.0);
        }
        // Newton converges while the bend ½|b|τ² is small against the approach; on a grazing or
        // strongly bent flight it can wander, even to τ = 0 far from the sphere. No contact can
        // come before the straight flight enters the sphere widened by the most the flight bends,
        // ½|b| horizon² (the streaming's event queue relies on that bound).
        let widened = a + 0.5 * dot(b, b).sqrt() * horizon * horizon;
        let earliest = straight_entry_time(d0, w, widened, f64::INFINITY).unwrap_or(0.0);
        tau = tau.max(earliest);
    }
    (tau <= horizon).then_some(tau)
}

/// First s ∈ [0, horizon] at which d + w s is within `reach` of the origin (0 if it starts
/// there), or None.
#[inline(always)]
pub(crate) fn straight_entry_time(
    d: [f64; 3],
    w: [f64; 3],
    reach: f64,
    horizon: f64,
) -> Option<f64> {
    let c = dot(d, d) - reach * reach;
    if c <= 0.0 {
        return Some(0.0);
    }
    let dw = dot(d, w);
    if dw >= 0.0 {
        // Outside and not approaching: a straight flight only moves away.
        return None;
    }
    let disc = dw * dw - dot(w, w) * c;
    if disc < 0.0 {
        return None;
    }
    let s = c / (-dw + disc.sqrt());
    // A relative 1e-9 over the horizon: the rounding of the caller's times.
    (s <= horizon * (1.0 + 1e-9) + 1e-12).then_some(s)
}

/// Momentum and angular momentum (about the sphere's centre) given to the sphere by one bounce.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Impulse {
    pub momentum: [f64; 3],
    pub angular: [f64; 3],
}

impl Impulse {
    pub fn add(&mut self, o: &Impulse) {
        for k in 0..3 {
            self.momentum[k] += o.momentum[k];
            self.angular[k] += o.angular[k];
        }
    }
}

/// Bounce a fluid particle of mass `m` and velocity `v` at offset `d` (|d| = a) from the centre,
/// whose velocity is `vc`. Returns the new velocity and the impulse on the sphere.
///
/// No-slip bounce-back: the velocity of the particle relative to the surface point,
/// u = v − v_loc, is reversed, counting the recoil of the sphere: the impulse J on the particle
/// solves K J = −2u with the contact mobility K = (1/m) 1 + (1/M) P + (a²/I)(1 − n nᵀ) (P projects on
/// the directions the mode lets the sphere translate; no rotation term for a fixed sphere). Each
/// event thus conserves momentum, angular momentum and kinetic energy exactly. For M → ∞ (and for a
/// fixed sphere) it is the paper's rule v' = 2 v_loc − v (SPEC §4); with the finite mass of a small
/// sphere the paper's rule hands the sphere an energy of order m|u|² (m/M) per event and heats it.
#[inline]
pub fn bounce_off_sphere(
    colloid: &Colloid,
    vc: [f64; 3],
    d: [f64; 3],
    v: [f64; 3],
    m: f64,
) -> ([f64; 3], Impulse) {
    let vloc = colloid.surface([0.0; 3], vc).surface_velocity(d);
    let u = [0, 1, 2].map(|k| v[k] - vloc[k]);
    let j = match colloid.mode {
        ColloidMode::Fixed => u.map(|x| -2.0 * m * x),
        ColloidMode::Free => {
            // K is diagonal in the normal/tangential split: J = −2 [u_n / k_n + u_t / k_t].
            let r2 = dot(d, d);
            let un = dot(u, d) / r2;
            let k_n = 1.0 / m + 1.0 / colloid.mass;
            let k_t = k_n + r2 / colloid.inertia;
            [0, 1, 2].map(|k| {
                let normal = un * d[k];
                -2.0 * (normal / k_n + (u[k] - normal) / k_t)
            })
        }
        ColloidMode::Constrained => {
            let r2 = dot(d, d);
            let rot = r2 / colloid.inertia;
            let mut kmat = nalgebra::Matrix3::<f64>::zeros();
            for i in 0..3 {
                for l in 0..3 {
                    let delta = if i == l { 1.0 } else { 0.0 };
                    kmat[(i, l)] = delta / m + rot * (delta - d[i] * d[l] / r2);
                }
            }
            kmat[(2, 2)] += 1.0 / colloid.mass;
            let rhs = nalgebra::Vector3::new(-2.0 * u[0], -2.0 * u[1], -2.0 * u[2]);
            // K is symmetric positive definite (1/m > 0): Cholesky always succeeds.
            let sol = kmat.cholesky().map(|c| c.solve(&rhs)).unwrap_or(rhs * m);
            [sol[0], sol[1], sol[2]]
        }
    };
    let v_new = [0, 1, 2].map(|k| v[k] + j[k] / m);
    let dp = j.map(|x| -x);
    (
        v_new,
        Impulse {
            momentum: dp,
            angular: cross(d, dp),
        },
    )
}

/// The random stream of the colloid ghosts of `step`.
pub fn colloid_ghost_rng(seed: u64, step: u64) -> CounterRng {
    CounterRng::new(seed, step, Stream::ColloidGhost)
}

/// The colloid as the passes see it: its state at the start of the step, the periodic images and
/// the margin by which the set of particles streamed with it is widened beyond its start-of-step
/// path (what its velocity may change within the step; see `colloid_stream`).
#[derive(Debug, Clone, Copy)]
pub struct ColloidView {
    pub colloid: Colloid,
    pub periodic: [bool; 3],
    pub len: [f64; 3],
    pub margin: f64,
}

impl ColloidView {
    /// Offset of `p` from the point `x`, using the nearest periodic image.
    #[inline(always)]
    pub fn offset(&self, p: [f64; 3], x: [f64; 3]) -> [f64; 3] {
        let mut d = [p[0] - x[0], p[1] - x[1], p[2] - x[2]];
        for k in 0..3 {
            if self.periodic[k] {
                // Points within 1.5 periods (every use: wrapped positions, shifted cells) need one
                // comparison; `round` is a libm call on baseline x86-64.
                let (l, half) = (self.len[k], 0.5 * self.len[k]);
                if d[k] > half {
                    d[k] -= l;
                } else if d[k] < -half {
                    d[k] += l;
                }
                if d[k].abs() > half {
                    d[k] -= l * (d[k] / l).round();
                }
            }
        }
        d
    }

    /// Calls `f` with the nearest-image offset `d` and, on each periodic axis where the relative
    /// motion `w` over `horizon` (plus `reach`) can carry the particle past half a period, also with
    /// the image it moves towards (all combinations, at most 8): a particle may meet an image of
    /// the sphere other than the nearest one at the start (short periods, long steps). Returns
    /// whether `f` returned true for any.
    #[inline]
    pub fn any_image(
        &self,
        d: [f64; 3],
        w: [f64; 3],
        horizon: f64,
        reach: f64,
        mut f: impl FnMut([f64; 3]) -> bool,
    ) -> bool {
        let mut flip = [0.0; 3];
        let mut axes = 0usize;
        for k in 0..3 {
            if self.periodic[k] && d[k].abs() + w[k].abs() * horizon + reach >= 0.5 * self.len[k] {
                let s = if w[k] != 0.0 {
                    w[k].signum()
                } else {
                    d[k].signum()
                };
                flip[k] = -s * self.len[k];
                axes |= 1 << k;
            }
        }
        for mask in 0..8usize {
            if mask & !axes != 0 {
                continue;
            }
            let e = [0, 1, 2].map(|k| {
                if mask & (1 << k) != 0 {
                    d[k] + flip[k]
                } else {
                    d[k]
                }
            });
            if f(e) {
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere() -> Colloid {
        let mut c = Colloid::new(2.0, 10.0, ColloidMode::Free, [1.0, -0.5, 3.0]).unwrap();
        c.velocity = [0.05, -0.02, 0.1];
        c.omega = [0.01, 0.03, -0.02];
        c
    }

    /// Angular momentum of a point mass about the origin.
    fn ang(m: f64, r: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        cross(r, v).map(|x| m * x)
    }

    #[test]
    fn one_bounce_conserves_momentum_and_angular_momentum_about_a_fixed_point() {
        let c = sphere();
        let m = 1.0;
        // A particle on the surface at direction n, moving inward.
        for k in 0..50 {
            let th = 0.3 + 0.05 * k as f64;
            let ph = 0.7 * k as f64;
            let n = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
            let d = n.map(|x| x * c.radius);
            let r = add(c.position, d);
            let v = [-0.8 * n[0] + 0.3, -0.8 * n[1] - 0.1, -0.8 * n[2] + 0.2];
            let (v_new, imp) = bounce_off_sphere(&c, c.velocity, d, v, m);
            let mut after = c;
            for k in 0..3 {
                after.velocity[k] += imp.momentum[k] / c.mass;
                after.omega[k] += imp.angular[k] / c.inertia;
            }
            let p0 = add(v.map(|x| m * x), c.velocity.map(|x| c.mass * x));
            let p1 = add(v_new.map(|x| m * x), after.velocity.map(|x| c.mass * x));
            let l_sphere = |s: &Colloid| {
                add(
                    ang(s.mass, s.position, s.velocity),
                    s.omega.map(|w| s.inertia * w),
                )
            };
            let l0 = add(ang(m, r, v), l_sphere(&c));
            let l1 = add(ang(m, r, v_new), l_sphere(&after));
            for j in 0..3 {
                assert!((p1[j] - p0[j]).abs() < 1e-12 * (1.0 + p0[j].abs()));
                assert!(
                    (l1[j] - l0[j]).abs() < 1e-9 * (1.0 + l0[j].abs()),
                    "{l0:?} {l1:?}"
                );
            }
            // No slip: the relative velocity at the contact point, with the recoil of the sphere, is
            // reversed; and the kinetic energy is conserved.
            let u0 =
                [0, 1, 2].map(|j| v[j] - c.surface([0.0; 3], c.velocity).surface_velocity(d)[j]);
            let u1 = [0, 1, 2]
                .map(|j| v_new[j] - after.surface([0.0; 3], after.velocity).surface_velocity(d)[j]);
            for j in 0..3 {
                assert!(
                    (u1[j] + u0[j]).abs() < 1e-13,
                    "relative velocity not reversed"
                );
            }
            let energy = |v: [f64; 3], s: &Colloid| {
                0.5 * m * dot(v, v)
                    + 0.5 * s.mass * dot(s.velocity, s.velocity)
                    + 0.5 * s.inertia * dot(s.omega, s.omega)
            };
            let (e0, e1) = (energy(v, &c), energy(v_new, &after));
            assert!((e1 - e0).abs() < 1e-12 * e0, "energy {e0} -> {e1}");
        }
    }

    #[test]
    fn contact_time_of_straight_and_accelerated_paths() {
        // Head-on from distance 5 at speed 1 towards a sphere of radius 2: contact at τ = 3.
        let t =
            sphere_contact_time([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0; 3], 2.0, 10.0).unwrap();
        assert!((t - 3.0).abs() < 1e-14);
        // Moving away, or missing: none; beyond the horizon: none.
        assert!(
            sphere_contact_time([5.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3], 2.0, 10.0).is_none()
        );
        assert!(
            sphere_contact_time([5.0, 3.0, 0.0], [-1.0, 0.0, 0.0], [0.0; 3], 2.0, 10.0).is_none()
        );
        assert!(
            sphere_contact_time([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0; 3], 2.0, 2.9).is_none()
        );
        // With a relative acceleration: the root satisfies the exact path to rounding.
        let b = [1e-3, -2e-3, 5e-4];
        let (d0, w) = ([2.05, 0.1, -0.2], [-0.9, 0.1, 0.05]);
        let t = sphere_contact_time(d0, w, b, 2.0, 0.1).unwrap();
        let d = [0, 1, 2].map(|k| d0[k] + w[k] * t + 0.5 * b[k] * t * t);
        assert!((dot(d, d).sqrt() - 2.0).abs() < 1e-13);
    }

    #[test]
    fn ghosts_fill_the_sphere_at_density_n_with_surface_velocities() {
        let c = sphere();
        let rng = colloid_ghost_rng(1, 2);
        let lc = 1.0;
        let mut total = 0usize;
        let mut sum_v = [0.0; 3];
        let mut scratch = CellScratch::default();
        let mut offs = Vec::new();
        // Cells covering the sphere's bounding box, many times over (different cell ids).
        let reps = 200u32;
        let mut id = 0u32;
        let count = crate::rng::PoissonTable::new(10.0);
        for _ in 0..reps {
            for i in -3..3 {
                for j in -3..3 {
                    for k in -3..3 {
                        let corner = [
                            c.position[0] + i as f64,
                            c.position[1] + j as f64,
                            c.position[2] + k as f64,
                        ];
                        scratch.clear();
                        offs.clear();
                        total += crate::ghosts::fill_ghosts(
                            &mut scratch,
                            Some(&mut offs),
                            id,
                            corner,
                            &crate::ghosts::CandidateBox::cell(lc),
                            &c.surface([0.0; 3], c.velocity),
                            |p| sub(p, c.position),
                            &count,
                            1.0,
                            &rng,
                        );
                        id += 1;
                        for (v, d) in scratch.v.iter().zip(&offs) {
                            assert!(dot(*d, *d) < 4.0);
                            let u = c.surface([0.0; 3], c.velocity).surface_velocity(*d);
                            for q in 0..3 {
                                sum_v[q] += v[q] - u[q];
                            }
                        }
                    }
                }
            }
        }
        let expect = 10.0 * 4.0 / 3.0 * std::f64::consts::PI * 8.0 * reps as f64;
        assert!(
            (total as f64 - expect).abs() < 5.0 * expect.sqrt(),
            "{total} vs {expect}"
        );
        for q in 0..3 {
            assert!(
                sum_v[q].abs() < 5.0 * (total as f64).sqrt(),
                "noise mean {q}: {}",
                sum_v[q]
            );
        }
    }
}
