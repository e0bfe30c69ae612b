//! `floe topic info`: one topic's type, size, port counts, QoS and the nodes that have it
//! open, as text or a JSON object.
//!
//! ```
//! use floe_topic::info::node_rows;
//! use shared_types::port::discovery::ServiceNode;
//! let nodes = [ServiceNode::Dead, ServiceNode::Alive { name: "sim".into(), pid: 7 }];
//! assert_eq!(node_rows(&nodes), [("(dead node)".into(), "-".into()), ("sim".into(), "7".into())]);
//! ```

use serde_json::{Value, json};
use shared_types::port::discovery::ServiceNode;
use shared_types::{FloeNode, Namespace, Qos, ServiceInfo, ServicePath, Topic, qos};

use crate::error::CommandError;
use crate::list::known_type;
use crate::tap::{self, TapError};
use crate::{out, out_line};

/// Prints what is known of `topic` in `ns`.
pub fn info(node: &FloeNode, ns: Namespace, topic: &str, json: bool) -> Result<(), CommandError> {
    let topic: Topic = topic.parse()?;
    let path = ServicePath { ns, topic };
    let Some(s) = tap::find_service(node, path)? else {
        return Err(TapError::NoSuchTopic { path }.into());
    };
    // A service whose nodes cannot be read is shown without them, as one that has none.
    let nodes = node_rows(&node.service_nodes(path).unwrap_or_default());
    if json {
        out_line(&info_json(path, &s, &nodes).to_string());
    } else {
        out(&info_text(path, &s, &nodes));
    }
    Ok(())
}

/// Name and process id of each node, as printed, sorted: `?` where a node's details could
/// not be read, `(dead node)` and `-` for a dead one.
pub fn node_rows(nodes: &[ServiceNode]) -> Vec<(String, String)> {
    let mut rows: Vec<(String, String)> = nodes
        .iter()
        .map(|n| match n {
            ServiceNode::Alive { name, pid } => (name.clone(), pid.to_string()),
            ServiceNode::Unreadable => ("?".to_owned(), "?".to_owned()),
            ServiceNode::Dead => ("(dead node)".to_owned(), "-".to_owned()),
        })
        .collect();
    rows.sort();
    rows
}

fn qos_json(q: &Qos) -> Value {
    json!({
        "subscriber_buffer": q.subscriber_buffer,
        "history": q.history,
        "max_publishers": q.max_publishers,
        "max_subscribers": q.max_subscribers,
        "safe_overflow": q.safe_overflow,
    })
}

/// The JSON object of `floe topic info --json`.
pub fn info_json(path: ServicePath, s: &ServiceInfo, nodes: &[(String, String)]) -> Value {
    json!({
        "service": path.to_string(),
        "namespace": s.namespace,
        "topic": s.topic,
        "type": s.type_name,
        "known": known_type(s).is_some(),
        "expected_type": path.topic.type_name(),
        "payload_size": s.payload_size,
        "publishers": s.ports.map(|p| p.publishers),
        "subscribers": s.ports.map(|p| p.subscribers),
        "nodes": nodes.iter().map(|(n, pid)| json!({"name": n, "pid": pid})).collect::<Vec<_>>(),
        "qos": qos_json(&qos(path.topic)),
    })
}

/// The text of `floe topic info`.
pub fn info_text(path: ServicePath, s: &ServiceInfo, nodes: &[(String, String)]) -> String {
    let q = qos(path.topic);
    let mut text = format!("Service: {path}\nType: {}", s.type_name);
    if known_type(s).is_none() {
        text.push_str(&format!(
            " (unknown to this build, which knows {}; `echo --raw` shows the bytes)",
            path.topic.type_name()
        ));
    }
    text.push_str(&format!(
        "\nPayload size: {} bytes\nPublishers: {}\nSubscribers: {}\n",
        s.payload_size,
        s.ports.map_or("?".into(), |p| p.publishers.to_string()),
        s.ports.map_or("?".into(), |p| p.subscribers.to_string()),
    ));
    text.push_str(&format!(
        "QoS: buffer {} per subscriber, history {}, up to {} publishers and {} subscribers, safe overflow {}\n",
        q.subscriber_buffer,
        q.history,
        q.max_publishers,
        q.max_subscribers,
        if q.safe_overflow { "on" } else { "off" }
    ));
    text.push_str(&format!("Nodes ({}):\n", nodes.len()));
    for (n, pid) in nodes {
        text.push_str(&format!("  {n} (pid {pid})\n"));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::PortCounts;

    fn scan_service(type_name: &str) -> (ServicePath, ServiceInfo) {
        let path = ServicePath {
            ns: Namespace::new("lab").unwrap(),
            topic: Topic::Scan,
        };
        let s = ServiceInfo {
            namespace: "lab".into(),
            topic: "scan".into(),
            type_name: type_name.into(),
            payload_size: 1500,
            nodes: 1,
            ports: Some(PortCounts {
                publishers: 1,
                subscribers: 2,
            }),
        };
        (path, s)
    }

    #[test]
    fn text_lists_ports_qos_and_nodes() {
        let (path, s) = scan_service(Topic::Scan.type_name());
        let nodes = vec![("sim".to_owned(), "42".to_owned())];
        let t = info_text(path, &s, &nodes);
        assert!(t.starts_with(&format!("Service: {path}\nType: {}\nPayload size: 1500 bytes\nPublishers: 1\nSubscribers: 2\nQoS: buffer ", Topic::Scan.type_name())), "{t}");
        assert!(t.ends_with("Nodes (1):\n  sim (pid 42)\n"), "{t}");
    }

    #[test]
    fn an_unknown_type_says_so() {
        let (path, s) = scan_service("Other");
        let t = info_text(path, &s, &[]);
        assert!(
            t.contains("Type: Other (unknown to this build, which knows"),
            "{t}"
        );
        let v = info_json(path, &s, &[]);
        assert_eq!(v["known"], false);
        assert_eq!(v["expected_type"], Topic::Scan.type_name());
        assert_eq!(v["nodes"], json!([]));
    }

    #[test]
    fn node_rows_are_sorted() {
        let rows = node_rows(&[
            ServiceNode::Alive {
                name: "slam".into(),
                pid: 3,
            },
            ServiceNode::Unreadable,
            ServiceNode::Alive {
                name: "policy".into(),
                pid: 4,
            },
        ]);
        assert_eq!(rows[0].0, "?");
        assert_eq!(rows[1], ("policy".into(), "4".into()));
        assert_eq!(rows[2], ("slam".into(), "3".into()));
    }
}
