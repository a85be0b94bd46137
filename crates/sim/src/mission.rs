//! The mission controllers: from the measured state to the desired body wrench.
//!
//! Every mission uses the same two parts on a fully actuated robot:
//! - a force law: body-velocity PIDs (path following) or NED-position PIDs whose force is
//!   rotated into the body (station keeping, legs), plus a damping feedforward;
//! - the quaternion attitude and rate controller toward a desired attitude (or, in path
//!   following, PIDs on the roll, pitch and yaw errors, as the paper's section 4.2).
//!
//! Path following: LOS guidance gives the course `chi_d` and elevation `upsilon_d`; the
//! desired attitude is roll 0, pitch `upsilon_d`, yaw `chi_d`, and the velocity reference is
//! `(U_d, 0, 0)`: the robot flies nose first along the LOS vector with no sideslip, so its
//! course is its heading. Station keeping: the position is held and the attitude reference
//! turns at the desired body rates. Legs: the reference pose moves from one leg's end to the
//! next at a bounded speed and yaw rate.

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rauv_control::{
    wrap_angle_rad, AttitudeController, AttitudeReference, ControlError, LosGuidance, Pid,
};
use rauv_plant::State;

use crate::scenario::{AttitudeLaw, ControlGains, Legs, Mission, PathKind};

/// What a controller asks for at one sample, and how far the robot is from its reference.
#[derive(Clone, Copy, Debug)]
pub struct Command {
    /// Desired body wrench (N, N m).
    pub wrench: Vector6<f64>,
    /// Reference position (NED, m): the LOS path point, the station, the leg reference.
    pub reference_ned_m: Vector3<f64>,
    /// Desired body rates (rad/s).
    pub omega_ref_rad_s: Vector3<f64>,
    /// Tracking error (m): cross- and vertical-track norm for path following, distance to
    /// the reference position otherwise.
    pub error_m: f64,
    /// Index of the active leg (legs mission); 0 otherwise.
    pub leg: usize,
    /// Number of legs completed (legs mission); 0 otherwise.
    pub legs_done: usize,
}

/// Saturation flags per body axis (fx, fy, fz, tx, ty, tz) from the previous allocation.
pub type AxisSaturation = [bool; 6];

enum Law {
    Path {
        path: PathKind,
        los: LosGuidance,
        velocity: [Pid; 3],
        /// Euler-angle PIDs (roll, pitch, yaw) replacing the quaternion controller.
        euler: Option<[Pid; 3]>,
    },
    Station {
        position_ned_m: Vector3<f64>,
        position: [Pid; 3],
    },
    Legs {
        legs: Legs,
        position: [Pid; 3],
        /// Index of the active leg; `legs.len()` when all are done.
        active: usize,
        /// Where the active leg starts (NED, m) and its start yaw (rad).
        start_ned_m: Vector3<f64>,
        start_yaw_rad: f64,
        /// Time spent on the active leg (s).
        leg_time_s: f64,
    },
}

/// The controller of a mission.
pub struct Controller {
    law: Law,
    /// The quaternion controller; `None` only when Euler PIDs steer a path-following run.
    attitude: Option<AttitudeController>,
    feedforward: Vector3<f64>,
    dt_s: f64,
}

/// What keeps a controller from being built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// The mission needs gains the scenario does not give.
    #[error("the mission needs `{key}`")]
    MissingGains {
        /// The scenario key.
        key: &'static str,
    },
    /// A gain or setting is invalid.
    #[error(transparent)]
    Control(#[from] ControlError),
}

fn pids(
    gains: &Option<[rauv_control::PidGains; 3]>,
    key: &'static str,
) -> Result<[Pid; 3], ControllerError> {
    let g = gains
        .as_ref()
        .ok_or(ControllerError::MissingGains { key })?;
    Ok([
        Pid::new(g[0].clone())?,
        Pid::new(g[1].clone())?,
        Pid::new(g[2].clone())?,
    ])
}

/// Yaw (rad) of an attitude, ZYX.
fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    rauv_plant::euler_zyx_rad(q).z
}

