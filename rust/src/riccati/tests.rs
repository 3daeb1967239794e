//! Tests of the doubling path: closed forms, fallbacks, certificates, the direct
//! corrections, warm starts, and the fixed-size dispatch.

use super::certificate::stable_closed_form;
use super::lyapunov::{lyap_direct, smith, stein_direct};
use super::solve::solve_core;
use super::*;
use crate::Error;
use nalgebra::{dmatrix, matrix, DMatrix, SMatrix};

#[test]
fn scalar_dare_closed_form() {
    // a x a − x − a²x²/(r + x) + q = 0 with a=2, r=1, q=1: x² − 4x − 1 = 0 → x = 2 + √5
    let s = dare(&dmatrix![2.0], &dmatrix![1.0], &dmatrix![1.0], &dmatrix![1.0], None).unwrap();
    assert!((s.x[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-13, "{}", s.x);
    assert!(s.residual < 1e-14);
}

#[test]
fn scalar_care_closed_form() {
    // 2ax − x²/r + q = 0, a=1, r=1, q=1: x = 1 + √2
    let s = care(&dmatrix![1.0], &dmatrix![1.0], &dmatrix![1.0], &dmatrix![1.0], None).unwrap();
    assert!((s.x[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-13, "{}", s.x);
}

#[test]
fn zero_q_unstable_a_uses_fallback() {
    // DARE a=2, q=0: x = 3 (stabilising), SDA alone gives 0
    let s = dare(&dmatrix![2.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None).unwrap();
    assert!((s.x[(0, 0)] - 3.0).abs() < 1e-12, "{}", s.x);
    // CARE a=1, q=0: x = 2
    let s = care(&dmatrix![1.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None).unwrap();
    assert!((s.x[(0, 0)] - 2.0).abs() < 1e-12, "{}", s.x);
}

#[test]
fn no_stabilising_solution() {
    let a = dmatrix![2.0, 0.0; 0.0, 0.5];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    assert!(matches!(dare(&a, &b, &q, &r, None), Err(Error::NoStabilizingSolution(..))));
    let a = dmatrix![1.0, 0.0; 0.0, -1.0];
    assert!(matches!(care(&a, &b, &q, &r, None), Err(Error::NoStabilizingSolution(..))));
    // unit circle, q = 0: x = 0 is the only solution, closed loop 1
    assert!(matches!(
        dare(&dmatrix![1.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None),
        Err(Error::NoStabilizingSolution(..))
    ));
    assert!(matches!(
        care(&dmatrix![0.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None),
        Err(Error::NoStabilizingSolution(..))
    ));
}

#[test]
fn bad_input() {
    let i2 = DMatrix::<f64>::identity(2, 2);
    let b = dmatrix![0.0; 1.0];
    assert!(matches!(dare(&i2, &b, &i2, &dmatrix![-1.0], None), Err(Error::InvalidValue(_))));
    assert!(matches!(dare(&i2, &b, &dmatrix![1.0, 2.0; 0.0, 1.0], &dmatrix![1.0], None), Err(Error::InvalidValue(_))));
    assert!(matches!(dare(&i2, &b, &i2, &i2, None), Err(Error::Shape(_))));
    assert!(matches!(care(&i2, &b, &i2, &dmatrix![f64::NAN], None), Err(Error::NonFinite(_))));
}

#[test]
fn fixed_matches_dynamic_and_warm() {
    let a = matrix![1.1, 0.3; -0.2, 0.9];
    let b = matrix![0.0; 1.0];
    let q = matrix![1.0, 0.0; 0.0, 0.5];
    let r = matrix![0.1];
    let s = dare(&a, &b, &q, &r, None).unwrap();
    let x = s.x;
    assert!(s.residual < 1e-14);
    let dx = dare(&DMatrix::from_column_slice(2, 2, a.as_slice()), &DMatrix::from_column_slice(2, 1, b.as_slice()),
        &DMatrix::from_column_slice(2, 2, q.as_slice()), &DMatrix::from_column_slice(1, 1, r.as_slice()), None).unwrap();
    // the dynamic data go through the same fixed-size code: identical bits
    assert_eq!(DMatrix::from_column_slice(2, 2, x.as_slice()), dx.x);
    let a2 = a * 1.001;
    let xc = dare(&a2, &b, &q, &r, None).unwrap().x;
    let w = dare(&a2, &b, &q, &r, Some(&x)).unwrap();
    assert!((xc - w.x).norm() < 1e-12 * xc.norm() && w.residual < 1e-13 && w.iterations <= 3, "{}", w.iterations);
    let ac = a - SMatrix::<f64, 2, 2>::identity();
    let c = care(&ac, &b, &q, &r, None).unwrap();
    assert!(c.residual < 1e-14);
    let cw = care(&ac, &b, &q, &r, Some(&c.x)).unwrap();
    assert!((cw.x - c.x).norm() < 1e-13 * c.x.norm() && cw.iterations == 0);
    // shapes are checked for every dimension type, warm start included
    assert!(matches!(dare(&DMatrix::<f64>::identity(2, 2), &DMatrix::<f64>::zeros(2, 1), &DMatrix::<f64>::identity(2, 2),
        &DMatrix::<f64>::identity(1, 1), Some(&DMatrix::<f64>::identity(3, 3))), Err(Error::Shape(_))));
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

#[test]
fn closed_form_stability_matches_eigenvalues() {
    let mut s = 42u64;
    for n in 1..=3usize {
        for trial in 0..3000 {
            let scale = 0.5 + 3.0 * (trial as f64 / 3000.0);
            let a = DMatrix::from_fn(n, n, |_, _| scale * lcg(&mut s));
            // reference: nalgebra's real Schur eigenvalues
            let ev = a.clone().complex_eigenvalues();
            let rho = ev.iter().map(|z| libm::hypot(z.re, z.im)).fold(0.0, f64::max);
            let re = ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            if (rho - 1.0).abs() > 1e-9 {
                assert_eq!(stable_closed_form(&a, true), Some(rho < 1.0), "{a} rho {rho}");
            }
            if re.abs() > 1e-9 {
                assert_eq!(stable_closed_form(&a, false), Some(re < 0.0), "{a} re {re}");
            }
        }
    }
    assert_eq!(stable_closed_form(&DMatrix::<f64>::identity(4, 4), true), None);
}

#[test]
fn direct_stein_lyapunov_match_smith() {
    let mut s = 7u64;
    for n in 1..=4usize {
        for _ in 0..50 {
            let a = DMatrix::from_fn(n, n, |_, _| 0.6 * lcg(&mut s));
            let l = DMatrix::from_fn(n, n, |_, _| lcg(&mut s));
            let c = &l * l.transpose();
            let x = stein_direct(&a, &c).unwrap();
            // residual of the equation itself, and Smith doubling agrees
            let r = &x - a.transpose() * &x * &a - &c;
            assert!(r.norm() < 1e-13 * (1.0 + x.norm()), "{r}");
            if a.clone().complex_eigenvalues().iter().all(|z| libm::hypot(z.re, z.im) < 0.95) {
                let xs = smith(a.clone(), c.clone(), 64).unwrap();
                assert!((&x - xs).norm() < 1e-11 * x.norm());
            }
            let ah = &a - DMatrix::identity(n, n) * 2.0; // Hurwitz
            let y = lyap_direct(&ah, &c).unwrap();
            let r = ah.transpose() * &y + &y * &ah + &c;
            assert!(r.norm() < 1e-13 * (1.0 + y.norm()), "{r}");
        }
    }
}

#[test]
fn warm_equals_cold_on_direct_path() {
    // n = 2..4 go through the packed Kronecker solves; the warm start
    // (Newton from the solution for A) must land on the cold answer to
    // roundoff, with a roundoff-level residual (was 8.6e-11 / 2.4e-12 at
    // n = 4 with the old 5e-14 stopping rule)
    let mut s = 23u64;
    let (mut worst_d, mut worst_r, mut count) = (0.0f64, 0.0f64, 0usize);
    for n in 2..=4usize {
        for _ in 0..200 {
            let a = DMatrix::from_fn(n, n, |i, j| if i == j { 0.3 } else { 0.0 } + 0.8 * lcg(&mut s));
            let b = DMatrix::from_fn(n, 1, |_, _| lcg(&mut s));
            let q = DMatrix::<f64>::identity(n, n);
            let r = dmatrix![0.1];
            let (Ok(y0), Ok(c)) = (care(&a, &b, &q, &r, None), care(&(&a * 1.001), &b, &q, &r, None)) else { continue };
            if c.x.norm() > 1e3 {
                continue; // nearly uncontrollable draw: ill-conditioned, not this test's subject
            }
            let w = care(&(&a * 1.001), &b, &q, &r, Some(&y0.x)).unwrap();
            worst_d = worst_d.max((&w.x - &c.x).norm() / c.x.norm());
            worst_r = worst_r.max(w.residual);
            let ad = &a * 0.9;
            let (Ok(x0), Ok(c)) = (dare(&ad, &b, &q, &r, None), dare(&(&ad * 1.001), &b, &q, &r, None)) else { continue };
            if c.x.norm() > 1e3 {
                continue;
            }
            let w = dare(&(&ad * 1.001), &b, &q, &r, Some(&x0.x)).unwrap();
            worst_d = worst_d.max((&w.x - &c.x).norm() / c.x.norm());
            worst_r = worst_r.max(w.residual);
            count += 1;
        }
    }
    eprintln!("warm = cold: {count} problems, worst diff {worst_d:.2e}, worst residual {worst_r:.2e}");
    assert!(count > 300 && worst_d < 1e-12 && worst_r < 1e-14, "{count} diff {worst_d:.2e} residual {worst_r:.2e}");
}

#[test]
fn small_dispatch_equals_dynamic_path() {
    let mut s = 11u64;
    for n in 1..=5usize {
        let a = DMatrix::from_fn(n, n, |i, j| if i == j { 1.05 } else { 0.0 } + 0.4 * lcg(&mut s));
        let b = DMatrix::from_fn(n, 1, |_, _| lcg(&mut s));
        let q = DMatrix::<f64>::identity(n, n);
        let r = dmatrix![0.1];
        let x1 = dare(&a, &b, &q, &r, None).unwrap();
        let x2 = solve_core(Kind::Dare, &Data { a: &a, b: &b, q: &q, r: &r, x0: None }).unwrap();
        assert!((&x1.x - &x2.x).norm() <= 1e-12 * x1.x.norm());
        let ac = &a - DMatrix::identity(n, n) * 1.25;
        let y1 = care(&ac, &b, &q, &r, None).unwrap();
        let y2 = solve_core(Kind::Care, &Data { a: &ac, b: &b, q: &q, r: &r, x0: None }).unwrap();
        assert!((&y1.x - &y2.x).norm() <= 1e-9 * y1.x.norm() && y1.residual <= 2.0 * y2.residual.max(1e-14), "n {n} {} {} {}", (&y1.x - &y2.x).norm() / y1.x.norm(), y1.residual, y2.residual);
        let w = care(&(&ac * 1.001), &b, &q, &r, Some(&y1.x)).unwrap();
        let c = care(&(&ac * 1.001), &b, &q, &r, None).unwrap();
        assert!((&w.x - &c.x).norm() <= 1e-13 * c.x.norm() && w.residual < 1e-14, "n {n} diff {} res {} {} it {}", (&w.x - &c.x).norm() / c.x.norm(), w.residual, c.residual, w.iterations);
    }
}
