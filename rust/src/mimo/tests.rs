//! Tests of the multivariable loop: against the single-channel simulation for `p = 1`, against the closed
//! form of cheap control with a known model (`y[t] = e[t]`), every safeguard, bad input,
//! Monte Carlo thread independence. (The sample-for-sample check against a plain NumPy
//! loop is `tests/test_mimo.py` with `tests/reference_loop_mimo.py`.)

use std::sync::atomic::AtomicBool;

use super::*;
use crate::adaptive::{simulate, Config, ContinuousImpl, Controller, Exogenous, Formulation, Noise, RecordSpec, Run, SimResult};
use crate::montecarlo::{monte_carlo, Runs};
use crate::plant::{Plant, PlantSpec};
use crate::estimate::{Estimator, Method, Orders};
use crate::plant::ArmaxPlant;
use crate::rng::Rng;
use crate::state::Stateful;
use crate::Error;

// the paper's plant at Ts = 0.5, eq. (41)
const A3: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B3: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];

/// A 2×2 minimum-phase ARX plant of order 2 (zeros of det(B1 z + B2) inside the unit disc).
const A1: [f64; 4] = [-0.9, 0.1, 0.05, -0.8];
const A2: [f64; 4] = [0.2, 0.0, 0.0, 0.15];
const B1: [f64; 4] = [1.0, 0.2, 0.1, 0.8];
const B2: [f64; 4] = [0.5, 0.1, 0.0, 0.3];

fn plant2(b2: [f64; 4]) -> MimoArmaxPlant {
    let a: Vec<f64> = A1.iter().chain(&A2).copied().collect();
    let b: Vec<f64> = B1.iter().chain(&b2).copied().collect();
    MimoArmaxPlant::new(2, &a, &b, &[]).unwrap()
}

fn true_theta(b2: [f64; 4]) -> Vec<f64> {
    // Θ column after column: output i holds row i of A1, A2, B1, B2
    let mut th = vec![0.0; 16];
    for i in 0..2 {
        for (k, m) in [A1, A2, B1, b2].iter().enumerate() {
            th[i * 8 + 2 * k] = m[2 * i];
            th[i * 8 + 2 * k + 1] = m[2 * i + 1];
        }
    }
    th
}

fn rec(trajectories: bool) -> RecordSpec {
    RecordSpec { trajectories, ..RecordSpec::NONE }
}

fn run2(cfg: &Config, b2: [f64; 4], n: usize, seed: u64) -> crate::Result<SimResult> {
    let chol = [0.1, 0.0, 0.02, 0.08];
    simulate(&mut plant2(b2), cfg, &Run { record: rec(true), ..Run::seeded(n, seed, &chol).window((n / 3 + 1, n)) }, &mut || Ok(()))
}

/// For p = 1 the multivariable simulation is the single-channel one bit for bit (the same
/// controller, the plant's arithmetic in the same order) on the paper's plant, all three
/// formulations, ARX and ARMAX, cheap control and LQ.
#[test]
fn p1_loop_equals_the_siso_loop() {
    let sigma = 0.1f64.sqrt();
    for (form, rho, nc, method) in [
        (Formulation::Shift, 0.0, 0, Method::Rls),
        (Formulation::Delta, 0.0, 0, Method::Rls),
        (Formulation::Shift, 0.01, 0, Method::Rls),
        (Formulation::Delta, 0.01, 1, Method::Rplr),
        (Formulation::Shift, 0.0, 1, Method::Rpem),
        (Formulation::Continuous, 1e-3, 0, Method::Rls),
    ] {
        let mut base = Config::new(form, 0.5, 2);
        base.rho = rho;
        base.nc = nc;
        base.method = method;
        let n = 600;
        let mut sp = ArmaxPlant::new(&A3, &B3, &[]).unwrap();
        let chol = [sigma];
        let run = Run::seeded(n, 3, &chol).window((201, n)).recording(1);
        // the single-channel plant: the loop compiled for p = 1
        let s = simulate(&mut sp, &base, &run, &mut || Ok(())).unwrap();
        // the p × p plant with p = 1: the loop for a p known at run time
        let mut mp = MimoArmaxPlant::new(1, &A3, &B3, &[]).unwrap();
        let cfg = base.clone().with_channels(1);
        let m = simulate(&mut mp, &cfg, &run, &mut || Ok(())).unwrap();
        for t in 0..n {
            assert_eq!(s.y[t].to_bits(), m.y[t].to_bits(), "{form:?} rho={rho} t={t}: y {} vs {}", s.y[t], m.y[t]);
            assert_eq!(s.u[t].to_bits(), m.u[t].to_bits(), "{form:?} rho={rho} t={t}: u {} vs {}", s.u[t], m.u[t]);
        }
        assert_eq!(s.safeguards, m.safeguards, "{form:?} rho={rho}");
        assert_eq!(s.stats.var()[0].to_bits(), m.stats.var()[0].to_bits());
    }
}

