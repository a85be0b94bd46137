//! Allocator settings: the mode and every solver constant, with documented defaults.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use rauv_geometry::Robot;

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// How each sample is allocated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The configuration supervisor keeps the robot in the best basin of the joint box for
    /// the demand regime (see [`SupervisorSettings`]); within it, the paper's predictor and
    /// corrector.
    #[default]
    Dynamic,
    /// The paper's scheme alone: one SQP iteration moves the angles (predictor), then the
    /// box-constrained weighted least squares of eq. (15) gives the thrusts (corrector).
    /// Local: it can stall at a singular configuration or settle in a poor basin.
    Local,
    /// Corrector only: the angles are held, or moved toward the target set with
    /// [`Allocator::set_target_angles`](crate::Allocator::set_target_angles) at the joint rate
    /// limit (the paper's fixed 70/70 and 90/90 cases).
    Fixed,
    /// Damped pseudo-inverse `F = A^T (A A^T + delta I)^-1 w` clipped to the thrust box, angles
    /// as in `Fixed` (what ArduSub-style mixers do).
    Pinv,
    /// The SQP iterated within the sample until its step is below
    /// [`Settings::converged_step_tolerance`] (or capped), then the corrector: the reference the
    /// one-iteration scheme approximates.
    Converged,
}

impl Mode {
    /// Every mode, in the order of the enum.
    pub const ALL: [Mode; 5] = [
        Mode::Dynamic,
        Mode::Local,
        Mode::Fixed,
        Mode::Pinv,
        Mode::Converged,
    ];

    /// Whether the mode's thrusts come from the corrector (eq. (15), then the dead zone and
    /// the objective): every mode but `pinv`, whose damped pseudo-inverse has neither, so
    /// that [`Settings::objective`] and [`Settings::dead_zone_search`] cannot act in it.
    pub fn uses_corrector(self) -> bool {
        self != Mode::Pinv
    }

    /// The name used in files and on the command line (kebab-case).
    pub fn name(self) -> &'static str {
        match self {
            Mode::Dynamic => "dynamic",
            Mode::Local => "local",
            Mode::Fixed => "fixed",
            Mode::Pinv => "pinv",
            Mode::Converged => "converged",
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Mode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                format!("unknown mode `{s}` (expected dynamic, local, fixed, pinv or converged)")
            })
    }
}

/// What the thrusts minimise (besides the wrench error `||W_B (A F - w)||^2`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// `||W_F F||^2`, the paper's energy-like criterion.
    #[default]
    Effort,
    /// The thrusters' summed electrical power from the robot's bench table (W), with the
    /// dead zone respected: re-weighted least squares from the effort solution, then each
    /// working thruster tried switched off (see `docs/allocator.md`).
    Electrical,
}

/// How the corrector honours the thruster dead zone (a thrust is 0 or at least the table's
/// smallest on its side).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeadZoneSearch {
    /// Three candidates after the continuous solve (rounded as the thruster model's
    /// `dead_zone` says and re-solved, pinned at zero and re-solved, no thrust): bounded and
    /// cheap, not exact.
    #[default]
    Candidates,
    /// Branch and bound over the thrusters inside the dead zone (each off, forward or
    /// reverse), the box relaxation as the bound: the exact optimum of the mixed-integer
    /// problem unless [`Settings::dead_zone_max_nodes`] stops it first.
    Exact,
}

/// One degree of freedom of the body wrench `(Fx, Fy, Fz, Tx, Ty, Tz)`, in the order of its
/// rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Dof {
    /// Force along body x (`Fx`).
    Surge,
    /// Force along body y (`Fy`).
    Sway,
    /// Force along body z (`Fz`).
    Heave,
    /// Torque about body x (`Tx`).
    Roll,
    /// Torque about body y (`Ty`).
    Pitch,
    /// Torque about body z (`Tz`).
    Yaw,
}

impl Dof {
    /// Every degree of freedom, in the order of the wrench's rows.
    pub const ALL: [Dof; 6] = [
        Dof::Surge,
        Dof::Sway,
        Dof::Heave,
        Dof::Roll,
        Dof::Pitch,
        Dof::Yaw,
    ];

    /// The wrench row of this degree of freedom.
    pub fn row(self) -> usize {
        self as usize
    }
}

