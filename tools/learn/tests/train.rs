//! Tiny training runs: deterministic, improving, and their files are checked on load.

use std::sync::atomic::AtomicBool;

use floe_learn::dqn::{Dqn, DqnConfig, TrainShield};
use floe_learn::episodes::{Mix, StartParams};
use floe_learn::ql::{Ql, QlConfig};
use floe_learn::run::{Validation, save_policy};
use floe_learn::trainer::{self, Algorithm, LoopConfig, Trained};
use floe_policy::Policy;
use floe_policy::file::{LoadedPolicy, PolicyFile, TrainingInfo};
use serde_json::Map;
use sim::env::Env;
use sim::episode::Outcome;

/// An open 5 m x 3 m room, the goal 3 m straight ahead: easy to learn, hard to stumble on.
const ROOM: &str = r#"
name = "tiny-room"
[world]
size = [5.0, 3.0]
[start]
position = [0.8, 1.5]
yaw_deg = 0.0
[goal]
position = [3.3, 1.5]
tolerance = 0.35
[episode]
max_sim_seconds = 30.0
"#;

/// The room's file, written once per test process (tests run in parallel: rewriting it for
/// each would let one test read it while another truncates it).
fn room_file() -> std::path::PathBuf {
    static FILE: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    FILE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("floe-learn-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("tiny-room.toml");
        std::fs::write(&p, ROOM).unwrap();
        p
    })
    .clone()
}

fn mix() -> Mix {
    let start = StartParams {
        on_path: 0.0,
        jitter_m: 0.1,
        jitter_yaw: 1.2,
    };
    Mix::parse(&[room_file().display().to_string()], 1, start).unwrap()
}

/// Greedy return and outcome of `policy` in the room with heading `yaw` (rad).
fn greedy(policy: &Policy, yaw: f32) -> (f32, Outcome) {
    let mut s = sim::scenario::Scenario::load(&room_file().display().to_string()).unwrap();
    s.start.theta = yaw;
    let mut env = Env::new(s);
    let mut obs = env.reset(7);
    let mut ret = 0.0;
    loop {
        let q = policy.scores(
            &obs,
            sim::geometry::Pose2::default(),
            sim::geometry::Vec2::ZERO,
            (&[0.0; 5], &[0.0; 5]),
        );
        let a = (0..5).max_by(|&a, &b| q[a].total_cmp(&q[b])).unwrap();
        let st = env.step(a);
        ret += st.reward;
        obs = st.obs;
        if st.done {
            return (ret, st.outcome);
        }
    }
}

/// Trains `algorithm` quietly on [`mix`], without validation, checkpoints or Ctrl-C.
fn train_quietly<A: Algorithm>(algorithm: &mut A, schedule: &LoopConfig) -> Trained<A::Policy> {
    let none = Validation::new(Vec::new(), 0, 0);
    let stop = AtomicBool::new(false);
    trainer::train(
        algorithm,
        schedule,
        &mut mix(),
        &none,
        &stop,
        true,
        &mut |_, _, _| {},
    )
}

fn train_dqn(cfg: &DqnConfig) -> Trained<floe_policy::mlp::Mlp> {
    train_quietly(&mut Dqn::new(cfg), &cfg.schedule)
}

fn train_ql(cfg: &QlConfig) -> Trained<floe_policy::qtable::QTable> {
    train_quietly(&mut Ql::new(cfg), &cfg.schedule)
}

fn tiny_cfg(threads: usize) -> DqnConfig {
    DqnConfig {
        schedule: LoopConfig {
            episodes: 30,
            seed: 3,
            eps_decay: 0.9,
            validate_every: 0,
            validate_from: 0,
            ..DqnConfig::default().schedule
        },
        target_update: 200,
        learning_rate: 1e-3,
        replay_capacity: 20_000,
        threads,
        // The paper's learner: two environments, one-step targets, a constant rate.
        envs: 2,
        n_step: 1,
        lr_final: 1.0,
        ..DqnConfig::default()
    }
}

#[test]
fn tiny_dqn_run_is_deterministic_and_improves() {
    let untrained = Policy::Dqn(floe_policy::mlp::Mlp::new_seeded(floe_learn::mix(3, 0x0E7)));
    let t0 = std::time::Instant::now();
    let a = train_dqn(&tiny_cfg(2));
    eprintln!(
        "tiny run: {} env steps, {} updates, {:?}",
        a.stats.env_steps,
        a.updates,
        t0.elapsed()
    );
    let mut short = tiny_cfg(1);
    short.schedule.episodes = 4;
    let b1 = train_dqn(&short);
    let b2 = train_dqn(&DqnConfig {
        threads: 2,
        ..short
    });
    assert_eq!(
        b1.chosen.params(),
        b2.chosen.params(),
        "same seed, same network, whatever the threads"
    );
    assert_eq!(b1.stats.env_steps, b2.stats.env_steps);
    assert!(b1.updates > 10);
    assert_eq!(a.stats.episodes(), 30);
    assert!(a.updates > 0 && a.chosen.is_finite());
    let trained = Policy::Dqn(a.chosen.clone());
    let yaws = [0.0f32, 0.5, -0.5, 1.0];
    let before: f32 = yaws.iter().map(|&y| greedy(&untrained, y).0).sum();
    let after: f32 = yaws.iter().map(|&y| greedy(&trained, y).0).sum();
    let goals = yaws
        .iter()
        .filter(|&&y| greedy(&trained, y).1 == Outcome::Goal)
        .count();
    eprintln!("greedy return {before} -> {after}, {goals} goals");
    assert!(after > before + 100.0, "greedy return {before} -> {after}");
    assert!(goals >= 2, "{goals} of 4 headings reach the goal");
}

