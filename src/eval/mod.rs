//! Tracking metrics with the semantics of TrackEval 1.3.0: HOTA (DetA, AssA), CLEAR (MOTA, IDSW,
//! FP, FN), Identity (IDF1) and VACE (ATA), including the MOT17 preprocessing.

mod clear;
mod hota;
mod identity;
pub mod lsap;
mod vace;

use crate::mot::Row;
use std::fmt;

/// Which benchmark's preprocessing applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Benchmark {
    /// MOT17: only class 1 with consider flag 1 counts; results matched to distractor classes
    /// (2, 7, 8, 12) are removed.
    Mot17,
    /// MOT15: no classes; ground truth with a zero consider flag is dropped.
    Mot15,
}

impl std::str::FromStr for Benchmark {
    type Err = crate::choice::UnknownChoice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "mot17" | "mot16" | "mot20" => Ok(Benchmark::Mot17),
            "mot15" => Ok(Benchmark::Mot15),
            o => Err(crate::choice::UnknownChoice::new("benchmark", o, "mot17 or mot15")),
        }
    }
}

/// Why a sequence cannot be evaluated.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum EvalError {
    /// Results hold a frame outside 1..=length.
    FrameOutOfRange { frame: u64, length: u64 },
    /// An id appears twice in one frame.
    DuplicateId { gt: bool, frame: u64, id: i64 },
    /// Ground truth holds a class the MOT17 preprocessing does not know.
    InvalidClass { frame: u64, class: i32 },
    /// A result row has a class above 1 (only pedestrians are evaluated).
    NonPedestrian { frame: u64, class: i32 },
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::FrameOutOfRange { frame, length } => {
                write!(f, "frame {frame} is outside the sequence (1..={length})")
            }
            EvalError::DuplicateId { gt, frame, id } => {
                write!(f, "{} id {id} appears twice in frame {frame}", if *gt { "ground-truth" } else { "result" })
            }
            EvalError::InvalidClass { frame, class } => {
                write!(f, "ground truth has invalid class {class} in frame {frame}")
            }
            EvalError::NonPedestrian { frame, class } => {
                write!(f, "result class {class} in frame {frame}: only the pedestrian class is evaluated")
            }
        }
    }
}

impl std::error::Error for EvalError {}

/// One frame after preprocessing: relabelled ids and the IoU matrix (gt rows, result columns).
#[derive(Debug, Clone, Default)]
pub(crate) struct Timestep {
    pub gt_ids: Vec<usize>,
    pub tr_ids: Vec<usize>,
    pub sim: Vec<f64>,
}

impl Timestep {
    pub fn s(&self, g: usize, t: usize) -> f64 {
        self.sim[g * self.tr_ids.len() + t]
    }
}

/// A preprocessed sequence.
#[derive(Debug, Clone, Default)]
pub(crate) struct Prepared {
    pub steps: Vec<Timestep>,
    pub num_gt_ids: usize,
    pub num_tr_ids: usize,
    pub num_gt_dets: usize,
    pub num_tr_dets: usize,
}

/// Per id pair: frames matched at IoU >= 0.5 and frames where both exist; per id: frames
/// present. Row-major gt x result. Shared by the Identity and VACE metrics.
pub(crate) struct IdCounts {
    pub matched: Vec<f64>,
    pub both: Vec<f64>,
    pub gt: Vec<f64>,
    pub tr: Vec<f64>,
}

impl Prepared {
    pub(crate) fn id_counts(&self) -> IdCounts {
        let (ng, nt) = (self.num_gt_ids, self.num_tr_ids);
        let mut c =
            IdCounts { matched: vec![0.0; ng * nt], both: vec![0.0; ng * nt], gt: vec![0.0; ng], tr: vec![0.0; nt] };
        for s in &self.steps {
            let t = s.tr_ids.len();
            for (i, &gi) in s.gt_ids.iter().enumerate() {
                for (j, &tj) in s.tr_ids.iter().enumerate() {
                    if s.sim[i * t + j] >= 0.5 {
                        c.matched[gi * nt + tj] += 1.0;
                    }
                    c.both[gi * nt + tj] += 1.0;
                }
                c.gt[gi] += 1.0;
            }
            for &tj in &s.tr_ids {
                c.tr[tj] += 1.0;
            }
        }
        c
    }
}

