//! MOTChallenge text formats: detections (det.txt or the `Frame,X_UL,Y_UL,W,H,PDET` CSV),
//! ground truth, and results. Parsers take text and report errors by line; no IO here.

use crate::geometry::Bbox;
use crate::tracker::{Detection, TrackOutput};
use std::fmt;

/// A parse error at a 1-based line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

/// One row of a MOT file: detections, ground truth or results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Frame number (from 1).
    pub frame: u64,
    /// Object id (-1 for detections).
    pub id: i64,
    /// Box as written: top-left x, y, width, height (kept exact for the evaluator).
    pub tlwh: [f64; 4],
    /// Column 7: confidence for detections and results, the "consider" flag for ground truth.
    pub conf: f64,
    /// Column 8: class (-1 when absent).
    pub class: i32,
    /// Column 9: visibility (-1 when absent).
    pub visibility: f64,
}

fn split(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

fn num(field: &str, what: &str, line: usize) -> Result<f64, ParseError> {
    let v: f64 =
        field.parse().map_err(|_| ParseError { line, message: format!("{what} '{field}' is not a number") })?;
    if !v.is_finite() {
        return Err(ParseError { line, message: format!("{what} '{field}' is not finite") });
    }
    Ok(v)
}

fn frame_of(field: &str, line: usize) -> Result<u64, ParseError> {
    let v = num(field, "frame", line)?;
    if v < 1.0 || v.fract() != 0.0 || v > 1e12 {
        return Err(ParseError { line, message: format!("frame '{field}' is not a whole number >= 1") });
    }
    Ok(v as u64)
}

impl Row {
    /// The box in centre form.
    pub fn bbox(&self) -> Bbox {
        Bbox::from_tlwh(self.tlwh[0], self.tlwh[1], self.tlwh[2], self.tlwh[3])
    }
}

/// Parses MOT rows `frame,id,x,y,w,h[,conf[,class[,vis]]]` (comma or whitespace separated).
/// `min_cols` is the number of columns a row must have.
pub fn parse_rows(text: &str, min_cols: usize) -> Result<Vec<Row>, ParseError> {
    let mut rows = Vec::new();
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let l = raw.trim();
        if l.is_empty() {
            continue;
        }
        let f = split(l);
        if f.len() < min_cols {
            return Err(ParseError {
                line,
                message: format!("expected at least {min_cols} columns, found {}", f.len()),
            });
        }
        let frame = frame_of(f[0], line)?;
        let idf = num(f[1], "id", line)?;
        if idf.fract() != 0.0 {
            return Err(ParseError { line, message: format!("id '{}' is not a whole number", f[1]) });
        }
        let (x, y, w, h) =
            (num(f[2], "x", line)?, num(f[3], "y", line)?, num(f[4], "width", line)?, num(f[5], "height", line)?);
        let conf = if f.len() > 6 { num(f[6], "confidence", line)? } else { 1.0 };
        let class = if f.len() > 7 { num(f[7], "class", line)? as i32 } else { -1 };
        let visibility = if f.len() > 8 { num(f[8], "visibility", line)? } else { -1.0 };
        rows.push(Row { frame, id: idf as i64, tlwh: [x, y, w, h], conf, class, visibility });
    }
    Ok(rows)
}

