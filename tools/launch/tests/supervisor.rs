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

/// The value of `key` in `/proc/<pid>/status` as saved in `file`.
fn status_field(file: &std::path::Path, key: &str) -> String {
    let s = std::fs::read_to_string(file).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix(key))
        .map(|v| v.trim().to_string())
        .unwrap_or_else(|| panic!("no {key} in {s}"))
}

/// (rt_priority, policy) from a saved `/proc/<pid>/stat` (fields 40 and 41).
fn sched_of(file: &std::path::Path) -> (u32, u32) {
    let s = std::fs::read_to_string(file).unwrap();
    // The fields after the parenthesised command name start at field 3.
    let rest: Vec<u32> = s
        .rsplit_once(") ")
        .unwrap()
        .1
        .split_whitespace()
        .skip(1)
        .map(|f| f.parse().unwrap_or(0))
        .collect();
    (rest[40 - 4], rest[41 - 4])
}

/// A process that saves its own /proc status and stat and its FLOE_ environment in `d`.
fn introspecting(d: &std::path::Path, settings: &str) -> String {
    format!(
        r#"
[[process]]
name = "rt"
binary = "sh"
args = ["-c", "cat /proc/$$/status > {d}/status; cat /proc/$$/stat > {d}/stat; echo \"$FLOE_MLOCKALL $FLOE_RT_REQUIRED\" > {d}/env"]
critical = true
{settings}
"#,
        d = d.display()
    )
}

#[test]
fn affinity_and_scheduling_reach_the_process_and_mlockall_its_environment() {
    let d = scratch("rt");
    let text = introspecting(
        d.path(),
        "cpu_affinity = [0]\nsched = { policy = \"fifo\", priority = 10 }\nmlockall = true",
    );
    let plan = parse("t.toml", &text, &[]).unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(report.exit_code(), 0, "{}", report.table());
    assert_eq!(
        status_field(&d.path().join("status"), "Cpus_allowed_list:"),
        "0"
    );
    assert_eq!(
        std::fs::read_to_string(d.path().join("env")).unwrap(),
        "1 0\n"
    );
    let rt = report.processes[0].rt.clone().unwrap();
    assert!(
        rt.applied.contains(&"cpu_affinity = [0]".to_string()),
        "{rt:?}"
    );
    let (prio, policy) = sched_of(&d.path().join("stat"));
    if rt.refused.is_empty() {
        // Permitted (root here): SCHED_FIFO at 10.
        assert!(
            rt.applied.contains(&"sched = fifo 10".to_string()),
            "{rt:?}"
        );
        assert_eq!((prio, policy), (10, libc::SCHED_FIFO as u32));
        let line = rt.line("rt");
        assert!(
            line.starts_with(
                "floe launch: rt: applied cpu_affinity = [0], sched = fifo 10, mlockall requested"
            ),
            "{line}"
        );
    } else {
        // Not permitted: a warning, and it ran anyway in the normal class.
        assert_eq!(rt.refused[0].setting, "sched = fifo 10");
        assert!(
            rt.line("rt")
                .starts_with("floe launch: warning: rt: sched = fifo 10 refused")
        );
        assert_eq!(policy, libc::SCHED_OTHER as u32);
    }
}

#[test]
fn an_absent_cpu_is_a_warning_or_with_rt_required_stops_the_stack_naming_it() {
    let d = scratch("rt-absent");
    let plan = parse(
        "t.toml",
        &introspecting(d.path(), "cpu_affinity = [1000]"),
        &[],
    )
    .unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert_eq!(report.exit_code(), 0, "ran without it: {}", report.table());
    let rt = report.processes[0].rt.clone().unwrap();
    assert_eq!(rt.refused.len(), 1);
    assert!(rt.refused[0].reason.contains("os error 22"), "{rt:?}");
    // It runs where the supervisor may.
    let ours = std::fs::read_to_string("/proc/self/status").unwrap();
    let ours = ours
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .unwrap()
        .trim();
    assert_eq!(
        status_field(&d.path().join("status"), "Cpus_allowed_list:"),
        ours
    );

    let d = scratch("rt-required");
    let mut text = introspecting(d.path(), "cpu_affinity = [1000]\nrt_required = true");
    text.push_str("[[process]]\nname = \"later\"\nbinary = \"sh\"\nargs = [\"-c\", \"exit 0\"]\nafter = [\"rt\"]\n");
    let plan = parse("t.toml", &text, &[]).unwrap();
    let report = run(&plan, &quiet(), &Shutdown::manual(), &mut |_, _, _| {});
    assert!(
        matches!(&report.outcome, RunOutcome::RtRefused { name, setting, reason }
            if name == "rt" && setting == "cpu_affinity = [1000]" && reason.contains("os error 22")),
        "{:?}",
        report.outcome
    );
    assert_eq!(report.exit_code(), 1);
    assert!(!d.path().join("status").exists(), "the program never ran");
    assert_eq!(report.processes[0].exit, None);
    assert_eq!(report.processes[1].exit, None);
    let rt = report.processes[0].rt.as_ref().unwrap();
    assert!(rt.fatal().is_some() && rt.applied.is_empty(), "{rt:?}");
    let reason = report.reason();
    assert!(
        reason.starts_with(
            "cannot start rt: cpu_affinity = [1000] refused: Invalid argument (os error 22)"
        ) && reason.ends_with("(rt_required = true); stack stopped"),
        "{reason}"
    );
}

