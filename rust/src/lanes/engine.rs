//! The lane engine proper: `L` Monte Carlo seeds of the shift / delta cheap-control loop
//! (RLS, ARX model of order `N`, `D = 2N` parameters, `P = D(D-1)/2` packed entries of
//! the U-D factor) advanced together, one seed per lane.
//!
//! Each sample performs, lane by lane, the floating-point operations of the scalar
//! engine in their order — [`crate::plant`]'s plant step, the estimator's RLS update
//! ([`crate::estimate`]: regressor, Bierman U-D update with the trace bound, parameter
//! step, history), the redesign of [`crate::adaptive::Controller`] (innovation form,
//! `|hg|` test, zero test, cheap-control row (12)/(24)), the filter and control law,
//! the safeguards and the streaming statistics — so every lane ends bit for bit where
//! the scalar run of its seed ends. Where the scalar code branches per seed:
//!
//! - *masked* (both outcomes are cheap; the lane's outcome is selected): `small_hg`,
//!   the zero test, no design yet, the trace bound of the forgetting, the non-finite
//!   control / filter-state resets, saturation;
//! - *that lane's step by the scalar code*: the unstable-zero fallback to the LQ gain
//!   (`nmp_rho`), a warm DARE per lane through the same `lq_row` the controller calls;
//!   a refused design with one in place (the held design's loop with the current model
//!   tested, the LQ fallback, the open loop: [`crate::adaptive::safeguard`]), through the
//!   controller's `law_loop_stable` and `lq_row`;
//! - *snapshot and restore* (rare): an estimator update that the scalar code drops
//!   (non-finite prediction error or gain), a non-finite parameter step;
//! - *uniform across lanes*: the probing warm-up and the variance window (they depend on
//!   `t` only);
//! - *the lane stops*: divergence (`|y|` or `|u|` beyond [`DIVERGED`]); its result is taken at
//!   that sample, as the scalar run stops there;
//! - *the seed is re-run by the scalar engine*: a non-finite estimate at the redesign,
//!   which the estimator's own guard makes unreachable here (kept so that the engine
//!   never has to be right about that).
//!
//! The noise and probing streams are the scalar [`Rng`]s, one per lane (the polar
//! method's rejection loop runs a different number of times in each lane), drawn a
//! block of samples ahead into lane arrays.

use std::sync::atomic::{AtomicBool, Ordering};

use super::simd::{F, M};
use super::Setup;
use crate::adaptive::{by_order, law_loop_robust, law_loop_stable, lq_row, ringing_disc, LawGains, LoopWorkspace, Safeguards, Verdict, Warm, DIVERGED};
use crate::estimate::{diffs_strided, dot, trace_ud, ud_factors, ud_gain};
use crate::plant::{ArmaxPlant, PlantSpec};
use crate::schedule::Walker;
use crate::rng::Rng;
use crate::{Error, Result};

/// Samples of noise drawn ahead per lane.
const NOISE_BLOCK: usize = 64;

/// What a lane returns: its result, or "run this seed with the scalar engine".
pub(crate) enum LaneOut {
    Done(crate::montecarlo::SeedResult),
    Scalar,
}

/// The plant, `L` copies of its state.
enum LanePlant<const L: usize> {
    /// With a walker, the coefficients of a schedule: the same for every lane, as they
    /// depend on `t` alone.
    Armax { a: Vec<f64>, b: Vec<f64>, c: Vec<f64>, ys: Vec<F<L>>, us: Vec<F<L>>, es: Vec<F<L>>, walker: Option<Box<Walker>> },
    StateSpace { n: usize, f: Vec<f64>, g: Vec<f64>, h: Vec<f64>, k: Vec<f64>, x: Vec<F<L>>, xn: Vec<F<L>>, e_prev: F<L> },
}

/// `buf ← [v, buf[0], …]` (the plants' element-wise shift).
#[inline(always)]
fn push_front<const L: usize>(buf: &mut [F<L>], v: F<L>) {
    for i in (1..buf.len()).rev() {
        buf[i] = buf[i - 1];
    }
    if let Some(first) = buf.first_mut() {
        *first = v;
    }
}

