//! The adaptive controller: estimator + certainty-equivalence redesign + filter (or
//! compensator) + control law, one sample at a time (`docs/conventions.md`, "The
//! adaptive loop (section 6): one sample").

use nalgebra::{DMatrix, DVector};

use super::config::{Config, ControlLaw, Formulation};
use super::design::{self, by_order, Design, LoopWorkspace, Warm, ZeroWorkspace};
use super::safeguard::{self, Redesign};
use crate::estimate::{Estimator, Orders};
use crate::poly;
use crate::rng::Rng;
use crate::{Error, Result};

mod state;

/// Counts of every safeguard that acted (see the module docs of [`crate::adaptive`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Safeguards {
    pub small_hg: u64,
    pub riccati_failed: u64,
    pub nonfinite_estimate: u64,
    pub unstable_zero: u64,
    pub saturated: u64,
    pub nonfinite_control: u64,
    pub unstable_loop: u64,
}

impl Safeguards {
    pub fn add(&mut self, o: &Safeguards) {
        self.unstable_loop += o.unstable_loop;
        self.small_hg += o.small_hg;
        self.riccati_failed += o.riccati_failed;
        self.nonfinite_estimate += o.nonfinite_estimate;
        self.unstable_zero += o.unstable_zero;
        self.saturated += o.saturated;
        self.nonfinite_control += o.nonfinite_control;
    }
}

/// The control saturation `|u| ≤ u_max` (`None`: none): the clipped value, and whether
/// it was clipped. The one saturation of the loop and of the hybrid simulation.
#[inline]
pub fn saturate(u: f64, u_max: Option<f64>) -> (f64, bool) {
    match u_max {
        Some(m) if u.abs() > m => (u.clamp(-m, m), true),
        _ => (u, false),
    }
}

/// How the current design runs (fixed by the formulation at construction).
#[derive(Clone, Copy, Debug, PartialEq)]
#[derive(serde::Serialize, serde::Deserialize)]
enum Law {
    /// Shift / delta: the Kalman filter in `m = F x̂[t|t]` form and `u = L m`
    /// (`delta_ts` as [`Formulation::delta_ts`]).
    Filter { delta_ts: Option<f64> },
    /// Shift / delta, the predictor-based law (16): `m = F x̂[t|t-1]`, `u = L m`, then
    /// `x̂[t+1|t] = m + g u + kp ỹ` (3), (22).
    Predictor { delta_ts: Option<f64> },
    /// Continuous: the ZOH of the compensator (31); `u[t] = Kc x̂[t+1]` when the output
    /// is read after the update.
    Compensator { reads_after_update: bool },
}

/// The gains of the current continuous design, as [`Controller::continuous_gains`]
/// returns them: the delta model `A` (first column `fcol`), `B = g`, and the
/// compensator (31) gains `Kc` (33) and `Kf` (36).
#[derive(Clone, Copy, Debug)]
pub struct ContinuousGains<'a> {
    pub fcol: &'a DVector<f64>,
    pub g: &'a DVector<f64>,
    pub kc: &'a DVector<f64>,
    pub kf: &'a DVector<f64>,
}

/// The adaptive controller: estimator + redesign + filter + control law.
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Controller {
    cfg: Config,
    n: usize,
    law: Law,
    est: Estimator,
    theta_fixed: Vec<f64>,
    last_finite_theta: Vec<f64>,
    #[serde(with = "crate::state::dmat")]
    p0: DMatrix<f64>,
    /// Current and candidate designs, boxed so that accepting a design swaps two pointers.
    design: Box<Design>,
    candidate: Box<Design>,
    have_design: bool,
    /// Filter state: `x̂[t|t-1]` (shift/delta) or the compensator state (continuous).
    #[serde(with = "crate::state::dvec")]
    x: DVector<f64>,
    #[serde(with = "crate::state::dvec")]
    m: DVector<f64>,
    /// Warm starts for the Riccati solves (control, filter).
    warm_ctrl: Warm,
    warm_filt: Warm,
    /// θ̂ of the current redesign.
    theta_buf: Vec<f64>,
    /// Workspaces of the zero test and of the sampled-loop stability test.
    zero_ws: ZeroWorkspace,
    loop_ws: LoopWorkspace,
    /// `C_δ` coefficients of `C(q) = qⁿ` (ARX), see `redesign`.
    cdelta_arx: Vec<f64>,
    /// A pending fault injection ([`Controller::inject_theta`]): a test hook, not state —
    /// a stored state drops it (its flat vector keeps one length for the whole run).
    #[serde(skip)]
    injected: Option<Vec<f64>>,
    /// Set-point mode (`docs/tracking.md`): on with the offset term, or from the first
    /// [`Controller::step_reference`]; designs then need `|B̂(1)| ≥ hg_min`.
    tracking: bool,
    /// The model's steady state `x_ss` for the current set point (scratch).
    #[serde(with = "crate::state::dvec")]
    xss: DVector<f64>,
    u_prev: f64,
    t: u64,
    probe: Rng,
    pub safeguards: Safeguards,
}

