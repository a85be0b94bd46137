//! The predictor QP against independent references: finite-difference Hessians, the QP's
//! KKT conditions formed here, Clarabel on the original slack form, the sensitivity of the
//! optimal cost (multiplier sign), and Theorem 1 (first-order prediction).

mod common;

use common::{hessian_fd, jalpha_fd, karst, wrench_of};
use nalgebra::{DMatrix, DVector, SymmetricEigen, Vector6};
use proptest::prelude::*;
use rauv_allocator::predictor::{Linearisation, Predictor};
use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_geometry::Robot;

const RHO: f64 = 1e6;
const EPS: f64 = 1e-3;

/// A point to linearise at, with the step box of a rate limit (or the whole angle box).
struct Point {
    alpha: Vec<f64>,
    forces: Vec<f64>,
    lambda: Vector6<f64>,
    w: Vector6<f64>,
}

fn thrust_box(robot: &Robot) -> [f64; 2] {
    [
        robot.thruster_model(0).min_thrust_n(),
        robot.thruster_model(0).max_thrust_n(),
    ]
}

/// The angle-step box: the joint box, intersected with `+-rate` when given.
fn step_box(robot: &Robot, alpha: &[f64], rate: Option<f64>) -> (Vec<f64>, Vec<f64>) {
    let lo = robot
        .joints()
        .iter()
        .zip(alpha)
        .map(|(j, a)| (j.min_rad - a).max(rate.map_or(f64::NEG_INFINITY, |r| -r)))
        .collect();
    let hi = robot
        .joints()
        .iter()
        .zip(alpha)
        .map(|(j, a)| (j.max_rad - a).min(rate.unwrap_or(f64::INFINITY)))
        .collect();
    (lo, hi)
}

fn build(robot: &Robot, p: &Point, rate: Option<f64>, limit: f64) -> Predictor {
    let (lo, hi) = step_box(robot, &p.alpha, rate);
    let n = robot.thruster_count();
    let [f_lo, f_hi] = thrust_box(robot).map(|f| vec![f; n]);
    let mut pred = Predictor::new(robot);
    pred.build(
        robot,
        &Linearisation {
            alpha_rad: &p.alpha,
            forces_n: &p.forces,
            multipliers: &p.lambda,
            wrench: &p.w,
            dalpha_lo: &lo,
            dalpha_hi: &hi,
            thrust_lo_n: &f_lo,
            thrust_hi_n: &f_hi,
            slack_weight: RHO,
            min_eigenvalue: EPS,
            multiplier_limit: limit,
        },
    );
    pred
}

/// Full-step SQP from `p` at its wrench with the whole angle box, to a step below 1e-13.
fn converge(robot: &Robot, mut p: Point) -> Point {
    let nj = robot.joint_count();
    for _ in 0..200 {
        let mut pred = build(robot, &p, None, f64::INFINITY);
        assert!(pred.solve(100).converged);
        let dx = pred.step().to_vec();
        for (a, d) in p.alpha.iter_mut().zip(&dx[..nj]) {
            *a += d;
        }
        for (f, d) in p.forces.iter_mut().zip(&dx[nj..]) {
            *f += d;
        }
        p.lambda = *pred.multipliers();
        if dx.iter().all(|d| d.abs() < 1e-13) {
            return p;
        }
    }
    panic!("the SQP did not converge");
}

/// A converged point of the karst robot for `w`, found from the allocator's converged mode.
fn converged_point(robot: &Robot, w: Vector6<f64>) -> Point {
    let run = RunContext {
        mode: Mode::Converged,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot.clone(), run, Settings::default()).unwrap();
    for _ in 0..100 {
        allocator.step(&w).unwrap();
    }
    converge(
        robot,
        Point {
            alpha: allocator.alpha_rad().to_vec(),
            forces: allocator.linearisation_forces_n().to_vec(),
            lambda: *allocator.multipliers(),
            w,
        },
    )
}

