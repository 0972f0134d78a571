//! The GenTrack step (Alg. 2): particle sampling and PSO per target, target-oriented
//! association, and state updates of strong, weak and new tracks.

use crate::appearance::{cosine, hog, HogLayout, ImageView};
use crate::association::{assign, motion_cost_with, motion_cost_within, Pair};
use crate::border::{self, in_view};
use crate::fanout::per_track_chunks;
use crate::fanout::{Fanout, Sequential};
use crate::fitness::Neighbour;
use crate::geometry::{median, order_by, Bbox, State};
use crate::motion::{axis_scale, predict, sample};
use crate::neighbours::neighbour_lists;
use crate::params::{ParamError, Params, Variant};
use crate::pso::{optimise, FitnessTerms, SwarmContext};
use crate::rng::Stream;
use crate::trace::{SwarmBest, Trace, TrackTrace};
use crate::track::{Track, TrackState};

/// One detection of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The box.
    pub bbox: Bbox,
    /// Detector confidence in [0, 1].
    pub score: f64,
    /// Class id; passed through to the track.
    pub class_id: i32,
}

/// Everything the tracker sees of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// Frame number; keys the random streams together with the seed and track.
    pub frame: u64,
    /// Detections of this frame.
    pub detections: &'a [Detection],
    /// The frame's pixels, for appearance fitness. Without it the tracker runs on motion alone.
    pub image: Option<ImageView<'a>>,
    /// Image size (width, height) for the entrance penalty; taken from `image` when absent.
    pub image_size: Option<(f64, f64)>,
}

/// A reported track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOutput {
    /// Stable id, from 1.
    pub id: u64,
    /// Reported box: for strong tracks the matched detection (eq. 22); for weak ones the motion
    /// model's estimate
    /// (moved towards the swarm's best only with `weak.follow_best` above 0, and by the
    /// neighbours in Super).
    pub bbox: Bbox,
    /// Confidence of the last matched detection.
    pub score: f64,
    /// Class id of the last matched detection.
    pub class_id: i32,
    /// Strong, weak or new.
    pub state: TrackState,
    /// Age X^age.
    pub age: u32,
    /// Penalty X^pen.
    pub penalty: f64,
}

/// What one step produced.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepOutput {
    /// Reported tracks, ordered by id.
    pub tracks: Vec<TrackOutput>,
    /// Detections refused as invalid (non-finite, non-positive size, confidence not in [0, 1]).
    pub rejected: usize,
}

/// Per-target result of particle sampling and PSO.
#[derive(Debug, Clone)]
struct Plan {
    particles: crate::pso::Particles,
    gbest: State,
    best_fh: f64,
    evidence: bool,
    terms: Option<FitnessTerms>,
}

/// Cost of leaving a track unmatched in the assignment, the same for every track so that none
/// is favoured. Every C_ij is at most 1, so at 1 the assignment makes as many matches as the
/// gate allows.
const UNMATCHED_COST: f64 = 1.0;

const PURPOSE_PARTICLES: u64 = 1;
const PURPOSE_PSO: u64 = 2;

/// The GenTrack tracker. `step` is a pure function of the parameters, the seed, the inputs so far
/// and nothing else: the same inputs give the same tracks for any [`Fanout`].
#[derive(Debug, Clone)]
pub struct Tracker {
    params: Params,
    seed: u64,
    tracks: Vec<Track>,
    next_uid: u64,
    next_id: u64,
    frames_seen: u64,
    /// Counts steps and resets, so a [`Prepared`] stage made before either is not used.
    generation: u64,
    /// The last frame's small grey picture, for the camera's shift read from the pixels.
    thumb: Option<crate::frame_shift::Thumb>,
    /// The detector's jitter, measured from the tracks.
    jitter: crate::jitter::Jitter,
    /// The camera's motion the tracks' velocities lag behind.
    drift: crate::camera::Drift,
}

/// Particle sampling and PSO of every track for one frame (see [`Tracker::prepare`]).
#[derive(Debug, Clone)]
pub struct Prepared {
    frame: u64,
    generation: u64,
    image: Option<[usize; 5]>,
    predicted: Vec<State>,
    plans: Vec<Plan>,
    /// The frame's picture for the camera's motion (`camera.from_frames`), made here so the
    /// pass over the frame's pixels is off the latency path too.
    picture: Option<crate::frame_shift::Picture>,
    /// The confident tracks' common velocity (see [`common_velocity`]).
    common: State,
}

