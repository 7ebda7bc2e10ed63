//! TDMS (NI LabVIEW "Technical Data Management Streaming") telemetry, read-only
//! (`docs/formats.md`).
//!
//! * Streaming: segment by segment, each segment's raw data in pieces of at most
//!   [`PIECE_BYTES`] bytes, so memory does not grow with the file or the segment. A segment's
//!   metadata is read whole, up to [`METADATA_LIMIT`] bytes. No `.tdms_index` file is needed or
//!   read.
//! * Lead-in (`TDSm`, ToC flags, version 4712/4713, next-segment and raw-data offsets, little or
//!   big endian), metadata (object paths `/'Group'/'Channel'`, raw data indexes including
//!   "none" and "same as before", properties of every type), incremental metadata
//!   (`kTocNewObjList` unset keeps and updates the previous object list; `kTocMetaData` unset
//!   reuses it), contiguous and interleaved raw data, several chunks per segment.
//! * Channels: every channel with data in the first segment that has data, named
//!   `Group/Channel`, topic `/Group/Channel`, unit from `unit_string`. Data types i8…u64, f32,
//!   f64; linear NI scaling (`NI_Scale[n]_Linear_*` with `NI_Scaling_Status = unscaled`) is
//!   applied as `slope * x + intercept`; other types, scalers and DAQmx raw data are refused
//!   naming the channel.
//! * The clock: `wf_increment` (the same for all channels, rounded to whole nanoseconds); time 0
//!   is the earliest channel's `wf_start_time + wf_start_offset`. Without `wf_increment`, a time
//!   channel (`t_s`, `t_ms`, `Time (s)`, …, or `Time`/`t` with `unit_string` `s` or `ms`) gives
//!   it, and must then stay on its grid.
//! * A channel is one array across segments (as LabVIEW and npTDMS read it): sample `i` of every
//!   channel is at `i * wf_increment`. A channel with fewer values in a segment continues in the
//!   next one; one that ends early is padded with dropouts at the end of the file; one more than
//!   [`LAG_LIMIT`] samples behind the others is an error.
//! * Faults (a cut file, a bad lead-in tag, an absurd length, a data type that changes, a
//!   partial chunk) are errors with the byte offset of the segment, after the complete samples
//!   before them are delivered.
//! * A channel selection ([`crate::BlockSource::select`]) is not native: every channel is
//!   decoded, and [`crate::select`] drops the others from the blocks.

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use crate::block::{block_len, Aligner, Block, BlockSource, Channel, Header, ReadReport};
use crate::csv::time_column_factor;
use crate::error::{ErrorKind, Position, Result, TelemetryError};
use crate::units::unit_from_name;

/// Longest segment metadata accepted, bytes.
pub const METADATA_LIMIT: u64 = 64 << 20;
/// Raw data read at a time, bytes (all channels of a piece together).
pub const PIECE_BYTES: usize = 1 << 20;
/// Most samples one channel may run ahead of another before the file is refused.
pub const LAG_LIMIT: u64 = 1 << 22;
const LEAD_IN: u64 = 28;

const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX: u32 = 1 << 7;
const INDEX_NONE: u32 = 0xFFFF_FFFF;
const INDEX_SAME: u32 = 0;
const INDEX_DAQMX: [u32; 2] = [0x1269, 0x126A];
/// Seconds from 1904-01-01 (the TDMS epoch) to 1970-01-01.
const EPOCH_1904_TO_UNIX_S: i64 = 2_082_844_800;

/// The raw data types `wip` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl DataType {
    fn of_code(code: u32) -> Option<Self> {
        use DataType::*;
        Some(match code {
            1 => I8,
            2 => I16,
            3 => I32,
            4 => I64,
            5 => U8,
            6 => U16,
            7 => U32,
            8 => U64,
            9 | 0x19 => F32,
            10 | 0x1A => F64,
            _ => return None,
        })
    }

    pub fn size(self) -> usize {
        use DataType::*;
        match self {
            I8 | U8 => 1,
            I16 | U16 => 2,
            I32 | U32 | F32 => 4,
            I64 | U64 | F64 => 8,
        }
    }

    pub fn name(self) -> &'static str {
        use DataType::*;
        match self {
            I8 => "i8",
            I16 => "i16",
            I32 => "i32",
            I64 => "i64",
            U8 => "u8",
            U16 => "u16",
            U32 => "u32",
            U64 => "u64",
            F32 => "f32",
            F64 => "f64",
        }
    }

    /// Decode `count` values spaced `stride` bytes apart from `bytes`, appending to `out`.
    fn decode(self, bytes: &[u8], stride: usize, count: usize, be: bool, out: &mut Vec<f64>) {
        macro_rules! run {
            ($t:ty, $n:expr) => {{
                let get = |i: usize| {
                    let b: [u8; $n] = bytes[i * stride..i * stride + $n].try_into().unwrap();
                    if be {
                        <$t>::from_be_bytes(b)
                    } else {
                        <$t>::from_le_bytes(b)
                    }
                };
                out.extend((0..count).map(|i| get(i) as f64));
            }};
        }
        use DataType::*;
        match self {
            I8 => run!(i8, 1),
            I16 => run!(i16, 2),
            I32 => run!(i32, 4),
            I64 => run!(i64, 8),
            U8 => run!(u8, 1),
            U16 => run!(u16, 2),
            U32 => run!(u32, 4),
            U64 => run!(u64, 8),
            F32 => run!(f32, 4),
            F64 => run!(f64, 8),
        }
    }
}

/// A TDMS data type code's name, for messages.
fn type_name(code: u32) -> String {
    if let Some(t) = DataType::of_code(code) {
        return t.name().to_string();
    }
    match code {
        0 => "void",
        11 => "extended float",
        0x1B => "extended float with unit",
        0x20 => "string",
        0x21 => "boolean",
        0x44 => "timestamp",
        0x4F => "fixed point",
        0x08_000C => "complex single float",
        0x10_000D => "complex double float",
        0xFFFF_FFFF => "DAQmx raw data",
        _ => return format!("type code 0x{code:X}"),
    }
    .to_string()
}

/// A property value.
#[derive(Debug, Clone, PartialEq)]
enum Prop {
    Num(f64),
    Str(String),
    Bool(bool),
    /// Seconds since 1904-01-01 UTC and fractions of 2^-64 s.
    Time(i64, u64),
    /// Complex numbers: kept as their presence only.
    Other,
}

impl Prop {
    fn num(&self) -> Option<f64> {
        match self {
            Prop::Num(x) => Some(*x),
            _ => None,
        }
    }

