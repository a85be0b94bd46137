//! Parametric 3-D paths in NED.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive};
use crate::ControlError;

/// A smooth-enough curve `s -> p(s)` in NED (m).
pub trait Path {
    /// The point `p(s)` (NED, m).
    fn point(&self, s: f64) -> Vector3<f64>;
    /// The tangent `dp/ds` (m per unit of `s`).
    fn derivative(&self, s: f64) -> Vector3<f64>;
    /// The valid parameter interval `(s_min, s_max)`; bounds may be infinite.
    fn parameter_range(&self) -> (f64, f64);
}

/// The paper's spatial ellipse, eqs. (17)-(19), with every number a parameter:
/// ```text
/// x(s) = a cos(w s),  y(s) = b sin(w s),  z(s) = c sin(w s) + z0
/// ```
/// The paper uses `a = b = 60 m`, `c = 1 m`, `z0 = 5 m`, `w = 0.2618 rad`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ellipse {
    /// Semi-axis `a` along north (m), > 0.
    pub semi_axis_x_m: f64,
    /// Semi-axis `b` along east (m), > 0.
    pub semi_axis_y_m: f64,
    /// Depth offset `z0` (m, positive down).
    pub z_offset_m: f64,
    /// Depth oscillation amplitude `c` (m), >= 0.
    pub z_amplitude_m: f64,
    /// Angular rate `w` (rad per unit of the path parameter), > 0.
    pub rate_rad: f64,
}

impl Ellipse {
    /// Checks that every number is finite, the semi-axes and the rate > 0, amplitude >= 0.
    pub fn validate(&self) -> Result<(), ControlError> {
        positive("semi_axis_x_m", self.semi_axis_x_m)?;
        positive("semi_axis_y_m", self.semi_axis_y_m)?;
        if !self.z_offset_m.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "z_offset_m",
                value: self.z_offset_m,
                reason: "must be finite",
            });
        }
        non_negative("z_amplitude_m", self.z_amplitude_m)?;
        positive("rate_rad", self.rate_rad)
    }
}

impl Path for Ellipse {
    fn point(&self, s: f64) -> Vector3<f64> {
        let (sin, cos) = (self.rate_rad * s).sin_cos();
        Vector3::new(
            self.semi_axis_x_m * cos,
            self.semi_axis_y_m * sin,
            self.z_amplitude_m * sin + self.z_offset_m,
        )
    }

    fn derivative(&self, s: f64) -> Vector3<f64> {
        let (sin, cos) = (self.rate_rad * s).sin_cos();
        Vector3::new(
            -self.semi_axis_x_m * sin,
            self.semi_axis_y_m * cos,
            self.z_amplitude_m * cos,
        ) * self.rate_rad
    }

    /// Unbounded: the ellipse repeats with period `2 pi / w`.
    fn parameter_range(&self) -> (f64, f64) {
        (f64::NEG_INFINITY, f64::INFINITY)
    }
}

/// Straight legs through a list of points; the parameter is the arc length (m) from the
/// first point, in `[0, length]`. Outside that interval the first or last leg is extended,
/// so the tangent stays defined.
#[derive(Clone, Debug, PartialEq)]
pub struct Waypoints {
    points: Vec<Vector3<f64>>,
    /// Arc length at each point: `cumulative[0] = 0`, last = total length.
    cumulative: Vec<f64>,
}

impl Waypoints {
    /// At least two finite points, consecutive points distinct.
    pub fn new(points_ned_m: &[Vector3<f64>]) -> Result<Self, ControlError> {
        if points_ned_m.len() < 2 {
            return Err(ControlError::TooFewWaypoints {
                got: points_ned_m.len(),
            });
        }
        let mut cumulative = Vec::with_capacity(points_ned_m.len());
        cumulative.push(0.0);
        for (leg, pair) in points_ned_m.windows(2).enumerate() {
            let length = (pair[1] - pair[0]).norm();
            if !(length.is_finite() && length > 0.0) {
                return Err(ControlError::DegenerateLeg { leg });
            }
            cumulative.push(cumulative[leg] + length);
        }
        Ok(Self {
            points: points_ned_m.to_vec(),
            cumulative,
        })
    }

    /// The waypoints (NED, m).
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// Total length (m).
    pub fn length_m(&self) -> f64 {
        self.cumulative[self.cumulative.len() - 1]
    }

    /// Index of the leg that holds arc length `s` (a corner belongs to the leg it starts).
    fn leg(&self, s: f64) -> usize {
        let legs = self.points.len() - 1;
        // Number of interior corners at or before s.
        self.cumulative[1..legs].partition_point(|&c| c <= s)
    }
}

