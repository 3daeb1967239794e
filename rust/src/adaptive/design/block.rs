//! The `p > 1` kernels of step 3 ([`super`], `docs/mimo.md`): on the block
//! observer-canonical innovation form (38)-(39), its gains — the cheap-control gain
//! (12)/(24) with `HG = B̂1`, the LQ gain (DARE, `Q = HᵀH`, `R = ρI`), the continuous
//! LQG/LTR design (32)-(36) with matrix weights and the exact ZOH of its compensator
//! (31) — and the model-level tests (the conditioning of `HG`, the transmission zeros,
//! the sampled continuous loop).
//!
//! With `N = n p` states the model is, in the formulation's coordinates,
//! `F = [[-A1, I, 0, …], [-A2, 0, I, …], …, [-An, 0, …, 0]]` (`Fδ` with `-α_k`; read as
//! the continuous `A`), `G = [B1; …; Bn]` (`β_k`), `Kp = [C1 - A1; …; Cn - An]` (delta:
//! `Cδ_k - α_k`), `H = [I 0 … 0]`. Matrices here are row-major `Vec<f64>`; the
//! Riccati solves go through nalgebra `DMatrix` ([`crate::riccati`]).

use nalgebra::DMatrix;

use super::{lq_compensator_matrices, zoh_integral, Design, Warm};
use crate::adaptive::config::{ContinuousImpl, Formulation};
use crate::mimo::model::{block_companion, spectrum_inside, Region, SpectrumWorkspace};
use crate::riccati;

/// Smallest and largest singular value of the row-major `p × p` matrix `m` (closed
/// form for `p ≤ 2`, nalgebra's SVD otherwise); NaN for non-finite input.
#[inline(always)]
pub(crate) fn sv_extremes(m: &[f64], p: usize) -> (f64, f64) {
    let m = &m[..p * p];
    if m.iter().any(|v| !v.is_finite()) {
        return (f64::NAN, f64::NAN);
    }
    match p {
        1 => (m[0].abs(), m[0].abs()),
        2 => {
            // σ² are the roots of λ² - ‖M‖_F² λ + det² = 0
            let fro2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2] + m[3] * m[3];
            let det = (m[0] * m[3] - m[1] * m[2]).abs();
            let disc = ((fro2 - 2.0 * det) * (fro2 + 2.0 * det)).max(0.0).sqrt();
            let smax = ((fro2 + disc) / 2.0).sqrt();
            let smin = if smax > 0.0 { det / smax } else { 0.0 };
            (smin, smax)
        }
        _ => sv_extremes_svd(m, p),
    }
}

#[inline(never)]
fn sv_extremes_svd(m: &[f64], p: usize) -> (f64, f64) {
    let sv = DMatrix::from_row_slice(p, p, m).singular_values();
    (sv.min(), sv.max())
}

/// `out = m⁻¹` (row-major `p × p`); `false` if `m` is singular or the result not finite.
#[inline(always)]
pub(crate) fn invert(m: &[f64], p: usize, out: &mut [f64]) -> bool {
    match p {
        1 => out[0] = 1.0 / m[0],
        2 => {
            let det = m[0] * m[3] - m[1] * m[2];
            out[0] = m[3] / det;
            out[1] = -m[1] / det;
            out[2] = -m[2] / det;
            out[3] = m[0] / det;
        }
        _ => {
            if !invert_lu(m, p, out) {
                return false;
            }
        }
    }
    out[..p * p].iter().all(|v| v.is_finite())
}

#[inline(never)]
fn invert_lu(m: &[f64], p: usize, out: &mut [f64]) -> bool {
    match DMatrix::from_row_slice(p, p, m).try_inverse() {
        Some(inv) => {
            for i in 0..p {
                for j in 0..p {
                    out[i * p + j] = inv[(i, j)];
                }
            }
            true
        }
        None => false,
    }
}

