//! A hand-written limit of one sample of the single-channel adaptive loop: the paper's
//! plant (41) under the cheap-control law (12) (shift form) or (24) (delta form), with
//! the default `LoopConfig` (`Config::new(form, 0.5, 2)`), written as plainly as the
//! numbers allow — plain `f64` arrays of the sizes of this plant and model, no
//! `nalgebra`, no allocation, no dispatch on orders or formulations at run time inside
//! a sample, no library call. `benches/limit.rs` times it against the library's
//! sample; `tests/limit_matches_library.rs` checks that it computes the library's
//! numbers, bit for bit.
//!
//! One sample ([`Limit::sample`]), in the library's order (`docs/conventions.md`, "The
//! adaptive loop (section 6): one sample"):
//! 1. the plant: `e[t] = σ N(0, 1)` from xoshiro256++ with Marsaglia's polar method
//!    (seeded by splitmix64, the algorithm of `lqgltr::rng::Rng`, re-implemented here),
//!    `y[t]` from the ARX difference equation (37) of the ZOH model (41);
//! 2. RLS on the 2nd-order model, `θ̂ = (a1, a2, b1, b2)` of (37) or `(α1, α2, β1, β2)`
//!    of (42), the covariance `P = U D Uᵀ` by Bierman's U-D update;
//! 3. the design: the innovation form (38)-(39) of `θ̂`, `|h ĝ| ≥ hg_min` (the
//!    `small_hg` safeguard: refused, the last design held), the zero test of `B̂`, and
//!    the cheap-control gain `-(h ĝ)⁻¹` of (12)/(24);
//! 4. the filter `m = F x̂[t|t]` ((6), (4); delta: (21)-(22)), the control
//!    `u = -(h ĝ)⁻¹ h m` (12)/(24) (during the warm-up the probing input, from its own
//!    stream, seeded `seed ^ 0x05EE_D0F9_B0BE`), and the predictor `x̂[t+1|t] = m + g u`
//!    (3)/(22);
//! 5. the streaming variance of `y` (Welford) and the mean squares of `y` and `u`.
//!
//! # What the limit leaves out, and the runs it is exact on
//!
//! The default `LoopConfig` has `λ = 1`, `ρ = 0`, no saturation and no offset term:
//! the library's forgetting (`D / λ_eff`, the trace bound) is then a multiplication by
//! exactly `1.0` and is left out; the saturation, the set point and the trace
//! bookkeeping are branches that are never taken. The guards against non-finite or
//! huge data (the estimator's data limit, the `nonfinite_estimate` and
//! `nonfinite_control` safeguards, the divergence bound) never act on this stable
//! loop; the limit leaves them out too (the test checks that their counts stay zero).
//!
//! What does act on this plant, from the library's safeguard counts
//! (`tests/limit_matches_library.rs`):
//! - `small_hg` in the first sample (`θ̂0 = 0`, so `b̂1 = 0`): no design, `u = 0` from
//!   the law and the filter at rest until a design is accepted. In the limit.
//! - `unstable_zero`: the estimated zero `-b̂2/b̂1` (delta: `1 - Ts β̂2/β̂1`) outside
//!   the unit circle while `θ̂` is still far off, and `ringing_zero`: a stable zero
//!   beyond the disc with diameter `[-0.9, 1]` (the default `ringing_limit`). The
//!   library then designs with the LQ gain of `ρ = nmp_rho = 1e-4` (a DARE). This
//!   happens in most runs, and not only in the warm-up (the seeds of the test are ones
//!   without it after the warm-up, in both forms). The limit has no Riccati solver. During the warm-up
//!   the LQ gain is never applied (the probing input is), and the model it belongs to
//!   — `F`, `g`, `kp`, all that the filter uses — is the one the cheap design would
//!   have, so the trajectories do not depend on it: the limit accepts the model and
//!   solves nothing. After the warm-up the limit's `u` would not be the library's; it
//!   counts such samples in [`Controller::lq_needed`].
//! - `riccati_failed`, in delta form at `t = 2` of every run: `θ̂` then has
//!   `α̂2 = β̂2 = 0` exactly (only the first and third regressor entries have been
//!   non-zero), the zero sits at `z = 1`, and the shift-unit model has an
//!   uncontrollable mode at `z = 1`, so the DARE of the LQ fallback has no stabilising
//!   solution and the library holds (no design yet). The limit decides the same by the
//!   stabilisability of its 2 × 2 model (an uncontrollable eigenvalue `|λ| ≥ 1`).
//!
//! So the limit is the library's loop, bit for bit, on the runs whose LQ fallback
//! designs all fall in the warm-up — seed 3, the seed of `benches/iai.rs`, is one in
//! both forms, and the test checks a handful more — and on every run from the end of
//! the transient on. That is what `benches/limit.rs` times: both loops run the first
//! 1000 samples of seed 3 outside the timed region and are timed on the next 1000,
//! where the library is on the cheap-control path on every one of the 200 seeds
//! surveyed; the DARE solves of the transient are in neither side's figure.

