//! On-line estimation of the ARX / ARMAX model (37) for `p ≥ 1` channels: RLS, RPLR
//! (extended least squares) and RPEM, each in the shift form and in the delta form (42),
//! with a common regressor and one U-D covariance for all channels.
//!
//! # Model and parameter order
//!
//! Shift form, eq. (37), one channel:
//! `y[t] + a1 y[t-1] + … + a_na y[t-na] = b1 u[t-1] + … + b_nb u[t-nb] + e[t] + c1 e[t-1] + … + c_nc e[t-nc]`,
//! regression `y[t] = φ[t]ᵀθ + ε[t]` with
//! `φ[t] = [-y[t-1] … -y[t-na], u[t-1] … u[t-nb], ε̄[t-1] … ε̄[t-nc]]` and
//! `θ = [a1 … a_na, b1 … b_nb, c1 … c_nc]`.
//!
//! `p` channels (`docs/mimo.md`): the coefficients are `p × p` matrices and the
//! regression is `y[t] = Θᵀ φ[t] + ε[t]`, one regressor for all outputs,
//! `φ[t] = [-y[t-1]ᵀ … -y[t-na]ᵀ, u[t-1]ᵀ … u[t-nb]ᵀ, ε̄[t-1]ᵀ … ε̄[t-nc]ᵀ]ᵀ`
//! (`d = p (na + nb + nc)` entries, lag-major: the block of lag `k` holds the `p`
//! channels) and `Θᵀ = [A1 … A_na | B1 … B_nb | C1 … C_nc]` (`p × d`). Column `i` of
//! `Θ` (`d` numbers) holds row `i` of every coefficient matrix; [`Estimator::theta`]
//! returns `Θ` column after column (`theta[i d + k] = Θ[k, i]`). For `p = 1` this is the
//! single-channel regression above, in the same order.
//!
//! Delta form, eq. (42) generalised to any orders, channel by channel: with
//! `δ = (q-1)/Ts` and each polynomial referred to its own order,
//! `δ^na y[t-na] + Σ_k α_k δ^(na-k) y[t-na] = Σ_k β_k δ^(nb-k) u[t-nb] + ε_δ[t] + Σ_k γ_k δ^(nc-k) ε̄_δ[t-nc]`,
//! i.e. regressand `z[t] = δ^na y[t-na]` and
//! `φ_δ[t] = [-δ^(na-1) y[t-na] … -y[t-na], δ^(nb-1) u[t-nb] … u[t-nb], δ^(nc-1) ε̄_δ[t-nc] … ε̄_δ[t-nc]]`,
//! `θ_δ = [α1 … α_na, β1 … β_nb, γ1 … γ_nc]`.  Every entry uses data before `t`
//! only. The relation to the shift parameters (see [`crate::poly::shift_to_delta`]; entry by
//! entry for matrices, [`crate::mimo::model::delta_to_shift`]):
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
//! shift one: with `θ_δ0 = shift_to_delta(θ0)` and `P_δ0 = Ts^(2 na) J P0 Jᵀ`
//! (`J` the Jacobian of that map) the two recursions give the same estimates
//! through the mapping, for all three methods.
//!
//! # Offset term
//!
//! With [`Orders::offset`] the regressor ends in a constant `1` (in `φ` and in `φ_δ`):
//! the model `A(q⁻¹) y = B(q⁻¹) u + d + C(q⁻¹) e` with `d` (one constant per channel)
//! the last entry of each column of `Θ` (a constant load or output disturbance,
//! `docs/tracking.md`). In the delta form the same regressor carries `d_δ = Ts^-na d`,
//! since the regressand is `Ts^-na A(q⁻¹) y[t]`. The offset runs the general path (no
//! compiled kernel).
//!
//! # Covariance update: Bierman U-D with a trace bound
//!
//! With a common regressor the least-squares normal equations of the `p` outputs share
//! one matrix, so one covariance `P` (`d × d`) serves them all: O(d²) for the factor
//! update plus O(d p) for the parameters, instead of `p` times O(d²).
//! `P = U D Uᵀ` (`U` unit upper triangular, `D > 0` diagonal) is updated by Bierman's
//! algorithm, so `P` is symmetric by construction and `D` stays positive (each new `D_j`
//! is the old one times a ratio of positive numbers `α_{j-1}/α_j`). Forgetting divides
//! `D` by `λ_eff` before the measurement update; `λ_eff = min(1, max(λ, tr P / max_trace))`,
//! so `tr P ≤ max_trace` is never exceeded by forgetting (no covariance wind-up when the
//! input stops exciting). Default `max_trace = 1e4 · tr P0`. Without the bound active
//! the recursion is the textbook one,
//! `K = Pψ/(λ + ψᵀPψ)`, `Θ[:, i] += K ε_i`, `P = (P - K ψᵀ P)/λ`.
//!
//! With variable forgetting ([`Estimator::set_variable_forgetting`], Fortescue,
//! Kershenbaum and Ydstie, Automatica 17, 1981) `λ` is replaced at each sample by
//! `λ(t) = max(λ, 1 − ‖ε‖²/(p Σ0 (1 + ψᵀPψ)))` before the bound: the information
//! discarded per sample is what the prediction error brings in, so that a quiet stretch
//! (small `ε`, poor excitation) forgets nothing and `P` does not wind up, while a change of
//! the plant (large `ε`) forgets at once. `ψᵀPψ = Σ_j f_j² D_j` with `f = Uᵀψ`, the first
//! pass of the U-D update.
//!
//! With directional forgetting ([`Estimator::set_directional_forgetting`], Kulhavý,
//! Automatica 23, 1987) `λ` applies along the regressor only: before the update,
//! `P⁻¹ ← P⁻¹ − (1−λ) ψψᵀ/(ψᵀPψ)`, i.e. `P ← P + c (Pψ)(Pψ)ᵀ` with
//! `c = (1−λ)/(λ ψᵀPψ)` (cut so that `tr P ≤ max_trace`), an Agee–Turner rank-one update
//! of the factors in which every `D_j` grows; then Bierman's update with `λ_eff = 1`.
//! Directions the data do not renew keep their information, so `P` does not wind up
//! under excitation in few directions; a regressor that fades to zero still winds it up
//! along its own direction, up to the trace bound (what is forgotten does not shrink with
//! `ψ`, what the sample brings does).
//!
//! With covariance resetting ([`Estimator::set_covariance_reset`], Goodwin and Sin, 1984)
//! the factors are set back to those of `P0` after an update that leaves `tr P` below the
//! threshold ([`Estimator::n_resets`] counts it). Variable and directional forgetting and
//! resetting run on the general path (`docs/time_varying.md`).
//!
//! # Methods
//!
//! - RLS: `ψ = φ`, `nc = 0`.
//! - RPLR: `ψ = φ` with posterior residuals `ε̄[t] = z[t] - Θ̂[t]ᵀφ[t]` in the regressor.
//! - RPEM: `ψ = φ / Ĉ(q⁻¹)` (`Ĉ` from `Θ̂[t-1]`, shift coefficients also in the delta
//!   form), posterior residuals in φ as for RPLR. For one channel
//!   `ψ[t] = φ[t] - ĉ1 ψ[t-1] - … - ĉ_nc ψ[t-nc]`. With a full matrix `C` the exact
//!   Gauss–Newton direction does not have the common-regressor structure (its Hessian is
//!   not `I ⊗ P⁻¹`), so every `p`-block `φ_b` of the regressor (one lag of one signal) is
//!   filtered by the matrix filter, `ψ_b[t] = φ_b[t] - Ĉ1 ψ_b[t-1] - … - Ĉ_nc ψ_b[t-nc]`
//!   — exact when `Ĉ(q) = c(q) I` and for `p = 1`. After the step, if
//!   `det(z^nc I + Ĉ1 z^(nc-1) + … + Ĉ_nc)` has a zero outside `|z| < C_STABILITY_RADIUS`
//!   (Schur–Cohn for one channel, the eigenvalues of the block companion matrix
//!   otherwise) the step is halved (up to `MAX_HALVINGS` times); when no halving keeps
//!   `Ĉ` stable, the other parameters take the full step and `Ĉ` keeps its value (P
//!   keeps its update). Each such event is counted in [`Estimator::n_projected`].
//!   Dropping the whole step instead would freeze `Â`, `B̂` exactly when the data are
//!   most informative: in a loop that a wrong early estimate has made unstable, the
//!   exploding output gives a `Ĉ` step outside the region at every sample. The offset
//!   term with RPEM is for one channel only.
//!
//! # Cost
//!
//! The recursion is written once (`recursion.rs`), over an [`Orders`] value that is a
//! compile-time constant for the orders of the adaptive loop (one channel: `(n, n, nc)`
//! for `n ≤ 3, nc ≤ 2`, and `(4, 4, 0)`; two channels: `n ≤ 3` ARX and `(2, 2, 1)`;
//! three channels: `(2, 2, 0)`; one kernel each, selected at construction) and
//! run-time otherwise; the constant case unrolls every loop and keeps the per-sample
//! scratch in registers. Storage: `U` packed by columns; the past data as one buffer in
//! regressor order, rewritten once per sample; the delta form's difference tables built
//! one sample at a time. `tr P` is updated in O(d) from the gain (`tr P̄ - |P̄ψ|²/α`,
//! resynchronised from the factors every 256 samples), and `1/λ_eff` needs no division
//! while the bound is inactive. All of this performs the same floating-point operations
//! in the same order as the plain loops, so the results do not depend on the path
//! taken. An update does not allocate. Timings: `BENCHMARKS.md`, "Estimators".
//!
//! # Non-finite data
//!
//! An update with a non-finite `y` or `u_prev` returns NaN and leaves the estimator
//! exactly as it was (Θ, P, data history: the sample is dropped as if it never came);
//! the same happens to finite data above [`Estimator::data_limit`] (about `1e150` in
//! shift form: data whose squares in a later covariance update would leave float64,
//! which would otherwise stay in the data history and make every later update
//! overflow), and to a step that overflows all the same. Each such sample is counted in
//! [`Estimator::n_skipped`], the finite ones also in [`Estimator::n_overflowed`];
//! [`estimate_record`] turns any overflow into an error, so a batch estimate is never
//! silently the initial one.

