//! What handing work to another thread costs on this machine: a sender stamps a message and
//! passes it through a crossbeam channel to a thread that sleeps in `recv`, at 30 messages a
//! second like a camera's lists; the receiver records stamp -> wake-up. This is the price of
//! one stage hop in a threaded pipeline, and the reason gentrackd keeps a camera's dependent
//! stages on one thread (bench/README.md).
//!
//! usage: wake [--messages N] [--fps F]

use hdrhistogram::Histogram;
use std::time::{Duration, Instant};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |k: &str| args.iter().position(|a| a == k).and_then(|i| args.get(i + 1)).cloned();
    let n: u32 = get("--messages").map(|v| v.parse().expect("--messages N")).unwrap_or(900);
    let fps: f64 = get("--fps").map(|v| v.parse().expect("--fps F")).unwrap_or(30.0);
    let (tx, rx) = crossbeam::channel::bounded::<Instant>(4);
    let rx = std::thread::spawn(move || {
        let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("bounds");
        while let Ok(sent) = rx.recv() {
            h.record(sent.elapsed().as_nanos().max(1) as u64).expect("in range");
        }
        h
    });
    let period = Duration::from_secs_f64(1.0 / fps);
    let start = Instant::now();
    for k in 0..n {
        if let Some(w) = (start + period * k).checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        tx.send(Instant::now()).expect("receiver alive");
    }
    drop(tx);
    let h = rx.join().expect("receiver");
    let us = |q: f64| h.value_at_quantile(q) as f64 / 1000.0;
    println!("| {n} | {fps} | {:.0} | {:.0} | {:.0} | {:.0} |", us(0.5), us(0.99), us(0.999), h.max() as f64 / 1000.0);
}
