//! Geometry of a thruster-actuated vehicle whose thrusters may sit on revolute joints.
//!
//! For joint angles `alpha`, thruster `i` has position `r_i(alpha)` and unit direction
//! `u_i(alpha)` in the body frame (x forward, y starboard, z down). The configuration matrix
//! maps thrusts `F` (N) to the body wrench: `w = A(alpha) F`, with column
//! `A_i = (u_i ; r_i x u_i)`. A thruster on joint `j` turns rigidly about its own hinge axis
//! through its own hinge point by `alpha_j - reference_j`, so each column depends on one
//! angle only and its derivatives have closed forms ([`Robot::column`]).
//!
//! The crate also holds each thruster's model ([`ThrusterModel`]: limits and dead zone,
//! from a bench table with PWM and power, or given directly with
//! [`ThrusterModel::limits`]), and a generator of synthetic modular robots of any size for scaling studies
//! ([`ModularSpec`]).
//!
//! A robot built in code (a robot file, [`Robot::from_file`], gives the same): a thruster
//! 1 m to starboard pushing forward, on a joint about the body z axis through the origin,
//! and a fixed thruster pushing down, both Blue Robotics T200s ([`ThrusterModel::t200_16v`]).
//!
//! ```
//! use rauv_geometry::nalgebra::Vector3;
//! use rauv_geometry::{DeadZone, Joint, Mount, Robot, ThrusterModel};
//!
//! let yaw = Joint::new("yaw", [-90f64.to_radians(), 90f64.to_radians()], 1.0, 0.0)?;
//! let (origin, starboard) = (Vector3::zeros(), Vector3::y());
//! let turning = Mount::on_joint("turning", 0, origin, Vector3::z(), starboard, Vector3::x())?;
//! let down = Mount::fixed("down", origin, Vector3::z())?;
//! let t200 = ThrusterModel::t200_16v(DeadZone::RoundToZero);
//! let robot = Robot::new("demo", vec![yaw], vec![turning, down], vec![t200; 2])?;
//!
//! // Turned 90 deg about z, the turning thruster sits 1 m aft, r = (-1, 0, 0), and pushes
//! // to starboard, u = (0, 1, 0): column (u ; r x u) = (0, 1, 0 ; 0, 0, -1).
//! let a = robot.configuration_matrix(&[90f64.to_radians()]);
//! let expected = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0; 2], [0.0; 2], [-1.0, 0.0]];
//! for (row, values) in expected.iter().enumerate() {
//!     for (col, value) in values.iter().enumerate() {
//!         assert!((a[(row, col)] - value).abs() < 1e-15);
//!     }
//! }
//! # Ok::<(), rauv_geometry::GeometryError>(())
//! ```

mod error;
mod modular;
mod robot;
pub mod thruster;
mod toml_text;

/// The linear-algebra crate of this API (vectors, `Unit`, matrices), so that a user's
/// version always matches.
pub use nalgebra;

pub use error::{GeometryError, ThrusterError};
pub use modular::ModularSpec;
pub use robot::{ColumnDerivatives, Hinge, Joint, Mount, Pose, Robot};
pub use thruster::{DeadZone, TableRow, ThrusterModel};
pub use toml_text::{
    parse_toml, read_text_file, read_text_file_up_to, toml_error_line, MAX_TEXT_FILE_BYTES,
};
