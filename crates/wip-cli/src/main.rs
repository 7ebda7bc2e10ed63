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
    keep_freed_memory();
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

/// Buffers of a few MB (a piece's samples and its filtered signal and derivatives) are
/// allocated and freed hundreds of times a file. By default glibc serves such blocks by `mmap`
/// and returns them by `munmap` (its threshold adapts only up to 32 MiB) and trims a freed heap
/// top beyond 128 kB, so every new buffer is fresh pages: about 3,000 page faults per piece at
/// 50 kHz, a fifth of the CPU time in the kernel. Blocks up to 256 MiB come from the heap here,
/// and up to 32 MiB of freed memory at a heap's top stays for the next buffer. On a 30-minute
/// 50 kHz file (2 threads) the same binary's system time went from 1.2–1.8 s to 0.3 s with these
/// settings (set by `GLIBC_TUNABLES`); keeping 256 MiB instead raised the peak resident size by
/// 7-16 MB and saved nothing measurable.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: called first thing in `main`, before any other thread exists or allocates;
    // `mallopt` only sets allocator parameters.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 32 << 20);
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
pub(crate) fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: `malloc_trim` only returns free pages to the system; any thread may call it.
    unsafe {
        libc::malloc_trim(0);
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
