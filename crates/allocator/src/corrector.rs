//! The corrector: constrained weighted least squares for the thrusts (the paper's eq. 15).
//!
//! `min_F ||W_F F||^2 + ||W_B (A F - w)||^2  s.t.  f_min <= F <= f_max`, with diagonal
//! weights, solved as the box-constrained least-squares problem `min ||M F - b||^2` with
//! `M = [W_B A; W_F]`, `b = [W_B w; 0]` by [`BoxLsq`], warm-started from the previous
//! call's active set; or, from [`LOW_RANK_MIN_THRUSTERS`] thrusters on and with every
//! weight positive, by [`LowRankLsq`] on the same problem through the 6 x 6 wrench space
//! (the same minimiser, `O(n)` instead of `O(n^2..n^3)` work per solve).
//!
//! # Memory
//! [`Corrector::new`] allocates `M`, `b` and the solver workspace; [`Corrector::solve`]
//! allocates nothing.

use crate::lsq::{BoxLsq, LsqOutcome, LsqProblem};
use crate::lsq_low_rank::{LowRankLsq, LowRankProblem};

/// Number of wrench components (force and torque in the body frame).
const WRENCH: usize = 6;

/// From this many thrusters on, [`Corrector::new`] takes the [`CorrectorPath::LowRank`]
/// path (when every weight is positive). Measured crossover: see `docs/performance.md`
/// ("Scale"), where `rauv bench --scale` times both paths.
pub const LOW_RANK_MIN_THRUSTERS: usize = 32;

/// How [`Corrector`] solves eq. (15).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CorrectorPath {
    /// QR of `[W_B A; W_F]` by [`BoxLsq`]: any non-negative weights; fastest for few
    /// thrusters.
    Dense,
    /// [`LowRankLsq`] in the wrench space: needs every weight positive (else the dense
    /// path is used); fastest for many thrusters.
    LowRank,
}

impl CorrectorPath {
    /// The path for `n` thrusters: [`CorrectorPath::LowRank`] from
    /// [`LOW_RANK_MIN_THRUSTERS`] on.
    pub fn for_size(n: usize) -> Self {
        if n >= LOW_RANK_MIN_THRUSTERS {
            Self::LowRank
        } else {
            Self::Dense
        }
    }
}

/// Solver of eq. (15) for a fixed number of thrusters and fixed diagonal weights.
#[derive(Clone, Debug)]
pub struct Corrector {
    n: usize,
    wrench_weights: [f64; WRENCH],
    /// `M = [W_B A; W_F]`, column-major `(6 + n) x n`; the `W_F` rows never change.
    m: Vec<f64>,
    /// `b = [W_B w; 0]`.
    b: Vec<f64>,
    lsq: BoxLsq,
    /// The chosen path, and whether the current weights allow the low-rank one.
    path: CorrectorPath,
    low_rank_ok: bool,
    /// `W_F^2`, the low-rank path's thrust costs.
    thrust_costs: Vec<f64>,
    low_rank: LowRankLsq,
    /// The path of the last solve (whose gradient [`Corrector::gradient`] returns).
    last_low_rank: bool,
}

impl Corrector {
    /// Corrector for `n` thrusters with diagonal weights: `thrust_weights` (`W_F`, length
    /// `n`, `1/N`) and `wrench_weights` (`W_B`, length 6, per unit of each wrench
    /// component). Zero thrust weights are allowed (the solver handles the rank loss).
    ///
    /// # Panics
    /// If a slice has the wrong length or a weight is negative or not finite (the caller
    /// validates its settings first).
    pub fn new(n: usize, thrust_weights: &[f64], wrench_weights: &[f64]) -> Self {
        Self::with_path(
            n,
            thrust_weights,
            wrench_weights,
            CorrectorPath::for_size(n),
        )
    }

    /// Like [`Corrector::new`] on the given path (for tests and benchmarks).
    ///
    /// # Panics
    /// As [`Corrector::new`].
    pub fn with_path(
        n: usize,
        thrust_weights: &[f64],
        wrench_weights: &[f64],
        path: CorrectorPath,
    ) -> Self {
        assert_eq!(
            thrust_weights.len(),
            n,
            "thrust_weights must have n entries"
        );
        assert_eq!(
            wrench_weights.len(),
            WRENCH,
            "wrench_weights must have 6 entries"
        );
        let valid = |w: &f64| w.is_finite() && *w >= 0.0;
        assert!(
            thrust_weights.iter().all(valid) && wrench_weights.iter().all(valid),
            "weights must be finite and non-negative"
        );
        let rows = WRENCH + n;
        let mut ww = [0.0; WRENCH];
        ww.copy_from_slice(wrench_weights);
        let mut corrector = Self {
            n,
            wrench_weights: ww,
            m: vec![0.0; rows * n],
            b: vec![0.0; rows],
            lsq: BoxLsq::new(rows, n),
            path,
            low_rank_ok: false,
            thrust_costs: vec![0.0; n],
            low_rank: LowRankLsq::new(n),
            last_low_rank: false,
        };
        corrector.set_thrust_weights(thrust_weights);
        corrector
    }