impl Controller {
    /// A controller for `mission` with `gains`, starting from `initial`.
    pub fn new(
        mission: &Mission,
        gains: &ControlGains,
        initial: &State,
        dt_s: f64,
    ) -> Result<Self, ControllerError> {
        let hold = AttitudeReference::hold(initial.attitude);
        let euler = match &gains.attitude {
            AttitudeLaw::EulerPid(g) => Some(g),
            AttitudeLaw::Quaternion(_) => None,
        };
        let (law, reference) = match mission {
            Mission::PathFollowing(pf) => (
                Law::Path {
                    path: pf.path.clone(),
                    los: LosGuidance::new(pf.los.clone(), pf.initial_parameter)
                        .map_err(ControllerError::from)?,
                    velocity: pids(&gains.velocity, "control.velocity")?,
                    euler: match euler {
                        Some(g) => Some(pids(&Some(g.clone()), "control.attitude.euler_pid")?),
                        None => None,
                    },
                },
                hold,
            ),
            Mission::StationKeeping(sk) => (
                Law::Station {
                    position_ned_m: Vector3::from(sk.position_ned_m),
                    position: pids(&gains.position, "control.position")?,
                },
                AttitudeReference::rotating(initial.attitude, Vector3::from(sk.omega_body_rad_s)),
            ),
            Mission::Legs(legs) => (
                Law::Legs {
                    legs: legs.clone(),
                    position: pids(&gains.position, "control.position")?,
                    active: 0,
                    start_ned_m: initial.position_ned_m,
                    start_yaw_rad: yaw_of(&initial.attitude),
                    leg_time_s: 0.0,
                },
                hold,
            ),
        };
        Ok(Self {
            law,
            attitude: match &gains.attitude {
                AttitudeLaw::Quaternion(g) => Some(AttitudeController::new(g.clone(), reference)?),
                AttitudeLaw::EulerPid(_) => None,
            },
            feedforward: Vector3::from(gains.damping_feedforward_n_s2_m2),
            dt_s,
        })
    }

    /// The desired wrench for the measured `state`; advances the guidance by one sample.
    pub fn update(
        &mut self,
        state: &State,
        saturated: &AxisSaturation,
    ) -> Result<Command, ControlError> {
        let dt = self.dt_s;
        let v = state.velocity_body_m_s;
        let ned_from_body = state.attitude;
        let damping = |v_ref: &Vector3<f64>| {
            self.feedforward
                .component_mul(&v_ref.component_mul(&v_ref.abs()))
        };
        let mut euler_torque = None;
        let (force, reference_ned_m, error_m, leg, legs_done) = match &mut self.law {
            Law::Path {
                path,
                los,
                velocity,
                euler,
            } => {
                let out = los.update(path.as_path(), &state.position_ned_m, dt)?;
                let attitude =
                    UnitQuaternion::from_euler_angles(0.0, out.elevation_rad, out.course_rad);
                if let Some(quaternion) = &mut self.attitude {
                    quaternion.set_reference(AttitudeReference::hold(attitude))?;
                }
                if let Some(pids) = euler {
                    // Each Euler error drives the torque about the matching body axis, with
                    // the body rate as its measured rate (exact for small roll and pitch).
                    let angles = rauv_plant::euler_zyx_rad(&ned_from_body);
                    let errors = [
                        -angles.x,
                        out.elevation_rad - angles.y,
                        wrap_angle_rad(out.course_rad - angles.z),
                    ];
                    let w = state.omega_body_rad_s;
                    let mut torque = Vector3::zeros();
                    for k in 0..3 {
                        torque[k] = pids[k].update(errors[k], w[k], dt, saturated[3 + k])?;
                    }
                    euler_torque = Some(torque);
                }
                let v_ref = Vector3::new(out.speed_m_s, 0.0, 0.0);
                let mut force = damping(&v_ref);
                for k in 0..3 {
                    // Derivative on the measurement: the body acceleration is not measured,
                    // so the loops are PI (kd = 0 in the shipped scenarios) unless asked.
                    force[k] += velocity[k].update(v_ref[k] - v[k], 0.0, dt, saturated[k])?;
                }
                let error = out.cross_track_m.hypot(out.vertical_track_m);
                (force, out.path_point_ned_m, error, 0, 0)
            }
            Law::Station {
                position_ned_m,
                position,
            } => {
                let force = position_force(
                    position,
                    state,
                    position_ned_m,
                    &Vector3::zeros(),
                    saturated,
                    dt,
                )?;
                let error = (*position_ned_m - state.position_ned_m).norm();
                (force, *position_ned_m, error, 0, 0)
            }
            Law::Legs {
                legs,
                position,
                active,
                start_ned_m,
                start_yaw_rad,
                leg_time_s,
            } => {
                let last = legs.legs.len() - 1;
                let (reference, velocity_ref, yaw_ref, yaw_rate_ref, arrived) = leg_reference(
                    legs,
                    (*active).min(last),
                    start_ned_m,
                    *start_yaw_rad,
                    *leg_time_s,
                );
                let error = (reference - state.position_ned_m).norm();
                let yaw_error = wrap_angle_rad(yaw_ref - yaw_of(&ned_from_body));
                let accepted = arrived
                    && error < legs.acceptance_m
                    && yaw_error.abs() < legs.acceptance_deg.to_radians();
                if accepted && *active <= last {
                    let done = &legs.legs[*active];
                    *start_ned_m = Vector3::from(done.to_ned_m);
                    *start_yaw_rad = done.yaw_deg.to_radians();
                    *active += 1;
                    *leg_time_s = 0.0;
                } else {
                    *leg_time_s += dt;
                }
                let attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_ref);
                quaternion(&mut self.attitude).set_reference(AttitudeReference::rotating(
                    attitude,
                    Vector3::new(0.0, 0.0, yaw_rate_ref),
                ))?;
                let force =
                    position_force(position, state, &reference, &velocity_ref, saturated, dt)?;
                let feed = damping(&(ned_from_body.inverse() * velocity_ref));
                (force + feed, reference, error, (*active).min(last), *active)
            }
        };
        let (torque, omega_ref_rad_s) = match euler_torque {
            Some(torque) => (torque, Vector3::zeros()),
            None => {
                let quaternion = quaternion(&mut self.attitude);
                let torque = quaternion.torque(&ned_from_body, &state.omega_body_rad_s)?;
                let reference = quaternion.reference();
                let desired_from_body = reference.attitude.inverse() * ned_from_body;
                (torque, desired_from_body.inverse() * reference.omega_rad_s)
            }
        };
        if matches!(self.law, Law::Station { .. }) {
            // The reference turns at the desired rate: next sample's attitude.
            quaternion(&mut self.attitude).advance_reference(dt)?;
        }
        Ok(Command {
            wrench: Vector6::new(force.x, force.y, force.z, torque.x, torque.y, torque.z),
            reference_ned_m,
            omega_ref_rad_s,
            error_m,
            leg,
            legs_done,
        })
    }
}

