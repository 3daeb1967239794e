//! The certainty-equivalence adaptive LQG/LTR loop (paper section 6, `docs/conventions.md`), one sample at a time.
//!
//! At sample `t` the [`Controller`]:
//! 1. receives `y[t]`;
//! 2. updates the estimator from the regressor of data before `t` ([`crate::estimate`]);
//! 3. maps `θ̂[t]` to the innovation-form model (38)-(40) in the chosen formulation and
//!    redesigns the gains: the closed-form cheap-control gain (12)/(24) for `ρ = 0`, or a
//!    Riccati solve warm-started from the previous sample's solution for `ρ > 0`;
//! 4. runs the filter and computes `u[t] = Kc x̂[t|t]` (or, with
//!    [`ControlLaw::Predictor`], `u[t] = Kc x̂[t|t-1]`, eq. (16)), with the safeguards below;
//! 5. (in [`simulate()`]) accumulates streaming statistics.
//!
//! # How the filter is run
//!
//! The model is the innovation form (38)-(40) with predictor gain `kp = c - a` (shift) or
//! its delta counterpart. Every control gain used here has the form `Kc = L F`
//! (eq. (12): `L = -(HG)⁻¹H`; LQ: `L = -(ρ + GᵀXG)⁻¹GᵀX`; eq. (24): `F = I + Ts Fδ`), so
//! `u[t] = Kc x̂[t|t] = L (F x̂[t|t])` and `F x̂[t|t] = F x̂[t|t-1] + Kp ỹ[t]` (eqs (6), (4):
//! `Kp = F Kf`). The loop therefore propagates `m[t] = F x̂[t|t]` and never needs `Kf`
//! itself, which is not unique when `F` is singular:
//! - shift:  `m = F x̂ + kp ỹ`,  `u = L m`,  `x̂[t+1|t] = m + g u`            (3), (7), (11)
//! - delta:  `m = x̂ + Ts (Fδ x̂ + kpδ ỹ)`, `u = L m`, `x̂[t+1|t] = m + Ts gδ u`   (21)-(22)
//!
//! with `ỹ = y[t] - h x̂[t|t-1]`. The predictor-based law (16) takes `m = F x̂[t|t-1]`
//! instead, `u = L m`, and adds the innovation in the state update:
//! - shift:  `m = F x̂`, `u = L m`, `x̂[t+1|t] = m + g u + kp ỹ`              (3), (16)
//! - delta:  `m = x̂ + Ts Fδ x̂`, `u = L m`, `x̂[t+1|t] = m + Ts (gδ u + kpδ ỹ)`  (22)
//!
//! For the continuous formulation the compensator (31)
//! `x̂' = (A + B Kc - Kf C) x̂ + Kf y`, `u = Kc x̂` (Kc from (32)-(33), Kf from (35)-(36))
//! is discretised exactly by ZOH over one sampling period:
//! `x̂[t+1] = Φ x̂[t] + Γ y[t]`, `u[t] = Kc x̂[t]`.
//!
//! # Set point and offset (`docs/tracking.md`)
//!
//! [`Controller::step_reference`] steers `y` to `r[t]`: from the current design's model
//! (with the estimated offset `d̂` in its last state when [`Config::offset`] is on) the
//! steady state `(x_ss, u_ss)` for `y = r` is solved for, and the law above runs on the
//! deviations `x̂ − x_ss`, `y − r`, `u − u_ss`, the state kept in absolute
//! coordinates. Designs need `|B̂(1)| ≥ hg_min` then (counted as `small_hg`). Without a
//! set point and the offset term nothing of this runs ([`Controller::step`]).
//!
//! # Safeguards
//!
//! Each is counted in [`Safeguards`]. One policy (`safeguard`) applies them, for every
//! plant size and formulation. When a new design is refused the loop holds the last good
//! design ("hold") while it stabilises the current model, else a detuned fallback or the
//! open loop (`safeguard`); before any good design exists it applies `u = 0`.
//! - `small_hg`: `|h g|` (`|b̂1|`, or `Ts |β̂1|` in delta/continuous form) below
//!   `hg_min` — the cheap-control gain would blow up; or, towards a set point,
//!   `|B̂(1)|` below it — the steady state would. Hold.
//! - `riccati_failed`: a Riccati solve failed (no stabilising solution / no convergence).
//!   Hold.
//! - `nonfinite_estimate`: `θ̂` not finite. The estimator is reset to the last finite
//!   estimate and `P0`; hold.
//! - `unstable_zero`: the estimated zeros are outside the stability region. With
//!   `ρ = 0` the cheap-control gain would cancel them (perfect recovery impossible), so
//!   the design switches to the LQ gain for `ρ = nmp_rho` (default `1e-4`), which does
//!   not cancel them and stays stabilising; `nmp_rho = 0` refuses the design (hold).
//!   With `ρ > 0` the LQ design is used as it is (counted only).
//! - `ringing_zero` (shift and delta): the estimated zeros are stable but outside the
//!   disc with diameter `[-ringing_limit, 1]` — poorly damped, near `z = -1`, where a
//!   cancelled zero makes `u` ring at the Nyquist frequency. Handled as `unstable_zero`.
//! - `unstable_noise_model` (ARMAX): the estimated `Ĉ` has zeros outside the unit
//!   circle, so the filter of (38)-(39), whose poles they are, would diverge. The design
//!   uses the ARX filter (`C = I`) for that sample.
//! - `saturated`: `|u| > u_max`; `u` is clipped and the clipped value is what the plant
//!   and the estimator see.
//! - `nonfinite_control`: `u` came out non-finite; `u = 0` is applied and the filter state
//!   is reset to zero.
//! - `unstable_loop` (continuous formulation): the compensator, as it runs at the sampling
//!   rate, does not stabilise the (shift form of the) delta model it was designed from —
//!   the continuous design does not survive sampling at this `Ts`. Hold.
//!
//! In the continuous formulation a hold is itself checked: the held compensator, as it
//! runs, must stabilise the current model. When it does not, the design becomes the
//! fallback (each such sample counted as `fallback`) — the discrete-time LQ compensator of the current model (the DARE of the
//! shift-unit delta model, (21)-(24), with its own predictor gain) — once its sampled loop
//! is checked stable; otherwise the hold stands. The CARE design of a plant can fail the
//! sampled-loop test for the whole run (the true model's too), and the held design would
//! then be one that an early, badly determined estimate gave. The rule is the same for
//! every number of channels.
//!
//! # Layout
//!
//! - [`config`]: [`Config`] (the only place the defaults live), [`Formulation`],
//!   [`ContinuousImpl`], [`MAX_ORDER`], [`Config::validate`];
//! - `design`: step 3, from `θ̂` to the gains (cheap control, LQ, continuous LQG/LTR
//!   with the ZOH pair) and the sampled-loop stability check — one design type for
//!   every `p`, with the kernels for `p = 1` (`design::single`) and `p > 1`
//!   (`design::block`);
//! - `safeguard`: the safeguard policy of step 3 (the rules above, in their order);
//! - `controller`: [`Controller`] for every number of channels `p` (`Config::p`; the
//!   paper's loop is `p = 1`, the p × p loop is described in `docs/mimo.md`),
//!   [`Safeguards`], [`saturate`]; its stored state
//!   ([`crate::state::Stateful`]: `state`, `set_state`, `to_state`, `restore_state`) in
//!   `controller/state.rs`;
//! - `simulate`: [`simulate()`] (any plant of any `p`, with a set point and load,
//!   [`Exogenous`]), [`simulate_hybrid`] and their statistics per channel; a run is
//!   described by one [`Run`].


