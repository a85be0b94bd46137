//! Errors of the allocator: a bad configuration at construction, bad input at a step.

use rauv_geometry::GeometryError;

/// Why an [`Allocator`](crate::Allocator) could not be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A setting is out of its valid range.
    #[error("setting `{name}` = {value:?}: {reason}")]
    InvalidSetting {
        /// The setting's field name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What a valid value is.
        reason: &'static str,
    },
    /// A whole-number setting (an iteration or node cap, a number of map points) is out of
    /// its valid range.
    #[error("setting `{name}` = {value}: {reason}")]
    InvalidCount {
        /// The setting's field name.
        name: &'static str,
        /// The value given.
        value: usize,
        /// What a valid value is.
        reason: &'static str,
    },
    /// `controlled_dofs` is empty or names a degree of freedom twice.
    #[error("setting `controlled_dofs`: {reason}")]
    ControlledDofs {
        /// What is wrong with the list.
        reason: String,
    },
    /// A per-thruster thrust weight names no thruster of the robot, is not a valid weight,
    /// or differs from `thrust_weight` in a mode whose predictor takes one weight for all.
    #[error("setting `{key}`: {reason}")]
    ThrustWeight {
        /// The key, `thrust_weights_by_name.NAME`.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A setting was given a value that the mode cannot honour: `pinv` has no corrector,
    /// so neither the `electrical` objective nor the `exact` dead-zone search acts in it.
    #[error(
        "setting `{setting}` = \"{value}\" has no effect in mode `{mode}` (its damped \
         pseudo-inverse has no corrector); use mode `fixed` for the same angles with it"
    )]
    NotInMode {
        /// The mode.
        mode: crate::Mode,
        /// The setting's field name.
        setting: &'static str,
        /// The value given.
        value: &'static str,
    },
    /// The `electrical` objective was asked of a robot with a thruster whose model has no
    /// bench table, so no power to weigh.
    #[error(
        "objective `electrical` needs each thruster's power, but thruster `{thruster}` has \
         limits only, no bench table (give it a `table`, or use objective `effort`)"
    )]
    NoPowerTable {
        /// The first thruster without a table.
        thruster: String,
    },
}

/// Why a call on an [`Allocator`](crate::Allocator) was refused. The allocator's state is
/// unchanged whenever one of these is returned.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum AllocError {
    /// A component of the desired wrench is NaN or infinite.
    #[error("desired wrench component {axis} is not finite ({value})")]
    NonFiniteWrench {
        /// Index 0..6 in (Fx, Fy, Fz, Tx, Ty, Tz).
        axis: usize,
        /// The value given.
        value: f64,
    },
    /// Joint angles given to `reset` or `set_target_angles` are of the wrong count, not
    /// finite, or outside the joint limits.
    #[error(transparent)]
    Angles(#[from] GeometryError),
    /// The step produced a non-finite number (only for absurdly large finite wrenches that
    /// overflow); the primal-dual state is unchanged and the solvers' active sets are reset.
    #[error("the allocation overflowed (desired wrench too large to represent); state unchanged")]
    NonFiniteComputation,
    /// A thruster index given to `set_thruster_health` is out of range.
    #[error("thruster index {index} is out of range: the robot has {count} thrusters")]
    ThrusterIndex {
        /// The index given.
        index: usize,
        /// The robot's thruster count.
        count: usize,
    },
    /// A joint index given to `set_joint_stuck` or `free_joint` is out of range.
    #[error("joint index {index} is out of range: the robot has {count} joints")]
    JointIndex {
        /// The index given.
        index: usize,
        /// The robot's joint count.
        count: usize,
    },
    /// A `Health::Degraded` fraction outside `[0, 1]` (or NaN).
    #[error("thruster `{thruster}`: degraded max_fraction {value} is not in [0, 1]")]
    DegradedFraction {
        /// The thruster's name.
        thruster: String,
        /// The fraction given.
        value: f64,
    },
    /// With the thrusters and joints the fault leaves, a grid point of the supervisor's map
    /// is singular in floating point (`wrench_weights` far too large against
    /// `thrust_weight`); the fault was not applied.
    #[error(
        "the supervisor's map cannot be priced for the thrusters and joints left \
         (wrench_weights too large against thrust_weight); the fault was not applied"
    )]
    ReducedMap,
    /// The reference (Clarabel) predictor path failed; only from
    /// `Allocator::step_with_clarabel_predictor` (with the `reference` feature).
    #[error("reference QP solver: {message}")]
    ReferenceSolver {
        /// Clarabel's status or setup error.
        message: String,
    },
}
