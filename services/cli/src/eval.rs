//! `gentrack eval`: HOTA, DetA, AssA, MOTA, IDF1, IDSW, FP, FN and ATA with TrackEval semantics.

use crate::files;
use anyhow::{anyhow, Result};
use gentrack::eval::{evaluate_sequence, Benchmark};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Ground truth (MOTChallenge gt.txt). The sequence length comes from seqinfo.ini beside
    /// it or one folder up, else from its last frame.
    #[arg(long)]
    gt: PathBuf,
    /// Results (MOTChallenge rows).
    #[arg(long)]
    res: PathBuf,
    /// mot17 (class and distractor preprocessing) or mot15.
    #[arg(long, default_value = "mot17")]
    benchmark: Benchmark,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let gt = files::read_rows(&a.gt, 7)?;
    let res = files::read_rows(&a.res, 6)?;
    let info = files::seqinfo_near(&a.gt)?;
    let length = info.length.unwrap_or_else(|| gt.iter().map(|r| r.frame).max().unwrap_or(0));
    let stats = evaluate_sequence(&gt, &res, length, a.benchmark).map_err(|e| anyhow!("{}: {e}", a.res.display()))?;
    let m = stats.metrics();
    if a.json {
        let j = serde_json::json!({
            "HOTA": m.hota, "DetA": m.deta, "AssA": m.assa, "MOTA": m.mota, "IDF1": m.idf1,
            "IDSW": m.idsw, "FP": m.fp, "FN": m.fn_, "ATA": m.ata
        });
        println!("{j}");
    } else {
        println!(
            "{:>8} {:>8} {:>8} {:>8} {:>8} {:>6} {:>7} {:>7} {:>8}",
            "HOTA", "DetA", "AssA", "MOTA", "IDF1", "IDSW", "FP", "FN", "ATA"
        );
        println!(
            "{:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>6} {:>7} {:>7} {:>8.3}",
            m.hota, m.deta, m.assa, m.mota, m.idf1, m.idsw, m.fp, m.fn_, m.ata
        );
    }
    Ok(())
}
