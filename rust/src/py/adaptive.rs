//! Bindings of the adaptive loop: `simulate`, `monte_carlo`, `AdaptiveController`.
//!
//! Long runs release the GIL (`py.detach`) and come back for it every 65 536 samples
//! to check for signals, so Ctrl-C raises `KeyboardInterrupt` promptly. The partial
//! result of an interrupted run is discarded.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::to_py_err;
use crate::adaptive::{self, Config, ContinuousImpl, ContinuousPlant, Controller, Formulation, Noise, RecordSpec, Safeguards};
use super::estimate::{parse_method, real_arg};
use crate::montecarlo;
use crate::plant::{ArmaxPlant, PlantSpec, StateSpacePlant};
use crate::Error;

fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
    match d.get_item(key)? {
        Some(v) => v.extract::<T>().map_err(Into::into),
        None => Err(pyo3::exceptions::PyKeyError::new_err(format!("config is missing {key:?}"))),
    }
}

fn parse_form(s: &str) -> Result<Formulation, Error> {
    match s {
        "shift" => Ok(Formulation::Shift),
        "delta" => Ok(Formulation::Delta),
        "continuous" => Ok(Formulation::Continuous),
        other => Err(Error::InvalidValue(format!(
            "unknown form {other:?}: expected 'shift', 'delta' or 'continuous'"
        ))),
    }
}

/// Build a core `Config` from the dict the Python layer assembles (all keys present).
fn config_from(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<Config> {
    let form: String = get(d, "form")?;
    let form = parse_form(&form).map_err(|e| to_py_err(py, e))?;
    let method: String = get(d, "method")?;
    let method = parse_method(&method).map_err(|e| to_py_err(py, e))?;
    let mut c = Config::new(form, get(d, "ts")?, get(d, "order")?);
    c.nc = get(d, "nc")?;
    c.method = method;
    c.rho = get(d, "rho")?;
    c.mu = get(d, "mu")?;
    c.forgetting = get(d, "forgetting")?;
    c.p0 = get(d, "p0")?;
    c.theta0 = get(d, "theta0")?;
    c.estimate = get(d, "estimate")?;
    c.hg_min = get(d, "hg_min")?;
    c.nmp_rho = get(d, "nmp_rho")?;
    c.u_max = get(d, "u_max")?;
    c.warmup = get(d, "warmup")?;
    c.excitation = get(d, "excitation")?;
    let imp: String = get(d, "continuous_impl")?;
    c.continuous_impl = match imp.as_str() {
        "zoh" => ContinuousImpl::Zoh,
        "zoh-direct" => ContinuousImpl::ZohDirect,
        other => {
            return Err(to_py_err(
                py,
                Error::InvalidValue(format!("unknown continuous_impl {other:?}: expected 'zoh' or 'zoh-direct'")),
            ))
        }
    };
    Ok(c)
}

fn plant_from(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<PlantSpec> {
    let kind: String = get(d, "kind")?;
    let r = match kind.as_str() {
        "armax" => {
            let a: Vec<f64> = get(d, "a")?;
            let b: Vec<f64> = get(d, "b")?;
            let c: Vec<f64> = get(d, "c")?;
            ArmaxPlant::new(&a, &b, &c).map(PlantSpec::Armax)
        }
        "statespace" => {
            let f: Vec<f64> = get(d, "F")?;
            let g: Vec<f64> = get(d, "G")?;
            let h: Vec<f64> = get(d, "H")?;
            let k: Vec<f64> = get(d, "K")?;
            StateSpacePlant::new(&f, &g, &h, &k).map(PlantSpec::StateSpace)
        }
        other => Err(Error::InvalidValue(format!("unknown plant kind {other:?}"))),
    };
    r.map_err(|e| to_py_err(py, e))
}

fn safeguards_dict<'py>(py: Python<'py>, s: &Safeguards) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("small_hg", s.small_hg)?;
    d.set_item("riccati_failed", s.riccati_failed)?;
    d.set_item("nonfinite_estimate", s.nonfinite_estimate)?;
    d.set_item("unstable_zero", s.unstable_zero)?;
    d.set_item("saturated", s.saturated)?;
    d.set_item("nonfinite_control", s.nonfinite_control)?;
    d.set_item("unstable_loop", s.unstable_loop)?;
    Ok(d)
}

