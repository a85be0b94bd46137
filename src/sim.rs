//! `rauv sim`: run a scenario's cases, print the comparison table, write logs and plots.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, AtomicUsize, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use rauv_report::{comparison_table, write_outputs};
use rauv_sim::{run_cases, split_failures, OutputDir, Scenario};

/// How often the progress line is redrawn.
const PROGRESS_PERIOD: Duration = Duration::from_millis(200);

/// Options of `rauv sim`.
#[derive(clap::Args)]
pub struct SimArgs {
    /// A shipped scenario name (`ellipse`, `station-keep`, `pool`, `faults`: scenarios/NAME.toml) or
    /// a scenario file.
    pub scenario: String,
    /// Output directory. Default: out/NAME/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only the case with this name.
    #[arg(long)]
    pub case: Option<String>,
    /// Replace the scenario's duration (s), e.g. for a quick check.
    #[arg(long, allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Override a scenario key, KEY=VALUE with VALUE in TOML (e.g.
    /// `allocator.wrench_weights=[1000,1000,1000,1000,1000,1000]`, `cases[0].alpha_deg=[60,60]`);
    /// repeatable, applied in order, recorded in summary.json.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<rauv_sim::Override>,
}

/// The scenario file of a name or path: an existing file as given, else the shipped
/// scenario of that name (see [`crate::shipped`] for where it is looked up).
pub(crate) fn scenario_path(given: &str) -> Result<PathBuf> {
    let as_given = PathBuf::from(given);
    // A path (it has a folder in it, or a .toml ending) is taken as one, never as a name.
    if as_given.is_file() || given.ends_with(".toml") || given.contains('/') {
        return Ok(as_given);
    }
    let shipped_names = || crate::shipped::scenario_names().join(", ");
    if let Some(path) = crate::shipped::find(&format!("{given}.toml"))? {
        Ok(path)
    } else if as_given.is_dir() {
        anyhow::bail!(
            "`{given}` is a directory, not a scenario file (shipped: {})",
            shipped_names()
        )
    } else {
        anyhow::bail!(
            "no scenario `{given}`: not a file, and no scenarios/{given}.toml (shipped: {})",
            shipped_names()
        )
    }
}

/// Loads the scenario of `rauv sim` or `rauv sweep` with its options applied.
pub fn load_scenario(
    given: &str,
    overrides: &[rauv_sim::Override],
    case: Option<&str>,
    duration_s: Option<f64>,
) -> Result<Scenario> {
    let path = scenario_path(given)?;
    let mut scenario = Scenario::load_with_overrides(&path, overrides)?;
    if let Some(name) = case {
        scenario.select_case(name)?;
    }
    if let Some(duration_s) = duration_s {
        scenario
            .set_duration_s(duration_s)
            .context("--duration-s")?;
    }
    Ok(scenario)
}

/// Runs `rauv sim`.
pub fn sim(args: SimArgs) -> Result<()> {
    let scenario = load_scenario(
        &args.scenario,
        &args.set,
        args.case.as_deref(),
        args.duration_s,
    )?;
    let out = args
        .out
        .unwrap_or_else(|| Path::new("out").join(&scenario.name));
    // Before simulating: a folder that cannot be written or is in use is found now.
    let claim = OutputDir::claim(&out, rauv_sim::output::OutputKind::Sim)?;
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
    let stage = Stage::new();
    let outcome = std::thread::scope(|scope| {
        if std::io::stderr().is_terminal() {
            scope.spawn(|| show_progress(&scenario, &progress, &stage));
        }
        let results = run_cases(&scenario, threads, &progress);
        stage.set(Stage::WRITING);
        let (finished, failed) = split_failures(&scenario, results);
        let written = write_outputs(claim.staging(), &scenario, &finished, &failed)
            .and_then(|_| claim.commit());
        stage.set(Stage::DONE);
        written.map(|_| (finished, failed))
    });
    let (finished, failed) =
        outcome.with_context(|| format!("writing the outputs to {}", out.display()))?;
    // The folder as the user named it (the claim holds it made absolute).
    let report = format!(
        "{}outputs in {}\n",
        comparison_table(&finished),
        out.display()
    );
    crate::print_stdout(&report)?;
    if !failed.is_empty() {
        let names: Vec<String> = failed.iter().map(|f| f.error.clone()).collect();
        let written = if finished.is_empty() {
            "no case finished; summary.json records the failures"
        } else {
            "the others' outputs are written"
        };
        anyhow::bail!(
            "{} of {} cases failed ({written}): {}",
            failed.len(),
            scenario.cases.len(),
            names.join("; ")
        );
    }
    Ok(())
}

/// What the run is doing, for the progress line.
struct Stage(AtomicU8);

impl Stage {
    const SIMULATING: u8 = 0;
    const WRITING: u8 = 1;
    const DONE: u8 = 2;

    fn new() -> Self {
        Self(AtomicU8::new(Self::SIMULATING))
    }

    fn set(&self, stage: u8) {
        self.0.store(stage, Ordering::Relaxed);
    }

    fn get(&self) -> u8 {
        self.0.load(Ordering::Relaxed)
    }
}

/// Redraws one stderr line with what the run is doing (each case's percentage, then the
/// writing of the outputs) until it is done, then clears it.
fn show_progress(scenario: &Scenario, progress: &[AtomicUsize], stage: &Stage) {
    let steps = scenario.steps().max(1);
    let mut stderr = std::io::stderr();
    while stage.get() != Stage::DONE {
        let line = if stage.get() == Stage::WRITING {
            "writing CSV, summary.json and figures".to_string()
        } else {
            // One short line whatever the number of cases: it must fit a terminal's width,
            // or every redraw wraps.
            let percent = |done: &AtomicUsize| 100 * done.load(Ordering::Relaxed) / steps;
            let slowest = progress.iter().map(percent).min().unwrap_or(0);
            let finished = progress.iter().filter(|d| percent(d) >= 100).count();
            format!(
                "simulating {} cases: {finished} done, the slowest at {slowest}%",
                scenario.cases.len()
            )
        };
        let _ = write!(stderr, "\r\x1b[2K{}: {line}", scenario.name);
        let _ = stderr.flush();
        // Sleep in short slices so the line is cleared soon after the run ends.
        let started = std::time::Instant::now();
        let current = stage.get();
        while started.elapsed() < PROGRESS_PERIOD && stage.get() == current {
            std::thread::sleep(PROGRESS_PERIOD / 20);
        }
    }
    let _ = write!(stderr, "\r\x1b[2K");
    let _ = stderr.flush();
}
