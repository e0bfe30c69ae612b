//! Standard output of floe's programs: [`say!`](crate::say) writes a line, and
//! [`finish`] (called by [`tool_main`](crate::tool_main) and
//! [`process_main`](crate::process_main)) flushes and reports whether everything reached it.
//!
//! A reader that goes away (`floe scenario list | head -1`) ends the output quietly, as for
//! any Unix tool; any other failure (a full disk, `> /dev/full`) is remembered at the first
//! write that fails and reported by [`finish`], so the program says so on stderr and exits
//! non-zero instead of losing its output silently. Programs that rather stop at the first
//! lost line use [`print_stdout`] / [`write_line_to`] (an [`OutputError`] each) and
//! [`parse_args`], which prints clap's help and errors the same checked way.
//!
//! ```
//! floe_runtime::say!("{} scenarios", 5);
//! floe_runtime::output::print("no newline here\n");
//! assert!(floe_runtime::output::finish().is_ok());
//!
//! use floe_runtime::output::write_line_to;
//! let mut out = Vec::new();
//! write_line_to(&mut out, "stdout", "hello").unwrap();
//! assert_eq!(out, b"hello\n");
//! let mut full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
//! let e = write_line_to(&mut full, "stdout", "lost").unwrap_err();
//! assert!(e.to_string().starts_with("cannot write to stdout: "), "{e}");
//! ```

use std::io::{self, Write};
use std::sync::Mutex;

/// The first write error (other than a closed pipe) since the last [`finish`].
static FIRST_ERROR: Mutex<Option<io::Error>> = Mutex::new(None);

/// Writes one line to stdout (use [`say!`](crate::say)).
pub fn write_line(args: std::fmt::Arguments<'_>) {
    let mut out = io::stdout().lock();
    let r = out.write_fmt(args).and_then(|()| out.write_all(b"\n"));
    remember(r);
}

/// Writes `text` to stdout as it is.
pub fn print(text: &str) {
    remember(io::stdout().lock().write_all(text.as_bytes()));
}

fn remember(r: io::Result<()>) {
    keep(r);
}

/// Remembers the outcome of a write to stdout made elsewhere (for [`finish`]); whether it
/// worked, so a writer can stop once the output is gone.
pub fn keep(r: io::Result<()>) -> bool {
    match r {
        Ok(()) => true,
        Err(e) => {
            if e.kind() != io::ErrorKind::BrokenPipe
                && let Ok(mut first) = FIRST_ERROR.lock()
            {
                first.get_or_insert(e);
            }
            false
        }
    }
}

/// Flushes stdout; the first write error since the last call, if any (a closed pipe is no
/// error).
pub fn finish() -> io::Result<()> {
    remember(io::stdout().lock().flush());
    match FIRST_ERROR.lock().map(|mut e| e.take()) {
        Ok(Some(e)) => Err(e),
        _ => Ok(()),
    }
}

/// `println!` for floe's programs: a closed reader ends the output quietly, any other write
/// error is reported at exit ([`output::finish`](crate::output::finish)).
#[macro_export]
macro_rules! say {
    ($($t:tt)*) => {
        $crate::output::write_line(format_args!($($t)*))
    };
}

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
pub fn write_line_to(
    w: &mut dyn Write,
    stream: &'static str,
    text: &str,
) -> Result<(), OutputError> {
    write_text_to(w, stream, text)?;
    write_text_to(w, stream, "\n")
}

/// Writes `text` as it is to `w` and flushes it; a broken pipe is not an error.
pub fn write_text_to(
    w: &mut dyn Write,
    stream: &'static str,
    text: &str,
) -> Result<(), OutputError> {
    match w.write_all(text.as_bytes()).and_then(|()| w.flush()) {
        Err(e) if e.kind() != io::ErrorKind::BrokenPipe => Err(OutputError { stream, cause: e }),
        _ => Ok(()),
    }
}

/// [`write_line_to`] on stdout.
pub fn print_stdout(text: &str) -> Result<(), OutputError> {
    write_line_to(&mut std::io::stdout().lock(), "stdout", text)
}

/// [`write_line_to`] on stderr.
pub fn print_stderr(text: &str) -> Result<(), OutputError> {
    write_line_to(&mut std::io::stderr().lock(), "stderr", text)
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
