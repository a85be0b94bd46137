//! Step times on one demand held for good in `dynamic` mode with the exact dead zone, for
//! each objective: with `electrical` the samples of the supervisor's passes (which price
//! map points by the exact electrical allocation) apart from the others, and with `effort`
//! the samples of the basin search (local steps from spread starts). `rauv bench`'s
//! 20-sample sequences never reach a long regime; docs/performance.md quotes this.
//!
//! Run with `cargo run --release -p rauv-allocator --example held_step_times [STEPS]
//! [FX FY FZ TX TY TZ]` (default 6000 samples, 4 N of surge with a little heave and yaw:
//! the ellipse's cruise).

use std::time::Instant;

use nalgebra::Vector6;
use rauv_allocator::{Allocator, DeadZoneSearch, Mode, Objective, RunContext, Settings};
use rauv_geometry::Robot;

/// Samples left out at the start: the joints leave 45/45 and the first regime settles.
const SETTLING: usize = 500;

fn report(label: &str, times: &mut [f64]) {
    if times.is_empty() {
        println!("{label:<22} none");
        return;
    }
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q) as usize] / 1e3;
    println!(
        "{label:<22} {:>6} {:>10.1} {:>10.1} {:>10.1}",
        times.len(),
        at(0.5),
        at(0.99),
        at(1.0)
    );
}

fn main() {
    let args: Result<Vec<f64>, _> = std::env::args().skip(1).map(|a| a.parse()).collect();
    let (steps, demand) = match args.as_deref() {
        Ok([]) => (6000, Vector6::new(4.0, 0.0, 0.3, 0.0, 0.0, 0.05)),
        Ok([steps]) => (*steps as usize, Vector6::new(4.0, 0.0, 0.3, 0.0, 0.0, 0.05)),
        Ok([steps, w @ ..]) if w.len() == 6 => (*steps as usize, Vector6::from_column_slice(w)),
        _ => {
            eprintln!("usage: held_step_times [STEPS [FX FY FZ TX TY TZ]] (numbers)");
            std::process::exit(2);
        }
    };
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads");
    println!(
        "{:<22} {:>6} {:>10} {:>10} {:>10}",
        "samples", "count", "median us", "p99 us", "max us"
    );
    for objective in [Objective::Effort, Objective::Electrical] {
        let settings = Settings {
            dead_zone_search: DeadZoneSearch::Exact,
            objective,
            ..Settings::default()
        };
        let run = RunContext {
            mode: Mode::Dynamic,
            ..RunContext::default()
        };
        let mut allocator = Allocator::new(robot.clone(), run, settings).expect("valid");
        let (mut pass, mut search, mut other) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..steps {
            let start = Instant::now();
            let status = allocator.step(&demand).expect("finite").status;
            let ns = start.elapsed().as_nanos() as f64;
            // The basin search runs early in the regime: its samples are kept from the start.
            if status.search_steps > 0 {
                search.push(ns);
            } else if k >= SETTLING {
                if status.configurations_priced > 0 {
                    &mut pass
                } else {
                    &mut other
                }
                .push(ns);
            }
        }
        if objective == Objective::Electrical {
            report("electrical, pass", &mut pass);
            report("electrical, other", &mut other);
        } else {
            report("effort, basin search", &mut search);
            report("effort, other", &mut other);
        }
    }
}
