//! lqgltr — adaptive LQG control with loop transfer recovery (LTR).
//!
//! Sign convention (`docs/conventions.md`, stated once): the control law is `u = Kc x̂` with the
//! minus sign inside `Kc` (eq. (12): `Kc = -(HG)^-1 HF`, eq. (33):
//! `Kc = -(1/ρ) BᵀP`); compensators are reported as `u = -K(z) y`, so that
//! recovery reads `G·K = Φ`.
//!
//! The map:
//! - [`error`]    one error enum, no pyo3 in it
//! - [`riccati`]  DARE / CARE by structure-preserving doubling + Newton, warm start, residuals
//! - [`riccati::small`] warm DARE / CARE for n = 2, m = 1 in closed form (the LQ loop's size)
//! - [`estimate`]  on-line RLS / RPLR / RPEM, shift and delta (42) regressors, U-D covariance
//! - [`kalman`]   Kalman gains (4), (5), (8) and their delta form (21)-(22)
//! - [`plant`]    ARMAX (37) and state-space plants driven by the loop
//! - [`adaptive`] the per-sample certainty-equivalence loop, safeguards, statistics
//! - [`mimo`]     the same loop for square multivariable plants (`docs/mimo.md`)
//! - [`montecarlo`] seeds in parallel (rayon), thread-count independent
//! - [`lanes`]    Monte Carlo seeds in SIMD lanes (AVX2 / AVX-512, chosen at run time)
//! - [`poly`]     the polynomial toolbox: stability tests (Schur–Cohn, Routh), affine
//!   substitution, the shift ↔ delta map of eq. (42)
//! - [`rng`]      seedable portable noise (xoshiro256++, polar normals)
//! - [`sampling`] continuous plant → sampled model (ZOH, `det(zI - F)`, Markov parameters, left fractions)
//!   with a fixed order of operations: the same bits on every CPU
//! - [`state`]    versioned state of the controllers and the estimators, single- and multivariable:
//!   the pickling blob and the flat `f64` state vector, both from one `serde` derive
//! - `flat`       the `serde` serializer / deserializer of flat `f64` state vectors
//! - `capi`       the C ABI of the adaptive controller (feature `capi`; `include/lqgltr.h`)
//! - `py/`        the only place that knows Python (feature `python`)

// Two lints this crate turns off, each for a reason:
// - `!(x > 0.0)` is how the checks reject NaN together with the out-of-range values
//   (every comparison with NaN is false); a `partial_cmp` would hide that intent;
// - the numeric kernels index several arrays with the subscripts of the equations they
//   implement (`r[i] -= m[i * n + j] * x[j]`); iterator chains would hide the subscripts.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![allow(clippy::needless_range_loop)]

pub mod adaptive;
#[cfg(any(feature = "capi", test))]
pub mod capi;
pub mod error;
pub mod estimate;
mod flat;
pub mod kalman;
pub mod lanes;
pub mod mimo;
pub mod montecarlo;
pub mod plant;
pub mod poly;
pub mod riccati;
pub mod rng;
pub mod sampling;
pub mod state;

#[cfg(test)]
mod proptests;

#[cfg(feature = "python")]
mod py;

pub use error::{Error, Result};
