//! Monte Carlo seeds in SIMD lanes: `L` seeds of one configuration advance together,
//! one per lane of an AVX2 (`L = 4`) or AVX-512 (`L = 8`) register.
//!
//! One sample of the adaptive loop is a chain of dependent operations (estimator →
//! redesign → filter → plant → next sample), so the scalar engine waits on latencies;
//! independent seeds side by side turn that into throughput. The engine
//! (`engine`) performs, lane by lane, the scalar engine's floating-point operations
//! in their order, so each seed's [`SeedResult`] is bit for bit the one
//! [`crate::adaptive::simulate`] gives (tested against it in `tests`).
//!
//! What it covers ([`supported`]): the shift and delta formulations with cheap control
//! (`ρ = 0`), RLS on an ARX model of order 1 to 4, estimation on, any forgetting factor,
//! `P0`, `θ0`, `hg_min`, `nmp_rho`, `ringing_limit` (the zero fallback runs per lane),
//! saturation and warm-up, on an ARMAX or state-space plant, or an ARMAX plant that
//! follows a schedule ([`crate::schedule`]). Everything else — LQ
//! (`ρ > 0`, a warm DARE per sample and lane, where lanes do not pay), the continuous
//! formulation, ARMAX models (RPLR / RPEM), fixed estimates, orders above 4 — runs on
//! the scalar engine; [`crate::montecarlo::monte_carlo`] decides, and the results are
//! the same either way.
//!
//! The lane width is chosen at run time ([`Lanes::width`]): AVX-512F where the CPU has
//! it, else AVX2, else the scalar engine, so one binary serves every x86-64; other
//! architectures use the scalar engine. The environment variable `LQGLTR_LANES`
//! (`auto`, `1` = the scalar engine, `4`, `8`) overrides it, for tests and benchmarks.

mod engine;
pub(crate) mod simd;

use std::sync::atomic::AtomicBool;

use nalgebra::DMatrix;

use crate::adaptive::{Config, Formulation};
use crate::estimate::{Estimator, Method, Orders};
use crate::montecarlo::{Runs, SeedResult};
use crate::plant::PlantSpec;
use crate::{poly, Error, Result};

pub(crate) use engine::LaneOut;


/// Largest model order the lane engine runs.
pub const MAX_LANE_ORDER: usize = 4;

/// Which Monte Carlo engine runs the seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lanes {
    /// The widest lanes this CPU has (8 with AVX-512F, 4 with AVX2), else the scalar engine.
    Auto,
    /// The scalar engine, one seed at a time per thread.
    Scalar,
    /// At most this many lanes (4 or 8); capped by what the CPU has.
    Width(usize),
}

impl Lanes {
    /// The name of the environment variable read by [`Lanes::from_env`].
    pub const ENV: &'static str = "LQGLTR_LANES";

    /// `auto`, `1` (or `scalar`, `off`), `4` or `8`.
    pub fn parse(s: &str) -> Result<Self> {
        match s.trim() {
            "" | "auto" => Ok(Lanes::Auto),
            "1" | "scalar" | "off" => Ok(Lanes::Scalar),
            "4" => Ok(Lanes::Width(4)),
            "8" => Ok(Lanes::Width(8)),
            other => Err(Error::InvalidValue(format!(
                "{} must be 'auto', '1' (the scalar engine), '4' or '8', got {other:?}",
                Lanes::ENV
            ))),
        }
    }

    /// From `LQGLTR_LANES` (unset: [`Lanes::Auto`]).
    pub fn from_env() -> Result<Self> {
        match std::env::var(Lanes::ENV) {
            Ok(v) => Lanes::parse(&v),
            Err(_) => Ok(Lanes::Auto),
        }
    }

    /// Lanes this CPU runs for the request: 8, 4 or 1 (the scalar engine).
    pub fn width(self) -> usize {
        let have = cpu_width();
        match self {
            Lanes::Scalar => 1,
            Lanes::Auto => have,
            Lanes::Width(w) => w.min(have),
        }
    }
}

/// The widest lanes of this CPU (8: AVX-512F, 4: AVX2, 1: neither).
pub fn cpu_width() -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return 8;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return 4;
        }
    }
    1
}