impl Tracker {
    /// A tracker with validated parameters and a seed.
    pub fn new(params: Params, seed: u64) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Tracker {
            params,
            seed,
            tracks: Vec::new(),
            next_uid: 1,
            next_id: 1,
            frames_seen: 0,
            generation: 0,
            thumb: None,
            jitter: Default::default(),
            drift: Default::default(),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// All live tracks, reported or not.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Drops every track and restarts ids: a new stream (for example a restarted detector).
    pub fn reset(&mut self) {
        self.tracks.clear();
        self.next_uid = 1;
        self.next_id = 1;
        self.frames_seen = 0;
        self.generation += 1;
        self.thumb = None;
        self.jitter = Default::default();
        self.drift = Default::default();
    }

    /// One frame on the calling thread.
    pub fn step(&mut self, input: &FrameInput<'_>) -> StepOutput {
        self.step_with(input, &Sequential)
    }

    /// One frame, fanning per-target sampling and PSO out through `fan`.
    pub fn step_with<E: Fanout>(&mut self, input: &FrameInput<'_>, fan: &E) -> StepOutput {
        self.step_prepared(input, None, fan)
    }

    /// The first stage of a step, particle sampling and PSO of every track for `frame`: the
    /// part that needs no detections. A caller that knows the next frame id (and holds its
    /// image, if any) can run it before the detections arrive, while the detector is still at
    /// work, and pass it to [`Tracker::step_prepared`]; the tracks come out the same as from
    /// [`Tracker::step_with`].
    pub fn prepare<E: Fanout>(&self, frame: u64, image: Option<ImageView<'_>>, fan: &E) -> Prepared {
        let p = &self.params;
        let layout = HogLayout::DEFAULT;
        let predicted: Vec<State> = self.tracks.iter().map(|t| predict(&t.x, &t.v, p)).collect();
        let tracks = &self.tracks;
        // Every track's neighbours in one list, track by track (`starts`), made once: for the
        // social term, and with a frame for where appearance is needed.
        let super_ = p.variant == Variant::Super;
        let (starts, list) = if super_ || (image.is_some() && p.variant != Variant::Simple) {
            neighbour_lists(&predicted, 1.0, fan)
        } else {
            (vec![0; tracks.len() + 1], Vec::new())
        };
        let flat: Vec<Neighbour> = if super_ {
            list.iter().map(|&j| Neighbour { x: predicted[j], v: tracks[j].v }).collect()
        } else {
            Vec::new()
        };
        // The frame's picture first: it reads every byte of the frame in order, which leaves
        // the frame in the cache for the swarms' HoG patches, read a few pixels at a time.
        let picture = image.as_ref().filter(|_| p.camera.from_frames == 1).map(crate::frame_shift::Picture::new);
        let seed = self.seed;
        let common = common_velocity(tracks, p);
        let plans: Vec<Plan> = fan.map(tracks.len(), |i| {
            let t = &tracks[i];
            let mut rng = Stream::keyed(seed, frame, t.uid, PURPOSE_PARTICLES);
            let mut particles: crate::pso::Particles =
                (0..p.pso.particles).map(|_| sample(&t.x, &t.v, &common, p, &mut rng).0).collect();
            if p.variant == Variant::Simple {
                return Plan { particles, gbest: predicted[i], best_fh: 0.0, evidence: false, terms: None };
            }
            let scale = axis_scale(&t.bbox());
            let vs_max = (scale * (p.motion.v_max + p.motion.uv_max)).norm();
            let ctx = SwarmContext {
                reference: predicted[i],
                previous: t.x,
                // HoG only where a target needs it: appearance tells a target from the others
                // near it and finds it again once missed; one matched last frame with no other
                // within its diagonal is found by motion alone (fresh sims with frames: HOTA
                // level, 11 % fewer instructions on the crowd; see bench/README.md). And only
                // where the frame shows it: see `in_view`.
                template: t.template.as_deref().filter(|_| {
                    (t.misses > 0 || starts[i] < starts[i + 1])
                        && image.is_some_and(|img| in_view(&predicted[i], size_of(&img)))
                }),
                image: image.as_ref(),
                neighbours: if super_ { &flat[starts[i]..starts[i + 1]] } else { &[] },
                eps_nei: t.bbox().diagonal(),
                vs_max,
                layout,
            };
            let mut prng = Stream::keyed(seed, frame, t.uid, PURPOSE_PSO);
            let r = optimise(&mut particles, &ctx, p, &mut prng);
            Plan {
                particles,
                gbest: r.gbest,
                best_fh: r.best_fh,
                evidence: r.with_appearance,
                terms: Some(r.gbest_terms),
            }
        });

        Prepared {
            frame,
            generation: self.generation,
            image: image.map(|i| i.identity()),
            predicted,
            plans,
            picture,
            common,
        }
    }

    /// True when `prepared` was made by this tracker in its current state for `input`'s frame
    /// and image view, so [`Tracker::step_prepared`] will use it.
    pub fn fits(&self, prepared: &Prepared, input: &FrameInput<'_>) -> bool {
        prepared.frame == input.frame
            && prepared.generation == self.generation
            && prepared.image == input.image.map(|i| i.identity())
    }

    /// One frame, with its first stage from [`Tracker::prepare`] when `prepared` was made by
    /// this tracker in its current state for this frame and the same image view; otherwise
    /// (or with `None`) the stage runs here.
    pub fn step_prepared<E: Fanout>(
        &mut self,
        input: &FrameInput<'_>,
        prepared: Option<Prepared>,
        fan: &E,
    ) -> StepOutput {
        self.step_traced(input, prepared, fan, None)
    }

    /// [`Tracker::step_prepared`] telling `trace` what it did to every track (see the `trace`
    /// module). The tracks are the same with a trace or without.
    ///
    /// The phases of Alg. 2, in order: camera motion, association, strong and weak updates,
    /// the neighbour adjustment (Super) and the camera's change of velocity for weak tracks,
    /// the entrance penalty, expiry, births, and the output policy.
    pub fn step_traced<E: Fanout>(
        &mut self,
        input: &FrameInput<'_>,
        prepared: Option<Prepared>,
        fan: &E,
        trace: Option<&mut dyn Trace>,
    ) -> StepOutput {
        let image = input.image;
        let prepared = match prepared {
            Some(pr) if self.fits(&pr, input) => pr,
            _ => self.prepare(input.frame, image, fan),
        };
        self.generation += 1;
        self.frames_seen += 1;
        let Prepared { mut predicted, mut plans, picture, common, .. } = prepared;
        let (dets, rejected) = filter_detections(input.detections);
        if let Some(w) = self.frame_motion(image.as_ref(), picture, &dets, &predicted) {
            warp_all(&mut self.tracks, &mut predicted, &mut plans, &w);
        }
        // The detections by centre u, once, for the camera's estimate and the pairs' sweep.
        let by_u = order_by(dets.iter().map(|d| d.bbox.u));
        if let Some(w) = self.camera_motion(&predicted, &dets, &by_u) {
            warp_all(&mut self.tracks, &mut predicted, &mut plans, &w);
        }
        let p = &self.params;
        let pairs = candidate_pairs(&self.tracks, &plans, &predicted, &dets, &by_u, p, fan);
        let mut assoc = associate(self.tracks.len(), dets.len(), &pairs);
        if let (Some(img), true) = (image.as_ref(), p.variant != Variant::Simple) {
            reidentify(&self.tracks, &plans, &predicted, &dets, img, &mut assoc, p);
        }
        let before: Vec<(State, State, bool)> = self.tracks.iter().map(|t| (t.x, t.v, t.misses == 0)).collect();
        let gains = self.jitter.gains(p.output.min_gain);
        let image_size = input.image_size.or_else(|| image.as_ref().map(size_of));
        let intake = Intake { gains, common, size: image_size };
        let samples = update(&mut self.tracks, &mut assoc, &plans, &dets, image.as_ref(), &intake, p);
        samples.iter().for_each(|s| self.jitter.add(s));
        if p.variant == Variant::Super {
            adjust_by_neighbours(&mut self.tracks, &before, p);
        }
        let drifting = follow_drift(&mut self.tracks, &plans, &before, &mut self.drift, p);
        follow_camera(&mut self.tracks, &plans, &before, p, drifting);
        if let Some(size) = image_size {
            entrance_penalty(&mut self.tracks, size, p);
        }
        let young = p.weak.young;
        let expires = |t: &Track| t.age >= p.weak.max_age || (t.hits < young && t.misses >= young);
        let mut traced: Vec<TrackTrace> = Vec::new();
        if trace.is_some() {
            traced = self
                .tracks
                .iter()
                .enumerate()
                .map(|(i, t)| TrackTrace {
                    predicted: Some(Bbox::from_state(&predicted[i])),
                    best: plans[i].terms.map(|terms| SwarmBest {
                        bbox: Bbox::from_state(&plans[i].gbest),
                        terms,
                        history: plans[i].best_fh,
                    }),
                    matched: assoc.matched[i].map(|q| (q.det, q.cost, q.motion)),
                    expired: expires(t),
                    ..trace_of(input.frame, t)
                })
                .collect();
        }
        self.tracks.retain(|t| !expires(t));
        for (di, d) in dets.iter().enumerate() {
            if !assoc.det_used[di] && d.score >= p.birth.min_conf {
                let feat = image.as_ref().map(|img| det_hog(&mut assoc.hogs, di, img, &d.bbox));
                let mut t = birth(self.next_uid, d, feat, &intake.common, p);
                if let Some(size) = intake.size {
                    border::note(&mut t.extent, &d.bbox, size);
                }
                self.tracks.push(t);
                self.next_uid += 1;
            }
        }
        let out = self.report(image_size);
        if let Some(tr) = trace {
            // Births, then every record with the ids and reports of this step.
            traced.extend(self.tracks.iter().filter(|t| t.state == TrackState::New).map(|t| trace_of(input.frame, t)));
            for r in traced.iter_mut() {
                if let Some(t) = self.tracks.iter().find(|t| t.uid == r.uid) {
                    r.id = t.id;
                    r.reported = t.id.is_some_and(|id| out.iter().any(|o| o.id == id));
                }
                tr.track(r);
            }
        }
        StepOutput { tracks: out, rejected }
    }
}

/// A track's trace record after the step's updates, without the association's part; the id
/// and report are set once the step's output is known.
fn trace_of(frame: u64, t: &Track) -> TrackTrace {
    TrackTrace {
        frame,
        uid: t.uid,
        id: t.id,
        state: t.state,
        reported: false,
        bbox: t.bbox(),
        predicted: None,
        best: None,
        matched: None,
        penalty: t.pen,
        age: t.age,
        hits: t.hits,
        misses: t.misses,
        recovered: t.recovered,
        expired: false,
    }
}

impl Tracker {
    /// The tracks the output policy reports after this step, ordered by id; a track gets its
    /// id when first reported. With the image's size known, a weak track is reported only
    /// while half its box is in the image (`in_view`).
    fn report(&mut self, image_size: Option<(f64, f64)>) -> Vec<TrackOutput> {
        let policy = &self.params.output;
        let warmup = self.frames_seen <= policy.min_hits as u64;
        let mut out = Vec::with_capacity(self.tracks.len());
        // A weak track more than half out of the image has left the view (see `in_view`).
        let gone = |t: &Track| t.state == TrackState::Weak && image_size.is_some_and(|size| !in_view(&t.x, size));
        for t in self.tracks.iter_mut().filter(|t| policy.reports(t, warmup) && !gone(t)) {
            let id = *t.id.get_or_insert_with(|| {
                self.next_id += 1;
                self.next_id - 1
            });
            out.push(TrackOutput {
                id,
                bbox: image_size.map_or(t.shown(), |size| border::complete(&t.shown(), t.extent, size)),
                score: t.score,
                class_id: t.class_id,
                state: t.state,
                age: t.age,
                penalty: t.pen,
            });
        }
        out.sort_by_key(|o| o.id);
        out
    }