const EPS: f64 = f64::EPSILON;

/// Box IoU exactly as TrackEval computes it for (x, y, w, h) boxes.
pub fn box_iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (ax1, ay1, bx1, by1) = (a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]);
    let iw = (ax1.min(bx1) - a[0].max(b[0])).max(0.0);
    let ih = (ay1.min(by1) - a[1].max(b[1])).max(0.0);
    let mut inter = iw * ih;
    let area_a = (ax1 - a[0]) * (ay1 - a[1]);
    let area_b = (bx1 - b[0]) * (by1 - b[1]);
    let mut union = area_a + area_b - inter;
    if area_a <= EPS || area_b <= EPS {
        inter = 0.0;
    }
    if union <= EPS {
        inter = 0.0;
        union = 1.0;
    }
    inter / union
}

fn by_frame(rows: &[Row], length: u64) -> Vec<Vec<&Row>> {
    let mut out: Vec<Vec<&Row>> = vec![Vec::new(); length as usize];
    for r in rows {
        out[(r.frame - 1) as usize].push(r);
    }
    out
}

const DISTRACTORS: [i32; 4] = [2, 7, 8, 12];

/// Preprocesses one sequence as TrackEval's MotChallenge2DBox does.
pub(crate) fn prepare(gt: &[Row], res: &[Row], length: u64, bench: Benchmark) -> Result<Prepared, EvalError> {
    for r in gt.iter().chain(res) {
        if r.frame > length {
            return Err(EvalError::FrameOutOfRange { frame: r.frame, length });
        }
    }
    let gtf = by_frame(gt, length);
    let trf = by_frame(res, length);
    let mut steps = Vec::with_capacity(length as usize);
    let mut raw_gt_ids: Vec<i64> = Vec::new();
    let mut raw_tr_ids: Vec<i64> = Vec::new();
    let mut frames: Vec<(Vec<i64>, Vec<i64>, Vec<f64>)> = Vec::with_capacity(length as usize);
    for (k, (g, t)) in gtf.iter().zip(&trf).enumerate() {
        let frame = k as u64 + 1;
        for r in t {
            if r.class > 1 {
                return Err(EvalError::NonPedestrian { frame, class: r.class });
            }
        }
        let (ng, nt) = (g.len(), t.len());
        let mut sim = vec![0.0; ng * nt];
        for (i, a) in g.iter().enumerate() {
            for (j, b) in t.iter().enumerate() {
                sim[i * nt + j] = box_iou(&a.tlwh, &b.tlwh);
            }
        }
        let mut remove = vec![false; nt];
        if bench == Benchmark::Mot17 && ng > 0 && nt > 0 {
            if let Some(r) = g.iter().find(|r| !(1..=12).contains(&r.class)) {
                return Err(EvalError::InvalidClass { frame, class: r.class });
            }
            let scores: Vec<f64> = sim.iter().map(|&s| if s < 0.5 - EPS { 0.0 } else { -s }).collect();
            for (i, j) in lsap::linear_sum_assignment(&scores, ng, nt) {
                if -scores[i * nt + j] > EPS && DISTRACTORS.contains(&g[i].class) {
                    remove[j] = true;
                }
            }
        }
        let keep_gt: Vec<usize> =
            (0..ng).filter(|&i| g[i].conf as i64 != 0 && (bench == Benchmark::Mot15 || g[i].class == 1)).collect();
        let keep_tr: Vec<usize> = (0..nt).filter(|&j| !remove[j]).collect();
        let mut s2 = Vec::with_capacity(keep_gt.len() * keep_tr.len());
        for &i in &keep_gt {
            for &j in &keep_tr {
                s2.push(sim[i * nt + j]);
            }
        }
        let gi: Vec<i64> = keep_gt.iter().map(|&i| g[i].id).collect();
        let ti: Vec<i64> = keep_tr.iter().map(|&j| t[j].id).collect();
        for (ids, gt) in [(&gi, true), (&ti, false)] {
            let mut s = ids.to_vec();
            s.sort_unstable();
            if let Some(w) = s.windows(2).find(|w| w[0] == w[1]) {
                return Err(EvalError::DuplicateId { gt, frame, id: w[0] });
            }
        }
        raw_gt_ids.extend(&gi);
        raw_tr_ids.extend(&ti);
        frames.push((gi, ti, s2));
    }
    raw_gt_ids.sort_unstable();
    raw_gt_ids.dedup();
    raw_tr_ids.sort_unstable();
    raw_tr_ids.dedup();
    let mut p = Prepared { num_gt_ids: raw_gt_ids.len(), num_tr_ids: raw_tr_ids.len(), ..Default::default() };
    for (gi, ti, sim) in frames {
        p.num_gt_dets += gi.len();
        p.num_tr_dets += ti.len();
        steps.push(Timestep {
            gt_ids: gi.iter().map(|id| raw_gt_ids.binary_search(id).expect("known id")).collect(),
            tr_ids: ti.iter().map(|id| raw_tr_ids.binary_search(id).expect("known id")).collect(),
            sim,
        });
    }
    p.steps = steps;
    Ok(p)
}

