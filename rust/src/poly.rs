//! Polynomial tests used by the safeguards: is every root in the stability
//! region? Both tests need no root finding.

/// `true` when every root of `p[0] zⁿ + p[1] zⁿ⁻¹ + … + p[n]` lies strictly inside
/// the unit circle (Schur–Cohn recursion with reflection coefficients).
/// A leading coefficient of zero, or non-finite input, gives `false`.
pub fn schur_stable(p: &[f64]) -> bool {
    if p.iter().any(|v| !v.is_finite()) || p.is_empty() || p[0] == 0.0 {
        return false;
    }
    let mut q: Vec<f64> = p.to_vec();
    while q.len() > 1 {
        let n = q.len() - 1;
        let k = q[n] / q[0];
        if !(k.abs() < 1.0) {
            return false;
        }
        // q(z) - k q*(z): the constant term cancels, degree drops by one
        let next: Vec<f64> = (0..n).map(|i| q[i] - k * q[n - i]).collect();
        q = next;
    }
    true
}

/// `true` when every root of `p[0] sⁿ + … + p[n]` has a strictly negative real
/// part (Routh array; a zero in the first column counts as not stable).
pub fn hurwitz_stable(p: &[f64]) -> bool {
    if p.iter().any(|v| !v.is_finite()) || p.is_empty() || p[0] == 0.0 {
        return false;
    }
    let n = p.len() - 1;
    if n == 0 {
        return true;
    }
    let sign = p[0].signum();
    let mut r0: Vec<f64> = p.iter().step_by(2).map(|v| v * sign).collect();
    let mut r1: Vec<f64> = p.iter().skip(1).step_by(2).map(|v| v * sign).collect();
    for _ in 0..n {
        if !(r1.first().copied().unwrap_or(0.0) > 0.0) || !(r0[0] > 0.0) {
            return false;
        }
        let next: Vec<f64> = (0..r0.len().saturating_sub(1))
            .map(|j| {
                let b = r1.get(j + 1).copied().unwrap_or(0.0);
                r0[j + 1] - r0[0] * b / r1[0]
            })
            .collect();
        r0 = std::mem::replace(&mut r1, next);
        if r1.is_empty() {
            // reached the last row (constant term): it was checked positive above
            return r0[0] > 0.0;
        }
    }
    true
}

/// Binomial coefficient as f64 (small arguments).
pub fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let mut r = 1.0;
    for i in 0..k {
        r = r * (n - i) as f64 / (i + 1) as f64;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_roots(roots: &[f64]) -> Vec<f64> {
        let mut p = vec![1.0];
        for r in roots {
            let mut q = vec![0.0; p.len() + 1];
            for (i, c) in p.iter().enumerate() {
                q[i] += c;
                q[i + 1] -= c * r;
            }
            p = q;
        }
        p
    }

    #[test]
    fn schur_on_known_roots() {
        assert!(schur_stable(&from_roots(&[0.5, -0.9, 0.99])));
        assert!(!schur_stable(&from_roots(&[0.5, -1.01])));
        assert!(!schur_stable(&from_roots(&[1.77, 0.2])));
        assert!(!schur_stable(&from_roots(&[1.0])));
        // complex pair 0.9 e^{±j}: z² - 1.8 cos(1) z + 0.81
        assert!(schur_stable(&[1.0, -1.8 * 1f64.cos(), 0.81]));
        assert!(!schur_stable(&[1.0, -2.2 * 1f64.cos(), 1.21]));
        assert!(schur_stable(&[3.0])); // constant: no roots
        assert!(!schur_stable(&[0.0, 1.0]));
    }

    #[test]
    fn hurwitz_on_known_roots() {
        assert!(hurwitz_stable(&from_roots(&[-1.0, -2.0, -3.0])));
        assert!(hurwitz_stable(&from_roots(&[-5.0])));
        assert!(!hurwitz_stable(&from_roots(&[1.0])));
        assert!(!hurwitz_stable(&from_roots(&[-1.0, 0.5])));
        // s² + 2ζ s + 1 with ζ = ±0.1
        assert!(hurwitz_stable(&[1.0, 0.2, 1.0]));
        assert!(!hurwitz_stable(&[1.0, -0.2, 1.0]));
        // s⁴ + s³ + s² + s + 1 has roots with positive real part
        assert!(!hurwitz_stable(&[1.0, 1.0, 1.0, 1.0, 1.0]));
        assert!(hurwitz_stable(&from_roots(&[-0.1, -0.2, -0.3, -4.0, -7.0])));
        assert!(hurwitz_stable(&[-2.0, -4.0])); // -2(s + 2)
    }

    #[test]
    fn binomials() {
        assert_eq!(binomial(5, 2), 10.0);
        assert_eq!(binomial(4, 0), 1.0);
        assert_eq!(binomial(3, 4), 0.0);
    }
}
