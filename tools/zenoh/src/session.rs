//! Zenoh's own configuration, from floe's command lines.
//!
//! The bridge takes Zenoh's usual choices: `--mode peer|client`, `--connect ENDPOINT`,
//! `--listen ENDPOINT`, `--no-multicast`, and `--zenoh-config FILE` (Zenoh's JSON5
//! configuration, for TLS and user/password authentication; the flags given override it).
//! The tools take `--zenoh ENDPOINT` (the robot's bridge) and `--zenoh-config FILE`; they
//! are Zenoh clients of that bridge (which routes for them to the other bridges it is
//! peered with), listen nowhere and do not scout by multicast.
//!
//! ```
//! use floe_zenoh::session::{BridgeZenoh, ZenohMode};
//!
//! let z = BridgeZenoh { listen: vec!["tcp/127.0.0.1:7447".into()], no_multicast: true,
//!     ..BridgeZenoh::default() };
//! let config = z.config(true).unwrap();
//! assert!(config.to_string().contains("tcp/127.0.0.1:7447"));
//! assert_eq!(z.mode, None); // a peer, unless --mode or the --zenoh-config file say otherwise
//! # let _ = ZenohMode::Peer;
//!
//! let report = "zenoh.json5:  --> 1:25\n  |\n1 | { mode: \"peer\", listen: \n  |   ^---\n  = expected array";
//! assert_eq!(floe_zenoh::session::parse_report(report), (Some((1, 25)), "expected array".into()));
//! let e = "Unable to connect. Timeout! at /src/zenoh/orchestrator.rs:388.";
//! assert_eq!(floe_zenoh::session::error_text(&e), "Unable to connect. Timeout!");
//! ```

use std::path::{Path, PathBuf};

use zenoh::{Config, Session, Wait};

/// The default endpoint a bridge listens on (Zenoh's usual port, every interface).
pub const DEFAULT_LISTEN: &str = "tcp/0.0.0.0:7447";

/// Zenoh's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ZenohMode {
    /// Talks to other peers directly (and routes for its clients).
    #[default]
    Peer,
    /// Talks only through the router or peer it connects to.
    Client,
}

impl ZenohMode {
    fn name(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
        }
    }
}

/// Zenoh could not be configured or opened.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The configuration file could not be read.
    #[error("cannot read the Zenoh configuration {}{error}", place(path, *at))]
    File {
        /// Line and column of the fault, when the parser names them.
        at: Option<(u32, u32)>,
        /// The file.
        path: PathBuf,
        /// Zenoh's words.
        error: String,
    },
    /// A flag's value is not a valid setting.
    #[error("{flag} {value}: {error}")]
    Setting {
        /// The flag.
        flag: &'static str,
        /// Its value.
        value: String,
        /// Zenoh's words.
        error: String,
    },
    /// The session could not be opened (an endpoint that cannot be listened on, a TLS
    /// file missing, ...).
    #[error("cannot open the Zenoh session: {0}")]
    Open(String),
}

/// The bridge's Zenoh flags.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct BridgeZenoh {
    /// Zenoh mode: peer (the default, unless the --zenoh-config file says otherwise), or
    /// client of the router or peer given with --connect.
    #[arg(long, value_enum)]
    pub mode: Option<ZenohMode>,
    /// An endpoint to connect to (tcp/HOST:PORT, tls/HOST:PORT); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// An endpoint to listen on; repeatable (default tcp/0.0.0.0:7447 for a peer).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// No multicast scouting (peers found only through --connect and gossip).
    #[arg(long)]
    pub no_multicast: bool,
    /// Zenoh's own configuration file (JSON5: TLS, user/password, ...); the flags override it.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// Zenoh's words for an error, without the source location it appends (` at
/// /path/to/zenoh/src/file.rs:123.`).
pub fn error_text(e: &dyn std::fmt::Display) -> String {
    let mut text = e.to_string();
    // every " at <path>.rs:<line>." Zenoh appends, wherever it is (nested errors too)
    while let Some(i) = text.find(" at /").or_else(|| text.find(" at C:")) {
        let rest = &text[i + 4..];
        let token_end = rest.find(char::is_whitespace).unwrap_or(rest.len());
        let token = &rest[..token_end];
        let Some(rs) = token.find(".rs:") else { break };
        let digits = token[rs + 4..]
            .chars()
            .take_while(char::is_ascii_digit)
            .count();
        let mut end = i + 4 + rs + 4 + digits;
        if text[end..].starts_with('.') {
            end += 1;
        }
        text.replace_range(i..end, "");
    }
    text
}

fn place(path: &Path, at: Option<(u32, u32)>) -> String {
    match at {
        Some((line, col)) => format!("{}:{line}:{col}: ", path.display()),
        None => format!("{}: ", path.display()),
    }
}

/// Zenoh's report of a configuration error as a position (line, column) and one line:
/// a JSON5 parser's several lines (` --> L:C`, the source line, a caret, `= what`), or a
/// deserializer's `Message { msg: "...", location: Some(Location { line: L, column: C }) }`.
pub fn parse_report(text: &str) -> (Option<(u32, u32)>, String) {
    if let Some(start) = text.find("msg: \"") {
        let rest = &text[start + 6..];
        let msg = rest.split("\", location").next().unwrap_or(rest);
        let msg = error_text(&msg.trim_end_matches('"').replace("\\\"", "\""));
        let number = |key: &str| -> Option<u32> {
            let after = &rest[rest.find(key)? + key.len()..];
            after
                .split(|c: char| !c.is_ascii_digit())
                .next()?
                .parse()
                .ok()
        };
        let at = number("line: ").zip(number("column: "));
        return (at, msg);
    }
    let at = text.lines().find_map(|l| {
        let (line, col) = l.split_once("--> ")?.1.split_once(':')?;
        Some((line.trim().parse().ok()?, col.trim().parse().ok()?))
    });
    let what = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("= "))
        .map(|w| error_text(&w));
    match (at, what) {
        (Some(at), Some(what)) => (Some(at), what),
        _ => (
            None,
            error_text(&text.split_whitespace().collect::<Vec<_>>().join(" ")),
        ),
    }
}

