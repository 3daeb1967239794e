//! The certainty-equivalence adaptive LQG/LTR loop (paper section 6, `docs/conventions.md`), one sample at a time.
//!
//! At sample `t` the [`Controller`]:
//! 1. receives `y[t]`;
//! 2. updates the estimator from the regressor of data before `t` ([`crate::estimate`]);
//! 3. maps `θ̂[t]` to the innovation-form model (38)-(40) in the chosen formulation and
//!    redesigns the gains: the closed-form cheap-control gain (12)/(24) for `ρ = 0`, or a
//!    Riccati solve warm-started from the previous sample's solution for `ρ > 0`;
//! 4. runs the filter and computes `u[t] = Kc x̂[t|t]`, with the safeguards below;
//! 5. (in [`simulate`]) accumulates streaming statistics.
//!
//! # How the filter is run
//!
//! The model is the innovation form (38)-(40) with predictor gain `kp = c - a` (shift) or
//! its delta counterpart. Every control gain used here has the form `Kc = L F`
//! (eq. (12): `L = -(HG)⁻¹H`; LQ: `L = -(ρ + GᵀXG)⁻¹GᵀX`; eq. (24): `F = I + Ts Fδ`), so
//! `u[t] = Kc x̂[t|t] = L (F x̂[t|t])` and `F x̂[t|t] = F x̂[t|t-1] + Kp ỹ[t]` (eqs (6), (4):
//! `Kp = F Kf`). The loop therefore propagates `m[t] = F x̂[t|t]` and never needs `Kf`
//! itself, which is not unique when `F` is singular:
//! - shift:  `m = F x̂ + kp ỹ`,  `u = L m`,  `x̂[t+1|t] = m + g u`            (3), (7), (11)
//! - delta:  `m = x̂ + Ts (Fδ x̂ + kpδ ỹ)`, `u = L m`, `x̂[t+1|t] = m + Ts gδ u`   (21)-(22)
//!
//! with `ỹ = y[t] - h x̂[t|t-1]`. For the continuous formulation the compensator (31)
//! `x̂' = (A + B Kc - Kf C) x̂ + Kf y`, `u = Kc x̂` (Kc from (32)-(33), Kf from (35)-(36))
//! is discretised exactly by ZOH over one sampling period:
//! `x̂[t+1] = Φ x̂[t] + Γ y[t]`, `u[t] = Kc x̂[t]`.
//!
//! # Safeguards
//!
//! Each is counted in [`Safeguards`]. When a new design is refused the loop holds the
//! last good design ("hold"); before any good design exists it applies `u = 0`.
//! - `small_hg`: `|h g|` (`|b̂1|`, or `Ts |β̂1|` in delta/continuous form) below
//!   `hg_min` — the cheap-control gain would blow up. Hold.
//! - `riccati_failed`: a Riccati solve failed (no stabilising solution / no convergence).
//!   Hold.
//! - `nonfinite_estimate`: `θ̂` not finite. The estimator is reset to the last finite
//!   estimate and `P0`; hold.
//! - `unstable_zero`: the estimated zeros are outside the stability region. With
//!   `ρ = 0` the cheap-control gain would cancel them (perfect recovery impossible), so
//!   the design switches to the LQ gain for `ρ = nmp_rho` (default `1e-4`), which does
//!   not cancel them and stays stabilising; `nmp_rho = 0` refuses the design (hold).
//!   With `ρ > 0` the LQ design is used as it is (counted only).
//! - `saturated`: `|u| > u_max`; `u` is clipped and the clipped value is what the plant
//!   and the estimator see.
//! - `nonfinite_control`: `u` came out non-finite; `u = 0` is applied and the filter state
//!   is reset to zero.
//! - `unstable_loop` (continuous formulation): the compensator, as it runs at the sampling
//!   rate, does not stabilise the (shift form of the) delta model it was designed from —
//!   the continuous design does not survive sampling at this `Ts`. Hold.

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DVector, DefaultAllocator, Dim, Dyn, OMatrix, OVector, U1};

use crate::estimate::{self, Estimator, Method};
use crate::plant::Plant;
use crate::poly;
use crate::riccati::{self, RiccatiDims};
use crate::rng::Rng;
use crate::{Error, Result};

/// Which design the loop runs (sections 3-6 of the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Formulation {
    /// Shift operator `z`: shift-form ARX/ARMAX estimate, eq. (12) / DARE.
    Shift,
    /// Delta operator `γ`: delta-form estimate (42), eq. (24) / DARE in delta coordinates.
    Delta,
    /// Continuous-time LQG/LTR (31)-(36) tuned by the delta-form estimate, compensator
    /// discretised by ZOH.
    Continuous,
}

/// How the continuous compensator (31) runs at the sampling rate (section 5, `docs/conventions.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContinuousImpl {
    /// Exact ZOH discretisation, strictly proper: `u[t] = Kc x̂[t]`,
    /// (one sample more delay than [`ContinuousImpl::ZohDirect`]),
    /// `x̂[t+1] = Φ x̂[t] + Γ y[t]` (`y` held over the sample).
    Zoh,
    /// The same ZOH recursion with the output read at the end of the interval:
    /// `x̂[t+1] = Φ x̂[t] + Γ y[t]`, `u[t] = Kc x̂[t+1]` — uses `y[t]` at once, like the
    /// filter-based discrete controllers (11)/(20) do. The default.
    ZohDirect,
}

/// Largest model order the loop accepts (the design solves `n×n` Riccati equations
/// every sample; beyond a few tens that is neither fast nor sensible for adaptive control).
pub const MAX_ORDER: usize = 64;

