//! Thruster model from a bench table: thrust(PWM), its monotone inverse, dead zone, power.
//!
//! The table gives thrust and electrical power at PWM steps. Between rows we interpolate
//! linearly. The ESC's dead band gives no thrust; the inverse maps each side of the dead band
//! separately, which is monotone because the table's thrust strictly increases with PWM
//! outside it (checked on load).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::GeometryError;

/// Standard gravity (m/s^2), the kgf -> N factor of the bench table (ISO 80000-3).
const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// What to do with a non-zero thrust smaller than the table's smallest non-zero thrust on
/// its side, which the thruster cannot produce reliably (Ropars et al. 2015).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeadZone {
    /// Command zero thrust (the thruster rests; the lost thrust shows in the residual).
    RoundToZero,
    /// Command the smallest producible thrust of the same sign.
    RoundToMin,
}

/// One row of the bench table, in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableRow {
    /// Pulse width (us).
    pub pwm_us: f64,
    /// Thrust (N), positive forward.
    pub thrust_n: f64,
    /// Electrical power (W).
    pub power_w: f64,
}

/// The thruster model section of a robot file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterModelFile {
    /// CSV bench table, relative to the robot file; columns `pwm_us`, `force_kgf`, `power_w`.
    pub table: PathBuf,
    /// ESC dead band, [low, high] (us): no thrust inside.
    pub dead_band_us: [f64; 2],
    /// PWM commanded for zero thrust (us).
    pub neutral_us: f64,
    /// Dead-zone compensation for very small thrusts.
    pub dead_zone: DeadZone,
}

/// A thruster's thrust, PWM and power relation, from a bench table.
#[derive(Clone, Debug, PartialEq)]
pub struct ThrusterModel {
    rows: Vec<TableRow>,
    dead_band_us: [f64; 2],
    neutral_us: f64,
    /// Dead-zone compensation used by [`ThrusterModel::compensate`].
    pub dead_zone: DeadZone,
    /// Index of the last reverse row with non-zero thrust.
    last_reverse: usize,
    /// Index of the first forward row with non-zero thrust.
    first_forward: usize,
}

impl ThrusterModelFile {
    /// Reads the table this section names, relative to `base_dir`.
    pub fn load(&self, base_dir: &Path) -> Result<ThrusterModel, GeometryError> {
        // The robot file's own keys first, so that their errors name that file, not the table.
        check_dead_band(self.dead_band_us, self.neutral_us).map_err(|message| {
            GeometryError::Parse {
                path: PathBuf::new(),
                message: format!("thruster_model.{message}"),
            }
        })?;
        let path = base_dir.join(&self.table);
        let text = crate::read_text_file(&path).map_err(|message| GeometryError::Io {
            path: path.clone(),
            message,
        })?;
        let rows = parse_table(&text).map_err(|message| GeometryError::Table {
            path: path.clone(),
            message,
        })?;
        ThrusterModel::new(rows, self.dead_band_us, self.neutral_us, self.dead_zone).map_err(
            |message| GeometryError::Table {
                path: path.clone(),
                message,
            },
        )
    }
}

/// Checks the dead band and the neutral PWM: finite, ordered, neutral inside.
fn check_dead_band([low, high]: [f64; 2], neutral_us: f64) -> Result<(), String> {
    // low == high is an ESC without a dead band.
    if !(low.is_finite() && high.is_finite() && low <= high) {
        return Err(format!(
            "dead_band_us [{low}, {high}] must be finite with low <= high"
        ));
    }
    if !(low <= neutral_us && neutral_us <= high) {
        return Err(format!(
            "neutral_us {neutral_us} is outside dead_band_us [{low}, {high}]"
        ));
    }
    Ok(())
}

