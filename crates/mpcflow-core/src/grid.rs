//! The collision grid: random shift (SPEC §2 step 2), cell index of a position, and the counting
//! sort that lists the particles of every cell.
//!
//! Every step, a counting sort of the particle *indices* by cell gives `order` (the storage slots
//! in cell order) and `cell_start`; the particle data itself stays where it is. Every
//! [`REORDER_EVERY`] steps the arrays are also permuted into that order, so that the slots of a
//! cell stay close in memory (particles move a fraction of a cell per step) and the collision's
//! reads through `order` hit cache lines that neighbouring cells also use. Between reorders the
//! sort moves 12 bytes per particle per step instead of the 100-odd of a full sort (the approach
//! of LAMMPS' `atom_modify sort`), and no second copy of the particle arrays is kept.
//!
//! The sort is stable, so its result is unique: it does not depend on how the particle range was
//! cut into chunks, hence not on the number of threads; the reorder steps are fixed by the step
//! number, so a resumed run reorders at the same steps as an uninterrupted one.

use crate::fluid::Particles;
use crate::par;
use crate::rng::{CounterRng, Stream};

/// A grid of cubic cells of edge `lc`. Along a periodic axis the grid spans the domain [0, L) in
/// `dims` cells and shifted cells wrap around; along an open axis (the channel's x and y) it spans
/// [lo, lo + dims·lc) with one spare cell on each side, so that every shifted cell that touches
/// the fluid exists.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub lc: f64,
    /// 1 / lc.
    pub inv_lc: f64,
    pub dims: [usize; 3],
    /// Edge lengths dims × lc.
    pub len: [f64; 3],
    pub periodic: [bool; 3],
    /// Lower end of the unshifted grid along each axis (0 on periodic axes).
    pub lo: [f64; 3],
}

/// Where a position falls in the shifted grid: the cell and the position relative to the cell's
/// lower corner (in [0, lc) up to rounding), which the angular-momentum term needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellLocation {
    pub cell: u32,
    pub rel: [f64; 3],
}

impl Grid {
    /// A periodic grid of `dims` cells.
    pub fn new(lc: f64, dims: [usize; 3]) -> Self {
        Self {
            lc,
            inv_lc: 1.0 / lc,
            dims,
            len: [0, 1, 2].map(|a| dims[a] as f64 * lc),
            periodic: [true; 3],
            lo: [0.0; 3],
        }
    }

    /// The grid of a channel of radius `radius` and periodic length `length` (multiple of lc):
    /// open in x and y over [−R − lc, R + lc], periodic in z.
    pub fn channel(lc: f64, radius: f64, length: f64) -> Self {
        let open_cells = ((2.0 * radius) / lc + 1.5).floor() as usize + 1;
        let dims = [open_cells, open_cells, (length / lc).round() as usize];
        Self {
            lc,
            inv_lc: 1.0 / lc,
            dims,
            len: [0, 1, 2].map(|a| dims[a] as f64 * lc),
            periodic: [false, false, true],
            lo: [-radius - lc, -radius - lc, 0.0],
        }
    }

    pub fn cell_count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// The random grid shift of `step`: every component uniform in [−lc/2, lc/2).
    pub fn random_shift(&self, seed: u64, step: u64) -> [f64; 3] {
        let u = CounterRng::new(seed, step, Stream::GridShift).uniform3(0);
        u.map(|ui| (ui - 0.5) * self.lc)
    }

    /// (ix, iy, iz) of a cell index.
    #[inline(always)]
    pub fn cell_coords(&self, cell: usize) -> [usize; 3] {
        let ix = cell % self.dims[0];
        let rest = cell / self.dims[0];
        [ix, rest % self.dims[1], rest / self.dims[1]]
    }

