//! Tests of the loop: sample-for-sample against the independent NumPy loop
//! (`tests/reference_loop.py`, fixtures written by `tests/make_rust_fixtures.py`), each
//! safeguard, Monte Carlo thread-count independence, the hybrid simulation, and the
//! configuration's checks.

use crate::adaptive::SingleChannel;
use std::sync::atomic::AtomicBool;

use nalgebra::DMatrix;

use super::*;
use crate::montecarlo::{monte_carlo, monte_carlo_telemetry, Runs};
use crate::plant::{ArmaxPlant, ContinuousPlant, PlantSpec};
use crate::{poly, riccati, Error};

// ---------------------------------------------------------------- fixtures

struct Fixture {
    name: &'static str,
    form: Formulation,
    imp: ContinuousImpl,
    ts: f64,
    order: usize,
    rho: f64,
    controller: ControlLaw,
    offset: bool,
    r: Vec<f64>,
    load: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    theta0: Vec<f64>,
    noise: Vec<f64>,
    y: Vec<f64>,
    u: Vec<f64>,
    theta: Vec<f64>,
}

fn parse(name: &'static str, text: &str) -> Fixture {
    let mut fields = std::collections::HashMap::new();
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let mut it = line.split_whitespace();
        let key = it.next().unwrap();
        fields.insert(key, it.collect::<Vec<&str>>());
    }
    let word = |k: &str| fields[k][0];
    let nums = |k: &str| -> Vec<f64> { fields[k].iter().map(|v| v.parse::<f64>().unwrap()).collect() };
    Fixture {
        name,
        form: Formulation::parse(word("form")).unwrap(),
        imp: ContinuousImpl::parse(word("continuous_impl")).unwrap(),
        ts: nums("ts")[0],
        order: word("order").parse().unwrap(),
        rho: nums("rho")[0],
        controller: ControlLaw::parse(word("controller")).unwrap(),
        offset: word("offset") == "true",
        r: nums("r"),
        load: nums("load"),
        a: nums("a"),
        b: nums("b"),
        theta0: nums("theta0"),
        noise: nums("noise"),
        y: nums("y"),
        u: nums("u"),
        theta: nums("theta"),
    }
}

macro_rules! fixture {
    ($name:literal) => {
        parse($name, include_str!(concat!("testdata/", $name, ".txt")))
    };
}

fn fixtures() -> Vec<Fixture> {
    vec![
        fixture!("shift"),
        fixture!("delta"),
        fixture!("delta_ts02"),
        fixture!("continuous"),
        fixture!("continuous_zoh"),
        fixture!("shift_lq"),
        fixture!("delta_lq"),
        fixture!("shift_predictor"),
        fixture!("delta_predictor"),
        fixture!("shift_lq_predictor"),
        fixture!("shift_tracking"),
        fixture!("delta_tracking"),
        fixture!("delta_predictor_tracking"),
        fixture!("continuous_tracking"),
        fixture!("shift_lq_setpoint"),
    ]
}

fn no_check() -> impl FnMut() -> crate::Result<()> {
    || Ok(())
}

/// A fixture's signal (empty: none).
fn signal(v: &[f64]) -> Signal<'_> {
    if v.is_empty() {
        Signal::Zero
    } else {
        Signal::Given(v)
    }
}

