//! The paper's Q-network: 28 -> 64 -> 64 -> 5, ReLU on the two hidden layers, a linear
//! output (one Q-value per action), statically sized with nalgebra (`f32`).
//!
//! | tensor | shape   | parameters |
//! |--------|---------|------------|
//! | `w1`   | 64 x 28 | 1792       |
//! | `b1`   | 64      | 64 (1856 with `w1`) |
//! | `w2`   | 64 x 64 | 4096       |
//! | `b2`   | 64      | 64 (4160 with `w2`) |
//! | `w3`   | 5 x 64  | 320        |
//! | `b3`   | 5       | 5 (325 with `w3`) |
//!
//! 6341 in all. `h1 = relu(w1 x + b1)`, `h2 = relu(w2 h1 + b2)`, `q = w3 h2 + b3`.
//! Weight matrices are `out x in` (row `i` holds the weights into unit `i`); the large
//! ones are boxed so an [`Mlp`] is cheap to move. nalgebra stores matrices column-major,
//! but the *flat* parameter order ([`Mlp::write_params`], [`Mlp::from_params`], the policy
//! file's payload) is `w1` row-major, `b1`, `w2` row-major, `b2`, `w3` row-major, `b3`.
//!
//! [`Mlp::forward`] allocates nothing.
//!
//! ```
//! use floe_policy::mlp::{Mlp, PARAMETER_COUNT};
//! let net = Mlp::new_seeded(7);
//! assert_eq!(net.parameter_count(), PARAMETER_COUNT);
//! let q = net.forward(&[0.5; 28]);
//! assert!(q.iter().all(|v| v.is_finite()));
//! assert_eq!(q, Mlp::new_seeded(7).forward(&[0.5; 28]), "the seed fixes the weights");
//! ```

use nalgebra::{SMatrix, SVector};
use sim::observation::OBS_LEN;
use sim::rng::{SeedableRng, SplitMix64, symmetric};
use sim::robot::N_ACTIONS;

/// Units per hidden layer.
pub const HIDDEN: usize = 64;

/// Layer widths, input to output (what a DQN policy file's header says).
pub const LAYERS: [usize; 4] = [OBS_LEN, HIDDEN, HIDDEN, N_ACTIONS];

/// Trainable parameters: 1856 + 4160 + 325.
pub const PARAMETER_COUNT: usize =
    HIDDEN * OBS_LEN + HIDDEN + HIDDEN * HIDDEN + HIDDEN + N_ACTIONS * HIDDEN + N_ACTIONS;

/// The input vector.
pub type Input = SVector<f32, OBS_LEN>;
/// A hidden activation vector.
pub type Hidden = SVector<f32, HIDDEN>;
/// The output vector (one Q-value per action).
pub type Output = SVector<f32, N_ACTIONS>;
/// Layer 2's weights, 64 x 64: the largest layer (4,096 of the 6,341 parameters).
pub type HiddenWeights = SMatrix<f32, HIDDEN, HIDDEN>;

/// The network. Fields are public so the trainer can add backward passes and Adam
/// without copying; shapes are fixed by the types.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// Layer 1 weights, 64 x 28 (`out x in`).
    pub w1: Box<SMatrix<f32, HIDDEN, OBS_LEN>>,
    /// Layer 1 bias, 64.
    pub b1: Hidden,
    /// Layer 2 weights, 64 x 64.
    pub w2: Box<HiddenWeights>,
    /// Layer 2 bias, 64.
    pub b2: Hidden,
    /// Output weights, 5 x 64.
    pub w3: Box<SMatrix<f32, N_ACTIONS, HIDDEN>>,
    /// Output bias, 5.
    pub b3: Output,
}

/// Every intermediate of one forward pass (what backpropagation needs).
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    pub x: Input,
    /// `relu(w1 x + b1)`.
    pub h1: Hidden,
    /// `relu(w2 h1 + b2)`.
    pub h2: Hidden,
    /// `w3 h2 + b3`.
    pub q: Output,
}

impl Default for Mlp {
    /// The seed-0 network of [`Mlp::new_seeded`].
    fn default() -> Self {
        Self::new_seeded(0)
    }
}

impl Mlp {
    /// Every weight and bias zero.
    pub fn zeros() -> Self {
        Self {
            w1: Box::new(SMatrix::zeros()),
            b1: Hidden::zeros(),
            w2: Box::new(SMatrix::zeros()),
            b2: Hidden::zeros(),
            w3: Box::new(SMatrix::zeros()),
            b3: Output::zeros(),
        }
    }

