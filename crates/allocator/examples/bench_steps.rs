//! Replays the seeded cases of `rauv bench` through one allocator and prints a checksum of
//! every output bit: the driver for instruction counts (callgrind) and for checking that a
//! speed-up changes no result (docs/performance.md).
//!
//! Run with `cargo run --release -p rauv-allocator --example bench_steps [CASES] [MODE]
//! [SEARCH] [STEPS]` (default 1000 cases, `dynamic`, `candidates`, the bench's 20 samples
//! per case; longer cases reach the supervisor's later decisions); for instruction counts
//! per step:
//! `valgrind --tool=callgrind --toggle-collect='*Allocator::step' target/release/examples/bench_steps 1000`.

use nalgebra::Vector6;
use rauv_allocator::{Allocator, DeadZoneSearch, Mode, RunContext, Settings};
use rauv_geometry::Robot;

/// The generator, seed, scales and walk of `src/bench.rs`, copied (the bench is a binary,
/// not a library): the same cases only while both stay the same.
struct Rng(u64);

impl Rng {
    fn symmetric(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        2.0 * ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

const SEED: u64 = 0x5EED_CA5E_D00D_F00D;
const WALK_FRACTION: f64 = 0.05;

/// FNV-1a over the bits of every value fed in.
struct Checksum(u64);

impl Checksum {
    fn add(&mut self, values: &[f64]) {
        for v in values {
            for byte in v.to_bits().to_le_bytes() {
                self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x100_0000_01b3);
            }
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let count: usize = args.next().map_or(1000, |s| s.parse().expect("CASES"));
    let mode: Mode = args
        .next()
        .map_or(Mode::Dynamic, |s| s.parse().expect("MODE"));
    let search: DeadZoneSearch = args
        .next()
        .map_or(DeadZoneSearch::Candidates, |s| s.parse().expect("SEARCH"));
    let steps_per_case: usize = args.next().map_or(20, |s| s.parse().expect("STEPS"));
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("karst robot");
    let settings = Settings {
        dead_zone_search: search,
        ..Settings::default()
    };
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot.clone(), run, settings).expect("valid settings");
    let mut rng = Rng(SEED);
    let scale = Vector6::new(40.0, 15.0, 15.0, 1.0, 3.0, 3.0);
    let mut sum = Checksum(0xcbf2_9ce4_8422_2325);
    let (mut travelling, mut capped, mut moved) = (0, 0, 0);
    for _ in 0..count {
        let alpha: Vec<f64> = robot
            .joints()
            .iter()
            .map(|j| j.min_rad + 0.5 * (rng.symmetric() + 1.0) * (j.max_rad - j.min_rad))
            .collect();
        let mut w = Vector6::from_fn(|k, _| scale[k] * rng.symmetric());
        let wrenches: Vec<Vector6<f64>> = (0..steps_per_case)
            .map(|_| {
                w += Vector6::from_fn(|k, _| WALK_FRACTION * scale[k] * rng.symmetric());
                w
            })
            .collect();
        allocator.reset(&alpha).expect("angles in range");
        for w in &wrenches {
            let out = allocator.step(w).expect("finite");
            sum.add(&out.alpha_rad);
            sum.add(&out.forces_n);
            sum.add(out.residual.as_slice());
            travelling += usize::from(out.status.travelling);
            capped += usize::from(out.status.price_capped);
            moved += usize::from(out.status.target_moved);
            sum.add(allocator.multipliers().as_slice());
            sum.add(allocator.linearisation_forces_n());
        }
    }
    println!(
        "{count} cases, {mode}: checksum {:016x}, travelling {travelling}, price capped \
         {capped}, target moved {moved}",
        sum.0
    );
}
