//! Scenario files: the mission, the robot, the plant, the gains and the cases to compare.
//!
//! A scenario is TOML (see `docs/scenarios.md` for every key). Paths in it are relative to
//! the scenario file. Every table rejects unknown keys; every value is checked by
//! [`Scenario::load`], and errors name the file and the key.

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use rauv_allocator::{DeadZoneSearch, Health, Objective, Settings as AllocatorSettings};
use rauv_control::{AttitudeGains, Ellipse, LosSettings, PidGains, Waypoints};
use rauv_geometry::Robot;
use rauv_plant::{PlantParams, State, WrenchPulse};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::overrides::Override;

/// The file as written: every section of a scenario, parsed and then checked into a
/// [`Scenario`] (not kept beside it).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    /// One line saying what the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Robot file, relative to the scenario file.
    pub robot: PathBuf,
    /// Simulated time (s), > 0.
    pub duration_s: f64,
    /// Control and allocation sample (s), > 0. Default 0.1 (the paper's).
    #[serde(default = "default_dt_s")]
    pub dt_s: f64,
    /// RK4 steps of the plant per control sample, >= 1. Default 10.
    #[serde(default = "default_plant_substeps")]
    pub plant_substeps: usize,
    /// Rigid-body parameters and ocean current (default: the paper's robot in still water).
    #[serde(default)]
    pub plant: PlantParams,
    /// Initial state of the robot.
    #[serde(default)]
    pub initial: Initial,
    /// Allocator settings shared by every case (the solver's tuning: each case sets its
    /// mode, and the scenario's `dt_s` is the allocator's sample time).
    #[serde(default)]
    pub allocator: AllocatorSettings,
    /// Controller gains.
    pub control: ControlGains,
    /// Anti-windup thresholds.
    #[serde(default)]
    pub anti_windup: AntiWindup,
    /// The mission: one table `[mission.KIND]`.
    pub mission: MissionSpec,
    /// Body wrench pulses added to the plant's input over given time intervals (a physical
    /// disturbance: the controller sees only its effect on the motion).
    #[serde(default)]
    pub disturbances: Vec<WrenchPulse>,
    /// Body wrench pulses added to the controller's desired wrench before allocation (what
    /// the paper injects at 23.4-27.6 s and 46.8-46.9 s: the allocator must deliver them).
    #[serde(default)]
    pub controller_disturbances: Vec<WrenchPulse>,
    /// How the summary's error statistics are taken.
    #[serde(default)]
    pub metrics: Metrics,
    /// Thruster and joint faults during the run, the same in every case.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// The runs to compare: same mission, different allocation.
    pub cases: Vec<CaseSpec>,
}

/// A fault as written: one `[[faults]]` table, its `kind` one of these.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FaultSpec {
    /// `kind = "thruster-failed"`: from `time_s` (s) on, the thruster makes no thrust.
    ThrusterFailed {
        /// When (s), in `[0, duration_s)`.
        time_s: f64,
        /// The thruster's name in the robot file.
        thruster: String,
    },
    /// `kind = "thruster-degraded"`: from `time_s` on, the thruster's limits are scaled by
    /// `max_fraction` (in [0, 1]).
    ThrusterDegraded {
        /// When (s), in `[0, duration_s)`.
        time_s: f64,
        /// The thruster's name in the robot file.
        thruster: String,
        /// Fraction of its thrust limits left.
        max_fraction: f64,
    },
    /// `kind = "joint-stuck"`: from `time_s` on, the joint stays where it is.
    JointStuck {
        /// When (s), in `[0, duration_s)`.
        time_s: f64,
        /// The joint's name in the robot file.
        joint: String,
    },
}

/// A checked fault: when, and what it does.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// When (s).
    pub time_s: f64,
    /// What fails.
    pub event: FaultEvent,
    /// What it is, for summaries (e.g. "thruster 2 failed").
    pub label: String,
}

/// What a fault does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultEvent {
    /// Thruster `index` gets this health (in the allocator and the plant).
    Thruster {
        /// The thruster's index.
        index: usize,
        /// Its health from then on.
        health: Health,
    },
    /// Joint `index` sticks at the angle it has then.
    JointStuck {
        /// The joint's index.
        index: usize,
    },
}

fn default_dt_s() -> f64 {
    0.1
}

fn default_plant_substeps() -> usize {
    10
}

