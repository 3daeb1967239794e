//! Tests of the C ABI: the error paths (NULL, invalid configuration, wrong state, NaN
//! set point) return codes and messages, the ABI's numbers are those of the core
//! controller, and a step allocates nothing after `lqgltr_controller_new` (a counting
//! global allocator, per thread, over 10⁵ closed-loop samples) in every form, for one
//! and for two channels, the samples of a failed Riccati solve included.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CStr;

use super::*;
use crate::mimo::MimoArmaxPlant;
use crate::plant::{ArmaxPlant, Plant};
use crate::rng::Rng;

/// The system allocator, counting the allocations of each thread (the tests run in
/// parallel: a thread counts only its own).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded to the system allocator unchanged
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract, forwarded
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract, forwarded
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract, forwarded
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, forwarded
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

// the paper's plant, ZOH of (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.5, eq. (41) (benches/adaptive.rs)
const A1: [f64; 3] = [-1.197_540_259_411_958_6, 0.440_550_437_558_718_3, -0.049_787_068_367_863_95];
const B1: [f64; 3] = [0.097_714_456_620_087_57, 0.069_250_243_542_869_3, -0.005_945_432_405_580_457];
// the quadruple-tank plant at Ts = 5 (benches/mimo.rs)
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

fn config(form: i32, rho: f64, p: u32) -> lqgltr_config {
    let mut c = lqgltr_config_default_for(form);
    c.ts = if p == 1 { 0.5 } else { 5.0 };
    c.rho = rho;
    c.p = p;
    c.has_u_max = 1;
    c.u_max = 50.0;
    c
}

fn last_error() -> String {
    // SAFETY: lqgltr_last_error never returns NULL and its string is NUL-terminated
    unsafe { CStr::from_ptr(lqgltr_last_error()) }.to_string_lossy().into_owned()
}

/// The allocations of a closed loop's steps.
#[derive(Debug, Default)]
struct Counts {
    /// In all steps.
    total: u64,
    /// The most allocations of one step.
    max_per_step: u64,
    /// The steps in which a Riccati solve failed (`riccati_failed`): the failure path
    /// (the error and its message) is exercised too.
    failed_solves: u64,
}

/// Closed loop of `samples` steps through the C ABI, the allocations counted inside
/// `lqgltr_controller_step` alone; and the last `u`.
fn closed_loop(cfg: &lqgltr_config, samples: usize) -> (Counts, Vec<f64>) {
    let p = cfg.p as usize;
    // SAFETY: a valid configuration without theta0
    let c = unsafe { lqgltr_controller_new(cfg) };
    assert!(!c.is_null(), "{}", last_error());
    let mut noise = Rng::new(7);
    let (mut y, mut u, mut e) = (vec![0.0; p], vec![0.0; p], vec![0.0; p]);
    let mut counts = Counts::default();
    let mut plant1 = ArmaxPlant::new(&A1, &B1, &[]).unwrap();
    let mut plant2 = MimoArmaxPlant::new(2, &A2, &B2, &[]).unwrap();
    for _ in 0..samples {
        if p == 1 {
            y[0] = plant1.output1(0.1 * noise.normal());
        } else {
            e.iter_mut().for_each(|v| *v = 0.05 * noise.normal());
            plant2.output(&e, &mut y);
        }
        // SAFETY: a live controller
        let sg = unsafe { (*c).inner.safeguards };
        let before = allocations();
        // SAFETY: a live controller, p doubles each
        let rc = unsafe { lqgltr_controller_step(c, y.as_ptr(), std::ptr::null(), u.as_mut_ptr()) };
        let n = allocations() - before;
        assert_eq!(rc, LQGLTR_OK, "{}", last_error());
        // SAFETY: a live controller
        let now = unsafe { (*c).inner.safeguards };
        counts.total += n;
        counts.max_per_step = counts.max_per_step.max(n);
        counts.failed_solves += now.riccati_failed - sg.riccati_failed;
        if p == 1 {
            plant1.push_input1(u[0]);
        } else {
            plant2.push_input(&u);
        }
    }
    // SAFETY: a live controller, freed once
    unsafe { lqgltr_controller_free(c) };
    (counts, u)
}

const STEPS: usize = 100_000;

/// One channel, every form, cheap control and LQ: no step allocates, not even one in
/// which a Riccati solve fails (its error carries a static message); the counts are
/// printed (`cargo test --lib capi -- --nocapture`).
#[test]
fn step_allocates_nothing_for_one_channel() {
    let mut failed = 0;
    for (name, form, rho) in [
        ("shift cheap control", LQGLTR_SHIFT, 0.0),
        ("delta cheap control", LQGLTR_DELTA, 0.0),
        ("shift LQ", LQGLTR_SHIFT, 0.01),
        ("delta LQ", LQGLTR_DELTA, 0.01),
        ("continuous", LQGLTR_CONTINUOUS, 1e-3),
    ] {
        let (counts, u) = closed_loop(&config(form, rho, 1), STEPS);
        println!("p = 1, {name}: {counts:?} in {STEPS} steps");
        assert!(u[0].is_finite(), "{name}: u = {u:?}");
        assert_eq!(counts.total, 0, "{name}: {counts:?}");
        failed += counts.failed_solves;
    }
    assert!(failed > 0, "no run exercised a failed Riccati solve");
}

