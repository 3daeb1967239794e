//! Step 3 of the loop (`docs/conventions.md`, `docs/mimo.md`): from `θ̂` to a design —
//! the innovation-form model (38)-(40) in the formulation's coordinates, block
//! observer-canonical for `p` channels, and its gains: the cheap-control gain (12)/(24)
//! `-(HG)⁻¹`, the LQ gain (DARE), the continuous LQG/LTR design (32)-(36) with the exact
//! ZOH of its compensator (31); and the model-level tests of the safeguards (the
//! conditioning of `HG`, the zeros of `B̂`, the sampled continuous loop).
//!
//! One [`Design`] type and one controller serve every `p`; the kernels are specialised
//! by plant size where the numbers or the speed need it:
//! - [`single`]: `p = 1` — the zero test on the polynomial `B̂`, the LQ row with the
//!   closed-form `n = 2` Riccati kernel, the continuous design with static dimensions
//!   (`by_order!`), the steady state dividing by `B̂(1)`, the sampled-loop test by the
//!   characteristic polynomial;
//! - [`block`]: `p > 1` — `σ_min` / `cond` of `HG`, the transmission zeros by the block
//!   companion matrix, the DARE / CAREs with matrix weights, the spectrum test.
//!
//! Here: [`Design`], [`Warm`], the observer-canonical matrices, the ZOH pair and the
//! fallback compensator's matrices, which both use.

use std::ops::SubAssign;

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, OMatrix, OVector};

use crate::adaptive::config::ContinuousImpl;
use crate::mimo::MAX_CHANNELS;

pub(crate) mod block;
pub(crate) mod single;

/// One design, for every `p`: the block observer-canonical model (38)-(39) in the
/// formulation's coordinates and its gains (matrices row-major; for `p = 1` the
/// vectors of the single-channel model).
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct Design {
    pub(crate) p: usize,
    pub(crate) nn: usize,
    /// First block column of `F` / `Fδ` / continuous `A` (`nn × p`): `-A_k` or `-α_k`.
    pub(crate) fcol: Vec<f64>,
    /// `G` / `Gδ` / continuous `B` (`nn × p`).
    pub(crate) g: Vec<f64>,
    /// `Kp` / `Kpδ` (`nn × p`); continuous: the innovation gain `k` of `LᵀL = k kᵀ`.
    pub(crate) kp: Vec<f64>,
    /// `true`: `u = Linv m₁` with `Linv = -(HG)⁻¹` (12)/(24); `false`: `u = L m`.
    pub(crate) cheap: bool,
    pub(crate) linv: Vec<f64>,
    /// LQ control matrix `L = -(R + GᵀXG)⁻¹GᵀX` acting on `m = F x̂[t|t]` (`p × nn`).
    pub(crate) l: Vec<f64>,
    /// Continuous compensator, ZOH: `Φ` (`nn × nn`), `Γ` (`nn × p`), `Kc` (33) (`p × nn`),
    /// `Kf` (36) (`nn × p`).
    pub(crate) phi: Vec<f64>,
    pub(crate) gam: Vec<f64>,
    pub(crate) kc: Vec<f64>,
    pub(crate) kf: Vec<f64>,
    /// The offset term `d̂` of each channel (form units; zero without it), the last block
    /// of the state equation (`docs/tracking.md`).
    pub(crate) dhat: Vec<f64>,
    /// The inverse of the steady state's input matrix (set-point mode only): `(Σ B̂_k)⁻¹`
    /// (shift), `β̂_n⁻¹` (delta and continuous).
    pub(crate) b1inv: Vec<f64>,
    /// The continuous formulation's fallback design (the discrete LQ compensator of
    /// [`single::lq_compensator`]) rather than its continuous design: `kc` and `kf` are
    /// then not (33) and (36). Telemetry only, not part of the stored state (a restored
    /// design counts as continuous until the next redesign).
    #[serde(skip)]
    pub(crate) fallback: bool,
}

