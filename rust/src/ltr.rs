//! Controller gains of the LTR designs (paper sections 3-5), in the package's
//! sign convention `u = Kc x̂` (the minus sign lives inside `Kc`, SPEC §2).

use nalgebra::DMatrix;

use crate::{Error, Result};

fn check(name: &str, m: &DMatrix<f64>) -> Result<()> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite(format!("{name} contains NaN or infinity")))
    }
}

/// Cheap-control LTR gain, eq. (12): `Kc = -(HG)⁻¹ H F` for a square system.
///
/// Errors: `Shape` for non-conforming or non-square `HG`, `Singular` when
/// `HG` is (numerically) singular (reciprocal condition below 1e-14).
pub fn cheap_control_gain(f: &DMatrix<f64>, g: &DMatrix<f64>, h: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = f.nrows();
    if f.ncols() != n || g.nrows() != n || h.ncols() != n {
        return Err(Error::Shape(format!(
            "cheap-control gain needs F n×n, G n×m, H p×n (got F {}×{}, G {}×{}, H {}×{})",
            f.nrows(),
            f.ncols(),
            g.nrows(),
            g.ncols(),
            h.nrows(),
            h.ncols()
        )));
    }
    if h.nrows() != g.ncols() {
        return Err(Error::Shape(format!(
            "eq. (12) needs a square system: H has {} outputs but G has {} inputs",
            h.nrows(),
            g.ncols()
        )));
    }
    check("F", f)?;
    check("G", g)?;
    check("H", h)?;
    let hg = h * g;
    let svd = hg.clone().svd(false, false);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if !(smax > 0.0) || smin / smax < 1e-14 {
        return Err(Error::Singular(format!(
            "det(HG) = 0: HG is singular (smallest singular value {smin:.3e}, largest {smax:.3e}), \
             so the cheap-control gain (12) does not exist"
        )));
    }
    let hf = h * f;
    let lu = hg.lu();
    let x = lu
        .solve(&hf)
        .ok_or_else(|| Error::Singular("det(HG) = 0: HG is singular".into()))?;
    Ok(-x) // eq. (12)
}

/// Delta-form cheap-control gain, eq. (24):
/// `Kc = -(1/Ts) (H Gδ)⁻¹ H (I + Ts Fδ)` — algebraically eq. (12) (SPEC §2).
pub fn cheap_control_gain_delta(
    f_delta: &DMatrix<f64>,
    g_delta: &DMatrix<f64>,
    h: &DMatrix<f64>,
    ts: f64,
) -> Result<DMatrix<f64>> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(Error::InvalidValue(format!("sampling period Ts must be positive and finite, got {ts}")));
    }
    let n = f_delta.nrows();
    if f_delta.ncols() != n {
        return Err(Error::Shape(format!("F_delta must be square, got {}×{}", n, f_delta.ncols())));
    }
    // eq. (24) with the (1/Ts) and Ts Gδ factors combined: -(H Gδ Ts)⁻¹ H (I + Ts Fδ)
    let f = DMatrix::identity(n, n) + f_delta * ts;
    cheap_control_gain(&f, &(g_delta * ts), h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cheap_gain_places_hf_plus_hg_kc_at_zero() {
        // eq. (12) makes H(F + G Kc) = 0: the predicted output is cancelled
        let f = DMatrix::from_row_slice(3, 3, &[0.5, 1.0, 0.0, -0.2, 0.0, 1.0, 0.1, 0.0, 0.0]);
        let g = DMatrix::from_row_slice(3, 1, &[0.3, -0.1, 0.05]);
        let h = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        let kc = cheap_control_gain(&f, &g, &h).unwrap();
        let r = &h * (&f + &g * &kc);
        assert!(r.norm() < 1e-14, "{r}");
        let ts = 0.1;
        let fd = (&f - DMatrix::identity(3, 3)) / ts;
        let kd = cheap_control_gain_delta(&fd, &(&g / ts), &h, ts).unwrap();
        assert!((&kd - &kc).norm() < 1e-12 * kc.norm());
    }

    #[test]
    fn singular_hg_and_bad_input() {
        let f = DMatrix::identity(2, 2);
        let g = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let h = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        assert!(matches!(cheap_control_gain(&f, &g, &h), Err(Error::Singular(_))));
        let g2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        assert!(matches!(cheap_control_gain(&f, &g2, &h), Err(Error::Shape(_))));
        assert!(matches!(cheap_control_gain_delta(&f, &g, &h, 0.0), Err(Error::InvalidValue(_))));
    }
}
