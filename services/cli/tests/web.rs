//! `gentrack web` in a real browser: daemon, a rendered barn replayed with its frames, the web
//! view, and headless Chromium's screenshot of the page. The frame must be on the page and
//! every tracked cow's box drawn where its track is; the herd count must be the scene's.
//! The browser is driven over WebDriver (ChromeDriver), so the screenshot is taken once the
//! page says it has drawn the last frame. Skips, saying so, when no Chromium and ChromeDriver
//! are installed (`.ci/run` installs Debian's).

mod common;
use common::*;

use gentrack::sim::{generate, Scene};
use std::io::BufRead;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// ChromeDriver, when it and Chromium are installed; otherwise says why the test skips.
fn browser() -> Option<std::path::PathBuf> {
    let d = on_path(&["chromedriver"]).filter(|_| on_path(&["chromium", "google-chrome"]).is_some());
    if d.is_none() {
        eprintln!("skipping: no Chromium and ChromeDriver found (Debian: apt-get install chromium chromium-driver)");
    }
    d
}

/// Share of the canvas (`w` x `h` page pixels from the top left) in the page's blank colour.
fn blank_share(img: &image::RgbImage, w: u32, h: u32) -> f64 {
    let blank = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = img.get_pixel(x, y);
            (p[0] as i32 - 42).abs() < 6 && (p[1] as i32 - 45).abs() < 6 && (p[2] as i32 - 51).abs() < 6
        })
        .count();
    blank as f64 / (w * h) as f64
}

/// Of the matched tracks in `state` (boxes in stream pixels, drawn `k` times smaller): how many,
/// how many drawn in their colour where they are, how many found moved by half a box.
fn outlines(img: &image::RgbImage, state: &serde_json::Value, k: f64) -> (usize, usize, usize) {
    let (mut strong, mut drawn, mut moved) = (0, 0, 0);
    for t in state["tracks"].as_array().unwrap().iter().filter(|t| t["state"] == 0) {
        let f = |n: &str| t[n].as_f64().unwrap() * k;
        let b = [f("x"), f("y"), f("w"), f("h")];
        let want = colour(t["id"].as_u64().unwrap());
        strong += 1;
        drawn += (outline_share(img, b, want) >= 0.8) as usize;
        moved += (outline_share(img, [b[0] + b[2] / 2.0, b[1] + b[3] / 2.0, b[2], b[3]], want) >= 0.8) as usize;
    }
    (strong, drawn, moved)
}

/// The first of `names` on PATH.
fn on_path(names: &[&str]) -> Option<std::path::PathBuf> {
    let path = std::env::var("PATH").unwrap_or_default();
    names.iter().find_map(|b| std::env::split_paths(&path).map(|d| d.join(b)).find(|p| p.is_file()))
}

