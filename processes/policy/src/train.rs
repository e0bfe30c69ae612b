//! Training support for the [`Mlp`]: a batched forward pass, the hand-written backward
//! pass, the DQN TD loss (Huber or MSE) and the Adam optimiser. Used by `floe train`;
//! the robot never calls it.
//!
//! Batches are columns: `X` is `28 x N` (one observation a column), `H1 = relu(W1 X + b1)`
//! and `H2 = relu(W2 H1 + b2)` are `64 x N`, `Q = W3 H2 + b3` is `5 x N`. Given `dQ`
//! (the loss's gradient with respect to `Q`), backpropagation is
//!
//! ```text
//! dW3 = dQ H2^T       db3 = dQ 1        dZ2 = (W3^T dQ) .* [H2 > 0]
//! dW2 = dZ2 H1^T      db2 = dZ2 1       dZ1 = (W2^T dZ2) .* [H1 > 0]
//! dW1 = dZ1 X^T       db1 = dZ1 1
//! ```
//!
//! Everything is statically sized (`N` is a const generic; the DQN uses 64, or two halves
//! of 32 on two threads) and lives in a preallocated [`Workspace`]: an update allocates
//! nothing. Gradients are stored in an [`Mlp`] of the same shapes. A test checks the
//! backward pass against central finite differences.
//!
//! ```
//! use floe_policy::mlp::Mlp;
//! use floe_policy::train::{Adam, Loss, Workspace, td_grad};
//! let mut net = Mlp::new_seeded(1);
//! let mut ws = Workspace::<4>::new();
//! let obs = [[0.5f32; 28], [0.1; 28], [0.9; 28], [0.3; 28]];
//! ws.load(|j| &obs[j]);
//! let mut grads = Mlp::zeros();
//! let mut adam = Adam::new(1e-3);
//! let before = ws.forward(&net)[(2, 0)];
//! for _ in 0..50 {
//!     ws.forward(&net);
//!     let targets = [5.0; 4];
//!     let actions = [2usize; 4];
//!     grads.zero();
//!     td_grad(&mut ws, &actions, &targets, Loss::Mse, 4);
//!     ws.backward(&net, &mut grads);
//!     adam.step(&mut net, &grads);
//! }
//! let after = ws.forward(&net)[(2, 0)];
//! assert!((after - 5.0).abs() < (before - 5.0).abs());
//! ```

use nalgebra::{DMatrixView, DMatrixViewMut, Dyn, SMatrix};
use sim::observation::OBS_LEN;
use sim::robot::N_ACTIONS;

use crate::mlp::{HIDDEN, Mlp};

/// The DQN minibatch size of the paper's Table 2.
pub const BATCH: usize = 64;

/// The six parameter tensors of a network as flat slices (nalgebra's column-major
/// storage; the order is the same for every network, which is all elementwise code needs).
pub fn slices(net: &Mlp) -> [&[f32]; 6] {
    [
        net.w1.as_slice(),
        net.b1.as_slice(),
        net.w2.as_slice(),
        net.b2.as_slice(),
        net.w3.as_slice(),
        net.b3.as_slice(),
    ]
}

/// [`slices`], mutable.
pub fn slices_mut(net: &mut Mlp) -> [&mut [f32]; 6] {
    [
        net.w1.as_mut_slice(),
        net.b1.as_mut_slice(),
        net.w2.as_mut_slice(),
        net.b2.as_mut_slice(),
        net.w3.as_mut_slice(),
        net.b3.as_mut_slice(),
    ]
}

impl Mlp {
    /// Sets every parameter to zero (to reuse an `Mlp` as a gradient buffer).
    pub fn zero(&mut self) {
        for s in slices_mut(self) {
            s.fill(0.0);
        }
    }