/// `floe launch` on `text` (in `d`), optionally under `capsh` without CAP_SYS_NICE: its
/// exit code and stderr.
fn floe_launch(d: &std::path::Path, text: &str, without_sys_nice: bool) -> (Option<i32>, String) {
    let file = d.join("l.toml");
    std::fs::write(&file, text).unwrap();
    let launch = env!("CARGO_BIN_EXE_floe-launch");
    let mut cmd = if without_sys_nice {
        let mut c = std::process::Command::new("capsh");
        c.arg("--drop=cap_sys_nice")
            .arg("--")
            .arg("-c")
            .arg("ulimit -r 0 && exec \"$0\" --no-color \"$1\"")
            .arg(launch)
            .arg(&file);
        c
    } else {
        let mut c = std::process::Command::new(launch);
        c.arg("--no-color").arg(&file);
        c
    };
    let out = cmd.stdin(std::process::Stdio::null()).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn floe_launch_prints_one_line_per_process_with_settings() {
    let d = scratch("rt-cli");
    let text = r#"
[[process]]
name = "pinned"
binary = "sh"
args = ["-c", "exit 0"]
cpu_affinity = [0]
[[process]]
name = "far"
binary = "sh"
args = ["-c", "exit 0"]
cpu_affinity = [1000]
[[process]]
name = "plain"
binary = "sh"
args = ["-c", "exit 0"]
"#;
    let (code, err) = floe_launch(d.path(), text, false);
    assert_eq!(code, Some(0), "{err}");
    let ours: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("floe launch:"))
        .collect();
    assert_eq!(ours.len(), 2, "{err}");
    assert!(
        ours.contains(&"floe launch: pinned: applied cpu_affinity = [0]"),
        "{err}"
    );
    assert!(
        ours.iter().any(|l| l.starts_with("floe launch: warning: far: cpu_affinity = [1000] refused: Invalid argument (os error 22)")
            && l.ends_with("runs without it (rt_required = false)")),
        "{err}"
    );

    let (code, err) = floe_launch(
        d.path(),
        &text.replace(
            "cpu_affinity = [1000]",
            "cpu_affinity = [1000]\nrt_required = true",
        ),
        false,
    );
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(
        err.lines()
            .filter(|l| l.contains("cpu_affinity = [1000]"))
            .count(),
        1,
        "one error line: {err}"
    );
    assert!(
        err.contains(
            "cannot start far: cpu_affinity = [1000] refused: Invalid argument (os error 22)"
        ),
        "{err}"
    );
}

#[test]
fn real_time_scheduling_without_the_privilege_is_a_warning_or_fatal() {
    assert!(
        std::process::Command::new("capsh")
            .arg("--drop=cap_sys_nice")
            .arg("--")
            .arg("-c")
            .arg("exit 0")
            .status()
            .is_ok_and(|s| s.success()),
        "this test needs capsh (libcap2-bin) able to drop CAP_SYS_NICE"
    );
    let d = scratch("rt-eperm");
    let text = "[[process]]\nname = \"rt\"\nbinary = \"sh\"\nargs = [\"-c\", \"exit 0\"]\nsched = { policy = \"fifo\", priority = 10 }\n";
    let (code, err) = floe_launch(d.path(), text, true);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("floe launch: warning: rt: sched = fifo 10 refused: Operation not permitted (os error 1) (needs CAP_SYS_NICE"),
        "{err}"
    );
    let (code, err) = floe_launch(d.path(), &format!("{text}rt_required = true\n"), true);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains(
            "cannot start rt: sched = fifo 10 refused: Operation not permitted (os error 1)"
        ) && err.contains("(rt_required = true); stack stopped"),
        "{err}"
    );
}

#[test]
fn the_settings_line_is_printed_once_across_restarts() {
    let d = scratch("rt-restart");
    let text = "[[process]]\nname = \"flaky\"\nbinary = \"sh\"\nargs = [\"-c\", \"exit 7\"]\nrestart = \"on-failure\"\nmax_restarts = 2\nrestart_delay_s = 0.01\ncpu_affinity = [0]\n";
    let (code, err) = floe_launch(d.path(), text, false);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(
        err.lines().filter(|l| l.contains("restarting")).count(),
        2,
        "{err}"
    );
    let settings: Vec<&str> = err.lines().filter(|l| l.contains("cpu_affinity")).collect();
    assert_eq!(
        settings,
        ["floe launch: flaky: applied cpu_affinity = [0]"],
        "{err}"
    );
}
