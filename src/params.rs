//! Every tunable of the tracker, with its default, its range and the reason for it.
//!
//! The values are grouped as the paper's (the symbols of Section II, in [`Pso`], [`Motion`],
//! [`Cost`], [`Fitness`] and [`Weak`]) and this project's additions ([`Velocity`], [`Gate`],
//! [`Birth`], [`Camera`], [`Appearance`], [`Output`]). Each value is defined once,
//! in a `group!` below, with its default and range: serde gives the names (`pso.particles`) for
//! `gentrack track --set` and the daemon's `[camera.params]`, and [`Params::validate`] checks
//! the ranges. Values the paper fixes are taken from it; values it leaves open were chosen by
//! measurement with one parameter set for all sequences, and a value of ours stays only if it
//! raises the mean HOTA over every run of the suite and passes leave-one-sequence-out
//! (`bench/scripts/loso.py`, `bench/README.md`).

use serde::{Deserialize, Serialize};
use std::fmt;

/// The three GenTrack variants (Section II.B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// Random-motion particles, weak tracks move by their own velocity (eq. 23).
    Simple,
    /// Particles refined by PSO with history and exploration fitness (eq. 15); weak tracks
    /// recover by the swarm's best (eq. 24; they move towards it by `weak.follow_best`).
    Strengthen,
    /// PSO with social fitness (eqs. 16, 29); weak tracks as Strengthen's, then adjusted by
    /// their neighbours (eqs. 25, 31).
    Super,
}

impl Variant {
    /// Lower-case name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Simple => "simple",
            Variant::Strengthen => "strengthen",
            Variant::Super => "super",
        }
    }
}

impl std::str::FromStr for Variant {
    type Err = crate::choice::UnknownChoice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "simple" => Ok(Variant::Simple),
            "strengthen" => Ok(Variant::Strengthen),
            "super" => Ok(Variant::Super),
            o => Err(crate::choice::UnknownChoice::new("variant", o, "simple, strengthen or super")),
        }
    }
}

