//! The DARE and the CARE as Newton (`newton.rs`) sees them: the residual, the relative
//! residual, the closed loop, and the Newton correction of each.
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
//! Corrections: Hewer (DARE, Stein equation) and Kleinman (CARE, Lyapunov equation),
//! solved by `lyapunov.rs`.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::linalg::{symmetrize, Lu};
use super::lyapunov::{lyap_direct, lyap_to_stein, smith, stein_direct, DIRECT_MAX, SMITH_MAX};
use super::RiccatiDims;

/// Residual, closed loop and relative residual at an iterate.
pub(super) struct Eval<D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    pub(super) rel: f64,
    pub(super) res: OMatrix<f64, D, D>,
    pub(super) ac: OMatrix<f64, D, D>,
}

/// What the Newton loop needs from DARE / CARE.
pub(super) trait Equation<D: Dim>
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

pub(super) struct Dare<'a, D: Dim, M: Dim>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    pub(super) a: &'a OMatrix<f64, D, D>,
    pub(super) b: &'a OMatrix<f64, D, M>,
    pub(super) q: &'a OMatrix<f64, D, D>,
    pub(super) r: &'a OMatrix<f64, M, M>,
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

pub(super) struct Care<'a, D: Dim, M: Dim>
where
    DefaultAllocator: RiccatiDims<D, M>,
{
    pub(super) a: &'a OMatrix<f64, D, D>,
    /// `L⁻¹Bᵀ` with `R = LLᵀ`: `XGX = FᵀF`, `GX = (L⁻¹Bᵀ)ᵀF` with `F = L⁻¹BᵀX`,
    /// which keeps the residual accurate when `‖G‖‖X‖² ≫ ‖XGX‖`
    pub(super) lbt: &'a OMatrix<f64, M, D>,
    pub(super) q: &'a OMatrix<f64, D, D>,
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

