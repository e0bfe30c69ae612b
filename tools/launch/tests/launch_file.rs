//! Launch files that must be refused at `--check`, each error naming file, line and field;
//! and a property test: mutated real launch files never make the parser panic.

use floe_launch::launch_file::{check_log_dir, parse};
use floe_runtime::FileError;
use proptest::prelude::*;

fn err(text: &str) -> FileError {
    parse("l.toml", text, &[]).unwrap_err()
}

/// `text` with one process whose `key = value` line is `line` (line 4 of the file).
fn process_with(line: &str) -> String {
    format!("[[process]]\nname = \"a\"\nbinary = \"sh\"\n{line}\n")
}

#[track_caller]
fn assert_at(e: &FileError, line: usize, field: &str, needle: &str) {
    let s = e.to_string();
    assert!(
        e.file == "l.toml"
            && e.line == Some(line)
            && e.field.as_deref() == Some(field)
            && s.starts_with(&format!("l.toml:{line}:"))
            && s.contains(needle),
        "wanted line {line}, field {field}, {needle:?}: {s}"
    );
}

#[test]
fn bad_environment_keys_and_values_are_refused_with_line_and_field() {
    let e = err(&process_with("env = { \"A=B\" = \"x\" }"));
    assert_at(
        &e,
        4,
        "process[0].env.\"A=B\"",
        "not an environment variable name",
    );
    let e = err(&process_with("env = { \"\" = \"x\" }"));
    assert_at(&e, 4, "process[0].env.\"\"", "non-empty");
    let e = err(&process_with("env = { \"A\\u0000B\" = \"x\" }"));
    assert_at(&e, 4, "process[0].env.\"A\\0B\"", "NUL");
    let e = err(&process_with("env = { A = \"x\\u0000y\" }"));
    assert_at(&e, 4, "process[0].env.\"A\"", "NUL byte");
    // A NUL can also come from a variable, or sit in an argument, a binary or a path.
    let text = format!(
        "[vars]\nv = \"x\\u0000\"\n{}",
        process_with("args = [\"${v}\"]")
    );
    let e = parse("l.toml", &text, &[]).unwrap_err();
    assert_at(&e, 6, "process[0].args[0]", "NUL byte");
    let e = parse(
        "l.toml",
        &process_with("args = [\"-c\", \"${v}\"]"),
        &[("v".into(), "a\0b".into())],
    )
    .unwrap_err();
    assert_at(&e, 4, "process[0].args[1]", "NUL byte");
    let e = err(&process_with("cwd = \"/tmp\\u0000\""));
    assert_at(&e, 4, "process[0].cwd", "NUL byte");
    let e = err("[[process]]\nname = \"a\"\nbinary = \"s\\u0000h\"\n");
    assert_at(&e, 3, "process[0].binary", "NUL byte");
    // A good environment passes.
    let p = parse("l.toml", &process_with("env = { A_1 = \"x=y\" }"), &[]).unwrap();
    assert_eq!(p.processes[0].env, [("A_1".to_string(), "x=y".to_string())]);
}

