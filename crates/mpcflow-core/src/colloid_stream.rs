//! Streaming near the colloid (SPEC §4, paper sect. 2): the fluid particles that can reach the
//! sphere within the step and the sphere itself are advanced together, event by event in time
//! order.
//!
//! Events are the contacts of a fluid particle with the sphere (no-slip bounce-back with the
//! sphere's recoil, [`bounce_off_sphere`]), of a fluid particle with the channel wall (exact
//! bounce-back) and of the sphere's centre with the disc r⊥ = R − a it must stay in (specular
//! reflection of its radial velocity; the colloid–wall contact rule). Between events every body
//! flies ballistically: a fluid particle under the drive, the sphere under its external force,
//! X(t) = X(t_e) + V(t_e)(t − t_e) + ½ A (t − t_e)², with V and ω as left by the last event at t_e.
//! After each sphere event every near particle's contact time is the one on the new path, so the
//! sphere's trajectory within the step is the true one: no storage-order bias (the sequential
//! update it replaces made a constrained sphere drift against z in a fluid at rest) and no lag of
//! the position behind the impulses. Every event conserves momentum, angular momentum about any
//! fixed point and kinetic energy (the wall takes the momentum of wall events).
//!
//! Recomputing all contact times after every sphere event costs O(near particles × sphere events)
//! per step, which grows as a⁴: 0.7 ns per particle-step of the paper's scene at a/R = 0.3 and 5.8
//! ns at a/R = 0.5 (serial, against some 40 ns for the whole step on 2 threads). Instead the
//! particles wait in a priority queue (`LazyOrder`) with lower bounds on their contact times that
//! hold for every path near a reference path, and a time is made exact on the current path only
//! when its bound comes to the front: 0.2 and 0.7 ns. The events, and every bit of the outcome, are
//! those of recomputing all (tested against it).
//!
//! Which particles are "near" is decided by the caller from the sphere's start-of-step path and a
//! margin; [`NearOutcome::deviation`] reports how far the centre actually strayed from that path, so
//! that the caller can tell when the margin was not enough.

use crate::colloid::ColloidView;
use crate::colloid::{
    bounce_off_sphere, sphere_contact_time, straight_entry_time, Colloid, ColloidMode, Impulse,
};
use crate::geometry::{Cylinder, Wall};

/// A fluid particle that may reach the sphere in this step, with its state at its own time `t`.
#[derive(Debug, Clone, Copy)]
pub struct NearParticle {
    /// Its slot in the particle arrays.
    pub slot: usize,
    pub p: [f64; 3],
    pub v: [f64; 3],
    /// Its acceleration by the drive (constant within the step).
    pub a: [f64; 3],
    t: f64,
    next_wall: f64,
    next_sphere: f64,
}

impl NearParticle {
    pub fn new(slot: usize, p: [f64; 3], v: [f64; 3], a: [f64; 3]) -> Self {
        Self {
            slot,
            p,
            v,
            a,
            t: 0.0,
            next_wall: f64::INFINITY,
            next_sphere: f64::INFINITY,
        }
    }

    #[inline(always)]
    fn at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        ballistic(self.p, self.v, self.a, t - self.t)
    }

    #[inline(always)]
    fn advance(&mut self, t: f64) {
        let (p, v) = self.at(t);
        self.p = p;
        self.v = v;
        self.t = t;
    }
}

/// Position and velocity after a flight of duration `s` from `x` with velocity `v` under a
/// constant acceleration `a`.
#[inline(always)]
fn ballistic(x: [f64; 3], v: [f64; 3], a: [f64; 3], s: f64) -> ([f64; 3], [f64; 3]) {
    let h = 0.5 * s * s;
    (
        [0, 1, 2].map(|k| x[k] + v[k] * s + a[k] * h),
        [0, 1, 2].map(|k| v[k] + a[k] * s),
    )
}

/// The sphere's centre on its ballistic path from the last event at `t0`.
#[derive(Debug, Clone, Copy, Default)]
struct Path {
    t0: f64,
    x0: [f64; 3],
    v0: [f64; 3],
    acc: [f64; 3],
}

impl Path {
    #[inline(always)]
    fn at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        ballistic(self.x0, self.v0, self.acc, t - self.t0)
    }
}

