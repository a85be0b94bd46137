//! Errors of the oracle.

use rauv_allocator::ConfigError;

/// Why the oracle could not be set up or run.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum OracleError {
    /// The allocator settings it takes its weights and sample time from are invalid.
    #[error("allocator settings: {0}")]
    Allocator(#[from] ConfigError),
    /// An oracle setting is out of its valid range.
    #[error("oracle setting `{name}` = {value}: {reason}")]
    InvalidSetting {
        /// The setting's field name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What a valid value is.
        reason: &'static str,
    },
    /// The demand sequence is empty.
    #[error("the demand sequence is empty")]
    EmptyHorizon,
    /// A demand component is NaN or infinite.
    #[error("demand at sample {sample}, component {component}: {value} is not finite")]
    NonFiniteDemand {
        /// Sample index (from 0).
        sample: usize,
        /// Wrench component (0..6: Fx, Fy, Fz, Tx, Ty, Tz).
        component: usize,
        /// The value.
        value: f64,
    },
    /// A start schedule does not have one finite angle per joint and sample.
    #[error("start `{label}`: {reason}")]
    BadStart {
        /// The start's label.
        label: String,
        /// What is wrong.
        reason: String,
    },
    /// The allocator settings leave wrench rows out (`controlled_dofs`), which the
    /// oracle's sample problem does not.
    #[error(
        "allocator setting `controlled_dofs` leaves degrees of freedom out: the oracle \
         allocates all six"
    )]
    ReducedDofs,
    /// The thrust solve at fixed angles did not reach its optimum.
    #[error("the thrust solve at sample {sample} did not converge in {iterations} iterations")]
    ThrustSolve {
        /// Sample index (from 0).
        sample: usize,
        /// Iterations run.
        iterations: usize,
    },
}
