//! Every tunable of the tracker, with its default and the reason for it.
//!
//! Values the paper fixes are taken from it; values it leaves open were chosen by measurement on
//! the synthetic scenes and MOT17/TUD public detections with one parameter set for all sequences
//! (see `bench/README.md`). [`Params::validate`] refuses out-of-range values with a message naming
//! the field.

use std::fmt;

/// The three GenTrack variants (Section II.B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Random-motion particles, weak tracks move by their own velocity (eq. 23).
    Simple,
    /// Particles refined by PSO with history and exploration fitness (eq. 15); weak tracks follow
    /// the global best (eq. 24).
    Strengthen,
    /// PSO with social fitness (eqs. 16, 29); weak tracks follow the global best and are adjusted
    /// by their neighbours (eqs. 25, 31).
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
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "simple" => Ok(Variant::Simple),
            "strengthen" => Ok(Variant::Strengthen),
            "super" => Ok(Variant::Super),
            o => Err(format!("unknown variant '{o}' (expected simple, strengthen or super)")),
        }
    }
}

/// Where the initial particles of a frame come from (Alg. 1, "Initialize Particle Sets").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParticleInit {
    /// From the previous optimal state of the target: the paper's recommendation (Section IV).
    FromOptimum,
    /// From the previous particles of the target.
    FromParticles,
}

/// What post-PSO resampling does with particles whose fitness is below `sigma_0` (Alg. 1 notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resample {
    /// Replace them by the global best.
    Global,
    /// Discard them (at least one particle, the global best, is always kept).
    Discard,
}

/// A parameter value out of its range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// The field's name.
    pub field: &'static str,
    /// What is wrong with it.
    pub message: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "parameter `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ParamError {}

