//! DARE / CARE solvers: structure-preserving doubling (SDA), Newton
//! refinement, stability certificates, warm start.
//!
//! Equations (argument order and meaning as `scipy.linalg.solve_discrete_are` /
//! `solve_continuous_are`, i.e. `(a, b, q, r)`):
//!
//! - DARE: `AᵀXA − X − AᵀXB (R + BᵀXB)⁻¹ BᵀXA + Q = 0`
//! - CARE: `AᵀX + XA − X B R⁻¹ Bᵀ X + Q = 0`
//!
//! The returned `X` is the *stabilising* solution: `ρ(A − BK) < 1` with
//! `K = (R + BᵀXB)⁻¹BᵀXA` (DARE), `A − BR⁻¹BᵀX` Hurwitz (CARE). No `X` is
//! returned without a certificate of that (below); where none exists the
//! error is [`Error::NoStabilizingSolution`].
//!
//! # Which path solves what
//!
//! - Compile-time sized data (the adaptive loop's designs): the doubling path below,
//!   unchanged.
//! - Run-time sized data (`DMatrix`): the doubling path first (small single-input data
//!   on fixed-size copies); its answer is returned as is when its relative residual is
//!   at most `1e-13`. Otherwise, when it fails, when `R` is not positive definite (a
//!   singular-`R` DARE), or for a cross term `S` / descriptor `E` ([`dare_general`],
//!   [`care_general`]): the general path of the submodule `general` — reduction to the
//!   standard form, starts from SDA, SDA on `Q + δI` or the matrix sign function, and
//!   Newton on the original data with Bartels–Stewart corrections on the real Schur
//!   form, which also certifies the closed loop (see `riccati/general.rs`).
//!
//! # Cold solve
//!
//! `R = LLᵀ` (Cholesky), `G = BR⁻¹Bᵀ = (L⁻¹Bᵀ)ᵀ(L⁻¹Bᵀ)`. Both equations are
//! put in the standard symplectic form `X = A₀ᵀX(I + G₀X)⁻¹A₀ + H₀`:
//!
//! - DARE: `A₀ = A, G₀ = G, H₀ = Q`.
//! - CARE, Cayley transform with `γ = 1.01·√(‖A‖_F² + ‖G‖_F‖Q‖_F)`:
//!   `A_γ = A − γI`, `W = A_γᵀ + Q A_γ⁻¹ G`, `A₀ = I + 2γ W⁻ᵀ`,
//!   `G₀ = 2γ A_γ⁻¹ G W⁻¹`, `H₀ = 2γ W⁻¹ Q A_γ⁻¹`. `λ ↦ (λ+γ)/(λ−γ)` maps the
//!   open left half plane into the unit disk; `γ > ρ(A)`, so `A_γ` is
//!   invertible.
//!
//! SDA (Chu, Fan, Lin 2005): `W = I + G_kH_k`, `A_{k+1} = A_kW⁻¹A_k`,
//! `G_{k+1} = G_k + A_kW⁻¹G_kA_kᵀ`, `H_{k+1} = H_k + A_kᵀH_kW⁻¹A_k`. `H_k → X`
//! and `A_k → 0` quadratically, at the rate `|λ|^{2^k}` of the pencil
//! eigenvalue `λ` closest to the unit circle. `W⁻¹` is the cofactor inverse for
//! `n ≤ 3`, an LU solve otherwise. Stopping: `‖A_k‖_F ≤ 1e-9` (the remaining
//! increments are `O(‖A_k‖²)`), or `‖H_{k+1} − H_k‖_F ≤ 1e-15‖H_{k+1}‖_F` with
//! `‖A_k‖_F ≤ 1e-6 max(‖A₀‖_F, 1)`. When `H` stalls while `A_k` is still large
//! (`Q = 0` on a mode, a pencil eigenvalue near the boundary) doubling goes on.
//! Overflow of `A_k` (an unstable mode that cannot be moved) or 53 doublings
//! without `A_k → 0` mean no stabilising solution: `2⁵³` doublings resolve a
//! pencil eigenvalue `|λ| ≤ 1 − 2·10⁻¹⁵`, so eigenvalues closer to the
//! boundary than about ten roundoffs count as *on* it.
//!
//! # Newton refinement (Hewer 1971 for the DARE, Kleinman 1968 for the CARE)
//!
//! Correction form: `X ← X + Δ` with `Δ = A_cᵀΔA_c + Res(X)` (Stein,
//! `A_c = A − BK`) or `A_cᵀΔ + ΔA_c + Res(X) = 0` (Lyapunov, `A_c = A − GX`).
//! For `n ≤ 4` the correction is the packed `n(n+1)/2` symmetric Kronecker
//! system, solved on the stack by Gaussian elimination with partial pivoting
//! (Lyapunov directly, no Cayley map). For larger `n` (and whenever the start
//! still has to be proved stabilising) it is squared Smith doubling
//! `Δ ← Δ + A_kᵀΔA_k`, `A_k ← A_k²` of the Stein equation, the Lyapunov
//! equation first mapped by `A_d = (A_c − pI)⁻¹(A_c + pI)`,
//! `C_d = 2p (A_c − pI)⁻ᵀ Res (A_c − pI)⁻¹`, `p = ‖A_c‖_F/√n`.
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
//! ([`Error::NotConverged`]).
//!
//! # Stability certificates
//!
//! - SDA converged with `A_k → 0`: the pencil has no eigenvalue on the unit
//!   circle and `H_k` converges to the stabilising solution.
//! - Smith doubling: `‖A_d^{2^k}‖_F < 1` for some `k` implies `ρ(A_d) < 1`
//!   (the Frobenius norm bounds the spectral radius); powers of a matrix with
//!   `ρ ≥ 1` never get below 1.
//! - `n ≤ 3`: the characteristic polynomial of `A_c`, Jury (Schur–Cohn)
//!   conditions for the DARE, Routh–Hurwitz for the CARE; checked at every
//!   Newton iterate (a few flops).
//! - Newton from a stabilising start stays stabilising (Hewer, Kleinman), so
//!   for `n ≥ 4` only the start needs a certificate.
//!
//! # Relative residual (reported)
//!
//! - DARE: `‖Res‖_F / (‖Q‖_F + ‖AᵀXA‖_F + ‖X‖_F + ‖AᵀXB(R+BᵀXB)⁻¹BᵀXA‖_F)`
//! - CARE: `‖Res‖_F / (‖Q‖_F + 2‖AᵀX‖_F + ‖XGX‖_F)`, with `XGX = FᵀF`,
//!   `F = L⁻¹BᵀX`, and the closed loop from `GX = (L⁻¹Bᵀ)ᵀF` — never from the
//!   explicit `G`, which loses `‖G‖‖X‖²/‖XGX‖` digits on badly scaled data.
//!
//! (0 when the denominator is 0.) For ill-conditioned `R` (cond ≳ 1e8) this
//! double-precision residual is itself noise at the 1e-10 level.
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
//!
//! Two entry points, [`dare`] and [`care`], generic over nalgebra `Dim`: one
//! implementation serves allocation-free `SMatrix` data and `DMatrix` data (`n ≤ 4`,
//! `m = 1` dispatched to fixed size), with or without a warm start, and both return a
//! [`Solution`] in the caller's matrix type.
//!
//! References: E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, *Linear Algebra Appl.* 396
//! (2005) 55–80 (SDA); G. A. Hewer, *IEEE TAC* 16 (1971) 382–384; D. L.
//! Kleinman, *IEEE TAC* 13 (1968) 114–115.

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DefaultAllocator, Dim, Dyn, OMatrix, OVector, SMatrix, U1};

