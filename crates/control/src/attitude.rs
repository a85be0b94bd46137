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
///
/// Not included: feed-forward of the gyroscopic torque `omega x (I omega)`, which is zero
/// for the paper's equal inertias but leaves a tracking error at high rates otherwise.
///
/// # Memory
/// No heap allocation, ever.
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const DT: f64 = 0.1;
    const SUBSTEPS: usize = 20;

    fn gains(feedforward: f64) -> AttitudeGains {
        AttitudeGains {
            kp_n_m: [4.0; 3],
            kd_n_m_s: [3.0; 3],
            damping_feedforward_n_m_s2: [feedforward; 3],
        }
    }

    /// Rigid body `I w' = tau - w x (I w) - d w|w|`, `q' = q ⊗ (0, w) / 2`, by explicit
    /// midpoint steps; the torque is held over each controller sample. Returns the attitude,
    /// the rate and the integral of the body rate (the rotation taken, for small tilts).
    struct Body {
        q: UnitQuaternion<f64>,
        w: Vector3<f64>,
        inertia: Vector3<f64>,
        damping: f64,
        turned: Vector3<f64>,
    }

    impl Body {
        fn accel(&self, w: &Vector3<f64>, tau: &Vector3<f64>) -> Vector3<f64> {
            let iw = self.inertia.component_mul(w);
            (tau - w.cross(&iw) - w.component_mul(&w.abs()) * self.damping)
                .component_div(&self.inertia)
        }

        fn sample(&mut self, tau: &Vector3<f64>) {
            let h = DT / SUBSTEPS as f64;
            for _ in 0..SUBSTEPS {
                let w_mid = self.w + self.accel(&self.w, tau) * (0.5 * h);
                self.q *= UnitQuaternion::from_scaled_axis(w_mid * h);
                self.turned += w_mid * h;
                self.w += self.accel(&w_mid, tau) * h;
            }
        }
    }

    fn body(q: UnitQuaternion<f64>, damping: f64) -> Body {
        Body {
            q,
            w: Vector3::zeros(),
            inertia: Vector3::new(1.0, 1.2, 0.8),
            damping,
            turned: Vector3::zeros(),
        }
    }

    fn run(ctrl: &mut AttitudeController, body: &mut Body, seconds: f64) -> f64 {
        let mut worst_angle = 0.0f64;
        for _ in 0..(seconds / DT).round() as usize {
            let tau = ctrl.torque(&body.q, &body.w).unwrap();
            body.sample(&tau);
            ctrl.advance_reference(DT).unwrap();
            worst_angle = worst_angle.max(ctrl.error(&body.q).angle_rad);
        }
        worst_angle
    }

    #[test]
    fn converges_from_a_170_degree_error() {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
        let q_d = UnitQuaternion::from_euler_angles(0.1, 0.2, -0.4);
        let start = q_d * UnitQuaternion::from_scaled_axis(axis * 170f64.to_radians());
        let mut ctrl = AttitudeController::new(gains(0.0), AttitudeReference::hold(q_d)).unwrap();
        let mut b = body(start, 0.0);
        assert_relative_eq!(
            ctrl.error(&b.q).angle_rad,
            170f64.to_radians(),
            epsilon = 1e-12
        );
        let worst = run(&mut ctrl, &mut b, 40.0);
        assert!(
            ctrl.error(&b.q).angle_rad < 1e-4,
            "final error {}",
            ctrl.error(&b.q).angle_rad
        );
        assert!(b.w.norm() < 1e-4);
        assert!(
            worst <= 170f64.to_radians() + 1e-9,
            "the error never grew: {worst}"
        );
    }

    #[test]
    fn takes_the_short_way() {
        // 200 deg about z is -160 deg the short way: the body must turn +160 deg, not -200.
        for (start_deg, expected_turn_deg) in
            [(200.0f64, 160.0f64), (170.0, -170.0), (-190.0, -170.0)]
        {
            let start = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), start_deg.to_radians());
            let mut ctrl = AttitudeController::new(
                gains(0.0),
                AttitudeReference::hold(UnitQuaternion::identity()),
            )
            .unwrap();
            let mut b = body(start, 0.0);
            let worst = run(&mut ctrl, &mut b, 40.0);
            assert!(
                (b.turned.z.to_degrees() - expected_turn_deg).abs() < 1e-3,
                "from {start_deg}: turned {}",
                b.turned.z.to_degrees()
            );
            assert!(worst <= (180.0 - (180.0 - start_deg.abs()).abs()).to_radians() + 1e-9);
        }
    }

    #[test]
    fn tracks_the_station_keeping_rate() {
        // The paper's observation run: rotate at (1, 1, 1) rad/s; the plant is the paper's
        // (isotropic inertia 1 kg m^2, so no gyroscopic torque; quadratic damping d = 1, which
        // the controller feeds forward).
        let omega_d = Vector3::new(1.0, 1.0, 1.0);
        let reference = AttitudeReference::rotating(UnitQuaternion::identity(), omega_d);
        let mut ctrl = AttitudeController::new(gains(1.0), reference).unwrap();
        let mut b = body(UnitQuaternion::from_euler_angles(0.3, 0.0, -0.2), 1.0);
        b.inertia = Vector3::repeat(1.0);
        run(&mut ctrl, &mut b, 30.0);
        let err = ctrl.error(&b.q);
        assert!(err.angle_rad < 1e-4, "attitude error {}", err.angle_rad);
        let omega_d_body = (ctrl.reference().attitude.inverse() * b.q).inverse() * omega_d;
        assert!((b.w - omega_d_body).norm() < 1e-4, "rate {:?}", b.w);
        assert!((b.w - omega_d).norm() < 1e-4, "rate {:?}", b.w);
    }

    #[test]
    fn reference_propagation_is_exact_for_a_constant_rate() {
        let omega = Vector3::new(0.3, -0.2, 0.9);
        let mut r = AttitudeReference::rotating(UnitQuaternion::identity(), omega);
        for _ in 0..25 {
            r.propagate(0.2).unwrap();
        }
        assert!(
            r.attitude
                .angle_to(&UnitQuaternion::from_scaled_axis(omega * 5.0))
                < 1e-12
        );
        assert!(r.propagate(0.0).is_err());
    }

    #[test]
    fn small_error_torque_is_a_spring_about_the_error_axis() {
        // eps_e is half the rotation vector near zero error; the torque pushes back.
        let small = Vector3::new(1e-4, -2e-4, 3e-4);
        let ctrl = AttitudeController::new(
            gains(0.0),
            AttitudeReference::hold(UnitQuaternion::identity()),
        )
        .unwrap();
        let tau = ctrl
            .torque(&UnitQuaternion::from_scaled_axis(small), &Vector3::zeros())
            .unwrap();
        assert_relative_eq!(tau, -small * 2.0, epsilon = 1e-10);
        assert!(ctrl
            .torque(
                &UnitQuaternion::identity(),
                &Vector3::new(f64::NAN, 0.0, 0.0)
            )
            .is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(8))]

        #[test]
        fn converges_from_any_attitude(
            axis in proptest::collection::vec(-1.0f64..1.0, 3),
            angle in 0.0f64..PI,
        ) {
            let axis = Vector3::from_column_slice(&axis);
            prop_assume!(axis.norm() > 0.1);
            let start = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
            let mut ctrl = AttitudeController::new(gains(0.0), AttitudeReference::hold(UnitQuaternion::identity())).unwrap();
            let mut b = body(start, 1.0);
            run(&mut ctrl, &mut b, 40.0);
            prop_assert!(ctrl.error(&b.q).angle_rad < 1e-3);
        }
    }
}