/// Initial state. Default: at rest at the NED origin, level, heading north.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Initial {
    /// Position in NED (m).
    pub position_ned_m: [f64; 3],
    /// Attitude as ZYX Euler angles (roll, pitch, yaw) (deg).
    pub euler_deg: [f64; 3],
    /// Linear velocity in the body frame (u, v, w) (m/s).
    pub velocity_body_m_s: [f64; 3],
    /// Angular velocity in the body frame (p, q, r) (rad/s).
    pub omega_body_rad_s: [f64; 3],
}

/// Gains of the controllers. Each PID's output is a force (N) or a torque (N m).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlGains {
    /// Body-velocity PIDs on (u, v, w), error in m/s (path following).
    pub velocity: Option<[PidGains; 3]>,
    /// NED-position PIDs on (north, east, down), error in m (station keeping, legs).
    pub position: Option<[PidGains; 3]>,
    /// The attitude law; every mission needs one.
    pub attitude: AttitudeLaw,
    /// Feedforward of the quadratic damping at the reference velocity, `d v_ref |v_ref|`,
    /// per body axis (N s^2/m^2), >= 0, so the PIDs only correct errors. Default 0 (none).
    #[serde(default)]
    pub damping_feedforward_n_s2_m2: [f64; 3],
}

/// The attitude law, exactly one kind: the one key of `[control.attitude]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttitudeLaw {
    /// `[control.attitude.quaternion]`: the quaternion attitude and rate controller.
    Quaternion(AttitudeGains),
    /// `control.attitude.euler_pid = [roll, pitch, yaw]` (path following only): PIDs on the
    /// ZYX Euler-angle errors (rad), output the body torques about x, y, z (N m),
    /// derivative on the body rates (the paper's section 4.2 uses "a PID controller").
    EulerPid([PidGains; 3]),
}

/// When an axis counts as saturated for the PIDs' anti-windup: the allocator's residual
/// (desired minus achieved wrench) on it exceeds the threshold.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AntiWindup {
    /// Force residual threshold (N), >= 0. Default 0.05.
    pub force_n: f64,
    /// Torque residual threshold (N m), >= 0. Default 0.005.
    pub torque_n_m: f64,
}

impl Default for AntiWindup {
    fn default() -> Self {
        Self {
            force_n: 0.05,
            torque_n_m: 0.005,
        }
    }
}

/// The mission as written: exactly one kind, the one key of the `[mission]` table.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissionSpec {
    /// `[mission.path_following]`: line-of-sight path following (the ellipse mission).
    PathFollowing(PathFollowing),
    /// `[mission.station_keeping]`: hold a position while turning at given body rates.
    StationKeeping(StationKeeping),
    /// `[mission.legs]`: a sequence of legs, each ending at a pose (the pool mission).
    Legs(Legs),
}

/// A path as written: exactly one kind, the one key of the `path` table.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathSpec {
    /// `[mission.path_following.path.ellipse]`: the paper's spatial ellipse, eqs. (17)-(19).
    Ellipse(Ellipse),
    /// `[mission.path_following.path.waypoints]`: straight legs through points.
    Waypoints(WaypointPath),
}

/// Path following: the path, the speed along it and the LOS guidance law.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathFollowing {
    /// The path.
    pub path: PathSpec,
    /// Path parameter the guidance starts from. Default 0.
    #[serde(default)]
    pub initial_parameter: f64,
    /// LOS guidance: lookahead, desired speed U_d, along-track gain.
    #[serde(default)]
    pub los: LosSettings,
}

/// A path of straight legs; its parameter is the arc length from the first point (m).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointPath {
    /// The points, NED (m): at least two, consecutive points distinct.
    pub points_ned_m: Vec<[f64; 3]>,
}

/// A checked path-following mission: one path, where the guidance starts on it, and the LOS
/// settings.
#[derive(Clone, Debug)]
pub struct PathMission {
    /// The path.
    pub path: PathKind,
    /// Path parameter the guidance starts from.
    pub initial_parameter: f64,
    /// LOS guidance settings.
    pub los: LosSettings,
}

/// The checked path of a path-following mission.
#[derive(Clone, Debug)]
pub enum PathKind {
    /// The ellipse.
    Ellipse(Ellipse),
    /// Straight legs.
    Waypoints(Waypoints),
}

impl PathKind {
    /// The path, for the guidance.
    pub fn as_path(&self) -> &dyn rauv_control::Path {
        match self {
            Self::Ellipse(e) => e,
            Self::Waypoints(w) => w,
        }
    }
}

/// Station keeping: hold a position while turning at constant body rates.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationKeeping {
    /// Position to hold, NED (m).
    pub position_ned_m: [f64; 3],
    /// Body angular velocity to follow (p, q, r) (rad/s).
    pub omega_body_rad_s: [f64; 3],
}

