//! ns per multivariable adaptive sample (docs/mimo.md): the 2 × 2 quadruple-tank plant
//! (Johansson 2000, minimum-phase point P-, ZOH at Ts = 5 s, `lqgltr.quadtank.arx_plant`)
//! with correlated Gaussian noise, a 2nd-order 2 × 2 ARX model (p = 2, n = 2: 4 states,
//! d = 8 regressors, 16 parameters) estimated by common-regressor RLS, the
//! certainty-equivalence redesign, the filter and control law, and streaming per-channel
//! statistics; and the estimator update alone.
//!
//! Run: `cargo bench --bench mimo -- --warm-up-time 1 --measurement-time 5`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lqgltr::adaptive::{simulate, Config, Formulation, Run};
use lqgltr::estimate::{Estimator, Form, Method, Orders};
use lqgltr::mimo::MimoArmaxPlant;
use nalgebra::DMatrix;

// lqgltr.quadtank.arx_plant("P-", Ts=5.0): A1, A2, B1, B2 (row-major), full precision
const A: [f64; 8] = [-1.7345138936739246, 0.0, 0.0, -1.7926032613260354, 0.7489875169353851, 0.0, 0.0, 0.8008712994753947];
const B: [f64; 8] = [
    0.20004323804532795,
    0.011380753328161531,
    0.006044913620474506,
    0.15276454274127071,
    -0.1622666674209753,
    0.010335507777214929,
    0.005613661177008223,
    -0.129307350205795,
];
// Σe = L Lᵀ
const L: [f64; 4] = [0.1, 0.0, 0.02, 0.08];

const SAMPLES: usize = 20_000;

fn per_sample(c: &mut Criterion) {
    let mut g = c.benchmark_group("mimo_sample_p2_n2");
    g.throughput(Throughput::Elements(SAMPLES as u64));
    for (name, form, rho) in [
        ("shift", Formulation::Shift, 0.0),
        ("delta", Formulation::Delta, 0.0),
        ("shift_lq", Formulation::Shift, 0.01),
        ("continuous", Formulation::Continuous, 1e-2),
    ] {
        let mut base = Config::new(form, 5.0, 2);
        base.rho = rho;
        let cfg = base.with_channels(2);
        let mut seed = 0u64;
        g.bench_function(BenchmarkId::new(name, SAMPLES), |b| {
            b.iter(|| {
                seed += 1;
                let mut p = MimoArmaxPlant::new(2, &A, &B, &[]).unwrap();
                let r = simulate(&mut p, &cfg, &Run::seeded(SAMPLES, seed, &L).window((SAMPLES / 3, SAMPLES)), &mut || Ok(()))
                .unwrap();
                black_box(r.stats.var())
            })
        });
    }
    g.finish();
}

fn estimator(c: &mut Criterion) {
    let mut g = c.benchmark_group("mimo_estimator_p2_n2");
    const N: usize = 4096;
    let mut seed = 1u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    };
    let mut plant = MimoArmaxPlant::new(2, &A, &B, &[]).unwrap();
    use lqgltr::plant::Plant;
    let (mut y, mut u) = (vec![0.0; 2 * N], vec![0.0; 2 * N]);
    for t in 0..N {
        let e = [0.1 * rnd(), 0.1 * rnd()];
        plant.output(&e, &mut y[2 * t..2 * t + 2]);
        u[2 * t] = rnd();
        u[2 * t + 1] = rnd();
        plant.push_input(&u[2 * t..2 * t + 2]);
    }
    g.throughput(Throughput::Elements(N as u64));
    for (name, form) in [("shift", Form::Shift), ("delta", Form::Delta { ts: 5.0 })] {
        g.bench_function(BenchmarkId::new(name, N), |b| {
            let p0 = DMatrix::identity(8, 8) * 100.0;
            b.iter(|| {
                let mut est = Estimator::new(Orders::channels(2, 2, 2, 0), Method::Rls, form, 0.99, &p0, &[0.0; 16]).unwrap();
                let mut eps = [0.0; 2];
                let mut up = [0.0; 2];
                for t in 0..N {
                    est.update_channels(&y[2 * t..2 * t + 2], &up, &mut eps);
                    up.copy_from_slice(&u[2 * t..2 * t + 2]);
                }
                black_box(est.theta()[0])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, per_sample, estimator);
criterion_main!(benches);
