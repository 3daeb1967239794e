//! The general (run-time sized) Riccati path: cross term `S`, descriptor `E`, singular
//! `R` (DARE), Schur-based Newton, and the fallback chain of cold starts.
//!
//! Equations (SciPy's `solve_{continuous,discrete}_are` with `s=`, `e=`):
//!
//! - DARE: `AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0`
//! - CARE: `AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0`
//!
//! # Reduction to the standard form (for the cold start only)
//!
//! 1. `E` (nonsingular): `Ã = E⁻¹A`, `B̃ = E⁻¹B`, and `Y = EᵀXE` solves the equation
//!    with `E = I`.
//! 2. DARE with `R` not positive definite: `Y = Z + ρI` turns the equation into one in
//!    `Z` with `R̃ = R + ρB̃ᵀB̃`, `S̃ = S + ρÃᵀB̃`, `Q̃ = Q + ρ(ÃᵀÃ − I)` — exact, and the
//!    closed loop of `Z` is that of `Y` (the gain `(R̃ + B̃ᵀZB̃)⁻¹(B̃ᵀZÃ + S̃ᵀ)` equals
//!    `(R + B̃ᵀYB̃)⁻¹(B̃ᵀYÃ + Sᵀ)`), so stabilising solutions correspond. `R̃` is positive
//!    definite when `R ≥ 0` and `B̃` has full column rank on the null space of `R`.
//! 3. Cross term: `Â = Ã − B̃R̃⁻¹S̃ᵀ`, `Q̂ = Q̃ − S̃R̃⁻¹S̃ᵀ`, no cross term.
//!
//! # Cold starts, in order
//!
//! a. SDA on the standard data (the parent module's doubling; CARE after its Cayley
//!    transform);
//! b. SDA on `Q̂ + δI` (a regularised start: its closed loop is stabilising for the
//!    original data as well, since the closed loop depends on `X`, `A`, `G` only);
//! c. the matrix sign function (Newton's iteration with determinant scaling) of the
//!    Hamiltonian `[[Â, −G], [−Q̂, −Âᵀ]]` (CARE) or of the Cayley image
//!    `(L + M)⁻¹(L − M)` of the symplectic pencil `L = [[Â, 0], [−Q̂, I]]`,
//!    `M = [[I, G], [0, Âᵀ]]` (DARE), which needs no `R⁻¹`-free structure nor
//!    `A⁻¹`; `X` from the least-squares problem `[W₁₂; W₂₂ + I] X = −[W₁₁ + I; W₂₁]`.
//!
//! Each start is mapped back (`X = E⁻ᵀ(Z + ρI)E⁻¹`) and refined by Newton on the
//! *original* data; the first that Newton accepts is returned.
//!
//! # Newton on the original data
//!
//! Hewer (DARE) / Kleinman (CARE) in correction form: `K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ)`
//! (DARE) or `R⁻¹(BᵀXE + Sᵀ)` (CARE), `A_c = A − BK`, and the correction `Δ = E⁻ᵀZE⁻¹`
//! with `Z` solving the Stein equation `ÂᵀZÂ − Z + Res = 0` or the Lyapunov equation
//! `ÂᵀZ + ZÂ + Res = 0`, `Â = E⁻¹A_c`, by the Bartels–Stewart method on the real Schur
//! form of `Â` (backward stable, unlike Smith doubling when `Â` is far from normal).
//! The same Schur form gives the closed-loop eigenvalues: an iterate is accepted only
//! if every eigenvalue is inside the unit disk / left half plane by more than
//! `8ε‖Â‖_F` (eigenvalues closer to the boundary count as on it). Only the singular-`R`
//! DARE needs `R + BᵀXB` nonsingular only (at every iterate and the answer; it is
//! positive definite for an optimal regulator, but, as for SciPy, not required: DAREX
//! #4 with its cross term has an indefinite `R + BᵀXB` at the stabilising solution).
//! The iteration is `newton::refine` with the rule [`GENERAL`]: it keeps the iterate of
//! smallest residual, counts stagnation only after corrections below `1e-7‖X‖`, returns
//! an iterate that ran out of steps only once settled (last correction `≤ 1e-6‖X‖`),
//! and fails on an iterate whose closed loop is not stable.
//!
//! # Scaling
//!
//! When every start fails and the data are extreme in magnitude, the equation is
//! solved once more with `Q, R, S` multiplied by a power of two `c` (then `X/c` is
//! the solution): `care(a, b, q, r=1e-320)` is solved that way. A solution that
//! overflows float64 is reported as such.

use nalgebra::{DMatrix, Dyn, Schur};

use super::doubling::{cayley_with, describe, sda};
use super::linalg::{symmetrize, Lu};
use super::newton::{refine, Iteration, NewtonFail, NewtonRule, ACCEPT, GENERAL, MAX_WARM};
use super::{Kind, Solution};
use crate::error::RiccatiFailure;
use crate::{Error, Result};