impl<const L: usize> LanePlant<L> {
    /// The ARMAX plant `p` in every lane (its coefficients moved by `walker`, if any).
    fn armax(p: &ArmaxPlant, walker: Option<Box<Walker>>) -> Self {
        let lanes = |v: &[f64]| v.iter().map(|x| F::splat(*x)).collect::<Vec<_>>();
        let (a, b, c) = p.coefficients();
        let (ys, us, es) = p.past();
        LanePlant::Armax { a: a.to_vec(), b: b.to_vec(), c: c.to_vec(), ys: lanes(ys), us: lanes(us), es: lanes(es), walker }
    }

    fn new(p: &PlantSpec) -> Self {
        let lanes = |v: &[f64]| v.iter().map(|x| F::splat(*x)).collect::<Vec<_>>();
        match p {
            PlantSpec::Armax(p) => LanePlant::armax(p, None),
            PlantSpec::ScheduledArmax(q) => LanePlant::armax(q.plant(), Some(Box::new(q.walker().clone()))),
            PlantSpec::StateSpace(p) => {
                let (f, g, h, k) = p.matrices();
                let (x, e_prev) = p.state();
                LanePlant::StateSpace {
                    n: g.len(),
                    f: f.to_vec(),
                    g: g.to_vec(),
                    h: h.to_vec(),
                    k: k.to_vec(),
                    x: lanes(x),
                    xn: lanes(x),
                    e_prev: F::splat(e_prev),
                }
            }
            PlantSpec::MimoArmax(_) | PlantSpec::MimoStateSpace(_) | PlantSpec::ScheduledMimoArmax(_) => {
                unreachable!("the lane engine runs single-channel plants (lanes::supported_plant)")
            }
        }
    }

    /// [`crate::plant::Plant::output`], lane by lane.
    #[inline(always)]
    fn output(&mut self, e: F<L>) -> F<L> {
        match self {
            LanePlant::Armax { a, b, c, ys, us, es, walker } => {
                if let Some(w) = walker {
                    // the schedule's coefficients for this sample, as `Scheduled::output` sets them
                    if w.advance() {
                        let (wa, wb, wc) = w.split();
                        a.copy_from_slice(wa);
                        b.copy_from_slice(wb);
                        c.copy_from_slice(wc);
                    }
                }
                let mut y = e;
                for (ai, yi) in a.iter().zip(ys.iter()) {
                    y = y - *ai * *yi;
                }
                for (bi, ui) in b.iter().zip(us.iter()) {
                    y = y + *bi * *ui;
                }
                for (ci, ei) in c.iter().zip(es.iter()) {
                    y = y + *ci * *ei;
                }
                push_front(ys, y);
                push_front(es, e);
                y
            }
            LanePlant::StateSpace { h, x, e_prev, .. } => {
                *e_prev = e;
                let mut s = F::splat(-0.0);
                for (hi, xi) in h.iter().zip(x.iter()) {
                    s = s + *hi * *xi;
                }
                s + e
            }
        }
    }

    /// [`crate::plant::Plant::push_input`], lane by lane.
    #[inline(always)]
    fn push_input(&mut self, u: F<L>) {
        match self {
            LanePlant::Armax { us, .. } => push_front(us, u),
            LanePlant::StateSpace { n, f, g, k, x, xn, e_prev, .. } => {
                let n = *n;
                for i in 0..n {
                    let row = &f[i * n..(i + 1) * n];
                    let mut fx = F::splat(-0.0);
                    for (fij, xj) in row.iter().zip(x.iter()) {
                        fx = fx + *fij * *xj;
                    }
                    xn[i] = fx + g[i] * u + k[i] * *e_prev;
                }
                std::mem::swap(x, xn);
            }
        }
    }
}

/// The delta regressor's difference tables: the estimator's own, run on lanes.
#[inline(always)]
fn diffs<const L: usize>(w: &mut [F<L>], it: f64, out: &mut [F<L>]) -> F<L> {
    let no = out.len();
    diffs_strided(w, it, out, no, 1, 0)
}

