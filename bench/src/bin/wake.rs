//! What handing work to another thread costs on this machine: a sender stamps a message and
//! passes it through a crossbeam channel to a thread that sleeps in `recv`, at 30 messages a
//! second like a camera's lists; the receiver records stamp -> wake-up. This is the price of
//! one stage hop in a threaded pipeline, and the reason gentrackd keeps a camera's dependent
//! stages on one thread (bench/README.md).
//!
//! usage: wake [--messages N] [--fps F]

use hdrhistogram::Histogram;
use std::time::{Duration, Instant};

#[derive(clap::Parser)]
#[command(about = "Stamp -> wake-up of a thread sleeping in a crossbeam channel's recv")]
struct Args {
    /// Messages to send.
    #[arg(long, default_value_t = 900)]
    messages: u32,
    /// Messages per second.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
}

fn main() {
    let a = <Args as clap::Parser>::parse();
    let (n, fps) = (a.messages, a.fps);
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
