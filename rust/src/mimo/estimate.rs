//! Multivariable on-line estimation with a common regressor (`docs/mimo.md`).
//!
//! # Model and parameter layout
//!
//! `A(q⁻¹) y[t] = B(q⁻¹) u[t] + C(q⁻¹) e[t]` with `p × p` coefficients is the
//! regression `y[t] = Θᵀ φ[t] + ε[t]`, one regressor for all outputs,
//! `φ[t] = [-y[t-1]ᵀ … -y[t-na]ᵀ, u[t-1]ᵀ … u[t-nb]ᵀ, ε̄[t-1]ᵀ … ε̄[t-nc]ᵀ]ᵀ`
//! (`d = p (na + nb + nc)` entries, lag-major: the block of lag `k` holds the `p`
//! channels) and `Θᵀ = [A1 … A_na | B1 … B_nb | C1 … C_nc]` (`p × d`). Column `i` of
//! `Θ` (`d` numbers) holds row `i` of every coefficient matrix; [`MimoEstimator::theta`]
//! returns `Θ` column after column (`theta[i d + k] = Θ[k, i]`). For `p = 1` this is the
//! SISO regression of [`crate::estimate`] in the same order.
//!
//! The delta form is (42) applied to each channel: regressand `δ^na y[t-na]` (a
//! `p`-vector), regressor blocks `-δ^(na-1) y[t-na] … -y[t-na], δ^(nb-1) u[t-nb] … u[t-nb],
//! δ^(nc-1) ε̄[t-nc] … ε̄[t-nc]`, parameters `Θ_δᵀ = [α1 … | β1 … | γ1 …]`; the map to
//! the shift parameters is the scalar one entry by entry
//! ([`super::model::delta_to_shift`]).
//!
//! # Recursion: one covariance for all outputs
//!
//! With a common regressor the least-squares normal equations of the `p` outputs share
//! one matrix, so one covariance `P` (`d × d`, Bierman U-D factors) serves them all:
//! `K = Pψ/(λ + ψᵀPψ)`, `Θ[:, i] += K ε_i`, `P = (P - Kψᵀ P)/λ` — O(d²) for the factor
//! update plus O(d p) for the parameters, instead of `p` times O(d²). Forgetting and the
//! trace bound `tr P ≤ max_trace` act as in the SISO estimator. The U-D update, the
//! forgetting rule, the delta difference tables and the trace bookkeeping are the SISO
//! estimator's own functions ([`crate::estimate`]), called in the same order, so that for
//! `p = 1` every number is the SISO estimator's bit for bit (tested over random cases,
//! every method and form).
//!
//! # RPLR and RPEM with a matrix `C`
//!
//! RPLR puts the posterior residuals `ε̄[t] = z[t] - Θ[t]ᵀφ[t]` in the regressor, as in
//! SISO. RPEM's gradient is the regressor filtered by `Ĉ⁻¹(q)`; with a full matrix `C` the
//! exact Gauss–Newton direction does not have the common-regressor structure (its
//! Hessian is not `I ⊗ P⁻¹`), so the estimator uses the common-regressor approximation:
//! every `p`-block `φ_b` of the regressor (one lag of one signal) is filtered by the
//! matrix filter, `ψ_b[t] = φ_b[t] - Ĉ1 ψ_b[t-1] - … - Ĉ_nc ψ_b[t-nc]` (`Ĉ` from
//! `Θ̂[t-1]`, shift coefficients also in the delta form). It is exact when
//! `Ĉ(q) = c(q) I` and for `p = 1` (the SISO RPEM). The filter is stable when the zeros
//! of `det(z^nc I + Ĉ1 z^(nc-1) + … + Ĉ_nc)` are inside the unit disc; the projection
//! keeps them inside `|z| < C_STABILITY_RADIUS` (the eigenvalues of the block companion
//! matrix of `Ĉ`, [`super::model::spectrum_inside`]; for `p = 1` the SISO Schur–Cohn
//! test itself): an offending step is halved up to `MAX_HALVINGS` times, then dropped,
//! each event counted in [`MimoEstimator::n_projected`].
//!
//! # Non-finite data
//!
//! A sample with a non-finite `y` or `u_prev`, or with data above
//! [`MimoEstimator::data_limit`], or whose step overflows, is dropped (estimator
//! unchanged) and counted in [`MimoEstimator::n_skipped`].

use nalgebra::DMatrix;

use super::model::{self, block_companion, check_channels, spectrum_inside, Region, SpectrumWorkspace};
use crate::estimate::{
    self, check_orders, diffs, dot, packed_len, trace_ud, ud_update, Form, Method, Prior, C_STABILITY_RADIUS,
    DEFAULT_MAX_TRACE_FACTOR, MAX_HALVINGS,
};
use crate::poly;
use crate::state;
use crate::{Error, Result};

/// Dimensions, passed by value into `#[inline(always)]` code: the kernels of
/// [`MimoEstimator::update`] pass literals (every loop bound a compile-time constant),
/// the general path the run-time values; the recursion is written once and performs the
/// same floating-point operations either way.
#[derive(Clone, Copy, Debug)]
struct Dims {
    p: usize,
    na: usize,
    nb: usize,
    nc: usize,
}

