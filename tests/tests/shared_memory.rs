//! Running out of shared memory: a process whose publisher a too small /dev/shm cannot back
//! refuses to start with one line (what it needs, what is free) instead of dying of SIGBUS
//! at its first sample; `floe up` stops cleanly with that line.
//!
//! The small /dev/shm is a tmpfs mounted in a private mount namespace (`unshare -m`, as
//! root, as in CI). Where namespaces are not allowed the check is manual:
//! `sudo unshare -m sh -c 'mount -t tmpfs -o size=1M tmpfs /dev/shm && floe up --headless'`
//! must end with `not enough shared memory for topic floe/default/grid: ...`.

use std::process::Command;

use floe_tests::{bin, temp_dir, unique_ns};

/// Runs `command` with a fresh `size` tmpfs on /dev/shm: exit code and stderr.
fn with_small_shm(size: &str, command: &str) -> (Option<i32>, String) {
    let script = format!("mount -t tmpfs -o size={size} tmpfs /dev/shm && exec {command}");
    let out = Command::new("unshare")
        .args(["-m", "sh", "-c", &script])
        .output()
        .expect("unshare (util-linux) is installed");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_too_small_dev_shm_is_one_clear_line_and_a_clean_stop() {
    let ns = unique_ns("shm");
    let slam = bin("floe-slam");
    let (code, err) = with_small_shm("1M", &format!("{} --ns {ns}", slam.display()));
    assert_eq!(code, Some(1), "floe-slam: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    let wanted =
        format!("not enough shared memory for topic floe/{ns}/grid: its publisher needs about");
    assert!(lines[0].contains(&wanted), "{err}");
    assert!(lines[0].contains("/dev/shm has"), "{err}");

    let dir = temp_dir("shm");
    let up = format!(
        "{} --headless --clock lockstep --ns {ns} -o {}",
        bin("floe-up").display(),
        dir.path().join("p.png").display()
    );
    let (code, err) = with_small_shm("1M", &up);
    assert_eq!(code, Some(1), "floe up: {err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("floe up: error:") && last.contains("not enough shared memory"),
        "{err}"
    );
    assert!(
        !err.contains("SIGBUS") && !err.contains("panicked"),
        "{err}"
    );
    // and with room, the same stack runs its episode
    let (code, err) = with_small_shm("16M", &up);
    assert_eq!(code, Some(0), "floe up with 16 MiB: {err}");
}