impl Controller {
    /// A controller at rest. `probe_seed` seeds the warm-up probing input.
    pub fn new(cfg: Config, probe_seed: u64) -> Result<Self> {
        cfg.validate()?;
        let n = cfg.order;
        let np = cfg.n_params();
        let law = match (cfg.form, cfg.controller) {
            (Formulation::Shift | Formulation::Delta, ControlLaw::Filter) => Law::Filter { delta_ts: cfg.form.delta_ts(cfg.ts) },
            (Formulation::Shift | Formulation::Delta, ControlLaw::Predictor) => {
                Law::Predictor { delta_ts: cfg.form.delta_ts(cfg.ts) }
            }
            (Formulation::Continuous, _) => Law::Compensator { reads_after_update: cfg.continuous_impl.reads_after_update() },
        };
        let theta0 = cfg.theta0.clone().unwrap_or_else(|| vec![0.0; np]);
        let p0 = DMatrix::identity(np, np) * cfg.p0;
        let orders = Orders::siso(n, n, cfg.nc).with_offset(cfg.offset);
        let est = Estimator::new(orders, cfg.method, cfg.form.estimator_form(cfg.ts), cfg.forgetting, &p0, &theta0)?;
        Ok(Controller {
            n,
            law,
            est,
            theta_fixed: theta0.clone(),
            last_finite_theta: theta0,
            p0,
            design: Box::new(Design::zeros(n)),
            candidate: Box::new(Design::zeros(n)),
            have_design: false,
            x: DVector::zeros(n),
            m: DVector::zeros(n),
            warm_ctrl: Warm::new(n),
            warm_filt: Warm::new(n),
            theta_buf: vec![0.0; np],
            zero_ws: ZeroWorkspace::new(n),
            loop_ws: LoopWorkspace::new(2 * n),
            cdelta_arx: poly::shift_to_delta(&vec![0.0; n], &[], &[], cfg.ts).0,
            injected: None,
            tracking: cfg.offset,
            xss: DVector::zeros(n),
            u_prev: 0.0,
            t: 0,
            probe: Rng::new(probe_seed ^ crate::rng::PROBE_SEED_XOR),
            safeguards: Safeguards::default(),
            cfg,
        })
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Current estimate in the estimator's parametrisation.
    pub fn theta(&self) -> &[f64] {
        if self.cfg.estimate {
            self.est.theta()
        } else {
            &self.theta_fixed
        }
    }

    fn check_len(&self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.cfg.n_params() {
            return Err(Error::Shape(format!(
                "theta has {} entries, expected {} (2*order + nc + offset)",
                theta.len(),
                self.cfg.n_params()
            )));
        }
        Ok(())
    }

    /// Replace the current estimate (to start from a known model). `Shape` for the
    /// wrong length, `NonFinite` for NaN/infinity.
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        self.check_len(theta)?;
        if self.cfg.estimate {
            self.est.set_theta(theta)?;
        } else {
            if theta.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite("theta contains NaN or infinity".into()));
            }
            self.theta_fixed.copy_from_slice(theta);
        }
        Ok(())
    }

    /// Fault injection: the next redesign sees `theta` instead of the estimator's θ̂
    /// (no validation — NaN is allowed, which is the point). Used to test the safeguards.
    pub fn inject_theta(&mut self, theta: &[f64]) -> Result<()> {
        self.check_len(theta)?;
        self.injected = Some(theta.to_vec());
        Ok(())
    }

    /// `true` once a design has been accepted.
    pub fn has_design(&self) -> bool {
        self.have_design
    }

    /// The current control gain as a row acting on the filter state: `Kc` of (12)/(24)
    /// or the LQ gain for shift/delta (`Kc = L F`), `Kc` of (33) for continuous.
    pub fn control_gain(&self) -> Vec<f64> {
        match self.law {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => self.design.filter_control_gain(delta_ts),
            Law::Compensator { .. } => self.design.kc.iter().copied().collect(),
        }
    }

    /// Predictor gain of the current design (`kp`, or `kpδ` in delta form), or the
    /// continuous filter gain `Kf` (36).
    pub fn filter_gain(&self) -> Vec<f64> {
        match self.law {
            Law::Filter { .. } | Law::Predictor { .. } => self.design.kp.iter().copied().collect(),
            Law::Compensator { .. } => self.design.kf.iter().copied().collect(),
        }
    }

    /// The gains of the current continuous design (`None` before the first design, and
    /// for the shift and delta formulations).
    pub fn continuous_gains(&self) -> Option<ContinuousGains<'_>> {
        match self.law {
            Law::Compensator { .. } if self.have_design => {
                let d = &self.design;
                Some(ContinuousGains { fcol: &d.fcol, g: &d.g, kc: &d.kc, kf: &d.kf })
            }
            _ => None,
        }
    }

    /// Build the candidate design from `θ̂`; `true` when it replaces the current one (the
    /// policy of [`safeguard`]). Allocation-free for ARX models (the per-sample hot path)
    /// but for the continuous fallback.
    #[inline(always)]
    fn redesign(&mut self) -> bool {
        safeguard::decide(self).replaces()
    }

    /// Steps 2-3 of the loop (`docs/conventions.md`): the estimator update with the
    /// regressor of data before `t` (the input recorded last is `u[t-1]`), then the
    /// certainty-equivalence redesign. Returns the probing input `u[t]` while the
    /// warm-up lasts (`None` after it).
    pub fn update_design(&mut self, y: f64) -> Option<f64> {
        self.t += 1;
        if self.cfg.estimate {
            self.est.update(y, self.u_prev);
        }
        if self.redesign() {
            std::mem::swap(&mut self.design, &mut self.candidate);
            self.have_design = true;
        }
        ((self.t as usize) <= self.cfg.warmup).then(|| self.cfg.excitation * self.probe.normal())
    }

    /// Record the input `u[t]` applied to the plant: the next sample's regressor uses it
    /// as `u[t-1]`. [`Controller::step`] does this itself.
    #[inline]
    pub fn record_input(&mut self, u: f64) {
        self.u_prev = u;
    }

    /// One full adaptive sample: `y[t]` in, `u[t]` out (steps 2-4 of the loop), the
    /// regulator of the paper (`r = 0`).
    pub fn step(&mut self, y: f64) -> f64 {
        self.step_impl::<false>(y, 0.0)
    }

    /// One sample towards the set point `r[t]` (`docs/tracking.md`): the law regulates
    /// the deviation from the current model's steady state for `y = r`,
    /// `u[t] = u_ss + Kc (x̂ − x_ss)` with the filter run on `y − r`. Switches the
    /// controller to set-point mode for good (designs then need `|B̂(1)| ≥ hg_min`); with
    /// the offset term the controller is in that mode from the start.
    pub fn step_reference(&mut self, y: f64, r: f64) -> f64 {
        self.tracking = true;
        self.step_impl::<true>(y, r)
    }

    /// `true` in set-point mode (the offset term, or after [`Controller::step_reference`]).
    pub fn tracking(&self) -> bool {
        self.tracking
    }

    /// Steps 2-4 of the loop; `TRACK`: towards the set point `r` (the plain regulator
    /// compiles without any of it).
    #[inline(always)]
    fn step_impl<const TRACK: bool>(&mut self, y: f64, r: f64) -> f64 {
        let probe = self.update_design(y);
        // a measurement the estimator refuses as out of range (above its data limit) is no
        // measurement for the filter either: it takes the non-finite path below (u = 0,
        // the state reset, counted in `nonfinite_control`) instead of carrying it for
        // hundreds of samples
        let y = if y.abs() <= self.est.data_limit() { y } else { f64::NAN };
        // 4. filter and control law
        let n = self.n;
        // set point: the law acts on the deviations from the model's steady state
        // (x_ss, u_ss) for y = r, with the filter state held in absolute coordinates
        let (yd, u_ss) = if TRACK && self.have_design {
            let u_ss = self.design.steady_state(r, self.cfg.form.delta_ts(self.cfg.ts), self.xss.as_mut_slice());
            self.x -= &self.xss;
            (y - r, u_ss)
        } else {
            (y, 0.0)
        };
        let mut innov = 0.0; // ỹ of the predictor-based law, for its state update
        let mut u = if !self.have_design {
            0.0
        } else {
            let d = &self.design;
            match self.law {
                Law::Filter { delta_ts } => {
                    // n-length slices: the loops below run without bounds checks
                    let (x, m) = (&self.x.as_slice()[..n], &mut self.m.as_mut_slice()[..n]);
                    let (fcol, kp) = (&d.fcol.as_slice()[..n], &d.kp.as_slice()[..n]);
                    let yt = yd - x[0]; // ỹ[t] = y[t] - h x̂[t|t-1]
                    let x0 = x[0];
                    for i in 0..n {
                        let next = if i + 1 < n { x[i + 1] } else { 0.0 };
                        let fx = fcol[i] * x0 + next; // (F x̂)_i, or (Fδ x̂)_i
                        m[i] = match delta_ts {
                            None => fx + kp[i] * yt, // m = F x̂[t|t] = F x̂[t|t-1] + Kp ỹ  (6), (4)
                            Some(ts) => x[i] + ts * (fx + kp[i] * yt), // (21)-(22) in increments
                        };
                    }
                    d.l.dot(&self.m) // u = Kc x̂[t|t] = L m  (11), (20)
                }
                Law::Predictor { delta_ts } => {
                    let (x, m) = (&self.x.as_slice()[..n], &mut self.m.as_mut_slice()[..n]);
                    let fcol = &d.fcol.as_slice()[..n];
                    innov = yd - x[0]; // ỹ[t] = y[t] - h x̂[t|t-1]
                    let x0 = x[0];
                    for i in 0..n {
                        let next = if i + 1 < n { x[i + 1] } else { 0.0 };
                        let fx = fcol[i] * x0 + next;
                        m[i] = match delta_ts {
                            None => fx,                 // m = F x̂[t|t-1]
                            Some(ts) => x[i] + ts * fx, // (I + Ts Fδ) x̂[t|t-1]
                        };
                    }
                    d.l.dot(&self.m) // u = Kc x̂[t|t-1] = L F x̂[t|t-1]  (16)
                }
                Law::Compensator { reads_after_update } => {
                    if reads_after_update {
                        // x̂[t+1] = Φ x̂[t] + Γ y[t] first, then u[t] = Kc x̂[t+1]
                        self.m.gemv(1.0, &d.phi, &self.x, 0.0);
                        self.m.axpy(yd, &d.gam, 1.0);
                        self.x.copy_from(&self.m);
                    }
                    d.kc.dot(&self.x) // u = Kc x̂  (31)
                }
            }
        };
        if TRACK {
            u += u_ss;
        }
        if let Some(p) = probe {
            u = p;
        }
        if !u.is_finite() {
            self.safeguards.nonfinite_control += 1;
            u = 0.0;
            self.x.fill(0.0);
        }
        let (u, clipped) = saturate(u, self.cfg.u_max);
        if clipped {
            self.safeguards.saturated += 1;
        }
        // state update with the applied input (its deviation from u_ss when tracking)
        let ud = if TRACK { u - u_ss } else { u };
        if self.have_design {
            let d = &self.design;
            match self.law {
                Law::Filter { delta_ts } => {
                    // n-length slices: the loops run without bounds checks
                    let (x, m, g) = (&mut self.x.as_mut_slice()[..n], &self.m.as_slice()[..n], &d.g.as_slice()[..n]);
                    match delta_ts {
                        None => {
                            for i in 0..n {
                                x[i] = m[i] + g[i] * ud; // x̂[t+1|t] = F x̂[t|t] + g u  (3)
                            }
                        }
                        Some(ts) => {
                            for i in 0..n {
                                x[i] = m[i] + ts * g[i] * ud; // (22)
                            }
                        }
                    }
                }
                Law::Predictor { delta_ts } => {
                    let (x, m, g) = (&mut self.x.as_mut_slice()[..n], &self.m.as_slice()[..n], &d.g.as_slice()[..n]);
                    let kp = &d.kp.as_slice()[..n];
                    match delta_ts {
                        None => {
                            for i in 0..n {
                                x[i] = m[i] + kp[i] * innov + g[i] * ud; // (3)
                            }
                        }
                        Some(ts) => {
                            for i in 0..n {
                                x[i] = m[i] + ts * (kp[i] * innov + g[i] * ud); // (22)
                            }
                        }
                    }
                }
                Law::Compensator { reads_after_update } => {
                    if !reads_after_update {
                        // ZOH of (31): x̂[t+1] = Φ x̂[t] + Γ y[t]
                        self.m.gemv(1.0, &d.phi, &self.x, 0.0);
                        self.m.axpy(yd, &d.gam, 1.0);
                        self.x.copy_from(&self.m);
                    }
                }
            }
            if TRACK {
                self.x += &self.xss; // back to absolute coordinates
            }
            // on the slice: nalgebra's strided iterator costs about 15 instructions a value here
            if self.x.as_slice().iter().any(|v| !v.is_finite()) {
                self.safeguards.nonfinite_control += 1;
                self.x.fill(0.0);
            }
        }
        self.record_input(u);
        u
    }
}