/// The quaternion controller, which [`Controller::new`] builds for every mission not steered
/// by Euler PIDs.
fn quaternion(attitude: &mut Option<AttitudeController>) -> &mut AttitudeController {
    attitude
        .as_mut()
        .expect("built by Controller::new unless Euler PIDs steer")
}

/// NED-position PIDs, force rotated into the body. The derivative acts on the measured
/// velocity relative to the reference velocity (no kick: the reference velocity is bounded).
/// An axis counts as saturated when the residual rotated to NED is (any body axis is).
fn position_force(
    pids: &mut [Pid; 3],
    state: &State,
    reference_ned_m: &Vector3<f64>,
    velocity_ref_ned_m_s: &Vector3<f64>,
    saturated: &AxisSaturation,
    dt: f64,
) -> Result<Vector3<f64>, ControlError> {
    let error = reference_ned_m - state.position_ned_m;
    let rate = state.velocity_ned_m_s() - velocity_ref_ned_m_s;
    let any_force_saturated = saturated[..3].iter().any(|s| *s);
    let mut force_ned = Vector3::zeros();
    for k in 0..3 {
        force_ned[k] = pids[k].update(error[k], rate[k], dt, any_force_saturated)?;
    }
    Ok(state.attitude.inverse() * force_ned)
}

