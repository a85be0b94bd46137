//! The corrector (eq. 15) against the `wls-alloc` crate on identical problems.
//!
//! Problems: the karst robot (7 thrusters) along a 100-sample trajectory in which both
//! joint angles sweep their range and the wrench is `A(alpha) F0` with `F0` swinging 30 %
//! beyond the thrust box, so part of the samples saturate (unattainable wrench) and the
//! active set changes along the way. "warm" solves the samples in order, each from the
//! previous solution and active set (the control loop); "cold" starts each from `F = 0`
//! with every thruster free. Criterion's time is for the 100 samples.
//!
//! Matching the problems: `wls-alloc` solves `min ||A_ls u - b_ls||^2` on the box; its
//! `setup_a`/`setup_b` would build `A_ls = [Wv G; gamma Wu]`, `b_ls = [Wv v; gamma Wu
//! u_pref]` with `gamma` picked from a condition-number target and `Wu` normalised. We
//! bypass that and hand its `raw::solve` exactly our `M = [W_B A; W_F]`, `b = [W_B w; 0]`
//! (that is `Wv = W_B = 1e5`, `gamma Wu = W_F = 1`, `u_pref = 0`), built each sample as our
//! corrector builds `M` each sample. `wls-alloc` is `f32` throughout (its only type); ours
//! is `f64`. Both get 100 iterations at most.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::Criterion;
use rauv_allocator::corrector::Corrector;
use rauv_geometry::Robot;
use wls_alloc::{raw, ExitCode, MatA, VecN};

const NU: usize = 7;
const NV: usize = 6;
const NC: usize = NU + NV;
const SAMPLES: usize = 100;
const THRUST_WEIGHT: f64 = 1.0;
const WRENCH_WEIGHT: f64 = 1e5;
const MAX_ITERATIONS: usize = 100;

/// One sample: `A` (6 x 7 column-major) and the desired wrench.
struct Sample {
    a: Vec<f64>,
    wrench: [f64; 6],
}

fn trajectory(robot: &Robot, lo: f64, hi: f64) -> Vec<Sample> {
    let (centre, radius) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
    (0..SAMPLES)
        .map(|k| {
            let t = k as f64 / SAMPLES as f64;
            let alpha: Vec<f64> = robot
                .joints()
                .iter()
                .enumerate()
                .map(|(j, joint)| {
                    let s = 0.5 - 0.5 * (TAU * t + j as f64).cos();
                    joint.min_rad + s * (joint.max_rad - joint.min_rad)
                })
                .collect();
            let a = robot.configuration_matrix(&alpha).as_slice().to_vec();
            let mut wrench = [0.0; 6];
            for j in 0..NU {
                let f0 =
                    centre + 1.3 * radius * (TAU * t * (1.0 + j as f64 / 3.0) + j as f64).sin();
                for (i, w) in wrench.iter_mut().enumerate() {
                    *w += a[j * 6 + i] * f0;
                }
            }
            Sample { a, wrench }
        })
        .collect()
}

/// `wls-alloc`'s state for one run: working set and solution.
struct WlsState {
    us: VecN<NU>,
    ws: [i8; NU],
}