/// Workspaces of [`zeros_stable`].
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct ZeroWorkspace {
    mk: Vec<f64>,
    comp: Vec<f64>,
    spec: SpectrumWorkspace,
}

impl ZeroWorkspace {
    pub(crate) fn new(p: usize, n: usize) -> Self {
        let k = p * n.saturating_sub(1);
        ZeroWorkspace { mk: vec![0.0; p * p * n.saturating_sub(1)], comp: vec![0.0; k * k], spec: SpectrumWorkspace::new(k) }
    }
}

/// Are the transmission zeros of the model inside the formulation's stability region?
/// They are the roots of `det(B1 z^(n-1) + … + Bn)` (shift; delta and continuous: of
/// `det(β1 γ^(n-1) + … + βn)`), the invariant zeros of the observer-form realisation,
/// which include any pole-zero cancellation of the estimate. With `b1inv = B1⁻¹`
/// (`β1⁻¹`) they are the eigenvalues of the block companion matrix of
/// `z^(n-1) I + B1⁻¹B2 z^(n-2) + …`. Shift `|z| < 1`; delta `|1 + Ts γ| < 1`;
/// continuous `Re s < 0`.
#[inline(always)]
pub(crate) fn zeros_stable(form: Formulation, g: &[f64], b1inv: &[f64], p: usize, n: usize, ts: f64, w: &mut ZeroWorkspace) -> bool {
    if n <= 1 {
        return true; // det B1 ≠ 0: no finite zeros
    }
    let pp = p * p;
    // M_k = B1⁻¹ B_(k+1), k = 1 … n-1 (g rows of block k+1 are B_(k+1))
    for k in 1..n {
        for r in 0..p {
            for c in 0..p {
                let mut s = 0.0;
                for j in 0..p {
                    s += b1inv[r * p + j] * g[(k * p + j) * p + c];
                }
                w.mk[(k - 1) * pp + r * p + c] = s;
            }
        }
    }
    let kk = p * (n - 1);
    match form {
        Formulation::Shift => {
            block_companion(&w.mk, p, 1.0, 0.0, &mut w.comp);
            spectrum_inside(&w.comp, kk, Region::Disc(1.0), &mut w.spec)
        }
        Formulation::Delta => {
            // z = 1 + Ts γ: the eigenvalues of I + Ts·companion
            block_companion(&w.mk, p, ts, 1.0, &mut w.comp);
            spectrum_inside(&w.comp, kk, Region::Disc(1.0), &mut w.spec)
        }
        Formulation::Continuous => {
            block_companion(&w.mk, p, 1.0, 0.0, &mut w.comp);
            spectrum_inside(&w.comp, kk, Region::LeftHalfPlane, &mut w.spec)
        }
    }
}

fn to_row_major(m: &DMatrix<f64>, out: &mut [f64]) {
    let c = m.ncols();
    for i in 0..m.nrows() {
        for j in 0..c {
            out[i * c + j] = m[(i, j)];
        }
    }
}

fn from_row_major(rows: usize, cols: usize, v: &[f64], scale: f64) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| scale * v[i * cols + j])
}

/// `Q = HᵀH` with `H = [I_p 0 …]`.
fn output_weight(nn: usize, p: usize) -> DMatrix<f64> {
    DMatrix::from_fn(nn, nn, |i, j| if i == j && i < p { 1.0 } else { 0.0 })
}

