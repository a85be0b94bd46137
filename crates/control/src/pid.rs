//! PID with derivative on the measurement and conditional-integration anti-windup.

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, time_step};
use crate::ControlError;

/// Gains of one PID axis (scenario data). Units follow the axis: for a surge-speed loop `kp`
/// is N per (m/s); for a heading loop N m per rad.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain (output per unit error), >= 0.
    pub kp: f64,
    /// Integral gain (output per unit error per second), >= 0.
    pub ki: f64,
    /// Derivative gain (output per unit measured rate), >= 0.
    pub kd: f64,
    /// Symmetric output limit `|u| <= output_limit`, > 0; absent means no limit (then
    /// saturation is known only through the caller's `saturated` flag).
    #[serde(default)]
    pub output_limit: Option<f64>,
}

impl PidGains {
    /// Checks that the gains are finite and >= 0 and the limit, if any, finite and > 0.
    pub fn validate(&self) -> Result<(), ControlError> {
        non_negative("kp", self.kp)?;
        non_negative("ki", self.ki)?;
        non_negative("kd", self.kd)?;
        if let Some(limit) = self.output_limit {
            positive("output_limit", limit)?;
        }
        Ok(())
    }
}

/// One PID axis:
/// `u = clamp(kp e + I - kd y_dot)`, `I <- I + ki e dt` unless frozen.
///
/// The derivative acts on the measured rate `y_dot` (not on the error), so a setpoint step
/// causes no derivative kick. Anti-windup by conditional integration: the integrator is
/// frozen while the output is saturated (the caller's flag, or this PID's own output limit)
/// and the error has the sign of the output, i.e. would drive it further into saturation.
#[derive(Clone, Debug)]
pub struct Pid {
    gains: PidGains,
    /// Integral term in output units (`ki` times the integrated error).
    integral: f64,
}

impl Pid {
    /// A PID at rest (integral zero) after validating the gains.
    pub fn new(gains: PidGains) -> Result<Self, ControlError> {
        gains.validate()?;
        Ok(Self {
            gains,
            integral: 0.0,
        })
    }

    /// The gains.
    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// The integral term (output units).
    pub fn integral_term(&self) -> f64 {
        self.integral
    }

    /// Clears the integrator.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// One update; returns the (limited) output.
    ///
    /// * `error`: setpoint minus measurement (the caller wraps angle errors).
    /// * `measured_rate`: time derivative of the measurement (e.g. `r` for a yaw loop).
    /// * `dt_s`: sample time (s).
    /// * `saturated`: the actuator could not deliver last output on this axis (allocator
    ///   saturation flag or a non-negligible residual there).
    pub fn update(
        &mut self,
        error: f64,
        measured_rate: f64,
        dt_s: f64,
        saturated: bool,
    ) -> Result<f64, ControlError> {
        time_step(dt_s)?;
        if !(error.is_finite() && measured_rate.is_finite()) {
            return Err(ControlError::NotFinite {
                what: "PID error or measured rate",
            });
        }
        let pd = self.gains.kp * error - self.gains.kd * measured_rate;
        let unlimited = pd + self.integral;
        let limited_here = self
            .gains
            .output_limit
            .is_some_and(|lim| unlimited.abs() > lim);
        let pushes_further = error * unlimited > 0.0;
        if !((saturated || limited_here) && pushes_further) {
            self.integral += self.gains.ki * error * dt_s;
        }
        let output = pd + self.integral;
        Ok(match self.gains.output_limit {
            Some(lim) => output.clamp(-lim, lim),
            None => output,
        })
    }
}
