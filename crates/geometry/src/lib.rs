//! Geometry of a thruster-actuated vehicle whose thrusters may sit on revolute joints.
//!
//! For joint angles `alpha`, thruster `i` has position `r_i(alpha)` and unit direction
//! `u_i(alpha)` in the body frame (x forward, y starboard, z down). The configuration matrix
//! maps thrusts `F` (N) to the body wrench: `w = A(alpha) F`, with column
//! `A_i = (u_i ; r_i x u_i)`. A thruster on joint `j` turns rigidly about its own hinge axis
//! through its own hinge point by `alpha_j - reference_j`, so each column depends on one
//! angle only and its derivatives have closed forms ([`Robot::column`]).
//!
//! The crate also holds the thruster model built from a bench table ([`ThrusterModel`]),
//! and a generator of synthetic modular robots of any size for scaling studies
//! ([`ModularSpec`]).
//!
//! ```
//! let robot = rauv_geometry::Robot::from_file(concat!(
//!     env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/karst.toml"
//! )).unwrap();
//! let a = robot.configuration_matrix(&[60f64.to_radians(), 80f64.to_radians()]);
//! assert!((a[(0, 0)] - 0.9659258263).abs() < 1e-9);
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
pub use robot::{ColumnDerivatives, Joint, Mount, Pose, Robot};
pub use thruster::{DeadZone, TableRow, ThrusterModel};
pub use toml_text::{parse_toml, read_text_file, toml_error_line, MAX_TEXT_FILE_BYTES};
