//! Input checks of the Riccati data (argument names as in SciPy's
//! `solve_discrete_are` / `solve_continuous_are`) and `G = BR⁻¹Bᵀ`.
//!
//! `R = LLᵀ` (Cholesky), `G = BR⁻¹Bᵀ = (L⁻¹Bᵀ)ᵀ(L⁻¹Bᵀ)`; `L⁻¹Bᵀ` is kept for the
//! CARE's residual (`equation.rs`).

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, OMatrix, SMatrix};

use super::linalg::{all_finite, symmetrize};
use super::{Data, RiccatiDims};
use crate::{Error, Result};
use super::Square;

pub(super) fn check_finite<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>, name: &str) -> Result<()>
where
    DefaultAllocator: Allocator<R, C>,
{
    if all_finite(m) {
        Ok(())
    } else {
        Err(Error::NonFinite(format!("{name} contains NaN or infinity")))
    }
}

pub(super) fn check_symmetric<D: Dim>(m: &OMatrix<f64, D, D>, name: &str) -> Result<()>
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = m.nrows();
    let mut asym = 0.0f64;
    for j in 0..n {
        for i in j + 1..n {
            let d = m[(i, j)] - m[(j, i)];
            asym += 2.0 * d * d;
        }
    }
    if asym > 0.0 && asym.sqrt() > 100.0 * f64::EPSILON * m.norm() {
        return Err(Error::InvalidValue(format!(
            "{name} is not symmetric (‖{name} − {name}ᵀ‖_F = {:.3e}, ‖{name}‖_F = {:.3e})",
            asym.sqrt(),
            m.norm()
        )));
    }
    Ok(())
}

/// Validate `Q`, `R` and form `G = BR⁻¹Bᵀ`.
pub(super) fn validate_and_g<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
) -> Result<(Square<D>, OMatrix<f64, M, D>)>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    check_finite(a, "a")?;
    check_finite(b, "b")?;
    check_finite(q, "q")?;
    check_finite(r, "r")?;
    check_symmetric(q, "q")?;
    check_symmetric(r, "r")?;
    if r.nrows() == 1 {
        let r00 = r[(0, 0)];
        if !(r00 > 0.0) {
            return Err(Error::InvalidValue("r is not positive definite (Cholesky factorisation failed)".into()));
        }
        let lbt = b.transpose() * (1.0 / r00.sqrt()); // L⁻¹Bᵀ, R = LLᵀ
        let mut g = lbt.tr_mul(&lbt);
        symmetrize(&mut g);
        return Ok((g, lbt));
    }
    let mut rs = r.clone();
    symmetrize(&mut rs);
    let chol = nalgebra::Cholesky::new(rs).ok_or_else(|| {
        Error::InvalidValue("r is not positive definite (Cholesky factorisation failed)".into())
    })?;
    let lbt = chol
        .l()
        .solve_lower_triangular(&b.transpose())
        .ok_or_else(|| Error::InvalidValue("r is not positive definite (singular Cholesky factor)".into()))?;
    let mut g = lbt.tr_mul(&lbt); // G = BR⁻¹Bᵀ = (L⁻¹Bᵀ)ᵀ(L⁻¹Bᵀ)
    symmetrize(&mut g);
    Ok((g, lbt))
}

/// Shapes of the data (argument names as in `scipy.linalg.solve_discrete_are`).
#[inline]
pub(super) fn check_shapes<D: Dim, M: Dim>(d: &Data<'_, D, M>) -> Result<()>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let Data { a, b, q, r, x0 } = *d;
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(Error::Shape(format!("a must be square and non-empty, got shape ({}, {})", a.nrows(), a.ncols())));
    }
    if b.nrows() != n || b.ncols() == 0 {
        return Err(Error::Shape(format!("b must have shape ({n}, m) with m >= 1, got ({}, {})", b.nrows(), b.ncols())));
    }
    let m = b.ncols();
    if q.shape() != (n, n) {
        return Err(Error::Shape(format!("q must have shape ({n}, {n}), got ({}, {})", q.nrows(), q.ncols())));
    }
    if r.shape() != (m, m) {
        return Err(Error::Shape(format!("r must have shape ({m}, {m}), got ({}, {})", r.nrows(), r.ncols())));
    }
    if let Some(x0) = x0 {
        if x0.shape() != (n, n) {
            return Err(Error::Shape(format!("x0 must have shape ({n}, {n}), got ({}, {})", x0.nrows(), x0.ncols())));
        }
    }
    Ok(())
}

/// A CARE needs `R⁻¹`: `R` (m ≥ 2) must be numerically nonsingular, by the criterion of
/// SciPy's `solve_continuous_are` (smallest singular value below `ε‖R‖₁`). With a
/// smaller one, `R⁻¹` — and so `X` and its residual, whichever way they are evaluated —
/// are not determined by the data in float64 (found by `proptests.rs`: a 2 × 2 `R` of
/// condition 1.5e20 gave an `X` certified at residual 2e-14 whose exact residual was 2e-6).
/// Non-finite data are left to the finiteness checks.
pub(super) fn check_care_r<M: Dim>(r: &OMatrix<f64, M, M>) -> Result<()>
where
    DefaultAllocator: Allocator<M, M>,
{
    let m = r.nrows();
    if m < 2 || !r.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    let big = r.amax();
    if !(big > 0.0) {
        return Ok(()); // R = 0: the Cholesky check says so
    }
    let norm1 = (0..m).map(|j| r.column(j).iter().map(|v| (v / big).abs()).sum::<f64>()).fold(0.0, f64::max);
    let smin = min_singular_value(m, r.iter().map(|v| v / big)); // scaled: no overflow
    let Some(smin) = smin else {
        return Ok(());
    };
    if smin < f64::EPSILON * norm1 {
        return Err(Error::InvalidValue(format!(
            "r is numerically singular (smallest singular value {:.3e} below ε‖R‖₁ = {:.3e}): a CARE needs R⁻¹",
            smin * big,
            f64::EPSILON * norm1 * big
        )));
    }
    Ok(())
}

/// The smallest singular value of the `m × m` matrix of the column-major entries `v`,
/// on the stack for `m ≤ 4`; `None` if the SVD does not converge.
fn min_singular_value(m: usize, v: impl Iterator<Item = f64>) -> Option<f64> {
    let (eps, its) = (f64::EPSILON, 10_000);
    match m {
        2 => SMatrix::<f64, 2, 2>::from_iterator(v).try_svd(false, false, eps, its).map(|s| s.singular_values.min()),
        3 => SMatrix::<f64, 3, 3>::from_iterator(v).try_svd(false, false, eps, its).map(|s| s.singular_values.min()),
        4 => SMatrix::<f64, 4, 4>::from_iterator(v).try_svd(false, false, eps, its).map(|s| s.singular_values.min()),
        _ => DMatrix::from_iterator(m, m, v).try_svd(false, false, eps, its).map(|s| s.singular_values.min()),
    }
}
