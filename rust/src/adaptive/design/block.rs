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
//! `Cδ_k - α_k`), `H = [I 0 … 0]`. The design's matrices are row-major `Vec<f64>`; the
//! kernels copy them into nalgebra matrices of compile-time size for the common plant
//! sizes (`by_block!`) and of run-time size otherwise, with the same arithmetic, and
//! solve their Riccati equations on the doubling path, as the single-channel designs
//! do ([`crate::riccati`]).

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DefaultAllocator, Dim, Dyn, OMatrix};

use super::{lq_compensator_matrices, single, zoh_integral, Design, LawGains, Warm};
use crate::adaptive::safeguard::Zeros;
use crate::mimo::MAX_CHANNELS;
use crate::adaptive::config::{ContinuousImpl, Formulation};
use crate::mimo::model::{block_companion, spectrum_inside, Region, SpectrumWorkspace};
use crate::riccati::{self, Data, Kind, RiccatiDims};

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

/// Workspaces of [`zeros`].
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

/// Where the transmission zeros of the model are: inside the disc with diameter
/// `[-ringing_limit, 1]` (the zeros cheap control may cancel; shift and delta),
/// elsewhere inside the formulation's stability region, or outside it. They are the
/// roots of `det(B1 z^(n-1) + … + Bn)` (shift; delta and continuous: of
/// `det(β1 γ^(n-1) + … + βn)`), the invariant zeros of the observer-form realisation,
/// which include any pole-zero cancellation of the estimate. With `b1inv = B1⁻¹`
/// (`β1⁻¹`) they are the eigenvalues of the block companion matrix of
/// `z^(n-1) I + B1⁻¹B2 z^(n-2) + …`. Shift `|z| < 1`; delta `|1 + Ts γ| < 1`;
/// continuous `Re s < 0`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn zeros(form: Formulation, g: &[f64], b1inv: &[f64], p: usize, n: usize, ts: f64, ringing_limit: f64, w: &mut ZeroWorkspace) -> Zeros {
    if n <= 1 {
        return Zeros::Cancellable; // det B1 ≠ 0: no finite zeros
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
    if ringing_limit < 1.0 && form != Formulation::Continuous {
        // w = (z - c)/r inside the unit circle; delta z = 1 + Ts γ
        let (c, r) = single::ringing_disc(ringing_limit);
        let (scale, shift) = if form == Formulation::Delta { (ts / r, (1.0 - c) / r) } else { (1.0 / r, -c / r) };
        block_companion(&w.mk, p, scale, shift, &mut w.comp);
        if spectrum_inside(&w.comp, kk, Region::Disc(1.0), &mut w.spec) {
            return Zeros::Cancellable;
        }
    }
    let stable = match form {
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
    };
    match (stable, ringing_limit < 1.0 && form != Formulation::Continuous) {
        (false, _) => Zeros::Unstable,
        (true, true) => Zeros::Ringing,
        (true, false) => Zeros::Cancellable,
    }
}

/// Call a kernel generic over the channel count `P` and the state dimension `N = n p`
/// with `Const` dimensions `(P, N)` for the plant sizes met most (`p = 2` with `n ≤ 3`, `p = 3`
/// with `n ≤ 2`: every matrix on the stack, no heap traffic per sample) and `Dyn`
/// otherwise: one implementation for every size, the same arithmetic in each.
macro_rules! by_block {
    ($p:expr, $nn:expr, $f:path, ( $($arg:expr),* $(,)? )) => {
        match ($p, $nn) {
            (2, 2) => $f((Const::<2>, Const::<2>), $($arg),*),
            (2, 4) => $f((Const::<2>, Const::<4>), $($arg),*),
            (2, 6) => $f((Const::<2>, Const::<6>), $($arg),*),
            (3, 3) => $f((Const::<3>, Const::<3>), $($arg),*),
            (3, 6) => $f((Const::<3>, Const::<6>), $($arg),*),
            (p, nn) => $f((Dyn(p), Dyn(nn)), $($arg),*),
        }
    };
}