impl Design {
    pub(crate) fn zeros(p: usize, n: usize) -> Self {
        let nn = n * p;
        Design {
            p,
            nn,
            fcol: vec![0.0; nn * p],
            g: vec![0.0; nn * p],
            kp: vec![0.0; nn * p],
            cheap: true,
            linv: vec![0.0; p * p],
            l: vec![0.0; p * nn],
            phi: vec![0.0; nn * nn],
            gam: vec![0.0; nn * p],
            kc: vec![0.0; p * nn],
            kf: vec![0.0; nn * p],
            dhat: vec![0.0; p],
            b1inv: vec![0.0; p * p],
            fallback: false,
        }
    }

    /// The matrix the steady state for a set point inverts, in the model's coordinates:
    /// `Σ B̂_k` (shift), `β̂_n` (delta), into `out` (`p × p`, row-major).
    pub(crate) fn steady_input_matrix(&self, delta_ts: Option<f64>, out: &mut [f64]) {
        let (p, n) = (self.p, self.nn / self.p);
        let pp = p * p;
        match delta_ts {
            None => {
                out[..pp].fill(0.0);
                for k in 0..n {
                    for (o, g) in out[..pp].iter_mut().zip(&self.g[k * pp..(k + 1) * pp]) {
                        *o += g;
                    }
                }
            }
            Some(_) => out[..pp].copy_from_slice(&self.g[(n - 1) * pp..n * pp]),
        }
    }

    /// [`Self::b1inv`] from this design's own model: the inverse of
    /// [`Self::steady_input_matrix`], zeros when it is singular (`u_ss = 0`: the design
    /// regulates without the set point's input, and the state stays finite).
    pub(crate) fn set_steady_input_inverse(&mut self, delta_ts: Option<f64>) {
        let p = self.p;
        let mut m = [0.0; MAX_CHANNELS * MAX_CHANNELS];
        self.steady_input_matrix(delta_ts, &mut m[..p * p]);
        if !block::invert(&m[..p * p], p, &mut self.b1inv) {
            self.b1inv.fill(0.0);
        }
    }

    /// The steady state of the model for the output `r` (`p` values;
    /// `docs/tracking.md`), the block form of the single-channel one: `x_ss` into `xss`
    /// (`nn`) and `u_ss` into `uss` (`p`), from `x = F x + G u + Eₙ d̂` (shift) or
    /// `0 = Fδ x + Gδ u + Eₙ d̂δ` (delta and continuous) with `H x = r`, `Eₙ` the last
    /// block column of `I`. Shift: `u_ss = (Σ B̂_k)⁻¹ (A(1) r − d̂)` with
    /// `A(1) = I + Σ Â_k`; delta: `u_ss = −β̂_n⁻¹ (α̂_n r + d̂δ)`. Needs [`Self::b1inv`]
    /// (set by the redesign, which refuses a singular `B̂(1)`).
    #[inline(always)]
    pub(crate) fn steady_state(&self, r: &[f64], delta_ts: Option<f64>, xss: &mut [f64], uss: &mut [f64]) {
        if self.p == 1 {
            uss[0] = single::steady_state(&self.fcol, &self.g, self.dhat[0], r[0], delta_ts, xss);
            return;
        }
        let (p, nn) = (self.p, self.nn);
        let n = nn / p;
        // (F_k r)_i with F_k = fcol block k, (G_k u)_i
        let fr = |k: usize, i: usize| -> f64 {
            let row = &self.fcol[(k * p + i) * p..(k * p + i + 1) * p];
            row.iter().zip(r).map(|(a, b)| a * b).sum()
        };
        let gu = |k: usize, i: usize, u: &[f64]| -> f64 {
            let row = &self.g[(k * p + i) * p..(k * p + i + 1) * p];
            row.iter().zip(u).map(|(a, b)| a * b).sum()
        };
        let mut v = [0.0; MAX_CHANNELS];
        match delta_ts {
            None => {
                // Σ block rows: r = Σ F_k r + (Σ G_k) u + d
                for (i, vi) in v[..p].iter_mut().enumerate() {
                    *vi = r[i] - (0..n).map(|k| fr(k, i)).sum::<f64>() - self.dhat[i];
                }
            }
            Some(_) => {
                // block row n: 0 = F_n r + G_n u + d
                for (i, vi) in v[..p].iter_mut().enumerate() {
                    *vi = -(fr(n - 1, i) + self.dhat[i]);
                }
            }
        }
        for i in 0..p {
            uss[i] = self.b1inv[i * p..(i + 1) * p].iter().zip(&v[..p]).map(|(a, b)| a * b).sum();
        }
        match delta_ts {
            None => {
                // x_n = F_n r + G_n u + d, x_k = F_k r + x_(k+1) + G_k u
                for i in 0..p {
                    let mut next = self.dhat[i];
                    for k in (0..n).rev() {
                        next += fr(k, i) + gu(k, i, uss);
                        xss[k * p + i] = next;
                    }
                }
            }
            Some(_) => {
                // block rows k < n: x_(k+1) = -(F_k r + G_k u)
                for k in 0..n - 1 {
                    for i in 0..p {
                        xss[(k + 1) * p + i] = -(fr(k, i) + gu(k, i, uss));
                    }
                }
            }
        }
        xss[..p].copy_from_slice(r); // H x = r exactly (the sum above equals it up to roundoff)
    }

