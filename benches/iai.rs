//! Instruction counts (Valgrind Callgrind) of the kernels: the estimator update,
//! DARE / CARE cold and warm (generic n = 2 and the n = 2 kernel), the redesign and the
//! full controller step with a fixed estimate (their difference is the filter step and
//! control law), the full sample per formulation, and one Monte Carlo lane block.
//! Exact and repeatable where wall clock is not: compared against
//! `benches/iai_baseline.json` by `python benches/iai_check.py` (`BENCHMARKS.md`,
//! "Instruction counts").
//!
//! A plain binary: `iai --list` prints the benchmark names, `iai NAME...` runs those
//! (all without a name). Each benchmark's setup runs first; only the call of
//! [`lqgltr_iai_measured`] (the kernel and the drop of its input) is counted, by
//! `valgrind --tool=callgrind --toggle-collect='*lqgltr_iai_measured*'`. Run natively
//! (`cargo bench --bench iai`), it runs every kernel once and prints its result.
//!
//! Valgrind runs no AVX-512 code (it does not emulate it), so the lane block is the
//! AVX2 one (4 lanes).

use std::hint::black_box;

use lqgltr::adaptive::{simulate, Config, Controller, Formulation, Run};
use lqgltr::estimate::{Estimator, Form, Method, Orders};
use lqgltr::lanes::run_lane_block;
use lqgltr::montecarlo::Runs;
use lqgltr::plant::{ArmaxPlant, Plant, PlantSpec, Scheduled};
use lqgltr::schedule::{Drift, Interpolation, Schedule};
use lqgltr::riccati::{care, dare};
use lqgltr::riccati::small::{care2_warm, dare2_warm, Sym2};
use lqgltr::rng::Rng;
use nalgebra::{DMatrix, Matrix1, Matrix2, Vector2};

// ZOH of (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.5, eq. (41) (benches/adaptive.rs)
const A: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];

/// Samples per benchmark run of the per-sample kernels (counts are totals).
const SAMPLES: usize = 1000;

// ------------------------------------------------------------------ estimator

/// An RLS estimator (d = 4) warmed up on 200 samples, and 1000 samples of ARX data.
fn estimator_setup(delta: bool) -> (Estimator, Vec<(f64, f64)>) {
    let form = if delta { Form::Delta { ts: 0.5 } } else { Form::Shift };
    let p0 = DMatrix::identity(4, 4) * 100.0;
    let mut est = Estimator::new(Orders::siso(2, 2, 0), Method::Rls, form, 0.99, &p0, &[0.0; 4]).unwrap();
    let mut rng = Rng::new(5);
    let (mut y1, mut y2, mut u1, mut u2) = (0.0, 0.0, 0.0, 0.0);
    let mut data = Vec::new();
    for t in 0..200 + SAMPLES {
        let u = rng.normal();
        let y = 1.2 * y1 - 0.44 * y2 + 0.1 * u1 + 0.07 * u2 + 0.3 * rng.normal();
        if t < 200 {
            est.update(y, u1);
        } else {
            data.push((y, u1));
        }
        (y2, y1, u2, u1) = (y1, y, u1, u);
    }
    (est, data)
}

fn estimator_update_x1000(input: (Estimator, Vec<(f64, f64)>)) -> f64 {
    let (mut est, data) = input;
    let mut s = 0.0;
    for (y, u) in data {
        s += est.update(black_box(y), u);
    }
    s
}

// ------------------------------------------------------------------ Riccati

/// The n = 2 problem of benches/riccati.rs; the warm start is the solution for A,
/// the problem is solved for A·1.001.
fn riccati_setup(continuous: bool) -> (Matrix2<f64>, Vector2<f64>, Matrix2<f64>) {
    let mut s = 0x1234_5678_u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let a = Matrix2::from_fn(|i, j| if i == j { if continuous { 0.3 } else { 1.05 } } else { 0.0 } + 0.4 * rnd());
    let b = Vector2::new(rnd(), rnd());
    let q = Matrix2::identity();
    let r = Matrix1::new(0.1);
    let x0 = if continuous { care(&a, &b, &q, &r, None) } else { dare(&a, &b, &q, &r, None) }.unwrap().x;
    (a * 1.001, b, x0)
}

fn riccati_n2_generic(input: (bool, bool, Matrix2<f64>, Vector2<f64>, Matrix2<f64>)) -> f64 {
    let (cont, warm, a, b, x0) = input;
    let (q, r) = (Matrix2::identity(), Matrix1::new(0.1));
    let x0 = warm.then_some(&x0);
    let s = if cont { care(&a, &b, &q, &r, x0) } else { dare(&a, &b, &q, &r, x0) };
    s.unwrap().x[(0, 0)]
}

fn riccati_args(cont: bool, warm: bool) -> (bool, bool, Matrix2<f64>, Vector2<f64>, Matrix2<f64>) {
    let (a, b, x0) = riccati_setup(cont);
    (cont, warm, a, b, x0)
}

