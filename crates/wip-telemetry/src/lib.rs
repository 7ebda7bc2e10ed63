//! `wip-telemetry`: reading and writing WiP drill telemetry, CSV and MCAP (`wip.telemetry`
//! profile), and reading the testbed's LabVIEW files (TDMS, LVM), streamed in aligned
//! multi-channel [`Block`]s with bounded memory.
//!
//! * [`open`] recognises the format by content and returns a [`BlockSource`]; [`Sink`] writes
//!   CSV or MCAP atomically (nothing appears under the name until `finish`).
//! * Values travel in their file's unit, so that conversions between formats are bit-exact;
//!   [`SiConverter`] turns blocks into SI (gauge Pa, N), and [`Channels`] maps the drill's
//!   channels (vent pressure, hammer pressure, load cell) onto a file's columns or topics.
//! * Every error is a [`TelemetryError`]: the file, the [`Position`] in it (line or byte offset)
//!   and an [`ErrorKind`] with the numbers that explain it. A reader that fails mid-file has
//!   delivered the complete blocks before the failure first.
//!
//! The formats are described in `docs/formats.md`, `docs/mcap-profile.md` and
//! `docs/csv-format.md`.
//!
//! ```
//! use wip_telemetry::{open, Role, SiConverter};
//! # let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata");
//! let mut src = open(&dir.join("rock1k.mcap"), (None, None))?;
//! let vent = src.header().role_index(Role::Vent, None)?;
//! let si = SiConverter::new(src.header())?;
//! let mut peak_pa = f64::NEG_INFINITY;
//! while let Some(block) = src.next_block()? {
//!     let block = si.convert(&block);
//!     peak_pa = block.values[vent].iter().copied().fold(peak_pa, f64::max);
//! }
//! assert!(peak_pa > 689e3, "the vent charges above 100 psig");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod atomic;
mod block;
pub mod csv;
mod error;
pub mod follow;
pub mod lvm;
pub mod mcap;
mod plain;
pub mod proto;
pub mod table;
pub mod tdms;
pub mod units;

use std::path::Path;

use serde::Deserialize;

pub use block::{
    block_len, select, Aligner, Block, BlockSource, Channel, Gap, Header, ReadReport, Resync, Role,
    GRID_TOLERANCE,
};
pub use error::{AlignError, ChannelError, ErrorKind, Position, Result, TelemetryError};
use units::{si_factor, Quantity};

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
            Some("tdms") => Err(err(ErrorKind::ReadOnlyFormat { format: "TDMS" })),
            Some("lvm") => Err(err(ErrorKind::ReadOnlyFormat { format: "LVM" })),
            _ => Err(err(ErrorKind::UnknownFormat)),
        }
    }
}

/// A time range in seconds as the readers' nanoseconds: a bound beyond ±2^62 ns (146 years) is
/// clamped there, so that no reader's arithmetic on it can overflow; a NaN bound is an error.
pub(crate) fn range_ns(
    path: &Path,
    (from, to): (Option<f64>, Option<f64>),
) -> Result<(Option<i64>, Option<i64>)> {
    const LIMIT_NS: f64 = (1u64 << 62) as f64;
    let ns = |s: Option<f64>, bound: &'static str| -> Result<Option<i64>> {
        match s {
            None => Ok(None),
            Some(s) if s.is_nan() => Err(TelemetryError::new(
                path,
                Position::File,
                ErrorKind::BadRange { bound },
            )),
            Some(s) => Ok(Some((s * 1e9).round().clamp(-LIMIT_NS, LIMIT_NS) as i64)),
        }
    };
    Ok((ns(from, "from")?, ns(to, "to")?))
}

