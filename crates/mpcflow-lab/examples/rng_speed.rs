//! Time the random-number kernels: `cargo run --release --example rng_speed`.
use mpcflow_core::rng::{CounterRng, Stream};
fn main() {
    let rng = CounterRng::new(1, 2, Stream::CollisionVelocity);
    let n = 20_000_000u64;
    let t = std::time::Instant::now();
    let mut acc = 0u32;
    for i in 0..n {
        let b = rng.block(i, 0);
        acc ^= b[0] ^ b[3];
    }
    let dt = t.elapsed().as_secs_f64();
    println!("one block (ARS-7): {:.2} ns ({acc})", 1e9 * dt / n as f64);
    let t = std::time::Instant::now();
    let mut s = 0.0;
    for i in 0..n {
        let g = rng.normal3(i);
        s += g[0] + g[1] + g[2];
    }
    let dt = t.elapsed().as_secs_f64();
    println!("normal3: {:.2} ns per call ({s})", 1e9 * dt / n as f64);
    let mut out = vec![[0.0; 3]; 256];
    // The best of 20 repetitions: this machine kind is shared, and its speed moves by tens of
    // per cent from second to second.
    let mut s2 = 0.0;
    let mut dt_many = f64::INFINITY;
    for _ in 0..20 {
        let t = std::time::Instant::now();
        // A new run of slots each call, as in the collision: the same one over and over would let
        // the branch predictor learn which lanes take the rare path.
        for k in 0..n / 256 / 20 {
            rng.normal3_run(1000 + 256 * k as u32, &mut out);
            s2 += out[7][1];
        }
        dt_many = dt_many.min(20.0 * t.elapsed().as_secs_f64());
    }
    println!(
        "normal3_run (simd level {}): {:.2} ns per triple ({s2})",
        mpcflow_core::simd::simd_level(),
        1e9 * dt_many / (n / 256 * 256) as f64
    );
    // The same work split over two threads: compute-bound scaling of this machine.
    let t = std::time::Instant::now();
    let sums: Vec<f64> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..2u64)
            .map(|k| {
                sc.spawn(move || {
                    let mut s = 0.0;
                    for i in k * n / 2..(k + 1) * n / 2 {
                        let g = rng.normal3(i);
                        s += g[0] + g[1] + g[2];
                    }
                    s
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let dt2 = t.elapsed().as_secs_f64();
    println!(
        "normal3 on 2 threads: speed-up {:.2} ({})",
        dt / dt2,
        sums[0] + sums[1]
    );
}
