//! The estimator's complete state as a flat vector ([`crate::flat`]): `θ̂`, the U-D
//! factors of `P`, the past data, the RPEM gradient history, the carried `tr P` and
//! the counters. What is not here is fixed by the configuration (orders, method, form,
//! forgetting) or is scratch that every update rewrites before reading.

use super::Estimator;
use crate::flat::{Reader, Writer};
use crate::{Error, Result};

impl Estimator {
    /// Length of [`Estimator::write_state`]'s output.
    pub fn state_len(&self) -> usize {
        let (d, nc) = (self.d, self.nc);
        d + self.u.len() + d + d + nc * d + nc + 1 + 2 + 2 + 2 + 2 + 1
    }

    /// Append the state to `out`: `θ̂`, `U` (packed), `D`, the past data, the RPEM
    /// gradients, `ĉ` (shift), `tr P`, the trace resynchronisation counter, the skipped,
    /// overflowed and projected counts, `max_trace`.
    pub fn write_state(&self, out: &mut Vec<f64>) {
        let mut w = Writer(out);
        w.reals(&self.theta);
        w.reals(&self.u);
        w.reals(&self.dg);
        w.reals(&self.hist);
        w.reals(&self.psih);
        w.reals(&self.c_shift);
        w.real(self.trace);
        w.word(u64::from(self.n_since_trace));
        w.word(self.skipped);
        w.word(self.overflowed);
        w.word(self.projected);
        w.real(self.max_trace);
    }

    /// Read back what [`Estimator::write_state`] wrote for an estimator of the same
    /// orders; refused (and the estimator left as it was) if an entry cannot be part of
    /// a state: `D ≤ 0`, a non-finite value, a counter that is not an integer, the
    /// offset's constant regressor not 1.
    pub(crate) fn read_state(&mut self, r: &mut Reader<'_>) -> Result<()> {
        let (d, nc) = (self.d, self.nc);
        let theta = r.reals(d, "estimator theta")?;
        let u = r.reals(self.u.len(), "estimator U factor")?;
        let dg = r.reals(d, "estimator D factor")?;
        if dg.iter().any(|v| !(*v > 0.0)) {
            return Err(Error::InvalidValue("the estimator's D factor must be positive".into()));
        }
        let hist = r.reals(d, "estimator data history")?;
        if self.off > 0 && hist[d - 1] != 1.0 {
            return Err(Error::InvalidValue("the offset term's regressor must be 1".into()));
        }
        let psih = r.reals(nc * d, "estimator gradient history")?;
        let c_shift = r.reals(nc, "estimator C")?;
        let trace = r.real("estimator trace")?;
        let since = r.word("estimator trace counter")?;
        let since = u32::try_from(since).map_err(|_| Error::InvalidValue("trace counter out of range".into()))?;
        let skipped = r.word("estimator skipped count")?;
        let overflowed = r.word("estimator overflowed count")?;
        let projected = r.word("estimator projected count")?;
        let max_trace = r.real("estimator max_trace")?;
        if !(max_trace > 0.0 && trace >= 0.0) {
            return Err(Error::InvalidValue("the estimator's trace and its bound must be positive".into()));
        }
        self.theta.copy_from_slice(theta);
        self.theta_old.copy_from_slice(theta);
        self.u.copy_from_slice(u);
        self.dg.copy_from_slice(dg);
        self.hist.copy_from_slice(hist);
        self.psih.copy_from_slice(psih);
        self.c_shift.copy_from_slice(c_shift);
        self.trace = trace;
        self.n_since_trace = since;
        self.skipped = skipped;
        self.overflowed = overflowed;
        self.projected = projected;
        self.max_trace = max_trace;
        self.set_trace_thr();
        Ok(())
    }
}
