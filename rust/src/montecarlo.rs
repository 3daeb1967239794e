//! Monte Carlo over seeds, in parallel (rayon).
//!
//! Seed `s` drives the plant noise (`Rng::new(s)`) and the warm-up probing input, and
//! every run starts from a fresh plant and controller, so each seed's result depends
//! on nothing but `s`: the output is identical for any number of threads.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use crate::adaptive::{simulate_with, Config, ContinuousImpl, Controller, Exogenous, Noise, RecordSpec, Safeguards, SimLoop};
use crate::lanes::Lanes;
use crate::plant::PlantSpec;
use crate::{Error, Result};

/// Most worker threads a Monte Carlo run may ask for.
pub const MAX_THREADS: usize = 1024;

/// Per-seed summary of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedResult {
    /// Variance of `y` over the window.
    pub var: f64,
    /// Mean square of `y` over the whole run.
    pub ms: f64,
    /// Mean square of `u` over the whole run.
    pub ms_u: f64,
    pub safeguards: Safeguards,
    /// The run diverged (`|y|` beyond [`crate::adaptive::DIVERGED`]) at this sample;
    /// `var`, `ms` and `ms_u` are then `+inf`.
    pub diverged_at: Option<u64>,
}

/// One Monte Carlo study: what every seed's run shares — the plant, the configuration,
/// the run's length, the noise standard deviation, the set point and load disturbance
/// ([`Exogenous`], `docs/tracking.md`) and the variance window. The run of seed `s` is
/// this one with the plant noise and the probing input seeded by `s`.
#[derive(Clone, Copy, Debug)]
pub struct Runs<'a> {
    pub plant: &'a PlantSpec,
    pub cfg: &'a Config,
    pub n_samples: usize,
    /// Standard deviation of the plant noise.
    pub sigma: f64,
    pub exo: Exogenous<'a>,
    /// 1-based inclusive sample range of the variance.
    pub window: (usize, usize),
}

impl<'a> Runs<'a> {
    /// The runs of the paper's regulator (no set point, no load).
    pub fn new(plant: &'a PlantSpec, cfg: &'a Config, n_samples: usize, sigma: f64, window: (usize, usize)) -> Self {
        Runs { plant, cfg, n_samples, sigma, exo: Exogenous::NONE, window }
    }

    /// The same runs with the set point and load disturbance `exo` in every one.
    pub fn with_exogenous(self, exo: Exogenous<'a>) -> Self {
        Runs { exo, ..self }
    }
}

/// Every check [`monte_carlo`] makes before it starts a thread, without running anything:
/// a study can validate all of its points first.
pub fn check(runs: &Runs<'_>, seeds: &[u64], threads: Option<usize>) -> Result<()> {
    check_seeds(seeds, threads)?;
    let cfg = runs.cfg;
    if cfg.continuous_impl == ContinuousImpl::Hybrid {
        return Err(Error::InvalidValue(
            "monte_carlo runs the sampled designs; use the hybrid simulation (simulate(..., continuous_impl='hybrid')) per seed".into(),
        ));
    }
    Controller::new(cfg.clone(), 0)?;
    SimLoop::new(cfg, runs.n_samples, Noise::Seeded { seed: 0, sigma: runs.sigma }, runs.window, RecordSpec { trajectories: false, decimate: 1 })?;
    runs.exo.check(runs.n_samples)
}

/// Run `seeds` in parallel on `threads` threads (`None`: all cores). The configuration
/// and the run's arguments are checked before any thread starts (a bad one is an error,
/// not a failed seed). `cancel` is polled every 65 536 samples of every run; setting it
/// stops the whole batch with [`Error::Interrupted`].
///
/// Configurations the lane engine covers ([`crate::lanes::supported`]) run several seeds
/// per thread in SIMD lanes, chosen by [`Lanes::from_env`] (`LQGLTR_LANES`, default
/// the widest the CPU has); the results are the same as the scalar engine's, bit for
/// bit. [`monte_carlo_lanes`] chooses explicitly. Runs with a set point or a load run on
/// the scalar engine.
pub fn monte_carlo(runs: &Runs<'_>, seeds: &[u64], threads: Option<usize>, cancel: &AtomicBool) -> Result<Vec<SeedResult>> {
    run_engine(runs, seeds, threads, cancel, Lanes::from_env()?)
}

