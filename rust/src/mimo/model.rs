//! Matrix polynomials and the multivariable plants the loop drives (`docs/mimo.md`).
//!
//! # Storage
//!
//! A matrix polynomial `M(q⁻¹) = M1 q⁻¹ + … + Mk q⁻ᵏ` (or, for a monic one,
//! `I + M1 q⁻¹ + … + Mk q⁻ᵏ`) with `p × p` coefficients is stored as one flat slice of
//! `k·p²` numbers, coefficient after coefficient, each row-major:
//! `m[(j - 1) p² + r p + c] = (Mj)_rc`.
//!
//! # What is here
//!
//! - the ARMAX plant (37) with matrix coefficients, [`MimoArmaxPlant`], and a discrete
//!   state-space plant [`MimoStateSpacePlant`], driven through [`Plant`];
//! - the block observer-canonical matrix of a monic matrix polynomial
//!   ([`block_companion`]): `F` of the innovation form (38)-(39), whose eigenvalues are
//!   the roots of `det(zᵏ I + M1 zᵏ⁻¹ + … + Mk)`;
//! - the shift ↔ delta map (42) for matrix polynomials ([`shift_to_delta`],
//!   [`delta_to_shift`]): `q = 1 + Ts γ` is a scalar substitution, so it acts on every
//!   entry `(r, c)` of the coefficient matrices as the scalar map of [`crate::poly`]
//!   acts on a scalar polynomial (diagonal entries of a monic polynomial are monic,
//!   off-diagonal ones have a zero leading coefficient);
//! - [`spectrum_inside`]: are all eigenvalues of a small matrix inside a stability
//!   region (the zero tests and the RPEM projection use it).

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, DimDiff, DimSub, OMatrix, SMatrix, U1};

use crate::plant::Plant;
use crate::poly;
use crate::{Error, Result};

/// Largest number of channels `p` the multivariable loop and estimator accept.
pub const MAX_CHANNELS: usize = 16;

pub(crate) fn check_channels(p: usize) -> Result<()> {
    if p == 0 || p > MAX_CHANNELS {
        return Err(Error::InvalidValue(format!("the number of channels p must be between 1 and {MAX_CHANNELS}, got {p}")));
    }
    Ok(())
}

/// The degree `k` of a matrix polynomial stored in `m` (`m.len() = k p²`).
pub(crate) fn degree(name: &str, m: &[f64], p: usize) -> Result<usize> {
    let pp = p * p;
    if !m.len().is_multiple_of(pp) {
        return Err(Error::Shape(format!(
            "{name} must hold p×p = {p}×{p} coefficient matrices ({} numbers is not a multiple of {pp})",
            m.len()
        )));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite(format!("{name} contains NaN or infinity")));
    }
    Ok(m.len() / pp)
}

/// Lower Cholesky factor `L` (row-major `p × p`) of a noise covariance `Σ = L Lᵀ`,
/// which must be symmetric positive semi-definite (a zero row/column is allowed: that
/// channel is noise-free). For `p = 1`, `L = [√σ²]`.
pub fn noise_factor(sigma: &[f64], p: usize) -> Result<Vec<f64>> {
    check_channels(p)?;
    if sigma.len() != p * p {
        return Err(Error::Shape(format!("the noise covariance must be {p}×{p}, got {} numbers", sigma.len())));
    }
    if sigma.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite("the noise covariance contains NaN or infinity".into()));
    }
    let scale = sigma.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..p {
        for j in 0..i {
            if (sigma[i * p + j] - sigma[j * p + i]).abs() > 1e-12 * scale {
                return Err(Error::InvalidValue("the noise covariance must be symmetric".into()));
            }
        }
    }
    let mut l = vec![0.0; p * p];
    let tol = 1e-12 * scale;
    for j in 0..p {
        let mut d = sigma[j * p + j];
        for k in 0..j {
            d -= l[j * p + k] * l[j * p + k];
        }
        if d < -tol {
            return Err(Error::InvalidValue("the noise covariance must be positive semi-definite".into()));
        }
        let ljj = d.max(0.0).sqrt();
        l[j * p + j] = ljj;
        for i in j + 1..p {
            let mut s = sigma[i * p + j];
            for k in 0..j {
                s -= l[i * p + k] * l[j * p + k];
            }
            if ljj > 0.0 {
                l[i * p + j] = s / ljj;
            } else if s.abs() > tol.max(1e-300) {
                return Err(Error::InvalidValue("the noise covariance must be positive semi-definite".into()));
            }
        }
    }
    Ok(l)
}