/// A parameter that does not exist, or a value out of its range.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamError {
    /// No parameter has this name.
    Unknown {
        /// The name asked for.
        name: String,
    },
    /// The value is not of the parameter's kind or out of its range.
    Value {
        /// The parameter's name, `group.field`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

impl ParamError {
    fn value(field: &str, message: String) -> Self {
        ParamError::Value { field: field.to_string(), message }
    }

    /// The parameter's name.
    pub fn field(&self) -> &str {
        match self {
            ParamError::Unknown { name } => name,
            ParamError::Value { field, .. } => field,
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::Unknown { name } => write!(f, "unknown parameter '{name}' (see src/params.rs)"),
            ParamError::Value { field, message } => write!(f, "parameter `{field}`: {message}"),
        }
    }
}

impl std::error::Error for ParamError {}

/// The range a value must lie in.
#[derive(Debug, Clone, Copy)]
enum Range {
    /// (lo, hi), both open.
    Open(f64, f64),
    /// [0, 1].
    Unit,
    /// [lo, hi).
    HalfOpen(f64, f64),
    /// (0, 1].
    PositiveUnit,
    /// Finite, at least this.
    AtLeast(f64),
    /// A count in lo..=hi.
    Count(f64, f64),
}

impl Range {
    fn check(self, field: &str, v: f64) -> Result<(), ParamError> {
        let (ok, want) = match self {
            Range::Open(lo, hi) => (v > lo && v < hi, format!("is not in ({lo}, {hi})")),
            Range::Unit => ((0.0..=1.0).contains(&v), "is not in [0, 1]".to_string()),
            Range::PositiveUnit => (v > 0.0 && v <= 1.0, "is not in (0, 1]".to_string()),
            Range::HalfOpen(lo, hi) => ((lo..hi).contains(&v), format!("is not in [{lo}, {hi})")),
            Range::AtLeast(lo) => (v.is_finite() && v >= lo, format!("must be a finite value >= {lo}")),
            Range::Count(lo, hi) => ((lo..=hi).contains(&v), format!("is not in {lo}..={hi}")),
        };
        if ok {
            Ok(())
        } else {
            Err(ParamError::value(field, format!("{v} {want}")))
        }
    }
}

/// One group of parameters: the struct (serde, every field defaulted), its `Default` and the
/// range check of every field, from one list.
macro_rules! group {
    ($(#[$doc:meta])* $name:ident $key:literal {
        $( $(#[$fdoc:meta])* $field:ident : $ty:ty = $default:expr, $range:expr; )*
    }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $name {
            $( $(#[$fdoc])* pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $name {
            #[allow(clippy::unnecessary_cast)]
            fn validate(&self) -> Result<(), ParamError> {
                $( $range.check(concat!($key, ".", stringify!($field)), self.$field as f64)?; )*
                Ok(())
            }
        }
    };
}

group! {
    /// The particle swarm of Alg. 1 (the paper's).
    Pso "pso" {
        /// Particles per target S. Paper: 8 for Simple, 6 for Strengthen and Super (Section IV).
        particles: usize = 6, Range::Count(1.0, 1024.0);
        /// Iterations per frame (the termination condition of Alg. 1). 3 is where the fitness
        /// of the global best stops improving on the sim scenes. 2 costs Super 15 % fewer
        /// instructions (MOT17-04) and passes `loso.py` (mean 52.55 -> 52.65, seeds 0-3), but
        /// over tracker seeds 0-15 the suite's mean falls 0.06 and never-used sims with frames
        /// (143-148) 0.06 for Super and 0.13 for Strengthen: small, always a loss, so 3 stays.
        iterations: usize = 3, Range::Count(0.0, 100.0);
        /// Inertia eta in (0, 1): 0.3 52.68, 0.7 52.64 mean HOTA against 52.72 (`loso.py
        /// --moving --sims`, seeds 0-7; the figures beside the values below are the same
        /// measurement, none passing leave-one-sequence-out with a gain above 0.01).
        eta: f64 = 0.5, Range::Open(0.0, 1.0);
        /// Cognitive weight phi_p in (1, 3).
        phi_p: f64 = 1.5, Range::Open(1.0, 3.0);
        /// Social weight phi_g in (1, 3).
        phi_g: f64 = 1.5, Range::Open(1.0, 3.0);
        /// Per-dimension step clamp V_PSO^max, as a fraction of the box size (0.05 52.68, 0.2
        /// 52.72).
        step_max: f64 = 0.1, Range::AtLeast(0.0);
        /// sigma_0: a particle whose fitness is below this is replaced by the global best
        /// after the swarm (the post-PSO resampling of Alg. 1; the paper's other option,
        /// discarding it, and starting from the previous particles instead of the previous
        /// optimum, are not offered: the paper recommends these). 0.3 and 0.7 track exactly
        /// as 0.5 on every run without frames, and with frames (sims 150) 0.3 too, 0.7 -0.02:
        /// a particle's fitness seldom falls that low.
        sigma_0: f64 = 0.5, Range::Unit;
    }
}

group! {
    /// The random motion model, eq. 27 (the paper's). Its epsilon_X, epsilon_V and lambda_X
    /// multiply the perturbation bounds and only their products with them matter, so the
    /// bounds `ux_max` and `uv_max` carry them (epsilon_X = epsilon_V = lambda_X = 1).
    Motion "motion" {
        /// lambda_V: velocity contribution; 1 is a constant-velocity prediction.
        lambda_v: f64 = 1.0, Range::AtLeast(0.0);
        /// U_X^max per axis as a fraction of the box size (the paper bounds noise by the box;
        /// 0.03 52.69, the sim barn -0.6; 0.08 52.57).
        ux_max: f64 = 0.05, Range::AtLeast(0.0);
        /// U_V^max per axis as a fraction of the box size (0.01 52.65, 0.04 52.63).
        uv_max: f64 = 0.02, Range::AtLeast(0.0);
        /// V^max per axis as a fraction of the box size per frame: the velocity clamp (0.15
        /// and 0.4 52.72), on a target's own motion about a camera's pan (see the tracker's
        /// `common_velocity`).
        v_max: f64 = 0.25, Range::AtLeast(0.0);
    }
}

group! {
    /// The association cost of eq. 21 (the paper's); the three weights sum to 1. The paper
    /// leaves them open; every pair under the gate is matched, so they only settle contested
    /// detections. `loso.py --moving --sims`, seeds 0-7, mean HOTA (lambda_p / lambda_d /
    /// lambda_h): 0.6/0.2/0.2 52.72, 0.7/0.15/0.15 52.67, 0.8/0.1/0.1 52.74, 0.9/0.05/0.05
    /// 52.81, which gains the sim barn 2.7 and MOT17-04 0.5 but held out lowers MOT17-02,
    /// -05, -09 and TUD-Campus (-0.1 to -1.7): 0.6/0.2/0.2 stays.
    Cost "cost" {
        /// lambda_p: weight of the particle motion cost.
        lambda_p: f64 = 0.6, Range::PositiveUnit;
        /// lambda_d: weight of the detection confidence.
        lambda_d: f64 = 0.2, Range::Unit;
        /// lambda_h: weight of the track penalty.
        lambda_h: f64 = 0.2, Range::Unit;
    }
}

group! {
    /// The fitness of the swarm, eqs. 15, 16, 28 and 29 (the paper's).
    Fitness "fitness" {
        /// lambda_s: weight of appearance in eq. 28 when a frame is given (the paper leaves it
        /// open). Without a frame the motion term takes all the weight (lambda_m = 1). Fresh
        /// sims with frames, tracker seeds 0-3, Strengthen / Super mean HOTA against 0.5: 0.1
        /// +0.18 / +0.02, 0.25 +0.32 / -0.04, 0.4 +0.39 / +0.22, 0.75 -0.34 / -0.43 (sims
        /// 150-153); 0.4 on 34 more (143-147, `--hard` 160-163, `--groups` 165-168, `--camera
        /// pan` 170-173) +0.15 / +0.06, inside the seed spread, so 0.5 stays.
        lambda_s: f64 = 0.5, Range::Unit;
        /// sigma_h: weight of history fitness; sigma_h + sigma_p + sigma_i = 1.
        sigma_h: f64 = 0.6, Range::Unit;
        /// sigma_p: weight of exploration fitness.
        sigma_p: f64 = 0.2, Range::Unit;
        /// sigma_i: weight of social fitness (Super only; Strengthen renormalises the other two).
        sigma_i: f64 = 0.2, Range::Unit;
        /// xi_p: position share of social fitness (eq. 29); xi_V = 1 - xi_p. The velocity share
        /// rewards a particle for moving unlike its neighbours, which people walking together
        /// and a herd do not: the more of it, the worse Super tracks weak, noisy detections
        /// (sims and degraded MOT17, 8 seeds, mean HOTA: xi_p 0.5 71.67, 0.8 72.82, 0.9 73.11,
        /// 0.95 73.15, 1 73.25), with MOT17 level. So the velocity term is off by default; the
        /// paper preset sets 0.5.
        xi_p: f64 = 1.0, Range::Unit;
    }
}

group! {
    /// Weak tracks: recovery, penalties and ages (eqs. 23 to 26) and the neighbour adjustment
    /// of Super (eq. 31) (the paper's).
    Weak "weak" {
        /// rho_re: recovery threshold on the swarm's history fitness f_g^h (eqs. 24, 25). Cosine
        /// similarity of non-negative HoG vectors is high even between unrelated textures, so
        /// 0.8 kept weak tracks alive on background (hundreds of false positives on the sim
        /// scenes); 0.9 asks for f_s of about 0.8. 0.85 (Super with frames, tracker seeds 0-3):
        /// look-alike sims 61-64 81.86 -> 82.54 HOTA, but never-used 85-88 only +0.21 and 81-84
        /// +0.05, and the demo's barn miscounted in 2 s (0), so 0.9 stays. Since a recovered
        /// track stays reported, 0.85 gains fresh sims 0.3-0.6, but a lost cow's track kept
        /// young by it took two detections of another and miscounted the demo's barn again.
        /// Judged by the highest history fitness the swarm reached, 0.80-0.87 gain 0.1-0.3 on
        /// sims 380-387 with frames, within the seed spread: 0.9 stays.
        rho_re: f64 = 0.9, Range::Unit;
        /// How far a recovered weak track's state moves towards the swarm's global best: eq.
        /// 24's X^w = X_pred + follow_best * f_g^h (X_g - X_pred), taken only when f_g^h passes
        /// `rho_re`. 1 is the paper's rule; 0 keeps the state on the motion model's mean, and
        /// appearance then acts through the refined particles of the association and through
        /// recovery. The best is the maximum of a few dozen noisy evaluations, so following it
        /// walks a hidden target's track onto a similar neighbour: with frames, 12 rendered
        /// scenes, Super 82.08 HOTA at 1, 82.16 at 0.5, 82.64 at 0.25, 82.66 at 0. No effect
        /// without frames.
        follow_best: f64 = 0.0, Range::Unit;
        /// partial_max: a weak track expires when its age reaches this (eq. 26). 60 frames (2 s
        /// at 30 fps) carries pedestrians through MOT17 occlusions; 30 lost ids that came back,
        /// 90 added false continuations.
        max_age: u32 = 60, Range::Count(1.0, 1e6);
        /// Dynamic penalty: a track confirmed by fewer matches than this expires once it has
        /// missed this many frames in a row, whatever its age. Without it, with frames, a track
        /// born of a false detection on textured background stays alive while the swarm finds
        /// the texture again (the rendered barn: 88 ids for 12 cows instead of 22). Without
        /// frames it makes no difference measured (`prune.py`, mean -0.0; `loso.py`, seeds 0-7:
        /// 2 52.73, 5 52.59, against 52.72). 0 turns it off.
        young: u32 = 3, Range::Count(0.0, 1e6);
        /// Entrance penalty: a weak track whose box centre is within this fraction of its size
        /// from the image border, or outside the image, ages faster (`loso.py`, seeds 0-7:
        /// 0.05 52.72, 0.2 52.71, against 52.72).
        border_margin: f64 = 0.1, Range::AtLeast(0.0);
        /// Extra age per frame of the entrance penalty.
        border_age_step: u32 = 2, Range::Count(0.0, 1e6);
        /// Expanded neighbour range epsilon_nei^exp as a multiple of the adaptive range
        /// (`loso.py`, seeds 0-7: 1.5 52.73, 3 52.68, against 52.72: flat).
        nei_expand: f64 = 2.0, Range::AtLeast(1.0);
        /// sigma_s: step of the neighbour adjustment (eq. 31), applied every weak frame, so it
        /// compounds: 0.05 pulled occluded pedestrians onto their neighbours (MOT17-09 HOTA
        /// -6); 0.01 helped TUD but cost 0.3 combined MOT17 HOTA; 0.005 keeps MOT17 level.
        sigma_s: f64 = 0.005, Range::Unit;
    }
}

group! {
    /// How a matched track measures its velocity (ours; the paper takes the last
    /// displacement, then V_t = (V_t + V_{t-1}) / 2).
    Velocity "velocity" {
        /// Frames of match history over which the velocity is taken (the displacement from the
        /// oldest kept match) before the paper's smoothing. One frame is the paper's literal
        /// rule; detector jitter makes it too noisy to carry a target through a gap.
        window: usize = 10, Range::Count(1.0, 100.0);
        /// Share of the measured size velocity (dw, dh) that is kept. Partly occluded
        /// detections shrink and grow from frame to frame, so extrapolating size over a gap
        /// mostly adds error (1 in the paper preset).
        size_share: f64 = 0.0, Range::Unit;
    }
}

group! {
    /// The association gate (ours): which track-detection pairs may be matched at all.
    Gate "gate" {
        /// A pair whose motion cost (the mean C_m over particles, eq. 30) is above this stays
        /// unmatched. C_m grows roughly with the square of the offset in box widths, so 0.05
        /// admits about half a width; 0.1 and 0.2 let crowded MOT17 scenes swap ids. Suite
        /// mean over tracker seeds 0-15 at 0.03 / 0.035 / 0.04 / 0.045 / 0.05 / 0.06 / 0.07:
        /// 49.85 / 50.35 / 50.92 / 50.88 / 50.89 / 50.25 / 49.99; the MOT17 runs gain 0.2 at
        /// 0.04 but TUD-Campus loses 2.1, so held out it would be lowered: 0.05 stays.
        motion: f64 = 0.05, Range::Unit;
        /// The gate of a track unmatched for `misses` frames is `motion * (1 + growth *
        /// misses)`, capped at 1: the longer a target is unseen, the further it may be from
        /// where the motion model put it. 0 costs 0.6 mean HOTA over the suite with the
        /// moving-camera runs (`prune.py`); 0.03 and 0.08 52.59 and 52.46 mean HOTA against
        /// 52.72 (`loso.py --moving --sims`, seeds 0-7).
        growth: f64 = 0.05, Range::AtLeast(0.0);
    }
}

group! {
    /// Births (ours: the paper starts a track from every unmatched detection).
    Birth "birth" {
        /// Minimum detection confidence for an unmatched detection to start a new track. 0
        /// (the paper's rule) is level on MOT17 and TUD (whose public detections are all above
        /// 0.5) and gains on the sims without frames, but with frames it adds a track for
        /// every false detection the swarm then keeps finding: the rendered barn's herd count
        /// is off by two.
        min_conf: f64 = 0.5, Range::Unit;
    }
}

group! {
    /// Camera motion (ours; the `camera` module).
    Camera "camera" {
        /// The global image motion from the last frame is estimated when at least this many
        /// confident tracks (confirmed, matched in the last frame) agree on it, and every
        /// track, prediction and particle is moved by it before association: MOT17 runs with
        /// a shaking camera gain 15 HOTA. A turning camera (`runs.camera_path` turn) takes
        /// targets out of view, so fewer are left to agree: `loso.py --moving --sims --rates`
        /// (the turned runs included), seeds 0-7, mean HOTA 8 52.77, 6 52.99 (every held-out
        /// sequence level or better), 5 53.06, 4 53.19, 3 53.18; below 6 the real walking
        /// camera at its own rate loses (MOT17-05 x 3 detectors at 4: -0.30, SDP -1.0, against
        /// +0.15 at 6) and at 3 TUD-Campus, six to eight people in groups, -2.3.
        ///
        /// With this many confident tracks matched in this frame and the last, and at least
        /// `FOLLOW_MIN_TRACKS` (8, `tracker`), weak tracks that appearance cannot place also
        /// take on the median of how those tracks' velocities changed: a panning camera
        /// speeds up and slows down every target's image motion at once, and a hidden
        /// target's track would keep the camera's velocity from when it was last seen. A median of changes (not of velocities) stays near zero on a
        /// still camera whoever comes and goes (`loso.py` on the suite with the moving-camera
        /// and sim runs, seeds 0-3: mean HOTA 51.88 -> 52.22, panned runs +1.0, every held-out
        /// sequence level or better; with frames, applied to every weak track, it cost the
        /// rendered sims 0.8, so a track whose swarm has appearance evidence is left alone).
        /// While this many tracks' predictions keep missing in one direction (`camera::Drift`:
        /// their velocities lag a pan that speeds up), those weak tracks also move by the
        /// median miss and take the velocity change from this many on: panned runs +1.26
        /// HOTA, every suite run unchanged (`loso.py --moving --sims --rates`, seeds 0-3,
        /// 53.00 -> 53.16); so they do in a frame where all miss alike, by more than
        /// `camera::MISS_SE` standard errors of their own misses (a jump inside the deadband;
        /// the same `loso.py` on the moving runs as they are now, boxes out of view dropped:
        /// 53.64 -> 53.75).
        ///
        /// 0 turns all three off.
        min_tracks: u32 = 6, Range::Count(0.0, 1e6);
        /// 1: with a frame, the camera's shift since the last frame is also read from the
        /// pixels (the `frame_shift` module) and every track, prediction and particle moved by
        /// it before the estimate above, which then fits what is left (a zoom); needs no
        /// targets, so it follows a pan with few in view. It costs about 0.5 ms a 1080p frame
        /// (bench/README.md): a camera fixed to a post may turn it off. 0 turns it off.
        from_frames: u32 = 1, Range::Count(0.0, 1.0);
    }
}

group! {
    /// Appearance memory (ours).
    Appearance "appearance" {
        /// Share of the old HoG template kept when a match brings a new one (a running mean;
        /// 0 replaces the template at every match, as the paper does), so one box that catches
        /// an occluder does not replace what the target looks like. With the rendered sims'
        /// frames 0.7 raised HOTA by 1.7-1.8 on four scenes and by 0.0-0.2 on eight others;
        /// 0.5 and 0.8 scored about the same. No effect without frames.
        template_keep: f64 = 0.7, Range::HalfOpen(0.0, 1.0);
        /// Re-identification (Strengthen and Super with frames): an unmatched confirmed track
        /// takes an unmatched detection within its reach whose HoG is like its template by at
        /// least this much more than like any other confirmed track's. Rendered sims, Super
        /// with frames, 8 scenes, tracker seeds 0-3, mean HOTA, off / 0.05 / 0.1 / 0.15 / 0.2:
        /// look-alike scenes (`--hard`, seeds 61-64) 80.97 / 81.61 / 81.86 / 81.43 / 81.11,
        /// plain (43-46) 84.90 / 85.13 / 85.20 / 85.11 / 85.15; a least cosine instead of the margin
        /// (0.7, 0.8) cost the look-alike crowds 1.5-2.6. 1 turns it off (the paper preset).
        reid_margin: f64 = 0.1, Range::Unit;
    }
}

group! {
    /// What is reported (ours: the paper reports every live track).
    Output "output" {
        /// Matches needed before a new track is reported (`loso.py --moving --sims`, seeds 0-7,
        /// against 52.72, as below): 1 52.73 but held out TUD-Campus -2.7 and the sims -0.9 to
        /// -2.0; 3 52.54.
        min_hits: u32 = 2, Range::Count(0.0, 1e6);
        /// A weak track is reported for this many frames after its last match (longer when
        /// its innovation is low, below, or while a frame vouches for it: recovered, eq. 25,
        /// which with frames gains fresh sims about 1 HOTA, bench/README.md); 0 costs 3 mean
        /// HOTA (`prune.py`). Before the budget below:
        /// 3 52.21; 8 53.09, but held out MOT17-05 (a moving camera) -0.7, TUD-Campus -1.2
        /// and TUD-Stadtmitte -0.7. With it (seeds 0-3, `--rates` too, against 53.14): 3
        /// 53.11, the sims -1.1 to -1.9 held out; 8 53.04, MOT17-05 -1.2.
        weak_frames: u32 = 5, Range::Count(0.0, 1e6);
        /// A weak track is reported only while its innovation (the running mean of the motion
        /// cost at its matches, in [0, 1]) is at most this. A track whose detections kept
        /// jumping around its motion model (partial or merged boxes in tight groups) has an
        /// extrapolated box that is often wrong: on TUD two in three reported weak boxes were
        /// false positives, against one in sixteen on MOT17. 0.03 is the lowest gate that costs
        /// nothing measurable on sims and degraded MOT17 and still gains on TUD (Campus +1.3,
        /// Stadtmitte +0.3). 1 reports every weak track up to `weak_frames` (no budget below,
        /// the paper preset). 0.02 52.74 (held
        /// out, the sim barn -0.12), 0.05 52.68.
        ///
        /// The same value budgets how long: past `weak_frames` a weak track stays reported
        /// while its misses times its innovation are at most this. An extrapolated box strays
        /// with the frames since the match and with how far the track's matches strayed from
        /// its predictions, so a pedestrian walking steadily is carried through a long
        /// occlusion and a jittery track is not. `loso.py --moving --sims --rates`, seeds 0-7,
        /// mean HOTA 52.31 -> 53.13, every held-out sequence level or better (MOT17-02, -04,
        /// -09 with their moved copies +1.0 to +1.1, MOT17-05 +0.10, TUD level); a budget of
        /// its own (0.04) 53.24 but MOT17-05 -0.06, and the budget alone, without
        /// `weak_frames`, cost the sims 1.4-5. Seeds 0-3: 0.025 53.03, 0.035 53.18 but held
        /// out TUD-Campus -0.55 and MOT17-05 -0.11, against 53.14. Fresh sims with frames
        /// level (310-313, `--hard` 320-323: Super 83.24 / 81.94, +0.00 / +0.01).
        innovation: f64 = 0.03, Range::Unit;
        /// The least share of a detection taken into the reported box of a matched track.
        /// The reported box is the detections through an alpha filter whose gain per axis
        /// comes from the detector's jitter measured on the tracks (the `jitter` module; the
        /// state itself stays the detection, eq. 22, so no match changes). The filter predicts
        /// with the track's velocity, not its own, so a gain near 0 (a target that never
        /// changes speed) let the box drift (the rendered barn -0.7 HOTA). `loso.py`, 45 runs
        /// (suite, moving-camera, sims) x 8 seeds, mean HOTA: 1 (off) 52.21, 0.7 52.51, 0.5
        /// 52.58, 0.3 52.59, every held-out sequence level or better; the MOT17 detectors
        /// measure 0.8-0.9, the sims' 0.4-0.7. 1 reports the detection.
        min_gain: f64 = 0.3, Range::PositiveUnit;
    }
}

/// All tracker parameters. Construct with [`Params::for_variant`] (or [`Params::paper`]) and
/// change fields or [`Params::set`] them by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Which GenTrack variant runs.
    pub variant: Variant,
    /// The particle swarm (Alg. 1).
    pub pso: Pso,
    /// The random motion model (eq. 27).
    pub motion: Motion,
    /// The association cost (eq. 21).
    pub cost: Cost,
    /// The swarm's fitness (eqs. 15, 16, 28, 29).
    pub fitness: Fitness,
    /// Weak tracks (eqs. 23-26, 31).
    pub weak: Weak,
    /// Velocity measurement (ours).
    pub velocity: Velocity,
    /// The association gate (ours).
    pub gate: Gate,
    /// Births (ours).
    pub birth: Birth,
    /// Camera motion (ours).
    pub camera: Camera,
    /// Appearance memory (ours).
    pub appearance: Appearance,
    /// The output policy (ours).
    pub output: Output,
}

impl Default for Params {
    fn default() -> Self {
        Params::for_variant(Variant::Super)
    }
}

impl Params {
    /// The default parameter set of `variant`.
    pub fn for_variant(variant: Variant) -> Self {
        let particles = if variant == Variant::Simple { 8 } else { 6 };
        Params {
            variant,
            pso: Pso { particles, ..Pso::default() },
            motion: Motion::default(),
            cost: Cost::default(),
            fitness: Fitness::default(),
            weak: Weak::default(),
            velocity: Velocity::default(),
            gate: Gate::default(),
            birth: Birth::default(),
            camera: Camera::default(),
            appearance: Appearance::default(),
            output: Output::default(),
        }
    }

    /// The paper's own tracker for `variant`, with every term of Section II as written and
    /// none of this project's additions that can be turned off: weak tracks follow the
    /// swarm's best (eq. 24, `weak.follow_best` 1), social fitness with its velocity share
    /// (eq. 29, `fitness.xi_p` 0.5), the velocity from the last match alone with the size
    /// velocity kept, the template replaced at every match, every weak track reported, and
    /// no camera motion. Values the paper leaves open keep their
    /// defaults. For the side by side table in bench/README.md.
    pub fn paper(variant: Variant) -> Self {
        let mut p = Params::for_variant(variant);
        p.weak.follow_best = 1.0;
        p.fitness.xi_p = 0.5;
        p.velocity = Velocity { window: 1, size_share: 1.0 };
        p.appearance.template_keep = 0.0;
        p.appearance.reid_margin = 1.0;
        p.output.innovation = 1.0;
        p.output.min_gain = 1.0;
        p.camera.min_tracks = 0;
        p.camera.from_frames = 0;
        p
    }

    /// Checks every value's range and the sums the paper fixes. The error names the first
    /// value that is out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.pso.validate()?;
        self.motion.validate()?;
        self.cost.validate()?;
        self.fitness.validate()?;
        self.weak.validate()?;
        self.velocity.validate()?;
        self.gate.validate()?;
        self.birth.validate()?;
        self.camera.validate()?;
        self.appearance.validate()?;
        self.output.validate()?;
        let c = &self.cost;
        let sum = c.lambda_p + c.lambda_d + c.lambda_h;
        if (sum - 1.0).abs() > 1e-6 {
            return Err(ParamError::value(
                "cost.lambda_p",
                format!("lambda_p + lambda_d + lambda_h = {sum}, must be 1"),
            ));
        }
        let f = &self.fitness;
        let sum = f.sigma_h + f.sigma_p + f.sigma_i;
        if (sum - 1.0).abs() > 1e-6 {
            return Err(ParamError::value(
                "fitness.sigma_h",
                format!("sigma_h + sigma_p + sigma_i = {sum}, must be 1"),
            ));
        }
        Ok(())
    }

    /// Every name [`Params::set`] accepts (`group.field`), sorted.
    pub fn names() -> Vec<String> {
        let tree = serde_json::to_value(Params::default()).expect("parameters serialise");
        let mut out = Vec::new();
        if let serde_json::Value::Object(groups) = tree {
            for (g, fields) in groups {
                if let serde_json::Value::Object(fields) = fields {
                    out.extend(fields.keys().map(|f| format!("{g}.{f}")));
                }
            }
        }
        out
    }

    /// Sets the value `name` (`group.field`, as in [`Params::names`]) from text. Range checks
    /// are left to [`Params::validate`].
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), ParamError> {
        let unknown = || ParamError::Unknown { name: name.to_string() };
        let mut tree = serde_json::to_value(&*self).expect("parameters serialise");
        let (group, field) = name.split_once('.').ok_or_else(unknown)?;
        let slot = tree.get_mut(group).and_then(|g| g.get_mut(field)).ok_or_else(unknown)?;
        let text = value.trim();
        *slot = match slot {
            serde_json::Value::Number(n) if n.is_f64() => text
                .parse::<f64>()
                .ok()
                .and_then(serde_json::Number::from_f64)
                .map(serde_json::Value::Number)
                .ok_or_else(|| ParamError::value(name, format!("'{text}' is not a number")))?,
            serde_json::Value::Number(_) => text
                .parse::<u32>()
                .map(|v| serde_json::Value::Number(v.into()))
                .map_err(|_| ParamError::value(name, format!("'{text}' is not a whole number")))?,
            _ => return Err(unknown()),
        };
        *self = serde_json::from_value(tree).map_err(|e| ParamError::value(name, e.to_string()))?;
        Ok(())
    }

    /// (sigma_h, sigma_p, sigma_i) as used by this variant: Strengthen has no social term, so
    /// its history and exploration weights are renormalised to sum to 1.
    pub fn fitness_weights(&self) -> (f64, f64, f64) {
        let f = &self.fitness;
        match self.variant {
            Variant::Super => (f.sigma_h, f.sigma_p, f.sigma_i),
            _ => {
                let s = (f.sigma_h + f.sigma_p).max(1e-12);
                (f.sigma_h / s, f.sigma_p / s, 0.0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        for v in [Variant::Simple, Variant::Strengthen, Variant::Super] {
            Params::for_variant(v).validate().unwrap();
            Params::paper(v).validate().unwrap();
        }
    }

    #[test]
    fn out_of_range_is_named() {
        let mut p = Params::default();
        p.pso.eta = 1.5;
        assert_eq!(p.validate().unwrap_err().field(), "pso.eta");
        let mut p = Params::default();
        p.cost.lambda_d = 0.5;
        assert_eq!(p.validate().unwrap_err().field(), "cost.lambda_p");
        let mut p = Params::default();
        p.pso.phi_g = f64::NAN;
        assert_eq!(p.validate().unwrap_err().field(), "pso.phi_g");
        let mut p = Params::default();
        p.pso.particles = 0;
        assert_eq!(p.validate().unwrap_err().to_string(), "parameter `pso.particles`: 0 is not in 1..=1024");
    }

    #[test]
    fn set_by_name() {
        let mut p = Params::default();
        p.set("weak.max_age", "45").unwrap();
        p.set("pso.eta", "0.7").unwrap();
        p.set("pso.particles", "12").unwrap();
        assert_eq!((p.weak.max_age, p.pso.eta, p.pso.particles), (45, 0.7, 12));
        assert_eq!(p.set("nope", "1").unwrap_err().to_string(), "unknown parameter 'nope' (see src/params.rs)");
        assert_eq!(p.set("pso.nope", "1").unwrap_err(), ParamError::Unknown { name: "pso.nope".into() });
        assert_eq!(p.set("variant", "1").unwrap_err(), ParamError::Unknown { name: "variant".into() });
        assert_eq!(p.set("weak.max_age", "x").unwrap_err().field(), "weak.max_age");
        assert_eq!(p.set("weak.max_age", "1.5").unwrap_err().field(), "weak.max_age");
        let names = Params::names();
        assert!(names.len() <= 40, "{} parameters", names.len());
        for n in &names {
            p.set(n, "1").unwrap_or_else(|e| panic!("{n}: {e}"));
        }
    }

    #[test]
    fn serde_round_trip_and_partial_groups() {
        let p = Params::paper(Variant::Strengthen);
        let back: Params = serde_json::from_value(serde_json::to_value(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let q: Params = serde_json::from_str(r#"{"weak": {"max_age": 30}}"#).unwrap();
        assert_eq!((q.weak.max_age, q.weak.rho_re, q.variant), (30, 0.9, Variant::Super));
        assert!(serde_json::from_str::<Params>(r#"{"weak": {"max_ag": 30}}"#).is_err());
    }

    #[test]
    fn variant_parses() {
        assert_eq!("Super".parse::<Variant>().unwrap(), Variant::Super);
        assert!("fast".parse::<Variant>().is_err());
    }
}
