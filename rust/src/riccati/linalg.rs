//! Small dense linear algebra of the Riccati solvers, generic over the nalgebra
//! dimension (no allocation for fixed sizes): LU with partial pivoting, the symmetric
//! part, finiteness.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};

/// LU factorisation with partial pivoting, generic over the dimension.
pub(super) struct Lu<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    pub(super) lu: OMatrix<f64, D, D>,
    piv: OVector<usize, D>,
}

impl<D: Dim> Lu<D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    /// `None` when a pivot is exactly zero or non-finite.
    pub(super) fn new(mut a: OMatrix<f64, D, D>) -> Option<Self> {
        let (d, _) = a.shape_generic();
        let n = d.value();
        let mut piv = OVector::<usize, D>::from_element_generic(d, U1, 0);
        for k in 0..n {
            let mut p = k;
            let mut best = a[(k, k)].abs();
            for i in k + 1..n {
                let v = a[(i, k)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return None;
            }
            piv[k] = p;
            if p != k {
                a.swap_rows(k, p);
            }
            let inv = 1.0 / a[(k, k)];
            for i in k + 1..n {
                a[(i, k)] *= inv;
            }
            for j in k + 1..n {
                let akj = a[(k, j)];
                if akj != 0.0 {
                    for i in k + 1..n {
                        let l = a[(i, k)];
                        a[(i, j)] -= l * akj;
                    }
                }
            }
        }
        Some(Lu { lu: a, piv })
    }

    /// `B ← A⁻¹B`.
    pub(super) fn solve_mut<C: Dim>(&self, b: &mut OMatrix<f64, D, C>)
    where
        DefaultAllocator: Allocator<D, C>,
    {
        let n = self.lu.nrows();
        let nc = b.ncols();
        for k in 0..n {
            let p = self.piv[k];
            if p != k {
                b.swap_rows(k, p);
            }
        }
        for c in 0..nc {
            // L y = b (unit lower)
            for k in 0..n {
                let bk = b[(k, c)];
                if bk != 0.0 {
                    for i in k + 1..n {
                        b[(i, c)] -= self.lu[(i, k)] * bk;
                    }
                }
            }
            // U x = y
            for k in (0..n).rev() {
                let xk = b[(k, c)] / self.lu[(k, k)];
                b[(k, c)] = xk;
                for i in 0..k {
                    b[(i, c)] -= self.lu[(i, k)] * xk;
                }
            }
        }
    }

    /// `B ← A⁻ᵀB`.
    pub(super) fn solve_tr_mut<C: Dim>(&self, b: &mut OMatrix<f64, D, C>)
    where
        DefaultAllocator: Allocator<D, C>,
    {
        let n = self.lu.nrows();
        let nc = b.ncols();
        for c in 0..nc {
            // Uᵀ y = b
            for k in 0..n {
                let mut s = b[(k, c)];
                for i in 0..k {
                    s -= self.lu[(i, k)] * b[(i, c)];
                }
                b[(k, c)] = s / self.lu[(k, k)];
            }
            // Lᵀ z = y
            for k in (0..n).rev() {
                let mut s = b[(k, c)];
                for i in k + 1..n {
                    s -= self.lu[(i, k)] * b[(i, c)];
                }
                b[(k, c)] = s;
            }
        }
        for k in (0..n).rev() {
            let p = self.piv[k];
            if p != k {
                b.swap_rows(k, p);
            }
        }
    }
}

pub(super) fn symmetrize<D: Dim>(m: &mut OMatrix<f64, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = m.nrows();
    for j in 0..n {
        for i in j + 1..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

pub(super) fn all_finite<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> bool
where
    DefaultAllocator: Allocator<R, C>,
{
    m.iter().all(|v| v.is_finite())
}

