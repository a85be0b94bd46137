//! `rauv bench`: the time of one allocation step per method, over seeded random wrench
//! sequences.
//!
//! Each case draws start angles in the joint box and a wrench sequence (a random start, then
//! a smooth random walk, as a controller produces), and runs it through a fresh allocator
//! per method. Every step is timed on its own; the report gives the median and the 99th
//! percentile over all steps of all cases.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use nalgebra::Vector6;
use rauv_allocator::{
    AllocError, Allocation, Allocator, DeadZoneSearch, Mode, Objective, RunContext, Settings,
};
use rauv_geometry::Robot;
use serde::Serialize;

use crate::load_robot;

/// Samples per wrench sequence.
const STEPS_PER_CASE: usize = 20;
/// Seed of the wrench sequences, so that runs are comparable.
const SEED: u64 = 0x5EED_CA5E_D00D_F00D;
/// Scale of the random wrenches (N, N m): about a third of karst's surge capacity, and
/// lateral forces and torques that are attainable once the arms are open.
const FORCE_SCALE_N: [f64; 3] = [40.0, 15.0, 15.0];
const TORQUE_SCALE_NM: [f64; 3] = [1.0, 3.0, 3.0];
/// Most cases a run takes: 2 million timed steps per method, a few minutes and tens of MB
/// of timings; more says nothing a benchmark needs and could exhaust memory.
const MAX_CASES: usize = 100_000;
/// Fraction of the scale the wrench may move by per sample in the random walk.
const WALK_FRACTION: f64 = 0.05;

/// Arguments of `rauv bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Robot file (TOML). Default: the shipped karst robot.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of random wrench sequences (each of 20 samples). Default 1000.
    #[arg(long, allow_hyphen_values = true, default_value = "1000")]
    cases: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct MethodReport {
    name: &'static str,
    median_ns: u64,
    p99_ns: u64,
}

#[derive(Serialize)]
struct BenchReport {
    cases: usize,
    methods: Vec<MethodReport>,
}

/// xorshift64: a tiny seeded generator (no dependency, same numbers on every machine).
struct Rng(u64);

impl Rng {
    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        2.0 * ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

/// One case: start angles and the wrench of every sample.
struct Case {
    alpha_rad: Vec<f64>,
    wrenches: Vec<Vector6<f64>>,
}

fn cases(robot: &Robot, count: usize) -> Vec<Case> {
    let mut rng = Rng(SEED);
    let scale = Vector6::new(
        FORCE_SCALE_N[0],
        FORCE_SCALE_N[1],
        FORCE_SCALE_N[2],
        TORQUE_SCALE_NM[0],
        TORQUE_SCALE_NM[1],
        TORQUE_SCALE_NM[2],
    );
    (0..count)
        .map(|_| {
            let alpha_rad = robot
                .joints
                .iter()
                .map(|j| j.min_rad + 0.5 * (rng.symmetric() + 1.0) * (j.max_rad - j.min_rad))
                .collect();
            let mut w = Vector6::from_fn(|k, _| scale[k] * rng.symmetric());
            let wrenches = (0..STEPS_PER_CASE)
                .map(|_| {
                    w += Vector6::from_fn(|k, _| WALK_FRACTION * scale[k] * rng.symmetric());
                    w
                })
                .collect();
            Case {
                alpha_rad,
                wrenches,
            }
        })
        .collect()
}

type StepFn = fn(&mut Allocator, &Vector6<f64>) -> Result<(), AllocError>;

fn dense(a: &mut Allocator, w: &Vector6<f64>) -> Result<(), AllocError> {
    a.step(w).map(|out: &Allocation| {
        std::hint::black_box(out.energy);
    })
}

fn clarabel(a: &mut Allocator, w: &Vector6<f64>) -> Result<(), AllocError> {
    a.step_with_clarabel_predictor(w).map(|out| {
        std::hint::black_box(out.energy);
    })
}

/// A method: a mode (at the paper's sample time), a dead-zone search and an objective.
fn method(
    mode: Mode,
    dead_zone_search: DeadZoneSearch,
    objective: Objective,
) -> (RunContext, Settings) {
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    let settings = Settings {
        dead_zone_search,
        objective,
        ..Settings::default()
    };
    (run, settings)
}

/// Times every step of every case for one method; returns the sorted step times (ns).
fn time_method(
    robot: &Robot,
    cases: &[Case],
    (run, settings): (RunContext, Settings),
    step: StepFn,
) -> Result<Vec<u64>> {
    let mut allocator = Allocator::new(robot.clone(), run, settings)?;
    let mut times = Vec::with_capacity(cases.len() * STEPS_PER_CASE);
    for case in cases {
        allocator.reset(&case.alpha_rad)?;
        for w in &case.wrenches {
            let start = Instant::now();
            step(&mut allocator, w)?;
            times.push(start.elapsed().as_nanos() as u64);
        }
    }
    times.sort_unstable();
    Ok(times)
}

/// The `q`-quantile of sorted samples (nearest rank).
fn quantile(sorted: &[u64], q: f64) -> u64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Runs `rauv bench`.
pub fn bench(args: BenchArgs) -> Result<()> {
    let count: usize = args
        .cases
        .trim()
        .parse()
        .ok()
        .filter(|&n| (1..=MAX_CASES).contains(&n))
        .with_context(|| {
            format!(
                "--cases: `{}` is not a whole number from 1 to {MAX_CASES}",
                args.cases
            )
        })?;
    let robot = load_robot(args.robot)?;
    let cases = cases(&robot, count);
    let (candidates, exact) = (DeadZoneSearch::Candidates, DeadZoneSearch::Exact);
    let (effort, electrical) = (Objective::Effort, Objective::Electrical);
    let (dynamic, local, fixed) = (Mode::Dynamic, Mode::Local, Mode::Fixed);
    let methods: [(&'static str, (RunContext, Settings), StepFn); 9] = [
        ("dynamic", method(dynamic, candidates, effort), dense),
        ("dynamic-exact", method(dynamic, exact, effort), dense),
        (
            "dynamic-electrical",
            method(dynamic, exact, electrical),
            dense,
        ),
        ("local", method(local, candidates, effort), dense),
        (
            "local-clarabel",
            method(local, candidates, effort),
            clarabel,
        ),
        ("corrector", method(fixed, candidates, effort), dense),
        ("corrector-exact", method(fixed, exact, effort), dense),
        (
            "corrector-electrical",
            method(fixed, exact, electrical),
            dense,
        ),
        ("pinv", method(Mode::Pinv, candidates, effort), dense),
    ];
    let mut report = BenchReport {
        cases: count,
        methods: Vec::new(),
    };
    for (name, method, step) in methods {
        let times = time_method(&robot, &cases, method, step).with_context(|| name.to_string())?;
        report.methods.push(MethodReport {
            name,
            median_ns: quantile(&times, 0.5),
            p99_ns: quantile(&times, 0.99),
        });
    }
    let text = if args.json {
        serde_json::to_string(&report)? + "\n"
    } else {
        let mut text = format!(
            "{} cases x {STEPS_PER_CASE} samples on `{}`, time of one step:\n{:<21} {:>12} {:>12}\n",
            count, robot.name, "method", "median (ns)", "p99 (ns)"
        );
        for m in &report.methods {
            text += &format!("{:<21} {:>12} {:>12}\n", m.name, m.median_ns, m.p99_ns);
        }
        text
    };
    crate::print_stdout(&text)
}