/// Several environments, n-step returns, the falling learning rate and the weight
/// average: still one result whatever the thread count.
#[test]
fn the_full_learner_is_the_same_on_one_thread_and_two() {
    let mut cfg = tiny_cfg(1);
    cfg.schedule.episodes = 8;
    cfg.envs = 6;
    cfg.n_step = 3;
    cfg.lr_final = 0.2;
    cfg.average = 0.01;
    let one = train_dqn(&cfg);
    let two = train_dqn(&DqnConfig { threads: 2, ..cfg });
    assert_eq!(one.chosen.params(), two.chosen.params());
    assert_eq!(one.last.params(), two.last.params());
    assert_eq!(one.stats.env_steps, two.stats.env_steps);
    // Six environments step per round and a round makes at most one update.
    assert!(one.updates > 0 && one.updates < one.stats.env_steps);
}

/// The trainer's shield (every choice, with the penalty's extra transitions): it replaces
/// choices in the room, and the result does not depend on the thread count.
#[test]
fn the_trainers_shield_replaces_choices_the_same_on_one_thread_and_two() {
    let mut cfg = tiny_cfg(1);
    cfg.schedule.episodes = 8;
    cfg.envs = 4;
    cfg.shield = TrainShield::All;
    cfg.shield_penalty = 200.0;
    let run = |cfg: &DqnConfig| {
        let mut dqn = Dqn::new(cfg);
        let trained = train_quietly(&mut dqn, &cfg.schedule);
        (trained, dqn.shield_replacements())
    };
    let (one, replaced) = run(&cfg);
    let (two, replaced_two) = run(&DqnConfig {
        threads: 2,
        ..cfg.clone()
    });
    assert!(replaced > 0, "the shield never replaced a choice");
    assert_eq!(replaced, replaced_two);
    assert_eq!(one.last.params(), two.last.params());
    assert_eq!(one.stats.env_steps, two.stats.env_steps);
    // Off, nothing is replaced and the run is another one.
    let (off, none) = run(&DqnConfig {
        shield: TrainShield::Off,
        ..cfg
    });
    assert_eq!(none, 0);
    assert_ne!(off.last.params(), one.last.params());
}

#[test]
fn tiny_ql_run_is_deterministic_and_improves() {
    let mut cfg = QlConfig::default();
    cfg.schedule = LoopConfig {
        episodes: 300,
        eps_decay: 0.98,
        validate_every: 0,
        validate_from: 0,
        ..cfg.schedule
    };
    let a = train_ql(&cfg);
    let b = train_ql(&cfg);
    assert_eq!(a.chosen, b.chosen);
    let first: f32 = a.stats.rows[..50]
        .iter()
        .map(|r| r.episode_return)
        .sum::<f32>()
        / 50.0;
    let last: f32 = a.stats.rows[250..]
        .iter()
        .map(|r| r.episode_return)
        .sum::<f32>()
        / 50.0;
    assert!(last > first + 50.0, "mean return {first} -> {last}");
}

#[test]
fn saved_policies_carry_their_header_and_a_mismatch_is_refused() {
    let dir = std::env::temp_dir().join(format!("floe-learn-hdr-{}", std::process::id()));
    let out = dir.join("p.floepol");
    let info = TrainingInfo {
        seed: 9,
        episodes: 5,
        env_steps: 100,
        scenarios: vec!["tiny".into()],
    };
    let hyper = DqnConfig::default().hyperparameters();
    save_policy(
        &out,
        LoadedPolicy::Dqn(floe_policy::mlp::Mlp::new_seeded(1)),
        hyper,
        info,
        Map::new(),
    )
    .unwrap();
    let f = PolicyFile::load(&out).unwrap();
    assert_eq!(f.header.obs_layout, "floe-obs-v1");
    assert_eq!(f.header.training.seed, 9);
    assert_eq!(f.header.hyperparameters["gamma"], 0.99f32 as f64);
    assert_eq!(f.header.hyperparameters["batch"], 64);
    // The same file claiming another observation layout is refused, with one line.
    let bytes = std::fs::read(&out).unwrap();
    let needle = b"floe-obs-v1";
    let at = bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap()
        + needle.len()
        - 1;
    let mut bad = bytes.clone();
    bad[at] = b'9';
    let e = PolicyFile::from_bytes(&bad, "p.floepol")
        .unwrap_err()
        .to_string();
    assert!(e.contains("floe-obs-v9") || e.contains("corrupt"), "{e}");
    assert!(!e.contains('\n'));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_shipped_policies_have_their_headers() {
    for (name, algo) in [
        ("dqn", floe_policy::file::Algorithm::Dqn),
        ("ql", floe_policy::file::Algorithm::Ql),
    ] {
        let f = floe_policy::shipped_file(name).unwrap().unwrap();
        assert_eq!(f.header.algorithm, algo);
        assert_eq!(f.header.obs_layout, "floe-obs-v1");
        assert!(f.header.training.episodes > 0 && f.header.training.env_steps > 0);
        assert!(!f.header.hyperparameters.is_empty());
    }
}
