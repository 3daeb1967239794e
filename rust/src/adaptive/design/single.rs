//! The `p = 1` kernels of step 3 ([`super`]): the single-channel model's tests and
//! gains on the vectors of its [`Design`] — the zero test on the polynomial `B̂`, the
//! LQ row (the closed-form `n = 2` Riccati kernel of [`riccati::small`] from a warm
//! start, the generic solve with static dimensions otherwise), the continuous design,
//! the sampled-loop test by the characteristic polynomial, the fallback compensator and
//! the steady state for a set point.

use nalgebra::{DMatrix, DefaultAllocator, Dim, OMatrix, U1};

use super::{companion, lq_compensator_matrices, shift_matrix, zoh_pair, Design, LawGains, Warm};
use crate::adaptive::config::{ContinuousImpl, Formulation};
use crate::adaptive::safeguard::Zeros;
use crate::poly;
use crate::riccati::{self, RiccatiDims};
use crate::riccati::small::Sym2;

/// The steady state of the single-channel model for the output `r`
/// (`docs/tracking.md`): `x_ss` into `xss`, `u_ss` returned, from `x = F x + g u + eₙ d̂`
/// (shift) or `0 = Fδ x + gδ u + eₙ d̂δ` (delta and continuous), with `h x = r`. Needs
/// `B(1) ≠ 0` (checked by the redesign).
#[inline(always)]
pub(crate) fn steady_state(fc: &[f64], g: &[f64], dhat: f64, r: f64, delta_ts: Option<f64>, xss: &mut [f64]) -> f64 {
    let n = fc.len();
    let g = &g[..n];
    match delta_ts {
        None => {
            // Σ rows: r (1 - Σ fcol) = B(1) u + d, i.e. u = (A(1) r - d)/B(1); then
            // x_n = fcol_n r + g_n u + d, x_i = fcol_i r + x_(i+1) + g_i u
            let a1 = 1.0 - fc.iter().sum::<f64>();
            let u = (a1 * r - dhat) / g.iter().sum::<f64>();
            let mut next = dhat;
            for i in (0..n).rev() {
                next += fc[i] * r + g[i] * u;
                xss[i] = next;
            }
            xss[0] = r; // equal to the sum above up to roundoff; h x = r exactly
            u
        }
        Some(_) => {
            // row n: 0 = fcol_n r + g_n u + d, i.e. u = (αn r - dδ)/βn;
            // rows i < n: x_(i+1) = -fcol_i r - g_i u
            let u = -(fc[n - 1] * r + dhat) / g[n - 1];
            xss[0] = r;
            for i in 0..n - 1 {
                xss[i + 1] = -(fc[i] * r + g[i] * u);
            }
            u
        }
    }
}

/// `B(1)` in shift units, the static gain the set point divides by
/// (`docs/tracking.md`): `Σ b̂` (shift), `Tsⁿ β̂n` for a delta model.
#[inline(always)]
pub(crate) fn static_input_gain(g: &[f64], delta_ts: Option<f64>) -> f64 {
    let n = g.len();
    match delta_ts {
        None => g.iter().sum(),
        Some(ts) => ts.powi(n as i32) * g[n - 1],
    }
}

/// The control gain as a row acting on `x̂[t|t]` for the filter-based designs,
/// `Kc = l F` with `F` the model's shift matrix (delta: `I + Ts Fδ`).
pub(crate) fn filter_control_gain(fcol: &[f64], l: &[f64], delta_ts: Option<f64>) -> Vec<f64> {
    let n = fcol.len();
    let f = shift_matrix(nalgebra::Dyn(n), fcol, delta_ts);
    (0..n).map(|j| (0..n).map(|i| l[i] * f[(i, j)]).sum()).collect()
}

/// Workspaces of the zero test ([`Formulation::zeros_stable`]).
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct ZeroWorkspace {
    ws: Vec<f64>,
    ws2: Vec<f64>,
}

impl ZeroWorkspace {
    pub(crate) fn new(n: usize) -> Self {
        ZeroWorkspace { ws: vec![0.0; n + 1], ws2: vec![0.0; n + 1] }
    }
}

/// The formulation's model-level tests (what the redesign of step 3 asks of it).
impl Formulation {
    /// Where the zeros of the estimated `B` (`g`: `b1 z^(n-1) + …` or `β(γ)`) are:
    /// inside the disc with diameter `[-ringing_limit, 1]` of the z-plane (the zeros
    /// cheap control may cancel), elsewhere inside the formulation's stability region,
    /// or outside it (`docs/conventions.md`, "Safeguards"). The continuous formulation
    /// tests the stability region only.
    #[inline(always)]
    pub(crate) fn zeros(self, g: &[f64], ts: f64, ringing_limit: f64, w: &mut ZeroWorkspace) -> Zeros {
        if ringing_limit < 1.0 && self != Formulation::Continuous {
            let (c, r) = ringing_disc(ringing_limit);
            if self.zeros_in_disc(g, ts, c, r, w) {
                return Zeros::Cancellable;
            }
            return if self.zeros_stable(g, ts, w) { Zeros::Ringing } else { Zeros::Unstable };
        }
        if self.zeros_stable(g, ts, w) {
            Zeros::Cancellable
        } else {
            Zeros::Unstable
        }
    }

