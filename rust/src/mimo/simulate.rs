//! Closed-loop runs of the multivariable loop (`docs/mimo.md`): [`simulate`] and
//! [`monte_carlo`], with statistics per channel.
//!
//! The noise of seed `s` is `e[t] = L w[t]` with `w[t]` the next `p` standard normals of
//! [`Rng::new(s)`](Rng::new) and `Σe = L Lᵀ` (`L` lower triangular): for `p = 1` the
//! SISO loop's noise stream, `e[t] = σ w[t]`.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::adaptive::{Config, Controller};
use super::model::{lower_times, MimoPlant, MimoPlantSpec, MAX_CHANNELS};
use crate::adaptive::{self, RecordSpec, Safeguards, DIVERGED};
use crate::montecarlo;
use crate::rng::Rng;
use crate::{Error, Result};

/// Streaming statistics per channel: the variance of each `y_i` over the window
/// (Welford) and the mean squares of `y_i`, `u_i` over the whole run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MimoStats {
    pub n: u64,
    pub window_n: u64,
    pub window_mean: Vec<f64>,
    window_m2: Vec<f64>,
    pub sum_y2: Vec<f64>,
    pub sum_u2: Vec<f64>,
}

impl MimoStats {
    fn new(p: usize) -> Self {
        MimoStats {
            n: 0,
            window_n: 0,
            window_mean: vec![0.0; p],
            window_m2: vec![0.0; p],
            sum_y2: vec![0.0; p],
            sum_u2: vec![0.0; p],
        }
    }

    #[inline]
    fn push(&mut self, y: &[f64], u: &[f64], in_window: bool) {
        self.n += 1;
        for i in 0..y.len() {
            self.sum_y2[i] += y[i] * y[i];
            self.sum_u2[i] += u[i] * u[i];
        }
        if in_window {
            self.window_n += 1;
            let k = self.window_n as f64;
            for (i, yi) in y.iter().enumerate() {
                let d = yi - self.window_mean[i];
                self.window_mean[i] += d / k;
                self.window_m2[i] += d * (yi - self.window_mean[i]);
            }
        }
    }

    /// Variance of each `y_i` over the window (divides by the number of samples).
    pub fn var(&self) -> Vec<f64> {
        self.window_m2.iter().map(|m| if self.window_n == 0 { f64::NAN } else { m / self.window_n as f64 }).collect()
    }

    /// Mean square of each `y_i` over the run.
    pub fn ms(&self) -> Vec<f64> {
        self.sum_y2.iter().map(|s| s / self.n as f64).collect()
    }

    /// Mean square of each `u_i` over the run.
    pub fn ms_u(&self) -> Vec<f64> {
        self.sum_u2.iter().map(|s| s / self.n as f64).collect()
    }
}

/// Where the plant's noise comes from.
#[derive(Clone, Copy, Debug)]
pub enum MimoNoise<'a> {
    /// `e[t] = L w[t]`, `w` from [`Rng::new(seed)`](Rng::new); `chol` is `L`
    /// (row-major `p × p`, lower triangular; [`super::model::noise_factor`]).
    Seeded { seed: u64, chol: &'a [f64] },
    /// `e[t]` given, row-major `N × p`.
    Given(&'a [f64]),
}

/// A set point or load disturbance of the multivariable loop, per channel (the `p × p`
/// counterpart of [`adaptive::Signal`]).
#[derive(Clone, Copy, Debug, Default)]
pub enum Channels<'a> {
    /// Zero throughout.
    #[default]
    Zero,
    /// The same `p` values at every sample.
    Constant(&'a [f64]),
    /// Sample by sample, row-major `N × p`.
    Given(&'a [f64]),
}

/// The zeros [`Channels::Zero`] reads.
static ZEROS: [f64; MAX_CHANNELS] = [0.0; MAX_CHANNELS];

impl<'a> Channels<'a> {
    /// The `p` values at the 0-based sample `k`.
    #[inline(always)]
    fn at(&self, k: usize, p: usize) -> &'a [f64] {
        match *self {
            Channels::Zero => &ZEROS[..p],
            Channels::Constant(v) => v,
            Channels::Given(v) => &v[k * p..(k + 1) * p],
        }
    }

    /// Zero throughout (zero constants included).
    pub fn is_zero(&self) -> bool {
        match self {
            Channels::Zero => true,
            Channels::Constant(v) => v.iter().all(|x| *x == 0.0),
            Channels::Given(_) => false,
        }
    }

    fn check(&self, name: &str, n: usize, p: usize) -> Result<()> {
        let (v, len, what) = match *self {
            Channels::Zero => return Ok(()),
            Channels::Constant(v) => (v, p, format!("p = {p} values")),
            Channels::Given(v) => (v, n.saturating_mul(p), format!("N × p = {n} × {p} values")),
        };
        if v.len() != len {
            return Err(Error::Shape(format!("{name} has {} values, expected {what}", v.len())));
        }
        adaptive::check_signal_values(name, v)
    }
}

/// The exogenous signals of a multivariable run (`docs/tracking.md`): the set point `r[t]`
/// and the unmeasured load `v[t]` at the plant input (the plant gets `u[t] + v[t]`; the
/// estimator and the statistics see `u[t]`).
#[derive(Clone, Copy, Debug, Default)]
pub struct MimoExogenous<'a> {
    pub reference: Channels<'a>,
    pub load: Channels<'a>,
}

