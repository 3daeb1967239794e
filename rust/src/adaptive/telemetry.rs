//! What the adaptive loop reports besides its statistics (`docs/robustness.md`): the
//! safeguard *events* (one per firing, with the sample and the value that triggered
//! it), the alarms of a run (bursting, covariance wind-up), and the *frozen loop* of the
//! current design — the linear compensator `y → u` the controller applies while its
//! design is held, and the model it was designed from — from which the margins of the
//! loop are computed sample by sample.
//!
//! Nothing here runs in the per-sample path unless it was asked for: an event is
//! written only when a safeguard fires (a rare path), alarms and telemetry rows only in
//! a run that asked for them.

use nalgebra::DMatrix;

use super::design::Design;

/// What an [`Event`] records: a safeguard that fired (the names of
/// [`super::Safeguards::named`]) or an alarm of the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EventKind {
    /// `|HĜ|` (`σ_min`, `cond`, or `B̂(1)` towards a set point) too small.
    SmallHg,
    /// A Riccati solve failed or gave a non-finite gain.
    RiccatiFailed,
    /// `θ̂` not finite.
    NonfiniteEstimate,
    /// The estimated zeros are outside the stability region.
    UnstableZero,
    /// The estimated zeros are stable but poorly damped near `z = -1`.
    RingingZero,
    /// The estimated `Ĉ` has zeros outside the unit circle.
    UnstableNoiseModel,
    /// `|u| > u_max`: the input was clipped.
    Saturated,
    /// `u` or the filter state came out non-finite.
    NonfiniteControl,
    /// The continuous design's sampled loop is not stable.
    UnstableLoop,
    /// The fallback design replaced a refused one.
    Fallback,
    /// No design stabilises the current model: the loop was opened.
    OpenLoop,
    /// A detuned design stabilised its model only without gain margin.
    FragileDesign,
    /// Alarm: `|y − ȳ|` above `k σ` after the warm-up (the start of a burst).
    Burst,
    /// Alarm: `tr P` grew by the wind-up factor over its running geometric mean (the
    /// estimator forgets with nothing to replace what it forgets).
    CovarianceWindup,
}

impl EventKind {
    /// Every kind, in the order of [`EventKind::name`]'s codes.
    pub const ALL: [EventKind; 14] = [
        EventKind::SmallHg,
        EventKind::RiccatiFailed,
        EventKind::NonfiniteEstimate,
        EventKind::UnstableZero,
        EventKind::RingingZero,
        EventKind::UnstableNoiseModel,
        EventKind::Saturated,
        EventKind::NonfiniteControl,
        EventKind::UnstableLoop,
        EventKind::Fallback,
        EventKind::OpenLoop,
        EventKind::FragileDesign,
        EventKind::Burst,
        EventKind::CovarianceWindup,
    ];

    /// The name the Python layer uses: the safeguard count's name, or the alarm's.
    pub fn name(self) -> &'static str {
        match self {
            EventKind::SmallHg => "small_hg",
            EventKind::RiccatiFailed => "riccati_failed",
            EventKind::NonfiniteEstimate => "nonfinite_estimate",
            EventKind::UnstableZero => "unstable_zero",
            EventKind::RingingZero => "ringing_zero",
            EventKind::UnstableNoiseModel => "unstable_noise_model",
            EventKind::Saturated => "saturated",
            EventKind::NonfiniteControl => "nonfinite_control",
            EventKind::UnstableLoop => "unstable_loop",
            EventKind::Fallback => "fallback",
            EventKind::OpenLoop => "open_loop",
            EventKind::FragileDesign => "fragile_design",
            EventKind::Burst => "burst",
            EventKind::CovarianceWindup => "covariance_windup",
        }
    }
}

/// One safeguard firing or alarm: the 1-based sample `t`, what fired, and the value
/// that triggered it (NaN where no single number did; [`EventLog`] lists them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    /// The 1-based sample.
    pub t: u64,
    /// What fired.
    pub kind: EventKind,
    /// The value that triggered it.
    pub value: f64,
}

