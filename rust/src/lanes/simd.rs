//! `L` independent `f64` values operated on together: the lane type of the Monte Carlo
//! lane engine.
//!
//! Every operation is the scalar IEEE operation applied lane by lane, written as a plain
//! loop over a `[f64; L]` array. Inlined into a function compiled for AVX2 or AVX-512
//! (`#[target_feature]`), LLVM turns each loop into one vector instruction; it never
//! reassociates or contracts floating-point operations (no fast-math, no FMA
//! contraction in Rust), so every lane computes bit for bit what the scalar code
//! computes for it.

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// `L` lanes of `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub(crate) struct F<const L: usize>(pub(crate) [f64; L]);

/// A lane mask: all bits set (`-1`) or clear (`0`) per lane, the form a vector compare
/// leaves in a register (a `bool` array would be packed to bytes and back).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub(crate) struct M<const L: usize>(pub(crate) [i64; L]);

impl<const L: usize> F<L> {
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> Self {
        F([x; L])
    }

    #[inline(always)]
    pub(crate) fn zero() -> Self {
        F([0.0; L])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = [0.0; L];
        for i in 0..L {
            r[i] = f(self.0[i]);
        }
        F(r)
    }

    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f64, f64) -> bool) -> M<L> {
        let mut r = [0i64; L];
        for i in 0..L {
            r[i] = -(f(self.0[i], o.0[i]) as i64);
        }
        M(r)
    }

    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        self.map(f64::abs)
    }

    #[inline(always)]
    pub(crate) fn is_finite(self) -> M<L> {
        self.abs().cmp(F::splat(f64::INFINITY), |a, b| a < b)
    }

    #[inline(always)]
    pub(crate) fn lt(self, o: Self) -> M<L> {
        self.cmp(o, |a, b| a < b)
    }

    #[inline(always)]
    pub(crate) fn le(self, o: Self) -> M<L> {
        self.cmp(o, |a, b| a <= b)
    }

    #[inline(always)]
    pub(crate) fn gt(self, o: Self) -> M<L> {
        self.cmp(o, |a, b| a > b)
    }

    #[inline(always)]
    pub(crate) fn ge(self, o: Self) -> M<L> {
        self.cmp(o, |a, b| a >= b)
    }

    #[inline(always)]
    pub(crate) fn eq(self, o: Self) -> M<L> {
        self.cmp(o, |a, b| a == b)
    }

    /// `f64::clamp` lane by lane (`lo ≤ hi`).
    #[inline(always)]
    pub(crate) fn clamp(self, lo: f64, hi: f64) -> Self {
        self.map(|x| x.clamp(lo, hi))
    }
}

impl<const L: usize> M<L> {
    #[inline(always)]
    pub(crate) fn splat(b: bool) -> Self {
        M([-(b as i64); L])
    }

    /// Lane `l` is set.
    #[inline(always)]
    pub(crate) fn get(self, l: usize) -> bool {
        self.0[l] != 0
    }

    #[inline(always)]
    pub(crate) fn set(&mut self, l: usize, b: bool) {
        self.0[l] = -(b as i64);
    }

    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        let mut r = 0;
        for i in 0..L {
            r |= self.0[i];
        }
        r != 0
    }

    #[inline(always)]
    pub(crate) fn all(self) -> bool {
        let mut r = -1;
        for i in 0..L {
            r &= self.0[i];
        }
        r != 0
    }

    /// `a` where the mask is set, `b` elsewhere.
    #[inline(always)]
    pub(crate) fn select(self, a: F<L>, b: F<L>) -> F<L> {
        let mut r = [0.0; L];
        for i in 0..L {
            r[i] = f64::from_bits((a.0[i].to_bits() & self.0[i] as u64) | (b.0[i].to_bits() & !self.0[i] as u64));
        }
        F(r)
    }

    /// Add 1 to `count[l]` for every set lane.
    #[inline(always)]
    pub(crate) fn count_into(self, count: &mut [u64; L]) {
        for i in 0..L {
            count[i] = count[i].wrapping_sub(self.0[i] as u64);
        }
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for F<L> {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: F<L>) -> F<L> {
                let mut r = [0.0; L];
                for i in 0..L {
                    r[i] = self.0[i] $op o.0[i];
                }
                F(r)
            }
        }
        impl<const L: usize> $tr<f64> for F<L> {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: f64) -> F<L> {
                let mut r = [0.0; L];
                for i in 0..L {
                    r[i] = self.0[i] $op o;
                }
                F(r)
            }
        }
        impl<const L: usize> $tr<F<L>> for f64 {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: F<L>) -> F<L> {
                let mut r = [0.0; L];
                for i in 0..L {
                    r[i] = self $op o.0[i];
                }
                F(r)
            }
        }
    };
}

binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl<const L: usize> Neg for F<L> {
    type Output = F<L>;
    #[inline(always)]
    fn neg(self) -> F<L> {
        self.map(|x| -x)
    }
}

impl<const L: usize> BitAnd for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn bitand(self, o: M<L>) -> M<L> {
        let mut r = [0i64; L];
        for i in 0..L {
            r[i] = self.0[i] & o.0[i];
        }
        M(r)
    }
}

impl<const L: usize> BitOr for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn bitor(self, o: M<L>) -> M<L> {
        let mut r = [0i64; L];
        for i in 0..L {
            r[i] = self.0[i] | o.0[i];
        }
        M(r)
    }
}

impl<const L: usize> Not for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn not(self) -> M<L> {
        let mut r = [0i64; L];
        for i in 0..L {
            r[i] = !self.0[i];
        }
        M(r)
    }
}

impl<const L: usize> crate::estimate::Real for F<L> {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F([x; L])
    }
}
