//! Warm-started DARE / CARE for `n = 2`, `m = 1` in closed form: the per-sample
//! Riccati solve of the adaptive loop's LQ design (2nd-order model, one input).
//!
//! Same equations, same Newton iterations and the same stability certificates as the
//! doubling path of [`crate::riccati`] (`equation.rs`, `newton.rs`, `certificate.rs`),
//! written out for the sizes at hand: `X` symmetric as `[x11, x12, x22]`, `A`
//! row-major, the correction `Δ` from the packed 3×3 Stein / Lyapunov system solved by
//! cofactors, the closed loop certified in closed form at every iterate a correction
//! starts from (Jury for the DARE, Routh–Hurwitz for the CARE). No generic linear
//! algebra and no allocation on this path.
//!
//! - DARE (Hewer 1971): `K = (R + bᵀXb)⁻¹ bᵀXA`, `A_c = A − bK`,
//!   `Res(X) = AᵀXA − X − AᵀXb (R + bᵀXb)⁻¹ bᵀXA + Q`, `Δ = A_cᵀΔA_c + Res(X)`.
//! - CARE (Kleinman 1968): `K = R⁻¹ bᵀX`, `A_c = A − bK`,
//!   `Res(X) = AᵀX + XA − XbR⁻¹bᵀX + Q`, `A_cᵀΔ + ΔA_c + Res(X) = 0`.
//!
//! `X ← X + Δ` until the relative residual (the denominators of `equation.rs`) is
//! `≤ 4nε` after a correction `‖Δ‖_F ≤ 1e-8 ‖X‖_F` (the error is then at roundoff:
//! quadratic convergence), or stagnates at the roundoff floor; at most 12 steps — the
//! stopping rule of `newton.rs` with its constants, compared in squares. Where the loop
//! below differs from `newton::refine` it is the kernel's own rule, kept so that its
//! answers stay what they are: the start is never accepted without a correction, the
//! residual's scale is the sum of the squares of its terms, a correction is measured
//! against the corrected `X`, stagnation compares with the previous iterate, the closed
//! loop is checked before each correction (not at the accepted iterate), and every
//! other exit (lost stability, budget spent, a singular solve) returns `None`. A 0.1 %
//! change of the data takes 3 corrections and 4 evaluations, as on the doubling path.
//!
//! [`dare2_warm`] / [`care2_warm`] return `None` when the start does not stabilise the
//! data, an iterate loses stability or Newton does not settle: the caller then runs
//! the cold solve, as [`dare2`] / [`care2`] do (the cold solve is the generic one).

use nalgebra::{Matrix2, Vector2};

use super::newton;
use crate::riccati;
use crate::Result;

/// A symmetric 2×2 matrix `[x11, x12, x22]`.
pub type Sym2 = [f64; 3];

// The constants of the doubling path's Newton rule (`newton.rs`). The iteration below
// compares squares (no square roots): `‖Δ‖² ≤ STOP²‖X‖²`, `rel² ≤ TOL²`.

/// Most Newton steps from a warm start.
const MAX_STEPS: usize = newton::MAX_WARM;

/// A correction `‖Δ‖_F ≤ STOP ‖X‖_F` followed by a relative residual `≤ TOL` ends the
/// iteration (`TOL = 4nε` with `n = 2`).
const STOP: f64 = newton::STEP_TOL;
const TOL: f64 = newton::tol(2);
/// Stagnation: after a correction `‖Δ‖_F ≤ stall_step ‖X‖_F` the squared residual is
/// above `STALL_RATIO²` times the previous one (`1e-3² = 1e-6`, `0.5² = 0.25`, exact).
const STALL_STEP2: f64 = newton::DOUBLING.stall_step * newton::DOUBLING.stall_step;
const STALL_RATIO2: f64 = newton::STALL_RATIO * newton::STALL_RATIO;
/// Accepted: squared relative residual at most `1e-16`, the kernel's own value: one
/// ulp below `ACCEPT² = 1e-8 · 1e-8`.
const ACCEPT2: f64 = 1e-16;

#[inline(always)]
fn frob2(x: &Sym2) -> f64 {
    x[0] * x[0] + 2.0 * x[1] * x[1] + x[2] * x[2]
}

