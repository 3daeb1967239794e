//! The estimator against textbook recursions, its kernels against the general path,
//! its safeguards and its refusals.

use super::*;
use crate::mimo::model::{block_companion, spectrum_inside, Region};
use crate::rng::Rng;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
}

/// A residual that overflows (|y| at the float64 maximum, taken because a tiny P0
/// puts the data limit above it) drops the sample: no inf in the residual history,
/// and the state is one a fresh estimator takes back (a case proptest found).
#[test]
fn overflowing_posterior_residual_drops_the_sample() {
    use crate::state::Stateful;
    let new = || Estimator::with_prior(Orders::siso(1, 2, 1), Method::Rplr, Form::Shift, 0.5, Prior::Scaled(3.2837478690082048e-15), None).unwrap();
    let mut est = new();
    assert!(est.data_limit() >= f64::MAX);
    est.update(0.0, 0.0);
    est.update(0.0, -1e29);
    let theta = est.theta().to_vec();
    est.update(f64::MAX, 0.0);
    assert_eq!((est.n_skipped(), est.n_overflowed()), (1, 1));
    assert_eq!(est.theta(), &theta[..]);
    let mut back = new();
    back.set_state(&est.state()).unwrap();
    for (y, u) in [(0.3, 0.1), (-0.2, 0.4)] {
        assert_eq!(back.update(y, u).to_bits(), est.update(y, u).to_bits());
    }
}

/// Bierman U-D against the textbook P update.
#[test]
fn ud_equals_textbook_rls() {
    let (na, nb) = (2, 2);
    let d = 4;
    let lam = 0.98;
    let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 10.0 } else { 0.5 });
    let mut est = Estimator::new(Orders::siso(na, nb, 0), Method::Rls, Form::Shift, lam, &p0, &[0.0; 4]).unwrap();
    let mut p = p0.clone();
    let mut th = nalgebra::DVector::zeros(d);
    let mut seed = 7u64;
    let (mut y1, mut y2, mut u1, mut u2) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..500 {
        let u = lcg(&mut seed);
        let y = 1.5 * y1 - 0.7 * y2 + 1.0 * u1 + 0.5 * u2 + 0.1 * lcg(&mut seed);
        let phi = nalgebra::DVector::from_vec(vec![-y1, -y2, u1, u2]);
        est.update(y, u1);
        let pphi = &p * &phi;
        let den = lam + phi.dot(&pphi);
        let k = &pphi / den;
        th += &k * (y - phi.dot(&th));
        p = (&p - &k * pphi.transpose()) / lam;
        p = (&p + p.transpose()) * 0.5;
        y2 = y1;
        y1 = y;
        u2 = u1;
        u1 = u;
    }
    let _ = u2;
    for i in 0..d {
        assert!((est.theta()[i] - th[i]).abs() < 1e-10);
    }
    assert!((est.p() - &p).amax() < 1e-10 * p.amax());
    assert!((est.theta()[0] + 1.5).abs() < 0.05);
}

#[test]
fn nonfinite_sample_is_skipped() {
    let p0 = DMatrix::identity(2, 2) * 100.0;
    let mut est = Estimator::new(Orders::siso(1, 1, 0), Method::Rls, Form::Shift, 1.0, &p0, &[0.0; 2]).unwrap();
    est.update(1.0, 0.5);
    let th = est.theta().to_vec();
    let p = est.p();
    assert!(est.update(f64::NAN, 1.0).is_nan());
    assert!(est.update(1.0, f64::INFINITY).is_nan());
    assert_eq!(est.theta(), &th[..]);
    assert_eq!(est.p(), p);
    assert_eq!(est.n_skipped(), 2);
    // huge but finite data: must not corrupt θ
    est.update(1e300, 1e300);
    assert!(est.theta().iter().all(|x| x.is_finite()));
}

#[test]
fn wind_up_bound_holds() {
    let p0 = DMatrix::identity(4, 4);
    let mut est = Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, 0.9, &p0, &[0.0; 4]).unwrap();
    est.set_max_trace(1e3).unwrap();
    // no excitation at all: without the bound P would grow like 0.9^-t
    for _ in 0..10_000 {
        est.update(0.0, 0.0);
    }
    let tr = est.p().trace();
    assert!(tr <= 1e3 * (1.0 + 1e-12) && tr > 500.0, "{tr}");
}

