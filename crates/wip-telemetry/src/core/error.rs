//! Errors of the telemetry readers and writers: what went wrong ([`ErrorKind`], with the kinds
//! of one format nested: [`McapKind`], [`TdmsKind`], [`LvmKind`]), in which file, and where in
//! it ([`Position`]: a line of a CSV or LVM file, a byte offset of an MCAP or TDMS file).

use std::fmt;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Where in a file an error was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Position {
    /// The file as a whole (it cannot be opened, it has no samples, ...).
    File,
    /// A line of a text file, 1-based.
    Line(u64),
    /// A byte offset of a binary file.
    Byte(u64),
}

/// A telemetry error: the file, the position in it, and what is wrong. Displays as
/// `path:line: what`, `path (byte N): what` or `path: what`; an I/O failure keeps its
/// [`std::io::Error`] as the [`std::error::Error::source`].
#[derive(Debug)]
pub struct TelemetryError {
    pub path: PathBuf,
    pub at: Position,
    /// Boxed, so that results stay small on the hot path.
    pub kind: Box<ErrorKind>,
}

impl TelemetryError {
    pub fn new(path: &Path, at: Position, kind: impl Into<ErrorKind>) -> Self {
        Self {
            path: path.to_path_buf(),
            at,
            kind: Box::new(kind.into()),
        }
    }

    /// An I/O failure of `op` ("cannot open", "read failed", ...) on `path`.
    pub fn io(path: &Path, op: &'static str, source: std::io::Error) -> Self {
        Self::new(path, Position::File, ErrorKind::Io { op, source })
    }
}

impl fmt::Display for TelemetryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match self.at {
            Position::File => write!(f, "{p}: {}", self.kind),
            Position::Line(l) => write!(f, "{p}:{l}: {}", self.kind),
            Position::Byte(b) => write!(f, "{p} (byte {b}): {}", self.kind),
        }
    }
}

