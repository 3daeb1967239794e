//! Scaling figures (criterion): ns per adaptive sample against the model order 1…8
//! (`simulate`, shift and delta cheap control, the paper's plant at Ts = 0.5, RLS), and
//! Monte Carlo throughput against threads (1, 2) and lanes (1 = the scalar engine,
//! 4 = AVX2, 8 = AVX-512; widths the CPU lacks are skipped), 64 seeds × 3000 samples.
//!
//! cargo bench --bench scaling -- --warm-up-time 1 --measurement-time 3

use std::hint::black_box;
use std::sync::atomic::AtomicBool;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lqgltr::adaptive::{simulate, Config, Formulation, Run};
use lqgltr::lanes::{cpu_width, Lanes};
use lqgltr::montecarlo::{monte_carlo_lanes, Runs};
use lqgltr::plant::{ArmaxPlant, PlantSpec};

// ZOH of (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.5, eq. (41) (benches/adaptive.rs)
const A: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];

const SAMPLES: usize = 20_000;

fn run(cfg: &Config, seed: u64) -> lqgltr::adaptive::SimResult {
    let mut p = ArmaxPlant::new(&A, &B, &[]).unwrap();
    simulate(&mut p, cfg, &Run::seeded(SAMPLES, seed, &[0.1f64.sqrt()]).window((SAMPLES / 3, SAMPLES)), &mut || Ok(()))
    .unwrap()
}

fn per_sample_vs_order(c: &mut Criterion) {
    let mut g = c.benchmark_group("sample_vs_order");
    g.throughput(Throughput::Elements(SAMPLES as u64));
    for form in [Formulation::Shift, Formulation::Delta] {
        for order in 1..=8 {
            let cfg = Config::new(form, 0.5, order);
            // a run stops where it diverges: time a seed whose run goes the whole way
            let Some(seed) = (1..200).find(|s| run(&cfg, *s).diverged_at.is_none()) else {
                eprintln!("{} order {order}: every run of seeds 1..200 diverges, not timed", form.name());
                continue;
            };
            g.bench_function(BenchmarkId::new(form.name(), order), |b| b.iter(|| black_box(run(&cfg, seed).stats.var())));
        }
    }
    g.finish();
}

fn monte_carlo_threads_lanes(c: &mut Criterion) {
    let mut g = c.benchmark_group("monte_carlo_64x3000");
    g.sample_size(10);
    g.throughput(Throughput::Elements(64 * 3000));
    let plant = PlantSpec::Armax(ArmaxPlant::new(&A, &B, &[]).unwrap());
    let seeds: Vec<u64> = (0..64).collect();
    let cancel = AtomicBool::new(false);
    for form in [Formulation::Shift, Formulation::Delta] {
        let cfg = Config::new(form, 0.5, 2);
        for threads in [1usize, 2] {
            for lanes in [1usize, 4, 8] {
                if lanes > cpu_width() {
                    continue;
                }
                let l = if lanes == 1 { Lanes::Scalar } else { Lanes::Width(lanes) };
                g.bench_function(BenchmarkId::new(format!("{}_threads{threads}", form.name()), format!("lanes{lanes}")), |b| {
                    b.iter(|| black_box(monte_carlo_lanes(&Runs::new(&plant, &cfg, 3000, &[0.1f64.sqrt()], (1001, 3000)), &seeds, Some(threads), &cancel, l).unwrap()))
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, per_sample_vs_order, monte_carlo_threads_lanes);
criterion_main!(benches);
