//! Counter-based random numbers: ARS-7, AES rounds on a 128-bit counter (Salmon, Moraes, Dror &
//! Shaw, "Parallel random numbers: as easy as 1, 2, 3", SC'11; see `ars`). A draw is a
//! pure function of (seed, step, stream, index), so results do not depend on the number of threads
//! or on the order in which particles are visited, and a checkpoint needs only the step counter.
//!
//! Every stream id used anywhere in mpcflow is listed in [`Stream`]; never reuse an id for two
//! purposes.

use crate::ars;
use crate::simd::{aes_level, simd_level};

/// The random streams of mpcflow (the `stream` part of the counter).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// Initial particle positions (index = particle id).
    InitPosition = 1,
    /// Initial particle velocities (index = particle id).
    InitVelocity = 2,
    /// Random grid shift (index = 0).
    GridShift = 3,
    /// Thermal velocities of the collision (index = the particle's slot in the step's sort order).
    CollisionVelocity = 4,
    /// Ghost particles of the channel wall: count, positions, velocities, thermal draws
    /// (index = cell).
    WallGhost = 5,
    /// Ghost particles inside the colloid (index = cell).
    ColloidGhost = 6,
}

/// A keyed source of random blocks for one (seed, step, stream).
#[derive(Debug, Clone, Copy)]
pub struct CounterRng {
    /// ARS's round keys for the key (seed, 0): computed once, used by every block.
    keys: [[u32; 4]; ars::ROUNDS + 1],
    step: u64,
    stream: u32,
}

/// Uniform in (0, 1) from 32 random bits: (u + 1/2) / 2³², never 0 or 1.
#[inline(always)]
pub fn uniform_open(u: u32) -> f64 {
    (u as f64 + 0.5) * (1.0 / 4_294_967_296.0)
}

/// Uniform in [0, 1) with 53 random bits from two words.
#[inline(always)]
pub fn uniform53(hi: u32, lo: u32) -> f64 {
    let bits = ((hi as u64) << 21) ^ (lo as u64 >> 11);
    (bits & ((1u64 << 53) - 1)) as f64 * (1.0 / 9_007_199_254_740_992.0)
}

impl CounterRng {
    pub fn new(seed: u64, step: u64, stream: Stream) -> Self {
        Self {
            keys: ars::round_keys([seed as u32, (seed >> 32) as u32, 0, 0]),
            step,
            stream: stream as u32,
        }
    }

    /// The counter of the `block`-th block for `index` (index < 2⁴⁸, block < 2¹⁶): the layout
    /// every implementation encrypts.
    #[inline(always)]
    fn counter(&self, index: u64, block: u32) -> [u32; 4] {
        debug_assert!(block < 1 << 16 && index < 1 << 48);
        [
            index as u32,
            (index >> 32) as u32 ^ (block << 16),
            self.step as u32,
            (self.step >> 32) as u32 ^ (self.stream << 16),
        ]
    }

    /// The `block`-th block of four words for `index` (index < 2⁴⁸, block < 2¹⁶).
    #[inline(always)]
    pub fn block(&self, index: u64, block: u32) -> [u32; 4] {
        let counter = self.counter(index, block);
        #[cfg(target_arch = "x86_64")]
        if aes_level() >= 1 {
            // SAFETY: the processor has AES-NI (checked at run time).
            return unsafe { ars::x86::encrypt_aesni(counter, &self.keys) };
        }
        ars::encrypt_soft(counter, &self.keys)
    }

    /// Three standard normal numbers for `index` by the ziggurat method (see [`Ziggurat`]); usually
    /// one block, more only when a draw falls outside a layer's rectangle.
    #[inline(always)]
    pub fn normal3(&self, index: u64) -> [f64; 3] {
        self.normal3_of_block(index, self.block(index, 0))
    }

    /// [`CounterRng::normal3`] whose first block `w` is already computed.
    #[inline(always)]
    fn normal3_of_block(&self, index: u64, w: [u32; 4]) -> [f64; 3] {
        let zig = Ziggurat::get();
        // Fast path: all three draws inside their layer's rectangle (97 % of calls). It gives the
        // same numbers as the general sampler below, which reads the same words in the same order.
        let (a, fa) = zig.rectangle_draw(w[0]);
        let (b, fb) = zig.rectangle_draw(w[1]);
        let (c, fc) = zig.rectangle_draw(w[2]);
        if fa & fb & fc {
            return [a, b, c];
        }
        WordStream::from_blocks(self, index, w).normal3(zig)
    }

    /// Three uniforms in [0, 1) with 53-bit resolution for `index`.
    #[inline(always)]
    pub fn uniform3(&self, index: u64) -> [f64; 3] {
        let w = self.block(index, 0);
        let v = self.block(index, 1);
        [
            uniform53(w[0], w[1]),
            uniform53(w[2], w[3]),
            uniform53(v[0], v[1]),
        ]
    }
}

impl CounterRng {
    /// `out[i] = self.normal3(first + i)` for every i, bit for bit (`first` + `out.len()` ≤ 2³²).
    /// With AVX2 and AES instructions (detected at run time) ARS runs on two blocks per
    /// instruction (VAES) or one (AES-NI) and the ziggurat's rectangle test on 4 words per
    /// instruction (module `simd`); the rare triples with a draw outside its rectangle are drawn
    /// again afterwards by the general sampler from blocks computed in vectors, and other
    /// processors take [`CounterRng::normal3`]'s scalar code.
    pub fn normal3_run(&self, first: u32, out: &mut [[f64; 3]]) {
        assert!(first as u64 + out.len() as u64 <= 1 << 32);
        #[cfg(target_arch = "x86_64")]
        if simd_level() >= 1 {
            match aes_level() {
                // SAFETY: the processor has AVX2, AES-NI and VAES (checked at run time).
                2 => return unsafe { simd::normal3_run_vaes(self, Ziggurat::get(), first, out) },
                // SAFETY: the processor has AVX2 and AES-NI (checked at run time).
                1 => return unsafe { simd::normal3_run_aesni(self, Ziggurat::get(), first, out) },
                _ => {}
            }
        }
        self.normal3_run_scalar(first, out)
    }

    /// The one-by-one twin of [`CounterRng::normal3_run`].
    pub fn normal3_run_scalar(&self, first: u32, out: &mut [[f64; 3]]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.normal3(first as u64 + i as u64);
        }
    }
}

