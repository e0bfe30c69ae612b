//! The `floe` umbrella command: `floe SUB ARGS...` runs the `floe-SUB` binary found next
//! to `floe` itself or on `PATH`, as `cargo` and `iox2` do.
//!
//! ```
//! let subs = floe::known_subcommands();
//! assert!(subs.iter().any(|(name, _)| *name == "scenario"));
//! ```

use std::path::{Path, PathBuf};

/// The subcommands floe ships, with one line each (shown when their binary is found).
pub fn known_subcommands() -> &'static [(&'static str, &'static str)] {
    &[
        (
            "up",
            "the main job: the whole stack on the default scenario with the shipped policy",
        ),
        ("launch", "the supervisor on any launch file"),
        (
            "scenario",
            "list, check, draw and print simulator scenarios",
        ),
        (
            "topic",
            "inspect live topics: list, info, echo, hz, delay, bw",
        ),
        ("record", "record topics to an MCAP file"),
        (
            "view",
            "serve the running stack live to Foxglove (WebSocket), and take goals from it",
        ),
        ("replay", "publish an MCAP recording again"),
        (
            "map",
            "the SLAM-lite grid, the robot and its candidate trajectories as a picture",
        ),
        ("train", "train a DQN or Q-learning policy in-process"),
        (
            "eval",
            "the paper's tables, measured: policies x scenarios x seeds",
        ),
        (
            "bench",
            "the performance figures, side by side with baselines",
        ),
        ("sim", "the simulator process (LIDAR + world)"),
        ("slam", "the SLAM-lite process"),
        ("policy", "the policy process"),
        ("drive", "the motor drive process"),
        ("lidar", "the RPLIDAR driver process"),
        ("goal", "give a running stack its next goal, or clear it"),
        (
            "bridge",
            "a namespace's topics to and from Zenoh, for other machines (runs floe-zenoh bridge)",
        ),
        (
            "zenoh",
            "the Zenoh bridge and the tools across the network (topic, record, goal, estop --zenoh)",
        ),
        (
            "estop",
            "engage or release the latching e-stop of a running stack",
        ),
    ]
}

/// Subcommands that are a subcommand of another binary: `floe bridge ARGS` runs
/// `floe-zenoh bridge ARGS`. Returns the binary's subcommand word and its first argument.
pub fn alias(sub: &str) -> Option<(&'static str, &'static str)> {
    match sub {
        "bridge" => Some(("zenoh", "bridge")),
        _ => None,
    }
}

/// Whether `name` is a sensible subcommand word (no path tricks).
pub fn valid_subcommand(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// Where to look for `floe-SUB`: the directory of the running `floe`, then `PATH`.
pub fn search_dirs(own_exe: Option<&Path>, path_var: Option<&std::ffi::OsStr>) -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(dir) = own_exe.and_then(Path::parent) {
        dirs.push(dir.to_path_buf());
    }
    if let Some(p) = path_var {
        dirs.extend(std::env::split_paths(p));
    }
    dirs
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    p.metadata()
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// The `floe-SUB` binary for `sub`, if one is found in `dirs`.
pub fn find_subcommand(sub: &str, dirs: &[PathBuf]) -> Option<PathBuf> {
    if !valid_subcommand(sub) {
        return None;
    }
    let file = format!("floe-{sub}");
    dirs.iter()
        .map(|d| d.join(&file))
        .find(|p| is_executable(p))
}

/// Every subcommand whose binary exists in `dirs`, sorted, with its summary if known.
pub fn installed_subcommands(dirs: &[PathBuf]) -> Vec<(String, String)> {
    let mut found: Vec<(String, String)> = Vec::new();
    for d in dirs {
        let Ok(entries) = std::fs::read_dir(d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(sub) = name.strip_prefix("floe-") else {
                continue;
            };
            if !valid_subcommand(sub)
                || !is_executable(&e.path())
                || found.iter().any(|(n, _)| n == sub)
            {
                continue;
            }
            let summary = known_subcommands()
                .iter()
                .find(|(n, _)| *n == sub)
                .map_or("", |(_, s)| *s);
            found.push((sub.to_string(), summary.to_string()));
        }
    }
    if found.iter().any(|(n, _)| n == "zenoh") {
        let summary = known_subcommands()
            .iter()
            .find(|(n, _)| *n == "bridge")
            .map_or("", |(_, s)| *s);
        found.push(("bridge".to_string(), summary.to_string()));
    }
    found.sort();
    found
}

/// The text of `floe --help`.
pub fn help_text(installed: &[(String, String)]) -> String {
    let mut s = String::from(
        "floe: a robot navigation stack over iceoryx2 zero-copy shared memory\n\n\
         Usage: floe <COMMAND> [ARGS]...   (runs floe-<COMMAND>)\n\nCommands:\n",
    );
    let w = installed.iter().map(|(n, _)| n.len()).max().unwrap_or(8);
    for (n, summary) in installed {
        s.push_str(&format!("  {n:w$}  {summary}\n"));
    }
    if installed.is_empty() {
        s.push_str("  (no floe-* binaries found next to floe or on PATH)\n");
    }
    s.push_str("\nEvery command takes --help.");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_path_tricks() {
        assert!(!valid_subcommand("../x"));
        assert!(!valid_subcommand(""));
        assert!(valid_subcommand("scenario"));
        assert!(find_subcommand("../bin/sh", &[PathBuf::from("/")]).is_none());
    }

    #[test]
    fn finds_installed_binaries() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("floe-umbrella-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bin = dir.join("floe-scenario");
        std::fs::write(&bin, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::write(dir.join("floe-notexec"), "").unwrap();
        let dirs = vec![dir.clone()];
        assert_eq!(find_subcommand("scenario", &dirs), Some(bin));
        assert_eq!(find_subcommand("notexec", &dirs), None);
        let installed = installed_subcommands(&dirs);
        assert_eq!(installed.len(), 1);
        assert_eq!(alias("bridge"), Some(("zenoh", "bridge")));
        assert_eq!(alias("topic"), None);
        assert!(help_text(&installed).contains("scenario"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
