//! The collision of small cells (SPEC §2 step 3; the AT±a rule of [`crate::collide`], paper eqs.
//! (2)–(3)) on [`LANES`] cells at once: lane l of every vector holds cell l of a batch, so each
//! instruction advances the same sum of four cells. A cell is either fluid particles read from the
//! arrays or a gathered scratch with the wall's ghost particles. Every sum of a cell still runs over
//! its own particles in order with the same operations (no fused multiply-add), so a cell gets the
//! bits of [`crate::cell::collide_cell`]. Cells of different sizes share a batch: a lane past
//! its cell's last particle reads zeros, whose terms (±0) leave the lane's sums unchanged (see
//! [`Moments`]), and its results are not stored. The small solve Θ ω = L runs per cell, with the
//! one-cell code ([`rotation_of`]).

use crate::cell::{
    at_minus_a_velocity, ghost_sum, new_velocity, relative_to_corner, rotation_of, CellScratch,
    Moments, Period,
};
use crate::ghosts::GhostRows;
use crate::par::SharedVelocities;
use crate::params::CollisionRule;

/// Cells per batch (one f64 vector of AVX2).
pub(crate) const LANES: usize = 4;
/// Largest cell taken into a batch, ghosts included; larger ones (rare at n = 10) take
/// [`crate::cell::collide_cell`] one by one.
pub(crate) const LANE_CELL: usize = 32;

type Column = [[f64; LANES]; LANE_CELL];

/// Up to [`LANES`] cells in lanes: positions relative to each cell's corner, velocities and
/// thermal draws, `x[k][i][l]` = component k of particle i of the cell in lane l.
pub(crate) struct CellBatch {
    sigma: f64,
    held: usize,
    /// Particles of each cell, ghosts included, and of them the fluid ones (stored back; the
    /// ghosts follow them, the wall's up to `ghosts_end`).
    n: [usize; LANES],
    fluid: [usize; LANES],
    ghosts_end: [usize; LANES],
    /// Σ v of the wall's ghosts before the collision ([`ghost_sum`]'s order).
    ghosts_before: [[f64; 3]; LANES],
    cell: [u32; LANES],
    /// Where the cell's slots start in the sorted order.
    start: [usize; LANES],
    rel: [Column; 3],
    v: [Column; 3],
    vran: [Column; 3],
}

/// Whether cell `coords` may hold particles whose nearest image relative to its corner differs from
/// r − corner: only a cell at either end of a periodic axis does. A cell inside holds positions of
/// one period image within about lc of its corner (the shift is below lc/2), and with three or
/// more cells along the axis lc < L/2, the distance at which [`relative_to_corner`] wraps; with
/// fewer, every cell is at an end.
#[inline]
pub(crate) fn cell_wraps(coords: [usize; 3], dims: [usize; 3], period: &Period) -> bool {
    (0..3).any(|k| period[k].0 && (coords[k] == 0 || coords[k] + 1 >= dims[k]))
}

/// [`rotation_of`] on four cells at once, with the same operations in the same order (nalgebra's
/// trace, 3 × 3 determinant, cofactor inverse and Θ⁻¹ L, none fused), so that a lane gets the
/// one-cell bits. Returns base, r_c, ω and the lanes whose ω it solved: those with n ≥ 3, a positive
/// trace and det Θ above the one-cell code's threshold; any other lane's ω is not meaningful.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::type_complexity)]
unsafe fn rotation_avx2(
    sv: [std::arch::x86_64::__m256d; 3],
    sran: [std::arch::x86_64::__m256d; 3],
    sr: [std::arch::x86_64::__m256d; 3],
    srr: [std::arch::x86_64::__m256d; 6],
    srw: [std::arch::x86_64::__m256d; 3],
    nf: std::arch::x86_64::__m256d,
) -> (
    [std::arch::x86_64::__m256d; 3],
    [std::arch::x86_64::__m256d; 3],
    [std::arch::x86_64::__m256d; 3],
    u8,
) {
    use std::arch::x86_64::*;
    let (add, sub, mul, div) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_div_pd);
    let neg = |x: __m256d| _mm256_xor_pd(x, _mm256_set1_pd(-0.0));
    let inv_n = div(_mm256_set1_pd(1.0), nf);
    // Moments::base and r_c.
    let base = [0, 1, 2].map(|k| mul(sub(sv[k], sran[k]), inv_n));
    let rc = sr.map(|x| mul(x, inv_n));
    let cm = |k: usize, a: usize, b: usize| sub(srr[k], mul(mul(nf, rc[a]), rc[b]));
    let c = [
        cm(0, 0, 0),
        cm(1, 0, 1),
        cm(2, 0, 2),
        cm(3, 1, 1),
        cm(4, 1, 2),
        cm(5, 2, 2),
    ];
    let tr = add(add(c[0], c[3]), c[5]);
    // Θ row by row (m_ij of nalgebra's 3 × 3 code).
    let (m11, m12, m13) = (sub(tr, c[0]), neg(c[1]), neg(c[2]));
    let (m21, m22, m23) = (neg(c[1]), sub(tr, c[3]), neg(c[4]));
    let (m31, m32, m33) = (neg(c[2]), neg(c[4]), sub(tr, c[5]));
    let wm = base;
    let cross = |a: usize, b: usize| sub(mul(rc[a], wm[b]), mul(rc[b], wm[a]));
    let l = [
        sub(srw[0], mul(nf, cross(1, 2))),
        sub(srw[1], mul(nf, cross(2, 0))),
        sub(srw[2], mul(nf, cross(0, 1))),
    ];
    // solve_inertia: the trace from +0, det Θ > 10⁻⁶ scale³, then the cofactor inverse.
    let scale = div(
        add(add(add(_mm256_setzero_pd(), m11), m22), m33),
        _mm256_set1_pd(3.0),
    );
    let minor_12_23 = sub(mul(m22, m33), mul(m32, m23));
    let minor_11_23 = sub(mul(m21, m33), mul(m31, m23));
    let minor_11_22 = sub(mul(m21, m32), mul(m31, m22));
    let det = add(
        sub(mul(m11, minor_12_23), mul(m12, minor_11_23)),
        mul(m13, minor_11_22),
    );
    let limit = mul(mul(mul(_mm256_set1_pd(1e-6), scale), scale), scale);
    let ok = _mm256_and_pd(
        _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(nf, _mm256_set1_pd(3.0)),
            _mm256_cmp_pd::<_CMP_GT_OQ>(scale, _mm256_setzero_pd()),
        ),
        _mm256_cmp_pd::<_CMP_GT_OQ>(det, limit),
    );
    let inv = [
        [
            div(minor_12_23, det),
            div(sub(mul(m13, m32), mul(m33, m12)), det),
            div(sub(mul(m12, m23), mul(m22, m13)), det),
        ],
        [
            div(neg(minor_11_23), det),
            div(sub(mul(m11, m33), mul(m31, m13)), det),
            div(sub(mul(m13, m21), mul(m23, m11)), det),
        ],
        [
            div(minor_11_22, det),
            div(sub(mul(m12, m31), mul(m32, m11)), det),
            div(sub(mul(m11, m22), mul(m21, m12)), det),
        ],
    ];
    // Θ⁻¹ L as nalgebra's gemv sums it: column by column.
    let om = inv.map(|row| add(add(mul(l[0], row[0]), mul(l[1], row[1])), mul(l[2], row[2])));
    (base, rc, om, _mm256_movemask_pd(ok) as u8)
}