/// `e = L w` for the lower triangular row-major `L`.
#[inline]
pub(crate) fn lower_times(l: &[f64], w: &[f64], e: &mut [f64]) {
    let p = w.len();
    for i in 0..p {
        let row = &l[i * p..i * p + i + 1];
        let mut s = row[0] * w[0];
        for (lv, wv) in row[1..].iter().zip(&w[1..]) {
            s += lv * wv;
        }
        e[i] = s;
    }
}

/// `y += Σ_j M_j v_j` over the coefficients of `m` and the past vectors `v` (newest first).
#[inline(always)]
fn add_mat_poly(m: &[f64], past: &[f64], p: usize, sign: f64, y: &mut [f64]) {
    match p {
        1 => add_mat_poly_in(m, past, 1, sign, y),
        2 => add_mat_poly_in(m, past, 2, sign, y),
        3 => add_mat_poly_in(m, past, 3, sign, y),
        _ => add_mat_poly_in(m, past, p, sign, y),
    }
}

#[inline(always)]
fn add_mat_poly_in(m: &[f64], past: &[f64], p: usize, sign: f64, y: &mut [f64]) {
    let y = &mut y[..p];
    for (mj, vj) in m.chunks_exact(p * p).zip(past.chunks_exact(p)) {
        for (i, yi) in y.iter_mut().enumerate() {
            let row = &mj[i * p..(i + 1) * p];
            let mut s = row[0] * vj[0];
            for (a, b) in row[1..].iter().zip(&vj[1..]) {
                s += a * b;
            }
            *yi += sign * s;
        }
    }
}

/// Shift the blocks of `buf` one block back and put `v` in front.
#[inline]
fn push_block(buf: &mut [f64], v: &[f64]) {
    let p = v.len();
    if buf.is_empty() {
        return;
    }
    let n = buf.len();
    for i in (p..n).rev() {
        buf[i] = buf[i - p];
    }
    for (b, x) in buf[..p].iter_mut().zip(v) {
        *b = *x;
    }
}

/// The multivariable ARMAX plant (37): `A(q⁻¹) y[t] = B(q⁻¹) u[t] + C(q⁻¹) e[t]` with
/// `A = I + A1 q⁻¹ + …`, `B = B1 q⁻¹ + …`, `C = I + C1 q⁻¹ + …`, `p × p` coefficients
/// (storage: module docs).
#[derive(Clone, Debug)]
pub struct MimoArmaxPlant {
    p: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    ys: Vec<f64>,
    us: Vec<f64>,
    es: Vec<f64>,
}

impl MimoArmaxPlant {
    /// A plant at rest. `Shape` unless every coefficient list holds whole `p × p`
    /// matrices and `b` at least one; `NonFinite` for NaN/infinity.
    pub fn new(p: usize, a: &[f64], b: &[f64], c: &[f64]) -> Result<Self> {
        check_channels(p)?;
        let na = degree("plant A", a, p)?;
        let nb = degree("plant B", b, p)?;
        let nc = degree("plant C", c, p)?;
        if nb == 0 {
            return Err(Error::Shape("plant B must have at least one coefficient matrix (B1)".into()));
        }
        Ok(MimoArmaxPlant {
            p,
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            ys: vec![0.0; na * p],
            us: vec![0.0; nb * p],
            es: vec![0.0; nc * p],
        })
    }
}

impl crate::schedule::Retune for MimoArmaxPlant {
    fn coefficients_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        (&mut self.a, &mut self.b, &mut self.c)
    }
}

impl Plant for MimoArmaxPlant {
    fn p(&self) -> usize {
        self.p
    }

    #[inline]
    fn output(&mut self, e: &[f64], y: &mut [f64]) {
        let p = self.p;
        // eq. (37) solved for y[t]
        y.copy_from_slice(e);
        add_mat_poly(&self.a, &self.ys, p, -1.0, y);
        add_mat_poly(&self.b, &self.us, p, 1.0, y);
        add_mat_poly(&self.c, &self.es, p, 1.0, y);
        push_block(&mut self.ys, y);
        push_block(&mut self.es, e);
    }

    #[inline]
    fn push_input(&mut self, u: &[f64]) {
        push_block(&mut self.us, u);
    }
}

