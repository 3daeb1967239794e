//! The adaptive LQG/LTR loop for square multivariable (`p × p`) plants — beyond the
//! paper's SISO study, within its theory (`docs/mimo.md`).
//!
//! The cheap-control gain (12) `Kc = -(HG)⁻¹HF` needs only a square, invertible `HG`,
//! and LTR is a statement about loop singular values; this module runs the whole
//! certainty-equivalence loop of [`crate::adaptive`] with matrix coefficients:
//!
//! - [`model`]: matrix polynomials (storage convention), the multivariable ARMAX (37)
//!   and state-space plants, the block observer-canonical form (38)-(39), the shift ↔
//!   delta map (42) entry by entry, the spectrum tests;
//! - the estimator is [`crate::estimate::Estimator`] with `p` channels: RLS / RPLR / RPEM
//!   with a common regressor — one covariance of size `d = p (na + nb + nc)` for all
//!   outputs and a `d × p` parameter matrix, shift and delta form;
//! - the controller is [`crate::adaptive::Controller`] with `Config::p` channels (its
//!   `p > 1` design kernels: the cheap-control gain with `HG = B̂1`, safeguarded on
//!   `σ_min` and the condition number of `B̂1`, the LQ gain with `R = ρI`, the CAREs
//!   with matrix weights, the transmission-zero test, the spectrum test of the sampled
//!   loop);
//! - the runs are [`crate::adaptive::simulate`] and [`crate::montecarlo::monte_carlo`]
//!   with a `p × p` plant ([`crate::plant::PlantSpec`]); the noise of seed `s` is `L w`
//!   with the single-channel loop's normal stream `w`.

pub mod model;

pub use model::{MimoArmaxPlant, MimoStateSpacePlant, MAX_CHANNELS};

#[cfg(test)]
mod tests;