/// A mission of legs. The reference pose moves from the end of one leg to the next at a
/// bounded speed and yaw rate; a leg is done when the robot is within the acceptance radius
/// and heading error of its end.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Legs {
    /// Speed of the reference position along a leg (m/s), > 0.
    pub speed_m_s: f64,
    /// Turning rate of the reference yaw (deg/s), > 0.
    pub yaw_rate_deg_s: f64,
    /// Position acceptance radius (m), > 0.
    pub acceptance_m: f64,
    /// Yaw acceptance (deg), > 0.
    pub acceptance_deg: f64,
    /// The legs, in order; the first starts at the initial position and yaw.
    pub legs: Vec<Leg>,
}

/// One leg: where it ends.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Leg {
    /// Name used by schedules, logs and plots (e.g. `A-B`).
    pub name: String,
    /// End position, NED (m).
    pub to_ned_m: [f64; 3],
    /// End yaw (deg).
    pub yaw_deg: f64,
}

/// Error statistics of the summary.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Metrics {
    /// Samples before this time (s) are left out of the error RMS and max (the approach or
    /// the dive to the station). Default 0.
    pub settle_s: f64,
}

impl Default for Metrics {
    fn default() -> Self {
        Self { settle_s: 0.0 }
    }
}

/// How a case allocates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CaseMode {
    /// Angles held at `alpha_deg`; thrusts by the corrector.
    Fixed,
    /// The configuration supervisor over the paper's predictor-corrector, from `alpha_deg`.
    Dynamic,
    /// The paper's predictor-corrector alone (local), from `alpha_deg`.
    Local,
    /// Pseudo-inverse with clipping at `alpha_deg`.
    Pinv,
    /// SQP iterated to convergence every sample, from `alpha_deg`.
    Converged,
    /// Fixed angles that change on a schedule; the joints move at their rate limit.
    Scheduled,
}

/// One run of the mission.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Name in tables, files and legends (e.g. `fixed-70`); letters, digits, `-` and `_`.
    pub name: String,
    /// Allocation mode.
    pub mode: CaseMode,
    /// Initial joint angles (deg); the held angles of `fixed` and `pinv`.
    pub alpha_deg: Vec<f64>,
    /// Target angles over time (`scheduled` only).
    #[serde(default)]
    pub schedule: Vec<ScheduleEntry>,
    /// This case's allocator objective, instead of `[allocator] objective`.
    #[serde(default)]
    pub objective: Option<Objective>,
    /// This case's dead-zone search, instead of `[allocator] dead_zone_search`.
    #[serde(default)]
    pub dead_zone_search: Option<DeadZoneSearch>,
}

/// From a time or from the start of a leg on, the joints go to `alpha_deg`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleEntry {
    /// When the entry starts.
    pub from: ScheduleStart,
    /// Target angles (deg).
    pub alpha_deg: Vec<f64>,
}

/// When a schedule entry starts, as written: `from = { time_s = 4.0 }` or
/// `from = { leg = "B-C" }`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScheduleStart {
    /// At this time (s).
    TimeS(f64),
    /// At the start of the leg with this name.
    Leg(String),
}

/// When a schedule entry starts.
#[derive(Clone, Debug, PartialEq)]
pub enum Trigger {
    /// At this time (s).
    Time(f64),
    /// When this leg (index into the legs) starts.
    Leg(usize),
}

/// A checked case, angles in radians.
#[derive(Clone, Debug)]
pub struct Case {
    /// Name.
    pub name: String,
    /// Mode.
    pub mode: CaseMode,
    /// Initial angles (rad).
    pub alpha_rad: Vec<f64>,
    /// Schedule (`scheduled` only): trigger and target angles (rad), in file order.
    pub schedule: Vec<(Trigger, Vec<f64>)>,
    /// The case's allocator objective, if it sets its own.
    pub objective: Option<Objective>,
    /// The case's dead-zone search, if it sets its own.
    pub dead_zone_search: Option<DeadZoneSearch>,
}

impl Case {
    /// The allocator settings the case runs with: the scenario's, with the case's own
    /// objective and dead-zone search where it sets them.
    pub fn settings(&self, scenario: &AllocatorSettings) -> AllocatorSettings {
        let mut settings = scenario.clone();
        settings.objective = self.objective.unwrap_or(settings.objective);
        settings.dead_zone_search = self.dead_zone_search.unwrap_or(settings.dead_zone_search);
        settings
    }
}

