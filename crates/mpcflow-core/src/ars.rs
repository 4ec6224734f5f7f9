//! ARS, the AES-based counter generator of Salmon, Moraes, Dror & Shaw ("Parallel random numbers:
//! as easy as 1, 2, 3", SC'11): the 128-bit counter is whitened with the key and put through R AES
//! rounds (FIPS-197's round, the last one without MixColumns) whose round keys follow a Weyl
//! sequence, k_r = k_0 + r·W on the two 64-bit halves, in place of AES's key schedule. ARS-5 is
//! the variant Intel's MKL offers; mpcflow uses 7 rounds, the default of the authors' Random123
//! library, which keeps a margin over the rounds that pass TestU01's BigCrush.
//!
//! Why not Philox4x32-10 (mpcflow's generator until December 2026): a Philox round is four
//! 32 × 32-bit multiplications, an AES round one instruction (on two blocks per instruction with
//! VAES). The thermal draws, three Gaussians per particle and step, were a sixth of the step.
//!
//! Three implementations give the same bits (tested): the portable one ([`encrypt_soft`], table
//! lookups; for processors without AES instructions and for `MPCFLOW_SIMD=0`), AES-NI on one block
//! ([`x86::encrypt_aesni`]), and the two-block vector helpers of [`x86`] used by the batched draws.
//! A block's 16 bytes are its four words, little-endian, in the order AES-NI loads them.

/// Rounds of mpcflow's generator.
pub const ROUNDS: usize = 7;

/// The Weyl increments of the round keys' low and high 64-bit halves (√5 − 1 and √3 − 1 in
/// 64-bit fixed point, as in Random123).
const WEYL: [u64; 2] = [0x9E37_79B9_7F4A_7C15, 0xBB67_AE85_84CA_A73B];

/// The round keys k_0 … k_N of `key` (N = the number of rounds).
pub fn round_keys<const N1: usize>(key: [u32; 4]) -> [[u32; 4]; N1] {
    let mut lo = key[0] as u64 | (key[1] as u64) << 32;
    let mut hi = key[2] as u64 | (key[3] as u64) << 32;
    std::array::from_fn(|r| {
        if r > 0 {
            lo = lo.wrapping_add(WEYL[0]);
            hi = hi.wrapping_add(WEYL[1]);
        }
        [lo as u32, (lo >> 32) as u32, hi as u32, (hi >> 32) as u32]
    })
}

/// Multiplication by x in GF(2⁸) modulo x⁸ + x⁴ + x³ + x + 1.
const fn xtime(b: u8) -> u8 {
    (b << 1) ^ if b & 0x80 != 0 { 0x1b } else { 0 }
}

/// The AES S-box (FIPS-197 §5.1.1): the inverse in GF(2⁸) (0 for 0) through the affine map.
const SBOX: [u8; 256] = {
    // Powers of the generator 3 give exp and log tables, and inv(x) = 3^(255 − log x).
    let mut exp = [0u8; 255];
    let mut log = [0u8; 256];
    let mut p: u8 = 1;
    let mut i = 0;
    while i < 255 {
        exp[i] = p;
        log[p as usize] = i as u8;
        p ^= xtime(p);
        i += 1;
    }
    let mut s = [0u8; 256];
    let mut x = 0;
    while x < 256 {
        let b = if x == 0 {
            0
        } else {
            exp[(255 - log[x] as usize) % 255]
        };
        s[x] = b ^ b.rotate_left(1) ^ b.rotate_left(2) ^ b.rotate_left(3) ^ b.rotate_left(4) ^ 0x63;
        x += 1;
    }
    s
};

/// SubBytes and MixColumns of one byte in row 0: the column (2s, s, s, 3s) as a little-endian
/// word. Row r's contribution is this word rotated left by 8r bits.
const MIX: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut x = 0;
    while x < 256 {
        let s = SBOX[x];
        let s2 = xtime(s);
        t[x] = s2 as u32 | (s as u32) << 8 | (s as u32) << 16 | ((s2 ^ s) as u32) << 24;
        x += 1;
    }
    t
};

