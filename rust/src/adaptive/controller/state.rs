//! The controller as a stored state ([`crate::state`]): its complete state as one flat
//! vector ([`Stateful::state`]), so that a state can be taken out, stored in a numeric
//! state vector (python-control's `NonlinearIOSystem`, `lqgltr.AdaptiveController.to_control`)
//! and put back with the controller continuing exactly — bit for bit — as if it had
//! never left; and as the pickling blob ([`state::save`]). Both come from the `serde`
//! derive of [`Controller`]; here is what a restored state must fit and hold.

use super::Controller;
use crate::state::{check_finite, Kind, Stateful};
use crate::Result;

impl Stateful for Controller {
    const KIND: Kind = Kind::Controller;

    /// Another configuration; or sizes, control law or workspaces that are not those of
    /// this configuration's controller.
    fn misfit(&self, r: &Self) -> Option<String> {
        if r.cfg != self.cfg {
            return Some("it belongs to another loop configuration".into());
        }
        if (r.n, r.law, r.loop_ws.size()) != (self.n, self.law, self.loop_ws.size()) {
            return Some("its dimensions do not fit the configuration it was restored with".into());
        }
        self.est.misfit(&r.est)
    }

    /// The filter state, the current design, the Riccati warm starts, the fixed and
    /// last finite estimates and the last input finite; the probing generator a state of
    /// a seeded one; the estimator's checks ([`crate::estimate::Estimator`]).
    fn check_values(&self) -> Result<()> {
        let d = &self.design;
        let values: [(&str, &[f64]); 15] = [
            ("filter state", self.x.as_slice()),
            ("design", d.fcol.as_slice()),
            ("design", d.g.as_slice()),
            ("design", d.kp.as_slice()),
            ("design", d.l.as_slice()),
            ("design", d.phi.as_slice()),
            ("design", d.gam.as_slice()),
            ("design", d.kc.as_slice()),
            ("design", d.kf.as_slice()),
            ("control warm start", &self.warm_ctrl.x),
            ("filter warm start", &self.warm_filt.x),
            ("fixed estimate", &self.theta_fixed),
            ("last finite estimate", &self.last_finite_theta),
            ("design", &[d.dhat]),
            ("last input", &[self.u_prev]),
        ];
        for (what, v) in values {
            check_finite(what, v)?;
        }
        self.probe.check_state()?;
        self.est.check_values()
    }
}
