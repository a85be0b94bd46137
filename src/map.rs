//! `rauv map`: the configuration space of a jointed robot (the paper's Figure 13, made
//! quantitative). Over a grid of joint angles: the largest force and torque along each body
//! axis alone, the effort of unit demands, and the priority regions; map.json and SVG
//! figures in the output directory, a summary on stdout. See docs/map.md.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use rauv_sim::config_map::{
    self, Best, ConfigMap, Grid, MapSummary, AXIS_NAMES, DEFAULT_REGION_FACTOR, MAX_GRID_POINTS,
};
use serde::Serialize;

use crate::load_robot;

/// Arguments of `rauv map`. Numbers are parsed here, not by clap, so that every bad value
/// gives a one-line error naming its flag.
#[derive(Args)]
pub struct MapArgs {
    /// Robot file (TOML). Default: the shipped karst robot.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Grid step of every joint (deg), > 0. Default 1 for robots with up to two joints,
    /// else the smallest whole number of degrees that keeps the grid within its limit
    /// (100000 points).
    #[arg(long, allow_hyphen_values = true)]
    step_deg: Option<String>,
    /// A class's region holds the points whose class effort is at most this factor times
    /// the class's best (>= 1). Default 1.25.
    #[arg(long, allow_hyphen_values = true)]
    region_factor: Option<String>,
    /// The degrees of freedom mapped, comma-separated names from surge, sway, heave, roll,
    /// pitch, yaw (e.g. surge,sway,yaw for a surface vessel, whose thrusters below the hull
    /// make no pure force otherwise). Default: all six.
    #[arg(long, allow_hyphen_values = true)]
    controlled_dofs: Option<String>,
    /// Output directory (replaced as a whole; an existing one must hold only a map's
    /// files). Default: out/map/.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// `--json`'s output: the map's summary, the run time and where the files are.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    summary: &'a MapSummary,
    elapsed_s: f64,
    out: String,
}

/// Parses option `name`'s text as a number (any float; the library checks its range).
fn number(name: &str, text: &str) -> Result<f64> {
    text.trim()
        .parse::<f64>()
        .ok()
        .with_context(|| format!("--{name}: `{text}` is not a number"))
}

/// Runs `rauv map`.
pub fn map(args: MapArgs) -> Result<()> {
    let robot = load_robot(args.robot)?;
    let step_deg = match args.step_deg.as_deref() {
        Some(text) => number("step-deg", text)?,
        None => Grid::default_step_deg(&robot, MAX_GRID_POINTS),
    };
    let factor = match args.region_factor.as_deref() {
        Some(text) => number("region-factor", text)?,
        None => DEFAULT_REGION_FACTOR,
    };
    let controlled = crate::parse_controlled_dofs(args.controlled_dofs.as_deref())?;
    // Every check before the computation, which takes seconds.
    let grid = Grid::new(&robot, step_deg, MAX_GRID_POINTS).context("--step-deg")?;
    config_map::check_region_factor(factor).context("--region-factor")?;
    let out = args.out.unwrap_or_else(|| Path::new("out").join("map"));
    let claim =
        rauv_sim::OutputDir::claim(&out, rauv_sim::output::OutputKind::Map).context("--out")?;
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let started = Instant::now();
    let map = config_map::compute(&robot, grid, factor, controlled, threads)?;
    let elapsed_s = started.elapsed().as_secs_f64();
    rauv_report::write_map(claim, &map)
        .with_context(|| format!("writing the map to {}", out.display()))?;
    let summary = map.summary();
    let text = if args.json {
        let report = Report {
            summary: &summary,
            elapsed_s,
            out: out.display().to_string(),
        };
        serde_json::to_string(&report)? + "\n"
    } else {
        table(&map, &summary, elapsed_s, &out)
    };
    crate::print_stdout(&text)
}

/// Joint angles as `a/b/...` (deg), `-` for a robot without joints.
fn angles(alpha_deg: &[f64]) -> String {
    if alpha_deg.is_empty() {
        return "-".into();
    }
    let parts: Vec<String> = alpha_deg.iter().map(|a| format!("{a}")).collect();
    parts.join("/")
}

fn cell(best: Option<&Best>, width: usize) -> (String, String) {
    match best {
        Some(b) => (format!("{:>width$.4}", b.value), angles(&b.alpha_deg)),
        None => (format!("{:>width$}", "unattainable"), "-".into()),
    }
}

/// The human-readable summary.
fn table(map: &ConfigMap, s: &MapSummary, elapsed_s: f64, out: &Path) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    let joints: Vec<String> = s
        .joints
        .iter()
        .map(|j| format!("{} {}..{} deg", j.name, j.range_deg[0], j.range_deg[1]))
        .collect();
    let grid = if joints.is_empty() {
        "no joints".to_string()
    } else {
        format!("{}, step {} deg", joints.join(" x "), s.step_deg)
    };
    let _ = writeln!(
        t,
        "{}: {} grid points ({grid}) computed in {elapsed_s:.2} s; thrust {:.2} .. {:.2} N per \
         thruster",
        s.robot, s.grid_points, s.thrust_range_n[0], s.thrust_range_n[1]
    );
    let _ = writeln!(
        t,
        "{:<11} {:>12}  {:<12} {:>13}  {:<12}",
        "axis", "largest", "at (deg)", "unit effort", "at (deg)"
    );
    let _ = writeln!(
        t,
        "{:<11} {:>12}  {:<12} {:>13}  {:<12}",
        "", "(N, N m)", "", "(N^2)", ""
    );
    let b = &s.best;
    let per_axis = [
        (&b.max_force_n, &b.effort_unit_force_n2),
        (&b.max_torque_n_m, &b.effort_unit_torque_n2),
    ];
    for (kind, (max, effort)) in per_axis.iter().enumerate() {
        for (s, (max, effort)) in max.as_array().iter().zip(effort.as_array()).enumerate() {
            let (mv, ma) = cell(max.as_ref(), 12);
            let (ev, ea) = cell(effort.as_ref(), 13);
            let name = AXIS_NAMES[6 * kind + s];
            let _ = writeln!(t, "{name:<11} {mv}  {ma:<12} {ev}  {ea:<12}");
        }
    }
    let _ = writeln!(
        t,
        "{:<11} {:>12}  {:<12} {:>13}  {:>13}",
        "class", "best score", "at (deg)", "score <=", "relatively"
    );
    let _ = writeln!(
        t,
        "{:<11} {:>12}  {:<12} {:>13}  {:>13}",
        "",
        "",
        "",
        format!("{} (points)", map.regions.factor),
        "best (points)"
    );
    let classes = [&s.classes.surge, &s.classes.sway_heave, &s.classes.rotation];
    for (class, demand) in classes.iter().zip(config_map::DemandClass::ALL) {
        let (value, at) = match (class.best_score, &class.best_alpha_deg) {
            (Some(v), Some(a)) => (format!("{v:>12.4}"), angles(a)),
            _ => (format!("{:>12}", "unattainable"), "-".into()),
        };
        let _ = writeln!(
            t,
            "{:<11} {value}  {at:<12} {:>13}  {:>13}",
            demand.name(),
            class.points_within_factor,
            class.points_relatively_best
        );
    }
    let _ = writeln!(t, "outputs in {}", out.display());
    t
}
