//! On-line estimation of the ARX / ARMAX model (37): RLS, RPLR (extended least
//! squares) and RPEM, each in the shift form and in the delta form (42).
//!
//! # Model and parameter order
//!
//! Shift form, eq. (37):
//! `y[t] + a1 y[t-1] + … + a_na y[t-na] = b1 u[t-1] + … + b_nb u[t-nb] + e[t] + c1 e[t-1] + … + c_nc e[t-nc]`,
//! regression `y[t] = φ[t]ᵀθ + ε[t]` with
//! `φ[t] = [-y[t-1] … -y[t-na], u[t-1] … u[t-nb], ε̄[t-1] … ε̄[t-nc]]` and
//! `θ = [a1 … a_na, b1 … b_nb, c1 … c_nc]`.
//!
//! Delta form, eq. (42) generalised to any orders: with `δ = (q-1)/Ts` and each
//! polynomial referred to its own order,
//! `δ^na y[t-na] + Σ_k α_k δ^(na-k) y[t-na] = Σ_k β_k δ^(nb-k) u[t-nb] + ε_δ[t] + Σ_k γ_k δ^(nc-k) ε̄_δ[t-nc]`,
//! i.e. regressand `z[t] = δ^na y[t-na]` and
//! `φ_δ[t] = [-δ^(na-1) y[t-na] … -y[t-na], δ^(nb-1) u[t-nb] … u[t-nb], δ^(nc-1) ε̄_δ[t-nc] … ε̄_δ[t-nc]]`,
//! `θ_δ = [α1 … α_na, β1 … β_nb, γ1 … γ_nc]`.  Every entry uses data before `t`
//! only. The relation to the shift parameters (see [`poly::shift_to_delta`]):
//! `A_δ(γ) = Ts^-na A(1+Ts γ)` with `A(q) = q^na + a1 q^(na-1) + … + a_na` (`docs/conventions.md`);
//! `Σ β_k γ^(nb-k) = Ts^-na B(1+Ts γ)` with `B(q) = b1 q^(nb-1) + … + b_nb`;
//! `Σ γ_k γ^(nc-k) = C̄(1+Ts γ)` with `C̄(q) = c1 q^(nc-1) + … + c_nc`, where the residual
//! of the delta regression is `ε_δ = Ts^-na ε` (the regressand is `Ts^-na A(q⁻¹) y[t]`).
//! For `na = nb = 2` this is exactly (42): `α1 = (2+a1)/Ts`, `α2 = (1+a1+a2)/Ts²`,
//! `β1 = b1/Ts`, `β2 = (b1+b2)/Ts²`. For `nb = na` the β are the numerator of the delta
//! transfer function `B_δ(γ)/A_δ(γ)`; in general the model is
//! `y = (1+Ts γ)^(na-nb) B_δ(γ)/A_δ(γ) u`, so any `nb ≥ 1` is allowed. The monic delta
//! noise polynomial `C_δ(γ) = Ts^-nc q^nc C(q⁻¹)` has, for `nc = na`, the coefficients
//! `binom(nc,k) Ts^-k + Ts^-nc γ_k`.
//!
//! Because `φ_δ = M φ` (a fixed invertible block-triangular `M`) and
//! `z = Ts^-na y + wᵀφ`, the delta regression is an invertible affine transform of the
//! shift one: with `θ_δ0 = poly::shift_to_delta(θ0)` and `P_δ0 = Ts^(2 na) J P0 Jᵀ`
//! (`J` the Jacobian of that map) the two recursions give the same estimates
//! through the mapping, for all three methods.
//!
//! # Offset term
//!
//! [`Estimator::new_with_offset`] adds a constant regressor `1` as the last entry of
//! `φ` (and of `φ_δ`): the model `A(q⁻¹) y = B(q⁻¹) u + d + C(q⁻¹) e` with `d` the last
//! entry of `θ` (a constant load or output disturbance, `docs/tracking.md`). In the
//! delta form the same regressor carries `d_δ = Ts^-na d`, since the regressand is
//! `Ts^-na A(q⁻¹) y[t]`. The offset runs the general path (no fixed kernel).
//!
//! # Covariance update: Bierman U-D with a trace bound
//!
//! `P = U D Uᵀ` (`U` unit upper triangular, `D > 0` diagonal) is updated by Bierman's
//! algorithm, so `P` is symmetric by construction and `D` stays positive (each new `D_j`
//! is the old one times a ratio of positive numbers `α_{j-1}/α_j`). Forgetting divides
//! `D` by `λ_eff` before the measurement update; `λ_eff = min(1, max(λ, tr P / max_trace))`,
//! so `tr P ≤ max_trace` is never exceeded by forgetting (no covariance wind-up when the
//! input stops exciting). Default `max_trace = 1e4 · tr P0`. Without the bound active
//! the recursion is the textbook one,
//! `K = Pψ/(λ + ψᵀPψ)`, `θ += K ε`, `P = (P - K ψᵀ P)/λ`.
//!
//! # Methods
//!
//! - RLS: `ψ = φ`, `nc = 0`.
//! - RPLR: `ψ = φ` with posterior residuals `ε̄[t] = z[t] - φ[t]ᵀθ̂[t]` in the regressor.
//! - RPEM: `ψ = φ / Ĉ(q⁻¹)` (`ψ[t] = φ[t] - ĉ1 ψ[t-1] - … - ĉ_nc ψ[t-nc]`, ĉ from θ̂[t-1],
//!   shift coefficients also in the delta form), posterior residuals in φ as for RPLR.
//!   After the step, if `Ĉ(z)` has a zero outside `|z| < C_STABILITY_RADIUS` the step is
//!   halved (up to `MAX_HALVINGS` times), else the parameter step is dropped (P keeps its
//!   update); each such event is counted in [`Estimator::n_projected`].
//!
//! # Cost
//!
//! The recursion is written once, over an `Orders` value that is a compile-time
//! constant for the orders of the adaptive loop (`(n, n, nc)` for `n ≤ 3, nc ≤ 2`, and
//! `(4, 4, 0)`; one kernel each, selected in [`Estimator::new`]) and run-time otherwise; the constant case
//! unrolls every loop and keeps the per-sample scratch in registers. Storage: `U` packed
//! by columns; the past data as one buffer in regressor order, rewritten whole once per
//! sample; the delta form's difference tables built one sample at a time. `tr P` is
//! updated in O(d) from the gain (`tr P̄ - |P̄ψ|²/α`, resynchronised from the factors
//! every 256 samples), and `1/λ_eff` needs no division while the bound is inactive.
//! All of this performs the same floating-point operations in the same order as the
//! plain loops, so the results do not depend on the path taken. `update` does not
//! allocate. Timings: `BENCHMARKS.md`, "Estimators".
//!
//! # Non-finite data
//!
//! `update` with a non-finite `y` or `u_prev` returns NaN and leaves the estimator
//! exactly as it was (θ, P, data history: the sample is dropped as if it never came);
//! the same happens to finite data above [`Estimator::data_limit`] (about `1e150` in
//! shift form: data whose squares in a later covariance update would leave float64,
//! which would otherwise stay in the data history and make every later update
//! overflow), and to a step that overflows all the same. Each such sample is counted in
//! [`Estimator::n_skipped`], the finite ones also in [`Estimator::n_overflowed`]; [`estimate_record`] turns any overflow into an error,
//! so a batch estimate is never silently the initial one.

use nalgebra::DMatrix;

use crate::poly::{self, delta_to_shift};
use crate::{Error, Result};

pub(crate) mod state;

