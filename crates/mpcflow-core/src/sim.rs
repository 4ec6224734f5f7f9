//! One simulation: the scene (domain, drive, collision rule), the state (particles, step counter)
//! and the step, whose passes and their order are written once, in the doc comment of
//! `Simulation::step_once` (shift, stream, sort, cut, collide, record). The checkpoint format of a
//! simulation lives in `checkpoint`, the records a step adds to in `records`.
//!
//! The state after a step is a pure function of (scene, seed, step count): every random number is
//! keyed on (seed, step, stream, index), the index being the particle id (initial state), the
//! slot in the step's sort order (thermal draws) or the cell (ghosts).

use crate::collide::{self, CollisionPass};
use crate::colloid::ColloidView;
use crate::colloid::{Colloid, ColloidMode};
use crate::error::{invalid, Error, Result};
use crate::fluid::Particles;
use crate::gather::CollisionTransfer;
use crate::geometry::{Cylinder, PeriodicBox};
use crate::ghosts::WallCut;
use crate::grid::{CellSort, Grid, REORDER_EVERY};
use crate::observe;
use crate::par;
use crate::params::{CollisionRule, Params};
use crate::records::PassClock;
pub use crate::records::{ColloidRecord, StepTimings, WallUptake};
use crate::rng::{CounterRng, Stream};
use crate::stream::{self, BounceBack, Domain, Drive, StreamTransfer};

/// The largest particle count (ids are u32, cell offsets u32).
pub const MAX_PARTICLES: usize = u32::MAX as usize - 1;

/// Channel options: bounce-back rule and whether wall ghosts are used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallOptions {
    pub bounce: BounceBack,
    pub ghosts: bool,
}

impl Default for WallOptions {
    fn default() -> Self {
        Self {
            bounce: BounceBack::Exact,
            ghosts: true,
        }
    }
}

pub struct Simulation {
    pub(crate) params: Params,
    pub(crate) rule: CollisionRule,
    pub(crate) domain: Domain,
    pub(crate) ghosts: bool,
    pub(crate) grid: Grid,
    pub(crate) drive: Drive,
    pub(crate) seed: u64,
    pub(crate) step: u64,
    pub(crate) parts: Particles,
    pub(crate) sort: CellSort,
    pub(crate) wall_cut: WallCut,
    pub(crate) pool: Option<rayon::ThreadPool>,
    pub(crate) timings: StepTimings,
    pub(crate) uptake: WallUptake,
    pub(crate) colloid: Option<Colloid>,
    pub(crate) colloid_record: ColloidRecord,
}

fn particle_count(params: &Params, volume: f64) -> Result<usize> {
    let count = (params.n * volume / params.lc.powi(3)).round();
    if !(2.0..=MAX_PARTICLES as f64).contains(&count) {
        return Err(invalid(
            "n × volume / lc³ (particle count)",
            count,
            format!("between 2 and {MAX_PARTICLES}"),
        ));
    }
    check_memory(count as usize, params.n)?;
    Ok(count as usize)
}

/// Bytes a simulation of `n` particles at `n_per_cell` per cell holds: the particle arrays
/// (52 B), the sort's cell, slot and reorder scratch (16 B) and the cell arrays (start and a few
/// per-thread histograms, ~16 B per cell).
pub fn memory_estimate(n: usize, n_per_cell: f64) -> usize {
    let cells = (n as f64 / n_per_cell.max(1e-3)).min(u32::MAX as f64) as usize;
    n.saturating_mul(Particles::BYTES_PER_PARTICLE + CellSort::BYTES_PER_PARTICLE)
        .saturating_add(cells.saturating_mul(16))
}

/// Refuse a particle count whose memory cannot be had, with an error instead of an abort when an
/// allocation fails later: the whole estimate is reserved once (address space, not touched) and
/// compared with the memory the system reports available.
fn check_memory(n: usize, n_per_cell: f64) -> Result<()> {
    let need = memory_estimate(n, n_per_cell);
    let mut probe: Vec<u8> = Vec::new();
    let reservable = probe.try_reserve_exact(need).is_ok();
    drop(probe);
    let available = available_memory();
    if !reservable || available.is_some_and(|a| need > a) {
        return Err(invalid(
            "n × volume / lc³ (particle count)",
            n,
            format!(
                "a count that fits in memory: it needs ~{:.1} GB{}",
                need as f64 / 1e9,
                available.map_or(String::new(), |a| format!(
                    ", {:.1} GB are available",
                    a as f64 / 1e9
                ))
            ),
        ));
    }
    Ok(())
}

