//! Helpers shared by the integration tests: the binaries, scratch folders, unique iceoryx2
//! prefixes, and waiting for a child with a watchdog instead of a timing assertion.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// The `gentrack` binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gentrack"))
}

/// The `gentrackd` binary built beside it.
pub fn daemon_bin() -> Command {
    Command::new(PathBuf::from(env!("CARGO_BIN_EXE_gentrack")).with_file_name("gentrackd"))
}

/// `gentrack sim` of the crowd scene into `d`: `n` frames of scene `seed`.
pub fn sim_crowd(d: &std::path::Path, n: usize, seed: u64) {
    let s = bin()
        .args(["sim", "--scene", "crowd", "--frames", &n.to_string(), "--seed", &seed.to_string(), "--out"])
        .arg(d)
        .status()
        .unwrap();
    assert!(s.success());
}

/// A fresh scratch folder for one test, removed with everything in it when the test ends
/// (the deployment test alone puts 440 MB of binaries in one).
pub fn tmpdir(name: &str) -> Scratch {
    Scratch(tempfile::Builder::new().prefix(&format!("gentrack-test-{name}-")).tempdir().unwrap())
}

/// See [`tmpdir`]; reads as the folder's path.
pub struct Scratch(tempfile::TempDir);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        self.0.path()
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        self.0.path()
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.path().as_os_str()
    }
}

/// An iceoryx2 prefix no other test uses. It reads as the prefix string; when the test ends
/// it removes the one file iceoryx2 leaves under /dev/shm for it.
pub fn prefix(name: &str) -> Prefix {
    Prefix(format!("gtt{}{name}_", std::process::id()))
}

/// See [`prefix`].
pub struct Prefix(String);

impl std::ops::Deref for Prefix {
    type Target = String;
    fn deref(&self) -> &String {
        &self.0
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        gentrack_wire::remove_prefix_files(&self.0);
    }
}

/// Waits for `c`, killing it and failing the test after `limit`.
pub fn wait(mut c: Child, limit: Duration) -> ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = c.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = c.kill();
            panic!("process did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends `sig` to a child (rustix, no `kill` subprocess).
pub fn signal(c: &Child, sig: rustix::process::Signal) {
    let pid = rustix::process::Pid::from_raw(c.id() as i32).expect("a child's pid");
    rustix::process::kill_process(pid, sig).expect("signal sent");
}