/// The QP's Hessian `T = H + rho B^T B` and linear term `q = g - rho B^T r`, built here
/// from finite differences (H, J_alpha) and the dense A.
fn qp_from_scratch(
    robot: &Robot,
    p: &Point,
    h_used: &DMatrix<f64>,
    rho: f64,
) -> (DMatrix<f64>, DVector<f64>) {
    let (nj, n) = (robot.joint_count(), robot.thruster_count());
    let mut b = DMatrix::zeros(6, nj + n);
    b.columns_mut(0, nj)
        .copy_from(&jalpha_fd(robot, &p.alpha, &p.forces));
    b.columns_mut(nj, n)
        .copy_from(&robot.configuration_matrix(&p.alpha));
    let r = p.w - wrench_of(robot, &p.alpha, &p.forces);
    let r = DVector::from_column_slice(r.as_slice());
    let mut g = DVector::zeros(nj + n);
    for i in 0..n {
        g[nj + i] = 2.0 * p.forces[i];
    }
    let t = h_used + rho * b.transpose() * &b;
    let q = g - rho * b.transpose() * r;
    (t, q)
}

fn random_point(robot: &Robot, rng: &mut common::Rng, lambda_scale: f64) -> Point {
    let [f_min, f_max] = thrust_box(robot);
    Point {
        alpha: robot
            .joints()
            .iter()
            .map(|j| rng.uniform(j.min_rad, j.max_rad))
            .collect(),
        forces: (0..robot.thruster_count())
            .map(|_| rng.uniform(0.5 * f_min, 0.5 * f_max))
            .collect(),
        lambda: Vector6::from_fn(|_, _| rng.uniform(-lambda_scale, lambda_scale)),
        w: Vector6::from_fn(|k, _| rng.uniform(-1.0, 1.0) * if k < 3 { 30.0 } else { 3.0 }),
    }
}

/// The Hessian is the exact one (finite differences) unless convexified, and then only its
/// angle block's diagonal is raised, uniformly, by the least amount making S >= eps I.
#[test]
fn hessian_is_exact_or_least_convexified() {
    let robot = karst();
    let nj = robot.joint_count();
    let mut rng = common::Rng(7);
    let (mut exact, mut raised) = (0, 0);
    for case in 0..40 {
        let p = random_point(&robot, &mut rng, if case % 2 == 0 { 5.0 } else { 60.0 });
        let pred = build(&robot, &p, Some(0.05), f64::INFINITY);
        let x: Vec<f64> = p.alpha.iter().chain(&p.forces).copied().collect();
        let h_fd = hessian_fd(&robot, &x, &p.lambda, &p.w);
        let h = pred.hessian();
        let mut diff = &h - &h_fd;
        let scale = 1.0 + h_fd.abs().max();
        if pred.convexified() {
            raised += 1;
            let shift = pred.hessian_shift();
            assert!(shift > 0.0);
            for j in 0..nj {
                assert!((diff[(j, j)] - shift).abs() < 1e-5 * scale, "case {case}");
                diff[(j, j)] = 0.0;
            }
        } else {
            exact += 1;
            assert_eq!(pred.hessian_shift(), 0.0);
        }
        assert!(diff.abs().max() < 1e-5 * scale, "case {case}: {diff}");

        // The Schur complement of T, computed here, is the predictor's, and >= eps I with
        // equality exactly when convexified (the least shift).
        let (t, _) = qp_from_scratch(&robot, &p, &h, RHO);
        let n = robot.thruster_count();
        let t_ff = t.view((nj, nj), (n, n)).into_owned();
        let t_fa = t.view((nj, 0), (n, nj)).into_owned();
        let s = t.view((0, 0), (nj, nj)).into_owned()
            - t_fa.transpose() * t_ff.cholesky().unwrap().solve(&t_fa);
        let s_pred = DMatrix::from_column_slice(nj, nj, pred.schur_complement());
        assert!(
            (&s - &s_pred).abs().max() < 1e-6 * (1.0 + s.abs().max()),
            "case {case}"
        );
        let smallest = SymmetricEigen::new(s).eigenvalues.min();
        if pred.convexified() {
            assert!(
                (smallest - EPS).abs() < 1e-6 * (1.0 + t.abs().max()),
                "case {case}"
            );
        } else {
            assert!(smallest >= EPS);
        }
    }
    assert!(
        exact > 0 && raised > 0,
        "both kinds occur: {exact} exact, {raised} raised"
    );
}

