//! One cell's collision (SPEC §2 step 3; paper eqs. (2)–(3)): the Andersen-thermostat MPCD rule,
//!
//!   v_i' = u_c + v_i^ran − (1/N_c) Σ_j v_j^ran + Θ⁻¹ [ Σ_j m r_jc × (v_j − v_j^ran) ] × r_ic,
//!
//! with u_c the cell's centre-of-mass velocity, v^ran Gaussian with variance kBT/m per component,
//! r_ic = r_i − r_c relative to the cell's centre of mass and Θ = Σ_j m (|r_jc|² 1 − r_jc r_jcᵀ).
//! The last term ("+a") restores the cell's angular momentum about r_c; MPC-AT−a omits it.
//!
//! Cells with N_c ≤ 1 are left unchanged (the rule maps a lone particle onto itself). For N_c = 2,
//! or particles on a line, Θ is singular: its pseudo-inverse is used, which restores the angular
//! momentum exactly (the component along the line is zero for collinear particles).
//!
//! A cell is gathered into a small array-of-structs scratch ([`CellScratch`], filled by
//! `gather`) that also holds the ghost particles of walls and colloids; [`collide_cell`]
//! works on that scratch only. Here also the cell's moments, inertia tensor and the solve for its
//! rotation, which the four-cell kernel (`collide_lanes`) and the sphere's cells share.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::grid::Grid;
use crate::params::CollisionRule;

/// The particles of one cell: positions relative to the cell corner, velocities, thermal draws.
#[derive(Debug, Default)]
pub struct CellScratch {
    pub rel: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
    pub vran: Vec<[f64; 3]>,
}

impl Clone for CellScratch {
    fn clone(&self) -> Self {
        Self {
            rel: self.rel.clone(),
            v: self.v.clone(),
            vran: self.vran.clone(),
        }
    }
    /// Into the buffers already held (the colloid's cells are copied eight times each).
    fn clone_from(&mut self, source: &Self) {
        self.rel.clone_from(&source.rel);
        self.v.clone_from(&source.v);
        self.vran.clone_from(&source.vran);
    }
}

impl CellScratch {
    pub fn clear(&mut self) {
        self.rel.clear();
        self.v.clear();
        self.vran.clear();
    }
    pub fn push(&mut self, rel: [f64; 3], v: [f64; 3], vran: [f64; 3]) {
        self.rel.push(rel);
        self.v.push(v);
        self.vran.push(vran);
    }
    pub fn len(&self) -> usize {
        self.v.len()
    }
    pub fn is_empty(&self) -> bool {
        self.v.is_empty()
    }
}

/// Relative tolerance below which Θ counts as singular (eigenvalues below `tol · λ_max` dropped).
const SINGULAR_TOL: f64 = 1e-10;

/// Θ⁻¹ when [`solve_inertia`] takes it (Θ well conditioned, at least 3 particles): then
/// `solve_inertia(Θ, l, n)` is `Θ⁻¹ l` for every l.
pub(crate) fn regular_inverse(theta: &Matrix3<f64>, n: usize) -> Option<Matrix3<f64>> {
    let scale = theta.trace() / 3.0;
    if scale > 0.0 && n >= 3 && theta.determinant() > 1e-6 * scale * scale * scale {
        theta.try_inverse()
    } else {
        None
    }
}

/// Θ⁻¹ L, with the pseudo-inverse when Θ is (numerically) singular.
pub(crate) fn solve_inertia(theta: &Matrix3<f64>, l: &Vector3<f64>, n: usize) -> Vector3<f64> {
    let scale = theta.trace() / 3.0;
    if scale <= 0.0 {
        return Vector3::zeros();
    }
    if let Some(inv) = regular_inverse(theta, n) {
        return inv * l;
    }
    let eig = SymmetricEigen::new(*theta);
    let lmax = eig.eigenvalues.max();
    let mut out = Vector3::zeros();
    for k in 0..3 {
        let lam = eig.eigenvalues[k];
        if lam > SINGULAR_TOL * lmax {
            let e = eig.eigenvectors.column(k);
            out += e * (e.dot(l) / lam);
        }
    }
    out
}

