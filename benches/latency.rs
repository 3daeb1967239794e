//! The latency of one adaptive sample, `Controller::step` (estimator update, redesign,
//! filter and control law), measured one call at a time: what a control engineer has to
//! budget per sampling period, rather than the throughput of a long simulation.
//!
//! `nice -n 10 cargo bench --bench latency` (optional argument: the number of timed steps,
//! default 1 000 000 per case).
//!
//! Cases: shift, delta and continuous form, for `p = 1` (the paper's plant (41) under a
//! 2nd-order model, section 7) and `p = 2` (the 2 × 2 quadruple tank, P-, `Ts = 5 s`, under
//! a 2nd-order 2 × 2 model, `docs/mimo.md`; the plant of `benches/mimo.rs`). Both plants are
//! difference equations written out here, driven by `lqgltr::rng::Rng` noise. Each case
//! runs a warm-up of 10 000 untimed samples, then times every `step` with
//! `std::time::Instant` (the two clock reads, about 20-40 ns, are included in every
//! figure; the run prints their median). It reports the mean, the median, the 99th and
//! 99.99th percentiles and the maximum per case, and the load average before and after.
//! The maximum is set by the operating system (preemption, interrupts, page faults) on
//! a shared machine, not by the controller. The parameters: the documented defaults
//! (cheap control, `ρ = 0`; `ρ = 1e-3` for the continuous form at `p = 1`, `ρ = 1e-2` at
//! `p = 2` as in `benches/mimo.rs`).

use std::hint::black_box;
use std::time::Instant;

use lqgltr::adaptive::{Config, Controller, Formulation};
use lqgltr::rng::Rng;

/// Eq. (41): the ZOH of (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.5 (`benches/iai.rs`).
const A1: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B1: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];

/// The quadruple tank at P-, Ts = 5 s (`lqgltr.quadtank.arx_plant("P-", Ts=5.0)`):
/// `A1, A2, B1, B2`, row-major 2 × 2 each, and the noise factor `L` (`Σe = L Lᵀ`).
const A2: [f64; 8] = [-1.7345138936739246, 0.0, 0.0, -1.7926032613260354, 0.7489875169353851, 0.0, 0.0, 0.8008712994753947];
const B2: [f64; 8] = [
    0.20004323804532795,
    0.011380753328161531,
    0.006044913620474506,
    0.15276454274127071,
    -0.1622666674209753,
    0.010335507777214929,
    0.005613661177008223,
    -0.129307350205795,
];
const L2: [f64; 4] = [0.1, 0.0, 0.02, 0.08];
/// The noise of the paper's plant, `σe = √0.1` (section 7).
const SIGMA1: [f64; 1] = [0.316_227_766_016_837_94];

const WARMUP: usize = 10_000;

/// A `p × p` ARX plant `y[t] = -Σ A_k y[t-k] + Σ B_k u[t-k] + e[t]` (row-major blocks),
/// with `e = L w`, `w` standard normal (`L = σ` for `p = 1`).
struct Arx<'a> {
    p: usize,
    a: &'a [f64],
    b: &'a [f64],
    l: &'a [f64],
    /// past outputs and inputs, newest first (`order × p` each)
    y: Vec<f64>,
    u: Vec<f64>,
    noise: Rng,
}

impl<'a> Arx<'a> {
    fn new(p: usize, a: &'a [f64], b: &'a [f64], l: &'a [f64], seed: u64) -> Self {
        let k = a.len() / p;
        Arx { p, a, b, l, y: vec![0.0; k], u: vec![0.0; k], noise: Rng::new(seed) }
    }

    fn output(&mut self, y: &mut [f64]) {
        let (p, pp) = (self.p, self.p * self.p);
        let mut w = [0.0; 2];
        for v in w[..p].iter_mut() {
            *v = self.noise.normal();
        }
        for (i, yi) in y.iter_mut().enumerate() {
            let mut s: f64 = (0..p).map(|j| self.l[i * p + j] * w[j]).sum();
            for k in 0..self.a.len() / pp {
                for j in 0..p {
                    s += -self.a[k * pp + i * p + j] * self.y[k * p + j] + self.b[k * pp + i * p + j] * self.u[k * p + j];
                }
            }
            *yi = s;
        }
        self.y.rotate_right(p);
        self.y[..p].copy_from_slice(y);
    }