/// The single-channel steps of the redesign; [`safeguard::decide`] orders them.
impl Redesign for Controller {
    #[inline(always)]
    fn config(&self) -> &Config {
        &self.cfg
    }

    #[inline(always)]
    fn counts(&mut self) -> &mut Safeguards {
        &mut self.safeguards
    }

    #[inline(always)]
    fn load_estimate(&mut self) -> bool {
        match self.injected.take() {
            Some(t) => copy_small(&mut self.theta_buf, &t),
            None => {
                let src: &[f64] = if self.cfg.estimate { self.est.theta() } else { &self.theta_fixed };
                copy_small(&mut self.theta_buf, src);
            }
        }
        // finite iff Σ (θ_i - θ_i) is 0: NaN for any NaN or infinity, one pass, no branch per entry
        #[allow(clippy::eq_op)] // `v - v` is the finiteness test itself, not a slip
        let finite = self.theta_buf.iter().fold(0.0, |s, v| s + (v - v)) == 0.0;
        if !finite {
            return false;
        }
        copy_small(&mut self.last_finite_theta, &self.theta_buf);
        true
    }

    // rare (a non-finite estimate): out of line, so that the per-sample redesign does
    // not carry the estimator's construction
    #[cold]
    #[inline(never)]
    fn restore_last_finite(&mut self) {
        if self.cfg.estimate {
            // reset the estimator to the last finite estimate and P0
            let c = &self.cfg;
            let orders = Orders::siso(self.n, self.n, c.nc).with_offset(c.offset);
            let form = c.form.estimator_form(c.ts);
            if let Ok(e) = Estimator::new(orders, c.method, form, c.forgetting, &self.p0, &self.last_finite_theta) {
                self.est = e;
            }
        } else {
            self.theta_fixed.copy_from_slice(&self.last_finite_theta);
        }
    }

