//! The paper's figures (6-11) from the case logs, as SVG documents.

use crate::plot::{grid, view_3d, Chart, Series, Series3};
use crate::run::CaseResult;

/// Size of one chart cell (px).
const CELL: (f64, f64) = (460.0, 300.0);
/// Size of a map or 3-D view (px).
const VIEW: (f64, f64) = (720.0, 560.0);
/// Colour of references (paths, setpoints).
const REFERENCE_COLOR: &str = "#555555";

/// A named SVG document.
pub struct Figure {
    /// File name (e.g. `energy.svg`).
    pub file_name: String,
    /// SVG text.
    pub svg: String,
}

fn column<'a>(result: &'a CaseResult, name: &str) -> &'a [f64] {
    result
        .log
        .column(name)
        .unwrap_or_else(|| panic!("every log has column `{name}`"))
}

fn xy(result: &CaseResult, x: &str, y: &str) -> Vec<(f64, f64)> {
    column(result, x)
        .iter()
        .zip(column(result, y))
        .map(|(&a, &b)| (a, b))
        .collect()
}

fn series_over_time(results: &[CaseResult], name: &str) -> Vec<Series> {
    results
        .iter()
        .enumerate()
        .map(|(k, r)| Series::new(r.name.clone(), xy(r, "t_s", name), k))
        .collect()
}

