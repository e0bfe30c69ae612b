//! `floe`: runs `floe-<sub>` binaries found next to itself or on PATH.

/// `println!` that ends quietly when stdout is closed (`floe ... | head`) instead of panicking.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

use std::os::unix::process::CommandExt;
use std::process::ExitCode;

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
            say!("{}", floe::help_text(&floe::installed_subcommands(&dirs)));
            return ExitCode::SUCCESS;
        }
        "-V" | "--version" => {
            say!("floe {}", env!("CARGO_PKG_VERSION"));
            return ExitCode::SUCCESS;
        }
        _ => {}
    }
    let Some(bin) = floe::find_subcommand(&sub, &dirs) else {
        eprintln!(
            "floe: error: no such command `{sub}` (no floe-{sub} next to floe or on PATH); `floe --help` lists the commands"
        );
        return ExitCode::from(2);
    };
    // exec: the subcommand takes over this process, so signals (Ctrl-C) reach it directly.
    let err = std::process::Command::new(&bin).args(args).exec();
    eprintln!("floe: error: cannot run {}: {err}", bin.display());
    ExitCode::FAILURE
}
