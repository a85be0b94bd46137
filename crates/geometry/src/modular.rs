//! A synthetic modular robot for scaling studies: any number of thrusters on any number of
//! joints, all sharing one thruster model.
//!
//! Thruster `i` of `N` (from 0) sits on a cylinder of radius `radius_m` along the body x
//! axis, at `x_i = length_m ((i + 1/2) / N - 1/2)` and at the angle `phi_i = i g` around
//! it (`g` the golden angle, so that any number of thrusters spreads evenly), i.e. at
//! `x_i e_x + radius_m e_r` with `e_r = (0, cos phi_i, sin phi_i)`. At the reference angle
//! it pushes along `(e_x +- e_t) / sqrt 2`, `e_t = (0, -sin phi_i, cos phi_i)` the
//! tangent, the sign alternating with `i`. With joints, thruster `i` is on joint
//! `i mod J` and turns in place about its own radial axis `e_r`, which swings its thrust
//! between the axial and the tangential direction: every joint trades surge and pitch/yaw
//! against sway, heave and roll, as karst's arms do. Without joints every thruster is
//! fixed at its reference pose.

use nalgebra::Vector3;

use crate::error::GeometryError;
use crate::robot::{Joint, Mount, Robot};
use crate::thruster::ThrusterModel;

/// The golden angle (rad), `pi (3 - sqrt 5)`.
const GOLDEN_ANGLE_RAD: f64 = 2.399_963_229_728_653;

/// The shape of a [`modular`](ModularSpec::build) robot. Defaults: a 1 m long, 0.15 m
/// radius body, joints from 0 to 90 deg with the reference at 45 deg, 30 deg/s.
#[derive(Clone, Debug, PartialEq)]
pub struct ModularSpec {
    /// Number of thrusters.
    pub thrusters: usize,
    /// Number of joints (each carries at least one thruster, so at most `thrusters`).
    pub joints: usize,
    /// Length over which the thrusters are spread along x (m). Default 1.
    pub length_m: f64,
    /// Radius of the cylinder the thrusters sit on (m). Default 0.15.
    pub radius_m: f64,
    /// Joint limits (deg). Default [0, 90].
    pub limits_deg: [f64; 2],
    /// Angle at which the poses above hold (deg). Default 45.
    pub reference_deg: f64,
    /// Joint rate limit (deg/s). Default 30.
    pub rate_max_deg_s: f64,
}

impl ModularSpec {
    /// `thrusters` thrusters on `joints` joints, the other fields at their defaults.
    pub fn new(thrusters: usize, joints: usize) -> Self {
        Self {
            thrusters,
            joints,
            length_m: 1.0,
            radius_m: 0.15,
            limits_deg: [0.0, 90.0],
            reference_deg: 45.0,
            rate_max_deg_s: 30.0,
        }
    }

    /// The robot, every thruster with the model `thruster`. Errors as [`Robot::new`] (e.g.
    /// a joint with no thruster when `joints > thrusters`, or no thruster at all).
    pub fn build(&self, thruster: ThrusterModel) -> Result<Robot, GeometryError> {
        let joints = (0..self.joints)
            .map(|j| Joint {
                name: format!("j{}", j + 1),
                min_rad: self.limits_deg[0].to_radians(),
                max_rad: self.limits_deg[1].to_radians(),
                rate_max_rad_s: self.rate_max_deg_s.to_radians(),
                reference_rad: self.reference_deg.to_radians(),
            })
            .collect();
        let n = self.thrusters;
        let mounts = (0..n)
            .map(|i| {
                let phi = i as f64 * GOLDEN_ANGLE_RAD;
                let radial = Vector3::new(0.0, phi.cos(), phi.sin());
                let tangent = Vector3::new(0.0, -phi.sin(), phi.cos());
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                let x = self.length_m * ((i as f64 + 0.5) / n as f64 - 0.5);
                let position = Vector3::x() * x + radial * self.radius_m;
                let (name, direction) = (format!("t{}", i + 1), Vector3::x() + tangent * sign);
                if self.joints > 0 {
                    Mount::on_joint(name, i % self.joints, position, radial, position, direction)
                } else {
                    Mount::fixed(name, position, direction)
                }
            })
            .collect::<Result<_, _>>()?;
        let name = format!("modular-{n}x{}", self.joints);
        Robot::new(name, joints, mounts, vec![thruster; n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t200() -> ThrusterModel {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/robots/karst.toml"
        );
        Robot::from_file(path)
            .expect("karst loads")
            .thruster_model(0)
            .clone()
    }

    /// Enough thrusters make every wrench direction at the reference angle and at the
    /// limits (rank 6), each joint moves only its own thrusters, and the derivatives the
    /// allocator uses match finite differences.
    #[test]
    fn modular_robots_are_fully_actuated_with_exact_derivatives() {
        for (n, j) in [(8, 0), (8, 2), (32, 4), (64, 16)] {
            let robot = ModularSpec::new(n, j).build(t200()).expect("builds");
            assert_eq!((robot.thruster_count(), robot.joint_count()), (n, j));
            for angle_deg in [0.0, 45.0, 90.0f64] {
                let alpha = vec![angle_deg.to_radians(); j];
                let a = robot.configuration_matrix(&alpha);
                let rank = a.clone().svd(false, false).rank(1e-9);
                assert_eq!(rank, 6, "{n} thrusters, {j} joints at {angle_deg} deg");
            }
            let h = 1e-6;
            let alpha: Vec<f64> = (0..j).map(|k| 0.3 + 0.1 * k as f64).collect();
            for i in 0..n {
                let c = robot.column(i, &alpha);
                let Some(joint) = robot.mounts()[i].joint() else {
                    assert_eq!(c.first, nalgebra::Vector6::zeros());
                    continue;
                };
                assert_eq!(joint, i % j);
                let mut plus = alpha.clone();
                plus[joint] += h;
                let mut minus = alpha.clone();
                minus[joint] -= h;
                let fd =
                    (robot.column(i, &plus).column - robot.column(i, &minus).column) / (2.0 * h);
                assert!((fd - c.first).amax() < 1e-8, "thruster {i}");
            }
        }
    }

    /// More joints than thrusters leaves a joint without a thruster: an error, not a panic.
    #[test]
    fn a_joint_without_a_thruster_is_an_error() {
        let e = ModularSpec::new(2, 3).build(t200()).unwrap_err();
        assert!(e.to_string().contains("j3"), "{e}");
    }
}