/// `message` with a hint when it refuses a supervisor setting written directly in the
/// allocator's table (`key `{allocator}NAME`: unknown field `NAME``, `allocator` the table's
/// path as the message writes it): where the key belongs.
pub fn with_supervisor_hint(message: &str, allocator: &str) -> String {
    let supervisor_keys = toml::Value::try_from(rauv_allocator::SupervisorSettings::default())
        .ok()
        .and_then(|v| v.as_table().map(|t| t.keys().cloned().collect::<Vec<_>>()))
        .unwrap_or_default();
    let misplaced = supervisor_keys.iter().find(|name| {
        message.contains(&format!("key `{allocator}{name}`"))
            && message.contains(&format!("unknown field `{name}`"))
    });
    match misplaced {
        Some(name) => format!(
            "{message}; `{name}` is a setting of the supervisor: `{allocator}supervisor.{name}` \
             ([allocator.supervisor] in a scenario)"
        ),
        None => message.to_string(),
    }
}

/// The mission the scenario defines (exactly one per file).
#[derive(Clone, Debug)]
pub enum Mission {
    /// `[path_following]`, checked.
    PathFollowing(PathMission),
    /// `[station_keeping]`.
    StationKeeping(StationKeeping),
    /// `[legs]`.
    Legs(Legs),
}

/// A loaded and checked scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name: the file's stem.
    pub name: String,
    /// The file it came from.
    pub path: PathBuf,
    /// Where its text came from: the file's hash, the overrides, the robot file.
    pub source: Source,
    /// One line saying what the scenario shows (figure subtitles).
    pub description: String,
    /// Sample times and duration.
    pub timing: Timing,
    /// Rigid-body parameters and ocean current.
    pub plant: PlantParams,
    /// The plant's state at the start of every case.
    pub initial: State,
    /// Controller gains (those the mission uses).
    pub control: ControlGains,
    /// Anti-windup thresholds.
    pub anti_windup: AntiWindup,
    /// Physical disturbances (added to the plant's input).
    pub disturbances: Vec<WrenchPulse>,
    /// Disturbances added to the desired wrench before allocation.
    pub controller_disturbances: Vec<WrenchPulse>,
    /// How the summary's error statistics are taken.
    pub metrics: Metrics,
    /// The faults, in time order.
    pub faults: Vec<Fault>,
    /// The robot it names.
    pub robot: Robot,
    /// Allocator settings (mode set per case at run time).
    pub allocator: AllocatorSettings,
    /// The mission.
    pub mission: Mission,
    /// The checked cases.
    pub cases: Vec<Case>,
}

/// A scenario's sample times and duration, checked: at least one and at most
/// [`MAX_STEPS`] samples, at least one plant step per sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Simulated time (s).
    pub duration_s: f64,
    /// Control and allocation sample (s).
    pub dt_s: f64,
    /// RK4 steps of the plant per control sample.
    pub plant_substeps: usize,
}

impl Timing {
    /// Number of control samples of a run.
    pub fn steps(&self) -> usize {
        (self.duration_s / self.dt_s).round() as usize
    }
}

/// Where a scenario's text came from, for the run's metadata.
#[derive(Clone, Debug, Default)]
pub struct Source {
    /// SHA-256 of the file's bytes (hex).
    pub sha256: String,
    /// The overrides applied, as written (`KEY=VALUE`).
    pub overrides: Vec<String>,
    /// The robot file, as resolved from the scenario's directory.
    pub robot_file: PathBuf,
}

