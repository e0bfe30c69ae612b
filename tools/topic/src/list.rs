//! `floe topic list`: every floe topic of a namespace (or of all of them) with its type, size,
//! publishers and subscribers, optionally its measured rate; as a table or a JSON array.
//!
//! ```
//! use floe_topic::list::table;
//! let rows = vec![vec!["scan".to_owned(), "LaserScan".to_owned()]];
//! assert_eq!(table(&["TOPIC", "TYPE"], &rows), "TOPIC  TYPE\nscan   LaserScan\n");
//! ```

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::{FloeNode, Namespace, ServiceInfo, ServicePath, Topic, monotonic_ns};

use crate::error::CommandError;
use crate::stats::Arrivals;
use crate::tap::{self, Tap};
use crate::{out, out_line};

/// What `floe topic list` shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ListOptions {
    /// Every namespace, with a NAMESPACE column.
    pub all_ns: bool,
    /// Measure each topic's rate over this many seconds (`--rate`).
    pub rate_window: Option<f64>,
    /// A JSON array instead of a table.
    pub json: bool,
}

/// The topic of `s` if this build knows both its name and its type.
pub fn known_type(s: &ServiceInfo) -> Option<Topic> {
    s.topic
        .parse::<Topic>()
        .ok()
        .filter(|t| t.type_name() == s.type_name)
}

/// Lists the topics of `ns` (every namespace with `all_ns`) and prints them.
pub fn list(
    node: &FloeNode,
    ns: Namespace,
    o: &ListOptions,
    shutdown: &Shutdown,
) -> Result<(), CommandError> {
    let services = node.list_services((!o.all_ns).then_some(&ns))?;
    let rates = match o.rate_window {
        Some(w) if !services.is_empty() => measure_rates(node, &services, w, shutdown)?,
        _ => vec![None; services.len()],
    };
    if o.json {
        out_line(&list_json(&services, &rates, o.rate_window.is_some()).to_string());
        return Ok(());
    }
    if services.is_empty() {
        let others: Vec<String> = if o.all_ns {
            Vec::new()
        } else {
            node.list_services(None)?
                .into_iter()
                .map(|s| s.namespace)
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect()
        };
        out_line(&nothing_running(ns, o.all_ns, &others));
        return Ok(());
    }
    let (header, rows) = list_rows(&services, &rates, o);
    out(&table(&header, &rows));
    Ok(())
}

/// The JSON array of `floe topic list --json`; `rate_hz` only when rates were measured.
pub fn list_json(services: &[ServiceInfo], rates: &[Option<f64>], with_rates: bool) -> Value {
    let arr = services
        .iter()
        .zip(rates)
        .map(|(s, r)| {
            let mut v = json!({
                "namespace": s.namespace,
                "topic": s.topic,
                "type": s.type_name,
                "known": known_type(s).is_some(),
                "payload_size": s.payload_size,
                "publishers": s.ports.map(|p| p.publishers),
                "subscribers": s.ports.map(|p| p.subscribers),
                "nodes": s.nodes,
            });
            if with_rates {
                v["rate_hz"] = r.map_or(Value::Null, Value::from);
            }
            v
        })
        .collect();
    Value::Array(arr)
}

/// What `list` prints when it finds no topic: where else topics run (`others`: the
/// namespaces that have some), if anywhere.
pub fn nothing_running(ns: Namespace, all_ns: bool, others: &[String]) -> String {
    if all_ns {
        "no floe topics in any namespace: no floe stack is running".to_owned()
    } else if others.is_empty() {
        format!(
            "no floe topics in namespace \"{ns}\": nothing is running (no floe stack runs in any namespace)"
        )
    } else {
        format!(
            "no floe topics in namespace \"{ns}\": nothing is running there (namespaces with topics: {}; pass --ns or --all-ns)",
            others.join(", ")
        )
    }
}

/// The header and rows of the table: `[NAMESPACE] TOPIC TYPE SIZE PUB SUB [RATE]`.
pub fn list_rows(
    services: &[ServiceInfo],
    rates: &[Option<f64>],
    o: &ListOptions,
) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let mut header = vec![];
    if o.all_ns {
        header.push("NAMESPACE");
    }
    header.extend(["TOPIC", "TYPE", "SIZE", "PUB", "SUB"]);
    if o.rate_window.is_some() {
        header.push("RATE");
    }
    let rows = services
        .iter()
        .zip(rates)
        .map(|(s, r)| {
            let mut row = vec![];
            if o.all_ns {
                row.push(s.namespace.clone());
            }
            let ty = if known_type(s).is_some() {
                s.type_name.clone()
            } else {
                format!("{} (unknown to this build)", s.type_name)
            };
            row.push(s.topic.clone());
            row.push(ty);
            row.push(format!("{} B", s.payload_size));
            row.push(s.ports.map_or("?".into(), |p| p.publishers.to_string()));
            row.push(s.ports.map_or("?".into(), |p| p.subscribers.to_string()));
            if o.rate_window.is_some() {
                row.push(r.map_or("-".into(), |hz| format!("{hz:.1} Hz")));
            }
            row
        })
        .collect();
    (header, rows)
}

/// A borderless table: left-aligned columns two spaces apart, no trailing spaces, one
/// line per row after the header.
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut t = comfy_table::Table::new();
    t.load_style(comfy_table::presets::NOTHING)
        .set_header(header.to_vec())
        .add_rows(rows.iter());
    for column in t.column_iter_mut() {
        // Two spaces between columns, none before the first.
        column.set_padding((0, 2));
    }
    let mut s = t.trim_fmt();
    s.push('\n');
    s
}

