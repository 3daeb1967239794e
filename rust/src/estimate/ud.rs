//! The covariance `P = U D Uᵀ` of the estimators: Bierman's U-D measurement update,
//! the factorisation of `P0`, and what is read back from the factors (`U` unit upper
//! triangular, packed by columns without its diagonal; `D` diagonal, positive).

use nalgebra::DMatrix;

use crate::{Error, Result};

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Length of the packed strict upper triangle of a `d × d` matrix.
#[inline(always)]
pub(crate) fn packed_len(d: usize) -> usize {
    d * d.saturating_sub(1) / 2
}

/// Offset of column `j` (its `j` entries above the diagonal) in the packed upper triangle.
#[inline(always)]
pub(crate) fn col_start(j: usize) -> usize {
    j * j.saturating_sub(1) / 2
}


/// `tr(U D Uᵀ) = Σ_j D_j (1 + Σ_i U_ij²)`.
#[inline(always)]
pub(crate) fn trace_ud(d: usize, u: &[f64], dg: &[f64]) -> f64 {
    let mut tr = 0.0;
    let mut rest = &u[..packed_len(d)];
    for (j, dj) in dg[..d].iter().enumerate() {
        let (col, r) = rest.split_at(j);
        rest = r;
        tr += dj * (1.0 + dot(col, col));
    }
    tr
}

/// Bierman's U-D measurement update of `P = U D Uᵀ` for the regressor `h`, after
/// forgetting `D ← D / λ_eff` (`inv_lam = 1/λ_eff`), unit measurement noise:
/// `P ← P̄ - P̄hhᵀP̄/α`, `α = 1 + hᵀP̄h`. Leaves the unnormalised gain `kb = P̄h` and
/// returns `1/α`; returns `None` and changes nothing if `α` or `eps` is not finite.
///
/// `α_j = 1 + Σ_{i<j} f_i² D̄_i` (`f = Uᵀh`) are prefix sums; their reciprocals are
/// computed up front so that the `d` divisions do not form a serial dependency chain.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn ud_update(
    d: usize,
    u: &mut [f64],
    dg: &mut [f64],
    f: &mut [f64],
    kb: &mut [f64],
    wa: &mut [f64],
    h: &[f64],
    inv_lam: f64,
    eps: f64,
) -> Option<(f64, f64)> {
    let (u, dg, f, kb, h) = (&mut u[..packed_len(d)], &mut dg[..d], &mut f[..d], &mut kb[..d], &h[..d]);
    let (alph, rest) = wa.split_at_mut(d + 1);
    let ralph = &mut rest[..d + 1];
    // f = Uᵀ h, α_(j+1) = α_j + f_j² D_j / λ
    alph[0] = 1.0;
    let mut rest = &u[..];
    for j in 0..d {
        let (col, r) = rest.split_at(j);
        rest = r;
        let fj = h[j] + dot(col, &h[..j]);
        f[j] = fj;
        alph[j + 1] = alph[j] + fj * fj * (dg[j] * inv_lam);
    }
    if !(eps.is_finite() && alph[d].is_finite()) {
        return None;
    }
    for (r, a) in ralph.iter_mut().zip(alph.iter()) {
        *r = 1.0 / a;
    }
    let mut rest = &mut u[..];
    for j in 0..d {
        let (col, r) = rest.split_at_mut(j);
        rest = r;
        let fj = f[j];
        let dj = dg[j] * inv_lam;
        let gj = dj * fj;
        dg[j] = dj * (alph[j] * ralph[j + 1]);
        let pj = -fj * ralph[j];
        for (uij, kbi) in col.iter_mut().zip(kb.iter_mut()) {
            let old = *uij;
            *uij = old + *kbi * pj;
            *kbi += old * gj;
        }
        kb[j] = gj;
    }
    Some((alph[d], ralph[d]))
}

/// `U D Uᵀ` from the packed factors (allocates).
pub(crate) fn ud_matrix(d: usize, u: &[f64], dg: &[f64]) -> DMatrix<f64> {
    let uu = DMatrix::from_fn(d, d, |i, j| {
        if i == j {
            1.0
        } else if i < j {
            u[col_start(j) + i]
        } else {
            0.0
        }
    });
    let dd = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(dg));
    &uu * dd * uu.transpose()
}

/// `P0 = U D Uᵀ` for a finite square `p0` (its upper part): `U` packed by columns as the
/// estimator stores it, and `D`. `InvalidValue` unless `p0` is symmetric and positive
/// definite.
pub(crate) fn ud_factor(p0: &DMatrix<f64>) -> Result<(Vec<f64>, Vec<f64>)> {
    let d = p0.nrows();
    let scale = p0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..d {
        for j in 0..i {
            if (p0[(i, j)] - p0[(j, i)]).abs() > 1e-10 * scale {
                return Err(Error::InvalidValue("P0 must be symmetric".into()));
            }
        }
    }
    // U-D factorisation P0 = U D Uᵀ (upper part of P0)
    let mut u = vec![0.0; packed_len(d)];
    let mut dg = vec![0.0; d];
    for j in (0..d).rev() {
        let mut dj = p0[(j, j)];
        for k in j + 1..d {
            dj -= dg[k] * u[col_start(k) + j] * u[col_start(k) + j];
        }
        if !(dj > 0.0 && dj.is_finite()) || dj <= 1e-14 * p0[(j, j)].abs() {
            return Err(Error::InvalidValue("P0 must be positive definite".into()));
        }
        dg[j] = dj;
        for i in 0..j {
            let mut s = p0[(i, j)];
            for k in j + 1..d {
                s -= dg[k] * u[col_start(k) + i] * u[col_start(k) + j];
            }
            u[col_start(j) + i] = s / dj;
        }
    }
    Ok((u, dg))
}

