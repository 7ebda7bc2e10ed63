//! `wip`: telemetry pipeline and physics model of the WiP pneumatic percussive drill.
//! `main` only dispatches; each subcommand lives in `cmd/`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
#[cfg(test)]
mod fuzz;
mod out;
mod plot;

/// Pneumatic percussive drill telemetry and model (JPL WiP drill).
#[derive(Debug, Parser)]
#[command(name = "wip", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the drill's reduced-order model: one strike, a parameter sweep, the paper's
    /// reproduction table, or N cycles of synthetic telemetry with truth.
    Simulate(cmd::simulate::Args),
    /// Convert telemetry between CSV and MCAP (wip.telemetry profile).
    Convert(cmd::convert::Args),
    /// Read telemetry files and report channels, rate, gaps, dropouts, throughput.
    Inspect(cmd::inspect::Args),
    /// Find every strike in telemetry files or a campaign, reconstruct its energy, and write
    /// per-strike tables and per-run summaries (MSE).
    Analyze(cmd::analyze::Args),
    /// Fit the hammer's viscous friction c2 from load-cell logs (tab:ErrorStatistics layout).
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

fn main() -> ExitCode {
    restore_sigpipe();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            if is_broken_pipe(&e) {
                return ExitCode::SUCCESS;
            }
            eprintln!("wip: error: {}", cmd::error_text(&e));
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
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

/// A closed pipe (`wip ... | head`) ends the process quietly, as it does `cat`: Rust ignores
/// SIGPIPE by default, which turns every later `println!` into a panic.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any other thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