use crate::{Error, Result};

mod general;
pub mod small;

/// Solution of a Riccati equation, in the caller's matrix type (`DMatrix` by default,
/// an `SMatrix` for fixed sizes).
#[derive(Debug, Clone)]
pub struct Solution<D: Dim = Dyn>
where
    DefaultAllocator: Allocator<D, D>,
{
    /// The stabilising solution `X` (symmetric, `n × n`).
    pub x: OMatrix<f64, D, D>,
    /// Relative residual (see module docs).
    pub residual: f64,
    /// SDA doublings + Newton steps taken.
    pub iterations: usize,
}

/// Allocator bounds needed for state dimension `D` and input dimension `M`.
pub trait RiccatiDims<D: Dim, M: Dim>:
    Allocator<D, D> + Allocator<D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<M>
{
}
impl<D: Dim, M: Dim, T> RiccatiDims<D, M> for T where
    T: Allocator<D, D> + Allocator<D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<M>
{
}

const SDA_MAX: usize = 53;
const SDA_TOL: f64 = 1e-15;
const SDA_A_TOL: f64 = 1e-18;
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
const NEWTON_MAX_WARM: usize = 12;
const NEWTON_MAX: usize = 50;
const ACCEPT: f64 = 1e-8;
const SMITH_MAX: usize = 64;
const SMITH_MAX_FALLBACK: usize = 53;

// ---------------------------------------------------------------- small dense LU

/// LU factorisation with partial pivoting, generic over the dimension.
struct Lu<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    lu: OMatrix<f64, D, D>,
    piv: OVector<usize, D>,
}

impl<D: Dim> Lu<D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    /// `None` when a pivot is exactly zero or non-finite.
    fn new(mut a: OMatrix<f64, D, D>) -> Option<Self> {
        let (d, _) = a.shape_generic();
        let n = d.value();
        let mut piv = OVector::<usize, D>::from_element_generic(d, U1, 0);
        for k in 0..n {
            let mut p = k;
            let mut best = a[(k, k)].abs();
            for i in k + 1..n {
                let v = a[(i, k)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return None;
            }
            piv[k] = p;
            if p != k {
                a.swap_rows(k, p);
            }
            let inv = 1.0 / a[(k, k)];
            for i in k + 1..n {
                a[(i, k)] *= inv;
            }
            for j in k + 1..n {
                let akj = a[(k, j)];
                if akj != 0.0 {
                    for i in k + 1..n {
                        let l = a[(i, k)];
                        a[(i, j)] -= l * akj;
                    }
                }
            }
        }
        Some(Lu { lu: a, piv })
    }

    /// `B ← A⁻¹B`.
    fn solve_mut<C: Dim>(&self, b: &mut OMatrix<f64, D, C>)
    where
        DefaultAllocator: Allocator<D, C>,
    {
        let n = self.lu.nrows();
        let nc = b.ncols();
        for k in 0..n {
            let p = self.piv[k];
            if p != k {
                b.swap_rows(k, p);
            }
        }
        for c in 0..nc {
            // L y = b (unit lower)
            for k in 0..n {
                let bk = b[(k, c)];
                if bk != 0.0 {
                    for i in k + 1..n {
                        b[(i, c)] -= self.lu[(i, k)] * bk;
                    }
                }
            }
            // U x = y
            for k in (0..n).rev() {
                let xk = b[(k, c)] / self.lu[(k, k)];
                b[(k, c)] = xk;
                for i in 0..k {
                    b[(i, c)] -= self.lu[(i, k)] * xk;
                }
            }
        }
    }

    /// `B ← A⁻ᵀB`.
    fn solve_tr_mut<C: Dim>(&self, b: &mut OMatrix<f64, D, C>)
    where
        DefaultAllocator: Allocator<D, C>,
    {
        let n = self.lu.nrows();
        let nc = b.ncols();
        for c in 0..nc {
            // Uᵀ y = b
            for k in 0..n {
                let mut s = b[(k, c)];
                for i in 0..k {
                    s -= self.lu[(i, k)] * b[(i, c)];
                }
                b[(k, c)] = s / self.lu[(k, k)];
            }
            // Lᵀ z = y
            for k in (0..n).rev() {
                let mut s = b[(k, c)];
                for i in k + 1..n {
                    s -= self.lu[(i, k)] * b[(i, c)];
                }
                b[(k, c)] = s;
            }
        }
        for k in (0..n).rev() {
            let p = self.piv[k];
            if p != k {
                b.swap_rows(k, p);
            }
        }
    }
}

