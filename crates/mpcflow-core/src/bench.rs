//! Machine measurements reported next to the engine's speed: a STREAM-style triad
//! `a[i] = b[i] + s·c[i]` over arrays far larger than the caches.

use std::time::Instant;

use crate::par;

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