/// Everything that defines the controller, with the documented defaults in
/// [`Config::new`].
#[derive(Clone, Debug)]
pub struct Config {
    pub form: Formulation,
    /// Sampling period `Ts > 0`.
    pub ts: f64,
    /// Model order `n` (`na = nb = n`).
    pub order: usize,
    /// Order of the noise polynomial `C` (0: ARX).
    pub nc: usize,
    pub method: Method,
    /// Control weight `ρ` (`Q = HᵀH`, `R = ρ`). `0`: cheap control (12)/(24); the
    /// continuous formulation needs `ρ > 0`.
    pub rho: f64,
    /// Measurement-noise intensity `μ` of the continuous filter CARE (35).
    pub mu: f64,
    pub forgetting: f64,
    /// Initial covariance `P0 = p0 I`.
    pub p0: f64,
    /// Initial estimate, in the estimator's parametrisation (zeros when `None`).
    pub theta0: Option<Vec<f64>>,
    /// `false`: keep `θ̂ = θ0` for the whole run (non-adaptive controller).
    pub estimate: bool,
    /// Threshold on `|h g|` in shift units (`|b̂1|`).
    pub hg_min: f64,
    /// Shift/delta with `ρ = 0`: when the estimated zeros are outside the stability
    /// region, design with the LQ gain for `ρ = nmp_rho` instead (it does not cancel
    /// them); `0` refuses the design and holds the last good one. Default `1e-4`: on
    /// the paper's plant holding lets 8-18 % of the runs diverge, the fallback none.
    pub nmp_rho: f64,
    /// Control saturation `|u| ≤ u_max`, if any.
    pub u_max: Option<f64>,
    /// Samples at the start during which a probing input `u ~ N(0, excitation²)` is
    /// applied instead of the controller (so that `b̂` can move away from `θ0`).
    pub warmup: usize,
    pub excitation: f64,
    /// Continuous formulation only: how the compensator runs at the sampling rate.
    pub continuous_impl: ContinuousImpl,
}

impl Config {
    /// Defaults: ARX (`nc = 0`) with RLS, `λ = 1`, `P0 = 100 I`, `θ0 = 0`, estimation
    /// on, `ρ = 0` (cheap control; `0.001` for the continuous formulation), `μ = 1`,
    /// `hg_min = 1e-4`, `nmp_rho = 1e-4`, no saturation, `warmup = 10` samples of
    /// unit-variance probing, continuous compensator [`ContinuousImpl::ZohDirect`].
    pub fn new(form: Formulation, ts: f64, order: usize) -> Self {
        Config {
            form,
            ts,
            order,
            nc: 0,
            method: Method::Rls,
            rho: if form == Formulation::Continuous { 1e-3 } else { 0.0 },
            mu: 1.0,
            forgetting: 1.0,
            p0: 100.0,
            theta0: None,
            estimate: true,
            hg_min: 1e-4,
            nmp_rho: 1e-4,
            u_max: None,
            warmup: 10,
            excitation: 1.0,
            continuous_impl: ContinuousImpl::ZohDirect,
        }
    }

    /// Number of estimated parameters.
    pub fn n_params(&self) -> usize {
        2 * self.order + self.nc
    }

