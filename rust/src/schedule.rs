//! Time-varying plants: an ARMAX plant (37) whose coefficients follow a schedule.
//!
//! A [`Schedule`] is a list of keyframes `(t_k, θ_k)` — the coefficients
//! `θ = [a | b | c]` of (37) (one channel, or the `p × p` matrices in the storage of
//! [`crate::mimo::model`]) from sample `t_k` on — with
//!
//! * [`Interpolation::Step`]: `θ(t) = θ_k` for `t_k ≤ t < t_{k+1}` (a switched plant);
//! * [`Interpolation::Linear`]: `θ(t) = θ_k + (t − t_k) (θ_{k+1} − θ_k)/(t_{k+1} − t_k)`
//!   between keyframes, `θ_K` after the last;
//! * and optionally a [`Drift`]: a random walk `δ(t) = δ(t−1) + σ_d w(t)` (standard
//!   normal `w`, one per coefficient of `a` and `b`, from the drift's own seed) added to
//!   the scheduled `a` and `b`. A step that would make `A` unstable (or, if asked, `B`
//!   non-minimum-phase) is not taken: `δ(t) = δ(t−1)`.
//!
//! The coefficients depend on `t` alone, not on the loop: [`Walker`] produces them, the
//! [`Scheduled`] plant applies them before each output, and the Python layer records
//! the same path with a walker of its own.

use std::sync::Arc;

use crate::adaptive::design::block;
use crate::mimo::model::{block_companion, spectrum_inside, Region, SpectrumWorkspace};
use crate::plant::{ArmaxPlant, MimoArmaxPlant, Plant};
use crate::rng::Rng;
use crate::{poly, Error, Result};

/// How the coefficients move between keyframes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// Piecewise constant: the plant switches at each keyframe.
    Step,
    /// Linear in `t` between keyframes, constant after the last.
    Linear,
}

/// A random-walk drift of the coefficients of `a` and `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drift {
    /// Standard deviation `σ_d` of each coefficient's increment per sample.
    pub std: f64,
    /// Seed of the drift's own generator (independent of the plant noise).
    pub seed: u64,
    /// Refuse a step that makes `A` unstable.
    pub keep_stable: bool,
    /// Refuse a step that makes `B` non-minimum-phase (zeros of `B` on or outside the
    /// unit circle, or `B1` singular).
    pub keep_minimum_phase: bool,
}

/// The schedule of an ARMAX plant's coefficients (module docs).
#[derive(Clone, Debug)]
pub struct Schedule {
    p: usize,
    lens: [usize; 3],
    times: Vec<u64>,
    keys: Vec<Vec<f64>>,
    /// `(θ_{k+1} − θ_k)/(t_{k+1} − t_k)` of each segment (linear interpolation)
    slopes: Vec<Vec<f64>>,
    interpolation: Interpolation,
    drift: Option<Drift>,
}