fn amax(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The engine against the NumPy reference loop, sample for sample, to the tolerance of
/// `tests/test_adaptive.py` (`1e-9` times the larger of 1 and the largest `|u|` for
/// `y` and `u`, the largest `|θ̂|` for `θ̂`).
#[test]
fn loop_equals_the_reference_loop_sample_for_sample() {
    for f in fixtures() {
        let mut cfg = Config::new(f.form, f.ts, f.order);
        cfg.rho = f.rho;
        cfg.warmup = 0;
        cfg.theta0 = Some(f.theta0.clone());
        cfg.continuous_impl = f.imp;
        cfg.controller = f.controller;
        cfg.offset = f.offset;
        let n = f.noise.len();
        let mut plant = ArmaxPlant::new(&f.a, &f.b, &[]).unwrap();
        let exo = Exogenous { reference: signal(&f.r), load: signal(&f.load) };
        let r = simulate(&mut plant, &cfg, &Run { n_samples: n, noise: Noise::Given(&f.noise), exo, window: (1, n), record: RecordSpec::trajectories(1), probe_seed: 0 }, &mut no_check())
        .unwrap();
        assert_eq!((r.y.len(), r.u.len(), r.theta.len()), (n, n, f.theta.len()), "{}", f.name);
        assert!(amax(&f.u) > 0.0, "{}: the reference never controlled", f.name);
        let scale = amax(&f.u).max(1.0);
        let tscale = amax(&f.theta).max(1.0);
        for k in 0..n {
            assert!((r.y[k] - f.y[k]).abs() <= 1e-9 * scale, "{} y[{k}]: {} vs {}", f.name, r.y[k], f.y[k]);
            assert!((r.u[k] - f.u[k]).abs() <= 1e-9 * scale, "{} u[{k}]: {} vs {}", f.name, r.u[k], f.u[k]);
        }
        for (k, (x, w)) in r.theta.iter().zip(&f.theta).enumerate() {
            assert!((x - w).abs() <= 1e-9 * tscale, "{} theta[{k}]: {x} vs {w}", f.name);
        }
    }
}

// ---------------------------------------------------------------- safeguards

/// A non-adaptive controller on the 2nd-order ARX model `θ0` (no warm-up).
fn fixed(form: Formulation, theta0: &[f64]) -> Config {
    let mut cfg = Config::new(form, 0.5, 2);
    cfg.warmup = 0;
    cfg.estimate = false;
    cfg.theta0 = Some(theta0.to_vec());
    cfg
}

const GOOD: [f64; 4] = [-1.5, 0.7, 1.0, 0.5];

#[test]
fn small_hg_holds_the_last_design() {
    let mut ctl = Controller::new(fixed(Formulation::Shift, &GOOD), 0).unwrap();
    ctl.step1(0.1);
    assert!(ctl.has_design());
    let good = ctl.control_gain();
    ctl.inject_theta(&[-1.5, 0.7, 1e-9, 0.5]).unwrap();
    let u = ctl.step1(0.1);
    assert_eq!(ctl.safeguards.small_hg, 1);
    assert!(u.is_finite());
    assert_eq!(ctl.control_gain(), good);
    // b1 = 0 exactly is refused whatever hg_min is
    let mut cfg = fixed(Formulation::Delta, &GOOD);
    cfg.hg_min = 0.0;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    ctl.inject_theta(&[1.0, 0.5, 0.0, 0.3]).unwrap();
    ctl.step1(0.1);
    assert_eq!(ctl.safeguards.small_hg, 1);
    assert!(!ctl.has_design());
}

#[test]
fn nonfinite_estimate_resets_the_estimator_and_holds() {
    let mut cfg = Config::new(Formulation::Shift, 0.5, 2);
    cfg.warmup = 0;
    cfg.theta0 = Some(GOOD.to_vec());
    let mut ctl = Controller::new(cfg, 0).unwrap();
    assert!(ctl.step1(0.3).is_finite() && ctl.has_design());
    let before = ctl.theta().to_vec();
    let good = ctl.control_gain();
    ctl.inject_theta(&[f64::NAN, 0.7, 1.0, 0.5]).unwrap();
    let u = ctl.step1(0.2);
    assert!(u.is_finite());
    assert_eq!(ctl.safeguards.nonfinite_estimate, 1);
    assert_eq!(ctl.control_gain(), good, "the design is held");
    // the estimator restarted from the last finite estimate (θ̂ after the first sample)
    assert_eq!(ctl.theta(), &before[..]);
    assert!(ctl.theta().iter().all(|v| v.is_finite()));
}

#[test]
fn lq_row_that_overflows_is_refused_and_the_loop_opened() {
    // outliers drive the estimate to ~1e68 (a) and ~1e85 (b), finite; at the last sample
    // X g and ρ + gᵀXg overflow and the LQ row would be inf / inf (a case proptest found)
    let ys = [
        -1.0000000000000002e151, 1.1945056323965353, 0.0, -1e-17, 0.6048440636088463, -2.275850776752587e74, 1.0,
        0.0, -8.538592158688966e18, 0.0, 0.0, 0.4499527707478536, 1.2021047392389022, -2.3107761749066493,
        -2.0038473433726693, 0.0, 0.0, -2.3081338403889244, 0.0, -1e-14, 1.0721701699070296, 0.0,
        -1.1240152963950722, -2.777887987949561, -1.4776745618605459e106,
    ];
    for generic in [false, true] {
        design::single::GENERIC_ONLY.with(|c| c.set(generic)); // the n = 2 kernel, then the generic solve
        let mut cfg = Config::new(Formulation::Shift, 0.001, 2);
        cfg.rho = 0.5257103513890468;
        cfg.u_max = Some(0.5209583412599482);
        let mut ctl = Controller::new(cfg, 1).unwrap();
        let mut last = 0.0;
        for y in ys {
            last = ctl.step1(y);
        }
        design::single::GENERIC_ONLY.with(|c| c.set(false));
        assert!(ctl.theta().iter().all(|v| v.is_finite() && v.abs() > 1e60), "{:?}", ctl.theta());
        assert_eq!(ctl.safeguards.nonfinite_control, 0, "generic = {generic}");
        // the held design does not stabilise a model of that size, nor does a fallback
        // exist (its DARE overflows too): the loop is open
        assert!(ctl.safeguards.riccati_failed > 0 && ctl.safeguards.open_loop > 0, "{:?}", ctl.safeguards);
        assert!(!ctl.has_design() && last == 0.0, "u = {last}");
    }
}

/// The LQ row for `Q = hᵀh`, `R = ρ` on the shift model, by the public DARE.
fn lq_gain(theta: &[f64], rho: f64) -> Vec<f64> {
    let f = DMatrix::from_row_slice(2, 2, &[-theta[0], 1.0, -theta[1], 0.0]);
    let g = DMatrix::from_column_slice(2, 1, &theta[2..4]);
    let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let x = riccati::dare(&f, &g, &q, &DMatrix::from_element(1, 1, rho), None).unwrap().x;
    let gx = g.transpose() * &x;
    let den = rho + (&gx * &g)[(0, 0)];
    let k = gx * &f / (-den);
    k.iter().copied().collect()
}

#[test]
fn unstable_zero_falls_back_to_the_stabilising_lq_gain() {
    // b = (1, 2): zero at z = -2
    let theta = [-1.5, 0.7, 1.0, 2.0];
    let mut cfg = fixed(Formulation::Shift, &theta);
    cfg.nmp_rho = 1e-2;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    ctl.step1(0.1);
    assert!(ctl.has_design());
    assert_eq!(ctl.safeguards.unstable_zero, 1);
    let kc = ctl.control_gain();
    let want = lq_gain(&theta, 1e-2);
    for (x, w) in kc.iter().zip(&want) {
        assert!((x - w).abs() <= 1e-10 * w.abs().max(1.0), "{kc:?} vs {want:?}");
    }
    // the closed loop F + G Kc is stable: characteristic polynomial Schur stable
    let f = DMatrix::from_row_slice(2, 2, &[1.5, 1.0, -0.7, 0.0]);
    let g = DMatrix::from_column_slice(2, 1, &[1.0, 2.0]);
    let acl = &f + &g * DMatrix::from_row_slice(1, 2, &kc);
    assert!(poly::schur_stable(&[1.0, -acl.trace(), acl.determinant()]));
    // nmp_rho = 0: the design is refused (held; here none exists yet)
    let mut cfg = fixed(Formulation::Shift, &theta);
    cfg.nmp_rho = 0.0;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    assert_eq!(ctl.step1(0.1), 0.0);
    assert!(!ctl.has_design() && ctl.safeguards.unstable_zero == 1);
    // rho > 0: the LQ design is used as it is, only counted
    let mut cfg = fixed(Formulation::Shift, &theta);
    cfg.rho = 0.1;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    ctl.step1(0.1);
    assert!(ctl.has_design() && ctl.safeguards.unstable_zero == 1);
}

#[test]
fn ringing_zero_is_not_cancelled() {
    // b = (1, 0.9): zero at z = -0.9, stable but beyond ringing_limit = 0.8
    let theta = [-1.5, 0.7, 1.0, 0.9];
    let mut cfg = fixed(Formulation::Shift, &theta);
    cfg.nmp_rho = 1e-2;
    cfg.ringing_limit = 0.8;
    let mut ctl = Controller::new(cfg.clone(), 0).unwrap();
    ctl.step1(0.1);
    assert!(ctl.has_design());
    assert_eq!((ctl.safeguards.ringing_zero, ctl.safeguards.unstable_zero), (1, 0));
    let kc = ctl.control_gain();
    let want = lq_gain(&theta, 1e-2);
    for (x, w) in kc.iter().zip(&want) {
        assert!((x - w).abs() <= 1e-10 * w.abs().max(1.0), "{kc:?} vs {want:?}");
    }
    // within the disc (limit 0.95) the zero is cancelled: the cheap-control gain (12)
    cfg.ringing_limit = 0.95;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    ctl.step1(0.1);
    assert_eq!((ctl.safeguards.ringing_zero, ctl.safeguards.unstable_zero), (0, 0));
    let kc = ctl.control_gain();
    // Kc = -(HG)⁻¹ H F with H F = (1.5, 1), HG = 1
    assert!((kc[0] + 1.5).abs() < 1e-15 && (kc[1] + 1.0).abs() < 1e-15, "{kc:?}");
}

#[test]
fn saturation_clips_what_plant_and_estimator_see() {
    let (a, b) = ([-1.19754, 0.44055, -0.049787], [0.097714, 0.06925, -0.0059454]);
    let mut cfg = Config::new(Formulation::Shift, 0.5, 2);
    cfg.u_max = Some(0.5);
    let mut plant = ArmaxPlant::new(&a, &b, &[]).unwrap();
    let rec = RecordSpec::trajectories(1);
    let r = simulate(&mut plant, &cfg, &Run { record: rec, ..Run::seeded(300, 0, &[0.1f64.sqrt()]).window((101, 300)) }, &mut no_check())
        .unwrap();
    assert!(r.safeguards.saturated > 0);
    assert!(amax(&r.u) <= 0.5);
    assert_eq!(saturate(2.0, Some(0.5)), (0.5, true));
    assert_eq!(saturate(-0.5, Some(0.5)), (-0.5, false));
    assert_eq!(saturate(7.0, None), (7.0, false));
}

#[test]
fn nonfinite_control_applies_zero_and_resets_the_filter() {
    let mut ctl = Controller::new(fixed(Formulation::Shift, &GOOD), 0).unwrap();
    // m = F x̂ + kp ỹ overflows: kp1 = c1 - a1 = 1.5, ỹ = 1.5e308
    let u = ctl.step1(1.5e308);
    assert_eq!(u, 0.0);
    // counted for u, and once more for the state update from the same overflowing m
    assert_eq!(ctl.safeguards.nonfinite_control, 2);
    // the filter restarted from zero: the next sample is that of a fresh controller
    let mut fresh = Controller::new(fixed(Formulation::Shift, &GOOD), 0).unwrap();
    fresh.step1(0.0);
    assert_eq!(ctl.step1(0.2).to_bits(), fresh.step1(0.2).to_bits());
}

#[test]
fn riccati_failure_holds() {
    // A(z) = (z - 2)(z - 0.5) and B(z) = z - 2 share the unstable root: the mode at
    // z = 2 is uncontrollable, the DARE of the LQ design has no stabilising solution
    let theta = [-2.5, 1.0, 1.0, -2.0];
    let mut cfg = fixed(Formulation::Shift, &theta);
    cfg.rho = 0.1;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    assert_eq!(ctl.step1(0.1), 0.0);
    assert!(!ctl.has_design());
    assert_eq!(ctl.safeguards.riccati_failed, 1);
    assert_eq!(ctl.safeguards.unstable_zero, 1, "its zero at 2 is counted too");
    // the same cancellation in the continuous design (CARE (32) unstabilisable):
    // A_δ(γ) = (γ - 1)(γ + 1) and β(γ) = γ - 1
    let mut cfg = fixed(Formulation::Continuous, &[0.0, -1.0, 1.0, -1.0]);
    cfg.rho = 0.1;
    let mut ctl = Controller::new(cfg, 0).unwrap();
    ctl.step1(0.1);
    assert!(!ctl.has_design());
    assert_eq!(ctl.safeguards.riccati_failed, 1);
}

#[test]
fn unstable_sampled_loop_is_refused() {
    // the delta model of the ARX plant z² - 1.5 z + 0.7, b = (1, 0.5) at Ts = 0.5; with
    // rho = 1e-3 the strictly proper ZOH compensator does not stabilise it, the one that
    // reads its output after the update does (tests/test_adaptive.py checks both by eigenvalues)
    let (a1, a2, b1, b2, ts) = (-1.5, 0.7, 1.0, 0.5, 0.5);
    let th = [(2.0 + a1) / ts, (1.0 + a1 + a2) / (ts * ts), b1 / ts, (b1 + b2) / (ts * ts)];
    for (imp, stable) in [(ContinuousImpl::Zoh, false), (ContinuousImpl::ZohDirect, true), (ContinuousImpl::Hybrid, true)] {
        let mut cfg = fixed(Formulation::Continuous, &th);
        cfg.rho = 1e-3;
        cfg.continuous_impl = imp;
        let mut ctl = Controller::new(cfg, 0).unwrap();
        ctl.step1(0.1);
        assert_eq!(ctl.has_design(), stable, "{imp:?}");
        assert_eq!(ctl.safeguards.unstable_loop, u64::from(!stable), "{imp:?}");
        assert_eq!(ctl.continuous_gains().is_some(), stable);
    }
}

#[test]
fn set_theta_refuses_nonfinite_and_wrong_lengths() {
    for estimate in [true, false] {
        let mut cfg = fixed(Formulation::Shift, &GOOD);
        cfg.estimate = estimate;
        let mut ctl = Controller::new(cfg, 0).unwrap();
        assert!(matches!(ctl.set_theta(&[0.0, f64::NAN, 1.0, 0.0]), Err(Error::NonFinite(_))));
        assert!(matches!(ctl.set_theta(&[0.0]), Err(Error::Shape(_))));
        assert!(matches!(ctl.inject_theta(&[0.0]), Err(Error::Shape(_))));
        ctl.set_theta(&[-1.4, 0.6, 0.9, 0.4]).unwrap();
        assert_eq!(ctl.theta(), &[-1.4, 0.6, 0.9, 0.4]);
    }
}

// ---------------------------------------------------------------- Monte Carlo

#[test]
fn monte_carlo_is_thread_count_independent_and_equals_single_runs() {
    let a = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
    let b = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];
    let plant = PlantSpec::Armax(ArmaxPlant::new(&a, &b, &[]).unwrap());
    let seeds: Vec<u64> = (0..9).collect();
    let sigma = 0.1f64.sqrt();
    let cancel = AtomicBool::new(false);
    for form in [Formulation::Shift, Formulation::Delta, Formulation::Continuous] {
        let cfg = Config::new(form, 0.5, 2);
        let r1 = monte_carlo(&Runs::new(&plant, &cfg, 300, &[sigma], (101, 300)), &seeds, Some(1), &cancel).unwrap();
        let r2 = monte_carlo(&Runs::new(&plant, &cfg, 300, &[sigma], (101, 300)), &seeds, Some(2), &cancel).unwrap();
        assert_eq!(r1.len(), seeds.len());
        for (x, y) in r1.iter().zip(&r2) {
            assert_eq!((x.var[0].to_bits(), x.ms[0].to_bits(), x.ms_u[0].to_bits()), (y.var[0].to_bits(), y.ms[0].to_bits(), y.ms_u[0].to_bits()));
            assert_eq!((x.safeguards, x.diverged_at), (y.safeguards, y.diverged_at));
        }
        for &i in &[0usize, 4, 8] {
            let mut p = plant.clone();
            let s = simulate(&mut p, &cfg, &Run::seeded(300, seeds[i], &[sigma]).window((101, 300)), &mut no_check())
            .unwrap();
            assert_eq!(s.stats.var()[0].to_bits(), r1[i].var[0].to_bits(), "{form:?} seed {i}");
            assert_eq!(s.stats.ms()[0].to_bits(), r1[i].ms[0].to_bits());
            assert_eq!(s.safeguards, r1[i].safeguards);
        }
    }
}

