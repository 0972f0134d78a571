//! Strong, weak and new tracks: state updates, penalties and ages (eqs. 22 to 26, 31).

use crate::geometry::{Bbox, State};
use crate::motion::{axis_scale, clamp, predict};
use crate::params::Params;

/// How a track stands after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackState {
    /// Matched to a detection this frame (eq. 22).
    Strong,
    /// Not matched this frame; its state comes from its motion (Simple) or its swarm.
    Weak,
    /// Started this frame from an unmatched detection.
    New,
}

/// One target's tracklet: state, velocity, penalty, age and bookkeeping.
#[derive(Debug, Clone)]
pub struct Track {
    /// Internal identity: keys the random streams; never reused.
    pub uid: u64,
    /// The reported id, given when the track is first reported.
    pub id: Option<u64>,
    /// Current optimal state X.
    pub x: State,
    /// Velocity V.
    pub v: State,
    /// Penalty X^pen in [0, 1].
    pub pen: f64,
    /// Age X^age: frames of weakness, the expiry clock of eq. 26.
    pub age: u32,
    /// Number of matches so far.
    pub hits: u32,
    /// Frames since the last match.
    pub misses: u32,
    /// State after the last step.
    pub state: TrackState,
    /// Class id of the last matched detection.
    pub class_id: i32,
    /// Confidence of the last matched detection.
    pub score: f64,
    /// The last matched detection.
    pub last_det: State,
    /// Recent matches (frame step count, detection), oldest first, for the measured velocity.
    pub history: std::collections::VecDeque<(u64, State)>,
    /// Steps lived, the clock of `history`.
    pub steps: u64,
    /// HoG template from the last match with a frame.
    pub template: Option<Vec<f32>>,
    /// True when the last weak update passed the recovery threshold rho_re.
    pub recovered: bool,
    /// Running mean of the motion cost at this track's matches (see `params::Output::innovation`).
    pub innovation: f64,
    /// The box reported while matched: the detections filtered by the detector's measured
    /// jitter (the `jitter` module).
    pub shown_box: State,
    /// Width and height of its last detection the image border did not cut (0 before one):
    /// the size a cut box is reported at (`border::complete`).
    pub extent: [f64; 2],
}

/// Weight of the newest match in the running innovation mean.
pub const INNOVATION_WEIGHT: f64 = 0.25;

impl Track {
    /// A new track from an unmatched detection (eq. 22, second line).
    pub fn new(uid: u64, det: &Bbox, score: f64, class_id: i32) -> Self {
        let x = det.state();
        Track {
            uid,
            id: None,
            x,
            v: State::zeros(),
            pen: 0.0,
            age: 0,
            hits: 1,
            misses: 0,
            state: TrackState::New,
            class_id,
            score,
            last_det: x,
            history: std::collections::VecDeque::from([(0, x)]),
            steps: 0,
            template: None,
            recovered: false,
            innovation: 0.0,
            shown_box: x,
            extent: [0.0; 2],
        }
    }

    /// This track's gate on the mean motion cost of a pair (see `Params`).
    pub fn gate(&self, p: &Params) -> f64 {
        (p.gate.motion * (1.0 + p.gate.growth * self.misses as f64)).min(1.0)
    }

    /// Folds the motion cost of a match into the running innovation mean.
    pub fn observe_innovation(&mut self, motion: f64) {
        self.innovation = if self.hits <= 1 {
            motion
        } else {
            (1.0 - INNOVATION_WEIGHT) * self.innovation + INNOVATION_WEIGHT * motion
        };
    }

    /// Moves everything the track remembers in image coordinates into the next frame's image
    /// (see the `camera` module): its state, velocity, last detection and match history, so
    /// that its measured velocity stays its own motion, not the camera's.
    pub fn warp(&mut self, w: &crate::camera::Warp) {
        self.x = w.state(&self.x);
        self.v = w.velocity(&self.v);
        self.shown_box = w.state(&self.shown_box);
        self.last_det = w.state(&self.last_det);
        for h in self.history.iter_mut() {
            h.1 = w.state(&h.1);
        }
    }

    /// The current box.
    pub fn bbox(&self) -> Bbox {
        Bbox::from_state(&self.x)
    }

    /// The box reported: while matched, the filtered detections (`shown_box`); after a
    /// miss, the state.
    pub fn shown(&self) -> Bbox {
        Bbox::from_state(if self.misses == 0 { &self.shown_box } else { &self.x })
    }

