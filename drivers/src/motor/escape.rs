//! Bytes from the wire, escaped and truncated so that an error message can quote them.
//!
//! An error that says "garbled reply" is of little use; one that quotes the reply is. The
//! quote must not allocate (errors happen on the per-command path) and must not be able to
//! carry terminal control bytes into a log, so it is an escaped copy in a fixed array.
//!
//! ```
//! use floe_devices::motor::escape::EscapedBytes;
//!
//! let quoted = EscapedBytes::new(b"12\x07 3\r");
//! assert_eq!(quoted.to_string(), "\"12\\x07 3\\r\"");
//! let long = EscapedBytes::new(&[b'9'; 100]);
//! assert!(long.is_truncated());
//! ```

use core::fmt;

/// How many escaped characters an [`EscapedBytes`] keeps.
pub const ESCAPED_CAP: usize = 40;

/// An escaped (`\xNN`, `\r`, `\n`, ...), truncated copy of some bytes, for error messages.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct EscapedBytes {
    text: [u8; ESCAPED_CAP],
    len: usize,
    truncated: bool,
}

impl EscapedBytes {
    /// Escapes `bytes`, keeping as many whole escapes as fit in [`ESCAPED_CAP`] characters.
    pub fn new(bytes: &[u8]) -> Self {
        let mut out = Self {
            text: [0; ESCAPED_CAP],
            len: 0,
            truncated: false,
        };
        for &byte in bytes {
            // One byte escapes to at most 4 characters; keep escapes whole, so that a
            // truncated quote never ends in half an escape.
            let escape = byte.escape_ascii();
            let width = escape.len();
            let Some(slot) = out.text.get_mut(out.len..out.len + width) else {
                out.truncated = true;
                break;
            };
            for (dst, src) in slot.iter_mut().zip(escape) {
                *dst = src;
            }
            out.len += width;
        }
        out
    }

    /// The escaped text (printable ASCII only).
    pub fn as_str(&self) -> &str {
        let text = self.text.get(..self.len).unwrap_or(&[]);
        // Only the output of `escape_ascii` is stored, which is ASCII.
        core::str::from_utf8(text).unwrap_or("")
    }

    /// Whether some of the bytes did not fit.
    pub fn is_truncated(&self) -> bool {
        self.truncated
    }
}

impl fmt::Display for EscapedBytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let more = if self.truncated { "..." } else { "" };
        write!(f, "\"{}\"{more}", self.as_str())
    }
}

impl fmt::Debug for EscapedBytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printable_bytes_are_kept_as_they_are() {
        assert_eq!(EscapedBytes::new(b"OK").as_str(), "OK");
        assert!(!EscapedBytes::new(b"OK").is_truncated());
    }

    #[test]
    fn control_and_high_bytes_are_escaped() {
        assert_eq!(
            EscapedBytes::new(b"\r\n\x00\xff").as_str(),
            "\\r\\n\\x00\\xff"
        );
    }

    #[test]
    fn truncation_keeps_whole_escapes() {
        let quoted = EscapedBytes::new(&[0xff; 20]);
        assert!(quoted.is_truncated());
        assert_eq!(quoted.as_str().len(), ESCAPED_CAP);
        let quoted = EscapedBytes::new(b"a\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff");
        // 1 + 9 * 4 = 37 fits, the tenth escape would not.
        assert_eq!(quoted.as_str().len(), 37);
        assert!(quoted.to_string().ends_with("\"..."));
    }
}
