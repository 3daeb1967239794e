//! The linear equation of a Newton step (`newton.rs`), in correction form
//! `X ← X + Δ`: `Δ = A_cᵀΔA_c + Res(X)` (Stein, DARE, `A_c = A − BK`) or
//! `A_cᵀΔ + ΔA_c + Res(X) = 0` (Lyapunov, CARE, `A_c = A − GX`).
//!
//! For `n ≤ 4` the correction is the packed `n(n+1)/2` symmetric Kronecker
//! system, solved on the stack by Gaussian elimination with partial pivoting
//! (Lyapunov directly, no Cayley map). For larger `n` (and whenever the start
//! still has to be proved stabilising) it is squared Smith doubling
//! `Δ ← Δ + A_kᵀΔA_k`, `A_k ← A_k²` of the Stein equation, the Lyapunov
//! equation first mapped by `A_d = (A_c − pI)⁻¹(A_c + pI)`,
//! `C_d = 2p (A_c − pI)⁻ᵀ Res (A_c − pI)⁻¹`, `p = ‖A_c‖_F/√n`. Smith doubling that
//! converges also proves `ρ(A_d) < 1` (`certificate.rs`).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::linalg::{all_finite, symmetrize, Lu};
use super::Square;

pub(super) const SMITH_MAX: usize = 64;

/// Squared Smith doubling for `Δ = AᵀΔA + C`. `None` if `A` is not provably
/// Schur-stable within `max_sq` squarings (see module docs).
pub(super) fn smith<D: Dim>(
    mut ak: OMatrix<f64, D, D>,
    mut x: OMatrix<f64, D, D>,
    max_sq: usize,
) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    for _ in 0..max_sq {
        let na = ak.norm();
        if !na.is_finite() || na > 1e150 {
            return None;
        }
        if na * na <= 0.25 * f64::EPSILON {
            return Some(x);
        }
        let xa = &x * &ak;
        x += ak.tr_mul(&xa);
        symmetrize(&mut x);
        ak = &ak * &ak;
    }
    None
}

// ---------------------------------------------------------------- small direct solves

/// Largest `n` for which Newton corrections use the direct symmetric
/// Kronecker system (`n(n+1)/2 ≤ 10` unknowns, on the stack).
pub(super) const DIRECT_MAX: usize = 4;

/// Index of the unknown `Δ_ij = Δ_ji` in the packed upper triangle.
#[inline(always)]
fn sym_idx(i: usize, j: usize, n: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * n - i * (i + 1) / 2 + j
}

/// Solve the `P × P` system `M u = rhs` in place (partial pivoting, row-major
/// `M`, `PP = P²`). `None` when a pivot is tiny relative to the matrix
/// (singular operator).
#[inline(always)]
fn solve_packed<const P: usize, const PP: usize>(m: &mut [f64; PP], rhs: &mut [f64; P]) -> Option<()> {
    let mut scale = 0.0f64;
    for v in m.iter() {
        scale = scale.max(v.abs());
    }
    if !(scale > 0.0) || !scale.is_finite() {
        return None;
    }
    let tiny = 1e3 * f64::EPSILON * scale;
    for k in 0..P {
        let mut piv = k;
        let mut best = m[k * P + k].abs();
        for i in k + 1..P {
            let v = m[i * P + k].abs();
            if v > best {
                best = v;
                piv = i;
            }
        }
        if !(best > tiny) {
            return None;
        }
        if piv != k {
            for j in k..P {
                m.swap(k * P + j, piv * P + j);
            }
            rhs.swap(k, piv);
        }
        let inv = 1.0 / m[k * P + k];
        for i in k + 1..P {
            let l = m[i * P + k] * inv;
            for j in k + 1..P {
                m[i * P + j] -= l * m[k * P + j];
            }
            rhs[i] -= l * rhs[k];
        }
    }
    for k in (0..P).rev() {
        let mut s = rhs[k];
        for j in k + 1..P {
            s -= m[k * P + j] * rhs[j];
        }
        rhs[k] = s / m[k * P + k];
    }
    Some(())
}