    /// A match (eq. 22): the state becomes the detection; penalty and age reset. The measured
    /// velocity is the displacement per frame from the oldest match within `velocity.window`,
    /// smoothed with the previous velocity, V_t = (V_t + V_{t-1}) / 2, and clamped about
    /// `common`, the velocity a camera's pan gives every target (see [`crate::motion::sample`]).
    pub fn strong(&mut self, det: &Bbox, score: f64, class_id: i32, common: &State, p: &Params) {
        let d = det.state();
        while self.history.len() > 1 && self.steps - self.history[0].0 > p.velocity.window as u64 {
            self.history.pop_front();
        }
        let (t0, d0) = self.history[0];
        let mut measured = (d - d0) / ((self.steps - t0).max(1) as f64);
        measured[2] *= p.velocity.size_share;
        measured[3] *= p.velocity.size_share;
        let v = if self.hits <= 1 { measured } else { (measured + self.v) / 2.0 };
        self.v = common + clamp(&(v - common), &(axis_scale(det) * p.motion.v_max));
        self.history.push_back((self.steps, d));
        self.x = d;
        self.last_det = d;
        self.pen = 0.0;
        self.age = 0;
        self.hits += 1;
        self.misses = 0;
        self.state = TrackState::Strong;
        self.class_id = class_id;
        self.score = score;
        self.recovered = false;
    }

    /// Simple's weak update (eq. 23): move by the own velocity; penalty grows by
    /// rho_max / partial_max and age by one.
    pub fn weak_simple(&mut self, p: &Params) {
        self.x = predict(&self.x, &self.v, p);
        self.pen = (self.pen + 1.0 / p.weak.max_age as f64).min(1.0);
        self.age += 1;
        self.misses += 1;
        self.state = TrackState::Weak;
        self.recovered = false;
    }

    /// Strengthen's and Super's weak update (eqs. 24, 25): the state moves towards the swarm's
    /// global best, trusted by its history fitness: X^w = X_pred + k f_g^h (X_g - X_pred), where
    /// X_pred is the motion model's mean and k is `weak.follow_best` (1 in the paper, 0 by
    /// default: the state stays on the mean). Penalty and age move by sign(rho_re - f_g^h),
    /// with Delta_pen = rho_max (2 - f_g^h) / partial_max; `fh` is the highest history fitness
    /// the swarm reached (`SwarmResult::best_fh`). The state moves only when the best
    /// passes rho_re, that is when appearance vouches for the target. The best is the maximum
    /// of a few dozen noisy evaluations, and f_g^h, whose motion term is near 1 for any
    /// particle, trusted it at 0.5 or more even where the target was hidden: on the rendered
    /// sims following it cost 0.6-1.6 HOTA (bench/README.md). Without appearance evidence (no
    /// frame or no template) the fitness says nothing about the target at all, and the track
    /// ages as if unrecovered.
    pub fn weak_swarm(&mut self, gbest: &State, fh: f64, evidence: bool, p: &Params) {
        let s: i32 = if !evidence || fh < p.weak.rho_re {
            1
        } else if fh > p.weak.rho_re {
            -1
        } else {
            0
        };
        // Move towards the best (by `follow_best`) only when it vouches for the target (s < 0).
        let pred = predict(&self.x, &self.v, p);
        let trust = if s < 0 { p.weak.follow_best * fh.clamp(0.0, 1.0) } else { 0.0 };
        self.x = pred + (gbest - pred) * trust;
        self.x[2] = self.x[2].max(1.0);
        self.x[3] = self.x[3].max(1.0);
        let delta = (2.0 - fh) / p.weak.max_age as f64;
        self.pen = (self.pen + s as f64 * delta).clamp(0.0, 1.0);
        self.age = (self.age as i64 + s as i64).max(0) as u32;
        self.misses += 1;
        self.state = TrackState::Weak;
        self.recovered = s < 0;
    }

    /// Folds the HoG vector of a matched detection into the template: a running mean that
    /// keeps `keep` of the old template, renormalised. A box that catches an occluder or
    /// jitters off the target then shifts the template only part of the way (see
    /// `appearance.template_keep`).
    pub fn learn_template(&mut self, feat: &[f32], keep: f64) {
        match self.template.as_mut() {
            Some(t) if keep > 0.0 && t.len() == feat.len() => {
                let keep = keep as f32;
                for (x, &y) in t.iter_mut().zip(feat) {
                    *x = keep * *x + (1.0 - keep) * y;
                }
                let norm = t.iter().map(|v| v * v).sum::<f32>().sqrt();
                if norm > 0.0 {
                    t.iter_mut().for_each(|v| *v /= norm);
                }
            }
            _ => self.template = Some(feat.to_vec()),
        }
    }

