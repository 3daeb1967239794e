//! Closed-loop runs: [`simulate`] (the loop at the sampling rate, any [`Plant`]) and
//! [`simulate_hybrid`] (the continuous formulation with plant and compensator in
//! continuous time), with streaming statistics and optional recording.

use nalgebra::DVector;

use super::config::{Config, ContinuousImpl, Formulation};
use super::controller::{saturate, Controller, Safeguards};
use crate::plant::{ContinuousPlant, Plant};
use crate::rng::Rng;
use crate::{Error, Result};

/// Streaming statistics of a run: variance of `y` over a window of samples
/// (Welford) and mean squares over the whole run. With a set point they are those of
/// the tracking error `y - r`.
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
#[derive(Clone, Copy, Debug)]
pub enum Noise<'a> {
    /// `e[t] = σ · N(0, 1)` from [`Rng::new(seed)`](Rng::new).
    Seeded { seed: u64, sigma: f64 },
    /// `e[t]` given sample by sample (length `N`).
    Given(&'a [f64]),
}

/// A signal of a run besides the noise: the set point `r[t]` or the load disturbance.
#[derive(Clone, Copy, Debug, Default)]
pub enum Signal<'a> {
    /// Zero throughout (the paper's regulator, no disturbance).
    #[default]
    Zero,
    /// The same value at every sample.
    Constant(f64),
    /// Sample by sample (length `N`).
    Given(&'a [f64]),
}

impl Signal<'_> {
    #[inline(always)]
    fn at(&self, k: usize) -> f64 {
        match self {
            Signal::Zero => 0.0,
            Signal::Constant(v) => *v,
            Signal::Given(v) => v[k],
        }
    }

    /// Zero throughout (a zero constant included).
    pub fn is_zero(&self) -> bool {
        match self {
            Signal::Zero => true,
            Signal::Constant(v) => *v == 0.0,
            Signal::Given(_) => false,
        }
    }

    fn check(&self, name: &str, n: usize) -> Result<()> {
        match self {
            Signal::Zero => Ok(()),
            Signal::Constant(v) => check_signal_values(name, std::slice::from_ref(v)),
            Signal::Given(v) => {
                if v.len() != n {
                    return Err(Error::Shape(format!("{name} has {} samples, N = {n}", v.len())));
                }
                check_signal_values(name, v)
            }
        }
    }
}

/// The values of a set point or load (any number of channels): finite, and within the
/// divergence bound — a set point beyond it could only be tracked by a diverged loop,
/// and the squares of its tracking error leave float64.
pub(crate) fn check_signal_values(name: &str, v: &[f64]) -> Result<()> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(Error::NonFinite(format!("{name} contains NaN or infinity")));
    }
    let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if big > DIVERGED {
        return Err(Error::InvalidValue(format!(
            "{name} must stay within ±{DIVERGED:e} (the loop stops as diverged at |y| or |u| above it), got {big:e}"
        )));
    }
    Ok(())
}

/// The exogenous signals of a run (`docs/tracking.md`): the set point `r[t]` the
/// controller steers `y` to, and an unmeasured load disturbance `v[t]` added to the
/// control at the plant input (the plant gets `u[t] + v[t]`; the estimator and the
/// statistics see `u[t]`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Exogenous<'a> {
    pub reference: Signal<'a>,
    pub load: Signal<'a>,
}

impl Exogenous<'_> {
    /// No set point, no disturbance: the paper's regulator.
    pub const NONE: Exogenous<'static> = Exogenous { reference: Signal::Zero, load: Signal::Zero };

    /// The signals fit a run of `n` samples and are finite.
    pub fn check(&self, n: usize) -> Result<()> {
        self.reference.check("the reference r", n)?;
        self.load.check("the load disturbance", n)
    }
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

/// `|y|` (or `|u|`) beyond this counts as divergence: the run stops (the plant output
/// would overflow to infinity within a few hundred more samples, and `u²` of a control
/// beyond `1e154` would make the mean square of `u` infinite).
pub const DIVERGED: f64 = 1e100;

/// The run's arguments: `N ≥ 1`, `1 ≤ start ≤ end ≤ N`, `decimate ≥ 1` (also the
/// multivariable loop's, [`crate::mimo::simulate()`]).
pub(crate) fn check_run(n_samples: usize, window: (usize, usize), record: RecordSpec) -> Result<()> {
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
    Ok(())
}

/// The error of a recording of `cap` samples of `what` that does not fit in memory.
pub(crate) fn record_too_big(cap: usize, what: &str) -> Error {
    Error::InvalidValue(format!(
        "recording {cap} samples of {what} does not fit in memory: use trajectories=False \
         (statistics are streamed) or a larger decimate"
    ))
}