/// MemAvailable of /proc/meminfo in bytes (Linux), if readable.
fn available_memory() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

fn check_cells(grid: &Grid) -> Result<()> {
    let cells = grid.cell_count();
    if cells > u32::MAX as usize {
        return Err(invalid(
            "domain size (cell count)",
            cells,
            "at most 2³² − 1 cells",
        ));
    }
    Ok(())
}

impl Simulation {
    /// A fluid in a periodic box of edges `box_len` (multiples of lc), with round(n V / lc³)
    /// particles at uniformly random positions and Maxwellian velocities whose total momentum is
    /// removed.
    pub fn periodic_box(
        params: Params,
        rule: CollisionRule,
        box_len: [f64; 3],
        drive: Drive,
        seed: u64,
    ) -> Result<Self> {
        params.validate()?;
        let domain = PeriodicBox::new(box_len, params.lc)?;
        validate_drive(&drive)?;
        let grid = Grid::new(params.lc, domain.cells(params.lc));
        check_cells(&grid)?;
        let n = particle_count(&params, domain.volume())?;
        let parts = initial_particles(n, &params, seed, |u| {
            [0, 1, 2].map(|a| (u[a] * box_len[a]).min(box_len[a] * (1.0 - f64::EPSILON)))
        });
        Ok(Self::assemble(
            params,
            rule,
            Domain::Box(domain),
            false,
            grid,
            drive,
            seed,
            parts,
        ))
    }

