//! Bindings for `riccati` and `kalman`: thin wrappers, validation in the core.

use numpy::{PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::{to_dmatrix, to_py_err, to_pyarray};
use crate::{kalman, riccati, Error};

type Arr<'py> = Bound<'py, PyArray2<f64>>;

/// Shapes and finiteness, checked here so that the Python wrapper can hand
/// float64 arrays straight through (messages name the Python arguments).
fn check_args(
    a: &PyReadonlyArray2<'_, f64>,
    b: &PyReadonlyArray2<'_, f64>,
    q: &PyReadonlyArray2<'_, f64>,
    r: &PyReadonlyArray2<'_, f64>,
    x0: Option<&PyReadonlyArray2<'_, f64>>,
) -> Result<(), Error> {
    let (sa, sb, sq, sr) = (a.shape(), b.shape(), q.shape(), r.shape());
    let n = sa[0];
    if n == 0 || sa[1] != n {
        return Err(Error::Shape(format!("a must be square and non-empty, got shape ({}, {})", sa[0], sa[1])));
    }
    if sb[0] != n || sb[1] == 0 {
        return Err(Error::Shape(format!("b must have shape ({n}, m) with m >= 1, got ({}, {})", sb[0], sb[1])));
    }
    let m = sb[1];
    if sq != [n, n] {
        return Err(Error::Shape(format!("q must have shape ({n}, {n}), got ({}, {})", sq[0], sq[1])));
    }
    if sr != [m, m] {
        return Err(Error::Shape(format!("r must have shape ({m}, {m}), got ({}, {})", sr[0], sr[1])));
    }
    if let Some(x0) = x0 {
        let s0 = x0.shape();
        if s0 != [n, n] {
            return Err(Error::Shape(format!("x0 must have shape ({n}, {n}), got ({}, {})", s0[0], s0[1])));
        }
    }
    let named = [("a", Some(a)), ("b", Some(b)), ("q", Some(q)), ("r", Some(r)), ("x0", x0)];
    for (name, arr) in named {
        if let Some(arr) = arr {
            if !arr.as_array().iter().all(|v| v.is_finite()) {
                return Err(Error::NonFinite(format!("{name} contains NaN or infinity")));
            }
        }
    }
    Ok(())
}

#[allow(clippy::type_complexity)]
fn solve<'py>(
    py: Python<'py>,
    care: bool,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(Arr<'py>, f64, usize)> {
    check_args(&a, &b, &q, &r, x0.as_ref()).map_err(|e| to_py_err(py, e))?;
    let (a, b, q, r) = (to_dmatrix(&a), to_dmatrix(&b), to_dmatrix(&q), to_dmatrix(&r));
    let x0 = x0.map(|x| to_dmatrix(&x));
    let res = py.detach(|| match (care, &x0) {
        (false, None) => riccati::dare(&a, &b, &q, &r),
        (false, Some(x0)) => riccati::dare_warm(&a, &b, &q, &r, x0),
        (true, None) => riccati::care(&a, &b, &q, &r),
        (true, Some(x0)) => riccati::care_warm(&a, &b, &q, &r, x0),
    });
    let s = res.map_err(|e| to_py_err(py, e))?;
    Ok((to_pyarray(py, &s.x), s.residual, s.iterations))
}

/// DARE: returns (X, relative residual, iterations).
#[pyfunction]
#[pyo3(signature = (a, b, q, r, x0=None))]
fn dare<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(Arr<'py>, f64, usize)> {
    solve(py, false, a, b, q, r, x0)
}

/// CARE: returns (X, relative residual, iterations).
#[pyfunction]
#[pyo3(signature = (a, b, q, r, x0=None))]
fn care<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(Arr<'py>, f64, usize)> {
    solve(py, true, a, b, q, r, x0)
}

/// Kalman gains: returns (Kp, Kf, P, S).
#[pyfunction]
fn kalman_gains<'py>(
    py: Python<'py>,
    f: PyReadonlyArray2<'py, f64>,
    h: PyReadonlyArray2<'py, f64>,
    sw: PyReadonlyArray2<'py, f64>,
    sv: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>, Arr<'py>)> {
    let (f, h, sw, sv) = (to_dmatrix(&f), to_dmatrix(&h), to_dmatrix(&sw), to_dmatrix(&sv));
    let g = py.detach(|| kalman::kalman_gains(&f, &h, &sw, &sv)).map_err(|e| to_py_err(py, e))?;
    Ok((to_pyarray(py, &g.kp), to_pyarray(py, &g.kf), to_pyarray(py, &g.p), to_pyarray(py, &g.s)))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dare, m)?)?;
    m.add_function(wrap_pyfunction!(care, m)?)?;
    m.add_function(wrap_pyfunction!(kalman_gains, m)?)?;
    Ok(())
}
