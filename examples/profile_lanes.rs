//! Run one Monte Carlo batch (for profilers and quick timing):
//! `cargo run --release --example profile_lanes -- [shift|delta] [lanes: 1|4|8|auto] [seeds] [N] [threads]`
//! (the paper's plant at Ts = 0.5, 2nd-order ARX model, RLS, cheap control).
use std::sync::atomic::AtomicBool;

use lqgltr::adaptive::{Config, Formulation};
use lqgltr::lanes::Lanes;
use lqgltr::montecarlo::{monte_carlo_lanes, Runs};
use lqgltr::plant::{ArmaxPlant, PlantSpec};

fn main() {
    let arg = |i: usize| std::env::args().nth(i);
    let form = match arg(1).as_deref() {
        Some("shift") => Formulation::Shift,
        _ => Formulation::Delta,
    };
    let lanes = Lanes::parse(arg(2).as_deref().unwrap_or("auto")).expect("lanes: auto, 1, 4 or 8");
    let n_seeds: u64 = arg(3).map_or(64, |s| s.parse().expect("seeds"));
    let n: usize = arg(4).map_or(3000, |s| s.parse().expect("N"));
    let threads: usize = arg(5).map_or(1, |s| s.parse().expect("threads"));
    let a = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
    let b = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];
    let plant = PlantSpec::Armax(ArmaxPlant::new(&a, &b, &[]).unwrap());
    let cfg = Config::new(form, 0.5, 2);
    let seeds: Vec<u64> = (0..n_seeds).collect();
    let cancel = AtomicBool::new(false);
    let t0 = std::time::Instant::now();
    let r = monte_carlo_lanes(&Runs::new(&plant, &cfg, n, &[0.1f64.sqrt()], (n / 3 + 1, n)), &seeds, Some(threads), &cancel, lanes).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    let total = (n_seeds as usize * n) as f64;
    println!(
        "{form:?}, {} lanes, {threads} threads: {:.2} ns/sample, {:.1} M samples/s, mean var {}",
        lanes.width(),
        dt / total * 1e9,
        total / dt / 1e6,
        r.iter().map(|r| r.var[0]).sum::<f64>() / r.len() as f64
    );
}