impl Path for Waypoints {
    fn point(&self, s: f64) -> Vector3<f64> {
        let leg = self.leg(s);
        self.points[leg] + self.derivative(s) * (s - self.cumulative[leg])
    }

    fn derivative(&self, s: f64) -> Vector3<f64> {
        let leg = self.leg(s);
        (self.points[leg + 1] - self.points[leg]).normalize()
    }

    fn parameter_range(&self) -> (f64, f64) {
        (0.0, self.length_m())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn paper_ellipse() -> Ellipse {
        Ellipse {
            semi_axis_x_m: 60.0,
            semi_axis_y_m: 60.0,
            z_offset_m: 5.0,
            z_amplitude_m: 1.0,
            rate_rad: 0.2618,
        }
    }

    fn central_difference(path: &dyn Path, s: f64, h: f64) -> Vector3<f64> {
        (path.point(s + h) - path.point(s - h)) / (2.0 * h)
    }

    #[test]
    fn ellipse_matches_the_paper_and_its_finite_differences() {
        let e = Ellipse {
            semi_axis_y_m: 40.0,
            z_amplitude_m: 2.0,
            ..paper_ellipse()
        };
        assert!(e.validate().is_ok());
        assert_relative_eq!(paper_ellipse().point(0.0), Vector3::new(60.0, 0.0, 5.0));
        // A quarter turn: w s = pi / 2.
        let quarter = std::f64::consts::FRAC_PI_2 / 0.2618;
        assert_relative_eq!(
            e.point(quarter),
            Vector3::new(0.0, 40.0, 7.0),
            epsilon = 1e-12
        );
        for s in [-7.0, 0.0, 1.3, 6.0, 23.9] {
            assert_relative_eq!(
                e.derivative(s),
                central_difference(&e, s, 1e-4),
                epsilon = 1e-7
            );
        }
        let bad = Ellipse {
            rate_rad: 0.0,
            ..paper_ellipse()
        };
        assert!(bad.validate().is_err());
        let bad = Ellipse {
            z_offset_m: f64::NAN,
            ..paper_ellipse()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn ellipse_parses_from_toml() {
        let e: Ellipse = toml::from_str(
            "semi_axis_x_m = 60.0\nsemi_axis_y_m = 60.0\nz_offset_m = 5.0\nz_amplitude_m = 1.0\nrate_rad = 0.2618\n",
        )
        .unwrap();
        assert_eq!(e, paper_ellipse());
        assert!(toml::from_str::<Ellipse>("semi_axis_x_m = 60.0").is_err());
    }

    #[test]
    fn waypoints_run_at_unit_speed_along_the_legs() {
        let pts = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(3.0, 4.0, 0.0),
            Vector3::new(3.0, 4.0, 2.0),
        ];
        let w = Waypoints::new(&pts).unwrap();
        assert_eq!(w.length_m(), 7.0);
        assert_eq!(w.parameter_range(), (0.0, 7.0));
        assert_relative_eq!(w.point(0.0), pts[0]);
        assert_relative_eq!(w.point(5.0), pts[1], epsilon = 1e-12);
        assert_relative_eq!(w.point(7.0), pts[2], epsilon = 1e-12);
        assert_relative_eq!(w.point(2.5), Vector3::new(1.5, 2.0, 0.0), epsilon = 1e-12);
        assert_relative_eq!(w.point(6.0), Vector3::new(3.0, 4.0, 1.0), epsilon = 1e-12);
        // A corner belongs to the leg it starts; beyond the ends the end legs extend.
        assert_relative_eq!(w.derivative(5.0), Vector3::new(0.0, 0.0, 1.0));
        assert_relative_eq!(
            w.point(-1.0),
            Vector3::new(-0.6, -0.8, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(w.point(8.0), Vector3::new(3.0, 4.0, 3.0), epsilon = 1e-12);
        for s in [0.5, 2.0, 4.9, 5.1, 6.5] {
            assert_relative_eq!(
                w.derivative(s),
                central_difference(&w, s, 1e-5),
                epsilon = 1e-8
            );
            assert_relative_eq!(w.derivative(s).norm(), 1.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn bad_waypoints_are_errors() {
        let a = Vector3::new(1.0, 2.0, 3.0);
        assert_eq!(
            Waypoints::new(&[a]),
            Err(ControlError::TooFewWaypoints { got: 1 })
        );
        assert_eq!(
            Waypoints::new(&[a, a * 2.0, a * 2.0]),
            Err(ControlError::DegenerateLeg { leg: 1 })
        );
        assert!(Waypoints::new(&[a, Vector3::new(f64::NAN, 0.0, 0.0)]).is_err());
    }
}
