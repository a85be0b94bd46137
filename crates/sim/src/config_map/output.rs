//! The outputs of a configuration map: its summary, map.json, the figures and the
//! all-or-nothing writing of them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{smallest, ConfigMap, DemandClass, PointValues, AXIS_NAMES};
use crate::error::SimError;
use crate::figures::Figure;
use crate::plot::{self, CategoryMap, Chart, HeatMap, Panel, Series};

/// One value per signed axis of one kind (force or torque), keyed `+x` .. `-z` in JSON.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Axes<T> {
    /// Along (about) +x.
    #[serde(rename = "+x")]
    pub px: T,
    /// Along (about) -x.
    #[serde(rename = "-x")]
    pub nx: T,
    /// Along (about) +y.
    #[serde(rename = "+y")]
    pub py: T,
    /// Along (about) -y.
    #[serde(rename = "-y")]
    pub ny: T,
    /// Along (about) +z.
    #[serde(rename = "+z")]
    pub pz: T,
    /// Along (about) -z.
    #[serde(rename = "-z")]
    pub nz: T,
}

impl<T> Axes<T> {
    /// The six entries in the order `+x -x +y -y +z -z`.
    pub fn as_array(&self) -> [&T; 6] {
        [&self.px, &self.nx, &self.py, &self.ny, &self.pz, &self.nz]
    }

    /// Entry `s` (0..6, in the order `+x -x +y -y +z -z`) from `f(s)`.
    fn from_fn(mut f: impl FnMut(usize) -> T) -> Self {
        Self {
            px: f(0),
            nx: f(1),
            py: f(2),
            ny: f(3),
            pz: f(4),
            nz: f(5),
        }
    }
}

/// One value per demand class, keyed by [`DemandClass::name`] in JSON.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Classes<T> {
    /// Surge.
    pub surge: T,
    /// Sway and heave.
    pub sway_heave: T,
    /// Rotation.
    pub rotation: T,
}

impl<T> Classes<T> {
    fn from_fn(mut f: impl FnMut(usize) -> T) -> Self {
        Self {
            surge: f(0),
            sway_heave: f(1),
            rotation: f(2),
        }
    }
}

/// The best value of one quantity on the grid and the first point that has it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Best {
    /// The value (unit of the quantity).
    pub value: f64,
    /// Where (deg, one angle per joint).
    pub alpha_deg: Vec<f64>,
}

/// Per axis, the best of each quantity: the largest wrench, the smallest effort.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BestValues {
    /// Largest force (N).
    pub max_force_n: Axes<Option<Best>>,
    /// Largest torque (N m).
    pub max_torque_n_m: Axes<Option<Best>>,
    /// Smallest effort of a 1 N force (N^2); `null` where no point attains it.
    pub effort_unit_force_n2: Axes<Option<Best>>,
    /// Smallest effort of a 1 N m torque (N^2); `null` where no point attains it.
    pub effort_unit_torque_n2: Axes<Option<Best>>,
}

/// What the map says about one demand class.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassSummary {
    /// Its signed axes.
    pub axes: Vec<&'static str>,
    /// Its smallest score on the grid (>= 1; 1 where every axis is at its best); `null` if
    /// no point attains every axis.
    pub best_score: Option<f64>,
    /// Where (deg).
    pub best_alpha_deg: Option<Vec<f64>>,
    /// Points whose score is at most the region factor: the class's priority region.
    pub points_within_factor: usize,
    /// Points where this class has the smallest score of the three.
    pub points_relatively_best: usize,
}

/// A joint of the grid in the summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointSummary {
    /// Joint name.
    pub name: String,
    /// Lower and upper limit (deg).
    pub range_deg: [f64; 2],
    /// Number of grid values.
    pub values: usize,
}

/// The map without its points: what `rauv map --json` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapSummary {
    /// Robot name.
    pub robot: String,
    /// Thrust limits of every thruster (N): [reverse, forward].
    pub thrust_range_n: [f64; 2],
    /// Grid step (deg).
    pub step_deg: f64,
    /// The joints.
    pub joints: Vec<JointSummary>,
    /// Number of grid points.
    pub grid_points: usize,
    /// Region factor (dimensionless).
    pub region_factor: f64,
    /// Per axis, the best values.
    pub best: BestValues,
    /// Per class, its best point and region sizes.
    pub classes: Classes<ClassSummary>,
}

