//! One stack per namespace: a second copy of a process in a namespace that is in use is
//! refused with one line naming the namespace and the running process, instead of being
//! cross-wired with the first; the role is free again once its holder ends, even by SIGKILL.

use std::time::Duration;

use floe_tests::{Processes, signal, wait_until};
use shared_types::{FloeNode, Namespace, Topic};

/// Waits until `topic` in `ns` has a publisher (its process is up and holds its claim).
fn wait_for_publisher(ns: &str, topic: Topic, what: &str) {
    let probe = FloeNode::builder("floe-claim-probe")
        .namespace(Namespace::new(ns).unwrap())
        .create()
        .unwrap();
    wait_until(Duration::from_secs(30), what, || {
        probe.port_counts(topic).is_some_and(|c| c.publishers > 0)
    });
}

#[test]
fn a_second_process_of_a_kind_in_one_namespace_is_refused_and_a_killed_one_frees_it() {
    for (process, topic) in [
        ("floe-drive", Topic::WheelCommand),
        ("floe-slam", Topic::TrajectoryOccupancy),
        ("floe-policy", Topic::Action),
        ("floe-sim", Topic::Scan),
    ] {
        let mut first = Processes::new("claim");
        let ns = first.ns.clone();
        let pid = first.spawn(process, own_flags(process));
        wait_for_publisher(&ns, topic, &format!("{process} up"));

        let mut flags = vec!["--ns", ns.as_str()];
        flags.extend_from_slice(own_flags(process));
        let (code, _, err) = Processes::run_to_end(process, &flags, &[]);
        assert_eq!(code, Some(1), "{process}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{process}: one line, got {err}");
        let wanted =
            format!("namespace {ns} already has a running {process}, {process} (pid {pid})");
        assert!(
            lines[0].contains(&wanted),
            "{process}: {wanted:?} not in {err}"
        );

        // Killed without a chance to clean up: the next start sweeps the dead node and runs.
        signal(pid, "KILL");
        let (_, _) = first.wait_output(process, Duration::from_secs(10));
        let mut second = Processes::new("claim");
        second.ns = ns.clone();
        second.spawn(process, own_flags(process));
        wait_for_publisher(&ns, topic, &format!("{process} restarted"));
        second.stop_all(Duration::from_secs(3));
    }
}

/// The flags `process` needs besides `--ns` to run alone.
fn own_flags(process: &str) -> &'static [&'static str] {
    match process {
        "floe-policy" => &["--policy", "dwa"],
        "floe-sim" => &["--no-wait-ready"],
        _ => &[],
    }
}

/// `floe up` twice in one namespace: the second starts nothing and says which stack runs.
#[test]
fn a_second_floe_up_in_a_namespace_in_use_starts_nothing() {
    let mut first = Processes::new("claim-up");
    let ns = first.ns.clone();
    let dir = floe_tests::temp_dir("claim-up");
    let picture = dir.path().join("first.png");
    // realtime at 1x: the episode lasts far longer than the second start takes
    first.spawn(
        "floe-up",
        &[
            "--headless",
            "--speed",
            "1",
            "-o",
            picture.to_str().unwrap(),
        ],
    );
    wait_for_publisher(&ns, Topic::Scan, "the first stack up");

    let (code, _, err) = Processes::run_to_end("floe-up", &["--ns", &ns, "--headless"], &[]);
    assert_eq!(code, Some(1), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    let wanted = format!("namespace {ns} already has a running floe-supervisor, floe-launch (pid ");
    assert!(lines[0].contains(&wanted), "{wanted:?} not in {err}");
    assert!(lines[0].contains("nothing started"), "{err}");
    // the first stack is untouched: still one simulator publishing
    let probe = FloeNode::builder("floe-claim-probe")
        .namespace(Namespace::new(&ns).unwrap())
        .create()
        .unwrap();
    let scan = probe
        .port_counts(Topic::Scan)
        .expect("the first stack's scan");
    assert_eq!(scan.publishers, 1);
    first.stop_all(Duration::from_secs(5));
}