fn to_row_major<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>, out: &mut [f64])
where
    DefaultAllocator: Allocator<R, C>,
{
    let c = m.ncols();
    for i in 0..m.nrows() {
        for j in 0..c {
            out[i * c + j] = m[(i, j)];
        }
    }
}

fn from_row_major<R: Dim, C: Dim>(rows: R, cols: C, v: &[f64], scale: f64) -> OMatrix<f64, R, C>
where
    DefaultAllocator: Allocator<R, C>,
{
    let c = cols.value();
    OMatrix::<f64, R, C>::from_fn_generic(rows, cols, |i, j| scale * v[i * c + j])
}

/// `Q = HᵀH` with `H = [I_p 0 …]`.
fn output_weight<N: Dim>(nn: N, p: usize) -> OMatrix<f64, N, N>
where
    DefaultAllocator: Allocator<N, N>,
{
    OMatrix::<f64, N, N>::from_fn_generic(nn, nn, |i, j| if i == j && i < p { 1.0 } else { 0.0 })
}

/// `H = [I_p 0 …]` (`p × N`) or its transpose (`N × p`).
fn selector<R: Dim, C: Dim>(rows: R, cols: C) -> OMatrix<f64, R, C>
where
    DefaultAllocator: Allocator<R, C>,
{
    OMatrix::<f64, R, C>::from_fn_generic(rows, cols, |i, j| if i == j { 1.0 } else { 0.0 })
}

/// LQ matrix `L = -(ρI + GᵀXG)⁻¹GᵀX` with `X` the DARE solution for `Q = HᵀH`, `R = ρI`
/// on the shift-unit model (delta: `F = I + Ts Fδ`, `G = Ts Gδ`), warm-started from
/// `warm`; writes `cand.l`. `false` if the DARE fails.
pub(crate) fn lq_gain(cand: &mut Design, delta_ts: Option<f64>, rho: f64, warm: &mut Warm) -> bool {
    by_block!(cand.p, cand.nn, lq_gain_in, (cand, delta_ts, rho, warm))
}

fn lq_gain_in<P: Dim, N: Dim>((p, nn): (P, N), cand: &mut Design, delta_ts: Option<f64>, rho: f64, warm: &mut Warm) -> bool
where
    DefaultAllocator: RiccatiDims<N, P>,
{
    let x0 = warm.get(nn);
    match lq_solve((p, nn), cand, delta_ts, rho, x0.as_ref()) {
        Some(x) => {
            warm.set(&x);
            true
        }
        None => {
            warm.clear();
            false
        }
    }
}

/// The DARE of [`lq_gain`] from `x0` and `cand.l` from its solution `X`, which is
/// returned; `None` if the DARE fails or `L` is not finite.
fn lq_solve<P: Dim, N: Dim>(
    (p, nn): (P, N),
    cand: &mut Design,
    delta_ts: Option<f64>,
    rho: f64,
    x0: Option<&OMatrix<f64, N, N>>,
) -> Option<OMatrix<f64, N, N>>
where
    DefaultAllocator: RiccatiDims<N, P>,
{
    let f = cand.shift_matrix_in(nn, delta_ts);
    let gm = from_row_major(nn, p, &cand.g, delta_ts.unwrap_or(1.0));
    let q = output_weight(nn, p.value());
    let r = OMatrix::<f64, P, P>::identity_generic(p, p) * rho;
    let x = riccati::doubling(Kind::Dare, &Data { a: &f, b: &gm, q: &q, r: &r, x0 }).ok()?.x;
    let gtx = gm.transpose() * &x; // p × nn
    let s = &r + &gtx * &gm;
    let l = -nalgebra::Cholesky::new(s)?.solve(&gtx);
    if l.iter().any(|v| !v.is_finite()) {
        return None;
    }
    to_row_major(&l, &mut cand.l);
    Some(x)
}