/// The degrees of freedom the allocator controls: a non-empty set, each at most once (a
/// surface vessel controls surge, sway and yaw). The rows of the others are left out of
/// the allocation altogether: no solver, angle step or supervisor price sees them, so the
/// thrusts and angles are those of the reduced problem.
///
/// In files, a list of names: `controlled_dofs = ["surge", "sway", "yaw"]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Dof>", into = "Vec<Dof>")]
pub struct ControlledDofs([bool; 6]);

impl ControlledDofs {
    /// All six: the full wrench.
    pub const ALL: Self = Self([true; 6]);

    /// The set of `dofs`.
    ///
    /// # Errors
    /// [`ConfigError::ControlledDofs`] for an empty list or one naming a degree of
    /// freedom twice.
    pub fn new(dofs: &[Dof]) -> Result<Self, ConfigError> {
        let mut rows = [false; 6];
        for &dof in dofs {
            if std::mem::replace(&mut rows[dof.row()], true) {
                return Err(ConfigError::ControlledDofs {
                    reason: format!("`{}` is listed twice", dof.name()),
                });
            }
        }
        if dofs.is_empty() {
            return Err(ConfigError::ControlledDofs {
                reason: "the list is empty: at least one degree of freedom must be controlled"
                    .into(),
            });
        }
        Ok(Self(rows))
    }

    /// Whether wrench row `row` (0..6) is controlled.
    pub fn controls_row(&self, row: usize) -> bool {
        self.0[row]
    }

    /// Per wrench row, whether it is controlled.
    pub fn rows(&self) -> [bool; 6] {
        self.0
    }

    /// Number of controlled degrees of freedom.
    pub fn count(&self) -> usize {
        self.0.iter().filter(|&&c| c).count()
    }
}

impl Default for ControlledDofs {
    fn default() -> Self {
        Self::ALL
    }
}

impl TryFrom<Vec<Dof>> for ControlledDofs {
    type Error = ConfigError;

    fn try_from(dofs: Vec<Dof>) -> Result<Self, ConfigError> {
        Self::new(&dofs)
    }
}

impl From<ControlledDofs> for Vec<Dof> {
    fn from(set: ControlledDofs) -> Self {
        Dof::ALL
            .into_iter()
            .filter(|d| set.controls_row(d.row()))
            .collect()
    }
}

/// A name list of a kebab-case enum for error messages and `FromStr`.
macro_rules! named_enum {
    ($ty:ty, $($variant:path => $name:literal),+ $(,)?) => {
        impl $ty {
            /// The name used in files and on the command line (kebab-case).
            pub fn name(self) -> &'static str {
                match self {
                    $($variant => $name,)+
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $ty {
            type Err = String;

            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok($variant),)+
                    _ => Err(format!(
                        "unknown value `{s}` (expected {})",
                        [$($name),+].join(" or ")
                    )),
                }
            }
        }
    };
}

named_enum!(Objective, Objective::Effort => "effort", Objective::Electrical => "electrical");
named_enum!(
    Dof,
    Dof::Surge => "surge",
    Dof::Sway => "sway",
    Dof::Heave => "heave",
    Dof::Roll => "roll",
    Dof::Pitch => "pitch",
    Dof::Yaw => "yaw",
);
named_enum!(
    DeadZoneSearch,
    DeadZoneSearch::Candidates => "candidates",
    DeadZoneSearch::Exact => "exact",
);