/// The data of one equation (validated, symmetric parts taken).
pub(super) struct Problem<'a> {
    pub kind: Kind,
    pub a: &'a DMatrix<f64>,
    pub b: &'a DMatrix<f64>,
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub s: Option<&'a DMatrix<f64>>,
    pub e: Option<&'a DMatrix<f64>>,
}

/// Residual, closed loop and relative residual at an iterate.
struct Eval {
    rel: f64,
    res: DMatrix<f64>,
    /// `E⁻¹(A − BK)`.
    ach: DMatrix<f64>,
    /// The matrix inverted in the quadratic term: `R + BᵀXB` (DARE), `R` (CARE).
    m: DMatrix<f64>,
    /// `‖term‖_F / den`: the quadratic term's share of the residual's scale.
    term_share: f64,
    /// The residual's scale `den` (the sum of its terms' norms).
    den: f64,
}

struct Prepared<'a> {
    p: &'a Problem<'a>,
    elu: Option<Lu<Dyn>>,
    /// CARE: Cholesky factor of `R`.
    rl: Option<DMatrix<f64>>,
}

/// Frobenius norm without overflow or underflow of the squares.
fn frob(m: &DMatrix<f64>) -> f64 {
    let s = m.amax();
    if !(s > 0.0) || !s.is_finite() {
        return if s.is_nan() { f64::NAN } else { s };
    }
    if (1e-140..=1e140).contains(&s) {
        return m.norm();
    }
    s * (m / s).norm()
}

fn finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// Lower Cholesky factor of the symmetric part of `m`, `None` if not positive definite.
fn chol(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let mut s = m.clone();
    symmetrize(&mut s);
    nalgebra::Cholesky::new(s).map(|c| c.unpack()).filter(|l| finite(l) && l.diagonal().iter().all(|&d| d > 0.0))
}

impl<'a> Prepared<'a> {
    fn new(p: &'a Problem<'a>) -> Result<Self> {
        let elu = match p.e {
            Some(e) => Some(Lu::new(e.clone()).ok_or_else(|| Error::InvalidValue("e is singular (the descriptor matrix must be nonsingular)".into()))?),
            None => None,
        };
        let rl = if p.kind == Kind::Care {
            Some(chol(&p.r).ok_or_else(|| Error::InvalidValue("r is not positive definite (Cholesky factorisation failed)".into()))?)
        } else {
            None
        };
        Ok(Prepared { p, elu, rl })
    }

    /// `E⁻¹M` (or `M`).
    fn e_solve(&self, mut m: DMatrix<f64>) -> DMatrix<f64> {
        if let Some(lu) = &self.elu {
            lu.solve_mut(&mut m);
        }
        m
    }

    /// `E⁻ᵀ Z E⁻¹` (or `Z`).
    fn e_congruence(&self, z: DMatrix<f64>) -> DMatrix<f64> {
        match &self.elu {
            None => z,
            Some(lu) => {
                let mut t = z;
                lu.solve_tr_mut(&mut t); // E⁻ᵀZ
                let mut u = t.transpose();
                lu.solve_tr_mut(&mut u); // E⁻ᵀ(E⁻ᵀZ)ᵀ = (E⁻ᵀZE⁻¹)ᵀ
                let mut x = u.transpose();
                symmetrize(&mut x);
                x
            }
        }
    }

    fn eval(&self, x: &DMatrix<f64>) -> Option<Eval> {
        let p = self.p;
        let (a, b) = (p.a, p.b);
        let (res, den, k, m, tn) = match p.kind {
            Kind::Dare => {
                let xa = x * a;
                let axa = a.tr_mul(&xa);
                let mut w = b.tr_mul(&xa); // BᵀXA + Sᵀ
                if let Some(s) = p.s {
                    w += s.transpose();
                }
                let mut sx = &p.r + b.tr_mul(&(x * b));
                symmetrize(&mut sx);
                let mut k = w.clone();
                Lu::new(sx.clone())?.solve_mut(&mut k);
                let term = w.tr_mul(&k);
                let exe = match p.e {
                    Some(e) => e.tr_mul(&(x * e)),
                    None => x.clone(),
                };
                let tn = frob(&term);
                let den = frob(&p.q) + frob(&axa) + frob(&exe) + tn;
                (axa - exe - term + &p.q, den, k, sx, tn)
            }
            Kind::Care => {
                let xe = match p.e {
                    Some(e) => x * e,
                    None => x.clone(),
                };
                let exa = xe.tr_mul(a); // EᵀXA
                let mut w = b.tr_mul(&xe); // BᵀXE + Sᵀ
                if let Some(s) = p.s {
                    w += s.transpose();
                }
                let l = self.rl.as_ref()?;
                let f = l.solve_lower_triangular(&w)?; // F = L⁻¹W
                let term = f.tr_mul(&f);
                let k = l.transpose().solve_upper_triangular(&f)?; // K = L⁻ᵀF = R⁻¹W
                let tn = frob(&term);
                let den = frob(&p.q) + 2.0 * frob(&exa) + tn;
                (exa.transpose() + exa - term + &p.q, den, k, p.r.clone(), tn)
            }
        };
        let mut res = res;
        symmetrize(&mut res);
        let rn = frob(&res);
        if !rn.is_finite() || !den.is_finite() {
            return None;
        }
        let rel = if den > 0.0 { rn / den } else { rn };
        let term_share = if den > 0.0 { tn / den } else { 0.0 };
        let ach = self.e_solve(a - b * k);
        finite(&ach).then_some(Eval { rel, res, ach, m, term_share, den })
    }