/// Default `max_trace` is this factor times `tr P0`.
pub const DEFAULT_MAX_TRACE_FACTOR: f64 = 1e4;
/// RPEM keeps the zeros of `Ĉ(z)` inside this radius.
pub const C_STABILITY_RADIUS: f64 = 0.99;
/// RPEM halves an offending step at most this many times before dropping it.
pub const MAX_HALVINGS: u32 = 10;

/// Largest order `na`, `nb` or `nc` an estimator accepts: the covariance alone has
/// `(na + nb + nc)²` entries and each update costs `O(d²)`; no model of the paper's
/// kind needs more.
pub const MAX_ORDER: usize = 1000;

/// The recursion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[derive(serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Recursive least squares (ARX, `nc = 0`).
    Rls,
    /// Recursive pseudo-linear regression / extended least squares (ARMAX).
    Rplr,
    /// Recursive prediction error method, gradient filtered by `1/Ĉ(q⁻¹)` (ARMAX).
    Rpem,
}

impl Method {
    /// The names the API uses.
    pub const NAMES: [&'static str; 3] = ["rls", "rplr", "rpem"];

    /// The method named `name` (`"rls"`, `"rplr"`, `"rpem"`).
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "rls" => Ok(Method::Rls),
            "rplr" => Ok(Method::Rplr),
            "rpem" => Ok(Method::Rpem),
            other => Err(Error::InvalidValue(format!("method must be 'rls', 'rplr' or 'rpem', got {other:?}"))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Method::Rls => "rls",
            Method::Rplr => "rplr",
            Method::Rpem => "rpem",
        }
    }
}

/// The parametrisation of the regression.
#[derive(Debug, Clone, Copy, PartialEq)]
#[derive(serde::Serialize, serde::Deserialize)]
pub enum Form {
    /// Shift operator, θ = (a, b, c) of (37).
    Shift,
    /// Delta operator (42) with sampling period `ts`, θ = (α, β, γ).
    Delta { ts: f64 },
}

impl Form {
    /// The form named `kind` (`"shift"` or `"delta"`) with the sampling period `ts`,
    /// which the delta form needs; a given `ts` must be finite and positive in either.
    pub fn from_kind(kind: &str, ts: Option<f64>) -> Result<Self> {
        if let Some(ts) = ts {
            check_ts(ts)?;
        }
        match (kind, ts) {
            ("shift", _) => Ok(Form::Shift),
            ("delta", Some(ts)) => Ok(Form::Delta { ts }),
            ("delta", None) => Err(Error::InvalidValue("form='delta' needs the sampling period Ts".into())),
            (other, _) => Err(Error::InvalidValue(format!("form must be 'shift' or 'delta', got {other:?}"))),
        }
    }
}

pub(crate) fn check_ts(ts: f64) -> Result<()> {
    if !ts.is_finite() {
        return Err(Error::NonFinite(format!("Ts must be finite, got {ts}")));
    }
    if ts <= 0.0 {
        return Err(Error::InvalidValue(format!("Ts must be > 0, got {ts}")));
    }
    Ok(())
}

/// The forgetting factor `λ ∈ (0, 1]` (`NonFinite` for NaN/infinity).
pub fn check_forgetting(forgetting: f64) -> Result<()> {
    if !forgetting.is_finite() {
        return Err(Error::NonFinite(format!("forgetting factor must be finite, got {forgetting}")));
    }
    if !(forgetting > 0.0 && forgetting <= 1.0) {
        return Err(Error::InvalidValue(format!("forgetting factor must be in (0, 1], got {forgetting}")));
    }
    Ok(())
}

/// RLS estimates ARX models only (`nc = 0`).
pub fn check_method(method: Method, nc: usize) -> Result<()> {
    if method == Method::Rls && nc > 0 {
        return Err(Error::InvalidValue(format!(
            "method 'rls' estimates an ARX model: nc must be 0 (got {nc}); use 'rplr' or 'rpem' for ARMAX"
        )));
    }
    Ok(())
}

/// Orders `1 ≤ na, nb ≤ MAX_ORDER`, `nc ≤ MAX_ORDER`, and the method fits `nc`.
pub fn check_orders(na: usize, nb: usize, nc: usize, method: Method) -> Result<()> {
    if na == 0 || nb == 0 {
        return Err(Error::InvalidValue(format!("orders na and nb must be at least 1 (got na={na}, nb={nb})")));
    }
    for (name, v) in [("na", na), ("nb", nb), ("nc", nc)] {
        if v > MAX_ORDER {
            return Err(Error::InvalidValue(format!("{name} must be <= {MAX_ORDER}, got {v}")));
        }
    }
    check_method(method, nc)
}

/// The delta form's regressors carry `Ts^-k` (`k ≤ max(na, nb, nc)`): both `Ts^k` and
/// `Ts^-k` must stay within float64's normal range, or every regressor under- or
/// overflows (`Ts = 1e300` would leave the estimate at its initial value).
fn check_delta_scale(ts: f64, na: usize, nb: usize, nc: usize) -> Result<()> {
    let k = na.max(nb).max(nc) as f64;
    let e = libm::log10(ts).abs() * k;
    if !(e < 300.0) {
        return Err(Error::InvalidValue(format!(
            "Ts = {ts:e} is out of range for the delta form of order {k}: its regressors scale as \
             Ts^±{k}, which leaves float64 (need |log10 Ts| · order < 300)"
        )));
    }
    Ok(())
}

/// The checks of everything but `P0`; returns `d = na + nb + nc`.
#[allow(clippy::too_many_arguments)]
fn check_common(
    na: usize,
    nb: usize,
    nc: usize,
    off: usize,
    method: Method,
    form: Form,
    forgetting: f64,
    theta0: &[f64],
) -> Result<usize> {
    check_orders(na, nb, nc, method)?;
    check_forgetting(forgetting)?;
    if let Form::Delta { ts } = form {
        check_ts(ts)?;
        check_delta_scale(ts, na, nb, nc)?;
    }
    let d = na + nb + nc + off;
    if theta0.len() != d {
        return Err(Error::Shape(format!("theta0 must have length {d}, got {}", theta0.len())));
    }
    if theta0.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite("theta0 contains NaN or infinity".into()));
    }
    Ok(d)
}

/// The initial covariance: `p0 I`, or a full symmetric positive definite matrix.
#[derive(Debug, Clone, Copy)]
pub enum Prior<'a> {
    Scaled(f64),
    Matrix(&'a DMatrix<f64>),
}

impl Prior<'_> {
    /// The U-D factors (packed `U`, `D`) and `tr P0` of the prior for `d` parameters, for
    /// the single-channel and the multivariable estimator alike. A matrix is checked
    /// (`d × d`, finite) and factorised; a scale `v` is checked (finite, `> 0`) and its
    /// factors written directly, `U = I`, `D = v I` — what factorising `v I` gives, with
    /// `tr P0` summed in the order of `DMatrix::trace` — so no `d × d` matrix is formed and
    /// nothing `O(d³)` is done.
    pub(crate) fn factors(&self, d: usize) -> Result<(Vec<f64>, Vec<f64>, f64)> {
        match *self {
            Prior::Matrix(p0) => {
                if p0.nrows() != d || p0.ncols() != d {
                    return Err(Error::Shape(format!("P0 must be {d}x{d}, got {}x{}", p0.nrows(), p0.ncols())));
                }
                if p0.iter().any(|x| !x.is_finite()) {
                    return Err(Error::NonFinite("P0 contains NaN or infinity".into()));
                }
                let (u, dg) = ud_factor(p0)?;
                Ok((u, dg, p0.trace()))
            }
            Prior::Scaled(v) => {
                if !v.is_finite() {
                    return Err(Error::NonFinite(format!("P0 must be finite, got {v}")));
                }
                if !(v > 0.0) {
                    return Err(Error::InvalidValue(format!("P0 must be > 0, got {v}")));
                }
                Ok((vec![0.0; packed_len(d)], vec![v; d], (0..d).fold(0.0, |acc, _| acc + v)))
            }
        }
    }
}