// ---------------------------------------------------------------- helpers

fn symmetrize<D: Dim>(m: &mut OMatrix<f64, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = m.nrows();
    for j in 0..n {
        for i in j + 1..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

fn all_finite<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> bool
where
    DefaultAllocator: Allocator<R, C>,
{
    m.iter().all(|v| v.is_finite())
}

fn check_finite<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>, name: &str) -> Result<()>
where
    DefaultAllocator: Allocator<R, C>,
{
    if all_finite(m) {
        Ok(())
    } else {
        Err(Error::NonFinite(format!("{name} contains NaN or infinity")))
    }
}

fn check_symmetric<D: Dim>(m: &OMatrix<f64, D, D>, name: &str) -> Result<()>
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

/// Squared Smith doubling for `Δ = AᵀΔA + C`. `None` if `A` is not provably
/// Schur-stable within `max_sq` squarings (see module docs).
fn smith<D: Dim>(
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

/// Validate `Q`, `R` and form `G = BR⁻¹Bᵀ`.
fn validate_and_g<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
) -> Result<(OMatrix<f64, D, D>, OMatrix<f64, M, D>)>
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

// ---------------------------------------------------------------- small direct solves

/// Largest `n` for which Newton corrections use the direct symmetric
/// Kronecker system (`n(n+1)/2 ≤ 10` unknowns, on the stack).
const DIRECT_MAX: usize = 4;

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
fn stein_direct<D: Dim>(a: &OMatrix<f64, D, D>, c: &OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    sym_direct_any(a, c, true)
}

/// Direct solve of the Lyapunov equation `AᵀΔ + ΔA + C = 0` (C symmetric, n ≤ 4).
fn lyap_direct<D: Dim>(a: &OMatrix<f64, D, D>, c: &OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    sym_direct_any(a, c, false)
}

/// Closed-form stability test of `A` for `n ≤ 3` from its characteristic
/// polynomial: Schur–Cohn/Jury (`discrete`) or Routh–Hurwitz. `None` for
/// larger `n`.
fn stable_closed_form<D: Dim>(a: &OMatrix<f64, D, D>, discrete: bool) -> Option<bool>
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    let ok = match n {
        1 => {
            let l = a[(0, 0)];
            if discrete { l.abs() < 1.0 } else { l < 0.0 }
        }
        2 => {
            // λ² − tλ + d
            let t = a[(0, 0)] + a[(1, 1)];
            let d = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
            if discrete { d.abs() < 1.0 && t.abs() < 1.0 + d } else { t < 0.0 && d > 0.0 }
        }
        3 => {
            // λ³ + c2λ² + c1λ + c0
            let m = |i: usize, j: usize| a[(i, j)];
            let t = m(0, 0) + m(1, 1) + m(2, 2);
            let minors = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0) + m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0)
                + m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1);
            let det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1))
                - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
                + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
            let (c2, c1, c0) = (-t, minors, -det);
            if discrete {
                // Jury: p(1) > 0, −p(−1) > 0, |c0| < 1, |c0² − 1| > |c0c2 − c1|
                let p1 = 1.0 + c2 + c1 + c0;
                let pm1 = -1.0 + c2 - c1 + c0;
                p1 > 0.0 && -pm1 > 0.0 && c0.abs() < 1.0 && (c0 * c0 - 1.0).abs() > (c0 * c2 - c1).abs()
            } else {
                c2 > 0.0 && c0 > 0.0 && c2 * c1 > c0
            }
        }
        _ => return None,
    };
    Some(ok)
}

// ---------------------------------------------------------------- problems

/// Residual, closed loop and relative residual at an iterate.
struct Eval<D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    rel: f64,
    res: OMatrix<f64, D, D>,
    ac: OMatrix<f64, D, D>,
}

/// What the Newton loop needs from DARE / CARE.
trait Equation<D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    const DISCRETE: bool;
    /// Relative residual, residual and closed loop at `x`. `None` if a needed
    /// factorisation is singular.
    fn eval(&self, x: &OMatrix<f64, D, D>) -> Option<Eval<D>>;
    /// Newton correction `Δ` from an evaluation. With `prove`, by Smith
    /// doubling, which also proves closed-loop stability (`None` if it cannot);
    /// otherwise a direct solve for `n ≤ 4`.
    fn correction(&self, ev: Eval<D>, prove: bool) -> Option<OMatrix<f64, D, D>>;
    /// The matrix whose Schur stability is the closed loop's stability
    /// (`A_c` itself, or its Cayley map for CARE).
    fn stein_matrix(&self, ac: OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>;
}

/// Stability proof for the closed loop at `x`: `‖A_d^{2^k}‖_F` reaches roundoff
/// level within `max_sq` squarings (see module docs).
fn proved_stable<D: Dim, E: Equation<D>>(eq: &E, x: &OMatrix<f64, D, D>, max_sq: usize) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let Some(ev) = eq.eval(x) else { return false };
    let Some(mut ak) = eq.stein_matrix(ev.ac) else { return false };
    for _ in 0..max_sq {
        let na = ak.norm();
        if !na.is_finite() || na > 1e150 {
            return false;
        }
        if na * na <= 0.25 * f64::EPSILON {
            return true;
        }
        ak = &ak * &ak;
    }
    false
}

struct Dare<'a, D: Dim, M: Dim>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    a: &'a OMatrix<f64, D, D>,
    b: &'a OMatrix<f64, D, M>,
    q: &'a OMatrix<f64, D, D>,
    r: &'a OMatrix<f64, M, M>,
}

