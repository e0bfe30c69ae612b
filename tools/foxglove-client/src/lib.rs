//! A minimal blocking client of the Foxglove WebSocket protocol, as Foxglove speaks it to
//! the SDK's server (subprotocol `foxglove.sdk.v1`): the server's info and channels,
//! subscriptions, the binary message frames, and client channels to publish on.
//!
//! floe's tests and `floe bench` use it to watch `floe view` the way Foxglove does.
//!
//! ```no_run
//! use std::time::Duration;
//! use floe_foxglove_client::{Event, FoxgloveClient};
//!
//! # fn main() -> Result<(), floe_foxglove_client::ClientError> {
//! let mut c = FoxgloveClient::connect("ws://127.0.0.1:8765", Duration::from_secs(5))?;
//! let scan = c.wait_for_channel("/scan", Duration::from_secs(5))?.id;
//! c.subscribe(&[(1, scan)])?;
//! if let Some(Event::Message { payload, .. }) = c.next_event(Duration::from_secs(1))? {
//!     let msg: serde_json::Value = serde_json::from_slice(&payload).unwrap();
//!     println!("{} ranges", msg["ranges"].as_array().map_or(0, Vec::len));
//! }
//! # Ok(())
//! # }
//! ```

use std::collections::BTreeMap;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::Message;
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::protocol::WebSocket;

/// The subprotocol the SDK's server accepts.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The URL is not `ws://HOST:PORT`.
    #[error("bad URL {0}")]
    Url(String),
    /// The TCP connection failed.
    #[error("cannot connect to {addr}: {error}")]
    Connect {
        /// Where.
        addr: String,
        /// Why.
        error: std::io::Error,
    },
    /// The WebSocket handshake or a frame failed.
    #[error("websocket: {0}")]
    WebSocket(#[from] Box<tungstenite::Error>),
    /// The server's message was not the protocol's.
    #[error("protocol: {0}")]
    Protocol(String),
    /// Nothing came in time.
    #[error("timed out waiting for {0}")]
    Timeout(String),
}

impl From<tungstenite::Error> for ClientError {
    fn from(e: tungstenite::Error) -> Self {
        Self::WebSocket(Box::new(e))
    }
}

/// A channel the server advertised.
#[derive(Debug, Clone, PartialEq)]
pub struct Advertised {
    /// Its id.
    pub id: u64,
    /// Its topic.
    pub topic: String,
    /// The message encoding (`json`).
    pub encoding: String,
    /// The schema's name (`foxglove.LaserScan`, `floe::WheelTicks::v1`).
    pub schema_name: String,
    /// The schema.
    pub schema: String,
    /// The channel's metadata, if the server sent any.
    pub metadata: Value,
}

/// One thing the server sent.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A JSON control message (advertise, status, ...), after the client has taken in what
    /// it needs from it.
    Text(Value),
    /// A message on a subscription.
    Message {
        /// The subscription id.
        subscription: u32,
        /// The log time, nanoseconds since the epoch.
        log_time: u64,
        /// The payload.
        payload: Vec<u8>,
    },
    /// Any other binary frame (its opcode).
    Binary(u8),
}

/// A connection to a Foxglove WebSocket server.
pub struct FoxgloveClient {
    ws: WebSocket<TcpStream>,
    /// The server's `serverInfo`.
    pub server_info: Value,
    /// The channels advertised so far, by id.
    pub channels: BTreeMap<u64, Advertised>,
}

impl FoxgloveClient {
    /// Connects to `url` (`ws://HOST:PORT`) offering the SDK's subprotocol, and reads the
    /// server's info.
    pub fn connect(url: &str, timeout: Duration) -> Result<Self, ClientError> {
        let addr = url
            .strip_prefix("ws://")
            .map(|a| a.trim_end_matches('/'))
            .ok_or_else(|| ClientError::Url(url.into()))?;
        let sock = addr
            .to_socket_addrs()
            .map_err(|error| ClientError::Connect {
                addr: addr.into(),
                error,
            })?
            .next()
            .ok_or_else(|| ClientError::Url(url.into()))?;
        let stream =
            TcpStream::connect_timeout(&sock, timeout).map_err(|error| ClientError::Connect {
                addr: addr.into(),
                error,
            })?;
        let connect_err = |error| ClientError::Connect {
            addr: addr.into(),
            error,
        };
        stream
            .set_read_timeout(Some(timeout))
            .map_err(connect_err)?;
        stream.set_nodelay(true).map_err(connect_err)?;
        let mut request = url.into_client_request()?;
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        let (ws, _) = tungstenite::client::client(request, stream).map_err(|e| match e {
            tungstenite::HandshakeError::Failure(e) => ClientError::from(e),
            tungstenite::HandshakeError::Interrupted(_) => {
                ClientError::Timeout("the WebSocket handshake".into())
            }
        })?;
        let mut client = Self {
            ws,
            server_info: Value::Null,
            channels: BTreeMap::new(),
        };
        let deadline = Instant::now() + timeout;
        while client.server_info.is_null() {
            if client.next_event_until(deadline)?.is_none() {
                return Err(ClientError::Timeout("serverInfo".into()));
            }
        }
        Ok(client)
    }

    /// The next thing the server sends, or `None` after `timeout`.
    pub fn next_event(&mut self, timeout: Duration) -> Result<Option<Event>, ClientError> {
        self.next_event_until(Instant::now() + timeout)
    }

