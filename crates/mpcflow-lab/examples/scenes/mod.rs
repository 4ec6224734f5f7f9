//! The scenes the timing examples (`stepprof`, `abswitch`) run, built one way for both: the
//! periodic box at lc = 1 and the paper's channel at lc = 1.25 (n = 10, Δt = 0.1, AT+a), with or
//! without a free sphere at r = 0.4 R, z = L/2 moving along the axis.
use mpcflow_core::colloid::ColloidMode;
use mpcflow_core::sim::WallOptions;
use mpcflow_core::{CollisionRule, Drive, Params, Simulation};

/// The periodic box of `dims` cells (lc = 1).
pub fn periodic_box(dims: [f64; 3]) -> Simulation {
    let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
    Simulation::periodic_box(p, CollisionRule::AtPlusA, dims, Drive::default(), 1).unwrap()
}

/// The channel of radius `r` and length `l` (lc = 1.25, g = 10⁻⁴ along z), with a free sphere of
/// radius `a_over_r` · r when given.
pub fn channel(r: f64, l: f64, a_over_r: Option<f64>) -> Simulation {
    let p = Params::new(1.25, 10.0, 0.1, 1.0, 1.0).unwrap();
    let drive = Drive {
        body_force: [0.0, 0.0, 1e-4],
        kolmogorov: None,
    };
    let wall = WallOptions::default();
    let mut s = Simulation::channel(p, CollisionRule::AtPlusA, r, l, drive, 1, wall).unwrap();
    if let Some(a_over_r) = a_over_r {
        // r = 0.4 R: for a/R = 0.5 a gap of 0.1 R to the wall.
        let at = [0.4 * r, 0.0, 0.5 * l];
        s.add_colloid(a_over_r * r, at, ColloidMode::Free, [0.0; 3])
            .unwrap();
        s.set_colloid_motion([0.0, 0.0, 0.05], [0.0; 3]).unwrap();
    }
    s
}
