//! Human-readable output: decoded samples as indented `key: value` lines (as `ros2 topic
//! echo` prints YAML), one field picked by a dotted path, raw bytes as a hex dump.
//!
//! ```
//! use floe_topic::render::{human, pick};
//! use serde_json::json;
//!
//! let v = json!({"header": {"seq": 3}, "ranges": [1.5, null]});
//! assert_eq!(human(&v), "header:\n  seq: 3\nranges: [1.5, inf]\n");
//! assert_eq!(pick(&v, "header.seq"), Some(&json!(3)));
//! assert_eq!(pick(&v, "ranges.0"), Some(&json!(1.5)));
//! assert_eq!(pick(&v, "nope"), None);
//! ```

use serde_json::Value;

/// Arrays longer than this are summarised, not printed, in human output.
pub const MAX_INLINE: usize = 1000;

fn scalar(v: &Value) -> String {
    match v {
        // non-finite floats are `null` in JSON; for floe samples that is `inf` (no return)
        // or NaN, shown as `inf` (the common case: a scan's no-return)
        Value::Null => "inf".to_owned(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn is_scalar(v: &Value) -> bool {
    !matches!(v, Value::Array(_) | Value::Object(_))
}

fn array_line(arr: &[Value]) -> String {
    if arr.len() > MAX_INLINE && arr.iter().all(Value::is_number) {
        let nums = arr.iter().filter_map(Value::as_f64);
        let (lo, hi) = nums.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        let zero = arr.iter().filter(|x| x.as_f64() == Some(0.0)).count();
        return format!(
            "<{} values, min {lo}, max {hi}, {zero} zero; --json or --field to see them all>",
            arr.len()
        );
    }
    let items: Vec<String> = arr.iter().map(scalar).collect();
    format!("[{}]", items.join(", "))
}

fn write(out: &mut String, v: &Value, indent: usize) {
    let pad = "  ".repeat(indent);
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                match x {
                    Value::Object(_) => {
                        out.push_str(&format!("{pad}{k}:\n"));
                        write(out, x, indent + 1);
                    }
                    Value::Array(a) if !a.iter().all(is_scalar) => {
                        out.push_str(&format!("{pad}{k}:\n"));
                        for item in a {
                            out.push_str(&format!("{pad}- "));
                            let mut inner = String::new();
                            write(&mut inner, item, indent + 1);
                            out.push_str(inner.trim_start());
                        }
                    }
                    Value::Array(a) => out.push_str(&format!("{pad}{k}: {}\n", array_line(a))),
                    _ => out.push_str(&format!("{pad}{k}: {}\n", scalar(x))),
                }
            }
        }
        Value::Array(a) => out.push_str(&format!("{pad}{}\n", array_line(a))),
        other => out.push_str(&format!("{pad}{}\n", scalar(other))),
    }
}

/// `v` as indented `key: value` lines.
pub fn human(v: &Value) -> String {
    let mut s = String::new();
    write(&mut s, v, 0);
    s
}

/// The value at a dotted path (`header.stamp_ns`, `ranges`, `ranges.180`).
pub fn pick<'a>(v: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.')
        .filter(|p| !p.is_empty())
        .try_fold(v, |v, key| match v {
            Value::Object(m) => m.get(key),
            Value::Array(a) => key.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        })
}

/// The field names of `v`, dotted, for an error message naming what exists.
pub fn field_names(v: &Value) -> Vec<String> {
    fn walk(v: &Value, prefix: &str, out: &mut Vec<String>) {
        if let Value::Object(m) = v {
            for (k, x) in m {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                walk(x, &name, out);
                out.push(name);
            }
        }
    }
    let mut out = Vec::new();
    walk(v, "", &mut out);
    out.sort();
    out
}

/// A hex dump, 16 bytes a line with offsets.
pub fn hexdump(bytes: &[u8]) -> String {
    let mut s = String::new();
    for (i, line) in bytes.chunks(16).enumerate() {
        let hex: Vec<String> = line.iter().map(|b| format!("{b:02x}")).collect();
        let ascii: String = line
            .iter()
            .map(|b| {
                if b.is_ascii_graphic() {
                    *b as char
                } else {
                    '.'
                }
            })
            .collect();
        s.push_str(&format!("{:08x}  {:<47}  {ascii}\n", i * 16, hex.join(" ")));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn long_arrays_are_summarised() {
        let v = json!({"cells": vec![0; 2000]});
        assert!(human(&v).contains("<2000 values"));
        assert_eq!(
            field_names(&json!({"a": {"b": 1}, "c": 2})),
            ["a", "a.b", "c"]
        );
        assert!(hexdump(&[0x41, 0, 0xff]).starts_with("00000000  41 00 ff"));
    }
}