    fn validate(&self) -> Result<()> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(Error::InvalidValue(format!("Ts must be positive and finite, got {}", self.ts)));
        }
        if self.order == 0 || self.order > MAX_ORDER {
            return Err(Error::InvalidValue(format!(
                "model order must be between 1 and {MAX_ORDER}, got {}",
                self.order
            )));
        }
        if self.nc > self.order {
            return Err(Error::InvalidValue(format!(
                "nc = {} exceeds the model order {}",
                self.nc, self.order
            )));
        }
        if !(self.rho.is_finite() && self.rho >= 0.0) {
            return Err(Error::InvalidValue(format!("rho must be >= 0 and finite, got {}", self.rho)));
        }
        if self.form == Formulation::Continuous && !(self.rho > 0.0) {
            return Err(Error::InvalidValue(
                "the continuous formulation solves CARE (32) with R = rho and needs rho > 0".into(),
            ));
        }
        if !(self.mu.is_finite() && self.mu > 0.0) {
            return Err(Error::InvalidValue(format!("mu must be positive and finite, got {}", self.mu)));
        }
        if !(self.nmp_rho.is_finite() && self.nmp_rho >= 0.0) {
            return Err(Error::InvalidValue(format!("nmp_rho must be >= 0 and finite, got {}", self.nmp_rho)));
        }
        if !(self.hg_min.is_finite() && self.hg_min >= 0.0) {
            return Err(Error::InvalidValue(format!("hg_min must be >= 0, got {}", self.hg_min)));
        }
        if let Some(m) = self.u_max {
            if !(m > 0.0) || m.is_nan() {
                return Err(Error::InvalidValue(format!("u_max must be positive, got {m}")));
            }
        }
        if !(self.excitation.is_finite() && self.excitation >= 0.0) {
            return Err(Error::InvalidValue(format!("excitation must be >= 0, got {}", self.excitation)));
        }
        if let Some(t0) = &self.theta0 {
            if t0.len() != self.n_params() {
                return Err(Error::Shape(format!(
                    "theta0 has {} entries, the model has {} parameters (2*order + nc)",
                    t0.len(),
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

/// Counts of every safeguard that acted (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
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

/// One design: the model in the formulation's coordinates and the gains.
#[derive(Clone, Debug)]
struct Design {
    /// First column of `F` (shift) or `Fδ` (delta / continuous `A`): `-a` or `-α`.
    fcol: DVector<f64>,
    /// `g = b` (shift) or `gδ = β` (delta / continuous `B`).
    g: DVector<f64>,
    /// Predictor gain `kp = c - a` (shift) or its delta counterpart (continuous: the
    /// innovation gain `k` that sets `LᵀL = k kᵀ`).
    kp: DVector<f64>,
    /// Control row `L` acting on `m = F x̂[t|t]` (shift / delta).
    l: DVector<f64>,
    /// Continuous compensator, ZOH: `Φ`, `Γ`, and `Kc` (33).
    phi: DMatrix<f64>,
    gam: DVector<f64>,
    kc: DVector<f64>,
    /// Continuous filter gain `Kf` (36), kept for reporting.
    kf: DVector<f64>,
}

impl Design {
    fn zeros(n: usize) -> Self {
        Design {
            fcol: DVector::zeros(n),
            g: DVector::zeros(n),
            kp: DVector::zeros(n),
            l: DVector::zeros(n),
            phi: DMatrix::zeros(n, n),
            gam: DVector::zeros(n),
            kc: DVector::zeros(n),
            kf: DVector::zeros(n),
        }
    }
}

/// The adaptive controller: estimator + redesign + filter + control law.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: Config,
    n: usize,
    est: Estimator,
    theta_fixed: Vec<f64>,
    last_finite_theta: Vec<f64>,
    p0: DMatrix<f64>,
    /// Current and candidate designs, boxed so that accepting a design swaps two pointers.
    design: Box<Design>,
    candidate: Box<Design>,
    have_design: bool,
    /// Filter state: `x̂[t|t-1]` (shift/delta) or the compensator state (continuous).
    x: DVector<f64>,
    m: DVector<f64>,
    /// Warm starts for the Riccati solves (control, filter).
    warm_ctrl: Warm,
    warm_filt: Warm,
    /// θ̂ of the current redesign, and polynomial workspaces.
    theta_buf: Vec<f64>,
    ws: Vec<f64>,
    ws2: Vec<f64>,
    /// Workspace of the sampled-loop stability test (continuous formulation).
    loop_ws: LoopWorkspace,
    /// `C_δ` coefficients of `C(q) = qⁿ` (ARX), see `redesign`.
    cdelta_arx: Vec<f64>,
    injected: Option<Vec<f64>>,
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
        let est_form = match cfg.form {
            Formulation::Shift => estimate::Form::Shift,
            Formulation::Delta | Formulation::Continuous => estimate::Form::Delta { ts: cfg.ts },
        };
        let theta0 = cfg.theta0.clone().unwrap_or_else(|| vec![0.0; np]);
        if !(cfg.p0.is_finite() && cfg.p0 > 0.0) {
            return Err(Error::InvalidValue(format!("P0 must be positive and finite, got {}", cfg.p0)));
        }
        let p0 = DMatrix::identity(np, np) * cfg.p0;
        let est = Estimator::new(n, n, cfg.nc, cfg.method, est_form, cfg.forgetting, &p0, &theta0)?;
        Ok(Controller {
            n,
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
            ws: vec![0.0; n + 1],
            ws2: vec![0.0; n + 1],
            loop_ws: LoopWorkspace::new(2 * n),
            cdelta_arx: poly::shift_to_delta(&vec![0.0; n], &[], &[], cfg.ts).0,
            injected: None,
            u_prev: 0.0,
            t: 0,
            probe: Rng::new(probe_seed ^ 0x5EED_0F_9B0BE),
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

    /// Replace the current estimate (used to inject bad estimates in tests, or to
    /// start from a known model).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.cfg.n_params() {
            return Err(Error::Shape(format!(
                "theta has {} entries, expected {}",
                theta.len(),
                self.cfg.n_params()
            )));
        }
        if self.cfg.estimate {
            self.est.set_theta(theta)?;
        } else {
            self.theta_fixed.copy_from_slice(theta);
        }
        Ok(())
    }

    /// Fault injection: the next redesign sees `theta` instead of the estimator's θ̂
    /// (no validation — NaN is allowed, which is the point). Used to test the safeguards.
    pub fn inject_theta(&mut self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.cfg.n_params() {
            return Err(Error::Shape(format!(
                "theta has {} entries, expected {}",
                theta.len(),
                self.cfg.n_params()
            )));
        }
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
        let d = &self.design;
        match self.cfg.form {
            Formulation::Continuous => d.kc.iter().copied().collect(),
            Formulation::Shift | Formulation::Delta => {
                // Kc = L F with F = shift matrix of the model (delta: I + Ts Fδ)
                let n = self.n;
                let f = self.model_f(d);
                (0..n).map(|j| (0..n).map(|i| d.l[i] * f[(i, j)]).sum()).collect()
            }
        }
    }

    /// Predictor gain of the current design (`kp`, or `kpδ` in delta form), or the
    /// continuous filter gain `Kf` (36).
    pub fn filter_gain(&self) -> Vec<f64> {
        match self.cfg.form {
            Formulation::Continuous => self.design.kf.iter().copied().collect(),
            _ => self.design.kp.iter().copied().collect(),
        }
    }

    fn model_f(&self, d: &Design) -> DMatrix<f64> {
        let delta_ts = (self.cfg.form == Formulation::Delta).then_some(self.cfg.ts);
        shift_matrix(Dyn(self.n), d.fcol.as_slice(), delta_ts)
    }

    /// Build the candidate design from `θ̂`; `true` when it may replace the current one.
    /// Allocation-free for ARX models (the per-sample hot path).
    fn redesign(&mut self) -> bool {
        let n = self.n;
        let ts = self.cfg.ts;
        match self.injected.take() {
            Some(t) => copy_small(&mut self.theta_buf, &t),
            None => {
                let src: &[f64] = if self.cfg.estimate { self.est.theta() } else { &self.theta_fixed };
                copy_small(&mut self.theta_buf, src);
            }
        }
        if self.theta_buf.iter().any(|v| !v.is_finite()) {
            self.safeguards.nonfinite_estimate += 1;
            if self.cfg.estimate {
                // reset the estimator to the last finite estimate and P0
                let est_form = match self.cfg.form {
                    Formulation::Shift => estimate::Form::Shift,
                    _ => estimate::Form::Delta { ts },
                };
                let (nc, method, lam) = (self.cfg.nc, self.cfg.method, self.cfg.forgetting);
                if let Ok(e) = Estimator::new(n, n, nc, method, est_form, lam, &self.p0, &self.last_finite_theta) {
                    self.est = e;
                }
            } else {
                self.theta_fixed.copy_from_slice(&self.last_finite_theta);
            }
            return false;
        }
        copy_small(&mut self.last_finite_theta, &self.theta_buf);
        let theta = &self.theta_buf;
        let (a, b, c) = (&theta[..n], &theta[n..2 * n], &theta[2 * n..]);
        let cand = &mut self.candidate;
        // innovation form (38)-(40) in the formulation's coordinates
        match self.cfg.form {
            Formulation::Shift => {
                for i in 0..n {
                    cand.fcol[i] = -a[i];
                    cand.g[i] = b[i];
                    cand.kp[i] = c.get(i).copied().unwrap_or(0.0) - a[i]; // k_p = c - a (38)
                }
            }
            Formulation::Delta | Formulation::Continuous => {
                // delta parameters (42): α, β in the a, b slots of θ̂. The noise polynomial
                // C_δ(γ) = Ts⁻ⁿ C(1 + Ts γ) with C(q) = qⁿ + c1 qⁿ⁻¹ + … (padded to n); for
                // ARX it is the constant binomial vector computed once in `new`.
                let cd_arma;
                let cdelta: &[f64] = if self.cfg.nc == 0 {
                    &self.cdelta_arx
                } else {
                    let (_, _, cs) = self.est.shift_polynomials();
                    let mut cpad = cs;
                    cpad.resize(n, 0.0);
                    cd_arma = poly::shift_to_delta(&cpad, &[], &[], ts).0;
                    &cd_arma
                };
                for i in 0..n {
                    cand.fcol[i] = -a[i];
                    cand.g[i] = b[i];
                    cand.kp[i] = cdelta[i] - a[i];
                }
            }
        }
        // |h g| in shift units
        let hg = match self.cfg.form {
            Formulation::Shift => cand.g[0],
            _ => ts * cand.g[0],
        };
        if !(hg.abs() >= self.cfg.hg_min) || hg == 0.0 {
            self.safeguards.small_hg += 1;
            return false;
        }
        // zeros of the estimated B in the formulation's stability region
        let zeros_stable = match self.cfg.form {
            Formulation::Shift => poly::schur_stable_in(cand.g.as_slice(), &mut self.ws),
            Formulation::Delta if n == 2 => {
                // one zero γ = -β2/β1, at z = 1 + Ts γ (the per-sample case of the paper)
                (1.0 - ts * cand.g[1] / cand.g[0]).abs() < 1.0
            }
            Formulation::Delta => {
                // roots γ of β(γ) map to z = 1 + Ts γ: test β((z - 1)/Ts)
                poly::compose_affine_into(cand.g.as_slice(), -1.0 / ts, 1.0 / ts, &mut self.ws2);
                poly::schur_stable_in(&self.ws2[..n], &mut self.ws)
            }
            Formulation::Continuous => poly::hurwitz_stable(cand.g.as_slice()),
        };
        // the control weight of this design: ρ, or the fallback ρ_nmp when the
        // cheap-control gain would cancel an unstable zero
        let mut rho = self.cfg.rho;
        if !zeros_stable {
            self.safeguards.unstable_zero += 1;
            if rho == 0.0 {
                if self.cfg.nmp_rho > 0.0 {
                    rho = self.cfg.nmp_rho;
                } else {
                    return false;
                }
            }
        }
        let ok = match self.cfg.form {
            Formulation::Shift | Formulation::Delta => {
                if rho == 0.0 {
                    // eq. (12) / (24): L = -(h g)⁻¹ h, g in shift units
                    cand.l.fill(0.0);
                    cand.l[0] = -1.0 / hg;
                    true
                } else {
                    let delta_ts = (self.cfg.form == Formulation::Delta).then_some(ts);
                    let (fc, g, l) = (cand.fcol.as_slice(), cand.g.as_slice(), cand.l.as_mut_slice());
                    let w = &mut self.warm_ctrl;
                    by_order!(n, lq_row(fc, g, delta_ts, rho, w, l))
                }
            }
            Formulation::Continuous => {
                let (rho, mu) = (rho, self.cfg.mu);
                let (wc, wf) = (&mut self.warm_ctrl, &mut self.warm_filt);
                let cand = &mut self.candidate;
                if !by_order!(n, continuous_design(cand, rho, mu, ts, wc, wf)) {
                    false
                } else if !sampled_loop_stable(cand, ts, self.cfg.continuous_impl, &mut self.loop_ws) {
                    // the sampled compensator does not stabilise the model it was designed for
                    self.safeguards.unstable_loop += 1;
                    return false;
                } else {
                    true
                }
            }
        };
        if !ok {
            self.safeguards.riccati_failed += 1;
        }
        ok
    }

    /// Steps 2-3 of the loop (`docs/conventions.md`): estimator update with the regressor of data before `t`, then
    /// the certainty-equivalence redesign. Returns `true` while the warm-up probing lasts.
    fn estimate_and_redesign(&mut self, y: f64) -> bool {
        self.t += 1;
        if self.cfg.estimate {
            self.est.update(y, self.u_prev);
        }
        if self.redesign() {
            std::mem::swap(&mut self.design, &mut self.candidate);
            self.have_design = true;
        }
        (self.t as usize) <= self.cfg.warmup
    }

    /// One full adaptive sample: `y[t]` in, `u[t]` out (steps 2-4 of the loop).
    pub fn step(&mut self, y: f64) -> f64 {
        let probing = self.estimate_and_redesign(y);
        // 4. filter and control law
        let n = self.n;
        let ts = self.cfg.ts;
        let mut u = if !self.have_design {
            0.0
        } else {
            let d = &self.design;
            match self.cfg.form {
                Formulation::Shift | Formulation::Delta => {
                    let yt = y - self.x[0]; // ỹ[t] = y[t] - h x̂[t|t-1]
                    let x0 = self.x[0];
                    for i in 0..n {
                        let next = if i + 1 < n { self.x[i + 1] } else { 0.0 };
                        let fx = d.fcol[i] * x0 + next; // (F x̂)_i, or (Fδ x̂)_i
                        self.m[i] = if self.cfg.form == Formulation::Shift {
                            fx + d.kp[i] * yt // m = F x̂[t|t] = F x̂[t|t-1] + Kp ỹ  (6), (4)
                        } else {
                            self.x[i] + ts * (fx + d.kp[i] * yt) // (21)-(22) in increments
                        };
                    }
                    d.l.dot(&self.m) // u = Kc x̂[t|t] = L m  (11), (20)
                }
                Formulation::Continuous => {
                    if self.cfg.continuous_impl == ContinuousImpl::ZohDirect {
                        // x̂[t+1] = Φ x̂[t] + Γ y[t] first, then u[t] = Kc x̂[t+1]
                        self.m.gemv(1.0, &d.phi, &self.x, 0.0);
                        self.m.axpy(y, &d.gam, 1.0);
                        self.x.copy_from(&self.m);
                    }
                    d.kc.dot(&self.x) // u = Kc x̂  (31)
                }
            }
        };
        if probing {
            u = self.cfg.excitation * self.probe.normal();
        }
        if !u.is_finite() {
            self.safeguards.nonfinite_control += 1;
            u = 0.0;
            self.x.fill(0.0);
        }
        if let Some(umax) = self.cfg.u_max {
            if u.abs() > umax {
                self.safeguards.saturated += 1;
                u = u.clamp(-umax, umax);
            }
        }
        // state update with the applied input
        if self.have_design {
            let d = &self.design;
            match self.cfg.form {
                Formulation::Shift => {
                    for i in 0..n {
                        self.x[i] = self.m[i] + d.g[i] * u; // x̂[t+1|t] = F x̂[t|t] + g u  (3)
                    }
                }
                Formulation::Delta => {
                    for i in 0..n {
                        self.x[i] = self.m[i] + ts * d.g[i] * u; // (22)
                    }
                }
                Formulation::Continuous => {
                    if self.cfg.continuous_impl == ContinuousImpl::Zoh {
                        // ZOH of (31): x̂[t+1] = Φ x̂[t] + Γ y[t]
                        self.m.gemv(1.0, &d.phi, &self.x, 0.0);
                        self.m.axpy(y, &d.gam, 1.0);
                        self.x.copy_from(&self.m);
                    }
                }
            }
            if self.x.iter().any(|v| !v.is_finite()) {
                self.safeguards.nonfinite_control += 1;
                self.x.fill(0.0);
            }
        }
        self.u_prev = u;
        u
    }
}

/// Element-wise copy of equal-length short slices (the per-sample θ̂ copies): cheaper
/// than the `memcpy` call `copy_from_slice` makes for a handful of values.
#[inline]
fn copy_small(dst: &mut [f64], src: &[f64]) {
    debug_assert_eq!(dst.len(), src.len());
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// A Riccati solution kept for the next sample's warm start (column-major `n×n`).
#[derive(Clone, Debug)]
struct Warm {
    x: Vec<f64>,
    valid: bool,
}

impl Warm {
    fn new(n: usize) -> Self {
        Warm { x: vec![0.0; n * n], valid: false }
    }
}

/// Call a design function generic over the state dimension with `Const<n>` for the
/// small orders (stack-allocated, no heap traffic in the per-sample loop) and `Dyn`
/// otherwise: one implementation serves every model order.
macro_rules! by_order {
    ($n:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $n {
            1 => $f(Const::<1>, $($arg),*),
            2 => $f(Const::<2>, $($arg),*),
            3 => $f(Const::<3>, $($arg),*),
            4 => $f(Const::<4>, $($arg),*),
            n => $f(Dyn(n), $($arg),*),
        }
    };
}
use by_order;

/// Observer-canonical `n×n` matrix with first column `fcol` and ones on the superdiagonal
/// (the `F` of (38), or `Fδ` / the continuous `A` of the delta model).
fn companion<D: Dim>(d: D, fcol: &[f64]) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    OMatrix::<f64, D, D>::from_fn_generic(d, d, |i, j| {
        if j == 0 {
            fcol[i]
        } else if j == i + 1 {
            1.0
        } else {
            0.0
        }
    })
}

/// The model's shift matrix: the companion matrix itself, or `I + Ts Fδ` for a delta
/// model (`delta_ts = Some(Ts)`).
fn shift_matrix<D: Dim>(d: D, fcol: &[f64], delta_ts: Option<f64>) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut f = companion(d, fcol);
    if let Some(ts) = delta_ts {
        f *= ts;
        for i in 0..fcol.len() {
            f[(i, i)] += 1.0;
        }
    }
    f
}

/// LQ row `L = -(ρ + gᵀXg)⁻¹ gᵀX` with `X` the DARE solution for `Q = hᵀh`, `R = ρ`
/// on the shift-unit model (delta: `F = I + Ts Fδ`, `G = Ts gδ`), warm-started.
fn lq_row<D: Dim>(d: D, fcol: &[f64], g: &[f64], delta_ts: Option<f64>, rho: f64, warm: &mut Warm, l: &mut [f64]) -> bool
where
    DefaultAllocator: RiccatiDims<D, U1>,
{
    let f = shift_matrix(d, fcol, delta_ts);
    let mut gm = OMatrix::<f64, D, U1>::from_fn_generic(d, U1, |i, _| g[i]);
    if let Some(ts) = delta_ts {
        gm *= ts;
    }
    let mut q = OMatrix::<f64, D, D>::zeros_generic(d, d);
    q[(0, 0)] = 1.0;
    let r = OMatrix::<f64, U1, U1>::from_element(rho);
    let x0 = warm.valid.then(|| OMatrix::<f64, D, D>::from_column_slice_generic(d, d, &warm.x));
    let x = match riccati::dare(&f, &gm, &q, &r, x0.as_ref()) {
        Ok(sol) => sol.x,
        Err(_) => {
            warm.valid = false;
            return false;
        }
    };
    let xg = &x * &gm;
    let den = rho + gm.dot(&xg);
    for (li, v) in l.iter_mut().zip(xg.iter()) {
        *li = -v / den;
    }
    warm.x.copy_from_slice(x.as_slice());
    warm.valid = true;
    true
}

/// `(e^{A T}, ∫₀ᵀ e^{Aτ} dτ · b)` by scaling and squaring of the Taylor series
/// (order 13, scaled to `‖A T/2ˢ‖₁ ≤ 1/2`: truncation error below 0.5¹⁴/14! ≈ 7e-16): the exact ZOH of
/// `x' = A x + b y` over one sampling period.
fn zoh_pair<D: Dim>(d: D, a: &OMatrix<f64, D, D>, b: &OVector<f64, D>, t: f64) -> (OMatrix<f64, D, D>, OVector<f64, D>)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let norm1 = (0..a.ncols()).map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    let s = if norm1 * t > 0.5 { ((norm1 * t / 0.5).log2().ceil() as i32).max(0) } else { 0 };
    let h = t / 2f64.powi(s);
    let m = a * h;
    // E = Σ Mᵏ/k!,  Ψ = h Σ Mᵏ/(k+1)!  (Horner)
    let eye = OMatrix::<f64, D, D>::identity_generic(d, d);
    let mut e = eye.clone();
    let mut psi = eye.clone();
    for k in (1..=13).rev() {
        e = &eye + &m * e / k as f64;
        psi = &eye + &m * psi / (k + 1) as f64;
    }
    psi *= h;
    for _ in 0..s {
        psi = &psi + &e * &psi; // Ψ(2T) = Ψ(T) + e^{AT} Ψ(T)
        e = &e * &e;
    }
    let gam = psi * b;
    (e, gam)
}

/// Continuous-time LQG/LTR from the delta model (section 6, `docs/conventions.md`): CARE (32)-(33) for `Kc`
/// (`Q = CᵀC`, `R = ρ`), the dual CARE (35)-(36) for `Kf` (`LᵀL = k kᵀ`, `μ`), then the
/// exact ZOH of the compensator (31), `x̂' = (A + B Kc - Kf C) x̂ + Kf y`, `u = Kc x̂`.
fn continuous_design<D: Dim>(d: D, cand: &mut Design, rho: f64, mu: f64, ts: f64, wc: &mut Warm, wf: &mut Warm) -> bool
where
    DefaultAllocator: RiccatiDims<D, U1>,
{
    let n = cand.fcol.len();
    let a = companion(d, cand.fcol.as_slice());
    let b = OMatrix::<f64, D, U1>::from_fn_generic(d, U1, |i, _| cand.g[i]);
    let mut cc = OMatrix::<f64, D, D>::zeros_generic(d, d);
    cc[(0, 0)] = 1.0; // CᵀC with C = e1ᵀ
    let x0 = wc.valid.then(|| OMatrix::<f64, D, D>::from_column_slice_generic(d, d, &wc.x));
    let pc = match riccati::care(&a, &b, &cc, &OMatrix::<f64, U1, U1>::from_element(rho), x0.as_ref()) {
        Ok(sol) => sol.x,
        Err(_) => {
            wc.valid = false;
            return false;
        }
    };
    let k = OMatrix::<f64, D, U1>::from_fn_generic(d, U1, |i, _| cand.kp[i]);
    let llt = &k * k.transpose();
    let mut ct = OMatrix::<f64, D, U1>::zeros_generic(d, U1);
    ct[(0, 0)] = 1.0;
    let at = a.transpose();
    let x0 = wf.valid.then(|| OMatrix::<f64, D, D>::from_column_slice_generic(d, d, &wf.x));
    let pf = match riccati::care(&at, &ct, &llt, &OMatrix::<f64, U1, U1>::from_element(mu), x0.as_ref()) {
        Ok(sol) => sol.x,
        Err(_) => {
            wf.valid = false;
            return false;
        }
    };
    // (33): Kc = -(1/ρ) Bᵀ P;  (36): Kf = (1/μ) P Cᵀ
    let kc = pc.transpose() * &b * (-1.0 / rho); // (Bᵀ P)ᵀ = P B (P symmetric)
    let kf = pf.column(0) / mu;
    let mut acl = a;
    for i in 0..n {
        for j in 0..n {
            acl[(i, j)] += b[i] * kc[j];
        }
        acl[(i, 0)] -= kf[i];
    }
    let (phi, gam) = zoh_pair(d, &acl, &kf.clone_owned(), ts);
    if phi.iter().chain(gam.iter()).any(|v| !v.is_finite()) {
        return false;
    }
    cand.kc.as_mut_slice().copy_from_slice(kc.as_slice());
    cand.kf.as_mut_slice().copy_from_slice(kf.as_slice());
    cand.phi.as_mut_slice().copy_from_slice(phi.as_slice());
    cand.gam.as_mut_slice().copy_from_slice(gam.as_slice());
    wc.x.copy_from_slice(pc.as_slice());
    wc.valid = true;
    wf.x.copy_from_slice(pf.as_slice());
    wf.valid = true;
    true
}

/// Buffers for [`sampled_loop_stable`]: the closed-loop matrix, its characteristic
/// polynomial and the Faddeev–LeVerrier iterates (`k = 2n`).
#[derive(Clone, Debug)]
struct LoopWorkspace {
    k: usize,
    m: Vec<f64>,
    mk: Vec<f64>,
    tmp: Vec<f64>,
    coef: Vec<f64>,
    schur: Vec<f64>,
}

impl LoopWorkspace {
    fn new(k: usize) -> Self {
        LoopWorkspace {
            k,
            m: vec![0.0; k * k],
            mk: vec![0.0; k * k],
            tmp: vec![0.0; k * k],
            coef: vec![0.0; k + 1],
            schur: vec![0.0; k + 1],
        }
    }
}

/// Does the sampled continuous compensator stabilise the model it was designed from?
/// The model in shift units (`F = I + Ts A`, `G = Ts B`, `H = e1ᵀ`, the delta model's
/// exact shift form) in feedback with the compensator as it runs
/// (`x̂[t+1] = Φ x̂[t] + Γ y[t]`; `u[t] = Kc x̂[t+1]` or `Kc x̂[t]`): the `2n×2n`
/// closed-loop matrix's characteristic polynomial (Faddeev–LeVerrier) must be Schur
/// stable. Allocation-free.
fn sampled_loop_stable(d: &Design, ts: f64, imp: ContinuousImpl, w: &mut LoopWorkspace) -> bool {
    let n = d.fcol.len();
    let k = w.k;
    let m = &mut w.m; // row-major k×k: [[F + G u_x H, G u_c], [Γ H, Φ]]
    m.fill(0.0);
    // u[t] = ux·y[t] + uc·x̂[t]: zoh-direct reads Kc (Φ x̂ + Γ y), zoh reads Kc x̂
    let direct = imp == ContinuousImpl::ZohDirect;
    let ux = if direct { d.kc.dot(&d.gam) } else { 0.0 };
    let uc = |j: usize| -> f64 {
        if direct {
            (0..n).map(|i| d.kc[i] * d.phi[(i, j)]).sum()
        } else {
            d.kc[j]
        }
    };
    for i in 0..n {
        // F = I + Ts A (observer canonical A: first column fcol, superdiagonal ones)
        m[i * k + i] += 1.0;
        m[i * k] += ts * d.fcol[i];
        if i + 1 < n {
            m[i * k + i + 1] += ts;
        }
        let gi = ts * d.g[i];
        m[i * k] += gi * ux; // G ux H, H = e1ᵀ
        for j in 0..n {
            m[i * k + n + j] = gi * uc(j);
            m[(n + i) * k + n + j] = d.phi[(i, j)];
        }
        m[(n + i) * k] = d.gam[i];
    }
    match k {
        2 => poly::charpoly_fixed::<2>(m, &mut w.coef),
        4 => poly::charpoly_fixed::<4>(m, &mut w.coef),
        6 => poly::charpoly_fixed::<6>(m, &mut w.coef),
        8 => poly::charpoly_fixed::<8>(m, &mut w.coef),
        _ => poly::charpoly_into(m, k, &mut w.coef, &mut w.mk, &mut w.tmp),
    }
    poly::schur_stable_in(&w.coef, &mut w.schur)
}

/// A continuous SISO plant `ẋ = A x + B u`, `y = C x` for the hybrid simulation.
#[derive(Clone, Debug)]
pub struct ContinuousPlant {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
}

impl ContinuousPlant {
    /// `a` row-major `n×n`, `b` and `c` of length `n`.
    pub fn new(a: &[f64], b: &[f64], c: &[f64]) -> Result<Self> {
        let n = b.len();
        if n == 0 || a.len() != n * n || c.len() != n {
            return Err(Error::Shape(format!(
                "continuous plant: A must be n×n and B, C of length n (got A with {} entries, B {}, C {})",
                a.len(),
                b.len(),
                c.len()
            )));
        }
        if a.iter().chain(b).chain(c).any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("continuous plant matrices contain NaN or infinity".into()));
        }
        Ok(ContinuousPlant {
            a: DMatrix::from_row_slice(n, n, a),
            b: DVector::from_column_slice(b),
            c: DVector::from_column_slice(c),
        })
    }
}

