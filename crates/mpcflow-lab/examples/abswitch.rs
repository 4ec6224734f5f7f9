//! In-process A/B timing of two variants of the code (see the module `ab`):
//! `abswitch [box | channel] [PAIRS [B [A]]]`, threads from `RAYON_NUM_THREADS` (default 2).
//! The scene is the paper's channel with a free sphere of a/R = 0.3 (default), the bare channel,
//! or the 40 × 40 × 156 box. PAIRS pairs of 4-step blocks (one permutation cycle) run A B, B A, …
//! with `ab::variant()` = A (default 0) and B (default 1); prints B − A per pass in ns per
//! particle-step, mean ± standard error over the pairs.
#[path = "scenes/mod.rs"]
mod scenes;

use mpcflow_core::ab::set_variant;
use mpcflow_core::Simulation;

const BLOCK: u64 = 4;

fn scene(args: &[String]) -> Simulation {
    let has = |w: &str| args.iter().any(|a| a == w);
    if has("box") {
        return scenes::periodic_box([40.0, 40.0, 156.0]);
    }
    scenes::channel(25.0, 250.0, (!has("channel")).then_some(0.3))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let nums: Vec<u64> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let pairs = nums.first().copied().unwrap_or(12).max(2) as usize;
    let b = nums.get(1).copied().unwrap_or(1) as u8;
    let a = nums.get(2).copied().unwrap_or(0) as u8;
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(2);
    let mut s = scene(&args);
    s.set_threads(Some(threads)).unwrap();
    s.run(BLOCK).unwrap();
    let per = 1e9 / (s.particle_count() as f64 * BLOCK as f64);
    let names = ["stream", "sort", "collide", "step"];
    // Per pair: B − A of each pass, and A's collision.
    let mut diffs: Vec<[f64; 5]> = Vec::with_capacity(pairs);
    for k in 0..pairs {
        let mut times = [[0.0; 4]; 2];
        let order = if k % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for is_b in order {
            set_variant(if is_b { b } else { a });
            s.reset_timings();
            s.run(BLOCK).unwrap();
            let t = s.timings();
            let step = t.stream_and_bin + t.sort + t.collide;
            times[is_b as usize] = [t.stream_and_bin, t.sort, t.collide, step].map(|x| x * per);
        }
        set_variant(0);
        diffs.push(std::array::from_fn(|i| {
            if i < 4 {
                times[1][i] - times[0][i]
            } else {
                times[0][2]
            }
        }));
    }
    let m = pairs as f64;
    let stats = |i: usize| {
        let mean = diffs.iter().map(|d| d[i]).sum::<f64>() / m;
        let var = diffs.iter().map(|d| (d[i] - mean).powi(2)).sum::<f64>() / (m - 1.0);
        (mean, (var / m).sqrt())
    };
    println!(
        "{} particles, {threads} thread(s), {pairs} pairs of {BLOCK}-step blocks, variant {b} - variant {a}:",
        s.particle_count()
    );
    for (i, name) in names.iter().enumerate() {
        let (mean, se) = stats(i);
        println!("  {name:8} {mean:+.2} ± {se:.2} ns per particle-step");
    }
    let (mean, se) = stats(4);
    println!("  (variant {a}'s collision {mean:.2} ± {se:.2} ns)");
}