    /// `self += other`, elementwise.
    pub fn add_assign(&mut self, other: &Mlp) {
        for (a, b) in slices_mut(self).into_iter().zip(slices(other)) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += *y;
            }
        }
    }

    /// Copies every parameter of `other` (no allocation).
    pub fn copy_from(&mut self, other: &Mlp) {
        for (a, b) in slices_mut(self).into_iter().zip(slices(other)) {
            a.copy_from_slice(b);
        }
    }

    /// `self += rate (other - self)`, elementwise: one step of a moving average.
    pub fn lerp_towards(&mut self, other: &Mlp, rate: f32) {
        for (a, b) in slices_mut(self).into_iter().zip(slices(other)) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += rate * (*y - *x);
            }
        }
    }

    /// The Euclidean norm of all parameters (of a gradient, typically).
    pub fn norm(&self) -> f32 {
        slices(self)
            .iter()
            .flat_map(|s| s.iter())
            .map(|v| v * v)
            .sum::<f32>()
            .sqrt()
    }
}

/// Preallocated buffers for a batch of `N` observations.
#[derive(Debug, Clone)]
pub struct Workspace<const N: usize> {
    x: Box<SMatrix<f32, OBS_LEN, N>>,
    h1: Box<SMatrix<f32, HIDDEN, N>>,
    h2: Box<SMatrix<f32, HIDDEN, N>>,
    h2t: Box<SMatrix<f32, N, HIDDEN>>,
    q: Box<SMatrix<f32, N_ACTIONS, N>>,
    dq: Box<SMatrix<f32, N_ACTIONS, N>>,
    d2: Box<SMatrix<f32, HIDDEN, N>>,
    d1: Box<SMatrix<f32, HIDDEN, N>>,
}

impl<const N: usize> Default for Workspace<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Workspace<N> {
    pub fn new() -> Self {
        Self {
            x: Box::new(SMatrix::zeros()),
            h1: Box::new(SMatrix::zeros()),
            h2: Box::new(SMatrix::zeros()),
            h2t: Box::new(SMatrix::zeros()),
            q: Box::new(SMatrix::zeros()),
            dq: Box::new(SMatrix::zeros()),
            d2: Box::new(SMatrix::zeros()),
            d1: Box::new(SMatrix::zeros()),
        }
    }

    /// Loads observation `j` of the batch into column `j`.
    pub fn load<'a>(&mut self, obs: impl Fn(usize) -> &'a [f32; OBS_LEN]) {
        for j in 0..N {
            self.x.column_mut(j).copy_from_slice(obs(j));
        }
    }

    /// The batch's Q-values (`5 x N`) under `net`; keeps the activations for
    /// [`Workspace::backward`].
    pub fn forward(&mut self, net: &Mlp) -> &SMatrix<f32, N_ACTIONS, N> {
        gemm_nn(&mut self.h1, &net.w1, &self.x, 0.0);
        for mut c in self.h1.column_iter_mut() {
            c += &net.b1;
            c.apply(|v| *v = v.max(0.0));
        }
        gemm_nn(&mut self.h2, &net.w2, &self.h1, 0.0);
        for mut c in self.h2.column_iter_mut() {
            c += &net.b2;
            c.apply(|v| *v = v.max(0.0));
        }
        self.q.gemm(1.0, net.w3.as_ref(), self.h2.as_ref(), 0.0);
        for mut c in self.q.column_iter_mut() {
            c += &net.b3;
        }
        &self.q
    }

    /// The Q-values of the last forward pass.
    pub fn q(&self) -> &SMatrix<f32, N_ACTIONS, N> {
        &self.q
    }

    /// The loss gradient with respect to the Q-values, to fill before
    /// [`Workspace::backward`] (or use [`td_grad`]).
    pub fn dq_mut(&mut self) -> &mut SMatrix<f32, N_ACTIONS, N> {
        &mut self.dq
    }

    /// Accumulates (`+=`) the gradient of the loss whose `dQ` is in [`Workspace::dq_mut`]
    /// into `grads`, through the activations of the last [`Workspace::forward`] with the
    /// same `net`.
    pub fn backward(&mut self, net: &Mlp, grads: &mut Mlp) {
        self.h2.transpose_to(self.h2t.as_mut());
        // Output layer.
        grads.w3.gemm(1.0, self.dq.as_ref(), self.h2t.as_ref(), 1.0);
        for c in self.dq.column_iter() {
            grads.b3 += c;
        }
        // Second hidden layer.
        self.d2.gemm_tr(1.0, net.w3.as_ref(), self.dq.as_ref(), 0.0);
        self.d2.zip_apply(self.h2.as_ref(), |d, h| {
            if h <= 0.0 {
                *d = 0.0
            }
        });
        gemm_nt(&mut grads.w2, &self.d2, &self.h1, 1.0);
        for c in self.d2.column_iter() {
            grads.b2 += c;
        }
        // First hidden layer.
        gemm_tn(&mut self.d1, &net.w2, &self.d2, 0.0);
        self.d1.zip_apply(self.h1.as_ref(), |d, h| {
            if h <= 0.0 {
                *d = 0.0
            }
        });
        gemm_nt(&mut grads.w1, &self.d1, &self.x, 1.0);
        for c in self.d1.column_iter() {
            grads.b1 += c;
        }
    }
}

