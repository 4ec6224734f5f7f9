//! Streaming (SPEC §2 step 1, §3): ballistic motion for Δt under the body force,
//! r ← r + v Δt + ½ a Δt², v ← v + a Δt, periodic wrapping, and no-slip bounce-back at a wall.
//! The pass is fused with the binning into the shifted grid of the coming collision (one read and
//! one write of the particle state).
//!
//! Bounce-back variants (a parameter of the channel scene):
//! * [`BounceBack::Exact`]: the particle is reflected at the exact point and time where its path
//!   leaves the fluid, v' = 2 u_wall − v, and flies on for the rest of the step. For the channel
//!   the drive acts along the axis, so the cross-sectional path is exactly straight and the crossing
//!   exact.
//! * [`BounceBack::Halves`]: the paper's procedure (sect. 2, after ref. \[33\]): two halves of Δt/2;
//!   after a half that ends outside, move back along the path for Δt/4, put the particle onto the
//!   surface along the normal, reverse its velocity, move forward Δt/4.
//!
//! Momentum given to the wall (m (v − v') per bounce) is summed over fixed blocks of particles in a
//! fixed order, so the figure is the same for any thread count.

use crate::colloid::{Colloid, ColloidView, Impulse};
use crate::colloid_stream::{stream_near_colloid, NearOutcome, NearParticle};
use crate::error::{Error, Result};
use crate::fluid::Particles;
use crate::geometry::{Cylinder, PeriodicBox, Wall};
use crate::grid::{CellSort, Grid};
use crate::par;

/// Kolmogorov forcing: acceleration `amplitude · sin(wavenumber · y)` along x (used to measure ν).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kolmogorov {
    pub amplitude: f64,
    pub wavenumber: f64,
}

/// The body force per unit mass acting on every fluid particle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drive {
    /// Constant acceleration g (the pressure gradient of Poiseuille flow, per unit mass).
    pub body_force: [f64; 3],
    pub kolmogorov: Option<Kolmogorov>,
}

impl Drive {
    /// Acceleration at height `y`. The Kolmogorov term is evaluated at the start of the step, which
    /// is first-order accurate in the displacement (k λ ≪ 1 in every use).
    #[inline(always)]
    pub fn acceleration(&self, y: f64) -> [f64; 3] {
        let mut a = self.body_force;
        if let Some(k) = self.kolmogorov {
            a[0] += k.amplitude * (k.wavenumber * y).sin();
        }
        a
    }
}

/// How a particle that crossed a wall is put back (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BounceBack {
    Exact,
    Halves,
}

impl BounceBack {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "exact" => Ok(Self::Exact),
            "halves" => Ok(Self::Halves),
            _ => Err(crate::error::invalid(
                "bounce",
                s,
                "one of \"exact\", \"halves\"",
            )),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Halves => "halves",
        }
    }
}

/// The streaming domain: a periodic box, or the channel with its bounce-back rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Domain {
    Box(PeriodicBox),
    Channel { wall: Cylinder, bounce: BounceBack },
}

/// Particles per block of the impulse sums (fixed, so that sums do not depend on the threads).
pub const IMPULSE_BLOCK: usize = crate::grid::CHUNK_ALIGN;

#[inline(always)]
fn free_flight(p: &mut [f64; 3], v: &mut [f64; 3], a: [f64; 3], t: f64) {
    let h = 0.5 * t * t;
    for k in 0..3 {
        p[k] += v[k] * t + a[k] * h;
        v[k] += a[k] * t;
    }
}

/// The common case of a step's flight in straight-line code: under a constant drive, a flight that
/// ends inside the channel (or anywhere in the box) and needs at most one period's wrap. It gives the
/// bits of the general path ([`free_flight`], then [`stream_exact`]'s test and
/// [`PeriodicBox::wrap`]'s first branch) and leaves every other case to it.
#[derive(Debug, Clone, Copy)]
struct Straight {
    dt: f64,
    body_force: [f64; 3],
    periodic: [bool; 3],
    len: [f64; 3],
    /// Squared wall radius (+∞ in the box).
    r2: f64,
}

