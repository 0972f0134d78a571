//! The `gentrack` command end to end: sim -> track -> eval, JSON shapes, and bad input files
//! naming file and line with a non-zero exit.

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(o: Output) -> String {
    assert!(o.status.success(), "failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn fails_naming(o: Output, file: &Path, line: usize) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "expected failure");
    assert!(
        err.contains(&format!("{}:{line}:", file.display())),
        "stderr does not name {}:{line}: {err}",
        file.display()
    );
    assert!(!err.contains("panicked"), "panic: {err}");
}

#[test]
fn sim_track_eval_round_trip() {
    let d = tmpdir("round");
    ok(bin().args(["sim", "--scene", "crowd", "--frames", "60", "--seed", "4", "--out"]).arg(&d).output().unwrap());
    for f in ["gt.txt", "det.txt", "seqinfo.ini"] {
        assert!(d.join(f).is_file(), "{f}");
    }
    let res = d.join("res.txt");
    let stats = d.join("stats.json");
    ok(bin()
        .arg("track")
        .arg("--det")
        .arg(d.join("det.txt"))
        .arg("--out")
        .arg(&res)
        .arg("--stats")
        .arg(&stats)
        .output()
        .unwrap());
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["frames"], 60);
    for k in ["mean", "p50", "p90", "p99", "max"] {
        assert!(s["step_us"][k].as_f64().unwrap() > 0.0, "{k}");
    }
    let first = std::fs::read_to_string(&res).unwrap();
    assert!(first.lines().all(|l| l.split(',').count() == 10 && l.ends_with(",-1,-1,-1")));
    // Same seed, more threads: identical bytes.
    let res2 = d.join("res2.txt");
    ok(bin()
        .arg("track")
        .arg("--det")
        .arg(d.join("det.txt"))
        .arg("--out")
        .arg(&res2)
        .args(["--threads", "3"])
        .output()
        .unwrap());
    assert_eq!(first, std::fs::read_to_string(&res2).unwrap());
    let out =
        ok(bin().arg("eval").arg("--gt").arg(d.join("gt.txt")).arg("--res").arg(&res).arg("--json").output().unwrap());
    let m: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let mut keys: Vec<&str> = m.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["ATA", "AssA", "DetA", "FN", "FP", "HOTA", "IDF1", "IDSW", "MOTA"]);
    assert!(m["HOTA"].as_f64().unwrap() > 50.0);
}

#[test]
fn rendered_frames_feed_the_appearance_path() {
    let d = tmpdir("frames");
    ok(bin()
        .args(["sim", "--scene", "barn", "--frames", "8", "--seed", "1", "--render", "--out"])
        .arg(&d)
        .output()
        .unwrap());
    assert!(d.join("img1/000008.png").is_file());
    let res = d.join("res.txt");
    ok(bin()
        .arg("track")
        .arg("--det")
        .arg(d.join("det.txt"))
        .arg("--out")
        .arg(&res)
        .arg("--frames")
        .arg(&d)
        .output()
        .unwrap());
    assert!(!std::fs::read_to_string(&res).unwrap().is_empty());
}

#[test]
fn bad_detection_files_name_file_and_line() {
    let d = tmpdir("bad");
    let cases: [(&str, usize); 5] = [
        ("Frame,X_UL,Y_UL,W,H,PDET\n1,1,2,3,4,0.9\n2,1,2,x,4,0.9\n", 3),
        ("1,-1,1,2,3,4,0.9\n0,-1,1,2,3,4,0.9\n", 2),
        ("1,-1,1,2,3,4,0.9\n\n2,-1,1,2\n", 3),
        ("Frame,Left,Top\n1,2,3\n", 1),
        ("1,-1,1,2,3,4,inf\n", 1),
    ];
    for (k, (text, line)) in cases.iter().enumerate() {
        let f = d.join(format!("det{k}.txt"));
        std::fs::write(&f, text).unwrap();
        fails_naming(
            bin().arg("track").arg("--det").arg(&f).arg("--out").arg(d.join("o.txt")).output().unwrap(),
            &f,
            *line,
        );
    }
}