// The products of the layers 64 wide. nalgebra's statically sized `gemm` is a plain
// loop; its dynamically sized one hands matrices over 5 x 5 to `matrixmultiply`, which
// blocks for the caches and picks the CPU's widest SIMD (FMA where there is one) at run
// time: about twice as fast here. So the last bits of a trained network depend on the
// CPU's instruction set (one machine reproduces itself bit for bit). Smaller products
// stay static: nalgebra's dynamic fallback loop is not for strided (transposed) views.

/// Whether `matrixmultiply` takes a product of these sizes (nalgebra's threshold).
const fn blocked(rows: usize, inner: usize, cols: usize) -> bool {
    rows > 5 && inner > 5 && cols > 5
}

/// `c = a b + beta c`.
fn gemm_nn<const R: usize, const K: usize, const C: usize>(
    c: &mut SMatrix<f32, R, C>,
    a: &SMatrix<f32, R, K>,
    b: &SMatrix<f32, K, C>,
    beta: f32,
) {
    if blocked(R, K, C) {
        dynamic(c).gemm(1.0, &view(a), &view(b), beta);
    } else {
        c.gemm(1.0, a, b, beta);
    }
}

/// `c = a^T b + beta c`.
fn gemm_tn<const K: usize, const R: usize, const C: usize>(
    c: &mut SMatrix<f32, R, C>,
    a: &SMatrix<f32, K, R>,
    b: &SMatrix<f32, K, C>,
    beta: f32,
) {
    if blocked(R, K, C) {
        dynamic(c).gemm(1.0, &view_t(a), &view(b), beta);
    } else {
        c.gemm_tr(1.0, a, b, beta);
    }
}

/// `c = a b^T + beta c`.
fn gemm_nt<const R: usize, const K: usize, const C: usize>(
    c: &mut SMatrix<f32, R, C>,
    a: &SMatrix<f32, R, K>,
    b: &SMatrix<f32, C, K>,
    beta: f32,
) {
    if blocked(R, K, C) {
        dynamic(c).gemm(1.0, &view(a), &view_t(b), beta);
    } else {
        c.gemm(1.0, a, &b.transpose(), beta);
    }
}

fn dynamic<const R: usize, const C: usize>(m: &mut SMatrix<f32, R, C>) -> DMatrixViewMut<'_, f32> {
    DMatrixViewMut::from_slice(m.as_mut_slice(), R, C)
}

fn view<const R: usize, const C: usize>(m: &SMatrix<f32, R, C>) -> DMatrixView<'_, f32, Dyn, Dyn> {
    DMatrixView::from_slice_with_strides(m.as_slice(), R, C, 1, R)
}

/// `m` transposed without a copy: element `(i, j)` is `m[(j, i)]`.
fn view_t<const R: usize, const C: usize>(
    m: &SMatrix<f32, R, C>,
) -> DMatrixView<'_, f32, Dyn, Dyn> {
    DMatrixView::from_slice_with_strides(m.as_slice(), C, R, R, 1)
}

/// The TD loss on the chosen action's Q-value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loss {
    /// `(q - y)^2 / 2`, the paper's Eq. 13 (the 1/2 makes the gradient `q - y`).
    Mse,
    /// Huber with delta 1: quadratic within 1 of the target, linear beyond.
    Huber,
}

