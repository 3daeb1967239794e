//! The hand-written limit of `benches/limit_loop.rs` computes the library's numbers:
//! the library's `Controller` (default `Config` on the paper's plant (41), the plant
//! stepped here by hand with the noise of `lqgltr::rng::Rng`) and the limit, run on the
//! same seed, give the same `y[t]` and `u[t]` bit for bit, in shift and in delta form,
//! with the same safeguard counts. And the one safeguard path the limit does not
//! compute — the LQ gain the library designs with for an unstable estimated zero — is
//! taken on this plant only during the warm-up, where that gain is not applied.

#[allow(dead_code)] // the benchmark's entry points (`Limit::run`, the statistics) are not used here
#[path = "../benches/limit_loop.rs"]
mod limit_loop;

use limit_loop::{Limit, A, B, TS, WARMUP};
use lqgltr::adaptive::{Config, Controller, Formulation, Safeguards};
use lqgltr::rng::Rng;

/// The plant noise's standard deviation (`benches/iai.rs`, `benches/limit.rs`).
fn sigma() -> f64 {
    0.1f64.sqrt()
}

fn form(delta: bool) -> Formulation {
    if delta {
        Formulation::Delta
    } else {
        Formulation::Shift
    }
}

/// The library's loop, `n` samples: `y[t]`, `u[t]`, the safeguard counts, and the
/// samples at which the `unstable_zero` count rose.
fn library_run(delta: bool, seed: u64, n: usize) -> (Vec<f64>, Vec<f64>, Safeguards, Vec<u64>) {
    let mut ctl = Controller::new(Config::new(form(delta), TS, 2), seed).unwrap();
    let mut noise = Rng::new(seed);
    let (mut ys, mut us) = ([0.0f64; 3], [0.0f64; 3]);
    let (mut yv, mut uv, mut zero_at) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::new());
    for t in 1..=n as u64 {
        let e = sigma() * noise.normal();
        // (37) with the coefficients of (41), solved for y[t]
        let y = e - A[0] * ys[0] - A[1] * ys[1] - A[2] * ys[2] + B[0] * us[0] + B[1] * us[1] + B[2] * us[2];
        ys = [y, ys[0], ys[1]];
        let before = ctl.safeguards.unstable_zero;
        let mut u = [0.0];
        ctl.step(&[y], &mut u);
        if ctl.safeguards.unstable_zero != before {
            zero_at.push(t);
        }
        us = [u[0], us[0], us[1]];
        yv.push(y);
        uv.push(u[0]);
    }
    (yv, uv, ctl.safeguards, zero_at)
}

/// What a run of the limit counted: `small_hg`, `unstable_zero`, `riccati_failed`,
/// `lq_needed`, and the variance of `y`.
struct LimitCounts {
    small_hg: u64,
    unstable_zero: u64,
    riccati_failed: u64,
    ringing_zero: u64,
    lq_needed: u64,
    var: f64,
}

fn limit_run_in<const DELTA: bool>(mut lim: Limit<DELTA>, n: usize) -> (Vec<f64>, Vec<f64>, LimitCounts) {
    let (yu, uv): (Vec<f64>, Vec<f64>) = (0..n).map(|_| lim.sample()).unzip();
    let c = &lim.ctl;
    let counts = LimitCounts {
        small_hg: c.small_hg,
        unstable_zero: c.unstable_zero,
        riccati_failed: c.riccati_failed,
        ringing_zero: c.ringing_zero,
        lq_needed: c.lq_needed,
        var: lim.stats.var(),
    };
    (yu, uv, counts)
}

/// The limit's loop, `n` samples: `y[t]`, `u[t]` and its counts.
fn limit_run(delta: bool, seed: u64, n: usize) -> (Vec<f64>, Vec<f64>, LimitCounts) {
    if delta {
        limit_run_in(Limit::<true>::new(seed, sigma()), n)
    } else {
        limit_run_in(Limit::<false>::new(seed, sigma()), n)
    }
}

/// The first sample (1-based) at which two trajectories differ in any bit.
fn first_difference(a: &[f64], b: &[f64]) -> Option<usize> {
    a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits()).map(|i| i + 1)
}

const N: usize = 5000;

/// Seeds whose LQ fallback designs (unstable estimated zero) all fall in the warm-up,
/// in both forms (module docs of `limit_loop`): 3 is the seed of the benchmarks.
const SEEDS: [u64; 6] = [3, 11, 13, 15, 16, 29];

