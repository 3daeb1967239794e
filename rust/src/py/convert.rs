//! numpy ↔ nalgebra conversions, the error mapping, and the extraction of the core's
//! enums from Python values.

use nalgebra::DMatrix;
use numpy::{PyArray2, PyReadonlyArray2, PyUntypedArrayMethods, ToPyArray};
use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::adaptive::{ContinuousImpl, ControlLaw, Formulation};
use crate::estimate::{Form, Method};
use crate::Error;

/// Three arrays returned together: the polynomials `(a, b, c)` of a model, or the
/// coefficient matrices `(A, B, C)` of a p × p one.
pub(crate) type Three<'py, A> = (Bound<'py, A>, Bound<'py, A>, Bound<'py, A>);

/// The exception classes of `lqgltr/errors.py`.
pub(crate) mod exc {
    pyo3::import_exception!(lqgltr.errors, LqgltrError);
    pyo3::import_exception!(lqgltr.errors, ShapeError);
    pyo3::import_exception!(lqgltr.errors, NonFiniteError);
    pyo3::import_exception!(lqgltr.errors, InvalidParameterError);
    pyo3::import_exception!(lqgltr.errors, NoStabilizingSolutionError);
    pyo3::import_exception!(lqgltr.errors, ConvergenceError);
    pyo3::import_exception!(lqgltr.errors, SingularMatrixError);
}

/// Each core error as its typed Python exception; `Interrupted` as `KeyboardInterrupt`.
impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Shape(m) => exc::ShapeError::new_err(m),
            Error::NonFinite(m) => exc::NonFiniteError::new_err(m),
            Error::InvalidValue(m) => exc::InvalidParameterError::new_err(m),
            Error::NoStabilizingSolution(_, m) => exc::NoStabilizingSolutionError::new_err(m),
            Error::NotConverged(m) => exc::ConvergenceError::new_err(m),
            Error::Singular(m) => exc::SingularMatrixError::new_err(m),
            Error::Interrupted => PyKeyboardInterrupt::new_err("interrupted"),
        }
    }
}

/// `#[derive(FromPyObject)]` reports a field that does not extract as a `TypeError`
/// ("failed to extract field …") caused by the field's own error; when that error is
/// one of the package's typed exceptions it is the one to raise.
pub(crate) fn field_error(py: Python<'_>, e: PyErr) -> PyErr {
    if e.is_instance_of::<PyTypeError>(py) {
        if let Some(cause) = e.cause(py) {
            if cause.is_instance_of::<exc::LqgltrError>(py) {
                return cause;
            }
        }
    }
    e
}

/// A short description of a Python value for error messages.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    let tname = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    let shown: String = obj.repr().map(|r| r.to_string()).unwrap_or_default().chars().take(60).collect();
    format!("{tname} {shown}")
}

/// `obj` as a `str`, or an `InvalidParameterError` naming the argument.
fn name_of(obj: &Bound<'_, PyAny>, arg: &str, expected: &str) -> PyResult<String> {
    match obj.cast::<PyString>() {
        Ok(s) => Ok(s.to_cow()?.into_owned()), // to_cow: also under the stable ABI of Python 3.9
        Err(_) => Err(Error::InvalidValue(format!("{arg} must be {expected}, got {}", describe(obj))).into()),
    }
}

/// A time base: a name (`"shift"`, …) or an object with `.kind` and `.Ts`
/// (`lqgltr.TimeBase`).
pub(crate) struct TimeBaseArg {
    pub(crate) kind: String,
    pub(crate) ts: Option<f64>,
}

impl<'a, 'py> FromPyObject<'a, 'py> for TimeBaseArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = &*obj;
        if obj.is_instance_of::<PyString>() {
            return Ok(TimeBaseArg { kind: name_of(obj, "form", "a string")?, ts: None });
        }
        match obj.getattr("kind") {
            Ok(kind) => {
                let kind = name_of(&kind, "form.kind", "a string")?;
                let ts = match obj.getattr("Ts") {
                    Ok(v) => v.extract::<Option<f64>>()?,
                    Err(_) => None,
                };
                Ok(TimeBaseArg { kind, ts })
            }
            Err(_) => Err(Error::InvalidValue(format!(
                "form must be a string or an lqgltr.TimeBase, got {}",
                describe(obj)
            ))
            .into()),
        }
    }
}

impl TimeBaseArg {
    /// The estimator's form: the time base's kind with its `Ts`, or `ts`; both given must
    /// agree.
    pub(crate) fn estimator_form(&self, ts: Option<f64>) -> Result<Form, Error> {
        let ts = match (self.ts, ts) {
            (Some(a), Some(b)) if a != b => {
                return Err(Error::InvalidValue(format!("Ts = {b} contradicts the time base's Ts = {a}")));
            }
            (a, b) => a.or(b),
        };
        Form::from_kind(&self.kind, ts)
    }
}

/// `"shift"`, `"delta"`, `"continuous"`, or a `TimeBase` of that kind.
impl<'a, 'py> FromPyObject<'a, 'py> for Formulation {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let tb: TimeBaseArg = obj.extract()?;
        Ok(Formulation::parse(&tb.kind)?)
    }
}

/// `"rls"`, `"rplr"` or `"rpem"`.
impl<'a, 'py> FromPyObject<'a, 'py> for Method {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let name = name_of(&obj, "method", "one of 'rls', 'rplr', 'rpem'")?;
        Ok(Method::parse(&name)?)
    }
}

/// `"zoh-direct"`, `"zoh"` or `"hybrid"`.
impl<'a, 'py> FromPyObject<'a, 'py> for ContinuousImpl {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let name = name_of(&obj, "continuous_impl", "one of 'zoh-direct', 'zoh', 'hybrid'")?;
        Ok(ContinuousImpl::parse(&name)?)
    }
}

/// `"filter"` or `"predictor"`.
impl<'a, 'py> FromPyObject<'a, 'py> for ControlLaw {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let name = name_of(&obj, "controller", "'filter' or 'predictor'")?;
        Ok(ControlLaw::parse(&name)?)
    }
}

/// Copy a 2-D float64 numpy array (row-major) into a column-major `DMatrix`.
pub(crate) fn to_dmatrix(a: &PyReadonlyArray2<'_, f64>) -> DMatrix<f64> {
    let shape = a.shape();
    let view = a.as_array();
    DMatrix::from_fn(shape[0], shape[1], |i, j| view[[i, j]])
}

/// Hand a `DMatrix` back to Python as a new 2-D numpy array.
pub(crate) fn to_pyarray<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    let arr = numpy::ndarray::Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]);
    arr.to_pyarray(py)
}
