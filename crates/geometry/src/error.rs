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
    #[error("{path}: {reason}")]
    Table {
        /// The table file.
        path: PathBuf,
        /// What is wrong.
        reason: ThrusterError,
    },
    /// A thruster model built in code is invalid.
    #[error("thruster model: {0}")]
    Thruster(#[from] ThrusterError),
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
    /// A joint's reference angle (at which its thrusters' poses are given) is outside its
    /// limits.
    #[error(
        "joint `{joint}`: reference angle {} deg is outside [{}, {}] deg",
        readable(*reference_deg), readable(*min_deg), readable(*max_deg)
    )]
    ReferenceOutOfRange {
        /// The joint.
        joint: String,
        /// The reference angle (deg).
        reference_deg: f64,
        /// Lower limit (deg).
        min_deg: f64,
        /// Upper limit (deg).
        max_deg: f64,
    },
    /// Two joints or two thrusters share a name, so a reference to it would be ambiguous.
    #[error("{kind} name `{name}` is used twice")]
    DuplicateName {
        /// `joint` or `thruster`.
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// A thruster model key of a robot file is missing, out of place or out of range.
    #[error("{section}: `{key}`: {reason}")]
    ModelKey {
        /// `thruster_model` or `thruster `NAME``.
        section: String,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// [`crate::Robot::new`] was given a number of thruster models other than one per
    /// thruster.
    #[error("{models} thruster models for {thrusters} thrusters: give one per thruster")]
    ModelCount {
        /// Thrusters (mounts) given.
        thrusters: usize,
        /// Models given.
        models: usize,
    },
    /// The robot has no thrusters.
    #[error("the robot has no thrusters")]
    NoThrusters,
    /// A thruster or joint name the robot does not have.
    #[error("no {kind} `{name}` (the robot's {kind}s: {known})")]
    UnknownName {
        /// `thruster` or `joint`.
        kind: &'static str,
        /// The name given.
        name: String,
        /// The robot's names of that kind, comma-separated.
        known: String,
    },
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

/// What is wrong with a thruster bench table or the model built from it.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ThrusterError {
    /// Thrust limits given directly are non-finite, misordered or both zero.
    #[error("thrust range [{min_n}, {max_n}] N must be finite with min <= 0 <= max and min < max")]
    ThrustRange {
        /// Lower limit given (N).
        min_n: f64,
        /// Upper limit given (N).
        max_n: f64,
    },
    /// A dead zone given directly is not inside its thrust range around zero.
    #[error(
        "dead zone [{reverse_n}, {forward_n}] N must be finite with min < reverse <= 0 <= \
         forward < max on a side with thrust (0 on a side without), for the thrust range \
         [{min_n}, {max_n}] N"
    )]
    DeadZoneRange {
        /// Smallest reverse thrust given (N).
        reverse_n: f64,
        /// Smallest forward thrust given (N).
        forward_n: f64,
        /// Lower thrust limit (N).
        min_n: f64,
        /// Upper thrust limit (N).
        max_n: f64,
    },
    /// The CSV text has no header line.
    #[error("the table is empty")]
    Empty,
    /// The CSV header lacks a column.
    #[error("the header has no column `{0}`")]
    MissingColumn(&'static str),
    /// A CSV line has fewer cells than the header names.
    #[error("line {line}: too few cells")]
    TooFewCells {
        /// The line number (1-based).
        line: usize,
    },
    /// A CSV cell is not a finite number.
    #[error("line {line}: `{cell}` is not a number")]
    NotANumber {
        /// The line number (1-based).
        line: usize,
        /// The cell as written.
        cell: String,
    },
    /// A force in kgf is finite but infinite in newtons.
    #[error("line {line}: force_kgf `{force_kgf}` overflows in newtons")]
    ForceOverflow {
        /// The line number (1-based).
        line: usize,
        /// The force given (kgf).
        force_kgf: f64,
    },
    /// Fewer than two rows.
    #[error("the table needs at least two rows")]
    TooFewRows,
    /// The PWM column does not strictly increase.
    #[error("pwm_us must strictly increase down the table (row {row})")]
    PwmNotIncreasing {
        /// The first row (0-based) not above its predecessor.
        row: usize,
    },
    /// A row has negative power, or zero power with non-zero thrust.
    #[error("row {row}: power_w must be positive wherever thrust is non-zero")]
    Power {
        /// The row (0-based).
        row: usize,
    },
    /// The dead band is non-finite or inverted.
    #[error("dead_band_us [{low}, {high}] must be finite with low <= high")]
    DeadBand {
        /// Lower edge (us).
        low: f64,
        /// Upper edge (us).
        high: f64,
    },
    /// The neutral PWM lies outside the dead band.
    #[error("neutral_us {neutral_us} is outside dead_band_us [{low}, {high}]")]
    Neutral {
        /// The neutral PWM (us).
        neutral_us: f64,
        /// Lower edge (us).
        low: f64,
        /// Upper edge (us).
        high: f64,
    },
    /// Neither side of the dead band has any thrust.
    #[error("the table has no thrust outside dead_band_us [{low}, {high}]")]
    NoThrust {
        /// Lower edge (us).
        low: f64,
        /// Upper edge (us).
        high: f64,
    },
    /// Thrust does not strictly increase with PWM outside the dead band.
    #[error("thrust must strictly increase with PWM outside the dead band")]
    NotMonotone,
    /// A row between the reverse and the forward side has non-zero thrust.
    #[error(
        "the rows between the reverse side (below dead_band_us [{low}, {high}]) and \
         the forward side (above it) must have zero thrust"
    )]
    ThrustInDeadBand {
        /// Lower edge (us).
        low: f64,
        /// Upper edge (us).
        high: f64,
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
