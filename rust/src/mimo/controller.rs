//! The multivariable adaptive controller (`docs/mimo.md`): common-regressor estimator +
//! certainty-equivalence redesign + filter (or compensator) + control law, one sample at
//! a time, with the SISO loop's safeguards ([`crate::adaptive`]) in their matrix form.

use nalgebra::DMatrix;

use super::design::{self, MDesign, MWarm, ZeroWorkspace};
use super::model::{self, SpectrumWorkspace, MAX_CHANNELS};
use crate::adaptive::safeguard::{self, Redesign};
use crate::estimate::{split_theta, Estimator, Orders};
use crate::adaptive::{saturate, Config, ContinuousImpl, ControlLaw, Formulation, Safeguards, MAX_ORDER};
use crate::poly;
use crate::rng::Rng;
use crate::state;
use crate::{Error, Result};

/// The multivariable loop's configuration: the SISO loop's [`Config`] (formulation,
/// order `n = na = nb`, `nc`, method, weights, estimator settings, safeguards, warm-up;
/// its `theta0` must be `None`) plus what has a matrix form.
#[derive(Clone, Debug, PartialEq)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct MimoConfig {
    pub base: Config,
    /// The number of channels `p` (inputs = outputs).
    pub p: usize,
    /// Initial `Θ` (`d × p`, column after column, `d = p (2n + nc)`); zeros when `None`.
    pub theta0: Option<Vec<f64>>,
    /// The cheap-control design is refused (`small_hg`) when `cond(HG) > max_cond`
    /// (besides `σ_min(HG) < hg_min`, the SISO rule `|b̂1| < hg_min` for `p = 1`).
    pub max_cond: f64,
}

impl MimoConfig {
    /// The default `max_cond`.
    pub const DEFAULT_MAX_COND: f64 = 1e4;

    /// `base` for `p` channels, `θ0 = 0`, `max_cond = 1e4`.
    pub fn new(base: Config, p: usize) -> Self {
        MimoConfig { base, p, theta0: None, max_cond: Self::DEFAULT_MAX_COND }
    }

    /// Regressor length `d = p (2n + nc)`, plus 1 with the offset term.
    pub fn d(&self) -> usize {
        self.orders().d()
    }

    /// The estimated model's orders: `na = nb = n`, `nc`, the offset term.
    pub fn orders(&self) -> Orders {
        Orders::channels(self.p, self.base.order, self.base.order, self.base.nc).with_offset(self.base.offset)
    }

    /// Number of estimated parameters, `d p`.
    pub fn n_params(&self) -> usize {
        self.d() * self.p
    }

    /// The one check of a multivariable configuration: [`Config::validate`], then `p`,
    /// `n p ≤ MAX_ORDER` (the state dimension of the design), no hybrid simulation,
    /// `max_cond ≥ 1`, and `theta0`.
    pub fn validate(&self) -> Result<()> {
        if self.base.theta0.is_some() {
            return Err(Error::InvalidValue(
                "the multivariable loop takes its initial estimate as MimoConfig.theta0 (d × p), not Config.theta0".into(),
            ));
        }
        model::check_channels(self.p)?;
        self.base.validate()?;
        if self.base.order * self.p > MAX_ORDER {
            return Err(Error::InvalidValue(format!(
                "order × p = {} × {} exceeds the largest design state dimension {MAX_ORDER}",
                self.base.order, self.p
            )));
        }
        if self.base.continuous_impl == ContinuousImpl::Hybrid {
            return Err(Error::InvalidValue(
                "continuous_impl='hybrid' is not available for multivariable plants; use 'zoh-direct' or 'zoh'".into(),
            ));
        }
        if !self.max_cond.is_finite() {
            return Err(Error::NonFinite(format!("max_cond must be finite, got {}", self.max_cond)));
        }
        if !(self.max_cond >= 1.0) {
            return Err(Error::InvalidValue(format!("max_cond must be >= 1, got {}", self.max_cond)));
        }
        if let Some(t0) = &self.theta0 {
            if t0.len() != self.n_params() {
                return Err(Error::Shape(format!(
                    "theta0 has {} entries, the model has d × p = {} × {} = {} parameters (d = p(2 order + nc) + offset)",
                    t0.len(),
                    self.d(),
                    self.p,
                    self.n_params()
                )));
            }
            if t0.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite("theta0 contains NaN or infinity".into()));
            }
        }
        Ok(())
    }
}

