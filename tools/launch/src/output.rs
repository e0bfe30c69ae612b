//! Checked printing for `floe up` and `floe launch`: every line they print goes through
//! here, so output that is lost (a full disk, `> /dev/full`) is an error the command
//! reports and exits non-zero on, instead of a silent success (or the panic of
//! `println!`). A reader that went away (`floe launch --print-default | head`) is no error.
//!
//! ```
//! use floe_launch::output::write_line;
//! let mut out = Vec::new();
//! write_line(&mut out, "stdout", "hello").unwrap();
//! assert_eq!(out, b"hello\n");
//! let mut full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
//! let e = write_line(&mut full, "stdout", "lost").unwrap_err();
//! assert!(e.to_string().starts_with("cannot write to stdout: "), "{e}");
//! ```

use std::io::{ErrorKind, Write};

/// Output that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write to {stream}: {cause}")]
pub struct OutputError {
    /// `stdout`, `stderr` or what else was written to.
    pub stream: &'static str,
    #[source]
    pub cause: std::io::Error,
}

/// Writes `text` and a newline to `w` and flushes it; a broken pipe is not an error.
pub fn write_line(w: &mut dyn Write, stream: &'static str, text: &str) -> Result<(), OutputError> {
    write_text(w, stream, text)?;
    write_text(w, stream, "\n")
}

/// Writes `text` as it is to `w` and flushes it; a broken pipe is not an error.
pub fn write_text(w: &mut dyn Write, stream: &'static str, text: &str) -> Result<(), OutputError> {
    match w.write_all(text.as_bytes()).and_then(|()| w.flush()) {
        Err(e) if e.kind() != ErrorKind::BrokenPipe => Err(OutputError { stream, cause: e }),
        _ => Ok(()),
    }
}

/// [`write_line`] on stdout.
pub fn print_stdout(text: &str) -> Result<(), OutputError> {
    write_line(&mut std::io::stdout().lock(), "stdout", text)
}

/// [`write_line`] on stderr.
pub fn print_stderr(text: &str) -> Result<(), OutputError> {
    write_line(&mut std::io::stderr().lock(), "stderr", text)
}

/// Reports a failure as one line on stderr, if stderr can still take it (the exit status
/// says it either way).
pub fn report_error(command: &str, error: &dyn std::fmt::Display) {
    let _ = writeln!(std::io::stderr().lock(), "{command}: error: {error}");
}

/// Parses the command line as `T::parse()` does, but prints help, version and usage errors
/// through the checked writers: `floe up --help > /dev/full` fails too. On `Err` the
/// message is printed and the command exits with the code returned (0 after help, 2 after a
/// usage error, 1 if even that could not be printed).
pub fn parse_args<T: clap::Parser>(command: &str) -> Result<T, std::process::ExitCode> {
    T::try_parse().map_err(|e| {
        let text = e.render().to_string();
        let text = text.trim_end();
        let written = if e.use_stderr() {
            print_stderr(text)
        } else {
            print_stdout(text)
        };
        match written {
            Ok(()) => std::process::ExitCode::from(e.exit_code().clamp(0, 255) as u8),
            Err(lost) => {
                report_error(command, &lost);
                std::process::ExitCode::FAILURE
            }
        }
    })
}
