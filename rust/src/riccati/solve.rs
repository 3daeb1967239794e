//! The doubling path (any nalgebra `Dim`, shapes already checked): cold solve by SDA
//! (`doubling.rs`) and Newton (`newton.rs`), warm start, fallback for degenerate data.
//!
//! # Warm start
//!
//! With `X0`, Newton runs from `X0` (at most 12 steps) provided `X0` is
//! stabilising for the new data: proved in closed form for `n ≤ 3`, by Smith
//! doubling of the first correction otherwise. If it is not, or Newton does
//! not converge, the cold solve runs. A 0.1 % change of `A` takes 3 steps.
//!
//! # Fallback for degenerate data
//!
//! `Q = 0` on an unstable mode makes SDA converge to a non-stabilising
//! solution (`H_k` stays 0) or diverge. Then SDA runs on `Q + δI`
//! (`δ = 1e-2‖Q‖_F + 1e-4/‖G‖_F`), whose solution is stabilising for the
//! original data, Newton on the original data finishes, and its closed loop
//! must be proved stable by 53 squarings.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::certificate::proved_stable;
use super::doubling::{cayley, delta_shift, describe, sda};
use super::equation::{Care, Dare, Equation};
use super::input::{check_finite, validate_and_g};
use super::linalg::symmetrize;
use super::newton::{refine, NewtonFail, ACCEPT, DOUBLING, MAX_WARM};
use super::{Data, Kind, RiccatiDims, Solution};
use crate::error::RiccatiFailure;
use crate::{Error, Result};

const SMITH_MAX_FALLBACK: usize = 53;

/// The warm start: Newton from `x0` (symmetrised) with the warm step budget; `None`
/// without `x0` or when Newton does not converge from it (the cold solve follows).
fn warm<D: Dim, E: Equation<D>>(eq: &E, x0: Option<&OMatrix<f64, D, D>>) -> Result<Option<Raw<D>>>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let Some(x0) = x0 else { return Ok(None) };
    check_finite(x0, "x0")?;
    let mut xs = x0.clone();
    symmetrize(&mut xs);
    Ok(refine(eq, xs, MAX_WARM, false).ok())
}

fn solve_cold<D: Dim, E: Equation<D>>(
    eq: &E,
    a0: OMatrix<f64, D, D>,
    g0: OMatrix<f64, D, D>,
    h0: OMatrix<f64, D, D>,
    shifted: impl FnOnce() -> Option<(OMatrix<f64, D, D>, OMatrix<f64, D, D>, OMatrix<f64, D, D>)>,
) -> Result<(OMatrix<f64, D, D>, f64, usize)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let first = match sda(a0, g0, h0) {
        Ok((x, its)) => match refine(eq, x, DOUBLING.max_cold, true) {
            Ok((x, rel, s)) => return Ok((x, rel, its + s)),
            Err(NewtonFail::NotConverged(rel)) => {
                return Err(Error::NotConverged(format!(
                    "Newton refinement stalled at relative residual {rel:.3e} (> {ACCEPT:.0e})"
                )))
            }
            Err(NewtonFail::NotStabilising) => RiccatiFailure::NotStabilising,
        },
        Err(cause) => cause,
    };
    // Fallback: stabilising start from the shifted data Q + δI, Newton on the original.
    if let Some((a1, g1, h1)) = shifted() {
        if let Ok((x, its)) = sda(a1, g1, h1) {
            if let Ok((x, rel, s)) = refine(eq, x, DOUBLING.max_cold, false) {
                if proved_stable(eq, &x, SMITH_MAX_FALLBACK) {
                    return Ok((x, rel, its + s));
                }
            }
        }
    }
    Err(Error::NoStabilizingSolution(first, describe(first).into()))
}

pub(super) type Raw<D> = (OMatrix<f64, D, D>, f64, usize);

/// The doubling path for a DARE or a CARE (any `Dim`, shapes already checked): `Q`, `R`
/// validated, `G = BR⁻¹Bᵀ`, the warm start, else the cold solve — SDA on the data
/// (DARE) or on their Cayley transform (CARE).
pub(super) fn solve_core<D: Dim, M: Dim>(kind: Kind, d: &Data<'_, D, M>) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let Data { a, b, q, r, x0 } = *d;
    let (g, lbt) = validate_and_g(a, b, q, r)?;
    let mut qs = q.clone();
    symmetrize(&mut qs);
    let (x, residual, iterations) = match kind {
        Kind::Dare => {
            let eq = Dare { a, b, q: &qs, r };
            match warm(&eq, x0)? {
                Some(sol) => sol,
                None => solve_cold(&eq, a.clone(), g.clone(), qs.clone(), || Some((a.clone(), g.clone(), delta_shift(&qs, &g))))?,
            }
        }
        Kind::Care => {
            let eq = Care { a, lbt: &lbt, q: &qs };
            match warm(&eq, x0)? {
                Some(sol) => sol,
                None => {
                    let Some((a0, g0, h0)) = cayley(a, &g, &qs) else {
                        let cause = RiccatiFailure::CayleySingular;
                        return Err(Error::NoStabilizingSolution(cause, describe(cause).into()));
                    };
                    solve_cold(&eq, a0, g0, h0, || cayley(a, &g, &delta_shift(&qs, &g)))?
                }
            }
        }
    };
    Ok(Solution { x, residual, iterations })
}
