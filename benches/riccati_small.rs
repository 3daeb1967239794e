//! The n = 2, m = 1 warm Riccati kernel (`lqgltr::riccati::small`) against the generic
//! fixed-size solver (`riccati::dare` / `care` on `SMatrix`), in one criterion run:
//!
//! - `*_warm`: the problem of `benches/riccati.rs` (A with diagonal 1.05 / 0.3 ± 0.2,
//!   Q = I, R = 0.1), solved for A·1.001 from the solution for A;
//! - `lq_design_step`: what the adaptive loop's LQ design (shift, ρ = 0.01) does per
//!   sample — the companion model of a slowly moving 2nd-order estimate, its DARE
//!   warm-started from the previous sample's solution, and the gain row
//!   `L = -(ρ + gᵀXg)⁻¹ gᵀX`.
//!
//! cargo bench --bench riccati_small -- --warm-up-time 1 --measurement-time 3

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lqgltr::riccati::{care, dare};
use lqgltr::riccati::small::{care2_warm, dare2_warm, Sym2};
use nalgebra::{Matrix1, Matrix2, Vector2};

fn problem(continuous: bool) -> ([[f64; 2]; 2], [f64; 2]) {
    let mut s = 0x1234_5678_u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    // the same draws, in the same (column-major) order, as benches/riccati.rs
    let mut a = [[0.0; 2]; 2];
    for j in 0..2 {
        for (i, row) in a.iter_mut().enumerate() {
            let base = if i == j { if continuous { 0.3 } else { 1.05 } } else { 0.0 };
            row[j] = base + 0.4 * rnd();
        }
    }
    let b = [rnd(), rnd()];
    (a, b)
}

fn na(a: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1])
}

fn sym(x: &Matrix2<f64>) -> Sym2 {
    [x[(0, 0)], x[(0, 1)], x[(1, 1)]]
}

fn warm(c: &mut Criterion) {
    let q = [1.0, 0.0, 1.0];
    let r = 0.1;
    for (name, cont) in [("dare", false), ("care", true)] {
        let (a, b) = problem(cont);
        let a2 = a.map(|row| row.map(|v| v * 1.001));
        let (am, am2, bm, qm, rm) = (na(&a), na(&a2), Vector2::new(b[0], b[1]), Matrix2::identity(), Matrix1::new(r));
        let solve = |a: &Matrix2<f64>, x0: Option<&Matrix2<f64>>| if cont { care(a, &bm, &qm, &rm, x0) } else { dare(a, &bm, &qm, &rm, x0) };
        let x0 = solve(&am, None).unwrap().x;
        let x0s = sym(&x0);
        let kernel = |a: &[[f64; 2]; 2], x0: &Sym2| if cont { care2_warm(a, &b, &q, r, x0) } else { dare2_warm(a, &b, &q, r, x0) };
        let (xk, steps) = kernel(&a2, &x0s).expect("warm start stabilising");
        let xg = sym(&solve(&am2, None).unwrap().x);
        let d = ((xk[0] - xg[0]).powi(2) + 2.0 * (xk[1] - xg[1]).powi(2) + (xk[2] - xg[2]).powi(2)).sqrt();
        eprintln!("{name}: kernel {steps} corrections, |X_kernel - X_generic| = {d:.1e}");
        c.bench_function(&format!("{name}_n2_warm_generic"), |bch| bch.iter(|| solve(black_box(&am2), Some(black_box(&x0))).unwrap()));
        c.bench_function(&format!("{name}_n2_warm_kernel"), |bch| bch.iter(|| kernel(black_box(&a2), black_box(&x0s)).unwrap()));
    }
}

/// A 2nd-order shift model moving by ~0.1 % per sample around the paper's plant model.
fn models() -> Vec<([f64; 2], [f64; 2])> {
    (0..256)
        .map(|k| {
            let s = 1.0 + 1e-3 * (k as f64 * 0.37).sin();
            ([1.5 * s, -0.56 * s], [0.098 * s, 0.07])
        })
        .collect()
}

fn lq_design_step(c: &mut Criterion) {
    let rho = 0.01;
    let ms = models();
    let q = [1.0, 0.0, 0.0];
    c.bench_function("lq_design_step_generic", |bch| {
        let mut x: Option<Matrix2<f64>> = None;
        let mut k = 0;
        bch.iter(|| {
            let (fcol, g) = &ms[k % ms.len()];
            k += 1;
            let f = Matrix2::new(fcol[0], 1.0, fcol[1], 0.0);
            let gm = Vector2::new(g[0], g[1]);
            let qm = Matrix2::new(1.0, 0.0, 0.0, 0.0);
            let sol = dare(&f, &gm, &qm, &Matrix1::new(rho), x.as_ref()).unwrap().x;
            let xg = sol * gm;
            let den = rho + gm.dot(&xg);
            x = Some(sol);
            black_box([-xg[0] / den, -xg[1] / den])
        })
    });
    c.bench_function("lq_design_step_kernel", |bch| {
        let mut x: Option<Sym2> = None;
        let mut k = 0;
        bch.iter(|| {
            let (fcol, g) = &ms[k % ms.len()];
            k += 1;
            let f = [[fcol[0], 1.0], [fcol[1], 0.0]];
            let sol = lqgltr::riccati::small::dare2(&f, g, &q, rho, x.as_ref()).unwrap();
            let xg = [sol[0] * g[0] + sol[1] * g[1], sol[1] * g[0] + sol[2] * g[1]];
            let den = rho + g[0] * xg[0] + g[1] * xg[1];
            x = Some(sol);
            black_box([-xg[0] / den, -xg[1] / den])
        })
    });
}

criterion_group!(small, warm, lq_design_step);
criterion_main!(small);