use nalgebra::DMatrix;

use crate::mimo::model::SpectrumWorkspace;
use crate::poly::delta_to_shift;
use crate::{Error, Result};

mod record;
mod recursion;
pub(crate) mod state;
#[cfg(test)]
mod tests;
mod ud;

pub use record::estimate_record;
use recursion::{Kernel, Work};
pub(crate) use recursion::diffs_strided;
pub(crate) use ud::{dot, trace_ud, ud_factors, ud_gain, Real};
use ud::{packed_len, ud_factor, ud_matrix};

/// Default `max_trace` is this factor times `tr P0`.
pub const DEFAULT_MAX_TRACE_FACTOR: f64 = 1e4;
/// RPEM keeps the zeros of `Ĉ(z)` inside this radius.
pub const C_STABILITY_RADIUS: f64 = 0.99;
/// RPEM halves an offending step at most this many times before it keeps `Ĉ` and takes
/// the full step for the other parameters.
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

    /// The name the API uses for this method (one of [`Method::NAMES`]).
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
    Delta {
        /// The sampling period `Ts > 0`.
        ts: f64,
    },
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

/// The information constant of variable forgetting: `0` (off), or `> 0` with a
/// forgetting factor (its lower bound) below 1 (`NonFinite` for NaN/infinity).
pub fn check_variable_forgetting(info: f64, forgetting: f64) -> Result<()> {
    if !info.is_finite() {
        return Err(Error::NonFinite(format!("variable_forgetting must be finite, got {info}")));
    }
    if info < 0.0 {
        return Err(Error::InvalidValue(format!("variable_forgetting must be >= 0 (0: constant forgetting), got {info}")));
    }
    if info > 0.0 && forgetting >= 1.0 {
        return Err(Error::InvalidValue(
            "variable_forgetting needs a forgetting factor below 1: it is the lower bound of the variable factor".into(),
        ));
    }
    Ok(())
}

