//! The controllers' and the guidance's per-sample calls do not touch the heap (counted by a
//! global allocator).

use nalgebra::{UnitQuaternion, Vector3};
use rauv_control::{
    AttitudeController, AttitudeGains, AttitudeReference, Ellipse, LosGuidance, LosSettings, Path,
    Pid, PidGains, Waypoints,
};

#[global_allocator]
static ALLOCATOR: rauv_testkit::CountingAllocator = rauv_testkit::CountingAllocator;

#[test]
fn control_samples_do_not_allocate() {
    let mut pid = Pid::new(PidGains {
        kp: 10.0,
        ki: 1.0,
        kd: 2.0,
        output_limit: Some(40.0),
    })
    .unwrap();
    let gains = AttitudeGains {
        kp_n_m: [4.0; 3],
        kd_n_m_s: [3.0; 3],
        damping_feedforward_n_m_s2: [1.0; 3],
    };
    let reference = AttitudeReference::rotating(UnitQuaternion::identity(), Vector3::repeat(1.0));
    let mut attitude = AttitudeController::new(gains, reference).unwrap();
    let ellipse = Ellipse {
        semi_axis_x_m: 60.0,
        semi_axis_y_m: 60.0,
        z_offset_m: 5.0,
        z_amplitude_m: 1.0,
        rate_rad: 0.2618,
    };
    let legs = Waypoints::new(&[
        Vector3::zeros(),
        Vector3::new(10.0, 0.0, 0.0),
        Vector3::new(10.0, 10.0, 2.0),
    ])
    .unwrap();
    let paths: [&dyn Path; 2] = [&ellipse, &legs];
    let mut los = LosGuidance::new(LosSettings::default(), 0.0).unwrap();
    let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    assert!(rauv_testkit::counter_works());
    let mut sum = 0.0;
    let (count, ()) = rauv_testkit::allocations_during(|| {
        for k in 0..100 {
            let p = Vector3::new(64.0, 3.0, 0.1 * k as f64);
            sum += pid.update(1.0, 0.1, 0.1, k % 2 == 0).unwrap();
            sum += attitude.torque(&q, &Vector3::new(0.5, 0.5, 0.5)).unwrap().x;
            attitude.advance_reference(0.1).unwrap();
            sum += los.update(paths[k % 2], &p, 0.1).unwrap().course_rad;
        }
    });
    assert_eq!(count, 0, "heap allocations during control samples");
    assert!(sum.is_finite());
}
