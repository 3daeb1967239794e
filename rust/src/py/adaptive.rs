//! Bindings of the adaptive loop: `simulate`, `monte_carlo`, `AdaptiveController`.
//!
//! Long runs release the GIL (`py.detach`) and come back for it every 65 536 samples
//! to check for signals, so Ctrl-C raises `KeyboardInterrupt` promptly. The partial
//! result of an interrupted run is discarded.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use super::estimate::{channel_values, real_arg};
use super::field_error;
use crate::adaptive::{
    self, Config, ContinuousImpl, ControlLaw, Controller, Exogenous, Formulation, Noise, RecordSpec, Safeguards, Signal,
    MAX_ORDER,
};
use crate::estimate::{self, Method};
use crate::mimo::MAX_CHANNELS;
use crate::montecarlo::{self, Runs};
use crate::plant::{ArmaxPlant, ContinuousPlant, PlantSpec, StateSpacePlant};
use crate::state::{self, Stateful};
use crate::Error;

/// `lqgltr.LoopConfig`, read attribute by attribute into the core's [`Config`]
/// (Python names: `Ts`, `P0`). The values are checked by [`Config::validate`].
#[derive(FromPyObject)]
struct LoopConfigArg {
    form: Formulation,
    #[pyo3(attribute("Ts"))]
    ts: f64,
    order: usize,
    nc: usize,
    method: Method,
    rho: f64,
    mu: f64,
    forgetting: f64,
    #[pyo3(attribute("P0"))]
    p0: f64,
    theta0: Option<Vec<f64>>,
    estimate: bool,
    hg_min: f64,
    nmp_rho: f64,
    u_max: Option<f64>,
    warmup: usize,
    excitation: f64,
    continuous_impl: ContinuousImpl,
    controller: ControlLaw,
    offset: bool,
}

impl From<LoopConfigArg> for Config {
    fn from(c: LoopConfigArg) -> Config {
        Config {
            form: c.form,
            ts: c.ts,
            order: c.order,
            nc: c.nc,
            method: c.method,
            rho: c.rho,
            mu: c.mu,
            forgetting: c.forgetting,
            p0: c.p0,
            theta0: c.theta0,
            estimate: c.estimate,
            hg_min: c.hg_min,
            nmp_rho: c.nmp_rho,
            u_max: c.u_max,
            warmup: c.warmup,
            excitation: c.excitation,
            continuous_impl: c.continuous_impl,
            controller: c.controller,
            offset: c.offset,
            p: 1,
            max_cond: Config::DEFAULT_MAX_COND,
        }
    }
}

/// The core configuration of a `LoopConfig` (not yet validated).
pub(super) fn config_from(config: &Bound<'_, PyAny>) -> PyResult<Config> {
    let c: LoopConfigArg = config.extract().map_err(|e| field_error(config.py(), e))?;
    Ok(c.into())
}

/// The discrete plants as the Python layer describes them (dicts of coefficient lists).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ArmaxArg {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
}

#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct StateSpaceArg {
    #[pyo3(item("F"))]
    f: Vec<f64>,
    #[pyo3(item("G"))]
    g: Vec<f64>,
    #[pyo3(item("H"))]
    h: Vec<f64>,
    #[pyo3(item("K"))]
    k: Vec<f64>,
}

#[derive(FromPyObject)]
enum PlantArg {
    Armax(ArmaxArg),
    StateSpace(StateSpaceArg),
}

impl PlantArg {
    fn build(&self) -> Result<PlantSpec, Error> {
        match self {
            PlantArg::Armax(p) => ArmaxPlant::new(&p.a, &p.b, &p.c).map(PlantSpec::Armax),
            PlantArg::StateSpace(p) => StateSpacePlant::new(&p.f, &p.g, &p.h, &p.k).map(PlantSpec::StateSpace),
        }
    }
}

/// The continuous plant of the hybrid simulation (`A` row-major).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ContinuousPlantArg {
    #[pyo3(item("A"))]
    a: Vec<f64>,
    #[pyo3(item("B"))]
    b: Vec<f64>,
    #[pyo3(item("C"))]
    c: Vec<f64>,
}

