//! [`Pace`]: whether a running stack went on undisturbed while a test did something beside
//! it (killed a tool, flooded a bridge): the policy's decisions, tapped, must show no gap in
//! their sequence numbers and no pause beyond 400 ms (four ticks at 10 Hz).

use std::time::{Duration, Instant};

use shared_types::{Action, FloeNode, Namespace, ServicePath, Subscriber, Topic};

/// The longest pause between two decisions that still counts as undisturbed.
pub const MAX_PAUSE: Duration = Duration::from_millis(400);

/// The decisions of the stack in one namespace, as a tap sees them.
pub struct Pace {
    rx: Subscriber<Action>,
    last_seq: Option<u64>,
    last_at: Instant,
    gaps: u64,
    longest: Duration,
}

impl Pace {
    /// Taps the actions of namespace `ns` through `node`.
    pub fn new(node: &FloeNode, ns: &str) -> Self {
        let ns = Namespace::new(ns).expect("a valid namespace");
        let rx = node
            .tap::<Action>(ServicePath {
                ns,
                topic: Topic::Action,
            })
            .expect("a tap on the actions");
        Self {
            rx,
            last_seq: None,
            last_at: Instant::now(),
            gaps: 0,
            longest: Duration::ZERO,
        }
    }

    /// Takes what arrived (call it at least every 400 ms: the topic buffers four); gaps
    /// and pauses count from the first decision on.
    pub fn drain(&mut self) {
        while let Some(a) = self.rx.receive().expect("receive an action") {
            if let Some(prev) = self.last_seq {
                self.gaps += a.header.seq.saturating_sub(prev + 1);
                self.longest = self.longest.max(self.last_at.elapsed());
            }
            self.last_seq = Some(a.header.seq);
            self.last_at = Instant::now();
        }
    }

    /// Drops what is buffered and starts counting afresh.
    pub fn restart(&mut self) {
        while self.rx.receive().expect("receive an action").is_some() {}
        self.last_seq = None;
        self.last_at = Instant::now();
        self.gaps = 0;
        self.longest = Duration::ZERO;
    }

    /// Watches for `d`.
    pub fn watch(&mut self, d: Duration) {
        let until = Instant::now() + d;
        while Instant::now() < until {
            self.drain();
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Panics unless decisions came, none was lost and none came late, while `what`.
    pub fn assert_undisturbed(&self, what: &str) {
        assert!(self.last_seq.is_some(), "the policy decided ({what})");
        assert_eq!(self.gaps, 0, "no decision lost while {what}");
        // the pause still going on counts too: a stack that stopped deciding is disturbed
        let longest = self.longest.max(self.last_at.elapsed());
        assert!(
            longest < MAX_PAUSE,
            "decisions kept their 10 Hz pace while {what} (longest pause {longest:?})"
        );
    }
}