/// Does the lane engine run this configuration (see the module docs)?
pub fn supported(cfg: &Config) -> bool {
    if !matches!(cfg.form, Formulation::Shift | Formulation::Delta) || cfg.order > MAX_LANE_ORDER {
        return false;
    }
    // Every field the lane engine reads is copied into the default configuration; any
    // other field that differs from its default (including fields added later) sends
    // the run to the scalar engine.
    let mut canon = Config::new(cfg.form, cfg.ts, cfg.order);
    canon.forgetting = cfg.forgetting;
    canon.p0 = cfg.p0;
    canon.theta0 = cfg.theta0.clone();
    canon.hg_min = cfg.hg_min;
    canon.nmp_rho = cfg.nmp_rho;
    canon.ringing_limit = cfg.ringing_limit;
    canon.u_max = cfg.u_max;
    canon.warmup = cfg.warmup;
    canon.excitation = cfg.excitation;
    // not read by the shift and delta loops
    canon.mu = cfg.mu;
    canon.continuous_impl = cfg.continuous_impl;
    canon == *cfg && canon.rho == 0.0 && canon.nc == 0 && canon.method == Method::Rls && canon.estimate
}

/// Does the lane engine run this plant: a single-channel one?
pub fn supported_plant(plant: &PlantSpec) -> bool {
    matches!(plant, PlantSpec::Armax(_) | PlantSpec::StateSpace(_) | PlantSpec::ScheduledArmax(_))
}

/// The constants of a run, as the scalar engine derives them from the configuration.
pub(crate) struct Setup {
    n_samples: usize,
    sigma: f64,
    window: (usize, usize),
    ts: f64,
    delta_ts: Option<f64>,
    inv_ts: f64,
    lambda: f64,
    inv_lambda: f64,
    max_trace: f64,
    trace_thr: f64,
    trace0: f64,
    p0: f64,
    theta0: Vec<f64>,
    /// The noise polynomial in the model's coordinates, padded: zeros (shift) or the
    /// delta `C_δ` of `C(q) = qⁿ` (`Controller::new`'s `cdelta_arx`).
    c_model: Vec<f64>,
    hg_min: f64,
    nmp_rho: f64,
    ringing_limit: f64,
    u_max: Option<f64>,
    warmup: usize,
    excitation: f64,
}

impl Setup {
    fn new(runs: &Runs<'_>) -> Result<Self> {
        let Runs { cfg, n_samples, window, .. } = *runs;
        let sigma = runs.noise_factor[0]; // one channel (`supported`)
        let n = cfg.order;
        let np = cfg.n_params();
        let p0m = DMatrix::identity(np, np) * cfg.p0;
        let theta0 = cfg.theta0.clone().unwrap_or_else(|| vec![0.0; np]);
        let est = Estimator::new(Orders::siso(n, n, 0), Method::Rls, cfg.form.estimator_form(cfg.ts), cfg.forgetting, &p0m, &theta0)?;
        let max_trace = est.max_trace();
        let c_model = match cfg.form {
            Formulation::Delta => poly::shift_to_delta(&vec![0.0; n], &[], &[], cfg.ts).0,
            _ => vec![0.0; n],
        };
        let lambda = cfg.forgetting;
        Ok(Setup {
            n_samples,
            sigma,
            window,
            ts: cfg.ts,
            delta_ts: cfg.form.delta_ts(cfg.ts),
            inv_ts: 1.0 / cfg.ts,
            lambda,
            inv_lambda: 1.0 / lambda,
            max_trace,
            trace_thr: lambda * max_trace * (1.0 - 1e-12),
            trace0: p0m.trace(),
            p0: p0m[(0, 0)],
            theta0,
            c_model,
            hg_min: cfg.hg_min,
            nmp_rho: cfg.nmp_rho,
            ringing_limit: cfg.ringing_limit,
            u_max: cfg.u_max,
            warmup: cfg.warmup,
            excitation: cfg.excitation,
        })
    }
}

/// Run `seeds` (at most `width` of them) of `runs` in one block of `width` lanes;
/// `width` is 4 or 8 and must be what [`Lanes::width`] allows on this CPU, the runs
/// must be [`supported`] (configuration and plant). Lanes beyond `seeds.len()` repeat
/// the last seed and are dropped.
pub(crate) fn run_block(width: usize, runs: &Runs<'_>, seeds: &[u64], cancel: &AtomicBool) -> Result<Vec<LaneOut>> {
    let (plant, cfg) = (runs.plant, runs.cfg);
    assert!(!seeds.is_empty() && seeds.len() <= width && supported(cfg) && supported_plant(plant) && width <= cpu_width());
    let s = Setup::new(runs)?;
    let delta = cfg.form == Formulation::Delta;
    let mut out = match width {
        4 => dispatch::run4(&s, plant, &pad::<4>(seeds), cfg.order, delta, cancel)?.into_iter().collect::<Vec<_>>(),
        8 => dispatch::run8(&s, plant, &pad::<8>(seeds), cfg.order, delta, cancel)?.into_iter().collect::<Vec<_>>(),
        w => unreachable!("no {w}-lane engine"),
    };
    out.truncate(seeds.len());
    Ok(out)
}