/// loop_defaults(form=None) -> dict: the core's defaults ([`Config::new`]) for `form`
/// (default: the default formulation), under the names of `lqgltr.LoopConfig`.
#[pyfunction]
#[pyo3(signature = (form=None))]
fn loop_defaults<'py>(py: Python<'py>, form: Option<Formulation>) -> PyResult<Bound<'py, PyDict>> {
    let c = Config::new(form.unwrap_or(Config::DEFAULT_FORM), Config::DEFAULT_TS, Config::DEFAULT_ORDER);
    let d = PyDict::new(py);
    d.set_item("form", c.form.name())?;
    d.set_item("Ts", c.ts)?;
    d.set_item("order", c.order)?;
    d.set_item("nc", c.nc)?;
    d.set_item("method", c.method.name())?;
    d.set_item("rho", c.rho)?;
    d.set_item("mu", c.mu)?;
    d.set_item("forgetting", c.forgetting)?;
    d.set_item("P0", c.p0)?;
    d.set_item("theta0", c.theta0)?;
    d.set_item("estimate", c.estimate)?;
    d.set_item("hg_min", c.hg_min)?;
    d.set_item("nmp_rho", c.nmp_rho)?;
    d.set_item("u_max", c.u_max)?;
    d.set_item("warmup", c.warmup)?;
    d.set_item("excitation", c.excitation)?;
    d.set_item("continuous_impl", c.continuous_impl.name())?;
    d.set_item("controller", c.controller.name())?;
    d.set_item("offset", c.offset)?;
    Ok(d)
}

/// check_config(config) -> None: build the core configuration of a `LoopConfig` and
/// run its one check ([`Config::validate`]); raises the typed error.
#[pyfunction]
fn check_config(config: &Bound<'_, PyAny>) -> PyResult<()> {
    Ok(config_from(config)?.validate()?)
}

pub(super) fn safeguards_dict<'py>(py: Python<'py>, s: &Safeguards) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, count) in s.named() {
        d.set_item(name, count)?;
    }
    Ok(d)
}

/// A set point or load disturbance as Python gives it: a float (the same at every
/// sample) or a float64 array of length `N`.
#[derive(FromPyObject)]
enum SignalArg<'py> {
    Constant(f64),
    Given(PyReadonlyArray1<'py, f64>),
}

/// A signal copied out of numpy (so that the GIL can be released).
enum OwnedSignal {
    Constant(f64),
    Given(Vec<f64>),
}

impl OwnedSignal {
    fn new(s: SignalArg<'_>) -> Self {
        match s {
            SignalArg::Constant(v) => OwnedSignal::Constant(v),
            SignalArg::Given(a) => OwnedSignal::Given(a.as_array().to_vec()),
        }
    }
}

fn signal_view(s: &Option<OwnedSignal>) -> Signal<'_> {
    match s {
        None => Signal::Zero,
        Some(OwnedSignal::Constant(v)) => Signal::Constant(*v),
        Some(OwnedSignal::Given(v)) => Signal::Given(v),
    }
}

/// The set point and the load disturbance of a run, owned.
struct ExoOwned {
    reference: Option<OwnedSignal>,
    load: Option<OwnedSignal>,
}

impl ExoOwned {
    fn new(reference: Option<SignalArg<'_>>, load: Option<SignalArg<'_>>) -> Self {
        ExoOwned { reference: reference.map(OwnedSignal::new), load: load.map(OwnedSignal::new) }
    }

    fn view(&self) -> Exogenous<'_> {
        Exogenous { reference: signal_view(&self.reference), load: signal_view(&self.load) }
    }
}

/// simulate(plant, config, n, sigma, seed, noise, window, trajectories, decimate, r=None, load=None) -> dict
#[pyfunction]
#[pyo3(signature = (plant, config, n, sigma, seed, noise, window, trajectories, decimate, r=None, load=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    plant: PlantArg,
    config: &Bound<'py, PyAny>,
    n: usize,
    sigma: f64,
    seed: u64,
    noise: Option<PyReadonlyArray1<'py, f64>>,
    window: (usize, usize),
    trajectories: bool,
    decimate: usize,
    r: Option<SignalArg<'py>>,
    load: Option<SignalArg<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut p = plant.build()?;
    let cfg = config_from(config)?;
    let rec = RecordSpec { trajectories, decimate };
    let exo = ExoOwned::new(r, load);
    let res = run_detached(py, noise, seed, sigma, |nz, check| {
        adaptive::simulate_with(&mut p, &cfg, n, nz, exo.view(), window, rec, seed, check)
    })?;
    result_dict(py, res, cfg.n_params())
}