    /// Super's neighbour adjustment (eq. 31): the centre moves by sigma_s times the projection
    /// of the offset to the neighbours' mean onto the direction of motion, and the size moves
    /// by sigma_s towards the neighbours' mean size.
    pub fn adjust_by_neighbours(&mut self, neighbours: &[State], sigma_s: f64) {
        if neighbours.is_empty() {
            return;
        }
        let mean = neighbours.iter().fold(State::zeros(), |a, b| a + b) / neighbours.len() as f64;
        let speed = (self.v[0] * self.v[0] + self.v[1] * self.v[1]).sqrt();
        if speed > 0.0 {
            let (hx, hy) = (self.v[0] / speed, self.v[1] / speed);
            let proj = (mean[0] - self.x[0]) * hx + (mean[1] - self.x[1]) * hy;
            self.x[0] += sigma_s * proj * hx;
            self.x[1] += sigma_s * proj * hy;
        }
        self.x[2] += sigma_s * (mean[2] - self.x[2]);
        self.x[3] += sigma_s * (mean[3] - self.x[3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penalties_stay_in_unit_range() {
        let p = Params::default();
        let mut t = Track::new(1, &Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0), 0.9, 1);
        for _ in 0..100 {
            t.weak_simple(&p);
            assert!((0.0..=1.0).contains(&t.pen));
        }
        let g = t.x;
        for k in 0..100 {
            t.weak_swarm(&g, if k % 2 == 0 { 0.95 } else { 0.1 }, true, &p);
            assert!((0.0..=1.0).contains(&t.pen));
        }
        t.strong(&Bbox::from_tlwh(1.0, 0.0, 10.0, 20.0), 0.9, 1, &State::zeros(), &p);
        assert_eq!((t.pen, t.age, t.misses), (0.0, 0, 0));
    }

    #[test]
    fn the_state_follows_the_swarm_only_when_appearance_vouches() {
        let mut p = Params::default();
        p.weak.follow_best = 1.0;
        let start = Track::new(1, &Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0), 0.9, 1);
        let g = start.x + State::new(3.0, 0.0, 0.0, 0.0);
        let mut doubtful = start.clone();
        doubtful.weak_swarm(&g, p.weak.rho_re - 0.05, true, &p);
        assert_eq!(doubtful.x, start.x, "below rho_re the state stays on the prediction");
        let mut vouched = start.clone();
        vouched.weak_swarm(&g, 0.95, true, &p);
        assert!((vouched.x[0] - (start.x[0] + 3.0 * 0.95)).abs() < 1e-12, "{:?}", vouched.x);
        let mut blind = start.clone();
        blind.weak_swarm(&g, 0.95, false, &p);
        assert_eq!(blind.x, start.x, "without evidence the best is noise");
        let mut kept = start.clone();
        kept.weak_swarm(&g, 0.95, true, &Params::default());
        assert_eq!(kept.x, start.x, "by default the state stays on the prediction");
        assert!(kept.recovered && kept.age == 0, "but recovery still keeps the track young");
    }

    #[test]
    fn the_template_is_a_running_mean_of_matches() {
        let mut t = Track::new(1, &Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0), 0.9, 1);
        t.learn_template(&[1.0, 0.0], 0.7);
        assert_eq!(t.template.as_deref(), Some(&[1.0f32, 0.0][..]), "the first match sets it");
        t.learn_template(&[0.0, 1.0], 0.7);
        let m = t.template.clone().unwrap();
        let n = (0.7f32 * 0.7 + 0.3 * 0.3).sqrt();
        assert!((m[0] - 0.7 / n).abs() < 1e-6 && (m[1] - 0.3 / n).abs() < 1e-6, "{m:?}");
        t.learn_template(&[0.0, 1.0], 0.0);
        assert_eq!(t.template.as_deref(), Some(&[0.0f32, 1.0][..]), "keep 0 replaces");
    }

    #[test]
    fn recovery_lowers_age() {
        let p = Params::default();
        let mut t = Track::new(1, &Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0), 0.9, 1);
        let g = t.x;
        t.weak_swarm(&g, 0.1, true, &p);
        t.weak_swarm(&g, 0.1, true, &p);
        assert_eq!(t.age, 2);
        t.weak_swarm(&g, 0.99, true, &p);
        assert_eq!(t.age, 1);
        assert!(t.recovered);
        t.weak_swarm(&g, 0.99, false, &p);
        assert_eq!(t.age, 2);
    }
}
