//! The lane engine against the scalar engine, seed by seed and bit for bit: every
//! field of [`SeedResult`] (`var`, `ms`, `ms_u` compared by their bits, the safeguard
//! counts, `diverged_at`) — tolerance zero. Runs on the widths this CPU has (on a CPU
//! without AVX2 there is nothing to compare and the tests say so).

use std::sync::atomic::AtomicBool;

use super::*;
use crate::adaptive::Config;
use crate::montecarlo::{monte_carlo_lanes, Runs};
use crate::plant::{ArmaxPlant, StateSpacePlant};

// ZOH of (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.5, eq. (41) (benches/adaptive.rs)
const A: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];

fn paper() -> PlantSpec {
    PlantSpec::Armax(ArmaxPlant::new(&A, &B, &[]).unwrap())
}

/// `(s+5)/((s+1)(s+2)(s+3))` in controllable canonical form, ZOH at `ts`, with white
/// measurement noise (`k = 0`).
fn paper_state_space(ts: f64) -> PlantSpec {
    let a = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0];
    let (f, g) = crate::sampling::zoh(&a, &[0.0, 0.0, 1.0], 3, 1, ts).unwrap();
    PlantSpec::StateSpace(StateSpacePlant::new(&f, &g, &[5.0, 1.0, 0.0], &[0.0; 3]).unwrap())
}

fn widths() -> Vec<usize> {
    let w: Vec<usize> = [4, 8].into_iter().filter(|w| *w <= cpu_width()).collect();
    if w.is_empty() {
        eprintln!("this CPU has no AVX2: the lane engine is not run here");
    }
    w
}

fn same(a: &SeedResult, b: &SeedResult) -> bool {
    a.var[0].to_bits() == b.var[0].to_bits()
        && a.ms[0].to_bits() == b.ms[0].to_bits()
        && a.ms_u[0].to_bits() == b.ms_u[0].to_bits()
        && a.safeguards == b.safeguards
        && a.diverged_at == b.diverged_at
}

/// Runs `seeds` on the scalar engine and on every width; returns the scalar results
/// (after asserting equality) and the number of seed comparisons made.
fn compare(name: &str, plant: &PlantSpec, cfg: &Config, n: usize, seeds: &[u64], threads: usize) -> (Vec<SeedResult>, usize) {
    assert!(supported(cfg), "{name}: the lane engine must cover this configuration");
    let cancel = AtomicBool::new(false);
    let sigma = 0.1f64.sqrt();
    let window = (n / 3 + 1, n);
    let reference = monte_carlo_lanes(&Runs::new(plant, cfg, n, &[sigma], window), seeds, Some(threads), &cancel, Lanes::Scalar).unwrap();
    let mut compared = 0;
    for w in widths() {
        let got = monte_carlo_lanes(&Runs::new(plant, cfg, n, &[sigma], window), seeds, Some(threads), &cancel, Lanes::Width(w)).unwrap();
        assert_eq!(got.len(), reference.len());
        for (i, (g, r)) in got.iter().zip(&reference).enumerate() {
            assert!(same(g, r), "{name}, {w} lanes, seed {}: lanes {g:?} vs scalar {r:?}", seeds[i]);
            compared += 1;
        }
    }
    (reference, compared)
}

#[test]
fn lanes_equal_the_scalar_engine_seed_by_seed() {
    let plant = paper();
    let seeds: Vec<u64> = (0..1000).collect();
    let mut total = 0;
    for form in [Formulation::Shift, Formulation::Delta] {
        let cfg = Config::new(form, 0.5, 2);
        let (res, c) = compare(form.name(), &plant, &cfg, 300, &seeds, 2);
        total += c;
        // the branches the lanes must get right did act in this set of runs
        let sum = |f: fn(&SeedResult) -> u64| res.iter().map(f).sum::<u64>();
        assert!(sum(|r| r.safeguards.small_hg) > 0, "{form:?}: small_hg never acted");
        assert!(sum(|r| r.safeguards.unstable_zero) > 0, "{form:?}: the unstable-zero fallback never acted");
    }
    eprintln!("{total} seed results compared bit for bit");
}