#[test]
fn rpem_projection_keeps_c_stable() {
    let p0 = DMatrix::identity(3, 3) * 1e4;
    let mut est = Estimator::new(Orders::siso(1, 1, 1), Method::Rpem, Form::Shift, 1.0, &p0, &[0.0; 3]).unwrap();
    let mut seed = 3u64;
    for _ in 0..200 {
        // wild data
        est.update(100.0 * lcg(&mut seed), lcg(&mut seed));
        assert!(est.theta()[2].abs() < C_STABILITY_RADIUS);
    }
}

#[test]
fn rpem_step_that_no_halving_keeps_stable_still_moves_a_and_b() {
    // θ = (a1, b1, c1) of (1 + a1 q⁻¹) y = b1 q⁻¹ u + (1 + c1 q⁻¹) e, Ĉ = 0.98 near the
    // radius. Sample 1 has φ = 0 (no step); sample 2 has φ = ψ = (-y1, u1, ē1) = (-1, 0, 1)
    // and P = P0, so its step is K ε with K = P0 φ / (1 + P0 |φ|²). The c1 part of it
    // (≈ ε / 2) is far outside the radius even after every halving: a1 and b1 take the
    // full step and c1 stays where it was.
    let p0v = 1e4;
    let p0 = DMatrix::identity(3, 3) * p0v;
    let mut est = Estimator::new(Orders::siso(1, 1, 1), Method::Rpem, Form::Shift, 1.0, &p0, &[0.0, 0.0, 0.98]).unwrap();
    est.update(1.0, 0.0);
    assert_eq!(est.theta()[..], [0.0, 0.0, 0.98]);
    let y2 = 1e4;
    let eps = y2 - 0.98; // y2 - φᵀθ
    est.update(y2, 0.0);
    assert_eq!(est.n_projected(), 1);
    let k_a = -p0v / (1.0 + 2.0 * p0v);
    let th = est.theta();
    assert!((th[0] - k_a * eps).abs() <= 1e-12 * (k_a * eps).abs(), "{th:?}");
    assert_eq!(th[1], 0.0);
    assert_eq!(th[2], 0.98);
}

/// The fixed-order kernels and the general path run the same recursion: forcing the
/// general path must give bit-identical θ and P for every kernel, method and form,
/// with the trace bound active part of the time.
#[test]
fn fixed_kernels_match_general_path() {
    let mut n_fixed = 0;
    for (na, nb, nc) in [(1, 1, 0), (1, 1, 1), (1, 1, 2), (2, 2, 0), (2, 2, 1), (2, 2, 2), (3, 3, 0), (3, 3, 1), (3, 3, 2), (4, 4, 0)] {
        let d = na + nb + nc;
        for method in [Method::Rls, Method::Rplr, Method::Rpem] {
            if method == Method::Rls && nc > 0 {
                continue;
            }
            for form in [Form::Shift, Form::Delta { ts: 0.2 }] {
                let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 10.0 } else { 0.1 });
                let mut fast = Estimator::new(Orders::siso(na, nb, nc), method, form, 0.97, &p0, &vec![0.0; d]).unwrap();
                assert_ne!(fast.kernel, Kernel::General);
                n_fixed += 1;
                fast.set_max_trace(50.0).unwrap();
                let mut gen = fast.clone();
                gen.kernel = Kernel::General;
                let mut seed = 11u64;
                let (mut y1, mut u1) = (0.0, 0.0);
                for t in 0..3000 {
                    // excitation switched off for a stretch so that the bound acts
                    let u = if (t / 500) % 2 == 0 { lcg(&mut seed) } else { 0.0 };
                    let y = 0.8 * y1 + u1 + 0.05 * lcg(&mut seed);
                    let (ea, eb) = (fast.update(y, u1), gen.update(y, u1));
                    assert_eq!(ea.to_bits(), eb.to_bits());
                    y1 = y;
                    u1 = u;
                }
                assert_eq!(fast.theta(), gen.theta(), "{na} {nb} {nc} {method:?} {form:?}");
                assert_eq!(fast.d_factor(), gen.d_factor());
                assert_eq!(fast.p(), gen.p());
                assert_eq!(fast.n_projected(), gen.n_projected());
            }
        }
    }
    assert_eq!(n_fixed, 48);
}

