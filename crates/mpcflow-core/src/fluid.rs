//! Fluid particle storage: structure of arrays in f64, plus a persistent particle id.
//!
//! The arrays are reordered by cell every few steps (see [`crate::grid`]); `id` follows each particle so
//! that the initial draws (keyed on the id) and the user's view (rows ordered by id) do not depend
//! on the storage order. (The collision's thermal draws are keyed on the slot in the step's sort
//! order, which the storage order does fix: see [`crate::collide`].)

/// Positions, velocities and ids of the fluid particles, one array per component.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Particles {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vz: Vec<f64>,
    pub id: Vec<u32>,
}

impl Particles {
    pub fn with_len(n: usize) -> Self {
        Self {
            x: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            vz: vec![0.0; n],
            id: (0..n as u32).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The storage slot of every particle id (inverse of `id`).
    pub fn slot_of_id(&self) -> Vec<usize> {
        let mut slot = vec![0usize; self.len()];
        for (s, &i) in self.id.iter().enumerate() {
            slot[i as usize] = s;
        }
        slot
    }

    /// Bytes of particle state per particle (for memory reports).
    pub const BYTES_PER_PARTICLE: usize = 6 * 8 + 4;
}