/// What happened near the sphere in one step.
#[derive(Debug, Clone, Copy)]
pub struct NearOutcome {
    /// The sphere at the end of the step (position not wrapped into a periodic box).
    pub colloid: Colloid,
    /// Momentum and angular momentum (about the centre) the fluid gave the sphere.
    pub impulse: Impulse,
    /// Momentum the near particles gave the channel wall.
    pub fluid_wall: [f64; 3],
    /// Momentum the sphere gave the channel wall (contacts of the centre with r⊥ = R − a).
    pub sphere_wall: [f64; 3],
    /// Largest distance of the centre from its start-of-step path (at the events and the end).
    pub deviation: f64,
    /// Number of events handled.
    pub events: usize,
    /// False if the event budget ran out (particles trapped in a closing gap); the rest of the step
    /// was then flown without events and put back by projection.
    pub complete: bool,
}

/// First time τ ∈ [0, horizon] at which the centre, at `x` with velocity `v` and acceleration
/// `acc`, reaches the circle r⊥ = `limit` from inside.
fn disc_exit_time(
    x: [f64; 3],
    v: [f64; 3],
    acc: [f64; 3],
    limit: f64,
    horizon: f64,
) -> Option<f64> {
    let aa = acc[0] * acc[0] + acc[1] * acc[1];
    // The straight-path root is the cylinder wall's exit time for a cylinder of radius `limit`
    // (0 for a centre on or beyond the circle moving out).
    let straight = Cylinder {
        radius: limit,
        length: 0.0,
    }
    .exit_time(x, v);
    let mut tau = match straight {
        Some(t) => t,
        None if aa > 0.0 && x[0] * x[0] + x[1] * x[1] <= limit * limit => {
            // At rest: the force alone carries it out, ½|A⊥|τ² = limit − r⊥.
            (2.0 * (limit - (x[0] * x[0] + x[1] * x[1]).sqrt()).max(0.0) / aa.sqrt()).sqrt()
        }
        None => return None,
    };
    if aa > 0.0 {
        // Newton on the exact path (the force is small against the flight in one step).
        for _ in 0..4 {
            let q = [0, 1].map(|k| x[k] + v[k] * tau + 0.5 * acc[k] * tau * tau);
            let w = [0, 1].map(|k| v[k] + acc[k] * tau);
            let f = q[0] * q[0] + q[1] * q[1] - limit * limit;
            let fp = 2.0 * (q[0] * w[0] + q[1] * w[1]);
            if fp == 0.0 {
                break;
            }
            tau = (tau - f / fp).max(0.0);
        }
    }
    (tau.is_finite() && tau <= horizon).then_some(tau)
}

/// Contact times of the near particles with the sphere, exact on the sphere's current path or as
/// lower bounds that hold on every path close to a reference path.
struct Contacts<'a> {
    view: &'a ColloidView,
    wall: Option<&'a Cylinder>,
    dt: f64,
    radius: f64,
    /// How far the sphere's path may stray from the reference path of the bounds (over the rest of
    /// the step) before the bounds are computed again.
    allowance: f64,
}

/// A flight relative to the sphere's centre: offset (nearest image), velocity, acceleration, the
/// time left in the step and |b|.
struct Relative {
    d: [f64; 3],
    w: [f64; 3],
    b: [f64; 3],
    horizon: f64,
    bend: f64,
}

/// Relative widening of the sphere in the bounds, far above the rounding of the exact contact
/// times (about 1e-16 relative) and far below any distance that matters.
const BOUND_SLACK: f64 = 1e-9;

