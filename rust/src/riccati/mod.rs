//! DARE / CARE solvers: structure-preserving doubling (SDA), Newton
//! refinement, stability certificates, warm start.
//!
//! Equations (argument order and meaning as `scipy.linalg.solve_discrete_are` /
//! `solve_continuous_are`, i.e. `(a, b, q, r)`):
//!
//! - DARE: `AᵀXA − X − AᵀXB (R + BᵀXB)⁻¹ BᵀXA + Q = 0`
//! - CARE: `AᵀX + XA − X B R⁻¹ Bᵀ X + Q = 0`
//!
//! The paper's Riccati equations are solved here: the filter DARE (5) by [`dare`]
//! (through `kalman.rs`), the control and filter CAREs (32), (35) by [`care`]
//! (`docs/equations.md`).
//!
//! The returned `X` is the *stabilising* solution: `ρ(A − BK) < 1` with
//! `K = (R + BᵀXB)⁻¹BᵀXA` (DARE), `A − BR⁻¹BᵀX` Hurwitz (CARE). No `X` is
//! returned without a certificate of that (`certificate.rs`); where none exists the
//! error is [`Error::NoStabilizingSolution`].
//!
//! # Which path solves what
//!
//! - Compile-time sized data (the single-channel loop's designs): the doubling path
//!   (`solve.rs`), unchanged. The loop's `p × p` designs take that path too, for
//!   matrices of either kind (`doubling`).
//! - Run-time sized data (`DMatrix`): the doubling path first (small single-input data
//!   on fixed-size copies); its answer is returned as is when its relative residual is
//!   at most `1e-13`. Otherwise, when it fails, when `R` is not positive definite (a
//!   singular-`R` DARE), or for a cross term `S` / descriptor `E` ([`dare_general`],
//!   [`care_general`]): the general path of the submodule `general` — reduction to the
//!   standard form, starts from SDA, SDA on `Q + δI` or the matrix sign function, and
//!   Newton on the original data with Bartels–Stewart corrections on the real Schur
//!   form, which also certifies the closed loop (`general.rs`; the dispatch is
//!   `dispatch.rs`).
//! - `n = 2`, `m = 1` from a warm start (the adaptive loop's per-sample designs): the
//!   closed-form kernel [`small`].
//!
//! # Files
//!
//! | file | what it does |
//! |---|---|
//! | `mod.rs` | the public API: [`dare`], [`care`], [`dare_general`], [`care_general`], [`Solution`] |
//! | `linalg.rs` | small dense LU with partial pivoting, the symmetric part, finiteness |
//! | `input.rs` | shape, finiteness and symmetry checks; `G = BR⁻¹Bᵀ` from the Cholesky factor of `R` |
//! | `doubling.rs` | SDA on the standard symplectic form, the Cayley transform of the CARE, the `Q + δI` shift |
//! | `equation.rs` | the DARE and the CARE for Newton: residual, relative residual, closed loop, correction |
//! | `lyapunov.rs` | the linear equation of a Newton step: packed Kronecker solves, Smith doubling, Cayley map |
//! | `newton.rs` | Newton refinement (Hewer / Kleinman): one iteration, its stopping rule and constants, for the doubling and the general path |
//! | `certificate.rs` | closed-loop stability certificates: Jury / Routh–Hurwitz, squarings |
//! | `solve.rs` | the doubling path: cold solve, warm start, fallback for degenerate data |
//! | `dispatch.rs` | run-time sized data: fixed-size copies, the general path when the doubling path does not suffice |
//! | `general.rs` | the general path: cross term `S`, descriptor `E`, singular `R`, Schur-based Newton |
//! | `small.rs` | warm DARE / CARE for `n = 2`, `m = 1` in closed form |
//! | `tests.rs` | tests of the doubling path |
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
use nalgebra::{DMatrix, DefaultAllocator, Dim, Dyn, OMatrix};

use crate::Result;
#[cfg(doc)]
use crate::Error;

mod certificate;
mod dispatch;
mod doubling;
mod equation;
mod general;
mod input;
mod linalg;
mod lyapunov;
mod newton;
pub mod small;
mod solve;
#[cfg(test)]
mod tests;

/// A square `D × D` matrix, the shape of every Riccati operand but `B` and `R`.
pub(crate) type Square<D> = OMatrix<f64, D, D>;

use dispatch::{on_general, solve_general};
use input::{check_care_r, check_shapes};
use solve::solve_core;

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

/// The data of a standard DARE / CARE `(A, B, Q, R)` and the warm start `X0`, as the
/// caller passed them.
#[derive(Clone, Copy)]
pub(crate) struct Data<'a, D: Dim, M: Dim>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    pub(crate) a: &'a Square<D>,
    pub(crate) b: &'a OMatrix<f64, D, M>,
    pub(crate) q: &'a Square<D>,
    pub(crate) r: &'a OMatrix<f64, M, M>,
    pub(crate) x0: Option<&'a Square<D>>,
}