impl<D: Dim, M: Dim> Equation<D> for Dare<'_, D, M>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    const DISCRETE: bool = true;
    fn eval(&self, x: &OMatrix<f64, D, D>) -> Option<Eval<D>> {
        let xa = x * self.a;
        let xb = x * self.b;
        let s = self.r + self.b.tr_mul(&xb); // R + BᵀXB
        let bxa = xb.tr_mul(self.a); // BᵀXA
        let mut k = bxa.clone();
        if s.nrows() == 1 {
            let s00 = s[(0, 0)];
            if !(s00 != 0.0) || !s00.is_finite() {
                return None;
            }
            k /= s00;
        } else {
            Lu::new(s)?.solve_mut(&mut k); // K = (R + BᵀXB)⁻¹BᵀXA
        }
        let term = bxa.tr_mul(&k);
        let axa = self.a.tr_mul(&xa);
        let mut res = &axa - x - &term + self.q;
        symmetrize(&mut res);
        let den = self.q.norm() + axa.norm() + x.norm() + term.norm();
        let rel = if den > 0.0 { res.norm() / den } else { res.norm() };
        let ac = self.a - self.b * &k;
        Some(Eval { rel, res, ac })
    }
    fn correction(&self, ev: Eval<D>, prove: bool) -> Option<OMatrix<f64, D, D>> {
        // Hewer: Δ = A_cᵀΔA_c + Res(X)
        if !prove && ev.ac.nrows() <= DIRECT_MAX {
            if let Some(d) = stein_direct(&ev.ac, &ev.res) {
                return Some(d);
            }
        }
        smith(ev.ac, ev.res, SMITH_MAX)
    }
    fn stein_matrix(&self, ac: OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>> {
        Some(ac)
    }
}

struct Care<'a, D: Dim, M: Dim>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    a: &'a OMatrix<f64, D, D>,
    /// `L⁻¹Bᵀ` with `R = LLᵀ`: `XGX = FᵀF`, `GX = (L⁻¹Bᵀ)ᵀF` with `F = L⁻¹BᵀX`,
    /// which keeps the residual accurate when `‖G‖‖X‖² ≫ ‖XGX‖`
    lbt: &'a OMatrix<f64, M, D>,
    q: &'a OMatrix<f64, D, D>,
}

impl<D: Dim, M: Dim> Equation<D> for Care<'_, D, M>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    const DISCRETE: bool = false;
    fn eval(&self, x: &OMatrix<f64, D, D>) -> Option<Eval<D>> {
        let xa = x * self.a;
        let f = self.lbt * x; // F = L⁻¹BᵀX
        let xgx = f.tr_mul(&f);
        let gx = self.lbt.tr_mul(&f);
        let mut res = xa.transpose() + &xa - &xgx + self.q;
        symmetrize(&mut res);
        let den = self.q.norm() + 2.0 * xa.norm() + xgx.norm();
        let rel = if den > 0.0 { res.norm() / den } else { res.norm() };
        let ac = self.a - gx; // closed loop A − GX
        Some(Eval { rel, res, ac })
    }
    fn correction(&self, ev: Eval<D>, prove: bool) -> Option<OMatrix<f64, D, D>> {
        // Kleinman: A_cᵀΔ + ΔA_c + Res(X) = 0
        let (d, _) = ev.ac.shape_generic();
        let n = d.value();
        if !prove && n <= DIRECT_MAX {
            if let Some(dx) = lyap_direct(&ev.ac, &ev.res) {
                return Some(dx);
            }
        }
        let (ad, cd) = lyap_to_stein(ev.ac, ev.res)?;
        smith(ad, cd, SMITH_MAX)
    }
    fn stein_matrix(&self, ac: OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>> {
        let (d, _) = ac.shape_generic();
        Some(lyap_to_stein(ac, OMatrix::<f64, D, D>::zeros_generic(d, d))?.0)
    }
}

/// Cayley map of `A_cᵀΔ + ΔA_c + C = 0` to the Stein form `Δ = A_dᵀΔA_d + C_d`
/// with shift `p = ‖A_c‖_F/√n`.
fn lyap_to_stein<D: Dim>(
    ac: OMatrix<f64, D, D>,
    res: OMatrix<f64, D, D>,
) -> Option<(OMatrix<f64, D, D>, OMatrix<f64, D, D>)>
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

