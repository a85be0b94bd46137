//! Thruster models: thrust limits and a dead zone, from a bench table or given directly.
//!
//! A [`ThrusterModel`] is either a bench table (thrust(PWM), its monotone inverse, dead zone
//! and power, [`ThrusterModel::new`]) or plain limits with an optional dead zone
//! ([`ThrusterModel::limits`], [`ThrusterModel::limits_with_dead_zone`]) for a vehicle
//! without bench data. Both give the limits, the dead zone and its compensation that the
//! allocator uses; PWM and power exist only with a table (`None` without).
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

/// The thruster model section of a robot file, and a thruster's own limits in its
/// `[[thrusters]]` entry: a bench table (`table`, `dead_band_us`, `neutral_us`, `dead_zone`)
/// or limits (`thrust_range_n`, optionally `dead_zone_n` with `dead_zone`).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ThrusterModelFile {
    /// CSV bench table, relative to the robot file; columns `pwm_us`, `force_kgf`, `power_w`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) table: Option<PathBuf>,
    /// ESC dead band, [low, high] (us): no thrust inside (table form).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) dead_band_us: Option<[f64; 2]>,
    /// PWM commanded for zero thrust (us) (table form).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) neutral_us: Option<f64>,
    /// [min, max] thrust (N) (limits form).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) thrust_range_n: Option<[f64; 2]>,
    /// Smallest producible thrust [reverse, forward] (N) (limits form).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) dead_zone_n: Option<[f64; 2]>,
    /// Dead-zone compensation for very small thrusts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) dead_zone: Option<DeadZone>,
}

/// A thruster model key of a robot file that is missing, out of place or out of range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct ModelKeyError {
    pub(crate) key: &'static str,
    pub(crate) reason: String,
}

fn key_error(key: &'static str, reason: impl Into<String>) -> ModelKeyError {
    ModelKeyError {
        key,
        reason: reason.into(),
    }
}

/// A thruster's thrust limits and dead zone, and with a bench table its PWM and power.
#[derive(Clone, Debug, PartialEq)]
pub struct ThrusterModel {
    /// Thrust limits (N): [reverse (<= 0), forward (>= 0)].
    range_n: [f64; 2],
    /// Smallest producible thrust on each side (N): [reverse (<= 0), forward (>= 0)].
    smallest_n: [f64; 2],
    /// Dead-zone compensation used by [`ThrusterModel::compensate`].
    dead_zone: DeadZone,
    /// The bench table, for PWM and power; `None` for a model of limits only.
    table: Option<BenchTable>,
}

/// A bench table with the dead band it was measured with.
#[derive(Clone, Debug, PartialEq)]
struct BenchTable {
    rows: Vec<TableRow>,
    dead_band_us: [f64; 2],
    neutral_us: f64,
    /// Index of the last reverse row with non-zero thrust; `None` for a forward-only thruster.
    last_reverse: Option<usize>,
    /// Index of the first forward row with non-zero thrust; `None` for a reverse-only thruster.
    first_forward: Option<usize>,
}

impl ThrusterModelFile {
    /// Whether any key is given (an entry of `[[thrusters]]` without one uses the default).
    pub(crate) fn is_empty(&self) -> bool {
        self.table.is_none()
            && self.dead_band_us.is_none()
            && self.neutral_us.is_none()
            && self.thrust_range_n.is_none()
            && self.dead_zone_n.is_none()
            && self.dead_zone.is_none()
    }

    /// The model these keys give, a table read relative to `base_dir` (`Ok(Err(..))` for a
    /// key error, which the caller names by section; `Err` for the table's own errors).
    pub(crate) fn load(
        &self,
        base_dir: &Path,
    ) -> Result<Result<ThrusterModel, ModelKeyError>, GeometryError> {
        match (&self.table, self.thrust_range_n) {
            (Some(_), Some(_)) => Ok(Err(key_error(
                "thrust_range_n",
                "give either `table` (a bench table) or `thrust_range_n` (limits), not both",
            ))),
            (None, None) => Ok(Err(key_error(
                "thrust_range_n",
                "missing: give `thrust_range_n` (limits) or `table` (a bench table)",
            ))),
            (None, Some(range)) => Ok(self.limits(range)),
            (Some(table), None) => self.table(table, base_dir),
        }
    }

