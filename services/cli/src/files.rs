//! File reading shared by the subcommands: errors name the file and line.

use anyhow::{anyhow, Context, Result};
use gentrack::mot::{self, ParseError, Row};
use gentrack::tracker::Detection;
use std::path::{Path, PathBuf};

pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))
}

fn at(path: &Path, e: ParseError) -> anyhow::Error {
    anyhow!("{}:{}: {}", path.display(), e.line, e.message)
}

pub fn read_detections(path: &Path) -> Result<Vec<Vec<Detection>>> {
    mot::parse_detections(&read_text(path)?).map_err(|e| at(path, e))
}

pub fn read_rows(path: &Path, min_cols: usize) -> Result<Vec<Row>> {
    mot::parse_rows(&read_text(path)?, min_cols).map_err(|e| at(path, e))
}

/// `seqinfo.ini` fields we use.
#[derive(Debug, Default, Clone, Copy)]
pub struct SeqInfo {
    pub length: Option<u64>,
    pub width: Option<f64>,
    pub height: Option<f64>,
}

/// Reads `seqinfo.ini` beside `file` or one folder up, if there is one.
pub fn seqinfo_near(file: &Path) -> Result<SeqInfo> {
    let dir = file.parent().unwrap_or(Path::new("."));
    let cands: Vec<PathBuf> =
        [dir.join("seqinfo.ini"), dir.parent().map(|p| p.join("seqinfo.ini")).unwrap_or_default()].into();
    let Some(p) = cands.into_iter().find(|p| p.is_file()) else {
        return Ok(SeqInfo::default());
    };
    let text = read_text(&p)?;
    let mut s = SeqInfo::default();
    for (k, line) in text.lines().enumerate() {
        let Some((key, val)) = line.split_once('=') else {
            continue;
        };
        let val = val.trim();
        let bad = || anyhow!("{}:{}: '{}' is not a number", p.display(), k + 1, val);
        match key.trim() {
            "seqLength" => s.length = Some(val.parse().map_err(|_| bad())?),
            "imWidth" => s.width = Some(val.parse().map_err(|_| bad())?),
            "imHeight" => s.height = Some(val.parse().map_err(|_| bad())?),
            _ => {}
        }
    }
    Ok(s)
}