/// Continuous-time LQG/LTR from the delta model (section 6, `docs/mimo.md`): CARE
/// (32)-(33) for `Kc = -(1/ρ)BᵀP` (`Q = CᵀC`, `R = ρI`), the dual CARE (35)-(36) for
/// `Kf = (1/μ)PCᵀ` (`LᵀL = k kᵀ`, `μI`), then the exact ZOH of the compensator (31),
/// `x̂' = (A + B Kc - Kf C) x̂ + Kf y`, `u = Kc x̂`: `Φ = e^{Acl Ts}`, `Γ = Ψ Kf`.
pub(crate) fn continuous_design(cand: &mut Design, rho: f64, mu: f64, ts: f64, wc: &mut Warm, wf: &mut Warm) -> bool {
    by_block!(cand.p, cand.nn, continuous_design_in, (cand, rho, mu, ts, wc, wf))
}

fn continuous_design_in<P: Dim, N: Dim>(
    (p, nn): (P, N),
    cand: &mut Design,
    rho: f64,
    mu: f64,
    ts: f64,
    wc: &mut Warm,
    wf: &mut Warm,
) -> bool
where
    DefaultAllocator: RiccatiDims<N, P>,
{
    let a = cand.shift_matrix_in(nn, None);
    let b = from_row_major(nn, p, &cand.g, 1.0);
    let cc = output_weight(nn, p.value());
    let rho_i = OMatrix::<f64, P, P>::identity_generic(p, p) * rho;
    let pc = match riccati::doubling(Kind::Care, &Data { a: &a, b: &b, q: &cc, r: &rho_i, x0: wc.get(nn).as_ref() }) {
        Ok(sol) => sol.x,
        Err(_) => {
            wc.clear();
            return false;
        }
    };
    let k = from_row_major(nn, p, &cand.kp, 1.0);
    let llt = &k * k.transpose();
    let ct = selector(nn, p);
    let mu_i = OMatrix::<f64, P, P>::identity_generic(p, p) * mu;
    let at = a.transpose();
    let pf = match riccati::doubling(Kind::Care, &Data { a: &at, b: &ct, q: &llt, r: &mu_i, x0: wf.get(nn).as_ref() }) {
        Ok(sol) => sol.x,
        Err(_) => {
            wf.clear();
            return false;
        }
    };
    let kc = b.transpose() * &pc * (-1.0 / rho); // (33)
    let kf = &pf * &ct / mu; // (36)
    let acl = &a + &b * &kc - &kf * ct.transpose();
    let (phi, psi) = zoh_integral(nn, &acl, ts);
    let gam = psi * &kf;
    if phi.iter().chain(gam.iter()).chain(kc.iter()).any(|v| !v.is_finite()) {
        return false;
    }
    to_row_major(&kc, &mut cand.kc);
    to_row_major(&kf, &mut cand.kf);
    to_row_major(&phi, &mut cand.phi);
    to_row_major(&gam, &mut cand.gam);
    wc.set(&pc);
    wf.set(&pf);
    true
}

/// The largest closed loop of [`sampled_loop_stable`] whose matrix is formed on the
/// stack (`2N ≤ 12`).
const STACK_LOOP: usize = 12;

/// The first `len` entries of `stack`, or of `heap` grown to `len` when they do not fit:
/// the closed-loop tests' buffers, allocation-free for the common sizes.
fn stack_or_heap<'a>(stack: &'a mut [f64], heap: &'a mut Vec<f64>, len: usize) -> &'a mut [f64] {
    if len <= stack.len() {
        &mut stack[..len]
    } else {
        heap.resize(len, 0.0);
        &mut heap[..]
    }
}