#[test]
fn a_log_dir_that_cannot_be_written_is_refused_with_line_and_field() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("file");
    std::fs::write(&file, "in the way").unwrap();
    let with_log_dir = |dir: &std::path::Path| {
        format!(
            "[launch]\nlog_dir = \"{}\"\n{}",
            dir.display(),
            process_with("args = []")
        )
    };
    let e = err(&with_log_dir(&file));
    assert_at(&e, 2, "launch.log_dir", "is not a directory");
    let e = err(&with_log_dir(&file.join("sub").join("logs")));
    assert_at(&e, 2, "launch.log_dir", "is not a directory");
    let e = err(&with_log_dir(std::path::Path::new("/proc/self/floe-logs")));
    assert_at(&e, 2, "launch.log_dir", "cannot");
    let e = err(&with_log_dir(std::path::Path::new("")));
    assert_at(&e, 2, "launch.log_dir", "empty");
    // The log file of a process: a directory or a FIFO in its place is refused.
    let logs = d.path().join("logs");
    std::fs::create_dir(&logs).unwrap();
    std::fs::create_dir(logs.join("a.log")).unwrap();
    let e = err(&with_log_dir(&logs));
    assert_at(&e, 2, "launch.log_dir", "a.log is a directory");
    std::fs::remove_dir(logs.join("a.log")).unwrap();
    let fifo = std::process::Command::new("mkfifo")
        .arg(logs.join("a.log"))
        .status()
        .unwrap();
    assert!(fifo.success());
    let e = err(&with_log_dir(&logs));
    assert_at(&e, 2, "launch.log_dir", "a.log is not a regular file");
    std::fs::remove_file(logs.join("a.log")).unwrap();
    std::fs::write(logs.join("a.log"), "old run\n").unwrap();
    assert!(parse("l.toml", &with_log_dir(&logs), &[]).is_ok());
    assert_eq!(
        std::fs::read_to_string(logs.join("a.log")).unwrap(),
        "old run\n",
        "--check leaves an existing log file as it is"
    );
    std::fs::remove_dir_all(&logs).unwrap();
    // A directory to be created, or one that exists, passes, and nothing is created.
    let fresh = d.path().join("a").join("b");
    let p = parse("l.toml", &with_log_dir(&fresh), &[]).unwrap();
    assert_eq!(p.log_dir.as_deref(), Some(fresh.as_path()));
    assert!(!d.path().join("a").exists(), "--check creates nothing");
    assert!(check_log_dir(d.path()).is_ok());
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        1,
        "the probe left nothing"
    );
}

#[test]
fn durations_out_of_range_are_refused_with_line_and_field() {
    for bad in [
        "1e-300",
        "0.0",
        "-1.0",
        "nan",
        "inf",
        "-inf",
        "1e300",
        "31536001.0",
        "0",
    ] {
        for (text, line, field) in [
            (
                format!(
                    "[launch]\ngrace_period_s = {bad}\n{}",
                    process_with("args = []")
                ),
                2,
                "launch.grace_period_s",
            ),
            (
                format!(
                    "[launch]\nterm_timeout_s = {bad}\n{}",
                    process_with("args = []")
                ),
                2,
                "launch.term_timeout_s",
            ),
            (
                process_with(&format!("restart_delay_s = {bad}")),
                4,
                "process[0].restart_delay_s",
            ),
            (
                process_with(&format!("ready_timeout_s = {bad}")),
                4,
                "process[0].ready_timeout_s",
            ),
        ] {
            let e = parse("l.toml", &text, &[]).unwrap_err();
            assert_at(&e, line, field, "must be from 0.001 to 31536000 seconds");
        }
    }
    for good in ["0.001", "2", "31536000.0"] {
        let p = parse(
            "l.toml",
            &process_with(&format!("restart_delay_s = {good}")),
            &[],
        )
        .unwrap();
        assert!(p.processes[0].restart_delay.as_secs_f64() > 0.0);
    }
}

#[test]
fn a_bad_namespace_in_vars_names_its_line() {
    let e = err(&format!(
        "[vars]\nns = \"no/slashes\"\n{}",
        process_with("args = []")
    ));
    assert!(
        e.line == Some(2) && e.field.as_deref() == Some("vars.ns"),
        "{e}"
    );
}