impl MimoExogenous<'_> {
    /// No set point, no load: the paper's regulator.
    pub const NONE: MimoExogenous<'static> = MimoExogenous { reference: Channels::Zero, load: Channels::Zero };

    /// The signals fit a run of `n` samples of `p` channels and are finite.
    pub fn check(&self, n: usize, p: usize) -> Result<()> {
        self.reference.check("the reference r", n, p)?;
        self.load.check("the load disturbance", n, p)
    }
}

/// Output of [`simulate`]: statistics per channel and, if asked, trajectories
/// (`y`, `u` row-major `K × p`, `θ̂` `K × d p`).
#[derive(Clone, Debug, Default)]
pub struct MimoSimResult {
    pub p: usize,
    pub stats: MimoStats,
    pub safeguards: Safeguards,
    pub t: Vec<u64>,
    pub y: Vec<f64>,
    pub u: Vec<f64>,
    pub theta: Vec<f64>,
    pub final_theta: Vec<f64>,
    /// `p × N` and `N × p`, row-major.
    pub control_gain: Vec<f64>,
    pub filter_gain: Vec<f64>,
    pub diverged_at: Option<u64>,
}

struct Run<'a> {
    p: usize,
    rng: Option<Rng>,
    chol: &'a [f64],
    given: Option<&'a [f64]>,
    w: Vec<f64>,
    window: (usize, usize),
    record: RecordSpec,
    res: MimoSimResult,
}

