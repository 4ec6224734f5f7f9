//! Run whole MPCD steps on a large periodic box for profiling (`perf record`, callgrind):
//! `cargo run --release --example profile_step -- [particles] [steps] [threads]`.

use mpcflow_core::{CollisionRule, Drive, Params, Simulation};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let particles: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2.5e6);
    let steps: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let threads: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let side = ((particles / 10.0 / 4.0).cbrt()).round();
    let lz = (particles / 10.0 / (side * side)).round();
    let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
    let mut sim = Simulation::periodic_box(
        p,
        CollisionRule::AtPlusA,
        [side, side, lz],
        Drive::default(),
        1,
    )
    .unwrap();
    sim.set_threads(Some(threads)).unwrap();
    sim.run(2).unwrap();
    sim.reset_timings();
    let t = std::time::Instant::now();
    sim.run(steps).unwrap();
    let wall = t.elapsed().as_secs_f64();
    let n = sim.particle_count() as f64;
    let tm = sim.timings();
    let per = |x: f64| 1e9 * x / (n * steps as f64);
    println!(
        "{} particles, {steps} steps, {threads} threads: {:.2} M particle-steps/s; ns per particle-step: stream+bin {:.1}, sort {:.1}, collide {:.1}",
        n,
        n * steps as f64 / wall / 1e6,
        per(tm.stream_and_bin),
        per(tm.sort),
        per(tm.collide)
    );
}
