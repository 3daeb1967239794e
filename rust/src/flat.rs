//! Flat state vectors: the complete state of a running controller as one `f64` vector
//! with an exact round trip ([`crate::adaptive::Controller::state`],
//! [`crate::estimate::Estimator::write_state`]). python-control's discrete-time
//! `NonlinearIOSystem` carries its state as such a vector (`lqgltr.AdaptiveController.to_control`).
//!
//! Reals are stored as they are; integers (counters, flags, the words of the probing
//! generator) as exactly representable floats — a `u64` as its two 32-bit halves — and
//! checked on the way back, so that a vector that did not come from
//! [`Writer`] is refused with a typed error instead of being misread.

use crate::{Error, Result};

/// Appends to a state vector.
pub(crate) struct Writer<'a>(pub(crate) &'a mut Vec<f64>);

impl Writer<'_> {
    pub(crate) fn real(&mut self, v: f64) {
        self.0.push(v);
    }

    pub(crate) fn reals(&mut self, v: &[f64]) {
        self.0.extend_from_slice(v);
    }

    /// A `u64` as its two 32-bit halves (high first).
    pub(crate) fn word(&mut self, v: u64) {
        self.0.push((v >> 32) as f64);
        self.0.push((v & 0xFFFF_FFFF) as f64);
    }

    pub(crate) fn flag(&mut self, v: bool) {
        self.0.push(if v { 1.0 } else { 0.0 });
    }
}

/// Reads a state vector back, checking every entry.
pub(crate) struct Reader<'a> {
    s: &'a [f64],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(s: &'a [f64]) -> Self {
        Reader { s, pos: 0 }
    }

    fn bad(&self, what: &str, v: f64) -> Error {
        Error::InvalidValue(format!("state entry {} ({what}) = {v} is not what a controller state holds", self.pos))
    }

    /// The next `n` entries, all finite.
    pub(crate) fn reals(&mut self, n: usize, what: &str) -> Result<&'a [f64]> {
        let end = self.pos + n;
        let v = self.s.get(self.pos..end).ok_or_else(|| Error::Shape(format!("the state vector ends inside {what}")))?;
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFinite(format!("state entry {} ({what}) is {}", self.pos + i, v[i])));
        }
        self.pos = end;
        Ok(v)
    }

    pub(crate) fn real(&mut self, what: &str) -> Result<f64> {
        Ok(self.reals(1, what)?[0])
    }

    pub(crate) fn word(&mut self, what: &str) -> Result<u64> {
        let v = self.reals(2, what)?;
        let half = |x: f64| x >= 0.0 && x <= u32::MAX as f64 && x.fract() == 0.0;
        if !(half(v[0]) && half(v[1])) {
            self.pos -= 2;
            return Err(self.bad(what, if half(v[0]) { v[1] } else { v[0] }));
        }
        Ok(((v[0] as u64) << 32) | v[1] as u64)
    }

    pub(crate) fn flag(&mut self, what: &str) -> Result<bool> {
        let v = self.real(what)?;
        if v == 0.0 || v == 1.0 {
            Ok(v == 1.0)
        } else {
            self.pos -= 1;
            Err(self.bad(what, v))
        }
    }

    /// A value that must equal `expected` (header entries: a state of another
    /// configuration is refused).
    pub(crate) fn expect(&mut self, expected: f64, what: &str) -> Result<()> {
        let v = self.real(what)?;
        if v != expected {
            return Err(Error::InvalidValue(format!(
                "the state vector is not one of this controller: {what} is {v}, expected {expected}"
            )));
        }
        Ok(())
    }

    /// Everything has been read.
    pub(crate) fn finish(&self) -> Result<()> {
        if self.pos != self.s.len() {
            return Err(Error::Shape(format!(
                "the state vector has {} entries, a state of this controller has {}",
                self.s.len(),
                self.pos
            )));
        }
        Ok(())
    }
}

/// FNV-1a of `bytes`, folded to 32 bits: a fingerprint small enough to be stored
/// exactly in one `f64`.
pub(crate) fn fingerprint(bytes: &[u8]) -> f64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    ((h >> 32) ^ (h & 0xFFFF_FFFF)) as f64
}
