//! The abnormal strikes' hammer-pressure windows, kept (in memory, or in a temporary file past
//! [`WINDOWS_IN_MEMORY_BYTES`]) until the run's mean `L_int` gives their `E|L_int` bounds.

use crate::AnalyzeError;

/// An abnormal strike's hammer pressure from `t0` to `t_se`, gauge Pa, kept for its `E|L_int`
/// bound until the run's mean `L_int` is known.
#[derive(Debug, Clone, PartialEq)]
pub struct AbnormalWindow {
    /// Index of the strike in its file's records.
    pub record: usize,
    pub dt_s: f64,
    /// The samples, in memory or in the file's spill file ([`WINDOWS_IN_MEMORY_BYTES`]).
    pub ph: PhWindow,
    /// The hammer's position at `t0` where it is known ([`Kinematics::Tracking`]); `None` with
    /// the shooting, which cannot place an abnormal strike's hammer.
    pub y0_m: Option<f64>,
}

/// Bytes of abnormal-strike windows a file's [`Strikes`] holds in memory; the later ones go to
/// an unnamed temporary file and are read back for the `E|L_int` bound, so memory stays bounded
/// however many abnormal strikes a long 50 kHz log has (72 kB each). Where no temporary file
/// can be made, or off Unix, they stay in memory.
pub const WINDOWS_IN_MEMORY_BYTES: usize = 4 << 20;

/// An abnormal strike's `p_h` samples: in memory, or at a place in a spill file.
#[derive(Debug, Clone)]
pub enum PhWindow {
    Memory(Vec<f64>),
    Spilled {
        file: std::sync::Arc<std::fs::File>,
        offset: u64,
        len: usize,
    },
}

impl PhWindow {
    /// The samples (read back from the spill file if they were spilled).
    pub fn samples(&self) -> Result<std::borrow::Cow<'_, [f64]>, AnalyzeError> {
        match self {
            PhWindow::Memory(v) => Ok(std::borrow::Cow::Borrowed(v)),
            PhWindow::Spilled { file, offset, len } => {
                let mut bytes = vec![0u8; len * 8];
                read_exact_at(file, &mut bytes, *offset).map_err(|e| {
                    AnalyzeError::Spill(format!("reading {} bytes at {offset}: {e}", len * 8))
                })?;
                Ok(std::borrow::Cow::Owned(
                    bytes
                        .chunks_exact(8)
                        .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
                        .collect(),
                ))
            }
        }
    }
}

impl PartialEq for PhWindow {
    /// The same samples, bit for bit, wherever they are kept.
    fn eq(&self, other: &Self) -> bool {
        match (self.samples(), other.samples()) {
            (Ok(a), Ok(b)) => {
                a.len() == b.len()
                    && a.iter()
                        .zip(b.iter())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => false,
        }
    }
}

#[cfg(unix)]
fn read_exact_at(f: &std::fs::File, buf: &mut [u8], at: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(f, buf, at)
}

#[cfg(unix)]
fn write_all_at(f: &std::fs::File, buf: &[u8], at: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::write_all_at(f, buf, at)
}

#[cfg(not(unix))]
fn write_all_at(_: &std::fs::File, _: &[u8], _: u64) -> std::io::Result<()> {
    Err(std::io::Error::other("no spill files on this platform"))
}

#[cfg(not(unix))]
fn read_exact_at(_: &std::fs::File, _: &mut [u8], _: u64) -> std::io::Result<()> {
    Err(std::io::Error::other("no spill files on this platform"))
}

/// Where a file's abnormal windows beyond the memory budget go.
#[derive(Debug)]
pub(crate) struct Spill {
    /// Bytes that may stay in memory ([`WINDOWS_IN_MEMORY_BYTES`]).
    pub(crate) budget: usize,
    pub(crate) in_memory_bytes: usize,
    /// The spill file and its length, once made; `None` inside after a failure to make one.
    pub(crate) file: Option<Option<(std::sync::Arc<std::fs::File>, u64)>>,
}

impl Default for Spill {
    fn default() -> Self {
        Spill {
            budget: WINDOWS_IN_MEMORY_BYTES,
            in_memory_bytes: 0,
            file: None,
        }
    }
}

impl Clone for Spill {
    /// A copy writes its later windows to a file of its own (the windows already spilled are
    /// read from the shared one).
    fn clone(&self) -> Self {
        Spill {
            budget: self.budget,
            in_memory_bytes: self.in_memory_bytes,
            file: None,
        }
    }
}

impl PartialEq for Spill {
    /// Where the windows are kept is not part of the strikes.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Spill {
    /// `ph` kept in memory within the budget, else appended to the spill file (made on first
    /// use, removed from its directory at once so that nothing is left behind).
    pub(crate) fn keep(&mut self, ph: Vec<f64>) -> PhWindow {
        let bytes = ph.len() * 8;
        if self.in_memory_bytes + bytes <= self.budget {
            self.in_memory_bytes += bytes;
            return PhWindow::Memory(ph);
        }
        if let Some((f, end)) = self.file.get_or_insert_with(spill_file) {
            let data: Vec<u8> = ph.iter().flat_map(|v| v.to_le_bytes()).collect();
            if write_all_at(f, &data, *end).is_ok() {
                let w = PhWindow::Spilled {
                    file: f.clone(),
                    offset: *end,
                    len: ph.len(),
                };
                *end += data.len() as u64;
                return w;
            }
        }
        self.in_memory_bytes += bytes;
        PhWindow::Memory(ph)
    }
}

/// A new unnamed temporary file (made under the temporary directory and removed from it).
pub(crate) fn spill_file() -> Option<(std::sync::Arc<std::fs::File>, u64)> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNT: AtomicU64 = AtomicU64::new(0);
    if !cfg!(unix) {
        return None;
    }
    let dir = std::env::temp_dir();
    for _ in 0..8 {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let name = format!(
            ".wip-windows-{}-{}-{nanos}",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        );
        let path = dir.join(name);
        if let Ok(f) = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
        {
            let _ = std::fs::remove_file(&path);
            return Some((std::sync::Arc::new(f), 0));
        }
    }
    None
}
