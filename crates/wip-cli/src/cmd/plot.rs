//! `wip plot DIR`: the figures of an existing `wip analyze` output directory, into
//! `DIR/plots/` as PNG and SVG. The strikes come from `strikes.parquet` (by column name) and
//! `summary.json`; the strike windows are read again from the logs named in them, found from the
//! folder and with the channel mapping the analysis recorded (a manifest or channel options
//! override the mapping).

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
    /// A campaign manifest whose channel mappings replace the recorded ones.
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
    let given = flags != wip_telemetry::Channels::default();
    let files = crate::plot::analysis::plot_dir(&a.dir, &|id| {
        if given {
            return Some(flags.clone());
        }
        specs
            .iter()
            .find(|r| r.info.id == id)
            .map(|r| r.channels.clone())
    })?;
    for f in &files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