use std::hint::black_box;

/// Sampling period of (41).
pub const TS: f64 = 0.5;
/// ZOH of `(s+5)/((s+1)(s+2)(s+3))` at `Ts = 0.5`, eq. (41): `A(q⁻¹) = 1 + a1 q⁻¹ + …`
/// (the constants of `benches/iai.rs`).
pub const A: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
/// `B(q⁻¹) = b1 q⁻¹ + b2 q⁻² + b3 q⁻³` of (41).
pub const B: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];
/// Default `LoopConfig`: `P0 = 100 I`, `hg_min = 1e-4`, 10 samples of unit probing.
pub const P0: f64 = 100.0;
pub const HG_MIN: f64 = 1e-4;
/// The library's default `ringing_limit`: cheap control cancels the estimated zero only
/// inside the disc with diameter `[-0.9, 1]`, centre `(1 - 0.9)/2`, radius `(1 + 0.9)/2`.
pub const RINGING_LIMIT: f64 = 0.9;
pub const WARMUP: u64 = 10;
/// The probing stream of a controller started with seed `s` is seeded `s ^ PROBE_XOR`.
pub const PROBE_XOR: u64 = 0x05EE_D0F9_B0BE;

/// xoshiro256++ (Blackman & Vigna) seeded by splitmix64, standard normals by
/// Marsaglia's polar method with the second deviate cached.
#[derive(Clone, Debug)]
pub struct Normal {
    s: [u64; 4],
    spare: f64,
    has_spare: bool,
}

impl Normal {
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let mut next = || {
            sm = sm.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = sm;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let s = [next(), next(), next(), next()];
        Normal { s, spare: 0.0, has_spare: false }
    }

    #[inline(always)]
    fn uniform(&mut self) -> f64 {
        let s = &mut self.s;
        let r = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        (r >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    #[inline(always)]
    pub fn normal(&mut self) -> f64 {
        if self.has_spare {
            self.has_spare = false;
            return self.spare;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                // the pure-Rust libm log, as the library's (the same bits on every CPU)
                let f = (-2.0 * libm::log(s) / s).sqrt();
                self.spare = v * f;
                self.has_spare = true;
                return u * f;
            }
        }
    }
}

/// The streaming statistics: Welford's variance of `y` and the mean squares.
#[derive(Clone, Debug, Default)]
pub struct Welford {
    pub n: u64,
    pub mean: f64,
    pub m2: f64,
    pub sum_y2: f64,
    pub sum_u2: f64,
}

impl Welford {
    #[inline(always)]
    pub fn push(&mut self, y: f64, u: f64) {
        self.n += 1;
        self.sum_y2 += y * y;
        self.sum_u2 += u * u;
        let d = y - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (y - self.mean);
    }

    pub fn var(&self) -> f64 {
        self.m2 / self.n as f64
    }
}

/// The plant (41) driven by its noise: ARX, eq. (37) solved for `y[t]`.
#[derive(Clone, Debug)]
pub struct Plant {
    /// `y[t-1], y[t-2], y[t-3]` and `u[t-1], u[t-2], u[t-3]`
    ys: [f64; 3],
    us: [f64; 3],
    noise: Normal,
    sigma: f64,
}

impl Plant {
    pub fn new(seed: u64, sigma: f64) -> Self {
        Plant { ys: [0.0; 3], us: [0.0; 3], noise: Normal::new(seed), sigma }
    }