/// Opens `url` in headless Chromium through ChromeDriver (WebDriver), waits until the page has
/// drawn frame `frame` (`what` is `picture` for the frame's picture under the boxes, `frame`
/// for the boxes alone), and saves a screenshot to `out`.
fn screenshot(driver: &std::path::Path, url: &str, what: &str, frame: usize, out: &std::path::Path) {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let drv = Killed(
        std::process::Command::new(driver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let wd = format!("http://127.0.0.1:{port}");
    let t0 = Instant::now();
    while ureq::get(&format!("{wd}/status")).call().is_err() {
        assert!(t0.elapsed() < Duration::from_secs(20), "chromedriver did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    let caps = serde_json::json!({"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
        "args": ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1300,760"]}}}});
    let post = |path: &str, body: serde_json::Value| -> serde_json::Value {
        ureq::post(&format!("{wd}{path}")).send_json(body).unwrap().into_json().unwrap()
    };
    let session = post("/session", caps)["value"]["sessionId"].as_str().unwrap().to_string();
    post(&format!("/session/{session}/url"), serde_json::json!({ "url": url }));
    let t0 = Instant::now();
    loop {
        let drawn = post(
            &format!("/session/{session}/execute/sync"),
            serde_json::json!({"script": "return window.gentrackDrawn || null", "args": []}),
        );
        if drawn["value"][what] == frame {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "the page did not draw frame {frame}: {drawn}");
        std::thread::sleep(Duration::from_millis(100));
    }
    let png: serde_json::Value =
        ureq::get(&format!("{wd}/session/{session}/screenshot")).call().unwrap().into_json().unwrap();
    use base64::Engine as _;
    let bytes = base64::engine::general_purpose::STANDARD.decode(png["value"].as_str().unwrap()).unwrap();
    std::fs::write(out, bytes).unwrap();
    let _ = ureq::delete(&format!("{wd}/session/{session}")).call();
    drop(drv);
}

/// The page's colour of track `id` (hsl(id * 137 mod 360, 95 %, 55 %)).
fn colour(id: u64) -> [f64; 3] {
    let (h, s, l) = ((id * 137 % 360) as f64, 0.95, 0.55);
    let c = (1.0 - (2.0 * l - 1.0f64).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let m = l - c / 2.0;
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [(r + m) * 255.0, (g + m) * 255.0, (b + m) * 255.0]
}

/// Share of points along a box's outline (in page pixels) drawn in `want`.
fn outline_share(img: &image::RgbImage, b: [f64; 4], want: [f64; 3]) -> f64 {
    let [x, y, w, h] = b;
    let mut pts = Vec::new();
    for k in 1..10 {
        let f = k as f64 / 10.0;
        pts.extend([(x + f * w, y), (x + f * w, y + h), (x, y + f * h), (x + w, y + f * h)]);
    }
    let near = |px: f64, py: f64| {
        // The outline is 4 pixels wide: any pixel within 2 of the line will do.
        (-2i64..=2).any(|d| {
            let (qx, qy) = ((px as i64 + d).max(0) as u32, (py as i64 + d).max(0) as u32);
            img.get_pixel_checked(qx, py as u32).into_iter().chain(img.get_pixel_checked(px as u32, qy)).any(|p| {
                let e: f64 = (0..3).map(|i| (p[i] as f64 - want[i]).powi(2)).sum();
                e.sqrt() < 60.0
            })
        })
    };
    pts.iter().filter(|&&(px, py)| near(px, py)).count() as f64 / pts.len() as f64
}

#[test]
fn the_web_view_shows_the_frame_and_every_track_in_a_real_browser() {
    let Some(driver) = browser() else { return };
    let p = prefix("web");
    let dir = tmpdir("web");
    let zones = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/barn-zones.toml");
    let daemon = daemon_bin()
        .args(["--camera", "barn", "--iox-prefix", &p, "--frame-wait-ms", "500"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let daemon = Killed(daemon);
    let (web, base) =
        serve_web(&["--camera", "barn", "--monitor", "live", "--iox-prefix", &p, "--zones", zones.to_str().unwrap()]);
    // 60 frames of the barn at 30 fps, with its frames; replay waits for the daemon's lists.
    let frames = 60;
    let replay = bin()
        .args(["replay", "--camera", "barn", "--sim", "barn", "--sim-frames", "60", "--fps", "30", "--iox-prefix", &p])
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    let state = |base: &str| -> serde_json::Value {
        ureq::get(&format!("{base}/camera/barn/state")).call().unwrap().into_json().unwrap()
    };
    let t0 = Instant::now();
    let mut s = state(&base);
    while s["frame_id"] != frames {
        assert!(t0.elapsed() < Duration::from_secs(20), "the view did not reach the last list: {s}");
        std::thread::sleep(Duration::from_millis(50));
        s = state(&base);
    }
    let shot = dir.join("web.png");
    screenshot(&driver, &format!("{base}/camera/barn"), "picture", frames, &shot);
    let s = state(&base);
    drop((web, daemon));
    let img = image::open(&shot).expect("a screenshot").to_rgb8();
    if let Ok(keep) = std::env::var("GENTRACK_WEB_SCREENSHOT") {
        std::fs::copy(&shot, keep).unwrap();
    }

    // The herd: the scene's 12 cows, counted from the tracks.
    let seq = generate(Scene::Barn, frames, 0);
    assert_eq!(s["present"], seq.frames[frames - 1].gt.len(), "{s}");
    // The frame is there: the canvas (960 px wide for the 1280 px barn) is not blank.
    assert_eq!(s["picture"], frames, "{s}");
    let k = 960.0 / 1280.0;
    assert!(blank_share(&img, 960, 540) < 0.02, "no frame drawn");
    // Every matched track's box is drawn in its colour where the track is; the same outline
    // moved by half a box is not.
    let (strong, drawn, moved) = outlines(&img, &s, k);
    eprintln!("{drawn} of {strong} boxes drawn; {moved} found moved by half a box");
    assert!(strong >= 8, "{s}");
    assert!(drawn * 10 >= strong * 9, "{drawn} of {strong} boxes drawn");
    assert!(moved * 10 <= strong * 2, "boxes found where no track is: {moved} of {strong}");
}

/// Detections without frames (as from MOT17's public detections): the boxes on a blank canvas
/// as large as they reach, each where its track is.
#[test]
fn the_web_view_draws_tracks_without_frames() {
    let Some(driver) = browser() else { return };
    let p = prefix("webnf");
    let dir = tmpdir("webnf");
    sim_crowd(&dir.join("crowd"), 40, 3);
    let daemon =
        Killed(daemon_bin().args(["--camera", "crowd", "--iox-prefix", &p]).stderr(Stdio::null()).spawn().unwrap());
    let (web, base) = serve_web(&["--camera", "crowd", "--iox-prefix", &p]);
    let replay = bin()
        .args(["replay", "--camera", "crowd", "--fps", "30", "--iox-prefix", &p, "--det"])
        .arg(dir.join("crowd/det.txt"))
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    let state = || -> serde_json::Value {
        ureq::get(&format!("{base}/camera/crowd/state")).call().unwrap().into_json().unwrap()
    };
    let t0 = Instant::now();
    while state()["frame_id"] != 40 {
        assert!(t0.elapsed() < Duration::from_secs(20), "the view did not reach the last list");
        std::thread::sleep(Duration::from_millis(50));
    }
    let shot = dir.join("web.png");
    screenshot(&driver, &format!("{base}/camera/crowd"), "frame", 40, &shot);
    let s = state();
    drop((web, daemon));
    assert_eq!(s["picture"], 0, "{s}");
    let (w, h) = (s["width"].as_f64().unwrap(), s["height"].as_f64().unwrap());
    assert!(w > 0.0 && h > 0.0 && w % 16.0 == 0.0, "{s}");
    let img = image::open(&shot).unwrap().to_rgb8();
    let k = 960.0 / w;
    assert!(blank_share(&img, 960, (h * k) as u32) > 0.5, "a canvas without a picture is blank but for the boxes");
    let (strong, drawn, moved) = outlines(&img, &s, k);
    eprintln!("without frames: {drawn} of {strong} boxes drawn; {moved} found moved");
    assert!(strong >= 8 && drawn * 10 >= strong * 9 && moved * 10 <= strong * 2, "{drawn} {strong} {moved}");
}

/// A restarted detector starts a new stream whose ids begin at 1 again: the view's trails
/// and herd start again with it, so the new id 1 does not carry on the old id 1's trail.
/// (No browser needed: the page's data is read as JSON.)
#[test]
fn a_new_stream_starts_the_view_again() {
    let p = prefix("webns");
    let dir = tmpdir("webns");
    sim_crowd(&dir.join("a"), 90, 3);
    sim_crowd(&dir.join("b"), 12, 5);
    let daemon =
        Killed(daemon_bin().args(["--camera", "crowd", "--iox-prefix", &p]).stderr(Stdio::null()).spawn().unwrap());
    let (web, base) = serve_web(&["--camera", "crowd", "--iox-prefix", &p, "--monitor", "live"]);
    let state = || -> serde_json::Value {
        ureq::get(&format!("{base}/camera/crowd/state")).call().unwrap().into_json().unwrap()
    };
    for (run, frames) in [("a", 90), ("b", 12)] {
        let replay = bin()
            .args(["replay", "--camera", "crowd", "--fps", "30", "--iox-prefix", &p, "--det"])
            .arg(dir.join(run).join("det.txt"))
            .spawn()
            .unwrap();
        assert!(wait(replay, Duration::from_secs(60)).success());
        let t0 = Instant::now();
        while state()["frame_id"] != frames {
            assert!(t0.elapsed() < Duration::from_secs(20), "the view did not reach the last list of {run}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let s = state();
    drop((web, daemon));
    let tracks = s["tracks"].as_array().unwrap();
    assert!(!tracks.is_empty(), "{s}");
    for t in tracks {
        let trail = t["trail"].as_array().unwrap().len();
        assert!(trail <= 12, "track {} has a trail of {trail} points after a 12-list stream", t["id"]);
    }
    // The monitor's count is of the new stream's animals only.
    assert!(s["present"].as_u64().unwrap() <= tracks.len() as u64, "{s}");
}

/// `gentrack web ARGS` on a free loopback port, and the address it prints.
fn serve_web(args: &[&str]) -> (Killed, String) {
    let mut web = bin().args(["web", "--listen", "127.0.0.1:0"]).args(args).stdout(Stdio::piped()).spawn().unwrap();
    let mut line = String::new();
    std::io::BufReader::new(web.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let base = line.split_whitespace().find(|w| w.starts_with("http://")).expect("the URL").trim_end_matches('/');
    (Killed(web), base.to_string())
}

/// A child killed when dropped.
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
