//! `rauv allocate`: hold one desired wrench for N samples and print the last allocation.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::Vector6;
use rauv_allocator::{
    Allocation, Allocator, DeadZoneSearch, Dof, Health, Mode, Objective, RunContext, Settings,
    Status,
};
use serde::Serialize;

use crate::{load_robot, parse_angles, parse_numbers};

/// Arguments of `rauv allocate`. Numbers and names are parsed here, not by clap, so that
/// every bad value gives a one-line error.
#[derive(Args)]
pub struct AllocateArgs {
    /// Robot file (TOML). Default: the shipped karst robot.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Desired body wrench FX,FY,FZ,TX,TY,TZ (N, N m), e.g. 20,0,3,0,0,0.5.
    #[arg(long, allow_hyphen_values = true)]
    wrench: String,
    /// Starting joint angles in degrees (e.g. 60,80). Default: each joint's reference angle
    /// (45,45 on karst, the paper's initial guess) with zero thrust.
    #[arg(long, allow_hyphen_values = true)]
    alpha_deg: Option<String>,
    /// Number of samples the wrench is held for. Default 1.
    #[arg(long, allow_hyphen_values = true, default_value = "1")]
    steps: String,
    /// Allocation mode: dynamic (supervised), local (the paper's scheme alone), fixed, pinv or
    /// converged. Default dynamic.
    #[arg(long, allow_hyphen_values = true, default_value = "dynamic")]
    mode: String,
    /// What the thrusts minimise: effort (||F||^2, the paper's) or electrical (the bench
    /// table's power). Default effort.
    #[arg(long, allow_hyphen_values = true, default_value = "effort")]
    objective: String,
    /// How the dead zone is honoured: candidates (bounded heuristic) or exact (branch and
    /// bound). Default candidates.
    #[arg(long, allow_hyphen_values = true, default_value = "candidates")]
    dead_zone_search: String,
    /// The degrees of freedom allocated, comma-separated names from surge, sway, heave,
    /// roll, pitch, yaw (e.g. surge,sway,yaw for a surface vessel); the others' rows are
    /// left out of the problem. Default: all six.
    #[arg(long, allow_hyphen_values = true)]
    controlled_dofs: Option<String>,
    /// Override an allocator setting, KEY=VALUE with VALUE in TOML (e.g.
    /// `multiplier_limit=1000`, `supervisor.horizon_s=30`; the keys of a scenario's
    /// `[allocator]` section); repeatable, applied in order. The objective, the dead-zone
    /// search and the controlled degrees of freedom have their own flags.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    set: Vec<rauv_sim::Override>,
    /// Thrusters that have failed (no thrust), by name, comma-separated, e.g. 2,5.
    #[arg(long, allow_hyphen_values = true)]
    failed_thrusters: Option<String>,
    /// Joints stuck at an angle, NAME=DEGREES, comma-separated, e.g. alpha_B=60.
    #[arg(long, allow_hyphen_values = true)]
    stuck_joint: Option<String>,
}

#[derive(Serialize)]
struct AllocateReport {
    mode: String,
    objective: String,
    dead_zone_search: String,
    /// The degrees of freedom allocated; the others read 0 in `wrench_achieved`.
    controlled_dofs: Vec<Dof>,
    /// The robot's joint names, in the order of `alpha_deg`.
    joints: Vec<String>,
    alpha_deg: Vec<f64>,
    /// The robot's thruster names, in the order of `forces_n` and `pwm_us`.
    thrusters: Vec<String>,
    forces_n: Vec<f64>,
    /// Left out when a thruster has limits only (no bench table, so no PWM).
    #[serde(skip_serializing_if = "Option::is_none")]
    pwm_us: Option<Vec<f64>>,
    /// The wrenches, each (Fx, Fy, Fz, Tx, Ty, Tz) in N and N m: the demand, `A F` with the
    /// commanded thrusts, and their difference (the rows not in `controlled_dofs` read 0).
    wrench_desired: Vec<f64>,
    wrench_achieved: Vec<f64>,
    residual: Vec<f64>,
    /// Norm of the unallocated wrench `w - A F` (N and N m together).
    residual_norm: f64,
    /// `||F||^2` (N^2).
    energy_n2: f64,
    /// Electrical power of the thrusts from the bench tables (W); left out when a thruster
    /// has limits only.
    #[serde(skip_serializing_if = "Option::is_none")]
    power_w: Option<f64>,
    saturated: Vec<bool>,
    /// The thrusters failed (`--failed-thrusters`) and the joints stuck (`--stuck-joint`).
    failed_thrusters: Vec<String>,
    stuck_joints: Vec<String>,
    /// Norm of the part of the demand the thrusters left cannot make at the final angles
    /// (before dead-zone rounding; N and N m together).
    unattainable_norm: f64,
    steps: usize,
    /// What the solvers did in the last sample (the allocator's `Status`: iterations,
    /// `travelling`, `price_capped` when part of the demand was left out on purpose, the
    /// exact dead-zone search's `dead_zone_nodes` and `node_limit_hit`, ...).
    status: Status,
    /// What the joints and the supervisor did over all the steps.
    over_steps: OverSteps,
}

