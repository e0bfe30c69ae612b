//! [`read_capped`]: reads a whole file that floe parses (a scenario, a launch file, a policy)
//! with a size cap, so a wrong path (`/dev/zero`, a multi-gigabyte log) is refused with one
//! line instead of filling memory.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("floe-doc-capped-{}", std::process::id()));
//! std::fs::write(&dir, b"0123456789").unwrap();
//! assert_eq!(floe_runtime::read_capped(&dir, 10).unwrap().len(), 10);
//! let e = floe_runtime::read_capped(&dir, 9).unwrap_err();
//! assert_eq!(e.to_string(), "larger than the 9 bytes a file of this kind may have");
//! std::fs::remove_file(&dir).unwrap();
//! ```

use std::io::{self, Read};
use std::path::Path;

/// The contents of `path`, or an error if it holds more than `max_bytes` (read at most
/// `max_bytes + 1`).
pub fn read_capped(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than the {max_bytes} bytes a file of this kind may have"),
        ));
    }
    Ok(bytes)
}