/// AVX2 versions of the batched draws: ARS on two blocks per instruction (VAES) or one (AES-NI),
/// and the ziggurat's rectangle draw with the same floating-point operations as the scalar code,
/// so the same bits. Processors with AVX-512 use these too.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::*;
    use crate::ars::x86::{counters8, encrypt2_aesni, encrypt2_vaes, keys2, words0123, Keys2};
    use std::arch::x86_64::*;

    /// The rectangle draws of 4 words (as `Ziggurat::rectangle_draw`) and the 4-bit mask of
    /// accepted ones.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn rectangle4(zig: &Ziggurat, w: __m128i) -> (__m256d, u8) {
        let layer = _mm_and_si128(w, _mm_set1_epi32(0xff));
        let j = _mm_srli_epi32::<9>(w);
        let li = [
            _mm_cvtsi128_si32(layer) as usize,
            _mm_extract_epi32::<1>(layer) as usize,
            _mm_extract_epi32::<2>(layer) as usize,
            _mm_extract_epi32::<3>(layer) as usize,
        ];
        // One 16-byte load per word gives its layer's (scale, accept); scalar loads rather than
        // VGATHERDPD, which is slower on AMD Zen 3 (9.8 -> 8.4 ns a triple) and on the Intel
        // guest (probably its Gather Data Sampling fix). With the pairs instead of two tables:
        // 11.9 -> 10.9 ns a triple (`rng_speed`, Intel Xeon model 85, December 2026).
        // SAFETY: 2 f64 are read from a 2-element entry (`& 0xff`: the layer is below 256).
        let p = li.map(|i| unsafe { _mm_loadu_pd(zig.pair[i & 0xff].as_ptr()) });
        let v02 = _mm256_set_m128d(p[2], p[0]);
        let v13 = _mm256_set_m128d(p[3], p[1]);
        let scale = _mm256_unpacklo_pd(v02, v13);
        let accept = _mm256_unpackhi_pd(v02, v13);
        // j < 2²³, so the signed conversion is the unsigned one.
        let jf = _mm256_cvtepi32_pd(j);
        let x = _mm256_mul_pd(_mm256_add_pd(jf, _mm256_set1_pd(0.5)), scale);
        let sign = _mm256_slli_epi64::<55>(_mm256_cvtepu32_epi64(_mm_and_si128(
            w,
            _mm_set1_epi32(0x100),
        )));
        let signed = _mm256_castsi256_pd(_mm256_or_si256(_mm256_castpd_si256(x), sign));
        // j < accept[i] compared as f64: both are integers below 2²⁴, exact in f64.
        let inside = _mm256_cmp_pd::<_CMP_LT_OQ>(jf, accept);
        (signed, _mm256_movemask_pd(inside) as u8)
    }

    /// The counters of blocks `a` and `b` of `index`, one per half.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn counter_pair(rng: &CounterRng, index: u64, a: u32, b: u32) -> __m256i {
        let [a, b] = [a, b].map(|k| rng.counter(index, k).map(|w| w as i32));
        _mm256_setr_epi32(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])
    }

    /// The batched draws for one way of encrypting two blocks (`$encrypt2`, which needs
    /// `$features`): one copy of the code per instruction set, each compiled with its own
    /// features so that the encryption is inlined.
    macro_rules! batched_draws {
        ($features:literal, $encrypt2:ident, $normal3_run:ident, $redo:ident, $blocks16:ident) => {
            /// See [`CounterRng::normal3_run`] (the caller checks that the counters stay below
            /// 2³²).
            #[target_feature(enable = $features)]
            pub unsafe fn $normal3_run(
                rng: &CounterRng,
                zig: &Ziggurat,
                first: u32,
                out: &mut [[f64; 3]],
            ) {
                let keys: Keys2 = keys2(&rng.keys);
                // The layers' (scale, accept) pairs (4 KB) into L1 first: between two runs of
                // draws the collision streams through the particles and may evict them, and a
                // run looks up three layers a triple. Measured in one process on the Intel guest
                // (sphere scene, 2 threads, 5 × 40 pairs of 4-step blocks): collision
                // −0.75 ± 0.38 ns per particle-step.
                let table = zig.pair.as_ptr().cast::<i8>();
                for offset in (0..std::mem::size_of_val(&zig.pair)).step_by(64) {
                    // SAFETY: the address lies inside the table.
                    unsafe { _mm_prefetch::<_MM_HINT_T0>(table.add(offset)) };
                }
                // Block 0 of index 0 in both halves: (0, 0, c2, c3), the ids go into word 0.
                let tail = counter_pair(rng, 0, 0, 0);
                let mut x = [[0.0f64; 8]; 3];
                let lanes = [
                    _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
                    _mm256_setr_epi32(8, 9, 10, 11, 12, 13, 14, 15),
                ];
                // The positions in `out` of the triples with a draw outside its rectangle (about
                // 1 in 30): written with the others, then drawn again from the general sampler
                // in batches (`$redo`). Noting them without a branch keeps the unpredictable
                // test (a quarter of the groups of 8 hold one) out of the loop.
                let mut redo = [0u32; REDO_CAP];
                let mut held = 0usize;
                for chunk in 0..out.len().div_ceil(16) {
                    if held > REDO_CAP - 16 {
                        // SAFETY: the features are those of this function.
                        unsafe { $redo(rng, zig, &keys, first, out, &redo[..held]) };
                        held = 0;
                    }
                    let end = out.len().min(16 * chunk + 16);
                    let outc = &mut out[16 * chunk..end];
                    let base = first.wrapping_add(16 * chunk as u32);
                    // Lanes past a short chunk's end count past 2³² at most: drawn, not used.
                    let id_v = lanes.map(|l| _mm256_add_epi32(_mm256_set1_epi32(base as i32), l));
                    // Eight independent blocks in flight (two groups of four), enough to hide the
                    // latency of an AES round.
                    let blocks = id_v.map(|id| counters8(id, tail).map(|b| $encrypt2(b, &keys)));
                    let words = blocks.map(|b| words0123(b));
                    for (g, w) in words.iter().enumerate() {
                        let lo = 8 * g;
                        if lo >= outc.len() {
                            break;
                        }
                        let hi = outc.len().min(lo + 8);
                        let outg = &mut outc[lo..hi];
                        let mut inside: u8 = 0xff;
                        let mut vs = [[_mm256_setzero_pd(); 2]; 3];
                        for k in 0..3 {
                            for half in 0..2 {
                                let wh = if half == 0 {
                                    _mm256_castsi256_si128(w[k])
                                } else {
                                    _mm256_extracti128_si256::<1>(w[k])
                                };
                                let (v, m) = unsafe { rectangle4(zig, wh) };
                                vs[k][half] = v;
                                inside &= !((!m & 0xf) << (4 * half));
                            }
                        }
                        if outg.len() == 8 {
                            // The 4 × 3 draws of each half, from rows (x, y, z) to triples,
                            // transposed in registers: 3 stores of 4 f64 instead of 12 of one.
                            for half in 0..2 {
                                let [xv, yv, zv] = [vs[0][half], vs[1][half], vs[2][half]];
                                // x1 x2 x3 x0; x0 y0 x2 y2; z0 x1 z2 x3; y1 z1 y3 z3.
                                let a = _mm256_permute4x64_pd::<0b00_11_10_01>(xv);
                                let t0 = _mm256_unpacklo_pd(xv, yv);
                                let zx = _mm256_unpacklo_pd(zv, a);
                                let yz = _mm256_unpackhi_pd(yv, zv);
                                let o = outg[4 * half..].as_mut_ptr() as *mut f64;
                                // SAFETY: 12 f64 are written into the 4 triples from 4 · half
                                // of the 8-triple group.
                                unsafe {
                                    _mm256_storeu_pd(o, _mm256_permute2f128_pd::<0x20>(t0, zx));
                                    _mm256_storeu_pd(
                                        o.add(4),
                                        _mm256_permute2f128_pd::<0x30>(yz, t0),
                                    );
                                    _mm256_storeu_pd(
                                        o.add(8),
                                        _mm256_permute2f128_pd::<0x31>(zx, yz),
                                    );
                                }
                            }
                            // The positions of the rejected triples, packed to the front of
                            // one store of 8 by a table (COMPRESS); the first as many as were
                            // rejected count.
                            let at = (16 * chunk + lo) as u32;
                            let rejected = !inside;
                            let pick = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(
                                COMPRESS[rejected as usize] as i64,
                            ));
                            let pos = _mm256_add_epi32(
                                _mm256_set1_epi32(at as i32),
                                _mm256_permutevar8x32_epi32(lanes[0], pick),
                            );
                            // held ≤ 56 here (≤ 48 after the flush at the chunk's start, then the
                            // chunk's first group), so 8 more fit.
                            let dst = &mut redo[held..held + 8];
                            // SAFETY: 8 u32 are written into an 8-element slice.
                            unsafe { _mm256_storeu_si256(dst.as_mut_ptr() as *mut __m256i, pos) };
                            held += rejected.count_ones() as usize;
                            continue;
                        }
                        // A short group (the run's last): lane by lane.
                        for k in 0..3 {
                            for half in 0..2 {
                                // SAFETY: 4 f64 are written into the 8-element row at 4 · half.
                                unsafe {
                                    _mm256_storeu_pd(x[k].as_mut_ptr().add(4 * half), vs[k][half])
                                };
                            }
                        }
                        for (j, o) in outg.iter_mut().enumerate() {
                            *o = [x[0][j], x[1][j], x[2][j]];
                            if inside & (1 << j) == 0 {
                                redo[held] = (16 * chunk + lo + j) as u32;
                                held += 1;
                            }
                        }
                    }
                }
                // SAFETY: the features are those of this function.
                unsafe { $redo(rng, zig, &keys, first, out, &redo[..held]) };
            }

            /// `out[i] = rng.normal3(first + i)` for the positions i in `list` (the triples that
            /// the vector code found with a draw outside its rectangle): blocks 0 and 1 of 8 ids
            /// at a time by vector instructions (one block at a time is bound by the AES
            /// latency), then [`Ziggurat::normal3_of_words`] on each triple's 8 words, which goes
            /// on to the stream (block 2 on) only for the tail or past those words.
            #[target_feature(enable = $features)]
            #[inline(never)]
            unsafe fn $redo(
                rng: &CounterRng,
                zig: &Ziggurat,
                keys: &Keys2,
                first: u32,
                out: &mut [[f64; 3]],
                list: &[u32],
            ) {
                let tails = [counter_pair(rng, 0, 0, 0), counter_pair(rng, 0, 1, 1)];
                for group in list.chunks(8) {
                    let mut ids = [0i32; 8];
                    for (id, &i) in ids.iter_mut().zip(group) {
                        *id = first.wrapping_add(i) as i32;
                    }
                    // SAFETY: 8 i32 are read from an 8-element array.
                    let id_v = unsafe { _mm256_loadu_si256(ids.as_ptr() as *const __m256i) };
                    let mut wl = [[[0u32; 8]; 4]; 2];
                    for (b, tail) in tails.iter().enumerate() {
                        let w = words0123(counters8(id_v, *tail).map(|c| $encrypt2(c, keys)));
                        for k in 0..4 {
                            // SAFETY: 8 u32 are written into an 8-element array.
                            unsafe {
                                _mm256_storeu_si256(wl[b][k].as_mut_ptr() as *mut __m256i, w[k])
                            };
                        }
                    }
                    for (j, &i) in group.iter().enumerate() {
                        let words: [u32; 8] = std::array::from_fn(|q| wl[q / 4][q % 4][j]);
                        let index = first as u64 + i as u64;
                        out[i as usize] = zig.normal3_of_words(rng, index, words);
                    }
                }
            }

            /// Blocks `first` to `first` + 15 of `index` (as [`CounterRng::block`]), word k of
            /// block `first` + b at `out[4 b + k]` (`first` + 15 < 2¹⁶).
            #[target_feature(enable = $features)]
            pub unsafe fn $blocks16(rng: &CounterRng, index: u64, first: u32, out: &mut [u32; 64]) {
                let keys: Keys2 = keys2(&rng.keys);
                for (p, o) in out.chunks_exact_mut(8).enumerate() {
                    let b = first + 2 * p as u32;
                    let x = counter_pair(rng, index, b, b + 1);
                    // SAFETY: 8 u32 are written into an 8-element chunk.
                    unsafe {
                        _mm256_storeu_si256(o.as_mut_ptr() as *mut __m256i, $encrypt2(x, &keys))
                    };
                }
            }
        };
    }

    batched_draws!(
        "avx2,aes,vaes",
        encrypt2_vaes,
        normal3_run_vaes,
        redo_vaes,
        blocks16_vaes
    );
    batched_draws!(
        "avx2,aes",
        encrypt2_aesni,
        normal3_run_aesni,
        redo_aesni,
        blocks16_aesni
    );
}

