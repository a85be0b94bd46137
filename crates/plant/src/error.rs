//! Errors of the plant crate.

/// What went wrong building or stepping the plant, the joints or the disturbances.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PlantError {
    /// A parameter is out of its valid range.
    #[error("parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter (key name as in the scenario file).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// An input (wrench, state, command) holds NaN or infinity.
    #[error("`{what}` is not finite")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// A time step or duration is not finite and positive.
    #[error("time step {dt_s} s must be finite and > 0")]
    InvalidTimeStep {
        /// The offending step (s).
        dt_s: f64,
    },
    /// A slice has the wrong length.
    #[error("`{what}`: expected {expected} values, got {got}")]
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A joint angle lies outside the joint's limits.
    #[error("joint {joint}: angle {angle_rad} rad outside [{min_rad}, {max_rad}]")]
    AngleOutOfRange {
        /// Joint index.
        joint: usize,
        /// The angle (rad).
        angle_rad: f64,
        /// Lower limit (rad).
        min_rad: f64,
        /// Upper limit (rad).
        max_rad: f64,
    },
}