impl Scenario {
    /// Reads, parses and checks a scenario file and the robot file it names.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SimError> {
        Self::load_with_overrides(path, &[])
    }

    /// As [`Scenario::load`], with `overrides` applied to the file's keys first (each is
    /// checked as the same key in the file would be).
    pub fn load_with_overrides(
        path: impl AsRef<Path>,
        overrides: &[Override],
    ) -> Result<Self, SimError> {
        let path = path.as_ref();
        let text = rauv_geometry::read_text_file(path).map_err(|message| SimError::Io {
            path: path.to_path_buf(),
            message,
        })?;
        let edited = crate::overrides::apply(&text, overrides).map_err(|(key, reason)| {
            if key.is_empty() {
                SimError::Parse {
                    path: path.to_path_buf(),
                    message: reason,
                }
            } else {
                SimError::Invalid {
                    path: path.to_path_buf(),
                    key,
                    reason,
                }
            }
        })?;
        let mut scenario = Self::from_toml_str(&edited, path).map_err(|e| match e {
            SimError::Parse { path, message } if !overrides.is_empty() => SimError::Parse {
                path,
                message: crate::overrides::name_the_key(&message),
            },
            other => other,
        })?;
        if !overrides.is_empty() {
            // The file's own hash: what was parsed is the text with the overrides applied.
            scenario.source.sha256 = crate::metadata::sha256_hex(text.as_bytes());
        }
        scenario.source.overrides = overrides.iter().map(ToString::to_string).collect();
        Ok(scenario)
    }

    /// Parses and checks scenario text; `path` names it in errors and resolves the robot
    /// file.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, SimError> {
        let file: ScenarioFile =
            rauv_geometry::parse_toml(text).map_err(|message| SimError::Parse {
                path: path.to_path_buf(),
                message: with_supervisor_hint(&message, "allocator."),
            })?;
        let invalid = |key: &str, reason: String| SimError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let robot_file = dir.join(&file.robot);
        let robot = Robot::from_file(&robot_file).map_err(|error| SimError::Robot {
            path: path.to_path_buf(),
            error,
        })?;
        if let Some(i) = robot.thruster_without_table() {
            return Err(invalid(
                "robot",
                format!(
                    "{}: thruster `{}` has thrust limits only; the simulator needs a bench \
                     table for every thruster (its plant turns each PWM command into thrust \
                     and its power and Wh outputs come from the table)",
                    robot_file.display(),
                    robot.mounts()[i].name()
                ),
            ));
        }
        positive(file.duration_s).map_err(|r| invalid("duration_s", r))?;
        positive(file.dt_s).map_err(|r| invalid("dt_s", r))?;
        check_steps(file.duration_s, file.dt_s).map_err(|r| invalid("duration_s", r))?;
        if !(1..=MAX_PLANT_SUBSTEPS).contains(&file.plant_substeps) {
            return Err(invalid(
                "plant_substeps",
                format!("must be in 1..={MAX_PLANT_SUBSTEPS}"),
            ));
        }
        file.plant
            .validate()
            .map_err(|e| invalid("plant", e.to_string()))?;
        let init = &file.initial;
        for (key, v) in [
            ("initial.position_ned_m", &init.position_ned_m),
            ("initial.euler_deg", &init.euler_deg),
            ("initial.velocity_body_m_s", &init.velocity_body_m_s),
            ("initial.omega_body_rad_s", &init.omega_body_rad_s),
        ] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(invalid(key, "must be finite".into()));
            }
        }
        let allocator = file.allocator.clone();
        let aw = &file.anti_windup;
        for (key, v) in [
            ("anti_windup.force_n", aw.force_n),
            ("anti_windup.torque_n_m", aw.torque_n_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(key, format!("{v} must be finite and >= 0")));
            }
        }
        if !(file.metrics.settle_s.is_finite() && file.metrics.settle_s >= 0.0) {
            return Err(invalid(
                "metrics.settle_s",
                "must be finite and >= 0".into(),
            ));
        }
        for (key, pulses) in [
            ("disturbances", &file.disturbances),
            ("controller_disturbances", &file.controller_disturbances),
        ] {
            for (k, pulse) in pulses.iter().enumerate() {
                pulse
                    .validate()
                    .map_err(|e| invalid(&format!("{key}[{k}]"), e.to_string()))?;
            }
        }
        allocator
            .validate(file.dt_s)
            .map_err(|e| invalid("allocator", e.to_string()))?;
        // The names against the robot now, not at the first case's start.
        allocator
            .thrust_weights(&robot)
            .map_err(|e| invalid("allocator", e.to_string()))?;
        let mut faults = Vec::with_capacity(file.faults.len());
        for (k, spec) in file.faults.iter().enumerate() {
            let fault = check_fault(spec, &robot, file.duration_s)
                .map_err(|(key, reason)| invalid(&format!("faults[{k}].{key}"), reason))?;
            faults.push(fault);
        }
        // Stable: faults at the same time keep the file's order.
        faults.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let mission = mission(&file.mission).map_err(|(key, reason)| invalid(&key, reason))?;
        control_fits(&file.control, &mission).map_err(|(key, reason)| invalid(&key, reason))?;
        if file.cases.is_empty() {
            return Err(invalid("cases", "at least one case is needed".into()));
        }
        let mut cases = Vec::with_capacity(file.cases.len());
        for (k, spec) in file.cases.iter().enumerate() {
            let case = check_case(spec, &robot, &mission)
                .map_err(|(key, reason)| invalid(&format!("cases[{k}].{key}"), reason))?;
            // Before any case runs: a mode that cannot honour the case's objective or search,
            // named where it was written (the case's own key, else the allocator's).
            case.settings(&allocator)
                .check_mode(crate::run::allocator_mode(case.mode))
                .map_err(|e| {
                    let key = match &e {
                        rauv_allocator::ConfigError::NotInMode { setting, .. } => {
                            let own = if *setting == "objective" {
                                case.objective.is_some()
                            } else {
                                case.dead_zone_search.is_some()
                            };
                            let table = if own {
                                format!("cases[{k}]")
                            } else {
                                "allocator".into()
                            };
                            format!("{table}.{setting}")
                        }
                        _ => format!("cases[{k}]"),
                    };
                    invalid(&key, format!("case `{}`: {e}", case.name))
                })?;
            if cases.iter().any(|c: &Case| c.name == case.name) {
                return Err(invalid(
                    &format!("cases[{k}].name"),
                    format!("`{}` is used twice", case.name),
                ));
            }
            cases.push(case);
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into());
        Ok(Self {
            name,
            path: path.to_path_buf(),
            source: Source {
                sha256: crate::metadata::sha256_hex(text.as_bytes()),
                overrides: Vec::new(),
                robot_file,
            },
            description: file.description,
            timing: Timing {
                duration_s: file.duration_s,
                dt_s: file.dt_s,
                plant_substeps: file.plant_substeps,
            },
            plant: file.plant,
            initial: initial_state(&file.initial),
            control: file.control,
            anti_windup: file.anti_windup,
            disturbances: file.disturbances,
            controller_disturbances: file.controller_disturbances,
            metrics: file.metrics,
            faults,
            robot,
            allocator,
            mission,
            cases,
        })
    }

    /// Number of control samples of a run.
    pub fn steps(&self) -> usize {
        self.timing.steps()
    }

    /// Keeps only the case named `name`.
    pub fn select_case(&mut self, name: &str) -> Result<(), SimError> {
        if !self.cases.iter().any(|c| c.name == name) {
            return Err(SimError::UnknownCase {
                name: name.to_string(),
                available: self
                    .cases
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        self.cases.retain(|c| c.name == name);
        Ok(())
    }

    /// Replaces the duration (s), e.g. for a short check run. A duration that would end the
    /// run before one of its faults is refused (the fault would silently not happen).
    pub fn set_duration_s(&mut self, duration_s: f64) -> Result<(), SimError> {
        positive(duration_s)
            .and_then(|()| check_steps(duration_s, self.timing.dt_s))
            .and_then(
                |()| match self.faults.iter().find(|f| f.time_s >= duration_s) {
                    Some(f) => Err(format!(
                        "{duration_s} s ends the run before the fault `{}` at {} s",
                        f.label, f.time_s
                    )),
                    None => Ok(()),
                },
            )
            .map_err(|reason| SimError::Invalid {
                path: self.path.clone(),
                key: "duration_s".into(),
                reason,
            })?;
        self.timing.duration_s = duration_s;
        Ok(())
    }
}

/// The plant state of the file's `[initial]` section.
fn initial_state(init: &Initial) -> State {
    let [roll, pitch, yaw] = init.euler_deg.map(f64::to_radians);
    State {
        position_ned_m: Vector3::from(init.position_ned_m),
        attitude: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        velocity_body_m_s: Vector3::from(init.velocity_body_m_s),
        omega_body_rad_s: Vector3::from(init.omega_body_rad_s),
    }
}

/// Most control samples a run may have (28 h at 0.1 s): the logs hold every sample in memory
/// (about 1.1 kB each for the karst robot, measured), so this bounds a case's memory to about
/// 1 GB.
pub const MAX_STEPS: usize = 1_000_000;

/// Most plant RK4 steps per control sample.
pub const MAX_PLANT_SUBSTEPS: usize = 10_000;

/// `Ok` when the run has at least one and at most [`MAX_STEPS`] samples.
fn check_steps(duration_s: f64, dt_s: f64) -> Result<(), String> {
    let steps = (duration_s / dt_s).round();
    if steps < 1.0 || steps > MAX_STEPS as f64 {
        return Err(format!(
            "duration_s / dt_s = {steps} samples; a run needs 1 to {MAX_STEPS}"
        ));
    }
    Ok(())
}

/// `Ok` for a finite positive value, else the reason.
fn positive(v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{v} must be finite and > 0"))
    }
}

type KeyError = (String, String);

fn key_err(key: &str, reason: impl Into<String>) -> KeyError {
    (key.to_string(), reason.into())
}

/// Picks the one mission section and checks it.
fn mission(spec: &MissionSpec) -> Result<Mission, KeyError> {
    match spec {
        MissionSpec::PathFollowing(pf) => path_mission(pf),
        MissionSpec::StationKeeping(sk) => {
            for (key, v) in [
                ("mission.station_keeping.position_ned_m", &sk.position_ned_m),
                (
                    "mission.station_keeping.omega_body_rad_s",
                    &sk.omega_body_rad_s,
                ),
            ] {
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(key_err(key, "must be finite"));
                }
            }
            Ok(Mission::StationKeeping(sk.clone()))
        }
        MissionSpec::Legs(legs) => legs_mission(legs),
    }
}