    /// The limits form: no table keys; `dead_zone_n` and `dead_zone` together or not at all.
    fn limits(&self, [min, max]: [f64; 2]) -> Result<ThrusterModel, ModelKeyError> {
        for (key, given) in [
            ("dead_band_us", self.dead_band_us.is_some()),
            ("neutral_us", self.neutral_us.is_some()),
        ] {
            if given {
                return Err(key_error(
                    key,
                    "belongs to a bench table, not to `thrust_range_n`",
                ));
            }
        }
        let model = match (self.dead_zone_n, self.dead_zone) {
            (None, None) => ThrusterModel::limits(min, max),
            (Some(smallest), Some(rounding)) => {
                ThrusterModel::limits_with_dead_zone(min, max, smallest, rounding)
            }
            (Some(_), None) => {
                return Err(key_error("dead_zone", "missing: `dead_zone_n` needs it"))
            }
            (None, Some(_)) => {
                return Err(key_error(
                    "dead_zone_n",
                    "missing: `dead_zone` rounds the thrusts inside `dead_zone_n`",
                ))
            }
        };
        model.map_err(|e| {
            let key = match e {
                ThrusterError::DeadZoneRange { .. } => "dead_zone_n",
                _ => "thrust_range_n",
            };
            key_error(key, e.to_string())
        })
    }

    /// The table form: every table key, none of the limits form's.
    fn table(
        &self,
        table: &Path,
        base_dir: &Path,
    ) -> Result<Result<ThrusterModel, ModelKeyError>, GeometryError> {
        if self.dead_zone_n.is_some() {
            return Ok(Err(key_error(
                "dead_zone_n",
                "a bench table gives its own dead zone; `dead_zone_n` goes with `thrust_range_n`",
            )));
        }
        let missing = |key| Ok(Err(key_error(key, "missing (needed with `table`)")));
        let Some(dead_band_us) = self.dead_band_us else {
            return missing("dead_band_us");
        };
        let Some(neutral_us) = self.neutral_us else {
            return missing("neutral_us");
        };
        let Some(dead_zone) = self.dead_zone else {
            return missing("dead_zone");
        };
        // The robot file's own keys first, so that their errors name that file, not the table.
        if let Err(reason) = check_dead_band(dead_band_us, neutral_us) {
            let key = match reason {
                ThrusterError::Neutral { .. } => "neutral_us",
                _ => "dead_band_us",
            };
            return Ok(Err(key_error(key, reason.to_string())));
        }
        let path = base_dir.join(table);
        let text = crate::read_text_file(&path).map_err(|message| GeometryError::Io {
            path: path.clone(),
            message,
        })?;
        let table = |reason| GeometryError::Table {
            path: path.clone(),
            reason,
        };
        let rows = parse_table(&text).map_err(table)?;
        ThrusterModel::new(rows, dead_band_us, neutral_us, dead_zone)
            .map(Ok)
            .map_err(table)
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
        let range_n = [
            rows[0].thrust_n.min(0.0),
            rows[rows.len() - 1].thrust_n.max(0.0),
        ];
        Ok(Self {
            range_n,
            smallest_n,
            dead_zone,
            table: Some(BenchTable {
                rows,
                dead_band_us,
                neutral_us,
                last_reverse,
                first_forward,
            }),
        })
    }

    /// A thruster known by its limits only (N): `min_thrust_n <= 0 <= max_thrust_n`, not both
    /// zero, and no dead zone (every thrust in the range is producible). No PWM or power.
    ///
    /// # Errors
    /// [`ThrusterError::ThrustRange`] for a non-finite or misordered range.
    pub fn limits(min_thrust_n: f64, max_thrust_n: f64) -> Result<Self, ThrusterError> {
        Self::limits_with_dead_zone(
            min_thrust_n,
            max_thrust_n,
            [0.0, 0.0],
            DeadZone::RoundToZero,
        )
    }

    /// [`ThrusterModel::limits`] with a dead zone: `smallest_n = [reverse, forward]` (N) are
    /// the smallest producible thrusts on each side, `min_thrust_n < reverse <= 0 <= forward
    /// < max_thrust_n` on a side with thrust (zero on a side without), and `dead_zone` says
    /// what [`ThrusterModel::compensate`] does with a thrust between them.
    ///
    /// # Errors
    /// [`ThrusterError::ThrustRange`] as [`ThrusterModel::limits`];
    /// [`ThrusterError::DeadZoneRange`] for a dead zone that is not inside the range.
    pub fn limits_with_dead_zone(
        min_thrust_n: f64,
        max_thrust_n: f64,
        smallest_n: [f64; 2],
        dead_zone: DeadZone,
    ) -> Result<Self, ThrusterError> {
        let (min, max) = (min_thrust_n, max_thrust_n);
        // (Written so that NaN fails too.)
        if !(min.is_finite() && max.is_finite() && min <= 0.0 && 0.0 <= max && min < max) {
            return Err(ThrusterError::ThrustRange {
                min_n: min,
                max_n: max,
            });
        }
        let [reverse, forward] = smallest_n;
        // Strictly inside a side with thrust: a dead zone reaching the limit would leave that
        // side no producible thrust but the limit itself.
        let side_ok = |small: f64, limit: f64| {
            small.is_finite()
                && small.abs() <= limit.abs()
                && (small == 0.0 || small.abs() < limit.abs())
        };
        if !(reverse <= 0.0 && forward >= 0.0 && side_ok(reverse, min) && side_ok(forward, max)) {
            return Err(ThrusterError::DeadZoneRange {
                reverse_n: reverse,
                forward_n: forward,
                min_n: min,
                max_n: max,
            });
        }
        Ok(Self {
            range_n: [min, max],
            // -0.0 reads as 0 everywhere, but a negative zero would print as "-0".
            smallest_n: [reverse + 0.0, forward + 0.0],
            dead_zone,
            table: None,
        })
    }

