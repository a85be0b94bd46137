//! The mission oracle: the offline optimum of a whole demand sequence.
//!
//! Given the desired wrench `w_k` of every sample `k = 0..K` of a mission, it searches the
//! joint-angle trajectory and thrusts that solve
//!
//! ```text
//! min  sum_k dt (||W_F F_k||^2 + ||W_B (A(alpha_k) F_k - w_k)||^2)
//! s.t. F_min <= F_k <= F_max,  alpha_min <= alpha_k <= alpha_max,
//!      |alpha_{k+1} - alpha_k| <= rate_max dt
//! ```
//!
//! with the allocator's weights (`W_B` large: the weighted slack of unattainable demand),
//! so that sample by sample it prices what the online allocator's corrector prices. The
//! first sample's angles are free. The thruster dead zone is ignored (thrusts are
//! continuous in their box): the oracle's value is a lower bound for a dead-zoned robot.
//!
//! The problem is non-convex (`A(alpha) F` is bilinear); [`Oracle::solve`] runs sequential
//! convex programming: linearise `A(alpha) F` around the current trajectory, solve the
//! sparse QP over all samples at once with Clarabel, take the step inside a trust region on
//! the angles when the exact objective (each sample's thrusts re-solved exactly at the new
//! angles) falls by enough of what the QP predicted, else shrink the region. It searches
//! from each constant configuration of a coarse grid and from any schedules the caller
//! adds (e.g. the online allocator's), and keeps the best: a local method, so the result
//! is an upper bound on the true optimum, and `docs/oracle.md` says how it was checked.
//!
//! ```
//! # use rauv_oracle::{Oracle, OracleSettings};
//! let robot = rauv_geometry::Robot::from_file(concat!(
//!     env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/karst.toml"
//! )).unwrap();
//! // The allocator's default weights, at the paper's 0.1 s sample time.
//! let oracle = Oracle::new(robot, &Default::default(), 0.1, OracleSettings::default()).unwrap();
//! let demands = vec![[10.0, 0.0, 5.0, 0.0, 0.0, 0.0]; 5];
//! let solution = oracle.solve(&demands, &[]).unwrap();
//! assert!(solution.best.objective_n2_s > 0.0);
//! ```

mod error;
mod qp;
mod schedule;
mod scp;
mod settings;
mod stage;

pub use error::OracleError;
pub use schedule::Schedule;
pub use scp::{Oracle, Solution, Start, StartReport};
pub use settings::OracleSettings;