/// Open a telemetry file of any format, keeping the samples with `from <= t <= to` (seconds
/// on the file's clock; `None` for an open end).
///
/// The analysis may read a log more than once (and a time range seeks in it), so it must be a
/// file: a named pipe, socket or terminal (`<(cat f.csv)`, `/dev/stdin`) is refused before
/// anything is read from it. Live input goes through [`follow::open`].
pub fn open(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Result<Box<dyn BlockSource>> {
    refuse_stream(path)?;
    Ok(match Format::sniff(path)? {
        Format::Mcap => Box::new(mcap::McapSource::open(path, range_s)?),
        Format::Csv => Box::new(csv::CsvSource::open_range(path, range_s)?),
        Format::Tdms => Box::new(tdms::TdmsSource::open(path, range_s)?),
        Format::Lvm => Box::new(lvm::LvmSource::open(path, range_s)?),
    })
}

/// Fails on a path that is a pipe, a socket or a character device, not a file.
fn refuse_stream(path: &Path) -> Result<()> {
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

/// A telemetry writer, CSV or MCAP, chosen by the file's extension.
pub enum Sink {
    Csv(csv::CsvSink),
    Mcap(Box<mcap::McapSink>),
}

impl Sink {
    /// A writer for `path`; an MCAP file gets protobuf messages ([`mcap::Encoding::Protobuf`]).
    pub fn create(path: &Path, header: &Header) -> Result<Self> {
        Self::create_with(path, header, mcap::Encoding::default())
    }

    /// A writer for `path`, with the MCAP message encoding `encoding` (a CSV file ignores it).
    pub fn create_with(path: &Path, header: &Header, encoding: mcap::Encoding) -> Result<Self> {
        Ok(match Format::for_output(path)? {
            Format::Csv => Sink::Csv(csv::CsvSink::create(path, header)?),
            Format::Mcap => Sink::Mcap(Box::new(mcap::McapSink::create_with(
                path, header, encoding,
            )?)),
            Format::Tdms | Format::Lvm => unreachable!("for_output refuses read-only formats"),
        })
    }

    pub fn write_block(&mut self, b: &Block) -> Result<()> {
        match self {
            Sink::Csv(s) => s.write_block(b),
            Sink::Mcap(s) => s.write_block(b),
        }
    }

    /// Complete the file and move it into place.
    pub fn finish(self) -> Result<()> {
        match self {
            Sink::Csv(s) => s.finish(),
            Sink::Mcap(s) => s.finish(),
        }
    }
}

/// Converts blocks of a file to SI: pressures to gauge Pa, forces to N, by each channel's unit.
#[derive(Debug, Clone, PartialEq)]
pub struct SiConverter {
    /// Per channel: `si = (x + offset) * scale`.
    factors: Vec<(f64, f64)>,
}

impl SiConverter {
    /// Fails on a channel whose unit is unknown (or missing).
    pub fn new(header: &Header) -> Result<Self, ChannelError> {
        let factors = header
            .channels
            .iter()
            .map(|c| si_factor(&c.unit).map(|(_, scale, offset)| (scale, offset)))
            .collect::<Result<_, _>>()?;
        Ok(Self { factors })
    }

    pub fn convert(&self, b: &Block) -> Block {
        Block {
            t0_ns: b.t0_ns,
            values: b
                .values
                .iter()
                .zip(&self.factors)
                .map(|(v, (s, o))| v.iter().map(|x| (x + o) * s).collect())
                .collect(),
        }
    }
}

/// A channel's name (CSV column or MCAP topic) and unit, overriding the file's.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    pub name: Option<String>,
    pub unit: Option<String>,
}

/// Where a file keeps the drill's channels, when it does not use the standard names
/// (`p_vent_psig`, `p_hammer_psig`, `f_load_n` or their topics).
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channels {
    pub vent: Option<ChannelMap>,
    pub hammer: Option<ChannelMap>,
    pub load: Option<ChannelMap>,
}

/// A drill channel found in a file: its index in the blocks and its conversion to SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mapped {
    pub index: usize,
    /// `si = (x + offset) * scale`: gauge Pa for a pressure, N for a force.
    pub scale: f64,
    pub offset: f64,
}

impl Channels {
    fn get(&self, role: Role) -> Option<&ChannelMap> {
        match role {
            Role::Vent => self.vent.as_ref(),
            Role::Hammer => self.hammer.as_ref(),
            Role::Load => self.load.as_ref(),
        }
    }

    /// The channel carrying `role` in a file with `header`, with its unit checked (a pressure
    /// for the vent and hammer, a force for the load cell). `Ok(None)` when an optional channel
    /// (the load cell, not mapped explicitly) is absent.
    pub fn resolve(&self, header: &Header, role: Role) -> Result<Option<Mapped>, ChannelError> {
        let map = self.get(role);
        let optional = role == Role::Load;
        let index = match header.role_index(role, map.and_then(|m| m.name.as_deref())) {
            Ok(i) => i,
            Err(_) if optional && map.is_none() => return Ok(None),
            Err(e) => return Err(e),
        };
        let name = &header.channels[index].name;
        let unit = map
            .and_then(|m| m.unit.as_deref())
            .unwrap_or(header.channels[index].unit.as_str());
        let (q, scale, offset) = si_factor(unit).map_err(|e| ChannelError::Unit {
            role: role.label(),
            name: name.clone(),
            error: Box::new(e),
        })?;
        let want = if role == Role::Load {
            Quantity::Force
        } else {
            Quantity::Pressure
        };
        if q != want {
            return Err(ChannelError::WrongQuantity {
                role: role.label(),
                name: name.clone(),
                unit: unit.to_string(),
                wanted: if want == Quantity::Force {
                    "force"
                } else {
                    "pressure"
                },
            });
        }
        Ok(Some(Mapped {
            index,
            scale,
            offset,
        }))
    }
}
