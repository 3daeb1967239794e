//! Bindings of the multivariable loop ([`crate::mimo`]): `mimo_simulate`,
//! `mimo_monte_carlo`, `mimo_check`,
//! and the matrix-polynomial maps of (42). The Python wrappers (`lqgltr.mimo`) convert
//! and name the arguments; the core checks their meaning.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::adaptive::{config_from, detach_cancellable, safeguards_dict, seed_safeguards_of};

use crate::adaptive::{Config, RecordSpec};
use crate::mimo::{
    self, model, MimoArmaxPlant, MimoNoise, MimoPlant, MimoPlantSpec,
    MimoStateSpacePlant,
};
use crate::{Error, Result};

/// The multivariable ARMAX plant as the Python layer describes it (coefficient matrices
/// flattened, module storage of [`crate::mimo::model`]).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ArmaxArg {
    p: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
}

#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct StateSpaceArg {
    n: usize,
    p: usize,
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
    fn build(&self) -> Result<MimoPlantSpec> {
        match self {
            PlantArg::Armax(q) => MimoArmaxPlant::new(q.p, &q.a, &q.b, &q.c).map(MimoPlantSpec::Armax),
            PlantArg::StateSpace(q) => MimoStateSpacePlant::new(q.n, q.p, &q.f, &q.g, &q.h, &q.k).map(MimoPlantSpec::StateSpace),
        }
    }
}

/// The core configuration of a `LoopConfig` for `p` channels with the initial `Θ0`
/// (`d × p`, column after column) and `max_cond`.
fn mimo_config(config: &Bound<'_, PyAny>, p: usize, theta0: Option<Vec<f64>>, max_cond: f64) -> PyResult<Config> {
    let base = config_from(config)?;
    if theta0.is_some() && base.theta0.is_some() {
        return Err(Error::InvalidValue("theta0 is given twice: as config.theta0 and as theta0".into()).into());
    }
    let theta0 = theta0.or(base.theta0.clone());
    Ok(Config { p, max_cond, theta0, ..base })
}

fn rows<'py>(py: Python<'py>, v: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = v.len() / cols.max(1);
    PyArray1::from_vec(py, v).reshape([r, cols])
}

/// `Θ` (column after column) as a `(d, p)` array.
pub(crate) fn theta_array<'py>(py: Python<'py>, theta: &[f64], p: usize) -> Bound<'py, PyArray2<f64>> {
    let d = theta.len() / p;
    Array2::from_shape_fn((d, p), |(k, i)| theta[i * d + k]).into_pyarray(py)
}

/// A `(d, p)` array as `Θ` column after column.
fn theta_vec(a: &PyReadonlyArray2<'_, f64>) -> Vec<f64> {
    let v = a.as_array();
    let (d, p) = (v.shape()[0], v.shape()[1]);
    let mut out = vec![0.0; d * p];
    for i in 0..p {
        for k in 0..d {
            out[i * d + k] = v[[k, i]];
        }
    }
    out
}

/// Coefficient matrices (module storage) as a `(k, p, p)` array.
pub(crate) fn coef_array<'py>(py: Python<'py>, m: &[f64], p: usize) -> Bound<'py, PyArray3<f64>> {
    let k = m.len() / (p * p);
    Array3::from_shape_fn((k, p, p), |(j, r, c)| m[j * p * p + r * p + c]).into_pyarray(py)
}

