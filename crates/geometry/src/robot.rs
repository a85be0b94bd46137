//! Thrusters mounted on revolute joints, and the configuration matrix they give.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, Quaternion, Unit, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::GeometryError;
use crate::thruster::{DeadZone, ThrusterModel, ThrusterModelFile};
use crate::toml_text::parse_toml;

/// A revolute joint whose angle moves one or more thrusters.
///
/// A joint without limits (a slip-ring azimuth, [`Joint::continuous`]) has
/// `min_rad = -inf` and `max_rad = +inf`: its angle is not wrapped but counts turns, as a
/// multi-turn encoder does, so that it moves the short way through +-180 deg and a command
/// is never a jump of a full turn.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name used in files and messages (e.g. `alpha_F`).
    pub name: String,
    /// Lower joint limit (rad); `-inf` for a joint without limits.
    pub min_rad: f64,
    /// Upper joint limit (rad); `+inf` for a joint without limits.
    pub max_rad: f64,
    /// Largest joint speed (rad/s): the joint moves at most `rate_max_rad_s * dt` per sample.
    pub rate_max_rad_s: f64,
    /// Angle at which the thruster poses of its mounts are given (rad).
    pub reference_rad: f64,
}

/// One thruster: where it sits and where it pushes, and the hinge that turns it if it is
/// on a joint. Built by [`Mount::fixed`] or [`Mount::on_joint`], which check and normalise
/// every vector, so a mount is always valid.
#[derive(Clone, Debug, PartialEq)]
pub struct Mount {
    name: String,
    position_m: Vector3<f64>,
    direction: Unit<Vector3<f64>>,
    hinge: Option<Hinge>,
}

/// The hinge of a thruster on a joint: the joint that turns it and the axis it turns about.
#[derive(Clone, Debug, PartialEq)]
pub struct Hinge {
    joint: usize,
    point_m: Vector3<f64>,
    axis: Unit<Vector3<f64>>,
}

impl Hinge {
    /// Index of the joint that turns the thruster (into the robot's joint list).
    pub fn joint(&self) -> usize {
        self.joint
    }

    /// A point on the hinge axis, body frame (m).
    pub fn point_m(&self) -> Vector3<f64> {
        self.point_m
    }

    /// Unit hinge axis, body frame; a positive angle turns right-handed about it.
    pub fn axis(&self) -> Unit<Vector3<f64>> {
        self.axis
    }
}

/// A column of A and its first and second derivative with respect to the thruster's own
/// joint angle (both zero for a fixed thruster).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnDerivatives {
    /// `(u ; r x u)`.
    pub column: Vector6<f64>,
    /// d column / d alpha.
    pub first: Vector6<f64>,
    /// d^2 column / d alpha^2.
    pub second: Vector6<f64>,
}

/// A vehicle: joints, thruster mounts and each thruster's model. Built by
/// [`Robot::new`] or read from a file, and checked there; its parts are read through
/// accessors, so a robot cannot be changed into one that was never checked.
#[derive(Clone, Debug)]
pub struct Robot {
    name: String,
    joints: Vec<Joint>,
    mounts: Vec<Mount>,
    /// One per mount.
    models: Vec<ThrusterModel>,
}

/// Pose of one thruster at a given angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position, body frame (m).
    pub position_m: Vector3<f64>,
    /// Unit thrust direction, body frame.
    pub direction: Vector3<f64>,
}

/// Smallest norm of a direction or hinge axis given to be normalised: a shorter vector has
/// no meaningful direction.
const MIN_DIRECTION_NORM: f64 = 1e-9;

impl Joint {
    /// A checked joint: limits `[min_rad, max_rad]` (rad), a positive rate limit (rad/s) and
    /// the reference angle (rad, within the limits) at which its thrusters' poses are given.
    pub fn new(
        name: impl Into<String>,
        [min_rad, max_rad]: [f64; 2],
        rate_max_rad_s: f64,
        reference_rad: f64,
    ) -> Result<Self, GeometryError> {
        let joint = Self {
            name: name.into(),
            min_rad,
            max_rad,
            rate_max_rad_s,
            reference_rad,
        };
        joint.check()?;
        Ok(joint)
    }