    /// Are the zeros of the estimated `B` inside the formulation's stability region
    /// (`docs/conventions.md`, "Time bases")? Shift `|z| < 1`; delta `|1 + Ts γ| < 1`;
    /// continuous `Re s < 0`.
    pub(crate) fn zeros_stable(self, g: &[f64], ts: f64, w: &mut ZeroWorkspace) -> bool {
        let n = g.len();
        match self {
            Formulation::Shift => poly::schur_stable_in(g, &mut w.ws),
            Formulation::Delta if n == 2 => {
                // one zero γ = -β2/β1, at z = 1 + Ts γ (the per-sample case of the paper)
                (1.0 - ts * g[1] / g[0]).abs() < 1.0
            }
            Formulation::Delta => {
                // roots γ of β(γ) map to z = 1 + Ts γ: test β((z - 1)/Ts)
                poly::compose_affine_into(g, -1.0 / ts, 1.0 / ts, &mut w.ws2);
                poly::schur_stable_in(&w.ws2[..n], &mut w.ws)
            }
            Formulation::Continuous => poly::hurwitz_stable(g),
        }
    }

    /// Shift and delta: are the zeros (in `z`; delta `z = 1 + Ts γ`) inside the disc
    /// `|z - c| < r`? The polynomial of `w = (z - c)/r` is tested by Schur–Cohn.
    fn zeros_in_disc(self, g: &[f64], ts: f64, c: f64, r: f64, w: &mut ZeroWorkspace) -> bool {
        let n = g.len();
        if self == Formulation::Delta {
            if n == 2 {
                return (1.0 - ts * g[1] / g[0] - c).abs() < r;
            }
            // γ = (z - 1)/Ts with z = c + r w
            poly::compose_affine_into(g, (c - 1.0) / ts, r / ts, &mut w.ws2);
        } else {
            if n == 2 {
                // one zero z = -b2/b1
                return (-(g[1] / g[0]) - c).abs() < r;
            }
            poly::compose_affine_into(g, c, r, &mut w.ws2);
        }
        poly::schur_stable_in(&w.ws2[..n], &mut w.ws)
    }
}

/// The disc of the zeros cheap control may cancel: the one with diameter
/// `[-ringing_limit, 1]`, as its centre and radius.
#[inline(always)]
pub(crate) fn ringing_disc(ringing_limit: f64) -> (f64, f64) {
    ((1.0 - ringing_limit) / 2.0, (1.0 + ringing_limit) / 2.0)
}

/// LQ row `L = -(ρ + gᵀXg)⁻¹ gᵀX` with `X` the DARE solution for `Q = hᵀh`, `R = ρ`
/// on the shift-unit model (delta: `F = I + Ts Fδ`, `G = Ts gδ`), warm-started.
pub(crate) fn lq_row<D: Dim>(
    d: D,
    fcol: &[f64],
    g: &[f64],
    delta_ts: Option<f64>,
    rho: f64,
    warm: &mut Warm,
    l: &mut [f64],
) -> bool
where
    DefaultAllocator: RiccatiDims<D, U1>,
{
    if small_kernel(fcol.len()) && warm.valid {
        if let Some(ok) = lq_row2(fcol, g, delta_ts, rho, warm, l) {
            return ok;
        }
    }
    let f = shift_matrix(d, fcol, delta_ts);
    let mut gm = OMatrix::<f64, D, U1>::from_fn_generic(d, U1, |i, _| g[i]);
    if let Some(ts) = delta_ts {
        gm *= ts;
    }
    let mut q = OMatrix::<f64, D, D>::zeros_generic(d, d);
    q[(0, 0)] = 1.0;
    let r = OMatrix::<f64, U1, U1>::from_element(rho);
    let x0 = warm.valid.then(|| OMatrix::<f64, D, D>::from_column_slice_generic(d, d, warm.x.as_slice()));
    let x = match riccati::dare(&f, &gm, &q, &r, x0.as_ref()) {
        Ok(sol) => sol.x,
        Err(_) => {
            warm.valid = false;
            return false;
        }
    };
    let xg = &x * &gm;
    let den = rho + gm.dot(&xg);
    for (li, v) in l.iter_mut().zip(xg.iter()) {
        *li = -v / den;
    }
    if !row_finite(l) {
        warm.valid = false;
        return false;
    }
    warm.x.as_mut_slice().copy_from_slice(x.as_slice());
    warm.valid = true;
    true
}

