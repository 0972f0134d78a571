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

/// Runs Alg. 1 on `particles` and resamples them in place: the refined particles (personal
/// bests after resampling) are what enter the cost matrix.
/// Deterministic given `rng`.
pub fn optimise(particles: &mut [State], ctx: &SwarmContext<'_>, p: &Params, rng: &mut Stream) -> SwarmResult {
    SWARM.with_borrow_mut(|blocks| run(particles, blocks, ctx, p, rng))
}

thread_local! {
    /// The swarm's blocks, one buffer a thread reuses for every target (no allocation per
    /// swarm; nothing in it outlives one call, so results do not depend on it).
    static SWARM: std::cell::RefCell<Vec<Block>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Particles to a [`Block`]: four, one AVX2 register of f64 ([`run`] is compiled for AVX2
/// too and picks that where the processor has it). The defaults' six particles fill two
/// blocks; blocks of two (one SSE2 register, three blocks) took 2 % more instructions with
/// AVX2 and blocks of eight with AVX-512 were no faster (MOT17-04, Super).
const W: usize = 4;
/// One number of each particle of a block.
type Lane = [f64; W];

/// [`W`] particles field by field (struct of arrays): each step of the fitness and of the
/// move is a loop of fixed length over a block's lanes, which the compiler turns into
/// vector instructions with no remainder or overlap checks (slices of the swarm's length
/// took more instructions than one particle at a time). Every lane sees the operations one
/// particle would, in the same order, so the values are the same as a particle at a time
/// (MOT17-04 Super: 22 % less time a step). Lanes past the swarm's last particle copy it
/// and are never read.
#[derive(Clone, Copy, Default)]
struct Block {
    /// Position (u, v, w, h).
    x: [Lane; 4],
    vel: [Lane; 4],
    /// Position before the last move (the exploration term compares against it).
    prev: [Lane; 4],
    pbest: [Lane; 4],
    /// The personal best's fitness and its terms (history, exploration, social, appearance).
    pbest_f: Lane,
    pbest_terms: [Lane; 4],
    /// Box diagonal at `prev`.
    prev_diag: Lane,
    /// Squared norm of the HoG vector at `prev` (kept from its cosine with the template).
    prev_norm: Lane,
    /// One evaluation's box diagonals, appearance similarities (to the template, to the
    /// previous position) and fitness terms.
    diag: Lane,
    fs_h: Lane,
    fs_p: Lane,
    fh: Lane,
    fp: Lane,
    fi: Lane,
    /// The social term's two running sums (even and odd neighbours).
    near: [Lane; 2],
    /// One move's random coefficients, r_p and r_g of each axis.
    draws: [Lane; 8],
}

/// The length of a state difference, summed as [`Bbox::state_distance`] sums it.
fn length(d: [f64; 4]) -> f64 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + d[3] * d[3]).sqrt()
}

/// Particle `s` of `lanes` (four, one per axis) in `blocks`.
fn state_of(blocks: &[Block], s: usize, lanes: impl Fn(&Block) -> &[Lane; 4]) -> State {
    let l = lanes(&blocks[s / W]);
    let k = s % W;
    State::new(l[0][k], l[1][k], l[2][k], l[3][k])
}

