//! The figures of a configuration map: heat maps over the first two joints (best over any
//! others), line charts for one joint, the priority regions. See docs/map.md.

use rauv_sim::config_map::{smallest, ConfigMap, DemandClass, PointValues};

use crate::figures::Figure;
use crate::plot::{self, CategoryMap, Chart, HeatMap, Panel, Series};

/// Size of one heat-map panel (px).
const MAP_CELL: (f64, f64) = (460.0, 400.0);
/// Size of one line chart of a one-joint map (px).
const LINE_CELL: (f64, f64) = (560.0, 340.0);
/// Size of one panel of the regions figure (px): room for the longest legend label.
const REGION_CELL: (f64, f64) = (540.0, 400.0);
/// Top of the score axis of a one-joint regions chart (twice the best), unless twice the
/// factor is higher.
const SCORE_AXIS_TOP: f64 = 2.0;
/// Heat-map panels per row.
const MAP_COLUMNS: usize = 3;
/// Label and colour of each set of classes within the factor, indexed by the bit mask
/// (bit c: class c of [`DemandClass::ALL`]); mask 0 is drawn as missing.
const COMBINATIONS: [(&str, &str); 7] = [
    ("surge", plot::PALETTE[0]),
    ("sway/heave", plot::PALETTE[1]),
    ("surge + sway/heave", plot::PALETTE[3]),
    ("rotation", plot::PALETTE[2]),
    ("surge + rotation", plot::PALETTE[5]),
    ("sway/heave + rotation", plot::PALETTE[4]),
    ("all three", plot::PALETTE[7]),
];

/// Short axis name of signed axis `s` within its kind (`+x` .. `-z`).
fn short_axis(s: usize) -> &'static str {
    ["+x", "-x", "+y", "-y", "+z", "-z"][s % 6]
}

/// Panel title of signed axis `s` (0..12): its axis and the motion it makes.
fn axis_title(s: usize) -> String {
    let motion = ["surge", "sway", "heave", "roll", "pitch", "yaw"][s / 2];
    format!("{} ({motion})", short_axis(s))
}

/// Display name of a class.
fn class_label(c: DemandClass) -> String {
    c.name().replace('_', "/")
}

/// A per-axis quantity drawn as one figure: six panels (or series), one per signed axis.
struct Quantity {
    /// File stem.
    file: &'static str,
    /// Figure title.
    title: &'static str,
    /// First signed axis (0: forces, 6: torques).
    offset: usize,
    /// Colour-bar or y-axis label, with unit.
    label: &'static str,
    /// An effort (log scale, best is smallest) rather than a largest wrench.
    effort: bool,
}

const QUANTITIES: [Quantity; 4] = [
    Quantity {
        file: "max-force",
        title: "largest force along each axis alone",
        offset: 0,
        label: "force (N)",
        effort: false,
    },
    Quantity {
        file: "max-torque",
        title: "largest torque about each axis alone",
        offset: 6,
        label: "torque (N m)",
        effort: false,
    },
    Quantity {
        file: "effort-force",
        title: "effort ||F||^2 of a 1 N force",
        offset: 0,
        label: "effort (N^2)",
        effort: true,
    },
    Quantity {
        file: "effort-torque",
        title: "effort ||F||^2 of a 1 N m torque",
        offset: 6,
        label: "effort (N^2)",
        effort: true,
    },
];

impl Quantity {
    /// Its value on signed axis `s` (0..6) at a point.
    fn value(&self, p: &PointValues, s: usize) -> Option<f64> {
        if self.effort {
            p.effort_n2[self.offset + s]
        } else {
            Some(p.max[self.offset + s])
        }
    }
}

/// The map's figures: heat maps over the first two joints (best over any others), line
/// charts for one joint, none without joints. See docs/map.md.
pub fn figures(map: &ConfigMap) -> Vec<Figure> {
    match map.grid.axes.len() {
        0 => Vec::new(),
        1 => line_figures(map),
        _ => heat_figures(map),
    }
}

