//! Bindings for `sampling`: numpy arrays in and out, in row-major order; the core
//! checks the values.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::{sampling, Error};

type Arr2<'py> = Bound<'py, PyArray2<f64>>;

fn flat(a: &PyReadonlyArray2<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect() // logical (row-major) order whatever the layout
}

fn arr2<'py>(py: Python<'py>, v: Vec<f64>, r: usize, c: usize) -> PyResult<Arr2<'py>> {
    Ok(Array2::from_shape_vec((r, c), v).map_err(|e| Error::Shape(e.to_string()))?.into_pyarray(py))
}

fn square(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<usize> {
    let s = a.shape();
    if s[0] != s[1] {
        return Err(Error::Shape(format!("{name} must be square, got {}x{}", s[0], s[1])).into());
    }
    Ok(s[0])
}

/// zoh(A, B, Ts) -> (F, G): the zero-order hold of `ẋ = Ax + Bu` (fixed order of operations).
#[pyfunction]
fn zoh<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    ts: f64,
) -> PyResult<(Arr2<'py>, Arr2<'py>)> {
    let n = square("A", &a)?;
    let m = b.shape()[1];
    if b.shape()[0] != n {
        return Err(Error::Shape(format!("B must have {n} rows, got {}", b.shape()[0])).into());
    }
    let (f, g) = sampling::zoh(&flat(&a), &flat(&b), n, m, ts)?;
    Ok((arr2(py, f, n, n)?, arr2(py, g, n, m)?))
}

/// charpoly(M) -> (n+1,): `det(zI - M)`, descending, monic.
#[pyfunction]
fn charpoly<'py>(py: Python<'py>, m: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let n = square("M", &m)?;
    Ok(sampling::charpoly(&flat(&m), n).into_pyarray(py))
}

/// markov_numerators(F, G, H, Acoef (K p, p)) -> (K p, m): `B_k = Σ_{i<k} A_i H F^(k-i-1) G`.
#[pyfunction]
fn markov_numerators<'py>(
    py: Python<'py>,
    f: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    h: PyReadonlyArray2<'py, f64>,
    acoef: PyReadonlyArray2<'py, f64>,
) -> PyResult<Arr2<'py>> {
    let n = square("F", &f)?;
    let (m, p) = (g.shape()[1], h.shape()[0]);
    let ok = g.shape()[0] == n && h.shape()[1] == n && acoef.shape()[1] == p && p > 0 && acoef.shape()[0] % p == 0;
    if !ok {
        return Err(Error::Shape(format!(
            "markov_numerators: F {n}x{n}, G {:?}, H {:?} and the coefficient blocks {:?} do not fit",
            g.shape(),
            h.shape(),
            acoef.shape()
        ))
        .into());
    }
    let k = acoef.shape()[0] / p;
    let out = sampling::markov_numerators(&flat(&f), &flat(&g), &flat(&h), &flat(&acoef), n, m, p);
    arr2(py, out, k * p, m)
}

/// observability_fraction(F, H) -> (A blocks (ν p, p), cond₁(O_ν)) or None when O_ν is singular.
#[pyfunction]
fn observability_fraction<'py>(
    py: Python<'py>,
    f: PyReadonlyArray2<'py, f64>,
    h: PyReadonlyArray2<'py, f64>,
) -> PyResult<Option<(Arr2<'py>, f64)>> {
    let n = square("F", &f)?;
    let p = h.shape()[0];
    if h.shape()[1] != n {
        return Err(Error::Shape(format!("H must have {n} columns, got {}", h.shape()[1])).into());
    }
    match sampling::observability_fraction(&flat(&f), &flat(&h), n, p) {
        Some((c, cond)) => Ok(Some((arr2(py, c, n, p)?, cond))),
        None => Ok(None),
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(zoh, m)?)?;
    m.add_function(wrap_pyfunction!(charpoly, m)?)?;
    m.add_function(wrap_pyfunction!(markov_numerators, m)?)?;
    m.add_function(wrap_pyfunction!(observability_fraction, m)?)?;
    Ok(())
}