    /// How accurately float64 can evaluate the residual at `x`, relative as `rel`:
    /// `κ₁(M)·ε·‖term‖/den` with `M = R + BᵀXB` (DARE) or `R` (CARE), the matrix whose
    /// inverse is in the quadratic term. A residual below it certifies nothing: with
    /// `κ₁(R + BᵀXB) = 1e15` (found by `proptests.rs`, a cross term of 7e8) Newton's own
    /// residual was 8e-17 where the exact one was 1e-4.
    ///
    ///
    /// With `E`, also the rounding of the products themselves relative to `den`: the
    /// linear terms carry `ε ‖E‖‖X‖‖A‖` each (CARE; `ε ‖A‖²‖X‖`, `ε ‖E‖²‖X‖` for the DARE)
    /// and the quadratic term `Wᵀ M⁻¹ W` about `2 ε ‖W‖ ‖M⁻¹‖ ‖B‖‖X‖‖E‖` (`W = BᵀXE`;
    /// DARE: `W = BᵀXA` and `‖A‖`), Frobenius norms. With a nearly singular `E` the
    /// solution is huge and nearly cancels in `XE`: float64 evaluated a residual of 0
    /// for an `X` whose exact residual is 1e-6 (`E = [[1, 2], [2, 4 + 1e-10]]`).
    fn residual_floor(&self, x: &DMatrix<f64>) -> f64 {
        let products = match self.p.e {
            Some(e) => self.product_floor(x, e),
            None => 0.0,
        };
        let inverse = self.inverse_floor(x);
        let floor = inverse.max(products);
        if floor.is_nan() {
            f64::INFINITY
        } else {
            floor
        }
    }

    /// The `E` part of [`Self::residual_floor`].
    fn product_floor(&self, x: &DMatrix<f64>, e: &DMatrix<f64>) -> f64 {
        let Some(ev) = self.eval(x) else { return f64::INFINITY };
        let p = self.p;
        let (na, nb, ne, nx) = (frob(p.a), frob(p.b), frob(e), frob(x));
        let Some(minv) = ev.m.clone().try_inverse() else { return f64::INFINITY };
        let (linear, outer, w) = match p.kind {
            Kind::Care => (2.0 * ne * nx * na, ne, frob(&(p.b.transpose() * (x * e)))),
            Kind::Dare => (na * na * nx + ne * ne * nx, na, frob(&(p.b.transpose() * (x * p.a)))),
        };
        let quad = 2.0 * w * frob(&minv) * nb * nx * outer;
        if ev.den > 0.0 {
            f64::EPSILON * (linear + quad) / ev.den
        } else {
            f64::INFINITY
        }
    }

    /// The `κ₁(M)` part of [`Self::residual_floor`].
    fn inverse_floor(&self, x: &DMatrix<f64>) -> f64 {
        if self.p.b.ncols() == 1 {
            return f64::EPSILON; // κ(M) = 1 for a scalar M
        }
        let Some(ev) = self.eval(x) else { return f64::INFINITY };
        // scaled by its largest entry (κ is scale-invariant): R = 1e-320 must not overflow
        let sc = ev.m.amax();
        if !(sc > 0.0) || !sc.is_finite() {
            return f64::INFINITY;
        }
        let ms = ev.m / sc;
        let norm1 = |m: &DMatrix<f64>| (0..m.ncols()).map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
        let Some(inv) = ms.clone().try_inverse() else { return f64::INFINITY };
        let floor = norm1(&ms) * norm1(&inv) * f64::EPSILON * ev.term_share;
        if floor.is_nan() {
            f64::INFINITY
        } else {
            floor
        }
    }

    /// Newton ([`refine`], rule [`GENERAL`]) from `x`, accepted only if float64 can
    /// certify its residual ([`Self::residual_floor`]; the floor is reported as
    /// [`NewtonFail::NotConverged`]).
    fn newton(&self, x: DMatrix<f64>, max_steps: usize) -> std::result::Result<(DMatrix<f64>, f64, usize), NewtonFail> {
        let (x, rel, s) = refine(self, x, max_steps, false)?;
        match self.residual_floor(&x) {
            // a worst-case bound, rarely attained: 100× slack (SciPy's own CARE test
            // with κ(R) = 1e8 has a floor of 2e-8 and is solved to 1e-13)
            // with E the reported residual is at least what float64 can certify
            // (below it the evaluated residual is rounding, not accuracy)
            floor if floor <= 100.0 * ACCEPT => Ok((x, if self.p.e.is_some() { rel.max(floor) } else { rel }, s)),
            floor => Err(NewtonFail::NotConverged(floor)),
        }
    }
}

