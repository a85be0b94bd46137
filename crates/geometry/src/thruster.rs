//! Thruster model from a bench table: thrust(PWM), its monotone inverse, dead zone, power.
//!
//! The table gives thrust and electrical power at PWM steps. Between rows we interpolate
//! linearly. The ESC's dead band gives no thrust; the inverse maps each side of the dead band
//! separately, which is monotone because the table's thrust strictly increases with PWM
//! outside it (checked on load).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{GeometryError, ThrusterError};

/// Standard gravity (m/s^2), the kgf -> N factor of the bench table (ISO 80000-3).
const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// The Blue Robotics T200 bench table at 16 V (public performance data, see the crate README),
/// as in the project's `scenarios/thrusters/t200-16v.csv`.
const T200_16V_CSV: &str = include_str!("../data/t200-16v.csv");

/// The T200's ESC dead band (us): no thrust inside.
const T200_DEAD_BAND_US: [f64; 2] = [1475.0, 1525.0];

/// The T200's neutral pulse width (us): zero thrust.
const T200_NEUTRAL_US: f64 = 1500.0;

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
    /// Index of the last reverse row with non-zero thrust; `None` for a forward-only thruster.
    last_reverse: Option<usize>,
    /// Index of the first forward row with non-zero thrust; `None` for a reverse-only thruster.
    first_forward: Option<usize>,
    /// Smallest producible thrust on each side (N): [reverse (<= 0), forward (>= 0)].
    smallest_n: [f64; 2],
}

impl ThrusterModelFile {
    /// Reads the table this section names, relative to `base_dir`.
    pub fn load(&self, base_dir: &Path) -> Result<ThrusterModel, GeometryError> {
        // The robot file's own keys first, so that their errors name that file, not the table.
        check_dead_band(self.dead_band_us, self.neutral_us).map_err(|reason| {
            GeometryError::Parse {
                path: PathBuf::new(),
                message: format!("thruster_model.{reason}"),
            }
        })?;
        let path = base_dir.join(&self.table);
        let text = crate::read_text_file(&path).map_err(|message| GeometryError::Io {
            path: path.clone(),
            message,
        })?;
        let table = |reason| GeometryError::Table {
            path: path.clone(),
            reason,
        };
        let rows = parse_table(&text).map_err(table)?;
        ThrusterModel::new(rows, self.dead_band_us, self.neutral_us, self.dead_zone).map_err(table)
    }
}

/// Checks the dead band and the neutral PWM: finite, ordered, neutral inside.
fn check_dead_band([low, high]: [f64; 2], neutral_us: f64) -> Result<(), ThrusterError> {
    // low == high is an ESC without a dead band.
    if !(low.is_finite() && high.is_finite() && low <= high) {
        return Err(ThrusterError::DeadBand { low, high });
    }
    if !(low <= neutral_us && neutral_us <= high) {
        return Err(ThrusterError::Neutral {
            neutral_us,
            low,
            high,
        });
    }
    Ok(())
}

/// Parses a CSV table with a header naming `pwm_us`, `force_kgf` and `power_w`.
pub fn parse_table(text: &str) -> Result<Vec<TableRow>, ThrusterError> {
    // Spreadsheets often save CSV with a UTF-8 byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or(ThrusterError::Empty)?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &'static str| {
        names
            .iter()
            .position(|n| *n == name)
            .ok_or(ThrusterError::MissingColumn(name))
    };
    let (pwm, force, power) = (column("pwm_us")?, column("force_kgf")?, column("power_w")?);
    let mut rows = Vec::new();
    for (number, line) in lines {
        let line_number = number + 1;
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let value = |k: usize| -> Result<f64, ThrusterError> {
            let cell = cells
                .get(k)
                .ok_or(ThrusterError::TooFewCells { line: line_number })?;
            cell.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| ThrusterError::NotANumber {
                    line: line_number,
                    cell: (*cell).to_string(),
                })
        };
        let force_kgf = value(force)?;
        let thrust_n = force_kgf * STANDARD_GRAVITY_M_S2;
        if !thrust_n.is_finite() {
            return Err(ThrusterError::ForceOverflow {
                line: line_number,
                force_kgf,
            });
        }
        rows.push(TableRow {
            pwm_us: value(pwm)?,
            thrust_n,
            power_w: value(power)?,
        });
    }
    Ok(rows)
}

