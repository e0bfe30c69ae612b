//! The policy file format (`.floepol`), written by the trainer and read by `floe-policy`.
//!
//! Binary, little-endian, no padding:
//!
//! | offset        | size    | content |
//! |---------------|---------|---------|
//! | 0             | 8       | magic `b"FLOEPOL1"` |
//! | 8             | 4       | `H`: u32, length of the JSON header in bytes |
//! | 12            | `H`     | the header, UTF-8 JSON ([`PolicyHeader`]) |
//! | 12 + `H`      | `4 N`   | the payload: `N` f32 |
//! | 12 + `H` + `4 N` | 8    | u64 FNV-1a-64 ([`fnv1a64`]) of every preceding byte (offset 0 up to here) |
//!
//! Payload: for `"dqn"` the [`Mlp`] parameters, `N` = 6341: `w1` (64 x 28) row-major, `b1`
//! (64), `w2` (64 x 64) row-major, `b2` (64), `w3` (5 x 64) row-major, `b3` (5). For `"ql"`
//! the table, `N` = `n_states * 5`, state-major (`q[s][a]` at `5 s + a`).
//!
//! Header (unknown extra fields are ignored, so later writers may add some):
//!
//! ```json
//! {
//!   "format_version": 1,
//!   "obs_layout": "floe-obs-v1",
//!   "obs_len": 28,
//!   "n_actions": 5,
//!   "algorithm": "dqn",
//!   "layers": [28, 64, 64, 5],
//!   "hyperparameters": { "gamma": 0.99, "learning_rate": 0.00025 },
//!   "training": { "seed": 1, "episodes": 3000, "env_steps": 1200000, "scenarios": ["paper-case1"] },
//!   "created": "2025-01-01T00:00:00Z"
//! }
//! ```
//!
//! A `"ql"` header has `"discretisation": "floe-ql-front5x3-bearing8-dist2-v1"` and
//! `"n_states": 3888` instead of `layers`. `metrics` (a free-form object) is optional.
//!
//! Loading checks, in order, each failure one single-line [`PolicyFileError`] naming the
//! file: the magic, that the header fits, that it is JSON with every field, the format
//! version, the observation layout / length and the action count against this build, the
//! network shape or discretisation, the payload size (a short payload whose checksum fails
//! is reported as truncated), the checksum, and that every value is finite. No byte string
//! makes it panic. Saving runs the same checks, so nothing written is refused on load.
//!
//! ```
//! use floe_policy::file::{LoadedPolicy, PolicyFile, PolicyHeader, TrainingInfo};
//! use floe_policy::mlp::Mlp;
//! let file = PolicyFile::new(
//!     LoadedPolicy::Dqn(Mlp::new_seeded(3)),
//!     serde_json::json!({ "gamma": 0.99 }).as_object().unwrap().clone(),
//!     TrainingInfo { seed: 3, episodes: 10, env_steps: 1000, scenarios: vec!["paper-case1".into()] },
//!     "2025-01-01T00:00:00Z",
//! );
//! let bytes = file.to_bytes().unwrap();
//! let back = PolicyFile::from_bytes(&bytes, "mem.floepol").unwrap();
//! assert_eq!(back, file);
//! let mut bad = bytes.clone();
//! bad[20] ^= 0x40;
//! assert!(PolicyFile::from_bytes(&bad, "mem.floepol").is_err());
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use sim::observation::{OBS_LAYOUT, OBS_LEN};
use sim::robot::N_ACTIONS;

use crate::mlp::{self, LAYERS, Mlp, PARAMETER_COUNT};
use crate::qtable::{DISCRETISATION, N_STATES, QTable};

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"FLOEPOL1";

/// The header's `format_version` this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// Bytes before the header: magic and header length.
const PREAMBLE: usize = MAGIC.len() + 4;

/// The largest policy file read (the shipped network is 26 KiB, the table 77 KiB).
pub const MAX_POLICY_FILE_BYTES: u64 = 64 << 20;
/// Bytes of the trailing checksum.
const CHECKSUM: usize = 8;