/// One AES encryption round as AES-NI's AESENC (`last`: AESENCLAST) computes it: ShiftRows,
/// SubBytes, MixColumns (not in the last round), then the round key. Byte r of column c is byte
/// r of word c; ShiftRows takes it from column c + r.
#[inline]
fn round_soft(w: [u32; 4], key: [u32; 4], last: bool) -> [u32; 4] {
    let byte = |c: usize, r: usize| ((w[(c + r) & 3] >> (8 * r)) & 0xff) as usize;
    std::array::from_fn(|c| {
        let col = if last {
            (0..4).fold(0u32, |acc, r| acc | (SBOX[byte(c, r)] as u32) << (8 * r))
        } else {
            (0..4).fold(0u32, |acc, r| {
                acc ^ MIX[byte(c, r)].rotate_left(8 * r as u32)
            })
        };
        col ^ key[c]
    })
}

/// ARS of `counter` with the round keys `keys` (N1 − 1 rounds), in software.
pub fn encrypt_soft<const N1: usize>(counter: [u32; 4], keys: &[[u32; 4]; N1]) -> [u32; 4] {
    let n = N1 - 1;
    let mut x: [u32; 4] = std::array::from_fn(|k| counter[k] ^ keys[0][k]);
    for (r, key) in keys.iter().enumerate().skip(1) {
        x = round_soft(x, *key, r == n);
    }
    x
}