/// With the true model (no estimation) the cheap-control gain (12)/(24) makes the
/// one-step prediction of y zero: y[t] = e[t] from the second sample on, exactly up to
/// rounding (minimum-variance control of an ARX plant with invertible B1 and stable zeros).
#[test]
fn known_model_cheap_control_gives_white_output() {
    for form in [Formulation::Shift, Formulation::Delta] {
        let mut base = Config::new(form, 0.2, 2);
        base.estimate = false;
        base.warmup = 0;
        let th = true_theta(B2);
        let theta0 = match form {
            Formulation::Shift => th,
            _ => {
                let (a, b, c) = crate::estimate::split_theta(&th, Orders::channels(2, 2, 2, 0));
                let (al, be, ga) = model::shift_to_delta(&a, &b, &c, 2, 0.2);
                crate::estimate::join_theta(&al, &be, &ga, 2)
            }
        };
        let cfg = Config { theta0: Some(theta0), ..base.with_channels(2) };
        let n = 400;
        let mut rng = Rng::new(9);
        let e: Vec<f64> = (0..2 * n).map(|_| 0.1 * rng.normal()).collect();
        let r = simulate(&mut plant2(B2), &cfg, &Run { n_samples: n, noise: Noise::Given(&e), exo: Exogenous::NONE, window: (1, n), record: rec(true), probe_seed: 0 }, &mut || Ok(())).unwrap();
        for t in 2..n {
            for i in 0..2 {
                assert!((r.y[2 * t + i] - e[2 * t + i]).abs() < 1e-10, "{form:?} t={t}: {} vs {}", r.y[2 * t + i], e[2 * t + i]);
            }
        }
        assert_eq!(r.safeguards, Safeguards::default());
    }
}

use crate::adaptive::Safeguards;

/// The adaptive loop settles at the minimum-variance level of each output (Σe_ii), and
/// the continuous formulation stays near it.
#[test]
fn adaptive_loop_reaches_minimum_variance_per_channel() {
    // Σe = L Lᵀ with L = [[0.1, 0], [0.02, 0.08]]: Σ11 = 0.01, Σ22 = 0.0068
    let mv = [0.01, 0.02f64.powi(2) + 0.08f64.powi(2)];
    for (form, rho, lim) in [(Formulation::Shift, 0.0, 1.15), (Formulation::Delta, 0.0, 1.15), (Formulation::Continuous, 1e-2, 2.0)] {
        let mut base = Config::new(form, 0.2, 2);
        base.rho = rho;
        base.warmup = 30;
        let cfg = base.with_channels(2);
        let r = run2(&cfg, B2, 3000, 5).unwrap();
        let var = r.stats.var();
        for i in 0..2 {
            assert!(var[i] < lim * mv[i] && var[i] > 0.8 * mv[i], "{form:?} channel {i}: {} vs {}", var[i], mv[i]);
        }
        assert!(r.y.iter().chain(&r.u).all(|v| v.is_finite()));
    }
}

