//! Creating a node safely. iceoryx2 0.10 keeps one management file per prefix under /dev/shm
//! (`<prefix><hash>_node.<version>.global_mgmt`), created world-writable. Emptied by anybody, it
//! makes every later `NodeBuilder::create` on the prefix wait forever while running nodes go
//! on. So [`create_node`] refuses an empty file with a clear error, a watchdog ends a creation
//! that hangs anyway, and the file is made owner-only once a node has it open
//! (deploy/README.md).

use crate::{config, WireError};
use iceoryx2::prelude::*;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long node creation may take before the watchdog takes it for hung.
pub const NODE_CREATE_TIMEOUT: Duration = Duration::from_secs(10);
/// Exit status of a process whose node creation hung (EX_TEMPFAIL).
pub const EXIT_NODE_HUNG: i32 = 75;

/// The management files of `prefix` under /dev/shm (one per iceoryx2 version that used it).
pub fn management_files(prefix: &str) -> Vec<PathBuf> {
    crate::shm_files(prefix)
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| is_management_file(prefix, &n.to_string_lossy())))
        .collect()
}

/// `<prefix>` + 40 hex digits + `_node.` ... `.global_mgmt`: exactly this prefix's file, not
/// that of a longer prefix starting with it.
fn is_management_file(prefix: &str, name: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else { return false };
    let (hash, tail) = rest.split_at(rest.len().min(40));
    !prefix.is_empty()
        && hash.len() == 40
        && hash.bytes().all(|b| b.is_ascii_hexdigit())
        && tail.starts_with("_node.")
        && tail.ends_with(".global_mgmt")
}

/// Refuses a prefix whose management file is empty. A file being created is empty for an
/// instant, so an empty one is looked at again for half a second before it is refused.
pub fn check_management_file(prefix: &str) -> Result<(), WireError> {
    let t0 = Instant::now();
    loop {
        let empty = management_files(prefix).into_iter().find(|p| std::fs::metadata(p).is_ok_and(|m| m.len() == 0));
        match empty {
            None => return Ok(()),
            Some(p) if t0.elapsed() > Duration::from_millis(500) => {
                return Err(WireError::TruncatedManagement {
                    path: p.display().to_string(),
                    prefix: prefix.to_string(),
                })
            }
            Some(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

/// Makes this user's management files of `prefix` readable and writable by their owner only,
/// like every other file iceoryx2 makes for a service. Returns the files another user owns
/// (those stay as they are: only their owner may change them).
pub fn restrict_management_files(prefix: &str) -> Vec<PathBuf> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let me = rustix::process::geteuid().as_raw();
    let mut foreign = Vec::new();
    for p in management_files(prefix) {
        match std::fs::metadata(&p) {
            Ok(m) if m.uid() == me => {
                if m.mode() & 0o077 != 0 {
                    let _ = std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600));
                }
            }
            Ok(_) => foreign.push(p),
            Err(_) => {}
        }
    }
    foreign
}

/// Creates a node on `prefix`: the prefix checked, an emptied management file refused, a
/// creation that hangs anyway ended by a watchdog after [`NODE_CREATE_TIMEOUT`] (it prints why
/// and exits the process with [`EXIT_NODE_HUNG`]: a process that cannot make its node cannot
/// serve, and a restart by its supervisor is the way out), and the management file made
/// owner-only.
pub fn create_node<S: Service>(prefix: &str) -> Result<Node<S>, WireError> {
    create_node_within(prefix, NODE_CREATE_TIMEOUT)
}

/// [`create_node`] with another watchdog timeout.
pub fn create_node_within<S: Service>(prefix: &str, timeout: Duration) -> Result<Node<S>, WireError> {
    let cfg = config(prefix)?;
    check_management_file(prefix)?;
    let (done, wait) = std::sync::mpsc::channel::<()>();
    let owned = prefix.to_string();
    let watchdog = std::thread::Builder::new()
        .name("node-watchdog".into())
        .spawn(move || {
            if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = wait.recv_timeout(timeout) {
                let files: Vec<String> = management_files(&owned).iter().map(|p| p.display().to_string()).collect();
                eprintln!(
                    "creating the iceoryx2 node on prefix {owned:?} did not finish within {} s; its management \
                     file ({}) is likely damaged. Stop every gentrack process of this prefix and remove it, or use \
                     another prefix (deploy/README.md)",
                    timeout.as_secs_f64(),
                    if files.is_empty() { "not found".to_string() } else { files.join(", ") }
                );
                std::process::exit(EXIT_NODE_HUNG);
            }
        })
        .map_err(|e| WireError::Node { prefix: prefix.to_string(), detail: format!("starting the watchdog: {e}") })?;
    let node = NodeBuilder::new().config(&cfg).create::<S>();
    let _ = done.send(());
    let _ = watchdog.join();
    let node = node.map_err(|e| WireError::Node { prefix: prefix.to_string(), detail: e.to_string() })?;
    restrict_management_files(prefix);
    Ok(node)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_prefix_own_management_file_matches() {
        let hash = "0354a209029e7d094a819e2d4030ea331e6caaf0";
        assert!(is_management_file("gentrack_", &format!("gentrack_{hash}_node.0_10_0.global_mgmt")));
        assert!(!is_management_file("gentrack_", &format!("gentrack_x{hash}_node.0_10_0.global_mgmt")));
        assert!(!is_management_file("gentrack_", &format!("gentrack_{hash}_1234.data")));
        assert!(!is_management_file("", &format!("{hash}_node.0_10_0.global_mgmt")));
    }
}