/// Newton on the original data: Hewer (DARE) / Kleinman (CARE) corrections by
/// Bartels–Stewart on the real Schur form of `Â = E⁻¹A_c`, which also certifies every
/// iterate's closed loop (module docs).
impl Iteration<Dyn> for Prepared<'_> {
    const RULE: NewtonRule = GENERAL;
    type Eval = (Eval, SchurForm);
    fn eval(&self, x: &DMatrix<f64>) -> Option<(Eval, SchurForm)> {
        let ev = Prepared::eval(self, x)?;
        let sf = SchurForm::new(ev.ach.clone())?;
        Some((ev, sf))
    }
    fn rel(ev: &(Eval, SchurForm)) -> f64 {
        ev.0.rel
    }
    fn certificate(&self, (_, sf): &(Eval, SchurForm)) -> Option<bool> {
        Some(sf.stable(self.p.kind == Kind::Dare))
    }
    fn correction(&self, (ev, sf): (Eval, SchurForm), _prove: bool) -> Option<DMatrix<f64>> {
        let z = if self.p.kind == Kind::Dare { sf.stein(&ev.res) } else { sf.lyap(&ev.res) }?;
        Some(self.e_congruence(z))
    }
    /// In the Frobenius norm without overflow; a correction too large for float64
    /// ends the iteration.
    fn step_size(delta: &DMatrix<f64>, x: &DMatrix<f64>) -> (f64, bool) {
        let xn = frob(x);
        let size = if xn > 0.0 { frob(delta) / xn } else { f64::INFINITY };
        (size, size.is_finite() || !(xn > 0.0))
    }
}

// ---------------------------------------------------------------- Schur-based solves

/// Real Schur form `Â = U T Uᵀ` with its diagonal blocks (1 × 1 or 2 × 2).
struct SchurForm {
    u: DMatrix<f64>,
    t: DMatrix<f64>,
    blocks: Vec<(usize, usize)>,
}

impl SchurForm {
    fn new(m: DMatrix<f64>) -> Option<Self> {
        let n = m.nrows();
        if !finite(&m) {
            return None;
        }
        let (u, t) = Schur::try_new(m, f64::EPSILON, 100 * n.max(10))?.unpack();
        if !finite(&t) || !finite(&u) {
            return None;
        }
        let mut blocks = Vec::with_capacity(n);
        let mut i = 0;
        while i < n {
            if i + 1 < n && t[(i + 1, i)] != 0.0 {
                if i + 2 < n && t[(i + 2, i + 1)] != 0.0 {
                    return None; // not quasi-triangular
                }
                blocks.push((i, 2));
                i += 2;
            } else {
                blocks.push((i, 1));
                i += 1;
            }
        }
        Some(SchurForm { u, t, blocks })
    }

    /// Every eigenvalue inside the unit disk (`discrete`) or the open left half plane,
    /// by more than `8ε‖T‖_F`.
    fn stable(&self, discrete: bool) -> bool {
        let margin = 8.0 * f64::EPSILON * frob(&self.t).max(if discrete { 1.0 } else { 0.0 });
        for &(i, sz) in &self.blocks {
            let t = &self.t;
            let (re_max, abs_max) = if sz == 1 {
                (t[(i, i)], t[(i, i)].abs())
            } else {
                let (a, b, c, d) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
                let half = 0.5 * (a + d);
                let disc = 0.25 * (a - d) * (a - d) + b * c;
                if disc >= 0.0 {
                    let s = disc.sqrt();
                    (half + s, (half + s).abs().max((half - s).abs()))
                } else {
                    (half, (a * d - b * c).abs().sqrt())
                }
            };
            let ok = if discrete { abs_max < 1.0 - margin } else { re_max < -margin };
            if !ok || !re_max.is_finite() {
                return false;
            }
        }
        true
    }

    fn to_schur(&self, c: &DMatrix<f64>) -> DMatrix<f64> {
        self.u.tr_mul(&(c * &self.u))
    }

    fn back_from_schur(&self, y: DMatrix<f64>) -> Option<DMatrix<f64>> {
        let mut x = &self.u * y * self.u.transpose();
        symmetrize(&mut x);
        finite(&x).then_some(x)
    }

