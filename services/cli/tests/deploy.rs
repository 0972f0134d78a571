//! Deployable as shipped: `deploy/install.sh` into a scratch root puts every file in place, the
//! installed configuration passes its own checks, and `systemd-analyze verify` accepts the
//! installed units (run on copies whose paths point into the scratch root; skipped, with the
//! reason printed, without systemd-analyze).

mod common;
use common::*;
use std::path::PathBuf;
use std::process::Command;

#[test]
fn install_sh_into_a_scratch_root_gives_units_systemd_accepts() {
    let bin_dir = PathBuf::from(env!("CARGO_BIN_EXE_gentrack")).parent().unwrap().to_path_buf();
    if !bin_dir.join("gentrackd").is_file() || !bin_dir.join("gentrack-monitor").is_file() {
        eprintln!("skipping: gentrackd and gentrack-monitor are not built beside gentrack (cargo build --release)");
        return;
    }
    let root = tmpdir("install-root");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/install.sh");
    let o = Command::new("sh").arg(&script).arg("--root").arg(&root).arg("--bin").arg(&bin_dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let units = ["gentrackd", "gentrack-detector@", "gentrack-bridge", "gentrack-monitor", "gentrack-web"];
    for f in ["usr/local/bin/gentrackd", "usr/local/bin/gentrack", "usr/local/bin/gentrack-monitor"]
        .iter()
        .map(|f| f.to_string())
        .chain(
            ["gentrackd.toml", "iceoryx2.toml", "barn-zones.toml", "zenoh/bridge.json5"]
                .map(|f| format!("etc/gentrack/{f}")),
        )
        .chain(units.map(|u| format!("etc/systemd/system/{u}.service")))
        .chain(["usr/lib/tmpfiles.d/gentrack.conf".to_string()])
    {
        assert!(root.join(&f).is_file(), "{f} not installed");
    }
    // A second run keeps the site's configuration.
    std::fs::write(root.join("etc/gentrack/barn-zones.toml"), "lying_class = 1\n").unwrap();
    let o = Command::new("sh").arg(&script).arg("--root").arg(&root).arg("--bin").arg(&bin_dir).output().unwrap();
    assert!(o.status.success());
    assert_eq!(std::fs::read_to_string(root.join("etc/gentrack/barn-zones.toml")).unwrap(), "lying_class = 1\n");
    // The installed configuration passes the checks the units run before starting.
    let etc = root.join("etc/gentrack");
    let ok = Command::new(root.join("usr/local/bin/gentrackd"))
        .arg("--config")
        .arg(etc.join("gentrackd.toml"))
        .arg("--check-config")
        .output()
        .unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let ok = Command::new(root.join("usr/local/bin/gentrack-monitor"))
        .arg("--config")
        .arg(etc.join("barn-zones.toml"))
        .arg("--check-config")
        .output()
        .unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    if Command::new("systemd-analyze").arg("--version").output().is_err() {
        eprintln!("skipping systemd-analyze verify: systemd-analyze is not installed");
        return;
    }
    // The units name their run-time paths; their copies here name the scratch root's.
    let here = root.join("verify");
    std::fs::create_dir_all(&here).unwrap();
    let prefix = root.display().to_string();
    let mut files = Vec::new();
    for u in units {
        let text = std::fs::read_to_string(root.join(format!("etc/systemd/system/{u}.service"))).unwrap();
        let text = text.replace("/usr/local/bin/", &format!("{prefix}/usr/local/bin/"));
        std::fs::write(here.join(format!("{u}.service")), text).unwrap();
        // A template is verified as one of its instances.
        let instance = if u.ends_with('@') { format!("{u}cam0.service") } else { format!("{u}.service") };
        files.push(here.join(instance));
    }
    let o = Command::new("systemd-analyze").arg("verify").args(&files).current_dir(&here).output().unwrap();
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && said.trim().is_empty(), "systemd-analyze verify: {said}");
}
