//! The only place that knows Python: conversions, exceptions, `#[pymodule]`.
//!
//! Layers (`docs/conventions.md`): the Python wrappers convert array_likes to float64
//! arrays and name the arguments; the core checks what the values mean, once; this
//! layer only extracts (typed structs and enums, `FromPyObject`) and maps the core's
//! [`crate::Error`] to the typed exceptions of `lqgltr.errors` (`From<Error> for PyErr`),
//! so that every binding returns the core's result with `?`.

use pyo3::prelude::*;

mod adaptive;
mod convert;
mod estimate;
mod mimo;
mod riccati;
mod run;
mod sampling;

pub(crate) use convert::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    riccati::register(m)?;
    estimate::register(m)?;
    adaptive::register(m)?;
    mimo::register(m)?;
    run::register(m)?;
    sampling::register(m)?;
    Ok(())
}
