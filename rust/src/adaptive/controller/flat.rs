//! The controller's complete state as one flat vector ([`crate::flat`]), so that a
//! state can be taken out, stored in a numeric state vector (python-control's
//! `NonlinearIOSystem`, `lqgltr.AdaptiveController.to_control`) and put back with the
//! controller continuing exactly — bit for bit — as if it had never left.
//!
//! Layout: a header (format version, order, number of parameters, a fingerprint of
//! the configuration), the sample count and last input, the design flags, the
//! safeguard counts, the probing generator, the filter / compensator state, the
//! current design (model and gains, the estimated offset), the Riccati warm starts,
//! the fixed and last finite estimates, then the estimator's own block
//! ([`crate::estimate::Estimator::write_state`]). Scratch (the candidate design,
//! workspaces) is not state: every sample rewrites it before reading it.

use super::{Controller, Safeguards};
use crate::flat::{fingerprint, Reader, Writer};
use crate::rng::Rng;
use crate::{Error, Result};

/// Version of the layout (the first entry).
const FORMAT: f64 = 1.0;

impl Safeguards {
    fn counts_mut(&mut self) -> [&mut u64; 7] {
        [
            &mut self.small_hg,
            &mut self.riccati_failed,
            &mut self.nonfinite_estimate,
            &mut self.unstable_zero,
            &mut self.saturated,
            &mut self.nonfinite_control,
            &mut self.unstable_loop,
        ]
    }
}

impl Controller {
    /// The configuration's fingerprint (its every value, exactly): a state is only
    /// accepted by a controller of the same configuration.
    fn config_fingerprint(&self) -> f64 {
        fingerprint(format!("{:?}", self.cfg).as_bytes())
    }

    /// Length of [`Controller::state`].
    pub fn state_len(&self) -> usize {
        let (n, np) = (self.n, self.cfg.n_params());
        4 + 2 + 1 + 2 + 7 * 2 + (8 + 2) + n + (7 * n + n * n + 1) + 2 * (n * n + 1) + 2 * np + self.est.state_len()
    }

    /// The complete state: everything the next samples depend on, as one vector of
    /// [`Controller::state_len`] finite floats (module docs for the layout).
    pub fn state(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.state_len());
        let mut w = Writer(&mut out);
        w.real(FORMAT);
        w.real(self.n as f64);
        w.real(self.cfg.n_params() as f64);
        w.real(self.config_fingerprint());
        w.word(self.t);
        w.real(self.u_prev);
        w.flag(self.have_design);
        w.flag(self.tracking);
        let mut sg = self.safeguards;
        for c in sg.counts_mut() {
            w.word(*c);
        }
        let (words, spare) = self.probe.state();
        for v in words {
            w.word(v);
        }
        w.flag(spare.is_some());
        w.real(spare.unwrap_or(0.0));
        w.reals(self.x.as_slice());
        let d = &self.design;
        for v in [&d.fcol, &d.g, &d.kp, &d.l, &d.gam, &d.kc, &d.kf] {
            w.reals(v.as_slice());
        }
        w.reals(d.phi.as_slice());
        w.real(d.dhat);
        for warm in [&self.warm_ctrl, &self.warm_filt] {
            w.reals(&warm.x);
            w.flag(warm.valid);
        }
        w.reals(&self.theta_fixed);
        w.reals(&self.last_finite_theta);
        self.est.write_state(&mut out);
        debug_assert_eq!(out.len(), self.state_len());
        out
    }

    /// Continue from `state` ([`Controller::state`] of a controller of the same
    /// configuration). `Shape` for the wrong length; `InvalidValue` for a state of
    /// another configuration or an entry no state can hold (a non-integer counter, a
    /// non-positive covariance factor, …); `NonFinite` for NaN or infinity. On error
    /// the controller is left as it was. A pending fault injection is dropped.
    pub fn set_state(&mut self, state: &[f64]) -> Result<()> {
        if state.len() != self.state_len() {
            return Err(Error::Shape(format!(
                "the state vector has {} entries, a state of this controller has {}",
                state.len(),
                self.state_len()
            )));
        }
        let mut c = self.clone();
        let mut r = Reader::new(state);
        r.expect(FORMAT, "the format version")?;
        r.expect(c.n as f64, "the model order")?;
        r.expect(c.cfg.n_params() as f64, "the number of parameters")?;
        r.expect(c.config_fingerprint(), "the configuration's fingerprint")?;
        c.t = r.word("t")?;
        c.u_prev = r.real("u_prev")?;
        c.have_design = r.flag("has_design")?;
        c.tracking = r.flag("tracking")?;
        for cnt in c.safeguards.counts_mut() {
            *cnt = r.word("a safeguard count")?;
        }
        let mut words = [0u64; 4];
        for v in &mut words {
            *v = r.word("the probing generator")?;
        }
        let has_spare = r.flag("the probing generator")?;
        let spare = r.real("the probing generator")?;
        c.probe = Rng::from_state(words, has_spare.then_some(spare))
            .ok_or_else(|| Error::InvalidValue("the probing generator's state is all zero".into()))?;
        let n = c.n;
        c.x.copy_from_slice(r.reals(n, "the filter state")?);
        let d = &mut c.design;
        for v in [&mut d.fcol, &mut d.g, &mut d.kp, &mut d.l, &mut d.gam, &mut d.kc, &mut d.kf] {
            v.copy_from_slice(r.reals(n, "the design")?);
        }
        d.phi.copy_from_slice(r.reals(n * n, "the design")?);
        d.dhat = r.real("the design")?;
        for warm in [&mut c.warm_ctrl, &mut c.warm_filt] {
            warm.x.copy_from_slice(r.reals(n * n, "a Riccati warm start")?);
            warm.valid = r.flag("a Riccati warm start")?;
        }
        let np = c.cfg.n_params();
        c.theta_fixed.copy_from_slice(r.reals(np, "the fixed estimate")?);
        c.last_finite_theta.copy_from_slice(r.reals(np, "the last finite estimate")?);
        c.est.read_state(&mut r)?;
        r.finish()?;
        c.injected = None;
        *self = c;
        Ok(())
    }
}
