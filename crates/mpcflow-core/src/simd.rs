//! Which vector code the engine runs on this processor, detected once per process: the SIMD level
//! of the streaming, the four-cell collision kernel and the batched draws, and the AES
//! instructions of the random numbers. Every level gives the same bits (the golden state hash holds
//! with `MPCFLOW_SIMD=0`); only the speed differs.

use std::sync::atomic::{AtomicU8, Ordering};

/// The vector instructions the engine uses (detected once): 2 for AVX-512F, 1 for AVX2, 0 for
/// scalar code. Every level gives the same numbers; only the speed differs. `MPCFLOW_SIMD=N` caps
/// the level at N (`MPCFLOW_SIMD=0` switches the vector code off).
#[inline]
pub fn simd_level() -> u8 {
    static LEVEL: AtomicU8 = AtomicU8::new(u8::MAX);
    once(&LEVEL, || {
        let level = detected_simd_level();
        match std::env::var("MPCFLOW_SIMD")
            .ok()
            .and_then(|s| s.trim().parse::<u8>().ok())
        {
            Some(cap) => level.min(cap),
            None => level,
        }
    })
}

/// The value `compute` gives, computed on the first call and kept in `cell` (`u8::MAX`: not yet).
#[inline]
fn once(cell: &AtomicU8, compute: fn() -> u8) -> u8 {
    let l = cell.load(Ordering::Relaxed);
    if l != u8::MAX {
        return l;
    }
    let level = compute();
    cell.store(level, Ordering::Relaxed);
    level
}

/// The AES instructions the generator uses (detected once): 2 for VAES with AVX2 (two blocks per
/// instruction), 1 for AES-NI, 0 for the portable software rounds (also under `MPCFLOW_SIMD=0`).
/// Every level gives the same numbers.
#[inline]
pub fn aes_level() -> u8 {
    static LEVEL: AtomicU8 = AtomicU8::new(u8::MAX);
    once(&LEVEL, || {
        if simd_level() == 0 {
            0
        } else {
            detected_aes_level()
        }
    })
}

/// What the processor supports, as in [`aes_level`] but without the environment's cap.
pub fn detected_aes_level() -> u8 {
    #[cfg(target_arch = "x86_64")]
    {
        let aes = std::arch::is_x86_feature_detected!("aes");
        if aes
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("vaes")
        {
            return 2;
        }
        if aes {
            return 1;
        }
    }
    0
}

/// What the processor supports, as in [`simd_level`] but without the environment's cap.
pub fn detected_simd_level() -> u8 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return 2;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return 1;
        }
    }
    0
}