/// Schur–Cohn test of `p[0] zⁿ⁻¹ + … ` (`poly::schur_stable_in`), masked: every lane
/// runs every step; a lane that fails a step stays failed.
#[inline(always)]
fn schur_stable<const L: usize, const N: usize>(p: &[F<L>; N]) -> M<L> {
    let mut ok = !(p[0].eq(F::zero()));
    for v in p {
        ok = ok & v.is_finite();
    }
    if N == 1 {
        return ok;
    }
    if N == 2 {
        return ok & (p[1] / p[0]).abs().lt(F::splat(1.0));
    }
    let mut ws = *p;
    let mut len = N;
    while len > 1 {
        let n = len - 1;
        let k = ws[n] / ws[0];
        ok = ok & k.abs().lt(F::splat(1.0));
        crate::poly::reflect(&mut ws[..=n], k); // the scalar test's own step
        len = n;
    }
    ok
}

/// `Formulation::zeros_stable` for the shift and delta forms, lane by lane.
#[inline(always)]
fn zeros_stable<const L: usize, const N: usize, const DELTA: bool>(g: &[F<L>; N], ts: f64) -> M<L> {
    if !DELTA {
        return schur_stable(g);
    }
    if N == 2 {
        return (1.0 - ts * g[1] / g[0]).abs().lt(F::splat(1.0));
    }
    // the shift polynomial of the delta one (the scalar loop's own kernel), then the Schur–Cohn test
    let mut out = [F::zero(); N];
    crate::poly::compose_affine_real(g, -1.0 / ts, 1.0 / ts, &mut out);
    schur_stable(&out)
}

/// `Formulation::zeros_in_disc` (zeros inside `|z - c| < r`; delta `z = 1 + Ts γ`),
/// lane by lane with the scalar test's kernels.
#[inline(always)]
fn zeros_in_disc<const L: usize, const N: usize, const DELTA: bool>(g: &[F<L>; N], ts: f64, c: f64, r: f64) -> M<L> {
    let mut out = [F::zero(); N];
    if DELTA {
        if N == 2 {
            return ((1.0 - ts * g[1] / g[0]) - c).abs().lt(F::splat(r));
        }
        crate::poly::compose_affine_real(g, (c - 1.0) / ts, r / ts, &mut out);
    } else {
        if N == 2 {
            return (-(g[1] / g[0]) - c).abs().lt(F::splat(r));
        }
        crate::poly::compose_affine_real(g, c, r, &mut out);
    }
    schur_stable(&out)
}

/// `nalgebra`'s `DVector::dot` in its order: eight accumulators over full chunks of
/// eight, folded pairwise into a zero, then the tail one by one.
#[inline(always)]
fn na_dot<const L: usize, const N: usize>(a: &[F<L>; N], b: &[F<L>; N]) -> F<L> {
    let mut res = F::zero();
    let mut acc = [F::zero(); 8];
    let mut i = 0;
    while N - i >= 8 {
        for q in 0..8 {
            acc[q] = acc[q] + a[i + q] * b[i + q];
        }
        i += 8;
    }
    res = res + (acc[0] + acc[4]);
    res = res + (acc[1] + acc[5]);
    res = res + (acc[2] + acc[6]);
    res = res + (acc[3] + acc[7]);
    for k in i..N {
        res = res + a[k] * b[k];
    }
    res
}

/// Per-lane safeguard counters (the [`Safeguards`] fields that can act in the lanes).
#[derive(Clone, Copy)]
struct Counts<const L: usize> {
    small_hg: [u64; L],
    riccati_failed: [u64; L],
    unstable_zero: [u64; L],
    ringing_zero: [u64; L],
    saturated: [u64; L],
    nonfinite_control: [u64; L],
    fallback: [u64; L],
    open_loop: [u64; L],
    fragile_design: [u64; L],
}

impl<const L: usize> Counts<L> {
    fn lane(&self, l: usize) -> Safeguards {
        Safeguards {
            small_hg: self.small_hg[l],
            riccati_failed: self.riccati_failed[l],
            unstable_zero: self.unstable_zero[l],
            ringing_zero: self.ringing_zero[l],
            saturated: self.saturated[l],
            nonfinite_control: self.nonfinite_control[l],
            fallback: self.fallback[l],
            open_loop: self.open_loop[l],
            fragile_design: self.fragile_design[l],
            ..Safeguards::default()
        }
    }
}