/// Noise source, statistics and recording shared by [`simulate`] and [`simulate_hybrid`].
pub(crate) struct SimLoop<'a> {
    rng: Option<Rng>,
    sigma: f64,
    given: Option<&'a [f64]>,
    window: (usize, usize),
    record: RecordSpec,
    res: SimResult,
}

impl<'a> SimLoop<'a> {
    /// Checks the run's arguments (`N ≥ 1`, the window, `decimate`, the noise) and
    /// reserves the recording.
    pub(crate) fn new(
        cfg: &Config,
        n_samples: usize,
        noise: Noise<'a>,
        window: (usize, usize),
        record: RecordSpec,
    ) -> Result<Self> {
        check_run(n_samples, window, record)?;
        if cfg.p != 1 {
            return Err(Error::InvalidValue(format!(
                "this simulation runs a single-channel plant; the configuration has p = {} channels",
                cfg.p
            )));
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
            // checked: N = 2⁶⁴ − 1 must not wrap to an empty reservation
            let cap = (n_samples / record.decimate).saturating_add(1);
            let too_big = |what: &str| record_too_big(cap, what);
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

    /// Record sample `k`; `false` (and nothing recorded) when `y` diverged. The
    /// statistics take `err = y - r` (`y` without a set point).
    #[inline]
    fn push(&mut self, k: usize, y: f64, err: f64, u: f64, theta: &[f64]) -> bool {
        let t = k + 1;
        // |u| too: u² of a control beyond 1e154 would make ms_u infinite
        if !(y.abs() <= DIVERGED && u.abs() <= DIVERGED) {
            self.res.diverged_at = Some(t as u64);
            return false;
        }
        self.res.stats.push(err, u, t >= self.window.0 && t <= self.window.1);
        if self.record.trajectories && k.is_multiple_of(self.record.decimate) {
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

/// Run the closed loop for `n_samples` samples, `t = 1..=N`; the variance window is
/// `window = (t0, t1)`, 1-based inclusive. `check` is called every 65 536 samples and
/// may stop the run by returning an error (Ctrl-C). The continuous formulation's
/// [`ContinuousImpl::Hybrid`] runs through [`simulate_hybrid`] instead.
#[allow(clippy::too_many_arguments)]
pub fn simulate<P: Plant + ?Sized>(
    plant: &mut P,
    cfg: &Config,
    n_samples: usize,
    noise: Noise<'_>,
    window: (usize, usize),
    record: RecordSpec,
    probe_seed: u64,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<SimResult> {
    if cfg.offset {
        return simulate_with(plant, cfg, n_samples, noise, Exogenous::NONE, window, record, probe_seed, check);
    }
    if cfg.continuous_impl == ContinuousImpl::Hybrid {
        return Err(hybrid_refused());
    }
    let mut run = SimLoop::new(cfg, n_samples, noise, window, record)?;
    let mut ctl = Controller::new(cfg.clone(), probe_seed)?;
    // the paper's regulator: this loop is the per-sample hot path
    for k in 0..n_samples {
        if k & 0xFFFF == 0xFFFF {
            check()?;
        }
        let e = run.noise(k);
        let y = plant.output(e);
        let mut u = [0.0];
        ctl.step(&[y], &mut u);
        let u = u[0];
        plant.push_input(u);
        if !run.push(k, y, y, u, ctl.theta()) {
            break;
        }
    }
    Ok(run.finish(&ctl))
}

fn hybrid_refused() -> Error {
    Error::InvalidValue(
        "continuous_impl='hybrid' simulates plant and compensator in continuous time: use the hybrid simulation".into(),
    )
}

/// [`simulate`] with a set point and a load disturbance ([`Exogenous`],
/// `docs/tracking.md`). With a set point, or with the offset term
/// ([`Config::offset`]), the controller steps through [`Controller::step_reference`]
/// and the statistics are those of `y - r`; without them (a load alone included) it
/// steps as the regulator, and with no signal and no offset term the run is
/// [`simulate`]'s, bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn simulate_with<P: Plant + ?Sized>(
    plant: &mut P,
    cfg: &Config,
    n_samples: usize,
    noise: Noise<'_>,
    exo: Exogenous<'_>,
    window: (usize, usize),
    record: RecordSpec,
    probe_seed: u64,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<SimResult> {
    if exo.reference.is_zero() && exo.load.is_zero() && !cfg.offset {
        return simulate(plant, cfg, n_samples, noise, window, record, probe_seed, check);
    }
    if cfg.continuous_impl == ContinuousImpl::Hybrid {
        return Err(hybrid_refused());
    }
    let mut run = SimLoop::new(cfg, n_samples, noise, window, record)?;
    exo.check(n_samples)?;
    let mut ctl = Controller::new(cfg.clone(), probe_seed)?;
    let track = ctl.tracking() || !exo.reference.is_zero();
    for k in 0..n_samples {
        if k & 0xFFFF == 0xFFFF {
            check()?;
        }
        let e = run.noise(k);
        let y = plant.output(e);
        let r = exo.reference.at(k);
        let mut u = [0.0];
        if track {
            ctl.step_reference(&[y], &[r], &mut u);
        } else {
            ctl.step(&[y], &mut u);
        }
        let u = u[0];
        plant.push_input(u + exo.load.at(k));
        if !run.push(k, y, y - r, u, ctl.theta()) {
            break;
        }
    }
    Ok(run.finish(&ctl))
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
/// on. Warm-up probing holds `u` constant over each interval. Each design is checked
/// against the sampled loop of `cfg.continuous_impl` ([`ContinuousImpl::Hybrid`]: as
/// [`ContinuousImpl::ZohDirect`]). The controller is driven through its public interface
/// ([`Controller::update_design`], [`Controller::continuous_gains`],
/// [`saturate`], [`Controller::record_input`]).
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
    if cfg.offset {
        return Err(Error::InvalidValue(
            "the hybrid simulation runs the regulator (31) of the paper: no offset term, no set point".into(),
        ));
    }
    let mut ctl = Controller::new(cfg.clone(), probe_seed)?;
    let (np, n) = (plant.n(), cfg.order);
    let u_max = cfg.u_max;
    let h = cfg.ts / substeps as f64;
    let mut x = DVector::<f64>::zeros(np);
    let mut xh = DVector::<f64>::zeros(n);
    let mut run = SimLoop::new(cfg, n_samples, noise, window, record)?;
    for k in 0..n_samples {
        if k & 0xFFFF == 0xFFFF {
            check()?;
        }
        let e = run.noise(k);
        let y = plant.output(&x) + e;
        let mut probe = [0.0];
        let probing = ctl.update_design(&[y], &mut probe);
        let (u0, clipped) = {
            let gains = ctl.continuous_gains();
            let raw = |xh: &DVector<f64>| -> f64 {
                match &gains {
                    _ if probing => probe[0],
                    Some(gn) => gn.kc.iter().zip(xh.iter()).fold(0.0, |s, (a, b)| s + a * b), // u = Kc x̂
                    None => 0.0,
                }
            };
            let control = |xh: &DVector<f64>| saturate(raw(xh), u_max).0;
            // ż = f(z): plant and compensator together
            let deriv = |x: &DVector<f64>, xh: &DVector<f64>| -> (DVector<f64>, DVector<f64>) {
                let u = control(xh);
                let dx = plant.derivative(x, u);
                let dxh = match &gains {
                    Some(gn) => {
                        let innov = plant.output(x) + e - xh[0];
                        let mut v = DVector::zeros(n);
                        for i in 0..n {
                            let next = if i + 1 < n { xh[i + 1] } else { 0.0 };
                            v[i] = gn.fcol[i] * xh[0] + next + gn.g[i] * u + gn.kf[i] * innov;
                        }
                        v
                    }
                    None => DVector::zeros(n),
                };
                (dx, dxh)
            };
            let u0 = saturate(raw(&xh), u_max);
            for j in 0..substeps {
                // Ctrl-C also inside one sample: `substeps` may be huge
                if j & 0xFFFF == 0xFFFF {
                    check()?;
                }
                let (k1x, k1h) = deriv(&x, &xh);
                let (k2x, k2h) = deriv(&(&x + &k1x * (h / 2.0)), &(&xh + &k1h * (h / 2.0)));
                let (k3x, k3h) = deriv(&(&x + &k2x * (h / 2.0)), &(&xh + &k2h * (h / 2.0)));
                let (k4x, k4h) = deriv(&(&x + &k3x * h), &(&xh + &k3h * h));
                x += (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * (h / 6.0);
                xh += (k1h + k2h * 2.0 + k3h * 2.0 + k4h) * (h / 6.0);
            }
            u0
        };
        if clipped {
            ctl.safeguards.saturated += 1;
        }
        if xh.iter().any(|v| !v.is_finite()) {
            ctl.safeguards.nonfinite_control += 1;
            xh.fill(0.0);
        }
        ctl.record_input(&[u0]);
        if !run.push(k, y, y, u0, ctl.theta()) {
            break;
        }
    }
    Ok(run.finish(&ctl))
}
