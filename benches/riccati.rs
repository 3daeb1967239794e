//! DARE / CARE timings: fixed-size (allocation-free) and dynamic paths,
//! n = 2, 4, 8, cold and warm. Warm = warm start from the solution of the
//! same problem with A perturbed by 0.1 % (what the adaptive loop sees).
//! `dyn` = the public `DMatrix` API (dispatches n ≤ 4, m = 1 to fixed size);
//! `heap` = the `DMatrix` code path itself (`dare_dyn` / `care_dyn`).
//!
//! cargo bench --bench riccati -- --warm-up-time 1 --measurement-time 3

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lqgltr::riccati::{care, care_dyn, care_fixed, care_warm, dare, dare_dyn, dare_fixed, dare_warm};
use nalgebra::{DMatrix, SMatrix};

/// Deterministic test problem: companion-like A (some unstable modes), B with M inputs.
fn problem<const N: usize, const M: usize>(
    continuous: bool,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, M>, SMatrix<f64, N, N>, SMatrix<f64, M, M>) {
    let mut s = 0x1234_5678_u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let a = SMatrix::<f64, N, N>::from_fn(|i, j| {
        let base = if i == j { if continuous { 0.3 } else { 1.05 } } else { 0.0 };
        base + 0.4 * rnd()
    });
    let b = SMatrix::<f64, N, M>::from_fn(|_, _| rnd());
    let q = SMatrix::<f64, N, N>::identity();
    let r = SMatrix::<f64, M, M>::identity() * 0.1;
    (a, b, q, r)
}

fn dynm<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

macro_rules! bench_n {
    ($c:expr, $n:literal) => {{
        for (name, cont) in [("dare", false), ("care", true)] {
            let (a, b, q, r) = problem::<$n, 1>(cont);
            let a2 = a * 1.001;
            let solve = |a: &SMatrix<f64, $n, $n>, x0: Option<&SMatrix<f64, $n, $n>>| {
                if cont { care_fixed(a, &b, &q, &r, x0) } else { dare_fixed(a, &b, &q, &r, x0) }
            };
            let (x0, _, _) = solve(&a, None).expect("test problem solvable");
            $c.bench_function(&format!("{name}_fixed_n{}_cold", $n), |bch| {
                bch.iter(|| solve(black_box(&a2), None).unwrap())
            });
            $c.bench_function(&format!("{name}_fixed_n{}_warm", $n), |bch| {
                bch.iter(|| solve(black_box(&a2), Some(black_box(&x0))).unwrap())
            });
            let (da, da2, db, dq, dr, dx0) = (dynm(&a), dynm(&a2), dynm(&b), dynm(&q), dynm(&r), dynm(&x0));
            let _ = da;
            $c.bench_function(&format!("{name}_heap_n{}_cold", $n), |bch| {
                bch.iter(|| {
                    if cont { care_dyn(black_box(&da2), &db, &dq, &dr, None) } else { dare_dyn(black_box(&da2), &db, &dq, &dr, None) }
                        .unwrap()
                })
            });
            $c.bench_function(&format!("{name}_heap_n{}_warm", $n), |bch| {
                bch.iter(|| {
                    if cont { care_dyn(black_box(&da2), &db, &dq, &dr, Some(&dx0)) } else { dare_dyn(black_box(&da2), &db, &dq, &dr, Some(&dx0)) }
                        .unwrap()
                })
            });
            $c.bench_function(&format!("{name}_dyn_n{}_cold", $n), |bch| {
                bch.iter(|| {
                    if cont { care(black_box(&da2), &db, &dq, &dr) } else { dare(black_box(&da2), &db, &dq, &dr) }
                        .unwrap()
                })
            });
            $c.bench_function(&format!("{name}_dyn_n{}_warm", $n), |bch| {
                bch.iter(|| {
                    if cont {
                        care_warm(black_box(&da2), &db, &dq, &dr, &dx0)
                    } else {
                        dare_warm(black_box(&da2), &db, &dq, &dr, &dx0)
                    }
                    .unwrap()
                })
            });
        }
    }};
}

fn benches(c: &mut Criterion) {
    bench_n!(c, 2);
    bench_n!(c, 4);
    bench_n!(c, 8);
}

criterion_group!(riccati_benches, benches);
criterion_main!(riccati_benches);