/// A discrete state-space plant `x[t+1] = F x[t] + G u[t] + K e[t]`,
/// `y[t] = H x[t] + e[t]` with `p` inputs and outputs (`K = 0`: white measurement
/// noise), e.g. the ZOH of a continuous plant (done in Python).
#[derive(Clone, Debug)]
pub struct MimoStateSpacePlant {
    n: usize,
    p: usize,
    f: Vec<f64>,
    g: Vec<f64>,
    h: Vec<f64>,
    k: Vec<f64>,
    x: Vec<f64>,
    xn: Vec<f64>,
    e_prev: Vec<f64>,
}

impl MimoStateSpacePlant {
    /// Row-major `f` (`n×n`), `g` (`n×p`), `h` (`p×n`), `k` (`n×p`); state at zero.
    pub fn new(n: usize, p: usize, f: &[f64], g: &[f64], h: &[f64], k: &[f64]) -> Result<Self> {
        check_channels(p)?;
        if n == 0 || f.len() != n * n || g.len() != n * p || h.len() != p * n || k.len() != n * p {
            return Err(Error::Shape(format!(
                "state-space plant: F must be n×n, G and K n×p, H p×n (n = {n}, p = {p}; got {}, {}, {}, {} numbers)",
                f.len(),
                g.len(),
                h.len(),
                k.len()
            )));
        }
        for (name, v) in [("F", f), ("G", g), ("H", h), ("K", k)] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite(format!("plant matrix {name} contains NaN or infinity")));
            }
        }
        Ok(MimoStateSpacePlant {
            n,
            p,
            f: f.to_vec(),
            g: g.to_vec(),
            h: h.to_vec(),
            k: k.to_vec(),
            x: vec![0.0; n],
            xn: vec![0.0; n],
            e_prev: vec![0.0; p],
        })
    }
}

impl Plant for MimoStateSpacePlant {
    fn p(&self) -> usize {
        self.p
    }

    #[inline]
    fn output(&mut self, e: &[f64], y: &mut [f64]) {
        self.e_prev.copy_from_slice(e);
        for (i, yi) in y.iter_mut().enumerate() {
            let row = &self.h[i * self.n..(i + 1) * self.n];
            *yi = row.iter().zip(&self.x).map(|(h, x)| h * x).sum::<f64>() + e[i];
        }
    }

    #[inline]
    fn push_input(&mut self, u: &[f64]) {
        let (n, p) = (self.n, self.p);
        for i in 0..n {
            let mut s: f64 = self.f[i * n..(i + 1) * n].iter().zip(&self.x).map(|(f, x)| f * x).sum();
            for j in 0..p {
                s += self.g[i * p + j] * u[j] + self.k[i * p + j] * self.e_prev[j];
            }
            self.xn[i] = s;
        }
        std::mem::swap(&mut self.x, &mut self.xn);
    }
}

/// Block observer-canonical matrix (row-major, `(k p) × (k p)`) of the monic matrix
/// polynomial `zᵏ I + M1 zᵏ⁻¹ + … + Mk` (coefficients `m`, module storage), scaled by
/// `scale` and shifted by `shift I`: `out = shift I + scale F` with
/// `F = [[-M1, I, 0, …], [-M2, 0, I, …], …, [-Mk, 0, …, 0]]` — the `F` of the
/// innovation form (38)-(39) for `M = A`. `det(zI - F) = det(zᵏ I + M1 zᵏ⁻¹ + … + Mk)`.
#[inline(always)]
pub fn block_companion(m: &[f64], p: usize, scale: f64, shift: f64, out: &mut [f64]) {
    let k = m.len() / (p * p);
    let nn = k * p;
    let out = &mut out[..nn * nn];
    out.fill(0.0);
    for blk in 0..k {
        let mj = &m[blk * p * p..(blk + 1) * p * p];
        for r in 0..p {
            let row = blk * p + r;
            for c in 0..p {
                out[row * nn + c] = -scale * mj[r * p + c];
            }
            if blk + 1 < k {
                out[row * nn + (blk + 1) * p + r] = scale;
            }
            out[row * nn + row] += shift;
        }
    }
}

/// The stability region of [`spectrum_inside`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    /// `|λ| < radius`.
    Disc(f64),
    /// `Re λ < 0`.
    LeftHalfPlane,
}

/// Workspace of [`spectrum_inside`] for matrices up to `k × k`.
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct SpectrumWorkspace {
    coef: Vec<f64>,
    ws: Vec<f64>,
}