/// Two channels, every form, the LQ and the continuous designs (DAREs and CAREs with
/// matrix weights, the ZOH of the compensator, the sampled-loop test, the LQ fallback),
/// at the plant's order (`N = 4` states) and one above it (`N = 6`): no step allocates
/// (the designs on matrices of compile-time size, their Riccati equations on the
/// doubling path), a failed solve included.
#[test]
fn step_allocates_nothing_for_two_channels() {
    let mut failed = 0;
    for (name, form, rho, order, imp) in [
        ("shift cheap control", LQGLTR_SHIFT, 0.0, 2, LQGLTR_ZOH_DIRECT),
        ("delta cheap control", LQGLTR_DELTA, 0.0, 2, LQGLTR_ZOH_DIRECT),
        ("shift LQ", LQGLTR_SHIFT, 0.01, 2, LQGLTR_ZOH_DIRECT),
        ("delta LQ", LQGLTR_DELTA, 0.01, 2, LQGLTR_ZOH_DIRECT),
        ("continuous", LQGLTR_CONTINUOUS, 1e-2, 2, LQGLTR_ZOH_DIRECT),
        ("continuous, zoh", LQGLTR_CONTINUOUS, 1e-2, 2, LQGLTR_ZOH),
        ("delta LQ, order 3", LQGLTR_DELTA, 0.01, 3, LQGLTR_ZOH_DIRECT),
        ("continuous, order 3", LQGLTR_CONTINUOUS, 1e-2, 3, LQGLTR_ZOH_DIRECT),
    ] {
        let mut cfg = config(form, rho, 2);
        cfg.order = order;
        cfg.continuous_impl = imp;
        let (counts, u) = closed_loop(&cfg, STEPS);
        println!("p = 2, {name}: {counts:?} in {STEPS} steps");
        assert!(u.iter().all(|v| v.is_finite()), "{name}: u = {u:?}");
        assert_eq!(counts.total, 0, "{name}: {counts:?}");
        failed += counts.failed_solves;
    }
    assert!(failed > 0, "no run exercised a failed Riccati solve");
}

#[test]
fn the_abi_steps_the_core_controller_bit_for_bit() {
    for (form, p) in [(LQGLTR_SHIFT, 1u32), (LQGLTR_DELTA, 1), (LQGLTR_CONTINUOUS, 1), (LQGLTR_DELTA, 2)] {
        let mut cfg = config(form, if form == LQGLTR_CONTINUOUS { 1e-3 } else { 0.0 }, p);
        cfg.seed = 11;
        // SAFETY: no theta0
        let core_cfg = unsafe { cfg.core_config() }.unwrap();
        let mut core = Controller::new(core_cfg, 11).unwrap();
        // SAFETY: a valid configuration
        let c = unsafe { lqgltr_controller_new(&cfg) };
        assert!(!c.is_null(), "{}", last_error());
        let mut rng = Rng::new(3);
        let (mut y, mut u, mut uc) = (vec![0.0; p as usize], vec![0.0; p as usize], vec![0.0; p as usize]);
        for _ in 0..300 {
            y.iter_mut().for_each(|v| *v = rng.normal());
            core.step(&y, &mut uc);
            // SAFETY: a live controller, p doubles each
            assert_eq!(unsafe { lqgltr_controller_step(c, y.as_ptr(), std::ptr::null(), u.as_mut_ptr()) }, LQGLTR_OK);
            assert_eq!(u.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), uc.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        }
        // SAFETY: a live controller
        unsafe { lqgltr_controller_free(c) };
    }
}

#[test]
fn the_default_configuration_is_the_cores() {
    let c = lqgltr_config_default();
    // SAFETY: no theta0
    let core = unsafe { c.core_config() }.unwrap();
    assert_eq!(core, Config::default());
    assert_eq!(c.seed, 0);
    assert_eq!(c.form, LQGLTR_DELTA);
    let cont = lqgltr_config_default_for(LQGLTR_CONTINUOUS);
    // SAFETY: no theta0
    assert_eq!(unsafe { cont.core_config() }.unwrap(), Config::new(Formulation::Continuous, 1.0, 2));
    assert_eq!(cont.rho, 1e-3);
}

