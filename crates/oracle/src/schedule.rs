//! A priced schedule: angles, thrusts and what they cost.

use rauv_geometry::Robot;

use crate::stage::{Priced, WRENCH};

/// Joint angles and thrusts for every sample of a demand sequence, with their cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    joints: usize,
    thrusters: usize,
    /// Angles, `samples x joints`, sample-major (rad).
    pub alpha_rad: Vec<f64>,
    /// Thrusts, `samples x thrusters`, sample-major (N): the exact optimum of eq. (15) at
    /// each sample's angles (no dead zone).
    pub forces_n: Vec<f64>,
    /// Unmet demand `w - A(alpha) F`, `samples x 6` (N, N m).
    pub residual: Vec<f64>,
    /// `sum_k dt (||W_F F_k||^2 + ||W_B (A F_k - w_k)||^2)` (N^2 s): what the oracle
    /// minimises, the allocator's per-sample objective summed over the mission.
    pub objective_n2_s: f64,
    /// The simulator's energy criterion `sum_k dt ||F_k||^2` (N^2 s).
    pub energy_criterion_n2_s: f64,
}

impl Schedule {
    pub(crate) fn new(robot: &Robot, demands: &[[f64; WRENCH]], dt_s: f64, p: Priced) -> Self {
        let (joints, thrusters) = (robot.joint_count(), robot.thruster_count());
        let mut residual = Vec::with_capacity(demands.len() * WRENCH);
        for (k, w) in demands.iter().enumerate() {
            let a = robot.configuration_matrix(&p.alpha[k * joints..(k + 1) * joints]);
            let f = &p.forces[k * thrusters..(k + 1) * thrusters];
            for (r, wr) in w.iter().enumerate() {
                let made: f64 = (0..thrusters).map(|i| a[(r, i)] * f[i]).sum();
                residual.push(wr - made);
            }
        }
        let energy: f64 = p.forces.iter().map(|f| f * f).sum();
        Self {
            joints,
            thrusters,
            alpha_rad: p.alpha,
            forces_n: p.forces,
            residual,
            objective_n2_s: p.total * dt_s,
            energy_criterion_n2_s: energy * dt_s,
        }
    }

    /// Number of samples.
    pub fn samples(&self) -> usize {
        self.forces_n.len() / self.thrusters
    }

    /// The angles of sample `k` (rad).
    ///
    /// # Panics
    /// If `k` is not below [`Schedule::samples`].
    pub fn alpha(&self, k: usize) -> &[f64] {
        &self.alpha_rad[k * self.joints..(k + 1) * self.joints]
    }

    /// The thrusts of sample `k` (N).
    ///
    /// # Panics
    /// As [`Schedule::alpha`].
    pub fn forces(&self, k: usize) -> &[f64] {
        &self.forces_n[k * self.thrusters..(k + 1) * self.thrusters]
    }

    /// The unmet demand of sample `k` (N, N m).
    ///
    /// # Panics
    /// As [`Schedule::alpha`].
    pub fn residual(&self, k: usize) -> &[f64] {
        &self.residual[k * WRENCH..(k + 1) * WRENCH]
    }
}