/// The learning algorithm a file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Deep Q-learning: the [`Mlp`].
    Dqn,
    /// Tabular Q-learning: the [`QTable`].
    Ql,
}

impl Algorithm {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Dqn => "dqn",
            Self::Ql => "ql",
        }
    }
}

/// How the policy was trained.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrainingInfo {
    pub seed: u64,
    pub episodes: u64,
    pub env_steps: u64,
    /// Scenario names trained on.
    pub scenarios: Vec<String>,
}

/// The JSON header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyHeader {
    pub format_version: u32,
    pub obs_layout: String,
    pub obs_len: usize,
    pub n_actions: usize,
    pub algorithm: Algorithm,
    /// Layer widths, `"dqn"` only: `[28, 64, 64, 5]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layers: Option<Vec<usize>>,
    /// Discretisation name, `"ql"` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discretisation: Option<String>,
    /// Number of table rows, `"ql"` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_states: Option<usize>,
    /// Free-form.
    pub hyperparameters: Map<String, Value>,
    pub training: TrainingInfo,
    /// When the file was written (free-form; RFC 3339 recommended).
    pub created: String,
    /// Free-form results (optional).
    #[serde(default, skip_serializing_if = "Map::is_empty")]
    pub metrics: Map<String, Value>,
}

impl PolicyHeader {
    /// A header for `policy` from this build's constants.
    pub fn for_policy(
        policy: &LoadedPolicy,
        hyperparameters: Map<String, Value>,
        training: TrainingInfo,
        created: impl Into<String>,
    ) -> Self {
        let algorithm = policy.algorithm();
        Self {
            format_version: FORMAT_VERSION,
            obs_layout: OBS_LAYOUT.to_string(),
            obs_len: OBS_LEN,
            n_actions: N_ACTIONS,
            algorithm,
            layers: (algorithm == Algorithm::Dqn).then(|| LAYERS.to_vec()),
            discretisation: (algorithm == Algorithm::Ql).then(|| DISCRETISATION.to_string()),
            n_states: (algorithm == Algorithm::Ql).then_some(N_STATES),
            hyperparameters,
            training,
            created: created.into(),
            metrics: Map::new(),
        }
    }

    /// Number of f32 in the payload the header announces (after validation).
    fn payload_len(&self) -> usize {
        match self.algorithm {
            Algorithm::Dqn => PARAMETER_COUNT,
            Algorithm::Ql => self.n_states.unwrap_or(N_STATES) * N_ACTIONS,
        }
    }

    /// Checks the header against this build.
    fn validate(&self, file: &str) -> Result<(), PolicyFileError> {
        let file = file.to_string();
        if self.format_version != FORMAT_VERSION {
            return Err(PolicyFileError::FormatVersion {
                file,
                found: self.format_version,
            });
        }
        if self.obs_layout != OBS_LAYOUT {
            return Err(PolicyFileError::ObsLayout {
                file,
                found: self.obs_layout.clone(),
            });
        }
        if self.obs_len != OBS_LEN {
            return Err(PolicyFileError::ObsLen {
                file,
                found: self.obs_len,
            });
        }
        if self.n_actions != N_ACTIONS {
            return Err(PolicyFileError::NActions {
                file,
                found: self.n_actions,
            });
        }
        match self.algorithm {
            Algorithm::Dqn => match &self.layers {
                None => Err(PolicyFileError::MissingField {
                    file,
                    field: "layers",
                    algorithm: "dqn",
                }),
                Some(l) if l.as_slice() != LAYERS => Err(PolicyFileError::Layers {
                    file,
                    found: format!("{l:?}"),
                }),
                Some(_) => Ok(()),
            },
            Algorithm::Ql => match (&self.discretisation, self.n_states) {
                (None, _) => Err(PolicyFileError::MissingField {
                    file,
                    field: "discretisation",
                    algorithm: "ql",
                }),
                (_, None) => Err(PolicyFileError::MissingField {
                    file,
                    field: "n_states",
                    algorithm: "ql",
                }),
                (Some(d), _) if d != DISCRETISATION => Err(PolicyFileError::Discretisation {
                    file,
                    found: d.clone(),
                }),
                (_, Some(n)) if n != N_STATES => Err(PolicyFileError::NStates { file, found: n }),
                _ => Ok(()),
            },
        }
    }
}

