//! 3-D line-of-sight path following (Breivik and Fossen).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, time_step};
use crate::{wrap_angle_rad, ControlError, Path};

/// Settings of the line-of-sight guidance (scenario data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LosSettings {
    /// Lookahead distance `Delta` (m), > 0: smaller converges harder. Default 5.
    pub lookahead_m: f64,
    /// Desired total speed `U_d` (m/s), >= 0. Default 2 (the paper's path-following run).
    pub speed_m_s: f64,
    /// Gain `gamma` of the along-track error in the path-parameter update (1/s), >= 0.
    /// Default 0.5.
    pub along_track_gain_per_s: f64,
}

impl Default for LosSettings {
    fn default() -> Self {
        Self {
            lookahead_m: 5.0,
            speed_m_s: 2.0,
            along_track_gain_per_s: 0.5,
        }
    }
}

impl LosSettings {
    /// Checks the ranges stated on each field.
    pub fn validate(&self) -> Result<(), ControlError> {
        positive("lookahead_m", self.lookahead_m)?;
        non_negative("speed_m_s", self.speed_m_s)?;
        non_negative("along_track_gain_per_s", self.along_track_gain_per_s)
    }
}

/// What the guidance asks for, and the errors it saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LosOutput {
    /// Desired course (azimuth of the velocity) `chi_d` from north toward east, in
    /// `(-pi, pi]` (rad). Use as the desired heading (yaw) when sideslip is neglected.
    pub course_rad: f64,
    /// Desired elevation `upsilon_d`, positive climbing (nose up, z decreasing) (rad). Use as
    /// the desired pitch (ZYX pitch has the same sign).
    pub elevation_rad: f64,
    /// Desired total speed `U_d` (m/s).
    pub speed_m_s: f64,
    /// Along-track error `s_e` (m): positive when the robot is ahead of the path point.
    pub along_track_m: f64,
    /// Cross-track error `e` (m): positive when the robot is to the right (starboard) of the
    /// path, looking along it.
    pub cross_track_m: f64,
    /// Vertical-track error `h` (m): positive when the robot is below the path.
    pub vertical_track_m: f64,
    /// Path parameter `s` at which the errors were taken.
    pub path_parameter: f64,
    /// Its rate `s_dot` used for the update (per second).
    pub path_parameter_rate: f64,
    /// The path point `p(s)` (NED, m).
    pub path_point_ned_m: Vector3<f64>,
    /// Azimuth of the path tangent `pi_h` (rad).
    pub path_azimuth_rad: f64,
    /// Elevation of the path tangent `pi_v`, positive climbing (rad).
    pub path_elevation_rad: f64,
}

/// Line-of-sight guidance along a [`Path`], carrying the path parameter `s` between samples.
///
/// ```text
/// pi_h = atan2(y', x'),  pi_v = atan2(-z', sqrt(x'^2 + y'^2))          (NED, z down)
/// (s_e, e, h) = R_p^T (p - p(s)),  R_p = Rz(pi_h) Ry(pi_v)
/// chi_d = pi_h + atan(-e / Delta)
/// upsilon_d = pi_v + atan(h / sqrt(e^2 + Delta^2))
/// s_dot = (U_d cos(chi_r) cos(upsilon_r) + gamma s_e) / |p'(s)|
/// ```
/// with `chi_r = atan(-e/Delta)`, `upsilon_r = atan(h/sqrt(e^2+Delta^2))`. The path frame
/// `R_p` is the frame of a vehicle with yaw `pi_h`, pitch `pi_v` and no roll, so `e` points
/// to starboard and `h` down; `s` then advances by explicit Euler, `s <- s + s_dot dt`,
/// clamped to the path's parameter range.
#[derive(Clone, Debug)]
pub struct LosGuidance {
    settings: LosSettings,
    parameter: f64,
}

impl LosGuidance {
    /// Validates the settings; the path parameter starts at `initial_parameter`.
    pub fn new(settings: LosSettings, initial_parameter: f64) -> Result<Self, ControlError> {
        settings.validate()?;
        if !initial_parameter.is_finite() {
            return Err(ControlError::NotFinite {
                what: "initial path parameter",
            });
        }
        Ok(Self {
            settings,
            parameter: initial_parameter,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &LosSettings {
        &self.settings
    }

    /// The current path parameter `s`.
    pub fn parameter(&self) -> f64 {
        self.parameter
    }

    /// Guidance for the robot at `position_ned_m`; then advances `s` over `dt_s`.
    pub fn update(
        &mut self,
        path: &dyn Path,
        position_ned_m: &Vector3<f64>,
        dt_s: f64,
    ) -> Result<LosOutput, ControlError> {
        time_step(dt_s)?;
        if !position_ned_m.iter().all(|x| x.is_finite()) {
            return Err(ControlError::NotFinite {
                what: "position_ned_m",
            });
        }
        let s = self.parameter;
        let point = path.point(s);
        let tangent = path.derivative(s);
        let tangent_norm = tangent.norm();
        let finite_point = point.iter().all(|x| x.is_finite());
        if !(tangent_norm.is_finite() && tangent_norm > 0.0 && finite_point) {
            return Err(ControlError::DegenerateTangent { parameter: s });
        }
        let azimuth = tangent.y.atan2(tangent.x);
        let elevation = (-tangent.z).atan2(tangent.x.hypot(tangent.y));
        // (s_e, e, h) = Ry(pi_v)^T Rz(pi_h)^T (p - p(s)).
        let d = position_ned_m - point;
        let (sin_h, cos_h) = azimuth.sin_cos();
        let (sin_v, cos_v) = elevation.sin_cos();
        let a = cos_h * d.x + sin_h * d.y;
        let cross = -sin_h * d.x + cos_h * d.y;
        let along = cos_v * a - sin_v * d.z;
        let vertical = sin_v * a + cos_v * d.z;
        let delta = self.settings.lookahead_m;
        let course_rel = (-cross / delta).atan();
        let elevation_rel = (vertical / cross.hypot(delta)).atan();
        let s_dot = (self.settings.speed_m_s * course_rel.cos() * elevation_rel.cos()
            + self.settings.along_track_gain_per_s * along)
            / tangent_norm;
        let (s_min, s_max) = path.parameter_range();
        self.parameter = (s + s_dot * dt_s).clamp(s_min, s_max);
        Ok(LosOutput {
            course_rad: wrap_angle_rad(azimuth + course_rel),
            elevation_rad: elevation + elevation_rel,
            speed_m_s: self.settings.speed_m_s,
            along_track_m: along,
            cross_track_m: cross,
            vertical_track_m: vertical,
            path_parameter: s,
            path_parameter_rate: s_dot,
            path_point_ned_m: point,
            path_azimuth_rad: azimuth,
            path_elevation_rad: elevation,
        })
    }
}