    fn text(&self) -> Option<&str> {
        match self {
            Prop::Str(s) => Some(s),
            _ => None,
        }
    }

    fn show(&self) -> String {
        match self {
            Prop::Num(x) => format!("{x}"),
            Prop::Str(s) => s.clone(),
            Prop::Bool(b) => b.to_string(),
            Prop::Time(s, f) => iso_utc(*s, *f),
            Prop::Other => "(complex)".to_string(),
        }
    }
}

/// A timestamp (seconds since 1904, 2^-64 fractions) in nanoseconds since 1904.
fn time_ns(sec: i64, frac: u64) -> i128 {
    sec as i128 * 1_000_000_000 + ((frac as u128 * 1_000_000_000 + (1 << 63)) >> 64) as i128
}

/// A timestamp as ISO 8601 UTC with nanoseconds.
fn iso_utc(sec: i64, frac: u64) -> String {
    iso_utc_ns(time_ns(sec, frac))
}

/// Nanoseconds since 1904 as ISO 8601 UTC.
fn iso_utc_ns(ns_1904: i128) -> String {
    let ns = ns_1904 - EPOCH_1904_TO_UNIX_S as i128 * 1_000_000_000;
    let secs = ns.div_euclid(1_000_000_000) as i64;
    let sub = ns.rem_euclid(1_000_000_000);
    let (days, tod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{sub:09}Z",
        tod / 3600,
        tod / 60 % 60,
        tod % 60
    )
}

/// Bounds-checked reader of a segment's metadata.
struct Meta<'a> {
    buf: &'a [u8],
    pos: usize,
    be: bool,
}

impl<'a> Meta<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.buf.len() - self.pos < n {
            return Err(format!(
                "metadata ends {} bytes early (a damaged length)",
                n - (self.buf.len() - self.pos)
            ));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], String> {
        Ok(self.take(N)?.try_into().unwrap())
    }

    fn u32(&mut self) -> Result<u32, String> {
        let b = self.bytes::<4>()?;
        Ok(if self.be {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn u64(&mut self) -> Result<u64, String> {
        let b = self.bytes::<8>()?;
        Ok(if self.be {
            u64::from_be_bytes(b)
        } else {
            u64::from_le_bytes(b)
        })
    }

    fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let b = self.take(n)?;
        Ok(String::from_utf8_lossy(b).into_owned())
    }

    fn prop(&mut self, code: u32) -> Result<Prop, String> {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let b = self.bytes::<$n>()?;
                Prop::Num(if self.be {
                    <$t>::from_be_bytes(b)
                } else {
                    <$t>::from_le_bytes(b)
                } as f64)
            }};
        }
        Ok(match code {
            1 => num!(i8, 1),
            2 => num!(i16, 2),
            3 => num!(i32, 4),
            4 => num!(i64, 8),
            5 => num!(u8, 1),
            6 => num!(u16, 2),
            7 => num!(u32, 4),
            8 => num!(u64, 8),
            9 | 0x19 => num!(f32, 4),
            10 | 0x1A => num!(f64, 8),
            0x20 => Prop::Str(self.string()?),
            0x21 => Prop::Bool(self.take(1)?[0] != 0),
            0x44 => {
                let (a, b) = (self.u64()?, self.u64()?);
                // Little endian: fractions first, then seconds; big endian the other way round.
                if self.be {
                    Prop::Time(a as i64, b)
                } else {
                    Prop::Time(b as i64, a)
                }
            }
            0x08_000C => {
                self.take(8)?;
                Prop::Other
            }
            0x10_000D => {
                self.take(16)?;
                Prop::Other
            }
            other => {
                return Err(format!(
                    "a property of type {} cannot be read",
                    type_name(other)
                ))
            }
        })
    }
}

/// A TDMS object (root, group or channel) as known so far.
#[derive(Debug, Clone)]
struct Obj {
    /// `Group/Channel`, `Group`, or empty for the root.
    name: String,
    depth: usize,
    /// Data type code and values per chunk of its last raw data index.
    index: Option<(u32, u64)>,
    props: Vec<(String, Prop)>,
}

impl Obj {
    fn prop(&self, key: &str) -> Option<&Prop> {
        self.props.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    fn set_prop(&mut self, key: String, value: Prop) {
        match self.props.iter_mut().find(|(k, _)| *k == key) {
            Some(p) => p.1 = value,
            None => self.props.push((key, value)),
        }
    }
}

/// An object path `/'Group'/'Channel'` as its components (quotes doubled inside names).
fn path_parts(path: &str) -> Vec<String> {
    let mut parts = Vec::new();
    let b: Vec<char> = path.chars().collect();
    let mut i = 0;
    while i < b.len() {
        if b[i] == '/' && b.get(i + 1) == Some(&'\'') {
            i += 2;
            let mut name = String::new();
            while i < b.len() {
                if b[i] == '\'' {
                    if b.get(i + 1) == Some(&'\'') {
                        name.push('\'');
                        i += 2;
                        continue;
                    }
                    i += 1;
                    break;
                }
                name.push(b[i]);
                i += 1;
            }
            parts.push(name);
        } else {
            i += 1;
        }
    }
    parts
}

/// Where a segment's values of one object go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Channel(usize),
    Time,
}

/// One object's raw data in a segment.
#[derive(Debug, Clone)]
struct SegChan {
    obj: usize,
    code: u32,
    /// Values per chunk.
    n: u64,
    /// Contiguous: byte offset of its values in a chunk; interleaved: within a row.
    offset: u64,
}

/// Decoded values of one piece: per object with data, where they go and the values.
type Runs = Vec<(Slot, Vec<f64>)>;

/// A segment being read.
#[derive(Debug)]
struct SegPlan {
    index: u64,
    start: u64,
    raw_start: u64,
    interleaved: bool,
    be: bool,
    chans: Vec<SegChan>,
    chunk_size: u64,
    row_bytes: u64,
    /// Complete chunks in the file.
    full_chunks: u64,
    /// Bytes of a last, partial chunk (a cut file or a damaged segment).
    partial: u64,
    /// What is wrong after this segment's readable data.
    fault: Option<ErrorKind>,
    /// Reading position: chunk, and value index within it.
    chunk: u64,
    pos: u64,
}