impl<'a> Run<'a> {
    fn new(cfg: &Config, n_samples: usize, noise: MimoNoise<'a>, window: (usize, usize), record: RecordSpec) -> Result<Self> {
        let p = cfg.p;
        adaptive::check_run(n_samples, window, record)?;
        let (rng, chol, given) = match noise {
            MimoNoise::Seeded { seed, chol } => {
                if chol.len() != p * p {
                    return Err(Error::Shape(format!("the noise factor must be {p}×{p}, got {} numbers", chol.len())));
                }
                if chol.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NonFinite("the noise covariance contains NaN or infinity".into()));
                }
                (Some(Rng::new(seed)), chol, None)
            }
            MimoNoise::Given(e) => {
                if Some(e.len()) != n_samples.checked_mul(p) {
                    return Err(Error::Shape(format!("noise has {} numbers, N × p = {} × {}", e.len(), n_samples, p)));
                }
                if e.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NonFinite("noise contains NaN or infinity".into()));
                }
                (None, &[][..], Some(e))
            }
        };
        let mut res = MimoSimResult { p, stats: MimoStats::new(p), ..Default::default() };
        if record.trajectories {
            let cap = (n_samples / record.decimate).saturating_add(1); // N = 2⁶⁴ − 1 must not wrap
            let too_big = |what: &str| adaptive::record_too_big(cap, what);
            let cp = cap.checked_mul(p).ok_or_else(|| too_big("y"))?;
            res.t.try_reserve_exact(cap).map_err(|_| too_big("t"))?;
            res.y.try_reserve_exact(cp).map_err(|_| too_big("y"))?;
            res.u.try_reserve_exact(cp).map_err(|_| too_big("u"))?;
            let n_theta = cap.checked_mul(cfg.n_params()).ok_or_else(|| too_big("theta"))?;
            res.theta.try_reserve_exact(n_theta).map_err(|_| too_big("theta"))?;
        }
        Ok(Run { p, rng, chol, given, w: vec![0.0; p], window, record, res })
    }

    #[inline]
    fn noise(&mut self, k: usize, e: &mut [f64]) {
        match (&mut self.rng, self.given) {
            (Some(r), _) => {
                for w in self.w.iter_mut() {
                    *w = r.normal();
                }
                lower_times(self.chol, &self.w, e);
            }
            (None, Some(g)) => e.copy_from_slice(&g[k * self.p..(k + 1) * self.p]),
            _ => e.fill(0.0),
        }
    }

    /// Sample `k`: `y` recorded, the statistics of `err` (`y`, or `y - r` towards a set point).
    #[inline]
    fn push(&mut self, k: usize, y: &[f64], err: &[f64], u: &[f64], theta: &[f64]) -> bool {
        let t = k + 1;
        // |u| too, as the single-channel loop: u² beyond 1e154 would make ms_u infinite
        if !(y.iter().all(|v| v.abs() <= DIVERGED) && u.iter().all(|v| v.abs() <= DIVERGED)) {
            self.res.diverged_at = Some(t as u64);
            return false;
        }
        self.res.stats.push(err, u, t >= self.window.0 && t <= self.window.1);
        if self.record.trajectories && k.is_multiple_of(self.record.decimate) {
            self.res.t.push(t as u64);
            self.res.y.extend_from_slice(y);
            self.res.u.extend_from_slice(u);
            self.res.theta.extend_from_slice(theta);
        }
        true
    }

    fn finish(mut self, ctl: &Controller) -> MimoSimResult {
        self.res.safeguards = ctl.safeguards;
        self.res.final_theta = ctl.theta().to_vec();
        self.res.control_gain = ctl.control_gain();
        self.res.filter_gain = ctl.filter_gain();
        self.res
    }
}

/// Every check [`simulate`] / [`monte_carlo`] make before running: the configuration,
/// the plant's `p` against the configuration's, and the run's arguments.
pub fn check(plant_p: usize, cfg: &Config, n_samples: usize, chol: &[f64], exo: MimoExogenous<'_>, window: (usize, usize)) -> Result<()> {
    cfg.validate()?;
    exo.check(n_samples, cfg.p)?;
    if plant_p != cfg.p {
        return Err(Error::Shape(format!(
            "the plant has {plant_p} channels, the controller is configured for p = {}",
            cfg.p
        )));
    }
    Run::new(cfg, n_samples, MimoNoise::Seeded { seed: 0, chol }, window, RecordSpec { trajectories: false, decimate: 1 })?;
    Ok(())
}

