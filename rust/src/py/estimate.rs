//! Bindings for `estimate`: the streaming `Estimator` class, the batch
//! `estimate_batch`, and the shift ↔ delta map of eq. (42) (`poly`). Validation lives in
//! the core (`Estimator::with_prior`, `estimate_record`); this file only extracts.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt};

use super::{to_dmatrix, to_pyarray, Three, TimeBaseArg};
use crate::estimate::{estimate_record, Estimator, Form, Method, Orders, Prior};
use crate::poly::{delta_to_shift, shift_to_delta};
use crate::Error;

/// The initial covariance as Python passes it: a 2-D float64 array or a real scalar
/// (the array is tried first, so that a 1×1 matrix stays a matrix).
#[derive(FromPyObject)]
pub(crate) enum PriorArg<'py> {
    Matrix(PyReadonlyArray2<'py, f64>),
    Scaled(f64),
}

impl PriorArg<'_> {
    /// `f` of the core's [`Prior`]: a scaled prior is passed as its scale (`P0 = v I` is
    /// never formed), a matrix converted once.
    pub(crate) fn with<R>(&self, f: impl FnOnce(Prior<'_>) -> R) -> R {
        match self {
            PriorArg::Scaled(v) => f(Prior::Scaled(*v)),
            PriorArg::Matrix(m) => f(Prior::Matrix(&to_dmatrix(m))),
        }
    }
}

fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

#[allow(clippy::too_many_arguments)]
fn build(
    na: usize,
    nb: usize,
    nc: usize,
    method: Method,
    form: TimeBaseArg,
    ts: Option<f64>,
    forgetting: f64,
    p0: &PriorArg<'_>,
    theta0: Option<&PyReadonlyArray1<'_, f64>>,
    max_trace: Option<f64>,
) -> Result<Estimator, Error> {
    let form = form.estimator_form(ts)?;
    let theta0 = theta0.map(vec1);
    let mut est = p0.with(|prior| Estimator::with_prior(Orders::siso(na, nb, nc), method, form, forgetting, prior, theta0.as_deref()))?;
    if let Some(mt) = max_trace {
        est.set_max_trace(mt)?;
    }
    Ok(est)
}

/// A real scalar argument as `f64`. Fast path: a Python `float` (or a subclass such as
/// `numpy.float64`), a type check and a read. Everything else goes to [`real_arg_slow`].
#[inline(always)]
pub(crate) fn real_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    match obj.cast::<PyFloat>() {
        Ok(f) => Ok(f.value()),
        Err(_) => real_arg_slow(obj, name),
    }
}

/// `int` (not `bool`), any `numbers.Real` (numpy integer and floating scalars) and 0-d
/// arrays of those; `str`, `None`, complex, `bool` and arrays with elements raise
/// `InvalidParameterError` (no silent conversion, no dropped imaginary part).
#[cold]
#[inline(never)]
fn real_arg_slow(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    let py = obj.py();
    let bad = |why: String| PyErr::from(Error::InvalidValue(why));
    let tname = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    let numpy_bool = py
        .import("numpy")
        .and_then(|np| np.getattr("bool_"))
        .and_then(|t| obj.is_instance(&t))
        .unwrap_or(false);
    if obj.is_instance_of::<PyBool>() || numpy_bool {
        return Err(bad(format!("{name} must be a real number, got a bool ({tname})")));
    }
    let is_real = obj.is_instance_of::<PyInt>()
        || py
            .import("numbers")
            .and_then(|m| m.getattr("Real"))
            .and_then(|t| obj.is_instance(&t))
            .unwrap_or(false);
    if is_real {
        return obj
            .extract::<f64>()
            .map_err(|e| bad(format!("{name} cannot be represented as a float64: {e}")));
    }
    // a 0-d numpy array: its single element (a Python scalar; an array inside an object
    // array is refused, so there is no recursion)
    if let Ok(nd) = obj.getattr("ndim").and_then(|v| v.extract::<i64>()) {
        if nd == 0 {
            if let Ok(item) = obj.call_method0("item") {
                if !item.hasattr("ndim").unwrap_or(true) {
                    return real_arg(&item, name);
                }
            }
        }
        let shape = obj.getattr("shape").map(|s| s.to_string()).unwrap_or_default();
        return Err(bad(format!("{name} must be a real scalar, got an array of shape {shape}")));
    }
    let shown: String = obj.repr().map(|r| r.to_string()).unwrap_or_default().chars().take(60).collect();
    Err(bad(format!("{name} must be a real number, got {tname} {shown}")))
}

/// Streaming estimator (see `lqgltr.Estimator` for the documented Python class).
#[pyclass(name = "Estimator", module = "lqgltr._core", subclass)]
pub(crate) struct PyEstimator {
    inner: Estimator,
}

