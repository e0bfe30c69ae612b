//! The replay memory: a ring of fixed-size transitions, allocated once at its capacity
//! (the paper's 10^6). Pushing never allocates; when full, the oldest transition is
//! overwritten.
//!
//! ```
//! use floe_learn::replay::{Replay, Transition};
//! let mut r = Replay::new(2);
//! for k in 0..3 {
//!     r.push(Transition { reward: k as f32, ..Transition::default() });
//! }
//! assert_eq!(r.len(), 2);
//! assert_eq!(r.get(0).reward, 2.0, "slot 0 was overwritten by the third push");
//! ```

use sim::observation::OBS_LEN;

/// One piece of experience, 236 bytes: from `obs`, `action` earned `reward` (the
/// discounted sum of the next n rewards, for an n-step return) and led, n steps later, to
/// `next_obs`, whose value counts with the factor `discount` (`gamma^n`; 0 when the
/// episode ended in between: goal, collision or timeout, nothing to bootstrap from).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub obs: [f32; OBS_LEN],
    pub next_obs: [f32; OBS_LEN],
    pub reward: f32,
    pub discount: f32,
    pub action: u8,
}

impl Default for Transition {
    fn default() -> Self {
        Self {
            obs: [0.0; OBS_LEN],
            next_obs: [0.0; OBS_LEN],
            reward: 0.0,
            discount: 0.0,
            action: 0,
        }
    }
}

/// The ring.
#[derive(Debug)]
pub struct Replay {
    buf: Vec<Transition>,
    capacity: usize,
    next: usize,
    pushed: u64,
}

impl Replay {
    /// A ring of `capacity` transitions (at least 1), reserved now. The memory is touched
    /// as it fills (10^6 transitions reserve 236 MB).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            buf: Vec::with_capacity(capacity),
            capacity,
            next: 0,
            pushed: 0,
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn len(&self) -> usize {
        self.buf.len()
    }

    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    /// Transitions pushed since creation (overwritten ones included).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Adds a transition, overwriting the oldest once full.
    pub fn push(&mut self, t: Transition) {
        if self.buf.len() < self.capacity {
            self.buf.push(t);
        } else {
            self.buf[self.next] = t;
        }
        self.next = (self.next + 1) % self.capacity;
        self.pushed += 1;
    }

    /// Slot `i` (`i < len`).
    pub fn get(&self, i: usize) -> &Transition {
        &self.buf[i]
    }

    /// The address of the storage (a test checks it never moves).
    pub fn storage_ptr(&self) -> *const Transition {
        self.buf.as_ptr()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(k: u32) -> Transition {
        Transition {
            reward: k as f32,
            action: (k % 5) as u8,
            discount: if k.is_multiple_of(7) { 0.0 } else { 0.97 },
            obs: [k as f32; OBS_LEN],
            next_obs: [k as f32 + 0.5; OBS_LEN],
        }
    }

    #[test]
    fn ring_overwrites_the_oldest_and_never_reallocates() {
        let mut r = Replay::new(100);
        let ptr = r.storage_ptr();
        assert!(r.is_empty());
        for k in 0..250 {
            r.push(t(k));
            assert_eq!(r.len(), (k as usize + 1).min(100));
        }
        assert_eq!(r.storage_ptr(), ptr, "no reallocation");
        assert_eq!(r.pushed(), 250);
        // slot i holds the newest k with k % 100 == i: 200..250 in 0..50, 150..200 in 50..100
        for i in 0..100 {
            let want = if i < 50 { 200 + i } else { 100 + i };
            assert_eq!(*r.get(i as usize), t(want));
        }
        assert_eq!(std::mem::size_of::<Transition>(), 236);
    }

    #[test]
    fn paper_capacity_is_reserved_up_front() {
        let r = Replay::new(1_000_000);
        assert_eq!(r.capacity(), 1_000_000);
        assert!(r.buf.capacity() >= 1_000_000);
        assert_eq!(Replay::new(0).capacity(), 1);
    }
}
