//! Per-case summary numbers and the scenario's `summary.json`.

use serde::{Deserialize, Serialize};

use crate::trace::Sample;

/// The numbers that compare cases (the fields of `summary.json`'s `cases`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseSummary {
    /// Case name.
    pub name: String,
    /// The paper's energy-like criterion `sum_k ||F_k||^2 dt` (N^2 s), F the allocated thrusts.
    pub energy_criterion_n2_s: f64,
    /// Electrical energy of the thrusters (Wh), from the bench table's power at the thrust
    /// each thruster produced.
    pub electrical_energy_wh: f64,
    /// RMS of the tracking error after `metrics.settle_s` (m); `None` (JSON `null`) when the
    /// run ends before it, and only then.
    pub error_rms_m: Option<f64>,
    /// Largest tracking error after `metrics.settle_s` (m); `None` as for `error_rms_m`.
    pub error_max_m: Option<f64>,
    /// Joint angles at the end (deg).
    pub final_alpha_deg: Vec<f64>,
    /// Total joint travel (deg): the sum over samples and joints of the angle change, what a
    /// joint motor wears and spends energy on.
    pub joint_travel_deg: f64,
    /// Fraction of samples with at least one thruster saturated.
    pub saturated_fraction: f64,
    /// RMS over all samples of the force part of the allocation residual, `||f_d - f||` (N).
    pub residual_force_rms_n: f64,
    /// RMS over all samples of the torque part of the residual, `||t_d - t||` (N m).
    pub residual_torque_rms_n_m: f64,
    /// Legs completed out of the mission's (a legs mission; absent for the others).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub legs: Option<LegsCompleted>,
    /// Per fault of the scenario, in time order: what followed it (absent without faults).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub faults: Vec<FaultSummary>,
    /// Control samples run.
    pub steps: usize,
}

/// What followed one fault: the samples from its time to the next fault's (or the end).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultSummary {
    /// When it happened (s).
    pub time_s: f64,
    /// What it was (e.g. "thruster 2 failed").
    pub fault: String,
    /// Until when its window runs (s): the next fault or the end of the run.
    pub until_s: f64,
    /// RMS over the window of the force part of the unmet wrench (the residual) (N).
    pub unmet_force_rms_n: f64,
    /// RMS over the window of the torque part of the unmet wrench (N m).
    pub unmet_torque_rms_n_m: f64,
    /// Largest force part of the unmet wrench in the window (N).
    pub unmet_force_max_n: f64,
    /// Largest torque part of the unmet wrench in the window (N m).
    pub unmet_torque_max_n_m: f64,
    /// RMS of the tracking error over the window (m).
    pub error_rms_m: f64,
    /// Largest tracking error in the window (m).
    pub error_max_m: f64,
    /// The energy criterion spent in the window (N^2 s).
    pub energy_criterion_n2_s: f64,
    /// The electrical energy spent in the window (Wh).
    pub electrical_energy_wh: f64,
}

/// The fault windows of a run from its trace: `faults` are `(time_s, label)` in time
/// order, the trace one sample per control sample with cumulative energies.
pub fn fault_windows(samples: &[Sample], faults: &[(f64, String)]) -> Vec<FaultSummary> {
    let end_s = samples.last().map_or(0.0, |s| s.t_s);
    faults
        .iter()
        .enumerate()
        .map(|(k, (time_s, label))| {
            let until_s = faults.get(k + 1).map_or(f64::INFINITY, |f| f.0);
            let window: Vec<&Sample> = samples
                .iter()
                .filter(|s| s.t_s >= *time_s && s.t_s < until_s)
                .collect();
            // Energies are cumulative: the window's is the rise across it (from the sample
            // before its first).
            let before = samples.iter().rev().find(|s| s.t_s < *time_s);
            let rise = |f: fn(&Sample) -> f64| {
                window
                    .last()
                    .map_or(0.0, |last| f(last) - before.map_or(0.0, f))
            };
            let (mut force, mut torque, mut error) =
                (Rms::default(), Rms::default(), Rms::default());
            let (mut force_max, mut torque_max, mut error_max) = (0.0f64, 0.0f64, 0.0f64);
            for s in &window {
                let (f, t) = (
                    s.residual.fixed_rows::<3>(0).norm(),
                    s.residual.fixed_rows::<3>(3).norm(),
                );
                force.add(f);
                torque.add(t);
                error.add(s.error_m);
                force_max = force_max.max(f);
                torque_max = torque_max.max(t);
                error_max = error_max.max(s.error_m);
            }
            FaultSummary {
                time_s: *time_s,
                fault: label.clone(),
                until_s: until_s.min(end_s),
                unmet_force_rms_n: force.value().unwrap_or(0.0),
                unmet_torque_rms_n_m: torque.value().unwrap_or(0.0),
                unmet_force_max_n: force_max,
                unmet_torque_max_n_m: torque_max,
                error_rms_m: error.value().unwrap_or(0.0),
                error_max_m: error_max,
                energy_criterion_n2_s: rise(|s| s.energy_criterion_n2_s),
                electrical_energy_wh: rise(|s| s.electrical_energy_wh),
            }
        })
        .collect()
}

