//! Disturbance wrenches switched on over time intervals.

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

use crate::PlantError;

/// A constant body wrench applied for `start_s <= t < end_s` (scenario data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchPulse {
    /// Start time (s), included.
    pub start_s: f64,
    /// End time (s), excluded; must be >= `start_s`.
    pub end_s: f64,
    /// Body wrench `(X, Y, Z, K, M, N)` in N and N m.
    pub wrench_body: [f64; 6],
}

impl WrenchPulse {
    /// Checks that the times and the wrench are finite and `end_s >= start_s`.
    pub fn validate(&self) -> Result<(), PlantError> {
        if !self.start_s.is_finite() {
            return Err(PlantError::InvalidParameter {
                name: "start_s",
                value: self.start_s,
                reason: "must be finite",
            });
        }
        if !(self.end_s.is_finite() && self.end_s >= self.start_s) {
            return Err(PlantError::InvalidParameter {
                name: "end_s",
                value: self.end_s,
                reason: "must be finite and >= start_s",
            });
        }
        if let Some(&value) = self.wrench_body.iter().find(|w| !w.is_finite()) {
            return Err(PlantError::InvalidParameter {
                name: "wrench_body",
                value,
                reason: "must be finite",
            });
        }
        Ok(())
    }

    /// `true` when the pulse acts at time `t_s`.
    pub fn is_active(&self, t_s: f64) -> bool {
        self.start_s <= t_s && t_s < self.end_s
    }
}

/// Sum of the wrenches of the pulses active at `t_s` (zero when none is).
pub fn disturbance_at(pulses: &[WrenchPulse], t_s: f64) -> Vector6<f64> {
    pulses
        .iter()
        .filter(|p| p.is_active(t_s))
        .fold(Vector6::zeros(), |acc, p| {
            acc + Vector6::from(p.wrench_body)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlapping_pulses_add_and_end_is_exclusive() {
        let pulses: Vec<WrenchPulse> = [
            (1.0, 2.0, [1.0, 0.0, 0.0, 0.0, 0.0, 0.5]),
            (1.5, 3.0, [0.0, 2.0, 0.0, 0.0, 0.0, 0.5]),
        ]
        .iter()
        .map(|&(start_s, end_s, wrench_body)| WrenchPulse {
            start_s,
            end_s,
            wrench_body,
        })
        .collect();
        assert_eq!(disturbance_at(&pulses, 0.5), Vector6::zeros());
        assert_eq!(
            disturbance_at(&pulses, 1.0),
            Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.5)
        );
        assert_eq!(
            disturbance_at(&pulses, 1.75),
            Vector6::new(1.0, 2.0, 0.0, 0.0, 0.0, 1.0)
        );
        assert_eq!(
            disturbance_at(&pulses, 2.0),
            Vector6::new(0.0, 2.0, 0.0, 0.0, 0.0, 0.5)
        );
        assert_eq!(disturbance_at(&pulses, 3.0), Vector6::zeros());
    }

    #[test]
    fn parses_and_validates() {
        #[derive(Deserialize)]
        struct File {
            disturbance: Vec<WrenchPulse>,
        }
        let file: File = toml::from_str(
            "[[disturbance]]\nstart_s = 23.4\nend_s = 27.6\nwrench_body = [5.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n",
        )
        .unwrap();
        assert_eq!(file.disturbance[0].end_s, 27.6);
        assert!(file.disturbance[0].validate().is_ok());
        let typo = "[[disturbance]]\nstart_s = 1.0\nend = 2.0\nwrench_body = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n";
        assert!(toml::from_str::<File>(typo).is_err());
        let backwards = WrenchPulse {
            start_s: 2.0,
            end_s: 1.0,
            wrench_body: [0.0; 6],
        };
        assert!(backwards.validate().is_err());
        let nan = WrenchPulse {
            start_s: 0.0,
            end_s: 1.0,
            wrench_body: [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0],
        };
        assert!(nan.validate().is_err());
    }
}
