//! The collision pass (SPEC §2 step 3): every cell of the shifted grid collided by the rule of
//! [`crate::cell`]. Cells of ordinary size go four at a time through `collide_lanes`; the cells
//! the wall cuts take their ghosts from [`crate::ghosts`]; the cells the colloid overlaps are
//! collided last, together with the sphere (`colloid_collide`). Blocks of whole cells are
//! shared among the threads; their size depends on the particle count only, so the order of every
//! sum and the bits of the result do not depend on the thread count.

use crate::cell::{collide_cell, ghost_sum, period_of, CellScratch};
use crate::collide_lanes::{cell_wraps, CellBatch, LaneRows, LANE_CELL};
use crate::colloid::colloid_ghost_rng;
use crate::colloid::ColloidView;
use crate::fluid::Particles;
use crate::gather::{CollisionTransfer, Gather, ParticleView, ThermalDraws};
use crate::geometry::Cylinder;
use crate::ghosts::{fill_ghosts_from, ghost_candidates, wall_ghost_rng, WallCut};
use crate::grid::Grid;
use crate::par;
use crate::params::{CollisionRule, Params};
use crate::rng::{CounterRng, PoissonTable, Stream};

/// Thermal draws of a job's run of particles (slots up to `end`), computed [`RAN_WINDOW`] at a
/// time so that the batched generator fills its vector lanes (cells hold ~10 particles). Each
/// particle is drawn once: a refill keeps the draws it already holds past the cell asked for.
struct DrawWindow {
    lo: usize,
    hi: usize,
    end: usize,
    ran: Vec<[f64; 3]>,
}

const RAN_WINDOW: usize = 256;

impl DrawWindow {
    fn new(end: usize) -> Self {
        Self {
            lo: 0,
            hi: 0,
            end,
            // Full length once: a refill overwrites what it uses (no zeroing per refill).
            ran: vec![[0.0; 3]; RAN_WINDOW + LANE_CELL],
        }
    }
    /// The standard normal draws of the slots s..e of the sort's order (σ is applied by
    /// [`CellBatch::push`]); refills from s when e is past the window.
    #[inline]
    fn get(&mut self, rng: &CounterRng, s: usize, e: usize) -> &[[f64; 3]] {
        if s < self.lo || e > self.hi {
            let hi = e.max((s + RAN_WINDOW).min(self.end));
            // The draws of slots s.. that the window holds already (cells come in order).
            let kept = if (self.lo..self.hi).contains(&s) {
                self.ran.copy_within(s - self.lo..self.hi - self.lo, 0);
                self.hi - s
            } else {
                0
            };
            if self.ran.len() < hi - s {
                // A cell of more than RAN_WINDOW + LANE_CELL particles (none at n = 10).
                self.ran.resize(hi - s, [0.0; 3]);
            }
            // Slots are below the particle count, itself below 2³² (particle ids are u32).
            rng.normal3_run((s + kept) as u32, &mut self.ran[kept..hi - s]);
            (self.lo, self.hi) = (s, hi);
        }
        &self.ran[s - self.lo..e - self.lo]
    }
}

/// Everything a collision pass needs besides the particles.
pub struct CollisionPass<'a> {
    pub grid: &'a Grid,
    pub shift: [f64; 3],
    pub params: &'a Params,
    pub rule: CollisionRule,
    pub seed: u64,
    pub step: u64,
    /// The channel wall and its cut cells of this step: their ghost particles join the collision.
    pub wall: Option<(&'a Cylinder, &'a WallCut)>,
    /// The colloid (at its position after streaming): ghosts inside it join the collision.
    pub colloid: Option<&'a ColloidView>,
}

/// Whether the cube of edge `lc` at `corner` overlaps the sphere (nearest-image offsets).
#[inline]
fn cell_overlaps_sphere(corner: [f64; 3], lc: f64, col: &ColloidView) -> bool {
    let h = 0.5 * lc;
    let centre = [corner[0] + h, corner[1] + h, corner[2] + h];
    let d = col.offset(centre, col.colloid.position);
    let mut dist2 = 0.0;
    for k in 0..3 {
        let e = (d[k].abs() - h).max(0.0);
        dist2 += e * e;
    }
    dist2 < col.colloid.radius * col.colloid.radius
}

/// Which slabs of the shifted grid, axis by axis, come within the sphere's radius: a cell can
/// overlap the sphere only if its three slabs do (each axis's term of [`cell_overlaps_sphere`]'s sum
/// of non-negative terms is at most the sum), so the exact test runs only for those cells.
struct SphereSlabs {
    hit: [Vec<bool>; 3],
}

