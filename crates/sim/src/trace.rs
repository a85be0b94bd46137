//! A case's typed trace: one [`Sample`] per control sample, every quantity a named field
//! with its unit, and the per-thruster and per-joint series beside it. The CSV writer and
//! the figures both read it by field.

use std::io::Write as _;
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3, Vector6};

use crate::error::SimError;

/// One control sample of a case. The state is the one measured at the start of the sample.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// Time (s).
    pub t_s: f64,
    /// Position, NED (m).
    pub position_ned_m: Vector3<f64>,
    /// Attitude (NED from body).
    pub attitude: UnitQuaternion<f64>,
    /// ZYX Euler angles (roll, pitch, yaw) (deg).
    pub euler_deg: [f64; 3],
    /// Body linear velocity (u, v, w) (m/s).
    pub velocity_body_m_s: Vector3<f64>,
    /// Body angular velocity (p, q, r) (rad/s).
    pub omega_body_rad_s: Vector3<f64>,
    /// Reference position, NED (m).
    pub reference_ned_m: Vector3<f64>,
    /// Body-rate reference (rad/s).
    pub omega_ref_rad_s: Vector3<f64>,
    /// Tracking error (m).
    pub error_m: f64,
    /// Desired body wrench (N, N m), after the injected disturbances.
    pub wrench_desired: Vector6<f64>,
    /// Unallocated wrench, desired minus achieved (N, N m).
    pub residual: Vector6<f64>,
    /// Whether a thruster is at a thrust limit.
    pub saturated: bool,
    /// Active leg (legs missions; the last leg once all are done).
    pub leg: usize,
    /// Electrical power of all thrusters (W), from the bench table.
    pub power_w: f64,
    /// Running `sum ||F||^2 dt` (N^2 s).
    pub energy_criterion_n2_s: f64,
    /// Running electrical energy (Wh).
    pub electrical_energy_wh: f64,
}

impl Sample {
    /// The achieved body wrench (N, N m): desired minus residual.
    pub fn wrench_achieved(&self) -> Vector6<f64> {
        self.wrench_desired - self.residual
    }
}

/// The CSV columns of the desired wrench `w_d` (Fx, Fy, Fz in N, Tx, Ty, Tz in N m).
pub const DEMAND_COLUMNS: [&str; 6] = [
    "fx_d_n", "fy_d_n", "fz_d_n", "tx_d_n_m", "ty_d_n_m", "tz_d_n_m",
];
/// The CSV columns of the unmet demand `w_d - A(alpha) F`, in the same order.
pub const RESIDUAL_COLUMNS: [&str; 6] = [
    "fx_res_n",
    "fy_res_n",
    "fz_res_n",
    "tx_res_n_m",
    "ty_res_n_m",
    "tz_res_n_m",
];

