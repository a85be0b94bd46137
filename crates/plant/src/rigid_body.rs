//! Rigid-body dynamics (paper eq. 16, optional Coriolis coupling), kinematics and RK4.

use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::PlantError;

/// Physical parameters of the plant. Read from scenario files; units are in the key names.
///
/// Defaults are the paper's simulated robot (section 4.1): 15 kg and 1 kg m^2 on every axis,
/// all quadratic damping coefficients 1, decoupled axes, still water.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantParams {
    /// Total mass (rigid body plus added mass) along surge, sway, heave: `m_u, m_v, m_w` (kg).
    /// Each must be > 0. Default `[15, 15, 15]`.
    pub mass_kg: [f64; 3],
    /// Total inertia (rigid body plus added inertia) about roll, pitch, yaw axes:
    /// `m_p, m_q, m_r` (kg m^2). Each must be > 0. Default `[1, 1, 1]`.
    pub inertia_kg_m2: [f64; 3],
    /// Quadratic damping coefficients `d_u, d_v, d_w` (N s^2/m^2): the damping force is
    /// `d_i nu_r,i |nu_r,i|`. Each must be >= 0. Default `[1, 1, 1]`.
    pub damping_linear: [f64; 3],
    /// Quadratic damping coefficients `d_p, d_q, d_r` (N m s^2/rad^2): the damping torque is
    /// `d_i omega_i |omega_i|`. Each must be >= 0. Default `[1, 1, 1]`.
    pub damping_angular: [f64; 3],
    /// `false` (default): the paper's decoupled axes, eq. (16). `true`: add the
    /// Coriolis-centripetal terms of the diagonal mass matrix (see the crate docs).
    pub rigid_body_coupling: bool,
    /// Constant, irrotational ocean current in NED (m/s). Default `[0, 0, 0]`.
    pub current_ned_m_s: [f64; 3],
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            mass_kg: [15.0; 3],
            inertia_kg_m2: [1.0; 3],
            damping_linear: [1.0; 3],
            damping_angular: [1.0; 3],
            rigid_body_coupling: false,
            current_ned_m_s: [0.0; 3],
        }
    }
}