/// All tracker parameters. Construct with [`Params::for_variant`] and change fields as needed.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Which GenTrack variant runs.
    pub variant: Variant,
    /// Particles per target S. Paper: 8 for Simple, 6 for Strengthen and Super (Section IV).
    pub particles: usize,
    /// PSO iterations per frame (the termination condition of Alg. 1). 3 is where the fitness of
    /// the global best stops improving on the sim scenes.
    pub pso_iterations: usize,
    /// PSO inertia eta in (0, 1).
    pub eta: f64,
    /// PSO cognitive weight phi_p in (1, 3).
    pub phi_p: f64,
    /// PSO social weight phi_g in (1, 3).
    pub phi_g: f64,
    /// Per-dimension PSO step clamp, as a fraction of the box size (V_PSO^max of Alg. 1).
    pub pso_step_max: f64,
    /// Particle generation source.
    pub particle_init: ParticleInit,
    /// Post-PSO resampling rule.
    pub resample: Resample,
    /// sigma_0: fitness below which a particle is resampled.
    pub sigma_0: f64,
    /// epsilon_X: state exploration of the motion model (eq. 27).
    pub eps_x: f64,
    /// epsilon_V: velocity exploration of the motion model (eq. 27).
    pub eps_v: f64,
    /// lambda_X: state contribution (eq. 27).
    pub lambda_x: f64,
    /// lambda_V: velocity contribution (eq. 27).
    pub lambda_v: f64,
    /// U_X^max per axis as a fraction of the box size (the paper bounds noise by the box size).
    pub ux_max: f64,
    /// U_V^max per axis as a fraction of the box size.
    pub uv_max: f64,
    /// V^max per axis as a fraction of the box size per frame: the velocity clamp.
    pub v_max: f64,
    /// Frames of match history over which a track's measured velocity is taken (the
    /// displacement from the oldest kept match), before the paper's smoothing
    /// V_t = (V_t + V_{t-1}) / 2. One frame is the paper's literal rule; detector jitter makes it
    /// too noisy to carry a target through a gap.
    pub velocity_window: usize,
    /// Share of the measured size velocity (dw, dh) that is kept. Partly occluded detections
    /// shrink and grow from frame to frame, so extrapolating size over a gap mostly adds error.
    pub size_velocity: f64,
    /// lambda_p: weight of the particle motion cost in eq. 21.
    pub lambda_p: f64,
    /// lambda_d: weight of the detection confidence in eq. 21.
    pub lambda_d: f64,
    /// lambda_h: weight of the track penalty in eq. 21. lambda_p + lambda_d + lambda_h = 1.
    pub lambda_h: f64,
    /// The base gate: a track-detection pair whose motion cost (the mean C_m over particles, eq. 30)
    /// is above this stays unmatched. C_m grows roughly with the square of the offset in box
    /// widths, so 0.05 admits about half a width; 0.1 and 0.2 let crowded MOT17 scenes swap ids.
    pub motion_gate: f64,
    /// How the gate widens for a track that has gone unmatched: the gate is
    /// `motion_gate * (1 + gate_growth * misses)`, capped at 1. The longer a target is unseen,
    /// the further it may be from where the motion model put it.
    pub gate_growth: f64,
    /// Adaptive gate: a track's gate is at least this multiple of its own running mean motion
    /// cost at past matches (its innovation), so a scene with jittery detections or fast motion
    /// (TUD at 640x480) gets a wider gate than a static, precise one (MOT17-04), without
    /// per-sequence tuning. 0 turns it off.
    pub gate_adapt: f64,
    /// Cost of leaving a track unmatched in the assignment, the same for every track so that
    /// no track is favoured. At 1 (every C_ij is at most 1) the assignment maximises the number
    /// of matches first; lower values let it leave a track weak rather than swap identities to
    /// make one more pair.
    pub unmatched_cost: f64,
    /// Minimum detection confidence for a detection to start a new track.
    pub new_track_conf: f64,
    /// A matched detection that holds at least this share of the predicted box of another
    /// present track left unmatched in the same frame is a box of a group: two targets seen
    /// as one (crossing people, cows side by side). The matched track moves to it but keeps
    /// its velocity (see `Track::strong`), so that when the group parts each track goes on in
    /// its own direction instead of the merged box's (found on TUD-Campus, where a track that
    /// took two crossing people's box turned round with it and went off with the other one).
    /// 0 turns the rule off. 0.7 (bench/README.md), with `present_misses` 3 and 16-seed means:
    /// TUD-Campus HOTA / IDF1 +2.85 / +6.0, TUD-Stadtmitte +0.26 / +0.37, MOT17 level (51.01),
    /// rendered scenes with frames Super +0.7 / +1.3; the weak-detection sets -0.09 (crowds
    /// +0.4 / +0.6, a barn -0.9, degraded MOT17 -1.0 to +1.1). 0.5 and 0.9 measure the same
    /// within 0.1.
    pub group_containment: f64,
    /// A confirmed track (`min_hits` matches) counts as present for `group_containment`
    /// (whether a target is there although its detection is not) until it has missed more
    /// than this many frames in a row, this one included: a target hidden for a frame or two
    /// is still where it was. 0 counts only tracks matched in the frame.
    pub present_misses: u32,
    /// A track's gate (`motion_gate`) grows by this many missed frames' worth (`gate_growth`)
    /// for each frame in a row its match was a box of a group (a detection holding
    /// `group_containment` of a hidden track's prediction, hidden for up to `group_misses`
    /// frames), but only towards detections ahead of it (`group_gate_cone`). A group box says
    /// little about where each member is, so when the group parts, the member that walks out
    /// of it is farther along than its track (whose velocity was kept or measured on the
    /// merged box) and needs a wider gate to keep its id; behind it lies the group it leaves.
    /// 0 turns it off. 3 (bench/README.md, 16-seed means, HOTA): TUD-Campus 51.05 -> 54.32
    /// (IDF1 68.95 -> 74.23; the crossing of two people at the left border is kept), MOT17
    /// and TUD-Stadtmitte within 0.01; 2 / 2.5 / 4 gave Campus 52.28 / 54.07 / 54.32. Without
    /// the direction condition MOT17-09 lost 1.2 (a track took a newcomer behind it).
    pub group_gate: f64,
    /// A detection is ahead of a track for `group_gate` when the angle between the track's
    /// velocity and the direction from its predicted centre to the detection's centre has at
    /// least this cosine (0.9: within about 25 degrees). 16-seed means with `group_gate` 3:
    /// 0 (any detection in front), 0.7, 0.8, 0.9 and 0.95 keep the TUD-Campus gain (54.32) and
    /// MOT17 (51.00-51.01); on the degraded MOT17-04 / -09 / -02 sets (seeds 0-3; 70.92 /
    /// 57.62 / 52.82 without `group_gate`) they give 70.62 / 57.25 / 51.49, 70.65 / 57.41 /
    /// 52.51, 70.65 / 57.41 / 52.49, 70.83 / 57.62 / 52.37 and 70.82 / 57.62 / 52.40: a wide
    /// cone lets a track in a crowd take the box of someone beside it.
    pub group_gate_cone: f64,
    /// How many frames in a row (this one included) a confirmed track left unmatched still
    /// counts as hidden inside a group box for `group_gate`. 10 (bench/README.md): 7 to 20
    /// give the same tracks on every sequence measured; 6 loses the TUD-Campus crossing (the
    /// hidden person had missed 7 frames when the pair parted), 30 and more cost
    /// TUD-Stadtmitte 1.2 HOTA (predictions that far out fall on other people's boxes).
    pub group_misses: u32,
    /// Camera motion (`camera` module): the global image motion from the last frame is
    /// estimated when at least this many confident tracks (confirmed, matched in the last
    /// frame) agree on it, and every track, prediction and particle is moved by it before
    /// association. Fewer targets than this cannot tell the camera's motion from their own:
    /// at 4 and 6 the six to eight people of TUD-Campus, walking in groups, cost it 2-3.5
    /// HOTA; at 8 the real runs are level and MOT17 runs with a shaking camera gain 15 HOTA
    /// (bench/README.md). 0 turns it off.
    pub camera_min_tracks: u32,
    /// Detections below this confidence are ignored altogether.
    pub min_conf: f64,
    /// lambda_s: weight of appearance in eq. 28 when a frame is given. Without a frame the motion
    /// term takes all the weight (lambda_m = 1).
    pub lambda_s: f64,
    /// sigma_h: weight of history fitness.
    pub sigma_h: f64,
    /// sigma_p: weight of exploration fitness.
    pub sigma_p: f64,
    /// sigma_i: weight of social fitness (Super only; Strengthen renormalises sigma_h + sigma_p).
    pub sigma_i: f64,
    /// xi_p: position share of social fitness (eq. 29); xi_V = 1 - xi_p. The velocity share
    /// rewards a particle for moving unlike its neighbours, which people walking together and
    /// a herd do not: the more of it, the worse Super tracks weak, noisy detections (sims and
    /// degraded MOT17, 8 seeds, mean HOTA: xi_p 0.5 71.67, 0.8 72.82, 0.9 73.11, 0.95 73.15,
    /// 1 73.25; 0 and 0.25 far lower), with MOT17 level. So the velocity term is off; a value
    /// below 1 turns it back on (bench/README.md).
    pub xi_p: f64,
    /// rho_re: recovery threshold on the global-best history fitness (eqs. 24, 25). Cosine
    /// similarity of non-negative HoG vectors is high even between unrelated textures, so 0.8
    /// kept weak tracks alive on background (hundreds of false positives on the sim scenes);
    /// 0.9 asks for f_s of about 0.8. Only above it does a weak track recover (and, with
    /// `follow_best` above 0, move towards the swarm's best; see `Track::weak_swarm`).
    pub rho_re: f64,
    /// How far a recovered weak track's state moves towards the swarm's global best: eq. 24's
    /// X^w = X_pred + follow_best * f_g^h (X_g - X_pred), taken only when f_g^h passes
    /// `rho_re`. 1 is the paper's rule; 0 keeps the state on the motion model's mean, and
    /// appearance then acts through the refined particles of the association and through
    /// recovery (age and penalty fall while it vouches). The best is the maximum of a few
    /// dozen noisy evaluations, so following it walks a hidden target's track onto a similar
    /// neighbour: with frames, over 12 rendered 300-frame scenes and 4 of 600 frames (tracker
    /// seeds 0-3), Super 82.08 / 81.74 HOTA at 1, 82.16 / 82.39 at 0.5, 82.64 / 83.23 at
    /// 0.25, 82.66 / 83.33 at 0 (Strengthen alike). No effect without frames.
    pub follow_best: f64,
    /// Maximum age (partial_max): a weak track expires when its age reaches this (eq. 26).
    /// 60 frames (2 s at 30 fps) carries pedestrians through MOT17 occlusions; 30 lost ids
    /// that came back, 90 added false continuations.
    pub max_age: u32,
    /// Dynamic penalty: a track confirmed by fewer matches than this lives at most
    /// `young_max_age` frames as a weak track.
    pub young_hits: u32,
    /// Maximum weak age of a young track (see `young_hits`).
    pub young_max_age: u32,
    /// Matches needed before a new track is reported (output policy).
    pub min_hits: u32,
    /// Entrance penalty: extra age per frame for a weak track whose box centre is within this
    /// fraction of its own size from the image border, or outside the image.
    pub border_margin: f64,
    /// Extra age added per frame by the entrance penalty.
    pub border_age_step: u32,
    /// Output policy: a weak track is reported for at most this many frames after its last match,
    /// recovered (eq. 25) or not: recovery keeps a track alive for its next match, but reporting
    /// recovered tracks beyond this added false positives with frames (bench/README.md).
    pub report_weak_frames: u32,
    /// Output policy: a weak track is reported only while its innovation (the running mean of
    /// the motion cost at its matches, in [0, 1]) is at most this. A track whose detections
    /// kept jumping around its motion model (partial or merged boxes in tight groups) has an
    /// extrapolated box that is often wrong: on TUD two in three reported weak boxes were false
    /// positives, against one in sixteen on MOT17. But jitter alone does not make a weak box
    /// wrong: on the sim scenes and on MOT17 ground truth degraded with 5 % jitter the weak
    /// boxes of jittery tracks are right, and gates of 0.0075 / 0.02 / 0.025 cost those data
    /// 11-13 / 0-1.8 / 0-0.25 HOTA. 0.03 is the lowest gate that costs nothing measurable on
    /// any of them and still gains on TUD (16 seeds: Campus +1.3, Stadtmitte +0.3). 1 reports
    /// every weak track up to `report_weak_frames` (bench/README.md).
    pub report_innovation: f64,
    /// Expanded neighbour range epsilon_nei^exp as a multiple of the adaptive range (the diagonal).
    pub nei_expand: f64,
    /// sigma_s: step of the neighbour adjustment (eq. 31), applied every weak frame, so it
    /// compounds: 0.05 pulled occluded pedestrians onto their neighbours (MOT17-09 HOTA -6);
    /// 0.01 helped TUD but cost 0.3 combined MOT17 HOTA; 0.005 keeps most of the TUD gain and
    /// MOT17 level with Strengthen.
    pub sigma_s: f64,
    /// Share of the old HoG template kept when a match brings a new one (a running mean; 0
    /// replaces the template at every match, as the paper does), so one detection box that
    /// catches an occluder or jitters off its target does not replace what the target looks
    /// like. With the rendered sims' frames 0.7 raised HOTA by 1.7-1.8 on the four scenes it
    /// was chosen on and by 0.0-0.2 on eight others (bench/README.md); 0.5 and 0.8 scored
    /// about the same. No effect without frames.
    pub template_keep: f64,
    /// HoG grid: cells across and down a box, and orientation bins.
    pub hog_cells: (usize, usize),
    /// HoG orientation bins (unsigned gradients over 180 degrees).
    pub hog_bins: usize,
    /// Gradient samples per cell side when computing HoG. 2 halves the cost of 3 and scored
    /// as well or better on the rendered sim scenes.
    pub hog_samples: usize,
}

