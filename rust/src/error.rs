//! One error type for the whole core. No pyo3 here: `py/` maps each variant to
//! a typed Python exception (`lqgltr.errors`).

/// Everything the numerical core can refuse or fail at.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An argument has the wrong shape or the shapes do not fit together.
    #[error("{0}")]
    Shape(String),
    /// An argument holds NaN or infinity.
    #[error("{0}")]
    NonFinite(String),
    /// An argument is out of its domain (`Ts <= 0`, `R` not positive definite,
    /// forgetting factor outside (0, 1], ...).
    #[error("{0}")]
    InvalidValue(String),
    /// The Riccati equation has no stabilising solution (unit-circle /
    /// imaginary-axis eigenvalues of the pencil, unstabilisable or undetectable data).
    #[error("{0}")]
    NoStabilizingSolution(String),
    /// An iteration did not converge within its budget.
    #[error("{0}")]
    NotConverged(String),
    /// A matrix that must be inverted is singular (e.g. `det(HG) = 0` in eq. (12)).
    #[error("{0}")]
    Singular(String),
    /// A long run was interrupted (Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

pub type Result<T> = std::result::Result<T, Error>;