#[test]
fn monte_carlo_with_telemetry_returns_each_runs_rows_and_the_same_statistics() {
    let a = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
    let b = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];
    let plant = PlantSpec::Armax(ArmaxPlant::new(&a, &b, &[]).unwrap());
    let seeds: Vec<u64> = (0..6).collect();
    let sigma = [0.1f64.sqrt()];
    let cancel = AtomicBool::new(false);
    let cfg = Config::new(Formulation::Delta, 0.5, 2);
    let runs = Runs::new(&plant, &cfg, 300, &sigma, (101, 300));
    let plain = monte_carlo(&runs, &seeds, Some(2), &cancel).unwrap();
    let watched = monte_carlo_telemetry(&runs, &seeds, Some(2), 25, &cancel).unwrap();
    assert!(monte_carlo_telemetry(&runs, &seeds, Some(2), 0, &cancel).is_err());
    for (i, (x, (y, tel))) in plain.iter().zip(&watched).enumerate() {
        // telemetry takes the scalar engine; the statistics are the lanes' bit for bit
        assert_eq!((x.var[0].to_bits(), x.ms_u[0].to_bits(), x.safeguards), (y.var[0].to_bits(), y.ms_u[0].to_bits(), y.safeguards));
        assert_eq!(tel.t, (1..=12).map(|k| 25 * k).collect::<Vec<u64>>());
        let mut p = plant.clone();
        let mut run = Run::seeded(300, seeds[i], &sigma).window((101, 300));
        run.record.telemetry = 25;
        let s = simulate(&mut p, &cfg, &run, &mut no_check()).unwrap();
        assert_eq!(s.telemetry.as_ref(), Some(tel), "seed {i}");
    }
}

