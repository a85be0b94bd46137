//! One allocation step (the control loop's cost) for each mode.
//!
//! The karst robot runs a 200-sample wrench sequence in a loop: surge with a slowly
//! turning heave, sway and yaw demand, so that the angles keep moving, bounds come and go,
//! and the dead zone is crossed. Criterion reports the time of one `step` (predictor,
//! corrector, dead-zone compensation and PWM for `dynamic`); the allocator state carries
//! from sample to sample as in a control loop. `rauv bench` gives medians and p99 over
//! random sequences; this bench is for profiling and regressions.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::Criterion;
use nalgebra::Vector6;
use rauv_allocator::{Allocator, Mode, Settings};
use rauv_geometry::Robot;

const SAMPLES: usize = 200;

fn wrenches() -> Vec<Vector6<f64>> {
    (0..SAMPLES)
        .map(|k| {
            let t = TAU * k as f64 / SAMPLES as f64;
            Vector6::new(
                25.0 + 10.0 * t.sin(),
                6.0 * (2.0 * t).sin(),
                8.0 * t.cos(),
                0.2 * (3.0 * t).sin(),
                1.0 * t.sin(),
                1.5 * (2.0 * t).cos(),
            )
        })
        .collect()
}

fn step(c: &mut Criterion) {
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads");
    let ws = wrenches();
    for mode in Mode::ALL {
        let settings = Settings {
            mode,
            ..Settings::default()
        };
        let mut allocator = Allocator::new(robot.clone(), settings).expect("valid settings");
        if mode == Mode::Fixed || mode == Mode::Pinv {
            allocator
                .reset(&[70f64.to_radians(), 70f64.to_radians()])
                .expect("angles in range");
        }
        let mut k = 0;
        c.bench_function(&format!("step/{mode}"), |b| {
            b.iter(|| {
                k = (k + 1) % SAMPLES;
                black_box(allocator.step(black_box(&ws[k])).expect("finite").energy)
            })
        });
    }
}

// What `criterion_group!`/`criterion_main!` expand to, written out so the workspace's
// `missing_docs` lint has nothing undocumented to flag.
fn main() {
    let mut c = Criterion::default().configure_from_args();
    step(&mut c);
    c.final_summary();
}