/// The delta form's `γ → c` map of a noise polynomial of order `nc` (column-major
/// `nc × nc`: column `k` is the shift `c` of the unit `γ_k`), empty in shift form; the
/// single-channel and the multivariable estimator both use it (entry by entry there).
pub(crate) fn gamma_to_c_map(nc: usize, form: Form) -> Vec<f64> {
    let mut gc = vec![0.0; nc * nc];
    if let Form::Delta { ts } = form {
        for k in 0..nc {
            let mut e = vec![0.0; nc];
            e[k] = 1.0;
            let (_, _, c) = delta_to_shift(&[], &[], &e, ts);
            gc[k * nc..(k + 1) * nc].copy_from_slice(&c);
        }
    }
    gc
}

/// An on-line estimator. Owns its past-data buffers and a preallocated workspace;
/// [`Estimator::update`] does not allocate.
#[derive(Debug, Clone)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Estimator {
    na: usize,
    nb: usize,
    nc: usize,
    /// 1 with the offset term (constant regressor, the last of `θ`), else 0
    off: usize,
    d: usize,
    method: Method,
    form: Form,
    inv_ts: f64,
    lambda: f64,
    max_trace: f64,
    trace: f64,
    /// `1/λ`
    inv_lambda: f64,
    /// below this `tr P` the bound is surely inactive, `λ_eff = λ` (see [`Self::inv_lam`])
    trace_thr: f64,
    /// largest `|y|`, `|u|` a sample may carry ([`Self::data_limit`])
    data_limit: f64,
    theta: Vec<f64>,
    theta_old: Vec<f64>,
    /// strict upper part of the unit upper triangular factor, packed by columns:
    /// `u[j(j-1)/2 + i] = U_ij`, `i < j`
    u: Vec<f64>,
    dg: Vec<f64>,
    /// The past data as the shift regressor of the coming sample,
    /// `[-y[t-1] … -y[t-na], ·, u[t-2] … u[t-nb], ε̄[t-1] … ε̄[t-nc]]` (ε̄ in form units);
    /// the slot `·` takes `u[t-1]`, which comes with the call. One buffer, rewritten as
    /// a whole once per sample, so that the next sample reads it back as it was written.
    hist: Vec<f64>,
    /// ψ[t-1], …, ψ[t-nc], each of length d (RPEM)
    psih: Vec<f64>,
    /// shift-form ĉ of the current θ (RPEM filter and stability check)
    c_shift: Vec<f64>,
    /// delta form: γ → c map, column-major nc × nc
    gc: Vec<f64>,
    /// workspace of the stability test of `Ĉ` (nc + 1)
    wc: Vec<f64>,
    /// per-sample scratch of the general path (the fixed-order paths use the stack)
    work: Work,
    kernel: Kernel,
    n_since_trace: u32,
    skipped: u64,
    /// of `skipped`: samples with finite data whose update overflowed
    overflowed: u64,
    projected: u64,
}

/// The data limit of an estimator with `d` parameters, `tr P` at most `trace_bound` and a
/// regressor of differences up to order `k` divided by `Ts` (`inv_ts = 1/Ts`; `k = 0` in
/// shift form): `sqrt(f64::MAX / (d · trace_bound)) / max(1, 2/Ts)ᵏ`
/// ([`Estimator::data_limit`]).
pub(crate) fn data_limit(d: usize, trace_bound: f64, inv_ts: f64, k: usize) -> f64 {
    let gain = (2.0 * inv_ts).max(1.0).powi(k as i32);
    (f64::MAX / (d.max(1) as f64 * trace_bound)).sqrt() / gain
}

/// Shift `buf` one place back and put `x` in front. A plain loop: the buffers are a
/// few entries long, where a `memmove` call costs more than the move.
#[inline(always)]
fn push_front(buf: &mut [f64], x: f64) {
    let mut carry = x;
    for b in buf.iter_mut() {
        carry = std::mem::replace(b, carry);
    }
}

#[inline]
fn copy_small(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
fn copy_small_rev(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src.iter().rev()) {
        *d = *s;
    }
}

/// Forward differences of the window `w = [x_0 … x_(n-1)]` (oldest first):
/// `out[out.len() - 1 - p] = δ^p x_0` for `p < out.len()` (`out.len()` is `n - 1` or `n`);
/// returns `δ^(n-1) x_0`; `w` is overwritten. Built one sample at a time as the backward
/// differences `∇^p x_k = (∇^(p-1) x_k - ∇^(p-1) x_(k-1)) / Ts`, kept in `w[p]`, so that
/// `∇^k x_k = δ^k x_0` (the same operations as the forward table, in an order with no
/// store-to-load dependence between vector lanes).
#[inline(always)]
pub(crate) fn diffs(w: &mut [f64], it: f64, out: &mut [f64]) -> f64 {
    let (n, no) = (w.len(), out.len());
    for k in 0..n {
        let mut new = w[k];
        for p in 0..k {
            let t = (new - w[p]) * it;
            w[p] = new;
            new = t;
        }
        w[k] = new;
        if k < no {
            out[no - 1 - k] = new;
        }
    }
    w[n - 1]
}

/// The orders with a compiled fast path (those of the adaptive loop, `na = nb = n`,
/// with `d ≤ 8`), selected once in [`Estimator::new`]; other orders run the same
/// recursion with run-time bounds. Each fast path keeps its per-sample scratch in local
/// arrays, which the compiler holds in registers (no store-to-load round trips through
/// the heap, which cost more than the arithmetic at these sizes).
macro_rules! kernels {
    ($($name:ident = ($na:literal, $nb:literal, $nc:literal)),* $(,)?) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[derive(serde::Serialize, serde::Deserialize)]
        enum Kernel {
            $($name,)*
            General,
        }

        impl Kernel {
            fn select(na: usize, nb: usize, nc: usize) -> Kernel {
                match (na, nb, nc) {
                    $(($na, $nb, $nc) => Kernel::$name,)*
                    _ => Kernel::General,
                }
            }
        }

        impl Estimator {
            #[inline(always)]
            fn dispatch(&mut self, y: f64, u_prev: f64) -> f64 {
                match self.kernel {
                    $(Kernel::$name => {
                        const D: usize = $na + $nb + $nc;
                        let (mut phi, mut psi, mut f, mut kb) = ([0.0; D], [0.0; D], [0.0; D], [0.0; D]);
                        let (mut wa, mut wk) = ([0.0; 2 * (D + 1)], [0.0; D + 1]);
                        let ws = WorkRef { phi: &mut phi, psi: &mut psi, f: &mut f, kb: &mut kb, wa: &mut wa, wk: &mut wk };
                        self.step(Orders { na: $na, nb: $nb, nc: $nc, off: 0 }, y, u_prev, ws)
                    })*
                    Kernel::General => self.step_general(y, u_prev),
                }
            }
        }
    };
}

/// The largest `d` among the kernels below.
const MAX_KERNEL_D: usize = 8;