    /// A checked joint without limits (it turns freely, e.g. an azimuth thruster on a slip
    /// ring): a positive rate limit (rad/s) and the reference angle (rad, finite).
    pub fn continuous(
        name: impl Into<String>,
        rate_max_rad_s: f64,
        reference_rad: f64,
    ) -> Result<Self, GeometryError> {
        Self::new(
            name,
            [f64::NEG_INFINITY, f64::INFINITY],
            rate_max_rad_s,
            reference_rad,
        )
    }

    /// Whether the joint turns without limits.
    pub fn is_continuous(&self) -> bool {
        self.min_rad == f64::NEG_INFINITY && self.max_rad == f64::INFINITY
    }

    /// The angles whose configurations the joint spans (rad): its limits, or the turn
    /// `[reference - pi, reference + pi]` of a joint without limits (every other angle
    /// repeats one of these).
    pub fn span_rad(&self) -> [f64; 2] {
        if self.is_continuous() {
            let half_turn = std::f64::consts::PI;
            [
                self.reference_rad - half_turn,
                self.reference_rad + half_turn,
            ]
        } else {
            [self.min_rad, self.max_rad]
        }
    }

    /// The largest angle (rad, either sign) of a joint without limits: about 160 000 turns,
    /// where a 0.1 deg step is still far above the rounding of the angle (1e-10 rad); at
    /// 1e15 rad a whole sample's move would round away and the joint never move.
    pub const MAX_CONTINUOUS_RAD: f64 = 1e6;

    /// The range an angle of this joint must lie in (rad): its limits, or
    /// +-[`Joint::MAX_CONTINUOUS_RAD`] for a joint without limits.
    pub fn angle_range_rad(&self) -> [f64; 2] {
        if self.is_continuous() {
            [-Self::MAX_CONTINUOUS_RAD, Self::MAX_CONTINUOUS_RAD]
        } else {
            [self.min_rad, self.max_rad]
        }
    }

    /// What [`Joint::new`] and [`Robot::new`] require of a joint; the error names the
    /// value that is wrong (as the robot file's key, in degrees).
    fn check(&self) -> Result<(), GeometryError> {
        let invalid = |reason: String| {
            Err(GeometryError::InvalidJoint {
                joint: self.name.clone(),
                reason,
            })
        };
        // Limits are finite, or both infinite (a joint without limits).
        let limits_finite = [self.min_rad, self.max_rad].iter().all(|v| v.is_finite());
        if !(self.is_continuous() || limits_finite && self.min_rad <= self.max_rad) {
            return invalid(format!(
                "min_deg = {}, max_deg = {}: the limits must be finite with min_deg <= \
                 max_deg (or the joint `continuous`, without limits)",
                self.min_rad.to_degrees(),
                self.max_rad.to_degrees()
            ));
        }
        // A subnormal rate (1e-320 deg/s) is positive but no joint speed: it would freeze
        // the joint and overflow every travel time computed from it.
        if !(self.rate_max_rad_s.is_normal() && self.rate_max_rad_s > 0.0) {
            return invalid(format!(
                "rate_max_deg_s = {}: must be positive (a normal number, not subnormal)",
                self.rate_max_rad_s.to_degrees()
            ));
        }
        let [lo, hi] = self.angle_range_rad();
        if self.is_continuous() && !(lo..=hi).contains(&self.reference_rad) {
            return invalid(format!(
                "reference_deg = {}: must be finite and within +-{} deg",
                self.reference_rad.to_degrees(),
                hi.to_degrees()
            ));
        }
        if !(self.min_rad..=self.max_rad).contains(&self.reference_rad) {
            return Err(GeometryError::ReferenceOutOfRange {
                joint: self.name.clone(),
                reference_deg: self.reference_rad.to_degrees(),
                min_deg: self.min_rad.to_degrees(),
                max_deg: self.max_rad.to_degrees(),
            });
        }
        Ok(())
    }
}

