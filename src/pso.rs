//! Particle swarm optimisation of a target's particles (Alg. 1) and post-PSO resampling.

use crate::appearance::{cosine_from, dot_and_norm, dots_and_norm, hog_patch, patch_step, HogLayout, ImageView, Patch};
use crate::fitness::{self, Neighbour};
use crate::geometry::{Bbox, State};
use crate::motion::axis_scale;
use crate::params::Params;
use crate::rng::Stream;

/// A target's particles: held inline up to the defaults' counts (6, and Simple's 8), so a
/// frame's sampling allocates nothing per target (MOT17-04, Simple: 4 % fewer instructions
/// a step than with a `Vec` each, callgrind).
pub type Particles = smallvec::SmallVec<[State; 8]>;

/// What a target's swarm is compared against.
pub struct SwarmContext<'a> {
    /// History reference: the previous optimal state carried forward by the motion model's mean,
    /// so that history fitness does not pull a moving target back to where it was.
    pub reference: State,
    /// The previous optimal state itself (for the velocity that the social term compares).
    pub previous: State,
    /// HoG template of the target from its last match, if a frame was seen then; `None` also
    /// where the tracker leaves appearance out (a lone target matched last frame).
    pub template: Option<&'a [f32]>,
    /// The current frame, if any.
    pub image: Option<&'a ImageView<'a>>,
    /// Neighbours for the social term (empty for Strengthen).
    pub neighbours: &'a [Neighbour],
    /// Adaptive neighbour range (the target's diagonal).
    pub eps_nei: f64,
    /// V_s^max of eq. 29.
    pub vs_max: f64,
    /// HoG layout.
    pub layout: HogLayout,
}

/// The outcome of one target's PSO.
#[derive(Debug, Clone)]
pub struct SwarmResult {
    /// The global best state.
    pub gbest: State,
    /// f_{g,PSO}^h of eqs. 24 and 25: the highest history fitness any particle reached. The
    /// global best maximises the whole fitness, which the exploration term and Super's social
    /// term draw off the target; judged by its own history fitness, a weak track the frame
    /// shows was recovered less often (unseen sims with frames, Strengthen +0.16, Super +0.25
    /// HOTA with this one; bench/README.md).
    pub best_fh: f64,
    /// True when the history fitness used appearance (a frame and a template were present).
    pub with_appearance: bool,
    /// The global best's fitness and its terms, for a trace.
    pub gbest_terms: FitnessTerms,
}

/// A particle's fitness and its terms: f = sigma_h f^h + sigma_p f^p + sigma_i f^i (eqs. 15,
/// 16), with the appearance similarity f_s to the template inside f^h (eq. 28).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FitnessTerms {
    /// f, the swarm's objective.
    pub total: f64,
    /// History fitness f^h (against the target's predicted previous optimum).
    pub history: f64,
    /// Exploration fitness f^p (against the particle's previous position).
    pub exploration: f64,
    /// Social fitness f^i (eq. 29; 0 unless Super).
    pub social: f64,
    /// Appearance similarity f_s of the particle's box to the template (0 without a frame).
    pub appearance: f64,
}

/// One particle of a swarm.
#[derive(Default)]
struct Particle {
    x: State,
    vel: State,
    /// Position before the last move (the exploration term compares against it).
    prev_x: State,
    /// Box diagonal at `prev_x`.
    prev_diag: f64,
    /// Squared norm of the HoG vector at `prev_x` (kept from its cosine with the template).
    prev_norm: f64,
    pbest: State,
    pbest_f: f64,
    pbest_terms: FitnessTerms,
}

/// Runs Alg. 1 on `particles` and resamples them in place: the refined particles (personal
/// bests after resampling) are what enter the cost matrix.
/// Deterministic given `rng`.
pub fn optimise(particles: &mut [State], ctx: &SwarmContext<'_>, p: &Params, rng: &mut Stream) -> SwarmResult {
    SWARM.with_borrow_mut(|sw| run(particles, sw, ctx, p, rng))
}