/// A block of particles for [`Straight::run`]: their state (streamed in place), the colloid's
/// far-particle filter if there is a colloid, where the filter's verdicts and the cells go (all of
/// one length), the cell histogram the streamed particles are counted in, and the list of the
/// particles left for the general path (their indices in the block, in order).
struct Block<'a> {
    pos: [&'a mut [f64]; 3],
    vel: [&'a mut [f64]; 3],
    far: Option<&'a FarFilter>,
    near: &'a mut [bool],
    cells: &'a mut [u32],
    hist: &'a mut [u32],
    left: &'a mut Vec<u32>,
}

/// The periodic axes of the box (`true`: all three) or of the channel (z only), the flight's and
/// the grid's alike.
const fn fixed_axes(boxed: bool) -> [bool; 3] {
    if boxed {
        [true; 3]
    } else {
        [false, false, true]
    }
}

impl Straight {
    fn new(domain: &Domain, drive: &Drive, dt: f64) -> Option<Self> {
        if drive.kolmogorov.is_some() {
            return None;
        }
        let (periodic, len, r2) = match *domain {
            Domain::Box(bx) => ([true; 3], bx.len, f64::INFINITY),
            Domain::Channel {
                wall,
                bounce: BounceBack::Exact,
            } => (
                [false, false, true],
                [0.0, 0.0, wall.length],
                wall.radius * wall.radius,
            ),
            Domain::Channel { .. } => return None,
        };
        Some(Self {
            dt,
            body_force: drive.body_force,
            periodic,
            len,
            r2,
        })
    }

    /// Stream the particles of `block` in place where the common case holds, with their cells in
    /// the grid shifted by `shift`, counted in `hist`; the others are appended to `left` in order,
    /// untouched but for `cells`, which the general path sets (a state it streams is finite). With a colloid, `near[j]` is [`FarFilter::mark`]'s verdict on the
    /// particle's state before the step (set at least for the particles left), and particles
    /// that may be near are left alone. AVX-512 when the processor has it, 8 particles
    /// per instruction, and the scalar twin otherwise: the same operations, so the same bits.
    fn run(&self, grid: &Grid, shift: [f64; 3], block: Block) {
        #[cfg(target_arch = "x86_64")]
        match crate::simd::simd_level() {
            // SAFETY: AVX-512F is present (checked at run time).
            2 => return unsafe { self.run_avx512(grid, shift, block) },
            // SAFETY: AVX2 is present (checked at run time).
            1 => return unsafe { self.run_avx2(grid, shift, block) },
            _ => {}
        }
        self.run_generic(grid, shift, block)
    }

    /// [`Straight::run_avx512`] with AVX2: 4 particles per instruction, masks as vectors, and
    /// blends of the loaded state instead of masked stores. The box and the channel (and each with
    /// or without the far-particle filter) get code of their own, without the tests of axes and
    /// walls they do not have; other cases take the code that reads them at run time.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, grid: &Grid, shift: [f64; 3], block: Block) {
        let far = block.far.is_some();
        // SAFETY (all arms): AVX2 is present (the caller's promise).
        unsafe {
            match (self.fixed_geometry(grid), far) {
                (Some(true), false) => self.run_avx2_for::<true, false>(grid, shift, block),
                (Some(true), true) => self.run_avx2_for::<true, true>(grid, shift, block),
                (Some(false), false) => self.run_avx2_for::<false, false>(grid, shift, block),
                (Some(false), true) => self.run_avx2_for::<false, true>(grid, shift, block),
                (None, _) => self.run_avx2_any(grid, shift, block),
            }
        }
    }

    /// Which flight with fixed geometry fits: `Some(true)` the box (periodic on every axis, no
    /// wall), `Some(false)` the channel (periodic along z only, the wall), `None` neither (the
    /// flight that reads the axes and the wall at run time).
    #[inline]
    fn fixed_geometry(&self, grid: &Grid) -> Option<bool> {
        let geometry = (self.periodic, grid.periodic, self.r2.is_finite());
        [true, false]
            .into_iter()
            .find(|&boxed| geometry == (fixed_axes(boxed), fixed_axes(boxed), !boxed))
    }

    /// [`Straight::run_avx2`] for the box (`BOX`: periodic on every axis, no wall) or the channel
    /// (periodic along z only, the wall), with the far-particle filter when `FAR`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2_for<const BOX: bool, const FAR: bool>(
        &self,
        grid: &Grid,
        shift: [f64; 3],
        block: Block,
    ) {
        // SAFETY: passed on.
        unsafe { self.run_avx2_with::<true, BOX, FAR>(fixed_axes(BOX), grid, shift, block) }
    }

    /// [`Straight::run_avx2`] with the axes, the wall and the filter read at run time.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2_any(&self, grid: &Grid, shift: [f64; 3], block: Block) {
        // SAFETY: passed on.
        unsafe { self.run_avx2_with::<false, false, false>(self.periodic, grid, shift, block) }
    }

    /// The AVX2 flight. `FIXED`: `periodic` (the flight's and the grid's axes alike), the wall
    /// (none when `BOX`) and the filter (`FAR`) are fixed at compile time; otherwise read from
    /// `self`, `grid` and `block`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn run_avx2_with<const FIXED: bool, const BOX: bool, const FAR: bool>(
        &self,
        periodic: [bool; 3],
        grid: &Grid,
        shift: [f64; 3],
        block: Block,
    ) {
        use std::arch::x86_64::*;
        let Block {
            pos: [x, y, z],
            vel: [vx, vy, vz],
            far,
            near,
            cells,
            hist,
            left,
        } = block;
        let n = cells.len();
        let (t, a) = (self.dt, self.body_force);
        let h = 0.5 * t * t;
        let [tv, hv] = [t, h].map(|c| _mm256_set1_pd(c));
        let av = a.map(|c| _mm256_set1_pd(c));
        // An axis without acceleration keeps its velocity (v + 0·t is v, but for the sign of a
        // zero), so its array is not stored again: the flight writes back fewer cache lines
        // (vx and vy in the channel, all three in the box; 0.3-0.5 ns per particle-step).
        let accelerated = a.map(|c| c != 0.0);
        let zero = _mm256_setzero_pd();
        let sign_bit = _mm256_set1_pd(-0.0);
        let abs = |x: __m256d| _mm256_andnot_pd(sign_bit, x);
        let r2 = _mm256_set1_pd(self.r2);
        let lo = grid.lo.map(|c| _mm256_set1_pd(c));
        let sh = shift.map(|c| _mm256_set1_pd(c));
        let lc = _mm256_set1_pd(grid.lc);
        let inv_lc = _mm256_set1_pd(grid.inv_lc);
        let top = grid.dims.map(|d| _mm256_set1_pd((d + 1) as f64));
        let dims = grid.dims.map(|d| _mm_set1_epi32(d as i32));
        let one = _mm_set1_epi32(1);
        let full = n - n % 4;
        let (px, py, pz) = (x.as_mut_ptr(), y.as_mut_ptr(), z.as_mut_ptr());
        let (pvx, pvy, pvz) = (vx.as_mut_ptr(), vy.as_mut_ptr(), vz.as_mut_ptr());
        let pc = cells.as_mut_ptr();
        assert!([
            x.len(),
            y.len(),
            z.len(),
            vx.len(),
            vy.len(),
            vz.len(),
            near.len(),
            cells.len()
        ]
        .iter()
        .all(|&l| l >= n));
        for j in (0..full).step_by(4) {
            // SAFETY: lanes j..j + 4 are within every slice (checked above).
            let p = [px, py, pz].map(|a| unsafe { _mm256_loadu_pd(a.add(j)) });
            let v = [pvx, pvy, pvz].map(|a| unsafe { _mm256_loadu_pd(a.add(j)) });
            // The same operations as the scalar path, one by one (no fused multiply-add).
            let f: [__m256d; 3] = [0, 1, 2].map(|k| {
                _mm256_add_pd(
                    p[k],
                    _mm256_add_pd(_mm256_mul_pd(v[k], tv), _mm256_mul_pd(av[k], hv)),
                )
            });
            let u: [__m256d; 3] = [0, 1, 2].map(|k| _mm256_add_pd(v[k], _mm256_mul_pd(av[k], tv)));
            let mut far_bits = 0xf;
            let mut ok = if FIXED && BOX {
                // No wall: every lane passes (a NaN or infinite one fails the wrap test below).
                _mm256_castsi256_pd(_mm256_set1_epi32(-1))
            } else {
                let rr = _mm256_add_pd(_mm256_mul_pd(f[0], f[0]), _mm256_mul_pd(f[1], f[1]));
                _mm256_cmp_pd::<_CMP_LE_OQ>(rr, r2)
            };
            if let (true, Some(ff)) = (!FIXED || FAR, far) {
                // FarFilter::maybe_near on the state before the step, lane by lane.
                let speed = _mm256_add_pd(
                    _mm256_add_pd(_mm256_add_pd(abs(v[0]), abs(v[1])), abs(v[2])),
                    _mm256_set1_pd(ff.sphere_speed),
                );
                let reach = _mm256_add_pd(
                    _mm256_set1_pd(ff.r0),
                    _mm256_mul_pd(speed, _mm256_set1_pd(ff.dt)),
                );
                let dist = |k: usize| {
                    let d = abs(_mm256_sub_pd(p[k], _mm256_set1_pd(ff.centre[k])));
                    let other = _mm256_sub_pd(_mm256_set1_pd(ff.period[k]), d);
                    // (d < other) ? d : other, as MINPD.
                    _mm256_min_pd(d, other)
                };
                // z first: along the channel most particles are far from the sphere on z alone
                // (the arrays are in cell order, z slowest, so the branch is rarely mispredicted),
                // and then the distance cannot change the verdict (an or).
                let dz = dist(2);
                let mut is_far = _mm256_cmp_pd::<_CMP_GE_OQ>(dz, reach);
                if _mm256_movemask_pd(is_far) != 0xf {
                    let [dx, dy] = [dist(0), dist(1)];
                    let dd = _mm256_add_pd(
                        _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                        _mm256_mul_pd(dz, dz),
                    );
                    let beyond = _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GE_OQ>(dd, _mm256_mul_pd(reach, reach)),
                        _mm256_cmp_pd::<_CMP_LT_OQ>(dd, _mm256_set1_pd(f64::INFINITY)),
                    );
                    is_far = _mm256_or_pd(beyond, is_far);
                }
                let short = _mm256_cmp_pd::<_CMP_LT_OQ>(reach, _mm256_set1_pd(ff.half_period));
                let certainly_far = _mm256_and_pd(is_far, short);
                ok = _mm256_and_pd(ok, certainly_far);
                far_bits = _mm256_movemask_pd(certainly_far);
            }
            let mut q = f;
            let mut idx = [_mm_setzero_si128(); 3];
            for k in 0..3 {
                if (FIXED && periodic[k]) || (!FIXED && self.periodic[k]) {
                    let l = _mm256_set1_pd(self.len[k]);
                    let above = _mm256_cmp_pd::<_CMP_GE_OQ>(f[k], l);
                    let below = _mm256_cmp_pd::<_CMP_LT_OQ>(f[k], zero);
                    let w = _mm256_blendv_pd(f[k], _mm256_sub_pd(f[k], l), above);
                    let w = _mm256_blendv_pd(w, _mm256_add_pd(f[k], l), below);
                    ok = _mm256_and_pd(
                        ok,
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(w, zero),
                            _mm256_cmp_pd::<_CMP_LT_OQ>(w, l),
                        ),
                    );
                    q[k] = w;
                }
                // Grid::cell_index on this axis, the same expression ((q − lo) − shift + lc) / lc
                // (only the lanes in `ok`, all finite, are kept).
                let d = _mm256_sub_pd(_mm256_sub_pd(q[k], lo[k]), sh[k]);
                let c = _mm256_mul_pd(_mm256_add_pd(d, lc), inv_lc);
                let c = _mm256_min_pd(_mm256_max_pd(c, zero), top[k]);
                let mut i = _mm_sub_epi32(_mm256_cvttpd_epi32(c), one);
                if (FIXED && periodic[k]) || (!FIXED && grid.periodic[k]) {
                    let neg = _mm_cmpgt_epi32(_mm_setzero_si128(), i);
                    i = _mm_add_epi32(i, _mm_and_si128(neg, dims[k]));
                    let high = _mm_cmpgt_epi32(i, _mm_sub_epi32(dims[k], one));
                    i = _mm_sub_epi32(i, _mm_and_si128(high, dims[k]));
                }
                let i = _mm_max_epi32(i, _mm_setzero_si128());
                idx[k] = _mm_min_epi32(i, _mm_sub_epi32(dims[k], one));
            }
            let c = _mm_add_epi32(
                idx[0],
                _mm_mullo_epi32(
                    dims[0],
                    _mm_add_epi32(idx[1], _mm_mullo_epi32(dims[1], idx[2])),
                ),
            );
            // Lanes not in `ok` get back what was loaded.
            for (k, a) in [px, py, pz].into_iter().enumerate() {
                // SAFETY: as above.
                unsafe { _mm256_storeu_pd(a.add(j), _mm256_blendv_pd(p[k], q[k], ok)) };
            }
            for (k, a) in [pvx, pvy, pvz].into_iter().enumerate() {
                if accelerated[k] {
                    // SAFETY: as above.
                    unsafe { _mm256_storeu_pd(a.add(j), _mm256_blendv_pd(v[k], u[k], ok)) };
                }
            }
            // Every lane's cell is stored; the general path sets those of the lanes left.
            // SAFETY: lanes j..j + 4 are within `cells` (checked above).
            unsafe { _mm_storeu_si128(pc.add(j) as *mut __m128i, c) };
            let ok_bits = _mm256_movemask_pd(ok);
            if far.is_some() && (!FIXED || FAR) && ok_bits != 0xf {
                // The filter's verdicts, read only for the particles left.
                for b in 0..4 {
                    near[j + b] = far_bits & (1 << b) == 0;
                }
            }
            count_or_leave(ok_bits as u32, 4, j, &cells[j..j + 4], hist, left);
        }
        let rest = Block {
            pos: [&mut x[full..n], &mut y[full..n], &mut z[full..n]],
            vel: [&mut vx[full..n], &mut vy[full..n], &mut vz[full..n]],
            far,
            near: &mut near[full..n],
            cells: &mut cells[full..n],
            hist,
            left,
        };
        self.run_generic_from(full, grid, shift, rest)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2")]
    unsafe fn run_avx512(&self, grid: &Grid, shift: [f64; 3], block: Block) {
        let far = block.far.is_some();
        let (every_axis, z_only) = (fixed_axes(true), fixed_axes(false));
        // SAFETY (all arms): AVX-512F and AVX2 are present (the caller's promise).
        unsafe {
            match (self.fixed_geometry(grid), far) {
                (Some(true), false) => {
                    self.run_avx512_with::<true, true, false>(every_axis, grid, shift, block)
                }
                (Some(true), true) => {
                    self.run_avx512_with::<true, true, true>(every_axis, grid, shift, block)
                }
                (Some(false), false) => {
                    self.run_avx512_with::<true, false, false>(z_only, grid, shift, block)
                }
                (Some(false), true) => {
                    self.run_avx512_with::<true, false, true>(z_only, grid, shift, block)
                }
                (None, _) => {
                    self.run_avx512_with::<false, false, false>(self.periodic, grid, shift, block)
                }
            }
        }
    }

    /// The AVX-512 flight: 8 particles per instruction, masks in k registers. `FIXED`, `BOX` and
    /// `FAR` as for [`Straight::run_avx2_with`]: the box and the channel get code of their own
    /// (with the run-time tests of the general code its constants and pointers stay on the stack;
    /// the box's stream −2.25 ± 0.35 ns per particle-step on 1 thread, −0.94 ± 0.20 on 2, the
    /// sphere scene's −1.04 ± 0.32 and −0.32 ± 0.18: one process, 20 pairs of 4-step blocks).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2")]
    #[inline]
    unsafe fn run_avx512_with<const FIXED: bool, const BOX: bool, const FAR: bool>(
        &self,
        periodic: [bool; 3],
        grid: &Grid,
        shift: [f64; 3],
        block: Block,
    ) {
        use std::arch::x86_64::*;
        let Block {
            pos: [x, y, z],
            vel: [vx, vy, vz],
            far,
            near,
            cells,
            hist,
            left,
        } = block;
        let n = cells.len();
        let (t, a) = (self.dt, self.body_force);
        let h = 0.5 * t * t;
        let [tv, hv] = [t, h].map(|c| _mm512_set1_pd(c));
        let av = a.map(|c| _mm512_set1_pd(c));
        // An axis without acceleration keeps its velocity (v + 0·t is v, but for the sign of a
        // zero), so its array is not stored again: the flight writes back fewer cache lines
        // (vx and vy in the channel, all three in the box; 0.3-0.5 ns per particle-step).
        let accelerated = a.map(|c| c != 0.0);
        let zero = _mm512_setzero_pd();
        let r2 = _mm512_set1_pd(self.r2);
        let lo = grid.lo.map(|c| _mm512_set1_pd(c));
        let sh = shift.map(|c| _mm512_set1_pd(c));
        let lc = _mm512_set1_pd(grid.lc);
        let inv_lc = _mm512_set1_pd(grid.inv_lc);
        let top = grid.dims.map(|d| _mm512_set1_pd((d + 1) as f64));
        let dims = grid.dims.map(|d| _mm256_set1_epi32(d as i32));
        let one = _mm256_set1_epi32(1);
        let full = n - n % 8;
        let (px, py, pz) = (x.as_mut_ptr(), y.as_mut_ptr(), z.as_mut_ptr());
        let (pvx, pvy, pvz) = (vx.as_mut_ptr(), vy.as_mut_ptr(), vz.as_mut_ptr());
        let pc = cells.as_mut_ptr();
        assert!([
            x.len(),
            y.len(),
            z.len(),
            vx.len(),
            vy.len(),
            vz.len(),
            near.len(),
            cells.len()
        ]
        .iter()
        .all(|&l| l >= n));
        const COUNT_GROUP: usize = 32;
        let mut oks = [0 as __mmask8; COUNT_GROUP];
        for j in (0..full).step_by(8) {
            // SAFETY: lanes j..j + 8 are within every slice (checked above).
            let p = [px, py, pz].map(|a| unsafe { _mm512_loadu_pd(a.add(j)) });
            let v = [pvx, pvy, pvz].map(|a| unsafe { _mm512_loadu_pd(a.add(j)) });
            // The same operations as the scalar path, one by one (no fused multiply-add).
            let f: [__m512d; 3] = [0, 1, 2].map(|k| {
                _mm512_add_pd(
                    p[k],
                    _mm512_add_pd(_mm512_mul_pd(v[k], tv), _mm512_mul_pd(av[k], hv)),
                )
            });
            let u: [__m512d; 3] = [0, 1, 2].map(|k| _mm512_add_pd(v[k], _mm512_mul_pd(av[k], tv)));
            let mut ok: __mmask8 = if FIXED && BOX {
                // No wall: every lane passes (a NaN or infinite one fails the wrap test below).
                0xff
            } else {
                let rr = _mm512_add_pd(_mm512_mul_pd(f[0], f[0]), _mm512_mul_pd(f[1], f[1]));
                _mm512_cmp_pd_mask::<_CMP_LE_OQ>(rr, r2)
            };
            let mut maybe_near: __mmask8 = 0;
            if let (true, Some(ff)) = (!FIXED || FAR, far) {
                // FarFilter::maybe_near on the state before the step, lane by lane.
                let speed = _mm512_add_pd(
                    _mm512_add_pd(
                        _mm512_add_pd(_mm512_abs_pd(v[0]), _mm512_abs_pd(v[1])),
                        _mm512_abs_pd(v[2]),
                    ),
                    _mm512_set1_pd(ff.sphere_speed),
                );
                let reach = _mm512_add_pd(
                    _mm512_set1_pd(ff.r0),
                    _mm512_mul_pd(speed, _mm512_set1_pd(ff.dt)),
                );
                let dist = |k: usize| {
                    let d = _mm512_abs_pd(_mm512_sub_pd(p[k], _mm512_set1_pd(ff.centre[k])));
                    let other = _mm512_sub_pd(_mm512_set1_pd(ff.period[k]), d);
                    // (d < other) ? d : other, as MINPD.
                    _mm512_min_pd(d, other)
                };
                // z first, then the distance, as in the AVX2 flight.
                let dz = dist(2);
                let mut is_far: __mmask8 = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(dz, reach);
                if is_far != 0xff {
                    let [dx, dy] = [dist(0), dist(1)];
                    let dd = _mm512_add_pd(
                        _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                        _mm512_mul_pd(dz, dz),
                    );
                    is_far |= _mm512_cmp_pd_mask::<_CMP_GE_OQ>(dd, _mm512_mul_pd(reach, reach))
                        & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(dd, _mm512_set1_pd(f64::INFINITY));
                }
                let short = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(reach, _mm512_set1_pd(ff.half_period));
                maybe_near = !(is_far & short);
                ok &= !maybe_near;
            }
            let mut q = f;
            let mut idx = [_mm256_setzero_si256(); 3];
            for k in 0..3 {
                if (FIXED && periodic[k]) || (!FIXED && self.periodic[k]) {
                    let l = _mm512_set1_pd(self.len[k]);
                    let above = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(f[k], l);
                    let below = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(f[k], zero);
                    let w = _mm512_mask_sub_pd(f[k], above, f[k], l);
                    let w = _mm512_mask_add_pd(w, below, f[k], l);
                    ok &= _mm512_cmp_pd_mask::<_CMP_GE_OQ>(w, zero)
                        & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(w, l);
                    q[k] = w;
                }
                // Grid::cell_index on this axis, the same expression ((q − lo) − shift + lc) / lc
                // (only the lanes in `ok`, all finite, are kept).
                let d = _mm512_sub_pd(_mm512_sub_pd(q[k], lo[k]), sh[k]);
                let c = _mm512_mul_pd(_mm512_add_pd(d, lc), inv_lc);
                let c = _mm512_min_pd(_mm512_max_pd(c, zero), top[k]);
                let mut i = _mm256_sub_epi32(_mm512_cvttpd_epi32(c), one);
                if (FIXED && periodic[k]) || (!FIXED && grid.periodic[k]) {
                    let neg = _mm256_cmpgt_epi32(_mm256_setzero_si256(), i);
                    i = _mm256_add_epi32(i, _mm256_and_si256(neg, dims[k]));
                    let high = _mm256_cmpgt_epi32(i, _mm256_sub_epi32(dims[k], one));
                    i = _mm256_sub_epi32(i, _mm256_and_si256(high, dims[k]));
                }
                let i = _mm256_max_epi32(i, _mm256_setzero_si256());
                idx[k] = _mm256_min_epi32(i, _mm256_sub_epi32(dims[k], one));
            }
            let c = _mm256_add_epi32(
                idx[0],
                _mm256_mullo_epi32(
                    dims[0],
                    _mm256_add_epi32(idx[1], _mm256_mullo_epi32(dims[1], idx[2])),
                ),
            );
            for (k, a) in [px, py, pz].into_iter().enumerate() {
                // SAFETY: as above.
                unsafe { _mm512_mask_storeu_pd(a.add(j), ok, q[k]) };
            }
            for (k, a) in [pvx, pvy, pvz].into_iter().enumerate() {
                if accelerated[k] {
                    // SAFETY: as above.
                    unsafe { _mm512_mask_storeu_pd(a.add(j), ok, u[k]) };
                }
            }
            // Every lane's cell is stored; the general path sets those of the lanes left.
            // SAFETY: lanes j..j + 8 are within `cells` (checked above).
            unsafe { _mm256_storeu_si256(pc.add(j) as *mut __m256i, c) };
            if far.is_some() && (!FIXED || FAR) && ok != 0xff {
                // The filter's verdicts, read only for the particles left (as in the AVX2
                // flight: 8 byte stores a vector cost the sphere scene's flight ~1 ns per
                // particle-step).
                for b in 0..8 {
                    near[j + b] = maybe_near & (1 << b) != 0;
                }
            }
            // Counted a group of 32 vectors at a time, after their flight: the histogram's
            // increments (a chain through memory where neighbours share a cell) then wait on no
            // loads of the particles. Box and sphere scenes, 1 and 2 threads: stream −0.7 to
            // −1.3 ns per particle-step (one process, 20 pairs of 4-step blocks each).
            let q = (j / 8) % COUNT_GROUP;
            oks[q] = ok;
            if q == COUNT_GROUP - 1 || j + 8 == full {
                let j0 = j - 8 * q;
                for (r, &m) in oks[..=q].iter().enumerate() {
                    let jr = j0 + 8 * r;
                    count_or_leave(m as u32, 8, jr, &cells[jr..jr + 8], hist, left);
                }
            }
        }
        let rest = Block {
            pos: [&mut x[full..n], &mut y[full..n], &mut z[full..n]],
            vel: [&mut vx[full..n], &mut vy[full..n], &mut vz[full..n]],
            far,
            near: &mut near[full..n],
            cells: &mut cells[full..n],
            hist,
            left,
        };
        self.run_generic_from(full, grid, shift, rest)
    }

    #[inline(always)]
    fn run_generic(&self, grid: &Grid, shift: [f64; 3], block: Block) {
        self.run_generic_from(0, grid, shift, block)
    }

    /// [`Straight::run_generic`] on a block that starts at particle `first` of the caller's block
    /// (the indices in `left` count from there).
    #[inline(always)]
    fn run_generic_from(&self, first: usize, grid: &Grid, shift: [f64; 3], block: Block) {
        let Block {
            pos: [x, y, z],
            vel: [vx, vy, vz],
            far,
            near,
            cells,
            hist,
            left,
        } = block;
        let n = cells.len();
        let (x, y, z) = (&mut x[..n], &mut y[..n], &mut z[..n]);
        let (vx, vy, vz) = (&mut vx[..n], &mut vy[..n], &mut vz[..n]);
        let (near, cells) = (&mut near[..n], &mut cells[..n]);
        let (t, a) = (self.dt, self.body_force);
        let h = 0.5 * t * t;
        for j in 0..n {
            let p = [x[j], y[j], z[j]];
            let v = [vx[j], vy[j], vz[j]];
            let f = [0, 1, 2].map(|k| p[k] + (v[k] * t + a[k] * h));
            let u = [0, 1, 2].map(|k| v[k] + a[k] * t);
            let mut ok = f[0] * f[0] + f[1] * f[1] <= self.r2;
            if let Some(ff) = far {
                near[j] = ff.maybe_near(p, v);
                ok &= !near[j];
            }
            let mut q = f;
            for k in 0..3 {
                if self.periodic[k] {
                    let (w, l) = (f[k], self.len[k]);
                    let w = if w >= l { w - l } else { w };
                    let w = if f[k] < 0.0 { f[k] + l } else { w };
                    ok &= w >= 0.0 && w < l;
                    q[k] = w;
                }
            }
            let c = grid.cell_index(q, shift);
            cells[j] = c;
            if ok {
                (x[j], y[j], z[j]) = (q[0], q[1], q[2]);
                (vx[j], vy[j], vz[j]) = (u[0], u[1], u[2]);
                hist[c as usize] += 1;
            } else {
                left.push((first + j) as u32);
            }
        }
    }
}