/// Streaming TDMS reader.
pub struct TdmsSource {
    path: PathBuf,
    file: File,
    file_len: u64,
    header: Header,
    objects: Vec<Obj>,
    by_path: HashMap<String, usize>,
    /// The previous segment's object list: (object, has data).
    list: Vec<(usize, bool)>,
    slots: HashMap<usize, Slot>,
    /// Next segment's offset; `None` after the last.
    next_offset: Option<u64>,
    segments: u64,
    interleaved_segments: u64,
    big_endian_segments: u64,
    version: u32,
    cur: Option<SegPlan>,
    /// Per channel: scale chain (slope, intercept) applied in order.
    scales: Vec<Vec<(f64, f64)>>,
    /// Per channel: type name for messages.
    types: Vec<u32>,
    /// Per channel: time of its first sample, ns on the file's clock.
    start_ns: Vec<i64>,
    /// Per channel: values delivered so far.
    cursor: Vec<u64>,
    /// The time channel, when it gives the clock: its object, ns per unit, first time, values
    /// seen.
    time: Option<TimeChannel>,
    /// Runs read while opening (to find the period from a time channel), fed first.
    staged: Vec<(Slot, Vec<f64>)>,
    aligner: Aligner,
    /// The block length asked for ([`BlockSource::set_block_len`]); else the profile's.
    len_asked: Option<usize>,
    lag_limit: u64,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    buf: Vec<u8>,
    bytes_read: u64,
    describe: Vec<String>,
    error: Option<TelemetryError>,
    eof: bool,
    done: bool,
}

#[derive(Debug, Clone)]
struct TimeChannel {
    name: String,
    factor: f64,
    scale: Vec<(f64, f64)>,
    code: u32,
    t0_ns: Option<i64>,
    seen: u64,
}

