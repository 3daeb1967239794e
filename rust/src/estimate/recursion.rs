//! One sample of the estimator (module docs of [`crate::estimate`]): the regressor,
//! the U-D update, the parameter step, the RPEM gradient filter and projection, and the
//! past data moved on. Written once over [`Orders`]; the compiled kernels pass literal
//! orders, so that every loop bound is a compile-time constant there (loops unrolled,
//! scratch held in registers, bounds checks folded), and the general path passes the
//! run-time orders.

use super::ud::{dot, trace_ud, ud_apply, ud_gain, ud_rank_one, ud_update, Real};
use super::{Estimator, Form, Method, Orders, C_STABILITY_RADIUS, MAX_HALVINGS};
use crate::mimo::model::{block_companion, spectrum_inside, Region};
use crate::poly;

/// Element-wise copy of short equal-length slices (no `memcpy` call for a few values).
#[inline(always)]
pub(super) fn copy_small(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// Forward differences of the window `w = [x_0 … x_(n-1)]` (oldest first), `δ^p x_0` for
/// `p < no` (`no` is `n - 1` or `n`); returns `δ^(n-1) x_0`; `w` is overwritten. Built one sample at a time as the backward
/// differences `∇^p x_k = (∇^(p-1) x_k - ∇^(p-1) x_(k-1)) / Ts`, kept in `w[p]`, so that
/// `∇^k x_k = δ^k x_0` (the same operations as the forward table, in an order with no
/// store-to-load dependence between vector lanes). The differences go to every
/// `stride`-th entry of `out` from `lane` on, `δ^p x_0` to `out[(no - 1 - p) stride + lane]`
/// (the regressor of channel `lane` of `stride` channels, lag-major).
/// Generic over [`Real`]: the lane engine ([`crate::lanes`]) runs it on lanes.
#[inline(always)]
pub(crate) fn diffs_strided<S: Real>(w: &mut [S], it: f64, out: &mut [S], no: usize, stride: usize, lane: usize) -> S {
    let n = w.len();
    for k in 0..n {
        let mut new = w[k];
        for p in 0..k {
            let t = (new - w[p]) * it;
            w[p] = new;
            new = t;
        }
        w[k] = new;
        if k < no {
            out[(no - 1 - k) * stride + lane] = new;
        }
    }
    w[n - 1]
}

/// Per-sample scratch (owned, for the general path).
#[derive(Debug, Clone, Default)]
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct Work {
    phi: Vec<f64>,
    psi: Vec<f64>,
    f: Vec<f64>,
    kb: Vec<f64>,
    /// α_j and 1/α_j of the Bierman update, 2 (d + 1)
    wa: Vec<f64>,
    /// the delta form's difference table (max order + 1) and the next data history (d)
    wk: Vec<f64>,
    /// z, ε and the steps ε/α, 3 p
    pv: Vec<f64>,
}

impl Work {
    pub(super) fn new(o: Orders) -> Self {
        let d = o.d();
        let kmax = (o.na + 1).max(o.nb).max(o.nc);
        Work {
            phi: vec![0.0; d],
            psi: vec![0.0; d],
            f: vec![0.0; d],
            kb: vec![0.0; d],
            wa: vec![0.0; 2 * (d + 1)],
            wk: vec![0.0; (kmax + 1).max(d)],
            pv: vec![0.0; 3 * o.p],
        }
    }
}

/// Per-sample scratch, borrowed from [`Work`] or from local arrays.
struct WorkRef<'a> {
    phi: &'a mut [f64],
    psi: &'a mut [f64],
    f: &'a mut [f64],
    kb: &'a mut [f64],
    wa: &'a mut [f64],
    wk: &'a mut [f64],
    pv: &'a mut [f64],
}

/// The largest regressor a compiled kernel assembles the next data history for in
/// scratch (larger ones shift it in place).
const MAX_NXT_D: usize = 8;

