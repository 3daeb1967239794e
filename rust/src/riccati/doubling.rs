//! Structure-preserving doubling (SDA) on the standard symplectic form, and the
//! maps of the DARE / CARE data to it.
//!
//! # Cold solve
//!
//! Both equations are put in the standard symplectic form
//! `X = A₀ᵀX(I + G₀X)⁻¹A₀ + H₀` (`G = BR⁻¹Bᵀ`, `input.rs`):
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
//! SDA converged with `A_k → 0` certifies its answer: the pencil has no eigenvalue on
//! the unit circle and `H_k` converges to the stabilising solution.
//!
//! For `Q = 0` on an unstable mode SDA is run on `Q + δI` instead
//! (`δ = 1e-2‖Q‖_F + 1e-4/‖G‖_F`, [`delta_shift`]; `solve.rs`).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::linalg::{all_finite, symmetrize, Lu};
use crate::error::RiccatiFailure;
use super::Square;

const SDA_MAX: usize = 53;
const SDA_TOL: f64 = 1e-15;
const SDA_A_TOL: f64 = 1e-18;

/// SDA on the standard symplectic form. Returns (X, doublings).
pub(super) fn sda<D: Dim>(
    mut ak: OMatrix<f64, D, D>,
    mut gk: OMatrix<f64, D, D>,
    mut hk: OMatrix<f64, D, D>,
) -> std::result::Result<(OMatrix<f64, D, D>, usize), RiccatiFailure>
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
                return Err(RiccatiFailure::DoublingSingular);
            };
            (&wi * &ak, &wi * &gk)
        } else {
            let Some(lu) = Lu::new(w) else {
                return Err(RiccatiFailure::DoublingSingular);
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
            return Err(RiccatiFailure::DoublingDiverged);
        }
        if an2 > 1e300 {
            return Err(RiccatiFailure::DoublingDiverged);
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
    Err(RiccatiFailure::DoublingNoConvergence)
}

/// The message of a cold start that failed for `cause` (SDA, or the Cayley transform
/// before it): static, so that a failed solve in the loop allocates nothing.
pub(super) fn describe(cause: RiccatiFailure) -> &'static str {
    // the budget in the message is SDA_MAX's
    const _: () = assert!(SDA_MAX == 53);
    match cause {
        RiccatiFailure::DoublingSingular => "no stabilising solution: I + G_k H_k became singular in the doubling iteration",
        RiccatiFailure::DoublingDiverged => "no stabilising solution: the doubling iteration diverged: unstabilisable or \
                                             undetectable data, or a solution that overflows float64",
        RiccatiFailure::DoublingNoConvergence => "no stabilising solution: the doubling iteration did not converge in 53 \
                                                  steps: eigenvalues on or near the unit circle / imaginary axis, or the \
                                                  data are not stabilisable/detectable",
        RiccatiFailure::CayleySingular => "no stabilising solution: the Cayley transform is singular (eigenvalues on the \
                                           imaginary axis?)",
        RiccatiFailure::NotStabilising => "no stabilising solution: the doubling iteration converged to a non-stabilising \
                                           solution",
        RiccatiFailure::Overflow => "no stabilising solution: the data or the solution overflow float64",
    }
}

/// Cayley transform of the CARE data to the standard symplectic form.
pub(super) fn cayley<D: Dim>(
    a: &OMatrix<f64, D, D>,
    g: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
) -> Option<(Square<D>, Square<D>, Square<D>)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let gamma = 1.01 * (a.norm_squared() + g.norm() * q.norm()).sqrt().max(f64::MIN_POSITIVE.sqrt());
    cayley_with(a, g, q, gamma)
}

/// [`cayley`] with a given shift `γ` (the general path computes `γ` without the
/// overflow of `‖G‖_F‖Q‖_F`).
pub(super) fn cayley_with<D: Dim>(
    a: &OMatrix<f64, D, D>,
    g: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
    gamma: f64,
) -> Option<(Square<D>, Square<D>, Square<D>)>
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

pub(super) fn delta_shift<D: Dim>(q: &OMatrix<f64, D, D>, g: &OMatrix<f64, D, D>) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, _) = q.shape_generic();
    let gn = g.norm();
    let delta = 1e-2 * q.norm() + if gn > 0.0 { 1e-4 / gn } else { 1e-4 };
    q + OMatrix::<f64, D, D>::identity_generic(d, d) * delta
}