/// An instance whose exact Hessian is indefinite: 45/45 (where the thrust columns are
/// parallel) with large multipliers on the unattainable heave.
#[test]
fn indefinite_instance_is_convexified() {
    let robot = karst();
    let p = Point {
        alpha: vec![45f64.to_radians(); 2],
        forces: vec![3.0; 7],
        lambda: Vector6::new(0.0, 20.0, 50.0, 0.0, 0.0, 0.0),
        w: Vector6::new(21.0, 5.0, 8.0, 0.0, 0.0, 0.0),
    };
    let pred = build(&robot, &p, Some(0.05), f64::INFINITY);
    let x: Vec<f64> = p.alpha.iter().chain(&p.forces).copied().collect();
    let (t_exact, _) = qp_from_scratch(&robot, &p, &hessian_fd(&robot, &x, &p.lambda, &p.w), RHO);
    assert!(
        SymmetricEigen::new(t_exact).eigenvalues.min() < 0.0,
        "the exact QP is nonconvex"
    );
    assert!(pred.convexified());
    let s = DMatrix::from_column_slice(2, 2, pred.schur_complement());
    assert!(SymmetricEigen::new(s).eigenvalues.min() >= EPS * (1.0 - 1e-9));
}

/// The dense step satisfies the KKT conditions of the QP as formed here (finite-difference
/// B, the predictor's Hessian): this checks the least-squares transformation.
#[test]
fn dense_step_satisfies_the_qp_kkt_conditions() {
    let robot = karst();
    let mut rng = common::Rng(11);
    for case in 0..40 {
        let p = random_point(&robot, &mut rng, 30.0);
        let mut pred = build(&robot, &p, Some(0.05), f64::INFINITY);
        assert!(pred.solve(100).converged);
        if pred.took_curvature_step() {
            continue; // the step of a nonconvex model: checked in the Clarabel test
        }
        let (t, q) = qp_from_scratch(&robot, &p, &pred.hessian(), RHO);
        let dx = DVector::from_column_slice(pred.step());
        let grad = &t * &dx + &q;
        let (lo, hi) = step_box(&robot, &p.alpha, Some(0.05));
        let [f_min, f_max] = thrust_box(&robot);
        let nj = robot.joint_count();
        let scale = 1e-6 * (1.0 + q.abs().max());
        for k in 0..dx.len() {
            let (l, u) = if k < nj {
                (lo[k], hi[k])
            } else {
                (f_min - p.forces[k - nj], f_max - p.forces[k - nj])
            };
            assert!(dx[k] >= l - 1e-12 && dx[k] <= u + 1e-12);
            let at_lo = (dx[k] - l).abs() < 1e-9;
            let at_hi = (dx[k] - u).abs() < 1e-9;
            let ok = if at_lo {
                grad[k] >= -scale
            } else if at_hi {
                grad[k] <= scale
            } else {
                grad[k].abs() <= scale
            };
            assert!(
                ok,
                "case {case} k {k}: dx {} grad {} in [{l}, {u}]",
                dx[k], grad[k]
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 32,
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
        )),
        ..ProptestConfig::default()
    })]

    /// Dense active-set QP == Clarabel on the original slack form, to 1e-6. Where the dense
    /// solver took a negative-curvature step, that step's exact objective is no higher than
    /// that of the convexified optimum (to rounding).
    #[test]
    fn dense_qp_equals_clarabel(
        seed in 1u64..u64::MAX,
        scale in 0.0f64..80.0,
        full_rho in any::<bool>(),
    ) {
        let robot = karst();
        let mut rng = common::Rng(seed);
        let p = random_point(&robot, &mut rng, scale);
        // Either rho = 1e6 throughout, or the exact-penalty weight the allocator uses.
        let limit = if full_rho { f64::INFINITY } else { 100.0 };
        let mut dense = build(&robot, &p, Some(0.05), limit);
        prop_assert!(dense.solve(100).converged);
        let mut reference = build(&robot, &p, Some(0.05), limit);
        reference.solve_with_clarabel().unwrap();
        if dense.took_curvature_step() {
            let (vd, vr) = (
                dense.exact_objective(dense.step()),
                dense.exact_objective(reference.step()),
            );
            prop_assert!(vd < vr + 1e-8 * (1.0 + vr.abs()), "{vd} vs {vr}");
        } else {
            // The objectives agree to 1e-8 relative: their size is up to rho ||r||^2 ~ 1e9,
            // and the active-set solver accepts multipliers within 1e-10 of |M| |b|, worth
            // ~1e-9 relative in a direction of curvature eps.
            let (t, q) =
                qp_from_scratch(&robot, &p, &dense.hessian(), dense.slack_weight_used());
            let value = |s: &[f64]| {
                let dx = DVector::from_column_slice(s);
                (0.5 * dx.transpose() * &t * &dx + q.transpose() * &dx)[0]
            };
            let (vd, vr) = (value(dense.step()), value(reference.step()));
            prop_assert!(vd <= vr + 1e-8 * (1.0 + vr.abs()), "{vd} vs {vr}");
            // The steps agree to 1e-6 relative to their size (with rho = 1e6 the condition
            // number reaches 1e10) where the QP is not nearly flat: a convexified Schur
            // complement has curvature eps = 1e-3 in some direction, along which the
            // minimiser is determined only to sqrt(objective rounding / eps).
            let nj = robot.joint_count();
            let s = DMatrix::from_column_slice(nj, nj, dense.schur_complement());
            if SymmetricEigen::new(s).eigenvalues.min() >= 1.0 {
                let size = dense.step().iter().fold(1.0f64, |m, v| m.max(v.abs()));
                for (a, b) in dense.step().iter().zip(reference.step()) {
                    prop_assert!((a - b).abs() < 1e-6 * size, "{a} vs {b}");
                }
                // lambda = rho (r - B dx) amplifies step differences by rho ||B||: compare
                // the slacks -lambda / rho to the step tolerance times ||B||.
                let ds = (dense.multipliers() - reference.multipliers()).norm()
                    / dense.slack_weight_used();
                let b_norm = DMatrix::from_column_slice(6, 9, dense.constraint_jacobian()).norm();
                prop_assert!(ds < 1e-6 * size * b_norm, "{ds}");
            }
        }
    }
}