#[test]
fn bad_arguments() {
    let p = DMatrix::identity(4, 4);
    let th = [0.0; 4];
    let e = |r: Result<Estimator>| r.unwrap_err();
    assert!(matches!(e(Estimator::new(Orders::siso(0, 4, 0), Method::Rls, Form::Shift, 1.0, &p, &th)), Error::InvalidValue(_)));
    assert!(matches!(e(Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, 1.5, &p, &th)), Error::InvalidValue(_)));
    assert!(matches!(e(Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, 0.0, &p, &th)), Error::InvalidValue(_)));
    assert!(matches!(
        e(Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Delta { ts: -1.0 }, 1.0, &p, &th)),
        Error::InvalidValue(_)
    ));
    assert!(matches!(e(Estimator::new(Orders::siso(2, 1, 0), Method::Rls, Form::Shift, 1.0, &p, &th)), Error::Shape(_)));
    let mut q = p.clone();
    q[(0, 0)] = -1.0;
    assert!(matches!(e(Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, 1.0, &q, &th)), Error::InvalidValue(_)));
    assert!(matches!(e(Estimator::new(Orders::siso(2, 1, 1), Method::Rls, Form::Shift, 1.0, &p, &th)), Error::InvalidValue(_)));
}

/// The compiled kernels and the general path run the same recursion: bit-identical
/// results for every kernel, method and form, with forgetting and the trace bound.
#[test]
fn kernels_match_the_general_path() {
    let mut n_kernels = 0;
    for (p, n, nc) in [(2, 1, 0), (2, 2, 0), (2, 3, 0), (2, 2, 1), (3, 2, 0)] {
        for method in [Method::Rls, Method::Rplr, Method::Rpem] {
            if (method == Method::Rls) != (nc == 0) {
                continue;
            }
            for form in [Form::Shift, Form::Delta { ts: 0.3 }] {
                let d = p * (2 * n + nc);
                let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 20.0 } else { 0.05 });
                let mut fast = Estimator::new(Orders::channels(p, n, n, nc), method, form, 0.98, &p0, &vec![0.0; d * p]).unwrap();
                assert_ne!(fast.kernel, Kernel::General);
                n_kernels += 1;
                fast.set_max_trace(300.0).unwrap();
                let mut gen = fast.clone();
                let mut rng = Rng::new(8);
                let (mut e1, mut e2) = (vec![0.0; p], vec![0.0; p]);
                let mut up = vec![0.0; p];
                let mut yv = vec![0.0; p];
                for t in 0..1500 {
                    for i in 0..p {
                        yv[i] = 0.7 * yv[i] + 0.3 * up[(i + 1) % p] + up[i] + 0.05 * rng.normal();
                    }
                    fast.update_channels(&yv, &up, &mut e1);
                    gen.step_general(&yv, &up, &mut e2);
                    assert_eq!(e1, e2);
                    for v in up.iter_mut() {
                        *v = if (t / 400) % 2 == 0 { rng.normal() } else { 0.0 };
                    }
                }
                assert_eq!(fast.theta(), gen.theta(), "{p} {n} {nc} {method:?} {form:?}");
                assert_eq!(fast.d_factor(), gen.d_factor());
                assert_eq!(fast.n_projected(), gen.n_projected());
            }
        }
    }
    assert_eq!(n_kernels, 12);
}

/// One step of the textbook common-regressor RLS: `K = Pφ/(λ + φᵀPφ)`,
/// `Θ[:, i] += K (y_i - φᵀΘ[:, i])`, `P = (P - KφᵀP)/λ`, symmetrised.
fn textbook_rls_step(pm: &mut DMatrix<f64>, th: &mut DMatrix<f64>, phi: &nalgebra::DVector<f64>, y: &[f64], lam: f64) {
    let pphi = &*pm * phi;
    let k = &pphi / (lam + phi.dot(&pphi));
    for (i, yi) in y.iter().enumerate() {
        let e = yi - phi.dot(&th.column(i));
        let mut c = th.column_mut(i);
        c += &k * e;
    }
    *pm = (&*pm - &k * pphi.transpose()) / lam;
    *pm = (&*pm + pm.transpose()) * 0.5;
}

/// `y = -A1 y1 + B1 u1` of a 2 × 2 first-order model (`A1`, `B1` row-major).
fn arx2(a1: &[f64; 4], b1: &[f64; 4], y1: &[f64; 2], u1: &[f64; 2]) -> [f64; 2] {
    let mut y = [0.0; 2];
    for i in 0..2 {
        y[i] = -(a1[2 * i] * y1[0] + a1[2 * i + 1] * y1[1]) + b1[2 * i] * u1[0] + b1[2 * i + 1] * u1[1];
    }
    y
}

