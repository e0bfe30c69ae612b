//! Pairing samples of different topics by origin stamp: [`OriginRing`] keeps the last few
//! values of one input, each under the origin stamp of the sample it came in, and finds the
//! one that belongs with a sample of another input.
//!
//! In lockstep every sample of a tick carries the scan's stamp as its origin, so the lookup
//! finds the value of the same tick exactly. With sensors on their own clocks (a LIDAR and
//! a motor controller) origins differ; then the lookup falls back to the newest value at
//! or before the stamp asked for. A node keeps one ring per input instead of draining a
//! subscriber until the sample of a given origin turns up: the main hands it every sample
//! as it comes, in any order and at any rate.
//!
//! ```
//! use shared_types::pairing::OriginRing;
//! let mut scans: OriginRing<[f32; 2], 4> = OriginRing::new([0.0; 2]);
//! scans.push(100, [1.0, 1.0]);
//! scans.push_with(200, |r| *r = [2.0, 2.0]); // in place: no copy of a big value
//! assert_eq!(scans.at_or_before(200), Some(&[2.0, 2.0])); // the same origin
//! assert_eq!(scans.at_or_before(150), Some(&[1.0, 1.0])); // the newest before it
//! assert_eq!(scans.at_or_before(99), None); // nothing that old
//! ```
//!
//! Nothing here allocates after [`OriginRing::new`].

/// The last `N` values of one input, each under its sample's origin stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct OriginRing<T, const N: usize> {
    origins: [u64; N],
    values: [T; N],
    /// How many slots hold a value (at most `N`).
    len: usize,
    /// The slot the next value goes into (the oldest once the ring is full).
    next: usize,
}

impl<T: Copy, const N: usize> OriginRing<T, N> {
    /// An empty ring; `fill` only initialises the slots (it is never returned).
    pub fn new(fill: T) -> Self {
        const { assert!(N > 0, "an OriginRing needs at least one slot") };
        Self {
            origins: [0; N],
            values: [fill; N],
            len: 0,
            next: 0,
        }
    }

    /// Keeps `value` under `origin`, dropping the oldest value once the ring is full.
    pub fn push(&mut self, origin: u64, value: T) {
        self.push_with(origin, |slot| *slot = value);
    }

    /// Like [`OriginRing::push`], with the value written in place by `write` (the slot still
    /// holds an older value, which `write` must overwrite completely).
    pub fn push_with(&mut self, origin: u64, write: impl FnOnce(&mut T)) {
        let slot = self.next;
        self.origins[slot] = origin;
        write(&mut self.values[slot]);
        self.next = (slot + 1) % N;
        self.len = (self.len + 1).min(N);
    }

    /// The value for `origin`: the one kept under exactly that origin if there is one, else
    /// the one with the greatest origin before it; `None` if every value kept is newer (or
    /// none is). Of equal origins the one pushed last wins.
    pub fn at_or_before(&self, origin: u64) -> Option<&T> {
        self.entry_at_or_before(origin).map(|(_, v)| v)
    }

    /// [`OriginRing::at_or_before`] with the origin the value was kept under.
    pub fn entry_at_or_before(&self, origin: u64) -> Option<(u64, &T)> {
        // oldest to newest, so that a later push of the same origin replaces an earlier one
        self.best(|o, best| o <= origin && best.is_none_or(|b| o >= b))
    }

    /// The value with the smallest origin at or after `origin`, with that origin; `None` if
    /// every value kept is older (or none is). Of equal origins the one pushed last wins.
    /// With [`OriginRing::entry_at_or_before`] it brackets a stamp, for interpolation.
    pub fn entry_at_or_after(&self, origin: u64) -> Option<(u64, &T)> {
        self.best(|o, best| o >= origin && best.is_none_or(|b| o <= b))
    }

    /// The slot that `better(origin, best so far)` picks, oldest to newest.
    fn best(&self, better: impl Fn(u64, Option<u64>) -> bool) -> Option<(u64, &T)> {
        let mut best: Option<(u64, usize)> = None;
        for k in 0..self.len {
            let slot = (self.next + N - self.len + k) % N;
            let o = self.origins[slot];
            if better(o, best.map(|(b, _)| b)) {
                best = Some((o, slot));
            }
        }
        best.map(|(o, slot)| (o, &self.values[slot]))
    }

    /// The origin of the value pushed last, if any.
    pub fn newest_origin(&self) -> Option<u64> {
        (self.len > 0).then(|| self.origins[(self.next + N - 1) % N])
    }

    /// Forgets every value.
    pub fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_origin_first_then_the_newest_before() {
        let mut r: OriginRing<u32, 3> = OriginRing::new(0);
        assert_eq!(r.at_or_before(u64::MAX), None);
        r.push(10, 1);
        r.push(30, 3);
        r.push(20, 2); // out of order
        assert_eq!(r.at_or_before(20), Some(&2));
        assert_eq!(r.at_or_before(25), Some(&2));
        assert_eq!(r.at_or_before(35), Some(&3));
        assert_eq!(r.newest_origin(), Some(20));
        r.push(40, 4); // drops origin 10
        assert_eq!(r.at_or_before(15), None);
        r.push(40, 5);
        assert_eq!(r.at_or_before(40), Some(&5));
        // kept now: 20, 40 (4), 40 (5)
        assert_eq!(r.entry_at_or_after(21), Some((40, &5)));
        assert_eq!(r.entry_at_or_after(15), Some((20, &2)));
        assert_eq!(r.entry_at_or_after(41), None);
        assert_eq!(r.entry_at_or_before(39), Some((20, &2)));
        r.clear();
        assert!(r.is_empty() && r.at_or_before(40).is_none());
    }
}