fn check_same_numbers(delta: bool) {
    for seed in SEEDS {
        let (ly, lu, lsg, _) = library_run(delta, seed, N);
        let (my, mu, lim) = limit_run(delta, seed, N);
        let f = form(delta);
        assert_eq!(first_difference(&ly, &my), None, "{f:?} seed {seed}: y differs (first sample shown)");
        assert_eq!(first_difference(&lu, &mu), None, "{f:?} seed {seed}: u differs (first sample shown)");
        // the safeguards the limit reproduces count the same, the others never act
        assert_eq!(lsg.small_hg, lim.small_hg, "{f:?} seed {seed}: small_hg");
        assert_eq!(lsg.unstable_zero, lim.unstable_zero, "{f:?} seed {seed}: unstable_zero");
        assert_eq!(lsg.ringing_zero, lim.ringing_zero, "{f:?} seed {seed}: ringing_zero");
        assert_eq!(lsg.riccati_failed, lim.riccati_failed, "{f:?} seed {seed}: riccati_failed");
        let rest = Safeguards { small_hg: 0, unstable_zero: 0, ringing_zero: 0, riccati_failed: 0, ..lsg };
        assert_eq!(rest, Safeguards::default(), "{f:?} seed {seed}: a safeguard the limit leaves out acted");
        assert_eq!(lim.lq_needed, 0, "{f:?} seed {seed}: an LQ design applied after the warm-up");
        // a run that regulates: small_hg acts at the start (θ̂0 = 0) and the loop is stable
        assert!(lsg.small_hg >= 1, "{f:?} seed {seed}: no small_hg at the start");
        let var = lim.var;
        assert!(var > 0.09 && var < 0.2, "{f:?} seed {seed}: var(y) = {var}");
        assert!(mu[N - 1] != 0.0 && mu[N - 1].is_finite());
    }
}

#[test]
fn limit_gives_the_library_numbers_in_shift_form() {
    check_same_numbers(false);
}

#[test]
fn limit_gives_the_library_numbers_in_delta_form() {
    check_same_numbers(true);
}

/// The comparison sees a difference in a single sample: another probing stream (the
/// probe seed only) changes `u` in the warm-up, and everything after.
#[test]
fn comparison_detects_another_probing_stream() {
    for delta in [false, true] {
        let (_, lu, _, _) = library_run(delta, 3, 200);
        let mu = if delta {
            let mut lim = Limit::<true>::new(3, sigma());
            lim.ctl = limit_loop::Controller::new(4);
            limit_run_in(lim, 200).1
        } else {
            let mut lim = Limit::<false>::new(3, sigma());
            lim.ctl = limit_loop::Controller::new(4);
            limit_run_in(lim, 200).1
        };
        let first = first_difference(&lu, &mu).expect("another probing stream gives other inputs");
        assert!(first <= WARMUP as usize, "first difference at sample {first}");
    }
}

/// Where the limit stops being the library: seed 0 in shift form has unstable-zero
/// designs after the warm-up (samples 11 on), where the library applies the LQ gain of
/// `nmp_rho`; the limit counts them in `lq_needed` and its inputs differ from then on.
#[test]
fn lq_design_after_the_warm_up_is_counted_and_changes_u() {
    let (_, lu, sg, zero_at) = library_run(false, 0, 200);
    let (_, mu, lim) = limit_run(false, 0, 200);
    assert!(zero_at.iter().any(|&t| t > WARMUP), "seed 0: {zero_at:?}");
    assert!(lim.lq_needed > 0);
    assert_eq!(sg.unstable_zero, lim.unstable_zero);
    let first = first_difference(&lu, &mu).expect("the LQ gain gives other inputs");
    assert!(first > WARMUP as usize, "first difference at sample {first}");
}

/// The timed samples of `benches/limit.rs` (1001-2000) are on the cheap-control path
/// on every run: over 200 seeds in each form, no unstable-zero design after sample
/// 1000 (the last one is near sample 150), and the DARE fails only at `t = 2` of the
/// delta form (`riccati_failed` once per run, the uncontrollable mode at `z = 1`).
#[test]
fn lq_fallback_ends_within_the_benchmark_preamble() {
    for delta in [false, true] {
        let mut last = 0;
        for seed in 0..200u64 {
            let (_, _, sg, zero_at) = library_run(delta, seed, 2000);
            last = last.max(zero_at.last().copied().unwrap_or(0));
            assert_eq!(sg.riccati_failed, u64::from(delta), "{:?} seed {seed}", form(delta));
        }
        assert!(last <= 1000, "{:?}: an unstable-zero design at sample {last}", form(delta));
        println!("{:?}: the last unstable-zero design of 200 runs at sample {last}", form(delta));
    }
}