    /// Lower corner of cell `coords` of the grid shifted by `shift` (on periodic axes it may lie
    /// outside [0, L): it is the corner in the frame of the cell's relative positions).
    #[inline(always)]
    pub fn cell_corner(&self, coords: [usize; 3], shift: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| self.lo[a] + shift[a] + coords[a] as f64 * self.lc)
    }

    /// The cell of `p` in the grid shifted by `shift`: the same as `locate(p, shift).cell` for every
    /// position streaming produces (the same floating-point expression), with a cheaper integer
    /// conversion: the quotient is clamped into [0, n + 1] first (NaN to 0), so that the
    /// conversion cannot overflow.
    #[inline(always)]
    pub fn cell_index(&self, p: [f64; 3], shift: [f64; 3]) -> u32 {
        let mut idx = [0i32; 3];
        for a in 0..3 {
            let u = p[a] - self.lo[a] - shift[a];
            let t = (u + self.lc) * self.inv_lc;
            let n = self.dims[a] as i32;
            let top = (n + 1) as f64;
            let t = if t > 0.0 { t } else { 0.0 };
            let t = if t < top { t } else { top };
            // SAFETY: t is finite and in [0, n + 1], which i32 holds.
            let mut i = unsafe { t.to_int_unchecked::<i32>() } - 1;
            if self.periodic[a] {
                if i < 0 {
                    i += n;
                } else if i >= n {
                    i -= n;
                }
            }
            idx[a] = i.clamp(0, n - 1);
        }
        (idx[0] as u32)
            + self.dims[0] as u32 * (idx[1] as u32 + self.dims[1] as u32 * idx[2] as u32)
    }

    /// Locate a position in the grid shifted by `shift`. Periodic axes: the position lies in
    /// [0, L) and shifted cells that stick out of the domain wrap around. Open axes: the position
    /// lies within the fluid, well inside the grid.
    #[inline(always)]
    pub fn locate(&self, p: [f64; 3], shift: [f64; 3]) -> CellLocation {
        let inv = self.inv_lc;
        let mut idx = [0usize; 3];
        let mut rel = [0.0; 3];
        for a in 0..3 {
            let mut u = p[a] - self.lo[a] - shift[a];
            let n = self.dims[a] as i64;
            // floor(u / lc) by truncation of a positive number (u > −lc for every position in
            // the domain); avoids a libm call on baseline x86-64.
            let mut i = ((u + self.lc) * inv) as i64 - 1;
            if self.periodic[a] {
                if i < 0 {
                    i += n;
                    u += self.len[a];
                } else if i >= n {
                    i -= n;
                    u -= self.len[a];
                }
            }
            // Positions outside the grid (never produced by streaming) are clamped into it so
            // that an index is always valid; the NaN watch reports non-finite positions.
            let i = i.clamp(0, n - 1);
            idx[a] = i as usize;
            rel[a] = u - i as f64 * self.lc;
        }
        CellLocation {
            cell: (idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2])) as u32,
            rel,
        }
    }
}

/// Ranges of cells of the sort's parallel prefix (fixed: the prefix is exact integer sums, the
/// same for any cut, so this sets only the jobs' size).
const PREFIX_RANGES: usize = 16;

/// Alignment of the particle chunks of the streaming pass and the sort (see `chunk_len`).
pub const CHUNK_ALIGN: usize = 4096;

/// The particle arrays are permuted into cell order at every step that is a multiple of this.
/// Between reorders the particles of a cell spread over more and more cache lines (they move by
/// ~0.1–0.3 lc per step and the grid shift changes every step), so the collision's reads slow down;
/// measured on the paper's channel at 2 threads (ns per particle-step, stream + sort + collide,
/// best of 3): every step 46.6, every 2 steps 37.4–44.3, every 3 40.1, every 4 37.6–37.8,
/// every 6 40.0, every 10 44.5 (`stepprof` example, December 2026).
pub const REORDER_EVERY: u64 = 4;

/// Buffers of the counting sort, kept between steps so that a step does not allocate.
#[derive(Debug, Default, Clone)]
pub struct CellSort {
    /// Cell of every particle (in storage order).
    pub cell_of: Vec<u32>,
    /// One histogram over cells per chunk of the particle range.
    pub chunk_hist: Vec<Vec<u32>>,
    /// Start of each cell's run in `order`; `cell_start[ncell]` = particle count.
    pub cell_start: Vec<u32>,
    /// Storage slots of the particles in cell order: cell c holds the slots
    /// `order[cell_start[c]..cell_start[c + 1]]`, ascending.
    pub order: Vec<u32>,
    /// One array's worth of scratch for the reorder.
    scratch: Vec<f64>,
}

