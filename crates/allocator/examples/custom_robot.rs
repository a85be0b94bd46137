//! The allocator on a robot built in code, without any file: a small ROV with four fixed
//! vertical thrusters and two aft thrusters on one vectoring joint (turning about the body
//! z axis), so that sway and yaw need the joint to turn.
//!
//! Run with `cargo run -p rauv-allocator --example custom_robot`.

use nalgebra::{Unit, Vector3, Vector6};
use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_geometry::thruster::TableRow;
use rauv_geometry::{DeadZone, Joint, Mount, Robot, ThrusterModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A made-up thruster: 30 N each way, a dead band of +-20 us around 1500 us.
    let row = |pwm_us, thrust_n, power_w| TableRow {
        pwm_us,
        thrust_n,
        power_w,
    };
    let thruster = ThrusterModel::new(
        vec![
            row(1100.0, -30.0, 300.0),
            row(1300.0, -10.0, 60.0),
            row(1460.0, -0.5, 2.0),
            row(1480.0, 0.0, 0.0),
            row(1520.0, 0.0, 0.0),
            row(1540.0, 0.5, 2.0),
            row(1700.0, 10.0, 60.0),
            row(1900.0, 30.0, 300.0),
        ],
        [1480.0, 1520.0],
        1500.0,
        DeadZone::RoundToMin,
    )?;
    let joint = Joint {
        name: "vector".into(),
        min_rad: -45f64.to_radians(),
        max_rad: 45f64.to_radians(),
        rate_max_rad_s: 60f64.to_radians(),
        reference_rad: 0.0,
    };
    let z_axis = Unit::new_normalize(Vector3::z());
    let aft = |y: f64| Mount {
        name: format!("aft {y:+}"),
        joint: Some(0),
        hinge_point_m: Vector3::new(-0.3, 0.0, 0.0),
        hinge_axis: z_axis,
        position_m: Vector3::new(-0.35, y, 0.0),
        direction: Unit::new_normalize(Vector3::x()),
    };
    let vertical = |x: f64, y: f64| Mount {
        name: format!("vertical {x:+} {y:+}"),
        joint: None,
        hinge_point_m: Vector3::zeros(),
        hinge_axis: z_axis,
        position_m: Vector3::new(x, y, 0.0),
        direction: z_axis,
    };
    let robot = Robot::new(
        "vectored-rov",
        vec![joint],
        vec![
            aft(0.15),
            aft(-0.15),
            vertical(0.2, 0.15),
            vertical(0.2, -0.15),
            vertical(-0.2, 0.15),
            vertical(-0.2, -0.15),
        ],
        thruster,
    )?;

    // Surge, sway, heave and yaw: the sway needs the aft thrusters turned.
    let wrench = Vector6::new(12.0, 4.0, -6.0, 0.0, 0.0, 1.0);
    let mut allocator = Allocator::new(robot, RunContext::default(), Settings::default())?;
    allocator.reset(&[0.0])?;
    for k in 0..30 {
        let out = allocator.step(&wrench)?;
        if k % 5 == 0 || k == 29 {
            println!(
                "sample {k:2}: angle {:6.2} deg, |residual| {:.2e}, energy {:7.2} N^2, thrusts {:.2?}",
                out.alpha_rad[0].to_degrees(),
                out.residual.norm(),
                out.energy,
                out.forces_n
            );
        }
    }

    // The same wrench with the joint held at zero (corrector only) cannot produce sway.
    let held = RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    };
    let mut fixed = Allocator::new(allocator.robot().clone(), held, Settings::default())?;
    fixed.reset(&[0.0])?;
    let out = fixed.step(&wrench)?;
    println!(
        "fixed at 0 deg: |residual| {:.2} (sway {:.2} N missing)",
        out.residual.norm(),
        out.residual[1]
    );
    Ok(())
}
