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
//! use wip_telemetry::{open, Role, SiConverter, TimeRange};
//! # let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata");
//! let mut src = open(&dir.join("rock1k.mcap"), TimeRange::ALL)?;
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
//!
//! The crate is a core ([`Block`]s and their sources, the row machinery of the text formats,
//! errors, units, time ranges, the channel mapping) and one module per format ([`csv`],
//! [`lvm`], [`tdms`], [`mcap`]) over it; [`follow`] reads live sources, [`table`] the result
//! tables.

mod core;
pub mod csv;
pub mod follow;
pub mod lvm;
pub mod mcap;
pub mod table;
pub mod tdms;

use std::path::Path;

pub use self::core::block::{
    block_len, select, Aligner, Block, BlockSource, Channel, Gap, Header, ReadReport, Resync, Role,
    GRID_TOLERANCE,
};
pub use self::core::channels::{ChannelMap, Channels, Mapped, SiConverter};
pub use self::core::error::{
    AlignError, ChannelError, ErrorKind, LvmKind, McapKind, Position, Result, TdmsKind,
    TelemetryError,
};
pub use self::core::format::Format;
pub use self::core::range::TimeRange;
pub use self::core::{atomic, units};
pub use mcap::proto;

use self::core::format::refuse_stream;

/// Open a telemetry file of any format, keeping the samples within `range` (seconds on the
/// file's clock; [`TimeRange::ALL`] for the whole file).
///
/// The analysis may read a log more than once (and a time range seeks in it), so it must be a
/// file: a named pipe, socket or terminal (`<(cat f.csv)`, `/dev/stdin`) is refused before
/// anything is read from it. Live input goes through [`follow::open`].
pub fn open(path: &Path, range: TimeRange) -> Result<Box<dyn BlockSource>> {
    refuse_stream(path)?;
    Ok(match Format::sniff(path)? {
        Format::Mcap => Box::new(mcap::McapSource::open(path, range)?),
        Format::Csv => Box::new(csv::CsvSource::open_range(path, range)?),
        Format::Tdms => Box::new(tdms::TdmsSource::open(path, range)?),
        Format::Lvm => Box::new(lvm::LvmSource::open(path, range)?),
    })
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