    /// `y[t] = e[t] - a1 y[t-1] - a2 y[t-2] - a3 y[t-3] + b1 u[t-1] + b2 u[t-2] + b3 u[t-3]` (37), (41).
    #[inline(always)]
    pub fn output(&mut self, e: f64) -> f64 {
        let (y, u) = (&self.ys, &self.us);
        let y_t = e - A[0] * y[0] - A[1] * y[1] - A[2] * y[2] + B[0] * u[0] + B[1] * u[1] + B[2] * u[2];
        self.ys = [y_t, y[0], y[1]];
        y_t
    }

    /// `σ N(0, 1)`, the plant noise of this sample.
    #[inline(always)]
    pub fn noise(&mut self) -> f64 {
        self.sigma * self.noise.normal()
    }

    #[inline(always)]
    pub fn push_input(&mut self, u: f64) {
        self.us = [u, self.us[0], self.us[1]];
    }
}

/// The adaptive controller of the limit: RLS + cheap-control redesign + filter.
/// `DELTA`: the delta form (42)/(24), else the shift form (37)/(12) — a compile-time
/// constant, so that a sample has no branch on the formulation.
#[derive(Clone, Debug)]
pub struct Controller<const DELTA: bool> {
    t: u64,
    // RLS: θ̂, P = U D Uᵀ (U unit upper triangular: u01, u02, u12, u03, u13, u23)
    theta: [f64; 4],
    u: [f64; 6],
    dg: [f64; 4],
    /// past data: `-y[t-1]`, `-y[t-2]`, `u[t-1]`, `u[t-2]`
    my1: f64,
    my2: f64,
    u1: f64,
    u2: f64,
    // the accepted design: F first column, g, kp (38)-(39), the cheap gain -(h g)⁻¹ (12)
    have_design: bool,
    fcol: [f64; 2],
    g: [f64; 2],
    kp: [f64; 2],
    lc: f64,
    /// the accepted design is one the library makes with the LQ gain (unstable zero)
    lq: bool,
    /// `x̂[t|t-1]`
    x: [f64; 2],
    probe: Normal,
    pub small_hg: u64,
    pub unstable_zero: u64,
    pub ringing_zero: u64,
    pub riccati_failed: u64,
    /// Samples after the warm-up whose control comes from a design with an unstable
    /// zero: the library applies its LQ gain there, which the limit does not compute
    /// (module docs); the limit's `u` is then not the library's.
    pub lq_needed: u64,
}

/// `δ`-form noise polynomial of `C(q) = q²` (the ARX model): `Cδ = (2/Ts, 1/Ts²)`,
/// the `c` of `kp = c - a` (38) in delta coordinates; zero in shift form.
const C_DELTA: [f64; 2] = [2.0 / TS, 1.0 / (TS * TS)];

impl<const DELTA: bool> Controller<DELTA> {
    pub fn new(seed: u64) -> Self {
        Controller {
            t: 0,
            theta: [0.0; 4],
            u: [0.0; 6],
            dg: [P0; 4],
            my1: 0.0,
            my2: 0.0,
            u1: 0.0,
            u2: 0.0,
            have_design: false,
            fcol: [0.0; 2],
            g: [0.0; 2],
            kp: [0.0; 2],
            lc: 0.0,
            lq: false,
            x: [0.0; 2],
            probe: Normal::new(seed ^ PROBE_XOR),
            small_hg: 0,
            unstable_zero: 0,
            ringing_zero: 0,
            riccati_failed: 0,
            lq_needed: 0,
        }
    }

    /// `θ̂` (shift `(a1, a2, b1, b2)`, delta `(α1, α2, β1, β2)`).
    pub fn theta(&self) -> [f64; 4] {
        self.theta
    }

