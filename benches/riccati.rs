//! DARE / CARE timings of `riccati::dare` / `riccati::care` on fixed-size
//! (`SMatrix`, allocation-free) and `DMatrix` data, n = 2, 4, 8, cold and warm.
//! Warm = warm start from the solution of the same problem with A perturbed by
//! 0.1 % (what the adaptive loop sees). `dyn` = `DMatrix` data (n ≤ 4, m = 1 are
//! dispatched to the fixed-size code, so at n = 8 this is the heap code path).
//!
//! cargo bench --bench riccati -- --warm-up-time 1 --measurement-time 3

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lqgltr::riccati::{care, dare};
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
                if cont { care(a, &b, &q, &r, x0) } else { dare(a, &b, &q, &r, x0) }
            };
            let x0 = solve(&a, None).expect("test problem solvable").x;
            $c.bench_function(&format!("{name}_fixed_n{}_cold", $n), |bch| {
                bch.iter(|| solve(black_box(&a2), None).unwrap())
            });
            $c.bench_function(&format!("{name}_fixed_n{}_warm", $n), |bch| {
                bch.iter(|| solve(black_box(&a2), Some(black_box(&x0))).unwrap())
            });
            let (da2, db, dq, dr, dx0) = (dynm(&a2), dynm(&b), dynm(&q), dynm(&r), dynm(&x0));
            let dsolve = |a: &DMatrix<f64>, x0: Option<&DMatrix<f64>>| {
                if cont { care(a, &db, &dq, &dr, x0) } else { dare(a, &db, &dq, &dr, x0) }
            };
            $c.bench_function(&format!("{name}_dyn_n{}_cold", $n), |bch| {
                bch.iter(|| dsolve(black_box(&da2), None).unwrap())
            });
            $c.bench_function(&format!("{name}_dyn_n{}_warm", $n), |bch| {
                bch.iter(|| dsolve(black_box(&da2), Some(black_box(&dx0))).unwrap())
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
