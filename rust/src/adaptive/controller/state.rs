//! The controller as a stored state ([`crate::state`]): its complete state as one flat
//! vector ([`Stateful::state`]), so that a state can be taken out, stored in a numeric
//! state vector (python-control's `NonlinearIOSystem`, `lqgltr.AdaptiveController.to_control`)
//! and put back with the controller continuing exactly — bit for bit — as if it had
//! never left; and as the pickling blob ([`crate::state::save`]). Both come from the
//! `serde` derive of [`Controller`]; here is what a restored state must fit and hold.

use super::Controller;
use crate::state::{check_finite, Kind, Stateful};
use crate::Result;

impl Stateful for Controller {
    const KIND: Kind = Kind::Controller;

    /// The event log is the controller's history, not its state: it stays (with its
    /// mode, so that the C controller's stays off).
    fn keep_across_restore(&mut self, restored: &mut Self) {
        *restored.events_mut() = self.take_events();
    }

    /// Another configuration; or dimensions or a control law that are not those of this
    /// configuration's controller.
    fn misfit(&self, r: &Self) -> Option<String> {
        if r.cfg != self.cfg {
            return Some("it belongs to another loop configuration".into());
        }
        let dims = |c: &Controller| {
            (c.p, c.n, c.nn, c.law, c.design.p, c.design.nn, c.candidate.p, c.candidate.nn, c.tests.loop1.size())
        };
        // the buffers of a dead time, whose lengths the configuration's delay fixes
        let delay_buffers = |c: &Controller| (c.u_line.len(), c.theta_pad.len(), c.g_free.len(), c.h_delay.len());
        if dims(r) != dims(self) || delay_buffers(r) != delay_buffers(self) {
            return Some("its dimensions do not fit the configuration it was restored with".into());
        }
        self.est.misfit(&r.est)
    }

    /// The filter state, the current design, the valid warm starts, the fixed and last
    /// finite estimates and the last input finite; the probing generator a state of a
    /// seeded one; the estimator's checks.
    fn check_values(&self) -> Result<()> {
        let d = &self.design;
        let values: [(&str, &[f64]); 14] = [
            ("filter state", &self.x),
            ("design", &d.fcol),
            ("design", &d.g),
            ("design", &d.kp),
            ("design", &d.linv),
            ("design", &d.l),
            ("design", &d.phi),
            ("design", &d.gam),
            ("design", &d.kc),
            ("design", &d.kf),
            ("design", &d.dhat),
            ("design", &d.b1inv),
            ("fixed estimate", &self.theta_fixed),
            ("last finite estimate", &self.last_finite_theta),
        ];
        for (what, v) in values {
            check_finite(what, v)?;
        }
        check_finite("last input", &self.u_prev)?;
        check_finite("delayed inputs", &self.u_line)?;
        for w in [&self.warm_ctrl, &self.warm_filt] {
            check_finite("warm start", if w.valid { w.x.as_slice() } else { &[] })?;
        }
        self.probe.check_state()?;
        self.est.check_values()
    }
}