/// `(p, n)`, passed by value into `#[inline(always)]` code: [`MimoController::step`]
/// passes literals for the common sizes, so every loop bound is a compile-time constant
/// there, and the run-time values otherwise (one implementation).
#[derive(Clone, Copy, Debug)]
struct CDims {
    p: usize,
    n: usize,
}

/// How the current design runs (fixed by the formulation and the control law), as in
/// the single-channel controller.
#[derive(Clone, Copy, Debug, PartialEq)]
#[derive(serde::Serialize, serde::Deserialize)]
enum Law {
    /// Shift / delta: the Kalman filter, `m = F x̂[t|t]`, `u = L m` (11)/(20).
    Filter { delta_ts: Option<f64> },
    /// Shift / delta, the predictor-based law (16): `m = F x̂[t|t-1]`, `u = L m`, then
    /// `x̂[t+1|t] = m + G u + Kp ỹ` (3), (22).
    Predictor { delta_ts: Option<f64> },
    /// Continuous: the ZOH of the compensator (31).
    Compensator { reads_after_update: bool },
}

impl Law {
    /// The filter-based and predictor-based laws' `delta_ts`.
    fn discrete(self) -> Option<Option<f64>> {
        match self {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => Some(delta_ts),
            Law::Compensator { .. } => None,
        }
    }
}

/// The multivariable adaptive controller: `y[t]` (length `p`) in, `u[t]` out.
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct MimoController {
    cfg: MimoConfig,
    p: usize,
    n: usize,
    nn: usize,
    law: Law,
    est: Estimator,
    theta_fixed: Vec<f64>,
    last_finite_theta: Vec<f64>,
    #[serde(with = "crate::state::dmat")]
    p0: DMatrix<f64>,
    design: Box<MDesign>,
    candidate: Box<MDesign>,
    have_design: bool,
    x: Vec<f64>,
    m: Vec<f64>,
    ytil: Vec<f64>,
    uc: Vec<f64>,
    eps: Vec<f64>,
    hg: Vec<f64>,
    warm_ctrl: MWarm,
    warm_filt: MWarm,
    theta_buf: Vec<f64>,
    zero_ws: ZeroWorkspace,
    loop_ws: SpectrumWorkspace,
    /// The noise polynomial in the model's coordinates (`n` blocks): zero for a shift ARX
    /// model, `Cδ_k = binom(n, k) Ts⁻ᵏ I` of `C = I` for a delta ARX model (both set once),
    /// recomputed from `Θ̂` each sample for ARMAX.
    c_model: Vec<f64>,
    /// A pending fault injection ([`MimoController::inject_theta`]): a test hook, not
    /// state — a stored state drops it.
    #[serde(skip)]
    injected: Option<Vec<f64>>,
    /// Set-point mode (`docs/tracking.md`): on with the offset term, or from the first
    /// [`MimoController::step_reference`]; designs then need a regular `B̂(1)`.
    tracking: bool,
    /// The model's steady state `(x_ss, u_ss)` for the current set point (scratch).
    xss: Vec<f64>,
    uss: Vec<f64>,
    u_prev: Vec<f64>,
    t: u64,
    probe: Rng,
    pub safeguards: Safeguards,
}

impl state::Stateful for MimoController {
    const KIND: state::Kind = state::Kind::MimoController;

    /// Another configuration; or dimensions or a control law that are not those of this
    /// configuration's controller.
    fn misfit(&self, r: &Self) -> Option<String> {
        if r.cfg != self.cfg {
            return Some("it belongs to another loop configuration".into());
        }
        let dims = |c: &MimoController| {
            (c.p, c.n, c.nn, c.law, c.design.p, c.design.nn, c.candidate.p, c.candidate.nn)
        };
        if dims(r) != dims(self) {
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
            state::check_finite(what, v)?;
        }
        state::check_finite("last input", &self.u_prev)?;
        for w in [&self.warm_ctrl, &self.warm_filt] {
            state::check_finite("warm start", w.get().map_or(&[][..], |m| m.as_slice()))?;
        }
        self.probe.check_state()?;
        self.est.check_values()
    }
}