/// The common-regressor recursion against the textbook RLS, 2 outputs.
#[test]
fn two_outputs_equal_textbook_rls_and_converge() {
    let p = 2;
    let (na, nb) = (1, 1);
    let d = p * (na + nb);
    let lam = 0.995;
    let p0 = DMatrix::identity(d, d) * 50.0;
    let mut est = Estimator::new(Orders::channels(p, na, nb, 0), Method::Rls, Form::Shift, lam, &p0, &vec![0.0; d * p]).unwrap();
    // y[t] = -A1 y[t-1] + B1 u[t-1] + e
    let a1 = [-0.7, 0.2, 0.1, -0.5];
    let b1 = [1.0, 0.3, -0.2, 0.8];
    let mut pm = p0.clone();
    let mut th = DMatrix::<f64>::zeros(d, p);
    let mut rng = Rng::new(1);
    let (mut y1, mut u1) = ([0.0; 2], [0.0; 2]);
    let mut eps = [0.0; 2];
    for _ in 0..3000 {
        let u = [rng.normal(), rng.normal()];
        let mut y = arx2(&a1, &b1, &y1, &u1);
        for v in y.iter_mut() {
            *v += 0.1 * rng.normal();
        }
        let phi = nalgebra::DVector::from_vec(vec![-y1[0], -y1[1], u1[0], u1[1]]);
        est.update_channels(&y, &u1, &mut eps);
        textbook_rls_step(&mut pm, &mut th, &phi, &y, lam);
        y1 = y;
        u1 = u;
    }
    for i in 0..p {
        for k in 0..d {
            assert!((est.theta()[i * d + k] - th[(k, i)]).abs() < 1e-9);
        }
    }
    let (a, b, _) = est.shift_polynomials();
    for j in 0..4 {
        assert!((a[j] - a1[j]).abs() < 0.02, "{a:?}");
        assert!((b[j] - b1[j]).abs() < 0.02, "{b:?}");
    }
    assert!((est.p() - &pm).amax() < 1e-9 * pm.amax());
}

#[test]
fn rpem_keeps_det_c_stable_and_bad_input_is_refused() {
    let p = 2;
    let d = p * 3;
    let p0 = DMatrix::identity(d, d) * 1e4;
    let mut est = Estimator::new(Orders::channels(p, 1, 1, 1), Method::Rpem, Form::Shift, 1.0, &p0, &vec![0.0; d * p]).unwrap();
    let mut rng = Rng::new(3);
    let mut eps = [0.0; 2];
    let mut w = SpectrumWorkspace::new(2);
    for _ in 0..300 {
        est.update_channels(&[100.0 * rng.normal(), 50.0 * rng.normal()], &[rng.normal(), rng.normal()], &mut eps);
        let (_, _, c) = est.shift_polynomials();
        let mut comp = [0.0; 4];
        block_companion(&c, 2, 1.0, 0.0, &mut comp);
        assert!(spectrum_inside(&comp, 2, Region::Disc(C_STABILITY_RADIUS + 1e-9), &mut w));
    }
    assert!(est.theta().iter().all(|v| v.is_finite()));
    assert!(!est.update_channels(&[f64::NAN, 0.0], &[0.0, 0.0], &mut eps));
    assert!(eps.iter().all(|e| e.is_nan()));
    let e = |r: Result<Estimator>| r.unwrap_err();
    let q = DMatrix::identity(4, 4);
    assert!(matches!(e(Estimator::new(Orders::channels(0, 1, 1, 0), Method::Rls, Form::Shift, 1.0, &q, &[])), Error::InvalidValue(_)));
    assert!(matches!(e(Estimator::new(Orders::channels(2, 1, 1, 0), Method::Rls, Form::Shift, 1.0, &q, &[0.0; 4])), Error::Shape(_)));
    assert!(matches!(e(Estimator::new(Orders::channels(2, 1, 1, 0), Method::Rls, Form::Shift, 1.0, &q, &[f64::NAN; 8])), Error::NonFinite(_)));
    let (a, b, c) = split_theta(est.theta(), Orders::channels(2, 1, 1, 1));
    assert_eq!((a.len(), b.len(), c.len()), (4, 4, 4));
assert_eq!(a[1], est.theta()[1]);
assert_eq!(b[2], est.theta()[d + 2]);
}