fn wls_solve(
    sample: &Sample,
    umin: &VecN<NU>,
    umax: &VecN<NU>,
    state: &mut WlsState,
) -> wls_alloc::SolverStats {
    let mut a_ls = MatA::<NC, NU>::zeros();
    for j in 0..NU {
        for i in 0..NV {
            a_ls[(i, j)] = (WRENCH_WEIGHT * sample.a[j * 6 + i]) as f32;
        }
        a_ls[(NV + j, j)] = THRUST_WEIGHT as f32;
    }
    let mut b_ls = VecN::<NC>::zeros();
    for i in 0..NV {
        b_ls[i] = (WRENCH_WEIGHT * sample.wrench[i]) as f32;
    }
    raw::solve::<NU, NV, NC>(
        &a_ls,
        &b_ls,
        umin,
        umax,
        &mut state.us,
        &mut state.ws,
        MAX_ITERATIONS,
    )
}

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    );
    let robot = Robot::from_file(path).expect("karst robot loads");
    assert_eq!(robot.thruster_count(), NU);
    let (lo, hi) = (
        robot.thruster_model(0).min_thrust_n(),
        robot.thruster_model(0).max_thrust_n(),
    );
    let samples = trajectory(&robot, lo, hi);
    let (lo_v, hi_v) = (vec![lo; NU], vec![hi; NU]);
    let umin = VecN::<NU>::from_element(lo as f32);
    let umax = VecN::<NU>::from_element(hi as f32);
    let mut corrector = Corrector::new(NU, &[THRUST_WEIGHT; NU], &[WRENCH_WEIGHT; 6]);

    // Once, outside the timing: iterations and agreement of the two solvers.
    let mut forces = vec![0.0; NU];
    let mut state = WlsState {
        us: VecN::zeros(),
        ws: [0; NU],
    };
    let (mut ours_max, mut theirs_max, mut ours_sum, mut theirs_sum) = (0, 0, 0, 0);
    let (mut diff_max, mut saturated, mut theirs_failed) = (0.0f64, 0, 0);
    for s in &samples {
        let out = corrector.solve(&s.a, &s.wrench, &lo_v, &hi_v, &mut forces, MAX_ITERATIONS);
        assert!(out.converged);
        let stats = wls_solve(s, &umin, &umax, &mut state);
        theirs_failed += usize::from(stats.exit_code != ExitCode::Success);
        ours_max = ours_max.max(out.iterations);
        ours_sum += out.iterations;
        theirs_max = theirs_max.max(stats.iterations);
        theirs_sum += stats.iterations;
        saturated += usize::from(forces.iter().any(|&f| f == lo || f == hi));
        for (f, u) in forces.iter().zip(state.us.iter()) {
            diff_max = diff_max.max((f - *u as f64).abs());
        }
    }
    eprintln!(
        "warm trajectory, {SAMPLES} samples ({saturated} saturated): iterations ours max {ours_max} \
         mean {:.2}, wls-alloc max {theirs_max} mean {:.2} ({theirs_failed} not Success); \
         max |F_ours - F_wls| = {diff_max:.3e} N",
        ours_sum as f64 / SAMPLES as f64,
        theirs_sum as f64 / SAMPLES as f64,
    );

    let (mut ours_cold, mut theirs_cold) = (0, 0);
    for s in &samples {
        corrector.forget_active_set();
        forces.fill(0.0);
        ours_cold += corrector
            .solve(&s.a, &s.wrench, &lo_v, &hi_v, &mut forces, MAX_ITERATIONS)
            .iterations;
        state.ws = [0; NU];
        state.us.fill(0.0);
        theirs_cold += wls_solve(s, &umin, &umax, &mut state).iterations;
    }
    eprintln!(
        "cold: mean iterations ours {:.2}, wls-alloc {:.2}",
        ours_cold as f64 / SAMPLES as f64,
        theirs_cold as f64 / SAMPLES as f64,
    );

    let mut group = c.benchmark_group("corrector_100_samples");
    group.bench_function("rauv_warm", |bench| {
        bench.iter(|| {
            for s in &samples {
                black_box(corrector.solve(
                    &s.a,
                    black_box(&s.wrench),
                    &lo_v,
                    &hi_v,
                    &mut forces,
                    MAX_ITERATIONS,
                ));
            }
        })
    });
    group.bench_function("wls_alloc_warm", |bench| {
        bench.iter(|| {
            for s in &samples {
                black_box(wls_solve(black_box(s), &umin, &umax, &mut state));
            }
        })
    });
    group.bench_function("rauv_cold", |bench| {
        bench.iter(|| {
            for s in &samples {
                corrector.forget_active_set();
                forces.fill(0.0);
                black_box(corrector.solve(
                    &s.a,
                    black_box(&s.wrench),
                    &lo_v,
                    &hi_v,
                    &mut forces,
                    MAX_ITERATIONS,
                ));
            }
        })
    });
    group.bench_function("wls_alloc_cold", |bench| {
        bench.iter(|| {
            for s in &samples {
                state.ws = [0; NU];
                state.us.fill(0.0);
                black_box(wls_solve(black_box(s), &umin, &umax, &mut state));
            }
        })
    });
    group.finish();
}

// What `criterion_group!`/`criterion_main!` expand to, written out so the workspace's
// `missing_docs` lint has nothing undocumented to flag.
fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
}
