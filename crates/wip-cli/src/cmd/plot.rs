//! `wip plot DIR`: the figures of an existing `wip analyze` output directory, into
//! `DIR/plots/` as PNG and SVG. The strikes come from `strikes.parquet` (by column name) and
//! `summary.json`; the strike windows are read again from the logs named in them: give the
//! channel mapping if the logs do not use the standard names.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::manifest;
use super::options::ChannelArgs;

/// Draw the figures of a `wip analyze` output directory (PNG and SVG, into DIR/plots).
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  wip plot results\n  wip plot results --manifest testdata/campaign.toml\n  wip plot results --vent PV --hammer PH"
)]
pub struct Args {
    /// The output directory of `wip analyze`.
    dir: PathBuf,
    /// The campaign manifest the directory came from (for its channel mappings).
    #[arg(long, value_name = "TOML")]
    manifest: Option<PathBuf>,
    #[command(flatten)]
    channels: ChannelArgs,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let specs = match &a.manifest {
        Some(m) => manifest::read(m)?,
        None => vec![],
    };
    let flags = a.channels.channels();
    let files = crate::plot::analysis::plot_dir(&a.dir, &|id| {
        specs
            .iter()
            .find(|r| r.info.id == id)
            .map_or_else(|| flags.clone(), |r| r.channels.clone())
    })?;
    for f in &files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