impl Dims {
    #[inline(always)]
    fn d(self) -> usize {
        self.p * (self.na + self.nb + self.nc)
    }
}

/// Per-sample scratch (owned, for the general path).
#[derive(Debug, Clone, Default)]
#[derive(serde::Serialize, serde::Deserialize)]
struct MWork {
    phi: Vec<f64>,
    psi: Vec<f64>,
    f: Vec<f64>,
    kb: Vec<f64>,
    /// α_j and 1/α_j of the Bierman update, 2 (d + 1)
    wa: Vec<f64>,
    /// difference tables of the delta regressor: window and output, 2 (max order + 1)
    wk: Vec<f64>,
    /// z, ε and the steps ε/α, 3 p
    pv: Vec<f64>,
}

/// Per-sample scratch, borrowed from [`MWork`] or from local arrays.
struct WRef<'a> {
    phi: &'a mut [f64],
    psi: &'a mut [f64],
    f: &'a mut [f64],
    kb: &'a mut [f64],
    wa: &'a mut [f64],
    wk: &'a mut [f64],
    pv: &'a mut [f64],
}

/// The (p, na, nb, nc) with a compiled kernel: those of the 2 × 2 loop up to order 3 and
/// the 3 × 3 loop of order 2 (ARX); everything else runs the general path.
macro_rules! mimo_kernels {
    ($($p:literal, $na:literal, $nb:literal, $nc:literal);* $(;)?) => {
        /// The largest covariance this estimator allocates: `2²⁷` entries of its packed factor
/// (1 GiB), as the Python layer's bound on one dense model operation.
pub const MAX_PACKED_ENTRIES: usize = 1 << 27;

/// Refuses a parameter count whose packed `d × d` covariance factor exceeds
/// [`MAX_PACKED_ENTRIES`], before anything of that size is allocated.
fn check_size(d: usize) -> Result<()> {
    if packed_len(d) > MAX_PACKED_ENTRIES {
        return Err(Error::InvalidValue(format!(
            "p (na + nb + nc) = {d} parameters per channel need a {d}x{d} covariance ({:.3} GiB), beyond the {MAX_PACKED_ENTRIES} \
             entries (1 GiB) this estimator allocates",
            packed_len(d) as f64 * 8.0 / (1u64 << 30) as f64
        )));
    }
    Ok(())
}

/// The checks of [`MimoEstimator::new`] but `P0`; returns `d = p (na + nb + nc)`.
#[allow(clippy::too_many_arguments)]
fn check_dims(p: usize, na: usize, nb: usize, nc: usize, method: Method, form: Form, forgetting: f64, theta0: &[f64]) -> Result<usize> {
    check_channels(p)?;
    check_orders(na, nb, nc, method)?;
    estimate::check_forgetting(forgetting)?;
    if let Form::Delta { ts } = form {
        estimate::check_ts(ts)?;
    }
    let d = p * (na + nb + nc);
    check_size(d)?;
    if theta0.len() != d * p {
        return Err(Error::Shape(format!("theta0 must have {d}×{p} = {} entries, got {}", d * p, theta0.len())));
    }
    if theta0.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite("theta0 contains NaN or infinity".into()));
    }
    Ok(d)
}

impl MimoEstimator {
            #[inline(always)]
            fn dispatch(&mut self, y: &[f64], u_prev: &[f64], eps: &mut [f64]) -> bool {
                match (self.p, self.na, self.nb, self.nc) {
                    $(($p, $na, $nb, $nc) => {
                        const D: usize = $p * ($na + $nb + $nc);
                        const K: usize = 1 + if $na + 1 > $nb { if $na + 1 > $nc { $na + 1 } else { $nc } } else if $nb > $nc { $nb } else { $nc };
                        let (mut phi, mut psi, mut f, mut kb) = ([0.0; D], [0.0; D], [0.0; D], [0.0; D]);
                        let (mut wa, mut wk, mut pv) = ([0.0; 2 * (D + 1)], [0.0; 2 * K], [0.0; 3 * $p]);
                        let ws = WRef { phi: &mut phi, psi: &mut psi, f: &mut f, kb: &mut kb, wa: &mut wa, wk: &mut wk, pv: &mut pv };
                        self.step(Dims { p: $p, na: $na, nb: $nb, nc: $nc }, y, u_prev, eps, ws)
                    })*
                    _ => self.step_general(y, u_prev, eps),
                }
            }

            #[cfg(test)]
            fn has_kernel(&self) -> bool {
                matches!((self.p, self.na, self.nb, self.nc), $(($p, $na, $nb, $nc))|*)
            }
        }
    };
}

mimo_kernels!(2, 1, 1, 0; 2, 2, 2, 0; 2, 3, 3, 0; 2, 2, 2, 1; 3, 2, 2, 0);

