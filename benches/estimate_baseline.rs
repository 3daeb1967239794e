//! Frozen copy of `rust/src/estimate.rs` at a6fcb69 (before the fast-path work), kept only
//! so that `benches/estimate.rs` can time old and new in the same run. Not part of the crate.
#![allow(dead_code)]


use nalgebra::DMatrix;

use lqgltr::{Error, Result};

/// Default `max_trace` is this factor times `tr P0`.
pub const DEFAULT_MAX_TRACE_FACTOR: f64 = 1e4;
/// RPEM keeps the zeros of `Ĉ(z)` inside this radius.
pub const C_STABILITY_RADIUS: f64 = 0.99;
/// RPEM halves an offending step at most this many times before dropping it.
pub const MAX_HALVINGS: u32 = 10;

/// The recursion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Recursive least squares (ARX, `nc = 0`).
    Rls,
    /// Recursive pseudo-linear regression / extended least squares (ARMAX).
    Rplr,
    /// Recursive prediction error method, gradient filtered by `1/Ĉ(q⁻¹)` (ARMAX).
    Rpem,
}

/// The parametrisation of the regression.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Form {
    /// Shift operator, θ = (a, b, c) of (37).
    Shift,
    /// Delta operator (42) with sampling period `ts`, θ = (α, β, γ).
    Delta { ts: f64 },
}

/// An on-line estimator. Owns its past-data buffers and a preallocated workspace;
/// [`Estimator::update`] does not allocate.
#[derive(Debug, Clone)]
pub struct Estimator {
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
    theta: Vec<f64>,
    theta_old: Vec<f64>,
    /// unit upper triangular factor, column-major: `u[j*d + i] = U_ij`, `i < j`
    u: Vec<f64>,
    dg: Vec<f64>,
    /// y[t-1], …, y[t-na]
    yh: Vec<f64>,
    /// u[t-2], …, u[t-nb-1] (u[t-1] comes with the call)
    uh: Vec<f64>,
    /// ε̄[t-1], …, ε̄[t-nc] (form units)
    eh: Vec<f64>,
    /// ψ[t-1], …, ψ[t-nc], each of length d (RPEM)
    psih: Vec<f64>,
    /// shift-form ĉ of the current θ (RPEM filter and stability check)
    c_shift: Vec<f64>,
    /// delta form: γ → c map, column-major nc × nc
    gc: Vec<f64>,
    phi: Vec<f64>,
    psi: Vec<f64>,
    f: Vec<f64>,
    kb: Vec<f64>,
    wk: Vec<f64>,
    wc: Vec<f64>,
    /// α_j and 1/α_j of the Bierman update, 2 (d + 1)
    wa: Vec<f64>,
    n_since_trace: u32,
    skipped: u64,
    projected: u64,
}

/// Shift `buf` one place back and put `x` in front. A plain loop: the buffers are a
/// few entries long, where a `memmove` call costs more than the move.
#[inline]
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

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Descending coefficients of `P(c0 + c1 x)` for `P` given by descending coefficients.
fn compose_affine(p: &[f64], c0: f64, c1: f64) -> Vec<f64> {
    // Horner in ascending representation
    let mut r: Vec<f64> = Vec::with_capacity(p.len());
    for &coef in p {
        let m = r.len();
        let mut new = vec![0.0; m + 1];
        for i in 0..m {
            new[i] += c0 * r[i];
            new[i + 1] += c1 * r[i];
        }
        new[0] += coef;
        r = new;
    }
    r.reverse();
    r
}

/// Map shift-form estimates `(a, b, c)` of (37) to the delta parameters `(α, β, γ)`
/// of (42) (see the module docs for the general orders). `ts > 0`.
pub fn shift_to_delta(a: &[f64], b: &[f64], c: &[f64], ts: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = ts.powi(-(a.len() as i32));
    let mut am = Vec::with_capacity(a.len() + 1);
    am.push(1.0);
    am.extend_from_slice(a);
    // eq. (42): A_δ(γ) = Ts^-n A(1 + Ts γ)
    let alpha: Vec<f64> = compose_affine(&am, 1.0, ts)[1..].iter().map(|x| x * s).collect();
    let beta: Vec<f64> = compose_affine(b, 1.0, ts).iter().map(|x| x * s).collect();
    let gamma = compose_affine(c, 1.0, ts);
    (alpha, beta, gamma)
}

