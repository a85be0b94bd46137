//! `BoxLsq::solve` and `Corrector::solve` (both paths) do not touch the heap (counted by
//! a global allocator; one test in this binary, so no other thread allocates meanwhile).

use rauv_allocator::corrector::{Corrector, CorrectorPath, LOW_RANK_MIN_THRUSTERS};
use rauv_allocator::lsq::{BoxLsq, LsqProblem};
use rauv_geometry::{ModularSpec, Robot};

#[global_allocator]
static ALLOCATOR: rauv_testkit::CountingAllocator = rauv_testkit::CountingAllocator;

#[test]
fn solves_do_not_allocate() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    );
    let robot = Robot::from_file(path).expect("karst robot loads");
    let n = robot.thruster_count();
    let (lo, hi) = (
        vec![robot.thruster_model(0).min_thrust_n(); n],
        vec![robot.thruster_model(0).max_thrust_n(); n],
    );
    // Matrices at a few angles, and wrenches from small to far beyond the attainable set,
    // so that bounds are added and released during the counted solves.
    let matrices: Vec<Vec<f64>> = [[45.0f64, 45.0], [70.0, 60.0], [90.0, 90.0]]
        .iter()
        .map(|deg| {
            let alpha = [deg[0].to_radians(), deg[1].to_radians()];
            robot.configuration_matrix(&alpha).as_slice().to_vec()
        })
        .collect();
    let wrenches = [
        [1.0, 0.0, 0.5, 0.0, 0.1, 0.0],
        [400.0, -300.0, 250.0, 40.0, -60.0, 30.0],
        [-80.0, 20.0, -10.0, 5.0, 0.0, -3.0],
    ];
    let mut corrector = Corrector::new(n, &vec![1.0; n], &[1e5; 6]);
    let mut forces = vec![0.0; n];
    // A modular robot on the low-rank path, with the same demands (scaled to its size).
    let big = ModularSpec::new(2 * LOW_RANK_MIN_THRUSTERS, 4)
        .build(robot.thruster_model(0).clone())
        .expect("modular robot builds");
    let nb = big.thruster_count();
    let (lo_b, hi_b) = (vec![lo[0]; nb], vec![hi[0]; nb]);
    let big_a = big
        .configuration_matrix(&[0.3, 0.9, 1.2, 0.1])
        .as_slice()
        .to_vec();
    let mut big_corrector = Corrector::new(nb, &vec![1.0; nb], &[1e5; 6]);
    assert_eq!(big_corrector.path(), CorrectorPath::LowRank);
    let mut big_forces = vec![0.0; nb];
    let scale = (nb / n) as f64;
    let mut lsq = BoxLsq::new(6, n);
    let mut x = vec![0.0; n];

    assert!(rauv_testkit::counter_works());
    let (mut saturated, mut saturated_big) = (0, 0);
    let (count, ()) = rauv_testkit::allocations_during(|| {
        for a in &matrices {
            for w in &wrenches {
                let out = corrector.solve(a, w, &lo, &hi, &mut forces, 100);
                assert!(out.converged);
                saturated += usize::from(out.iterations > 1);
                corrector.forget_active_set();
                let wb = w.map(|v| scale * v);
                let out = big_corrector.solve(&big_a, &wb, &lo_b, &hi_b, &mut big_forces, 1000);
                assert!(out.converged);
                saturated_big += usize::from(out.iterations > 1);
                assert_eq!(big_corrector.gradient().len(), nb);
                // The bare solver on the unweighted 6 x n problem.
                let p = LsqProblem {
                    rows: 6,
                    cols: n,
                    m: a,
                    b: w,
                    lo: &lo,
                    hi: &hi,
                };
                assert!(lsq.solve(&p, &mut x, 100).converged);
                assert_eq!(lsq.gradient().len(), n);
            }
        }
    });
    assert_eq!(count, 0, "solves allocated {count} times");
    assert!(saturated > 0, "some solve must change the active set");
    assert!(
        saturated_big > 0,
        "some low-rank solve must change the active set"
    );
}