/// The reference of leg `index` after `t` s on it: position, NED velocity, yaw, yaw rate,
/// and whether the reference has reached the leg's end.
fn leg_reference(
    legs: &Legs,
    index: usize,
    start: &Vector3<f64>,
    start_yaw: f64,
    t: f64,
) -> (Vector3<f64>, Vector3<f64>, f64, f64, bool) {
    let leg = &legs.legs[index];
    let end = Vector3::from(leg.to_ned_m);
    let span = end - start;
    let length = span.norm();
    let travelled = (legs.speed_m_s * t).min(length);
    let (position, velocity) = if length > 0.0 && travelled < length {
        (
            start + span * (travelled / length),
            span * (legs.speed_m_s / length),
        )
    } else {
        (end, Vector3::zeros())
    };
    let turn = wrap_angle_rad(leg.yaw_deg.to_radians() - start_yaw);
    let rate = legs.yaw_rate_deg_s.to_radians();
    let turned = (rate * t).min(turn.abs());
    let (yaw, yaw_rate) = if turned < turn.abs() {
        (start_yaw + turned * turn.signum(), rate * turn.signum())
    } else {
        (start_yaw + turn, 0.0)
    };
    let arrived = travelled >= length && turned >= turn.abs();
    (position, velocity, wrap_angle_rad(yaw), yaw_rate, arrived)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Leg;

    fn legs() -> Legs {
        Legs {
            speed_m_s: 0.5,
            yaw_rate_deg_s: 10.0,
            acceptance_m: 0.3,
            acceptance_deg: 5.0,
            legs: vec![Leg {
                name: "turn-and-go".into(),
                to_ned_m: [3.0, 4.0, 0.0],
                yaw_deg: -170.0,
            }],
        }
    }

    #[test]
    fn leg_reference_moves_at_the_speed_and_turns_the_short_way() {
        let legs = legs();
        let start = Vector3::zeros();
        let start_yaw = 170f64.to_radians();
        // After 4 s: 2 m along the 5 m leg, 40 deg turned of the 20 deg short way (done).
        let (p, v, yaw, rate, arrived) = leg_reference(&legs, 0, &start, start_yaw, 4.0);
        assert!((p - Vector3::new(1.2, 1.6, 0.0)).norm() < 1e-12);
        assert!((v - Vector3::new(0.3, 0.4, 0.0)).norm() < 1e-12);
        assert!(
            (yaw - (-170f64).to_radians()).abs() < 1e-12,
            "through 180, not back"
        );
        assert_eq!(rate, 0.0);
        assert!(!arrived);
        // After 1 s the yaw is 10 deg on its way, turning positively.
        let (_, _, yaw, rate, _) = leg_reference(&legs, 0, &start, start_yaw, 1.0);
        assert!((yaw - 180f64.to_radians()).abs() < 1e-9);
        assert!((rate - 10f64.to_radians()).abs() < 1e-12);
        // After 10 s the reference rests at the end.
        let (p, v, _, _, arrived) = leg_reference(&legs, 0, &start, start_yaw, 10.0);
        assert_eq!(p, Vector3::new(3.0, 4.0, 0.0));
        assert_eq!(v, Vector3::zeros());
        assert!(arrived);
    }

    fn gains() -> ControlGains {
        let pid = rauv_control::PidGains {
            kp: 15.0,
            ki: 1.0,
            kd: 30.0,
            output_limit: None,
        };
        ControlGains {
            velocity: None,
            position: Some([pid.clone(), pid.clone(), pid]),
            attitude: AttitudeLaw::Quaternion(rauv_control::AttitudeGains {
                kp_n_m: [8.0; 3],
                kd_n_m_s: [4.0; 3],
                damping_feedforward_n_m_s2: [1.0; 3],
            }),
            damping_feedforward_n_s2_m2: [0.0; 3],
        }
    }

    #[test]
    fn station_keeping_pushes_toward_the_station_in_body_axes() {
        let mission = Mission::StationKeeping(crate::scenario::StationKeeping {
            position_ned_m: [0.0, 0.0, 1.0],
            omega_body_rad_s: [0.0, 0.0, 0.0],
        });
        // Heading east: the station 1 m below is straight down in the body too, and the
        // robot at rest and at the right attitude needs no torque.
        let state = State {
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            ..State::default()
        };
        let mut c = Controller::new(&mission, &gains(), &state, 0.1).expect("builds");
        let cmd = c.update(&state, &[false; 6]).expect("updates");
        // kp e + ki e dt = 15 + 0.1 N down, nothing else.
        let expected = Vector6::new(0.0, 0.0, 15.1, 0.0, 0.0, 0.0);
        assert!((cmd.wrench - expected).norm() < 1e-9, "{}", cmd.wrench);
        assert!((cmd.error_m - 1.0).abs() < 1e-12);
        // The station 1 m north, heading east: north is to port, -y in the body.
        let state = State {
            position_ned_m: Vector3::new(-1.0, 0.0, 1.0),
            ..state
        };
        let mut c = Controller::new(&mission, &gains(), &state, 0.1).expect("builds");
        let cmd = c.update(&state, &[false; 6]).expect("updates");
        assert!((cmd.wrench.y + 15.1).abs() < 1e-9 && cmd.wrench.x.abs() < 1e-9);
    }

    #[test]
    fn a_mission_without_its_gains_is_an_error() {
        let mission = Mission::StationKeeping(crate::scenario::StationKeeping {
            position_ned_m: [0.0; 3],
            omega_body_rad_s: [0.0; 3],
        });
        let gains = ControlGains {
            position: None,
            ..gains()
        };
        let err = Controller::new(&mission, &gains, &State::default(), 0.1).err();
        assert!(matches!(
            err,
            Some(ControllerError::MissingGains {
                key: "control.position"
            })
        ));
    }
}
