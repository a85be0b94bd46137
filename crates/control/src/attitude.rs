//! Quaternion attitude and rate control (Fjellstad and Fossen 1994 style).

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, time_step};
use crate::ControlError;

/// Gains of the attitude controller, per body axis (roll, pitch, yaw) (scenario data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeGains {
    /// Proportional gains on the quaternion error vector `eps_e` (N m), >= 0. Near zero error
    /// `eps_e` is half the rotation vector, so the small-angle stiffness is `kp / 2` N m/rad.
    pub kp_n_m: [f64; 3],
    /// Gains on the rate error `omega - omega_d` (N m s/rad), >= 0.
    pub kd_n_m_s: [f64; 3],
    /// Feed-forward of the plant's quadratic damping `d omega_d |omega_d|` (N m s^2/rad^2),
    /// >= 0; zero (the default) leaves the feed-forward out.
    #[serde(default)]
    pub damping_feedforward_n_m_s2: [f64; 3],
}

impl AttitudeGains {
    /// Checks that all gains are finite and >= 0.
    pub fn validate(&self) -> Result<(), ControlError> {
        for k in self.kp_n_m {
            non_negative("kp_n_m", k)?;
        }
        for k in self.kd_n_m_s {
            non_negative("kd_n_m_s", k)?;
        }
        for k in self.damping_feedforward_n_m_s2 {
            non_negative("damping_feedforward_n_m_s2", k)?;
        }
        Ok(())
    }
}

/// The desired attitude and angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeReference {
    /// Desired attitude `ned_from_desired`.
    pub attitude: UnitQuaternion<f64>,
    /// Desired angular velocity of the desired frame, expressed in that frame (rad/s).
    pub omega_rad_s: Vector3<f64>,
}

impl AttitudeReference {
    /// Hold `attitude` (zero desired rate).
    pub fn hold(attitude: UnitQuaternion<f64>) -> Self {
        Self {
            attitude,
            omega_rad_s: Vector3::zeros(),
        }
    }

    /// Rotate from `attitude` at the constant body rate `omega_rad_s` (desired-rate mode).
    pub fn rotating(attitude: UnitQuaternion<f64>, omega_rad_s: Vector3<f64>) -> Self {
        Self {
            attitude,
            omega_rad_s,
        }
    }

    /// Propagates the desired attitude by its rate over `dt_s`:
    /// `q_d <- q_d ⊗ exp(omega_d dt / 2)`, exact for a constant rate.
    pub fn propagate(&mut self, dt_s: f64) -> Result<(), ControlError> {
        time_step(dt_s)?;
        self.attitude *= UnitQuaternion::from_scaled_axis(self.omega_rad_s * dt_s);
        Ok(())
    }

    fn is_finite(&self) -> bool {
        self.attitude
            .coords
            .iter()
            .chain(self.omega_rad_s.iter())
            .all(|x| x.is_finite())
    }
}

/// The attitude error `q_e = q_d^* ⊗ q = (eta, eps)` (`desired_from_body`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeError {
    /// Scalar part `eta`.
    pub eta: f64,
    /// Vector part `eps` (body axes).
    pub epsilon: Vector3<f64>,
    /// Rotation angle of the error the short way, in `[0, pi]` (rad).
    pub angle_rad: f64,
}

/// The error of `attitude` (`ned_from_body`) relative to `desired` (`ned_from_desired`).
pub fn attitude_error(
    desired: &UnitQuaternion<f64>,
    attitude: &UnitQuaternion<f64>,
) -> AttitudeError {
    let q_e = desired.inverse() * attitude;
    let eta = q_e.w;
    let epsilon = q_e.imag();
    let angle_rad = 2.0 * epsilon.norm().atan2(eta.abs());
    AttitudeError {
        eta,
        epsilon,
        angle_rad,
    }
}

/// Attitude and rate controller:
/// ```text
/// omega_d,b = R(q_e)^T omega_d                     (desired rate in body axes)
/// tau = -Kp sign(eta_e) eps_e - Kd (omega - omega_d,b) + d ∘ omega_d,b |omega_d,b|
/// ```
/// `sign(eta_e)` (with `sign(0) = +1`) makes the robot turn the short way: `q_e` and `-q_e`
/// are the same rotation, and the sign picks the one with rotation angle <= pi.
#[derive(Clone, Debug)]
pub struct AttitudeController {
    gains: AttitudeGains,
    reference: AttitudeReference,
}

impl AttitudeController {
    /// Validates the gains and the reference.
    pub fn new(gains: AttitudeGains, reference: AttitudeReference) -> Result<Self, ControlError> {
        gains.validate()?;
        if !reference.is_finite() {
            return Err(ControlError::NotFinite {
                what: "attitude reference",
            });
        }
        Ok(Self { gains, reference })
    }

    /// The gains.
    pub fn gains(&self) -> &AttitudeGains {
        &self.gains
    }

    /// The current reference.
    pub fn reference(&self) -> &AttitudeReference {
        &self.reference
    }

    /// Replaces the reference (it must be finite).
    pub fn set_reference(&mut self, reference: AttitudeReference) -> Result<(), ControlError> {
        if !reference.is_finite() {
            return Err(ControlError::NotFinite {
                what: "attitude reference",
            });
        }
        self.reference = reference;
        Ok(())
    }

    /// Propagates the reference by its desired rate over `dt_s` (desired-rate mode; a no-op
    /// in effect when the desired rate is zero). Call once per controller sample.
    pub fn advance_reference(&mut self, dt_s: f64) -> Result<(), ControlError> {
        self.reference.propagate(dt_s)
    }

    /// The error of `attitude` relative to the reference.
    pub fn error(&self, attitude: &UnitQuaternion<f64>) -> AttitudeError {
        attitude_error(&self.reference.attitude, attitude)
    }

    /// Body torque (N m) for the measured `attitude` (`ned_from_body`) and body rate
    /// `omega_body_rad_s`.
    pub fn torque(
        &self,
        attitude: &UnitQuaternion<f64>,
        omega_body_rad_s: &Vector3<f64>,
    ) -> Result<Vector3<f64>, ControlError> {
        if !(attitude
            .coords
            .iter()
            .chain(omega_body_rad_s.iter())
            .all(|x| x.is_finite()))
        {
            return Err(ControlError::NotFinite {
                what: "attitude or body rate",
            });
        }
        let q_e = self.reference.attitude.inverse() * attitude;
        let sign = if q_e.w >= 0.0 { 1.0 } else { -1.0 };
        let omega_d_body = q_e.inverse() * self.reference.omega_rad_s;
        let kp = Vector3::from(self.gains.kp_n_m);
        let kd = Vector3::from(self.gains.kd_n_m_s);
        let d = Vector3::from(self.gains.damping_feedforward_n_m_s2);
        let feedforward = d.component_mul(&omega_d_body.component_mul(&omega_d_body.abs()));
        Ok(-kp.component_mul(&q_e.imag()) * sign
            - kd.component_mul(&(omega_body_rad_s - omega_d_body))
            + feedforward)
    }
}
