//! Guidance and control of the rauv robot: what wrench to ask the allocator for.
//!
//! # PID ([`Pid`])
//! Per axis, with derivative on the measurement and conditional-integration anti-windup:
//! ```text
//! u = clamp(kp e + I - kd y_dot),   I <- I + ki e dt   unless (saturated and e u > 0)
//! ```
//! `saturated` comes from the caller (allocator saturation flags or residual) or from the
//! PID's own output limit.
//!
//! # Attitude ([`AttitudeController`], Fjellstad and Fossen 1994 style)
//! With `q = ned_from_body`, `q_d = ned_from_desired` and the error `q_e = q_d^* ⊗ q =
//! (eta_e, eps_e)`:
//! ```text
//! tau = -Kp sign(eta_e) eps_e - Kd (omega - R(q_e)^T omega_d) + d ∘ omega_d,b |omega_d,b|
//! ```
//! `sign(eta_e)` turns the short way. In desired-rate mode the reference is propagated as
//! `q_d <- q_d ⊗ exp(omega_d dt / 2)` (the paper's station-keeping run rotates at
//! `omega_d = (1, 1, 1)` rad/s).
//!
//! # Paths ([`Path`], [`Ellipse`], [`Waypoints`])
//! The paper's ellipse, eqs. (17)-(19): `x = a cos(w s)`, `y = b sin(w s)`,
//! `z = c sin(w s) + z0`; and straight legs through waypoints parameterised by arc length.
//!
//! # Line-of-sight guidance ([`LosGuidance`], Breivik and Fossen 2006)
//! NED with z down; azimuths from north toward east; elevations positive climbing.
//! ```text
//! pi_h = atan2(y', x'),  pi_v = atan2(-z', sqrt(x'^2 + y'^2))
//! (s_e, e, h) = (Rz(pi_h) Ry(pi_v))^T (p - p(s))      along, cross (starboard), vertical (down)
//! chi_d = pi_h + atan(-e / Delta)
//! upsilon_d = pi_v + atan(h / sqrt(e^2 + Delta^2))
//! s_dot = (U_d cos(chi_d - pi_h) cos(upsilon_d - pi_v) + gamma s_e) / |p'(s)|
//! ```
//! A robot to starboard of the path (`e > 0`) is sent to port; one below it (`h > 0`) is
//! sent up. The path point runs at the desired speed and waits for (or catches up with) the
//! robot through `gamma s_e`.
//!
//! ```
//! use rauv_control::{Ellipse, LosGuidance, LosSettings};
//! use nalgebra::Vector3;
//! let ellipse = Ellipse {
//!     semi_axis_x_m: 60.0, semi_axis_y_m: 60.0, z_offset_m: 5.0, z_amplitude_m: 1.0,
//!     rate_rad: 0.2618,
//! };
//! let mut los = LosGuidance::new(LosSettings::default(), 0.0).unwrap();
//! let out = los.update(&ellipse, &Vector3::new(64.0, 3.0, 0.0), 0.1).unwrap();
//! // At s = 0 the path runs east; the robot is outside (to port) and above it.
//! assert!(out.cross_track_m < 0.0 && out.vertical_track_m < 0.0);
//! ```

mod attitude;
mod error;
mod los;
mod path;
mod pid;

pub use attitude::{
    attitude_error, AttitudeController, AttitudeError, AttitudeGains, AttitudeReference,
};
pub use error::ControlError;
pub use los::{LosGuidance, LosOutput, LosSettings};
pub use path::{Ellipse, Path, Waypoints};
pub use pid::{Pid, PidGains};

/// Wraps an angle to `(-pi, pi]` (rad).
pub fn wrap_angle_rad(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let wrapped = (angle_rad + PI).rem_euclid(TAU) - PI;
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn wraps_the_edges() {
        assert_eq!(wrap_angle_rad(PI), PI);
        assert_eq!(wrap_angle_rad(-PI), PI);
        assert!((wrap_angle_rad(3.0 * PI) - PI).abs() < 1e-12);
        assert_eq!(wrap_angle_rad(0.5), 0.5);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn wrapped_angle_is_in_range_and_equivalent(a in -100.0f64..100.0) {
            let w = wrap_angle_rad(a);
            prop_assert!(w > -PI && w <= PI);
            let turns = (a - w) / TAU;
            prop_assert!((turns - turns.round()).abs() < 1e-9);
        }
    }
}