kernels!(
    K110 = (1, 1, 0),
    K111 = (1, 1, 1),
    K112 = (1, 1, 2),
    K220 = (2, 2, 0),
    K221 = (2, 2, 1),
    K222 = (2, 2, 2),
    K330 = (3, 3, 0),
    K331 = (3, 3, 1),
    K332 = (3, 3, 2),
    K440 = (4, 4, 0),
);

/// Per-sample scratch (owned, for the general path).
#[derive(Debug, Clone, Default)]
#[derive(serde::Serialize, serde::Deserialize)]
struct Work {
    phi: Vec<f64>,
    psi: Vec<f64>,
    f: Vec<f64>,
    kb: Vec<f64>,
    /// α_j and 1/α_j of the Bierman update, 2 (d + 1)
    wa: Vec<f64>,
    /// difference table of the delta regressor, ≥ na + 1
    wk: Vec<f64>,
}

/// Per-sample scratch, borrowed from [`Work`] or from local arrays.
struct WorkRef<'a> {
    phi: &'a mut [f64],
    psi: &'a mut [f64],
    f: &'a mut [f64],
    kb: &'a mut [f64],
    wa: &'a mut [f64],
    wk: &'a mut [f64],
}

/// Length of the packed strict upper triangle of a `d × d` matrix.
#[inline(always)]
pub(crate) fn packed_len(d: usize) -> usize {
    d * d.saturating_sub(1) / 2
}

/// Offset of column `j` (its `j` entries above the diagonal) in the packed upper triangle.
#[inline(always)]
pub(crate) fn col_start(j: usize) -> usize {
    j * j.saturating_sub(1) / 2
}

/// Model orders, passed by value into `#[inline(always)]` code: the fast paths pass
/// literals, so every loop bound below is a compile-time constant there (loops
/// unrolled, scratch held in registers, bounds checks folded); the general path passes
/// the run-time orders. The recursion is written once.
#[derive(Clone, Copy)]
struct Orders {
    na: usize,
    nb: usize,
    nc: usize,
    /// 1 with the offset term, 0 without
    off: usize,
}

impl Orders {
    /// Entries of the data part of the regressor (`y`, `u`, `ε̄`).
    #[inline(always)]
    fn data(self) -> usize {
        self.na + self.nb + self.nc
    }

    #[inline(always)]
    fn d(self) -> usize {
        self.data() + self.off
    }
}

/// `tr(U D Uᵀ) = Σ_j D_j (1 + Σ_i U_ij²)`.
#[inline(always)]
pub(crate) fn trace_ud(d: usize, u: &[f64], dg: &[f64]) -> f64 {
    let mut tr = 0.0;
    let mut rest = &u[..packed_len(d)];
    for (j, dj) in dg[..d].iter().enumerate() {
        let (col, r) = rest.split_at(j);
        rest = r;
        tr += dj * (1.0 + dot(col, col));
    }
    tr
}

/// Bierman's U-D measurement update of `P = U D Uᵀ` for the regressor `h`, after
/// forgetting `D ← D / λ_eff` (`inv_lam = 1/λ_eff`), unit measurement noise:
/// `P ← P̄ - P̄hhᵀP̄/α`, `α = 1 + hᵀP̄h`. Leaves the unnormalised gain `kb = P̄h` and
/// returns `1/α`; returns `None` and changes nothing if `α` or `eps` is not finite.
///
/// `α_j = 1 + Σ_{i<j} f_i² D̄_i` (`f = Uᵀh`) are prefix sums; their reciprocals are
/// computed up front so that the `d` divisions do not form a serial dependency chain.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn ud_update(
    d: usize,
    u: &mut [f64],
    dg: &mut [f64],
    f: &mut [f64],
    kb: &mut [f64],
    wa: &mut [f64],
    h: &[f64],
    inv_lam: f64,
    eps: f64,
) -> Option<(f64, f64)> {
    let (u, dg, f, kb, h) = (&mut u[..packed_len(d)], &mut dg[..d], &mut f[..d], &mut kb[..d], &h[..d]);
    let (alph, rest) = wa.split_at_mut(d + 1);
    let ralph = &mut rest[..d + 1];
    // f = Uᵀ h, α_(j+1) = α_j + f_j² D_j / λ
    alph[0] = 1.0;
    let mut rest = &u[..];
    for j in 0..d {
        let (col, r) = rest.split_at(j);
        rest = r;
        let fj = h[j] + dot(col, &h[..j]);
        f[j] = fj;
        alph[j + 1] = alph[j] + fj * fj * (dg[j] * inv_lam);
    }
    if !(eps.is_finite() && alph[d].is_finite()) {
        return None;
    }
    for (r, a) in ralph.iter_mut().zip(alph.iter()) {
        *r = 1.0 / a;
    }
    let mut rest = &mut u[..];
    for j in 0..d {
        let (col, r) = rest.split_at_mut(j);
        rest = r;
        let fj = f[j];
        let dj = dg[j] * inv_lam;
        let gj = dj * fj;
        dg[j] = dj * (alph[j] * ralph[j + 1]);
        let pj = -fj * ralph[j];
        for (uij, kbi) in col.iter_mut().zip(kb.iter_mut()) {
            let old = *uij;
            *uij = old + *kbi * pj;
            *kbi += old * gj;
        }
        kb[j] = gj;
    }
    Some((alph[d], ralph[d]))
}

/// `U D Uᵀ` from the packed factors (allocates).
pub(crate) fn ud_matrix(d: usize, u: &[f64], dg: &[f64]) -> DMatrix<f64> {
    let uu = DMatrix::from_fn(d, d, |i, j| {
        if i == j {
            1.0
        } else if i < j {
            u[col_start(j) + i]
        } else {
            0.0
        }
    });
    let dd = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(dg));
    &uu * dd * uu.transpose()
}

/// A bound `max_trace` on `tr P` must be finite and `> 0`.
pub(crate) fn check_max_trace(max_trace: f64) -> Result<()> {
    if !max_trace.is_finite() {
        return Err(Error::NonFinite(format!("max_trace must be finite, got {max_trace}")));
    }
    if !(max_trace > 0.0) {
        return Err(Error::InvalidValue(format!("max_trace must be > 0, got {max_trace}")));
    }
    Ok(())
}

/// `P0 = U D Uᵀ` for a finite square `p0` (its upper part): `U` packed by columns as the
/// estimator stores it, and `D`. `InvalidValue` unless `p0` is symmetric and positive
/// definite. (The multivariable estimator of [`crate::mimo`] factors its `P0` here too.)
pub(crate) fn ud_factor(p0: &DMatrix<f64>) -> Result<(Vec<f64>, Vec<f64>)> {
    let d = p0.nrows();
    let scale = p0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..d {
        for j in 0..i {
            if (p0[(i, j)] - p0[(j, i)]).abs() > 1e-10 * scale {
                return Err(Error::InvalidValue("P0 must be symmetric".into()));
            }
        }
    }
    // U-D factorisation P0 = U D Uᵀ (upper part of P0)
    let mut u = vec![0.0; packed_len(d)];
    let mut dg = vec![0.0; d];
    for j in (0..d).rev() {
        let mut dj = p0[(j, j)];
        for k in j + 1..d {
            dj -= dg[k] * u[col_start(k) + j] * u[col_start(k) + j];
        }
        if !(dj > 0.0 && dj.is_finite()) || dj <= 1e-14 * p0[(j, j)].abs() {
            return Err(Error::InvalidValue("P0 must be positive definite".into()));
        }
        dg[j] = dj;
        for i in 0..j {
            let mut s = p0[(i, j)];
            for k in j + 1..d {
                s -= dg[k] * u[col_start(k) + i] * u[col_start(k) + j];
            }
            u[col_start(j) + i] = s / dj;
        }
    }
    Ok((u, dg))
}