fn path_mission(pf: &PathFollowing) -> Result<Mission, KeyError> {
    const KEY: &str = "mission.path_following";
    if !pf.initial_parameter.is_finite() {
        return Err(key_err(
            &format!("{KEY}.initial_parameter"),
            "must be finite",
        ));
    }
    pf.los
        .validate()
        .map_err(|e| key_err(&format!("{KEY}.los"), e.to_string()))?;
    let path = match &pf.path {
        PathSpec::Ellipse(ellipse) => {
            ellipse
                .validate()
                .map_err(|e| key_err(&format!("{KEY}.path.ellipse"), e.to_string()))?;
            PathKind::Ellipse(ellipse.clone())
        }
        PathSpec::Waypoints(w) => {
            let points: Vec<Vector3<f64>> =
                w.points_ned_m.iter().map(|p| Vector3::from(*p)).collect();
            PathKind::Waypoints(Waypoints::new(&points).map_err(|e| {
                key_err(&format!("{KEY}.path.waypoints.points_ned_m"), e.to_string())
            })?)
        }
    };
    Ok(Mission::PathFollowing(PathMission {
        path,
        initial_parameter: pf.initial_parameter,
        los: pf.los.clone(),
    }))
}

fn legs_mission(legs: &Legs) -> Result<Mission, KeyError> {
    for (key, v) in [
        ("mission.legs.speed_m_s", legs.speed_m_s),
        ("mission.legs.yaw_rate_deg_s", legs.yaw_rate_deg_s),
        ("mission.legs.acceptance_m", legs.acceptance_m),
        ("mission.legs.acceptance_deg", legs.acceptance_deg),
    ] {
        positive(v).map_err(|r| key_err(key, r))?;
    }
    if legs.legs.is_empty() {
        return Err(key_err("mission.legs.legs", "at least one leg is needed"));
    }
    for (k, leg) in legs.legs.iter().enumerate() {
        if !(leg.to_ned_m.iter().all(|x| x.is_finite()) && leg.yaw_deg.is_finite()) {
            return Err(key_err(
                &format!("mission.legs.legs[{k}]"),
                "must be finite",
            ));
        }
        if legs.legs[..k].iter().any(|l| l.name == leg.name) {
            return Err(key_err(
                &format!("mission.legs.legs[{k}].name"),
                format!("`{}` is used twice", leg.name),
            ));
        }
    }
    Ok(Mission::Legs(legs.clone()))
}