    /// The camera's motion since the last frame read from the pixels (`camera.from_frames`),
    /// when it moves some corner of the frame by [`crate::frame_shift::DEADBAND`] or more;
    /// keeps this frame's picture (`picture`, made by [`Tracker::prepare`]).
    ///
    /// Targets are left out of the comparison: this frame's detections and every track's
    /// prediction (a hidden target moves on its own too).
    fn frame_motion(
        &mut self,
        image: Option<&ImageView<'_>>,
        picture: Option<crate::frame_shift::Picture>,
        dets: &[Detection],
        predicted: &[State],
    ) -> Option<crate::camera::Warp> {
        use crate::frame_shift::{motion, Thumb, DEADBAND};
        let (Some(img), Some(picture)) = (image, picture) else {
            self.thumb = None;
            return None;
        };
        let boxes: Vec<Bbox> = dets.iter().map(|d| d.bbox).chain(predicted.iter().map(Bbox::from_state)).collect();
        let next = Thumb::masked(picture, &boxes);
        let moved = self.thumb.as_ref().and_then(|prev| motion(prev, &next));
        self.thumb = Some(next);
        let w = moved?;
        // How far the warp moves the frame's corners, the farthest.
        let (fw, fh) = size_of(img);
        let reach = |d: f64, size: f64| d.abs().max(((w.s - 1.0) * size + d).abs());
        (reach(w.du, fw).hypot(reach(w.dv, fh)) >= DEADBAND).then_some(w)
    }

    /// The camera's motion from the last frame to this one (see the `camera` module), from
    /// the tracks confirmed and matched in the last frame.
    fn camera_motion(&self, predicted: &[State], dets: &[Detection], by_u: &[usize]) -> Option<crate::camera::Warp> {
        let min = self.params.camera.min_tracks as usize;
        if min == 0 {
            return None;
        }
        let confident: Vec<Bbox> = self
            .tracks
            .iter()
            .zip(predicted)
            .filter(|(t, _)| t.hits >= self.params.output.min_hits && t.misses == 0)
            .map(|(_, x)| Bbox::from_state(x))
            .collect();
        if confident.len() < min {
            return None;
        }
        let boxes: Vec<Bbox> = dets.iter().map(|d| d.bbox).collect();
        crate::camera::estimate_ordered(&confident, &boxes, by_u, min)
    }
}

/// The assignment of one frame: for each track its matched pair (detection, eq. 21 cost and
/// motion cost), if any, and which detections were taken.
struct Association {
    matched: Vec<Option<Pair>>,
    det_used: Vec<bool>,
    /// Each detection's HoG vector, once computed this frame (see [`det_hog`]).
    hogs: Vec<Option<Vec<f32>>>,
}

/// The HoG vector of detection `k`, computed at most once a frame: re-identification, the
/// template update of a match and a birth all read the same one.
fn det_hog<'h>(hogs: &'h mut [Option<Vec<f32>>], k: usize, img: &ImageView<'_>, d: &Bbox) -> &'h [f32] {
    hogs[k].get_or_insert_with(|| {
        let mut f = Vec::new();
        hog(img, d, &HogLayout::DEFAULT, &mut f);
        f
    })
}

/// Moves every track, prediction and particle by the camera's motion (see the `camera` module).
fn warp_all(tracks: &mut [Track], predicted: &mut [State], plans: &mut [Plan], w: &crate::camera::Warp) {
    for ((t, pr), plan) in tracks.iter_mut().zip(predicted.iter_mut()).zip(plans.iter_mut()) {
        t.warp(w);
        *pr = w.state(pr);
        plan.gbest = w.state(&plan.gbest);
        for q in plan.particles.iter_mut() {
            *q = w.state(q);
        }
    }
}

/// The Hungarian assignment over the target-oriented cost matrix of eqs. 21 and 30, given as
/// the admissible `pairs` of [`candidate_pairs`].
fn associate(n_tracks: usize, n_dets: usize, pairs: &[Pair]) -> Association {
    let matches = assign(&vec![UNMATCHED_COST; n_tracks], n_dets, pairs);
    let mut det_used = vec![false; n_dets];
    let mut matched = vec![None; n_tracks];
    // Pairs come track by track (`candidate_pairs`), so a track's pairs are found by halving.
    for &(ti, di) in &matches {
        let first = pairs.partition_point(|q| q.track < ti);
        matched[ti] = pairs[first..].iter().take_while(|q| q.track == ti).find(|q| q.det == di).copied();
        det_used[di] = true;
    }
    Association { matched, det_used, hogs: vec![None; n_dets] }
}

/// Re-identification by appearance (Strengthen and Super, with a frame): an unmatched
/// confirmed track and an unmatched detection that would start a new track are matched when
/// the detection's HoG is more like this track's template than like any other confirmed
/// track's, by `appearance.reid_margin`, and it lies where the target could have walked since
/// its last match (`motion.v_max` box sizes a frame from the prediction), while the track's
/// prediction is still in the image. A target that comes out from behind another after its
/// prediction drifted off then keeps its id instead of being born again; among look-alikes the
/// margin is not met and nothing changes. The pairs are solved by the same assignment, most
/// alike first.
fn reidentify(
    tracks: &[Track],
    plans: &[Plan],
    predicted: &[State],
    dets: &[Detection],
    img: &ImageView<'_>,
    assoc: &mut Association,
    p: &Params,
) {
    let margin = p.appearance.reid_margin;
    if margin >= 1.0 {
        return;
    }
    // A track whose predicted centre has left the image stands for a target that walked out of
    // view: a detection inside is someone else. (The centre, not half the box as `in_view`
    // asks of appearance.)
    let (w, h) = size_of(img);
    let centre_inside = |x: &State| (0.0..=w).contains(&x[0]) && (0.0..=h).contains(&x[1]);
    let lost: Vec<usize> = (0..tracks.len())
        .filter(|&i| {
            assoc.matched[i].is_none()
                && tracks[i].hits >= p.output.min_hits
                && tracks[i].template.is_some()
                && centre_inside(&predicted[i])
        })
        .collect();
    let free: Vec<usize> =
        (0..dets.len()).filter(|&k| !assoc.det_used[k] && dets[k].score >= p.birth.min_conf).collect();
    if lost.is_empty() || free.is_empty() {
        return;
    }
    // Per free detection, once: its cosine with every confirmed track's template, and the
    // two best of them, so each lost track's rival is the best of the others.
    let mut looks: Vec<Option<Looks>> = vec![None; free.len()];
    let mut pairs = Vec::new();
    for (a, &i) in lost.iter().enumerate() {
        let pb = Bbox::from_state(&predicted[i]);
        let reach = p.motion.v_max * (tracks[i].misses + 1) as f64 + 0.5;
        for (b, &k) in free.iter().enumerate() {
            let d = &dets[k].bbox;
            if (d.u - pb.u).abs() > reach * pb.w || (d.v - pb.v).abs() > reach * pb.h {
                continue;
            }
            let l = looks[b]
                .get_or_insert_with(|| Looks::new(det_hog(&mut assoc.hogs, k, img, d), tracks, p.output.min_hits));
            let sim = l.sims[i];
            // Another target that looks about as much like it: appearance cannot tell them apart.
            if l.best_other(i) <= sim - margin {
                pairs.push(Pair { track: a, det: b, cost: 1.0 - sim, motion: 0.0 });
            }
        }
    }
    for (a, b) in assign(&vec![UNMATCHED_COST; lost.len()], free.len(), &pairs) {
        let (i, k) = (lost[a], free[b]);
        let motion = crate::association::motion_cost(&plans[i].particles, &dets[k].bbox);
        assoc.matched[i] = Some(Pair { track: i, det: k, cost: pair_cost(motion, &dets[k], &tracks[i], p), motion });
        assoc.det_used[k] = true;
    }
}

/// How much a detection looks like each confirmed track (`reidentify`).
#[derive(Clone)]
struct Looks {
    /// Cosine of the detection's HoG with each track's template (-inf: unconfirmed or none).
    sims: Vec<f64>,
    /// The best cosine and its track, and the second best.
    best: (f64, usize),
    second: f64,
}

impl Looks {
    fn new(feat: &[f32], tracks: &[Track], min_hits: u32) -> Self {
        let sims: Vec<f64> = tracks
            .iter()
            .map(|t| match t.template.as_deref() {
                Some(tpl) if t.hits >= min_hits => cosine(feat, tpl),
                _ => f64::NEG_INFINITY,
            })
            .collect();
        let (mut best, mut second) = ((f64::NEG_INFINITY, usize::MAX), f64::NEG_INFINITY);
        for (j, &c) in sims.iter().enumerate() {
            if c > best.0 {
                second = best.0;
                best = (c, j);
            } else if c > second {
                second = c;
            }
        }
        Looks { sims, best, second }
    }