/// Run one simulation with the GIL released: the noise given (copied out of numpy
/// first) or seeded, and Ctrl-C polled through `check` (every 65 536 samples).
fn run_detached<F>(py: Python<'_>, noise: Option<PyReadonlyArray1<'_, f64>>, seed: u64, sigma: f64, run: F) -> PyResult<adaptive::SimResult>
where
    F: FnOnce(Noise<'_>, &mut dyn FnMut() -> crate::Result<()>) -> crate::Result<adaptive::SimResult> + Send,
{
    let noise_vec = noise.map(|a| a.as_array().to_vec());
    Ok(py.detach(|| {
        let nz = match &noise_vec {
            Some(v) => Noise::Given(v),
            None => Noise::Seeded { seed, sigma },
        };
        let mut check = || Python::attach(|py| py.check_signals()).map_err(|_| Error::Interrupted);
        run(nz, &mut check)
    })?)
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

/// simulate_hybrid(plant, config, n, sigma, seed, noise, window, trajectories, decimate, substeps) -> dict
#[pyfunction]
#[pyo3(signature = (plant, config, n, sigma, seed, noise, window, trajectories, decimate, substeps))]
#[allow(clippy::too_many_arguments)]
fn simulate_hybrid<'py>(
    py: Python<'py>,
    plant: ContinuousPlantArg,
    config: &Bound<'py, PyAny>,
    n: usize,
    sigma: f64,
    seed: u64,
    noise: Option<PyReadonlyArray1<'py, f64>>,
    window: (usize, usize),
    trajectories: bool,
    decimate: usize,
    substeps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = ContinuousPlant::new(&plant.a, &plant.b, &plant.c)?;
    let cfg = config_from(config)?;
    let rec = RecordSpec { trajectories, decimate };
    let res = run_detached(py, noise, seed, sigma, |nz, check| {
        adaptive::simulate_hybrid(&p, &cfg, substeps, n, nz, window, rec, seed, check)
    })?;
    result_dict(py, res, cfg.n_params())
}

/// The run description of `monte_carlo` and `check_monte_carlo`, a dict: what every
/// seed's run shares ([`montecarlo::Runs`]): `plant`, `config`, `n`, `sigma`, `window`,
/// and the set point `r` and load disturbance `load` (`None`: zero).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct RunsArg<'py> {
    plant: PlantArg,
    config: Bound<'py, PyAny>,
    n: usize,
    sigma: f64,
    window: (usize, usize),
    r: Option<SignalArg<'py>>,
    load: Option<SignalArg<'py>>,
}

impl RunsArg<'_> {
    /// The plant, configuration and signals the [`Runs`] borrow.
    fn build(self) -> PyResult<(PlantSpec, Config, ExoOwned)> {
        Ok((self.plant.build()?, config_from(&self.config)?, ExoOwned::new(self.r, self.load)))
    }
}

/// check_monte_carlo(runs, seeds, threads=None): raise what monte_carlo would raise
/// before it starts, run nothing.
#[pyfunction]
#[pyo3(signature = (runs, seeds, threads=None))]
fn check_monte_carlo(runs: RunsArg<'_>, seeds: Vec<u64>, threads: Option<usize>) -> PyResult<()> {
    let (n, sigma, window) = (runs.n, runs.sigma, runs.window);
    let (p, cfg, exo) = runs.build()?;
    Ok(montecarlo::check(&Runs::new(&p, &cfg, n, sigma, window).with_exogenous(exo.view()), &seeds, threads)?)
}

/// lane_width(config) -> int: the SIMD lanes monte_carlo would run this configuration
/// on (1: the scalar engine), after the `LQGLTR_LANES` override (for tests and benchmarks).
#[pyfunction]
fn lane_width(config: &Bound<'_, PyAny>) -> PyResult<usize> {
    let cfg = config_from(config)?;
    Ok(montecarlo::lane_width(&cfg, crate::lanes::Lanes::from_env()?))
}

/// monte_carlo(runs, seeds, threads=None) -> dict of arrays (`runs`: see [`RunsArg`])
#[pyfunction]
#[pyo3(signature = (runs, seeds, threads=None))]
fn monte_carlo<'py>(py: Python<'py>, runs: RunsArg<'py>, seeds: Vec<u64>, threads: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
    let (n, sigma, window) = (runs.n, runs.sigma, runs.window);
    let (p, cfg, exo) = runs.build()?;
    let runs = Runs::new(&p, &cfg, n, sigma, window).with_exogenous(exo.view());
    let res = detach_cancellable(py, |cancel| montecarlo::monte_carlo(&runs, &seeds, threads, cancel))?;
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

