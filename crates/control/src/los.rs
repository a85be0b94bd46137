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
///
/// # Memory
/// [`LosGuidance::update`] does not allocate (nor do the paths' `point` and `derivative`;
/// [`crate::Waypoints::new`] allocates its two vectors once).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ellipse, Waypoints};
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn settings() -> LosSettings {
        LosSettings {
            lookahead_m: 5.0,
            speed_m_s: 2.0,
            along_track_gain_per_s: 0.5,
        }
    }

    fn north_line() -> Waypoints {
        Waypoints::new(&[Vector3::zeros(), Vector3::new(10_000.0, 0.0, 0.0)]).unwrap()
    }

    /// A point that moves at the desired speed exactly along the desired course and
    /// elevation (perfect heading and pitch control), by explicit Euler.
    fn kinematic_run(
        path: &dyn Path,
        start: Vector3<f64>,
        s0: f64,
        seconds: f64,
    ) -> Vec<LosOutput> {
        let dt = 0.05;
        let mut los = LosGuidance::new(settings(), s0).unwrap();
        let mut p = start;
        let mut log = Vec::new();
        for _ in 0..(seconds / dt).round() as usize {
            let out = los.update(path, &p, dt).unwrap();
            let (chi, ups) = (out.course_rad, out.elevation_rad);
            p += Vector3::new(ups.cos() * chi.cos(), ups.cos() * chi.sin(), -ups.sin())
                * out.speed_m_s
                * dt;
            log.push(out);
        }
        log
    }

    #[test]
    fn cross_and_vertical_track_errors_vanish_on_a_straight_line() {
        let log = kinematic_run(&north_line(), Vector3::new(-3.0, 20.0, 8.0), 0.0, 120.0);
        // Cross-track shrinks monotonically: e' = -U e / sqrt(e^2 + Delta^2) (small-h form).
        for pair in log.windows(2) {
            assert!(pair[1].cross_track_m.abs() < pair[0].cross_track_m.abs() + 1e-12);
        }
        let last = log.last().unwrap();
        assert!(
            last.cross_track_m.abs() < 1e-4,
            "e = {}",
            last.cross_track_m
        );
        assert!(
            last.vertical_track_m.abs() < 1e-4,
            "h = {}",
            last.vertical_track_m
        );
        assert!(
            last.along_track_m.abs() < 1e-3,
            "s_e = {}",
            last.along_track_m
        );
        assert_relative_eq!(last.course_rad, 0.0, epsilon = 1e-4);
        assert_relative_eq!(last.path_parameter_rate, 2.0, epsilon = 1e-3);
    }

    #[test]
    fn sloped_line_is_followed_too() {
        // Descending 45 deg toward north-east: pi_v = -45 deg (nose down).
        let path = Waypoints::new(&[
            Vector3::zeros(),
            Vector3::new(3000.0, 3000.0, 3000.0 * 2f64.sqrt()),
        ])
        .unwrap();
        let log = kinematic_run(&path, Vector3::new(5.0, -10.0, -4.0), 0.0, 150.0);
        let last = log.last().unwrap();
        assert_relative_eq!(
            last.path_azimuth_rad,
            std::f64::consts::FRAC_PI_4,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            last.path_elevation_rad,
            -std::f64::consts::FRAC_PI_4,
            epsilon = 1e-12
        );
        assert!(
            last.cross_track_m.abs() < 1e-3 && last.vertical_track_m.abs() < 1e-3,
            "{last:?}"
        );
    }

    #[test]
    fn paper_ellipse_is_followed_from_the_paper_start() {
        let ellipse = Ellipse {
            semi_axis_x_m: 60.0,
            semi_axis_y_m: 60.0,
            z_offset_m: 5.0,
            z_amplitude_m: 1.0,
            rate_rad: 0.2618,
        };
        let log = kinematic_run(&ellipse, Vector3::new(64.0, 3.0, 0.0), 0.0, 120.0);
        // On a curve of radius 60 m the kinematic LOS point keeps a small offset only.
        let late = &log[log.len() / 2..];
        let worst = late
            .iter()
            .map(|o| o.cross_track_m.abs().max(o.vertical_track_m.abs()))
            .fold(0.0, f64::max);
        assert!(worst < 0.5, "worst late error {worst} m");
        // The path point ran at about U_d / |p'| = 2 / (60 * 0.2618) per second.
        let s_end = log.last().unwrap().path_parameter;
        assert!(
            (s_end - 120.0 * 2.0 / (60.0 * 0.2618)).abs() < 1.0,
            "s = {s_end}"
        );
    }

    #[test]
    fn path_parameter_advances_at_speed_over_tangent_norm_on_the_path() {
        let ellipse = Ellipse {
            semi_axis_x_m: 60.0,
            semi_axis_y_m: 30.0,
            z_offset_m: 5.0,
            z_amplitude_m: 1.0,
            rate_rad: 0.2618,
        };
        let s = 1.3;
        let mut los = LosGuidance::new(settings(), s).unwrap();
        let out = los.update(&ellipse, &ellipse.point(s), 0.1).unwrap();
        assert!(
            out.along_track_m.abs() < 1e-12
                && out.cross_track_m.abs() < 1e-12
                && out.vertical_track_m.abs() < 1e-12
        );
        let rate = 2.0 / ellipse.derivative(s).norm();
        assert_relative_eq!(out.path_parameter_rate, rate, epsilon = 1e-12);
        assert_relative_eq!(los.parameter(), s + rate * 0.1, epsilon = 1e-12);
        // On the path the desired direction is the tangent.
        let t = ellipse.derivative(s).normalize();
        let (chi, ups) = (out.course_rad, out.elevation_rad);
        assert_relative_eq!(
            Vector3::new(ups.cos() * chi.cos(), ups.cos() * chi.sin(), -ups.sin()),
            t,
            epsilon = 1e-12
        );
    }

    #[test]
    fn signs_follow_ned() {
        let path = north_line();
        let mut los = LosGuidance::new(settings(), 100.0).unwrap();
        // To starboard (east) of a north-going path: steer to port, by atan(e / Delta).
        let out = los
            .update(&path, &Vector3::new(100.0, 10.0, 0.0), 0.1)
            .unwrap();
        assert_relative_eq!(out.cross_track_m, 10.0, epsilon = 1e-12);
        assert_relative_eq!(out.course_rad, -(10.0f64 / 5.0).atan(), epsilon = 1e-12);
        // Below the path (z larger): climb (positive elevation).
        let mut los = LosGuidance::new(settings(), 100.0).unwrap();
        let out = los
            .update(&path, &Vector3::new(100.0, 0.0, 3.0), 0.1)
            .unwrap();
        assert_relative_eq!(out.vertical_track_m, 3.0, epsilon = 1e-12);
        assert_relative_eq!(out.elevation_rad, (3.0f64 / 5.0).atan(), epsilon = 1e-12);
        // Ahead of the path point: the point speeds up.
        let mut los = LosGuidance::new(settings(), 100.0).unwrap();
        let out = los
            .update(&path, &Vector3::new(104.0, 0.0, 0.0), 0.1)
            .unwrap();
        assert_relative_eq!(out.along_track_m, 4.0, epsilon = 1e-12);
        assert_relative_eq!(out.path_parameter_rate, 2.0 + 0.5 * 4.0, epsilon = 1e-12);
        // A south-going path, robot to its port (east) side: steer west of south, which
        // wraps to a course just above -pi.
        let south = Waypoints::new(&[Vector3::zeros(), Vector3::new(-100.0, 0.0, 0.0)]).unwrap();
        let mut los = LosGuidance::new(settings(), 10.0).unwrap();
        let out = los
            .update(&south, &Vector3::new(-10.0, 1.0, 0.0), 0.1)
            .unwrap();
        assert_relative_eq!(out.cross_track_m, -1.0, epsilon = 1e-12);
        let expected = -std::f64::consts::PI + 0.2f64.atan();
        assert_relative_eq!(out.course_rad, expected, epsilon = 1e-12);
    }

    #[test]
    fn parameter_stays_in_range_and_bad_inputs_are_errors() {
        let path = Waypoints::new(&[Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0)]).unwrap();
        let mut los = LosGuidance::new(settings(), 9.9).unwrap();
        los.update(&path, &Vector3::new(20.0, 0.0, 0.0), 1.0)
            .unwrap();
        assert_eq!(los.parameter(), 10.0);
        assert!(los
            .update(&path, &Vector3::new(f64::NAN, 0.0, 0.0), 0.1)
            .is_err());
        assert!(los.update(&path, &Vector3::zeros(), 0.0).is_err());
        assert!(LosGuidance::new(
            LosSettings {
                lookahead_m: 0.0,
                ..settings()
            },
            0.0
        )
        .is_err());
        assert!(LosGuidance::new(settings(), f64::NAN).is_err());
        struct Point;
        impl Path for Point {
            fn point(&self, _: f64) -> Vector3<f64> {
                Vector3::zeros()
            }
            fn derivative(&self, _: f64) -> Vector3<f64> {
                Vector3::zeros()
            }
            fn parameter_range(&self) -> (f64, f64) {
                (0.0, 1.0)
            }
        }
        assert_eq!(
            LosGuidance::new(settings(), 0.5)
                .unwrap()
                .update(&Point, &Vector3::zeros(), 0.1),
            Err(ControlError::DegenerateTangent { parameter: 0.5 })
        );
    }

    #[test]
    fn settings_parse_with_defaults() {
        let s: LosSettings = toml::from_str("lookahead_m = 8.0\n").unwrap();
        assert_eq!(s.lookahead_m, 8.0);
        assert_eq!(s.speed_m_s, LosSettings::default().speed_m_s);
        assert!(toml::from_str::<LosSettings>("lookahead = 8.0\n").is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn errors_are_the_offset_in_the_path_frame(
            s in -20.0f64..20.0,
            offset in proptest::collection::vec(-10.0f64..10.0, 3),
        ) {
            // The errors are an orthonormal change of frame: same length as the offset, and
            // the along-track component is the projection on the unit tangent.
            let ellipse = Ellipse { semi_axis_x_m: 50.0, semi_axis_y_m: 30.0, z_offset_m: 2.0, z_amplitude_m: 4.0, rate_rad: 0.3 };
            let d = Vector3::from_column_slice(&offset);
            let mut los = LosGuidance::new(settings(), s).unwrap();
            let out = los.update(&ellipse, &(ellipse.point(s) + d), 0.1).unwrap();
            let errors = Vector3::new(out.along_track_m, out.cross_track_m, out.vertical_track_m);
            prop_assert!((errors.norm() - d.norm()).abs() < 1e-9);
            prop_assert!((out.along_track_m - d.dot(&ellipse.derivative(s).normalize())).abs() < 1e-9);
            // Cross-track is horizontal: the offset along the horizontal normal to the tangent.
            let t = ellipse.derivative(s);
            let right = Vector3::new(-t.y, t.x, 0.0).normalize();
            prop_assert!((out.cross_track_m - d.dot(&right)).abs() < 1e-9);
        }
    }
}
