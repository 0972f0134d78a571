//! Names a deployment is made of: the iceoryx2 prefix and the camera names. One check for
//! every source (flags, environment, TOML), so a bad name is refused at start, not retried.

use crate::WireError;

/// Longest prefix: iceoryx2 adds a 40-character hash and a file suffix to it under /dev/shm.
pub const MAX_PREFIX_LEN: usize = 64;
/// Longest camera name: it is part of every service name (`gentrack/<camera>/detections`).
pub const MAX_CAMERA_LEN: usize = 64;

/// What is wrong with `name` for a rule of `max` bytes of letters, digits and `extra`
/// (`allowed` says which, for the message); None when nothing is.
fn problem(name: &str, max: usize, extra: &[u8], allowed: &'static str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty")
    } else if name.len() > max {
        Some("is longer than 64 characters")
    } else if !name.bytes().all(|b| b.is_ascii_alphanumeric() || extra.contains(&b)) {
        Some(allowed)
    } else {
        None
    }
}

/// Checks an iceoryx2 global prefix: 1 to [`MAX_PREFIX_LEN`] letters, digits, '_', '-' or '.'.
pub fn check_prefix(prefix: &str) -> Result<(), WireError> {
    match problem(prefix, MAX_PREFIX_LEN, b"_-.", "may hold only letters, digits, '_', '-' and '.'") {
        Some(reason) => Err(WireError::BadPrefix { prefix: prefix.to_string(), reason }),
        None => Ok(()),
    }
}

/// Checks a camera name: 1 to [`MAX_CAMERA_LEN`] letters, digits, '_' or '-'.
pub fn check_camera(name: &str) -> Result<(), WireError> {
    match problem(name, MAX_CAMERA_LEN, b"_-", "may hold only letters, digits, '_' and '-'") {
        Some(reason) => Err(WireError::BadCamera { name: name.to_string(), reason }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_and_cameras_are_checked() {
        assert!(check_prefix("gentrack_").is_ok());
        for p in ["", "a/b", "a b", &"x".repeat(300)] {
            assert!(check_prefix(p).is_err(), "{p:?}");
        }
        assert!(check_camera("barn-1").is_ok());
        for c in ["", "a/b", "a.b", &"c".repeat(300)] {
            assert!(check_camera(c).is_err(), "{c:?}");
        }
        let e = check_prefix("a/b").unwrap_err().to_string();
        assert_eq!(e, "iceoryx2 prefix \"a/b\" may hold only letters, digits, '_', '-' and '.'");
    }
}