/// Sums over the steps of `rauv allocate` (the last sample's `status` alone does not say
/// how the joints got where they are).
#[derive(Serialize, Default)]
struct OverSteps {
    /// Sum over the steps and the joints of the change of the angles (deg), from the start.
    joint_travel_deg: f64,
    /// Samples in which the joints travelled toward the supervisor's target.
    travelling_samples: usize,
    /// Samples in which the supervisor moved its target.
    target_moves: usize,
    /// Samples in which the supervisor held the joints (`joints_held`).
    held_samples: usize,
    /// Configurations priced by the `electrical` objective's passes.
    configurations_priced: usize,
    /// Local steps of the basin search (`dynamic` mode, a demand held for
    /// `demand_window_s`).
    search_steps: usize,
    /// Samples in which part of the demand was left out on purpose (`price_capped`).
    price_capped_samples: usize,
}

impl OverSteps {
    /// Adds a sample whose angles went from `before` to `out.alpha_rad`.
    fn add(&mut self, before: &[f64], out: &Allocation) {
        self.joint_travel_deg += before
            .iter()
            .zip(&out.alpha_rad)
            .map(|(a, b)| (b - a).abs().to_degrees())
            .sum::<f64>();
        let status = &out.status;
        self.travelling_samples += usize::from(status.travelling);
        self.target_moves += usize::from(status.target_moved);
        self.held_samples += usize::from(status.joints_held);
        self.configurations_priced += status.configurations_priced;
        self.search_steps += status.search_steps;
        self.price_capped_samples += usize::from(status.price_capped);
    }
}

/// The comma-separated, trimmed items of an optional list.
fn names(text: Option<&str>) -> Vec<String> {
    text.map_or_else(Vec::new, |t| {
        t.split(',').map(|s| s.trim().to_string()).collect()
    })
}

/// The settings keys that have a flag of their own (one way to set each).
const OWN_FLAGS: [(&str, &str); 3] = [
    ("objective", "--objective"),
    ("dead_zone_search", "--dead-zone-search"),
    ("controlled_dofs", "--controlled-dofs"),
];

/// The allocator's default settings with `--set` overrides, each checked as the same key of
/// a scenario's `[allocator]` section would be (the error names the key).
fn settings_with(overrides: &[rauv_sim::Override]) -> Result<Settings> {
    for o in overrides {
        if let Some((_, flag)) = OWN_FLAGS.iter().find(|(key, _)| *key == o.key()) {
            bail!("--set {}: use {flag} for it", o.key());
        }
        // `rauv sim --set` takes a scenario's keys, `allocate` the `[allocator]` section's.
        if let Some(inner) = o.key().strip_prefix("allocator.") {
            bail!(
                "--set {}: `allocate` takes the keys of a scenario's [allocator] section \
                 without `allocator.` (`--set {inner}=...`)",
                o.key()
            );
        }
    }
    let text = rauv_sim::overrides::apply("", overrides)
        .map_err(|(key, reason)| anyhow::anyhow!("--set {key}: {reason}"))?;
    rauv_geometry::parse_toml(&text).map_err(|message| {
        let named = rauv_sim::overrides::name_the_key(&message);
        anyhow::anyhow!(
            "--set: {}",
            rauv_sim::scenario::with_supervisor_hint(&named, "")
        )
    })
}

/// Most samples `allocate` holds a wrench for: 1e5 s at 0.1 s, far past any settling.
const MAX_STEPS: usize = 1_000_000;
/// A stuck joint's angle and its `--alpha-deg` start count as the same below this (rad):
/// both are parsed from degrees, so equal text gives equal radians.
const STUCK_START_TOLERANCE_RAD: f64 = 1e-9;