/// Apply the collision rule to one cell held in `cell` (velocities updated in place; unit mass,
/// since m cancels in every term of the rule). Positions are relative to the cell corner (the
/// nearest image on periodic axes); the sums over the particles run in order from +0, and the
/// crate's four-lane kernel computes the same bits on several cells at once.
pub fn collide_cell(rule: CollisionRule, cell: &mut CellScratch) {
    let n = cell.len();
    if n < 2 {
        return;
    }
    // Moments about the cell corner, shifted to the centre of mass afterwards; positions are
    // within one cell, so the shift loses no precision.
    let mut m = Moments::default();
    for i in 0..n {
        m.add(cell.rel[i], cell.v[i], cell.vran[i]);
    }
    match rule {
        CollisionRule::AtMinusA => {
            let base = m.base(n);
            for i in 0..n {
                cell.v[i] = at_minus_a_velocity(base, cell.vran[i]);
            }
        }
        CollisionRule::AtPlusA => {
            let (base, rc, om) = rotation_of(&m, n);
            for i in 0..n {
                cell.v[i] = new_velocity(base, cell.vran[i], om, cell.rel[i], rc);
            }
        }
    }
}

/// MPC-AT−a's new velocity: u_c − ⟨v_ran⟩ + v_ran (paper eq. 2 without the last term).
#[inline(always)]
pub(crate) fn at_minus_a_velocity(base: [f64; 3], g: [f64; 3]) -> [f64; 3] {
    [base[0] + g[0], base[1] + g[1], base[2] + g[2]]
}

/// MPC-AT+a's new velocity of the particle at `r` (relative to the corner) with draw `g`:
/// u_c − ⟨v_ran⟩ + v_ran + ω × (r − r_c) (paper eq. 2).
#[inline(always)]
pub(crate) fn new_velocity(
    base: [f64; 3],
    g: [f64; 3],
    om: [f64; 3],
    r: [f64; 3],
    rc: [f64; 3],
) -> [f64; 3] {
    let d = [r[0] - rc[0], r[1] - rc[1], r[2] - rc[2]];
    [
        base[0] + g[0] + (om[1] * d[2] - om[2] * d[1]),
        base[1] + g[1] + (om[2] * d[0] - om[0] * d[2]),
        base[2] + g[2] + (om[0] * d[1] - om[1] * d[0]),
    ]
}

/// The periodic image on each periodic axis of a grid: (periodic, length, half length).
pub(crate) type Period = [(bool, f64, f64); 3];

pub(crate) fn period_of(grid: &Grid) -> Period {
    [0, 1, 2].map(|k| (grid.periodic[k], grid.len[k], 0.5 * grid.len[k]))
}

/// A position relative to the cell corner, r − corner, with the nearest periodic image on
/// periodic axes (as [`Grid::locate`] gives it for positions within a period of the cell).
#[inline(always)]
pub(crate) fn relative_to_corner(p: [f64; 3], corner: [f64; 3], period: &Period) -> [f64; 3] {
    let mut r = [0.0; 3];
    for k in 0..3 {
        let (periodic, len, half) = period[k];
        let mut d = p[k] - corner[k];
        if periodic {
            if d > half {
                d -= len;
            } else if d < -half {
                d += len;
            }
        }
        r[k] = d;
    }
    r
}

/// The sums over a fluid cell's particles that the AT+a rule needs (about the cell corner):
/// Σ v, Σ v_ran, Σ r, Σ r rᵀ (xx, xy, xz, yy, yz, zz), Σ r × (v − v_ran). Each sum runs over the
/// particles in order, starting from +0; a term that is ±0 leaves a sum's bits unchanged (a sum
/// that starts at +0 is never −0), which is what lets `collide_lanes` pad its cells.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Moments {
    pub sv: [f64; 3],
    pub sran: [f64; 3],
    pub sr: [f64; 3],
    pub srr: [f64; 6],
    pub srw: [f64; 3],
}