/// What `null` and the point order mean, written into map.json.
#[derive(Serialize)]
struct Notes {
    point_order: &'static str,
    max: &'static str,
    effort: &'static str,
    class_score: &'static str,
    regions: &'static str,
}

const NOTES: Notes = Notes {
    point_order: "every combination of the joints' values_deg, the last joint varying fastest",
    max: "max_force_n / max_torque_n_m: the largest force along (torque about) the signed \
          body axis with the other five wrench components zero, within the thrust limits; 0 \
          where the axis is outside the range of A",
    effort: "effort_unit_*_n2: min ||F||^2 (N^2) of a 1 N force (1 N m torque) along the \
             axis within the thrust limits; null: that demand cannot be met (the matching max \
             is below 1, and 0 where the axis is outside the range of A)",
    class_score: "class_score: mean over the class's axes of the axis effort divided by that \
                  axis's smallest effort on the grid (1: every axis at its best); null if an \
                  axis is null",
    regions: "within_factor: the classes whose class_score is at most region_factor (the \
             priority regions, which may overlap); relatively_best: the class with the \
             smallest class_score (ties: surge, sway_heave, rotation), null if none is \
             attainable",
};

#[derive(Serialize)]
struct PointJson {
    alpha_deg: Vec<f64>,
    min_singular_value: f64,
    max_force_n: Axes<f64>,
    max_torque_n_m: Axes<f64>,
    effort_unit_force_n2: Axes<Option<f64>>,
    effort_unit_torque_n2: Axes<Option<f64>>,
    class_score: Classes<Option<f64>>,
    within_factor: Vec<&'static str>,
    relatively_best: Option<&'static str>,
}

#[derive(Serialize)]
struct JointJson<'a> {
    name: &'a str,
    values_deg: &'a [f64],
}

#[derive(Serialize)]
struct MapJson<'a> {
    #[serde(flatten)]
    summary: MapSummary,
    notes: Notes,
    grid: Vec<JointJson<'a>>,
    points: Vec<PointJson>,
}

impl ConfigMap {
    /// The point with the best `value` (largest if `largest`, else smallest) over points
    /// that have one.
    fn best_of(&self, value: impl Fn(&PointValues) -> Option<f64>, largest: bool) -> Option<Best> {
        let sign = if largest { -1.0 } else { 1.0 };
        let values: Vec<Option<f64>> = self
            .points
            .iter()
            .map(|p| value(p).map(|v| sign * v))
            .collect();
        smallest(&values).and_then(|k| {
            Some(Best {
                value: sign * values[k]?,
                alpha_deg: self.grid.alpha_deg(k),
            })
        })
    }

    /// The summary: grid, per-axis best values, per-class regions.
    pub fn summary(&self) -> MapSummary {
        let max =
            |offset: usize| Axes::from_fn(|s| self.best_of(|p| Some(p.max[offset + s]), true));
        let effort =
            |offset: usize| Axes::from_fn(|s| self.best_of(|p| p.effort_n2[offset + s], false));
        let regions = &self.regions;
        let classes = Classes::from_fn(|c| {
            let class = DemandClass::ALL[c];
            ClassSummary {
                axes: AXIS_NAMES[class.axes()].to_vec(),
                best_score: regions.best[c].map(|(e, _)| e),
                best_alpha_deg: regions.best[c].map(|(_, k)| self.grid.alpha_deg(k)),
                points_within_factor: (0..self.points.len())
                    .filter(|&k| regions.within_factor(k)[c])
                    .count(),
                points_relatively_best: regions.label.iter().filter(|l| **l == Some(class)).count(),
            }
        });
        MapSummary {
            robot: self.robot.clone(),
            thrust_range_n: self.thrust_range_n,
            step_deg: self.grid.step_deg,
            joints: self
                .grid
                .axes
                .iter()
                .map(|a| JointSummary {
                    name: a.name.clone(),
                    range_deg: [a.values_deg[0], a.values_deg[a.values_deg.len() - 1]],
                    values: a.values_deg.len(),
                })
                .collect(),
            grid_points: self.points.len(),
            region_factor: regions.factor,
            best: BestValues {
                max_force_n: max(0),
                max_torque_n_m: max(6),
                effort_unit_force_n2: effort(0),
                effort_unit_torque_n2: effort(6),
            },
            classes,
        }
    }

