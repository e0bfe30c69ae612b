//! The supervisor with real child processes (small `sh` scripts).

use std::time::{Duration, Instant};

use floe_launch::launch_file::parse;
use floe_launch::supervisor::{ExitDesc, Options, RunOutcome, run};
use floe_runtime::Shutdown;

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
            name: "mute".into()
        }
    );
    assert_eq!(
        report.processes[1].exit, None,
        "the dependent never started"
    );
    assert_eq!(report.exit_code(), 1);
}
