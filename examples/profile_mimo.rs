//! Run one long multivariable adaptive simulation (for profilers and instruction counts):
//! `cargo run --release --example profile_mimo -- shift [samples] [rho]` — the 2 × 2
//! quadruple tank (P-, Ts = 5 s) with a 2nd-order 2 × 2 model (p = 2, n = 2; docs/mimo.md).
//! Instructions per sample: run under `valgrind --tool=callgrind` with two sample counts
//! and divide the difference of the totals by the difference of the counts.
use lqgltr::adaptive::{simulate, Config, Formulation, Run};
use lqgltr::mimo::MimoArmaxPlant;

fn main() {
    let form = match std::env::args().nth(1).as_deref() {
        Some("delta") => Formulation::Delta,
        Some("continuous") => Formulation::Continuous,
        _ => Formulation::Shift,
    };
    let n: usize = std::env::args().nth(2).map(|s| s.parse().expect("samples must be an integer")).unwrap_or(2_000_000);
    // lqgltr.quadtank.arx_plant("P-", Ts=5.0)
    let a = [-1.7345138936739246, 0.0, 0.0, -1.7926032613260354, 0.7489875169353851, 0.0, 0.0, 0.8008712994753947];
    let b = [
        0.20004323804532795, 0.011380753328161531, 0.006044913620474506, 0.15276454274127071,
        -0.1622666674209753, 0.010335507777214929, 0.005613661177008223, -0.129307350205795,
    ];
    let mut p = MimoArmaxPlant::new(2, &a, &b, &[]).unwrap();
    let mut base = Config::new(form, 5.0, 2);
    if let Some(rho) = std::env::args().nth(3) {
        base.rho = rho.parse().expect("rho must be a number");
    }
    let cfg = base.with_channels(2);
    let chol = [0.1, 0.0, 0.02, 0.08];
    let t0 = std::time::Instant::now();
    let r = simulate(&mut p, &cfg, &Run::seeded(n, 1, &chol).window((n / 2, n)), &mut || Ok(())).unwrap();
    println!("{:?}: {:.1} ns/sample, var {:?}, safeguards {:?}", form, t0.elapsed().as_secs_f64() / n as f64 * 1e9,
        r.stats.var(), r.safeguards);
}