impl Estimator {
    /// Create an estimator. `p0` is the `d × d` initial covariance (symmetric positive
    /// definite), `theta0` the `d` initial estimates, `d = na + nb + nc`, both in the
    /// form's parametrisation. Errors: `InvalidValue` for zero `na`/`nb`, an order above
    /// [`MAX_ORDER`], `nc > 0` with RLS, `forgetting ∉ (0, 1]`, `ts ≤ 0`, `p0` not positive definite or, for RPEM,
    /// an initial `Ĉ` with zeros outside [`C_STABILITY_RADIUS`]; `Shape` for sizes;
    /// `NonFinite` for NaN/inf.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        na: usize,
        nb: usize,
        nc: usize,
        method: Method,
        form: Form,
        forgetting: f64,
        p0: &DMatrix<f64>,
        theta0: &[f64],
    ) -> Result<Self> {
        Self::new_with_offset(na, nb, nc, false, method, form, forgetting, p0, theta0)
    }

    /// [`Estimator::new`] with, for `offset = true`, the constant regressor of the offset
    /// term (module docs): `d = na + nb + nc + 1` parameters, the offset last.
    #[allow(clippy::too_many_arguments)]
    pub fn new_with_offset(
        na: usize,
        nb: usize,
        nc: usize,
        offset: bool,
        method: Method,
        form: Form,
        forgetting: f64,
        p0: &DMatrix<f64>,
        theta0: &[f64],
    ) -> Result<Self> {
        let off = usize::from(offset);
        let d = check_common(na, nb, nc, off, method, form, forgetting, theta0)?;
        let (u, dg, trace0) = Prior::Matrix(p0).factors(d)?;
        Self::assemble(na, nb, nc, offset, method, form, forgetting, u, dg, trace0, theta0)
    }

    /// The estimator from validated orders, the U-D factors of `P0` and `tr P0`.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        na: usize,
        nb: usize,
        nc: usize,
        offset: bool,
        method: Method,
        form: Form,
        forgetting: f64,
        u: Vec<f64>,
        dg: Vec<f64>,
        trace0: f64,
        theta0: &[f64],
    ) -> Result<Self> {
        let off = usize::from(offset);
        let d = na + nb + nc + off;
        let inv_ts = match form {
            Form::Shift => 1.0,
            Form::Delta { ts } => 1.0 / ts,
        };
        let gc = gamma_to_c_map(nc, form);
        let mut hist = vec![0.0; d];
        if offset {
            hist[d - 1] = 1.0; // the constant regressor of the offset term
        }
        let mut est = Estimator {
            na,
            nb,
            nc,
            off,
            d,
            method,
            form,
            inv_ts,
            lambda: forgetting,
            max_trace: DEFAULT_MAX_TRACE_FACTOR * trace0,
            trace: trace0,
            inv_lambda: 1.0 / forgetting,
            trace_thr: 0.0,
            data_limit: 0.0,
            theta: theta0.to_vec(),
            theta_old: theta0.to_vec(),
            u,
            dg,
            hist,
            psih: vec![0.0; nc * d],
            c_shift: vec![0.0; nc],
            gc,
            wc: vec![0.0; nc + 1],
            work: Work {
                phi: vec![0.0; d],
                psi: vec![0.0; d],
                f: vec![0.0; d],
                kb: vec![0.0; d],
                wa: vec![0.0; 2 * (d + 1)],
                wk: vec![0.0; d + 1],
            },
            kernel: if offset { Kernel::General } else { Kernel::select(na, nb, nc) },
            n_since_trace: 0,
            skipped: 0,
            overflowed: 0,
            projected: 0,
        };
        est.refresh_c();
        est.set_trace_thr();
        if method == Method::Rpem && !poly::schur_stable_monic(&est.c_shift, C_STABILITY_RADIUS, &mut est.wc) {
            return Err(Error::InvalidValue(format!(
                "RPEM needs an initial C with zeros inside |z| < {C_STABILITY_RADIUS}"
            )));
        }
        Ok(est)
    }

    /// [`Estimator::new`] with the initial covariance given as a [`Prior`] and the
    /// initial estimate defaulting to zeros: the orders are checked before anything of
    /// size `d = na + nb + nc` is allocated; a scaled prior needs `p0 > 0`, finite.
    #[allow(clippy::too_many_arguments)]
    pub fn with_prior(
        na: usize,
        nb: usize,
        nc: usize,
        method: Method,
        form: Form,
        forgetting: f64,
        p0: Prior<'_>,
        theta0: Option<&[f64]>,
    ) -> Result<Self> {
        check_orders(na, nb, nc, method)?;
        let d = na + nb + nc;
        let zeros;
        let theta0 = match theta0 {
            Some(t) => t,
            None => {
                zeros = vec![0.0; d];
                &zeros
            }
        };
        match p0 {
            Prior::Matrix(p) => Estimator::new(na, nb, nc, method, form, forgetting, p, theta0),
            Prior::Scaled(_) => {
                let (u, dg, trace0) = p0.factors(d)?; // the scale checked first, as before the orders
                check_common(na, nb, nc, 0, method, form, forgetting, theta0)?;
                Self::assemble(na, nb, nc, false, method, form, forgetting, u, dg, trace0, theta0)
            }
        }
    }

    /// Set the covariance bound `max_trace` (> 0) against wind-up (default `1e4 · tr P0`).
    pub fn set_max_trace(&mut self, max_trace: f64) -> Result<()> {
        check_max_trace(max_trace)?;
        self.max_trace = max_trace;
        self.set_trace_thr();
        Ok(())
    }

    fn set_trace_thr(&mut self) {
        self.trace_thr = self.lambda * self.max_trace * (1.0 - 1e-12);
        let k = match self.form {
            Form::Shift => 0,
            Form::Delta { .. } => self.na.max(self.nb).max(self.nc),
        };
        self.data_limit = data_limit(self.d, self.max_trace.max(self.trace), self.inv_ts, k);
    }

    /// The largest `|y[t]|`, `|u[t-1]|` an [`Self::update`] takes; a sample above it is
    /// dropped like one with non-finite data (counted in [`Self::n_skipped`] and
    /// [`Self::n_overflowed`]). It is the magnitude at which a regressor built from such
    /// data could overflow the covariance update, `ψᵀPψ ≤ d ‖ψ‖²_∞ tr P` with
    /// `tr P ≤ max(max_trace, tr P0)` and `‖ψ‖_∞ ≤ (2/Ts)ᵏ max|data|` in the delta form
    /// (`k`-th differences, `k = max(na, nb, nc)`): about `1e150` in shift form with the
    /// default `P0`. Without the limit one outlier would be accepted, stay in the data
    /// history, and make every later update overflow and be dropped.
    pub fn data_limit(&self) -> f64 {
        self.data_limit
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

    /// ĉ in shift coefficients from θ (delta: through the γ → c map).
    fn refresh_c(&mut self) {
        self.refresh_c_for(self.orders_rt());
    }

    /// The run-time orders (the general path).
    #[inline(always)]
    fn orders_rt(&self) -> Orders {
        Orders { na: self.na, nb: self.nb, nc: self.nc, off: self.off }
    }

    #[inline(always)]
    fn refresh_c_for(&mut self, ord: Orders) {
        let (nc, o) = (ord.nc, ord.na + ord.nb);
        if nc == 0 {
            return;
        }
        let (c, th) = (&mut self.c_shift[..nc], &self.theta[o..o + nc]);
        match self.form {
            Form::Shift => copy_small(c, th),
            Form::Delta { .. } => {
                let gc = &self.gc[..nc * nc];
                for (i, ci) in c.iter_mut().enumerate() {
                    let mut s = 0.0;
                    for (k, tk) in th.iter().enumerate() {
                        s += gc[k * nc + i] * tk;
                    }
                    *ci = s;
                }
            }
        }
    }

    /// Builds φ[t] into `phi` and returns the regressand (`y` or `δ^na y[t-na]`);
    /// `wk` is scratch of length ≥ `na + 1`.
    #[inline(always)]
    fn regressor(&self, o: Orders, y: f64, u_prev: f64, phi: &mut [f64], wk: &mut [f64]) -> f64 {
        let (na, nb, nc, d) = (o.na, o.nb, o.nc, o.d());
        let hist = &self.hist[..d];
        match self.form {
            Form::Shift => {
                copy_small(&mut phi[..d], hist); // the offset's constant 1 included
                phi[na] = u_prev;
                y
            }
            Form::Delta { .. } => {
                let it = self.inv_ts;
                let (phi_y, rest) = phi.split_at_mut(na);
                let (phi_u, rest) = rest.split_at_mut(nb);
                let phi_e = &mut rest[..nc];
                // y: difference table on -y[t-na], …, -y[t-1], -y[t]; after round p,
                // w[0] = -δ^p y[t-na], which multiplies α_(na-p). (Negation commutes
                // exactly with the differences.)
                let w = &mut wk[..na + 1];
                copy_small_rev(&mut w[..na], &hist[..na]);
                w[na] = -y;
                let z = -diffs(w, it, phi_y); // δ^na y[t-na], eq. (42)
                // u: u[t-nb], …, u[t-1]; δ^p u[t-nb] multiplies β_(nb-p)
                let w = &mut wk[..nb];
                copy_small_rev(&mut w[..nb - 1], &hist[na + 1..na + nb]);
                w[nb - 1] = u_prev;
                diffs(w, it, phi_u);
                // ε̄_δ: ε̄[t-nc], …, ε̄[t-1]
                if nc > 0 {
                    let w = &mut wk[..nc];
                    copy_small_rev(w, &hist[na + nb..o.data()]);
                    diffs(w, it, phi_e);
                }
                if o.off > 0 {
                    phi[d - 1] = 1.0; // the offset term's regressor
                }
                z
            }
        }
    }

    /// Shifts the past data one sample on: `hist ← [-y, hist_y…, ·, u_prev, hist_u…,
    /// ebar, hist_e…]`. The fixed kernels assemble it in `nxt` and write it back in one
    /// pass (so that the next sample's wide loads are served from wide stores); the
    /// general path shifts in place.
    #[inline(always)]
    fn push_history(&mut self, o: Orders, y: f64, u_prev: f64, ebar: f64, nxt: &mut [f64]) {
        let (na, nb, d) = (o.na, o.nb, o.d());
        if d > MAX_KERNEL_D {
            // general path: shift in place (no memmove calls for the short blocks)
            let hist = &mut self.hist[..d];
            let (hy, rest) = hist.split_at_mut(na);
            let (hu, he) = rest.split_at_mut(nb);
            push_front(hy, -y);
            hu[0] = u_prev;
            push_front(hu, 0.0);
            push_front(&mut he[..o.nc], ebar); // the offset's constant (last) stays
            return;
        }
        let (hist, nxt) = (&mut self.hist[..d], &mut nxt[..d]);
        nxt[0] = -y;
        copy_small(&mut nxt[1..na], &hist[..na - 1]);
        nxt[na] = 0.0;
        if nb > 1 {
            nxt[na + 1] = u_prev;
            copy_small(&mut nxt[na + 2..na + nb], &hist[na + 1..na + nb - 1]);
        }
        let dc = o.data();
        if o.nc > 0 {
            nxt[na + nb] = ebar;
            copy_small(&mut nxt[na + nb + 1..dc], &hist[na + nb..dc - 1]);
        }
        if o.off > 0 {
            nxt[dc] = 1.0;
        }
        copy_small(hist, nxt);
    }

    /// One sample: `y = y[t]`, `u_prev = u[t-1]`. The regressor is built from data
    /// before `t`; returns the prediction error `ε[t] = z[t] - φ[t]ᵀθ̂[t-1]` in the form's
    /// units (shift: `y` units; delta: `Ts^-na` times those). Non-finite data: returns NaN,
    /// changes nothing, counts the sample in [`Self::n_skipped`]. Does not allocate.
    pub fn update(&mut self, y: f64, u_prev: f64) -> f64 {
        // NaN fails the comparison too
        if !(y.abs() <= self.data_limit && u_prev.abs() <= self.data_limit) {
            self.skipped += 1;
            if y.is_finite() && u_prev.is_finite() {
                self.overflowed += 1;
            }
            return f64::NAN;
        }
        self.dispatch(y, u_prev)
    }

    /// The general path, out of line (inlined among the fixed kernels it ran slower).
    #[inline(never)]
    fn step_general(&mut self, y: f64, u_prev: f64) -> f64 {
        // taking the Vecs out and back does not allocate
        let mut w = std::mem::take(&mut self.work);
        let ws = WorkRef { phi: &mut w.phi, psi: &mut w.psi, f: &mut w.f, kb: &mut w.kb, wa: &mut w.wa, wk: &mut w.wk };
        let r = self.step(self.orders_rt(), y, u_prev, ws);
        self.work = w;
        r
    }

    #[inline(always)]
    fn step(&mut self, o: Orders, y: f64, u_prev: f64, ws: WorkRef<'_>) -> f64 {
        let (d, nc) = (o.d(), o.nc);
        let WorkRef { phi, psi, f, kb, wa, wk } = ws;
        let z = self.regressor(o, y, u_prev, phi, wk);
        let phi = &phi[..d];
        let eps = z - dot(phi, &self.theta[..d]);
        let rpem = self.method == Method::Rpem && nc > 0;
        if rpem {
            // eq. ψ = φ / Ĉ(q⁻¹)
            let psi = &mut psi[..d];
            copy_small(psi, phi);
            for (cj, row) in self.c_shift[..nc].iter().zip(self.psih[..nc * d].chunks_exact(d)) {
                for (p, h) in psi.iter_mut().zip(row) {
                    *p -= cj * h;
                }
            }
        }
        let h: &[f64] = if rpem { &psi[..d] } else { phi };
        // forgetting with the trace bound
        let inv_lam = self.inv_lam();
        let Some((alpha, ralpha)) = ud_update(d, &mut self.u, &mut self.dg, f, kb, wa, h, inv_lam, eps)
        else {
            self.skipped += 1;
            self.overflowed += 1;
            return f64::NAN;
        };
        let kb = &kb[..d];
        // tr P = tr P̄ - |P̄ψ|²/α (O(d)); recomputed from the factors every 256 samples
        if self.lambda < 1.0 {
            self.n_since_trace += 1;
            if self.n_since_trace >= 256 {
                self.n_since_trace = 0;
                self.trace = trace_ud(d, &self.u, &self.dg);
            } else {
                self.trace = self.trace * inv_lam - dot(kb, kb) * ralpha;
            }
        }
        // θ̂[t] = θ̂[t-1] + K ε, K = P ψ / (λ + ψᵀPψ)
        let step = eps / alpha;
        let mut finite = true;
        for ((t, o), k) in self.theta[..d].iter_mut().zip(&mut self.theta_old[..d]).zip(kb) {
            *o = *t;
            *t += k * step;
            finite &= t.is_finite();
        }
        if rpem {
            self.refresh_c_for(o);
            if !poly::schur_stable_monic(&self.c_shift[..nc], C_STABILITY_RADIUS, &mut self.wc[..nc + 1]) {
                // projection into the stability region: halve the step
                self.projected += 1;
                let mut s = step;
                let mut ok = false;
                for _ in 0..MAX_HALVINGS {
                    s *= 0.5;
                    for ((t, o), k) in self.theta.iter_mut().zip(&self.theta_old).zip(kb) {
                        *t = o + k * s;
                    }
                    self.refresh_c();
                    if poly::schur_stable_monic(&self.c_shift, C_STABILITY_RADIUS, &mut self.wc) {
                        ok = true;
                        break;
                    }
                }
                if !ok {
                    self.theta.copy_from_slice(&self.theta_old);
                    self.refresh_c();
                }
            }
        }
        let dropped = !finite || (rpem && self.theta.iter().any(|t| !t.is_finite()));
        if dropped {
            self.theta.copy_from_slice(&self.theta_old);
            self.refresh_c();
            self.skipped += 1;
            self.overflowed += 1;
        }
        // posterior residual for the ARMAX regressor
        let mut ebar = 0.0;
        if nc > 0 {
            ebar = z - dot(phi, &self.theta[..d]);
            if !ebar.is_finite() {
                // finite data whose residual overflows (|y| near the float64 maximum with
                // a tiny P0, whose data limit is above it): the sample is dropped like an
                // overflowing update, and no inf enters the residual history
                ebar = 0.0;
                if !dropped {
                    self.theta.copy_from_slice(&self.theta_old);
                    self.refresh_c();
                    self.skipped += 1;
                    self.overflowed += 1;
                }
            }
            if rpem {
                self.psih[..nc * d].copy_within(0..(nc - 1) * d, d);
                copy_small(&mut self.psih[..d], &psi[..d]);
            }
        }
        self.push_history(o, y, u_prev, ebar, wk);
        eps
    }

    fn trace_from_factors(&self) -> f64 {
        trace_ud(self.d, &self.u, &self.dg)
    }

    /// Current estimate in the form's parametrisation, length `na + nb + nc` (+ 1 with
    /// the offset term, last).
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// Replace the estimate (injected estimates, tests). `Shape` if the length is wrong,
    /// `NonFinite` for NaN/inf; P and the data history are kept.
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.d {
            return Err(Error::Shape(format!("theta must have length {}, got {}", self.d, theta.len())));
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite("theta contains NaN or infinity".into()));
        }
        self.theta.copy_from_slice(theta);
        self.refresh_c();
        Ok(())
    }

    /// The covariance `P = U D Uᵀ` (reconstructed from the factors; allocates).
    pub fn p(&self) -> DMatrix<f64> {
        ud_matrix(self.d, &self.u, &self.dg)
    }

    /// The diagonal factor `D` of `P = U D Uᵀ` (all entries > 0).
    pub fn d_factor(&self) -> &[f64] {
        &self.dg
    }

    /// `tr P` as used by the wind-up bound (kept up to date only when `λ < 1`).
    pub fn trace_p(&self) -> f64 {
        self.trace_from_factors()
    }

    /// `(a, b, c)` in the shift form (mapped by [`delta_to_shift`] in the delta form).
    pub fn shift_polynomials(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (na, nb) = (self.na, self.nb);
        let (a, b, c) = (&self.theta[..na], &self.theta[na..na + nb], &self.theta[na + nb..na + nb + self.nc]);
        match self.form {
            Form::Shift => (a.to_vec(), b.to_vec(), c.to_vec()),
            Form::Delta { ts } => delta_to_shift(a, b, c, ts),
        }
    }

    /// Samples dropped because of non-finite data or an overflowing step.
    pub fn n_skipped(&self) -> u64 {
        self.skipped
    }

    /// Of [`Self::n_skipped`]: samples whose data were finite but whose update overflowed
    /// float64 (`|y|`, `|u|` above about `1e154`, or a covariance beyond the range).
    pub fn n_overflowed(&self) -> u64 {
        self.overflowed
    }

    /// RPEM steps that had to be shrunk or dropped to keep `Ĉ` stable.
    pub fn n_projected(&self) -> u64 {
        self.projected
    }

    /// `(na, nb, nc)`.
    pub fn orders(&self) -> (usize, usize, usize) {
        (self.na, self.nb, self.nc)
    }

    /// Whether the model has the offset term (the last entry of [`Estimator::theta`]).
    pub fn has_offset(&self) -> bool {
        self.off > 0
    }

    pub fn method(&self) -> Method {
        self.method
    }

    pub fn form(&self) -> Form {
        self.form
    }

    pub fn forgetting(&self) -> f64 {
        self.lambda
    }

    pub fn max_trace(&self) -> f64 {
        self.max_trace
    }
}