impl std::error::Error for TelemetryError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &*self.kind {
            ErrorKind::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// What is wrong with a telemetry file. Numbers and names are kept so that a caller can act on
/// them; the `Display` text is the message `wip` prints.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The operating system refused (the source error says why).
    #[error("{op}")]
    Io {
        op: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("unknown telemetry format (use .csv or .mcap)")]
    UnknownFormat,
    /// A format `wip` reads but does not write.
    #[error("{format} is read, not written (write .csv or .mcap)")]
    ReadOnlyFormat { format: &'static str },
    #[error("{what}, not a file: wip reads a log twice; save it to a file first, or stream it with `wip watch -`")]
    NotAFile { what: &'static str },
    #[error("not a file path")]
    NotAFilePath,
    /// A time-range bound that is not a number.
    #[error("the time range bound `{bound}` is not a number")]
    BadRange { bound: &'static str },

    /// A format whose reader needs the finished file, asked to follow a live one.
    #[error("a {format} file cannot be followed live: analyse it when it is complete, or log CSV or MCAP")]
    NotFollowable { format: &'static str },

    // The text formats (CSV, LVM) and result tables: lines, rows, cells, the time column
    #[error("no header row (the file is empty or has only comments)")]
    NoHeader,
    #[error("no `{time_column}` column in the header ({columns}): name the time column `t_s` (seconds) or `t_ms` (milliseconds); `time_s`, `Time (s)`, `time_ms` and `Time (ms)` are also read")]
    NoTimeColumn {
        time_column: &'static str,
        columns: String,
    },
    #[error("column {column} has no name")]
    UnnamedColumn { column: usize },
    #[error("line {line} is longer than {limit} bytes")]
    LineTooLong { line: u64, limit: usize },
    #[error("expected {expected} fields, found {found}")]
    FieldCount { expected: usize, found: usize },
    #[error("time `{text}` is not a number")]
    BadTime { text: String },
    #[error("time {t_s} s is out of range")]
    TimeOutOfRange { t_s: f64 },
    #[error("column `{column}`: `{text}` is not a number")]
    BadCell { column: String, text: String },
    #[error("column `{column}`: `{text}` has a decimal comma but the separator is `,`: use a decimal point, or separate the columns with `;` or tab")]
    DecimalComma { column: String, text: String },
    #[error("CR-only line ends: convert to LF or CRLF")]
    CrOnly,
    /// A CSV syntax error (unbalanced quotes, invalid UTF-8 in a field, ...).
    #[error("{0}")]
    Csv(String),
    #[error("time {t_s} s does not increase")]
    TimeNotIncreasing { t_s: f64 },
    #[error("time {t_s} s does not increase (previous {previous_s} s)")]
    TimeGoesBack { t_s: f64, previous_s: f64 },
    #[error("sample interval {dt_s} s is shorter than the file's {period_s} s (a rate change or a duplicated row)")]
    ShortInterval { dt_s: f64, period_s: f64 },
    #[error("columns {first} and {second} are both the time column `{name}`: keep one")]
    DuplicateTimeColumn {
        name: String,
        first: usize,
        second: usize,
    },
    #[error("the rows come about every {new_period_s} s since line {since_line}, not every {period_s} s (this row is {offset_s} s off the sample grid): the sample rate changes; split the file at the change")]
    PeriodChange {
        period_s: f64,
        new_period_s: f64,
        since_line: u64,
        offset_s: f64,
    },
    #[error("one sample only; a sample rate needs at least two rows")]
    OneSample,
    #[error("header only, no samples")]
    HeaderOnly,
    #[error("the header has {found} columns; at most {limit} are read (export only the channels you need)")]
    TooManyColumns { found: usize, limit: usize },
    #[error("no column `{name}` (the table has {columns})")]
    NoColumn { name: String, columns: String },

    /// A block that does not fit the sample grid of the channel's blocks before it (MCAP, TDMS).
    #[error("channel `{topic}`: {error}")]
    Align { topic: String, error: AlignError },

    /// An MCAP file (`wip.telemetry` profile).
    #[error(transparent)]
    Mcap(#[from] McapKind),
    /// A TDMS file.
    #[error(transparent)]
    Tdms(#[from] TdmsKind),
    /// An LVM file.
    #[error(transparent)]
    Lvm(#[from] LvmKind),
    /// The metadata file beside a CSV (`NAME.csv.meta`).
    #[error("{0}")]
    Sidecar(String),

    // Writing
    #[error("write failed: {0}")]
    Write(String),
}

/// What is wrong with an MCAP file, or with blocks written to one.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum McapKind {
    #[error("the file ends in the middle of a record (truncated)")]
    Truncated,
    /// A record the MCAP library refused (bad CRC, bad opcode, a record over the length limit).
    #[error("{0}")]
    Library(String),
    #[error("bad record: {0}")]
    BadRecord(String),
    #[error("profile `{found}` is not `{expected}`")]
    WrongProfile {
        found: String,
        expected: &'static str,
    },
    #[error("message on undefined channel {channel_id}")]
    UndefinedChannel { channel_id: u16 },
    #[error("channel `{topic}` has schema `{schema}` ({schema_encoding}) and encoding `{message_encoding}`; the `{profile}` profile needs schema `{schema_name}` with protobuf messages (schema encoding protobuf) or json messages (schema encoding jsonschema)")]
    WrongSchema {
        topic: String,
        schema: String,
        schema_encoding: String,
        message_encoding: String,
        profile: &'static str,
        schema_name: &'static str,
    },
    #[error("channel `{topic}`: schema `{schema}`: {detail}")]
    SchemaFields {
        topic: String,
        schema: String,
        detail: String,
    },
    #[error("channel `{topic}` message {sequence}: not a {schema_name}: {detail}")]
    BadMessage {
        topic: String,
        sequence: u32,
        schema_name: &'static str,
        detail: String,
    },
    #[error("channel `{topic}` message {sequence}: bad timestamp or sample period")]
    BadTimestamp { topic: String, sequence: u32 },
    #[error("no messages")]
    NoMessages,
    #[error("channel `{topic}` message {sequence}: sample period {period_ns} ns is outside 1000 ns to 100000000 ns (1 MHz to 10 Hz)")]
    PeriodOutOfRange {
        topic: String,
        sequence: u32,
        period_ns: u64,
    },
    #[error("channel `{topic}` message {sequence}: more than {limit} values (the profile's blocks hold about 1000): write shorter blocks")]
    MessageTooLong {
        topic: String,
        sequence: u32,
        limit: usize,
    },
    #[error("channel `{topic}` message {sequence}: {buffered} values would wait to be aligned, over the {limit}-value limit (the channels' blocks are too long or too far apart in time)")]
    BufferLimit {
        topic: String,
        sequence: u32,
        buffered: usize,
        limit: usize,
    },
    #[error("channel `{topic}` first appears after the start of the file, which has no summary naming it (a stream or a cut file): define every channel before the first message")]
    LateChannel { topic: String },
    #[error("channel `{topic}` has sample period {period_ns} ns, the file {file_period_ns} ns (one sample clock per file)")]
    PeriodMismatch {
        topic: String,
        period_ns: u64,
        file_period_ns: u64,
    },

    // Writing
    #[error("MCAP times start at 0; block at {t0_ns} ns")]
    NegativeTime { t0_ns: i64 },
    #[error("time {sec} s does not fit the profile's u32 seconds")]
    TimeTooLarge { sec: u64 },
}

/// What is wrong with a TDMS file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TdmsKind {
    #[error(
        "segment {segment}: lead-in tag `{found}` is not `TDSm` (not a TDMS file, or damaged here)"
    )]
    BadTag { segment: u64, found: String },
    #[error("a TDMS index file (`TDSh`): open the .tdms file it indexes")]
    IndexFile,
    #[error("segment {segment}: TDMS version {version} (4712 or 4713 are read)")]
    Version { segment: u64, version: u32 },
    #[error("segment {segment} ends at byte {end} but the file has {len} bytes (truncated)")]
    Truncated { segment: u64, end: u64, len: u64 },
    #[error("segment {segment}: metadata length {len} bytes is over the {limit}-byte limit (a damaged length)")]
    MetadataTooLong { segment: u64, len: u64, limit: u64 },
    #[error("segment {segment}: {what}")]
    BadSegment { segment: u64, what: String },
    #[error("channel `{channel}` has data type {data_type}: wip reads the numeric types i8, i16, i32, i64, u8, u16, u32, u64, f32 and f64 (log the channel as one of them)")]
    UnsupportedType { channel: String, data_type: String },
    #[error("channel `{channel}` holds DAQmx raw data: log scaled data (DAQmx logging mode `Log` with scaled values, or rewrite the file with NI software)")]
    Daqmx { channel: String },
    #[error("channel `{channel}`: {detail}: log scaled data")]
    Scaling { channel: String, detail: String },
    #[error("channel `{channel}`: property `{property}` changes from {from} to {to} in segment {segment}; wip reads one value of it per channel: export the stretches before and after the change as separate files")]
    PropertyChange {
        channel: String,
        property: String,
        segment: u64,
        from: String,
        to: String,
    },
    #[error("channel `{channel}` changes data type from {from} to {to} in segment {segment}")]
    TypeChange {
        channel: String,
        segment: u64,
        from: String,
        to: String,
    },
    #[error("channel `{channel}` has no `wf_increment` (waveform timing) and the file has no time channel: log waveform data, or add a time channel `t_s`")]
    NoTiming { channel: String },
    #[error("channel `{channel}`: {what}")]
    Timing { channel: String, what: String },
    #[error("channel `{channel}` has sample period {period_ns} ns, channel `{first}` {file_period_ns} ns (one sample clock per file)")]
    PeriodMismatch {
        channel: String,
        period_ns: u64,
        first: String,
        file_period_ns: u64,
    },
    #[error("no channel has data")]
    NoData,
    #[error("channel `{channel}` first has data in segment {segment}: every channel must have data in the first segment with data")]
    LateChannel { channel: String, segment: u64 },
    #[error("channel `{channel}` is {behind} samples behind channel `{ahead}` (over the {limit}-sample limit): its segments hold fewer values than the others'")]
    Lag {
        channel: String,
        ahead: String,
        behind: u64,
        limit: u64,
    },
}

/// What is wrong with an LVM file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LvmKind {
    #[error("the first line is not `LabVIEW Measurement` (not an LVM file)")]
    NotLvm,
    #[error("{0}")]
    Header(String),
    #[error("no column headings line (`X_Value` …) after the segment header: write the file with column headings")]
    NoHeadings,
    #[error("segment {segment} has channels ({found}), segment 1 had ({expected}): one set of channels per file")]
    ChannelsChange {
        segment: u64,
        found: String,
        expected: String,
    },
    #[error("segment {segment} has Delta_X {delta_x_s} s, the file's sample period is {period_s} s (one sample clock per file)")]
    PeriodMismatch {
        segment: u64,
        delta_x_s: f64,
        period_s: f64,
    },
    #[error("the X column of channel `{channel}` ({x_s} s) differs from the first X column ({t_s} s): one sample clock per file")]
    XMismatch { channel: String, x_s: f64, t_s: f64 },
    #[error("the file ends inside a header (no `***End_of_Header***`)")]
    NoEndOfHeader,
}

/// A block that does not fit the sample grid of the blocks before it.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum AlignError {
    #[error("block at t = {t0_ns} ns is off the sample grid (period {period_ns} ns, first sample at {origin_ns} ns)")]
    OffGrid {
        t0_ns: i64,
        period_ns: i64,
        origin_ns: i64,
    },
    #[error("block at t = {t0_ns} ns overlaps or precedes the previous block of its channel")]
    Overlap { t0_ns: i64 },
}

/// A channel that a mapping asks for and the file does not have, or has in the wrong unit.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum ChannelError {
    /// `hint`: the closest channel name when one is close, and where a name goes.
    #[error("missing {role} channel: no {wanted} (the file has {have}){hint}")]
    Missing {
        role: &'static str,
        wanted: String,
        have: String,
        hint: String,
    },
    #[error("{role} channel: `{wanted}` matches several channels ({matches}): give the full name")]
    Ambiguous {
        role: &'static str,
        wanted: String,
        matches: String,
    },
    #[error("{role} channel: {wanted} is in several places ({places}): name one of them in the channel mapping ({names})")]
    Duplicate {
        role: &'static str,
        wanted: String,
        places: String,
        names: String,
    },
    #[error("unknown unit `{unit}` (pressure: psig, psia, psi, kPa, bar, Pa; force: N, lbf)")]
    UnknownUnit { unit: String },
    #[error("{role} channel `{name}`: {error}")]
    Unit {
        role: &'static str,
        name: String,
        error: Box<ChannelError>,
    },
    #[error("{role} channel `{name}` has unit `{unit}`, not a {wanted}")]
    WrongQuantity {
        role: &'static str,
        name: String,
        unit: String,
        wanted: &'static str,
    },
}

pub type Result<T, E = TelemetryError> = std::result::Result<T, E>;
