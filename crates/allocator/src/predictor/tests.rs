//! The predictor on random instances: the dense step against Clarabel, and the two
//! paths against each other.

use nalgebra::Vector6;
use rauv_geometry::Robot;

use super::{Linearisation, Predictor, PredictorPath};

/// A random linearisation point of `robot` with a random rate box (tens of joints'
/// worth of instances hold some joints and thrusts at their bounds).
struct RandomPoint {
    alpha: Vec<f64>,
    forces: Vec<f64>,
    lambda: Vector6<f64>,
    w: Vector6<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    thrust_lo: Vec<f64>,
    thrust_hi: Vec<f64>,
}

impl RandomPoint {
    /// Thrusts up to `reach` of their box, demands up to `demand` (N, N m / 10).
    fn new(robot: &Robot, rng: &mut crate::lsq::tests::Rng, reach: f64, demand: f64) -> Self {
        let n = robot.thruster_count();
        let thrust_box = [
            robot.thruster_model(0).min_thrust_n(),
            robot.thruster_model(0).max_thrust_n(),
        ];
        let alpha: Vec<f64> = robot
            .joints()
            .iter()
            .map(|j| rng.uniform(j.min_rad, j.max_rad))
            .collect();
        let forces = (0..n)
            .map(|_| rng.uniform(reach * thrust_box[0], reach * thrust_box[1]))
            .collect();
        let lambda = Vector6::from_fn(|_, _| rng.uniform(-20.0, 20.0));
        let w = Vector6::from_fn(|k, _| {
            rng.uniform(-1.0, 1.0) * if k < 3 { demand } else { 0.1 * demand }
        });
        let rate = rng.uniform(0.001, 0.5);
        let (lo, hi) = robot
            .joints()
            .iter()
            .zip(&alpha)
            .map(|(j, a)| ((j.min_rad - a).max(-rate), (j.max_rad - a).min(rate)))
            .unzip();
        Self {
            alpha,
            forces,
            lambda,
            w,
            lo,
            hi,
            thrust_lo: vec![thrust_box[0]; n],
            thrust_hi: vec![thrust_box[1]; n],
        }
    }

    /// The point with the slack weight capped by `multiplier_limit`.
    fn at(&self, multiplier_limit: f64) -> Linearisation<'_> {
        Linearisation {
            alpha_rad: &self.alpha,
            forces_n: &self.forces,
            multipliers: &self.lambda,
            wrench: &self.w,
            dalpha_lo: &self.lo,
            dalpha_hi: &self.hi,
            thrust_lo_n: &self.thrust_lo,
            thrust_hi_n: &self.thrust_hi,
            slack_weight: 1e6,
            min_eigenvalue: 1e-3,
            multiplier_limit,
        }
    }
}

fn karst() -> Robot {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    );
    Robot::from_file(path).expect("karst loads")
}

/// Karst with its last thruster on a third joint (a copy of the second, renamed).
fn karst_three_joints() -> Robot {
    let robot = karst();
    let mut joints = robot.joints().to_vec();
    joints.push(rauv_geometry::Joint {
        name: "alpha_X".into(),
        ..joints[1].clone()
    });
    let mut mounts = robot.mounts().to_vec();
    let last = mounts.len() - 1;
    mounts[last] = mounts[last].with_joint(2).expect("on a joint");
    Robot::new(
        robot.name(),
        joints,
        mounts,
        robot.thruster_models().to_vec(),
    )
    .unwrap()
}

/// Karst with one of its aft thrusters on a third joint (a copy of the aft one): three
/// joints, step size 10, so the generic (not size-specialised) loops, and guesses with
/// several free joints. On random instances with rate boxes from tight to wide (some
/// joints held, some free) the dense step has the Clarabel reference's objective (or
/// lower, for a negative-curvature step) and lies in the step box.
#[test]
fn three_joints_match_clarabel() {
    let robot = karst_three_joints();
    let nj = robot.joint_count();
    let mut rng = crate::lsq::tests::Rng::new(7);
    let mut held = 0;
    for case in 0..200 {
        let point = RandomPoint::new(&robot, &mut rng, 0.5, 30.0);
        let at = point.at(100.0);
        let mut dense = Predictor::new(&robot);
        dense.build(&robot, &at);
        assert!(dense.solve(100).converged, "case {case}");
        let mut reference = Predictor::new(&robot);
        reference.build(&robot, &at);
        reference.solve_with_clarabel().expect("clarabel solves");
        let (vd, vr) = (
            dense.exact_objective(dense.step()),
            dense.exact_objective(reference.step()),
        );
        assert!(
            vd <= vr + 1e-8 * (1.0 + vr.abs()),
            "case {case}: {vd} vs {vr}"
        );
        for (k, d) in dense.step().iter().enumerate() {
            assert!(
                dense.qp.lo[k] <= *d && *d <= dense.qp.hi[k],
                "case {case}: {k}"
            );
        }
        let at_bound = (0..nj).filter(|&j| {
            let d = dense.step()[j];
            d == dense.qp.lo[j] || d == dense.qp.hi[j]
        });
        held += usize::from(at_bound.count() > 0);
    }
    // The instances do exercise held joints.
    assert!(held > 20, "{held}");
}