impl SphereSlabs {
    fn new(grid: &Grid, shift: [f64; 3], col: &ColloidView) -> Self {
        let h = 0.5 * grid.lc;
        let at = col.colloid.position;
        let r2 = col.colloid.radius * col.colloid.radius;
        let hit = [0, 1, 2].map(|k| {
            (0..grid.dims[k])
                .map(|i| {
                    // The slab's centre on axis k and the sphere's elsewhere: offset's own
                    // nearest image on this axis, the same arithmetic as for a cell.
                    let mut corner = [0usize; 3];
                    corner[k] = i;
                    let mut centre = at;
                    centre[k] = grid.cell_corner(corner, shift)[k] + h;
                    let d = col.offset(centre, at)[k];
                    let e = (d.abs() - h).max(0.0);
                    e * e < r2
                })
                .collect()
        });
        Self { hit }
    }

    #[inline]
    fn may_overlap(&self, coords: [usize; 3]) -> bool {
        self.hit[0][coords[0]] && self.hit[1][coords[1]] && self.hit[2][coords[2]]
    }
}

/// Particles per block of the collision pass: blocks hold whole cells; their size depends on the
/// particle count only (so that the order of every sum is independent of the thread count): 1/64 of
/// the particles, between 2¹¹ (small scenes still give the threads work) and 2¹⁵.
fn collide_block(n: usize) -> usize {
    (n / 64).clamp(1 << 11, 1 << 15)
}