/// The offset term for two channels: one constant regressor shared by both outputs,
/// against the textbook RLS on `[φ; 1]`, and the offsets found.
#[test]
fn two_channel_offset_equals_textbook_rls_and_finds_the_offsets() {
    let (p, na, nb) = (2, 1, 1);
    let o = Orders::channels(p, na, nb, 0).with_offset(true);
    let d = o.d();
    assert_eq!((d, o.n_params()), (5, 10));
    let p0 = DMatrix::identity(d, d) * 50.0;
    for form in [Form::Shift, Form::Delta { ts: 0.5 }] {
        let mut est = Estimator::new(o, Method::Rls, form, 1.0, &p0, &vec![0.0; d * p]).unwrap();
        assert_eq!(est.kernel, Kernel::General);
        let (a1, b1, off) = ([-0.6, 0.2, 0.1, -0.4], [1.0, 0.3, -0.2, 0.8], [0.5, -0.3]);
        let mut pm = p0.clone();
        let mut th = DMatrix::<f64>::zeros(d, p);
        let mut rng = Rng::new(4);
        let (mut y1, mut u1) = ([0.0; 2], [0.0; 2]);
        let mut eps = [0.0; 2];
        for _ in 0..4000 {
            let u = [rng.normal(), rng.normal()];
            let mut y = arx2(&a1, &b1, &y1, &u1);
            for (v, o) in y.iter_mut().zip(off) {
                *v = *v + o + 0.05 * rng.normal();
            }
            assert!(est.update_channels(&y, &u1, &mut eps));
            if form == Form::Shift {
                let phi = nalgebra::DVector::from_vec(vec![-y1[0], -y1[1], u1[0], u1[1], 1.0]);
                textbook_rls_step(&mut pm, &mut th, &phi, &y, 1.0);
            }
            y1 = y;
            u1 = u;
        }
        // the delta form carries d_δ = Ts^-na d
        let scale = match form {
            Form::Shift => 1.0,
            Form::Delta { ts } => 1.0 / ts,
        };
        let offsets = est.offsets();
        for i in 0..p {
            assert!((offsets[i] - scale * off[i]).abs() < 0.02 * scale, "{form:?} {offsets:?}");
            if form == Form::Shift {
                for k in 0..d {
                    assert!((est.theta()[i * d + k] - th[(k, i)]).abs() < 1e-9);
                }
            }
        }
        let (a, b, _) = est.shift_polynomials();
        for j in 0..4 {
            assert!((a[j] - a1[j]).abs() < 0.02 && (b[j] - b1[j]).abs() < 0.02, "{form:?} {a:?} {b:?}");
        }
    }
    // RPEM filters the offset's constant by the scalar Ĉ only: one channel only
    let o = Orders::channels(2, 1, 1, 1).with_offset(true);
    let err = Estimator::with_prior(o, Method::Rpem, Form::Shift, 1.0, Prior::Scaled(1.0), None).unwrap_err();
    assert!(matches!(err, Error::InvalidValue(ref m) if m.contains("rpem")), "{err:?}");
    assert!(Estimator::with_prior(o, Method::Rplr, Form::Shift, 1.0, Prior::Scaled(1.0), None).is_ok());
}

/// The Agee–Turner rank-one update and `P h` of the factors against the dense matrices.
#[test]
fn rank_one_update_and_product_of_the_factors_are_the_dense_ones() {
    let mut s = 17u64;
    for d in 1..7 {
        let l = DMatrix::from_fn(d, d, |_, _| lcg(&mut s));
        let p0 = &l * l.transpose() + DMatrix::identity(d, d) * 0.3;
        let (mut u, mut dg) = ud_factor(&p0).unwrap();
        let h: Vec<f64> = (0..d).map(|_| lcg(&mut s)).collect();
        let (mut f, mut a) = (vec![0.0; d], vec![0.0; d]);
        let q = ud::ud_apply(d, &u, &dg, &mut f, &mut a, &h);
        let hv = nalgebra::DVector::from_column_slice(&h);
        let ph = &p0 * &hv;
        assert!((q - hv.dot(&ph)).abs() <= 1e-12 * q.abs().max(1.0));
        for i in 0..d {
            assert!((a[i] - ph[i]).abs() <= 1e-12 * ph.amax().max(1.0));
        }
        let c = 0.7 + lcg(&mut s).abs();
        let want = &p0 + &ph * ph.transpose() * c;
        ud::ud_rank_one(d, &mut u, &mut dg, &mut a, c);
        assert!(dg.iter().all(|v| *v > 0.0));
        let got = ud_matrix(d, &u, &dg);
        assert!((&got - &want).amax() <= 1e-12 * want.amax(), "d = {d}");
    }
}