/// A scalar CSV column read from a sample.
type Field = (&'static str, fn(&Sample) -> f64);

/// The CSV columns before the per-thruster ones, in file order.
const SAMPLE_FIELDS: [Field; 36] = [
    ("t_s", |s| s.t_s),
    ("x_m", |s| s.position_ned_m.x),
    ("y_m", |s| s.position_ned_m.y),
    ("z_m", |s| s.position_ned_m.z),
    ("qw", |s| s.attitude.w),
    ("qx", |s| s.attitude.i),
    ("qy", |s| s.attitude.j),
    ("qz", |s| s.attitude.k),
    ("roll_deg", |s| s.euler_deg[0]),
    ("pitch_deg", |s| s.euler_deg[1]),
    ("yaw_deg", |s| s.euler_deg[2]),
    ("u_m_s", |s| s.velocity_body_m_s.x),
    ("v_m_s", |s| s.velocity_body_m_s.y),
    ("w_m_s", |s| s.velocity_body_m_s.z),
    ("p_rad_s", |s| s.omega_body_rad_s.x),
    ("q_rad_s", |s| s.omega_body_rad_s.y),
    ("r_rad_s", |s| s.omega_body_rad_s.z),
    ("x_ref_m", |s| s.reference_ned_m.x),
    ("y_ref_m", |s| s.reference_ned_m.y),
    ("z_ref_m", |s| s.reference_ned_m.z),
    ("p_ref_rad_s", |s| s.omega_ref_rad_s.x),
    ("q_ref_rad_s", |s| s.omega_ref_rad_s.y),
    ("r_ref_rad_s", |s| s.omega_ref_rad_s.z),
    ("error_m", |s| s.error_m),
    ("fx_d_n", |s| s.wrench_desired[0]),
    ("fy_d_n", |s| s.wrench_desired[1]),
    ("fz_d_n", |s| s.wrench_desired[2]),
    ("tx_d_n_m", |s| s.wrench_desired[3]),
    ("ty_d_n_m", |s| s.wrench_desired[4]),
    ("tz_d_n_m", |s| s.wrench_desired[5]),
    ("fx_res_n", |s| s.residual[0]),
    ("fy_res_n", |s| s.residual[1]),
    ("fz_res_n", |s| s.residual[2]),
    ("tx_res_n_m", |s| s.residual[3]),
    ("ty_res_n_m", |s| s.residual[4]),
    ("tz_res_n_m", |s| s.residual[5]),
];

/// The CSV columns after the per-joint ones.
const TAIL_FIELDS: [Field; 5] = [
    ("saturated", |s| f64::from(u8::from(s.saturated))),
    ("leg", |s| s.leg as f64),
    ("power_w", |s| s.power_w),
    ("energy_criterion_n2_s", |s| s.energy_criterion_n2_s),
    ("electrical_energy_wh", |s| s.electrical_energy_wh),
];

/// Significant digits of the CSV numbers: far below any physical resolution here.
const CSV_DIGITS: usize = 9;

/// A case's samples with the thrusts, PWM and joint angles of each.
///
/// # Memory
/// [`Trace::with_capacity`] reserves every series; [`Trace::push`] then does not allocate
/// while the sample count stays within that capacity.
#[derive(Clone, Debug)]
pub struct Trace {
    thruster_labels: Vec<String>,
    joints: usize,
    samples: Vec<Sample>,
    thrust_n: Vec<f64>,
    pwm_us: Vec<f64>,
    alpha_cmd_rad: Vec<f64>,
    alpha_rad: Vec<f64>,
}

impl Trace {
    /// An empty trace for thrusters labelled `thruster_labels` (see
    /// [`crate::thruster_labels`]) and `joints` joints, with room for `samples` samples.
    pub fn with_capacity(thruster_labels: Vec<String>, joints: usize, samples: usize) -> Self {
        let m = thruster_labels.len();
        Self {
            thruster_labels,
            joints,
            samples: Vec::with_capacity(samples),
            thrust_n: Vec::with_capacity(samples * m),
            pwm_us: Vec::with_capacity(samples * m),
            alpha_cmd_rad: Vec::with_capacity(samples * joints),
            alpha_rad: Vec::with_capacity(samples * joints),
        }
    }

    /// Appends one sample with its thrusts (N) and PWM (us), one per thruster, and its
    /// commanded and reached joint angles (rad), one per joint.
    ///
    /// # Panics
    /// If a slice does not have one value per thruster or joint (a programming error).
    pub fn push(
        &mut self,
        sample: Sample,
        thrust_n: &[f64],
        pwm_us: &[f64],
        alpha_cmd_rad: &[f64],
        alpha_rad: &[f64],
    ) {
        let m = self.thruster_labels.len();
        assert!(
            thrust_n.len() == m && pwm_us.len() == m,
            "one value per thruster"
        );
        assert!(
            alpha_cmd_rad.len() == self.joints && alpha_rad.len() == self.joints,
            "one angle per joint"
        );
        self.samples.push(sample);
        self.thrust_n.extend_from_slice(thrust_n);
        self.pwm_us.extend_from_slice(pwm_us);
        self.alpha_cmd_rad.extend_from_slice(alpha_cmd_rad);
        self.alpha_rad.extend_from_slice(alpha_rad);
    }

    /// The samples, in time order.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// `true` when no sample was pushed.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// `f` of every sample, in time order (e.g. `trace.series(|s| s.error_m)`).
    pub fn series(&self, f: impl Fn(&Sample) -> f64) -> Vec<f64> {
        self.samples.iter().map(f).collect()
    }

    /// The angle reached by joint `j` at every sample (deg).
    pub fn alpha_deg(&self, j: usize) -> Vec<f64> {
        (0..self.len())
            .map(|k| self.alpha_rad(k)[j].to_degrees())
            .collect()
    }

    /// The thruster labels of the CSV columns.
    pub fn thruster_labels(&self) -> &[String] {
        &self.thruster_labels
    }

    /// Allocated thrusts of sample `k` (N), one per thruster.
    pub fn thrust_n(&self, k: usize) -> &[f64] {
        let m = self.thruster_labels.len();
        &self.thrust_n[k * m..(k + 1) * m]
    }

    /// PWM of sample `k` (us), one per thruster.
    pub fn pwm_us(&self, k: usize) -> &[f64] {
        let m = self.thruster_labels.len();
        &self.pwm_us[k * m..(k + 1) * m]
    }

    /// Joint angles the allocator commanded at sample `k` (rad).
    pub fn alpha_cmd_rad(&self, k: usize) -> &[f64] {
        &self.alpha_cmd_rad[k * self.joints..(k + 1) * self.joints]
    }

    /// Joint angles reached at sample `k` (rad).
    pub fn alpha_rad(&self, k: usize) -> &[f64] {
        &self.alpha_rad[k * self.joints..(k + 1) * self.joints]
    }

    /// The CSV header: the sample's fields, `thrust_NAME_n` and `pwm_NAME_us` per thruster,
    /// `alpha_cmd_J_deg` and `alpha_J_deg` per joint, then the running totals.
    pub fn column_names(&self) -> Vec<String> {
        let mut names: Vec<String> = SAMPLE_FIELDS.iter().map(|(n, _)| n.to_string()).collect();
        names.extend(self.thruster_labels.iter().map(|t| format!("thrust_{t}_n")));
        names.extend(self.thruster_labels.iter().map(|t| format!("pwm_{t}_us")));
        names.extend((1..=self.joints).map(|j| format!("alpha_cmd_{j}_deg")));
        names.extend((1..=self.joints).map(|j| format!("alpha_{j}_deg")));
        names.extend(TAIL_FIELDS.iter().map(|(n, _)| n.to_string()));
        names
    }

    /// Writes the trace as CSV (the header of [`Trace::column_names`], then one line per
    /// sample), streaming: a long run is not held twice in memory.
    pub fn write_csv(&self, path: &Path) -> Result<(), SimError> {
        let io = |e: std::io::Error| SimError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "{}", self.column_names().join(",")).map_err(io)?;
        let mut line = String::new();
        for (k, sample) in self.samples.iter().enumerate() {
            line.clear();
            let degrees = |rad: &[f64]| rad.iter().map(|a| a.to_degrees()).collect::<Vec<_>>();
            let values = SAMPLE_FIELDS
                .iter()
                .map(|(_, field)| field(sample))
                .chain(self.thrust_n(k).iter().copied())
                .chain(self.pwm_us(k).iter().copied())
                .chain(degrees(self.alpha_cmd_rad(k)))
                .chain(degrees(self.alpha_rad(k)))
                .chain(TAIL_FIELDS.iter().map(|(_, field)| field(sample)));
            for (i, v) in values.enumerate() {
                if i > 0 {
                    line.push(',');
                }
                line.push_str(&crate::log::csv_number(v, CSV_DIGITS));
            }
            writeln!(out, "{line}").map_err(io)?;
        }
        out.flush().map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64) -> Sample {
        Sample {
            t_s,
            position_ned_m: Vector3::new(1.0, 2.0, 3.0),
            attitude: UnitQuaternion::identity(),
            euler_deg: [0.0; 3],
            velocity_body_m_s: Vector3::zeros(),
            omega_body_rad_s: Vector3::zeros(),
            reference_ned_m: Vector3::zeros(),
            omega_ref_rad_s: Vector3::zeros(),
            error_m: 0.5,
            wrench_desired: Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0),
            residual: Vector6::repeat(0.25),
            saturated: true,
            leg: 2,
            power_w: 7.0,
            energy_criterion_n2_s: 8.0,
            electrical_energy_wh: 9.0,
        }
    }

    /// The named columns other crates read (the oracle) are the ones written.
    #[test]
    fn demand_and_residual_columns_are_the_written_ones() {
        let names: Vec<&str> = SAMPLE_FIELDS.iter().map(|(n, _)| *n).collect();
        let at = |c: &str| names.iter().position(|n| *n == c).expect(c);
        for (k, c) in DEMAND_COLUMNS.iter().enumerate() {
            assert_eq!(at(c), at(DEMAND_COLUMNS[0]) + k);
            assert_eq!(field(c)(&sample(0.0)), sample(0.0).wrench_desired[k]);
        }
        for (k, c) in RESIDUAL_COLUMNS.iter().enumerate() {
            assert_eq!(field(c)(&sample(0.0)), sample(0.0).residual[k]);
        }
    }

    fn field(name: &str) -> fn(&Sample) -> f64 {
        SAMPLE_FIELDS
            .iter()
            .chain(&TAIL_FIELDS)
            .find(|(n, _)| *n == name)
            .expect(name)
            .1
    }

    #[test]
    fn csv_has_one_value_per_column_in_header_order() {
        let mut trace = Trace::with_capacity(vec!["1".into(), "aft".into()], 1, 2);
        trace.push(
            sample(0.0),
            &[1.5, -2.0],
            &[1600.0, 1400.0],
            &[0.5],
            &[0.25],
        );
        trace.push(sample(0.1), &[0.0, 0.0], &[1500.0, 1500.0], &[0.5], &[0.5]);
        let dir = std::env::temp_dir().join(format!("rauv-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("case.csv");
        trace.write_csv(&path).unwrap();
        let back = crate::Log::read_csv(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back.names(), trace.column_names().as_slice());
        assert_eq!(back.column("thrust_aft_n"), Some(&[-2.0, 0.0][..]));
        assert_eq!(back.column("pwm_1_us"), Some(&[1600.0, 1500.0][..]));
        let deg = |r: f64| (r.to_degrees() * 1e6).round() / 1e6;
        let cmd: Vec<f64> = back
            .column("alpha_cmd_1_deg")
            .unwrap()
            .iter()
            .map(|d| deg(d.to_radians()))
            .collect();
        assert_eq!(cmd, [deg(0.5), deg(0.5)]);
        assert_eq!(back.column("t_s"), Some(&[0.0, 0.1][..]));
        assert_eq!(back.column("saturated"), Some(&[1.0, 1.0][..]));
        assert_eq!(back.column("leg"), Some(&[2.0, 2.0][..]));
        assert_eq!(back.column("electrical_energy_wh"), Some(&[9.0, 9.0][..]));
        assert_eq!(back.column("z_m"), Some(&[3.0, 3.0][..]));
    }
}