/// The policy a file holds.
#[derive(Debug, Clone, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "loaded once per process; the network's big matrices are already boxed"
)]
pub enum LoadedPolicy {
    Dqn(Mlp),
    QTable(QTable),
}

impl LoadedPolicy {
    pub fn algorithm(&self) -> Algorithm {
        match self {
            Self::Dqn(_) => Algorithm::Dqn,
            Self::QTable(_) => Algorithm::Ql,
        }
    }

    fn payload(&self) -> Vec<f32> {
        match self {
            Self::Dqn(net) => net.params(),
            Self::QTable(t) => t.values().collect(),
        }
    }
}

/// A policy file's contents.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyFile {
    pub header: PolicyHeader,
    pub policy: LoadedPolicy,
}

/// Why a policy file was refused. Every message is one line and names the file.
#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    // The cause is in the message, not a `#[source]`: an error chain printed in full
    // (`{e:#}`) then names it once.
    #[error("cannot read policy file {file}: {cause}")]
    Read { file: String, cause: std::io::Error },
    #[error("cannot write policy file {file}: {cause}")]
    Write { file: String, cause: std::io::Error },
    #[error("{file} is not a floe policy file (it does not start with the magic FLOEPOL1)")]
    BadMagic { file: String },
    #[error("policy file {file} is truncated: {what}")]
    Truncated { file: String, what: String },
    #[error("policy file {file}: the header is not valid: {reason}")]
    Header { file: String, reason: String },
    #[error(
        "policy file {file} has format version {found}, this build reads version {FORMAT_VERSION}"
    )]
    FormatVersion { file: String, found: u32 },
    #[error(
        "policy {file} was trained for observation layout {found}, this build computes {OBS_LAYOUT}"
    )]
    ObsLayout { file: String, found: String },
    #[error(
        "policy {file} was trained for {found} observation values, this build computes {OBS_LEN}"
    )]
    ObsLen { file: String, found: usize },
    #[error("policy {file} was trained for {found} actions, this build has {N_ACTIONS}")]
    NActions { file: String, found: usize },
    #[error(
        "policy file {file}: the header has no `{field}`, which algorithm \"{algorithm}\" needs"
    )]
    MissingField {
        file: String,
        field: &'static str,
        algorithm: &'static str,
    },
    #[error("policy {file} has layers {found}, this build's network is {LAYERS:?}")]
    Layers { file: String, found: String },
    #[error(
        "policy {file} uses the Q-learning discretisation {found}, this build computes {DISCRETISATION}"
    )]
    Discretisation { file: String, found: String },
    #[error("policy {file} has {found} Q-table states, this build's discretisation has {N_STATES}")]
    NStates { file: String, found: usize },
    #[error(
        "policy file {file}: the payload holds {found_bytes} bytes, the header announces {expected} f32 ({} bytes)",
        expected * 4
    )]
    PayloadSize {
        file: String,
        expected: usize,
        found_bytes: usize,
    },
    #[error(
        "policy file {file} is corrupt: checksum {computed:#018x} does not match the stored {stored:#018x}"
    )]
    Checksum {
        file: String,
        stored: u64,
        computed: u64,
    },
    #[error("policy file {file}: {what} is {value} (weights must be finite)")]
    NonFinite {
        file: String,
        what: String,
        value: f32,
    },
    #[error("policy file {file}: the header says algorithm \"{header}\" but holds a {held} policy")]
    AlgorithmMismatch {
        file: String,
        header: &'static str,
        held: &'static str,
    },
}