    /// Step 2: one RLS update with the U-D covariance (Bierman), `λ = 1`.
    #[inline(always)]
    fn estimate(&mut self, y: f64) {
        let it = 1.0 / TS;
        // the regressor φ[t] and the regressand z[t] (37); delta (42): the differences
        // δ y[t-2] = (y[t-1] - y[t-2])/Ts, δ² y[t-2], δ u[t-2], on the negated outputs
        let (phi, z) = if DELTA {
            let d1 = (self.my1 - self.my2) * it;
            let d2 = ((-y - self.my1) * it - d1) * it;
            ([d1, self.my2, (self.u1 - self.u2) * it, self.u2], -d2)
        } else {
            ([self.my1, self.my2, self.u1, self.u2], y)
        };
        let th = &mut self.theta;
        // prediction error ε = z - φᵀθ̂[t-1]
        let eps = z - (phi[0] * th[0] + phi[1] * th[1] + phi[2] * th[2] + phi[3] * th[3]);
        // Bierman: f = Uᵀφ, α_j = 1 + Σ_{k≤j} f_k² D_k
        let (u, dg) = (&mut self.u, &mut self.dg);
        let f = [
            phi[0],
            phi[1] + u[0] * phi[0],
            phi[2] + (u[1] * phi[0] + u[2] * phi[1]),
            phi[3] + (u[3] * phi[0] + u[4] * phi[1] + u[5] * phi[2]),
        ];
        let a1 = 1.0 + f[0] * f[0] * dg[0];
        let a2 = a1 + f[1] * f[1] * dg[1];
        let a3 = a2 + f[2] * f[2] * dg[2];
        let a4 = a3 + f[3] * f[3] * dg[3];
        let r = [1.0 / a1, 1.0 / a2, 1.0 / a3, 1.0 / a4];
        // the new factors and the gain kb = P̄ φ, column by column
        let g0 = dg[0] * f[0];
        dg[0] *= r[0];
        let mut kb = [g0, 0.0, 0.0, 0.0];
        let g1 = dg[1] * f[1];
        dg[1] *= a1 * r[1];
        let p1 = -f[1] * r[0];
        let old = u[0];
        u[0] = old + kb[0] * p1;
        kb[0] += old * g1;
        kb[1] = g1;
        let g2 = dg[2] * f[2];
        dg[2] *= a2 * r[2];
        let p2 = -f[2] * r[1];
        for (i, k) in [1usize, 2].into_iter().enumerate() {
            let old = u[k];
            u[k] = old + kb[i] * p2;
            kb[i] += old * g2;
        }
        kb[2] = g2;
        let g3 = dg[3] * f[3];
        dg[3] *= a3 * r[3];
        let p3 = -f[3] * r[2];
        for (i, k) in [3usize, 4, 5].into_iter().enumerate() {
            let old = u[k];
            u[k] = old + kb[i] * p3;
            kb[i] += old * g3;
        }
        kb[3] = g3;
        // θ̂[t] = θ̂[t-1] + P̄φ ε / α
        let step = eps / a4;
        for (t, k) in th.iter_mut().zip(kb) {
            *t += k * step;
        }
        // the past data moved on
        self.my2 = self.my1;
        self.my1 = -y;
        self.u2 = self.u1;
    }

    /// Step 3: the certainty-equivalence design of `θ̂`, accepted unless `|h ĝ|` is
    /// too small (then the last design is held).
    #[inline(always)]
    fn redesign(&mut self) {
        let th = self.theta;
        let (s, c) = if DELTA { (TS, C_DELTA) } else { (1.0, [0.0; 2]) };
        // h g in shift units: b̂1, or Ts β̂1 (24); θ̂ is finite on this loop (module docs)
        let hg = s * th[2];
        if hg.abs() < HG_MIN {
            self.small_hg += 1;
            return;
        }
        // the zero of B̂, -b̂2/b̂1 (delta: z = 1 + Ts γ, γ = -β̂2/β̂1): cancelled inside the
        // disc of ringing_limit; else, inside |z| < 1, a ringing zero, outside, an unstable one
        let (c_disc, r_disc) = ((1.0 - RINGING_LIMIT) / 2.0, (1.0 + RINGING_LIMIT) / 2.0);
        let cancellable = if DELTA {
            (1.0 - TS * th[3] / th[2] - c_disc).abs() < r_disc
        } else {
            (-(th[3] / th[2]) - c_disc).abs() < r_disc
        };
        let stable = cancellable
            || if DELTA { (1.0 - TS * th[3] / th[2]).abs() < 1.0 } else { (th[3] / th[2]).abs() < 1.0 };
        if !cancellable {
            if stable {
                self.ringing_zero += 1;
            } else {
                self.unstable_zero += 1;
            }
            // the LQ fallback's DARE has no stabilising solution for an uncontrollable
            // mode outside the open unit disc: refused, the last design held
            if !stabilisable(DELTA, th) {
                self.riccati_failed += 1;
                return;
            }
        }
        self.lq = !cancellable;
        // the innovation form (38)-(39): F = [-a | I], g = b, kp = c - a
        self.fcol = [-th[0], -th[1]];
        self.g = [th[2], th[3]];
        self.kp = [c[0] - th[0], c[1] - th[1]];
        // the cheap-control gain (12)/(24): u = -(h g)⁻¹ h m
        self.lc = -(1.0 / hg);
        self.have_design = true;
    }