/// LQ matrix `L = -(ρI + GᵀXG)⁻¹GᵀX` with `X` the DARE solution for `Q = HᵀH`, `R = ρI`
/// on the shift-unit model (delta: `F = I + Ts Fδ`, `G = Ts Gδ`), warm-started from
/// `warm`; writes `cand.l`. `false` if the DARE fails.
pub(crate) fn lq_gain(cand: &mut Design, delta_ts: Option<f64>, rho: f64, warm: &mut Warm) -> bool {
    let (p, nn) = (cand.p, cand.nn);
    let f = cand.shift_matrix(delta_ts);
    let gm = from_row_major(nn, p, &cand.g, delta_ts.unwrap_or(1.0));
    let q = output_weight(nn, p);
    let r = DMatrix::identity(p, p) * rho;
    let x = match riccati::dare(&f, &gm, &q, &r, warm.get()) {
        Ok(sol) => sol.x,
        Err(_) => {
            warm.clear();
            return false;
        }
    };
    let gtx = gm.transpose() * &x; // p × nn
    let s = &r + &gtx * &gm;
    let Some(ch) = nalgebra::Cholesky::new(s) else {
        warm.clear();
        return false;
    };
    let l = -ch.solve(&gtx);
    if l.iter().any(|v| !v.is_finite()) {
        warm.clear();
        return false;
    }
    to_row_major(&l, &mut cand.l);
    warm.set(x);
    true
}

/// Continuous-time LQG/LTR from the delta model (section 6, `docs/mimo.md`): CARE
/// (32)-(33) for `Kc = -(1/ρ)BᵀP` (`Q = CᵀC`, `R = ρI`), the dual CARE (35)-(36) for
/// `Kf = (1/μ)PCᵀ` (`LᵀL = k kᵀ`, `μI`), then the exact ZOH of the compensator (31),
/// `x̂' = (A + B Kc - Kf C) x̂ + Kf y`, `u = Kc x̂`: `Φ = e^{Acl Ts}`, `Γ = Ψ Kf`.
pub(crate) fn continuous_design(
    cand: &mut Design,
    rho: f64,
    mu: f64,
    ts: f64,
    wc: &mut Warm,
    wf: &mut Warm,
) -> bool {
    let (p, nn) = (cand.p, cand.nn);
    let a = cand.shift_matrix(None);
    let b = from_row_major(nn, p, &cand.g, 1.0);
    let cc = output_weight(nn, p);
    let pc = match riccati::care(&a, &b, &cc, &(DMatrix::identity(p, p) * rho), wc.get()) {
        Ok(sol) => sol.x,
        Err(_) => {
            wc.clear();
            return false;
        }
    };
    let k = from_row_major(nn, p, &cand.kp, 1.0);
    let llt = &k * k.transpose();
    let ct = DMatrix::from_fn(nn, p, |i, j| if i == j { 1.0 } else { 0.0 });
    let pf = match riccati::care(&a.transpose(), &ct, &llt, &(DMatrix::identity(p, p) * mu), wf.get()) {
        Ok(sol) => sol.x,
        Err(_) => {
            wf.clear();
            return false;
        }
    };
    let kc = b.transpose() * &pc * (-1.0 / rho); // (33)
    let kf = &pf * &ct / mu; // (36)
    let acl = &a + &b * &kc - &kf * ct.transpose();
    let (phi, psi) = zoh_integral(nalgebra::Dyn(nn), &acl, ts);
    let gam = psi * &kf;
    if phi.iter().chain(gam.iter()).chain(kc.iter()).any(|v| !v.is_finite()) {
        return false;
    }
    to_row_major(&kc, &mut cand.kc);
    to_row_major(&kf, &mut cand.kf);
    to_row_major(&phi, &mut cand.phi);
    to_row_major(&gam, &mut cand.gam);
    wc.set(pc);
    wf.set(pf);
    true
}

