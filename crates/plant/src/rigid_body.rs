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
                what: "state after step",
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
