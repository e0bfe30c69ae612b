//! Bad input, as a user gives it: each is refused with one clear line and a non-zero exit,
//! and nothing is started.

use floe_policy::file::{LoadedPolicy, PolicyFile, TrainingInfo};
use floe_policy::mlp::Mlp;
use floe_tests::{Processes, temp_dir, unique_ns};

/// Runs `floe ARGS`, expects exit 1 (or 2 for flags clap refuses) and one stderr line
/// containing every needle.
fn refused(args: &[&str], needles: &[&str]) {
    let (code, out, err) = Processes::run_to_end("floe", args, &[]);
    assert!(
        matches!(code, Some(1) | Some(2)),
        "{args:?}: exit {code:?}\nstdout {out}\nstderr {err}"
    );
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty(), "{args:?}: no error line");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    let first = lines[0];
    for n in needles {
        assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
    }
    if code == Some(1) {
        assert_eq!(lines.len(), 1, "{args:?}: one line, got: {err}");
        assert!(first.contains("error"), "{first}");
    }
}

fn valid_policy_bytes() -> Vec<u8> {
    let training = TrainingInfo {
        seed: 1,
        episodes: 1,
        env_steps: 1,
        scenarios: vec!["paper-case1".into()],
    };
    PolicyFile::new(
        LoadedPolicy::Dqn(Mlp::new_seeded(1)),
        Default::default(),
        training,
        "test",
    )
    .to_bytes()
    .unwrap()
}

#[test]
fn malformed_scenario_files_are_refused_by_every_command() {
    let dir = temp_dir("scn");
    let cases = [
        (
            "types.toml",
            "name = \"x\"\n[world]\nsize = \"big\"\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [2.0, 2.0]\n",
            ":3:",
        ),
        ("unknown.toml", "name = \"x\"\nwind = 3\n", ":2:"),
        (
            "negative.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n[[obstacle]]\ncenter = [2.5, 2.5]\nsize = [-1.0, 1.0]\n",
            "obstacle[0].size",
        ),
        (
            "inside.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [2.5, 2.5]\n[goal]\nposition = [4.0, 4.0]\n[[obstacle]]\ncenter = [2.5, 2.5]\nsize = [1.0, 1.0]\n",
            "start.position",
        ),
        (
            "outside.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [9.0, 4.0]\n",
            "goal.position",
        ),
        (
            "nan.toml",
            "name = \"x\"\n[world]\nsize = [5.0, nan]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n",
            "world.size",
        ),
        // One table of limits for the reader and the processes: what one refuses, all do.
        (
            "far-lidar.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n[lidar]\nrange_max = 3e38\n",
            "must be from 0 (exclusive) to 1000 m",
        ),
        // Every accepted episode ends: a bounded dt and length.
        (
            "tiny-dt.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n[episode]\ndt = 1e-30\n",
            "episode.dt",
        ),
        (
            "endless.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n[episode]\ndt = 0.001\nmax_sim_seconds = 80000.0\n",
            "ticks an episode",
        ),
        (
            "far-obstacle.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n[[obstacle]]\ncenter = [900.0, 1.0]\nsize = [1900.0, 1.0]\n",
            "obstacle[0].center",
        ),
        (
            "person-on-start.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [4.0, 4.0]\n[[person]]\nroute = [[1.1, 1.0], [1.1, 4.0]]\nspeed = 0.5\nstart_phase = 0.0\n",
            "person[0] starts on the robot",
        ),
        (
            "start-is-goal.toml",
            "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [1.0, 1.0]\n",
            "within the goal tolerance",
        ),
        (
            "huge-tolerance.toml",
            "name = \"x\"\n[world]\nsize = [50.0, 50.0]\n[start]\nposition = [1.0, 1.0]\n[goal]\nposition = [40.0, 40.0]\ntolerance = 100.0\n",
            "goal.tolerance",
        ),
    ];
    let ns = unique_ns("scn");
    for (file, text, needle) in cases {
        let f = dir.path().join(file);
        std::fs::write(&f, text).unwrap();
        let path = f.to_str().unwrap();
        refused(&["scenario", "check", path], &[file, needle]);
        refused(&["sim", "--ns", &ns, "--scenario", path], &[file, needle]);
        refused(&["slam", "--ns", &ns, "--scenario", path], &[file, needle]);
        refused(
            &["up", "--headless", "--ns", &ns, "--scenario", path],
            &[file, needle],
        );
    }
    refused(
        &["scenario", "check", "paper-case9"],
        &["paper-case9", "paper-case1"],
    );
    refused(
        &["up", "--headless", "--ns", &ns, "--scenario", "nowhere"],
        &["nowhere"],
    );
}