/// Parses a CSV table with a header naming `pwm_us`, `force_kgf` and `power_w`.
pub fn parse_table(text: &str) -> Result<Vec<TableRow>, String> {
    // Spreadsheets often save CSV with a UTF-8 byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or("the table is empty")?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| {
        names
            .iter()
            .position(|n| *n == name)
            .ok_or(format!("the header has no column `{name}`"))
    };
    let (pwm, force, power) = (column("pwm_us")?, column("force_kgf")?, column("power_w")?);
    let mut rows = Vec::new();
    for (number, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let value = |k: usize| -> Result<f64, String> {
            let cell = cells
                .get(k)
                .ok_or(format!("line {}: too few cells", number + 1))?;
            cell.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or(format!("line {}: `{cell}` is not a number", number + 1))
        };
        let force_kgf = value(force)?;
        let thrust_n = force_kgf * STANDARD_GRAVITY_M_S2;
        if !thrust_n.is_finite() {
            return Err(format!(
                "line {}: force_kgf `{force_kgf}` overflows in newtons",
                number + 1
            ));
        }
        rows.push(TableRow {
            pwm_us: value(pwm)?,
            thrust_n,
            power_w: value(power)?,
        });
    }
    Ok(rows)
}

/// Linear interpolation of `y(x)` through `rows`, sorted so that `x` increases, clamped at
/// the ends; NaN for a NaN `x` (which no comparison would otherwise catch). Binary search:
/// the allocator calls this for every thruster at every sample.
fn interpolate(
    rows: &[TableRow],
    x: f64,
    x_of: impl Fn(&TableRow) -> f64,
    y_of: impl Fn(&TableRow) -> f64,
) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    let k = rows.partition_point(|r| x_of(r) < x);
    if k == 0 {
        return y_of(&rows[0]);
    }
    let Some(next) = rows.get(k) else {
        return y_of(&rows[k - 1]);
    };
    let previous = &rows[k - 1];
    let (x0, y0) = (x_of(previous), y_of(previous));
    y0 + (y_of(next) - y0) * (x - x0) / (x_of(next) - x0)
}

impl ThrusterModel {
    /// Builds the model from table rows sorted by PWM. Errors say what is wrong with the table.
    pub fn new(
        rows: Vec<TableRow>,
        dead_band_us: [f64; 2],
        neutral_us: f64,
        dead_zone: DeadZone,
    ) -> Result<Self, String> {
        if rows.len() < 2 {
            return Err("the table needs at least two rows".into());
        }
        if rows.windows(2).any(|w| w[1].pwm_us <= w[0].pwm_us) {
            return Err("pwm_us must strictly increase down the table".into());
        }
        if rows
            .iter()
            .any(|r| r.power_w < 0.0 || (r.thrust_n != 0.0 && r.power_w == 0.0))
        {
            return Err("power_w must be positive wherever thrust is non-zero".into());
        }
        check_dead_band(dead_band_us, neutral_us)?;
        let [low, high] = dead_band_us;
        let last_reverse = rows
            .iter()
            .rposition(|r| r.thrust_n < 0.0 && r.pwm_us < low)
            .ok_or("the table has no reverse thrust below the dead band")?;
        let first_forward = rows
            .iter()
            .position(|r| r.thrust_n > 0.0 && r.pwm_us > high)
            .ok_or("the table has no forward thrust above the dead band")?;
        let strictly_increasing =
            |side: &[TableRow]| side.windows(2).all(|w| w[1].thrust_n > w[0].thrust_n);
        if !strictly_increasing(&rows[..=last_reverse])
            || !strictly_increasing(&rows[first_forward..])
        {
            return Err("thrust must strictly increase with PWM outside the dead band".into());
        }
        if rows[last_reverse + 1..first_forward]
            .iter()
            .any(|r| r.thrust_n != 0.0)
        {
            return Err(format!(
                "the rows between the reverse side (below dead_band_us [{low}, {high}]) and \
                 the forward side (above it) must have zero thrust"
            ));
        }
        Ok(Self {
            rows,
            dead_band_us,
            neutral_us,
            dead_zone,
            last_reverse,
            first_forward,
        })
    }

    /// Largest forward thrust (N): the table's last row.
    pub fn max_thrust_n(&self) -> f64 {
        self.rows[self.rows.len() - 1].thrust_n
    }