/// A zero outside the unit disc: the cheap-control design is replaced by the LQ design
/// for ρ = nmp_rho (counted as unstable_zero) and the loop stays bounded; with
/// nmp_rho = 0 the design is refused instead.
#[test]
fn non_minimum_phase_plant_uses_the_lq_fallback() {
    let b2_nmp = [-1.5, 0.1, 0.0, 0.3]; // det(B1 z + B2) has a root beyond 1
    let mut w = crate::adaptive::design::block::ZeroWorkspace::new(2, 2);
    let mut inv = [0.0; 4];
    assert!(crate::adaptive::design::block::invert(&B1, 2, &mut inv));
    let g: Vec<f64> = B1.iter().chain(&b2_nmp).copied().collect();
    assert_eq!(
        crate::adaptive::design::block::zeros(Formulation::Shift, &g, &inv, 2, 2, 1.0, 1.0, &mut w),
        crate::adaptive::safeguard::Zeros::Unstable
    );
    for form in [Formulation::Shift, Formulation::Delta] {
        let base = Config::new(form, 0.2, 2);
        let r = run2(&base.with_channels(2), b2_nmp, 2000, 1).unwrap();
        assert!(r.safeguards.unstable_zero > 1000, "{:?}", r.safeguards);
        assert!(r.diverged_at.is_none());
        let ymax = r.y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(ymax < 50.0, "{form:?}: max |y| = {ymax}");
    }
}

/// A singular B̂1 all the time (the plant's B1 is rank one): every design is refused
/// (small_hg), the loop applies u = 0 or the probe, nothing is NaN.
#[test]
fn singular_b1_is_a_counted_safeguard() {
    let a: Vec<f64> = A1.iter().chain(&A2).copied().collect();
    let b: Vec<f64> = [1.0, 1.0, 1.0, 1.0].iter().chain(&[0.0; 4]).copied().collect();
    let mut base = Config::new(Formulation::Shift, 0.2, 2);
    base.estimate = false;
    let th = {
        let mut t = true_theta([0.0; 4]);
        for i in 0..2 {
            t[i * 8 + 4] = 1.0;
            t[i * 8 + 5] = 1.0;
        }
        t
    };
    let cfg = Config { theta0: Some(th), ..base.with_channels(2) };
    let mut pl = MimoArmaxPlant::new(2, &a, &b, &[]).unwrap();
    let chol = [0.1, 0.0, 0.0, 0.1];
    let r = simulate(&mut pl, &cfg, &Run { record: rec(true), ..Run::seeded(200, 0, &chol).window((1, 200)) }, &mut || Ok(())).unwrap();
    assert_eq!(r.safeguards.small_hg, 200);
    assert!(r.y.iter().chain(&r.u).all(|v| v.is_finite()));
    assert!(r.u[2 * 20..].iter().all(|v| *v == 0.0)); // after the warm-up: no design, u = 0
    // an ill-conditioned (not singular) B̂1 is refused by max_cond
    let mut base = Config::new(Formulation::Shift, 0.2, 2);
    base.estimate = false;
    let mut th = true_theta(B2);
    th[4] = 1.0;
    th[5] = 0.0;
    th[12] = 0.0;
    th[13] = 1e-6; // B̂1 = diag(1, 1e-6): σ_min ≥ hg_min? no (1e-6 < 1e-4) — use a larger scale
    let mut c = Config { theta0: Some(th.clone()), ..base.clone().with_channels(2) };
    c.hg_min = 1e-8;
    let r = run2(&c, B2, 50, 0).unwrap();
    assert_eq!(r.safeguards.small_hg, 50);
    c.max_cond = 1e7;
    let r = run2(&c, B2, 50, 0).unwrap();
    assert_eq!(r.safeguards.small_hg, 0);
}

/// Injected non-finite estimates are caught (estimator reset), saturation is counted.
#[test]
fn nonfinite_estimate_and_saturation() {
    let mut base = Config::new(Formulation::Delta, 0.2, 2);
    base.u_max = Some(0.05);
    let cfg = base.with_channels(2);
    let mut ctl = Controller::new(cfg, 0).unwrap();
    let mut pl = plant2(B2);
    let (mut y, mut u) = ([0.0; 2], [0.0; 2]);
    let mut rng = Rng::new(4);
    for t in 0..300 {
        if t == 100 {
            ctl.inject_theta(&[f64::NAN; 16]).unwrap();
        }
        pl.output(&[0.1 * rng.normal(), 0.1 * rng.normal()], &mut y);
        ctl.step(&y, &mut u);
        assert!(u.iter().all(|v| v.is_finite() && v.abs() <= 0.05));
        pl.push_input(&u);
    }
    assert_eq!(ctl.safeguards.nonfinite_estimate, 1);
    assert!(ctl.safeguards.saturated > 0);
    assert!(ctl.theta().iter().all(|v| v.is_finite()));
}

