//! Track lists beyond one host: gentrackd -> `gentrack bridge` -> Zenoh over TCP on loopback
//! (multicast scouting off) -> remote consumers in other processes, against a local tap on the
//! same run. The Python reader needs PyPI's `eclipse-zenoh==1.10.2` in `$GENTRACK_PYTHON`
//! (.ci/run installs it); without it that part is skipped with the reason printed.

mod common;
use common::*;

use rustix::process::Signal;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A TCP port free on loopback now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A child whose stderr lines are read on a thread (and echoed, for the test's log).
struct Talking {
    child: Option<Child>,
    lines: mpsc::Receiver<String>,
}

/// A test that fails leaves no process behind.
impl Drop for Talking {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Talking {
    fn spawn(mut c: Command, name: &'static str) -> Self {
        let mut child = c.stderr(Stdio::piped()).spawn().unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                eprintln!("[{name}] {l}");
                let _ = tx.send(l);
            }
        });
        Talking { child: Some(child), lines }
    }

    fn child(&self) -> &Child {
        self.child.as_ref().expect("running")
    }

    /// The process, no longer killed on drop.
    fn take(mut self) -> Child {
        self.child.take().expect("running")
    }

    /// Waits (at most 30 s) for a line containing `what`.
    fn expect(&self, what: &str) {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(30) {
            if let Ok(l) = self.lines.recv_timeout(Duration::from_millis(100)) {
                if l.contains(what) {
                    return;
                }
            }
        }
        panic!("no line with {what:?} within 30 s");
    }
}

fn daemon(p: &str, camera: &str) -> Talking {
    let mut c = daemon_bin();
    c.args(["--camera", camera, "--iox-prefix", p]);
    Talking::spawn(c, "gentrackd")
}

fn bridge(p: &str, camera: &str, ep: &str) -> Talking {
    bridge_with(p, camera, ep, &[])
}

fn bridge_with(p: &str, camera: &str, ep: &str, extra: &[&str]) -> Talking {
    let mut c = bin();
    c.args(["bridge", "--camera", camera, "--site", "farm", "--zenoh-listen", ep, "--iox-prefix", p]).args(extra);
    Talking::spawn(c, "bridge")
}

fn remote_tap(camera: &str, ep: &str, out: &Path, extra: &[&str]) -> Talking {
    let mut c = bin();
    c.args(["tap", "--camera", camera, "--site", "farm", "--zenoh-connect", ep]).args(extra).arg("--out").arg(out);
    Talking::spawn(c, "remote tap")
}

fn local_tap(p: &str, camera: &str, out: &Path, n: usize, latency: &Path) -> Child {
    bin()
        .args(["tap", "--camera", camera, "--iox-prefix", p, "--count", &n.to_string(), "--idle-exit", "20"])
        .arg("--out")
        .arg(out)
        .arg("--latency")
        .arg(latency)
        .spawn()
        .unwrap()
}

/// Replays `det` once `taps` track-list subscribers (taps, bridges, monitors) are there.
fn replay_for(p: &str, camera: &str, det: &Path, fps: u32, taps: usize) -> Child {
    bin()
        .args(["replay", "--camera", camera, "--iox-prefix", p, "--fps", &fps.to_string()])
        .args(["--wait-taps", &taps.to_string(), "--det"])
        .arg(det)
        .spawn()
        .unwrap()
}

fn replay(p: &str, camera: &str, det: &Path, fps: u32) -> Child {
    replay_for(p, camera, det, fps, 2)
}