#[pymethods]
impl PyEstimator {
    #[new]
    #[pyo3(signature = (na, nb, nc, method, form, ts, forgetting, p0, theta0, max_trace=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        na: usize,
        nb: usize,
        nc: usize,
        method: Method,
        form: TimeBaseArg,
        ts: Option<f64>,
        forgetting: f64,
        p0: PriorArg<'_>,
        theta0: Option<PyReadonlyArray1<'_, f64>>,
        max_trace: Option<f64>,
    ) -> PyResult<Self> {
        let inner = build(na, nb, nc, method, form, ts, forgetting, &p0, theta0.as_ref(), max_trace)?;
        Ok(PyEstimator { inner })
    }

    /// update(y, u_prev) -> float: one sample; returns the prediction error.
    ///
    /// `y` and `u_prev` must be real numbers (NaN/inf allowed: the sample is dropped and
    /// counted); anything else raises `InvalidParameterError`.
    fn update(&mut self, y: &Bound<'_, PyAny>, u_prev: &Bound<'_, PyAny>) -> PyResult<f64> {
        let y = real_arg(y, "y")?;
        let u_prev = real_arg(u_prev, "u_prev")?;
        Ok(self.inner.update(y, u_prev))
    }

    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.theta())
    }

    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_pyarray(py, &self.inner.p())
    }

    #[getter]
    fn d_factor<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.d_factor())
    }

    fn set_theta(&mut self, theta: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        Ok(self.inner.set_theta(&vec1(&theta))?)
    }

    fn shift_polynomials<'py>(
        &self,
        py: Python<'py>,
    ) -> Three<'py, PyArray1<f64>> {
        let (a, b, c) = self.inner.shift_polynomials();
        (a.into_pyarray(py), b.into_pyarray(py), c.into_pyarray(py))
    }

    #[getter]
    fn n_skipped(&self) -> u64 {
        self.inner.n_skipped()
    }

    // of `n_skipped`: samples with finite data whose update overflowed float64 (documented
    // with the other counters in the Estimator class docstring)
    #[getter]
    fn n_overflowed(&self) -> u64 {
        self.inner.n_overflowed()
    }

    // the largest |y|, |u_prev| an update takes (documented in the Estimator class docstring)
    #[getter]
    fn data_limit(&self) -> f64 {
        self.inner.data_limit()
    }

    #[getter]
    fn n_projected(&self) -> u64 {
        self.inner.n_projected()
    }

    /// The estimator's complete state as a versioned blob (`crate::state`).
    fn _getstate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        Ok(pyo3::types::PyBytes::new(py, &crate::state::save(&self.inner)?))
    }

    /// Replace the state by a blob of [`Self::_getstate`] from an estimator of the same
    /// orders, method and form (typed error otherwise, the estimator unchanged).
    fn _setstate(&mut self, blob: &[u8]) -> PyResult<()> {
        Ok(crate::state::restore(&mut self.inner, blob)?)
    }

    /// `(na, nb, nc, method, form, Ts)`: what rebuilds an estimator of this layout.
    fn _layout(&self) -> (usize, usize, usize, &'static str, &'static str, Option<f64>) {
        let (na, nb, nc) = self.inner.orders();
        let (form, ts) = form_name(self.inner.form());
        (na, nb, nc, self.inner.method().name(), form, ts)
    }

    #[getter]
    fn max_trace(&self) -> f64 {
        self.inner.max_trace()
    }
}

/// An estimator form as the constructors take it: `("shift", None)` or `("delta", Some(Ts))`
/// (the `_layout` of the single-channel and of the multivariable estimator).
pub(crate) fn form_name(form: Form) -> (&'static str, Option<f64>) {
    match form {
        Form::Shift => ("shift", None),
        Form::Delta { ts } => ("delta", Some(ts)),
    }
}

/// Batch estimation: returns the (N, d) estimate history. The loop runs without the
/// GIL and comes back for it every 2²⁰ samples to check for Ctrl-C.
#[pyfunction]
#[pyo3(signature = (y, u, na, nb, nc, method, form, ts, forgetting, p0, theta0, max_trace=None))]
#[allow(clippy::too_many_arguments)]
fn estimate_batch<'py>(
    py: Python<'py>,
    y: PyReadonlyArray1<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    na: usize,
    nb: usize,
    nc: usize,
    method: Method,
    form: TimeBaseArg,
    ts: Option<f64>,
    forgetting: f64,
    p0: PriorArg<'py>,
    theta0: Option<PyReadonlyArray1<'py, f64>>,
    max_trace: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut est = build(na, nb, nc, method, form, ts, forgetting, &p0, theta0.as_ref(), max_trace)?;
    let (yv, uv) = (vec1(&y), vec1(&u));
    let d = est.theta().len();
    let out = py.detach(|| {
        let mut check = || Python::attach(|py| py.check_signals()).map_err(|_| Error::Interrupted);
        estimate_record(&mut est, &yv, &uv, &[0.0], &mut check)
    })?;
    let arr = Array2::from_shape_vec((yv.len(), d), out).map_err(|e| Error::Shape(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

fn vecs<'py>(
    py: Python<'py>,
    t: (Vec<f64>, Vec<f64>, Vec<f64>),
) -> Three<'py, PyArray1<f64>> {
    (t.0.into_pyarray(py), t.1.into_pyarray(py), t.2.into_pyarray(py))
}

#[pyfunction(name = "shift_to_delta")]
fn py_shift_to_delta<'py>(
    py: Python<'py>,
    a: PyReadonlyArray1<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
    ts: f64,
) -> Three<'py, PyArray1<f64>> {
    vecs(py, shift_to_delta(&vec1(&a), &vec1(&b), &vec1(&c), ts))
}

#[pyfunction(name = "delta_to_shift")]
fn py_delta_to_shift<'py>(
    py: Python<'py>,
    alpha: PyReadonlyArray1<'py, f64>,
    beta: PyReadonlyArray1<'py, f64>,
    gamma: PyReadonlyArray1<'py, f64>,
    ts: f64,
) -> Three<'py, PyArray1<f64>> {
    vecs(py, delta_to_shift(&vec1(&alpha), &vec1(&beta), &vec1(&gamma), ts))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEstimator>()?;
    m.add_function(wrap_pyfunction!(estimate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(py_shift_to_delta, m)?)?;
    m.add_function(wrap_pyfunction!(py_delta_to_shift, m)?)?;
    Ok(())
}
