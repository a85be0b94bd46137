//! `rauv oracle`: the offline optimum of a case's demand sequence (the mission oracle), and
//! every case of the run priced against it.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rauv_allocator::Settings;
use rauv_oracle::{Oracle, OracleSettings, Schedule, Solution, Start};
use rauv_sim::{Log, Scenario, DEMAND_COLUMNS, RESIDUAL_COLUMNS};
use serde::Serialize;

/// The sample times of a case must match the scenario's `dt_s` to this (s): the CSV keeps
/// nine significant digits.
const TIME_TOLERANCE_S: f64 = 1e-6;

/// Which wrench sequence of a case the oracle serves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Demand {
    /// The controller's desired wrench (the `*_d_*` columns): the problem the online
    /// allocator was given.
    Desired,
    /// What the case's thrusts made, desired minus residual (the `*_res_*` columns): the
    /// least thrust that delivers exactly what the case delivered, so that a case which
    /// left demand unmet is not priced below the oracle.
    Achieved,
}

/// Options of `rauv oracle`.
#[derive(clap::Args)]
pub struct OracleArgs {
    /// A case CSV written by `rauv sim` (OUT_DIR/CASE.csv): its demand columns are the
    /// sequence the oracle optimises for.
    pub csv: PathBuf,
    /// The scenario (shipped name or file) whose robot and allocator weights price the
    /// schedule. Default: `run.scenario_file` of OUT_DIR/summary.json.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// The wrench sequence to serve.
    #[arg(long, value_enum, default_value_t = Demand::Desired)]
    pub demand: Demand,
    /// Where to write the schedule (CSV), not inside a run's folder. Default:
    /// OUT_DIR-oracle-CASE.csv beside OUT_DIR.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Constant-configuration starts: this many angles per joint, at the centres of as many
    /// equal cells of its range. Default 3.
    #[arg(long)]
    pub start_grid_points: Option<usize>,
    /// Threads for the starts. Default: the machine's cores.
    #[arg(long)]
    pub threads: Option<usize>,
}

/// One case of the run priced like the oracle.
#[derive(Serialize)]
struct CaseRatio {
    name: String,
    /// `sum dt ||F||^2` (N^2 s), the last value of the case's `energy_criterion_n2_s`.
    energy_criterion_n2_s: f64,
    /// The case's energy criterion over the oracle's.
    energy_ratio: f64,
    /// `sum dt (||W_F F||^2 + ||W_B r||^2)` (N^2 s) from its thrust and residual columns.
    objective_n2_s: f64,
    /// The case's objective over the oracle's.
    objective_ratio: f64,
    /// Whether its demand sequence is the one the oracle solved (the other cases of a run
    /// fly the same mission, but their closed loops ask for slightly different wrenches).
    same_demand: bool,
}

#[derive(Serialize)]
struct StartJson {
    label: String,
    initial_objective_n2_s: f64,
    objective_n2_s: f64,
    iterations: usize,
    rejected: usize,
    qp_failures: usize,
}

#[derive(Serialize)]
struct Report {
    csv: PathBuf,
    scenario_file: PathBuf,
    demand: Demand,
    samples: usize,
    energy_criterion_n2_s: f64,
    objective_n2_s: f64,
    joint_travel_deg: f64,
    best_start: String,
    wall_time_s: f64,
    schedule_csv: PathBuf,
    starts: Vec<StartJson>,
    cases: Vec<CaseRatio>,
}

/// A case CSV read back: its log and the file it came from.
struct CaseLog {
    path: PathBuf,
    log: Log,
}

impl CaseLog {
    fn read(path: &Path) -> Result<Self> {
        Ok(Self {
            path: path.to_path_buf(),
            log: Log::read_csv(path)?,
        })
    }

    fn column(&self, name: &str) -> Result<&[f64]> {
        self.log.column(name).with_context(|| {
            format!(
                "{}: no column `{name}` (is it a case CSV of `rauv sim` for this robot?)",
                self.path.display()
            )
        })
    }

    /// The named columns, row by row.
    fn rows<const N: usize>(&self, names: [&str; N]) -> Result<Vec<[f64; N]>> {
        let columns = names
            .iter()
            .map(|n| self.column(n))
            .collect::<Result<Vec<_>>>()?;
        Ok((0..self.log.len())
            .map(|k| std::array::from_fn(|c| columns[c][k]))
            .collect())
    }

    /// Columns `prefix{i}suffix` for i = 1..=count, row by row, flattened.
    fn interleaved(&self, names: &[String]) -> Result<Vec<f64>> {
        let columns = names
            .iter()
            .map(|name| self.column(name))
            .collect::<Result<Vec<_>>>()?;
        Ok((0..self.log.len())
            .flat_map(|k| columns.iter().map(move |c| c[k]))
            .collect())
    }