/// The rank-one update with the extreme `c` and tiny `a` of a regressor fading to zero
/// (`c a aᵀ` of order 1, `c D_j` past the largest float): finite, the dense result.
#[test]
fn rank_one_update_with_a_huge_factor_and_a_tiny_vector_stays_finite() {
    let mut s = 5u64;
    for d in 1..7 {
        let l = DMatrix::from_fn(d, d, |_, _| lcg(&mut s));
        let p0 = &l * l.transpose() + DMatrix::identity(d, d) * 1e6;
        let (mut u, mut dg) = ud_factor(&p0).unwrap();
        let mut a: Vec<f64> = (0..d).map(|_| 1e-152 * lcg(&mut s)).collect();
        let av = nalgebra::DVector::from_column_slice(&a);
        let c = 1e304;
        let want = &p0 + (&av * 1e152) * (&av * 1e152).transpose();
        ud::ud_rank_one(d, &mut u, &mut dg, &mut a, c);
        let got = ud_matrix(d, &u, &dg);
        assert!(got.iter().all(|v| v.is_finite()), "d = {d}");
        assert!((&got - &want).amax() <= 1e-12 * want.amax(), "d = {d}");
    }
}

/// Directional forgetting and covariance resetting: refusals, and the state they keep.
#[test]
fn directional_forgetting_and_resetting_settings() {
    use crate::state::Stateful;
    let p0 = DMatrix::identity(4, 4) * 10.0;
    let new = |lam: f64| Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, lam, &p0, &[0.0; 4]).unwrap();
    assert!(matches!(new(1.0).set_directional_forgetting(true), Err(Error::InvalidValue(_))));
    let mut e = new(0.9);
    e.set_variable_forgetting(2.0).unwrap();
    assert!(matches!(e.set_directional_forgetting(true), Err(Error::InvalidValue(_))));
    let mut e = new(0.9);
    e.set_directional_forgetting(true).unwrap();
    assert!(matches!(e.set_variable_forgetting(2.0), Err(Error::InvalidValue(_))));
    assert!(matches!(e.set_covariance_reset(40.0), Err(Error::InvalidValue(_)))); // tr P0 = 40
    assert!(matches!(e.set_covariance_reset(-1.0), Err(Error::InvalidValue(_))));
    assert!(matches!(e.set_covariance_reset(f64::NAN), Err(Error::NonFinite(_))));
    e.set_covariance_reset(39.0).unwrap();
    let mut s = 3u64;
    let (mut y, mut u) = (0.0, 0.0);
    for _ in 0..50 {
        y = 0.7 * y + u + 0.1 * lcg(&mut s);
        e.update(y, u);
        u = lcg(&mut s);
    }
    assert!(e.n_resets() > 0 && e.directional_forgetting() && e.covariance_reset() == 39.0);
    let mut back = new(0.9);
    back.set_directional_forgetting(true).unwrap();
    back.set_covariance_reset(1.0).unwrap();
    back.set_state(&e.state()).unwrap();
    assert_eq!((back.n_resets(), back.covariance_reset()), (e.n_resets(), 39.0));
    for (y, u) in [(0.3, 0.1), (-0.2, 0.4)] {
        assert_eq!(back.update(y, u).to_bits(), e.update(y, u).to_bits());
    }
}

/// A restored estimator must run the forgetting scheme it carries: a scheme on a compiled
/// kernel, a bad initial trace or an inconsistent scheme is refused.
#[test]
fn a_restored_scheme_must_fit_its_path() {
    use crate::state::Stateful;
    let p0 = DMatrix::identity(4, 4) * 10.0;
    let mut e = Estimator::new(Orders::siso(2, 2, 0), Method::Rls, Form::Shift, 0.9, &p0, &[0.0; 4]).unwrap();
    e.set_directional_forgetting(true).unwrap();
    assert!(e.check_values().is_ok());
    let mut bad = e.clone();
    bad.kernel = Kernel::select(bad.orders);
    assert!(matches!(bad.check_values(), Err(Error::InvalidValue(_))));
    let mut bad = e.clone();
    bad.trace0 = f64::NAN;
    assert!(bad.check_values().is_err());
    let mut bad = e.clone();
    bad.info = 2.0; // variable and directional at once
    assert!(bad.check_values().is_err());
    let mut bad = e.clone();
    bad.reset_below = 50.0; // above tr P0 = 40
    assert!(bad.check_values().is_err());
}
