//! The golden state hash: a fixed set of short runs (a periodic box with AT+a and AT−a, a channel
//! with wall ghosts and a free sphere, a channel with a held sphere and exact bounce-back) hashed
//! bit for bit, with 1 and with 2 threads. The pinned values change only when the numbers of the
//! method change: a restructuring must leave them as they are; a deliberate change of the numbers
//! (a new random stream, another order of summation) updates them in the same commit, which says
//! why. The hash is FNV-1a over the little-endian bits, so it does not depend on the Rust version.

use mpcflow_core::colloid::ColloidMode;
use mpcflow_core::sim::WallOptions;
use mpcflow_core::{CollisionRule, Drive, Params, Simulation};

struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
}

/// Positions and velocities by particle id, the colloid's state and what it and the walls took up.
fn state_hash(s: &Simulation) -> u64 {
    let mut h = Fnv::new();
    h.f64s(&s.positions_by_id());
    h.f64s(&s.velocities_by_id());
    if let Some(c) = s.colloid() {
        h.f64s(&c.position);
        h.f64s(&c.velocity);
        h.f64s(&c.omega);
        let r = s.colloid_record();
        for v in [
            r.stream_momentum,
            r.collide_momentum,
            r.angular,
            r.constraint_momentum,
            r.constraint_angular,
            r.displacement,
            r.wall_contact,
        ] {
            h.f64s(&v);
        }
        h.f64s(&[r.radial, r.azimuthal]);
        h.bytes(&r.reach_misses.to_le_bytes());
    }
    let u = s.wall_uptake();
    h.f64s(&u.bounce);
    h.f64s(&u.ghosts);
    h.bytes(&s.steps_done().to_le_bytes());
    h.0
}

fn params() -> Params {
    Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap()
}

fn boxed(rule: CollisionRule, threads: usize) -> Simulation {
    let drive = Drive {
        body_force: [1e-3, 0.0, 0.0],
        kolmogorov: None,
    };
    let mut s = Simulation::periodic_box(params(), rule, [8.0, 6.0, 10.0], drive, 3).unwrap();
    s.set_threads(Some(threads)).unwrap();
    s.run(30).unwrap();
    s
}

fn channel(mode: ColloidMode, threads: usize) -> Simulation {
    let drive = Drive {
        body_force: [0.0, 0.0, 2e-3],
        kolmogorov: None,
    };
    let mut s = Simulation::channel(
        params(),
        CollisionRule::AtPlusA,
        5.0,
        12.0,
        drive,
        7,
        WallOptions::default(),
    )
    .unwrap();
    s.set_threads(Some(threads)).unwrap();
    s.add_colloid(1.5, [1.5, 0.5, 4.0], mode, [0.0, 0.0, 1e-3])
        .unwrap();
    if mode == ColloidMode::Free {
        s.set_colloid_motion([0.02, 0.01, 0.05], [0.0, 0.03, 0.0])
            .unwrap();
    }
    s.run(40).unwrap();
    s
}

/// The pinned hashes (the values this commit's method gives).
const BOX_AT_PLUS_A: u64 = 0x51c7_0e98_a164_b6ef;
const BOX_AT_MINUS_A: u64 = 0xbae7_1f10_c1c4_8f1e;
const CHANNEL_FREE_SPHERE: u64 = 0xfdea_bebc_ba19_4025;
const CHANNEL_HELD_SPHERE: u64 = 0x9cdb_87fd_cc55_f595;

fn hashes(threads: usize) -> [u64; 4] {
    [
        state_hash(&boxed(CollisionRule::AtPlusA, threads)),
        state_hash(&boxed(CollisionRule::AtMinusA, threads)),
        state_hash(&channel(ColloidMode::Free, threads)),
        state_hash(&channel(ColloidMode::Constrained, threads)),
    ]
}

#[test]
fn the_state_after_fixed_runs_keeps_its_golden_hash_with_one_and_two_threads() {
    let want = [
        BOX_AT_PLUS_A,
        BOX_AT_MINUS_A,
        CHANNEL_FREE_SPHERE,
        CHANNEL_HELD_SPHERE,
    ];
    let names = [
        "box AT+a",
        "box AT-a",
        "channel free sphere",
        "channel held sphere",
    ];
    for threads in [1, 2] {
        let got = hashes(threads);
        let table: Vec<String> = (0..4)
            .map(|i| format!("{}: {:#018x} (pinned {:#018x})", names[i], got[i], want[i]))
            .collect();
        assert_eq!(got, want, "with {threads} thread(s): {}", table.join("; "));
    }
}
