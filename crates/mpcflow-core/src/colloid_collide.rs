//! Collision of the cells the colloid overlaps (SPEC §4), implicit in the sphere's motion.
//!
//! Ghost particles fill the part of each such cell inside the sphere (density n, explicit positions,
//! Gaussian velocities about the surface velocity) and join the cell's collision; their change of
//! momentum and angular momentum goes to the sphere. The surface velocity the ghosts are drawn
//! about is that of the sphere's *midpoint* motion y* = (y + y')/2, y = (V, ω) before and y' after
//! the collision step, instead of y itself (the paper's rule, exact only for M → ∞).
//!
//! Why: all these cells pull on the sphere at once. With ghosts about y, the sphere's update is an
//! explicit (Euler) step of a friction–noise process, y' = (1 − A) y + noise, with A = Σ_c μ_c/M
//! (μ_c = m_ghosts m_fluid / m_cell of cell c; A ≈ 0.45 for a = 2 lc at n = 10): its stationary
//! kinetic energy is (3/2) kBT / (1 − A/2), 4–8 % too hot in the measurements. With the midpoint
//! velocity the update is the Crank–Nicolson step, y' = y (1 − A/2)/(1 + A/2) + noise/(1 + A/2),
//! whose stationary distribution is the Boltzmann one exactly (for the linear collision rule,
//! jointly with the fluid: the variances of sphere and fluid momenta and their covariances are
//! preserved); momentum and angular momentum are conserved as before, since the sphere takes
//! exactly what the ghosts lose.
//!
//! How: the collision rule is affine in the velocities, so the impulse on the sphere is affine in
//! y*: Δ(y*) = Δ₀ + G y* (6 components: momentum, angular momentum about the centre). Δ₀ is
//! measured by colliding each cell with its ghosts at rest; G, the response to the ghosts' rigid
//! motion, follows from the cell's centre of mass and inertia tensor and the ghosts' positions in
//! closed form ([`ghost_response`]; it does not depend on the velocities or the draws). Then
//! (1 − ½ W G) y* = y + ½ W Δ₀ with W the sphere's mobility on the motions its mode allows, and the
//! cells are collided for real with ghosts about y*. Cost: two collisions per overlapped cell.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::cell::{
    collide_cell, ghost_sum, inertia_of, regular_inverse, solve_inertia, CellScratch, Moments,
};
use crate::colloid::ColloidView;
use crate::colloid::{cross, ColloidMode, Impulse, SphereSurface};
use crate::fluid::Particles;
use crate::gather::{CollisionTransfer, Gather, ParticleView, ThermalDraws};
use crate::par;
use crate::params::CollisionRule;

/// Cells per parallel job.
const CELLS_PER_JOB: usize = 64;

/// Momentum and angular momentum (about the centre) the ghosts from `start` took up in the
/// collision that turned `before` into `after` (per unit mass).
fn ghost_impulse(
    before: &CellScratch,
    after: &CellScratch,
    start: usize,
    offsets: &[[f64; 3]],
) -> Vector6<f64> {
    let mut out = Vector6::zeros();
    for ((b, a), d) in before.v[start..].iter().zip(&after.v[start..]).zip(offsets) {
        let dp = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let dl = cross(*d, dp);
        for k in 0..3 {
            out[k] += dp[k];
            out[k + 3] += dl[k];
        }
    }
    out
}

/// Add the rigid motion `y` = (V, ω) to the velocities of the ghosts from `start`.
fn add_motion(cell: &mut CellScratch, start: usize, offsets: &[[f64; 3]], y: &Vector6<f64>) {
    let (v, w) = ([y[0], y[1], y[2]], [y[3], y[4], y[5]]);
    for (g, d) in cell.v[start..].iter_mut().zip(offsets) {
        let r = cross(w, *d);
        for k in 0..3 {
            g[k] += v[k] + r[k];
        }
    }
}

