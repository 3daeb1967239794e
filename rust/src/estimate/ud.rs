//! The covariance `P = U D Uᵀ` of the estimators: Bierman's U-D measurement update,
//! the factorisation of `P0`, and what is read back from the factors (`U` unit upper
//! triangular, packed by columns without its diagonal; `D` diagonal, positive).

use core::ops::{Add, Div, Mul, Neg, Sub};

use nalgebra::DMatrix;

use crate::{Error, Result};

/// What the U-D recursion, the difference tables and the trace compute with: `f64`,
/// and `L` lanes of `f64` in the Monte Carlo lane engine ([`crate::lanes`]), which runs
/// these same functions, so that each lane computes bit for bit what the estimator
/// computes for its seed. Every operation is the IEEE one (no reassociation, no
/// contraction).
pub(crate) trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> + Mul<f64, Output = Self>
{
    fn splat(x: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
}

/// `Σ a_i b_i` from `-0.0`, the exact identity of addition (the order of `f64`'s `sum`).
#[inline(always)]
pub(crate) fn dot<S: Real>(a: &[S], b: &[S]) -> S {
    a.iter().zip(b).fold(S::splat(-0.0), |s, (x, y)| s + *x * *y)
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
pub(crate) fn trace_ud<S: Real>(d: usize, u: &[S], dg: &[S]) -> S {
    let mut tr = S::splat(0.0);
    let mut rest = &u[..packed_len(d)];
    for (j, dj) in dg[..d].iter().enumerate() {
        let (col, r) = rest.split_at(j);
        rest = r;
        tr = tr + *dj * (S::splat(1.0) + dot(col, col));
    }
    tr
}

/// Bierman's U-D measurement update of `P = U D Uᵀ` for the regressor `h`, after
/// forgetting `D ← D / λ_eff` (`inv_lam = 1/λ_eff`), unit measurement noise:
/// `P ← P̄ - P̄hhᵀP̄/α`, `α = 1 + hᵀP̄h`. Leaves the unnormalised gain `kb = P̄h` and
/// returns `(α, 1/α)`; returns `None` and changes nothing if `α` or `eps` is not finite.
/// `wa` is scratch of `2 d` entries.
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
    let (alph, ralph) = wa[..2 * d].split_at_mut(d);
    let alpha = ud_gain(d, u, dg, f, alph, h, inv_lam);
    if !(eps.is_finite() && alpha.is_finite()) {
        return None;
    }
    Some((alpha, ud_factors(d, u, dg, f, kb, alph, ralph, inv_lam)))
}

/// The first half of [`ud_update`]: `f = Uᵀh` and the prefix sums
/// `alph[j] = α_(j+1) = α_j + f_j² D_j / λ_eff` (`α_0 = 1`); returns `α = α_d`.
#[inline(always)]
pub(crate) fn ud_gain<S: Real>(d: usize, u: &[S], dg: &[S], f: &mut [S], alph: &mut [S], h: &[S], inv_lam: S) -> S {
    let (u, dg, f, alph, h) = (&u[..packed_len(d)], &dg[..d], &mut f[..d], &mut alph[..d], &h[..d]);
    let mut prev = S::splat(1.0);
    let mut rest = u;
    for j in 0..d {
        let (col, r) = rest.split_at(j);
        rest = r;
        let fj = h[j] + dot(col, &h[..j]);
        f[j] = fj;
        prev = prev + fj * fj * (dg[j] * inv_lam);
        alph[j] = prev;
    }
    prev
}

/// The second half of [`ud_update`], from [`ud_gain`]'s `f` and `alph`: the new factors
/// and the gain `kb = P̄h`; returns `1/α`. The reciprocals `ralph[j] = 1/α_(j+1)` are
/// computed up front, so that the `d` divisions do not form a serial dependency chain.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn ud_factors<S: Real>(
    d: usize,
    u: &mut [S],
    dg: &mut [S],
    f: &[S],
    kb: &mut [S],
    alph: &[S],
    ralph: &mut [S],
    inv_lam: S,
) -> S {
    let (u, dg, f, kb, alph, ralph) =
        (&mut u[..packed_len(d)], &mut dg[..d], &f[..d], &mut kb[..d], &alph[..d], &mut ralph[..d]);
    let one = S::splat(1.0);
    for (r, a) in ralph.iter_mut().zip(alph.iter()) {
        *r = one / *a;
    }
    let mut rest = &mut u[..];
    for j in 0..d {
        let (col, r) = rest.split_at_mut(j);
        rest = r;
        let fj = f[j];
        let dj = dg[j] * inv_lam;
        let gj = dj * fj;
        // α_j and 1/α_j, with α_0 = 1
        let (aj, rj) = if j == 0 { (one, one) } else { (alph[j - 1], ralph[j - 1]) };
        dg[j] = dj * (aj * ralph[j]);
        let pj = -fj * rj;
        for (uij, kbi) in col.iter_mut().zip(kb.iter_mut()) {
            let old = *uij;
            *uij = old + *kbi * pj;
            *kbi = *kbi + old * gj;
        }
        kb[j] = gj;
    }
    ralph[d - 1]
}