#[test]
fn null_and_invalid_arguments_are_error_codes_with_messages() {
    // SAFETY: every pointer is NULL or valid; the functions check for NULL
    unsafe {
        assert!(lqgltr_controller_new(std::ptr::null()).is_null());
        assert_eq!(last_error(), "cfg is NULL");
        let mut bad = lqgltr_config_default();
        bad.ts = -1.0;
        assert!(lqgltr_controller_new(&bad).is_null());
        assert!(last_error().contains("Ts must be > 0"), "{}", last_error());
        bad = lqgltr_config_default();
        bad.form = 7;
        assert!(lqgltr_controller_new(&bad).is_null());
        assert!(last_error().contains("form = 7"), "{}", last_error());
        bad = lqgltr_config_default();
        let theta = [0.0; 3];
        bad.theta0 = theta.as_ptr();
        bad.theta0_len = theta.len();
        assert!(lqgltr_controller_new(&bad).is_null());
        assert!(last_error().contains("theta0 has 3 entries"), "{}", last_error());

        let (y, mut u) = ([0.5], [123.0]);
        assert_eq!(lqgltr_controller_step(std::ptr::null_mut(), y.as_ptr(), std::ptr::null(), u.as_mut_ptr()), LQGLTR_ERR_NULL);
        assert_eq!(lqgltr_controller_state_size(std::ptr::null()), 0);
        assert_eq!(lqgltr_controller_get_state(std::ptr::null(), u.as_mut_ptr()), LQGLTR_ERR_NULL);
        assert_eq!(lqgltr_controller_set_state(std::ptr::null_mut(), y.as_ptr()), LQGLTR_ERR_NULL);
        lqgltr_controller_free(std::ptr::null_mut());

        let c = lqgltr_controller_new(&lqgltr_config_default());
        assert!(!c.is_null());
        assert_eq!(lqgltr_controller_channels(c), 1);
        assert_eq!(lqgltr_controller_step(c, std::ptr::null(), std::ptr::null(), u.as_mut_ptr()), LQGLTR_ERR_NULL);
        assert_eq!(last_error(), "y is NULL");
        assert_eq!(lqgltr_controller_step(c, y.as_ptr(), std::ptr::null(), std::ptr::null_mut()), LQGLTR_ERR_NULL);
        let r = [f64::NAN];
        assert_eq!(lqgltr_controller_step(c, y.as_ptr(), r.as_ptr(), u.as_mut_ptr()), LQGLTR_ERR_NONFINITE);
        assert_eq!(u[0], 123.0, "u is not written on error");

        let n = lqgltr_controller_state_size(c);
        assert!(n > 3);
        let mut s = vec![0.0; n];
        assert_eq!(lqgltr_controller_get_state(c, s.as_mut_ptr()), LQGLTR_OK);
        s[0] = 1.0; // not the state vector's magic number
        assert_eq!(lqgltr_controller_set_state(c, s.as_ptr()), LQGLTR_ERR_INVALID);
        assert!(!last_error().is_empty());
        lqgltr_controller_free(c);
    }
}

#[test]
fn a_state_saved_through_the_abi_continues_bit_for_bit() {
    let cfg = config(LQGLTR_SHIFT, 0.0, 1);
    // SAFETY: valid configurations, live controllers, buffers of the sizes asked for
    unsafe {
        let a = lqgltr_controller_new(&cfg);
        let b = lqgltr_controller_new(&cfg);
        let mut rng = Rng::new(5);
        let (mut ua, mut ub) = ([0.0], [0.0]);
        for _ in 0..50 {
            let y = [rng.normal()];
            assert_eq!(lqgltr_controller_step(a, y.as_ptr(), std::ptr::null(), ua.as_mut_ptr()), LQGLTR_OK);
        }
        let mut s = vec![0.0; lqgltr_controller_state_size(a)];
        assert_eq!(lqgltr_controller_get_state(a, s.as_mut_ptr()), LQGLTR_OK);
        assert_eq!(lqgltr_controller_set_state(b, s.as_ptr()), LQGLTR_OK);
        for _ in 0..50 {
            let y = [rng.normal()];
            assert_eq!(lqgltr_controller_step(a, y.as_ptr(), std::ptr::null(), ua.as_mut_ptr()), LQGLTR_OK);
            assert_eq!(lqgltr_controller_step(b, y.as_ptr(), std::ptr::null(), ub.as_mut_ptr()), LQGLTR_OK);
            assert_eq!(ua[0].to_bits(), ub[0].to_bits());
        }
        lqgltr_controller_free(a);
        lqgltr_controller_free(b);
    }
}

#[test]
fn a_panic_inside_an_entry_point_is_an_error_code_with_its_message() {
    let code = guarded(|| panic!("a broken invariant"));
    assert_eq!(code, LQGLTR_ERR_PANIC);
    assert_eq!(last_error(), "internal error (panic): a broken invariant");
    let code = guarded(|| panic!("formatted {}", 7));
    assert_eq!(code, LQGLTR_ERR_PANIC);
    assert_eq!(last_error(), "internal error (panic): formatted 7");
}
