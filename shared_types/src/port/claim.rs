//! [`Claim`]: a role in a namespace (`floe-sim` in `demo`, the supervisor of `demo`) that one
//! process at a time may hold, so a second stack started in a namespace that is in use is
//! refused with one clear line instead of being silently cross-wired with the first.
//!
//! A claim is the iceoryx2 event service `floe/<ns>/claim/<role>` admitting a single notifier:
//! the holder's. It is released when the holder drops it or exits, and, when the holder was
//! killed, by the next sweep for dead nodes (every [`FloeNode`] sweeps as it is created, so a
//! process restarted after a crash gets its role back). Claims are not topics: `floe topic
//! list` does not show them.
//!
//! ```
//! use shared_types::{ClaimError, FloeNode, Namespace};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-claim-{}", std::process::id()))?;
//! let first = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let second = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let held = first.claim("floe-doc")?;
//! let refused = second.claim("floe-doc").unwrap_err();
//! assert!(matches!(refused, ClaimError::Taken { .. }));
//! assert!(refused.to_string().contains("already has a running floe-doc"));
//! drop(held);
//! let _now_mine = second.claim("floe-doc")?;
//! # Ok(())
//! # }
//! ```

use core::fmt;

use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;

use super::discovery::ServiceNode;
use super::{FloeNode, Ipc, iox};
use crate::topics::Namespace;

/// A role in a namespace held by this process until dropped.
pub struct Claim {
    role: String,
    ns: Namespace,
    _notifier: Notifier<Ipc>,
    _service: EventFactory<Ipc>,
}

impl fmt::Debug for Claim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Claim")
            .field("role", &self.role)
            .field("ns", &self.ns)
            .finish_non_exhaustive()
    }
}

impl Claim {
    /// The role held.
    pub fn role(&self) -> &str {
        &self.role
    }

    /// The namespace it is held in.
    pub fn namespace(&self) -> Namespace {
        self.ns
    }
}

/// A role could not be claimed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ClaimError {
    /// Another live process holds the role.
    #[error(
        "namespace {ns} already has a running {role}, {holder}: stop that stack first, or start this one with another --ns"
    )]
    Taken {
        /// The namespace.
        ns: Namespace,
        /// The role.
        role: String,
        /// Who holds it, e.g. `floe-sim (pid 4242)`.
        holder: String,
    },
    /// The role is not a valid part of a service name (ASCII letters, digits, `-`, `_`).
    #[error("{role:?} is not a valid role name (letters, digits, '-' and '_')")]
    InvalidRole {
        /// The role.
        role: String,
    },
    /// The claim's service could not be opened.
    #[error("cannot open the claim of {role} in namespace {ns}: {cause}")]
    Service {
        /// The namespace.
        ns: Namespace,
        /// The role.
        role: String,
        /// What iceoryx2 reported.
        cause: EventOpenOrCreateError,
    },
    /// The claim's notifier could not be created for another reason than a holder.
    #[error("cannot claim {role} in namespace {ns}: {cause}")]
    Notifier {
        /// The namespace.
        ns: Namespace,
        /// The role.
        role: String,
        /// What iceoryx2 reported.
        cause: NotifierCreateError,
    },
}

impl FloeNode {
    /// Claims `role` in this node's namespace for as long as the returned [`Claim`] lives.
    pub fn claim(&self, role: &str) -> Result<Claim, ClaimError> {
        let valid = !role.is_empty()
            && role.len() <= 64
            && role
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if !valid {
            return Err(ClaimError::InvalidRole {
                role: role.to_owned(),
            });
        }
        let ns = *self.namespace();
        let name = claim_service_name(ns, role)?;
        let taken = || ClaimError::Taken {
            ns,
            role: role.to_owned(),
            holder: self.claim_holder(&name),
        };
        let service = iox(|| {
            self.node
                .service_builder(&name)
                .event()
                .event_id_max_value(0)
                .max_notifiers(1)
                .max_listeners(1)
                // the holder and one process at a time finding out that it is taken
                .max_nodes(2)
                .open_or_create()
        });
        let service = match service {
            Ok(s) => s,
            Err(EventOpenOrCreateError::EventOpenError(
                EventOpenError::ExceedsMaxNumberOfNodes,
            )) => {
                return Err(taken());
            }
            Err(cause) => {
                return Err(ClaimError::Service {
                    ns,
                    role: role.to_owned(),
                    cause,
                });
            }
        };
        match iox(|| service.notifier_builder().create()) {
            Ok(notifier) => Ok(Claim {
                role: role.to_owned(),
                ns,
                _notifier: notifier,
                _service: service,
            }),
            Err(NotifierCreateError::ExceedsMaxSupportedNotifiers) => Err(taken()),
            Err(cause) => Err(ClaimError::Notifier {
                ns,
                role: role.to_owned(),
                cause,
            }),
        }
    }

    /// Who holds the claim `name`, as `floe-sim (pid 4242)` (best effort).
    fn claim_holder(&self, name: &ServiceName) -> String {
        let nodes = self
            .nodes_of(name, MessagingPattern::Event)
            .unwrap_or_default();
        ServiceNode::describe(&nodes).unwrap_or_else(|| "another process".to_owned())
    }
}

fn claim_service_name(ns: Namespace, role: &str) -> Result<ServiceName, ClaimError> {
    iox(|| ServiceName::new(&format!("floe/{ns}/claim/{role}"))).map_err(|_| {
        ClaimError::InvalidRole {
            role: role.to_owned(),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(ns: Namespace) -> FloeNode {
        FloeNode::builder("floe-claim-test")
            .namespace(ns)
            .create()
            .unwrap()
    }

    #[test]
    fn a_role_is_held_once_per_namespace_and_freed_on_drop() {
        let ns = Namespace::new(&format!("claim-{}", std::process::id())).unwrap();
        let other_ns = Namespace::new(&format!("claim-o-{}", std::process::id())).unwrap();
        let (a, b, c) = (node(ns), node(ns), node(other_ns));
        let held = a.claim("floe-sim").unwrap();
        assert_eq!((held.role(), held.namespace()), ("floe-sim", ns));
        let e = b.claim("floe-sim").unwrap_err();
        let line = e.to_string();
        assert!(
            line.contains(&format!("namespace {ns} already has a running floe-sim")),
            "{line}"
        );
        assert!(
            line.contains(&format!("pid {}", std::process::id())),
            "{line}"
        );
        // a third asker is refused too, while the second still holds its node open
        let e = node(ns).claim("floe-sim").unwrap_err();
        assert!(matches!(e, ClaimError::Taken { .. }), "{e}");
        // other roles, other namespaces: free
        let _drive = b.claim("floe-drive").unwrap();
        let _sim_elsewhere = c.claim("floe-sim").unwrap();
        drop(held);
        let _now_b = b.claim("floe-sim").unwrap();
        for bad in ["", "a/b", "x y", "é"] {
            assert!(
                matches!(a.claim(bad), Err(ClaimError::InvalidRole { .. })),
                "{bad:?}"
            );
        }
    }
}
