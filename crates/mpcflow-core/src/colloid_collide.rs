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
//! y*: Δ(y*) = Δ₀ + G y* (6 components: momentum, angular momentum about the centre). Δ₀ and the
//! six columns of G are measured by colliding copies of each cell with ghosts at rest and with unit
//! motions (the random numbers are the same in every copy); then (1 − ½ W G) y* = y + ½ W Δ₀ with
//! W the sphere's mobility on the motions its mode allows, and the cells are collided for real with
//! ghosts about y*. Cost: eight collisions per overlapped cell, ~1 % of a step of the paper's scene.

use nalgebra::{Matrix6, Vector6};

use crate::collide::{
    collide_cell, ghost_sum, CellScratch, CollisionTransfer, Gather, ParticleView, ThermalDraws,
};
use crate::colloid::{cross, ColloidMode, Impulse, SphereSurface};
use crate::fluid::Particles;
use crate::par;
use crate::params::CollisionRule;
use crate::stream::ColloidInStream;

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
    col: &ColloidInStream,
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

    // The cells with the colloid's ghosts at rest, gathered once for the probes and the real
    // collision (the same random numbers in both).
    let gathered = par::map(jobs, |chunk| {
        let (mut cell, mut offsets) = (CellScratch::default(), Vec::new());
        chunk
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
                (k, cell.clone(), offsets.clone(), start)
            })
            .collect::<Vec<_>>()
    });

    // 1. The affine response of the sphere's impulse to the ghosts' rigid motion (not needed for
    // a fixed sphere: it does not move, y* = y = 0).
    let probe_jobs: Vec<&Vec<_>> = if c.mode == ColloidMode::Fixed {
        Vec::new()
    } else {
        gathered.iter().collect()
    };
    let responses = par::map(probe_jobs, |chunk| {
        let mut d0 = Vector6::zeros();
        let mut g = Matrix6::zeros();
        let (mut probe, mut out) = (CellScratch::default(), CellScratch::default());
        for (_, cell, offsets, start) in chunk {
            let (cell, offsets, start) = (cell, offsets.as_slice(), *start);
            out.clone_from(cell);
            collide_cell(rule, &mut out);
            let base = ghost_impulse(cell, &out, start, offsets);
            d0 += base;
            for j in 0..6 {
                let mut unit = Vector6::zeros();
                unit[j] = 1.0;
                probe.clone_from(cell);
                add_motion(&mut probe, start, offsets, &unit);
                out.clone_from(&probe);
                collide_cell(rule, &mut out);
                let col_j = ghost_impulse(&probe, &out, start, offsets) - base;
                g.set_column(j, &(g.column(j) + col_j));
            }
        }
        (d0, g)
    });
    let (mut d0, mut g) = (Vector6::zeros(), Matrix6::zeros());
    for (d, gg) in responses {
        d0 += d;
        g += gg;
    }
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
