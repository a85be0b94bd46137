//! The plant's per-sample calls do not touch the heap (counted by a global allocator).

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rauv_plant::{
    disturbance_at, JointActuator, JointLimits, Plant, PlantParams, State, WrenchPulse,
};

#[global_allocator]
static ALLOCATOR: rauv_testkit::CountingAllocator = rauv_testkit::CountingAllocator;

#[test]
fn stepping_does_not_allocate() {
    let params = PlantParams {
        rigid_body_coupling: true,
        current_ned_m_s: [0.3, 0.1, 0.0],
        ..Default::default()
    };
    let state = State {
        attitude: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        omega_body_rad_s: Vector3::new(0.5, -0.2, 0.1),
        ..State::default()
    };
    let mut plant = Plant::new(params, state).unwrap();
    let limits = vec![
        JointLimits {
            min_rad: 0.0,
            max_rad: 1.6,
            rate_max_rad_s: 0.5
        };
        2
    ];
    let mut joints = JointActuator::new(limits, &[0.8, 0.8]).unwrap();
    let pulses = vec![WrenchPulse {
        start_s: 1.0,
        end_s: 2.0,
        wrench_body: [1.0, 0.0, 0.0, 0.0, 0.0, 0.5],
    }];
    let command = [1.5, 0.1];
    assert!(rauv_testkit::counter_works());
    let (count, ()) = rauv_testkit::allocations_during(|| {
        for k in 0..50 {
            let t = 0.1 * k as f64;
            let wrench = Vector6::new(4.0, 1.0, -1.0, 0.1, 0.2, 0.3) + disturbance_at(&pulses, t);
            plant.advance(&wrench, 0.1, 10).unwrap();
            joints.follow(&command, 0.1).unwrap();
        }
    });
    assert_eq!(count, 0, "heap allocations during stepping");
    assert!(plant.state().is_finite());
}
