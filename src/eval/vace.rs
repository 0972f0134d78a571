//! VACE's ATA: temporal IoU per id pair (frames matched at IoU >= 0.5 over frames where either
//! exists), Hungarian on it, ATA = sum / ((N_gt + N_trk) / 2).

use super::lsap::linear_sum_assignment;
use super::{IdCounts, Prepared};

#[derive(Debug, Clone, Default)]
pub(crate) struct VaceStats {
    pub stda: f64,
    pub gt_ids: usize,
    pub tr_ids: usize,
}

pub(crate) fn eval(d: &Prepared) -> VaceStats {
    let (ng, nt) = (d.num_gt_ids, d.num_tr_ids);
    let IdCounts { matched: pmc, both, gt: gc, tr: tc } = d.id_counts();
    let tiou: Vec<f64> = (0..ng * nt).map(|k| pmc[k] / (gc[k / nt] + tc[k % nt] - both[k])).collect();
    let neg: Vec<f64> = tiou.iter().map(|v| -v).collect();
    let stda = linear_sum_assignment(&neg, ng, nt).iter().map(|&(i, j)| tiou[i * nt + j]).sum();
    VaceStats { stda, gt_ids: ng, tr_ids: nt }
}

impl VaceStats {
    pub fn combine<'a>(all: impl Iterator<Item = &'a VaceStats>) -> VaceStats {
        let mut r = VaceStats::default();
        for s in all {
            r.stda += s.stda;
            r.gt_ids += s.gt_ids;
            r.tr_ids += s.tr_ids;
        }
        r
    }

    pub fn ata(&self) -> f64 {
        let n = 0.5 * (self.gt_ids + self.tr_ids) as f64;
        if n > 0.0 {
            self.stda / n
        } else {
            0.0
        }
    }
}
