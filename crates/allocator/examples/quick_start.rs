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
                                                                          // A demand held for 5 s (50 samples): the joints leave 45/45, where roll is out of reach.
    let wrench = Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5);
    for _ in 1..50 {
        allocator.step(&wrench)?;
    }
    let out = allocator.step(&wrench)?.clone();
    let robot = allocator.robot();
    for (joint, alpha) in robot.joints().iter().zip(&out.alpha_rad) {
        println!("{:8} {:7.2} deg", joint.name, alpha.to_degrees());
    }
    for (mount, force) in robot.mounts().iter().zip(&out.forces_n) {
        println!("thruster {:3} {:7.3} N", mount.name(), force);
    }
    println!("residual {:.1e} (N, N m)", out.residual_norm());
    Ok(())
}