    /// The same model with the other rounding of its dead zone.
    pub fn with_dead_zone(self, dead_zone: DeadZone) -> Self {
        Self { dead_zone, ..self }
    }

    /// What [`ThrusterModel::compensate`] does with a thrust inside the dead zone.
    pub fn dead_zone(&self) -> DeadZone {
        self.dead_zone
    }

    /// Whether the model has a bench table (and so PWM and power).
    pub fn has_table(&self) -> bool {
        self.table.is_some()
    }

    /// Largest forward thrust (N): the table's last row, or the limit given (zero for a
    /// reverse-only thruster).
    pub fn max_thrust_n(&self) -> f64 {
        self.range_n[1]
    }

    /// Largest reverse thrust (N, negative): the table's first row, or the limit given (zero
    /// for a forward-only thruster).
    pub fn min_thrust_n(&self) -> f64 {
        self.range_n[0]
    }

    /// Lowest and highest PWM of the table (us): the saturation range; `None` without a table.
    pub fn pwm_range_us(&self) -> Option<[f64; 2]> {
        let rows = &self.table.as_ref()?.rows;
        Some([rows[0].pwm_us, rows[rows.len() - 1].pwm_us])
    }

    /// The bench table's rows, sorted by PWM (SI units); `None` without a table.
    pub fn rows(&self) -> Option<&[TableRow]> {
        self.table.as_ref().map(|t| t.rows.as_slice())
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

    /// Thrust (N) at a pulse width (us); zero inside the dead band, saturated outside the table;
    /// NaN for NaN; `None` without a table.
    pub fn thrust_n(&self, pwm_us: f64) -> Option<f64> {
        let table = self.table.as_ref()?;
        let [low, high] = table.dead_band_us;
        if (low..=high).contains(&pwm_us) {
            return Some(0.0);
        }
        Some(interpolate(
            &table.rows,
            pwm_us,
            |r| r.pwm_us,
            |r| r.thrust_n,
        ))
    }

    /// The thrust actually commanded for a demanded thrust: clamped to the range and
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
    /// the dead band, after [`ThrusterModel::compensate`]; the neutral PWM for zero; NaN for NaN;
    /// `None` without a table.
    pub fn pwm_us(&self, thrust_n: f64) -> Option<f64> {
        let table = self.table.as_ref()?;
        let t = self.compensate(thrust_n);
        Some(if t.is_nan() {
            t
        } else if t != 0.0 {
            interpolate(table.side_to_dead_band(t), t, |r| r.thrust_n, |r| r.pwm_us)
        } else {
            table.neutral_us
        })
    }

    /// Electrical power (W) drawn at a thrust (N), interpolated in the table on the thrust's
    /// side; between zero and the smallest tabulated thrust it rises linearly from 0 W; NaN for
    /// NaN; `None` without a table.
    pub fn power_w(&self, thrust_n: f64) -> Option<f64> {
        let table = self.table.as_ref()?;
        let t = thrust_n.clamp(self.min_thrust_n(), self.max_thrust_n());
        let side = table.side(t);
        // Nearest the dead band: the first forward row, the last reverse one.
        let nearest = if t > 0.0 { side.first() } else { side.last() };
        Some(match nearest {
            None => 0.0 * t,
            Some(row) if t.abs() < row.thrust_n.abs() => {
                // Below the table: linear from 0 W at zero thrust.
                row.power_w * t / row.thrust_n
            }
            Some(_) => interpolate(side, t, |r| r.thrust_n, |r| r.power_w),
        })
    }
}

impl BenchTable {
    /// The tabulated rows with non-zero thrust of the same sign as `thrust_n` (sorted by
    /// increasing thrust); empty if the thruster has no thrust of that sign.
    fn side(&self, thrust_n: f64) -> &[TableRow] {
        match (thrust_n > 0.0, self.first_forward, self.last_reverse) {
            (true, Some(k), _) => &self.rows[k..],
            (false, _, Some(k)) => &self.rows[..=k],
            _ => &[],
        }
    }

    /// [`BenchTable::side`] with the row next to it towards the dead band, through which
    /// the table interpolates thrusts below the side's first tabulated one.
    fn side_to_dead_band(&self, thrust_n: f64) -> &[TableRow] {
        match (thrust_n > 0.0, self.first_forward, self.last_reverse) {
            (true, Some(k), _) => &self.rows[k.saturating_sub(1)..],
            (false, _, Some(k)) => &self.rows[..(k + 2).min(self.rows.len())],
            _ => &[],
        }
    }
}
