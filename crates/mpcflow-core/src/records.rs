//! What a run accumulates besides its state, step by step (the step's observer): the momentum the
//! walls took up, what the colloid received and from which mechanism, and the wall time of each
//! pass. Sums over steps since the simulation was built or the record was reset; part of the
//! checkpoint except the timings.

use crate::colloid::{Colloid, ColloidMode, Impulse};

/// Wall time spent in each pass since the simulation was built (or the counters reset).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimings {
    pub stream_and_bin: f64,
    pub sort: f64,
    pub collide: f64,
    /// Parts of `stream_and_bin` and `collide` spent near the colloid (the event-driven streaming
    /// and the overlapped cells).
    pub colloid_stream: f64,
    pub colloid_collide: f64,
    pub steps: u64,
}

/// Momentum the walls took up since the counters were reset, split by mechanism.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WallUptake {
    /// By bounce-back in streaming.
    pub bounce: [f64; 3],
    /// By ghost particles in the collision.
    pub ghosts: [f64; 3],
    pub steps: u64,
}

/// What the colloid received since the record was reset (sums over steps).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ColloidRecord {
    /// Momentum from the fluid by bounce-back in streaming.
    pub stream_momentum: [f64; 3],
    /// Momentum from the fluid through the ghost particles in the collision.
    pub collide_momentum: [f64; 3],
    /// Angular momentum about the centre from the fluid (streaming + collision).
    pub angular: [f64; 3],
    /// Momentum removed by the constraint (constrained and fixed modes).
    pub constraint_momentum: [f64; 3],
    /// Angular momentum removed by the constraint (fixed mode).
    pub constraint_angular: [f64; 3],
    /// Radial and azimuthal components of the fluid's momentum transfer, each projected on the
    /// directions at the colloid's position of that step (about the channel axis / the box's z axis
    /// through the origin).
    pub radial: f64,
    pub azimuthal: f64,
    /// Unwrapped displacement of the centre.
    pub displacement: [f64; 3],
    /// Momentum given to the wall by colloid–wall contacts.
    pub wall_contact: [f64; 3],
    /// Fluid particles put out of the sphere without momentum exchange because the sphere strayed
    /// from its path by more than the near set's margin (a defect; zero in every test).
    pub reach_misses: u64,
    pub steps: u64,
}

impl ColloidRecord {
    /// Record an impulse from the fluid (already applied to the colloid's motion within the
    /// freedoms of its mode); what the mode does not let it take is the constraint's share.
    pub(crate) fn add_impulse(&mut self, c: &Colloid, imp: &Impulse, from_streaming: bool) {
        let rec = self;
        let (px, py) = (c.position[0], c.position[1]);
        let r = (px * px + py * py).sqrt();
        let (er, ephi) = if r > 0.0 {
            ([px / r, py / r, 0.0], [-py / r, px / r, 0.0])
        } else {
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        };
        rec.radial += er[0] * imp.momentum[0] + er[1] * imp.momentum[1];
        rec.azimuthal += ephi[0] * imp.momentum[0] + ephi[1] * imp.momentum[1];
        for k in 0..3 {
            if from_streaming {
                rec.stream_momentum[k] += imp.momentum[k];
            } else {
                rec.collide_momentum[k] += imp.momentum[k];
            }
            rec.angular[k] += imp.angular[k];
        }
        match c.mode {
            ColloidMode::Free => {}
            ColloidMode::Constrained => {
                for k in 0..2 {
                    rec.constraint_momentum[k] += imp.momentum[k];
                }
            }
            ColloidMode::Fixed => {
                for k in 0..3 {
                    rec.constraint_momentum[k] += imp.momentum[k];
                    rec.constraint_angular[k] += imp.angular[k];
                }
            }
        }
    }
}

impl WallUptake {
    /// One step's uptake: by bounce-back in streaming and by the ghosts in the collision.
    pub(crate) fn add_step(&mut self, bounce: [f64; 3], ghosts: [f64; 3]) {
        for k in 0..3 {
            self.bounce[k] += bounce[k];
            self.ghosts[k] += ghosts[k];
        }
        self.steps += 1;
    }
}

/// The wall clock of one step, lap by lap.
pub(crate) struct PassClock(std::time::Instant);

impl PassClock {
    pub(crate) fn start() -> Self {
        Self(std::time::Instant::now())
    }
    /// Seconds since the start or the last lap, added to `to`.
    pub(crate) fn lap(&mut self, to: &mut f64) {
        let now = std::time::Instant::now();
        *to += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}