/// The solver's tuning: everything the allocator needs besides the robot and the
/// [`RunContext`]. Defaults suit the karst robot with T200 thrusters (forces of tens of N,
/// torques of a few N m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Predictor slack weight rho (1/N^2 scale): the linearised wrench equality is enforced
    /// by the penalty `rho/2 ||s||^2`, so the predictor QP is always feasible. Default 1e6.
    pub slack_weight: f64,
    /// Smallest eigenvalue eps (N^2/rad^2) the predictor accepts for the Schur complement
    /// of its QP Hessian's thrust block, `S = T_aa - T_aF T_FF^-1 T_Fa` with
    /// `T = H + rho B^T B`; below it the Hessian's angle block is raised by
    /// `(eps - lambda_min(S)) I`. Default 1e-3.
    pub hessian_min_eigenvalue: f64,
    /// lambda_max (N scale): the most a unit of unattained wrench is worth. The predictor's
    /// slack weight is `min(slack_weight, lambda_max / ||r||)` for the residual `r` of the
    /// linearisation point, and the carried multipliers are projected onto
    /// `||lambda|| <= lambda_max`: without it, far from attainable wrenches (e.g. heave at
    /// 45/45) give multipliers of order rho and the step rushes to poor corners or
    /// overflows. It must exceed the multipliers of the optima that matter (then near them
    /// the QP is exact): on karst they are tens of N. Default (`None`): derived from the
    /// robot as `2 W_F^2 max|F|`, the slope of `||W_F F||^2` along a force axis that every
    /// thruster pushes at full thrust (103 N on karst with `thrust_weight` 1). In the units
    /// of the objective: it scales with `thrust_weight^2`.
    pub multiplier_limit: Option<f64>,
    /// Corrector thrust weight W_F of every thruster not in `thrust_weights_by_name`
    /// (1/N scale). Default 1.
    pub thrust_weight: f64,
    /// The degrees of freedom allocated. Default: all six.
    pub controlled_dofs: ControlledDofs,
    /// Thrust weights W_F of single thrusters, by thruster name, instead of
    /// `thrust_weight` (`[allocator.thrust_weights_by_name]` in a scenario file): a dearer
    /// thruster (worn, noisy, near a sensor) is used less, in every mode (the corrector,
    /// `pinv`, the predictor's angle step and the supervisor's prices). Checked against the
    /// robot at `Allocator::new` ([`Settings::thrust_weights`]). Default: none.
    // Left out of a written run summary when empty, so that it reads as before.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub thrust_weights_by_name: BTreeMap<String, f64>,
    /// Corrector wrench weights W_B for (Fx, Fy, Fz, Tx, Ty, Tz). Large values make
    /// `A F = w` hold to about `|lambda| / (2 W_B^2)` when attainable. Default 1e5 each.
    pub wrench_weights: [f64; 6],
    /// Active-set iteration cap of one predictor QP. Default 50.
    pub predictor_max_iterations: usize,
    /// Active-set iteration cap of one corrector solve. Default 50.
    pub corrector_max_iterations: usize,
    /// `converged` mode: cap on SQP iterations within one sample. Default 30.
    pub converged_max_iterations: usize,
    /// `converged` mode: the SQP stops when the step's largest component (rad or N) is
    /// below this. Default 1e-9.
    pub converged_step_tolerance: f64,
    /// `pinv` mode: damping delta (N^2, N^2 m^2 scale) in `A^T (A A^T + delta I)^-1`, which
    /// keeps the inverse defined where A loses rank (e.g. 45/45 on karst). Default 1e-12.
    pub pinv_damping: f64,
    /// What the thrusts minimise. Default: `effort`.
    pub objective: Objective,
    /// How the dead zone is honoured. Default: `candidates`.
    pub dead_zone_search: DeadZoneSearch,
    /// `exact` search: most box least-squares problems (nodes) one search solves; at the cap
    /// the best allocation found is kept and `Status::node_limit_hit` set. Default 500 (small
    /// demands took at most 49 nodes on karst and 211 on the 8-thruster bluerov2-heavy).
    pub dead_zone_max_nodes: usize,
    /// `electrical` objective: most re-weighted solves before the switch-off candidates.
    /// Default 3.
    pub electrical_iterations: usize,
    /// The status reports the predictor's slack as active when one of its components
    /// exceeds this (N or N m). It is never exactly zero: `s = -lambda / rho`. Default 1e-3.
    pub slack_active_threshold: f64,
    /// `dynamic` mode: the configuration supervisor.
    pub supervisor: SupervisorSettings,
}

