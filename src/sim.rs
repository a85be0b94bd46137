//! `rauv sim`: run a scenario's cases, print the comparison table, write logs and plots.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use rauv_sim::{comparison_table, run_cases, write_outputs, Scenario};

/// How often the progress line is redrawn.
const PROGRESS_PERIOD: Duration = Duration::from_millis(200);

/// Options of `rauv sim`.
#[derive(clap::Args)]
pub struct SimArgs {
    /// A shipped scenario name (`ellipse`, `station-keep`, `pool`: scenarios/NAME.toml) or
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
}

/// The scenario file of a name or path: an existing file as given, else
/// scenarios/NAME.toml beside the working directory, else beside the workspace.
pub(crate) fn scenario_path(given: &str) -> Result<PathBuf> {
    let as_given = PathBuf::from(given);
    if as_given.is_file() || given.ends_with(".toml") {
        return Ok(as_given);
    }
    let shipped_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let shipped_names = || shipped_scenarios(&shipped_dir).join(", ");
    let relative = Path::new("scenarios").join(format!("{given}.toml"));
    let shipped = shipped_dir.join(format!("{given}.toml"));
    if relative.is_file() {
        Ok(relative)
    } else if shipped.is_file() {
        Ok(shipped)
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

/// The scenario names in a scenarios directory, sorted.
fn shipped_scenarios(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|entry| {
            let path = entry.path();
            let is_toml = path.extension().is_some_and(|e| e == "toml");
            is_toml.then(|| path.file_stem()?.to_str().map(str::to_owned))?
        })
        .collect();
    names.sort();
    names
}

/// Runs `rauv sim`.
pub fn sim(args: SimArgs) -> Result<()> {
    let path = scenario_path(&args.scenario)?;
    let mut scenario = Scenario::load(&path)?;
    if let Some(name) = &args.case {
        scenario.select_case(name)?;
    }
    if let Some(duration_s) = args.duration_s {
        scenario.set_duration_s(duration_s)?;
    }
    let out = args
        .out
        .unwrap_or_else(|| Path::new("out").join(&scenario.name));
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
    let finished = AtomicBool::new(false);
    let results = std::thread::scope(|scope| {
        if std::io::stderr().is_terminal() {
            scope.spawn(|| show_progress(&scenario, &progress, &finished));
        }
        let results = run_cases(&scenario, threads, &progress);
        finished.store(true, Ordering::Relaxed);
        results
    });
    let results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    write_outputs(&out, &scenario, &results)
        .with_context(|| format!("writing the outputs to {}", out.display()))?;
    let report = format!(
        "{}outputs in {}\n",
        comparison_table(&results),
        out.display()
    );
    crate::print_stdout(&report)
}

/// Redraws one stderr line with each case's percentage until `finished`, then clears it.
fn show_progress(scenario: &Scenario, progress: &[AtomicUsize], finished: &AtomicBool) {
    let steps = scenario.steps().max(1);
    let mut stderr = std::io::stderr();
    while !finished.load(Ordering::Relaxed) {
        let line: Vec<String> = scenario
            .cases
            .iter()
            .zip(progress)
            .map(|(case, done)| {
                let percent = 100 * done.load(Ordering::Relaxed) / steps;
                format!("{} {percent:>3}%", case.name)
            })
            .collect();
        let _ = write!(stderr, "\r\x1b[2K{}: {}", scenario.name, line.join("  "));
        let _ = stderr.flush();
        // Sleep in short slices so the line is cleared soon after the runs end.
        let started = std::time::Instant::now();
        while started.elapsed() < PROGRESS_PERIOD && !finished.load(Ordering::Relaxed) {
            std::thread::sleep(PROGRESS_PERIOD / 20);
        }
    }
    let _ = write!(stderr, "\r\x1b[2K");
    let _ = stderr.flush();
}