    fn next_event_until(&mut self, deadline: Instant) -> Result<Option<Event>, ClientError> {
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            // a zero read timeout is refused by the socket: wait at least 1 ms
            let _ = self
                .ws
                .get_ref()
                .set_read_timeout(Some(left.max(Duration::from_millis(1))));
            let msg = match self.ws.read() {
                Ok(m) => m,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            match msg {
                Message::Text(t) => {
                    let v: Value = serde_json::from_str(t.as_str())
                        .map_err(|e| ClientError::Protocol(format!("not JSON: {e}")))?;
                    self.take_in(&v);
                    return Ok(Some(Event::Text(v)));
                }
                Message::Binary(b) => return Ok(Some(decode_binary(&b)?)),
                Message::Close(_) => {
                    return Err(ClientError::Protocol(
                        "the server closed the connection".into(),
                    ));
                }
                _ => continue,
            }
        }
    }

    fn take_in(&mut self, v: &Value) {
        match v["op"].as_str() {
            Some("serverInfo") => self.server_info = v.clone(),
            Some("advertise") => {
                for c in v["channels"].as_array().into_iter().flatten() {
                    let s = |k: &str| c[k].as_str().unwrap_or_default().to_owned();
                    if let Some(id) = c["id"].as_u64() {
                        self.channels.insert(
                            id,
                            Advertised {
                                id,
                                topic: s("topic"),
                                encoding: s("encoding"),
                                schema_name: s("schemaName"),
                                schema: s("schema"),
                                metadata: c.get("metadata").cloned().unwrap_or(Value::Null),
                            },
                        );
                    }
                }
            }
            Some("unadvertise") => {
                for id in v["channelIds"].as_array().into_iter().flatten() {
                    if let Some(id) = id.as_u64() {
                        self.channels.remove(&id);
                    }
                }
            }
            _ => {}
        }
    }

    /// The advertised channel of `topic`.
    pub fn channel(&self, topic: &str) -> Option<&Advertised> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// Waits until the server has advertised `topic`.
    pub fn wait_for_channel(
        &mut self,
        topic: &str,
        timeout: Duration,
    ) -> Result<Advertised, ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(c) = self.channel(topic) {
                return Ok(c.clone());
            }
            if self.next_event_until(deadline)?.is_none() {
                return Err(ClientError::Timeout(format!("channel {topic}")));
            }
        }
    }

    /// Subscribes: `(subscription id, channel id)` pairs.
    pub fn subscribe(&mut self, subs: &[(u32, u64)]) -> Result<(), ClientError> {
        let subscriptions: Vec<Value> = subs
            .iter()
            .map(|(id, ch)| json!({"id": id, "channelId": ch}))
            .collect();
        self.send_json(&json!({"op": "subscribe", "subscriptions": subscriptions}))
    }

    /// Advertises a client channel to publish on.
    pub fn advertise(
        &mut self,
        id: u32,
        topic: &str,
        encoding: &str,
        schema_name: &str,
    ) -> Result<(), ClientError> {
        self.send_json(&json!({"op": "advertise", "channels": [
            {"id": id, "topic": topic, "encoding": encoding, "schemaName": schema_name}]}))
    }

    /// Publishes `payload` on client channel `id`.
    pub fn publish(&mut self, id: u32, payload: &[u8]) -> Result<(), ClientError> {
        let mut frame = Vec::with_capacity(5 + payload.len());
        frame.push(1u8);
        frame.extend_from_slice(&id.to_le_bytes());
        frame.extend_from_slice(payload);
        self.ws.send(Message::Binary(frame.into()))?;
        Ok(())
    }

    fn send_json(&mut self, v: &Value) -> Result<(), ClientError> {
        self.ws.send(Message::Text(v.to_string().into()))?;
        Ok(())
    }

    /// Closes the connection.
    pub fn close(mut self) {
        let _ = self.ws.close(None);
        let _ = self.ws.flush();
    }
}

/// Decodes a binary frame from the server.
pub fn decode_binary(b: &[u8]) -> Result<Event, ClientError> {
    match b.first() {
        Some(1) if b.len() >= 13 => {
            let mut sub = [0u8; 4];
            sub.copy_from_slice(&b[1..5]);
            let mut t = [0u8; 8];
            t.copy_from_slice(&b[5..13]);
            Ok(Event::Message {
                subscription: u32::from_le_bytes(sub),
                log_time: u64::from_le_bytes(t),
                payload: b[13..].to_vec(),
            })
        }
        Some(1) => Err(ClientError::Protocol(format!(
            "message frame of {} bytes",
            b.len()
        ))),
        Some(&op) => Ok(Event::Binary(op)),
        None => Err(ClientError::Protocol("empty binary frame".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_frames_decode() {
        let mut f = vec![1u8];
        f.extend_from_slice(&7u32.to_le_bytes());
        f.extend_from_slice(&42u64.to_le_bytes());
        f.extend_from_slice(b"{}");
        assert_eq!(
            decode_binary(&f).unwrap(),
            Event::Message {
                subscription: 7,
                log_time: 42,
                payload: b"{}".to_vec()
            }
        );
        assert!(decode_binary(&f[..10]).is_err());
        assert_eq!(decode_binary(&[2, 0]).unwrap(), Event::Binary(2));
        assert!(decode_binary(&[]).is_err());
    }
}
