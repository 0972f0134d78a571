//! The daemon binary's configuration check, run as a user would. Testing this package also
//! builds `target/<profile>/gentrackd`, which the CLI's integration tests start as a process,
//! so `cargo test --workspace` works on a fresh clone.
use std::process::Command;

fn daemon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gentrackd"))
}

#[test]
fn the_shipped_config_is_valid() {
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/gentrackd.toml");
    let o = daemon().args(["--config", cfg, "--check-config"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("configuration valid"));
}

#[test]
fn a_parameter_out_of_range_names_the_file_camera_and_value() {
    let d = std::env::temp_dir().join(format!("gentrackd-config-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("bad.toml");
    std::fs::write(&f, "[[camera]]\nname = \"a\"\n[camera.params]\nweak.max_age = 0\n").unwrap();
    let o = daemon().arg("--config").arg(&f).arg("--check-config").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("bad.toml") && err.contains("camera \"a\"") && err.contains("weak.max_age"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}