impl SpectrumWorkspace {
    /// The workspace of [`spectrum_inside`] for `k × k` matrices (sized for `k ≤ 4`;
    /// larger ones go through the real Schur form, on the stack for `k` = 6, 8, 12).
    pub fn new(k: usize) -> Self {
        let k = k.min(4);
        SpectrumWorkspace { coef: vec![0.0; k + 1], ws: vec![0.0; k + 1] }
    }
}

/// Are all eigenvalues of the row-major `k × k` matrix `m` inside `region`? Small
/// matrices (`k ≤ 4`) by the characteristic polynomial (Faddeev–LeVerrier,
/// [`poly::charpoly_fixed`]) and Schur–Cohn / Routh, without allocating; larger ones by
/// the real Schur form (nalgebra, iteration-limited; without allocating for the sizes
/// of the 2 × 2 and 3 × 3 loops' sampled-loop test, `k` = 6, 8, 12). Non-finite input, or a Schur
/// iteration that does not converge, gives `false`. `k = 0` gives `true`.
#[inline(always)]
pub fn spectrum_inside(m: &[f64], k: usize, region: Region, w: &mut SpectrumWorkspace) -> bool {
    if k == 0 {
        return true;
    }
    let m = &m[..k * k];
    if m.iter().any(|v| !v.is_finite()) {
        return false;
    }
    if k > 4 {
        return spectrum_inside_schur(m, k, region);
    }
    if region == Region::Disc(1.0) && k <= 2 {
        // the Schur–Cohn conditions in closed form: λ = m (k = 1); for
        // λ² + a1 λ + a2 (a1 = -tr, a2 = det) |a2| < 1 and |a1| < 1 + a2
        if k == 1 {
            return m[0].abs() < 1.0;
        }
        let (a1, a2) = (-(m[0] + m[3]), m[0] * m[3] - m[1] * m[2]);
        return a2.abs() < 1.0 && a1.abs() < 1.0 + a2;
    }
    let coef = &mut w.coef[..k + 1];
    match k {
        1 => poly::charpoly_fixed::<1>(m, coef),
        2 => poly::charpoly_fixed::<2>(m, coef),
        3 => poly::charpoly_fixed::<3>(m, coef),
        _ => poly::charpoly_fixed::<4>(m, coef),
    }
    match region {
        Region::Disc(1.0) => poly::schur_stable_in(coef, &mut w.ws),
        Region::Disc(r) => poly::schur_stable_monic(&coef[1..], r, &mut w.ws),
        Region::LeftHalfPlane => poly::hurwitz_stable(coef),
    }
}

/// [`spectrum_inside`] for `k > 4`: the eigenvalues from the real Schur form.
#[inline(never)]
fn spectrum_inside_schur(m: &[f64], k: usize, region: Region) -> bool {
    // the sizes of the p × p loop's sampled-loop test (2N for p = 2, n ≤ 3; p = 3,
    // n ≤ 2) on the stack; the same Schur iteration at any size type
    match k {
        6 => schur_inside(SMatrix::<f64, 6, 6>::from_row_slice(m), region),
        8 => schur_inside(SMatrix::<f64, 8, 8>::from_row_slice(m), region),
        12 => schur_inside(SMatrix::<f64, 12, 12>::from_row_slice(m), region),
        _ => schur_inside(DMatrix::from_row_slice(k, k, m), region),
    }
}

/// Are the eigenvalues of `mat` inside `region`, by its real Schur form (`100 k`
/// iterations at most; `false` if it does not converge)?
fn schur_inside<D>(mat: OMatrix<f64, D, D>, region: Region) -> bool
where
    D: DimSub<U1>,
    DefaultAllocator: Allocator<D, DimDiff<D, U1>> + Allocator<DimDiff<D, U1>> + Allocator<D, D> + Allocator<D>,
{
    let k = mat.nrows();
    match nalgebra::Schur::try_new(mat, f64::EPSILON, 100 * k) {
        None => false,
        Some(s) => s.complex_eigenvalues().iter().all(|l| match region {
            Region::Disc(r) => libm::hypot(l.re, l.im) < r,
            Region::LeftHalfPlane => l.re < 0.0,
        }),
    }
}