    /// The innovation form (38)-(39) of `Θ̂` (`d × p`, column after column, `d = p(2n + nc)`,
    /// `na = nb = n`): `fcol = -A` (or `-α`), `g = B` (or `β`), `kp = C - A` with `c`
    /// the noise polynomial in the model's coordinates (`n` blocks, row-major).
    #[inline(always)]
    pub(crate) fn set_model(&mut self, theta: &[f64], p: usize, n: usize, d: usize, c: &[f64]) {
        let nn = n * p;
        let (fcol, g, kp) = (&mut self.fcol[..nn * p], &mut self.g[..nn * p], &mut self.kp[..nn * p]);
        for r in 0..p {
            let col = &theta[r * d..(r + 1) * d];
            for k in 0..n {
                let row = (k * p + r) * p;
                let (a, b) = (&col[k * p..k * p + p], &col[(n + k) * p..(n + k) * p + p]);
                let cr = &c[k * p * p + r * p..k * p * p + r * p + p];
                for cc in 0..p {
                    fcol[row + cc] = -a[cc];
                    g[row + cc] = b[cc];
                    kp[row + cc] = cr[cc] - a[cc]; // k_p = c - a (38)
                }
            }
        }
    }

    /// The cheap-control law behind a dead time of `delay` samples as the dense gain
    /// `L = -(H Φᵈ Γ)⁻¹ H Φᵈ` on `m` (`docs/dead_time.md`), `Φ` the model's `F` in shift
    /// units: `u[t]` makes the `(d+1)`-step-ahead prediction `H Φᵈ (m + Γ u)` zero.
    /// `linv` holds `-(H Φᵈ Γ)⁻¹` on entry; `h` is scratch (`2 p nn`). Sets `cheap = false`
    /// (the law is `u = L m`).
    #[inline(never)]
    pub(crate) fn delayed_cheap_gain(&mut self, delay: usize, delta_ts: Option<f64>, h: &mut [f64]) {
        let (p, nn) = (self.p, self.nn);
        if p == 1 {
            self.delayed_cheap_row(delay, delta_ts, &mut h[..nn]);
            return;
        }
        let (cur, next) = h.split_at_mut(p * nn);
        cur.fill(0.0);
        for i in 0..p {
            cur[i * nn + i] = 1.0; // H = [I 0 …]
        }
        for _ in 0..delay {
            // (h F)_c = Σ_r h_r F[r, c] for the block companion F: the first block column
            // `fcol` for c < p, the identity blocks above the diagonal (h_(c-p)) for c ≥ p;
            // Φ = I + Ts Fδ in delta form
            for i in 0..p {
                let (row, out) = (&cur[i * nn..(i + 1) * nn], &mut next[i * nn..(i + 1) * nn]);
                for (c, o) in out[..p].iter_mut().enumerate() {
                    *o = row.iter().zip(self.fcol.iter().skip(c).step_by(p)).map(|(h, f)| h * f).sum();
                }
                out[p..].copy_from_slice(&row[..nn - p]);
                if let Some(ts) = delta_ts {
                    for (o, h) in out.iter_mut().zip(row) {
                        *o = h + ts * *o;
                    }
                }
            }
            cur.copy_from_slice(next);
        }
        for i in 0..p {
            for j in 0..nn {
                self.l[i * nn + j] = (0..p).map(|k| self.linv[i * p + k] * cur[k * nn + j]).sum();
            }
        }
        self.cheap = false;
    }

