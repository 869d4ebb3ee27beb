//! A counting global allocator, shared by every zero-allocation test and benchmark.
//! Install it in a binary or test with `#[global_allocator] static A: CountingAlloc = CountingAlloc;`.
//!
//! Here, not in rgf-testkit with the rest of the test tooling: the planner's solver reads
//! [`count`] at run time (`rgf_planner::sqp::Solution::iteration_allocations`, 0 unless the
//! process installed the allocator, as `rgf-planner-bench` does), so the counter must be in
//! a crate below the planner; the HAL is the lowest, and its own zero-allocation test
//! (`tests/mock_hal.rs`) uses it too. Nothing in it is test-only apart: the per-thread count
//! ([`count_this_thread`]) is kept by the allocator itself.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Const-initialized: touching it never allocates.
    static MINE: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn bump() {
    ALLOCS.fetch_add(1, Ordering::Relaxed);
    // During thread teardown the slot may be gone; the global count still has it.
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}

/// System allocator that counts allocations (alloc + realloc).
#[derive(Debug)]
pub struct CountingAlloc;

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations so far, all threads (0 unless [`CountingAlloc`] is the global allocator).
pub fn count() -> u64 {
    ALLOCS.load(Ordering::Relaxed)
}

/// Allocations so far made by the calling thread: immune to the test harness's own
/// threads allocating meanwhile.
pub fn count_this_thread() -> u64 {
    MINE.try_with(Cell::get).unwrap_or(0)
}