#[cfg(test)]
thread_local! {
    /// Tests: `true` sends n = 2 through the generic solver (the kernel's reference).
    pub(crate) static GENERIC_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether `n = 2` designs go through [`riccati::small`] (always, outside tests).
#[inline(always)]
fn small_kernel(n: usize) -> bool {
    #[cfg(test)]
    if GENERIC_ONLY.with(|c| c.get()) {
        return false;
    }
    n == 2
}

/// A warm `X` (column-major `n × n`) as the packed symmetric `[x11, x12, x22]` of
/// [`riccati::small`].
#[inline(always)]
fn sym2(x: &[f64]) -> Sym2 {
    [x[0], x[2], x[3]]
}

#[inline(always)]
fn unsym2(x: &Sym2, out: &mut [f64]) {
    out.copy_from_slice(&[x[0], x[1], x[1], x[2]]);
}

/// [`lq_row`] for `n = 2` from a valid warm start through the closed-form kernel
/// [`riccati::small::dare2_warm`] (same equations, same stopping rule); `None` when the
/// kernel declines (the start does not stabilise, Newton does not settle): the caller
/// then runs the generic solve from the same start.
fn lq_row2(fcol: &[f64], g: &[f64], delta_ts: Option<f64>, rho: f64, warm: &mut Warm, l: &mut [f64]) -> Option<bool> {
    // F = [[f1, 1], [f2, 0]] (`companion`); delta: F = I + Ts Fδ, G = Ts gδ (`shift_matrix`)
    let (mut a, mut b) = ([[fcol[0], 1.0], [fcol[1], 0.0]], [g[0], g[1]]);
    if let Some(ts) = delta_ts {
        for row in a.iter_mut() {
            row[0] *= ts;
            row[1] *= ts;
        }
        a[0][0] += 1.0;
        a[1][1] += 1.0;
        b[0] *= ts;
        b[1] *= ts;
    }
    let (x, _) = riccati::small::dare2_warm(&a, &b, &[1.0, 0.0, 0.0], rho, &sym2(warm.x.as_slice()))?;
    // X g and ρ + gᵀ X g as the generic path forms them (`&x * &gm`, `gm.dot(&xg)`)
    let xg = [x[0] * b[0] + x[1] * b[1], x[1] * b[0] + x[2] * b[1]];
    let den = rho + (b[0] * xg[0] + b[1] * xg[1]);
    l[0] = -xg[0] / den;
    l[1] = -xg[1] / den;
    if !(l[0] + l[1]).is_finite() {
        warm.valid = false;
        return Some(false);
    }
    unsym2(&x, warm.x.as_mut_slice());
    Some(true)
}

/// A finite LQ row: `X g` and `ρ + gᵀ X g` can overflow for a finite but huge model
/// (an estimate driven by outliers), and a design with `inf / inf` in it is refused, as
/// the p × p design refuses one (`mimo::design::lq_gain`). One sum: it is non-finite
/// when an entry is (or when the gains are beyond 1e308 together, refused as well).
#[inline]
fn row_finite(l: &[f64]) -> bool {
    l.iter().sum::<f64>().is_finite()
}

/// The stabilising solution of the single-input CARE `AᵀX + XA − XBρ⁻¹BᵀX + Q = 0`
/// warm-started from `w`: for `n = 2` from a valid warm start the closed-form kernel
/// [`riccati::small::care2_warm`] on `small` (`A` 2 × 2, `B` a 2-vector, `Q` packed),
/// the generic solve from the same start when it declines or otherwise. `None` (and the
/// warm start invalidated) when the generic solve fails.
#[inline(always)]
fn care_warm<D: Dim>(
    d: D,
    small: Option<([[f64; 2]; 2], [f64; 2], Sym2)>,
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, U1>,
    q: &OMatrix<f64, D, D>,
    rho: f64,
    w: &mut Warm,
) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: RiccatiDims<D, U1>,
{
    let x2 = small.filter(|_| w.valid).and_then(|(a2, b2, q2)| riccati::small::care2_warm(&a2, &b2, &q2, rho, &sym2(w.x.as_slice())));
    if let Some((x, _)) = x2 {
        let mut m = OMatrix::<f64, D, D>::zeros_generic(d, d);
        unsym2(&x, m.as_mut_slice());
        return Some(m);
    }
    let x0 = w.valid.then(|| OMatrix::<f64, D, D>::from_column_slice_generic(d, d, w.x.as_slice()));
    match riccati::care(a, b, q, &OMatrix::<f64, U1, U1>::from_element(rho), x0.as_ref()) {
        Ok(sol) => Some(sol.x),
        Err(_) => {
            w.valid = false;
            None
        }
    }
}

/// Continuous-time LQG/LTR from the delta model (section 6, `docs/conventions.md`): CARE (32)-(33) for `Kc`
/// (`Q = CᵀC`, `R = ρ`), the dual CARE (35)-(36) for `Kf` (`LᵀL = k kᵀ`, `μ`), then the
/// exact ZOH of the compensator (31), `x̂' = (A + B Kc - Kf C) x̂ + Kf y`, `u = Kc x̂`.
pub(crate) fn continuous_design<D: Dim>(
    d: D,
    cand: &mut Design,
    rho: f64,
    mu: f64,
    ts: f64,
    wc: &mut Warm,
    wf: &mut Warm,
) -> bool
where
    DefaultAllocator: RiccatiDims<D, U1>,
{
    let n = cand.fcol.len();
    let a = companion(d, cand.fcol.as_slice());
    let b = OMatrix::<f64, D, U1>::from_fn_generic(d, U1, |i, _| cand.g[i]);
    let mut cc = OMatrix::<f64, D, D>::zeros_generic(d, d);
    cc[(0, 0)] = 1.0; // CᵀC with C = e1ᵀ
    // the CARE (32): A, B, Q = CᵀC, R = ρ
    let small = small_kernel(n);
    let a2 = [[cand.fcol[0], 1.0], [cand.fcol.get(1).copied().unwrap_or(0.0), 0.0]];
    let Some(pc) = care_warm(d, small.then(|| (a2, [b[0], b[n - 1]], [1.0, 0.0, 0.0])), &a, &b, &cc, rho, wc) else {
        return false;
    };
    let k = OMatrix::<f64, D, U1>::from_fn_generic(d, U1, |i, _| cand.kp[i]);
    let llt = &k * k.transpose();
    let mut ct = OMatrix::<f64, D, U1>::zeros_generic(d, U1);
    ct[(0, 0)] = 1.0;
    let at = a.transpose();
    // the dual CARE (35): Aᵀ, Cᵀ = e1, Q = k kᵀ
    let at2 = [[a2[0][0], a2[1][0]], [a2[0][1], a2[1][1]]];
    let small_f = small.then(|| (at2, [1.0, 0.0], [llt[0], llt[1], llt[n * n - 1]]));
    let Some(pf) = care_warm(d, small_f, &at, &ct, &llt, mu, wf) else {
        return false;
    };
    // (33): Kc = -(1/ρ) Bᵀ P;  (36): Kf = (1/μ) P Cᵀ
    let kc = pc.transpose() * &b * (-1.0 / rho); // (Bᵀ P)ᵀ = P B (P symmetric)
    let kf = pf.column(0) / mu;
    let mut acl = a;
    for i in 0..n {
        for j in 0..n {
            acl[(i, j)] += b[i] * kc[j];
        }
        acl[(i, 0)] -= kf[i];
    }
    let (phi, gam) = zoh_pair(d, &acl, &kf.clone_owned(), ts);
    if phi.iter().chain(gam.iter()).any(|v| !v.is_finite()) {
        return false;
    }
    cand.kc.as_mut_slice().copy_from_slice(kc.as_slice());
    cand.kf.as_mut_slice().copy_from_slice(kf.as_slice());
    for i in 0..n {
        for j in 0..n {
            cand.phi[i * n + j] = phi[(i, j)]; // row-major
        }
    }
    cand.gam.as_mut_slice().copy_from_slice(gam.as_slice());
    wc.x.as_mut_slice().copy_from_slice(pc.as_slice());
    wc.valid = true;
    wf.x.as_mut_slice().copy_from_slice(pf.as_slice());
    wf.valid = true;
    true
}

/// Buffers for [`sampled_loop_stable`]: the closed-loop matrix, its characteristic
/// polynomial and the Faddeev–LeVerrier iterates (`k = 2n`).
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct LoopWorkspace {
    k: usize,
    m: Vec<f64>,
    mk: Vec<f64>,
    tmp: Vec<f64>,
    coef: Vec<f64>,
    schur: Vec<f64>,
}

impl LoopWorkspace {
    /// The size `k` of the closed-loop matrix it holds.
    pub(crate) fn size(&self) -> usize {
        self.k
    }

    pub(crate) fn new(k: usize) -> Self {
        LoopWorkspace {
            k,
            m: vec![0.0; k * k],
            mk: vec![0.0; k * k],
            tmp: vec![0.0; k * k],
            coef: vec![0.0; k + 1],
            schur: vec![0.0; k + 1],
        }
    }
}

/// Does the sampled compensator of `d` stabilise the model of `model`, its input gain
/// `B` scaled by `gain` (`1.0`: the model itself; the gain-margin test of
/// [`super::DETUNED_GAIN_MARGIN`] otherwise)? (`model` and `d` are the same design for
/// the candidate's own test; the held design against the current model for the policy
/// of [`super::safeguard`].)
/// The model in shift units (`F = I + Ts A`, `G = Ts B`, `H = e1ᵀ`, the delta model's
/// exact shift form) in feedback with the compensator as it runs
/// (`x̂[t+1] = Φ x̂[t] + Γ y[t]`; `u[t] = Kc x̂[t+1]` or `Kc x̂[t]`): the `2n×2n`
/// closed-loop matrix's characteristic polynomial (Faddeev–LeVerrier) must be Schur
/// stable. Allocation-free.
pub(crate) fn sampled_loop_stable(model: &Design, d: &Design, ts: f64, gain: f64, imp: ContinuousImpl, w: &mut LoopWorkspace) -> bool {
    let n = d.fcol.len();
    let k = w.k;
    let m = &mut w.m; // row-major k×k: [[F + G u_x H, G u_c], [Γ H, Φ]]
    m.fill(0.0);
    // u[t] = ux·y[t] + uc·x̂[t]: zoh-direct reads Kc (Φ x̂ + Γ y), zoh reads Kc x̂
    let direct = imp.reads_after_update();
    let ux = if direct { d.kc.iter().zip(&d.gam).fold(0.0, |s, (a, b)| s + a * b) } else { 0.0 };
    let uc = |j: usize| -> f64 {
        if direct {
            (0..n).map(|i| d.kc[i] * d.phi[i * n + j]).sum()
        } else {
            d.kc[j]
        }
    };
    for i in 0..n {
        // F = I + Ts A (observer canonical A: first column fcol, superdiagonal ones)
        m[i * k + i] += 1.0;
        m[i * k] += ts * model.fcol[i];
        if i + 1 < n {
            m[i * k + i + 1] += ts;
        }
        let gi = gain * ts * model.g[i];
        m[i * k] += gi * ux; // G ux H, H = e1ᵀ
        for j in 0..n {
            m[i * k + n + j] = gi * uc(j);
            m[(n + i) * k + n + j] = d.phi[i * n + j];
        }
        m[(n + i) * k] = d.gam[i];
    }
    loop_spectrum_stable(w)
}

/// The largest model order whose held-design test runs on the stack polynomials of
/// [`law_loop_stable`] (above it: the `2n × 2n` matrix).
const POLY_STACK: usize = 16;

/// Does the shift / delta law `law` stabilise the single-channel model (`fcol`, `g`)?
/// The closed loop of [`super::law_loop_matrix`] by its characteristic polynomial,
/// formed from `n × n` pieces rather than the `2n × 2n` matrix:
/// `A(z) D(z) − B(z) N(z)` with `B/A` the model (shift units: `z = 1 + Ts γ` for a delta
/// model, whose `Bδ/Aδ` is taken at `γ = (z − 1)/Ts`) and `N/D` the law as the
/// compensator `u = K(z) y` of [`super::lq_compensator_matrices`]:
/// `D = det(zI − Φ)`, `N = z Kc adj(zI − Φ) Γ` (filter law, read after the update) or
/// `Kc adj(zI − Φ) Γ` (predictor law), by Faddeev–LeVerrier on `Φ`. Schur stable:
/// `true`. Allocation-free; the held-design test of the controller and of the SIMD lanes.
pub(crate) fn law_loop_stable(
    model: (&[f64], &[f64]),
    law: &LawGains<'_>,
    delta_ts: Option<f64>,
    predictor: bool,
    w: &mut LoopWorkspace,
) -> bool {
    law_loop_stable_at(model, law, delta_ts, predictor, &[1.0], w)
}

/// Does the law of [`law_loop_stable`] keep the gain margin of the detuned designs
/// ([`super::DETUNED_GAIN_MARGIN`]): is its loop stable with the model's `B` scaled by
/// `1 / margin` and by `margin`? The polynomials `A D` and `B N` are formed once.
pub(crate) fn law_loop_robust(
    model: (&[f64], &[f64]),
    law: &LawGains<'_>,
    delta_ts: Option<f64>,
    predictor: bool,
    w: &mut LoopWorkspace,
) -> bool {
    if model.0.len() > POLY_STACK {
        let mut scaled = vec![0.0; model.1.len()];
        return super::keeps_gain_margin(model.1, &mut scaled, |g| law_loop_stable((model.0, g), law, delta_ts, predictor, w));
    }
    law_loop_stable_at(model, law, delta_ts, predictor, &super::MARGIN_SCALES, w)
}

/// [`law_loop_stable`] for the model's `B` scaled by each of `scales` in turn (`[1.0]`:
/// the model itself; more than one only for orders up to `POLY_STACK`).
#[inline(always)]
fn law_loop_stable_at(
    model: (&[f64], &[f64]),
    law: &LawGains<'_>,
    delta_ts: Option<f64>,
    predictor: bool,
    scales: &[f64],
    w: &mut LoopWorkspace,
) -> bool {
    let n = model.0.len();
    debug_assert_eq!(w.k, 2 * n);
    let args = (model, law, delta_ts, predictor);
    match n {
        // the orders of the specialised steps and the lanes: loops of known length
        1 => law_poly_stable::<1, 3, true>(1, args, scales, &mut w.schur),
        2 => law_poly_stable::<2, 5, true>(2, args, scales, &mut w.schur),
        3 => law_poly_stable::<3, 7, true>(3, args, scales, &mut w.schur),
        4 => law_poly_stable::<4, 9, true>(4, args, scales, &mut w.schur),
        n if n <= POLY_STACK => law_poly_stable::<POLY_STACK, { 2 * POLY_STACK + 1 }, false>(n, args, scales, &mut w.schur),
        _ => {
            debug_assert_eq!(scales, &[1.0]);
            super::law_loop_matrix(model, law, 1, delta_ts, predictor, &mut w.m, &mut w.tmp);
            loop_spectrum_stable(w)
        }
    }
}

/// The arguments of [`law_loop_stable`] that its kernel takes.
type LawArgs<'a> = ((&'a [f64], &'a [f64]), &'a LawGains<'a>, Option<f64>, bool);

/// [`law_loop_stable`] for an order `n ≤ CAP` on stack arrays (`EXACT`: `n = CAP`, known
/// at compile time; `PL = 2 CAP + 1`, the polynomials' room), stable for the model's `B`
/// scaled by every one of `scales`; `ws` is the Schur test's workspace (`≥ 2n + 1`).
#[inline(never)]
fn law_poly_stable<const CAP: usize, const PL: usize, const EXACT: bool>(
    n_run: usize,
    args: LawArgs<'_>,
    scales: &[f64],
    ws: &mut [f64],
) -> bool {
    let (model, law, delta_ts, predictor) = args;
    let n = if EXACT { CAP } else { n_run };
    let s = delta_ts.unwrap_or(1.0);
    // Φ, the adjugate term B_k and a product; the polynomials A (n + 1), B (n), D (n + 1),
    // N (n + 1), a buffer, and A D − B N (2n + 1)
    let (mut phi, mut bk, mut prod) = ([[0.0f64; CAP]; CAP], [[0.0f64; CAP]; CAP], [[0.0f64; CAP]; CAP]);
    let mut polys = [[0.0f64; PL]; 7];
    let [pa, pb, pd, pn, tmp, coef, ad] = &mut polys;
    let (pa, pb, pd, pn) = (&mut pa[..n + 1], &mut pb[..n], &mut pd[..n + 1], &mut pn[..n + 1]);
    let (tmp, coef, ad) = (&mut tmp[..n + 1], &mut coef[..2 * n + 1], &mut ad[..2 * n + 1]);
    // the model's A and B, descending: zⁿ − Σ fcol_i z^(n-1-i) and Σ g_i z^(n-1-i)
    pa[0] = 1.0;
    for i in 0..n {
        pa[i + 1] = -model.0[i];
        pb[i] = model.1[i];
    }
    if let Some(ts) = delta_ts {
        // Aδ, Bδ at γ = (z − 1)/Ts: the same roots, B/A the shift-unit transfer function
        tmp.copy_from_slice(pa);
        poly::compose_affine_into(tmp, -1.0 / ts, 1.0 / ts, pa);
        tmp[..n].copy_from_slice(pb);
        poly::compose_affine_into(&tmp[..n], -1.0 / ts, 1.0 / ts, pb);
    }
    // the law's F (shift units), then Φ and the row Kc
    let f = |i: usize, j: usize| super::shift_entry(law.fcol, 1, delta_ts, i, j);
    let l = |j: usize| -> f64 {
        if law.cheap {
            if j == 0 { law.linv[0] } else { 0.0 }
        } else {
            law.l[j]
        }
    };
    let mut kc = [0.0f64; CAP];
    if predictor {
        // Kc = L F, Φ = F + G Kc − Kp e1ᵀ
        for (j, k) in kc[..n].iter_mut().enumerate() {
            *k = (0..n).fold(0.0, |acc, r| acc + l(r) * f(r, j));
        }
        for i in 0..n {
            for j in 0..n {
                let mut v = f(i, j) + s * law.g[i] * kc[j];
                if j == 0 {
                    v -= s * law.kp[i];
                }
                phi[i][j] = v;
            }
        }
    } else {
        // Kc = L, Φ = (F − Kp e1ᵀ)(I + G L)
        for (j, k) in kc[..n].iter_mut().enumerate() {
            *k = l(j);
        }
        for i in 0..n {
            for j in 0..n {
                let mut v = 0.0;
                for r in 0..n {
                    let fk = f(i, r) - if r == 0 { s * law.kp[i] } else { 0.0 };
                    let ig = if r == j { 1.0 } else { 0.0 } + s * law.g[r] * kc[j];
                    v += fk * ig;
                }
                phi[i][j] = v;
            }
        }
    }
    // Faddeev–LeVerrier: B_0 = I, c_k = −tr(Φ B_(k-1))/k, B_k = Φ B_(k-1) + c_k I;
    // D = zⁿ + c_1 zⁿ⁻¹ + …, Kc adj(zI − Φ) Γ = Σ (Kc B_k Γ) z^(n-1-k), Γ = s Kp
    let mut gam = [0.0f64; CAP];
    for (g, k) in gam[..n].iter_mut().zip(law.kp) {
        *g = s * k;
    }
    for (i, row) in bk[..n].iter_mut().enumerate() {
        row[i] = 1.0;
    }
    pd[0] = 1.0;
    for k in 1..=n {
        pn[k - 1] = (0..n).fold(0.0, |acc, i| acc + kc[i] * (0..n).fold(0.0, |a, j| a + bk[i][j] * gam[j]));
        for i in 0..n {
            for j in 0..n {
                prod[i][j] = (0..n).fold(0.0, |a, r| a + phi[i][r] * bk[r][j]);
            }
        }
        let c = -(0..n).map(|i| prod[i][i]).sum::<f64>() / k as f64;
        pd[k] = c;
        bk = prod;
        for (i, row) in bk[..n].iter_mut().enumerate() {
            row[i] += c;
        }
    }
    // N: the filter law's extra z raises the numerator one power (pn[..n], then 0); the
    // predictor's has degree n − 1 (shifted to the low end)
    if predictor {
        for k in (1..=n).rev() {
            pn[k] = pn[k - 1];
        }
        pn[0] = 0.0;
    }
    // A D − s B N, descending; B N has degree ≤ 2n − 1
    for (i, a) in pa.iter().enumerate() {
        for (j, d) in pd.iter().enumerate() {
            ad[i + j] += a * d;
        }
    }
    for &k in scales {
        coef.copy_from_slice(ad);
        for (i, b) in pb.iter().enumerate() {
            let b = k * b;
            for (j, nv) in pn.iter().enumerate() {
                coef[1 + i + j] -= b * nv;
            }
        }
        if !poly::schur_stable_in(coef, ws) {
            return false;
        }
    }
    true
}

/// Is the characteristic polynomial of the `k × k` matrix in `w.m` Schur stable?
#[inline(always)]
fn loop_spectrum_stable(w: &mut LoopWorkspace) -> bool {
    let (k, m) = (w.k, &w.m);
    match k {
        2 => poly::charpoly_fixed::<2>(m, &mut w.coef),
        4 => poly::charpoly_fixed::<4>(m, &mut w.coef),
        6 => poly::charpoly_fixed::<6>(m, &mut w.coef),
        8 => poly::charpoly_fixed::<8>(m, &mut w.coef),
        _ => poly::charpoly_into(m, k, &mut w.coef, &mut w.mk, &mut w.tmp),
    }
    poly::schur_stable_in(&w.coef, &mut w.schur)
}

/// The fallback compensator of the continuous formulation (`docs/conventions.md`,
/// "Safeguards"): the discrete-time LQ gain of the delta model in shift units
/// (`F = I + Ts Fδ`, `G = Ts gδ`, the DARE of [`lq_row`] solved cold) with the model's own
/// predictor gain `Kp = Ts kpδ` (22), written as the compensator (`Φ`, `Γ`, `Kc`) that the
/// continuous law runs ([`lq_compensator_matrices`]); `Kf` reports `kpδ`. `false` when
/// the DARE fails or a gain is not finite. Off the per-sample path (it allocates).
pub(crate) fn lq_compensator(cand: &mut Design, rho: f64, ts: f64, imp: ContinuousImpl) -> bool {
    let n = cand.fcol.len();
    let mut l = vec![0.0; n];
    if !lq_row(nalgebra::Dyn(n), cand.fcol.as_slice(), cand.g.as_slice(), Some(ts), rho, &mut Warm::new(n), &mut l) {
        return false;
    }
    let f = shift_matrix(nalgebra::Dyn(n), cand.fcol.as_slice(), Some(ts));
    let g = DMatrix::from_fn(n, 1, |i, _| ts * cand.g[i]);
    let kp = DMatrix::from_fn(n, 1, |i, _| ts * cand.kp[i]);
    let Some((phi, kc)) = lq_compensator_matrices(&f, &g, &kp, &DMatrix::from_row_slice(1, n, &l), imp) else {
        return false;
    };
    for i in 0..n {
        for j in 0..n {
            cand.phi[i * n + j] = phi[(i, j)]; // row-major
        }
    }
    for i in 0..n {
        cand.gam[i] = kp[(i, 0)];
        cand.kc[i] = kc[(0, i)];
    }
    cand.kf.copy_from_slice(&cand.kp);
    cand.l.copy_from_slice(&l);
    cand.cheap = false;
    true
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The spectral radius of the `2n × 2n` closed loop of [`super::super::law_loop_matrix`].
    fn radius(model: (&[f64], &[f64]), law: &LawGains<'_>, delta_ts: Option<f64>, predictor: bool) -> f64 {
        let n = model.0.len();
        let k = 2 * n;
        let (mut m, mut u) = (vec![0.0; k * k], vec![0.0; k]);
        super::super::law_loop_matrix(model, law, 1, delta_ts, predictor, &mut m, &mut u);
        DMatrix::from_row_slice(k, k, &m).complex_eigenvalues().iter().map(|z| z.re.hypot(z.im)).fold(0.0, f64::max)
    }

    /// The roots of `g[0] x^(m-1) + … + g[m-1]` by the eigenvalues of its companion matrix.
    fn roots(g: &[f64]) -> Vec<nalgebra::Complex<f64>> {
        let k = g.len() - 1;
        let mut c = DMatrix::zeros(k, k);
        for j in 0..k {
            c[(0, j)] = -g[j + 1] / g[0];
            if j + 1 < k {
                c[(j + 1, j)] = 1.0;
            }
        }
        c.complex_eigenvalues().iter().copied().collect()
    }

    #[test]
    fn zero_regions_agree_with_the_roots() {
        // random B of orders 1-5 in shift and delta form: the Schur–Cohn tests of the
        // disc [-ringing_limit, 1] and of the stability region against the roots
        let mut rng = Rng::new(5);
        let mut w = ZeroWorkspace::new(6);
        let mut seen = [0usize; 3];
        for trial in 0..6000 {
            let m = 1 + trial % 5; // coefficients
            let delta = trial % 2 == 1;
            let ts = 0.05 + rng.uniform();
            let limit = [0.0, 0.5, 0.9, 0.99, 1.0][trial % 5];
            // random coefficients, or real roots spread over [-1.2, 1.2] in z
            let zs: Vec<f64> = if trial % 3 == 0 {
                (0..m).map(|_| rng.normal()).collect()
            } else {
                let mut q = vec![0.0; m];
                q[0] = 0.5 + rng.uniform();
                for j in 1..m {
                    let z = 2.4 * rng.uniform() - 1.2;
                    let root = if delta { (z - 1.0) / ts } else { z };
                    for k in (1..=j).rev() {
                        q[k] -= root * q[k - 1];
                    }
                }
                q
            };
            let (c, r) = ringing_disc(limit);
            // the z-plane roots (delta: z = 1 + Ts γ)
            let z: Vec<_> = if m == 1 { vec![] } else { roots(&zs).into_iter().map(|g| if delta { 1.0 + ts * g } else { g }).collect() };
            // skip roots on a boundary, where rounding may decide
            if z.iter().any(|z| (z.norm_sqr().sqrt() - 1.0).abs() < 1e-6 || ((z - c).norm_sqr().sqrt() - r).abs() < 1e-6) {
                continue;
            }
            let stable = z.iter().all(|z| z.norm_sqr() < 1.0);
            let cancellable = z.iter().all(|z| (z - c).norm_sqr().sqrt() < r);
            let want = match (stable, stable && cancellable) {
                (false, _) => Zeros::Unstable,
                (true, true) => Zeros::Cancellable,
                (true, false) => Zeros::Ringing,
            };
            let form = if delta { Formulation::Delta } else { Formulation::Shift };
            let got = form.zeros(&zs, ts, limit, &mut w);
            assert_eq!(got, want, "trial {trial}: {zs:?}, Ts {ts}, limit {limit}, z {z:?}");
            seen[got as usize] += 1;
        }
        assert!(seen.iter().all(|&k| k > 200), "{seen:?}");
    }

    #[test]
    fn held_design_test_by_polynomials_agrees_with_the_closed_loop_matrix() {
        // random held laws (cheap and LQ) against random models, every order the lanes
        // and the specialised steps use and one beyond; both forms and both laws
        let mut rng = Rng::new(11);
        let (mut stable, mut unstable) = (0, 0);
        for trial in 0..4000 {
            let n = 1 + trial % 5;
            let delta_ts = if trial % 2 == 0 { None } else { Some(0.05 + 0.5 * rng.uniform()) };
            let predictor = trial % 4 >= 2;
            let scale = delta_ts.map_or(1.0, |ts| 1.0 / ts);
            let draw = |rng: &mut Rng, s: f64| -> Vec<f64> { (0..n).map(|_| s * rng.normal()).collect() };
            let (mf, mg) = (draw(&mut rng, 0.5 * scale), draw(&mut rng, 0.5 * scale));
            let (lf, lg, lk) = (draw(&mut rng, 0.5 * scale), draw(&mut rng, 0.5 * scale), draw(&mut rng, 0.3 * scale));
            let cheap = trial % 3 == 0;
            let linv = [-1.0 / (delta_ts.unwrap_or(1.0) * lg[0])];
            let l = draw(&mut rng, 0.3);
            let law = LawGains { fcol: &lf, g: &lg, kp: &lk, cheap, linv: &linv, l: &l };
            let r = radius((&mf, &mg), &law, delta_ts, predictor);
            if !r.is_finite() || (r - 1.0).abs() < 1e-6 {
                continue; // on the boundary rounding decides
            }
            let mut w = LoopWorkspace::new(2 * n);
            let got = law_loop_stable((&mf, &mg), &law, delta_ts, predictor, &mut w);
            assert_eq!(got, r < 1.0, "trial {trial}: n = {n}, {delta_ts:?}, predictor {predictor}, radius {r}");
            if r < 1.0 {
                stable += 1;
            } else {
                unstable += 1;
            }
        }
        assert!(stable > 300 && unstable > 300, "{stable} stable, {unstable} unstable");
    }
}
