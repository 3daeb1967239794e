//! The adaptive controller, for every number of channels `p` (`docs/conventions.md`,
//! "The adaptive loop (section 6): one sample"; `docs/mimo.md`): common-regressor
//! estimator + certainty-equivalence redesign + filter (or compensator) + control law,
//! one sample at a time. The single-channel loop of the paper is `p = 1`: the same code,
//! with the plant size a compile-time constant for the common sizes and the design
//! steps specialised for `p = 1` ([`super::design::single`]).

use nalgebra::DMatrix;

use super::config::{Config, ControlLaw, Formulation};
use super::design::{block, by_order, keeps_gain_margin, single, Design, Warm, MARGIN_SCALES};
use super::safeguard::{self, Redesign, Verdict, Zeros};
use super::telemetry::{largest_root, EventKind, EventLog, FrozenLaw, FrozenLoop};
use crate::estimate::{split_theta, Estimator};
use crate::mimo::model::{self, block_companion, spectrum_inside, Region, SpectrumWorkspace, MAX_CHANNELS};
use crate::poly;
use crate::rng::Rng;
use crate::{Error, Result};

mod state;

/// Counts of every safeguard that acted (see the module docs of [`crate::adaptive`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Safeguards {
    /// Designs refused because `|h g|` (`σ_min(HG)`), or `|B̂(1)|` towards a set point,
    /// was below `hg_min`.
    pub small_hg: u64,
    /// Designs refused because a Riccati solve failed.
    pub riccati_failed: u64,
    /// Samples whose estimate `θ̂` was not finite (the estimator reset to the last finite
    /// estimate).
    pub nonfinite_estimate: u64,
    /// Designs whose estimated zeros were outside the stability region.
    pub unstable_zero: u64,
    /// Designs whose estimated zeros were stable but poorly damped near `z = -1`
    /// (outside the disc of `ringing_limit`), so that cheap control would ring.
    pub ringing_zero: u64,
    /// Samples whose estimated noise polynomial `Ĉ` (ARMAX) had zeros outside the unit
    /// circle: the design's filter used `C = I` (the ARX one) instead.
    pub unstable_noise_model: u64,
    /// Samples whose input was clipped to `|u| ≤ u_max`.
    pub saturated: u64,
    /// Samples whose input or filter state came out non-finite (`u = 0`, the state reset).
    pub nonfinite_control: u64,
    /// Continuous designs refused because their sampled compensator did not stabilise the
    /// model they were designed from.
    pub unstable_loop: u64,
    /// Samples whose design became the fallback design (a design was refused and the
    /// held one no longer stabilised the current model).
    pub fallback: u64,
    /// Samples in which the loop was opened (`u = 0`): a design was refused, the held one
    /// no longer stabilised the current model, and no fallback design did.
    pub open_loop: u64,
    /// Detuned designs (the LQ gain of `nmp_rho` in place of cheap control) refused
    /// because their loop with their own model was not stable with `B̂` scaled by
    /// `1/1.02` or `1.02` (`docs/conventions.md`, "Safeguards").
    pub fragile_design: u64,
}

