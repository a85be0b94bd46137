//! Faults at run time: the health of each thruster and the joints that no longer move.
//!
//! Everything the step needs is derived here when a fault is set, so that the step itself
//! only reads per-thruster thrust boxes, per-joint angle boxes and which columns of A are
//! out. A failed thruster's box is `[0, 0]` and its column is zero: no solver, dead-zone
//! search or supervisor price sees it. The rows of the degrees of freedom not controlled
//! ([`crate::Settings::controlled_dofs`]) are left out the same way: zero in every column
//! and in the demand.

use nalgebra::Vector6;
use rauv_geometry::{ColumnDerivatives, Joint, Robot, ThrusterModel};

use crate::settings::ControlledDofs;

/// The state of one thruster, set by [`crate::Allocator::set_thruster_health`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Health {
    /// The thruster model's whole thrust range.
    #[default]
    Healthy,
    /// No thrust at all: the thruster is left out of the allocation.
    Failed,
    /// Both thrust limits scaled by `max_fraction` (in `[0, 1]`). A side whose scaled
    /// limit falls inside the dead zone (below that side's smallest thrust) can make no
    /// thrust, so its limit becomes 0.
    Degraded {
        /// Fraction of the model's thrust limits still available.
        max_fraction: f64,
    },
}

impl Health {
    /// The thrust box `[lo, hi]` (N) of a thruster of `model` in this state.
    pub fn thrust_box_n(self, model: &ThrusterModel) -> [f64; 2] {
        let (min_n, max_n) = (model.min_thrust_n(), model.max_thrust_n());
        match self {
            Self::Healthy => [min_n, max_n],
            Self::Failed => [0.0, 0.0],
            Self::Degraded { max_fraction } => {
                let [reverse, forward] = model.smallest_thrust_n();
                let (lo, hi) = (max_fraction * min_n, max_fraction * max_n);
                [
                    if lo <= reverse { lo } else { 0.0 },
                    if hi >= forward { hi } else { 0.0 },
                ]
            }
        }
    }
}

/// The fault state of a robot: each thruster's health and thrust box, which thrusters are
/// out, and the angle of each stuck joint.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Faults {
    pub(crate) health: Vec<Health>,
    /// Per thruster: its box is `[0, 0]`, so its column is left out (zeroed).
    pub(crate) out: Vec<bool>,
    pub(crate) thrust_lo: Vec<f64>,
    pub(crate) thrust_hi: Vec<f64>,
    /// Per joint: the angle it is stuck at (rad).
    pub(crate) stuck: Vec<Option<f64>>,
    /// Thrusters out and joints stuck, counted when set (the step reads them every sample).
    pub(crate) counts: (usize, usize),
    /// The wrench rows allocated (fixed for the allocator's life).
    pub(crate) controlled: ControlledDofs,
}

impl Faults {
    /// Every thruster healthy, every joint free, the rows of `controlled` allocated.
    pub(crate) fn new(robot: &Robot, controlled: ControlledDofs) -> Self {
        let n = robot.thruster_count();
        let boxes = robot.thruster_models().iter();
        let boxes = boxes.map(|m| Health::Healthy.thrust_box_n(m));
        let (thrust_lo, thrust_hi) = boxes.map(|[lo, hi]| (lo, hi)).unzip();
        Self {
            health: vec![Health::Healthy; n],
            out: vec![false; n],
            thrust_lo,
            thrust_hi,
            stuck: vec![None; robot.joint_count()],
            counts: (0, 0),
            controlled,
        }
    }

    /// Copies the state of `other` (of the same robot) without allocating (a derived
    /// `clone_from` would allocate).
    pub(crate) fn copy_from(&mut self, other: &Self) {
        self.health.copy_from_slice(&other.health);
        self.out.copy_from_slice(&other.out);
        self.thrust_lo.copy_from_slice(&other.thrust_lo);
        self.thrust_hi.copy_from_slice(&other.thrust_hi);
        self.stuck.copy_from_slice(&other.stuck);
        self.counts = other.counts;
        self.controlled = other.controlled;
    }

    /// Sets thruster `i`'s health (index and value checked by the caller); `model` is that
    /// thruster's own.
    pub(crate) fn set_health(&mut self, i: usize, health: Health, model: &ThrusterModel) {
        let [lo, hi] = health.thrust_box_n(model);
        self.health[i] = health;
        (self.thrust_lo[i], self.thrust_hi[i]) = (lo, hi);
        self.out[i] = lo == 0.0 && hi == 0.0;
        self.counts.0 = self.out.iter().filter(|&&o| o).count();
    }

    /// Joint `j` stuck at `angle` (rad), or free (`None`).
    pub(crate) fn set_stuck(&mut self, j: usize, angle: Option<f64>) {
        self.stuck[j] = angle;
        self.counts.1 = self.stuck.iter().flatten().count();
    }

    /// The angle box of joint `j` (rad): its limits, or its stuck angle.
    pub(crate) fn joint_box(&self, j: usize, joint: &Joint) -> [f64; 2] {
        self.stuck[j].map_or([joint.min_rad, joint.max_rad], |a| [a, a])
    }

    /// Sets the angles of the stuck joints in `alpha`.
    pub(crate) fn pin_stuck(&self, alpha: &mut [f64]) {
        for (a, s) in alpha.iter_mut().zip(&self.stuck) {
            if let Some(angle) = s {
                *a = *angle;
            }
        }
    }

    /// [`Robot::columns_into`] with the columns (and derivatives) of the thrusters out
    /// zeroed, and the rows not controlled zeroed in every column. Allocates nothing.
    pub(crate) fn columns_into(
        &self,
        robot: &Robot,
        alpha: &[f64],
        columns: &mut [ColumnDerivatives],
    ) {
        robot.columns_into(alpha, columns);
        if self.controlled != ControlledDofs::ALL {
            for c in columns.iter_mut() {
                for v in [&mut c.column, &mut c.first, &mut c.second] {
                    *v = self.controlled_part(v);
                }
            }
        }
        if self.counts.0 == 0 {
            return;
        }
        for (c, _) in columns.iter_mut().zip(&self.out).filter(|(_, &o)| o) {
            c.column.fill(0.0);
            c.first.fill(0.0);
            c.second.fill(0.0);
        }
    }

    /// `w` with the rows not controlled set to zero.
    pub(crate) fn controlled_part(&self, w: &Vector6<f64>) -> Vector6<f64> {
        let rows = self.controlled.rows();
        Vector6::from_fn(|k, _| if rows[k] { w[k] } else { 0.0 })
    }
}