impl Schedule {
    /// A schedule of `p`-channel ARMAX coefficients: keyframe `k` holds `(a, b, c)` from
    /// sample `times[k]` on (`times[0] = 0`, strictly increasing). Every keyframe has the
    /// same lengths of `a`, `b` and `c` (pad with zeros to the largest order), whole
    /// `p × p` matrices, `b` not empty.
    pub fn new(
        p: usize,
        times: Vec<u64>,
        keys: &[(Vec<f64>, Vec<f64>, Vec<f64>)],
        interpolation: Interpolation,
        drift: Option<Drift>,
    ) -> Result<Self> {
        if p == 0 {
            return Err(Error::InvalidValue("a schedule needs p >= 1 channels".into()));
        }
        if keys.is_empty() || keys.len() != times.len() {
            return Err(Error::Shape(format!(
                "a schedule needs at least one keyframe and one time per keyframe, got {} times and {} keyframes",
                times.len(),
                keys.len()
            )));
        }
        if times[0] != 0 {
            return Err(Error::InvalidValue(format!(
                "the first keyframe must be at t = 0 (the plant from the start), got t = {}",
                times[0]
            )));
        }
        if let Some(w) = times.windows(2).find(|w| w[1] <= w[0]) {
            return Err(Error::InvalidValue(format!(
                "keyframe times must increase strictly, got {} after {}",
                w[1], w[0]
            )));
        }
        let (a0, b0, c0) = &keys[0];
        let lens = [a0.len(), b0.len(), c0.len()];
        let pp = p * p;
        if lens.iter().any(|l| l % pp != 0) || lens[1] == 0 {
            return Err(Error::Shape(format!(
                "keyframe coefficients must be whole {p} x {p} matrices, b at least one; got lengths {lens:?}"
            )));
        }
        let mut flat = Vec::with_capacity(keys.len());
        for (k, (a, b, c)) in keys.iter().enumerate() {
            if [a.len(), b.len(), c.len()] != lens {
                return Err(Error::Shape(format!(
                    "keyframe {k} has coefficient lengths {:?}, keyframe 0 {lens:?}: pad every plant to the same orders",
                    [a.len(), b.len(), c.len()]
                )));
            }
            let v: Vec<f64> = a.iter().chain(b).chain(c).copied().collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite(format!("keyframe {k}'s coefficients contain NaN or infinity")));
            }
            flat.push(v);
        }
        if let Some(d) = drift {
            if !(d.std.is_finite() && d.std >= 0.0) {
                return Err(Error::InvalidValue(format!("the drift's standard deviation must be finite and >= 0, got {}", d.std)));
            }
        }
        let drift = drift.filter(|d| d.std > 0.0);
        let slopes = flat
            .windows(2)
            .zip(times.windows(2))
            .map(|(k, t)| {
                let dt = (t[1] - t[0]) as f64;
                k[0].iter().zip(&k[1]).map(|(x0, x1)| (x1 - x0) / dt).collect()
            })
            .collect();
        Ok(Schedule { p, lens, times, keys: flat, slopes, interpolation, drift })
    }

    /// The number of channels `p`.
    pub fn p(&self) -> usize {
        self.p
    }

    /// The lengths of `a`, `b`, `c` in the coefficient vector `[a | b | c]`.
    pub fn lens(&self) -> [usize; 3] {
        self.lens
    }

    /// The coefficients `(a, b, c)` of the first keyframe (the plant at `t = 0`).
    pub fn initial(&self) -> (&[f64], &[f64], &[f64]) {
        split(&self.keys[0], self.lens)
    }
}

fn split(v: &[f64], lens: [usize; 3]) -> (&[f64], &[f64], &[f64]) {
    let (a, rest) = v.split_at(lens[0]);
    let (b, c) = rest.split_at(lens[1]);
    (a, b, c)
}

/// The coefficients of a [`Schedule`], sample by sample.
#[derive(Clone, Debug)]
pub struct Walker {
    schedule: Arc<Schedule>,
    t: u64,
    k: usize,
    /// the next sample at which the coefficients change (`u64::MAX`: never)
    next: u64,
    theta: Vec<f64>,
    base: Vec<f64>,
    offset: Vec<f64>,
    proposal: Vec<f64>,
    rng: Rng,
    test: StabilityWorkspace,
}

impl Walker {
    /// The walker at `t = 0` (the first keyframe's coefficients).
    pub fn new(schedule: Arc<Schedule>) -> Self {
        let theta = schedule.keys[0].clone();
        let nd = schedule.lens[0] + schedule.lens[1];
        let seed = schedule.drift.map_or(0, |d| d.seed);
        let test = StabilityWorkspace::new(&schedule);
        let mut w = Walker {
            t: 0,
            k: 0,
            next: 0,
            base: theta.clone(),
            theta,
            offset: vec![0.0; nd],
            proposal: vec![0.0; nd],
            rng: Rng::new(seed),
            test,
            schedule,
        };
        w.next = w.next_change();
        w
    }

    /// The sample the coefficients are for (`0` before the first [`Walker::advance`]).
    pub fn t(&self) -> u64 {
        self.t
    }

    /// The coefficients `[a | b | c]` at sample [`Walker::t`].
    pub fn coefficients(&self) -> &[f64] {
        &self.theta
    }

    /// [`Walker::coefficients`] as `(a, b, c)`.
    pub fn split(&self) -> (&[f64], &[f64], &[f64]) {
        split(&self.theta, self.schedule.lens)
    }

    fn next_change(&self) -> u64 {
        let s = &*self.schedule;
        if s.drift.is_some() || (s.interpolation == Interpolation::Linear && self.k + 1 < s.times.len()) {
            self.t + 1
        } else {
            s.times.get(self.k + 1).copied().unwrap_or(u64::MAX)
        }
    }

    /// Move to the next sample; `true` when the coefficients changed.
    #[inline(always)]
    pub fn advance(&mut self) -> bool {
        self.t += 1;
        if self.t < self.next {
            return false;
        }
        self.update();
        true
    }

