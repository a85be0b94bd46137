//! The plant's per-sample calls do not touch the heap (counted by a global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rauv_plant::{
    disturbance_at, JointActuator, JointLimits, Plant, PlantParams, State, WrenchPulse,
};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// Safety: forwards to the system allocator unchanged, only counting calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..50 {
        let t = 0.1 * k as f64;
        let wrench = Vector6::new(4.0, 1.0, -1.0, 0.1, 0.2, 0.3) + disturbance_at(&pulses, t);
        plant.advance(&wrench, 0.1, 10).unwrap();
        joints.follow(&command, 0.1).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "heap allocations during stepping");
    // The counter works: an allocation is seen.
    let probe = std::hint::black_box(vec![1u8]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > after && probe.len() == 1);
    assert!(plant.state().is_finite());
}