impl PlantParams {
    /// Checks every value: masses and inertias finite and > 0, damping finite and >= 0,
    /// current finite.
    pub fn validate(&self) -> Result<(), PlantError> {
        let positive = [
            ("mass_kg", &self.mass_kg),
            ("inertia_kg_m2", &self.inertia_kg_m2),
        ];
        for (name, values) in positive {
            for &value in values {
                if !(value.is_finite() && value > 0.0) {
                    return Err(PlantError::InvalidParameter {
                        name,
                        value,
                        reason: "must be finite and > 0",
                    });
                }
            }
        }
        let non_negative = [
            ("damping_linear", &self.damping_linear),
            ("damping_angular", &self.damping_angular),
        ];
        for (name, values) in non_negative {
            for &value in values {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(PlantError::InvalidParameter {
                        name,
                        value,
                        reason: "must be finite and >= 0",
                    });
                }
            }
        }
        for &value in &self.current_ned_m_s {
            if !value.is_finite() {
                return Err(PlantError::InvalidParameter {
                    name: "current_ned_m_s",
                    value,
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }
}

/// Kinematic and velocity state of the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Position of the body origin in NED (m).
    pub position_ned_m: Vector3<f64>,
    /// Attitude `ned_from_body`: maps body-frame vectors to NED.
    pub attitude: UnitQuaternion<f64>,
    /// Linear velocity relative to NED, expressed in the body frame `(u, v, w)` (m/s).
    pub velocity_body_m_s: Vector3<f64>,
    /// Angular velocity relative to NED, expressed in the body frame `(p, q, r)` (rad/s).
    pub omega_body_rad_s: Vector3<f64>,
}

impl Default for State {
    /// At rest at the NED origin, body axes aligned with NED.
    fn default() -> Self {
        Self {
            position_ned_m: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            velocity_body_m_s: Vector3::zeros(),
            omega_body_rad_s: Vector3::zeros(),
        }
    }
}

impl State {
    /// Velocity expressed in NED, `R(q) v` (m/s).
    pub fn velocity_ned_m_s(&self) -> Vector3<f64> {
        self.attitude * self.velocity_body_m_s
    }

    /// ZYX Euler angles `(roll, pitch, yaw)` of the attitude (rad), see [`euler_zyx_rad`].
    pub fn euler_zyx_rad(&self) -> Vector3<f64> {
        euler_zyx_rad(&self.attitude)
    }

    /// Generalised velocity `nu = (u, v, w, p, q, r)`.
    pub fn nu(&self) -> Vector6<f64> {
        let v = &self.velocity_body_m_s;
        let w = &self.omega_body_rad_s;
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }

    /// `true` when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position_ned_m.iter().all(|x| x.is_finite())
            && self.attitude.coords.iter().all(|x| x.is_finite())
            && self.velocity_body_m_s.iter().all(|x| x.is_finite())
            && self.omega_body_rad_s.iter().all(|x| x.is_finite())
    }
}

/// ZYX (yaw-pitch-roll) Euler angles `(roll, pitch, yaw)` in rad of `ned_from_body`, for logs.
///
/// `R = Rz(yaw) Ry(pitch) Rx(roll)`; roll and yaw in `(-pi, pi]`, pitch in `[-pi/2, pi/2]`.
/// The inverse is nalgebra's `UnitQuaternion::from_euler_angles(roll, pitch, yaw)`.
pub fn euler_zyx_rad(attitude: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = attitude.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    // Clamp: rounding can push the sine a hair past 1 at +-90 deg pitch.
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    Vector3::new(roll, pitch, yaw)
}

/// The integrated variables; the quaternion is a plain 4-vector between RK4 stages.
#[derive(Clone, Copy)]
struct Raw {
    p: Vector3<f64>,
    q: Quaternion<f64>,
    v: Vector3<f64>,
    w: Vector3<f64>,
}

impl Raw {
    fn add_scaled(&self, k: &Raw, h: f64) -> Raw {
        Raw {
            p: self.p + k.p * h,
            q: self.q + k.q * h,
            v: self.v + k.v * h,
            w: self.w + k.w * h,
        }
    }
}

/// The simulated robot: parameters and state, advanced by RK4 under a body wrench.
///
/// # Memory
/// Nothing is allocated after construction; [`Plant::step`] works on the stack.
#[derive(Clone, Debug)]
pub struct Plant {
    params: PlantParams,
    current_ned_m_s: Vector3<f64>,
    state: State,
}

impl Plant {
    /// Validates the parameters and the initial state.
    pub fn new(params: PlantParams, initial: State) -> Result<Self, PlantError> {
        params.validate()?;
        if !initial.is_finite() {
            return Err(PlantError::NotFinite {
                what: "initial state",
            });
        }
        Ok(Self {
            current_ned_m_s: Vector3::from(params.current_ned_m_s),
            params,
            state: initial,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Replaces the state (e.g. to reset a run); it must be finite.
    pub fn set_state(&mut self, state: State) -> Result<(), PlantError> {
        if !state.is_finite() {
            return Err(PlantError::NotFinite { what: "state" });
        }
        self.state = state;
        Ok(())
    }

    /// Velocity relative to the water in the body frame, `nu_r = v - R(q)^T v_c` (m/s).
    pub fn relative_velocity_body_m_s(&self) -> Vector3<f64> {
        self.state.velocity_body_m_s - self.state.attitude.inverse() * self.current_ned_m_s
    }

    /// One RK4 step of length `dt_s` with the body wrench `(X, Y, Z, K, M, N)` (N, N m) held
    /// constant over the step. The quaternion is renormalised afterwards.
    ///
    /// Errors on a non-finite wrench, a bad step, or a state that became non-finite (the
    /// state is then left unchanged).
    pub fn step(&mut self, wrench_body: &Vector6<f64>, dt_s: f64) -> Result<(), PlantError> {
        if !wrench_body.iter().all(|x| x.is_finite()) {
            return Err(PlantError::NotFinite {
                what: "wrench_body",
            });
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(PlantError::InvalidTimeStep { dt_s });
        }
        let s = &self.state;
        let x = Raw {
            p: s.position_ned_m,
            q: *s.attitude.quaternion(),
            v: s.velocity_body_m_s,
            w: s.omega_body_rad_s,
        };
        let k1 = self.derivative(&x, wrench_body);
        let k2 = self.derivative(&x.add_scaled(&k1, 0.5 * dt_s), wrench_body);
        let k3 = self.derivative(&x.add_scaled(&k2, 0.5 * dt_s), wrench_body);
        let k4 = self.derivative(&x.add_scaled(&k3, dt_s), wrench_body);
        let sixth = dt_s / 6.0;
        let next = Raw {
            p: x.p + (k1.p + k2.p * 2.0 + k3.p * 2.0 + k4.p) * sixth,
            q: x.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * sixth,
            v: x.v + (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * sixth,
            w: x.w + (k1.w + k2.w * 2.0 + k3.w * 2.0 + k4.w) * sixth,
        };
        // RK4 does not conserve |q| = 1; without renormalising, the drift would make R(q)
        // a scaled rotation and stretch every velocity mapped to NED.
        let state = State {
            position_ned_m: next.p,
            attitude: UnitQuaternion::new_normalize(next.q),
            velocity_body_m_s: next.v,
            omega_body_rad_s: next.w,
        };
        if !state.is_finite() {
            return Err(PlantError::NotFinite {
                what: "state after the RK4 step (diverged: is dt_s / plant_substeps too long for the masses and damping?)",
            });
        }
        self.state = state;
        Ok(())
    }

    /// Advances by `duration_s` in `substeps` equal RK4 steps with the wrench held constant
    /// (zero-order hold over a controller sample). `substeps` must be >= 1.
    pub fn advance(
        &mut self,
        wrench_body: &Vector6<f64>,
        duration_s: f64,
        substeps: usize,
    ) -> Result<(), PlantError> {
        if substeps == 0 {
            return Err(PlantError::InvalidParameter {
                name: "substeps",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(PlantError::InvalidTimeStep { dt_s: duration_s });
        }
        let dt_s = duration_s / substeps as f64;
        for _ in 0..substeps {
            self.step(wrench_body, dt_s)?;
        }
        Ok(())
    }

    /// Time derivative of the integrated variables (see the crate docs for the equations).
    fn derivative(&self, x: &Raw, tau: &Vector6<f64>) -> Raw {
        let prm = &self.params;
        // Between RK4 stages the quaternion is not exactly unit; use its rotation only.
        let q_unit = UnitQuaternion::new_normalize(x.q);
        let current_body = q_unit.inverse() * self.current_ned_m_s;
        let v_r = x.v - current_body;
        let w = x.w;
        let mass = Vector3::from(prm.mass_kg);
        let inertia = Vector3::from(prm.inertia_kg_m2);
        let d_lin = Vector3::from(prm.damping_linear);
        let d_ang = Vector3::from(prm.damping_angular);
        let force = Vector3::new(tau[0], tau[1], tau[2]);
        let torque = Vector3::new(tau[3], tau[4], tau[5]);
        // Quadratic damping on the velocity relative to the water.
        let damp_f = d_lin.component_mul(&v_r.component_mul(&v_r.abs()));
        let damp_t = d_ang.component_mul(&w.component_mul(&w.abs()));
        // Neutral buoyancy: restoring forces g(eta) are zero (they would be subtracted here).
        let (v_dot, w_dot) = if prm.rigid_body_coupling {
            let m_v = mass.component_mul(&v_r);
            let i_w = inertia.component_mul(&w);
            let coriolis_f = w.cross(&m_v);
            let coriolis_t = v_r.cross(&m_v) + w.cross(&i_w);
            let v_r_dot = (force - coriolis_f - damp_f).component_div(&mass);
            // nu = nu_r + R^T v_c, and d/dt (R^T v_c) = -omega x (R^T v_c).
            (
                v_r_dot - w.cross(&current_body),
                (torque - coriolis_t - damp_t).component_div(&inertia),
            )
        } else {
            (
                (force - damp_f).component_div(&mass),
                (torque - damp_t).component_div(&inertia),
            )
        };
        Raw {
            p: q_unit * x.v,
            q: x.q * Quaternion::from_parts(0.0, w) * 0.5,
            v: v_dot,
            w: w_dot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn plant_with(params: PlantParams, state: State) -> Plant {
        Plant::new(params, state).unwrap()
    }

    fn surge(u: f64) -> State {
        State {
            velocity_body_m_s: Vector3::new(u, 0.0, 0.0),
            ..State::default()
        }
    }

    fn undamped() -> PlantParams {
        PlantParams {
            damping_linear: [0.0; 3],
            damping_angular: [0.0; 3],
            ..Default::default()
        }
    }

    #[test]
    fn speed_decays_monotonically_toward_zero() {
        // Closed form of m u' = -d u|u|: u(t) = u0 / (1 + d u0 t / m).
        let params = PlantParams::default();
        let (m, d, u0) = (params.mass_kg[0], params.damping_linear[0], 2.0);
        let mut plant = plant_with(params, surge(u0));
        let mut last = u0;
        for k in 1..=600 {
            plant.advance(&Vector6::zeros(), 0.1, 2).unwrap();
            let u = plant.state().velocity_body_m_s.x;
            assert!(u > 0.0 && u < last, "step {k}: {u} after {last}");
            last = u;
        }
        let t = 60.0;
        assert_relative_eq!(last, u0 / (1.0 + d * u0 * t / m), max_relative = 1e-8);
        assert!(last < 0.25 * u0);
    }

    #[test]
    fn steady_speed_satisfies_force_balance() {
        // F = d u |u| at steady state, on every axis, with unequal coefficients.
        let params = PlantParams {
            damping_linear: [1.0, 2.0, 4.0],
            damping_angular: [0.5, 1.0, 3.0],
            ..Default::default()
        };
        let wrench = Vector6::new(4.0, -3.0, 1.0, 0.2, -0.5, 1.5);
        let mut plant = plant_with(params.clone(), State::default());
        // Slowest time constant m / (d U) is 15 / 2 = 7.5 s; 200 s is many of them.
        plant.advance(&wrench, 200.0, 2000).unwrap();
        let nu = plant.state().nu();
        let d: Vec<f64> = params
            .damping_linear
            .iter()
            .chain(&params.damping_angular)
            .copied()
            .collect();
        for i in 0..6 {
            let expected = wrench[i].signum() * (wrench[i].abs() / d[i]).sqrt();
            assert_relative_eq!(nu[i], expected, max_relative = 1e-9);
        }
    }

    #[test]
    fn quaternion_stays_unit_over_long_spin() {
        let params = PlantParams {
            rigid_body_coupling: true,
            inertia_kg_m2: [1.0, 2.0, 3.0],
            ..undamped()
        };
        let state = State {
            omega_body_rad_s: Vector3::new(1.0, 1.0, 1.0),
            ..State::default()
        };
        let mut plant = plant_with(params, state);
        for _ in 0..20_000 {
            plant.step(&Vector6::zeros(), 0.01).unwrap();
        }
        assert!((plant.state().attitude.quaternion().norm() - 1.0).abs() < 1e-12);
    }

    /// Surge under constant force from u0 < U: u = U tanh(k t + a), x = (m/d) ln(cosh(k t +
    /// a) / cosh a) with U = sqrt(F/d), k = U d / m, a = atanh(u0/U).
    fn surge_error(dt_s: f64) -> f64 {
        let params = PlantParams::default();
        let (m, d, f, u0, t) = (params.mass_kg[0], params.damping_linear[0], 4.0, 0.5, 4.8);
        let mut plant = plant_with(params, surge(u0));
        let steps = (t / dt_s).round() as usize;
        plant
            .advance(&Vector6::new(f, 0.0, 0.0, 0.0, 0.0, 0.0), t, steps)
            .unwrap();
        let big_u = (f / d).sqrt();
        let (k, a) = (big_u * d / m, (u0 / big_u).atanh());
        let u = big_u * (k * t + a).tanh();
        let x = m / d * ((k * t + a).cosh() / a.cosh()).ln();
        let s = plant.state();
        (s.velocity_body_m_s.x - u).abs() + (s.position_ned_m.x - x).abs()
    }

    /// Global errors at step sizes halved each time shrink ~16x per halving (RK4).
    fn assert_fourth_order(errors: &[f64]) {
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!(
                (12.0..20.0).contains(&ratio),
                "errors {errors:?}, ratio {ratio}"
            );
        }
    }

    #[test]
    fn rk4_global_error_is_fourth_order_on_surge() {
        let errors: Vec<f64> = [0.6, 0.3, 0.15].iter().map(|&dt| surge_error(dt)).collect();
        assert_fourth_order(&errors);
    }

    #[test]
    fn rk4_global_error_is_fourth_order_on_attitude() {
        // Torque-free, undamped, decoupled: omega is constant and q(t) = q0 ⊗ exp(omega t / 2).
        let omega = Vector3::new(0.7, -0.4, 1.1);
        let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let t = 6.0;
        let exact = q0 * UnitQuaternion::from_scaled_axis(omega * t);
        let error = |dt_s: f64| {
            let state = State {
                attitude: q0,
                omega_body_rad_s: omega,
                ..State::default()
            };
            let mut plant = plant_with(undamped(), state);
            plant
                .advance(&Vector6::zeros(), t, (t / dt_s).round() as usize)
                .unwrap();
            plant.state().attitude.angle_to(&exact)
        };
        let errors: Vec<f64> = [0.4, 0.2, 0.1].iter().map(|&dt| error(dt)).collect();
        assert_fourth_order(&errors);
    }

    #[test]
    fn pure_spin_turns_by_omega_times_t() {
        // Damped yaw spin held at constant rate by the torque that balances the damping.
        let params = PlantParams::default();
        let r = 0.3;
        let state = State {
            omega_body_rad_s: Vector3::new(0.0, 0.0, r),
            ..State::default()
        };
        let mut plant = plant_with(params.clone(), state);
        let hold = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, params.damping_angular[2] * r * r);
        for k in 1..=70 {
            plant.advance(&hold, 0.1, 5).unwrap();
            let yaw = plant.state().euler_zyx_rad().z;
            let expected = std::f64::consts::PI
                - (std::f64::consts::PI - r * 0.1 * k as f64).rem_euclid(std::f64::consts::TAU);
            assert!(
                (yaw - expected).abs() < 1e-9,
                "t = {} s: yaw {yaw}, expected {expected}",
                0.1 * k as f64
            );
        }
        // About an oblique axis the rotation angle is |omega| t and the axis is omega's.
        let omega = Vector3::new(0.2, -0.1, 0.15);
        let state = State {
            omega_body_rad_s: omega,
            ..State::default()
        };
        let mut plant = plant_with(undamped(), state);
        plant.advance(&Vector6::zeros(), 5.0, 100).unwrap();
        let att = plant.state().attitude;
        assert_relative_eq!(att.angle(), omega.norm() * 5.0, epsilon = 1e-10);
        assert_relative_eq!(
            att.axis().unwrap().into_inner(),
            omega.normalize(),
            epsilon = 1e-10
        );
    }

    #[test]
    fn robot_drifts_with_the_current() {
        // No torque and equal masses: the attitude stays put in both modes, each relative
        // velocity component obeys m x' = -d x|x|, so x(t) = x0 / (1 + d |x0| t / m), and the
        // NED velocity R (v_r + R^T v_c) tends to v_c.
        let current = Vector3::new(0.5, -0.3, 0.1);
        let attitude = UnitQuaternion::from_euler_angles(0.2, -0.3, 2.0);
        for coupling in [false, true] {
            let params = PlantParams {
                current_ned_m_s: current.into(),
                rigid_body_coupling: coupling,
                ..Default::default()
            };
            let (m, d) = (params.mass_kg[0], params.damping_linear[0]);
            let mut plant = plant_with(
                params,
                State {
                    attitude,
                    ..State::default()
                },
            );
            let v_r0 = plant.relative_velocity_body_m_s();
            let mut gap = f64::INFINITY;
            for k in 1..=300 {
                plant.advance(&Vector6::zeros(), 1.0, 5).unwrap();
                let now = (plant.state().velocity_ned_m_s() - current).norm();
                assert!(
                    now < gap,
                    "coupling {coupling}: gap grew from {gap} to {now}"
                );
                gap = now;
                let t = k as f64;
                let expected = v_r0.map(|x| x / (1.0 + d * x.abs() * t / m));
                assert_relative_eq!(plant.relative_velocity_body_m_s(), expected, epsilon = 1e-9);
            }
            // Quadratic damping decays like 1/t: each component is below m / (d t) at t = 300 s.
            assert!(
                gap < 3f64.sqrt() * m / (d * 300.0),
                "coupling {coupling}: gap {gap}"
            );
            assert!(
                gap < 0.15 * current.norm(),
                "coupling {coupling}: gap {gap}"
            );
        }
    }

    #[test]
    fn spinning_robot_carried_by_the_current_stays_at_rest_in_the_water() {
        // Coupled mode: a body moving with the water (nu_r = 0) while spinning feels no
        // damping, so it keeps moving with the water although its body-frame velocity turns.
        let current = Vector3::new(0.4, 0.2, -0.1);
        let attitude = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let params = PlantParams {
            current_ned_m_s: current.into(),
            rigid_body_coupling: true,
            ..Default::default()
        };
        let omega = Vector3::new(0.6, -0.5, 0.8);
        let state = State {
            attitude,
            velocity_body_m_s: attitude.inverse() * current,
            omega_body_rad_s: omega,
            ..State::default()
        };
        let mut plant = plant_with(params.clone(), state);
        // Torque that holds the spin against the angular damping (isotropic inertia).
        let d = Vector3::from(params.damping_angular);
        let hold = d.component_mul(&omega.component_mul(&omega.abs()));
        let wrench = Vector6::new(0.0, 0.0, 0.0, hold.x, hold.y, hold.z);
        plant.advance(&wrench, 10.0, 1000).unwrap();
        assert_relative_eq!(plant.state().velocity_ned_m_s(), current, epsilon = 1e-9);
        assert_relative_eq!(plant.state().position_ned_m, current * 10.0, epsilon = 1e-7);
        assert!((plant.state().velocity_body_m_s - state.velocity_body_m_s).norm() > 0.1);
    }

    /// Momentum (impulse) and angular momentum about the NED origin of Kirchhoff's equations.
    fn momenta(plant: &Plant) -> (Vector3<f64>, Vector3<f64>) {
        let s = plant.state();
        let prm = plant.params();
        let linear = s.attitude * Vector3::from(prm.mass_kg).component_mul(&s.velocity_body_m_s);
        let angular = s.attitude
            * Vector3::from(prm.inertia_kg_m2).component_mul(&s.omega_body_rad_s)
            + s.position_ned_m.cross(&linear);
        (linear, angular)
    }

    #[test]
    fn coupling_conserves_momenta_and_energy_without_damping() {
        // Without forces the NED momenta of a body in ideal fluid are constant; this checks
        // the sign of every Coriolis term (including the Munk moment: unequal masses).
        let params = PlantParams {
            mass_kg: [15.0, 25.0, 30.0],
            inertia_kg_m2: [1.0, 2.0, 1.5],
            rigid_body_coupling: true,
            ..undamped()
        };
        let state = State {
            position_ned_m: Vector3::new(1.0, -2.0, 3.0),
            attitude: UnitQuaternion::from_euler_angles(0.4, 0.1, -0.7),
            velocity_body_m_s: Vector3::new(1.0, 0.3, -0.2),
            omega_body_rad_s: Vector3::new(0.5, -0.8, 0.3),
        };
        let mut plant = plant_with(params.clone(), state);
        let energy = |p: &Plant| {
            let s = p.state();
            let m = Vector3::from(params.mass_kg);
            let i = Vector3::from(params.inertia_kg_m2);
            0.5 * (s
                .velocity_body_m_s
                .dot(&m.component_mul(&s.velocity_body_m_s))
                + s.omega_body_rad_s
                    .dot(&i.component_mul(&s.omega_body_rad_s)))
        };
        let (p0, h0, e0) = (momenta(&plant).0, momenta(&plant).1, energy(&plant));
        plant.advance(&Vector6::zeros(), 20.0, 4000).unwrap();
        let (p1, h1) = momenta(&plant);
        // RK4 leaves a drift of a few 1e-9 relative over 4000 steps; a wrong sign gives O(1).
        assert_relative_eq!(p1, p0, max_relative = 1e-7);
        assert_relative_eq!(h1, h0, max_relative = 1e-7);
        assert_relative_eq!(energy(&plant), e0, max_relative = 1e-9);
        // The motion really is coupled: the body velocity changed.
        assert!((plant.state().velocity_body_m_s - state.velocity_body_m_s).norm() > 0.1);
    }

    #[test]
    fn bad_inputs_are_errors_and_leave_the_state() {
        let mut plant = plant_with(PlantParams::default(), surge(1.0));
        let before = *plant.state();
        let mut wrench = Vector6::zeros();
        wrench[3] = f64::NAN;
        assert_eq!(
            plant.step(&wrench, 0.1),
            Err(PlantError::NotFinite {
                what: "wrench_body"
            })
        );
        assert!(matches!(
            plant.step(&Vector6::zeros(), 0.0),
            Err(PlantError::InvalidTimeStep { .. })
        ));
        assert!(plant.step(&Vector6::zeros(), f64::INFINITY).is_err());
        assert!(plant.advance(&Vector6::zeros(), 0.1, 0).is_err());
        // A finite but absurd wrench overflows the state: an error, not a NaN state.
        assert!(plant.step(&Vector6::repeat(f64::MAX), 1e300).is_err());
        assert_eq!(*plant.state(), before);
        let bad = PlantParams {
            mass_kg: [15.0, 0.0, 15.0],
            ..Default::default()
        };
        assert!(matches!(
            Plant::new(bad, State::default()),
            Err(PlantError::InvalidParameter {
                name: "mass_kg",
                ..
            })
        ));
        let bad = PlantParams {
            damping_angular: [1.0, -1.0, 1.0],
            ..Default::default()
        };
        assert!(Plant::new(bad, State::default()).is_err());
        let bad = PlantParams {
            current_ned_m_s: [f64::NAN, 0.0, 0.0],
            ..Default::default()
        };
        assert!(Plant::new(bad, State::default()).is_err());
        let nan_state = State {
            omega_body_rad_s: Vector3::new(0.0, f64::NAN, 0.0),
            ..State::default()
        };
        assert!(Plant::new(PlantParams::default(), nan_state).is_err());
        assert!(plant.set_state(nan_state).is_err());
    }

    #[test]
    fn params_parse_from_toml_with_units_in_keys() {
        let params: PlantParams = toml::from_str(
            "mass_kg = [15.0, 20.0, 25.0]\ndamping_linear = [1.0, 2.0, 3.0]\ncurrent_ned_m_s = [0.2, 0.0, 0.0]\n",
        )
        .unwrap();
        assert_eq!(params.mass_kg, [15.0, 20.0, 25.0]);
        assert_eq!(params.inertia_kg_m2, PlantParams::default().inertia_kg_m2);
        assert!(!params.rigid_body_coupling);
        assert!(toml::from_str::<PlantParams>("mass = [1.0, 1.0, 1.0]").is_err());
    }

    #[test]
    fn euler_angles_of_single_rotations() {
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.2);
        assert_relative_eq!(
            euler_zyx_rad(&yaw),
            Vector3::new(0.0, 0.0, 1.2),
            epsilon = 1e-12
        );
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -0.4);
        assert_relative_eq!(
            euler_zyx_rad(&pitch),
            Vector3::new(0.0, -0.4, 0.0),
            epsilon = 1e-12
        );
        // Nose up (positive pitch) points the body x axis up, i.e. toward negative NED z.
        let up = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.4) * Vector3::x();
        assert!(up.z < 0.0);
        let gimbal =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(
            euler_zyx_rad(&gimbal).y,
            std::f64::consts::FRAC_PI_2,
            epsilon = 1e-7
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn euler_angles_round_trip(
            roll in -3.1f64..3.1,
            pitch in -1.5f64..1.5,
            yaw in -3.1f64..3.1,
        ) {
            // R = Rz(yaw) Ry(pitch) Rx(roll) built from the three elementary rotations.
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
            let e = euler_zyx_rad(&q);
            prop_assert!((e - Vector3::new(roll, pitch, yaw)).norm() < 1e-9);
        }

        #[test]
        fn steps_stay_finite_and_unit(
            f in proptest::collection::vec(-60.0f64..60.0, 6),
            w0 in proptest::collection::vec(-3.0f64..3.0, 3),
            coupling in any::<bool>(),
        ) {
            let params = PlantParams { rigid_body_coupling: coupling, ..Default::default() };
            let state = State { omega_body_rad_s: Vector3::from_column_slice(&w0), ..State::default() };
            let mut plant = plant_with(params, state);
            let wrench = Vector6::from_column_slice(&f);
            for _ in 0..50 {
                plant.advance(&wrench, 0.1, 10).unwrap();
            }
            prop_assert!(plant.state().is_finite());
            prop_assert!((plant.state().attitude.quaternion().norm() - 1.0).abs() < 1e-12);
        }
    }
}