/// The continuous formulation's second option (`docs/conventions.md`): a hybrid simulation in which
/// the plant `ẋ = A x + B u` and the compensator (31)
/// `x̂' = Am x̂ + Bm u + Kf (y(τ) - Cm x̂)`, `u(τ) = Kc x̂(τ)` evolve together in
/// continuous time, integrated by classical Runge–Kutta with `substeps` steps per
/// sampling period, while the estimator samples every `Ts`.
///
/// At sample `t` the measurement is `y[t] = C x(t Ts) + e[t]`; the compensator sees
/// `y(τ) = C x(τ) + e[t]` over the following interval (the measurement noise is held).
/// The estimator regresses `y[t]` on the samples `u[t-1] = u((t-1) Ts)` of the control
/// (what the statistics record as `u`); the gains designed from `θ̂[t]` act from `t Ts`
/// on. Warm-up probing holds `u` constant over each interval.
#[allow(clippy::too_many_arguments)]
pub fn simulate_hybrid(
    plant: &ContinuousPlant,
    cfg: &Config,
    substeps: usize,
    n_samples: usize,
    noise: Noise<'_>,
    window: (usize, usize),
    record: RecordSpec,
    probe_seed: u64,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<SimResult> {
    if cfg.form != Formulation::Continuous {
        return Err(Error::InvalidValue("the hybrid simulation is for the continuous formulation".into()));
    }
    if substeps == 0 {
        return Err(Error::InvalidValue("substeps must be at least 1".into()));
    }
    let mut ctl = Controller::new(cfg.clone(), probe_seed)?;
    let (np, n) = (plant.b.len(), cfg.order);
    let h = cfg.ts / substeps as f64;
    let mut x = DVector::<f64>::zeros(np);
    let mut xh = DVector::<f64>::zeros(n);
    let mut run = SimLoop::new(cfg, n_samples, noise, window, record)?;
    for k in 0..n_samples {
        if k & 0xFFFF == 0xFFFF {
            check()?;
        }
        let e = run.noise(k);
        let y = plant.c.dot(&x) + e;
        let probing = ctl.estimate_and_redesign(y);
        let probe = if probing { Some(ctl.cfg.excitation * ctl.probe.normal()) } else { None };
        let have = ctl.have_design;
        let d = &ctl.design;
        let umax = ctl.cfg.u_max;
        let control = |xh: &DVector<f64>| -> f64 {
            let u = match probe {
                Some(p) => p,
                None if have => d.kc.dot(xh),
                None => 0.0,
            };
            match umax {
                Some(m) => u.clamp(-m, m),
                None => u,
            }
        };
        let u0 = control(&xh);
        if let Some(m) = umax {
            let raw = probe.unwrap_or(if have { d.kc.dot(&xh) } else { 0.0 });
            if raw.abs() > m {
                ctl.safeguards.saturated += 1;
            }
        }
        // ż = f(z): plant and compensator together
        let deriv = |x: &DVector<f64>, xh: &DVector<f64>| -> (DVector<f64>, DVector<f64>) {
            let u = control(xh);
            let dx = &plant.a * x + &plant.b * u;
            let dxh = if have {
                let innov = plant.c.dot(x) + e - xh[0];
                let mut v = DVector::zeros(n);
                for i in 0..n {
                    let next = if i + 1 < n { xh[i + 1] } else { 0.0 };
                    v[i] = d.fcol[i] * xh[0] + next + d.g[i] * u + d.kf[i] * innov;
                }
                v
            } else {
                DVector::zeros(n)
            };
            (dx, dxh)
        };
        for _ in 0..substeps {
            let (k1x, k1h) = deriv(&x, &xh);
            let (k2x, k2h) = deriv(&(&x + &k1x * (h / 2.0)), &(&xh + &k1h * (h / 2.0)));
            let (k3x, k3h) = deriv(&(&x + &k2x * (h / 2.0)), &(&xh + &k2h * (h / 2.0)));
            let (k4x, k4h) = deriv(&(&x + &k3x * h), &(&xh + &k3h * h));
            x += (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * (h / 6.0);
            xh += (k1h + k2h * 2.0 + k3h * 2.0 + k4h) * (h / 6.0);
        }
        if xh.iter().any(|v| !v.is_finite()) {
            ctl.safeguards.nonfinite_control += 1;
            xh.fill(0.0);
        }
        ctl.u_prev = u0;
        if !run.push(k, y, u0, ctl.theta()) {
            break;
        }
    }
    Ok(run.finish(&ctl))
}

/// Noise source, statistics and recording shared by [`simulate`] and [`simulate_hybrid`].
struct SimLoop<'a> {
    rng: Option<Rng>,
    sigma: f64,
    given: Option<&'a [f64]>,
    window: (usize, usize),
    record: RecordSpec,
    res: SimResult,
}

impl<'a> SimLoop<'a> {
    fn new(cfg: &Config, n_samples: usize, noise: Noise<'a>, window: (usize, usize), record: RecordSpec) -> Result<Self> {
        if n_samples == 0 {
            return Err(Error::InvalidValue("N must be at least 1".into()));
        }
        if window.0 < 1 || window.0 > window.1 || window.1 > n_samples {
            return Err(Error::InvalidValue(format!(
                "window ({}, {}) must satisfy 1 <= start <= end <= N = {}",
                window.0, window.1, n_samples
            )));
        }
        if record.decimate == 0 {
            return Err(Error::InvalidValue("decimate must be at least 1".into()));
        }
        let (rng, sigma, given) = match noise {
            Noise::Seeded { seed, sigma } => {
                if !(sigma.is_finite() && sigma >= 0.0) {
                    return Err(Error::InvalidValue(format!("noise standard deviation must be >= 0, got {sigma}")));
                }
                (Some(Rng::new(seed)), sigma, None)
            }
            Noise::Given(e) => {
                if e.len() != n_samples {
                    return Err(Error::Shape(format!("noise has {} samples, N = {}", e.len(), n_samples)));
                }
                if e.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NonFinite("noise contains NaN or infinity".into()));
                }
                (None, 0.0, Some(e))
            }
        };
        let mut res = SimResult::default();
        if record.trajectories {
            let cap = n_samples / record.decimate + 1;
            let too_big = |what: &str| {
                Error::InvalidValue(format!(
                    "recording {cap} samples of {what} does not fit in memory: use trajectories=False \
                     (statistics are streamed) or a larger decimate"
                ))
            };
            res.t.try_reserve_exact(cap).map_err(|_| too_big("t"))?;
            res.y.try_reserve_exact(cap).map_err(|_| too_big("y"))?;
            res.u.try_reserve_exact(cap).map_err(|_| too_big("u"))?;
            let n_theta = cap.checked_mul(cfg.n_params()).ok_or_else(|| too_big("theta"))?;
            res.theta.try_reserve_exact(n_theta).map_err(|_| too_big("theta"))?;
        }
        Ok(SimLoop { rng, sigma, given, window, record, res })
    }

    #[inline]
    fn noise(&mut self, k: usize) -> f64 {
        match (&mut self.rng, self.given) {
            (Some(r), _) => self.sigma * r.normal(),
            (None, Some(g)) => g[k],
            _ => 0.0,
        }
    }

    /// Record sample `k`; `false` (and nothing recorded) when `y` diverged.
    #[inline]
    fn push(&mut self, k: usize, y: f64, u: f64, theta: &[f64]) -> bool {
        let t = k + 1;
        if !(y.abs() <= DIVERGED) {
            self.res.diverged_at = Some(t as u64);
            return false;
        }
        self.res.stats.push(y, u, t >= self.window.0 && t <= self.window.1);
        if self.record.trajectories && k % self.record.decimate == 0 {
            self.res.t.push(t as u64);
            self.res.y.push(y);
            self.res.u.push(u);
            self.res.theta.extend_from_slice(theta);
        }
        true
    }

    fn finish(mut self, ctl: &Controller) -> SimResult {
        self.res.safeguards = ctl.safeguards;
        self.res.final_theta = ctl.theta().to_vec();
        self.res.control_gain = ctl.control_gain();
        self.res.filter_gain = ctl.filter_gain();
        self.res
    }
}