/// The mission's controllers need their gains.
fn control_fits(control: &ControlGains, mission: &Mission) -> Result<(), KeyError> {
    let path_following = matches!(mission, Mission::PathFollowing(..));
    let (needed, unused) = if path_following {
        (
            ("control.velocity", &control.velocity),
            ("control.position", &control.position),
        )
    } else {
        (
            ("control.position", &control.position),
            ("control.velocity", &control.velocity),
        )
    };
    let Some(gains) = needed.1 else {
        return Err(key_err(needed.0, "this mission needs these gains"));
    };
    // A block the mission does not use is a mistake (a gain tuned that never acts).
    if unused.1.is_some() {
        return Err(key_err(
            unused.0,
            format!(
                "this mission does not use these gains (it uses `{}`)",
                needed.0
            ),
        ));
    }
    for (k, g) in gains.iter().enumerate() {
        g.validate()
            .map_err(|e| key_err(&format!("{}[{k}]", needed.0), e.to_string()))?;
    }
    if !control
        .damping_feedforward_n_s2_m2
        .iter()
        .all(|d| d.is_finite() && *d >= 0.0)
    {
        return Err(key_err(
            "control.damping_feedforward_n_s2_m2",
            "must be finite and >= 0",
        ));
    }
    match &control.attitude {
        AttitudeLaw::Quaternion(gains) => gains
            .validate()
            .map_err(|e| key_err("control.attitude.quaternion", e.to_string()))?,
        AttitudeLaw::EulerPid(euler) => {
            if !path_following {
                return Err(key_err(
                    "control.attitude.euler_pid",
                    "only path following uses Euler-angle PIDs",
                ));
            }
            for (k, g) in euler.iter().enumerate() {
                g.validate().map_err(|e| {
                    key_err(&format!("control.attitude.euler_pid[{k}]"), e.to_string())
                })?;
            }
        }
    }
    Ok(())
}

