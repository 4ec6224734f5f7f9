//! f64 vectors of 4 lanes (AVX2) and of 8 (AVX-512F) behind one interface, so that the cell
//! kernel of [`crate::collide_lanes`] is written once and compiled for either. Each operation is
//! the plain IEEE one of every lane (no fused multiply-add), so both widths give every lane the
//! bits of the scalar code.
//!
//! The operations are `unsafe`: they need their instruction set, which the caller checks at run
//! time. They are `#[inline]` with their own target features; a kernel that uses them is
//! `#[inline(always)]` into a function with the same features, where they inline in turn.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// A vector of f64 lanes. Comparisons give one bit per lane (lane 0 the lowest), false when either
/// side is NaN.
///
/// # Safety
/// Every method needs the instruction set of its type (AVX2 for [`V4`], AVX-512F for [`V8`]).
#[cfg(target_arch = "x86_64")]
pub(crate) trait F64Lanes: Copy {
    /// The number of lanes.
    const N: usize;
    /// `N` f64 from `p` (unaligned).
    unsafe fn load(p: *const f64) -> Self;
    /// `N` f64 to `p` (unaligned).
    unsafe fn store(self, p: *mut f64);
    unsafe fn splat(x: f64) -> Self;
    unsafe fn add(self, b: Self) -> Self;
    unsafe fn sub(self, b: Self) -> Self;
    unsafe fn mul(self, b: Self) -> Self;
    unsafe fn div(self, b: Self) -> Self;
    /// The sign flipped (x ^ −0.0, as −x).
    unsafe fn neg(self) -> Self;
    /// self ≥ b, lane by lane.
    unsafe fn ge(self, b: Self) -> u8;
    /// self > b, lane by lane.
    unsafe fn gt(self, b: Self) -> u8;
    /// The lanes that are NaN.
    unsafe fn nan(self) -> u8;
}

/// Four f64 lanes in an AVX2 register.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct V4(__m256d);

#[cfg(target_arch = "x86_64")]
impl F64Lanes for V4 {
    const N: usize = 4;
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load(p: *const f64) -> Self {
        // SAFETY: the caller's promise (4 f64 readable at p).
        V4(unsafe { _mm256_loadu_pd(p) })
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: the caller's promise (4 f64 writable at p).
        unsafe { _mm256_storeu_pd(p, self.0) }
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn splat(x: f64) -> Self {
        V4(_mm256_set1_pd(x))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn add(self, b: Self) -> Self {
        V4(_mm256_add_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn sub(self, b: Self) -> Self {
        V4(_mm256_sub_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn mul(self, b: Self) -> Self {
        V4(_mm256_mul_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn div(self, b: Self) -> Self {
        V4(_mm256_div_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn neg(self) -> Self {
        V4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn ge(self, b: Self) -> u8 {
        _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(self.0, b.0)) as u8
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn gt(self, b: Self) -> u8 {
        _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, b.0)) as u8
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn nan(self) -> u8 {
        _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0)) as u8
    }
}

/// Eight f64 lanes in an AVX-512 register.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct V8(__m512d);

#[cfg(target_arch = "x86_64")]
impl F64Lanes for V8 {
    const N: usize = 8;
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn load(p: *const f64) -> Self {
        // SAFETY: the caller's promise (8 f64 readable at p).
        V8(unsafe { _mm512_loadu_pd(p) })
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: the caller's promise (8 f64 writable at p).
        unsafe { _mm512_storeu_pd(p, self.0) }
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn splat(x: f64) -> Self {
        V8(_mm512_set1_pd(x))
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn add(self, b: Self) -> Self {
        V8(_mm512_add_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn sub(self, b: Self) -> Self {
        V8(_mm512_sub_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn mul(self, b: Self) -> Self {
        V8(_mm512_mul_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn div(self, b: Self) -> Self {
        V8(_mm512_div_pd(self.0, b.0))
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn neg(self) -> Self {
        // The sign bit flipped by an integer xor (the f64 xor is AVX-512DQ).
        let sign = _mm512_set1_epi64(i64::MIN);
        V8(_mm512_castsi512_pd(_mm512_xor_si512(
            _mm512_castpd_si512(self.0),
            sign,
        )))
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn ge(self, b: Self) -> u8 {
        _mm512_cmp_pd_mask::<_CMP_GE_OQ>(self.0, b.0)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn gt(self, b: Self) -> u8 {
        _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, b.0)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn nan(self) -> u8 {
        _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0)
    }
}
