//! The daemon's configuration file (TOML), read in two stages: raw serde structs that refuse
//! unknown keys, then validated [`DaemonConfig`]s. `deploy/gentrackd.toml` documents every key
//! with its default.

use crate::{ConfigError, DaemonConfig};
use gentrack::Params;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    iox_prefix: Option<String>,
    stats_interval_ms: Option<u64>,
    histogram_log_dir: Option<PathBuf>,
    histogram_interval_s: Option<u64>,
    #[serde(default)]
    camera: Vec<RawCamera>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    name: String,
    variant: Option<String>,
    seed: Option<u64>,
    threads: Option<usize>,
    frames: Option<bool>,
    frame_wait_ms: Option<u64>,
    max_detections: Option<usize>,
    max_pending: Option<usize>,
    spin_us: Option<u64>,
    pipeline: Option<bool>,
    #[serde(default)]
    params: BTreeMap<String, toml::Value>,
}

/// Reads and validates a configuration file: one [`DaemonConfig`] per `[[camera]]`.
/// `prefix_override` (from the command line or environment) wins over the file's `iox_prefix`.
pub fn load(path: &Path, prefix_override: Option<String>) -> Result<Vec<DaemonConfig>, ConfigError> {
    let file = |message: String| ConfigError::File { path: path.display().to_string(), message };
    let text = std::fs::read_to_string(path).map_err(|e| file(format!("cannot read: {e}")))?;
    parse(&text, prefix_override).map_err(|e| file(e.to_string()))
}

/// [`load`] on text. Every value goes through [`DaemonConfig::validate`], the same check as
/// the command line's.
pub fn parse(text: &str, prefix_override: Option<String>) -> Result<Vec<DaemonConfig>, ConfigError> {
    let invalid = ConfigError::Invalid;
    let raw: RawFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
    if raw.camera.is_empty() {
        return Err(invalid("no [[camera]] section".into()));
    }
    let prefix = prefix_override.or(raw.iox_prefix).unwrap_or_else(|| gentrack_wire::prefix_from(None));
    let stats = Duration::from_millis(raw.stats_interval_ms.unwrap_or(1000));
    let mut out: Vec<DaemonConfig> = Vec::new();
    for c in raw.camera {
        let at = |m: String| invalid(format!("camera {:?}: {m}", c.name));
        gentrack_wire::check_camera(&c.name)?;
        if out.iter().any(|o| o.camera == c.name) {
            return Err(at("appears twice".into()));
        }
        let mut d = DaemonConfig::new(&c.name);
        d.iox_prefix = prefix.clone();
        d.stats_interval = stats;
        if let Some(v) = c.variant {
            d.variant = v.parse().map_err(|e: gentrack::UnknownChoice| at(e.to_string()))?;
        }
        d.seed = c.seed.unwrap_or(0);
        d.threads = c.threads.unwrap_or(1);
        let frames = c.frames.unwrap_or(false);
        if !frames && c.frame_wait_ms.is_some_and(|w| w > 0) {
            return Err(at("frame_wait_ms is set but frames = false".into()));
        }
        let wait = c.frame_wait_ms.unwrap_or(if frames { 50 } else { 0 });
        d.frame_wait = Duration::from_millis(wait.min(u32::MAX as u64));
        if wait > u32::MAX as u64 {
            return Err(at(format!("frame_wait_ms = {wait} is not in 0..=10000")));
        }
        d.spin = Duration::from_micros(c.spin_us.unwrap_or(0).min(u32::MAX as u64));
        d.pipeline = c.pipeline.unwrap_or(false);
        d.max_detections = c.max_detections.unwrap_or(gentrack_wire::MAX_DETECTIONS);
        d.max_pending = c.max_pending.unwrap_or(d.max_pending);
        let mut p = Params::for_variant(d.variant);
        let mut values = Vec::new();
        flatten("", &c.params, &mut values);
        for (k, v) in values {
            let text = match v {
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Float(f) => f.to_string(),
                other => return Err(at(format!("params.{k}: {other} is not a number"))),
            };
            p.set(&k, &text).map_err(|e| at(format!("params: {e}")))?;
        }
        d.params = p;
        d.histogram_log = raw.histogram_log_dir.as_ref().map(|dir| dir.join(format!("{}.hlog", c.name)));
        d.histogram_interval = Duration::from_secs(raw.histogram_interval_s.unwrap_or(60));
        out.push(d);
    }
    crate::validate_all(&out)?;
    Ok(out)
}