    /// The demand sequence of this kind, checked finite and sampled every `dt_s`.
    fn demands(&self, dt_s: f64, kind: Demand) -> Result<Vec<[f64; 6]>> {
        if self.log.is_empty() {
            bail!("{}: no samples", self.path.display());
        }
        let time = self.column("t_s")?;
        for (k, &t) in time.iter().enumerate() {
            let expected = time[0] + k as f64 * dt_s;
            if !t.is_finite() || (t - expected).abs() > TIME_TOLERANCE_S {
                bail!(
                    "{}: column `t_s`, line {}: {t} s where the scenario's dt_s = {dt_s} s \
                     gives {expected} s",
                    self.path.display(),
                    k + 2
                );
            }
        }
        let mut demands = self.rows(DEMAND_COLUMNS)?;
        if kind == Demand::Achieved {
            for (w, r) in demands.iter_mut().zip(self.rows(RESIDUAL_COLUMNS)?) {
                w.iter_mut().zip(r).for_each(|(w, r)| *w -= r);
            }
        }
        for (k, w) in demands.iter().enumerate() {
            if let Some(c) = w.iter().position(|v| !v.is_finite()) {
                let column = match kind {
                    Demand::Desired => DEMAND_COLUMNS[c].to_string(),
                    Demand::Achieved => format!("{} - {}", DEMAND_COLUMNS[c], RESIDUAL_COLUMNS[c]),
                };
                bail!(
                    "{}: column `{column}`, line {}: {} is not finite",
                    self.path.display(),
                    k + 2,
                    w[c]
                );
            }
        }
        Ok(demands)
    }
}

/// `W_F^2 ||F||^2 + ||W_B r||^2` of one sample (N^2).
fn sample_objective(settings: &Settings, forces: &[f64], residual: &[f64]) -> f64 {
    let thrust: f64 = forces.iter().map(|f| f * f).sum();
    let unmet: f64 = residual
        .iter()
        .zip(&settings.wrench_weights)
        .map(|(r, w)| (w * r).powi(2))
        .sum();
    settings.thrust_weight.powi(2) * thrust + unmet
}

/// The scenario file: `--scenario`, else `run.scenario_file` of the run's summary.json.
fn scenario_file(given: Option<&str>, dir: &Path) -> Result<PathBuf> {
    if let Some(given) = given {
        return crate::sim::scenario_path(given);
    }
    let summary = dir.join("summary.json");
    let missing = || {
        format!(
            "no scenario: give --scenario FILE ({} has no `run.scenario_file`)",
            summary.display()
        )
    };
    let text = std::fs::read_to_string(&summary).with_context(|| {
        format!(
            "no scenario: give --scenario FILE (no readable {} beside the CSV: `rauv sim` \
             writes a case CSV into its run's folder with one)",
            summary.display()
        )
    })?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", summary.display()))?;
    let name = json["run"]["scenario_file"]
        .as_str()
        .with_context(missing)?;
    crate::sim::scenario_path(name)
        .with_context(|| format!("{}: `run.scenario_file`", summary.display()))
}

/// The case CSVs of the run: those summary.json lists, else only the one given.
fn case_paths(csv: &Path, dir: &Path) -> Result<Vec<PathBuf>> {
    let summary = dir.join("summary.json");
    let Ok(text) = std::fs::read_to_string(&summary) else {
        return Ok(vec![csv.to_path_buf()]);
    };
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", summary.display()))?;
    let cases = json["cases"]
        .as_array()
        .with_context(|| format!("{}: no `cases` list", summary.display()))?;
    cases
        .iter()
        .map(|c| {
            let name = c["name"]
                .as_str()
                .with_context(|| format!("{}: a case without a `name`", summary.display()))?;
            Ok(dir.join(format!("{name}.csv")))
        })
        .collect()
}

/// The thrust columns of a case log, named as `rauv sim` names them.
fn thrust_columns(robot: &rauv_geometry::Robot) -> Vec<String> {
    rauv_sim::thruster_labels(robot)
        .iter()
        .map(|t| format!("thrust_{t}_n"))
        .collect()
}