/// The smallest thrust (N) that the side whose tabulated thrust nearest the dead band is
/// row `k` can produce; `neighbour` is the row next to `k` towards the dead band and `edge_us`
/// that side's dead-band edge.
///
/// A zero-thrust row beyond the edge is a measured stall: the thruster does not turn there,
/// and a thrust below row `k`'s, which only the interpolation between that stall and row `k`
/// would give, is not producible reliably (Ropars et al. 2015). Without such a row the table
/// does not say that the thruster stalls outside the dead band: the thrust is the table's,
/// interpolated, down to the edge (zero without a dead band, so a table of two rows, -40 N
/// and +40 N, has no dead zone).
fn smallest_on_side(rows: &[TableRow], k: usize, neighbour: usize, edge_us: f64) -> f64 {
    let stall = rows.get(neighbour).is_some_and(|n| {
        n.thrust_n == 0.0 && (n.pwm_us - edge_us) * (rows[k].pwm_us - edge_us) > 0.0
    });
    if stall {
        rows[k].thrust_n
    } else {
        interpolate(rows, edge_us, |r| r.pwm_us, |r| r.thrust_n)
    }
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
    /// The Blue Robotics T200 at 16 V, from the bench table embedded in this crate (the
    /// table the project's robot files name): -39.9 N to +51.5 N, dead band 1475..1525 us
    /// around a neutral 1500 us.
    pub fn t200_16v(dead_zone: DeadZone) -> Self {
        let rows = parse_table(T200_16V_CSV).expect("the embedded T200 table parses");
        Self::new(rows, T200_DEAD_BAND_US, T200_NEUTRAL_US, dead_zone)
            .expect("the embedded T200 table is a valid model")
    }

    /// Builds the model from table rows sorted by PWM. Errors say what is wrong with the table.
    ///
    /// A table may have thrust on one side of the dead band only (a forward-only or a
    /// reverse-only thruster): the missing side's thrust limit is then zero.
    pub fn new(
        rows: Vec<TableRow>,
        dead_band_us: [f64; 2],
        neutral_us: f64,
        dead_zone: DeadZone,
    ) -> Result<Self, ThrusterError> {
        if rows.len() < 2 {
            return Err(ThrusterError::TooFewRows);
        }
        if let Some(k) = rows.windows(2).position(|w| w[1].pwm_us <= w[0].pwm_us) {
            return Err(ThrusterError::PwmNotIncreasing { row: k + 1 });
        }
        if let Some(row) = rows
            .iter()
            .position(|r| r.power_w < 0.0 || (r.thrust_n != 0.0 && r.power_w == 0.0))
        {
            return Err(ThrusterError::Power { row });
        }
        check_dead_band(dead_band_us, neutral_us)?;
        let [low, high] = dead_band_us;
        let last_reverse = rows
            .iter()
            .rposition(|r| r.thrust_n < 0.0 && r.pwm_us < low);
        let first_forward = rows
            .iter()
            .position(|r| r.thrust_n > 0.0 && r.pwm_us > high);
        if last_reverse.is_none() && first_forward.is_none() {
            return Err(ThrusterError::NoThrust { low, high });
        }
        let strictly_increasing =
            |side: &[TableRow]| side.windows(2).all(|w| w[1].thrust_n > w[0].thrust_n);
        let reverse_end = last_reverse.map_or(0, |k| k + 1);
        let forward_start = first_forward.unwrap_or(rows.len());
        if !strictly_increasing(&rows[..reverse_end])
            || !strictly_increasing(&rows[forward_start..])
        {
            return Err(ThrusterError::NotMonotone);
        }
        if reverse_end > forward_start
            || rows[reverse_end..forward_start]
                .iter()
                .any(|r| r.thrust_n != 0.0)
        {
            return Err(ThrusterError::ThrustInDeadBand { low, high });
        }
        let smallest_n = [
            last_reverse.map_or(0.0, |k| smallest_on_side(&rows, k, k + 1, low).min(0.0)),
            first_forward.map_or(0.0, |k| {
                smallest_on_side(&rows, k, k.wrapping_sub(1), high).max(0.0)
            }),
        ];
        Ok(Self {
            rows,
            dead_band_us,
            neutral_us,
            dead_zone,
            last_reverse,
            first_forward,
            smallest_n,
        })
    }

    /// Largest forward thrust (N): the table's last row (zero for a reverse-only thruster).
    pub fn max_thrust_n(&self) -> f64 {
        self.rows[self.rows.len() - 1].thrust_n.max(0.0)
    }

    /// Largest reverse thrust (N, negative): the table's first row (zero for a forward-only
    /// thruster).
    pub fn min_thrust_n(&self) -> f64 {
        self.rows[0].thrust_n.min(0.0)
    }

    /// Lowest and highest PWM of the table (us): the saturation range.
    pub fn pwm_range_us(&self) -> [f64; 2] {
        [self.rows[0].pwm_us, self.rows[self.rows.len() - 1].pwm_us]
    }

    /// The bench table's rows, sorted by PWM (SI units).
    pub fn rows(&self) -> &[TableRow] {
        &self.rows
    }

    /// Smallest producible thrust magnitude on each side (N): [reverse (<= 0), forward (>= 0)].
    ///
    /// A non-zero thrust between the two cannot be produced: it is the dead zone that
    /// [`ThrusterModel::compensate`] rounds. Where the table has a zero-thrust row beyond the
    /// dead band (a measured stall, as the T200's 1472 and 1528 us rows), the side's smallest
    /// tabulated non-zero thrust; otherwise the table's thrust at the dead-band edge, so a
    /// table that crosses zero without a stall (no dead band) has no dead zone. Zero on a side
    /// without thrust.
    pub fn smallest_thrust_n(&self) -> [f64; 2] {
        self.smallest_n
    }

    /// The tabulated rows with non-zero thrust of the same sign as `thrust_n` (sorted by
    /// increasing thrust); empty if the thruster has no thrust of that sign.
    fn side(&self, thrust_n: f64) -> &[TableRow] {
        match (thrust_n > 0.0, self.first_forward, self.last_reverse) {
            (true, Some(k), _) => &self.rows[k..],
            (false, _, Some(k)) => &self.rows[..=k],
            _ => &[],
        }
    }

    /// [`ThrusterModel::side`] with the row next to it towards the dead band, through which
    /// the table interpolates thrusts below the side's first tabulated one.
    fn side_to_dead_band(&self, thrust_n: f64) -> &[TableRow] {
        match (thrust_n > 0.0, self.first_forward, self.last_reverse) {
            (true, Some(k), _) => &self.rows[k.saturating_sub(1)..],
            (false, _, Some(k)) => &self.rows[..(k + 2).min(self.rows.len())],
            _ => &[],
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
            interpolate(self.side_to_dead_band(t), t, |r| r.thrust_n, |r| r.pwm_us)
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
        let side = self.side(t);
        // Nearest the dead band: the first forward row, the last reverse one.
        let nearest = if t > 0.0 { side.first() } else { side.last() };
        match nearest {
            None => 0.0 * t,
            Some(row) if t.abs() < row.thrust_n.abs() => {
                // Below the table: linear from 0 W at zero thrust.
                row.power_w * t / row.thrust_n
            }
            Some(_) => interpolate(side, t, |r| r.thrust_n, |r| r.power_w),
        }
    }
}