    /// [`Design::delayed_cheap_gain`] for one channel, the row `h Φᵈ`: for the companion
    /// `F`, `(h F)_0 = h · fcol` and `(h F)_c = h_(c-1)` (a shift). From `h = e_0` the
    /// shift-form row after `j` products is `[s_j, s_(j-1), …, s_0 = 1, 0, …]` with
    /// `s_j = Σ_c s_(j-1-c) fcol_c` — one dot product per step on the `s` sequence, no
    /// row to move. In delta form `h Φ = h + Ts (h F)`, the row after `j` products
    /// non-zero in its first `j + 1` entries.
    #[inline(always)]
    fn delayed_cheap_row(&mut self, delay: usize, delta_ts: Option<f64>, row: &mut [f64]) {
        let nn = self.nn;
        let fcol = &self.fcol[..nn];
        let s = self.linv[0];
        let top = delay.min(nn - 1); // the last non-zero entry of h Φᵈ
        match delta_ts {
            None => {
                let seq = &mut row[..delay + 1];
                seq[0] = 1.0;
                for j in 1..delay + 1 {
                    let mut acc = 0.0;
                    for c in 0..j.min(nn) {
                        acc += seq[j - 1 - c] * fcol[c];
                    }
                    seq[j] = acc;
                }
                for c in 0..top + 1 {
                    self.l[c] = s * seq[delay - c];
                }
            }
            Some(ts) => {
                let row = &mut row[..nn];
                row[0] = 1.0; // H = [1 0 …]
                for j in 0..delay {
                    let width = (j + 1).min(nn); // non-zero entries before this product
                    if width < nn {
                        row[width] = ts * row[width - 1];
                    }
                    // one pass from the top: the old entry into h · fcol, then updated
                    // from its (not yet updated) left neighbour
                    let mut h0 = 0.0;
                    for c in (1..width).rev() {
                        let old = row[c];
                        h0 += old * fcol[c];
                        row[c] = old + ts * row[c - 1];
                    }
                    h0 += row[0] * fcol[0];
                    row[0] += ts * h0;
                }
                for c in 0..top + 1 {
                    self.l[c] = s * row[c];
                }
            }
        }
        self.l[top + 1..nn].fill(0.0);
        self.cheap = false;
    }

    /// [`Design::set_model`] of one channel's estimate `theta = [a, b, …]` (order `n`)
    /// behind a dead time of `delay` samples, in one pass: the model of order
    /// `n + delay` that the controller's `delayed_model` builds and `set_model` reads,
    /// the same numbers (`fcol = -Ā` is formed negated: `-(x + c y) = (-x) + c (-y)`
    /// exactly). `c` is the noise polynomial at order `n + delay`. `false` when a delta
    /// model overflows (a finite shift estimate pads to a finite model).
    #[inline(always)]
    pub(crate) fn set_delayed_scalar_model(&mut self, theta: &[f64], n: usize, delay: usize, delta_ts: Option<f64>, c: &[f64]) -> bool {
        let big = n + delay;
        let (a, b) = (&theta[..n], &theta[n..2 * n]);
        let (fcol, g, kp) = (&mut self.fcol[..big], &mut self.g[..big], &mut self.kp[..big]);
        // -0.0: the negated zero padding, so that the sign of every zero agrees too
        let (fa, fpad) = fcol.split_at_mut(n);
        for (f, v) in fa.iter_mut().zip(a) {
            *f = -v;
        }
        fpad.fill(-0.0);
        let (gpad, gb) = g.split_at_mut(delay);
        gpad.fill(0.0);
        let finite = match delta_ts {
            None => {
                for (o, v) in gb.iter_mut().zip(b) {
                    *o = *v;
                }
                true
            }
            Some(ts) => {
                // B̄δ = Ts⁻ᵈ Bδ behind `delay` zeros; Āδ = (γ + 1/Ts)ᵈ Aδ: each product
                // raises the degree by one, new_k = old_k + old_(k-1) / Ts from the highest
                // k down, the leading coefficient 1 (here -1, negated) implicit
                let scale = ts.powi(-(delay as i32));
                for (o, v) in gb.iter_mut().zip(b) {
                    *o = v * scale;
                }
                let cinv = 1.0 / ts;
                for deg in n..big {
                    // the new top coefficient (the old one is zero: -0.0 + x = x), the
                    // middle ones, and the first, whose predecessor is the leading -1
                    fcol[deg] = cinv * fcol[deg - 1];
                    for k in (1..deg).rev() {
                        fcol[k] += cinv * fcol[k - 1];
                    }
                    fcol[0] += -cinv;
                }
                fcol.iter().chain(g.iter()).all(|v| v.is_finite())
            }
        };
        for ((k, f), cv) in kp.iter_mut().zip(fcol.iter()).zip(&c[..big]) {
            *k = cv + f; // k_p = c - a (38)
        }
        finite
    }

