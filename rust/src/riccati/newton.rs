//! Newton refinement (Hewer 1971 for the DARE, Kleinman 1968 for the CARE) in
//! correction form `X ← X + Δ`: one iteration, [`refine`], with one stopping rule,
//! for the doubling path (the equations of `equation.rs`, corrections from
//! `lyapunov.rs`) and the general path (`general.rs`, Schur-based corrections). The
//! `n = 2` kernel (`small.rs`) writes the same iteration out for its size, with the
//! constants of this file.
//!
//! Newton runs after SDA only when SDA's relative residual is above `4nε`
//! (ill-conditioned data: SDA's roundoff then shows in the residual). It stops
//! when the relative residual is `≤ 4nε` *and* the last correction was
//! `‖Δ‖_F ≤ 1e-8‖X‖_F`, so that the next one would be at roundoff level
//! (quadratic convergence) — a residual that is merely small can hide a
//! relative error of 1e-7 in a weakly damped mode. It also stops on
//! stagnation (the residual no longer halves although the last correction
//! was small: roundoff floor) and after a budget of steps (12 from a warm
//! start), and returns the latest iterate unless its residual clearly grew.
//! A result with relative residual above `1e-8` is an error
//! ([`crate::Error::NotConverged`]).
//!
//! Where the two paths differ, the difference is a field of their [`NewtonRule`]
//! ([`DOUBLING`], [`GENERAL`]): the budget of steps, the size of correction from which
//! stagnation counts, which iterate is kept, whether an unsettled iterate may be
//! returned, and what an iterate with an unstable closed loop means.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::certificate::stable_closed_form;
use super::equation::{Equation, Eval};
use super::linalg::symmetrize;
use super::Square;

/// Newton stops at relative residual `4 n ε`: near the roundoff floor of
/// the residual evaluation, so that one more step is taken when SDA's
/// answer is merely "small" (ill-conditioned problems, where a residual of
/// 1e-14 can hide a relative error of 1e-7 in a weakly damped mode).
#[inline(always)]
pub(super) const fn tol(n: usize) -> f64 {
    4.0 * n as f64 * f64::EPSILON
}
/// Relative size `‖Δ‖_F/‖X‖_F` of the last Newton correction below which the
/// next one is at roundoff level (quadratic convergence).
pub(super) const STEP_TOL: f64 = 1e-8;
/// Stagnation: the residual is above this fraction of the kept iterate's (it no
/// longer halves).
pub(super) const STALL_RATIO: f64 = 0.5;
/// Most Newton steps from a warm start.
pub(super) const MAX_WARM: usize = 12;
/// A result is accepted at relative residual at most `ACCEPT`.
pub(super) const ACCEPT: f64 = 1e-8;

/// Which iterate Newton keeps as its answer.
#[derive(Clone, Copy)]
pub(super) enum Keep {
    /// The latest one; at the stop the latest replaces the previous one unless its
    /// residual is above `at_stop` times the previous one's.
    Latest { at_stop: f64 },
    /// The one of smallest residual.
    Smallest,
}

/// The parts of the stopping rule in which the paths differ.
#[derive(Clone, Copy)]
pub(super) struct NewtonRule {
    /// Most Newton steps from a cold start (SDA or another start).
    pub max_cold: usize,
    /// Stagnation counts only once the last correction was `‖Δ‖_F ≤ stall_step ‖X‖_F`:
    /// far from the solution Kleinman/Hewer iterates roughly halve the error per step
    /// while the relative residual stays flat (or grows for a step or two).
    pub stall_step: f64,
    /// The iterate kept (and the reference of the stagnation test).
    pub keep: Keep,
    /// When Newton stops on its budget or breaks off, it returns an iterate only if
    /// the last correction was `‖Δ‖_F ≤ settled ‖X‖_F` (or it is the start itself): a
    /// linearly converging iteration is not a solution. `INFINITY`: no such condition.
    pub settled: f64,
    /// An iterate whose closed loop is proved unstable fails the refinement (`true`),
    /// or ends it with the kept iterate (`false`; at the start it fails either way).
    pub unstable_fails: bool,
}

/// The doubling path (`solve.rs`): the closed loop is certified at the start (by SDA,
/// in closed form, or by Smith doubling of the first correction) and for `n ≤ 3` at
/// every iterate.
pub(super) const DOUBLING: NewtonRule = NewtonRule {
    max_cold: 50,
    stall_step: 1e-3,
    keep: Keep::Latest { at_stop: 4.0 },
    settled: f64::INFINITY,
    unstable_fails: false,
};

/// The general path (`general.rs`): every iterate certified from its real Schur form,
/// from starts that may be far from the solution (the matrix sign function, shifted
/// data). An iterate is returned only once Newton has settled: a linearly converging
/// iteration (a closed-loop eigenvalue drifting to the boundary, a double Hamiltonian
/// eigenvalue) is not a solution.
pub(super) const GENERAL: NewtonRule = NewtonRule {
    max_cold: 60,
    stall_step: 1e-7,
    keep: Keep::Smallest,
    settled: 1e-6,
    unstable_fails: true,
};

/// Why Newton returned no iterate.
pub(super) enum NewtonFail {
    /// The starting point does not stabilise the closed loop (or the iteration led
    /// nowhere from it).
    NotStabilising,
    /// Newton did not reach an acceptable residual (the one it reached).
    NotConverged(f64),
}

