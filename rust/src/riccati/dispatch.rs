//! Run-time sized data (`DMatrix`): the doubling path on fixed-size copies for small
//! single-input data, the general path (`general.rs`) when the doubling path's answer
//! is not accurate enough or it finds none, and the validation of the general problem.

use nalgebra::{Const, DMatrix, DefaultAllocator, Dim, Dyn, OMatrix, SMatrix, U1};

use super::general;
use super::input::{check_care_r, check_finite, check_shapes, check_symmetric};
use super::linalg::symmetrize;
use super::solve::solve_core;
use super::{Kind, RiccatiDims, Solution};
use crate::{Error, Result};

/// Solve run-time sized data of state dimension `N` (single input) on fixed-size
/// copies: the same arithmetic as the dynamic path, no heap traffic inside the solver.
fn on_fixed<const N: usize, D: Dim, M: Dim>(
    kind: Kind,
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let fa = SMatrix::<f64, N, N>::from_iterator(a.iter().copied());
    let fb = SMatrix::<f64, N, 1>::from_iterator(b.iter().copied());
    let fq = SMatrix::<f64, N, N>::from_iterator(q.iter().copied());
    let fr = SMatrix::<f64, 1, 1>::from_iterator(r.iter().copied());
    let fx0 = x0.map(|x| SMatrix::<f64, N, N>::from_iterator(x.iter().copied()));
    let (x, residual, iterations) = solve_core::<Const<N>, U1>(kind, &fa, &fb, &fq, &fr, fx0.as_ref())?;
    let (d, _) = a.shape_generic();
    Ok(Solution { x: OMatrix::<f64, D, D>::from_iterator_generic(d, d, x.iter().copied()), residual, iterations })
}

/// Run-time sized small single-input data (`n ≤ 4`, `m = 1`) go to the fixed-size code:
/// `Some(result)`; `None` for everything else (always for compile-time sizes).
#[inline]
fn small_dynamic<D: Dim, M: Dim>(
    kind: Kind,
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Option<Result<Solution<D>>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    if D::try_to_usize().is_some() || b.ncols() != 1 {
        return None;
    }
    match a.nrows() {
        1 => Some(on_fixed::<1, D, M>(kind, a, b, q, r, x0)),
        2 => Some(on_fixed::<2, D, M>(kind, a, b, q, r, x0)),
        3 => Some(on_fixed::<3, D, M>(kind, a, b, q, r, x0)),
        4 => Some(on_fixed::<4, D, M>(kind, a, b, q, r, x0)),
        _ => None,
    }
}

/// Relative residual up to which the doubling path's answer for run-time sized data is
/// returned as is; above it the general path refines it (Schur-based Newton).
const FAST_ACCEPT: f64 = 1e-13;

/// Run-time sized data: the doubling path first — the fixed-size code for small
/// single-input data, [`dare_core`](super::solve::dare_core) /
/// [`care_core`](super::solve::care_core) otherwise — whose answer is returned as is
/// when its residual is at most [`FAST_ACCEPT`] (so the loop's designs do not change);
/// otherwise, or when it finds no solution, the general path ([`general`]),
/// warm-started from the doubling answer if there is one.
pub(super) fn on_general<D: Dim, M: Dim>(
    kind: Kind,
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let mut fast_err = None;
    let mut fast_x = None;
    let r_pd = if b.ncols() == 1 { r[(0, 0)] > 0.0 } else { nalgebra::Cholesky::new(r.clone()).is_some() };
    if r_pd {
        let sol = match small_dynamic(kind, a, b, q, r, x0) {
            Some(sol) => sol,
            None => solve_core(kind, a, b, q, r, x0).map(|(x, residual, iterations)| Solution { x, residual, iterations }),
        };
        match sol {
            Ok(s) if s.residual <= FAST_ACCEPT => return Ok(s),
            Ok(s) => fast_x = Some(s.x),
            Err(e @ (Error::NoStabilizingSolution(..) | Error::NotConverged(_))) => fast_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    let dm = |m: &[f64], rows: usize, cols: usize| DMatrix::from_column_slice(rows, cols, m);
    let (n, m) = (a.nrows(), b.ncols());
    let (da, db, dq, dr) = (dm(a.as_slice(), n, n), dm(b.as_slice(), n, m), dm(q.as_slice(), n, n), dm(r.as_slice(), m, m));
    let dx0 = fast_x.as_ref().or(x0).map(|x| dm(x.as_slice(), n, n));
    // when both paths fail, the fast path's diagnosis is the one reported
    let sol = solve_general(kind, &da, &db, &dq, &dr, None, None, dx0.as_ref()).map_err(|e| match (fast_err, e) {
        // an overflow diagnosis of the general path (after its scaling) is the more precise one
        (_, e @ Error::NoStabilizingSolution(cause, _)) if cause.is_overflow() => e,
        (Some(f), _) => f,
        (None, e) => e,
    })?;
    let (d, _) = a.shape_generic();
    Ok(Solution {
        x: OMatrix::<f64, D, D>::from_iterator_generic(d, d, sol.x.iter().copied()),
        residual: sol.residual,
        iterations: sol.iterations,
    })
}

#[allow(clippy::too_many_arguments)]
pub(super) fn solve_general(
    kind: Kind,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    x0: Option<&DMatrix<f64>>,
) -> Result<Solution<Dyn>> {
    check_shapes(a, b, q, r, x0)?;
    let (n, m) = (a.nrows(), b.ncols());
    if let Some(s) = s {
        if s.shape() != (n, m) {
            return Err(Error::Shape(format!("s must have shape ({n}, {m}), got ({}, {})", s.nrows(), s.ncols())));
        }
        check_finite(s, "s")?;
    }
    if let Some(e) = e {
        if e.shape() != (n, n) {
            return Err(Error::Shape(format!("e must have shape ({n}, {n}), got ({}, {})", e.nrows(), e.ncols())));
        }
        check_finite(e, "e")?;
    }
    check_finite(a, "a")?;
    check_finite(b, "b")?;
    check_finite(q, "q")?;
    check_finite(r, "r")?;
    if let Some(x0) = x0 {
        check_finite(x0, "x0")?;
    }
    check_symmetric(q, "q")?;
    check_symmetric(r, "r")?;
    if kind == Kind::Care {
        check_care_r(r)?;
    }
    let mut qs = q.clone();
    symmetrize(&mut qs);
    let mut rs = r.clone();
    symmetrize(&mut rs);
    let p = general::Problem { kind, a, b, q: qs, r: rs, s, e };
    general::solve(&p, x0)
}