const BOTH_SCHEMES: &str = "variable_forgetting and directional_forgetting are two forgetting schemes; choose one";

/// Directional forgetting needs a factor `λ < 1` and excludes variable forgetting.
pub fn check_directional_forgetting(on: bool, forgetting: f64, info: f64) -> Result<()> {
    if on && forgetting >= 1.0 {
        return Err(Error::InvalidValue(
            "directional_forgetting needs a forgetting factor below 1: it is the factor applied along the regressor".into(),
        ));
    }
    if on && info > 0.0 {
        return Err(Error::InvalidValue(BOTH_SCHEMES.into()));
    }
    Ok(())
}

/// The trace below which covariance resetting restores `P0`: `0` (off) or in
/// `(0, tr P0)` (`NonFinite` for NaN/infinity).
pub fn check_covariance_reset(below: f64, trace0: f64) -> Result<()> {
    if !below.is_finite() {
        return Err(Error::NonFinite(format!("covariance_reset must be finite, got {below}")));
    }
    if below < 0.0 {
        return Err(Error::InvalidValue(format!("covariance_reset must be >= 0 (0: off), got {below}")));
    }
    if below > 0.0 && !(below < trace0) {
        return Err(Error::InvalidValue(format!(
            "covariance_reset must be below tr P0 = {trace0} (P would be reset at every sample), got {below}"
        )));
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

/// The largest covariance an estimator allocates: `2²⁷` entries of its packed factor
/// (1 GiB), as the Python layer's bound on one dense model operation.
pub const MAX_PACKED_ENTRIES: usize = 1 << 27;

/// The checks of the model structure: channels, orders, method, the size of the
/// covariance (refused before anything of that size is allocated); returns `d`.
fn check_orders_of(o: Orders, method: Method) -> Result<usize> {
    crate::mimo::model::check_channels(o.p)?;
    check_orders(o.na, o.nb, o.nc, method)?;
    if o.offset && o.p > 1 && method == Method::Rpem {
        return Err(Error::InvalidValue(
            "the offset term with method 'rpem' is available for one channel only; use 'rplr' for p > 1".into(),
        ));
    }
    let d = o.d();
    if packed_len(d) > MAX_PACKED_ENTRIES {
        return Err(Error::InvalidValue(format!(
            "p (na + nb + nc) = {d} parameters per channel need a {d}x{d} covariance ({:.3} GiB), beyond the {MAX_PACKED_ENTRIES} \
             entries (1 GiB) this estimator allocates",
            packed_len(d) as f64 * 8.0 / (1u64 << 30) as f64
        )));
    }
    Ok(d)
}

/// The checks of everything but `P0`; returns `d`.
fn check_common(o: Orders, method: Method, form: Form, forgetting: f64, theta0: &[f64]) -> Result<usize> {
    let d = check_orders_of(o, method)?;
    check_forgetting(forgetting)?;
    if let Form::Delta { ts } = form {
        check_ts(ts)?;
        check_delta_scale(ts, o.na, o.nb, o.nc)?;
    }
    if theta0.len() != o.n_params() {
        return Err(Error::Shape(if o.p == 1 {
            format!("theta0 must have length {d}, got {}", theta0.len())
        } else {
            format!("theta0 must have {d}×{} = {} entries, got {}", o.p, o.n_params(), theta0.len())
        }));
    }
    if theta0.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite("theta0 contains NaN or infinity".into()));
    }
    Ok(d)
}

