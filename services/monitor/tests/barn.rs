//! The monitor on the synthetic barn: tracked with GenTrack Super from rendered frames, the
//! herd's lying time must match the scene's ground truth.

use gentrack::sim::{generate, render, Scene};
use gentrack::{FrameInput, ImageView, Params, PixelFormat, Tracker};
use gentrack_monitor::{Animal, Event, Monitor, Settings, Sighting, Zone, ZoneKind};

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
    let settings = Settings { zones: zones.clone(), gone_after_s: 3.0, ..Default::default() };
    let mut tracked = Monitor::new(settings.clone()).unwrap();
    let mut truth = Monitor::new(settings).unwrap();
    let mut t = Tracker::new(Params::default(), 0).unwrap();
    let mut buf = Vec::new();
    // Records closed when an id was gone for gone_after_s, per side.
    let mut closed: (Vec<Animal>, Vec<Animal>) = (Vec::new(), Vec::new());
    for (k, f) in seq.frames.iter().enumerate() {
        render(&seq, k, &mut buf);
        let img = ImageView::new(&buf, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8).unwrap();
        let out =
            t.step(&FrameInput { frame: k as u64 + 1, detections: &f.detections, image: Some(img), image_size: None });
        let ts = k as f64 / fps;
        let seen: Vec<Sighting> = out.tracks.iter().map(Sighting::from).collect();
        for e in tracked.update(ts, &seen) {
            if let Event::Gone { animal, .. } = e {
                closed.0.push(*animal);
            }
        }
        let gt: Vec<Sighting> =
            f.gt.iter()
                .map(|g| Sighting {
                    id: g.id,
                    x: g.bbox.u,
                    y: g.bbox.v,
                    w: g.bbox.w,
                    h: g.bbox.h,
                    class_id: g.class_id,
                    matched: true,
                })
                .collect();
        for e in truth.update(ts, &gt) {
            if let Event::Gone { animal, .. } = e {
                closed.1.push(*animal);
            }
        }
    }
    let end = (seq.frames.len() - 1) as f64 / fps;
    let (a, b) = (tracked.summary(end), truth.summary(end));
    let all = (
        a.per_animal.iter().chain(&closed.0).cloned().collect::<Vec<_>>(),
        b.per_animal.iter().chain(&closed.1).cloned().collect::<Vec<_>>(),
    );
    let total = |s: &[Animal], f: &dyn Fn(&Animal) -> f64| s.iter().map(f).sum::<f64>();
    let lying = (total(&all.0, &|x| x.lying_s), total(&all.1, &|x| x.lying_s));
    let standing = (total(&all.0, &|x| x.standing_s), total(&all.1, &|x| x.standing_s));
    let feed = (
        total(&all.0, &|x| x.zone_s.get("feeding-alley").copied().unwrap_or(0.0)),
        total(&all.1, &|x| x.zone_s.get("feeding-alley").copied().unwrap_or(0.0)),
    );
    eprintln!("lying {lying:?} standing {standing:?} feeding-alley {feed:?} animals {} vs {}", a.animals, b.animals);
    assert!(lying.1 > 60.0, "the scene must have lying cows");
    assert!((lying.0 - lying.1).abs() <= 0.1 * lying.1, "lying time {lying:?}");
    assert!((standing.0 - standing.1).abs() <= 0.1 * standing.1, "standing time {standing:?}");
    // A cow whose track breaks is briefly followed under two ids, and both count in the zone
    // where it happened: zone time runs high (+21 % here), so the bound is looser than for the
    // per-animal states above.
    assert!((feed.0 - feed.1).abs() <= 0.25 * feed.1.max(10.0), "feeding-alley time {feed:?}");
    // Records of ids unseen for gone_after_s close, so the animals followed at the end are those
    // still tracked: the herd plus the ids of broken tracks not yet gone (16 for 12 cows when
    // this was written), never fewer than the herd less one.
    assert!(a.animals + 1 >= b.animals && 2 * a.animals <= 3 * b.animals, "{} vs {} animals", a.animals, b.animals);
}

/// The seconds (after a second of warm-up) in which the animals present now were not the cows
/// in the scene, as (second, counted, true), for the barn of `seed` (900 frames at 15 fps)
/// tracked from its rendered frames as the demo does.
fn wrong_seconds(seed: u64) -> Vec<(usize, usize, usize)> {
    let seq = generate(Scene::Barn, 900, seed);
    let fps = seq.fps as usize;
    let mut m = Monitor::new(Settings::default()).unwrap();
    let mut t = Tracker::new(Params::default(), 0).unwrap();
    let mut buf = Vec::new();
    let mut ever = std::collections::BTreeSet::new();
    let mut wrong = Vec::new();
    for (k, f) in seq.frames.iter().enumerate() {
        render(&seq, k, &mut buf);
        let img = ImageView::new(&buf, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8).unwrap();
        let out =
            t.step(&FrameInput { frame: k as u64 + 1, detections: &f.detections, image: Some(img), image_size: None });
        let ts = k as f64 / fps as f64;
        let seen: Vec<Sighting> = out.tracks.iter().map(Sighting::from).collect();
        ever.extend(seen.iter().map(|s| s.id));
        m.update(ts, &seen);
        if k % fps == 0 && k >= fps {
            let (got, want) = (m.summary(ts).animals, f.gt.len());
            if got != want {
                wrong.push((k / fps, got, want));
            }
        }
    }
    eprintln!("barn {seed}: ids ever seen {}, cows {}", ever.len(), seq.frames[0].gt.len());
    eprintln!("barn {seed}: seconds where the count was wrong (second, counted, true): {wrong:?}");
    wrong
}

/// The demo's barn (seed 1): the animals present now are the cows in the scene in every one of
/// its 59 seconds after warm-up. (The ids ever seen, which the count used to show, reach 21 for
/// the 12 cows.) Before a replaced id needed two matches to count again, a lost track that
/// picked up one false detection made it 13 in 4 seconds.
#[test]
fn the_herd_count_is_the_scene_count_in_every_second() {
    let wrong = wrong_seconds(1);
    assert!(wrong.is_empty(), "{wrong:?}");
}

/// Other barns (seeds 2 and 3): the count is within one in every second and exact in nine of
/// ten. What is left are tracks the tracker keeps on one cow while two overlap (both matched
/// to detections of their own, which the count cannot tell from two cows side by side), and a
/// cow hidden behind another for longer than `present_s`. Over seeds 1-8 the count was wrong
/// in 44 of 472 seconds (48 with a random draw per uniform, 50 before lone matched targets'
/// swarms skipped HoG, 63 before an id that took its animal back from a newer id made that one
/// stop counting, 86 when one match brought a replaced id back); 34 of them are seeds 6 and
/// 7's, whose cows lie unseen behind others for half a minute.
#[test]
fn the_herd_count_is_within_one_on_other_barns() {
    for seed in [2, 3] {
        let wrong = wrong_seconds(seed);
        assert!(wrong.iter().all(|&(_, got, want)| got.abs_diff(want) <= 1), "seed {seed}: {wrong:?}");
        assert!(wrong.len() * 10 <= 59, "seed {seed}: {} of 59 seconds wrong: {wrong:?}", wrong.len());
    }
}