    /// The model's `F` in shift units (`nn × nn`): the block companion matrix, or
    /// `I + Ts Fδ` for a delta model.
    pub(crate) fn shift_matrix(&self, delta_ts: Option<f64>) -> DMatrix<f64> {
        self.shift_matrix_in(nalgebra::Dyn(self.nn), delta_ts)
    }

    /// [`Design::shift_matrix`] in the dimension type of `nn`.
    pub(crate) fn shift_matrix_in<N: Dim>(&self, nn: N, delta_ts: Option<f64>) -> OMatrix<f64, N, N>
    where
        DefaultAllocator: Allocator<N, N>,
    {
        OMatrix::<f64, N, N>::from_fn_generic(nn, nn, |i, j| shift_entry(&self.fcol, self.p, delta_ts, i, j))
    }

    /// The control gain acting on `x̂[t|t]` (`p × nn`, row-major): `Kc = L F` for the
    /// filter-based designs (cheap control: `L = [-(HG)⁻¹ 0 …]`).
    pub(crate) fn filter_control_gain(&self, delta_ts: Option<f64>) -> Vec<f64> {
        let (p, nn) = (self.p, self.nn);
        if p == 1 {
            let mut l = self.l.clone();
            if self.cheap {
                l.fill(0.0);
                l[0] = self.linv[0];
            }
            return single::filter_control_gain(&self.fcol, &l, delta_ts);
        }
        let f = self.shift_matrix(delta_ts);
        let mut l = DMatrix::<f64>::zeros(p, nn);
        for i in 0..p {
            for j in 0..nn {
                l[(i, j)] = if self.cheap { if j < p { self.linv[i * p + j] } else { 0.0 } } else { self.l[i * nn + j] };
            }
        }
        let kc = l * f;
        let mut out = vec![0.0; p * nn];
        for i in 0..p {
            for j in 0..nn {
                out[i * nn + j] = kc[(i, j)];
            }
        }
        out
    }
}

/// Entry `(i, j)` of the block observer-canonical `F` in shift units: first block column
/// `fcol` (`nn × p`, row-major), identity blocks on the block superdiagonal, or
/// `I + Ts Fδ` for a delta model (`delta_ts = Some(Ts)`).
#[inline(always)]
pub(crate) fn shift_entry(fcol: &[f64], p: usize, delta_ts: Option<f64>, i: usize, j: usize) -> f64 {
    let mut v = if j < p { fcol[i * p + j] } else { 0.0 };
    if j == i + p {
        v += 1.0;
    }
    v *= delta_ts.unwrap_or(1.0);
    if delta_ts.is_some() && i == j {
        v += 1.0;
    }
    v
}

/// A Riccati solution (`N × N`) kept for the next solve's warm start, with its
/// validity: one shape whether set or not, so that the controller's flat state has one
/// length for the whole run ([`crate::state`]).
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct Warm {
    #[serde(with = "crate::state::dmat")]
    pub(crate) x: DMatrix<f64>,
    pub(crate) valid: bool,
}

impl Warm {
    pub(crate) fn new(nn: usize) -> Self {
        Warm { x: DMatrix::zeros(nn, nn), valid: false }
    }

    /// The solution to start from, if any, in the dimension type of `nn`.
    pub(crate) fn get<N: Dim>(&self, nn: N) -> Option<OMatrix<f64, N, N>>
    where
        DefaultAllocator: Allocator<N, N>,
    {
        self.valid.then(|| OMatrix::<f64, N, N>::from_column_slice_generic(nn, nn, self.x.as_slice()))
    }