/// Count the streamed lanes of a vector of `lanes` particles starting at `j` (bit b of `ok`: lane b
/// was streamed) in `hist` by their `cells`, and append the others to `left`.
#[inline(always)]
fn count_or_leave(
    ok: u32,
    lanes: usize,
    j: usize,
    cells: &[u32],
    hist: &mut [u32],
    left: &mut Vec<u32>,
) {
    if ok == (1 << lanes) - 1 {
        for &c in cells {
            hist[c as usize] += 1;
        }
        return;
    }
    for (b, &c) in cells.iter().enumerate() {
        if ok & (1 << b) != 0 {
            hist[c as usize] += 1;
        } else {
            left.push((j + b) as u32);
        }
    }
}

/// Stream one particle for `dt` inside `wall` with exact bounce-back; returns the momentum (per
/// unit mass) given to the wall.
#[inline]
pub fn stream_exact<W: Wall>(
    p: &mut [f64; 3],
    v: &mut [f64; 3],
    a: [f64; 3],
    dt: f64,
    wall: &W,
) -> [f64; 3] {
    let mut q = *p;
    let mut u = *v;
    free_flight(&mut q, &mut u, a, dt);
    if !wall.is_outside(q) {
        *p = q;
        *v = u;
        return [0.0; 3];
    }
    let mut given = [0.0; 3];
    let mut left = dt;
    // A path may cross more than once only in corners of composite geometries; a few rounds suffice.
    for _ in 0..4 {
        let t = wall.exit_time(*p, *v).map_or(left, |t| t.min(left));
        free_flight(p, v, a, t);
        left -= t;
        let uw = wall.surface_velocity(*p);
        for k in 0..3 {
            let reflected = 2.0 * uw[k] - v[k];
            given[k] += v[k] - reflected;
            v[k] = reflected;
        }
        let mut q = *p;
        let mut u = *v;
        free_flight(&mut q, &mut u, a, left);
        if !wall.is_outside(q) {
            *p = q;
            *v = u;
            return given;
        }
    }
    // Post-condition: never outside (rounding at a grazing crossing).
    free_flight(p, v, a, left);
    *p = wall.project_inside(*p);
    given
}

