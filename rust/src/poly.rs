//! The polynomial toolbox of the core: stability tests of polynomials (Schur–Cohn,
//! Routh; no root finding), affine substitution, and the shift ↔ delta map of
//! eq. (42) (`docs/conventions.md`, "Delta parametrisation (42)").

use crate::estimate::Real;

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
    let len = p.len();
    if len == 2 {
        // one root, -p[1]/p[0] (the per-sample case of a 2nd-order model)
        return (p[1] / p[0]).abs() < 1.0;
    }
    for (w, v) in ws[..len].iter_mut().zip(p) {
        *w = *v;
    }
    step_down(ws, len, false)
}

/// Is every zero of the monic `zⁿ + c[0] zⁿ⁻¹ + … + c[n-1]` strictly inside `|z| < radius`?
/// The Schur–Cohn recursion of [`schur_stable_in`] on `zⁿ + Σ c_i radius⁻ⁱ zⁿ⁻ⁱ`, kept
/// monic at every step. `ws` is a workspace of length ≥ `n + 1`; NaN gives `false`.
/// (The RPEM projection of [`crate::estimate`] keeps `Ĉ` stable with it.)
#[inline(always)]
pub fn schur_stable_monic(c: &[f64], radius: f64, ws: &mut [f64]) -> bool {
    let n = c.len();
    ws[0] = 1.0;
    let mut s = 1.0;
    for (w, ci) in ws[1..n + 1].iter_mut().zip(c) {
        s /= radius;
        *w = ci * s;
    }
    step_down(ws, n + 1, true)
}

/// The Schur–Cohn step-down on the descending coefficients `ws[..len]`: with the
/// reflection coefficient `k = ws[n]/ws[0]` (`|k| < 1` required), `q(z) ← q(z) − k q*(z)`
/// drops the degree by one, until a constant is left. `normalised`: the leading
/// coefficient is 1 and kept at 1 by dividing by `1 − k²` (so `k = ws[n]`); otherwise
/// the recursion is left unnormalised. Either way the same roots are tested.
#[inline(always)]
fn step_down(ws: &mut [f64], mut len: usize, normalised: bool) -> bool {
    while len > 1 {
        let n = len - 1;
        if normalised {
            let k = ws[n];
            if !(k.abs() < 1.0) {
                return false;
            }
            let den = 1.0 - k * k;
            let (mut lo, mut hi) = (1usize, n - 1);
            while lo < hi {
                let (x, y) = (ws[lo], ws[hi]);
                ws[lo] = (x - k * y) / den;
                ws[hi] = (y - k * x) / den;
                lo += 1;
                hi -= 1;
            }
            if lo == hi {
                ws[lo] /= 1.0 + k;
            }
        } else {
            let k = ws[n] / ws[0];
            if !(k.abs() < 1.0) {
                return false;
            }
            reflect(&mut ws[..=n], k);
        }
        len = n; // the constant term cancelled: the degree drops by one
    }
    true
}