/// The initial covariance: `p0 I`, or a full symmetric positive definite matrix.
#[derive(Debug, Clone, Copy)]
pub enum Prior<'a> {
    /// `P0 = v I` with this `v > 0`.
    Scaled(f64),
    /// `P0` given in full (`d × d`, symmetric positive definite).
    Matrix(&'a DMatrix<f64>),
}

impl Prior<'_> {
    /// The U-D factors (packed `U`, `D`) and `tr P0` of the prior for `d` parameters, for
    /// any number of channels. A matrix is checked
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
/// `nc × nc`: column `k` is the shift `c` of the unit `γ_k`), empty in shift form;
/// applied entry by entry to a matrix polynomial.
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


/// The data limit of an estimator with `d` parameters, `tr P` at most `trace_bound` and a
/// regressor of differences up to order `k` divided by `Ts` (`inv_ts = 1/Ts`; `k = 0` in
/// shift form): `sqrt(f64::MAX / (d · trace_bound)) / max(1, 2/Ts)ᵏ`
/// ([`Estimator::data_limit`]).
pub(crate) fn data_limit(d: usize, trace_bound: f64, inv_ts: f64, k: usize) -> f64 {
    let gain = (2.0 * inv_ts).max(1.0).powi(k as i32);
    (f64::MAX / (d.max(1) as f64 * trace_bound)).sqrt() / gain
}


/// The structure of the model an estimator fits: `p` channels (outputs = inputs),
/// the orders `na`, `nb`, `nc` of `A`, `B`, `C`, and the offset term.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Orders {
    /// The number of channels `p` (outputs = inputs).
    pub p: usize,
    /// The order of `A`.
    pub na: usize,
    /// The order of `B`.
    pub nb: usize,
    /// The order of the noise polynomial `C` (0: ARX).
    pub nc: usize,
    /// A constant `d` per channel in the model (module docs, "Offset term").
    pub offset: bool,
}

impl Orders {
    /// One channel, no offset term.
    pub fn siso(na: usize, nb: usize, nc: usize) -> Self {
        Orders { p: 1, na, nb, nc, offset: false }
    }

    /// `p` channels, no offset term.
    pub fn channels(p: usize, na: usize, nb: usize, nc: usize) -> Self {
        Orders { p, na, nb, nc, offset: false }
    }

    /// The same with the offset term on or off.
    pub fn with_offset(self, offset: bool) -> Self {
        Orders { offset, ..self }
    }

