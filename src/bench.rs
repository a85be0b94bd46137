//! `rauv bench`: the time of one allocation step per method, over seeded random wrench
//! sequences.
//!
//! Each case draws start angles in the joint box and a wrench sequence (a random start, then
//! a smooth random walk, as a controller produces), and runs it through a fresh allocator
//! per method. Every step is timed on its own; the report gives the median and the 99th
//! percentile over all steps of all cases.
//!
//! `--scale` runs the same on synthetic modular robots ([`ModularSpec`]) of
//! [`SCALE_THRUSTERS`] thrusters on [`SCALE_JOINTS`] joints (the pairs with at least one
//! thruster per joint), with the robot file's thruster model: the dynamic step and the
//! corrector alone, at the default settings.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::Vector6;
use rauv_allocator::{
    AllocError, Allocation, Allocator, DeadZoneSearch, Mode, Objective, RunContext, Settings,
};
use rauv_geometry::{ModularSpec, Robot};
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

/// Thruster counts of `--scale`.
pub const SCALE_THRUSTERS: [usize; 7] = [4, 8, 16, 32, 64, 128, 256];
/// Joint counts of `--scale`.
pub const SCALE_JOINTS: [usize; 5] = [0, 2, 4, 8, 16];
/// Default number of cases per robot size of `--scale` (each of 20 samples).
const SCALE_DEFAULT_CASES: usize = 10;
/// Default number of cases of a plain run.
const DEFAULT_CASES: usize = 1000;

/// Arguments of `rauv bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Robot file (TOML). Default: the shipped karst robot.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of random wrench sequences (each of 20 samples). Default 1000, or 10 per
    /// robot size with --scale.
    #[arg(long, allow_hyphen_values = true)]
    cases: Option<String>,
    /// Time the dynamic step and the corrector on synthetic modular robots of 4 to 256
    /// thrusters on 0 to 16 joints (with the robot file's thruster model).
    #[arg(long)]
    scale: bool,
    /// With --scale: only the robots of at most this many thrusters. Default 256.
    #[arg(long, requires = "scale")]
    max_thrusters: Option<usize>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// One robot size of `--scale`.
#[derive(Serialize)]
struct ScaleRow {
    thrusters: usize,
    joints: usize,
    /// The dynamic step.
    median_ns: u64,
    p99_ns: u64,
    /// The corrector alone (fixed angles).
    corrector_median_ns: u64,
    corrector_p99_ns: u64,
}

#[derive(Serialize)]
struct ScaleReport {
    cases: usize,
    scale: Vec<ScaleRow>,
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
                .joints()
                .iter()
                .map(|j| {
                    let [lo, hi] = j.span_rad();
                    lo + 0.5 * (rng.symmetric() + 1.0) * (hi - lo)
                })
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
    let default = if args.scale {
        SCALE_DEFAULT_CASES
    } else {
        DEFAULT_CASES
    };
    let count: usize = match &args.cases {
        None => default,
        Some(text) => text
            .trim()
            .parse()
            .ok()
            .filter(|&n| (1..=MAX_CASES).contains(&n))
            .with_context(|| {
                format!("--cases: `{text}` is not a whole number from 1 to {MAX_CASES}")
            })?,
    };
    let robot = load_robot(args.robot)?;
    if args.scale {
        let max = args.max_thrusters.unwrap_or(usize::MAX);
        let smallest = SCALE_THRUSTERS[0];
        if max < smallest {
            bail!("--max-thrusters {max}: the smallest robot of --scale has {smallest} thrusters");
        }
        return scale(&robot, count, max, args.json);
    }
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
            count, robot.name(), "method", "median (ns)", "p99 (ns)"
        );
        for m in &report.methods {
            text += &format!("{:<21} {:>12} {:>12}\n", m.name, m.median_ns, m.p99_ns);
        }
        text
    };
    crate::print_stdout(&text)
}

/// `rauv bench --scale`: the dynamic step and the corrector per modular robot size.
fn scale(model: &Robot, count: usize, max_thrusters: usize, json: bool) -> Result<()> {
    let mut report = ScaleReport {
        cases: count,
        scale: Vec::new(),
    };
    for &thrusters in SCALE_THRUSTERS.iter().filter(|&&n| n <= max_thrusters) {
        for &joints in SCALE_JOINTS.iter().filter(|&&j| j <= thrusters) {
            let robot =
                ModularSpec::new(thrusters, joints).build(model.thruster_model(0).clone())?;
            let cases = cases(&robot, count);
            let time = |mode| {
                let method = method(mode, DeadZoneSearch::Candidates, Objective::Effort);
                time_method(&robot, &cases, method, dense)
                    .with_context(|| format!("{thrusters} thrusters, {joints} joints, {mode}"))
            };
            let (dynamic, corrector) = (time(Mode::Dynamic)?, time(Mode::Fixed)?);
            report.scale.push(ScaleRow {
                thrusters,
                joints,
                median_ns: quantile(&dynamic, 0.5),
                p99_ns: quantile(&dynamic, 0.99),
                corrector_median_ns: quantile(&corrector, 0.5),
                corrector_p99_ns: quantile(&corrector, 0.99),
            });
        }
    }
    let text = if json {
        serde_json::to_string(&report)? + "\n"
    } else {
        let mut text = format!(
            "{count} cases x {STEPS_PER_CASE} samples per modular robot, time of one step (ns):\n\
             {:>9} {:>6} {:>14} {:>14} {:>16} {:>16}\n",
            "thrusters",
            "joints",
            "dynamic median",
            "dynamic p99",
            "corrector median",
            "corrector p99"
        );
        for r in &report.scale {
            text += &format!(
                "{:>9} {:>6} {:>14} {:>14} {:>16} {:>16}\n",
                r.thrusters,
                r.joints,
                r.median_ns,
                r.p99_ns,
                r.corrector_median_ns,
                r.corrector_p99_ns
            );
        }
        text
    };
    crate::print_stdout(&text)
}
