//! The supervisor with real child processes (small `sh` scripts).

mod common;
use common::KillOnDrop;

use std::time::{Duration, Instant};

use floe_launch::launch_file::parse;
use floe_launch::supervisor::{ExitDesc, Options, RunOutcome, run};
use floe_runtime::Shutdown;
use shared_types::Topic;

fn quiet() -> Options {
    Options {
        quiet: true,
        ..Options::default()
    }
}

/// A scratch directory, removed when it drops.
fn scratch(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("floe-sup-{tag}-"))
        .tempdir()
        .unwrap()
}

fn runs(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |s| s.lines().count())
}

#[test]
fn on_failure_restarts_up_to_max_restarts_and_never_does_not() {
    let d = scratch("restart");
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let text = format!(
        r#"
[[process]]
name = "flaky"
binary = "sh"
args = ["-c", "echo run >> {a}; exit 7"]
restart = "on-failure"
max_restarts = 2
restart_delay_s = 0.01

[[process]]
name = "once"
binary = "sh"
args = ["-c", "echo run >> {b}; exit 5"]
restart = "never"
"#,
        a = a.display(),
        b = b.display()
    );
    let plan = parse("t.toml", &text, &[]).unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(report.outcome, RunOutcome::AllExited);
    assert_eq!(runs(&a), 3, "first run + 2 restarts");
    assert_eq!(runs(&b), 1, "never restarted");
    assert_eq!(report.processes[0].restarts, 2);
    assert_eq!(report.processes[0].exit, Some(ExitDesc::Code(7)));
    assert_eq!(report.processes[1].exit, Some(ExitDesc::Code(5)));
    assert_eq!(report.exit_code(), 1);
    assert!(report.table().contains("flaky"));
}

#[test]
fn a_critical_exit_stops_the_rest_and_sets_the_exit_code() {
    let text = r#"
[[process]]
name = "server"
binary = "sh"
args = ["-c", "sleep 30"]

[[process]]
name = "main"
binary = "sh"
args = ["-c", "sleep 0.2; exit 3"]
critical = true
after = ["server"]
"#;
    let plan = parse("t.toml", text, &[]).unwrap();
    let t = Instant::now();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(
        report.outcome,
        RunOutcome::CriticalExited {
            name: "main".into(),
            exit: ExitDesc::Code(3)
        }
    );
    assert_eq!(report.exit_code(), 3);
    // `sh -c "sleep 30"` ends at SIGINT (the group gets it), well before 30 s.
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    assert!(matches!(
        report.processes[0].exit,
        Some(ExitDesc::Signal(_)) | Some(ExitDesc::Code(_))
    ));
}

#[test]
fn ctrl_c_ends_everything_within_the_grace_period() {
    let text = r#"
[launch]
grace_period_s = 3.0
[[process]]
name = "a"
binary = "sh"
args = ["-c", "sleep 30"]
[[process]]
name = "b"
binary = "sh"
args = ["-c", "sleep 30"]
after = ["a"]
"#;
    let plan = parse("t.toml", text, &[]).unwrap();
    let shutdown = Shutdown::manual();
    let trigger = shutdown.clone();
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        trigger.request();
    });
    let report = run(&plan, &quiet(), &shutdown, &mut |_, _, _| {});
    t.join().unwrap();
    assert_eq!(report.outcome, RunOutcome::Interrupted);
    assert_eq!(report.exit_code(), 130);
    assert!(
        report.escalated.is_empty(),
        "SIGINT was enough: {:?}",
        report.escalated
    );
    assert!(
        report.shutdown_time < Duration::from_secs(3),
        "{:?}",
        report.shutdown_time
    );
    assert!(report.processes.iter().all(|p| p.exit.is_some()));
}

#[test]
fn a_child_that_ignores_sigint_is_killed() {
    let d = scratch("stubborn");
    let pidfile = d.path().join("pid");
    let text = format!(
        r#"
[launch]
grace_period_s = 0.3
term_timeout_s = 0.3
[[process]]
name = "stubborn"
binary = "sh"
args = ["-c", "trap '' INT TERM; echo $$ > {p}; while true; do sleep 0.05; done"]
[[process]]
name = "main"
binary = "sh"
args = ["-c", "sleep 0.3"]
critical = true
"#,
        p = pidfile.display()
    );
    let plan = parse("t.toml", &text, &[]).unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(report.escalated, vec!["stubborn".to_string()]);
    assert_eq!(
        report.processes[0].exit,
        Some(ExitDesc::Signal(9)),
        "{:?}",
        report.processes[0]
    );
    let pid = std::fs::read_to_string(&pidfile).unwrap();
    assert!(
        !std::path::Path::new(&format!("/proc/{}", pid.trim())).exists(),
        "the process is gone"
    );
}

