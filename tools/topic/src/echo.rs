//! `floe topic echo`: prints samples as they arrive, decoded (as text or JSON lines), one
//! field of them, or their raw bytes.
//!
//! ```
//! use floe_topic::echo::raw_text;
//! assert!(raw_text("Thing", &[1, 2]).starts_with("Thing, 2 bytes:\n"));
//! ```

use base64::Engine as _;
use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::{FloeNode, Header, Namespace};

use crate::cli::TapOpts;
use crate::error::{CommandError, Ending};
use crate::follow::{open_tap, pump};
use crate::render::{field_names, hexdump, human, pick};
use crate::tap::{SampleView, Tap};
use crate::{out, out_line};

/// What `floe topic echo` prints.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EchoOptions {
    /// Stop after this many samples.
    pub count: Option<u64>,
    /// One JSON object per line.
    pub json: bool,
    /// Only this field (a dotted path).
    pub field: Option<String>,
    /// The raw payload bytes.
    pub raw: bool,
}

/// Checks the options against each other.
pub fn check_echo_opts(o: &EchoOptions) -> Result<(), CommandError> {
    if o.count == Some(0) {
        return Err(CommandError::Count);
    }
    if o.raw && o.field.is_some() {
        return Err(CommandError::FieldWithRaw);
    }
    Ok(())
}

/// A raw sample as text: type, size and a hex dump.
pub fn raw_text(type_name: &str, bytes: &[u8]) -> String {
    format!(
        "{type_name}, {} bytes:\n{}---\n",
        bytes.len(),
        hexdump(bytes)
    )
}

/// A raw sample as a JSON line: type, size, decoded header and the bytes in base64.
pub fn raw_json(type_name: &str, header: &Header, bytes: &[u8]) -> Value {
    json!({
        "type": type_name,
        "size": bytes.len(),
        "header": crate::codec::header_json(header),
        "bytes": base64::engine::general_purpose::STANDARD.encode(bytes),
    })
}

/// The part of decoded sample `v` that `--field` asks for (all of it without one).
pub fn select_field(v: Value, field: Option<&str>, type_name: &str) -> Result<Value, CommandError> {
    match field {
        Some(f) => pick(&v, f)
            .cloned()
            .ok_or_else(|| CommandError::NoSuchField {
                field: f.to_owned(),
                type_name: type_name.to_owned(),
                fields: field_names(&v).join(", "),
            }),
        None => Ok(v),
    }
}

/// Prints samples of `tap` until `--count`, `--duration`, Ctrl-C or a closed stdout.
pub fn echo(
    node: &FloeNode,
    ns: Namespace,
    tap_opts: &TapOpts,
    o: &EchoOptions,
    shutdown: &Shutdown,
) -> Result<Ending, CommandError> {
    check_echo_opts(o)?;
    let Some(tap) = open_tap(node, ns, tap_opts, o.raw, shutdown)? else {
        return Ok(Ending::Interrupted);
    };
    echo_tap(tap, tap_opts, o, shutdown)
}

/// Prints the samples of an opened tap (a local one, or a remote one through Zenoh) until
/// `--count`, `--duration`, Ctrl-C or a closed stdout.
pub fn echo_tap(
    mut tap: Box<dyn Tap>,
    tap_opts: &TapOpts,
    o: &EchoOptions,
    shutdown: &Shutdown,
) -> Result<Ending, CommandError> {
    check_echo_opts(o)?;
    let mut printed = 0u64;
    let mut bad_field: Option<CommandError> = None;
    let mut closed = false;
    let type_name = tap.type_name();
    let mut sink = |s: &dyn SampleView, _now: u64| -> bool {
        let ok = if let Some(bytes) = s.bytes() {
            if o.json {
                out_line(&raw_json(&type_name, &s.header(), bytes).to_string())
            } else {
                out(&raw_text(&type_name, bytes))
            }
        } else {
            let Some(v) = s.json() else { return false };
            let v = match select_field(v, o.field.as_deref(), &type_name) {
                Ok(v) => v,
                Err(e) => {
                    bad_field = Some(e);
                    return false;
                }
            };
            if o.json {
                out_line(&v.to_string())
            } else {
                out(&format!("{}---\n", human(&v)))
            }
        };
        if !ok {
            closed = true;
            return false;
        }
        printed += 1;
        o.count.is_none_or(|c| printed < c)
    };
    pump(
        tap.as_mut(),
        tap_opts,
        shutdown,
        None,
        false,
        &mut sink,
        &mut |_| true,
    )?;
    if let Some(e) = bad_field {
        return Err(e);
    }
    if !closed && tap.missed() > 0 {
        eprintln!(
            "floe topic: {} samples printed, {} missed (lost to a full buffer while the tap lagged)",
            printed,
            tap.missed()
        );
    }
    if let Some(count) = o.count
        && printed < count
        && !closed
        && !shutdown.requested()
    {
        return Err(CommandError::TooFewSamples { printed, count });
    }
    Ok(if shutdown.requested() {
        Ending::Interrupted
    } else {
        Ending::Finished
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_are_checked() {
        assert!(check_echo_opts(&EchoOptions::default()).is_ok());
        let zero = EchoOptions {
            count: Some(0),
            ..EchoOptions::default()
        };
        assert!(matches!(check_echo_opts(&zero), Err(CommandError::Count)));
        let both = EchoOptions {
            raw: true,
            field: Some("ranges".into()),
            ..EchoOptions::default()
        };
        assert!(matches!(
            check_echo_opts(&both),
            Err(CommandError::FieldWithRaw)
        ));
    }

    #[test]
    fn fields_are_picked_or_named() {
        let v = json!({"header": {"seq": 3}, "x": 1.5});
        assert_eq!(select_field(v.clone(), None, "T").unwrap(), v);
        assert_eq!(
            select_field(v.clone(), Some("header.seq"), "T").unwrap(),
            json!(3)
        );
        let e = select_field(v, Some("y"), "T").unwrap_err().to_string();
        assert!(e.starts_with("no field \"y\" in T (fields: "), "{e}");
    }

    #[test]
    fn raw_samples_carry_their_bytes() {
        let v = raw_json("T", &Header::default(), &[0xff, 0]);
        assert_eq!(v["size"], 2);
        assert_eq!(v["bytes"], "/wA=");
        assert!(raw_text("T", &[0xff]).ends_with("---\n"));
    }
}