impl TdmsSource {
    /// Open a file; `range_s` keeps only samples with `from <= t <= to` (seconds from the first
    /// sample).
    pub fn open(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Result<Self> {
        let (from_ns, to_ns) = crate::range_ns(path, range_s)?;
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let file_len = file
            .metadata()
            .map_err(|e| TelemetryError::io(path, "cannot read", e))?
            .len();
        let mut src = Self {
            path: path.to_path_buf(),
            file,
            file_len,
            header: Header {
                channels: vec![],
                period_ns: 0,
                comments: vec![],
            },
            objects: vec![],
            by_path: HashMap::new(),
            list: vec![],
            slots: HashMap::new(),
            next_offset: Some(0),
            segments: 0,
            interleaved_segments: 0,
            big_endian_segments: 0,
            version: 0,
            cur: None,
            scales: vec![],
            types: vec![],
            start_ns: vec![],
            cursor: vec![],
            time: None,
            staged: vec![],
            aligner: Aligner::new(0, 1),
            len_asked: None,
            lag_limit: LAG_LIMIT,
            from_ns,
            to_ns,
            buf: Vec::new(),
            bytes_read: 0,
            describe: vec![],
            error: None,
            eof: false,
            done: false,
        };
        // Metadata-only segments, up to the first segment with data.
        let plan = loop {
            match src.read_segment()? {
                None => {
                    return Err(TelemetryError::new(
                        path,
                        Position::File,
                        ErrorKind::TdmsNoData,
                    ))
                }
                Some(p) if p.chans.is_empty() => continue,
                Some(p) => break p,
            }
        };
        src.build_header(&plan)?;
        src.cur = Some(plan);
        if src.time.is_some() {
            src.find_clock()?;
        }
        Ok(src)
    }

    /// Limit how far one channel may run ahead of another (tests).
    #[doc(hidden)]
    pub fn set_lag_limit(&mut self, samples: u64) {
        self.lag_limit = samples;
    }

    fn err_at(&self, at: u64, kind: ErrorKind) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Byte(at), kind)
    }

    fn read_at(&mut self, at: u64, n: usize) -> Result<()> {
        self.buf.resize(n, 0);
        self.file
            .seek(SeekFrom::Start(at))
            .and_then(|_| self.file.read_exact(&mut self.buf))
            .map_err(|e| TelemetryError::io(&self.path, "read failed", e))?;
        self.bytes_read = self.bytes_read.max(at + n as u64);
        Ok(())
    }

    /// Read the next segment's lead-in and metadata; `None` at the end of the file.
    fn read_segment(&mut self) -> Result<Option<SegPlan>> {
        let Some(start) = self.next_offset else {
            return Ok(None);
        };
        if start >= self.file_len {
            self.next_offset = None;
            return Ok(None);
        }
        let seg = self.segments;
        let truncated = |end: u64, len: u64| ErrorKind::TdmsTruncated {
            segment: seg,
            end,
            len,
        };
        if self.file_len - start < LEAD_IN {
            return Err(self.err_at(start, truncated(start + LEAD_IN, self.file_len)));
        }
        self.read_at(start, LEAD_IN as usize)?;
        let lead: [u8; 28] = self.buf[..28].try_into().unwrap();
        match &lead[..4] {
            b"TDSm" => {}
            b"TDSh" => return Err(self.err_at(start, ErrorKind::TdmsIndexFile)),
            other => {
                return Err(self.err_at(
                    start,
                    ErrorKind::TdmsBadTag {
                        segment: seg,
                        found: other.escape_ascii().to_string(),
                    },
                ))
            }
        }
        let toc = u32::from_le_bytes(lead[4..8].try_into().unwrap());
        let be = toc & TOC_BIG_ENDIAN != 0;
        let u32_at = |i: usize| {
            let b: [u8; 4] = lead[i..i + 4].try_into().unwrap();
            if be {
                u32::from_be_bytes(b)
            } else {
                u32::from_le_bytes(b)
            }
        };
        let u64_at = |i: usize| {
            let b: [u8; 8] = lead[i..i + 8].try_into().unwrap();
            if be {
                u64::from_be_bytes(b)
            } else {
                u64::from_le_bytes(b)
            }
        };
        let version = u32_at(8);
        let next = u64_at(12);
        let raw_off = u64_at(20);
        if version != 4712 && version != 4713 {
            return Err(self.err_at(
                start,
                ErrorKind::TdmsVersion {
                    segment: seg,
                    version,
                },
            ));
        }
        self.version = self.version.max(version);
        let bad = |what: String| ErrorKind::TdmsBadSegment { segment: seg, what };
        if raw_off > METADATA_LIMIT {
            return Err(self.err_at(
                start,
                ErrorKind::TdmsMetadataTooLong {
                    segment: seg,
                    len: raw_off,
                    limit: METADATA_LIMIT,
                },
            ));
        }
        let unclosed = next == u64::MAX;
        if !unclosed && raw_off > next {
            return Err(self.err_at(
                start,
                bad(format!(
                    "raw data offset {raw_off} is past the next segment offset {next} (a damaged length)"
                )),
            ));
        }
        let raw_start = start + LEAD_IN + raw_off;
        let seg_end = if unclosed {
            self.file_len
        } else {
            match (start + LEAD_IN).checked_add(next) {
                Some(e) => e,
                None => {
                    return Err(self.err_at(
                        start,
                        bad(format!(
                            "next segment offset {next} is past any file (a damaged length)"
                        )),
                    ))
                }
            }
        };
        if raw_start > self.file_len {
            return Err(self.err_at(start, truncated(raw_start, self.file_len)));
        }
        self.segments += 1;
        if toc & TOC_INTERLEAVED != 0 {
            self.interleaved_segments += 1;
        }
        if be {
            self.big_endian_segments += 1;
        }
        // The object list.
        if toc & TOC_META_DATA != 0 {
            self.read_at(start + LEAD_IN, raw_off as usize)?;
            let buf = std::mem::take(&mut self.buf);
            let r = self.parse_metadata(&buf, be, toc & TOC_NEW_OBJ_LIST != 0 || seg == 0, seg);
            self.buf = buf;
            if let Err(e) = r {
                let (pos, kind) = *e;
                return Err(self.err_at(start + LEAD_IN + pos as u64, kind));
            }
        } else if seg == 0 {
            return Err(self.err_at(start, bad("the first segment has no metadata".to_string())));
        }
        // The next segment, unless this one runs to (or past) the end of the file.
        self.next_offset = (!unclosed && seg_end < self.file_len).then_some(seg_end);
        // The raw data layout.
        let interleaved = toc & TOC_INTERLEAVED != 0;
        let mut chans = Vec::new();
        if toc & TOC_RAW_DATA != 0 {
            if toc & TOC_DAQMX != 0 {
                // Named by the first object with data.
                if let Some(&(o, _)) = self.list.iter().find(|(_, has)| *has) {
                    return Err(self.err_at(
                        start,
                        ErrorKind::TdmsDaqmx {
                            channel: self.objects[o].name.clone(),
                        },
                    ));
                }
            }
            let mut offset = 0u64;
            for &(o, has) in &self.list {
                if !has {
                    continue;
                }
                let (code, n) = self.objects[o]
                    .index
                    .expect("an object with data has an index");
                chans.push(SegChan {
                    obj: o,
                    code,
                    n,
                    offset,
                });
                let size = DataType::of_code(code).map(|t| t.size() as u64);
                let Some(size) = size else {
                    // Unreadable layout: refused when the channel is looked at (header or
                    // plan), naming it.
                    offset = u64::MAX;
                    continue;
                };
                if offset == u64::MAX {
                    continue;
                }
                offset = match (if interleaved {
                    Some(size)
                } else {
                    n.checked_mul(size)
                })
                .and_then(|s| offset.checked_add(s))
                {
                    Some(o) => o,
                    None => {
                        return Err(self.err_at(
                            start,
                            bad(format!(
                                "{n} values per chunk is past any file (a damaged length)"
                            )),
                        ))
                    }
                };
            }
        }
        let mut plan = SegPlan {
            index: seg,
            start,
            raw_start,
            interleaved,
            be,
            chans,
            chunk_size: 0,
            row_bytes: 0,
            full_chunks: 0,
            partial: 0,
            fault: None,
            chunk: 0,
            pos: 0,
        };
        if plan.chans.is_empty() {
            return Ok(Some(plan));
        }
        // Unsupported types: named when the header is built or the plan checked.
        if plan
            .chans
            .iter()
            .any(|c| DataType::of_code(c.code).is_none())
        {
            return Ok(Some(plan));
        }
        if interleaved {
            let n0 = plan.chans[0].n;
            if plan.chans.iter().any(|c| c.n != n0) {
                let detail = plan
                    .chans
                    .iter()
                    .map(|c| format!("`{}` {}", self.objects[c.obj].name, c.n))
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(self.err_at(
                    start,
                    bad(format!(
                        "interleaved channels have different lengths ({detail})"
                    )),
                ));
            }
            plan.row_bytes = plan
                .chans
                .iter()
                .map(|c| DataType::of_code(c.code).unwrap().size() as u64)
                .sum();
            plan.chunk_size = match plan.row_bytes.checked_mul(n0) {
                Some(s) => s,
                None => {
                    return Err(self.err_at(
                        start,
                        bad(format!(
                            "{n0} values per chunk is past any file (a damaged length)"
                        )),
                    ))
                }
            };
        } else {
            let last = plan.chans.last().unwrap();
            plan.chunk_size =
                last.offset + last.n * DataType::of_code(last.code).unwrap().size() as u64;
        }
        let declared = seg_end.saturating_sub(raw_start);
        let avail = seg_end.min(self.file_len).saturating_sub(raw_start);
        if plan.chunk_size == 0 {
            if declared > 0 {
                return Err(self.err_at(
                    start,
                    bad(format!(
                        "{declared} bytes of raw data but its channels hold no values"
                    )),
                ));
            }
            plan.chans.clear();
            return Ok(Some(plan));
        }
        plan.full_chunks = avail / plan.chunk_size;
        plan.partial = avail % plan.chunk_size;
        if seg_end > self.file_len {
            plan.fault = Some(truncated(seg_end, self.file_len));
        } else if plan.partial > 0 {
            plan.fault = Some(if unclosed {
                truncated(
                    raw_start + (plan.full_chunks + 1) * plan.chunk_size,
                    self.file_len,
                )
            } else {
                bad(format!(
                    "raw data of {declared} bytes is not a whole number of {}-byte chunks",
                    plan.chunk_size
                ))
            });
        }
        Ok(Some(plan))
    }

    /// Update the objects and the object list from one segment's metadata. Errors carry their
    /// offset in the metadata.
    fn parse_metadata(
        &mut self,
        buf: &[u8],
        be: bool,
        new_list: bool,
        seg: u64,
    ) -> Result<(), Box<(usize, ErrorKind)>> {
        let mut m = Meta { buf, pos: 0, be };
        let bad = |what: String| ErrorKind::TdmsBadSegment { segment: seg, what };
        let mut list = if new_list {
            Vec::new()
        } else {
            self.list.clone()
        };
        let n_objects = m.u32().map_err(|e| Box::new((0, bad(e))))?;
        for k in 0..n_objects {
            let at = m.pos;
            let path = m.string().map_err(|e| Box::new((at, bad(e))))?;
            let id = match self.by_path.get(&path) {
                Some(&id) => id,
                None => {
                    let parts = path_parts(&path);
                    self.objects.push(Obj {
                        name: parts.join("/"),
                        depth: parts.len(),
                        index: None,
                        props: vec![],
                    });
                    self.by_path.insert(path.clone(), self.objects.len() - 1);
                    self.objects.len() - 1
                }
            };
            let at = m.pos;
            let index = m.u32().map_err(|e| Box::new((at, bad(e))))?;
            let has = match index {
                INDEX_NONE => false,
                INDEX_SAME => {
                    if self.objects[id].index.is_none() {
                        return Err(Box::new((
                            at,
                            bad(format!(
                                "object `{}` reuses a raw data index it never had",
                                self.objects[id].name
                            )),
                        )));
                    }
                    true
                }
                i if INDEX_DAQMX.contains(&i) => {
                    return Err(Box::new((
                        at,
                        ErrorKind::TdmsDaqmx {
                            channel: self.objects[id].name.clone(),
                        },
                    )))
                }
                len => {
                    let parse = |m: &mut Meta| -> Result<(u32, u32, u64), String> {
                        if len < 20 {
                            return Err(format!("raw data index of {len} bytes (at least 20)"));
                        }
                        let code = m.u32()?;
                        let dim = m.u32()?;
                        let n = m.u64()?;
                        m.take(len as usize - 20)?;
                        Ok((code, dim, n))
                    };
                    let (code, dim, n) = parse(&mut m).map_err(|e| Box::new((at, bad(e))))?;
                    if dim != 1 {
                        return Err(Box::new((
                            at,
                            bad(format!(
                                "object `{}` has array dimension {dim} (TDMS defines 1)",
                                self.objects[id].name
                            )),
                        )));
                    }
                    if let Some((old, _)) = self.objects[id].index {
                        if old != code {
                            return Err(Box::new((
                                at,
                                ErrorKind::TdmsTypeChange {
                                    channel: self.objects[id].name.clone(),
                                    segment: seg,
                                    from: type_name(old),
                                    to: type_name(code),
                                },
                            )));
                        }
                    }
                    self.objects[id].index = Some((code, n));
                    true
                }
            };
            match list.iter_mut().find(|(o, _)| *o == id) {
                Some(e) => e.1 = has,
                None => list.push((id, has)),
            }
            let at = m.pos;
            let n_props = m.u32().map_err(|e| Box::new((at, bad(e))))?;
            for _ in 0..n_props {
                let at = m.pos;
                let r = (|| {
                    let key = m.string()?;
                    let code = m.u32()?;
                    let value = m.prop(code).map_err(|e| format!("property `{key}`: {e}"))?;
                    Ok::<_, String>((key, value))
                })();
                let (key, value) = r.map_err(|e| {
                    Box::new((
                        at,
                        bad(format!("object {k} `{}`: {e}", self.objects[id].name)),
                    ))
                })?;
                self.objects[id].set_prop(key, value);
            }
        }
        self.list = list;
        Ok(())
    }

    /// The channels, their units, scales and clock from the first segment with data.
    fn build_header(&mut self, plan: &SegPlan) -> Result<()> {
        let at = plan.start;
        let root = self.objects.iter().position(|o| o.depth == 0);
        let group_of = |s: &Self, o: usize| {
            let g = s.objects[o]
                .name
                .split('/')
                .next()
                .unwrap_or("")
                .to_string();
            s.objects.iter().position(|x| x.depth == 1 && x.name == g)
        };
        // Which channel gives the clock.
        let all_waveform = plan.chans.iter().all(|c| {
            self.objects[c.obj]
                .prop("wf_increment")
                .and_then(Prop::num)
                .is_some()
        });
        let mut time_obj = None;
        if !all_waveform {
            time_obj = plan.chans.iter().find_map(|c| {
                let o = &self.objects[c.obj];
                let bare = o.name.rsplit('/').next().unwrap_or("");
                let unit = o.prop("unit_string").and_then(Prop::text).unwrap_or("");
                let factor = time_column_factor(bare).or_else(|| {
                    let t = bare.eq_ignore_ascii_case("time") || bare.eq_ignore_ascii_case("t");
                    match unit.trim() {
                        "s" if t => Some(1e9),
                        "ms" if t => Some(1e6),
                        _ => None,
                    }
                });
                factor.map(|f| (c.obj, f))
            });
            if time_obj.is_none() {
                let c = plan
                    .chans
                    .iter()
                    .find(|c| self.objects[c.obj].prop("wf_increment").is_none())
                    .unwrap();
                return Err(self.err_at(
                    at,
                    ErrorKind::TdmsNoTiming {
                        channel: self.objects[c.obj].name.clone(),
                    },
                ));
            }
        }
        let mut channels = Vec::new();
        let mut period: Option<(u64, String)> = None;
        for c in &plan.chans {
            let o = &self.objects[c.obj];
            let name = o.name.clone();
            if DataType::of_code(c.code).is_none() {
                return Err(self.err_at(
                    at,
                    ErrorKind::TdmsUnsupportedType {
                        channel: name,
                        data_type: type_name(c.code),
                    },
                ));
            }
            let scale = {
                let chain = [Some(c.obj), group_of(self, c.obj), root];
                let mut found = None;
                for p in chain.into_iter().flatten() {
                    match scaling(&self.objects[p]) {
                        Ok(None) => continue,
                        Ok(Some(s)) => {
                            found = Some(s);
                            break;
                        }
                        Err(detail) => {
                            return Err(self.err_at(
                                at,
                                ErrorKind::TdmsScaling {
                                    channel: name,
                                    detail,
                                },
                            ))
                        }
                    }
                }
                found.unwrap_or_default()
            };
            if let Some((tobj, factor)) = time_obj {
                if tobj == c.obj {
                    self.time = Some(TimeChannel {
                        name,
                        factor,
                        scale,
                        code: c.code,
                        t0_ns: None,
                        seen: 0,
                    });
                    self.slots.insert(c.obj, Slot::Time);
                    continue;
                }
            } else {
                let inc = o.prop("wf_increment").and_then(Prop::num).unwrap();
                let p = (inc * 1e9).round();
                if !(1.0..9e18).contains(&p) {
                    return Err(self.err_at(
                        at,
                        ErrorKind::TdmsTiming {
                            channel: name,
                            what: format!("wf_increment {inc} s is not a sample period"),
                        },
                    ));
                }
                let p = p as u64;
                match &period {
                    None => period = Some((p, name.clone())),
                    Some((fp, first)) if *fp != p => {
                        return Err(self.err_at(
                            at,
                            ErrorKind::TdmsPeriodMismatch {
                                channel: name,
                                period_ns: p,
                                first: first.clone(),
                                file_period_ns: *fp,
                            },
                        ))
                    }
                    _ => {}
                }
            }
            self.slots.insert(c.obj, Slot::Channel(channels.len()));
            let bare = name.rsplit('/').next().unwrap_or("").to_string();
            let unit = o
                .prop("unit_string")
                .and_then(Prop::text)
                .map(str::trim)
                .filter(|u| !u.is_empty())
                .map(str::to_string)
                .or_else(|| unit_from_name(&bare).map(str::to_string))
                .unwrap_or_default();
            channels.push(Channel {
                topic: format!("/{name}"),
                name,
                unit,
                sensor: o
                    .prop("description")
                    .and_then(Prop::text)
                    .unwrap_or("")
                    .to_string(),
            });
            self.scales.push(scale);
            self.types.push(c.code);
        }
        if channels.is_empty() {
            return Err(self.err_at(at, ErrorKind::TdmsNoData));
        }
        // Start times: relative to the earliest channel; ignored unless every channel has one.
        let n = channels.len();
        self.start_ns = vec![0; n];
        let mut start_origin = None;
        if self.time.is_none() {
            let all = plan
                .chans
                .iter()
                .filter(|c| self.slots.get(&c.obj) != Some(&Slot::Time))
                .all(|c| {
                    matches!(
                        self.objects[c.obj].prop("wf_start_time"),
                        Some(Prop::Time(..))
                    )
                });
            let timed: Vec<&SegChan> = plan
                .chans
                .iter()
                .filter(|c| self.slots.get(&c.obj) != Some(&Slot::Time))
                .collect();
            let mut abs = Vec::with_capacity(timed.len());
            for c in &timed {
                let o = &self.objects[c.obj];
                let off_s = o.prop("wf_start_offset").and_then(Prop::num).unwrap_or(0.0);
                if off_s.is_nan() || off_s.abs() > 1e9 {
                    return Err(self.err_at(
                        at,
                        ErrorKind::TdmsTiming {
                            channel: o.name.clone(),
                            what: format!("wf_start_offset {off_s} s is not a time offset"),
                        },
                    ));
                }
                let t = match o.prop("wf_start_time") {
                    Some(Prop::Time(s, f)) if all => time_ns(*s, *f),
                    _ => 0,
                };
                abs.push(t + (off_s * 1e9).round() as i128);
            }
            let origin = abs.iter().copied().min().unwrap_or(0);
            if all {
                start_origin = Some(origin);
            }
            for (i, (s, a)) in self.start_ns.iter_mut().zip(&abs).enumerate() {
                let rel = a - origin;
                if rel > 1_000_000_000_000_000_000 {
                    return Err(TelemetryError::new(
                        &self.path,
                        Position::Byte(at),
                        ErrorKind::TdmsTiming {
                            channel: self.objects[timed[i].obj].name.clone(),
                            what: format!(
                                "starts {} s after the first channel (wf_start_time)",
                                rel / 1_000_000_000
                            ),
                        },
                    ));
                }
                *s = rel as i64;
            }
            let (p, _) = period.clone().unwrap();
            self.header.period_ns = p;
        }
        self.cursor = vec![0; n];
        // Comments: the file's properties and the start time.
        if let Some(r) = root {
            for (k, v) in &self.objects[r].props {
                self.header.comments.push(format!("tdms {k}: {}", v.show()));
            }
        }
        if let Some(origin) = start_origin {
            self.header.comments.push(format!(
                "tdms wf_start_time: {} (t = 0)",
                iso_utc_ns(origin)
            ));
        }
        self.header.channels = channels;
        self.describe_groups();
        if self.header.period_ns > 0 {
            self.start_aligner();
        }
        Ok(())
    }

    fn start_aligner(&mut self) {
        let p = self.header.period_ns;
        self.aligner = Aligner::new(self.header.channels.len(), p);
    }

    /// `wip inspect` lines: groups with their channels, units, types and rates.
    fn describe_groups(&mut self) {
        let mut groups: Vec<(String, Vec<String>)> = Vec::new();
        for (i, ch) in self.header.channels.iter().enumerate() {
            let (g, c) = ch.name.split_once('/').unwrap_or(("", ch.name.as_str()));
            let mut s = format!(
                "{c} [{}] {}",
                if ch.unit.is_empty() { "?" } else { &ch.unit },
                type_name(self.types[i])
            );
            if !self.scales[i].is_empty() {
                let terms: Vec<String> = self.scales[i]
                    .iter()
                    .map(|(a, b)| format!("{a:?}·x + {b:?}"))
                    .collect();
                s.push_str(&format!(" scaled {}", terms.join(" then ")));
            }
            match groups.iter_mut().find(|(name, _)| name == g) {
                Some((_, v)) => v.push(s),
                None => groups.push((g.to_string(), vec![s])),
            }
        }
        self.describe = groups
            .into_iter()
            .map(|(g, v)| format!("TDMS group `{g}`: {}", v.join(", ")))
            .collect();
    }

    /// With a time channel: read until it has two values, for the period and the first time.
    fn find_clock(&mut self) -> Result<()> {
        loop {
            let runs = match self.read_piece()? {
                Some(r) => r,
                None => {
                    let t = self.time.as_ref().unwrap();
                    return Err(TelemetryError::new(
                        &self.path,
                        Position::File,
                        ErrorKind::TdmsTiming {
                            channel: t.name.clone(),
                            what: "fewer than two times: no sample period".to_string(),
                        },
                    ));
                }
            };
            self.staged.extend(runs);
            let staged: usize = self.staged.iter().map(|(_, v)| v.len()).sum();
            if staged as u64 > self.lag_limit {
                let t = self.time.as_ref().unwrap();
                return Err(TelemetryError::new(
                    &self.path,
                    Position::File,
                    ErrorKind::TdmsTiming {
                        channel: t.name.clone(),
                        what: format!("fewer than two times in the first {staged} values"),
                    },
                ));
            }
            let times: Vec<f64> = self
                .staged
                .iter()
                .filter(|(s, _)| *s == Slot::Time)
                .flat_map(|(_, v)| v.iter().copied())
                .take(2)
                .collect();
            if times.len() == 2 {
                let t = self.time.as_mut().unwrap();
                let a = (times[0] * t.factor).round();
                let b = (times[1] * t.factor).round();
                if !(a.is_finite() && b.is_finite() && b > a && a.abs() < 9e18 && b.abs() < 9e18) {
                    return Err(TelemetryError::new(
                        &self.path,
                        Position::File,
                        ErrorKind::TdmsTiming {
                            channel: t.name.clone(),
                            what: format!(
                                "times {} and {} do not give a sample period",
                                times[0], times[1]
                            ),
                        },
                    ));
                }
                t.t0_ns = Some(a as i64);
                self.header.period_ns = (b - a) as u64;
                let t0 = a as i64;
                self.start_ns.iter_mut().for_each(|s| *s = t0);
                self.start_aligner();
                return Ok(());
            }
        }
    }

    /// Decode the next piece of raw data: runs of values per slot, or `None` at the end of the
    /// file. A fault found on the way is returned after the data before it.
    fn read_piece(&mut self) -> Result<Option<Runs>> {
        loop {
            if self.cur.is_none() {
                match self.read_segment()? {
                    None => return Ok(None),
                    Some(p) => {
                        self.check_plan(&p)?;
                        self.cur = Some(p);
                    }
                }
            }
            let plan = self.cur.as_mut().unwrap();
            let partial = plan.chunk == plan.full_chunks;
            if plan.chans.is_empty()
                || plan.chunk > plan.full_chunks
                || (partial && plan.partial == 0)
            {
                let plan = self.cur.take().unwrap();
                if let Some(kind) = plan.fault {
                    return Err(self.err_at(plan.start, kind));
                }
                continue;
            }
            let chunk_start = plan.raw_start + plan.chunk * plan.chunk_size;
            // Values per channel in this chunk (fewer in a partial chunk).
            let avail = |c: &SegChan, plan: &SegPlan| -> u64 {
                if !partial {
                    return c.n;
                }
                let size = DataType::of_code(c.code).unwrap().size() as u64;
                if plan.interleaved {
                    plan.partial / plan.row_bytes
                } else {
                    (plan.partial.saturating_sub(c.offset) / size).min(c.n)
                }
            };
            let counts: Vec<u64> = plan.chans.iter().map(|c| avail(c, plan)).collect();
            let max_n = counts.iter().copied().max().unwrap_or(0);
            if plan.pos >= max_n {
                plan.chunk += 1;
                plan.pos = 0;
                continue;
            }
            let j = plan.pos;
            let mut runs = Vec::with_capacity(plan.chans.len());
            let plan_chans = plan.chans.clone();
            let (interleaved, be, row_bytes) = (plan.interleaved, plan.be, plan.row_bytes);
            if interleaved {
                let k = (PIECE_BYTES as u64 / row_bytes).max(1).min(max_n - j);
                plan.pos += k;
                self.read_at(chunk_start + j * row_bytes, (k * row_bytes) as usize)?;
                for c in &plan_chans {
                    let t = DataType::of_code(c.code).unwrap();
                    let mut v = Vec::with_capacity(k as usize);
                    t.decode(
                        &self.buf[c.offset as usize..],
                        row_bytes as usize,
                        k as usize,
                        be,
                        &mut v,
                    );
                    runs.push((self.slots[&c.obj], v));
                }
            } else {
                let row: u64 = plan_chans
                    .iter()
                    .map(|c| DataType::of_code(c.code).unwrap().size() as u64)
                    .sum();
                let k = (PIECE_BYTES as u64 / row).max(1);
                plan.pos += k;
                for (c, &n) in plan_chans.iter().zip(&counts) {
                    if j >= n {
                        continue;
                    }
                    let t = DataType::of_code(c.code).unwrap();
                    let size = t.size() as u64;
                    let count = k.min(n - j);
                    self.read_at(chunk_start + c.offset + j * size, (count * size) as usize)?;
                    let mut v = Vec::with_capacity(count as usize);
                    t.decode(&self.buf, size as usize, count as usize, be, &mut v);
                    runs.push((self.slots[&c.obj], v));
                }
            }
            for (slot, v) in &mut runs {
                let scale = match slot {
                    Slot::Channel(i) => &self.scales[*i],
                    Slot::Time => &self.time.as_ref().unwrap().scale,
                };
                for &(a, b) in scale {
                    v.iter_mut().for_each(|x| *x = *x * a + b);
                }
            }
            return Ok(Some(runs));
        }
    }

    /// A later segment's channels must be the file's, with their data types.
    fn check_plan(&self, plan: &SegPlan) -> Result<()> {
        for c in &plan.chans {
            let Some(slot) = self.slots.get(&c.obj) else {
                return Err(self.err_at(
                    plan.start,
                    ErrorKind::TdmsLateChannel {
                        channel: self.objects[c.obj].name.clone(),
                        segment: plan.index,
                    },
                ));
            };
            let code = match slot {
                Slot::Channel(i) => self.types[*i],
                Slot::Time => self.time.as_ref().unwrap().code,
            };
            if code != c.code {
                return Err(self.err_at(
                    plan.start,
                    ErrorKind::TdmsTypeChange {
                        channel: self.objects[c.obj].name.clone(),
                        segment: plan.index,
                        from: type_name(code),
                        to: type_name(c.code),
                    },
                ));
            }
        }
        Ok(())
    }

    /// Hand a piece's runs to the aligner (trimmed to the time range); check the time channel
    /// and how far channels drift apart.
    fn feed(&mut self, mut runs: Vec<(Slot, Vec<f64>)>) -> Result<()> {
        let p = self.header.period_ns as i64;
        let at = self.cur.as_ref().map_or(self.bytes_read, |c| c.start);
        // The time channel first: a sample off its clock ends the data there.
        runs.sort_by_key(|(s, _)| *s != Slot::Time);
        let mut fault = None;
        let mut limit = u64::MAX;
        for (slot, vals) in runs {
            let c = match slot {
                Slot::Time => {
                    let t = self.time.as_mut().unwrap();
                    let t0 = t.t0_ns.unwrap_or(0);
                    for (k, x) in vals.iter().enumerate() {
                        let i = t.seen + k as u64;
                        let want = t0 + i as i64 * p;
                        let got = (x * t.factor).round();
                        if !(got.is_finite() && (got - want as f64).abs() * 4.0 <= p as f64) {
                            let what = format!(
                                "time {x} at sample {i} is off the sample clock (expected {} s); a TDMS time channel must not have gaps or jitter beyond 25 %: log waveform data (wf_increment)",
                                want as f64 / 1e9
                            );
                            let channel = t.name.clone();
                            fault = Some(TelemetryError::new(
                                &self.path,
                                Position::Byte(at),
                                ErrorKind::TdmsTiming { channel, what },
                            ));
                            limit = i;
                            break;
                        }
                    }
                    t.seen += vals.len() as u64;
                    continue;
                }
                Slot::Channel(c) => c,
            };
            let vals = &vals[..(limit.saturating_sub(self.cursor[c]) as usize).min(vals.len())];
            let mut t0 = self.start_ns[c] + self.cursor[c] as i64 * p;
            self.cursor[c] += vals.len() as u64;
            let mut vals: &[f64] = vals;
            if let Some(from) = self.from_ns {
                let (from, t0w, pw) = (from as i128, t0 as i128, p as i128);
                let skip =
                    ((from - t0w + pw - 1).div_euclid(pw)).clamp(0, vals.len() as i128) as usize;
                vals = &vals[skip..];
                t0 += skip as i64 * p;
            }
            if let Some(to) = self.to_ns {
                let keep = ((to as i128 - t0 as i128).div_euclid(p as i128) + 1)
                    .clamp(0, vals.len() as i128) as usize;
                vals = &vals[..keep];
            }
            if !vals.is_empty() {
                if let Err(error) = self.aligner.push(c, t0, vals) {
                    return Err(self.err_at(
                        at,
                        ErrorKind::Align {
                            topic: self.header.channels[c].topic.clone(),
                            error,
                        },
                    ));
                }
            }
        }
        if let Some(e) = fault {
            return Err(e);
        }
        let (lo, hi) = (
            (0..self.cursor.len())
                .min_by_key(|&i| self.cursor[i])
                .unwrap(),
            (0..self.cursor.len())
                .max_by_key(|&i| self.cursor[i])
                .unwrap(),
        );
        let behind = self.cursor[hi] - self.cursor[lo];
        if behind > self.lag_limit {
            return Err(self.err_at(
                at,
                ErrorKind::TdmsLag {
                    channel: self.header.channels[lo].name.clone(),
                    ahead: self.header.channels[hi].name.clone(),
                    behind,
                    limit: self.lag_limit,
                },
            ));
        }
        if let Some(to) = self.to_ns {
            let past =
                (0..self.cursor.len()).all(|c| self.start_ns[c] + self.cursor[c] as i64 * p > to);
            if past {
                self.eof = true;
            }
        }
        Ok(())
    }
}

