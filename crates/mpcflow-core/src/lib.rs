//! mpcflow-core: the MPCD engine of mpcflow (no Python). Multi-particle collision dynamics with the
//! Andersen-thermostat rules MPC-AT±a (Noguchi & Gompper 2008), following Prohm, Gierlak & Stark,
//! Eur. Phys. J. E 35, 80 (2012).
//!
//! One module per step of the algorithm: [`stream`], [`grid`] (shift, binning, sort), [`collide`]
//! (with `collide_lanes`, its kernel on four cells at once);
//! [`params`] holds the fluid parameters and their derived quantities, [`rng`] the counter-based
//! random streams, [`observe`] the measurements, [`sim`] the step loop.

// Lints allowed crate-wide, for these reasons:
// - needless_range_loop: the vector algebra loops over components (k in 0..3) across several
//   arrays at once, as the equations are written;
// - neg_cmp_op_on_partial_ord: `!(a <= b)` is meant where it stands: it holds for NaN, which must
//   fail the test it is in (a position check, the Poisson table's search);
// - type_complexity: a parallel job's tuple of slices is spelled out where it is built.
#![allow(
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord,
    clippy::type_complexity
)]

#[cfg(feature = "ab")]
pub mod ab;
pub mod ars;
pub mod cell;
pub mod checkpoint;
pub mod collide;
pub(crate) mod collide_lanes;
pub mod colloid;
pub mod colloid_collide;
pub mod colloid_stream;
pub mod error;
pub mod fluid;
pub(crate) mod gather;
pub mod geometry;
pub mod ghosts;
pub mod grid;
pub mod observe;
pub mod par;
pub mod params;
pub mod records;
pub mod rng;
pub mod sim;
pub mod stream;

pub use error::{Error, Result};
pub use params::{CollisionRule, Params};
pub use sim::Simulation;
pub use stream::{Drive, Kolmogorov};