/// Which equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Dare,
    Care,
}

/// Stabilising solution of the general DARE
/// `AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0` (SciPy's `s=`, `e=`):
/// `R` may be singular as long as `R + BᵀXB` is positive definite at the solution, `E`
/// must be nonsingular. The closed loop `E⁻¹(A − BK)`, `K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ)`, is
/// Schur stable. Method: `general.rs` (reduction to the standard form for the cold start,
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
    general(Kind::Dare, &Data { a, b, q, r, x0 }, s, e)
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
    general(Kind::Care, &Data { a, b, q, r, x0 }, s, e)
}

/// The general equation of `kind`: without `S` and `E` it is the standard one ([`solve`]).
fn general(kind: Kind, d: &Data<'_, Dyn, Dyn>, s: Option<&DMatrix<f64>>, e: Option<&DMatrix<f64>>) -> Result<Solution<Dyn>> {
    if s.is_none() && e.is_none() {
        return solve(kind, d);
    }
    solve_general(kind, d, s, e)
}

/// Stabilising solution of the DARE `AᵀXA − X − AᵀXB(R+BᵀXB)⁻¹BᵀXA + Q = 0`.
///
/// Any nalgebra dimensions: `SMatrix` data are solved without allocating, `DMatrix`
/// data with `n ≤ 4`, `m = 1` on fixed-size copies (same arithmetic). With `x0`, Newton
/// runs from `x0` if it stabilises the data, else the cold solve (module docs).
///
/// ```
/// use lqgltr::riccati::dare;
/// use nalgebra::{dmatrix, Matrix1};
///
/// // scalar A = B = Q = R = 1: X² = X + 1, the stabilising root is the golden ratio
/// let one = Matrix1::new(1.0);
/// let sol = dare(&one, &one, &one, &one, None)?;
/// assert!((sol.x[(0, 0)] - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-12);
///
/// // the same call on run-time sized data, warm-started from a nearby solution
/// let (a, b) = (dmatrix![1.0, 0.5; 0.0, 0.9], dmatrix![0.0; 1.0]);
/// let (q, r) = (dmatrix![1.0, 0.0; 0.0, 0.0], dmatrix![0.1]);
/// let cold = dare(&a, &b, &q, &r, None)?;
/// let warm = dare(&(&a * 1.001), &b, &q, &r, Some(&cold.x))?;
/// assert!(warm.residual < 1e-12);
/// # Ok::<(), lqgltr::Error>(())
/// ```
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
    solve(Kind::Dare, &Data { a, b, q, r, x0 })
}

/// Stabilising solution of the CARE `AᵀX + XA − XBR⁻¹BᵀX + Q = 0`; dimensions and warm
/// start (Newton–Kleinman from `x0`) as for [`dare`].
///
/// ```
/// use lqgltr::riccati::care;
/// use nalgebra::{Matrix1, Matrix2, Vector2};
///
/// // the double integrator, Q = I, R = 1: X = [[√3, 1], [1, √3]]
/// let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
/// let b = Vector2::new(0.0, 1.0);
/// let sol = care(&a, &b, &Matrix2::identity(), &Matrix1::new(1.0), None)?;
/// let s3 = 3f64.sqrt();
/// assert!((sol.x - Matrix2::new(s3, 1.0, 1.0, s3)).norm() < 1e-12);
/// # Ok::<(), lqgltr::Error>(())
/// ```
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
    solve(Kind::Care, &Data { a, b, q, r, x0 })
}

/// [`dare`] / [`care`] on the doubling path alone, whatever the matrix type: run-time
/// sized data as compile-time sized data are solved, without the general path's
/// refinement or its second attempt. The adaptive loop's designs solve so for every
/// `p`: one rule (a design the doubling path cannot certify is not made; the
/// safeguards keep the last one), no heap traffic for compile-time sizes.
pub(crate) fn doubling<D: Dim, M: Dim>(kind: Kind, d: &Data<'_, D, M>) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    check(kind, d)?;
    solve_core(kind, d)
}

/// The shapes, and a CARE's `R`.
fn check<D: Dim, M: Dim>(kind: Kind, d: &Data<'_, D, M>) -> Result<()>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    check_shapes(d)?;
    if kind == Kind::Care {
        check_care_r(d.r)?;
    }
    Ok(())
}

/// [`dare`] / [`care`]: the shapes (and a CARE's `R`) checked, then the doubling path
/// for compile-time sizes, the dispatch of `dispatch.rs` for run-time sizes.
#[inline]
fn solve<D: Dim, M: Dim>(kind: Kind, d: &Data<'_, D, M>) -> Result<Solution<D>>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    if D::try_to_usize().is_none() {
        check(kind, d)?;
        return on_general(kind, d);
    }
    doubling(kind, d)
}
