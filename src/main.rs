//! `rauv`: the command-line front end over the geometry, allocator and simulator crates.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use rauv_geometry::Robot;
use serde::Serialize;

mod allocate;
mod bench;
mod map;
mod oracle;
mod shipped;
mod sim;
mod sweep;

/// The shipped reference robot, relative to the scenarios folder.
const DEFAULT_ROBOT: &str = "robots/karst.toml";

#[derive(Parser)]
#[command(
    name = "rauv",
    version,
    about = "Energy-efficient configuration and control allocation for a reconfigurable underwater robot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the configuration matrix A(alpha) and the thruster poses as JSON.
    Matrix {
        /// Robot file (TOML). Default: the shipped karst robot.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// Joint angles in degrees, comma separated (e.g. 60,80). Required when the robot has
        /// joints; omit it (or give "") for a robot without joints.
        #[arg(long, allow_hyphen_values = true)]
        alpha_deg: Option<String>,
    },
    /// Run a scenario's cases (closed loop), print the comparison, write CSV, JSON and SVG.
    Sim(sim::SimArgs),
    /// Run a scenario over every combination of several keys' values (in parallel) and
    /// write one table of the summaries (sweep.csv).
    Sweep(sweep::SweepArgs),
    /// Hold a desired wrench for N samples and print the allocation (angles, thrusts, PWM,
    /// achieved wrench, residual, energy, saturation) as JSON.
    Allocate(allocate::AllocateArgs),
    /// Time one allocation step per method over random wrench sequences.
    Bench(bench::BenchArgs),
    /// Map the configuration space over a grid of joint angles: largest force and torque per
    /// axis, unit-demand effort, priority regions; writes map.json and SVG heat maps.
    Map(map::MapArgs),
    /// The mission oracle: the energy-optimal joint trajectory and thrusts for a case's
    /// demand sequence over the whole horizon; writes the schedule (CSV) and prints every
    /// case's ratio to it.
    Oracle(oracle::OracleArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Matrix { robot, alpha_deg } => matrix(robot, alpha_deg.as_deref()),
        Command::Sim(args) => sim::sim(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Allocate(args) => allocate::allocate(args),
        Command::Bench(args) => bench::bench(args),
        Command::Map(args) => map::map(args),
        Command::Oracle(args) => oracle::oracle(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Writes a command's output to stdout. A closed pipe (`rauv matrix ... | head -c 10`) is
/// not an error of the command; any other failure (a full disk behind `> /dev/full`) is,
/// with the reason.
pub(crate) fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("writing to standard output"))
        }
        _ => Ok(()),
    }
}

/// Finds the robot file: the one given, or the shipped karst robot.
fn robot_path(given: Option<PathBuf>) -> Result<PathBuf> {
    match given {
        Some(path) => Ok(path),
        None => crate::shipped::find(DEFAULT_ROBOT)?.context("the shipped robot is embedded"),
    }
}

fn load_robot(given: Option<PathBuf>) -> Result<Robot> {
    Ok(Robot::from_file(robot_path(given)?)?)
}

/// Parses `--controlled-dofs`: comma-separated degree-of-freedom names; all six when the
/// option is not given.
fn parse_controlled_dofs(text: Option<&str>) -> Result<rauv_allocator::ControlledDofs> {
    let Some(text) = text else {
        return Ok(rauv_allocator::ControlledDofs::ALL);
    };
    if text.trim().is_empty() {
        bail!("--controlled-dofs: the list is empty (e.g. surge,sway,yaw)");
    }
    let dofs = text
        .split(',')
        .map(|name| name.trim().parse::<rauv_allocator::Dof>())
        .collect::<Result<Vec<_>, String>>()
        .map_err(|e| anyhow::anyhow!("--controlled-dofs: {e}"))?;
    rauv_allocator::ControlledDofs::new(&dofs).context("--controlled-dofs")
}

/// Parses `count` comma-separated finite numbers given for option `name`.
fn parse_numbers(name: &str, text: &str, count: usize) -> Result<Vec<f64>> {
    // An empty text is an empty list (a robot without joints), not one empty number.
    let values: Vec<f64> = text
        .split(',')
        .filter(|_| !text.trim().is_empty())
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .with_context(|| format!("--{name}: `{s}` is not a finite number"))
        })
        .collect::<Result<_>>()?;
    if values.len() != count {
        bail!(
            "--{name}: expected {count} comma-separated numbers, got {}",
            values.len()
        );
    }
    Ok(values)
}

/// Joint angles given in degrees, checked against the robot's joint limits: (deg, rad).
/// `None` is allowed only for a robot without joints.
fn parse_angles(robot: &Robot, text: Option<&str>) -> Result<(Vec<f64>, Vec<f64>)> {
    let Some(text) = text.or((robot.joint_count() == 0).then_some("")) else {
        let names: Vec<&str> = robot.joints().iter().map(|j| j.name.as_str()).collect();
        bail!(
            "--alpha-deg is required: robot `{}` has {} joints ({})",
            robot.name(),
            names.len(),
            names.join(", ")
        );
    };
    let degrees = parse_numbers("alpha-deg", text, robot.joint_count())?;
    let alpha: Vec<f64> = degrees.iter().map(|d| d.to_radians()).collect();
    robot.check_angles(&alpha).context("--alpha-deg")?;
    Ok((degrees, alpha))
}

#[derive(Serialize)]
struct MatrixReport {
    alpha_deg: Vec<f64>,
    /// What each row of `a` is: force (N) and torque (N m) per newton of thrust.
    rows: [&'static str; 6],
    /// The thruster of each column of `a` (and of `positions_m`, `directions`).
    thrusters: Vec<String>,
    a: Vec<Vec<f64>>,
    positions_m: Vec<[f64; 3]>,
    directions: Vec<[f64; 3]>,
}

fn matrix(robot: Option<PathBuf>, alpha_deg: Option<&str>) -> Result<()> {
    let robot = load_robot(robot)?;
    let (degrees, alpha) = parse_angles(&robot, alpha_deg)?;
    let a = robot.configuration_matrix(&alpha);
    let poses: Vec<_> = (0..robot.thruster_count())
        .map(|i| robot.pose(i, &alpha))
        .collect();
    let report = MatrixReport {
        alpha_deg: degrees,
        rows: ["fx_n", "fy_n", "fz_n", "tx_n_m", "ty_n_m", "tz_n_m"],
        thrusters: robot
            .mounts()
            .iter()
            .map(|m| m.name().to_string())
            .collect(),
        a: a.row_iter()
            .map(|row| row.iter().copied().collect())
            .collect(),
        positions_m: poses.iter().map(|p| p.position_m.into()).collect(),
        directions: poses.iter().map(|p| p.direction.into()).collect(),
    };
    print_stdout(&(serde_json::to_string(&report)? + "\n"))
}
