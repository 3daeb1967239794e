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
    /// imaginary-axis eigenvalues of the pencil, unstabilisable or undetectable data):
    /// the cause and the message (static where it can be, so that a solve that fails
    /// inside the loop allocates nothing).
    #[error("{1}")]
    NoStabilizingSolution(RiccatiFailure, std::borrow::Cow<'static, str>),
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

/// Why a Riccati solver found no stabilising solution, carried by
/// [`Error::NoStabilizingSolution`] next to its message: the solvers tell causes apart
/// by it, never by the message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiccatiFailure {
    /// `I + G_kH_k` became singular in a doubling step.
    DoublingSingular,
    /// The doubling iteration diverged: its iterates overflow float64 (unstabilisable or
    /// undetectable data, or a solution that overflows).
    DoublingDiverged,
    /// The doubling iteration did not converge within its budget of doublings.
    DoublingNoConvergence,
    /// The Cayley transform of the CARE is singular.
    CayleySingular,
    /// The iteration converged to a non-stabilising solution, or no start was stabilising.
    NotStabilising,
    /// The data after their reduction, the solution or the solver's intermediate products
    /// overflow or underflow float64.
    Overflow,
}

impl RiccatiFailure {
    /// An overflow diagnosis: [`Self::Overflow`], or the divergence of the doubling
    /// iteration, whose iterates overflow.
    pub fn is_overflow(self) -> bool {
        matches!(self, Self::Overflow | Self::DoublingDiverged)
    }
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;