/// Streaming statistics of a run: variance of `y` over a window of samples
/// (Welford) and mean squares over the whole run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    pub n: u64,
    pub window_n: u64,
    pub window_mean: f64,
    window_m2: f64,
    pub sum_y2: f64,
    pub sum_u2: f64,
}

impl Stats {
    #[inline]
    fn push(&mut self, y: f64, u: f64, in_window: bool) {
        self.n += 1;
        self.sum_y2 += y * y;
        self.sum_u2 += u * u;
        if in_window {
            self.window_n += 1;
            let d = y - self.window_mean;
            self.window_mean += d / self.window_n as f64;
            self.window_m2 += d * (y - self.window_mean);
        }
    }
    /// Variance of `y` over the window (divides by the number of samples; NaN if empty).
    pub fn var(&self) -> f64 {
        if self.window_n == 0 {
            f64::NAN
        } else {
            self.window_m2 / self.window_n as f64
        }
    }
    /// Mean square of `y` over the whole run.
    pub fn ms(&self) -> f64 {
        self.sum_y2 / self.n as f64
    }
    /// Mean square of `u` over the whole run.
    pub fn ms_u(&self) -> f64 {
        self.sum_u2 / self.n as f64
    }
}

/// Where the plant's noise comes from.
pub enum Noise<'a> {
    /// `e[t] = σ · N(0, 1)` from [`Rng::new(seed)`](Rng::new).
    Seeded { seed: u64, sigma: f64 },
    /// `e[t]` given sample by sample (length `N`).
    Given(&'a [f64]),
}