impl Moments {
    /// u_c − ⟨v_ran⟩ = (Σ v − Σ v_ran)/N of a cell of `n` particles.
    #[inline(always)]
    pub fn base(&self, n: usize) -> [f64; 3] {
        let inv_n = 1.0 / n as f64;
        [0, 1, 2].map(|k| (self.sv[k] - self.sran[k]) * inv_n)
    }

    /// Add the particle at `r` (relative to the corner) with velocity `v` and draw `g`.
    #[inline(always)]
    pub fn add(&mut self, r: [f64; 3], v: [f64; 3], g: [f64; 3]) {
        let w = [v[0] - g[0], v[1] - g[1], v[2] - g[2]];
        for k in 0..3 {
            self.sv[k] += v[k];
            self.sran[k] += g[k];
            self.sr[k] += r[k];
        }
        self.srr[0] += r[0] * r[0];
        self.srr[1] += r[0] * r[1];
        self.srr[2] += r[0] * r[2];
        self.srr[3] += r[1] * r[1];
        self.srr[4] += r[1] * r[2];
        self.srr[5] += r[2] * r[2];
        self.srw[0] += r[1] * w[2] - r[2] * w[1];
        self.srw[1] += r[2] * w[0] - r[0] * w[2];
        self.srw[2] += r[0] * w[1] - r[1] * w[0];
    }
}

/// The centre of mass `rc` (relative to the corner) and the inertia tensor Θ about it of a cell of
/// `n` particles with moments `m` (paper eq. 3).
#[inline]
pub(crate) fn inertia_of(m: &Moments, n: usize) -> ([f64; 3], Matrix3<f64>) {
    let inv_n = 1.0 / n as f64;
    let (sr, srr) = (m.sr, m.srr);
    let nf = n as f64;
    let rc = sr.map(|x| x * inv_n);
    // Central second moments C = Σ r rᵀ − N r_c r_cᵀ; Θ = tr(C) 1 − C (paper eq. 3).
    let c = [
        srr[0] - nf * rc[0] * rc[0],
        srr[1] - nf * rc[0] * rc[1],
        srr[2] - nf * rc[0] * rc[2],
        srr[3] - nf * rc[1] * rc[1],
        srr[4] - nf * rc[1] * rc[2],
        srr[5] - nf * rc[2] * rc[2],
    ];
    let tr = c[0] + c[3] + c[5];
    let theta = Matrix3::new(
        tr - c[0],
        -c[1],
        -c[2], //
        -c[1],
        tr - c[3],
        -c[4], //
        -c[2],
        -c[4],
        tr - c[5],
    );
    (rc, theta)
}

/// What a cell's AT+a collision takes from its moments: `base` = (Σ v − Σ v_ran)/N, the centre of
/// mass `rc` (relative to the corner) and ω = Θ⁻¹ L (paper eq. 3).
#[inline]
pub(crate) fn rotation_of(m: &Moments, n: usize) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let srw = m.srw;
    let base = m.base(n);
    let nf = n as f64;
    let (rc, theta) = inertia_of(m, n);
    // L about r_c: Σ r × w − N r_c × w̄, with w̄ = (Σ v − Σ v_ran)/N = `base`.
    let wm = base;
    let l = Vector3::new(
        srw[0] - nf * (rc[1] * wm[2] - rc[2] * wm[1]),
        srw[1] - nf * (rc[2] * wm[0] - rc[0] * wm[2]),
        srw[2] - nf * (rc[0] * wm[1] - rc[1] * wm[0]),
    );
    let om = solve_inertia(&theta, &l, n);
    (base, rc, [om[0], om[1], om[2]])
}

pub(crate) fn ghost_sum(v: &[[f64; 3]]) -> [f64; 3] {
    v.iter()
        .fold([0.0; 3], |s, v| [s[0] + v[0], s[1] + v[1], s[2] + v[2]])
}