impl Safeguards {
    /// Every count with its name (the names the Python layer and the studies use), in
    /// one order.
    pub fn named(&self) -> [(&'static str, u64); 12] {
        [
            ("small_hg", self.small_hg),
            ("riccati_failed", self.riccati_failed),
            ("nonfinite_estimate", self.nonfinite_estimate),
            ("unstable_zero", self.unstable_zero),
            ("ringing_zero", self.ringing_zero),
            ("unstable_noise_model", self.unstable_noise_model),
            ("saturated", self.saturated),
            ("nonfinite_control", self.nonfinite_control),
            ("unstable_loop", self.unstable_loop),
            ("fallback", self.fallback),
            ("open_loop", self.open_loop),
            ("fragile_design", self.fragile_design),
        ]
    }

    /// The count of a safeguard's kind (`None` for an alarm, which is not counted).
    #[inline(always)]
    fn count_mut(&mut self, kind: EventKind) -> Option<&mut u64> {
        Some(match kind {
            EventKind::SmallHg => &mut self.small_hg,
            EventKind::RiccatiFailed => &mut self.riccati_failed,
            EventKind::NonfiniteEstimate => &mut self.nonfinite_estimate,
            EventKind::UnstableZero => &mut self.unstable_zero,
            EventKind::RingingZero => &mut self.ringing_zero,
            EventKind::UnstableNoiseModel => &mut self.unstable_noise_model,
            EventKind::Saturated => &mut self.saturated,
            EventKind::NonfiniteControl => &mut self.nonfinite_control,
            EventKind::UnstableLoop => &mut self.unstable_loop,
            EventKind::Fallback => &mut self.fallback,
            EventKind::OpenLoop => &mut self.open_loop,
            EventKind::FragileDesign => &mut self.fragile_design,
            EventKind::Burst | EventKind::CovarianceWindup => return None,
        })
    }

    /// Add the counts of `o` to these (totals over several runs).
    pub fn add(&mut self, o: &Safeguards) {
        self.unstable_loop += o.unstable_loop;
        self.small_hg += o.small_hg;
        self.riccati_failed += o.riccati_failed;
        self.nonfinite_estimate += o.nonfinite_estimate;
        self.unstable_zero += o.unstable_zero;
        self.ringing_zero += o.ringing_zero;
        self.unstable_noise_model += o.unstable_noise_model;
        self.saturated += o.saturated;
        self.nonfinite_control += o.nonfinite_control;
        self.fallback += o.fallback;
        self.open_loop += o.open_loop;
        self.fragile_design += o.fragile_design;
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

/// The gains of the current continuous design of a single-channel controller, as
/// [`Controller::continuous_gains`] returns them: the delta model `A` (first column
/// `fcol`), `B = g`, and the compensator (31) gains `Kc` (33) and `Kf` (36).
#[derive(Clone, Copy, Debug)]
pub struct ContinuousGains<'a> {
    /// First column of the delta model's companion matrix `A` (`n` values).
    pub fcol: &'a [f64],
    /// The delta model's input vector `B = g` (`n` values).
    pub g: &'a [f64],
    /// The control gain `Kc` of (33) (`n` values), `u = Kc x̂`.
    pub kc: &'a [f64],
    /// The filter gain `Kf` of (36) (`n` values).
    pub kf: &'a [f64],
}

/// `(p, n)`, passed by value into `#[inline(always)]` code: [`Controller::step`]
/// passes literals for the common sizes, so every loop bound is a compile-time constant
/// there, and the run-time values otherwise (one implementation).
#[derive(Clone, Copy, Debug)]
struct CDims {
    p: usize,
    n: usize,
}

/// `$fast` with `$o` bound to the controller's [`CDims`] as literals for the common
/// sizes (each a copy with constant loop bounds), `$general` otherwise.
macro_rules! with_dims {
    ($c:ident, $o:ident => $fast:expr, $general:expr) => {
        match ($c.p, $c.n) {
            (1, 1) => { let $o = CDims { p: 1, n: 1 }; $fast }
            (1, 2) => { let $o = CDims { p: 1, n: 2 }; $fast }
            (1, 3) => { let $o = CDims { p: 1, n: 3 }; $fast }
            (1, 4) => { let $o = CDims { p: 1, n: 4 }; $fast }
            (1, 5) => { let $o = CDims { p: 1, n: 5 }; $fast }
            (1, 6) => { let $o = CDims { p: 1, n: 6 }; $fast }
            (2, 1) => { let $o = CDims { p: 2, n: 1 }; $fast }
            (2, 2) => { let $o = CDims { p: 2, n: 2 }; $fast }
            (2, 3) => { let $o = CDims { p: 2, n: 3 }; $fast }
            (3, 2) => { let $o = CDims { p: 3, n: 2 }; $fast }
            _ => $general,
        }
    };
}

/// How the current design runs (fixed by the formulation and the control law).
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

/// Workspaces of the model-level tests: the zero test and the sampled-loop test of
/// `p = 1` ([`single`]) or of `p > 1` ([`block`]); the other pair is empty.
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
struct TestWorkspaces {
    zero1: single::ZeroWorkspace,
    loop1: single::LoopWorkspace,
    zero: block::ZeroWorkspace,
    spectrum: SpectrumWorkspace,
    /// The stability test of the estimated `Ĉ` (ARMAX): Schur–Cohn scratch (`p = 1`),
    /// the block companion matrix and its spectrum (`p > 1`).
    noise_ws: Vec<f64>,
    noise_comp: Vec<f64>,
    noise_spec: SpectrumWorkspace,
    /// The model's input gain scaled for the gain-margin test of `p > 1` (`n p × p`,
    /// scratch).
    g_scaled: Vec<f64>,
}

impl TestWorkspaces {
    /// For `p` channels, the design order `n` and the estimated `B̂`'s order `nb` (the
    /// zero test runs on the delay-free `B̂`).
    fn new(p: usize, n: usize, nb: usize, nc: usize) -> Self {
        let one = p == 1;
        let k = if one || nc == 0 { 0 } else { p * nc };
        TestWorkspaces {
            zero1: single::ZeroWorkspace::new(if one { nb } else { 0 }),
            loop1: single::LoopWorkspace::new(if one { 2 * n } else { 0 }),
            zero: if one { block::ZeroWorkspace::new(0, 0) } else { block::ZeroWorkspace::new(p, nb) },
            spectrum: SpectrumWorkspace::new(if one { 0 } else { 2 * n * p }),
            noise_ws: vec![0.0; if one && nc > 0 { nc + 1 } else { 0 }],
            noise_comp: vec![0.0; k * k],
            noise_spec: SpectrumWorkspace::new(k),
            g_scaled: vec![0.0; if one { 0 } else { n * p * p }],
        }
    }
}

/// The adaptive controller: `y[t]` (`p` values) in, `u[t]` out.
///
/// Build it from a [`Config`] with [`Controller::new`] and call [`Controller::step`]
/// once per sample, after measuring `y[t]` and before applying `u[t]`; the controller
/// keeps everything else (estimate, design, filter state, warm starts) itself. Its
/// complete state is saved and restored through [`crate::state::Stateful`].
///
/// ```
/// use lqgltr::adaptive::{Config, Controller, Formulation};
/// use lqgltr::rng::Rng;
///
/// // plant y[t] = 0.9 y[t-1] + 0.5 u[t-1] + e[t], a 1st-order shift-form model
/// let mut ctl = Controller::new(Config::new(Formulation::Shift, 1.0, 1), 1)?;
/// let (mut noise, mut y, mut u) = (Rng::new(2), 0.0, [0.0]);
/// let mut sum_sq = 0.0;
/// for t in 0..2000 {
///     y = 0.9 * y + 0.5 * u[0] + 0.1 * noise.normal();
///     ctl.step(&[y], &mut u);
///     if t >= 1000 {
///         sum_sq += y * y;
///     }
/// }
/// // θ̂ = [a1, b1] of y[t] + a1 y[t-1] = b1 u[t-1]
/// let theta = ctl.theta();
/// assert!((theta[0] + 0.9).abs() < 0.05 && (theta[1] - 0.5).abs() < 0.05, "{theta:?}");
/// // the cheap-control loop is the minimum-variance one here: y[t] ≈ e[t], σe² = 0.01
/// let var = sum_sq / 1000.0;
/// assert!(var > 0.008 && var < 0.013, "{var}");
/// # Ok::<(), lqgltr::Error>(())
/// ```
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Controller {
    cfg: Config,
    p: usize,
    n: usize,
    nn: usize,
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
    x: Vec<f64>,
    m: Vec<f64>,
    ytil: Vec<f64>,
    uc: Vec<f64>,
    eps: Vec<f64>,
    hg: Vec<f64>,
    /// Warm starts for the Riccati solves (control, filter).
    warm_ctrl: Warm,
    warm_filt: Warm,
    /// An injected `θ̂` for this sample's redesign.
    theta_buf: Vec<f64>,
    tests: TestWorkspaces,
    /// The noise polynomial in the model's coordinates (`n` blocks): zero for a shift ARX
    /// model, `Cδ_k = binom(n, k) Ts⁻ᵏ I` of `C = I` for a delta ARX model (both set once),
    /// recomputed from `Θ̂` each sample for ARMAX.
    c_model: Vec<f64>,
    /// With a dead time (`delay > 0`): the estimate's `a` and `B̂` padded to the design
    /// order `n + delay` (`B̂` behind `delay` zero blocks; the columns of `Θ` as
    /// [`Design::set_model`] reads them), the delay-free `B̂` blocks in the design's
    /// layout (the zero test's), and the rows `H Φᵈ` of the cheap-control law (scratch).
    theta_pad: Vec<f64>,
    g_free: Vec<f64>,
    h_delay: Vec<f64>,
    /// The inputs `u[t], u[t-1], …, u[t-delay]` (`delay + 1` blocks of `p`; empty without
    /// a dead time): the estimator regresses on the one `delay` samples back.
    u_line: Vec<f64>,
    /// A pending fault injection ([`Controller::inject_theta`]): a test hook, not
    /// state — a stored state drops it (its flat vector keeps one length for the whole run).
    #[serde(skip)]
    injected: Option<Vec<f64>>,
    /// Set-point mode (`docs/tracking.md`): on with the offset term, or from the first
    /// [`Controller::step_reference`]; designs then need a regular `B̂(1)`.
    tracking: bool,
    /// The model's steady state `(x_ss, u_ss)` for the current set point (scratch).
    xss: Vec<f64>,
    uss: Vec<f64>,
    u_prev: Vec<f64>,
    t: u64,
    probe: Rng,
    /// How often each safeguard acted since the controller was built (module docs of
    /// [`crate::adaptive`]).
    pub safeguards: Safeguards,
    /// Every firing of a safeguard, with its sample and value: the last
    /// [`EventLog::RECENT`], or all of a run that records them. Diagnostics, not state.
    #[serde(skip)]
    events: EventLog,
    /// The value the refused candidate's `HĜ` test saw (scratch for the event).
    #[serde(skip, default = "not_a_number")]
    trigger: f64,
}

impl Controller {
    /// A controller at rest; `probe_seed` seeds the warm-up probing input.
    pub fn new(cfg: Config, probe_seed: u64) -> Result<Self> {
        cfg.validate()?;
        let (p, n) = (cfg.p, cfg.design_order());
        let nn = n * p;
        let delay = cfg.delay;
        let d = cfg.d();
        let law = match (cfg.form, cfg.controller) {
            (Formulation::Shift | Formulation::Delta, ControlLaw::Filter) => Law::Filter { delta_ts: cfg.form.delta_ts(cfg.ts) },
            (Formulation::Shift | Formulation::Delta, ControlLaw::Predictor) => {
                Law::Predictor { delta_ts: cfg.form.delta_ts(cfg.ts) }
            }
            (Formulation::Continuous, _) => Law::Compensator { reads_after_update: cfg.continuous_impl.reads_after_update() },
        };
        let theta0 = cfg.theta0.clone().unwrap_or_else(|| vec![0.0; d * p]);
        let p0 = DMatrix::identity(d, d) * cfg.p0;
        let est = cfg.estimator(&p0, &theta0)?;
        // the ARX noise polynomial C = I in the model's coordinates
        let mut c_model = vec![0.0; n * p * p];
        arx_noise_model(&mut c_model, p, n, cfg.form.delta_ts(cfg.ts));
        Ok(Controller {
            p,
            n,
            nn,
            law,
            est,
            theta_fixed: theta0.clone(),
            last_finite_theta: theta0,
            p0,
            design: Box::new(Design::zeros(p, n)),
            candidate: Box::new(Design::zeros(p, n)),
            have_design: false,
            x: vec![0.0; nn],
            m: vec![0.0; nn],
            ytil: vec![0.0; p],
            uc: vec![0.0; p],
            eps: vec![0.0; p],
            hg: vec![0.0; p * p],
            warm_ctrl: Warm::new(nn),
            warm_filt: Warm::new(nn),
            theta_buf: vec![0.0; d * p],
            tests: TestWorkspaces::new(p, n, cfg.order, cfg.nc),
            c_model,
            theta_pad: vec![0.0; if delay > 0 { 2 * nn * p } else { 0 }],
            g_free: vec![0.0; if delay > 0 { cfg.order * p * p } else { 0 }],
            h_delay: vec![0.0; if delay > 0 { 2 * nn * p } else { 0 }],
            u_line: vec![0.0; if delay > 0 { (delay + 1) * p } else { 0 }],
            injected: None,
            tracking: cfg.offset,
            xss: vec![0.0; nn],
            uss: vec![0.0; p],
            u_prev: vec![0.0; p],
            t: 0,
            probe: Rng::new(probe_seed ^ crate::rng::PROBE_SEED_XOR),
            safeguards: Safeguards::default(),
            events: EventLog::default(),
            trigger: f64::NAN,
            cfg,
        })
    }

    /// The configuration the controller was built with.
    pub fn config(&self) -> &Config {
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
        if self.cfg.estimate {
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
            return Err(Error::Shape(if self.p == 1 {
                format!("theta has {} entries, expected {} (2*order + nc + offset)", theta.len(), self.cfg.n_params())
            } else {
                format!("theta has {} entries, expected d × p = {}", theta.len(), self.cfg.n_params())
            }));
        }
        Ok(())
    }

    /// Replace `Θ̂` (`Shape` / `NonFinite` for a bad one).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        self.check_len(theta)?;
        if self.cfg.estimate {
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

    /// `true` once a design has been accepted (before that the control law applies `u = 0`).
    pub fn has_design(&self) -> bool {
        self.have_design
    }

    /// The safeguard events kept ([`EventLog`]): by default the last
    /// [`EventLog::RECENT`].
    pub fn events(&self) -> &EventLog {
        &self.events
    }

    /// The event log, to record every event of a run ([`EventLog::record_all`]), take
    /// the events out or add an alarm's. A restored state keeps the controller's log (the
    /// log is the controller's history, not part of its state).
    pub fn events_mut(&mut self) -> &mut EventLog {
        &mut self.events
    }

    /// Move the event log out (for a restore that keeps it).
    pub(crate) fn take_events(&mut self) -> EventLog {
        std::mem::take(&mut self.events)
    }

    /// The samples stepped so far (the 1-based sample of the last step).
    pub fn samples(&self) -> u64 {
        self.t
    }

    /// The estimator's prediction error `ε[t]` of the last sample (`p` values; zeros
    /// without estimation).
    pub fn prediction_error(&self) -> &[f64] {
        &self.eps
    }

    /// The frozen loop of the current design ([`FrozenLoop`]: its model and the linear
    /// compensator `y → u` it applies, in shift units); `None` without a design.
    pub fn frozen_loop(&self) -> Option<FrozenLoop> {
        if !self.have_design {
            return None;
        }
        let ts = self.cfg.ts;
        Some(match self.law {
            Law::Filter { delta_ts } => self.design.frozen_loop(FrozenLaw::Filter, delta_ts),
            Law::Predictor { delta_ts } => self.design.frozen_loop(FrozenLaw::Predictor, delta_ts),
            Law::Compensator { reads_after_update } => {
                self.design.frozen_loop(FrozenLaw::Compensator { reads_after_update }, Some(ts))
            }
        })
    }

    /// Count a safeguard and log its event (`value`: what triggered it, NaN if nothing
    /// single did) if the log keeps events.
    #[inline(always)]
    pub(crate) fn fire(&mut self, kind: EventKind, value: f64) {
        if self.events.keeps() {
            self.fire_logged(kind, value);
        } else if let Some(count) = self.safeguards.count_mut(kind) {
            *count += 1;
        }
    }

    /// [`Self::fire`] with the event logged.
    #[cold]
    #[inline(never)]
    fn fire_logged(&mut self, kind: EventKind, value: f64) {
        // alarms are not safeguards: not counted, logged only
        if let Some(count) = self.safeguards.count_mut(kind) {
            *count += 1;
        }
        self.events.push(self.t, kind, value);
    }

    /// The largest root of the candidate's delay-free `B̂` in the formulation's measure
    /// (module docs of [`super::telemetry`]).
    #[cold]
    #[inline(never)]
    fn zero_measure(&self) -> f64 {
        let (p, n) = (self.p, self.cfg.order);
        let blocks = if self.cfg.delay > 0 { &self.g_free[..n * p * p] } else { &self.candidate.g[..n * p * p] };
        let ts = self.cfg.ts;
        match self.cfg.form {
            // |z| of a real root without hypot (the closed-form roots of one channel)
            Formulation::Shift => largest_root(blocks, p, |z| if z.im == 0.0 { z.re.abs() } else { z.re.hypot(z.im) }),
            Formulation::Delta => largest_root(blocks, p, |g| {
                let re = 1.0 + ts * g.re;
                if g.im == 0.0 { re.abs() } else { re.hypot(ts * g.im) }
            }),
            Formulation::Continuous => largest_root(blocks, p, |g| g.re),
        }
    }

    /// The current control gain (`p × N`, row-major): `Kc = L F` acting on `x̂[t|t]`
    /// (shift / delta), or `Kc` of (33) (continuous).
    ///
    /// With `ρ = 0` this is the cheap-control (LTR) gain (12), `Kc = -(HG)⁻¹ HF`, of the
    /// innovation-form model (38)-(40); [`Controller::filter_gain`] is its predictor gain
    /// `Kp = c - a`. For a fixed shift-form ARX estimate `θ = (a1, a2, b1, b2)`
    /// (`F = [[-a1, 1], [-a2, 0]]`, `G = (b1, b2)`, `H = (1, 0)`):
    ///
    /// ```
    /// use lqgltr::adaptive::{Config, Controller, Formulation};
    ///
    /// let (a1, a2, b1, b2) = (-1.2, 0.4, 0.1, 0.07);
    /// let mut cfg = Config::new(Formulation::Shift, 0.5, 2);
    /// cfg.theta0 = Some(vec![a1, a2, b1, b2]);
    /// cfg.estimate = false; // keep θ̂ = θ0
    /// let mut ctl = Controller::new(cfg, 1)?;
    /// ctl.step(&[0.0], &mut [0.0]); // the first sample designs
    /// assert!(ctl.has_design());
    /// let (kc, kp) = (ctl.control_gain(), ctl.filter_gain());
    /// let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(x, y)| (x - y).abs() < 1e-12);
    /// assert!(close(&kc, &[a1 / b1, -1.0 / b1]), "{kc:?}"); // -(1/b1) (-a1, 1)
    /// assert!(close(&kp, &[-a1, -a2]), "{kp:?}");
    /// # Ok::<(), lqgltr::Error>(())
    /// ```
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

    /// The gains of the current continuous design (`None` before the first design and
    /// for the shift and delta formulations): what the hybrid simulation runs in
    /// continuous time. `fcol` is the first block column of `A` (`nn × p`), `g` is `B`
    /// (`nn × p`), `kc` (33) `p × nn`, `kf` (36) `nn × p`, all row-major.
    pub fn continuous_gains(&self) -> Option<ContinuousGains<'_>> {
        match self.law {
            Law::Compensator { .. } if self.have_design => {
                let d = &self.design;
                Some(ContinuousGains { fcol: &d.fcol, g: &d.g, kc: &d.kc, kf: &d.kf })
            }
            _ => None,
        }
    }

    /// Build the candidate design from `Θ̂` and apply the policy of [`safeguard`]: the
    /// candidate replaces the current design, the current one stays, or the loop opens
    /// (no design; `u = 0` and the filter state cleared). Allocation-free for ARX models
    /// with `p ≤ 2` (the per-sample hot path) but for the continuous fallback.
    #[inline(always)]
    fn redesign(&mut self, o: CDims) {
        match safeguard::decide(&mut Step { c: self, o }) {
            Verdict::Accept | Verdict::Fallback => {
                std::mem::swap(&mut self.design, &mut self.candidate);
                self.have_design = true;
            }
            Verdict::Hold => {}
            Verdict::OpenLoop => self.open_loop(),
        }
    }

    /// Drop the current design: no design stabilises the current model.
    #[cold]
    #[inline(never)]
    fn open_loop(&mut self) {
        self.have_design = false;
        self.x.fill(0.0);
        self.warm_ctrl.clear();
        self.warm_filt.clear();
    }

    /// Steps 2-3: the estimator update (the input recorded last is `u[t-1]`), then the
    /// redesign. Writes the probing input `u[t]` to `probe` and returns `true` while the
    /// warm-up lasts.
    pub fn update_design(&mut self, y: &[f64], probe: &mut [f64]) -> bool {
        assert!(y.len() == self.p && probe.len() == self.p, "y and probe must have p entries");
        with_dims!(self, o => self.update_design_dims(o, y, probe), self.update_design_general(y, probe))
    }

    #[inline(never)]
    fn update_design_general(&mut self, y: &[f64], probe: &mut [f64]) -> bool {
        self.update_design_dims(CDims { p: self.p, n: self.n }, y, probe)
    }

    #[inline(always)]
    fn update_design_dims(&mut self, o: CDims, y: &[f64], probe: &mut [f64]) -> bool {
        self.t += 1;
        if self.cfg.estimate {
            // the regressor's input: u[t-1], or u[t-1-delay] behind a dead time
            let u_est = if self.u_line.is_empty() { &self.u_prev[..] } else { &self.u_line[self.cfg.delay * o.p..] };
            if o.p == 1 {
                self.eps[0] = self.est.update(y[0], u_est[0]);
            } else {
                self.est.update_channels(y, u_est, &mut self.eps);
            }
        }
        self.redesign(o);
        if (self.t as usize) <= self.cfg.warmup {
            for v in probe[..o.p].iter_mut() {
                *v = self.cfg.excitation * self.probe.normal();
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
        self.u_prev.copy_from_slice(u);
        if !self.u_line.is_empty() {
            let k = self.u_line.len() - self.p;
            self.u_line.copy_within(0..k, self.p);
            self.u_line[..self.p].copy_from_slice(u);
        }
    }

    /// One full adaptive sample: `y[t]` in, `u[t]` written to `u` (length `p` each),
    /// the regulator (`r = 0`). Saturation clips every channel to `|u_i| ≤ u_max` (one
    /// count per sample). Panics unless `y` and `u` have `p` entries.
    pub fn step(&mut self, y: &[f64], u: &mut [f64]) {
        self.step_sizes::<false>(y, &[], u)
    }

    /// One sample towards the set point `r[t]` (`p` values; `docs/tracking.md`): the law
    /// regulates the deviation from the current model's steady state for `y = r`,
    /// `u[t] = u_ss + Kc (x̂ − x_ss)`, with the filter run on `y − r`. Switches the
    /// controller to set-point mode for good (designs then need a regular `B̂(1)`); with
    /// the offset term it is in that mode from the start. Panics unless `y`, `r` and `u`
    /// have `p` entries.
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
        self.design.set_steady_input_inverse(self.cfg.form.delta_ts(self.cfg.ts));
    }

    /// `true` in set-point mode (the offset term, or after [`Self::step_reference`]).
    pub fn tracking(&self) -> bool {
        self.tracking
    }

    #[inline(always)]
    fn step_sizes<const TRACK: bool>(&mut self, y: &[f64], r: &[f64], u: &mut [f64]) {
        assert!(y.len() == self.p && u.len() == self.p, "y and u must have p entries");
        with_dims!(self, o => self.step_dims::<TRACK>(o, y, r, u), self.step_general::<TRACK>(y, r, u))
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
        // either: it takes the non-finite path below (u = 0, the state reset, counted in
        // `nonfinite_control`) instead of being carried for hundreds of samples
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
            let delta_ts = self.cfg.form.delta_ts(self.cfg.ts);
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
            self.fire(EventKind::NonfiniteControl, f64::NAN);
            u.fill(0.0);
            self.x.fill(0.0);
        }
        let mut clipped = false;
        let mut unclipped = 0.0f64;
        for v in u.iter_mut() {
            let (s, c) = saturate(*v, self.cfg.u_max);
            if c {
                unclipped = unclipped.max(v.abs());
            }
            *v = s;
            clipped |= c;
        }
        if clipped {
            self.fire(EventKind::Saturated, unclipped);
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
                        self.x[r] = match delta_ts {
                            None => self.m[r] + block_row(&d.g, r, p, ud), // x̂[t+1|t] = F x̂[t|t] + G u  (3)
                            Some(_) if p == 1 => self.m[r] + s * d.g[r] * ud[0], // (22): m + (Ts gδ) u
                            Some(_) => self.m[r] + s * block_row(&d.g, r, p, ud), // (22)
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
                self.fire(EventKind::NonfiniteControl, f64::NAN);
                self.x.fill(0.0);
            }
        }
        self.record_input(u);
    }
}

/// NaN: the default of a scratch value a stored state does not carry.
fn not_a_number() -> f64 {
    f64::NAN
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

/// One redesign of a [`Controller`] with the dimensions `o` (compile-time constants
/// in the specialised steps): the p × p steps that [`safeguard::decide`] orders.
struct Step<'a> {
    c: &'a mut Controller,
    o: CDims,
}

impl Step<'_> {
    /// Does the candidate's sampled compensator (`held`: the current design's) stabilise
    /// the candidate's model? The test of the plant size's kernels.
    #[inline(always)]
    fn sampled_loop_stable(&mut self, held: bool) -> bool {
        let c = &mut *self.c;
        let (ts, imp, p) = (c.cfg.ts, c.cfg.continuous_impl, self.o.p);
        let comp = if held { &c.design } else { &c.candidate };
        let model = (&c.candidate.fcol[..], &c.candidate.g[..]);
        match c.law {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => {
                let predictor = matches!(c.law, Law::Predictor { .. });
                let law = comp.law_gains();
                if p == 1 {
                    single::law_loop_stable(model, &law, delta_ts, predictor, &mut c.tests.loop1)
                } else {
                    block::law_loop_stable(model, &law, p, delta_ts, predictor, &mut c.tests.spectrum)
                }
            }
            Law::Compensator { .. } if p == 1 => single::sampled_loop_stable(&c.candidate, comp, ts, 1.0, imp, &mut c.tests.loop1),
            Law::Compensator { .. } => block::sampled_loop_stable(&c.candidate, comp, ts, 1.0, imp, &mut c.tests.spectrum),
        }
    }
}

impl Redesign for Step<'_> {
    #[inline(always)]
    fn config(&self) -> &Config {
        &self.c.cfg
    }

