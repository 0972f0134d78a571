//! Rectangular linear sum assignment on real costs by shortest augmenting paths (the algorithm
//! of Crouse, 2016, as scipy's `linear_sum_assignment` implements it), so that ties resolve the
//! way the reference evaluator resolves them.

/// Minimum-cost assignment of a `rows x cols` row-major matrix. Returns (row, col) pairs sorted
/// by row; min(rows, cols) pairs in all.
pub fn linear_sum_assignment(cost: &[f64], rows: usize, cols: usize) -> Vec<(usize, usize)> {
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    let transpose = cols < rows;
    let (nr, nc) = if transpose { (cols, rows) } else { (rows, cols) };
    let c: Vec<f64> = if transpose {
        let mut t = vec![0.0; nr * nc];
        for i in 0..rows {
            for j in 0..cols {
                t[j * nc + i] = cost[i * cols + j];
            }
        }
        t
    } else {
        cost.to_vec()
    };
    let mut u = vec![0.0; nr];
    let mut v = vec![0.0; nc];
    let mut spc = vec![0.0; nc];
    let mut path = vec![usize::MAX; nc];
    let mut col4row = vec![usize::MAX; nr];
    let mut row4col = vec![usize::MAX; nc];
    let mut sr = vec![false; nr];
    let mut sc = vec![false; nc];
    let mut remaining = vec![0usize; nc];
    for cur_row in 0..nr {
        // Augmenting path search.
        let mut min_val = 0.0;
        let mut num_remaining = nc;
        for (it, r) in remaining.iter_mut().enumerate() {
            *r = nc - it - 1;
        }
        sr.iter_mut().for_each(|x| *x = false);
        sc.iter_mut().for_each(|x| *x = false);
        spc.iter_mut().for_each(|x| *x = f64::INFINITY);
        let mut sink = usize::MAX;
        let mut i = cur_row;
        while sink == usize::MAX {
            let mut index = usize::MAX;
            let mut lowest = f64::INFINITY;
            sr[i] = true;
            for (it, &j) in remaining[..num_remaining].iter().enumerate() {
                let r = min_val + c[i * nc + j] - u[i] - v[j];
                if r < spc[j] {
                    path[j] = i;
                    spc[j] = r;
                }
                if spc[j] < lowest || (spc[j] == lowest && row4col[j] == usize::MAX) {
                    lowest = spc[j];
                    index = it;
                }
            }
            min_val = lowest;
            if index == usize::MAX || !min_val.is_finite() {
                return Vec::new();
            }
            let j = remaining[index];
            if row4col[j] == usize::MAX {
                sink = j;
            } else {
                i = row4col[j];
            }
            sc[j] = true;
            num_remaining -= 1;
            remaining[index] = remaining[num_remaining];
        }
        // Dual update.
        u[cur_row] += min_val;
        for i in 0..nr {
            if sr[i] && i != cur_row {
                u[i] += min_val - spc[col4row[i]];
            }
        }
        for j in 0..nc {
            if sc[j] {
                v[j] -= min_val - spc[j];
            }
        }
        // Augment.
        let mut j = sink;
        loop {
            let i = path[j];
            row4col[j] = i;
            std::mem::swap(&mut col4row[i], &mut j);
            if i == cur_row {
                break;
            }
        }
    }
    let mut out: Vec<(usize, usize)> =
        if transpose { (0..nr).map(|i| (col4row[i], i)).collect() } else { (0..nr).map(|i| (i, col4row[i])).collect() };
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(cost: &[f64], rows: usize, cols: usize) -> f64 {
        #[allow(clippy::too_many_arguments)]
        fn rec(
            i: usize,
            rows: usize,
            cols: usize,
            cost: &[f64],
            used: &mut Vec<bool>,
            acc: f64,
            best: &mut f64,
            need: usize,
            got: usize,
        ) {
            if i == rows {
                if got == need {
                    *best = best.min(acc);
                }
                return;
            }
            if rows - i > need - got {
                rec(i + 1, rows, cols, cost, used, acc, best, need, got);
            }
            for j in 0..cols {
                if !used[j] && got < need {
                    used[j] = true;
                    rec(i + 1, rows, cols, cost, used, acc + cost[i * cols + j], best, need, got + 1);
                    used[j] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(0, rows, cols, cost, &mut vec![false; cols], 0.0, &mut best, rows.min(cols), 0);
        best
    }

    #[test]
    fn matches_brute_force_on_small_matrices() {
        let mut r = crate::rng::Stream::keyed(3, 0, 0, 0);
        for _ in 0..300 {
            let rows = 1 + r.below(5) as usize;
            let cols = 1 + r.below(5) as usize;
            let cost: Vec<f64> = (0..rows * cols).map(|_| (r.uniform() * 10.0).round()).collect();
            let a = linear_sum_assignment(&cost, rows, cols);
            assert_eq!(a.len(), rows.min(cols));
            let total: f64 = a.iter().map(|&(i, j)| cost[i * cols + j]).sum();
            assert!((total - brute(&cost, rows, cols)).abs() < 1e-9);
        }
    }
}