fn base_config(file: Option<&Path>) -> Result<Config, SessionError> {
    match file {
        Some(path) => Config::from_file(path).map_err(|e| {
            let (at, error) = parse_report(&e.to_string());
            SessionError::File {
                at,
                path: path.to_path_buf(),
                error,
            }
        }),
        None => Ok(Config::default()),
    }
}

fn set(
    config: &mut Config,
    key: &str,
    flag: &'static str,
    value: &str,
    json: String,
) -> Result<(), SessionError> {
    config
        .insert_json5(key, &json)
        .map_err(|e| SessionError::Setting {
            flag,
            value: value.to_owned(),
            // the position is in the JSON floe wrote for the flag: not the user's
            error: parse_report(&e.to_string()).1,
        })
}

fn endpoints_json(list: &[String]) -> String {
    serde_json::to_string(list).unwrap_or_else(|_| "[]".into())
}

impl BridgeZenoh {
    /// The endpoints the bridge listens on: those given, else [`DEFAULT_LISTEN`] for an
    /// exporting peer (a robot's bridge, which the tools connect to), else none.
    pub fn listen_endpoints(&self, exporting: bool) -> Vec<String> {
        if self.listen.is_empty()
            && self.zenoh_config.is_none()
            && self.mode.unwrap_or_default() == ZenohMode::Peer
            && exporting
        {
            vec![DEFAULT_LISTEN.to_owned()]
        } else {
            self.listen.clone()
        }
    }

    /// The Zenoh configuration these flags describe (`exporting`: see
    /// [`listen_endpoints`](Self::listen_endpoints)).
    pub fn config(&self, exporting: bool) -> Result<Config, SessionError> {
        let mut config = base_config(self.zenoh_config.as_deref())?;
        // the file's mode stands unless --mode is given
        let mode = match (self.mode, &self.zenoh_config) {
            (Some(m), _) => Some(m),
            (None, None) => Some(ZenohMode::Peer),
            (None, Some(_)) => None,
        };
        if let Some(mode) = mode.map(ZenohMode::name) {
            set(&mut config, "mode", "--mode", mode, format!("{mode:?}"))?;
        }
        if !self.connect.is_empty() {
            let j = endpoints_json(&self.connect);
            set(
                &mut config,
                "connect/endpoints",
                "--connect",
                &self.connect.join(","),
                j,
            )?;
        }
        let listen = self.listen_endpoints(exporting);
        if !listen.is_empty() || self.zenoh_config.is_none() {
            let j = endpoints_json(&listen);
            set(
                &mut config,
                "listen/endpoints",
                "--listen",
                &listen.join(","),
                j,
            )?;
        }
        if self.no_multicast {
            set(
                &mut config,
                "scouting/multicast/enabled",
                "--no-multicast",
                "",
                "false".into(),
            )?;
        }
        Ok(config)
    }
}

/// The tools' Zenoh flags.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ToolZenoh {
    /// The robot's bridge (tcp/HOST:7447, tls/HOST:7447); repeatable.
    #[arg(long, value_name = "ENDPOINT", global = true)]
    pub zenoh: Vec<String>,
    /// Zenoh's own configuration file (JSON5: TLS, user/password, ...).
    #[arg(long, value_name = "FILE", global = true)]
    pub zenoh_config: Option<PathBuf>,
}

impl ToolZenoh {
    /// The Zenoh configuration of a tool: a client of the bridges given, which listens
    /// nowhere and does not scout by multicast.
    pub fn config(&self) -> Result<Config, SessionError> {
        let mut config = base_config(self.zenoh_config.as_deref())?;
        set(&mut config, "mode", "--zenoh", "", "\"client\"".into())?;
        if self.zenoh.is_empty() && self.zenoh_config.is_none() {
            return Err(SessionError::Setting {
                flag: "--zenoh",
                value: String::new(),
                error: "give the robot's bridge, e.g. --zenoh tcp/robot:7447".into(),
            });
        }
        if !self.zenoh.is_empty() {
            let j = endpoints_json(&self.zenoh);
            set(
                &mut config,
                "connect/endpoints",
                "--zenoh",
                &self.zenoh.join(","),
                j,
            )?;
        }
        set(&mut config, "listen/endpoints", "--zenoh", "", "[]".into())?;
        // an unreachable bridge is an error after 5 s, not a silent retry
        set(
            &mut config,
            "connect/timeout_ms",
            "--zenoh",
            "",
            "5000".into(),
        )?;
        set(
            &mut config,
            "connect/exit_on_failure",
            "--zenoh",
            "",
            "true".into(),
        )?;
        set(
            &mut config,
            "scouting/multicast/enabled",
            "--zenoh",
            "",
            "false".into(),
        )?;
        Ok(config)
    }
}

/// Opens a session.
pub fn open(config: Config) -> Result<Session, SessionError> {
    zenoh::open(config)
        .wait()
        .map_err(|e| SessionError::Open(error_text(&e)))
}