/// The estimator's state of every lane (RLS, U-D), a copy of which is kept before an
/// update that some lane may have to drop.
#[derive(Clone, Copy)]
struct Est<const L: usize, const D: usize, const P: usize> {
    u: [F<L>; P],
    dg: [F<L>; D],
    theta: [F<L>; D],
    hist: [F<L>; D],
    trace: F<L>,
    nst: [u32; L],
}

/// `L` runs of the loop.
pub(crate) struct Block<const L: usize, const N: usize, const D: usize, const P: usize, const DELTA: bool> {
    est: Est<L, D, P>,
    // current design (fcol, g, kp, l) and the filter
    fcol: [F<L>; N],
    g: [F<L>; N],
    kp: [F<L>; N],
    l: [F<L>; N],
    have: M<L>,
    x: [F<L>; N],
    u_prev: F<L>,
    plant: LanePlant<L>,
    // statistics (the sample counts are the same in every live lane)
    window_mean: F<L>,
    window_m2: F<L>,
    sum_y2: F<L>,
    sum_u2: F<L>,
    counts: Counts<L>,
    alive: M<L>,
    out: [Option<LaneOut>; L],
    noise: Vec<Rng>,
    probe: Vec<Rng>,
    warm: Vec<Warm>,
    /// The held-design test's workspace (`2N × 2N`), shared by the lanes.
    loop_ws: LoopWorkspace,
}

impl<const L: usize, const N: usize, const D: usize, const P: usize, const DELTA: bool> Block<L, N, D, P, DELTA> {
    pub(crate) fn new(s: &Setup, plant: &PlantSpec, seeds: &[u64; L]) -> Self {
        const { assert!(D == 2 * N && P == D * (D - 1) / 2) };
        let mut theta = [F::zero(); D];
        for (t, v) in theta.iter_mut().zip(&s.theta0) {
            *t = F::splat(*v);
        }
        Block {
            est: Est { u: [F::zero(); P], dg: [F::splat(s.p0); D], theta, hist: [F::zero(); D], trace: F::splat(s.trace0), nst: [0; L] },
            fcol: [F::zero(); N],
            g: [F::zero(); N],
            kp: [F::zero(); N],
            l: [F::zero(); N],
            have: M::splat(false),
            x: [F::zero(); N],
            u_prev: F::zero(),
            plant: LanePlant::new(plant),
            window_mean: F::zero(),
            window_m2: F::zero(),
            sum_y2: F::zero(),
            sum_u2: F::zero(),
            counts: Counts {
                small_hg: [0; L],
                riccati_failed: [0; L],
                unstable_zero: [0; L],
                ringing_zero: [0; L],
                saturated: [0; L],
                nonfinite_control: [0; L],
                fallback: [0; L],
                open_loop: [0; L],
                fragile_design: [0; L],
            },
            alive: M::splat(true),
            out: [const { None }; L],
            noise: seeds.iter().map(|s| Rng::new(*s)).collect(),
            probe: seeds.iter().map(|s| Rng::new(s ^ crate::rng::PROBE_SEED_XOR)).collect(),
            warm: (0..L).map(|_| Warm::new(N)).collect(),
            loop_ws: LoopWorkspace::new(2 * N),
        }
    }

    /// Put the estimator of lane `l` back as it was in `s`.
    fn restore(&mut self, s: &Est<L, D, P>, l: usize) {
        for (a, b) in self.est.u.iter_mut().zip(&s.u) {
            a.0[l] = b.0[l];
        }
        for (a, b) in self.est.dg.iter_mut().zip(&s.dg) {
            a.0[l] = b.0[l];
        }
        for (a, b) in self.est.theta.iter_mut().zip(&s.theta) {
            a.0[l] = b.0[l];
        }
        for (a, b) in self.est.hist.iter_mut().zip(&s.hist) {
            a.0[l] = b.0[l];
        }
        self.est.trace.0[l] = s.trace.0[l];
        self.est.nst[l] = s.nst[l];
    }