/// Detections by frame: index 0 holds frame 1. Reads MOT det.txt (`frame,id,x,y,w,h,score,...`)
/// or the CSV with header `Frame,X_UL,Y_UL,W,H,PDET`, told apart by the first line. A class
/// column (the 8th of det.txt, or a 7th `Class` column of the CSV) passes through; otherwise the
/// class is 1. Rows with a non-positive size are kept here so the tracker can count them as rejected.
pub fn parse_detections(text: &str) -> Result<Vec<Vec<Detection>>, ParseError> {
    let first = text.lines().enumerate().find(|(_, l)| !l.trim().is_empty());
    let Some((hline, header)) = first else {
        return Ok(Vec::new());
    };
    let is_csv = header.trim_start().starts_with(|c: char| c.is_ascii_alphabetic());
    let mut frames: Vec<Vec<Detection>> = Vec::new();
    let mut push = |frame: u64, d: Detection| {
        let i = (frame - 1) as usize;
        if frames.len() <= i {
            frames.resize(i + 1, Vec::new());
        }
        frames[i].push(d);
    };
    if is_csv {
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
        let want = ["frame", "x_ul", "y_ul", "w", "h", "pdet"];
        if cols.len() < 6 || cols[..6] != want {
            return Err(ParseError {
                line: hline + 1,
                message: format!("unknown header '{}', expected Frame,X_UL,Y_UL,W,H,PDET", header.trim()),
            });
        }
        let class_col = cols.iter().position(|c| c == "class");
        for (k, raw) in text.lines().enumerate().skip(hline + 1) {
            let line = k + 1;
            let l = raw.trim();
            if l.is_empty() {
                continue;
            }
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() < 6 {
                return Err(ParseError { line, message: format!("expected 6 columns, found {}", f.len()) });
            }
            let frame = frame_of(f[0], line)?;
            let (x, y, w, h) =
                (num(f[1], "X_UL", line)?, num(f[2], "Y_UL", line)?, num(f[3], "W", line)?, num(f[4], "H", line)?);
            let score = num(f[5], "PDET", line)?;
            let class_id = match class_col.and_then(|c| f.get(c)) {
                Some(c) => num(c, "class", line)? as i32,
                None => 1,
            };
            push(frame, Detection { bbox: Bbox::from_tlwh(x, y, w, h), score, class_id });
        }
    } else {
        for r in parse_rows(text, 7)? {
            let class_id = if r.class >= 0 { r.class } else { 1 };
            push(r.frame, Detection { bbox: r.bbox(), score: r.conf, class_id });
        }
    }
    Ok(frames)
}

/// Formats one frame's tracks as MOTChallenge result rows `frame,id,x,y,w,h,score,-1,-1,-1`.
pub fn format_results(frame: u64, tracks: &[TrackOutput], out: &mut String) {
    for t in tracks {
        format_row(frame, t.id, t.bbox.to_tlwh(), t.score, out);
    }
}

/// One MOTChallenge result row from a top-left box.
pub fn format_row(frame: u64, id: u64, tlwh: [f64; 4], score: f64, out: &mut String) {
    use std::fmt::Write;
    let [x, y, w, h] = tlwh;
    let _ = writeln!(out, "{frame},{id},{x:.2},{y:.2},{w:.2},{h:.2},{score:.4},-1,-1,-1");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_both_detection_formats() {
        let csv = "Frame,X_UL,Y_UL,W,H,PDET\n1,10,20,30,40,0.9\n3,1,2,3,4,0.5\n";
        let d = parse_detections(csv).unwrap();
        assert_eq!(d.len(), 3);
        assert_eq!(d[0][0].bbox.to_tlwh(), [10.0, 20.0, 30.0, 40.0]);
        assert!(d[1].is_empty());
        let mot = "1,-1,10,20,30,40,0.9,-1,-1,-1\n2,-1,10,20,30,40,0.8,-1,-1,-1\n";
        let d = parse_detections(mot).unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d[1][0].score, 0.8);
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse_detections("Frame,X_UL,Y_UL,W,H,PDET\n1,10,20,30,40,0.9\n2,a,2,3,4,0.5\n").unwrap_err();
        assert_eq!(e.line, 3);
        assert!(e.message.contains("X_UL"));
        let e = parse_rows("1,1,0,0,1,1,1\n0,1,0,0,1,1,1\n", 6).unwrap_err();
        assert_eq!(e.line, 2);
        let e = parse_rows("1,1,0,0\n", 6).unwrap_err();
        assert!(e.message.contains("columns"));
        let e = parse_detections("Foo,Bar\n").unwrap_err();
        assert_eq!(e.line, 1);
        assert!(parse_rows("1,1,nan,0,1,1\n", 6).is_err());
    }
}
