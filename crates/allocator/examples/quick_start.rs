//! The quick start of `docs/allocator.md`, which shows this file from its first `use` on
//! (`tests/guide.rs` keeps the two identical, so the guide's code is compiled). Run it from
//! the repository's root: `cargo run -p rauv-allocator --example quick_start`.

use rauv_allocator::nalgebra::Vector6;
use rauv_allocator::rauv_geometry::Robot;
use rauv_allocator::{Allocator, Mode, RunContext, Settings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = Robot::from_file("scenarios/robots/karst.toml")?;
    // `dynamic` mode at 0.1 s; the solver's tuning at its defaults.
    let run = RunContext::new(Mode::Dynamic, 0.1);
    let mut allocator = Allocator::new(robot, run, Settings::default())?; // starts at 45/45, F = 0
    let out = allocator.step(&Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5))?;
    println!("{:?} {:?} {:?}", out.alpha_rad, out.forces_n, out.pwm_us);
    Ok(())
}
