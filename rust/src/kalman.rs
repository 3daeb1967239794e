//! Stationary Kalman gains: predictor (4), filter (8), Riccati (5). The delta form
//! (21)-(22) is a rescaling, `Kfδ = Kf/Ts`, `Kpδ = Kp/Ts` (`docs/conventions.md`),
//! done where it is needed (`lqgltr.kalman_gains(..., Ts=...)`).
//!
//! Model (eqs (1)-(2), `docs/conventions.md`): `x[t+1] = F x[t] + G u[t] + w[t]`, `y[t] = H x[t] + v[t]`,
//! `E wwᵀ = Σw`, `E vvᵀ = Σv`.

use nalgebra::DMatrix;

use crate::riccati;
use crate::{Error, Result};

/// Stationary Kalman gains.
#[derive(Debug, Clone)]
pub struct KalmanGains {
    /// Predictor gain `Kp = F P Hᵀ S⁻¹`, eq. (4).
    pub kp: DMatrix<f64>,
    /// Filter gain `Kf = P Hᵀ S⁻¹`, eq. (8); `Kp = F Kf`.
    pub kf: DMatrix<f64>,
    /// Prediction error covariance `P`, the stabilising solution of (5).
    pub p: DMatrix<f64>,
    /// Innovation covariance `S = H P Hᵀ + Σv`.
    pub s: DMatrix<f64>,
}

/// Stationary Kalman gains from `P`.
fn gains_from_p(f: &DMatrix<f64>, h: &DMatrix<f64>, sv: &DMatrix<f64>, p: DMatrix<f64>) -> Result<KalmanGains> {
    let hp = h * &p;
    let mut s = &hp * h.transpose() + sv; // S = HPHᵀ + Σv
    s = (&s + s.transpose()) * 0.5;
    // Kfᵀ = S⁻¹ H P  (S, P symmetric), eq. (8)
    let chol = nalgebra::Cholesky::new(s.clone())
        .ok_or_else(|| Error::Singular("innovation covariance HPHᵀ + Σv is not positive definite".into()))?;
    let kf = chol.solve(&hp).transpose();
    let kp = f * &kf; // eq. (4): Kp = F P Hᵀ S⁻¹ = F Kf
    Ok(KalmanGains { kp, kf, p, s })
}

fn check(f: &DMatrix<f64>, h: &DMatrix<f64>, sw: &DMatrix<f64>, sv: &DMatrix<f64>) -> Result<()> {
    let n = f.nrows();
    if n == 0 || f.ncols() != n {
        return Err(Error::Shape(format!("F must be square and non-empty, got {}×{}", f.nrows(), f.ncols())));
    }
    if h.ncols() != n || h.nrows() == 0 {
        return Err(Error::Shape(format!("H must be p×{n} with p ≥ 1, got {}×{}", h.nrows(), h.ncols())));
    }
    let p = h.nrows();
    if sw.shape() != (n, n) {
        return Err(Error::Shape(format!("Sw must be {n}×{n}, got {}×{}", sw.nrows(), sw.ncols())));
    }
    if sv.shape() != (p, p) {
        return Err(Error::Shape(format!("Sv must be {p}×{p}, got {}×{}", sv.nrows(), sv.ncols())));
    }
    Ok(())
}

/// Stationary Kalman predictor and filter gains.
///
/// Solves (5) `P = FPFᵀ + Σw − FPHᵀ(HPHᵀ + Σv)⁻¹HPFᵀ` as the dual DARE
/// (`A = Fᵀ`, `B = Hᵀ`, `Q = Σw`, `R = Σv`), then `Kp` by (4) and `Kf` by (8).
/// `Kf` never goes through `F⁻¹`, so singular `F` is fine.
///
/// ```
/// use lqgltr::kalman::kalman_gains;
/// use nalgebra::dmatrix;
///
/// // a random walk seen in noise, Σw = Σv = 1: P² = P + 1 (the golden ratio φ),
/// // Kf = P / (P + 1) = 1/φ and Kp = F Kf
/// let one = dmatrix![1.0];
/// let k = kalman_gains(&one, &one, &one, &one)?;
/// let phi = (1.0 + 5f64.sqrt()) / 2.0;
/// assert!((k.p[(0, 0)] - phi).abs() < 1e-12);
/// assert!((k.kf[(0, 0)] - 1.0 / phi).abs() < 1e-12);
/// assert!((k.kp[(0, 0)] - k.kf[(0, 0)]).abs() < 1e-15);
/// # Ok::<(), lqgltr::Error>(())
/// ```
pub fn kalman_gains(f: &DMatrix<f64>, h: &DMatrix<f64>, sw: &DMatrix<f64>, sv: &DMatrix<f64>) -> Result<KalmanGains> {
    check(f, h, sw, sv)?;
    let sol = riccati::dare(&f.transpose(), &h.transpose(), sw, sv, None)?;
    gains_from_p(f, h, sv, sol.x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::dmatrix;

    #[test]
    fn singular_f() {
        let f = dmatrix![0.5, 1.0; 0.0, 0.0]; // singular
        let h = dmatrix![1.0, 0.0];
        let sw = dmatrix![1.0, 0.2; 0.2, 0.5];
        let sv = dmatrix![0.1];
        let g = kalman_gains(&f, &h, &sw, &sv).unwrap();
        // (5) holds
        let fp = &f * &g.p;
        let r = &fp * f.transpose() + &sw - &fp * h.transpose() * g.s.clone().try_inverse().unwrap() * &h * g.p.clone() * f.transpose() - &g.p;
        assert!(r.norm() < 1e-13 * g.p.norm());
        assert!((&g.kp - &f * &g.kf).norm() < 1e-14);
        let kf = &g.p * h.transpose() * g.s.clone().try_inverse().unwrap();
        assert!((&g.kf - kf).norm() < 1e-13);
    }

    #[test]
    fn bad_shapes_are_refused() {
        let f = dmatrix![0.5, 1.0; 0.0, 0.3];
        let h = dmatrix![1.0, 0.0];
        let i2 = DMatrix::<f64>::identity(2, 2);
        assert!(matches!(kalman_gains(&f, &h, &DMatrix::identity(3, 3), &dmatrix![1.0]), Err(Error::Shape(_))));
        assert!(matches!(kalman_gains(&f, &h, &i2, &i2), Err(Error::Shape(_))));
        assert!(matches!(kalman_gains(&f, &dmatrix![1.0, 0.0, 0.0], &i2, &dmatrix![1.0]), Err(Error::Shape(_))));
        assert!(matches!(kalman_gains(&f, &h, &i2, &dmatrix![f64::NAN]), Err(Error::NonFinite(_))));
    }
}
