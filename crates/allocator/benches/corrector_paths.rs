//! The corrector's two paths on the same problems: where the low-rank one overtakes the
//! dense one ([`LOW_RANK_MIN_THRUSTERS`] is set from this bench).
//!
//! Problems: modular robots (`ModularSpec::new(n, 2)`, karst's thruster model) at fixed
//! random angles, a 50-sample sequence of demands `A F0` with `F0` drawn in the thrust box
//! blown up by `sqrt(n)` on every third sample (so that bounds come and go), solved in
//! order with warm starts as the control loop does. Criterion's time is for the 50 samples.

use std::hint::black_box;

use criterion::Criterion;
use rauv_allocator::corrector::{Corrector, CorrectorPath, LOW_RANK_MIN_THRUSTERS};
use rauv_geometry::{ModularSpec, Robot};

const SAMPLES: usize = 50;
const SIZES: [usize; 7] = [4, 7, 8, 16, 32, 64, 128];
const WRENCH_WEIGHT: f64 = 1e5;
/// Joint angle of every joint (rad), inside the modular joints' 0..90 deg.
const ANGLE_RAD: f64 = 0.6;

/// Deterministic uniform numbers in `[-1, 1)` (xorshift), so both paths see one sequence.
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn problems(n: usize) -> (Vec<f64>, Vec<[f64; 6]>, f64) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    );
    let karst = Robot::from_file(path).expect("karst robot loads");
    let robot = ModularSpec::new(n, 2.min(n))
        .build(karst.thruster_model(0).clone())
        .expect("modular robot builds");
    let alpha = vec![ANGLE_RAD; robot.joint_count()];
    let a = robot.configuration_matrix(&alpha).as_slice().to_vec();
    let hi = robot.thruster_model(0).max_thrust_n();
    let mut state = 0x9e37_79b9_7f4a_7c15;
    let wrenches = (0..SAMPLES)
        .map(|k| {
            let blow = if k % 3 == 2 { (n as f64).sqrt() } else { 0.5 };
            let mut w = [0.0; 6];
            for j in 0..n {
                let f = blow * hi * uniform(&mut state);
                for (i, wi) in w.iter_mut().enumerate() {
                    *wi += a[j * 6 + i] * f;
                }
            }
            w
        })
        .collect();
    (a, wrenches, hi)
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    for n in SIZES {
        let (a, wrenches, hi) = problems(n);
        let (lo, hi) = (vec![-hi; n], vec![hi; n]);
        for (name, path) in [
            ("dense", CorrectorPath::Dense),
            ("low-rank", CorrectorPath::LowRank),
        ] {
            let mut corrector = Corrector::with_path(n, &vec![1.0; n], &[WRENCH_WEIGHT; 6], path);
            let mut forces = vec![0.0; n];
            c.bench_function(&format!("corrector-path/{name}/{n}"), |b| {
                b.iter(|| {
                    for w in &wrenches {
                        corrector.solve(&a, w, &lo, &hi, &mut forces, 10 * n);
                    }
                    black_box(&forces);
                })
            });
        }
    }
    eprintln!("low-rank path from {LOW_RANK_MIN_THRUSTERS} thrusters");
    c.final_summary();
}