/// Collide all cells (`cell_start` and `order` list each cell's particle slots, see
/// [`crate::grid::CellSort`]). Returns what the ghost particles of the wall and of the colloid
/// took up. The cells the colloid overlaps are collided after the others, together with the
/// colloid (`colloid_collide`).
pub fn collide_all(
    parts: &mut Particles,
    cell_start: &[u32],
    order: &[u32],
    pass: &CollisionPass,
) -> CollisionTransfer {
    let ncell = cell_start.len() - 1;
    let params = pass.params;
    let gather = Gather {
        grid: pass.grid,
        shift: pass.shift,
        ghost_count: PoissonTable::new(params.n),
        period: period_of(pass.grid),
        sigma: (params.kbt / params.m).sqrt(),
        rng: CounterRng::new(pass.seed, pass.step, Stream::CollisionVelocity),
        wall_rng: wall_ghost_rng(pass.seed, pass.step),
        colloid_rng: colloid_ghost_rng(pass.seed, pass.step),
        wall: pass.wall,
    };
    // Blocks of whole cells of about `collide_block` particles (fixed by the particle count, not
    // by the threads).
    let mut jobs = Vec::new();
    let mut first = 0;
    let block = collide_block(order.len());
    let mut next = block;
    for c in 1..=ncell {
        let s = cell_start[c] as usize;
        if s >= next || c == ncell {
            jobs.push((first, c));
            first = c;
            next = s + block;
        }
    }
    let vel = par::SharedVelocities::new(parts);
    let view = ParticleView {
        pos: [&parts.x, &parts.y, &parts.z],
        vel,
        id: &parts.id,
    };
    let grid = pass.grid;
    let rule = pass.rule;
    let m = params.m;
    let slabs = pass
        .colloid
        .map(|col| SphereSlabs::new(grid, pass.shift, col));
    let root = params.n.sqrt();
    let limits = [params.n - root, params.n, params.n + root];
    let size_class = |k: usize| limits.iter().filter(|&&b| k as f64 >= b).count();
    // Cells of up to LANE_CELL particles (ghosts included) are collided in batches, on AVX2 when
    // the processor has it; larger ones one by one (the same bits either way). Fluid cells go to
    // one of SIZE_CLASSES batches by their size, so that a batch's lanes have about the same length
    // (the vector kernel runs every lane to the longest: 75 % of its work is used at n = 10 with
    // cells taken in order, 91 % with the classes); the cut cells keep one batch of their own, so
    // that the wall's momentum is summed in cell order as before. Each cell's velocities are its
    // own, whichever batch it is in. The batches (9 KB each) are lent from job to job, and every
    // job leaves them empty.
    let new_batches = || {
        let classes: [Box<CellBatch>; SIZE_CLASSES] =
            std::array::from_fn(|_| CellBatch::new(gather.sigma));
        (classes, CellBatch::new(gather.sigma))
    };
    let blocks = par::map_init(jobs, new_batches, |(batches, cut_batch), (c0, c1)| {
        let [x, y, z] = view.pos;
        let id = view.id;
        let mut cell = CellScratch::default();
        let mut offsets: Vec<[f64; 3]> = Vec::new();
        let mut took = CollisionTransfer::default();
        // Collide a batch, store its velocities and note its first non-finite one.
        let flush = |batch: &mut CellBatch, took: &mut CollisionTransfer| {
            // SAFETY: the slots of the cells in the batch belong to this job alone.
            let bad = unsafe { batch.collide_and_store(rule, order, &vel, m, &mut took.wall) };
            note_non_finite(took, bad.map(|(k, c)| (id[order[k] as usize], c)));
        };
        let mut sphere_cells = Vec::new();
        let mut draws = DrawWindow::new(cell_start[c1] as usize);
        let period = gather.period;
        // Cell coordinates counted along (no integer division per cell).
        let mut next_coords = grid.cell_coords(c0);
        for c in c0..c1 {
            let coords = next_coords;
            next_coords[0] += 1;
            if next_coords[0] == grid.dims[0] {
                next_coords[0] = 0;
                next_coords[1] += 1;
                if next_coords[1] == grid.dims[1] {
                    next_coords[1] = 0;
                    next_coords[2] += 1;
                }
            }
            let s = cell_start[c] as usize;
            let e = cell_start[c + 1] as usize;
            let real = e - s;
            if real == 0 {
                continue;
            }
            debug_assert_eq!(coords, grid.cell_coords(c));
            if pass.colloid.is_some_and(|col| {
                slabs.as_ref().is_some_and(|s| s.may_overlap(coords))
                    && cell_overlaps_sphere(grid.cell_corner(coords, pass.shift), grid.lc, col)
            }) {
                sphere_cells.push(c as u32);
                continue;
            }
            let cut = pass
                .wall
                .is_some_and(|(_, cut)| cut.is_cut(coords[0], coords[1]));
            if real < 2 && !cut {
                continue;
            }
            let slots = &order[s..e];
            if let Some((wall, wall_cut)) = pass.wall.filter(|_| cut && real < LANE_CELL) {
                // The wall's ghosts go straight into the lane after the fluid particles, when the
                // lane holds them all (the candidates bound them; short of that, very rarely at
                // n = 10, the cell takes the scratch below with the same draws).
                let column = wall_cut.column(coords[0], coords[1]);
                let (mut words, candidates) =
                    ghost_candidates(&gather.wall_rng, c as u32, &column.count);
                if real + candidates <= LANE_CELL {
                    let normals = draws.get(&gather.rng, s, e);
                    let corner = grid.cell_corner(coords, pass.shift);
                    let pos = [x, y, z];
                    let (region, sigma) = (&column.candidates, gather.sigma);
                    let ghosts = |rows: &mut LaneRows| {
                        let identity = |p| p;
                        fill_ghosts_from(
                            rows, None, &mut words, candidates, corner, region, wall, identity,
                            sigma,
                        );
                    };
                    // SAFETY: the slots of this cell belong to this job alone.
                    unsafe {
                        if cell_wraps(coords, grid.dims, &period) {
                            cut_batch.push::<true>(
                                c as u32, s, slots, pos, &vel, normals, corner, &period, ghosts,
                            )
                        } else {
                            cut_batch.push::<false>(
                                c as u32, s, slots, pos, &vel, normals, corner, &period, ghosts,
                            )
                        }
                    };
                    if cut_batch.is_full() {
                        flush(cut_batch, &mut took);
                    }
                    continue;
                }
            }
            if !cut && real <= LANE_CELL {
                let normals = draws.get(&gather.rng, s, e);
                let corner = grid.cell_corner(coords, pass.shift);
                let pos = [x, y, z];
                let batch = &mut batches[size_class(real)];
                let no_ghosts = |_: &mut LaneRows| {};
                // SAFETY: the slots of this cell belong to this job alone.
                unsafe {
                    if cell_wraps(coords, grid.dims, &period) {
                        batch.push::<true>(
                            c as u32, s, slots, pos, &vel, normals, corner, &period, no_ghosts,
                        )
                    } else {
                        batch.push::<false>(
                            c as u32, s, slots, pos, &vel, normals, corner, &period, no_ghosts,
                        )
                    }
                };
                if batch.is_full() {
                    flush(batch, &mut took);
                }
            } else {
                let normals = draws.get(&gather.rng, s, e);
                let wall_end = gather.cell(
                    &mut cell,
                    &mut offsets,
                    c,
                    view,
                    slots,
                    ThermalDraws::Given(normals),
                    None,
                );
                if cell.len() <= LANE_CELL {
                    cut_batch.push_scratch(c as u32, s, real, wall_end, &cell);
                    if cut_batch.is_full() {
                        flush(cut_batch, &mut took);
                    }
                } else {
                    let before = ghost_sum(&cell.v[real..wall_end]);
                    collide_cell(rule, &mut cell);
                    let after = ghost_sum(&cell.v[real..wall_end]);
                    for k in 0..3 {
                        took.wall[k] += m * (after[k] - before[k]);
                    }
                    for (k, &i) in slots.iter().enumerate() {
                        // SAFETY: the slots of this cell belong to this job alone.
                        unsafe { vel.set(i as usize, cell.v[k]) };
                        if !cell.v[k].iter().all(|x| x.is_finite()) {
                            note_non_finite(&mut took, Some((id[i as usize], c as u32)));
                        }
                    }
                }
            }
        }
        for batch in batches.iter_mut().chain([cut_batch]) {
            flush(batch, &mut took);
        }
        (took, sphere_cells)
    });
    let mut total = CollisionTransfer::default();
    let mut sphere_cells = Vec::new();
    for (b, cells) in blocks {
        for k in 0..3 {
            total.wall[k] += b.wall[k];
        }
        if total.non_finite.is_none() {
            total.non_finite = b.non_finite;
        }
        sphere_cells.extend(cells);
    }
    if let Some(col) = pass.colloid {
        let clock = std::time::Instant::now();
        let t = crate::colloid_collide::collide_sphere_cells(
            parts,
            cell_start,
            order,
            &sphere_cells,
            &gather,
            col,
            rule,
            m,
        );
        for k in 0..3 {
            total.wall[k] += t.wall[k];
        }
        total.colloid = t.colloid;
        if total.non_finite.is_none() {
            total.non_finite = t.non_finite;
        }
        total.sphere_seconds = clock.elapsed().as_secs_f64();
    }
    total
}

