//! The Python detector adapter end to end: its ctypes layouts equal the wire crate's, and a
//! Python process publishing frames and detections is tracked by gentrackd (booted in-process).
//! Needs a Python with the `iceoryx2==0.10.0` wheel: `$GENTRACK_PYTHON`, else `python3`
//! (.ci/run installs one); skipped, with the reason printed, when none is found.

mod common;
use gentrackd::{run, DaemonConfig};
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

fn python() -> Option<String> {
    let py = std::env::var("GENTRACK_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py).args(["-c", "import iceoryx2"]).output().map(|o| o.status.success()).unwrap_or(false);
    if ok {
        Some(py)
    } else {
        eprintln!("skipping: {py} cannot import iceoryx2 (pip install iceoryx2==0.10.0, or set GENTRACK_PYTHON)");
        None
    }
}

fn adapter_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../detector-py")
}

#[test]
fn python_layouts_match_the_wire_crate() {
    let Some(py) = python() else { return };
    let o = Command::new(&py).args(["-m", "gentrack_detector.wire"]).current_dir(adapter_dir()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    use gentrack_wire as w;
    use iceoryx2::prelude::ZeroCopySend;
    use std::mem::{align_of, size_of};
    // SAFETY: type_name only returns a static string.
    let want = unsafe {
        serde_json::json!({
            w::DetectionListHeader::type_name(): [size_of::<w::DetectionListHeader>(), align_of::<w::DetectionListHeader>()],
            w::WireDetection::type_name(): [size_of::<w::WireDetection>(), align_of::<w::WireDetection>()],
            w::FrameHeader::type_name(): [size_of::<w::FrameHeader>(), align_of::<w::FrameHeader>()],
        })
    };
    assert_eq!(got, want);
}

/// At 30 fps the frame subscriber's 8-deep queue outlasts a 250 ms stall of the daemon on a
/// loaded machine.
#[test]
fn a_python_detector_is_tracked_by_the_daemon() {
    let Some(py) = python() else { return };
    let prefix = common::prefix("py");
    let mut cfg = DaemonConfig::new("pycam");
    cfg.iox_prefix = prefix.clone();
    cfg.frame_wait = Duration::from_millis(500);
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let daemon = std::thread::spawn(move || run(&cfg, &s).unwrap());
    let status = Command::new(&py)
        .args([
            "-m",
            "gentrack_detector.synthetic",
            "--camera",
            "pycam",
            "--iox-prefix",
            &prefix,
            "--frames",
            "30",
            "--fps",
            "30",
        ])
        .current_dir(adapter_dir())
        .status()
        .unwrap();
    assert!(status.success());
    std::thread::sleep(Duration::from_millis(700));
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap();
    assert_eq!(sum.frames, 30, "{sum:?}");
    assert_eq!(sum.frames_missing, 0, "every list met its frame: {sum:?}");
    assert_eq!(sum.rejections.detections(), 0);
    assert_eq!(sum.published, 30);
}