    /// Keep `x` (of the warm start's shape) for the next solve.
    pub(crate) fn set<N: Dim>(&mut self, x: &OMatrix<f64, N, N>)
    where
        DefaultAllocator: Allocator<N, N>,
    {
        self.x.as_mut_slice().copy_from_slice(x.as_slice());
        self.valid = true;
    }

    pub(crate) fn clear(&mut self) {
        self.valid = false;
    }
}

/// Call a design function generic over the state dimension with `Const<n>` for the
/// small orders (stack-allocated, no heap traffic in the per-sample loop) and `Dyn`
/// otherwise: one implementation serves every model order.
macro_rules! by_order {
    ($n:expr, $f:path, ( $($arg:expr),* $(,)? )) => {
        match $n {
            1 => $f(nalgebra::Const::<1>, $($arg),*),
            2 => $f(nalgebra::Const::<2>, $($arg),*),
            3 => $f(nalgebra::Const::<3>, $($arg),*),
            4 => $f(nalgebra::Const::<4>, $($arg),*),
            n => $f(nalgebra::Dyn(n), $($arg),*),
        }
    };
}
pub(crate) use by_order;

/// Observer-canonical `n×n` matrix with first column `fcol` and ones on the superdiagonal
/// (the `F` of (38), or `Fδ` / the continuous `A` of the delta model).
pub(crate) fn companion<D: Dim>(d: D, fcol: &[f64]) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    OMatrix::<f64, D, D>::from_fn_generic(d, d, |i, j| {
        if j == 0 {
            fcol[i]
        } else if j == i + 1 {
            1.0
        } else {
            0.0
        }
    })
}

/// The model's shift matrix: the companion matrix itself, or `I + Ts Fδ` for a delta
/// model (`delta_ts = Some(Ts)`).
pub(crate) fn shift_matrix<D: Dim>(d: D, fcol: &[f64], delta_ts: Option<f64>) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut f = companion(d, fcol);
    if let Some(ts) = delta_ts {
        f *= ts;
        for i in 0..fcol.len() {
            f[(i, i)] += 1.0;
        }
    }
    f
}

/// `(e^{A T}, ∫₀ᵀ e^{Aτ} dτ · b)` by scaling and squaring of the Taylor series
/// (order 13, scaled to `‖A T/2ˢ‖₁ ≤ 1/2`: truncation error below 0.5¹⁴/14! ≈ 7e-16): the exact ZOH of
/// `x' = A x + b y` over one sampling period.
pub(crate) fn zoh_pair<D: Dim>(
    d: D,
    a: &OMatrix<f64, D, D>,
    b: &OVector<f64, D>,
    t: f64,
) -> (OMatrix<f64, D, D>, OVector<f64, D>)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (e, psi) = zoh_integral(d, a, t);
    let gam = psi * b;
    (e, gam)
}

/// `(e^{A T}, Ψ = ∫₀ᵀ e^{Aτ} dτ)`, the two matrices of [`zoh_pair`] (which returns `Ψ b`);
/// the multivariable loop applies `Ψ` to a matrix input gain.
pub(crate) fn zoh_integral<D: Dim>(d: D, a: &OMatrix<f64, D, D>, t: f64) -> (OMatrix<f64, D, D>, OMatrix<f64, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let norm1 = (0..a.ncols()).map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    let s = if norm1 * t > 0.5 { (libm::log2(norm1 * t / 0.5).ceil() as i32).max(0) } else { 0 };
    let h = t / 2f64.powi(s);
    let m = a * h;
    // E = Σ Mᵏ/k!,  Ψ = h Σ Mᵏ/(k+1)!  (Horner)
    let eye = OMatrix::<f64, D, D>::identity_generic(d, d);
    let mut e = eye.clone();
    let mut psi = eye.clone();
    for k in (1..=13).rev() {
        e = &eye + &m * e / k as f64;
        psi = &eye + &m * psi / (k + 1) as f64;
    }
    psi *= h;
    for _ in 0..s {
        psi = &psi + &e * &psi; // Ψ(2T) = Ψ(T) + e^{AT} Ψ(T)
        e = &e * &e;
    }
    (e, psi)
}