enum NewtonFail {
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
fn newton<D: Dim, E: Equation<D>>(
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

/// SDA on the standard symplectic form. Returns (X, doublings).
fn sda<D: Dim>(
    mut ak: OMatrix<f64, D, D>,
    mut gk: OMatrix<f64, D, D>,
    mut hk: OMatrix<f64, D, D>,
) -> std::result::Result<(OMatrix<f64, D, D>, usize), String>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (d, _) = ak.shape_generic();
    let a0n2 = ak.norm_squared().max(1.0);
    let n = d.value();
    for it in 1..=SDA_MAX {
        let w = OMatrix::<f64, D, D>::identity_generic(d, d) + &gk * &hk;
        let (z1, z2) = if n <= 3 {
            // closed-form inverse (nalgebra: cofactors for n ≤ 3)
            let Some(wi) = w.try_inverse().filter(|m| all_finite(m)) else {
                return Err("I + G_k H_k became singular in the doubling iteration".into());
            };
            (&wi * &ak, &wi * &gk)
        } else {
            let Some(lu) = Lu::new(w) else {
                return Err("I + G_k H_k became singular in the doubling iteration".into());
            };
            let mut z1 = ak.clone();
            lu.solve_mut(&mut z1); // W⁻¹A_k
            let mut z2 = gk.clone();
            lu.solve_mut(&mut z2); // W⁻¹G_k
            (z1, z2)
        };
        let dh = ak.tr_mul(&(&hk * &z1));
        gk += &ak * z2 * ak.transpose();
        symmetrize(&mut gk);
        hk += &dh;
        symmetrize(&mut hk);
        ak = &ak * z1;
        let hn2 = hk.norm_squared();
        // the next increment is O(‖A_{k+1}‖²): stop one doubling early when
        // that is below roundoff
        let an2 = ak.norm_squared();
        if !hn2.is_finite() || !an2.is_finite() || !gk.norm_squared().is_finite() {
            return Err("the doubling iteration diverged: unstabilisable or undetectable data, or a solution that overflows float64".into());
        }
        if an2 > 1e300 {
            return Err("the doubling iteration diverged: unstabilisable or undetectable data, or a solution that overflows float64".into());
        }
        // Converged when A_k is negligible (the remaining increments are
        // O(‖A_k‖²)), or when H stopped moving *and* A_k is small. H can stall
        // while A_k still decays slowly (Q = 0 on a mode, or a pencil
        // eigenvalue close to the boundary): then keep doubling — A_k → 0
        // certifies the result, A_k growing (overflow) or SDA_MAX steps mean
        // no stabilising solution.
        if an2 * an2 <= SDA_A_TOL * SDA_A_TOL
            || (dh.norm_squared() <= SDA_TOL * SDA_TOL * hn2 && an2 <= 1e-12 * a0n2)
        {
            return Ok((hk, it));
        }
    }
    Err(format!(
        "the doubling iteration did not converge in {SDA_MAX} steps: eigenvalues on or near \
         the unit circle / imaginary axis, or the data are not stabilisable/detectable"
    ))
}

/// Cayley transform of the CARE data to the standard symplectic form.
fn cayley<D: Dim>(
    a: &OMatrix<f64, D, D>,
    g: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
) -> Option<(OMatrix<f64, D, D>, OMatrix<f64, D, D>, OMatrix<f64, D, D>)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let gamma = 1.01 * (a.norm_squared() + g.norm() * q.norm()).sqrt().max(f64::MIN_POSITIVE.sqrt());
    cayley_with(a, g, q, gamma)
}

/// [`cayley`] with a given shift `γ` (the general path computes `γ` without the
/// overflow of `‖G‖_F‖Q‖_F`).
fn cayley_with<D: Dim>(
    a: &OMatrix<f64, D, D>,
    g: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
    gamma: f64,
) -> Option<(OMatrix<f64, D, D>, OMatrix<f64, D, D>, OMatrix<f64, D, D>)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (d, _) = a.shape_generic();
    let n = d.value();
    if !gamma.is_finite() {
        return None;
    }
    let mut ag = a.clone();
    for i in 0..n {
        ag[(i, i)] -= gamma; // A_γ = A − γI
    }
    let lu_a = Lu::new(ag.clone())?;
    let mut aig = g.clone();
    lu_a.solve_mut(&mut aig); // A_γ⁻¹G
    let mut y = q.clone();
    lu_a.solve_tr_mut(&mut y); // A_γ⁻ᵀQ = (QA_γ⁻¹)ᵀ
    let w = ag.transpose() + q * &aig; // W = A_γᵀ + QA_γ⁻¹G
    let lu_w = Lu::new(w)?;
    let mut winv = OMatrix::<f64, D, D>::identity_generic(d, d);
    lu_w.solve_mut(&mut winv);
    let mut a0 = winv.transpose() * (2.0 * gamma);
    for i in 0..n {
        a0[(i, i)] += 1.0; // A₀ = I + 2γW⁻ᵀ
    }
    let mut h0 = y.transpose();
    lu_w.solve_mut(&mut h0);
    h0 *= 2.0 * gamma; // H₀ = 2γW⁻¹QA_γ⁻¹
    symmetrize(&mut h0);
    let mut g0 = aig * winv * (2.0 * gamma); // G₀ = 2γA_γ⁻¹GW⁻¹
    symmetrize(&mut g0);
    Some((a0, g0, h0))
}

fn delta_shift<D: Dim>(q: &OMatrix<f64, D, D>, g: &OMatrix<f64, D, D>) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, _) = q.shape_generic();
    let gn = g.norm();
    let delta = 1e-2 * q.norm() + if gn > 0.0 { 1e-4 / gn } else { 1e-4 };
    q + OMatrix::<f64, D, D>::identity_generic(d, d) * delta
}

// ---------------------------------------------------------------- generic drivers

/// DARE driver (any `Dim`, shapes already checked). Returns (X, relative residual, iterations).
fn dare_core<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<(OMatrix<f64, D, D>, f64, usize)>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let (g, _) = validate_and_g(a, b, q, r)?;
    let mut qs = q.clone();
    symmetrize(&mut qs);
    let eq = Dare { a, b, q: &qs, r };
    if let Some(x0) = x0 {
        check_finite(x0, "x0")?;
        let mut xs = x0.clone();
        symmetrize(&mut xs);
        if let Ok(sol) = newton(&eq, xs, NEWTON_MAX_WARM, false) {
            return Ok(sol);
        }
    }
    solve_cold(&eq, a.clone(), g.clone(), qs.clone(), || Some((a.clone(), g.clone(), delta_shift(&qs, &g))))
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
        Ok((x, its)) => match newton(eq, x, NEWTON_MAX, true) {
            Ok((x, rel, s)) => return Ok((x, rel, its + s)),
            Err(NewtonFail::NotConverged(rel)) => {
                return Err(Error::NotConverged(format!(
                    "Newton refinement stalled at relative residual {rel:.3e} (> {ACCEPT:.0e})"
                )))
            }
            Err(NewtonFail::NotStabilising) => {
                "the doubling iteration converged to a non-stabilising solution".to_string()
            }
        },
        Err(msg) => msg,
    };
    // Fallback: stabilising start from the shifted data Q + δI, Newton on the original.
    if let Some((a1, g1, h1)) = shifted() {
        if let Ok((x, its)) = sda(a1, g1, h1) {
            if let Ok((x, rel, s)) = newton(eq, x, NEWTON_MAX, false) {
                if proved_stable(eq, &x, SMITH_MAX_FALLBACK) {
                    return Ok((x, rel, its + s));
                }
            }
        }
    }
    Err(Error::NoStabilizingSolution(format!("no stabilising solution: {first}")))
}