#[test]
fn monte_carlo_checks_its_arguments_before_starting() {
    let plant = PlantSpec::Armax(ArmaxPlant::new(&[-0.5], &[1.0], &[]).unwrap());
    let cancel = AtomicBool::new(false);
    let cfg = Config::new(Formulation::Shift, 0.5, 1);
    let run = |cfg: &Config, n, window, seeds: &[u64], threads| monte_carlo(&Runs::new(&plant, cfg, n, &[0.3], window), seeds, threads, &cancel);
    assert!(matches!(run(&cfg, 50, (1, 50), &[], None), Err(Error::InvalidValue(_))));
    assert!(matches!(run(&cfg, 50, (1, 60), &[1], None), Err(Error::InvalidValue(_))));
    assert!(matches!(run(&cfg, 50, (1, 50), &[1], Some(0)), Err(Error::InvalidValue(_))));
    let mut bad = cfg.clone();
    bad.p0 = f64::NAN;
    assert!(matches!(run(&bad, 50, (1, 50), &[1], None), Err(Error::NonFinite(_))));
    let mut hybrid = Config::new(Formulation::Continuous, 0.5, 1);
    hybrid.continuous_impl = ContinuousImpl::Hybrid;
    assert!(matches!(run(&hybrid, 50, (1, 50), &[1], None), Err(Error::InvalidValue(_))));
}

