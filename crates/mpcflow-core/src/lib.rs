//! mpcflow-core: the MPCD engine of mpcflow (no Python). Multi-particle collision dynamics with the
//! Andersen-thermostat rules MPC-AT±a (Noguchi & Gompper 2008), following Prohm, Gierlak & Stark,
//! Eur. Phys. J. E 35, 80 (2012).
//!
//! The step and its passes are [`sim::Simulation`] (the order is written once, in its
//! `step_once`). One concept a module, in the order of the data flow:
//! - the scene: [`params`] (fluid parameters and derived quantities), [`geometry`] (box,
//!   cylinder), [`fluid`] (the particle arrays), [`stream`]'s `Drive` and `Domain`;
//! - random numbers: `ars` (ARS-7 rounds), [`rng`] (the counter-based streams), [`simd`] (which
//!   vector code this processor runs);
//! - streaming: [`stream`] (flight, bounce-back, binning), `colloid_stream` (the particles near the
//!   sphere, event by event);
//! - the grid: [`grid`] (shift, cells, counting sort);
//! - collision: [`ghosts`] (the wall's cut cells and ghost particles), `gather` (a cell's
//!   particles and ghosts into its scratch), [`cell`] (the AT±a rule of one cell), `collide_lanes`
//!   (the rule on four cells at once), `colloid_collide` (the sphere's cells), [`collide`] (the
//!   pass);
//! - the colloid: [`colloid`] (state, contact geometry, its view for the passes);
//! - around the step: `records` (what walls and colloid took up, pass times), `observe` (fluid
//!   totals), `checkpoint` (the byte format of a simulation), [`par`] (the deterministic parallel
//!   loops), [`error`].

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
pub(crate) mod ars;
pub mod cell;
pub(crate) mod checkpoint;
pub mod collide;
pub(crate) mod collide_lanes;
pub mod colloid;
pub(crate) mod colloid_collide;
pub(crate) mod colloid_stream;
pub mod error;
pub mod fluid;
pub(crate) mod gather;
pub mod geometry;
pub mod ghosts;
pub mod grid;
pub(crate) mod observe;
pub mod par;
pub mod params;
pub(crate) mod records;
pub mod rng;
pub mod sim;
pub mod simd;
pub mod stream;

pub use error::{Error, Result};
pub use params::{CollisionRule, Params};
pub use sim::Simulation;
pub use stream::{Drive, Kolmogorov};