#[test]
fn malformed_policy_files_are_refused() {
    let dir = temp_dir("pol");
    let good = valid_policy_bytes();
    let mut wrong_layout = good.clone();
    let at = wrong_layout
        .windows(11)
        .position(|w| w == b"floe-obs-v1")
        .expect("layout in the header");
    wrong_layout[at + 10] = b'0';
    let mut nan = good.clone();
    // Overwrite the first weight (just after the JSON header) with NaN, then fix the checksum.
    let header_len = u32::from_le_bytes(nan[8..12].try_into().unwrap()) as usize;
    let w0 = 12 + header_len;
    nan[w0..w0 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let body = nan.len() - 8;
    let sum = floe_policy::file::fnv1a64(&nan[..body]);
    nan[body..].copy_from_slice(&sum.to_le_bytes());
    let mut short_payload = good[..good.len() - 8 - 400].to_vec();
    let sum = floe_policy::file::fnv1a64(&short_payload);
    short_payload.extend_from_slice(&sum.to_le_bytes());
    let cases: [(&str, Vec<u8>, &str); 6] = [
        (
            "truncated.floepol",
            good[..good.len() / 2].to_vec(),
            "truncated",
        ),
        ("magic.floepol", b"NOTAPOLICY".to_vec(), "magic"),
        ("layout.floepol", wrong_layout, "floe-obs-v0"),
        ("nan.floepol", nan, "NaN"),
        ("sizes.floepol", short_payload, "payload"),
        ("empty.floepol", Vec::new(), "empty.floepol"),
    ];
    let ns = unique_ns("pol");
    for (file, bytes, needle) in cases {
        let f = dir.path().join(file);
        std::fs::write(&f, &bytes).unwrap();
        let path = f.to_str().unwrap();
        refused(&["policy", "--ns", &ns, "--policy", path], &[file]);
        let (_, _, err) =
            Processes::run_to_end("floe", &["policy", "--ns", &ns, "--policy", path], &[]);
        assert!(
            err.to_lowercase().contains(&needle.to_lowercase()),
            "{file}: {needle:?} not in {err}"
        );
    }
    refused(
        &["policy", "--ns", &ns, "--policy", "/no/such/file.floepol"],
        &["/no/such/file.floepol"],
    );
}

#[test]
fn bad_flags_and_names_are_refused() {
    let ns = unique_ns("flags");
    refused(
        &["sim", "--ns", &ns, "--clock", "sometimes"],
        &["sometimes"],
    );
    refused(
        &["sim", "--ns", &ns, "--speed=-3", "--no-wait-ready"],
        &["--speed"],
    );
    refused(&["sim", "--ns", "bad namespace!"], &["namespace"]);
    refused(
        &["drive", "--ns", &ns, "--watchdog-timeout", "nan"],
        &["watchdog"],
    );
    refused(
        &["policy", "--ns", &ns, "--shield-threshold", "7"],
        &["shield-threshold"],
    );
    refused(&["slam", "--ns", &ns, "--grid-every", "0"], &["grid-every"]);
    let dir = temp_dir("bad-curve");
    let curve = dir.path().join("x.curve.csv");
    std::fs::write(
        &curve,
        "episode,scenario,outcome,steps,return,epsilon,mean_return_100,success_rate_100,env_steps,updates,wall_s\n\
         1,paper-case1,goal,10,1.0,0.9,1.0,1.0,10,0,0.1\n\
         2,paper-case1,goal,10,1.0,NaN,1.0,1.0,20,0,0.2\n",
    )
    .unwrap();
    let curve = curve.display().to_string();
    refused(
        &["train", "--algo", "dqn", "--redraw-curve", &curve],
        &[&format!("{curve}:3: epsilon")],
    );
    refused(
        &["train", "--algo", "dqn", "--redraw-curve", "/no/such.csv"],
        &["/no/such.csv"],
    );
    let seeds = dir.path().join("seeds.txt");
    std::fs::write(&seeds, "0, 1\n2 two\n").unwrap();
    let seeds = seeds.display().to_string();
    refused(
        &["eval", "--seeds-file", &seeds, "--policies", "dwa"],
        &[&format!("{seeds}:2: cannot read seed \"two\"")],
    );
    refused(
        &["eval", "--seeds-file", &seeds, "--episodes", "3"],
        &["--episodes"],
    );
    refused(
        &["launch", "/no/such/launch.toml"],
        &["/no/such/launch.toml"],
    );
    refused(&["launch", "x.toml", "--set", "novalue"], &["key=value"]);
    refused(&["up", "--speed", "0", "--headless"], &["--speed"]);
    refused(&["no-such-command"], &["no-such-command"]);
    // the robot's drivers, the emulator and floe goal
    refused(&["lidar", "--ns", &ns, "--baud", "12"], &["--baud"]);
    refused(&["lidar", "--ns", &ns, "--mode", "turbo"], &["turbo"]);
    refused(
        &["lidar", "--ns", &ns, "--min-quality", "64"],
        &["--min-quality"],
    );
    refused(
        &["lidar", "--ns", &ns, "--range-min", "-1"],
        &["--range-min"],
    );
    refused(
        &[
            "lidar",
            "--ns",
            &ns,
            "--range-min",
            "5",
            "--range-max",
            "2",
            "--port",
            "/dev/null",
        ],
        &["--range-min (5 m) must be below --range-max (2 m)"],
    );
    refused(&["drive", "--ns", &ns, "--motors", "usb"], &["serial:PATH"]);
    refused(
        &["drive", "--ns", &ns, "--motors", "serial:/dev/x,baud=fast"],
        &["baud"],
    );
    refused(
        &[
            "sim",
            "--ns",
            &ns,
            "--emulate",
            "/tmp/x",
            "--fault",
            "lidar-melt@1",
        ],
        &["unknown fault"],
    );
    refused(
        &["sim", "--ns", &ns, "--fault", "lidar-close@1+2"],
        &["--emulate"],
    );
    refused(
        &[
            "sim",
            "--ns",
            &ns,
            "--emulate",
            "/tmp/x",
            "--fault",
            "motor-silent@1",
        ],
        &["needs a duration"],
    );
    refused(&["goal", "--ns", &ns, "inf", "1"], &["not finite"]);
    refused(&["goal", "--ns", &ns, "1"], &["<Y>"]);
    refused(&["goal", "--ns", &ns, "1", "2", "--clear"], &["--clear"]);
    // the live view
    refused(&["view", "--ns", &ns, "--bind", "localhost"], &["--bind"]);
    refused(&["view", "--ns", &ns, "--grid-hz", "0"], &["--grid-hz"]);
    refused(
        &["view", "--ns", &ns, "--max-goal-hz", "nan"],
        &["--max-goal-hz"],
    );
    refused(&["view", "--ns", &ns, "scna"], &["scna"]);
    refused(
        &["view", "--ns", &ns, "--scenario", "/no/such/room.toml"],
        &["/no/such/room.toml"],
    );
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = busy.local_addr().unwrap().to_string();
    refused(
        &["view", "--ns", &ns, "--bind", &addr, "--duration", "5"],
        &["cannot serve on", &addr],
    );
    refused(&["up", "--view", "8765", "--headless"], &["--view"]);
    // the Zenoh bridge and the tools across the network
    refused(&["bridge", "--ns", &ns, "--rate", "lidar=3"], &["lidar"]);
    refused(
        &["bridge", "--ns", &ns, "--rate", "grid=0"],
        &["grid", "0.01"],
    );
    refused(&["bridge", "--ns", &ns, "--rate", "grid"], &["TOPIC=HZ"]);
    refused(
        &["bridge", "--ns", &ns, "--max-import-hz", "0"],
        &["--max-import-hz"],
    );
    refused(&["bridge", "--ns", &ns, "--poll-ms", "500"], &["--poll-ms"]);
    refused(
        &["bridge", "--ns", &ns, "--mirror", "bad ns!"],
        &["namespace"],
    );
    refused(
        &[
            "bridge",
            "--ns",
            &ns,
            "--mirror",
            &ns,
            "--listen",
            "tcp/127.0.0.1:0",
        ],
        &["--mirror"],
    );
    refused(
        &["bridge", "--ns", &ns, "--zenoh-config", "/no/such.json5"],
        &["/no/such.json5"],
    );
    let dir = temp_dir("bad-zenoh");
    let config = dir.path().join("zenoh.json5");
    std::fs::write(&config, "{ mode: \"peer\", listen: ").unwrap();
    let config = config.display().to_string();
    refused(
        &["bridge", "--ns", &ns, "--zenoh-config", &config],
        &[&config],
    );
    refused(
        &["bridge", "--ns", &ns, "--connect", "nonsense"],
        &["nonsense"],
    );
    refused(
        &[
            "bridge",
            "--ns",
            &ns,
            "--listen",
            &format!("tcp/{addr}"),
            "--duration",
            "5",
        ],
        &["cannot open the Zenoh session"],
    );
    refused(&["topic", "list", "--zenoh", "nonsense"], &["nonsense"]);
    refused(
        &["topic", "info", "scan", "--zenoh", "tcp/127.0.0.1:1"],
        &["floe topic list --zenoh"],
    );
    refused(
        &["topic", "echo", "scna", "--zenoh", "tcp/127.0.0.1:1"],
        &["scna"],
    );
    refused(
        &["topic", "list", "--rate", "--zenoh", "tcp/127.0.0.1:1"],
        &["--rate"],
    );
    refused(
        &[
            "goal",
            "--zenoh",
            "tcp/127.0.0.1:1",
            "--ns",
            &ns,
            "nan",
            "1",
        ],
        &["not finite"],
    );
    refused(
        &["estop", "--zenoh", "tcp/127.0.0.1:1", "--ns", &ns, "maybe"],
        &["maybe"],
    );
}

/// Every duration, interval and speed flag is read by one bounded parser: absurd, negative
/// and non-numbers are refused with the flag and its range, and nothing panics.
#[test]
fn durations_intervals_and_speeds_out_of_range_are_refused_with_their_range() {
    let ns = unique_ns("ranges");
    let ns = ns.as_str();
    let cases: &[&[&str]] = &[
        &["sim", "--ns", ns, "--ready-timeout", "1e300"],
        &["sim", "--ns", ns, "--stall-timeout", "NaN"],
        &["sim", "--ns", ns, "--speed", "1e-300"],
        &["sim", "--ns", ns, "--speed", "1e9"],
        &["sim", "--ns", ns, "--speed", "-1"],
        &["topic", "--ns", ns, "hz", "scan", "--interval", "1e300"],
        &["topic", "--ns", ns, "delay", "scan", "--interval", "-2"],
        &["topic", "--ns", ns, "echo", "scan", "--duration", "1e300"],
        &["topic", "--ns", ns, "echo", "scan", "--poll-ms", "1e300"],
        &[
            "topic",
            "--ns",
            ns,
            "list",
            "--rate",
            "--rate-window",
            "inf",
        ],
        &["map", "--ns", ns, "--timeout", "1e300"],
        &["map", "--ns", ns, "--interval", "-0.5"],
        &["estop", "on", "--ns", ns, "--hold", "1e300"],
    ];
    for args in cases {
        let flag = args.iter().rev().nth(1).unwrap();
        let (code, out, err) = Processes::run_to_end("floe", args, &[]);
        assert_eq!(
            code,
            Some(2),
            "{args:?}: exit {code:?}\nstdout {out}\nstderr {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(
            err.contains(flag) && err.contains("must be from"),
            "{args:?}: {err}"
        );
    }
}

/// Output that cannot be written (a full device) is an error line and a failure, not a
/// silent success; a reader that goes away (`| head`) is no error.
#[test]
fn output_to_a_full_device_fails_with_one_line() {
    let ns = unique_ns("full");
    let cases: &[&[&str]] = &[
        &["scenario", "print", "paper-case1"],
        &["scenario", "list"],
        &["scenario", "check", "paper-case1", "--json"],
        &["--version"],
        &["topic", "--ns", &ns, "list", "--json"],
    ];
    for args in cases {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = std::process::Command::new(floe_tests::bin("floe"))
            .args(*args)
            .stdout(full)
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(
            lines[0].contains("cannot write the output"),
            "{args:?}: {err}"
        );
    }
    // a closed pipe ends the output quietly
    let mut child = std::process::Command::new(floe_tests::bin("floe"))
        .args(["scenario", "list"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{:?}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A goal no route reaches: `floe scenario check`, `floe eval` and `floe up` all refuse it
/// (up does not run it to its timeout).
#[test]
fn an_unreachable_goal_is_refused_by_check_eval_and_up() {
    let dir = temp_dir("noroute");
    let f = dir.path().join("walled.toml");
    // a wall across the whole room between start and goal
    std::fs::write(
        &f,
        "name = \"walled\"\n[world]\nsize = [6.0, 4.0]\n[start]\nposition = [1.0, 2.0]\n[goal]\nposition = [5.0, 2.0]\n[[obstacle]]\ncenter = [3.0, 2.0]\nsize = [0.4, 4.0]\n",
    )
    .unwrap();
    let path = f.to_str().unwrap();
    let ns = unique_ns("noroute");
    refused(&["scenario", "check", path], &["no collision-free route"]);
    refused(
        &["up", "--headless", "--ns", &ns, "--scenario", path],
        &["no collision-free route"],
    );
    let out = dir.path().join("eval");
    refused(
        &[
            "eval",
            "--scenarios",
            path,
            "--policies",
            "dwa",
            "--episodes",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        &["no feasible route"],
    );
}