    fn apply(&mut self, u: &[f64]) {
        self.u.rotate_right(self.p);
        self.u[..self.p].copy_from_slice(u);
    }
}

/// Time `steps` calls of `Controller::step` after the warm-up: the per-step times in ns,
/// the output variance of the timed samples (channel 1) as a check that the loop
/// stayed in control, and the samples whose design was the continuous fallback
/// compensator (`Safeguards::fallback`, a redesign of its own).
fn measure(cfg: Config, plant: &mut Arx, steps: usize) -> (Vec<u32>, f64, u64) {
    let p = cfg.p;
    let mut ctl = Controller::new(cfg, 1).expect("a valid configuration");
    let (mut y, mut u) = (vec![0.0; p], vec![0.0; p]);
    let mut times = Vec::with_capacity(steps);
    let mut fallback0 = 0;
    let (mut s1, mut s2) = (0.0, 0.0);
    for t in 0..WARMUP + steps {
        plant.output(&mut y);
        let t0 = Instant::now();
        ctl.step(black_box(&y), black_box(&mut u));
        let dt = t0.elapsed();
        plant.apply(&u);
        if t + 1 == WARMUP {
            fallback0 = ctl.safeguards.fallback;
        }
        if t >= WARMUP {
            times.push(u32::try_from(dt.as_nanos()).unwrap_or(u32::MAX));
            s1 += y[0];
            s2 += y[0] * y[0];
        }
    }
    let n = steps as f64;
    (times, s2 / n - (s1 / n).powi(2), ctl.safeguards.fallback - fallback0)
}

/// The 1-, 5- and 15-minute load averages (Linux), for the record of the run.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// The median of an empty timed region: the cost of the two clock reads in every figure.
fn clock_overhead() -> u128 {
    let mut t: Vec<u128> = (0..100_000)
        .map(|_| {
            let t0 = Instant::now();
            black_box(());
            t0.elapsed().as_nanos()
        })
        .collect();
    t.sort_unstable();
    t[t.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; the first numeric argument is the number of steps
    let steps: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(1_000_000);
    println!("Controller::step latency, {steps} timed steps per case after {WARMUP} untimed ones (ns)");
    println!("The maximum is dominated by the operating system (preemption, interrupts) on a shared machine.");
    println!("Load average at start: {}; an empty timed region takes {} ns (median).", load_average(), clock_overhead());
    println!("| form | p | mean | median | 99 % | 99.99 % | max | var y1 | fallback |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for p in [1, 2] {
        for form in [Formulation::Shift, Formulation::Delta, Formulation::Continuous] {
            let (cfg, mut plant) = if p == 1 {
                (Config::new(form, 0.5, 2), Arx::new(1, &A1, &B1, &SIGMA1, 7))
            } else {
                let mut c = Config::new(form, 5.0, 2);
                if form == Formulation::Continuous {
                    c.rho = 1e-2; // as benches/mimo.rs
                }
                (c.with_channels(2), Arx::new(2, &A2, &B2, &L2, 7))
            };
            let (mut t, var, fallback) = measure(cfg, &mut plant, steps);
            let mean = t.iter().map(|&v| v as f64).sum::<f64>() / t.len() as f64;
            t.sort_unstable();
            let q = |f: f64| t[((t.len() as f64 * f).ceil() as usize).clamp(1, t.len()) - 1];
            println!(
                "| {} | {p} | {mean:.0} | {} | {} | {} | {} | {var:.3} | {fallback} |",
                form.name(),
                q(0.5),
                q(0.99),
                q(0.9999),
                t[t.len() - 1]
            );
        }
    }
    println!("Load average at end: {}", load_average());
}