fn kernel_args(cont: bool) -> (bool, [[f64; 2]; 2], [f64; 2], Sym2) {
    let (a, b, x0) = riccati_setup(cont);
    (cont, [[a[(0, 0)], a[(0, 1)]], [a[(1, 0)], a[(1, 1)]]], [b[0], b[1]], [x0[(0, 0)], x0[(0, 1)], x0[(1, 1)]])
}

fn riccati_n2_kernel(input: (bool, [[f64; 2]; 2], [f64; 2], Sym2)) -> f64 {
    let (cont, a, b, x0) = input;
    let q = [1.0, 0.0, 1.0];
    let s = if cont { care2_warm(&a, &b, &q, 0.1, &x0) } else { dare2_warm(&a, &b, &q, 0.1, &x0) };
    s.unwrap().0[0]
}

// ------------------------------------------------------------------ controller

/// A controller with a fixed estimate (the paper's 2nd-order model, θ̂ = (a, b) or
/// (α, β)) that already has a design, and 1000 outputs to feed it.
fn controller_setup(form: Formulation, rho: f64) -> (Controller, Vec<f64>) {
    let mut cfg = Config::new(form, 0.5, 2);
    cfg.rho = rho;
    cfg.estimate = false;
    cfg.warmup = 0;
    let (a, b) = ([-1.5, 0.56], [0.098, 0.07]);
    cfg.theta0 = Some(match form {
        Formulation::Shift => vec![a[0], a[1], b[0], b[1]],
        _ => {
            let (al, be, _) = lqgltr::poly::shift_to_delta(&a, &b, &[], 0.5);
            vec![al[0], al[1], be[0], be[1]]
        }
    });
    let mut ctl = Controller::new(cfg, 1).unwrap();
    ctl.step(&[0.0], &mut [0.0]);
    let mut rng = Rng::new(9);
    (ctl, (0..SAMPLES).map(|_| 0.3 * rng.normal()).collect())
}

fn controller_update_design_fixed_theta_x1000(input: (Controller, Vec<f64>)) -> f64 {
    let (mut ctl, ys) = input;
    let mut probe = [0.0];
    for y in ys {
        black_box(ctl.update_design(&[black_box(y)], &mut probe));
    }
    ctl.control_gain()[0]
}

fn controller_step_fixed_theta_x1000(input: (Controller, Vec<f64>)) -> f64 {
    let (mut ctl, ys) = input;
    let (mut s, mut u) = (0.0, [0.0]);
    for y in ys {
        ctl.step(&[black_box(y)], &mut u);
        s += u[0];
    }
    s
}

// ------------------------------------------------------------------ full sample

fn sample_setup(form: Formulation, rho: f64) -> (PlantSpec, Config) {
    let mut cfg = Config::new(form, 0.5, 2);
    cfg.rho = rho;
    (PlantSpec::Armax(ArmaxPlant::new(&A, &B, &[]).unwrap()), cfg)
}

fn plant_setup(form: Formulation, rho: f64) -> (ArmaxPlant, Config) {
    let mut cfg = Config::new(form, 0.5, 2);
    cfg.rho = rho;
    (ArmaxPlant::new(&A, &B, &[]).unwrap(), cfg)
}

// The paper's plant switching at t = 500 to one with its poles and zero moved (a step
// schedule; with `drift`, also a random walk of its coefficients).
fn scheduled_setup(interpolation: Interpolation, drift: f64) -> (Scheduled<ArmaxPlant>, Config) {
    let other = ([-1.1, 0.35, -0.03], [0.12, 0.05, -0.004]);
    let keys = [(A.to_vec(), B.to_vec(), vec![]), (other.0.to_vec(), other.1.to_vec(), vec![])];
    let drift = Drift { std: drift, seed: 1, keep_stable: true, keep_minimum_phase: true };
    let schedule = Schedule::new(1, vec![0, 500], &keys, interpolation, Some(drift)).unwrap();
    (Scheduled::armax(schedule.into()).unwrap(), Config::new(Formulation::Shift, 0.5, 2))
}

// `simulate` on the paper's plant, as `simulate` and `monte_carlo` run a
// single-channel plant (the loop compiled for it): plant, noise, estimator, redesign,
// filter, control law and statistics, 1000 samples.
fn full_sample_x1000<P: Plant>(input: (P, Config)) -> f64 {
    let (mut plant, cfg) = input;
    let sigma = [0.1f64.sqrt()];
    let run = Run::seeded(SAMPLES, 3, &sigma).window((1, SAMPLES));
    let r = simulate(&mut plant, &cfg, &run, &mut || Ok(())).unwrap();
    r.stats.var()[0]
}

// One AVX2 block of the lane engine: 4 seeds × 1000 samples (4000 seed-samples).
fn lane_block_4x1000(input: (PlantSpec, Config)) -> f64 {
    let (plant, cfg) = input;
    let sigma = [0.1f64.sqrt()];
    let r = run_lane_block(4, &Runs::new(&plant, &cfg, SAMPLES, &sigma, (1, SAMPLES)), &[3, 4, 5, 6])
        .expect("this CPU (as Valgrind reports it) runs 4 lanes")
        .unwrap();
    r.iter().map(|r| r.var[0]).sum()
}

// ------------------------------------------------------------------ the harness

