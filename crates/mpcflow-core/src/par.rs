//! The parallel/serial switch: every parallel pass goes through [`for_each`], which runs the jobs
//! on rayon with the `parallel` feature and in order without it (the serial twin). Results never
//! depend on which one ran.

use crate::fluid::Particles;

/// Run `f` on every job, in parallel when the `parallel` feature is on.
pub fn for_each<T: Send>(jobs: Vec<T>, f: impl Fn(T) + Sync + Send) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        jobs.into_par_iter().for_each(f);
    }
    #[cfg(not(feature = "parallel"))]
    jobs.into_iter().for_each(f);
}

/// Map every job to a value, keeping the job order (deterministic reductions fold the result in
/// order).
pub fn map<T: Send, R: Send>(jobs: Vec<T>, f: impl Fn(T) -> R + Sync + Send) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        jobs.into_par_iter().map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    jobs.into_iter().map(f).collect()
}

/// [`map`] with a scratch state made by `init` and lent to every job of one thread's share (made
/// afresh for some shares: a job must leave the state as it found it, up to its contents' use).
pub fn map_init<T: Send, S, R: Send>(
    jobs: Vec<T>,
    init: impl Fn() -> S + Sync + Send,
    f: impl Fn(&mut S, T) -> R + Sync + Send,
) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        jobs.into_par_iter().map_init(init, f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        let mut state = init();
        jobs.into_iter().map(|t| f(&mut state, t)).collect()
    }
}

/// Number of worker threads the current pool offers.
pub fn threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    1
}

/// Shared read and write access to the velocity arrays for passes in which every slot belongs to
/// exactly one job (the collision: each particle is in one cell, each cell in one job).
#[derive(Clone, Copy)]
pub struct SharedVelocities {
    ptr: [*mut f64; 3],
    len: usize,
}

// SAFETY: used only for disjoint slots (see the callers' SAFETY notes).
unsafe impl Send for SharedVelocities {}
unsafe impl Sync for SharedVelocities {}

impl SharedVelocities {
    pub fn new(p: &mut Particles) -> Self {
        Self {
            ptr: [p.vx.as_mut_ptr(), p.vy.as_mut_ptr(), p.vz.as_mut_ptr()],
            len: p.len(),
        }
    }

    /// Velocity of slot `i`.
    ///
    /// # Safety
    /// No other thread may write slot `i` concurrently, and `i` is below the particle count.
    #[inline(always)]
    pub unsafe fn get(&self, i: usize) -> [f64; 3] {
        debug_assert!(i < self.len);
        [
            *self.ptr[0].add(i),
            *self.ptr[1].add(i),
            *self.ptr[2].add(i),
        ]
    }

    /// Set the velocity of slot `i`.
    ///
    /// # Safety
    /// No other thread may read or write slot `i` concurrently, and `i` is below the particle
    /// count.
    #[inline(always)]
    pub unsafe fn set(&self, i: usize, v: [f64; 3]) {
        debug_assert!(i < self.len);
        *self.ptr[0].add(i) = v[0];
        *self.ptr[1].add(i) = v[1];
        *self.ptr[2].add(i) = v[2];
    }
}