/// For each 8-bit mask, the positions of its set bits, one per byte from the low byte up (the
/// batched draws' list of rejected triples).
#[cfg(target_arch = "x86_64")]
const COMPRESS: [u64; 256] = {
    let mut t = [0u64; 256];
    let mut m = 0;
    while m < 256 {
        let mut k = 0;
        let mut v = 0u64;
        let mut b = 0;
        while b < 8 {
            if m & (1 << b) != 0 {
                v |= (b as u64) << (8 * k);
                k += 1;
            }
            b += 1;
        }
        t[m] = v;
        m += 1;
    }
    t
};

/// Room for the positions of the batched draws' rare triples between two of their redo passes.
#[cfg(target_arch = "x86_64")]
const REDO_CAP: usize = 64;

/// Successive 32-bit words of the blocks of one (seed, step, stream, index): a sequential source
/// for draws whose number is not known in advance (ghost particles, rejection sampling). It holds
/// 2¹⁸ words; beyond that it repeats its last block (never reached: a cell needs a few hundred).
pub struct WordStream<'a> {
    rng: &'a CounterRng,
    zig: &'static Ziggurat,
    index: u64,
    /// The block after the last one in `buf`.
    next_block: u32,
    buf: [u32; PREFILL_WORDS],
    /// Words held in `buf` and words of them used.
    len: usize,
    used: usize,
}