/// Run `work` on a worker thread with the GIL released while this thread, the one
/// Python delivers signals to, polls for Ctrl-C every 50 ms and sets the flag `work`
/// is given (`monte_carlo` and the multivariable Monte Carlo).
pub(super) fn detach_cancellable<T, F>(py: Python<'_>, work: F) -> crate::Result<T>
where
    T: Send,
    F: FnOnce(&AtomicBool) -> crate::Result<T> + Send,
{
    let cancel = AtomicBool::new(false);
    py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            let cancel_ref = &cancel;
            s.spawn(move || {
                let _ = tx.send(work(cancel_ref));
            });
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
    })
}

/// Per-seed safeguard counts: name -> `u64` array in the order of the seeds (same names
/// as [`safeguards_dict`]), for studies that tabulate them per run.
fn seed_safeguards_dict<'py>(py: Python<'py>, res: &[montecarlo::SeedResult]) -> PyResult<Bound<'py, PyDict>> {
    seed_safeguards_of(py, &res.iter().map(|r| r.safeguards).collect::<Vec<_>>())
}

/// [`seed_safeguards_dict`] from the per-seed counts.
pub(super) fn seed_safeguards_of<'py>(py: Python<'py>, res: &[Safeguards]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, (name, _)) in Safeguards::default().named().iter().enumerate() {
        d.set_item(*name, PyArray1::from_vec(py, res.iter().map(|s| s.named()[k].1).collect()))?;
    }
    Ok(d)
}

/// The adaptive controller of `p ≥ 1` channels (see `lqgltr.AdaptiveController`):
/// numbers in and out for one channel, length-`p` arrays otherwise.
#[pyclass(name = "_AdaptiveController", module = "lqgltr._core", subclass)]
struct PyController {
    inner: Controller,
    /// `u[t]` (scratch).
    u: Vec<f64>,
}

#[pymethods]
impl PyController {
    /// The controller of `config` for `p` channels: `theta0` is the initial estimate
    /// (`Θ`, `d × p`, column after column; for one channel `config.theta0` may carry it
    /// instead), `max_cond` bounds `cond(HĜ)` for `p > 1`.
    #[new]
    #[pyo3(signature = (config, seed=0, p=1, theta0=None, max_cond=Config::DEFAULT_MAX_COND))]
    fn new(config: &Bound<'_, PyAny>, seed: u64, p: usize, theta0: Option<Vec<f64>>, max_cond: f64) -> PyResult<Self> {
        let mut cfg = config_from(config)?;
        if theta0.is_some() {
            if cfg.theta0.is_some() {
                return Err(Error::InvalidValue("theta0 is given twice: as config.theta0 and as theta0".into()).into());
            }
            cfg.theta0 = theta0;
        }
        let cfg = Config { p, max_cond, ..cfg };
        Ok(PyController { inner: Controller::new(cfg, seed)?, u: vec![0.0; p] })
    }