/// The discrete LQG law `u = L m` of the filter form (21)-(22), (24) (shift units: `F`,
/// `G`, the predictor gain `Kp` (`N × p`), `L` (`p × N`), `H = [I 0 …]`) as the
/// compensator `x̂ ← Φ x̂ + Γ y`, `Γ = Kp`, of [`ContinuousImpl`]:
/// - reads after the update (`u[t] = Kc x̂[t+1]`): the state is `m[t-1] = F x̂[t-1|t-1]`,
///   `x̂[t|t-1] = (I + G L) m[t-1]`, so `Φ = (F − Kp H)(I + G L)` and `Kc = L`;
/// - reads before (`u[t] = Kc x̂[t]`): the state is `x̂[t|t-1]` and the law the
///   predictor-based (16), `Kc = L F`, `Φ = F + G Kc − Kp H`.
///
/// `(Φ, Kc)`, or `None` when an entry is not finite. The one construction for the
/// single-channel and the p × p fallback.
pub(crate) fn lq_compensator_matrices<N: Dim, P: Dim>(
    f: &OMatrix<f64, N, N>,
    g: &OMatrix<f64, N, P>,
    kp: &OMatrix<f64, N, P>,
    l: &OMatrix<f64, P, N>,
    imp: ContinuousImpl,
) -> Option<(crate::riccati::Square<N>, OMatrix<f64, P, N>)>
where
    DefaultAllocator: Allocator<N, N> + Allocator<N, P> + Allocator<P, N>,
{
    let (nd, pd) = g.shape_generic();
    let (phi, kc) = if imp.reads_after_update() {
        let mut fk = f.clone();
        fk.generic_view_mut((0, 0), (nd, pd)).sub_assign(kp); // F − Kp H
        (fk * (OMatrix::<f64, N, N>::identity_generic(nd, nd) + g * l), l.clone())
    } else {
        let kc = l * f;
        let mut phi = f + g * &kc;
        phi.generic_view_mut((0, 0), (nd, pd)).sub_assign(kp);
        (phi, kc)
    };
    phi.iter().chain(kc.iter()).chain(kp.iter()).all(|v| v.is_finite()).then_some((phi, kc))
}

/// The gain margin a detuned design must keep on the model it was designed from: its
/// loop stays stable with the model's input gain `B̂` scaled by `1 / DETUNED_GAIN_MARGIN`
/// and by `DETUNED_GAIN_MARGIN` (±0.17 dB). The LQ gain of a model with an unstable zero
/// can stabilise that model conditionally, lost at a 0.2 % smaller gain: such a loop is
/// as fragile as the model is wrong, and the data it produces do not correct the model
/// (`docs/conventions.md`, "Safeguards"). A wider margin refuses, more often than it
/// helps, the LQ designs that a non-minimum-phase plant needs (the quadruple tank's P+)
/// and those of RPEM's early estimates.
pub(crate) const DETUNED_GAIN_MARGIN: f64 = 1.02;

/// The input-gain scales of the gain-margin test, in the order they are tried:
/// `1 / DETUNED_GAIN_MARGIN`, then `DETUNED_GAIN_MARGIN`.
pub(crate) const MARGIN_SCALES: [f64; 2] = [1.0 / DETUNED_GAIN_MARGIN, DETUNED_GAIN_MARGIN];

/// Does a loop keep the gain margin [`DETUNED_GAIN_MARGIN`] on its model? `stable`
/// tests the loop with the model's input gain replaced by its argument, which is `g`
/// scaled (into `scaled`, of `g`'s length) by `1 / DETUNED_GAIN_MARGIN`, then by
/// `DETUNED_GAIN_MARGIN`. The test of the controller and of the SIMD lanes.
#[inline(never)]
pub(crate) fn keeps_gain_margin(g: &[f64], scaled: &mut [f64], mut stable: impl FnMut(&[f64]) -> bool) -> bool {
    debug_assert_eq!(scaled.len(), g.len());
    for s in MARGIN_SCALES {
        for (b, v) in scaled.iter_mut().zip(g) {
            *b = s * v;
        }
        if !stable(scaled) {
            return false;
        }
    }
    true
}