/// How the leading coefficient of every entry of a matrix polynomial is read by
/// [`compose_entries`].
#[derive(Clone, Copy, Debug, PartialEq)]
enum Lead {
    /// Monic: `I` leads (diagonal entries 1, off-diagonal 0); it is dropped from the result.
    Monic,
    /// The coefficients are all there is (`M1 z^(k-1) + … + Mk`).
    None,
}

/// Entrywise `M(c0 + c1 x) · scale` of a matrix polynomial (module storage) in
/// descending powers: each entry `(r, c)` is composed as a scalar polynomial by
/// [`poly::compose_affine`].
fn compose_entries(m: &[f64], p: usize, lead: Lead, c0: f64, c1: f64, scale: f64) -> Vec<f64> {
    let pp = p * p;
    let k = m.len() / pp;
    let mut out = vec![0.0; m.len()];
    let mut scalar = Vec::with_capacity(k + 1);
    for r in 0..p {
        for c in 0..p {
            scalar.clear();
            if lead == Lead::Monic {
                scalar.push(if r == c { 1.0 } else { 0.0 });
            }
            scalar.extend((0..k).map(|j| m[j * pp + r * p + c]));
            let comp = poly::compose_affine(&scalar, c0, c1);
            let skip = if lead == Lead::Monic { 1 } else { 0 };
            for j in 0..k {
                out[j * pp + r * p + c] = comp[skip + j] * scale;
            }
        }
    }
    out
}

/// The delta parametrisation (42) of matrix polynomials, each referred to its own
/// degree, exactly as [`poly::shift_to_delta`] does entry by entry (the estimator's
/// parametrisation): `A_δ(γ) = Ts⁻ⁿᵃ A(1 + Ts γ)` with `A(q) = q^na I + A1 q^(na-1) + …`,
/// `Σ β_k γ^(nb-k) = Ts⁻ⁿᵃ B(1 + Ts γ)`, `Σ γ_k γ^(nc-k) = C̄(1 + Ts γ)` (unscaled).
/// The model conversion pads to a common degree and maps `C` like `A`
/// ([`shift_to_delta_monic`]).
pub fn shift_to_delta(a: &[f64], b: &[f64], c: &[f64], p: usize, ts: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let na = a.len() / (p * p);
    let s = ts.powi(-(na as i32));
    (
        compose_entries(a, p, Lead::Monic, 1.0, ts, s),
        compose_entries(b, p, Lead::None, 1.0, ts, s),
        compose_entries(c, p, Lead::None, 1.0, ts, 1.0),
    )
}

/// Inverse of [`shift_to_delta`].
pub fn delta_to_shift(alpha: &[f64], beta: &[f64], gamma: &[f64], p: usize, ts: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let na = alpha.len() / (p * p);
    let s = ts.powi(na as i32);
    let it = 1.0 / ts;
    (
        compose_entries(alpha, p, Lead::Monic, -it, it, s),
        compose_entries(beta, p, Lead::None, -it, it, s),
        compose_entries(gamma, p, Lead::None, -it, it, 1.0),
    )
}