/// The configuration supervisor of `dynamic` mode (see `docs/allocator.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisorSettings {
    /// Time constant (s) of the demand statistics the configuration follows: the regime,
    /// not each sample. Default 5.
    pub demand_window_s: f64,
    /// A demand larger than this many times the RMS demand so far enters the statistics
    /// scaled down to it, so that a short pulse does not move the joints. Default 3.
    pub outlier_gate: f64,
    /// Every wrench direction is priced as if it carried this fraction of the demand's mean
    /// power, so that configurations which cannot make a direction at all (a singular
    /// corner) are not chosen because the window saw no demand there lately. Default 1e-4.
    pub direction_floor: f64,
    /// How long (s) the expected demand is assumed to last when a move is weighed against
    /// staying. Default 10.
    pub horizon_s: f64,
    /// A move must save more than this fraction of the cost of staying over the horizon,
    /// after paying for the travel. Default 0.01.
    pub hysteresis: f64,
    /// Spacing (deg) of the map's grid over the joint box. Default 5.
    pub map_step_deg: f64,
    /// Most grid points of the map (the spacing widens to stay within it). Default 400.
    pub max_map_points: usize,
    /// Grid points priced per sample: the supervisor's work budget (the whole map on the
    /// first sample after a start). Default 25.
    pub scan_points_per_step: usize,
    /// With the `electrical` objective: configurations priced per sample by the exact
    /// electrical allocation of the window's mean demand (each one such allocation from
    /// zero thrust: up to `1 + electrical_iterations + n` dead-zone searches). The map's
    /// size bounds it (a larger value prices the whole map in one sample). Default 2.
    pub electrical_points_per_step: usize,
    /// The predictor refines within this distance (deg) of the supervisor's target, per
    /// joint. Default 10.
    pub basin_radius_deg: f64,
    /// A demand within this fraction of the window's RMS from its mean keeps the regime
    /// steady; a move is weighed over `horizon_s` or, when longer, the time the regime has
    /// been steady (a demand held for a minute is expected to hold for another). Default
    /// 0.1.
    pub steady_tolerance: f64,
    /// Most starts of the basin search: the centres of an equal grid of cells over the
    /// joint box, `k` per joint with `k^joints` at most this (karst 5 x 5, a three-joint
    /// robot 3 x 3 x 3). 0 turns the search off. Default 27.
    pub search_starts: usize,
    /// Local steps the basin search takes per sample (each about one `local` step's
    /// work). Default 4.
    pub search_steps_per_sample: usize,
    /// A start of the basin search has settled when a step moves every joint by less than
    /// this fraction of its rate limit (of `rate_max * dt`). Default 0.02.
    pub search_settled_fraction: f64,
    /// How long (s) a demand held through the basin search is expected to go on when a
    /// move to one of its ends is weighed against staying (or the regime's age, when
    /// longer), and the memory of the demand's spread each end is priced for (the demand
    /// over the last `search_horizon_s` is what is expected over the next). The default,
    /// 1e5 (about a day), takes a held demand to be held for good, and remembers the whole
    /// mission: a held demand settles at the best end the search found unless the travel
    /// there, or the spread the mission's demand has shown, costs more there than the
    /// saving over a day. Default 1e5.
    pub search_horizon_s: f64,
}

/// The finest map spacing (deg): finer tells no basins apart and only costs memory.
const MIN_MAP_STEP_DEG: f64 = 0.01;
/// Most map points: each holds 22 numbers, and the first sample after a start scans them all.
const MAX_MAP_POINTS: usize = 100_000;
/// Most starts of the basin search: at a few tens of local steps each, 10 000 starts take
/// hours of held demand at the default budget.
const MAX_SEARCH_STARTS: usize = 10_000;
/// Most local steps of the basin search per sample: its work budget stays a fraction of
/// the sample period.
const MAX_SEARCH_STEPS_PER_SAMPLE: usize = 100;
/// The demand window spans from one sample to this many (beyond, `exp(-dt / window)`
/// rounds to 1 and the window would never fill).
const MIN_WINDOW_SAMPLES: f64 = 1.0;
const MAX_WINDOW_SAMPLES: f64 = 1e9;

impl Default for SupervisorSettings {
    fn default() -> Self {
        Self {
            demand_window_s: 5.0,
            outlier_gate: 3.0,
            direction_floor: 1e-4,
            horizon_s: 10.0,
            hysteresis: 0.01,
            map_step_deg: 5.0,
            max_map_points: 400,
            scan_points_per_step: 25,
            electrical_points_per_step: 2,
            basin_radius_deg: 10.0,
            steady_tolerance: 0.1,
            search_starts: 27,
            search_steps_per_sample: 4,
            search_settled_fraction: 0.02,
            search_horizon_s: 1e5,
        }
    }
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            slack_weight: 1e6,
            hessian_min_eigenvalue: 1e-3,
            multiplier_limit: None,
            thrust_weight: 1.0,
            controlled_dofs: ControlledDofs::ALL,
            thrust_weights_by_name: BTreeMap::new(),
            wrench_weights: [1e5; 6],
            predictor_max_iterations: 50,
            corrector_max_iterations: 50,
            converged_max_iterations: 30,
            converged_step_tolerance: 1e-9,
            pinv_damping: 1e-12,
            objective: Objective::Effort,
            dead_zone_search: DeadZoneSearch::Candidates,
            dead_zone_max_nodes: 500,
            electrical_iterations: 3,
            slack_active_threshold: 1e-3,
            supervisor: SupervisorSettings::default(),
        }
    }
}

