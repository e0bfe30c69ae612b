//! Splitting the firmware's output into reply lines, with a length cap and resync.
//!
//! The firmware ends every reply with `\r\n`; [`LineReader`] cuts at `\n` and hands out
//! each line (its `\r` still on, for [`parse_reply`](super::protocol::parse_reply) to
//! drop). A line that outgrows the fixed buffer is reported once, as soon as it does,
//! and the rest of it is skipped up to the next `\n`, where reading resyncs.
//!
//! ```
//! use floe_devices::motor::lines::LineReader;
//!
//! let mut reader = LineReader::<8>::new();
//! let mut lines = Vec::new();
//! for &b in b"OK\r\n0123456789\r\n1 2\r\n" {
//!     if let Some(line) = reader.push(b) {
//!         lines.push(line.map(<[u8]>::to_vec).map_err(|e| e.to_string()));
//!     }
//! }
//! assert_eq!(lines[0], Ok(b"OK\r".to_vec()));
//! assert_eq!(lines[1], Err("reply line longer than 8 bytes, starting \"01234567\"".into()));
//! assert_eq!(lines[2], Ok(b"1 2\r".to_vec()));
//! ```

use super::escape::EscapedBytes;
use super::protocol::ReplyError;

/// The default reply line cap: the longest valid reply (`"L R\r"` with two i64::MIN) is
/// 42 bytes.
pub const REPLY_LINE_CAP: usize = 48;

/// Cuts a byte stream into `\n`-terminated lines of at most `N` bytes.
#[derive(Clone, Debug)]
pub struct LineReader<const N: usize = REPLY_LINE_CAP> {
    buf: [u8; N],
    len: usize,
    /// Inside an over-long line: skip up to the next `\n`.
    skipping: bool,
}

impl<const N: usize> Default for LineReader<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> LineReader<N> {
    /// An empty reader.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            skipping: false,
        }
    }

    /// Forgets any partial line (stale bytes before a new command).
    pub fn clear(&mut self) {
        self.len = 0;
        self.skipping = false;
    }

    /// Takes one byte; at a line end gives the line (without the `\n`), and once per
    /// over-long line gives [`ReplyError::TooLong`].
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], ReplyError>> {
        if byte == b'\n' {
            let len = core::mem::take(&mut self.len);
            if core::mem::take(&mut self.skipping) {
                return None;
            }
            return Some(Ok(self.buf.get(..len).unwrap_or(&[])));
        }
        if self.skipping {
            return None;
        }
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = byte;
                self.len += 1;
                None
            }
            None => {
                self.skipping = true;
                self.len = 0;
                Some(Err(ReplyError::TooLong {
                    cap: N,
                    start: EscapedBytes::new(&self.buf),
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines<const N: usize>(bytes: &[u8]) -> Vec<Result<Vec<u8>, ReplyError>> {
        let mut reader = LineReader::<N>::new();
        let mut out = Vec::new();
        for &b in bytes {
            if let Some(line) = reader.push(b) {
                out.push(line.map(<[u8]>::to_vec));
            }
        }
        out
    }

    #[test]
    fn lines_are_cut_at_newline() {
        assert_eq!(
            lines::<8>(b"OK\r\n\n1 2\r\npartial"),
            vec![Ok(b"OK\r".to_vec()), Ok(vec![]), Ok(b"1 2\r".to_vec())]
        );
    }

    #[test]
    fn a_line_of_exactly_the_cap_fits() {
        assert_eq!(lines::<4>(b"1234\n"), vec![Ok(b"1234".to_vec())]);
    }

    #[test]
    fn an_over_long_line_is_one_error_and_resyncs_at_the_next_newline() {
        let out = lines::<4>(b"123456789abcdef\nOK\n");
        assert_eq!(out.len(), 2);
        assert!(matches!(out[0], Err(ReplyError::TooLong { cap: 4, .. })));
        assert_eq!(out[1], Ok(b"OK".to_vec()));
    }

    #[test]
    fn clear_drops_a_partial_line_and_the_skip() {
        let mut reader = LineReader::<4>::new();
        for &b in b"123456" {
            let _ = reader.push(b);
        }
        reader.clear();
        for &b in b"OK" {
            assert!(reader.push(b).is_none());
        }
        assert_eq!(reader.push(b'\n'), Some(Ok(&b"OK"[..])));
    }
}
