//! What a step did to each track, for an observer: the tracker's state made readable, so an
//! identity switch or a lost track can be explained from its terms. Off unless a [`Trace`] is
//! passed to [`crate::Tracker::step_traced`]; then one [`TrackTrace`] per track and frame.

use crate::geometry::Bbox;
use crate::pso::FitnessTerms;
use crate::track::TrackState;

/// One track in one frame, after the step.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackTrace {
    pub frame: u64,
    /// Internal identity (never reused).
    pub uid: u64,
    /// Reported id, once the track has been reported.
    pub id: Option<u64>,
    pub state: TrackState,
    /// Whether the track was in the step's output.
    pub reported: bool,
    /// The box after the step.
    pub bbox: Bbox,
    /// The motion model's prediction for this frame (None for a track born in it).
    pub predicted: Option<Bbox>,
    /// What the swarm found (None for a track born in it, or Simple).
    pub best: Option<SwarmBest>,
    /// The detection matched (its index in the frame's detections), the pair's cost (eq. 21)
    /// and its motion cost.
    pub matched: Option<(usize, f64, f64)>,
    pub penalty: f64,
    pub age: u32,
    pub hits: u32,
    pub misses: u32,
    /// The weak update passed the recovery threshold (eqs. 24, 25).
    pub recovered: bool,
    /// The track expired in this step (eq. 26, or the dynamic penalty).
    pub expired: bool,
}

/// A track's swarm in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwarmBest {
    /// The global best's box.
    pub bbox: Bbox,
    /// The global best's fitness and its terms.
    pub terms: FitnessTerms,
    /// The highest history fitness any particle reached: f_g^h, what recovery and the
    /// penalty step are judged by (eqs. 24, 25); at least `terms.history`.
    pub history: f64,
}

/// Takes the trace of a step.
pub trait Trace {
    fn track(&mut self, t: &TrackTrace);
}

/// A trace kept in memory.
impl Trace for Vec<TrackTrace> {
    fn track(&mut self, t: &TrackTrace) {
        self.push(t.clone());
    }
}