// ---------------------------------------------------------------- hybrid simulation

/// `(s + 5)/((s + 1)(s + 2)(s + 3))` in controllable canonical form.
fn paper_continuous_plant() -> ContinuousPlant {
    ContinuousPlant::new(&[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0], &[0.0, 0.0, 1.0], &[5.0, 1.0, 0.0]).unwrap()
}

fn hybrid(substeps: usize, cfg: &Config, seed: u64) -> SimResult {
    simulate_hybrid(&paper_continuous_plant(), cfg, substeps, &Run::seeded(300, seed, &[0.1f64.sqrt()]).window((101, 300)).recording(1), &mut no_check())
    .unwrap()
}

#[test]
fn hybrid_simulation_runs_finite_and_converges_in_substeps() {
    let mut cfg = Config::new(Formulation::Continuous, 0.5, 2);
    cfg.continuous_impl = ContinuousImpl::Hybrid;
    let r10 = hybrid(10, &cfg, 3);
    let r40 = hybrid(40, &cfg, 3);
    assert!(r40.diverged_at.is_none());
    assert!(r40.y.iter().chain(&r40.u).chain(&r40.theta).all(|v| v.is_finite()));
    assert!(r40.stats.var()[0].is_finite() && r40.stats.var()[0] < 1.0);
    assert!(r40.control_gain.iter().all(|v| v.is_finite()) && r40.control_gain.iter().any(|v| *v != 0.0));
    // Runge–Kutta: 10 and 40 steps per sample agree closely
    for (x, y) in r10.y.iter().zip(&r40.y) {
        assert!((x - y).abs() < 1e-5, "{x} vs {y}");
    }
    // saturation goes through the one saturate(): clipped values only
    cfg.u_max = Some(0.2);
    let r = hybrid(10, &cfg, 3);
    assert!(r.safeguards.saturated > 0 && amax(&r.u) <= 0.2);
    // the formulation is checked
    let shift = Config::new(Formulation::Shift, 0.5, 2);
    let rec = RecordSpec::NONE;
    let e = simulate_hybrid(&paper_continuous_plant(), &shift, 10, &Run { record: rec, ..Run::seeded(10, 0, &[0.1]).window((1, 10)) }, &mut no_check());
    assert!(matches!(e, Err(Error::InvalidValue(_))));
    let e = simulate_hybrid(&paper_continuous_plant(), &cfg, 0, &Run { record: rec, ..Run::seeded(10, 0, &[0.1]).window((1, 10)) }, &mut no_check());
    assert!(matches!(e, Err(Error::InvalidValue(_))));
}