/// The low-rank path solves the same QP as the dense one: the same Schur complement
/// and shift, the same optimal objective (the QP is strictly convex, so the same step)
/// and multipliers, on karst, a 3-joint robot and modular robots up to 16 joints, with
/// thrusts and joints at their bounds in many instances and negative curvature (the
/// candidate steps tried) in some.
#[test]
fn low_rank_path_matches_dense() {
    let robots = [
        karst(),
        karst_three_joints(),
        rauv_geometry::ModularSpec::new(16, 4)
            .build(karst().thruster_model(0).clone())
            .unwrap(),
        rauv_geometry::ModularSpec::new(32, 16)
            .build(karst().thruster_model(0).clone())
            .unwrap(),
    ];
    let mut rng = crate::lsq::tests::Rng::new(11);
    let (mut thrust_held, mut joint_held, mut curvature, mut convexified) = (0, 0, 0, 0);
    for robot in &robots {
        let (nj, n) = (robot.joint_count(), robot.thruster_count());
        let mut dense = Predictor::with_path(robot, PredictorPath::Dense);
        let mut low = Predictor::with_path(robot, PredictorPath::LowRank);
        for case in 0..150 {
            // Thrusts near their limits, demands beyond the attainable set and a slack
            // weight that insists on them in some.
            let reach = if case % 2 == 0 { 0.5 } else { 0.95 };
            let demand = rng.uniform(1.0, 20.0) * n as f64;
            let limit = if case % 3 == 0 { 100.0 } else { 1e5 };
            let point = RandomPoint::new(robot, &mut rng, reach, demand);
            let at = point.at(limit);
            dense.build(robot, &at);
            low.build(robot, &at);
            let scale = dense
                .curvature
                .schur
                .iter()
                .fold(1.0, |m: f64, v| m.max(v.abs()));
            for (d, l) in dense.schur_complement().iter().zip(low.schur_complement()) {
                assert!(
                    (d - l).abs() <= 1e-9 * scale,
                    "{n}/{nj} case {case}: S {d} vs {l}"
                );
            }
            assert_eq!(
                dense.convexified(),
                low.convexified(),
                "{n}/{nj} case {case}"
            );
            assert!((dense.hessian_shift() - low.hessian_shift()).abs() <= 1e-9 * scale);
            assert!(dense.solve(200).converged && low.solve(200).converged);
            let (vd, vl) = (
                dense.exact_objective(dense.step()),
                dense.exact_objective(low.step()),
            );
            assert!(
                (vd - vl).abs() <= 1e-9 * (1.0 + vd.abs()),
                "{n}/{nj} case {case}: {vd} vs {vl}"
            );
            for (k, d) in low.step().iter().enumerate() {
                assert!(
                    low.qp.lo[k] <= *d && *d <= low.qp.hi[k],
                    "{n}/{nj} case {case}: {k}"
                );
            }
            let gap = (dense.multipliers() - low.multipliers()).norm();
            assert!(
                gap <= 1e-5 * (1.0 + dense.multipliers().norm()),
                "{n}/{nj} case {case}: multipliers {gap}"
            );
            let at_bound =
                |k: usize| low.step()[k] == low.qp.lo[k] || low.step()[k] == low.qp.hi[k];
            thrust_held += usize::from((nj..nj + n).any(at_bound));
            joint_held += usize::from((0..nj).any(at_bound));
            // Where the exact S has negative curvature both paths try the candidate
            // steps (a tie between a candidate and the convexified step may go
            // either way: the objectives above agree).
            curvature += usize::from(low.curvature.smallest < 0.0);
            convexified += usize::from(low.convexified());
        }
    }
    // The instances exercise every branch of the active-set method.
    assert!(
        thrust_held > 100 && joint_held > 100,
        "{thrust_held} {joint_held}"
    );
    assert!(
        curvature > 50 && convexified > 50,
        "{curvature} {convexified}"
    );
}