/// `M d = rhs` for a 3×3 `M` (row-major) by cofactors; `None` if `M` is singular.
#[inline(always)]
fn solve3(m: [[f64; 3]; 3], rhs: [f64; 3]) -> Option<[f64; 3]> {
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    if !(det.abs() > 0.0) || !det.is_finite() {
        return None;
    }
    let c10 = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    let c11 = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    let c12 = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    let c20 = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    let c21 = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    let c22 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let inv = 1.0 / det;
    Some([
        (c00 * rhs[0] + c10 * rhs[1] + c20 * rhs[2]) * inv,
        (c01 * rhs[0] + c11 * rhs[1] + c21 * rhs[2]) * inv,
        (c02 * rhs[0] + c12 * rhs[1] + c22 * rhs[2]) * inv,
    ])
}

/// `ρ(A_c) < 1` for a 2×2 `A_c` (Jury: `|det| < 1`, `|tr| < 1 + det`).
#[inline(always)]
fn schur2(ac: &[[f64; 2]; 2]) -> bool {
    let tr = ac[0][0] + ac[1][1];
    let det = ac[0][0] * ac[1][1] - ac[0][1] * ac[1][0];
    det.abs() < 1.0 && tr.abs() < 1.0 + det
}

/// `A_c` Hurwitz for a 2×2 `A_c` (Routh–Hurwitz: `tr < 0`, `det > 0`).
#[inline(always)]
fn hurwitz2(ac: &[[f64; 2]; 2]) -> bool {
    let tr = ac[0][0] + ac[1][1];
    let det = ac[0][0] * ac[1][1] - ac[0][1] * ac[1][0];
    tr < 0.0 && det > 0.0
}

/// The residual at `X`, the closed loop `A − bK`, and the square of the residual's
/// scale (the relative residual's denominator, its terms added in squares).
type Eval = (Sym2, [[f64; 2]; 2], f64);

/// One DARE evaluation at `X`.
#[inline(always)]
fn dare_eval(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x: &Sym2) -> Eval {
    // XA (2×2) and bᵀX (row)
    let xa = [
        [x[0] * a[0][0] + x[1] * a[1][0], x[0] * a[0][1] + x[1] * a[1][1]],
        [x[1] * a[0][0] + x[2] * a[1][0], x[1] * a[0][1] + x[2] * a[1][1]],
    ];
    let bx = [b[0] * x[0] + b[1] * x[1], b[0] * x[1] + b[1] * x[2]];
    let s = r + bx[0] * b[0] + bx[1] * b[1]; // R + bᵀXb
    let bxa = [b[0] * xa[0][0] + b[1] * xa[1][0], b[0] * xa[0][1] + b[1] * xa[1][1]]; // bᵀXA
    let k = [bxa[0] / s, bxa[1] / s];
    // AᵀXA
    let axa11 = a[0][0] * xa[0][0] + a[1][0] * xa[1][0];
    let axa12 = a[0][0] * xa[0][1] + a[1][0] * xa[1][1];
    let axa22 = a[0][1] * xa[0][1] + a[1][1] * xa[1][1];
    let res = [
        axa11 - x[0] - bxa[0] * k[0] + q[0],
        axa12 - x[1] - bxa[0] * k[1] + q[1],
        axa22 - x[2] - bxa[1] * k[1] + q[2],
    ];
    let ac = [[a[0][0] - b[0] * k[0], a[0][1] - b[0] * k[1]], [a[1][0] - b[1] * k[0], a[1][1] - b[1] * k[1]]];
    // the terms of crate::riccati's denominator ‖Q‖ + ‖AᵀXA‖ + ‖X‖ + ‖AᵀXb(R+bᵀXb)⁻¹bᵀXA‖,
    // as the sum of their squares (no square roots; at most 2× smaller)
    let scale2 = frob2(q) + frob2(&[axa11, axa12, axa22]) + frob2(x) + frob2(&[bxa[0] * k[0], bxa[0] * k[1], bxa[1] * k[1]]);
    (res, ac, scale2)
}