/// The orders with a compiled kernel: those of the single-channel loop
/// (`na = nb = n`, `d ≤ 8`), those of the 2 × 2 loop up to order 3 and the 3 × 3 loop
/// of order 2 (ARX), selected once at construction; everything else (and the offset
/// term) runs the same recursion with run-time bounds. Each kernel keeps its
/// per-sample scratch in local arrays, which the compiler holds in registers (no
/// store-to-load round trips through the heap, which cost more than the arithmetic at
/// these sizes).
macro_rules! kernels {
    ($($name:ident = ($p:literal, $na:literal, $nb:literal, $nc:literal)),* $(,)?) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[derive(serde::Serialize, serde::Deserialize)]
        pub(super) enum Kernel {
            $($name,)*
            General,
        }

        impl Kernel {
            pub(super) fn select(o: Orders) -> Kernel {
                match (o.p, o.na, o.nb, o.nc, o.offset) {
                    $(($p, $na, $nb, $nc, false) => Kernel::$name,)*
                    _ => Kernel::General,
                }
            }
        }

        impl Estimator {
            #[inline(always)]
            fn dispatch(&mut self, y: &[f64], u_prev: &[f64], eps: &mut [f64]) -> bool {
                match self.kernel {
                    $(Kernel::$name => {
                        const D: usize = $p * ($na + $nb + $nc);
                        const K: usize = 1 + if $na + 1 > $nb { if $na + 1 > $nc { $na + 1 } else { $nc } } else if $nb > $nc { $nb } else { $nc };
                        const W: usize = if K > D { K } else { D };
                        let (mut phi, mut psi, mut f, mut kb) = ([0.0; D], [0.0; D], [0.0; D], [0.0; D]);
                        let (mut wa, mut wk, mut pv) = ([0.0; 2 * (D + 1)], [0.0; W], [0.0; 3 * $p]);
                        let ws = WorkRef { phi: &mut phi, psi: &mut psi, f: &mut f, kb: &mut kb, wa: &mut wa, wk: &mut wk, pv: &mut pv };
                        let o = Orders { p: $p, na: $na, nb: $nb, nc: $nc, offset: false };
                        self.step(o, y, u_prev, eps, ws, false)
                    })*
                    Kernel::General => self.step_general(y, u_prev, eps),
                }
            }
        }
    };
}

kernels!(
    K1110 = (1, 1, 1, 0),
    K1111 = (1, 1, 1, 1),
    K1112 = (1, 1, 1, 2),
    K1220 = (1, 2, 2, 0),
    K1221 = (1, 2, 2, 1),
    K1222 = (1, 2, 2, 2),
    K1330 = (1, 3, 3, 0),
    K1331 = (1, 3, 3, 1),
    K1332 = (1, 3, 3, 2),
    K1440 = (1, 4, 4, 0),
    K2110 = (2, 1, 1, 0),
    K2220 = (2, 2, 2, 0),
    K2330 = (2, 3, 3, 0),
    K2221 = (2, 2, 2, 1),
    K3220 = (3, 2, 2, 0),
);

impl Estimator {
    /// One sample of a single-channel estimator: `y = y[t]`, `u_prev = u[t-1]`. The
    /// regressor is built from data before `t`; returns the prediction error
    /// `ε[t] = z[t] - φ[t]ᵀθ̂[t-1]` in the form's units (shift: `y` units; delta: `Ts^-na`
    /// times those). Non-finite data, data above [`Self::data_limit`], or an
    /// overflowing step: returns NaN, changes nothing, counts the sample in
    /// [`Self::n_skipped`]. Does not allocate. Panics for `p > 1`
    /// ([`Self::update_channels`] takes `p` channels).
    #[inline(never)]
    pub fn update(&mut self, y: f64, u_prev: f64) -> f64 {
        assert!(self.orders.p == 1, "Estimator::update takes one channel; use update_channels");
        // `admit` for one channel, written out for the per-sample path (its slice form
        // costs instructions here); NaN fails the comparison too
        if !(y.abs() <= self.data_limit && u_prev.abs() <= self.data_limit) {
            self.skipped += 1;
            if y.is_finite() && u_prev.is_finite() {
                self.overflowed += 1;
            }
            return f64::NAN;
        }
        let mut eps = [0.0];
        self.dispatch(&[y], &[u_prev], &mut eps);
        eps[0]
    }