impl CellSort {
    /// Make the buffers fit `n` particles, `ncell` cells and `chunks` chunks.
    pub fn prepare(&mut self, n: usize, ncell: usize, chunks: usize) {
        self.cell_of.resize(n, 0);
        self.order.resize(n, 0);
        if self.chunk_hist.len() != chunks || self.chunk_hist.first().map(Vec::len) != Some(ncell) {
            self.chunk_hist = vec![vec![0; ncell]; chunks];
        }
        self.cell_start.resize(ncell + 1, 0);
    }

    /// Bytes per particle the sort keeps (cell, slot, scratch).
    pub const BYTES_PER_PARTICLE: usize = 4 + 4 + 8;

    /// Chunk length used to cut `n` particles into `chunks` pieces: a multiple of
    /// [`CHUNK_ALIGN`], so that fixed-size blocks of particles never straddle two chunks.
    pub fn chunk_len(n: usize, chunks: usize) -> usize {
        n.div_ceil(chunks.max(1)).max(1).div_ceil(CHUNK_ALIGN) * CHUNK_ALIGN
    }

    /// Stable counting sort of the slots by `cell_of` (histograms already filled per chunk):
    /// fills `order` and `cell_start`.
    pub fn index(&mut self) {
        let n = self.cell_of.len();
        let chunks = self.chunk_hist.len();
        let ncell = self.cell_start.len() - 1;
        // Exclusive prefix over (cell, chunk): chunk k's particles of cell c start after all earlier
        // chunks' particles of that cell. The histograms become write offsets. In parallel over
        // ranges of cells: each range's total first, then each range from the total before it
        // (integer sums, so the result is that of one serial pass).
        let range = ncell.div_ceil(PREFIX_RANGES).max(1);
        let totals = {
            let hists = &self.chunk_hist;
            par::map((0..ncell.div_ceil(range)).collect(), |r| {
                let cells = r * range..((r + 1) * range).min(ncell);
                hists
                    .iter()
                    .map(|h| h[cells.clone()].iter().sum::<u32>())
                    .sum::<u32>()
            })
        };
        let mut hist_parts: Vec<std::slice::ChunksMut<u32>> = self
            .chunk_hist
            .iter_mut()
            .map(|h| h[..ncell].chunks_mut(range))
            .collect();
        let mut jobs = Vec::with_capacity(totals.len());
        let mut first = 0u32;
        for (starts, &total) in self.cell_start[..ncell].chunks_mut(range).zip(&totals) {
            let parts: Vec<&mut [u32]> = hist_parts.iter_mut().filter_map(|p| p.next()).collect();
            jobs.push((starts, parts, first));
            first += total;
        }
        par::for_each(jobs, |(starts, mut parts, mut running)| {
            for (c, start) in starts.iter_mut().enumerate() {
                *start = running;
                for h in parts.iter_mut() {
                    let count = h[c];
                    h[c] = running;
                    running += count;
                }
            }
        });
        self.cell_start[ncell] = first;
        debug_assert_eq!(first as usize, n);

        let len = Self::chunk_len(n, chunks);
        let dst = SharedSlots(self.order.as_mut_ptr(), n);
        let cell_of = &self.cell_of;
        let jobs: Vec<(usize, &mut Vec<u32>)> = self.chunk_hist.iter_mut().enumerate().collect();
        par::for_each(jobs, |(k, offsets)| {
            let lo = (k * len).min(n);
            let hi = ((k + 1) * len).min(n);
            for i in lo..hi {
                let c = cell_of[i] as usize;
                let d = offsets[c] as usize;
                offsets[c] += 1;
                // SAFETY: the offsets of different (cell, chunk) pairs cover disjoint ranges of
                // [0, n), and each slot is written once.
                unsafe { dst.write(d, i as u32) };
            }
        });
    }

