//! One error type for every file floe reads (scenarios, launch files): it names the file,
//! the line and column, and the field at fault, on one line. It lives here, beside the
//! other pieces every floe program shares, so that no reader borrows another's.
//!
//! ```
//! use floe_runtime::FileError;
//! let text = "a = 1\nb = \"x\"\n";
//! let e = FileError::at_span("f.toml", text, 10..13, Some("b".into()), "must be a number".into());
//! assert_eq!(e.to_string(), "f.toml:2:5: field `b`: must be a number");
//! ```

/// What went wrong with a file, and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct FileError {
    /// The file (or built-in name) at fault.
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// 1-based column, where known.
    pub column: Option<usize>,
    /// The field at fault, e.g. `obstacle[2].size`.
    pub field: Option<String>,
    pub message: String,
}

/// Line and column (1-based) of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
    (line, col)
}

/// The key written on `line` (1-based), if the line is `key = value`.
fn key_on_line(text: &str, line: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    let (key, _) = l.split_once('=')?;
    let key = key.trim();
    (!key.is_empty() && !key.starts_with('#')).then(|| key.trim_matches('"').to_string())
}

impl FileError {
    fn render(&self) -> String {
        let mut s = self.file.clone();
        if let Some(l) = self.line {
            s.push_str(&format!(":{l}"));
            if let Some(c) = self.column {
                s.push_str(&format!(":{c}"));
            }
        }
        s.push_str(": ");
        if let Some(f) = &self.field {
            s.push_str(&format!("field `{f}`: "));
        }
        s.push_str(&self.message);
        s
    }

    /// An error about the whole file (no position).
    pub fn plain(file: &str, message: impl Into<String>) -> Self {
        Self {
            file: file.to_string(),
            line: None,
            column: None,
            field: None,
            message: message.into(),
        }
    }

    /// An error at a byte span of the file's text.
    pub fn at_span(
        file: &str,
        text: &str,
        span: std::ops::Range<usize>,
        field: Option<String>,
        message: String,
    ) -> Self {
        let (line, column) = line_col(text, span.start);
        Self {
            file: file.to_string(),
            line: Some(line),
            column: Some(column),
            field,
            message,
        }
    }

    /// A TOML parse or type error, located, on one line. The key on the offending line is
    /// named unless the message already names it.
    pub fn from_toml(file: &str, text: &str, e: &toml::de::Error) -> Self {
        let (line, column) = e
            .span()
            .map(|s| line_col(text, s.start))
            .map_or((None, None), |(l, c)| (Some(l), Some(c)));
        let message = e.message().trim().replace('\n', " ");
        let field = line
            .and_then(|l| key_on_line(text, l))
            .filter(|k| !message.contains(&format!("`{k}`")));
        Self {
            file: file.to_string(),
            line,
            column,
            field,
            message,
        }
    }
}