fn unpack<D: Dim>(d: D, u: &[f64]) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = d.value();
    let x = OMatrix::<f64, D, D>::from_fn_generic(d, d, |i, j| u[sym_idx(i, j, n)]);
    all_finite(&x).then_some(x)
}

/// Packed symmetric Kronecker system of `Δ = AᵀΔA + C` (`discrete`) or
/// `AᵀΔ + ΔA + C = 0`, solved directly (`P = n(n+1)/2`).
#[inline(always)]
fn sym_direct<D: Dim, const P: usize, const PP: usize>(
    a: &OMatrix<f64, D, D>,
    c: &OMatrix<f64, D, D>,
    discrete: bool,
) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, _) = a.shape_generic();
    let n = d.value();
    debug_assert_eq!(P, n * (n + 1) / 2);
    let mut m = [0.0f64; PP];
    let mut rhs = [0.0f64; P];
    for j in 0..n {
        for i in 0..=j {
            let r = sym_idx(i, j, n);
            if discrete {
                rhs[r] = c[(i, j)];
                m[r * P + r] += 1.0;
                // (AᵀΔA)_ij = Σ_kl a_ki Δ_kl a_lj
                for l in 0..n {
                    let alj = a[(l, j)];
                    for k in 0..n {
                        m[r * P + sym_idx(k, l, n)] -= a[(k, i)] * alj;
                    }
                }
            } else {
                rhs[r] = -c[(i, j)];
                // (AᵀΔ)_ij = Σ_k a_ki Δ_kj,  (ΔA)_ij = Σ_k Δ_ik a_kj
                for k in 0..n {
                    m[r * P + sym_idx(k, j, n)] += a[(k, i)];
                    m[r * P + sym_idx(i, k, n)] += a[(k, j)];
                }
            }
        }
    }
    solve_packed::<P, PP>(&mut m, &mut rhs)?;
    unpack(d, &rhs)
}

fn sym_direct_any<D: Dim>(a: &OMatrix<f64, D, D>, c: &OMatrix<f64, D, D>, discrete: bool) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    match a.nrows() {
        1 => sym_direct::<D, 1, 1>(a, c, discrete),
        2 => sym_direct::<D, 3, 9>(a, c, discrete),
        3 => sym_direct::<D, 6, 36>(a, c, discrete),
        4 => sym_direct::<D, 10, 100>(a, c, discrete),
        _ => None,
    }
}

/// Direct solve of the Stein equation `Δ = AᵀΔA + C` (C symmetric, n ≤ 4).
pub(super) fn stein_direct<D: Dim>(a: &OMatrix<f64, D, D>, c: &OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    sym_direct_any(a, c, true)
}

/// Direct solve of the Lyapunov equation `AᵀΔ + ΔA + C = 0` (C symmetric, n ≤ 4).
pub(super) fn lyap_direct<D: Dim>(a: &OMatrix<f64, D, D>, c: &OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    sym_direct_any(a, c, false)
}

/// Cayley map of `A_cᵀΔ + ΔA_c + C = 0` to the Stein form `Δ = A_dᵀΔA_d + C_d`
/// with shift `p = ‖A_c‖_F/√n`.
pub(super) fn lyap_to_stein<D: Dim>(
    ac: OMatrix<f64, D, D>,
    res: OMatrix<f64, D, D>,
) -> Option<(Square<D>, Square<D>)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let n = ac.nrows();
    let p = ac.norm() / (n as f64).sqrt();
    if !(p > 0.0) || !p.is_finite() {
        return None;
    }
    let mut m = ac.clone();
    let mut ap = ac;
    for i in 0..n {
        m[(i, i)] -= p;
        ap[(i, i)] += p;
    }
    let lu = Lu::new(m)?;
    lu.solve_mut(&mut ap); // A_d = (A_c − pI)⁻¹(A_c + pI)
    let mut t = res; // T = (A_c − pI)⁻ᵀ Res
    lu.solve_tr_mut(&mut t);
    let mut cd = t.transpose(); // C_d = 2p T (A_c − pI)⁻¹ = 2p ((A_c − pI)⁻ᵀ Tᵀ)ᵀ
    lu.solve_tr_mut(&mut cd);
    let mut cd = cd.transpose() * (2.0 * p);
    symmetrize(&mut cd);
    Some((ap, cd))
}