    /// Deterministic initialisation from a seed: hidden layers He-uniform
    /// (`U(-sqrt(6/fan_in), +sqrt(6/fan_in))`, for ReLU), the output layer Xavier-uniform
    /// (`U(-sqrt(6/(fan_in+fan_out)), ...)`), biases zero. Draws come from
    /// a [`SplitMix64`] seeded with `seed` (see [`sim::rng`]), one [`symmetric`] draw per
    /// weight in the flat parameter order (`w1` row-major, `w2`, `w3`).
    pub fn new_seeded(seed: u64) -> Self {
        let mut rng = SplitMix64::seed_from_u64(seed);
        let mut net = Self::zeros();
        let a1 = (6.0 / OBS_LEN as f32).sqrt();
        let a2 = (6.0 / HIDDEN as f32).sqrt();
        let a3 = (6.0 / (HIDDEN + N_ACTIONS) as f32).sqrt();
        for i in 0..HIDDEN {
            for j in 0..OBS_LEN {
                net.w1[(i, j)] = symmetric(&mut rng, a1);
            }
        }
        for i in 0..HIDDEN {
            for j in 0..HIDDEN {
                net.w2[(i, j)] = symmetric(&mut rng, a2);
            }
        }
        for i in 0..N_ACTIONS {
            for j in 0..HIDDEN {
                net.w3[(i, j)] = symmetric(&mut rng, a3);
            }
        }
        net
    }

    /// Number of trainable parameters (6341).
    pub const fn parameter_count(&self) -> usize {
        PARAMETER_COUNT
    }

    /// The Q-values of an observation. Allocates nothing.
    pub fn forward(&self, obs: &[f32; OBS_LEN]) -> [f32; N_ACTIONS] {
        self.forward_trace(obs).q.into()
    }

    /// The forward pass with its intermediates.
    pub fn forward_trace(&self, obs: &[f32; OBS_LEN]) -> Trace {
        let x = Input::from_column_slice(obs);
        let h1 = (self.w1.as_ref() * x + self.b1).map(relu);
        let h2 = (self.w2.as_ref() * h1 + self.b2).map(relu);
        let q = self.w3.as_ref() * h2 + self.b3;
        Trace { x, h1, h2, q }
    }

    /// Writes the parameters in the flat order (see the module doc) into
    /// `out[..PARAMETER_COUNT]`. Returns `false` (writing nothing) if `out` is shorter.
    pub fn write_params(&self, out: &mut [f32]) -> bool {
        let Some(out) = out.get_mut(..PARAMETER_COUNT) else {
            return false;
        };
        let mut k = 0;
        let mut put = |v: f32| {
            out[k] = v;
            k += 1;
        };
        for i in 0..HIDDEN {
            for j in 0..OBS_LEN {
                put(self.w1[(i, j)]);
            }
        }
        self.b1.iter().for_each(|&v| put(v));
        for i in 0..HIDDEN {
            for j in 0..HIDDEN {
                put(self.w2[(i, j)]);
            }
        }
        self.b2.iter().for_each(|&v| put(v));
        for i in 0..N_ACTIONS {
            for j in 0..HIDDEN {
                put(self.w3[(i, j)]);
            }
        }
        self.b3.iter().for_each(|&v| put(v));
        true
    }

    /// The parameters in the flat order.
    pub fn params(&self) -> Vec<f32> {
        let mut v = vec![0.0; PARAMETER_COUNT];
        self.write_params(&mut v);
        v
    }

    /// A network from parameters in the flat order; `None` unless exactly
    /// [`PARAMETER_COUNT`] values are given.
    pub fn from_params(p: &[f32]) -> Option<Self> {
        if p.len() != PARAMETER_COUNT {
            return None;
        }
        let mut net = Self::zeros();
        let mut it = p.iter().copied();
        let mut next = || it.next().unwrap_or(0.0);
        for i in 0..HIDDEN {
            for j in 0..OBS_LEN {
                net.w1[(i, j)] = next();
            }
        }
        net.b1.iter_mut().for_each(|v| *v = next());
        for i in 0..HIDDEN {
            for j in 0..HIDDEN {
                net.w2[(i, j)] = next();
            }
        }
        net.b2.iter_mut().for_each(|v| *v = next());
        for i in 0..N_ACTIONS {
            for j in 0..HIDDEN {
                net.w3[(i, j)] = next();
            }
        }
        net.b3.iter_mut().for_each(|v| *v = next());
        Some(net)
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.w1.iter().all(|v| v.is_finite())
            && self.b1.iter().all(|v| v.is_finite())
            && self.w2.iter().all(|v| v.is_finite())
            && self.b2.iter().all(|v| v.is_finite())
            && self.w3.iter().all(|v| v.is_finite())
            && self.b3.iter().all(|v| v.is_finite())
    }
}