fn line_figures(map: &ConfigMap) -> Vec<Figure> {
    let axis = &map.grid.axes[0];
    let chart = |title: &str, y_label: String, series: Vec<Series>| Chart {
        title: title.to_string(),
        x_label: format!("{} (deg)", axis.name),
        y_label,
        series,
        ..Chart::default()
    };
    // Unattainable values are NaN: they break the line.
    let line = |value: &dyn Fn(usize) -> Option<f64>| -> Vec<(f64, f64)> {
        (axis.values_deg.iter().enumerate())
            .map(|(k, &a)| (a, value(k).unwrap_or(f64::NAN)))
            .collect()
    };
    let mut out = Vec::new();
    for (file, pair) in ["max-wrench", "effort"].iter().zip(QUANTITIES.chunks(2)) {
        let charts: Vec<Chart> = pair
            .iter()
            .map(|q| {
                let series = (0..6)
                    .map(|s| {
                        let value = |k: usize| {
                            let v = q.value(&map.points[k], s)?;
                            Some(if q.effort { v.log10() } else { v })
                        };
                        Series::new(short_axis(s), line(&value), s)
                    })
                    .collect();
                let y_label = if q.effort {
                    format!("log10 of {} (gap: unattainable)", q.label)
                } else {
                    q.label.to_string()
                };
                chart(q.title, y_label, series)
            })
            .collect();
        out.push(Figure {
            file_name: format!("{file}.svg"),
            svg: plot::grid(&map.robot, &charts, 2, LINE_CELL),
        });
    }
    let mut series: Vec<Series> = DemandClass::ALL
        .iter()
        .enumerate()
        .map(|(c, &class)| {
            let value = |k: usize| map.regions.score[k][c];
            Series::new(class_label(class), line(&value), c)
        })
        .collect();
    let factor = map.regions.factor;
    let (first, last) = (
        axis.values_deg[0],
        axis.values_deg[axis.values_deg.len() - 1],
    );
    series.push(
        Series::new(
            format!("factor {factor}"),
            vec![(first, factor), (last, factor)],
            6,
        )
        .dashed(),
    );
    let mut scores = chart(
        "class scores (regions: below the factor)",
        "class score (1: every axis at its best)".into(),
        series,
    );
    // Scores span decades near singular angles; the regions are near 1.
    scores.y_range = Some((1.0, SCORE_AXIS_TOP.max(2.0 * factor)));
    out.push(Figure {
        file_name: "regions.svg".into(),
        svg: plot::grid(&map.robot, &[scores], 1, LINE_CELL),
    });
    out
}

/// The grid points of each cell of the first two joints' heat maps: one point per cell for
/// two joints, every combination of the other joints' values beyond.
struct Cells {
    /// Point indices per cell, `cells[i0 * n1 + i1]`.
    points: Vec<Vec<usize>>,
}

impl Cells {
    fn new(map: &ConfigMap) -> Self {
        let n = |j: usize| map.grid.axes[j].values_deg.len();
        let mut points = vec![Vec::new(); n(0) * n(1)];
        for k in 0..map.points.len() {
            let i = map.grid.indices(k);
            points[i[0] * n(1) + i[1]].push(k);
        }
        Self { points }
    }

    /// Per cell, the best of `value` over its points (largest or smallest); `None` where no
    /// point has a value.
    fn best(&self, value: &dyn Fn(usize) -> Option<f64>, largest: bool) -> Vec<Option<f64>> {
        let sign = if largest { -1.0 } else { 1.0 };
        self.points
            .iter()
            .map(|points| {
                let values: Vec<Option<f64>> =
                    points.iter().map(|&k| value(k).map(|v| sign * v)).collect();
                smallest(&values).and_then(|i| values[i]).map(|v| sign * v)
            })
            .collect()
    }
}