    /// A fluid in the circular channel of radius `radius` and periodic length `length` (multiple of
    /// lc) along z, uniformly filled and at rest on average. The drive is usually a constant
    /// acceleration g along z (Poiseuille flow).
    pub fn channel(
        params: Params,
        rule: CollisionRule,
        radius: f64,
        length: f64,
        drive: Drive,
        seed: u64,
        wall: WallOptions,
    ) -> Result<Self> {
        params.validate()?;
        let cyl = Cylinder::new(radius, length, params.lc)?;
        validate_drive(&drive)?;
        if drive.body_force[0] != 0.0 || drive.body_force[1] != 0.0 || drive.kolmogorov.is_some() {
            return Err(invalid(
                "body_force",
                format!("{:?}", drive.body_force),
                "an acceleration along the channel axis z only, (0, 0, g)",
            ));
        }
        let grid = Grid::channel(params.lc, radius, length);
        check_cells(&grid)?;
        let n = particle_count(&params, cyl.volume())?;
        // Uniform in the disc: r = R √u (strictly inside by construction since u < 1).
        let parts = initial_particles(n, &params, seed, |u| {
            let r = radius * u[0].sqrt();
            let phi = std::f64::consts::TAU * u[1];
            [
                r * phi.cos(),
                r * phi.sin(),
                (u[2] * length).min(length * (1.0 - f64::EPSILON)),
            ]
        });
        let domain = Domain::Channel {
            wall: cyl,
            bounce: wall.bounce,
        };
        Ok(Self::assemble(
            params,
            rule,
            domain,
            wall.ghosts,
            grid,
            drive,
            seed,
            parts,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn assemble(
        params: Params,
        rule: CollisionRule,
        domain: Domain,
        ghosts: bool,
        grid: Grid,
        drive: Drive,
        seed: u64,
        parts: Particles,
    ) -> Self {
        Self {
            params,
            rule,
            domain,
            ghosts,
            grid,
            drive,
            seed,
            step: 0,
            parts,
            sort: CellSort::default(),
            wall_cut: WallCut::default(),
            pool: None,
            timings: StepTimings::default(),
            uptake: WallUptake::default(),
            colloid: None,
            colloid_record: ColloidRecord::default(),
        }
    }

    /// Use a private pool of `threads` workers (None: the global rayon pool).
    pub fn set_threads(&mut self, threads: Option<usize>) -> Result<()> {
        self.pool = match threads {
            None => None,
            Some(t) if (1..=1024).contains(&t) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .map_err(|e| Error::InvalidState(format!("cannot start {t} threads: {e}")))?,
            ),
            Some(t) => return Err(invalid("threads", t, "an integer in [1, 1024] or None")),
        };
        Ok(())
    }

    /// Advance by `steps` MPCD steps.
    pub fn run(&mut self, steps: u64) -> Result<()> {
        let pool = self.pool.take();
        let result = match &pool {
            Some(p) => p.install(|| self.run_steps(steps)),
            None => self.run_steps(steps),
        };
        self.pool = pool;
        result
    }

    fn run_steps(&mut self, steps: u64) -> Result<()> {
        for _ in 0..steps {
            self.step_once()?;
        }
        Ok(())
    }

    /// One MPCD step: the order of the passes is written here and nowhere else (SPEC §2; paper
    /// Sec. 2.1 and eqs. (2)–(3); the Python docstrings point here).
    ///
    /// 1. **shift**: the grid's random shift of this step (Galilean invariance);
    /// 2. **stream**: every fluid particle flies Δt under the body force and is bounced back at the
    ///    wall; those that can reach the colloid move with it event by event; each is binned into
    ///    the shifted grid on the way ([`crate::stream`], `colloid_stream`);
    /// 3. **sort**: the slots counted by cell, the arrays permuted into that order every
    ///    [`REORDER_EVERY`] steps ([`crate::grid`]);
    /// 4. **cut**: the cells the wall cuts this step, whose ghosts join their collision (channel
    ///    with ghosts; [`crate::ghosts`]);
    /// 5. **collide**: AT±a in every cell, the cells the colloid overlaps last, with its ghosts
    ///    and the sphere's share ([`crate::collide`], [`crate::cell`], `colloid_collide`);
    /// 6. **record**: what the walls and the colloid took up, the passes' wall time
    ///    (`records`).
    fn step_once(&mut self) -> Result<()> {
        let mut clock = PassClock::start();
        let shift = self.grid.random_shift(self.seed, self.step);
        let streamed = self.stream(shift)?;
        clock.lap(&mut self.timings.stream_and_bin);
        self.sort();
        clock.lap(&mut self.timings.sort);
        self.cut_wall_cells(shift);
        let collided = self.collide(shift)?;
        clock.lap(&mut self.timings.collide);
        self.record(&streamed, &collided);
        self.step += 1;
        self.check_colloid_state()
    }

    /// Pass 2: stream and bin; the colloid takes its end-of-streaming state.
    fn stream(&mut self, shift: [f64; 3]) -> Result<StreamTransfer> {
        let dt = self.params.dt;
        self.sort
            .prepare(self.parts.len(), self.grid.cell_count(), par::threads());
        if let Some(c) = &self.colloid {
            check_colloid_travel(c, &self.domain, dt).map_err(|e| e.at_step(self.step))?;
        }
        let view = self.colloid.map(|c| self.colloid_view(c));
        let streamed = stream::stream_and_bin(
            &mut self.parts,
            &mut self.sort,
            &self.domain,
            &self.grid,
            shift,
            &self.drive,
            dt,
            self.params.m,
            view.as_ref(),
        )
        .map_err(|e| e.at_step(self.step))?;
        if let Some(near) = streamed.near {
            self.take_streamed_colloid(near.colloid);
            let (c, rec) = (self.colloid.as_ref(), &mut self.colloid_record);
            if let Some(c) = c {
                rec.add_impulse(c, &streamed.colloid, true);
            }
            for k in 0..3 {
                rec.wall_contact[k] += near.sphere_wall[k];
            }
            rec.reach_misses += streamed.reach_misses;
        }
        Ok(streamed)
    }

    /// Pass 3: the cell sort (and every REORDER_EVERY steps the arrays in its order).
    fn sort(&mut self) {
        self.sort.index();
        if self.step.is_multiple_of(REORDER_EVERY) {
            self.sort.reorder(&mut self.parts);
        }
    }

    /// Pass 4: the cells the wall cuts at this shift (only in a channel with wall ghosts).
    fn cut_wall_cells(&mut self, shift: [f64; 3]) {
        if let (Domain::Channel { wall, .. }, true) = (&self.domain, self.ghosts) {
            self.wall_cut
                .prepare(&self.grid, shift, wall, self.params.n);
        }
    }

    /// Pass 5: the collision of every cell; the colloid receives what its ghosts took up.
    fn collide(&mut self, shift: [f64; 3]) -> Result<CollisionTransfer> {
        let wall = match (&self.domain, self.ghosts) {
            (Domain::Channel { wall, .. }, true) => Some((wall, &self.wall_cut)),
            _ => None,
        };
        let view = self.colloid.map(|c| self.colloid_view(c));
        let pass = CollisionPass {
            grid: &self.grid,
            shift,
            params: &self.params,
            rule: self.rule,
            seed: self.seed,
            step: self.step,
            wall,
            colloid: view.as_ref(),
        };
        let collided = collide::collide_all(
            &mut self.parts,
            &self.sort.cell_start,
            &self.sort.order,
            &pass,
        );
        if let Some((id, cell)) = collided.non_finite {
            return Err(Error::NonFinite {
                step: self.step,
                what: format!("velocity of particle id {id} after the collision in cell {cell}"),
            });
        }
        if let Some(c) = self.colloid.as_mut() {
            c.receive(&collided.colloid);
            self.colloid_record.add_impulse(c, &collided.colloid, false);
            self.colloid_record.steps += 1;
        }
        Ok(collided)
    }

    /// Pass 6: the walls' uptake and the colloid's parts of the passes' time.
    fn record(&mut self, streamed: &StreamTransfer, collided: &CollisionTransfer) {
        self.uptake.add_step(streamed.wall, collided.wall);
        self.timings.colloid_stream += streamed.near_seconds;
        self.timings.colloid_collide += collided.sphere_seconds;
        self.timings.steps += 1;
    }

    /// A non-finite colloid state ends the run (the step that made it is named).
    fn check_colloid_state(&self) -> Result<()> {
        match self.colloid {
            Some(c)
                if !(c.position.iter().chain(&c.velocity).chain(&c.omega))
                    .all(|x| x.is_finite()) =>
            {
                Err(Error::NonFinite {
                    step: self.step - 1,
                    what: "colloid state".into(),
                })
            }
            _ => Ok(()),
        }
    }

    fn colloid_view(&self, c: Colloid) -> ColloidView {
        let (periodic, len) = match self.domain {
            Domain::Box(b) => ([true; 3], b.len),
            Domain::Channel { wall, .. } => ([false, false, true], [0.0, 0.0, wall.length]),
        };
        // The near set's margin covers a change of the sphere's velocity within the step of six
        // times its thermal speed: the centre's deviation from its start-of-step path is
        // |ΔV| Δt / 2 with ΔV ≈ √(2Δt/τ_V) √(kBT/M) (τ_V = M/ζ), several σ even for Δt ~ τ_V.
        let margin = match c.mode {
            ColloidMode::Fixed => 0.0,
            _ => 6.0 * (self.params.kbt / c.mass).sqrt() * self.params.dt,
        };
        ColloidView {
            colloid: c,
            periodic,
            len,
            margin,
        }
    }

    /// The colloid's state at the end of streaming (it moved event by event with the fluid near
    /// it, `colloid_stream`); its displacement is recorded unwrapped.
    fn take_streamed_colloid(&mut self, end: Colloid) {
        let view = self.colloid.map(|c| self.colloid_view(c));
        let (Some(c), Some(view)) = (self.colloid.as_mut(), view) else {
            return;
        };
        for k in 0..3 {
            self.colloid_record.displacement[k] += end.position[k] - c.position[k];
        }
        *c = end;
        for k in 0..3 {
            if view.periodic[k] {
                c.position[k] = PeriodicBox::wrap(c.position[k], view.len[k]);
            }
        }
    }

    /// Put a colloid of radius `radius` at `position` into the fluid before the first step; the
    /// fluid particles inside it are removed (the rest keep density n) and the ids renumbered.
    pub fn add_colloid(
        &mut self,
        radius: f64,
        position: [f64; 3],
        mode: ColloidMode,
        force: [f64; 3],
    ) -> Result<()> {
        if self.step != 0 {
            return Err(Error::InvalidState(
                "a colloid can only be added before the first step".into(),
            ));
        }
        if self.colloid.is_some() {
            return Err(Error::InvalidState(
                "the scene has a colloid already (one is supported)".into(),
            ));
        }
        if force.iter().any(|f| !f.is_finite()) {
            return Err(invalid(
                "colloid force",
                format!("{force:?}"),
                "three finite numbers",
            ));
        }
        let mut pos = position;
        match self.domain {
            Domain::Box(b) => {
                let half = b.len.iter().cloned().fold(f64::INFINITY, f64::min) / 2.0;
                if !(radius.is_finite() && radius > 0.0 && radius < half) {
                    return Err(invalid(
                        "colloid radius",
                        radius,
                        format!("in (0, {half}) (half the smallest box edge)"),
                    ));
                }
                for k in 0..3 {
                    pos[k] = PeriodicBox::wrap(pos[k], b.len[k]);
                }
            }
            Domain::Channel { wall, bounce } => {
                if bounce != BounceBack::Exact {
                    return Err(invalid(
                        "bounce",
                        bounce.name(),
                        "\"exact\" with a colloid (events are ordered in time)",
                    ));
                }
                if !(radius.is_finite() && radius > 0.0 && radius < wall.radius) {
                    return Err(invalid(
                        "colloid radius",
                        radius,
                        format!("in (0, R = {})", wall.radius),
                    ));
                }
                let r = (pos[0] * pos[0] + pos[1] * pos[1]).sqrt();
                if !(r <= wall.radius - radius) {
                    return Err(invalid(
                        "colloid position",
                        format!("{pos:?} (r = {r})"),
                        format!(
                            "a centre at r <= R - a = {} (the sphere may not overlap the wall)",
                            wall.radius - radius
                        ),
                    ));
                }
                pos[2] = PeriodicBox::wrap(pos[2], wall.length);
            }
        }
        let mut c = Colloid::new(radius, self.params.density(), mode, pos)?;
        c.force = force;
        let half = periodic_travel_limit(&self.domain);
        let drift = travel_by_force(&c, self.params.dt);
        if !(drift <= half) {
            return Err(invalid(
                "colloid force",
                format!("{force:?}"),
                format!(
                    "|F| <= {} for this sphere (M = {}, dt = {}): a larger force alone moves it ½ |F|/M Δt² = {drift}, \
                     more than half the shortest period ({half}), in one step",
                    2.0 * half * c.mass / self.params.dt.powi(2),
                    c.mass,
                    self.params.dt
                ),
            ));
        }
        let view = self.colloid_view(c);
        // Remove the fluid inside the sphere in place (no second copy of the arrays: the scene's
        // peak memory is that of its state), renumbering the ids 0, 1, … in storage order. The
        // count comes first so that a refused radius leaves the fluid untouched.
        let outside = |p: &Particles, i: usize| {
            let d = view.offset([p.x[i], p.y[i], p.z[i]], pos);
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] >= radius * radius
        };
        let kept = (0..self.parts.len())
            .filter(|&i| outside(&self.parts, i))
            .count();
        if kept < 2 {
            return Err(invalid(
                "colloid radius",
                radius,
                "small enough to leave fluid around the sphere",
            ));
        }
        let p = &mut self.parts;
        let mut j = 0;
        for i in 0..p.len() {
            if outside(p, i) {
                p.x[j] = p.x[i];
                p.y[j] = p.y[i];
                p.z[j] = p.z[i];
                p.vx[j] = p.vx[i];
                p.vy[j] = p.vy[i];
                p.vz[j] = p.vz[i];
                p.id[j] = j as u32;
                j += 1;
            }
        }
        debug_assert_eq!(j, kept);
        for a in [
            &mut p.x, &mut p.y, &mut p.z, &mut p.vx, &mut p.vy, &mut p.vz,
        ] {
            a.truncate(kept);
            a.shrink_to_fit();
        }
        p.id.truncate(kept);
        p.id.shrink_to_fit();
        self.colloid = Some(c);
        Ok(())
    }

    /// The colloid's state, if the scene has one.
    pub fn colloid(&self) -> Option<&Colloid> {
        self.colloid.as_ref()
    }

    /// Set the colloid's velocity and angular velocity (e.g. to start it moving).
    pub fn set_colloid_motion(&mut self, velocity: [f64; 3], omega: [f64; 3]) -> Result<()> {
        let c = self
            .colloid
            .as_mut()
            .ok_or_else(|| Error::InvalidState("the scene has no colloid".into()))?;
        if velocity.iter().chain(&omega).any(|x| !x.is_finite()) {
            return Err(invalid(
                "colloid velocity/omega",
                format!("{velocity:?}, {omega:?}"),
                "finite numbers",
            ));
        }
        c.velocity = velocity;
        c.omega = omega;
        Ok(())
    }

    /// What the colloid received since the last reset.
    pub fn colloid_record(&self) -> ColloidRecord {
        self.colloid_record
    }
    pub fn reset_colloid_record(&mut self) {
        self.colloid_record = ColloidRecord::default();
    }

    /// Time spent per pass so far.
    pub fn timings(&self) -> StepTimings {
        self.timings
    }
    pub fn reset_timings(&mut self) {
        self.timings = StepTimings::default();
    }
    /// Momentum taken up by the walls since the last reset.
    pub fn wall_uptake(&self) -> WallUptake {
        self.uptake
    }
    pub fn reset_wall_uptake(&mut self) {
        self.uptake = WallUptake::default();
    }
    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn rule(&self) -> CollisionRule {
        self.rule
    }
    pub fn domain(&self) -> &Domain {
        &self.domain
    }
    pub fn uses_wall_ghosts(&self) -> bool {
        self.ghosts
    }
    pub fn drive(&self) -> &Drive {
        &self.drive
    }
    pub fn seed(&self) -> u64 {
        self.seed
    }
    pub fn steps_done(&self) -> u64 {
        self.step
    }
    pub fn time(&self) -> f64 {
        self.step as f64 * self.params.dt
    }
    pub fn particle_count(&self) -> usize {
        self.parts.len()
    }
    pub fn cell_count(&self) -> usize {
        self.grid.cell_count()
    }
    /// The particle arrays in storage order (by cell as of the last reorder, see [`crate::grid`]).
    pub fn particles(&self) -> &Particles {
        &self.parts
    }

    /// Positions as a row-major (N, 3) buffer ordered by particle id.
    pub fn positions_by_id(&self) -> Vec<f64> {
        let p = &self.parts;
        gather_by_id(p, [&p.x, &p.y, &p.z])
    }
    /// Velocities as a row-major (N, 3) buffer ordered by particle id.
    pub fn velocities_by_id(&self) -> Vec<f64> {
        let p = &self.parts;
        gather_by_id(p, [&p.vx, &p.vy, &p.vz])
    }

    /// Replace all velocities by a row-major (N, 3) buffer ordered by particle id.
    pub fn set_velocities_by_id(&mut self, v: &[f64]) -> Result<()> {
        let n = self.parts.len();
        if v.len() != 3 * n {
            return Err(invalid(
                "velocities",
                format!("array of {} values", v.len()),
                format!("shape ({n}, 3)"),
            ));
        }
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(invalid(
                "velocities",
                format!("non-finite entry at row {}, column {}", k / 3, k % 3),
                "finite numbers",
            ));
        }
        let p = &mut self.parts;
        for s in 0..n {
            let i = p.id[s] as usize;
            p.vx[s] = v[3 * i];
            p.vy[s] = v[3 * i + 1];
            p.vz[s] = v[3 * i + 2];
        }
        Ok(())
    }