impl Loss {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Mse => "mse",
            Self::Huber => "huber",
        }
    }

    /// The loss of one TD error.
    pub fn value(self, td: f32) -> f32 {
        match self {
            Self::Mse => 0.5 * td * td,
            Self::Huber if td.abs() <= 1.0 => 0.5 * td * td,
            Self::Huber => td.abs() - 0.5,
        }
    }

    /// Its derivative.
    pub fn grad(self, td: f32) -> f32 {
        match self {
            Self::Mse => td,
            Self::Huber => td.clamp(-1.0, 1.0),
        }
    }
}

/// Fills `dQ` for the TD loss `sum_j loss(Q[a_j, j] - y_j) / batch_total` of the last
/// forward pass (every other action's gradient is zero: its target is its own value) and
/// returns this part's loss. `batch_total` is the whole minibatch's size, so that two
/// halves computed apart add up to the mean.
pub fn td_grad<const N: usize>(
    ws: &mut Workspace<N>,
    actions: &[usize; N],
    targets: &[f32; N],
    loss: Loss,
    batch_total: usize,
) -> f32 {
    let scale = 1.0 / batch_total.max(1) as f32;
    ws.dq.fill(0.0);
    let mut total = 0.0;
    for j in 0..N {
        let a = actions[j].min(N_ACTIONS - 1);
        let td = ws.q[(a, j)] - targets[j];
        total += loss.value(td) * scale;
        ws.dq[(a, j)] = loss.grad(td) * scale;
    }
    total
}

/// Adam (Kingma & Ba), bias-corrected; the moments have the network's shapes.
#[derive(Debug, Clone)]
pub struct Adam {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    m: Mlp,
    v: Mlp,
    t: u64,
}

impl Adam {
    /// Adam with the usual betas (0.9, 0.999) and epsilon 1e-8.
    pub fn new(lr: f32) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            m: Mlp::zeros(),
            v: Mlp::zeros(),
            t: 0,
        }
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One step: `net -= lr * m_hat / (sqrt(v_hat) + eps)`. Allocates nothing.
    pub fn step(&mut self, net: &mut Mlp, grads: &Mlp) {
        let step = self.next_step();
        for (((p, g), m), v) in slices_mut(net)
            .into_iter()
            .zip(slices(grads))
            .zip(slices_mut(&mut self.m))
            .zip(slices_mut(&mut self.v))
        {
            let g = &g[..p.len()];
            step.apply(p, m, v, |k| g[k]);
        }
    }

    /// Counts a step and returns its constants, for a caller that applies the step to the
    /// parameters in parts ([`AdamStep::apply`] on each, e.g. on several threads, with
    /// [`Adam::moments_mut`]); [`Adam::step`] is this on every slice of [`slices`].
    pub fn next_step(&mut self) -> AdamStep {
        self.t += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.t.min(i32::MAX as u64) as i32);
        let c2 = 1.0 - b2.powi(self.t.min(i32::MAX as u64) as i32);
        AdamStep {
            b1,
            b2,
            step: self.lr * c2.sqrt() / c1,
            eps: self.eps * c2.sqrt(),
        }
    }

    /// The first and second moments, shaped like the network.
    pub fn moments_mut(&mut self) -> (&mut Mlp, &mut Mlp) {
        (&mut self.m, &mut self.v)
    }
}

/// The constants of one Adam step, bias corrections folded in ([`Adam::next_step`]).
///
/// Every parameter's update depends only on its own gradient and moments, so applying a
/// step slice by slice, in any order or on any thread, gives the same network bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamStep {
    b1: f32,
    b2: f32,
    step: f32,
    eps: f32,
}