/// The common-regressor RLS / RPLR / RPEM estimator for `p` outputs.
#[derive(Debug, Clone)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct MimoEstimator {
    p: usize,
    na: usize,
    nb: usize,
    nc: usize,
    d: usize,
    method: Method,
    form: Form,
    inv_ts: f64,
    lambda: f64,
    max_trace: f64,
    trace: f64,
    inv_lambda: f64,
    trace_thr: f64,
    /// largest `|y_i|`, `|u_i|` a sample may carry ([`Self::data_limit`])
    data_limit: f64,
    /// `Θ`, `d × p`, column after column
    theta: Vec<f64>,
    theta_old: Vec<f64>,
    u: Vec<f64>,
    dg: Vec<f64>,
    /// the shift regressor of the coming sample, lag-major blocks of `p` (the `u[t-1]`
    /// block is filled by the call)
    hist: Vec<f64>,
    /// ψ[t-1], …, ψ[t-nc], each of length d (RPEM)
    psih: Vec<f64>,
    /// shift-form `Ĉ1 … Ĉ_nc` (row-major p×p each)
    c_shift: Vec<f64>,
    /// delta form: γ → c map of one entry, column-major nc × nc
    gc: Vec<f64>,
    /// per-sample scratch of the general path (the kernels use the stack)
    work: MWork,
    /// stability test of det Ĉ
    wc: Vec<f64>,
    comp: Vec<f64>,
    spec: SpectrumWorkspace,
    n_since_trace: u32,
    skipped: u64,
    projected: u64,
}