/// Run an estimator over a record: row `t` of the result (row-major `N × d`, `d` the
/// number of parameters) is θ̂ after sample `t`, i.e. `y[t]` regressed on data before
/// `t`, with `u[t-1]` taken as `u_before` for `t = 0` (zero for a fresh record).
/// `check` is called every 2²⁰ samples and may stop the run by returning an error
/// (Ctrl-C).
pub fn estimate_record(
    est: &mut Estimator,
    y: &[f64],
    u: &[f64],
    u_before: f64,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<Vec<f64>> {
    if y.len() != u.len() {
        return Err(Error::Shape(format!("y and u must have the same length, got {} and {}", y.len(), u.len())));
    }
    if y.iter().chain(u).any(|x| !x.is_finite()) || !u_before.is_finite() {
        return Err(Error::NonFinite("y or u contains NaN or infinity".into()));
    }
    let d = est.theta().len();
    let too_big = || Error::InvalidValue(format!("the estimate history ({} samples × {d}) does not fit in memory", y.len()));
    let len = y.len().checked_mul(d).ok_or_else(too_big)?;
    let mut out = Vec::new();
    out.try_reserve_exact(len).map_err(|_| too_big())?;
    out.resize(len, 0.0);
    let mut up = u_before;
    let over0 = est.n_overflowed();
    for (t, row) in out.chunks_exact_mut(d).enumerate() {
        if t & 0xF_FFFF == 0xF_FFFF {
            check()?;
        }
        est.update(y[t], up);
        up = u[t];
        row.copy_from_slice(est.theta());
    }
    let over = est.n_overflowed() - over0;
    if over > 0 {
        return Err(Error::NonFinite(format!(
            "{over} of {} samples could not be used: the estimator's update overflows float64 for them \
             (|y| or |u| above about 1e154, or a covariance beyond float64's range); scale the data",
            y.len()
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    }

    /// A residual that overflows (|y| at the float64 maximum, taken because a tiny P0
    /// puts the data limit above it) drops the sample: no inf in the residual history,
    /// and the state is one a fresh estimator takes back (a case proptest found).
    #[test]
    fn overflowing_posterior_residual_drops_the_sample() {
        use crate::state::Stateful;
        let new = || Estimator::with_prior(1, 2, 1, Method::Rplr, Form::Shift, 0.5, Prior::Scaled(3.2837478690082048e-15), None).unwrap();
        let mut est = new();
        assert!(est.data_limit() >= f64::MAX);
        est.update(0.0, 0.0);
        est.update(0.0, -1e29);
        let theta = est.theta().to_vec();
        est.update(f64::MAX, 0.0);
        assert_eq!((est.n_skipped(), est.n_overflowed()), (1, 1));
        assert_eq!(est.theta(), &theta[..]);
        let mut back = new();
        back.set_state(&est.state()).unwrap();
        for (y, u) in [(0.3, 0.1), (-0.2, 0.4)] {
            assert_eq!(back.update(y, u).to_bits(), est.update(y, u).to_bits());
        }
    }

    /// Bierman U-D against the textbook P update.
    #[test]
    fn ud_equals_textbook_rls() {
        let (na, nb) = (2, 2);
        let d = 4;
        let lam = 0.98;
        let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 10.0 } else { 0.5 });
        let mut est = Estimator::new(na, nb, 0, Method::Rls, Form::Shift, lam, &p0, &[0.0; 4]).unwrap();
        let mut p = p0.clone();
        let mut th = nalgebra::DVector::zeros(d);
        let mut seed = 7u64;
        let (mut y1, mut y2, mut u1, mut u2) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..500 {
            let u = lcg(&mut seed);
            let y = 1.5 * y1 - 0.7 * y2 + 1.0 * u1 + 0.5 * u2 + 0.1 * lcg(&mut seed);
            let phi = nalgebra::DVector::from_vec(vec![-y1, -y2, u1, u2]);
            est.update(y, u1);
            let pphi = &p * &phi;
            let den = lam + phi.dot(&pphi);
            let k = &pphi / den;
            th += &k * (y - phi.dot(&th));
            p = (&p - &k * pphi.transpose()) / lam;
            p = (&p + p.transpose()) * 0.5;
            y2 = y1;
            y1 = y;
            u2 = u1;
            u1 = u;
        }
        let _ = u2;
        for i in 0..d {
            assert!((est.theta()[i] - th[i]).abs() < 1e-10);
        }
        assert!((est.p() - &p).amax() < 1e-10 * p.amax());
        assert!((est.theta()[0] + 1.5).abs() < 0.05);
    }

    #[test]
    fn nonfinite_sample_is_skipped() {
        let p0 = DMatrix::identity(2, 2) * 100.0;
        let mut est = Estimator::new(1, 1, 0, Method::Rls, Form::Shift, 1.0, &p0, &[0.0; 2]).unwrap();
        est.update(1.0, 0.5);
        let th = est.theta().to_vec();
        let p = est.p();
        assert!(est.update(f64::NAN, 1.0).is_nan());
        assert!(est.update(1.0, f64::INFINITY).is_nan());
        assert_eq!(est.theta(), &th[..]);
        assert_eq!(est.p(), p);
        assert_eq!(est.n_skipped(), 2);
        // huge but finite data: must not corrupt θ
        est.update(1e300, 1e300);
        assert!(est.theta().iter().all(|x| x.is_finite()));
    }

    #[test]
    fn wind_up_bound_holds() {
        let p0 = DMatrix::identity(4, 4);
        let mut est = Estimator::new(2, 2, 0, Method::Rls, Form::Shift, 0.9, &p0, &[0.0; 4]).unwrap();
        est.set_max_trace(1e3).unwrap();
        // no excitation at all: without the bound P would grow like 0.9^-t
        for _ in 0..10_000 {
            est.update(0.0, 0.0);
        }
        let tr = est.p().trace();
        assert!(tr <= 1e3 * (1.0 + 1e-12) && tr > 500.0, "{tr}");
    }

    #[test]
    fn rpem_projection_keeps_c_stable() {
        let p0 = DMatrix::identity(3, 3) * 1e4;
        let mut est = Estimator::new(1, 1, 1, Method::Rpem, Form::Shift, 1.0, &p0, &[0.0; 3]).unwrap();
        let mut seed = 3u64;
        for _ in 0..200 {
            // wild data
            est.update(100.0 * lcg(&mut seed), lcg(&mut seed));
            assert!(est.theta()[2].abs() < C_STABILITY_RADIUS);
        }
    }

    /// The fixed-order kernels and the general path run the same recursion: forcing the
    /// general path must give bit-identical θ and P for every kernel, method and form,
    /// with the trace bound active part of the time.
    #[test]
    fn fixed_kernels_match_general_path() {
        let mut n_fixed = 0;
        for (na, nb, nc) in [(1, 1, 0), (1, 1, 1), (1, 1, 2), (2, 2, 0), (2, 2, 1), (2, 2, 2), (3, 3, 0), (3, 3, 1), (3, 3, 2), (4, 4, 0)] {
            let d = na + nb + nc;
            for method in [Method::Rls, Method::Rplr, Method::Rpem] {
                if method == Method::Rls && nc > 0 {
                    continue;
                }
                for form in [Form::Shift, Form::Delta { ts: 0.2 }] {
                    let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 10.0 } else { 0.1 });
                    let mut fast = Estimator::new(na, nb, nc, method, form, 0.97, &p0, &vec![0.0; d]).unwrap();
                    assert_ne!(fast.kernel, Kernel::General);
                    n_fixed += 1;
                    fast.set_max_trace(50.0).unwrap();
                    let mut gen = fast.clone();
                    gen.kernel = Kernel::General;
                    let mut seed = 11u64;
                    let (mut y1, mut u1) = (0.0, 0.0);
                    for t in 0..3000 {
                        // excitation switched off for a stretch so that the bound acts
                        let u = if (t / 500) % 2 == 0 { lcg(&mut seed) } else { 0.0 };
                        let y = 0.8 * y1 + u1 + 0.05 * lcg(&mut seed);
                        let (ea, eb) = (fast.update(y, u1), gen.update(y, u1));
                        assert_eq!(ea.to_bits(), eb.to_bits());
                        y1 = y;
                        u1 = u;
                    }
                    assert_eq!(fast.theta(), gen.theta(), "{na} {nb} {nc} {method:?} {form:?}");
                    assert_eq!(fast.d_factor(), gen.d_factor());
                    assert_eq!(fast.p(), gen.p());
                    assert_eq!(fast.n_projected(), gen.n_projected());
                }
            }
        }
        assert_eq!(n_fixed, 48);
    }

    #[test]
    fn bad_arguments() {
        let p = DMatrix::identity(4, 4);
        let th = [0.0; 4];
        let e = |r: Result<Estimator>| r.unwrap_err();
        assert!(matches!(e(Estimator::new(0, 4, 0, Method::Rls, Form::Shift, 1.0, &p, &th)), Error::InvalidValue(_)));
        assert!(matches!(e(Estimator::new(2, 2, 0, Method::Rls, Form::Shift, 1.5, &p, &th)), Error::InvalidValue(_)));
        assert!(matches!(e(Estimator::new(2, 2, 0, Method::Rls, Form::Shift, 0.0, &p, &th)), Error::InvalidValue(_)));
        assert!(matches!(
            e(Estimator::new(2, 2, 0, Method::Rls, Form::Delta { ts: -1.0 }, 1.0, &p, &th)),
            Error::InvalidValue(_)
        ));
        assert!(matches!(e(Estimator::new(2, 1, 0, Method::Rls, Form::Shift, 1.0, &p, &th)), Error::Shape(_)));
        let mut q = p.clone();
        q[(0, 0)] = -1.0;
        assert!(matches!(e(Estimator::new(2, 2, 0, Method::Rls, Form::Shift, 1.0, &q, &th)), Error::InvalidValue(_)));
        assert!(matches!(e(Estimator::new(2, 1, 1, Method::Rls, Form::Shift, 1.0, &p, &th)), Error::InvalidValue(_)));
    }
}
