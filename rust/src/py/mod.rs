//! The only place that knows Python: conversions, exceptions, `#[pymodule]`.
//!
//! Every function validates at the boundary and returns `PyResult`; core
//! errors map to the typed exceptions defined in `lqgltr/errors.py`.

use pyo3::prelude::*;

mod adaptive;
mod convert;
mod riccati;
mod estimate;

pub(crate) use convert::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    riccati::register(m)?;
    estimate::register(m)?;
    adaptive::register(m)?;
    Ok(())
}
