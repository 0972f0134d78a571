//! `gentrack web`: a live page per camera. One thread follows the cameras over iceoryx2 (track
//! lists from the daemon's own publisher, its stats, the detector's frames) into a shared
//! view; an axum server on a small tokio runtime serves the page, the latest frame as JPEG
//! (downscaled, encoded only while a browser asks for it) and the view as server-sent events.

use anyhow::{anyhow, bail, Context, Result};
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use gentrack_monitor::{Monitor, Settings, Sighting};
use gentrack_wire as wire;
use iceoryx2::prelude::*;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::BufRead;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct WebArgs {
    /// Cameras to show (repeatable).
    #[arg(long = "camera", required = true)]
    cameras: Vec<String>,
    /// Address to serve on. Loopback by default; another address exposes the page (and the
    /// camera's pictures) to that network, so binding one is an explicit choice.
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: String,
    /// Herd numbers and alerts: `live` runs the monitor here on the track lists (zones from
    /// --zones), a path follows the JSON lines a gentrack-monitor writes (its alerts and herd
    /// summaries). Without it the page counts the animals present from the lists alone.
    #[arg(long)]
    monitor: Option<String>,
    /// Monitor settings (TOML, as gentrack-monitor --config) for `--monitor live`, and the zones
    /// drawn on the page.
    #[arg(long)]
    zones: Option<PathBuf>,
    /// Widest JPEG sent to a browser, in pixels (frames are downscaled by a whole factor).
    #[arg(long, default_value_t = 960)]
    max_width: usize,
    /// Stop after this many seconds (default: until Ctrl-C or SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

/// Centres of a track's last boxes, drawn as its trail.
const TRAIL: usize = 30;
/// A browser that asked for a frame this recently is watching: frames are copied for it.
const WATCHING: Duration = Duration::from_secs(3);
/// Frames are copied out of shared memory (and so encoded) at most this often per camera, and
/// the page's view is pushed as often: enough to watch cows walk, little work beside the
/// tracker.
const FRAME_EVERY: Duration = Duration::from_millis(200);
/// Alerts kept on the page.
const ALERTS: usize = 20;

/// One track as the page draws it.
#[derive(Debug, Clone, Serialize)]
pub struct TrackView {
    pub id: u64,
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
    pub state: u32,
    pub class_id: i32,
    pub trail: Vec<[f32; 2]>,
}

/// Latency of one stage, in microseconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageView {
    pub stage: &'static str,
    pub p50_us: f32,
    pub p99_us: f32,
    pub p999_us: f32,
    pub max_us: f32,
}

/// Everything the page shows of one camera.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CameraView {
    pub camera: String,
    /// Image size the boxes are in: the frame's, or (without frames) the extent of the boxes.
    pub width: f64,
    pub height: f64,
    pub frame_id: u64,
    /// Frame id of the picture `frame.jpg` serves now (0: none yet).
    pub picture: u64,
    /// Frame id of the newest frame received (0: none yet).
    pub latest_frame: u64,
    pub tracks: Vec<TrackView>,
    /// Animals present now, lying now, in each zone.
    pub present: usize,
    pub lying: Option<usize>,
    pub zones: BTreeMap<String, usize>,
    pub zone_shapes: Vec<(String, Vec<[f64; 2]>)>,
    pub alerts: VecDeque<String>,
    pub fps: f32,
    pub stages: Vec<StageView>,
    /// Seconds since the last stats snapshot (None before the first): a dead daemon shows.
    pub stats_age_s: Option<f64>,
    pub lists: u64,
    pub missed: u64,
}

/// A frame as copied for the browser: RGB, downscaled.
struct Picture {
    frame_id: u64,
    width: usize,
    height: usize,
    rgb: Vec<u8>,
    jpeg: Option<Arc<Vec<u8>>>,
}