impl Default for Params {
    fn default() -> Self {
        Params::for_variant(Variant::Super)
    }
}

impl Params {
    /// The default parameter set of `variant`.
    pub fn for_variant(variant: Variant) -> Self {
        Params {
            variant,
            particles: if variant == Variant::Simple { 8 } else { 6 },
            pso_iterations: 3,
            eta: 0.5,
            phi_p: 1.5,
            phi_g: 1.5,
            pso_step_max: 0.1,
            particle_init: ParticleInit::FromOptimum,
            resample: Resample::Global,
            sigma_0: 0.5,
            eps_x: 1.0,
            eps_v: 1.0,
            lambda_x: 1.0,
            lambda_v: 1.0,
            ux_max: 0.05,
            uv_max: 0.02,
            v_max: 0.25,
            velocity_window: 10,
            size_velocity: 0.0,
            lambda_p: 0.6,
            lambda_d: 0.2,
            lambda_h: 0.2,
            motion_gate: 0.05,
            gate_growth: 0.05,
            gate_adapt: 0.0,
            unmatched_cost: 1.0,
            new_track_conf: 0.5,
            group_containment: 0.7,
            present_misses: 3,
            group_gate: 3.0,
            group_gate_cone: 0.9,
            group_misses: 10,
            camera_min_tracks: 8,
            min_conf: 0.0,
            lambda_s: 0.5,
            sigma_h: 0.6,
            sigma_p: 0.2,
            sigma_i: 0.2,
            xi_p: 1.0,
            rho_re: 0.9,
            follow_best: 0.0,
            max_age: 60,
            young_hits: 3,
            young_max_age: 3,
            min_hits: 2,
            border_margin: 0.1,
            border_age_step: 2,
            report_weak_frames: 5,
            report_innovation: 0.03,
            nei_expand: 2.0,
            sigma_s: 0.005,
            template_keep: 0.7,
            hog_cells: (4, 8),
            hog_bins: 9,
            hog_samples: 2,
        }
    }