    #[inline(always)]
    fn fire(&mut self, kind: EventKind) {
        let c = &mut *self.c;
        if !c.events.keeps() {
            if let Some(count) = c.safeguards.count_mut(kind) {
                *count += 1;
            }
            return;
        }
        step_event(c, kind);
    }

    #[inline(always)]
    fn load_estimate(&mut self) -> bool {
        let c = &mut *self.c;
        let theta: &[f64] = match c.injected.take() {
            Some(t) => {
                c.theta_buf.copy_from_slice(&t);
                &c.theta_buf
            }
            None if c.cfg.estimate => c.est.theta(),
            None => &c.theta_fixed,
        };
        // finite iff Σ (θ_i - θ_i) is 0: NaN for any NaN or infinity, one pass, no branch per entry
        #[allow(clippy::eq_op)] // `v - v` is the finiteness test itself, not a slip
        let finite = theta.iter().fold(0.0, |s, v| s + (v - v)) == 0.0;
        if !finite {
            return false;
        }
        copy_small(&mut c.last_finite_theta, theta);
        true
    }

    // rare (a non-finite estimate): out of line, so that the per-sample redesign does
    // not carry the estimator's construction
    #[cold]
    #[inline(never)]
    fn restore_last_finite(&mut self) {
        let c = &mut *self.c;
        if c.cfg.estimate {
            if let Ok(e) = c.cfg.estimator(&c.p0, &c.last_finite_theta) {
                c.est = e;
            }
        } else {
            c.theta_fixed.copy_from_slice(&c.last_finite_theta);
        }
    }

