//! Bindings of the adaptive controller: the `LoopConfig` conversion, the core's
//! defaults and checks, `AdaptiveController` (the runs: [`super::run`]).

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use super::estimate::{channel_values, real_arg};
use super::field_error;
use crate::adaptive::{Config, ContinuousImpl, ControlLaw, Controller, EventKind, Formulation, Safeguards, MAX_ORDER};
use crate::estimate::{self, Method};
use crate::mimo::MAX_CHANNELS;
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
    delay: Option<usize>,
    method: Method,
    rho: f64,
    mu: f64,
    forgetting: f64,
    variable_forgetting: f64,
    directional_forgetting: bool,
    covariance_reset: f64,
    max_trace: Option<f64>,
    #[pyo3(attribute("P0"))]
    p0: f64,
    theta0: Option<Vec<f64>>,
    estimate: bool,
    hg_min: f64,
    nmp_rho: f64,
    ringing_limit: f64,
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
            delay: c.delay.unwrap_or(0),
            method: c.method,
            rho: c.rho,
            mu: c.mu,
            forgetting: c.forgetting,
            variable_forgetting: c.variable_forgetting,
            directional_forgetting: c.directional_forgetting,
            covariance_reset: c.covariance_reset,
            max_trace: c.max_trace,
            p0: c.p0,
            theta0: c.theta0,
            estimate: c.estimate,
            hg_min: c.hg_min,
            nmp_rho: c.nmp_rho,
            ringing_limit: c.ringing_limit,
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

/// The core configuration of a `LoopConfig` for `p` channels: the initial estimate
/// `theta0` (`Θ` column after column) given as its own argument or in the config, not
/// both, and the bound `max_cond` (not yet validated).
pub(super) fn config_for(config: &Bound<'_, PyAny>, p: usize, theta0: Option<Vec<f64>>, max_cond: f64) -> PyResult<Config> {
    let mut cfg = config_from(config)?;
    if theta0.is_some() {
        if cfg.theta0.is_some() {
            return Err(Error::InvalidValue("theta0 is given twice: as config.theta0 and as theta0".into()).into());
        }
        cfg.theta0 = theta0;
    }
    Ok(Config { p, max_cond, ..cfg })
}