    /// map.json: the summary, notes on the keys, the grid and every point (compact JSON).
    ///
    /// # Errors
    /// serde_json's, which it does not give for these types (string keys, numbers, nulls).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        let points = self
            .points
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let within = self.regions.within_factor(k);
                PointJson {
                    alpha_deg: self.grid.alpha_deg(k),
                    min_singular_value: p.min_singular_value,
                    max_force_n: Axes::from_fn(|s| p.max[s]),
                    max_torque_n_m: Axes::from_fn(|s| p.max[6 + s]),
                    effort_unit_force_n2: Axes::from_fn(|s| p.effort_n2[s]),
                    effort_unit_torque_n2: Axes::from_fn(|s| p.effort_n2[6 + s]),
                    class_score: Classes::from_fn(|c| self.regions.score[k][c]),
                    within_factor: DemandClass::ALL
                        .iter()
                        .zip(within)
                        .filter(|(_, w)| *w)
                        .map(|(c, _)| c.name())
                        .collect(),
                    relatively_best: self.regions.label[k].map(DemandClass::name),
                }
            })
            .collect();
        let json = MapJson {
            summary: self.summary(),
            notes: NOTES,
            grid: self
                .grid
                .axes
                .iter()
                .map(|a| JointJson {
                    name: &a.name,
                    values_deg: &a.values_deg,
                })
                .collect(),
            points,
        };
        Ok(serde_json::to_string(&json)? + "\n")
    }
}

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