/// The swarm of [`optimise`], compiled twice on x86-64: for AVX2 (chosen at run time where the
/// processor has it) and for the baseline. The two give the same values to the bit: the
/// compiler neither fuses a multiply and an add nor reorders a sum without being told to.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn run<'a>(
    particles: &mut [State],
    blocks: &mut Vec<Block>,
    ctx: &SwarmContext<'a>,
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
    // The buffer only grows: a block's scratch lanes are written before they are read, and
    // the padding lanes' random coefficients, left from an earlier swarm, move only lanes
    // no one reads.
    if blocks.len() < n.div_ceil(W) {
        blocks.resize(n.div_ceil(W), Block::default());
    }
    let blocks = &mut blocks[..n.div_ceil(W)];
    for (k, b) in blocks.iter_mut().enumerate() {
        for i in 0..W {
            let s = particles[(k * W + i).min(n - 1)];
            for j in 0..4 {
                (b.x[j][i], b.vel[j][i], b.prev[j][i], b.pbest[j][i]) = (s[j], 0.0, s[j], s[j]);
            }
        }
        (b.pbest_f, b.prev_diag, b.prev_norm) = ([f64::NEG_INFINITY; W], [0.0; W], [0.0; W]);
        b.pbest_terms = [[0.0; W]; 4];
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
    let (r0, r1, r2, r3) = (ref_box.u, ref_box.v, ref_box.w, ref_box.h);
    // The social term's reach (eq. 29).
    let reach = (2.0 * ctx.eps_nei).max(1e-9);

    let mut best_fh = f64::NEG_INFINITY;
    for it in 0..=p.pso.iterations {
        let first = it == 0;
        // Appearance, one particle at a time: the template's and the previous vector's
        // squared norms are kept, so each cosine costs one product sum.
        if let (Some((_, t)), Some(patch)) = (appearance, patch.as_mut()) {
            for (s, [feat, prev_feat]) in feats.iter_mut().enumerate() {
                let (b, k) = (&mut blocks[s / W], s % W);
                let x = Bbox { u: b.x[0][k], v: b.x[1][k], w: b.x[2][k], h: b.x[3][k] };
                hog_patch(patch, &x, &ctx.layout, feat);
                if first {
                    let (dot, na) = dot_and_norm(feat, t);
                    b.prev_norm[k] = na;
                    (b.fs_h[k], b.fs_p[k]) = (cosine_from(dot, na, t_norm), 1.0);
                } else {
                    let (dot_t, dot_p, na) = dots_and_norm(feat, t, prev_feat);
                    b.fs_p[k] = cosine_from(dot_p, na, b.prev_norm[k]);
                    b.prev_norm[k] = na;
                    b.fs_h[k] = cosine_from(dot_t, na, t_norm);
                }
            }
        } else {
            for b in blocks.iter_mut() {
                (b.fs_h, b.fs_p) = ([0.0; W], [0.0; W]);
            }
        }
        for b in blocks.iter_mut() {
            let [x0, x1, x2, x3] = &b.x;
            for k in 0..W {
                b.diag[k] = (x2[k] * x2[k] + x3[k] * x3[k]).sqrt();
            }
            // History (eq. 15) against the reference, exploration (eq. 16) against where
            // each particle was; one that has not moved yet is at distance 0: fitness 1.
            for k in 0..W {
                let distance = length([x0[k] - r0, x1[k] - r1, x2[k] - r2, x3[k] - r3]);
                let fm = fitness::motion_from(distance, b.diag[k] + ref_diag);
                b.fh[k] = fitness::combined(lambda_s, b.fs_h[k], fm);
            }
            let [p0, p1, p2, p3] = &b.prev;
            for k in 0..W {
                let fm = if first {
                    1.0
                } else {
                    let distance = length([x0[k] - p0[k], x1[k] - p1[k], x2[k] - p2[k], x3[k] - p3[k]]);
                    fitness::motion_from(distance, b.diag[k] + b.prev_diag[k])
                };
                b.fp[k] = fitness::combined(lambda_s, b.fs_p[k], fm);
            }
            b.prev_diag = b.diag;
        }
        // Social (eq. 29, Super). Without its velocity share (the default), the mean of the
        // distances to the neighbours, each capped at the reach, summed as `fitness::social`
        // sums them (even and odd neighbours apart); neighbour by neighbour, each over every
        // block, so the loop whose length varies from target to target ends once.
        if si <= 0.0 || ctx.neighbours.is_empty() {
            let f = if si <= 0.0 { 0.0 } else { 1.0 };
            blocks.iter_mut().for_each(|b| b.fi = [f; W]);
        } else if p.fitness.xi_p >= 1.0 {
            blocks.iter_mut().for_each(|b| b.near = [[0.0; W]; 2]);
            for (m, nb) in ctx.neighbours.iter().enumerate() {
                let (n0, n1, n2, n3) = (nb.x[0], nb.x[1], nb.x[2], nb.x[3]);
                for b in blocks.iter_mut() {
                    let [x0, x1, x2, x3] = &b.x;
                    let acc = &mut b.near[m % 2];
                    for k in 0..W {
                        let (d0, d1, d2, d3) = (x0[k] - n0, x1[k] - n1, x2[k] - n2, x3[k] - n3);
                        // nalgebra's order for a 4-vector's squared norm.
                        let sq = (d0 * d0 + d2 * d2) + (d1 * d1 + d3 * d3);
                        acc[k] += sq.sqrt().min(reach);
                    }
                }
            }
            let count = ctx.neighbours.len() as f64;
            for b in blocks.iter_mut() {
                for k in 0..W {
                    b.fi[k] = (b.near[0][k] + b.near[1][k]) / (reach * count);
                }
            }
        } else {
            for b in blocks.iter_mut() {
                for k in 0..W {
                    let x = State::new(b.x[0][k], b.x[1][k], b.x[2][k], b.x[3][k]);
                    let v = x - ctx.previous;
                    b.fi[k] = fitness::social(&x, &v, ctx.neighbours, ctx.eps_nei, ctx.vs_max, p.fitness.xi_p);
                }
            }
        }
        // Personal bests, every lane at once, selected by bit masks: which particles
        // improve is as good as random, and a branch on it was mispredicted (a sixth of
        // Super's mispredicted branches on MOT17-04, callgrind).
        for b in blocks.iter_mut() {
            let mut total = [0.0; W];
            let mut better = [0u64; W];
            for k in 0..W {
                total[k] = sh * b.fh[k] + sp * b.fp[k] + si * b.fi[k];
                better[k] = 0u64.wrapping_sub(u64::from(total[k] > b.pbest_f[k]));
            }
            let pick = |to: &mut Lane, from: &Lane| {
                for k in 0..W {
                    to[k] = f64::from_bits((from[k].to_bits() & better[k]) | (to[k].to_bits() & !better[k]));
                }
            };
            pick(&mut b.pbest_f, &total);
            for j in 0..4 {
                pick(&mut b.pbest[j], &b.x[j]);
            }
            let t = &mut b.pbest_terms;
            for (to, from) in t.iter_mut().zip([&b.fh, &b.fp, &b.fi, &b.fs_h]) {
                pick(to, from);
            }
        }
        // The swarm's best particle, the first of the highest (`g_f` is always g's
        // personal best: a personal best only rises).
        let mut g_f = blocks[g / W].pbest_f[g % W];
        for s in 0..n {
            let (b, k) = (&blocks[s / W], s % W);
            if b.fh[k] > best_fh {
                best_fh = b.fh[k];
            }
            if b.pbest_f[k] > g_f {
                (g, g_f) = (s, b.pbest_f[k]);
            }
        }
        if it == p.pso.iterations {
            break;
        }
        // The move: the random coefficients drawn particle by particle, axis by axis (the
        // stream's order), then every lane moved at once.
        for s in 0..n {
            let (b, k) = (&mut blocks[s / W], s % W);
            for j in 0..4 {
                (b.draws[2 * j][k], b.draws[2 * j + 1][k]) = rng.uniform_pair();
            }
        }
        let best = state_of(blocks, g, |b| &b.pbest);
        let (eta, phi_p, phi_g) = (p.pso.eta, p.pso.phi_p, p.pso.phi_g);
        for b in blocks.iter_mut() {
            b.prev = b.x;
            for j in 0..4 {
                let (gb, m) = (best[j], step_max[j]);
                let (rp, rg) = (&b.draws[2 * j], &b.draws[2 * j + 1]);
                for k in 0..W {
                    let v = eta * b.vel[j][k]
                        + rp[k] * phi_p * (b.pbest[j][k] - b.x[j][k])
                        + rg[k] * phi_g * (gb - b.x[j][k]);
                    b.vel[j][k] = v;
                    b.x[j][k] += v.clamp(-m, m);
                }
            }
            for k in 0..W {
                b.x[2][k] = b.x[2][k].max(1.0);
                b.x[3][k] = b.x[3][k].max(1.0);
            }
        }
        for [feat, prev_feat] in feats.iter_mut() {
            std::mem::swap(prev_feat, feat);
        }
    }

    let gbest = state_of(blocks, g, |b| &b.pbest);
    for (s, x) in particles.iter_mut().enumerate() {
        let b = &blocks[s / W];
        *x = if b.pbest_f[s % W] >= p.pso.sigma_0 || s == g { state_of(blocks, s, |b| &b.pbest) } else { gbest };
    }
    let (b, k) = (&blocks[g / W], g % W);
    let t = &b.pbest_terms;
    let gbest_terms = FitnessTerms {
        total: b.pbest_f[k],
        history: t[0][k],
        exploration: t[1][k],
        social: t[2][k],
        appearance: t[3][k],
    };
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

    /// Alg. 1 one particle at a time, as written before the swarm moved into blocks
    /// (without appearance): the blocks must give the same numbers, bit for bit.
    fn one_at_a_time(
        particles: &mut [State],
        ctx: &SwarmContext<'_>,
        p: &Params,
        rng: &mut Stream,
    ) -> (State, f64, f64) {
        let (sh, sp, si) = p.fitness_weights();
        let ref_box = Bbox::from_state(&ctx.reference);
        let n = particles.len();
        let (mut x, mut vel, mut prev) = (particles.to_vec(), vec![State::zeros(); n], particles.to_vec());
        let (mut pbest, mut pbest_f, mut prev_diag) = (particles.to_vec(), vec![f64::NEG_INFINITY; n], vec![0.0; n]);
        let step_max = axis_scale(&ref_box) * p.pso.step_max;
        let (mut g, mut best_fh) = (0, f64::NEG_INFINITY);
        for it in 0..=p.pso.iterations {
            for s in 0..n {
                let (b, pb) = (Bbox::from_state(&x[s]), Bbox::from_state(&prev[s]));
                let diag = b.diagonal();
                let pd = if it == 0 { diag } else { prev_diag[s] };
                prev_diag[s] = diag;
                let fh = fitness::combined(
                    0.0,
                    0.0,
                    fitness::motion_from(b.state_distance(&ref_box), diag + ref_box.diagonal()),
                );
                let fm_p = if it == 0 { 1.0 } else { fitness::motion_from(b.state_distance(&pb), diag + pd) };
                let fp = fitness::combined(0.0, 0.0, fm_p);
                let fi = if si > 0.0 {
                    fitness::social(
                        &x[s],
                        &(x[s] - ctx.previous),
                        ctx.neighbours,
                        ctx.eps_nei,
                        ctx.vs_max,
                        p.fitness.xi_p,
                    )
                } else {
                    0.0
                };
                let total = sh * fh + sp * fp + si * fi;
                best_fh = best_fh.max(fh);
                if total > pbest_f[s] {
                    (pbest_f[s], pbest[s]) = (total, x[s]);
                }
                if pbest_f[s] > pbest_f[g] {
                    g = s;
                }
            }
            if it == p.pso.iterations {
                break;
            }
            let best = pbest[g];
            for s in 0..n {
                prev[s] = x[s];
                for j in 0..4 {
                    let (rp, rg) = rng.uniform_pair();
                    vel[s][j] = p.pso.eta * vel[s][j]
                        + rp * p.pso.phi_p * (pbest[s][j] - x[s][j])
                        + rg * p.pso.phi_g * (best[j] - x[s][j]);
                    x[s][j] += vel[s][j].clamp(-step_max[j], step_max[j]);
                }
                x[s][2] = x[s][2].max(1.0);
                x[s][3] = x[s][3].max(1.0);
            }
        }
        for s in 0..n {
            particles[s] = if pbest_f[s] >= p.pso.sigma_0 || s == g { pbest[s] } else { pbest[g] };
        }
        (pbest[g], best_fh, pbest_f[g])
    }

    #[test]
    fn blocks_give_the_numbers_of_one_particle_at_a_time() {
        let mut r = Stream::keyed(3, 0, 0, 0);
        for case in 0..60 {
            let mut p = Params::default();
            p.pso.particles = [1, 2, 3, 5, 6, 9][case % 6];
            p.fitness.xi_p = if case % 4 == 3 { 0.5 } else { 1.0 };
            let jitter = |r: &mut Stream, k: f64| r.symmetric() * k;
            let reference = State::new(300.0 + jitter(&mut r, 50.0), 200.0, 40.0 + jitter(&mut r, 5.0), 90.0);
            let neighbours: Vec<Neighbour> = (0..case % 5)
                .map(|_| Neighbour {
                    x: reference + State::new(jitter(&mut r, 60.0), jitter(&mut r, 30.0), jitter(&mut r, 4.0), 0.0),
                    v: State::new(jitter(&mut r, 3.0), 0.0, 0.0, 0.0),
                })
                .collect();
            let ctx = SwarmContext {
                reference,
                previous: reference - State::new(2.0, 0.0, 0.0, 0.0),
                template: None,
                image: None,
                neighbours: &neighbours,
                eps_nei: 98.0,
                vs_max: 12.0,
                layout: HogLayout { cells_x: 4, cells_y: 8, bins: 9, samples: 3 },
            };
            let init: Vec<State> = (0..p.pso.particles)
                .map(|_| {
                    reference
                        + State::new(
                            jitter(&mut r, 15.0),
                            jitter(&mut r, 15.0),
                            jitter(&mut r, 3.0),
                            jitter(&mut r, 6.0),
                        )
                })
                .collect();
            let (mut a, mut b) = (init.clone(), init);
            let res = optimise(&mut a, &ctx, &p, &mut Stream::keyed(case as u64, 1, 2, 3));
            let (gbest, best_fh, best_f) = one_at_a_time(&mut b, &ctx, &p, &mut Stream::keyed(case as u64, 1, 2, 3));
            assert_eq!(a, b, "case {case}");
            let bits = |r: &SwarmResult| (r.gbest, r.best_fh.to_bits(), r.gbest_terms.total.to_bits());
            assert_eq!(bits(&res), (gbest, best_fh.to_bits(), best_f.to_bits()), "case {case}");
        }
    }
}
