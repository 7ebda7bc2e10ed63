//! The run manifest: a TOML campaign file, one `[[run]]` per drilled hole or test.
//!
//! ```toml
//! [[run]]
//! id = "2a"
//! files = ["logs/2a_*.mcap"]     # globs, relative to the manifest's folder; matched in order
//! simulant = "sandstone"
//! ucs_mpa = 28.75
//! bit_od = "1.41in"              # a length with its unit
//! depth = "58.3mm"               # drilled depth H_d
//! target_po_psig = 100.0
//! [run.channels]                 # optional: channel names and units when they differ from the standard ones
//! vent = { name = "PV", unit = "kPa" }
//! hammer = { name = "PH", unit = "psig" }
//! load = { name = "LC", unit = "lbf" }
//! ```
//!
//! Unknown keys are errors (a misspelt `bit_OD` would otherwise silently drop the MSE).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::Deserialize;

use wip_analyze::run::RunInfo;
use wip_telemetry::units::parse_length_m;
use wip_telemetry::Channels;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
enum Length {
    Text(String),
    Number(f64),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunToml {
    id: String,
    files: Vec<String>,
    simulant: Option<String>,
    ucs_mpa: Option<f64>,
    bit_od: Option<Length>,
    depth: Option<Length>,
    target_po_psig: Option<f64>,
    #[serde(default)]
    channels: Channels,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestToml {
    run: Vec<RunToml>,
}

/// One run to analyse: from the manifest or from the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    pub info: RunInfo,
    pub files: Vec<PathBuf>,
    /// Globs that matched nothing (reported as errors for this run).
    pub unmatched: Vec<String>,
    pub channels: Channels,
}

fn length(v: Option<Length>, what: &str, run: &str, path: &Path) -> Result<Option<f64>> {
    v.map(|l| match l {
        Length::Text(s) => parse_length_m(&s).map_err(anyhow::Error::msg),
        // A bare number could be inches or metres (1.41 read as metres is a 40-fold MSE error).
        Length::Number(x) => {
            bail!("{x}: a length needs its unit, as a string (\"{x}in\", \"{x}mm\" or \"{x}m\")")
        }
    })
    .transpose()
    .with_context(|| format!("{}: run `{run}`: `{what}`", path.display()))
}

/// A physical quantity of a run that must be a finite number above zero (`target_po_psig`,
/// `ucs_mpa`), or absent.
fn positive(v: Option<f64>, what: &str, run: &str, path: &Path) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => bail!(
            "{}: run `{run}`: `{what}` = {x}: must be finite and > 0",
            path.display()
        ),
        _ => Ok(v),
    }
}

/// Most files one glob of a manifest may match.
pub const MAX_GLOB_FILES: usize = 100_000;

/// Whether `p` is a file `wip` writes: an output of `wip analyze` or `wip watch`
/// ([`crate::out::OUTPUTS`]), a CSV's metadata sidecar, an output folder's lock, a figure.
fn written_by_wip(p: &Path) -> bool {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    crate::out::OUTPUTS.contains(&name.as_str())
        || name == crate::out::LOCK
        || wip_telemetry::csv::sidecar::is_sidecar(p)
        || p.parent()
            .and_then(|d| d.file_name())
            .is_some_and(|d| d == "plots")
}

