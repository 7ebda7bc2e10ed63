//! `wip`: telemetry pipeline and physics model of the WiP pneumatic percussive drill.
//! `main` parses the command line and runs it through the library (`wip_cli::run`); each
//! subcommand lives in `cmd/`.

use std::process::ExitCode;

use clap::Parser;

use wip_cli::{cmd, run, Cli};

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

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