/// FNV-1a, 64 bits.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl PolicyFile {
    /// A file for `policy` with a header from this build's constants.
    pub fn new(
        policy: LoadedPolicy,
        hyperparameters: Map<String, Value>,
        training: TrainingInfo,
        created: impl Into<String>,
    ) -> Self {
        let header = PolicyHeader::for_policy(&policy, hyperparameters, training, created);
        Self { header, policy }
    }

    /// The file's bytes. Refuses what loading would refuse (non-finite weights, a header
    /// that does not match this build or the policy).
    pub fn to_bytes(&self) -> Result<Vec<u8>, PolicyFileError> {
        self.encode("(in memory)")
    }

    /// Writes the file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PolicyFileError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let bytes = self.encode(&name)?;
        std::fs::write(path, bytes).map_err(|cause| PolicyFileError::Write { file: name, cause })
    }

    /// Reads a file (at most [`MAX_POLICY_FILE_BYTES`]).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PolicyFileError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let bytes = floe_runtime::read_capped(path, MAX_POLICY_FILE_BYTES).map_err(|cause| {
            PolicyFileError::Read {
                file: name.clone(),
                cause,
            }
        })?;
        Self::from_bytes(&bytes, &name)
    }

    fn encode(&self, file: &str) -> Result<Vec<u8>, PolicyFileError> {
        self.header.validate(file)?;
        if self.header.algorithm != self.policy.algorithm() {
            return Err(PolicyFileError::AlgorithmMismatch {
                file: file.to_string(),
                header: self.header.algorithm.as_str(),
                held: self.policy.algorithm().as_str(),
            });
        }
        let payload = self.policy.payload();
        check_finite(file, self.header.algorithm, &payload)?;
        let json = serde_json::to_vec(&self.header).map_err(|e| PolicyFileError::Header {
            file: file.to_string(),
            reason: e.to_string(),
        })?;
        Ok(assemble(&json, &payload))
    }

    /// Parses a file's bytes; `file` names it in errors. Never panics.
    pub fn from_bytes(bytes: &[u8], file: &str) -> Result<Self, PolicyFileError> {
        let truncated = |what: String| PolicyFileError::Truncated {
            file: file.to_string(),
            what,
        };
        if bytes.len() < MAGIC.len() {
            return Err(if bytes.is_empty() {
                truncated("the file is empty".into())
            } else if MAGIC.starts_with(bytes) {
                truncated(format!("it ends after {} bytes of the magic", bytes.len()))
            } else {
                PolicyFileError::BadMagic {
                    file: file.to_string(),
                }
            });
        }
        if bytes[..MAGIC.len()] != MAGIC {
            return Err(PolicyFileError::BadMagic {
                file: file.to_string(),
            });
        }
        let Some(len_bytes) = bytes.get(MAGIC.len()..PREAMBLE) else {
            return Err(truncated("it ends inside the header length".into()));
        };
        let header_len =
            u32::from_le_bytes([len_bytes[0], len_bytes[1], len_bytes[2], len_bytes[3]]) as usize;
        let rest = bytes.len() - PREAMBLE;
        if header_len > rest {
            return Err(truncated(format!(
                "the header length says {header_len} bytes, only {rest} follow"
            )));
        }
        let header_bytes = &bytes[PREAMBLE..PREAMBLE + header_len];
        let header: PolicyHeader =
            serde_json::from_slice(header_bytes).map_err(|e| PolicyFileError::Header {
                file: file.to_string(),
                reason: e.to_string(),
            })?;
        header.validate(file)?;

        let body = &bytes[PREAMBLE + header_len..];
        let expected = header.payload_len();
        if body.len() < CHECKSUM {
            return Err(truncated(format!(
                "the payload of {expected} f32 and the checksum are missing ({} bytes left)",
                body.len()
            )));
        }
        let (payload_bytes, stored) = body.split_at(body.len() - CHECKSUM);
        let stored = u64::from_le_bytes(std::array::from_fn(|i| stored[i]));
        let computed = fnv1a64(&bytes[..bytes.len() - CHECKSUM]);
        if payload_bytes.len() != expected * 4 {
            if computed != stored && payload_bytes.len() < expected * 4 {
                return Err(truncated(format!(
                    "the payload needs {} bytes and the checksum 8, {} bytes are left",
                    expected * 4,
                    body.len()
                )));
            }
            return Err(PolicyFileError::PayloadSize {
                file: file.to_string(),
                expected,
                found_bytes: payload_bytes.len(),
            });
        }
        if computed != stored {
            return Err(PolicyFileError::Checksum {
                file: file.to_string(),
                stored,
                computed,
            });
        }
        let payload: Vec<f32> = payload_bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        check_finite(file, header.algorithm, &payload)?;
        let policy = match header.algorithm {
            Algorithm::Dqn => Mlp::from_params(&payload).map(LoadedPolicy::Dqn),
            Algorithm::Ql => QTable::from_values(&payload).map(LoadedPolicy::QTable),
        }
        .ok_or_else(|| PolicyFileError::PayloadSize {
            file: file.to_string(),
            expected,
            found_bytes: payload_bytes.len(),
        })?;
        Ok(Self { header, policy })
    }
}

