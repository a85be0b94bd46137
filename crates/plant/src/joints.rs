//! Joint actuators that follow commanded angles within rate and range limits.

use crate::PlantError;

/// Limits of one revolute joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower limit (rad).
    pub min_rad: f64,
    /// Upper limit (rad), >= `min_rad`.
    pub max_rad: f64,
    /// Largest joint speed (rad/s), > 0.
    pub rate_max_rad_s: f64,
}

impl JointLimits {
    fn validate(&self) -> Result<(), PlantError> {
        let bad = |name, value, reason| {
            Err(PlantError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !self.min_rad.is_finite() {
            return bad("min_rad", self.min_rad, "must be finite");
        }
        if !(self.max_rad.is_finite() && self.max_rad >= self.min_rad) {
            return bad("max_rad", self.max_rad, "must be finite and >= min_rad");
        }
        if !(self.rate_max_rad_s.is_finite() && self.rate_max_rad_s > 0.0) {
            return bad(
                "rate_max_rad_s",
                self.rate_max_rad_s,
                "must be finite and > 0",
            );
        }
        Ok(())
    }
}

impl From<&rauv_geometry::Joint> for JointLimits {
    fn from(joint: &rauv_geometry::Joint) -> Self {
        Self {
            min_rad: joint.min_rad,
            max_rad: joint.max_rad,
            rate_max_rad_s: joint.rate_max_rad_s,
        }
    }
}

/// The robot's joints: each moves toward its commanded angle at most
/// `rate_max_rad_s * dt_s` per step and never leaves `[min_rad, max_rad]`.
///
/// # Memory
/// The two vectors are allocated by the constructor; [`JointActuator::follow`] does not allocate.
#[derive(Clone, Debug)]
pub struct JointActuator {
    limits: Vec<JointLimits>,
    angles_rad: Vec<f64>,
}

impl JointActuator {
    /// Joints with the given limits, starting at `initial_rad` (one angle per joint, inside
    /// the limits).
    pub fn new(limits: Vec<JointLimits>, initial_rad: &[f64]) -> Result<Self, PlantError> {
        if initial_rad.len() != limits.len() {
            return Err(PlantError::DimensionMismatch {
                what: "initial joint angles",
                expected: limits.len(),
                got: initial_rad.len(),
            });
        }
        for (joint, (lim, &angle_rad)) in limits.iter().zip(initial_rad).enumerate() {
            lim.validate()?;
            if !angle_rad.is_finite() {
                return Err(PlantError::NotFinite {
                    what: "initial joint angle",
                });
            }
            if angle_rad < lim.min_rad || angle_rad > lim.max_rad {
                return Err(PlantError::AngleOutOfRange {
                    joint,
                    angle_rad,
                    min_rad: lim.min_rad,
                    max_rad: lim.max_rad,
                });
            }
        }
        Ok(Self {
            limits,
            angles_rad: initial_rad.to_vec(),
        })
    }

    /// Joints with the limits of a geometry robot's joints (`robot.joints`).
    pub fn from_joints(
        joints: &[rauv_geometry::Joint],
        initial_rad: &[f64],
    ) -> Result<Self, PlantError> {
        Self::new(joints.iter().map(JointLimits::from).collect(), initial_rad)
    }

    /// Moves each joint toward `commanded[j]` (clamped to its range) by at most
    /// `rate_max_rad_s * dt_s`. On error nothing moves.
    pub fn follow(&mut self, commanded: &[f64], dt_s: f64) -> Result<(), PlantError> {
        if commanded.len() != self.angles_rad.len() {
            return Err(PlantError::DimensionMismatch {
                what: "commanded joint angles",
                expected: self.angles_rad.len(),
                got: commanded.len(),
            });
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(PlantError::InvalidTimeStep { dt_s });
        }
        if !commanded.iter().all(|a| a.is_finite()) {
            return Err(PlantError::NotFinite {
                what: "commanded joint angles",
            });
        }
        for ((angle, lim), &cmd) in self.angles_rad.iter_mut().zip(&self.limits).zip(commanded) {
            let target = cmd.clamp(lim.min_rad, lim.max_rad);
            let max_move = lim.rate_max_rad_s * dt_s;
            *angle += (target - *angle).clamp(-max_move, max_move);
        }
        Ok(())
    }

    /// Current joint angles (rad).
    pub fn angles(&self) -> &[f64] {
        &self.angles_rad
    }

    /// The joint limits.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }
}
