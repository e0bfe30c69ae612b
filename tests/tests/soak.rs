//! Soak: 200,000 lockstep ticks through the four processes, random worlds back to back.
//! No sequence gaps, no growth of resident memory after warm-up, no allocation of floe's
//! own per tick, nothing left behind. `FLOE_SOAK_TICKS` changes the length.

use std::time::{Duration, Instant};

use floe_launch::stack::Node;
use floe_runtime::ClockMode;

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[test]
fn soak_200k_lockstep_ticks_on_random_worlds() {
    let total: u64 = std::env::var("FLOE_SOAK_TICKS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    let mut stack = floe_tests::stack("soak")
        .scenario("random")
        .stats(true)
        .trajectory(false)
        .sim_timeout(Duration::from_secs(60))
        .args(
            Node::Sim,
            ["--max-total-ticks".to_string(), total.to_string()],
        )
        .start()
        .unwrap_or_else(|e| panic!("{e}"));
    let names = ["drive", "slam", "policy", "sim"];
    let started = Instant::now();
    stack
        .start_sim(ClockMode::Lockstep, 100, 1_000_000)
        .unwrap_or_else(|e| panic!("{e}"));
    let pids: Vec<u32> = Node::ALL
        .iter()
        .map(|n| stack.pid(*n).expect("running"))
        .collect();

    // Resident memory of each process, sampled once a second after a 5 s warm-up.
    let mut samples: Vec<Vec<u64>> = vec![Vec::new(); 4];
    let sim_pid = pids[3];
    while std::path::Path::new(&format!("/proc/{sim_pid}/status")).exists()
        && rss_kib(sim_pid).is_some()
        && started.elapsed() < Duration::from_secs(1200)
    {
        std::thread::sleep(Duration::from_secs(1));
        if started.elapsed() > Duration::from_secs(5) {
            for (k, pid) in pids.iter().enumerate() {
                if let Some(r) = rss_kib(*pid) {
                    samples[k].push(r);
                }
            }
        }
    }
    let run = stack.wait_sim().unwrap_or_else(|e| panic!("{e}"));
    let wall = started.elapsed().as_secs_f64();
    let code = run.exit.code();
    assert!(matches!(code, Some(0) | Some(3)), "floe-sim exit {code:?}");
    let episodes = run.episodes.len();
    for (node, c) in stack.stop().exits {
        assert_eq!(
            c.and_then(|c| c.code()),
            Some(0),
            "{node} did not stop cleanly"
        );
    }

    let ticks: u64 = run.episodes.iter().map(|e| e.summary.ticks).sum();
    assert!(ticks >= total, "{ticks} ticks simulated");
    eprintln!(
        "soak: {ticks} ticks, {episodes} episodes in {wall:.1} s: {:.0} ticks/s (debug build)",
        ticks as f64 / wall
    );
    for (k, name) in names.iter().enumerate() {
        let text = std::fs::read_to_string(stack.stats_path(Node::ALL[k])).unwrap();
        let st: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(st["missed"], 0, "{name}: sequence gaps: {st}");
        assert_eq!(
            st["allocations_outside_iceoryx2"], 0,
            "{name}: allocations of floe's own: {st}"
        );
        eprintln!(
            "soak: {name}: {} allocations inside iceoryx2 in {} ticks",
            st["allocations_inside_iceoryx2"], st["ticks"]
        );
        let r = &samples[k];
        assert!(r.len() >= 3, "{name}: too few memory samples ({r:?})");
        let (first, last, max) = (r[0], *r.last().unwrap(), *r.iter().max().unwrap());
        eprintln!("soak: {name}: rss {first} KiB after warm-up, {last} KiB at the end (max {max})");
        assert!(
            max <= first + 512,
            "{name}: resident memory grew from {first} to {max} KiB"
        );
    }
    // Nothing of this namespace is left in iceoryx2.
    let node = shared_types::FloeNode::builder("soak-check")
        .namespace(shared_types::Namespace::new(stack.namespace()).unwrap())
        .create()
        .unwrap();
    let left = node.list_services(Some(node.namespace())).unwrap();
    assert!(left.is_empty(), "services left behind: {left:?}");
}