#[test]
fn lines_reach_the_hook_with_their_process() {
    let text = "[[process]]\nname = \"talker\"\nbinary = \"sh\"\nargs = [\"-c\", \"echo hello; echo oops >&2\"]\n";
    let plan = parse("t.toml", text, &[]).unwrap();
    let mut seen = Vec::new();
    run(
        &plan,
        &quiet(),
        &Shutdown::manual(),
        &mut |spec, stream, line| {
            seen.push((spec.name.clone(), stream, line.to_string()));
        },
    );
    seen.sort_by(|a, b| a.2.cmp(&b.2));
    assert_eq!(seen.len(), 2, "{seen:?}");
    assert_eq!(seen[0].2, "hello");
    assert_eq!(seen[1].2, "oops");
}

#[test]
fn a_process_that_never_becomes_ready_stops_the_stack() {
    let text = r#"
[vars]
ns = "never-ready-test"
[[process]]
name = "mute"
binary = "sh"
args = ["-c", "sleep 30"]
ready_topics = ["scan"]
ready_timeout_s = 0.3
[[process]]
name = "waiting"
binary = "sh"
args = ["-c", "exit 0"]
after = ["mute"]
"#;
    let plan = parse("t.toml", text, &[]).unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(
        report.outcome,
        RunOutcome::NotReady {
            name: "mute".into(),
            waiting_for: vec![Topic::Scan],
        }
    );
    let reason = report.reason();
    assert!(
        reason.contains("mute") && reason.contains("scan"),
        "{reason}"
    );
    assert_eq!(
        report.processes[1].exit, None,
        "the dependent never started"
    );
    assert_eq!(report.exit_code(), 1);
}

/// A shutdown that a watchdog requests after `after`, so a supervisor that would hang ends
/// the test as `Interrupted` instead of never.
fn watchdog(after: Duration) -> Shutdown {
    let shutdown = Shutdown::manual();
    let trigger = shutdown.clone();
    std::thread::spawn(move || {
        std::thread::sleep(after);
        trigger.request();
    });
    shutdown
}

#[test]
fn a_dependency_that_ends_for_good_fails_the_launch_at_once_with_its_last_stderr_line() {
    // One dependency out of restarts, one never restarted, one that ended well but for good:
    // none of them can ever be ready, so the process after it can never start.
    for (restart, script, exit) in [
        (
            "restart = \"on-failure\"\nmax_restarts = 2\nrestart_delay_s = 0.01",
            "echo starting; echo 'dep: cannot read /nonexistent/x' >&2; exit 1",
            ExitDesc::Code(1),
        ),
        (
            "restart = \"never\"",
            "echo 'dep: cannot read /nonexistent/x' >&2; kill -9 $$",
            ExitDesc::Signal(9),
        ),
        (
            "restart = \"on-failure\"",
            "echo 'dep: cannot read /nonexistent/x' >&2; exit 0",
            ExitDesc::Code(0),
        ),
    ] {
        let text = format!(
            r#"
[vars]
ns = "dep-ended-test"
[[process]]
name = "dep"
binary = "sh"
args = ["-c", "{script}"]
{restart}
ready_topics = ["scan"]
ready_timeout_s = 60
[[process]]
name = "main"
binary = "sh"
args = ["-c", "exit 0"]
critical = true
after = ["dep"]
"#
        );
        let plan = parse("t.toml", &text, &[]).unwrap();
        let t = Instant::now();
        let report = run(
            &plan,
            &quiet(),
            &watchdog(Duration::from_secs(30)),
            &mut |_, _, _| {},
        );
        assert_eq!(
            report.outcome,
            RunOutcome::DependencyEnded {
                name: "dep".into(),
                exit,
                dependent: "main".into()
            },
            "{restart}"
        );
        assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
        assert_eq!(report.exit_code(), 1);
        assert_eq!(report.processes[1].exit, None, "main never started");
        let reason = report.reason();
        assert!(
            reason.starts_with(&format!("dep ended for good ({exit})"))
                && reason.ends_with(": dep: cannot read /nonexistent/x"),
            "{reason}"
        );
        assert!(report.table().ends_with(&reason), "{}", report.table());
    }
}

