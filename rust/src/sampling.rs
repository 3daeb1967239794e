//! From a continuous plant to the sampled model the loop runs on, with the same bits on
//! every machine.
//!
//! Everything between a continuous plant handed to the package and the loop's
//! trajectories is computed here: the zero-order hold `F = e^{A Ts}`,
//! `G = ∫₀^Ts e^{Aτ} dτ B` (one matrix exponential of the augmented matrix, Van Loan), the
//! characteristic polynomial `det(zI - F)` that gives `A(q⁻¹)` of (37), the numerator
//! coefficients from the Markov parameters, and the left matrix fraction of a `p × p`
//! system. The routines work on row-major slices with plain loops in a fixed order: no
//! BLAS or LAPACK (whose kernels a library picks by CPU), no nalgebra products (which
//! hand large dynamic matrices to a CPU-dispatched kernel), no fused multiply-add and no
//! calls into the platform's `libm` (the scaling of the exponential is by exact powers of
//! two). Each operation is an IEEE-754 `+ − × ÷ √` in an order fixed by the source, so
//! the results are the same on every x86-64 (and any other IEEE-754) machine, whatever
//! its vector units.
//!
//! All matrices are row-major: entry `(i, j)` of an `r × c` matrix is `m[i * c + j]`.

use crate::{Error, Result};

/// `a (r × k) · b (k × c)`, each entry summed over `k` in ascending order from `0.0`.
fn matmul(a: &[f64], b: &[f64], r: usize, k: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for j in 0..c {
            let mut s = 0.0;
            for l in 0..k {
                s += a[i * k + l] * b[l * c + j];
            }
            out[i * c + j] = s;
        }
    }
    out
}

fn identity(n: usize) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = 1.0;
    }
    m
}

/// The 1-norm (largest absolute column sum) of an `r × c` matrix.
fn norm1(m: &[f64], r: usize, c: usize) -> f64 {
    let mut best = 0.0f64;
    for j in 0..c {
        let mut s = 0.0;
        for i in 0..r {
            s += m[i * c + j].abs();
        }
        if s > best || s.is_nan() {
            best = s;
        }
    }
    best
}