/// The lanes (bits) in which any of the three sums is ±∞ or NaN (x − x is NaN exactly then).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn not_finite(sums: [std::arch::x86_64::__m256d; 3]) -> i32 {
    use std::arch::x86_64::*;
    let unordered = |x: __m256d| {
        let d = _mm256_sub_pd(x, x);
        _mm256_cmp_pd::<_CMP_UNORD_Q>(d, d)
    };
    let any = _mm256_or_pd(
        _mm256_or_pd(unordered(sums[0]), unordered(sums[1])),
        unordered(sums[2]),
    );
    _mm256_movemask_pd(any)
}

/// The rows of the lane a cut cell is being taken into, after its fluid particles: the wall's
/// ghosts are written here ([`crate::ghosts::fill_ghosts`]), and their momentum summed in their
/// order, as [`ghost_sum`] sums it over a cell scratch.
pub struct LaneRows<'a> {
    batch: &'a mut CellBatch,
    lane: usize,
    len: usize,
    momentum: [f64; 3],
}

impl GhostRows for LaneRows<'_> {
    #[inline]
    fn push_ghost(&mut self, rel: [f64; 3], v: [f64; 3], vran: [f64; 3]) {
        let (i, l) = (self.len, self.lane);
        // The caller bounds the ghosts by the rows left (see CellBatch::push).
        assert!(i < LANE_CELL);
        for k in 0..3 {
            self.batch.rel[k][i][l] = rel[k];
            self.batch.v[k][i][l] = v[k];
            self.batch.vran[k][i][l] = vran[k];
        }
        let s = self.momentum;
        self.momentum = [s[0] + v[0], s[1] + v[1], s[2] + v[2]];
        self.len += 1;
    }
}

impl CellBatch {
    /// An empty batch whose thermal draws have standard deviation `sigma` per component.
    pub fn new(sigma: f64) -> Box<Self> {
        Box::new(Self {
            sigma,
            held: 0,
            n: [0; LANES],
            fluid: [0; LANES],
            ghosts_end: [0; LANES],
            ghosts_before: [[0.0; 3]; LANES],
            cell: [0; LANES],
            start: [0; LANES],
            rel: [[[0.0; LANES]; LANE_CELL]; 3],
            v: [[[0.0; LANES]; LANE_CELL]; 3],
            vran: [[[0.0; LANES]; LANE_CELL]; 3],
        })
    }

    pub fn is_full(&self) -> bool {
        self.held == LANES
    }

