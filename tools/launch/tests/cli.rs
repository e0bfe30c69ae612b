//! `floe up` and `floe launch` as a user runs them: flags out of range, bad arguments
//! refused before anything starts, output to a full device, and the stack dying with a
//! SIGKILLed `floe up`.

mod common;
use common::KillOnDrop;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const UP: &str = env!("CARGO_BIN_EXE_floe-up");
const LAUNCH: &str = env!("CARGO_BIN_EXE_floe-launch");

/// The directory of this build's binaries, the four floe processes built into it (by the
/// test harness, once per test process) for the tests that start a stack: `floe up` finds
/// them next to itself.
fn with_processes() -> &'static Path {
    let dir = floe_tests::built_binaries();
    assert_eq!(
        dir,
        Path::new(UP).parent().unwrap(),
        "floe-up in the harness's directory"
    );
    for b in ["floe-sim", "floe-drive", "floe-slam", "floe-policy"] {
        assert!(dir.join(b).exists(), "{b} next to floe-up");
    }
    dir
}

fn unique_ns(tag: &str) -> String {
    format!("tl{}-{tag}", std::process::id())
}

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn speed_flags_out_of_range_are_refused_with_the_range() {
    for bad in ["1e-300", "-1", "0", "1e9", "NaN", "inf", "1000.5"] {
        let o = run(UP, &["--speed", bad, "--headless"]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{bad}: {e}");
        assert!(
            e.contains("must be from 0.001 to 1000 times real time") && e.contains(bad),
            "{bad}: {e}"
        );
        assert!(!e.contains("panicked"), "{bad}: {e}");
    }
}

#[test]
fn launch_file_durations_out_of_range_are_refused_at_check() {
    let d = tempfile::tempdir().unwrap();
    for bad in ["1e-300", "-1", "nan", "1e300"] {
        let f = d.path().join("l.toml");
        std::fs::write(
            &f,
            format!(
                "[launch]\ngrace_period_s = {bad}\n[[process]]\nname = \"a\"\nbinary = \"sh\"\n"
            ),
        )
        .unwrap();
        let o = run(LAUNCH, &["--check", f.to_str().unwrap()]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{bad}: {e}");
        assert!(
            e.contains("l.toml:2:")
                && e.contains("launch.grace_period_s")
                && e.contains("must be from 0.001 to 31536000 seconds"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn bad_launch_files_fail_at_check_with_file_line_and_field() {
    let d = tempfile::tempdir().unwrap();
    let blocker = d.path().join("blocker");
    std::fs::write(&blocker, "").unwrap();
    for (body, needle) in [
        ("env = { \"A=B\" = \"x\" }", "process[0].env.\"A=B\""),
        ("env = { \"\" = \"x\" }", "process[0].env.\"\""),
        ("env = { A = \"x\\u0000\" }", "NUL byte"),
        ("args = [\"\\u0000\"]", "process[0].args[0]"),
    ] {
        let f = d.path().join("l.toml");
        std::fs::write(
            &f,
            format!("[[process]]\nname = \"a\"\nbinary = \"sh\"\n{body}\n"),
        )
        .unwrap();
        let o = run(LAUNCH, &["--check", f.to_str().unwrap()]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{body}: {e}");
        assert!(e.contains("l.toml:4:") && e.contains(needle), "{body}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    let f = d.path().join("log.toml");
    std::fs::write(
        &f,
        format!(
            "[launch]\nlog_dir = \"{}\"\n[[process]]\nname = \"a\"\nbinary = \"sh\"\n",
            blocker.display()
        ),
    )
    .unwrap();
    let o = run(LAUNCH, &["--check", f.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("log.toml:2:") && e.contains("launch.log_dir") && e.contains("not a directory"),
        "{e}"
    );
    // The --log-dir flag is checked the same way, before anything starts.
    let g = d.path().join("ok.toml");
    std::fs::write(&g, "[[process]]\nname = \"a\"\nbinary = \"sh\"\n").unwrap();
    let o = run(
        LAUNCH,
        &["--log-dir", blocker.to_str().unwrap(), g.to_str().unwrap()],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("--log-dir") && e.contains("not a directory"),
        "{e}"
    );
}

#[test]
fn floe_up_refuses_a_bad_policy_or_scenario_before_starting_anything() {
    let d = tempfile::tempdir().unwrap();
    let empty = d.path().join("empty.floepol");
    std::fs::write(&empty, "").unwrap();
    let bad_scenario = d.path().join("bad.toml");
    std::fs::write(&bad_scenario, "name = 3\n").unwrap();
    // A LIDAR that reaches too far: the reader and floe-slam share one table of limits, so
    // floe up refuses it with the file's line and field before starting anything.
    let far = d.path().join("far.toml");
    let text = sim::builtin::toml("paper-case1").unwrap();
    std::fs::write(&far, format!("{text}\n[lidar]\nrange_max = 5000.0\n")).unwrap();
    let ns = unique_ns("precheck");
    for (args, needle) in [
        (
            vec!["--policy", "/nonexistent/x.floepol"],
            "/nonexistent/x.floepol",
        ),
        (vec!["--policy", empty.to_str().unwrap()], "empty.floepol"),
        (
            vec!["--scenario", bad_scenario.to_str().unwrap()],
            "bad.toml:1:",
        ),
        (vec!["--scenario", "no-such-scenario"], "no-such-scenario"),
        (vec!["--scenario", far.to_str().unwrap()], "far.toml:"),
        (vec!["--scenario", far.to_str().unwrap()], "lidar.range_max"),
    ] {
        let t = Instant::now();
        let mut all = vec!["--headless", "--clock", "lockstep", "--ns", &ns];
        all.extend(&args);
        let o = run(UP, &all);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        let lines: Vec<&str> = e.lines().collect();
        assert_eq!(lines.len(), 1, "{args:?}: one line, got {e}");
        assert!(
            lines[0].starts_with("floe up: error: ") && lines[0].contains(needle),
            "{args:?}: {e}"
        );
        assert!(t.elapsed() < Duration::from_secs(10), "{args:?}: at once");
    }
}

#[test]
fn output_lost_to_a_full_device_is_an_error() {
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("l.toml");
    std::fs::write(&f, "[[process]]\nname = \"a\"\nbinary = \"sh\"\n").unwrap();
    for (bin, args) in [
        (LAUNCH, vec!["--print-default"]),
        (LAUNCH, vec!["--check", f.to_str().unwrap()]),
        (LAUNCH, vec!["--help"]),
        (UP, vec!["--help"]),
        (UP, vec!["--version"]),
    ] {
        let o = Command::new(bin)
            .args(&args)
            .stdout(full())
            .output()
            .unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains("cannot write to stdout"), "{args:?}: {e}");
    }
    // The run's table on stderr.
    let o = Command::new(LAUNCH)
        .arg(&f)
        .stdout(Stdio::null())
        .stderr(full())
        .output()
        .unwrap();
    assert_ne!(o.status.code(), Some(0), "the table was lost");

    with_processes();
    let png = d.path().join("up.png");
    let ns = unique_ns("full");
    let o = Command::new(UP)
        .args([
            "--headless",
            "--clock",
            "lockstep",
            "--json",
            "--ns",
            &ns,
            "-o",
        ])
        .arg(&png)
        .stdin(Stdio::null())
        .stdout(full())
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(lines.len(), 1, "{e}");
    assert!(
        lines[0].starts_with("floe up: error: cannot write to stdout"),
        "{e}"
    );
}

/// Every child of `pid` (of any of its threads).
fn children(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    if let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for t in tasks.flatten() {
            if let Ok(c) = std::fs::read_to_string(t.path().join("children")) {
                out.extend(c.split_whitespace().filter_map(|p| p.parse::<u32>().ok()));
            }
        }
    }
    out
}

/// Whether `pid` runs (a zombie nobody reaped yet runs no more).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(") ")
            .is_some_and(|(_, rest)| !rest.starts_with('Z') && !rest.starts_with('X'))
    })
}

fn comm(pid: u32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .unwrap_or_default()
        .trim()
        .to_string()
}

#[test]
fn the_stack_dies_with_a_sigkilled_floe_up() {
    with_processes();
    let d = tempfile::tempdir().unwrap();
    let ns = unique_ns("orphans");
    let mut up = Command::new(UP)
        .args(["--headless", "--speed", "1", "--ns", &ns, "-o"])
        .arg(d.path().join("up.png"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Up: the supervisor starts the sim only once the other three are ready, and the sim
    // publishes scans once it runs.
    let node = shared_types::FloeNode::builder("floe-launch-test")
        .namespace(shared_types::Namespace::new(&ns).unwrap())
        .create()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let stack = loop {
        let kids = children(up.id());
        let names: Vec<String> = kids.iter().map(|&p| comm(p)).collect();
        let scanning = node
            .port_counts(shared_types::Topic::Scan)
            .is_some_and(|c| c.publishers > 0);
        if names.len() == 4 && names.iter().any(|n| n == "floe-sim") && scanning {
            break kids;
        }
        assert!(
            Instant::now() < deadline,
            "the stack did not come up: {names:?}"
        );
        assert!(up.try_wait().unwrap().is_none(), "floe up ended early");
        std::thread::sleep(Duration::from_millis(20));
    };
    let _leftovers = KillOnDrop(stack.clone());
    up.kill().unwrap(); // SIGKILL
    up.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    for pid in stack {
        let name = comm(pid);
        while alive(pid) {
            assert!(
                Instant::now() < deadline,
                "{name} ({pid}) outlived its SIGKILLed supervisor"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// The `VmLck` of `pid` in kB (0 if unreadable).
fn locked_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmLck:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

#[test]
fn mlockall_in_a_launch_file_locks_a_floe_process_memory() {
    let dir = with_processes();
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("l.toml");
    std::fs::write(
        &file,
        format!(
            "[[process]]\nname = \"drive\"\nbinary = \"{}\"\nargs = [\"--ns\", \"{}\"]\nmlockall = true\nrt_required = true\n",
            dir.join("floe-drive").display(),
            unique_ns("mlock")
        ),
    )
    .unwrap();
    let mut launch = Command::new(LAUNCH)
        .arg("--no-color")
        .arg(&file)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let drive = loop {
        let kids = children(launch.id());
        if let Some(&pid) = kids.first()
            && locked_kb(pid) > 0
        {
            break pid;
        }
        assert!(
            Instant::now() < deadline,
            "floe-drive did not lock its memory"
        );
        assert!(
            launch.try_wait().unwrap().is_none(),
            "floe launch ended early"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let _leftovers = KillOnDrop(vec![drive]);
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(launch.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let out = launch.wait_with_output().unwrap();
    let e = stderr(&out);
    assert!(
        e.lines()
            .any(|l| l.starts_with("floe launch: drive: applied mlockall requested")),
        "{e}"
    );
    assert!(!e.contains("mlockall refused"), "{e}");
}

#[test]
fn a_refused_mlockall_is_one_line_and_fatal_only_when_required() {
    let dir = with_processes();
    let drive = dir.join("floe-drive");
    // Without CAP_IPC_LOCK and with no memory to lock, mlockall fails (ENOMEM or EPERM).
    let refused = |required: &str| {
        Command::new("capsh")
            .args(["--drop=cap_ipc_lock", "--", "-c"])
            .arg("ulimit -l 0 && exec \"$0\" --ns \"$1\"")
            .arg(&drive)
            .arg(unique_ns(&format!("nolock{required}")))
            .env("FLOE_MLOCKALL", "1")
            .env("FLOE_RT_REQUIRED", required)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
    };
    let probe = Command::new("capsh")
        .args(["--drop=cap_ipc_lock", "--", "-c", "ulimit -l 0"])
        .status();
    assert!(
        probe.is_ok_and(|s| s.success()),
        "this test needs capsh (libcap2-bin) able to drop CAP_IPC_LOCK"
    );
    let out = refused("1").unwrap().wait_with_output().unwrap();
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(lines.len(), 1, "{e}");
    assert!(
        lines[0].starts_with("floe-drive: error: mlockall refused: ")
            && lines[0].ends_with("(rt_required = true)"),
        "{e}"
    );
    // Not required: a warning, and it runs on.
    let mut child = refused("0").unwrap();
    let _leftovers = KillOnDrop(vec![child.id()]);
    // Kept open until it ends: it may say more.
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    std::io::BufRead::read_line(&mut err, &mut first).unwrap();
    assert!(
        first.starts_with("floe-drive: warning: mlockall refused: ")
            && first.ends_with("runs with its memory unlocked\n"),
        "{first}"
    );
    assert!(child.try_wait().unwrap().is_none(), "it runs on");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let status = child.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert_eq!(status.code(), Some(0), "{status}: {rest}");
}