/// One camera's shared state.
struct Shared {
    view: Mutex<CameraView>,
    picture: Mutex<Option<Picture>>,
    last_ask: Mutex<Option<Instant>>,
    stats_at: Mutex<Option<Instant>>,
}

type Cameras = Arc<BTreeMap<String, Arc<Shared>>>;

/// Runs `gentrack web` until the duration ends or Ctrl-C.
pub fn web(a: WebArgs) -> Result<()> {
    let settings = match &a.zones {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            let s: Settings = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", p.display()))?;
            s.validate().map_err(|e| anyhow!("{}: {e}", p.display()))?;
            Some(s)
        }
        None => None,
    };
    let source = match a.monitor.as_deref() {
        None => Herd::Lists,
        Some("live") => Herd::Live,
        Some(p) if a.cameras.len() == 1 => Herd::File(PathBuf::from(p)),
        Some(p) => bail!("--monitor {p}: a monitor's file is one camera's; with several cameras use --monitor live"),
    };
    let cameras: Cameras = Arc::new(
        a.cameras
            .iter()
            .map(|c| {
                let view = CameraView {
                    camera: c.clone(),
                    zone_shapes: settings
                        .iter()
                        .flat_map(|s| s.zones.iter().map(|z| (z.name.clone(), z.polygon.clone())))
                        .collect(),
                    ..Default::default()
                };
                let shared = Shared {
                    view: Mutex::new(view),
                    picture: Mutex::new(None),
                    last_ask: Mutex::new(None),
                    stats_at: Mutex::new(None),
                };
                (c.clone(), Arc::new(shared))
            })
            .collect(),
    );
    // The viewer yields to the tracker on a shared box: every thread made from here on runs at
    // a lower priority (nice 10) than the daemon.
    if let Err(e) = rustix::process::nice(10) {
        tracing::warn!(error = %e, "cannot lower the web view's priority");
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .context("starting the web runtime")?;
    let listener = rt
        .block_on(tokio::net::TcpListener::bind(&a.listen))
        .with_context(|| format!("--listen {}: cannot bind", a.listen))?;
    let addr = listener.local_addr()?;
    if !addr.ip().is_loopback() {
        tracing::warn!(%addr, "serving beyond this host: anyone on that network can watch the cameras");
    }
    println!("gentrack web: http://{addr}/ ({})", a.cameras.join(", "));
    let stop = Arc::new(AtomicBool::new(false));
    let follower = {
        let (cameras, stop, prefix) = (cameras.clone(), stop.clone(), a.iox_prefix.clone());
        let (max_width, settings) = (a.max_width.max(16), settings.clone());
        std::thread::spawn(move || follow(&cameras, prefix.as_deref(), max_width, settings, source, &stop))
    };
    let app = router(cameras);
    let deadline = a.duration.map(Duration::from_secs_f64);
    let stop_server = stop.clone();
    let served = rt.block_on(async move {
        let shutdown = async move {
            let until = async {
                match deadline {
                    Some(d) => tokio::time::sleep(d).await,
                    None => std::future::pending().await,
                }
            };
            let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
            let terminated = async {
                match term.as_mut() {
                    Some(t) => {
                        t.recv().await;
                    }
                    None => std::future::pending().await,
                }
            };
            tokio::select! { _ = until => {}, _ = tokio::signal::ctrl_c() => {}, _ = terminated => {} }
            stop_server.store(true, Ordering::Relaxed);
        };
        axum::serve(listener, app).with_graceful_shutdown(shutdown).await
    });
    stop.store(true, Ordering::Relaxed);
    rt.shutdown_timeout(Duration::from_millis(200));
    let followed = follower.join().map_err(|_| anyhow!("the camera thread panicked"))?;
    served.context("serving")?;
    followed
}

/// Where herd numbers come from.
enum Herd {
    /// Tracks in the lists of the last `present_s` (2 s) seconds.
    Lists,
    /// The monitor, run here.
    Live,
    /// A monitor's JSON lines, followed as they are written.
    File(PathBuf),
}

