//! Tests of the loop variants: the predictor-based law's and the set
//! point's configuration checks, the offset regressor against batch least squares,
//! the exogenous signals' checks, and the controller's stored state, flat vector and
//! blob (bit-for-bit continuation, a length fixed for the run, refusal of anything that
//! is not a state). Sample-for-sample checks
//! against the NumPy reference loop are the fixtures of `tests.rs`.

use crate::adaptive::SingleChannel;
use nalgebra::{DMatrix, DVector};

use super::*;
use crate::estimate::{Estimator, Form, Method, Orders};
use crate::plant::ArmaxPlant;
use crate::rng::Rng;
use crate::state::{self, Stateful};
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
        y[k] = plant.output1(0.1 * rng.normal()) + 0.7; // a constant output offset
        u[k] = rng.normal();
        plant.push_input1(u[k]);
    }
    let at = |v: &[f64], i: isize| if i < 0 { 0.0 } else { v[i as usize] };
    for form in [Form::Shift, Form::Delta { ts }] {
        let d = 5;
        let mut est =
            Estimator::new(Orders::siso(2, 2, 0).with_offset(true), Method::Rls, form, 1.0, &(DMatrix::identity(d, d) * p0), &[0.0; 5]).unwrap();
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
    let rec = RecordSpec::NONE;
    let short = [1.0; 5];
    let nan = [f64::NAN; 10];
    let cases = [
        (Exogenous { reference: Signal::Given(&short), load: Signal::Zero }, "shape"),
        (Exogenous { reference: Signal::Zero, load: Signal::Given(&nan) }, "nonfinite"),
        (Exogenous { reference: Signal::Constant(&[f64::INFINITY]), load: Signal::Zero }, "nonfinite"),
    ];
    for (exo, kind) in cases {
        let r = simulate(&mut plant, &cfg, &Run { record: rec, ..Run::seeded(10, 0, &[0.1]).window((1, 10)).exogenous(exo) }, &mut || Ok(()));
        match kind {
            "shape" => assert!(matches!(r, Err(Error::Shape(_)))),
            _ => assert!(matches!(r, Err(Error::NonFinite(_)))),
        }
    }
    // the hybrid simulation runs the regulator only
    let mut c = Config::new(Formulation::Continuous, 0.5, 2);
    c.offset = true;
    let cp = crate::plant::ContinuousPlant::new(&[0.0, 1.0, -2.0, -3.0], &[0.0, 1.0], &[1.0, 0.0]).unwrap();
    let r = simulate_hybrid(&cp, &c, 5, &Run { record: rec, ..Run::seeded(10, 0, &[0.1]).window((1, 10)) }, &mut || Ok(()));
    assert!(matches!(r, Err(Error::InvalidValue(_))));
}

/// A zero signal and the regulator's run are the same run, bit for bit.
#[test]
fn zero_signals_are_the_regulator_bit_for_bit() {
    let cfg = Config::new(Formulation::Delta, 0.5, 2);
    let rec = RecordSpec::trajectories(1);
    let run = |exo: Exogenous<'_>| {
        let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
        simulate(&mut plant, &cfg, &Run { record: rec, ..Run::seeded(300, 4, &[0.3]).window((101, 300)).exogenous(exo) }, &mut || Ok(()))
            .unwrap()
    };
    let plain = run(Exogenous::NONE);
    let zero = run(Exogenous { reference: Signal::Constant(&[0.0]), load: Signal::Constant(&[0.0]) });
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
    for form in [Formulation::Shift, Formulation::Delta] {
        let mut c = Config::new(form, 0.5, 2);
        c.delay = 2; // the line of delayed inputs and the padded design model
        out.push(c);
    }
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
            let y = plant.output1(0.3 * rng.normal());
            let u = if ctl.config().offset { ctl.step_reference1(y, if k > 60 { 1.0 } else { 0.0 }) } else { ctl.step1(y) };
            plant.push_input1(u);
            u.to_bits()
        })
        .collect()
}