/// The linear scale chain of an object, `None` when it has no scaling or is stored scaled.
fn scaling(o: &Obj) -> Result<Option<Vec<(f64, f64)>>, String> {
    let scale_key = |i: usize, k: &str| format!("NI_Scale[{i}]_{k}");
    let count = match o.prop("NI_Number_Of_Scales").and_then(Prop::num) {
        Some(n) => n as usize,
        None => o
            .props
            .iter()
            .filter_map(|(k, _)| {
                k.strip_prefix("NI_Scale[")?
                    .strip_suffix("]_Scale_Type")?
                    .parse::<usize>()
                    .ok()
            })
            .max()
            .map_or(0, |m| m + 1),
    };
    if count == 0 {
        return Ok(None);
    }
    let status = o
        .prop("NI_Scaling_Status")
        .and_then(Prop::text)
        .unwrap_or("unscaled");
    if status.eq_ignore_ascii_case("scaled") {
        return Ok(None);
    }
    let mut chain = Vec::new();
    let mut i = count - 1;
    for _ in 0..=count {
        let kind = o
            .prop(&scale_key(i, "Scale_Type"))
            .and_then(Prop::text)
            .ok_or_else(|| format!("scale NI_Scale[{i}] has no type (a DAQmx scaler)"))?;
        if kind != "Linear" {
            return Err(format!(
                "scale NI_Scale[{i}] is `{kind}`; wip applies only Linear scales"
            ));
        }
        let get = |k: &str| {
            o.prop(&scale_key(i, k))
                .and_then(Prop::num)
                .ok_or_else(|| format!("linear scale NI_Scale[{i}] has no {k}"))
        };
        chain.push((get("Linear_Slope")?, get("Linear_Y_Intercept")?));
        match o
            .prop(&scale_key(i, "Linear_Input_Source"))
            .and_then(Prop::num)
        {
            None => {
                chain.reverse();
                return Ok(Some(chain));
            }
            Some(s) if s == INDEX_NONE as f64 => {
                chain.reverse();
                return Ok(Some(chain));
            }
            Some(s) if s >= 0.0 && (s as usize) < count => i = s as usize,
            Some(s) => return Err(format!("scale NI_Scale[{i}] has input source {s}")),
        }
    }
    Err("the scales form a cycle".to_string())
}

