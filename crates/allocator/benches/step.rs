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
//!
//! `held-cruise/*`: `dynamic` from 45/45 on one demand held for good (4 N of surge with a
//! little heave and yaw, the ellipse's cruise), with each objective: the supervisor's
//! electrical passes (a whole map every `horizon_s` and a half) priced at their share of
//! the samples, which the 20-sample sequences of `rauv bench` never reach.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::Criterion;
use nalgebra::Vector6;
use rauv_allocator::{Allocator, DeadZoneSearch, Mode, Objective, RunContext, Settings};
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

/// The cruise demand of `held-cruise/*`.
const CRUISE: [f64; 6] = [4.0, 0.0, 0.3, 0.0, 0.0, 0.05];

/// Times `step` over the sequence `ws` in a loop, as `name`.
fn bench_steps(c: &mut Criterion, name: &str, mode: Mode, settings: Settings, ws: &[Vector6<f64>]) {
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads");
    let held = matches!(mode, Mode::Fixed | Mode::Pinv);
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot, run, settings).expect("valid settings");
    if held {
        allocator
            .reset(&[70f64.to_radians(), 70f64.to_radians()])
            .expect("angles in range");
    }
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % ws.len();
            black_box(allocator.step(black_box(&ws[k])).expect("finite").energy)
        })
    });
}

fn step(c: &mut Criterion) {
    let ws = wrenches();
    for mode in Mode::ALL {
        bench_steps(c, &format!("step/{mode}"), mode, Settings::default(), &ws);
    }
    let ws = small_demands();
    for (name, dead_zone_search, objective) in [
        ("candidates", DeadZoneSearch::Candidates, Objective::Effort),
        ("exact", DeadZoneSearch::Exact, Objective::Effort),
        ("electrical", DeadZoneSearch::Exact, Objective::Electrical),
    ] {
        let settings = Settings {
            dead_zone_search,
            objective,
            ..Settings::default()
        };
        bench_steps(
            c,
            &format!("small-demand/{name}"),
            Mode::Fixed,
            settings,
            &ws,
        );
    }
    let cruise = [Vector6::from(CRUISE)];
    for (name, objective) in [
        ("effort", Objective::Effort),
        ("electrical", Objective::Electrical),
    ] {
        let settings = Settings {
            dead_zone_search: DeadZoneSearch::Exact,
            objective,
            ..Settings::default()
        };
        let name = format!("held-cruise/{name}");
        bench_steps(c, &name, Mode::Dynamic, settings, &cruise);
    }
}

// What `criterion_group!`/`criterion_main!` expand to, written out so the workspace's
// `missing_docs` lint has nothing undocumented to flag.
fn main() {
    let mut c = Criterion::default().configure_from_args();
    step(&mut c);
    c.final_summary();
}