/// Run the multivariable closed loop for `t = 1 … N` (window 1-based inclusive);
/// `check` is called every 65 536 samples and may stop the run (Ctrl-C). With a set
/// point, or with the offset term, the controller steps through
/// [`Controller::step_reference`] and the statistics are those of `y - r`.
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    plant: &mut dyn MimoPlant,
    cfg: &Config,
    n_samples: usize,
    noise: MimoNoise<'_>,
    exo: MimoExogenous<'_>,
    window: (usize, usize),
    record: RecordSpec,
    probe_seed: u64,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<MimoSimResult> {
    let mut ctl = Controller::new(cfg.clone(), probe_seed)?;
    if plant.p() != cfg.p {
        return Err(Error::Shape(format!(
            "the plant has {} channels, the controller is configured for p = {}",
            plant.p(),
            cfg.p
        )));
    }
    let mut run = Run::new(cfg, n_samples, noise, window, record)?;
    exo.check(n_samples, cfg.p)?;
    let p = cfg.p;
    let track = ctl.tracking() || !exo.reference.is_zero();
    let with_load = !exo.load.is_zero();
    let (mut e, mut y, mut u) = (vec![0.0; p], vec![0.0; p], vec![0.0; p]);
    let (mut err, mut plant_u) = (vec![0.0; p], vec![0.0; p]);
    for k in 0..n_samples {
        if k & 0xFFFF == 0xFFFF {
            check()?;
        }
        run.noise(k, &mut e);
        plant.output(&e, &mut y);
        let r = exo.reference.at(k, p);
        if track {
            ctl.step_reference(&y, r, &mut u);
            for j in 0..p {
                err[j] = y[j] - r[j];
            }
        } else {
            ctl.step(&y, &mut u);
        }
        if with_load {
            for ((pu, uj), vj) in plant_u.iter_mut().zip(&u).zip(exo.load.at(k, p)) {
                *pu = uj + vj;
            }
            plant.push_input(&plant_u);
        } else {
            plant.push_input(&u);
        }
        if !run.push(k, &y, if track { &err } else { &y }, &u, ctl.theta()) {
            break;
        }
    }
    Ok(run.finish(&ctl))
}

/// Per-seed summary of one multivariable run (per channel; `+inf` for a diverged run).
#[derive(Clone, Debug, PartialEq)]
pub struct MimoSeedResult {
    pub var: Vec<f64>,
    pub ms: Vec<f64>,
    pub ms_u: Vec<f64>,
    pub safeguards: Safeguards,
    pub diverged_at: Option<u64>,
}

/// One multivariable Monte Carlo study: what every seed's run shares — the plant, the
/// configuration, the run's length, the noise covariance factor and the variance
/// window (the `p × p` counterpart of [`crate::montecarlo::Runs`]).
#[derive(Clone, Copy, Debug)]
pub struct MimoRuns<'a> {
    pub plant: &'a MimoPlantSpec,
    pub cfg: &'a Config,
    pub n_samples: usize,
    /// Lower Cholesky factor of the noise covariance `Σe`, row-major `p × p`.
    pub chol: &'a [f64],
    /// 1-based inclusive sample range of the variance.
    pub window: (usize, usize),
    /// The set point and load of every run.
    pub exo: MimoExogenous<'a>,
}

/// [`simulate`] for every seed in parallel (seed `s`: noise and probing input), on
/// `threads` threads; every check first; thread-count independent; `cancel` polled
/// every 65 536 samples.
pub fn monte_carlo(runs: &MimoRuns<'_>, seeds: &[u64], threads: Option<usize>, cancel: &AtomicBool) -> Result<Vec<MimoSeedResult>> {
    let MimoRuns { plant, cfg, n_samples, chol, window, exo } = *runs;
    check(plant.p(), cfg, n_samples, chol, exo, window)?;
    montecarlo::check_seeds(seeds, threads)?;
    let run = |seed: &u64| -> Result<MimoSeedResult> {
        let mut pl = plant.clone();
        let mut check = || if cancel.load(Ordering::Relaxed) { Err(Error::Interrupted) } else { Ok(()) };
        let r = simulate(
            &mut pl,
            cfg,
            n_samples,
            MimoNoise::Seeded { seed: *seed, chol },
            exo,
            window,
            RecordSpec { trajectories: false, decimate: 1 },
            *seed,
            &mut check,
        )?;
        if cancel.load(Ordering::Relaxed) {
            return Err(Error::Interrupted);
        }
        if r.diverged_at.is_some() {
            let inf = vec![f64::INFINITY; cfg.p];
            return Ok(MimoSeedResult { var: inf.clone(), ms: inf.clone(), ms_u: inf, safeguards: r.safeguards, diverged_at: r.diverged_at });
        }
        Ok(MimoSeedResult { var: r.stats.var(), ms: r.stats.ms(), ms_u: r.stats.ms_u(), safeguards: r.safeguards, diverged_at: None })
    };
    montecarlo::run_seeds(seeds, threads, run)
}