    #[inline(never)]
    fn update(&mut self) {
        let s = &*self.schedule;
        let t = self.t;
        while self.k + 1 < s.times.len() && s.times[self.k + 1] <= t {
            self.k += 1;
        }
        let k = self.k;
        // the scheduled coefficients: into `theta` directly without a drift, into `base` with one
        let out = if s.drift.is_some() { &mut self.base } else { &mut self.theta };
        match (s.interpolation, s.slopes.get(k)) {
            (Interpolation::Linear, Some(slope)) => {
                let dt = (t - s.times[k]) as f64;
                for ((b, x0), g) in out.iter_mut().zip(&s.keys[k]).zip(slope) {
                    *b = x0 + dt * g;
                }
            }
            _ => out.copy_from_slice(&s.keys[k]),
        }
        if let Some(d) = s.drift {
            let nd = self.offset.len();
            for (q, o) in self.proposal.iter_mut().zip(&self.offset) {
                *q = o + d.std * self.rng.normal();
            }
            self.theta[nd..].copy_from_slice(&self.base[nd..]);
            for (th, (b, q)) in self.theta[..nd].iter_mut().zip(self.base.iter().zip(&self.proposal)) {
                *th = b + q;
            }
            if self.test.accepts(s, &self.theta, d) {
                self.offset.copy_from_slice(&self.proposal);
            } else {
                for (th, (b, o)) in self.theta[..nd].iter_mut().zip(self.base.iter().zip(&self.offset)) {
                    *th = b + o;
                }
            }
        }
        self.next = self.next_change();
    }
}

/// Buffers of the drift's stability and minimum-phase tests.
#[derive(Clone, Debug)]
struct StabilityWorkspace {
    poly: Vec<f64>,
    ws: Vec<f64>,
    companion: Vec<f64>,
    monic: Vec<f64>,
    b1inv: Vec<f64>,
    spectrum: SpectrumWorkspace,
}

impl StabilityWorkspace {
    fn new(s: &Schedule) -> Self {
        let pp = s.p * s.p;
        let k = (s.lens[0] / pp).max(s.lens[1] / pp);
        let nn = k * s.p;
        StabilityWorkspace {
            poly: vec![0.0; k + 1],
            ws: vec![0.0; k + 1],
            companion: vec![0.0; nn * nn],
            monic: vec![0.0; s.lens[1]],
            b1inv: vec![0.0; pp],
            spectrum: SpectrumWorkspace::new(nn),
        }
    }

    /// Do the coefficients `theta` pass the drift's tests?
    fn accepts(&mut self, s: &Schedule, theta: &[f64], d: Drift) -> bool {
        let (a, b, _) = split(theta, s.lens);
        (!d.keep_stable || self.stable(a, s.p)) && (!d.keep_minimum_phase || self.minimum_phase(b, s.p))
    }

    /// `A(z) = zⁿ I + A1 zⁿ⁻¹ + … + An` with every root of `det A` inside the unit circle.
    fn stable(&mut self, a: &[f64], p: usize) -> bool {
        if a.is_empty() {
            return true;
        }
        if p == 1 {
            let poly = &mut self.poly[..a.len() + 1];
            poly[0] = 1.0;
            poly[1..].copy_from_slice(a);
            return poly::schur_stable_in(poly, &mut self.ws);
        }
        block_companion(a, p, 1.0, 0.0, &mut self.companion);
        spectrum_inside(&self.companion, a.len() / p, Region::Disc(1.0), &mut self.spectrum)
    }

    /// `B1 zⁿ⁻¹ + … + Bn` with `B1` nonsingular and every root of its determinant
    /// inside the unit circle.
    fn minimum_phase(&mut self, b: &[f64], p: usize) -> bool {
        if p == 1 {
            return if b.len() == 1 { b[0] != 0.0 } else { poly::schur_stable_in(b, &mut self.ws) };
        }
        let pp = p * p;
        if !block::invert(&b[..pp], p, &mut self.b1inv) {
            return false;
        }
        // the monic B1⁻¹ B(z): its roots are those of det B
        let rest = &b[pp..];
        let monic = &mut self.monic[..rest.len()];
        for (blk, out) in rest.chunks_exact(pp).zip(monic.chunks_exact_mut(pp)) {
            for r in 0..p {
                for c in 0..p {
                    out[r * p + c] = (0..p).map(|j| self.b1inv[r * p + j] * blk[j * p + c]).sum();
                }
            }
        }
        block_companion(monic, p, 1.0, 0.0, &mut self.companion);
        spectrum_inside(&self.companion, monic.len() / p, Region::Disc(1.0), &mut self.spectrum)
    }
}

