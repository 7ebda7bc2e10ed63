//! Live sources: standard input, or a file that another process is still writing, followed like
//! `tail -f`. New bytes are read as they land; at the current end of a followed file the reader
//! waits (a half-written last line or MCAP record is waited for, not reported as an error) until
//! the file grows, the stop flag is set (Ctrl-C), or it has not grown for `idle`. Standard input
//! ends at its end of file. The format (CSV or MCAP) is recognised from the first bytes, which
//! are then read again, so nothing is lost on a pipe; a TDMS or LVM file is refused (its
//! readers need the finished file).
//!
//! A followed file that shrinks below what was read (logrotate's `copytruncate`) is read on from
//! its start, counted in [`Follow::truncations`]: a writer that appends goes on there, and one
//! that writes at its old offset leaves the file sparse, so the NUL bytes before its new data are
//! skipped. A CSV source is read in whole lines: a last line without its line end (a record cut
//! by the end of the input) is left out, and [`Follow::cut_line`] set.

use std::fs::File;
use std::io::{Cursor, Read};
use std::io::{Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::core::block::BlockSource;
use crate::core::error::{ErrorKind, Position, Result, TelemetryError};
use crate::core::format::Format;
use crate::core::range::TimeRange;
use crate::csv::CsvSource;
use crate::mcap::McapSource;

/// How a live source ends.
#[derive(Debug, Clone, Copy)]
pub struct Follow {
    /// Set from outside (a Ctrl-C handler): the source ends at the next wait.
    pub stop: &'static AtomicBool,
    /// A followed file that has not grown for this long has ended.
    pub idle: Duration,
    /// How many times the followed file was truncated under the reader (read from outside, to
    /// say so).
    pub truncations: &'static AtomicU64,
    /// Set when a CSV source ended within a line (its last record cut: left out).
    pub cut_line: &'static AtomicBool,
}

/// How long a waiting reader sleeps between looks at the file.
const POLL: Duration = Duration::from_millis(20);

/// A reader that waits at the end of a growing file.
struct Tail {
    file: File,
    follow: Follow,
    last_growth: Instant,
    /// Bytes read from the file since its start (or its last truncation).
    pos: u64,
    /// After a truncation: NUL bytes (a sparse start) are skipped until the first other byte.
    skip_nul: bool,
}

impl Read for Tail {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            match self.file.read(buf) {
                Ok(0) => {
                    if self.file.metadata().is_ok_and(|m| m.len() < self.pos) {
                        self.file.seek(SeekFrom::Start(0))?;
                        (self.pos, self.skip_nul) = (0, true);
                        self.follow.truncations.fetch_add(1, Ordering::SeqCst);
                        continue;
                    }
                }
                Ok(n) => {
                    self.pos += n as u64;
                    self.last_growth = Instant::now();
                    if self.skip_nul {
                        let Some(k) = buf[..n].iter().position(|&b| b != 0) else {
                            continue;
                        };
                        self.skip_nul = false;
                        buf.copy_within(k..n, 0);
                        return Ok(n - k);
                    }
                    return Ok(n);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
            if self.follow.stop.load(Ordering::SeqCst)
                || self.last_growth.elapsed() >= self.follow.idle
            {
                return Ok(0);
            }
            std::thread::sleep(POLL);
        }
    }
}

/// A CSV source's bytes in whole lines: what follows the last line end is held back, and left out
/// when the source ends there (a record cut by the end of the input would otherwise be read as
/// a shorter number, or as a row of too few fields).
struct WholeLines {
    inner: Box<dyn Read + Send>,
    /// Complete lines read and not yet handed out, from `at`.
    ready: Vec<u8>,
    at: usize,
    /// Bytes after the last line end.
    partial: Vec<u8>,
    /// The buffer reads from `inner` go to.
    chunk: Vec<u8>,
    cut: &'static AtomicBool,
}

impl Read for WholeLines {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            if self.at < self.ready.len() {
                let n = buf.len().min(self.ready.len() - self.at);
                buf[..n].copy_from_slice(&self.ready[self.at..self.at + n]);
                self.at += n;
                return Ok(n);
            }
            let n = self.inner.read(&mut self.chunk)?;
            if n == 0 {
                if self.partial.iter().any(|b| !b.is_ascii_whitespace()) {
                    self.cut.store(true, Ordering::SeqCst);
                }
                self.partial.clear();
                return Ok(0);
            }
            self.partial.extend_from_slice(&self.chunk[..n]);
            if let Some(last) = self.partial.iter().rposition(|&b| b == b'\n') {
                let rest = self.partial.split_off(last + 1);
                self.ready = std::mem::replace(&mut self.partial, rest);
                self.at = 0;
            }
        }
    }
}

/// Standard input, ending early when the stop flag is set (a read interrupted by the signal).
struct Stdin {
    follow: Follow,
}

impl Read for Stdin {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            if self.follow.stop.load(Ordering::SeqCst) {
                return Ok(0);
            }
            match std::io::stdin().read(buf) {
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                other => return other,
            }
        }
    }
}

/// Open `source` (`-` for standard input) as a live source of either format.
pub fn open(source: &str, follow: Follow) -> Result<Box<dyn BlockSource>> {
    let (name, mut reader): (PathBuf, Box<dyn Read + Send>) = if source == "-" {
        (PathBuf::from("<stdin>"), Box::new(Stdin { follow }))
    } else {
        let path = Path::new(source);
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        (
            path.to_path_buf(),
            Box::new(Tail {
                file,
                follow,
                last_growth: Instant::now(),
                pos: 0,
                skip_nul: false,
            }),
        )
    };
    // The first bytes tell the format (`Format::of_head`, as for a finished file); they are
    // handed back in front of the rest.
    let mut magic = Vec::with_capacity(32);
    while magic.len() < 32 {
        let mut b = [0u8; 32];
        let want = 32 - magic.len();
        let n = reader
            .read(&mut b[..want])
            .map_err(|e| TelemetryError::io(&name, "read failed", e))?;
        if n == 0 {
            break;
        }
        magic.extend_from_slice(&b[..n]);
    }
    let format = Format::of_head(&magic, &name);
    let reader: Box<dyn Read + Send> = Box::new(Cursor::new(magic).chain(reader));
    Ok(match format {
        Format::Mcap => Box::new(McapSource::from_reader(reader, &name)?),
        Format::Csv => {
            let lines = WholeLines {
                inner: reader,
                ready: Vec::new(),
                at: 0,
                partial: Vec::new(),
                chunk: vec![0; 64 * 1024],
                cut: follow.cut_line,
            };
            Box::new(CsvSource::from_reader(
                Box::new(lines),
                &name,
                TimeRange::ALL,
            )?)
        }
        Format::Tdms | Format::Lvm => {
            return Err(TelemetryError::new(
                &name,
                Position::File,
                ErrorKind::NotFollowable {
                    format: if format == Format::Tdms {
                        "TDMS"
                    } else {
                        "LVM"
                    },
                },
            ))
        }
    })
}