impl Mount {
    /// A thruster fixed to the body at `position_m` (m) pushing along `direction` (any
    /// non-zero length; normalised here).
    pub fn fixed(
        name: impl Into<String>,
        position_m: Vector3<f64>,
        direction: Vector3<f64>,
    ) -> Result<Self, GeometryError> {
        let name = name.into();
        let position_m = finite(&name, "position_m", position_m)?;
        let direction = unit(&name, "direction", direction)?;
        Ok(Self {
            name,
            position_m,
            direction,
            hinge: None,
        })
    }

    /// A thruster on joint number `joint` (its index in the robot's joint list), turning about
    /// `hinge_axis` (non-zero; normalised here) through `hinge_point_m` (m); `position_m` (m)
    /// and `direction` (non-zero; normalised) are its pose at the joint's reference angle.
    pub fn on_joint(
        name: impl Into<String>,
        joint: usize,
        hinge_point_m: Vector3<f64>,
        hinge_axis: Vector3<f64>,
        position_m: Vector3<f64>,
        direction: Vector3<f64>,
    ) -> Result<Self, GeometryError> {
        let fixed = Self::fixed(name, position_m, direction)?;
        let hinge = Hinge {
            joint,
            point_m: finite(&fixed.name, "hinge_point_m", hinge_point_m)?,
            axis: unit(&fixed.name, "hinge_axis", hinge_axis)?,
        };
        Ok(Self {
            hinge: Some(hinge),
            ..fixed
        })
    }

    /// Name used in files and messages.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Thruster position at the joint's reference angle (or the fixed position), body
    /// frame (m).
    pub fn position_m(&self) -> Vector3<f64> {
        self.position_m
    }

    /// Unit thrust direction at the joint's reference angle, body frame.
    pub fn direction(&self) -> Unit<Vector3<f64>> {
        self.direction
    }

    /// Index of the joint that moves it; `None` for a fixed thruster.
    pub fn joint(&self) -> Option<usize> {
        self.hinge.as_ref().map(Hinge::joint)
    }

    /// Its hinge; `None` for a fixed thruster.
    pub fn hinge(&self) -> Option<&Hinge> {
        self.hinge.as_ref()
    }

    /// The same thruster turning about the same hinge, on joint number `joint` instead (to
    /// build a variant of a robot); `None` for a fixed thruster, which has no hinge.
    pub fn with_joint(&self, joint: usize) -> Option<Self> {
        let hinge = Hinge {
            joint,
            ..self.hinge.clone()?
        };
        Some(Self {
            hinge: Some(hinge),
            ..self.clone()
        })
    }

    /// The hinge point and axis the pose is turned about: a fixed thruster is turned by the
    /// identity about the origin and x, the arithmetic it always had, so its columns keep
    /// their bits (an identity quaternion can flip the sign of a zero component, and the
    /// shipped simulations are compared bit for bit).
    fn turning_frame(&self) -> (Vector3<f64>, Unit<Vector3<f64>>) {
        self.hinge
            .as_ref()
            .map_or((Vector3::zeros(), Vector3::x_axis()), |h| {
                (h.point_m, h.axis)
            })
    }
}

/// `v` if all its components are finite; else an error naming the thruster and key.
fn finite(thruster: &str, key: &str, v: Vector3<f64>) -> Result<Vector3<f64>, GeometryError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(bad_vector(thruster, key))
    }
}

fn bad_vector(thruster: &str, key: &str) -> GeometryError {
    GeometryError::BadVector {
        thruster: thruster.into(),
        key: key.into(),
    }
}

