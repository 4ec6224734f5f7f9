//! Ghost particles of the channel wall (SPEC §3; Lamura et al., Europhys. Lett. 56, 319 (2001)):
//! every cell of the shifted grid that the wall cuts is filled, in its part outside the fluid, with
//! ghost particles at the mean density n. They have explicit random positions (the +a rule needs
//! them) and Gaussian velocities of variance kBT/m about the wall velocity, take part in the
//! collision only, and whatever momentum they gain is the wall's.
//!
//! Filling: N ~ Poisson(n V_box / lc³) candidate points uniform in a box B of the cell that holds
//! its whole outside part, of which those outside the fluid are kept. The kept number is then
//! Poisson with mean n V_out / lc³ and the kept points are uniform in the outside part: exactly an
//! ideal gas of density n there, without computing V_out. For the wall, B is the cell's column
//! cut down to the bounding rectangle of the cross-section's part outside the circle (on average
//! 62 % of the cell where the outside part is 50 %, at R = 20 lc: fewer candidates rejected); for
//! the colloid it is the whole cell. Only cut cells that hold at least one fluid particle are
//! filled (a cell of ghosts alone has no effect on the fluid).

use crate::cell::CellScratch;
use crate::geometry::{Cylinder, Wall};
use crate::grid::Grid;
use crate::rng::{uniform_open, CounterRng, PoissonTable, Stream, WordStream};

/// The box of a cell in which its ghost candidates are drawn: [lo, lo + width] per axis, relative
/// to the cell's corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidateBox {
    pub lo: [f64; 3],
    pub width: [f64; 3],
}

impl CandidateBox {
    /// The whole cell of side `lc` (lo = 0: the candidates are the same numbers as
    /// `uniform · lc`).
    pub fn cell(lc: f64) -> Self {
        Self {
            lo: [0.0; 3],
            width: [lc; 3],
        }
    }
}

/// A column the wall cuts: the box of its cells' candidates and the Poisson table of their number.
#[derive(Debug, Clone)]
pub struct CutColumn {
    pub candidates: CandidateBox,
    pub count: PoissonTable,
}

/// Which columns (ix, iy) of the shifted grid the cylinder wall cuts, for one step, with each cut
/// column's [`CutColumn`].
#[derive(Debug, Default, Clone)]
pub struct WallCut {
    /// Per column: its index in `columns`, or [`NOT_CUT`].
    column_of: Vec<u32>,
    /// The cut columns' boxes and tables (the first `used`; kept from step to step for their
    /// storage).
    columns: Vec<CutColumn>,
    used: usize,
    nx: usize,
}

const NOT_CUT: u32 = u32::MAX;

/// The interval of [a0, a1] (a0 < a1) that holds every a with a² + b² > r² for some b of a range
/// whose largest |b| is `far_b`: all of it when far_b ≥ r, else its part beyond ±√(r² − far_b²).
/// The bound √(r² − far_b²) is lowered by 10⁻⁷ r, far more than its rounding (at most about
/// 2·10⁻⁸ r when r² − far_b² is near 0), so that no outside point is left out of the interval.
fn outside_interval(a0: f64, a1: f64, far_b: f64, r: f64) -> (f64, f64) {
    let rest = r * r - far_b * far_b;
    if rest <= 0.0 {
        return (a0, a1);
    }
    let s = rest.sqrt() - 1e-7 * r;
    if s <= 0.0 {
        return (a0, a1);
    }
    match (a0 < -s, a1 > s) {
        (true, false) => (a0, a1.min(-s)),
        (false, true) => (a0.max(s), a1),
        // Both sides (a range across the axis), or neither (not cut): the whole range.
        _ => (a0, a1),
    }
}