#[test]
fn a_failing_critical_process_reports_its_last_stderr_line_even_when_quiet() {
    let text = "[[process]]\nname = \"main\"\nbinary = \"sh\"\nargs = [\"-c\", \"echo first >&2; echo 'main: bad input' >&2; exit 4\"]\ncritical = true\n";
    let plan = parse("t.toml", text, &[]).unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(report.exit_code(), 4);
    assert_eq!(report.last_stderr("main"), Some("main: bad input"));
    assert!(
        report.reason().ends_with(": main: bad input"),
        "{}",
        report.reason()
    );
}

#[test]
fn a_log_dir_that_cannot_be_created_fails_at_start_naming_the_path() {
    let d = scratch("logdir");
    let blocker = d.path().join("file");
    std::fs::write(&blocker, "in the way").unwrap();
    let marker = d.path().join("started");
    let text = format!(
        "[[process]]\nname = \"a\"\nbinary = \"sh\"\nargs = [\"-c\", \"touch {}\"]\n",
        marker.display()
    );
    let mut plan = parse("t.toml", &text, &[]).unwrap();
    // As `floe launch --log-dir` would set it after the check (or as the disk changed since).
    plan.log_dir = Some(blocker.join("logs"));
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert!(
        matches!(&report.outcome, RunOutcome::LogFile { path, .. } if path == &blocker.join("logs")),
        "{:?}",
        report.outcome
    );
    assert_eq!(report.exit_code(), 1);
    assert!(report.reason().contains("logs"), "{}", report.reason());
    assert!(!marker.exists(), "nothing was started");
}

/// Whether `pid` is gone (or a zombie nobody reaped yet: it runs no more either).
fn gone(pid: &str) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name.
        Ok(stat) => stat
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| rest.starts_with('Z') || rest.starts_with('X')),
        Err(_) => true,
    }
}

#[test]
fn the_children_of_a_sigkilled_floe_launch_die_with_it() {
    let d = scratch("orphans");
    let pids = d.path().join("pids");
    let file = d.path().join("sleepers.toml");
    std::fs::write(
        &file,
        format!(
            r#"
[[process]]
name = "a"
binary = "sh"
args = ["-c", "echo $$ >> {p}; exec sleep 30"]
[[process]]
name = "b"
binary = "sh"
args = ["-c", "echo $$ >> {p}; exec sleep 30"]
after = ["a"]
[[process]]
name = "c"
binary = "sleep"
args = ["30"]
"#,
            p = pids.display()
        ),
    )
    .unwrap();
    let mut launcher = std::process::Command::new(env!("CARGO_BIN_EXE_floe-launch"))
        .arg("--no-color")
        .arg(&file)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let launcher_pid = launcher.id();
    let children = || -> Vec<String> {
        // Every child of the launcher (any of its threads), e.g. the plain `sleep`.
        let mut out = Vec::new();
        if let Ok(tasks) = std::fs::read_dir(format!("/proc/{launcher_pid}/task")) {
            for t in tasks.flatten() {
                if let Ok(c) = std::fs::read_to_string(t.path().join("children")) {
                    out.extend(c.split_whitespace().map(str::to_string));
                }
            }
        }
        out
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut started = children();
    while runs(&pids) < 2 || started.len() < 3 {
        assert!(Instant::now() < deadline, "the sleepers did not start");
        std::thread::sleep(Duration::from_millis(10));
        started = children();
    }
    let _leftovers = KillOnDrop(started.iter().filter_map(|p| p.parse().ok()).collect());
    launcher.kill().unwrap(); // SIGKILL: the supervisor cannot stop anything itself
    launcher.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    for pid in &started {
        while !gone(pid) {
            assert!(
                Instant::now() < deadline,
                "child {pid} outlived its SIGKILLed supervisor"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    for pid in std::fs::read_to_string(&pids).unwrap().lines() {
        assert!(gone(pid), "{pid}");
    }
}