    /// Replaces the thrust weights `W_F` (length `n`, `1/N` scale; the square roots of the
    /// per-thruster costs `c_i` of `sum c_i F_i^2`) for the following solves. Allocates
    /// nothing.
    ///
    /// # Panics
    /// If `thrust_weights` does not have `n` entries.
    pub fn set_thrust_weights(&mut self, thrust_weights: &[f64]) {
        assert_eq!(
            thrust_weights.len(),
            self.n,
            "thrust_weights must have n entries"
        );
        let rows = WRENCH + self.n;
        for (j, &wf) in thrust_weights.iter().enumerate() {
            self.m[j * rows + WRENCH + j] = wf;
            self.thrust_costs[j] = wf * wf;
        }
        self.low_rank_ok = self.path == CorrectorPath::LowRank
            && self.thrust_costs.iter().all(|&d| d > 0.0)
            && self.wrench_weights.iter().all(|&w| w > 0.0);
    }

    /// Solves eq. (15) for the `6 x n` column-major configuration matrix `a` and the
    /// desired `wrench`, with thrust bounds `lo`, `hi` (N). `forces` is the warm start on
    /// entry and the solution on exit; see [`BoxLsq::solve`] for the iteration limit and
    /// the warm start. Allocates nothing. Input must be finite (the caller checks).
    ///
    /// # Panics
    /// If a slice length does not match `n`, or some `lo[i] > hi[i]`.
    pub fn solve(
        &mut self,
        a: &[f64],
        wrench: &[f64; 6],
        lo: &[f64],
        hi: &[f64],
        forces: &mut [f64],
        max_iterations: usize,
    ) -> LsqOutcome {
        let n = self.n;
        assert_eq!(a.len(), WRENCH * n, "a must be 6 x n");
        let rows = WRENCH + n;
        for j in 0..n {
            for i in 0..WRENCH {
                self.m[j * rows + i] = self.wrench_weights[i] * a[j * WRENCH + i];
            }
        }
        for ((bi, wi), w) in self.b.iter_mut().zip(&self.wrench_weights).zip(wrench) {
            *bi = wi * w;
        }
        self.last_low_rank = self.low_rank_ok;
        if self.low_rank_ok {
            let problem = LowRankProblem {
                a,
                wrench_weights: &self.wrench_weights,
                thrust_costs: &self.thrust_costs,
                wrench,
                lo,
                hi,
            };
            return self.low_rank.solve(&problem, forces, max_iterations);
        }
        let problem = LsqProblem {
            rows,
            cols: n,
            m: &self.m,
            b: &self.b,
            lo,
            hi,
        };
        self.lsq.solve(&problem, forces, max_iterations)
    }

    /// The objective `||W_F F||^2 + ||W_B (A F - w)||^2` of the last solved problem at
    /// `forces`, e.g. at thrusts changed after the solve. Allocates nothing.
    /// `O(7 n)`: the `W_F` rows of `M` are diagonal.
    pub fn objective(&self, forces: &[f64]) -> f64 {
        let rows = WRENCH + self.n;
        let wrench_part: f64 = (0..WRENCH)
            .map(|i| {
                let mf: f64 = forces
                    .iter()
                    .enumerate()
                    .map(|(j, f)| self.m[j * rows + i] * f)
                    .sum();
                (mf - self.b[i]).powi(2)
            })
            .sum();
        let thrust_part: f64 = forces
            .iter()
            .zip(&self.thrust_costs)
            .map(|(f, d)| d * f * f)
            .sum();
        wrench_part + thrust_part
    }

    /// Gradient of `1/2` the objective at the last solution (see [`BoxLsq::gradient`]):
    /// the thrust-bound multipliers.
    pub fn gradient(&self) -> &[f64] {
        if self.last_low_rank {
            self.low_rank.gradient()
        } else {
            self.lsq.gradient()
        }
    }

