//! The four real processes in lockstep: deterministic, equal to the in-process stack bit
//! for bit, and allocation-free in floe's own code.

use floe_pipeline::{InProcessStack, StackOptions};
use floe_tests::LockstepEpisode;
use sim::episode::Outcome;
use sim::scenario::Scenario;

fn run_ipc(scenario: &str, seed: u64) -> LockstepEpisode {
    floe_tests::run_lockstep(scenario, seed, "dwa")
}

#[test]
fn lockstep_stack_equals_the_in_process_composition_bit_for_bit() {
    let ep = run_ipc("paper-case1", 3);
    let (summary, traj) = (&ep.summary, &ep.trajectory);
    assert_eq!(summary.outcome, Outcome::Goal, "{summary:?}");

    let stack = InProcessStack::new(
        Scenario::load("paper-case1").unwrap(),
        floe_policy::load_policy("dwa").unwrap(),
        StackOptions::default(),
    )
    .unwrap();
    let run = stack.run_episode(3, 0);
    assert_eq!(run.summary.outcome, Outcome::Goal);
    assert_eq!(traj.len(), run.trajectory.len(), "same number of ticks");
    for (k, (p, q)) in traj.iter().zip(&run.trajectory).enumerate() {
        assert_eq!(p.tick, k as u64);
        assert_eq!(
            p.bits(),
            [q.x.to_bits(), q.y.to_bits(), q.theta.to_bits()],
            "tick {k}: IPC {p:?} vs in-process {q:?}"
        );
    }
    assert_eq!(summary.path_length_m, run.summary.path_length_m);
    assert_eq!(summary.ticks, run.summary.ticks);

    // No heap allocation per tick in floe's own code: every allocation in the steady-state
    // loop is iceoryx2's (one per loaned sample, two per WaitSet wake-up).
    for p in ["sim", "drive", "slam", "policy"] {
        let s = &ep.stats[p];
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
    let a = run_ipc("club-room", 9);
    let b = run_ipc("club-room", 9);
    assert_eq!(a.trajectory, b.trajectory);
    assert_eq!(a.summary.path_length_m, b.summary.path_length_m);
}

#[test]
fn two_stacks_at_once_in_two_namespaces_do_not_see_each_other() {
    let run =
        |seed: u64| std::thread::spawn(move || floe_tests::run_lockstep("club-room", seed, "dwa"));
    let (a, b) = (run(21), run(22));
    let a = a.join().unwrap();
    let b = b.join().unwrap();
    assert_ne!(a.ns, b.ns);
    let (sa, ta) = (a.summary, a.trajectory);
    let (sb, tb) = (b.summary, b.trajectory);
    // Each equals its own in-process run: neither took a sample of the other.
    for (seed, traj, summary) in [(21, ta, sa), (22, tb, sb)] {
        let stack = InProcessStack::new(
            Scenario::load("club-room").unwrap(),
            floe_policy::load_policy("dwa").unwrap(),
            StackOptions::default(),
        )
        .unwrap();
        let run = stack.run_episode(seed, 0);
        let ipc: Vec<[u32; 3]> = traj.iter().map(|p| p.bits()).collect();
        let inproc: Vec<[u32; 3]> = run
            .trajectory
            .iter()
            .map(|q| [q.x.to_bits(), q.y.to_bits(), q.theta.to_bits()])
            .collect();
        assert_eq!(ipc, inproc, "seed {seed}");
        assert_eq!(summary.path_length_m, run.summary.path_length_m);
    }
}
