//! Plants that the adaptive loop drives: the discrete single-channel [`ArmaxPlant`]
//! and [`StateSpacePlant`], their `p × p` counterparts [`MimoArmaxPlant`] and
//! [`MimoStateSpacePlant`] (sampled loop, [`crate::adaptive::simulate`]), and the
//! [`ContinuousPlant`] of the hybrid simulation ([`crate::adaptive::simulate_hybrid`]).
//!
//! The plants take the noise sample `e[t]` from outside (a seeded [`Rng`] or a
//! user-supplied array), so that a run can be reproduced sample for sample.
//!
//! [`Rng`]: crate::rng::Rng

use nalgebra::{DMatrix, DVector};

pub use crate::mimo::model::{MimoArmaxPlant, MimoStateSpacePlant};
pub use crate::schedule::Scheduled;
use crate::{Error, Result};

/// Anything the loop can drive: `p` outputs per sample from the past inputs and the
/// current noise vector (`p` inputs = `p` outputs; `p = 1` for the single-channel
/// plants, whose [`Plant::p`] is the constant 1, so that the loop generic in the plant
/// is compiled for one channel).
pub trait Plant: Send {
    /// The number of channels `p`.
    fn p(&self) -> usize;
    /// Output `y[t]` (length `p`), given the noise `e[t]` (length `p`); the inputs up to
    /// `u[t-1]` were pushed before.
    fn output(&mut self, e: &[f64], y: &mut [f64]);
    /// Record the input `u[t]` (length `p`) applied after `y[t]` was measured.
    fn push_input(&mut self, u: &[f64]);
}

fn check_finite(name: &str, v: &[f64]) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite(format!("plant coefficients {name} contain NaN or infinity")))
    }
}

/// ARMAX plant, eq. (37): `A(q⁻¹) y[t] = B(q⁻¹) u[t] + C(q⁻¹) e[t]` with
/// `A = 1 + a1 q⁻¹ + …`, `B = b1 q⁻¹ + …`, `C = 1 + c1 q⁻¹ + …`.
#[derive(Clone, Debug)]
pub struct ArmaxPlant {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    // past values, newest first: ys[0] = y[t-1], us[0] = u[t-1], es[0] = e[t-1]
    ys: Vec<f64>,
    us: Vec<f64>,
    es: Vec<f64>,
}

#[inline]
fn push_front(buf: &mut [f64], v: f64) {
    // an element-wise shift of a fixed length for the few coefficients of a plant: LLVM
    // turns a runtime-length shift loop into a call of memmove (as `copy_within` is)
    #[inline(always)]
    fn fixed<const K: usize>(buf: &mut [f64], v: f64) {
        let b: &mut [f64; K] = buf.try_into().unwrap();
        for i in (1..K).rev() {
            b[i] = b[i - 1];
        }
        b[0] = v;
    }
    match buf.len() {
        0 => {}
        1 => buf[0] = v,
        2 => fixed::<2>(buf, v),
        3 => fixed::<3>(buf, v),
        4 => fixed::<4>(buf, v),
        5 => fixed::<5>(buf, v),
        n => {
            buf.copy_within(0..n - 1, 1);
            buf[0] = v;
        }
    }
}

impl ArmaxPlant {
    /// A plant at rest (all past data zero).
    pub fn new(a: &[f64], b: &[f64], c: &[f64]) -> Result<Self> {
        check_finite("a", a)?;
        check_finite("b", b)?;
        check_finite("c", c)?;
        if b.is_empty() {
            return Err(Error::Shape("plant polynomial b must have at least one coefficient".into()));
        }
        Ok(ArmaxPlant {
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            ys: vec![0.0; a.len()],
            us: vec![0.0; b.len()],
            es: vec![0.0; c.len()],
        })
    }

    /// The coefficients `(a, b, c)` of (37).
    pub fn coefficients(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.a, &self.b, &self.c)
    }

    /// The past data `(y, u, e)`, newest first (`y[t-1], y[t-2], …`).
    pub fn past(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.ys, &self.us, &self.es)
    }
}

impl ArmaxPlant {
    /// Output `y[t]`, given the noise `e[t]`; the inputs up to `u[t-1]` were pushed before.
    #[inline]
    pub fn output1(&mut self, e: f64) -> f64 {
        // eq. (37) solved for y[t]
        let mut y = e;
        for (ai, yi) in self.a.iter().zip(&self.ys) {
            y -= ai * yi;
        }
        for (bi, ui) in self.b.iter().zip(&self.us) {
            y += bi * ui;
        }
        for (ci, ei) in self.c.iter().zip(&self.es) {
            y += ci * ei;
        }
        push_front(&mut self.ys, y);
        push_front(&mut self.es, e);
        y
    }

