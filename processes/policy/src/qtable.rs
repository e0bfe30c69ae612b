//! Tabular Q-learning: the table and the discretisation of the **same** 28-value
//! observation (`floe-obs-v1`) the network sees, so both learners get identical inputs.
//!
//! Discretisation [`DISCRETISATION`] = `"floe-ql-front5x3-bearing8-dist2-v1"`:
//!
//! - **5 front sectors x 3 range bins.** The policy beams whose angles lie in
//!   [-90, +90] deg are observation entries 6..=18 (beam `k` looks at `-180 + 15 k` deg).
//!   They are grouped right to left, in the order of the actions (action 0 turns right):
//!
//!   | sector | obs entries | beam angles, deg |
//!   |--------|-------------|------------------|
//!   | 0 (right)       | 6, 7, 8    | -90, -75, -60 |
//!   | 1 (front-right) | 9, 10      | -45, -30      |
//!   | 2 (front)       | 11, 12, 13 | -15, 0, 15    |
//!   | 3 (front-left)  | 14, 15     | 30, 45        |
//!   | 4 (left)        | 16, 17, 18 | 60, 75, 90    |
//!
//!   A sector's value is the minimum of its entries (range / 12 m), binned: `0` near
//!   (< 0.6 m, obs < 0.05), `1` mid (< 1.5 m, obs < 0.125), `2` far. A NaN reads as near.
//! - **Goal bearing, 8 bins of 45 deg centred on 0:** `round(4 * obs[25])` modulo 8, so bin
//!   0 is [-22.5, 22.5) deg (straight ahead), 2 is 90 deg to the left, 4 behind, 6 to the
//!   right. Non-finite reads as bin 0.
//! - **Goal distance, 2 bins:** `0` near (< 1 m, `obs[24] < 0.1`), else `1` far (NaN: far).
//!
//! `state = ((((s0 * 3 + s1) * 3 + s2) * 3 + s3) * 3 + s4) * 16 + bearing * 2 + distance`,
//! in `0..3888` (3^5 * 8 * 2) for every input, garbage included.
//!
//! ```
//! use floe_policy::qtable::{state_index, QTable, N_STATES};
//! let mut obs = [1.0f32; 28]; // everything far, goal straight ahead and far
//! obs[25] = 0.0;
//! let open = state_index(&obs);
//! obs[12] = 0.3 / 12.0; // something 0.3 m straight ahead
//! assert_ne!(state_index(&obs), open);
//! let table = QTable::new(0.0);
//! assert_eq!(table.q(open), [0.0; 5]);
//! assert_eq!(table.n_states(), N_STATES);
//! ```

use sim::observation::OBS_LEN;
use sim::robot::N_ACTIONS;

/// Name of the discretisation; QL policy files carry it and a different one is refused.
pub const DISCRETISATION: &str = "floe-ql-front5x3-bearing8-dist2-v1";

/// Observation entries of each front sector, right to left.
pub const SECTORS: [&[usize]; 5] = [
    &[6, 7, 8],
    &[9, 10],
    &[11, 12, 13],
    &[14, 15],
    &[16, 17, 18],
];

/// Range bin edges in observation units (range / 12 m): 0.6 m and 1.5 m.
pub const RANGE_EDGES: [f32; 2] = [0.6 / 12.0, 1.5 / 12.0];

/// Goal distance bin edge in observation units (distance / 10 m): 1 m.
pub const NEAR_GOAL: f32 = 1.0 / 10.0;

/// Range bins per sector.
pub const RANGE_BINS: usize = 3;
/// Goal bearing bins.
pub const BEARING_BINS: usize = 8;
/// Goal distance bins.
pub const DISTANCE_BINS: usize = 2;

/// Number of discrete states: 3^5 * 8 * 2 = 3888.
pub const N_STATES: usize = RANGE_BINS.pow(SECTORS.len() as u32) * BEARING_BINS * DISTANCE_BINS;

/// The range bin of an observation value (NaN: near).
pub fn range_bin(v: f32) -> usize {
    if v.is_nan() || v < RANGE_EDGES[0] {
        0
    } else if v < RANGE_EDGES[1] {
        1
    } else {
        2
    }
}

/// The goal bearing bin of `obs[25]` (bearing / pi).
pub fn bearing_bin(b: f32) -> usize {
    if !b.is_finite() {
        return 0;
    }
    // Clamp first so huge values cannot overflow the cast; rem_euclid wraps -4 to 4.
    ((b.clamp(-2.0, 2.0) * 4.0).round() as i32).rem_euclid(BEARING_BINS as i32) as usize
}

/// The goal distance bin of `obs[24]` (distance / 10 m).
pub fn distance_bin(d: f32) -> usize {
    if d < NEAR_GOAL { 0 } else { 1 }
}

/// The discrete state of an observation, always `< N_STATES`.
pub fn state_index(obs: &[f32; OBS_LEN]) -> usize {
    let mut s = 0;
    for sector in SECTORS {
        let m = sector.iter().map(|&i| obs[i]).fold(f32::INFINITY, |a, v| {
            if v.is_nan() || v < a { v } else { a }
        });
        s = s * RANGE_BINS + range_bin(m);
    }
    (s * BEARING_BINS + bearing_bin(obs[25])) * DISTANCE_BINS + distance_bin(obs[24])
}

/// The Q-table: [`N_STATES`] rows of [`N_ACTIONS`] values.
#[derive(Debug, Clone, PartialEq)]
pub struct QTable {
    values: Vec<[f32; N_ACTIONS]>,
}

impl Default for QTable {
    fn default() -> Self {
        Self::new(0.0)
    }
}