/// Words a [`WordStream::prefilled`] stream computes at once: 16 blocks, about what a cell of
/// ghost particles at n = 10 uses.
const PREFILL_WORDS: usize = 64;

impl<'a> WordStream<'a> {
    pub fn new(rng: &'a CounterRng, index: u64) -> Self {
        Self::from_blocks(rng, index, rng.block(index, 0))
    }

    /// The stream of `index` whose first blocks are already computed (`words`, in order: 4 per
    /// block, N ≤ [`PREFILL_WORDS`]).
    #[inline(always)]
    fn from_blocks<const N: usize>(rng: &'a CounterRng, index: u64, words: [u32; N]) -> Self {
        const { assert!(N.is_multiple_of(4) && N <= PREFILL_WORDS) };
        let mut buf = [0; PREFILL_WORDS];
        buf[..N].copy_from_slice(&words);
        Self {
            rng,
            zig: Ziggurat::get(),
            index,
            next_block: (N / 4) as u32,
            buf,
            len: N,
            used: 0,
        }
    }

    /// Three standard normal numbers from the stream's next words by the general sampler (the
    /// numbers of [`CounterRng::normal3`] for a fresh stream).
    #[inline(always)]
    fn normal3(mut self, zig: &Ziggurat) -> [f64; 3] {
        [
            zig.sample(&mut self),
            zig.sample(&mut self),
            zig.sample(&mut self),
        ]
    }

    /// The same words as [`WordStream::new`], the first 64 computed at once (two blocks per
    /// instruction when the processor has AVX2 and AES instructions).
    pub fn prefilled(rng: &'a CounterRng, index: u64) -> Self {
        let mut buf = [0; PREFILL_WORDS];
        let len = fill_words(rng, index, 0, &mut buf);
        Self {
            rng,
            zig: Ziggurat::get(),
            index,
            next_block: (len / 4) as u32,
            buf,
            len,
            used: 0,
        }
    }

    #[inline(always)]
    pub fn next_u32(&mut self) -> u32 {
        if self.used == self.len {
            self.refill();
        }
        let w = self.buf[self.used];
        self.used += 1;
        w
    }

    /// The next `K` words without using them, when `buf` holds them (else `None`: the caller
    /// draws them one by one, which refills).
    #[inline(always)]
    pub fn peek<const K: usize>(&self) -> Option<[u32; K]> {
        let w = self.buf.get(self.used..self.used + K)?;
        (self.used + K <= self.len).then(|| std::array::from_fn(|k| w[k]))
    }

    /// Use the next `k` words (at most those [`WordStream::peek`] returned).
    #[inline(always)]
    pub fn skip(&mut self, k: usize) {
        debug_assert!(self.used + k <= self.len);
        self.used += k;
    }

    /// The next blocks into `buf`. Past the last block (2¹⁶ − 1) the stream repeats it (never
    /// reached).
    #[inline(never)]
    fn refill(&mut self) {
        let block = self.next_block.min((1 << 16) - 1);
        self.len = fill_words(self.rng, self.index, block, &mut self.buf);
        self.next_block = block + (self.len / 4) as u32;
        self.used = 0;
    }

    /// Uniform in (0, 1) with 32-bit resolution.
    #[inline(always)]
    pub fn uniform(&mut self) -> f64 {
        uniform_open(self.next_u32())
    }

    /// A standard normal number (ziggurat).
    #[inline(always)]
    pub fn normal(&mut self) -> f64 {
        let zig = self.zig;
        zig.sample(self)
    }

    /// A Poisson number of mean `mean` by inversion (exact; `mean` ≤ 700 so that e^−mean is a
    /// normal f64).
    pub fn poisson(&mut self, mean: f64) -> u32 {
        poisson_by_recurrence(self.uniform(), mean)
    }

    /// [`WordStream::poisson`] of the table's mean from its tabulated sums: the same number (the
    /// same word, the same comparisons with the same sums) without a division per term.
    pub fn poisson_from(&mut self, table: &PoissonTable) -> u32 {
        table.count(self.uniform())
    }
}

/// Blocks `first`, `first` + 1, … of `index` into `buf`: 16 of them with the vector code (when
/// the processor has it and they stay below 2¹⁶), else one. Returns the number of words written.
fn fill_words(rng: &CounterRng, index: u64, first: u32, buf: &mut [u32; PREFILL_WORDS]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if first + 16 <= 1 << 16 && simd_level() >= 1 {
        match aes_level() {
            2 => {
                // SAFETY: AVX2, AES-NI and VAES are present (checked at run time).
                unsafe { simd::blocks16_vaes(rng, index, first, buf) };
                return PREFILL_WORDS;
            }
            1 => {
                // SAFETY: AVX2 and AES-NI are present (checked at run time).
                unsafe { simd::blocks16_aesni(rng, index, first, buf) };
                return PREFILL_WORDS;
            }
            _ => {}
        }
    }
    buf[..4].copy_from_slice(&rng.block(index, first));
    4
}

/// The Poisson number of mean `mean` whose CDF first reaches `u`, summing the terms as they come.
fn poisson_by_recurrence(u: f64, mean: f64) -> u32 {
    let mut k = 0u32;
    let mut p = (-mean).exp();
    let mut cdf = p;
    while u > cdf && k < POISSON_MAX {
        k += 1;
        p *= mean / k as f64;
        cdf += p;
        if p == 0.0 && cdf < u {
            // Rounding left the summed CDF just below u at the far tail.
            break;
        }
    }
    k
}

