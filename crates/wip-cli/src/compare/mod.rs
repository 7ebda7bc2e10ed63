//! The comparison of two `wip analyze` output directories, run by run, within stated
//! tolerances (`wip compare`, and `wip analyze --baseline`). For CI: a regression check of the analysis against committed goldens, with a
//! table of what moved, a Markdown job summary and a JUnit report.
//!
//! * The summaries are compared typed: `summary.json`'s runs deserialise into
//!   [`RunSummary`]s, and every field is compared with its tolerance ([`tol`]): a default from
//!   its quantity (which its name states), or `--tol FIELD=VALUE`.
//! * The strike tables (`strikes.csv`) are compared strike by strike ([`diff`]): strikes
//!   matched by `t0_s`, lost, added and re-classified strikes listed with their times, and the
//!   largest per-strike energy change among the matched ones.
//! * `wip analyze --baseline DIR` runs the same comparison on its own outputs
//!   ([`compare_dirs`]).

pub mod diff;
pub mod report;
pub mod tol;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use wip_analyze::run::RunSummary;
use wip_analyze::strikes::{read_strikes_csv, StrikeRow};
use wip_telemetry::atomic::AtomicFile;

pub use tol::TolSpec;

/// Exit code when something moved beyond its tolerance.
pub const BEYOND_TOLERANCE: u8 = 3;

/// The comparison's options, shared by `wip compare` and `wip analyze --baseline`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct CompareOpts {
    /// Tolerance of one field, repeatable: FIELD=N% (relative), FIELD=N with a unit that fits
    /// the field (t_hp_s_mean=0.1ms), a bare N in the field's own unit, `exact` or `ignore`.
    /// FIELD is a summary field, t0_s (strike matching window) or strike_e_j (per-strike
    /// energy).
    #[arg(long = "tol", value_name = "FIELD=VALUE", value_parser = tol::parse_spec)]
    pub tol: Vec<TolSpec>,
    /// Also write the comparison as JUnit XML (one testsuite per run, one testcase per field
    /// group, one failure per field beyond tolerance).
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Also write the comparison as Markdown (for a CI job summary).
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// Compare the baseline's run BASE with the new outputs' run NEW (runs of other ids),
    /// repeatable; the other runs pair by run_id.
    #[arg(long, value_name = "BASE=NEW", value_parser = parse_pair)]
    pub pair: Vec<(String, String)>,
}

fn parse_pair(s: &str) -> std::result::Result<(String, String), String> {
    match s.split_once('=') {
        Some((b, n)) if !b.trim().is_empty() && !n.trim().is_empty() => {
            Ok((b.trim().to_string(), n.trim().to_string()))
        }
        _ => Err(format!(
            "`{s}`: give the two run ids as BASE=NEW (the baseline's run, then the new one)"
        )),
    }
}

impl CompareOpts {
    /// True when any option is given (they mean nothing without a comparison).
    pub fn any(&self) -> bool {
        !self.tol.is_empty()
            || self.junit.is_some()
            || self.markdown.is_some()
            || !self.pair.is_empty()
    }
}

/// What names one file: the canonical folder and the name (the folder as written, made
/// absolute, while it does not exist yet).
pub fn file_key(p: &Path) -> PathBuf {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    match (abs.parent(), abs.file_name()) {
        (Some(dir), Some(name)) => dir.canonicalize().map_or(abs.clone(), |d| d.join(name)),
        _ => abs,
    }
}

/// A report file (`--junit`, `--markdown`) must not be one of the files of the compared
/// folders `dirs`, nor the other report: the message for the usage error.
pub fn report_clash(opts: &CompareOpts, dirs: &[&Path]) -> Option<String> {
    let reports = [("--junit", &opts.junit), ("--markdown", &opts.markdown)];
    for (flag, path) in reports
        .iter()
        .filter_map(|(f, p)| p.as_ref().map(|p| (f, p)))
    {
        let key = file_key(path);
        for dir in dirs {
            if let Some(name) = crate::out::OUTPUTS
                .iter()
                .find(|n| file_key(&dir.join(n)) == key)
            {
                return Some(format!(
                    "{flag} {} is the {name} of {}: the report would overwrite it (write it elsewhere)",
                    path.display(),
                    dir.display()
                ));
            }
        }
    }
    if let (Some(j), Some(m)) = (&opts.junit, &opts.markdown) {
        if file_key(j) == file_key(m) {
            return Some(format!(
                "--junit and --markdown both name {}: give two files",
                j.display()
            ));
        }
    }
    None
}