thread_local! {
    /// The swarm's state, one buffer a thread reused for every target (no allocation per
    /// swarm; a buffer's contents never outlive one call, so results do not depend on it).
    static SWARM: std::cell::RefCell<Vec<Particle>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn run(
    particles: &mut [State],
    sw: &mut Vec<Particle>,
    ctx: &SwarmContext<'_>,
    p: &Params,
    rng: &mut Stream,
) -> SwarmResult {
    let (sh, sp, si) = p.fitness_weights();
    let appearance = match (ctx.image, ctx.template) {
        (Some(img), Some(t)) => Some((img, t)),
        _ => None,
    };
    let lambda_s = if appearance.is_some() { p.fitness.lambda_s } else { 0.0 };
    let ref_box = Bbox::from_state(&ctx.reference);
    let n = particles.len();
    // Field by field into the kept buffer: a whole `Particle` built and copied in took a
    // memcpy call each (3 % of Super's step on MOT17-04, perf).
    sw.resize_with(n, Particle::default);
    for (q, s) in sw.iter_mut().zip(particles.iter()) {
        q.x = *s;
        q.vel = State::zeros();
        q.prev_x = *s;
        q.prev_diag = 0.0;
        q.prev_norm = 0.0;
        q.pbest = *s;
        q.pbest_f = f64::NEG_INFINITY;
        q.pbest_terms = FitnessTerms::default();
    }
    // HoG buffers only when appearance is used.
    let mut feats: Vec<[Vec<f32>; 2]> =
        if appearance.is_some() { (0..n).map(|_| [Vec::new(), Vec::new()]).collect() } else { Vec::new() };
    // The template's squared norm, over the part a HoG vector of this layout pairs with.
    let t_norm = appearance.map_or(0.0, |(_, t)| {
        let t = &t[..t.len().min(ctx.layout.len())];
        dot_and_norm(t, t).1
    });
    let mut g = 0usize;
    let step_max = axis_scale(&ref_box) * p.pso.step_max;
    let ref_diag = ref_box.diagonal();
    // One luma patch covers every box the swarm can reach: the initial particles, grown by
    // the largest total PSO travel and the gradient reach.
    let mut patch = appearance.map(|(img, _)| {
        let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for s in particles.iter() {
            let b = Bbox::from_state(s);
            let grow_w = b.w * (0.55 + p.pso.step_max * p.pso.iterations as f64);
            let grow_h = b.h * (0.55 + p.pso.step_max * p.pso.iterations as f64);
            lo_x = lo_x.min(b.u - grow_w);
            hi_x = hi_x.max(b.u + grow_w);
            lo_y = lo_y.min(b.v - grow_h);
            hi_y = hi_y.max(b.v + grow_h);
        }
        let region = Bbox { u: (lo_x + hi_x) / 2.0, v: (lo_y + hi_y) / 2.0, w: hi_x - lo_x, h: hi_y - lo_y };
        Patch::new(img, &region, patch_step(&ref_box, &ctx.layout))
    });

    // Fitness of particle `q` at its current position. The particle's own box diagonal is
    // computed once and kept for the next iteration's exploration term (same values as
    // `fitness::motion`, fewer square roots).
    let mut evaluate = |q: &mut Particle, feat: Option<&mut [Vec<f32>; 2]>, first: bool| -> FitnessTerms {
        let b = Bbox::from_state(&q.x);
        let pb = Bbox::from_state(&q.prev_x);
        let diag = b.diagonal();
        let prev_diag = if first { diag } else { q.prev_diag };
        q.prev_diag = diag;
        let (fs_h, fs_p) = match (appearance, patch.as_mut(), feat) {
            (Some((_, t)), Some(patch), Some([feat, prev_feat])) => {
                // The template's and the previous vector's squared norms are kept, so each
                // cosine costs one product sum (the same values as `cosine`).
                hog_patch(patch, &b, &ctx.layout, feat);
                if first {
                    let (dot, na) = dot_and_norm(feat, t);
                    q.prev_norm = na;
                    (cosine_from(dot, na, t_norm), 1.0)
                } else {
                    let (dot_t, dot_p, na) = dots_and_norm(feat, t, prev_feat);
                    let fs_p = cosine_from(dot_p, na, q.prev_norm);
                    q.prev_norm = na;
                    (cosine_from(dot_t, na, t_norm), fs_p)
                }
            }
            _ => (0.0, 0.0),
        };
        let fh = fitness::combined(lambda_s, fs_h, fitness::motion_from(b.state_distance(&ref_box), diag + ref_diag));
        // A particle that has not moved is at distance 0 from where it was: motion fitness 1.
        let fm_p = if first { 1.0 } else { fitness::motion_from(b.state_distance(&pb), diag + prev_diag) };
        let fp = fitness::combined(lambda_s, fs_p, fm_p);
        let fi = if si > 0.0 {
            let v = q.x - ctx.previous;
            fitness::social(&q.x, &v, ctx.neighbours, ctx.eps_nei, ctx.vs_max, p.fitness.xi_p)
        } else {
            0.0
        };
        FitnessTerms { total: sh * fh + sp * fp + si * fi, history: fh, exploration: fp, social: fi, appearance: fs_h }
    };

    let mut best_fh = f64::NEG_INFINITY;
    for it in 0..=p.pso.iterations {
        for s in 0..n {
            let e = evaluate(&mut sw[s], feats.get_mut(s), it == 0);
            if e.history > best_fh {
                best_fh = e.history;
            }
            let q = &mut sw[s];
            if e.total > q.pbest_f {
                q.pbest_f = e.total;
                q.pbest_terms = e;
                q.pbest = q.x;
            }
            if sw[s].pbest_f > sw[g].pbest_f {
                g = s;
            }
        }
        if it == p.pso.iterations {
            break;
        }
        let best = sw[g].pbest;
        for (s, q) in sw.iter_mut().enumerate() {
            q.prev_x = q.x;
            if let Some([feat, prev_feat]) = feats.get_mut(s) {
                std::mem::swap(prev_feat, feat);
            }
            for j in 0..4 {
                let (rp, rg) = rng.uniform_pair();
                q.vel[j] = p.pso.eta * q.vel[j]
                    + rp * p.pso.phi_p * (q.pbest[j] - q.x[j])
                    + rg * p.pso.phi_g * (best[j] - q.x[j]);
                q.x[j] += q.vel[j].clamp(-step_max[j], step_max[j]);
            }
            q.x[2] = q.x[2].max(1.0);
            q.x[3] = q.x[3].max(1.0);
        }
    }

    let gbest = sw[g].pbest;
    for (s, (x, q)) in particles.iter_mut().zip(sw.iter()).enumerate() {
        *x = if q.pbest_f >= p.pso.sigma_0 || s == g { q.pbest } else { gbest };
    }
    let gbest_terms = sw[g].pbest_terms;
    SwarmResult { gbest, best_fh, with_appearance: appearance.is_some(), gbest_terms }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swarm_moves_towards_reference() {
        let p = Params::default();
        let reference = State::new(100.0, 100.0, 20.0, 40.0);
        let init: Particles = (0..6).map(|k| State::new(104.0 + k as f64, 96.0, 20.0, 40.0)).collect();
        let ctx = SwarmContext {
            reference,
            previous: reference,
            template: None,
            image: None,
            neighbours: &[],
            eps_nei: 44.0,
            vs_max: 10.0,
            layout: HogLayout { cells_x: 4, cells_y: 8, bins: 9, samples: 3 },
        };
        let mut r = Stream::keyed(0, 0, 0, 0);
        let mut particles = init.clone();
        let res = optimise(&mut particles, &ctx, &p, &mut r);
        let d0 = (init[0] - reference).norm();
        assert!((res.gbest - reference).norm() <= d0);
        assert!(res.best_fh > 0.9 && res.best_fh <= 1.0 && res.best_fh >= res.gbest_terms.history);
        // Refined in place: the global best's own particle comes back as the best.
        assert!(particles.contains(&res.gbest) && particles != init);
        assert!(!res.with_appearance);
    }
}
