//! The four real processes in lockstep: deterministic, equal to the in-process stack bit
//! for bit, and allocation-free in floe's own code.

use std::time::Duration;

use floe_pipeline::{InProcessStack, StackOptions};
use floe_tests::{Processes, TempDir, read_trajectory};
use sim::scenario::Scenario;

fn run_ipc(
    scenario: &str,
    seed: u64,
    dir: &TempDir,
    extra_sim: &[&str],
) -> (serde_json::Value, Vec<(u32, u64, [f32; 3])>) {
    let mut stack = Processes::new("lockstep");
    let stats = |p: &str| dir.path(&format!("{p}.json")).display().to_string();
    let (sd, ss, sp) = (stats("drive"), stats("slam"), stats("policy"));
    stack.spawn("floe-drive", &["--scenario", scenario, "--stats", &sd]);
    stack.spawn("floe-slam", &["--scenario", scenario, "--stats", &ss]);
    stack.spawn(
        "floe-policy",
        &["--scenario", scenario, "--policy", "dwa", "--stats", &sp],
    );
    let traj = dir.path("trajectory.csv").display().to_string();
    let st = stats("sim");
    let seed = seed.to_string();
    let mut args = vec![
        "--scenario",
        scenario,
        "--clock",
        "lockstep",
        "--seed",
        &seed,
        "--trajectory",
        &traj,
        "--stats",
        &st,
    ];
    args.extend_from_slice(extra_sim);
    stack.spawn("floe-sim", &args);
    let (code, out) = stack.wait_output("floe-sim", Duration::from_secs(120));
    let codes = stack.stop_all(Duration::from_secs(5));
    for (name, c) in codes {
        assert_eq!(c, Some(0), "{name} did not exit cleanly on SIGINT");
    }
    assert!(matches!(code, Some(0) | Some(3)), "floe-sim exit {code:?}");
    let line = out.lines().last().expect("floe-sim printed its summary");
    let summary: serde_json::Value = serde_json::from_str(line).expect("summary is JSON");
    (summary, read_trajectory(&dir.0.join("trajectory.csv")))
}

#[test]
fn lockstep_stack_equals_the_in_process_composition_bit_for_bit() {
    let dir = TempDir::new("det");
    let (summary, traj) = run_ipc("paper-case1", 3, &dir, &[]);
    assert_eq!(summary["outcome"], "goal", "{summary}");

    let stack = InProcessStack::new(
        Scenario::load("paper-case1").unwrap(),
        floe_policy::load_policy("dwa").unwrap(),
        StackOptions::default(),
    )
    .unwrap();
    let run = stack.run_episode(3, 0);
    assert_eq!(run.summary.outcome, "goal");
    assert_eq!(traj.len(), run.trajectory.len(), "same number of ticks");
    for (k, ((_, tick, p), q)) in traj.iter().zip(&run.trajectory).enumerate() {
        assert_eq!(*tick, k as u64);
        assert_eq!(
            [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()],
            [q.x.to_bits(), q.y.to_bits(), q.theta.to_bits()],
            "tick {k}: IPC {p:?} vs in-process {q:?}"
        );
    }
    assert_eq!(
        summary["path_length_m"].as_f64().unwrap(),
        run.summary.path_length_m
    );
    assert_eq!(summary["ticks"].as_u64().unwrap(), run.summary.ticks);

    // No heap allocation per tick in floe's own code: every allocation in the steady-state
    // loop is iceoryx2's (one per loaned sample, two per WaitSet wake-up).
    for p in ["sim", "drive", "slam", "policy"] {
        let text = std::fs::read_to_string(dir.path(&format!("{p}.json"))).unwrap();
        let s: serde_json::Value = serde_json::from_str(&text).unwrap();
        let ticks = s["ticks"].as_u64().unwrap();
        assert!(ticks >= 300, "{p}: only {ticks} ticks counted");
        let allocs = s["allocations"].as_u64().unwrap();
        let iox = s["iceoryx2_allocations"].as_u64().unwrap();
        assert!(
            allocs <= iox,
            "{p}: {allocs} allocations in {ticks} ticks, iceoryx2 accounts for {iox}: {s}"
        );
        assert!(
            s["loans"].as_u64().unwrap() >= ticks,
            "{p}: publishes every tick"
        );
    }
}

#[test]
fn two_lockstep_runs_with_one_seed_are_identical() {
    let (a_dir, b_dir) = (TempDir::new("a"), TempDir::new("b"));
    let (sa, ta) = run_ipc("club-room", 9, &a_dir, &[]);
    let (sb, tb) = run_ipc("club-room", 9, &b_dir, &[]);
    assert_eq!(ta, tb);
    assert_eq!(sa["path_length_m"], sb["path_length_m"]);
}
