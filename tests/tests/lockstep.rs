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

    // No heap allocation per tick in floe's own code, measured: every allocation in the
    // steady-state loop was made inside an iceoryx2 call.
    for p in ["sim", "drive", "slam", "policy"] {
        let s = &ep.stats[p];
        let ticks = s["ticks"].as_u64().unwrap();
        assert!(ticks >= 300, "{p}: only {ticks} ticks counted");
        let outside = s["allocations_outside_iceoryx2"].as_u64().unwrap();
        let inside = s["allocations_inside_iceoryx2"].as_u64().unwrap();
        assert_eq!(
            outside, 0,
            "{p}: {outside} allocations of floe's own in {ticks} ticks: {s}"
        );
        assert_eq!(s["allocations"].as_u64().unwrap(), inside + outside, "{s}");
        let loans = s["loans"].as_u64().unwrap();
        let wakeups = s["waitset_wakeups"].as_u64().unwrap();
        assert!(loans >= ticks, "{p}: publishes every tick");
        // iceoryx2 0.10 allocates once per loan and twice per WaitSet wake-up. Exact for the
        // processes that sleep on one listener; the drive's WaitSet count is only reported
        // (a wake-up at either end of the counted window may fall outside it).
        if wakeups == 0 {
            assert_eq!(
                inside, loans,
                "{p}: iceoryx2 allocated other than once per loan: {s}"
            );
        } else {
            eprintln!(
                "{p}: {inside} allocations inside iceoryx2 in {ticks} ticks \
                 ({loans} loans, {wakeups} WaitSet wake-ups)"
            );
        }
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

/// A process's allowed CPUs as `/proc` lists them (e.g. `0` or `0-1`).
fn cpus_allowed(pid: u32) -> String {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map(|v| v.trim().to_string())
        .unwrap_or_default()
}

#[test]
fn a_pinned_busy_polling_stack_runs_the_episode_the_free_one_runs() {
    // floe bench's pinned layout: SLAM-lite alone on the last usable CPU, the rest on the
    // others (on a one-CPU machine all four share it).
    let cpus = floe_launch::rt::usable_cpus();
    let (&last, rest) = cpus.split_last().expect("a usable CPU");
    let others = if rest.is_empty() {
        vec![last]
    } else {
        rest.to_vec()
    };
    let mut builder = floe_tests::stack("pinned")
        .scenario("club-room")
        .policy("dwa")
        .busy_poll(true)
        .cpu_affinity(floe_launch::stack::Node::Slam, vec![last]);
    for node in [
        floe_launch::stack::Node::Sim,
        floe_launch::stack::Node::Drive,
        floe_launch::stack::Node::Policy,
    ] {
        builder = builder.cpu_affinity(node, others.clone());
    }
    let mut stack = builder.start().unwrap_or_else(|e| panic!("{e}"));
    let slam = stack.pid(floe_launch::stack::Node::Slam).unwrap();
    assert_eq!(cpus_allowed(slam), last.to_string());
    let drive = stack.pid(floe_launch::stack::Node::Drive).unwrap();
    let first = others[0].to_string();
    assert!(
        cpus_allowed(drive).starts_with(&first),
        "{} for {others:?}",
        cpus_allowed(drive)
    );
    let run = stack.run_lockstep(9, 1).unwrap_or_else(|e| panic!("{e}"));
    let stop = stack.stop();
    assert!(stop.clean(), "{stop:?}");
    let free = run_ipc("club-room", 9);
    let pinned: Vec<[u32; 3]> = run.trajectory.iter().map(|p| p.bits()).collect();
    let unpinned: Vec<[u32; 3]> = free.trajectory.iter().map(|p| p.bits()).collect();
    assert_eq!(pinned, unpinned);
    assert_eq!(
        run.episodes[0].summary.path_length_m,
        free.summary.path_length_m
    );
}

#[test]
fn a_stack_pinned_to_an_absent_cpu_is_not_started() {
    let e = floe_tests::stack("absent-cpu")
        .scenario("club-room")
        .policy("dwa")
        .cpu_affinity(floe_launch::stack::Node::Drive, vec![1023])
        .start()
        .map(|_| ())
        .expect_err("CPU 1023 is on no machine this runs on");
    let msg = e.to_string();
    assert!(
        msg.starts_with("floe-drive not started: cpu_affinity = [1023] refused: "),
        "{msg}"
    );
}