/// Prices one case of the run against the oracle's solution for demands of this kind.
fn case_ratio(
    path: &Path,
    scenario: &Scenario,
    (demands, kind): (&[[f64; 6]], Demand),
    best: &Schedule,
) -> Result<CaseRatio> {
    let case = CaseLog::read(path)?;
    let n = scenario.robot.thruster_count();
    let settings = &scenario.allocator;
    let forces = case.interleaved(&thrust_columns(&scenario.robot))?;
    // Against what it achieved, a case leaves nothing unmet.
    let residual = match kind {
        Demand::Desired => case.rows(RESIDUAL_COLUMNS)?,
        Demand::Achieved => vec![[0.0; 6]; case.log.len()],
    };
    let objective: f64 = residual
        .iter()
        .enumerate()
        .map(|(k, r)| sample_objective(settings, &forces[k * n..(k + 1) * n], r))
        .sum::<f64>()
        * scenario.timing.dt_s;
    // The simulator's `energy_criterion_n2_s` at the last sample, summed from the thrusts
    // so that a shortened CSV is priced over the rows it has.
    let energy = forces.iter().map(|f| f * f).sum::<f64>() * scenario.timing.dt_s;
    let name = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    Ok(CaseRatio {
        name,
        energy_criterion_n2_s: energy,
        energy_ratio: energy / best.energy_criterion_n2_s,
        objective_n2_s: objective,
        objective_ratio: objective / best.objective_n2_s,
        same_demand: case.demands(scenario.timing.dt_s, kind)? == demands,
    })
}

/// The schedule as CSV: time, demand, angles, thrusts, residual and the running totals.
fn schedule_log(
    time: &[f64],
    demands: &[[f64; 6]],
    schedule: &Schedule,
    scenario: &Scenario,
) -> Log {
    let robot = &scenario.robot;
    let mut names: Vec<String> = ["t_s"]
        .iter()
        .chain(&DEMAND_COLUMNS)
        .map(|s| s.to_string())
        .collect();
    names.extend((1..=robot.joint_count()).map(|j| format!("alpha_{j}_deg")));
    names.extend(thrust_columns(robot));
    names.extend(RESIDUAL_COLUMNS.map(String::from));
    names.extend(["energy_criterion_n2_s", "objective_n2_s"].map(String::from));
    let mut log = Log::with_capacity(names, demands.len());
    let (mut energy, mut objective) = (0.0, 0.0);
    let dt = scenario.timing.dt_s;
    let mut row = Vec::new();
    for (k, w) in demands.iter().enumerate() {
        let (forces, residual) = (schedule.forces(k), schedule.residual(k));
        energy += dt * forces.iter().map(|f| f * f).sum::<f64>();
        objective += dt * sample_objective(&scenario.allocator, forces, residual);
        row.clear();
        row.push(time[k]);
        row.extend_from_slice(w);
        row.extend(schedule.alpha(k).iter().map(|a| a.to_degrees()));
        row.extend_from_slice(forces);
        row.extend_from_slice(residual);
        row.extend([energy, objective]);
        log.push_row(&row);
    }
    log
}

/// Joint travel of a schedule (deg): the sum over samples and joints of the angle change.
fn travel_deg(schedule: &Schedule) -> f64 {
    (1..schedule.samples())
        .map(|k| {
            let (a, b) = (schedule.alpha(k - 1), schedule.alpha(k));
            a.iter().zip(b).map(|(x, y)| (y - x).abs()).sum::<f64>()
        })
        .sum::<f64>()
        .to_degrees()
}

/// Where the schedule goes, checked before the minutes of solving: never the input CSV, and
/// never inside a `rauv sim` output folder, which the next run into it replaces whole. The
/// default is beside the run's folder: `OUT_DIR-oracle-CASE.csv`.
fn schedule_path(
    csv: &Path,
    given: Option<&Path>,
    run_dir: &Path,
    case_name: &str,
) -> Result<PathBuf> {
    let out = match given {
        Some(path) => path.to_path_buf(),
        None => {
            let run = run_dir
                .canonicalize()
                .with_context(|| format!("{}", run_dir.display()))?;
            let name = run
                .file_name()
                .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
            run.with_file_name(format!("{name}-oracle-{case_name}.csv"))
        }
    };
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same(&out, csv) {
        bail!("--out {}: that is the case CSV being read", out.display());
    }
    let folder = out.parent().filter(|p| !p.as_os_str().is_empty());
    let in_run = folder
        .unwrap_or(Path::new("."))
        .join(rauv_sim::output::MARKER_FILE)
        .is_file();
    if in_run {
        bail!(
            "--out {}: inside an output folder of rauv, which the next run into it replaces \
             whole; write the schedule elsewhere",
            out.display()
        );
    }
    Ok(out)
}