    /// The highest cosine among the tracks other than `i`.
    fn best_other(&self, i: usize) -> f64 {
        if self.best.1 == i {
            self.second
        } else {
            self.best.0
        }
    }
}

/// How a match is taken in: the jitter filter's gains for the reported box, and the common
/// velocity (a camera's pan) the velocity clamp is centred on.
struct Intake {
    gains: [f64; 4],
    common: State,
    /// The image's size, when known: where the border cuts detections.
    size: Option<(f64, f64)>,
}

/// Strong updates (eq. 22) of matched tracks, with their templates, and weak
/// updates (Simple: eq. 23; Strengthen and Super: eqs. 24, 25) of the others.
fn update(
    tracks: &mut [Track],
    assoc: &mut Association,
    plans: &[Plan],
    dets: &[Detection],
    image: Option<&ImageView<'_>>,
    intake: &Intake,
    p: &Params,
) -> Vec<[State; 4]> {
    let mut samples = Vec::with_capacity(tracks.len());
    for (i, t) in tracks.iter_mut().enumerate() {
        t.steps += 1;
        match assoc.matched[i] {
            Some(q) => {
                let d = &dets[q.det];
                t.observe_innovation(q.motion);
                let shown = (t.misses == 0).then(|| predict(&t.shown_box, &t.v, p));
                t.strong(&d.bbox, d.score, d.class_id, &intake.common, p);
                if let Some(size) = intake.size {
                    border::note(&mut t.extent, &d.bbox, size);
                }
                let h = &t.history;
                let n = h.len();
                if n >= 4 && h[n - 1].0 - h[n - 4].0 == 3 {
                    samples.push([h[n - 4].1, h[n - 3].1, h[n - 2].1, h[n - 1].1]);
                }
                t.shown_box = crate::jitter::filter(shown, &t.x, intake.gains);
                if let Some(img) = image {
                    t.learn_template(det_hog(&mut assoc.hogs, q.det, img, &d.bbox), p.appearance.template_keep);
                }
            }
            None => match p.variant {
                Variant::Simple => t.weak_simple(p),
                _ => t.weak_swarm(&plans[i].gbest, plans[i].best_fh, plans[i].evidence, p),
            },
        }
    }
    samples
}

/// Super's neighbour adjustment of weak tracks (eq. 31). Neighbours stand where strong ones
/// were matched and weak ones were before this frame (`before`: state, velocity, seen).
fn adjust_by_neighbours(tracks: &mut [Track], before: &[(State, State, bool)], p: &Params) {
    let nstate: Vec<State> =
        tracks.iter().zip(before).map(|(t, b)| if t.state == TrackState::Strong { t.x } else { b.0 }).collect();
    for i in 0..tracks.len() {
        if tracks[i].state != TrackState::Weak {
            continue;
        }
        let nb = neighbours_of(i, &tracks[i].x, &nstate, tracks, 1.0)
            .or_else(|| neighbours_of(i, &tracks[i].x, &nstate, tracks, p.weak.nei_expand));
        if let Some(nb) = nb {
            tracks[i].adjust_by_neighbours(&nb, p.weak.sigma_s);
        }
    }
}

/// Confident tracks the common change of velocity needs (see `params::Camera::min_tracks`):
/// with 5 or 6 the rendered barn's dozen cows, walking on their own, moved every hidden cow
/// (-0.6 to -0.9 HOTA, `loso.py --moving --sims --rates`, seeds 0-3), where the camera's
/// estimate at those counts cost it nothing.
const FOLLOW_MIN_TRACKS: usize = 8;

/// The velocity most targets share: per axis the median over confident tracks (confirmed,
/// matched last frame) when there are `FOLLOW_MIN_TRACKS` of them and it exceeds the camera's
/// `DEADBAND` (a tenth of their median width a frame), else zero. That is a pan, and the
/// velocity clamp `motion.v_max` then bounds each target's own motion about it: clamped as a
/// whole, a pan of 8 px a frame stopped every track of a person narrower than 32 px short of
/// it, the hidden ones falling behind (MOT17 runs panned / shaken, seeds 0-3: +0.23 / +0.21
/// HOTA; still runs unchanged, where crowds seldom walk a tenth of a width a frame together).
fn common_velocity(tracks: &[Track], p: &Params) -> State {
    if p.camera.min_tracks == 0 {
        return State::zeros();
    }
    let seen = |t: &&Track| confident(t, t.misses == 0, p);
    let (mut n, mut least) = (0, f64::INFINITY);
    for t in tracks.iter().filter(seen) {
        n += 1;
        least = least.min(t.x[2]);
    }
    if n < FOLLOW_MIN_TRACKS {
        return State::zeros();
    }
    // The usual case, a still camera, without sorting: the median (the upper one, as `median`
    // takes it) of n values lies above a bound only if n - n / 2 of them do, below minus it
    // only if n / 2 + 1 do; within 0.7 of the band of the narrowest box in both axes, the
    // common speed is within the band of the median width.
    let bound = 0.7 * crate::camera::DEADBAND * least;
    let mut beyond = [[0; 2]; 2];
    for t in tracks.iter().filter(seen) {
        for (k, b) in beyond.iter_mut().enumerate() {
            b[0] += usize::from(t.v[k] > bound);
            b[1] += usize::from(t.v[k] < -bound);
        }
    }
    if beyond.iter().all(|b| b[0] < n - n / 2 && b[1] < n / 2 + 1) {
        return State::zeros();
    }
    let mut buf = Vec::with_capacity(n);
    let mut median_of = |f: fn(&Track) -> f64| {
        buf.clear();
        buf.extend(tracks.iter().filter(seen).map(f));
        median(&mut buf)
    };
    let (cu, cv, w) = (median_of(|t| t.v[0]), median_of(|t| t.v[1]), median_of(|t| t.x[2]));
    if (cu * cu + cv * cv).sqrt() < crate::camera::DEADBAND * w {
        return State::zeros();
    }
    State::new(cu, cv, 0.0, 0.0)
}

/// A track that speaks for the camera: confirmed, and matched in this frame and the last
/// (`matched_before`).
fn confident(t: &Track, matched_before: bool, p: &Params) -> bool {
    t.state == TrackState::Strong && matched_before && t.hits > p.output.min_hits + 1
}

/// A weak track whose swarm found no appearance evidence: the camera's motion moves it.
fn unplaced(t: &Track, plan: &Plan) -> bool {
    t.state == TrackState::Weak && !plan.evidence
}

/// Weak tracks take on the confident tracks' common change of velocity, the median over
/// tracks matched in this frame and the last: a camera that speeds up or slows down its pan
/// (see `params::Camera::min_tracks`).
fn follow_camera(tracks: &mut [Track], plans: &[Plan], before: &[(State, State, bool)], p: &Params, drifting: bool) {
    if p.camera.min_tracks == 0 {
        return;
    }
    let (mut du, mut dv) = (Vec::with_capacity(tracks.len()), Vec::with_capacity(tracks.len()));
    for (t, b) in tracks.iter().zip(before) {
        if confident(t, b.2, p) {
            du.push(t.v[0] - b.1[0]);
            dv.push(t.v[1] - b.1[1]);
        }
    }
    let need =
        if drifting { p.camera.min_tracks as usize } else { FOLLOW_MIN_TRACKS.max(p.camera.min_tracks as usize) };
    if du.len() < need {
        return;
    }
    let (cu, cv) = (median(&mut du), median(&mut dv));
    for (t, _) in tracks.iter_mut().zip(plans).filter(|(t, pl)| unplaced(t, pl)) {
        t.v[0] += cu;
        t.v[1] += cv;
    }
}

/// Weak tracks that appearance cannot place move by the confident tracks' median miss where
/// it persists or stands out of their own errors (see [`crate::camera::Drift`]); true when
/// they do.
fn follow_drift(
    tracks: &mut [Track],
    plans: &[Plan],
    before: &[(State, State, bool)],
    drift: &mut crate::camera::Drift,
    p: &Params,
) -> bool {
    if p.camera.min_tracks == 0 {
        return false;
    }
    let n = tracks.iter().zip(before).filter(|(t, b)| confident(t, b.2, p)).count();
    if n < p.camera.min_tracks as usize {
        drift.observe(None);
        return false;
    }
    // The misses in u and v, then the widths and heights, in one buffer (see `Miss::of`).
    let mut buf = vec![0.0; 4 * n];
    let mut least = [f64::INFINITY; 2];
    for (k, (t, b)) in tracks.iter().zip(before).filter(|(t, b)| confident(t, b.2, p)).enumerate() {
        let pred = predict(&b.0, &b.1, p);
        buf[k] = t.x[0] - pred[0];
        buf[n + k] = t.x[1] - pred[1];
        buf[2 * n + k] = t.x[2];
        buf[3 * n + k] = t.x[3];
        least = [least[0].min(t.x[2]), least[1].min(t.x[3])];
    }
    let miss = crate::camera::Miss::of(&mut buf, least);
    let [su, sv] = drift.observe(Some(miss));
    if su == 0.0 && sv == 0.0 {
        return false;
    }
    for (t, _) in tracks.iter_mut().zip(plans).filter(|(t, pl)| unplaced(t, pl)) {
        t.x[0] += su;
        t.x[1] += sv;
    }
    true
}

/// The entrance penalty: a weak track near the image border (or outside it) ages faster.
fn entrance_penalty(tracks: &mut [Track], (w, h): (f64, f64), p: &Params) {
    for t in tracks.iter_mut().filter(|t| t.state == TrackState::Weak) {
        let b = t.bbox();
        let (mx, my) = (p.weak.border_margin * b.w, p.weak.border_margin * b.h);
        if b.u < mx || b.v < my || b.u > w - mx || b.v > h - my {
            t.age += p.weak.border_age_step;
        }
    }
}

/// An image's width and height.
fn size_of(image: &ImageView<'_>) -> (f64, f64) {
    (image.width() as f64, image.height() as f64)
}

/// A new track from an unmatched confident detection (eq. 22, second line), with its template
/// (the detection's HoG, when there is a frame) and the common velocity, a camera's pan: a
/// target first seen moves with it, as most do (zero for a still camera).
fn birth(uid: u64, d: &Detection, feat: Option<&[f32]>, common: &State, p: &Params) -> Track {
    let mut t = Track::new(uid, &d.bbox, d.score, d.class_id);
    t.v = *common;
    if let Some(feat) = feat {
        t.learn_template(feat, p.appearance.template_keep);
    }
    t
}

impl crate::params::Output {
    /// The output policy: whether `t` is reported after this frame's updates. Strong tracks
    /// once they have `min_hits` matches (or were reported before), new ones only in the first
    /// `min_hits` frames of a stream (`warmup`), weak ones that were reported before for up to
    /// `weak_frames` frames after their last match, or longer while their misses times their
    /// innovation stay within `innovation` or the frame vouches for them (recovered, eq. 25),
    /// and only while their innovation is within it (1 turns the innovation's budget and gate
    /// off: every weak track up to `weak_frames` or while recovered).
    fn reports(&self, t: &Track, warmup: bool) -> bool {
        match t.state {
            TrackState::Strong => t.hits >= self.min_hits || t.id.is_some(),
            TrackState::New => self.min_hits <= 1 || warmup,
            TrackState::Weak => {
                t.id.is_some()
                    && t.innovation <= self.innovation
                    && (t.misses <= self.weak_frames
                        || t.recovered
                        || (self.innovation < 1.0 && t.misses as f64 * t.innovation <= self.innovation))
            }
        }
    }
}

fn filter_detections(dets: &[Detection]) -> (Vec<Detection>, usize) {
    let mut out = Vec::with_capacity(dets.len());
    let mut rejected = 0;
    for d in dets {
        if !d.bbox.is_valid() || !(0.0..=1.0).contains(&d.score) {
            rejected += 1;
        } else {
            out.push(*d);
        }
    }
    (out, rejected)
}

fn neighbours_of(i: usize, x: &State, states: &[State], tracks: &[Track], scale: f64) -> Option<Vec<State>> {
    let r = Bbox::from_state(x).diagonal() * scale;
    let nb: Vec<State> = states
        .iter()
        .enumerate()
        .filter(|(j, s)| *j != i && tracks[*j].hits > 1 && ((s[0] - x[0]).powi(2) + (s[1] - x[1]).powi(2)).sqrt() < r)
        .map(|(_, s)| *s)
        .collect();
    if nb.is_empty() {
        None
    } else {
        Some(nb)
    }
}

/// C_ij of eq. 21 from the pair's motion cost (eq. 30), the detection's confidence and the
/// track's penalty.
fn pair_cost(motion: f64, d: &Detection, t: &Track, p: &Params) -> f64 {
    p.cost.lambda_p * motion + p.cost.lambda_d * (1.0 - d.score) + p.cost.lambda_h * t.pen
}

/// Admissible pairs with their eq. 21 cost, track by track. Detections are swept by centre u
/// (`order`: their indices in that order) so each track only looks at detections that could
/// overlap or lie within the distance bound; the tracks are shared out through `fan`.
///
/// A pair the gate turns away is admitted still when appearance moved the track's particles
/// (its swarm used a frame), the motion model's own prediction passes the gate, and neither
/// the track nor the detection has another pair: appearance may pull a swarm off a
/// detection that jitters, but must not make a lone target's track miss it and a new one be
/// born (fresh sims with frames, bench/README.md). Without frames the pairs are the same.
fn candidate_pairs<E: Fanout>(
    tracks: &[Track],
    plans: &[Plan],
    predicted: &[State],
    dets: &[Detection],
    order: &[usize],
    p: &Params,
    fan: &E,
) -> Vec<Pair> {
    let us: Vec<f64> = order.iter().map(|&k| dets[k].bbox.u).collect();
    let max_det_diag = dets.iter().map(|d| d.bbox.diagonal()).fold(0.0, f64::max);
    let max_det_w = dets.iter().map(|d| d.bbox.w).fold(0.0, f64::max);
    let max_det_h = dets.iter().map(|d| d.bbox.h).fold(0.0, f64::max);
    let parts = per_track_chunks(fan, tracks.len(), |range| {
        let mut pairs = Vec::with_capacity(4 * range.len());
        let mut rescued = Vec::new();
        let mut diagonals = Vec::with_capacity(p.pso.particles);
        for i in range {
            let t = &tracks[i];
            let pb = Bbox::from_state(&predicted[i]);
            let pb_diag = pb.diagonal();
            let gate = t.gate(p);
            // A pair passes the gate only if some particle has C_m <= gate: it overlaps the
            // detection, or lies within gate * d_o of it. Beyond that reach no particle can.
            let (mut su, mut sv, mut mw, mut mh, mut md) = (0.0f64, 0.0f64, pb.w, pb.h, pb_diag);
            diagonals.clear();
            for s in &plans[i].particles {
                let b = Bbox::from_state(s);
                su = su.max((b.u - pb.u).abs());
                sv = sv.max((b.v - pb.v).abs());
                mw = mw.max(b.w);
                mh = mh.max(b.h);
                let d = b.diagonal();
                md = md.max(d);
                diagonals.push(d);
            }
            let far = gate * (md + max_det_diag);
            let reach_u = su + ((mw + max_det_w) / 2.0).max(far);
            let reach_v = sv + ((mh + max_det_h) / 2.0).max(far);
            let lo = us.partition_point(|&u| u < pb.u - reach_u);
            for &dk in &order[lo..] {
                let d = &dets[dk];
                if d.bbox.u > pb.u + reach_u {
                    break;
                }
                if (d.bbox.v - pb.v).abs() > reach_v {
                    continue;
                }
                match motion_cost_within(&plans[i].particles, &diagonals, &d.bbox, gate) {
                    Some(cm) => pairs.push(Pair { track: i, det: dk, cost: pair_cost(cm, d, t, p), motion: cm }),
                    None if plans[i].evidence
                        && motion_cost_within(&[predicted[i]], &[pb_diag], &d.bbox, gate).is_some() =>
                    {
                        let cm = motion_cost_with(&plans[i].particles, &diagonals, &d.bbox);
                        rescued.push(Pair { track: i, det: dk, cost: pair_cost(cm, d, t, p), motion: cm });
                    }
                    None => {}
                }
            }
        }
        (pairs, rescued)
    });
    // The first job's pairs are the list (a small scene is one job: nothing copied).
    let mut parts = parts.into_iter();
    let (mut pairs, mut rescued) = parts.next().unwrap_or_default();
    for (part, r) in parts {
        pairs.extend(part);
        rescued.extend(r);
    }
    if rescued.is_empty() {
        return pairs;
    }
    let (mut per_track, mut per_det) = (vec![0u32; tracks.len()], vec![0u32; dets.len()]);
    for q in pairs.iter().chain(&rescued) {
        per_track[q.track] += 1;
        per_det[q.det] += 1;
    }
    rescued.retain(|q| per_track[q.track] == 1 && per_det[q.det] == 1);
    if !rescued.is_empty() {
        // Still track by track, as `associate` reads them; the other pairs keep their order.
        pairs.extend(rescued);
        pairs.sort_by_key(|q| q.track);
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(x: f64, y: f64) -> Detection {
        Detection { bbox: Bbox::from_tlwh(x, y, 20.0, 40.0), score: 0.9, class_id: 1 }
    }

    /// A w x h RGB frame of random texture, where every box has a look of its own.
    fn noise(w: usize, h: usize) -> Vec<u8> {
        let mut r = Stream::keyed(3, 0, 0, 0);
        (0..w * h * 3).map(|_| r.below(256) as u8).collect()
    }

    #[test]
    fn appearance_only_where_a_target_needs_it() {
        // A textured frame, two targets side by side and one on its own.
        let (w, h) = (240usize, 100usize);
        let buf = noise(w, h);
        let img = ImageView::new(&buf, w, h, w * 3, crate::PixelFormat::Rgb8).unwrap();
        let all = [det(20.0, 20.0), det(35.0, 20.0), det(180.0, 20.0)];
        let mut tr = Tracker::new(Params::default(), 1).unwrap();
        for f in 1..=3 {
            tr.step(&FrameInput { frame: f, detections: &all, image: Some(img), image_size: None });
        }
        assert!(tr.tracks.iter().all(|t| t.template.is_some() && t.misses == 0));
        let evidence = |tr: &Tracker, f: u64| -> Vec<bool> {
            tr.prepare(f, Some(img), &Sequential).plans.iter().map(|p| p.evidence).collect()
        };
        assert_eq!(evidence(&tr, 4), [true, true, false]);
        // Once missed, the lone target's swarm looks for it by appearance too.
        tr.step(&FrameInput { frame: 4, detections: &all[..2], image: Some(img), image_size: None });
        assert_eq!(evidence(&tr, 5), [true, true, true]);
    }

    #[test]
    fn a_weak_track_the_frame_vouches_for_stays_reported() {
        let out = Params::default().output;
        let mut t = Track::new(1, &Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0), 0.9, 1);
        (t.id, t.state, t.innovation) = (Some(1), TrackState::Weak, out.innovation / 2.0);
        // Past its frames and its innovation's budget, a weak track is no longer reported...
        t.misses = out.weak_frames.max(3) + 1;
        assert!(!out.reports(&t, false));
        // ...unless the frame shows its target (recovered, eq. 25).
        t.recovered = true;
        assert!(out.reports(&t, false));
        // A track never reported, or whose detections kept jumping, is not, recovered or not.
        t.id = None;
        assert!(!out.reports(&t, false));
        (t.id, t.innovation) = (Some(1), out.innovation * 2.0);
        assert!(!out.reports(&t, false));
    }

    #[test]
    fn appearance_is_read_only_where_half_the_box_is_in_view() {
        let buf = vec![0u8; 100 * 50 * 3];
        let img = ImageView::new(&buf, 100, 50, 300, crate::PixelFormat::Rgb8).unwrap();
        // A 20 x 10 box with its centre at u: inside, a third out, half out, more than half out.
        let at = |u: f64| in_view(&State::new(u, 25.0, 20.0, 10.0), size_of(&img));
        assert!(at(50.0) && at(3.4) && at(100.0));
        assert!(!at(-0.1) && !at(100.1) && !at(-30.0));
        // A missed track whose prediction has mostly left the image gets no appearance evidence.
        let mut tr = Tracker::new(Params::default(), 1).unwrap();
        let d = Detection { bbox: Bbox::from_tlwh(80.0, 20.0, 20.0, 10.0), score: 0.9, class_id: 1 };
        for f in 1..=3 {
            tr.step(&FrameInput { frame: f, detections: &[d], image: Some(img), image_size: None });
        }
        tr.tracks[0].misses = 1;
        let evidence = |tr: &Tracker| tr.prepare(4, Some(img), &Sequential).plans[0].evidence;
        assert!(evidence(&tr));
        tr.tracks[0].x[0] = 108.0;
        assert!(!evidence(&tr));
    }

    #[test]
    fn a_track_gone_out_of_view_is_not_reidentified() {
        // A lost, confirmed track whose template is the look of a free detection, predicted
        // within reach of it: inside the image it is re-identified, past the edge it is not.
        let (w, h) = (240usize, 100usize);
        let buf = noise(w, h);
        let img = ImageView::new(&buf, w, h, w * 3, crate::PixelFormat::Rgb8).unwrap();
        let p = Params::default();
        let d = det(200.0, 30.0);
        let mut t = Track::new(1, &d.bbox, 0.9, 1);
        (t.hits, t.misses) = (p.output.min_hits, 10);
        t.template = Some(det_hog(&mut [None], 0, &img, &d.bbox).to_vec());
        let plan =
            Plan { particles: [t.x].into_iter().collect(), gbest: t.x, best_fh: 0.0, evidence: false, terms: None };
        let matched = |u: f64| {
            let mut x = t.x;
            x[0] = u;
            let mut assoc = Association { matched: vec![None], det_used: vec![false], hogs: vec![None] };
            reidentify(std::slice::from_ref(&t), std::slice::from_ref(&plan), &[x], &[d], &img, &mut assoc, &p);
            assoc.matched[0].is_some()
        };
        assert!(matched(230.0));
        assert!(!matched(245.0));
    }

    /// The hidden target's error, in box widths, after 20 frames hidden while the camera
    /// moves the view by `camera(frame)` pixels: eight people standing in a row, seven in
    /// view (fewer than `FOLLOW_MIN_TRACKS`).
    fn hidden_error(p: Params, camera: impl Fn(u64) -> f64) -> f64 {
        let hidden = 40..60u64;
        let mut tr = Tracker::new(p, 0).unwrap();
        for f in 1..hidden.end {
            let dets: Vec<Detection> = (0..8)
                .filter(|&k| k > 0 || !hidden.contains(&f))
                .map(|k| Detection {
                    bbox: Bbox::from_tlwh(100.0 + 80.0 * k as f64 + camera(f), 200.0, 40.0, 100.0),
                    score: 0.9,
                    class_id: 1,
                })
                .collect();
            tr.step(&FrameInput { frame: f, detections: &dets, image: None, image_size: Some((4000.0, 1000.0)) });
        }
        let t = tr.tracks().iter().find(|t| t.uid == 1).expect("the hidden target's track");
        assert_eq!(t.misses, 20);
        (t.x[0] - (120.0 + camera(hidden.end - 1))).abs() / 40.0
    }

    /// Strengthen and the same without the camera rules: Super's eq. 31 also pulls the hidden
    /// track towards its neighbours, here all on one side of it.
    fn with_and_without_camera() -> (Params, Params) {
        let on = Params::for_variant(Variant::Strengthen);
        let off = Params { camera: crate::params::Camera { min_tracks: 0, ..on.camera.clone() }, ..on.clone() };
        (on, off)
    }

    #[test]
    fn the_velocity_clamp_bounds_a_targets_own_motion_not_the_pan() {
        // Ten people 40 px wide standing in a row, panned 12 px a frame: more than
        // `motion.v_max` (0.25 widths, 10 px) lets one target move on its own. Their tracks
        // take the pan's whole speed, the one hidden for 20 frames keeps up with it, and one
        // first seen mid-pan starts with it.
        let p = Params::for_variant(Variant::Strengthen);
        assert!(12.0 > p.motion.v_max * 40.0);
        let mut tr = Tracker::new(p, 0).unwrap();
        for f in 1..60u64 {
            let mut dets: Vec<Detection> = (0..10)
                .filter(|&k| k > 0 || f < 40)
                .map(|k| Detection {
                    bbox: Bbox::from_tlwh(100.0 + 80.0 * k as f64 + 12.0 * f as f64, 200.0, 40.0, 100.0),
                    score: 0.9,
                    class_id: 1,
                })
                .collect();
            if f == 59 {
                dets.push(Detection { bbox: Bbox::from_tlwh(100.0 + 12.0 * f as f64, 500.0, 40.0, 100.0), ..dets[0] });
            }
            tr.step(&FrameInput { frame: f, detections: &dets, image: None, image_size: Some((4000.0, 1000.0)) });
        }
        let born = tr.tracks().iter().find(|t| t.hits == 1).expect("the newcomer's track");
        assert!((born.v[0] - 12.0).abs() < 0.1, "born with {}", born.v[0]);
        let seen: Vec<&Track> = tr.tracks().iter().filter(|t| t.misses == 0 && t.hits > 1).collect();
        assert_eq!(seen.len(), 9);
        assert!(
            seen.iter().all(|t| (t.v[0] - 12.0).abs() < 0.1),
            "{:?}",
            seen.iter().map(|t| t.v[0]).collect::<Vec<_>>()
        );
        let hidden = tr.tracks().iter().find(|t| t.uid == 1).expect("the hidden target's track");
        assert_eq!(hidden.misses, 20);
        assert!((hidden.x[0] - (120.0 + 12.0 * 59.0)).abs() < 0.1 * 40.0, "at {}", hidden.x[0]);
    }

    #[test]
    fn a_hidden_target_keeps_up_with_a_pan_that_speeds_up() {
        // Every track's velocity lags the pan by the same few tenths of a pixel a frame (too
        // little for `estimate`'s deadband); the hidden one follows the others' persistent
        // miss and their change of velocity.
        let (on, off) = with_and_without_camera();
        let pan = |f: u64| 0.06 * (f as f64).powi(2);
        let (with, without) = (hidden_error(on.clone(), pan), hidden_error(off, pan));
        assert!(with < 0.05 && without > 0.5, "off by {with:.2} widths, {without:.2} without following the camera");
        // A still camera: nothing to follow, the hidden track stays where the target stands.
        assert!(hidden_error(on, |_| 0.0) < 0.01);
    }

    #[test]
    fn a_hidden_target_keeps_up_with_a_shake_inside_the_deadband() {
        // The view moves 1.5 pixels a frame, turning every 4 frames: the misses stay inside
        // `estimate`'s deadband (4 pixels) and turn too often for the drift, but every
        // target misses alike, so the hidden one follows (0.27 widths off without).
        let (on, off) = with_and_without_camera();
        let shake = |f: u64| 1.5 * (4 - (((f + 1) % 8) as i64 - 4).abs()) as f64;
        let (with, without) = (hidden_error(on, shake), hidden_error(off, shake));
        assert!(with < 0.05 && without > 0.2, "off by {with:.2} widths, {without:.2} without following the camera");
    }

    #[test]
    fn keeps_identity_of_a_moving_target() {
        for v in [Variant::Simple, Variant::Strengthen, Variant::Super] {
            let mut tr = Tracker::new(Params::for_variant(v), 1).unwrap();
            let mut ids = Vec::new();
            for f in 1..=40u64 {
                let dets = if (15..20).contains(&f) {
                    vec![]
                } else {
                    vec![det(10.0 + 2.0 * f as f64, 50.0), det(300.0, 50.0 + f as f64)]
                };
                let out = tr.step(&FrameInput { frame: f, detections: &dets, image: None, image_size: None });
                if f > 5 {
                    ids.push(out.tracks.iter().map(|t| t.id).collect::<Vec<_>>());
                }
            }
            assert_eq!(ids.first().unwrap(), &vec![1, 2], "{v:?}");
            assert_eq!(ids.last().unwrap(), &vec![1, 2], "{v:?}");
        }
    }

    #[test]
    fn a_stage_prepared_ahead_gives_the_same_tracks() {
        use crate::sim::{generate, render, Scene};
        // Rendered frames with every fourth list missing: weak tracks then follow their
        // swarms' appearance-backed best, so the tracks depend on the prepared stage.
        let seq = generate(Scene::Barn, 24, 5);
        let mut buf = Vec::new();
        let (mut a, mut b) = (Tracker::new(Params::default(), 3).unwrap(), Tracker::new(Params::default(), 3).unwrap());
        let mut weak = 0;
        for (k, sf) in seq.frames.iter().enumerate() {
            render(&seq, k, &mut buf);
            let img = ImageView::new(&buf, seq.width, seq.height, seq.width * 3, crate::PixelFormat::Rgb8).unwrap();
            let f = k as u64 + 1;
            let dets: &[Detection] = if f % 4 == 0 { &[] } else { &sf.detections };
            let input = FrameInput { frame: f, detections: dets, image: Some(img), image_size: None };
            // Some stages are prepared for the wrong frame or without the image: they are redone.
            let pr = match f % 3 {
                0 => b.prepare(f + 1, Some(img), &Sequential),
                1 => b.prepare(f, None, &Sequential),
                _ => b.prepare(f, Some(img), &Sequential),
            };
            let (x, y) = (a.step(&input).tracks, b.step_prepared(&input, Some(pr), &Sequential).tracks);
            weak += x.iter().filter(|t| t.state == TrackState::Weak).count();
            assert_eq!(x, y, "frame {f}");
        }
        assert!(weak > 0);
        // A stage prepared before a step is stale after it.
        let stale = b.prepare(25, None, &Sequential);
        let input = FrameInput { frame: 25, detections: &[], image: None, image_size: None };
        a.step(&input);
        b.step(&input);
        assert_eq!(a.step(&input).tracks, b.step_prepared(&input, Some(stale), &Sequential).tracks);
    }

    #[test]
    fn invalid_detections_are_counted() {
        let mut tr = Tracker::new(Params::default(), 1).unwrap();
        let bad = [
            Detection { bbox: Bbox::from_tlwh(f64::NAN, 0.0, 1.0, 1.0), score: 0.9, class_id: 1 },
            Detection { bbox: Bbox::from_tlwh(0.0, 0.0, -1.0, 1.0), score: 0.9, class_id: 1 },
            Detection { bbox: Bbox::from_tlwh(0.0, 0.0, 1.0, 1.0), score: 1.5, class_id: 1 },
            det(0.0, 0.0),
        ];
        let out = tr.step(&FrameInput { frame: 1, detections: &bad, image: None, image_size: None });
        assert_eq!(out.rejected, 3);
        assert_eq!(tr.tracks().len(), 1);
    }

    #[test]
    fn weak_tracks_are_reported_only_within_the_innovation_gate() {
        let lists = |f: u64| if f <= 10 { vec![det(10.0 + 2.0 * f as f64, 50.0)] } else { vec![] };
        for (gate, reported) in [(1.0, true), (0.0, false)] {
            let mut p = Params::for_variant(Variant::Simple);
            p.output.innovation = gate;
            let mut tr = Tracker::new(p, 1).unwrap();
            let mut out = StepOutput::default();
            for f in 1..=11u64 {
                out = tr.step(&FrameInput { frame: f, detections: &lists(f), image: None, image_size: None });
            }
            assert!(tr.tracks()[0].innovation > 0.0);
            assert_eq!(tr.tracks()[0].state, TrackState::Weak);
            assert_eq!(!out.tracks.is_empty(), reported, "gate {gate}");
        }
    }

    #[test]
    fn a_weak_track_more_than_half_out_of_the_image_is_not_reported() {
        // Walks right at 4 px a frame, seen for 10 frames, then hidden: its box crosses the
        // border of a 170 px wide image at frame 13 and is more than half out from frame 16.
        let lists = |f: u64| if f <= 10 { vec![det(100.0 + 4.0 * f as f64, 30.0)] } else { vec![] };
        let mut p = Params::for_variant(Variant::Simple);
        (p.output.innovation, p.output.weak_frames) = (1.0, 30);
        let size = (170.0, 100.0);
        let (mut tr, mut blind) = (Tracker::new(p.clone(), 1).unwrap(), Tracker::new(p, 1).unwrap());
        let mut seen = [false; 2];
        for f in 1..=20u64 {
            let out = tr.step(&FrameInput { frame: f, detections: &lists(f), image: None, image_size: Some(size) });
            let all = blind.step(&FrameInput { frame: f, detections: &lists(f), image: None, image_size: None });
            let t = &tr.tracks()[0];
            if f > 10 && t.state == TrackState::Weak {
                let inside = in_view(&t.x, size);
                assert_eq!(!out.tracks.is_empty(), inside, "frame {f}");
                assert!(!all.tracks.is_empty(), "without the image's size every weak track is reported");
                seen[inside as usize] = true;
            }
        }
        assert_eq!(seen, [true, true]);
    }

    #[test]
    fn a_box_the_border_cuts_is_reported_at_the_targets_size() {
        // 20 px wide, walking right at 4 px a frame into the border of a 170 px wide image;
        // the detector's box ends at the border, as a real one's does.
        let cut = |f: u64| {
            let x = 100.0 + 4.0 * f as f64;
            Detection { bbox: Bbox::from_tlwh(x, 30.0, (170.0 - x).min(20.0), 40.0), score: 0.9, class_id: 1 }
        };
        let mut tr = Tracker::new(Params::for_variant(Variant::Simple), 1).unwrap();
        for f in 1..=16u64 {
            let d = [cut(f)];
            let out = tr.step(&FrameInput { frame: f, detections: &d, image: None, image_size: Some((170.0, 100.0)) });
            if f > 2 {
                let b = out.tracks[0].bbox;
                assert!((b.w - 20.0).abs() < 1.0, "frame {f}: width {} for a detection {} wide", b.w, d[0].bbox.w);
                let right = d[0].bbox.u + d[0].bbox.w / 2.0;
                assert!(f < 14 || b.u + b.w / 2.0 > right + 5.0, "frame {f}: the box reaches past the border");
            }
        }
    }
}