/// The largest number [`WordStream::poisson`] returns.
const POISSON_MAX: u32 = 100_000;

/// The running sums of [`WordStream::poisson`]'s inversion for one mean, computed once by the same
/// recurrence (p_0 = e^−mean, p_k = p_{k−1} · (mean / k), cdf_k = cdf_{k−1} + p_k) up to the first
/// term that underflows to 0 (or k = 100 000).
#[derive(Debug, Clone)]
pub struct PoissonTable {
    cdf: Vec<f64>,
    /// The first k with p_k = 0 (the table's last entry), or past the table.
    zero_from: usize,
}

impl PoissonTable {
    pub fn new(mean: f64) -> Self {
        let mut table = Self {
            cdf: Vec::new(),
            zero_from: usize::MAX,
        };
        table.reset(mean);
        table
    }

    /// Make this the table of `mean`, reusing its storage (the same sums as [`PoissonTable::new`]).
    pub fn reset(&mut self, mean: f64) {
        let mut p = (-mean).exp();
        self.cdf.clear();
        self.cdf.push(p);
        self.zero_from = usize::MAX;
        let mut k = 0u32;
        while k < POISSON_MAX {
            k += 1;
            p *= mean / k as f64;
            let c = self.cdf[self.cdf.len() - 1] + p;
            self.cdf.push(c);
            if p == 0.0 {
                self.zero_from = k as usize;
                break;
            }
        }
    }

    /// [`poisson_by_recurrence`] of `u` from the table.
    fn count(&self, u: f64) -> u32 {
        let last = self.cdf.len() - 1;
        let mut k = 0usize;
        loop {
            if !(u > self.cdf[k]) || k == POISSON_MAX as usize {
                return k as u32;
            }
            k += 1;
            // Beyond the table the terms are 0 and the sum is that of the last entry, below u.
            if k > last || (self.zero_from <= k && self.cdf[k] < u) {
                return k as u32;
            }
        }
    }
}

/// The ziggurat method for the standard normal distribution (Marsaglia & Tsang, J. Stat. Softw. 5,
/// 8 (2000)) with 256 layers of equal area, tail beyond r = 3.6541528853610088 sampled by
/// Marsaglia's exponential method. One 32-bit word per draw on the fast path (99 % of draws):
/// 8 bits choose the layer, 1 bit the sign, 23 bits the abscissa. The abscissa resolution is thus
/// x_i · 2⁻²³; the distribution is exact otherwise.
pub struct Ziggurat {
    /// f(x) = exp(−x²/2) at the layer edges x[0] (the base strip's virtual width) > x[1] = r > … > x[256] = 0.
    f: [f64; 257],
    /// Layer i's (scale, accept): scale = x[i] / 2²³, the abscissa of layer i being (j + ½) · scale
    /// for the 23-bit integer j; j is inside the layer's rectangle (x < x[i+1]) exactly when
    /// j < accept, an integer held exactly as f64. Side by side: one load per draw.
    pair: [[f64; 2]; 256],
    /// Layer i's squeeze of the wedge test: lines below and above f on the wedge's abscissae
    /// [x[i+1], x[i]], as (a, b, c, d) with a + b·x ≤ f(x) ≤ c + d·x, each with a margin far
    /// above the rounding of f's computed value (see [`Ziggurat::build`]). Most wedge draws are
    /// decided by them without an `exp`; the others, and layers without a squeeze (the tail's
    /// and the one that holds f's inflection at x = 1: a = −∞, c = +∞), take the exact test.
    squeeze: [[f64; 4]; 256],
}

// Marsaglia & Tsang's r for 256 layers, 3.6541528853610088, as the f64 it rounds to.
const ZIG_R: f64 = 3.654_152_885_361_009;
const ZIG_V: f64 = 0.004_928_673_233_99;