fn router(cameras: Cameras) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/camera/{name}", get(page))
        .route("/camera/{name}/state", get(state))
        .route("/camera/{name}/events", get(events))
        .route("/camera/{name}/frame.jpg", get(frame))
        .with_state(cameras)
}

async fn index(State(cams): State<Cameras>) -> Response {
    if cams.len() == 1 {
        let name = cams.keys().next().expect("one camera");
        return axum::response::Redirect::temporary(&format!("/camera/{name}")).into_response();
    }
    let links: String = cams.keys().map(|c| format!("<li><a href=\"/camera/{c}\">{c}</a></li>")).collect();
    Html(format!("<!doctype html><title>gentrack</title><h1>gentrack cameras</h1><ul>{links}</ul>")).into_response()
}

fn camera(cams: &Cameras, name: &str) -> Result<Arc<Shared>, Response> {
    cams.get(name).cloned().ok_or_else(|| (StatusCode::NOT_FOUND, format!("no camera '{name}' here\n")).into_response())
}

async fn page(State(cams): State<Cameras>, UrlPath(name): UrlPath<String>) -> Response {
    match camera(&cams, &name) {
        Ok(_) => Html(include_str!("web/page.html").replace("{{CAMERA}}", &name)).into_response(),
        Err(r) => r,
    }
}

fn snapshot(s: &Shared) -> CameraView {
    let mut v = s.view.lock().expect("view").clone();
    v.stats_age_s = s.stats_at.lock().expect("stats").map(|t| t.elapsed().as_secs_f64());
    v
}

async fn state(State(cams): State<Cameras>, UrlPath(name): UrlPath<String>) -> Response {
    match camera(&cams, &name) {
        Ok(s) => axum::Json(snapshot(&s)).into_response(),
        Err(r) => r,
    }
}

async fn events(State(cams): State<Cameras>, UrlPath(name): UrlPath<String>) -> Response {
    let s = match camera(&cams, &name) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let ticks = tokio_stream::wrappers::IntervalStream::new(tokio::time::interval(FRAME_EVERY));
    let stream = tokio_stream::StreamExt::map(ticks, move |_| {
        SseEvent::default().json_data(snapshot(&s)).map_err(|e| anyhow!("encoding the view: {e}"))
    });
    Sse::new(stream).keep_alive(KeepAlive::default()).into_response()
}

async fn frame(State(cams): State<Cameras>, UrlPath(name): UrlPath<String>) -> Response {
    let s = match camera(&cams, &name) {
        Ok(s) => s,
        Err(r) => return r,
    };
    *s.last_ask.lock().expect("ask") = Some(Instant::now());
    // The camera thread copies frames only while a browser asks; give it a moment to catch up.
    for _ in 0..20 {
        let caught_up = {
            let v = s.view.lock().expect("view");
            v.picture == v.latest_frame
        };
        if caught_up {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let encoded = tokio::task::spawn_blocking(move || jpeg_of(&s)).await;
    match encoded {
        Ok(Ok(Some(j))) => {
            ([(header::CONTENT_TYPE, "image/jpeg"), (header::CACHE_CONTROL, "no-store")], j.to_vec()).into_response()
        }
        Ok(Ok(None)) => (StatusCode::NO_CONTENT, "").into_response(),
        Ok(Err(e)) => (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}\n")).into_response(),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, format!("{e}\n")).into_response(),
    }
}

/// The latest picture as JPEG, encoded once per frame.
fn jpeg_of(s: &Shared) -> Result<Option<Arc<Vec<u8>>>> {
    let mut pic = s.picture.lock().expect("picture");
    let Some(p) = pic.as_mut() else { return Ok(None) };
    if p.jpeg.is_none() {
        let mut out = Vec::new();
        let (w, h) = (u16::try_from(p.width)?, u16::try_from(p.height)?);
        // jpeg-encoder: SIMD colour conversion and DCT, a few times faster than image's own.
        jpeg_encoder::Encoder::new(&mut out, 80)
            .encode(&p.rgb, w, h, jpeg_encoder::ColorType::Rgb)
            .with_context(|| format!("encoding frame {}", p.frame_id))?;
        p.jpeg = Some(Arc::new(out));
    }
    Ok(p.jpeg.clone())
}

/// One camera's ports and what is followed of it.
struct Follow<'a> {
    svc: &'a wire::Services,
    shared: Arc<Shared>,
    feed: wire::peer::TrackFeed<'a>,
    frames: iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], wire::FrameHeader>,
    frame_bounds: wire::checked::Bounds,
    newest: Option<FrameSample>,
    trails: HashMap<u64, VecDeque<[f32; 2]>>,
    monitor: Option<Monitor>,
    extent: (f64, f64),
    last_copy: Option<Instant>,
    last_stats: u64,
    /// The stream the track ids belong to (`stream_epoch`): ids restart at 1 with a new one.
    epoch: u64,
}

