//! `Allocator::step` (and `reset`, `set_target_angles`, the error path) allocate no heap
//! memory, in every mode: counted by a global allocator that wraps the system one.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use nalgebra::Vector6;
use rauv_allocator::{Allocator, Mode, Settings};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; the counter only
// observes.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::SeqCst) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::SeqCst) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Wrenches that exercise saturation, the slack, dead-zone pinning and convexification.
fn wrenches() -> Vec<Vector6<f64>> {
    vec![
        Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5),
        Vector6::new(-10.0, 5.0, 8.0, 0.3, 0.5, 0.2),
        Vector6::new(0.0, 20.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(400.0, -100.0, 50.0, 10.0, -10.0, 5.0),
        Vector6::new(0.1, 0.0, 0.05, 0.0, 0.0, 0.0),
        Vector6::zeros(),
    ]
}

// One test function, so no other test thread allocates while counting.
#[test]
fn steps_allocate_nothing_in_any_mode() {
    let robot = common::karst();
    for mode in Mode::ALL {
        let settings = Settings {
            mode,
            ..Settings::default()
        };
        let mut allocator = Allocator::new(robot.clone(), settings).unwrap();
        let ws = wrenches();
        allocator.step(&ws[0]).unwrap(); // warm-up
        let bad = Vector6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mid, top) = ([1.2, 1.3], [1.5, 1.5]);

        ALLOCATIONS.store(0, Ordering::SeqCst);
        COUNTING.store(true, Ordering::SeqCst);
        for k in 0..300 {
            let w = ws[k % ws.len()] * (1.0 + 0.01 * (k as f64).sin());
            let out = allocator.step(&w).unwrap();
            std::hint::black_box(out.energy);
            if k == 100 {
                allocator.reset(&mid).unwrap();
            }
            if k == 200 {
                allocator.set_target_angles(&top).unwrap();
            }
            if k % 50 == 0 {
                assert!(allocator.step(&bad).is_err());
            }
        }
        COUNTING.store(false, Ordering::SeqCst);
        assert_eq!(
            ALLOCATIONS.load(Ordering::SeqCst),
            0,
            "mode {mode} allocated"
        );
    }
}
