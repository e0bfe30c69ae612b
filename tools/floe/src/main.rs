//! `floe`: runs `floe-<sub>` binaries found next to itself or on PATH.

use std::io::Write as _;
use std::os::unix::process::CommandExt;
use std::process::ExitCode;

/// Prints `text`: a closed reader (`floe --help | head`) ends it quietly, any other write
/// error (`> /dev/full`) is reported with a failure status.
fn say(text: &str) -> ExitCode {
    match writeln!(std::io::stdout().lock(), "{text}") {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("floe: error: cannot write the output: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let own = std::env::current_exe().ok();
    let dirs = floe::search_dirs(own.as_deref(), std::env::var_os("PATH").as_deref());
    let Some(sub) = args.next() else {
        eprintln!("{}", floe::help_text(&floe::installed_subcommands(&dirs)));
        return ExitCode::from(2);
    };
    let sub = sub.to_string_lossy().into_owned();
    match sub.as_str() {
        "-h" | "--help" | "help" => {
            return say(&floe::help_text(&floe::installed_subcommands(&dirs)));
        }
        "-V" | "--version" => return say(&format!("floe {}", env!("CARGO_PKG_VERSION"))),
        _ => {}
    }
    let (bin_sub, first_arg) = match floe::alias(&sub) {
        Some((bin_sub, first)) => (bin_sub.to_string(), Some(first)),
        None => (sub.clone(), None),
    };
    let Some(bin) = floe::find_subcommand(&bin_sub, &dirs) else {
        eprintln!(
            "floe: error: no such command `{sub}` (no floe-{bin_sub} next to floe or on PATH); `floe --help` lists the commands"
        );
        return ExitCode::from(2);
    };
    // exec: the subcommand takes over this process, so signals (Ctrl-C) reach it directly.
    let err = std::process::Command::new(&bin)
        .args(first_arg)
        .args(args)
        .exec();
    eprintln!("floe: error: cannot run {}: {err}", bin.display());
    ExitCode::FAILURE
}