/// The events of a controller: the last [`EventLog::RECENT`] by default (a ring), or,
/// in a run that records them, every event up to a cap (those beyond it counted in
/// [`EventLog::dropped`]). Not part of the controller's stored state.
///
/// The values: `small_hg` the number compared with `hg_min` (`|h ĝ|`, `σ_min(HĜ)` — also
/// when a `p × p` `HĜ` was refused for its condition number —, or `|B̂(1)|`; NaN when a
/// model behind a dead time was not finite); `unstable_zero` / `ringing_zero` the largest modulus of the estimated
/// zeros in the `z`-plane (continuous formulation: the largest real part of the
/// zeros of `β̂(γ)`); `saturated` the largest `|u_i|` before clipping; `burst`
/// `|y − ȳ| / σ`; `covariance_windup` `tr P` over its running geometric mean
/// ([`Alarms::windup`]); NaN for the others.
#[derive(Clone, Debug)]
pub struct EventLog {
    /// The events; in ring mode the oldest is at `head` once the ring is full.
    buf: Vec<Event>,
    head: usize,
    cap: usize,
    ring: bool,
    dropped: u64,
}

impl Default for EventLog {
    fn default() -> Self {
        EventLog { buf: Vec::with_capacity(Self::RECENT), head: 0, cap: Self::RECENT, ring: true, dropped: 0 }
    }
}

impl EventLog {
    /// How many events a controller keeps by default (the most recent).
    pub const RECENT: usize = 64;

    /// Keep no events (the firings are counted in [`EventLog::dropped`]): no event
    /// allocates or computes its value.
    pub fn off(&mut self) {
        *self = EventLog { buf: Vec::new(), head: 0, cap: 0, ring: false, dropped: self.dropped };
    }

    /// Whether events are kept (their values are computed only then).
    pub fn keeps(&self) -> bool {
        self.cap > 0
    }

    /// Keep every event from now on, up to `cap` (then count them only in
    /// [`EventLog::dropped`]); the events kept so far stay, up to `cap`.
    pub fn record_all(&mut self, cap: usize) {
        let mut kept = self.take();
        kept.truncate(cap);
        *self = EventLog { buf: kept, head: 0, cap, ring: false, dropped: 0 };
    }

    /// Add an event.
    #[inline]
    pub fn push(&mut self, t: u64, kind: EventKind, value: f64) {
        let e = Event { t, kind, value };
        if self.buf.len() < self.cap {
            self.buf.push(e);
        } else if self.ring {
            // the ring is full: overwrite the oldest
            self.buf[self.head] = e;
            self.head = if self.head + 1 == self.cap { 0 } else { self.head + 1 };
            self.dropped += 1;
        } else {
            self.dropped += 1;
        }
    }

    /// The events kept, oldest first.
    pub fn events(&self) -> impl ExactSizeIterator<Item = &Event> {
        let (newer, older) = self.buf.split_at(self.head);
        older.iter().chain(newer.iter()).collect::<Vec<_>>().into_iter()
    }

    /// Events not kept: beyond the cap of a recording, or pushed out of the ring.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Events added so far, kept or not (since the log was last cleared or switched).
    pub fn pushed(&self) -> u64 {
        self.buf.len() as u64 + self.dropped
    }

    /// Move the events out, oldest first (the log keeps its mode, empty).
    pub fn take(&mut self) -> Vec<Event> {
        let mut v = std::mem::take(&mut self.buf);
        v.rotate_left(self.head);
        self.head = 0;
        if self.ring {
            self.buf.reserve(self.cap);
        }
        v
    }
}