/// How many of a legs mission's legs a case completed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LegsCompleted {
    /// Legs completed.
    pub completed: usize,
    /// Legs of the mission.
    pub total: usize,
}

/// A case that stopped with an error: `summary.json` says which and why, beside the cases
/// that finished.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedCase {
    /// Case name.
    pub name: String,
    /// What went wrong, and when.
    pub error: String,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// What was run, with what, by which version, when.
    pub run: crate::metadata::RunMetadata,
    /// The cases that finished, in the scenario's order.
    pub cases: Vec<CaseSummary>,
    /// The cases that failed (empty when every case finished).
    pub failed: Vec<FailedCase>,
}

/// A root mean square accumulated without overflow: the sum of squares is kept relative to
/// the largest magnitude seen (as the BLAS `nrm2` does), so finite values give a finite RMS.
#[derive(Clone, Copy, Debug, Default)]
struct Rms {
    scale: f64,
    scaled_sum_sq: f64,
    count: usize,
}

impl Rms {
    fn add(&mut self, v: f64) {
        let a = v.abs();
        if a > self.scale {
            self.scaled_sum_sq = 1.0 + self.scaled_sum_sq * (self.scale / a).powi(2);
            self.scale = a;
        } else if a > 0.0 {
            self.scaled_sum_sq += (a / self.scale).powi(2);
        }
        self.count += 1;
    }

    fn value(&self) -> Option<f64> {
        (self.count > 0).then(|| self.scale * (self.scaled_sum_sq / self.count as f64).sqrt())
    }
}

/// Accumulates a case's statistics sample by sample.
#[derive(Clone, Debug)]
pub struct SummaryBuilder {
    settle_s: f64,
    error: Rms,
    error_max: f64,
    residual_force: Rms,
    residual_torque: Rms,
    saturated: usize,
    samples: usize,
    /// Angles of the last sample (rad) and the travel so far (rad).
    last_alpha_rad: Vec<f64>,
    travel_rad: f64,
}

/// One sample's numbers for the summary.
#[derive(Clone, Copy, Debug)]
pub struct SampleStats {
    /// Simulated time (s).
    pub time_s: f64,
    /// Tracking error (m).
    pub error_m: f64,
    /// Norm of the force residual (N).
    pub residual_force_n: f64,
    /// Norm of the torque residual (N m).
    pub residual_torque_n_m: f64,
    /// Whether any thruster saturated.
    pub saturated: bool,
}

impl CaseSummary {
    /// Starts accumulating from the joint angles `alpha_rad`; errors before `settle_s` are
    /// left out.
    pub fn builder(settle_s: f64, alpha_rad: &[f64]) -> SummaryBuilder {
        SummaryBuilder {
            settle_s,
            error: Rms::default(),
            error_max: 0.0,
            residual_force: Rms::default(),
            residual_torque: Rms::default(),
            saturated: 0,
            samples: 0,
            last_alpha_rad: alpha_rad.to_vec(),
            travel_rad: 0.0,
        }
    }

    /// The first number of the summary that is not finite, by key (a run whose totals
    /// overflowed must not be reported as a result: JSON would write `null`).
    pub fn non_finite(&self) -> Option<(&'static str, f64)> {
        let mut numbers = vec![
            ("energy_criterion_n2_s", self.energy_criterion_n2_s),
            ("electrical_energy_wh", self.electrical_energy_wh),
            ("joint_travel_deg", self.joint_travel_deg),
            ("saturated_fraction", self.saturated_fraction),
            ("residual_force_rms_n", self.residual_force_rms_n),
            ("residual_torque_rms_n_m", self.residual_torque_rms_n_m),
        ];
        numbers.extend(self.error_rms_m.map(|e| ("error_rms_m", e)));
        numbers.extend(self.error_max_m.map(|e| ("error_max_m", e)));
        numbers.extend(self.final_alpha_deg.iter().map(|&a| ("final_alpha_deg", a)));
        numbers.into_iter().find(|(_, v)| !v.is_finite())
    }
}

impl SummaryBuilder {
    /// Adds one sample.
    pub fn add(&mut self, sample: SampleStats) {
        if sample.time_s >= self.settle_s {
            self.error.add(sample.error_m);
            self.error_max = self.error_max.max(sample.error_m);
        }
        self.residual_force.add(sample.residual_force_n);
        self.residual_torque.add(sample.residual_torque_n_m);
        self.saturated += usize::from(sample.saturated);
        self.samples += 1;
    }

    /// Adds one sample's joint angles (rad) to the joint travel.
    pub fn add_angles(&mut self, alpha_rad: &[f64]) {
        for (last, a) in self.last_alpha_rad.iter_mut().zip(alpha_rad) {
            self.travel_rad += (a - *last).abs();
            *last = *a;
        }
    }