impl MimoController {
    /// A controller at rest; `probe_seed` seeds the warm-up probing input.
    pub fn new(cfg: MimoConfig, probe_seed: u64) -> Result<Self> {
        cfg.validate()?;
        let (p, n) = (cfg.p, cfg.base.order);
        let nn = n * p;
        let d = cfg.d();
        let b = &cfg.base;
        let law = match (b.form, b.controller) {
            (Formulation::Shift | Formulation::Delta, ControlLaw::Filter) => Law::Filter { delta_ts: b.form.delta_ts(b.ts) },
            (Formulation::Shift | Formulation::Delta, ControlLaw::Predictor) => {
                Law::Predictor { delta_ts: b.form.delta_ts(b.ts) }
            }
            (Formulation::Continuous, _) => Law::Compensator { reads_after_update: b.continuous_impl.reads_after_update() },
        };
        let theta0 = cfg.theta0.clone().unwrap_or_else(|| vec![0.0; d * p]);
        let p0 = DMatrix::identity(d, d) * b.p0;
        let est = Estimator::new(cfg.orders(), b.method, b.form.estimator_form(b.ts), b.forgetting, &p0, &theta0)?;
        // Cδ of C(q) = qⁿ I: the scalar binomial map on the diagonal
        let cd = poly::shift_to_delta(&vec![0.0; n], &[], &[], b.ts).0;
        let mut cdelta_arx = vec![0.0; n * p * p];
        for (k, v) in cd.iter().enumerate() {
            for i in 0..p {
                cdelta_arx[k * p * p + i * p + i] = *v;
            }
        }
        Ok(MimoController {
            p,
            n,
            nn,
            law,
            est,
            theta_fixed: theta0.clone(),
            last_finite_theta: theta0,
            p0,
            design: Box::new(MDesign::zeros(p, n)),
            candidate: Box::new(MDesign::zeros(p, n)),
            have_design: false,
            x: vec![0.0; nn],
            m: vec![0.0; nn],
            ytil: vec![0.0; p],
            uc: vec![0.0; p],
            eps: vec![0.0; p],
            hg: vec![0.0; p * p],
            warm_ctrl: MWarm::new(nn),
            warm_filt: MWarm::new(nn),
            theta_buf: vec![0.0; d * p],
            zero_ws: ZeroWorkspace::new(p, n),
            loop_ws: SpectrumWorkspace::new(2 * nn),
            c_model: if b.form.delta_ts(b.ts).is_some() { cdelta_arx } else { vec![0.0; n * p * p] },
            injected: None,
            tracking: b.offset,
            xss: vec![0.0; nn],
            uss: vec![0.0; p],
            u_prev: vec![0.0; p],
            t: 0,
            probe: Rng::new(probe_seed ^ crate::rng::PROBE_SEED_XOR),
            safeguards: Safeguards::default(),
            cfg,
        })
    }

    pub fn config(&self) -> &MimoConfig {
        &self.cfg
    }

    /// The number of channels `p`.
    pub fn p(&self) -> usize {
        self.p
    }

    /// The state dimension `N = n p` of the design model.
    pub fn states(&self) -> usize {
        self.nn
    }

    /// Current `Θ̂` (`d × p`, column after column) in the estimator's parametrisation.
    pub fn theta(&self) -> &[f64] {
        if self.cfg.base.estimate {
            self.est.theta()
        } else {
            &self.theta_fixed
        }
    }

    /// The estimator (read only).
    pub fn estimator(&self) -> &Estimator {
        &self.est
    }

    fn check_len(&self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.cfg.n_params() {
            return Err(Error::Shape(format!(
                "theta has {} entries, expected d × p = {}",
                theta.len(),
                self.cfg.n_params()
            )));
        }
        Ok(())
    }