impl AdamStep {
    /// The step on the parameters `p` with their moments `m` and `v` (all as long as `p`)
    /// and the gradient `grad(k)` of parameter `k`: a sum of partial gradients can be formed
    /// on the fly.
    #[inline]
    pub fn apply(&self, p: &mut [f32], m: &mut [f32], v: &mut [f32], grad: impl Fn(usize) -> f32) {
        let n = p.len();
        let (m, v) = (&mut m[..n], &mut v[..n]);
        let AdamStep { b1, b2, step, eps } = *self;
        for k in 0..n {
            let gk = grad(k);
            m[k] = b1 * m[k] + (1.0 - b1) * gk;
            v[k] = b2 * v[k] + (1.0 - b2) * gk * gk;
            p[k] -= step * m[k] / (v[k].sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::PARAMETER_COUNT;
    use sim::rng::{SeedableRng, SplitMix64, symmetric};

    fn random_obs(rng: &mut SplitMix64) -> [f32; OBS_LEN] {
        std::array::from_fn(|_| 0.5 + symmetric(rng, 0.5))
    }

    #[test]
    fn batched_forward_equals_the_single_forward() {
        let net = Mlp::new_seeded(5);
        let mut rng = SplitMix64::seed_from_u64(9);
        let obs: Vec<[f32; OBS_LEN]> = (0..8).map(|_| random_obs(&mut rng)).collect();
        let mut ws = Workspace::<8>::new();
        ws.load(|j| &obs[j]);
        let q = *ws.forward(&net);
        for (j, o) in obs.iter().enumerate() {
            let single = net.forward(o);
            for a in 0..N_ACTIONS {
                assert!((q[(a, j)] - single[a]).abs() < 1e-4, "{j} {a}");
            }
        }
    }

    /// The loss of a batch under `net`, in f64 for the finite differences.
    fn loss_of(
        net: &Mlp,
        obs: &[[f32; OBS_LEN]],
        actions: &[usize; 6],
        targets: &[f32; 6],
        loss: Loss,
    ) -> f64 {
        obs.iter()
            .enumerate()
            .map(|(j, o)| {
                let td = net.forward(o)[actions[j]] - targets[j];
                loss.value(td) as f64 / 6.0
            })
            .sum()
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = SplitMix64::seed_from_u64(3);
        let mut net = Mlp::new_seeded(21);
        // Non-zero biases so their gradients are exercised through active units.
        for s in [net.b1.as_mut_slice(), net.b2.as_mut_slice()] {
            for v in s {
                *v = symmetric(&mut rng, 0.1);
            }
        }
        let obs: Vec<[f32; OBS_LEN]> = (0..6).map(|_| random_obs(&mut rng)).collect();
        let actions = [0usize, 1, 2, 3, 4, 2];
        for loss in [Loss::Mse, Loss::Huber] {
            // Targets chosen so Huber sees both its quadratic and its linear part.
            let q0: Vec<[f32; 5]> = obs.iter().map(|o| net.forward(o)).collect();
            let offsets = [0.3f32, -0.4, 2.5, -3.0, 0.1, 1.7];
            let targets: [f32; 6] = std::array::from_fn(|j| q0[j][actions[j]] + offsets[j]);
            let mut ws = Workspace::<6>::new();
            ws.load(|j| &obs[j]);
            ws.forward(&net);
            let mut grads = Mlp::zeros();
            td_grad(&mut ws, &actions, &targets, loss, 6);
            ws.backward(&net, &mut grads);
            let analytic = grads.params();
            let base = net.params();
            let mut checked = 0;
            let mut worst = 0.0f64;
            for k in (0..PARAMETER_COUNT)
                .step_by(37)
                .chain(PARAMETER_COUNT - 5..PARAMETER_COUNT)
            {
                let eps = 1e-3f32;
                let mut p = base.clone();
                p[k] = base[k] + eps;
                let up = loss_of(
                    &Mlp::from_params(&p).unwrap(),
                    &obs,
                    &actions,
                    &targets,
                    loss,
                );
                p[k] = base[k] - eps;
                let down = loss_of(
                    &Mlp::from_params(&p).unwrap(),
                    &obs,
                    &actions,
                    &targets,
                    loss,
                );
                let numeric = (up - down) / (2.0 * eps as f64);
                let a = analytic[k] as f64;
                let err = (a - numeric).abs() / (a.abs().max(numeric.abs()).max(1e-2));
                worst = worst.max(err);
                assert!(
                    err < 2e-2,
                    "{:?} {}: analytic {a} vs numeric {numeric}",
                    loss,
                    crate::mlp::describe_param(k)
                );
                checked += 1;
            }
            assert!(checked > 170, "{checked}");
            assert!(grads.norm() > 0.0);
            assert!(worst < 2e-2);
        }
    }

    #[test]
    fn two_halves_add_up_to_the_whole_batch() {
        let net = Mlp::new_seeded(8);
        let mut rng = SplitMix64::seed_from_u64(1);
        let obs: Vec<[f32; OBS_LEN]> = (0..8).map(|_| random_obs(&mut rng)).collect();
        let actions: [usize; 8] = std::array::from_fn(|j| j % 5);
        let targets: [f32; 8] = std::array::from_fn(|j| j as f32 - 3.0);
        let mut whole = Workspace::<8>::new();
        whole.load(|j| &obs[j]);
        whole.forward(&net);
        let mut g = Mlp::zeros();
        td_grad(&mut whole, &actions, &targets, Loss::Huber, 8);
        whole.backward(&net, &mut g);
        let mut g2 = Mlp::zeros();
        for h in 0..2 {
            let mut ws = Workspace::<4>::new();
            ws.load(|j| &obs[4 * h + j]);
            ws.forward(&net);
            let a: [usize; 4] = std::array::from_fn(|j| actions[4 * h + j]);
            let t: [f32; 4] = std::array::from_fn(|j| targets[4 * h + j]);
            td_grad(&mut ws, &a, &t, Loss::Huber, 8);
            ws.backward(&net, &mut g2);
        }
        for (a, b) in g.params().iter().zip(g2.params()) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn adam_fits_a_regression() {
        // Fit Q[a] = a-dependent linear function of the input: the loss must fall a lot.
        let mut net = Mlp::new_seeded(2);
        let mut adam = Adam::new(1e-3);
        let mut rng = SplitMix64::seed_from_u64(4);
        let mut ws = Workspace::<32>::new();
        let mut grads = Mlp::zeros();
        let mut first = None;
        let mut last = 0.0;
        for _ in 0..400 {
            let obs: Vec<[f32; OBS_LEN]> = (0..32).map(|_| random_obs(&mut rng)).collect();
            let actions: [usize; 32] = std::array::from_fn(|j| j % 5);
            let targets: [f32; 32] =
                std::array::from_fn(|j| 3.0 * obs[j][0] - 2.0 * obs[j][5] + actions[j] as f32);
            ws.load(|j| &obs[j]);
            ws.forward(&net);
            grads.zero();
            last = td_grad(&mut ws, &actions, &targets, Loss::Mse, 32);
            first.get_or_insert(last);
            ws.backward(&net, &mut grads);
            adam.step(&mut net, &grads);
        }
        assert!(last < 0.05 * first.unwrap(), "{first:?} -> {last}");
        assert_eq!(adam.steps(), 400);
        assert!(net.is_finite());
    }

    #[test]
    fn a_step_applied_in_parts_with_summed_gradients_equals_the_whole_step() {
        let (g0, g1) = (Mlp::new_seeded(7), Mlp::new_seeded(8));
        let mut sum = g0.clone();
        sum.add_assign(&g1);
        let (mut whole, mut parts) = (Mlp::new_seeded(3), Mlp::new_seeded(3));
        let (mut a, mut b) = (Adam::new(1e-2), Adam::new(1e-2));
        for _ in 0..3 {
            a.step(&mut whole, &sum);
            let step = b.next_step();
            let (m, v) = b.moments_mut();
            // the slices in reverse order, each with the gradients summed on the fly
            let layers = slices_mut(&mut parts)
                .into_iter()
                .zip(slices_mut(m))
                .zip(slices_mut(v))
                .zip(slices(&g0).into_iter().zip(slices(&g1)));
            for (((p, m), v), (x, y)) in layers.rev() {
                step.apply(p, m, v, |k| x[k] + y[k]);
            }
        }
        assert_eq!(whole, parts);
        assert_ne!(whole, Mlp::new_seeded(3));
        assert_eq!(b.steps(), 3);
    }

    #[test]
    fn huber_is_mse_near_zero_and_linear_far() {
        assert_eq!(Loss::Huber.value(0.5), Loss::Mse.value(0.5));
        assert_eq!(Loss::Huber.value(3.0), 2.5);
        assert_eq!(Loss::Huber.grad(-7.0), -1.0);
        assert_eq!(Loss::Mse.grad(-7.0), -7.0);
    }
}
