//! The paper's figures (6-11) from the cases' traces, as SVG documents.

use nalgebra::Vector3;

use crate::plot::{grid, view_3d, Chart, Series, Series3, XSpan};
use rauv_sim::{CaseResult, Mission, Sample, Scenario, Trace};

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

/// `(t, f(sample))` of every sample of a case.
fn over_time_of(result: &CaseResult, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    result
        .trace
        .samples()
        .iter()
        .map(|s| (s.t_s, f(s)))
        .collect()
}

/// `(t, f(trace, k))` of every sample `k` of a case: the per-thruster and per-joint series.
fn indexed_over_time(result: &CaseResult, f: impl Fn(&Trace, usize) -> f64) -> Vec<(f64, f64)> {
    let trace = &result.trace;
    (0..trace.len())
        .map(|k| (trace.samples()[k].t_s, f(trace, k)))
        .collect()
}

/// One series per case of `f(sample)` over time, in the palette's order.
fn series_over_time(results: &[CaseResult], f: impl Fn(&Sample) -> f64 + Copy) -> Vec<Series> {
    results
        .iter()
        .enumerate()
        .map(|(k, r)| Series::new(r.name.clone(), over_time_of(r, f), k))
        .collect()
}

/// The (east, north) points of a case for the top view: `position(sample)` is NED.
fn top_view(result: &CaseResult, position: impl Fn(&Sample) -> Vector3<f64>) -> Vec<(f64, f64)> {
    result
        .trace
        .samples()
        .iter()
        .map(|s| {
            let p = position(s);
            (p.y, p.x)
        })
        .collect()
}

