//! The paper's adaptive loop (section 7) closed from Rust with the public API:
//! `cargo run --release --example paper_loop -- [shift|delta|continuous]` (default delta);
//! its test (run by `cargo test`) checks all three formulations.
//!
//! The plant is eq. (41), the ZOH of `G(s) = (s+5)/((s+1)(s+2)(s+3))` at `Ts = 0.5`,
//! written below as its difference equation (37) with white noise `σe² = 0.1`; the
//! controller uses a 2nd-order ARX model estimated by RLS (section 6), as in the paper.
use lqgltr::adaptive::{Config, Controller, Formulation};
use lqgltr::rng::Rng;
use lqgltr::state::Stateful;

/// Eq. (41): `A(q⁻¹) = 1 + a1 q⁻¹ + a2 q⁻² + a3 q⁻³`, `B(q⁻¹) = b1 q⁻¹ + b2 q⁻² + b3 q⁻³`.
const A: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];
const TS: f64 = 0.5;
const SIGMA_E: f64 = 0.316_227_766_016_837_94; // √0.1

/// The plant's past outputs and inputs, newest first.
#[derive(Clone, Default)]
struct Plant {
    y: [f64; 3],
    u: [f64; 3],
}

impl Plant {
    /// `y[t]` from eq. (37) solved for it, `A(q⁻¹) y[t] = B(q⁻¹) u[t] + e[t]`.
    fn output(&mut self, e: f64) -> f64 {
        let mut y = e;
        for k in 0..3 {
            y += -A[k] * self.y[k] + B[k] * self.u[k];
        }
        self.y = [y, self.y[0], self.y[1]];
        y
    }

    /// Record the input `u[t]` the controller applied after `y[t]`.
    fn apply(&mut self, u: f64) {
        self.u = [u, self.u[0], self.u[1]];
    }
}

/// One sample of the closed loop: measure, control (`r`: towards a set point), actuate.
fn sample(plant: &mut Plant, ctl: &mut Controller, noise: &mut Rng, r: Option<f64>) -> (f64, f64) {
    let y = plant.output(SIGMA_E * noise.normal());
    let mut u = [0.0];
    match r {
        None => ctl.step(&[y], &mut u), // regulator: u[t] = Kc x̂[t|t] (11)/(20), or the compensator (31)
        Some(r) => ctl.step_reference(&[y], &[r], &mut u), // towards the set point (docs/tracking.md)
    }
    plant.apply(u[0]);
    (y, u[0])
}

fn main() -> lqgltr::Result<()> {
    let form = match std::env::args().nth(1).as_deref() {
        Some(name) => Formulation::parse(name)?,
        None => Formulation::Delta,
    };
    run(form).map(|_| ())
}

/// The run of `main` in the formulation `form`: the output variance of the regulator
/// after the transient, whether the restored controller continued identically, and the
/// mean output after the set-point step.
fn run(form: Formulation) -> lqgltr::Result<(f64, bool, f64)> {
    // the documented defaults (RLS, P0 = 100 I, ρ = 0: the cheap-control gain (12)/(24),
    // ρ = 0.001 for the continuous design (32)-(36)), the paper's Ts and model order 2
    let cfg = Config::new(form, TS, 2);
    let mut ctl = Controller::new(cfg.clone(), 1)?; // 1: the seed of the warm-up probing input
    let (mut plant, mut noise) = (Plant::default(), Rng::new(7));

    // regulation: 3000 samples, the output variance over the last 2800 (after the transient)
    let (n, transient) = (3000, 200);
    let (mut s1, mut s2) = (0.0, 0.0);
    for t in 0..n {
        let (y, _) = sample(&mut plant, &mut ctl, &mut noise, None);
        if t >= transient {
            s1 += y;
            s2 += y * y;
        }
    }
    let m = (n - transient) as f64;
    let var = s2 / m - (s1 / m).powi(2);
    println!("form {}: output variance over t = {transient} … {}: {var:.4} (σe² = 0.1)", form.name(), n - 1);
    println!("safeguards: {:?}", ctl.safeguards.named());
    let (a, b, _) = ctl.estimator().shift_polynomials();
    println!("estimate θ̂ ({} form): {:?}", cfg.form.name(), ctl.theta());
    println!("  in shift form: a = {a:.4?}, b = {b:.4?}");
    println!("control gain Kc = {:.4?}, filter gain = {:.4?}", ctl.control_gain(), ctl.filter_gain());

    // save the complete state (the pickling blob) and restore it into a second
    // controller, built from the same configuration with another probing seed: from
    // here on both see the same outputs and must give the same inputs, bit for bit
    let blob = ctl.to_state()?;
    let mut twin = Controller::new(cfg, 99)?;
    twin.restore_state(&blob)?;
    let (mut plant2, mut noise2) = (plant.clone(), noise.clone());
    let mut same = true;
    for _ in 0..1000 {
        let (_, u1) = sample(&mut plant, &mut ctl, &mut noise, None);
        let (_, u2) = sample(&mut plant2, &mut twin, &mut noise2, None);
        same &= u1.to_bits() == u2.to_bits();
    }
    println!("state: {} bytes; restored controller continued identically for 1000 samples: {same}", blob.len());

    // a set-point step r: 0 → 1, the mean output over the last 500 of 1000 samples
    let mut mean = 0.0;
    for t in 0..1000 {
        let (y, _) = sample(&mut plant, &mut ctl, &mut noise, Some(1.0));
        if t >= 500 {
            mean += y / 500.0;
        }
    }
    println!("set point r = 1: mean output over the last 500 samples {mean:.3}");
    println!("safeguards after the step: {:?}", ctl.safeguards.named());
    Ok((var, same, mean))
}

// `cargo test` (or `cargo test --example paper_loop`): every formulation regulates near
// the minimum variance σe² = 0.1 (below 2.5 σe²), a restored controller continues bit
// for bit, and the output settles at the set point
#[test]
fn every_form_regulates_restores_and_tracks() {
    for form in [Formulation::Shift, Formulation::Delta, Formulation::Continuous] {
        let (var, same, mean) = run(form).unwrap();
        assert!((0.09..0.25).contains(&var), "{form:?}: variance {var}");
        assert!(same, "{form:?}: the restored controller diverged from the original");
        assert!((mean - 1.0).abs() < 0.05, "{form:?}: mean output {mean} for r = 1");
    }
}