/// A benchmark after its setup: the counted work, owning its input.
type Measured = Box<dyn FnOnce() -> f64>;

/// `name => kernel(setup(args))`: the setup runs before the counted region.
macro_rules! benchmarks {
    ($($name:literal => $kernel:ident($setup:ident($($arg:expr),*))),* $(,)?) => {
        &[$(($name, || {
            let input = $setup($($arg),*);
            Box::new(move || $kernel(input)) as Measured
        })),*]
    };
}

/// A benchmark's name and its setup, which returns the counted work.
type Benchmark = (&'static str, fn() -> Measured);

/// Every benchmark, named `group::kernel::case` (the names of the baseline).
const BENCHMARKS: &[Benchmark] = benchmarks![
    "estimator::estimator_update_x1000::shift" => estimator_update_x1000(estimator_setup(false)),
    "estimator::estimator_update_x1000::delta" => estimator_update_x1000(estimator_setup(true)),
    "riccati::riccati_n2_generic::dare_cold" => riccati_n2_generic(riccati_args(false, false)),
    "riccati::riccati_n2_generic::dare_warm" => riccati_n2_generic(riccati_args(false, true)),
    "riccati::riccati_n2_generic::care_cold" => riccati_n2_generic(riccati_args(true, false)),
    "riccati::riccati_n2_generic::care_warm" => riccati_n2_generic(riccati_args(true, true)),
    "riccati::riccati_n2_kernel::dare_warm" => riccati_n2_kernel(kernel_args(false)),
    "riccati::riccati_n2_kernel::care_warm" => riccati_n2_kernel(kernel_args(true)),
    "controller::controller_update_design_fixed_theta_x1000::shift" =>
        controller_update_design_fixed_theta_x1000(controller_setup(Formulation::Shift, 0.0)),
    "controller::controller_update_design_fixed_theta_x1000::delta" =>
        controller_update_design_fixed_theta_x1000(controller_setup(Formulation::Delta, 0.0)),
    "controller::controller_update_design_fixed_theta_x1000::shift_lq" =>
        controller_update_design_fixed_theta_x1000(controller_setup(Formulation::Shift, 0.01)),
    "controller::controller_update_design_fixed_theta_x1000::continuous" =>
        controller_update_design_fixed_theta_x1000(controller_setup(Formulation::Continuous, 1e-3)),
    "controller::controller_step_fixed_theta_x1000::shift" =>
        controller_step_fixed_theta_x1000(controller_setup(Formulation::Shift, 0.0)),
    "controller::controller_step_fixed_theta_x1000::delta" =>
        controller_step_fixed_theta_x1000(controller_setup(Formulation::Delta, 0.0)),
    "controller::controller_step_fixed_theta_x1000::shift_lq" =>
        controller_step_fixed_theta_x1000(controller_setup(Formulation::Shift, 0.01)),
    "controller::controller_step_fixed_theta_x1000::continuous" =>
        controller_step_fixed_theta_x1000(controller_setup(Formulation::Continuous, 1e-3)),
    "sample::full_sample_x1000::shift" => full_sample_x1000(plant_setup(Formulation::Shift, 0.0)),
    "sample::full_sample_x1000::delta" => full_sample_x1000(plant_setup(Formulation::Delta, 0.0)),
    "sample::full_sample_x1000::shift_lq" => full_sample_x1000(plant_setup(Formulation::Shift, 0.01)),
    "sample::full_sample_x1000::continuous" => full_sample_x1000(plant_setup(Formulation::Continuous, 1e-3)),
    "sample::full_sample_x1000::shift_switched" => full_sample_x1000(scheduled_setup(Interpolation::Step, 0.0)),
    "sample::full_sample_x1000::shift_interpolated" =>
        full_sample_x1000(scheduled_setup(Interpolation::Linear, 0.0)),
    "sample::full_sample_x1000::shift_drifting" => full_sample_x1000(scheduled_setup(Interpolation::Step, 1e-4)),
    "sample::lane_block_4x1000::shift" => lane_block_4x1000(sample_setup(Formulation::Shift, 0.0)),
    "sample::lane_block_4x1000::delta" => lane_block_4x1000(sample_setup(Formulation::Delta, 0.0)),
];

/// The counted region: Callgrind collects from the entry of this function to its return
/// (`--toggle-collect`), everything it calls included.
#[inline(never)]
fn lqgltr_iai_measured(run: Measured) -> f64 {
    run()
}

fn main() {
    // `cargo bench` passes `--bench`; flags other than `--list` are ignored
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list") {
        for (name, _) in BENCHMARKS {
            println!("{name}");
        }
        return;
    }
    let names: Vec<&str> = args.iter().map(String::as_str).filter(|a| !a.starts_with("--")).collect();
    if let Some(unknown) = names.iter().find(|n| !BENCHMARKS.iter().any(|(b, _)| b == *n)) {
        eprintln!("iai: no benchmark named {unknown:?} (iai --list names them)");
        std::process::exit(2);
    }
    for (name, make) in BENCHMARKS {
        if names.is_empty() || names.contains(name) {
            let run = make();
            println!("{name}: {}", black_box(lqgltr_iai_measured(black_box(run))));
        }
    }
}