    /// Replace `Θ̂` (`Shape` / `NonFinite` for a bad one).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        self.check_len(theta)?;
        if self.cfg.base.estimate {
            self.est.set_theta(theta)
        } else {
            if theta.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite("theta contains NaN or infinity".into()));
            }
            self.theta_fixed.copy_from_slice(theta);
            Ok(())
        }
    }

    /// Fault injection: the next redesign sees `theta` (NaN allowed).
    pub fn inject_theta(&mut self, theta: &[f64]) -> Result<()> {
        self.check_len(theta)?;
        self.injected = Some(theta.to_vec());
        Ok(())
    }

    pub fn has_design(&self) -> bool {
        self.have_design
    }

    /// The current control gain (`p × N`, row-major): `Kc = L F` acting on `x̂[t|t]`
    /// (shift / delta), or `Kc` of (33) (continuous).
    pub fn control_gain(&self) -> Vec<f64> {
        match self.law.discrete() {
            Some(delta_ts) => self.design.filter_control_gain(delta_ts),
            None => self.design.kc.clone(),
        }
    }

    /// The predictor gain `Kp` (`Kpδ`) of the current design, or the continuous `Kf`
    /// (36) (`N × p`, row-major).
    pub fn filter_gain(&self) -> Vec<f64> {
        match self.law.discrete() {
            Some(_) => self.design.kp.clone(),
            None => self.design.kf.clone(),
        }
    }

    /// Build the candidate design from `Θ̂`; `true` when it replaces the current one (the
    /// policy of [`safeguard`], the single-channel loop's). Allocation-free for ARX models
    /// with `p ≤ 2` (the per-sample hot path) but for the continuous fallback.
    #[inline(always)]
    fn redesign(&mut self, o: CDims) -> bool {
        safeguard::decide(&mut Step { c: self, o }).replaces()
    }

    /// Steps 2-3: the estimator update (the input recorded last is `u[t-1]`), then the
    /// redesign. Writes the probing input `u[t]` to `probe` and returns `true` while the
    /// warm-up lasts.
    pub fn update_design(&mut self, y: &[f64], probe: &mut [f64]) -> bool {
        self.update_design_dims(CDims { p: self.p, n: self.n }, y, probe)
    }

    #[inline(always)]
    fn update_design_dims(&mut self, o: CDims, y: &[f64], probe: &mut [f64]) -> bool {
        self.t += 1;
        if self.cfg.base.estimate {
            self.est.update_channels(y, &self.u_prev, &mut self.eps);
        }
        if self.redesign(o) {
            std::mem::swap(&mut self.design, &mut self.candidate);
            self.have_design = true;
        }
        if (self.t as usize) <= self.cfg.base.warmup {
            for v in probe[..o.p].iter_mut() {
                *v = self.cfg.base.excitation * self.probe.normal();
            }
            true
        } else {
            false
        }
    }

    /// Record the input `u[t]` applied to the plant (the next regressor's `u[t-1]`).
    #[inline]
    pub fn record_input(&mut self, u: &[f64]) {
        assert_eq!(u.len(), self.p, "u must have p entries");
        for (a, b) in self.u_prev.iter_mut().zip(u) {
            *a = *b;
        }
    }

    /// One full adaptive sample: `y[t]` in, `u[t]` written to `u` (length `p` each),
    /// the regulator (`r = 0`). Saturation clips every channel to `|u_i| ≤ u_max` (one
    /// count per sample).
    pub fn step(&mut self, y: &[f64], u: &mut [f64]) {
        self.step_sizes::<false>(y, &[], u)
    }

    /// One sample towards the set point `r[t]` (`p` values; `docs/tracking.md`): the law
    /// regulates the deviation from the current model's steady state for `y = r`,
    /// `u[t] = u_ss + Kc (x̂ − x_ss)`, with the filter run on `y − r`. Switches the
    /// controller to set-point mode for good (designs then need a regular `B̂(1)`); with
    /// the offset term it is in that mode from the start.
    pub fn step_reference(&mut self, y: &[f64], r: &[f64], u: &mut [f64]) {
        assert_eq!(r.len(), self.p, "r must have p entries");
        if !self.tracking {
            self.enter_tracking();
        }
        self.step_sizes::<true>(y, r, u)
    }

    /// Set-point mode from now on. The current design, accepted as a regulator's, gets
    /// the inverse of its `B̂(1)` that the steady state needs (the redesign computes it
    /// for every candidate from here on), so that a design held at the switch tracks
    /// too. A singular `B̂(1)` leaves zeros (`u_ss = 0`: the held design regulates
    /// without the set point's input until a design that passes the `B̂(1)` rule is
    /// accepted), so that the state stays finite.
    #[cold]
    fn enter_tracking(&mut self) {
        self.tracking = true;
        let p = self.p;
        let delta_ts = self.cfg.base.form.delta_ts(self.cfg.base.ts);
        let mut m = [0.0; MAX_CHANNELS * MAX_CHANNELS];
        let d = &mut self.design;
        d.steady_input_matrix(delta_ts, &mut m[..p * p]);
        if !design::invert(&m[..p * p], p, &mut d.b1inv) {
            d.b1inv.fill(0.0);
        }
    }

    /// `true` in set-point mode (the offset term, or after [`Self::step_reference`]).
    pub fn tracking(&self) -> bool {
        self.tracking
    }

    #[inline(always)]
    fn step_sizes<const TRACK: bool>(&mut self, y: &[f64], r: &[f64], u: &mut [f64]) {
        assert!(y.len() == self.p && u.len() == self.p, "y and u must have p entries");
        match (self.p, self.n) {
            (2, 1) => self.step_dims::<TRACK>(CDims { p: 2, n: 1 }, y, r, u),
            (2, 2) => self.step_dims::<TRACK>(CDims { p: 2, n: 2 }, y, r, u),
            (2, 3) => self.step_dims::<TRACK>(CDims { p: 2, n: 3 }, y, r, u),
            (3, 2) => self.step_dims::<TRACK>(CDims { p: 3, n: 2 }, y, r, u),
            _ => self.step_general::<TRACK>(y, r, u),
        }
    }

    #[inline(never)]
    fn step_general<const TRACK: bool>(&mut self, y: &[f64], r: &[f64], u: &mut [f64]) {
        self.step_dims::<TRACK>(CDims { p: self.p, n: self.n }, y, r, u)
    }

    /// [`Self::step`] (`TRACK`: [`Self::step_reference`]) for dimensions that are
    /// compile-time constants in the specialised copies (the same operations in the same
    /// order as the general path).
    #[inline(always)]
    fn step_dims<const TRACK: bool>(&mut self, o: CDims, y: &[f64], r: &[f64], u: &mut [f64]) {
        let (p, nn) = (o.p, o.p * o.n);
        let (y, u) = (&y[..p], &mut u[..p]);
        let probing = self.update_design_dims(o, y, u);
        // a measurement above the estimator's data limit is no measurement for the filter
        // either (as in the single-channel controller): the non-finite path below
        let lim = self.est.data_limit();
        let mut yb = [0.0f64; MAX_CHANNELS];
        let y: &[f64] = if y.iter().all(|v| v.abs() <= lim) {
            y
        } else {
            yb[..p].fill(f64::NAN);
            &yb[..p]
        };
        // set point: the law acts on the deviations from the model's steady state
        // (x_ss, u_ss) for y = r, with the filter state held in absolute coordinates
        let mut ydb = [0.0f64; MAX_CHANNELS];
        let tracking = TRACK && self.have_design;
        let y: &[f64] = if tracking {
            let delta_ts = self.cfg.base.form.delta_ts(self.cfg.base.ts);
            self.design.steady_state(&r[..p], delta_ts, &mut self.xss, &mut self.uss);
            for (x, s) in self.x.iter_mut().zip(&self.xss) {
                *x -= s;
            }
            for j in 0..p {
                ydb[j] = y[j] - r[j];
            }
            &ydb[..p]
        } else {
            y
        };
        // 4. filter and control law (the filter runs during the warm-up too; the probe is applied)
        let uc = &mut self.uc;
        if !self.have_design {
            uc.fill(0.0);
        } else {
            let d = &self.design;
            match self.law {
                Law::Filter { delta_ts } | Law::Predictor { delta_ts } => {
                    let filter = matches!(self.law, Law::Filter { .. });
                    for j in 0..p {
                        self.ytil[j] = y[j] - self.x[j]; // ỹ = y - H x̂[t|t-1]
                    }
                    for r in 0..nn {
                        let fr = &d.fcol[r * p..(r + 1) * p];
                        let mut fx = fr[0] * self.x[0];
                        for c in 1..p {
                            fx += fr[c] * self.x[c];
                        }
                        if r + p < nn {
                            fx += self.x[r + p];
                        }
                        // filter: m = F x̂[t|t] = F x̂ + Kp ỹ (6), (4); predictor: m = F x̂[t|t-1]
                        let v = if filter { fx + block_row(&d.kp, r, p, &self.ytil) } else { fx };
                        self.m[r] = match delta_ts {
                            None => v,
                            Some(ts) => self.x[r] + ts * v, // (21)-(22) in increments
                        };
                    }
                    if d.cheap {
                        for i in 0..p {
                            uc[i] = block_row(&d.linv, i, p, &self.m); // u = -(HG)⁻¹ H m  (12)/(24)
                        }
                    } else {
                        for i in 0..p {
                            uc[i] = d.l[i * nn..(i + 1) * nn].iter().zip(&self.m).map(|(a, b)| a * b).sum();
                        }
                    }
                }
                Law::Compensator { reads_after_update } => {
                    if reads_after_update {
                        zoh_update(d, y, &mut self.x, &mut self.m);
                    }
                    for i in 0..p {
                        uc[i] = d.kc[i * nn..(i + 1) * nn].iter().zip(&self.x[..nn]).map(|(a, b)| a * b).sum();
                    }
                }
            }
        }
        if tracking {
            for (a, b) in uc.iter_mut().zip(&self.uss) {
                *a += b;
            }
        }
        if !probing {
            for (a, b) in u.iter_mut().zip(&uc[..p]) {
                *a = *b;
            }
        }
        if u.iter().any(|v| !v.is_finite()) {
            self.safeguards.nonfinite_control += 1;
            u.fill(0.0);
            self.x.fill(0.0);
        }
        let mut clipped = false;
        for v in u.iter_mut() {
            let (s, c) = saturate(*v, self.cfg.base.u_max);
            *v = s;
            clipped |= c;
        }
        if clipped {
            self.safeguards.saturated += 1;
        }
        if self.have_design {
            // the state update with the applied input (its deviation from u_ss when tracking)
            let mut udb = [0.0f64; MAX_CHANNELS];
            let ud: &[f64] = if tracking {
                for j in 0..p {
                    udb[j] = u[j] - self.uss[j];
                }
                &udb[..p]
            } else {
                u
            };
            let d = &self.design;
            match self.law {
                Law::Filter { delta_ts } => {
                    let s = delta_ts.unwrap_or(1.0);
                    for r in 0..nn {
                        let gu = block_row(&d.g, r, p, ud);
                        self.x[r] = match delta_ts {
                            None => self.m[r] + gu,        // x̂[t+1|t] = F x̂[t|t] + G u  (3)
                            Some(_) => self.m[r] + s * gu, // (22)
                        };
                    }
                }
                Law::Predictor { delta_ts } => {
                    for r in 0..nn {
                        let (ky, gu) = (block_row(&d.kp, r, p, &self.ytil), block_row(&d.g, r, p, ud));
                        self.x[r] = match delta_ts {
                            None => self.m[r] + ky + gu,            // x̂[t+1|t] = F x̂ + Kp ỹ + G u  (3)
                            Some(ts) => self.m[r] + ts * (ky + gu), // (22)
                        };
                    }
                }
                Law::Compensator { reads_after_update } => {
                    if !reads_after_update {
                        zoh_update(d, y, &mut self.x, &mut self.m);
                    }
                }
            }
            if tracking {
                for (x, s) in self.x.iter_mut().zip(&self.xss) {
                    *x += s; // back to absolute coordinates
                }
            }
            if self.x.iter().any(|v| !v.is_finite()) {
                self.safeguards.nonfinite_control += 1;
                self.x.fill(0.0);
            }
        }
        self.record_input(u);
    }
}

