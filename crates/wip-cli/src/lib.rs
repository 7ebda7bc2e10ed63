//! The `wip` command as a library: the command line ([`Cli`]), its subcommands ([`cmd`]), the
//! output tables ([`out`]) and figures ([`plot`]). The binary (`main.rs`) parses the command
//! line and calls [`run`]; the fuzz harness (`crates/wip-fuzz`) calls the same code.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod cmd;
pub mod compare;
pub mod out;
pub mod plot;

/// Pneumatic percussive drill telemetry and model (JPL WiP drill).
#[derive(Debug, Parser)]
#[command(name = "wip", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the drill's reduced-order model: one strike, a parameter sweep, the paper's
    /// reproduction table, or N cycles of synthetic telemetry with truth.
    Simulate(cmd::simulate::Args),
    /// Convert telemetry (CSV, MCAP, TDMS or LVM) to CSV or MCAP (wip.telemetry profile).
    Convert(cmd::convert::Args),
    /// Read telemetry files and report channels, rate, gaps, dropouts, throughput.
    Inspect(cmd::inspect::Args),
    /// Find every strike in telemetry files or a campaign, reconstruct its energy, and write
    /// per-strike tables and per-run summaries (MSE).
    Analyze(cmd::analyze::Args),
    /// Fit the hammer's viscous friction c2 (and the hammer gauge's zero and gain) from the
    /// hammer's returns after its strikes, or c2 from load-cell logs (tab:ErrorStatistics layout).
    Calibrate(cmd::calibrate::Args),
    /// Draw the figures of a `wip analyze` output directory (PNG and SVG).
    Plot(cmd::plot::Args),
    /// Compare two `wip analyze` output directories run by run, within stated tolerances
    /// (CI regression check: table, Markdown, JUnit XML; exit 3 when beyond tolerance).
    Compare(cmd::compare::Args),
    /// Mechanical specific energy calculator (eq:MSE), penetration per impact and ROP.
    Mse(cmd::mse::Args),
    /// Follow a live source (CSV on stdin, or a CSV or MCAP file being written) and print each
    /// strike as it happens, with warnings and a status line.
    Watch(cmd::watch::Args),
}

/// Run one parsed command line; the exit code of a command that succeeded, or its error.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Convert(args) => cmd::convert::run(args),
        Command::Inspect(args) => cmd::inspect::run(args),
        Command::Mse(args) => cmd::mse::run(args),
        Command::Analyze(args) => cmd::analyze::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Plot(args) => cmd::plot::run(args),
        Command::Compare(args) => cmd::compare::run(args),
        Command::Watch(args) => cmd::watch::run(args),
    }
}

/// Between two files of an analysis: give the pages of freed memory back to the system. Each
/// thread's heap keeps what it freed where it lies (only a heap's top is trimmed), and the
/// strike records that stay from file to file sit between the pieces' freed buffers, so a long
/// batch would otherwise grow by the holes of each file: on the four 30-minute 50 kHz files of
/// the 2-hour bench (2 threads) the peak resident size ranged over 88–103 MB from run to run,
/// against 77–78 MB for one file alone. The pages are mapped afresh as the next file needs
/// them (17,000–30,000 more page faults over the three trims, a few ms), and so are the free
/// pages of any file still being read beside it (`--threads 3` or more).
pub fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: `malloc_trim` only returns free pages to the system; any thread may call it.
    unsafe {
        libc::malloc_trim(0);
    }
}