    /// One sample: measured `y[t]` in, control `u[t]` out, towards the set point `r`.
    /// One channel: real numbers (anything else gets a typed error, as for
    /// `Estimator.update`); `p` channels: `p` values each (`r` a number for all). `r = 0`
    /// on a controller without the offset term that never had a set point is the
    /// paper's regulator ([`Controller::step`]).
    #[pyo3(signature = (y, r=None), text_signature = "($self, y, r=0.0)")]
    fn step<'py>(&mut self, py: Python<'py>, y: &Bound<'py, PyAny>, r: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
        let c = &mut self.inner;
        let p = c.p();
        let (mut yb, mut rb) = ([0.0; MAX_CHANNELS], [0.0; MAX_CHANNELS]);
        if p == 1 {
            yb[0] = real_arg(y, "y")?;
            if let Some(r) = r {
                rb[0] = real_arg(r, "r")?;
            }
            if !rb[0].is_finite() {
                return Err(Error::NonFinite(format!("r must be finite, got {}", rb[0])).into());
            }
        } else {
            channel_values(y, "y", p, &mut yb)?;
            match r {
                Some(r) if r.extract::<f64>().is_ok() && !r.is_instance_of::<pyo3::types::PyBool>() => {
                    rb[..p].fill(real_arg(r, "r")?);
                }
                Some(r) => channel_values(r, "r", p, &mut rb)?,
                None => {}
            }
            if rb[..p].iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite("r must be finite".into()).into());
            }
        }
        if c.tracking() || rb[..p].iter().any(|v| *v != 0.0) {
            c.step_reference(&yb[..p], &rb[..p], &mut self.u);
        } else {
            c.step(&yb[..p], &mut self.u);
        }
        Ok(if p == 1 {
            pyo3::types::PyFloat::new(py, self.u[0]).into_any()
        } else {
            PyArray1::from_slice(py, &self.u).into_any()
        })
    }

    /// The controller's complete state as a flat float64 array (`state_size` entries):
    /// `set_state` of a controller of the same configuration continues from it bit for bit.
    fn get_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.state())
    }

    /// Continue from a state `get_state` returned (typed errors for anything else).
    fn set_state(&mut self, state: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        Ok(self.inner.set_state(state.as_slice()?)?)
    }

    /// The length of `get_state()`.
    #[getter]
    fn state_size(&self) -> usize {
        self.inner.state_len()
    }

    /// In set-point mode (the offset term, or a nonzero `r` given once).
    #[getter]
    fn tracking(&self) -> bool {
        self.inner.tracking()
    }

    /// The number of channels.
    #[getter]
    fn p(&self) -> usize {
        self.inner.p()
    }

    /// The current estimate (the estimator's parametrisation: `a, b, c`, or `α, β, γ`
    /// of (42), then the offset): `(d,)` for one channel, `Θ` `(d, p)` otherwise.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let c = &self.inner;
        match c.p() {
            1 => PyArray1::from_slice(py, c.theta()).into_any(),
            p => super::mimo::theta_array(py, c.theta(), p).into_any(),
        }
    }

    /// Replace the estimate (flat; `Θ` column after column for `p` channels).
    fn set_theta(&mut self, theta: Vec<f64>) -> PyResult<()> {
        Ok(self.inner.set_theta(&theta)?)
    }

    /// Fault injection for tests: the next sample's redesign sees `theta` (NaN allowed).
    fn _inject_theta(&mut self, theta: Vec<f64>) -> PyResult<()> {
        Ok(self.inner.inject_theta(&theta)?)
    }

    /// `Kc` of the current design (`u = Kc x̂`): `(n,)`, or `(p, n p)`.
    #[getter]
    fn control_gain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = &self.inner;
        let kc = PyArray1::from_vec(py, c.control_gain());
        Ok(if c.p() == 1 { kc.into_any() } else { kc.reshape([c.p(), c.states()])?.into_any() })
    }

    /// The predictor gain `kp` / `kpδ` of the current design, or `Kf` (36) for the
    /// continuous formulation: `(n,)`, or `(n p, p)`.
    #[getter]
    fn filter_gain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = &self.inner;
        let kf = PyArray1::from_vec(py, c.filter_gain());
        Ok(if c.p() == 1 { kf.into_any() } else { kf.reshape([c.states(), c.p()])?.into_any() })
    }

    /// `True` once a design has been accepted.
    #[getter]
    fn has_design(&self) -> bool {
        self.inner.has_design()
    }

    /// How often each safeguard acted (`lqgltr.adaptive`).
    #[getter]
    fn safeguards<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        safeguards_dict(py, &self.inner.safeguards)
    }

    /// The controller's complete state as a versioned blob (`crate::state`).
    fn _getstate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &state::save(&self.inner)?))
    }

    /// Replace the state by a blob of [`Self::_getstate`]; it must come from a controller
    /// of this configuration (typed error otherwise, the controller unchanged).
    fn _setstate(&mut self, blob: &[u8]) -> PyResult<()> {
        Ok(state::restore(&mut self.inner, blob)?)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("LOOP_MAX_ORDER", MAX_ORDER)?;
    m.add("ESTIMATOR_MAX_ORDER", estimate::MAX_ORDER)?;
    m.add("MAX_THREADS", montecarlo::MAX_THREADS)?;
    m.add_function(wrap_pyfunction!(loop_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(check_config, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(check_monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(lane_width, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_hybrid, m)?)?;
    m.add_class::<PyController>()?;
    Ok(())
}