/// One CARE evaluation at `X`.
#[inline(always)]
fn care_eval(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x: &Sym2) -> Eval {
    let xa = [
        [x[0] * a[0][0] + x[1] * a[1][0], x[0] * a[0][1] + x[1] * a[1][1]],
        [x[1] * a[0][0] + x[2] * a[1][0], x[1] * a[0][1] + x[2] * a[1][1]],
    ];
    let w = [b[0] * x[0] + b[1] * x[1], b[0] * x[1] + b[1] * x[2]]; // bᵀX
    let k = [w[0] / r, w[1] / r];
    // AᵀX + XA = XA + (XA)ᵀ
    let res = [
        2.0 * xa[0][0] - w[0] * k[0] + q[0],
        xa[0][1] + xa[1][0] - w[0] * k[1] + q[1],
        2.0 * xa[1][1] - w[1] * k[1] + q[2],
    ];
    let ac = [[a[0][0] - b[0] * k[0], a[0][1] - b[0] * k[1]], [a[1][0] - b[1] * k[0], a[1][1] - b[1] * k[1]]];
    // crate::riccati's denominator ‖Q‖ + 2‖AᵀX‖ + ‖XGX‖ as a sum of squares (‖AᵀX‖ twice)
    let ax2 = xa[0][0] * xa[0][0] + xa[0][1] * xa[0][1] + xa[1][0] * xa[1][0] + xa[1][1] * xa[1][1];
    let scale2 = frob2(q) + 4.0 * ax2 + frob2(&[w[0] * k[0], w[0] * k[1], w[1] * k[1]]);
    (res, ac, scale2)
}

/// `Δ − A_cᵀΔA_c = res` (packed Stein system).
#[inline(always)]
fn stein2(ac: &[[f64; 2]; 2], res: &Sym2) -> Option<Sym2> {
    let (p, q, r, s) = (ac[0][0], ac[0][1], ac[1][0], ac[1][1]);
    let m = [
        [1.0 - p * p, -2.0 * p * r, -r * r],
        [-p * q, 1.0 - (p * s + q * r), -r * s],
        [-q * q, -2.0 * q * s, 1.0 - s * s],
    ];
    solve3(m, *res)
}

/// `A_cᵀΔ + ΔA_c + res = 0` (packed Lyapunov system).
#[inline(always)]
fn lyap2(ac: &[[f64; 2]; 2], res: &Sym2) -> Option<Sym2> {
    let (p, q, r, s) = (ac[0][0], ac[0][1], ac[1][0], ac[1][1]);
    let m = [[2.0 * p, 2.0 * r, 0.0], [q, p + s, r], [0.0, 2.0 * q, 2.0 * s]];
    solve3(m, [-res[0], -res[1], -res[2]])
}

#[inline(always)]
fn newton(
    x0: &Sym2,
    eval: impl Fn(&Sym2) -> Eval,
    stable: impl Fn(&[[f64; 2]; 2]) -> bool,
    correct: impl Fn(&[[f64; 2]; 2], &Sym2) -> Option<Sym2>,
) -> Option<(Sym2, usize)> {
    let mut x = *x0;
    let (mut last_small, mut last_moderate) = (false, false);
    let mut prev_res = f64::INFINITY;
    for step in 0..=MAX_STEPS {
        let (res, ac, scale2) = eval(&x);
        // squared relative residual
        let rel2 = if scale2 > 0.0 { frob2(&res) / scale2 } else { 0.0 };
        if !rel2.is_finite() {
            return None;
        }
        // converged: the residual at roundoff after a correction at roundoff level
        // (quadratic convergence); or stagnated at the roundoff floor
        if (last_small && rel2 <= TOL * TOL) || (last_moderate && rel2 > STALL_RATIO2 * prev_res) {
            return (rel2 <= ACCEPT2).then_some((x, step));
        }
        if step == MAX_STEPS || !stable(&ac) {
            return None;
        }
        let d = correct(&ac, &res)?;
        x = [x[0] + d[0], x[1] + d[1], x[2] + d[2]];
        let (dn, xn) = (frob2(&d), frob2(&x));
        last_small = dn <= STOP * STOP * xn;
        last_moderate = dn <= STALL_STEP2 * xn;
        prev_res = rel2;
    }
    None
}

/// Newton (Hewer) for the DARE `AᵀXA − X − AᵀXb(R + bᵀXb)⁻¹bᵀXA + Q = 0` from `x0`
/// (`A` row-major, `Q` and `X` packed). `Some((X, steps))` with the stabilising
/// solution, `None` when `x0` does not stabilise the data or Newton does not settle
/// (then solve cold).
pub fn dare2_warm(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x0: &Sym2) -> Option<(Sym2, usize)> {
    newton(x0, |x| dare_eval(a, b, q, r, x), schur2, stein2)
}

/// Newton (Kleinman) for the CARE `AᵀX + XA − XbR⁻¹bᵀX + Q = 0` from `x0`, as
/// [`dare2_warm`].
pub fn care2_warm(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x0: &Sym2) -> Option<(Sym2, usize)> {
    newton(x0, |x| care_eval(a, b, q, r, x), hurwitz2, lyap2)
}

