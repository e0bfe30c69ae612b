//! # floe-policy: from an observation to one of the five actions
//!
//! The decision logic of the `floe-policy` process as a library the process, the trainer
//! and the evaluator share:
//!
//! - [`mlp`]: the paper's Q-network 28 -> 64 -> 64 -> 5 (ReLU), statically sized.
//! - [`qtable`]: tabular Q-learning's table and its discretisation of the same observation.
//! - [`dwa`]: the classical baseline (`--policy dwa`), scoring the sampled trajectories.
//! - [`shield`]: the safety shield that masks actions whose swept cells are occupied.
//! - [`file`](mod@file): the policy file format (`FLOEPOL1`) the trainer writes.
//! - [`node`]: [`PolicyNode`], the `floe-policy` process's logic one sample at a time.
//!
//! Every [`Policy`] yields a score per action shaped like Q-values (higher is better);
//! [`decide`] applies the shield and picks one. A call to [`decide`] allocates nothing,
//! never picks an action by a NaN score, and always returns a finite `(v, omega)` from
//! [`sim::robot::action_twist`].
//!
//! ```
//! use floe_policy::{decide, Policy, dwa::DwaParams, mlp::Mlp, shield::ShieldParams};
//! use sim::geometry::{Pose2, Vec2};
//! use sim::lidar::LidarParams;
//! use sim::observation::observation;
//!
//! let pose = Pose2::new(1.0, 1.0, 0.0);
//! let goal = Vec2::new(6.0, 1.0);
//! let obs = observation(&[5.0; 24], pose, goal, &LidarParams::default());
//! let priority = [0.0, 0.0, 0.9, 0.0, 0.0]; // straight ahead is blocked
//! let support = [0.0; 5];
//!
//! let dwa = Policy::Dwa(DwaParams::default());
//! let d = decide(&dwa, &obs, pose, goal, (&priority, &support), Some(ShieldParams::default()));
//! assert_ne!(d.index, 2);
//! assert_eq!(d.shield_mask, 1 << 2);
//! assert_eq!((d.v, d.omega), sim::robot::action_twist(d.index));
//!
//! let dqn = Policy::Dqn(Mlp::new_seeded(1)); // or from a file: floe_policy::file::PolicyFile::load
//! let d = decide(&dqn, &obs, pose, goal, (&priority, &support), None);
//! assert!(d.index < 5 && d.q_values.iter().all(|q| q.is_finite()));
//! ```

pub mod dwa;
pub mod file;
pub mod mlp;
pub mod node;
pub mod qtable;
pub mod shield;
pub mod train;

pub use node::PolicyNode;

use shared_types::{Action, Header};
use sim::geometry::{Pose2, Vec2};
use sim::observation::OBS_LEN;
use sim::robot::{N_ACTIONS, action_twist};

use crate::dwa::DwaParams;
use crate::file::LoadedPolicy;
use crate::mlp::Mlp;
use crate::qtable::QTable;
use crate::shield::ShieldParams;

const _: () = assert!(shared_types::policy::ACTIONS == N_ACTIONS);

/// A decision maker.
#[derive(Debug, Clone, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "built once per process; the network's big matrices are already boxed"
)]
pub enum Policy {
    /// Deep Q-learning: the network's Q-values of the observation.
    Dqn(Mlp),
    /// Tabular Q-learning: the table's row of the observation's discrete state.
    QTable(QTable),
    /// The classical baseline: DWA scores of the trajectories placed at the pose.
    Dwa(DwaParams),
}

impl From<LoadedPolicy> for Policy {
    fn from(p: LoadedPolicy) -> Self {
        match p {
            LoadedPolicy::Dqn(net) => Self::Dqn(net),
            LoadedPolicy::QTable(t) => Self::QTable(t),
        }
    }
}

impl Policy {
    /// Short name: `"dqn"`, `"ql"` or `"dwa"`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Dqn(_) => "dqn",
            Self::QTable(_) => "ql",
            Self::Dwa(_) => "dwa",
        }
    }

    /// The score of each action (higher is better). The learned policies read only `obs`;
    /// DWA reads only the pose, the goal and the occupancy `(priority, support)`.
    pub fn scores(
        &self,
        obs: &[f32; OBS_LEN],
        pose: Pose2,
        goal: Vec2,
        occupancy: (&[f32; N_ACTIONS], &[f32; N_ACTIONS]),
    ) -> [f32; N_ACTIONS] {
        match self {
            Self::Dqn(net) => net.forward(obs),
            Self::QTable(t) => t.q_obs(obs),
            Self::Dwa(p) => p.scores_with_clearance(obs, pose, goal, occupancy.0, occupancy.1),
        }
    }
}