/// CARE driver (any `Dim`, shapes already checked). Returns (X, relative residual, iterations).
fn care_core<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<(OMatrix<f64, D, D>, f64, usize)>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    let (g, lbt) = validate_and_g(a, b, q, r)?;
    let mut qs = q.clone();
    symmetrize(&mut qs);
    let eq = Care { a, lbt: &lbt, q: &qs };
    if let Some(x0) = x0 {
        check_finite(x0, "x0")?;
        let mut xs = x0.clone();
        symmetrize(&mut xs);
        if let Ok(sol) = newton(&eq, xs, NEWTON_MAX_WARM, false) {
            return Ok(sol);
        }
    }
    let Some((a0, g0, h0)) = cayley(a, &g, &qs) else {
        return Err(Error::NoStabilizingSolution(
            "the Cayley transform is singular (eigenvalues on the imaginary axis?)".into(),
        ));
    };
    solve_cold(&eq, a0, g0, h0, || cayley(a, &g, &delta_shift(&qs, &g)))
}

// ---------------------------------------------------------------- public API

/// Shapes of the data (argument names as in `scipy.linalg.solve_discrete_are`).
#[inline]
fn check_shapes<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<()>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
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
fn check_care_r<M: Dim>(r: &OMatrix<f64, M, M>) -> Result<()>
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
    let d = DMatrix::from_iterator(m, m, r.iter().map(|v| v / big)); // scaled: no overflow
    let norm1 = (0..m).map(|j| d.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    let Some(svd) = d.try_svd(false, false, f64::EPSILON, 10_000) else {
        return Ok(());
    };
    let smin = svd.singular_values.min();
    if smin < f64::EPSILON * norm1 {
        return Err(Error::InvalidValue(format!(
            "r is numerically singular (smallest singular value {:.3e} below ε‖R‖₁ = {:.3e}): a CARE needs R⁻¹",
            smin * big,
            f64::EPSILON * norm1 * big
        )));
    }
    Ok(())
}

/// Which equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Dare,
    Care,
}

type Raw<D> = (OMatrix<f64, D, D>, f64, usize);