#[test]
fn a_state_continues_bit_for_bit_in_another_controller() {
    for cfg in state_configs() {
        let fresh_len = Controller::new(cfg.clone(), 3).unwrap().state_len();
        // k0 = 5: inside the warm-up (the probing generator's cached deviate in flight)
        for k0 in [5usize, 150] {
            let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
            let mut a = Controller::new(cfg.clone(), 7).unwrap();
            drive(&mut a, &mut plant, 0, k0, 1);
            let flat = a.state();
            assert_eq!(flat.len(), fresh_len, "{cfg:?}: the flat length changed during the run");
            let blob = state::save(&a).unwrap();
            // another probing seed: overwritten
            let mut b = Controller::new(cfg.clone(), 99).unwrap();
            b.set_state(&flat).unwrap();
            assert!(b.state().iter().map(|v| v.to_bits()).eq(flat.iter().map(|v| v.to_bits())), "{cfg:?}");
            let mut c = Controller::new(cfg.clone(), 98).unwrap();
            state::restore(&mut c, &blob).unwrap();
            assert_eq!(state::save(&c).unwrap(), blob);
            let (mut plant_b, mut plant_c) = (plant.clone(), plant.clone());
            let ua = drive(&mut a, &mut plant, k0, 200, 1);
            let ub = drive(&mut b, &mut plant_b, k0, 200, 1);
            let uc = drive(&mut c, &mut plant_c, k0, 200, 1);
            assert_eq!(ua, ub, "{cfg:?} from sample {k0} (flat vector)");
            assert_eq!(ua, uc, "{cfg:?} from sample {k0} (blob)");
            assert_eq!(a.theta(), b.theta());
            assert_eq!(a.safeguards, b.safeguards);
            assert!(a.state().iter().map(|v| v.to_bits()).eq(b.state().iter().map(|v| v.to_bits())));
            assert_eq!(state::save(&a).unwrap(), state::save(&c).unwrap());
        }
    }
}

