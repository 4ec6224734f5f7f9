//! Per-pass timing of the step at the paper's size, without Python: `stepprof [box [thin] | sphere [a=A]] [small] [steps]`
//! (box: 40 × 40 × 156 cells, lc = 1, thin: 20 × 20 × 624; default: the channel R = 25, L = 250, lc = 1.25; sphere: with a free
//! sphere of a/R = A, default 0.3; small: R = 10, L = 40 or a 20³ box). Prints ns per particle-step of each pass.
//! Threads: `RAYON_NUM_THREADS` (default: all), run in a private pool as the Python package does
//! (with the global pool and one thread, every pass hands over between two threads and measures
//! 10-25 % slow).
#[path = "scenes/mod.rs"]
mod scenes;

use mpcflow_core::Simulation;
/// Run `steps` timed steps after three untimed ones and print the time of each pass.
fn report(label: &str, mut s: Simulation, steps: u64) {
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|t| t.parse().ok());
    s.set_threads(threads).unwrap();
    s.run(3).unwrap();
    s.reset_timings();
    s.run(steps).unwrap();
    let t = s.timings();
    let n = s.particle_count() as f64 * steps as f64;
    println!(
        "{label} {} particles: stream {:.1} ns, sort {:.1} ns, collide {:.1} ns, near {:.2} ns, sphere cells {:.2} ns",
        s.particle_count(),
        1e9 * t.stream_and_bin / n,
        1e9 * t.sort / n,
        1e9 * t.collide / n,
        1e9 * t.colloid_stream / n,
        1e9 * t.colloid_collide / n
    );
}

fn main() {
    // One variant of a working copy's `ab` switch for a whole run (for valgrind, which cannot
    // tell `abswitch`'s alternating blocks apart): `MPCFLOW_AB=N`, built with `--features ab`.
    #[cfg(feature = "ab")]
    if let Some(v) = std::env::var("MPCFLOW_AB")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        mpcflow_core::ab::set_variant(v);
    }
    let args: Vec<String> = std::env::args().collect();
    let has = |w: &str| args.iter().any(|a| a == w);
    let small = has("small");
    let steps: u64 = args
        .iter()
        .filter_map(|a| a.parse().ok())
        .next()
        .unwrap_or(10);
    if has("box") {
        let dims = if small {
            [20.0, 20.0, 20.0]
        } else if has("thin") {
            [20.0, 20.0, 624.0]
        } else {
            [40.0, 40.0, 156.0]
        };
        return report("box", scenes::periodic_box(dims), steps);
    }
    let (r, l) = if small { (10.0, 40.0) } else { (25.0, 250.0) };
    let sphere = has("sphere").then(|| {
        args.iter()
            .find_map(|a| a.strip_prefix("a=")?.parse::<f64>().ok())
            .unwrap_or(0.3)
    });
    let s = scenes::channel(r, l, sphere);
    report("channel", s, steps);
}