pub mod config;
mod controller;
pub(crate) mod design;
pub(crate) mod safeguard;
mod simulate;
pub mod telemetry;


pub use config::{Config, ContinuousImpl, ControlLaw, Formulation, MAX_ORDER};
pub use controller::{saturate, ContinuousGains, Controller, Safeguards};
pub use simulate::{simulate, simulate_hybrid, Exogenous, Noise, RecordSpec, Run, Signal, SimResult, Stats, DIVERGED};
pub use telemetry::{Alarms, Event, EventKind, EventLog, FrozenLoop, Telemetry};
pub(crate) use simulate::{check_channels, Runner};
// for the Monte Carlo lane engine (`crate::lanes`): the per-lane LQ fallback
pub(crate) use design::single::{law_loop_robust, law_loop_stable, lq_row, ringing_disc, LoopWorkspace};
pub(crate) use design::{by_order, LawGains, Warm};
pub(crate) use safeguard::Verdict;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod state_tests;

/// Tests: one channel's numbers in and out of a [`Controller`] of `p = 1`.
#[cfg(test)]
pub(crate) trait SingleChannel {
    /// [`Controller::step`] of one channel.
    fn step1(&mut self, y: f64) -> f64;
    /// [`Controller::step_reference`] of one channel.
    fn step_reference1(&mut self, y: f64, r: f64) -> f64;
}

#[cfg(test)]
impl SingleChannel for Controller {
    fn step1(&mut self, y: f64) -> f64 {
        let mut u = [0.0];
        self.step(&[y], &mut u);
        u[0]
    }

    fn step_reference1(&mut self, y: f64, r: f64) -> f64 {
        let mut u = [0.0];
        self.step_reference(&[y], &[r], &mut u);
        u[0]
    }
}
