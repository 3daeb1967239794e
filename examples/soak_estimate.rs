//! Soak: 10⁸ RLS updates with λ = 0.95 on a weakly exciting input (a single
//! sinusoid, not persistently exciting of order 4, then long stretches of zero
//! input), checking that P = U D Uᵀ stays positive definite and bounded.
//!
//! Run: `cargo run --release --example soak_estimate [n_updates]`

use std::time::Instant;

use lqgltr::estimate::{Estimator, Form, Method, Orders};
use nalgebra::DMatrix;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
}

fn run(form: Form, n: u64) {
    let p0 = DMatrix::identity(4, 4) * 100.0;
    let mut est = Estimator::new(Orders::siso(2, 2, 0), Method::Rls, form, 0.95, &p0, &[0.0; 4]).expect("valid");
    let mut seed = 12345u64;
    let (mut y1, mut y2, mut u1, mut u2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut min_eig = f64::INFINITY;
    let mut max_cond: f64 = 0.0;
    let mut min_d = f64::INFINITY;
    let checkpoints = 20u64;
    let t0 = Instant::now();
    let mut chunk_time = 0.0;
    for c in 0..checkpoints {
        let tc = Instant::now();
        for t in (c * n / checkpoints)..((c + 1) * n / checkpoints) {
            // weak excitation: a pure sinusoid for 2^20 samples, then 2^20 samples of zero input
            let u = if (t >> 20) & 1 == 0 { (0.05 * (t as f64)).sin() } else { 0.0 };
            let y = 1.5 * y1 - 0.7 * y2 + u1 + 0.5 * u2 + 1e-3 * lcg(&mut seed);
            est.update(y, u1);
            y2 = y1;
            y1 = y;
            u2 = u1;
            u1 = u;
        }
        chunk_time += tc.elapsed().as_secs_f64();
        let p = est.p();
        let sym = (&p - p.transpose()).amax();
        let ev = p.clone().symmetric_eigen().eigenvalues;
        let (lo, hi) = (ev.min(), ev.max());
        min_eig = min_eig.min(lo);
        max_cond = max_cond.max(hi / lo);
        let dmin = est.d_factor().iter().cloned().fold(f64::INFINITY, f64::min);
        min_d = min_d.min(dmin);
        println!(
            "{:?} t={:>10}: eig(P) in [{:.3e}, {:.3e}], cond {:.3e}, tr {:.3e}, min D {:.3e}, asym {:.1e}, theta {:?}",
            form,
            (c + 1) * n / checkpoints,
            lo,
            hi,
            hi / lo,
            p.trace(),
            dmin,
            sym,
            est.theta().iter().map(|x| (x * 1e4).round() / 1e4).collect::<Vec<_>>()
        );
    }
    let _ = u2;
    println!(
        "{:?}: {} updates in {:.2} s ({:.1} ns/update incl. simulation); min eig {:.3e}, max cond {:.3e}, min D {:.3e}, skipped {}, max_trace {:.3e}",
        form,
        n,
        t0.elapsed().as_secs_f64(),
        chunk_time / n as f64 * 1e9,
        min_eig,
        max_cond,
        min_d,
        est.n_skipped(),
        est.max_trace()
    );
}

fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(100_000_000);
    run(Form::Shift, n);
    run(Form::Delta { ts: 0.05 }, n);
}