/// The alarms of a run (`0` turns one off).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Alarms {
    /// `burst`: after the warm-up, `|y_i − ȳ_i| > burst · σ_i` with `ȳ`, `σ` the
    /// running mean and standard deviation of `y_i` (of `y − r` towards a set point)
    /// over the variance window so far (from its 30th sample). One event per burst:
    /// it ends when every channel is back within the bound.
    pub burst: f64,
    /// `covariance_windup`: after the warm-up, `tr P` above `windup` times its running
    /// geometric mean `exp(m)`, `m ← m + (ln tr P − m) / min(k, 10/(1 − λ))` at the
    /// `k`-th sample after the warm-up (the mean of all of them for `λ = 1`), the test
    /// made before the update; one event per episode, which ends when the ratio falls
    /// below `√windup`.
    pub windup: f64,
}

impl Alarms {
    /// No alarm.
    pub const NONE: Alarms = Alarms { burst: 0.0, windup: 0.0 };

    /// Whether any alarm is on.
    pub fn any(&self) -> bool {
        self.burst > 0.0 || self.windup > 0.0
    }
}

/// The running state of the alarms of one run.
#[derive(Clone, Debug)]
pub(crate) struct AlarmState {
    pub(crate) spec: Alarms,
    in_burst: bool,
    /// The running mean of `ln tr P`, over `count` samples, averaging over at most
    /// `horizon` (`10/(1 − λ)`).
    log_mean: f64,
    count: f64,
    horizon: f64,
    in_windup: bool,
}

impl AlarmState {
    pub(crate) fn new(spec: Alarms, forgetting: f64) -> Self {
        let horizon = if forgetting < 1.0 { 10.0 / (1.0 - forgetting) } else { f64::INFINITY };
        AlarmState { spec, in_burst: false, log_mean: 0.0, count: 0.0, horizon, in_windup: false }
    }

    /// The burst test of sample `t` on the deviations `dev` (`|y_i − ȳ_i| / σ_i`, NaN
    /// while there are too few samples for `σ`).
    pub(crate) fn burst(&mut self, t: u64, dev: f64, log: &mut EventLog) {
        if !(self.spec.burst > 0.0) || dev.is_nan() {
            return;
        }
        let above = dev > self.spec.burst;
        if above && !self.in_burst {
            log.push(t, EventKind::Burst, dev);
        }
        self.in_burst = above;
    }

    /// The wind-up test of sample `t` after the warm-up, on `tr P`.
    pub(crate) fn windup(&mut self, t: u64, trace: f64, log: &mut EventLog) {
        if !(self.spec.windup > 0.0) || !trace.is_finite() {
            return;
        }
        let lt = trace.ln();
        let ratio = if self.count == 0.0 { 1.0 } else { (lt - self.log_mean).exp() };
        self.count += 1.0;
        self.log_mean += (lt - self.log_mean) / self.count.min(self.horizon);
        if !self.in_windup && ratio > self.spec.windup {
            self.in_windup = true;
            log.push(t, EventKind::CovarianceWindup, ratio);
        } else if self.in_windup && ratio < self.spec.windup.sqrt() {
            self.in_windup = false;
        }
    }
}