impl Contacts<'_> {
    /// The particle's next wall event (bounce-back at the cylinder), or +∞.
    fn wall_time(&self, q: &NearParticle) -> f64 {
        let Some(wl) = self.wall else {
            return f64::INFINITY;
        };
        let left = self.dt - q.t;
        let (end, _) = q.at(self.dt);
        if !wl.is_outside(end) {
            return f64::INFINITY;
        }
        q.t + wl.exit_time(q.p, q.v).map_or(left, |t| t.min(left))
    }

    /// The particle's flight relative to the sphere's centre on `path` from time `t` to the end of
    /// the step.
    #[inline(always)]
    fn relative(&self, q: &NearParticle, path: &Path, t: f64) -> Relative {
        let (p, v) = q.at(t);
        let (x, vc) = path.at(t);
        let b = [0, 1, 2].map(|k| q.a[k] - path.acc[k]);
        Relative {
            d: self.view.offset(p, x),
            w: [0, 1, 2].map(|k| v[k] - vc[k]),
            b,
            horizon: self.dt - t,
            bend: (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt(),
        }
    }

    /// The particle's first contact with the sphere on `path` after the later of its own last
    /// event and the path's start (the time the event-driven streaming would have computed it at),
    /// or +∞ if none before the step ends.
    fn sphere_time(&self, q: &NearParticle, path: &Path) -> f64 {
        let now = q.t.max(path.t0);
        let Relative {
            d,
            w,
            b,
            horizon,
            bend,
        } = self.relative(q, path, now);
        // The earliest contact with any image the particle can reach before the step ends.
        let mut first = f64::INFINITY;
        self.view.any_image(
            d,
            w,
            horizon,
            self.radius + 0.5 * bend * horizon * horizon,
            |d| {
                if let Some(tau) = sphere_contact_time(d, w, b, self.radius, horizon) {
                    first = first.min(now + tau);
                }
                false
            },
        );
        first
    }

    /// A time no later than the particle's contact at or after `from` (≥ its own last event)
    /// with the sphere on any path that stays within `allowance` of `reference` from `from` to the
    /// end of the step, as [`sphere_contact_time`] finds it: the straight flight's entry into the
    /// sphere widened by the allowance and by the bends of the flight relative to both paths. That
    /// contact is never before the straight flight relative to the current path enters the sphere
    /// widened by ½ |b| h² (the function's own floor), where the flight relative to the reference
    /// is within ½ |b| h² + allowance + ½ |b| h² more, and its straight part another ½ |b| h².
    fn sphere_bound(&self, q: &NearParticle, reference: &Path, from: f64) -> f64 {
        let Relative {
            d,
            w,
            horizon,
            bend,
            ..
        } = self.relative(q, reference, from);
        let reach = self.radius
            + self.allowance
            + 2.0 * bend * horizon * horizon
            + BOUND_SLACK * (self.radius + 1.0);
        let mut first = f64::INFINITY;
        self.view.any_image(d, w, horizon, reach, |d| {
            if let Some(s) = straight_entry_time(d, w, reach, horizon) {
                first = first.min(s);
            }
            false
        });
        // Less a rounding of the times' sums (`from + s` against the exact `now + τ`).
        from + first - BOUND_SLACK * 1e-3 * self.dt
    }
}

/// Largest distance between two paths of the same acceleration from `from` to `to`: their
/// difference is linear in t, so its norm is largest at an end (up to rounding).
fn path_gap(a: &Path, b: &Path, from: f64, to: f64) -> f64 {
    distance(a.at(from).0, b.at(from).0).max(distance(a.at(to).0, b.at(to).0))
}

/// How the next particle event is found: the particle whose earlier of its next wall and sphere
/// events comes first (the lowest index among equal times), with its sphere time exact on the
/// sphere's current path.
trait EventOrder {
    /// After the start: every particle's `next_wall` is set, `path` is the start-of-step path.
    fn start(&mut self, near: &mut [NearParticle], contacts: &Contacts, path: &Path);
    /// The earliest particle event (time and index), or (+∞, usize::MAX) if none.
    fn first(
        &mut self,
        near: &mut [NearParticle],
        contacts: &Contacts,
        path: &Path,
    ) -> (f64, usize);
    /// Particle `i` changed (a wall event; its `next_wall` is set); the sphere's path did not.
    fn particle_moved(
        &mut self,
        i: usize,
        near: &mut [NearParticle],
        contacts: &Contacts,
        path: &Path,
    );
    /// The sphere's path changed at `path.t0` (a bounce, whose particle's `next_wall` is set, or a
    /// contact of the centre with the wall).
    fn path_changed(&mut self, near: &mut [NearParticle], contacts: &Contacts, path: &Path);
}

/// One entry of [`LazyOrder`]'s queue (a min-heap on time, then index).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Queued {
    time: f64,
    index: usize,
    stamp: u32,
}

