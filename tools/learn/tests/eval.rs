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
    for f in ["report.md", "report.json", "club-room.png"] {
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
