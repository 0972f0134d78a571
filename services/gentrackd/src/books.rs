//! One camera's counters and latency histograms, written by its stages and read for the stats
//! snapshots. Behind a mutex, so the stages may run on one thread or on several.

use crate::{validate, LatencyTotals, RunSummary};
use gentrack_wire as wire;
use hdrhistogram::Histogram;
use std::time::Instant;

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 600_000_000_000, 3).expect("histogram bounds")
}

fn totals(h: &Histogram<u64>) -> LatencyTotals {
    let q = |x: f64| h.value_at_quantile(x) as f64 / 1000.0;
    LatencyTotals { p50_us: q(0.5), p99_us: q(0.99), p999_us: q(0.999), max_us: h.max() as f64 / 1000.0 }
}

fn summary(h: &Histogram<u64>) -> wire::LatencySummary {
    let us = |v: u64| v as f32 / 1000.0;
    wire::LatencySummary {
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
    }
}

/// A histogram of each stage, in nanoseconds.
struct Stages {
    ingest: Histogram<u64>,
    queue: Histogram<u64>,
    step: Histogram<u64>,
    prepare: Histogram<u64>,
    full: Histogram<u64>,
    publish: Histogram<u64>,
    e2e: Histogram<u64>,
}

impl Stages {
    fn new() -> Self {
        Stages {
            ingest: hist(),
            queue: hist(),
            step: hist(),
            prepare: hist(),
            full: hist(),
            publish: hist(),
            e2e: hist(),
        }
    }

    /// Each stage with its interval-log tag.
    fn tagged(self) -> Vec<(&'static str, Histogram<u64>)> {
        vec![
            ("ingest", self.ingest),
            ("queue", self.queue),
            ("prepare", self.prepare),
            ("step", self.step),
            ("full_step", self.full),
            ("publish", self.publish),
            ("e2e", self.e2e),
        ]
    }
}

/// Records `ns` (at least 1) in `stage` of both the whole run and the log's interval.
macro_rules! record {
    ($books:expr, $stage:ident, $ns:expr) => {{
        let ns = ($ns).max(1);
        $books.all.$stage.record(ns).ok();
        $books.window.$stage.record(ns).ok();
    }};
}

/// Counters, whole-run histograms, the histograms of the interval log's current interval and
/// those of the current stats interval.
pub(crate) struct Books {
    pub sum: RunSummary,
    pub rej: validate::Rejections,
    all: Stages,
    window: Stages,
    ingest: Histogram<u64>,
    step: Histogram<u64>,
    e2e: Histogram<u64>,
    since: Instant,
    frames_at: u64,
    /// Detection lists taken off the wire.
    pub received: u64,
    /// The last list tracked and its stream's epoch.
    pub last_frame_id: u64,
    pub epoch: u64,
    /// The daemon's track-list publisher, announced in every snapshot.
    pub tracks_publisher: u128,
}

impl Books {
    pub fn new(dead_nodes_cleaned: u64, tracks_publisher: u128) -> Self {
        Books {
            sum: RunSummary { dead_nodes_cleaned, ..Default::default() },
            rej: Default::default(),
            all: Stages::new(),
            window: Stages::new(),
            ingest: hist(),
            step: hist(),
            e2e: hist(),
            since: Instant::now(),
            frames_at: 0,
            received: 0,
            last_frame_id: 0,
            epoch: wire::realtime_ns(),
            tracks_publisher,
        }
    }

    /// Capture stamp to the daemon holding the list.
    pub fn ingest(&mut self, ns: u64) {
        self.ingest.record(ns.max(1)).ok();
        record!(self, ingest, ns);
    }

    /// A list tracked: held -> step start (`queue`), the step on the latency path, and the
    /// whole step with its stage run ahead (`full`).
    pub fn tracked(&mut self, queue_ns: u64, step_ns: u64, full_ns: u64) {
        self.sum.frames = self.sum.frames.saturating_add(1);
        record!(self, queue, queue_ns);
        self.step.record(step_ns.max(1)).ok();
        record!(self, step, step_ns);
        record!(self, full, full_ns);
    }

    /// The stage run ahead of a list.
    pub fn prepared(&mut self, ns: u64) {
        record!(self, prepare, ns);
    }

    /// A track list sent: step end -> sent (`publish_ns`) and capture -> sent (`e2e_ns`).
    pub fn published(&mut self, publish_ns: u64, e2e_ns: u64) {
        self.sum.published = self.sum.published.saturating_add(1);
        record!(self, publish, publish_ns);
        self.e2e.record(e2e_ns.max(1)).ok();
        record!(self, e2e, e2e_ns);
    }

    /// The snapshot of the interval since the last one; starts the next interval.
    pub fn snapshot(&mut self) -> wire::StatsSnapshot {
        let dt = self.since.elapsed().as_secs_f64().max(1e-9);
        let fps = (self.sum.frames - self.frames_at) as f64 / dt;
        let snap = wire::StatsSnapshot {
            taken_ns: wire::monotonic_ns(),
            frames: self.sum.frames,
            fps: fps as f32,
            frames_missing: self.sum.frames_missing.min(u32::MAX as u64) as u32,
            dropped: self.rej.lists_lost(),
            rejected_detections: self.rej.detections(),
            ingest: summary(&self.ingest),
            step: summary(&self.step),
            end_to_end: summary(&self.e2e),
            rejections: self.rej,
            dead_nodes_cleaned: self.sum.dead_nodes_cleaned,
            received: self.received,
            last_frame_id: self.last_frame_id,
            stream_epoch: self.epoch,
            tracks_publisher: wire::StatsSnapshot::split_id(self.tracks_publisher),
        };
        self.ingest.reset();
        self.step.reset();
        self.e2e.reset();
        self.since = Instant::now();
        self.frames_at = self.sum.frames;
        snap
    }

    /// The interval log's histograms since the last call; starts the next interval.
    pub fn take_window(&mut self) -> Vec<(&'static str, Histogram<u64>)> {
        std::mem::replace(&mut self.window, Stages::new()).tagged()
    }

    /// The run's totals, and the interval log's last interval.
    pub fn finish(self) -> (RunSummary, Vec<(&'static str, Histogram<u64>)>) {
        let mut sum = self.sum;
        let a = &self.all;
        sum.end_to_end = totals(&a.e2e);
        sum.ingest = totals(&a.ingest);
        sum.queue = totals(&a.queue);
        sum.step = totals(&a.step);
        sum.prepare = totals(&a.prepare);
        sum.full_step = totals(&a.full);
        sum.publish = totals(&a.publish);
        sum.rejections = self.rej;
        sum.rejected = sum.rejected.saturating_add(self.rej.detections());
        sum.received = self.received;
        (sum, self.window.tagged())
    }
}
