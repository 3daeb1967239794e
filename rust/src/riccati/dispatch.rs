//! Run-time sized data (`DMatrix`): the doubling path on fixed-size copies for small
//! single-input data, the general path (`general.rs`) when the doubling path's answer
//! is not accurate enough or it finds none, and the validation of the general problem.

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DefaultAllocator, Dim, Dyn, OMatrix, SMatrix, U1};

use super::general;
use super::input::{check_care_r, check_finite, check_shapes, check_symmetric};
use super::linalg::symmetrize;
use super::solve::solve_core;
use super::{Data, Kind, RiccatiDims, Solution, Square};
use crate::{Error, Result};

/// Solve run-time sized data of state dimension `N` (single input) on fixed-size
/// copies: the same arithmetic as the dynamic path, no heap traffic inside the solver.
fn on_fixed<const N: usize, D: Dim, M: Dim>(kind: Kind, d: &Data<'_, D, M>) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let fa = SMatrix::<f64, N, N>::from_iterator(d.a.iter().copied());
    let fb = SMatrix::<f64, N, 1>::from_iterator(d.b.iter().copied());
    let fq = SMatrix::<f64, N, N>::from_iterator(d.q.iter().copied());
    let fr = SMatrix::<f64, 1, 1>::from_iterator(d.r.iter().copied());
    let fx0 = d.x0.map(|x| SMatrix::<f64, N, N>::from_iterator(x.iter().copied()));
    let sol = solve_core::<Const<N>, U1>(kind, &Data::<Const<N>, U1> { a: &fa, b: &fb, q: &fq, r: &fr, x0: fx0.as_ref() })?;
    Ok(recast(sol, d.a))
}

/// A solution in the dimension type of `like` (same shape, same entries).
fn recast<D: Dim, E: Dim>(sol: Solution<E>, like: &Square<D>) -> Solution<D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<E, E>,
{
    let (d, _) = like.shape_generic();
    Solution {
        x: OMatrix::<f64, D, D>::from_iterator_generic(d, d, sol.x.iter().copied()),
        residual: sol.residual,
        iterations: sol.iterations,
    }
}

/// Relative residual up to which the doubling path's answer for run-time sized data is
/// returned as is; above it the general path refines it (Schur-based Newton).
const FAST_ACCEPT: f64 = 1e-13;

/// Run-time sized data: the doubling path first — the fixed-size code for small
/// single-input data, [`solve_core`] otherwise — whose answer is returned as is
/// when its residual is at most [`FAST_ACCEPT`] (so the loop's designs do not change);
/// otherwise, or when it finds no solution, the general path ([`general`]),
/// warm-started from the doubling answer if there is one.
pub(super) fn on_general<D: Dim, M: Dim>(kind: Kind, d: &Data<'_, D, M>) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let Data { a, b, q, r, x0 } = *d;
    let mut fast_err = None;
    let mut fast_x = None;
    let r_pd = if b.ncols() == 1 { r[(0, 0)] > 0.0 } else { nalgebra::Cholesky::new(r.clone()).is_some() };
    if r_pd {
        // small single-input data on fixed-size copies
        let sol = match (a.nrows(), b.ncols()) {
            (1, 1) => on_fixed::<1, D, M>(kind, d),
            (2, 1) => on_fixed::<2, D, M>(kind, d),
            (3, 1) => on_fixed::<3, D, M>(kind, d),
            (4, 1) => on_fixed::<4, D, M>(kind, d),
            _ => solve_core(kind, d),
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
    let dd = Data::<Dyn, Dyn> { a: &da, b: &db, q: &dq, r: &dr, x0: dx0.as_ref() };
    // when both paths fail, the fast path's diagnosis is the one reported
    let sol = solve_general(kind, &dd, None, None).map_err(|e| match (fast_err, e) {
        // an overflow diagnosis of the general path (after its scaling) is the more precise one
        (_, e @ Error::NoStabilizingSolution(cause, _)) if cause.is_overflow() => e,
        (Some(f), _) => f,
        (None, e) => e,
    })?;
    Ok(recast(sol, a))
}

/// The general path: `S`, `E` and the data validated, `Q`, `R` symmetrised.
pub(super) fn solve_general(
    kind: Kind,
    d: &Data<'_, Dyn, Dyn>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
) -> Result<Solution<Dyn>> {
    check_shapes(d)?;
    let Data { a, b, q, r, x0 } = *d;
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
