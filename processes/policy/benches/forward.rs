//! One DQN forward pass and one full `decide` per policy.
//!
//! `cargo bench -p floe-policy --bench forward`

use floe_policy::dwa::DwaParams;
use floe_policy::mlp::Mlp;
use floe_policy::qtable::QTable;
use floe_policy::shield::ShieldParams;
use floe_policy::{Policy, decide};
use sim::geometry::{Pose2, Vec2};
use sim::lidar::LidarParams;
use sim::observation::observation;

fn main() {
    divan::main();
}

fn obs() -> [f32; 28] {
    observation(
        &[3.0; 24],
        Pose2::new(1.0, 1.0, 0.2),
        Vec2::new(11.0, 11.0),
        &LidarParams::default(),
    )
}

#[divan::bench]
fn mlp_forward(b: divan::Bencher) {
    let net = Mlp::new_seeded(1);
    let obs = obs();
    b.bench(|| net.forward(divan::black_box(&obs)));
}

#[divan::bench(args = ["dqn", "ql", "dwa"])]
fn decide_tick(b: divan::Bencher, which: &str) {
    let policy = match which {
        "dqn" => Policy::Dqn(Mlp::new_seeded(1)),
        "ql" => Policy::QTable(QTable::new(0.0)),
        _ => Policy::Dwa(DwaParams::default()),
    };
    let obs = obs();
    let prio = [0.1, 0.2, 0.7, 0.0, 0.0];
    let sup = [0.3; 5];
    b.bench(|| {
        decide(
            &policy,
            divan::black_box(&obs),
            Pose2::new(1.0, 1.0, 0.2),
            Vec2::new(11.0, 11.0),
            (&prio, &sup),
            Some(ShieldParams::default()),
        )
    });
}