    /// The summary, with the run's totals.
    pub fn finish(&self, totals: Totals) -> CaseSummary {
        let scored = self.error.count > 0;
        let fraction = if self.samples == 0 {
            0.0
        } else {
            self.saturated as f64 / self.samples as f64
        };
        CaseSummary {
            name: totals.name,
            energy_criterion_n2_s: totals.energy_criterion_n2_s,
            electrical_energy_wh: totals.electrical_energy_wh,
            error_rms_m: self.error.value(),
            error_max_m: scored.then_some(self.error_max),
            final_alpha_deg: totals.final_alpha_deg,
            joint_travel_deg: self.travel_rad.to_degrees(),
            saturated_fraction: fraction,
            residual_force_rms_n: self.residual_force.value().unwrap_or(0.0),
            residual_torque_rms_n_m: self.residual_torque.value().unwrap_or(0.0),
            legs: totals.legs,
            faults: Vec::new(),
            steps: totals.steps,
        }
    }
}

/// The run's totals that [`SummaryBuilder::finish`] adds to the per-sample statistics.
#[derive(Clone, Debug)]
pub struct Totals {
    /// Case name.
    pub name: String,
    /// `sum ||F||^2 dt` (N^2 s).
    pub energy_criterion_n2_s: f64,
    /// Electrical energy (Wh).
    pub electrical_energy_wh: f64,
    /// Joint angles at the end (deg).
    pub final_alpha_deg: Vec<f64>,
    /// Legs completed, for a legs mission.
    pub legs: Option<LegsCompleted>,
    /// Samples run.
    pub steps: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time_s: f64, error_m: f64, residual: f64, saturated: bool) -> SampleStats {
        SampleStats {
            time_s,
            error_m,
            residual_force_n: residual,
            residual_torque_n_m: residual / 10.0,
            saturated,
        }
    }

    fn totals(steps: usize) -> Totals {
        Totals {
            name: "c".into(),
            energy_criterion_n2_s: 1.0,
            electrical_energy_wh: 2.0,
            final_alpha_deg: vec![45.0, 45.0],
            legs: None,
            steps,
        }
    }

    #[test]
    fn statistics_leave_out_the_approach() {
        let mut b = CaseSummary::builder(1.0, &[0.0, 1.0]);
        b.add(sample(0.0, 100.0, 3.0, true));
        b.add_angles(&[0.5, 0.5]);
        b.add_angles(&[0.25, 1.0]);
        b.add(sample(1.0, 3.0, 4.0, false));
        b.add(sample(2.0, 4.0, 0.0, false));
        let s = b.finish(totals(3));
        assert!((s.error_rms_m.unwrap() - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.error_max_m, Some(4.0));
        assert!((s.saturated_fraction - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.residual_force_rms_n - (25.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((s.residual_torque_rms_n_m - (0.25f64 / 3.0).sqrt()).abs() < 1e-12);
        // |0.5| + |-0.5| + |-0.25| + |0.5| rad.
        assert!((s.joint_travel_deg - 1.75f64.to_degrees()).abs() < 1e-12);
        assert_eq!(s.non_finite(), None);
    }

    /// Regression: a run that ended before `settle_s` reported a tracking error of 0.
    #[test]
    fn no_error_statistic_without_a_sample_after_settling() {
        let mut b = CaseSummary::builder(10.0, &[]);
        b.add(sample(0.0, 6.0, 0.0, false));
        let s = b.finish(totals(1));
        assert_eq!((s.error_rms_m, s.error_max_m), (None, None));
        let json = serde_json::to_value(&s).unwrap();
        assert!(json["error_rms_m"].is_null() && json["error_max_m"].is_null());
    }

    /// Regression: residuals of 1e200 N squared to infinity, and JSON wrote `null` for the
    /// RMS, a value documented to mean "no sample after settling".
    #[test]
    fn the_rms_of_huge_finite_values_is_finite_and_exact() {
        let mut b = CaseSummary::builder(0.0, &[]);
        for v in [1e200, 3e200, 0.0, 1e-300] {
            b.add(sample(0.0, v, v, false));
        }
        let s = b.finish(totals(4));
        let expected = (10.0f64 / 4.0).sqrt() * 1e200;
        assert!((s.residual_force_rms_n / expected - 1.0).abs() < 1e-12);
        assert!((s.error_rms_m.unwrap() / expected - 1.0).abs() < 1e-12);
        assert_eq!(s.non_finite(), None);
    }

    #[test]
    fn an_overflowed_total_is_named() {
        let mut t = totals(1);
        t.energy_criterion_n2_s = f64::INFINITY;
        let s = CaseSummary::builder(0.0, &[]).finish(t);
        assert_eq!(
            s.non_finite(),
            Some(("energy_criterion_n2_s", f64::INFINITY))
        );
    }
}
