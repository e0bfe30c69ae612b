//! The safety shield and the final action choice.
//!
//! With the shield on, every action whose **Priority** occupancy (the cells its trajectory
//! sweeps, from `floe-slam`) is above [`ShieldParams::priority_threshold`] (default
//! [`DEFAULT_PRIORITY_THRESHOLD`] = 0.65), or is NaN (unknown is treated as occupied), is
//! masked before the argmax; bit `a` of the mask is set when action `a` is masked.
//!
//! The choice ([`choose`]):
//! 1. NaN scores count as `-inf`.
//! 2. If some action is unmasked, the unmasked action with the highest score wins (ties:
//!    the lowest index).
//! 3. If **every** action is masked, the mask stays `0b11111` and the action with the
//!    lowest Priority occupancy is chosen (ties: the higher score, then the lowest index):
//!    the least bad sweep, since every action drives forward at 0.15 m/s and stopping is
//!    not one of the five actions.
//! 4. If every remaining candidate scores `-inf` (a broken network or table), the candidate
//!    with the lowest Priority occupancy is chosen the same way.
//!
//! The shield is off with `None` (the process's `--no-shield`); the mask is then 0.
//!
//! ```
//! use floe_policy::shield::{choose, ShieldParams};
//! let scores = [0.0, 0.1, 0.9, 0.2, 0.0];
//! let priority = [0.0, 0.0, 0.8, 0.0, 0.0]; // straight ahead is blocked
//! assert_eq!(choose(&scores, &priority, None), (2, 0));
//! assert_eq!(choose(&scores, &priority, Some(ShieldParams::default())), (3, 1 << 2));
//! ```

use sim::robot::N_ACTIONS;

/// Default Priority occupancy above which an action is masked.
pub const DEFAULT_PRIORITY_THRESHOLD: f32 = 0.65;

/// Bits of every action.
pub const ALL_MASKED: u32 = (1 << N_ACTIONS) - 1;

/// Shield settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShieldParams {
    /// Actions whose Priority occupancy is above this are masked.
    pub priority_threshold: f32,
}

impl Default for ShieldParams {
    fn default() -> Self {
        Self {
            priority_threshold: DEFAULT_PRIORITY_THRESHOLD,
        }
    }
}

impl ShieldParams {
    /// The mask bits: bit `a` set when action `a` is masked.
    pub fn mask(&self, priority: &[f32; N_ACTIONS]) -> u32 {
        priority
            .iter()
            .enumerate()
            .filter(|&(_, &p)| p.is_nan() || p > self.priority_threshold)
            .fold(0, |m, (a, _)| m | (1 << a))
    }
}

/// Chooses an action: `(index, mask)`, index always `< N_ACTIONS`. See the module doc.
pub fn choose(
    scores: &[f32; N_ACTIONS],
    priority: &[f32; N_ACTIONS],
    shield: Option<ShieldParams>,
) -> (usize, u32) {
    let score = |a: usize| {
        if scores[a].is_nan() {
            f32::NEG_INFINITY
        } else {
            scores[a]
        }
    };
    let prio = |a: usize| {
        if priority[a].is_nan() {
            f32::INFINITY
        } else {
            priority[a]
        }
    };
    let mask = shield.map_or(0, |s| s.mask(priority));
    let candidates = if mask == ALL_MASKED {
        ALL_MASKED
    } else {
        !mask & ALL_MASKED
    };
    let is_candidate = |a: usize| candidates & (1 << a) != 0;

    let mut best: Option<usize> = None;
    if mask != ALL_MASKED {
        for a in (0..N_ACTIONS).filter(|&a| is_candidate(a)) {
            if best.is_none_or(|b| score(a) > score(b)) {
                best = Some(a);
            }
        }
        if let Some(b) = best
            && score(b) > f32::NEG_INFINITY
        {
            return (b, mask);
        }
    }
    // Every action masked, or every candidate scores -inf: the lowest Priority occupancy.
    best = None;
    for a in (0..N_ACTIONS).filter(|&a| is_candidate(a)) {
        let better =
            best.is_none_or(|b| prio(a) < prio(b) || (prio(a) == prio(b) && score(a) > score(b)));
        if better {
            best = Some(a);
        }
    }
    (best.unwrap_or(2), mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_action_is_never_chosen() {
        let shield = Some(ShieldParams::default());
        let scores = [1.0, 2.0, 10.0, 3.0, 0.0];
        for blocked in 0..N_ACTIONS {
            let mut priority = [0.1; N_ACTIONS];
            priority[blocked] = 0.66;
            let (i, m) = choose(&scores, &priority, shield);
            assert_ne!(i, blocked);
            assert_eq!(m, 1 << blocked);
        }
        // at the threshold is not above it
        let (i, m) = choose(&scores, &[0.0, 0.0, 0.65, 0.0, 0.0], shield);
        assert_eq!((i, m), (2, 0));
        // NaN priority is masked
        let (i, m) = choose(&scores, &[0.0, 0.0, f32::NAN, 0.0, 0.0], shield);
        assert_eq!((i, m), (3, 1 << 2));
    }

    #[test]
    fn all_masked_picks_the_lowest_priority() {
        let shield = Some(ShieldParams::default());
        let scores = [5.0, 4.0, 3.0, 2.0, 1.0];
        let (i, m) = choose(&scores, &[0.9, 0.8, 1.0, 0.7, 0.95], shield);
        assert_eq!((i, m), (3, ALL_MASKED));
        // ties: the higher score
        let (i, _) = choose(&scores, &[0.9, 0.7, 1.0, 0.7, 0.95], shield);
        assert_eq!(i, 1);
        // NaN priorities lose
        let (i, _) = choose(&scores, &[f32::NAN, 0.99, f32::NAN, 0.98, 0.99], shield);
        assert_eq!(i, 3);
        let (i, m) = choose(&scores, &[f32::NAN; 5], shield);
        assert_eq!((i, m), (0, ALL_MASKED));
    }

    #[test]
    fn no_shield_and_nan_scores() {
        let priority = [1.0; N_ACTIONS];
        assert_eq!(choose(&[0.0, 1.0, 0.5, 0.0, 0.0], &priority, None), (1, 0));
        let (i, m) = choose(&[f32::NAN, 1.0, f32::NAN, 2.0, f32::NAN], &priority, None);
        assert_eq!((i, m), (3, 0));
        // every score NaN: the lowest priority
        let (i, _) = choose(&[f32::NAN; 5], &[0.5, 0.4, 0.3, 0.2, 0.6], None);
        assert_eq!(i, 3);
        let (i, _) = choose(&[f32::NAN; 5], &[f32::NAN; 5], None);
        assert!(i < N_ACTIONS);
        // an inf score is a legitimate maximum
        assert_eq!(
            choose(&[0.0, f32::INFINITY, 0.0, 0.0, 0.0], &priority, None).0,
            1
        );
    }
}
