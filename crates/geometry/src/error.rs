//! Errors of the geometry crate.

use std::path::{Path, PathBuf};

/// What went wrong building a robot or evaluating it.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum GeometryError {
    /// A file could not be read.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
    /// A robot file is not valid TOML or has an unknown, missing or mistyped key.
    #[error("{path}: {message}")]
    Parse {
        /// The file (empty when parsed from a string).
        path: PathBuf,
        /// The parser's message, which names the key and line.
        message: String,
    },
    /// The thruster bench table is malformed.
    #[error("{path}: {message}")]
    Table {
        /// The table file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A thruster names a joint the robot does not have.
    #[error("thruster `{thruster}`: unknown joint `{joint}`")]
    UnknownJoint {
        /// The thruster.
        thruster: String,
        /// The joint name it gave.
        joint: String,
    },
    /// A thruster on a joint lacks a key that a jointed thruster needs.
    #[error("thruster `{thruster}`: missing key `{key}` (needed because it is on a joint)")]
    MissingKey {
        /// The thruster.
        thruster: String,
        /// The key.
        key: String,
    },
    /// A fixed thruster (no `joint`) was given a hinge key, which it would ignore.
    #[error("thruster `{thruster}`: `{key}` is given but the thruster has no `joint` (a fixed thruster has no hinge)")]
    HingeWithoutJoint {
        /// The thruster.
        thruster: String,
        /// The hinge key.
        key: String,
    },
    /// A vector is non-finite, or zero where a direction is needed.
    #[error("thruster `{thruster}`: `{key}` must be finite (and non-zero for a direction)")]
    BadVector {
        /// The thruster.
        thruster: String,
        /// The key.
        key: String,
    },
    /// A joint's limits are inconsistent.
    #[error("joint `{joint}`: {reason}")]
    InvalidJoint {
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// Two joints or two thrusters share a name, so a reference to it would be ambiguous.
    #[error("{kind} name `{name}` is used twice")]
    DuplicateName {
        /// `joint` or `thruster`.
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// The robot has no thrusters.
    #[error("the robot has no thrusters")]
    NoThrusters,
    /// Wrong number of joint angles.
    #[error("expected {expected} joint angles, got {got}")]
    AngleCount {
        /// The robot's joint count.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A joint angle is non-finite or outside its limits.
    #[error(
        "joint `{joint}`: angle {} deg is outside [{}, {}] deg",
        readable(*value_deg), readable(*min_deg), readable(*max_deg)
    )]
    AngleOutOfRange {
        /// The joint.
        joint: String,
        /// The angle given (deg).
        value_deg: f64,
        /// Lower limit (deg).
        min_deg: f64,
        /// Upper limit (deg).
        max_deg: f64,
    },
}

/// Degrees converted from radians, rounded to 1e-12 so that 30 deg prints as 30, not as
/// 29.999999999999996, while an angle just past a limit still shows how far past.
fn readable(deg: f64) -> f64 {
    (deg * 1e12).round() / 1e12
}

impl GeometryError {
    /// Names the file in an error that came from parsing its text.
    pub(crate) fn in_file(self, file: &Path) -> Self {
        match self {
            Self::Parse { message, .. } => Self::Parse {
                path: file.to_path_buf(),
                message,
            },
            Self::Io { .. } | Self::Table { .. } => self,
            other => Self::Parse {
                path: file.to_path_buf(),
                message: other.to_string(),
            },
        }
    }
}
