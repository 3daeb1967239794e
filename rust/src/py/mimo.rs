//! Bindings of what is multivariable by nature ([`crate::mimo`]): the matrix-polynomial
//! maps of (42), `Θ` and coefficient matrices as arrays. The Python wrappers (`lqgltr.mimo`) convert
//! and name the arguments; the core checks their meaning.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;

use crate::adaptive::Config;
use crate::mimo::{self, model};
use crate::{Error, Result};

/// `Θ` (column after column) as a `(d, p)` array.
pub(crate) fn theta_array<'py>(py: Python<'py>, theta: &[f64], p: usize) -> Bound<'py, PyArray2<f64>> {
    let d = theta.len() / p;
    Array2::from_shape_fn((d, p), |(k, i)| theta[i * d + k]).into_pyarray(py)
}

/// Coefficient matrices (module storage) as a `(k, p, p)` array.
pub(crate) fn coef_array<'py>(py: Python<'py>, m: &[f64], p: usize) -> Bound<'py, PyArray3<f64>> {
    let k = m.len() / (p * p);
    Array3::from_shape_fn((k, p, p), |(j, r, c)| m[j * p * p + r * p + c]).into_pyarray(py)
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
    m.add_function(wrap_pyfunction!(mimo_shift_to_delta, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_delta_to_shift, m)?)?;
    m.add_function(wrap_pyfunction!(mimo_monic_to_delta, m)?)?;
    Ok(())
}