/// Every figure of a scenario run. `thrusters` and `joints` are the robot's counts;
/// `joint_names` label the angle plots; `pwm_range` bounds the PWM axes (us).
///
/// # Panics
/// If a log lacks a column of [`crate::log_columns`] (logs made by [`crate::run_case`]
/// have them all).
pub fn figures(
    scenario: &str,
    results: &[CaseResult],
    joint_names: &[String],
    thrusters: usize,
    pwm_range: (f64, f64),
    angle_range_deg: (f64, f64),
) -> Vec<Figure> {
    let mut out = Vec::new();
    let Some(first) = results.first() else {
        return out;
    };
    // Trajectories against the reference (the first case's reference: the path point, the
    // station or the leg reference).
    let reference3: Vec<[f64; 3]> = (0..first.log.len())
        .map(|r| ["x_ref_m", "y_ref_m", "z_ref_m"].map(|c| column(first, c)[r]))
        .collect();
    let mut lines3 = vec![Series3 {
        label: "reference".into(),
        points: reference3,
        color: REFERENCE_COLOR.into(),
        dashed: true,
    }];
    for (k, r) in results.iter().enumerate() {
        let points = (0..r.log.len())
            .map(|row| ["x_m", "y_m", "z_m"].map(|c| column(r, c)[row]))
            .collect();
        lines3.push(Series3 {
            label: r.name.clone(),
            points,
            color: crate::plot::PALETTE[k % crate::plot::PALETTE.len()].into(),
            dashed: false,
        });
    }
    out.push(Figure {
        file_name: "trajectory-3d.svg".into(),
        svg: view_3d(
            &format!("{scenario}: trajectory (NED)"),
            &lines3,
            ["x north (m)", "y east (m)", "z down (m)"],
            true,
            VIEW,
        ),
    });
    let mut top = vec![Series::new("reference", xy(first, "y_ref_m", "x_ref_m"), 0)
        .color(REFERENCE_COLOR)
        .dashed()];
    top.extend(
        results
            .iter()
            .enumerate()
            .map(|(k, r)| Series::new(r.name.clone(), xy(r, "y_m", "x_m"), k)),
    );
    out.push(Figure {
        file_name: "trajectory-top.svg".into(),
        svg: grid(
            "",
            &[Chart {
                title: format!("{scenario}: top view"),
                x_label: "y east (m)".into(),
                y_label: "x north (m)".into(),
                series: top,
                equal_aspect: true,
                ..Chart::default()
            }],
            1,
            VIEW,
        ),
    });
    // Positions and rates against their references (paper Figures 10a,b and 11a,b).
    let mut states = Vec::new();
    for (axis, label) in [
        ("x", "x north (m)"),
        ("y", "y east (m)"),
        ("z", "z down (m)"),
    ] {
        let mut series =
            vec![
                Series::new("reference", xy(first, "t_s", &format!("{axis}_ref_m")), 0)
                    .color(REFERENCE_COLOR)
                    .dashed(),
            ];
        series.extend(series_over_time(results, &format!("{axis}_m")));
        states.push(Chart {
            title: format!("position {axis}"),
            x_label: "time (s)".into(),
            y_label: label.into(),
            series,
            y_down: axis == "z",
            ..Chart::default()
        });
    }
    for axis in ["p", "q", "r"] {
        // A rate reference is drawn only where the mission sets one (station keeping, turns).
        let reference = xy(first, "t_s", &format!("{axis}_ref_rad_s"));
        let mut series = Vec::new();
        if reference.iter().any(|p| p.1 != 0.0) {
            series.push(
                Series::new("reference", reference, 0)
                    .color(REFERENCE_COLOR)
                    .dashed(),
            );
        }
        series.extend(series_over_time(results, &format!("{axis}_rad_s")));
        states.push(Chart {
            title: format!("angular rate {axis}"),
            x_label: "time (s)".into(),
            y_label: format!("{axis} (rad/s)"),
            series,
            ..Chart::default()
        });
    }
    out.push(Figure {
        file_name: "states.svg".into(),
        svg: grid(
            &format!("{scenario}: position and body rates"),
            &states,
            3,
            CELL,
        ),
    });
    out.push(Figure {
        file_name: "error.svg".into(),
        svg: grid(
            "",
            &[Chart {
                title: format!("{scenario}: tracking error"),
                x_label: "time (s)".into(),
                y_label: "error (m)".into(),
                series: series_over_time(results, "error_m"),
                ..Chart::default()
            }],
            1,
            (VIEW.0, CELL.1 + 40.0),
        ),
    });
    // Energy criterion of all cases on one axis (paper Figure 9).
    out.push(Figure {
        file_name: "energy.svg".into(),
        svg: grid(
            "",
            &[Chart {
                title: format!("{scenario}: energy-like criterion"),
                x_label: "time (s)".into(),
                y_label: "sum ||F||^2 dt (N^2 s)".into(),
                series: series_over_time(results, "energy_criterion_n2_s"),
                ..Chart::default()
            }],
            1,
            (VIEW.0, CELL.1 + 100.0),
        ),
    });
    // The joint angles (paper Figures 8c, 11e, 12d).
    let angles: Vec<Chart> = joint_names
        .iter()
        .enumerate()
        .map(|(j, name)| Chart {
            title: format!("joint {name}"),
            x_label: "time (s)".into(),
            y_label: format!("{name} (deg)"),
            series: series_over_time(results, &format!("alpha_{}_deg", j + 1)),
            y_range: Some(angle_range_deg),
            ..Chart::default()
        })
        .collect();
    if !angles.is_empty() {
        out.push(Figure {
            file_name: "angles.svg".into(),
            svg: grid(
                &format!("{scenario}: joint angles reached"),
                &angles,
                2,
                CELL,
            ),
        });
    }
    for (k, r) in results.iter().enumerate() {
        // PWM of every thruster (paper Figures 6b, 7b, 8b, 10d, 11d).
        let pwm: Vec<Chart> = (1..=thrusters)
            .map(|i| Chart {
                title: format!("thruster {i}"),
                x_label: "time (s)".into(),
                y_label: "PWM (us)".into(),
                series: vec![Series::new("", xy(r, "t_s", &format!("pwm_{i}_us")), k)],
                y_range: Some(pwm_range),
                ..Chart::default()
            })
            .collect();
        out.push(Figure {
            file_name: format!("pwm-{}.svg", r.name),
            svg: grid(
                &format!("{scenario}, {}: thruster PWM", r.name),
                &pwm,
                4,
                (360.0, 240.0),
            ),
        });
        // Desired forces and torques (paper Figure 12b, c).
        let wrench: Vec<Chart> = [
            ("fx_d_n", "force x (N)"),
            ("fy_d_n", "force y (N)"),
            ("fz_d_n", "force z (N)"),
            ("tx_d_n_m", "torque x (N m)"),
            ("ty_d_n_m", "torque y (N m)"),
            ("tz_d_n_m", "torque z (N m)"),
        ]
        .iter()
        .map(|(c, label)| Chart {
            title: label.to_string(),
            x_label: "time (s)".into(),
            y_label: label.to_string(),
            series: vec![Series::new("", xy(r, "t_s", c), k)],
            ..Chart::default()
        })
        .collect();
        out.push(Figure {
            file_name: format!("wrench-{}.svg", r.name),
            svg: grid(
                &format!("{scenario}, {}: desired body wrench", r.name),
                &wrench,
                3,
                (400.0, 260.0),
            ),
        });
    }
    out
}