/// Plants whose coefficients `(a, b, c)` can be replaced while their past data stay.
pub trait Retune {
    /// The coefficients `(a, b, c)` of (37), to be overwritten in place.
    fn coefficients_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]);
}

/// A plant that follows a [`Schedule`]: before each output its coefficients are set to
/// the schedule's for that sample; its past inputs, outputs and noise carry over.
#[derive(Clone, Debug)]
pub struct Scheduled<P> {
    plant: P,
    walker: Walker,
}

impl<P: Retune> Scheduled<P> {
    fn with(mut plant: P, schedule: Arc<Schedule>) -> Self {
        let walker = Walker::new(schedule);
        write(&mut plant, &walker);
        Scheduled { plant, walker }
    }
}

fn write<P: Retune>(plant: &mut P, walker: &Walker) {
    let (a, b, c) = walker.split();
    let (pa, pb, pc) = plant.coefficients_mut();
    pa.copy_from_slice(a);
    pb.copy_from_slice(b);
    pc.copy_from_slice(c);
}

impl<P> Scheduled<P> {
    /// The plant as it stands (its coefficients those of [`Scheduled::walker`]'s sample).
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The walker of its coefficients.
    pub fn walker(&self) -> &Walker {
        &self.walker
    }
}

impl Scheduled<ArmaxPlant> {
    /// A single-channel plant following `schedule` (`p = 1`), at rest.
    pub fn armax(schedule: Arc<Schedule>) -> Result<Self> {
        if schedule.p != 1 {
            return Err(Error::Shape(format!("a single-channel plant needs a schedule of p = 1, got p = {}", schedule.p)));
        }
        let (a, b, c) = schedule.initial();
        Ok(Scheduled::with(ArmaxPlant::new(a, b, c)?, schedule))
    }
}

impl Scheduled<MimoArmaxPlant> {
    /// A `p × p` plant following `schedule`, at rest.
    pub fn mimo(schedule: Arc<Schedule>) -> Result<Self> {
        let (a, b, c) = schedule.initial();
        Ok(Scheduled::with(MimoArmaxPlant::new(schedule.p, a, b, c)?, schedule))
    }
}