/// Runs `rauv oracle`.
pub fn oracle(args: OracleArgs) -> Result<()> {
    let dir = args.csv.parent().map(Path::to_path_buf).unwrap_or_default();
    let scenario_path = scenario_file(args.scenario.as_deref(), &dir)?;
    let scenario = Scenario::load(&scenario_path)?;
    // The oracle's problem has every thruster and joint healthy for the whole horizon: with
    // faults its schedule would use a failed thruster or move a stuck joint, and its value
    // would not bound the cases.
    if let Some(first) = scenario.faults.first() {
        bail!(
            "{}: the scenario has {} [[faults]] (the first at {} s); the oracle does not \
             model faults, so its optimum would use what has failed",
            scenario_path.display(),
            scenario.faults.len(),
            first.time_s
        );
    }
    let case = CaseLog::read(&args.csv)?;
    let dt = scenario.timing.dt_s;
    let demands = case.demands(dt, args.demand)?;
    let robot = &scenario.robot;
    let online: Vec<f64> = case
        .interleaved(
            &(1..=robot.joint_count())
                .map(|j| format!("alpha_cmd_{j}_deg"))
                .collect::<Vec<_>>(),
        )?
        .iter()
        .map(|a| a.to_radians())
        .collect();
    let defaults = OracleSettings::default();
    let settings = OracleSettings {
        start_grid_points: args.start_grid_points.unwrap_or(defaults.start_grid_points),
        threads: args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from)),
        ..defaults
    };
    let oracle = Oracle::new(
        robot.clone(),
        &scenario.allocator,
        scenario.timing.dt_s,
        settings,
    )?;
    let case_name = args
        .csv
        .file_stem()
        .map_or_else(|| "case".into(), |s| s.to_string_lossy().into_owned());
    let out = schedule_path(&args.csv, args.out.as_deref(), &dir, &case_name)?;
    let started = Instant::now();
    let solution = oracle.solve(
        &demands,
        &[Start {
            label: format!("online ({case_name})"),
            alpha_rad: online,
        }],
    )?;
    let wall_time_s = started.elapsed().as_secs_f64();
    let Solution {
        best,
        best_start,
        starts,
    } = solution;

    schedule_log(case.column("t_s")?, &demands, &best, &scenario)
        .write_csv(&out)
        .context("writing the schedule")?;
    let cases = case_paths(&args.csv, &dir)?
        .iter()
        .map(|p| case_ratio(p, &scenario, (&demands, args.demand), &best))
        .collect::<Result<Vec<_>>>()?;
    let report = Report {
        csv: args.csv.clone(),
        scenario_file: scenario_path,
        demand: args.demand,
        samples: demands.len(),
        energy_criterion_n2_s: best.energy_criterion_n2_s,
        objective_n2_s: best.objective_n2_s,
        joint_travel_deg: travel_deg(&best),
        best_start: starts[best_start].label.clone(),
        wall_time_s,
        schedule_csv: out,
        starts: starts
            .into_iter()
            .map(|s| StartJson {
                label: s.label,
                initial_objective_n2_s: s.initial_objective_n2_s,
                objective_n2_s: s.objective_n2_s,
                iterations: s.iterations,
                rejected: s.rejected,
                qp_failures: s.qp_failures,
            })
            .collect(),
        cases,
    };
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        table(&report)
    };
    crate::print_stdout(&text)
}

/// The human-readable report.
fn table(r: &Report) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "oracle for the {} demand of {} ({} samples, {}): sum|F|^2dt {:.1} N^2 s, objective {:.1} N^2 s, \
         joint travel {:.1} deg, best start {}, {:.1} s",
        match r.demand {
            Demand::Desired => "desired",
            Demand::Achieved => "achieved",
        },
        r.csv.display(),
        r.samples,
        r.scenario_file.display(),
        r.energy_criterion_n2_s,
        r.objective_n2_s,
        r.joint_travel_deg,
        r.best_start,
        r.wall_time_s
    );
    let width = r
        .starts
        .iter()
        .map(|s| s.label.len())
        .max()
        .unwrap_or(5)
        .max(5);
    let _ = writeln!(
        out,
        "{:<width$}  {:>12}  {:>12}  {:>5}  {:>8}",
        "start", "initial", "final", "iter", "rejected"
    );
    for s in &r.starts {
        let _ = writeln!(
            out,
            "{:<width$}  {:>12.1}  {:>12.1}  {:>5}  {:>8}",
            s.label, s.initial_objective_n2_s, s.objective_n2_s, s.iterations, s.rejected
        );
    }
    let width = r
        .cases
        .iter()
        .map(|c| c.name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let _ = writeln!(
        out,
        "{:<width$}  {:>12}  {:>7}  {:>12}  {:>9}  {:>11}",
        "case", "sum|F|^2dt", "ratio", "objective", "ratio", "same demand"
    );
    for c in &r.cases {
        let _ = writeln!(
            out,
            "{:<width$}  {:>12.1}  {:>7.3}  {:>12.1}  {:>9.3}  {:>11}",
            c.name,
            c.energy_criterion_n2_s,
            c.energy_ratio,
            c.objective_n2_s,
            c.objective_ratio,
            if c.same_demand { "yes" } else { "no" }
        );
    }
    let _ = writeln!(out, "schedule in {}", r.schedule_csv.display());
    out
}