    /// Entries of the data part of the regressor (`y`, `u`, `ε̄`), `p (na + nb + nc)`.
    #[inline(always)]
    pub fn data(self) -> usize {
        self.p * (self.na + self.nb + self.nc)
    }

    /// Regressor length `d` (the data part, and the offset's constant).
    #[inline(always)]
    pub fn d(self) -> usize {
        self.data() + usize::from(self.offset)
    }

    /// Number of estimated parameters, `d p`.
    #[inline(always)]
    pub fn n_params(self) -> usize {
        self.d() * self.p
    }
}

/// An on-line estimator for `p ≥ 1` channels. Owns its past-data buffers and a
/// preallocated workspace; an update does not allocate.
///
/// ```
/// use lqgltr::estimate::{Estimator, Form, Method, Orders};
/// use lqgltr::rng::Rng;
/// use nalgebra::DMatrix;
///
/// // y[t] - 0.8 y[t-1] = 0.5 u[t-1] + e[t], a 1st-order ARX model by RLS: θ = (a1, b1)
/// let orders = Orders::siso(1, 1, 0);
/// let p0 = DMatrix::identity(2, 2) * 100.0;
/// let mut est = Estimator::new(orders, Method::Rls, Form::Shift, 1.0, &p0, &[0.0, 0.0])?;
/// let (mut rng, mut y, mut u) = (Rng::new(1), 0.0, 0.0);
/// for _ in 0..2000 {
///     y = 0.8 * y + 0.5 * u + 0.1 * rng.normal(); // y[t], from u[t-1]
///     est.update(y, u);                            // the regressor of data before t
///     u = rng.normal();                            // u[t], a white probing input
/// }
/// let theta = est.theta();
/// assert!((theta[0] + 0.8).abs() < 0.02 && (theta[1] - 0.5).abs() < 0.02, "{theta:?}");
/// # Ok::<(), lqgltr::Error>(())
/// ```
#[derive(Debug, Clone)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Estimator {
    orders: Orders,
    /// regressor length (the stride of `Θ`'s columns)
    d: usize,
    method: Method,
    form: Form,
    inv_ts: f64,
    lambda: f64,
    /// `Σ0` of variable forgetting (0: the constant `λ`)
    info: f64,
    /// directional forgetting: `λ` along the regressor only
    directional: bool,
    /// covariance resetting: `P ← P0` when `tr P` falls below this (0: off)
    reset_below: f64,
    max_trace: f64,
    trace: f64,
    /// `1/λ`
    inv_lambda: f64,
    /// below this `tr P` the bound is surely inactive, `λ_eff = λ`
    trace_thr: f64,
    /// largest `|y_i|`, `|u_i|` a sample may carry ([`Self::data_limit`])
    data_limit: f64,
    /// `Θ`, `d × p`, column after column
    theta: Vec<f64>,
    theta_old: Vec<f64>,
    /// strict upper part of the unit upper triangular factor, packed by columns:
    /// `u[j(j-1)/2 + i] = U_ij`, `i < j`
    u: Vec<f64>,
    dg: Vec<f64>,
    /// the U-D factors of `P0` and `tr P0`, what covariance resetting restores
    u0: Vec<f64>,
    dg0: Vec<f64>,
    trace0: f64,
    /// The past data as the shift regressor of the coming sample, in blocks of `p`,
    /// `[-y[t-1] … -y[t-na], ·, u[t-2] … u[t-nb], ε̄[t-1] … ε̄[t-nc], 1]` (ε̄ in form
    /// units, the 1 with the offset term); the slot `·` takes `u[t-1]`, which comes with
    /// the call. One buffer, rewritten once per sample.
    hist: Vec<f64>,
    /// ψ[t-1], …, ψ[t-nc], each of length d (RPEM)
    psih: Vec<f64>,
    /// shift-form `Ĉ1 … Ĉ_nc` of the current Θ (row-major `p × p` each)
    c_shift: Vec<f64>,
    /// delta form: γ → c map of one entry, column-major nc × nc
    gc: Vec<f64>,
    /// workspaces of the stability test of `det Ĉ`: Schur–Cohn (one channel), block
    /// companion and spectrum (several)
    wc: Vec<f64>,
    comp: Vec<f64>,
    spec: SpectrumWorkspace,
    /// per-sample scratch of the general path (the kernels use the stack)
    work: Work,
    kernel: Kernel,
    n_since_trace: u32,
    skipped: u64,
    /// of `skipped`: samples with finite data whose update overflowed
    overflowed: u64,
    projected: u64,
    resets: u64,
}