/// A wrench with an interior converged solution on karst (both joints strictly inside,
/// every thrust strictly inside its box) where the exact Hessian is convex: found once by
/// running the converged mode on a few surge-heave-yaw wrenches.
fn interior_wrench() -> Vector6<f64> {
    Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5)
}

/// dJ*/dw = lambda (the sign convention): central differences of the converged cost.
#[test]
fn multipliers_are_the_cost_sensitivity() {
    let robot = karst();
    let w = interior_wrench();
    let base = converged_point(&robot, w);
    let cost = |p: &Point| {
        let f2: f64 = p.forces.iter().map(|f| f * f).sum();
        let s = wrench_of(&robot, &p.alpha, &p.forces) - p.w;
        f2 + 0.5 * RHO * s.norm_squared() // the penalised problem the QP models
    };
    let h = 1e-3;
    for k in 0..6 {
        let at = |sign: f64| {
            let mut wk = w;
            wk[k] += sign * h;
            let p = converge(
                &robot,
                Point {
                    alpha: base.alpha.clone(),
                    forces: base.forces.clone(),
                    lambda: base.lambda,
                    w: wk,
                },
            );
            cost(&p)
        };
        let fd = (at(1.0) - at(-1.0)) / (2.0 * h);
        assert!(
            (fd - base.lambda[k]).abs() < 1e-4 * (1.0 + base.lambda.norm()),
            "axis {k}: dJ/dw = {fd}, lambda = {}",
            base.lambda[k]
        );
    }
}

