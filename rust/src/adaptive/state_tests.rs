//! Tests of the loop variants: the predictor-based law's and the set
//! point's configuration checks, the offset regressor against batch least squares,
//! the exogenous signals' checks, and the controller's flat state (bit-for-bit
//! continuation, refusal of anything that is not a state). Sample-for-sample checks
//! against the NumPy reference loop are the fixtures of `tests.rs`.

use nalgebra::{DMatrix, DVector};

use super::*;
use crate::estimate::{Estimator, Form, Method};
use crate::plant::{ArmaxPlant, Plant};
use crate::rng::Rng;
use crate::Error;

const A: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];

#[test]
fn predictor_law_is_discrete_only_and_offset_adds_a_parameter() {
    let mut c = Config::new(Formulation::Continuous, 0.5, 2);
    c.controller = ControlLaw::Predictor;
    assert!(matches!(c.validate(), Err(Error::InvalidValue(_))));
    for form in [Formulation::Shift, Formulation::Delta] {
        let mut c = Config::new(form, 0.5, 2);
        c.controller = ControlLaw::Predictor;
        c.validate().unwrap();
    }
    let mut c = Config::new(Formulation::Shift, 0.5, 2);
    c.offset = true;
    assert_eq!(c.n_params(), 5);
    c.theta0 = Some(vec![0.0; 4]);
    assert!(matches!(c.validate(), Err(Error::Shape(_))));
    for name in ControlLaw::NAMES {
        assert_eq!(ControlLaw::parse(name).unwrap().name(), name);
    }
    assert!(matches!(ControlLaw::parse("observer"), Err(Error::InvalidValue(_))));
}

/// RLS with the offset's constant regressor is regularised batch least squares with a
/// column of ones: `θ = (ΦᵀΦ + I/p0)⁻¹ Φᵀz` (θ0 = 0, λ = 1), shift and delta form.
#[test]
fn offset_regressor_equals_batch_least_squares_with_a_constant_column() {
    let (ts, p0, n) = (0.5, 1e3, 400);
    let mut rng = Rng::new(3);
    let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
    let (mut y, mut u) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..n {
        y[k] = plant.output(0.1 * rng.normal()) + 0.7; // a constant output offset
        u[k] = rng.normal();
        plant.push_input(u[k]);
    }
    let at = |v: &[f64], i: isize| if i < 0 { 0.0 } else { v[i as usize] };
    for form in [Form::Shift, Form::Delta { ts }] {
        let d = 5;
        let mut est =
            Estimator::new_with_offset(2, 2, 0, true, Method::Rls, form, 1.0, &(DMatrix::identity(d, d) * p0), &[0.0; 5]).unwrap();
        let mut ata = DMatrix::<f64>::identity(d, d) / p0;
        let mut atz = DVector::<f64>::zeros(d);
        for k in 0..n {
            est.update(y[k], at(&u, k as isize - 1));
            let t = k as isize;
            let (z, phi) = match form {
                Form::Shift => (y[k], [-at(&y, t - 1), -at(&y, t - 2), at(&u, t - 1), at(&u, t - 2), 1.0]),
                Form::Delta { ts } => {
                    // (42) for n = 2, every term at t - 2
                    let (y0, y1, y2) = (at(&y, t - 2), at(&y, t - 1), y[k]);
                    let (u0, u1) = (at(&u, t - 2), at(&u, t - 1));
                    ((y2 - 2.0 * y1 + y0) / (ts * ts), [-(y1 - y0) / ts, -y0, (u1 - u0) / ts, u0, 1.0])
                }
            };
            let phi = DVector::from_column_slice(&phi);
            ata += &phi * phi.transpose();
            atz += &phi * z;
        }
        let batch = ata.lu().solve(&atz).unwrap();
        for (i, (r, b)) in est.theta().iter().zip(batch.iter()).enumerate() {
            assert!((r - b).abs() <= 1e-8 * b.abs().max(1.0), "{form:?} theta[{i}]: {r} vs {b}");
        }
        assert!(est.has_offset());
    }
}