    /// `Estimator::update(y, u_prev)` for RLS, `nc = 0`, `na = nb = N`, lane by lane.
    #[inline(always)]
    fn estimator_update(&mut self, s: &Setup, y: F<L>, up: F<L>) {
        let valid = y.is_finite() & up.is_finite();
        // regressor φ[t] and regressand z
        let mut phi = [F::zero(); D];
        let z = if !DELTA {
            phi = self.est.hist;
            phi[N] = up;
            y
        } else {
            let it = s.inv_ts;
            let mut w = [F::zero(); D];
            for i in 0..N {
                w[i] = self.est.hist[N - 1 - i];
            }
            w[N] = -y;
            let (py, pu) = phi.split_at_mut(N);
            let z = -diffs(&mut w[..N + 1], it, py);
            for i in 0..N - 1 {
                w[i] = self.est.hist[N + 1 + (N - 2 - i)];
            }
            w[N - 1] = up;
            diffs(&mut w[..N], it, pu);
            z
        };
        let eps = z - dot(&phi, &self.est.theta);
        // 1/λ_eff (Estimator::inv_lam)
        let inv_lam = if s.lambda < 1.0 {
            let inactive = self.est.trace.lt(F::splat(s.trace_thr));
            if inactive.all() {
                F::splat(s.inv_lambda)
            } else {
                let mut r = [0.0; L];
                for l in 0..L {
                    r[l] = if inactive.get(l) {
                        s.inv_lambda
                    } else {
                        1.0 / (self.est.trace.0[l] / s.max_trace).clamp(s.lambda, 1.0)
                    };
                }
                F(r)
            }
        } else {
            F::splat(1.0)
        };
        // Bierman U-D update, the estimator's own two halves: f = Uᵀh and the α_j, then
        // (past the finiteness test, which here masks lanes) the factors and the gain
        let h = &phi;
        let (mut f, mut alph, mut ralph, mut kb) = ([F::zero(); D], [F::zero(); D], [F::zero(); D], [F::zero(); D]);
        let alpha = ud_gain(D, &self.est.u, &self.est.dg, &mut f, &mut alph, h, inv_lam);
        let ok = valid & eps.is_finite() & alpha.is_finite();
        let drop = !ok & self.alive;
        let saved = if drop.any() { Some(self.est) } else { None }; // copied only when a lane drops the update
        let ralpha = ud_factors(D, &mut self.est.u, &mut self.est.dg, &f, &mut kb, &alph, &mut ralph, inv_lam);
        // tr P, carried (λ < 1), recomputed from the factors every 256 samples
        if s.lambda < 1.0 {
            let mut resync = false;
            for l in 0..L {
                self.est.nst[l] += 1;
                resync |= self.est.nst[l] >= 256;
            }
            let carried = self.est.trace * inv_lam - dot(&kb, &kb) * ralpha;
            if resync {
                let tr = trace_ud(D, &self.est.u, &self.est.dg);
                for l in 0..L {
                    if self.est.nst[l] >= 256 {
                        self.est.nst[l] = 0;
                        self.est.trace.0[l] = tr.0[l];
                    } else {
                        self.est.trace.0[l] = carried.0[l];
                    }
                }
            } else {
                self.est.trace = carried;
            }
        }
        // θ̂[t] = θ̂[t-1] + K ε
        let step = eps / alpha;
        let old = self.est.theta;
        let mut finite = M::splat(true);
        for i in 0..D {
            self.est.theta[i] = self.est.theta[i] + kb[i] * step;
            finite = finite & self.est.theta[i].is_finite();
        }
        if (!finite & self.alive).any() {
            for i in 0..D {
                self.est.theta[i] = finite.select(self.est.theta[i], old[i]);
            }
        }
        // history (estimate::push_history), ε̄ = 0 for ARX
        let mut nxt = [F::zero(); D];
        nxt[0] = -y;
        nxt[1..N].copy_from_slice(&self.est.hist[..N - 1]);
        nxt[N] = F::zero();
        if N > 1 {
            nxt[N + 1] = up;
            nxt[N + 2..D].copy_from_slice(&self.est.hist[N + 1..D - 1]);
        }
        self.est.hist = nxt;
        if let Some(sv) = saved {
            for l in 0..L {
                if drop.get(l) {
                    self.restore(&sv, l);
                }
            }
        }
    }

