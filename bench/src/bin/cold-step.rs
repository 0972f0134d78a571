//! The step after a pause: why the daemon's step after the detections takes about three times
//! its back-to-back time. Super on the sim crowd (400 frames, image size 1920x1080, no frames),
//! one thread: each frame's sampling and PSO (`Tracker::prepare`), then a pause (none, or 33 ms
//! asleep or spinning, as between two lists at 30 fps), optionally a dry step on a copy of the
//! tracker with the previous list's detections and a further sleep, then the step itself
//! (`Tracker::step_prepared`), timed. Prints the p50 and p90 of each.
//!
//! usage: target/release/cold-step

use gentrack::sim::{generate, Scene};
use gentrack::{FrameInput, Params, Sequential, Tracker, Variant};
use std::time::{Duration, Instant};

/// How the time between prepare and step is spent.
#[derive(Clone, Copy)]
struct Pause {
    ms: u64,
    spinning: bool,
    /// A dry step on a copy first, then this many ms asleep.
    warm_then: Option<u64>,
}

fn wait(ms: u64, spinning: bool) {
    let d = Duration::from_millis(ms);
    if spinning {
        let end = Instant::now() + d;
        while Instant::now() < end {
            std::hint::spin_loop();
        }
    } else if ms > 0 {
        std::thread::sleep(d);
    }
}

fn main() {
    let seq = generate(Scene::Crowd, 400, 3);
    let pauses = [
        Pause { ms: 0, spinning: false, warm_then: None },
        Pause { ms: 33, spinning: false, warm_then: None },
        Pause { ms: 33, spinning: true, warm_then: None },
        Pause { ms: 33, spinning: false, warm_then: Some(0) },
        Pause { ms: 33, spinning: false, warm_then: Some(1) },
        Pause { ms: 33, spinning: false, warm_then: Some(2) },
    ];
    println!("| pause | dry step first | prepare p50 | step p50 | step p90 |");
    println!("|---|---|---|---|---|");
    for pause in pauses {
        let mut t = Tracker::new(Params::for_variant(Variant::Super), 0).expect("default parameters");
        let (mut prep, mut step) = (Vec::new(), Vec::new());
        for (k, f) in seq.frames.iter().enumerate() {
            let frame = k as u64 + 1;
            let input =
                FrameInput { frame, detections: &f.detections, image: None, image_size: Some((1920.0, 1080.0)) };
            let t0 = Instant::now();
            let p = t.prepare(frame, None, &Sequential);
            prep.push(t0.elapsed());
            wait(pause.ms, pause.spinning);
            if let Some(ms) = pause.warm_then {
                let dry = FrameInput { detections: &seq.frames[k.saturating_sub(1)].detections, ..input };
                let mut copy = t.clone();
                copy.step_prepared(&dry, Some(p.clone()), &Sequential);
                drop(copy);
                wait(ms, false);
            }
            let t1 = Instant::now();
            t.step_prepared(&input, Some(p), &Sequential);
            step.push(t1.elapsed());
        }
        prep.sort();
        step.sort();
        let us = |v: &[Duration], q: usize| v[v.len() * q / 100].as_micros();
        let how = match (pause.ms, pause.spinning) {
            (0, _) => "none".to_string(),
            (ms, true) => format!("{ms} ms spinning"),
            (ms, false) => format!("{ms} ms asleep"),
        };
        let dry = pause.warm_then.map_or("no".to_string(), |ms| format!("then {ms} ms asleep"));
        println!("| {how} | {dry} | {} us | {} us | {} us |", us(&prep, 50), us(&step, 50), us(&step, 90));
    }
}
