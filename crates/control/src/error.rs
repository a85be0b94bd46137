//! Errors of the control crate.

/// What went wrong building or running a controller, path or guidance law.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ControlError {
    /// A gain, setting or path parameter is out of its valid range.
    #[error("parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter (key name as in the scenario file).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// An input (measurement, reference, position) holds NaN or infinity.
    #[error("`{what}` is not finite")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// A time step is not finite and positive.
    #[error("time step {dt_s} s must be finite and > 0")]
    InvalidTimeStep {
        /// The offending step (s).
        dt_s: f64,
    },
    /// A waypoint path needs at least two points.
    #[error("a waypoint path needs at least 2 points, got {got}")]
    TooFewWaypoints {
        /// Number of points given.
        got: usize,
    },
    /// Two consecutive waypoints coincide (or a point is non-finite).
    #[error("waypoint leg {leg} has zero length or a non-finite point")]
    DegenerateLeg {
        /// Index of the leg (from point `leg` to point `leg + 1`).
        leg: usize,
    },
    /// The path tangent `p'(s)` is zero or non-finite, so no path frame exists there.
    #[error("path tangent is zero or non-finite at parameter {parameter}")]
    DegenerateTangent {
        /// The path parameter.
        parameter: f64,
    },
}

/// `Ok` when `value` is finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// `Ok` when `value` is finite and >= 0.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// `Ok` when `dt_s` is finite and > 0.
pub(crate) fn time_step(dt_s: f64) -> Result<(), ControlError> {
    if dt_s.is_finite() && dt_s > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidTimeStep { dt_s })
    }
}
