//! Standard output of floe's programs: [`say!`](crate::say) writes a line, and
//! [`finish`] (called by [`tool_main`](crate::tool_main) and
//! [`process_main`](crate::process_main)) flushes and reports whether everything reached it.
//!
//! A reader that goes away (`floe scenario list | head -1`) ends the output quietly, as for
//! any Unix tool; any other failure (a full disk, `> /dev/full`) is remembered at the first
//! write that fails and reported by [`finish`], so the program says so on stderr and exits
//! non-zero instead of losing its output silently.
//!
//! ```
//! floe_runtime::say!("{} scenarios", 5);
//! floe_runtime::output::print("no newline here\n");
//! assert!(floe_runtime::output::finish().is_ok());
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
