//! GenTrack: a hybrid multi-object tracker. Per-target particles from a random motion model are
//! refined by particle swarm optimisation; a target-oriented cost matrix is solved by the
//! Hungarian method; strong, weak and new tracks carry penalties and ages.
//!
//! The crate is pure: no IO, clocks, logging or global state. Randomness comes from streams
//! keyed by (seed, frame, track), so results do not depend on thread count.
//!
//! ```
//! use gentrack::{Bbox, Detection, FrameInput, Params, Tracker, Variant};
//! let mut tracker = Tracker::new(Params::for_variant(Variant::Super), 7).unwrap();
//! for frame in 1..=5u64 {
//!     let dets = [Detection { bbox: Bbox::from_tlwh(10.0 + frame as f64, 20.0, 30.0, 60.0), score: 0.9, class_id: 1 }];
//!     let out = tracker.step(&FrameInput { frame, detections: &dets, image: None, image_size: None });
//!     if frame >= 2 {
//!         assert_eq!(out.tracks[0].id, 1);
//!     }
//! }
//! ```

// Index loops over parallel arrays (per-threshold counters, matrix rows) read better than zips.
#![allow(clippy::needless_range_loop)]

pub mod appearance;
pub mod association;
pub mod border;
pub mod camera;
pub mod choice;
pub mod eval;
pub mod fanout;
pub mod fitness;
pub mod frame_shift;
pub mod geometry;
pub mod jitter;
pub mod mot;
pub mod motion;
mod neighbours;
pub mod params;
pub mod pso;
pub mod rng;
pub mod sim;
pub mod trace;
pub mod track;
pub mod tracker;

pub use appearance::{ImageView, PixelFormat};
pub use choice::UnknownChoice;
pub use fanout::{Fanout, Pool, Sequential, Threads};
pub use geometry::{Bbox, State};
pub use params::{ParamError, Params, Variant};
pub use trace::{SwarmBest, Trace, TrackTrace};
pub use track::TrackState;
pub use tracker::{Detection, FrameInput, Prepared, StepOutput, TrackOutput, Tracker};