#[test]
fn exogenous_signals_are_checked() {
    let cfg = Config::new(Formulation::Shift, 0.5, 2);
    let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
    let rec = RecordSpec { trajectories: false, decimate: 1 };
    let short = [1.0; 5];
    let nan = [f64::NAN; 10];
    let cases = [
        (Exogenous { reference: Signal::Given(&short), load: Signal::Zero }, "shape"),
        (Exogenous { reference: Signal::Zero, load: Signal::Given(&nan) }, "nonfinite"),
        (Exogenous { reference: Signal::Constant(f64::INFINITY), load: Signal::Zero }, "nonfinite"),
    ];
    for (exo, kind) in cases {
        let r = simulate_with(&mut plant, &cfg, 10, Noise::Seeded { seed: 0, sigma: 0.1 }, exo, (1, 10), rec, 0, &mut || Ok(()));
        match kind {
            "shape" => assert!(matches!(r, Err(Error::Shape(_)))),
            _ => assert!(matches!(r, Err(Error::NonFinite(_)))),
        }
    }
    // the hybrid simulation runs the regulator only
    let mut c = Config::new(Formulation::Continuous, 0.5, 2);
    c.offset = true;
    let cp = crate::plant::ContinuousPlant::new(&[0.0, 1.0, -2.0, -3.0], &[0.0, 1.0], &[1.0, 0.0]).unwrap();
    let r = simulate_hybrid(&cp, &c, 5, 10, Noise::Seeded { seed: 0, sigma: 0.1 }, (1, 10), rec, 0, &mut || Ok(()));
    assert!(matches!(r, Err(Error::InvalidValue(_))));
}

/// A zero signal and the regulator's run are the same run, bit for bit.
#[test]
fn zero_signals_are_the_regulator_bit_for_bit() {
    let cfg = Config::new(Formulation::Delta, 0.5, 2);
    let rec = RecordSpec { trajectories: true, decimate: 1 };
    let run = |exo: Exogenous<'_>| {
        let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
        simulate_with(&mut plant, &cfg, 300, Noise::Seeded { seed: 4, sigma: 0.3 }, exo, (101, 300), rec, 4, &mut || Ok(()))
            .unwrap()
    };
    let plain = run(Exogenous::NONE);
    let zero = run(Exogenous { reference: Signal::Constant(0.0), load: Signal::Constant(0.0) });
    assert_eq!(plain.y, zero.y);
    assert_eq!(plain.u, zero.u);
    assert_eq!(plain.theta, zero.theta);
}

/// Configurations that exercise every part of the state: both laws, LQ (warm starts),
/// continuous (two warm starts, ZOH pair), ARMAX with RPEM (gradient history), the
/// offset term with a set point, forgetting (the carried trace), saturation.
fn state_configs() -> Vec<Config> {
    let mut out = Vec::new();
    for form in [Formulation::Shift, Formulation::Delta] {
        for law in [ControlLaw::Filter, ControlLaw::Predictor] {
            let mut c = Config::new(form, 0.5, 2);
            c.controller = law;
            out.push(c.clone());
            c.rho = 0.01;
            c.forgetting = 0.99;
            out.push(c);
        }
    }
    out.push(Config::new(Formulation::Continuous, 0.5, 2));
    let mut c = Config::new(Formulation::Shift, 0.5, 3);
    c.nc = 1;
    c.method = Method::Rpem;
    out.push(c);
    let mut c = Config::new(Formulation::Delta, 0.5, 2);
    c.offset = true;
    c.u_max = Some(3.0);
    out.push(c);
    let mut c = Config::new(Formulation::Continuous, 0.2, 2);
    c.offset = true;
    out.push(c);
    out
}