/// What to record besides the statistics.
#[derive(Clone, Copy, Debug)]
pub struct RecordSpec {
    pub trajectories: bool,
    /// Keep every `decimate`-th sample (1: all).
    pub decimate: usize,
}

/// Output of [`simulate`].
#[derive(Clone, Debug, Default)]
pub struct SimResult {
    pub stats: Stats,
    pub safeguards: Safeguards,
    /// Recorded samples (1-based `t` of each) and their `y`, `u`, `θ̂` (row-major).
    pub t: Vec<u64>,
    pub y: Vec<f64>,
    pub u: Vec<f64>,
    pub theta: Vec<f64>,
    pub final_theta: Vec<f64>,
    pub control_gain: Vec<f64>,
    pub filter_gain: Vec<f64>,
    /// The sample at which the loop diverged (`|y| > DIVERGED` or not finite); the run
    /// stops there and the statistics cover the samples before it.
    pub diverged_at: Option<u64>,
}

/// `|y|` beyond this counts as divergence: the run stops (the plant output would
/// overflow to infinity within a few hundred more samples).
pub const DIVERGED: f64 = 1e100;

/// Run the closed loop for `n_samples` samples, `t = 1..=N`; the variance window is
/// `window = (t0, t1)`, 1-based inclusive. `check` is called every 65 536 samples and
/// may stop the run by returning an error (Ctrl-C).
pub fn simulate(
    plant: &mut dyn Plant,
    cfg: &Config,
    n_samples: usize,
    noise: Noise<'_>,
    window: (usize, usize),
    record: RecordSpec,
    probe_seed: u64,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<SimResult> {
    let mut run = SimLoop::new(cfg, n_samples, noise, window, record)?;
    let mut ctl = Controller::new(cfg.clone(), probe_seed)?;
    for k in 0..n_samples {
        if k & 0xFFFF == 0xFFFF {
            check()?;
        }
        let e = run.noise(k);
        let y = plant.output(e);
        let u = ctl.step(y);
        plant.push_input(u);
        if !run.push(k, y, u, ctl.theta()) {
            break;
        }
    }
    Ok(run.finish(&ctl))
}