/// The core configuration of a `LoopConfig` (not yet validated).
pub(super) fn config_from(config: &Bound<'_, PyAny>) -> PyResult<Config> {
    let c: LoopConfigArg = config.extract().map_err(|e| field_error(config.py(), e))?;
    Ok(c.into())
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
    d.set_item("delay", None::<usize>)?; // the plant's
    d.set_item("method", c.method.name())?;
    d.set_item("rho", c.rho)?;
    d.set_item("mu", c.mu)?;
    d.set_item("forgetting", c.forgetting)?;
    d.set_item("variable_forgetting", c.variable_forgetting)?;
    d.set_item("directional_forgetting", c.directional_forgetting)?;
    d.set_item("covariance_reset", c.covariance_reset)?;
    d.set_item("max_trace", c.max_trace)?;
    d.set_item("P0", c.p0)?;
    d.set_item("theta0", c.theta0)?;
    d.set_item("estimate", c.estimate)?;
    d.set_item("hg_min", c.hg_min)?;
    d.set_item("nmp_rho", c.nmp_rho)?;
    d.set_item("ringing_limit", c.ringing_limit)?;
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

/// The adaptive controller of `p ≥ 1` channels (see `lqgltr.AdaptiveController`):
/// numbers in and out for one channel, length-`p` arrays otherwise.
#[pyclass(name = "_AdaptiveController", module = "lqgltr._core", subclass)]
struct PyController {
    inner: Controller,
    /// `u[t]` (scratch).
    u: Vec<f64>,
    /// What the `lqgltr` logger has been told of the events.
    log: EventWarnings,
}

/// `v` with four significant digits, for a log line.
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-3..1e5).contains(&v.abs()) {
        let digits = if v == 0.0 || !v.is_finite() { 0 } else { (3 - v.abs().log10().floor() as i32).max(0) as usize };
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// Samples between two warnings of one kind from a controller's `step`.
const WARN_EVERY: u64 = 1000;

/// The rate limit of the `lqgltr` logger's warnings from `step`: a safeguard that
/// fires after the warm-up is reported at once, then at most once per
/// [`WARN_EVERY`] samples per kind, with the number of firings in between.
#[derive(Default)]
struct EventWarnings {
    /// [`EventLog::pushed`] when the log was last read.
    seen: u64,
    /// The sample of each kind's last warning (0: none yet).
    warned_at: [u64; EventKind::ALL.len()],
    /// Firings of each kind since its last warning.
    since: [u64; EventKind::ALL.len()],
}

impl EventWarnings {
    /// Warn of the events `ctl` logged since the last call (at most the ring's).
    #[cold]
    #[inline(never)]
    fn report(&mut self, py: Python<'_>, ctl: &Controller) -> PyResult<()> {
        let log = ctl.events();
        let fresh = log.pushed().saturating_sub(self.seen) as usize;
        self.seen = log.pushed();
        let warmup = ctl.config().warmup as u64;
        let events = log.events();
        let skip = events.len().saturating_sub(fresh);
        let mut lines = Vec::new();
        for e in events.skip(skip).filter(|e| e.t > warmup) {
            let k = e.kind as usize;
            self.since[k] += 1;
            if self.warned_at[k] == 0 || e.t >= self.warned_at[k] + WARN_EVERY {
                let n = self.since[k];
                let more = if n > 1 { format!("; {} more since its last warning", n - 1) } else { String::new() };
                lines.push(format!("safeguard {} fired after the warm-up at t = {} (value {}){more}", e.kind.name(), e.t, short(e.value)));
                self.warned_at[k] = e.t;
                self.since[k] = 0;
            }
        }
        if !lines.is_empty() {
            let logger = py.import("logging")?.call_method1("getLogger", ("lqgltr",))?;
            for line in lines {
                logger.call_method1("warning", (line,))?;
            }
        }
        Ok(())
    }

    /// After a restored state: read the log from where it is now, and forget the
    /// warnings of the samples the restore went back before (a state taken later, as
    /// python-control's wrapper restores before every step, keeps the rate limit).
    fn restored(&mut self, ctl: &Controller) {
        self.seen = ctl.events().pushed();
        let t = ctl.samples();
        for (at, since) in self.warned_at.iter_mut().zip(self.since.iter_mut()) {
            if t < *at {
                (*at, *since) = (0, 0);
            }
        }
    }
}

#[pymethods]
impl PyController {
    /// The controller of `config` for `p` channels: `theta0` is the initial estimate
    /// (`Θ`, `d × p`, column after column; for one channel `config.theta0` may carry it
    /// instead), `max_cond` bounds `cond(HĜ)` for `p > 1`.
    #[new]
    #[pyo3(signature = (config, seed=0, p=1, theta0=None, max_cond=Config::DEFAULT_MAX_COND))]
    fn new(config: &Bound<'_, PyAny>, seed: u64, p: usize, theta0: Option<Vec<f64>>, max_cond: f64) -> PyResult<Self> {
        let cfg = config_for(config, p, theta0, max_cond)?;
        Ok(PyController { inner: Controller::new(cfg, seed)?, u: vec![0.0; p], log: EventWarnings::default() })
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
        if c.events().pushed() != self.log.seen {
            self.log.report(py, c)?;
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
        self.inner.set_state(state.as_slice()?)?;
        self.log.restored(&self.inner);
        Ok(())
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

    /// The last safeguard events (`t`, `kind`, `value` columns; `lqgltr.adaptive`).
    #[getter]
    fn _recent_events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        super::run::events_dict(py, self.inner.events().events())
    }

    /// The frozen loop of the current design in shift units (`F`, `G`, `A`, `B`, `C`,
    /// `D`, row-major 2-D arrays), or `None` without a design.
    fn _frozen_loop<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(fl) = self.inner.frozen_loop() else { return Ok(None) };
        let (n, p) = (fl.n, fl.p);
        let out = PyDict::new(py);
        let continuous = !fl.fc.is_empty();
        for (name, v, r, c) in [("F", fl.f, n, n), ("G", fl.g, n, p), ("A", fl.a, n, n), ("B", fl.b, n, p), ("C", fl.c, p, n), ("D", fl.d, p, p), ("Kp", fl.kp, n, p)] {
            out.set_item(name, PyArray1::from_vec(py, v).reshape([r, c])?)?;
        }
        if continuous {
            for (name, v, r, c) in [("Fc", fl.fc, n, n), ("Gc", fl.gc, n, p), ("Kc", fl.kc, p, n), ("Kf", fl.kf, n, p)] {
                out.set_item(name, PyArray1::from_vec(py, v).reshape([r, c])?)?;
            }
            out.set_item("fallback", fl.fallback)?;
        }
        Ok(Some(out))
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
    // the one list of names the Python side counts and plots by
    let safeguards: Vec<&str> = Safeguards::default().named().iter().map(|(name, _)| *name).collect();
    m.add("SAFEGUARDS", pyo3::types::PyTuple::new(m.py(), safeguards)?)?;
    let kinds: Vec<&str> = EventKind::ALL.iter().map(|k| k.name()).collect();
    m.add("EVENT_KINDS", pyo3::types::PyTuple::new(m.py(), kinds)?)?;
    m.add_function(wrap_pyfunction!(loop_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(check_config, m)?)?;
    m.add_class::<PyController>()?;
    Ok(())
}