/// [`monte_carlo`] with the engine chosen by `lanes` ([`Lanes::Scalar`]: one seed at a
/// time per thread; otherwise blocks of 4 or 8 seeds in SIMD lanes where the
/// configuration allows it). The result does not depend on the choice.
pub fn monte_carlo_lanes(runs: &Runs<'_>, seeds: &[u64], threads: Option<usize>, cancel: &AtomicBool, lanes: Lanes) -> Result<Vec<SeedResult>> {
    run_engine(runs, seeds, threads, cancel, lanes)
}

fn run_engine(runs: &Runs<'_>, seeds: &[u64], threads: Option<usize>, cancel: &AtomicBool, lanes: Lanes) -> Result<Vec<SeedResult>> {
    check(runs, seeds, threads)?;
    let exo = runs.exo;
    let plain = exo.reference.is_zero() && exo.load.is_zero();
    let width = if plain { lane_width(runs.cfg, lanes) } else { 1 };
    if width == 1 {
        return run_seeds(seeds, threads, |s: &u64| run_scalar(runs, *s, cancel));
    }
    let regulator = runs.with_exogenous(Exogenous::NONE);
    let scalar = |seed: u64| run_scalar(&regulator, seed, cancel);
    let Runs { plant, cfg, n_samples, sigma, window, .. } = *runs;
    let blocks: Result<Vec<Vec<SeedResult>>> = pool(threads)?.install(|| {
        seeds
            .par_chunks(width)
            .map(|block| crate::lanes::run_seeds(width, plant, cfg, n_samples, sigma, window, block, cancel, &scalar))
            .collect()
    });
    Ok(blocks?.into_iter().flatten().collect())
}

/// The seeds per block the engine runs `cfg` with under `lanes`: 1 (the scalar engine)
/// unless the lane engine covers the configuration ([`crate::lanes::supported`]).
pub fn lane_width(cfg: &Config, lanes: Lanes) -> usize {
    if crate::lanes::supported(cfg) {
        lanes.width()
    } else {
        1
    }
}

/// One seed on the scalar engine.
pub(crate) fn run_scalar(runs: &Runs<'_>, seed: u64, cancel: &AtomicBool) -> Result<SeedResult> {
    let Runs { plant, cfg, n_samples, sigma, exo, window } = *runs;
    let mut p = plant.clone();
    let mut check = || {
        if cancel.load(Ordering::Relaxed) {
            Err(Error::Interrupted)
        } else {
            Ok(())
        }
    };
    let r = simulate_with(
        &mut p,
        cfg,
        n_samples,
        Noise::Seeded { seed, sigma },
        exo,
        window,
        RecordSpec { trajectories: false, decimate: 1 },
        seed,
        &mut check,
    )?;
    if cancel.load(Ordering::Relaxed) {
        return Err(Error::Interrupted);
    }
    if r.diverged_at.is_some() {
        let inf = f64::INFINITY;
        return Ok(SeedResult { var: inf, ms: inf, ms_u: inf, safeguards: r.safeguards, diverged_at: r.diverged_at });
    }
    Ok(SeedResult {
        var: r.stats.var(),
        ms: r.stats.ms(),
        ms_u: r.stats.ms_u(),
        safeguards: r.safeguards,
        diverged_at: None,
    })
}

/// The seeds are not empty and `threads` (if given) is between 1 and [`MAX_THREADS`].
pub(crate) fn check_seeds(seeds: &[u64], threads: Option<usize>) -> Result<()> {
    if seeds.is_empty() {
        return Err(Error::InvalidValue("seeds is empty".into()));
    }
    if let Some(t) = threads {
        if t == 0 || t > MAX_THREADS {
            return Err(Error::InvalidValue(format!("threads must be between 1 and {MAX_THREADS}, got {t}")));
        }
    }
    Ok(())
}

/// A pool of `threads` threads (`None`: all cores).
fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        builder = builder.num_threads(t);
    }
    builder
        .build()
        .map_err(|e| Error::InvalidValue(format!("could not start the thread pool: {e}")))
}

/// `run` for every seed on a pool of `threads` threads (`None`: all cores), results in
/// the order of the seeds (also used by the multivariable loop's Monte Carlo).
pub(crate) fn run_seeds<T, F>(seeds: &[u64], threads: Option<usize>, run: F) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(&u64) -> Result<T> + Sync + Send,
{
    pool(threads)?.install(|| seeds.par_iter().map(run).collect())
}
