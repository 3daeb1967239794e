//! Property tests of the core, `proptest`: no panic on any
//! finite input, and every Riccati solution returned is stabilising with a small
//! residual (checked here independently: the residual of the equation as written, the
//! closed-loop eigenvalues from nalgebra's Schur form).
//!
//! Budget: proptest's default 256 cases per property in `cargo test`; by hand
//! `PROPTEST_CASES=100000 cargo test --release prop_` for a long run.

use crate::adaptive::SingleChannel;
use nalgebra::DMatrix;
use proptest::prelude::*;

use crate::adaptive::{Config, Controller, Formulation};
use crate::estimate::{Estimator, Form, Method, Orders, Prior};
use crate::riccati;
use crate::state::{self, Stateful};

/// Finite entries over the whole range: moderate values mostly, then magnitudes from
/// 1e-300 to 1e300, zeros and the extremes.
fn entry() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -3.0..3.0f64,
        2 => (1.0..10.0f64, -300i32..300, any::<bool>()).prop_map(|(m, e, s)| if s { m } else { -m } * 10f64.powi(e)),
        1 => prop::sample::select(vec![0.0, -0.0, f64::MIN_POSITIVE, 5e-324, f64::MAX, -f64::MAX]),
    ]
}

fn matrix(rows: usize, cols: usize) -> impl Strategy<Value = DMatrix<f64>> {
    prop::collection::vec(entry(), rows * cols).prop_map(move |v| DMatrix::from_vec(rows, cols, v))
}

/// `(A, B, Q, R, S)`: a Riccati problem, the cross term `S` optional.
type RiccatiData = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, Option<DMatrix<f64>>);

/// (a, b, q = CCᵀ, r = DDᵀ (+ εI), s?) with n ≤ 5, m ≤ 3; the products may overflow to
/// inf, which the solver must refuse with a typed error.
fn riccati_data() -> impl Strategy<Value = RiccatiData> {
    (1usize..=5, 1usize..=3).prop_flat_map(|(n, m)| {
        (matrix(n, n), matrix(n, m), matrix(n, n), matrix(m, m), prop::option::of(matrix(n, m)), any::<bool>()).prop_map(
            |(a, b, c, d, s, reg)| {
                let q = &c * c.transpose();
                let mut r = &d * d.transpose();
                if reg {
                    r += DMatrix::identity(r.nrows(), r.nrows()) * 1e-3;
                }
                (a, b, (&q + q.transpose()) * 0.5, (&r + r.transpose()) * 0.5, s)
            },
        )
    })
}

/// Residual of the equation with cross term, relative as in the module docs, and the
/// closed-loop margin (> 0: stabilising). `None` when the residual cannot be evaluated in
/// f64; the margin `None` when `A − BK` formed in f64 is not accurate to 1e-6 (its
/// rounding, `8ε(‖A‖ + ‖B‖‖K‖)`, is larger: with `|A| ~ 1e27` and a singular `R` the
/// closed loop's eigenvalues cancel to nothing that f64 can decide).
fn check(care: bool, a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, s: Option<&DMatrix<f64>>, x: &DMatrix<f64>) -> Option<(f64, Option<f64>)> {
    let (n, m) = b.shape();
    let s = s.cloned().unwrap_or_else(|| DMatrix::zeros(n, m));
    let (res, den, k) = if care {
        let w = b.transpose() * x + s.transpose();
        let k = r.clone().lu().solve(&w)?;
        let xa = x * a;
        let term = w.transpose() * &k;
        (xa.transpose() + &xa - &term + q, q.norm() + 2.0 * xa.norm() + term.norm(), k)
    } else {
        let w = b.transpose() * x * a + s.transpose();
        let k = (r + b.transpose() * x * b).lu().solve(&w)?;
        let axa = a.transpose() * x * a;
        let term = w.transpose() * &k;
        (&axa - x - &term + q, q.norm() + axa.norm() + x.norm() + term.norm(), k)
    };
    let rel = if den > 0.0 { res.norm() / den } else { res.norm() };
    let ac = a - b * &k;
    if !rel.is_finite() || ac.iter().any(|v| !v.is_finite()) {
        return None;
    }
    if 8.0 * f64::EPSILON * (a.norm() + b.norm() * k.norm()) > 1e-6 {
        return Some((rel, None));
    }
    let ev = ac.complex_eigenvalues();
    let margin = if care {
        -ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
    } else {
        1.0 - ev.iter().map(|z| libm::hypot(z.re, z.im)).fold(0.0, f64::max)
    };
    Some((rel, Some(margin)))
}

/// Well-scaled data that have a stabilising solution: entries in [-3, 3], `Q = I + CCᵀ`,
/// `R = I + DDᵀ`, and `(A, B)` controllable with margin (checked by the caller).
fn well_scaled() -> impl Strategy<Value = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    (1usize..=4, 1usize..=3).prop_flat_map(|(n, m)| {
        let mat = move |r: usize, c: usize| prop::collection::vec(-3.0..3.0f64, r * c).prop_map(move |v| DMatrix::from_vec(r, c, v));
        (mat(n, n), mat(n, m), mat(n, n), mat(m, m)).prop_map(move |(a, b, c, d)| {
            let q = DMatrix::identity(n, n) + &c * c.transpose();
            let r = DMatrix::identity(m, m) + &d * d.transpose();
            (a, b, (&q + q.transpose()) * 0.5, (&r + r.transpose()) * 0.5)
        })
    })
}