impl<P: Plant + Retune> Plant for Scheduled<P> {
    #[inline(always)]
    fn p(&self) -> usize {
        self.plant.p()
    }
    #[inline(always)]
    fn output(&mut self, e: &[f64], y: &mut [f64]) {
        if self.walker.advance() {
            write(&mut self.plant, &self.walker);
        }
        self.plant.output(e, y)
    }
    #[inline(always)]
    fn push_input(&mut self, u: &[f64]) {
        self.plant.push_input(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_plants(interpolation: Interpolation, drift: Option<Drift>) -> Arc<Schedule> {
        let keys = vec![
            (vec![-1.2, 0.5], vec![1.0, 0.4], vec![0.3]),
            (vec![-0.6, 0.1], vec![0.5, -0.2], vec![0.0]),
        ];
        Arc::new(Schedule::new(1, vec![0, 10], &keys, interpolation, drift).unwrap())
    }

    #[test]
    fn switched_plant_is_the_first_plant_then_the_second_with_its_past_kept() {
        let s = two_plants(Interpolation::Step, None);
        let mut sched = Scheduled::armax(s.clone()).unwrap();
        let mut a = ArmaxPlant::new(&[-1.2, 0.5], &[1.0, 0.4], &[0.3]).unwrap();
        let mut rng = Rng::new(3);
        for t in 1..=30u64 {
            if t == 10 {
                // the second plant's coefficients on the first plant's past
                let (pa, pb, pc) = a.coefficients_mut();
                pa.copy_from_slice(&[-0.6, 0.1]);
                pb.copy_from_slice(&[0.5, -0.2]);
                pc.copy_from_slice(&[0.0]);
            }
            let e = rng.normal();
            let u = (t as f64 * 0.7).sin();
            assert_eq!(sched.output1_for_test(e), a.output1(e), "t = {t}");
            sched.push_input(&[u]);
            a.push_input1(u);
        }
    }

    impl Scheduled<ArmaxPlant> {
        fn output1_for_test(&mut self, e: f64) -> f64 {
            let mut y = [0.0];
            self.output(&[e], &mut y);
            y[0]
        }
    }

    #[test]
    fn linear_interpolation_reaches_each_keyframe_and_is_linear_between() {
        let s = two_plants(Interpolation::Linear, None);
        let mut w = Walker::new(s);
        for t in 1..=20u64 {
            w.advance();
            let f = (t.min(10) as f64) / 10.0;
            let want = -1.2 + f * (-0.6 - -1.2);
            assert!((w.coefficients()[0] - want).abs() < 1e-15, "t = {t}");
        }
        assert_eq!(w.coefficients(), &[-0.6, 0.1, 0.5, -0.2, 0.0]);
    }

    #[test]
    fn drift_is_a_random_walk_that_keeps_a_stable_and_b_minimum_phase() {
        let d = Drift { std: 0.05, seed: 7, keep_stable: true, keep_minimum_phase: true };
        let keys = vec![(vec![-1.5, 0.7], vec![1.0, 0.5], vec![])];
        let s = Arc::new(Schedule::new(1, vec![0], &keys, Interpolation::Step, Some(d)).unwrap());
        let mut w = Walker::new(s.clone());
        let (mut moved, mut refused) = (0, 0);
        let mut prev = w.coefficients().to_vec();
        for _ in 0..20_000 {
            w.advance();
            let th = w.coefficients();
            assert!(poly::schur_stable(&[1.0, th[0], th[1]]), "A unstable: {th:?}");
            assert!(th[2] != 0.0 && (th[3] / th[2]).abs() < 1.0, "B non-minimum-phase: {th:?}");
            if th == prev.as_slice() {
                refused += 1;
            } else {
                moved += 1;
            }
            prev = th.to_vec();
        }
        assert!(moved > 1000 && refused > 100, "moved {moved}, refused {refused}");
        // the same seed gives the same path; c is not drifted
        let mut w2 = Walker::new(s);
        for _ in 0..20_000 {
            w2.advance();
        }
        assert_eq!(w2.coefficients(), prev.as_slice());
    }

    #[test]
    fn drift_of_a_2x2_plant_keeps_det_a_stable() {
        let d = Drift { std: 0.05, seed: 1, keep_stable: true, keep_minimum_phase: true };
        // A(z) = z I + A1, B = B1 + B2 z⁻¹
        let keys = vec![(vec![-0.5, 0.1, 0.0, -0.4], vec![1.0, 0.2, 0.1, 1.0, 0.3, 0.0, 0.0, 0.2], vec![])];
        let s = Arc::new(Schedule::new(2, vec![0], &keys, Interpolation::Step, Some(d)).unwrap());
        let mut w = Walker::new(s);
        let mut ws = SpectrumWorkspace::new(2);
        for _ in 0..5000 {
            w.advance();
            let a1 = &w.coefficients()[..4];
            let m = [-a1[0], -a1[1], -a1[2], -a1[3]];
            assert!(spectrum_inside(&m, 2, Region::Disc(1.0), &mut ws));
        }
    }

    #[test]
    fn bad_schedules_are_refused() {
        let k = |a: Vec<f64>| (a, vec![1.0], vec![]);
        let new = |times: Vec<u64>, keys: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>| {
            Schedule::new(1, times, &keys, Interpolation::Step, None)
        };
        assert!(matches!(new(vec![1], vec![k(vec![0.5])]), Err(Error::InvalidValue(_))));
        assert!(matches!(new(vec![0, 5, 5], vec![k(vec![0.5]), k(vec![0.4]), k(vec![0.3])]), Err(Error::InvalidValue(_))));
        assert!(matches!(new(vec![0, 5], vec![k(vec![0.5]), k(vec![0.4, 0.1])]), Err(Error::Shape(_))));
        assert!(matches!(new(vec![0], vec![]), Err(Error::Shape(_))));
        assert!(matches!(new(vec![0], vec![k(vec![f64::NAN])]), Err(Error::NonFinite(_))));
        let d = Drift { std: f64::NAN, seed: 0, keep_stable: true, keep_minimum_phase: false };
        assert!(Schedule::new(1, vec![0], &[k(vec![0.5])], Interpolation::Step, Some(d)).is_err());
        assert!(matches!(Schedule::new(2, vec![0], &[k(vec![0.5])], Interpolation::Step, None), Err(Error::Shape(_))));
    }
}
