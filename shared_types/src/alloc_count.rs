//! Counting heap allocations, measured per side of the iceoryx2 boundary: to prove that a
//! process's tick allocates nothing of floe's own.
//!
//! Every floe binary installs [`CountingAlloc`] as its global allocator. The port wrappers
//! ([`crate::port`]) run every iceoryx2 call inside [`inside_iceoryx2`], which raises a
//! thread-local depth marker; the allocator attributes each allocation of the current thread
//! to *inside* iceoryx2 (marker raised) or *outside* it (floe's own code, and everything else).
//! Nothing is modelled or estimated: the goal "floe allocates nothing per tick" is
//! `outside == 0` over the steady state, read straight from the counters.
//!
//! [`LoopStats`] snapshots both counters around the steady-state loop; `--stats FILE` on a
//! process writes its [`LoopReport`] as JSON at exit. The counters also exist per thread, so a
//! test can measure one call with [`allocations_during`] / [`counts_during`] while the
//! harness's other threads allocate.
//!
//! ```
//! use shared_types::alloc_count::{LoopStats, inside_iceoryx2, is_inside_iceoryx2};
//! assert!(!is_inside_iceoryx2());
//! assert!(inside_iceoryx2(is_inside_iceoryx2));
//!
//! let mut stats = LoopStats::new("doc");
//! stats.start(0);
//! stats.tick();
//! stats.stop(1);
//! assert_eq!((stats.ticks, stats.loans), (1, 1));
//! // without `CountingAlloc` installed as the global allocator nothing is counted
//! assert_eq!(stats.report().allocations_outside_iceoryx2, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static INSIDE: AtomicU64 = AtomicU64::new(0);
static OUTSIDE: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // All const-initialised and without a destructor: touching them allocates nothing (the
    // allocator itself reads them).
    static DEPTH: Cell<u32> = const { Cell::new(0) };
    static THREAD_INSIDE: Cell<u64> = const { Cell::new(0) };
    static THREAD_OUTSIDE: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn count() {
    // `try_with`: a thread being torn down may still allocate; it counts as outside.
    let inside = DEPTH.try_with(|d| d.get() > 0).unwrap_or(false);
    let (global, local) = if inside {
        (&INSIDE, &THREAD_INSIDE)
    } else {
        (&OUTSIDE, &THREAD_OUTSIDE)
    };
    global.fetch_add(1, Ordering::Relaxed);
    let _ = local.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator, counting allocations (not frees) inside and outside iceoryx2.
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

/// Lowers the depth marker when dropped, also when the iceoryx2 call unwinds.
struct DepthGuard;

impl Drop for DepthGuard {
    fn drop(&mut self) {
        let _ = DEPTH.try_with(|d| d.set(d.get().saturating_sub(1)));
    }
}

/// Runs `f` (a call into iceoryx2) with the calling thread marked as inside iceoryx2: the
/// allocations it makes count as iceoryx2's. Nests. The port wrappers wrap every iceoryx2 call
/// in it; code outside [`crate::port`] has no reason to.
#[inline]
pub fn inside_iceoryx2<R>(f: impl FnOnce() -> R) -> R {
    let _ = DEPTH.try_with(|d| d.set(d.get() + 1));
    let _guard = DepthGuard;
    f()
}

/// Whether the calling thread is inside an iceoryx2 call (see [`inside_iceoryx2`]).
pub fn is_inside_iceoryx2() -> bool {
    DEPTH.try_with(|d| d.get() > 0).unwrap_or(false)
}

/// Allocation counts, split at the iceoryx2 boundary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AllocCounts {
    /// Made while inside an iceoryx2 call.
    pub inside: u64,
    /// Made anywhere else: floe's own code (and the standard library it calls).
    pub outside: u64,
}

impl AllocCounts {
    /// Both sides together.
    pub fn total(self) -> u64 {
        self.inside + self.outside
    }

    /// The growth from `earlier` to `self`.
    pub fn since(self, earlier: AllocCounts) -> AllocCounts {
        AllocCounts {
            inside: self.inside.wrapping_sub(earlier.inside),
            outside: self.outside.wrapping_sub(earlier.outside),
        }
    }
}

/// Allocations made so far in this process, all threads (zero unless `CountingAlloc` is
/// installed).
pub fn counts() -> AllocCounts {
    AllocCounts {
        inside: INSIDE.load(Ordering::Relaxed),
        outside: OUTSIDE.load(Ordering::Relaxed),
    }
}