/// File names a map writes: map.json and its figures (SVG).
fn is_map_output(name: &str) -> bool {
    name == "map.json" || name.ends_with(".svg")
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Checks that `dir` can receive a map: absent, or a directory holding nothing but a map's
/// files (map.json, *.svg). Returns whether it exists.
///
/// # Errors
/// [`SimError::Io`] when it holds anything else or cannot be read.
pub fn check_out_dir(dir: &Path) -> Result<bool, SimError> {
    if dir.symlink_metadata().is_err() {
        return Ok(false);
    }
    let entries = std::fs::read_dir(dir).map_err(|e| io_error(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| io_error(dir, e))?;
        let file = entry.file_name();
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if !(is_file && file.to_str().is_some_and(is_map_output)) {
            return Err(io_error(
                dir,
                format!(
                    "exists and holds `{}`, which a map does not write: refusing to replace it",
                    file.to_string_lossy()
                ),
            ));
        }
    }
    Ok(true)
}

/// Writes map.json and the figures into `dir`, all or nothing: into a fresh directory beside
/// `dir`, renamed to `dir` once every file is written. An existing `dir` is replaced only if
/// it holds nothing but a map's files (map.json, *.svg), so a mistyped `--out` never
/// deletes other data. Returns the paths written.
///
/// # Errors
/// [`SimError::Io`] naming the path that could not be checked, written or renamed.
pub fn write_outputs(dir: &Path, map: &ConfigMap) -> Result<Vec<PathBuf>, SimError> {
    let Some(name) = dir.file_name().and_then(|n| n.to_str()) else {
        return Err(io_error(dir, "not a directory name to write the map into"));
    };
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let exists = check_out_dir(dir)?;
    std::fs::create_dir_all(&parent).map_err(|e| io_error(&parent, e))?;
    let json = map
        .to_json()
        .map_err(|e| io_error(&dir.join("map.json"), e))?;
    let mut files = vec![("map.json".to_string(), json)];
    files.extend(figures(map).into_iter().map(|f| (f.file_name, f.svg)));

    let staging = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir(&staging).map_err(|e| io_error(&staging, e))?;
    let written = files.iter().try_for_each(|(file, text)| {
        let path = staging.join(file);
        std::fs::write(&path, text).map_err(|e| io_error(&path, e))
    });
    let swapped = written.and_then(|()| {
        if !exists {
            return std::fs::rename(&staging, dir).map_err(|e| io_error(dir, e));
        }
        let old = parent.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(dir, &old).map_err(|e| io_error(dir, e))?;
        if let Err(e) = std::fs::rename(&staging, dir) {
            // Put the previous map back rather than leave nothing.
            let _ = std::fs::rename(&old, dir);
            return Err(io_error(dir, e));
        }
        let _ = std::fs::remove_dir_all(&old);
        Ok(())
    });
    if let Err(e) = swapped {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    Ok(files.into_iter().map(|(file, _)| dir.join(file)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config_map::{compute, Grid, DEFAULT_REGION_FACTOR, MAX_GRID_POINTS};
    use rauv_geometry::Robot;

    /// The one-point map of the jointless robot: quick to make.
    fn jointless_map() -> ConfigMap {
        let path = format!(
            "{}/../../scenarios/robots/bluerov2-heavy.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let robot = Robot::from_file(path).expect("robot loads");
        let grid = Grid::new(&robot, 1.0, MAX_GRID_POINTS).expect("grid");
        compute(&robot, grid, DEFAULT_REGION_FACTOR, 1).expect("map")
    }

    /// A fresh directory under the system's temp dir, removed when dropped.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            let dir = std::env::temp_dir().join(format!("rauv-map-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("creates the temp dir");
            Self(dir)
        }

        fn names(&self) -> Vec<String> {
            let mut names: Vec<String> = std::fs::read_dir(&self.0)
                .expect("reads")
                .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn writes_replaces_a_previous_map_and_leaves_no_staging() {
        let map = jointless_map();
        let tmp = TempDir::new("write");
        let out = tmp.0.join("map");
        let written = write_outputs(&out, &map).expect("writes");
        assert_eq!(written, vec![out.join("map.json")], "no joints: no figures");
        std::fs::write(out.join("old.svg"), "<svg/>").expect("writes");
        write_outputs(&out, &map).expect("replaces a map directory");
        assert!(
            !out.join("old.svg").exists(),
            "the whole directory is replaced"
        );
        assert_eq!(tmp.names(), ["map"], "no staging or old directory left");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("map.json")).unwrap()).unwrap();
        assert_eq!(json["robot"], "bluerov2-heavy");
        assert_eq!(json["points"].as_array().map(Vec::len), Some(1));
        assert_eq!(
            json["points"][0]["within_factor"].as_array().map(Vec::len),
            Some(3)
        );
    }

    #[test]
    fn refuses_to_replace_other_data() {
        let map = jointless_map();
        let tmp = TempDir::new("refuse");
        std::fs::write(tmp.0.join("notes.txt"), "keep me").expect("writes");
        let e = write_outputs(&tmp.0, &map).unwrap_err().to_string();
        assert!(e.contains("notes.txt") && e.contains("refusing"), "{e}");
        assert_eq!(
            tmp.names(),
            ["notes.txt"],
            "nothing written, nothing removed"
        );
        std::fs::create_dir(tmp.0.join("sub")).expect("mkdir");
        std::fs::remove_file(tmp.0.join("notes.txt")).expect("rm");
        let e = write_outputs(&tmp.0, &map).unwrap_err().to_string();
        assert!(
            e.contains("`sub`"),
            "a sub-directory is not a map file: {e}"
        );
    }

    #[test]
    fn an_unwritable_parent_is_an_error_naming_it() {
        let map = jointless_map();
        let tmp = TempDir::new("blocked");
        // A file where the parent directory should be.
        std::fs::write(tmp.0.join("file"), "").expect("writes");
        let e = write_outputs(&tmp.0.join("file").join("map"), &map).unwrap_err();
        assert!(e.to_string().contains("file"), "{e}");
        assert_eq!(tmp.names(), ["file"], "nothing left behind");
    }

    /// karst with a third joint carrying thruster 7: heat maps over the first two joints,
    /// each cell the best over the third.
    #[test]
    fn more_joints_draw_the_best_over_the_others() {
        let path = format!(
            "{}/../../scenarios/robots/karst.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let karst = Robot::from_file(path).expect("robot loads");
        let mut joints = karst.joints.clone();
        joints.push(rauv_geometry::Joint {
            name: "alpha_X".into(),
            ..joints[1].clone()
        });
        let mut mounts = karst.mounts.clone();
        mounts[6].joint = Some(2);
        let three = Robot::new("three", joints, mounts, karst.thruster.clone()).expect("robot");
        let grid = Grid::new(&three, 45.0, MAX_GRID_POINTS).expect("grid");
        let map = compute(&three, grid, DEFAULT_REGION_FACTOR, 1).expect("map");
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