impl Eq for Queued {}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // Reversed: BinaryHeap is a max-heap. Times are ≥ 0 or +∞ (NaN is queued as +∞), so the
        // total order agrees with `<`.
        other
            .time
            .total_cmp(&self.time)
            .then(other.index.cmp(&self.index))
    }
}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// The next event from a priority queue in which a particle's sphere time is either exact on the
/// current path or a lower bound ([`Contacts::sphere_bound`]) valid while the path stays within
/// the allowance of a reference path. Bounds are made exact only when they come to the front, so
/// a sphere event costs work for the few particles that can meet the sphere soon, not for all.
/// It finds the same event, with the same bits, as recomputing every particle after every sphere
/// event (the tests' `EagerOrder`): the front's exact time is at or below every other particle's
/// bound, and ties go to the lower index in both.
struct LazyOrder {
    queue: std::collections::BinaryHeap<Queued>,
    /// Per particle: the stamp of its one valid queue entry (older entries are skipped).
    stamp: Vec<u32>,
    /// Per particle: whether its `next_sphere` is exact on the current path (else a bound).
    exact: Vec<bool>,
    /// The particles with exact times (to turn into bounds when the path changes).
    exact_list: Vec<usize>,
    reference: Path,
}

impl LazyOrder {
    fn new(n: usize) -> Self {
        Self {
            queue: std::collections::BinaryHeap::with_capacity(2 * n),
            stamp: vec![0; n],
            exact: vec![false; n],
            exact_list: Vec::new(),
            reference: Path::default(),
        }
    }

    fn push(&mut self, i: usize, q: &NearParticle) {
        let t = q.next_wall.min(q.next_sphere);
        self.stamp[i] = self.stamp[i].wrapping_add(1);
        self.queue.push(Queued {
            // +0.0 for a −0.0; a NaN is no event.
            time: if t.is_nan() { f64::INFINITY } else { t + 0.0 },
            index: i,
            stamp: self.stamp[i],
        });
    }

    fn make_exact(&mut self, i: usize, q: &mut NearParticle, contacts: &Contacts, path: &Path) {
        q.next_sphere = contacts.sphere_time(q, path);
        if !self.exact[i] {
            self.exact[i] = true;
            self.exact_list.push(i);
        }
    }

    fn make_bound(&mut self, i: usize, q: &mut NearParticle, contacts: &Contacts, from: f64) {
        q.next_sphere = contacts.sphere_bound(q, &self.reference, from.max(q.t));
        self.exact[i] = false;
    }
}

impl EventOrder for LazyOrder {
    fn start(&mut self, near: &mut [NearParticle], contacts: &Contacts, path: &Path) {
        self.reference = *path;
        for (i, q) in near.iter_mut().enumerate() {
            self.make_bound(i, q, contacts, path.t0);
            self.push(i, q);
        }
    }

    fn first(
        &mut self,
        near: &mut [NearParticle],
        contacts: &Contacts,
        path: &Path,
    ) -> (f64, usize) {
        while let Some(&top) = self.queue.peek() {
            let i = top.index;
            if top.stamp != self.stamp[i] {
                self.queue.pop();
                continue;
            }
            if top.time == f64::INFINITY {
                break;
            }
            if self.exact[i] {
                return (top.time, i);
            }
            self.queue.pop();
            self.make_exact(i, &mut near[i], contacts, path);
            self.push(i, &near[i]);
        }
        (f64::INFINITY, usize::MAX)
    }

    fn particle_moved(
        &mut self,
        i: usize,
        near: &mut [NearParticle],
        contacts: &Contacts,
        path: &Path,
    ) {
        self.make_exact(i, &mut near[i], contacts, path);
        self.push(i, &near[i]);
    }

    fn path_changed(&mut self, near: &mut [NearParticle], contacts: &Contacts, path: &Path) {
        let now = path.t0;
        if path_gap(path, &self.reference, now, contacts.dt) > contacts.allowance {
            // Strayed too far for the bounds: new bounds for everyone about the new path.
            self.reference = *path;
            self.exact_list.clear();
            for (i, q) in near.iter_mut().enumerate() {
                self.make_bound(i, q, contacts, now);
                self.push(i, q);
            }
            return;
        }
        // Exact times on the old path are not bounds on the new one; bounds from before stay
        // bounds (the new path is within the allowance of the reference).
        let mut list = std::mem::take(&mut self.exact_list);
        for &i in &list {
            self.make_bound(i, &mut near[i], contacts, now);
            self.push(i, &near[i]);
        }
        list.clear();
        self.exact_list = list;
    }
}