impl Estimator {
    /// Create an estimator for the model structure `orders`. `p0` is the `d × d` initial
    /// covariance (symmetric positive definite), `theta0` the `d p` initial parameters
    /// (`Θ` column after column), in the form's parametrisation. Errors: `InvalidValue`
    /// for `p` outside `1 … MAX_CHANNELS`, zero `na`/`nb`, an order above
    /// [`MAX_ORDER`], a covariance above [`MAX_PACKED_ENTRIES`], `nc > 0` with RLS,
    /// `forgetting ∉ (0, 1]`, `ts ≤ 0`, `p0` not positive definite or, for RPEM, an
    /// initial `Ĉ` with zeros outside [`C_STABILITY_RADIUS`]; `Shape` for sizes;
    /// `NonFinite` for NaN/inf.
    pub fn new(orders: Orders, method: Method, form: Form, forgetting: f64, p0: &DMatrix<f64>, theta0: &[f64]) -> Result<Self> {
        check_common(orders, method, form, forgetting, theta0)?;
        let (u, dg, trace0) = Prior::Matrix(p0).factors(orders.d())?;
        Self::assemble(orders, method, form, forgetting, u, dg, trace0, theta0)
    }

    /// [`Estimator::new`] with the initial covariance given as a [`Prior`] and the
    /// initial estimate defaulting to zeros: the structure is checked before anything of
    /// size `d` is allocated; a scaled prior needs `p0 > 0`, finite.
    pub fn with_prior(
        orders: Orders,
        method: Method,
        form: Form,
        forgetting: f64,
        p0: Prior<'_>,
        theta0: Option<&[f64]>,
    ) -> Result<Self> {
        check_orders_of(orders, method)?;
        let zeros;
        let theta0 = match theta0 {
            Some(t) => t,
            None => {
                zeros = vec![0.0; orders.n_params()];
                &zeros
            }
        };
        match p0 {
            Prior::Matrix(p) => Estimator::new(orders, method, form, forgetting, p, theta0),
            Prior::Scaled(_) => {
                let (u, dg, trace0) = p0.factors(orders.d())?; // the scale checked first, as before the orders
                check_common(orders, method, form, forgetting, theta0)?;
                Self::assemble(orders, method, form, forgetting, u, dg, trace0, theta0)
            }
        }
    }

