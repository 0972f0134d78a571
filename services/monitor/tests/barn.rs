//! The monitor on the synthetic barn: tracked with GenTrack Super from rendered frames, the
//! herd's lying time must match the scene's ground truth.

use gentrack::sim::{generate, render, Scene};
use gentrack::{FrameInput, ImageView, Params, PixelFormat, Tracker};
use gentrack_monitor::{Monitor, Settings, Sighting, Zone, ZoneKind};

#[test]
fn lying_and_zone_time_on_the_sim_barn() {
    let seq = generate(Scene::Barn, 600, 8);
    let fps = seq.fps as f64;
    let zones = vec![
        Zone {
            name: "feeding-alley".into(),
            kind: ZoneKind::Feeding,
            polygon: vec![[0.0, 0.0], [1280.0, 0.0], [1280.0, 200.0], [0.0, 200.0]],
        },
        Zone {
            name: "cubicles".into(),
            kind: ZoneKind::Cubicle,
            polygon: vec![[0.0, 500.0], [1280.0, 500.0], [1280.0, 720.0], [0.0, 720.0]],
        },
    ];
    let settings = Settings { zones: zones.clone(), ..Default::default() };
    let mut tracked = Monitor::new(settings.clone()).unwrap();
    let mut truth = Monitor::new(settings).unwrap();
    let mut t = Tracker::new(Params::default(), 0).unwrap();
    let mut buf = Vec::new();
    for (k, f) in seq.frames.iter().enumerate() {
        render(&seq, k, &mut buf);
        let img = ImageView::new(&buf, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8).unwrap();
        let out =
            t.step(&FrameInput { frame: k as u64 + 1, detections: &f.detections, image: Some(img), image_size: None });
        let ts = k as f64 / fps;
        let seen: Vec<Sighting> =
            out.tracks.iter().map(|o| Sighting { id: o.id, x: o.bbox.u, y: o.bbox.v, class_id: o.class_id }).collect();
        tracked.update(ts, &seen);
        let gt: Vec<Sighting> =
            f.gt.iter().map(|g| Sighting { id: g.id, x: g.bbox.u, y: g.bbox.v, class_id: g.class_id }).collect();
        truth.update(ts, &gt);
    }
    let end = (seq.frames.len() - 1) as f64 / fps;
    let (a, b) = (tracked.summary(end), truth.summary(end));
    let total = |s: &gentrack_monitor::HerdSummary, f: &dyn Fn(&gentrack_monitor::Animal) -> f64| {
        s.per_animal.iter().map(f).sum::<f64>()
    };
    let lying = (total(&a, &|x| x.lying_s), total(&b, &|x| x.lying_s));
    let standing = (total(&a, &|x| x.standing_s), total(&b, &|x| x.standing_s));
    let feed = (
        total(&a, &|x| x.zone_s.get("feeding-alley").copied().unwrap_or(0.0)),
        total(&b, &|x| x.zone_s.get("feeding-alley").copied().unwrap_or(0.0)),
    );
    eprintln!("lying {lying:?} standing {standing:?} feeding-alley {feed:?} animals {} vs {}", a.animals, b.animals);
    assert!(lying.1 > 60.0, "the scene must have lying cows");
    assert!((lying.0 - lying.1).abs() <= 0.1 * lying.1, "lying time {lying:?}");
    // A cow whose track breaks is briefly followed under two ids, and both count in the zone
    // where it happened: zone time runs high (+21 % here), so the bound is looser than for the
    // per-animal states above.
    assert!((feed.0 - feed.1).abs() <= 0.25 * feed.1.max(10.0), "feeding-alley time {feed:?}");
    // Every id the tracker gave stays on record until it is gone for a minute, so a broken track
    // shows as an extra animal: at most twice the herd here (IDF1 on this scene is about 90).
    assert!(a.animals >= b.animals && a.animals <= 2 * b.animals, "{} vs {} animals", a.animals, b.animals);
}