impl QTable {
    /// A table with every value `fill`.
    pub fn new(fill: f32) -> Self {
        Self {
            values: vec![[fill; N_ACTIONS]; N_STATES],
        }
    }

    /// A table from `N_STATES * N_ACTIONS` values, row-major (state-major); `None` for
    /// another length.
    pub fn from_values(v: &[f32]) -> Option<Self> {
        if v.len() != N_STATES * N_ACTIONS {
            return None;
        }
        Some(Self {
            values: v
                .chunks_exact(N_ACTIONS)
                .map(|c| std::array::from_fn(|a| c[a]))
                .collect(),
        })
    }

    /// Number of states (always [`N_STATES`]).
    pub fn n_states(&self) -> usize {
        self.values.len()
    }

    /// The row of `state`; an out-of-range state reads as all zeros.
    pub fn q(&self, state: usize) -> [f32; N_ACTIONS] {
        self.values.get(state).copied().unwrap_or([0.0; N_ACTIONS])
    }

    /// The row of `state` for updating (the trainer); `None` out of range.
    pub fn q_mut(&mut self, state: usize) -> Option<&mut [f32; N_ACTIONS]> {
        self.values.get_mut(state)
    }

    /// The Q-values of an observation.
    pub fn q_obs(&self, obs: &[f32; OBS_LEN]) -> [f32; N_ACTIONS] {
        self.q(state_index(obs))
    }

    /// All rows, state-major.
    pub fn rows(&self) -> &[[f32; N_ACTIONS]] {
        &self.values
    }

    /// All values, row-major, as one flat iterator.
    pub fn values(&self) -> impl Iterator<Item = f32> + '_ {
        self.values.iter().flatten().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_obs() -> [f32; OBS_LEN] {
        let mut obs = [1.0f32; OBS_LEN];
        obs[24] = 0.5;
        obs[25] = 0.0;
        obs
    }

    #[test]
    fn size_is_3888() {
        assert_eq!(N_STATES, 3888);
        assert_eq!(QTable::new(0.0).rows().len(), 3888);
        // every front beam is in exactly one sector
        let mut all: Vec<usize> = SECTORS.iter().flat_map(|s| s.iter().copied()).collect();
        all.sort_unstable();
        assert_eq!(all, (6..=18).collect::<Vec<_>>());
        for &i in &all {
            let deg = sim::lidar::beam_angle(sim::observation::POLICY_BEAMS[i]).to_degrees();
            assert!((-90.01..=90.01).contains(&deg), "{i}: {deg}");
        }
    }

    #[test]
    fn obstacles_in_front_change_the_state() {
        let obs = open_obs();
        let open = state_index(&obs);
        let mut near = obs;
        near[12] = 0.4 / 12.0;
        let mut mid = obs;
        mid[13] = 1.0 / 12.0;
        let (n, m) = (state_index(&near), state_index(&mid));
        assert!(n != open && m != open && n != m);
        // the sector digit: sector 2 has weight 3^2 * 16
        assert_eq!(open - n, 2 * 9 * 16);
        assert_eq!(open - m, 9 * 16);
        // a beam behind the robot (entry 0, -180 deg) is not in any sector
        let mut behind = obs;
        behind[0] = 0.01;
        assert_eq!(state_index(&behind), open);
    }

    #[test]
    fn goal_bins() {
        assert_eq!(bearing_bin(0.0), 0);
        assert_eq!(bearing_bin(0.1), 0); // 18 deg
        assert_eq!(bearing_bin(0.5), 2); // 90 deg left
        assert_eq!(bearing_bin(-0.5), 6); // 90 deg right
        assert_eq!(bearing_bin(1.0), 4);
        assert_eq!(bearing_bin(-1.0), 4);
        assert_eq!(distance_bin(0.05), 0);
        assert_eq!(distance_bin(0.2), 1);
        let mut obs = open_obs();
        let far = state_index(&obs);
        obs[24] = 0.05;
        assert_eq!(far - state_index(&obs), 1);
    }

    #[test]
    fn garbage_maps_to_a_valid_state() {
        let specials = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1e30,
            1e30,
            f32::MIN_POSITIVE,
            -0.0,
        ];
        for &g in &specials {
            let obs = [g; OBS_LEN];
            assert!(state_index(&obs) < N_STATES, "{g}");
            for i in 0..OBS_LEN {
                let mut obs = open_obs();
                obs[i] = g;
                assert!(state_index(&obs) < N_STATES, "{i} = {g}");
            }
        }
        let mut obs = open_obs();
        obs[11] = f32::NAN;
        assert_eq!(
            state_index(&obs),
            open_obs_with(11, 0.0),
            "NaN reads as near"
        );
        // the last state: every sector far, goal at -45 deg (bin 7), far
        assert_eq!(open_obs_with(25, -0.25), N_STATES - 1);
        assert_eq!(open_obs_with(24, 0.0) % 2, 0);
    }

    fn open_obs_with(i: usize, v: f32) -> usize {
        let mut obs = open_obs();
        obs[i] = v;
        state_index(&obs)
    }

    #[test]
    fn from_values_round_trips() {
        let v: Vec<f32> = (0..N_STATES * N_ACTIONS).map(|k| k as f32).collect();
        let t = QTable::from_values(&v).unwrap();
        assert_eq!(t.q(1), [5.0, 6.0, 7.0, 8.0, 9.0]);
        assert_eq!(t.values().collect::<Vec<_>>(), v);
        assert!(QTable::from_values(&v[1..]).is_none());
        assert_eq!(t.q(N_STATES), [0.0; 5]);
    }
}
