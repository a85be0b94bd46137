//! Test support shared by the rauv crates.
//!
//! [`CountingAllocator`] wraps the system allocator and counts the heap allocations made by
//! the calling thread inside [`allocations_during`]. Counting per thread matters: the test
//! harness's other threads allocate at any time (reporting, spawning), and a process-wide
//! counter would see them and make a no-allocation test flaky.
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOCATOR: rauv_testkit::CountingAllocator = rauv_testkit::CountingAllocator;
//!
//! let (count, _) = rauv_testkit::allocations_during(|| solver.step(&w));
//! assert_eq!(count, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    // Const-initialised, no destructor: reading them never allocates, so the allocator may.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

/// A global allocator that forwards to [`System`] and counts allocations (and reallocations)
/// of the thread running [`allocations_during`].
pub struct CountingAllocator;

fn record() {
    // `try_with`: during thread teardown the locals may be gone; nothing is counted then.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is forwarded unchanged to the system allocator; `record` only touches
// const-initialised thread locals, which neither allocate nor unwind.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        record();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        record();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        record();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns how many heap allocations this thread made during it, with `f`'s
/// result. Only meaningful in a binary whose `#[global_allocator]` is [`CountingAllocator`]
/// (otherwise the count is 0): check that with [`counter_works`].
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (usize, R) {
    COUNT.with(|n| n.set(0));
    COUNTING.with(|on| on.set(true));
    let result = f();
    COUNTING.with(|on| on.set(false));
    (COUNT.with(Cell::get), result)
}

/// Whether the counting allocator is installed and sees an allocation: a no-allocation test
/// asserts this too, so that it cannot pass by counting nothing.
pub fn counter_works() -> bool {
    let (count, probe) = allocations_during(|| std::hint::black_box(vec![1u8]));
    count > 0 && probe.len() == 1
}