/// Does the sampled compensator of `d` stabilise the model of `model` (the same design for
/// the candidate's own test; the held design against the current model for the policy of
/// [`crate::adaptive::safeguard`])?
/// The model in shift units (`F = I + Ts A`, `G = Ts B`, `H`) in feedback with
/// `x̂[t+1] = Φ x̂[t] + Γ y[t]`, `u[t] = Kc x̂[t+1]` (zoh-direct) or `Kc x̂[t]` (zoh):
/// the `2N × 2N` closed-loop matrix must have its spectrum in the unit disc.
pub(crate) fn sampled_loop_stable(model: &Design, d: &Design, ts: f64, imp: ContinuousImpl, spec: &mut SpectrumWorkspace) -> bool {
    let (p, nn) = (d.p, d.nn);
    let f = model.shift_matrix(Some(ts));
    let g = from_row_major(nn, p, &model.g, ts);
    let phi = from_row_major(nn, nn, &d.phi, 1.0);
    let gam = from_row_major(nn, p, &d.gam, 1.0);
    let kc = from_row_major(p, nn, &d.kc, 1.0);
    let h = DMatrix::from_fn(p, nn, |i, j| if i == j { 1.0 } else { 0.0 });
    // u = Ux y + Uc x̂
    let (ux, uc) = if imp.reads_after_update() { (&kc * &gam, &kc * &phi) } else { (DMatrix::zeros(p, p), kc.clone()) };
    let k = 2 * nn;
    let mut m = DMatrix::<f64>::zeros(k, k);
    m.view_mut((0, 0), (nn, nn)).copy_from(&(&f + &g * &ux * &h));
    m.view_mut((0, nn), (nn, nn)).copy_from(&(&g * &uc));
    m.view_mut((nn, 0), (nn, nn)).copy_from(&(&gam * &h));
    m.view_mut((nn, nn), (nn, nn)).copy_from(&phi);
    let mut rm = vec![0.0; k * k];
    to_row_major(&m, &mut rm);
    spectrum_inside(&rm, k, Region::Disc(1.0), spec)
}

