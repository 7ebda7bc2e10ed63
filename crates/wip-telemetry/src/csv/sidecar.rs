//! The metadata file beside a CSV: `NAME.csv.meta` holds the `#` lines (free comments and
//! `wip.channel` metadata) that `wip` writes there instead of before the header, so that the
//! CSV itself opens with any reader's defaults (`pandas.read_csv`, `polars.read_csv`).
//!
//! Its lines are exactly the comment lines a CSV may carry before its header (`cat NAME.csv.meta
//! NAME.csv` is the same log in one file). Reading a CSV reads its sidecar first, when there is
//! one; a `wip.channel` line in the CSV itself wins over the sidecar's for the same column.

use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

use crate::core::atomic::{AtomicFile, Staged};
use crate::core::block::Header;
use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

use super::header::CHANNEL_TAG;

/// Largest sidecar read, bytes: metadata, not data.
pub const MAX_SIDECAR_BYTES: u64 = 1 << 20;

/// The sidecar of the CSV at `path`: the same name with `.meta` appended.
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".meta");
    PathBuf::from(s)
}

/// Whether `path` names a sidecar ([`sidecar_path`] of some CSV).
pub fn is_sidecar(path: &Path) -> bool {
    path.to_string_lossy().ends_with(".csv.meta")
}

/// The `#` lines of `path`'s sidecar, without their `#` and the one space after it; none when
/// there is no sidecar (or `path` names no file, such as standard input).
pub(super) fn read_lines(path: &Path) -> Result<Vec<String>> {
    let side = sidecar_path(path);
    if !side.is_file() {
        return Ok(vec![]);
    }
    let file =
        std::fs::File::open(&side).map_err(|e| TelemetryError::io(&side, "cannot open", e))?;
    let mut text = String::new();
    BufReader::new(file)
        .take(MAX_SIDECAR_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| TelemetryError::io(&side, "cannot read", e))?;
    if text.len() as u64 > MAX_SIDECAR_BYTES {
        return Err(TelemetryError::new(
            &side,
            Position::File,
            ErrorKind::Sidecar(format!(
                "longer than {MAX_SIDECAR_BYTES} bytes: a metadata file holds `#` lines only"
            )),
        ));
    }
    let mut out = vec![];
    for (i, l) in text.lines().enumerate() {
        let l = l.trim_end_matches('\r');
        if l.trim().is_empty() {
            continue;
        }
        let Some(c) = l.strip_prefix('#') else {
            return Err(TelemetryError::new(
                &side,
                Position::Line(i as u64 + 1),
                ErrorKind::Sidecar(
                    "not a `#` line: the metadata beside a CSV holds only `# text` and \
                     `# wip.channel: …` lines (move data rows into the CSV itself)"
                        .into(),
                ),
            ));
        };
        out.push(c.strip_prefix(' ').unwrap_or(c).to_string());
    }
    Ok(out)
}

/// The `#` lines `wip` writes for `header`: its comments, then a `wip.channel` line for each
/// channel whose unit, sensor or topic is not what its name alone gives.
pub fn header_lines(header: &Header) -> Vec<String> {
    let mut lines = header.comments.clone();
    for ch in &header.channels {
        if *ch != crate::core::block::Channel::from_column(&ch.name) {
            lines.push(format!(
                "{CHANNEL_TAG} {}; unit={}; sensor={}; topic={}",
                ch.name,
                ch.unit,
                ch.sensor.replace(';', ","),
                ch.topic
            ));
        }
    }
    lines
}

/// Stage the sidecar of the CSV at `path` holding `lines` (each written as `# line`); with no
/// lines, the commit removes a sidecar an earlier write left there, so that it cannot describe
/// the new file.
pub(crate) fn stage(path: &Path, lines: &[String]) -> Result<Staged> {
    let side = sidecar_path(path);
    if lines.is_empty() {
        return Ok(Staged::removal(&side));
    }
    let mut f = AtomicFile::create(&side)?;
    let mut w = f.take();
    for l in lines {
        writeln!(w, "# {l}").map_err(|e| TelemetryError::io(&side, "write failed", e))?;
    }
    f.stage_file(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::block::Channel;

    #[test]
    fn only_what_the_name_does_not_say_is_written() {
        let mut kpa = Channel::from_column("Vent");
        kpa.unit = "kPa".into();
        let h = Header {
            channels: vec![Channel::from_column("p_vent_psig"), kpa],
            period_ns: 1_000_000,
            comments: vec!["rig 2".into()],
        };
        let lines = header_lines(&h);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert_eq!(lines[0], "rig 2");
        assert!(
            lines[1].starts_with("wip.channel: Vent; unit=kPa;"),
            "{}",
            lines[1]
        );
    }

    #[test]
    fn a_data_row_in_the_sidecar_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("a.csv");
        std::fs::write(sidecar_path(&csv), "# ok\n\n0.0,1,2\n").unwrap();
        let e = read_lines(&csv).unwrap_err().to_string();
        assert!(
            e.contains("a.csv.meta:3") && e.contains("not a `#` line"),
            "{e}"
        );
        std::fs::write(sidecar_path(&csv), "# ok\r\n#  two\n").unwrap();
        assert_eq!(read_lines(&csv).unwrap(), vec!["ok", " two"]);
    }
}