/// The response G of the impulse the colloid's ghosts (from `start`, at `offsets` from the centre)
/// take up in `cell`'s collision to a rigid motion y = (V, ω) added to their velocities:
/// Δ(y) − Δ(0) = G y, per unit mass, rows (momentum, angular momentum about the centre), as the
/// difference of two collisions would give it up to rounding.
///
/// A ghost's added velocity δ_j = V + ω × d_j moves the cell's u_c − ⟨v_ran⟩ by Σ δ_j / N and, for
/// AT+a, the angular velocity of eq. (3) by δΩ = Θ⁻¹ Σ q_j × δ_j (q_j = r_j − r_c); every particle's
/// new velocity moves by δu + δΩ × q_j. Summed over the ghosts, with Q = Σ q_j, D = Σ d_j,
/// M = Σ [q_j]×[d_j]× = Σ (d_j q_jᵀ − (q_j · d_j) 1) and J = Σ (|d_j|² 1 − d_j d_jᵀ):
/// - momentum: N_g δu + δΩ × Q − Σ δ_j;
/// - angular momentum: D × δu − Mᵀ δΩ − Σ d_j × δ_j,
///
/// with, for V: Σ δ_j = N_g V, Σ q_j × δ_j = Q × V, Σ d_j × δ_j = D × V; for ω: Σ δ_j = ω × D,
/// Σ q_j × δ_j = −M ω, Σ d_j × δ_j = J ω. Θ, r_c and the treatment of a singular Θ are those of
/// the collision itself; a cell of fewer than two particles is left as it is (G = 0).
pub(crate) fn ghost_response(
    rule: CollisionRule,
    cell: &CellScratch,
    start: usize,
    offsets: &[[f64; 3]],
) -> Matrix6<f64> {
    let n = cell.len();
    let mut g = Matrix6::zeros();
    if n < 2 || start >= n {
        return g;
    }
    let mut m = Moments::default();
    for i in 0..n {
        m.add(cell.rel[i], cell.v[i], cell.vran[i]);
    }
    let (rc, theta) = inertia_of(&m, n);
    let (mut q_sum, mut d_sum) = (Vector3::zeros(), Vector3::zeros());
    let (mut dq, mut dd) = (Matrix3::zeros(), Matrix3::zeros());
    for (r, d) in cell.rel[start..].iter().zip(offsets) {
        let q = Vector3::new(r[0] - rc[0], r[1] - rc[1], r[2] - rc[2]);
        let d = Vector3::new(d[0], d[1], d[2]);
        q_sum += q;
        d_sum += d;
        dq += d * q.transpose();
        dd += d * d.transpose();
    }
    let ghosts = (n - start) as f64;
    let eye = Matrix3::identity();
    let m_qd = dq - eye * dq.trace();
    let j_dd = eye * dd.trace() - dd;
    // Θ⁻¹ once for the six motions when the collision takes it (nearly every cell).
    let inverse = regular_inverse(&theta, n);
    let spin = |l: Vector3<f64>| match (rule, inverse) {
        (CollisionRule::AtPlusA, Some(inv)) => inv * l,
        (CollisionRule::AtPlusA, None) => solve_inertia(&theta, &l, n),
        (CollisionRule::AtMinusA, _) => Vector3::zeros(),
    };
    for k in 0..6 {
        let e = Vector3::ith(k % 3, 1.0);
        // Σ δ_j, Σ q_j × δ_j and Σ d_j × δ_j for the unit motion k.
        let (sum, lever, turn) = if k < 3 {
            (e * ghosts, q_sum.cross(&e), d_sum.cross(&e))
        } else {
            (e.cross(&d_sum), -(m_qd * e), j_dd * e)
        };
        let du = sum / n as f64;
        let dw = spin(lever);
        let dp = du * ghosts + dw.cross(&q_sum) - sum;
        let dl = d_sum.cross(&du) - m_qd.transpose() * dw - turn;
        for r in 0..3 {
            g[(r, k)] = dp[r];
            g[(r + 3, k)] = dl[r];
        }
    }
    g
}