/// Stream one particle for `dt` with the paper's two-halves bounce-back (module docs); returns the
/// momentum (per unit mass) given to the wall.
#[inline]
pub fn stream_halves<W: Wall>(
    p: &mut [f64; 3],
    v: &mut [f64; 3],
    a: [f64; 3],
    dt: f64,
    wall: &W,
) -> [f64; 3] {
    let half = 0.5 * dt;
    let mut given = [0.0; 3];
    for _ in 0..2 {
        free_flight(p, v, a, half);
        if wall.is_outside(*p) {
            for k in 0..3 {
                p[k] -= v[k] * 0.5 * half;
            }
            *p = wall.surface_point(*p);
            let uw = wall.surface_velocity(*p);
            for k in 0..3 {
                let reflected = 2.0 * uw[k] - v[k];
                given[k] += v[k] - reflected;
                v[k] = reflected;
                p[k] += v[k] * 0.5 * half;
            }
            *p = wall.project_inside(*p);
        }
    }
    given
}

/// What streaming gave to the wall and to the colloid.
#[derive(Debug, Clone, Copy, Default)]
pub struct StreamTransfer {
    /// Momentum given to the wall.
    pub wall: [f64; 3],
    /// Momentum and angular momentum (about the centre) given to the colloid.
    pub colloid: Impulse,
    /// The colloid's state at the end of streaming and what else happened near it.
    pub near: Option<NearOutcome>,
    /// Particles put out of the sphere without momentum exchange (see `put_out_of_sphere`).
    pub reach_misses: u64,
    /// Wall seconds spent streaming the particles near the colloid (part of the pass).
    pub near_seconds: f64,
}