/// Read a manifest; file globs are resolved relative to its folder.
pub fn read(path: &Path) -> Result<Vec<RunSpec>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the manifest", path.display()))?;
    let m: ManifestToml = toml::from_str(&text)
        .with_context(|| format!("{}: not a valid manifest", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut ids = std::collections::BTreeSet::new();
    m.run
        .into_iter()
        .map(|r| {
            if !ids.insert(r.id.clone()) {
                bail!("{}: run id `{}` appears twice", path.display(), r.id);
            }
            let (mut files, mut unmatched) = (Vec::new(), Vec::new());
            for pattern in &r.files {
                let full = dir.join(pattern);
                // The folder is a path, not a pattern: a folder named `camp[1]` must not match
                // `camp1`.
                let pat = if Path::new(pattern).is_absolute() || dir.as_os_str().is_empty() {
                    pattern.clone()
                } else {
                    format!(
                        "{}{}{pattern}",
                        glob::Pattern::escape(&dir.to_string_lossy()),
                        std::path::MAIN_SEPARATOR
                    )
                };
                let mut hits: Vec<PathBuf> = glob::glob(&pat)
                    .with_context(|| {
                        format!("{}: run `{}`: bad glob `{pattern}`", path.display(), r.id)
                    })?
                    .filter_map(Result::ok)
                    .take(MAX_GLOB_FILES + 1)
                    .collect();
                if hits.len() > MAX_GLOB_FILES {
                    bail!(
                        "{}: run `{}`: `{pattern}` matches more than {MAX_GLOB_FILES} files (a symbolic link that points back up the folder tree makes `**` endless): name the files more narrowly",
                        path.display(),
                        r.id
                    );
                }
                // What wip writes is no telemetry: its outputs, their sidecars and locks.
                let (ours, logs): (Vec<PathBuf>, Vec<PathBuf>) =
                    hits.into_iter().partition(|h| written_by_wip(h));
                if !ours.is_empty() {
                    eprintln!(
                        "wip: warning: {}: run `{}`: `{pattern}` matches {} files that wip writes ({}{}): left out",
                        path.display(),
                        r.id,
                        ours.len(),
                        ours.iter().take(3).map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
                        if ours.len() > 3 { ", …" } else { "" }
                    );
                }
                hits = logs;
                hits.sort();
                if hits.is_empty() {
                    unmatched.push(full.to_string_lossy().into_owned());
                }
                files.extend(hits);
            }
            Ok(RunSpec {
                info: RunInfo {
                    bit_od_m: length(r.bit_od, "bit_od", &r.id, path)?,
                    depth_m: length(r.depth, "depth", &r.id, path)?,
                    ucs_mpa: positive(r.ucs_mpa, "ucs_mpa", &r.id, path)?,
                    target_po_psig: positive(r.target_po_psig, "target_po_psig", &r.id, path)?,
                    id: r.id,
                    simulant: r.simulant,
                },
                files,
                unmatched,
                channels: r.channels,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn committed_campaign() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/campaign.toml");
        let runs = read(&p).unwrap();
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[1].info.id, "rock1k");
        assert!((runs[1].info.bit_od_m.unwrap() - 1.41 * 0.0254).abs() < 1e-12);
        assert!((runs[1].info.depth_m.unwrap() - 0.0583).abs() < 1e-12);
        assert_eq!(runs[1].files.len(), 1);
        assert!(runs[0].unmatched.is_empty() && runs[0].info.bit_od_m.is_none());
        assert_eq!(
            runs[0].channels.load.as_ref().unwrap().name.as_deref(),
            Some("f_load_n")
        );
    }

    /// A manifest in a folder whose name is a glob pattern (`camp[1]`) matches its own files,
    /// not those of a folder the pattern matches (`camp1`).
    #[test]
    fn the_manifests_folder_is_a_path_not_a_pattern() {
        let d = tempfile::tempdir().unwrap();
        for dir in ["camp[1]", "camp1"] {
            std::fs::create_dir(d.path().join(dir)).unwrap();
        }
        std::fs::write(d.path().join("camp[1]/a.csv"), "t_s\n").unwrap();
        std::fs::write(d.path().join("camp1/b.csv"), "t_s\n").unwrap();
        let m = d.path().join("camp[1]/m.toml");
        std::fs::write(&m, "[[run]]\nid = \"r\"\nfiles = [\"*.csv\"]\n").unwrap();
        let runs = read(&m).unwrap();
        assert_eq!(runs[0].files, [d.path().join("camp[1]/a.csv")]);
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.toml");
        std::fs::write(
            &p,
            "[[run]]\nid = \"a\"\nfiles = [\"x.csv\"]\nbit_OD = \"1in\"\n",
        )
        .unwrap();
        let e = format!("{:#}", read(&p).unwrap_err());
        assert!(
            e.contains("m.toml: not a valid manifest") && e.contains("bit_OD"),
            "{e}"
        );
        std::fs::write(
            &p,
            "[[run]]\nid = \"a\"\nfiles = [\"x.csv\"]\ndepth = \"3 parsecs\"\n",
        )
        .unwrap();
        let e = format!("{:#}", read(&p).unwrap_err());
        assert!(
            e.contains("run `a`: `depth`") && e.contains("unknown length unit"),
            "{e}"
        );
        for (line, msg) in [
            (
                "target_po_psig = nan",
                "`target_po_psig` = NaN: must be finite and > 0",
            ),
            (
                "target_po_psig = -100.0",
                "`target_po_psig` = -100: must be finite and > 0",
            ),
            ("ucs_mpa = inf", "`ucs_mpa` = inf: must be finite and > 0"),
            ("ucs_mpa = 0.0", "`ucs_mpa` = 0: must be finite and > 0"),
            (
                "bit_od = -inf",
                "`bit_od`: -inf: a length needs its unit, as a string (\"-infin\", \"-infmm\" or \"-infm\")",
            ),
            (
                "bit_od = 1.41",
                "`bit_od`: 1.41: a length needs its unit, as a string (\"1.41in\", \"1.41mm\" or \"1.41m\")",
            ),
        ] {
            std::fs::write(
                &p,
                format!("[[run]]\nid = \"a\"\nfiles = [\"x.csv\"]\n{line}\n"),
            )
            .unwrap();
            let e = format!("{:#}", read(&p).unwrap_err());
            assert_eq!(e, format!("{}: run `a`: {msg}", p.display()), "{line}");
        }
        std::fs::write(&p, "[[run]]\nid = \"a\"\nfiles = [\"missing_*.csv\"]\n").unwrap();
        let runs = read(&p).unwrap();
        assert!(runs[0].files.is_empty() && runs[0].unmatched.len() == 1);
    }
}