    #[inline(always)]
    fn build_model(&mut self) -> bool {
        let (c, CDims { p, n }) = (&mut *self.c, self.o);
        let ts = c.cfg.ts;
        let d = c.theta_buf.len() / p;
        let theta: &[f64] = &c.last_finite_theta;
        let delta_ts = c.cfg.form.delta_ts(ts);
        let nc = c.cfg.nc;
        let orders = c.cfg.orders();
        let pp = p * p;
        // the noise polynomial in the model's coordinates (n blocks)
        // (ARX: constant, set in `new` — zero in shift form, the binomial Cδ of C = I in delta form)
        let mut noise_stable = true;
        match delta_ts {
            _ if nc == 0 => {}
            None => {
                let (_, _, cm) = split_theta(theta, orders);
                noise_stable = noise_polynomial_stable(&cm, p, nc, &mut c.tests);
                c.c_model[..nc * pp].copy_from_slice(&cm);
            }
            Some(_) if p == 1 => {
                // C_δ(γ) = Ts⁻ⁿ C(1 + Ts γ) with C(q) = qⁿ + c1 qⁿ⁻¹ + … padded to n
                let (al, be, ga) = split_theta(theta, orders);
                let (_, _, mut cm) = poly::delta_to_shift(&al, &be, &ga, ts);
                noise_stable = noise_polynomial_stable(&cm, p, nc, &mut c.tests);
                cm.resize(n, 0.0);
                let cd = poly::shift_to_delta(&cm, &[], &[], ts).0;
                c.c_model.copy_from_slice(&cd);
            }
            Some(_) => {
                // C_δ(γ) = Ts⁻ⁿ C(1 + Ts γ), C padded to n (shift C from the estimate)
                let (al, be, ga) = split_theta(theta, orders);
                let (_, _, mut cm) = model::delta_to_shift(&al, &be, &ga, p, ts);
                noise_stable = noise_polynomial_stable(&cm, p, nc, &mut c.tests);
                cm.resize(n * pp, 0.0);
                let cd = model::shift_to_delta_monic(&cm, p, ts, false);
                c.c_model.copy_from_slice(&cd);
            }
        }
        if !noise_stable {
            // the filter of an unstable Ĉ diverges (its poles are Ĉ's zeros): the
            // design's filter is the ARX one, C = I (shift: zero; delta: the binomial Cδ)
            c.safeguards.unstable_noise_model += 1;
            c.events.push(c.t, EventKind::UnstableNoiseModel, f64::NAN);
            arx_noise_model(&mut c.c_model, p, n, delta_ts);
        }
        let cand = &mut c.candidate;
        let delay = c.cfg.delay;
        if delay == 0 {
            cand.set_model(theta, p, n, d, &c.c_model);
        } else if p == 1 {
            let n_est = orders.na;
            if !cand.set_delayed_scalar_model(theta, n_est, delay, delta_ts, &c.c_model) {
                return false;
            }
            copy_small(&mut c.g_free[..n_est], &theta[n_est..2 * n_est]);
        } else if !delayed_model(theta, orders, delay, delta_ts, &mut c.theta_pad, &mut c.g_free) {
            return false;
        } else {
            cand.set_model(&c.theta_pad, p, n, 2 * n * p, &c.c_model);
        }
        if orders.offset {
            for (i, dh) in cand.dhat.iter_mut().enumerate() {
                *dh = theta[i * d + d - 1]; // the offset term, last in each column
            }
        }
        // HG in shift units: B̂1, or Ts β̂1; behind a dead time the first Markov
        // parameter H Φᵈ Γ of the delayed model, which is the delay-free model's (the
        // first non-zero block of B̂ padded with `delay` zero blocks; docs/dead_time.md)
        let s = delta_ts.unwrap_or(1.0);
        let g0 = if delay == 0 { &cand.g[..pp] } else { &c.g_free[..pp] };
        for (h, g) in c.hg[..pp].iter_mut().zip(g0.iter()) {
            *h = s * g;
        }
        let (hg_min, max_cond) = (c.cfg.hg_min, c.cfg.max_cond);
        if p == 1 {
            // |h ĝ| ≥ hg_min, and B̂(1) towards a set point (the steady state divides by it)
            let hg = c.hg[0];
            if !(hg.abs() >= hg_min) || hg == 0.0 {
                c.trigger = hg.abs();
                return false;
            }
            cand.linv[0] = 1.0 / hg;
            if c.tracking {
                let b1 = single::static_input_gain(&cand.g[..n], delta_ts);
                if !(b1.abs() >= hg_min) || b1 == 0.0 {
                    c.trigger = b1.abs();
                    return false;
                }
            }
            return true;
        }
        if !regular(&c.hg, p, hg_min, max_cond) || !block::invert(&c.hg, p, &mut cand.linv) {
            c.trigger = block::sv_extremes(&c.hg, p).0;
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
            if !regular(&b1[..pp], p, hg_min, max_cond) || !block::invert(&c.hg, p, &mut cand.b1inv) {
                c.trigger = block::sv_extremes(&b1[..pp], p).0;
                return false;
            }
        }
        true
    }