    /// `ÂᵀZ + ZÂ + C = 0`.
    fn lyap(&self, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
        let n = self.t.nrows();
        let ct = self.to_schur(c);
        let t = &self.t;
        let mut y = DMatrix::<f64>::zeros(n, n);
        let mut rhs = [0.0f64; 4];
        for &(l0, q) in &self.blocks {
            for &(k0, p) in &self.blocks {
                for cc in 0..q {
                    for r in 0..p {
                        let (kr, lc) = (k0 + r, l0 + cc);
                        let mut v = -ct[(kr, lc)];
                        for ii in 0..k0 {
                            v -= t[(ii, kr)] * y[(ii, lc)];
                        }
                        for jj in 0..l0 {
                            v -= y[(kr, jj)] * t[(jj, lc)];
                        }
                        rhs[r + p * cc] = v;
                    }
                }
                let sol = block_solve(t, k0, p, l0, q, &rhs, false)?;
                for cc in 0..q {
                    for r in 0..p {
                        y[(k0 + r, l0 + cc)] = sol[r + p * cc];
                    }
                }
            }
        }
        self.back_from_schur(y)
    }

    /// `ÂᵀZÂ − Z + C = 0`.
    fn stein(&self, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
        let n = self.t.nrows();
        let ct = self.to_schur(c);
        let t = &self.t;
        let mut y = DMatrix::<f64>::zeros(n, n);
        let mut v = DMatrix::<f64>::zeros(n, n); // V = Y T, column block by column block
        let mut rhs = [0.0f64; 4];
        for &(l0, q) in &self.blocks {
            // V'[:, l] = Σ_{jj < l0} Y[:, jj] T[jj, l]
            for cc in 0..q {
                let lc = l0 + cc;
                for i in 0..n {
                    let mut s = 0.0;
                    for jj in 0..l0 {
                        s += y[(i, jj)] * t[(jj, lc)];
                    }
                    v[(i, lc)] = s;
                }
            }
            for &(k0, p) in &self.blocks {
                for cc in 0..q {
                    for r in 0..p {
                        let (kr, lc) = (k0 + r, l0 + cc);
                        let mut val = -ct[(kr, lc)];
                        // Σ_{ii < k0} T[ii, kr] V[ii, lc] (V complete for those rows)
                        for ii in 0..k0 {
                            val -= t[(ii, kr)] * v[(ii, lc)];
                        }
                        // T_kkᵀ V'[k, l]
                        for a in 0..p {
                            val -= t[(k0 + a, kr)] * v[(k0 + a, lc)];
                        }
                        rhs[r + p * cc] = val;
                    }
                }
                let sol = block_solve(t, k0, p, l0, q, &rhs, true)?;
                for cc in 0..q {
                    for r in 0..p {
                        y[(k0 + r, l0 + cc)] = sol[r + p * cc];
                    }
                }
                // V[k, l] = V'[k, l] + Y_kl T_ll
                for cc in 0..q {
                    let lc = l0 + cc;
                    for r in 0..p {
                        let kr = k0 + r;
                        let mut s = 0.0;
                        for b in 0..q {
                            s += y[(kr, l0 + b)] * t[(l0 + b, lc)];
                        }
                        v[(kr, lc)] += s;
                    }
                }
            }
        }
        self.back_from_schur(y)
    }
}