/// A monic matrix polynomial `qᵏ I + M1 qᵏ⁻¹ + …` to its delta form
/// `Ts⁻ᵏ M(1 + Ts γ)` (the model conversion of `A` and `C`), and back (`inverse`).
pub fn shift_to_delta_monic(m: &[f64], p: usize, ts: f64, inverse: bool) -> Vec<f64> {
    let k = m.len() / (p * p);
    if inverse {
        compose_entries(m, p, Lead::Monic, -1.0 / ts, 1.0 / ts, ts.powi(k as i32))
    } else {
        compose_entries(m, p, Lead::Monic, 1.0, ts, ts.powi(-(k as i32)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p1_maps_equal_the_scalar_ones() {
        let (a, b, c) = ([-1.2, 0.4, 0.1], [0.1, 0.07], [0.5, -0.2]);
        let ts = 0.3;
        let (x, y, z) = shift_to_delta(&a, &b, &c, 1, ts);
        let (x0, y0, z0) = poly::shift_to_delta(&a, &b, &c, ts);
        assert_eq!((x.clone(), y.clone(), z.clone()), (x0, y0, z0));
        let (a1, b1, c1) = delta_to_shift(&x, &y, &z, 1, ts);
        for (u, v) in a1.iter().chain(&b1).chain(&c1).zip(a.iter().chain(&b).chain(&c)) {
            assert!((u - v).abs() < 1e-12);
        }
    }

    #[test]
    fn delta_map_of_a_2x2_polynomial_is_the_substitution() {
        // A(q) = q² I + A1 q + A2; evaluate Ts⁻² A(1 + Ts γ) at a point and compare
        let p = 2;
        let a = [0.3, -0.1, 0.2, -1.1, 0.05, 0.02, -0.04, 0.3];
        let ts = 0.25;
        let (al, _, _) = shift_to_delta(&a, &[], &[], p, ts);
        let g = 0.7;
        let q = 1.0 + ts * g;
        for r in 0..2 {
            for c in 0..2 {
                let id = if r == c { 1.0 } else { 0.0 };
                let lhs = (id * q * q + a[r * 2 + c] * q + a[4 + r * 2 + c]) / (ts * ts);
                let rhs = id * g * g + al[r * 2 + c] * g + al[4 + r * 2 + c];
                assert!((lhs - rhs).abs() < 1e-12, "{lhs} {rhs}");
            }
        }
    }

    #[test]
    fn block_companion_spectrum_is_the_determinant_roots() {
        // det(z I + M) for M = [[a, b], [c, d]]: z² + (a + d) z + (ad - bc)
        let m = [0.3, 0.5, -0.2, 0.1];
        let mut f = [0.0; 4];
        block_companion(&m, 2, 1.0, 0.0, &mut f);
        let mut coef = [0.0; 3];
        poly::charpoly_into(&f, 2, &mut coef, &mut [0.0; 4], &mut [0.0; 4]);
        assert!((coef[1] - 0.4).abs() < 1e-15 && (coef[2] - (0.03 + 0.1)).abs() < 1e-15);
        let mut w = SpectrumWorkspace::new(8);
        assert!(spectrum_inside(&f, 2, Region::Disc(1.0), &mut w));
        // a 6×6 case through the Schur path: A(z) = z³ I + 0.5 I (roots |z| = 0.5^(1/3))
        let mut m3 = vec![0.0; 3 * 4];
        m3[8] = 0.5;
        m3[11] = 0.5;
        let mut f3 = vec![0.0; 36];
        block_companion(&m3, 2, 1.0, 0.0, &mut f3);
        assert!(spectrum_inside(&f3, 6, Region::Disc(0.8), &mut w));
        assert!(!spectrum_inside(&f3, 6, Region::Disc(0.79), &mut w));
        f3[0] = f64::NAN;
        assert!(!spectrum_inside(&f3, 6, Region::Disc(1.0), &mut w));
    }

    #[test]
    fn noise_factor_and_plant() {
        let l = noise_factor(&[4.0, 2.0, 2.0, 5.0], 2).unwrap();
        assert_eq!(l, vec![2.0, 0.0, 1.0, 2.0]);
        assert_eq!(noise_factor(&[0.1], 1).unwrap(), vec![0.1f64.sqrt()]);
        assert!(noise_factor(&[0.0, 0.0, 0.0, 1.0], 2).is_ok());
        assert!(matches!(noise_factor(&[1.0, 2.0, 2.0, 1.0], 2), Err(Error::InvalidValue(_))));
        assert!(matches!(MimoArmaxPlant::new(2, &[1.0; 3], &[1.0; 4], &[]), Err(Error::Shape(_))));
        assert!(matches!(MimoArmaxPlant::new(2, &[], &[], &[]), Err(Error::Shape(_))));
        // a diagonal plant is two SISO plants
        let mut pl = MimoArmaxPlant::new(2, &[-0.5, 0.0, 0.0, 0.3], &[1.0, 0.0, 0.0, 2.0], &[0.2, 0.0, 0.0, 0.0]).unwrap();
        let mut s1 = crate::plant::ArmaxPlant::new(&[-0.5], &[1.0], &[0.2]).unwrap();
        let mut s2 = crate::plant::ArmaxPlant::new(&[0.3], &[2.0], &[0.0]).unwrap();
        use crate::plant::Plant;
        let mut y = [0.0; 2];
        for t in 0..20 {
            let e = [(t as f64 * 0.7).sin(), (t as f64 * 1.3).cos()];
            pl.output(&e, &mut y);
            let (y1, y2) = (s1.output1(e[0]), s2.output1(e[1]));
            assert!((y[0] - y1).abs() < 1e-14 && (y[1] - y2).abs() < 1e-14);
            let u = [(t as f64).cos(), 0.1 * t as f64];
            pl.push_input(&u);
            s1.push_input1(u[0]);
            s2.push_input1(u[1]);
        }
    }
}