/// Allocations made so far by the calling thread (zero unless `CountingAlloc` is installed).
pub fn thread_counts() -> AllocCounts {
    AllocCounts {
        inside: THREAD_INSIDE.try_with(Cell::get).unwrap_or(0),
        outside: THREAD_OUTSIDE.try_with(Cell::get).unwrap_or(0),
    }
}

/// All allocations made so far in this process (0 unless `CountingAlloc` is installed).
pub fn allocations() -> u64 {
    counts().total()
}

/// All allocations made so far by the calling thread (0 unless `CountingAlloc` is installed).
pub fn thread_allocations() -> u64 {
    thread_counts().total()
}

/// Runs `f` and returns the allocations the calling thread made meanwhile, both sides split,
/// with `f`'s result (other threads' allocations are not counted).
pub fn counts_during<R>(f: impl FnOnce() -> R) -> (AllocCounts, R) {
    let before = thread_counts();
    let r = f();
    (thread_counts().since(before), r)
}

/// Runs `f` and returns all allocations the calling thread made meanwhile (inside and outside
/// iceoryx2), with `f`'s result (other threads' allocations are not counted).
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let (n, r) = counts_during(f);
    (n.total(), r)
}

/// Ticks a process runs before [`LoopStats::start`]: its connections settle meanwhile
/// (iceoryx2 allocates while peers come and go), so the counts cover the steady state only.
pub const WARMUP_TICKS: u64 = 5;

/// Steady-state loop statistics of one process.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopStats {
    /// The process name.
    pub process: String,
    /// Ticks handled while counting.
    pub ticks: u64,
    /// Heap allocations while counting, split at the iceoryx2 boundary.
    pub allocations: AllocCounts,
    /// Samples published while counting.
    pub loans: u64,
    /// WaitSet wake-ups while counting.
    pub waitset_wakeups: u64,
    /// Samples lost to full buffers (gaps in the publishers' sequence numbers), all inputs,
    /// in the steady state (see [`LoopStats::set_missed`]).
    pub missed: u64,
    missed_at_start: Option<u64>,
    /// Ticks seen since counting last stopped (the warm-up count).
    since_stop: u64,
    counting: bool,
    mark: AllocCounts,
    mark_sent: u64,
    /// CPU time of the loop's thread while counting, ns; `None` once a reading failed.
    cpu_ns: Option<u64>,
    mark_cpu: Option<u64>,
}

impl LoopStats {
    /// Statistics of `process`, not counting yet.
    pub fn new(process: &str) -> Self {
        Self {
            process: process.to_string(),
            cpu_ns: Some(0),
            ..Self::default()
        }
    }

    /// Starts counting; `sent` is the process's samples published so far.
    pub fn start(&mut self, sent: u64) {
        if !self.counting {
            self.counting = true;
            self.mark_cpu = thread_cpu_ns();
            self.mark = counts();
            self.mark_sent = sent;
        }
    }

    /// One tick of a process loop, with the process's samples published and its inputs'
    /// missed-sample total so far: the [`WARMUP_TICKS`]-th tick since the start (or since
    /// the last [`stop`](Self::stop)) starts counting; every tick counts while counting.
    pub fn on_tick(&mut self, sent: u64, missed: u64) {
        self.since_stop += 1;
        if self.since_stop == WARMUP_TICKS {
            self.start(sent);
            self.set_missed(missed);
        }
        self.tick();
    }

    /// Stops counting (e.g. before printing an episode's summary).
    pub fn stop(&mut self, sent: u64) {
        self.since_stop = 0;
        if self.counting {
            self.counting = false;
            let grown = counts().since(self.mark);
            self.allocations.inside += grown.inside;
            self.allocations.outside += grown.outside;
            self.loans += sent.saturating_sub(self.mark_sent);
            self.cpu_ns = match (self.cpu_ns, self.mark_cpu, thread_cpu_ns()) {
                (Some(total), Some(from), Some(to)) => Some(total + to.saturating_sub(from)),
                _ => None,
            };
        }
    }