/// Does the sampled compensator of `d` stabilise the model of `model`, its input gain
/// `B` scaled by `gain` (`1.0`: the model itself; the gain-margin test of
/// [`super::DETUNED_GAIN_MARGIN`] otherwise)? (`model` and `d` are the same design for
/// the candidate's own test; the held design against the current model for the policy
/// of [`crate::adaptive::safeguard`].)
/// The model in shift units (`F = I + Ts A`, `G = Ts B`, `H`) in feedback with
/// `x̂[t+1] = Φ x̂[t] + Γ y[t]`, `u[t] = Kc x̂[t+1]` (zoh-direct) or `Kc x̂[t]` (zoh):
/// the `2N × 2N` closed-loop matrix must have its spectrum in the unit disc.
pub(crate) fn sampled_loop_stable(model: &Design, d: &Design, ts: f64, gain: f64, imp: ContinuousImpl, spec: &mut SpectrumWorkspace) -> bool {
    let k = 2 * d.nn;
    let (mut stack, mut heap) = ([0.0; STACK_LOOP * STACK_LOOP], Vec::new());
    let rm = stack_or_heap(&mut stack, &mut heap, k * k);
    by_block!(d.p, d.nn, closed_loop_matrix, (model, d, ts, gain, imp, &mut *rm));
    spectrum_inside(rm, k, Region::Disc(1.0), spec)
}

/// Does the shift / delta law `law` stabilise the `p`-channel model (`fcol`, `g`)? The
/// closed-loop matrix of [`super::law_loop_matrix`] (`2N × 2N`, on the stack for
/// `2N ≤ 12`) with its spectrum in the unit disc.
pub(crate) fn law_loop_stable(
    model: (&[f64], &[f64]),
    law: &LawGains<'_>,
    p: usize,
    delta_ts: Option<f64>,
    predictor: bool,
    spec: &mut SpectrumWorkspace,
) -> bool {
    let k = 2 * model.0.len() / p;
    let (mut stack, mut heap) = ([0.0; STACK_LOOP * STACK_LOOP], Vec::new());
    let (mut ustack, mut uheap) = ([0.0; STACK_LOOP * MAX_CHANNELS], Vec::new());
    let (rm, u) = (stack_or_heap(&mut stack, &mut heap, k * k), stack_or_heap(&mut ustack, &mut uheap, p * k));
    super::law_loop_matrix(model, law, p, delta_ts, predictor, rm, u);
    spectrum_inside(rm, k, Region::Disc(1.0), spec)
}

/// The `2N × 2N` closed-loop matrix of [`sampled_loop_stable`], row-major, into `out`.
fn closed_loop_matrix<P: Dim, N: Dim>(
    (p, nn): (P, N),
    model: &Design,
    d: &Design,
    ts: f64,
    gain: f64,
    imp: ContinuousImpl,
    out: &mut [f64],
)
where
    DefaultAllocator: RiccatiDims<N, P> + Allocator<P, P>,
{
    let f = model.shift_matrix_in(nn, Some(ts));
    let g = from_row_major(nn, p, &model.g, gain * ts);
    let phi = from_row_major(nn, nn, &d.phi, 1.0);
    let gam = from_row_major(nn, p, &d.gam, 1.0);
    let kc = from_row_major(p, nn, &d.kc, 1.0);
    let h = selector(p, nn);
    // u = Ux y + Uc x̂
    let (ux, uc) = if imp.reads_after_update() {
        (&kc * &gam, &kc * &phi)
    } else {
        (OMatrix::<f64, P, P>::zeros_generic(p, p), kc.clone())
    };
    let blocks = [(0, 0, &f + &g * &ux * &h), (0, 1, &g * &uc), (1, 0, &gam * &h), (1, 1, phi)];
    let (n, k) = (nn.value(), 2 * nn.value());
    for (bi, bj, m) in &blocks {
        for i in 0..n {
            for j in 0..n {
                out[(bi * n + i) * k + bj * n + j] = m[(i, j)];
            }
        }
    }
}