    #[inline(always)]
    fn build_model(&mut self) -> bool {
        let n = self.n;
        let ts = self.cfg.ts;
        let theta = &self.theta_buf;
        let nc = self.cfg.nc;
        let (a, b, c) = (&theta[..n], &theta[n..2 * n], &theta[2 * n..2 * n + nc]);
        let delta_ts = self.cfg.form.delta_ts(ts);
        // innovation form (38)-(40) in the formulation's coordinates. A delta model's
        // noise polynomial is C_δ(γ) = Ts⁻ⁿ C(1 + Ts γ) with C(q) = qⁿ + c1 qⁿ⁻¹ + …
        // (padded to n; the delta parameters (42) α, β are in the a, b slots of θ̂); for
        // ARX it is the constant binomial vector computed once in `new`.
        let cd_arma;
        let c_model: &[f64] = match delta_ts {
            None => c,
            Some(_) if self.cfg.nc == 0 => &self.cdelta_arx,
            Some(_) => {
                let (_, _, mut cpad) = self.est.shift_polynomials();
                cpad.resize(n, 0.0);
                cd_arma = poly::shift_to_delta(&cpad, &[], &[], ts).0;
                &cd_arma
            }
        };
        let cand = &mut self.candidate;
        cand.set_model(a, b, c_model);
        if self.cfg.offset {
            cand.dhat = theta[2 * n + nc];
        }
        let hg = self.cfg.form.hg(cand.g[0], ts);
        if !(hg.abs() >= self.cfg.hg_min) || hg == 0.0 {
            return false;
        }
        if self.tracking {
            // the set point's steady state divides by B̂(1) (docs/tracking.md)
            let b1 = cand.static_input_gain(delta_ts);
            if !(b1.abs() >= self.cfg.hg_min) || b1 == 0.0 {
                return false;
            }
        }
        true
    }