    /// Stops counting at the end of a run: [`stop`](Self::stop), then
    /// [`set_missed`](Self::set_missed).
    pub fn finish(&mut self, sent: u64, missed: u64) {
        self.stop(sent);
        self.set_missed(missed);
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

    /// Counts one tick (while counting).
    pub fn tick(&mut self) {
        if self.counting {
            self.ticks += 1;
        }
    }

    /// Counts one WaitSet wake-up (while counting).
    pub fn wakeup(&mut self) {
        if self.counting {
            self.waitset_wakeups += 1;
        }
    }

    /// CPU time the loop's thread ran while counting, ns, if the kernel reports it.
    pub fn cpu_ns(&self) -> Option<u64> {
        self.cpu_ns
    }

    /// Resident memory of this process, KiB (from /proc/self/status), if readable.
    pub fn rss_kib() -> Option<u64> {
        let s = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
        line.split_whitespace().nth(1)?.parse().ok()
    }

    /// What `--stats FILE` writes, with the resident memory read now.
    pub fn report(&self) -> LoopReport {
        let per_tick = |n: u64| {
            if self.ticks == 0 {
                0.0
            } else {
                n as f64 / self.ticks as f64
            }
        };
        LoopReport {
            process: self.process.clone(),
            ticks: self.ticks,
            missed: self.missed,
            allocations: self.allocations.total(),
            allocations_inside_iceoryx2: self.allocations.inside,
            allocations_outside_iceoryx2: self.allocations.outside,
            inside_iceoryx2_per_tick: per_tick(self.allocations.inside),
            outside_iceoryx2_per_tick: per_tick(self.allocations.outside),
            loans: self.loans,
            waitset_wakeups: self.waitset_wakeups,
            rss_kib: Self::rss_kib(),
            cpu_ns: self.cpu_ns,
        }
    }

    /// The JSON object `--stats FILE` writes ([`LoopReport`]).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(&self.report())
    }

    /// Writes [`to_json`](Self::to_json) and a newline to `path`.
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let mut json = self.to_json().map_err(std::io::Error::other)?;
        json.push('\n');
        std::fs::write(path, json)
    }
}

/// The steady-state statistics of one process, as `--stats FILE` writes them (JSON).
///
/// Nothing is clamped or estimated: both allocation counts are measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopReport {
    /// The process name.
    pub process: String,
    /// Ticks counted.
    pub ticks: u64,
    /// Input samples lost to full buffers.
    pub missed: u64,
    /// Every heap allocation while counting.
    pub allocations: u64,
    /// Allocations made inside iceoryx2 calls.
    pub allocations_inside_iceoryx2: u64,
    /// Allocations made outside iceoryx2 calls: floe's own (the goal is zero).
    pub allocations_outside_iceoryx2: u64,
    /// `allocations_inside_iceoryx2` per tick.
    pub inside_iceoryx2_per_tick: f64,
    /// `allocations_outside_iceoryx2` per tick.
    pub outside_iceoryx2_per_tick: f64,
    /// Samples published while counting.
    pub loans: u64,
    /// WaitSet wake-ups while counting.
    pub waitset_wakeups: u64,
    /// Resident memory at the end, KiB.
    pub rss_kib: Option<u64>,
    /// CPU time of the loop's thread while counting, ns (what the ticks cost in compute,
    /// the waiting excluded); absent where the kernel does not report it.
    #[serde(default)]
    pub cpu_ns: Option<u64>,
}

/// CPU time the calling thread has run so far, ns: the first field of
/// `/proc/thread-self/schedstat`, `None` where it cannot be read. Reads into a stack buffer:
/// allocates nothing (called at the start of counting, inside a tick).
pub fn thread_cpu_ns() -> Option<u64> {
    use std::io::Read;
    let mut file = std::fs::File::open("/proc/thread-self/schedstat").ok()?;
    let mut buf = [0u8; 128];
    let n = file.read(&mut buf).ok()?;
    let text = std::str::from_utf8(buf.get(..n)?).ok()?;
    text.split_ascii_whitespace().next()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spins for about `ms` of wall time (CPU time on this thread).
    fn busy(ms: u64) -> u64 {
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed() < std::time::Duration::from_millis(ms) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        x
    }

    #[test]
    fn the_loop_threads_cpu_time_is_counted_while_counting_only() {
        let Some(first) = thread_cpu_ns() else {
            // no schedstat (a kernel without CONFIG_SCHED_INFO): the report says so
            let mut stats = LoopStats::new("test");
            stats.start(0);
            stats.stop(0);
            assert_eq!(stats.report().cpu_ns, None);
            return;
        };
        busy(5);
        let second = thread_cpu_ns().unwrap();
        assert!(second > first, "{first} -> {second}");

        let mut stats = LoopStats::new("test");
        busy(30); // before counting: not counted
        stats.start(0);
        busy(20);
        stats.stop(0);
        busy(30); // after: not counted
        stats.start(0);
        busy(20);
        stats.stop(0);
        let ns = stats.report().cpu_ns.unwrap();
        // 40 ms spun while counting; the thread may be descheduled, never run more
        assert!(ns <= 45_000_000, "{ns} ns");
        assert!(ns >= 1_000_000, "{ns} ns");
    }
}
