//! Telemetry file formats: which one a file is (by content, else by extension), which ones are
//! written, and which paths are files at all.

use std::path::Path;

use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

/// Telemetry file formats, recognised by content (the MCAP magic, the TDMS lead-in tag, the LVM
/// first line), else by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Mcap,
    /// NI TDMS (read only).
    Tdms,
    /// LabVIEW Measurement text (read only).
    Lvm,
}

impl Format {
    /// Every format `wip` reads.
    pub const ALL: [Format; 4] = [Format::Csv, Format::Mcap, Format::Tdms, Format::Lvm];

    /// The format's name as the help and the messages give it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Csv => "CSV",
            Format::Mcap => "MCAP",
            Format::Tdms => "TDMS",
            Format::Lvm => "LVM",
        }
    }

    /// Whether `wip` writes the format (and can follow a file of it as it grows).
    pub fn is_written(self) -> bool {
        matches!(self, Format::Csv | Format::Mcap)
    }

    /// The format of an existing file: MCAP by its magic, TDMS by `TDSm` (or `TDSh`, an index
    /// file, refused when read), LVM by its first line `LabVIEW Measurement`; else by the
    /// extension `.tdms` or `.lvm` (so that the reader says what is wrong), else CSV.
    pub fn sniff(path: &Path) -> Result<Self> {
        use std::io::Read;
        let mut f =
            std::fs::File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let mut head = [0u8; 32];
        let mut n = 0;
        while n < head.len() {
            match f.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(TelemetryError::io(path, "cannot read", e)),
            }
        }
        Ok(Self::of_head(&head[..n], path))
    }

    /// The format of a file that starts with `head` (its first 32 bytes or all of a shorter
    /// file), by the rules of [`Format::sniff`].
    pub fn of_head(head: &[u8], path: &Path) -> Self {
        let text = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if head.len() >= 8 && head[..8] == *::mcap::MAGIC {
            Format::Mcap
        } else if head.starts_with(b"TDSm") || head.starts_with(b"TDSh") {
            Format::Tdms
        } else if text.starts_with(b"LabVIEW Measurement") {
            Format::Lvm
        } else {
            match ext.as_deref() {
                Some("tdms") => Format::Tdms,
                Some("lvm") => Format::Lvm,
                _ => Format::Csv,
            }
        }
    }

    /// The format a new file gets from its extension (CSV or MCAP: TDMS and LVM are read only).
    pub fn for_output(path: &Path) -> Result<Self> {
        let err = |kind| TelemetryError::new(path, Position::File, kind);
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("mcap") => Ok(Format::Mcap),
            Some("csv") => Ok(Format::Csv),
            Some("tdms") => Err(err(ErrorKind::ReadOnlyFormat {
                format: Format::Tdms.name(),
            })),
            Some("lvm") => Err(err(ErrorKind::ReadOnlyFormat {
                format: Format::Lvm.name(),
            })),
            _ => Err(err(ErrorKind::UnknownFormat)),
        }
    }
}

/// Fails on a path that is a pipe, a socket or a character device, not a file.
pub(crate) fn refuse_stream(path: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(m) = std::fs::metadata(path) {
            let t = m.file_type();
            let what = if t.is_fifo() {
                Some("a pipe")
            } else if t.is_socket() {
                Some("a socket")
            } else if t.is_char_device() {
                Some("a character device")
            } else {
                None
            };
            if let Some(what) = what {
                return Err(TelemetryError::new(
                    path,
                    Position::File,
                    ErrorKind::NotAFile { what },
                ));
            }
        }
    }
    Ok(())
}