/// Batches of fluid cells by size in [`collide_all`]: below n − √n, below n, below n + √n, the rest.
const SIZE_CLASSES: usize = 4;

/// Keep the non-finite velocity `bad` (particle id, cell) if it is the first in cell order so far
/// (batched cells are collided after cells that follow them).
fn note_non_finite(took: &mut CollisionTransfer, bad: Option<(u32, u32)>) {
    if let Some(b) = bad {
        if took.non_finite.is_none_or(|t| b.1 < t.1) {
            took.non_finite = Some(b);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::cell::*;
    use nalgebra::Vector3;

    /// The slab filter passes every cell the exact test finds overlapping the sphere, and few
    /// others: spheres anywhere in a periodic box (also across its ends), of radii from below a cell
    /// to a third of the box, under random shifts.
    #[test]
    fn sphere_slabs_pass_every_overlapping_cell() {
        use crate::colloid::{Colloid, ColloidMode};
        let grid = Grid::new(1.0, [12, 9, 16]);
        let mut seed = 9u64;
        let (mut overlapping, mut passed, mut cells) = (0, 0, 0);
        for _ in 0..60 {
            let radius = 0.3 + 4.0 * lcg(&mut seed);
            let at = [0, 1, 2].map(|k| grid.len[k] * lcg(&mut seed));
            let colloid = Colloid::new(radius, 1.0, ColloidMode::Free, at).unwrap();
            let col = ColloidView {
                colloid,
                periodic: [true; 3],
                len: grid.len,
                margin: 0.0,
            };
            let shift = [0, 1, 2].map(|_| lcg(&mut seed) - 0.5);
            let slabs = SphereSlabs::new(&grid, shift, &col);
            for c in 0..grid.cell_count() {
                let coords = grid.cell_coords(c);
                let exact = cell_overlaps_sphere(grid.cell_corner(coords, shift), grid.lc, &col);
                let may = slabs.may_overlap(coords);
                assert!(
                    may || !exact,
                    "cell {coords:?}, sphere {at:?} radius {radius}"
                );
                overlapping += exact as usize;
                passed += may as usize;
                cells += 1;
            }
        }
        assert!(overlapping > 100 && passed < 3 * overlapping && passed * 4 < cells);
    }

    /// The window gives every slot of every cell its draws, across refills (cells of 1 to 40
    /// slots, one past the window's end now and then) and up to the job's end.
    #[test]
    fn draw_window_gives_each_slot_its_draws() {
        let rng = CounterRng::new(3, 8, Stream::CollisionVelocity);
        let mut seed = 1u64;
        let (start, end) = (100, 2900);
        let mut w = DrawWindow::new(end);
        let mut s = start;
        while s < end {
            let e = (s + 1 + (lcg(&mut seed) * 40.0) as usize).min(end);
            let got = w.get(&rng, s, e).to_vec();
            for (k, g) in (s..e).zip(&got) {
                let want = rng.normal3(k as u64);
                assert_eq!(g.map(f64::to_bits), want.map(f64::to_bits), "slot {k}");
            }
            assert!(w.hi <= end);
            s = e;
        }
    }
    use crate::geometry::PeriodicBox;

    pub(crate) fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64) / (1u64 << 53) as f64
    }

    fn random_cell(n: usize, seed: u64) -> CellScratch {
        let mut s = seed;
        let mut cell = CellScratch::default();
        for _ in 0..n {
            let rel = [lcg(&mut s), lcg(&mut s), lcg(&mut s)];
            let v = [lcg(&mut s) - 0.5, lcg(&mut s) + 0.2, lcg(&mut s) - 0.1];
            let r = [lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, lcg(&mut s) - 0.5];
            cell.push(rel, v, r);
        }
        cell
    }

    fn momentum(c: &CellScratch) -> Vector3<f64> {
        c.v.iter().map(|v| Vector3::from(*v)).sum()
    }

    fn angular_momentum_about_com(c: &CellScratch) -> Vector3<f64> {
        let rc: Vector3<f64> = c
            .rel
            .iter()
            .map(|r| Vector3::from(*r))
            .sum::<Vector3<f64>>()
            / c.len() as f64;
        (0..c.len())
            .map(|i| (Vector3::from(c.rel[i]) - rc).cross(&Vector3::from(c.v[i])))
            .sum()
    }

    #[test]
    fn relative_positions_take_the_nearest_image_as_locate_does() {
        // A periodic grid whose shifted cell wraps around the box end: positions near L and near
        // 0 belong to the same cell; both must come out relative to the one corner.
        let grid = Grid::new(1.0, [4, 4, 4]);
        let shift = [0.3, -0.2, 0.45];
        let period = period_of(&grid);
        for coords in [[3, 0, 3], [0, 0, 0], [1, 2, 3]] {
            let corner = grid.cell_corner(coords, shift);
            let scratch = random_cell(200, 9);
            for r in &scratch.rel {
                let p = [0, 1, 2].map(|k| PeriodicBox::wrap(corner[k] + r[k], grid.len[k]));
                let at = grid.locate(p, shift);
                assert_eq!(grid.cell_coords(at.cell as usize), coords);
                let rel = relative_to_corner(p, corner, &period);
                for k in 0..3 {
                    assert!((rel[k] - r[k]).abs() < 1e-12, "{rel:?} vs {r:?}");
                    assert!(
                        (rel[k] - at.rel[k]).abs() < 1e-12,
                        "{rel:?} vs {:?}",
                        at.rel
                    );
                }
            }
        }
    }

    #[test]
    fn hand_made_cell_matches_formula() {
        // Three particles at known positions with zero thermal draws: the rule reduces to the
        // projection onto rigid motion, v' = u_c + Θ⁻¹L × r_ic, which for these positions we write
        // out by hand.
        let mut cell = CellScratch::default();
        cell.push([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]);
        cell.push([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0; 3]);
        cell.push([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0; 3]);
        collide_cell(CollisionRule::AtPlusA, &mut cell);
        // r_c = (1/3, 1/3, 0); u_c = (1/3, 1/3, 1/3).
        // r_ic: (-1/3,-1/3,0), (2/3,-1/3,0), (-1/3,2/3,0).
        // L = Σ r_ic × v_i = (0,0,1/3) + (0,0,2/3) + (2/3,1/3,0) = (2/3, 1/3, 1).
        // Θ: Σx² = 2/3, Σy² = 2/3, Σxy = -1/3 → Θ = [[2/3, 1/3, 0], [1/3, 2/3, 0], [0, 0, 4/3]].
        // Θ⁻¹L: the 2×2 block has inverse [[2, -1], [-1, 2]], so Ω = (1, 0, 3/4).
        let omega = Vector3::new(1.0, 0.0, 0.75);
        let u_c = Vector3::new(1.0, 1.0, 1.0) / 3.0;
        let ric = [
            Vector3::new(-1.0, -1.0, 0.0) / 3.0,
            Vector3::new(2.0, -1.0, 0.0) / 3.0,
            Vector3::new(-1.0, 2.0, 0.0) / 3.0,
        ];
        for i in 0..3 {
            let expect = u_c + omega.cross(&ric[i]);
            let got = Vector3::from(cell.v[i]);
            assert!(
                (got - expect).norm() < 1e-14,
                "particle {i}: {got} vs {expect}"
            );
        }
    }

    #[test]
    fn at_minus_a_formula() {
        let mut cell = random_cell(5, 9);
        let before = cell.clone();
        collide_cell(CollisionRule::AtMinusA, &mut cell);
        let u_c = momentum(&before) / 5.0;
        let mean_ran: Vector3<f64> = before
            .vran
            .iter()
            .map(|v| Vector3::from(*v))
            .sum::<Vector3<f64>>()
            / 5.0;
        for i in 0..5 {
            let expect = u_c + Vector3::from(before.vran[i]) - mean_ran;
            assert!((Vector3::from(cell.v[i]) - expect).norm() < 1e-14);
        }
    }

    #[test]
    fn every_cell_conserves_momentum_and_at_plus_a_angular_momentum() {
        for n in 2..40 {
            for seed in 0..20 {
                let mut cell = random_cell(n, seed * 131 + n as u64);
                let p0 = momentum(&cell);
                let l0 = angular_momentum_about_com(&cell);
                collide_cell(CollisionRule::AtPlusA, &mut cell);
                let dp = (momentum(&cell) - p0).norm();
                let dl = (angular_momentum_about_com(&cell) - l0).norm();
                assert!(dp <= 1e-12 * (1.0 + p0.norm()), "n={n}: dp={dp}");
                assert!(dl <= 1e-9 * (1.0 + l0.norm()), "n={n} seed={seed}: dL={dl}");
            }
        }
    }

    #[test]
    fn at_minus_a_does_not_conserve_angular_momentum() {
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let mut cell = random_cell(10, seed);
            let l0 = angular_momentum_about_com(&cell);
            collide_cell(CollisionRule::AtMinusA, &mut cell);
            worst = worst.max((angular_momentum_about_com(&cell) - l0).norm());
        }
        assert!(worst > 1e-2, "AT-a kept the angular momentum: {worst}");
    }

    #[test]
    fn empty_and_single_particle_cells_are_unchanged() {
        let mut empty = CellScratch::default();
        collide_cell(CollisionRule::AtPlusA, &mut empty);
        assert!(empty.is_empty());
        for rule in [CollisionRule::AtPlusA, CollisionRule::AtMinusA] {
            let mut one = random_cell(1, 3);
            let before = one.v.clone();
            collide_cell(rule, &mut one);
            assert_eq!(one.v, before);
        }
    }

    #[test]
    fn two_particle_cell_uses_pseudo_inverse() {
        for seed in 0..50 {
            let mut cell = random_cell(2, seed);
            let p0 = momentum(&cell);
            let l0 = angular_momentum_about_com(&cell);
            collide_cell(CollisionRule::AtPlusA, &mut cell);
            assert!(cell.v.iter().flatten().all(|x| x.is_finite()));
            assert!((momentum(&cell) - p0).norm() < 1e-12);
            assert!((angular_momentum_about_com(&cell) - l0).norm() < 1e-10);
        }
    }

    #[test]
    fn collinear_and_coincident_particles_stay_finite() {
        // Three particles on a line (Θ singular) and two at the same point (Θ = 0).
        let mut line = CellScratch::default();
        for k in 0..3 {
            let t = 0.2 + 0.3 * k as f64;
            line.push(
                [t, 2.0 * t * 0.4, 0.1],
                [k as f64, 1.0, -1.0],
                [0.1, -0.2, 0.3 * k as f64],
            );
        }
        let l0 = angular_momentum_about_com(&line);
        collide_cell(CollisionRule::AtPlusA, &mut line);
        assert!(line.v.iter().flatten().all(|x| x.is_finite()));
        assert!((angular_momentum_about_com(&line) - l0).norm() < 1e-9);
        let mut same = CellScratch::default();
        same.push([0.5; 3], [1.0, 0.0, 0.0], [0.3, 0.1, 0.0]);
        same.push([0.5; 3], [-1.0, 2.0, 0.0], [0.0, 0.2, 0.1]);
        collide_cell(CollisionRule::AtPlusA, &mut same);
        assert!(same.v.iter().flatten().all(|x| x.is_finite()));
        assert!((momentum(&same) - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-14);
    }
}
