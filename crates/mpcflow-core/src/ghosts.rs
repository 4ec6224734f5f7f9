//! Ghost particles of the channel wall (SPEC §3; Lamura et al., Europhys. Lett. 56, 319 (2001)):
//! every cell of the shifted grid that the wall cuts is filled, in its part outside the fluid, with
//! ghost particles at the mean density n. They have explicit random positions (the +a rule needs
//! them) and Gaussian velocities of variance kBT/m about the wall velocity, take part in the
//! collision only, and whatever momentum they gain is the wall's.
//!
//! Filling: N ~ Poisson(n) candidate points uniform in the whole cell, of which those outside the
//! fluid are kept. The kept number is then Poisson with mean n V_out / lc³ and the kept points are
//! uniform in the outside part: exactly an ideal gas of density n there, without computing V_out.
//! Only cut cells that hold at least one fluid particle are filled (a cell of ghosts alone has no
//! effect on the fluid).

use crate::collide::CellScratch;
use crate::geometry::{Cylinder, Wall};
use crate::grid::Grid;
use crate::rng::{uniform_open, CounterRng, PoissonTable, Stream, WordStream};

/// Which columns (ix, iy) of the shifted grid the cylinder wall cuts, for one step.
#[derive(Debug, Default, Clone)]
pub struct WallCut {
    cut: Vec<bool>,
    nx: usize,
}

impl WallCut {
    /// Mark the cut columns of `grid` shifted by `shift`: a column is cut when its square
    /// cross-section has points both inside and outside the circle r = R.
    pub fn prepare(&mut self, grid: &Grid, shift: [f64; 3], wall: &Cylinder) {
        let (nx, ny) = (grid.dims[0], grid.dims[1]);
        self.nx = nx;
        self.cut.clear();
        self.cut.resize(nx * ny, false);
        let r2 = wall.radius * wall.radius;
        for iy in 0..ny {
            for ix in 0..nx {
                let c = grid.cell_corner([ix, iy, 0], shift);
                let (x0, x1) = (c[0], c[0] + grid.lc);
                let (y0, y1) = (c[1], c[1] + grid.lc);
                let near_x = 0.0f64.clamp(x0, x1);
                let near_y = 0.0f64.clamp(y0, y1);
                let far_x = x0.abs().max(x1.abs());
                let far_y = y0.abs().max(y1.abs());
                let d_near = near_x * near_x + near_y * near_y;
                let d_far = far_x * far_x + far_y * far_y;
                self.cut[ix + nx * iy] = d_near < r2 && d_far > r2;
            }
        }
    }

    #[inline(always)]
    pub fn is_cut(&self, ix: usize, iy: usize) -> bool {
        self.cut[ix + self.nx * iy]
    }

    /// Number of cut columns (for reports).
    pub fn cut_columns(&self) -> usize {
        self.cut.iter().filter(|&&c| c).count()
    }
}