/// What the policy decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The chosen action, `< N_ACTIONS`.
    pub index: usize,
    /// Forward velocity of the action, m/s (finite).
    pub v: f32,
    /// Angular velocity of the action, rad/s, counter-clockwise positive (finite).
    pub omega: f32,
    /// The policy's scores, as computed (may hold NaN if the policy produced it).
    pub q_values: [f32; N_ACTIONS],
    /// Bit `a` set: the shield masked action `a`.
    pub shield_mask: u32,
}

impl Decision {
    /// The `Action` sample to publish.
    pub fn to_action(&self, header: Header) -> Action {
        Action {
            header,
            index: self.index as u32,
            shield_mask: self.shield_mask,
            v: self.v,
            omega: self.omega,
            q_values: self.q_values,
            ..Action::default()
        }
    }
}

/// One tick's decision: the policy's scores, the shield's mask, the argmax (NaN scores
/// count as `-inf`; see [`shield::choose`] for the fallbacks). Allocates nothing.
pub fn decide(
    policy: &Policy,
    obs: &[f32; OBS_LEN],
    pose: Pose2,
    goal: Vec2,
    occupancy: (&[f32; N_ACTIONS], &[f32; N_ACTIONS]),
    shield: Option<ShieldParams>,
) -> Decision {
    let q_values = policy.scores(obs, pose, goal, occupancy);
    let (index, shield_mask) = shield::choose(&q_values, occupancy.0, shield);
    let (v, omega) = action_twist(index);
    Decision {
        index,
        v,
        omega,
        q_values,
        shield_mask,
    }
}

/// One tick of the policy process: the 24 policy beams of a raw 360-beam scan, the pose
/// estimate and the goal make the observation (`sim::observation`, the trainer's code),
/// then [`decide`]. The in-process stack calls exactly this, so both decide alike.
pub fn decide_from_scan(
    policy: &Policy,
    scan: &[f32; sim::lidar::SCAN_BEAMS],
    pose: Pose2,
    goal: Vec2,
    lidar: &sim::lidar::LidarParams,
    occupancy: (&[f32; N_ACTIONS], &[f32; N_ACTIONS]),
    shield: Option<ShieldParams>,
) -> Decision {
    let beams = sim::observation::policy_beams(scan);
    let obs = sim::observation::observation(&beams, pose, goal, lidar);
    decide(policy, &obs, pose, goal, occupancy, shield)
}

/// The shipped DQN (`policies/dqn.floepol`, trained by `floe train --algo dqn`), embedded
/// so that `floe-policy` needs no file.
pub const SHIPPED_DQN: &[u8] = include_bytes!("../../../policies/dqn.floepol");

/// The shipped Q table (`policies/ql.floepol`, trained by `floe train --algo ql`).
pub const SHIPPED_QL: &[u8] = include_bytes!("../../../policies/ql.floepol");

/// The names [`load_policy`] resolves without a file: the shipped DQN, the shipped Q
/// table, and the classical baseline.
pub const BUILTIN_POLICIES: [&str; 3] = ["dqn", "ql", "dwa"];

/// The embedded policy file of a built-in learned policy (`"dqn"` or `"ql"`).
pub fn shipped_file(name: &str) -> Option<Result<file::PolicyFile, file::PolicyFileError>> {
    let (bytes, label) = match name {
        "dqn" => (SHIPPED_DQN, "(built-in dqn) policies/dqn.floepol"),
        "ql" => (SHIPPED_QL, "(built-in ql) policies/ql.floepol"),
        _ => return None,
    };
    Some(file::PolicyFile::from_bytes(bytes, label))
}