    #[inline(always)]
    fn zeros_stable(&mut self) -> bool {
        self.cfg.form.zeros_stable(self.candidate.g.as_slice(), self.cfg.ts, &mut self.zero_ws)
    }

    #[inline(always)]
    fn gains(&mut self, rho: f64) -> bool {
        let (n, ts) = (self.n, self.cfg.ts);
        let cand = &mut self.candidate;
        match self.law {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => {
                if rho == 0.0 {
                    design::cheap_control_row(self.cfg.form.hg(cand.g[0], ts), cand.l.as_mut_slice());
                    true
                } else {
                    let (fc, g, l) = (cand.fcol.as_slice(), cand.g.as_slice(), cand.l.as_mut_slice());
                    by_order!(n, design::lq_row, (fc, g, delta_ts, rho, &mut self.warm_ctrl, l))
                }
            }
            Law::Compensator { .. } => {
                let (wc, wf) = (&mut self.warm_ctrl, &mut self.warm_filt);
                by_order!(n, design::continuous_design, (&mut **cand, rho, self.cfg.mu, ts, wc, wf))
            }
        }
    }

    #[inline(always)]
    fn loop_stable(&mut self) -> bool {
        let cand = &self.candidate;
        design::sampled_loop_stable(cand, cand, self.cfg.ts, self.cfg.continuous_impl, &mut self.loop_ws)
    }

