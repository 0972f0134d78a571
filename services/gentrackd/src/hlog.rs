//! The daemon's HdrHistogram interval log: one file per start, an interval per stage written
//! as the daemon runs, so a long run keeps its history and a daemon killed outright loses at
//! most one interval.
//!
//! A start moves the previous logs aside as logrotate names them (`e2e.hlog` ->
//! `e2e.hlog.1` -> ... -> `e2e.hlog.<KEEP>`, the oldest removed), so no run overwrites
//! another's.

use anyhow::{anyhow, Context, Result};
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::Histogram;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// Logs of earlier starts kept beside the current one.
pub const KEEP: usize = 9;

/// An open interval log.
pub(crate) struct HistogramLog {
    path: PathBuf,
    file: std::fs::File,
    /// When the log began (its `StartTime`), and the end of the last interval written.
    start: Instant,
    written: Duration,
    ser: V2DeflateSerializer,
}

/// `path` with `.n` appended (`e2e.hlog.3`).
fn numbered(path: &Path, n: usize) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(format!(".{n}"));
    PathBuf::from(s)
}

/// Moves `path` and its numbered predecessors one number up, dropping the one past `keep`.
fn rotate(path: &Path, keep: usize) -> std::io::Result<()> {
    for n in (1..=keep).rev() {
        let from = if n == 1 { path.to_path_buf() } else { numbered(path, n - 1) };
        match std::fs::rename(&from, numbered(path, n)) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

impl HistogramLog {
    /// Moves earlier logs aside and begins a new one at `path` for `camera`.
    pub fn create(path: &Path, camera: &str) -> Result<Self> {
        rotate(path, KEEP).with_context(|| format!("{}: cannot move the previous log aside", path.display()))?;
        let mut file =
            std::fs::File::create(path).with_context(|| format!("{}: cannot create the log", path.display()))?;
        let mut ser = V2DeflateSerializer::new();
        IntervalLogWriterBuilder::new()
            .add_comment(&format!(
                "gentrackd latency by stage, camera {camera} (tags; e2e is capture -> publish), nanoseconds"
            ))
            .with_start_time(SystemTime::now())
            .begin_log_with(&mut file, &mut ser)
            .with_context(|| format!("{}: cannot write the log", path.display()))?;
        Ok(HistogramLog { path: path.to_path_buf(), file, start: Instant::now(), written: Duration::ZERO, ser })
    }

    /// Appends the interval since the last one: one tagged histogram per stage that saw a
    /// sample. The interval's lines are written to the file at once.
    pub fn write(&mut self, stages: &[(&'static str, Histogram<u64>)]) -> Result<()> {
        let now = self.start.elapsed();
        let mut lines = Vec::new();
        {
            let mut w = IntervalLogWriterBuilder::new()
                .begin_log_with(&mut lines, &mut self.ser)
                .map_err(|e| anyhow!("{}: {e}", self.path.display()))?;
            for (tag, h) in stages.iter().filter(|(_, h)| !h.is_empty()) {
                let tag = Tag::new(tag).expect("stage names have no spaces or commas");
                w.write_histogram(h, self.written, now.saturating_sub(self.written), Some(tag))
                    .map_err(|e| anyhow!("{}: {e}", self.path.display()))?;
            }
        }
        self.written = now;
        self.file.write_all(&lines).with_context(|| format!("{}: cannot write the log", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder of the test's own.
    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gentrackd-hlog-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn hist(values: &[u64]) -> Histogram<u64> {
        let mut h = Histogram::new_with_bounds(1, 600_000_000_000, 3).unwrap();
        for &v in values {
            h.record(v).unwrap();
        }
        h
    }

    #[test]
    fn each_start_gets_its_own_file_and_the_oldest_goes() {
        let p = scratch("rotate").join("cam.hlog");
        for run in 0..KEEP + 2 {
            let mut log = HistogramLog::create(&p, "cam").unwrap();
            log.write(&[("e2e", hist(&[1000 + run as u64]))]).unwrap();
        }
        assert!(p.exists());
        for n in 1..=KEEP {
            assert!(numbered(&p, n).exists(), "{n}");
        }
        assert!(!numbered(&p, KEEP + 1).exists());
        // The newest is the current file, the one before it `.1`.
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("#[StartTime:") && text.contains("Tag=e2e,"), "{text}");
    }

    #[test]
    fn intervals_follow_one_another_and_empty_stages_are_left_out() {
        let p = scratch("intervals").join("cam.hlog");
        let mut log = HistogramLog::create(&p, "cam").unwrap();
        log.write(&[("e2e", hist(&[5])), ("step", hist(&[]))]).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        log.write(&[("e2e", hist(&[7, 9])), ("step", hist(&[3]))]).unwrap();
        use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
        let bytes = std::fs::read(&p).unwrap();
        let iv: Vec<_> = IntervalLogIterator::new(&bytes)
            .filter_map(|e| match e.unwrap() {
                LogEntry::Interval(h) => {
                    Some((h.tag().unwrap().as_str().to_string(), h.start_timestamp(), h.duration()))
                }
                _ => None,
            })
            .collect();
        let tags: Vec<_> = iv.iter().map(|(t, ..)| t.as_str()).collect();
        assert_eq!(tags, ["e2e", "e2e", "step"]);
        // The second interval starts where the first ended.
        assert!((iv[1].1.as_secs_f64() - (iv[0].1 + iv[0].2).as_secs_f64()).abs() < 1e-3, "{iv:?}");
        assert!(iv[1].2 >= Duration::from_millis(15));
    }
}
