//! Polynomial tests used by the safeguards: is every root in the stability
//! region? Both tests need no root finding.

/// `true` when every root of `p[0] zⁿ + p[1] zⁿ⁻¹ + … + p[n]` lies strictly inside
/// the unit circle (Schur–Cohn recursion with reflection coefficients).
/// A leading coefficient of zero, or non-finite input, gives `false`.
pub fn schur_stable(p: &[f64]) -> bool {
    schur_stable_in(p, &mut vec![0.0; p.len()])
}

/// [`schur_stable`] without allocating: `ws` is a workspace of length ≥ `p.len()`.
pub fn schur_stable_in(p: &[f64], ws: &mut [f64]) -> bool {
    if p.iter().any(|v| !v.is_finite()) || p.is_empty() || p[0] == 0.0 {
        return false;
    }
    let mut len = p.len();
    if len == 2 {
        // one root, -p[1]/p[0] (the per-sample case of a 2nd-order model)
        return (p[1] / p[0]).abs() < 1.0;
    }
    for (w, v) in ws[..len].iter_mut().zip(p) {
        *w = *v;
    }
    while len > 1 {
        let n = len - 1;
        let k = ws[n] / ws[0];
        if !(k.abs() < 1.0) {
            return false;
        }
        // q(z) - k q*(z) in place: entries i and n-i update together
        let (mut lo, mut hi) = (0usize, n);
        while lo < hi {
            let (x, y) = (ws[lo], ws[hi]);
            ws[lo] = x - k * y;
            ws[hi] = y - k * x;
            lo += 1;
            hi -= 1;
        }
        if lo == hi {
            ws[lo] *= 1.0 - k;
        }
        len = n; // the constant term cancelled: the degree drops by one
    }
    true
}

/// Characteristic polynomial `det(zI - M) = z^k + c1 z^(k-1) + … + ck` of the row-major
/// `k×k` matrix `m` by the Faddeev–LeVerrier recursion, written to `coef` (length
/// `k + 1`, descending, `coef[0] = 1`); `mk` and `tmp` are `k×k` workspaces. Meant for
/// small `k` (it is numerically unstable for large ones).
pub fn charpoly_into(m: &[f64], k: usize, coef: &mut [f64], mk: &mut [f64], tmp: &mut [f64]) {
    // M_1 = I, c_1 = -tr(M);  M_i = M M_{i-1} + c_{i-1} I,  c_i = -tr(M M_i)/i.
    // The first product is M itself and the last one is needed only for its trace
    // (Σ_ij M_ij (M_k)_ji), so only k-2 full products are formed.
    let (m, mk, tmp) = (&m[..k * k], &mut mk[..k * k], &mut tmp[..k * k]);
    coef[0] = 1.0;
    if k == 0 {
        return;
    }
    let tr_m: f64 = (0..k).map(|i| m[i * k + i]).sum();
    coef[1] = -tr_m;
    mk.copy_from_slice(m); // M_2 = M + c_1 I
    for i in 0..k {
        mk[i * k + i] += coef[1];
    }
    for step in 2..=k {
        if step == k {
            // c_k = -tr(M M_k)/k
            let mut tr = 0.0;
            for (r, mrow) in m.chunks_exact(k).enumerate() {
                for (j, mv) in mrow.iter().enumerate() {
                    tr += mv * mk[j * k + r];
                }
            }
            coef[k] = -tr / k as f64;
            break;
        }
        // tmp = M · M_step (row-major), then M_{step+1} = tmp + c_step I
        for (trow, mrow) in tmp.chunks_exact_mut(k).zip(m.chunks_exact(k)) {
            trow.fill(0.0);
            for (mv, mkrow) in mrow.iter().zip(mk.chunks_exact(k)) {
                for (t, x) in trow.iter_mut().zip(mkrow) {
                    *t += mv * x;
                }
            }
        }
        let c = -(0..k).map(|i| tmp[i * k + i]).sum::<f64>() / step as f64;
        coef[step] = c;
        mk.copy_from_slice(tmp);
        for i in 0..k {
            mk[i * k + i] += c;
        }
    }
}

/// [`charpoly_into`] for a compile-time size `K` (stack arrays, unrolled loops); the
/// same recursion. `coef` gets `K + 1` coefficients.
pub fn charpoly_fixed<const K: usize>(m: &[f64], coef: &mut [f64]) {
    let mut a = [[0.0f64; K]; K];
    for (r, row) in a.iter_mut().enumerate() {
        row.copy_from_slice(&m[r * K..(r + 1) * K]);
    }
    coef[0] = 1.0;
    if K == 0 {
        return;
    }
    let c1 = -(0..K).map(|i| a[i][i]).sum::<f64>();
    coef[1] = c1;
    let mut mk = a;
    for (i, row) in mk.iter_mut().enumerate() {
        row[i] += c1;
    }
    for step in 2..=K {
        if step == K {
            let mut tr = 0.0;
            for r in 0..K {
                for j in 0..K {
                    tr += a[r][j] * mk[j][r];
                }
            }
            coef[K] = -tr / K as f64;
            break;
        }
        let mut t = [[0.0f64; K]; K];
        for r in 0..K {
            for j in 0..K {
                let v = a[r][j];
                for c in 0..K {
                    t[r][c] += v * mk[j][c];
                }
            }
        }
        let c = -(0..K).map(|i| t[i][i]).sum::<f64>() / step as f64;
        coef[step] = c;
        for (i, row) in t.iter_mut().enumerate() {
            row[i] += c;
        }
        mk = t;
    }
}