/// `P h` and `hᵀP h` for `P = U D Uᵀ`: `f = Uᵀh` (scratch) and `a = U (D f)`; returns
/// `hᵀPh = Σ_j D_j f_j²`.
#[inline(always)]
pub(crate) fn ud_apply(d: usize, u: &[f64], dg: &[f64], f: &mut [f64], a: &mut [f64], h: &[f64]) -> f64 {
    let (u, dg, f, a, h) = (&u[..packed_len(d)], &dg[..d], &mut f[..d], &mut a[..d], &h[..d]);
    let mut rest = u;
    let mut q = 0.0;
    for j in 0..d {
        let (col, r) = rest.split_at(j);
        rest = r;
        let fj = h[j] + dot(col, &h[..j]);
        f[j] = fj;
        q += dg[j] * fj * fj;
    }
    a.fill(0.0);
    let mut rest = u;
    for j in 0..d {
        let (col, r) = rest.split_at(j);
        rest = r;
        let gj = dg[j] * f[j];
        a[j] += gj;
        for (ai, uij) in a[..j].iter_mut().zip(col) {
            *ai += uij * gj;
        }
    }
    q
}

/// The rank-one update `U D Uᵀ ← U D Uᵀ + c a aᵀ` for `c ≥ 0` (Agee and Turner, 1972;
/// Bierman, *Factorization Methods for Discrete Sequential Estimation*, 1977, §V.3):
/// column `j` from the last, `D̃_j = D_j + c a_j²`, the part of `a` above `j` left over
/// `w = a - a_j u_j`, `ũ_j = u_j + (c a_j / D̃_j) w`, `c ← c D_j / D̃_j`, `a ← w`. Every new
/// `D_j` is at least the old one, so the factors stay positive. `a` is overwritten.
///
/// It runs on `√c a` and `c = 1`: the same update, in which `c` then only shrinks. A
/// huge `c` with a tiny `a` (directional forgetting along a regressor that fades to
/// zero: `c ∝ 1/ψᵀPψ`) would otherwise overflow `c D_j` to `inf` and the next column's
/// `c a_j²` to `inf ⋅ 0 = NaN`.
#[inline(always)]
pub(crate) fn ud_rank_one(d: usize, u: &mut [f64], dg: &mut [f64], a: &mut [f64], c: f64) {
    let (u, dg, a) = (&mut u[..packed_len(d)], &mut dg[..d], &mut a[..d]);
    let s = c.sqrt();
    for v in a.iter_mut() {
        *v *= s;
    }
    let mut c = 1.0;
    for j in (0..d).rev() {
        let (aj, dj) = (a[j], dg[j]);
        let dt = dj + c * aj * aj;
        let beta = c * aj / dt;
        c = c * dj / dt;
        dg[j] = dt;
        let col = &mut u[col_start(j)..col_start(j) + j];
        for (uij, ai) in col.iter_mut().zip(a[..j].iter_mut()) {
            let w = *ai - aj * *uij;
            *uij += beta * w;
            *ai = w;
        }
    }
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