#[test]
fn sampled_simulation_refuses_the_hybrid_option() {
    let mut cfg = Config::new(Formulation::Continuous, 0.5, 2);
    cfg.continuous_impl = ContinuousImpl::Hybrid;
    let mut plant = ArmaxPlant::new(&[-0.5], &[1.0], &[]).unwrap();
    let rec = RecordSpec::NONE;
    let r = simulate(&mut plant, &cfg, &Run { record: rec, ..Run::seeded(10, 0, &[0.1]).window((1, 10)) }, &mut no_check());
    assert!(matches!(r, Err(Error::InvalidValue(_))));
    // but a controller stepped at the sampling rate runs it as zoh-direct, sample for sample
    let mut direct = cfg.clone();
    direct.continuous_impl = ContinuousImpl::ZohDirect;
    let (mut c1, mut c2) = (Controller::new(cfg, 5).unwrap(), Controller::new(direct, 5).unwrap());
    let mut y = 0.1;
    for _ in 0..50 {
        let (u1, u2) = (c1.step1(y), c2.step1(y));
        assert_eq!(u1.to_bits(), u2.to_bits());
        y = 0.5 * y + 0.1 * u1 + 0.05;
    }
}

// ---------------------------------------------------------------- configuration

#[test]
fn config_checks_meaning_with_typed_errors() {
    let ok = Config::new(Formulation::Delta, 0.5, 2);
    ok.validate().unwrap();
    let bad = |f: &dyn Fn(&mut Config)| {
        let mut c = ok.clone();
        f(&mut c);
        c.validate().unwrap_err()
    };
    assert!(matches!(bad(&|c| c.ts = f64::NAN), Error::NonFinite(_)));
    assert!(matches!(bad(&|c| c.ts = 0.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.order = 0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.order = MAX_ORDER + 1), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.nc = 3), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.nc = 1), Error::InvalidValue(_)), "rls with nc > 0");
    assert!(matches!(bad(&|c| c.rho = -1.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.rho = f64::NAN), Error::NonFinite(_)));
    assert!(matches!(bad(&|c| c.mu = 0.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.forgetting = 1.5), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.forgetting = f64::NAN), Error::NonFinite(_)));
    assert!(matches!(bad(&|c| c.p0 = -1.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.p0 = f64::INFINITY), Error::NonFinite(_)));
    assert!(matches!(bad(&|c| c.hg_min = -1.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.nmp_rho = -1.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.u_max = Some(0.0)), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.u_max = Some(f64::NAN)), Error::NonFinite(_)));
    assert!(matches!(bad(&|c| c.excitation = -1.0), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.theta0 = Some(vec![0.0; 3])), Error::Shape(_)));
    assert!(matches!(bad(&|c| c.theta0 = Some(vec![0.0, 0.0, f64::NAN, 0.0])), Error::NonFinite(_)));
    assert!(matches!(bad(&|c| c.continuous_impl = ContinuousImpl::Hybrid), Error::InvalidValue(_)));
    // the design model carries the delay states: order + delay ≤ MAX_ORDER
    assert!(matches!(bad(&|c| c.delay = MAX_ORDER - 1), Error::InvalidValue(_)));
    assert!(matches!(bad(&|c| c.delay = MAX_ORDER + 1), Error::InvalidValue(_)));
    let mut delayed = ok.clone();
    delayed.delay = MAX_ORDER - 2;
    delayed.validate().unwrap();
    let mut cont = Config::new(Formulation::Continuous, 0.5, 2);
    assert_eq!(cont.rho, 1e-3, "the continuous formulation's default rho");
    cont.rho = 0.0;
    assert!(matches!(cont.validate(), Err(Error::InvalidValue(_))));
    assert_eq!(Config::default(), Config::new(Config::DEFAULT_FORM, Config::DEFAULT_TS, Config::DEFAULT_ORDER));
    for name in Formulation::NAMES {
        assert_eq!(Formulation::parse(name).unwrap().name(), name);
    }
    for name in ContinuousImpl::NAMES {
        assert_eq!(ContinuousImpl::parse(name).unwrap().name(), name);
    }
    assert!(Formulation::parse("laplace").is_err() && ContinuousImpl::parse("foh").is_err());
}