/// The values of a `[camera.params]` table with their dotted names (`pso.particles`), whether
/// written as `pso.particles = 8` or as a `[camera.params.pso]` table.
fn flatten<'a>(
    prefix: &str,
    table: impl IntoIterator<Item = (&'a String, &'a toml::Value)>,
    out: &mut Vec<(String, toml::Value)>,
) {
    for (k, v) in table {
        let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(t) => flatten(&name, t, out),
            _ => out.push((name, v.clone())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_file_parses() {
        let c = parse(
            r#"
            iox_prefix = "t_"
            stats_interval_ms = 500
            [[camera]]
            name = "cam0"
            variant = "strengthen"
            seed = 4
            frames = true
            frame_wait_ms = 30
            params = { weak.max_age = 45, pso = { eta = 0.6 } }
            [[camera]]
            name = "barn-1"
            pipeline = true
            "#,
            None,
        )
        .unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(
            (c[0].camera.as_str(), c[0].variant, c[0].seed, c[0].frame_wait),
            ("cam0", gentrack::Variant::Strengthen, 4, Duration::from_millis(30))
        );
        assert_eq!((c[0].params.weak.max_age, c[0].params.pso.eta), (45, 0.6));
        assert_eq!(c[1].variant, gentrack::Variant::Super);
        assert_eq!(c[1].iox_prefix, "t_");
        assert!(!c[0].pipeline && c[1].pipeline);
    }

    #[test]
    fn bad_files_are_refused_with_reasons() {
        let cases = [
            ("[[camera]]\nname = \"a\"\ncolour = 1\n", "unknown field"),
            ("[[camera]]\nname = \"a\"\nvariant = \"fast\"\n", "unknown variant"),
            ("[[camera]]\nname = \"a\"\nparams = { pso.eta = 3.0 }\n", "pso.eta"),
            (
                "[[camera]]\nname = \"a\"\n[camera.params.pso]\neta = 3.0\n",
                "params: parameter `pso.eta`: 3 is not in (0, 1)",
            ),
            ("[[camera]]\nname = \"a\"\nparams = { eta = 0.5 }\n", "unknown parameter 'eta'"),
            ("[[camera]]\nname = \"a\"\nparams = { pso.eta = \"x\" }\n", "is not a number"),
            ("[[camera]]\nname = \"a\"\nparams = { wobble = 1 }\n", "unknown parameter"),
            ("[[camera]]\nname = \"a\"\n[[camera]]\nname = \"a\"\n", "twice"),
            ("[[camera]]\nname = \"a b\"\n", "camera name"),
            (&format!("[[camera]]\nname = \"{}\"\n", "c".repeat(300)), "longer than 64"),
            ("[[camera]]\nname = \"Barn\"\n[[camera]]\nname = \"barn\"\n", "differ only by case"),
            ("iox_prefix = \"a/b\"\n[[camera]]\nname = \"a\"\n", "iceoryx2 prefix"),
            ("iox_prefix = \"\"\n[[camera]]\nname = \"a\"\n", "is empty"),
            (&format!("iox_prefix = \"{}\"\n[[camera]]\nname = \"a\"\n", "p".repeat(300)), "longer than 64"),
            ("[[camera]]\nname = \"a\"\nthreads = 100000\n", "threads"),
            ("[[camera]]\nname = \"a\"\nframes = true\nframe_wait_ms = 99999999999\n", "frame_wait_ms"),
            ("[[camera]]\nname = \"a\"\nmax_pending = 0\n", "max_pending"),
            ("[[camera]]\nname = \"a\"\nframe_wait_ms = 5\n", "frames = false"),
            ("stats_interval_ms = 1\n[[camera]]\nname = \"a\"\n", "stats_interval_ms"),
            ("iox_prefix = \"x\"\n", "no [[camera]]"),
            ("[[camera]]\nname = \"a\"\npipeline = true\nspin_us = 500\n", "pipeline = true"),
            ("[[camera]\n", "expected"),
        ];
        for (text, want) in cases {
            let e = parse(text, None).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