/// The repository's launch files, each process made runnable anywhere (`sh`), so the
/// mutations reach every check after the binary's.
fn real_launch_files() -> Vec<String> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/launch");
    let mut texts: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap())
        .collect();
    assert!(!texts.is_empty(), "no launch files in {dir}");
    for t in &mut texts {
        for b in ["floe-drive", "floe-slam", "floe-policy", "floe-sim"] {
            *t = t.replace(&format!("\"{b}\""), "\"sh\"");
        }
    }
    // And one with every real-time setting, inline table and list included.
    texts.push(
        "[[process]]\nname = \"rt\"\nbinary = \"sh\"\ncpu_affinity = [0, 1]\nsched = { policy = \"fifo\", priority = 20 }\nmlockall = true\nrt_required = true\n[[process]]\nname = \"other\"\nbinary = \"sh\"\nsched = { policy = \"other\" }\ncpu_affinity = [\n  1,\n]\n"
            .to_string(),
    );
    texts
}

/// Replacements a hostile user might type for a value or a key.
const TOKENS: [&str; 20] = [
    "nan",
    "-1",
    "1e300",
    "1e-300",
    "0",
    "\"\"",
    "\"A=B\"",
    "\"\\u0000\"",
    "\"${nope}\"",
    "\"${\"",
    "[",
    "{ \"=\" = \"x\" }",
    "\"/dev/null/x\"",
    "4294967296",
    "\"scan\"",
    "\"drive\"",
    "\"rr\"",
    "1024",
    "[]",
    "{ policy = \"other\", priority = 3 }",
];