/// The camera thread: follows every camera until `stop`.
fn follow(
    cameras: &Cameras,
    prefix: Option<&str>,
    max_width: usize,
    settings: Option<Settings>,
    herd: Herd,
    stop: &AtomicBool,
) -> Result<()> {
    let prefix = wire::prefix_from(prefix);
    let node = wire::create_node::<ipc::Service>(&prefix)?;
    let services: Vec<(String, wire::Services)> =
        cameras.keys().map(|c| Ok((c.clone(), wire::Services::open(&node, c)?))).collect::<Result<_>>()?;
    let mut follows = Vec::new();
    for (name, svc) in &services {
        let monitor = match herd {
            Herd::Live => Some(Monitor::new(settings.clone().unwrap_or_default()).map_err(|e| anyhow!("{e}"))?),
            _ => None,
        };
        follows.push(Follow {
            svc,
            shared: cameras[name].clone(),
            feed: wire::peer::TrackFeed::new(svc)?,
            frames: svc.frames.subscriber_builder().create().map_err(|e| anyhow!("frames of {name}: {e}"))?,
            frame_bounds: Default::default(),
            newest: None,
            trails: HashMap::new(),
            monitor,
            extent: (0.0, 0.0),
            last_copy: None,
            last_stats: 0,
            epoch: 0,
        });
    }
    let mut file = match &herd {
        Herd::File(p) => Some(MonitorFile::open(p)?),
        _ => None,
    };
    let present_s = settings.as_ref().map_or(2.0, |s| s.present_s);
    let mut last_seen: Vec<HashMap<u64, Instant>> = vec![HashMap::new(); follows.len()];
    while !stop.load(Ordering::Relaxed) {
        for (k, f) in follows.iter_mut().enumerate() {
            take_frames(f, max_width);
            let seen = &mut last_seen[k];
            let mut got = Vec::new();
            f.feed.receive(&mut |l| got.push(l.clone()))?;
            for l in got {
                list(f, &l, seen, present_s);
            }
            if let Some(st) = f.feed.latest_stats().copied() {
                if st.taken_ns != f.last_stats {
                    f.last_stats = st.taken_ns;
                    *f.shared.stats_at.lock().expect("stats") = Some(Instant::now());
                    let mut v = f.shared.view.lock().expect("view");
                    v.fps = st.fps;
                    v.stages = [("ingest", st.ingest), ("step", st.step), ("end_to_end", st.end_to_end)]
                        .into_iter()
                        .map(|(stage, l)| StageView {
                            stage,
                            p50_us: l.p50_us,
                            p99_us: l.p99_us,
                            p999_us: l.p999_us,
                            max_us: l.max_us,
                        })
                        .collect();
                }
            }
            let c = f.feed.counts();
            let mut v = f.shared.view.lock().expect("view");
            (v.lists, v.missed) = (c.lists, c.missed);
        }
        if let Some(m) = file.as_mut() {
            m.poll(cameras)?;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

type FrameSample = iceoryx2::sample::Sample<ipc::Service, [u8], wire::FrameHeader>;

/// Keeps the newest checked frame (one sample held, the older ones let go unread) and copies
/// it for the browser when one watches and a copy is due, so a stream that stopped still
/// shows its last picture.
fn take_frames(f: &mut Follow<'_>, max_width: usize) {
    while let Ok(Some(s)) = f.frames.receive() {
        let Ok(checked) = f.frame_bounds.check(&f.svc.frames, &s) else { continue };
        if wire::checked::frame(s.user_header(), checked.len).is_ok() {
            f.newest = Some(s);
        }
    }
    let Some(s) = f.newest.as_ref() else { return };
    let h = *s.user_header();
    let watching = f.shared.last_ask.lock().expect("ask").is_some_and(|t| t.elapsed() < WATCHING);
    let due = f.last_copy.is_none_or(|t| t.elapsed() >= FRAME_EVERY);
    {
        let mut v = f.shared.view.lock().expect("view");
        (v.width, v.height, v.latest_frame) = (h.width as f64, h.height as f64, h.frame_id);
        if !watching || !due || v.picture == h.frame_id {
            return;
        }
    }
    let Some(fmt) = wire::WirePixelFormat::from_u32(h.pixel_format) else { return };
    let Ok(img) =
        gentrack::ImageView::new(s.payload(), h.width as usize, h.height as usize, h.stride as usize, fmt.to_core())
    else {
        return;
    };
    let step = (h.width as usize).div_ceil(max_width).max(1);
    let (w, ht) = (h.width as usize / step, h.height as usize / step);
    let mut rgb = Vec::with_capacity(w * ht * 3);
    for y in 0..ht {
        for x in 0..w {
            rgb.extend_from_slice(&img.rgb(x * step, y * step));
        }
    }
    f.last_copy = Some(Instant::now());
    *f.shared.picture.lock().expect("picture") =
        Some(Picture { frame_id: h.frame_id, width: w, height: ht, rgb, jpeg: None });
    f.shared.view.lock().expect("view").picture = h.frame_id;
}

/// Takes one track list into the view: boxes, trails, herd numbers.
fn list(f: &mut Follow<'_>, l: &wire::peer::TrackList, seen: &mut HashMap<u64, Instant>, present_s: f64) {
    let now = Instant::now();
    if l.header.stream_epoch != f.epoch {
        // A new stream (a restarted detector or daemon): its id 1 is not the old id 1, so
        // trails, presence and the monitor's records start again.
        if f.epoch != 0 {
            f.trails.clear();
            seen.clear();
            f.extent = (0.0, 0.0);
            if let Some(m) = f.monitor.as_mut() {
                m.new_stream(l.header.capture_ns as f64 / 1e9);
            }
        }
        f.epoch = l.header.stream_epoch;
    }
    let mut tracks = Vec::with_capacity(l.tracks.len());
    let ids: std::collections::HashSet<u64> = l.tracks.iter().map(|t| t.id).collect();
    f.trails.retain(|id, _| ids.contains(id));
    for t in &l.tracks {
        f.extent = (f.extent.0.max(t.x + t.w), f.extent.1.max(t.y + t.h));
        let trail = f.trails.entry(t.id).or_default();
        trail.push_back([(t.x + t.w / 2.0) as f32, (t.y + t.h / 2.0) as f32]);
        if trail.len() > TRAIL {
            trail.pop_front();
        }
        seen.insert(t.id, now);
        tracks.push(TrackView {
            id: t.id,
            x: t.x,
            y: t.y,
            w: t.w,
            h: t.h,
            state: t.state,
            class_id: t.class_id,
            trail: trail.iter().copied().collect(),
        });
    }
    seen.retain(|_, t| now.duration_since(*t).as_secs_f64() <= present_s);
    let mut v = f.shared.view.lock().expect("view");
    v.frame_id = l.header.frame_id;
    v.tracks = tracks;
    if v.picture == 0 && v.width == 0.0 {
        // No frames: a canvas as large as the boxes reach, rounded up to 16 pixels.
        v.width = (f.extent.0 / 16.0).ceil() * 16.0;
        v.height = (f.extent.1 / 16.0).ceil() * 16.0;
    }
    match f.monitor.as_mut() {
        Some(m) => {
            let t = l.header.capture_ns as f64 / 1e9;
            let sightings: Vec<Sighting> = l.tracks.iter().map(Sighting::from).collect();
            for e in m.update(t, &sightings) {
                if let Some(text) = alert_text(&serde_json::to_value(&e).unwrap_or_default()) {
                    push_alert(&mut v.alerts, text);
                }
            }
            let s = m.summary(t);
            v.present = s.animals;
            v.lying = Some(s.lying_now);
            v.zones = s.zone_occupancy;
        }
        None if v.lying.is_none() => v.present = seen.len(),
        None => {}
    }
}

fn push_alert(alerts: &mut VecDeque<String>, text: String) {
    alerts.push_front(text);
    alerts.truncate(ALERTS);
}

/// The farmer's words for a monitor alert (None for other events).
pub fn alert_text(e: &serde_json::Value) -> Option<String> {
    let id = e["id"].as_u64()?;
    let when = e["time"].as_str().map(|t| format!("{} ", &t[11.min(t.len())..19.min(t.len())])).unwrap_or_default();
    match e["event"].as_str()? {
        "lying_too_long" => Some(format!("{when}cow {id} lying {:.0} min", e["lying_min"].as_f64()?)),
        "no_feeding" => Some(format!("{when}cow {id} not at the feed for {:.1} h", e["hours"].as_f64()?)),
        _ => None,
    }
}

/// A gentrack-monitor's JSON lines, read as they grow.
struct MonitorFile {
    path: PathBuf,
    reader: Option<std::io::BufReader<std::fs::File>>,
    line: String,
}

impl MonitorFile {
    fn open(path: &std::path::Path) -> Result<Self> {
        if path.is_dir() {
            bail!("--monitor {}: a directory, not a monitor's JSON lines", path.display());
        }
        Ok(MonitorFile { path: path.to_path_buf(), reader: None, line: String::new() })
    }

    /// Applies new lines: alerts to every camera's list, herd summaries' numbers.
    fn poll(&mut self, cams: &Cameras) -> Result<()> {
        if self.reader.is_none() {
            match std::fs::File::open(&self.path) {
                Ok(f) => self.reader = Some(std::io::BufReader::new(f)),
                Err(_) => return Ok(()), // not written yet
            }
        }
        let r = self.reader.as_mut().expect("opened");
        loop {
            self.line.clear();
            let n = r.read_line(&mut self.line).with_context(|| format!("{}: cannot read", self.path.display()))?;
            if n == 0 || !self.line.ends_with('\n') {
                // A line still being written is read again whole next time.
                if n > 0 {
                    r.seek_relative(-(n as i64))?;
                }
                return Ok(());
            }
            let Ok(v) = serde_json::from_str::<serde_json::Value>(&self.line) else { continue };
            for s in cams.values() {
                let mut view = s.view.lock().expect("view");
                if v["event"] == "herd_summary" {
                    view.present = v["animals"].as_u64().unwrap_or(0) as usize;
                    view.lying = v["lying_now"].as_u64().map(|n| n as usize);
                    if let Some(z) = v["zone_occupancy"].as_object() {
                        view.zones = z.iter().map(|(k, n)| (k.clone(), n.as_u64().unwrap_or(0) as usize)).collect();
                    }
                } else if let Some(text) = alert_text(&v) {
                    push_alert(&mut view.alerts, text);
                }
            }
        }
    }
}