/// AES-NI and VAES versions.
#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use super::ROUNDS;
    use std::arch::x86_64::*;

    /// ARS on one 128-bit block with AES-NI: `rounds` rounds, round key r from `key(r)`.
    #[inline]
    #[target_feature(enable = "aes")]
    fn rounds_aesni(x: __m128i, rounds: usize, key: impl Fn(usize) -> __m128i) -> __m128i {
        let mut x = _mm_xor_si128(x, key(0));
        for r in 1..rounds {
            x = _mm_aesenc_si128(x, key(r));
        }
        _mm_aesenclast_si128(x, key(rounds))
    }

    /// [`super::encrypt_soft`] with AES-NI.
    #[inline]
    #[target_feature(enable = "aes")]
    pub fn encrypt_aesni<const N1: usize>(counter: [u32; 4], keys: &[[u32; 4]; N1]) -> [u32; 4] {
        // SAFETY: unaligned loads and stores of 4 u32 from and into 4-element arrays.
        let load = |a: &[u32; 4]| unsafe { _mm_loadu_si128(a.as_ptr() as *const __m128i) };
        let x = rounds_aesni(load(&counter), N1 - 1, |r| load(&keys[r]));
        let mut out = [0u32; 4];
        unsafe { _mm_storeu_si128(out.as_mut_ptr() as *mut __m128i, x) };
        out
    }

    /// The round keys, each in both 128-bit halves of a vector.
    pub type Keys2 = [__m256i; ROUNDS + 1];

    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn keys2(keys: &[[u32; 4]; ROUNDS + 1]) -> Keys2 {
        // SAFETY: an unaligned load of 4 u32 from a 4-element array.
        keys.map(|k| unsafe {
            _mm256_broadcastsi128_si256(_mm_loadu_si128(k.as_ptr() as *const __m128i))
        })
    }

    /// The two blocks held in `x` (one per 128-bit half) encrypted with VAES.
    #[inline]
    #[target_feature(enable = "avx2,aes,vaes")]
    pub fn encrypt2_vaes(x: __m256i, keys: &Keys2) -> __m256i {
        let mut x = _mm256_xor_si256(x, keys[0]);
        for key in &keys[1..ROUNDS] {
            x = _mm256_aesenc_epi128(x, *key);
        }
        _mm256_aesenclast_epi128(x, keys[ROUNDS])
    }

    /// [`encrypt2_vaes`] with 128-bit AES-NI, one half after the other (processors with AVX2 but
    /// without VAES: AMD Zen 2, Intel before Ice Lake).
    #[inline]
    #[target_feature(enable = "avx2,aes")]
    pub fn encrypt2_aesni(x: __m256i, keys: &Keys2) -> __m256i {
        let k = |r: usize| _mm256_castsi256_si128(keys[r]);
        let lo = rounds_aesni(_mm256_castsi256_si128(x), ROUNDS, k);
        let hi = rounds_aesni(_mm256_extracti128_si256::<1>(x), ROUNDS, k);
        _mm256_set_m128i(hi, lo)
    }

    /// The counters (ids[j], 0, tail) of 8 ids as four vectors of two blocks: vector k holds the
    /// blocks of ids k and k + 4, so that [`words0123`] gives the words in id order. `tail` holds
    /// (0, 0, c2, c3) in each half.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn counters8(ids: __m256i, tail: __m256i) -> [__m256i; 4] {
        std::array::from_fn(|k| {
            let k = k as i32;
            let spread = _mm256_setr_epi32(k, k, k, k, k + 4, k + 4, k + 4, k + 4);
            _mm256_blend_epi32::<0x11>(tail, _mm256_permutevar8x32_epi32(ids, spread))
        })
    }

    /// The words of the 8 blocks [`counters8`] laid out (a 4 × 4 transpose within each half):
    /// lane j of vector k is word k of the block of id j.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn words0123(b: [__m256i; 4]) -> [__m256i; 4] {
        let t0 = _mm256_unpacklo_epi32(b[0], b[1]);
        let t1 = _mm256_unpackhi_epi32(b[0], b[1]);
        let t2 = _mm256_unpacklo_epi32(b[2], b[3]);
        let t3 = _mm256_unpackhi_epi32(b[2], b[3]);
        [
            _mm256_unpacklo_epi64(t0, t2),
            _mm256_unpackhi_epi64(t0, t2),
            _mm256_unpacklo_epi64(t1, t3),
            _mm256_unpackhi_epi64(t1, t3),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ARS with N1 − 1 rounds in every implementation this processor has, checked to agree.
    fn ars_all<const N1: usize>(counter: [u32; 4], key: [u32; 4]) -> [u32; 4] {
        let keys = round_keys::<N1>(key);
        let soft = encrypt_soft(counter, &keys);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("aes") {
            // SAFETY: the processor has AES-NI.
            assert_eq!(unsafe { x86::encrypt_aesni(counter, &keys) }, soft);
        }
        soft
    }

    #[test]
    fn sbox_entries() {
        // FIPS-197 Figure 7.
        assert_eq!(
            (SBOX[0x00], SBOX[0x01], SBOX[0x53], SBOX[0xff]),
            (0x63, 0x7c, 0xed, 0x16)
        );
        let mut seen = [false; 256];
        for &s in SBOX.iter() {
            seen[s as usize] = true;
        }
        assert!(seen.iter().all(|&s| s), "the S-box is a permutation");
    }

    #[test]
    fn aes128_of_fips197() {
        // FIPS-197 Appendix C.1: AES-128 with its own key schedule (§5.2), through this module's
        // round function.
        let key: [u8; 16] = std::array::from_fn(|i| i as u8);
        let mut w = [[0u8; 4]; 44];
        for i in 0..4 {
            w[i] = [key[4 * i], key[4 * i + 1], key[4 * i + 2], key[4 * i + 3]];
        }
        let mut rcon = 1u8;
        for i in 4..44 {
            let mut t = w[i - 1];
            if i % 4 == 0 {
                t = [
                    SBOX[t[1] as usize] ^ rcon,
                    SBOX[t[2] as usize],
                    SBOX[t[3] as usize],
                    SBOX[t[0] as usize],
                ];
                rcon = xtime(rcon);
            }
            w[i] = std::array::from_fn(|b| w[i - 4][b] ^ t[b]);
        }
        let keys: [[u32; 4]; 11] =
            std::array::from_fn(|r| std::array::from_fn(|c| u32::from_le_bytes(w[4 * r + c])));
        let plain = [0x3322_1100, 0x7766_5544, 0xbbaa_9988, 0xffee_ddcc];
        let expect = [0xd8e0_c469, 0x3004_7b6a, 0x80b7_cdd8, 0x5ac5_b470];
        assert_eq!(encrypt_soft(plain, &keys), expect);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("aes") {
            // SAFETY: the processor has AES-NI.
            assert_eq!(unsafe { x86::encrypt_aesni(plain, &keys) }, expect);
        }
    }

    #[test]
    fn ars_known_answer() {
        // Known-answer vectors of the Random123 distribution (kat_vectors, ars4x32 with 10 rounds).
        assert_eq!(
            ars_all::<11>([0; 4], [0; 4]),
            [0x8d73_ee19, 0x5064_01ef, 0x13c2_dbe4, 0x0cbe_9c0d]
        );
        assert_eq!(
            ars_all::<11>(
                [0x243f_6a88, 0x85a3_08d3, 0x1319_8a2e, 0x0370_7344],
                [0xa409_3822, 0x299f_31d0, 0x082e_fa98, 0xec4e_6c89]
            ),
            [0xa516_e7d6, 0x8357_ad74, 0x5b59_b3ec, 0x8763_fff3]
        );
        assert_eq!(
            ars_all::<11>([0xffff_ffff; 4], [0xffff_ffff, 0xffff_ffff, 0, 0]),
            [0xbb37_43b1, 0x9f63_5551, 0xecbc_87fc, 0xa194_78a9]
        );
    }

    #[test]
    fn implementations_agree() {
        let mut s = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s as u32
        };
        for _ in 0..2000 {
            let c = [next(), next(), next(), next()];
            let k = [next(), next(), next(), next()];
            ars_all::<{ ROUNDS + 1 }>(c, k);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn two_block_vectors_agree_with_one_block() {
        use std::arch::x86_64::*;
        if !(std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("aes"))
        {
            return;
        }
        let keys = round_keys::<{ ROUNDS + 1 }>([5, 6, 7, 8]);
        let ids: [u32; 8] = std::array::from_fn(|j| 0x9e37_79b9u32.wrapping_mul(j as u32 + 1));
        let (c2, c3) = (0xdead_beef, 0x0004_0001);
        let expect: Vec<[u32; 4]> = ids
            .iter()
            .map(|&id| encrypt_soft([id, 0, c2, c3], &keys))
            .collect();
        let vaes = std::arch::is_x86_feature_detected!("vaes");
        // SAFETY: AVX2 and AES-NI are present (checked above), VAES where used.
        let words = |use_vaes: bool| unsafe {
            let k2 = x86::keys2(&keys);
            let id_v = _mm256_loadu_si256(ids.as_ptr() as *const __m256i);
            let tail = _mm256_setr_epi32(0, 0, c2 as i32, c3 as i32, 0, 0, c2 as i32, c3 as i32);
            let b = x86::counters8(id_v, tail).map(|x| {
                if use_vaes {
                    x86::encrypt2_vaes(x, &k2)
                } else {
                    x86::encrypt2_aesni(x, &k2)
                }
            });
            x86::words0123(b).map(|w| {
                let mut a = [0u32; 8];
                _mm256_storeu_si256(a.as_mut_ptr() as *mut __m256i, w);
                a
            })
        };
        for use_vaes in [false, vaes] {
            let w = words(use_vaes);
            for j in 0..8 {
                for k in 0..4 {
                    assert_eq!(w[k][j], expect[j][k], "id {j} word {k} (VAES: {use_vaes})");
                }
            }
        }
    }
}