/// Every figure of a scenario run: titles name the scenario and carry its description,
/// thruster plots are titled by the robot's thruster names, time charts mark the
/// disturbance windows and the leg starts.
///
pub fn figures(scenario: &Scenario, results: &[CaseResult]) -> Vec<Figure> {
    let mut out = Vec::new();
    let Some(first) = results.first() else {
        return out;
    };
    let name = &scenario.name;
    let description = &scenario.description;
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
    let reference3: Vec<[f64; 3]> = first
        .trace
        .samples()
        .iter()
        .map(|s| s.reference_ned_m.into())
        .collect();
    let mut lines3 = vec![Series3 {
        label: "reference".into(),
        points: reference3,
        color: REFERENCE_COLOR.into(),
        dashed: true,
    }];
    for (k, r) in results.iter().enumerate() {
        let points = r
            .trace
            .samples()
            .iter()
            .map(|s| s.position_ned_m.into())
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
            &title("trajectory (NED; \u{25cf} start, \u{25a0} end, \u{25cb} end of the reference)"),
            &lines3,
            ["x north (m)", "y east (m)", "z down (m)"],
            true,
            VIEW,
        ),
    });
    let mut top = vec![
        Series::new("reference", top_view(first, |s| s.reference_ned_m), 0)
            .color(REFERENCE_COLOR)
            .dashed(),
    ];
    top.extend(results.iter().enumerate().map(|(k, r)| {
        Series::new(r.name.clone(), top_view(r, |s| s.position_ned_m), k).start_end()
    }));
    out.push(Figure {
        file_name: "trajectory-top.svg".into(),
        svg: grid(
            &title("top view (\u{25cf} start, \u{25a0} end, \u{25cb} end of the reference)"),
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
    for (i, (axis, label)) in [
        ("x", "x north (m)"),
        ("y", "y east (m)"),
        ("z", "z down (m)"),
    ]
    .into_iter()
    .enumerate()
    {
        let reference = over_time_of(first, |s| s.reference_ned_m[i]);
        let mut series = vec![Series::new("reference", reference, 0)
            .color(REFERENCE_COLOR)
            .dashed()];
        series.extend(series_over_time(results, |s| s.position_ned_m[i]));
        states.push(Chart {
            y_down: axis == "z",
            ..over_time(format!("position {axis}"), label.into(), series)
        });
    }
    for (i, axis) in ["p", "q", "r"].into_iter().enumerate() {
        // A rate reference is drawn only where the mission sets one (station keeping, turns).
        let reference = over_time_of(first, |s| s.omega_ref_rad_s[i]);
        let mut series = Vec::new();
        if reference.iter().any(|p| p.1 != 0.0) {
            series.push(
                Series::new("reference", reference, 0)
                    .color(REFERENCE_COLOR)
                    .dashed(),
            );
        }
        series.extend(series_over_time(results, |s| s.omega_body_rad_s[i]));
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
    let single =
        |file_name: &str, what: &str, y_label: &str, field: fn(&Sample) -> f64, height: f64| {
            Figure {
                file_name: file_name.into(),
                svg: grid(
                    &title(what),
                    &[over_time(
                        String::new(),
                        y_label.into(),
                        series_over_time(results, field),
                    )],
                    1,
                    (VIEW.0, height),
                ),
            }
        };
    out.push(single(
        "error.svg",
        "tracking error",
        "error (m)",
        |s| s.error_m,
        CELL.1 + 40.0,
    ));
    // Energy criterion of all cases on one axis (paper Figure 9).
    out.push(single(
        "energy.svg",
        "energy-like criterion",
        "sum ||F||^2 dt (N^2 s)",
        |s| s.energy_criterion_n2_s,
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
                    series_over_time(results, |s| s.power_w),
                ),
                over_time(
                    "cumulative energy".into(),
                    "energy (Wh)".into(),
                    series_over_time(results, |s| s.electrical_energy_wh),
                ),
            ],
            2,
            CELL,
        ),
    });
    // The joint angles (paper Figures 8c, 11e, 12d).
    let (lo, hi) = robot
        .joints()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), j| {
            let [min, max] = j.span_rad();
            (lo.min(min.to_degrees()), hi.max(max.to_degrees()))
        });
    let angles: Vec<Chart> = robot
        .joints()
        .iter()
        .enumerate()
        .map(|(j, joint)| Chart {
            y_range: Some((lo, hi)),
            ..over_time(
                format!("joint {}", joint.name),
                format!("{} (deg)", joint.name),
                results
                    .iter()
                    .enumerate()
                    .map(|(k, r)| {
                        let angle = |t: &Trace, i: usize| t.alpha_rad(i)[j].to_degrees();
                        Series::new(r.name.clone(), indexed_over_time(r, angle), k)
                    })
                    .collect(),
            )
        })
        .collect();
    if !angles.is_empty() {
        out.push(Figure {
            file_name: "angles.svg".into(),
            svg: grid(&title("joint angles reached"), &angles, 2, CELL),
        });
    }
    for (k, r) in results.iter().enumerate() {
        let per_thruster =
            |series: fn(&Trace, usize) -> &[f64], y_label: &str, y_range: (f64, f64)| {
                robot
                    .mounts()
                    .iter()
                    .enumerate()
                    .map(|(i, mount)| Chart {
                        y_range: Some(y_range),
                        ..over_time(
                            format!("thruster {}", mount.name()),
                            y_label.into(),
                            vec![Series::new(
                                "",
                                indexed_over_time(r, |t, s| series(t, s)[i]),
                                k,
                            )],
                        )
                    })
                    .collect::<Vec<_>>()
            };
        // Thrust in newtons on one axis range shared by the thrusters, fitted to this case's
        // thrusts: the PWM axis's fixed 1100-1900 us hides the small thrusts of the ellipse.
        let thrusts = (0..r.trace.len())
            .flat_map(|s| r.trace.thrust_n(s).iter().copied())
            .filter(|v| v.is_finite());
        let (thrust_lo, thrust_hi) =
            thrusts.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
        out.push(Figure {
            file_name: format!("thrust-{}.svg", r.name),
            svg: grid(
                &title(&format!("{}: thrust per thruster", r.name)),
                &per_thruster(Trace::thrust_n, "thrust (N)", (thrust_lo, thrust_hi)),
                4,
                (360.0, 240.0),
            ),
        });
        // PWM of every thruster (paper Figures 6b, 7b, 8b, 10d, 11d), over the range of
        // every thruster's table (a robot of limits only has no PWM to plot).
        let pwm_range = robot
            .thruster_models()
            .iter()
            .filter_map(|m| m.pwm_range_us())
            .reduce(|[a, b], [c, d]| [a.min(c), b.max(d)]);
        if let Some([pwm_lo, pwm_hi]) = pwm_range {
            out.push(Figure {
                file_name: format!("pwm-{}.svg", r.name),
                svg: grid(
                    &title(&format!("{}: thruster PWM", r.name)),
                    &per_thruster(Trace::pwm_us, "PWM (us)", (pwm_lo, pwm_hi)),
                    4,
                    (360.0, 240.0),
                ),
            });
        }
        // Desired against achieved forces and torques (paper Figure 12b, c): the gap is
        // the allocation residual.
        let wrench: Vec<Chart> = [
            "force x (N)",
            "force y (N)",
            "force z (N)",
            "torque x (N m)",
            "torque y (N m)",
            "torque z (N m)",
        ]
        .iter()
        .enumerate()
        .map(|(axis, label)| {
            let desired = over_time_of(r, |s| s.wrench_desired[axis]);
            let achieved = over_time_of(r, |s| s.wrench_achieved()[axis]);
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
    let mut spans: Vec<XSpan> = [
        ("disturbance", &scenario.disturbances),
        ("injected", &scenario.controller_disturbances),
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
    if let Mission::Legs(legs) = &scenario.mission {
        for pair in first.trace.samples().windows(2) {
            if pair[1].leg != pair[0].leg {
                let name = legs.legs.get(pair[1].leg).map_or("", |l| l.name.as_str());
                spans.push(XSpan {
                    from: pair[1].t_s,
                    to: pair[1].t_s,
                    label: name.to_string(),
                });
            }
        }
    }
    spans
}
