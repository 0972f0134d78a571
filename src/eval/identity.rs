//! Identity metrics: IDF1 from the best global one-to-one id assignment at IoU 0.5.

use super::lsap::linear_sum_assignment;
use super::{IdCounts, Prepared};

#[derive(Debug, Clone, Default)]
pub(crate) struct IdStats {
    pub idtp: f64,
    pub idfp: f64,
    pub idfn: f64,
}

pub(crate) fn eval(d: &Prepared) -> IdStats {
    let mut r = IdStats::default();
    if d.num_tr_dets == 0 {
        r.idfn = d.num_gt_dets as f64;
        return r;
    }
    if d.num_gt_dets == 0 {
        r.idfp = d.num_tr_dets as f64;
        return r;
    }
    let (ng, nt) = (d.num_gt_ids, d.num_tr_ids);
    let IdCounts { matched: pmc, gt: gc, tr: tc, .. } = d.id_counts();
    let n = ng + nt;
    let mut fp = vec![0.0; n * n];
    let mut fnm = vec![0.0; n * n];
    for i in ng..n {
        for j in 0..nt {
            fp[i * n + j] = 1e10;
        }
    }
    for i in 0..ng {
        for j in nt..n {
            fnm[i * n + j] = 1e10;
        }
    }
    for g in 0..ng {
        for j in 0..nt {
            fnm[g * n + j] = gc[g];
        }
        fnm[g * n + nt + g] = gc[g];
    }
    for t in 0..nt {
        for i in 0..ng {
            fp[i * n + t] = tc[t];
        }
        fp[(t + ng) * n + t] = tc[t];
    }
    for g in 0..ng {
        for t in 0..nt {
            fnm[g * n + t] -= pmc[g * nt + t];
            fp[g * n + t] -= pmc[g * nt + t];
        }
    }
    let cost: Vec<f64> = fp.iter().zip(&fnm).map(|(a, b)| a + b).collect();
    let m = linear_sum_assignment(&cost, n, n);
    let idfn: f64 = m.iter().map(|&(i, j)| fnm[i * n + j]).sum();
    let idfp: f64 = m.iter().map(|&(i, j)| fp[i * n + j]).sum();
    r.idfn = idfn.trunc();
    r.idfp = idfp.trunc();
    r.idtp = gc.iter().sum::<f64>() - r.idfn;
    r
}

impl IdStats {
    pub fn combine<'a>(all: impl Iterator<Item = &'a IdStats>) -> IdStats {
        let mut r = IdStats::default();
        for s in all {
            r.idtp += s.idtp;
            r.idfp += s.idfp;
            r.idfn += s.idfn;
        }
        r
    }

    pub fn idf1(&self) -> f64 {
        self.idtp / (self.idtp + 0.5 * self.idfp + 0.5 * self.idfn).max(1.0)
    }
}