/// Magic, header length, header, payload, checksum.
fn assemble(json: &[u8], payload: &[f32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(PREAMBLE + json.len() + payload.len() * 4 + CHECKSUM);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(json);
    for v in payload {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let sum = fnv1a64(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

fn check_finite(file: &str, algorithm: Algorithm, payload: &[f32]) -> Result<(), PolicyFileError> {
    match payload.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(PolicyFileError::NonFinite {
            file: file.to_string(),
            what: match algorithm {
                Algorithm::Dqn => format!("weight {}", mlp::describe_param(k)),
                Algorithm::Ql => format!(
                    "Q-value of state {} action {}",
                    k / N_ACTIONS,
                    k % N_ACTIONS
                ),
            },
            value: payload[k],
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn training() -> TrainingInfo {
        TrainingInfo {
            seed: 7,
            episodes: 12,
            env_steps: 3456,
            scenarios: vec!["paper-case1".into(), "random:3".into()],
        }
    }

    fn hyper() -> Map<String, Value> {
        serde_json::json!({"gamma": 0.99, "learning_rate": 2.5e-4, "batch": 64})
            .as_object()
            .cloned()
            .unwrap()
    }

    fn dqn_file() -> PolicyFile {
        PolicyFile::new(
            LoadedPolicy::Dqn(Mlp::new_seeded(11)),
            hyper(),
            training(),
            "2025-01-01T00:00:00Z",
        )
    }

    fn ql_file() -> PolicyFile {
        let mut t = QTable::new(0.0);
        for s in 0..N_STATES {
            *t.q_mut(s).unwrap() = std::array::from_fn(|a| (s * 5 + a) as f32 * 0.01);
        }
        PolicyFile::new(LoadedPolicy::QTable(t), hyper(), training(), "now")
    }

    /// Re-assembles a file from an edited header JSON and a payload, with a correct checksum.
    fn with_header(file: &PolicyFile, edit: impl FnOnce(&mut Value)) -> Vec<u8> {
        let mut v = serde_json::to_value(&file.header).unwrap();
        edit(&mut v);
        assemble(&serde_json::to_vec(&v).unwrap(), &file.policy.payload())
    }

    fn err(bytes: &[u8]) -> String {
        let e = PolicyFile::from_bytes(bytes, "p.floepol").unwrap_err();
        let s = e.to_string();
        assert!(!s.contains('\n'), "one line: {s}");
        assert!(s.contains("p.floepol"), "names the file: {s}");
        s
    }

    #[test]
    fn dqn_and_ql_round_trip() {
        for f in [dqn_file(), ql_file()] {
            let bytes = f.to_bytes().unwrap();
            assert_eq!(&bytes[..8], b"FLOEPOL1");
            let back = PolicyFile::from_bytes(&bytes, "x").unwrap();
            assert_eq!(back, f);
        }
        let dir = std::env::temp_dir().join(format!("floe-policy-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("dqn.floepol");
        dqn_file().save(&path).unwrap();
        assert_eq!(PolicyFile::load(&path).unwrap(), dqn_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn layout_is_exactly_as_documented() {
        let f = dqn_file();
        let bytes = f.to_bytes().unwrap();
        let h = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        assert_eq!(bytes.len(), 12 + h + PARAMETER_COUNT * 4 + 8);
        let json: Value = serde_json::from_slice(&bytes[12..12 + h]).unwrap();
        assert_eq!(json["obs_layout"], "floe-obs-v1");
        assert_eq!(json["algorithm"], "dqn");
        assert_eq!(json["layers"], serde_json::json!([28, 64, 64, 5]));
        assert_eq!(json["training"]["env_steps"], 3456);
        let first = f32::from_le_bytes(bytes[12 + h..16 + h].try_into().unwrap());
        let LoadedPolicy::Dqn(net) = &f.policy else {
            unreachable!()
        };
        assert_eq!(first, net.w1[(0, 0)]);
        let second = f32::from_le_bytes(bytes[16 + h..20 + h].try_into().unwrap());
        assert_eq!(second, net.w1[(0, 1)], "row-major");
        let n = bytes.len();
        let sum = u64::from_le_bytes(bytes[n - 8..].try_into().unwrap());
        assert_eq!(sum, fnv1a64(&bytes[..n - 8]));
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        let ql = ql_file().to_bytes().unwrap();
        let h = u32::from_le_bytes(ql[8..12].try_into().unwrap()) as usize;
        let json: Value = serde_json::from_slice(&ql[12..12 + h]).unwrap();
        assert_eq!(json["n_states"], 3888);
        assert!(json.get("layers").is_none());
        assert_eq!(ql.len(), 12 + h + 3888 * 5 * 4 + 8);
    }

    #[test]
    fn refuses_wrong_magic_and_truncation() {
        let bytes = dqn_file().to_bytes().unwrap();
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(err(&bad).contains("magic"));
        assert!(err(b"hello").contains("magic"));
        assert!(err(b"").contains("empty"));
        assert!(err(b"FLOE").contains("truncated"));
        assert!(err(&bytes[..10]).contains("truncated"));
        assert!(err(&bytes[..40]).contains("truncated"));
        assert!(err(&bytes[..bytes.len() - 100]).contains("truncated"));
        assert!(err(&bytes[..bytes.len() - 1]).contains("truncated"));
    }

    #[test]
    fn refuses_bad_headers() {
        let f = dqn_file();
        let layout = err(&with_header(&f, |v| v["obs_layout"] = "floe-obs-v0".into()));
        assert_eq!(
            layout,
            "policy p.floepol was trained for observation layout floe-obs-v0, this build computes floe-obs-v1"
        );
        assert!(err(&with_header(&f, |v| v["obs_len"] = 26.into())).contains("26 observation"));
        assert!(err(&with_header(&f, |v| v["n_actions"] = 3.into())).contains("3 actions"));
        assert!(err(&with_header(&f, |v| v["format_version"] = 2.into())).contains("version 2"));
        assert!(
            err(&with_header(&f, |v| v["layers"] = serde_json::json!([28, 32, 5])))
                .contains("layers")
        );
        let missing = err(&with_header(&f, |v| {
            v.as_object_mut().unwrap().remove("training");
        }));
        assert!(missing.contains("missing field `training`"), "{missing}");
        let no_layers = err(&with_header(&f, |v| {
            v.as_object_mut().unwrap().remove("layers");
        }));
        assert!(no_layers.contains("`layers`"), "{no_layers}");
        assert!(err(&with_header(&f, |v| v["algorithm"] = "ppo".into())).contains("ppo"));
        let q = ql_file();
        assert!(
            err(&with_header(&q, |v| v["discretisation"] = "other".into()))
                .contains("discretisation other")
        );
        assert!(err(&with_header(&q, |v| v["n_states"] = 10.into())).contains("10 Q-table"));
        // not JSON at all
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&3u32.to_le_bytes());
        bytes.extend_from_slice(b"{{{");
        bytes.extend_from_slice(&[0; 8]);
        assert!(err(&bytes).contains("header is not valid"));
        // unknown fields are tolerated
        let extra = with_header(&f, |v| v["comment"] = "hi".into());
        assert_eq!(PolicyFile::from_bytes(&extra, "x").unwrap(), f);
    }

    #[test]
    fn refuses_wrong_sizes_checksum_and_nan() {
        let f = dqn_file();
        let json = serde_json::to_vec(&f.header).unwrap();
        let mut payload = f.policy.payload();
        // payload one value short, with a valid checksum: a size error, not truncation
        let short = assemble(&json, &payload[1..]);
        assert!(
            err(&short).contains("announces 6341 f32"),
            "{}",
            err(&short)
        );
        let mut long = payload.clone();
        long.push(0.0);
        assert!(err(&assemble(&json, &long)).contains("payload holds 25368 bytes"));
        // a DQN header over a QL payload
        let ql_payload = ql_file().policy.payload();
        assert!(err(&assemble(&json, &ql_payload)).contains("payload"));
        // a flipped payload bit
        let mut bytes = f.to_bytes().unwrap();
        let n = bytes.len();
        bytes[n - 100] ^= 1;
        assert!(err(&bytes).contains("checksum"));
        // flipped checksum
        let mut bytes = f.to_bytes().unwrap();
        bytes[n - 1] ^= 0x80;
        assert!(err(&bytes).contains("checksum"));
        // NaN / inf weights, with a valid checksum
        payload[1800] = f32::NAN;
        let nan = err(&assemble(&json, &payload));
        assert!(nan.contains("b1[8] is NaN"), "{nan}");
        payload[1800] = f32::INFINITY;
        assert!(err(&assemble(&json, &payload)).contains("inf"));
        // and saving refuses them
        let mut net = Mlp::new_seeded(1);
        net.w2[(1, 2)] = f32::NAN;
        let bad = PolicyFile::new(LoadedPolicy::Dqn(net), hyper(), training(), "now");
        assert!(bad.to_bytes().unwrap_err().to_string().contains("w2[1,2]"));
        let mut t = QTable::new(0.0);
        t.q_mut(3).unwrap()[4] = f32::NEG_INFINITY;
        let bad = PolicyFile::new(LoadedPolicy::QTable(t), hyper(), training(), "now");
        assert!(
            bad.to_bytes()
                .unwrap_err()
                .to_string()
                .contains("state 3 action 4")
        );
        // header/policy disagreement refused on save
        let mut mixed = dqn_file();
        mixed.header = ql_file().header;
        assert!(mixed.to_bytes().is_err());
    }

    #[test]
    fn missing_file_is_one_line() {
        let e = PolicyFile::load("/nonexistent/dir/p.floepol")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("cannot read policy file /nonexistent/dir/p.floepol"),
            "{e}"
        );
        assert!(!e.contains('\n'));
    }

    #[test]
    fn never_panics_on_corruption() {
        // A small xorshift so the test is deterministic.
        let mut s = 0x1234_5678_9abc_def0u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for f in [dqn_file(), ql_file()] {
            let bytes = f.to_bytes().unwrap();
            let n = bytes.len();
            // every truncation in the preamble and header, then a sample of the rest
            let h = 12 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
            for cut in (0..h + 64).chain((h..n).step_by(97)) {
                assert!(
                    PolicyFile::from_bytes(&bytes[..cut], "t").is_err(),
                    "cut {cut}"
                );
            }
            for _ in 0..3000 {
                let mut b = bytes.clone();
                let flips = 1 + rnd() % 4;
                for _ in 0..flips {
                    let i = (rnd() % n as u64) as usize;
                    // bias towards the header, where parsing happens
                    let i = if rnd() % 2 == 0 { i % h } else { i };
                    b[i] ^= 1 << (rnd() % 8);
                }
                if b != bytes {
                    assert!(PolicyFile::from_bytes(&b, "t").is_err());
                }
            }
            // random garbage behind a valid magic, and huge header lengths
            for _ in 0..500 {
                let len = (rnd() % 200) as usize;
                let mut b = MAGIC.to_vec();
                b.extend((0..len).map(|_| rnd() as u8));
                let _ = PolicyFile::from_bytes(&b, "t");
            }
            let mut b = MAGIC.to_vec();
            b.extend_from_slice(&u32::MAX.to_le_bytes());
            assert!(err(&b).contains("truncated"));
        }
    }
}