impl BlockSource for TdmsSource {
    fn header(&self) -> &Header {
        &self.header
    }

    fn report(&self) -> &ReadReport {
        &self.aligner.report
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    fn describe(&self) -> Vec<String> {
        let mut v = vec![format!(
            "TDMS version {}: {} segments read ({} interleaved, {} big-endian); rate {} Hz from {}",
            self.version,
            self.segments,
            self.interleaved_segments,
            self.big_endian_segments,
            self.header.rate_hz(),
            match &self.time {
                Some(t) => format!("time channel `{}`", t.name),
                None => "wf_increment".to_string(),
            }
        )];
        v.extend(self.describe.iter().cloned());
        v
    }

    fn set_block_len(&mut self, samples: usize) {
        self.len_asked = Some(samples.max(1));
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        if self.done {
            return Ok(None);
        }
        let len = self
            .len_asked
            .unwrap_or_else(|| block_len(self.header.period_ns));
        loop {
            // Whole blocks while reading (pieces and segments need not end on a block).
            if self.aligner.ready() >= len {
                if let Some(b) = self.aligner.pop(len, false) {
                    return Ok(Some(b));
                }
            }
            if self.error.is_none() && !self.eof {
                let piece = if self.staged.is_empty() {
                    self.read_piece()
                } else {
                    Ok(Some(std::mem::take(&mut self.staged)))
                };
                match piece {
                    Ok(Some(runs)) => {
                        if let Err(e) = self.feed(runs) {
                            self.error = Some(e);
                        }
                        continue;
                    }
                    Ok(None) => self.eof = true,
                    Err(e) => self.error = Some(e),
                }
            }
            // The end: at a clean end, channels that stop early are padded with dropouts; after
            // an error only the samples every channel has come out (the complete prefix).
            if let Some(b) = self.aligner.pop(len, false) {
                return Ok(Some(b));
            }
            if let Some(b) = self.aligner.pop(len, self.error.is_none()) {
                return Ok(Some(b));
            }
            self.done = true;
            return match self.error.take() {
                Some(e) => Err(e),
                None => Ok(None),
            };
        }
    }
}