    /// `Controller::redesign` + the swap, cheap control (ρ = 0).
    #[inline(always)]
    fn redesign(&mut self, s: &Setup) {
        let mut finite = M::splat(true);
        for t in &self.est.theta {
            finite = finite & t.is_finite();
        }
        let bad = !finite & self.alive;
        if bad.any() {
            // a non-finite estimate (unreachable: the estimator keeps θ̂ finite): hand
            // the seed to the scalar engine
            for l in 0..L {
                if bad.get(l) {
                    self.alive.set(l, false);
                    self.out[l] = Some(LaneOut::Scalar);
                }
            }
        }
        let mut fcol = [F::zero(); N];
        let mut g = [F::zero(); N];
        let mut kp = [F::zero(); N];
        for i in 0..N {
            let a = self.est.theta[i];
            fcol[i] = -a;
            g[i] = self.est.theta[N + i];
            kp[i] = s.c_model[i] - a; // k_p = c - a (38)
        }
        let hg = if DELTA { s.ts * g[0] } else { g[0] };
        let small = !hg.abs().ge(F::splat(s.hg_min)) | hg.eq(F::zero());
        // the scalar test's order: the disc of ringing_limit first, then the stability region
        let (unstable, ringing) = if s.ringing_limit < 1.0 {
            let (c, r) = ringing_disc(s.ringing_limit);
            let outside = !small & !zeros_in_disc::<L, N, DELTA>(&g, s.ts, c, r);
            let zs = zeros_stable::<L, N, DELTA>(&g, s.ts);
            (outside & !zs, outside & zs)
        } else {
            (!small & !zeros_stable::<L, N, DELTA>(&g, s.ts), M::splat(false))
        };
        let not_cancellable = unstable | ringing;
        let mut accept = !small & !not_cancellable;
        let mut l = [F::zero(); N];
        l[0] = -1.0 / hg;
        if small.any() {
            small.count_into(&mut self.counts.small_hg);
        }
        if not_cancellable.any() {
            unstable.count_into(&mut self.counts.unstable_zero);
            ringing.count_into(&mut self.counts.ringing_zero);
            if s.nmp_rho > 0.0 {
                // the LQ gain for ρ = nmp_rho, lane by lane (warm DARE)
                for lane in 0..L {
                    if !(not_cancellable.get(lane) && self.alive.get(lane)) {
                        continue;
                    }
                    let mut fc = [0.0; N];
                    let mut gg = [0.0; N];
                    let mut ck = [0.0; N];
                    let mut row = [0.0; N];
                    for i in 0..N {
                        fc[i] = fcol[i].0[lane];
                        gg[i] = g[i].0[lane];
                        ck[i] = kp[i].0[lane];
                    }
                    let ok = by_order!(N, lq_row, (&fc, &gg, s.delta_ts, s.nmp_rho, &mut self.warm[lane], &mut row));
                    if !ok {
                        self.counts.riccati_failed[lane] += 1;
                    } else if !self.robust(s, (&fc, &gg, &ck), &row) {
                        self.counts.fragile_design[lane] += 1;
                    } else {
                        accept.set(lane, true);
                        for i in 0..N {
                            l[i].0[lane] = row[i];
                        }
                    }
                }
            }
        }
        // a refused design with one in place: the policy's hold, fallback or open loop,
        // lane by lane with the scalar kernels
        let refused = self.have & !accept & self.alive;
        let mut open = M::splat(false);
        if refused.any() {
            for lane in 0..L {
                if refused.get(lane) {
                    match self.refuse_lane(s, lane, (&fcol, &g, &kp), &mut l) {
                        Verdict::Fallback => accept.set(lane, true),
                        Verdict::OpenLoop => open.set(lane, true),
                        Verdict::Hold | Verdict::Accept => {}
                    }
                }
            }
        }
        if accept.all() {
            self.fcol = fcol;
            self.g = g;
            self.kp = kp;
            self.l = l;
        } else {
            for i in 0..N {
                self.fcol[i] = accept.select(fcol[i], self.fcol[i]);
                self.g[i] = accept.select(g[i], self.g[i]);
                self.kp[i] = accept.select(kp[i], self.kp[i]);
                self.l[i] = accept.select(l[i], self.l[i]);
            }
        }
        self.have = (self.have | accept) & !open;
        if open.any() {
            for xi in self.x.iter_mut() {
                *xi = open.select(F::zero(), *xi);
            }
        }
    }