// ------------------------------------------- the n = 2 kernel against the generic solve

/// The loops with the closed-form n = 2 Riccati kernel (`riccati::small`, the default)
/// against the same loops with the generic solver (`design::single::GENERIC_ONLY`): both solve
/// the same equations to the same stopping rule, so they differ by roundoff only — the
/// trajectories agree to `1e-9` relative (of the run's peak `|y|`, `|u|`) over 40 seeds
/// × 1000 samples per form (measured worst case about 1e-12; the loop is stable, so
/// roundoff does not grow), with the same divergence and safeguard counts.
#[test]
fn small_riccati_kernel_matches_generic_loop() {
    let (a, b) = ([-1.19754, 0.44055, -0.049787], [0.097714, 0.06925, -0.0059454]);
    let rec = RecordSpec::trajectories(1);
    let run = |cfg: &Config, seed: u64, generic: bool| {
        design::single::GENERIC_ONLY.with(|c| c.set(generic));
        let mut plant = ArmaxPlant::new(&a, &b, &[]).unwrap();
        let r = simulate(&mut plant, cfg, &Run { record: rec, ..Run::seeded(1000, seed, &[0.1f64.sqrt()]).window((101, 1000)) }, &mut no_check())
            .unwrap();
        design::single::GENERIC_ONLY.with(|c| c.set(false));
        r
    };
    let rel = |x: &[f64], y: &[f64]| {
        let peak = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        x.iter().zip(y).fold(0.0f64, |m, (p, q)| m.max((p - q).abs())) / peak
    };
    let mut worst = 0.0f64;
    let mut differed = 0;
    for (form, rho) in [
        (Formulation::Shift, None), // cheap control: the LQ fallback at an unstable zero
        (Formulation::Shift, Some(1e-2)),
        (Formulation::Delta, Some(1e-2)),
        (Formulation::Continuous, Some(1e-3)),
        (Formulation::Continuous, None),
    ] {
        let mut cfg = Config::new(form, 0.5, 2);
        if let Some(rho) = rho {
            cfg.rho = rho;
        }
        for seed in 0..40 {
            let (k, g) = (run(&cfg, seed, false), run(&cfg, seed, true));
            assert_eq!(k.diverged_at, g.diverged_at, "{form:?} {rho:?} seed {seed}");
            assert_eq!(k.y.len(), g.y.len());
            assert_eq!(k.safeguards.unstable_zero, g.safeguards.unstable_zero, "{form:?} {rho:?} seed {seed}");
            let e = rel(&g.y, &k.y).max(rel(&g.u, &k.u));
            assert!(e <= 1e-9, "{form:?} {rho:?} seed {seed}: relative difference {e:e}");
            worst = worst.max(e);
            differed += usize::from(k.y != g.y);
        }
    }
    eprintln!("small kernel vs generic: worst relative difference {worst:e}, {differed} of 200 runs not bit-identical");
    assert!(differed > 0, "the kernel path was not taken");
}

// ---------------------------------------------------------------- dead time