fn stats_dict<'py>(py: Python<'py>, res: mimo::MimoSimResult) -> PyResult<Bound<'py, PyDict>> {
    let p = res.p;
    let out = PyDict::new(py);
    out.set_item("t", PyArray1::from_vec(py, res.t))?;
    out.set_item("y", rows(py, res.y, p)?)?;
    out.set_item("u", rows(py, res.u, p)?)?;
    out.set_item("var", PyArray1::from_vec(py, res.stats.var()))?;
    out.set_item("ms", PyArray1::from_vec(py, res.stats.ms()))?;
    out.set_item("ms_u", PyArray1::from_vec(py, res.stats.ms_u()))?;
    out.set_item("window_mean", PyArray1::from_vec(py, res.stats.window_mean.clone()))?;
    out.set_item("n", res.stats.n)?;
    out.set_item("safeguards", safeguards_dict(py, &res.safeguards)?)?;
    out.set_item("final_theta", theta_array(py, &res.final_theta, p))?;
    out.set_item("control_gain", rows(py, res.control_gain, res.filter_gain.len() / p.max(1))?)?;
    out.set_item("filter_gain", rows(py, res.filter_gain, p)?)?;
    out.set_item("diverged_at", res.diverged_at)?;
    Ok(out)
}

/// A set point or load of the multivariable loop as the Python layer passes it: `p`
/// values (the same at every sample) or an `N × p` array.
#[derive(FromPyObject)]
enum ChannelsArg<'py> {
    Constant(PyReadonlyArray1<'py, f64>),
    Given(PyReadonlyArray2<'py, f64>),
}

/// A [`ChannelsArg`] copied out of Python (the run goes on without the GIL): whether it
/// is per sample, and its values row-major.
struct OwnedChannels {
    given: bool,
    values: Vec<f64>,
}

impl OwnedChannels {
    fn new(a: Option<ChannelsArg<'_>>) -> Option<Self> {
        a.map(|a| match a {
            ChannelsArg::Constant(v) => OwnedChannels { given: false, values: v.as_array().to_vec() },
            ChannelsArg::Given(v) => OwnedChannels { given: true, values: v.as_array().iter().copied().collect() },
        })
    }
}

fn channels_view(o: &Option<OwnedChannels>) -> mimo::Channels<'_> {
    match o {
        None => mimo::Channels::Zero,
        Some(OwnedChannels { given: false, values }) => mimo::Channels::Constant(values),
        Some(OwnedChannels { given: true, values }) => mimo::Channels::Given(values),
    }
}

/// The set point and load of a run.
fn exogenous<'a>(r: &'a Option<OwnedChannels>, load: &'a Option<OwnedChannels>) -> mimo::MimoExogenous<'a> {
    mimo::MimoExogenous { reference: channels_view(r), load: channels_view(load) }
}

/// mimo_check(plant, config, p, theta0, max_cond, n, sigma, window, seeds=None, threads=None, r=None, load=None):
/// raise what a run would raise before it starts; run nothing.
#[pyfunction]
#[pyo3(signature = (plant, config, p, theta0, max_cond, n, sigma, window, seeds=None, threads=None, r=None, load=None))]
#[allow(clippy::too_many_arguments)]
fn mimo_check(
    plant: PlantArg,
    config: &Bound<'_, PyAny>,
    p: usize,
    theta0: Option<PyReadonlyArray2<'_, f64>>,
    max_cond: f64,
    n: usize,
    sigma: Vec<f64>,
    window: (usize, usize),
    seeds: Option<Vec<u64>>,
    threads: Option<usize>,
    r: Option<ChannelsArg<'_>>,
    load: Option<ChannelsArg<'_>>,
) -> PyResult<()> {
    let pl = plant.build()?;
    let cfg = mimo_config(config, p, theta0.as_ref().map(theta_vec), max_cond)?;
    let chol = model::noise_factor(&sigma, pl.p())?;
    let (r, load) = (OwnedChannels::new(r), OwnedChannels::new(load));
    mimo::simulate::check(pl.p(), &cfg, n, &chol, exogenous(&r, &load), window)?;
    if let Some(s) = seeds {
        crate::montecarlo::check_seeds(&s, threads)?;
    }
    Ok(())
}