impl Ziggurat {
    fn build() -> Self {
        let f = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 257];
        x[0] = ZIG_V / f(ZIG_R);
        x[1] = ZIG_R;
        for i in 2..256 {
            x[i] = (-2.0 * (ZIG_V / x[i - 1] + f(x[i - 1])).ln()).sqrt();
        }
        x[256] = 0.0;
        let mut fx = [0.0; 257];
        for i in 0..257 {
            fx[i] = f(x[i]);
        }
        let mut scale = [0.0; 256];
        let mut accept = [0u32; 256];
        for i in 0..256 {
            scale[i] = x[i] / 8_388_608.0;
            // The smallest j with (j + ½) · scale[i] ≥ x[i+1], found on the same floating-point
            // expression the draw uses, so that the integer test is the float test exactly.
            let mut j = ((x[i + 1] / scale[i]) - 0.5).max(0.0).floor() as u32;
            while j > 0 && (j as f64 - 0.5) * scale[i] >= x[i + 1] {
                j -= 1;
            }
            while j < (1 << 23) && (j as f64 + 0.5) * scale[i] < x[i + 1] {
                j += 1;
            }
            accept[i] = j;
        }
        let pair = std::array::from_fn(|i| [scale[i], accept[i] as f64]);
        // f'' = (x² − 1) f: on a wedge right of the inflection f lies above its tangent and
        // below its chord, left of it the other way round. The tangent is taken at the wedge's
        // midpoint. The margin, 10⁻¹² of f's largest value in the layer, exceeds by far the
        // rounding of the lines here and of the test's `exp(−x²/2)` (about 10⁻¹⁵ relative), so
        // the squeeze decides only draws the exact test decides the same way.
        let squeeze = std::array::from_fn(|i| {
            let (lo, hi) = (x[i + 1], x[i]);
            if i == 0 || (lo < 1.0 && hi > 1.0) {
                return [f64::NEG_INFINITY, 0.0, f64::INFINITY, 0.0];
            }
            let slope = (fx[i] - fx[i + 1]) / (hi - lo);
            let chord = [fx[i + 1] - slope * lo, slope];
            let m = 0.5 * (lo + hi);
            let fm = f(m);
            let tangent = [fm * (1.0 + m * m), -m * fm];
            let margin = 1e-12 * fx[i + 1];
            let (below, above) = if lo >= 1.0 {
                (tangent, chord)
            } else {
                (chord, tangent)
            };
            [below[0] - margin, below[1], above[0] + margin, above[1]]
        });
        Self {
            f: fx,
            pair,
            squeeze,
        }
    }

    pub fn get() -> &'static Self {
        static TABLE: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
        TABLE.get_or_init(Self::build)
    }

    /// The signed draw of word `w` in its layer's rectangle, and whether it is accepted there.
    #[inline(always)]
    fn rectangle_draw(&self, w: u32) -> (f64, bool) {
        let i = (w & 0xff) as usize;
        let j = w >> 9;
        let [scale, accept] = self.pair[i];
        let x = (j as f64 + 0.5) * scale;
        let signed = f64::from_bits(x.to_bits() | (((w & 0x100) as u64) << 55));
        (signed, (j as f64) < accept)
    }

    /// The draws of `K` words when every one falls inside its layer's rectangle (what
    /// `Ziggurat::sample` gives for them, one word each), else `None`.
    #[inline(always)]
    pub fn rectangle_draws<const K: usize>(&self, w: &[u32; K]) -> Option<[f64; K]> {
        let mut inside = true;
        let x = std::array::from_fn(|k| {
            let (x, ok) = self.rectangle_draw(w[k]);
            inside &= ok;
            x
        });
        inside.then_some(x)
    }

    /// [`WordStream::normal3`] of the stream whose first words are `words` (blocks 0 and 1 of
    /// `index`), in straight code on them: the same words in the same order through the same
    /// tests, so the same numbers. A triple that needs the tail (about 1 in 60 of those that
    /// come here) or more than these 8 words (fewer still) goes to the stream.
    #[inline(always)]
    fn normal3_of_words(&self, rng: &CounterRng, index: u64, words: [u32; 8]) -> [f64; 3] {
        let mut used = 0;
        let mut out = [0.0; 3];
        for o in &mut out {
            match self.sample_of_words(&words, &mut used) {
                Some(x) => *o = x,
                None => return WordStream::from_blocks(rng, index, words).normal3(self),
            }
        }
        out
    }

    /// [`Ziggurat::sample`] on the words from `used` on, or `None` when it would need the tail's
    /// draws or words past the end.
    #[inline(always)]
    fn sample_of_words(&self, words: &[u32; 8], used: &mut usize) -> Option<f64> {
        loop {
            let w = *words.get(*used)?;
            *used += 1;
            let (signed, inside) = self.rectangle_draw(w);
            if inside {
                return Some(signed);
            }
            let i = (w & 0xff) as usize;
            if i == 0 {
                return None;
            }
            let u = *words.get(*used)?;
            *used += 1;
            if self.wedge_test(i, signed.abs(), u) {
                return Some(signed);
            }
        }
    }

    /// The wedge test of layer i's abscissa x with uniform word u: whether (x, y) lies below
    /// f, y = f(x[i]) + u · (f(x[i+1]) − f(x[i])).
    #[inline(always)]
    fn wedge_test(&self, i: usize, x: f64, u: u32) -> bool {
        let y = self.f[i] + uniform_open(u) * (self.f[i + 1] - self.f[i]);
        self.squeeze_verdict(i, x, y)
            .unwrap_or_else(|| y < (-0.5 * x * x).exp())
    }

    /// The squeeze's verdict on y < f(x) in layer i's wedge: `Some(true)` below its lower line,
    /// `Some(false)` on or above its upper line, `None` between them (the exact test decides).
    #[inline(always)]
    fn squeeze_verdict(&self, i: usize, x: f64, y: f64) -> Option<bool> {
        let [a, b, c, d] = self.squeeze[i];
        if y < a + b * x {
            return Some(true);
        }
        if y >= c + d * x {
            return Some(false);
        }
        None
    }

    /// One draw from `bits`: the rectangle test inline (nearly every draw), the rest out of line.
    #[inline(always)]
    fn sample(&self, bits: &mut WordStream) -> f64 {
        let w = bits.next_u32();
        let (signed, inside) = self.rectangle_draw(w);
        if inside {
            signed
        } else {
            self.sample_outside(bits, w)
        }
    }

    /// [`Ziggurat::sample`] after its first word `first` fell outside the layer's rectangle: the
    /// tail or wedge test of that word, then further words as needed.
    #[inline(never)]
    fn sample_outside(&self, bits: &mut WordStream, first: u32) -> f64 {
        let mut next = Some(first);
        loop {
            let w = next.take().unwrap_or_else(|| bits.next_u32());
            let (signed, inside) = self.rectangle_draw(w);
            if inside {
                return signed;
            }
            let i = (w & 0xff) as usize;
            let sign = if w & 0x100 != 0 { -1.0 } else { 1.0 };
            let x = signed.abs();
            if i == 0 {
                // Tail beyond r: x = −ln(u1)/r, accept if −2 ln(u2) > x².
                loop {
                    let t = -uniform_open(bits.next_u32()).ln() / ZIG_R;
                    let y = -uniform_open(bits.next_u32()).ln();
                    if 2.0 * y > t * t {
                        return sign * (ZIG_R + t);
                    }
                }
            }
            // Wedge between the rectangles of layers i and i + 1.
            if self.wedge_test(i, x, bits.next_u32()) {
                return sign * x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{detected_aes_level, detected_simd_level};

    /// The batched draws redo a rare triple from its first two blocks; one that needs more than
    /// those 8 words goes on to block 2 and still gives the one-by-one numbers.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn batched_draws_past_two_blocks_equal_the_one_by_one_draws() {
        let rng = CounterRng::new(77, 5, Stream::CollisionVelocity);
        let zig = Ziggurat::get();
        let long: Vec<u32> = (0..400_000u32)
            .filter(|&i| {
                let (b0, b1) = (rng.block(i as u64, 0), rng.block(i as u64, 1));
                let b = [b0[0], b0[1], b0[2], b0[3], b1[0], b1[1], b1[2], b1[3]];
                let mut words = WordStream::from_blocks(&rng, i as u64, b);
                for _ in 0..3 {
                    zig.sample(&mut words);
                }
                words.next_block > 2
            })
            .collect();
        assert!(
            !long.is_empty(),
            "no triple of 400 000 needs more than 8 words"
        );
        for &i in long.iter().take(20) {
            assert_run_is_one_by_one(&rng, i.saturating_sub(20), 40);
        }
        // Triples whose first draws fall into the tail (the redo's straight code leaves them to
        // the stream).
        let tail: Vec<u32> = (0..400_000u32)
            .filter(|&i| {
                let w = rng.block(i as u64, 0);
                w[..3]
                    .iter()
                    .any(|&w| w & 0xff == 0 && !zig.rectangle_draw(w).1)
            })
            .collect();
        assert!(
            tail.len() > 10,
            "{} tail draws in 400 000 triples",
            tail.len()
        );
        for &i in tail.iter().take(20) {
            assert_run_is_one_by_one(&rng, i.saturating_sub(20), 40);
        }
    }

    /// `normal3_run(first, ..)` of `len` triples gives `normal3` of each counter, bit for bit;
    /// returns the run.
    fn assert_run_is_one_by_one(rng: &CounterRng, first: u32, len: usize) -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; len];
        rng.normal3_run(first, &mut out);
        for (i, o) in out.iter().enumerate() {
            let one = rng.normal3(first as u64 + i as u64);
            assert_eq!(
                o.map(f64::to_bits),
                one.map(f64::to_bits),
                "counter {first} + {i}"
            );
        }
        out
    }

    #[test]
    fn batched_normals_equal_the_one_by_one_draws() {
        let rng = CounterRng::new(0x1234_5678_9abc, 99, Stream::CollisionVelocity);
        // Lengths that are not multiples of the lanes; counters up to 2³² − 1; enough draws that
        // the ziggurat's slow path (~3 % of triples) is taken many times.
        for (first, len) in [
            (0u32, 0usize),
            (3, 1),
            (17, 7),
            (0, 8),
            (5, 9),
            (100, 31),
            (7, 4000),
            (1, 20_000),
            (u32::MAX - 30, 31),
        ] {
            let out = assert_run_is_one_by_one(&rng, first, len);
            let mut scalar = vec![[0.0; 3]; len];
            rng.normal3_run_scalar(first, &mut scalar);
            assert_eq!(out, scalar);
            // Each vector path the processor has, whatever the level in use.
            #[cfg(target_arch = "x86_64")]
            {
                let zig = Ziggurat::get();
                let bits =
                    |v: &[[f64; 3]]| v.concat().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                if detected_simd_level() >= 1 && detected_aes_level() >= 1 {
                    let mut v = vec![[0.0; 3]; len];
                    // SAFETY: AVX2 and AES-NI are present.
                    unsafe { simd::normal3_run_aesni(&rng, zig, first, &mut v) };
                    assert_eq!(bits(&v), bits(&scalar));
                }
                if detected_aes_level() >= 2 {
                    let mut v = vec![[0.0; 3]; len];
                    // SAFETY: AVX2, AES-NI and VAES are present.
                    unsafe { simd::normal3_run_vaes(&rng, zig, first, &mut v) };
                    assert_eq!(bits(&v), bits(&scalar));
                }
            }
        }
    }

    #[test]
    fn blocks_are_ars7_of_the_counter_in_every_implementation() {
        let rng = CounterRng::new(0xfeed_beef_1234_5678, (7 << 32) + 3, Stream::ColloidGhost);
        let keys = ars::round_keys::<{ ars::ROUNDS + 1 }>([0x1234_5678, 0xfeed_beef, 0, 0]);
        for (index, block) in [
            (0u64, 0u32),
            (5, 1),
            (1 << 40, 17),
            ((1 << 48) - 1, (1 << 16) - 1),
        ] {
            let counter = [
                index as u32,
                (index >> 32) as u32 ^ (block << 16),
                3,
                7 ^ ((Stream::ColloidGhost as u32) << 16),
            ];
            assert_eq!(rng.block(index, block), ars::encrypt_soft(counter, &keys));
        }
    }

    #[test]
    fn ziggurat_normals_have_normal_moments_and_tails() {
        let rng = CounterRng::new(7, 3, Stream::CollisionVelocity);
        let n = 400_000u64;
        let (mut s1, mut s2, mut s4, mut beyond3) = (0.0, 0.0, 0.0, 0usize);
        for i in 0..n {
            for x in rng.normal3(i) {
                s1 += x;
                s2 += x * x;
                s4 += x * x * x * x;
                beyond3 += (x.abs() > 3.0) as usize;
            }
        }
        let m = 3.0 * n as f64;
        assert!((s1 / m).abs() < 5.0 / m.sqrt());
        assert!((s2 / m - 1.0).abs() < 5.0 * (2.0 / m).sqrt());
        assert!((s4 / m - 3.0).abs() < 5.0 * (96.0 / m).sqrt());
        // P(|x| > 3) = 0.0026998; binomial error.
        let p = 0.002_699_796;
        let expect = p * m;
        assert!(
            (beyond3 as f64 - expect).abs() < 5.0 * (expect * (1.0 - p)).sqrt(),
            "{beyond3} vs {expect}"
        );
    }

    /// The wedge's squeeze never decides against the exact test `y < exp(−x²/2)`, even for y
    /// within a few ulps of the computed exp, and it decides most uniform wedge points itself.
    #[test]
    fn wedge_squeeze_agrees_with_the_exact_test() {
        let zig = Ziggurat::get();
        let rng = CounterRng::new(5, 0, Stream::InitVelocity);
        let (mut decided, mut total) = (0u64, 0u64);
        for i in 1..256usize {
            // The abscissae outside the rectangle: (j + ½) · scale for accept ≤ j < 2²³.
            let [scale, accept] = zig.pair[i];
            let (lo, hi) = ((accept + 0.5) * scale, 8_388_608.0 * scale);
            assert!(lo < hi, "layer {i}");
            for k in 0..400u64 {
                let w = rng.block(i as u64 * 1000 + k, 0);
                let x = lo + (hi - lo) * uniform_open(w[0]);
                let exact = (-0.5 * x * x).exp();
                let y = zig.f[i] + uniform_open(w[1]) * (zig.f[i + 1] - zig.f[i]);
                let near = [
                    exact,
                    exact.next_up(),
                    exact.next_down(),
                    exact * (1.0 + 1e-14),
                ];
                for (n, y) in [y].into_iter().chain(near).enumerate() {
                    let verdict = zig.squeeze_verdict(i, x, y);
                    let (accept, reject) = (verdict == Some(true), verdict == Some(false));
                    if accept {
                        assert!(
                            y < exact,
                            "layer {i}: squeeze accepts x {x}, y {y} > f {exact}"
                        );
                    }
                    if reject {
                        assert!(
                            y >= exact,
                            "layer {i}: squeeze rejects x {x}, y {y} < f {exact}"
                        );
                    }
                    if n == 0 {
                        total += 1;
                        decided += (accept || reject) as u64;
                    }
                }
            }
        }
        let share = decided as f64 / total as f64;
        eprintln!("the squeeze decides {share} of the wedge points");
        assert!(
            share > 0.9,
            "the squeeze decides only {share} of the wedge points"
        );
    }

    #[test]
    fn ziggurat_matches_normal_cdf() {
        // Kolmogorov–Smirnov distance against Φ on 3e5 draws (critical value at 1e-4: 1.95/√n).
        let rng = CounterRng::new(11, 0, Stream::InitVelocity);
        let mut xs: Vec<f64> = (0..100_000u64).flat_map(|i| rng.normal3(i)).collect();
        xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let n = xs.len() as f64;
        let phi = |x: f64| 0.5 * erfc(-x / std::f64::consts::SQRT_2);
        let d = xs.iter().enumerate().fold(0.0f64, |d, (k, &x)| {
            let c = phi(x);
            d.max((c - k as f64 / n).abs())
                .max(((k + 1) as f64 / n - c).abs())
        });
        assert!(d < 1.95 / n.sqrt(), "KS distance {d}");
    }

    /// erfc from the Chebyshev-fitted approximation in Press et al., Numerical Recipes, §6.2
    /// (fractional error < 1.2e-7), ample for a KS test.
    fn erfc(x: f64) -> f64 {
        let z = x.abs();
        let t = 1.0 / (1.0 + 0.5 * z);
        let r = t
            * (-z * z - 1.26551223
                + t * (1.00002368
                    + t * (0.37409196
                        + t * (0.09678418
                            + t * (-0.18628806
                                + t * (0.27886807
                                    + t * (-1.13520398
                                        + t * (1.48851587
                                            + t * (-0.82215223 + t * 0.17087277)))))))))
                .exp();
        if x >= 0.0 {
            r
        } else {
            2.0 - r
        }
    }

    #[test]
    fn poisson_has_poisson_moments() {
        let rng = CounterRng::new(5, 1, Stream::WallGhost);
        for mean in [0.5, 3.0, 10.0, 50.0] {
            let n = 100_000u64;
            let (mut s1, mut s2) = (0.0, 0.0);
            for i in 0..n {
                let k = WordStream::new(&rng, i).poisson(mean) as f64;
                s1 += k;
                s2 += k * k;
            }
            let m = s1 / n as f64;
            let var = s2 / n as f64 - m * m;
            assert!(
                (m - mean).abs() < 5.0 * (mean / n as f64).sqrt(),
                "mean {m} vs {mean}"
            );
            // Var of the sample variance of a Poisson ≈ (2 mean² + mean) / n.
            let sv = ((2.0 * mean * mean + mean) / n as f64).sqrt();
            assert!((var - mean).abs() < 5.0 * sv, "var {var} vs {mean}");
        }
    }

    #[test]
    fn prefilled_word_streams_and_tabulated_poisson_give_the_same_numbers() {
        let rng = CounterRng::new(0xfeed_beef_1234, 7, Stream::WallGhost);
        for index in [0u64, 5, 1 << 40, (1 << 48) - 1] {
            let mut a = WordStream::new(&rng, index);
            let mut b = WordStream::prefilled(&rng, index);
            for w in 0..300 {
                assert_eq!(a.next_u32(), b.next_u32(), "index {index} word {w}");
            }
        }
        // The vector blocks equal the scalar ones wherever the processor has AVX2 and AES.
        #[cfg(target_arch = "x86_64")]
        if detected_simd_level() >= 1 {
            let index = 123_456_789_012;
            let check = |out: &[u32; 64], first: u32| {
                for b in 0..16 {
                    assert_eq!(out[4 * b..4 * b + 4], rng.block(index, first + b as u32));
                }
            };
            let mut out = [0u32; 64];
            for first in [0, 40, (1 << 16) - 16] {
                if detected_aes_level() >= 1 {
                    // SAFETY: AVX2 and AES-NI are present.
                    unsafe { simd::blocks16_aesni(&rng, index, first, &mut out) };
                    check(&out, first);
                }
                if detected_aes_level() >= 2 {
                    // SAFETY: AVX2, AES-NI and VAES are present.
                    unsafe { simd::blocks16_vaes(&rng, index, first, &mut out) };
                    check(&out, first);
                }
            }
        }
        for mean in [0.5, 3.0, 10.0, 50.0, 700.0] {
            let table = PoissonTable::new(mean);
            for i in 0..20_000u64 {
                let (mut a, mut b) = (WordStream::new(&rng, i), WordStream::new(&rng, i));
                assert_eq!(
                    a.poisson(mean),
                    b.poisson_from(&table),
                    "mean {mean} index {i}"
                );
            }
            // The extreme words: u just above 0 and just below 1 (the far tail), and u on
            // the tabulated sums themselves.
            let mut us = vec![uniform_open(0), uniform_open(u32::MAX), 1.0];
            us.extend(table.cdf.iter().step_by(7).copied());
            for u in us {
                assert_eq!(
                    table.count(u),
                    poisson_by_recurrence(u, mean),
                    "mean {mean} u {u}"
                );
            }
        }
    }

    #[test]
    fn word_streams_end_by_repeating_their_last_block() {
        let rng = CounterRng::new(9, 2, Stream::WallGhost);
        let last = rng.block(3, (1 << 16) - 1);
        for mut ws in [WordStream::new(&rng, 3), WordStream::prefilled(&rng, 3)] {
            for b in 0..(1u32 << 16) {
                let words: [u32; 4] = std::array::from_fn(|_| ws.next_u32());
                if b % 4099 == 0 {
                    assert_eq!(words, rng.block(3, b), "block {b}");
                }
            }
            for _ in 0..3 {
                let words: [u32; 4] = std::array::from_fn(|_| ws.next_u32());
                assert_eq!(words, last);
            }
        }
    }

    #[test]
    fn word_stream_continues_the_first_block() {
        let rng = CounterRng::new(9, 2, Stream::WallGhost);
        let mut ws = WordStream::new(&rng, 77);
        let words: Vec<u32> = (0..8).map(|_| ws.next_u32()).collect();
        let b0 = rng.block(77, 0);
        let b1 = rng.block(77, 1);
        assert_eq!(&words[..4], &b0);
        assert_eq!(&words[4..], &b1);
    }

    #[test]
    fn streams_and_steps_differ() {
        let a = CounterRng::new(1, 0, Stream::CollisionVelocity).block(5, 0);
        let b = CounterRng::new(1, 1, Stream::CollisionVelocity).block(5, 0);
        let c = CounterRng::new(1, 0, Stream::GridShift).block(5, 0);
        let d = CounterRng::new(2, 0, Stream::CollisionVelocity).block(5, 0);
        assert!(a != b && a != c && a != d);
    }
}