/// The frozen loop of a design: the model it was designed from and the compensator
/// it applies, as long as neither the estimate nor the design changes — all in shift
/// units (`F = I + Ts Fδ`, `G = Ts Gδ` for a delta or continuous model), `H = [I 0 …]`.
///
/// The compensator is `ξ⁺ = A ξ + B y`, `u = C ξ + D y` (positive feedback as the
/// controller applies it; `u = -K y` with `K = (A, B, -C, -D)`):
/// - filter law (11)/(20): `m = (F − Kp H) ξ + Kp y`, `u = L m`, `ξ⁺ = m + G u`;
/// - predictor law (16): `u = L F ξ`, `ξ⁺ = (F − Kp H) ξ + Kp y + G u`;
/// - continuous, the ZOH `(Φ, Γ)` of (31): `u = Kc ξ`, `ξ⁺ = Φ ξ + Γ y`, or, read
///   after the update (`zoh-direct`), `u = Kc (Φ ξ + Γ y)`;
///
/// with `L` the law's row (`[-(HG)⁻¹ 0 …]` for cheap control). The set point's steady
/// state and the offset term shift `u` and `ξ` by constants, not this linear part.
#[derive(Clone, Debug, PartialEq)]
pub struct FrozenLoop {
    /// States, `(order + delay) p`.
    pub n: usize,
    /// Channels.
    pub p: usize,
    /// The model's `F` (`n × n`, row-major).
    pub f: Vec<f64>,
    /// The model's `G` (`n × p`).
    pub g: Vec<f64>,
    /// The compensator's `A` (`n × n`).
    pub a: Vec<f64>,
    /// The compensator's `B` (`n × p`).
    pub b: Vec<f64>,
    /// The compensator's `C` (`p × n`).
    pub c: Vec<f64>,
    /// The compensator's `D` (`p × p`).
    pub d: Vec<f64>,
    /// The predictor gain `Kp` in shift units (`n × p`) of the shift and delta laws,
    /// whose Kalman filter loop `H (zI − F)⁻¹ Kp` (14)/(19) is the loop that LTR
    /// recovers; zeros for the continuous compensator.
    pub kp: Vec<f64>,
    /// The continuous formulation's design (section 6) in its own units, `ẋ = Fc x +
    /// Gc u`, `y = H x`: `Fc` (`n × n`), `Gc` (`n × p`), `Kc` (33) (`p × n`) and `Kf`
    /// (36) (`n × p`), whose filter loop `H (sI − Fc)⁻¹ Kf` is the target of the
    /// continuous compensator (31); empty for the shift and delta laws.
    pub fc: Vec<f64>,
    /// `Gc` (`n × p`), see [`FrozenLoop::fc`].
    pub gc: Vec<f64>,
    /// `Kc` (`p × n`), see [`FrozenLoop::fc`].
    pub kc: Vec<f64>,
    /// `Kf` (`n × p`), see [`FrozenLoop::fc`].
    pub kf: Vec<f64>,
    /// The continuous formulation holds its fallback design (`docs/conventions.md`,
    /// "Safeguards"): the discrete LQ compensator, whose `Kc` and `Kf` (what the hybrid
    /// simulation integrates) are not those of (33) and (36).
    pub fallback: bool,
}

/// The law of a frozen loop: the filter law, the predictor law, or the continuous
/// compensator read before (`false`) or after (`true`) its update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FrozenLaw {
    Filter,
    Predictor,
    Compensator { reads_after_update: bool },
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.len());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