/// How one run drives the allocator: its mode and its sample time. They belong to the run,
/// not to the solver's tuning: a scenario's cases share one [`Settings`] and each picks its
/// own mode, at the scenario's sample time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunContext {
    /// Allocation mode.
    pub mode: Mode,
    /// Sample time (s): a joint moves at most `rate_max_rad_s * dt_s` per step.
    pub dt_s: f64,
}

impl RunContext {
    /// A run in `mode` at a sample time of `dt_s` seconds.
    pub fn new(mode: Mode, dt_s: f64) -> Self {
        Self { mode, dt_s }
    }
}

impl Default for RunContext {
    /// `dynamic` at the paper's 0.1 s.
    fn default() -> Self {
        Self::new(Mode::Dynamic, 0.1)
    }
}

/// Largest wrench weight per unit thrust weight, W_B / W_F. Measured: the shipped missions'
/// results are unchanged from W_B = 1e5 to 1e10, and at 3e10 every mode breaks (60 s of the
/// ellipse: fixed-70 380 N^2 s instead of 213.5, dynamic 373 706 instead of 211.0), the
/// effort term falling below the rounding of the residual term.
const MAX_WEIGHT_RATIO: f64 = 1e10;

impl Settings {
    /// W_F of each thruster of `robot`: its entry of `thrust_weights_by_name`, else
    /// `thrust_weight`.
    ///
    /// # Errors
    /// [`ConfigError::ThrustWeight`] naming the key: a name the robot has no thruster of, or
    /// a weight that is not positive and finite or that `wrench_weights` exceed more than
    /// 1e10 times.
    pub fn thrust_weights(&self, robot: &Robot) -> Result<Vec<f64>, ConfigError> {
        let key = |name: &str| format!("thrust_weights_by_name.{name}");
        for (name, &w) in &self.thrust_weights_by_name {
            if robot.thruster_index(name).is_err() {
                let known: Vec<&str> = robot.mounts().iter().map(|m| m.name()).collect();
                return Err(ConfigError::ThrustWeight {
                    key: key(name),
                    reason: format!(
                        "the robot has no such thruster (its thrusters: {})",
                        known.join(", ")
                    ),
                });
            }
            // (Written so that NaN fails too.)
            if !(w.is_finite() && w > 0.0) {
                return Err(ConfigError::ThrustWeight {
                    key: key(name),
                    reason: format!("{w} must be positive and finite"),
                });
            }
            let heaviest = self.wrench_weights.iter().fold(0.0, |m: f64, &b| m.max(b));
            if heaviest / w > MAX_WEIGHT_RATIO {
                return Err(ConfigError::ThrustWeight {
                    key: key(name),
                    reason: format!(
                        "{w} is below wrench_weights / 1e10: the thrust term of eq. (15) \
                             would be lost in rounding beside the residual's"
                    ),
                });
            }
        }
        Ok(robot
            .mounts()
            .iter()
            .map(|m| {
                let own = self.thrust_weights_by_name.get(m.name());
                own.copied().unwrap_or(self.thrust_weight)
            })
            .collect())
    }

    /// Whether `mode` can honour the objective and the dead-zone search: `pinv` has no
    /// corrector ([`Mode::uses_corrector`]), so it takes only their defaults.
    /// # Errors
    /// [`ConfigError::NotInMode`] naming the first setting it cannot honour.
    pub fn check_mode(&self, mode: Mode) -> Result<(), ConfigError> {
        if mode.uses_corrector() {
            return Ok(());
        }
        let ignored = [
            (self.objective != Objective::default()).then(|| ("objective", self.objective.name())),
            (self.dead_zone_search != DeadZoneSearch::default())
                .then(|| ("dead_zone_search", self.dead_zone_search.name())),
        ];
        match ignored.into_iter().flatten().next() {
            Some((setting, value)) => Err(ConfigError::NotInMode {
                mode,
                setting,
                value,
            }),
            None => Ok(()),
        }
    }