fn to_na(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64) -> (Matrix2<f64>, Vector2<f64>, Matrix2<f64>, nalgebra::Matrix1<f64>) {
    (
        Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1]),
        Vector2::new(b[0], b[1]),
        Matrix2::new(q[0], q[1], q[1], q[2]),
        nalgebra::Matrix1::new(r),
    )
}

fn from_na(x: &Matrix2<f64>) -> Sym2 {
    [x[(0, 0)], 0.5 * (x[(0, 1)] + x[(1, 0)]), x[(1, 1)]]
}

/// The DARE for `n = 2`, `m = 1`: [`dare2_warm`] from `x0` when given, else (or when
/// it returns `None`) the cold solve of [`crate::riccati::dare`].
pub fn dare2(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x0: Option<&Sym2>) -> Result<Sym2> {
    if let Some(x) = x0.and_then(|x0| dare2_warm(a, b, q, r, x0)) {
        return Ok(x.0);
    }
    let (am, bm, qm, rm) = to_na(a, b, q, r);
    Ok(from_na(&riccati::dare(&am, &bm, &qm, &rm, None)?.x))
}

/// The CARE for `n = 2`, `m = 1`, as [`dare2`].
pub fn care2(a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x0: Option<&Sym2>) -> Result<Sym2> {
    if let Some(x) = x0.and_then(|x0| care2_warm(a, b, q, r, x0)) {
        return Ok(x.0);
    }
    let (am, bm, qm, rm) = to_na(a, b, q, r);
    Ok(from_na(&riccati::care(&am, &bm, &qm, &rm, None)?.x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn rel(a: &Sym2, b: &Sym2) -> f64 {
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        (frob2(&d) / frob2(b)).sqrt()
    }

    /// A random problem: `A` with entries ~N(0, s²), `b`, `Q = ccᵀ + εI` (PSD, maybe
    /// nearly singular), `R` over four decades.
    fn problem(rng: &mut Rng, s: f64) -> ([[f64; 2]; 2], [f64; 2], Sym2, f64) {
        let a = [[s * rng.normal(), s * rng.normal()], [s * rng.normal(), s * rng.normal()]];
        let b = [rng.normal(), rng.normal()];
        let c = [rng.normal(), rng.normal()];
        let eps = if rng.uniform() < 0.5 { 0.0 } else { rng.uniform() };
        let q = [c[0] * c[0] + eps, c[0] * c[1], c[1] * c[1] + eps];
        let r = 10f64.powf(4.0 * rng.uniform() - 2.0);
        (a, b, q, r)
    }

    fn perturb(rng: &mut Rng, a: &[[f64; 2]; 2], rel: f64) -> [[f64; 2]; 2] {
        let mut p = *a;
        for row in p.iter_mut() {
            for v in row.iter_mut() {
                *v *= 1.0 + rel * rng.normal();
            }
        }
        p
    }

    fn generic(care: bool, a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64) -> Option<Sym2> {
        let (am, bm, qm, rm) = to_na(a, b, q, r);
        let s = if care { riccati::care(&am, &bm, &qm, &rm, None) } else { riccati::dare(&am, &bm, &qm, &rm, None) };
        s.ok().map(|s| from_na(&s.x))
    }

    /// Warm starts from the solution of a problem perturbed by 0.1 %, 1 % and 10 %:
    /// the kernel's solution equals the generic cold solution to 1e-12 relative on
    /// every problem where the generic solver succeeds and the start stabilises.
    #[test]
    fn warm_kernels_equal_the_generic_solvers() {
        let mut rng = Rng::new(2024);
        for care in [false, true] {
            let (mut solved, mut warm_used, mut conditioned, mut worst) = (0, 0, 0, 0.0f64);
            for i in 0..3000 {
                let s = if care { 1.5 } else { [0.5, 1.0, 1.5][i % 3] };
                let (a0, b, q, r) = problem(&mut rng, s);
                let Some(x0) = generic(care, &a0, &b, &q, r) else { continue };
                let a = perturb(&mut rng, &a0, [1e-3, 1e-2, 1e-1][i % 3]);
                let Some(xg) = generic(care, &a, &b, &q, r) else { continue };
                solved += 1;
                let warm = if care { care2_warm(&a, &b, &q, r, &x0) } else { dare2_warm(&a, &b, &q, r, &x0) };
                if let Some((x, _)) = warm {
                    warm_used += 1;
                    let e = rel(&x, &xg);
                    if e > 1e-12 {
                        // an ill-conditioned X: both are solutions to roundoff (the kernel's
                        // residual within 10x the generic one's, or within κ(X)·ε, the
                        // floor a backward-stable solve reaches), the difference within what
                        // the conditioning of X allows
                        let (ro, rg) = (resid(care, &a, &b, &q, r, &x), resid(care, &a, &b, &q, r, &xg));
                        let floor = (10.0 * rg.max(TOL)).max(kappa(&xg) * f64::EPSILON);
                        assert!(ro <= floor && e <= 1e-14 * kappa(&xg), "care={care} problem {i}: rel {e:e}, residuals {ro:e} / {rg:e}, κ(X) {:e}", kappa(&xg));
                        conditioned += 1;
                    }
                    worst = worst.max(e);
                }
                // the combined entry point always gives the solution
                let x = if care { care2(&a, &b, &q, r, Some(&x0)) } else { dare2(&a, &b, &q, r, Some(&x0)) }.unwrap();
                let e = rel(&x, &xg);
                assert!(e < 1e-12 || e <= 1e-14 * kappa(&xg), "care={care} problem {i}: {e:e}");
            }
            eprintln!("care={care}: {solved} problems, warm kernel used on {warm_used}, worst relative difference {worst:e}, {conditioned} above 1e-12 (ill-conditioned X)");
            assert!(conditioned * 100 <= warm_used, "{conditioned} of {warm_used} above 1e-12");
            assert!(solved > 2000 && warm_used as f64 > 0.8 * solved as f64, "{solved} {warm_used}");
        }
    }

    /// `λ_max(X) / λ_min(X)` of a symmetric positive (semi)definite `X`.
    fn kappa(x: &Sym2) -> f64 {
        let (tr, det) = (x[0] + x[2], x[0] * x[2] - x[1] * x[1]);
        let lmax = 0.5 * (tr + ((x[0] - x[2]).powi(2) + 4.0 * x[1] * x[1]).sqrt());
        lmax / (det / lmax).abs()
    }

    fn resid(care: bool, a: &[[f64; 2]; 2], b: &[f64; 2], q: &Sym2, r: f64, x: &Sym2) -> f64 {
        let (res, _, scale2) = if care { care_eval(a, b, q, r, x) } else { dare_eval(a, b, q, r, x) };
        (frob2(&res) / scale2).sqrt()
    }

    /// Closed forms: scalar-like decoupled problems (`A`, `Q` diagonal, `b = e1`) whose
    /// first block is the scalar DARE/CARE and whose second is a Lyapunov/Stein solution.
    #[test]
    fn closed_forms() {
        // DARE, a = diag(2, 0.5), b = e1, q = I, r = 1: x11 = 2 + √5 (x² − 4x − 1 = 0),
        // x22 = 1/(1 − 0.25), x12 = 0
        let x = dare2(&[[2.0, 0.0], [0.0, 0.5]], &[1.0, 0.0], &[1.0, 0.0, 1.0], 1.0, Some(&[4.0, 0.0, 1.3])).unwrap();
        assert!((x[0] - (2.0 + 5f64.sqrt())).abs() < 1e-13 && x[1].abs() < 1e-14 && (x[2] - 4.0 / 3.0).abs() < 1e-14, "{x:?}");
        // CARE, a = diag(1, -2), b = e1, q = I, r = 1: x11 = 1 + √2 (x² − 2x − 1 = 0), x22 = 1/4
        let x = care2(&[[1.0, 0.0], [0.0, -2.0]], &[1.0, 0.0], &[1.0, 0.0, 1.0], 1.0, Some(&[2.5, 0.0, 0.3])).unwrap();
        assert!((x[0] - (1.0 + 2f64.sqrt())).abs() < 1e-13 && x[1].abs() < 1e-14 && (x[2] - 0.25).abs() < 1e-14, "{x:?}");
    }

    /// A start that does not stabilise the data is refused (the caller solves cold).
    #[test]
    fn a_destabilising_start_is_refused() {
        let (a, b, q) = ([[2.0, 1.0], [0.0, 1.5]], [1.0, 1.0], [1.0, 0.0, 1.0]);
        assert!(dare2_warm(&a, &b, &q, 1.0, &[0.0, 0.0, 0.0]).is_none());
        assert!(care2_warm(&a, &b, &q, 1.0, &[0.0, 0.0, 0.0]).is_none());
        let xg = generic(false, &a, &b, &q, 1.0).unwrap();
        assert!(rel(&dare2(&a, &b, &q, 1.0, Some(&[0.0, 0.0, 0.0])).unwrap(), &xg) < 1e-14);
    }
}