/// 0, or [`BEYOND_TOLERANCE`].
pub fn exit_code(beyond: bool) -> ExitCode {
    if beyond {
        ExitCode::from(BEYOND_TOLERANCE)
    } else {
        ExitCode::SUCCESS
    }
}

/// The typed runs of an output directory's `summary.json`.
fn read_summaries(dir: &Path) -> Result<Vec<RunSummary>> {
    crate::out::summary::read_runs(&dir.join("summary.json"))
}

fn read_strikes(dir: &Path) -> Result<Vec<StrikeRow>> {
    let path = dir.join("strikes.csv");
    if std::fs::metadata(&path).is_ok_and(|m| !m.is_file()) {
        bail!(
            "{}: not a regular file (a strike table is one)",
            path.display()
        );
    }
    Ok(read_strikes_csv(&path)?)
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    use std::io::Write;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    let mut f = AtomicFile::create(path)?;
    let mut w = f.take();
    w.write_all(text.as_bytes())
        .with_context(|| format!("{}: write failed", path.display()))?;
    f.commit_file(w)?;
    Ok(())
}

/// Compare `new` against `baseline`: the table on stdout, the verdict on stderr (unless
/// `quiet`), the JUnit and Markdown files if asked. True when something is beyond tolerance.
/// An input that cannot be read is an error naming the file.
pub fn compare_dirs(baseline: &Path, new: &Path, opts: &CompareOpts, quiet: bool) -> Result<bool> {
    let (bs, ns) = (read_summaries(baseline)?, read_summaries(new)?);
    let (bk, nk) = (read_strikes(baseline)?, read_strikes(new)?);
    let tols = tol::Tolerances::new(&opts.tol);
    for (b, n) in &opts.pair {
        for (id, runs, side, dir) in [(b, &bs, "baseline", baseline), (n, &ns, "new outputs", new)]
        {
            if !runs.iter().any(|r| &r.run_id == id) {
                let ids: Vec<&str> = runs.iter().map(|r| r.run_id.as_str()).collect();
                bail!(
                    "--pair {b}={n}: the {side} ({}) have no run `{id}` (their runs: {})",
                    dir.display(),
                    ids.join(", ")
                );
            }
        }
    }
    let r = diff::compare(&bs, &bk, &ns, &nk, &tols, &opts.pair);
    let (bname, nname) = (baseline.display().to_string(), new.display().to_string());
    if let Some(p) = &opts.junit {
        write_atomic(p, &report::junit(&r, &bname, &nname))?;
    }
    if let Some(p) = &opts.markdown {
        write_atomic(p, &report::markdown(&r, &bname, &nname))?;
    }
    print!("{}", report::table(&r));
    if !quiet {
        eprintln!("wip compare: {bname} -> {nname}: {}", report::verdict(&r));
        let (b, n) = (
            r.unpaired(diff::Presence::BaselineOnly),
            r.unpaired(diff::Presence::NewOnly),
        );
        if !b.is_empty() || !n.is_empty() {
            let list = |v: &[&str]| {
                if v.is_empty() {
                    "none".to_string()
                } else {
                    v.join(", ")
                }
            };
            let hint = match (b.first(), n.first()) {
                (Some(x), Some(y)) => {
                    format!("; --pair {x}={y} compares two runs of different ids")
                }
                _ => String::new(),
            };
            eprintln!(
                "wip compare: runs pair by run_id, and these paired with none: in the baseline {}, in the new outputs {}{hint}",
                list(&b),
                list(&n)
            );
        }
    }
    Ok(r.n_diffs() > 0)
}