    /// Take cell `cell` into the next lane: its fluid particles (its slots `order[start..start +
    /// slots.len()]`, at least one, corner `corner`, with the standard normal draws `normals`: the
    /// thermal draws are σ times these), then the ghosts that `ghosts` writes into the lane's rows
    /// after them (at most `LANE_CELL` − `slots.len()`: the wall's, for a cell the wall cuts; none
    /// for the others), without a cell scratch in between. The rows, and the ghosts' momentum before the
    /// collision, are those of [`CellBatch::push_scratch`] after [`crate::gather::Gather::cell`],
    /// bit for bit.
    ///
    /// `WRAP` false: the cell touches no periodic end of the grid, so no particle needs the nearest
    /// image ([`relative_to_corner`] would not move any: see [`cell_wraps`]) and r − corner is taken
    /// as it is (the same bits, fewer instructions).
    ///
    /// # Safety
    /// The slots must belong to the calling job alone and be below the particle count (the length
    /// of `pos` and of `vel`), as the sort's order gives them.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub unsafe fn push<const WRAP: bool>(
        &mut self,
        cell: u32,
        start: usize,
        slots: &[u32],
        pos: [&[f64]; 3],
        vel: &SharedVelocities,
        normals: &[[f64; 3]],
        corner: [f64; 3],
        period: &Period,
        ghosts: impl FnOnce(&mut LaneRows),
    ) {
        let l = self.held;
        let n = slots.len();
        // One check for the cell (the lanes' rows and the draws), none per particle.
        assert!(l < LANES && (1..=LANE_CELL).contains(&n) && normals.len() == n);
        let sigma = self.sigma;
        for (i, (&slot, g)) in slots.iter().zip(normals).enumerate() {
            let j = slot as usize;
            debug_assert!(pos.iter().all(|a| j < a.len()));
            // SAFETY: the slot is below the particle count (the caller's promise).
            let p = unsafe { pos.map(|a| *a.get_unchecked(j)) };
            let r = if WRAP {
                relative_to_corner(p, corner, period)
            } else {
                [p[0] - corner[0], p[1] - corner[1], p[2] - corner[2]]
            };
            // SAFETY: the caller owns the slot.
            let v = unsafe { vel.get(j) };
            for k in 0..3 {
                self.rel[k][i][l] = r[k];
                self.v[k][i][l] = v[k];
                self.vran[k][i][l] = sigma * g[k];
            }
        }
        let mut rows = LaneRows {
            batch: self,
            lane: l,
            len: n,
            momentum: [0.0; 3],
        };
        ghosts(&mut rows);
        let (len, momentum) = (rows.len, rows.momentum);
        self.ghosts_before[l] = momentum;
        self.close_lane(cell, start, len, n, len);
    }

    /// Take a cell gathered into `scratch` (its `fluid` particles, whose slots start at
    /// `order[start]`, then the wall's ghosts up to `ghosts_end`) into the next lane.
    pub fn push_scratch(
        &mut self,
        cell: u32,
        start: usize,
        fluid: usize,
        ghosts_end: usize,
        scratch: &CellScratch,
    ) {
        let l = self.held;
        let n = scratch.len();
        debug_assert!(l < LANES && n <= LANE_CELL && fluid <= ghosts_end && ghosts_end <= n);
        for i in 0..n {
            for k in 0..3 {
                self.rel[k][i][l] = scratch.rel[i][k];
                self.v[k][i][l] = scratch.v[i][k];
                self.vran[k][i][l] = scratch.vran[i][k];
            }
        }
        self.ghosts_before[l] = ghost_sum(&scratch.v[fluid..ghosts_end]);
        self.close_lane(cell, start, n, fluid, ghosts_end);
    }

    /// Record what the lane just filled holds and move on to the next.
    fn close_lane(&mut self, cell: u32, start: usize, n: usize, fluid: usize, ghosts_end: usize) {
        let l = self.held;
        self.n[l] = n;
        self.fluid[l] = fluid;
        self.ghosts_end[l] = ghosts_end;
        self.cell[l] = cell;
        self.start[l] = start;
        self.held += 1;
    }

    /// Collide the cells held, write their velocities back to their slots in `order` and empty the
    /// batch. Returns the first particle (position in `order`, cell) whose new velocity is not
    /// finite, in cell order.
    ///
    /// # Safety
    /// The slots of the cells held must belong to the calling job alone.
    pub unsafe fn collide_and_store(
        &mut self,
        rule: CollisionRule,
        order: &[u32],
        vel: &SharedVelocities,
        m: f64,
        wall: &mut [f64; 3],
    ) -> Option<(usize, u32)> {
        let avx2 = crate::simd::simd_level() >= 1;
        // SAFETY: passed on from the caller; AVX2 only when present.
        unsafe { self.finish(rule, order, vel, avx2, m, wall) }
    }

    /// [`CellBatch::collide_and_store`] with the AVX2 kernel or the portable one.
    ///
    /// # Safety
    /// As [`CellBatch::collide_and_store`]; `avx2` only if the processor has AVX2.
    #[allow(clippy::too_many_arguments)]
    unsafe fn finish(
        &mut self,
        rule: CollisionRule,
        order: &[u32],
        vel: &SharedVelocities,
        avx2: bool,
        m: f64,
        wall: &mut [f64; 3],
    ) -> Option<(usize, u32)> {
        if self.held == 0 {
            return None;
        }
        for l in self.held..LANES {
            self.n[l] = 0;
        }
        // Lanes whose new velocities may not all be finite (the AVX2 kernel tells; the portable
        // one is checked particle by particle).
        let mut may_be_bad = [true; LANES];
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            let nmax = self.n.iter().copied().max().unwrap_or(0);
            // The vector kernel reads every lane up to the longest cell: zeros past each end.
            for l in 0..LANES {
                for i in self.n[l]..nmax {
                    for k in 0..3 {
                        self.rel[k][i][l] = 0.0;
                        self.v[k][i][l] = 0.0;
                        self.vran[k][i][l] = 0.0;
                    }
                }
            }
            // SAFETY: AVX2 is present (the caller's promise).
            unsafe { self.collide_avx2(rule, nmax, &mut may_be_bad) };
        } else {
            self.collide(rule);
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = avx2;
            self.collide(rule);
        }
        let mut bad = None;
        for l in 0..self.held {
            if self.n[l] < 2 {
                // The rule leaves a lone particle as it is (no ghosts: the cell has a fluid one).
                continue;
            }
            if self.ghosts_end[l] > self.fluid[l] {
                // What the wall's ghosts took up, m Σ (v' − v), cell by cell in cell order.
                let mut after = [0.0; 3];
                for i in self.fluid[l]..self.ghosts_end[l] {
                    for k in 0..3 {
                        after[k] += self.v[k][i][l];
                    }
                }
                for k in 0..3 {
                    wall[k] += m * (after[k] - self.ghosts_before[l][k]);
                }
            }
            let slots = &order[self.start[l]..self.start[l] + self.fluid[l]];
            assert!(slots.len() <= LANE_CELL);
            for (i, &slot) in slots.iter().enumerate() {
                let v = [self.v[0][i][l], self.v[1][i][l], self.v[2][i][l]];
                if may_be_bad[l] && bad.is_none() && !v.iter().all(|x| x.is_finite()) {
                    bad = Some((self.start[l] + i, self.cell[l]));
                }
                // SAFETY: the caller owns the slot.
                unsafe { vel.set(slot as usize, v) };
            }
        }
        self.held = 0;
        bad
    }

    /// [`CellBatch::collide`] in AVX2 instructions, one cell per lane, with the sums in two passes
    /// (nine accumulators each, so that they stay in the sixteen registers). Clears
    /// `may_be_bad[l]` when every new velocity of lane l (up to `nmax`) is finite.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn collide_avx2(
        &mut self,
        rule: CollisionRule,
        nmax: usize,
        may_be_bad: &mut [bool; LANES],
    ) {
        use std::arch::x86_64::*;
        let ld = |a: &[f64; LANES]| unsafe { _mm256_loadu_pd(a.as_ptr()) };
        let st = |a: &mut [f64; LANES], x: __m256d| unsafe { _mm256_storeu_pd(a.as_mut_ptr(), x) };
        let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
        let zero = _mm256_setzero_pd();
        // The stored velocities summed per lane and component: a lane whose three sums are finite
        // holds only finite velocities (a sum is NaN or ±∞ if a term is). A sum that overflows
        // from finite terms only marks its lane for the check one by one in `finish`.
        let mut sums_out = [zero; 3];
        let mut check = |k: usize, x: __m256d| {
            sums_out[k] = add(sums_out[k], x);
            x
        };
        let (rel, v, vran) = (&self.rel, &mut self.v, &self.vran);
        let mut sv = [zero; 3];
        let mut sran = [zero; 3];
        let mut sr = [zero; 3];
        for i in 0..nmax {
            for k in 0..3 {
                sv[k] = add(sv[k], ld(&v[k][i]));
                sran[k] = add(sran[k], ld(&vran[k][i]));
                sr[k] = add(sr[k], ld(&rel[k][i]));
            }
        }
        let out = |x: [__m256d; 3]| {
            let mut a = [[0.0; LANES]; 3];
            for k in 0..3 {
                st(&mut a[k], x[k]);
            }
            a
        };
        // The sums as vectors for the solve, and lane by lane for AT−a and the fallback lanes.
        let sums = (sv, sran, sr);
        let (sv, sran, sr) = (out(sv), out(sran), out(sr));
        let mut base = [[0.0; LANES]; 3];
        if rule == CollisionRule::AtMinusA {
            for l in 0..LANES {
                if self.n[l] < 2 {
                    continue;
                }
                let inv_n = 1.0 / self.n[l] as f64;
                for k in 0..3 {
                    base[k][l] = (sv[k][l] - sran[k][l]) * inv_n;
                }
            }
            let b = base.map(|x| ld(&x));
            for i in 0..nmax {
                for k in 0..3 {
                    st(&mut v[k][i], check(k, add(b[k], ld(&vran[k][i]))));
                }
            }
            let bits = not_finite(sums_out);
            (0..LANES).for_each(|l| may_be_bad[l] = bits & (1 << l) != 0);
            return;
        }
        let mut srr = [zero; 6];
        let mut srw = [zero; 3];
        for i in 0..nmax {
            let r = [0, 1, 2].map(|k| ld(&rel[k][i]));
            let w = [0, 1, 2].map(|k| sub(ld(&v[k][i]), ld(&vran[k][i])));
            srr[0] = add(srr[0], mul(r[0], r[0]));
            srr[1] = add(srr[1], mul(r[0], r[1]));
            srr[2] = add(srr[2], mul(r[0], r[2]));
            srr[3] = add(srr[3], mul(r[1], r[1]));
            srr[4] = add(srr[4], mul(r[1], r[2]));
            srr[5] = add(srr[5], mul(r[2], r[2]));
            srw[0] = add(srw[0], sub(mul(r[1], w[2]), mul(r[2], w[1])));
            srw[1] = add(srw[1], sub(mul(r[2], w[0]), mul(r[0], w[2])));
            srw[2] = add(srw[2], sub(mul(r[0], w[1]), mul(r[1], w[0])));
        }
        let nf = ld(&self.n.map(|n| n as f64));
        let (b, c, mut o, solved) = rotation_avx2(sums.0, sums.1, sums.2, srr, srw, nf);
        // Lanes the vector solve does not cover (fewer than 3 particles, a nearly singular Θ, a
        // non-finite sum) take the one-cell code: the pseudo-inverse there.
        let fallback = (0..LANES).filter(|&l| self.n[l] >= 2 && solved & (1 << l) == 0);
        if fallback.clone().next().is_some() {
            let mut om = out(o);
            let mut srr_a = [[0.0; LANES]; 6];
            for k in 0..6 {
                st(&mut srr_a[k], srr[k]);
            }
            let srw = out(srw);
            for l in fallback {
                let m = Moments {
                    sv: [sv[0][l], sv[1][l], sv[2][l]],
                    sran: [sran[0][l], sran[1][l], sran[2][l]],
                    sr: [sr[0][l], sr[1][l], sr[2][l]],
                    srr: [0, 1, 2, 3, 4, 5].map(|k| srr_a[k][l]),
                    srw: [srw[0][l], srw[1][l], srw[2][l]],
                };
                // base and r_c are the vector code's bits; only ω differs.
                let (_, _, w) = rotation_of(&m, self.n[l]);
                for k in 0..3 {
                    om[k][l] = w[k];
                }
            }
            o = om.map(|x| ld(&x));
        }
        for i in 0..nmax {
            let d = [0, 1, 2].map(|k| sub(ld(&rel[k][i]), c[k]));
            let g = [0, 1, 2].map(|k| ld(&vran[k][i]));
            st(
                &mut v[0][i],
                check(
                    0,
                    add(add(b[0], g[0]), sub(mul(o[1], d[2]), mul(o[2], d[1]))),
                ),
            );
            st(
                &mut v[1][i],
                check(
                    1,
                    add(add(b[1], g[1]), sub(mul(o[2], d[0]), mul(o[0], d[2]))),
                ),
            );
            st(
                &mut v[2][i],
                check(
                    2,
                    add(add(b[2], g[2]), sub(mul(o[0], d[1]), mul(o[1], d[0]))),
                ),
            );
        }
        let bits = not_finite(sums_out);
        (0..LANES).for_each(|l| may_be_bad[l] = bits & (1 << l) != 0);
    }

    /// The rule on every lane, lane by lane with the one-cell code ([`Moments::add`],
    /// [`rotation_of`], [`new_velocity`]); the portable twin of [`CellBatch::collide_avx2`].
    fn collide(&mut self, rule: CollisionRule) {
        let (rel, v, vran) = (&self.rel, &mut self.v, &self.vran);
        let at = |x: &[Column; 3], i: usize, l: usize| [x[0][i][l], x[1][i][l], x[2][i][l]];
        for l in 0..LANES {
            let n = self.n[l];
            if n < 2 {
                continue;
            }
            let mut m = Moments::default();
            for i in 0..n {
                m.add(at(rel, i, l), at(v, i, l), at(vran, i, l));
            }
            let (base, rc, om) = match rule {
                CollisionRule::AtMinusA => (m.base(n), [0.0; 3], [0.0; 3]),
                CollisionRule::AtPlusA => rotation_of(&m, n),
            };
            for i in 0..n {
                let u = match rule {
                    CollisionRule::AtMinusA => at_minus_a_velocity(base, at(vran, i, l)),
                    CollisionRule::AtPlusA => {
                        new_velocity(base, at(vran, i, l), om, at(rel, i, l), rc)
                    }
                };
                for k in 0..3 {
                    v[k][i][l] = u[k];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::{collide_cell, period_of};
    use crate::collide::tests::lcg;
    use crate::fluid::Particles;
    use crate::geometry::Cylinder;
    use crate::geometry::PeriodicBox;
    use crate::ghosts::{fill_ghosts, fill_ghosts_from, ghost_candidates, CandidateBox};
    use crate::grid::Grid;
    use crate::rng::{CounterRng, PoissonTable, Stream};

    /// Eleven cells of a periodic grid (sizes 2 to [`LANE_CELL`], some wrapping around the box
    /// end) stored one after the other, their thermal draws, and their (start, end, corner).
    fn cells() -> (
        Grid,
        Particles,
        Vec<[f64; 3]>,
        Vec<(usize, usize, [f64; 3])>,
    ) {
        let grid = Grid::new(1.0, [4, 4, 4]);
        let shift = [0.3, -0.2, 0.45];
        let sizes = [2usize, 3, 10, LANE_CELL, 7, 12, 9, 2, 25, 10, 11];
        let coords = [
            [3, 0, 3],
            [0, 0, 0],
            [1, 2, 3],
            [3, 3, 3],
            [2, 1, 0],
            [0, 3, 1],
        ];
        let mut parts = Particles::default();
        let mut vran = Vec::new();
        let mut cells = Vec::new();
        let mut seed = 7u64;
        for (c, &n) in sizes.iter().enumerate() {
            let corner = grid.cell_corner(coords[c % coords.len()], shift);
            let start = parts.len();
            for _ in 0..n {
                let r = [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)];
                let p = [0, 1, 2].map(|k| PeriodicBox::wrap(corner[k] + r[k], grid.len[k]));
                parts.x.push(p[0]);
                parts.y.push(p[1]);
                parts.z.push(p[2]);
                parts.vx.push(lcg(&mut seed) - 0.5);
                parts.vy.push(lcg(&mut seed) + 0.2);
                parts.vz.push(lcg(&mut seed) - 0.1);
                parts.id.push(parts.id.len() as u32);
                vran.push([0, 1, 2].map(|_| lcg(&mut seed) - 0.5));
            }
            cells.push((start, parts.len(), corner));
        }
        (grid, parts, vran, cells)
    }

    /// Push test cell `c` ((start, end, corner) of [`cells`]) into `batch`, on one thread.
    #[allow(clippy::too_many_arguments)]
    fn push_test_cell(
        batch: &mut CellBatch,
        c: usize,
        (s, e, corner): (usize, usize, [f64; 3]),
        order: &[u32],
        pos: [&[f64]; 3],
        vel: &SharedVelocities,
        vran: &[[f64; 3]],
        period: &Period,
    ) {
        // SAFETY: one thread; every slot belongs to one cell and is below the particle count.
        unsafe {
            batch.push::<true>(
                c as u32,
                s,
                &order[s..e],
                pos,
                vel,
                &vran[s..e],
                corner,
                period,
                |_| {},
            )
        };
    }

    fn assert_same_velocities(a: &Particles, b: &Particles, what: &str) {
        for (x, y) in [(&a.vx, &b.vx), (&a.vy, &b.vy), (&a.vz, &b.vz)] {
            let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(x), bits(y), "{what}");
        }
    }

    /// The thermal speed of the tests (the draws pushed are standard normal ones).
    const SIGMA: f64 = 0.7;

    /// The kernels to compare: the portable one, and the AVX2 one when the processor has it.
    fn kernel_paths() -> &'static [bool] {
        if crate::simd::detected_simd_level() >= 1 {
            &[false, true]
        } else {
            &[false]
        }
    }

    #[test]
    fn lanes_give_the_bits_of_the_one_cell_kernel() {
        let (grid, parts, vran, cells) = cells();
        let order: Vec<u32> = (0..parts.len() as u32).collect();
        let period = period_of(&grid);
        let paths = kernel_paths();
        for rule in [CollisionRule::AtPlusA, CollisionRule::AtMinusA] {
            // The one-by-one rule on the same relative positions.
            let mut reference = parts.clone();
            for &(s, e, corner) in &cells {
                let mut cell = CellScratch::default();
                for j in s..e {
                    let p = [parts.x[j], parts.y[j], parts.z[j]];
                    let v = [parts.vx[j], parts.vy[j], parts.vz[j]];
                    let g = vran[j].map(|x| SIGMA * x);
                    cell.push(relative_to_corner(p, corner, &period), v, g);
                }
                collide_cell(rule, &mut cell);
                for (j, v) in (s..e).zip(&cell.v) {
                    (reference.vx[j], reference.vy[j], reference.vz[j]) = (v[0], v[1], v[2]);
                }
            }
            for &avx2 in paths {
                let mut lanes = parts.clone();
                let vel = SharedVelocities::new(&mut lanes);
                let mut batch = CellBatch::new(SIGMA);
                let pos = [&parts.x[..], &parts.y[..], &parts.z[..]];
                for (c, &cell) in cells.iter().enumerate() {
                    push_test_cell(&mut batch, c, cell, &order, pos, &vel, &vran, &period);
                    if batch.is_full() {
                        // SAFETY: as above; AVX2 only when detected.
                        assert_eq!(
                            unsafe { batch.finish(rule, &order, &vel, avx2, 1.0, &mut [0.0; 3]) },
                            None
                        );
                    }
                }
                // The last batch holds 3 cells (11 = 4 + 4 + 3).
                assert_eq!(batch.held, 3);
                // SAFETY: as above.
                assert_eq!(
                    unsafe { batch.finish(rule, &order, &vel, avx2, 1.0, &mut [0.0; 3]) },
                    None
                );
                assert_same_velocities(&lanes, &reference, &format!("{rule:?} avx2 {avx2}"));
            }
        }
    }

    /// The four-lane solve gives [`rotation_of`]'s bits on every lane it claims, and claims the
    /// ordinary cells: random cells of 2 to 32 particles, some of them on a line, in a plane or on
    /// one point (Θ singular), some far from the corner or with wild velocities.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lane_solve_gives_the_bits_of_the_one_cell_solve() {
        use std::arch::x86_64::*;
        if crate::simd::simd_level() < 1 {
            return;
        }
        let mut seed = 5u64;
        let (mut solved_lanes, mut lanes) = (0, 0);
        for _ in 0..4000 {
            let mut m = [Moments::default(); LANES];
            let mut n = [0usize; LANES];
            for l in 0..LANES {
                n[l] = 2 + (lcg(&mut seed) * 31.0) as usize;
                let kind = (lcg(&mut seed) * 10.0) as u32;
                let dir = [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)];
                let speed = if kind == 9 { 1e6 } else { 1.0 };
                for _ in 0..n[l] {
                    let t = lcg(&mut seed);
                    let r = match kind {
                        0 => dir.map(|d| d * t),        // on a line
                        1 => [lcg(&mut seed), t, 0.25], // in a plane
                        2 => dir,                       // one point
                        _ => [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)],
                    };
                    let v = [0, 1, 2].map(|_| speed * (lcg(&mut seed) - 0.5));
                    let g = [0, 1, 2].map(|_| lcg(&mut seed) - 0.5);
                    m[l].add(r, v, g);
                }
            }
            let lane = |f: &dyn Fn(&Moments) -> f64| {
                // SAFETY: 4 f64 are read from a 4-element array.
                unsafe { _mm256_loadu_pd([0, 1, 2, 3].map(|l| f(&m[l])).as_ptr()) }
            };
            let v3 = |f: &dyn Fn(&Moments, usize) -> f64| {
                [0, 1, 2].map(|k| lane(&|x: &Moments| f(x, k)))
            };
            let sv = v3(&|x, k| x.sv[k]);
            let sran = v3(&|x, k| x.sran[k]);
            let sr = v3(&|x, k| x.sr[k]);
            let srw = v3(&|x, k| x.srw[k]);
            let srr = [0, 1, 2, 3, 4, 5].map(|k| lane(&|x: &Moments| x.srr[k]));
            // SAFETY: 4 f64 are read from a 4-element array.
            let nf = unsafe { _mm256_loadu_pd(n.map(|x| x as f64).as_ptr()) };
            // SAFETY: AVX2 is present (checked above).
            let (b, c, o, solved) = unsafe { rotation_avx2(sv, sran, sr, srr, srw, nf) };
            let get = |x: [__m256d; 3]| {
                let mut a = [[0.0; LANES]; 3];
                // SAFETY: 4 f64 are written into each 4-element row.
                (0..3).for_each(|k| unsafe { _mm256_storeu_pd(a[k].as_mut_ptr(), x[k]) });
                a
            };
            let (b, c, o) = (get(b), get(c), get(o));
            for l in 0..LANES {
                let (rb, rcm, ro) = rotation_of(&m[l], n[l]);
                for k in 0..3 {
                    assert_eq!(b[k][l].to_bits(), rb[k].to_bits(), "base, lane {l}");
                    assert_eq!(c[k][l].to_bits(), rcm[k].to_bits(), "r_c, lane {l}");
                    if solved & (1 << l) != 0 {
                        assert_eq!(
                            o[k][l].to_bits(),
                            ro[k].to_bits(),
                            "ω, lane {l}, n {}",
                            n[l]
                        );
                    }
                }
                lanes += 1;
                solved_lanes += (solved >> l) as usize & 1;
            }
        }
        // About 3 cells in 10 are degenerate or have 2 particles; the rest must be solved here.
        assert!(solved_lanes * 10 > lanes * 6, "{solved_lanes} of {lanes}");
    }

    /// A cell that [`cell_wraps`] clears needs no nearest image: for every position in it,
    /// [`relative_to_corner`] gives r − corner bit for bit (what `push::<false>` takes).
    #[test]
    fn cells_inside_the_periodic_ends_need_no_nearest_image() {
        let mut seed = 11u64;
        let mut inside = 0;
        for dims in [[3, 4, 7], [5, 3, 3], [1, 2, 6]] {
            let grid = Grid::new(0.8, dims);
            let period = period_of(&grid);
            for _ in 0..20_000 {
                let shift = [0, 1, 2].map(|_| (lcg(&mut seed) - 0.5) * grid.lc);
                // Positions anywhere in [0, L), and exactly on the ends and cell boundaries.
                let p = [0, 1, 2].map(|k| match (lcg(&mut seed) * 8.0) as u32 {
                    0 => 0.0,
                    1 => grid.len[k] * (1.0 - f64::EPSILON),
                    2 => {
                        let c = (lcg(&mut seed) * dims[k] as f64) as usize;
                        (shift[k] + c as f64 * grid.lc).rem_euclid(grid.len[k])
                    }
                    _ => lcg(&mut seed) * grid.len[k],
                });
                let cell = grid.locate(p, shift).cell;
                let coords = grid.cell_coords(cell as usize);
                let corner = grid.cell_corner(coords, shift);
                if !cell_wraps(coords, grid.dims, &period) {
                    inside += 1;
                    let plain = [0, 1, 2].map(|k| p[k] - corner[k]);
                    let r = relative_to_corner(p, corner, &period);
                    assert_eq!(
                        r.map(f64::to_bits),
                        plain.map(f64::to_bits),
                        "{p:?} {shift:?}"
                    );
                }
            }
        }
        assert!(inside > 1000, "{inside}");
    }

    #[test]
    fn lanes_report_the_first_non_finite_velocity_in_cell_order() {
        let (grid, mut parts, vran, cells) = cells();
        let order: Vec<u32> = (0..parts.len() as u32).collect();
        let period = period_of(&grid);
        // Cells 1 and 2 get a NaN velocity (in their 2nd and 4th particle).
        parts.vy[cells[2].0 + 3] = f64::NAN;
        parts.vx[cells[1].0 + 1] = f64::INFINITY;
        let pos_arrays = parts.clone();
        let pos = [&pos_arrays.x[..], &pos_arrays.y[..], &pos_arrays.z[..]];
        let vel = SharedVelocities::new(&mut parts);
        let mut batch = CellBatch::new(1.0);
        for (c, &cell) in cells.iter().take(4).enumerate() {
            push_test_cell(&mut batch, c, cell, &order, pos, &vel, &vran, &period);
        }
        // SAFETY: as above.
        let bad = unsafe {
            batch.collide_and_store(CollisionRule::AtPlusA, &order, &vel, 1.0, &mut [0.0; 3])
        };
        // The whole cell is non-finite after the collision; the first of cell 1 is reported.
        assert_eq!(bad, Some((cells[1].0, 1)));
        assert!(parts.vx[cells[0].0].is_finite());
    }

    /// Both ways into the lanes of a cut cell (through a cell scratch, and straight with the
    /// ghosts written into the lane's rows) give the one-cell rule's bits and wall momentum.
    #[test]
    fn lanes_with_wall_ghosts_give_the_bits_and_the_wall_momentum_of_the_one_cell_rule() {
        // Cells straddling a channel wall of radius 3: fluid particles inside, ghosts outside
        // (some cells with one fluid particle, some without ghosts).
        let wall = Cylinder::new(3.0, 4.0, 1.0).unwrap();
        let rng = CounterRng::new(11, 4, Stream::WallGhost);
        let count = PoissonTable::new(10.0);
        let mut seed = 3u64;
        let mut parts = Particles::default();
        let mut scratches = Vec::new();
        for c in 0..13u32 {
            let corner = [2.4 + 0.03 * c as f64, -0.5, 0.1 * c as f64];
            let fluid = [1usize, 2, 5, 9][c as usize % 4];
            let mut cell = CellScratch::default();
            let start = parts.len();
            while cell.len() < fluid {
                let r = [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)];
                let p = [0, 1, 2].map(|k| corner[k] + r[k]);
                if p[0] * p[0] + p[1] * p[1] < 9.0 {
                    let v = [lcg(&mut seed) - 0.5, lcg(&mut seed), lcg(&mut seed) + 0.3];
                    let g = [
                        lcg(&mut seed) - 0.5,
                        lcg(&mut seed) - 0.5,
                        lcg(&mut seed) - 0.5,
                    ];
                    // Relative to the corner as the lanes take it from the position.
                    cell.push([0, 1, 2].map(|k| p[k] - corner[k]), v, g);
                    parts.x.push(p[0]);
                    parts.y.push(p[1]);
                    parts.z.push(p[2]);
                    parts.vx.push(v[0]);
                    parts.vy.push(v[1]);
                    parts.vz.push(v[2]);
                    parts.id.push(parts.id.len() as u32);
                }
            }
            fill_ghosts(
                &mut cell,
                None,
                c,
                corner,
                &CandidateBox::cell(1.0),
                &wall,
                |p| p,
                &count,
                1.0,
                &rng,
            );
            scratches.push((start, fluid, cell, corner));
        }
        assert!(scratches.iter().any(|(_, f, c, _)| c.len() > *f));
        let period = [(false, 0.0, 0.0); 3];
        let order: Vec<u32> = (0..parts.len() as u32).collect();
        let m = 1.7;
        let paths = kernel_paths();
        for rule in [CollisionRule::AtPlusA, CollisionRule::AtMinusA] {
            let mut reference = parts.clone();
            let mut wall_ref = [0.0; 3];
            for (start, fluid, cell, _) in &scratches {
                let mut cell = cell.clone();
                let before = ghost_sum(&cell.v[*fluid..]);
                collide_cell(rule, &mut cell);
                let after = ghost_sum(&cell.v[*fluid..]);
                for k in 0..3 {
                    wall_ref[k] += m * (after[k] - before[k]);
                }
                for (j, v) in (*start..start + fluid).zip(&cell.v) {
                    (reference.vx[j], reference.vy[j], reference.vz[j]) = (v[0], v[1], v[2]);
                }
            }
            assert!(wall_ref.iter().all(|w| w.abs() > 0.0));
            for (&avx2, straight) in paths.iter().flat_map(|a| [(a, false), (a, true)]) {
                let mut lanes = parts.clone();
                let vel = SharedVelocities::new(&mut lanes);
                let mut batch = CellBatch::new(1.0);
                let mut wall_lanes = [0.0; 3];
                let pos = [&parts.x[..], &parts.y[..], &parts.z[..]];
                for (c, (start, fluid, cell, corner)) in scratches.iter().enumerate() {
                    if straight {
                        let (mut words, candidates) = ghost_candidates(&rng, c as u32, &count);
                        assert!(fluid + candidates <= LANE_CELL);
                        let ghosts = |rows: &mut LaneRows| {
                            let corner = *corner;
                            fill_ghosts_from(
                                rows,
                                None,
                                &mut words,
                                candidates,
                                corner,
                                &CandidateBox::cell(1.0),
                                &wall,
                                |p| p,
                                1.0,
                            );
                        };
                        let slots = &order[*start..start + fluid];
                        let normals = &cell.vran[..*fluid];
                        // SAFETY: one thread; the slots are below the particle count.
                        unsafe {
                            batch.push::<false>(
                                c as u32, *start, slots, pos, &vel, normals, *corner, &period,
                                ghosts,
                            )
                        };
                    } else {
                        batch.push_scratch(c as u32, *start, *fluid, cell.len(), cell);
                    }
                    if batch.is_full() {
                        // SAFETY: one thread; AVX2 only when detected.
                        let bad =
                            unsafe { batch.finish(rule, &order, &vel, avx2, m, &mut wall_lanes) };
                        assert_eq!(bad, None);
                    }
                }
                // SAFETY: as above.
                let bad = unsafe { batch.finish(rule, &order, &vel, avx2, m, &mut wall_lanes) };
                assert_eq!(bad, None);
                assert_eq!(wall_lanes.map(f64::to_bits), wall_ref.map(f64::to_bits));
                let what = format!("{rule:?} avx2 {avx2} straight {straight}");
                assert_same_velocities(&lanes, &reference, &what);
            }
        }
    }
}