/// Drive `ctl` on the paper's plant for `n` samples from `k0` with noise seed `seed`
/// (the set point steps at sample 60); returns the bits of every `u`.
fn drive(ctl: &mut Controller, plant: &mut ArmaxPlant, k0: usize, n: usize, seed: u64) -> Vec<u64> {
    let mut rng = Rng::new(seed);
    for _ in 0..k0 {
        rng.normal();
    }
    (k0..k0 + n)
        .map(|k| {
            let y = plant.output(0.3 * rng.normal());
            let u = if ctl.config().offset { ctl.step_reference(y, if k > 60 { 1.0 } else { 0.0 }) } else { ctl.step(y) };
            plant.push_input(u);
            u.to_bits()
        })
        .collect()
}

#[test]
fn a_state_continues_bit_for_bit_in_another_controller() {
    for cfg in state_configs() {
        // k0 = 5: inside the warm-up (the probing generator's cached deviate in flight)
        for k0 in [5usize, 150] {
            let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
            let mut a = Controller::new(cfg.clone(), 7).unwrap();
            drive(&mut a, &mut plant, 0, k0, 1);
            let state = a.state();
            assert_eq!(state.len(), a.state_len());
            assert!(state.iter().all(|v| v.is_finite()));
            let mut b = Controller::new(cfg.clone(), 99).unwrap(); // another probing seed: overwritten
            b.set_state(&state).unwrap();
            assert_eq!(b.state(), state, "{cfg:?}");
            let mut plant_b = plant.clone();
            let ua = drive(&mut a, &mut plant, k0, 200, 1);
            let ub = drive(&mut b, &mut plant_b, k0, 200, 1);
            assert_eq!(ua, ub, "{cfg:?} from sample {k0}");
            assert_eq!(a.theta(), b.theta());
            assert_eq!(a.safeguards, b.safeguards);
            assert_eq!(a.state(), b.state());
        }
    }
}

#[test]
fn set_state_refuses_what_is_not_a_state_and_changes_nothing() {
    let mut cfg = Config::new(Formulation::Shift, 0.5, 2);
    cfg.rho = 0.01;
    let mut a = Controller::new(cfg.clone(), 1).unwrap();
    let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
    drive(&mut a, &mut plant, 0, 50, 2);
    let good = a.state();
    let before = a.state();
    let mut check = |s: &[f64], what: &str| {
        let e = a.set_state(s).unwrap_err();
        assert_eq!(a.state(), before, "{what}: the controller changed");
        e
    };
    assert!(matches!(check(&good[..good.len() - 1], "short"), Error::Shape(_)));
    let mut s = good.clone();
    s[5] = f64::NAN;
    assert!(matches!(check(&s, "nan"), Error::NonFinite(_)));
    let mut s = good.clone();
    s[4] = 0.5; // the sample count's high half: not an integer
    assert!(matches!(check(&s, "count"), Error::InvalidValue(_)));
    let mut s = good.clone();
    s[7] = 2.0; // has_design: not a flag
    assert!(matches!(check(&s, "flag"), Error::InvalidValue(_)));
    let mut s = good.clone();
    s[0] = 2.0; // another format
    assert!(matches!(check(&s, "format"), Error::InvalidValue(_)));
    // the D factor of the estimator: its block is the last 26 entries (d = 4: θ̂ 4,
    // U 6, D 4, data 4, trace 1, three counters 6, max_trace 1), D after θ̂ and U
    let est_start = good.len() - 26;
    let mut s = good.clone();
    s[est_start + 4 + 6] = -1.0;
    assert!(matches!(check(&s, "D"), Error::InvalidValue(_)));
    // the state of another configuration with the same dimensions
    let mut other = cfg.clone();
    other.rho = 0.02;
    let c = Controller::new(other, 1).unwrap();
    assert!(matches!(check(&c.state(), "config"), Error::InvalidValue(_)));
    // all-zero generator words
    let mut s = good.clone();
    let probe = 4 + 2 + 1 + 2 + 14;
    s[probe..probe + 8].fill(0.0);
    assert!(matches!(check(&s, "rng"), Error::InvalidValue(_)));
    a.set_state(&good).unwrap();
}
