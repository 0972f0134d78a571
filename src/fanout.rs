//! How the step's per-target jobs are run: on the calling thread, on scoped threads, or on a
//! pool made once. Every way returns the results in order, so tracks do not depend on it.

/// Runs independent per-target jobs; implementations decide how, results come back in order.
pub trait Fanout {
    /// Returns `[f(0), ..., f(n - 1)]`.
    fn map<R: Send, F: Fn(usize) -> R + Sync>(&self, n: usize, f: F) -> Vec<R>;
}

/// Runs jobs on the calling thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sequential;

impl Fanout for Sequential {
    fn map<R: Send, F: Fn(usize) -> R + Sync>(&self, n: usize, f: F) -> Vec<R> {
        (0..n).map(f).collect()
    }
}

/// Runs jobs in `n` contiguous chunks: the first on the calling thread, the others on scoped
/// threads, so the caller works instead of waiting.
#[derive(Debug, Clone, Copy)]
pub struct Threads(pub usize);

impl Fanout for Threads {
    fn map<R: Send, F: Fn(usize) -> R + Sync>(&self, n: usize, f: F) -> Vec<R> {
        let t = self.0.max(1).min(n.max(1));
        if t <= 1 || n < 8 {
            return (0..n).map(f).collect();
        }
        let chunk = n.div_ceil(t);
        let f = &f;
        crossbeam::thread::scope(|s| {
            let handles: Vec<_> = (1..t)
                .map(|k| s.spawn(move |_| (k * chunk..((k + 1) * chunk).min(n)).map(f).collect::<Vec<R>>()))
                .collect();
            let mut out: Vec<R> = (0..chunk.min(n)).map(f).collect();
            for h in handles {
                out.extend(h.join().expect("tracker worker panicked"));
            }
            out
        })
        .expect("tracker scope")
    }
}

/// Runs jobs on a pool of worker threads made once (rayon's), so a frame's fan-out creates no
/// threads; results come back in order, so tracks are the same as [`Sequential`]'s. One thread
/// (or fewer than 8 jobs) runs on the caller.
#[derive(Debug)]
pub struct Pool {
    pool: Option<rayon::ThreadPool>,
}

impl Pool {
    /// A pool of `threads` workers (none for 1).
    pub fn new(threads: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        let pool =
            if threads <= 1 { None } else { Some(rayon::ThreadPoolBuilder::new().num_threads(threads).build()?) };
        Ok(Pool { pool })
    }
}

impl Fanout for Pool {
    fn map<R: Send, F: Fn(usize) -> R + Sync>(&self, n: usize, f: F) -> Vec<R> {
        use rayon::prelude::*;
        match &self.pool {
            Some(p) if n >= 8 => p.install(|| (0..n).into_par_iter().map(&f).collect()),
            _ => (0..n).map(f).collect(),
        }
    }
}

/// Tracks per job when a per-track loop of the step is fanned out: a frame of many targets
/// makes a few buffers, not one per track, and a small scene runs as one job.
pub(crate) const CHUNK: usize = 64;

/// Runs `f` for every track index in `0..n`, in jobs of [`CHUNK`] tracks through `fan`; each
/// job's output comes back in order.
pub(crate) fn per_track_chunks<E: Fanout, R: Send>(
    fan: &E,
    n: usize,
    f: impl Fn(std::ops::Range<usize>) -> R + Sync,
) -> Vec<R> {
    fan.map(n.div_ceil(CHUNK), |c| f(c * CHUNK..((c + 1) * CHUNK).min(n)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_return_every_result_in_order() {
        for t in [1, 2, 3, 8] {
            for n in [0, 1, 7, 8, 9, 22, 100] {
                let want: Vec<usize> = (0..n).map(|i| i * i).collect();
                assert_eq!(Threads(t).map(n, |i| i * i), want, "{t} threads, {n} jobs");
                assert_eq!(Pool::new(t).unwrap().map(n, |i| i * i), want, "pool of {t}, {n} jobs");
            }
        }
    }
}