    /// Record the input `u[t]` applied after `y[t]` was measured.
    #[inline]
    pub fn push_input1(&mut self, u: f64) {
        push_front(&mut self.us, u);
    }
}

impl crate::schedule::Retune for ArmaxPlant {
    fn coefficients_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        (&mut self.a, &mut self.b, &mut self.c)
    }
}

/// The single-channel plants as `p = 1` plants of the loop.
macro_rules! one_channel {
    ($t:ty) => {
        impl Plant for $t {
            #[inline(always)]
            fn p(&self) -> usize {
                1
            }
            #[inline(always)]
            fn output(&mut self, e: &[f64], y: &mut [f64]) {
                y[0] = self.output1(e[0]);
            }
            #[inline(always)]
            fn push_input(&mut self, u: &[f64]) {
                self.push_input1(u[0]);
            }
        }
    };
}
one_channel!(ArmaxPlant);
one_channel!(StateSpacePlant);

/// Discrete state-space plant in innovation-like form,
/// `x[t+1] = F x[t] + G u[t] + K e[t]`, `y[t] = H x[t] + e[t]` (SISO), e.g. the
/// ZOH discretisation of a continuous plant (done in Python with SciPy) with
/// noise entering through `K` (`K = 0`: white measurement noise only).
#[derive(Clone, Debug)]
pub struct StateSpacePlant {
    n: usize,
    f: Vec<f64>, // row-major n×n
    g: Vec<f64>,
    h: Vec<f64>,
    k: Vec<f64>,
    x: Vec<f64>,
    xn: Vec<f64>,
    e_prev: f64,
}

impl StateSpacePlant {
    /// `f` row-major `n×n`; `g`, `h`, `k` of length `n`; state starts at zero.
    pub fn new(f: &[f64], g: &[f64], h: &[f64], k: &[f64]) -> Result<Self> {
        let n = g.len();
        if n == 0 || f.len() != n * n || h.len() != n || k.len() != n {
            return Err(Error::Shape(format!(
                "state-space plant: F must be n×n and G, H, K of length n (got F with {} entries, G {}, H {}, K {})",
                f.len(),
                g.len(),
                h.len(),
                k.len()
            )));
        }
        for (name, v) in [("F", f), ("G", g), ("H", h), ("K", k)] {
            check_finite(name, v)?;
        }
        Ok(StateSpacePlant {
            n,
            f: f.to_vec(),
            g: g.to_vec(),
            h: h.to_vec(),
            k: k.to_vec(),
            x: vec![0.0; n],
            xn: vec![0.0; n],
            e_prev: 0.0,
        })
    }

    /// `(F, G, H, K)`, `F` row-major.
    pub fn matrices(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        (&self.f, &self.g, &self.h, &self.k)
    }

    /// The state `x[t]` and the last noise sample `e[t-1]`.
    pub fn state(&self) -> (&[f64], f64) {
        (&self.x, self.e_prev)
    }
}

impl StateSpacePlant {
    /// Output `y[t]`, given the noise `e[t]`; the input up to `u[t-1]` was pushed before.
    #[inline]
    pub fn output1(&mut self, e: f64) -> f64 {
        self.e_prev = e;
        self.h.iter().zip(&self.x).map(|(h, x)| h * x).sum::<f64>() + e
    }

    /// Record the input `u[t]` applied after `y[t]` was measured.
    #[inline]
    pub fn push_input1(&mut self, u: f64) {
        let n = self.n;
        for i in 0..n {
            let row = &self.f[i * n..(i + 1) * n];
            let fx: f64 = row.iter().zip(&self.x).map(|(f, x)| f * x).sum();
            self.xn[i] = fx + self.g[i] * u + self.k[i] * self.e_prev;
        }
        std::mem::swap(&mut self.x, &mut self.xn);
    }
}

/// A continuous plant of `p` channels, `ẋ = A x + B u`, `y = C x` (`B` `n × p`, `C`
/// `p × n`), for the hybrid simulation.
#[derive(Clone, Debug)]
pub struct ContinuousPlant {
    a: DMatrix<f64>,
    /// The columns of `B`.
    b: Vec<DVector<f64>>,
    /// The rows of `C`.
    c: Vec<DVector<f64>>,
}