/// One block of the lane engine on the calling thread (for instruction-count
/// benchmarks and profiling): `seeds` (at most `width`) of `runs` on `width` = 4 or 8
/// lanes. `None` when this CPU lacks the width or the lanes do not cover the runs (a
/// set point or load included); a seed the block hands back to the scalar engine is
/// run there.
pub fn run_lane_block(width: usize, runs: &Runs<'_>, seeds: &[u64]) -> Option<Result<Vec<SeedResult>>> {
    let covered = supported(runs.cfg) && supported_plant(runs.plant) && runs.exo.is_none();
    if !(covered && matches!(width, 4 | 8) && width <= cpu_width() && !seeds.is_empty() && seeds.len() <= width) {
        return None;
    }
    let cancel = AtomicBool::new(false);
    if let Err(e) = crate::montecarlo::check(runs, seeds, Some(1)) {
        return Some(Err(e));
    }
    let scalar = |s: u64| crate::montecarlo::run_scalar(runs, s, &cancel);
    Some(run_seeds(width, runs, seeds, &cancel, &scalar))
}

fn pad<const L: usize>(seeds: &[u64]) -> [u64; L] {
    let mut s = [*seeds.last().expect("seeds is not empty"); L];
    s[..seeds.len()].copy_from_slice(seeds);
    s
}

/// The compiled engines: one per (width, order, form), each inside a function compiled
/// for the instruction set of its width.
mod dispatch {
    use super::engine::{Block, LaneOut};
    use super::Setup;
    use crate::plant::PlantSpec;
    use crate::Result;
    use std::sync::atomic::AtomicBool;

    macro_rules! engines {
        ($name:ident, $tf:ident, $feat:literal, $l:literal) => {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = $feat)]
            fn $tf(s: &Setup, plant: &PlantSpec, seeds: &[u64; $l], order: usize, delta: bool, cancel: &AtomicBool) -> Result<[LaneOut; $l]> {
                match (order, delta) {
                    (1, false) => Block::<$l, 1, 2, 1, false>::new(s, plant, seeds).run(s, cancel),
                    (1, true) => Block::<$l, 1, 2, 1, true>::new(s, plant, seeds).run(s, cancel),
                    (2, false) => Block::<$l, 2, 4, 6, false>::new(s, plant, seeds).run(s, cancel),
                    (2, true) => Block::<$l, 2, 4, 6, true>::new(s, plant, seeds).run(s, cancel),
                    (3, false) => Block::<$l, 3, 6, 15, false>::new(s, plant, seeds).run(s, cancel),
                    (3, true) => Block::<$l, 3, 6, 15, true>::new(s, plant, seeds).run(s, cancel),
                    (4, false) => Block::<$l, 4, 8, 28, false>::new(s, plant, seeds).run(s, cancel),
                    (4, true) => Block::<$l, 4, 8, 28, true>::new(s, plant, seeds).run(s, cancel),
                    (n, _) => unreachable!("order {n} is not run in lanes"),
                }
            }

            pub(super) fn $name(s: &Setup, plant: &PlantSpec, seeds: &[u64; $l], order: usize, delta: bool, cancel: &AtomicBool) -> Result<[LaneOut; $l]> {
                #[cfg(target_arch = "x86_64")]
                {
                    // SAFETY: run_block admits this width only when cpu_width() (run-time
                    // feature detection) reports the instruction set.
                    unsafe { $tf(s, plant, seeds, order, delta, cancel) }
                }
                #[cfg(not(target_arch = "x86_64"))]
                {
                    let _ = (s, plant, seeds, order, delta, cancel);
                    unreachable!("no lanes on this architecture")
                }
            }
        };
    }

    engines!(run4, run4_avx2, "avx2", 4);
    engines!(run8, run8_avx512, "avx512f,avx512dq,avx512vl", 8);
}

/// The seeds of a Monte Carlo run on `width` lanes, in blocks; seeds a block hands back
/// are run by `scalar`.
pub(crate) fn run_seeds(
    width: usize,
    runs: &Runs<'_>,
    seeds: &[u64],
    cancel: &AtomicBool,
    scalar: &(dyn Fn(u64) -> Result<SeedResult> + Sync),
) -> Result<Vec<SeedResult>> {
    let block = run_block(width, runs, seeds, cancel)?;
    block
        .into_iter()
        .zip(seeds)
        .map(|(o, s)| match o {
            LaneOut::Done(r) => Ok(r),
            LaneOut::Scalar => scalar(*s),
        })
        .collect()
}

#[cfg(test)]
mod tests;
