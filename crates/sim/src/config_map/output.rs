//! The numbers of a configuration map for readers: its summary and map.json (the figures
//! are drawn by `rauv-report`).

use serde::Serialize;

use super::{smallest, ConfigMap, DemandClass, PointValues, AXIS_NAMES};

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
    /// The degrees of freedom mapped (the others' axes read unattainable).
    pub controlled_dofs: Vec<rauv_allocator::Dof>,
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
            controlled_dofs: self.controlled.into(),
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