    #[inline(always)]
    fn zeros(&mut self) -> Zeros {
        let (c, CDims { p, n }) = (&mut *self.c, self.o);
        let (ts, ringing) = (c.cfg.ts, c.cfg.ringing_limit);
        if c.cfg.delay > 0 {
            return delayed_zeros(c, p, ts, ringing);
        }
        if p == 1 {
            return c.cfg.form.zeros(&c.candidate.g[..n], ts, ringing, &mut c.tests.zero1);
        }
        let g = &c.candidate.g[..];
        let pp = p * p;
        let cand = &c.candidate;
        // (HG)⁻¹ is in cand.linv; β1⁻¹ = Ts (Ts β1)⁻¹
        let s = c.cfg.form.delta_ts(ts).unwrap_or(1.0);
        let mut b1inv = [0.0; 4];
        let b1inv: &[f64] = if pp <= 4 {
            for (o, v) in b1inv.iter_mut().zip(&cand.linv[..pp]) {
                *o = s * v;
            }
            &b1inv[..pp]
        } else {
            &cand.linv.iter().map(|v| s * v).collect::<Vec<_>>()
        };
        block::zeros(c.cfg.form, g, b1inv, p, n, ts, ringing, &mut c.tests.zero)
    }

    #[inline(always)]
    fn gains(&mut self, rho: f64) -> bool {
        let c = &mut *self.c;
        let CDims { p, n } = self.o;
        let pp = p * p;
        let cand = &mut c.candidate;
        match c.law {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => {
                if rho == 0.0 {
                    // (12)/(24): L = -(HG)⁻¹ [I 0 …]
                    for v in cand.linv[..pp].iter_mut() {
                        *v = -*v;
                    }
                    cand.cheap = true;
                    if c.cfg.delay > 0 {
                        // behind a dead time: L = -(H Φᵈ Γ)⁻¹ H Φᵈ, the (d+1)-step-ahead
                        // prediction made zero (docs/dead_time.md)
                        cand.delayed_cheap_gain(c.cfg.delay, delta_ts, &mut c.h_delay);
                    }
                    true
                } else if p == 1 {
                    cand.cheap = false;
                    let (fc, g, l) = (&cand.fcol[..n], &cand.g[..n], &mut cand.l[..n]);
                    by_order!(n, single::lq_row, (fc, g, delta_ts, rho, &mut c.warm_ctrl, l))
                } else {
                    cand.cheap = false;
                    block::lq_gain(cand, delta_ts, rho, &mut c.warm_ctrl)
                }
            }
            Law::Compensator { .. } => {
                cand.cheap = false;
                cand.fallback = false;
                let (wc, wf) = (&mut c.warm_ctrl, &mut c.warm_filt);
                if p == 1 {
                    by_order!(n, single::continuous_design, (&mut **cand, rho, c.cfg.mu, c.cfg.ts, wc, wf))
                } else {
                    block::continuous_design(cand, rho, c.cfg.mu, c.cfg.ts, wc, wf)
                }
            }
        }
    }

