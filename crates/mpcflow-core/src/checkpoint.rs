//! The full state of a simulation as bytes, for exact restarts: scene, parameters, seed, step
//! counter, the particle arrays in their storage order, the colloid and the running records. With
//! counter-based random numbers nothing else is needed for a resumed run to continue bit for bit.
//!
//! Format (little-endian): the magic `MPCFLOW\0`, a format version (u32), the fields in a fixed
//! order, and an FNV-1a 64-bit checksum of everything before it. A truncated or corrupted file
//! is refused with a clear error, never half-loaded.

use crate::colloid::{Colloid, ColloidMode};
use crate::error::{Error, Result};
use crate::fluid::Particles;
use crate::geometry::{Cylinder, PeriodicBox};
use crate::grid::Grid;
use crate::params::{CollisionRule, Params};
use crate::sim::{validate_drive, Simulation, WallUptake, MAX_PARTICLES};
use crate::stream::{BounceBack, Domain, Drive, Kolmogorov};

pub const MAGIC: &[u8; 8] = b"MPCFLOW\0";
/// 2: the colloid record counts `reach_misses`. 3: the random numbers are ARS-7 (format 2's runs
/// drew Philox4x32-10, so they cannot continue bit for bit with this mpcflow).
pub const FORMAT_VERSION: u32 = 3;

/// FNV-1a, 64 bit.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Append-only little-endian writer.
#[derive(Default)]
pub struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    pub fn new() -> Self {
        let mut w = Self { buf: Vec::new() };
        w.buf.extend_from_slice(MAGIC);
        w.u32(FORMAT_VERSION);
        w
    }
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }
    pub fn vec3(&mut self, v: [f64; 3]) {
        self.f64s(&v);
    }
    pub fn u32s(&mut self, v: &[u32]) {
        for &x in v {
            self.u32(x);
        }
    }
    /// Close with the checksum.
    pub fn finish(mut self) -> Vec<u8> {
        let h = fnv1a(&self.buf);
        self.u64(h);
        self.buf
    }
}

/// Reader over a checked buffer.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

fn corrupt(what: &str) -> Error {
    Error::InvalidState(format!("checkpoint: {what}"))
}

