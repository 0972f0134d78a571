//! Names a deployment is made of: the iceoryx2 prefix and the camera names. One check for
//! every source (flags, environment, TOML), so a bad name is refused at start, not retried.

use crate::WireError;

/// Longest prefix: iceoryx2 adds a 40-character hash and a file suffix to it under /dev/shm.
pub const MAX_PREFIX_LEN: usize = 64;
/// Longest camera name: it is part of every service name (`gentrack/<camera>/detections`).
pub const MAX_CAMERA_LEN: usize = 64;

/// Checks an iceoryx2 global prefix: 1 to [`MAX_PREFIX_LEN`] letters, digits, '_', '-' or '.'.
pub fn check_prefix(prefix: &str) -> Result<(), WireError> {
    let bad = |reason| Err(WireError::BadPrefix { prefix: prefix.to_string(), reason });
    if prefix.is_empty() {
        return bad("is empty");
    }
    if prefix.len() > MAX_PREFIX_LEN {
        return bad("is longer than 64 characters");
    }
    if !prefix.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.') {
        return bad("may hold only letters, digits, '_', '-' and '.'");
    }
    Ok(())
}

/// Checks a camera name: 1 to [`MAX_CAMERA_LEN`] letters, digits, '_' or '-'.
pub fn check_camera(name: &str) -> Result<(), WireError> {
    let bad = |reason| Err(WireError::BadCamera { name: name.to_string(), reason });
    if name.is_empty() {
        return bad("is empty");
    }
    if name.len() > MAX_CAMERA_LEN {
        return bad("is longer than 64 characters");
    }
    if !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
        return bad("may hold only letters, digits, '_' and '-'");
    }
    Ok(())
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