impl ContinuousPlant {
    /// A single-channel plant: `a` row-major `n×n`, `b` and `c` of length `n`.
    pub fn new(a: &[f64], b: &[f64], c: &[f64]) -> Result<Self> {
        Self::with_channels(1, a, b, c)
    }

    /// A plant of `p` channels: `a` row-major `n×n`, `b` row-major `n×p`, `c` row-major
    /// `p×n`.
    pub fn with_channels(p: usize, a: &[f64], b: &[f64], c: &[f64]) -> Result<Self> {
        crate::mimo::model::check_channels(p)?;
        let n = b.len() / p;
        if n == 0 || b.len() != n * p || a.len() != n * n || c.len() != p * n {
            return Err(Error::Shape(format!(
                "continuous plant: A must be n×n, B n×p and C p×n (p = {p}; got A with {} entries, B {}, C {})",
                a.len(),
                b.len(),
                c.len()
            )));
        }
        if a.iter().chain(b).chain(c).any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("continuous plant matrices contain NaN or infinity".into()));
        }
        Ok(ContinuousPlant {
            a: DMatrix::from_row_slice(n, n, a),
            b: (0..p).map(|j| DVector::from_iterator(n, (0..n).map(|i| b[i * p + j]))).collect(),
            c: c.chunks_exact(n).map(DVector::from_column_slice).collect(),
        })
    }

    /// State dimension.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }

    /// The number of channels.
    pub fn p(&self) -> usize {
        self.c.len()
    }

    /// `ẋ = A x + B u` (`u`: `p` values), `B u` a column at a time.
    #[inline]
    pub fn derivative(&self, x: &DVector<f64>, u: &[f64]) -> DVector<f64> {
        let mut dx = &self.a * x;
        for (bj, uj) in self.b.iter().zip(u) {
            dx += bj * *uj;
        }
        dx
    }

    /// `y = C x` (noise-free, `p` values).
    #[inline]
    pub fn output(&self, x: &DVector<f64>, y: &mut [f64]) {
        for (yi, ci) in y.iter_mut().zip(&self.c) {
            *yi = ci.dot(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn armax_plant_matches_difference_equation() {
        let (a, b, c) = ([-1.2, 0.4], [0.1, 0.07], [0.5]);
        let mut p = ArmaxPlant::new(&a, &b, &c).unwrap();
        let e: Vec<f64> = (0..50).map(|t| ((t * 7919) % 13) as f64 / 13.0 - 0.5).collect();
        let u: Vec<f64> = (0..50).map(|t| ((t * 104729) % 11) as f64 / 11.0 - 0.5).collect();
        let mut y = vec![0.0; 50];
        for t in 0..50 {
            y[t] = p.output1(e[t]);
            p.push_input1(u[t]);
        }
        let at = |v: &Vec<f64>, i: isize| if i < 0 { 0.0 } else { v[i as usize] };
        for t in 0..50isize {
            let direct = -a[0] * at(&y, t - 1) - a[1] * at(&y, t - 2) + b[0] * at(&u, t - 1)
                + b[1] * at(&u, t - 2)
                + e[t as usize]
                + c[0] * at(&e, t - 1);
            assert!((direct - y[t as usize]).abs() < 1e-14);
        }
    }

    #[test]
    fn state_space_plant_in_observer_form_equals_armax() {
        // innovation form (38)-(39) of the ARMAX plant above: F = [[-a1, 1], [-a2, 0]], g = b, k = c - a
        let (a, b, c) = ([-1.2, 0.4], [0.1, 0.07], [0.5, 0.0]);
        let f = [-a[0], 1.0, -a[1], 0.0];
        let k = [c[0] - a[0], c[1] - a[1]];
        let mut ss = StateSpacePlant::new(&f, &b, &[1.0, 0.0], &k).unwrap();
        let mut ar = ArmaxPlant::new(&a, &b, &c).unwrap();
        for t in 0..100 {
            let e = ((t * 31) % 17) as f64 / 17.0 - 0.5;
            let u = ((t * 13) % 7) as f64 / 7.0 - 0.5;
            let (y1, y2) = (ss.output1(e), ar.output1(e));
            assert!((y1 - y2).abs() < 1e-12, "t={t}: {y1} vs {y2}");
            ss.push_input1(u);
            ar.push_input1(u);
        }
    }

    #[test]
    fn bad_plants_are_refused() {
        assert!(matches!(ArmaxPlant::new(&[f64::NAN], &[1.0], &[]), Err(Error::NonFinite(_))));
        assert!(matches!(ArmaxPlant::new(&[0.5], &[], &[]), Err(Error::Shape(_))));
        assert!(matches!(StateSpacePlant::new(&[1.0], &[1.0, 2.0], &[1.0], &[0.0]), Err(Error::Shape(_))));
        assert!(matches!(ContinuousPlant::new(&[1.0, 0.0], &[1.0], &[1.0]), Err(Error::Shape(_))));
        assert!(matches!(ContinuousPlant::new(&[f64::INFINITY], &[1.0], &[1.0]), Err(Error::NonFinite(_))));
    }
}

/// A plant description that can be cloned fresh for every run (Monte Carlo), of any
/// number of channels.
#[derive(Clone, Debug)]
pub enum PlantSpec {
    /// A single-channel ARMAX plant (37).
    Armax(ArmaxPlant),
    /// A single-channel state-space plant.
    StateSpace(StateSpacePlant),
    /// A `p × p` ARMAX plant.
    MimoArmax(MimoArmaxPlant),
    /// A `p × p` state-space plant.
    MimoStateSpace(MimoStateSpacePlant),
    /// A single-channel ARMAX plant whose coefficients follow a schedule.
    ScheduledArmax(Scheduled<ArmaxPlant>),
    /// A `p × p` ARMAX plant whose coefficients follow a schedule.
    ScheduledMimoArmax(Scheduled<MimoArmaxPlant>),
}

impl PlantSpec {
    /// The number of channels `p`.
    pub fn p(&self) -> usize {
        match self {
            PlantSpec::Armax(_) | PlantSpec::StateSpace(_) | PlantSpec::ScheduledArmax(_) => 1,
            PlantSpec::MimoArmax(q) => q.p(),
            PlantSpec::MimoStateSpace(q) => q.p(),
            PlantSpec::ScheduledMimoArmax(q) => q.p(),
        }
    }
}

/// Dispatch per sample; the runs of the package bind the plant's own type instead
/// (`with_plant!`, each kind of plant its own loop).
impl Plant for PlantSpec {
    fn p(&self) -> usize {
        PlantSpec::p(self)
    }
    fn output(&mut self, e: &[f64], y: &mut [f64]) {
        match self {
            PlantSpec::Armax(q) => q.output(e, y),
            PlantSpec::StateSpace(q) => q.output(e, y),
            PlantSpec::MimoArmax(q) => q.output(e, y),
            PlantSpec::MimoStateSpace(q) => q.output(e, y),
            PlantSpec::ScheduledArmax(q) => q.output(e, y),
            PlantSpec::ScheduledMimoArmax(q) => q.output(e, y),
        }
    }
    fn push_input(&mut self, u: &[f64]) {
        match self {
            PlantSpec::Armax(q) => q.push_input(u),
            PlantSpec::StateSpace(q) => q.push_input(u),
            PlantSpec::MimoArmax(q) => q.push_input(u),
            PlantSpec::MimoStateSpace(q) => q.push_input(u),
            PlantSpec::ScheduledArmax(q) => q.push_input(u),
            PlantSpec::ScheduledMimoArmax(q) => q.push_input(u),
        }
    }
}

/// `$body` with `$plant` bound to a fresh copy of the plant of `$spec`, as its own
/// type: the loop compiled for each kind of plant (for one channel, at `p = 1`).
macro_rules! with_plant {
    ($spec:expr, |$plant:ident| $body:expr) => {
        match $spec {
            $crate::plant::PlantSpec::Armax(q) => {
                let mut $plant = q.clone();
                $body
            }
            $crate::plant::PlantSpec::StateSpace(q) => {
                let mut $plant = q.clone();
                $body
            }
            $crate::plant::PlantSpec::MimoArmax(q) => {
                let mut $plant = q.clone();
                $body
            }
            $crate::plant::PlantSpec::MimoStateSpace(q) => {
                let mut $plant = q.clone();
                $body
            }
            $crate::plant::PlantSpec::ScheduledArmax(q) => {
                let mut $plant = q.clone();
                $body
            }
            $crate::plant::PlantSpec::ScheduledMimoArmax(q) => {
                let mut $plant = q.clone();
                $body
            }
        }
    };
}
pub(crate) use with_plant;