/// Collide the cells `cells` (ascending) that the colloid overlaps, implicit in its motion (module
/// docs). Returns what the wall's and the colloid's ghosts took up; the colloid's motion itself is
/// updated by the caller from the returned impulse.
#[allow(clippy::too_many_arguments)]
pub(crate) fn collide_sphere_cells(
    parts: &mut Particles,
    cell_start: &[u32],
    order: &[u32],
    cells: &[u32],
    gather: &Gather,
    col: &ColloidView,
    rule: CollisionRule,
    m: f64,
) -> CollisionTransfer {
    let c = &col.colloid;
    let at_rest = SphereSurface {
        centre: [0.0; 3],
        radius: c.radius,
        velocity: [0.0; 3],
        omega: [0.0; 3],
    };
    let vel = crate::par::SharedVelocities::new(parts);
    let view = ParticleView {
        pos: [&parts.x, &parts.y, &parts.z],
        vel,
        id: &parts.id,
    };
    let slots =
        |c: u32| &order[cell_start[c as usize] as usize..cell_start[c as usize + 1] as usize];
    let jobs: Vec<&[u32]> = cells.chunks(CELLS_PER_JOB).collect();

    // 1. The cells with the colloid's ghosts at rest, gathered once for the response and the real
    // collision (the same random numbers in both), and the affine response of the sphere's impulse
    // to the ghosts' rigid motion, Δ₀ and G (not needed for a fixed sphere: it does not move,
    // y* = y = 0).
    let respond = c.mode != ColloidMode::Fixed;
    let gathered = par::map(jobs, |chunk| {
        let (mut cell, mut offsets) = (CellScratch::default(), Vec::new());
        let mut out = CellScratch::default();
        let (mut d0, mut g) = (Vector6::zeros(), Matrix6::zeros());
        let cells = chunk
            .iter()
            .map(|&k| {
                let start = gather.cell(
                    &mut cell,
                    &mut offsets,
                    k as usize,
                    view,
                    slots(k),
                    ThermalDraws::FromSlot(cell_start[k as usize] as usize),
                    Some((col, &at_rest)),
                );
                if respond {
                    out.clone_from(&cell);
                    collide_cell(rule, &mut out);
                    d0 += ghost_impulse(&cell, &out, start, &offsets);
                    g += ghost_response(rule, &cell, start, &offsets);
                }
                (k, cell.clone(), offsets.clone(), start)
            })
            .collect::<Vec<_>>();
        (cells, d0, g)
    });
    let (mut d0, mut g) = (Vector6::zeros(), Matrix6::zeros());
    let gathered: Vec<_> = gathered
        .into_iter()
        .map(|(cells, dd, gg)| {
            d0 += dd;
            g += gg;
            cells
        })
        .collect();
    d0 *= m;
    g *= m;

    // 2. The midpoint motion y* = y + ½ W (Δ₀ + G y*), W the mobility on the free motions.
    let y = Vector6::new(
        c.velocity[0],
        c.velocity[1],
        c.velocity[2],
        c.omega[0],
        c.omega[1],
        c.omega[2],
    );
    let mut w = Matrix6::zeros();
    let free_translation = match c.mode {
        ColloidMode::Free => [true; 3],
        ColloidMode::Constrained => [false, false, true],
        ColloidMode::Fixed => [false; 3],
    };
    if c.mode != ColloidMode::Fixed {
        for k in 0..3 {
            if free_translation[k] {
                w[(k, k)] = 1.0 / c.mass;
            }
            w[(k + 3, k + 3)] = 1.0 / c.inertia;
        }
    }
    let lhs = Matrix6::identity() - 0.5 * w * g;
    let rhs = y + 0.5 * w * d0;
    // G is a friction (negative semi-definite in the mobility metric), so 1 − ½WG is regular; fall
    // back to the explicit rule only if the solve fails (it does not in any test).
    let y_mid = lhs.lu().solve(&rhs).unwrap_or(y);

    // 3. The real collision with the ghosts about y*.
    let results = par::map(gathered, |chunk| {
        let mut took = CollisionTransfer::default();
        let mut velocities = Vec::new();
        let mut out = CellScratch::default();
        for (k, mut cell, offsets, start) in chunk {
            let r = slots(k);
            let real = r.len();
            add_motion(&mut cell, start, &offsets, &y_mid);
            out.clone_from(&cell);
            collide_cell(rule, &mut out);
            let wall = [
                ghost_sum(&cell.v[real..start]),
                ghost_sum(&out.v[real..start]),
            ];
            let imp = ghost_impulse(&cell, &out, start, &offsets);
            for q in 0..3 {
                took.wall[q] += m * (wall[1][q] - wall[0][q]);
                took.colloid.momentum[q] += m * imp[q];
                took.colloid.angular[q] += m * imp[q + 3];
            }
            for (j, &i) in r.iter().enumerate() {
                if took.non_finite.is_none() && !out.v[j].iter().all(|x| x.is_finite()) {
                    took.non_finite = Some((view.id[i as usize], k));
                }
            }
            velocities.extend_from_slice(&out.v[..real]);
        }
        (took, velocities)
    });
    let mut total = CollisionTransfer {
        colloid: Impulse::default(),
        ..Default::default()
    };
    let mut next = cells.iter();
    for (took, velocities) in results {
        for q in 0..3 {
            total.wall[q] += took.wall[q];
        }
        total.colloid.add(&took.colloid);
        if total.non_finite.is_none() {
            total.non_finite = took.non_finite;
        }
        let mut v = velocities.iter();
        for _ in 0..CELLS_PER_JOB {
            let Some(&k) = next.next() else { break };
            for &i in slots(k) {
                let u = v.next().expect("one velocity per particle of the cell");
                // SAFETY: the parallel passes are over; this loop is the only user of `vel`.
                unsafe { vel.set(i as usize, *u) };
            }
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// G by its definition: the ghosts' impulse with each unit motion added, less that at rest.
    fn response_by_collisions(
        rule: CollisionRule,
        cell: &CellScratch,
        start: usize,
        offsets: &[[f64; 3]],
    ) -> Matrix6<f64> {
        let mut out = cell.clone();
        collide_cell(rule, &mut out);
        let base = ghost_impulse(cell, &out, start, offsets);
        let mut g = Matrix6::zeros();
        for j in 0..6 {
            let mut probe = cell.clone();
            add_motion(&mut probe, start, offsets, &Vector6::ith(j, 1.0));
            let mut out = probe.clone();
            collide_cell(rule, &mut out);
            g.set_column(j, &(ghost_impulse(&probe, &out, start, offsets) - base));
        }
        g
    }

    /// A cell of `n` particles (positions in the unit cell, or on a line when `on_line`), the last
    /// `ghosts` of them the colloid's, at offsets from a centre about 3 cells away.
    fn cell_of(n: usize, ghosts: usize, seed: u64, on_line: bool) -> (CellScratch, Vec<[f64; 3]>) {
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut cell = CellScratch::default();
        for _ in 0..n {
            let t = next();
            let r = if on_line {
                [t, 0.5 * t, 0.25]
            } else {
                [t, next(), next()]
            };
            let v = [next() - 0.5, next() - 0.5, next() - 0.5];
            let g = [next() - 0.5, next() - 0.5, next() - 0.5];
            cell.push(r, v, g);
        }
        let centre = [-2.0, 1.5, 2.5];
        let offsets = cell.rel[n - ghosts..]
            .iter()
            .map(|r| [r[0] - centre[0], r[1] - centre[1], r[2] - centre[2]])
            .collect();
        (cell, offsets)
    }

    #[test]
    fn closed_form_response_is_the_difference_of_collisions() {
        let mut checked = 0;
        for rule in [CollisionRule::AtPlusA, CollisionRule::AtMinusA] {
            for n in 1..=24 {
                for ghosts in [0, 1, n / 3, n / 2, n - 1, n] {
                    for on_line in [false, true] {
                        let seed = (n * 100 + ghosts) as u64 + on_line as u64 * 7;
                        let (cell, offsets) = cell_of(n, ghosts, seed, on_line);
                        let start = n - ghosts;
                        let want = response_by_collisions(rule, &cell, start, &offsets);
                        let got = ghost_response(rule, &cell, start, &offsets);
                        // Both are sums of O(N) terms of size up to |d| ~ 5: agreement to rounding.
                        let scale = want.abs().max().max(1.0);
                        let err = (got - want).abs().max();
                        assert!(
                            err <= 1e-11 * scale,
                            "{rule:?} n {n} ghosts {ghosts} line {on_line}: error {err:e} of \
                             {scale:e}\nclosed form {got}\ncollisions {want}"
                        );
                        checked += (want.abs().max() > 0.0) as usize;
                    }
                }
            }
        }
        // Most cells have a non-zero response (not only the trivial ones agree).
        assert!(checked > 400, "{checked} cells with a response");
    }
}