/// One Schur–Cohn step on `q = ws` (degree `ws.len() - 1`) with the reflection
/// coefficient `k`: `q(z) - k q*(z)` in place, entries `i` and `n - i` updated together
/// (over any [`Real`]: the Monte Carlo lanes run this same step).
#[inline(always)]
pub(crate) fn reflect<S: Real>(ws: &mut [S], k: S) {
    let (mut lo, mut hi) = (0usize, ws.len() - 1);
    while lo < hi {
        let (x, y) = (ws[lo], ws[hi]);
        ws[lo] = x - k * y;
        ws[hi] = y - k * x;
        lo += 1;
        hi -= 1;
    }
    if lo == hi {
        ws[lo] = ws[lo] * (S::splat(1.0) - k);
    }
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
/// written to `out` without allocating (Horner on polynomials: each step multiplies
/// the partial result by `c0 + c1 x` and adds the next coefficient, every new
/// coefficient summed from `+0.0` in the order `c1·r[k-1]`, `c0·r[k]`).
pub fn compose_affine_into(p: &[f64], c0: f64, c1: f64, out: &mut [f64]) {
    compose_affine_real(p, c0, c1, out)
}

/// [`compose_affine_into`] over any [`Real`] (`f64`, and the lanes of the Monte Carlo
/// lane engine, which so compute each lane's zero test as the scalar loop does).
#[inline(always)]
pub(crate) fn compose_affine_real<S: Real>(p: &[S], c0: f64, c1: f64, out: &mut [S]) {
    let zero = S::splat(0.0);
    let m = p.len();
    let out = &mut out[..m];
    // ascending work: out[k] is the coefficient of x^k of the partial result
    for (deg, &coef) in p.iter().enumerate() {
        if deg > 0 {
            out[deg] = zero + out[deg - 1] * c1;
            for k in (1..deg).rev() {
                out[k] = (zero + out[k - 1] * c1) + out[k] * c0;
            }
            out[0] = (zero + out[0] * c0) + coef;
        } else {
            out[0] = zero + coef;
        }
    }
    out.reverse();
}

/// [`compose_affine_into`] into a new vector.
pub fn compose_affine(p: &[f64], c0: f64, c1: f64) -> Vec<f64> {
    let mut out = vec![0.0; p.len()];
    compose_affine_into(p, c0, c1, &mut out);
    out
}

/// Map shift-form polynomials `(a, b, c)` of (37) to the delta parameters `(α, β, γ)`
/// of (42), each polynomial referred to its own order (`docs/conventions.md`, "Delta
/// parametrisation (42)"): `A_δ(γ) = Ts⁻ⁿᵃ A(1 + Ts γ)` with
/// `A(q) = q^na + a1 q^(na-1) + …`, `Σ β_k γ^(nb-k) = Ts⁻ⁿᵃ B(1 + Ts γ)` with
/// `B(q) = b1 q^(nb-1) + … + b_nb`, and `Σ γ_k γ^(nc-k) = C̄(1 + Ts γ)` with
/// `C̄(q) = c1 q^(nc-1) + … + c_nc` (unscaled). For `na = nb = 2`:
/// `α1 = (2 + a1)/Ts`, `α2 = (1 + a1 + a2)/Ts²`, `β1 = b1/Ts`, `β2 = (b1 + b2)/Ts²`.
/// `ts > 0`. The model conversion (`lqgltr.shift_to_delta`) pads to a common order
/// first and calls this once per polynomial.
pub fn shift_to_delta(a: &[f64], b: &[f64], c: &[f64], ts: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = ts.powi(-(a.len() as i32));
    let mut am = Vec::with_capacity(a.len() + 1);
    am.push(1.0);
    am.extend_from_slice(a);
    // eq. (42): A_δ(γ) = Ts^-n A(1 + Ts γ)
    let alpha: Vec<f64> = compose_affine(&am, 1.0, ts)[1..].iter().map(|x| x * s).collect();
    let beta: Vec<f64> = compose_affine(b, 1.0, ts).iter().map(|x| x * s).collect();
    let gamma = compose_affine(c, 1.0, ts);
    (alpha, beta, gamma)
}

/// Inverse of [`shift_to_delta`]: delta parameters `(α, β, γ)` to shift `(a, b, c)`.
pub fn delta_to_shift(alpha: &[f64], beta: &[f64], gamma: &[f64], ts: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = ts.powi(alpha.len() as i32);
    let it = 1.0 / ts;
    let mut am = Vec::with_capacity(alpha.len() + 1);
    am.push(1.0);
    am.extend_from_slice(alpha);
    // q = 1 + Ts γ  ⇔  γ = (q - 1)/Ts
    let a: Vec<f64> = compose_affine(&am, -it, it)[1..].iter().map(|x| x * s).collect();
    let b: Vec<f64> = compose_affine(beta, -it, it).iter().map(|x| x * s).collect();
    let c = compose_affine(gamma, -it, it);
    (a, b, c)
}

/// `true` when every root of `p[0] sⁿ + … + p[n]` has a strictly negative real
/// part (Routh array; a zero in the first column counts as not stable). Allocation-free
/// up to degree 65 (the rows live on the stack; the continuous formulation's per-sample
/// zero test).
pub fn hurwitz_stable(p: &[f64]) -> bool {
    if p.iter().any(|v| !v.is_finite()) || p.is_empty() || p[0] == 0.0 {
        return false;
    }
    if p.len() == 1 {
        return true;
    }
    // three rows of at most ⌈(n+1)/2⌉ entries: the two of the array being reduced and the next
    let cap = p.len().div_ceil(2);
    let mut stack = [0.0; 3 * 33];
    let mut heap = Vec::new();
    let buf: &mut [f64] = if 3 * cap <= stack.len() {
        &mut stack[..3 * cap]
    } else {
        heap.resize(3 * cap, 0.0);
        &mut heap
    };
    routh_positive(p, buf, cap)
}

/// The Routh array of `p` (degree `n ≥ 1`, `p[0] ≠ 0`) in `buf` (three rows of `cap`):
/// `true` when its first column is positive after normalising the sign of `p[0]`.
fn routh_positive(p: &[f64], buf: &mut [f64], cap: usize) -> bool {
    let n = p.len() - 1;
    let sign = p[0].signum();
    // row slots: r0 (the row above), r1, and the next row
    let (mut r0, mut r1, mut next) = (0, cap, 2 * cap);
    let (mut l0, mut l1) = (0, 0);
    for (k, v) in p.iter().step_by(2).enumerate() {
        buf[r0 + k] = v * sign;
        l0 = k + 1;
    }
    for (k, v) in p.iter().skip(1).step_by(2).enumerate() {
        buf[r1 + k] = v * sign;
        l1 = k + 1;
    }
    for _ in 0..n {
        let lead = if l1 > 0 { buf[r1] } else { 0.0 };
        if !(lead > 0.0) || !(buf[r0] > 0.0) {
            return false;
        }
        let ln = l0.saturating_sub(1);
        for j in 0..ln {
            let b = if j + 1 < l1 { buf[r1 + j + 1] } else { 0.0 };
            buf[next + j] = buf[r0 + j + 1] - buf[r0] * b / buf[r1];
        }
        (r0, r1, next) = (r1, next, r0);
        (l0, l1) = (l1, ln);
        if l1 == 0 {
            // reached the last row (constant term): it was checked positive above
            return buf[r0] > 0.0;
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

    /// The Routh test against the roots themselves: random real roots and complex pairs
    /// (real parts at least 1e-2 from the imaginary axis), degrees 1 to 8, and 70 (beyond
    /// the stack rows; stable), leading coefficients of either sign.
    #[test]
    fn hurwitz_agrees_with_the_roots() {
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for trial in 0..3000 {
            let deg = if trial % 100 == 99 { 70 } else { 1 + trial % 8 };
            let mut p = vec![if rnd() < 0.5 { -1.0 } else { 1.0 }];
            let mut stable = true;
            let mut k = 0;
            while k < deg {
                // real parts mostly negative, a quarter of the roots on the right (degree 70:
                // all on the left, whose Routh array stays well conditioned)
                let right = deg < 70 && rnd() < 0.25;
                let re = (0.01 + rnd()) * if right { 1.0 } else { -1.0 };
                stable &= re < 0.0;
                if k + 1 < deg && rnd() < 0.5 {
                    let im = 0.1 + 2.0 * rnd(); // (s - re)² + im²
                    let q = [1.0, -2.0 * re, re * re + im * im];
                    let mut out = vec![0.0; p.len() + 2];
                    for (i, a) in p.iter().enumerate() {
                        for (j, b) in q.iter().enumerate() {
                            out[i + j] += a * b;
                        }
                    }
                    p = out;
                    k += 2;
                } else {
                    let mut out = vec![0.0; p.len() + 1];
                    for (i, c) in p.iter().enumerate() {
                        out[i] += c;
                        out[i + 1] -= c * re;
                    }
                    p = out;
                    k += 1;
                }
            }
            assert_eq!(hurwitz_stable(&p), stable, "trial {trial}, degree {deg}: {p:?}");
        }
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
    #[test]
    fn closed_form_n2_matches_spec() {
        let (a1, a2, b1, b2, ts) = (-1.19754, 0.44055, 0.097714, 0.06925, 0.5);
        let (al, be, _) = shift_to_delta(&[a1, a2], &[b1, b2], &[], ts);
        assert!((al[0] - (2.0 + a1) / ts).abs() < 1e-14);
        assert!((al[1] - (1.0 + a1 + a2) / (ts * ts)).abs() < 1e-14);
        assert!((be[0] - b1 / ts).abs() < 1e-14);
        assert!((be[1] - (b1 + b2) / (ts * ts)).abs() < 1e-14);
        let (a, b, c) = delta_to_shift(&al, &be, &[], ts);
        assert!((a[0] - a1).abs() < 1e-14 && (a[1] - a2).abs() < 1e-14);
        assert!((b[0] - b1).abs() < 1e-14 && (b[1] - b2).abs() < 1e-14);
        assert!(c.is_empty());
    }

    #[test]
    fn round_trip_general_orders() {
        let a = [0.3, -0.2, 0.05];
        let b = [1.0, 0.4];
        let c = [0.5, 0.1, -0.2, 0.03];
        let (al, be, ga) = shift_to_delta(&a, &b, &c, 0.1);
        let (a2, b2, c2) = delta_to_shift(&al, &be, &ga, 0.1);
        for (x, y) in a.iter().chain(&b).chain(&c).zip(a2.iter().chain(&b2).chain(&c2)) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }

    #[test]
    fn monic_radius_test_on_known_roots() {
        let mut w = [0.0; 4];
        // (z-0.5)(z+0.9) = z² + 0.4 z - 0.45
        assert!(schur_stable_monic(&[0.4, -0.45], 0.99, &mut w));
        // (z-0.5)(z+0.995): outside radius 0.99
        assert!(!schur_stable_monic(&[0.495, -0.4975], 0.99, &mut w));
        // complex pair 0.95 e^{±i}: z² - 2·0.95 cos1 z + 0.9025
        let c1 = -2.0 * 0.95 * 1f64.cos();
        assert!(schur_stable_monic(&[c1, 0.9025], 0.99, &mut w));
        assert!(!schur_stable_monic(&[c1, 0.9025], 0.9, &mut w));
        // cubic (z-0.2)(z² + 0.81) = z³ - 0.2 z² + 0.81 z - 0.162
        assert!(schur_stable_monic(&[-0.2, 0.81, -0.162], 0.99, &mut w));
        assert!(!schur_stable_monic(&[-0.2, 0.81, -0.162], 0.89, &mut w));
        assert!(!schur_stable_monic(&[f64::NAN], 0.99, &mut w));
    }


    /// The estimator's former map `P(c0 + c1 x)` (allocating Horner), kept here as the
    /// reference that [`compose_affine_into`] must reproduce to the last bit.
    fn former_compose_affine(p: &[f64], c0: f64, c1: f64) -> Vec<f64> {
        let mut r: Vec<f64> = Vec::with_capacity(p.len());
        for &coef in p {
            let m = r.len();
            let mut new = vec![0.0; m + 1];
            for i in 0..m {
                new[i] += c0 * r[i];
                new[i + 1] += c1 * r[i];
            }
            new[0] += coef;
            r = new;
        }
        r.reverse();
        r
    }

    /// The estimator's former monic radius test, the reference of [`schur_stable_monic`].
    fn former_monic(c: &[f64], r: f64, w: &mut [f64]) -> bool {
        let n = c.len();
        let mut s = 1.0;
        for i in 0..n {
            s /= r;
            w[i] = c[i] * s;
        }
        for m in (1..=n).rev() {
            let k = w[m - 1];
            if !(k.abs() < 1.0) {
                return false;
            }
            let den = 1.0 - k * k;
            let (mut lo, mut hi) = (1usize, m - 1);
            while lo < hi {
                let (x, y) = (w[lo - 1], w[hi - 1]);
                w[lo - 1] = (x - k * y) / den;
                w[hi - 1] = (y - k * x) / den;
                lo += 1;
                hi -= 1;
            }
            if lo == hi {
                w[lo - 1] /= 1.0 + k;
            }
        }
        true
    }

    fn rnd(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn compose_affine_is_bit_identical_to_the_former_estimator_map() {
        let mut seed = 5u64;
        for trial in 0..4000 {
            let m = 1 + trial % 7;
            // zeros of both signs are the cases where two summation orders could differ
            let p: Vec<f64> = (0..m)
                .map(|i| match (trial + i) % 5 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => rnd(&mut seed) * 10f64.powi((trial % 9) - 4),
                })
                .collect();
            let ts = 0.05 + rnd(&mut seed).abs();
            for (c0, c1) in [(1.0, ts), (-1.0 / ts, 1.0 / ts), (rnd(&mut seed), rnd(&mut seed)), (-0.0, 1.0)] {
                let got = compose_affine(&p, c0, c1);
                let want = former_compose_affine(&p, c0, c1);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "p {p:?} c0 {c0} c1 {c1}");
            }
        }
    }

    #[test]
    fn monic_test_decides_as_the_former_estimator_test() {
        // random monic polynomials, many with a root on or next to the radius
        let mut seed = 9u64;
        let (mut n_true, mut n_false) = (0, 0);
        for trial in 0..20000 {
            let deg = 1 + trial % 5;
            let r = if trial % 3 == 0 { 0.99 } else { 0.5 + rnd(&mut seed).abs() };
            let mut roots: Vec<f64> = (0..deg).map(|_| 1.3 * r * rnd(&mut seed)).collect();
            if trial % 4 == 0 {
                let bump = [0.0, 1e-16, -1e-16, 4e-16][trial % 16 / 4];
                roots[0] = r * (1.0 + bump);
            }
            let mut c = vec![1.0];
            for z in &roots {
                let mut q = vec![0.0; c.len() + 1];
                for (i, ci) in c.iter().enumerate() {
                    q[i] += ci;
                    q[i + 1] -= ci * z;
                }
                c = q;
            }
            let c = &c[1..];
            let (mut w1, mut w2) = (vec![0.0; deg + 1], vec![0.0; deg]);
            let got = schur_stable_monic(c, r, &mut w1);
            assert_eq!(got, former_monic(c, r, &mut w2), "{c:?} r {r}");
            if got {
                n_true += 1;
            } else {
                n_false += 1;
            }
        }
        assert!(n_true > 1000 && n_false > 1000, "{n_true} {n_false}");
    }

    /// The former `compose_affine_into` (`c0·out[k] + c1·out[k-1]`, no `+0.0`): it can
    /// differ from the current one only in the sign of zero coefficients.
    fn former_compose_into(p: &[f64], c0: f64, c1: f64, out: &mut [f64]) {
        let m = p.len();
        out[..m].fill(0.0);
        for (deg, &coef) in p.iter().enumerate() {
            for k in (1..=deg).rev() {
                out[k] = c0 * out[k] + c1 * out[k - 1];
            }
            out[0] = c0 * out[0] + coef;
        }
        out[..m].reverse();
    }

    #[test]
    fn delta_zero_test_decides_as_with_the_former_composition() {
        // the loop's zero test of a delta model: roots γ of β(γ) at z = 1 + Ts γ, i.e.
        // schur_stable of β((z - 1)/Ts); random β, many with a zero on the unit circle
        let mut seed = 21u64;
        for trial in 0..20000 {
            let m = 1 + trial % 6;
            let ts = 0.01 + rnd(&mut seed).abs();
            let mut beta: Vec<f64> = (0..m).map(|i| if (trial + i) % 7 == 0 { 0.0 } else { rnd(&mut seed) / ts }).collect();
            if trial % 5 == 0 && m >= 2 {
                // a zero at z = -1 exactly: β(γ) ∝ (γ + 2/Ts)·…
                beta[m - 1] = 0.0;
                beta[m - 2] = 0.0;
                beta[0] = 1.0;
                beta[1] = 2.0 / ts;
            }
            let (mut a, mut b) = (vec![0.0; m], vec![0.0; m]);
            compose_affine_into(&beta, -1.0 / ts, 1.0 / ts, &mut a);
            former_compose_into(&beta, -1.0 / ts, 1.0 / ts, &mut b);
            for (x, y) in a.iter().zip(&b) {
                assert!(x == y || (x.is_nan() && y.is_nan()), "{a:?} {b:?}");
            }
            assert_eq!(schur_stable(&a), schur_stable(&b), "{beta:?} ts {ts}");
        }
    }
}