#[test]
fn bad_configurations_and_mismatched_p_are_typed_errors() {
    let base = Config::new(Formulation::Shift, 0.2, 2);
    let e = |c: Config| Controller::new(c, 0).unwrap_err();
    assert!(matches!(e(base.clone().with_channels(0)), Error::InvalidValue(_)));
    assert!(matches!(e(base.clone().with_channels(MAX_CHANNELS + 1)), Error::InvalidValue(_)));
    assert!(matches!(e(Config { theta0: Some(vec![0.0; 3]), ..base.clone().with_channels(2) }), Error::Shape(_)));
    assert!(matches!(e(Config { theta0: Some(vec![f64::NAN; 16]), ..base.clone().with_channels(2) }), Error::NonFinite(_)));
    assert!(matches!(e(Config { max_cond: 0.5, ..base.clone().with_channels(2) }), Error::InvalidValue(_)));
    assert!(matches!(e(Config { max_cond: f64::NAN, ..base.clone().with_channels(2) }), Error::NonFinite(_)));
    let mut b = base.clone();
    b.theta0 = Some(vec![0.0; 4]); // one channel's θ0, not Θ0 (d × p = 8 × 2)
    assert!(matches!(e(b.with_channels(2)), Error::Shape(_)));
    // the hybrid option is the continuous formulation's, for every p
    let mut b = Config::new(Formulation::Delta, 0.2, 2);
    b.continuous_impl = ContinuousImpl::Hybrid;
    assert!(matches!(e(b.with_channels(2)), Error::InvalidValue(_)));
    let mut b = base.clone();
    b.order = 40;
    assert!(matches!(e(b.with_channels(2)), Error::InvalidValue(_)));
    // a 2-channel plant with a 3-channel controller
    let r = run2(&base.clone().with_channels(3), B2, 10, 0);
    assert!(matches!(r, Err(Error::Shape(_))));
    let r = simulate(&mut plant2(B2), &base.clone().with_channels(2), &Run { n_samples: 10, noise: Noise::Given(&[0.0; 19]), exo: Exogenous::NONE, window: (1, 10), record: rec(false), probe_seed: 0 }, &mut || Ok(()));
    assert!(matches!(r, Err(Error::Shape(_))));
    let chol = [0.1, 0.0, 0.0, 0.1];
    let r = simulate(&mut plant2(B2), &base.with_channels(2), &Run { record: rec(false), ..Run::seeded(10, 0, &chol).window((5, 20)) }, &mut || Ok(()));
    assert!(matches!(r, Err(Error::InvalidValue(_))));
}

#[test]
fn monte_carlo_is_thread_count_independent_and_equals_simulate() {
    let base = Config::new(Formulation::Delta, 0.2, 2);
    let cfg = base.with_channels(2);
    let spec = PlantSpec::MimoArmax(plant2(B2));
    let chol = [0.1, 0.0, 0.02, 0.08];
    let seeds: Vec<u64> = (0..6).collect();
    let cancel = AtomicBool::new(false);
    let runs = Runs::new(&spec, &cfg, 300, &chol, (101, 300));
    let r1 = monte_carlo(&runs, &seeds, Some(1), &cancel).unwrap();
    let r2 = monte_carlo(&runs, &seeds, Some(2), &cancel).unwrap();
    assert_eq!(r1, r2);
    let one = run2(&cfg, B2, 300, 4).unwrap();
    assert_eq!(r1[4].var, one.stats.var());
    assert_eq!(r1[4].safeguards, one.safeguards);
    assert!(matches!(monte_carlo(&runs, &[], None, &cancel), Err(Error::InvalidValue(_))));
}

/// Drive `ctl` in closed loop with `plant` for `n` samples (noise `0.1 w` from `rng`);
/// appends the bits of every `u[t]` to `out`.
fn drive(ctl: &mut Controller, plant: &mut MimoArmaxPlant, rng: &mut Rng, n: usize, out: &mut Vec<u64>) {
    let (mut y, mut u) = ([0.0; 2], [0.0; 2]);
    for _ in 0..n {
        let e = [0.1 * rng.normal(), 0.1 * rng.normal()];
        plant.output(&e, &mut y);
        ctl.step(&y, &mut u);
        plant.push_input(&u);
        out.extend(u.iter().map(|v| v.to_bits()));
    }
}

