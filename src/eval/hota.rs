//! HOTA over 19 localisation thresholds alpha = 0.05, 0.10, ..., 0.95.

use super::lsap::linear_sum_assignment;
use super::Prepared;

const N: usize = 19;
const EPS: f64 = f64::EPSILON;

#[derive(Debug, Clone, Default)]
pub(crate) struct HotaStats {
    tp: [f64; N],
    fn_: [f64; N],
    fp: [f64; N],
    ass_a: [f64; N],
}

fn alphas() -> [f64; N] {
    std::array::from_fn(|a| 0.05 + 0.05 * a as f64)
}

pub(crate) fn eval(d: &Prepared) -> HotaStats {
    let mut r = HotaStats::default();
    if d.num_tr_dets == 0 {
        r.fn_ = [d.num_gt_dets as f64; N];
        return r;
    }
    if d.num_gt_dets == 0 {
        r.fp = [d.num_tr_dets as f64; N];
        return r;
    }
    let (ng, nt) = (d.num_gt_ids, d.num_tr_ids);
    let mut pmc = vec![0.0; ng * nt];
    let mut gt_count = vec![0.0; ng];
    let mut tr_count = vec![0.0; nt];
    for s in &d.steps {
        let (g, t) = (s.gt_ids.len(), s.tr_ids.len());
        let col_sum: Vec<f64> = (0..t).map(|j| (0..g).map(|i| s.s(i, j)).sum()).collect();
        let row_sum: Vec<f64> = (0..g).map(|i| (0..t).map(|j| s.s(i, j)).sum()).collect();
        for i in 0..g {
            for j in 0..t {
                let denom = col_sum[j] + row_sum[i] - s.s(i, j);
                if denom > EPS {
                    pmc[s.gt_ids[i] * nt + s.tr_ids[j]] += s.s(i, j) / denom;
                }
            }
        }
        for &i in &s.gt_ids {
            gt_count[i] += 1.0;
        }
        for &j in &s.tr_ids {
            tr_count[j] += 1.0;
        }
    }
    let gas: Vec<f64> = (0..ng * nt).map(|k| pmc[k] / (gt_count[k / nt] + tr_count[k % nt] - pmc[k])).collect();
    let al = alphas();
    let mut matches = vec![vec![0.0f64; ng * nt]; N];
    for s in &d.steps {
        let (g, t) = (s.gt_ids.len(), s.tr_ids.len());
        if g == 0 {
            r.fp.iter_mut().for_each(|x| *x += t as f64);
            continue;
        }
        if t == 0 {
            r.fn_.iter_mut().for_each(|x| *x += g as f64);
            continue;
        }
        let mut score = vec![0.0; g * t];
        for i in 0..g {
            for j in 0..t {
                score[i * t + j] = -(gas[s.gt_ids[i] * nt + s.tr_ids[j]] * s.s(i, j));
            }
        }
        let m = linear_sum_assignment(&score, g, t);
        for (a, alpha) in al.iter().enumerate() {
            let mut num = 0usize;
            for &(i, j) in &m {
                if s.s(i, j) >= alpha - EPS {
                    num += 1;
                    matches[a][s.gt_ids[i] * nt + s.tr_ids[j]] += 1.0;
                }
            }
            r.tp[a] += num as f64;
            r.fn_[a] += (g - num) as f64;
            r.fp[a] += (t - num) as f64;
        }
    }
    for a in 0..N {
        let mut sum = 0.0;
        for (k, &mc) in matches[a].iter().enumerate() {
            if mc > 0.0 {
                sum += mc * mc / (gt_count[k / nt] + tr_count[k % nt] - mc).max(1.0);
            }
        }
        r.ass_a[a] = sum / r.tp[a].max(1.0);
    }
    r
}

impl HotaStats {
    pub fn combine<'a>(all: impl Iterator<Item = &'a HotaStats>) -> HotaStats {
        let mut r = HotaStats::default();
        let mut weighted = [0.0; N];
        for s in all {
            for a in 0..N {
                r.tp[a] += s.tp[a];
                r.fn_[a] += s.fn_[a];
                r.fp[a] += s.fp[a];
                weighted[a] += s.ass_a[a] * s.tp[a];
            }
        }
        for a in 0..N {
            r.ass_a[a] = weighted[a] / r.tp[a].max(1.0);
        }
        r
    }

    /// (HOTA, DetA, AssA) as means over the thresholds, fractions.
    pub fn summary(&self) -> (f64, f64, f64) {
        let (mut h, mut d, mut s) = (0.0, 0.0, 0.0);
        for a in 0..N {
            let det_a = self.tp[a] / (self.tp[a] + self.fn_[a] + self.fp[a]).max(1.0);
            h += (det_a * self.ass_a[a]).sqrt();
            d += det_a;
            s += self.ass_a[a];
        }
        (h / N as f64, d / N as f64, s / N as f64)
    }
}