/// Where ghost particles are written: a cell's scratch, or the rows of a lane of the vector
/// collision after the cell's fluid particles ([`crate::collide_lanes::LaneRows`]).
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
/// that lie inside the solid of `solid` (the wall's outside, or the colloid's inside), at the
/// density per cell volume of `count` (the Poisson table of the candidates' number), with velocities of the solid's surface motion plus Gaussian
/// noise of standard deviation `sigma` = (kBT/m)^½ per component. `frame` maps a world point to
/// the frame of `solid` (identity for the wall; offset from the centre, nearest periodic image, for
/// the colloid); the ghosts' positions in that frame are appended to `positions` when given (the
/// colloid needs them for its angular momentum). Returns how many ghosts were added.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn fill_ghosts<W: Wall, R: GhostRows>(
    rows: &mut R,
    positions: Option<&mut Vec<[f64; 3]>>,
    cell: u32,
    corner: [f64; 3],
    lc: f64,
    solid: &W,
    frame: impl Fn([f64; 3]) -> [f64; 3],
    count: &PoissonTable,
    sigma: f64,
    rng: &CounterRng,
) -> usize {
    let (mut words, candidates) = ghost_candidates(rng, cell, count);
    fill_ghosts_from(
        rows, positions, &mut words, candidates, corner, lc, solid, frame, sigma,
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
    lc: f64,
    solid: &W,
    frame: impl Fn([f64; 3]) -> [f64; 3],
    sigma: f64,
) -> usize {
    let mut added = 0;
    let zig = crate::rng::Ziggurat::get();
    for _ in 0..candidates {
        // A candidate's 3 position words and, outside, its 6 normals' words (when each falls
        // inside its rectangle, as 91 % of ghosts' do) read at once; the same words and numbers
        // as the draws one by one below, without a test per word. Sphere scene, one process,
        // four runs of 24 pairs of 4-step blocks: collision −1.2 ± 0.2 ns per particle-step on
        // 2 threads, −2.5 ± 1.1 on 1 (Intel guest, December 2026). The two ways as one loop,
        // the words' source chosen per draw, measured no faster than the one-by-one draws.
        if let Some(w) = words.peek::<9>() {
            let rel = [
                uniform_open(w[0]) * lc,
                uniform_open(w[1]) * lc,
                uniform_open(w[2]) * lc,
            ];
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
        let rel = [
            words.uniform() * lc,
            words.uniform() * lc,
            words.uniform() * lc,
        ];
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
        cut.prepare(&grid, [0.3, -0.2, 0.1], &wall);
        let n = cut.cut_columns();
        // A ring of width ~1 cell around a circle of circumference 2π·5 ≈ 31.4: between ~30 and ~60.
        assert!((28..=64).contains(&n), "{n} cut columns");
        // The column through the axis is not cut.
        let centre = grid.locate([0.0, 0.0, 0.5], [0.3, -0.2, 0.1]);
        let [ix, iy, _] = grid.cell_coords(centre.cell as usize);
        assert!(!cut.is_cut(ix, iy));
    }

    #[test]
    fn ghosts_are_the_draws_one_by_one() {
        // fill_ghosts reads 9 words at once where it can; the numbers must be those of the
        // stream's words drawn one at a time (3 uniforms, then 6 normals for a kept candidate).
        let lc = 1.0;
        let wall = Cylinder::new(5.0, 4.0, lc).unwrap();
        let corner = [4.5, -0.5, 0.0];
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
                lc,
                &wall,
                |p| p,
                &count,
                sigma,
                &rng,
            );
            let mut slow = CellScratch::default();
            let (mut words, candidates) = ghost_candidates(&rng, c, &count);
            for _ in 0..candidates {
                let rel = [0; 3].map(|_| words.uniform() * lc);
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
    fn ghosts_fill_only_the_outside_at_density_n() {
        let lc = 1.0;
        let wall = Cylinder::new(5.0, 4.0, lc).unwrap();
        // A cell straddling the wall at x ≈ 5: corner (4.5, -0.5, 0).
        let corner = [4.5, -0.5, 0.0];
        let rng = wall_ghost_rng(3, 0);
        let mut total = 0usize;
        let cells = 20_000u32;
        let mut scratch = CellScratch::default();
        for c in 0..cells {
            scratch.clear();
            total += fill_ghosts(
                &mut scratch,
                None,
                c,
                corner,
                lc,
                &wall,
                |p| p,
                &PoissonTable::new(10.0),
                1.0,
                &rng,
            );
            for r in &scratch.rel {
                let p = [corner[0] + r[0], corner[1] + r[1], corner[2] + r[2]];
                assert!(wall.is_outside(p));
            }
        }
        // Outside fraction of the cell [4.5, 5.5] × [−0.5, 0.5]: ∫ (5.5 − max(4.5, √(25 − y²))) dy.
        let m = 200_000;
        let mut outside = 0.0;
        for k in 0..m {
            let y = -0.5 + (k as f64 + 0.5) / m as f64;
            outside += (5.5 - (25.0 - y * y).sqrt().max(4.5)) / m as f64;
        }
        let expect = 10.0 * outside * cells as f64;
        assert!(
            (total as f64 - expect).abs() < 5.0 * expect.sqrt(),
            "{total} vs {expect}"
        );
    }
}