/// Stream `near` and the sphere `view.colloid` through one step of length `dt`, events in time
/// order (module docs). `wall` is the channel (None in a periodic box); `m` the fluid mass.
pub fn stream_near_colloid(
    near: &mut [NearParticle],
    view: &ColloidView,
    wall: Option<&Cylinder>,
    dt: f64,
    m: f64,
) -> NearOutcome {
    let mut order = LazyOrder::new(near.len());
    stream_in_order(near, view, wall, dt, m, &mut order)
}

/// [`stream_near_colloid`] with the events found by `order`.
fn stream_in_order(
    near: &mut [NearParticle],
    view: &ColloidView,
    wall: Option<&Cylinder>,
    dt: f64,
    m: f64,
    order: &mut impl EventOrder,
) -> NearOutcome {
    let start = view.colloid;
    let mut live = start;
    let acc = start.acceleration();
    let planned = Path {
        t0: 0.0,
        x0: start.position,
        v0: start.velocity,
        acc,
    };
    let mut path = planned;
    let radius = start.radius;
    // Only a free sphere moves radially; the constrained and fixed ones stay where they are set.
    let room = match (wall, start.mode) {
        (Some(w), ColloidMode::Free) => Some(w.radius - radius),
        _ => None,
    };
    let mut out = NearOutcome {
        colloid: start,
        impulse: Impulse::default(),
        fluid_wall: [0.0; 3],
        sphere_wall: [0.0; 3],
        deviation: 0.0,
        events: 0,
        complete: true,
    };
    let contacts = Contacts {
        view,
        wall,
        dt,
        radius,
        // A quarter of the near set's margin: the sphere rarely strays that far in a step, so the
        // bounds are rarely computed again, and the widened sphere takes in few extra particles.
        allowance: 0.25 * view.margin,
    };
    let centre_time = |path: &Path, now: f64| -> f64 {
        let Some(limit) = room else {
            return f64::INFINITY;
        };
        let (x, v) = path.at(now);
        disc_exit_time(x, v, path.acc, limit, dt - now).map_or(f64::INFINITY, |tau| now + tau)
    };

    for q in near.iter_mut() {
        q.next_wall = contacts.wall_time(q);
    }
    order.start(near, &contacts, &path);
    let mut next_centre = centre_time(&path, 0.0);
    // A budget against particles caught in a closing sphere–wall gap (each bounce there is real,
    // but their number grows without bound as the gap closes).
    let budget = 1000 + 64 * near.len();
    loop {
        let (first, who) = order.first(near, &contacts, &path);
        let now = first.min(next_centre);
        if now > dt {
            break;
        }
        if out.events == budget {
            out.complete = false;
            break;
        }
        out.events += 1;
        if next_centre <= first {
            // The centre reaches r⊥ = R − a: reverse its radial velocity.
            let limit = room.expect("a centre event needs the channel");
            let (mut x, mut v) = path.at(now);
            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
            let er = if r > 0.0 {
                [x[0] / r, x[1] / r]
            } else {
                [1.0, 0.0]
            };
            let vr = v[0] * er[0] + v[1] * er[1];
            if vr > 0.0 {
                for k in 0..2 {
                    v[k] -= 2.0 * vr * er[k];
                    out.sphere_wall[k] += 2.0 * live.mass * vr * er[k];
                }
            }
            if r > limit {
                x[0] = er[0] * limit;
                x[1] = er[1] * limit;
            }
            out.deviation = out.deviation.max(distance(x, planned.at(now).0));
            live.position = x;
            live.velocity = v;
            path = Path {
                t0: now,
                x0: x,
                v0: v,
                acc,
            };
            order.path_changed(near, &contacts, &path);
            next_centre = centre_time(&path, now);
            continue;
        }
        let q = &mut near[who];
        if q.next_wall <= q.next_sphere {
            let wl = wall.expect("a wall event needs the wall");
            q.advance(now);
            let uw = wl.surface_velocity(q.p);
            for k in 0..3 {
                let reflected = 2.0 * uw[k] - q.v[k];
                out.fluid_wall[k] += m * (q.v[k] - reflected);
                q.v[k] = reflected;
            }
            q.next_wall = contacts.wall_time(q);
            order.particle_moved(who, near, &contacts, &path);
            continue;
        }
        // A bounce off the sphere: the sphere moves on from here with its new V and ω.
        q.advance(now);
        let (x, vc) = path.at(now);
        live.position = x;
        live.velocity = vc;
        let d = view.offset(q.p, x);
        let (v_new, imp) = bounce_off_sphere(&live, vc, d, q.v, m);
        q.v = v_new;
        live.receive(&imp);
        out.impulse.add(&imp);
        out.deviation = out.deviation.max(distance(x, planned.at(now).0));
        path = Path {
            t0: now,
            x0: x,
            v0: live.velocity,
            acc,
        };
        q.next_wall = contacts.wall_time(q);
        order.path_changed(near, &contacts, &path);
        next_centre = centre_time(&path, now);
    }

    // To the end of the step; post-conditions at rounding level (outside the sphere at its end
    // position, inside the wall).
    let (x, v) = path.at(dt);
    live.position = x;
    live.velocity = v;
    out.deviation = out.deviation.max(distance(x, planned.at(dt).0));
    let surface = live.surface([0.0; 3], v);
    for q in near.iter_mut() {
        q.advance(dt);
        let d = view.offset(q.p, x);
        let pushed = surface.project_inside(d);
        for k in 0..3 {
            q.p[k] += pushed[k] - d[k];
        }
        if let Some(wl) = wall {
            q.p = wl.project_inside(q.p);
        }
    }
    out.colloid = live;
    out
}

