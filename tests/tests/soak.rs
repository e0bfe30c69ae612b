//! Soak: 200,000 lockstep ticks through the four processes, random worlds back to back.
//! No sequence gaps, no growth of resident memory after warm-up, no allocation of floe's
//! own per tick, nothing left behind. `FLOE_SOAK_TICKS` changes the length.

use std::time::{Duration, Instant};

use floe_tests::{Processes, TempDir};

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
    let dir = TempDir::new("soak");
    let mut stack = Processes::new("soak");
    let stat = |p: &str| dir.path(&format!("{p}.json")).display().to_string();
    let names = ["drive", "slam", "policy", "sim"];
    let mut pids = Vec::new();
    for p in &names[..3] {
        let s = stat(p);
        pids.push(stack.spawn(
            &format!("floe-{p}"),
            &["--scenario", "random", "--stats", &s],
        ));
    }
    let (s, total_s) = (stat("sim"), total.to_string());
    let started = Instant::now();
    pids.push(stack.spawn(
        "floe-sim",
        &[
            "--scenario",
            "random",
            "--clock",
            "lockstep",
            "--seed",
            "100",
            "--episodes",
            "1000000",
            "--max-total-ticks",
            &total_s,
            "--stats",
            &s,
        ],
    ));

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
    let (code, out) = stack.wait_output("floe-sim", Duration::from_secs(60));
    let wall = started.elapsed().as_secs_f64();
    assert!(matches!(code, Some(0) | Some(3)), "floe-sim exit {code:?}");
    let episodes = out.lines().count();
    for (name, c) in stack.stop_all(Duration::from_secs(5)) {
        assert_eq!(c, Some(0), "{name} did not stop cleanly");
    }

    let ticks: u64 = out
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["ticks"]
                .as_u64()
                .unwrap()
        })
        .sum();
    assert!(ticks >= total, "{ticks} ticks simulated");
    eprintln!(
        "soak: {ticks} ticks, {episodes} episodes in {wall:.1} s: {:.0} ticks/s (debug build)",
        ticks as f64 / wall
    );
    for (k, name) in names.iter().enumerate() {
        let text = std::fs::read_to_string(dir.path(&format!("{name}.json"))).unwrap();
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
        .namespace(shared_types::Namespace::new(&stack.ns).unwrap())
        .create()
        .unwrap();
    let left = node.list_services(Some(node.namespace())).unwrap();
    assert!(left.is_empty(), "services left behind: {left:?}");
}