impl WallCut {
    /// Mark the cut columns of `grid` shifted by `shift`: a column is cut when its square
    /// cross-section has points both inside and outside the circle r = R. Each cut column gets
    /// the bounding rectangle of its cross-section's outside part (the whole length lc along z)
    /// and the Poisson table of the candidates' number at `density` per cell volume in that box.
    pub fn prepare(&mut self, grid: &Grid, shift: [f64; 3], wall: &Cylinder, density: f64) {
        let (nx, ny) = (grid.dims[0], grid.dims[1]);
        let lc = grid.lc;
        self.nx = nx;
        self.column_of.clear();
        self.column_of.resize(nx * ny, NOT_CUT);
        self.used = 0;
        let r = wall.radius;
        let r2 = r * r;
        for iy in 0..ny {
            for ix in 0..nx {
                let c = grid.cell_corner([ix, iy, 0], shift);
                let (x0, x1) = (c[0], c[0] + lc);
                let (y0, y1) = (c[1], c[1] + lc);
                let near_x = 0.0f64.clamp(x0, x1);
                let near_y = 0.0f64.clamp(y0, y1);
                let far_x = x0.abs().max(x1.abs());
                let far_y = y0.abs().max(y1.abs());
                let d_near = near_x * near_x + near_y * near_y;
                let d_far = far_x * far_x + far_y * far_y;
                if !(d_near < r2 && d_far > r2) {
                    continue;
                }
                let (bx0, bx1) = outside_interval(x0, x1, far_y, r);
                let (by0, by1) = outside_interval(y0, y1, far_x, r);
                let candidates = CandidateBox {
                    lo: [bx0 - x0, by0 - y0, 0.0],
                    width: [bx1 - bx0, by1 - by0, lc],
                };
                let mean = density * (candidates.width[0] / lc) * (candidates.width[1] / lc);
                if self.used == self.columns.len() {
                    self.columns.push(CutColumn {
                        candidates,
                        count: PoissonTable::new(mean),
                    });
                } else {
                    let column = &mut self.columns[self.used];
                    column.candidates = candidates;
                    column.count.reset(mean);
                }
                self.column_of[ix + nx * iy] = self.used as u32;
                self.used += 1;
            }
        }
    }

    #[inline(always)]
    pub fn is_cut(&self, ix: usize, iy: usize) -> bool {
        self.column_of[ix + self.nx * iy] != NOT_CUT
    }

    /// The box and count of the candidates of cut column (ix, iy).
    #[inline(always)]
    pub fn column(&self, ix: usize, iy: usize) -> &CutColumn {
        &self.columns[self.column_of[ix + self.nx * iy] as usize]
    }

    /// Number of cut columns (for reports).
    pub fn cut_columns(&self) -> usize {
        self.used
    }
}

/// Where ghost particles are written: a cell's scratch, or the rows of a lane of the vector
/// collision after the cell's fluid particles (`collide_lanes::LaneRows`).
pub trait GhostRows {
    /// Append one ghost: position relative to the cell's corner, velocity, thermal draw.
    fn push_ghost(&mut self, rel: [f64; 3], v: [f64; 3], vran: [f64; 3]);
}

impl GhostRows for CellScratch {
    #[inline]
    fn push_ghost(&mut self, rel: [f64; 3], v: [f64; 3], vran: [f64; 3]) {
        self.push(rel, v, vran);
    }
}

/// The word stream of the ghosts of cell `cell` and the number of their candidates (drawn first
/// from it, by `count`): at most that many ghosts follow, which lets a caller choose where they
/// go before any is drawn.
#[inline]
pub fn ghost_candidates<'a>(
    rng: &'a CounterRng,
    cell: u32,
    count: &PoissonTable,
) -> (WordStream<'a>, usize) {
    let mut words = WordStream::prefilled(rng, cell as u64);
    let candidates = words.poisson_from(count);
    (words, candidates as usize)
}

/// Append to `rows` the ghost particles of cell `cell` (lower corner `corner`, world frame)
/// that lie inside the solid of `solid` (the wall's outside, or the colloid's inside), drawn as
/// candidates uniform in `region` of the cell (which must hold the cell's whole part inside the
/// solid), their number from `count` (the Poisson table of the density per cell volume times the
/// region's volume), with velocities of the solid's surface motion plus Gaussian noise of standard
/// deviation `sigma` = (kBT/m)^½ per component. `frame` maps a world point to the frame of `solid`
/// (identity for the wall; offset from the centre, nearest periodic image, for the colloid); the
/// ghosts' positions in that frame are appended to `positions` when given (the colloid needs them
/// for its angular momentum). Returns how many ghosts were added.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn fill_ghosts<W: Wall, R: GhostRows>(
    rows: &mut R,
    positions: Option<&mut Vec<[f64; 3]>>,
    cell: u32,
    corner: [f64; 3],
    region: &CandidateBox,
    solid: &W,
    frame: impl Fn([f64; 3]) -> [f64; 3],
    count: &PoissonTable,
    sigma: f64,
    rng: &CounterRng,
) -> usize {
    let (mut words, candidates) = ghost_candidates(rng, cell, count);
    fill_ghosts_from(
        rows, positions, &mut words, candidates, corner, region, solid, frame, sigma,
    )
}

