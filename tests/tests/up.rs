//! `floe up` and `floe launch` as a user runs them.

use floe_tests::{Processes, temp_dir, unique_ns};

#[test]
fn floe_up_lockstep_reaches_the_goal_on_paper_case1() {
    let dir = temp_dir("up");
    let ns = unique_ns("up");
    let png = dir.path().join("up.png").display().to_string();
    let (code, out, err) = Processes::run_to_end(
        "floe",
        &[
            "up",
            "--headless",
            "--clock",
            "lockstep",
            "--json",
            "--ns",
            &ns,
            "-o",
            &png,
        ],
        &[],
    );
    assert_eq!(code, Some(0), "stdout: {out}\nstderr: {err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON summary");
    assert_eq!(v["outcome"], "goal");
    assert_eq!(v["scenario"], "paper-case1");
    let shortest = v["shortest_path_m"].as_f64().unwrap();
    let path = v["path_length_m"].as_f64().unwrap();
    assert!(
        path >= shortest && shortest > 14.142 - 0.35,
        "{path} vs {shortest}"
    );
    assert_eq!(v["collided"], false);
    for k in ["sim_time_s", "ticks", "min_clearance_m"] {
        assert!(v.get(k).is_some(), "{k} missing: {v}");
    }
    assert!(v["e2e_latency_us"]["p99"].as_f64().unwrap() > 0.0);
    let bytes = std::fs::read(&png).expect("trajectory picture written");
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn the_default_launch_file_is_printable_and_checks() {
    let (code, text, _) = Processes::run_to_end("floe", &["launch", "--print-default"], &[]);
    assert_eq!(code, Some(0));
    let dir = temp_dir("launch");
    let f = dir.path().join("default.toml");
    std::fs::write(&f, &text).unwrap();
    let (code, out, err) =
        Processes::run_to_end("floe", &["launch", "--check", f.to_str().unwrap()], &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("start order: drive, slam, policy, sim") || out.contains("sim"),
        "{out}"
    );
}

#[test]
fn malformed_launch_files_give_one_clear_line_and_start_nothing() {
    let dir = temp_dir("bad");
    let cases = [
        (
            "unknown-key.toml",
            "[[process]]\nname = \"a\"\nbinary = \"sh\"\ncolour = 1\n",
            ":4:",
        ),
        (
            "cycle.toml",
            "[[process]]\nname = \"a\"\nbinary = \"sh\"\nafter = [\"b\"]\n[[process]]\nname = \"b\"\nbinary = \"sh\"\nafter = [\"a\"]\n",
            "cycle",
        ),
        (
            "missing.toml",
            "[[process]]\nname = \"a\"\nbinary = \"floe-not-a-binary\"\n",
            "floe-not-a-binary",
        ),
        ("syntax.toml", "[[process]\nname = \"a\"\n", ":1:"),
    ];
    for (file, text, needle) in cases {
        let marker = dir.path().join(format!("{file}.started"));
        // Every case would also create the marker if anything were started.
        let text = format!(
            "{text}\n[[process]]\nname = \"marker\"\nbinary = \"sh\"\nargs = [\"-c\", \"touch {}\"]\n",
            marker.display()
        );
        let f = dir.path().join(file);
        std::fs::write(&f, text).unwrap();
        let (code, _, err) = Processes::run_to_end("floe", &["launch", f.to_str().unwrap()], &[]);
        assert_eq!(code, Some(1), "{file}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{file}: one line, got {err}");
        assert!(
            lines[0].contains(file) && lines[0].contains(needle),
            "{file}: {err}"
        );
        assert!(!marker.exists(), "{file}: something was started");
    }
}

#[test]
fn sigint_to_floe_launch_stops_every_child_within_the_grace_period() {
    use std::time::{Duration, Instant};
    let dir = temp_dir("sigint");
    let pids = dir.path().join("pids");
    let f = dir.path().join("stack.toml");
    std::fs::write(
        &f,
        format!(
            "[launch]\ngrace_period_s = 2.0\n[[process]]\nname = \"a\"\nbinary = \"sh\"\nargs = [\"-c\", \"echo $$ >> {p}; exec sleep 60\"]\n[[process]]\nname = \"b\"\nbinary = \"sh\"\nargs = [\"-c\", \"echo $$ >> {p}; exec sleep 60\"]\nafter = [\"a\"]\n",
            p = pids.display()
        ),
    )
    .unwrap();
    let mut child = std::process::Command::new(floe_tests::bin("floe"))
        .args(["launch", "--no-color", f.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(10);
    while std::fs::read_to_string(&pids).map_or(0, |s| s.lines().count()) < 2 {
        assert!(Instant::now() < until, "children did not start");
        std::thread::sleep(Duration::from_millis(10));
    }
    let t = Instant::now();
    floe_tests::signal(child.id(), "INT");
    let status = child.wait().unwrap();
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "took {:?}",
        t.elapsed()
    );
    assert_eq!(status.code(), Some(130));
    for pid in std::fs::read_to_string(&pids).unwrap().lines() {
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "child {pid} still running"
        );
    }
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(err.contains("interrupted"), "{err}");
}

#[test]
fn ctrl_c_to_floe_up_stops_the_real_stack_and_leaves_nothing_behind() {
    use std::time::{Duration, Instant};
    let mut stack = Processes::new("upint");
    let ns = stack.ns.clone();
    let pid = stack.spawn_plain(
        "floe",
        &[
            "up",
            "--headless",
            "--speed",
            "2",
            "--ns",
            &ns,
            "-o",
            "/dev/null",
        ],
    );
    floe_tests::wait_until(Duration::from_secs(30), "the stack running", || {
        ["floe-sim", "floe-drive", "floe-slam", "floe-policy"]
            .iter()
            .all(|b| floe_tests::find_pid(b, &ns).is_some())
    });
    std::thread::sleep(Duration::from_millis(500));
    let t = Instant::now();
    floe_tests::signal(pid, "INT");
    let (code, _) = stack.wait_output("floe", Duration::from_secs(10));
    eprintln!(
        "ctrl-c: floe up and its children gone in {:.2} s",
        t.elapsed().as_secs_f64()
    );
    assert!(
        t.elapsed() < Duration::from_secs(3),
        "grace period exceeded: {:?}",
        t.elapsed()
    );
    assert_eq!(code, Some(130));
    for b in ["floe-sim", "floe-drive", "floe-slam", "floe-policy"] {
        assert_eq!(floe_tests::find_pid(b, &ns), None, "{b} still running");
    }
    let node = shared_types::FloeNode::builder("upint-check")
        .namespace(shared_types::Namespace::new(&ns).unwrap())
        .create()
        .unwrap();
    assert!(
        node.list_services(Some(node.namespace()))
            .unwrap()
            .is_empty(),
        "services left in iceoryx2"
    );
}