    /// One sample of `p` channels: `y = y[t]`, `u_prev = u[t-1]` (length `p` each).
    /// Writes the prediction errors `ε[t] = z[t] - Θ̂[t-1]ᵀφ[t]` (form units) to `eps`
    /// and returns `true`; for a sample [`Self::update`] drops, writes NaN, changes
    /// nothing and returns `false`. Does not allocate. Panics unless all three have `p`
    /// entries.
    pub fn update_channels(&mut self, y: &[f64], u_prev: &[f64], eps: &mut [f64]) -> bool {
        let p = self.orders.p;
        assert!(y.len() == p && u_prev.len() == p && eps.len() == p, "y, u_prev and eps must have p entries");
        if !self.admit(y, u_prev) {
            eps.fill(f64::NAN);
            return false;
        }
        self.dispatch(y, u_prev, eps)
    }

    /// Whether every entry of the sample is within [`Self::data_limit`] (NaN is not); a
    /// sample that is not is counted as skipped (and as overflowed when finite).
    #[inline(always)]
    fn admit(&mut self, y: &[f64], u_prev: &[f64]) -> bool {
        let lim = self.data_limit; // NaN fails the comparison too
        if y.iter().chain(u_prev).all(|v| v.abs() <= lim) {
            return true;
        }
        self.skipped += 1;
        if y.iter().chain(u_prev).all(|v| v.is_finite()) {
            self.overflowed += 1;
        }
        false
    }

    /// The general path, out of line (inlined among the fixed kernels it ran slower).
    #[inline(never)]
    pub(super) fn step_general(&mut self, y: &[f64], u_prev: &[f64], eps: &mut [f64]) -> bool {
        // taking the Vecs out and back does not allocate
        let mut w = std::mem::take(&mut self.work);
        let ws = WorkRef { phi: &mut w.phi, psi: &mut w.psi, f: &mut w.f, kb: &mut w.kb, wa: &mut w.wa, wk: &mut w.wk, pv: &mut w.pv };
        let r = self.step(self.orders, y, u_prev, eps, ws, self.extended());
        self.work = w;
        r
    }

    /// `1/λ_eff` with `λ_eff = min(1, max(λ, tr P / max_trace))`. `tr P` is carried from
    /// sample to sample, so its two divisions would sit on the recursion's loop-carried
    /// chain; while `tr P < trace_thr` (the bound inactive, the usual case, with a margin
    /// that covers the rounding of the quotient) the result is `1/λ` without them, the
    /// same number the full expression gives.
    #[inline(always)]
    fn inv_lam(&self) -> f64 {
        if self.lambda < 1.0 {
            if self.trace < self.trace_thr {
                self.inv_lambda
            } else {
                1.0 / (self.trace / self.max_trace).clamp(self.lambda, 1.0)
            }
        } else {
            1.0
        }
    }

    /// `1/λ_eff` of variable forgetting: `λ(t) = max(λ, 1 − ‖ε‖²/(p Σ0 (1 + ψᵀPψ)))`, then
    /// the trace bound as for the constant factor. `ψᵀPψ` from the first pass of the U-D
    /// update (`f`, `alph` are its scratch, rewritten by the update itself).
    #[inline(never)]
    fn inv_lam_variable(&self, d: usize, f: &mut [f64], alph: &mut [f64], h: &[f64], ep: &[f64]) -> f64 {
        let one_plus_q = ud_gain(d, &self.u, &self.dg, f, alph, h, 1.0);
        let e2 = ep.iter().map(|e| e * e).sum::<f64>() / ep.len() as f64;
        // in [λ, 1]; NaN (a non-finite ε, which the update then refuses) gives λ
        let lam = (1.0 - e2 / (self.info * one_plus_q)).max(self.lambda);
        1.0 / (self.trace / self.max_trace).clamp(lam, 1.0)
    }

