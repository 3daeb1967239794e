//! ns per estimator update: RLS with 4 to 20 parameters (na = nb = d/2), shift and
//! delta form, λ = 0.99 (forgetting and the wind-up bound active) and λ = 1; RPLR and
//! RPEM for ARMAX(2, 2, 1) and ARMAX(4, 4, 4). (The old-vs-new figures in BENCHMARKS.md
//! were measured against a frozen pre-optimisation copy, `benches/estimate_baseline.rs`
//! at commit 770df62, since removed: the copy doubled the estimator's code.)
//!
//! Run: `cargo bench --bench estimate -- --warm-up-time 1 --measurement-time 3`
//! (a filter such as `rls_update_lambda1/shift` selects cases).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lqgltr::estimate::{Estimator, Form, Method, Orders};
use nalgebra::DMatrix;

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

fn run(c: &mut Criterion, group: &str, cases: &[(usize, usize, usize, Method)], lambda: f64) {
    let (y, u) = data();
    let mut g = c.benchmark_group(group);
    for &(na, nb, nc, method) in cases {
        let d = na + nb + nc;
        let p0 = DMatrix::identity(d, d) * 100.0;
        let th0 = vec![0.0; d];
        for (fname, form) in [("shift", Form::Shift), ("delta", Form::Delta { ts: 0.1 })] {
            let mut est = Estimator::new(Orders::siso(na, nb, nc), method, form, lambda, &p0, &th0).expect("valid");
            let mut i = 0usize;
            g.bench_with_input(BenchmarkId::new(fname, d), &d, |b, _| {
                b.iter(|| {
                    i = (i + 1) & (N - 1);
                    black_box(est.update(black_box(y[i]), black_box(u[i.wrapping_sub(1) & (N - 1)])))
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