impl Design {
    /// The frozen loop of this design ([`FrozenLoop`]); `ts` the sampling period of a
    /// delta or continuous model (`None`: shift).
    pub(crate) fn frozen_loop(&self, law: FrozenLaw, ts: Option<f64>) -> FrozenLoop {
        let (p, nn) = (self.p, self.nn);
        let s = ts.unwrap_or(1.0);
        let f = self.shift_matrix(ts);
        let g = DMatrix::from_row_slice(nn, p, &self.g) * s;
        let mut h = DMatrix::<f64>::zeros(p, nn);
        for i in 0..p {
            h[(i, i)] = 1.0;
        }
        let mut kp_shift = vec![0.0; nn * p];
        let mut continuous = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
        let (a, b, c, d) = match law {
            FrozenLaw::Filter | FrozenLaw::Predictor => {
                let kp = DMatrix::from_row_slice(nn, p, &self.kp) * s;
                kp_shift = row_major(&kp);
                let l = DMatrix::from_fn(p, nn, |i, j| {
                    if self.cheap {
                        if j < p { self.linv[i * p + j] } else { 0.0 }
                    } else {
                        self.l[i * nn + j]
                    }
                });
                let fk = &f - &kp * &h; // F − Kp H
                if law == FrozenLaw::Filter {
                    let i_gl = DMatrix::identity(nn, nn) + &g * &l;
                    (&i_gl * &fk, &i_gl * &kp, &l * &fk, &l * &kp)
                } else {
                    let lf = &l * &f;
                    (&fk + &g * &lf, kp, lf, DMatrix::zeros(p, p))
                }
            }
            FrozenLaw::Compensator { reads_after_update } => {
                let phi = DMatrix::from_row_slice(nn, nn, &self.phi);
                let gam = DMatrix::from_row_slice(nn, p, &self.gam);
                let kc = DMatrix::from_row_slice(p, nn, &self.kc);
                continuous = [row_major(&self.shift_matrix(None)), self.g[..nn * p].to_vec(), self.kc[..p * nn].to_vec(), self.kf[..nn * p].to_vec()];
                if reads_after_update {
                    let (c, d) = (&kc * &phi, &kc * &gam);
                    (phi, gam, c, d)
                } else {
                    (phi, gam, kc, DMatrix::zeros(p, p))
                }
            }
        };
        FrozenLoop {
            n: nn,
            p,
            f: row_major(&f),
            g: row_major(&g),
            a: row_major(&a),
            b: row_major(&b),
            c: row_major(&c),
            d: row_major(&d),
            kp: kp_shift,
            fc: std::mem::take(&mut continuous[0]),
            gc: std::mem::take(&mut continuous[1]),
            kc: std::mem::take(&mut continuous[2]),
            kf: std::mem::take(&mut continuous[3]),
            fallback: self.fallback && matches!(law, FrozenLaw::Compensator { .. }),
        }
    }
}

/// The largest modulus of the roots of the matrix polynomial `Z1 xⁿ⁻¹ + … + Zn` (`n`
/// blocks `p × p`, row-major, in `z`), by the eigenvalues of its block companion
/// matrix; `f(root)` maps each root to the number compared (`|z|`, `|1 + Ts γ|`,
/// `Re γ`). NaN when `Z1` is singular or the eigenvalues do not converge; `-inf`
/// without roots (`n = 1`).
pub(crate) fn largest_root(blocks: &[f64], p: usize, map: impl Fn(nalgebra::Complex<f64>) -> f64) -> f64 {
    use nalgebra::Complex;
    let pp = p * p;
    let n = blocks.len() / pp;
    if n <= 1 {
        return f64::NEG_INFINITY;
    }
    // one channel, one or two roots: in closed form (the common orders, no allocation)
    if p == 1 && n <= 3 {
        let g0 = blocks[0];
        if g0 == 0.0 || !blocks.iter().all(|v| v.is_finite()) {
            return f64::NAN;
        }
        if n == 2 {
            return map(Complex::new(-blocks[1] / g0, 0.0));
        }
        let (h, q) = (-blocks[1] / (2.0 * g0), blocks[2] / g0); // z² − 2h z + q
        let disc = h * h - q;
        return if disc >= 0.0 {
            let r = disc.sqrt();
            map(Complex::new(h + r, 0.0)).max(map(Complex::new(h - r, 0.0)))
        } else {
            let r = (-disc).sqrt();
            map(Complex::new(h, r)).max(map(Complex::new(h, -r)))
        };
    }
    let z1 = DMatrix::from_row_slice(p, p, &blocks[..pp]);
    let Some(z1inv) = z1.try_inverse() else { return f64::NAN };
    let k = (n - 1) * p;
    let mut m = DMatrix::<f64>::zeros(k, k);
    for j in 1..n {
        let mj = -(&z1inv * DMatrix::from_row_slice(p, p, &blocks[j * pp..(j + 1) * pp]));
        for r in 0..p {
            for c in 0..p {
                m[(r, (j - 1) * p + c)] = mj[(r, c)];
            }
        }
    }
    for r in p..k {
        m[(r, r - p)] = 1.0;
    }
    if m.iter().any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    // a bounded QR iteration (the unbounded one need not end for every matrix)
    match nalgebra::Schur::try_new(m, f64::EPSILON, 100 * k.max(10)) {
        Some(s) => s.complex_eigenvalues().iter().map(|&z| map(z)).fold(f64::NEG_INFINITY, f64::max),
        None => f64::NAN,
    }
}