    /// Total momentum of the fluid.
    pub fn momentum(&self) -> [f64; 3] {
        self.in_pool(|| observe::momentum(&self.parts, self.params.m))
    }
    /// Kinetic temperature of the fluid relative to its mean velocity.
    pub fn kinetic_temperature(&self) -> f64 {
        self.in_pool(|| observe::kinetic_temperature(&self.parts, self.params.m))
    }
    /// (2/N) Σ v_x sin(k y), (2/N) Σ v_x cos(k y).
    pub fn shear_mode(&self, k: f64) -> [f64; 2] {
        self.in_pool(|| observe::shear_mode(&self.parts, k))
    }
    /// Per radial bin of width R / bins: [count, Σ v_z, Σ v_z², Σ (v_x² + v_y²)] (channel only).
    pub fn radial_profile(&self, bins: usize) -> Result<Vec<[f64; 4]>> {
        let radius = match self.domain {
            Domain::Channel { wall, .. } => wall.radius,
            Domain::Box(_) => {
                return Err(Error::InvalidState(
                    "a radial profile needs the channel scene".into(),
                ))
            }
        };
        if !(1..=1_000_000).contains(&bins) {
            return Err(invalid("bins", bins, "an integer in [1, 10⁶]"));
        }
        Ok(self.in_pool(|| observe::radial_profile(&self.parts, radius, bins)))
    }