/// Coefficients of `p(c0 + c1 x)` (both in descending powers, same length as `p`),
/// written to `out` without allocating (Horner on polynomials).
pub fn compose_affine_into(p: &[f64], c0: f64, c1: f64, out: &mut [f64]) {
    let m = p.len();
    // ascending work: out[k] is the coefficient of x^k of the partial result
    out[..m].fill(0.0);
    for (deg, &coef) in p.iter().enumerate() {
        for k in (1..=deg).rev() {
            out[k] = c0 * out[k] + c1 * out[k - 1];
        }
        out[0] = c0 * out[0] + coef;
    }
    out[..m].reverse();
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
    fn schur_agrees_with_root_moduli_on_random_real_rooted_polynomials() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64) * 2.4 - 1.2
        };
        for deg in 1..6 {
            for _ in 0..300 {
                let roots: Vec<f64> = (0..deg).map(|_| rnd()).collect();
                let inside = roots.iter().all(|r| r.abs() < 1.0 - 1e-9);
                let outside = roots.iter().any(|r| r.abs() > 1.0 + 1e-9);
                let got = schur_stable(&from_roots(&roots));
                if inside {
                    assert!(got, "{roots:?}");
                }
                if outside {
                    assert!(!got, "{roots:?}");
                }
            }
        }
    }

    #[test]
    fn affine_composition_matches_expansion() {
        // p(x) = 2x² - 3x + 1 at x = c0 + c1 y: 2c1² y² + (4 c0 c1 - 3 c1) y + (2c0² - 3c0 + 1)
        let (c0, c1) = (-2.0, 0.5);
        let mut out = vec![0.0; 3];
        compose_affine_into(&[2.0, -3.0, 1.0], c0, c1, &mut out);
        let want = [2.0 * c1 * c1, 4.0 * c0 * c1 - 3.0 * c1, 2.0 * c0 * c0 - 3.0 * c0 + 1.0];
        for (o, w) in out.iter().zip(want) {
            assert!((o - w).abs() < 1e-14, "{out:?}");
        }
        // roots map: root r of p gives root (r - c0)/c1 of the composition
        let mut out1 = vec![0.0; 2];
        compose_affine_into(&[1.0, -0.3], c0, c1, &mut out1);
        assert!((-(out1[1] / out1[0]) - (0.3 - c0) / c1).abs() < 1e-14);
    }

    #[test]
    fn charpoly_matches_eigenvalue_products_on_random_matrices() {
        // det(zI - M) at z = 0 is (-1)^k det(M), and c_1 = -tr(M): check both on random
        // 1..6 dimensional matrices against nalgebra's determinant
        let mut seed = 3u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        };
        for k in 1..=6 {
            for _ in 0..50 {
                let m: Vec<f64> = (0..k * k).map(|_| rnd()).collect();
                let (mut c, mut a, mut b) = (vec![0.0; k + 1], vec![0.0; k * k], vec![0.0; k * k]);
                charpoly_into(&m, k, &mut c, &mut a, &mut b);
                // the fixed-size form is the same recursion: identical to the last bit
                let mut cf = vec![0.0; k + 1];
                match k {
                    2 => charpoly_fixed::<2>(&m, &mut cf),
                    4 => charpoly_fixed::<4>(&m, &mut cf),
                    6 => charpoly_fixed::<6>(&m, &mut cf),
                    _ => cf.copy_from_slice(&c),
                }
                assert_eq!(c, cf, "k={k}");
                let dm = nalgebra::DMatrix::from_row_slice(k, k, &m);
                let det = dm.determinant();
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                assert!((c[k] - sign * det).abs() < 1e-12, "k={k}: {} vs {}", c[k], sign * det);
                assert!((c[1] + dm.trace()).abs() < 1e-14);
                // and at z = 2: det(2I - M)
                let p2: f64 = c.iter().fold(0.0, |acc, ci| acc * 2.0 + ci);
                let d2 = (nalgebra::DMatrix::identity(k, k) * 2.0 - &dm).determinant();
                assert!((p2 - d2).abs() < 1e-11 * (1.0 + d2.abs()), "k={k}: {p2} vs {d2}");
            }
        }
    }

    #[test]
    fn charpoly_matches_known_matrices() {
        // companion matrix of z³ - 2z² + 0.5z + 0.1 and a 2×2 with eigenvalues 0.5, -0.25
        let m = [2.0, -0.5, -0.1, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let (mut c, mut a, mut b) = (vec![0.0; 4], vec![0.0; 9], vec![0.0; 9]);
        charpoly_into(&m, 3, &mut c, &mut a, &mut b);
        for (x, w) in c.iter().zip([1.0, -2.0, 0.5, 0.1]) {
            assert!((x - w).abs() < 1e-14, "{c:?}");
        }
        let m2 = [0.5, 1.0, 0.0, -0.25];
        let (mut c2, mut a2, mut b2) = (vec![0.0; 3], vec![0.0; 4], vec![0.0; 4]);
        charpoly_into(&m2, 2, &mut c2, &mut a2, &mut b2);
        // (z - 0.5)(z + 0.25) = z² - 0.25 z - 0.125
        assert!((c2[1] + 0.25).abs() < 1e-15 && (c2[2] + 0.125).abs() < 1e-15, "{c2:?}");
    }

    #[test]
    fn binomials() {
        assert_eq!(binomial(5, 2), 10.0);
        assert_eq!(binomial(4, 0), 1.0);
        assert_eq!(binomial(3, 4), 0.0);
    }
}
