//! The companion tools without a daemon: each says what it is waiting for and gives up with a
//! reason instead of hanging or exiting 0 with nothing.

mod common;
use common::*;

use std::time::Duration;

#[test]
fn stats_without_a_daemon_says_so_and_times_out() {
    let p = prefix("nostats");
    let c = bin()
        .args(["stats", "--camera", "none", "--iox-prefix", &p, "--timeout", "1.5"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let o = c.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("waiting for gentrackd on camera none"), "{err}");
    assert!(err.contains("no stats from gentrackd"), "{err}");
}

#[test]
fn tap_without_a_daemon_fails_with_a_reason_and_no_rows() {
    let p = prefix("notap");
    let dir = tmpdir("notap");
    let c = bin()
        .args(["tap", "--camera", "none", "--iox-prefix", &p, "--idle-exit", "1", "--wait-secs", "1", "--out"])
        .arg(dir.join("rows.txt"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let status = wait(c, Duration::from_secs(30));
    assert!(!status.success(), "tap exited 0 having received nothing");
    assert_eq!(std::fs::read_to_string(dir.join("rows.txt")).unwrap(), "");
}

#[test]
fn track_warns_about_an_empty_detection_file() {
    let dir = tmpdir("emptydet");
    std::fs::write(dir.join("det.txt"), "").unwrap();
    let o = bin()
        .arg("track")
        .arg("--det")
        .arg(dir.join("det.txt"))
        .arg("--out")
        .arg(dir.join("out.txt"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds no detections"), "{o:?}");
}
