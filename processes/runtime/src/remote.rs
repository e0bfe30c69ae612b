//! The tools across the network: `floe topic`, `floe record`, `floe goal` and `floe estop`
//! take `--zenoh ENDPOINT` to reach a remote robot through its Zenoh bridge. Zenoh (and its
//! tokio) is linked into one binary only, `floe-zenoh`, so these tools hand such a command
//! line over to it unchanged: `floe topic list --zenoh tcp/robot:7447` runs
//! `floe-zenoh topic list --zenoh tcp/robot:7447`. The on-robot processes and the local
//! tools stay free of Zenoh.
//!
//! ```
//! use floe_runtime::remote::asks_for_zenoh;
//! let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
//! assert!(asks_for_zenoh(&args(&["floe-topic", "list", "--zenoh", "tcp/robot:7447"])));
//! assert!(asks_for_zenoh(&args(&["floe-goal", "--zenoh=tcp/robot:7447", "1", "2"])));
//! assert!(asks_for_zenoh(&args(&["floe-topic", "list", "--zenoh-config", "tls.json5"])));
//! assert!(!asks_for_zenoh(&args(&["floe-topic", "echo", "scan"])));
//! assert!(!asks_for_zenoh(&args(&["floe-topic", "echo", "--zenohx"])));
//! // after `--`, words are values, not flags
//! assert!(!asks_for_zenoh(&args(&["floe-topic", "echo", "--", "--zenoh"])));
//! ```

use std::os::unix::process::CommandExt;
use std::path::PathBuf;

/// The binary that speaks Zenoh.
pub const ZENOH_BINARY: &str = "floe-zenoh";

/// Whether a command line (program name first) has a `--zenoh` or `--zenoh-config` flag.
pub fn asks_for_zenoh(args: &[String]) -> bool {
    args.iter()
        .skip(1)
        .take_while(|a| *a != "--")
        .any(|a| a.starts_with("--zenoh") && (a.len() == 7 || a[7..].starts_with(['=', '-'])))
}

/// Where `floe-zenoh` is: next to the running binary, else on `PATH`.
pub fn zenoh_binary() -> Option<PathBuf> {
    let own_dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(PathBuf::from));
    let path = std::env::var_os("PATH");
    own_dir
        .into_iter()
        .chain(path.iter().flat_map(std::env::split_paths))
        .map(|d| d.join(ZENOH_BINARY))
        .find(|p| p.is_file())
}

/// If this process's command line asks for `--zenoh`, replaces the process with
/// `floe-zenoh SUBCOMMAND ARGS...` (the same arguments); returns only when it does not ask
/// for it. When `floe-zenoh` cannot be found or started, prints one error line and exits 1.
pub fn forward_to_zenoh(subcommand: &str) {
    let args: Vec<String> = std::env::args().collect();
    if !asks_for_zenoh(&args) {
        return;
    }
    let Some(binary) = zenoh_binary() else {
        eprintln!(
            "floe {subcommand}: error: --zenoh needs {ZENOH_BINARY}, found neither next to this program nor on PATH (cargo build -p floe-zenoh)"
        );
        std::process::exit(1);
    };
    let err = std::process::Command::new(&binary)
        .arg(subcommand)
        .args(&args[1..])
        .exec();
    eprintln!(
        "floe {subcommand}: error: cannot run {}: {err}",
        binary.display()
    );
    std::process::exit(1);
}
