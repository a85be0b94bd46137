//! The paper's figures (6-11) from the case logs, as SVG documents.

use crate::plot::{grid, view_3d, Chart, Series, Series3, XSpan};
use crate::run::{thruster_labels, CaseResult};
use crate::scenario::Scenario;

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

/// Every figure of a scenario run: titles name the scenario and carry its description,
/// thruster plots are titled by the robot's thruster names, time charts mark the
/// disturbance windows and the leg starts.
///
/// # Panics
/// If a log lacks a column of [`crate::log_columns`] (logs made by [`crate::run_case`]
/// have them all).
pub fn figures(scenario: &Scenario, results: &[CaseResult]) -> Vec<Figure> {
    let mut out = Vec::new();
    let Some(first) = results.first() else {
        return out;
    };
    let name = &scenario.name;
    let description = &scenario.file.description;
    // "scenario: what" on the first line, the scenario's description on the second.
    let title = |what: &str| {
        if description.is_empty() {
            format!("{name}: {what}")
        } else {
            format!("{name}: {what}\n{description}")
        }
    };
    let robot = &scenario.robot;
    let spans = time_spans(scenario, first);
    let over_time = |title: String, y_label: String, series: Vec<Series>| Chart {
        title,
        x_label: "time (s)".into(),
        y_label,
        series,
        x_spans: spans.clone(),
        ..Chart::default()
    };

    // Trajectories against the reference (the first case's reference: the path point, the
    // station or the leg reference); each case's start and end marked.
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
            &title("trajectory (NED; start o, end \u{25aa})"),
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
            .map(|(k, r)| Series::new(r.name.clone(), xy(r, "y_m", "x_m"), k).start_end()),
    );
    out.push(Figure {
        file_name: "trajectory-top.svg".into(),
        svg: grid(
            &title("top view (start o, end \u{25aa})"),
            &[Chart {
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
            y_down: axis == "z",
            ..over_time(format!("position {axis}"), label.into(), series)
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
        states.push(over_time(
            format!("angular rate {axis}"),
            format!("{axis} (rad/s)"),
            series,
        ));
    }
    out.push(Figure {
        file_name: "states.svg".into(),
        svg: grid(&title("position and body rates"), &states, 3, CELL),
    });
    let single = |file_name: &str, what: &str, y_label: &str, column: &str, height: f64| Figure {
        file_name: file_name.into(),
        svg: grid(
            &title(what),
            &[over_time(
                String::new(),
                y_label.into(),
                series_over_time(results, column),
            )],
            1,
            (VIEW.0, height),
        ),
    };
    out.push(single(
        "error.svg",
        "tracking error",
        "error (m)",
        "error_m",
        CELL.1 + 40.0,
    ));
    // Energy criterion of all cases on one axis (paper Figure 9).
    out.push(single(
        "energy.svg",
        "energy-like criterion",
        "sum ||F||^2 dt (N^2 s)",
        "energy_criterion_n2_s",
        CELL.1 + 100.0,
    ));
    // What the battery pays: electrical power and its running total.
    out.push(Figure {
        file_name: "power.svg".into(),
        svg: grid(
            &title("electrical power of the thrusters (bench table)"),
            &[
                over_time(
                    "power".into(),
                    "power (W)".into(),
                    series_over_time(results, "power_w"),
                ),
                over_time(
                    "cumulative energy".into(),
                    "energy (Wh)".into(),
                    series_over_time(results, "electrical_energy_wh"),
                ),
            ],
            2,
            CELL,
        ),
    });
    // The joint angles (paper Figures 8c, 11e, 12d).
    let (lo, hi) = robot
        .joints
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), j| {
            (
                lo.min(j.min_rad.to_degrees()),
                hi.max(j.max_rad.to_degrees()),
            )
        });
    let angles: Vec<Chart> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| Chart {
            y_range: Some((lo, hi)),
            ..over_time(
                format!("joint {}", joint.name),
                format!("{} (deg)", joint.name),
                series_over_time(results, &format!("alpha_{}_deg", j + 1)),
            )
        })
        .collect();
    if !angles.is_empty() {
        out.push(Figure {
            file_name: "angles.svg".into(),
            svg: grid(&title("joint angles reached"), &angles, 2, CELL),
        });
    }
    let labels = thruster_labels(robot);
    for (k, r) in results.iter().enumerate() {
        let per_thruster = |prefix: &str, unit: &str, y_label: &str, y_range: (f64, f64)| {
            robot
                .mounts
                .iter()
                .zip(&labels)
                .map(|(mount, label)| Chart {
                    y_range: Some(y_range),
                    ..over_time(
                        format!("thruster {}", mount.name),
                        y_label.into(),
                        vec![Series::new(
                            "",
                            xy(r, "t_s", &format!("{prefix}_{label}_{unit}")),
                            k,
                        )],
                    )
                })
                .collect::<Vec<_>>()
        };
        // Thrust in newtons on one axis range shared by the thrusters, fitted to this case's
        // thrusts: the PWM axis's fixed 1100-1900 us hides the small thrusts of the ellipse.
        let thrusts = labels
            .iter()
            .flat_map(|l| column(r, &format!("thrust_{l}_n")).iter().copied())
            .filter(|v| v.is_finite());
        let (thrust_lo, thrust_hi) =
            thrusts.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
        out.push(Figure {
            file_name: format!("thrust-{}.svg", r.name),
            svg: grid(
                &title(&format!("{}: thrust per thruster", r.name)),
                &per_thruster("thrust", "n", "thrust (N)", (thrust_lo, thrust_hi)),
                4,
                (360.0, 240.0),
            ),
        });
        // PWM of every thruster (paper Figures 6b, 7b, 8b, 10d, 11d).
        let [pwm_lo, pwm_hi] = robot.thruster.pwm_range_us();
        out.push(Figure {
            file_name: format!("pwm-{}.svg", r.name),
            svg: grid(
                &title(&format!("{}: thruster PWM", r.name)),
                &per_thruster("pwm", "us", "PWM (us)", (pwm_lo, pwm_hi)),
                4,
                (360.0, 240.0),
            ),
        });
        // Desired against achieved forces and torques (paper Figure 12b, c): the gap is
        // the allocation residual.
        let wrench: Vec<Chart> = [
            ("fx", "n", "force x (N)"),
            ("fy", "n", "force y (N)"),
            ("fz", "n", "force z (N)"),
            ("tx", "n_m", "torque x (N m)"),
            ("ty", "n_m", "torque y (N m)"),
            ("tz", "n_m", "torque z (N m)"),
        ]
        .iter()
        .map(|(axis, unit, label)| {
            let desired = xy(r, "t_s", &format!("{axis}_d_{unit}"));
            let residual = column(r, &format!("{axis}_res_{unit}"));
            let achieved = desired
                .iter()
                .zip(residual)
                .map(|(&(t, d), res)| (t, d - res))
                .collect();
            over_time(
                label.to_string(),
                label.to_string(),
                vec![
                    Series::new("desired", desired, 0)
                        .color(REFERENCE_COLOR)
                        .dashed(),
                    Series::new("achieved", achieved, k),
                ],
            )
        })
        .collect();
        out.push(Figure {
            file_name: format!("wrench-{}.svg", r.name),
            svg: grid(
                &title(&format!("{}: desired and achieved body wrench", r.name)),
                &wrench,
                3,
                (400.0, 260.0),
            ),
        });
    }
    out
}

/// The disturbance windows of the scenario (shaded) and the leg starts of the first case
/// (lines), for the time charts.
fn time_spans(scenario: &Scenario, first: &CaseResult) -> Vec<XSpan> {
    let file = &scenario.file;
    let mut spans: Vec<XSpan> = [
        ("disturbance", &file.disturbances),
        ("injected", &file.controller_disturbances),
    ]
    .iter()
    .flat_map(|(label, pulses)| {
        pulses.iter().map(|p| XSpan {
            from: p.start_s,
            to: p.end_s,
            label: label.to_string(),
        })
    })
    .collect();
    if let crate::Mission::Legs(legs) = &scenario.mission {
        let (t, leg) = (column(first, "t_s"), column(first, "leg"));
        for k in 1..leg.len() {
            if leg[k] != leg[k - 1] {
                let name = legs
                    .legs
                    .get(leg[k] as usize)
                    .map_or("", |l| l.name.as_str());
                spans.push(XSpan {
                    from: t[k],
                    to: t[k],
                    label: name.to_string(),
                });
            }
        }
    }
    spans
}