/// Solve the `p q × p q` Kronecker system of one block pair: `T_kkᵀY + YT_ll = rhs`
/// (`stein = false`) or `T_kkᵀYT_ll − Y = rhs`; `Y` column-major `p × q`.
fn block_solve(t: &DMatrix<f64>, k0: usize, p: usize, l0: usize, q: usize, rhs: &[f64; 4], stein: bool) -> Option<[f64; 4]> {
    let dim = p * q;
    let mut m = [[0.0f64; 4]; 4];
    for cc in 0..q {
        for r in 0..p {
            let row = r + p * cc;
            if stein {
                m[row][row] -= 1.0;
                for b in 0..q {
                    for a in 0..p {
                        m[row][a + p * b] += t[(k0 + a, k0 + r)] * t[(l0 + b, l0 + cc)];
                    }
                }
            } else {
                for a in 0..p {
                    m[row][a + p * cc] += t[(k0 + a, k0 + r)];
                }
                for b in 0..q {
                    m[row][r + p * b] += t[(l0 + b, l0 + cc)];
                }
            }
        }
    }
    let mut x = *rhs;
    let scale = m.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    if !(scale > 0.0) || !scale.is_finite() {
        return None;
    }
    for k in 0..dim {
        let mut piv = k;
        for i in k + 1..dim {
            if m[i][k].abs() > m[piv][k].abs() {
                piv = i;
            }
        }
        if !(m[piv][k].abs() > 1e-300_f64.max(f64::EPSILON * 1e-3 * scale)) {
            return None;
        }
        m.swap(k, piv);
        x.swap(k, piv);
        for i in k + 1..dim {
            let l = m[i][k] / m[k][k];
            for j in k..dim {
                m[i][j] -= l * m[k][j];
            }
            x[i] -= l * x[k];
        }
    }
    for k in (0..dim).rev() {
        let mut s = x[k];
        for j in k + 1..dim {
            s -= m[k][j] * x[j];
        }
        x[k] = s / m[k][k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

// ---------------------------------------------------------------- sign function

/// `sign(T)` by Newton's iteration with determinant scaling; `None` if an iterate is
/// singular or it does not settle within 100 steps.
fn matrix_sign(mut z: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = z.nrows();
    for it in 0..100 {
        let lu = Lu::new(z.clone())?;
        let logdet: f64 = (0..n).map(|i| libm::log(lu.lu[(i, i)].abs())).sum();
        let mut inv = DMatrix::<f64>::identity(n, n);
        lu.solve_mut(&mut inv);
        if !finite(&inv) {
            return None;
        }
        // determinant scaling while far from convergence
        let c = if it < 20 { libm::exp(-logdet / n as f64) } else { 1.0 };
        let c = if c.is_finite() && c > 0.0 { c } else { 1.0 };
        let zn = (&z * c + inv / c) * 0.5;
        let d = (&zn - &z).norm();
        let zn_norm = zn.norm();
        z = zn;
        if !zn_norm.is_finite() {
            return None;
        }
        if d <= 1e-13 * zn_norm && it > 0 {
            return Some(z);
        }
    }
    Some(z).filter(finite)
}

/// Stable invariant subspace of `T` (2n × 2n) as `[I; X]` via the sign function.
fn sign_solution(t: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n2 = t.nrows();
    let n = n2 / 2;
    let w = matrix_sign(t)?;
    let mut lhs = DMatrix::<f64>::zeros(n2, n);
    let mut rhs = DMatrix::<f64>::zeros(n2, n);
    for i in 0..n2 {
        for j in 0..n {
            lhs[(i, j)] = w[(i, n + j)] + if i == n + j { 1.0 } else { 0.0 };
            rhs[(i, j)] = -(w[(i, j)] + if i == j { 1.0 } else { 0.0 });
        }
    }
    let qr = lhs.qr();
    let qtb = qr.q().tr_mul(&rhs);
    let mut x = qr.r().solve_upper_triangular(&qtb)?;
    symmetrize(&mut x);
    finite(&x).then_some(x)
}

// ---------------------------------------------------------------- cold starts

/// The parent's `Q + δI`, `δ = 1e-2‖Q‖_F + 1e-4/‖G‖_F`, with overflow-free norms.
fn delta_shift(q: &DMatrix<f64>, g: &DMatrix<f64>) -> DMatrix<f64> {
    let gn = frob(g);
    let delta = 1e-2 * frob(q) + if gn > 0.0 { 1e-4 / gn } else { 1e-4 };
    q + DMatrix::<f64>::identity(q.nrows(), q.nrows()) * delta
}

/// The parent's Cayley transform with `γ = 1.01·hypot(‖A‖_F, √‖G‖_F √‖Q‖_F)`, which does
/// not overflow when `‖G‖_F‖Q‖_F` would.
fn cayley(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let gamma = 1.01 * libm::hypot(frob(a), frob(g).sqrt() * frob(q).sqrt()).max(f64::MIN_POSITIVE.sqrt());
    cayley_with(a, g, q, gamma)
}

/// The standard-form data of a problem (module docs, "Reduction") and the map back.
struct Reduced {
    ah: DMatrix<f64>,
    g: DMatrix<f64>,
    qh: DMatrix<f64>,
    rho: f64,
}

fn reduce(pp: &Prepared<'_>) -> Result<Reduced> {
    let p = pp.p;
    let n = p.a.nrows();
    let m = p.b.ncols();
    let at = pp.e_solve(p.a.clone());
    let bt = pp.e_solve(p.b.clone());
    let mut st = match p.s {
        Some(s) => s.clone(),
        None => DMatrix::zeros(n, m),
    };
    let rt = p.r.clone();
    let mut qt = p.q.clone();
    let mut rho = 0.0;
    let mut rl = chol(&rt);
    if rl.is_none() && p.kind == Kind::Dare {
        // R must be positive semidefinite (singular allowed)
        let ev = nalgebra::SymmetricEigen::new(rt.clone()).eigenvalues;
        let rn = frob(&rt);
        if ev.iter().any(|&l| !(l >= -1e3 * f64::EPSILON * rn)) {
            return Err(Error::InvalidValue("r is not positive semidefinite (a DARE needs R ≥ 0; R may be singular)".into()));
        }
        let btb = bt.tr_mul(&bt);
        let nb = frob(&btb);
        let base = (frob(&p.q) + frob(&p.r)).max(f64::MIN_POSITIVE) / nb.max(1.0) + frob(&p.r) / nb;
        // R̃ = R + ρB̃ᵀB̃: ρ from the data's scale, larger if need be
        for f in [1.0, 1e2, 1e4] {
            if !(nb > 0.0) || !base.is_finite() {
                break;
            }
            let rh = base * f;
            let cand = &rt + &btb * rh;
            if let Some(l) = chol(&cand) {
                rho = rh;
                st += at.tr_mul(&bt) * rho;
                qt += at.tr_mul(&at) * rho;
                for i in 0..n {
                    qt[(i, i)] -= rho;
                }
                rl = Some(l);
                break;
            }
        }
    }
    let Some(l) = rl else {
        return Err(Error::InvalidValue(match p.kind {
            Kind::Care => "r is not positive definite (Cholesky factorisation failed)".into(),
            Kind::Dare => "r is singular and B (E⁻¹B for a descriptor E) does not have full column rank on \
                           its null space: R + BᵀXB is singular for every X"
                .into(),
        }));
    };
    let lbt = l.solve_lower_triangular(&bt.transpose()).ok_or_else(|| Error::InvalidValue("r is singular".into()))?;
    let mut g = lbt.tr_mul(&lbt);
    symmetrize(&mut g);
    let (ah, qh) = if st.iter().any(|&v| v != 0.0) {
        let ls = l.solve_lower_triangular(&st.transpose()).ok_or_else(|| Error::InvalidValue("r is singular".into()))?; // L⁻¹S̃ᵀ
        let ah = at - lbt.tr_mul(&ls); // Ã − B̃R̃⁻¹S̃ᵀ
        let mut qh = qt - ls.tr_mul(&ls);
        symmetrize(&mut qh);
        (ah, qh)
    } else {
        symmetrize(&mut qt);
        (at, qt)
    };
    if !finite(&ah) || !finite(&g) || !finite(&qh) {
        return Err(Error::NoStabilizingSolution(RiccatiFailure::Overflow, "the reduced data overflow float64".into()));
    }
    Ok(Reduced { ah, g, qh, rho })
}

fn sign_start(kind: Kind, rd: &Reduced) -> Option<DMatrix<f64>> {
    let n = rd.ah.nrows();
    let mut t = DMatrix::<f64>::zeros(2 * n, 2 * n);
    match kind {
        Kind::Care => {
            t.view_mut((0, 0), (n, n)).copy_from(&rd.ah);
            t.view_mut((0, n), (n, n)).copy_from(&(-&rd.g));
            t.view_mut((n, 0), (n, n)).copy_from(&(-&rd.qh));
            t.view_mut((n, n), (n, n)).copy_from(&(-rd.ah.transpose()));
            sign_solution(t)
        }
        Kind::Dare => {
            // L + M and L − M with L = [[A, 0], [−Q, I]], M = [[I, G], [0, Aᵀ]]
            let eye = DMatrix::<f64>::identity(n, n);
            let mut lpm = DMatrix::<f64>::zeros(2 * n, 2 * n);
            lpm.view_mut((0, 0), (n, n)).copy_from(&(&rd.ah + &eye));
            lpm.view_mut((0, n), (n, n)).copy_from(&rd.g);
            lpm.view_mut((n, 0), (n, n)).copy_from(&(-&rd.qh));
            lpm.view_mut((n, n), (n, n)).copy_from(&(rd.ah.transpose() + &eye));
            t.view_mut((0, 0), (n, n)).copy_from(&(&rd.ah - &eye));
            t.view_mut((0, n), (n, n)).copy_from(&(-&rd.g));
            t.view_mut((n, 0), (n, n)).copy_from(&(-&rd.qh));
            t.view_mut((n, n), (n, n)).copy_from(&(&eye - rd.ah.transpose()));
            let lu = Lu::new(lpm)?;
            lu.solve_mut(&mut t);
            sign_solution(t)
        }
    }
}

/// One cold solve without scaling: the starts in order, Newton on the original data.
fn cold(pp: &Prepared<'_>) -> Result<(DMatrix<f64>, f64, usize)> {
    let p = pp.p;
    let rd = reduce(pp)?;
    let n = p.a.nrows();
    let back = |y: DMatrix<f64>| {
        let mut z = y;
        for i in 0..n {
            z[(i, i)] += rd.rho;
        }
        pp.e_congruence(z)
    };
    let mut first: Option<RiccatiFailure> = None;
    let mut note = |cause: RiccatiFailure| {
        if first.is_none() {
            first = Some(cause);
        }
    };
    let mut worst_rel = None::<f64>;
    let try_start = |y: DMatrix<f64>, its: usize, worst: &mut Option<f64>| -> Option<(DMatrix<f64>, f64, usize)> {
        let x = back(y);
        if !finite(&x) {
            return None;
        }
        match pp.newton(x, GENERAL.max_cold) {
            Ok((x, rel, s)) => Some((x, rel, its + s)),
            Err(NewtonFail::NotConverged(rel)) => {
                *worst = Some(worst.map_or(rel, |w: f64| w.min(rel)));
                None
            }
            Err(NewtonFail::NotStabilising) => None,
        }
    };
    // a. SDA on the standard data
    let std_form = match p.kind {
        Kind::Dare => Some((rd.ah.clone(), rd.g.clone(), rd.qh.clone())),
        Kind::Care => cayley(&rd.ah, &rd.g, &rd.qh),
    };
    match std_form.map(|(a0, g0, h0)| sda(a0, g0, h0)) {
        Some(Ok((y, its))) => {
            if let Some(sol) = try_start(y, its, &mut worst_rel) {
                return Ok(sol);
            }
            note(RiccatiFailure::NotStabilising);
        }
        Some(Err(cause)) => note(cause),
        None => note(RiccatiFailure::CayleySingular),
    }
    // b. SDA on Q̂ + δI
    let qs = delta_shift(&rd.qh, &rd.g);
    let shifted = match p.kind {
        Kind::Dare => Some((rd.ah.clone(), rd.g.clone(), qs)),
        Kind::Care => cayley(&rd.ah, &rd.g, &qs),
    };
    if let Some(Ok((y, its))) = shifted.map(|(a0, g0, h0)| sda(a0, g0, h0)) {
        if let Some(sol) = try_start(y, its, &mut worst_rel) {
            return Ok(sol);
        }
    }
    // c. matrix sign function
    if let Some(y) = sign_start(p.kind, &rd) {
        if let Some(sol) = try_start(y, 0, &mut worst_rel) {
            return Ok(sol);
        }
    }
    if let Some(rel) = worst_rel {
        return Err(Error::NotConverged(format!(
            "Newton refinement stalled at relative residual {rel:.3e} (> {ACCEPT:.0e}), or float64 cannot \
             evaluate the residual that accurately (R + BᵀXB, or R, too ill-conditioned, or E so nearly singular that \
             the products with X lose the residual)"
        )));
    }
    Err(match first {
        Some(cause) => Error::NoStabilizingSolution(cause, describe(cause).into()),
        None => Error::NoStabilizingSolution(RiccatiFailure::NotStabilising, "no stabilising solution: no start was stabilising".into()),
    })
}

/// Largest and smallest nonzero magnitude over the data.
fn magnitudes(p: &Problem<'_>) -> (f64, f64) {
    let mut big = 0.0f64;
    let mut small = f64::INFINITY;
    let mut scan = |m: &DMatrix<f64>| {
        for &v in m.iter() {
            let a = v.abs();
            if a > 0.0 {
                big = big.max(a);
                small = small.min(a);
            }
        }
    };
    scan(p.a);
    scan(p.b);
    scan(&p.q);
    scan(&p.r);
    if let Some(s) = p.s {
        scan(s);
    }
    if let Some(e) = p.e {
        scan(e);
    }
    (big, small)
}

/// Solve a validated problem: warm start, cold starts, then scaling (module docs).
pub(super) fn solve(p: &Problem<'_>, x0: Option<&DMatrix<f64>>) -> Result<Solution<Dyn>> {
    let pp = Prepared::new(p)?;
    if let Some(x0) = x0 {
        let mut xs = x0.clone();
        symmetrize(&mut xs);
        if let Ok((x, residual, iterations)) = pp.newton(xs, MAX_WARM) {
            return Ok(Solution { x, residual, iterations });
        }
    }
    let err = match cold(&pp) {
        Ok((x, residual, iterations)) => return Ok(Solution { x, residual, iterations }),
        Err(e) => e,
    };
    let (big, small) = magnitudes(p);
    let extreme = big > 1e75 || small < 1e-75;
    if !extreme || matches!(err, Error::InvalidValue(_)) {
        return Err(err);
    }
    // Scaling Q, R, S by c scales X by c: balance ‖Q‖‖R‖ around 1.
    let qn = frob(&p.q);
    let rn = frob(&p.r);
    let mut tried = false;
    if qn > 0.0 && rn > 0.0 {
        let c = 2f64.powi((-(libm::log2(qn) + libm::log2(rn)) / 2.0).round().clamp(-1000.0, 1000.0) as i32);
        if c != 1.0 && c.is_finite() && c > 0.0 {
            tried = true;
            let sc = p.s.map(|s| s * c);
            let ps = Problem { kind: p.kind, a: p.a, b: p.b, q: &p.q * c, r: &p.r * c, s: sc.as_ref(), e: p.e };
            if finite(&ps.q) && finite(&ps.r) {
                if let Ok(pps) = Prepared::new(&ps) {
                    if let Ok((xs, _, its)) = cold(&pps) {
                        let x = &xs / c;
                        if finite(&x) {
                            if let Ok((x, rel, s)) = pp.newton(x, MAX_WARM) {
                                return Ok(Solution { x, residual: rel, iterations: its + s });
                            }
                        } else {
                            return Err(Error::NoStabilizingSolution(RiccatiFailure::Overflow, format!(
                                "the stabilising solution overflows float64 (it exists for the data scaled \
                                 by {c:e}, with entries up to {:.3e} there)",
                                xs.amax()
                            ).into()));
                        }
                    }
                }
            }
        }
    }
    let _ = tried;
    Err(match err {
        e @ (Error::NoStabilizingSolution(..) | Error::NotConverged(_)) => Error::NoStabilizingSolution(RiccatiFailure::Overflow, format!(
            "overflow: the stabilising solution or the solver's intermediate products overflow or underflow \
             float64 (the data have entries of magnitude {small:.3e} to {big:.3e}); the unscaled solve said: {e}"
        ).into()),
        e => e,
    })
}