/// Smallest singular value of `[B, AB, …, Aⁿ⁻¹B]` over its largest (0: uncontrollable).
fn controllability(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let (n, m) = b.shape();
    let mut k = DMatrix::zeros(n, n * m);
    let mut blk = b.clone();
    for i in 0..n {
        k.view_mut((0, i * m), (n, m)).copy_from(&blk);
        blk = a * &blk;
    }
    let sv = k.singular_values();
    if sv.max() > 0.0 { sv.min() / sv.max() } else { 0.0 }
}

proptest! {
    #[test]
    fn prop_riccati_well_scaled_controllable_data_are_solved((a, b, q, r) in well_scaled(), care in any::<bool>()) {
        // nearly uncontrollable draws (1e-5) have X ~ 1e11 and residuals above 1e-8 in
        // SciPy too; those are refused with a typed error, which the property above allows
        prop_assume!(controllability(&a, &b) > 1e-3);
        let sol = if care {
            riccati::care_general(&a, &b, &q, &r, None, None, None)
        } else {
            riccati::dare_general(&a, &b, &q, &r, None, None, None)
        };
        // Q > 0 and (A, B) controllable: the stabilising solution exists, and is found
        let sol = sol.map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let (rel, margin) = check(care, &a, &b, &q, &r, None, &sol.x).expect("finite check");
        // the acceptance bound: nearly uncontrollable draws have X up to ~1e9, where SciPy's
        // own residual is ~1e-9 (tests/test_property.py compares with SciPy case by case)
        prop_assert!(rel <= 1e-8, "residual {rel:e}");
        prop_assert!(margin.expect("well-scaled") > 0.0, "margin {margin:?}");
    }

    #[test]
    fn prop_riccati_never_panics_and_answers_are_stabilising((a, b, q, r, s) in riccati_data(), care in any::<bool>()) {
        let sol = if care {
            riccati::care_general(&a, &b, &q, &r, s.as_ref(), None, None)
        } else {
            riccati::dare_general(&a, &b, &q, &r, s.as_ref(), None, None)
        };
        if let Ok(sol) = sol {
            prop_assert!(sol.x.iter().all(|v| v.is_finite()));
            prop_assert!(sol.residual <= 1e-8, "reported residual {}", sol.residual);
            if let Some((rel, margin)) = check(care, &a, &b, &q, &r, s.as_ref(), &sol.x) {
                // an independent f64 evaluation: its own roundoff can exceed the solver's
                prop_assert!(rel <= 1e-6, "residual {rel:e}");
                if let Some(margin) = margin {
                    prop_assert!(margin > -1e-9 * sol.x.amax().max(1.0), "margin {margin:e}");
                }
            }
        }
    }

    #[test]
    fn prop_estimator_never_panics(
        na in 1usize..4, nb in 1usize..4, nc in 0usize..3, m in 0usize..3, delta in any::<bool>(),
        ts in 1e-3..10.0f64, p0 in entry(), lambda in 0.5..1.0f64,
        data in prop::collection::vec((entry(), entry()), 0..80),
    ) {
        let method = [Method::Rls, Method::Rplr, Method::Rpem][m];
        let form = if delta { Form::Delta { ts } } else { Form::Shift };
        if let Ok(mut est) = Estimator::with_prior(Orders::siso(na, nb, nc), method, form, lambda, Prior::Scaled(p0), None) {
            for (y, u) in data {
                est.update(y, u);
            }
            prop_assert!(est.theta().iter().all(|v| v.is_finite()));
            let blob = state::encode(state::Kind::Estimator, &est).unwrap();
            let back: Estimator = state::decode(state::Kind::Estimator, &blob).unwrap();
            prop_assert_eq!(back.theta(), est.theta());
            let mut flat = Estimator::with_prior(Orders::siso(na, nb, nc), method, form, lambda, Prior::Scaled(p0), None).unwrap();
            prop_assert_eq!(flat.state_len(), est.state_len());
            flat.set_state(&est.state()).unwrap();
            prop_assert_eq!(flat.theta(), est.theta());
        }
    }

    #[test]
    fn prop_controller_never_panics(
        f in 0usize..3, order in 1usize..5, ts in 1e-3..5.0f64, rho in prop::option::of(0.0..1.0f64),
        u_max in prop::option::of(1e-3..10.0f64), ys in prop::collection::vec(entry(), 1..120),
    ) {
        let form = [Formulation::Shift, Formulation::Delta, Formulation::Continuous][f];
        let mut cfg = Config::new(form, ts, order);
        if let Some(rho) = rho {
            cfg.rho = rho;
        }
        cfg.u_max = u_max;
        if let Ok(mut ctl) = Controller::new(cfg.clone(), 1) {
            let len = ctl.state_len();
            for y in ys {
                let u = ctl.step1(y);
                prop_assert!(u.is_finite(), "u = {u} for y = {y}");
            }
            // whatever the run did, its state has the length of a fresh one and is taken back
            let s = ctl.state();
            prop_assert_eq!(s.len(), len);
            let mut back = Controller::new(cfg, 2).unwrap();
            back.set_state(&s).unwrap();
            prop_assert_eq!(back.step1(0.1).to_bits(), ctl.step1(0.1).to_bits());
        }
    }

    #[test]
    fn prop_state_decode_of_any_bytes_is_an_error_not_a_panic(bytes in prop::collection::vec(any::<u8>(), 0..4096)) {
        prop_assert!(state::decode::<Controller>(state::Kind::Controller, &bytes).is_err());
        prop_assert!(state::decode::<Estimator>(state::Kind::Estimator, &bytes).is_err());
    }
}