/// The gains of a shift or delta law as the closed-loop test reads them: the law's
/// model (`fcol`, `g`, `kp`, `nn × p`) and its control matrix — `-(HG)⁻¹` on the first
/// block (`cheap`, `linv`, `p × p`) or `L` (`l`, `p × nn`), all row-major in the
/// formulation's units.
pub(crate) struct LawGains<'a> {
    pub(crate) fcol: &'a [f64],
    pub(crate) g: &'a [f64],
    pub(crate) kp: &'a [f64],
    pub(crate) cheap: bool,
    pub(crate) linv: &'a [f64],
    pub(crate) l: &'a [f64],
}

impl Design {
    /// The shift / delta law of this design ([`LawGains`]).
    pub(crate) fn law_gains(&self) -> LawGains<'_> {
        LawGains { fcol: &self.fcol, g: &self.g, kp: &self.kp, cheap: self.cheap, linv: &self.linv, l: &self.l }
    }
}

/// The `2N × 2N` closed-loop matrix (row-major, into `out`; `u` is `p × 2N` scratch) of
/// the shift or delta law `law` in feedback with the model (`fcol`, `g`, `nn × p`) of
/// `model`, both in shift units (`F = I + Ts Fδ`, `G = Ts Gδ`, `Kp = Ts Kpδ` for
/// `delta_ts = Some(Ts)`), the noise left out. With the law's `m` and `ξ = x̂[t|t-1]`:
/// - filter law (11)/(20): `m = F x̂[t|t] = F ξ + Kp (y − H ξ)` (4), (6), `u = L m`,
///   `ξ⁺ = m + G u` (3), (22);
/// - predictor law (16): `m = F ξ`, `u = L m`, `ξ⁺ = m + Kp (y − H ξ) + G u`;
///
/// and the model `x⁺ = F x + G u`, `y = H x`, `H = [I 0 …]`. On the state `(x, ξ)`,
/// with `M = [Kp H, F − Kp H]` (the filter's `m`) and `U` the rows of `u`:
/// `x⁺ = [F 0] (x, ξ) + G U`, `ξ⁺ = M (x, ξ) + G U`. The safeguards' test of a held
/// shift / delta design against the current model (`docs/conventions.md`,
/// "Safeguards"); for the law's own model the spectrum is the zeros of `B̂` (cheap
/// control) or the LQ poles, and the observer's, the zeros of `Ĉ`.
pub(crate) fn law_loop_matrix(
    model: (&[f64], &[f64]),
    law: &LawGains<'_>,
    p: usize,
    delta_ts: Option<f64>,
    predictor: bool,
    out: &mut [f64],
    u: &mut [f64],
) {
    let (mf, mg) = model;
    let nn = mf.len() / p;
    let k = 2 * nn;
    let s = delta_ts.unwrap_or(1.0);
    let f = |fcol: &[f64], i: usize, j: usize| shift_entry(fcol, p, delta_ts, i, j);
    // M = [Kp H, F − Kp H] of the law, row i, column j of (x, ξ)
    let mrow = |i: usize, j: usize| -> f64 {
        if j < nn {
            if j < p { s * law.kp[i * p + j] } else { 0.0 }
        } else {
            let jj = j - nn;
            f(law.fcol, i, jj) - if jj < p { s * law.kp[i * p + jj] } else { 0.0 }
        }
    };
    // the rows of u: L times M (filter) or L times [0 F] (predictor)
    let lc = |a: usize, i: usize| -> f64 {
        if law.cheap {
            if i < p { law.linv[a * p + i] } else { 0.0 }
        } else {
            law.l[a * nn + i]
        }
    };
    for a in 0..p {
        for j in 0..k {
            let mut v = 0.0;
            for i in 0..nn {
                let mij = if !predictor { mrow(i, j) } else if j >= nn { f(law.fcol, i, j - nn) } else { 0.0 };
                v += lc(a, i) * mij;
            }
            u[a * k + j] = v;
        }
    }
    for i in 0..nn {
        for j in 0..k {
            let (mut top, mut bottom) = (if j < nn { f(mf, i, j) } else { 0.0 }, mrow(i, j));
            for a in 0..p {
                top += s * mg[i * p + a] * u[a * k + j];
                bottom += s * law.g[i * p + a] * u[a * k + j];
            }
            out[i * k + j] = top;
            out[(nn + i) * k + j] = bottom;
        }
    }
}