/// Particles per block of the far-particle filter.
const FAR_BLOCK: usize = 256;

/// A cheap, vectorizable rejection of the particles that cannot reach the sphere within the step
/// (nearly all of them), before the exact near-set test: that test needs |d| < r0 + s Δt for some
/// image, with s ≤ |v|₁ + |V|₁ (the 1-norm bounds the flight's length); while that reach is below
/// half the shortest period, the other images are farther still. min(|d_k|, L − |d_k|) is the
/// nearest image's distance along a periodic axis (positions wrapped into [0, L); otherwise it is
/// smaller, and the particle goes to the exact test). A particle is far when it is on z alone
/// (most are, and the vector flights then skip x and y) or when its distance is: the ball of the
/// reach passes about 900 particles a step to the exact test in the paper's channel with a sphere
/// of a/R = 0.3, where its enclosing cube passed 10 000 (counted, December 2026).
/// Non-finite numbers also go to the exact test.
#[derive(Debug, Clone, Copy)]
pub struct FarFilter {
    centre: [f64; 3],
    /// |V|₁ of the sphere.
    sphere_speed: f64,
    r0: f64,
    dt: f64,
    /// The period on periodic axes, +∞ on open ones.
    period: [f64; 3],
    half_period: f64,
}

impl FarFilter {
    /// `out[i]` = whether particle i may be near (false: it certainly is not).
    fn mark(&self, pos: [&[f64]; 3], vel: [&[f64]; 3], out: &mut [bool]) {
        #[cfg(target_arch = "x86_64")]
        match crate::simd::simd_level() {
            // SAFETY: AVX-512F is present (checked at run time).
            2 => return unsafe { self.mark_avx512(pos, vel, out) },
            // SAFETY: AVX2 is present (checked at run time).
            1 => return unsafe { self.mark_avx2(pos, vel, out) },
            _ => {}
        }
        self.mark_generic(pos, vel, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn mark_avx2(&self, pos: [&[f64]; 3], vel: [&[f64]; 3], out: &mut [bool]) {
        self.mark_generic(pos, vel, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn mark_avx512(&self, pos: [&[f64]; 3], vel: [&[f64]; 3], out: &mut [bool]) {
        self.mark_generic(pos, vel, out)
    }

    #[inline(always)]
    fn mark_generic(&self, pos: [&[f64]; 3], vel: [&[f64]; 3], out: &mut [bool]) {
        let n = out.len();
        let [x, y, z] = pos.map(|a| &a[..n]);
        let [vx, vy, vz] = vel.map(|a| &a[..n]);
        for i in 0..n {
            out[i] = self.maybe_near([x[i], y[i], z[i]], [vx[i], vy[i], vz[i]]);
        }
    }

    /// Whether the particle at `p` with velocity `v` may be near (false: it certainly is not).
    #[inline(always)]
    fn maybe_near(&self, p: [f64; 3], v: [f64; 3]) -> bool {
        let s = v[0].abs() + v[1].abs() + v[2].abs() + self.sphere_speed;
        let reach = self.r0 + s * self.dt;
        let d = [0, 1, 2].map(|k| {
            let d = (p[k] - self.centre[k]).abs();
            let other = self.period[k] - d;
            if d < other {
                d
            } else {
                other
            }
        });
        // Far on z alone, or at a distance of at least the reach (|d|² below ∞: a non-finite
        // distance goes to the exact test); the vector flights take the same steps.
        let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let far = d[2] >= reach || (dd >= reach * reach && dd < f64::INFINITY);
        !(far && reach < self.half_period)
    }
}

/// Stream every particle for `dt` in `domain`, wrap periodic directions, and record its cell of
/// the grid shifted by `shift` in `sort.cell_of` together with per-chunk histograms for the
/// counting sort. Returns what the wall and the colloid received.
#[allow(clippy::too_many_arguments)]
pub fn stream_and_bin(
    parts: &mut Particles,
    sort: &mut CellSort,
    domain: &Domain,
    grid: &Grid,
    shift: [f64; 3],
    drive: &Drive,
    dt: f64,
    m: f64,
    colloid: Option<&ColloidView>,
) -> Result<StreamTransfer> {
    // Particles farther than this from the sphere's start position cannot reach it in one step:
    // relative flight |w| Δt plus ½ |a_fluid − A| Δt² for the accelerations (fluid drive, force on
    // the sphere), with a margin.
    let drive_bound = {
        let g = drive.body_force;
        (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
            + drive.kolmogorov.map_or(0.0, |k| k.amplitude.abs())
    };
    // Reach = r0 + |v − V| Δt with r0 = a + ½ |a_fluid − A| Δt² (with a margin) + the near set's
    // margin. Most particles are far: a bound with the 1-norm of v − V rejects them cheaply.
    let near_set = colloid.map(|c| {
        let a = c.colloid.acceleration();
        let acc = drive_bound + (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let r0 = c.colloid.radius + 0.5 * acc * dt * dt * 1.01 + c.margin + 1e-6;
        (c, r0, c.colloid.velocity, c.colloid.position)
    });
    let wall_radius = match *domain {
        Domain::Channel { wall, .. } => Some(wall.radius),
        Domain::Box(_) => None,
    };
    let far_filter = near_set.map(|(c, r0, vc, xc)| FarFilter {
        centre: xc,
        sphere_speed: vc[0].abs() + vc[1].abs() + vc[2].abs(),
        r0,
        dt,
        period: [0, 1, 2].map(|k| {
            if c.periodic[k] {
                c.len[k]
            } else {
                f64::INFINITY
            }
        }),
        half_period: (0..3)
            .filter(|&k| c.periodic[k])
            .map(|k| 0.5 * c.len[k])
            .fold(f64::INFINITY, f64::min),
    });
    let near = move |p: [f64; 3], v: [f64; 3]| {
        near_set.is_some_and(|(c, r0, vc, xc)| {
            let d0 = c.offset(p, xc);
            let w = [v[0] - vc[0], v[1] - vc[1], v[2] - vc[2]];
            // A particle that reaches the wall within the step comes back on another path: its
            // distance to the sphere changes by at most (|v| + |V|) Δt (speeds in the 1-norm, an
            // upper bound), whatever the direction.
            let reflects = wall_radius.is_some_and(|rw| {
                let q = [p[0] + v[0] * dt, p[1] + v[1] * dt];
                (q[0] * q[0] + q[1] * q[1]).sqrt() + 0.5 * drive_bound * dt * dt >= rw
            });
            let speed = if reflects {
                v[0].abs() + v[1].abs() + v[2].abs() + vc[0].abs() + vc[1].abs() + vc[2].abs()
            } else {
                w[0].abs() + w[1].abs() + w[2].abs()
            };
            let bound = r0 + speed * dt;
            c.any_image(d0, w, dt, bound, |d| {
                let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if dd >= bound * bound {
                    return false;
                }
                if reflects {
                    return true;
                }
                // Closest approach of the straight relative path to the start-of-step path within
                // the step (the accelerations are in r0): only particles passing within r0 can
                // meet it.
                let ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
                let dw = d[0] * w[0] + d[1] * w[1] + d[2] * w[2];
                let t = if ww > 0.0 {
                    (-dw / ww).clamp(0.0, dt)
                } else {
                    0.0
                };
                let e = [d[0] + w[0] * t, d[1] + w[1] * t, d[2] + w[2] * t];
                e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < r0 * r0
            })
        })
    };
    let is_near = near;
    let straight = Straight::new(domain, drive, dt);
    let (sums, deferred) = match *domain {
        Domain::Box(bx) => {
            let l = bx.len;
            stream_chunks(
                parts,
                sort,
                grid,
                shift,
                drive,
                far_filter.as_ref(),
                straight,
                is_near,
                move |p, v, a| {
                    free_flight(p, v, a, dt);
                    for k in 0..3 {
                        p[k] = PeriodicBox::wrap(p[k], l[k]);
                    }
                    None
                },
            )?
        }
        Domain::Channel { wall, bounce } => {
            let lz = wall.length;
            stream_chunks(
                parts,
                sort,
                grid,
                shift,
                drive,
                far_filter.as_ref(),
                straight,
                is_near,
                move |p, v, a| {
                    let given = match bounce {
                        BounceBack::Exact => stream_exact(p, v, a, dt, &wall),
                        BounceBack::Halves => stream_halves(p, v, a, dt, &wall),
                    };
                    p[2] = PeriodicBox::wrap(p[2], lz);
                    (given != [0.0; 3]).then(|| [given[0] * m, given[1] * m, given[2] * m])
                },
            )?
        }
    };
    // The particles that may reach the sphere are streamed with it, events in time order.
    let mut wall_total = sums;
    let mut colloid_total = Impulse::default();
    let mut near_outcome = None;
    let mut misses = 0;
    let near_clock = std::time::Instant::now();
    if let Some(col) = colloid {
        let (wall, l) = match *domain {
            Domain::Box(bx) => (None, bx.len),
            Domain::Channel { wall, .. } => (Some(wall), [0.0, 0.0, wall.length]),
        };
        let mut near: Vec<NearParticle> = deferred
            .iter()
            .map(|&i| {
                let p = [parts.x[i], parts.y[i], parts.z[i]];
                let v = [parts.vx[i], parts.vy[i], parts.vz[i]];
                NearParticle::new(i, p, v, drive.acceleration(p[1]))
            })
            .collect();
        let out = stream_near_colloid(&mut near, col, wall.as_ref(), dt, m);
        let len = CellSort::chunk_len(parts.len(), sort.chunk_hist.len());
        for q in &near {
            let (i, mut p, v) = (q.slot, q.p, q.v);
            for k in 0..3 {
                if col.periodic[k] {
                    p[k] = PeriodicBox::wrap(p[k], l[k]);
                }
            }
            if !(p.iter().chain(&v).all(|x| x.is_finite())) {
                return Err(Error::NonFinite {
                    step: 0,
                    what: format!(
                        "position of particle id {} after streaming near the colloid",
                        parts.id[i]
                    ),
                });
            }
            parts.x[i] = p[0];
            parts.y[i] = p[1];
            parts.z[i] = p[2];
            parts.vx[i] = v[0];
            parts.vy[i] = v[1];
            parts.vz[i] = v[2];
            let c = grid.locate(p, shift).cell;
            sort.cell_of[i] = c;
            sort.chunk_hist[i / len][c as usize] += 1;
        }
        for k in 0..3 {
            wall_total[k] += out.fluid_wall[k];
        }
        colloid_total = out.impulse;
        if out.deviation > col.margin || !out.complete {
            misses = put_out_of_sphere(parts, sort, grid, shift, col, &out.colloid, &near);
        }
        near_outcome = Some(out);
    }
    let sums = [
        wall_total[0],
        wall_total[1],
        wall_total[2],
        colloid_total.momentum[0],
        colloid_total.momentum[1],
        colloid_total.momentum[2],
        colloid_total.angular[0],
        colloid_total.angular[1],
        colloid_total.angular[2],
    ];
    Ok(StreamTransfer {
        wall: [sums[0], sums[1], sums[2]],
        colloid: Impulse {
            momentum: [sums[3], sums[4], sums[5]],
            angular: [sums[6], sums[7], sums[8]],
        },
        near: near_outcome,
        reach_misses: misses,
        near_seconds: if colloid.is_some() {
            near_clock.elapsed().as_secs_f64()
        } else {
            0.0
        },
    })
}

/// The rare case in which the sphere strayed from its start-of-step path by more than the margin
/// of the near set (or a trapped particle exhausted the event budget): particles streamed without
/// it may end inside it. They are put onto its surface (momentum not exchanged: a defect, counted
/// and reported as `reach_misses`).
fn put_out_of_sphere(
    parts: &mut Particles,
    sort: &mut CellSort,
    grid: &Grid,
    shift: [f64; 3],
    col: &ColloidView,
    end: &Colloid,
    near: &[NearParticle],
) -> u64 {
    let len = CellSort::chunk_len(parts.len(), sort.chunk_hist.len());
    let surface = end.surface([0.0; 3], end.velocity);
    let mut with_sphere = vec![false; parts.len()];
    for q in near {
        with_sphere[q.slot] = true;
    }
    let mut misses = 0;
    for i in 0..parts.len() {
        let p = [parts.x[i], parts.y[i], parts.z[i]];
        let d = col.offset(p, end.position);
        if with_sphere[i] || !surface.is_outside(d) {
            continue;
        }
        misses += 1;
        let pushed = surface.surface_point(d);
        let mut q = [0, 1, 2].map(|k| p[k] + pushed[k] - d[k]);
        for k in 0..3 {
            if col.periodic[k] {
                q[k] = PeriodicBox::wrap(q[k], col.len[k]);
            }
        }
        parts.x[i] = q[0];
        parts.y[i] = q[1];
        parts.z[i] = q[2];
        let old = sort.cell_of[i] as usize;
        let c = grid.locate(q, shift).cell;
        sort.chunk_hist[i / len][old] -= 1;
        sort.chunk_hist[i / len][c as usize] += 1;
        sort.cell_of[i] = c;
    }
    misses
}

#[allow(clippy::too_many_arguments)]
fn stream_chunks(
    parts: &mut Particles,
    sort: &mut CellSort,
    grid: &Grid,
    shift: [f64; 3],
    drive: &Drive,
    far_filter: Option<&FarFilter>,
    straight: Option<Straight>,
    defer: impl Fn([f64; 3], [f64; 3]) -> bool + Sync + Send,
    move_one: impl Fn(&mut [f64; 3], &mut [f64; 3], [f64; 3]) -> Option<[f64; 3]> + Sync + Send,
) -> Result<([f64; 3], Vec<usize>)> {
    let n = parts.len();
    let chunks = sort.chunk_hist.len();
    let len = CellSort::chunk_len(n, chunks);
    // Chunks beyond the particle range (more chunks than particles) keep empty histograms.
    for h in sort.chunk_hist.iter_mut().skip(n.div_ceil(len)) {
        h.iter_mut().for_each(|v| *v = 0);
    }
    let jobs: Vec<_> = parts
        .x
        .chunks_mut(len)
        .zip(parts.y.chunks_mut(len))
        .zip(parts.z.chunks_mut(len))
        .zip(parts.vx.chunks_mut(len))
        .zip(parts.vy.chunks_mut(len))
        .zip(parts.vz.chunks_mut(len))
        .zip(sort.cell_of.chunks_mut(len))
        .zip(sort.chunk_hist.iter_mut())
        .map(|(((((((x, y), z), vx), vy), vz), c), h)| (x, y, z, vx, vy, vz, c, h))
        .collect();
    let results: Vec<(Option<usize>, Vec<[f64; 3]>, Vec<usize>)> = par::map(
        jobs.into_iter().enumerate().collect(),
        |(k, (x, y, z, vx, vy, vz, cell, hist))| {
            hist.iter_mut().for_each(|v| *v = 0);
            let mut first_bad = None;
            let mut block_sums = vec![[0.0; 3]; x.len().div_ceil(IMPULSE_BLOCK)];
            let mut deferred = Vec::new();
            let mut maybe_near = [false; FAR_BLOCK];
            let mut left = Vec::with_capacity(FAR_BLOCK);
            for b in (0..x.len()).step_by(FAR_BLOCK) {
                let e = (b + FAR_BLOCK).min(x.len());
                let m = e - b;
                left.clear();
                match straight {
                    Some(s) => s.run(
                        grid,
                        shift,
                        Block {
                            pos: [&mut x[b..e], &mut y[b..e], &mut z[b..e]],
                            vel: [&mut vx[b..e], &mut vy[b..e], &mut vz[b..e]],
                            far: far_filter,
                            near: &mut maybe_near[..m],
                            cells: &mut cell[b..e],
                            hist: &mut hist[..],
                            left: &mut left,
                        },
                    ),
                    None => {
                        if let Some(f) = far_filter {
                            f.mark(
                                [&x[b..e], &y[b..e], &z[b..e]],
                                [&vx[b..e], &vy[b..e], &vz[b..e]],
                                &mut maybe_near[..m],
                            );
                        }
                        left.extend(0..m as u32);
                    }
                }
                // Of the particles left, those that may meet the colloid are set aside; the rest
                // one by one (bounces, wraps by more than a period, Kolmogorov forcing, the
                // paper's bounce rule), in order, and counted in the histogram.
                for &j in &left {
                    let (j, i) = (j as usize, b + j as usize);
                    if far_filter.is_some()
                        && maybe_near[j]
                        && defer([x[i], y[i], z[i]], [vx[i], vy[i], vz[i]])
                    {
                        deferred.push(k * len + i);
                        continue;
                    }
                    let mut p = [x[i], y[i], z[i]];
                    let mut v = [vx[i], vy[i], vz[i]];
                    let a = drive.acceleration(y[i]);
                    if let Some(g) = move_one(&mut p, &mut v, a) {
                        let s = &mut block_sums[i / IMPULSE_BLOCK];
                        for q in 0..3 {
                            s[q] += g[q];
                        }
                    }
                    if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite())
                        && first_bad.is_none()
                    {
                        first_bad = Some(i);
                    }
                    (x[i], y[i], z[i]) = (p[0], p[1], p[2]);
                    (vx[i], vy[i], vz[i]) = (v[0], v[1], v[2]);
                    cell[i] = grid.cell_index(p, shift);
                    hist[cell[i] as usize] += 1;
                }
            }
            (first_bad, block_sums, deferred)
        },
    );
    let mut total = [0.0; 3];
    let mut all_deferred = Vec::new();
    for (k, (bad, sums, deferred)) in results.into_iter().enumerate() {
        if let Some(i) = bad {
            let slot = k * len + i;
            return Err(Error::NonFinite {
                step: 0,
                what: format!("position of particle id {} after streaming", parts.id[slot]),
            });
        }
        for s in sums {
            for j in 0..3 {
                total[j] += s[j];
            }
        }
        all_deferred.extend(deferred);
    }
    Ok((total, all_deferred))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The straight-line flight (vector code where the processor has it, and the scalar twin)
    /// gives, particle by particle, the bits of the general path, and leaves alone exactly the
    /// particles the general path must take: bounces, wraps by more than a period, and those the
    /// colloid's far-particle filter does not rule out (its verdicts equal `FarFilter::mark`'s).
    #[test]
    fn straight_flight_equals_the_general_path() {
        type Vec3s = [Vec<f64>; 3];
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let wall = Cylinder::new(4.0, 6.0, 1.0).unwrap();
        let scenes = [
            (
                Domain::Box(PeriodicBox::new([5.0, 4.0, 6.0], 1.0).unwrap()),
                Grid::new(1.0, [5, 4, 6]),
            ),
            (
                Domain::Channel {
                    wall,
                    bounce: BounceBack::Exact,
                },
                Grid::channel(1.0, 4.0, 6.0),
            ),
        ];
        let drive = Drive {
            body_force: [1e-3, -2e-3, 5e-2],
            kolmogorov: None,
        };
        for ((domain, grid), with_filter) in scenes.iter().flat_map(|&s| [(s, false), (s, true)]) {
            let straight = Straight::new(&domain, &drive, 0.1).unwrap();
            let l = match domain {
                Domain::Box(b) => b.len,
                Domain::Channel { wall, .. } => [wall.radius, wall.radius, wall.length],
            };
            let n = 1003;
            let mut pos: [Vec<f64>; 3] = Default::default();
            let mut vel: [Vec<f64>; 3] = Default::default();
            for j in 0..n {
                for k in 0..3 {
                    // Mostly inside; some exactly on a period's edge, some with wild speeds.
                    let mut x = uniform() * l[k];
                    if matches!(domain, Domain::Channel { .. }) && k < 2 {
                        x = (2.0 * uniform() - 1.0) * 0.7 * l[k];
                    }
                    if j % 17 == 0 {
                        x = if j % 2 == 0 {
                            0.0
                        } else {
                            l[k] * (1.0 - f64::EPSILON)
                        };
                    }
                    pos[k].push(x);
                    let scale = if j % 29 == 0 { 300.0 } else { 2.0 };
                    vel[k].push((uniform() - 0.5) * scale);
                }
            }
            let centre = [0.5 * l[0], 0.4 * l[1], 0.3 * l[2]];
            let far = FarFilter {
                centre: match domain {
                    Domain::Box(_) => centre,
                    Domain::Channel { .. } => [0.5, -0.5, centre[2]],
                },
                sphere_speed: 0.3,
                r0: 1.2,
                dt: 0.1,
                period: match domain {
                    Domain::Box(b) => b.len,
                    Domain::Channel { wall, .. } => [f64::INFINITY, f64::INFINITY, wall.length],
                },
                half_period: 0.5 * l.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
            };
            let mut marked = vec![false; n];
            if with_filter {
                far.mark_generic(
                    [&pos[0], &pos[1], &pos[2]],
                    [&vel[0], &vel[1], &vel[2]],
                    &mut marked,
                );
            }
            let shift = grid.random_shift(4, 9);
            // path: 0 scalar, 1 AVX2 (the box's or the channel's own code), 2 AVX-512 (each one
            // the processor has), 3 the dispatch, 4 AVX2 with the geometry read at run time.
            let run = |path: u8| {
                let (mut p, mut v) = (pos.clone(), vel.clone());
                let mut cells = vec![u32::MAX; n];
                let (mut hist, mut left) = (vec![0u32; grid.cell_count()], Vec::new());
                let mut near = vec![false; n];
                let [x, y, z] = &mut p;
                let [vx, vy, vz] = &mut v;
                let block = Block {
                    pos: [&mut x[..], &mut y[..], &mut z[..]],
                    vel: [&mut vx[..], &mut vy[..], &mut vz[..]],
                    far: with_filter.then_some(&far),
                    near: &mut near,
                    cells: &mut cells,
                    hist: &mut hist,
                    left: &mut left,
                };
                match path {
                    0 => straight.run_generic(&grid, shift, block),
                    // SAFETY: AVX2 is present (path 1 runs only then).
                    #[cfg(target_arch = "x86_64")]
                    1 => unsafe { straight.run_avx2(&grid, shift, block) },
                    // SAFETY: AVX2 is present (path 4 runs only then).
                    #[cfg(target_arch = "x86_64")]
                    4 => unsafe { straight.run_avx2_any(&grid, shift, block) },
                    // SAFETY: AVX-512F is present (path 2 runs only then).
                    #[cfg(target_arch = "x86_64")]
                    2 => unsafe { straight.run_avx512(&grid, shift, block) },
                    _ => straight.run(&grid, shift, block),
                }
                for &j in &left {
                    let j = j as usize;
                    assert_eq!(near[j], marked[j], "path {path}, particle {j}");
                }
                // The particles left, in order; the streamed ones' cells are counted, and only
                // theirs are compared (the general path sets the others).
                assert!(left.windows(2).all(|w| w[0] < w[1]), "path {path}");
                let mut done = vec![true; n];
                left.iter().for_each(|&j| done[j as usize] = false);
                let mut counted = vec![0u32; grid.cell_count()];
                for j in (0..n).filter(|&j| done[j]) {
                    counted[cells[j] as usize] += 1;
                }
                assert_eq!(hist, counted, "path {path}");
                let cells = (0..n)
                    .map(|j| if done[j] { cells[j] } else { u32::MAX })
                    .collect();
                (p, v, cells, done)
            };
            let scalar = run(0);
            let level = crate::simd::detected_simd_level();
            for path in (1..=level).chain([3]).chain((level >= 1).then_some(4)) {
                let bits = |s: &(Vec3s, Vec3s, Vec<u32>, Vec<bool>)| {
                    let f = |a: &Vec3s| a.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
                    (f(&s.0), f(&s.1), s.2.clone(), s.3.clone())
                };
                assert_eq!(bits(&run(path)), bits(&scalar), "path {path}");
            }
            let (p, v, cells, done) = scalar;
            let mut slow = 0;
            for j in 0..n {
                let mut q = [pos[0][j], pos[1][j], pos[2][j]];
                let mut u = [vel[0][j], vel[1][j], vel[2][j]];
                let a = drive.acceleration(q[1]);
                let given = match domain {
                    Domain::Box(b) => {
                        free_flight(&mut q, &mut u, a, 0.1);
                        for k in 0..3 {
                            q[k] = PeriodicBox::wrap(q[k], b.len[k]);
                        }
                        [0.0; 3]
                    }
                    Domain::Channel { wall, .. } => {
                        let g = stream_exact(&mut q, &mut u, a, 0.1, &wall);
                        q[2] = PeriodicBox::wrap(q[2], wall.length);
                        g
                    }
                };
                if done[j] {
                    assert!(!marked[j] && given == [0.0; 3], "particle {j}");
                    assert_eq!(
                        [p[0][j], p[1][j], p[2][j]].map(f64::to_bits),
                        q.map(f64::to_bits)
                    );
                    assert_eq!(
                        [v[0][j], v[1][j], v[2][j]].map(f64::to_bits),
                        u.map(f64::to_bits)
                    );
                    assert_eq!(cells[j], grid.cell_index(q, shift));
                    assert_eq!(cells[j], grid.locate(q, shift).cell);
                } else {
                    // Left untouched for the general path.
                    assert_eq!([p[0][j], v[0][j]], [pos[0][j], vel[0][j]]);
                    assert_eq!(cells[j], u32::MAX);
                    slow += (!marked[j]) as usize;
                }
            }
            // The test covers every outcome: streamed, left for the general path by the flight
            // (wild speeds, bounces; without the filter) and left by the colloid's filter.
            let near = marked.iter().filter(|&&m| m).count();
            let streamed = done.iter().filter(|&&d| d).count();
            assert!(streamed > n / 3, "streamed {streamed}");
            if with_filter {
                assert!(near > 10 && near < n / 2, "near {near}");
            } else {
                assert!(slow > 10, "left by the flight {slow}");
            }
        }
    }

    #[test]
    fn exact_bounce_reverses_at_the_wall() {
        let wall = Cylinder::new(1.0, 1.0, 1.0).unwrap();
        // Radially outward from x = 0.95 at speed 1 for dt = 0.1: hits at t = 0.05, returns to 0.95.
        let mut p = [0.95, 0.0, 0.2];
        let mut v = [1.0, 0.0, 0.5];
        let given = stream_exact(&mut p, &mut v, [0.0; 3], 0.1, &wall);
        assert!((p[0] - 0.95).abs() < 1e-14 && p[1].abs() < 1e-15);
        assert!(
            (p[2] - 0.2).abs() < 1e-14,
            "z returns too: v_z reversed at t = 0.05"
        );
        assert_eq!(v, [-1.0, -0.0, -0.5]);
        assert!((given[0] - 2.0).abs() < 1e-15 && (given[2] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn exact_bounce_with_axial_force_keeps_momentum_balance() {
        let wall = Cylinder::new(1.0, 1.0, 1.0).unwrap();
        let a = [0.0, 0.0, 0.3];
        let mut p = [0.0, 0.98, 0.0];
        let mut v = [0.1, 0.7, 0.2];
        let v0 = v;
        let given = stream_exact(&mut p, &mut v, a, 0.1, &wall);
        // Momentum change of the particle = force impulse − momentum given to the wall.
        for k in 0..3 {
            assert!(((v[k] - v0[k]) - (a[k] * 0.1 - given[k])).abs() < 1e-14);
        }
        assert!(!wall.is_outside(p));
    }

    #[test]
    fn halves_rule_as_in_the_paper() {
        let wall = Cylinder::new(1.0, 1.0, 1.0).unwrap();
        // From x = 0.97 outward at speed 1, dt = 0.1: first half ends at 1.02 (outside); back
        // Δt/4 to 0.995, onto the surface at ~1, reverse, forward Δt/4 to 0.975; second half to 0.925.
        let mut p = [0.97, 0.0, 0.0];
        let mut v = [1.0, 0.0, 0.0];
        stream_halves(&mut p, &mut v, [0.0; 3], 0.1, &wall);
        assert!((p[0] - 0.925).abs() < 1e-9, "{p:?}");
        assert_eq!(v[0], -1.0);
    }

    #[test]
    fn particles_exactly_on_the_wall_stay_inside() {
        let wall = Cylinder::new(2.0, 1.0, 1.0).unwrap();
        for k in 0..64 {
            let phi = k as f64 * 0.1;
            let mut p = [2.0 * phi.cos(), 2.0 * phi.sin(), 0.0];
            let mut v = [phi.cos() * 1.3 - 0.2, phi.sin() * 0.7 + 0.1, 0.0];
            stream_exact(&mut p, &mut v, [0.0, 0.0, 1e-3], 0.1, &wall);
            assert!(!wall.is_outside(p), "{p:?}");
            let mut p = [2.0 * phi.cos(), 2.0 * phi.sin(), 0.0];
            let mut v = [phi.cos() * 1.3 - 0.2, phi.sin() * 0.7 + 0.1, 0.0];
            stream_halves(&mut p, &mut v, [0.0, 0.0, 1e-3], 0.1, &wall);
            assert!(!wall.is_outside(p), "{p:?}");
        }
    }
}