    #[inline(always)]
    fn has_design(&self) -> bool {
        self.have_design
    }

    fn held_stable(&mut self) -> bool {
        design::sampled_loop_stable(&self.candidate, &self.design, self.cfg.ts, self.cfg.continuous_impl, &mut self.loop_ws)
    }

    fn fallback(&mut self, rho: f64) -> bool {
        design::lq_compensator(&mut self.candidate, rho, self.cfg.ts, self.cfg.continuous_impl)
    }

}

/// Copy of equal-length short slices (the per-sample θ̂ copies) without a `memcpy`
/// call: LLVM turns a runtime-length copy loop into one (about 11 instructions of call
/// and dispatch for a handful of values, callgrind); a fixed length is moved inline.
#[inline(always)]
fn copy_small(dst: &mut [f64], src: &[f64]) {
    #[inline(always)]
    fn fixed<const K: usize>(dst: &mut [f64], src: &[f64]) {
        let (d, s): (&mut [f64; K], &[f64; K]) = (dst.try_into().unwrap(), src.try_into().unwrap());
        *d = *s;
    }
    match dst.len() {
        2 => fixed::<2>(dst, src),
        3 => fixed::<3>(dst, src),
        4 => fixed::<4>(dst, src),
        6 => fixed::<6>(dst, src),
        8 => fixed::<8>(dst, src),
        _ => dst.copy_from_slice(src),
    }
}