/// simulate(plant, config, n, sigma, seed, noise, window, trajectories, decimate) -> dict
#[pyfunction]
#[pyo3(signature = (plant, config, n, sigma, seed, noise, window, trajectories, decimate))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyDict>,
    config: &Bound<'py, PyDict>,
    n: usize,
    sigma: f64,
    seed: u64,
    noise: Option<PyReadonlyArray1<'py, f64>>,
    window: (usize, usize),
    trajectories: bool,
    decimate: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let mut p = plant_from(py, plant)?;
    let cfg = config_from(py, config)?;
    let noise_vec = noise_vec(py, &noise)?;
    let res = py.detach(|| {
        let nz = match &noise_vec {
            Some(v) => Noise::Given(v),
            None => Noise::Seeded { seed, sigma },
        };
        let mut check = || Python::attach(|py| py.check_signals()).map_err(|_| Error::Interrupted);
        adaptive::simulate(&mut p, &cfg, n, nz, window, RecordSpec { trajectories, decimate }, seed, &mut check)
    });
    let res = res.map_err(|e| to_py_err(py, e))?;
    result_dict(py, res, cfg.n_params())
}

fn result_dict(py: Python<'_>, res: adaptive::SimResult, np: usize) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("t", PyArray1::from_vec(py, res.t))?;
    out.set_item("y", PyArray1::from_vec(py, res.y))?;
    out.set_item("u", PyArray1::from_vec(py, res.u))?;
    let rows = res.theta.len() / np.max(1);
    let theta = PyArray1::from_vec(py, res.theta).reshape([rows, np])?;
    out.set_item("theta", theta)?;
    out.set_item("var", res.stats.var())?;
    out.set_item("ms", res.stats.ms())?;
    out.set_item("ms_u", res.stats.ms_u())?;
    out.set_item("window_mean", res.stats.window_mean)?;
    out.set_item("n", res.stats.n)?;
    out.set_item("safeguards", safeguards_dict(py, &res.safeguards)?)?;
    out.set_item("final_theta", PyArray1::from_vec(py, res.final_theta))?;
    out.set_item("control_gain", PyArray1::from_vec(py, res.control_gain))?;
    out.set_item("filter_gain", PyArray1::from_vec(py, res.filter_gain))?;
    out.set_item("diverged_at", res.diverged_at)?;
    Ok(out)
}

fn noise_vec(py: Python<'_>, noise: &Option<PyReadonlyArray1<'_, f64>>) -> PyResult<Option<Vec<f64>>> {
    match noise {
        Some(a) => {
            if a.ndim() != 1 {
                return Err(to_py_err(py, Error::Shape("noise must be one-dimensional".into())));
            }
            Ok(Some(a.as_array().iter().copied().collect()))
        }
        None => Ok(None),
    }
}

/// simulate_hybrid(plant, config, n, sigma, seed, noise, window, trajectories, decimate, substeps) -> dict
#[pyfunction]
#[pyo3(signature = (plant, config, n, sigma, seed, noise, window, trajectories, decimate, substeps))]
#[allow(clippy::too_many_arguments)]
fn simulate_hybrid<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyDict>,
    config: &Bound<'py, PyDict>,
    n: usize,
    sigma: f64,
    seed: u64,
    noise: Option<PyReadonlyArray1<'py, f64>>,
    window: (usize, usize),
    trajectories: bool,
    decimate: usize,
    substeps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let a: Vec<f64> = get(plant, "A")?;
    let b: Vec<f64> = get(plant, "B")?;
    let c: Vec<f64> = get(plant, "C")?;
    let p = ContinuousPlant::new(&a, &b, &c).map_err(|e| to_py_err(py, e))?;
    let cfg = config_from(py, config)?;
    let noise_vec = noise_vec(py, &noise)?;
    let res = py.detach(|| {
        let nz = match &noise_vec {
            Some(v) => Noise::Given(v),
            None => Noise::Seeded { seed, sigma },
        };
        let mut check = || Python::attach(|py| py.check_signals()).map_err(|_| Error::Interrupted);
        adaptive::simulate_hybrid(&p, &cfg, substeps, n, nz, window, RecordSpec { trajectories, decimate }, seed, &mut check)
    });
    let res = res.map_err(|e| to_py_err(py, e))?;
    result_dict(py, res, cfg.n_params())
}