    /// The paper's own tracker for `variant`, with every term of Section II as written and
    /// none of this project's additions: weak tracks follow the swarm's best (eq. 24,
    /// `follow_best` 1), social fitness with its velocity share (eq. 29, `xi_p` 0.5), the match
    /// taking the whole detection (eq. 22), the velocity from the
    /// last match alone (`velocity_window` 1) with the size velocity kept, the template
    /// replaced at every match, every weak track reported, and no rules for groups or camera
    /// motion. Values the paper leaves open keep their defaults. For the side
    /// by side table in bench/README.md, which shows what each deviation buys.
    pub fn paper(variant: Variant) -> Self {
        Params {
            follow_best: 1.0,
            xi_p: 0.5,
            velocity_window: 1,
            size_velocity: 1.0,
            template_keep: 0.0,
            report_innovation: 1.0,
            group_containment: 0.0,
            group_gate: 0.0,
            camera_min_tracks: 0,
            ..Params::for_variant(variant)
        }
    }

    /// Checks every field's range. The error names the first field that is out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn err(field: &'static str, message: String) -> Result<(), ParamError> {
            Err(ParamError { field, message })
        }
        let open01 = [("eta", self.eta)];
        for (f, v) in open01 {
            if !(v > 0.0 && v < 1.0) {
                return err(f, format!("{v} is not in (0, 1)"));
            }
        }
        for (f, v) in [("phi_p", self.phi_p), ("phi_g", self.phi_g)] {
            if !(v > 1.0 && v < 3.0) {
                return err(f, format!("{v} is not in (1, 3)"));
            }
        }
        let unit = [
            ("sigma_0", self.sigma_0),
            ("lambda_p", self.lambda_p),
            ("lambda_d", self.lambda_d),
            ("lambda_h", self.lambda_h),
            ("motion_gate", self.motion_gate),
            ("new_track_conf", self.new_track_conf),
            ("group_containment", self.group_containment),
            ("min_conf", self.min_conf),
            ("lambda_s", self.lambda_s),
            ("sigma_h", self.sigma_h),
            ("sigma_p", self.sigma_p),
            ("sigma_i", self.sigma_i),
            ("xi_p", self.xi_p),
            ("rho_re", self.rho_re),
            ("follow_best", self.follow_best),
            ("sigma_s", self.sigma_s),
            ("size_velocity", self.size_velocity),
            ("group_gate_cone", self.group_gate_cone),
            ("report_innovation", self.report_innovation),
        ];
        for (f, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return err(f, format!("{v} is not in [0, 1]"));
            }
        }
        if !(0.0..1.0).contains(&self.template_keep) {
            return err("template_keep", format!("{} is not in [0, 1)", self.template_keep));
        }
        let nonneg = [
            ("pso_step_max", self.pso_step_max),
            ("eps_x", self.eps_x),
            ("eps_v", self.eps_v),
            ("lambda_x", self.lambda_x),
            ("lambda_v", self.lambda_v),
            ("ux_max", self.ux_max),
            ("uv_max", self.uv_max),
            ("v_max", self.v_max),
            ("border_margin", self.border_margin),
            ("gate_growth", self.gate_growth),
            ("gate_adapt", self.gate_adapt),
            ("group_gate", self.group_gate),
            ("unmatched_cost", self.unmatched_cost),
        ];
        for (f, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return err(f, format!("{v} must be a finite value >= 0"));
            }
        }
        if !(self.nei_expand.is_finite() && self.nei_expand >= 1.0) {
            return err("nei_expand", format!("{} must be >= 1", self.nei_expand));
        }
        let sum = self.lambda_p + self.lambda_d + self.lambda_h;
        if (sum - 1.0).abs() > 1e-6 {
            return err("lambda_p", format!("lambda_p + lambda_d + lambda_h = {sum}, must be 1"));
        }
        let sum = self.sigma_h + self.sigma_p + self.sigma_i;
        if (sum - 1.0).abs() > 1e-6 {
            return err("sigma_h", format!("sigma_h + sigma_p + sigma_i = {sum}, must be 1"));
        }
        if self.lambda_p <= 0.0 {
            return err("lambda_p", "must be > 0".into());
        }
        if self.particles == 0 || self.particles > 1024 {
            return err("particles", format!("{} is not in 1..=1024", self.particles));
        }
        if self.pso_iterations > 100 {
            return err("pso_iterations", format!("{} is not in 0..=100", self.pso_iterations));
        }
        if self.velocity_window == 0 || self.velocity_window > 100 {
            return err("velocity_window", format!("{} is not in 1..=100", self.velocity_window));
        }
        if self.max_age == 0 {
            return err("max_age", "must be >= 1".into());
        }
        if self.young_max_age == 0 || self.young_max_age > self.max_age {
            return err("young_max_age", format!("{} is not in 1..=max_age", self.young_max_age));
        }
        if self.hog_cells.0 == 0 || self.hog_cells.1 == 0 || self.hog_cells.0 * self.hog_cells.1 > 256 {
            return err("hog_cells", format!("{:?} must be positive with at most 256 cells", self.hog_cells));
        }
        if self.hog_bins < 2 || self.hog_bins > 36 {
            return err("hog_bins", format!("{} is not in 2..=36", self.hog_bins));
        }
        if self.hog_cells.0 * self.hog_samples > 256 || self.hog_cells.1 * self.hog_samples > 256 {
            return err("hog_samples", format!("{} samples per cell make a grid side above 256", self.hog_samples));
        }
        if self.hog_samples == 0 || self.hog_samples > 16 {
            return err("hog_samples", format!("{} is not in 1..=16", self.hog_samples));
        }
        Ok(())
    }

    /// Every name [`Params::set`] accepts.
    pub const NAMES: &'static [&'static str] = &[
        "particles",
        "pso_iterations",
        "eta",
        "phi_p",
        "phi_g",
        "pso_step_max",
        "sigma_0",
        "eps_x",
        "eps_v",
        "lambda_x",
        "lambda_v",
        "ux_max",
        "uv_max",
        "v_max",
        "velocity_window",
        "size_velocity",
        "lambda_p",
        "lambda_d",
        "lambda_h",
        "motion_gate",
        "gate_growth",
        "gate_adapt",
        "unmatched_cost",
        "new_track_conf",
        "group_containment",
        "present_misses",
        "group_gate",
        "group_gate_cone",
        "group_misses",
        "camera_min_tracks",
        "min_conf",
        "lambda_s",
        "sigma_h",
        "sigma_p",
        "sigma_i",
        "xi_p",
        "rho_re",
        "follow_best",
        "max_age",
        "young_hits",
        "young_max_age",
        "min_hits",
        "border_margin",
        "border_age_step",
        "report_weak_frames",
        "report_innovation",
        "nei_expand",
        "sigma_s",
        "template_keep",
        "hog_samples",
        "hog_bins",
        "resample",
        "particle_init",
    ];

    /// Sets the field `name` from text (a number, or `global`/`discard` for `resample` and
    /// `optimum`/`particles` for `particle_init`). Range checks are left to [`Params::validate`].
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), ParamError> {
        let field: &'static str = Self::NAMES
            .iter()
            .find(|n| **n == name)
            .copied()
            .ok_or_else(|| ParamError { field: "name", message: format!("unknown parameter '{name}'") })?;
        let bad = |what: &str| ParamError { field, message: format!("'{value}' is not {what}") };
        let num = || value.trim().parse::<f64>().map_err(|_| bad("a number"));
        let whole = || value.trim().parse::<u32>().map_err(|_| bad("a whole number"));
        match name {
            "particles" => self.particles = whole()? as usize,
            "pso_iterations" => self.pso_iterations = whole()? as usize,
            "eta" => self.eta = num()?,
            "phi_p" => self.phi_p = num()?,
            "phi_g" => self.phi_g = num()?,
            "pso_step_max" => self.pso_step_max = num()?,
            "sigma_0" => self.sigma_0 = num()?,
            "eps_x" => self.eps_x = num()?,
            "eps_v" => self.eps_v = num()?,
            "lambda_x" => self.lambda_x = num()?,
            "lambda_v" => self.lambda_v = num()?,
            "ux_max" => self.ux_max = num()?,
            "uv_max" => self.uv_max = num()?,
            "v_max" => self.v_max = num()?,
            "velocity_window" => self.velocity_window = whole()? as usize,
            "size_velocity" => self.size_velocity = num()?,
            "lambda_p" => self.lambda_p = num()?,
            "lambda_d" => self.lambda_d = num()?,
            "lambda_h" => self.lambda_h = num()?,
            "motion_gate" => self.motion_gate = num()?,
            "gate_growth" => self.gate_growth = num()?,
            "gate_adapt" => self.gate_adapt = num()?,
            "unmatched_cost" => self.unmatched_cost = num()?,
            "new_track_conf" => self.new_track_conf = num()?,
            "group_containment" => self.group_containment = num()?,
            "present_misses" => self.present_misses = whole()?,
            "group_gate" => self.group_gate = num()?,
            "group_gate_cone" => self.group_gate_cone = num()?,
            "group_misses" => self.group_misses = whole()?,
            "camera_min_tracks" => self.camera_min_tracks = whole()?,
            "min_conf" => self.min_conf = num()?,
            "lambda_s" => self.lambda_s = num()?,
            "sigma_h" => self.sigma_h = num()?,
            "sigma_p" => self.sigma_p = num()?,
            "sigma_i" => self.sigma_i = num()?,
            "xi_p" => self.xi_p = num()?,
            "rho_re" => self.rho_re = num()?,
            "follow_best" => self.follow_best = num()?,
            "max_age" => self.max_age = whole()?,
            "young_hits" => self.young_hits = whole()?,
            "young_max_age" => self.young_max_age = whole()?,
            "min_hits" => self.min_hits = whole()?,
            "border_margin" => self.border_margin = num()?,
            "border_age_step" => self.border_age_step = whole()?,
            "report_weak_frames" => self.report_weak_frames = whole()?,
            "report_innovation" => self.report_innovation = num()?,
            "nei_expand" => self.nei_expand = num()?,
            "sigma_s" => self.sigma_s = num()?,
            "template_keep" => self.template_keep = num()?,
            "hog_samples" => self.hog_samples = whole()? as usize,
            "hog_bins" => self.hog_bins = whole()? as usize,
            "resample" => {
                self.resample = match value {
                    "global" => Resample::Global,
                    "discard" => Resample::Discard,
                    _ => return Err(bad("global or discard")),
                }
            }
            "particle_init" => {
                self.particle_init = match value {
                    "optimum" => ParticleInit::FromOptimum,
                    "particles" => ParticleInit::FromParticles,
                    _ => return Err(bad("optimum or particles")),
                }
            }
            _ => unreachable!("name checked above"),
        }
        Ok(())
    }

    /// The HoG layout these parameters describe.
    pub fn hog_layout(&self) -> crate::appearance::HogLayout {
        crate::appearance::HogLayout {
            cells_x: self.hog_cells.0,
            cells_y: self.hog_cells.1,
            bins: self.hog_bins,
            samples: self.hog_samples,
        }
    }

    /// (sigma_h, sigma_p, sigma_i) as used by this variant: Strengthen has no social term, so its
    /// history and exploration weights are renormalised to sum to 1.
    pub fn fitness_weights(&self) -> (f64, f64, f64) {
        match self.variant {
            Variant::Super => (self.sigma_h, self.sigma_p, self.sigma_i),
            _ => {
                let s = (self.sigma_h + self.sigma_p).max(1e-12);
                (self.sigma_h / s, self.sigma_p / s, 0.0)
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
        }
    }

    #[test]
    fn out_of_range_is_named() {
        let p = Params { eta: 1.5, ..Params::default() };
        assert_eq!(p.validate().unwrap_err().field, "eta");
        let p = Params { lambda_d: 0.5, ..Params::default() };
        assert_eq!(p.validate().unwrap_err().field, "lambda_p");
        let p = Params { phi_g: f64::NAN, ..Params::default() };
        assert_eq!(p.validate().unwrap_err().field, "phi_g");
    }

    #[test]
    fn set_by_name() {
        let mut p = Params::default();
        p.set("max_age", "45").unwrap();
        p.set("eta", "0.7").unwrap();
        p.set("resample", "discard").unwrap();
        assert_eq!((p.max_age, p.eta, p.resample), (45, 0.7, Resample::Discard));
        assert_eq!(p.set("nope", "1").unwrap_err().message, "unknown parameter 'nope'");
        assert_eq!(p.set("max_age", "x").unwrap_err().field, "max_age");
        for n in Params::NAMES {
            assert!(p.set(n, "1").is_ok() || p.set(n, "global").is_ok() || p.set(n, "optimum").is_ok(), "{n}");
        }
    }

    #[test]
    fn variant_parses() {
        assert_eq!("Super".parse::<Variant>().unwrap(), Variant::Super);
        assert!("fast".parse::<Variant>().is_err());
    }
}
