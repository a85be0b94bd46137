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
///
/// # Memory
/// No heap allocation, ever.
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

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64, ki: f64, kd: f64) -> PidGains {
        PidGains {
            kp,
            ki,
            kd,
            output_limit: None,
        }
    }

    /// First-order plant `m x' = u - c x` over one sample `dt` with `u` held, exactly.
    fn first_order(x: f64, u: f64, dt: f64) -> f64 {
        let (m, c) = (15.0, 1.0);
        let x_inf = u / c;
        x_inf + (x - x_inf) * (-c * dt / m).exp()
    }

    #[test]
    fn step_response_of_first_order_plant_has_no_steady_error() {
        let mut pid = Pid::new(gains(30.0, 10.0, 0.0)).unwrap();
        let (dt, setpoint) = (0.1, 1.5);
        let mut x = 0.0;
        for _ in 0..1000 {
            let u = pid.update(setpoint - x, 0.0, dt, false).unwrap();
            x = first_order(x, u, dt);
        }
        assert!((x - setpoint).abs() < 1e-9, "x = {x}");
        // Reference: without the integrator the steady state is kp / (kp + c) of the setpoint.
        let mut p_only = Pid::new(gains(30.0, 0.0, 0.0)).unwrap();
        let mut x = 0.0;
        for _ in 0..1000 {
            let u = p_only.update(setpoint - x, 0.0, dt, false).unwrap();
            x = first_order(x, u, dt);
        }
        assert!((x - setpoint * 30.0 / 31.0).abs() < 1e-9, "x = {x}");
    }

    /// Overshoot and the first time after which `|x - setpoint|` stays within 2 %, for a
    /// setpoint step through an actuator that saturates at `limit`.
    fn windup_run(protect: bool) -> (f64, f64) {
        let (dt, setpoint, limit) = (0.1, 2.0, 3.0);
        let mut pid = Pid::new(gains(40.0, 20.0, 0.0)).unwrap();
        let (mut x, mut peak, mut settled_at) = (0.0f64, 0.0f64, 0.0);
        // As from the allocator: whether the previous output could be delivered.
        let mut saturated = false;
        for k in 0..3000 {
            let u = pid
                .update(setpoint - x, 0.0, dt, protect && saturated)
                .unwrap();
            let applied = u.clamp(-limit, limit);
            saturated = applied != u;
            x = first_order(x, applied, dt);
            peak = peak.max(x);
            if (x - setpoint).abs() > 0.02 * setpoint {
                settled_at = (k + 1) as f64 * dt;
            }
        }
        (peak - setpoint, settled_at)
    }

    #[test]
    fn frozen_integrator_recovers_faster_than_an_unprotected_one() {
        let (overshoot_free, settle_free) = windup_run(false);
        let (overshoot_aw, settle_aw) = windup_run(true);
        assert!(
            overshoot_aw < 0.5 * overshoot_free,
            "{overshoot_aw} vs {overshoot_free}"
        );
        assert!(
            settle_aw < 0.5 * settle_free,
            "{settle_aw} s vs {settle_free} s"
        );
    }

    #[test]
    fn own_output_limit_freezes_the_integrator_only_when_pushing_further() {
        let mut pid = Pid::new(PidGains {
            output_limit: Some(1.0),
            ..gains(10.0, 5.0, 0.0)
        })
        .unwrap();
        for _ in 0..50 {
            assert_eq!(pid.update(2.0, 0.0, 0.1, false).unwrap(), 1.0);
        }
        assert_eq!(pid.integral_term(), 0.0);
        // Error of the other sign unwinds at once although the output is still saturated.
        let mut pid = Pid::new(PidGains {
            output_limit: Some(1.0),
            ..gains(10.0, 5.0, 0.0)
        })
        .unwrap();
        pid.integral = 3.0;
        pid.update(-0.1, 0.0, 0.1, true).unwrap();
        assert!((pid.integral_term() - (3.0 - 5.0 * 0.1 * 0.1)).abs() < 1e-15);
    }

    #[test]
    fn no_derivative_kick_on_a_setpoint_step() {
        let (kp, ki, kd, dt) = (2.0, 0.5, 50.0, 0.1);
        let mut pid = Pid::new(gains(kp, ki, kd)).unwrap();
        let measured = 0.3;
        let before = pid.update(0.3 - measured, 0.0, dt, false).unwrap();
        // The setpoint jumps by 1 while the measurement (and its rate) stays put.
        let after = pid.update(1.3 - measured, 0.0, dt, false).unwrap();
        assert!(
            (after - before - (kp + ki * dt)).abs() < 1e-12,
            "jump {}",
            after - before
        );
        // The derivative responds to the measured rate only.
        let moving = pid.update(1.3 - measured, 0.2, dt, false).unwrap();
        assert!((moving - after - (ki * dt - kd * 0.2)).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(Pid::new(gains(-1.0, 0.0, 0.0)).is_err());
        assert!(Pid::new(gains(1.0, f64::NAN, 0.0)).is_err());
        assert!(Pid::new(PidGains {
            output_limit: Some(0.0),
            ..gains(1.0, 0.0, 0.0)
        })
        .is_err());
        let mut pid = Pid::new(gains(1.0, 1.0, 1.0)).unwrap();
        assert!(pid.update(f64::NAN, 0.0, 0.1, false).is_err());
        assert!(pid.update(1.0, f64::INFINITY, 0.1, false).is_err());
        assert!(pid.update(1.0, 0.0, 0.0, false).is_err());
        assert_eq!(pid.integral_term(), 0.0);
    }

    #[test]
    fn gains_parse_and_reject_unknown_keys() {
        let g: PidGains = toml::from_str("kp = 1.0\nki = 0.1\nkd = 2.0\n").unwrap();
        assert_eq!(g.output_limit, None);
        let g: PidGains =
            toml::from_str("kp = 1.0\nki = 0.1\nkd = 2.0\noutput_limit = 40.0\n").unwrap();
        assert_eq!(g.output_limit, Some(40.0));
        assert!(toml::from_str::<PidGains>("kp = 1.0\nki = 0.1\nkd = 2.0\nkf = 1.0\n").is_err());
    }
}