    /// The forgetting of the general path's schemes before the measurement update;
    /// returns `1/λ_eff` for that update. Variable forgetting: [`Self::inv_lam_variable`].
    /// Directional forgetting: `P ← P + c (Pψ)(Pψ)ᵀ`, `c = (1-λ)/(λ ψᵀPψ)`, which is
    /// `P⁻¹ ← P⁻¹ - (1-λ) ψψᵀ/(ψᵀPψ)`: the quadratic form `ψᵀPψ` grows by `1/λ` and
    /// nothing else changes; `c` is cut so that `tr P ≤ max_trace`, and no forgetting
    /// takes place for `ψᵀPψ = 0` or a non-finite `ε` (a sample the update then drops).
    /// Returns 1 (the update itself forgets nothing more). `f`, `a`, `alph` are scratch.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn forget(&mut self, d: usize, f: &mut [f64], a: &mut [f64], alph: &mut [f64], h: &[f64], ep: &[f64], eps: f64) -> f64 {
        if self.info > 0.0 {
            return self.inv_lam_variable(d, f, alph, h, ep);
        }
        if !self.directional {
            return self.inv_lam();
        }
        if !eps.is_finite() {
            return 1.0;
        }
        let q = ud_apply(d, &self.u, &self.dg, f, a, h);
        let aa = dot(&a[..d], &a[..d]);
        let mut c = (1.0 - self.lambda) / (self.lambda * q);
        if !(q > 0.0 && c.is_finite() && aa > 0.0 && aa.is_finite()) {
            return 1.0;
        }
        if self.trace + c * aa > self.max_trace {
            c = ((self.max_trace - self.trace) / aa).max(0.0);
        }
        if c > 0.0 {
            ud_rank_one(d, &mut self.u, &mut self.dg, a, c);
            self.trace += c * aa;
        }
        1.0
    }

    /// Covariance resetting: `P ← P0` when the update left `tr P` below the threshold.
    #[inline(never)]
    fn reset_if_small(&mut self) {
        if self.reset_below > 0.0 && self.trace < self.reset_below {
            self.u.copy_from_slice(&self.u0);
            self.dg.copy_from_slice(&self.dg0);
            self.trace = self.trace0;
            self.n_since_trace = 0;
            self.resets += 1;
        }
    }

    /// `Ĉ_j` in shift coefficients from `Θ̂` (delta: through the γ → c map, entry by
    /// entry).
    pub(super) fn refresh_c(&mut self) {
        self.refresh_c_for(self.orders);
    }

    #[inline(always)]
    fn refresh_c_for(&mut self, o: Orders) {
        let (p, nc, d) = (o.p, o.nc, o.d());
        if nc == 0 {
            return;
        }
        let off = p * (o.na + o.nb);
        for r in 0..p {
            let col = &self.theta[r * d + off..r * d + off + nc * p];
            for c in 0..p {
                for j in 0..nc {
                    let v = match self.form {
                        Form::Shift => col[j * p + c],
                        Form::Delta { .. } => {
                            let mut s = 0.0;
                            for k in 0..nc {
                                s += self.gc[k * nc + j] * col[k * p + c];
                            }
                            s
                        }
                    };
                    self.c_shift[j * p * p + r * p + c] = v;
                }
            }
        }
    }

    /// Are the zeros of `det Ĉ(z)` inside `|z| < C_STABILITY_RADIUS`? For one channel
    /// the Schur–Cohn test of `ĉ`, else the eigenvalues of the block companion matrix.
    #[inline(always)]
    pub(super) fn c_stable(&mut self, o: Orders) -> bool {
        let (p, nc) = (o.p, o.nc);
        if nc == 0 {
            return true;
        }
        if p == 1 {
            return poly::schur_stable_monic(&self.c_shift[..nc], C_STABILITY_RADIUS, &mut self.wc[..nc + 1]);
        }
        block_companion(&self.c_shift, p, 1.0, 0.0, &mut self.comp);
        spectrum_inside(&self.comp, p * nc, Region::Disc(C_STABILITY_RADIUS), &mut self.spec)
    }

    /// Builds φ[t] into `phi` and the regressands (`y`, or `δ^na y[t-na]`) into `z`;
    /// `wk` is scratch of length ≥ `max(na + 1, nb, nc)`.
    #[inline(always)]
    fn regressor(&self, o: Orders, y: &[f64], u_prev: &[f64], phi: &mut [f64], z: &mut [f64], wk: &mut [f64]) {
        let (p, na, nb, nc, d) = (o.p, o.na, o.nb, o.nc, o.d());
        let hist = &self.hist[..d];
        match self.form {
            Form::Shift => {
                copy_small(&mut phi[..d], hist); // the offset's constant 1 included
                copy_small(&mut phi[na * p..na * p + p], &u_prev[..p]);
                copy_small(&mut z[..p], &y[..p]);
            }
            Form::Delta { .. } => {
                let it = self.inv_ts;
                let (ou, oe) = (na * p, (na + nb) * p);
                for l in 0..p {
                    // y: difference table on -y[t-na], …, -y[t-1], -y[t]; after round k,
                    // w[0] = -δ^k y[t-na], which multiplies α_(na-k). (Negation commutes
                    // exactly with the differences.)
                    let w = &mut wk[..na + 1];
                    for j in 0..na {
                        w[j] = hist[(na - 1 - j) * p + l];
                    }
                    w[na] = -y[l];
                    z[l] = -diffs_strided(w, it, &mut phi[..ou], na, p, l); // δ^na y[t-na], eq. (42)
                    // u: u[t-nb], …, u[t-1]; δ^k u[t-nb] multiplies β_(nb-k)
                    let w = &mut wk[..nb];
                    for j in 0..nb - 1 {
                        w[j] = hist[ou + (nb - 1 - j) * p + l];
                    }
                    w[nb - 1] = u_prev[l];
                    diffs_strided(w, it, &mut phi[ou..oe], nb, p, l);
                    // ε̄_δ: ε̄[t-nc], …, ε̄[t-1]
                    if nc > 0 {
                        let w = &mut wk[..nc];
                        for j in 0..nc {
                            w[j] = hist[oe + (nc - 1 - j) * p + l];
                        }
                        diffs_strided(w, it, &mut phi[oe..o.data()], nc, p, l);
                    }
                }
                if o.offset {
                    phi[d - 1] = 1.0; // the offset term's regressor
                }
            }
        }
    }

    /// Shifts the past data one sample on: `hist ← [-y, hist_y…, ·, u_prev, hist_u…,
    /// ebar, hist_e…]` in blocks of `p`. Short histories are assembled in `nxt` and
    /// written back in one pass (so that the next sample's wide loads are served from
    /// wide stores); longer ones are shifted in place.
    #[inline(always)]
    fn push_history(&mut self, o: Orders, y: &[f64], u_prev: &[f64], ebar: &[f64], nxt: &mut [f64]) {
        let (p, na, nb, nc, d) = (o.p, o.na, o.nb, o.nc, o.d());
        let (ou, oe, dc) = (na * p, (na + nb) * p, o.data());
        if d > MAX_NXT_D {
            let hist = &mut self.hist[..d]; // the offset's constant (last) stays
            for i in (p..ou).rev() {
                hist[i] = hist[i - p];
            }
            for (h, v) in hist[..p].iter_mut().zip(&y[..p]) {
                *h = -v;
            }
            // u blocks: the slot (u[t-1], filled by the next call), then u[t-1] … u[t-nb+1]
            for i in (ou + 2 * p..oe).rev() {
                hist[i] = hist[i - p];
            }
            if nb > 1 {
                copy_small(&mut hist[ou + p..ou + 2 * p], &u_prev[..p]);
            }
            hist[ou..ou + p].fill(0.0);
            if nc > 0 {
                for i in (oe + p..dc).rev() {
                    hist[i] = hist[i - p];
                }
                copy_small(&mut hist[oe..oe + p], &ebar[..p]);
            }
            return;
        }
        let (hist, nxt) = (&mut self.hist[..d], &mut nxt[..d]);
        for (n, v) in nxt[..p].iter_mut().zip(&y[..p]) {
            *n = -v;
        }
        copy_small(&mut nxt[p..ou], &hist[..ou - p]);
        nxt[ou..ou + p].fill(0.0);
        if nb > 1 {
            copy_small(&mut nxt[ou + p..ou + 2 * p], &u_prev[..p]);
            copy_small(&mut nxt[ou + 2 * p..oe], &hist[ou + p..oe - p]);
        }
        if nc > 0 {
            copy_small(&mut nxt[oe..oe + p], &ebar[..p]);
            copy_small(&mut nxt[oe + p..dc], &hist[oe..dc - p]);
        }
        if o.offset {
            nxt[dc] = 1.0;
        }
        copy_small(hist, nxt);
    }

    /// The prior estimate back after a dropped step (the covariance keeps its update).
    #[inline(always)]
    fn drop_step(&mut self) {
        self.theta.copy_from_slice(&self.theta_old);
        self.refresh_c();
        self.skipped += 1;
        self.overflowed += 1;
    }

    /// One sample (`extended`: variable or directional forgetting or covariance
    /// resetting, which run on the general path only, so that the compiled kernels are
    /// those of the constant factor).
    #[inline(always)]
    fn step(&mut self, o: Orders, y: &[f64], u_prev: &[f64], eps: &mut [f64], ws: WorkRef<'_>, extended: bool) -> bool {
        let (p, d, nc) = (o.p, o.d(), o.nc);
        let WorkRef { phi, psi, f, kb, wa, wk, pv } = ws;
        let (z, rest) = pv.split_at_mut(p);
        let (ep, stp) = rest.split_at_mut(p);
        let (z, stp) = (&mut z[..p], &mut stp[..p]);
        self.regressor(o, y, u_prev, phi, z, wk);
        let phi = &phi[..d];
        for i in 0..p {
            ep[i] = z[i] - dot(phi, &self.theta[i * d..(i + 1) * d]);
        }
        let rpem = self.method == Method::Rpem && nc > 0;
        if rpem {
            // ψ = φ / Ĉ(q⁻¹): every p-block of the regressor (one lag of one signal)
            // through the matrix filter, ψ_b = φ_b - Σ_j Ĉ_j ψ_b[t-j] (the offset's
            // constant, one channel only, through the scalar one)
            let psi = &mut psi[..d];
            copy_small(psi, phi);
            let pp = p * p;
            for (cj, row) in self.c_shift[..nc * pp].chunks_exact(pp).zip(self.psih[..nc * d].chunks_exact(d)) {
                for (pb, hb) in psi[..o.data()].chunks_exact_mut(p).zip(row.chunks_exact(p)) {
                    for (i, pv) in pb.iter_mut().enumerate() {
                        let cr = &cj[i * p..(i + 1) * p];
                        let mut s = cr[0] * hb[0];
                        for (a, b) in cr[1..].iter().zip(&hb[1..]) {
                            s += a * b;
                        }
                        *pv -= s;
                    }
                }
                if o.offset {
                    psi[d - 1] -= cj[0] * row[d - 1];
                }
            }
        }
        // the finiteness of every ε (one channel: ε itself; else 0 ⋅ ε is 0 for finite
        // ε, NaN otherwise)
        let eps_check = if p == 1 { ep[0] } else { ep[..p].iter().map(|e| e * 0.0).sum::<f64>() + ep[0] };
        let h: &[f64] = if rpem { &psi[..d] } else { phi };
        // forgetting with the trace bound
        let inv_lam = if extended { self.forget(d, f, kb, wa, h, &ep[..p], eps_check) } else { self.inv_lam() };
        let Some((alpha, ralpha)) = ud_update(d, &mut self.u, &mut self.dg, f, kb, wa, h, inv_lam, eps_check) else {
            self.skipped += 1;
            self.overflowed += 1;
            eps[..p].fill(f64::NAN);
            return false;
        };
        let kb = &kb[..d];
        // tr P = tr P̄ - |P̄ψ|²/α (O(d)); recomputed from the factors every 256 samples
        if self.lambda < 1.0 || extended {
            self.n_since_trace += 1;
            if self.n_since_trace >= 256 {
                self.n_since_trace = 0;
                self.trace = trace_ud(d, &self.u, &self.dg);
            } else {
                self.trace = self.trace * inv_lam - dot(kb, kb) * ralpha;
            }
            if extended {
                self.reset_if_small();
            }
        }
        // Θ̂[t] = Θ̂[t-1] + K εᵀ, K = P ψ / (λ + ψᵀPψ): one gain for every channel
        let mut finite = true;
        for i in 0..p {
            let step = ep[i] / alpha;
            stp[i] = step;
            let col = &mut self.theta[i * d..(i + 1) * d];
            let old = &mut self.theta_old[i * d..(i + 1) * d];
            for ((t, o), k) in col.iter_mut().zip(old.iter_mut()).zip(kb) {
                *o = *t;
                *t += k * step;
                finite &= t.is_finite();
            }
        }
        if rpem {
            self.refresh_c_for(o);
            if !self.c_stable(o) {
                // projection into the stability region: halve the step
                self.projected += 1;
                let mut ok = false;
                for _ in 0..MAX_HALVINGS {
                    for i in 0..p {
                        stp[i] *= 0.5;
                        let s = stp[i];
                        let col = &mut self.theta[i * d..(i + 1) * d];
                        for ((t, o), k) in col.iter_mut().zip(&self.theta_old[i * d..(i + 1) * d]).zip(kb) {
                            *t = o + k * s;
                        }
                    }
                    self.refresh_c();
                    if self.c_stable(self.orders) {
                        ok = true;
                        break;
                    }
                }
                if !ok {
                    // no stable Ĉ along the step: the full step for the other
                    // parameters, Ĉ kept where it was
                    let off = p * (o.na + o.nb);
                    for i in 0..p {
                        let s = ep[i] / alpha;
                        let col = &mut self.theta[i * d..(i + 1) * d];
                        let old = &self.theta_old[i * d..(i + 1) * d];
                        for (j, ((t, prev), k)) in col.iter_mut().zip(old).zip(kb).enumerate() {
                            *t = if j >= off && j < off + nc * p { *prev } else { prev + k * s };
                        }
                    }
                    self.refresh_c();
                }
            }
        }
        let dropped = !finite || (rpem && self.theta.iter().any(|t| !t.is_finite()));
        if dropped {
            self.drop_step();
        }
        // posterior residuals for the ARMAX regressor
        let ebar = stp;
        ebar.fill(0.0);
        if nc > 0 {
            let mut ok = true;
            for (i, e) in ebar.iter_mut().enumerate() {
                *e = z[i] - dot(phi, &self.theta[i * d..(i + 1) * d]);
                ok &= e.is_finite();
            }
            if !ok {
                // finite data whose residual overflows (|y| near the float64 maximum with
                // a tiny P0, whose data limit is above it): the sample is dropped like an
                // overflowing update, and no inf enters the residual history
                ebar.fill(0.0);
                if !dropped {
                    self.drop_step();
                }
            }
            if rpem {
                self.psih[..nc * d].copy_within(0..(nc - 1) * d, d);
                copy_small(&mut self.psih[..d], &psi[..d]);
            }
        }
        self.push_history(o, y, u_prev, ebar, wk);
        copy_small(&mut eps[..p], &ep[..p]);
        true
    }
}
