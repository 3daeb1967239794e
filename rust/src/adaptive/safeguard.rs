//! The safeguards of step 3 (`docs/conventions.md`, "Safeguards"): the one policy that
//! decides, each sample, whether the certainty-equivalence design is accepted, the last
//! design held, or a fallback put in its place — for every number of channels and
//! every formulation. The controller supplies the steps (building the candidate, its
//! tests, its gains, with the kernels of its plant size) as a [`Redesign`]; [`decide`]
//! orders them; each firing is counted and logged as an event
//! (`super::telemetry`).
//!
//! The rules, in the order they are applied:
//! 1. `nonfinite_estimate`: `θ̂` not finite — the estimator restarts from the last finite
//!    estimate and `P0`; hold.
//! 2. `small_hg`: `HĜ` too small to invert (`|h ĝ|` or `σ_min`, `cond` for `p > 1`; the
//!    set point's `B̂(1)`) — refused.
//! 3. `unstable_zero`: estimated zeros outside the formulation's stability region —
//!    cheap control (`ρ = 0`) takes the LQ gain of `ρ = nmp_rho` instead (refused when
//!    `nmp_rho = 0`); with `ρ > 0` counted only. `ringing_zero`: the same for zeros
//!    inside the stability region but outside the disc of `ringing_limit` (shift and
//!    delta), the poorly damped zeros near `z = -1` whose cancellation makes `u` ring
//!    at the Nyquist frequency.
//! 4. `riccati_failed`: no stabilising Riccati solution (or a non-finite gain) — refused.
//! 5. `unstable_loop` (continuous): the sampled compensator does not stabilise the
//!    model it was designed from — refused.
//! 6. `fragile_design` (shift / delta): the LQ gain of `ρ = nmp_rho` that replaced
//!    cheap control (rule 3) stabilises its model, but not with the model's input gain
//!    scaled by `1/1.02` or `1.02` (`DETUNED_GAIN_MARGIN`) — refused. Such
//!    a conditionally stable loop is what a wrong estimate with a near-cancelling
//!    unstable pole and zero gives: high gain of the wrong sign, a disk margin of 1e-3,
//!    and data that do not correct the model; on random stable plants it let the output
//!    variance reach 1e10 times the open loop's before a burst re-identified the plant.
//!
//! 7. `fallback`: counts the samples in which the fallback below replaced the design;
//!    `open_loop`: the samples in which no design could be kept (`u = 0`).
//!
//! A refused design keeps the last design ("hold"; `u = 0` before the first) as long as
//! that design still stabilises the current model — checked in every formulation: the
//! held law (shift / delta: the Kalman filter or predictor with its gain; continuous:
//! the sampled compensator) in feedback with the current model. When it does not, the
//! design becomes the fallback: a detuned design of the current model — the LQ gain of
//! `ρ = max(ρ, nmp_rho)` (shift / delta, in the held law), the discrete-time LQ
//! compensator of `ρ` ([`super::design::lq_compensator`], continuous) — accepted once
//! its own loop with that model is checked stable with the gain margin of rule 6 (in
//! every formulation: the continuous fallback on the model's sampled loop). When there
//! is none (the DARE fails, the loop is not stable or lacks
//! that margin, or `ρ = nmp_rho = 0`), the controller opens the loop (`u = 0`,
//! the filter state cleared) until a design is accepted: a stable plant is left to its
//! own dynamics rather than driven by a law its current model says is destabilising.
//! A shift or delta refusal is mostly transient (an early, badly determined estimate);
//! it is not at a high sampling rate, where `HĜ` shrinks as `Ts^r` (relative degree `r`)
//! and the held design can be the one of an estimate long gone. The continuous design
//! can fail the sampled-loop test for the true model itself (the CARE design does not
//! survive sampling at a long `Ts`), so refusals there can last the whole run.

use super::config::{Config, Formulation};
use super::telemetry::EventKind;

/// The policy's decision for one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// The candidate (the certainty-equivalence design) replaces the current design.
    Accept,
    /// The current design stays.
    Hold,
    /// The candidate holds the fallback design, checked stable with the current model;
    /// it replaces the current design.
    Fallback,
    /// No design stabilises the current model: the controller drops its design (`u = 0`).
    OpenLoop,
}

/// Where the candidate model's zeros are, for the cheap-control law that cancels them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Zeros {
    /// Inside the region of zeros the law may cancel (`ringing_limit`).
    Cancellable,
    /// Inside the stability region but poorly damped near `z = -1`.
    Ringing,
    /// Outside the stability region.
    Unstable,
}

