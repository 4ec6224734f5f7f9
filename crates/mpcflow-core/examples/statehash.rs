//! A hash of the full state (positions and velocities by id, colloid, records) after a short box
//! run and a short channel run with a free sphere: `cargo run --release -p mpcflow-core --example
//! statehash`. Equal output before and after a change means the change kept every bit (run it
//! also with `MPCFLOW_SIMD=0` and `RAYON_NUM_THREADS=1`).
use mpcflow_core::colloid::ColloidMode;
use mpcflow_core::sim::WallOptions;
use mpcflow_core::{CollisionRule, Drive, Params, Simulation};
use std::hash::{Hash, Hasher};
fn h(s: &Simulation) -> u64 {
    let mut d = std::collections::hash_map::DefaultHasher::new();
    for p in s
        .positions_by_id()
        .iter()
        .chain(s.velocities_by_id().iter())
    {
        p.to_bits().hash(&mut d);
    }
    format!(
        "{:?}{:?}{:?}",
        s.colloid(),
        s.colloid_record(),
        s.wall_uptake()
    )
    .hash(&mut d);
    d.finish()
}
fn main() {
    let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
    let mut b = Simulation::periodic_box(
        p,
        CollisionRule::AtPlusA,
        [8.0, 6.0, 10.0],
        Drive::default(),
        3,
    )
    .unwrap();
    b.run(30).unwrap();
    let drive = Drive {
        gravity: [0.0, 0.0, 2e-3],
        kolmogorov: None,
    };
    let mut c = Simulation::channel(
        p,
        CollisionRule::AtPlusA,
        5.0,
        12.0,
        drive,
        7,
        WallOptions::default(),
    )
    .unwrap();
    c.add_colloid(1.5, [1.5, 0.5, 4.0], ColloidMode::Free, [0.0, 0.0, 1e-3])
        .unwrap();
    c.set_colloid_motion([0.02, 0.01, 0.05], [0.0, 0.03, 0.0])
        .unwrap();
    c.run(40).unwrap();
    println!("box {:016x} channel+sphere {:016x}", h(&b), h(&c));
}
