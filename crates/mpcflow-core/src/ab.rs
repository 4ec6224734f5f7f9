//! In-process A/B timing (feature `ab`, off in every build the package makes). The machines this
//! runs on are shared: the same binary's step time moves by 15–20 % from minute to minute, so two
//! processes cannot resolve a change of a few per cent. Instead one process alternates blocks of
//! steps between two variants of the code, A B B A …, and the example `abswitch` reports the mean
//! difference per pass with its standard error.
//!
//! How to use it: in a working copy, put the variant under test behind the switch where it
//! differs, `if crate::ab::variant() == 1 { new } else { old }`, and run
//! `cargo run --release -p mpcflow-lab --features ab --example abswitch -- [box|channel] PAIRS 1`.
//! Such edits are for measuring only; what is kept goes in without the switch. To count one
//! variant's instructions or simulated branch misses under valgrind, run `stepprof` built with
//! `--features ab` and `MPCFLOW_AB=N` (it sets the variant for the whole run).

use std::sync::atomic::{AtomicU8, Ordering};

static VARIANT: AtomicU8 = AtomicU8::new(0);

/// The variant the code under test should run (0: the baseline).
#[inline(always)]
pub fn variant() -> u8 {
    VARIANT.load(Ordering::Relaxed)
}

/// Choose the variant for the steps that follow.
pub fn set_variant(v: u8) {
    VARIANT.store(v, Ordering::Relaxed);
}