    /// Checks every value for a run at a sample time of `dt_s` seconds (which must be
    /// positive, and bounds the demand window in samples): positive and finite where a
    /// scale, at least one iteration.
    pub fn validate(&self, dt_s: f64) -> Result<(), ConfigError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::InvalidSetting {
                    name,
                    value,
                    reason: "must be finite and positive",
                })
            }
        };
        positive("dt_s", dt_s)?;
        positive("slack_weight", self.slack_weight)?;
        positive("hessian_min_eigenvalue", self.hessian_min_eigenvalue)?;
        // The shift is added to a Hessian whose slack term is of order slack_weight: below
        // slack_weight * machine epsilon it is lost in rounding, and the factorisation of a
        // singular angle block overflows (1e-15 failed on ordinary ellipse demands).
        if self.hessian_min_eigenvalue < self.slack_weight * f64::EPSILON {
            return Err(ConfigError::InvalidSetting {
                name: "hessian_min_eigenvalue",
                value: self.hessian_min_eigenvalue,
                reason: "must be at least slack_weight * 2.2e-16 (2.2e-10 at the default \
                         slack_weight): below it the shift is lost in rounding",
            });
        }
        if let Some(limit) = self.multiplier_limit {
            positive("multiplier_limit", limit)?;
        }
        positive("thrust_weight", self.thrust_weight)?;
        for &w in &self.wrench_weights {
            positive("wrench_weights", w)?;
            if w / self.thrust_weight > MAX_WEIGHT_RATIO {
                return Err(ConfigError::InvalidSetting {
                    name: "wrench_weights",
                    value: w,
                    reason: "must be at most 1e10 times thrust_weight: beyond it the thrust \
                             term of eq. (15) is lost in rounding beside the residual's",
                });
            }
        }
        positive("converged_step_tolerance", self.converged_step_tolerance)?;
        positive("pinv_damping", self.pinv_damping)?;
        positive("slack_active_threshold", self.slack_active_threshold)?;
        let at_least_one = |name: &'static str, value: usize| {
            if value >= 1 {
                Ok(())
            } else {
                Err(ConfigError::InvalidCount {
                    name,
                    value,
                    reason: "must be at least 1",
                })
            }
        };
        at_least_one("predictor_max_iterations", self.predictor_max_iterations)?;
        at_least_one("corrector_max_iterations", self.corrector_max_iterations)?;
        at_least_one("converged_max_iterations", self.converged_max_iterations)?;
        at_least_one("dead_zone_max_nodes", self.dead_zone_max_nodes)?;
        let sup = &self.supervisor;
        positive("supervisor.horizon_s", sup.horizon_s)?;
        positive("supervisor.search_horizon_s", sup.search_horizon_s)?;
        positive("supervisor.basin_radius_deg", sup.basin_radius_deg)?;
        // Positive: with no floor, a demand window of fewer than six independent
        // directions prices every configuration at zero (its second moment is singular).
        positive("supervisor.direction_floor", sup.direction_floor)?;
        let within = |name: &'static str, value: f64, lo: f64, hi: f64, reason: &'static str| {
            if value.is_finite() && lo <= value && value < hi {
                Ok(())
            } else {
                Err(ConfigError::InvalidSetting {
                    name,
                    value,
                    reason,
                })
            }
        };
        within(
            "supervisor.hysteresis",
            sup.hysteresis,
            0.0,
            1.0,
            "must be at least 0 and below 1 (at 1 no move can ever pay)",
        )?;
        within(
            "supervisor.outlier_gate",
            sup.outlier_gate,
            1.0 + f64::EPSILON,
            f64::INFINITY,
            "must be above 1 (at or below it the demand window could never grow)",
        )?;
        within(
            "supervisor.map_step_deg",
            sup.map_step_deg,
            MIN_MAP_STEP_DEG,
            f64::INFINITY,
            "must be at least 0.01 deg",
        )?;
        // The window's weight per sample, exp(-dt / window), must stay below 1.
        within(
            "supervisor.demand_window_s",
            sup.demand_window_s,
            dt_s * MIN_WINDOW_SAMPLES,
            dt_s * MAX_WINDOW_SAMPLES,
            "must span 1 to 1e9 samples of dt_s",
        )?;
        within(
            "supervisor.steady_tolerance",
            sup.steady_tolerance,
            0.0,
            f64::INFINITY,
            "must be finite and at least 0",
        )?;
        at_least_one("supervisor.max_map_points", sup.max_map_points)?;
        if sup.max_map_points > MAX_MAP_POINTS {
            return Err(ConfigError::InvalidCount {
                name: "supervisor.max_map_points",
                value: sup.max_map_points,
                reason: "must be at most 100000 (about 18 MB and the first sample's work)",
            });
        }
        if sup.search_starts > MAX_SEARCH_STARTS {
            return Err(ConfigError::InvalidCount {
                name: "supervisor.search_starts",
                value: sup.search_starts,
                reason: "must be at most 10000 (each start is a run of local steps)",
            });
        }
        at_least_one("supervisor.scan_points_per_step", sup.scan_points_per_step)?;
        at_least_one(
            "supervisor.search_steps_per_sample",
            sup.search_steps_per_sample,
        )?;
        if sup.search_steps_per_sample > MAX_SEARCH_STEPS_PER_SAMPLE {
            return Err(ConfigError::InvalidCount {
                name: "supervisor.search_steps_per_sample",
                value: sup.search_steps_per_sample,
                reason: "must be at most 100 (each is a local step, about 2 us on karst)",
            });
        }
        within(
            "supervisor.search_settled_fraction",
            sup.search_settled_fraction,
            0.0,
            1.0,
            "must be at least 0 and below 1",
        )?;
        at_least_one(
            "supervisor.electrical_points_per_step",
            sup.electrical_points_per_step,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_modes_round_trip() {
        Settings::default().validate(0.1).unwrap();
        for mode in Mode::ALL {
            assert_eq!(mode.name().parse::<Mode>().unwrap(), mode);
        }
        assert!("bogus".parse::<Mode>().is_err());
        for objective in [Objective::Effort, Objective::Electrical] {
            assert_eq!(objective.name().parse::<Objective>().unwrap(), objective);
        }
        for search in [DeadZoneSearch::Candidates, DeadZoneSearch::Exact] {
            assert_eq!(search.name().parse::<DeadZoneSearch>().unwrap(), search);
        }
        let error = "watts".parse::<Objective>().unwrap_err();
        assert!(error.contains("effort or electrical"), "{error}");
    }

    #[test]
    fn bad_values_are_rejected() {
        let cases: [fn(&mut Settings); 25] = [
            |s| s.supervisor.steady_tolerance = -0.1,
            |s| s.supervisor.steady_tolerance = f64::NAN,
            |s| s.dead_zone_max_nodes = 0,
            // Regression: 1e-15 passed and made ordinary demands overflow.
            |s| s.hessian_min_eigenvalue = 1e-15,
            // Regression: 3e10 passed and wrecked every mode's allocation.
            |s| s.wrench_weights = [3e10; 6],
            |s| s.slack_weight = f64::NAN,
            |s| s.wrench_weights[3] = -1.0,
            |s| s.corrector_max_iterations = 0,
            |s| s.multiplier_limit = Some(0.0),
            |s| s.supervisor.direction_floor = 0.0,
            |s| s.supervisor.hysteresis = 1.0,
            |s| s.supervisor.outlier_gate = 1.0,
            |s| s.supervisor.map_step_deg = 1e-30,
            |s| s.supervisor.max_map_points = 1_000_000,
            |s| s.supervisor.demand_window_s = 1e300,
            |s| s.supervisor.demand_window_s = 0.01,
            |s| s.supervisor.scan_points_per_step = 0,
            |s| s.supervisor.electrical_points_per_step = 0,
            |s| s.supervisor.search_steps_per_sample = 0,
            |s| s.supervisor.search_steps_per_sample = 101,
            |s| s.supervisor.search_starts = 20_000,
            |s| s.supervisor.search_settled_fraction = -1.0,
            |s| s.supervisor.search_settled_fraction = 1.0,
            |s| s.supervisor.search_horizon_s = 0.0,
            |s| s.supervisor.search_horizon_s = f64::INFINITY,
        ];
        for spoil in cases {
            let mut s = Settings::default();
            spoil(&mut s);
            assert!(matches!(
                s.validate(0.1),
                Err(ConfigError::InvalidSetting { .. } | ConfigError::InvalidCount { .. })
            ));
        }
        // A whole number is printed as one, not as `0.0`.
        let mut s = Settings::default();
        s.supervisor.electrical_points_per_step = 0;
        let message = s.validate(0.1).unwrap_err().to_string();
        assert_eq!(
            message,
            "setting `supervisor.electrical_points_per_step` = 0: must be at least 1"
        );
        for dt_s in [0.0, -0.1, f64::NAN] {
            assert!(Settings::default().validate(dt_s).is_err(), "dt_s = {dt_s}");
        }
    }
}
