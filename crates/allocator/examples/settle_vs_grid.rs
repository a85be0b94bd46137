//! How far from the global optimum does the paper's scheme alone (`local` mode) settle? For
//! random wrenches held from the paper's start (45/45, F = 0) on the karst robot, compare
//! the energy `local` settles at with the best point of a grid over the angle square (the exact inner QP, i.e.
//! `fixed` mode, at every grid point) and with the fixed 90/90 configuration.
//!
//! Run with `cargo run --release -p rauv-allocator --example settle_vs_grid [CASES]`.

use nalgebra::Vector6;
use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_geometry::Robot;

/// Samples the wrench is held for (15 s at 0.1 s).
const SETTLE_STEPS: usize = 150;
/// Grid spacing over the angle square (deg).
const GRID_STEP_DEG: f64 = 5.0;
/// A grid point counts when it meets the wrench to this (N, N m).
const MET: f64 = 1e-6;

fn settle(
    robot: &Robot,
    mode: Mode,
    start: &[f64],
    w: &Vector6<f64>,
    steps: usize,
) -> (f64, f64, Vec<f64>) {
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    let mut allocator =
        Allocator::new(robot.clone(), run, Settings::default()).expect("valid settings");
    allocator.reset(start).expect("angles in range");
    for _ in 1..steps {
        allocator.step(w).expect("finite");
    }
    let out = allocator.step(w).expect("finite");
    let degrees = out.alpha_rad.iter().map(|a| a.to_degrees()).collect();
    (out.energy, out.residual.norm(), degrees)
}

fn main() {
    let cases: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads");
    let (lo, hi) = (robot.joints()[0].min_rad, robot.joints()[0].max_rad);
    let grid: Vec<f64> = (0..)
        .map(|k| lo + (k as f64 * GRID_STEP_DEG).to_radians())
        .take_while(|a| *a <= hi + 1e-12)
        .collect();
    let mut seed = 12345u64;
    let mut uniform = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        2.0 * ((seed >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    };
    let (mut total_local, mut total_grid, mut total_fixed) = (0.0, 0.0, 0.0);
    let mut within = 0;
    println!("case  local: energy residual angles   | fixed 90/90 | grid best");
    for case in 0..cases {
        let w = Vector6::new(
            25.0 * uniform(),
            8.0 * uniform(),
            8.0 * uniform(),
            0.5 * uniform(),
            uniform(),
            uniform(),
        );
        let start = [lo; 2];
        let (ed, rd, ad) = settle(&robot, Mode::Local, &start, &w, SETTLE_STEPS);
        let (ef, _, _) = settle(&robot, Mode::Fixed, &[hi; 2], &w, 1);
        let mut best = (f64::INFINITY, vec![0.0; 2]);
        for &a in &grid {
            for &b in &grid {
                let (e, r, _) = settle(&robot, Mode::Fixed, &[a, b], &w, 1);
                if r < MET && e < best.0 {
                    best = (e, vec![a.to_degrees(), b.to_degrees()]);
                }
            }
        }
        println!(
            "{case:4}  {ed:9.2} {rd:8.1e} ({:5.1},{:5.1}) | {ef:9.2} | {:9.2} at ({:.0},{:.0})",
            ad[0], ad[1], best.0, best.1[0], best.1[1]
        );
        if ed <= 1.01 * best.0 {
            within += 1;
        }
        total_local += ed;
        total_grid += best.0;
        total_fixed += ef;
    }
    println!(
        "{within}/{cases} within 1 % of the grid optimum or better; total energy: local \
         {total_local:.0}, grid {total_grid:.0}, fixed 90/90 {total_fixed:.0}"
    );
}