/// The flat length is that of a fresh controller at every sample of a run: warm-up
/// (the generator's cached deviate set and cleared), designs accepted and refused, a
/// pending fault injection, a measurement above the data limit, the estimator reset
/// after a non-finite estimate.
#[test]
fn the_flat_length_is_fixed_for_a_configuration() {
    let mut configs = state_configs();
    let mut c = Config::new(Formulation::Shift, 0.5, 5);
    c.warmup = 30;
    configs.push(c);
    for cfg in configs {
        let want = Controller::new(cfg.clone(), 1).unwrap().state_len();
        let mut ctl = Controller::new(cfg.clone(), 1).unwrap();
        let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
        let mut rng = Rng::new(5);
        for k in 0..300 {
            if k == 100 {
                ctl.inject_theta(&vec![f64::NAN; cfg.n_params()]).unwrap();
                assert_eq!(ctl.state().len(), want, "{cfg:?}: a pending injection");
            }
            let y = if k == 200 { 1e300 } else { plant.output1(0.3 * rng.normal()) };
            let u = ctl.step1(y);
            plant.push_input1(u);
            assert_eq!(ctl.state().len(), want, "{cfg:?} at sample {k}");
            assert_eq!(ctl.state_len(), want);
        }
        assert_eq!(ctl.safeguards.nonfinite_estimate, 1, "{cfg:?}");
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
    let names = state::flat_names(&a);
    assert_eq!(names.len(), good.len());
    let at = |name: &str| names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no entry {name}"));
    let with = |name: &str, v: f64| {
        let mut s = good.clone();
        s[at(name)] = v;
        s
    };
    let mut check = |s: &[f64], what: &str| {
        let e = a.set_state(s).unwrap_err();
        assert!(a.state().iter().map(|v| v.to_bits()).eq(before.iter().map(|v| v.to_bits())), "{what}: the controller changed");
        e
    };
    assert!(matches!(check(&good[..good.len() - 1], "short"), Error::Shape(_)));
    assert!(matches!(check(&[good.clone(), vec![0.0]].concat(), "long"), Error::Shape(_)));
    assert!(matches!(check(&with("est.theta[1]", f64::NAN), "nan"), Error::NonFinite(_)));
    assert!(matches!(check(&with("x[0]", f64::INFINITY), "inf"), Error::NonFinite(_)));
    assert!(matches!(check(&with("t.hi", 0.5), "count"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("t.lo", 4294967296.0), "half"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("have_design", 2.0), "flag"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("have_design", f64::NAN), "nan flag"), Error::NonFinite(_)));
    assert!(matches!(check(&with("law.variant", 3.0), "variant"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("magic", 2.0), "magic"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("kind", 2.0), "kind"), Error::InvalidValue(_)));
    match check(&with("version", 2.0), "version") {
        Error::InvalidValue(m) => assert!(m.contains("version 2") && m.contains(&format!("version {}", state::VERSION)), "{m}"),
        e => panic!("{e:?}"),
    }
    assert!(matches!(check(&with("est.dg[0]", -1.0), "D"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("est.orders.na.lo", 3.0), "orders"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("tests.loop1.k.lo", 5.0), "workspace"), Error::InvalidValue(_)));
    assert!(matches!(check(&with("est.kernel.variant", 0.0), "kernel"), Error::InvalidValue(_)));
    // a sequence length moved from one field to the next keeps the total length
    let mut s = good.clone();
    s[at("theta_fixed.len")] += 1.0;
    s[at("last_finite_theta.len")] -= 1.0;
    assert!(matches!(check(&s, "lengths"), Error::InvalidValue(_)));
    let mut s = good.clone();
    s[at("est.theta.len")] += 1.0;
    assert!(matches!(check(&s, "length"), Error::Shape(_) | Error::InvalidValue(_)));
    // the state of another configuration with the same dimensions
    let mut other = cfg.clone();
    other.rho = 0.02;
    let c = Controller::new(other, 1).unwrap();
    match check(&c.state(), "config") {
        Error::InvalidValue(m) => assert!(m.contains("not one of this controller") && m.contains("configuration"), "{m}"),
        e => panic!("{e:?}"),
    }
    // an estimator's state is not a controller's
    assert!(check(&Estimator::with_prior(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, 1.0, crate::estimate::Prior::Scaled(1.0), None).unwrap().state(), "estimator").to_string().contains("entries"));
    // all-zero generator words
    let mut s = good.clone();
    for i in 0..4 {
        for half in ["hi", "lo"] {
            s[at(&format!("probe.s[{i}].{half}"))] = 0.0;
        }
    }
    assert!(matches!(check(&s, "rng"), Error::InvalidValue(_)));
    a.set_state(&good).unwrap();
}

/// Any one entry replaced by any value: refused with a typed error (the controller
/// unchanged), or taken, and then the controller runs on without a panic.
/// The delayed inputs a controller behind a dead time keeps are part of its state:
/// a non-finite one is refused, naming them, and the controller is left unchanged.
#[test]
fn a_non_finite_delayed_input_in_a_state_is_refused() {
    let cfg = state_configs().into_iter().find(|c| c.delay > 0).unwrap();
    let mut a = Controller::new(cfg, 1).unwrap();
    let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
    drive(&mut a, &mut plant, 0, 80, 2);
    let good = a.state();
    let names = state::flat_names(&a);
    let line: Vec<usize> = (0..names.len()).filter(|&i| names[i].starts_with("u_line[")).collect();
    assert_eq!(line.len(), 3, "{names:?}");
    for i in line {
        let mut s = good.clone();
        s[i] = f64::NAN;
        let mut b = a.clone();
        match b.set_state(&s) {
            Err(Error::NonFinite(m)) => assert!(m.contains("delayed inputs"), "{m}"),
            other => panic!("{}: {other:?}", names[i]),
        }
        assert!(b.state().iter().map(|x| x.to_bits()).eq(good.iter().map(|x| x.to_bits())));
    }
}

#[test]
fn an_altered_state_is_refused_or_runs_on() {
    for cfg in [state_configs()[3].clone(), state_configs()[4].clone(), state_configs()[8].clone()] {
        let mut a = Controller::new(cfg.clone(), 1).unwrap();
        let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
        drive(&mut a, &mut plant, 0, 80, 2);
        let good = a.state();
        let names = state::flat_names(&a);
        for i in 0..good.len() {
            for v in [f64::NAN, -1.0, 0.5, 3.0, 4294967296.0, 1e300] {
                let mut s = good.clone();
                s[i] = v;
                let mut b = a.clone();
                match b.set_state(&s) {
                    Ok(()) => {
                        for k in 0..20 {
                            b.step1(0.1 * (k as f64).sin());
                        }
                    }
                    Err(Error::Shape(_) | Error::NonFinite(_) | Error::InvalidValue(_)) => {
                        assert!(b.state().iter().map(|x| x.to_bits()).eq(good.iter().map(|x| x.to_bits())), "{}", names[i]);
                    }
                    Err(e) => panic!("{}: {e:?}", names[i]),
                }
            }
        }
    }
}

/// A blob cut short or with any bit flipped is refused; one whose payload was altered
/// and its checksum recomputed is refused with a typed error or taken, never a panic.
#[test]
fn an_altered_blob_is_refused_or_runs_on() {
    let cfg = state_configs()[4].clone();
    let mut a = Controller::new(cfg.clone(), 1).unwrap();
    let mut plant = ArmaxPlant::new(&A, &B, &[]).unwrap();
    drive(&mut a, &mut plant, 0, 80, 2);
    let blob = state::save(&a).unwrap();
    let reseal = |b: &mut Vec<u8>| {
        let body = b.len() - 8;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for &x in &b[..body] {
            h ^= u64::from(x);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        b[body..].copy_from_slice(&h.to_le_bytes());
    };
    let mut b = a.clone();
    for cut in 0..blob.len() {
        assert!(matches!(state::restore(&mut b, &blob[..cut]), Err(Error::InvalidValue(_))));
    }
    for i in 0..blob.len() {
        let mut bad = blob.clone();
        bad[i] ^= 0x04;
        assert!(matches!(state::restore(&mut b, &bad), Err(Error::InvalidValue(_))), "flip at {i}");
        for x in [0x00, 0x01, 0x7f, 0x80, 0xff] {
            let mut bad = blob.clone();
            if i < 19 || bad[i] == x {
                continue;
            }
            bad[i] = x;
            reseal(&mut bad);
            let mut c = a.clone();
            match state::restore(&mut c, &bad) {
                Ok(()) => {
                    for k in 0..20 {
                        c.step1(0.1 * (k as f64).sin());
                    }
                }
                Err(Error::InvalidValue(_)) => assert_eq!(state::save(&c).unwrap(), blob),
                Err(e) => panic!("byte {i}: {e:?}"),
            }
        }
    }
    assert_eq!(state::save(&b).unwrap(), blob);
}

/// A blob of an earlier format version (1 … 4) is refused, naming the version found and
/// the version read.
#[test]
fn a_blob_of_an_earlier_version_is_refused_naming_it() {
    let mut a = Controller::new(Config::new(Formulation::Shift, 0.5, 2), 1).unwrap();
    let blob = state::save(&a).unwrap();
    for old in [1u16, 2, 3, 4, 5, 6, 7, 8, 9] {
        // magic, version, kind, length as written, then a stand-in payload and its checksum
        let mut b = blob[..8].to_vec();
        b.extend_from_slice(&old.to_le_bytes());
        b.push(state::Kind::Controller as u8);
        b.extend_from_slice(&16u64.to_le_bytes());
        b.extend_from_slice(&[0u8; 16]);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for &x in &b {
            h ^= u64::from(x);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        b.extend_from_slice(&h.to_le_bytes());
        match state::restore(&mut a, &b) {
            Err(Error::InvalidValue(m)) => {
                assert!(m.contains(&format!("version {old}")) && m.contains(&format!("version {}", state::VERSION)), "{m}")
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(state::VERSION, 11);
}

/// The single-channel estimator's flat vector and blob: restored mid-record it continues
/// bit for bit; another estimator's state is refused.
#[test]
fn estimator_state_continues_bit_for_bit() {
    use crate::estimate::Prior;
    let mut rng = Rng::new(9);
    let data: Vec<(f64, f64)> = (0..400).map(|_| (rng.normal(), rng.normal())).collect();
    for (na, nb, nc, method, form) in [
        (2, 2, 0, Method::Rls, Form::Shift),
        (2, 1, 1, Method::Rplr, Form::Delta { ts: 0.5 }),
        (3, 3, 2, Method::Rpem, Form::Shift),
        (5, 4, 3, Method::Rpem, Form::Delta { ts: 0.2 }),
    ] {
        let make = || Estimator::with_prior(Orders::siso(na, nb, nc), method, form, 0.99, Prior::Scaled(10.0), None).unwrap();
        let mut reference = make();
        let want: Vec<u64> = data.iter().map(|(y, u)| reference.update(*y, *u).to_bits()).collect();
        let mut est = make();
        let mut got: Vec<u64> = data[..150].iter().map(|(y, u)| est.update(*y, *u).to_bits()).collect();
        assert_eq!(est.state_len(), make().state_len());
        let (mut flat, mut blob) = (make(), make());
        flat.set_state(&est.state()).unwrap();
        state::restore(&mut blob, &state::save(&est).unwrap()).unwrap();
        let rest: Vec<u64> = data[150..].iter().map(|(y, u)| flat.update(*y, *u).to_bits()).collect();
        let rest_b: Vec<u64> = data[150..].iter().map(|(y, u)| blob.update(*y, *u).to_bits()).collect();
        assert_eq!(rest, rest_b);
        got.extend(rest);
        assert!(got == want, "{method:?} {form:?}");
        let mut other = Estimator::with_prior(Orders::siso(na, nb + 1, nc), method, form, 0.99, Prior::Scaled(10.0), None).unwrap();
        assert!(other.set_state(&est.state()).is_err());
        assert!(state::restore(&mut other, &state::save(&est).unwrap()).is_err());
        let mut s = est.state();
        let names = state::flat_names(&est);
        s[names.iter().position(|n| n == "dg[0]").unwrap()] = 0.0;
        assert!(matches!(flat.set_state(&s), Err(Error::InvalidValue(_))));
        s.pop();
        assert!(matches!(flat.set_state(&s), Err(Error::Shape(_))));
    }
}
