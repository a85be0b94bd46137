//! One allocation step (the control loop's cost) for each mode.
//!
//! The karst robot runs a 200-sample wrench sequence in a loop: surge with a slowly
//! turning heave, sway and yaw demand, so that the angles keep moving, bounds come and go,
//! and the dead zone is crossed. Criterion reports the time of one `step` (predictor,
//! corrector, dead-zone compensation and PWM for `dynamic`); the allocator state carries
//! from sample to sample as in a control loop. `rauv bench` gives medians and p99 over
//! random sequences; this bench is for profiling and regressions.
//!
//! `small-demand/*`: one `fixed` step at 70/70 on a 200-sample sequence of demands of 0.2
//! to 4 N (torques of a few tenths of N m, turning slowly in direction), where thrusts
//! fall in the dead zone: the dead-zone searches and objectives side by side (`rauv
//! bench`'s random demands are mostly large, so there the exact search rarely runs).

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::Criterion;
use nalgebra::Vector6;
use rauv_allocator::{Allocator, DeadZoneSearch, Mode, Objective, Settings};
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

fn small_demands() -> Vec<Vector6<f64>> {
    (0..SAMPLES)
        .map(|k| {
            let t = TAU * k as f64 / SAMPLES as f64;
            let size = 2.1 + 1.9 * (3.0 * t).sin();
            Vector6::new(
                size * t.cos(),
                size * 0.6 * (2.0 * t).sin(),
                size * 0.5 * t.sin(),
                0.05 * (5.0 * t).sin(),
                0.2 * size * (3.0 * t).cos(),
                0.1 * size * t.sin(),
            )
        })
        .collect()
}

/// Times `step` over the sequence `ws` in a loop, as `name`.
fn bench_steps(c: &mut Criterion, name: &str, settings: Settings, ws: &[Vector6<f64>]) {
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads");
    let held = matches!(settings.mode, Mode::Fixed | Mode::Pinv);
    let mut allocator = Allocator::new(robot, settings).expect("valid settings");
    if held {
        allocator
            .reset(&[70f64.to_radians(), 70f64.to_radians()])
            .expect("angles in range");
    }
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % SAMPLES;
            black_box(allocator.step(black_box(&ws[k])).expect("finite").energy)
        })
    });
}

fn step(c: &mut Criterion) {
    let ws = wrenches();
    for mode in Mode::ALL {
        let settings = Settings {
            mode,
            ..Settings::default()
        };
        bench_steps(c, &format!("step/{mode}"), settings, &ws);
    }
    let ws = small_demands();
    for (name, dead_zone_search, objective) in [
        ("candidates", DeadZoneSearch::Candidates, Objective::Effort),
        ("exact", DeadZoneSearch::Exact, Objective::Effort),
        ("electrical", DeadZoneSearch::Exact, Objective::Electrical),
    ] {
        let settings = Settings {
            mode: Mode::Fixed,
            dead_zone_search,
            objective,
            ..Settings::default()
        };
        bench_steps(c, &format!("small-demand/{name}"), settings, &ws);
    }
}

// What `criterion_group!`/`criterion_main!` expand to, written out so the workspace's
// `missing_docs` lint has nothing undocumented to flag.
fn main() {
    let mut c = Criterion::default().configure_from_args();
    step(&mut c);
    c.final_summary();
}