fn solve_core<D: Dim, M: Dim>(
    kind: Kind,
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<Raw<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    match kind {
        Kind::Dare => dare_core(a, b, q, r, x0),
        Kind::Care => care_core(a, b, q, r, x0),
    }
}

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
/// single-input data, [`dare_core`]/[`care_core`] otherwise — whose answer is returned
/// as is when its residual is at most [`FAST_ACCEPT`] (so the loop's designs do not
/// change); otherwise, or when it finds no solution, the general path ([`general`]),
/// warm-started from the doubling answer if there is one.
fn on_general<D: Dim, M: Dim>(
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
            Err(e @ (Error::NoStabilizingSolution(_) | Error::NotConverged(_))) => fast_err = Some(e),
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
        (_, e @ Error::NoStabilizingSolution(_)) if e.to_string().contains("overflow") => e,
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
fn solve_general(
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

/// Stabilising solution of the general DARE
/// `AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0` (SciPy's `s=`, `e=`):
/// `R` may be singular as long as `R + BᵀXB` is positive definite at the solution, `E`
/// must be nonsingular. The closed loop `E⁻¹(A − BK)`, `K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ)`, is
/// Schur stable. Method: [`general`] (reduction to the standard form for the cold start,
/// Newton with Bartels–Stewart corrections on the original data).
pub fn dare_general(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    x0: Option<&DMatrix<f64>>,
) -> Result<Solution<Dyn>> {
    if s.is_none() && e.is_none() {
        return dare(a, b, q, r, x0);
    }
    solve_general(Kind::Dare, a, b, q, r, s, e, x0)
}

/// Stabilising solution of the general CARE
/// `AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0` (`R` positive definite, `E`
/// nonsingular); the closed loop `E⁻¹(A − BK)`, `K = R⁻¹(BᵀXE + Sᵀ)`, is Hurwitz.
pub fn care_general(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    x0: Option<&DMatrix<f64>>,
) -> Result<Solution<Dyn>> {
    if s.is_none() && e.is_none() {
        return care(a, b, q, r, x0);
    }
    solve_general(Kind::Care, a, b, q, r, s, e, x0)
}

/// Stabilising solution of the DARE `AᵀXA − X − AᵀXB(R+BᵀXB)⁻¹BᵀXA + Q = 0`.
///
/// Any nalgebra dimensions: `SMatrix` data are solved without allocating, `DMatrix`
/// data with `n ≤ 4`, `m = 1` on fixed-size copies (same arithmetic). With `x0`, Newton
/// runs from `x0` if it stabilises the data, else the cold solve (module docs).
#[inline]
pub fn dare<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    check_shapes(a, b, q, r, x0)?;
    if D::try_to_usize().is_none() {
        return on_general(Kind::Dare, a, b, q, r, x0);
    }
    let (x, residual, iterations) = dare_core(a, b, q, r, x0)?;
    Ok(Solution { x, residual, iterations })
}

/// Stabilising solution of the CARE `AᵀX + XA − XBR⁻¹BᵀX + Q = 0`; dimensions and warm
/// start (Newton–Kleinman from `x0`) as for [`dare`].
#[inline]
pub fn care<D: Dim, M: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    x0: Option<&OMatrix<f64, D, D>>,
) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    check_shapes(a, b, q, r, x0)?;
    check_care_r(r)?;
    if D::try_to_usize().is_none() {
        return on_general(Kind::Care, a, b, q, r, x0);
    }
    let (x, residual, iterations) = care_core(a, b, q, r, x0)?;
    Ok(Solution { x, residual, iterations })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{dmatrix, matrix, DMatrix};

    #[test]
    fn scalar_dare_closed_form() {
        // a x a − x − a²x²/(r + x) + q = 0 with a=2, r=1, q=1: x² − 4x − 1 = 0 → x = 2 + √5
        let s = dare(&dmatrix![2.0], &dmatrix![1.0], &dmatrix![1.0], &dmatrix![1.0], None).unwrap();
        assert!((s.x[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-13, "{}", s.x);
        assert!(s.residual < 1e-14);
    }

    #[test]
    fn scalar_care_closed_form() {
        // 2ax − x²/r + q = 0, a=1, r=1, q=1: x = 1 + √2
        let s = care(&dmatrix![1.0], &dmatrix![1.0], &dmatrix![1.0], &dmatrix![1.0], None).unwrap();
        assert!((s.x[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-13, "{}", s.x);
    }

    #[test]
    fn zero_q_unstable_a_uses_fallback() {
        // DARE a=2, q=0: x = 3 (stabilising), SDA alone gives 0
        let s = dare(&dmatrix![2.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None).unwrap();
        assert!((s.x[(0, 0)] - 3.0).abs() < 1e-12, "{}", s.x);
        // CARE a=1, q=0: x = 2
        let s = care(&dmatrix![1.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None).unwrap();
        assert!((s.x[(0, 0)] - 2.0).abs() < 1e-12, "{}", s.x);
    }

    #[test]
    fn no_stabilising_solution() {
        let a = dmatrix![2.0, 0.0; 0.0, 0.5];
        let b = dmatrix![0.0; 1.0];
        let q = DMatrix::identity(2, 2);
        let r = dmatrix![1.0];
        assert!(matches!(dare(&a, &b, &q, &r, None), Err(Error::NoStabilizingSolution(_))));
        let a = dmatrix![1.0, 0.0; 0.0, -1.0];
        assert!(matches!(care(&a, &b, &q, &r, None), Err(Error::NoStabilizingSolution(_))));
        // unit circle, q = 0: x = 0 is the only solution, closed loop 1
        assert!(matches!(
            dare(&dmatrix![1.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None),
            Err(Error::NoStabilizingSolution(_))
        ));
        assert!(matches!(
            care(&dmatrix![0.0], &dmatrix![1.0], &dmatrix![0.0], &dmatrix![1.0], None),
            Err(Error::NoStabilizingSolution(_))
        ));
    }

    #[test]
    fn bad_input() {
        let i2 = DMatrix::<f64>::identity(2, 2);
        let b = dmatrix![0.0; 1.0];
        assert!(matches!(dare(&i2, &b, &i2, &dmatrix![-1.0], None), Err(Error::InvalidValue(_))));
        assert!(matches!(dare(&i2, &b, &dmatrix![1.0, 2.0; 0.0, 1.0], &dmatrix![1.0], None), Err(Error::InvalidValue(_))));
        assert!(matches!(dare(&i2, &b, &i2, &i2, None), Err(Error::Shape(_))));
        assert!(matches!(care(&i2, &b, &i2, &dmatrix![f64::NAN], None), Err(Error::NonFinite(_))));
    }

    #[test]
    fn fixed_matches_dynamic_and_warm() {
        let a = matrix![1.1, 0.3; -0.2, 0.9];
        let b = matrix![0.0; 1.0];
        let q = matrix![1.0, 0.0; 0.0, 0.5];
        let r = matrix![0.1];
        let s = dare(&a, &b, &q, &r, None).unwrap();
        let x = s.x;
        assert!(s.residual < 1e-14);
        let dx = dare(&DMatrix::from_column_slice(2, 2, a.as_slice()), &DMatrix::from_column_slice(2, 1, b.as_slice()),
            &DMatrix::from_column_slice(2, 2, q.as_slice()), &DMatrix::from_column_slice(1, 1, r.as_slice()), None).unwrap();
        // the dynamic data go through the same fixed-size code: identical bits
        assert_eq!(DMatrix::from_column_slice(2, 2, x.as_slice()), dx.x);
        let a2 = a * 1.001;
        let xc = dare(&a2, &b, &q, &r, None).unwrap().x;
        let w = dare(&a2, &b, &q, &r, Some(&x)).unwrap();
        assert!((xc - w.x).norm() < 1e-12 * xc.norm() && w.residual < 1e-13 && w.iterations <= 3, "{}", w.iterations);
        let ac = a - SMatrix::<f64, 2, 2>::identity();
        let c = care(&ac, &b, &q, &r, None).unwrap();
        assert!(c.residual < 1e-14);
        let cw = care(&ac, &b, &q, &r, Some(&c.x)).unwrap();
        assert!((cw.x - c.x).norm() < 1e-13 * c.x.norm() && cw.iterations == 0);
        // shapes are checked for every dimension type, warm start included
        assert!(matches!(dare(&DMatrix::<f64>::identity(2, 2), &DMatrix::<f64>::zeros(2, 1), &DMatrix::<f64>::identity(2, 2),
            &DMatrix::<f64>::identity(1, 1), Some(&DMatrix::<f64>::identity(3, 3))), Err(Error::Shape(_))));
    }

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn closed_form_stability_matches_eigenvalues() {
        let mut s = 42u64;
        for n in 1..=3usize {
            for trial in 0..3000 {
                let scale = 0.5 + 3.0 * (trial as f64 / 3000.0);
                let a = DMatrix::from_fn(n, n, |_, _| scale * lcg(&mut s));
                // reference: nalgebra's real Schur eigenvalues
                let ev = a.clone().complex_eigenvalues();
                let rho = ev.iter().map(|z| libm::hypot(z.re, z.im)).fold(0.0, f64::max);
                let re = ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
                if (rho - 1.0).abs() > 1e-9 {
                    assert_eq!(stable_closed_form(&a, true), Some(rho < 1.0), "{a} rho {rho}");
                }
                if re.abs() > 1e-9 {
                    assert_eq!(stable_closed_form(&a, false), Some(re < 0.0), "{a} re {re}");
                }
            }
        }
        assert_eq!(stable_closed_form(&DMatrix::<f64>::identity(4, 4), true), None);
    }

    #[test]
    fn direct_stein_lyapunov_match_smith() {
        let mut s = 7u64;
        for n in 1..=4usize {
            for _ in 0..50 {
                let a = DMatrix::from_fn(n, n, |_, _| 0.6 * lcg(&mut s));
                let l = DMatrix::from_fn(n, n, |_, _| lcg(&mut s));
                let c = &l * l.transpose();
                let x = stein_direct(&a, &c).unwrap();
                // residual of the equation itself, and Smith doubling agrees
                let r = &x - a.transpose() * &x * &a - &c;
                assert!(r.norm() < 1e-13 * (1.0 + x.norm()), "{r}");
                if a.clone().complex_eigenvalues().iter().all(|z| libm::hypot(z.re, z.im) < 0.95) {
                    let xs = smith(a.clone(), c.clone(), 64).unwrap();
                    assert!((&x - xs).norm() < 1e-11 * x.norm());
                }
                let ah = &a - DMatrix::identity(n, n) * 2.0; // Hurwitz
                let y = lyap_direct(&ah, &c).unwrap();
                let r = ah.transpose() * &y + &y * &ah + &c;
                assert!(r.norm() < 1e-13 * (1.0 + y.norm()), "{r}");
            }
        }
    }

    #[test]
    fn warm_equals_cold_on_direct_path() {
        // n = 2..4 go through the packed Kronecker solves; the warm start
        // (Newton from the solution for A) must land on the cold answer to
        // roundoff, with a roundoff-level residual (was 8.6e-11 / 2.4e-12 at
        // n = 4 with the old 5e-14 stopping rule)
        let mut s = 23u64;
        let (mut worst_d, mut worst_r, mut count) = (0.0f64, 0.0f64, 0usize);
        for n in 2..=4usize {
            for _ in 0..200 {
                let a = DMatrix::from_fn(n, n, |i, j| if i == j { 0.3 } else { 0.0 } + 0.8 * lcg(&mut s));
                let b = DMatrix::from_fn(n, 1, |_, _| lcg(&mut s));
                let q = DMatrix::<f64>::identity(n, n);
                let r = dmatrix![0.1];
                let (Ok(y0), Ok(c)) = (care(&a, &b, &q, &r, None), care(&(&a * 1.001), &b, &q, &r, None)) else { continue };
                if c.x.norm() > 1e3 {
                    continue; // nearly uncontrollable draw: ill-conditioned, not this test's subject
                }
                let w = care(&(&a * 1.001), &b, &q, &r, Some(&y0.x)).unwrap();
                worst_d = worst_d.max((&w.x - &c.x).norm() / c.x.norm());
                worst_r = worst_r.max(w.residual);
                let ad = &a * 0.9;
                let (Ok(x0), Ok(c)) = (dare(&ad, &b, &q, &r, None), dare(&(&ad * 1.001), &b, &q, &r, None)) else { continue };
                if c.x.norm() > 1e3 {
                    continue;
                }
                let w = dare(&(&ad * 1.001), &b, &q, &r, Some(&x0.x)).unwrap();
                worst_d = worst_d.max((&w.x - &c.x).norm() / c.x.norm());
                worst_r = worst_r.max(w.residual);
                count += 1;
            }
        }
        eprintln!("warm = cold: {count} problems, worst diff {worst_d:.2e}, worst residual {worst_r:.2e}");
        assert!(count > 300 && worst_d < 1e-12 && worst_r < 1e-14, "{count} diff {worst_d:.2e} residual {worst_r:.2e}");
    }

    #[test]
    fn small_dispatch_equals_dynamic_path() {
        let mut s = 11u64;
        for n in 1..=5usize {
            let a = DMatrix::from_fn(n, n, |i, j| if i == j { 1.05 } else { 0.0 } + 0.4 * lcg(&mut s));
            let b = DMatrix::from_fn(n, 1, |_, _| lcg(&mut s));
            let q = DMatrix::<f64>::identity(n, n);
            let r = dmatrix![0.1];
            let x1 = dare(&a, &b, &q, &r, None).unwrap();
            let x2 = solve_core(Kind::Dare, &a, &b, &q, &r, None).map(|(x, residual, iterations)| Solution { x, residual, iterations }).unwrap();
            assert!((&x1.x - &x2.x).norm() <= 1e-12 * x1.x.norm());
            let ac = &a - DMatrix::identity(n, n) * 1.25;
            let y1 = care(&ac, &b, &q, &r, None).unwrap();
            let y2 = solve_core(Kind::Care, &ac, &b, &q, &r, None).map(|(x, residual, iterations)| Solution { x, residual, iterations }).unwrap();
            assert!((&y1.x - &y2.x).norm() <= 1e-9 * y1.x.norm() && y1.residual <= 2.0 * y2.residual.max(1e-14), "n {n} {} {} {}", (&y1.x - &y2.x).norm() / y1.x.norm(), y1.residual, y2.residual);
            let w = care(&(&ac * 1.001), &b, &q, &r, Some(&y1.x)).unwrap();
            let c = care(&(&ac * 1.001), &b, &q, &r, None).unwrap();
            assert!((&w.x - &c.x).norm() <= 1e-13 * c.x.norm() && w.residual < 1e-14, "n {n} diff {} res {} {} it {}", (&w.x - &c.x).norm() / c.x.norm(), w.residual, c.residual, w.iterations);
        }
    }
}