    #[inline(always)]
    fn loop_stable(&mut self) -> bool {
        self.sampled_loop_stable(false)
    }

    #[inline(never)]
    fn loop_robust(&mut self) -> bool {
        let c = &mut *self.c;
        let p = self.o.p;
        let delta_ts = match c.law {
            Law::Filter { delta_ts } | Law::Predictor { delta_ts } => delta_ts,
            Law::Compensator { .. } => {
                // the compensator's loop with the model's input gain scaled by 1/g and g
                let (ts, imp, cand) = (c.cfg.ts, c.cfg.continuous_impl, &c.candidate);
                return MARGIN_SCALES.into_iter().all(|s| {
                    if p == 1 {
                        single::sampled_loop_stable(cand, cand, ts, s, imp, &mut c.tests.loop1)
                    } else {
                        block::sampled_loop_stable(cand, cand, ts, s, imp, &mut c.tests.spectrum)
                    }
                });
            }
        };
        let predictor = matches!(c.law, Law::Predictor { .. });
        let cand = &c.candidate;
        let law = cand.law_gains();
        if p == 1 {
            return single::law_loop_robust((&cand.fcol, &cand.g), &law, delta_ts, predictor, &mut c.tests.loop1);
        }
        let TestWorkspaces { g_scaled, spectrum, .. } = &mut c.tests;
        keeps_gain_margin(&cand.g, g_scaled, |g| block::law_loop_stable((&cand.fcol, g), &law, p, delta_ts, predictor, spectrum))
    }