/// [`fill_ghosts`] from the word stream and candidate count of [`ghost_candidates`].
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn fill_ghosts_from<W: Wall, R: GhostRows>(
    rows: &mut R,
    mut positions: Option<&mut Vec<[f64; 3]>>,
    words: &mut WordStream,
    candidates: usize,
    corner: [f64; 3],
    region: &CandidateBox,
    solid: &W,
    frame: impl Fn([f64; 3]) -> [f64; 3],
    sigma: f64,
) -> usize {
    let mut added = 0;
    let (lo, width) = (region.lo, region.width);
    let zig = crate::rng::Ziggurat::get();
    for _ in 0..candidates {
        // A candidate's 3 position words and, outside, its 6 normals' words (when each falls
        // inside its rectangle, as 91 % of ghosts' do) read at once; the same words and numbers
        // as the draws one by one below, without a test per word. Sphere scene, one process,
        // four runs of 24 pairs of 4-step blocks: collision −1.2 ± 0.2 ns per particle-step on
        // 2 threads, −2.5 ± 1.1 on 1 (Intel guest, December 2026). The two ways as one loop,
        // the words' source chosen per draw, measured no faster than the one-by-one draws.
        if let Some(w) = words.peek::<9>() {
            let rel = [0, 1, 2].map(|k| lo[k] + uniform_open(w[k]) * width[k]);
            let p = frame([corner[0] + rel[0], corner[1] + rel[1], corner[2] + rel[2]]);
            if !solid.is_outside(p) {
                words.skip(3);
                continue;
            }
            let u = solid.surface_velocity(p);
            let normals = zig.rectangle_draws::<6>(&[w[3], w[4], w[5], w[6], w[7], w[8]]);
            let g = match normals {
                Some(g) => {
                    words.skip(9);
                    g
                }
                None => {
                    words.skip(3);
                    std::array::from_fn(|_| words.normal())
                }
            };
            let v = [0, 1, 2].map(|k| u[k] + sigma * g[k]);
            let vran = [0, 1, 2].map(|k| sigma * g[3 + k]);
            rows.push_ghost(rel, v, vran);
            if let Some(out) = positions.as_deref_mut() {
                out.push(p);
            }
            added += 1;
            continue;
        }
        let rel = [0, 1, 2].map(|k| lo[k] + words.uniform() * width[k]);
        let p = frame([corner[0] + rel[0], corner[1] + rel[1], corner[2] + rel[2]]);
        if solid.is_outside(p) {
            let u = solid.surface_velocity(p);
            let v = [
                u[0] + sigma * words.normal(),
                u[1] + sigma * words.normal(),
                u[2] + sigma * words.normal(),
            ];
            let vran = [
                sigma * words.normal(),
                sigma * words.normal(),
                sigma * words.normal(),
            ];
            rows.push_ghost(rel, v, vran);
            if let Some(out) = positions.as_deref_mut() {
                out.push(p);
            }
            added += 1;
        }
    }
    added
}