    /// The refusal policy of [`crate::adaptive::safeguard`] for lane `lane`, whose
    /// candidate (`fcol`, `g`, `kp`) was refused while a design is in place: hold the
    /// design while it stabilises the candidate's model, else the fallback (the LQ gain
    /// of `nmp_rho`, its row written into `l`) once its own loop is checked stable, else
    /// the open loop (the lane's warm start cleared; the caller drops its design).
    #[cold]
    #[inline(never)]
    fn refuse_lane(&mut self, s: &Setup, lane: usize, cand: (&[F<L>; N], &[F<L>; N], &[F<L>; N]), l: &mut [F<L>; N]) -> Verdict {
        let at = |v: &[F<L>; N]| -> [f64; N] { std::array::from_fn(|i| v[i].0[lane]) };
        let (fc, gg, ck) = (at(cand.0), at(cand.1), at(cand.2));
        let (hf, hg, hk, hl) = (at(&self.fcol), at(&self.g), at(&self.kp), at(&self.l));
        let held = LawGains { fcol: &hf, g: &hg, kp: &hk, cheap: false, linv: &[], l: &hl };
        if law_loop_stable((&fc, &gg), &held, s.delta_ts, false, &mut self.loop_ws) {
            return Verdict::Hold;
        }
        let mut row = [0.0; N];
        let ok = s.nmp_rho > 0.0
            && by_order!(N, lq_row, (&fc, &gg, s.delta_ts, s.nmp_rho, &mut self.warm[lane], &mut row))
            && {
                let fb = LawGains { fcol: &fc, g: &gg, kp: &ck, cheap: false, linv: &[], l: &row };
                law_loop_stable((&fc, &gg), &fb, s.delta_ts, false, &mut self.loop_ws)
            }
            && self.robust(s, (&fc, &gg, &ck), &row);
        if ok {
            self.counts.fallback[lane] += 1;
            for i in 0..N {
                l[i].0[lane] = row[i];
            }
            Verdict::Fallback
        } else {
            self.counts.open_loop[lane] += 1;
            self.warm[lane].clear();
            Verdict::OpenLoop
        }
    }

    /// Does one lane's LQ law `row` of the model (`fcol`, `g`, `kp`) keep the gain margin
    /// of the scalar engine's detuned designs ([`law_loop_robust`])?
    #[cold]
    #[inline(never)]
    fn robust(&mut self, s: &Setup, cand: (&[f64; N], &[f64; N], &[f64; N]), row: &[f64; N]) -> bool {
        let (fc, gg, ck) = cand;
        let law = LawGains { fcol: fc, g: gg, kp: ck, cheap: false, linv: &[], l: row };
        law_loop_robust((fc, gg), &law, s.delta_ts, false, &mut self.loop_ws)
    }

    /// `Controller::step(y)` for all lanes; `probe` is the warm-up input when it applies.
    #[inline(always)]
    fn step(&mut self, s: &Setup, y: F<L>, probe: Option<F<L>>) -> F<L> {
        self.estimator_update(s, y, self.u_prev);
        self.redesign(s);
        // filter and control law
        let x0 = self.x[0];
        let yt = y - x0;
        let mut m = [F::zero(); N];
        for i in 0..N {
            let next = if i + 1 < N { self.x[i + 1] } else { F::zero() };
            let fx = self.fcol[i] * x0 + next;
            m[i] = if DELTA { self.x[i] + s.ts * (fx + self.kp[i] * yt) } else { fx + self.kp[i] * yt };
        }
        let mut u = self.have.select(na_dot(&self.l, &m), F::zero());
        if let Some(p) = probe {
            u = p;
        }
        let nonfinite = !u.is_finite();
        if nonfinite.any() {
            nonfinite.count_into(&mut self.counts.nonfinite_control);
            u = nonfinite.select(F::zero(), u);
            for xi in self.x.iter_mut() {
                *xi = nonfinite.select(F::zero(), *xi);
            }
        }
        if let Some(mx) = s.u_max {
            let clip = u.abs().gt(F::splat(mx));
            if clip.any() {
                clip.count_into(&mut self.counts.saturated);
                u = clip.select(u.clamp(-mx, mx), u);
            }
        }
        // x̂[t+1|t] = m + g u  (3), or m + Ts gδ u  (22)
        let mut bad = M::splat(false);
        for i in 0..N {
            let xn = if DELTA { m[i] + s.ts * self.g[i] * u } else { m[i] + self.g[i] * u };
            self.x[i] = self.have.select(xn, self.x[i]);
            bad = bad | !self.x[i].is_finite();
        }
        let bad = bad & self.have;
        if bad.any() {
            bad.count_into(&mut self.counts.nonfinite_control);
            for xi in self.x.iter_mut() {
                *xi = bad.select(F::zero(), *xi);
            }
        }
        self.u_prev = u;
        u
    }

