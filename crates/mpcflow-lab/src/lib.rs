//! mpcflow-lab: the instruments beside the engine, kept out of the package. The machine
//! measurements that `benches/throughput.py` and `benches/lammps_srd.py` report next to the
//! engine's speed (a STREAM-style triad `a[i] = b[i] + s·c[i]` over arrays far larger than the
//! caches, and the cores' integer throughput next to their clock; the `probe` binary runs them),
//! and the timing examples (A/B switch, per-pass profiles, storage and RNG bounds) that the
//! performance work uses: `cargo run --release -p mpcflow-lab --example NAME`.

use std::time::Instant;

use mpcflow_core::par;

/// Triad bandwidth in bytes per second (24 bytes moved per element: two reads, one write; the
/// write-allocate read is not counted, as in STREAM), best of `repeats` passes over arrays of
/// `elements` f64, run on the current rayon pool.
pub fn triad_bandwidth(elements: usize, repeats: usize) -> f64 {
    let chunk = elements.div_ceil(par::threads() * 4).max(1);
    let mut a = vec![0.0f64; elements];
    let b = vec![1.0f64; elements];
    let c = vec![2.0f64; elements];
    let s = 3.0;
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let jobs: Vec<_> = a
            .chunks_mut(chunk)
            .zip(b.chunks(chunk))
            .zip(c.chunks(chunk))
            .collect();
        let t = Instant::now();
        par::for_each(jobs, |((a, b), c)| {
            for i in 0..a.len() {
                a[i] = b[i] + s * c[i];
            }
        });
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(&a);
    24.0 * elements as f64 / best
}

/// What a core delivers to integer work, measured next to the engine's speed: its clock, from a
/// chain of dependent adds (one a cycle on every x86 core), and the adds it completes per cycle
/// when they are independent. The machines are virtual: a guest's virtual CPU may be one of the
/// two hyperthreads of a physical core whose other one runs another guest's work, and then
/// compute-bound code (mpcflow's collision) gets a part of the core while memory-bound code
/// (LAMMPS's ranks wait on memory) loses less. The triad does not show that; this does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoreThroughput {
    /// Cycles per second, from the dependent chain.
    pub clock_hz: f64,
    /// Independent adds completed per cycle. The loop is 8 adds and a fused decrement-and-branch,
    /// 9 micro-operations on 4 integer ports (Intel Skylake to Cascade Lake, AMD Zen 1 to 3): at
    /// most 8 / 2.25 = 3.56 on a core of its own.
    pub adds_per_cycle: f64,
}

/// Adds per iteration of the probe's loops.
const PROBE_ADDS: f64 = 8.0;

/// [`CoreThroughput`] of every thread of the current rayon pool, each running the probe's loops
/// (`iterations` of 8 adds) at the same time as the others; the best of `repeats` passes per
/// thread and loop, averaged over the threads. `None` on processors other than x86-64.
pub fn core_throughput(iterations: u64, repeats: usize) -> Option<CoreThroughput> {
    #[cfg(target_arch = "x86_64")]
    {
        let n = iterations.max(1);
        let threads = par::threads();
        let each = par::map((0..threads).collect(), |_| {
            // The fastest pass of each loop: a pass preempted, or slowed by the other thread of a
            // shared core, only takes longer.
            let (mut dependent, mut independent) = (f64::INFINITY, f64::INFINITY);
            for _ in 0..repeats.max(1) {
                let t = Instant::now();
                probe::dependent_adds(n);
                dependent = dependent.min(t.elapsed().as_secs_f64());
                let t = Instant::now();
                probe::independent_adds(n);
                independent = independent.min(t.elapsed().as_secs_f64());
            }
            (PROBE_ADDS * n as f64 / dependent, dependent / independent)
        });
        let m = each.len() as f64;
        Some(CoreThroughput {
            clock_hz: each.iter().map(|b| b.0).sum::<f64>() / m,
            adds_per_cycle: each.iter().map(|b| b.1).sum::<f64>() / m,
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (iterations, repeats);
        None
    }
}

/// The probe's loops, written out in assembly so that the compiler can neither fold the adds nor
/// change their number per iteration.
#[cfg(target_arch = "x86_64")]
mod probe {
    use std::arch::asm;

    /// `n` ≥ 1 iterations of 8 adds into one register: 8 cycles an iteration.
    pub fn dependent_adds(n: u64) {
        // SAFETY: registers only (no memory, no stack); `n` ≥ 1 ends the loop.
        unsafe {
            asm!(
                "2:",
                "add {a}, 1", "add {a}, 1", "add {a}, 1", "add {a}, 1",
                "add {a}, 1", "add {a}, 1", "add {a}, 1", "add {a}, 1",
                "dec {n}",
                "jnz 2b",
                a = inout(reg) 0u64 => _,
                n = inout(reg) n => _,
                options(nomem, nostack),
            );
        }
    }

    /// `n` ≥ 1 iterations of 8 adds into 8 registers, independent of each other.
    pub fn independent_adds(n: u64) {
        // SAFETY: registers only (no memory, no stack); `n` ≥ 1 ends the loop.
        unsafe {
            asm!(
                "2:",
                "add {a}, 1", "add {b}, 1", "add {c}, 1", "add {d}, 1",
                "add {e}, 1", "add {f}, 1", "add {g}, 1", "add {h}, 1",
                "dec {n}",
                "jnz 2b",
                a = inout(reg) 0u64 => _,
                b = inout(reg) 0u64 => _,
                c = inout(reg) 0u64 => _,
                d = inout(reg) 0u64 => _,
                e = inout(reg) 0u64 => _,
                f = inout(reg) 0u64 => _,
                g = inout(reg) 0u64 => _,
                h = inout(reg) 0u64 => _,
                n = inout(reg) n => _,
                options(nomem, nostack),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The probe runs its loops: a loop folded away would give an absurd clock, a broken
    /// measurement an absurd ratio. Only bounds that hold while the other tests run beside this
    /// one on the same cores (which can slow either loop).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn core_probe_runs_its_loops() {
        let p = core_throughput(200_000, 40).unwrap();
        assert!((2e8..1e10).contains(&p.clock_hz), "clock {} Hz", p.clock_hz);
        assert!(
            (0.3..8.0).contains(&p.adds_per_cycle),
            "adds per cycle {}",
            p.adds_per_cycle
        );
    }

    /// 48 MB of arrays: between a slow disk's rate and a register file's.
    #[test]
    fn triad_bandwidth_is_a_memory_rate() {
        let bw = triad_bandwidth(2_000_000, 2);
        assert!((1e8..1e12).contains(&bw), "{bw} B/s");
    }
}