/// The telemetry of a run: a row every [`Telemetry::every`] samples, in columns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Telemetry {
    /// Samples between rows (the rows are at `t = k, 2k, …`).
    pub every: usize,
    /// States of each row's matrices.
    pub n: usize,
    /// Channels.
    pub p: usize,
    /// The 1-based sample of each row.
    pub t: Vec<u64>,
    /// The frozen loop of each row; `None` without a design (`u = 0`).
    pub loops: Vec<Option<FrozenLoop>>,
    /// `tr P` of the estimator's covariance (NaN without estimation).
    pub trace_p: Vec<f64>,
    /// `cond P = λmax / λmin`.
    pub cond_p: Vec<f64>,
    /// `λmin(P⁻¹) / T`: the smallest eigenvalue of the information matrix per sample
    /// of the estimator's memory `T = min(t, 1/(1 − λ))` — how well the recent
    /// regressors excite every direction of `θ`.
    pub excitation: Vec<f64>,
    /// `‖ε[t]‖₂`, the estimator's prediction error at the sample.
    pub eps: Vec<f64>,
}

impl Telemetry {
    pub(crate) fn new(every: usize, n: usize, p: usize) -> Self {
        Telemetry { every, n, p, ..Telemetry::default() }
    }

    /// Reserve `rows` rows; `false` when that does not fit in memory.
    pub(crate) fn reserve(&mut self, rows: usize) -> bool {
        let mut ok = self.t.try_reserve_exact(rows).is_ok() && self.loops.try_reserve_exact(rows).is_ok();
        for v in [&mut self.trace_p, &mut self.cond_p, &mut self.excitation, &mut self.eps] {
            ok = ok && v.try_reserve_exact(rows).is_ok();
        }
        ok
    }

