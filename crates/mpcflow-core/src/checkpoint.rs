//! The full state of a simulation as bytes, for exact restarts: scene, parameters, seed, step
//! counter, the particle arrays in their storage order, the colloid and the running records. With
//! counter-based random numbers nothing else is needed for a resumed run to continue bit for bit.
//!
//! Format (little-endian): the magic `MPCFLOW\0`, a format version (u32), the fields in a fixed
//! order, and an FNV-1a 64-bit checksum of everything before it. A truncated or corrupted file
//! is refused with a clear error, never half-loaded.

use crate::error::{Error, Result};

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