impl Robot {
    /// Builds and checks a robot from its parts: `models[i]` is thruster `i`'s model (give
    /// `vec![model; mounts.len()]` for thrusters all alike).
    pub fn new(
        name: impl Into<String>,
        joints: Vec<Joint>,
        mounts: Vec<Mount>,
        models: Vec<ThrusterModel>,
    ) -> Result<Self, GeometryError> {
        if models.len() != mounts.len() {
            return Err(GeometryError::ModelCount {
                thrusters: mounts.len(),
                models: models.len(),
            });
        }
        for joint in &joints {
            joint.check()?;
        }
        for (kind, duplicate) in [
            (
                "joint",
                first_duplicate(joints.iter().map(|j| j.name.as_str())),
            ),
            (
                "thruster",
                first_duplicate(mounts.iter().map(|m| m.name.as_str())),
            ),
        ] {
            if let Some(name) = duplicate {
                return Err(GeometryError::DuplicateName {
                    kind,
                    name: name.into(),
                });
            }
        }
        for mount in &mounts {
            if let Some(j) = mount.joint() {
                if j >= joints.len() {
                    return Err(GeometryError::UnknownJoint {
                        thruster: mount.name.clone(),
                        joint: format!("#{j}"),
                    });
                }
            }
        }
        if mounts.is_empty() {
            return Err(GeometryError::NoThrusters);
        }
        // A joint that carries no thruster would be a free variable of the allocation.
        for (j, joint) in joints.iter().enumerate() {
            if !mounts.iter().any(|m| m.joint() == Some(j)) {
                return Err(GeometryError::InvalidJoint {
                    joint: joint.name.clone(),
                    reason: "no thruster is mounted on it".into(),
                });
            }
        }
        Ok(Self {
            name: name.into(),
            joints,
            mounts,
            models,
        })
    }

