//! Shared helpers of the allocator's integration tests.
#![allow(dead_code)] // each test file uses a subset

use nalgebra::{DMatrix, DVector, Vector6};
use rauv_geometry::Robot;

/// The shipped karst robot.
pub fn karst() -> Robot {
    Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads")
}

/// `A(alpha) F`, through the geometry crate's dense matrix (independent of the allocator).
pub fn wrench_of(robot: &Robot, alpha: &[f64], forces: &[f64]) -> Vector6<f64> {
    let w = robot.configuration_matrix(alpha) * DVector::from_column_slice(forces);
    Vector6::from_column_slice(w.as_slice())
}

/// `d(A(alpha) F)/d alpha` (6 x J) by central differences of the dense matrix.
pub fn jalpha_fd(robot: &Robot, alpha: &[f64], forces: &[f64]) -> DMatrix<f64> {
    let h = 1e-6;
    let mut j = DMatrix::zeros(6, alpha.len());
    for k in 0..alpha.len() {
        let (mut up, mut down) = (alpha.to_vec(), alpha.to_vec());
        up[k] += h;
        down[k] -= h;
        let d = (wrench_of(robot, &up, forces) - wrench_of(robot, &down, forces)) / (2.0 * h);
        j.set_column(k, &d);
    }
    j
}

/// The Lagrangian `||F||^2 - lambda^T (A(alpha) F - w)` at `x = (alpha, F)`.
pub fn lagrangian(robot: &Robot, x: &[f64], lambda: &Vector6<f64>, w: &Vector6<f64>) -> f64 {
    let nj = robot.joint_count();
    let (alpha, forces) = x.split_at(nj);
    let f2: f64 = forces.iter().map(|f| f * f).sum();
    f2 - lambda.dot(&(wrench_of(robot, alpha, forces) - w))
}

/// Hessian of the Lagrangian in `x = (alpha, F)` by second-order central differences.
pub fn hessian_fd(
    robot: &Robot,
    x: &[f64],
    lambda: &Vector6<f64>,
    w: &Vector6<f64>,
) -> DMatrix<f64> {
    let h = 1e-4;
    let n = x.len();
    let l = |x: &[f64]| lagrangian(robot, x, lambda, w);
    let mut hess = DMatrix::zeros(n, n);
    for a in 0..n {
        for b in 0..n {
            let p = |da: f64, db: f64| {
                let mut y = x.to_vec();
                y[a] += da;
                y[b] += db;
                l(&y)
            };
            hess[(a, b)] = (p(h, h) - p(h, -h) - p(-h, h) + p(-h, -h)) / (4.0 * h * h);
        }
    }
    hess
}

/// A tiny deterministic generator (xorshift64) for test data outside proptest.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
