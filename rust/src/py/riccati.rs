//! Bindings for `riccati` and `kalman`: conversions only; shapes and meaning are
//! checked in the core (messages name the arguments as Python spells them).

use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use super::{to_dmatrix, to_pyarray};
use crate::{kalman, riccati};

type Arr<'py> = Bound<'py, PyArray2<f64>>;

/// The binding of one Riccati solver of `riccati` (`dare_general` / `care_general`, which
/// take the same arguments): SciPy's argument order, returns (X, relative residual,
/// iterations).
macro_rules! riccati_binding {
    ($name:ident, $solver:path, $doc:literal) => {
        #[doc = $doc]
        #[pyfunction]
        #[pyo3(signature = (a, b, q, r, x0=None, s=None, e=None))]
        #[allow(clippy::too_many_arguments)]
        fn $name<'py>(
            py: Python<'py>,
            a: PyReadonlyArray2<'py, f64>,
            b: PyReadonlyArray2<'py, f64>,
            q: PyReadonlyArray2<'py, f64>,
            r: PyReadonlyArray2<'py, f64>,
            x0: Option<PyReadonlyArray2<'py, f64>>,
            s: Option<PyReadonlyArray2<'py, f64>>,
            e: Option<PyReadonlyArray2<'py, f64>>,
        ) -> PyResult<(Arr<'py>, f64, usize)> {
            let (a, b, q, r) = (to_dmatrix(&a), to_dmatrix(&b), to_dmatrix(&q), to_dmatrix(&r));
            let [x0, s, e] = [x0, s, e].map(|x| x.map(|x| to_dmatrix(&x)));
            let sol = py.detach(|| $solver(&a, &b, &q, &r, s.as_ref(), e.as_ref(), x0.as_ref()))?;
            Ok((to_pyarray(py, &sol.x), sol.residual, sol.iterations))
        }
    };
}

riccati_binding!(dare, riccati::dare_general, "DARE: returns (X, relative residual, iterations).");
riccati_binding!(care, riccati::care_general, "CARE: returns (X, relative residual, iterations).");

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
    let g = py.detach(|| kalman::kalman_gains(&f, &h, &sw, &sv))?;
    Ok((to_pyarray(py, &g.kp), to_pyarray(py, &g.kf), to_pyarray(py, &g.p), to_pyarray(py, &g.s)))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dare, m)?)?;
    m.add_function(wrap_pyfunction!(care, m)?)?;
    m.add_function(wrap_pyfunction!(kalman_gains, m)?)?;
    Ok(())
}