fn heat_figures(map: &ConfigMap) -> Vec<Figure> {
    let axes = &map.grid.axes;
    let (x, y) = (axes[0].values_deg.clone(), axes[1].values_deg.clone());
    let cells = Cells::new(map);
    let project = |value: &dyn Fn(usize) -> Option<f64>, largest: bool| cells.best(value, largest);
    let others: Vec<&str> = axes[2..].iter().map(|a| a.name.as_str()).collect();
    let suffix = if others.is_empty() {
        String::new()
    } else {
        format!(" (best over {})", others.join(", "))
    };
    let (x_label, y_label) = (
        format!("{} (deg)", axes[0].name),
        format!("{} (deg)", axes[1].name),
    );
    let heat = |title: String, values: Vec<Option<f64>>, label: &str, log_scale: bool| {
        Panel::Heat(HeatMap {
            title,
            x_label: x_label.clone(),
            y_label: y_label.clone(),
            x: x.clone(),
            y: y.clone(),
            values,
            value_label: label.into(),
            log_scale,
            missing_label: "unattainable".into(),
        })
    };
    let mut out = Vec::new();
    for q in &QUANTITIES {
        let panels: Vec<Panel> = (0..6)
            .map(|s| {
                let values = project(&|k| q.value(&map.points[k], s), !q.effort);
                heat(axis_title(q.offset + s), values, q.label, q.effort)
            })
            .collect();
        out.push(Figure {
            file_name: format!("{}.svg", q.file),
            svg: plot::panels(
                &format!("{}: {}{suffix}", map.robot, q.title),
                &panels,
                MAP_COLUMNS,
                MAP_CELL,
            ),
        });
    }
    let scores: Vec<Vec<Option<f64>>> = (0..3)
        .map(|c| project(&|k| map.regions.score[k][c], false))
        .collect();
    let factor = map.regions.factor;
    let category = |title: &str, cells: Vec<Option<usize>>, categories: Vec<(String, String)>| {
        Panel::Categories(CategoryMap {
            title: title.into(),
            x_label: x_label.clone(),
            y_label: y_label.clone(),
            x: x.clone(),
            y: y.clone(),
            cells,
            categories,
            missing_label: "none".into(),
        })
    };
    let count = cells.points.len();
    let masks = (0..count)
        .map(|cell| {
            let mask = (0..3)
                .filter(|&c| scores[c][cell].is_some_and(|s| s <= factor))
                .fold(0, |m, c| m | (1 << c));
            (mask > 0).then(|| mask - 1)
        })
        .collect();
    let combinations = COMBINATIONS
        .iter()
        .map(|(l, c)| (l.to_string(), c.to_string()))
        .collect();
    let relatively_best = (0..count)
        .map(|cell| smallest(&[scores[0][cell], scores[1][cell], scores[2][cell]]))
        .collect();
    let classes = DemandClass::ALL
        .iter()
        .zip([0, 1, 3])
        .map(|(&c, mask)| (class_label(c), COMBINATIONS[mask].1.to_string()))
        .collect();
    let mut panels = vec![
        category(
            &format!("priority regions: class score <= {factor}"),
            masks,
            combinations,
        ),
        category("relatively best class", relatively_best, classes),
    ];
    for (c, values) in scores.into_iter().enumerate() {
        let title = format!("{} score", class_label(DemandClass::ALL[c]));
        panels.push(heat(title, values, "class score", true));
    }
    out.push(Figure {
        file_name: "regions.svg".into(),
        svg: plot::panels(
            &format!("{}: priority regions{suffix}", map.robot),
            &panels,
            MAP_COLUMNS,
            REGION_CELL,
        ),
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rauv_geometry::Robot;
    use rauv_sim::config_map::{compute, Grid, DEFAULT_REGION_FACTOR, MAX_GRID_POINTS};

    /// karst with a third joint carrying thruster 7: heat maps over the first two joints,
    /// each cell the best over the third.
    #[test]
    fn more_joints_draw_the_best_over_the_others() {
        let path = format!(
            "{}/../../scenarios/robots/karst.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let karst = Robot::from_file(path).expect("robot loads");
        let mut joints = karst.joints().to_vec();
        joints.push(rauv_geometry::Joint {
            name: "alpha_X".into(),
            ..joints[1].clone()
        });
        let mut mounts = karst.mounts().to_vec();
        mounts[6] = mounts[6].with_joint(2).expect("on a joint");
        let three =
            Robot::new("three", joints, mounts, karst.thruster_models().to_vec()).expect("robot");
        let grid = Grid::new(&three, 45.0, MAX_GRID_POINTS).expect("grid");
        let map = compute(
            &three,
            grid,
            DEFAULT_REGION_FACTOR,
            rauv_sim::config_map::ControlledDofs::ALL,
            1,
        )
        .expect("map");
        assert_eq!(map.points.len(), 8);
        let cells = Cells::new(&map);
        assert_eq!(cells.points.len(), 4);
        let surge = cells.best(&|k| Some(map.points[k].max[0]), true);
        for (cell, points) in cells.points.iter().enumerate() {
            assert_eq!(points.len(), 2, "both values of the third joint");
            let best = points
                .iter()
                .map(|&k| map.points[k].max[0])
                .fold(f64::MIN, f64::max);
            assert_eq!(surge[cell], Some(best));
        }
        let figures = figures(&map);
        assert_eq!(figures.len(), 5);
        assert!(figures
            .iter()
            .all(|f| f.svg.contains("(best over alpha_X)")));
    }
}