/// monte_carlo(plant, config, n, sigma, window, seeds, threads) -> dict of arrays
#[pyfunction]
#[pyo3(signature = (plant, config, n, sigma, window, seeds, threads=None))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyDict>,
    config: &Bound<'py, PyDict>,
    n: usize,
    sigma: f64,
    window: (usize, usize),
    seeds: Vec<u64>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = plant_from(py, plant)?;
    let cfg = config_from(py, config)?;
    // validate once here so that a bad argument raises before any thread starts
    Controller::new(cfg.clone(), 0).map_err(|e| to_py_err(py, e))?;
    let cancel = AtomicBool::new(false);
    let res = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            let cancel_ref = &cancel;
            let pref = &p;
            let cref = &cfg;
            let seeds_ref = &seeds;
            s.spawn(move || {
                let r = montecarlo::monte_carlo(pref, cref, n, sigma, window, seeds_ref, threads, cancel_ref);
                let _ = tx.send(r);
            });
            // this thread is the one Python delivers signals to: poll for Ctrl-C
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(r) => return r,
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        if Python::attach(|py| py.check_signals()).is_err() {
                            cancel.store(true, Ordering::Relaxed);
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(Error::NotConverged("Monte Carlo worker stopped unexpectedly".into()))
                    }
                }
            }
        })
    });
    let res = res.map_err(|e| to_py_err(py, e))?;
    let out = PyDict::new(py);
    out.set_item("var", PyArray1::from_vec(py, res.iter().map(|r| r.var).collect()))?;
    out.set_item("ms", PyArray1::from_vec(py, res.iter().map(|r| r.ms).collect()))?;
    out.set_item("ms_u", PyArray1::from_vec(py, res.iter().map(|r| r.ms_u).collect()))?;
    out.set_item("diverged_at", res.iter().map(|r| r.diverged_at.unwrap_or(0)).collect::<Vec<u64>>())?;
    let mut total = Safeguards::default();
    for r in &res {
        total.add(&r.safeguards);
    }
    out.set_item("safeguards", safeguards_dict(py, &total)?)?;
    out.set_item("seed_safeguards", seed_safeguards_dict(py, &res)?)?;
    Ok(out)
}

/// Per-seed safeguard counts: name -> `u64` array in the order of the seeds (same names
/// as [`safeguards_dict`]), for studies that tabulate them per run.
fn seed_safeguards_dict<'py>(py: Python<'py>, res: &[montecarlo::SeedResult]) -> PyResult<Bound<'py, PyDict>> {
    type Field = fn(&Safeguards) -> u64;
    let fields: [(&str, Field); 7] = [
        ("small_hg", |s| s.small_hg),
        ("riccati_failed", |s| s.riccati_failed),
        ("nonfinite_estimate", |s| s.nonfinite_estimate),
        ("unstable_zero", |s| s.unstable_zero),
        ("saturated", |s| s.saturated),
        ("nonfinite_control", |s| s.nonfinite_control),
        ("unstable_loop", |s| s.unstable_loop),
    ];
    let d = PyDict::new(py);
    for (name, get) in fields {
        d.set_item(name, PyArray1::from_vec(py, res.iter().map(|r| get(&r.safeguards)).collect()))?;
    }
    Ok(d)
}

/// The adaptive controller for a user's own plant: `step(y) -> u`.
#[pyclass(name = "_AdaptiveController", module = "lqgltr._core", subclass)]
struct PyController {
    inner: Controller,
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (config, seed=0))]
    fn new(py: Python<'_>, config: &Bound<'_, PyDict>, seed: u64) -> PyResult<Self> {
        let cfg = config_from(py, config)?;
        let inner = Controller::new(cfg, seed).map_err(|e| to_py_err(py, e))?;
        Ok(PyController { inner })
    }

    /// One sample: measured `y[t]` in, control `u[t]` out (a real number; anything else
    /// gets a typed error, as for `Estimator.update`).
    fn step(&mut self, y: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self.inner.step(real_arg(y, "y")?))
    }

    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.theta())
    }

    fn set_theta(&mut self, py: Python<'_>, theta: Vec<f64>) -> PyResult<()> {
        self.inner.set_theta(&theta).map_err(|e| to_py_err(py, e))
    }

    /// Fault injection for tests: the next sample's redesign sees `theta` (NaN allowed).
    fn _inject_theta(&mut self, py: Python<'_>, theta: Vec<f64>) -> PyResult<()> {
        self.inner.inject_theta(&theta).map_err(|e| to_py_err(py, e))
    }

    #[getter]
    fn control_gain<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.control_gain())
    }

    #[getter]
    fn filter_gain<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.filter_gain())
    }

    #[getter]
    fn has_design(&self) -> bool {
        self.inner.has_design()
    }

    #[getter]
    fn safeguards<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        safeguards_dict(py, &self.inner.safeguards)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_hybrid, m)?)?;
    m.add_class::<PyController>()?;
    Ok(())
}
