//! CLEAR MOT: MOTA, IDSW, FP, FN at IoU 0.5, preferring to keep last frame's matches.

use super::lsap::linear_sum_assignment;
use super::Prepared;

const EPS: f64 = f64::EPSILON;

#[derive(Debug, Clone, Default)]
pub(crate) struct ClearStats {
    pub tp: u64,
    pub fn_: u64,
    pub fp: u64,
    pub idsw: u64,
}

pub(crate) fn eval(d: &Prepared) -> ClearStats {
    let mut r = ClearStats::default();
    if d.num_tr_dets == 0 {
        r.fn_ = d.num_gt_dets as u64;
        return r;
    }
    if d.num_gt_dets == 0 {
        r.fp = d.num_tr_dets as u64;
        return r;
    }
    let mut prev_tracker: Vec<Option<usize>> = vec![None; d.num_gt_ids];
    let mut prev_step: Vec<Option<usize>> = vec![None; d.num_gt_ids];
    for s in &d.steps {
        let (g, t) = (s.gt_ids.len(), s.tr_ids.len());
        if g == 0 {
            r.fp += t as u64;
            continue;
        }
        if t == 0 {
            r.fn_ += g as u64;
            continue;
        }
        let mut score = vec![0.0; g * t];
        for i in 0..g {
            for j in 0..t {
                let sim = s.s(i, j);
                let same = prev_step[s.gt_ids[i]] == Some(s.tr_ids[j]);
                let v = if same { 1000.0 } else { 0.0 } + sim;
                score[i * t + j] = if sim < 0.5 - EPS { 0.0 } else { -v };
            }
        }
        let m: Vec<(usize, usize)> =
            linear_sum_assignment(&score, g, t).into_iter().filter(|&(i, j)| -score[i * t + j] > EPS).collect();
        for &(i, j) in &m {
            let (gid, tid) = (s.gt_ids[i], s.tr_ids[j]);
            if let Some(p) = prev_tracker[gid] {
                if p != tid {
                    r.idsw += 1;
                }
            }
        }
        prev_step.iter_mut().for_each(|x| *x = None);
        for &(i, j) in &m {
            prev_tracker[s.gt_ids[i]] = Some(s.tr_ids[j]);
            prev_step[s.gt_ids[i]] = Some(s.tr_ids[j]);
        }
        r.tp += m.len() as u64;
        r.fn_ += (g - m.len()) as u64;
        r.fp += (t - m.len()) as u64;
    }
    r
}

impl ClearStats {
    pub fn combine<'a>(all: impl Iterator<Item = &'a ClearStats>) -> ClearStats {
        let mut r = ClearStats::default();
        for s in all {
            r.tp += s.tp;
            r.fn_ += s.fn_;
            r.fp += s.fp;
            r.idsw += s.idsw;
        }
        r
    }

    pub fn mota(&self) -> f64 {
        (self.tp as f64 - self.fp as f64 - self.idsw as f64) / ((self.tp + self.fn_) as f64).max(1.0)
    }
}