/// Inverse of [`shift_to_delta`]: delta parameters `(α, β, γ)` to shift `(a, b, c)`.
pub fn delta_to_shift(alpha: &[f64], beta: &[f64], gamma: &[f64], ts: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = ts.powi(alpha.len() as i32);
    let it = 1.0 / ts;
    let mut am = Vec::with_capacity(alpha.len() + 1);
    am.push(1.0);
    am.extend_from_slice(alpha);
    // q = 1 + Ts γ  ⇔  γ = (q - 1)/Ts
    let a: Vec<f64> = compose_affine(&am, -it, it)[1..].iter().map(|x| x * s).collect();
    let b: Vec<f64> = compose_affine(beta, -it, it).iter().map(|x| x * s).collect();
    let c = compose_affine(gamma, -it, it);
    (a, b, c)
}

/// Is every zero of `z^n + c1 z^(n-1) + … + cn` strictly inside `|z| < r`?
/// Schur–Cohn step-down on `c_i r^-i`; `w` is a workspace of length ≥ n. NaN → false.
fn is_stable(c: &[f64], r: f64, w: &mut [f64]) -> bool {
    let n = c.len();
    let mut s = 1.0;
    for i in 0..n {
        s /= r;
        w[i] = c[i] * s;
    }
    for m in (1..=n).rev() {
        let k = w[m - 1];
        if !(k.abs() < 1.0) {
            return false;
        }
        let den = 1.0 - k * k;
        let (mut lo, mut hi) = (1usize, m - 1);
        while lo < hi {
            let (x, y) = (w[lo - 1], w[hi - 1]);
            w[lo - 1] = (x - k * y) / den;
            w[hi - 1] = (y - k * x) / den;
            lo += 1;
            hi -= 1;
        }
        if lo == hi {
            w[lo - 1] /= 1.0 + k;
        }
    }
    true
}