#[test]
fn bad_gt_and_result_files_name_file_and_line() {
    let d = tmpdir("badeval");
    let gt = d.join("gt.txt");
    std::fs::write(&gt, "1,1,0,0,10,10,1,1,1\n2,1,0,0,10,10,1,1,1\n").unwrap();
    let res = d.join("res.txt");
    std::fs::write(&res, "1,1,0,0,10,10,1,-1,-1,-1\n2,1,0,0,ten,10,1,-1,-1,-1\n").unwrap();
    fails_naming(bin().arg("eval").arg("--gt").arg(&gt).arg("--res").arg(&res).output().unwrap(), &res, 2);
    let bad_gt = d.join("gt2.txt");
    std::fs::write(&bad_gt, "1,1,0,0,10,10\n").unwrap();
    fails_naming(bin().arg("eval").arg("--gt").arg(&bad_gt).arg("--res").arg(&res).output().unwrap(), &bad_gt, 1);
    // A result frame beyond the sequence is refused, not ignored.
    std::fs::write(&res, "9,1,0,0,10,10,1,-1,-1,-1\n").unwrap();
    let o = bin().arg("eval").arg("--gt").arg(&gt).arg("--res").arg(&res).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("frame 9"));
}

#[test]
fn bad_parameters_are_refused() {
    let d = tmpdir("param");
    ok(bin().args(["sim", "--scene", "crowd", "--frames", "5", "--out"]).arg(&d).output().unwrap());
    let o = bin()
        .arg("track")
        .arg("--det")
        .arg(d.join("det.txt"))
        .arg("--out")
        .arg(d.join("o.txt"))
        .args(["--set", "pso.eta=2"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("parameter `pso.eta`: 2 is not in (0, 1)"), "{err}");
    let o = bin().args(["params", "--set", "eta=0.6"]).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown parameter 'eta'"), "{err}");
}

#[test]
fn params_lists_every_value_as_set_takes_it() {
    let text = ok(bin().args(["params", "--variant", "simple", "--set", "weak.max_age=45"]).output().unwrap());
    let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert!(lines.len() <= 40, "{} parameters", lines.len());
    assert!(lines.contains(&"weak.max_age = 45") && lines.contains(&"pso.particles = 8"), "{text}");
    // Every line is a NAME = VALUE that --set takes back.
    let d = tmpdir("params");
    ok(bin().args(["sim", "--scene", "crowd", "--frames", "5", "--out"]).arg(&d).output().unwrap());
    let mut track = bin();
    track.arg("track").arg("--det").arg(d.join("det.txt")).arg("--out").arg(d.join("o.txt"));
    for l in &lines {
        track.args(["--set", &l.replace(" = ", "=")]);
    }
    ok(track.output().unwrap());
}

#[test]
fn demo_runs_the_whole_service_on_the_embedded_default() {
    let me = PathBuf::from(env!("CARGO_BIN_EXE_gentrack"));
    if !me.with_file_name("gentrackd").is_file() || !me.with_file_name("gentrack-monitor").is_file() {
        eprintln!("skipping: gentrackd and gentrack-monitor are not built beside gentrack (cargo build --release)");
        return;
    }
    let d = tmpdir("demo");
    let out = ok(bin()
        .args(["demo", "--frames", "60", "--fps", "30", "--listen", "127.0.0.1:0", "--out"])
        .arg(&d)
        .output()
        .unwrap());
    assert!(out.contains("final over 60 frames: HOTA"), "{out}");
    assert!(out.contains("web view: http://127.0.0.1:"), "{out}");
    assert!(std::fs::read_to_string(d.join("monitor.jsonl")).unwrap().contains("herd_summary"));
    assert!(!std::fs::read_to_string(d.join("tracks.txt")).unwrap().is_empty());
}

#[test]
fn completions_and_man_pages_cover_every_subcommand() {
    let bash = ok(bin().args(["completions", "bash"]).output().unwrap());
    for sub in ["bridge", "tap", "web", "demo", "--zenoh-connect"] {
        assert!(bash.contains(sub), "bash completion lacks {sub}");
    }
    assert!(ok(bin().args(["completions", "zsh"]).output().unwrap()).contains("#compdef gentrack"));
    let d = tmpdir("man");
    ok(bin().arg("man").arg("--out").arg(&d).output().unwrap());
    let page = std::fs::read_to_string(d.join("gentrack-bridge.1")).unwrap();
    assert!(page.starts_with(".ie") || page.contains(".TH"), "{page}");
    assert!(page.contains("zenoh\\-listen"), "{page}");
    assert!(d.join("gentrack.1").is_file() && d.join("gentrack-tap.1").is_file());
}
