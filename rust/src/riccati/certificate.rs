//! Closed-loop stability certificates of the doubling path: no `X` is returned
//! without one.
//!
//! - SDA converged with `A_k → 0` (`doubling.rs`): the pencil has no eigenvalue on the
//!   unit circle and `H_k` converges to the stabilising solution.
//! - Smith doubling: `‖A_d^{2^k}‖_F < 1` for some `k` implies `ρ(A_d) < 1`
//!   (the Frobenius norm bounds the spectral radius); powers of a matrix with
//!   `ρ ≥ 1` never get below 1 ([`proved_stable`], and the corrections of
//!   `lyapunov.rs`).
//! - `n ≤ 3`: the characteristic polynomial of `A_c`, Jury (Schur–Cohn)
//!   conditions for the DARE, Routh–Hurwitz for the CARE ([`stable_closed_form`]);
//!   checked at every Newton iterate (a few flops).
//! - Newton from a stabilising start stays stabilising (Hewer, Kleinman), so
//!   for `n ≥ 4` only the start needs a certificate.
//!
//! The residual certificate (relative residual at most `1e-8`) is the acceptance rule of
//! `newton.rs`; the general path certifies with the real Schur form (`general.rs`), the
//! `n = 2` kernel with the 2 × 2 cases of the tests here (`small.rs`).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::equation::Equation;

/// Closed-form stability test of `A` for `n ≤ 3` from its characteristic
/// polynomial: Schur–Cohn/Jury (`discrete`) or Routh–Hurwitz. `None` for
/// larger `n`.
pub(super) fn stable_closed_form<D: Dim>(a: &OMatrix<f64, D, D>, discrete: bool) -> Option<bool>
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    let ok = match n {
        1 => {
            let l = a[(0, 0)];
            if discrete { l.abs() < 1.0 } else { l < 0.0 }
        }
        2 => {
            // λ² − tλ + d
            let t = a[(0, 0)] + a[(1, 1)];
            let d = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
            if discrete { d.abs() < 1.0 && t.abs() < 1.0 + d } else { t < 0.0 && d > 0.0 }
        }
        3 => {
            // λ³ + c2λ² + c1λ + c0
            let m = |i: usize, j: usize| a[(i, j)];
            let t = m(0, 0) + m(1, 1) + m(2, 2);
            let minors = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0) + m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0)
                + m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1);
            let det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1))
                - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
                + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
            let (c2, c1, c0) = (-t, minors, -det);
            if discrete {
                // Jury: p(1) > 0, −p(−1) > 0, |c0| < 1, |c0² − 1| > |c0c2 − c1|
                let p1 = 1.0 + c2 + c1 + c0;
                let pm1 = -1.0 + c2 - c1 + c0;
                p1 > 0.0 && -pm1 > 0.0 && c0.abs() < 1.0 && (c0 * c0 - 1.0).abs() > (c0 * c2 - c1).abs()
            } else {
                c2 > 0.0 && c0 > 0.0 && c2 * c1 > c0
            }
        }
        _ => return None,
    };
    Some(ok)
}

/// Stability proof for the closed loop at `x`: `‖A_d^{2^k}‖_F` reaches roundoff
/// level within `max_sq` squarings (see module docs).
pub(super) fn proved_stable<D: Dim, E: Equation<D>>(eq: &E, x: &OMatrix<f64, D, D>, max_sq: usize) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let Some(ev) = eq.eval(x) else { return false };
    let Some(mut ak) = eq.stein_matrix(ev.ac) else { return false };
    for _ in 0..max_sq {
        let na = ak.norm();
        if !na.is_finite() || na > 1e150 {
            return false;
        }
        if na * na <= 0.25 * f64::EPSILON {
            return true;
        }
        ak = &ak * &ak;
    }
    false
}

