//! Control allocation for a robot whose thrusters sit on revolute joints.
//!
//! At every sample the allocator approximately solves
//! `min ||F||^2  s.t.  A(alpha) F = w,  F_min <= F <= F_max,  alpha in its box`
//! in two steps (Dang et al. 2023): a predictor (one SQP iteration) moves the joint
//! angles `alpha`, then a corrector solves the box-constrained weighted least-squares
//! problem (the paper's eq. 15)
//! `min ||W_F F||^2 + ||W_B (A F - w)||^2  s.t.  F_min <= F <= F_max`
//! for the thrusts at the new angles.
//!
//! The solvers, public with the `internals` cargo feature (off by default: a user needs
//! only [`Allocator`]):
//! - `lsq`: a warm-started active-set solver for box-constrained linear least squares
//!   (QR on the free columns, no heap allocation per solve).
//! - `lsq_low_rank`: the same method for eq. (15) through the 6 x 6 wrench space
//!   (Woodbury), `O(n)` per iteration, for many thrusters.
//! - `corrector`: eq. (15) as such a problem, on the path its size calls for.
//! - `thrust_cost`: the thruster-level cost: the exact dead zone (branch and bound over
//!   eq. 15 with each thrust off or outside the dead zone, [`DeadZoneSearch`]) and the
//!   power model of the electrical objective ([`Objective`]).
//! - `predictor`: the SQP step on the angles (exact Hessian, slack, convexification).
//! - `reference` (with the `reference` cargo feature, which implies `internals`): the same
//!   problems through Clarabel, for tests and benchmarks.
//!
//! Inside the [`Allocator`]:
//! - the configuration supervisor of [`Mode::Dynamic`] (private): a map of the joint box
//!   priced by the demand regime chooses the basin the predictor refines in
//!   ([`SupervisorSettings`]).
//! - faults at run time: [`Health`] per thruster ([`Allocator::set_thruster_health`]),
//!   stuck joints ([`Allocator::set_joint_stuck`]) and measured angles
//!   ([`Allocator::step_measured`]), through per-thruster thrust boxes.
//! - [`Allocator`]: one sample per [`Allocator::step`] in the [`Mode`] of its
//!   [`RunContext`], returning an [`Allocation`]; see `docs/allocator.md`.
//!
//! Two fixed thrusters side by side, 0.2 m to port and to starboard, both pushing forward:
//! 10 N of surge costs least as 5 N each (a hand check: equal thrusts meet the surge and
//! give no yaw).
//!
//! ```
//! use rauv_allocator::nalgebra::{Vector3, Vector6};
//! use rauv_allocator::rauv_geometry::{DeadZone, Mount, Robot, ThrusterModel};
//! use rauv_allocator::{Allocator, RunContext, Settings};
//!
//! let side = |name, y| Mount::fixed(name, Vector3::new(0.0, y, 0.0), Vector3::x());
//! let mounts = vec![side("port", -0.2)?, side("starboard", 0.2)?];
//! let t200 = ThrusterModel::t200_16v(DeadZone::RoundToZero);
//! let robot = Robot::new("catamaran", vec![], mounts, vec![t200; 2])?;
//! let mut allocator = Allocator::new(robot, RunContext::default(), Settings::default())?;
//! let surge = Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
//! let out = allocator.step(&surge)?;
//! for thrust in &out.forces_n {
//!     assert!((thrust - 5.0).abs() < 1e-3, "{thrust}");
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

/// The solvers inside the allocator, public with the `internals` cargo feature (for
/// benchmarks, the project's tests and tools built on them), private otherwise.
macro_rules! internal_modules {
    ($($(#[$doc:meta])* $name:ident),+ $(,)?) => {
        $(
            $(#[$doc])*
            #[cfg(feature = "internals")]
            pub mod $name;
            // Without the feature the parts of their API that only benchmarks and tests
            // call are unused, by design.
            #[cfg(not(feature = "internals"))]
            #[allow(dead_code)]
            mod $name;
        )+
    };
}

internal_modules!(corrector, lsq, lsq_low_rank, predictor, thrust_cost);
#[cfg(feature = "reference")]
pub mod reference;
#[cfg(not(feature = "reference"))]
#[path = "reference_off.rs"]
mod reference;

// The allocator (predictor + corrector + modes) and its settings and errors.
mod allocator;
mod basin_search;
mod error;
mod faults;
mod settings;
mod supervisor;

/// The linear-algebra crate of this API (`Vector6` wrenches), so that a user's version
/// always matches.
pub use nalgebra;
/// The robot geometry this allocator works on (`Robot`, `Joint`, `Mount`, `ThrusterModel`).
pub use rauv_geometry;

pub use allocator::{Allocation, Allocator, Status};
pub use error::{AllocError, ConfigError};
pub use faults::Health;
pub use settings::{
    ControlledDofs, DeadZoneSearch, Dof, Mode, Objective, RunContext, Settings, SupervisorSettings,
};