/// mimo_simulate(plant, config, p, theta0, max_cond, n, sigma, seed, noise, window, trajectories, decimate, r=None, load=None) -> dict
#[pyfunction]
#[pyo3(signature = (plant, config, p, theta0, max_cond, n, sigma, seed, noise, window, trajectories, decimate, r=None, load=None))]
#[allow(clippy::too_many_arguments)]
fn mimo_simulate<'py>(
    py: Python<'py>,
    plant: PlantArg,
    config: &Bound<'py, PyAny>,
    p: usize,
    theta0: Option<PyReadonlyArray2<'py, f64>>,
    max_cond: f64,
    n: usize,
    sigma: Vec<f64>,
    seed: u64,
    noise: Option<PyReadonlyArray2<'py, f64>>,
    window: (usize, usize),
    trajectories: bool,
    decimate: usize,
    r: Option<ChannelsArg<'py>>,
    load: Option<ChannelsArg<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut pl = plant.build()?;
    let (r, load) = (OwnedChannels::new(r), OwnedChannels::new(load));
    let cfg = mimo_config(config, p, theta0.as_ref().map(theta_vec), max_cond)?;
    let chol = model::noise_factor(&sigma, pl.p())?;
    let noise_vec: Option<Vec<f64>> = match &noise {
        None => None,
        Some(a) => {
            let v = a.as_array();
            if v.shape()[1] != pl.p() {
                return Err(Error::Shape(format!("noise must be N × p = N × {}, got {:?}", pl.p(), v.shape())).into());
            }
            Some(v.iter().copied().collect())
        }
    };
    let rec = RecordSpec { trajectories, decimate };
    let res = py.detach(|| {
        let nz = match &noise_vec {
            Some(v) => MimoNoise::Given(v),
            None => MimoNoise::Seeded { seed, chol: &chol },
        };
        let mut check = || Python::attach(|py| py.check_signals()).map_err(|_| Error::Interrupted);
        mimo::simulate(&mut pl, &cfg, n, nz, exogenous(&r, &load), window, rec, seed, &mut check)
    })?;
    let (np, d) = (cfg.n_params(), cfg.d());
    let k = res.theta.len() / np.max(1);
    let arr = Array3::from_shape_fn((k, d, p), |(t, kk, i)| res.theta[t * np + i * d + kk]).into_pyarray(py);
    let out = stats_dict(py, res)?;
    out.set_item("theta", arr)?;
    Ok(out)
}

/// The run description of `mimo_monte_carlo`, a dict: what every seed's run shares
/// ([`mimo::MimoRuns`]): `plant`, `config`, `p`, `theta0`, `max_cond`, `n`, `sigma` (the
/// noise covariance `Σe`, row-major), `window`, and the set point `r` and load `load`
/// (`None`, `p` values or `N × p`).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct MimoRunsArg<'py> {
    plant: PlantArg,
    config: Bound<'py, PyAny>,
    p: usize,
    theta0: Option<PyReadonlyArray2<'py, f64>>,
    max_cond: f64,
    n: usize,
    sigma: Vec<f64>,
    window: (usize, usize),
    r: Option<ChannelsArg<'py>>,
    load: Option<ChannelsArg<'py>>,
}

