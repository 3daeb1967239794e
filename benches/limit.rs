//! The library's sample against the hand-written limit (`benches/limit_loop.rs`), in
//! one run: the paper's plant (41), default `Config` (cheap control (12)/(24)), shift
//! and delta form. Both sides run the same plant (`limit_loop::Plant`) and the same
//! Welford statistics; the library side takes its noise from `lqgltr::rng::Rng` and its
//! control from `Controller::step`, the limit side from its own generator and
//! controller. Both are started on seed 3 and run the warm-up and 1000 more samples
//! outside the timed region; each timed iteration runs the next 1000 samples from a
//! copy of that state (the samples `tests/limit_matches_library.rs` checks to be the
//! library's numbers bit for bit, with no LQ design after the warm-up).
//!
//! `cargo bench --bench limit` prints criterion's figures per 1000 samples and then,
//! per form, the mean time per sample of each side over all of criterion's timed
//! iterations and their ratio (library / limit).
//!
//! `limit --count shift` (or `delta`) runs, without criterion, the preamble and then
//! `Library::run` and `Limit::run` once each over the same 1000 samples: the binary
//! to count under Valgrind, e.g.
//! `valgrind --tool=callgrind --toggle-collect='*counted_limit*' target/release/deps/limit-* --count shift`
//! (`*counted_library*` for the library; instructions per sample: the count / 1000).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use lqgltr::adaptive::{Config, Controller, Formulation};
use lqgltr::rng::Rng;

#[allow(dead_code)] // the test's accessors (`Controller::theta`, `Welford::var`) are not used here
#[path = "limit_loop.rs"]
mod limit_loop;

use limit_loop::{Limit, Plant, Welford, TS};

/// Samples per timed iteration.
const SAMPLES: usize = 1000;
/// Samples run before the timed ones (the warm-up and the first transient).
const PREAMBLE: usize = 1000;
const SEED: u64 = 3;

/// The library's sample: its noise generator and its controller on the limit's plant.
#[derive(Clone)]
struct Library {
    plant: Plant,
    noise: Rng,
    sigma: f64,
    ctl: Controller,
    stats: Welford,
}

impl Library {
    fn new(form: Formulation, seed: u64, sigma: f64) -> Self {
        Library {
            plant: Plant::new(seed, sigma),
            noise: Rng::new(seed),
            sigma,
            ctl: Controller::new(Config::new(form, TS, 2), seed).unwrap(),
            stats: Welford::default(),
        }
    }

    #[inline(never)]
    fn run(&mut self, n: usize) -> f64 {
        let mut u = [0.0];
        for _ in 0..n {
            let e = self.sigma * self.noise.normal();
            let y = self.plant.output(e);
            self.ctl.step(&[y], &mut u);
            self.plant.push_input(u[0]);
            self.stats.push(y, u[0]);
            black_box((y, u[0]));
        }
        u[0]
    }
}

/// Criterion's timed iterations of `run` on copies of `start` (the copy outside the
/// timed region), with the total time and sample count of all of them.
fn bench<S: Clone>(c: &mut Criterion, name: &str, start: &S, run: fn(&mut S, usize) -> f64) -> f64 {
    let (mut total, mut samples) = (Duration::ZERO, 0u64);
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut t = Duration::ZERO;
            for _ in 0..iters {
                let mut s = start.clone();
                let t0 = Instant::now();
                black_box(run(&mut s, SAMPLES));
                t += t0.elapsed();
            }
            total += t;
            samples += iters * SAMPLES as u64;
            t
        })
    });
    total.as_secs_f64() / samples as f64
}

/// The two states after the preamble, checked to be the same loop.
fn start<const DELTA: bool>(sigma: f64) -> (Library, Limit<DELTA>) {
    let form = if DELTA { Formulation::Delta } else { Formulation::Shift };
    let mut lib = Library::new(form, SEED, sigma);
    lib.run(PREAMBLE);
    let mut lim = Limit::<DELTA>::new(SEED, sigma);
    lim.run(PREAMBLE);
    // the two loops are in the same state: the same statistics, to the bit
    assert_eq!(lib.stats.sum_y2.to_bits(), lim.stats.sum_y2.to_bits(), "{form:?}: the runs differ");
    assert_eq!(lib.stats.sum_u2.to_bits(), lim.stats.sum_u2.to_bits(), "{form:?}: the runs differ");
    // and so are the timed samples, with no LQ design (which the limit does not compute)
    let (mut l2, mut m2) = (lib.clone(), lim.clone());
    assert_eq!(l2.run(SAMPLES).to_bits(), m2.run(SAMPLES).to_bits(), "{form:?}: the timed runs differ");
    assert_eq!(m2.ctl.lq_needed, 0, "{form:?}: an LQ design in the timed samples");
    (lib, lim)
}

/// The `--count` run: the library's and the limit's timed samples once each, each in
/// a function of its own for Callgrind's `--toggle-collect`.
fn count<const DELTA: bool>(sigma: f64) -> (f64, f64) {
    let (mut lib, mut lim) = start::<DELTA>(sigma);
    (counted_library(&mut lib), counted_limit(&mut lim))
}

#[inline(never)]
fn counted_library(lib: &mut Library) -> f64 {
    lib.run(SAMPLES)
}

#[inline(never)]
fn counted_limit<const DELTA: bool>(lim: &mut Limit<DELTA>) -> f64 {
    lim.run(SAMPLES)
}

/// Both sides of one form under criterion; the line of the ratio.
fn compare<const DELTA: bool>(c: &mut Criterion, sigma: f64) -> String {
    let (lib, lim) = start::<DELTA>(sigma);
    let name = if DELTA { "delta" } else { "shift" };
    let t_lib = bench(c, &format!("limit/{name}/library_x{SAMPLES}"), &lib, Library::run);
    let t_lim = bench(c, &format!("limit/{name}/limit_x{SAMPLES}"), &lim, Limit::<DELTA>::run);
    format!(
        "{name}: library {:.1} ns/sample, limit {:.1} ns/sample, library / limit = {:.2}",
        t_lib * 1e9,
        t_lim * 1e9,
        t_lib / t_lim
    )
}

fn main() {
    let sigma = 0.1f64.sqrt();
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--count") {
        let form = Formulation::parse(args.get(i + 1).map_or("shift", String::as_str)).unwrap();
        let (a, b) = if form == Formulation::Shift { count::<false>(sigma) } else { count::<true>(sigma) };
        assert_eq!(a.to_bits(), b.to_bits(), "{form:?}: the runs differ");
        println!("{}: u after {SAMPLES} timed samples {a}", form.name());
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    let lines = [compare::<false>(&mut c, sigma), compare::<true>(&mut c, sigma)];
    c.final_summary();
    for l in lines {
        println!("{l}");
    }
}