/// A fault checked against the robot and the run's duration.
fn check_fault(spec: &FaultSpec, robot: &Robot, duration_s: f64) -> Result<Fault, KeyError> {
    let thruster = |name: &str| {
        robot
            .thruster_index(name)
            .map_err(|e| key_err("thruster", e.to_string()))
    };
    let (time_s, event, label) = match spec {
        FaultSpec::ThrusterFailed {
            time_s,
            thruster: name,
        } => {
            let health = Health::Failed;
            let event = FaultEvent::Thruster {
                index: thruster(name)?,
                health,
            };
            (*time_s, event, format!("thruster {name} failed"))
        }
        FaultSpec::ThrusterDegraded {
            time_s,
            thruster: name,
            max_fraction,
        } => {
            if !(0.0..=1.0).contains(max_fraction) {
                return Err(key_err(
                    "max_fraction",
                    format!("{max_fraction} is not in [0, 1]"),
                ));
            }
            let health = Health::Degraded {
                max_fraction: *max_fraction,
            };
            let event = FaultEvent::Thruster {
                index: thruster(name)?,
                health,
            };
            (
                *time_s,
                event,
                format!("thruster {name} degraded to {max_fraction}"),
            )
        }
        FaultSpec::JointStuck { time_s, joint } => {
            let index = robot
                .joint_index(joint)
                .map_err(|e| key_err("joint", e.to_string()))?;
            (
                *time_s,
                FaultEvent::JointStuck { index },
                format!("joint {joint} stuck"),
            )
        }
    };
    if !(time_s.is_finite() && (0.0..duration_s).contains(&time_s)) {
        return Err(key_err(
            "time_s",
            format!("{time_s} is not in [0, duration_s = {duration_s})"),
        ));
    }
    Ok(Fault {
        time_s,
        event,
        label,
    })
}

/// Angles in degrees -> radians, checked against the robot's joints.
fn angles(robot: &Robot, key: &str, deg: &[f64]) -> Result<Vec<f64>, KeyError> {
    let rad: Vec<f64> = deg.iter().map(|d| d.to_radians()).collect();
    robot
        .check_angles(&rad)
        .map_err(|e| key_err(key, e.to_string()))?;
    Ok(rad)
}

fn check_case(spec: &CaseSpec, robot: &Robot, mission: &Mission) -> Result<Case, KeyError> {
    let name_ok = !spec.name.is_empty()
        && spec
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !name_ok {
        return Err(key_err(
            "name",
            format!("`{}`: use letters, digits, `-` and `_`", spec.name),
        ));
    }
    let alpha_rad = angles(robot, "alpha_deg", &spec.alpha_deg)?;
    let scheduled = spec.mode == CaseMode::Scheduled;
    if scheduled == spec.schedule.is_empty() {
        return Err(key_err(
            "schedule",
            "a `scheduled` case needs a schedule, and only it may have one",
        ));
    }
    let mut schedule = Vec::with_capacity(spec.schedule.len());
    for (k, entry) in spec.schedule.iter().enumerate() {
        let key = format!("schedule[{k}]");
        let trigger = match &entry.from {
            ScheduleStart::TimeS(t) if t.is_finite() && *t >= 0.0 => Trigger::Time(*t),
            ScheduleStart::TimeS(_) => {
                return Err(key_err(&format!("{key}.from.time_s"), "must be >= 0"))
            }
            ScheduleStart::Leg(leg) => {
                let Mission::Legs(legs) = mission else {
                    return Err(key_err(
                        &format!("{key}.from.leg"),
                        "only a `[mission.legs]` mission has legs",
                    ));
                };
                let index = legs
                    .legs
                    .iter()
                    .position(|l| &l.name == leg)
                    .ok_or_else(|| {
                        key_err(&format!("{key}.from.leg"), format!("no leg named `{leg}`"))
                    })?;
                Trigger::Leg(index)
            }
        };
        let target = angles(robot, &format!("{key}.alpha_deg"), &entry.alpha_deg)?;
        schedule.push((trigger, target));
    }
    Ok(Case {
        name: spec.name.clone(),
        mode: spec.mode,
        alpha_rad,
        schedule,
        objective: spec.objective,
        dead_zone_search: spec.dead_zone_search,
    })
}