/// Additive per-sequence statistics; sequences combine by [`SeqStats::combine`].
#[derive(Debug, Clone, Default)]
pub struct SeqStats {
    hota: hota::HotaStats,
    clear: clear::ClearStats,
    identity: identity::IdStats,
    vace: vace::VaceStats,
}

/// The reported metrics: ratios in percent, counts as counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    pub hota: f64,
    pub deta: f64,
    pub assa: f64,
    pub mota: f64,
    pub idf1: f64,
    pub idsw: u64,
    pub fp: u64,
    pub fn_: u64,
    pub ata: f64,
}

/// Evaluates one sequence of `length` frames.
pub fn evaluate_sequence(gt: &[Row], res: &[Row], length: u64, bench: Benchmark) -> Result<SeqStats, EvalError> {
    let p = prepare(gt, res, length, bench)?;
    Ok(SeqStats { hota: hota::eval(&p), clear: clear::eval(&p), identity: identity::eval(&p), vace: vace::eval(&p) })
}

impl SeqStats {
    /// Combines sequences as TrackEval's COMBINED_SEQ row does.
    pub fn combine(all: &[SeqStats]) -> SeqStats {
        SeqStats {
            hota: hota::HotaStats::combine(all.iter().map(|s| &s.hota)),
            clear: clear::ClearStats::combine(all.iter().map(|s| &s.clear)),
            identity: identity::IdStats::combine(all.iter().map(|s| &s.identity)),
            vace: vace::VaceStats::combine(all.iter().map(|s| &s.vace)),
        }
    }

    /// The final metrics.
    pub fn metrics(&self) -> Metrics {
        let (hota, deta, assa) = self.hota.summary();
        Metrics {
            hota: 100.0 * hota,
            deta: 100.0 * deta,
            assa: 100.0 * assa,
            mota: 100.0 * self.clear.mota(),
            idf1: 100.0 * self.identity.idf1(),
            idsw: self.clear.idsw,
            fp: self.clear.fp,
            fn_: self.clear.fn_,
            ata: 100.0 * self.vace.ata(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_matches_reference_edge_cases() {
        assert_eq!(box_iou(&[0.0, 0.0, 0.0, 5.0], &[0.0, 0.0, 5.0, 5.0]), 0.0);
        assert!((box_iou(&[0.0, 0.0, 10.0, 10.0], &[5.0, 0.0, 10.0, 10.0]) - 1.0 / 3.0).abs() < 1e-12);
    }
}