impl<'a> Reader<'a> {
    /// Check magic, version and checksum; position after the header.
    pub fn open(bytes: &'a [u8]) -> Result<Self> {
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..8] != MAGIC {
            return Err(corrupt(
                "not an mpcflow checkpoint (bad magic or too short)",
            ));
        }
        let body = &bytes[..bytes.len() - 8];
        let stored = u64::from_le_bytes(bytes[bytes.len() - 8..].try_into().expect("8 bytes"));
        if fnv1a(body) != stored {
            return Err(corrupt("checksum mismatch (truncated or corrupted file)"));
        }
        let mut r = Self { buf: body, pos: 8 };
        let version = r.u32()?;
        if version != FORMAT_VERSION {
            let why = if version < 3 {
                " (its run drew Philox4x32-10 random numbers, this mpcflow draws ARS-7: resume it \
                 with the mpcflow that wrote it)"
            } else {
                ""
            };
            return Err(corrupt(&format!(
                "format version {version}, this mpcflow reads {FORMAT_VERSION}{why}"
            )));
        }
        Ok(r)
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.pos + n > self.buf.len() {
            return Err(corrupt("unexpected end of data"));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    pub fn vec3(&mut self) -> Result<[f64; 3]> {
        Ok([self.f64()?, self.f64()?, self.f64()?])
    }
    pub fn f64s(&mut self, n: usize) -> Result<Vec<f64>> {
        let raw = self.take(n.checked_mul(8).ok_or_else(|| corrupt("size overflow"))?)?;
        Ok(raw
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }
    pub fn u32s(&mut self, n: usize) -> Result<Vec<u32>> {
        let raw = self.take(n.checked_mul(4).ok_or_else(|| corrupt("size overflow"))?)?;
        Ok(raw
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }
    pub fn done(&self) -> Result<()> {
        if self.pos != self.buf.len() {
            return Err(corrupt("trailing data"));
        }
        Ok(())
    }
}

// The format of a whole simulation, field by field: the one place it is written down.
impl Simulation {
    /// The whole state as bytes (see `checkpoint`); timings and the thread pool are not
    /// part of the state.
    pub fn to_checkpoint(&self) -> Vec<u8> {
        let mut w = Writer::new();
        let p = &self.params;
        w.f64s(&[p.lc, p.n, p.dt, p.m, p.kbt]);
        w.u8(match self.rule {
            CollisionRule::AtPlusA => 0,
            CollisionRule::AtMinusA => 1,
        });
        match self.domain {
            Domain::Box(b) => {
                w.u8(0);
                w.vec3(b.len);
            }
            Domain::Channel { wall, bounce } => {
                w.u8(1);
                w.f64(wall.radius);
                w.f64(wall.length);
                w.u8(match bounce {
                    BounceBack::Exact => 0,
                    BounceBack::Halves => 1,
                });
            }
        }
        w.u8(self.ghosts as u8);
        w.vec3(self.drive.body_force);
        match self.drive.kolmogorov {
            None => w.u8(0),
            Some(k) => {
                w.u8(1);
                w.f64(k.amplitude);
                w.f64(k.wavenumber);
            }
        }
        w.u64(self.seed);
        w.u64(self.step);
        let n = self.parts.len();
        w.u64(n as u64);
        for a in [
            &self.parts.x,
            &self.parts.y,
            &self.parts.z,
            &self.parts.vx,
            &self.parts.vy,
            &self.parts.vz,
        ] {
            w.f64s(a);
        }
        w.u32s(&self.parts.id);
        let u = &self.uptake;
        w.vec3(u.bounce);
        w.vec3(u.ghosts);
        w.u64(u.steps);
        match &self.colloid {
            None => w.u8(0),
            Some(c) => {
                w.u8(1);
                w.f64(c.radius);
                w.f64(c.mass);
                w.f64(c.inertia);
                w.u8(match c.mode {
                    ColloidMode::Free => 0,
                    ColloidMode::Constrained => 1,
                    ColloidMode::Fixed => 2,
                });
                for v in [c.position, c.velocity, c.omega, c.force] {
                    w.vec3(v);
                }
                let r = &self.colloid_record;
                for v in [
                    r.stream_momentum,
                    r.collide_momentum,
                    r.angular,
                    r.constraint_momentum,
                    r.constraint_angular,
                    r.displacement,
                    r.wall_contact,
                ] {
                    w.vec3(v);
                }
                w.f64(r.radial);
                w.f64(r.azimuthal);
                w.u64(r.reach_misses);
                w.u64(r.steps);
            }
        }
        w.finish()
    }

    /// Rebuild a simulation from [`Simulation::to_checkpoint`] bytes; it continues bit for bit.
    pub fn from_checkpoint(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader::open(bytes)?;
        let params = Params::new(r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?)?;
        let rule = match r.u8()? {
            0 => CollisionRule::AtPlusA,
            1 => CollisionRule::AtMinusA,
            k => return Err(Error::InvalidState(format!("checkpoint: unknown rule {k}"))),
        };
        let (domain, grid) = match r.u8()? {
            0 => {
                let b = PeriodicBox::new(r.vec3()?, params.lc)?;
                (Domain::Box(b), Grid::new(params.lc, b.cells(params.lc)))
            }
            1 => {
                let (radius, length) = (r.f64()?, r.f64()?);
                let wall = Cylinder::new(radius, length, params.lc)?;
                let bounce = match r.u8()? {
                    0 => BounceBack::Exact,
                    1 => BounceBack::Halves,
                    k => {
                        return Err(Error::InvalidState(format!(
                            "checkpoint: unknown bounce rule {k}"
                        )))
                    }
                };
                (
                    Domain::Channel { wall, bounce },
                    Grid::channel(params.lc, radius, length),
                )
            }
            k => {
                return Err(Error::InvalidState(format!(
                    "checkpoint: unknown domain {k}"
                )))
            }
        };
        let ghosts = r.u8()? != 0;
        let body_force = r.vec3()?;
        let kolmogorov = match r.u8()? {
            0 => None,
            _ => Some(Kolmogorov {
                amplitude: r.f64()?,
                wavenumber: r.f64()?,
            }),
        };
        let drive = Drive {
            body_force,
            kolmogorov,
        };
        validate_drive(&drive)?;
        let seed = r.u64()?;
        let step = r.u64()?;
        let n = r.u64()? as usize;
        if n > MAX_PARTICLES {
            return Err(Error::InvalidState(format!(
                "checkpoint: particle count {n} too large"
            )));
        }
        let mut parts = Particles {
            x: r.f64s(n)?,
            y: r.f64s(n)?,
            z: r.f64s(n)?,
            vx: r.f64s(n)?,
            vy: r.f64s(n)?,
            vz: r.f64s(n)?,
            id: Vec::new(),
        };
        parts.id = r.u32s(n)?;
        let mut seen = vec![false; n];
        for &i in &parts.id {
            if (i as usize) >= n || std::mem::replace(&mut seen[i as usize], true) {
                return Err(Error::InvalidState(
                    "checkpoint: particle ids are not a permutation".into(),
                ));
            }
        }
        let uptake = WallUptake {
            bounce: r.vec3()?,
            ghosts: r.vec3()?,
            steps: r.u64()?,
        };
        let mut sim = Self::assemble(params, rule, domain, ghosts, grid, drive, seed, parts);
        sim.step = step;
        sim.uptake = uptake;
        if r.u8()? != 0 {
            let (radius, mass, inertia) = (r.f64()?, r.f64()?, r.f64()?);
            let mode = match r.u8()? {
                0 => ColloidMode::Free,
                1 => ColloidMode::Constrained,
                2 => ColloidMode::Fixed,
                k => {
                    return Err(Error::InvalidState(format!(
                        "checkpoint: unknown colloid mode {k}"
                    )))
                }
            };
            let (position, velocity, omega, force) = (r.vec3()?, r.vec3()?, r.vec3()?, r.vec3()?);
            sim.colloid = Some(Colloid {
                radius,
                mass,
                inertia,
                mode,
                position,
                velocity,
                omega,
                force,
            });
            let rec = &mut sim.colloid_record;
            rec.stream_momentum = r.vec3()?;
            rec.collide_momentum = r.vec3()?;
            rec.angular = r.vec3()?;
            rec.constraint_momentum = r.vec3()?;
            rec.constraint_angular = r.vec3()?;
            rec.displacement = r.vec3()?;
            rec.wall_contact = r.vec3()?;
            rec.radial = r.f64()?;
            rec.azimuthal = r.f64()?;
            rec.reach_misses = r.u64()?;
            rec.steps = r.u64()?;
        }
        r.done()?;
        Ok(sim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint of the Philox era (format 2) is refused, and the message says why; the
    /// current format opens.
    #[test]
    fn checkpoints_of_the_philox_era_are_refused_with_the_reason() {
        let mut w = Writer::new();
        w.u64(42);
        let current = w.finish();
        assert!(Reader::open(&current).is_ok());
        let mut old = Vec::from(&MAGIC[..]);
        old.extend_from_slice(&2u32.to_le_bytes());
        old.extend_from_slice(&42u64.to_le_bytes());
        let h = fnv1a(&old);
        old.extend_from_slice(&h.to_le_bytes());
        let msg = match Reader::open(&old) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("a format-2 checkpoint was opened"),
        };
        assert!(
            msg.contains("format version 2") && msg.contains("Philox"),
            "{msg}"
        );
    }
}
