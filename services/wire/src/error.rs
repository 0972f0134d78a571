//! The wire crate's errors: one enum, each variant a sentence a user can act on.

/// What can go wrong opening a camera's services or a node.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// The iceoryx2 prefix cannot name files under /dev/shm.
    #[error("iceoryx2 prefix {prefix:?} {reason}")]
    BadPrefix { prefix: String, reason: &'static str },
    /// The camera name cannot be part of a service name.
    #[error("camera name {name:?} {reason}")]
    BadCamera { name: String, reason: &'static str },
    /// A service could not be opened or created.
    #[error("service {service}: {detail}{hint}")]
    Service { service: String, detail: String, hint: &'static str },
    /// A port (publisher, subscriber, notifier, listener) could not be made.
    #[error("{what} of {service}: {detail}{hint}")]
    Port { what: &'static str, service: String, detail: String, hint: &'static str },
    /// The node could not be created.
    #[error("creating the iceoryx2 node on prefix {prefix:?}: {detail}")]
    Node { prefix: String, detail: String },
    /// iceoryx2's management file of the prefix was emptied: every new node would wait forever.
    #[error(
        "iceoryx2's management file {path} is empty (truncated by another process?): no new node can start on \
         prefix {prefix:?}. Stop every gentrack process of this prefix and remove the file, or use another \
         prefix; deploy/README.md says how to keep other users from writing it"
    )]
    TruncatedManagement { path: String, prefix: String },
    /// A WaitSet could not be made or waited on.
    #[error("waitset: {0}")]
    WaitSet(String),
    /// The site name cannot be a key segment.
    #[error("site name {site:?} must be 1 to 64 letters, digits, '_', '-' or '.'")]
    BadSite { site: String },
    /// A Zenoh session, publisher or subscriber could not be made.
    #[error("{what}: {detail}")]
    Zenoh { what: String, detail: String },
    /// A sample could not be received.
    #[error("receiving from {service}: {detail}")]
    Receive { service: String, detail: String },
}

/// The hint for a service or port that a squatter holds.
pub(crate) const SQUATTER_HINT: &str = ": another process holds it with other types or settings (an older gentrack, \
     or a foreign program) or uses all its publisher slots; stop that process, or give this camera another name \
     or the deployment another prefix";