    /// Run the block to the end (or until every lane has stopped).
    #[inline(always)]
    pub(crate) fn run(mut self, s: &Setup, cancel: &AtomicBool) -> Result<[LaneOut; L]> {
        let mut ebuf = [[0.0f64; L]; NOISE_BLOCK];
        for k in 0..s.n_samples {
            if k & 0xFFFF == 0xFFFF && cancel.load(Ordering::Relaxed) {
                return Err(Error::Interrupted);
            }
            let j = k % NOISE_BLOCK;
            if j == 0 {
                let cnt = NOISE_BLOCK.min(s.n_samples - k);
                for l in 0..L {
                    if self.alive.get(l) {
                        let r = &mut self.noise[l];
                        for row in ebuf[..cnt].iter_mut() {
                            row[l] = s.sigma * r.normal();
                        }
                    }
                }
            }
            let t = k + 1;
            let e = F(ebuf[j]);
            let y = self.plant.output(e);
            let probe = (t <= s.warmup).then(|| {
                let mut p = [0.0; L];
                for (pl, r) in p.iter_mut().zip(self.probe.iter_mut()) {
                    *pl = s.excitation * r.normal();
                }
                F(p)
            });
            let u = self.step(s, y, probe);
            self.plant.push_input(u);
            // statistics, or the end of a lane that diverged at t
            // |u| too, as the scalar engine: u² beyond 1e154 would make ms_u infinite
            let fine = y.abs().le(F::splat(DIVERGED)) & u.abs().le(F::splat(DIVERGED));
            let died = !fine & self.alive;
            if died.any() {
                for l in 0..L {
                    if died.get(l) {
                        let inf = vec![f64::INFINITY];
                        self.out[l] = Some(LaneOut::Done(crate::montecarlo::SeedResult {
                            var: inf.clone(),
                            ms: inf.clone(),
                            ms_u: inf,
                            safeguards: self.counts.lane(l),
                            diverged_at: Some(t as u64),
                        }));
                    }
                }
                self.alive = self.alive & fine;
                if !self.alive.any() {
                    break;
                }
            }
            self.sum_y2 = self.sum_y2 + y * y;
            self.sum_u2 = self.sum_u2 + u * u;
            if t >= s.window.0 && t <= s.window.1 {
                let wn = (t + 1 - s.window.0) as u64;
                let d = y - self.window_mean;
                self.window_mean = self.window_mean + d / wn as f64;
                self.window_m2 = self.window_m2 + d * (y - self.window_mean);
            }
        }
        let n = s.n_samples as f64;
        let wn = (s.window.1 + 1 - s.window.0) as f64;
        let mut out = self.out;
        for (l, o) in out.iter_mut().enumerate() {
            if o.is_none() {
                *o = Some(LaneOut::Done(crate::montecarlo::SeedResult {
                    var: vec![self.window_m2.0[l] / wn],
                    ms: vec![self.sum_y2.0[l] / n],
                    ms_u: vec![self.sum_u2.0[l] / n],
                    safeguards: self.counts.lane(l),
                    diverged_at: None,
                }));
            }
        }
        Ok(out.map(|o| o.expect("every lane has a result")))
    }
}