/// The steps of one redesign, which [`decide`] runs in the policy's order.
/// Each builds into the controller's candidate design.
pub(crate) trait Redesign {
    /// The loop's configuration (formulation, `ρ`, `nmp_rho`).
    fn config(&self) -> &Config;
    /// Count the safeguard `kind` and log its event with the value that triggered it.
    fn fire(&mut self, kind: EventKind);
    /// Take this sample's `θ̂` (or an injected one); `false` when it is not finite. A
    /// finite one becomes the last finite estimate.
    fn load_estimate(&mut self) -> bool;
    /// Restart the estimator (or the fixed estimate) from the last finite estimate.
    fn restore_last_finite(&mut self);
    /// The candidate's model from `θ̂`; `false` when its `HĜ` (or `B̂(1)` towards a set
    /// point) is too small.
    fn build_model(&mut self) -> bool;
    /// Where are the candidate model's zeros: in the region cheap control may cancel
    /// (`ringing_limit`), elsewhere inside the formulation's stability region, or
    /// outside it?
    fn zeros(&mut self) -> Zeros;
    /// The candidate's gains for the control weight `rho`; `false` when a Riccati solve
    /// fails or a gain is not finite.
    fn gains(&mut self, rho: f64) -> bool;
    /// Does the candidate's law (continuous: its sampled compensator) stabilise its
    /// model?
    fn loop_stable(&mut self) -> bool;
    /// Does the candidate's law (continuous: its sampled compensator) also stabilise its
    /// model with the input gain scaled by `1 / g` and by `g`
    /// ([`super::design::DETUNED_GAIN_MARGIN`])? Asked of the shift / delta detuned
    /// designs and of every fallback.
    fn loop_robust(&mut self) -> bool;
    /// Is there a current design (one was accepted)?
    fn has_design(&self) -> bool;
    /// Does the current design's law (continuous: its sampled compensator) stabilise the
    /// candidate's model?
    fn held_stable(&mut self) -> bool;
    /// The fallback design of the candidate's model for the refused design's `rho` into
    /// the candidate; `false` when there is none.
    fn fallback(&mut self, rho: f64) -> bool;
}

/// Step 3 of one sample under the safeguard policy (module docs).
#[inline(always)]
pub(crate) fn decide<R: Redesign>(r: &mut R) -> Verdict {
    if !r.load_estimate() {
        r.fire(EventKind::NonfiniteEstimate);
        r.restore_last_finite();
        return Verdict::Hold;
    }
    let (form, mut rho, nmp_rho) = {
        let c = r.config();
        (c.form, c.rho, c.nmp_rho)
    };
    if !r.build_model() {
        r.fire(EventKind::SmallHg);
        return refused(r, rho);
    }
    let zeros = r.zeros();
    let mut detuned = false;
    if zeros != Zeros::Cancellable {
        if zeros == Zeros::Unstable {
            r.fire(EventKind::UnstableZero);
        } else {
            r.fire(EventKind::RingingZero);
        }
        // the cheap-control gain would cancel the zeros: the LQ gain of ρ_nmp does not
        if rho == 0.0 {
            if nmp_rho > 0.0 {
                rho = nmp_rho;
                detuned = true;
            } else {
                return refused(r, rho);
            }
        }
    }
    if !r.gains(rho) {
        r.fire(EventKind::RiccatiFailed);
        return refused(r, rho);
    }
    if detuned && !r.loop_robust() {
        r.fire(EventKind::FragileDesign);
        return refused(r, rho);
    }
    if form == Formulation::Continuous && !r.loop_stable() {
        r.fire(EventKind::UnstableLoop);
        return refused(r, rho);
    }
    Verdict::Accept
}

/// A refused candidate: hold the current design while it stabilises the current model,
/// else the fallback once its own loop is checked stable and keeps the gain margin of
/// [`super::design::DETUNED_GAIN_MARGIN`], else the open loop.
#[inline(never)]
fn refused<R: Redesign>(r: &mut R, rho: f64) -> Verdict {
    if !r.has_design() || r.held_stable() {
        return Verdict::Hold;
    }
    if r.fallback(rho) && r.loop_stable() && r.loop_robust() {
        r.fire(EventKind::Fallback);
        Verdict::Fallback
    } else {
        r.fire(EventKind::OpenLoop);
        Verdict::OpenLoop
    }
}