/// The fallback compensator of the continuous formulation (`docs/mimo.md`, "Safeguards"):
/// the discrete-time LQ gain of the delta model in shift units ([`lq_gain`], solved
/// cold) with the model's own predictor gain `Kp = Ts Kpδ` (22), as the compensator
/// (`Φ`, `Γ`, `Kc`) of [`lq_compensator_matrices`]; `Kf` reports `Kpδ`. `false` when the
/// DARE fails or a gain is not finite.
pub(crate) fn lq_compensator(cand: &mut Design, rho: f64, ts: f64, imp: ContinuousImpl) -> bool {
    let (p, nn) = (cand.p, cand.nn);
    if !lq_gain(cand, Some(ts), rho, &mut Warm::new(nn)) {
        return false;
    }
    let f = cand.shift_matrix(Some(ts));
    let g = from_row_major(nn, p, &cand.g, ts);
    let kp = from_row_major(nn, p, &cand.kp, ts);
    let Some((phi, kc)) = lq_compensator_matrices(&f, &g, &kp, &from_row_major(p, nn, &cand.l, 1.0), imp) else {
        return false;
    };
    to_row_major(&phi, &mut cand.phi);
    to_row_major(&kp, &mut cand.gam);
    to_row_major(&kc, &mut cand.kc);
    cand.kf.copy_from_slice(&cand.kp);
    cand.cheap = false;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn singular_values_and_inverse_of_2x2() {
        let m = [3.0, 1.0, -2.0, 0.5];
        let (smin, smax) = sv_extremes(&m, 2);
        let sv = DMatrix::from_row_slice(2, 2, &m).singular_values();
        assert!((smin - sv.min()).abs() < 1e-14 && (smax - sv.max()).abs() < 1e-14);
        let mut inv = [0.0; 4];
        assert!(invert(&m, 2, &mut inv));
        let prod = DMatrix::from_row_slice(2, 2, &m) * DMatrix::from_row_slice(2, 2, &inv);
        assert!((prod - DMatrix::identity(2, 2)).amax() < 1e-14);
        assert!(!invert(&[1.0, 2.0, 2.0, 4.0], 2, &mut inv));
        assert_eq!(sv_extremes(&[1.0, 2.0, 2.0, 4.0], 2).0, 0.0);
        let m3 = [2.0, 0.1, 0.0, 0.3, 1.0, 0.2, 0.0, 0.0, 0.5];
        let (a, b) = sv_extremes(&m3, 3);
        assert!(a > 0.0 && b > a);
        assert!(invert(&m3, 3, &mut [0.0; 9]));
    }

    #[test]
    fn steady_state_solves_the_model_equations() {
        // p = 3, n = 2 from fixed pseudo-random entries: H x = r, and x = F x + G u + Eₙ d
        // (shift) or 0 = Fδ x + Gδ u + Eₙ d (delta), F built independently by shift_matrix
        let (p, n) = (3, 2);
        let nn = n * p;
        let mut v = 0.37f64;
        let mut next = || {
            v = (v * 7.31 + 0.113).fract();
            v - 0.5
        };
        let mut d = Design::zeros(p, n);
        for x in d.fcol.iter_mut().chain(d.g.iter_mut()).chain(d.dhat.iter_mut()) {
            *x = next();
        }
        for i in 0..p {
            d.g[i * p + i] += 2.0; // B1 (and the sums) well away from singular
            d.g[(p + i) * p + i] += 1.5;
        }
        let r = [0.7, -1.2, 0.4];
        for delta_ts in [None, Some(0.3)] {
            let mut m = vec![0.0; p * p];
            d.steady_input_matrix(delta_ts, &mut m);
            assert!(invert(&m, p, &mut d.b1inv));
            let (mut xss, mut uss) = (vec![0.0; nn], vec![0.0; p]);
            d.steady_state(&r, delta_ts, &mut xss, &mut uss);
            assert_eq!(&xss[..p], &r[..]);
            // the model's F in its own coordinates: (shift_matrix - I) / Ts for delta
            let fs = d.shift_matrix(delta_ts);
            for i in 0..nn {
                let mut fx: f64 = (0..nn).map(|j| fs[(i, j)] * xss[j]).sum();
                if let Some(ts) = delta_ts {
                    fx = (fx - xss[i]) / ts;
                }
                let gu: f64 = (0..p).map(|c| d.g[i * p + c] * uss[c]).sum();
                let dn = if i >= nn - p { d.dhat[i - (nn - p)] } else { 0.0 };
                let res = match delta_ts {
                    None => fx + gu + dn - xss[i],
                    Some(_) => fx + gu + dn,
                };
                assert!(res.abs() < 1e-12, "row {i}, {delta_ts:?}: residual {res}");
            }
        }
    }

    #[test]
    fn zero_test_finds_the_roots_of_det_b() {
        // B(z) = B1 z + B2 with B1 = I, B2 = diag(-0.5, -1.5): zeros 0.5 and 1.5
        let (p, n) = (2, 2);
        let mut g = vec![0.0; n * p * p];
        g[0] = 1.0;
        g[3] = 1.0;
        g[4] = -0.5;
        g[7] = -1.5;
        let eye = [1.0, 0.0, 0.0, 1.0];
        let mut w = ZeroWorkspace::new(p, n);
        assert!(!zeros_stable(Formulation::Shift, &g, &eye, p, n, 1.0, &mut w));
        g[7] = -0.9;
        assert!(zeros_stable(Formulation::Shift, &g, &eye, p, n, 1.0, &mut w));
        // delta: β1 γ + β2 with β2 = -0.5 β1 → γ = 0.5, z = 1 + Ts γ: stable for Ts = 1? |1.5| no
        let mut gd = vec![0.0; 8];
        gd[0] = 1.0;
        gd[3] = 1.0;
        gd[4] = 0.5;
        gd[7] = 0.5; // γ = -0.5: z = 1 - 0.5 Ts
        assert!(zeros_stable(Formulation::Delta, &gd, &eye, p, n, 1.0, &mut w));
        assert!(!zeros_stable(Formulation::Delta, &gd, &eye, p, n, 5.0, &mut w)); // z = -1.5
        assert!(zeros_stable(Formulation::Continuous, &gd, &eye, p, n, 5.0, &mut w)); // s = -0.5
    }
}
