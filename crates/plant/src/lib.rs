//! The simulated robot: a 6-DOF rigid body in water, its joints and disturbances.
//!
//! # Frames and state
//! NED world frame (x north, y east, z down) and body frame (x forward, y starboard,
//! z down). The [`State`] holds the position `p` (NED, m), the attitude `q = ned_from_body`
//! (unit quaternion, `R(q)` maps body vectors to NED), the body velocity `v = (u, v, w)` and
//! the body angular velocity `omega = (p, q, r)`; together `nu = (v, omega)`.
//!
//! # Kinematics
//! ```text
//! p_dot = R(q) v
//! q_dot = 1/2 q ⊗ (0, omega)
//! ```
//!
//! # Kinetics
//! With `M = diag(m_u, m_v, m_w, m_p, m_q, m_r)` (rigid body plus added mass), quadratic
//! damping `D(nu) nu = (d_i nu_i |nu_i|)_i`, body wrench `tau = (X, Y, Z, K, M, N)` and
//! neutral buoyancy (restoring forces zero), the default is the paper's eq. (16),
//! every axis decoupled:
//! ```text
//! m_i nu_dot_i = tau_i - d_i nu_r,i |nu_r,i|        (i = u, v, w, p, q, r)
//! ```
//! where `nu_r = (v - R(q)^T v_c, omega)` is the velocity relative to a constant,
//! irrotational current `v_c` given in NED (Fossen's treatment: damping acts on the relative
//! velocity; with `v_c = 0`, `nu_r = nu`).
//!
//! With `rigid_body_coupling = true` the Coriolis-centripetal terms of the diagonal `M` are
//! added (Kirchhoff's equations, Fossen 2011 eq. 6.43 parametrisation), written in the
//! relative velocity so the current enters exactly:
//! ```text
//! M_v v_r_dot = F - omega × (M_v v_r)                     - D_v(v_r) v_r
//! M_w omega_dot = T - v_r × (M_v v_r) - omega × (M_w omega) - D_w(omega) omega
//! v_dot = v_r_dot - omega × (R^T v_c)        (since d/dt R^T v_c = -omega × R^T v_c)
//! ```
//! With equal masses on the three linear axes (the paper's robot) the term
//! `v_r × (M_v v_r)` (Munk moment) vanishes and these are the rigid-body equations of a body
//! whose centre of gravity is the body origin; the coupling conserves the kinetic energy
//! `1/2 nu_r^T M nu_r`, so it only moves energy between axes.
//!
//! # Integration
//! [`Plant::step`] is one classical RK4 step with the wrench held constant. The quaternion is
//! integrated as a 4-vector and renormalised after each step: RK4 does not preserve its
//! unit norm, and a drifting norm would turn `R(q)` into a scaled rotation.
//!
//! # Other parts
//! [`JointActuator`] moves the thruster joints toward commanded angles within their rate
//! and range limits; [`WrenchPulse`] and [`disturbance_at`] describe disturbance wrenches
//! switched on over time intervals; [`euler_zyx_rad`] gives roll, pitch, yaw for logs.
//!
//! ```
//! use rauv_plant::{Plant, PlantParams, State};
//! use nalgebra::Vector6;
//! let mut plant = Plant::new(PlantParams::default(), State::default()).unwrap();
//! // 4 N of surge force for 0.1 s, 10 RK4 substeps.
//! plant.advance(&Vector6::new(4.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.1, 10).unwrap();
//! assert!(plant.state().velocity_body_m_s.x > 0.0);
//! ```

mod disturbance;
mod error;
mod joints;
mod rigid_body;

pub use disturbance::{disturbance_at, WrenchPulse};
pub use error::PlantError;
pub use joints::{JointActuator, JointLimits};
pub use rigid_body::{euler_zyx_rad, Plant, PlantParams, State};