#[derive(Debug, Clone)]
enum Edit {
    /// Replace the byte range at this fraction of the text, this long, with a token.
    Token(f64, usize, usize),
    /// Delete a line.
    DeleteLine(f64),
    /// Duplicate a line.
    DuplicateLine(f64),
    /// Replace one character by an arbitrary one.
    Char(f64, char),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (0.0..1.0, 0usize..12, 0..TOKENS.len()).prop_map(|(at, len, t)| Edit::Token(at, len, t)),
        (0.0..1.0).prop_map(Edit::DeleteLine),
        (0.0..1.0).prop_map(Edit::DuplicateLine),
        (0.0..1.0, any::<char>()).prop_map(|(at, c)| Edit::Char(at, c)),
    ]
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, e: &Edit) -> String {
    let at = |f: f64, len: usize| floor_boundary(text, (f * len as f64) as usize);
    match *e {
        Edit::Token(f, n, t) => {
            let a = at(f, text.len());
            let b = floor_boundary(text, a + n);
            format!("{}{}{}", &text[..a], TOKENS[t], &text[b..])
        }
        Edit::Char(f, c) => {
            let a = at(f, text.len());
            let b = text[a..].chars().next().map_or(a, |ch| a + ch.len_utf8());
            format!("{}{c}{}", &text[..a], &text[b..])
        }
        Edit::DeleteLine(f) | Edit::DuplicateLine(f) => {
            let mut lines: Vec<&str> = text.lines().collect();
            let i = ((f * lines.len() as f64) as usize).min(lines.len().saturating_sub(1));
            if matches!(e, Edit::DeleteLine(_)) {
                lines.remove(i);
            } else {
                lines.insert(i, lines[i]);
            }
            lines.join("\n")
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn mutated_launch_files_never_panic_and_errors_carry_file_and_line(
        which in 0usize..8,
        edits in proptest::collection::vec(edit(), 1..5),
        sets in proptest::collection::vec(("[a-z_]{1,6}", ".{0,6}"), 0..3),
    ) {
        let files = real_launch_files();
        let mut text = files[which % files.len()].clone();
        for e in &edits {
            text = apply(&text, e);
        }
        if let Err(e) = parse("mut.toml", &text, &sets) {
            prop_assert_eq!(&e.file, "mut.toml");
            let positioned = e.line.is_some()
                || e.message.contains("nothing to launch")
                // An `ns` from --set is not in the file.
                || sets.iter().any(|(k, _)| k == "ns");
            prop_assert!(positioned, "no line: {} (text: {:?})", e, text);
            prop_assert!(e.to_string().starts_with("mut.toml"), "{}", e);
        }
    }
}

#[test]
fn real_time_settings_are_read() {
    use floe_launch::rt::{Policy, RtSettings, Sched};
    let plan = parse(
        "l.toml",
        &process_with(
            "cpu_affinity = [1, 0]\nsched = { policy = \"fifo\", priority = 99 }\nmlockall = true\nrt_required = true",
        ),
        &[],
    )
    .unwrap();
    assert_eq!(
        plan.processes[0].rt,
        RtSettings {
            cpu_affinity: vec![1, 0],
            sched: Some(Sched {
                policy: Policy::Fifo,
                priority: 99
            }),
            mlockall: true,
            required: true,
        }
    );
    for (line, sched) in [
        (
            "sched = { policy = \"rr\", priority = 1 }",
            Policy::RoundRobin,
        ),
        ("sched = { policy = \"other\" }", Policy::Other),
        (
            "sched = { policy = \"other\", priority = 0 }",
            Policy::Other,
        ),
    ] {
        let plan = parse("l.toml", &process_with(line), &[]).unwrap();
        let rt = &plan.processes[0].rt;
        assert_eq!(rt.sched.map(|s| s.policy), Some(sched), "{line}");
        assert!(!rt.required && !rt.mlockall && rt.cpu_affinity.is_empty());
    }
    // Nothing asked: nothing to apply.
    assert!(
        parse("l.toml", &process_with(""), &[]).unwrap().processes[0]
            .rt
            .is_empty()
    );
    let plan = parse("l.toml", &process_with("cpu_affinity = [1023]"), &[]).unwrap();
    assert_eq!(plan.processes[0].rt.cpu_affinity, [1023]);
}

#[test]
fn bad_real_time_settings_are_refused_with_line_and_field() {
    let e = err(&process_with("cpu_affinity = []"));
    assert_at(&e, 4, "process[0].cpu_affinity", "empty list");
    let e = err(&process_with("cpu_affinity = [0, 1024]"));
    assert_at(
        &e,
        4,
        "process[0].cpu_affinity[1]",
        "CPU 1024 is outside 0..=1023",
    );
    let e = err(&process_with("cpu_affinity = [-1]"));
    assert_at(&e, 4, "process[0].cpu_affinity[0]", "CPU -1 is outside");
    let e = err(&process_with("cpu_affinity = [2, 3, 2]"));
    assert_at(&e, 4, "process[0].cpu_affinity[2]", "CPU 2 is listed twice");
    let e = err(&process_with(
        "sched = { policy = \"deadline\", priority = 5 }",
    ));
    assert_at(
        &e,
        4,
        "process[0].sched.policy",
        "unknown policy \"deadline\" (policies: fifo, rr, other)",
    );
    let e = err(&process_with("sched = { policy = \"fifo\" }"));
    assert_at(&e, 4, "process[0].sched.policy", "needs a priority 1..=99");
    for p in [0, 100, -3] {
        let e = err(&process_with(&format!(
            "sched = {{ policy = \"rr\", priority = {p} }}"
        )));
        assert_at(
            &e,
            4,
            "process[0].sched.priority",
            &format!("priority {p} is outside 1..=99"),
        );
    }
    let e = err(&process_with(
        "sched = { policy = \"other\", priority = 5 }",
    ));
    assert_at(&e, 4, "process[0].sched.priority", "takes no priority");
    // Unknown keys, in the table and beside it, and wrong types.
    for line in [
        "sched = { policy = \"fifo\", priority = 5, nice = 1 }",
        "cpu_afinity = [0]",
        "mlockall = \"yes\"",
        "cpu_affinity = 0",
        "rt_required = 1",
    ] {
        let s = err(&process_with(line)).to_string();
        assert!(s.starts_with("l.toml:4:"), "{line}: {s}");
    }
    // On its own line further down, the line is that one.
    let e = err(&process_with("args = []\ncpu_affinity = [\n  0,\n  0,\n]"));
    assert_at(&e, 7, "process[0].cpu_affinity[1]", "listed twice");
}