    /// Reads a robot file (TOML, see `scenarios/robots/karst.toml` and `docs/robot.md`). The
    /// thruster table path in it is relative to the robot file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, GeometryError> {
        let path = path.as_ref();
        let text = crate::read_text_file(path).map_err(|message| GeometryError::Io {
            path: path.to_path_buf(),
            message,
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_toml_str(&text, &dir).map_err(|e| e.in_file(path))
    }

    /// Parses a robot from TOML text; `base_dir` resolves the thruster table path.
    pub fn from_toml_str(text: &str, base_dir: &Path) -> Result<Self, GeometryError> {
        let file: RobotFile = parse_toml(text).map_err(|message| GeometryError::Parse {
            path: PathBuf::new(),
            message,
        })?;
        file.build(base_dir)
    }

    /// Name from the robot file.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The joints, in the order of the angle vector alpha.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The thrusters, in the order of the columns of A.
    pub fn mounts(&self) -> &[Mount] {
        &self.mounts
    }

    /// Thrust limits and dead zone (and with a table PWM and power) of thruster `i`.
    ///
    /// # Panics
    /// If `i` is out of range.
    pub fn thruster_model(&self, i: usize) -> &ThrusterModel {
        &self.models[i]
    }

    /// Every thruster's model, in the order of the columns of A.
    pub fn thruster_models(&self) -> &[ThrusterModel] {
        &self.models
    }

    /// Each thruster's thrust limits from its own model (N): `(min, max)`, one per thruster.
    pub fn thrust_limits_n(&self) -> (Vec<f64>, Vec<f64>) {
        let min = self
            .models
            .iter()
            .map(ThrusterModel::min_thrust_n)
            .collect();
        (
            min,
            self.models
                .iter()
                .map(ThrusterModel::max_thrust_n)
                .collect(),
        )
    }

    /// The first thruster whose model has no bench table (so no PWM or power); `None` when
    /// every thruster has one.
    pub fn thruster_without_table(&self) -> Option<usize> {
        self.models.iter().position(|m| !m.has_table())
    }

    /// Summed electrical power (W) of the thrusters at `thrusts_n` (N, one per thruster),
    /// each by its own [`ThrusterModel::power_w`]; `None` if a thruster has no table.
    /// Allocates nothing.
    pub fn power_sum_w(&self, thrusts_n: &[f64]) -> Option<f64> {
        self.models
            .iter()
            .zip(thrusts_n)
            .map(|(m, &t)| m.power_w(t))
            .sum()
    }

    /// Number of thrusters (columns of A).
    pub fn thruster_count(&self) -> usize {
        self.mounts.len()
    }

    /// Number of joints (entries of alpha).
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// The index of the thruster (mount) named `name` (names are unique).
    ///
    /// # Errors
    /// [`GeometryError::UnknownName`] listing the robot's thrusters.
    pub fn thruster_index(&self, name: &str) -> Result<usize, GeometryError> {
        index_of(
            "thruster",
            name,
            self.mounts.iter().map(|m| m.name.as_str()),
        )
    }

    /// The index of the joint named `name` (names are unique).
    ///
    /// # Errors
    /// [`GeometryError::UnknownName`] listing the robot's joints.
    pub fn joint_index(&self, name: &str) -> Result<usize, GeometryError> {
        index_of("joint", name, self.joints.iter().map(|j| j.name.as_str()))
    }

    /// Checks that `alpha` has one finite angle per joint, each within its limits.
    pub fn check_angles(&self, alpha: &[f64]) -> Result<(), GeometryError> {
        if alpha.len() != self.joints.len() {
            return Err(GeometryError::AngleCount {
                expected: self.joints.len(),
                got: alpha.len(),
            });
        }
        for (joint, &a) in self.joints.iter().zip(alpha) {
            let [lo, hi] = joint.angle_range_rad();
            if !(lo..=hi).contains(&a) {
                return Err(GeometryError::AngleOutOfRange {
                    joint: joint.name.clone(),
                    value_deg: a.to_degrees(),
                    min_deg: lo.to_degrees(),
                    max_deg: hi.to_degrees(),
                });
            }
        }
        Ok(())
    }

    /// The joint angle that moves thruster `i` relative to its reference (0 if fixed).
    fn turn(&self, i: usize, alpha: &[f64]) -> f64 {
        match self.mounts[i].joint() {
            Some(j) => alpha[j] - self.joints[j].reference_rad,
            None => 0.0,
        }
    }

    /// Position and direction of thruster `i` at the angles `alpha`.
    ///
    /// # Panics
    /// If `i` is out of range or `alpha` is shorter than the joint count.
    pub fn pose(&self, i: usize, alpha: &[f64]) -> Pose {
        let m = &self.mounts[i];
        let rot = UnitQuaternion::from_axis_angle(&m.turning_frame().1, self.turn(i, alpha));
        Self::pose_rotated(m, rot)
    }

    /// The pose of mount `m` turned by `rot` about its hinge.
    fn pose_rotated(m: &Mount, rot: UnitQuaternion<f64>) -> Pose {
        let (point, _) = m.turning_frame();
        Pose {
            position_m: point + rot * (m.position_m - point),
            direction: rot * m.direction.into_inner(),
        }
    }

    /// Column `i` of A and its derivatives with respect to that thruster's joint angle.
    ///
    /// A rotation about the unit axis `a` has d(R v)/dtheta = a x (R v), so with
    /// `p = r - hinge`: u' = a x u, u'' = a x u', p' = a x p, p'' = a x p', and
    /// `(r x u)' = p' x u + r x u'`, `(r x u)'' = p'' x u + 2 p' x u' + r x u''`.
    ///
    /// # Panics
    /// As [`Robot::pose`].
    pub fn column(&self, i: usize, alpha: &[f64]) -> ColumnDerivatives {
        Self::column_turned(&self.mounts[i], (self.turn(i, alpha) / 2.0).sin_cos())
    }

    /// All columns of A and their derivatives at `alpha` into `out`, one per thruster:
    /// the values of [`Robot::column`], with one `sin_cos` per joint instead of one per
    /// thruster. Allocates nothing.
    ///
    /// # Panics
    /// If `out` is not one per thruster, or `alpha` is shorter than the joint count.
    pub fn columns_into(&self, alpha: &[f64], out: &mut [ColumnDerivatives]) {
        assert_eq!(out.len(), self.thruster_count(), "one column per thruster");
        for (m, c) in self.mounts.iter().zip(out.iter_mut()) {
            if m.hinge.is_none() {
                // The identity: what `turn` 0 gives.
                *c = Self::column_turned(m, (0.0, 1.0));
            }
        }
        for (j, joint) in self.joints.iter().enumerate() {
            let half = ((alpha[j] - joint.reference_rad) / 2.0).sin_cos();
            for (m, c) in self.mounts.iter().zip(out.iter_mut()) {
                if m.joint() == Some(j) {
                    *c = Self::column_turned(m, half);
                }
            }
        }
    }

    /// Column and derivatives of mount `m` turned about its hinge by the angle whose half
    /// has sine and cosine `half` (the unit quaternion `UnitQuaternion::from_axis_angle`
    /// builds).
    fn column_turned(m: &Mount, (sin_half, cos_half): (f64, f64)) -> ColumnDerivatives {
        let (point, axis) = m.turning_frame();
        let rot = UnitQuaternion::new_unchecked(Quaternion::from_parts(
            cos_half,
            axis.into_inner() * sin_half,
        ));
        let Pose {
            position_m: r,
            direction: u,
        } = Self::pose_rotated(m, rot);
        let stack = |f: Vector3<f64>, t: Vector3<f64>| Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
        let column = stack(u, r.cross(&u));
        if m.hinge.is_none() {
            return ColumnDerivatives {
                column,
                first: Vector6::zeros(),
                second: Vector6::zeros(),
            };
        }
        let a = axis.into_inner();
        let p = r - point;
        let (du, dp) = (a.cross(&u), a.cross(&p));
        let (ddu, ddp) = (a.cross(&du), a.cross(&dp));
        ColumnDerivatives {
            column,
            first: stack(du, dp.cross(&u) + r.cross(&du)),
            second: stack(ddu, ddp.cross(&u) + 2.0 * dp.cross(&du) + r.cross(&ddu)),
        }
    }

    /// The 6xN configuration matrix A(alpha). Allocates its result: for setup and tools;
    /// a control loop fills its own buffer from [`Robot::column`].
    ///
    /// # Panics
    /// As [`Robot::pose`].
    pub fn configuration_matrix(&self, alpha: &[f64]) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(6, self.thruster_count());
        for i in 0..self.thruster_count() {
            a.set_column(i, &self.column(i, alpha).column);
        }
        a
    }
}