/// Theorem 1: from a converged point, the first SQP step for `w + eps dw` is `eps` times
/// the derivative of the solution manifold (central differences of converged solutions).
/// The QP step is linear in `eps` while the active set is unchanged, so the comparison has
/// only the finite-difference error, O(h^2) plus the convergence error / h (1e-13 / 1e-3).
#[test]
fn predictor_step_is_the_solution_derivative() {
    let robot = karst();
    let w = interior_wrench();
    let base = converged_point(&robot, w);
    let nj = robot.joint_count();
    let [f_min, f_max] = thrust_box(&robot);
    for (j, joint) in robot.joints().iter().enumerate() {
        let a = base.alpha[j];
        assert!(
            a > joint.min_rad + 0.05 && a < joint.max_rad - 0.05,
            "interior angle"
        );
    }
    assert!(base
        .forces
        .iter()
        .all(|&f| f > f_min + 1.0 && f < f_max - 1.0));
    assert!(!build(&robot, &base, None, f64::INFINITY).convexified());

    for dw in [
        Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(0.3, -0.5, 0.8, 0.05, -0.1, 0.2),
    ] {
        let eps = 1e-2;
        let mut moved = Point {
            alpha: base.alpha.clone(),
            forces: base.forces.clone(),
            lambda: base.lambda,
            w: w + eps * dw,
        };
        let mut pred = build(&robot, &moved, None, f64::INFINITY);
        assert!(pred.solve(100).converged);
        let step: Vec<f64> = pred.step().iter().map(|d| d / eps).collect();
        let dlambda = (pred.multipliers() - base.lambda) / eps;

        let h = 1e-3;
        let mut solve_at = |sign: f64| {
            moved.w = w + sign * h * dw;
            converge(
                &robot,
                Point {
                    alpha: base.alpha.clone(),
                    forces: base.forces.clone(),
                    lambda: base.lambda,
                    w: moved.w,
                },
            )
        };
        let (up, down) = (solve_at(1.0), solve_at(-1.0));
        let x = |p: &Point| -> Vec<f64> { p.alpha.iter().chain(&p.forces).copied().collect() };
        let derivative: Vec<f64> = x(&up)
            .iter()
            .zip(x(&down))
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect();
        let scale = 1.0 + derivative.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        for k in 0..nj + robot.thruster_count() {
            assert!(
                (step[k] - derivative[k]).abs() < 1e-5 * scale,
                "dx[{k}]/eps = {}, derivative {}",
                step[k],
                derivative[k]
            );
        }
        let dl_fd = (up.lambda - down.lambda) / (2.0 * h);
        assert!((dlambda - dl_fd).norm() < 1e-5 * (1.0 + dl_fd.norm()));
    }
}

/// The slack weight is capped where the residual is large, so that the implied
/// multipliers are bounded by the limit, and is rho near a solution.
#[test]
fn slack_weight_follows_the_exact_penalty() {
    let robot = karst();
    let p = Point {
        alpha: vec![45f64.to_radians(); 2],
        forces: vec![0.0; 7],
        lambda: Vector6::zeros(),
        w: Vector6::new(0.0, 20.0, 0.0, 0.0, 0.0, 0.0),
    };
    let mut pred = build(&robot, &p, Some(0.05), 100.0);
    pred.solve(100);
    // Sway is unattainable at 45/45: lambda = rho_k (r - B dx) with rho_k ||r|| = 100.
    assert!(pred.multipliers().norm() <= 100.0 * (1.0 + 1e-9));
    assert!(pred.multipliers().norm() > 50.0);
    let base = converged_point(&robot, interior_wrench());
    let at_solution = build(&robot, &base, None, 100.0);
    let exact = build(&robot, &base, None, f64::INFINITY);
    assert_eq!(at_solution.hessian(), exact.hessian());
}
