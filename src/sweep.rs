//! `rauv sweep`: a scenario run over the product of several keys' values, in parallel on
//! every core, with one table and CSV of the summaries.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rauv_sim::sweep::{one_at_a_time, product, run_sweep, sweep_csv, Axis, SweepRow};
use rauv_sim::OutputDir;

/// Options of `rauv sweep`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// A shipped scenario name or a scenario file.
    pub scenario: String,
    /// A swept key and its values, KEY=V1,V2,... (values in TOML; commas inside [...] belong
    /// to a value). Repeatable: every combination is run.
    #[arg(long = "set", value_name = "KEY=V1,V2,...", required = true)]
    pub set: Vec<Axis>,
    /// Instead of every combination: the defaults, then each value of each key alone (one
    /// factor at a time).
    #[arg(long)]
    pub one_at_a_time: bool,
    /// An override applied at every point before the swept keys (KEY=VALUE, as for
    /// `rauv sim --set`). Repeatable.
    #[arg(long = "base", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub base: Vec<rauv_sim::Override>,
    /// Run only the case with this name at each point.
    #[arg(long)]
    pub case: Option<String>,
    /// Replace the scenario's duration (s).
    #[arg(long, allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Output directory for sweep.csv. Default: out/sweep-NAME/.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `rauv sweep`.
pub fn sweep(args: SweepArgs) -> Result<()> {
    rauv_sim::sweep::check_distinct(&args.set).map_err(anyhow::Error::msg)?;
    let points = if args.one_at_a_time {
        one_at_a_time(&args.set)
    } else {
        product(&args.set)
    };
    // Every point is loaded (and so checked) before anything runs.
    let scenarios = points
        .into_iter()
        .map(|point| {
            let all: Vec<_> = args.base.iter().chain(&point).cloned().collect();
            let scenario = crate::sim::load_scenario(
                &args.scenario,
                &all,
                args.case.as_deref(),
                args.duration_s,
            );
            let label: Vec<String> = point.iter().map(ToString::to_string).collect();
            scenario
                .with_context(|| format!("sweep point {}", label.join(" ")))
                .map(|s| (point, s))
        })
        .collect::<Result<Vec<_>>>()?;
    let name = &scenarios[0].1.name;
    let out = args
        .out
        .unwrap_or_else(|| Path::new("out").join(format!("sweep-{name}")));
    let claim = OutputDir::claim(&out, rauv_sim::output::OutputKind::Sweep)?;
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let rows = run_sweep(&scenarios, threads);
    let csv_path = claim.staging().join("sweep.csv");
    std::fs::write(&csv_path, sweep_csv(&args.set, &rows))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    claim.commit()?;
    // The folder as the user named it (the claim holds it made absolute).
    crate::print_stdout(&format!(
        "{}sweep.csv in {}\n",
        table(&args.set, &rows, args.one_at_a_time),
        out.display()
    ))?;
    let failed = rows.iter().filter(|r| r.outcome.is_err()).count();
    if failed > 0 {
        anyhow::bail!(
            "{failed} of {} runs failed (see the error column)",
            rows.len()
        );
    }
    Ok(())
}

/// The human-readable table: the swept values (one `setting` column when each point changes
/// one key), the case, the main numbers.
fn table(axes: &[Axis], rows: &[SweepRow], one_at_a_time: bool) -> String {
    let keys: Vec<String> = if one_at_a_time {
        vec!["setting".into()]
    } else {
        axes.iter().map(|a| a.key.clone()).collect()
    };
    let mut lines: Vec<Vec<String>> = vec![keys
        .into_iter()
        .chain(
            [
                "case",
                "sum|F|^2dt (N^2 s)",
                "energy (Wh)",
                "err max (m)",
                "final alpha (deg)",
                "travel (deg)",
            ]
            .map(String::from),
        )
        .collect()];
    for row in rows {
        let mut line = if one_at_a_time {
            let setting = row
                .point
                .first()
                .map_or("defaults".into(), ToString::to_string);
            vec![setting, row.case.clone()]
        } else {
            row.labels(axes)
        };
        match &row.outcome {
            Ok(s) => line.extend([
                format!("{:.1}", s.energy_criterion_n2_s),
                format!("{:.3}", s.electrical_energy_wh),
                s.error_max_m.map_or("-".into(), |e| format!("{e:.3}")),
                s.final_alpha_deg
                    .iter()
                    .map(|a| format!("{a:.1}"))
                    .collect::<Vec<_>>()
                    .join("/"),
                format!("{:.1}", s.joint_travel_deg),
            ]),
            Err(e) => line.push(format!("failed: {e}")),
        }
        lines.push(line);
    }
    let columns = lines[0].len();
    let widths: Vec<usize> = (0..columns)
        .map(|k| {
            lines
                .iter()
                .filter_map(|l| l.get(k))
                .map(String::len)
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for line in &lines {
        let cells: Vec<String> = line
            .iter()
            .zip(&widths)
            .map(|(cell, &w)| format!("{cell:<w$}"))
            .collect();
        out += cells.join("  ").trim_end();
        out.push('\n');
    }
    out
}