/// The robot file as written (angles in degrees).
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    #[serde(default)]
    joints: Vec<JointFile>,
    thrusters: Vec<MountFile>,
    /// The default model of every thruster without its own `thrust_range_n`.
    thruster_model: Option<ThrusterModelFile>,
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    name: String,
    /// Limits, or `continuous = true` for a joint without limits (exactly one of the two).
    min_deg: Option<f64>,
    max_deg: Option<f64>,
    #[serde(default)]
    continuous: bool,
    rate_max_deg_s: f64,
    reference_deg: f64,
}

impl JointFile {
    /// The limits (rad): the two keys, or infinite with `continuous = true`.
    fn limits_rad(&self) -> Result<[f64; 2], GeometryError> {
        let invalid = |reason: &str| GeometryError::InvalidJoint {
            joint: self.name.clone(),
            reason: reason.into(),
        };
        match (self.continuous, self.min_deg, self.max_deg) {
            (false, Some(min), Some(max)) => Ok([min.to_radians(), max.to_radians()]),
            (true, None, None) => Ok([f64::NEG_INFINITY, f64::INFINITY]),
            (true, _, _) => Err(invalid(
                "`continuous = true` is a joint without limits: remove min_deg and max_deg",
            )),
            (false, _, _) => Err(invalid(
                "give both min_deg and max_deg, or `continuous = true` for a joint without \
                 limits",
            )),
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct MountFile {
    name: String,
    joint: Option<String>,
    hinge_point_m: Option<[f64; 3]>,
    hinge_axis: Option<[f64; 3]>,
    position_m: [f64; 3],
    direction: [f64; 3],
    /// This thruster's own limits, instead of the `[thruster_model]`.
    thrust_range_n: Option<[f64; 2]>,
    dead_zone_n: Option<[f64; 2]>,
    dead_zone: Option<DeadZone>,
}

/// The first name that occurs twice.
/// The position of `name` among `names`, or the error listing them.
fn index_of<'a>(
    kind: &'static str,
    name: &str,
    names: impl Iterator<Item = &'a str> + Clone,
) -> Result<usize, GeometryError> {
    names
        .clone()
        .position(|n| n == name)
        .ok_or_else(|| GeometryError::UnknownName {
            kind,
            name: name.to_string(),
            known: names.collect::<Vec<_>>().join(", "),
        })
}

fn first_duplicate<'a>(names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let mut seen = std::collections::BTreeSet::new();
    names.into_iter().find(|name| !seen.insert(*name))
}

/// `v` normalised; an error naming the thruster and key if it is non-finite or shorter than
/// [`MIN_DIRECTION_NORM`].
fn unit(thruster: &str, key: &str, v: Vector3<f64>) -> Result<Unit<Vector3<f64>>, GeometryError> {
    // Scaled by its largest component first: the norm of a vector with a component above
    // about 1e154 overflows, and normalising it then gave a zero direction (a dead thruster).
    let scale = v.amax();
    // (Written so that a zero vector, whose scaled form is NaN, fails too.)
    if !(v.iter().all(|x| x.is_finite()) && scale * (v / scale).norm() >= MIN_DIRECTION_NORM) {
        return Err(bad_vector(thruster, key));
    }
    // Normalised as given when its norm is representable, so that ordinary files give the
    // same bits as always (the paper's local scheme turns a 1-ulp change of a direction
    // into a different basin: pool `local` 558 vs 5495 N^2 s).
    let norm = v.norm();
    Ok(if norm.is_normal() {
        Unit::new_normalize(v)
    } else {
        Unit::new_normalize(v / scale)
    })
}

impl RobotFile {
    fn build(self, base_dir: &Path) -> Result<Robot, GeometryError> {
        let joints = self
            .joints
            .into_iter()
            .map(|j| {
                let [min_rad, max_rad] = j.limits_rad()?;
                Ok(Joint {
                    name: j.name,
                    min_rad,
                    max_rad,
                    rate_max_rad_s: j.rate_max_deg_s.to_radians(),
                    reference_rad: j.reference_deg.to_radians(),
                })
            })
            .collect::<Result<Vec<Joint>, GeometryError>>()?;
        // Before the thrusters name their joints: with a joint name used twice, a thruster
        // would otherwise report the other name as unknown.
        if let Some(name) = first_duplicate(joints.iter().map(|j| j.name.as_str())) {
            return Err(GeometryError::DuplicateName {
                kind: "joint",
                name: name.into(),
            });
        }
        let default = match &self.thruster_model {
            None => None,
            Some(file) => Some(file.load(base_dir)?.map_err(|e| GeometryError::ModelKey {
                section: "thruster_model".into(),
                key: e.key.into(),
                reason: e.reason,
            })?),
        };
        let mut mounts = Vec::with_capacity(self.thrusters.len());
        let mut models = Vec::with_capacity(self.thrusters.len());
        for t in self.thrusters {
            models.push(own_model(&t, default.as_ref(), base_dir)?);
            let (position, direction) = (Vector3::from(t.position_m), Vector3::from(t.direction));
            let mount = match t.joint {
                None => {
                    let given = [
                        ("hinge_point_m", t.hinge_point_m.is_some()),
                        ("hinge_axis", t.hinge_axis.is_some()),
                    ];
                    if let Some((key, _)) = given.iter().find(|(_, given)| *given) {
                        return Err(GeometryError::HingeWithoutJoint {
                            thruster: t.name,
                            key: (*key).into(),
                        });
                    }
                    Mount::fixed(t.name, position, direction)?
                }
                Some(name) => {
                    let Some(j) = joints.iter().position(|j| j.name == name) else {
                        return Err(GeometryError::UnknownJoint {
                            thruster: t.name,
                            joint: name,
                        });
                    };
                    let missing = |key: &str| GeometryError::MissingKey {
                        thruster: t.name.clone(),
                        key: key.into(),
                    };
                    let point = t.hinge_point_m.ok_or_else(|| missing("hinge_point_m"))?;
                    let axis = t.hinge_axis.ok_or_else(|| missing("hinge_axis"))?;
                    Mount::on_joint(t.name, j, point.into(), axis.into(), position, direction)?
                }
            };
            mounts.push(mount);
        }
        Robot::new(self.name, joints, mounts, models)
    }
}

/// The model of the thruster `t`: its own limits if it gives `thrust_range_n`, else the
/// robot file's `[thruster_model]`.
fn own_model(
    t: &MountFile,
    default: Option<&ThrusterModel>,
    base_dir: &Path,
) -> Result<ThrusterModel, GeometryError> {
    let own = ThrusterModelFile {
        thrust_range_n: t.thrust_range_n,
        dead_zone_n: t.dead_zone_n,
        dead_zone: t.dead_zone,
        ..ThrusterModelFile::default()
    };
    let key_error = |key: &str, reason: String| GeometryError::ModelKey {
        section: format!("thruster `{}`", t.name),
        key: key.into(),
        reason,
    };
    match (own.is_empty(), default) {
        (true, Some(model)) => Ok(model.clone()),
        (true, None) => Err(key_error(
            "thrust_range_n",
            "missing: the file has no [thruster_model] for it".into(),
        )),
        (false, _) if t.thrust_range_n.is_none() => Err(key_error(
            "thrust_range_n",
            "missing: a thruster's own dead zone goes with its own thrust range".into(),
        )),
        (false, _) => own.load(base_dir)?.map_err(|e| key_error(e.key, e.reason)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(name: &str) -> Robot {
        let path = format!(
            "{}/../../scenarios/robots/{name}",
            env!("CARGO_MANIFEST_DIR")
        );
        Robot::from_file(path).expect("robot loads")
    }

    /// `columns_into` shares the half-angle sine and cosine per joint: the same bits as
    /// `column`, thruster by thruster (karst and tilt3: all on joints; bluerov2-heavy: none).
    #[test]
    fn columns_into_equals_column() {
        for name in ["karst.toml", "tilt3.toml", "bluerov2-heavy.toml"] {
            let robot = robot(name);
            let n = robot.thruster_count();
            let angles: Vec<Vec<f64>> = (0..5)
                .map(|k| {
                    let t = f64::from(k) / 4.0;
                    let j = robot.joints().iter();
                    j.map(|j| j.min_rad + t * (j.max_rad - j.min_rad)).collect()
                })
                .collect();
            for alpha in &angles {
                let mut out = vec![robot.column(0, alpha); n];
                out.iter_mut().for_each(|c| c.column[0] = f64::NAN);
                robot.columns_into(alpha, &mut out);
                for (i, c) in out.iter().enumerate() {
                    assert_eq!(*c, robot.column(i, alpha), "{name}, thruster {i}");
                }
            }
        }
    }
}