    #[inline(always)]
    fn has_design(&self) -> bool {
        self.c.have_design
    }

    fn held_stable(&mut self) -> bool {
        self.sampled_loop_stable(true)
    }

    /// The fallback design of the candidate's model: shift / delta, the LQ gain of
    /// `ρ = max(rho, nmp_rho)` (none when that is 0); continuous, the LQ compensator of
    /// `rho`. Towards a set point with the inverse of that model's `B̂(1)` (zeros when it
    /// is singular: `u_ss = 0`), so that the steady state is the fallback model's own
    /// (`p = 1` divides by `B̂(1)` itself).
    fn fallback(&mut self, rho: f64) -> bool {
        let p = self.o.p;
        let built = if self.c.law.discrete().is_some() {
            let rho = rho.max(self.c.cfg.nmp_rho);
            rho > 0.0 && self.gains(rho)
        } else {
            let c = &mut *self.c;
            let (ts, imp) = (c.cfg.ts, c.cfg.continuous_impl);
            let built = if p == 1 {
                single::lq_compensator(&mut c.candidate, rho, ts, imp)
            } else {
                block::lq_compensator(&mut c.candidate, rho, ts, imp)
            };
            c.candidate.fallback = built;
            built
        };
        let c = &mut *self.c;
        if built && c.tracking && p > 1 {
            c.candidate.set_steady_input_inverse(c.cfg.form.delta_ts(c.cfg.ts));
        }
        built
    }

}

/// A safeguard of the redesign fired and the log keeps events: count it and log it with
/// the value that triggered it.
#[cold]
#[inline(never)]
fn step_event(c: &mut Controller, kind: EventKind) {
    let value = match kind {
        EventKind::SmallHg => c.trigger,
        EventKind::UnstableZero | EventKind::RingingZero => c.zero_measure(),
        _ => f64::NAN,
    };
    c.trigger = f64::NAN;
    c.fire_logged(kind, value);
}

