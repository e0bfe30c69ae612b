//! [`Background`]: a test's helper thread (say a fake publisher) that runs until the value
//! drops, then is told to stop and joined, so no test leaves a thread or its ports behind.
//!
//! ```
//! use std::sync::atomic::{AtomicU64, Ordering};
//! use std::sync::Arc;
//! let turns = Arc::new(AtomicU64::new(0));
//! let t = turns.clone();
//! let worker = floe_tests::Background::spawn(0, move |stop| {
//!     while !stop() {
//!         t.fetch_add(1, Ordering::Relaxed);
//!         std::thread::yield_now();
//!     }
//! });
//! drop(worker); // stops and joins
//! let n = turns.load(Ordering::Relaxed);
//! assert_eq!(turns.load(Ordering::Relaxed), n);
//! ```

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// A thread running `body` until dropped.
pub struct Background {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Background {
    /// Runs `body(stop)` on a new thread (`stack_bytes`: its stack size, 0 for the default;
    /// iceoryx2 ports on a spawned thread need more than 224 KiB); `stop()` turns true when
    /// the returned value drops.
    pub fn spawn(
        stack_bytes: usize,
        body: impl FnOnce(&dyn Fn() -> bool) + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let mut builder = std::thread::Builder::new().name("floe-test-background".into());
        if stack_bytes > 0 {
            builder = builder.stack_size(stack_bytes);
        }
        let thread = builder
            .spawn(move || body(&|| flag.load(Ordering::Relaxed)))
            .expect("a test thread starts");
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
