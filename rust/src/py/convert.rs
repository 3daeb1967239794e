//! numpy ↔ nalgebra conversions and error mapping.

use nalgebra::DMatrix;
use numpy::{PyArray2, PyReadonlyArray2, PyUntypedArrayMethods, ToPyArray};
use pyo3::prelude::*;

use crate::Error;

/// Raise the typed Python exception (from `lqgltr.errors`) for a core error.
pub(crate) fn to_py_err(py: Python<'_>, e: Error) -> PyErr {
    let (cls, msg) = match &e {
        Error::Shape(m) => ("ShapeError", m.clone()),
        Error::NonFinite(m) => ("NonFiniteError", m.clone()),
        Error::InvalidValue(m) => ("InvalidParameterError", m.clone()),
        Error::NoStabilizingSolution(m) => ("NoStabilizingSolutionError", m.clone()),
        Error::NotConverged(m) => ("ConvergenceError", m.clone()),
        Error::Singular(m) => ("SingularMatrixError", m.clone()),
        Error::Interrupted => return pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"),
    };
    match py.import("lqgltr.errors").and_then(|m| m.getattr(cls)) {
        Ok(t) => PyErr::from_type(t.cast_into().expect("exception class"), msg),
        Err(err) => err,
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