/// The versioned state (`crate::state`, kinds 3 and 4): a controller restored mid-run
/// into a fresh one (another probing seed) continues bit for bit as the uninterrupted
/// run; a state of another configuration or kind, or a truncated one, is refused with
/// the controller unchanged.
#[test]
fn state_restores_bit_for_bit_and_refuses_what_does_not_fit() {
    use crate::state;
    for (form, rho, nc, method, warmup) in [
        (Formulation::Shift, 0.0, 0, Method::Rls, 0),
        (Formulation::Delta, 0.0, 1, Method::Rplr, 30),
        (Formulation::Continuous, 1e-2, 0, Method::Rls, 30),
        (Formulation::Shift, 0.0, 1, Method::Rpem, 0),
    ] {
        let mut base = Config::new(form, 0.2, 2);
        (base.rho, base.nc, base.method, base.warmup) = (rho, nc, method, warmup);
        let cfg = base.with_channels(2);
        let (n1, n2) = (60, 90);
        let mut want = Vec::new();
        drive(&mut Controller::new(cfg.clone(), 4).unwrap(), &mut plant2(B2), &mut Rng::new(1), n1 + n2, &mut want);
        let (mut plant, mut rng, mut got) = (plant2(B2), Rng::new(1), Vec::new());
        let mut ctl = Controller::new(cfg.clone(), 4).unwrap();
        drive(&mut ctl, &mut plant, &mut rng, n1, &mut got);
        let blob = ctl.to_state().unwrap();
        let flat = ctl.state();
        let fresh_len = Controller::new(cfg.clone(), 5).unwrap().state_len();
        assert_eq!(flat.len(), fresh_len, "{form:?} {method:?}: the flat length changed during the run");
        let mut back = Controller::new(cfg.clone(), 99).unwrap();
        back.restore_state(&blob).unwrap();
        let mut back_flat = Controller::new(cfg.clone(), 98).unwrap();
        back_flat.set_state(&flat).unwrap();
        assert!(back_flat.state().iter().map(|v| v.to_bits()).eq(flat.iter().map(|v| v.to_bits())));
        drop(ctl);
        let (mut plant_f, mut rng_f, mut got_f) = (plant.clone(), rng.clone(), got.clone());
        drive(&mut back, &mut plant, &mut rng, n2, &mut got);
        assert!(got == want, "{form:?} {method:?}: the restored controller departs from the uninterrupted run");
        drive(&mut back_flat, &mut plant_f, &mut rng_f, n2, &mut got_f);
        assert!(got_f == want, "{form:?} {method:?}: the controller restored from its flat state departs");
        assert_eq!(back.state().len(), fresh_len);
        // a flat vector of another configuration, cut short, or with an entry no state holds
        let mut wrong_flat = Controller::new(Config { max_cond: 50.0, ..cfg.clone() }, 0).unwrap();
        let before_flat = wrong_flat.state();
        assert!(matches!(wrong_flat.set_state(&flat), Err(Error::InvalidValue(m)) if m.contains("configuration")));
        assert!(matches!(wrong_flat.set_state(&flat[..flat.len() - 1]), Err(Error::Shape(_))));
        let names = state::flat_names(&back);
        for (name, v) in [("t.lo", 0.5), ("have_design", 2.0), ("est.dg[0]", -1.0), ("x[0]", f64::NAN), ("warm_ctrl.valid", 3.0)] {
            let mut s = back.state();
            s[names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no entry {name}"))] = v;
            let mut b = back.clone();
            assert!(matches!(b.set_state(&s), Err(Error::InvalidValue(_) | Error::NonFinite(_))), "{name}");
        }
        assert!(wrong_flat.state().iter().map(|v| v.to_bits()).eq(before_flat.iter().map(|v| v.to_bits())));

        // refusals leave the target as it was
        let mut other = cfg.clone();
        other.order = 1;
        let mut wrong = Controller::new(other, 0).unwrap();
        let before = wrong.to_state().unwrap();
        assert!(matches!(wrong.restore_state(&blob), Err(Error::InvalidValue(m)) if m.contains("configuration")));
        let mut wrong_p = Controller::new(Config { p: 3, ..cfg.clone() }, 0).unwrap();
        assert!(wrong_p.restore_state(&blob).is_err());
        let mut wrong_cond = Controller::new(Config { max_cond: 50.0, ..cfg.clone() }, 0).unwrap();
        assert!(wrong_cond.restore_state(&blob).is_err());
        // one channel's controller is another configuration, not another kind
        let one = Controller::new(Config { p: 1, ..cfg.clone() }, 0).unwrap();
        assert!(matches!(back.restore_state(&one.to_state().unwrap()), Err(Error::InvalidValue(m)) if m.contains("configuration")));
        assert!(wrong.restore_state(&back.estimator().to_state().unwrap()).is_err());
        for cut in [0, 10, 19, blob.len() / 2, blob.len() - 1] {
            assert!(back.restore_state(&blob[..cut]).is_err());
        }
        assert!(wrong.to_state().unwrap() == before);
    }
}

/// The estimator's state: restored mid-record it continues bit for bit (RLS shift,
/// RPLR delta with forgetting, RPEM), its forgetting factor and trace bound come with
/// it; another `p`, order, method or form is refused.
#[test]
fn estimator_state_restores_bit_for_bit() {
    use crate::estimate::Form;
    use nalgebra::DMatrix;
    let mut rng = Rng::new(3);
    let data: Vec<f64> = (0..4 * 300).map(|_| rng.normal()).collect();
    for (method, nc, form, lambda) in
        [(Method::Rls, 0, Form::Shift, 1.0), (Method::Rplr, 1, Form::Delta { ts: 0.5 }, 0.98), (Method::Rpem, 2, Form::Shift, 0.99)]
    {
        let d = 2 * (2 + 2 + nc);
        let make = |lam: f64| Estimator::new(Orders::channels(2, 2, 2, nc), method, form, lam, &(DMatrix::identity(d, d) * 10.0), &vec![0.0; 2 * d]).unwrap();
        let run = |est: &mut Estimator, range: std::ops::Range<usize>, out: &mut Vec<u64>| {
            let mut eps = [0.0; 2];
            for t in range {
                est.update_channels(&data[4 * t..4 * t + 2], &data[4 * t + 2..4 * t + 4], &mut eps);
                out.extend(eps.iter().map(|v| v.to_bits()));
            }
        };
        let (mut want, mut got) = (Vec::new(), Vec::new());
        let mut reference = make(lambda);
        run(&mut reference, 0..300, &mut want);
        let mut est = make(lambda);
        run(&mut est, 0..120, &mut got);
        let mut back = make(1.0);
        back.restore_state(&est.to_state().unwrap()).unwrap();
        assert_eq!(back.forgetting(), lambda);
        let mut back_flat = make(1.0);
        assert_eq!(est.state_len(), back_flat.state_len());
        back_flat.set_state(&est.state()).unwrap();
        let mut got_flat = got.clone();
        run(&mut back, 120..300, &mut got);
        assert!(got == want, "{method:?} {form:?}");
        run(&mut back_flat, 120..300, &mut got_flat);
        assert!(got_flat == want, "{method:?} {form:?}: from the flat state");
        let mut s = back_flat.state();
        s.pop();
        assert!(matches!(back_flat.set_state(&s), Err(Error::Shape(_))));
        assert!(back.theta().iter().map(|v| v.to_bits()).eq(reference.theta().iter().map(|v| v.to_bits())));
        let blob = back.to_state().unwrap();
        let other_form = if form == Form::Shift { Form::Delta { ts: 0.5 } } else { Form::Shift };
        let p0 = DMatrix::identity(d, d);
        for mut wrong in [
            Estimator::new(Orders::channels(3, 2, 2, nc), method, form, 1.0, &DMatrix::identity(3 * (4 + nc), 3 * (4 + nc)), &vec![0.0; 9 * (4 + nc)]).unwrap(),
            Estimator::new(Orders::channels(2, 3, 1, nc), method, form, 1.0, &p0, &vec![0.0; 2 * d]).unwrap(),
            Estimator::new(Orders::channels(2, 2, 2, nc), if method == Method::Rplr { Method::Rpem } else { Method::Rplr }, form, 1.0, &p0, &vec![0.0; 2 * d]).unwrap(),
            Estimator::new(Orders::channels(2, 2, 2, nc), method, other_form, 1.0, &p0, &vec![0.0; 2 * d]).unwrap(),
        ] {
            assert!(matches!(wrong.restore_state(&blob), Err(Error::InvalidValue(_))));
            assert!(wrong.set_state(&back.state()).is_err());
        }
    }
}
