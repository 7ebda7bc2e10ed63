//! Helpers shared by the CLI's integration tests.
#![allow(dead_code)] // each test binary uses a part of them

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The committed rock log's data lines (header first), without the comment preamble.
pub fn rock_lines() -> Vec<String> {
    std::fs::read_to_string(root().join("testdata/rock1k.csv"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(String::from)
        .collect()
}

/// What `wip analyze` did: exit code, stderr, the rows of `strikes.csv` and `summary.json`
/// (empty and null when they were not written).
pub struct Outcome {
    pub code: Option<i32>,
    pub stderr: String,
    pub strikes: Vec<Vec<String>>,
    pub summary: serde_json::Value,
}

/// `wip analyze ARGS --out DIR/out --quiet`, run in `dir`.
pub fn analyze_in(dir: &Path, args: &[&str]) -> Outcome {
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(dir)
        .arg("analyze")
        .args(args)
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    let strikes = wip_telemetry::table::CsvTable::read(&out.join("strikes.csv"))
        .map(|t| t.rows)
        .unwrap_or_default();
    let summary = std::fs::read_to_string(out.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(serde_json::Value::Null);
    Outcome {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        strikes,
        summary,
    }
}

/// Analyse one file made of `lines` (joined with newlines).
pub fn analyze_lines(name: &str, lines: &[String], extra: &[&str]) -> Outcome {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join(name), lines.join("\n") + "\n").unwrap();
    let mut args = vec![name];
    args.extend_from_slice(extra);
    analyze_in(d.path(), &args)
}

/// A count of the first run's summary (`n_total`, `n_norm`, ...), -1 without one.
pub fn n(o: &Outcome, key: &str) -> i64 {
    o.summary["runs"][0][key].as_i64().unwrap_or(-1)
}

/// An MCAP file of one channel on `/wip/vent_pressure` carrying one message `data`, with the
/// given profile, schema (name, encoding) and message encoding: the foreign files `wip` refuses.
pub fn one_message_mcap(
    path: &Path,
    profile: &str,
    schema: (&str, &str),
    encoding: &str,
    data: &[u8],
) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile(profile)
        .create(f)
        .unwrap();
    let s = w.add_schema(schema.0, schema.1, b"{}").unwrap();
    let ch = w
        .add_channel(s, "/wip/vent_pressure", encoding, &Default::default())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        data,
    )
    .unwrap();
    w.finish().unwrap();
}
