//! Newton refinement (Hewer 1971 for the DARE, Kleinman 1968 for the CARE) in
//! correction form `X ← X + Δ` (the equations in `equation.rs`, the correction's
//! linear equation in `lyapunov.rs`).
//!
//! Newton runs after SDA only when SDA's relative residual is above `4nε`
//! (ill-conditioned data: SDA's roundoff then shows in the residual). It stops
//! when the relative residual is `≤ 4nε` *and* the last correction was
//! `‖Δ‖_F ≤ 1e-8‖X‖_F`, so that the next one would be at roundoff level
//! (quadratic convergence) — a residual that is merely small can hide a
//! relative error of 1e-7 in a weakly damped mode. It also stops on
//! stagnation (the residual no longer halves although the last correction
//! was below `1e-3‖X‖_F`: roundoff floor), after 50 steps (12 from a warm
//! start), and returns the latest iterate unless its residual clearly grew.
//! A result with relative residual above `1e-8` is an error
//! ([`crate::Error::NotConverged`]).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::certificate::stable_closed_form;
use super::equation::Equation;
use super::linalg::symmetrize;

/// Newton stops at relative residual `4 n ε`: near the roundoff floor of
/// the residual evaluation, so that one more step is taken when SDA's
/// answer is merely "small" (ill-conditioned problems, where a residual of
/// 1e-14 can hide a relative error of 1e-7 in a weakly damped mode).
#[inline(always)]
fn newton_tol(n: usize) -> f64 {
    4.0 * n as f64 * f64::EPSILON
}
/// Relative size `‖Δ‖_F/‖X‖_F` of the last Newton correction below which the
/// next one is at roundoff level (quadratic convergence).
const STEP_TOL: f64 = 1e-8;
pub(super) const NEWTON_MAX_WARM: usize = 12;
pub(super) const NEWTON_MAX: usize = 50;
pub(super) const ACCEPT: f64 = 1e-8;

pub(super) enum NewtonFail {
    /// The starting point does not stabilise the closed loop.
    NotStabilising,
    /// Newton did not reach an acceptable residual.
    NotConverged(f64),
}

/// Newton refinement in correction form from `x`. Returns (X, rel, steps).
///
/// `certified`: `x` is already known to be stabilising (SDA converged with
/// `A_k → 0`). Otherwise stability of the start is proved: in closed form for
/// `n ≤ 3`, by Smith doubling of the first correction for larger `n`. For
/// `n ≤ 3` every iterate's closed loop is checked in closed form (cheap); for
/// larger `n` later iterates rely on Newton's monotone convergence from a
/// stabilising start (Hewer 1971, Kleinman 1968).
pub(super) fn newton<D: Dim, E: Equation<D>>(
    eq: &E,
    mut x: OMatrix<f64, D, D>,
    max_steps: usize,
    certified: bool,
) -> std::result::Result<(OMatrix<f64, D, D>, f64, usize), NewtonFail>
where
    DefaultAllocator: Allocator<D, D>,
{
    let tol = newton_tol(x.nrows());
    let mut best: Option<(OMatrix<f64, D, D>, f64, usize)> = None;
    let mut last_step = f64::INFINITY; // ‖Δ‖_F/‖X‖_F of the last correction
    for step in 0..=max_steps {
        let Some(ev) = eq.eval(&x) else { break };
        let rel = ev.rel;
        if !rel.is_finite() {
            break;
        }
        let closed = stable_closed_form(&ev.ac, E::DISCRETE);
        if closed == Some(false) {
            if step == 0 {
                return Err(NewtonFail::NotStabilising);
            }
            break;
        }
        // Stagnation only counts once Newton is in its local (quadratic)
        // regime: far from the solution Kleinman/Hewer iterates roughly halve
        // the error per step while the *relative* residual stays flat.
        let stagnating = last_step <= 1e-3 && matches!(&best, Some((_, b, _)) if rel > 0.5 * *b);
        let proven = certified || step > 0 || closed == Some(true);
        // Converged: residual at roundoff level and (after a Newton step) the
        // last correction small enough that the quadratic error term is below
        // roundoff. The second condition matters when a mode is weakly damped:
        // the Frobenius residual is then dominated by noise in the large
        // entries while the small ones still move.
        let converged = rel <= tol && (step == 0 || last_step <= STEP_TOL);
        if proven && (converged || stagnating || step == max_steps) {
            // the latest iterate is Newton's best estimate unless its residual
            // clearly grew
            if best.as_ref().is_none_or(|(_, b, _)| rel <= 4.0 * *b) {
                best = Some((x, rel, step));
            }
            break;
        }
        let Some(delta) = eq.correction(ev, !proven) else {
            if step == 0 {
                return Err(NewtonFail::NotStabilising);
            }
            break;
        };
        // x is now proven stabilising; keep the best such iterate
        if converged || step == max_steps {
            best = Some((x, rel, step));
            break;
        }
        best = Some((x.clone(), rel, step));
        let xn = x.norm();
        last_step = if xn > 0.0 { delta.norm() / xn } else { f64::INFINITY };
        x += delta;
        symmetrize(&mut x);
    }
    match best {
        Some((x, rel, s)) if rel <= ACCEPT => Ok((x, rel, s)),
        Some((_, rel, _)) => Err(NewtonFail::NotConverged(rel)),
        None => Err(NewtonFail::NotStabilising),
    }
}

