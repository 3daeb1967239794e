//! An estimator run over a recorded data set.

use super::Estimator;
use crate::{Error, Result};

/// Run an estimator over a record (`y`, `u` row-major `N × p`): row `t` of the result
/// (row-major `N × d p`) is `Θ̂` after sample `t`, i.e. `y[t]` regressed on data before
/// `t`, with `u[t-1]` taken as `u_before` for `t = 0` (zeros for a fresh record).
/// `check` is called every 2²⁰ samples and may stop the run by returning an error
/// (Ctrl-C). A sample whose update overflows is an error (`NonFinite`), so that a batch
/// estimate is never silently the initial one.
pub fn estimate_record(
    est: &mut Estimator,
    y: &[f64],
    u: &[f64],
    u_before: &[f64],
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<Vec<f64>> {
    let p = est.channels();
    if y.len() != u.len() || !y.len().is_multiple_of(p) {
        return Err(Error::Shape(if p == 1 {
            format!("y and u must have the same length, got {} and {}", y.len(), u.len())
        } else {
            format!("y and u must both be N×{p} (got {} and {} numbers)", y.len(), u.len())
        }));
    }
    if u_before.len() != p {
        return Err(Error::Shape(format!("u_before must have {p} entries, got {}", u_before.len())));
    }
    if y.iter().chain(u).chain(u_before).any(|x| !x.is_finite()) {
        return Err(Error::NonFinite("y or u contains NaN or infinity".into()));
    }
    let n = y.len() / p;
    let dp = est.theta().len();
    let too_big = || Error::InvalidValue(format!("the estimate history ({n} samples × {dp}) does not fit in memory"));
    let len = n.checked_mul(dp).ok_or_else(too_big)?;
    let mut out = Vec::new();
    out.try_reserve_exact(len).map_err(|_| too_big())?;
    out.resize(len, 0.0);
    let mut up = u_before.to_vec();
    let mut eps = vec![0.0; p];
    let over0 = est.n_overflowed();
    for (t, row) in out.chunks_exact_mut(dp).enumerate() {
        if t & 0xF_FFFF == 0xF_FFFF {
            check()?;
        }
        est.update_channels(&y[t * p..(t + 1) * p], &up, &mut eps);
        up.copy_from_slice(&u[t * p..(t + 1) * p]);
        row.copy_from_slice(est.theta());
    }
    let over = est.n_overflowed() - over0;
    if over > 0 {
        return Err(Error::NonFinite(format!(
            "{over} of {n} samples could not be used: the estimator's update overflows float64 for them \
             (|y| or |u| above about 1e154, or a covariance beyond float64's range); scale the data"
        )));
    }
    Ok(out)
}