/// The random stream of the wall ghosts of `step`.
pub fn wall_ghost_rng(seed: u64, step: u64) -> CounterRng {
    CounterRng::new(seed, step, Stream::WallGhost)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cut_columns_form_a_ring() {
        let lc = 1.0;
        let wall = Cylinder::new(5.0, 4.0, lc).unwrap();
        let grid = Grid::channel(lc, 5.0, 4.0);
        let mut cut = WallCut::default();
        cut.prepare(&grid, [0.3, -0.2, 0.1], &wall, 10.0);
        let n = cut.cut_columns();
        // A ring of width ~1 cell around a circle of circumference 2π·5 ≈ 31.4: between ~30 and ~60.
        assert!((28..=64).contains(&n), "{n} cut columns");
        // The column through the axis is not cut.
        let centre = grid.locate([0.0, 0.0, 0.5], [0.3, -0.2, 0.1]);
        let [ix, iy, _] = grid.cell_coords(centre.cell as usize);
        assert!(!cut.is_cut(ix, iy));
    }

    /// The length of [x0, x1] outside the circle of radius r at height y.
    fn outside_length(x0: f64, x1: f64, y: f64, r: f64) -> f64 {
        if y.abs() >= r {
            return x1 - x0;
        }
        let s = (r * r - y * y).sqrt();
        (x1.min(-s) - x0).max(0.0) + (x1 - x0.max(s)).max(0.0)
    }

    #[test]
    fn candidate_boxes_hold_every_outside_point_and_cut_the_rest() {
        // Every point of a cut column's square outside the wall lies in its candidates' box, and
        // the boxes leave out a good part of the inside (else they would save nothing).
        for (r, lc, shift) in [
            (5.0, 1.0, [0.3, -0.2, 0.1]),
            (25.0, 1.25, [-0.41, 0.07, 0.0]),
            (3.0, 1.0, [0.0, 0.0, 0.0]),
        ] {
            let wall = Cylinder::new(r, 2.0 * lc, lc).unwrap();
            let grid = Grid::channel(lc, r, 2.0 * lc);
            let mut cut = WallCut::default();
            cut.prepare(&grid, shift, &wall, 10.0);
            let (mut boxes, mut outside, mut columns) = (0.0, 0.0, 0);
            for iy in 0..grid.dims[1] {
                for ix in 0..grid.dims[0] {
                    if !cut.is_cut(ix, iy) {
                        continue;
                    }
                    let corner = grid.cell_corner([ix, iy, 0], shift);
                    let b = cut.column(ix, iy).candidates;
                    assert!((0..2)
                        .all(|k| b.lo[k] >= 0.0 && b.lo[k] + b.width[k] <= lc * (1.0 + 1e-12)));
                    assert_eq!((b.lo[2], b.width[2]), (0.0, lc));
                    let m = 400;
                    for j in 0..=m {
                        for i in 0..=m {
                            let rel = [i as f64 * lc / m as f64, j as f64 * lc / m as f64];
                            let p = [corner[0] + rel[0], corner[1] + rel[1], 0.0];
                            if wall.is_outside(p) {
                                assert!(
                                    (0..2).all(
                                        |k| rel[k] >= b.lo[k] && rel[k] <= b.lo[k] + b.width[k]
                                    ),
                                    "R = {r}: column ({ix}, {iy}) leaves out {rel:?} of {b:?}"
                                );
                            }
                        }
                    }
                    boxes += b.width[0] * b.width[1] / (lc * lc);
                    let rows = 2000;
                    for j in 0..rows {
                        let y = corner[1] + (j as f64 + 0.5) * lc / rows as f64;
                        outside +=
                            outside_length(corner[0], corner[0] + lc, y, r) / (lc * rows as f64);
                    }
                    columns += 1;
                }
            }
            let (boxes, outside) = (boxes / columns as f64, outside / columns as f64);
            // On average the outside part is half a cut cell; the boxes hold about 60 %.
            assert!(
                boxes > outside && boxes < 0.75,
                "R = {r}: boxes {boxes}, outside {outside}"
            );
        }
    }

    #[test]
    fn ghosts_are_the_draws_one_by_one() {
        // fill_ghosts reads 9 words at once where it can; the numbers must be those of the
        // stream's words drawn one at a time (3 uniforms in the box, then 6 normals for a kept
        // candidate).
        let wall = Cylinder::new(5.0, 4.0, 1.0).unwrap();
        let corner = [4.5, -0.5, 0.0];
        let region = CandidateBox {
            lo: [0.25, 0.0, 0.0],
            width: [0.75, 1.0, 1.0],
        };
        let rng = wall_ghost_rng(11, 7);
        let count = PoissonTable::new(10.0);
        let (sigma, mut kept) = (0.7, 0);
        for c in 0..4000u32 {
            let mut fast = CellScratch::default();
            let mut at = Vec::new();
            let n = fill_ghosts(
                &mut fast,
                Some(&mut at),
                c,
                corner,
                &region,
                &wall,
                |p| p,
                &count,
                sigma,
                &rng,
            );
            let mut slow = CellScratch::default();
            let (mut words, candidates) = ghost_candidates(&rng, c, &count);
            for _ in 0..candidates {
                let rel = [0, 1, 2].map(|k| region.lo[k] + words.uniform() * region.width[k]);
                let p = [0, 1, 2].map(|k| corner[k] + rel[k]);
                if wall.is_outside(p) {
                    let u = wall.surface_velocity(p);
                    let v = [0, 1, 2].map(|k| u[k] + sigma * words.normal());
                    let vran = [0; 3].map(|_| sigma * words.normal());
                    slow.push(rel, v, vran);
                }
            }
            assert_eq!((fast.rel.len(), at.len()), (n, n));
            assert_eq!(
                (&fast.rel, &fast.v, &fast.vran),
                (&slow.rel, &slow.v, &slow.vran)
            );
            kept += n;
        }
        // Enough ghosts that rejected normals and refills were met (a ghost's normals are all
        // inside their rectangles 91 % of the time; a refill comes every 64 words).
        assert!(kept > 10_000, "{kept}");
    }

    #[test]
    fn whole_cell_candidates_are_the_uniforms_times_lc() {
        // The colloid's ghosts draw in the whole cell: lo = 0 adds nothing to u · lc.
        let b = CandidateBox::cell(1.25);
        for w in [0u32, 1, 12345, u32::MAX] {
            let u = uniform_open(w);
            assert_eq!((b.lo[0] + u * b.width[0]).to_bits(), (u * 1.25).to_bits());
        }
    }

    #[test]
    fn ghosts_fill_only_the_outside_of_every_cut_column_at_density_n() {
        // Each cut column's cells, drawn with its box and count as the collision draws them, hold
        // on average n times the outside part's volume (per cell volume), in every column.
        let (r, lc, n) = (5.0, 1.0, 10.0);
        let wall = Cylinder::new(r, 4.0, lc).unwrap();
        let grid = Grid::channel(lc, r, 4.0);
        let shift = [0.3, -0.2, 0.1];
        let mut cut = WallCut::default();
        cut.prepare(&grid, shift, &wall, n);
        let rng = wall_ghost_rng(3, 0);
        let cells = 1500u32;
        let mut scratch = CellScratch::default();
        let (mut total, mut expect_total, mut id) = (0usize, 0.0, 0u32);
        for iy in 0..grid.dims[1] {
            for ix in 0..grid.dims[0] {
                if !cut.is_cut(ix, iy) {
                    continue;
                }
                let corner = grid.cell_corner([ix, iy, 0], shift);
                let column = cut.column(ix, iy);
                let mut here = 0usize;
                for _ in 0..cells {
                    scratch.clear();
                    here += fill_ghosts(
                        &mut scratch,
                        None,
                        id,
                        corner,
                        &column.candidates,
                        &wall,
                        |p| p,
                        &column.count,
                        1.0,
                        &rng,
                    );
                    id += 1;
                    for rel in &scratch.rel {
                        let p = [0, 1, 2].map(|k| corner[k] + rel[k]);
                        assert!(wall.is_outside(p));
                    }
                }
                let rows = 20_000;
                let outside: f64 = (0..rows)
                    .map(|j| {
                        let y = corner[1] + (j as f64 + 0.5) * lc / rows as f64;
                        outside_length(corner[0], corner[0] + lc, y, r) / (lc * rows as f64)
                    })
                    .sum();
                let expect = n * outside * cells as f64;
                // The count is Poisson: 6 standard deviations per column (about 40 columns).
                assert!(
                    (here as f64 - expect).abs() < 6.0 * expect.sqrt().max(1.0),
                    "column ({ix}, {iy}): {here} ghosts against {expect}"
                );
                total += here;
                expect_total += expect;
            }
        }
        assert!(
            (total as f64 - expect_total).abs() < 5.0 * expect_total.sqrt(),
            "{total} vs {expect_total}"
        );
    }
}