/// What [`refine`] needs from an equation.
pub(super) trait Iteration<D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    /// The stopping rule's values for this path.
    const RULE: NewtonRule;
    /// The evaluation at an iterate (residual, closed loop, ...).
    type Eval;
    /// The evaluation at `x`; `None` if a needed factorisation fails.
    fn eval(&self, x: &OMatrix<f64, D, D>) -> Option<Self::Eval>;
    /// The relative residual of an evaluation.
    fn rel(ev: &Self::Eval) -> f64;
    /// The closed loop at the iterate: proved stable, proved unstable, or not known
    /// from the evaluation alone (`None`).
    fn certificate(&self, ev: &Self::Eval) -> Option<bool>;
    /// The Newton correction `Δ`; with `prove` one that also proves the closed loop
    /// stable (`None` if it cannot).
    fn correction(&self, ev: Self::Eval, prove: bool) -> Option<OMatrix<f64, D, D>>;
    /// `‖Δ‖_F/‖X‖_F` of a correction, and whether Newton may go on with it.
    fn step_size(delta: &OMatrix<f64, D, D>, x: &OMatrix<f64, D, D>) -> (f64, bool);
}

/// The doubling path's DARE / CARE: closed-form certificates for `n ≤ 3`.
impl<D: Dim, E: Equation<D>> Iteration<D> for E
where
    DefaultAllocator: Allocator<D, D>,
{
    const RULE: NewtonRule = DOUBLING;
    type Eval = Eval<D>;
    #[inline(always)]
    fn eval(&self, x: &OMatrix<f64, D, D>) -> Option<Eval<D>> {
        Equation::eval(self, x)
    }
    #[inline(always)]
    fn rel(ev: &Eval<D>) -> f64 {
        ev.rel
    }
    #[inline(always)]
    fn certificate(&self, ev: &Eval<D>) -> Option<bool> {
        stable_closed_form(&ev.ac, E::DISCRETE)
    }
    #[inline(always)]
    fn correction(&self, ev: Eval<D>, prove: bool) -> Option<OMatrix<f64, D, D>> {
        Equation::correction(self, ev, prove)
    }
    #[inline(always)]
    fn step_size(delta: &OMatrix<f64, D, D>, x: &OMatrix<f64, D, D>) -> (f64, bool) {
        let xn = x.norm();
        (if xn > 0.0 { delta.norm() / xn } else { f64::INFINITY }, true)
    }
}

/// Newton refinement in correction form from `x`, at most `max_steps` steps. Returns
/// (X, rel, steps).
///
/// `certified`: `x` is already known to be stabilising (SDA converged with
/// `A_k → 0`). Otherwise stability of the start is proved: by the certificate of the
/// evaluation (closed form for `n ≤ 3`, the Schur form on the general path), else by
/// the first correction (Smith doubling). Where there is no certificate per iterate
/// (`n ≥ 4` on the doubling path), later iterates rely on Newton's monotone
/// convergence from a stabilising start (Hewer 1971, Kleinman 1968).
pub(super) fn refine<D: Dim, P: Iteration<D>>(
    p: &P,
    mut x: OMatrix<f64, D, D>,
    max_steps: usize,
    certified: bool,
) -> std::result::Result<(Square<D>, f64, usize), NewtonFail>
where
    DefaultAllocator: Allocator<D, D>,
{
    let rule = P::RULE;
    let tol = tol(x.nrows());
    let mut best: Option<(OMatrix<f64, D, D>, f64, usize)> = None;
    let mut last_step = f64::INFINITY; // ‖Δ‖_F/‖X‖_F of the last correction
    for step in 0..=max_steps {
        let Some(ev) = p.eval(&x) else { break };
        let rel = P::rel(&ev);
        if !rel.is_finite() {
            break;
        }
        let closed = p.certificate(&ev);
        if closed == Some(false) {
            if rule.unstable_fails {
                return Err(NewtonFail::NotStabilising);
            }
            break; // at the start: no iterate kept, so not stabilising
        }
        // Stagnation only counts once Newton is in its local (quadratic) regime
        // (`NewtonRule::stall_step`).
        let stagnating = last_step <= rule.stall_step && matches!(&best, Some((_, b, _)) if rel > STALL_RATIO * *b);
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
            let replace = match rule.keep {
                Keep::Latest { at_stop } => best.as_ref().is_none_or(|(_, b, _)| rel <= at_stop * *b),
                Keep::Smallest => best.as_ref().is_none_or(|(_, b, _)| rel <= *b),
            };
            if replace {
                best = Some((x, rel, step));
            }
            if !(converged || stagnating) && last_step > rule.settled {
                best = None;
            }
            break;
        }
        let Some(delta) = p.correction(ev, !proven) else { break };
        // x is now proven stabilising
        if converged || step == max_steps {
            best = Some((x, rel, step));
            break;
        }
        let replace = match rule.keep {
            Keep::Latest { .. } => true,
            Keep::Smallest => best.as_ref().is_none_or(|(_, b, _)| rel <= *b),
        };
        if replace {
            best = Some((x.clone(), rel, step));
        }
        let (size, go_on) = P::step_size(&delta, &x);
        last_step = size;
        if !go_on {
            break;
        }
        x += delta;
        symmetrize(&mut x);
    }
    if last_step > rule.settled && !matches!(&best, Some((_, _, 0))) {
        // broke off (a singular solve, overflow) or ran out of steps before settling:
        // this start leads nowhere (not a stall at a high residual)
        return Err(NewtonFail::NotStabilising);
    }
    match best {
        Some((x, rel, s)) if rel <= ACCEPT => Ok((x, rel, s)),
        Some((_, rel, _)) => Err(NewtonFail::NotConverged(rel)),
        None => Err(NewtonFail::NotStabilising),
    }
}