/// mimo_monte_carlo(runs, seeds, threads=None) -> dict (`runs`: see [`MimoRunsArg`])
#[pyfunction]
#[pyo3(signature = (runs, seeds, threads=None))]
fn mimo_monte_carlo<'py>(py: Python<'py>, runs: MimoRunsArg<'py>, seeds: Vec<u64>, threads: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
    let MimoRunsArg { plant, config, p, theta0, max_cond, n, sigma, window, r, load } = runs;
    let pl = plant.build()?;
    let cfg = mimo_config(&config, p, theta0.as_ref().map(theta_vec), max_cond)?;
    let chol = model::noise_factor(&sigma, pl.p())?;
    let (r, load) = (OwnedChannels::new(r), OwnedChannels::new(load));
    let runs = mimo::MimoRuns { plant: &pl, cfg: &cfg, n_samples: n, chol: &chol, window, exo: exogenous(&r, &load) };
    let res = detach_cancellable(py, |cancel| mimo::monte_carlo(&runs, &seeds, threads, cancel))?;
    let out = PyDict::new(py);
    let pick = |f: fn(&mimo::MimoSeedResult) -> &Vec<f64>| -> Vec<f64> { res.iter().flat_map(|r| f(r).iter().copied()).collect() };
    out.set_item("var", rows(py, pick(|r| &r.var), p)?)?;
    out.set_item("ms", rows(py, pick(|r| &r.ms), p)?)?;
    out.set_item("ms_u", rows(py, pick(|r| &r.ms_u), p)?)?;
    out.set_item("diverged_at", res.iter().map(|r| r.diverged_at.unwrap_or(0)).collect::<Vec<u64>>())?;
    let per: Vec<_> = res.iter().map(|r| r.safeguards).collect();
    let mut total = crate::adaptive::Safeguards::default();
    for s in &per {
        total.add(s);
    }
    out.set_item("safeguards", safeguards_dict(py, &total)?)?;
    out.set_item("seed_safeguards", seed_safeguards_of(py, &per)?)?;
    Ok(out)
}

/// mimo_shift_to_delta(a, b, c, p, ts) -> (alpha, beta, gamma): the estimator's
/// parametrisation (42) entry by entry, each polynomial its own degree (flat, module storage).
#[pyfunction]
fn mimo_shift_to_delta(a: Vec<f64>, b: Vec<f64>, c: Vec<f64>, p: usize, ts: f64) -> PyResult<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    check_map(&[&a, &b, &c], p, ts)?;
    Ok(model::shift_to_delta(&a, &b, &c, p, ts))
}

/// mimo_delta_to_shift(alpha, beta, gamma, p, ts) -> (a, b, c): the inverse.
#[pyfunction]
fn mimo_delta_to_shift(alpha: Vec<f64>, beta: Vec<f64>, gamma: Vec<f64>, p: usize, ts: f64) -> PyResult<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    check_map(&[&alpha, &beta, &gamma], p, ts)?;
    Ok(model::delta_to_shift(&alpha, &beta, &gamma, p, ts))
}

/// mimo_monic_to_delta(m, p, ts, inverse) -> list: `Ts⁻ᵏ M(1 + Ts γ)` of a monic matrix
/// polynomial (the model conversion of `A` and `C`), or its inverse.
#[pyfunction]
fn mimo_monic_to_delta(m: Vec<f64>, p: usize, ts: f64, inverse: bool) -> PyResult<Vec<f64>> {
    check_map(&[&m], p, ts)?;
    Ok(model::shift_to_delta_monic(&m, p, ts, inverse))
}

fn check_map(polys: &[&Vec<f64>], p: usize, ts: f64) -> Result<()> {
    if !ts.is_finite() {
        return Err(Error::NonFinite(format!("Ts must be finite, got {ts}")));
    }
    if !(ts > 0.0) {
        return Err(Error::InvalidValue(format!("Ts must be > 0, got {ts}")));
    }
    if p == 0 || p > mimo::MAX_CHANNELS {
        return Err(Error::InvalidValue(format!("p must be between 1 and {}, got {p}", mimo::MAX_CHANNELS)));
    }
    for m in polys {
        if m.len() % (p * p) != 0 {
            return Err(Error::Shape(format!("coefficients must be whole {p}×{p} matrices")));
        }
        if m.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("coefficients contain NaN or infinity".into()));
        }
    }
    Ok(())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MIMO_MAX_CHANNELS", mimo::MAX_CHANNELS)?;
    m.add("MIMO_DEFAULT_MAX_COND", Config::DEFAULT_MAX_COND)?;
    m.add_function(wrap_pyfunction!(mimo_check, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_shift_to_delta, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_delta_to_shift, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_monic_to_delta, m)?)?;
    Ok(())
}