/// Names the flat parameter `k` (`"w2[3,7]"`, `"b3[4]"`), for error messages.
pub fn describe_param(k: usize) -> String {
    let blocks: [(&str, usize, usize); 6] = [
        ("w1", HIDDEN, OBS_LEN),
        ("b1", HIDDEN, 1),
        ("w2", HIDDEN, HIDDEN),
        ("b2", HIDDEN, 1),
        ("w3", N_ACTIONS, HIDDEN),
        ("b3", N_ACTIONS, 1),
    ];
    let mut k = k;
    for (name, rows, cols) in blocks {
        let n = rows * cols;
        if k < n {
            return if cols == 1 {
                format!("{name}[{k}]")
            } else {
                format!("{name}[{},{}]", k / cols, k % cols)
            };
        }
        k -= n;
    }
    format!("parameter #{}", k + PARAMETER_COUNT)
}

fn relu(v: f32) -> f32 {
    v.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_count_matches_the_paper() {
        assert_eq!(PARAMETER_COUNT, 1856 + 4160 + 325);
        assert_eq!(PARAMETER_COUNT, 6341);
        assert_eq!(Mlp::zeros().parameter_count(), 6341);
        assert_eq!(Mlp::zeros().params().len(), 6341);
    }

    #[test]
    fn zero_weights_give_the_output_bias() {
        let mut net = Mlp::zeros();
        net.b3 = Output::from([1.0, -2.0, 3.0, 0.5, 0.0]);
        assert_eq!(net.forward(&[0.7; OBS_LEN]), [1.0, -2.0, 3.0, 0.5, 0.0]);
    }

    #[test]
    fn hand_set_network_and_relu() {
        // h1[0] = relu(2 * x0 + 1), h1[1] = relu(-x0) (clipped), h2[0] = h1[0] + h1[1],
        // q[2] = 3 * h2[0] - 1; every other unit zero.
        let mut net = Mlp::zeros();
        net.w1[(0, 0)] = 2.0;
        net.b1[0] = 1.0;
        net.w1[(1, 0)] = -1.0;
        net.w2[(0, 0)] = 1.0;
        net.w2[(0, 1)] = 1.0;
        net.w3[(2, 0)] = 3.0;
        net.b3[2] = -1.0;
        let mut obs = [0.0; OBS_LEN];
        obs[0] = 0.5;
        let q = net.forward(&obs);
        assert_eq!(q, [0.0, 0.0, 3.0 * 2.0 - 1.0, 0.0, 0.0]);
        obs[0] = -2.0; // h1[0] = relu(-3) = 0, h1[1] = 2
        assert_eq!(net.forward(&obs)[2], 3.0 * 2.0 - 1.0);
    }

    #[test]
    fn flat_params_round_trip_and_are_row_major() {
        let net = Mlp::new_seeded(42);
        let p = net.params();
        assert_eq!(p[1], net.w1[(0, 1)], "w1 row-major");
        assert_eq!(p[OBS_LEN], net.w1[(1, 0)]);
        assert_eq!(Mlp::from_params(&p).unwrap(), net);
        assert!(Mlp::from_params(&p[1..]).is_none());
        assert_eq!(describe_param(0), "w1[0,0]");
        assert_eq!(describe_param(29), "w1[1,1]");
        assert_eq!(describe_param(1792), "b1[0]");
        assert_eq!(describe_param(PARAMETER_COUNT - 1), "b3[4]");
    }

    /// Computed with the hand-written SplitMix64 this used before `sim::rng`: a seed's
    /// network must never change (`floe train --seed S` gives the same policy).
    #[test]
    fn seeded_init_is_pinned() {
        let m = Mlp::new_seeded(7);
        let w = [
            m.w1[(0, 0)],
            m.w1[(63, 27)],
            m.w2[(0, 0)],
            m.w3[(0, 0)],
            m.w3[(4, 63)],
        ];
        assert_eq!(
            w.map(f32::to_bits),
            [
                0xbdd0_e444,
                0xbd7d_92bf,
                0x3e6e_7775,
                0xbe76_7edd,
                0xbe5b_d630
            ]
        );
    }

    #[test]
    fn seeded_init_is_deterministic_and_bounded() {
        let a = Mlp::new_seeded(1);
        assert_eq!(a, Mlp::new_seeded(1));
        assert_ne!(a, Mlp::new_seeded(2));
        let bound = (6.0f32 / 28.0).sqrt();
        assert!(a.w1.iter().all(|v| v.abs() <= bound));
        assert!(a.w1.iter().any(|v| v.abs() > 0.5 * bound));
        assert!(a.b1.iter().all(|&v| v == 0.0));
        assert!(a.is_finite());
    }
}