    /// Largest reverse thrust (N, negative): the table's first row.
    pub fn min_thrust_n(&self) -> f64 {
        self.rows[0].thrust_n
    }

    /// Lowest and highest PWM of the table (us): the saturation range.
    pub fn pwm_range_us(&self) -> [f64; 2] {
        [self.rows[0].pwm_us, self.rows[self.rows.len() - 1].pwm_us]
    }

    /// The bench table's rows, sorted by PWM (SI units).
    pub fn rows(&self) -> &[TableRow] {
        &self.rows
    }

    /// Smallest producible thrust magnitude on each side (N): [reverse (negative), forward].
    pub fn smallest_thrust_n(&self) -> [f64; 2] {
        [
            self.rows[self.last_reverse].thrust_n,
            self.rows[self.first_forward].thrust_n,
        ]
    }

    /// The table rows with non-zero thrust of the same sign as `thrust_n` (sorted by
    /// increasing thrust).
    fn side(&self, thrust_n: f64) -> &[TableRow] {
        if thrust_n > 0.0 {
            &self.rows[self.first_forward..]
        } else {
            &self.rows[..=self.last_reverse]
        }
    }

    /// Thrust (N) at a pulse width (us); zero inside the dead band, saturated outside the table;
    /// NaN for NaN.
    pub fn thrust_n(&self, pwm_us: f64) -> f64 {
        let [low, high] = self.dead_band_us;
        if (low..=high).contains(&pwm_us) {
            return 0.0;
        }
        interpolate(&self.rows, pwm_us, |r| r.pwm_us, |r| r.thrust_n)
    }

    /// The thrust actually commanded for a demanded thrust: clamped to the table's range and
    /// with the dead-zone compensation applied to thrusts too small to produce; NaN for NaN.
    pub fn compensate(&self, thrust_n: f64) -> f64 {
        let [reverse, forward] = self.smallest_thrust_n();
        let t = thrust_n.clamp(self.min_thrust_n(), self.max_thrust_n());
        if t.is_nan() || t == 0.0 || t <= reverse || t >= forward {
            return t;
        }
        match self.dead_zone {
            DeadZone::RoundToZero => 0.0,
            DeadZone::RoundToMin if t > 0.0 => forward,
            DeadZone::RoundToMin => reverse,
        }
    }

    /// PWM (us) for a thrust (N): the inverse of [`ThrusterModel::thrust_n`] on each side of
    /// the dead band, after [`ThrusterModel::compensate`]; the neutral PWM for zero; NaN for NaN.
    pub fn pwm_us(&self, thrust_n: f64) -> f64 {
        let t = self.compensate(thrust_n);
        if t.is_nan() {
            t
        } else if t != 0.0 {
            interpolate(self.side(t), t, |r| r.thrust_n, |r| r.pwm_us)
        } else {
            self.neutral_us
        }
    }

    /// Summed electrical power (W) of several thrusters at the thrusts `thrusts_n` (N), each
    /// by [`ThrusterModel::power_w`].
    pub fn power_sum_w(&self, thrusts_n: &[f64]) -> f64 {
        thrusts_n.iter().map(|&t| self.power_w(t)).sum()
    }

    /// Electrical power (W) drawn at a thrust (N), interpolated in the table on the thrust's
    /// side; between zero and the smallest tabulated thrust it rises linearly from 0 W; NaN for
    /// NaN.
    pub fn power_w(&self, thrust_n: f64) -> f64 {
        let t = thrust_n.clamp(self.min_thrust_n(), self.max_thrust_n());
        let smallest = self.smallest_thrust_n()[usize::from(t > 0.0)];
        if t.abs() < smallest.abs() {
            // Below the table: linear from 0 W at zero thrust.
            let row = if t > 0.0 {
                self.first_forward
            } else {
                self.last_reverse
            };
            return self.rows[row].power_w * t / smallest;
        }
        interpolate(self.side(t), t, |r| r.thrust_n, |r| r.power_w)
    }
}