    fn in_pool<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }
}

/// `n` particles at positions `place(u)` for three uniforms u per particle id, with Maxwellian
/// velocities whose mean is removed.
fn initial_particles(
    n: usize,
    params: &Params,
    seed: u64,
    place: impl Fn([f64; 3]) -> [f64; 3],
) -> Particles {
    let mut parts = Particles::with_len(n);
    let pos = CounterRng::new(seed, 0, Stream::InitPosition);
    let vel = CounterRng::new(seed, 0, Stream::InitVelocity);
    let sigma = (params.kbt / params.m).sqrt();
    for i in 0..n {
        let p = place(pos.uniform3(i as u64));
        parts.x[i] = p[0];
        parts.y[i] = p[1];
        parts.z[i] = p[2];
        let g = vel.normal3(i as u64);
        parts.vx[i] = sigma * g[0];
        parts.vy[i] = sigma * g[1];
        parts.vz[i] = sigma * g[2];
    }
    let p = observe::momentum(&parts, 1.0);
    let nf = n as f64;
    for i in 0..n {
        parts.vx[i] -= p[0] / nf;
        parts.vy[i] -= p[1] / nf;
        parts.vz[i] -= p[2] / nf;
    }
    parts
}

/// The farthest a moving sphere may travel in one step along the periodic directions: half the
/// shortest period. Beyond it the sphere meets a fluid particle through more than one image within
/// the step and the event-ordered streaming's work grows with the volume it sweeps (four steps of a
/// sphere sent 10¹¹ box lengths a step by a huge force took minutes, found by fuzzing). Either way
/// such a motion is far outside the time step's stable range: the MPCD coupling assumes the sphere
/// moves much less than a cell per step.
fn periodic_travel_limit(domain: &Domain) -> f64 {
    match domain {
        Domain::Box(b) => b.len.iter().cloned().fold(f64::INFINITY, f64::min) / 2.0,
        Domain::Channel { wall, .. } => wall.length / 2.0,
    }
}

