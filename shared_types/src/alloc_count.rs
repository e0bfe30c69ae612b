//! Counting heap allocations, to prove a process's tick allocates nothing of floe's own.
//!
//! Every floe binary installs [`CountingAlloc`] as its global allocator (one relaxed atomic
//! increment per allocation). [`LoopStats`] snapshots the count around the steady-state
//! loop and, with the number of samples published (iceoryx2 0.10 allocates 48 bytes per
//! loan) and WaitSet wake-ups (two small blocks each), splits the total into iceoryx2's
//! share and floe's own. `--stats FILE` on a process writes the result as JSON at exit.
//! It also counts per thread, so that a test can measure one call with
//! [`allocations_during`] while the harness's other threads allocate.
//!
//! ```
//! use shared_types::alloc_count::LoopStats;
//! let mut stats = LoopStats::new("doc");
//! stats.start(0);
//! stats.tick();
//! stats.stop(1);
//! assert_eq!(stats.ticks, 1);
//! assert_eq!(stats.loans, 1);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // const-initialised and without a destructor: reading it allocates nothing
    static THREAD_ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn count() {
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    // `try_with`: a thread being torn down may still free and allocate
    let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator, counting allocations (not frees).
pub struct CountingAlloc;

// SAFETY: every call is forwarded unchanged to `System`, which upholds GlobalAlloc's contract;
// the counters are a side effect that touches no memory handed out and allocates nothing.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: `ptr` was allocated by `System` through this allocator with `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` through this allocator with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations made so far in this process (0 unless `CountingAlloc` is installed).
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}

/// Allocations made so far by the calling thread (0 unless `CountingAlloc` is installed).
pub fn thread_allocations() -> u64 {
    THREAD_ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}

/// Runs `f` and returns the allocations the calling thread made meanwhile, with `f`'s
/// result (other threads' allocations are not counted).
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let before = thread_allocations();
    let r = f();
    (thread_allocations() - before, r)
}

/// Ticks a process runs before [`LoopStats::start`]: its connections settle meanwhile
/// (iceoryx2 allocates while peers come and go), so the counts cover the steady state only.
pub const WARMUP_TICKS: u64 = 5;

/// Steady-state loop statistics of one process.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopStats {
    pub process: String,
    /// Ticks handled while counting.
    pub ticks: u64,
    /// All heap allocations while counting.
    pub allocations: u64,
    /// Samples published while counting (one iceoryx2 allocation each).
    pub loans: u64,
    /// WaitSet wake-ups while counting (two iceoryx2 allocations each).
    pub waitset_wakeups: u64,
    /// Samples lost to full buffers (gaps in the publishers' sequence numbers), all inputs,
    /// in the steady state (see [`LoopStats::set_missed`]).
    pub missed: u64,
    missed_at_start: Option<u64>,
    counting: bool,
    mark_allocs: u64,
    mark_sent: u64,
}

impl LoopStats {
    pub fn new(process: &str) -> Self {
        Self {
            process: process.to_string(),
            ..Self::default()
        }
    }

    /// Starts counting; `sent` is the process's samples published so far.
    pub fn start(&mut self, sent: u64) {
        if !self.counting {
            self.counting = true;
            self.mark_allocs = allocations();
            self.mark_sent = sent;
        }
    }

    /// Stops counting (e.g. before printing an episode's summary).
    pub fn stop(&mut self, sent: u64) {
        if self.counting {
            self.counting = false;
            self.allocations += allocations() - self.mark_allocs;
            self.loans += sent - self.mark_sent;
        }
    }

    /// Records the inputs' missed-sample total: the first call (at the start of counting)
    /// sets the baseline, later calls set [`missed`](Self::missed) to the growth since, so
    /// samples lost while connections are set up at start-up do not count.
    pub fn set_missed(&mut self, total: u64) {
        match self.missed_at_start {
            None => self.missed_at_start = Some(total),
            Some(base) => self.missed = total.saturating_sub(base),
        }
    }

    pub fn is_counting(&self) -> bool {
        self.counting
    }

    pub fn tick(&mut self) {
        if self.counting {
            self.ticks += 1;
        }
    }

    pub fn wakeup(&mut self) {
        if self.counting {
            self.waitset_wakeups += 1;
        }
    }

    /// What iceoryx2 0.10 allocates for the loans and wake-ups counted.
    pub fn iceoryx2_share(&self) -> u64 {
        self.loans + 2 * self.waitset_wakeups
    }

    /// Allocations beyond iceoryx2's share: floe's own (the goal is zero).
    pub fn floe_allocations(&self) -> i64 {
        self.allocations as i64 - self.iceoryx2_share() as i64
    }

    /// Resident memory of this process, KiB (from /proc/self/status), if readable.
    pub fn rss_kib() -> Option<u64> {
        let s = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
        line.split_whitespace().nth(1)?.parse().ok()
    }

    /// The JSON object `--stats FILE` writes.
    pub fn to_json(&self) -> String {
        let per_tick = |n: i64| {
            if self.ticks == 0 {
                0.0
            } else {
                n as f64 / self.ticks as f64
            }
        };
        format!(
            "{{\"process\":\"{}\",\"ticks\":{},\"missed\":{},\"allocations\":{},\"loans\":{},\"waitset_wakeups\":{},\"iceoryx2_allocations\":{},\"floe_allocations\":{},\"allocs_per_tick\":{:.4},\"floe_allocs_per_tick\":{:.4},\"rss_kib\":{}}}",
            self.process,
            self.ticks,
            self.missed,
            self.allocations,
            self.loans,
            self.waitset_wakeups,
            self.iceoryx2_share(),
            self.floe_allocations(),
            per_tick(self.allocations as i64),
            per_tick(self.floe_allocations()),
            Self::rss_kib().map_or("null".to_string(), |v| v.to_string()),
        )
    }

    /// Writes [`to_json`](Self::to_json) to `path`.
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_json() + "\n")
    }
}