/// Solves `a x = b` for `x` (`a` is `n × n`, `b` is `n × m`) by Gaussian elimination with
/// partial pivoting (the first entry of largest magnitude in the column); `None` when a
/// pivot is exactly zero or the result is not finite.
fn solve(a: &[f64], b: &[f64], n: usize, m: usize) -> Option<Vec<f64>> {
    let mut a = a.to_vec();
    let mut x = b.to_vec();
    for col in 0..n {
        let mut piv = col;
        for r in col + 1..n {
            if a[r * n + col].abs() > a[piv * n + col].abs() {
                piv = r;
            }
        }
        if a[piv * n + col] == 0.0 || !a[piv * n + col].is_finite() {
            return None;
        }
        if piv != col {
            for j in 0..n {
                a.swap(col * n + j, piv * n + j);
            }
            for j in 0..m {
                x.swap(col * m + j, piv * m + j);
            }
        }
        let d = a[col * n + col];
        for r in col + 1..n {
            let f = a[r * n + col] / d;
            if f == 0.0 {
                continue;
            }
            a[r * n + col] = 0.0;
            for j in col + 1..n {
                a[r * n + j] -= f * a[col * n + j];
            }
            for j in 0..m {
                x[r * m + j] -= f * x[col * m + j];
            }
        }
    }
    for col in (0..n).rev() {
        let d = a[col * n + col];
        for j in 0..m {
            let mut s = x[col * m + j];
            for l in col + 1..n {
                s -= a[col * n + l] * x[l * m + j];
            }
            x[col * m + j] = s / d;
        }
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Coefficients `b0 … b13` of the degree-13 diagonal Padé approximant of `e^x`
/// (Higham, "The scaling and squaring method for the matrix exponential revisited", 2005).
const PADE13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

/// `θ13`: the largest 1-norm for which the degree-13 Padé approximant is accurate to unit
/// roundoff in float64 (Higham 2005, Table 2.3).
const THETA13: f64 = 5.371920351148152;

/// Balances the `n × n` matrix `m` in place by a diagonal similarity `D⁻¹ M D` whose
/// entries are powers of two (Parlett–Reinsch, as LAPACK's `dgebal` without permutations),
/// so that each row and column have comparable 1-norms; returns `D`. Scaling by powers of
/// two is exact, and `e^M = D e^{D⁻¹MD} D⁻¹`: it changes no bit of the mathematics, only
/// the rounding of the exponential of a badly scaled matrix (a companion matrix of poles
/// spread over decades has entries far larger than its eigenvalues).
fn balance(m: &mut [f64], n: usize) -> Vec<f64> {
    const RADIX: f64 = 2.0;
    let mut d = vec![1.0f64; n];
    for _sweep in 0..64 {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0f64, 0.0f64);
            for j in 0..n {
                if j != i {
                    c += m[j * n + i].abs();
                    r += m[i * n + j].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0f64;
            let mut g = r / RADIX;
            while c < g && f < 1e150 && d[i] * f < 1e150 {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            g = r * RADIX;
            while c >= g && f > 1e-150 && d[i] * f > 1e-150 {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    m[i * n + j] /= f;
                    m[j * n + i] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    d
}

/// `e^M` of an `n × n` matrix by scaling and squaring with the degree-13 Padé approximant
/// (Higham 2005), after an exact balancing (`balance`). The number of squarings `s` is the
/// smallest with `min(max(d6, d8), max(d8, d10)) 2⁻ˢ <= θ13`, `d_k = ‖Mᵏ‖₁^(1/k)` (Al-Mohy and
/// Higham 2009: far fewer squarings than `‖M‖₁` asks for when `M` is far from normal); the
/// comparisons are made as `‖Mᵏ‖₁ <= (θ13 2ˢ)ᵏ`, and the powers of `M/2ˢ` are those of `M`
/// scaled by exact powers of two, so no logarithm or root is taken. `r₁₃(M/2ˢ)` is formed
/// from `M², M⁴, M⁶` and one linear solve, then squared `s` times.
///
/// # Errors
/// `NonFinite` when `M` holds NaN/inf or `e^M` overflows float64.
pub fn expm(m: &[f64], n: usize) -> Result<Vec<f64>> {
    if m.len() != n * n {
        return Err(Error::Shape(format!("expm: a {n}x{n} matrix needs {} entries, got {}", n * n, m.len())));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite("expm: the matrix holds NaN or infinity".into()));
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    let mut bal = m.to_vec();
    let d = balance(&mut bal, n);
    let m1 = bal;
    let nrm = norm1(&m1, n, n);
    if !nrm.is_finite() {
        return Err(Error::NonFinite("expm: the matrix exponential overflows float64".into()));
    }
    let p2 = matmul(&m1, &m1, n, n, n);
    let p4 = matmul(&p2, &p2, n, n, n);
    let p6 = matmul(&p2, &p4, n, n, n);
    let p8 = matmul(&p4, &p4, n, n, n);
    let p10 = matmul(&p4, &p6, n, n, n);
    let (n6, n8, n10) = (norm1(&p6, n, n), norm1(&p8, n, n), norm1(&p10, n, n));
    // the classic bound: ‖M‖₁ 2⁻ˢ <= θ13 (halving is exact, so no log2 is needed)
    let (mut s_max, mut scaled) = (0i32, nrm);
    while scaled > THETA13 {
        scaled *= 0.5;
        s_max += 1;
    }
    let fits = |k: i32, nk: f64, t: f64| nk <= t.powi(k); // d_k <= t
    let mut s = 0i32;
    while s < s_max {
        let t = THETA13 * 2f64.powi(s);
        let eta3 = fits(6, n6, t) && fits(8, n8, t);
        let eta4 = fits(8, n8, t) && fits(10, n10, t);
        if eta3 || eta4 {
            break;
        }
        s += 1;
    }
    // s <= s_max <= 1030 for a finite norm: every 2^(-k s) below is a power of two
    let sc = |p: &[f64], k: i32| -> Vec<f64> {
        let f = 0.5f64.powi(k * s);
        p.iter().map(|v| v * f).collect()
    };
    let (a, a2, a4, a6) = (sc(&m1, 1), sc(&p2, 2), sc(&p4, 4), sc(&p6, 6));
    let b = &PADE13;
    let eye = identity(n);
    let lin = |c6: f64, c4: f64, c2: f64, c0: f64| -> Vec<f64> {
        (0..n * n).map(|i| c6 * a6[i] + c4 * a4[i] + c2 * a2[i] + c0 * eye[i]).collect()
    };
    // U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I]
    let inner_u = matmul(&a6, &lin(b[13], b[11], b[9], 0.0), n, n, n);
    let tail_u = lin(b[7], b[5], b[3], b[1]);
    let w: Vec<f64> = inner_u.iter().zip(&tail_u).map(|(x, y)| x + y).collect();
    let u = matmul(&a, &w, n, n, n);
    // V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I
    let inner_v = matmul(&a6, &lin(b[12], b[10], b[8], 0.0), n, n, n);
    let tail_v = lin(b[6], b[4], b[2], b[0]);
    let v: Vec<f64> = inner_v.iter().zip(&tail_v).map(|(x, y)| x + y).collect();
    // r13 = (V - U)⁻¹ (V + U)
    let den: Vec<f64> = v.iter().zip(&u).map(|(x, y)| x - y).collect();
    let num: Vec<f64> = v.iter().zip(&u).map(|(x, y)| x + y).collect();
    let mut e = solve(&den, &num, n, n)
        .ok_or_else(|| Error::NonFinite("expm: the Padé denominator is singular or overflows".into()))?;
    for _ in 0..s {
        e = matmul(&e, &e, n, n, n);
        if e.iter().any(|x| !x.is_finite()) {
            break;
        }
    }
    // undo the balancing: e^M = D e^{D⁻¹MD} D⁻¹ (exact: powers of two)
    for i in 0..n {
        for j in 0..n {
            e[i * n + j] = e[i * n + j] * d[i] / d[j];
        }
    }
    if e.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite("expm: the matrix exponential overflows float64".into()));
    }
    Ok(e)
}

/// Zero-order hold of `ẋ = A x + B u` (`A` is `n × n`, `B` is `n × m`) over `ts`:
/// `F = e^{A ts}`, `G = ∫₀^ts e^{Aτ} dτ B`, both from one exponential of the augmented
/// matrix, `exp([[A, B], [0, 0]] ts) = [[F, G], [0, I]]` (Van Loan).
///
/// # Errors
/// `Shape` for mismatched sizes, `NonFinite` for NaN/inf input or an overflowing
/// exponential, `InvalidValue` for `ts <= 0`.
pub fn zoh(a: &[f64], b: &[f64], n: usize, m: usize, ts: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    if a.len() != n * n || b.len() != n * m {
        return Err(Error::Shape(format!(
            "zoh: A must be {n}x{n} and B {n}x{m}, got {} and {} entries",
            a.len(),
            b.len()
        )));
    }
    if !ts.is_finite() || a.iter().chain(b).any(|v| !v.is_finite()) {
        return Err(Error::NonFinite("zoh: A, B and Ts must be finite".into()));
    }
    if !(ts > 0.0) {
        return Err(Error::InvalidValue(format!("Ts must be > 0, got {ts}")));
    }
    let k = n + m;
    let mut aug = vec![0.0; k * k];
    for i in 0..n {
        for j in 0..n {
            aug[i * k + j] = a[i * n + j] * ts;
        }
        for j in 0..m {
            aug[i * k + n + j] = b[i * m + j] * ts;
        }
    }
    let e = expm(&aug, k)?;
    let mut f = vec![0.0; n * n];
    let mut g = vec![0.0; n * m];
    for i in 0..n {
        f[i * n..(i + 1) * n].copy_from_slice(&e[i * k..i * k + n]);
        g[i * m..(i + 1) * m].copy_from_slice(&e[i * k + n..(i + 1) * k]);
    }
    Ok((f, g))
}

/// Reduces the `n × n` matrix `h` in place to upper Hessenberg form by Householder
/// similarity transformations (the eigenvalues, and so `det(zI - h)`, are kept).
fn hessenberg(h: &mut [f64], n: usize) {
    if n < 3 {
        return;
    }
    let mut v = vec![0.0; n];
    for k in 0..n - 2 {
        let len = n - k - 1;
        let mut scale = 0.0f64;
        for i in 0..len {
            scale = scale.max(h[(k + 1 + i) * n + k].abs());
        }
        if scale == 0.0 {
            continue;
        }
        let mut ss = 0.0;
        for i in 0..len {
            let x = h[(k + 1 + i) * n + k] / scale;
            v[i] = x;
            ss += x * x;
        }
        let x0 = v[0];
        let alpha = if x0 >= 0.0 { -ss.sqrt() } else { ss.sqrt() }; // ‖x‖/scale, sign opposite to x0
        v[0] = x0 - alpha;
        let vv = 2.0 * (ss - x0 * alpha); // ‖v‖², with x0·alpha <= 0: no cancellation
        if vv == 0.0 {
            continue;
        }
        // left: rows k+1.. of (I - 2vvᵀ/vᵀv) h
        for j in 0..n {
            let mut s = 0.0;
            for i in 0..len {
                s += v[i] * h[(k + 1 + i) * n + j];
            }
            let f = 2.0 * s / vv;
            for i in 0..len {
                h[(k + 1 + i) * n + j] -= f * v[i];
            }
        }
        // right: columns k+1.. of h (I - 2vvᵀ/vᵀv)
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..len {
                s += h[i * n + k + 1 + j] * v[j];
            }
            let f = 2.0 * s / vv;
            for j in 0..len {
                h[i * n + k + 1 + j] -= f * v[j];
            }
        }
        h[(k + 1) * n + k] = alpha * scale;
        for i in 1..len {
            h[(k + 1 + i) * n + k] = 0.0;
        }
    }
}

/// The characteristic polynomial `det(zI - M) = zⁿ + c1 zⁿ⁻¹ + … + cn` of the row-major
/// `n × n` matrix `m`, returned as `[1, c1, …, cn]`: Householder reduction to Hessenberg
/// form, then La Budde's recursion over its leading principal submatrices,
/// `p_i(z) = (z - h_ii) p_{i-1}(z) - Σ_{k=1}^{i-1} h_{i-k,i} (Π_{j=i-k+1}^{i} h_{j,j-1}) p_{i-k-1}(z)`.
pub fn charpoly(m: &[f64], n: usize) -> Vec<f64> {
    let mut h = m[..n * n].to_vec();
    hessenberg(&mut h, n);
    let at = |i: usize, j: usize| h[(i - 1) * n + (j - 1)]; // 1-based, as in the recursion
    let mut polys: Vec<Vec<f64>> = vec![vec![1.0]];
    for i in 1..=n {
        let prev = &polys[i - 1];
        let mut p = vec![0.0; i + 1];
        for (k, c) in prev.iter().enumerate() {
            p[k] += c;
            p[k + 1] -= at(i, i) * c;
        }
        let mut prod = 1.0;
        for k in 1..i {
            prod *= at(i - k + 1, i - k);
            let t = at(i - k, i) * prod;
            if t == 0.0 {
                continue;
            }
            for (l, c) in polys[i - k - 1].iter().enumerate() {
                p[l + k + 1] -= t * c;
            }
        }
        polys.push(p);
    }
    polys.pop().unwrap_or_else(|| vec![1.0])
}

/// Numerator coefficients of a left fraction from the Markov parameters:
/// `B_k = Σ_{i<k} A_i H F^{k-i-1} G` for `k = 1 … K` (`A_0 = I`), where `F` is `n × n`,
/// `G` is `n × m`, `H` is `p × n` and `acoef` holds `A_1 … A_K` (`K` blocks of `p × p`).
/// Returns `K` blocks of `p × m`. For `p = 1` and `A_i = a_i` this is
/// `b_k = Σ_{i<k} a_i h_{k-i}`, `B(q⁻¹) = A(q⁻¹) Σ h_k q⁻ᵏ`.
pub fn markov_numerators(f: &[f64], g: &[f64], h: &[f64], acoef: &[f64], n: usize, m: usize, p: usize) -> Vec<f64> {
    let kk = acoef.len() / (p * p).max(1);
    // h_j = H F^(j-1) G, j = 1 … K
    let mut markov = Vec::with_capacity(kk);
    let mut v = g.to_vec();
    for _ in 0..kk {
        markov.push(matmul(h, &v, p, n, m));
        v = matmul(f, &v, n, n, m);
    }
    let mut out = vec![0.0; kk * p * m];
    for k in 1..=kk {
        let blk = &mut out[(k - 1) * p * m..k * p * m];
        blk.copy_from_slice(&markov[k - 1]); // i = 0: A_0 = I
        for i in 1..k {
            let ai = &acoef[(i - 1) * p * p..i * p * p];
            let t = matmul(ai, &markov[k - i - 1], p, p, m);
            for (o, x) in blk.iter_mut().zip(&t) {
                *o += x;
            }
        }
    }
    out
}

/// The left matrix fraction of order `ν = n/p` from the observability matrix:
/// `[A_ν … A_1] = -H F^ν O_ν⁻¹` with `O_ν = [H; HF; …; HF^(ν-1)]` (`F` is `n × n`, `H` is
/// `p × n`, `p` divides `n`). Returns `(A_1 … A_ν as ν blocks of p × p, cond₁(O_ν))`, or
/// `None` when `O_ν` is singular; `cond₁ = ‖O_ν‖₁ ‖O_ν⁻¹‖₁`.
pub fn observability_fraction(f: &[f64], h: &[f64], n: usize, p: usize) -> Option<(Vec<f64>, f64)> {
    if p == 0 || !n.is_multiple_of(p) || n == 0 {
        return None;
    }
    let nu = n / p;
    let mut o = vec![0.0; n * n];
    let mut hf = h[..p * n].to_vec(); // H F^j
    for j in 0..nu {
        o[j * p * n..(j + 1) * p * n].copy_from_slice(&hf);
        hf = matmul(&hf, f, p, n, n);
    }
    let oinv = solve(&o, &identity(n), n, n)?;
    let cond = norm1(&o, n, n) * norm1(&oinv, n, n);
    // X = -H F^ν O⁻¹ (p × n), blocks X[:, (ν-k) p .. (ν-k+1) p] = A_k
    let x = matmul(&hf, &oinv, p, n, n);
    let mut coefs = vec![0.0; nu * p * p];
    for k in 1..=nu {
        for r in 0..p {
            for c in 0..p {
                coefs[(k - 1) * p * p + r * p + c] = -x[r * n + (nu - k) * p + c];
            }
        }
    }
    Some((coefs, cond))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn expm_of_a_diagonal_and_a_nilpotent_matrix_is_exact_in_closed_form() {
        let e = expm(&[1.0, 0.0, 0.0, -2.0], 2).unwrap();
        assert!((e[0] - 1f64.exp()).abs() <= 4.0 * f64::EPSILON * 1f64.exp(), "{:e}", e[0] - 1f64.exp());
        assert!((e[3] - (-2f64).exp()).abs() <= 4e-16);
        assert_eq!((e[1], e[2]), (0.0, 0.0));
        // [[0, t], [0, 0]]: e^M = [[1, t], [0, 1]]
        let e = expm(&[0.0, 3.5, 0.0, 0.0], 2).unwrap();
        assert_eq!(e, vec![1.0, 3.5, 0.0, 1.0]);
    }

    #[test]
    fn expm_of_a_rotation_generator_is_a_rotation_after_squaring() {
        // ‖M‖₁ = 40 > θ13: three squarings
        let w = 40.0f64;
        let e = expm(&[0.0, -w, w, 0.0], 2).unwrap();
        let (c, s) = (w.cos(), w.sin());
        for (got, want) in e.iter().zip([c, -s, s, c]) {
            assert!((got - want).abs() < 1e-13, "{got} vs {want}");
        }
    }

    #[test]
    fn expm_refuses_overflow_and_nan() {
        assert!(matches!(expm(&[1000.0], 1), Err(Error::NonFinite(_))));
        assert!(matches!(expm(&[f64::NAN], 1), Err(Error::NonFinite(_))));
    }

    #[test]
    fn zoh_of_a_first_order_lag_matches_the_closed_form() {
        // ẋ = -a x + b u: F = e^{-a T}, G = b (1 - e^{-a T}) / a
        let (a, b, t) = (2.0f64, 3.0, 0.5);
        let (f, g) = zoh(&[-a], &[b], 1, 1, t).unwrap();
        assert!((f[0] - (-a * t).exp()).abs() < 4.0 * f64::EPSILON * (-a * t).exp(), "{:e}", f[0] - (-a * t).exp());
        assert!((g[0] - b * (1.0 - (-a * t).exp()) / a).abs() < 1e-15);
        assert!(matches!(zoh(&[-a], &[b], 1, 1, 0.0), Err(Error::InvalidValue(_))));
    }

    #[test]
    fn charpoly_matches_the_faddeev_leverrier_recursion_on_random_matrices() {
        let mut seed = 7;
        for n in 1..=6 {
            for _ in 0..20 {
                let m: Vec<f64> = (0..n * n).map(|_| lcg(&mut seed)).collect();
                let got = charpoly(&m, n);
                let mut want = vec![0.0; n + 1];
                let (mut mk, mut tmp) = (vec![0.0; n * n], vec![0.0; n * n]);
                crate::poly::charpoly_into(&m, n, &mut want, &mut mk, &mut tmp);
                for (g, w) in got.iter().zip(&want) {
                    assert!((g - w).abs() < 1e-12 * (1.0 + w.abs()), "n = {n}: {got:?} vs {want:?}");
                }
            }
        }
    }

    #[test]
    fn charpoly_of_a_triangular_matrix_has_its_diagonal_as_roots() {
        // upper triangular with diagonal 1, 2, 3: (z-1)(z-2)(z-3) = z³ - 6z² + 11z - 6
        let m = [1.0, 5.0, -4.0, 0.0, 2.0, 7.0, 0.0, 0.0, 3.0];
        assert_eq!(charpoly(&m, 3), vec![1.0, -6.0, 11.0, -6.0]);
        assert_eq!(charpoly(&[], 0), vec![1.0]);
    }

    #[test]
    fn markov_numerators_recover_a_known_fraction() {
        // observer-canonical realisation of (b1 q⁻¹ + b2 q⁻²)/(1 + a1 q⁻¹ + a2 q⁻²)
        let (a1, a2, b1, b2) = (-1.2, 0.5, 0.3, 0.2);
        let f = [-a1, 1.0, -a2, 0.0];
        let g = [b1, b2];
        let h = [1.0, 0.0];
        let a = charpoly(&f, 2);
        assert!((a[1] - a1).abs() < 1e-15 && (a[2] - a2).abs() < 1e-15);
        let b = markov_numerators(&f, &g, &h, &a[1..], 2, 1, 1);
        assert!((b[0] - b1).abs() < 1e-15 && (b[1] - b2).abs() < 1e-15, "{b:?}");
    }

    #[test]
    fn observability_fraction_of_a_block_companion_returns_its_blocks() {
        // F = [[-A1, I], [-A2, 0]], H = [I 0] with 2 × 2 blocks
        let a1 = [0.5, -0.1, 0.2, 0.3];
        let a2 = [0.05, 0.0, -0.02, 0.1];
        let mut f = vec![0.0; 16];
        for r in 0..2 {
            for c in 0..2 {
                f[r * 4 + c] = -a1[r * 2 + c];
                f[(r + 2) * 4 + c] = -a2[r * 2 + c];
            }
            f[r * 4 + 2 + r] = 1.0;
        }
        let h = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        let (coefs, cond) = observability_fraction(&f, &h, 4, 2).unwrap();
        assert!((1.0..10.0).contains(&cond), "{cond}");
        for (got, want) in coefs.iter().zip(a1.iter().chain(&a2)) {
            assert!((got - want).abs() < 1e-15, "{coefs:?}");
        }
        assert!(observability_fraction(&f, &h, 4, 3).is_none());
    }
}