    /// Append a row.
    pub(crate) fn push(&mut self, t: u64, frozen: Option<FrozenLoop>, stats: [f64; 4]) {
        self.t.push(t);
        self.loops.push(frozen);
        self.trace_p.push(stats[0]);
        self.cond_p.push(stats[1]);
        self.excitation.push(stats[2]);
        self.eps.push(stats[3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptive::{simulate, Config, ContinuousImpl, ControlLaw, Controller, Formulation, RecordSpec, Run};
    use crate::plant::ArmaxPlant;
    use crate::rng::Rng;

    /// `u` of the frozen compensator `(A, B, C, D)` on `ys` from `ξ = 0`, written out.
    fn run_frozen(fl: &FrozenLoop, ys: &[f64]) -> Vec<f64> {
        let (n, p) = (fl.n, fl.p);
        let mut xi = vec![0.0; n];
        let mut us = Vec::new();
        for y in ys.chunks(p) {
            for i in 0..p {
                let cx: f64 = (0..n).map(|j| fl.c[i * n + j] * xi[j]).sum();
                let dy: f64 = (0..p).map(|j| fl.d[i * p + j] * y[j]).sum();
                us.push(cx + dy);
            }
            let next: Vec<f64> = (0..n)
                .map(|r| (0..n).map(|j| fl.a[r * n + j] * xi[j]).sum::<f64>() + (0..p).map(|j| fl.b[r * p + j] * y[j]).sum::<f64>())
                .collect();
            xi = next;
        }
        us
    }

    /// A controller of a fixed estimate steps as its frozen loop says, in every law.
    #[test]
    fn the_frozen_loop_is_the_map_the_controller_applies() {
        let (a, b) = ([-1.2, 0.4], [0.1, 0.07]);
        let ts = 0.5;
        let (al, be, _) = crate::poly::shift_to_delta(&a, &b, &[], ts);
        let cases = [
            (Formulation::Shift, ControlLaw::Filter, 0.0, 0, ContinuousImpl::ZohDirect),
            (Formulation::Shift, ControlLaw::Predictor, 0.0, 0, ContinuousImpl::ZohDirect),
            (Formulation::Shift, ControlLaw::Filter, 0.1, 0, ContinuousImpl::ZohDirect),
            (Formulation::Shift, ControlLaw::Filter, 0.0, 2, ContinuousImpl::ZohDirect),
            (Formulation::Delta, ControlLaw::Filter, 0.0, 0, ContinuousImpl::ZohDirect),
            (Formulation::Delta, ControlLaw::Predictor, 0.1, 0, ContinuousImpl::ZohDirect),
            (Formulation::Delta, ControlLaw::Filter, 0.0, 1, ContinuousImpl::ZohDirect),
            (Formulation::Continuous, ControlLaw::Filter, 10.0, 0, ContinuousImpl::Zoh),
            (Formulation::Continuous, ControlLaw::Filter, 1e-3, 0, ContinuousImpl::ZohDirect),
        ];
        for (form, law, rho, delay, imp) in cases {
            let mut cfg = Config::new(form, ts, 2);
            let theta = if form == Formulation::Shift { [a, b].concat() } else { [al.clone(), be.clone()].concat() };
            cfg.theta0 = Some(theta);
            cfg.estimate = false;
            cfg.warmup = 0;
            cfg.rho = rho;
            cfg.controller = law;
            cfg.delay = delay;
            cfg.continuous_impl = imp;
            let mut ctl = Controller::new(cfg, 0).unwrap();
            ctl.step(&[0.0], &mut [0.0]); // designs; the state stays at zero
            let fl = ctl.frozen_loop().unwrap_or_else(|| panic!("{form:?} {law:?} rho {rho}: no design"));
            assert_eq!((fl.n, fl.p), (2 + delay, 1));
            let mut rng = Rng::new(5);
            let ys: Vec<f64> = (0..60).map(|_| rng.normal()).collect();
            let want = run_frozen(&fl, &ys);
            for (k, (y, w)) in ys.iter().zip(&want).enumerate() {
                let mut u = [0.0];
                ctl.step(&[*y], &mut u);
                assert!((u[0] - w).abs() <= 1e-9 * (1.0 + w.abs()), "{form:?} {law:?} rho {rho} d {delay} k {k}: {} vs {w}", u[0]);
            }
        }
    }

    /// Every count of a run is its events', kind by kind, and the values are what the
    /// docs say.
    #[test]
    fn events_are_the_counts_sample_by_sample() {
        // a non-minimum-phase plant (zero at 1.5): unstable_zero fires, with |z| near 1.5
        let mut plant = ArmaxPlant::new(&[-1.2, 0.4], &[0.1, -0.15], &[]).unwrap();
        let mut cfg = Config::new(Formulation::Shift, 0.5, 2);
        cfg.u_max = Some(2.0);
        let sigma = [0.3];
        let mut run = Run::seeded(3000, 11, &sigma);
        run.record = RecordSpec { events: 1 << 20, ..RecordSpec::trajectories(1) };
        let r = simulate(&mut plant, &cfg, &run, &mut || Ok(())).unwrap();
        assert_eq!(r.events_dropped, 0);
        for (name, count) in r.safeguards.named() {
            let n = r.events.iter().filter(|e| e.kind.name() == name).count() as u64;
            assert_eq!(n, count, "{name}");
        }
        assert!(r.safeguards.unstable_zero > 100, "{:?}", r.safeguards);
        // the value is the zero −b2/b1 of the estimate the design saw (θ̂ after the update at t)
        for e in r.events.iter().filter(|e| e.kind == EventKind::UnstableZero) {
            let th = &r.theta[(e.t as usize - 1) * 4..e.t as usize * 4];
            let zero = (th[3] / th[2]).abs();
            assert!((e.value - zero).abs() <= 1e-12 * zero, "{e:?} vs {zero}");
        }
        for e in r.events.iter().filter(|e| e.kind == EventKind::Saturated) {
            assert!(e.value > 2.0, "{e:?}");
        }
        assert!(r.events.windows(2).all(|w| w[0].t <= w[1].t));
        // a cap keeps the first events and counts the rest
        run.record = RecordSpec { events: 5, ..RecordSpec::trajectories(1) };
        let capped = simulate(&mut ArmaxPlant::new(&[-1.2, 0.4], &[0.1, -0.15], &[]).unwrap(), &cfg, &run, &mut || Ok(())).unwrap();
        assert_eq!(capped.events, r.events[..5]);
        assert_eq!(capped.events_dropped as usize, r.events.len() - 5);
    }

    #[test]
    fn largest_root_of_polynomials_and_matrix_polynomials() {
        // 1 z² − 3 z + 2 = (z − 1)(z − 2)
        assert!((largest_root(&[1.0, -3.0, 2.0], 1, |z| z.re.hypot(z.im)) - 2.0).abs() < 1e-12);
        assert_eq!(largest_root(&[1.0], 1, |z| z.re), f64::NEG_INFINITY);
        assert!(largest_root(&[0.0, 1.0], 1, |z| z.re).is_nan());
        // z² + 2 z + 5: −1 ± 2j, |z| = √5; the companion path agrees (order 3 of one channel)
        assert!((largest_root(&[1.0, 2.0, 5.0], 1, |z| z.re.hypot(z.im)) - 5f64.sqrt()).abs() < 1e-12);
        let cubic = [2.0, -3.0, -3.0, 2.0]; // 2 (z − 2)(z + 1)(z − 1/2)
        assert!((largest_root(&cubic, 1, |z| z.re.hypot(z.im)) - 2.0).abs() < 1e-9);
        assert!((largest_root(&[1.0, -0.5, 0.06], 1, |z| z.re) - 0.3).abs() < 1e-12);
        // diag(z − 0.5, z + 3): det zeros 0.5 and −3
        let blocks = [1.0, 0.0, 0.0, 1.0, -0.5, 0.0, 0.0, 3.0];
        assert!((largest_root(&blocks, 2, |z| z.re.hypot(z.im)) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_restored_state_keeps_the_controllers_event_log() {
        use crate::state::Stateful;
        let cfg = Config::new(Formulation::Shift, 0.5, 2);
        let mut src = Controller::new(cfg.clone(), 1).unwrap();
        let mut rng = Rng::new(2);
        for _ in 0..50 {
            src.step(&[rng.normal()], &mut [0.0]);
        }
        assert!(src.events().events().len() > 0);
        let mut off = Controller::new(cfg, 1).unwrap();
        off.events_mut().off();
        off.set_state(&src.state()).unwrap();
        assert!(!off.events().keeps() && off.events().events().len() == 0, "the log stays off");
        off.restore_state(&src.to_state().unwrap()).unwrap();
        assert!(!off.events().keeps());
    }

    #[test]
    fn recording_after_a_ring_keeps_at_most_the_cap() {
        let mut log = EventLog::default();
        for t in 0..100 {
            log.push(t, EventKind::Fallback, f64::NAN);
        }
        log.record_all(10);
        assert_eq!((log.events().len(), log.dropped()), (10, 0));
        assert_eq!(log.events().next().unwrap().t, 100 - EventLog::RECENT as u64);
        log.push(200, EventKind::OpenLoop, f64::NAN);
        assert_eq!((log.events().len(), log.dropped()), (10, 1));
    }

    #[test]
    fn a_ring_keeps_the_last_events() {
        let mut log = EventLog::default();
        for t in 0..100 {
            log.push(t, EventKind::Fallback, f64::NAN);
        }
        assert_eq!(log.events().len(), EventLog::RECENT);
        assert_eq!(log.events().next().unwrap().t, 100 - EventLog::RECENT as u64);
        assert_eq!(log.dropped(), 100 - EventLog::RECENT as u64);
    }
}