/// Row `r` of the row-major `· × p` matrix `m` times `v` (`p` values), summed left to
/// right from the first product.
#[inline(always)]
fn block_row(m: &[f64], r: usize, p: usize, v: &[f64]) -> f64 {
    let row = &m[r * p..(r + 1) * p];
    let mut s = row[0] * v[0];
    for c in 1..p {
        s += row[c] * v[c];
    }
    s
}

/// One redesign of a [`MimoController`] with the dimensions `o` (compile-time constants
/// in the specialised steps): the p × p steps that [`safeguard::decide`] orders.
struct Step<'a> {
    c: &'a mut MimoController,
    o: CDims,
}

impl Redesign for Step<'_> {
    #[inline(always)]
    fn config(&self) -> &Config {
        &self.c.cfg.base
    }

    #[inline(always)]
    fn counts(&mut self) -> &mut Safeguards {
        &mut self.c.safeguards
    }

    #[inline(always)]
    fn load_estimate(&mut self) -> bool {
        let c = &mut *self.c;
        let injected = match c.injected.take() {
            Some(t) => {
                c.theta_buf.copy_from_slice(&t);
                true
            }
            None => false,
        };
        let theta: &[f64] = if injected {
            &c.theta_buf
        } else if c.cfg.base.estimate {
            c.est.theta()
        } else {
            &c.theta_fixed
        };
        if theta.iter().any(|v| !v.is_finite()) {
            return false;
        }
        for (l, v) in c.last_finite_theta.iter_mut().zip(theta) {
            *l = *v;
        }
        true
    }

    fn restore_last_finite(&mut self) {
        let c = &mut *self.c;
        if c.cfg.base.estimate {
            let b = &c.cfg.base;
            let form = b.form.estimator_form(b.ts);
            if let Ok(e) = Estimator::new(c.cfg.orders(), b.method, form, b.forgetting, &c.p0, &c.last_finite_theta) {
                c.est = e;
            }
        } else {
            c.theta_fixed.copy_from_slice(&c.last_finite_theta);
        }
    }

    #[inline(always)]
    fn build_model(&mut self) -> bool {
        let (c, CDims { p, n }) = (&mut *self.c, self.o);
        let ts = c.cfg.base.ts;
        let d = c.theta_buf.len() / p;
        let theta: &[f64] = &c.last_finite_theta;
        let delta_ts = c.cfg.base.form.delta_ts(ts);
        let nc = c.cfg.base.nc;
        let orders = c.cfg.orders();
        let pp = p * p;
        // the noise polynomial in the model's coordinates (n blocks)
        // (ARX: constant, set in `new` — zero in shift form, the binomial Cδ of C = I in delta form)
        match delta_ts {
            _ if nc == 0 => {}
            None => {
                let (_, _, cm) = split_theta(theta, orders);
                c.c_model[..nc * pp].copy_from_slice(&cm);
            }
            Some(_) => {
                // C_δ(γ) = Ts⁻ⁿ C(1 + Ts γ), C padded to n (shift C from the estimate)
                let (al, be, ga) = split_theta(theta, orders);
                let (_, _, mut cm) = model::delta_to_shift(&al, &be, &ga, p, ts);
                cm.resize(n * pp, 0.0);
                let cd = model::shift_to_delta_monic(&cm, p, ts, false);
                c.c_model.copy_from_slice(&cd);
            }
        }
        let cand = &mut c.candidate;
        cand.set_model(theta, p, n, d, &c.c_model);
        if orders.offset {
            for (i, dh) in cand.dhat.iter_mut().enumerate() {
                *dh = theta[i * d + d - 1]; // the offset term, last in each column
            }
        }
        // HG in shift units: B̂1, or Ts β̂1
        let s = delta_ts.unwrap_or(1.0);
        for (h, g) in c.hg[..pp].iter_mut().zip(cand.g[..pp].iter()) {
            *h = s * g;
        }
        let (hg_min, max_cond) = (c.cfg.base.hg_min, c.cfg.max_cond);
        if !regular(&c.hg, p, hg_min, max_cond) || !design::invert(&c.hg, p, &mut cand.linv) {
            return false;
        }
        if c.tracking {
            // the set point's steady state inverts B̂(1) (docs/tracking.md): in shift units
            // Σ B̂_k, or Tsⁿ β̂_n for a delta model
            cand.steady_input_matrix(delta_ts, &mut c.hg);
            let s = delta_ts.map_or(1.0, |ts| ts.powi(n as i32));
            let mut b1 = [0.0; MAX_CHANNELS * MAX_CHANNELS];
            for (o, v) in b1[..pp].iter_mut().zip(&c.hg[..pp]) {
                *o = s * v;
            }
            if !regular(&b1[..pp], p, hg_min, max_cond) || !design::invert(&c.hg, p, &mut cand.b1inv) {
                return false;
            }
        }
        true
    }

    #[inline(always)]
    fn zeros_stable(&mut self) -> bool {
        let (c, CDims { p, n }) = (&mut *self.c, self.o);
        let ts = c.cfg.base.ts;
        let pp = p * p;
        let cand = &c.candidate;
        // (HG)⁻¹ is in cand.linv; β1⁻¹ = Ts (Ts β1)⁻¹
        let s = c.cfg.base.form.delta_ts(ts).unwrap_or(1.0);
        let mut b1inv = [0.0; 4];
        let b1inv: &[f64] = if pp <= 4 {
            for (o, v) in b1inv.iter_mut().zip(&cand.linv[..pp]) {
                *o = s * v;
            }
            &b1inv[..pp]
        } else {
            &cand.linv.iter().map(|v| s * v).collect::<Vec<_>>()
        };
        design::zeros_stable(c.cfg.base.form, &cand.g, b1inv, p, n, ts, &mut c.zero_ws)
    }

    #[inline(always)]
    fn gains(&mut self, rho: f64) -> bool {
        let c = &mut *self.c;
        let pp = self.o.p * self.o.p;
        let cand = &mut c.candidate;
        match c.law {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => {
                if rho == 0.0 {
                    // (12)/(24): L = -(HG)⁻¹ [I 0 …]
                    for v in cand.linv[..pp].iter_mut() {
                        *v = -*v;
                    }
                    cand.cheap = true;
                    true
                } else {
                    cand.cheap = false;
                    design::lq_gain(cand, delta_ts, rho, &mut c.warm_ctrl)
                }
            }
            Law::Compensator { .. } => {
                cand.cheap = false;
                let (wc, wf) = (&mut c.warm_ctrl, &mut c.warm_filt);
                design::continuous_design(cand, rho, c.cfg.base.mu, c.cfg.base.ts, wc, wf)
            }
        }
    }

    #[inline(always)]
    fn loop_stable(&mut self) -> bool {
        let c = &mut *self.c;
        let b = &c.cfg.base;
        design::sampled_loop_stable(&c.candidate, &c.candidate, b.ts, b.continuous_impl, &mut c.loop_ws)
    }

    #[inline(always)]
    fn has_design(&self) -> bool {
        self.c.have_design
    }

    fn held_stable(&mut self) -> bool {
        let c = &mut *self.c;
        let b = &c.cfg.base;
        design::sampled_loop_stable(&c.candidate, &c.design, b.ts, b.continuous_impl, &mut c.loop_ws)
    }

    fn fallback(&mut self, rho: f64) -> bool {
        let c = &mut *self.c;
        design::lq_compensator(&mut c.candidate, rho, c.cfg.base.ts, c.cfg.base.continuous_impl)
    }

}

/// The rule a design's `p × p` input matrix (`HG`, and `B̂(1)` towards a set point) must
/// meet: `σ_min ≥ hg_min`, not zero, and `cond ≤ max_cond` (the single-channel rule
/// `|b̂1| ≥ hg_min` for `p = 1`); `false` for non-finite entries.
#[inline(always)]
fn regular(m: &[f64], p: usize, hg_min: f64, max_cond: f64) -> bool {
    let (smin, smax) = design::sv_extremes(m, p);
    smin >= hg_min && smin != 0.0 && smax <= max_cond * smin
}

/// `x̂ ← Φ x̂ + Γ y` (the ZOH of (31)); `m` is scratch.
fn zoh_update(d: &MDesign, y: &[f64], x: &mut [f64], m: &mut [f64]) {
    let (p, nn) = (d.p, d.nn);
    for r in 0..nn {
        let mut s: f64 = d.phi[r * nn..(r + 1) * nn].iter().zip(x.iter()).map(|(a, b)| a * b).sum();
        for c in 0..p {
            s += d.gam[r * p + c] * y[c];
        }
        m[r] = s;
    }
    x.copy_from_slice(m);
}