fn stop(mut c: Child) {
    signal(&c, Signal::TERM);
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = c.kill();
            panic!("did not stop on SIGTERM within 10 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A Python that can import zenoh, or None with the reason printed.
fn python_with_zenoh() -> Option<String> {
    let py = std::env::var("GENTRACK_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py).args(["-c", "import zenoh"]).output().map(|o| o.status.success()).unwrap_or(false);
    if !ok {
        eprintln!("skipping the Python reader: {py} cannot import zenoh (pip install eclipse-zenoh==1.10.2, or set GENTRACK_PYTHON)");
        return None;
    }
    Some(py)
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Rows by frame id.
fn frames(rows: &str) -> std::collections::BTreeMap<u64, String> {
    let mut m = std::collections::BTreeMap::<u64, String>::new();
    for l in rows.lines() {
        let f = l.split(',').next().unwrap().parse().unwrap();
        let e = m.entry(f).or_default();
        e.push_str(l);
        e.push('\n');
    }
    m
}

#[test]
fn a_remote_tap_receives_every_list_as_the_local_tap_does() {
    let d = tmpdir("zenoh-rows");
    let p = prefix("zrows");
    let n = 300;
    sim_crowd(&d, n, 3);
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let daemon = daemon(&p, "cam0");
    // Every list must arrive, on a two-core box with eight processes beside the bridge: the
    // bridge waits for the network instead of dropping (the default drops under congestion).
    let bridge = bridge_with(&p, "cam0", &ep, &["--congestion", "block"]);
    bridge.expect("gentrack bridge: cam0 to zenoh keys gentrack/farm/<camera>");
    let n_s = n.to_string();
    let lat_path = d.join("remote.json");
    let lat_arg = lat_path.to_str().unwrap();
    let remote =
        remote_tap("cam0", &ep, &d.join("remote.txt"), &["--count", &n_s, "--idle-exit", "20", "--latency", lat_arg]);
    remote.expect("connected over zenoh");
    let py = python_with_zenoh().map(|py| {
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../zenoh-py/gentrack_zenoh.py");
        let mut c = Command::new(py);
        c.arg(script).args(["--connect", &ep, "--site", "farm", "--camera", "cam0", "--rows", "--count", &n_s]);
        c.stdout(std::fs::File::create(d.join("python.txt")).unwrap());
        let t = Talking::spawn(c, "python");
        t.expect("gentrack_zenoh: connected");
        t
    });
    // The monitor and the dashboard read the same lists and stats remotely.
    let monitor_bin = PathBuf::from(env!("CARGO_BIN_EXE_gentrack")).with_file_name("gentrack-monitor");
    let monitors = monitor_bin.is_file().then(|| {
        let remote_args = ["--site", "farm", "--zenoh-connect", &ep];
        let local_args = ["--iox-prefix", &p];
        [("remote", &remote_args[..]), ("local", &local_args[..])].map(|(side, args)| {
            let mut c = Command::new(&monitor_bin);
            c.args(["--camera", "cam0", "--count", &n_s, "--idle-exit", "20", "--summary-every", "1"])
                .args(args)
                .arg("--out")
                .arg(d.join(format!("monitor-{side}.jsonl")));
            Talking::spawn(c, "monitor")
        })
    });
    if let Some([remote, _]) = &monitors {
        remote.expect("connected over zenoh");
    }
    if monitors.is_none() {
        eprintln!("skipping the monitor: gentrack-monitor is not built beside gentrack");
    }
    let dashboard = bin()
        .args(["dashboard", "--camera", "cam0", "--site", "farm", "--zenoh-connect", &ep, "--plain", "--duration", "8"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    // Both remote readers are connected and subscribed before the first list is sent.
    bridge.expect("a remote subscriber is listening");
    std::thread::sleep(Duration::from_millis(500));
    let local = local_tap(&p, "cam0", &d.join("local.txt"), n, &d.join("local.json"));
    let taps = if monitors.is_some() { 3 } else { 2 };
    let rp = replay_for(&p, "cam0", &d.join("det.txt"), 100, taps);
    assert!(wait(rp, Duration::from_secs(60)).success());
    assert!(wait(local, Duration::from_secs(30)).success());
    assert!(wait(remote.take(), Duration::from_secs(30)).success());
    let local_rows = std::fs::read_to_string(d.join("local.txt")).unwrap();
    assert_eq!(frames(&local_rows).len(), n, "the local tap has every list");
    assert_eq!(
        std::fs::read_to_string(d.join("remote.txt")).unwrap(),
        local_rows,
        "remote rows differ from local ones"
    );
    let lat = json(&lat_path);
    assert_eq!((lat["count"].as_u64(), lat["missed"].as_u64()), (Some(n as u64), Some(0)), "{lat}");
    if let Some(t) = py {
        assert!(wait(t.take(), Duration::from_secs(30)).success());
        assert_eq!(
            std::fs::read_to_string(d.join("python.txt")).unwrap(),
            local_rows,
            "the Python reader's rows differ"
        );
    }
    let screen = dashboard.wait_with_output().unwrap();
    let screen = String::from_utf8_lossy(&screen.stdout);
    assert!(
        screen.lines().any(|l| l.starts_with("cam0") && l.split_whitespace().nth(2).is_some_and(|f| f != "0")),
        "the remote dashboard shows the camera's frames: {screen}"
    );
    if let Some(ms) = monitors {
        for m in ms {
            assert!(wait(m.take(), Duration::from_secs(30)).success());
        }
        // The same events and summaries, but for the wall-clock stamp each side computes.
        let events = |side: &str| -> Vec<serde_json::Value> {
            let text = std::fs::read_to_string(d.join(format!("monitor-{side}.jsonl"))).unwrap();
            text.lines()
                .map(|l| {
                    let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                    v.as_object_mut().unwrap().remove("time");
                    v
                })
                .collect()
        };
        let (remote, local) = (events("remote"), events("local"));
        assert!(local.len() > 2, "{local:?}");
        assert_eq!(remote, local, "the remote monitor differs from the local one");
    }
    stop(bridge.take());
    stop(daemon.take());
}

/// Resident memory of a process in KiB.
fn rss_kib(c: &Child) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{}/status", c.id())).unwrap();
    let l = s.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    l.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// Lines in a file (0 while it does not exist).
fn rows_in(p: &Path) -> usize {
    std::fs::read_to_string(p).map(|s| s.lines().count()).unwrap_or(0)
}

fn wait_rows(p: &Path, more_than: usize) {
    let t0 = Instant::now();
    while rows_in(p) <= more_than {
        assert!(t0.elapsed() < Duration::from_secs(30), "{} did not grow past {more_than} rows", p.display());
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The remote side absent, killed and restarted, a remote subscriber that stops reading, and
/// the bridge killed and restarted, all while a 60 fps stream runs: the daemon tracks every
/// list, the local tap misses none, the bridge's memory stays bounded, the remote tap comes
/// back by itself and counts what it lost, and every list it got equals the local one.
#[test]
fn the_bridge_and_its_remote_side_come_and_go() {
    let d = tmpdir("zenoh-faults");
    let p = prefix("zfault");
    let n = 900;
    sim_crowd(&d, n, 4);
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let daemon = daemon(&p, "cam0");
    let b1 = bridge(&p, "cam0", &ep);
    b1.expect("gentrack bridge: cam0 to zenoh keys");
    let local = local_tap(&p, "cam0", &d.join("local.txt"), n, &d.join("local.json"));
    // Nobody listens on the other side when the stream starts.
    let rp = replay(&p, "cam0", &d.join("det.txt"), 60);
    std::thread::sleep(Duration::from_secs(1));
    // A remote tap comes, receives, and is killed.
    let r1 = remote_tap("cam0", &ep, &d.join("r1.txt"), &["--idle-exit", "30"]);
    wait_rows(&d.join("r1.txt"), 0);
    let mut r1 = r1.take();
    r1.kill().unwrap();
    r1.wait().unwrap();
    // Another comes and stops reading for 2 s (SIGSTOP): a stalled subscriber.
    let lat = d.join("r2.json");
    let r2 = remote_tap("cam0", &ep, &d.join("r2.txt"), &["--idle-exit", "6", "--latency", lat.to_str().unwrap()]);
    wait_rows(&d.join("r2.txt"), 0);
    let before = rss_kib(b1.child());
    signal(r2.child(), Signal::STOP);
    std::thread::sleep(Duration::from_secs(2));
    let stalled = rss_kib(b1.child());
    signal(r2.child(), Signal::CONT);
    assert!(stalled < before + 8 * 1024, "bridge grew from {before} KiB to {stalled} KiB behind a stalled subscriber");
    // The bridge is killed and started again on the same endpoint; the remote tap finds it.
    let got = rows_in(&d.join("r2.txt"));
    let mut b1 = b1.take();
    b1.kill().unwrap();
    b1.wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let b2 = bridge(&p, "cam0", &ep);
    wait_rows(&d.join("r2.txt"), got);
    assert!(wait(rp, Duration::from_secs(60)).success(), "the daemon tracked every list");
    assert!(wait(local, Duration::from_secs(30)).success());
    assert!(wait(r2.take(), Duration::from_secs(30)).success());
    stop(b2.take());
    stop(daemon.take());
    let l = json(&d.join("local.json"));
    assert_eq!((l["count"].as_u64(), l["missed"].as_u64()), (Some(n as u64), Some(0)), "local tap: {l}");
    let local_rows = frames(&std::fs::read_to_string(d.join("local.txt")).unwrap());
    let r2_rows = frames(&std::fs::read_to_string(d.join("r2.txt")).unwrap());
    for (f, rows) in &r2_rows {
        assert_eq!(Some(rows), local_rows.get(f), "frame {f} differs remotely");
    }
    let r = json(&lat);
    eprintln!("remote tap after the faults: {r}; bridge {before} KiB, {stalled} KiB behind a stalled subscriber");
    let (count, missed) = (r["count"].as_u64().unwrap(), r["missed"].as_u64().unwrap());
    // Lists with no tracks leave no rows, so the rows' frames are a lower bound of the count.
    assert!(count >= r2_rows.len() as u64 && count < n as u64, "{r}");
    assert!(missed > 0, "the lists lost while the bridge was down are counted: {r}");
    assert!(r2_rows.keys().max() == local_rows.keys().max(), "the remote tap had the last list after the restart");
}

/// A CA and a certificate for localhost signed by it, as PEM files in `d`: ca.pem,
/// bridge-cert.pem, bridge-key.pem.
fn certificates(d: &Path) {
    use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, KeyPair};
    let ca_key = KeyPair::generate().unwrap();
    let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name.push(DnType::CommonName, "gentrack test farm CA");
    let ca_cert = ca.self_signed(&ca_key).unwrap();
    let key = KeyPair::generate().unwrap();
    let mut p = CertificateParams::new(vec!["localhost".to_string()]).unwrap();
    p.distinguished_name.push(DnType::CommonName, "localhost");
    let cert = p.signed_by(&key, &ca_cert, &ca_key).unwrap();
    std::fs::write(d.join("ca.pem"), ca_cert.pem()).unwrap();
    std::fs::write(d.join("bridge-cert.pem"), cert.pem()).unwrap();
    std::fs::write(d.join("bridge-key.pem"), key.serialize_pem()).unwrap();
}

/// A shipped file of deploy/zenoh with its /etc/gentrack/zenoh/ paths moved to `d` and
/// `replace` applied, written to `d`.
fn deployed(d: &Path, name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/zenoh").join(name);
    let mut text = std::fs::read_to_string(src).unwrap().replace("/etc/gentrack/zenoh/", &format!("{}/", d.display()));
    for (a, b) in replace {
        text = text.replace(a, b);
    }
    let out = d.join(name);
    std::fs::write(&out, text).unwrap();
    out
}

/// The shipped TLS and user/password configuration, with certificates made here: a consumer
/// with the right password gets the lists over TLS, one with a wrong password gets nothing.
#[test]
fn the_shipped_tls_configuration_carries_lists_to_a_consumer_that_logs_in() {
    let d = tmpdir("zenoh-tls");
    let p = prefix("ztls");
    let n = 120;
    sim_crowd(&d, n, 5);
    certificates(&d);
    deployed(&d, "users.txt", &[]);
    let ep = format!("tls/localhost:{}", free_port());
    let bridge_conf = deployed(&d, "bridge.json5", &[("tls/192.168.1.10:7447", &ep)]);
    let good = deployed(&d, "consumer.json5", &[("tls/192.168.1.10:7447", &ep)]);
    let bad = d.join("bad.json5");
    std::fs::write(&bad, std::fs::read_to_string(&good).unwrap().replace("change-me-office", "wrong")).unwrap();
    let daemon = daemon(&p, "cam0");
    let mut c = bin();
    c.args(["bridge", "--camera", "cam0", "--site", "farm", "--iox-prefix", &p, "--zenoh-config"]).arg(&bridge_conf);
    let bridge = Talking::spawn(c, "bridge");
    bridge.expect("gentrack bridge: cam0 to zenoh keys");
    let tap = |conf: &Path, out: &str, wait: &str| {
        let mut c = bin();
        c.args(["tap", "--camera", "cam0", "--site", "farm", "--idle-exit", "3", "--wait-secs", wait])
            .arg("--zenoh-config")
            .arg(conf)
            .arg("--out")
            .arg(d.join(out));
        Talking::spawn(c, "remote tap")
    };
    let ok = tap(&good, "good.txt", "30");
    ok.expect("connected over zenoh");
    let refused = tap(&bad, "bad.txt", "8");
    bridge.expect("a remote subscriber is listening");
    std::thread::sleep(Duration::from_millis(500));
    let local = local_tap(&p, "cam0", &d.join("local.txt"), n, &d.join("local.json"));
    assert!(wait(replay(&p, "cam0", &d.join("det.txt"), 100), Duration::from_secs(60)).success());
    assert!(wait(local, Duration::from_secs(30)).success());
    assert!(wait(ok.take(), Duration::from_secs(30)).success());
    assert!(!wait(refused.take(), Duration::from_secs(30)).success(), "a wrong password must receive nothing");
    stop(bridge.take());
    stop(daemon.take());
    let local_rows = std::fs::read_to_string(d.join("local.txt")).unwrap();
    assert_eq!(std::fs::read_to_string(d.join("good.txt")).unwrap(), local_rows);
    assert_eq!(std::fs::read_to_string(d.join("bad.txt")).unwrap(), "");
}

/// A message of an encoding this build does not know (a newer bridge, say) is refused with an
/// error that names both versions, and the remote tap exits non-zero instead of writing rows.
#[test]
fn a_remote_tap_refuses_another_encoding_version() {
    use zenoh::Wait as _;
    let d = tmpdir("zenoh-version");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let e = gentrack_wire::zenoh_link::Endpoints { listen: vec![ep.clone()], ..Default::default() };
    let session = gentrack_wire::zenoh_link::open_session(&e).unwrap();
    let key = gentrack_wire::zenoh_link::key("farm", "cam0", "tracks");
    let list = gentrack_wire::peer::TrackList { header: Default::default(), tracks: vec![Default::default()] };
    let mut msg = gentrack_wire::remote::encode_list("cam0", 1, 0, &list, 0);
    msg[4..6].copy_from_slice(&2u16.to_le_bytes());
    let tap = remote_tap("cam0", &ep, &d.join("rows.txt"), &["--idle-exit", "1", "--wait-secs", "4"]);
    tap.expect("connected over zenoh");
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        session.put(&key, msg.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut said = String::new();
    while let Ok(l) = tap.lines.recv_timeout(Duration::from_secs(10)) {
        said.push_str(&l);
        said.push('\n');
    }
    let status = wait(tap.take(), Duration::from_secs(10));
    assert!(!status.success(), "{said}");
    assert!(said.contains("encoding version 2, but this consumer reads version 1 only"), "{said}");
    assert!(said.contains("refused"), "{said}");
    assert_eq!(std::fs::read_to_string(d.join("rows.txt")).unwrap(), "");
}
