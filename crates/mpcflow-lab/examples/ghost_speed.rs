//! Time the wall's ghosts alone: `cargo run --release -p mpcflow-lab --example ghost_speed`.
//! Every cut cell of one step's grid of the paper's channel (R = 25, L = 250, lc = 1.25, n = 10)
//! gets its ghosts, as the collision makes them, into a lane-like buffer; printed are ns per cut
//! cell for the 16 prefilled blocks alone, with the Poisson count of the candidates, and with
//! the candidates and ghosts (best of 20 passes: the machines are shared). Session 21 measured
//! 70, 120 and 400 ns here, against about 950 ns of CPU time per cut cell in the step.
use mpcflow_core::geometry::Cylinder;
use mpcflow_core::ghosts::{
    fill_ghosts_from, ghost_candidates, wall_ghost_rng, GhostRows, WallCut,
};
use mpcflow_core::grid::Grid;
use mpcflow_core::rng::WordStream;
use std::hint::black_box;
use std::time::Instant;

/// The rows a cell's ghosts are written to, as in a lane of the vector collision.
struct Rows {
    rows: [[f64; 9]; 64],
    len: usize,
    momentum: [f64; 3],
}

impl GhostRows for Rows {
    fn push_ghost(&mut self, rel: [f64; 3], v: [f64; 3], vran: [f64; 3]) {
        let i = self.len;
        assert!(i < self.rows.len());
        self.rows[i] = [
            rel[0], rel[1], rel[2], v[0], v[1], v[2], vran[0], vran[1], vran[2],
        ];
        let s = self.momentum;
        self.momentum = [s[0] + v[0], s[1] + v[1], s[2] + v[2]];
        self.len += 1;
    }
}

/// How much of a cut cell's ghost work one pass does.
#[derive(Clone, Copy)]
enum Part {
    Blocks,
    Count,
    Fill,
}

fn main() {
    let (lc, radius, length, n) = (1.25, 25.0, 250.0, 10.0);
    let grid = Grid::channel(lc, radius, length);
    let wall = Cylinder::new(radius, length, lc).unwrap();
    let shift = [0.21, -0.33, 0.1];
    let mut cut = WallCut::default();
    cut.prepare(&grid, shift, &wall, n);
    let [nx, ny, nz] = grid.dims;
    let mut cells = Vec::new();
    for iz in 0..nz {
        for iy in 0..ny {
            for ix in 0..nx {
                if cut.is_cut(ix, iy) {
                    let c = (ix + nx * (iy + ny * iz)) as u32;
                    cells.push((c, grid.cell_corner([ix, iy, iz], shift), cut.column(ix, iy)));
                }
            }
        }
    }
    let sigma = 1.0;
    let mut rows = Rows {
        rows: [[0.0; 9]; 64],
        len: 0,
        momentum: [0.0; 3],
    };
    let per_cell = |part: Part, rows: &mut Rows| {
        let mut best = f64::INFINITY;
        let mut ghosts = 0;
        for pass in 0..20 {
            let rng = wall_ghost_rng(1, pass);
            let t = Instant::now();
            ghosts = 0;
            for &(c, corner, column) in &cells {
                match part {
                    Part::Blocks => {
                        black_box(WordStream::prefilled(&rng, c as u64));
                    }
                    Part::Count => {
                        black_box(ghost_candidates(&rng, c, &column.count));
                    }
                    Part::Fill => {
                        let (mut words, candidates) = ghost_candidates(&rng, c, &column.count);
                        rows.len = 0;
                        rows.momentum = [0.0; 3];
                        // At most as many as the lane's rows hold (the collision checks the same).
                        let candidates = candidates.min(rows.rows.len());
                        ghosts += fill_ghosts_from(
                            rows,
                            None,
                            &mut words,
                            candidates,
                            corner,
                            &column.candidates,
                            &wall,
                            |p| p,
                            sigma,
                        );
                        black_box(&rows.momentum);
                    }
                }
            }
            best = best.min(t.elapsed().as_secs_f64());
        }
        (1e9 * best / cells.len() as f64, ghosts)
    };
    let (blocks, _) = per_cell(Part::Blocks, &mut rows);
    let (counted, _) = per_cell(Part::Count, &mut rows);
    let (filled, ghosts) = per_cell(Part::Fill, &mut rows);
    println!(
        "{} cut cells, {ghosts} ghosts: prefilled blocks {blocks:.1} ns, with the count {counted:.1} ns, \
         with the candidates and ghosts {filled:.1} ns per cut cell",
        cells.len()
    );
}