    /// The estimator from a validated structure, the U-D factors of `P0` and `tr P0`.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        orders: Orders,
        method: Method,
        form: Form,
        forgetting: f64,
        u: Vec<f64>,
        dg: Vec<f64>,
        trace0: f64,
        theta0: &[f64],
    ) -> Result<Self> {
        let (p, nc, d) = (orders.p, orders.nc, orders.d());
        let inv_ts = match form {
            Form::Shift => 1.0,
            Form::Delta { ts } => 1.0 / ts,
        };
        let mut hist = vec![0.0; d];
        if orders.offset {
            hist[d - 1] = 1.0; // the constant regressor of the offset term
        }
        // the block companion test of det Ĉ, for several channels only
        let kc = if p > 1 { p * nc } else { 0 };
        let mut est = Estimator {
            orders,
            d,
            method,
            form,
            inv_ts,
            lambda: forgetting,
            info: 0.0,
            directional: false,
            reset_below: 0.0,
            max_trace: DEFAULT_MAX_TRACE_FACTOR * trace0,
            trace: trace0,
            inv_lambda: 1.0 / forgetting,
            trace_thr: 0.0,
            data_limit: 0.0,
            theta: theta0.to_vec(),
            theta_old: theta0.to_vec(),
            u0: u.clone(),
            dg0: dg.clone(),
            trace0,
            u,
            dg,
            hist,
            psih: vec![0.0; nc * d],
            c_shift: vec![0.0; nc * p * p],
            gc: gamma_to_c_map(nc, form),
            wc: vec![0.0; if p == 1 { nc + 1 } else { 0 }],
            comp: vec![0.0; kc * kc],
            spec: SpectrumWorkspace::new(kc),
            work: Work::new(orders),
            kernel: Kernel::select(orders),
            n_since_trace: 0,
            skipped: 0,
            overflowed: 0,
            projected: 0,
            resets: 0,
        };
        est.refresh_c();
        est.set_trace_thr();
        if method == Method::Rpem && !est.c_stable(orders) {
            return Err(Error::InvalidValue(format!(
                "RPEM needs an initial C with {} zeros inside |z| < {C_STABILITY_RADIUS}",
                if p == 1 { "its" } else { "det C(z)" }
            )));
        }
        Ok(est)
    }

    /// Variable forgetting (Fortescue, Kershenbaum and Ydstie, 1981) with the information
    /// constant `Σ0 = info > 0`: at each sample
    /// `λ(t) = max(λ, 1 − ‖ε‖²/(p Σ0 (1 + ψᵀPψ)))`, with `ε` the prior prediction error and
    /// the constant forgetting factor `λ` of [`Estimator::new`] its lower bound (module
    /// docs); `info = 0` is the constant `λ`. `Σ0 = σ0² N0` keeps the information of about
    /// `N0` samples of noise variance `σ0²`. Errors: `NonFinite`, `InvalidValue` for
    /// `info < 0`, or `info > 0` with `λ = 1` (the bound leaves nothing to vary).
    pub fn set_variable_forgetting(&mut self, info: f64) -> Result<()> {
        check_variable_forgetting(info, self.lambda)?;
        if info > 0.0 && self.directional {
            return Err(Error::InvalidValue(BOTH_SCHEMES.into()));
        }
        self.info = info;
        self.select_kernel();
        Ok(())
    }

    /// Directional forgetting (Kulhavý, 1987): the forgetting factor `λ` of
    /// [`Estimator::new`] applies to the information along the regressor `ψ` only, so
    /// that directions the data do not excite keep their information (module docs).
    /// Errors: `InvalidValue` for `λ = 1` (nothing to forget) or with variable
    /// forgetting on.
    pub fn set_directional_forgetting(&mut self, on: bool) -> Result<()> {
        check_directional_forgetting(on, self.lambda, self.info)?;
        if on && !self.directional {
            self.trace = trace_ud(self.d, &self.u, &self.dg);
        }
        self.directional = on;
        self.select_kernel();
        Ok(())
    }

    /// Whether the forgetting is directional ([`Self::set_directional_forgetting`]).
    pub fn directional_forgetting(&self) -> bool {
        self.directional
    }

    /// Covariance resetting (Goodwin and Sin, 1984, §3.4): after an update that leaves
    /// `tr P < below`, `P` is reset to `P0`, so that the gain does not die away without
    /// forgetting; `0` is off. Each reset is counted in [`Self::n_resets`]. Errors:
    /// `NonFinite`; `InvalidValue` for `below < 0` or `below ≥ tr P0` (a reset at every
    /// sample).
    pub fn set_covariance_reset(&mut self, below: f64) -> Result<()> {
        check_covariance_reset(below, self.trace0)?;
        if below > 0.0 && !(self.reset_below > 0.0) {
            self.trace = trace_ud(self.d, &self.u, &self.dg);
        }
        self.reset_below = below;
        self.select_kernel();
        Ok(())
    }

    /// The trace below which `P` is reset to `P0` (0: off; [`Self::set_covariance_reset`]).
    pub fn covariance_reset(&self) -> f64 {
        self.reset_below
    }

    /// The number of covariance resets so far.
    pub fn n_resets(&self) -> u64 {
        self.resets
    }

    /// Whether an update runs more than the constant factor: variable or directional
    /// forgetting, or covariance resetting (all on the general path).
    #[inline(always)]
    pub(super) fn extended(&self) -> bool {
        self.info > 0.0 || self.directional || self.reset_below > 0.0
    }

    /// The schemes beyond the constant factor run on the general path; the compiled
    /// kernels keep the constant factor's code.
    fn select_kernel(&mut self) {
        self.kernel = if self.extended() { Kernel::General } else { Kernel::select(self.orders) };
    }

    /// The information constant `Σ0` of variable forgetting (0: constant forgetting).
    pub fn variable_forgetting(&self) -> f64 {
        self.info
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
        let o = self.orders;
        let k = match self.form {
            Form::Shift => 0,
            Form::Delta { .. } => o.na.max(o.nb).max(o.nc),
        };
        self.data_limit = data_limit(self.d, self.max_trace.max(self.trace), self.inv_ts, k);
    }

    /// The largest `|y_i[t]|`, `|u_i[t-1]|` an update takes; a sample above it is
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

    /// `Θ̂` in the form's parametrisation: for one channel `θ̂` (`na + nb + nc` values,
    /// the offset last); for `p`, `d × p` column after column (`theta()[i d + k] = Θ[k, i]`).
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// Replace the estimate (injected estimates, tests). `Shape` if the length is wrong,
    /// `NonFinite` for NaN/inf; P and the data history are kept.
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.theta.len() {
            return Err(Error::Shape(format!("theta must have {} entries, got {}", self.theta.len(), theta.len())));
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite("theta contains NaN or infinity".into()));
        }
        self.theta.copy_from_slice(theta);
        self.refresh_c();
        Ok(())
    }

    /// The covariance `P = U D Uᵀ` (`d × d`, reconstructed from the factors; allocates).
    pub fn p(&self) -> DMatrix<f64> {
        ud_matrix(self.d, &self.u, &self.dg)
    }

    /// The diagonal factor `D` of `P = U D Uᵀ` (all entries > 0).
    pub fn d_factor(&self) -> &[f64] {
        &self.dg
    }

    /// `tr P` from the factors.
    pub fn trace_p(&self) -> f64 {
        trace_ud(self.d, &self.u, &self.dg)
    }

    /// The coefficients in the shift form, `(a, b, c)` for one channel and the matrices
    /// `(A1 …, B1 …, C1 …)` (row-major `p × p` each) for `p` (the delta form mapped back,
    /// [`delta_to_shift`], entry by entry for matrices); without the offset.
    pub fn shift_polynomials(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (a, b, c) = self.coefficient_matrices();
        match self.form {
            Form::Shift => (a, b, c),
            Form::Delta { ts } if self.orders.p == 1 => delta_to_shift(&a, &b, &c, ts),
            Form::Delta { ts } => crate::mimo::model::delta_to_shift(&a, &b, &c, self.orders.p, ts),
        }
    }

    /// The coefficient matrices of `Θᵀ = [A1 … | B1 … | C1 …]` in the form's
    /// parametrisation (delta: `α`, `β`, `γ`), row-major `p × p` each (for one channel
    /// the coefficients themselves).
    pub fn coefficient_matrices(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        split_theta(&self.theta, self.orders)
    }

    /// The offset term of each channel (form units; empty without it).
    pub fn offsets(&self) -> Vec<f64> {
        if !self.orders.offset {
            return Vec::new();
        }
        (0..self.orders.p).map(|i| self.theta[(i + 1) * self.d - 1]).collect()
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

    /// RPEM steps that had to be halved, or whose `Ĉ` part was left out, to keep `Ĉ`
    /// stable.
    pub fn n_projected(&self) -> u64 {
        self.projected
    }

    /// The model structure.
    pub fn structure(&self) -> Orders {
        self.orders
    }

    /// `(na, nb, nc)`.
    pub fn orders(&self) -> (usize, usize, usize) {
        (self.orders.na, self.orders.nb, self.orders.nc)
    }

    /// The number of channels `p`.
    pub fn channels(&self) -> usize {
        self.orders.p
    }

    /// Whether the model has the offset term (the last entry of each column of `Θ̂`).
    pub fn has_offset(&self) -> bool {
        self.orders.offset
    }

    /// The recursion it runs.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Its parametrisation: shift (37) or delta (42).
    pub fn form(&self) -> Form {
        self.form
    }

    /// The forgetting factor `λ`.
    pub fn forgetting(&self) -> f64 {
        self.lambda
    }

    /// The bound on `tr P` (module docs, "Covariance update").
    pub fn max_trace(&self) -> f64 {
        self.max_trace
    }
}