    /// Forgets the active set, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        self.lsq.forget_active_set();
        self.low_rank.forget_active_set();
    }

    /// The path this corrector was made for.
    pub fn path(&self) -> CorrectorPath {
        self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lsq::tests::Rng;
    use crate::lsq::LsqSettings;
    use crate::reference::solve_with_clarabel;
    use rauv_geometry::Robot;

    const THRUST_WEIGHT: f64 = 1.0;
    const WRENCH_WEIGHT: f64 = 1e5;

    fn karst() -> Robot {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/robots/karst.toml"
        );
        Robot::from_file(path).expect("karst robot loads")
    }

    /// Random joint angles within the limits and `A` there (column-major 6 x n).
    fn random_matrix(robot: &Robot, rng: &mut Rng) -> Vec<f64> {
        let alpha: Vec<f64> = robot
            .joints()
            .iter()
            .map(|j| rng.uniform(j.min_rad, j.max_rad))
            .collect();
        robot.configuration_matrix(&alpha).as_slice().to_vec()
    }

    /// Eq. (15) written out independently of `Corrector`, for the Clarabel reference.
    fn reference(a: &[f64], w: &[f64; 6], lo: &[f64], hi: &[f64]) -> Vec<f64> {
        let n = lo.len();
        let rows = 6 + n;
        let mut m = vec![0.0; rows * n];
        let mut b = vec![0.0; rows];
        for j in 0..n {
            for i in 0..6 {
                m[j * rows + i] = WRENCH_WEIGHT * a[j * 6 + i];
            }
            m[j * rows + 6 + j] = THRUST_WEIGHT;
        }
        for i in 0..6 {
            b[i] = WRENCH_WEIGHT * w[i];
        }
        let p = LsqProblem {
            rows,
            cols: n,
            m: &m,
            b: &b,
            lo,
            hi,
        };
        solve_with_clarabel(&p).expect("clarabel solves eq. 15")
    }

    fn wrench_of(a: &[f64], f: &[f64]) -> [f64; 6] {
        let mut w = [0.0; 6];
        for (j, fj) in f.iter().enumerate() {
            for i in 0..6 {
                w[i] += a[j * 6 + i] * fj;
            }
        }
        w
    }

    fn residual_norm(a: &[f64], f: &[f64], w: &[f64; 6]) -> f64 {
        let af = wrench_of(a, f);
        af.iter()
            .zip(w)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    }

    fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    /// `F0` inside the box shrunk by `fraction` about its centre, or blown up when > 1.
    fn random_thrusts(rng: &mut Rng, lo: &[f64], hi: &[f64], fraction: f64) -> Vec<f64> {
        lo.iter()
            .zip(hi)
            .map(|(l, h)| {
                let (c, r) = ((l + h) / 2.0, (h - l) / 2.0);
                c + fraction * r * rng.uniform(-1.0, 1.0)
            })
            .collect()
    }

    /// On attainable wrenches the corrector meets them to 1e-6 and agrees with Clarabel;
    /// warm-started and cold-started solutions agree.
    #[test]
    fn karst_attainable_wrenches_are_met() {
        let robot = karst();
        let n = robot.thruster_count();
        let lo = vec![robot.thruster_model(0).min_thrust_n(); n];
        let hi = vec![robot.thruster_model(0).max_thrust_n(); n];
        let mut warm = Corrector::new(n, &vec![THRUST_WEIGHT; n], &[WRENCH_WEIGHT; 6]);
        let mut forces = vec![0.0; n];
        let mut rng = Rng::new(7);
        let mut max_iterations = 0;
        for _ in 0..40 {
            let a = random_matrix(&robot, &mut rng);
            let f0 = random_thrusts(&mut rng, &lo, &hi, 0.5);
            let w = wrench_of(&a, &f0);
            let out = warm.solve(&a, &w, &lo, &hi, &mut forces, 100);
            assert!(out.converged);
            max_iterations = max_iterations.max(out.iterations);
            let residual = residual_norm(&a, &forces, &w);
            assert!(
                residual <= 1e-6,
                "residual {residual:e} on an attainable wrench"
            );
            assert!(forces
                .iter()
                .zip(&lo)
                .zip(&hi)
                .all(|((f, l), h)| l <= f && f <= h));

            let mut cold = Corrector::new(n, &vec![THRUST_WEIGHT; n], &[WRENCH_WEIGHT; 6]);
            let mut cold_forces = vec![0.0; n];
            assert!(
                cold.solve(&a, &w, &lo, &hi, &mut cold_forces, 100)
                    .converged
            );
            let diff = max_abs_diff(&forces, &cold_forces);
            assert!(diff <= 1e-9, "warm and cold differ by {diff:e} N");

            let reference = reference(&a, &w, &lo, &hi);
            let diff = max_abs_diff(&forces, &reference);
            assert!(diff <= 1e-6, "differs from Clarabel by {diff:e} N");
        }
        eprintln!("karst attainable: max corrector iterations {max_iterations}");
    }

    /// A wrench far outside the attainable set: the best-effort least-squares solution,
    /// as Clarabel finds it, with a clearly non-zero residual and saturated thrusters.
    #[test]
    fn karst_unattainable_wrench_is_best_effort() {
        let robot = karst();
        let n = robot.thruster_count();
        let lo = vec![robot.thruster_model(0).min_thrust_n(); n];
        let hi = vec![robot.thruster_model(0).max_thrust_n(); n];
        let mut corrector = Corrector::new(n, &vec![THRUST_WEIGHT; n], &[WRENCH_WEIGHT; 6]);
        let mut rng = Rng::new(11);
        let mut forces = vec![0.0; n];
        for _ in 0..20 {
            let a = random_matrix(&robot, &mut rng);
            let f0 = random_thrusts(&mut rng, &lo, &hi, 3.0);
            let w = wrench_of(&a, &f0);
            let out = corrector.solve(&a, &w, &lo, &hi, &mut forces, 100);
            assert!(out.converged);
            let reference = reference(&a, &w, &lo, &hi);
            let diff = max_abs_diff(&forces, &reference);
            assert!(diff <= 1e-6, "differs from Clarabel by {diff:e} N");
            let residual = residual_norm(&a, &forces, &w);
            let best = residual_norm(&a, &reference, &w);
            assert!(
                residual > 1e-3,
                "residual {residual:e} on an unattainable wrench"
            );
            assert!(
                residual <= best + 1e-6,
                "residual {residual} vs Clarabel {best}"
            );
            assert!(forces
                .iter()
                .zip(&lo)
                .zip(&hi)
                .any(|((f, l), h)| f == l || f == h));
        }
    }

    /// A modular robot of `n` thrusters on `j` joints at random angles: `A`, bounds.
    fn modular(n: usize, j: usize, rng: &mut Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let robot = rauv_geometry::ModularSpec::new(n, j)
            .build(karst().thruster_model(0).clone())
            .expect("modular robot builds");
        let lo = vec![robot.thruster_model(0).min_thrust_n(); n];
        let hi = vec![robot.thruster_model(0).max_thrust_n(); n];
        (random_matrix(&robot, rng), lo, hi)
    }

    /// Solves a sequence of demands (warm-started, as the allocator does) on both paths
    /// and checks they agree with each other and, every `clarabel_every` demand, with
    /// Clarabel; the demands range from well inside to far beyond the attainable set, so
    /// thrust bounds are active. Returns how many solves had a bound active.
    fn paths_agree(n: usize, j: usize, demands: usize, clarabel_every: usize, seed: u64) -> usize {
        let mut rng = Rng::new(seed);
        let (a, lo, hi) = modular(n, j, &mut rng);
        let weights = vec![THRUST_WEIGHT; n];
        let mut dense =
            Corrector::with_path(n, &weights, &[WRENCH_WEIGHT; 6], CorrectorPath::Dense);
        let mut low_rank =
            Corrector::with_path(n, &weights, &[WRENCH_WEIGHT; 6], CorrectorPath::LowRank);
        let (mut fd, mut fl) = (vec![0.0; n], vec![0.0; n]);
        let mut saturated = 0;
        for k in 0..demands {
            // Random thrusts sum up like a random walk, the attainable set grows with n.
            let fraction = [0.3, 1.0, 3.0f64.max((n as f64).sqrt())][k % 3];
            let w = wrench_of(&a, &random_thrusts(&mut rng, &lo, &hi, fraction));
            assert!(dense.solve(&a, &w, &lo, &hi, &mut fd, 10 * n).converged);
            assert!(low_rank.solve(&a, &w, &lo, &hi, &mut fl, 10 * n).converged);
            let scale = hi.iter().map(|h| h.abs()).fold(0.0, f64::max);
            let diff = max_abs_diff(&fd, &fl);
            assert!(diff <= 1e-7 * scale, "{n}/{j}: paths differ by {diff:e} N");
            let gdiff = max_abs_diff(dense.gradient(), low_rank.gradient());
            // The dense path's multipliers carry rounding of the scale its release test
            // allows for (`LsqSettings::multiplier_tolerance` of column norm x `||b||`).
            let amax = a.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let wnorm = w.iter().map(|v| v * v).sum::<f64>().sqrt();
            let gscale = WRENCH_WEIGHT * amax * WRENCH_WEIGHT * wnorm;
            let gtol = LsqSettings::default().multiplier_tolerance * gscale;
            assert!(
                gdiff <= gtol,
                "{n}/{j}: gradients differ by {gdiff:e} > {gtol:e}"
            );
            let (od, ol) = (dense.objective(&fd), low_rank.objective(&fl));
            assert!(
                (od - ol).abs() <= 1e-9 * od.max(1.0),
                "objectives {od} {ol}"
            );
            if k % clarabel_every == 0 {
                let reference = reference(&a, &w, &lo, &hi);
                let diff = max_abs_diff(&fl, &reference);
                assert!(
                    diff <= 1e-5 * scale,
                    "{n}/{j}: differs from Clarabel by {diff:e} N"
                );
            }
            saturated += usize::from(
                fl.iter()
                    .zip(&lo)
                    .zip(&hi)
                    .any(|((f, l), h)| f == l || f == h),
            );
        }
        saturated
    }

    /// The low-rank path gives the dense path's allocation on modular robots of 16 to 64
    /// thrusters, with thrust bounds active, and Clarabel's.
    #[test]
    fn low_rank_path_matches_dense_and_clarabel() {
        for (n, j, seed) in [(16, 2, 1), (32, 8, 2), (64, 16, 3)] {
            let saturated = paths_agree(n, j, 12, 4, seed);
            assert!(saturated >= 4, "{n}/{j}: only {saturated} solves saturate");
        }
    }

    /// The same at 128 and 256 thrusters (dense solves of several ms each).
    #[test]
    #[ignore = "large robots: about a second in release, much more in debug"]
    fn low_rank_path_matches_dense_at_256_thrusters() {
        for (n, j, seed) in [(128, 4, 4), (256, 16, 5)] {
            assert!(paths_agree(n, j, 30, 10, seed) >= 10);
        }
    }

    /// Pinned thrusters (`lo == hi`), as the dead zone sets them, on both paths.
    #[test]
    fn low_rank_path_honours_pinned_thrusters() {
        let n = 24;
        let mut rng = Rng::new(9);
        let (a, mut lo, mut hi) = modular(n, 4, &mut rng);
        for i in (0..n).step_by(5) {
            (lo[i], hi[i]) = (0.5 * hi[i], 0.5 * hi[i]);
        }
        let weights = vec![THRUST_WEIGHT; n];
        let mut dense =
            Corrector::with_path(n, &weights, &[WRENCH_WEIGHT; 6], CorrectorPath::Dense);
        let mut low_rank =
            Corrector::with_path(n, &weights, &[WRENCH_WEIGHT; 6], CorrectorPath::LowRank);
        let w = wrench_of(&a, &random_thrusts(&mut rng, &lo, &hi, 1.0));
        let (mut fd, mut fl) = (vec![0.0; n], vec![0.0; n]);
        assert!(dense.solve(&a, &w, &lo, &hi, &mut fd, 200).converged);
        assert!(low_rank.solve(&a, &w, &lo, &hi, &mut fl, 200).converged);
        assert!(max_abs_diff(&fd, &fl) <= 1e-7 * hi[1]);
        assert!((0..n).step_by(5).all(|i| fl[i] == lo[i]));
    }

    /// Zero thrust weights leave `M` rank-deficient (7 columns in R^6): the corrector
    /// still meets attainable wrenches.
    #[test]
    fn zero_thrust_weights_still_meet_the_wrench() {
        let robot = karst();
        let n = robot.thruster_count();
        let lo = vec![robot.thruster_model(0).min_thrust_n(); n];
        let hi = vec![robot.thruster_model(0).max_thrust_n(); n];
        let mut corrector = Corrector::new(n, &vec![0.0; n], &[WRENCH_WEIGHT; 6]);
        let mut rng = Rng::new(3);
        let mut forces = vec![0.0; n];
        for _ in 0..20 {
            let a = random_matrix(&robot, &mut rng);
            let w = wrench_of(&a, &random_thrusts(&mut rng, &lo, &hi, 0.5));
            assert!(
                corrector
                    .solve(&a, &w, &lo, &hi, &mut forces, 100)
                    .converged
            );
            let residual = residual_norm(&a, &forces, &w);
            assert!(residual <= 1e-6, "residual {residual:e}");
        }
    }
}