/// Runs `rauv allocate`.
pub fn allocate(args: AllocateArgs) -> Result<()> {
    let robot = load_robot(args.robot)?;
    let mode: Mode = args
        .mode
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--mode: {e}"))?;
    let objective: Objective = args
        .objective
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--objective: {e}"))?;
    let dead_zone_search: DeadZoneSearch = args
        .dead_zone_search
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--dead-zone-search: {e}"))?;
    let steps: usize = args
        .steps
        .trim()
        .parse()
        .ok()
        .filter(|&n| (1..=MAX_STEPS).contains(&n))
        .with_context(|| {
            format!(
                "--steps: `{}` is not a whole number from 1 to {MAX_STEPS}",
                args.steps
            )
        })?;
    let wrench = Vector6::from_column_slice(&parse_numbers("wrench", &args.wrench, 6)?);
    let controlled_dofs = crate::parse_controlled_dofs(args.controlled_dofs.as_deref())?;
    let settings = Settings {
        objective,
        dead_zone_search,
        controlled_dofs,
        ..settings_with(&args.set)?
    };

    let thrusters = robot
        .mounts()
        .iter()
        .map(|m| m.name().to_string())
        .collect();
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot, run, settings)?;
    let failed = names(args.failed_thrusters.as_deref());
    let mut failed_indices = Vec::with_capacity(failed.len());
    for name in &failed {
        let i = allocator
            .robot()
            .thruster_index(name)
            .context("--failed-thrusters")?;
        if failed_indices.contains(&i) {
            bail!("--failed-thrusters: thruster `{name}` is given twice");
        }
        failed_indices.push(i);
    }
    let stuck = names(args.stuck_joint.as_deref());
    let mut stuck_joints: Vec<(usize, f64)> = Vec::with_capacity(stuck.len());
    for entry in &stuck {
        let (name, degrees) = entry
            .split_once('=')
            .and_then(|(n, d)| Some((n.trim(), d.trim().parse::<f64>().ok()?)))
            .with_context(|| {
                format!("--stuck-joint: `{entry}` is not NAME=DEGREES (e.g. alpha_B=60)")
            })?;
        let j = allocator
            .robot()
            .joint_index(name)
            .context("--stuck-joint")?;
        if stuck_joints.iter().any(|&(k, _)| k == j) {
            bail!("--stuck-joint: joint `{name}` is given twice");
        }
        stuck_joints.push((j, degrees.to_radians()));
    }
    // The start: --alpha-deg, else the reference angles; a stuck joint starts where it is
    // stuck (it cannot get anywhere else), and --alpha-deg may not say otherwise.
    let given = match args.alpha_deg.as_deref() {
        Some(text) => Some(parse_angles(allocator.robot(), Some(text))?.1),
        None => None,
    };
    let mut start = given
        .clone()
        .unwrap_or_else(|| allocator.alpha_rad().to_vec());
    for &(j, angle) in &stuck_joints {
        if let Some(given) = &given {
            if (given[j] - angle).abs() > STUCK_START_TOLERANCE_RAD {
                bail!(
                    "--stuck-joint {}={}: --alpha-deg starts that joint at {} deg; a stuck \
                     joint stays where it is",
                    allocator.robot().joints()[j].name,
                    angle.to_degrees(),
                    given[j].to_degrees()
                );
            }
        }
        start[j] = angle;
    }
    allocator.reset(&start).context("--stuck-joint")?;
    for &i in &failed_indices {
        allocator.set_thruster_health(i, Health::Failed)?;
    }
    for &(j, angle) in &stuck_joints {
        allocator
            .set_joint_stuck(j, angle)
            .context("--stuck-joint")?;
    }
    let mut over_steps = OverSteps::default();
    let mut before = allocator.alpha_rad().to_vec();
    for _ in 1..steps {
        let out = allocator.step(&wrench)?;
        over_steps.add(&before, out);
        before.copy_from_slice(&out.alpha_rad);
    }
    let out = allocator.step(&wrench)?.clone();
    over_steps.add(&before, &out);
    let report = AllocateReport {
        mode: mode.name().to_string(),
        objective: objective.name().to_string(),
        dead_zone_search: dead_zone_search.name().to_string(),
        controlled_dofs: controlled_dofs.into(),
        joints: allocator
            .robot()
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect(),
        alpha_deg: out.alpha_rad.iter().map(|a| a.to_degrees()).collect(),
        thrusters,
        forces_n: out.forces_n.clone(),
        pwm_us: out.pwm_us.iter().copied().collect(),
        wrench_desired: out.wrench_desired.iter().copied().collect(),
        wrench_achieved: out.wrench_achieved.iter().copied().collect(),
        residual: out.residual.iter().copied().collect(),
        residual_norm: out.residual_norm(),
        energy_n2: out.energy,
        // (+ 0.0: every thruster failed sums -0.0 W.)
        power_w: allocator
            .robot()
            .power_sum_w(&out.forces_n)
            .map(|p| p + 0.0),
        saturated: out.saturated.clone(),
        failed_thrusters: failed,
        stuck_joints: stuck,
        unattainable_norm: out.unattainable.norm(),
        steps,
        status: out.status,
        over_steps,
    };
    crate::print_stdout(&(serde_json::to_string(&report)? + "\n"))
}