#[inline(always)]
fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference [`LazyOrder`] must agree with bit for bit: every particle's sphere time
    /// computed again on every new path, the first event by a scan.
    struct EagerOrder;

    impl EventOrder for EagerOrder {
        fn start(&mut self, near: &mut [NearParticle], contacts: &Contacts, path: &Path) {
            self.path_changed(near, contacts, path);
        }
        fn first(&mut self, near: &mut [NearParticle], _: &Contacts, _: &Path) -> (f64, usize) {
            let mut first = f64::INFINITY;
            let mut who = usize::MAX;
            for (i, q) in near.iter().enumerate() {
                let t = q.next_wall.min(q.next_sphere);
                if t < first {
                    first = t;
                    who = i;
                }
            }
            (first, who)
        }
        fn particle_moved(
            &mut self,
            i: usize,
            near: &mut [NearParticle],
            c: &Contacts,
            path: &Path,
        ) {
            near[i].next_sphere = c.sphere_time(&near[i], path);
        }
        fn path_changed(&mut self, near: &mut [NearParticle], c: &Contacts, path: &Path) {
            for q in near.iter_mut() {
                q.next_sphere = c.sphere_time(q, path);
            }
        }
    }

    fn view(c: Colloid) -> ColloidView {
        ColloidView {
            colloid: c,
            periodic: [true; 3],
            len: [100.0; 3],
            margin: 0.0,
        }
    }

    #[test]
    fn head_on_particles_meet_the_sphere_in_time_order() {
        // Two particles approach a free sphere at rest from −x and +x; the one from −x is closer and
        // hits first, the sphere recoils towards +x and meets the second one earlier than it would
        // at rest. Time order: the result is the sequence of two exact events.
        let mut c = Colloid::new(1.0, 1.0, ColloidMode::Free, [0.0; 3]).unwrap();
        c.velocity = [0.0; 3];
        let mut near = vec![
            NearParticle::new(0, [-1.05, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]),
            NearParticle::new(1, [1.5, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0; 3]),
        ];
        let out = stream_near_colloid(&mut near, &view(c), None, 1.0, 1.0);
        assert_eq!(out.events, 2);
        // Momentum and energy over the step.
        let m_s = c.mass;
        let p = near[0].v[0] + near[1].v[0] + m_s * out.colloid.velocity[0];
        assert!(p.abs() < 1e-13, "{p}");
        let e = 0.5 * (near[0].v[0].powi(2) + near[1].v[0].powi(2))
            + 0.5 * m_s * out.colloid.velocity[0].powi(2);
        assert!((e - 1.0).abs() < 1e-13, "{e}");
        // Nothing inside the sphere at the end.
        for q in &near {
            assert!(distance(q.p, out.colloid.position) >= 1.0 - 1e-12);
        }
    }

    fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*s >> 11) as f64) / (1u64 << 53) as f64
    }

    /// Regression (a constrained sphere in a fluid at rest drifted along −z at 3σ): the particles
    /// near the sphere were bounced one after the other in storage order (sorted by cell, so by z),
    /// each seeing the sphere's velocity after the earlier ones. In time order the outcome does not
    /// depend on the storage order at all.
    #[test]
    fn the_outcome_does_not_depend_on_the_storage_order() {
        for mode in [ColloidMode::Free, ColloidMode::Constrained] {
            let mut c = Colloid::new(1.5, 10.0, mode, [5.0, 5.0, 5.0]).unwrap();
            c.velocity = if mode == ColloidMode::Free {
                [0.1, -0.05, 0.08]
            } else {
                [0.0, 0.0, 0.08]
            };
            c.omega = [0.2, -0.1, 0.3];
            let mut s = 99u64;
            let mut near = Vec::new();
            while near.len() < 400 {
                let p = [0, 1, 2].map(|_| 5.0 + 4.0 * (lcg(&mut s) - 0.5));
                let d = [p[0] - 5.0, p[1] - 5.0, p[2] - 5.0];
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if r <= 1.5 || r > 1.8 {
                    continue;
                }
                let v = [0, 1, 2].map(|_| 3.0 * (lcg(&mut s) - 0.5));
                near.push(NearParticle::new(near.len(), p, v, [0.0; 3]));
            }
            let initial = near.clone();
            let mut reversed: Vec<NearParticle> = near.iter().rev().copied().collect();
            let a = stream_near_colloid(&mut near, &view(c), None, 0.1, 1.0);
            let b = stream_near_colloid(&mut reversed, &view(c), None, 0.1, 1.0);
            assert!(a.events > 20, "{} events", a.events);
            assert_eq!(a.events, b.events);
            assert_eq!(a.colloid, b.colloid, "{mode:?}: sphere");
            for q in &reversed {
                let r = &near[q.slot];
                assert_eq!((q.p, q.v), (r.p, r.v), "{mode:?}: particle {}", q.slot);
            }
            // Energy over the step (no wall, no drive): conserved to rounding.
            let energy = |parts: &[NearParticle], c: &Colloid| {
                let sq = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                let fluid: f64 = parts.iter().map(|q| 0.5 * sq(q.v)).sum();
                fluid + 0.5 * c.mass * sq(c.velocity) + 0.5 * c.inertia * sq(c.omega)
            };
            let e0 = energy(&initial, &c);
            let e1 = energy(&near, &a.colloid);
            assert!(
                (e1 - e0).abs() < 1e-12 * e0,
                "{mode:?}: energy {e0} -> {e1}"
            );
        }
    }

    /// The queue with bounds finds the same events as recomputing every particle after every
    /// sphere event, bit for bit: in a small periodic box (several images within reach), in the
    /// channel with a free sphere near the wall (centre events, wall events), with a drive and a
    /// force on the sphere (bent flights), with a margin of zero (the bounds made again at every
    /// sphere event) and a wide one (loose bounds), for every mode.
    #[test]
    fn the_queue_finds_the_same_events_as_recomputing_all() {
        let mut s = 7u64;
        let mut cases = 0;
        let mut rebased_events = 0;
        // Particles caught between a free sphere and the wall (the event budget runs out).
        let mut trapped = 0;
        for scene in 0..24 {
            let mode = [
                ColloidMode::Free,
                ColloidMode::Constrained,
                ColloidMode::Fixed,
            ][scene % 3];
            let in_channel = scene % 2 == 1;
            let margin = [0.0, 0.01, 0.5, 2.0][(scene / 6) % 4];
            let (radius, density) = if scene % 4 < 2 {
                (1.5, 0.3)
            } else {
                (2.5, 3.0)
            };
            let (wall, periodic, len, centre) = if in_channel {
                let w = Cylinder::new(5.0, 12.0, 1.0).unwrap();
                (
                    Some(w),
                    [false, false, true],
                    [0.0, 0.0, 12.0],
                    [1.6, 0.9, 6.0],
                )
            } else {
                (None, [true; 3], [6.0, 7.0, 5.5], [3.0, 3.5, 2.75])
            };
            let mut c = Colloid::new(radius, density, mode, centre).unwrap();
            let r = match mode {
                ColloidMode::Free => [0.6, -0.4, 0.3],
                ColloidMode::Constrained => [0.0, 0.0, 0.3],
                ColloidMode::Fixed => [0.0; 3],
            };
            c.velocity = r;
            c.omega = [0.4, -0.2, 0.7];
            c.force = [0.3, -0.2, 0.5].map(|f| f * c.mass);
            let view = ColloidView {
                colloid: c,
                periodic,
                len,
                margin,
            };
            let drive = [0.0, 0.0, [0.0, 0.05][scene % 2]];
            let mut near = Vec::new();
            while near.len() < 600 {
                // Within 1.5 of the surface on each axis, wrapped into the box (the small box's
                // periods are shorter than that cube, so several images are in reach).
                let p = [0, 1, 2].map(|k| {
                    let x = centre[k] + 2.0 * (radius + 1.5) * (lcg(&mut s) - 0.5);
                    if periodic[k] {
                        x.rem_euclid(len[k])
                    } else {
                        x
                    }
                });
                if view.offset(p, centre).iter().map(|x| x * x).sum::<f64>() <= radius * radius {
                    continue;
                }
                if wall.is_some_and(|w| w.is_outside(p)) {
                    continue;
                }
                let v = [0, 1, 2].map(|_| 8.0 * (lcg(&mut s) - 0.5));
                near.push(NearParticle::new(near.len(), p, v, drive));
            }
            let mut eager_near = near.clone();
            let (dt, m) = (1.0, 1.0);
            let lazy = stream_near_colloid(&mut near, &view, wall.as_ref(), dt, m);
            let mut eager_order = EagerOrder;
            let eager = stream_in_order(
                &mut eager_near,
                &view,
                wall.as_ref(),
                dt,
                m,
                &mut eager_order,
            );
            let label = format!("scene {scene} ({mode:?}, channel {in_channel}, margin {margin})");
            assert!(eager.events > 50, "{label}: {} events", eager.events);
            assert_eq!(lazy.events, eager.events, "{label}");
            assert_eq!(lazy.colloid, eager.colloid, "{label}");
            assert_eq!(lazy.impulse, eager.impulse, "{label}");
            assert_eq!(lazy.fluid_wall, eager.fluid_wall, "{label}");
            assert_eq!(lazy.sphere_wall, eager.sphere_wall, "{label}");
            for (a, b) in near.iter().zip(&eager_near) {
                assert_eq!((a.p, a.v), (b.p, b.v), "{label}: particle {}", a.slot);
            }
            cases += 1;
            trapped += usize::from(!eager.complete);
            if margin == 0.0 && mode != ColloidMode::Fixed {
                rebased_events += eager.events;
            }
        }
        assert_eq!(cases, 24);
        assert!(rebased_events > 0);
        assert!(trapped > 0);
    }

    #[test]
    fn the_centre_is_reflected_at_the_room_of_the_channel() {
        let wall = Cylinder::new(3.0, 4.0, 1.0).unwrap();
        let mut c = Colloid::new(1.0, 10.0, ColloidMode::Free, [1.9, 0.0, 2.0]).unwrap();
        c.velocity = [0.5, 0.0, 0.1];
        let v = ColloidView {
            colloid: c,
            periodic: [false, false, true],
            len: [0.0, 0.0, 4.0],
            margin: 0.0,
        };
        let out = stream_near_colloid(&mut [], &v, Some(&wall), 1.0, 1.0);
        // Hits r = 2 at t = 0.2 and comes back to 1.6 at t = 1.
        assert_eq!(out.events, 1);
        assert!((out.colloid.position[0] - 1.6).abs() < 1e-12);
        assert!((out.colloid.velocity[0] + 0.5).abs() < 1e-15);
        assert!((out.sphere_wall[0] - 2.0 * c.mass * 0.5).abs() < 1e-9);
        assert!((out.colloid.position[2] - 2.1).abs() < 1e-15);
    }

    #[test]
    fn disc_exit_roots() {
        let t = disc_exit_time([0.0; 3], [1.0, 0.0, 0.0], [0.0; 3], 2.0, 10.0).unwrap();
        assert!((t - 2.0).abs() < 1e-15);
        assert!(disc_exit_time([0.0; 3], [1.0, 0.0, 0.0], [0.0; 3], 2.0, 1.0).is_none());
        assert!(disc_exit_time([0.0; 3], [0.0; 3], [0.0; 3], 2.0, 10.0).is_none());
        let t = disc_exit_time([1.0, 0.0, 0.0], [0.0; 3], [2.0, 0.0, 0.0], 2.0, 10.0).unwrap();
        assert!((t - 1.0).abs() < 1e-12);
    }
}