/// `Θ` (column after column, regressor length `o.d()`) → the coefficient matrices
/// `(A…, B…, C…)`, row-major `p × p` each.
pub(crate) fn split_theta(theta: &[f64], o: Orders) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (p, d) = (o.p, o.d());
    let pp = p * p;
    let get = |off: usize, k: usize| -> Vec<f64> {
        let mut m = vec![0.0; k * pp];
        for j in 0..k {
            for r in 0..p {
                for c in 0..p {
                    m[j * pp + r * p + c] = theta[r * d + off + j * p + c];
                }
            }
        }
        m
    };
    (get(0, o.na), get(o.na * p, o.nb), get((o.na + o.nb) * p, o.nc))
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


/// The inverse of [`split_theta`] (no offset term).
#[cfg(test)]
pub(crate) fn join_theta(a: &[f64], b: &[f64], c: &[f64], p: usize) -> Vec<f64> {
    let pp = p * p;
    let (na, nb, nc) = (a.len() / pp, b.len() / pp, c.len() / pp);
    let d = p * (na + nb + nc);
    let mut theta = vec![0.0; d * p];
    for (off, m, k) in [(0, a, na), (na * p, b, nb), ((na + nb) * p, c, nc)] {
        for j in 0..k {
            for r in 0..p {
                for cc in 0..p {
                    theta[r * d + off + j * p + cc] = m[j * pp + r * p + cc];
                }
            }
        }
    }
    theta
}