    /// One controller sample: `y[t]` in, `u[t]` out.
    #[inline(always)]
    pub fn step(&mut self, y: f64) -> f64 {
        self.t += 1;
        self.estimate(y);
        self.redesign();
        let probing = self.t <= WARMUP;
        let probe = if probing { self.probe.normal() } else { 0.0 };
        if !self.have_design {
            self.u1 = probe;
            return probe;
        }
        let x = &mut self.x;
        // ỹ = y - h x̂[t|t-1]; m = F x̂[t|t] = F x̂[t|t-1] + kp ỹ (6), (4)
        let yt = y - x[0];
        let v0 = self.fcol[0] * x[0] + x[1] + self.kp[0] * yt;
        let v1 = self.fcol[1] * x[0] + self.kp[1] * yt;
        let m = if DELTA {
            // (21)-(22) in increments: m = x̂ + Ts (Fδ x̂[t|t-1] + kpδ ỹ)
            [x[0] + TS * v0, x[1] + TS * v1]
        } else {
            [v0, v1]
        };
        // (12)/(24): u = -(h g)⁻¹ h m; the probing input in the warm-up
        let u = if probing {
            probe
        } else {
            if self.lq {
                self.lq_needed += 1;
            }
            self.lc * m[0]
        };
        // x̂[t+1|t] = m + g u (3); delta (22): m + (Ts gδ) u
        let s = if DELTA { TS } else { 1.0 };
        *x = [m[0] + s * self.g[0] * u, m[1] + s * self.g[1] * u];
        self.u1 = u;
        u
    }
}

/// Is the 2nd-order model of `θ̂` stabilisable, in shift units
/// (`F = [-a | I]`, `G = b`; delta: `F = I + Ts [-α | I]`, `G = Ts β`)? Either
/// `[G, FG]` is regular, or the one uncontrollable mode — the left null vector `w` of
/// `G`, `w F = λ w` — has `|λ| < 1`.
fn stabilisable(delta: bool, th: [f64; 4]) -> bool {
    let (f, g) = if delta {
        ([[1.0 - TS * th[0], TS], [-TS * th[1], 1.0]], [TS * th[2], TS * th[3]])
    } else {
        ([[-th[0], 1.0], [-th[1], 0.0]], [th[2], th[3]])
    };
    let fg = [f[0][0] * g[0] + f[0][1] * g[1], f[1][0] * g[0] + f[1][1] * g[1]];
    if g[0] * fg[1] - g[1] * fg[0] != 0.0 {
        return true;
    }
    let w = [-g[1], g[0]];
    let wf = [w[0] * f[0][0] + w[1] * f[1][0], w[0] * f[0][1] + w[1] * f[1][1]];
    let lambda = (wf[0] * w[0] + wf[1] * w[1]) / (w[0] * w[0] + w[1] * w[1]);
    lambda.abs() < 1.0
}

/// The whole sample of the loop: plant, controller, statistics.
#[derive(Clone, Debug)]
pub struct Limit<const DELTA: bool> {
    pub plant: Plant,
    pub ctl: Controller<DELTA>,
    pub stats: Welford,
}

impl<const DELTA: bool> Limit<DELTA> {
    /// The library's loop of `Config::new(form, 0.5, 2)` on the plant (41): the noise
    /// `σ N(0, 1)` from `seed`, the controller (its probing stream) started with `seed`.
    pub fn new(seed: u64, sigma: f64) -> Self {
        Limit { plant: Plant::new(seed, sigma), ctl: Controller::new(seed), stats: Welford::default() }
    }

    /// One sample; returns `(y[t], u[t])`.
    #[inline(always)]
    pub fn sample(&mut self) -> (f64, f64) {
        let e = self.plant.noise();
        let y = self.plant.output(e);
        let u = self.ctl.step(y);
        self.plant.push_input(u);
        self.stats.push(y, u);
        (y, u)
    }

    /// `n` samples; returns the last `u` (kept from the optimiser by `black_box`).
    #[inline(never)]
    pub fn run(&mut self, n: usize) -> f64 {
        let mut u = 0.0;
        for _ in 0..n {
            u = black_box(self.sample()).1;
        }
        u
    }
}