#[test]
fn lanes_equal_the_scalar_engine_across_orders_plants_and_safeguards() {
    let seeds: Vec<u64> = (1000..1203).collect(); // not a multiple of 8: a padded last block
    let paper = paper();
    // an ARMAX plant (C ≠ 1) with a non-minimum-phase zero, and a state-space plant
    let nmp = PlantSpec::Armax(ArmaxPlant::new(&[-1.5, 0.7], &[0.5, 1.0], &[0.3]).unwrap());
    let ss = PlantSpec::StateSpace(
        StateSpacePlant::new(&[1.2, 1.0, -0.35, 0.0], &[0.1, 0.08], &[1.0, 0.0], &[0.5, -0.2]).unwrap(),
    );
    // a double pole at 2 and a zero at -2
    let unstable_nmp = PlantSpec::Armax(ArmaxPlant::new(&[-4.0, 4.0], &[0.5, 1.0], &[0.3]).unwrap());
    let fast = paper_state_space(0.005);
    let (mut total, mut diverged, mut saturated, mut open_loop, mut fallback) = (0, 0, 0, 0, 0);
    for form in [Formulation::Shift, Formulation::Delta] {
        for order in 1..=MAX_LANE_ORDER {
            let cfg = Config::new(form, 0.5, order);
            total += compare(&format!("{form:?} order {order}"), &paper, &cfg, 200, &seeds, 2).1;
        }
        // forgetting with the trace bound acting, saturation, a nonzero θ0 and P0
        let mut cfg = Config::new(form, 0.2, 2);
        cfg.forgetting = 0.9;
        cfg.p0 = 10.0;
        cfg.u_max = Some(0.5);
        cfg.theta0 = Some(vec![-1.0, 0.2, 0.1, 0.05]);
        let (r, c) = compare(&format!("{form:?} forgetting"), &nmp, &cfg, 1500, &seeds, 2);
        total += c;
        saturated += r.iter().map(|r| r.safeguards.saturated).sum::<u64>();
        // the fallback off on an unstable plant with a non-minimum-phase zero: the
        // unstable-zero refusals open the loop, and runs diverge
        let mut cfg = Config::new(form, 0.5, 2);
        cfg.nmp_rho = 0.0;
        cfg.warmup = 3;
        cfg.excitation = 3.0;
        let (r, c) = compare(&format!("{form:?} nmp_rho = 0"), &unstable_nmp, &cfg, 400, &seeds, 1);
        total += c;
        diverged += r.iter().filter(|r| r.diverged_at.is_some()).count();
        open_loop += r.iter().map(|r| r.safeguards.open_loop).sum::<u64>();
        // the paper's plant sampled fast: |hg| refusals most samples, the held design
        // tested against the current model, the LQ fallback taking its place
        let cfg = Config::new(form, 0.005, 2);
        let (r, c) = compare(&format!("{form:?} Ts = 0.005"), &fast, &cfg, 1500, &seeds[..64], 2);
        total += c;
        fallback += r.iter().map(|r| r.safeguards.fallback).sum::<u64>();
        let cfg = Config::new(form, 0.5, 3);
        total += compare(&format!("{form:?} state space"), &ss, &cfg, 300, &seeds, 2).1;
    }
    assert!(diverged > 0, "no run diverged: the divergence path was not exercised");
    assert!(open_loop > 0, "the loop never opened");
    assert!(fallback > 0, "the fallback never acted");
    assert!(saturated > 0, "saturation never acted");
    eprintln!("{total} seed results compared bit for bit ({diverged} diverged runs)");
}

#[test]
fn lane_results_do_not_depend_on_the_thread_count() {
    let plant = paper();
    let seeds: Vec<u64> = (0..37).collect();
    let cfg = Config::new(Formulation::Delta, 0.5, 2);
    let cancel = AtomicBool::new(false);
    let run = |t| monte_carlo_lanes(&Runs::new(&plant, &cfg, 500, &[0.3], (100, 500)), &seeds, Some(t), &cancel, Lanes::Auto).unwrap();
    let (a, b, c) = (run(1), run(2), run(3));
    for ((x, y), z) in a.iter().zip(&b).zip(&c) {
        assert!(same(x, y) && same(x, z));
    }
}

#[test]
fn what_the_lanes_cover() {
    let c = Config::new(Formulation::Shift, 0.5, 2);
    assert!(supported(&c));
    let mut lq = c.clone();
    lq.rho = 0.01;
    assert!(!supported(&lq));
    assert!(!supported(&Config::new(Formulation::Continuous, 0.5, 2)));
    assert!(!supported(&Config::new(Formulation::Delta, 0.5, MAX_LANE_ORDER + 1)));
    let mut fixed = c.clone();
    fixed.estimate = false;
    assert!(!supported(&fixed));
    let mut armax = c.clone();
    armax.nc = 1;
    armax.method = crate::estimate::Method::Rplr;
    assert!(!supported(&armax));
    assert_eq!(Lanes::parse("1").unwrap().width(), 1);
    assert!(Lanes::parse("3").is_err());
    assert!(Lanes::Width(8).width() <= cpu_width());
}

#[test]
fn lanes_run_a_scheduled_plant_as_the_scalar_engine_does() {
    use crate::plant::Scheduled;
    use crate::schedule::{Drift, Interpolation, Schedule};
    let other = (vec![-1.1, 0.35, -0.03], vec![0.12, 0.05, -0.004]);
    let keys = [(A.to_vec(), B.to_vec(), vec![]), (other.0, other.1, vec![])];
    let seeds: Vec<u64> = (0..64).collect();
    let mut total = 0;
    for (interpolation, std) in [(Interpolation::Step, 0.0), (Interpolation::Linear, 0.0), (Interpolation::Step, 1e-3)] {
        let drift = Drift { std, seed: 4, keep_stable: true, keep_minimum_phase: true };
        let schedule = Schedule::new(1, vec![0, 150], &keys, interpolation, Some(drift)).unwrap();
        let plant = PlantSpec::ScheduledArmax(Scheduled::armax(schedule.into()).unwrap());
        assert!(supported_plant(&plant));
        for form in [Formulation::Shift, Formulation::Delta] {
            let (_, c) = compare(&format!("{interpolation:?} {std} {}", form.name()), &plant, &Config::new(form, 0.5, 2), 400, &seeds, 2);
            total += c;
        }
    }
    eprintln!("{total} seed results of scheduled plants compared bit for bit");
}