impl Estimator {
    /// Create an estimator. `p0` is the `d × d` initial covariance (symmetric positive
    /// definite), `theta0` the `d` initial estimates, `d = na + nb + nc`, both in the
    /// form's parametrisation. Errors: `InvalidValue` for zero `na`/`nb`, `nc > 0` with
    /// RLS, `forgetting ∉ (0, 1]`, `ts ≤ 0`, `p0` not positive definite or, for RPEM,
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
        if na == 0 || nb == 0 {
            return Err(Error::InvalidValue(format!("orders na and nb must be at least 1 (got na={na}, nb={nb})")));
        }
        if method == Method::Rls && nc > 0 {
            return Err(Error::InvalidValue(format!(
                "method 'rls' estimates an ARX model: nc must be 0 (got {nc}); use 'rplr' or 'rpem' for ARMAX"
            )));
        }
        if na + nb + nc > 4096 {
            return Err(Error::InvalidValue(format!("na+nb+nc = {} is unreasonably large", na + nb + nc)));
        }
        if !forgetting.is_finite() {
            return Err(Error::NonFinite(format!("forgetting factor is {forgetting}")));
        }
        if !(forgetting > 0.0 && forgetting <= 1.0) {
            return Err(Error::InvalidValue(format!("forgetting factor must be in (0, 1], got {forgetting}")));
        }
        let inv_ts = match form {
            Form::Shift => 1.0,
            Form::Delta { ts } => {
                if !ts.is_finite() {
                    return Err(Error::NonFinite(format!("Ts is {ts}")));
                }
                if ts <= 0.0 {
                    return Err(Error::InvalidValue(format!("Ts must be positive, got {ts}")));
                }
                1.0 / ts
            }
        };
        let d = na + nb + nc;
        if p0.nrows() != d || p0.ncols() != d {
            return Err(Error::Shape(format!("P0 must be {d}x{d}, got {}x{}", p0.nrows(), p0.ncols())));
        }
        if theta0.len() != d {
            return Err(Error::Shape(format!("theta0 must have length {d}, got {}", theta0.len())));
        }
        if p0.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite("P0 contains NaN or infinity".into()));
        }
        if theta0.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite("theta0 contains NaN or infinity".into()));
        }
        let scale = p0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for i in 0..d {
            for j in 0..i {
                if (p0[(i, j)] - p0[(j, i)]).abs() > 1e-10 * scale {
                    return Err(Error::InvalidValue("P0 must be symmetric".into()));
                }
            }
        }
        // U-D factorisation P0 = U D Uᵀ (upper part of P0)
        let mut u = vec![0.0; d * d];
        let mut dg = vec![0.0; d];
        for j in (0..d).rev() {
            let mut dj = p0[(j, j)];
            for k in j + 1..d {
                dj -= dg[k] * u[k * d + j] * u[k * d + j];
            }
            if !(dj > 0.0 && dj.is_finite()) || dj <= 1e-14 * p0[(j, j)].abs() {
                return Err(Error::InvalidValue("P0 must be positive definite".into()));
            }
            dg[j] = dj;
            for i in 0..j {
                let mut s = p0[(i, j)];
                for k in j + 1..d {
                    s -= dg[k] * u[k * d + i] * u[k * d + j];
                }
                u[j * d + i] = s / dj;
            }
        }
        let trace0 = p0.trace();
        let mut gc = vec![0.0; nc * nc];
        if let Form::Delta { ts } = form {
            for k in 0..nc {
                let mut e = vec![0.0; nc];
                e[k] = 1.0;
                let (_, _, c) = delta_to_shift(&[], &[], &e, ts);
                gc[k * nc..(k + 1) * nc].copy_from_slice(&c);
            }
        }
        let mut est = Estimator {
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
            theta: theta0.to_vec(),
            theta_old: theta0.to_vec(),
            u,
            dg,
            yh: vec![0.0; na],
            uh: vec![0.0; nb],
            eh: vec![0.0; nc],
            psih: vec![0.0; nc * d],
            c_shift: vec![0.0; nc],
            gc,
            phi: vec![0.0; d],
            psi: vec![0.0; d],
            f: vec![0.0; d],
            kb: vec![0.0; d],
            wk: vec![0.0; d.max(na + 1)],
            wc: vec![0.0; nc],
            wa: vec![0.0; 2 * (d + 1)],
            n_since_trace: 0,
            skipped: 0,
            projected: 0,
        };
        est.refresh_c();
        if method == Method::Rpem && !is_stable(&est.c_shift, C_STABILITY_RADIUS, &mut est.wc) {
            return Err(Error::InvalidValue(format!(
                "RPEM needs an initial C with zeros inside |z| < {C_STABILITY_RADIUS}"
            )));
        }
        Ok(est)
    }

    /// Set the covariance bound `max_trace` (> 0) against wind-up (default `1e4 · tr P0`).
    pub fn set_max_trace(&mut self, max_trace: f64) -> Result<()> {
        if !(max_trace > 0.0) || !max_trace.is_finite() {
            return Err(Error::InvalidValue(format!("max_trace must be positive and finite, got {max_trace}")));
        }
        self.max_trace = max_trace;
        Ok(())
    }

    /// ĉ in shift coefficients from θ (delta: through the γ → c map).
    fn refresh_c(&mut self) {
        let (nc, o) = (self.nc, self.na + self.nb);
        if nc == 0 {
            return;
        }
        match self.form {
            Form::Shift => self.c_shift.copy_from_slice(&self.theta[o..o + nc]),
            Form::Delta { .. } => {
                for i in 0..nc {
                    let mut s = 0.0;
                    for k in 0..nc {
                        s += self.gc[k * nc + i] * self.theta[o + k];
                    }
                    self.c_shift[i] = s;
                }
            }
        }
    }

    /// Builds φ[t] into `self.phi` and returns the regressand (`y` or `δ^na y[t-na]`).
    #[inline]
    fn regressor(&mut self, y: f64, u_prev: f64) -> f64 {
        let (na, nb, nc) = (self.na, self.nb, self.nc);
        match self.form {
            Form::Shift => {
                for i in 0..na {
                    self.phi[i] = -self.yh[i];
                }
                self.phi[na] = u_prev;
                copy_small(&mut self.phi[na + 1..na + nb], &self.uh[..nb - 1]);
                copy_small(&mut self.phi[na + nb..], &self.eh);
                y
            }
            Form::Delta { .. } => {
                let it = self.inv_ts;
                // y: difference table on y[t-na], …, y[t-1], y[t]; after round p, w[0] = δ^p y[t-na]
                let w = &mut self.wk;
                for i in 0..na {
                    w[i] = self.yh[na - 1 - i];
                }
                w[na] = y;
                self.phi[na - 1] = -w[0];
                for p in 1..=na {
                    for i in 0..=na - p {
                        w[i] = (w[i + 1] - w[i]) * it;
                    }
                    if p < na {
                        self.phi[na - p - 1] = -w[0]; // -δ^p y[t-na] multiplies α_(na-p)
                    }
                }
                let z = w[0]; // δ^na y[t-na], eq. (42)
                // u: u[t-nb], …, u[t-1]
                for i in 0..nb - 1 {
                    w[i] = self.uh[nb - 2 - i];
                }
                w[nb - 1] = u_prev;
                self.phi[na + nb - 1] = w[0];
                for p in 1..nb {
                    for i in 0..nb - p {
                        w[i] = (w[i + 1] - w[i]) * it;
                    }
                    self.phi[na + nb - p - 1] = w[0]; // δ^p u[t-nb] multiplies β_(nb-p)
                }
                // ε̄_δ: ε̄[t-nc], …, ε̄[t-1]
                if nc > 0 {
                    let o = na + nb;
                    for i in 0..nc {
                        w[i] = self.eh[nc - 1 - i];
                    }
                    self.phi[o + nc - 1] = w[0];
                    for p in 1..nc {
                        for i in 0..nc - p {
                            w[i] = (w[i + 1] - w[i]) * it;
                        }
                        self.phi[o + nc - p - 1] = w[0];
                    }
                }
                z
            }
        }
    }

    /// One sample: `y = y[t]`, `u_prev = u[t-1]`. The regressor is built from data
    /// before `t`; returns the prediction error `ε[t] = z[t] - φ[t]ᵀθ̂[t-1]` in the form's
    /// units (shift: `y` units; delta: `Ts^-na` times those). Non-finite data: returns NaN,
    /// changes nothing, counts the sample in [`Self::n_skipped`]. Does not allocate.
    pub fn update(&mut self, y: f64, u_prev: f64) -> f64 {
        if !(y.is_finite() && u_prev.is_finite()) {
            self.skipped += 1;
            return f64::NAN;
        }
        let d = self.d;
        let nc = self.nc;
        let z = self.regressor(y, u_prev);
        let eps = z - dot(&self.phi, &self.theta);
        let rpem = self.method == Method::Rpem && nc > 0;
        if rpem {
            // eq. ψ = φ / Ĉ(q⁻¹)
            self.psi.copy_from_slice(&self.phi);
            for j in 0..nc {
                let cj = self.c_shift[j];
                let row = &self.psih[j * d..(j + 1) * d];
                for (p, h) in self.psi.iter_mut().zip(row) {
                    *p -= cj * h;
                }
            }
        }
        let h: &[f64] = if rpem { &self.psi } else { &self.phi };
        // forgetting with the trace bound
        let lam = if self.lambda < 1.0 {
            (self.trace / self.max_trace).clamp(self.lambda, 1.0)
        } else {
            1.0
        };
        let inv_lam = 1.0 / lam;
        // f = Uᵀ h, α = 1 + fᵀ D f / λ
        let mut alpha_tot = 1.0;
        for j in 0..d {
            let col = &self.u[j * d..j * d + j];
            let fj = h[j] + dot(col, &h[..j]);
            self.f[j] = fj;
            alpha_tot += fj * fj * self.dg[j] * inv_lam;
        }
        if !(eps.is_finite() && alpha_tot.is_finite()) {
            self.skipped += 1;
            return f64::NAN;
        }
        if lam < 1.0 {
            for x in self.dg.iter_mut() {
                *x *= inv_lam;
            }
        }
        // Bierman's U-D measurement update (unit measurement noise after forgetting).
        // α_j = 1 + Σ_{i≤j} f_i² D_i are prefix sums; their reciprocals are computed up
        // front so that the d divisions do not form a serial dependency chain.
        let d1 = d + 1;
        let (alph, rest) = self.wa.split_at_mut(d1);
        let ralph = &mut rest[..d1];
        alph[0] = 1.0;
        for j in 0..d {
            alph[j + 1] = alph[j] + self.f[j] * self.f[j] * self.dg[j];
        }
        for j in 0..d1 {
            ralph[j] = 1.0 / alph[j];
        }
        for j in 0..d {
            let fj = self.f[j];
            let gj = self.dg[j] * fj;
            self.dg[j] *= alph[j] * ralph[j + 1];
            let pj = -fj * ralph[j];
            let col = &mut self.u[j * d..j * d + j];
            for (uij, kbi) in col.iter_mut().zip(self.kb.iter_mut()) {
                let old = *uij;
                *uij = old + *kbi * pj;
                *kbi += old * gj;
            }
            self.kb[j] = gj;
        }
        let alpha = alph[d];
        // tr P = tr P̄ - |P̄ψ|²/α (O(d)); recomputed from the factors every 256 samples
        if self.lambda < 1.0 {
            self.n_since_trace += 1;
            if self.n_since_trace >= 256 {
                self.n_since_trace = 0;
                self.trace = self.trace_from_factors();
            } else {
                self.trace = self.trace * inv_lam - dot(&self.kb, &self.kb) * ralph[d];
            }
        }
        // θ̂[t] = θ̂[t-1] + K ε, K = P ψ / (λ + ψᵀPψ)
        let step = eps / alpha;
        let mut finite = true;
        for ((t, o), k) in self.theta.iter_mut().zip(self.theta_old.iter_mut()).zip(&self.kb) {
            *o = *t;
            *t += k * step;
            finite &= t.is_finite();
        }
        if rpem {
            self.refresh_c();
            if !is_stable(&self.c_shift, C_STABILITY_RADIUS, &mut self.wc) {
                // projection into the stability region: halve the step
                self.projected += 1;
                let mut s = step;
                let mut ok = false;
                for _ in 0..MAX_HALVINGS {
                    s *= 0.5;
                    for i in 0..d {
                        self.theta[i] = self.theta_old[i] + self.kb[i] * s;
                    }
                    self.refresh_c();
                    if is_stable(&self.c_shift, C_STABILITY_RADIUS, &mut self.wc) {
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
        if !finite || (rpem && self.theta.iter().any(|t| !t.is_finite())) {
            self.theta.copy_from_slice(&self.theta_old);
            self.refresh_c();
            self.skipped += 1;
        }
        // posterior residual for the ARMAX regressor
        if nc > 0 {
            let ebar = z - dot(&self.phi, &self.theta);
            push_front(&mut self.eh, ebar);
            if rpem {
                self.psih.copy_within(0..(nc - 1) * d, d);
                self.psih[..d].copy_from_slice(&self.psi);
            }
        }
        push_front(&mut self.yh, y);
        push_front(&mut self.uh, u_prev);
        eps
    }

    fn trace_from_factors(&self) -> f64 {
        let d = self.d;
        let mut tr = 0.0;
        for j in 0..d {
            let col = &self.u[j * d..j * d + j];
            tr += self.dg[j] * (1.0 + dot(col, col));
        }
        tr
    }

    /// Current estimate in the form's parametrisation, length `na + nb + nc`.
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
        let d = self.d;
        let uu = DMatrix::from_fn(d, d, |i, j| {
            if i == j {
                1.0
            } else if i < j {
                self.u[j * d + i]
            } else {
                0.0
            }
        });
        let dd = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&self.dg));
        &uu * dd * uu.transpose()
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
        let (a, b, c) = (&self.theta[..na], &self.theta[na..na + nb], &self.theta[na + nb..]);
        match self.form {
            Form::Shift => (a.to_vec(), b.to_vec(), c.to_vec()),
            Form::Delta { ts } => delta_to_shift(a, b, c, ts),
        }
    }

    /// Samples dropped because of non-finite data or an overflowing step.
    pub fn n_skipped(&self) -> u64 {
        self.skipped
    }

    /// RPEM steps that had to be shrunk or dropped to keep `Ĉ` stable.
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
}

/// Run an estimator over a record: row `t` of the result (row-major `N × d`, `d` the
/// number of parameters) is θ̂ after sample `t`, i.e. `y[t]` regressed on data before
/// `t`, with `u[t-1]` taken as `u_before` for `t = 0` (zero for a fresh record).
pub fn estimate_record(est: &mut Estimator, y: &[f64], u: &[f64], u_before: f64) -> Result<Vec<f64>> {
    if y.len() != u.len() {
        return Err(Error::Shape(format!("y and u must have the same length, got {} and {}", y.len(), u.len())));
    }
    if y.iter().chain(u).any(|x| !x.is_finite()) || !u_before.is_finite() {
        return Err(Error::NonFinite("y or u contains NaN or infinity".into()));
    }
    let d = est.theta().len();
    let mut out = vec![0.0; y.len() * d];
    let mut up = u_before;
    for (t, row) in out.chunks_exact_mut(d).enumerate() {
        est.update(y[t], up);
        up = u[t];
        row.copy_from_slice(est.theta());
    }
    Ok(out)
}