/// [`Redesign::zeros`] behind a dead time: the zeros of the delay-free `B̂` (the
/// delay adds poles at `z = 0` and leading zero coefficients to the padded `g`, no
/// zeros), `g_free` of order `cfg.order`.
#[cold]
#[inline(never)]
fn delayed_zeros(c: &mut Controller, p: usize, ts: f64, ringing: f64) -> Zeros {
    let n = c.cfg.order;
    if p == 1 {
        return c.cfg.form.zeros(&c.g_free[..n], ts, ringing, &mut c.tests.zero1);
    }
    let s = c.cfg.form.delta_ts(ts).unwrap_or(1.0);
    let b1inv: Vec<f64> = c.candidate.linv[..p * p].iter().map(|v| s * v).collect();
    block::zeros(c.cfg.form, &c.g_free, &b1inv, p, n, ts, ringing, &mut c.tests.zero)
}

/// The estimate `theta` (the delay-free model of `orders`, for the input `u[t-delay]`)
/// as the model with its `delay` delay states, in the columns [`Design::set_model`]
/// reads (`out`, `2 (n + delay) p` per channel; `docs/dead_time.md`). Shift:
/// `Ā(q⁻¹) = A(q⁻¹)` padded with zero blocks to `n + delay`, `q⁻ᵈ B(q⁻¹)` — `B̂` behind
/// `delay` zero blocks. Delta (42) of the padded shift model: `Ā(q) = qᵈ A(q)` and
/// `B̄(q) = B(q)` in positive powers, so `Āδ(γ) = (γ + 1/Ts)ᵈ Aδ(γ)` and
/// `B̄δ(γ) = Ts⁻ᵈ Bδ(γ)` (`β̂` behind `delay` zero blocks, scaled): `delay` products
/// with `γ + 1/Ts`, no round trip through the shift form. `g_free` gets the delay-free
/// `B̂` (`β̂`) blocks in the design's layout. `false` when the model is not finite.
#[inline(never)]
pub(super) fn delayed_model(theta: &[f64], orders: crate::estimate::Orders, delay: usize, delta_ts: Option<f64>, out: &mut [f64], g_free: &mut [f64]) -> bool {
    let (p, n) = (orders.p, orders.na);
    let (pp, big) = (p * p, n + delay);
    let (d_in, d_out) = (theta.len() / p, 2 * big * p);
    for r in 0..p {
        let col = &theta[r * d_in..(r + 1) * d_in];
        let o = &mut out[r * d_out..(r + 1) * d_out];
        o.fill(0.0);
        for k in 0..n {
            g_free[k * pp + r * p..k * pp + r * p + p].copy_from_slice(&col[(n + k) * p..(n + k + 1) * p]);
        }
        o[..n * p].copy_from_slice(&col[..n * p]);
        let b_out = &mut o[(big + delay) * p..(big + delay + n) * p];
        b_out.copy_from_slice(&col[n * p..2 * n * p]);
        if let Some(ts) = delta_ts {
            let scale = ts.powi(-(delay as i32));
            for v in b_out.iter_mut() {
                *v *= scale;
            }
            // row r of Āδ = (γ + 1/Ts)ᵈ Aδ: coefficient k of γ^(deg-k), the leading
            // one the unit row e_r; each product raises the degree by one:
            // new_k = old_k + old_(k-1) / Ts, from the highest k down
            let c = 1.0 / ts;
            for step in 0..delay {
                let deg = n + step;
                for k in (1..=deg + 1).rev() {
                    for cc in 0..p {
                        let prev = if k == 1 { f64::from(u8::from(cc == r)) } else { o[(k - 2) * p + cc] };
                        let cur = if k <= deg { o[(k - 1) * p + cc] } else { 0.0 };
                        o[(k - 1) * p + cc] = cur + c * prev;
                    }
                }
            }
        }
    }
    out.iter().all(|v| v.is_finite())
}

/// Are the zeros of `det Ĉ(z)` of the estimate (shift coefficients `cm`, `nc` blocks of
/// `p × p`) inside the unit circle? The filter (4)-(6) of the innovation form (38)-(39)
/// has them as its poles (`F - kp h` is the companion matrix of `Ĉ`).
#[cold]
fn noise_polynomial_stable(cm: &[f64], p: usize, nc: usize, w: &mut TestWorkspaces) -> bool {
    if cm[..nc * p * p].iter().any(|v| !v.is_finite()) {
        return false;
    }
    if p == 1 {
        return poly::schur_stable_monic(&cm[..nc], 1.0, &mut w.noise_ws);
    }
    block_companion(&cm[..nc * p * p], p, 1.0, 0.0, &mut w.noise_comp);
    spectrum_inside(&w.noise_comp, p * nc, Region::Disc(1.0), &mut w.noise_spec)
}

/// The noise polynomial `C = I` in the model's coordinates (`n` blocks): zero in shift
/// form, the binomial `Cδ_k = binom(n, k) Ts⁻ᵏ I` in delta form (the scalar map of
/// `C(q) = qⁿ` on the diagonal). Set once for an ARX model; for ARMAX, in place of an
/// unstable `Ĉ`.
#[cold]
fn arx_noise_model(c_model: &mut [f64], p: usize, n: usize, delta_ts: Option<f64>) {
    c_model.iter_mut().for_each(|v| *v = 0.0);
    if let Some(ts) = delta_ts {
        let cd = poly::shift_to_delta(&vec![0.0; n], &[], &[], ts).0;
        for (k, v) in cd.iter().enumerate() {
            for i in 0..p {
                c_model[k * p * p + i * p + i] = *v;
            }
        }
    }
}

/// The rule a design's `p × p` input matrix (`HG`, and `B̂(1)` towards a set point) must
/// meet: `σ_min ≥ hg_min`, not zero, and `cond ≤ max_cond` (the single-channel rule
/// `|b̂1| ≥ hg_min` for `p = 1`); `false` for non-finite entries.
#[inline(always)]
fn regular(m: &[f64], p: usize, hg_min: f64, max_cond: f64) -> bool {
    let (smin, smax) = block::sv_extremes(m, p);
    smin >= hg_min && smin != 0.0 && smax <= max_cond * smin
}

/// `x̂ ← Φ x̂ + Γ y` (the ZOH of (31)); `m` is scratch.
fn zoh_update(d: &Design, y: &[f64], x: &mut [f64], m: &mut [f64]) {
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
