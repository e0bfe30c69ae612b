//! What can go wrong when drawing a picture.

/// Why a picture could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("picture of {width} x {height} pixels is not possible")]
    Size { width: u32, height: u32 },
    #[error("cannot encode the PNG: {0}")]
    Encode(String),
    #[error("cannot draw the picture: {0}")]
    Draw(String),
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

/// Writes `bytes` to `path`, creating its directory.
pub(crate) fn write(path: &std::path::Path, bytes: &[u8]) -> Result<(), VizError> {
    let fail = |source| VizError::Write {
        path: path.display().to_string(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(fail)?;
    }
    std::fs::write(path, bytes).map_err(fail)
}
