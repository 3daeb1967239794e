//! ns per estimator update: RLS with 4 to 20 parameters (na = nb = d/2), shift and
//! delta form, λ = 0.99 (forgetting and the wind-up bound active) and λ = 1; RPLR and
//! RPEM for ARMAX(2, 2, 1) and ARMAX(4, 4, 4). Each case is timed for the current
//! `lqgltr::estimate` (`new`) and for the frozen pre-optimisation copy in
//! `estimate_baseline.rs` (`old`) in the same run, so that the ratio is not at the
//! mercy of the shared machine's load.
//!
//! Run: `cargo bench --bench estimate -- --warm-up-time 1 --measurement-time 3`
//! (a filter such as `rls_update_lambda1/shift` selects cases).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lqgltr::estimate::{Estimator, Form, Method};
use nalgebra::DMatrix;

#[path = "estimate_baseline.rs"]
mod baseline;

const N: usize = 4096;

fn data() -> (Vec<f64>, Vec<f64>) {
    let mut seed = 1u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    };
    let (mut y, mut u) = (vec![0.0; N], vec![0.0; N]);
    for t in 0..N {
        u[t] = rnd();
        let (y1, y2) = (if t >= 1 { y[t - 1] } else { 0.0 }, if t >= 2 { y[t - 2] } else { 0.0 });
        let (u1, u2) = (if t >= 1 { u[t - 1] } else { 0.0 }, if t >= 2 { u[t - 2] } else { 0.0 });
        y[t] = 1.5 * y1 - 0.7 * y2 + u1 + 0.5 * u2 + 0.1 * rnd();
    }
    (y, u)
}

fn to_old(m: Method) -> baseline::Method {
    match m {
        Method::Rls => baseline::Method::Rls,
        Method::Rplr => baseline::Method::Rplr,
        Method::Rpem => baseline::Method::Rpem,
    }
}

/// The A/B is only meaningful if both compute the same thing: θ and P after two passes
/// over the data must agree to rounding.
fn same_results(est: &mut Estimator, old: &mut baseline::Estimator, y: &[f64], u: &[f64], what: &str) {
    for t in 0..2 * N {
        let (a, b) = (est.update(y[t % N], u[(t + N - 1) % N]), old.update(y[t % N], u[(t + N - 1) % N]));
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{what}: residual {a} vs {b} at t = {t}");
    }
    let scale = old.theta().iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for (a, b) in est.theta().iter().zip(old.theta()) {
        assert!((a - b).abs() <= 1e-12 * scale, "{what}: theta {a} vs {b}");
    }
    let (pa, pb) = (est.p(), old.p());
    assert!((&pa - &pb).amax() <= 1e-12 * pb.amax(), "{what}: P differs by {}", (&pa - &pb).amax());
}

fn run(c: &mut Criterion, group: &str, cases: &[(usize, usize, usize, Method)], lambda: f64) {
    let (y, u) = data();
    let mut g = c.benchmark_group(group);
    for &(na, nb, nc, method) in cases {
        let d = na + nb + nc;
        let p0 = DMatrix::identity(d, d) * 100.0;
        let th0 = vec![0.0; d];
        for (fname, form, old_form) in [
            ("shift", Form::Shift, baseline::Form::Shift),
            ("delta", Form::Delta { ts: 0.1 }, baseline::Form::Delta { ts: 0.1 }),
        ] {
            let mut est = Estimator::new(na, nb, nc, method, form, lambda, &p0, &th0).expect("valid");
            let mut old =
                baseline::Estimator::new(na, nb, nc, to_old(method), old_form, lambda, &p0, &th0).expect("valid");
            same_results(&mut est.clone(), &mut old.clone(), &y, &u, &format!("{group}/{fname}/{d}"));
            let mut i = 0usize;
            g.bench_with_input(BenchmarkId::new(format!("{fname}/new"), d), &d, |b, _| {
                b.iter(|| {
                    i = (i + 1) & (N - 1);
                    black_box(est.update(black_box(y[i]), black_box(u[i.wrapping_sub(1) & (N - 1)])))
                })
            });
            let mut i = 0usize;
            g.bench_with_input(BenchmarkId::new(format!("{fname}/old"), d), &d, |b, _| {
                b.iter(|| {
                    i = (i + 1) & (N - 1);
                    black_box(old.update(black_box(y[i]), black_box(u[i.wrapping_sub(1) & (N - 1)])))
                })
            });
        }
    }
    g.finish();
}

fn rls(c: &mut Criterion) {
    let cases: Vec<_> = [4usize, 8, 12, 16, 20].iter().map(|&d| (d / 2, d / 2, 0, Method::Rls)).collect();
    run(c, "rls_update_lambda0.99", &cases, 0.99);
    run(c, "rls_update_lambda1", &cases, 1.0);
}

fn armax(c: &mut Criterion) {
    run(c, "rplr_update", &[(2, 2, 1, Method::Rplr), (4, 4, 4, Method::Rplr)], 0.99);
    run(c, "rpem_update", &[(2, 2, 1, Method::Rpem), (4, 4, 4, Method::Rpem)], 0.99);
}

criterion_group!(benches, rls, armax);
criterion_main!(benches);
