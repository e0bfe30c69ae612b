//! `floe eval --ipc` (the four real processes in lockstep) and in-process evaluation
//! give the same results on the same seeds.

use floe_learn::eval::{EvalConfig, run};

#[test]
fn ipc_and_in_process_evaluation_agree() {
    // Builds floe-sim, floe-drive, floe-slam and floe-policy if need be.
    let bin_dir = floe_tests::bin("floe-sim").parent().unwrap().to_path_buf();
    let dir = floe_tests::temp_dir("eval");
    let cfg = |ipc: bool, sub: &str| EvalConfig {
        scenarios: vec!["club-room".into()],
        policies: vec!["dqn".into(), "dwa".into()],
        episodes: 2,
        seed: 11,
        seed_list: None,
        out: dir.path().join(sub),
        ipc,
        shield: true,
        jobs: 2,
        bin_dir: bin_dir.clone(),
        quiet: true,
    };
    let a = run(&cfg(false, "inproc")).unwrap();
    let b = run(&cfg(true, "ipc")).unwrap();
    assert_eq!(a.len(), 2);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((&x.scenario, &x.policy), (&y.scenario, &y.policy));
        assert_eq!(y.mode, "ipc");
        for (ex, ey) in x.results.iter().zip(&y.results) {
            assert_eq!(ex.seed, ey.seed);
            assert_eq!(ex.outcome, ey.outcome, "{} seed {}", x.policy, ex.seed);
            assert_eq!(ex.ticks, ey.ticks, "{} seed {}", x.policy, ex.seed);
            assert_eq!(
                ex.path_length_m, ey.path_length_m,
                "{} seed {}",
                x.policy, ex.seed
            );
            assert_eq!(ex.trajectory.len(), ey.trajectory.len());
            assert_eq!(ex.trajectory.last(), ey.trajectory.last());
        }
        assert_eq!(x.success_rate, y.success_rate);
    }
    for f in [
        "report.md",
        "report.json",
        "club-room.png",
        "club-room.outcomes.png",
        "club-room.path-ratio.png",
    ] {
        assert!(dir.path().join("ipc").join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(dir.path().join("inproc/report.md")).unwrap();
    assert!(
        md.contains("| 1 | dqn |") && md.contains("| 2 | dwa |"),
        "{md}"
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("inproc/report.json")).unwrap(),
    )
    .unwrap();
    for k in [
        "scenario",
        "policy",
        "episodes",
        "success_rate",
        "collision_rate",
        "timeout_rate",
        "path_length_m_mean",
        "path_ratio_mean",
        "sim_time_s_mean",
        "decision_us_p50",
    ] {
        assert!(json[0].get(k).is_some(), "report.json lacks {k}");
    }
}

#[test]
fn bad_input_is_one_clear_error() {
    let dir = floe_tests::temp_dir("evalbad");
    let base = EvalConfig {
        scenarios: vec!["club-room".into()],
        policies: vec!["dwa".into()],
        episodes: 1,
        seed: 0,
        seed_list: None,
        out: dir.path().to_path_buf(),
        ipc: false,
        shield: true,
        jobs: 1,
        bin_dir: dir.path().to_path_buf(),
        quiet: true,
    };
    let e = run(&EvalConfig {
        scenarios: vec!["nowhere".into()],
        ..base.clone()
    })
    .unwrap_err();
    assert!(e.contains("nowhere") && !e.contains('\n'), "{e}");
    let e = run(&EvalConfig {
        policies: vec!["/no/such.floepol".into()],
        ..base.clone()
    })
    .unwrap_err();
    assert!(e.contains("/no/such.floepol") && !e.contains('\n'), "{e}");
    let e = run(&EvalConfig {
        ipc: true,
        ..base.clone()
    })
    .unwrap_err();
    assert!(e.contains("--ipc needs"), "{e}");
    let e = run(&EvalConfig {
        episodes: 0,
        ..base
    })
    .unwrap_err();
    assert!(e.contains("--episodes"), "{e}");
}

/// A scenario file runs the file's world through the processes too, also when its `name`
/// is a built-in's: in-process and `--ipc` give the same episode, in the file's world.
#[test]
fn a_scenario_file_runs_the_same_world_through_the_processes() {
    let bin_dir = floe_tests::bin("floe-sim").parent().unwrap().to_path_buf();
    let dir = floe_tests::temp_dir("evalfile");
    let file = dir.path().join("mine.toml");
    // Named like a built-in on purpose; a 6 m x 4 m room the built-in is not.
    std::fs::write(
        &file,
        "name = \"paper-case1\"\n[world]\nsize = [6.0, 4.0]\n[start]\nposition = [1.0, 2.0]\n\
         yaw_deg = 0.0\n[goal]\nposition = [5.0, 2.0]\n[[obstacle]]\ncenter = [3.0, 2.0]\n\
         size = [0.6, 0.6]\n[episode]\nmax_sim_seconds = 8.0\n",
    )
    .unwrap();
    let cfg = |ipc: bool, sub: &str| EvalConfig {
        scenarios: vec![file.to_string_lossy().into_owned()],
        policies: vec!["dwa".into()],
        episodes: 1,
        seed: 5,
        seed_list: None,
        out: dir.path().join(sub),
        ipc,
        shield: true,
        jobs: 1,
        bin_dir: bin_dir.clone(),
        quiet: true,
    };
    let a = run(&cfg(false, "inproc")).unwrap();
    let b = run(&cfg(true, "ipc")).unwrap();
    let (x, y) = (&a[0].results[0], &b[0].results[0]);
    assert_eq!(
        (&x.outcome, x.ticks, x.path_length_m),
        (&y.outcome, y.ticks, y.path_length_m)
    );
    assert_eq!(x.trajectory.last(), y.trajectory.last());
    // and it is the file's world: from its start (the built-in starts at (1, 1)), every
    // position inside the 6 m x 4 m room
    for t in [&x.trajectory, &y.trajectory] {
        assert!(
            (t[0].x - 1.0).abs() < 1e-6 && (t[0].y - 2.0).abs() < 1e-6,
            "{:?}",
            t[0]
        );
    }
    for p in x.trajectory.iter().chain(&y.trajectory) {
        assert!(p.x > 0.0 && p.x < 6.0 && p.y > 0.0 && p.y < 4.0, "{p:?}");
    }
    assert!(
        y.trajectory.len() > 10,
        "the episode ran: {} poses",
        y.trajectory.len()
    );
}