/// The fallback compensator of the continuous formulation (`docs/mimo.md`, "Safeguards"):
/// the discrete-time LQ gain of the delta model in shift units ([`lq_gain`], solved
/// cold) with the model's own predictor gain `Kp = Ts Kpδ` (22), as the compensator
/// (`Φ`, `Γ`, `Kc`) of [`lq_compensator_matrices`]; `Kf` reports `Kpδ`. `false` when the
/// DARE fails or a gain is not finite.
pub(crate) fn lq_compensator(cand: &mut Design, rho: f64, ts: f64, imp: ContinuousImpl) -> bool {
    by_block!(cand.p, cand.nn, lq_compensator_in, (cand, rho, ts, imp))
}

fn lq_compensator_in<P: Dim, N: Dim>((p, nn): (P, N), cand: &mut Design, rho: f64, ts: f64, imp: ContinuousImpl) -> bool
where
    DefaultAllocator: RiccatiDims<N, P>,
{
    if lq_solve((p, nn), cand, Some(ts), rho, None).is_none() {
        return false;
    }
    let f = cand.shift_matrix_in(nn, Some(ts));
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

    /// Fixed pseudo-random numbers in `[-0.5, 0.5)` from `seed` (a fractional-part map).
    fn pseudo_random(seed: f64) -> impl FnMut() -> f64 {
        let mut v = seed;
        move || {
            v = (v * 7.31 + 0.113).fract();
            v - 0.5
        }
    }

    #[test]
    fn steady_state_solves_the_model_equations() {
        // p = 3, n = 2 from fixed pseudo-random entries: H x = r, and x = F x + G u + Eₙ d
        // (shift) or 0 = Fδ x + Gδ u + Eₙ d (delta), F built independently by shift_matrix
        let (p, n) = (3, 2);
        let nn = n * p;
        let mut next = pseudo_random(0.37);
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

    /// A design of `p` channels, order `n`, from fixed pseudo-random entries: `B1` near
    /// `I`, the rest small.
    fn pseudo_random_design(p: usize, n: usize, seed: f64) -> Design {
        let mut next = pseudo_random(seed);
        let mut d = Design::zeros(p, n);
        for x in d.fcol.iter_mut().chain(d.g.iter_mut()).chain(d.kp.iter_mut()) {
            *x = 0.6 * next();
        }
        for i in 0..p {
            d.g[i * p + i] += 1.0;
        }
        d
    }

    /// The kernels on stack matrices (`by_block!`) against the same kernels on heap
    /// matrices (`Dyn`): bit for bit, but for `N = 4` states, where nalgebra sums the
    /// dot products of fixed-size 4-vectors pairwise (`(a + c) + (b + d)`) and those of
    /// run-time sized ones in order; there to rounding.
    #[test]
    fn stack_and_heap_kernels_agree() {
        let imp = ContinuousImpl::ZohDirect;
        for (p, n) in [(2, 1), (2, 2), (2, 3), (3, 1), (3, 2)] {
            let nn = n * p;
            for (trial, seed) in [0.37, 0.11, 0.73].into_iter().enumerate() {
                let model = pseudo_random_design(p, n, seed);
                let (mut stack, mut heap) = (model.clone(), model.clone());
                let (mut w1, mut w2, mut w3, mut w4) = (Warm::new(nn), Warm::new(nn), Warm::new(nn), Warm::new(nn));
                let ok_stack = [
                    lq_gain(&mut stack, Some(0.5), 1e-2, &mut w1),
                    continuous_design(&mut stack, 1e-2, 1e-3, 0.5, &mut w1, &mut w2),
                ];
                let ok_heap = [
                    lq_gain_in((Dyn(p), Dyn(nn)), &mut heap, Some(0.5), 1e-2, &mut w3),
                    continuous_design_in((Dyn(p), Dyn(nn)), &mut heap, 1e-2, 1e-3, 0.5, &mut w3, &mut w4),
                ];
                assert_eq!(ok_stack, ok_heap, "p = {p}, n = {n}, trial {trial}");
                assert!(ok_stack.iter().all(|&ok| ok), "p = {p}, n = {n}, trial {trial}: a design failed");
                let (mut loop_stack, mut loop_heap) = (vec![0.0; 4 * nn * nn], vec![0.0; 4 * nn * nn]);
                closed_loop_matrix_stack(&model, &stack, imp, &mut loop_stack);
                closed_loop_matrix((Dyn(p), Dyn(nn)), &model, &heap, 0.5, 1.0, imp, &mut loop_heap);
                let (mut fb_stack, mut fb_heap) = (model.clone(), model.clone());
                assert!(lq_compensator(&mut fb_stack, 1e-2, 0.5, imp));
                assert!(lq_compensator_in((Dyn(p), Dyn(nn)), &mut fb_heap, 1e-2, 0.5, imp));
                let pairs: [(&[f64], &[f64]); 10] = [
                    (&stack.l, &heap.l),
                    (&stack.kc, &heap.kc),
                    (&stack.kf, &heap.kf),
                    (&stack.phi, &heap.phi),
                    (&stack.gam, &heap.gam),
                    (&loop_stack, &loop_heap),
                    (&fb_stack.phi, &fb_heap.phi),
                    (&fb_stack.kc, &fb_heap.kc),
                    (w1.x.as_slice(), w3.x.as_slice()),
                    (w2.x.as_slice(), w4.x.as_slice()),
                ];
                for (k, (a, b)) in pairs.into_iter().enumerate() {
                    if nn == 4 {
                        let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                        let diff = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                        assert!(diff <= 1e-12 * scale, "p = {p}, n = {n}, trial {trial}, pair {k}: {diff:e}");
                    } else {
                        let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                        assert!(same, "p = {p}, n = {n}, trial {trial}, pair {k}: {a:?} vs {b:?}");
                    }
                }
            }
        }
    }

    /// [`closed_loop_matrix`] through `by_block!`, as [`sampled_loop_stable`] calls it.
    fn closed_loop_matrix_stack(model: &Design, d: &Design, imp: ContinuousImpl, out: &mut [f64]) {
        by_block!(d.p, d.nn, closed_loop_matrix, (model, d, 0.5, 1.0, imp, &mut *out));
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
        assert_eq!(zeros(Formulation::Shift, &g, &eye, p, n, 1.0, 1.0, &mut w), Zeros::Unstable);
        g[7] = 0.9; // zeros 0.5 and -0.9: ringing beyond ringing_limit = 0.8
        assert_eq!(zeros(Formulation::Shift, &g, &eye, p, n, 1.0, 1.0, &mut w), Zeros::Cancellable);
        assert_eq!(zeros(Formulation::Shift, &g, &eye, p, n, 1.0, 0.8, &mut w), Zeros::Ringing);
        assert_eq!(zeros(Formulation::Shift, &g, &eye, p, n, 1.0, 0.95, &mut w), Zeros::Cancellable);
        // delta: β1 γ + β2 with β2 = -0.5 β1 → γ = 0.5, z = 1 + Ts γ: stable for Ts = 1? |1.5| no
        let mut gd = vec![0.0; 8];
        gd[0] = 1.0;
        gd[3] = 1.0;
        gd[4] = 0.5;
        gd[7] = 0.5; // γ = -0.5: z = 1 - 0.5 Ts
        assert_eq!(zeros(Formulation::Delta, &gd, &eye, p, n, 1.0, 1.0, &mut w), Zeros::Cancellable);
        assert_eq!(zeros(Formulation::Delta, &gd, &eye, p, n, 5.0, 1.0, &mut w), Zeros::Unstable); // z = -1.5
        // Ts = 3.8: z = -0.9, stable but beyond ringing_limit = 0.8
        assert_eq!(zeros(Formulation::Delta, &gd, &eye, p, n, 3.8, 0.8, &mut w), Zeros::Ringing);
        assert_eq!(zeros(Formulation::Delta, &gd, &eye, p, n, 3.8, 0.95, &mut w), Zeros::Cancellable);
        assert_eq!(zeros(Formulation::Continuous, &gd, &eye, p, n, 5.0, 0.5, &mut w), Zeros::Cancellable); // s = -0.5
    }
}