    /// Permute the particle arrays into the order of [`CellSort::index`] (one array at a time
    /// through the scratch), after which `order` is the identity. `cell_of` is overwritten.
    pub fn reorder(&mut self, parts: &mut Particles) {
        let n = parts.len();
        self.scratch.resize(n, 0.0);
        let len = Self::chunk_len(n, par::threads()).clamp(1, 1 << 16);
        let order = &self.order;
        // One check of the whole order (a vectorized pass) instead of one per element and array.
        assert!(
            order.len() == n && (order.iter().fold(0u32, |m, &i| m.max(i)) as usize) < n.max(1)
        );
        for a in [
            &mut parts.x,
            &mut parts.y,
            &mut parts.z,
            &mut parts.vx,
            &mut parts.vy,
            &mut parts.vz,
        ] {
            // SAFETY: every entry of `order` is below n, the length of every array (checked above).
            unsafe { gather_in_order(a, &mut self.scratch, order, len) };
            std::mem::swap(a, &mut self.scratch);
        }
        // SAFETY: as above.
        unsafe { gather_in_order(&parts.id, &mut self.cell_of, order, len) };
        std::mem::swap(&mut parts.id, &mut self.cell_of);
        let jobs: Vec<_> = self.order.chunks_mut(len).enumerate().collect();
        par::for_each(jobs, |(k, ord)| {
            for (j, o) in ord.iter_mut().enumerate() {
                *o = (k * len + j) as u32;
            }
        });
    }
}

/// `dst[j] = src[order[j]]`, in parallel pieces of `len`, without a bounds check per element.
///
/// # Safety
/// Every entry of `order` must be below `src.len()` ([`CellSort::reorder`] checks it once for all
/// its arrays).
unsafe fn gather_in_order<T: Copy + Send + Sync>(
    src: &[T],
    dst: &mut [T],
    order: &[u32],
    len: usize,
) {
    let jobs: Vec<_> = dst.chunks_mut(len).zip(order.chunks(len)).collect();
    par::for_each(jobs, |(dst, ord)| {
        for (d, &i) in dst.iter_mut().zip(ord) {
            // SAFETY: every entry of `order` is below src.len() (the caller's promise).
            *d = unsafe { *src.get_unchecked(i as usize) };
        }
    });
}

/// Raw writes into `order` for the parallel scatter of [`CellSort::index`].
struct SharedSlots(*mut u32, usize);
// SAFETY: used only for writes to disjoint slots (see the caller's SAFETY note).
unsafe impl Send for SharedSlots {}
unsafe impl Sync for SharedSlots {}
impl SharedSlots {
    #[inline(always)]
    unsafe fn write(&self, d: usize, v: u32) {
        assert!(d < self.1);
        *self.0.add(d) = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_wraps_shifted_cells() {
        let g = Grid::new(1.0, [4, 4, 4]);
        // A shift of +0.3 moves the cell boundaries; x = 0.1 lies in the cell that wraps to the end.
        let loc = g.locate([0.1, 2.5, 3.95], [0.3, 0.0, -0.2]);
        let ix = loc.cell as usize % 4;
        let iz = loc.cell as usize / 16;
        assert_eq!(ix, 3);
        assert!((loc.rel[0] - 0.8).abs() < 1e-12);
        assert_eq!(iz, 0);
        assert!((loc.rel[2] - 0.15).abs() < 1e-12);
    }

    #[test]
    fn cell_index_equals_locate() {
        let mut s = 12345u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for g in [Grid::new(1.0, [7, 5, 9]), Grid::channel(1.25, 6.0, 10.0)] {
            for _ in 0..20_000 {
                let shift = [0, 1, 2].map(|_| (r() - 0.5) * g.lc);
                // What streaming produces: periodic coordinates wrapped into [0, L), open ones
                // anywhere in the grid up to its spare cells.
                let p = [0, 1, 2].map(|a| {
                    if g.periodic[a] {
                        r() * g.len[a]
                    } else {
                        g.lo[a] + g.lc + r() * (g.len[a] - 2.0 * g.lc)
                    }
                });
                assert_eq!(
                    g.cell_index(p, shift),
                    g.locate(p, shift).cell,
                    "{p:?} {shift:?}"
                );
            }
            // Anything else (never streamed) still gives a valid cell.
            for p in [
                [f64::NAN, f64::INFINITY, -f64::INFINITY],
                [-1e300, 1e300, 3.0 * g.len[2]],
            ] {
                assert!((g.cell_index(p, [0.0; 3]) as usize) < g.cell_count());
            }
        }
    }

    #[test]
    fn shift_is_in_range_and_varies() {
        let g = Grid::new(1.25, [2, 2, 2]);
        let a = g.random_shift(3, 0);
        let b = g.random_shift(3, 1);
        assert!(a != b);
        for s in a.iter().chain(b.iter()) {
            assert!(s.abs() <= 0.625);
        }
    }
}