impl MimoEstimator {
    /// An estimator for `p` outputs. `p0` is the `d × d` initial covariance (symmetric
    /// positive definite), `theta0` the `d p` initial parameters (`Θ` column after
    /// column), `d = p (na + nb + nc)`, in the form's parametrisation. Errors as for
    /// [`estimate::Estimator::new`], plus `InvalidValue` for `p` outside
    /// `1 … MAX_CHANNELS`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        p: usize,
        na: usize,
        nb: usize,
        nc: usize,
        method: Method,
        form: Form,
        forgetting: f64,
        p0: &DMatrix<f64>,
        theta0: &[f64],
    ) -> Result<Self> {
        let d = check_dims(p, na, nb, nc, method, form, forgetting, theta0)?;
        let (u, dg, trace0) = Prior::Matrix(p0).factors(d)?;
        Self::assemble(p, na, nb, nc, method, form, forgetting, u, dg, trace0, theta0)
    }

    /// The estimator from validated dimensions, the U-D factors of `P0` and `tr P0`.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        p: usize,
        na: usize,
        nb: usize,
        nc: usize,
        method: Method,
        form: Form,
        forgetting: f64,
        u: Vec<f64>,
        dg: Vec<f64>,
        trace0: f64,
        theta0: &[f64],
    ) -> Result<Self> {
        let d = p * (na + nb + nc);
        let inv_ts = match form {
            Form::Shift => 1.0,
            Form::Delta { ts } => 1.0 / ts,
        };
        let gc = estimate::gamma_to_c_map(nc, form);
        let kmax = (na + 1).max(nb).max(nc);
        let kc = p * nc;
        let mut est = MimoEstimator {
            p,
            na,
            nb,
            nc,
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
            hist: vec![0.0; d],
            psih: vec![0.0; nc * d],
            c_shift: vec![0.0; nc * p * p],
            gc,
            work: MWork {
                phi: vec![0.0; d],
                psi: vec![0.0; d],
                f: vec![0.0; d],
                kb: vec![0.0; d],
                wa: vec![0.0; 2 * (d + 1)],
                wk: vec![0.0; 2 * (kmax + 1)],
                pv: vec![0.0; 3 * p],
            },
            wc: vec![0.0; kc + 1],
            comp: vec![0.0; kc * kc],
            spec: SpectrumWorkspace::new(kc),
            n_since_trace: 0,
            skipped: 0,
            projected: 0,
        };
        est.refresh_c();
        est.set_trace_thr();
        if method == Method::Rpem && nc > 0 && !est.c_stable() {
            return Err(Error::InvalidValue(format!(
                "RPEM needs an initial C with det C(z) zeros inside |z| < {C_STABILITY_RADIUS}"
            )));
        }
        Ok(est)
    }

    /// [`MimoEstimator::new`] with the covariance as a [`Prior`] and `θ0` defaulting to
    /// zeros; the orders are checked before anything of size `d` is allocated.
    #[allow(clippy::too_many_arguments)]
    pub fn with_prior(
        p: usize,
        na: usize,
        nb: usize,
        nc: usize,
        method: Method,
        form: Form,
        forgetting: f64,
        p0: Prior<'_>,
        theta0: Option<&[f64]>,
    ) -> Result<Self> {
        check_channels(p)?;
        check_orders(na, nb, nc, method)?;
        let d = p * (na + nb + nc);
        check_size(d)?;
        let zeros;
        let theta0 = match theta0 {
            Some(t) => t,
            None => {
                zeros = vec![0.0; d * p];
                &zeros
            }
        };
        match p0 {
            Prior::Matrix(m) => MimoEstimator::new(p, na, nb, nc, method, form, forgetting, m, theta0),
            Prior::Scaled(_) => {
                let (u, dg, trace0) = p0.factors(d)?; // the scale checked first, as before the dimensions
                check_dims(p, na, nb, nc, method, form, forgetting, theta0)?;
                Self::assemble(p, na, nb, nc, method, form, forgetting, u, dg, trace0, theta0)
            }
        }
    }

    /// Set `max_trace` (> 0), the bound on `tr P` against wind-up.
    pub fn set_max_trace(&mut self, max_trace: f64) -> Result<()> {
        estimate::check_max_trace(max_trace)?;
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
        self.data_limit = crate::estimate::data_limit(self.d, self.max_trace.max(self.trace), self.inv_ts, k);
    }

    /// The largest `|y_i[t]|`, `|u_i[t-1]|` an [`Self::update`] takes; a sample above it
    /// is dropped like one with non-finite data. The single-channel rule,
    /// [`crate::estimate::Estimator::data_limit`].
    pub fn data_limit(&self) -> f64 {
        self.data_limit
    }

    /// `1/λ_eff`, the SISO estimator's rule.
    #[inline]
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

    /// `Ĉ_j` in shift coefficients from `Θ` (delta: the γ → c map, entry by entry).
    fn refresh_c(&mut self) {
        self.refresh_c_for(Dims { p: self.p, na: self.na, nb: self.nb, nc: self.nc });
    }

    #[inline(always)]
    fn refresh_c_for(&mut self, o: Dims) {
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

    /// Are the zeros of `det Ĉ(z)` inside `|z| < C_STABILITY_RADIUS`?
    fn c_stable(&mut self) -> bool {
        let (p, nc) = (self.p, self.nc);
        if nc == 0 {
            return true;
        }
        if p == 1 {
            return poly::schur_stable_monic(&self.c_shift[..nc], C_STABILITY_RADIUS, &mut self.wc[..nc + 1]);
        }
        block_companion(&self.c_shift, p, 1.0, 0.0, &mut self.comp);
        spectrum_inside(&self.comp, p * nc, Region::Disc(C_STABILITY_RADIUS), &mut self.spec)
    }

    /// φ[t] into `self.phi`, the regressand into `self.z`.
    #[inline(always)]
    fn regressor(&self, o: Dims, y: &[f64], u_prev: &[f64], phi: &mut [f64], z: &mut [f64], wk: &mut [f64]) {
        let (p, na, nb, nc, d) = (o.p, o.na, o.nb, o.nc, o.d());
        let hist = &self.hist[..d];
        match self.form {
            Form::Shift => {
                copy_small(&mut phi[..d], hist);
                copy_small(&mut phi[na * p..na * p + p], &u_prev[..p]);
                copy_small(&mut z[..p], &y[..p]);
            }
            Form::Delta { .. } => {
                let it = self.inv_ts;
                let (w, out) = wk.split_at_mut(wk.len() / 2);
                for l in 0..p {
                    // y: -y[t-na], …, -y[t-1], -y[t]
                    for j in 0..na {
                        w[j] = hist[(na - 1 - j) * p + l];
                    }
                    w[na] = -y[l];
                    z[l] = -diffs(&mut w[..na + 1], it, &mut out[..na]);
                    for k in 0..na {
                        phi[k * p + l] = out[k];
                    }
                    // u: u[t-nb], …, u[t-1]
                    let ou = na * p;
                    for j in 0..nb - 1 {
                        w[j] = hist[ou + (nb - 1 - j) * p + l];
                    }
                    w[nb - 1] = u_prev[l];
                    diffs(&mut w[..nb], it, &mut out[..nb]);
                    for k in 0..nb {
                        phi[ou + k * p + l] = out[k];
                    }
                    if nc > 0 {
                        let oe = (na + nb) * p;
                        for j in 0..nc {
                            w[j] = hist[oe + (nc - 1 - j) * p + l];
                        }
                        diffs(&mut w[..nc], it, &mut out[..nc]);
                        for k in 0..nc {
                            phi[oe + k * p + l] = out[k];
                        }
                    }
                }
            }
        }
    }

    /// Shifts the past data one sample on (the SISO estimator's layout, in blocks).
    #[inline(always)]
    fn push_history(&mut self, o: Dims, y: &[f64], u_prev: &[f64], ebar: &[f64]) {
        let (p, na, nb, nc) = (o.p, o.na, o.nb, o.nc);
        let hist = &mut self.hist[..o.d()];
        // y blocks
        for i in (p..na * p).rev() {
            hist[i] = hist[i - p];
        }
        for (h, v) in hist[..p].iter_mut().zip(&y[..p]) {
            *h = -v;
        }
        // u blocks: slot (u[t-1], filled by the next call) then u[t-1] … u[t-nb+1]
        let ou = na * p;
        for i in (ou + 2 * p..ou + nb * p).rev() {
            hist[i] = hist[i - p];
        }
        if nb > 1 {
            copy_small(&mut hist[ou + p..ou + 2 * p], &u_prev[..p]);
        }
        hist[ou..ou + p].fill(0.0);
        if nc > 0 {
            let oe = (na + nb) * p;
            for i in (oe + p..oe + nc * p).rev() {
                hist[i] = hist[i - p];
            }
            copy_small(&mut hist[oe..oe + p], &ebar[..p]);
        }
    }

    /// One sample: `y = y[t]`, `u_prev = u[t-1]` (length `p` each). Writes the
    /// prediction errors `ε[t] = z[t] - Θ̂[t-1]ᵀφ[t]` (form units) to `eps` and returns
    /// `true`; for non-finite data (or an overflowing step) writes NaN, changes nothing,
    /// counts the sample in [`Self::n_skipped`] and returns `false`. Does not allocate.
    pub fn update(&mut self, y: &[f64], u_prev: &[f64], eps: &mut [f64]) -> bool {
        let p = self.p;
        assert!(y.len() == p && u_prev.len() == p && eps.len() == p, "y, u_prev and eps must have p entries");
        let lim = self.data_limit; // NaN fails the comparison too
        if !(y.iter().all(|v| v.abs() <= lim) && u_prev.iter().all(|v| v.abs() <= lim)) {
            self.skipped += 1;
            eps.fill(f64::NAN);
            return false;
        }
        self.dispatch(y, u_prev, eps)
    }

    /// The general path, out of line.
    #[inline(never)]
    fn step_general(&mut self, y: &[f64], u_prev: &[f64], eps: &mut [f64]) -> bool {
        // taking the Vecs out and back does not allocate
        let mut w = std::mem::take(&mut self.work);
        let ws = WRef { phi: &mut w.phi, psi: &mut w.psi, f: &mut w.f, kb: &mut w.kb, wa: &mut w.wa, wk: &mut w.wk, pv: &mut w.pv };
        let r = self.step(Dims { p: self.p, na: self.na, nb: self.nb, nc: self.nc }, y, u_prev, eps, ws);
        self.work = w;
        r
    }

    #[inline(always)]
    fn step(&mut self, o: Dims, y: &[f64], u_prev: &[f64], eps: &mut [f64], ws: WRef<'_>) -> bool {
        let (p, d, nc) = (o.p, o.d(), o.nc);
        let WRef { phi, psi, f, kb, wa, wk, pv } = ws;
        let (z, rest) = pv.split_at_mut(p);
        let (ep, stp) = rest.split_at_mut(p);
        let stp = &mut stp[..p];
        self.regressor(o, y, u_prev, phi, z, wk);
        for i in 0..p {
            ep[i] = z[i] - dot(&phi[..d], &self.theta[i * d..(i + 1) * d]);
        }
        let rpem = self.method == Method::Rpem && nc > 0;
        if rpem {
            // ψ_b = φ_b - Σ_j Ĉ_j ψ_b[t-j], block by block
            copy_small(&mut psi[..d], &phi[..d]);
            let pp = p * p;
            for (cj, row) in self.c_shift[..nc * pp].chunks_exact(pp).zip(self.psih[..nc * d].chunks_exact(d)) {
                for (pb, hb) in psi[..d].chunks_exact_mut(p).zip(row.chunks_exact(p)) {
                    for (i, pv) in pb.iter_mut().enumerate() {
                        let cr = &cj[i * p..(i + 1) * p];
                        let mut s = cr[0] * hb[0];
                        for (a, b) in cr[1..].iter().zip(&hb[1..]) {
                            s += a * b;
                        }
                        *pv -= s;
                    }
                }
            }
        }
        // the finiteness of every ε (0 ⋅ ε is 0 for finite ε, NaN otherwise)
        let eps_check: f64 = ep[..p].iter().map(|e| e * 0.0).sum::<f64>() + ep[0];
        let inv_lam = self.inv_lam();
        let h: &[f64] = if rpem { &psi[..d] } else { &phi[..d] };
        let Some((alpha, ralpha)) =
            ud_update(d, &mut self.u, &mut self.dg, f, kb, wa, h, inv_lam, eps_check)
        else {
            self.skipped += 1;
            eps.fill(f64::NAN);
            return false;
        };
        if self.lambda < 1.0 {
            self.n_since_trace += 1;
            if self.n_since_trace >= 256 {
                self.n_since_trace = 0;
                self.trace = trace_ud(d, &self.u, &self.dg);
            } else {
                self.trace = self.trace * inv_lam - dot(&kb[..d], &kb[..d]) * ralpha;
            }
        }
        let mut finite = true;
        for i in 0..p {
            let step = ep[i] / alpha;
            stp[i] = step;
            let col = &mut self.theta[i * d..(i + 1) * d];
            let old = &mut self.theta_old[i * d..(i + 1) * d];
            for ((t, o), k) in col.iter_mut().zip(old.iter_mut()).zip(&kb[..d]) {
                *o = *t;
                *t += k * step;
                finite &= t.is_finite();
            }
        }
        if rpem {
            self.refresh_c_for(o);
            if !self.c_stable() {
                self.projected += 1;
                let mut ok = false;
                for _ in 0..MAX_HALVINGS {
                    for s in stp.iter_mut() {
                        *s *= 0.5;
                    }
                    for i in 0..p {
                        let s = stp[i];
                        let col = &mut self.theta[i * d..(i + 1) * d];
                        let old = &self.theta_old[i * d..(i + 1) * d];
                        for ((t, o), k) in col.iter_mut().zip(old).zip(&kb[..d]) {
                            *t = o + k * s;
                        }
                    }
                    self.refresh_c();
                    if self.c_stable() {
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
        if !finite || (rpem && self.theta[..d * p].iter().any(|t| !t.is_finite())) {
            self.theta.copy_from_slice(&self.theta_old);
            self.refresh_c();
            self.skipped += 1;
        }
        // posterior residuals for the ARMAX regressor
        let ebar = stp;
        ebar.fill(0.0);
        if nc > 0 {
            for (i, e) in ebar.iter_mut().enumerate() {
                *e = z[i] - dot(&phi[..d], &self.theta[i * d..(i + 1) * d]);
            }
            if rpem {
                self.psih.copy_within(0..(nc - 1) * d, d);
                copy_small(&mut self.psih[..d], &psi[..d]);
            }
        }
        self.push_history(o, y, u_prev, ebar);
        copy_small(&mut eps[..p], &ep[..p]);
        true
    }

    /// The number of outputs `p`.
    pub fn outputs(&self) -> usize {
        self.p
    }

    /// `Θ` (`d × p`, column after column: `theta()[i d + k] = Θ[k, i]`), in the form's
    /// parametrisation.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// Replace `Θ` (`Shape` for the wrong length, `NonFinite` for NaN/inf); P and the
    /// data history are kept.
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.d * self.p {
            return Err(Error::Shape(format!("theta must have {} entries, got {}", self.d * self.p, theta.len())));
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite("theta contains NaN or infinity".into()));
        }
        self.theta.copy_from_slice(theta);
        self.refresh_c();
        Ok(())
    }

    /// The covariance `P = U D Uᵀ` (`d × d`, reconstructed; allocates).
    pub fn p(&self) -> DMatrix<f64> {
        estimate::ud_matrix(self.d, &self.u, &self.dg)
    }

    /// The diagonal factor `D` of `P = U D Uᵀ`.
    pub fn d_factor(&self) -> &[f64] {
        &self.dg
    }

    /// `tr P` from the factors.
    pub fn trace_p(&self) -> f64 {
        trace_ud(self.d, &self.u, &self.dg)
    }

    /// The shift-form coefficient matrices `(A1 …, B1 …, C1 …)` (row-major `p × p`
    /// each; the delta form mapped back entry by entry).
    pub fn shift_polynomials(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (a, b, c) = self.coefficient_matrices();
        match self.form {
            Form::Shift => (a, b, c),
            Form::Delta { ts } => model::delta_to_shift(&a, &b, &c, self.p, ts),
        }
    }

    /// The coefficient matrices of `Θᵀ = [A1 … | B1 … | C1 …]` in the form's
    /// parametrisation (delta: `α`, `β`, `γ`), row-major `p × p` each.
    pub fn coefficient_matrices(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        split_theta(&self.theta, self.p, self.na, self.nb, self.nc)
    }

    pub fn n_skipped(&self) -> u64 {
        self.skipped
    }

    pub fn n_projected(&self) -> u64 {
        self.projected
    }

    /// `(na, nb, nc)`.
    pub fn orders(&self) -> (usize, usize, usize) {
        (self.na, self.nb, self.nc)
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

    /// What fixes the sizes and the indexing of the recursion.
    fn dims(&self) -> (usize, usize, usize, usize, usize, Method, Form) {
        (self.p, self.na, self.nb, self.nc, self.d, self.method, self.form)
    }

}

impl state::Stateful for MimoEstimator {
    const KIND: state::Kind = state::Kind::MimoEstimator;

    /// Another `p`, orders, method or form (`Ts` included).
    fn misfit(&self, restored: &Self) -> Option<String> {
        (restored.dims() != self.dims())
            .then(|| "it belongs to an estimator of other orders, channels, method or form".into())
    }

    /// `Θ̂`, the U-D factors, the past data, the RPEM gradients, `Ĉ` finite; `D > 0`;
    /// `tr P` a number, `max_trace > 0`, `λ ∈ (0, 1]`.
    fn check_values(&self) -> Result<()> {
        let values: [(&str, &[f64]); 6] = [
            ("estimate", &self.theta),
            ("U factor", &self.u),
            ("D factor", &self.dg),
            ("data history", &self.hist),
            ("gradient history", &self.psih),
            ("noise polynomial", &self.c_shift),
        ];
        for (what, v) in values {
            state::check_finite(&format!("estimator {what}"), v)?;
        }
        crate::estimate::state::check_recursion(&self.dg, self.trace, self.max_trace, self.lambda)
    }
}

/// Element-wise copy of short equal-length slices (no `memcpy` call for a few values).
#[inline(always)]
fn copy_small(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// `Θ` (column after column) → the coefficient matrices `(A…, B…, C…)`, row-major.
pub(crate) fn split_theta(theta: &[f64], p: usize, na: usize, nb: usize, nc: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let d = p * (na + nb + nc);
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
    (get(0, na), get(na * p, nb), get((na + nb) * p, nc))
}

/// The inverse of [`split_theta`].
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

/// Run an estimator over a record (`y`, `u` row-major `N × p`): row `t` of the result
/// is `Θ̂` (`d p` numbers) after sample `t`, `u[t-1]` taken as `u_before` for `t = 0`.
pub fn estimate_record(
    est: &mut MimoEstimator,
    y: &[f64],
    u: &[f64],
    u_before: &[f64],
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<Vec<f64>> {
    let p = est.outputs();
    if y.len() != u.len() || !y.len().is_multiple_of(p) {
        return Err(Error::Shape(format!(
            "y and u must both be N×{p} (got {} and {} numbers)",
            y.len(),
            u.len()
        )));
    }
    if u_before.len() != p {
        return Err(Error::Shape(format!("u_before must have {p} entries, got {}", u_before.len())));
    }
    if y.iter().chain(u).chain(u_before).any(|x| !x.is_finite()) {
        return Err(Error::NonFinite("y or u contains NaN or infinity".into()));
    }
    let n = y.len() / p;
    let dp = est.theta().len();
    let too_big = || Error::InvalidValue(format!("the estimate history ({n} samples × {dp}) does not fit in memory"));
    let len = n.checked_mul(dp).ok_or_else(too_big)?;
    let mut out = Vec::new();
    out.try_reserve_exact(len).map_err(|_| too_big())?;
    out.resize(len, 0.0);
    let mut up = u_before.to_vec();
    let mut eps = vec![0.0; p];
    for (t, row) in out.chunks_exact_mut(dp).enumerate() {
        if t & 0xF_FFFF == 0xF_FFFF {
            check()?;
        }
        est.update(&y[t * p..(t + 1) * p], &up, &mut eps);
        up.copy_from_slice(&u[t * p..(t + 1) * p]);
        row.copy_from_slice(est.theta());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::Estimator;
    use crate::rng::Rng;

    /// For p = 1 the multivariable estimator is the SISO one, bit for bit: every method,
    /// both forms, fixed-kernel and general orders, forgetting with the trace bound
    /// active part of the time, wild data, non-finite samples.
    #[test]
    fn p1_is_the_siso_estimator_bit_for_bit() {
        let mut cases = 0;
        let mut rng = Rng::new(2024);
        for (na, nb, nc) in [(1, 1, 0), (2, 2, 0), (2, 2, 1), (2, 2, 2), (3, 3, 1), (4, 4, 0), (2, 1, 0), (3, 2, 2), (5, 5, 3)] {
            for method in [Method::Rls, Method::Rplr, Method::Rpem] {
                if method == Method::Rls && nc > 0 {
                    continue;
                }
                for form in [Form::Shift, Form::Delta { ts: 0.2 }, Form::Delta { ts: 1.7 }] {
                    for lam in [1.0, 0.97] {
                        let d = na + nb + nc;
                        let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 10.0 + i as f64 } else { 0.1 });
                        let th0: Vec<f64> = (0..d).map(|k| if k >= na + nb { 0.0 } else { 0.05 * (k as f64 - 1.0) }).collect();
                        let mut s = Estimator::new(na, nb, nc, method, form, lam, &p0, &th0).unwrap();
                        let mut m = MimoEstimator::new(1, na, nb, nc, method, form, lam, &p0, &th0).unwrap();
                        s.set_max_trace(60.0).unwrap();
                        m.set_max_trace(60.0).unwrap();
                        let (mut y1, mut u1) = (0.0, 0.0);
                        let mut eps = [0.0];
                        for t in 0..1500 {
                            let u = if (t / 300) % 2 == 0 { rng.normal() } else { 0.0 };
                            let mut y = 0.8 * y1 + u1 + 0.1 * rng.normal();
                            if t == 700 {
                                y = f64::NAN;
                            }
                            if t == 900 {
                                y = 1e200;
                            }
                            let es = s.update(y, u1);
                            m.update(&[y], &[u1], &mut eps);
                            assert_eq!(es.to_bits(), eps[0].to_bits(), "{na} {nb} {nc} {method:?} {form:?} t={t}");
                            if y.is_finite() && y.abs() < 1e10 {
                                y1 = y;
                            }
                            u1 = u;
                        }
                        assert_eq!(s.theta(), m.theta(), "{na} {nb} {nc} {method:?} {form:?} {lam}");
                        assert_eq!(s.d_factor(), m.d_factor());
                        assert_eq!(s.p(), m.p());
                        assert_eq!(s.n_skipped(), m.n_skipped());
                        assert_eq!(s.n_projected(), m.n_projected());
                        assert_eq!(s.shift_polynomials(), m.shift_polynomials());
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 132);
    }

    /// The compiled kernels and the general path run the same recursion: bit-identical
    /// results for every kernel, method and form, with forgetting and the trace bound.
    #[test]
    fn kernels_match_the_general_path() {
        let mut n_kernels = 0;
        for (p, n, nc) in [(2, 1, 0), (2, 2, 0), (2, 3, 0), (2, 2, 1), (3, 2, 0)] {
            for method in [Method::Rls, Method::Rplr, Method::Rpem] {
                if (method == Method::Rls) != (nc == 0) {
                    continue;
                }
                for form in [Form::Shift, Form::Delta { ts: 0.3 }] {
                    let d = p * (2 * n + nc);
                    let p0 = DMatrix::from_fn(d, d, |i, j| if i == j { 20.0 } else { 0.05 });
                    let mut fast = MimoEstimator::new(p, n, n, nc, method, form, 0.98, &p0, &vec![0.0; d * p]).unwrap();
                    assert!(fast.has_kernel());
                    n_kernels += 1;
                    fast.set_max_trace(300.0).unwrap();
                    let mut gen = fast.clone();
                    let mut rng = Rng::new(8);
                    let (mut e1, mut e2) = (vec![0.0; p], vec![0.0; p]);
                    let mut up = vec![0.0; p];
                    let mut yv = vec![0.0; p];
                    for t in 0..1500 {
                        for i in 0..p {
                            yv[i] = 0.7 * yv[i] + 0.3 * up[(i + 1) % p] + up[i] + 0.05 * rng.normal();
                        }
                        fast.update(&yv, &up, &mut e1);
                        gen.step_general(&yv, &up, &mut e2);
                        assert_eq!(e1, e2);
                        for v in up.iter_mut() {
                            *v = if (t / 400) % 2 == 0 { rng.normal() } else { 0.0 };
                        }
                    }
                    assert_eq!(fast.theta(), gen.theta(), "{p} {n} {nc} {method:?} {form:?}");
                    assert_eq!(fast.d_factor(), gen.d_factor());
                    assert_eq!(fast.n_projected(), gen.n_projected());
                }
            }
        }
        assert_eq!(n_kernels, 12);
    }

    /// The common-regressor recursion against the textbook RLS, 2 outputs.
    #[test]
    fn two_outputs_equal_textbook_rls_and_converge() {
        let p = 2;
        let (na, nb) = (1, 1);
        let d = p * (na + nb);
        let lam = 0.995;
        let p0 = DMatrix::identity(d, d) * 50.0;
        let mut est = MimoEstimator::new(p, na, nb, 0, Method::Rls, Form::Shift, lam, &p0, &vec![0.0; d * p]).unwrap();
        // y[t] = -A1 y[t-1] + B1 u[t-1] + e
        let a1 = [-0.7, 0.2, 0.1, -0.5];
        let b1 = [1.0, 0.3, -0.2, 0.8];
        let mut pm = p0.clone();
        let mut th = DMatrix::<f64>::zeros(d, p);
        let mut rng = Rng::new(1);
        let (mut y1, mut u1) = ([0.0; 2], [0.0; 2]);
        let mut eps = [0.0; 2];
        for _ in 0..3000 {
            let u = [rng.normal(), rng.normal()];
            let mut y = [0.0; 2];
            for i in 0..2 {
                y[i] = -(a1[2 * i] * y1[0] + a1[2 * i + 1] * y1[1]) + b1[2 * i] * u1[0] + b1[2 * i + 1] * u1[1] + 0.1 * rng.normal();
            }
            let phi = nalgebra::DVector::from_vec(vec![-y1[0], -y1[1], u1[0], u1[1]]);
            est.update(&y, &u1, &mut eps);
            let pphi = &pm * &phi;
            let den = lam + phi.dot(&pphi);
            let k = &pphi / den;
            for i in 0..p {
                let e = y[i] - phi.dot(&th.column(i));
                let mut c = th.column_mut(i);
                c += &k * e;
            }
            pm = (&pm - &k * pphi.transpose()) / lam;
            pm = (&pm + pm.transpose()) * 0.5;
            y1 = y;
            u1 = u;
        }
        for i in 0..p {
            for k in 0..d {
                assert!((est.theta()[i * d + k] - th[(k, i)]).abs() < 1e-9);
            }
        }
        let (a, b, _) = est.shift_polynomials();
        for j in 0..4 {
            assert!((a[j] - a1[j]).abs() < 0.02, "{a:?}");
            assert!((b[j] - b1[j]).abs() < 0.02, "{b:?}");
        }
        assert!((est.p() - &pm).amax() < 1e-9 * pm.amax());
    }

    #[test]
    fn rpem_keeps_det_c_stable_and_bad_input_is_refused() {
        let p = 2;
        let d = p * 3;
        let p0 = DMatrix::identity(d, d) * 1e4;
        let mut est = MimoEstimator::new(p, 1, 1, 1, Method::Rpem, Form::Shift, 1.0, &p0, &vec![0.0; d * p]).unwrap();
        let mut rng = Rng::new(3);
        let mut eps = [0.0; 2];
        let mut w = SpectrumWorkspace::new(2);
        for _ in 0..300 {
            est.update(&[100.0 * rng.normal(), 50.0 * rng.normal()], &[rng.normal(), rng.normal()], &mut eps);
            let (_, _, c) = est.shift_polynomials();
            let mut comp = [0.0; 4];
            block_companion(&c, 2, 1.0, 0.0, &mut comp);
            assert!(spectrum_inside(&comp, 2, Region::Disc(C_STABILITY_RADIUS + 1e-9), &mut w));
        }
        assert!(est.theta().iter().all(|v| v.is_finite()));
        assert!(!est.update(&[f64::NAN, 0.0], &[0.0, 0.0], &mut eps));
        assert!(eps.iter().all(|e| e.is_nan()));
        let e = |r: Result<MimoEstimator>| r.unwrap_err();
        let q = DMatrix::identity(4, 4);
        assert!(matches!(e(MimoEstimator::new(0, 1, 1, 0, Method::Rls, Form::Shift, 1.0, &q, &[])), Error::InvalidValue(_)));
        assert!(matches!(e(MimoEstimator::new(2, 1, 1, 0, Method::Rls, Form::Shift, 1.0, &q, &[0.0; 4])), Error::Shape(_)));
        assert!(matches!(e(MimoEstimator::new(2, 1, 1, 0, Method::Rls, Form::Shift, 1.0, &q, &[f64::NAN; 8])), Error::NonFinite(_)));
        let (a, b, c) = split_theta(est.theta(), 2, 1, 1, 1);
        assert_eq!(join_theta(&a, &b, &c, 2), est.theta());
    }
}
