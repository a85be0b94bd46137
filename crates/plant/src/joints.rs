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
        // Finite limits, or none at all (-inf and +inf: a joint that turns freely).
        let unlimited = self.min_rad == f64::NEG_INFINITY && self.max_rad == f64::INFINITY;
        if !(self.min_rad.is_finite() || unlimited) {
            return bad(
                "min_rad",
                self.min_rad,
                "must be finite (or -inf with max +inf)",
            );
        }
        if !((self.max_rad.is_finite() || unlimited) && self.max_rad >= self.min_rad) {
            return bad(
                "max_rad",
                self.max_rad,
                "must be finite and >= min_rad (or +inf with min -inf)",
            );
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

    /// Joints with the limits of a geometry robot's joints (`robot.joints()`).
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

    /// Joint `j` sticks where it is: its range becomes its current angle, so it no longer
    /// moves whatever it is commanded.
    ///
    /// # Panics
    /// If `j` is not a joint index.
    pub fn stick(&mut self, j: usize) {
        let angle = self.angles_rad[j];
        (self.limits[j].min_rad, self.limits[j].max_rad) = (angle, angle);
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A stuck joint stays where it stuck; the other one still follows its command.
    #[test]
    fn a_stuck_joint_stays() {
        let mut joints = JointActuator::new(limits(), &[0.5, 0.0]).unwrap();
        joints.follow(&[1.0, 1.0], 0.1).unwrap();
        let stuck_at = joints.angles()[0];
        joints.stick(0);
        for _ in 0..20 {
            joints.follow(&[0.0, -1.0], 0.1).unwrap();
        }
        assert_eq!(joints.angles()[0], stuck_at);
        assert_eq!(joints.angles()[1], -1.0);
    }

    fn limits() -> Vec<JointLimits> {
        vec![
            JointLimits {
                min_rad: 0.0,
                max_rad: 1.5,
                rate_max_rad_s: 0.5,
            },
            JointLimits {
                min_rad: -1.0,
                max_rad: 1.0,
                rate_max_rad_s: 2.0,
            },
        ]
    }

    #[test]
    fn follows_within_rate_then_reaches_the_command() {
        let mut joints = JointActuator::new(limits(), &[0.0, 0.0]).unwrap();
        joints.follow(&[1.0, -0.1], 0.1).unwrap();
        // Joint 0 is rate limited (0.05 per step); joint 1 reaches -0.1 at once (0.2 allowed).
        assert!((joints.angles()[0] - 0.05).abs() < 1e-15);
        assert_eq!(joints.angles()[1], -0.1);
        for _ in 0..19 {
            joints.follow(&[1.0, -0.1], 0.1).unwrap();
        }
        assert!((joints.angles()[0] - 1.0).abs() < 1e-12);
        joints.follow(&[1.0, -0.1], 0.1).unwrap();
        assert!((joints.angles()[0] - 1.0).abs() < 1e-12, "no overshoot");
    }

    #[test]
    fn commands_outside_the_range_stop_at_the_limit() {
        let mut joints = JointActuator::new(limits(), &[1.4, 0.0]).unwrap();
        joints.follow(&[5.0, -5.0], 10.0).unwrap();
        assert_eq!(joints.angles(), &[1.5, -1.0]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(matches!(
            JointActuator::new(limits(), &[0.0]),
            Err(PlantError::DimensionMismatch {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert!(matches!(
            JointActuator::new(limits(), &[2.0, 0.0]),
            Err(PlantError::AngleOutOfRange { joint: 0, .. })
        ));
        let zero_rate = vec![JointLimits {
            min_rad: 0.0,
            max_rad: 1.0,
            rate_max_rad_s: 0.0,
        }];
        assert!(JointActuator::new(zero_rate, &[0.5]).is_err());
        let inverted = vec![JointLimits {
            min_rad: 1.0,
            max_rad: 0.0,
            rate_max_rad_s: 1.0,
        }];
        assert!(JointActuator::new(inverted, &[0.5]).is_err());
        let mut joints = JointActuator::new(limits(), &[0.0, 0.0]).unwrap();
        assert!(joints.follow(&[f64::NAN, 0.0], 0.1).is_err());
        assert!(joints.follow(&[0.0, 0.0], -0.1).is_err());
        assert!(joints.follow(&[0.0], 0.1).is_err());
        assert_eq!(joints.angles(), &[0.0, 0.0]);
    }

    #[test]
    fn builds_from_the_reference_robot() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/robots/karst.toml"
        );
        let robot = rauv_geometry::Robot::from_file(path).unwrap();
        let start: Vec<f64> = robot
            .joints()
            .iter()
            .map(|j| j.min_rad.max(0.0).min(j.max_rad))
            .collect();
        let mut joints = JointActuator::from_joints(robot.joints(), &start).unwrap();
        let far: Vec<f64> = robot.joints().iter().map(|j| j.max_rad).collect();
        joints.follow(&far, 0.1).unwrap();
        for (j, joint) in robot.joints().iter().enumerate() {
            let moved = joints.angles()[j] - start[j];
            assert!(moved <= joint.rate_max_rad_s * 0.1 + 1e-15);
            assert!(moved > 0.0 || start[j] == joint.max_rad);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn never_faster_than_the_rate_nor_outside_the_range(
            commands in proptest::collection::vec((-3.0f64..3.0, -3.0f64..3.0), 1..20),
            dt_s in 0.01f64..0.5,
        ) {
            let mut joints = JointActuator::new(limits(), &[0.5, 0.5]).unwrap();
            for (a, b) in commands {
                let before = joints.angles().to_vec();
                joints.follow(&[a, b], dt_s).unwrap();
                for (j, lim) in limits().iter().enumerate() {
                    let x = joints.angles()[j];
                    prop_assert!(x >= lim.min_rad && x <= lim.max_rad);
                    prop_assert!((x - before[j]).abs() <= lim.rate_max_rad_s * dt_s * (1.0 + 1e-12));
                }
            }
        }
    }
}