/// How far the external force alone moves the sphere in one step, ½ |A| Δt² (only along the
/// directions its mode lets move).
fn travel_by_force(c: &Colloid, dt: f64) -> f64 {
    let a = c.acceleration();
    0.5 * (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() * dt * dt
}

/// Refuse a step in which the sphere would travel |V|Δt + ½|A|Δt² beyond
/// [`periodic_travel_limit`], or, free in the channel, |V⊥|Δt beyond its room R − a: the
/// colloid–wall contact rule (specular reflection of the centre at r⊥ = R − a, an event of
/// `colloid_stream`) holds while a step moves the centre by less than that. The state is left as
/// it was (the check comes before anything moves).
fn check_colloid_travel(c: &Colloid, domain: &Domain, dt: f64) -> Result<()> {
    if c.mode == ColloidMode::Fixed {
        return Ok(());
    }
    let v = c.velocity;
    let travel = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() * dt + travel_by_force(c, dt);
    let half = periodic_travel_limit(domain);
    if !(travel.is_finite() && travel <= half) {
        return Err(Error::Unstable {
            step: 0,
            what: format!(
                "colloid velocity: the sphere would travel |V| Δt + ½ |F|/M Δt² = {travel} in one step, \
                 more than half the shortest period ({half}) (V = {:?}, F = {:?}, M = {}: far beyond the \
                 stable range of the time step)",
                c.velocity, c.force, c.mass
            ),
        });
    }
    let Domain::Channel { wall, .. } = domain else {
        return Ok(());
    };
    if c.mode != ColloidMode::Free {
        return Ok(());
    }
    let limit = wall.radius - c.radius;
    let speed = (c.velocity[0] * c.velocity[0] + c.velocity[1] * c.velocity[1]).sqrt();
    if speed * dt <= limit {
        return Ok(());
    }
    Err(Error::Unstable {
        step: 0,
        what: format!(
            "colloid velocity: |V⊥| Δt = {} exceeds the room r ≤ R − a = {limit} of the channel in one step \
             (the sphere's motion is far beyond the stable range of the time step)",
            speed * dt
        ),
    })
}

fn gather_by_id(p: &Particles, comps: [&Vec<f64>; 3]) -> Vec<f64> {
    let n = p.len();
    let mut out = vec![0.0; 3 * n];
    for s in 0..n {
        let i = p.id[s] as usize;
        out[3 * i] = comps[0][s];
        out[3 * i + 1] = comps[1][s];
        out[3 * i + 2] = comps[2][s];
    }
    out
}

pub(crate) fn validate_drive(d: &Drive) -> Result<()> {
    if d.body_force.iter().any(|g| !g.is_finite()) {
        return Err(invalid(
            "body_force",
            format!("{:?}", d.body_force),
            "three finite numbers",
        ));
    }
    if let Some(k) = d.kolmogorov {
        if !k.amplitude.is_finite() {
            return Err(invalid(
                "kolmogorov amplitude",
                k.amplitude,
                "a finite number",
            ));
        }
        if !(k.wavenumber.is_finite() && k.wavenumber > 0.0) {
            return Err(invalid(
                "kolmogorov wavenumber",
                k.wavenumber,
                "a finite number > 0",
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_run_continues_bit_for_bit() {
        let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
        let drive = Drive {
            body_force: [0.0, 0.0, 2e-3],
            kolmogorov: None,
        };
        let mut a = Simulation::channel(
            p,
            CollisionRule::AtPlusA,
            5.0,
            6.0,
            drive,
            7,
            WallOptions::default(),
        )
        .unwrap();
        a.add_colloid(1.5, [1.0, 0.5, 2.0], ColloidMode::Free, [0.0, 0.0, 1e-3])
            .unwrap();
        // 23: between two reorders of the arrays (every REORDER_EVERY = 4 steps), so the
        // checkpoint holds an unsorted storage order that the resumed run must continue from.
        a.run(23).unwrap();
        let bytes = a.to_checkpoint();
        let mut b = Simulation::from_checkpoint(&bytes).unwrap();
        a.run(15).unwrap();
        b.run(15).unwrap();
        assert_eq!(a.positions_by_id(), b.positions_by_id());
        assert_eq!(a.velocities_by_id(), b.velocities_by_id());
        assert_eq!(a.colloid(), b.colloid());
        assert_eq!(a.colloid_record(), b.colloid_record());
        assert_eq!(a.wall_uptake(), b.wall_uptake());
        assert_eq!(a.to_checkpoint(), b.to_checkpoint());
    }

    /// The same steps give the same bits whether they run in one call, in pieces or one at a time
    /// (the state between calls is at a step boundary; nothing depends on how a run was cut).
    #[test]
    fn a_run_cut_into_pieces_gives_the_same_bits() {
        let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
        let drive = Drive {
            body_force: [0.0, 0.0, 2e-3],
            kolmogorov: None,
        };
        let make = || {
            let mut s = Simulation::channel(
                p,
                CollisionRule::AtPlusA,
                5.0,
                6.0,
                drive,
                11,
                WallOptions::default(),
            )
            .unwrap();
            s.add_colloid(1.5, [1.5, -0.5, 1.0], ColloidMode::Free, [0.0, 0.0, 1e-3])
                .unwrap();
            s.set_colloid_motion([0.02, 0.01, 0.05], [0.0, 0.03, 0.0])
                .unwrap();
            s
        };
        let (mut whole, mut pieces, mut single) = (make(), make(), make());
        whole.run(30).unwrap();
        for k in [7, 1, 13, 9] {
            pieces.run(k).unwrap();
        }
        for _ in 0..30 {
            single.run(1).unwrap();
        }
        for other in [&pieces, &single] {
            assert_eq!(whole.positions_by_id(), other.positions_by_id());
            assert_eq!(whole.velocities_by_id(), other.velocities_by_id());
            assert_eq!(whole.colloid(), other.colloid());
            assert_eq!(whole.colloid_record(), other.colloid_record());
            assert_eq!(whole.wall_uptake(), other.wall_uptake());
            assert_eq!(whole.to_checkpoint(), other.to_checkpoint());
        }
        // The sphere moved and the wall took momentum: the comparison covers both mechanisms.
        assert!(whole.colloid_record().reach_misses == 0);
        assert!(whole.wall_uptake().bounce.iter().any(|&b| b != 0.0));
    }

    #[test]
    fn damaged_checkpoints_are_refused() {
        let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
        let s = Simulation::periodic_box(
            p,
            CollisionRule::AtPlusA,
            [3.0, 3.0, 3.0],
            Drive::default(),
            1,
        )
        .unwrap();
        let bytes = s.to_checkpoint();
        let msg = |b: &[u8]| {
            Simulation::from_checkpoint(b)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        assert!(msg(&bytes[..bytes.len() - 100]).contains("checksum"));
        let mut flipped = bytes.clone();
        flipped[200] ^= 1;
        assert!(msg(&flipped).contains("checksum"));
        assert!(msg(b"not a checkpoint at all").contains("magic"));
        assert!(Simulation::from_checkpoint(&bytes).is_ok());
    }
}