/// A policy by name (`dqn`, `ql`: the shipped ones, embedded; `dwa`: the classical
/// baseline) or from a policy file.
pub fn load_policy(name_or_path: &str) -> Result<Policy, file::PolicyFileError> {
    if let Some(f) = shipped_file(name_or_path) {
        return Ok(Policy::from(f?.policy));
    }
    match name_or_path {
        "dwa" => Ok(Policy::Dwa(DwaParams::default())),
        path => Ok(Policy::from(
            file::PolicyFile::load(std::path::Path::new(path))?.policy,
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_scores_never_choose_and_twist_is_finite() {
        let mut net = Mlp::zeros();
        net.b3 = [f32::NAN, 1.0, f32::NAN, 0.5, f32::NAN].into();
        let p = Policy::Dqn(net);
        let obs = [0.5; OBS_LEN];
        let d = decide(
            &p,
            &obs,
            Pose2::default(),
            Vec2::new(1.0, 0.0),
            (&[0.0; 5], &[0.0; 5]),
            None,
        );
        assert_eq!(d.index, 1);
        assert!(d.v.is_finite() && d.omega.is_finite());

        // garbage everywhere
        let nan_obs = [f32::NAN; OBS_LEN];
        let nan_pose = Pose2::new(f32::NAN, f32::INFINITY, f32::NAN);
        let nan_goal = Vec2::new(f32::NAN, f32::NAN);
        let nan_occ = [f32::NAN; 5];
        for p in [
            Policy::Dqn(Mlp::new_seeded(3)),
            Policy::QTable(QTable::new(f32::NAN)),
            Policy::Dwa(DwaParams::default()),
        ] {
            for shield in [None, Some(ShieldParams::default())] {
                let d = decide(
                    &p,
                    &nan_obs,
                    nan_pose,
                    nan_goal,
                    (&nan_occ, &nan_occ),
                    shield,
                );
                assert!(d.index < N_ACTIONS, "{}", p.name());
                assert!(d.v.is_finite() && d.omega.is_finite());
                assert_eq!((d.v, d.omega), action_twist(d.index));
            }
        }
    }

    #[test]
    fn shipped_policies_load_by_name() {
        assert_eq!(load_policy("dqn").unwrap().name(), "dqn");
        assert_eq!(load_policy("ql").unwrap().name(), "ql");
        assert_eq!(load_policy("dwa").unwrap().name(), "dwa");
        let f = shipped_file("dqn").unwrap().unwrap();
        assert_eq!(f.header.algorithm, file::Algorithm::Dqn);
        assert!(f.header.training.episodes > 0);
        assert!(shipped_file("nope").is_none());
        let e = load_policy("/nonexistent/x.floepol")
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/x.floepol") && !e.contains('\n'));
    }

    #[test]
    fn policies_dispatch() {
        let obs = [1.0; OBS_LEN];
        let mut t = QTable::new(0.0);
        *t.q_mut(qtable::state_index(&obs)).unwrap() = [0.0, 0.0, 0.0, 0.0, 9.0];
        let occ = [0.0; 5];
        let d = decide(
            &Policy::QTable(t),
            &obs,
            Pose2::default(),
            Vec2::new(5.0, 0.0),
            (&occ, &occ),
            None,
        );
        assert_eq!((d.index, d.omega), (4, 1.5));
        let d = decide(
            &Policy::Dwa(DwaParams::default()),
            &obs,
            Pose2::default(),
            Vec2::new(5.0, 0.0),
            (&occ, &occ),
            Some(ShieldParams::default()),
        );
        assert_eq!((d.index, d.shield_mask), (2, 0));
        let a = d.to_action(Header::at(5));
        assert_eq!(
            (a.index, a.v, a.omega, a.header.stamp_ns),
            (2, 0.15, 0.0, 5)
        );
        assert_eq!(a.q_values, d.q_values);
        assert_eq!(Policy::from(LoadedPolicy::Dqn(Mlp::zeros())).name(), "dqn");
    }

    #[test]
    fn shield_overrides_the_network() {
        let mut net = Mlp::zeros();
        net.b3 = [0.0, 0.0, 5.0, 1.0, 0.0].into();
        let obs = [0.5; OBS_LEN];
        let prio = [0.0, 0.0, 1.0, 0.0, 0.0];
        let sup = [0.0; 5];
        let p = Policy::Dqn(net);
        let off = decide(
            &p,
            &obs,
            Pose2::default(),
            Vec2::new(1.0, 0.0),
            (&prio, &sup),
            None,
        );
        assert_eq!((off.index, off.shield_mask), (2, 0));
        let on = decide(
            &p,
            &obs,
            Pose2::default(),
            Vec2::new(1.0, 0.0),
            (&prio, &sup),
            Some(ShieldParams::default()),
        );
        assert_eq!((on.index, on.shield_mask), (3, 0b100));
        assert_eq!(
            on.q_values, off.q_values,
            "the scores are published unmasked"
        );
    }
}
