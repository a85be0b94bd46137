//! Sensitivity sweeps: a scenario run over the product of several keys' values, every run's
//! cases in parallel, one table of their summaries.

use crate::error::SimError;
use crate::overrides::Override;
use crate::run::{run_case, CaseResult};
use crate::scenario::Scenario;
use crate::summary::CaseSummary;

/// One swept key and its values, from `KEY=V1,V2,...` (commas inside `[...]`, `{...}` or
/// quotes belong to a value: `allocator.wrench_weights=[10,10,10,10,10,10],[30,30,30,30,30,30]`).
#[derive(Clone, Debug)]
pub struct Axis {
    /// The dotted key.
    pub key: String,
    /// One override per value.
    pub values: Vec<Override>,
}

impl std::str::FromStr for Axis {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let (key, values) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}`: expected KEY=V1,V2,..."))?;
        let values = split_top_level(values);
        if values.iter().any(String::is_empty) {
            return Err(format!(
                "`{text}`: an empty value (two commas, or one at an end)"
            ));
        }
        let values = values
            .into_iter()
            .map(|v| format!("{key}={v}").parse::<Override>())
            .collect::<Result<Vec<_>, _>>()?;
        if values.is_empty() {
            return Err(format!("`{text}`: no values"));
        }
        Ok(Self {
            key: key.trim().to_string(),
            values,
        })
    }
}

/// Splits at the commas that are not inside brackets, braces or quotes.
fn split_top_level(text: &str) -> Vec<String> {
    let (mut parts, mut current, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None);
    for c in text.chars() {
        match (quote, c) {
            (Some(q), _) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                parts.push(std::mem::take(&mut current).trim().to_string());
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    parts.push(current.trim().to_string());
    parts
}

/// `Err` naming a key swept twice: the later axis would override the earlier at every
/// point, and the rows would be labelled with values that never ran.
pub fn check_distinct(axes: &[Axis]) -> Result<(), String> {
    for (k, axis) in axes.iter().enumerate() {
        if axes[..k].iter().any(|a| a.key == axis.key) {
            return Err(format!(
                "`{}` is swept twice: give all its values at once",
                axis.key
            ));
        }
    }
    Ok(())
}

/// Every combination of one value per axis, the first axis varying slowest.
pub fn product(axes: &[Axis]) -> Vec<Vec<Override>> {
    axes.iter().fold(vec![Vec::new()], |points, axis| {
        points
            .iter()
            .flat_map(|point| {
                axis.values.iter().map(move |v| {
                    let mut p = point.clone();
                    p.push(v.clone());
                    p
                })
            })
            .collect()
    })
}

/// The defaults, then each value of each axis alone (a one-factor-at-a-time design: what
/// each key does by itself); the first point has no override.
pub fn one_at_a_time(axes: &[Axis]) -> Vec<Vec<Override>> {
    std::iter::once(Vec::new())
        .chain(
            axes.iter()
                .flat_map(|a| a.values.iter().map(|v| vec![v.clone()])),
        )
        .collect()
}

/// One row of a sweep: a case of one point, its summary or its error.
#[derive(Clone, Debug)]
pub struct SweepRow {
    /// The point's overrides, one per axis.
    pub point: Vec<Override>,
    /// The case.
    pub case: String,
    /// The summary, or why the case failed.
    pub outcome: Result<CaseSummary, String>,
}

impl SweepRow {
    /// The point's value of each axis (`default` where the point leaves a key as the file
    /// has it), then the case: the row's first columns.
    pub fn labels(&self, axes: &[Axis]) -> Vec<String> {
        let mut labels: Vec<String> = axes
            .iter()
            .map(|axis| {
                self.point
                    .iter()
                    .find(|o| o.key() == axis.key)
                    .map_or("default".to_string(), |o| o.value_text().to_string())
            })
            .collect();
        labels.push(self.case.clone());
        labels
    }
}

/// Runs every case of every point's scenario, `threads` at a time; rows in point order,
/// then case order. Only the summaries are kept (not the logs), so a large sweep stays small.
pub fn run_sweep(points: &[(Vec<Override>, Scenario)], threads: usize) -> Vec<SweepRow> {
    let tasks: Vec<(usize, usize)> = points
        .iter()
        .enumerate()
        .flat_map(|(p, (_, s))| (0..s.cases.len()).map(move |c| (p, c)))
        .collect();
    let outcomes = crate::run::parallel_map(&tasks, threads, |&(p, c)| {
        let scenario = &points[p].1;
        let ignored = std::sync::atomic::AtomicUsize::new(0);
        run_case(scenario, &scenario.cases[c], &ignored)
            .map(|r: CaseResult| r.summary)
            .map_err(|e: SimError| e.to_string())
    });
    tasks
        .iter()
        .zip(outcomes)
        .map(|(&(p, c), outcome)| SweepRow {
            point: points[p].0.clone(),
            case: points[p].1.cases[c].name.clone(),
            outcome,
        })
        .collect()
}

/// The sweep as CSV: the swept keys, `case`, the summary's numbers and `error`.
pub fn sweep_csv(axes: &[Axis], rows: &[SweepRow]) -> String {
    let mut header: Vec<String> = axes.iter().map(|a| a.key.clone()).collect();
    header.extend(
        [
            "case",
            "energy_criterion_n2_s",
            "electrical_energy_wh",
            "error_rms_m",
            "error_max_m",
            "final_alpha_deg",
            "joint_travel_deg",
            "saturated_fraction",
            "residual_force_rms_n",
            "residual_torque_rms_n_m",
            "legs_completed",
            "steps",
            "error",
        ]
        .map(String::from),
    );
    let mut out = header
        .iter()
        .map(|h| csv_field(h))
        .collect::<Vec<_>>()
        .join(",")
        + "\n";
    for row in rows {
        let mut fields = row.labels(axes);
        match &row.outcome {
            Ok(s) => {
                let optional = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
                fields.extend([
                    s.energy_criterion_n2_s.to_string(),
                    s.electrical_energy_wh.to_string(),
                    optional(s.error_rms_m),
                    optional(s.error_max_m),
                    s.final_alpha_deg
                        .iter()
                        .map(|a| format!("{a:.3}"))
                        .collect::<Vec<_>>()
                        .join("/"),
                    s.joint_travel_deg.to_string(),
                    s.saturated_fraction.to_string(),
                    s.residual_force_rms_n.to_string(),
                    s.residual_torque_rms_n_m.to_string(),
                    s.legs.map_or(String::new(), |l| l.completed.to_string()),
                    s.steps.to_string(),
                    String::new(),
                ]);
            }
            Err(e) => {
                fields.extend(std::iter::repeat_n(String::new(), 11));
                fields.push(e.clone());
            }
        }
        out += &fields
            .iter()
            .map(|f| csv_field(f))
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
    }
    out
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_split_at_top_level_commas_only() {
        let axis: Axis = "allocator.wrench_weights=[1,2],[3,4], 5,\"a,b\""
            .parse()
            .unwrap();
        let values: Vec<String> = axis.values.iter().map(ToString::to_string).collect();
        assert_eq!(
            values,
            [
                "allocator.wrench_weights=[1,2]",
                "allocator.wrench_weights=[3,4]",
                "allocator.wrench_weights=5",
                "allocator.wrench_weights=\"a,b\""
            ]
        );
        assert!("k=".parse::<Axis>().is_err());
        // Regression: an empty value was dropped silently.
        assert!("k=0,,1".parse::<Axis>().is_err());
        assert!("k=0,".parse::<Axis>().is_err());
        assert!("novalues".parse::<Axis>().is_err());
    }

    fn as_text(points: &[Vec<Override>]) -> Vec<String> {
        points
            .iter()
            .map(|p| {
                p.iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect()
    }

    #[test]
    fn the_product_varies_the_last_axis_fastest() {
        let a: Axis = "a=1,2".parse().unwrap();
        let b: Axis = "b=x,y,z".parse().unwrap();
        let text = as_text(&product(&[a, b]));
        assert_eq!(
            text,
            ["a=1 b=x", "a=1 b=y", "a=1 b=z", "a=2 b=x", "a=2 b=y", "a=2 b=z"]
        );
        assert_eq!(product(&[]), vec![Vec::<Override>::new()]);
    }

    #[test]
    fn one_at_a_time_varies_each_key_alone_from_the_defaults() {
        let a: Axis = "a=1,2".parse().unwrap();
        let b: Axis = "b=x".parse().unwrap();
        let text = as_text(&one_at_a_time(&[a, b]));
        assert_eq!(text, ["", "a=1", "a=2", "b=x"]);
    }

    #[test]
    fn csv_fields_with_commas_are_quoted() {
        assert_eq!(csv_field("[1,2]"), "\"[1,2]\"");
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a\"b,"), "\"a\"\"b,\"");
    }
}