/// The delayed design model of a delta estimate, built directly as
/// `Āδ = (γ + 1/Ts)ᵈ Aδ`, `B̄δ = Ts⁻ᵈ Bδ`, equals the round trip through the shift form
/// (inverse of (42), pad with `d` blocks, (42)); the shift model is the padding itself.
#[test]
fn delayed_model_equals_the_padded_shift_model_in_either_form() {
    let mut rng = crate::rng::Rng::new(7);
    for (p, n) in [(1usize, 1usize), (1, 2), (1, 3), (2, 1), (2, 2), (3, 2)] {
        let pp = p * p;
        for delay in 1..=3usize {
            let ts = 0.3;
            let big = n + delay;
            // coefficient blocks (row-major), α and β of a delta model
            let alpha: Vec<f64> = (0..n * pp).map(|_| rng.normal()).collect();
            let beta: Vec<f64> = (0..n * pp).map(|_| rng.normal()).collect();
            let d_in = 2 * n * p;
            let mut theta = vec![0.0; d_in * p];
            for r in 0..p {
                for k in 0..n {
                    for cc in 0..p {
                        theta[r * d_in + k * p + cc] = alpha[k * pp + r * p + cc];
                        theta[r * d_in + (n + k) * p + cc] = beta[k * pp + r * p + cc];
                    }
                }
            }
            let orders = crate::estimate::Orders::channels(p, n, n, 0);
            for delta in [false, true] {
                let mut out = vec![f64::NAN; 2 * big * p * p];
                let mut g_free = vec![f64::NAN; n * pp];
                let dts = delta.then_some(ts);
                assert!(controller::delayed_model(&theta, orders, delay, dts, &mut out, &mut g_free));
                assert_eq!(g_free, beta);
                // the reference: shift coefficients, padded, back
                let (a_s, b_s) = if delta {
                    let (a, b, _) = crate::mimo::model::delta_to_shift(&alpha, &beta, &[], p, ts);
                    (a, b)
                } else {
                    (alpha.clone(), beta.clone())
                };
                let mut ap = vec![0.0; big * pp];
                let mut bp = vec![0.0; big * pp];
                ap[..n * pp].copy_from_slice(&a_s[..n * pp]);
                bp[delay * pp..].copy_from_slice(&b_s[..n * pp]);
                let (ae, be) = if delta {
                    let (a, b, _) = crate::mimo::model::shift_to_delta(&ap, &bp, &[], p, ts);
                    (a, b)
                } else {
                    (ap, bp)
                };
                let d_out = 2 * big * p;
                for r in 0..p {
                    for k in 0..big {
                        for cc in 0..p {
                            let (ga, gb) = (out[r * d_out + k * p + cc], out[r * d_out + (big + k) * p + cc]);
                            let (wa, wb) = (ae[k * pp + r * p + cc], be[k * pp + r * p + cc]);
                            let tol = 1e-12 * (1.0 + wa.abs().max(wb.abs()));
                            assert!((ga - wa).abs() <= tol && (gb - wb).abs() <= tol,
                                "p={p} n={n} d={delay} delta={delta} r={r} k={k}: {ga} {wa} / {gb} {wb}");
                        }
                    }
                }
            }
        }
    }
}

/// The single-channel design model behind a dead time, built in one pass
/// (`Design::set_delayed_scalar_model`), holds the numbers of the general path
/// (`delayed_model` then `set_model`) bit for bit, and its cheap-control row
/// `-(b1)⁻¹ H Φᵈ` (sparse) equals the dense product `H Φᵈ` with the model's `F`.
#[test]
fn single_channel_delayed_model_and_gain_equal_the_general_path() {
    let mut rng = crate::rng::Rng::new(11);
    for n in 1..=4usize {
        for delay in 1..=(n + 3) {
            for delta in [false, true] {
                let (ts, big) = (0.2, n + delay);
                let dts = delta.then_some(ts);
                let theta: Vec<f64> = (0..2 * n).map(|_| rng.normal()).collect();
                let c: Vec<f64> = (0..big).map(|_| rng.normal()).collect();
                let orders = crate::estimate::Orders::channels(1, n, n, 0);
                let (mut out, mut g_free) = (vec![0.0; 2 * big], vec![0.0; n]);
                assert!(controller::delayed_model(&theta, orders, delay, dts, &mut out, &mut g_free));
                let mut general = crate::adaptive::design::Design::zeros(1, big);
                general.set_model(&out, 1, big, 2 * big, &c);
                let mut fused = crate::adaptive::design::Design::zeros(1, big);
                fused.fcol.fill(f64::NAN);
                fused.g.fill(f64::NAN);
                fused.kp.fill(f64::NAN);
                assert!(fused.set_delayed_scalar_model(&theta, n, delay, dts, &c));
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fused.fcol), bits(&general.fcol), "fcol n={n} d={delay} delta={delta}");
                assert_eq!(bits(&fused.g), bits(&general.g), "g n={n} d={delay} delta={delta}");
                assert_eq!(bits(&fused.kp), bits(&general.kp), "kp n={n} d={delay} delta={delta}");
                // the gain: L = linv H Φᵈ with linv = -1/b1, against Φ as a dense matrix
                fused.linv[0] = -1.0 / theta[n];
                let mut scratch = vec![f64::NAN; 2 * big];
                fused.delayed_cheap_gain(delay, dts, &mut scratch);
                assert!(!fused.cheap);
                // (the tolerance: the forward error bound of the products, from |h| |Φ|ᵈ)
                let phi = fused.shift_matrix(dts);
                let phi_abs = phi.abs();
                let mut h = nalgebra::RowDVector::<f64>::zeros(big);
                h[0] = 1.0;
                let mut h_abs = h.clone();
                for _ in 0..delay {
                    h = &h * &phi;
                    h_abs = &h_abs * &phi_abs;
                }
                for j in 0..big {
                    let want = fused.linv[0] * h[j];
                    let tol = 4.0 * f64::EPSILON * (delay * big) as f64 * (fused.linv[0] * h_abs[j]).abs();
                    assert!((fused.l[j] - want).abs() <= tol, "L n={n} d={delay} delta={delta} j={j}: {} vs {want}", fused.l[j]);
                }
            }
        }
    }
}
