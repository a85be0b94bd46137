//! Per-case summary numbers and the scenario's `summary.json`.

use serde::{Deserialize, Serialize};

/// The numbers that compare cases (the fields of `summary.json`'s `cases`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseSummary {
    /// Case name.
    pub name: String,
    /// The paper's energy-like criterion `sum_k ||F_k||^2 dt` (N^2 s), F the allocated thrusts.
    pub energy_criterion: f64,
    /// Electrical energy of the thrusters (Wh), from the bench table's power at the thrust
    /// each thruster produced.
    pub electrical_energy_wh: f64,
    /// RMS of the tracking error after `metrics.settle_s` (m); `None` (JSON `null`) when the
    /// run ends before it.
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
    /// RMS over all samples of the allocation residual norm `||w_d - A F||` (N and N m
    /// together).
    pub residual_rms: f64,
    /// Control samples run.
    pub steps: usize,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// One entry per case, in the scenario's order.
    pub cases: Vec<CaseSummary>,
}

/// Accumulates a case's statistics sample by sample.
#[derive(Clone, Debug)]
pub struct SummaryBuilder {
    settle_s: f64,
    error_sq: f64,
    error_max: f64,
    error_count: usize,
    residual_sq: f64,
    saturated: usize,
    samples: usize,
    /// Angles of the last sample (rad) and the travel so far (rad).
    last_alpha_rad: Vec<f64>,
    travel_rad: f64,
}

impl CaseSummary {
    /// Starts accumulating from the joint angles `alpha_rad`; errors before `settle_s` are
    /// left out.
    pub fn builder(settle_s: f64, alpha_rad: &[f64]) -> SummaryBuilder {
        SummaryBuilder {
            settle_s,
            error_sq: 0.0,
            error_max: 0.0,
            error_count: 0,
            residual_sq: 0.0,
            saturated: 0,
            samples: 0,
            last_alpha_rad: alpha_rad.to_vec(),
            travel_rad: 0.0,
        }
    }
}

impl SummaryBuilder {
    /// Adds one sample.
    pub fn add(&mut self, time_s: f64, error_m: f64, residual_norm: f64, saturated: bool) {
        if time_s >= self.settle_s {
            self.error_sq += error_m * error_m;
            self.error_max = self.error_max.max(error_m);
            self.error_count += 1;
        }
        self.residual_sq += residual_norm * residual_norm;
        self.saturated += usize::from(saturated);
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
    pub fn finish(
        &self,
        name: &str,
        energy_criterion: f64,
        electrical_energy_wh: f64,
        final_alpha_deg: Vec<f64>,
        steps: usize,
    ) -> CaseSummary {
        let mean = |sum: f64, count: usize| if count == 0 { 0.0 } else { sum / count as f64 };
        let scored = self.error_count > 0;
        CaseSummary {
            name: name.to_string(),
            energy_criterion,
            electrical_energy_wh,
            error_rms_m: scored.then(|| mean(self.error_sq, self.error_count).sqrt()),
            error_max_m: scored.then_some(self.error_max),
            final_alpha_deg,
            joint_travel_deg: self.travel_rad.to_degrees(),
            saturated_fraction: mean(self.saturated as f64, self.samples),
            residual_rms: mean(self.residual_sq, self.samples).sqrt(),
            steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_leave_out_the_approach() {
        let mut b = CaseSummary::builder(1.0, &[0.0, 1.0]);
        b.add(0.0, 100.0, 3.0, true);
        b.add_angles(&[0.5, 0.5]);
        b.add_angles(&[0.25, 1.0]);
        b.add(1.0, 3.0, 4.0, false);
        b.add(2.0, 4.0, 0.0, false);
        let s = b.finish("c", 1.0, 2.0, vec![45.0, 45.0], 3);
        assert!((s.error_rms_m.unwrap() - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.error_max_m, Some(4.0));
        assert!((s.saturated_fraction - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.residual_rms - (25.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // |0.5| + |-0.5| + |-0.25| + |0.5| rad.
        assert!((s.joint_travel_deg - 1.75f64.to_degrees()).abs() < 1e-12);
    }

    /// Regression: a run that ended before `settle_s` reported a tracking error of 0.
    #[test]
    fn no_error_statistic_without_a_sample_after_settling() {
        let mut b = CaseSummary::builder(10.0, &[]);
        b.add(0.0, 6.0, 0.0, false);
        let s = b.finish("c", 1.0, 2.0, vec![], 1);
        assert_eq!((s.error_rms_m, s.error_max_m), (None, None));
        let json = serde_json::to_value(&s).unwrap();
        assert!(json["error_rms_m"].is_null() && json["error_max_m"].is_null());
    }
}