/// Taps every listed topic for `window_s` and returns each one's rate (`None`: fewer than two
/// samples, or a type unknown to this build).
pub fn measure_rates(
    node: &FloeNode,
    services: &[ServiceInfo],
    window_s: f64,
    shutdown: &Shutdown,
) -> Result<Vec<Option<f64>>, CommandError> {
    if !(window_s.is_finite() && window_s > 0.0 && window_s <= 3600.0) {
        return Err(CommandError::RateWindow(window_s));
    }
    type RateTap = (Box<dyn Tap>, Arrivals, bool);
    let mut taps: Vec<Option<RateTap>> = services
        .iter()
        .map(|s| {
            let topic = known_type(s)?;
            let ns = Namespace::new(&s.namespace).ok()?;
            let t = tap::open_typed(node, ServicePath { ns, topic }, true).ok()?;
            Some((t, Arrivals::new(100_000), true))
        })
        .collect();
    let end = Instant::now() + Duration::from_secs_f64(window_s);
    while Instant::now() < end && !shutdown.requested() {
        for (t, a, first) in taps.iter_mut().flatten() {
            let now = monotonic_ns();
            let n = t.drain(&mut |_| a.push(now, 0))?;
            if n > 0 && std::mem::take(first) {
                // the first batch may hold the topic's history (samples published before
                // the tap connected): only its newest sample is a fresh arrival
                *a = Arrivals::new(100_000);
                a.push(now, 0);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(taps
        .iter()
        .map(|t| t.as_ref().and_then(|(_, a, _)| a.rate()).map(|r| r.rate_hz))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::PortCounts;

    fn service(ns: &str, topic: &str, type_name: &str, ports: Option<PortCounts>) -> ServiceInfo {
        ServiceInfo {
            namespace: ns.into(),
            topic: topic.into(),
            type_name: type_name.into(),
            payload_size: 48,
            nodes: 2,
            ports,
        }
    }

    /// The table the tool printed before it used comfy-table, for comparison.
    fn padded(rows: &[Vec<String>]) -> String {
        let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
        let widths: Vec<usize> = (0..cols)
            .map(|c| {
                rows.iter()
                    .filter_map(|r| r.get(c))
                    .map(String::len)
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let mut s = String::new();
        for r in rows {
            let line: Vec<String> = r
                .iter()
                .enumerate()
                .map(|(c, x)| format!("{x:w$}", w = widths[c]))
                .collect();
            s.push_str(line.join("  ").trim_end());
            s.push('\n');
        }
        s
    }

    #[test]
    fn rows_mark_unknown_types_and_missing_counts() {
        let wheel = Topic::WheelCommand;
        let services = [
            service(
                "lab",
                wheel.name(),
                wheel.type_name(),
                Some(PortCounts {
                    publishers: 1,
                    subscribers: 3,
                }),
            ),
            service("lab", "mystery", "Mystery", None),
        ];
        let o = ListOptions {
            all_ns: true,
            rate_window: Some(1.0),
            json: false,
        };
        let (header, rows) = list_rows(&services, &[Some(9.96), None], &o);
        assert_eq!(
            header,
            ["NAMESPACE", "TOPIC", "TYPE", "SIZE", "PUB", "SUB", "RATE"]
        );
        assert_eq!(
            rows[0][1..],
            ["wheel_cmd", wheel.type_name(), "48 B", "1", "3", "10.0 Hz"]
        );
        assert_eq!(
            rows[1][1..],
            [
                "mystery",
                "Mystery (unknown to this build)",
                "48 B",
                "?",
                "?",
                "-"
            ]
        );
    }

    #[test]
    fn the_table_is_the_padded_one() {
        let wheel = Topic::WheelCommand;
        let services = [
            service(
                "a",
                wheel.name(),
                wheel.type_name(),
                Some(PortCounts {
                    publishers: 1,
                    subscribers: 12,
                }),
            ),
            service("a", "scan_with_a_long_name", "X", None),
        ];
        for all_ns in [false, true] {
            let o = ListOptions {
                all_ns,
                rate_window: None,
                json: false,
            };
            let (header, rows) = list_rows(&services, &[None, None], &o);
            let mut all = vec![header.iter().map(|h| h.to_string()).collect::<Vec<_>>()];
            all.extend(rows.iter().cloned());
            assert_eq!(table(&header, &rows), padded(&all));
        }
    }

    #[test]
    fn json_has_rates_only_when_measured() {
        let services = [service("a", "scan", "T", None)];
        let v = list_json(&services, &[None], false);
        assert!(v[0].get("rate_hz").is_none());
        assert_eq!(v[0]["known"], false);
        assert_eq!(v[0]["publishers"], Value::Null);
        let v = list_json(&services, &[Some(2.0)], true);
        assert_eq!(v[0]["rate_hz"], 2.0);
    }

    #[test]
    fn nothing_running_says_where_topics_are() {
        let ns = Namespace::new("lab").unwrap();
        assert!(nothing_running(ns, true, &[]).contains("any namespace"));
        assert!(nothing_running(ns, false, &[]).ends_with("(no floe stack runs in any namespace)"));
        let m = nothing_running(ns, false, &["a".into(), "b".into()]);
        assert!(
            m.contains("namespaces with topics: a, b; pass --ns or --all-ns"),
            "{m}"
        );
    }
}
