//! MCAP telemetry, profile `wip.telemetry` (`docs/mcap-profile.md`).
//!
//! * One channel per sensor, schema `wip.SampleBlock`, in one of two message encodings
//!   ([`Encoding`]): `protobuf` (schema encoding `protobuf`, the message of [`crate::proto`],
//!   what `wip` writes by default) or `json` (schema encoding `jsonschema`,
//!   `{"timestamp": {"sec", "nsec"}, "sample_period_ns", "values": [number|null]}`). A reader
//!   takes both, channel by channel. `timestamp` is the block's first sample, NaN or `null` a
//!   dropout. `log_time = publish_time = timestamp` in ns, `sequence` counts blocks per channel.
//! * Channel metadata: `unit`, `sample_rate_hz`, `sensor`, and `column` (the CSV column name, so
//!   a conversion back restores it). Free-text comments are one metadata record `wip.comments`
//!   (keys `0000`, `0001`, ...).
//! * Writing: zstd chunks of about 1 MiB, all indexes and CRCs, `finish()` called explicitly.
//! * Reading streams with bounded memory (a few chunks read ahead, [`AHEAD_BYTES`] at most
//!   but for one) and validates every chunk's CRC before using its messages. Records longer
//!   than [`RECORD_LIMIT`] are refused: a chunk's record too (its compressed and its
//!   decompressed data each within the limit is not enough), and a compressed chunk that
//!   declares more decompressed. A file cut short yields its complete prefix, then an error
//!   naming the byte offset.
//! * Time-range selection reads the summary's chunk indexes and starts at the first chunk that
//!   can hold the range.
//! * With [`BlockSource::set_decode_threads`] of N ≥ 2, a file's chunks are checked and
//!   decompressed on N workers of the reader's own, up to [`CHUNKS_AHEAD`] each ahead of the
//!   chunk whose messages are being decoded; the records are read and the messages decoded
//!   and aligned on the caller's thread, in file order: the same blocks, report and errors as
//!   on one thread.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::{ErrorKind, Position, Result, TelemetryError};
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Deserialize;

use crate::atomic::AtomicFile;

mod chunks;
use crate::block::{
    block_len, with_place, Aligner, Block, BlockSource, Channel, Header, ReadReport, Role,
};
use chunks::{Opened, Opener, Openers, Spares};

pub const PROFILE: &str = "wip.telemetry";
/// Sample periods a reader accepts, ns: 1 MHz to 10 Hz, the rates the analysis accepts. A
/// period near `u64::MAX` would otherwise wrap the sample times.
pub const PERIOD_RANGE_NS: (u64, u64) = (1_000, 100_000_000);
pub const SCHEMA_NAME: &str = "wip.SampleBlock";
/// Longest record accepted when reading (a 1 MiB chunk compresses far below this).
pub const RECORD_LIMIT: usize = 64 << 20;
/// Most values one message may hold (the profile's blocks hold about 1000).
pub const MESSAGE_VALUES_LIMIT: usize = 1 << 20;
/// Most values waiting to be aligned, all channels together (128 MiB of samples).
pub const BUFFERED_VALUES_LIMIT: usize = 1 << 24;
/// How long the reader waits for a channel that has stopped delivering while the others go on,
/// s, and at most how many samples: past that the channel is silent (dropouts, reported).
pub const SILENCE_WAIT_S: f64 = 5.0;
pub const SILENCE_WAIT_SAMPLES: u64 = 1 << 20;
/// Before it fixes the channels, the reader reads ahead until some channel has a second message
/// and the messages span more than this, s: a channel whose first message comes within it is
/// found also in a stream, which has no summary naming every channel.
pub const DISCOVER_SPAN_S: f64 = 1.0;
const COMMENTS: &str = "wip.comments";

pub const SCHEMA_JSON: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"wip.SampleBlock","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0,"maximum":4294967295},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]},"sample_period_ns":{"type":"integer","minimum":1},"values":{"type":"array","items":{"type":["number","null"]}}},"required":["timestamp","sample_period_ns","values"]}"#;

/// The message encoding of the `wip.SampleBlock` messages a [`McapSink`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Packed doubles (8 bytes a value before compression): the default.
    #[default]
    Protobuf,
    /// JSON text (about 13 bytes a value before compression), for readers without protobuf.
    Json,
}

impl Encoding {
    /// The channel's `message_encoding`.
    pub fn as_str(self) -> &'static str {
        match self {
            Encoding::Protobuf => crate::proto::ENCODING,
            Encoding::Json => "json",
        }
    }
}

/// Streaming MCAP writer of the `wip.telemetry` profile.
pub struct McapSink {
    file: AtomicFile,
    writer: mcap::Writer<BufWriter<File>>,
    ids: Vec<u16>,
    seq: Vec<u32>,
    period_ns: u64,
    encoding: Encoding,
    buf: String,
    bytes: Vec<u8>,
}

impl McapSink {
    /// A writer of protobuf messages ([`Encoding::Protobuf`]).
    pub fn create(path: &Path, header: &Header) -> Result<Self> {
        Self::create_with(path, header, Encoding::default())
    }

    pub fn create_with(path: &Path, header: &Header, encoding: Encoding) -> Result<Self> {
        let mut file = AtomicFile::create(path)?;
        let w = file.take();
        let ctx = |e: mcap::McapError| {
            TelemetryError::new(
                path,
                Position::File,
                ErrorKind::Write(format!("cannot write MCAP: {e}")),
            )
        };
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(format!("wip {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .create(w)
            .map_err(ctx)?;
        if !header.comments.is_empty() {
            let metadata = header
                .comments
                .iter()
                .enumerate()
                .map(|(i, c)| (format!("{i:04}"), c.clone()))
                .collect();
            writer
                .write_metadata(&Metadata {
                    name: COMMENTS.into(),
                    metadata,
                })
                .map_err(ctx)?;
        }
        let schema = match encoding {
            Encoding::Protobuf => writer.add_schema(
                SCHEMA_NAME,
                crate::proto::ENCODING,
                &crate::proto::file_descriptor_set(),
            ),
            Encoding::Json => writer.add_schema(SCHEMA_NAME, "jsonschema", SCHEMA_JSON.as_bytes()),
        }
        .map_err(ctx)?;
        let mut ids = Vec::new();
        for ch in &header.channels {
            let mut meta = BTreeMap::new();
            meta.insert("unit".to_string(), ch.unit.clone());
            meta.insert(
                "sample_rate_hz".to_string(),
                format!("{:?}", header.rate_hz()),
            );
            meta.insert("sensor".to_string(), ch.sensor.clone());
            meta.insert("column".to_string(), ch.name.clone());
            ids.push(
                writer
                    .add_channel(schema, &ch.topic, encoding.as_str(), &meta)
                    .map_err(ctx)?,
            );
        }
        let n = ids.len();
        Ok(Self {
            file,
            writer,
            ids,
            seq: vec![0; n],
            period_ns: header.period_ns,
            encoding,
            buf: String::new(),
            bytes: Vec::new(),
        })
    }

    pub fn write_block(&mut self, b: &Block) -> Result<()> {
        use std::fmt::Write as _;
        let target = self.file.target();
        let err = |kind| TelemetryError::new(target, Position::File, kind);
        if b.t0_ns < 0 {
            return Err(err(ErrorKind::NegativeTime { t0_ns: b.t0_ns }));
        }
        let t = b.t0_ns as u64;
        let (sec, nsec) = (t / 1_000_000_000, t % 1_000_000_000);
        if sec > u32::MAX as u64 {
            return Err(err(ErrorKind::TimeTooLarge { sec }));
        }
        for (c, values) in b.values.iter().enumerate() {
            let data: &[u8] = match self.encoding {
                Encoding::Protobuf => {
                    self.bytes.clear();
                    crate::proto::encode(&mut self.bytes, b.t0_ns, self.period_ns, values);
                    &self.bytes
                }
                Encoding::Json => {
                    self.buf.clear();
                    let _ = write!(
                        self.buf,
                        r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"sample_period_ns":{},"values":["#,
                        self.period_ns
                    );
                    for (i, x) in values.iter().enumerate() {
                        if i > 0 {
                            self.buf.push(',');
                        }
                        if x.is_finite() {
                            let _ = write!(self.buf, "{x:?}");
                        } else {
                            self.buf.push_str("null");
                        }
                    }
                    self.buf.push_str("]}");
                    self.buf.as_bytes()
                }
            };
            let header = MessageHeader {
                channel_id: self.ids[c],
                sequence: self.seq[c],
                log_time: t,
                publish_time: t,
            };
            self.writer
                .write_to_known_channel(&header, data)
                .map_err(|e| err(ErrorKind::Write(format!("MCAP write failed: {e}"))))?;
            self.seq[c] += 1;
        }
        Ok(())
    }

    /// Write the summary, indexes and footer (explicitly: the crate's Drop swallows errors) and
    /// move the file into place.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().map_err(|e| {
            TelemetryError::new(
                self.file.target(),
                Position::File,
                ErrorKind::Write(format!("cannot finish MCAP: {e}")),
            )
        })?;
        let w = self.writer.into_inner();
        self.file.commit_file(w)
    }
}

#[derive(Deserialize)]
struct Stamp {
    sec: u32,
    nsec: u32,
}

#[derive(Deserialize)]
struct SampleBlockMsg<V> {
    timestamp: Stamp,
    sample_period_ns: u64,
    values: V,
}

/// The start of the decoding error of a message over [`MESSAGE_VALUES_LIMIT`].
const TOO_MANY_VALUES: &str = "wip: too many values";

/// A message's values, `null` as NaN, refused past [`MESSAGE_VALUES_LIMIT`] before they are
/// all in memory.
struct Values(Vec<f64>);

impl<'de> Deserialize<'de> for Values {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Values;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an array of numbers or nulls")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Values, A::Error> {
                let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
                while let Some(x) = seq.next_element::<Option<f64>>()? {
                    if v.len() == MESSAGE_VALUES_LIMIT {
                        return Err(serde::de::Error::custom(TOO_MANY_VALUES));
                    }
                    v.push(x.unwrap_or(f64::NAN));
                }
                Ok(Values(v))
            }
        }
        d.deserialize_seq(V)
    }
}

/// How many values a message holds, counted without reading them as numbers (any JSON value
/// counts), refused past [`MESSAGE_VALUES_LIMIT`] as [`Values`] are.
struct Count(usize);

impl<'de> Deserialize<'de> for Count {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Count;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an array of numbers or nulls")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Count, A::Error> {
                let mut n = 0usize;
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    if n == MESSAGE_VALUES_LIMIT {
                        return Err(serde::de::Error::custom(TOO_MANY_VALUES));
                    }
                    n += 1;
                }
                Ok(Count(n))
            }
        }
        d.deserialize_seq(V)
    }
}

/// The profile's encoding of a channel with schema `name` (`schema_encoding`) and
/// `message_encoding`, if it is one.
fn profile_encoding(name: &str, schema_encoding: &str, message_encoding: &str) -> Option<Encoding> {
    if name != SCHEMA_NAME {
        return None;
    }
    match (schema_encoding, message_encoding) {
        ("protobuf", "protobuf") => Some(Encoding::Protobuf),
        // An empty schema encoding is MCAP's self-describing JSON.
        ("jsonschema" | "", "json") => Some(Encoding::Json),
        _ => None,
    }
}

#[derive(Clone)]
struct ChannelRec {
    topic: String,
    schema_id: u16,
    encoding: String,
    metadata: BTreeMap<String, String>,
}

impl From<mcap::records::Channel> for ChannelRec {
    fn from(c: mcap::records::Channel) -> Self {
        Self {
            topic: c.topic,
            schema_id: c.schema_id,
            encoding: c.message_encoding,
            metadata: c.metadata,
        }
    }
}

/// One decoded message: channel id, first-sample time, period, values (none for a channel
/// not selected), their number, and the file offset of its record (of the chunk that holds
/// it).
struct Msg {
    at: u64,
    channel: u16,
    sequence: u32,
    t0_ns: i64,
    period_ns: u64,
    len: usize,
    values: Vec<f64>,
}

/// What the [`Decoder`] found next: a message, or the file's comments.
enum Event {
    Msg(Msg),
    /// The file's `wip.comments` metadata record.
    Comments(Vec<String>),
}

/// Reads the records of a file, has its chunks checked and decompressed, and decodes messages:
/// the part of [`McapSource`] that reads ahead of the messages taken. Its schemas, channels and
/// read offset are those as of the last record taken, so the source reads them from it.
///
/// The file's records are read with chunks whole; each chunk is opened ([`Opener::open`]:
/// decompressed, checked, cut into records) on the caller's thread or, with chunk workers
/// ([`Decoder::chunk_threads`]), on those, up to [`CHUNKS_AHEAD`] per worker ahead of the one
/// whose records are being taken. Records are taken in file order either way.
struct Decoder {
    path: PathBuf,
    file: BufReader<Box<dyn Read + Send>>,
    reader: LinearReader,
    /// Bytes handed to the reader so far (file offset of the read position).
    read_at: u64,
    /// File offset of the record the reader is reading: it is given exactly the bytes it
    /// asks for, so the first request after a record is the next record's start.
    reading_at: u64,
    after_record: bool,
    /// The bytes read for the record being read (what the reader was given since its start).
    record: Vec<u8>,
    /// The reader has ended (the end of the file, or an error, which is in `ahead`).
    read_done: bool,
    /// Records read and not yet taken, in file order.
    ahead: VecDeque<Item>,
    /// Chunks among them, and the memory they all hold ([`Item::bytes`]).
    chunks_ahead: usize,
    ahead_bytes: usize,
    /// The chunk whose records are being taken, and the next one's index.
    open: Option<(Opened, usize)>,
    /// Workers to open chunks on (none: on this thread), started at the first chunk read once
    /// they are asked for ([`BlockSource::set_decode_threads`]; a file's first chunks may be
    /// read before, while its channels are discovered), and stopped with [`Self::stop`].
    chunk_threads: usize,
    openers: Option<Openers>,
    /// Opens chunks on this thread.
    opener: Opener,
    spares: Arc<Spares>,
    /// File offset of the record being taken (of its chunk, for the records in a chunk), and
    /// of its end: where errors are placed and what the reader has read as of that record.
    record_at: u64,
    offset: u64,
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, ChannelRec>,
    /// Channel ids whose messages are checked and counted, not decoded
    /// ([`BlockSource::select`]).
    count_only: HashSet<u16>,
    eof: bool,
}

/// With chunk workers, at most this many chunks per worker are read ahead of the one being
/// taken (each about 1 MiB once decompressed, in files `wip` writes), at most
/// [`RECORDS_AHEAD`] records of any kind (a file whose messages are outside chunks), and at
/// most [`AHEAD_BYTES`] of them (a chunk counted with its declared decompressed size): always
/// one, however large.
pub const CHUNKS_AHEAD: usize = 2;
pub const RECORDS_AHEAD: usize = 256;
pub const AHEAD_BYTES: usize = 16 << 20;

/// A record of the file as read, not yet taken: where it starts and ends in the file, and the
/// memory it holds ([`AHEAD_BYTES`]).
struct Item {
    at: u64,
    end: u64,
    bytes: usize,
    what: Found,
}

enum Found {
    /// A record outside chunks: opcode and body.
    Record(u8, Vec<u8>),
    /// A chunk, opened already, or handed to the next chunk worker in turn.
    Chunk(Option<Opened>),
    /// The error that ended the reading.
    Failed(TelemetryError),
}

/// Streaming reader of `wip.telemetry` MCAP files.
pub struct McapSource {
    path: PathBuf,
    decoder: Box<Decoder>,
    /// The source is a regular file: its reads never wait for a writer, so reading chunks
    /// ahead delays no record (a stream's records come out as soon as they are read).
    regular: bool,
    order: HashMap<u16, usize>,
    /// Per header channel: not selected ([`BlockSource::select`]), its messages counted only.
    counted: Vec<bool>,
    last_seq: HashMap<u16, u32>,
    header: Header,
    aligner: Aligner,
    pending: std::collections::VecDeque<Msg>,
    block_len: usize,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    eof: bool,
    error: Option<TelemetryError>,
    done: bool,
}

impl McapSource {
    /// Open a file; `range_s` keeps only samples with `from <= t <= to`.
    pub fn open(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Result<Self> {
        let open = || File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e));
        let mut f = open()?;
        let mut start = 0u64;
        let (from_ns, to_ns) = crate::range_ns(path, range_s)?;
        let summary = read_summary(&mut f);
        let mut note = None;
        if let (Some(from), Some(sum)) = (from_ns, &summary) {
            match check_chunk_index(&mut f, sum) {
                Ok(()) => start = first_chunk_at(&sum.chunks, from).unwrap_or(0),
                Err(why) => {
                    note = Some(format!(
                        "the chunk index does not match the file ({why}): read from the start"
                    ))
                }
            }
        }
        let mut data = open()?;
        if start > 0 {
            data.seek(SeekFrom::Start(start))
                .map_err(|e| TelemetryError::io(path, "seek failed", e))?;
        }
        let regular = data.metadata().is_ok_and(|m| m.is_file());
        let mut src = Self::new(path, Box::new(data), start > 0, (from_ns, to_ns));
        src.regular = regular;
        // Schemas and channels from the summary: a read that starts mid-file needs them, and
        // they name every channel, also one whose first message comes late.
        if let Some(sum) = summary {
            src.define(sum.recs);
        }
        if start > 0 {
            let dec = &mut src.decoder;
            dec.read_at = start;
            dec.reading_at = start;
            dec.offset = start;
            dec.record_at = start;
        }
        src.discover()?;
        src.aligner.report.notes.extend(note);
        Ok(src)
    }

    /// Read a stream that is not a seekable file (a pipe, a file being written): from its
    /// start, without a time range (there is no summary to seek by), on the caller's thread.
    pub fn from_reader(reader: Box<dyn Read + Send>, path: &Path) -> Result<Self> {
        let mut src = Self::new(path, reader, false, (None, None));
        src.discover()?;
        Ok(src)
    }

    fn new(
        path: &Path,
        reader: Box<dyn Read + Send>,
        skip_magic: bool,
        (from_ns, to_ns): (Option<i64>, Option<i64>),
    ) -> Self {
        let opts = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_record_length_limit(RECORD_LIMIT)
            .with_skip_start_magic(skip_magic);
        let spares = Arc::new(Spares::default());
        let dec = Decoder {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(1 << 20, reader),
            reader: LinearReader::new_with_options(opts),
            read_at: 0,
            reading_at: 0,
            after_record: true,
            record: Vec::new(),
            read_done: false,
            ahead: VecDeque::new(),
            chunks_ahead: 0,
            ahead_bytes: 0,
            open: None,
            chunk_threads: 0,
            openers: None,
            opener: Opener::new(spares.clone()),
            spares,
            record_at: 0,
            offset: 0,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            count_only: HashSet::new(),
            eof: false,
        };
        Self {
            path: path.to_path_buf(),
            decoder: Box::new(dec),
            regular: false,
            order: HashMap::new(),
            counted: Vec::new(),
            last_seq: HashMap::new(),
            header: Header {
                channels: vec![],
                period_ns: 0,
                comments: vec![],
            },
            aligner: Aligner::new(0, 1),
            pending: Default::default(),
            block_len: 1000,
            from_ns,
            to_ns,
            eof: false,
            error: None,
            done: false,
        }
    }

    fn err_at(&self, at: u64, kind: ErrorKind) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Byte(at), kind)
    }

    /// The decoder's next event; the header's comments follow it.
    fn next_event(&mut self) -> Result<Option<Event>> {
        let event = self.decoder.next_event();
        if let Ok(Some(Event::Comments(c))) = &event {
            self.header.comments = c.clone();
        }
        event
    }

    /// Take events until the next message (or the end).
    fn next_msg(&mut self) -> Result<Option<Msg>> {
        loop {
            match self.next_event()? {
                Some(Event::Msg(m)) => return Ok(Some(m)),
                Some(_) => {}
                None => return Ok(None),
            }
        }
    }
}

/// The reader's error as the kind of [`TelemetryError`] it is.
fn mcap_kind(e: &mcap::McapError) -> ErrorKind {
    match e {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => ErrorKind::Truncated,
        other => ErrorKind::Mcap(other.to_string()),
    }
}

impl Decoder {
    /// End the read here: the chunk workers are joined and what was read ahead, and the buffers
    /// kept for reuse, are freed; what comes after is the end of the file.
    fn stop(&mut self) {
        self.eof = true;
        self.openers = None;
        self.open = None;
        self.ahead.clear();
        self.chunks_ahead = 0;
        self.ahead_bytes = 0;
        self.spares.clear();
    }

    /// An error in the record being taken.
    fn err(&self, kind: ErrorKind) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Byte(self.record_at), kind)
    }

    /// Take records until the next message or the file's comments (or the end).
    fn next_event(&mut self) -> Result<Option<Event>> {
        loop {
            if self.eof {
                return Ok(None);
            }
            if let Some((mut opened, k)) = self.open.take() {
                if k < opened.record_count() {
                    let (opcode, data) = opened.record(k);
                    let event = self.take(opcode, data);
                    self.open = Some((opened, k + 1));
                    match event {
                        Ok(None) => continue,
                        other => {
                            self.eof = other.is_err();
                            return other;
                        }
                    }
                }
                if let Some(e) = opened.take_error() {
                    self.eof = true;
                    return Err(self.err(mcap_kind(&e)));
                }
                self.spares.give_data(opened.into_data());
                continue;
            }
            let workers = self.openers.as_ref().map_or(0, Openers::workers);
            while !self.read_done
                && (self.ahead.is_empty()
                    || (self.chunks_ahead < CHUNKS_AHEAD * workers
                        && self.ahead.len() < RECORDS_AHEAD
                        && self.ahead_bytes < AHEAD_BYTES))
            {
                self.read_record();
            }
            let Some(item) = self.ahead.pop_front() else {
                self.eof = true;
                self.offset = self.read_at;
                return Ok(None);
            };
            self.ahead_bytes -= item.bytes;
            self.record_at = item.at;
            self.offset = item.end;
            match item.what {
                Found::Record(opcode, data) => match self.take(opcode, &data) {
                    Ok(None) => {}
                    other => {
                        self.eof = other.is_err();
                        return other;
                    }
                },
                Found::Chunk(Some(opened)) => self.open = Some((opened, 0)),
                Found::Chunk(None) => {
                    self.chunks_ahead -= 1;
                    match self.openers.as_mut().and_then(Openers::recv) {
                        Some(opened) => self.open = Some((opened, 0)),
                        None => {
                            self.eof = true;
                            let kind = ErrorKind::Mcap("a chunk worker stopped".into());
                            return Err(self.err(kind));
                        }
                    }
                }
                Found::Failed(e) => {
                    self.eof = true;
                    return Err(e);
                }
            }
        }
    }

    /// Read the file's next record (a chunk whole, opened here or handed to a chunk worker)
    /// into `ahead`, or the error that ends the reading. A chunk cut short by the end of the
    /// file is opened as far as it goes: its records come out if its compressed data is whole,
    /// as from a reader that reads into chunks.
    fn read_record(&mut self) {
        loop {
            let Some(event) = self.reader.next_event() else {
                self.read_done = true;
                return;
            };
            let (at, end) = (self.reading_at, self.read_at);
            match event {
                Err(e) => {
                    self.read_done = true;
                    // The first record comes after the file's magic.
                    let magic = if at == 0 && self.record.starts_with(mcap::MAGIC) {
                        mcap::MAGIC.len()
                    } else {
                        0
                    };
                    let cut_chunk = matches!(e, mcap::McapError::UnexpectedEof)
                        && self.record.len() > magic + 9
                        && self.record[magic] == mcap::records::op::CHUNK;
                    if cut_chunk {
                        let mut record = std::mem::replace(&mut self.record, self.spares.record());
                        record.drain(..magic);
                        self.chunk_found(at, end, record);
                    } else {
                        let kind = mcap_kind(&e);
                        let e = TelemetryError::new(&self.path, Position::Byte(at), kind);
                        self.push(at, end, 0, Found::Failed(e));
                    }
                    return;
                }
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    if self.after_record {
                        self.reading_at = self.read_at;
                        self.after_record = false;
                        self.record.clear();
                    }
                    // The bytes go to the record kept here, then to the reader.
                    let from = self.record.len();
                    self.record.resize(from + n, 0);
                    let got = loop {
                        match self.file.read(&mut self.record[from..]) {
                            Ok(k) => break k,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => {
                                let e = TelemetryError::io(&self.path, "read failed", e);
                                self.push(at, end, 0, Found::Failed(e));
                                self.read_done = true;
                                return;
                            }
                        }
                    };
                    self.record.truncate(from + got);
                    self.reader
                        .insert(got)
                        .copy_from_slice(&self.record[from..]);
                    self.read_at += got as u64;
                    self.reader.notify_read(got);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    self.after_record = true;
                    // What was read for it, less what came before it (the file's magic).
                    let len = 9 + data.len();
                    if opcode == mcap::records::op::CHUNK {
                        let mut record = std::mem::replace(&mut self.record, self.spares.record());
                        record.drain(..record.len() - len);
                        self.chunk_found(at, end, record);
                    } else {
                        let found = Found::Record(opcode, data.to_vec());
                        self.push(at, end, len, found);
                    }
                    return;
                }
            }
        }
    }

    fn push(&mut self, at: u64, end: u64, bytes: usize, what: Found) {
        self.ahead_bytes += bytes;
        self.ahead.push_back(Item {
            at,
            end,
            bytes,
            what,
        });
    }

    /// A chunk's record, opened here or handed to the next chunk worker.
    fn chunk_found(&mut self, at: u64, end: u64, record: Vec<u8>) {
        if self.openers.is_none() && self.chunk_threads > 0 {
            self.openers = Openers::start(self.chunk_threads, &self.spares);
            if self.openers.is_none() {
                self.chunk_threads = 0;
            }
        }
        let bytes = chunks::footprint(&record);
        let found = match &mut self.openers {
            Some(o) => {
                o.send(record);
                self.chunks_ahead += 1;
                Found::Chunk(None)
            }
            None => {
                let opened = self.opener.open(&record);
                self.spares.give_record(record);
                Found::Chunk(Some(opened))
            }
        };
        self.push(at, end, bytes, found);
    }

    /// Take one record: a message or definition, or `None` for a record the reader passes
    /// over.
    fn take(&mut self, opcode: u8, data: &[u8]) -> Result<Option<Event>> {
        let rec = mcap::parse_record(opcode, data)
            .map_err(|e| self.err(ErrorKind::BadRecord(e.to_string())))?;
        match rec {
            Record::Header(h) if !h.profile.is_empty() && h.profile != PROFILE => {
                Err(TelemetryError::new(
                    &self.path,
                    Position::File,
                    ErrorKind::WrongProfile {
                        found: h.profile,
                        expected: PROFILE,
                    },
                ))
            }
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
                Ok(None)
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, ChannelRec::from(c));
                Ok(None)
            }
            Record::Metadata(m) if m.name == COMMENTS => {
                Ok(Some(Event::Comments(m.metadata.into_values().collect())))
            }
            Record::Message { header, data } => Ok(Some(Event::Msg(self.decode(&header, &data)?))),
            _ => Ok(None),
        }
    }

    fn decode(&self, h: &MessageHeader, data: &[u8]) -> Result<Msg> {
        let ch = self.channels.get(&h.channel_id).ok_or_else(|| {
            self.err(ErrorKind::UndefinedChannel {
                channel_id: h.channel_id,
            })
        })?;
        let (sname, senc) = self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
        let Some(encoding) = profile_encoding(&sname, &senc, &ch.encoding) else {
            return Err(self.err(ErrorKind::WrongSchema {
                topic: ch.topic.clone(),
                schema: sname,
                schema_encoding: senc,
                message_encoding: ch.encoding.clone(),
                profile: PROFILE,
                schema_name: SCHEMA_NAME,
            }));
        };
        let bad = |detail: String| {
            self.err(if detail.starts_with(TOO_MANY_VALUES) {
                ErrorKind::MessageTooLong {
                    topic: ch.topic.clone(),
                    sequence: h.sequence,
                    limit: MESSAGE_VALUES_LIMIT,
                }
            } else {
                ErrorKind::BadMessage {
                    topic: ch.topic.clone(),
                    sequence: h.sequence,
                    schema_name: SCHEMA_NAME,
                    detail,
                }
            })
        };
        // A channel not selected: the message is checked and its values counted, not read.
        let count_only = self.count_only.contains(&h.channel_id);
        let m: SampleBlockMsg<(usize, Vec<f64>)> = match encoding {
            Encoding::Json if count_only => {
                let m: SampleBlockMsg<Count> =
                    serde_json::from_slice(data).map_err(|e| bad(e.to_string()))?;
                SampleBlockMsg {
                    timestamp: m.timestamp,
                    sample_period_ns: m.sample_period_ns,
                    values: (m.values.0, Vec::new()),
                }
            }
            Encoding::Json => {
                let m: SampleBlockMsg<Values> =
                    serde_json::from_slice(data).map_err(|e| bad(e.to_string()))?;
                SampleBlockMsg {
                    timestamp: m.timestamp,
                    sample_period_ns: m.sample_period_ns,
                    values: (m.values.0.len(), m.values.0),
                }
            }
            Encoding::Protobuf => {
                let decoded = if count_only {
                    crate::proto::decode_count(data, MESSAGE_VALUES_LIMIT)
                } else {
                    crate::proto::decode(data, MESSAGE_VALUES_LIMIT).map(|p| {
                        let n = p.values.len();
                        (p, n)
                    })
                };
                let (p, n) = decoded.map_err(|e| {
                    bad(if e.starts_with("more than") {
                        format!("{TOO_MANY_VALUES}: {e}")
                    } else {
                        e
                    })
                })?;
                // The JSON form's ranges: seconds in u32, nanoseconds below 1e9.
                let (Ok(sec), Ok(nsec)) = (u32::try_from(p.seconds), u32::try_from(p.nanos)) else {
                    return Err(self.err(ErrorKind::BadTimestamp {
                        topic: ch.topic.clone(),
                        sequence: h.sequence,
                    }));
                };
                SampleBlockMsg {
                    timestamp: Stamp { sec, nsec },
                    sample_period_ns: p.sample_period_ns,
                    values: (n, p.values),
                }
            }
        };
        if m.timestamp.nsec >= 1_000_000_000 || m.sample_period_ns == 0 {
            return Err(self.err(ErrorKind::BadTimestamp {
                topic: ch.topic.clone(),
                sequence: h.sequence,
            }));
        }
        if !(PERIOD_RANGE_NS.0..=PERIOD_RANGE_NS.1).contains(&m.sample_period_ns) {
            return Err(self.err(ErrorKind::PeriodOutOfRange {
                topic: ch.topic.clone(),
                sequence: h.sequence,
                period_ns: m.sample_period_ns,
            }));
        }
        let t0 = m.timestamp.sec as i64 * 1_000_000_000 + m.timestamp.nsec as i64;
        Ok(Msg {
            at: self.record_at,
            channel: h.channel_id,
            sequence: h.sequence,
            t0_ns: t0,
            period_ns: m.sample_period_ns,
            len: m.values.0,
            values: m.values.1,
        })
    }
}

impl McapSource {
    /// Read ahead until every channel has shown itself (a second message of some channel, and
    /// more than [`DISCOVER_SPAN_S`] of messages), then fix the header, channels in id order: those with messages so far and every other channel
    /// of the profile's schema defined so far (the summary defines all of a file's), which are
    /// dropouts until their first message. Channels of the same topic are named by their id
    /// (`/wip/vent_pressure (channel id 3)`).
    fn discover(&mut self) -> Result<()> {
        let mut seen: Vec<u16> = Vec::new();
        let mut pending_values = 0usize;
        let mut repeated = false;
        let mut first_ns: Option<i64> = None;
        loop {
            let m = match self.next_msg() {
                Ok(Some(m)) => m,
                Ok(None) => break,
                Err(e) => {
                    if self.pending.is_empty() {
                        return Err(e);
                    }
                    self.error = Some(e);
                    break;
                }
            };
            repeated |= seen.contains(&m.channel);
            if !seen.contains(&m.channel) {
                seen.push(m.channel);
            }
            let t_first = *first_ns.get_or_insert(m.t0_ns);
            let spanned = (m.t0_ns as f64 - t_first as f64) > DISCOVER_SPAN_S * 1e9;
            pending_values += m.len;
            if pending_values > BUFFERED_VALUES_LIMIT {
                let e = self.too_much_buffered(&m, pending_values);
                if self.pending.is_empty() {
                    return Err(e);
                }
                self.error = Some(e);
                break;
            }
            self.pending.push_back(m);
            if repeated && spanned {
                break;
            }
        }
        if seen.is_empty() {
            return Err(TelemetryError::new(
                &self.path,
                Position::File,
                ErrorKind::NoMessages,
            ));
        }
        let wip_schema = |c: &ChannelRec| {
            self.decoder
                .schemas
                .get(&c.schema_id)
                .is_some_and(|(n, e)| profile_encoding(n, e, &c.encoding).is_some())
        };
        let mut defined: Vec<u16> = self
            .decoder
            .channels
            .iter()
            .filter(|(id, c)| !seen.contains(id) && wip_schema(c))
            .map(|(id, _)| *id)
            .collect();
        defined.sort_unstable();
        seen.extend(defined);
        let mut chans: Vec<(u16, Channel)> = seen
            .iter()
            .map(|id| {
                let c = &self.decoder.channels[id];
                let role = Role::of_topic(&c.topic);
                let name = c
                    .metadata
                    .get("column")
                    .cloned()
                    .filter(|s| !s.is_empty())
                    .unwrap_or_else(|| {
                        role.map_or_else(
                            || c.topic.trim_start_matches('/').replace('/', "_"),
                            |r| r.column().to_string(),
                        )
                    });
                (
                    *id,
                    Channel {
                        name,
                        topic: c.topic.clone(),
                        unit: c.metadata.get("unit").cloned().unwrap_or_default(),
                        sensor: c.metadata.get("sensor").cloned().unwrap_or_default(),
                    },
                )
            })
            .collect();
        // Channel ids follow the writer's order: keep it (a conversion keeps the column order).
        chans.sort_by_key(|(id, _)| *id);
        let notes = self.name_duplicates(&mut chans);
        for (i, (id, _)) in chans.iter().enumerate() {
            self.order.insert(*id, i);
        }
        let period = self.pending.front().map_or(1, |m| m.period_ns);
        self.header.channels = chans.into_iter().map(|(_, c)| c).collect();
        self.header.period_ns = period;
        self.block_len = block_len(period);
        self.aligner = Aligner::new(self.header.channels.len(), period);
        let wait = ((SILENCE_WAIT_S * 1e9 / period as f64) as u64).min(SILENCE_WAIT_SAMPLES);
        self.aligner.set_max_wait(wait);
        self.aligner.report.notes = notes;
        Ok(())
    }

    /// Channels that share a topic get it with their id as place; and so do their names if
    /// they are the same too. The notes say which.
    fn name_duplicates(&self, chans: &mut [(u16, Channel)]) -> Vec<String> {
        let mut notes = Vec::new();
        for field in [0, 1] {
            let get = |c: &Channel| {
                if field == 0 {
                    c.topic.clone()
                } else {
                    c.name.clone()
                }
            };
            let mut done: Vec<String> = Vec::new();
            for i in 0..chans.len() {
                let value = get(&chans[i].1);
                if done.contains(&value) {
                    continue;
                }
                let same: Vec<usize> = (0..chans.len())
                    .filter(|&j| get(&chans[j].1) == value)
                    .collect();
                if same.len() < 2 {
                    continue;
                }
                done.push(value.clone());
                let mut ids = Vec::new();
                for &j in &same {
                    let place = format!("channel id {}", chans[j].0);
                    let c = &mut chans[j].1;
                    let named = with_place(&value, &place);
                    if field == 0 {
                        c.topic = named.clone();
                    } else {
                        c.name = named.clone();
                    }
                    ids.push(format!("`{named}`"));
                }
                notes.push(format!(
                    "{} channels have the {} `{value}`: read as {}",
                    same.len(),
                    if field == 0 { "topic" } else { "column name" },
                    ids.join(", ")
                ));
            }
        }
        notes
    }

    fn too_much_buffered(&self, m: &Msg, buffered: usize) -> TelemetryError {
        self.err_at(
            m.at,
            ErrorKind::BufferLimit {
                topic: self
                    .decoder
                    .channels
                    .get(&m.channel)
                    .map_or("?", |c| c.topic.as_str())
                    .to_string(),
                sequence: m.sequence,
                buffered,
                limit: BUFFERED_VALUES_LIMIT,
            },
        )
    }

    fn feed(&mut self, m: Msg) -> Result<()> {
        let Some(&c) = self.order.get(&m.channel) else {
            return Err(self.err_at(
                m.at,
                ErrorKind::LateChannel {
                    topic: self
                        .decoder
                        .channels
                        .get(&m.channel)
                        .map_or("?", |c| c.topic.as_str())
                        .to_string(),
                },
            ));
        };
        if m.period_ns != self.header.period_ns {
            return Err(self.err_at(
                m.at,
                ErrorKind::PeriodMismatch {
                    topic: self.header.channels[c].topic.clone(),
                    period_ns: m.period_ns,
                    file_period_ns: self.header.period_ns,
                },
            ));
        }
        if let Some(&last) = self.last_seq.get(&m.channel) {
            if m.sequence > last.wrapping_add(1) {
                self.aligner.report.lost_blocks += (m.sequence - last - 1) as u64;
            }
        }
        self.last_seq.insert(m.channel, m.sequence);
        // Time range: trim the run to [from, to].
        let p = m.period_ns as i64;
        let mut t0 = m.t0_ns;
        // The samples kept, `first..first + len` of the message's.
        let (mut first, mut len) = (0usize, m.len);
        if let Some(from) = self.from_ns {
            // In i128: `from` comes from the user and may be far from any sample time.
            let (f, t, pp) = (from as i128, t0 as i128, p as i128);
            let skip = ((f - t + pp - 1).div_euclid(pp)).clamp(0, len as i128) as usize;
            first = skip;
            len -= skip;
            t0 += skip as i64 * p;
        }
        if let Some(to) = self.to_ns {
            let (to, t, pp) = (to as i128, t0 as i128, p as i128);
            len = ((to - t).div_euclid(pp) + 1).clamp(0, len as i128) as usize;
        }
        if len > 0 {
            let buffered = self.aligner.buffered() + len;
            if buffered > BUFFERED_VALUES_LIMIT {
                return Err(self.too_much_buffered(&m, buffered));
            }
            let pushed = if self.counted.get(c) == Some(&true) {
                self.aligner.push_count(c, t0, len)
            } else {
                self.aligner.push(c, t0, &m.values[first..first + len])
            };
            if let Err(error) = pushed {
                return Err(self.err_at(
                    m.at,
                    ErrorKind::Align {
                        topic: self.header.channels[c].topic.clone(),
                        error,
                    },
                ));
            }
        }
        Ok(())
    }

    /// Report the channels the aligner found silent.
    fn note_silence(&mut self) {
        for (c, t_ns) in std::mem::take(&mut self.aligner.silenced) {
            let wait_s = self.aligner_wait_s();
            let topic = self.header.channels[c].topic.clone();
            self.aligner.report.notes.push(format!(
                "channel `{topic}` has no data from t = {} s while the others go on: after waiting {wait_s} s of samples for it, its samples are dropouts",
                t_ns as f64 * 1e-9
            ));
        }
    }

    fn aligner_wait_s(&self) -> f64 {
        let p = self.header.period_ns.max(1);
        ((SILENCE_WAIT_S * 1e9 / p as f64) as u64).min(SILENCE_WAIT_SAMPLES) as f64
            * p as f64
            * 1e-9
    }

    /// Define schemas and channels (from the summary section), before the first read.
    fn define(&mut self, recs: Vec<Rec>) {
        let dec = &mut self.decoder;
        for rec in recs {
            match rec {
                Rec::Schema(id, name, enc) => {
                    dec.schemas.insert(id, (name, enc));
                }
                Rec::Channel(id, c) => {
                    dec.channels.insert(id, c);
                }
            }
        }
    }
}

enum Rec {
    Schema(u16, String, String),
    Channel(u16, ChannelRec),
}

/// A chunk index entry: first and last message time, file offset and length of the chunk.
type ChunkSpan = (u64, u64, u64, u64);

/// What the summary section holds that the reader uses.
struct Summary {
    recs: Vec<Rec>,
    chunks: Vec<ChunkSpan>,
    /// Where the summary section starts (the data section ends before it).
    start: u64,
}

/// Parse the footer and summary section: definitions and chunk indexes. Lengths from the file
/// are checked before they are used; `None` for a file without a readable summary.
fn read_summary(f: &mut File) -> Option<Summary> {
    let len = f.seek(SeekFrom::End(0)).ok()?;
    // Footer record: opcode(1) + length(8) + summary_start(8) + summary_offset_start(8) + crc(4), then magic(8).
    let footer_len = 1 + 8 + 8 + 8 + 4 + 8;
    if len < footer_len as u64 + 8 {
        return None;
    }
    f.seek(SeekFrom::End(-(footer_len as i64))).ok()?;
    let mut foot = vec![0u8; footer_len];
    f.read_exact(&mut foot).ok()?;
    if &foot[footer_len - 8..] != mcap::MAGIC || foot[0] != mcap::records::op::FOOTER {
        return None;
    }
    let summary_start = u64::from_le_bytes(foot[9..17].try_into().ok()?);
    let footer_pos = len - footer_len as u64;
    if summary_start < 8
        || summary_start >= footer_pos
        || footer_pos - summary_start > RECORD_LIMIT as u64
    {
        return None;
    }
    f.seek(SeekFrom::Start(summary_start)).ok()?;
    let mut buf = vec![0u8; (footer_pos - summary_start) as usize];
    f.read_exact(&mut buf).ok()?;
    let mut recs = Vec::new();
    let mut chunks = Vec::new();
    let mut i = 0usize;
    while i.checked_add(9)? <= buf.len() {
        let op = buf[i];
        let l = usize::try_from(u64::from_le_bytes(buf[i + 1..i + 9].try_into().ok()?)).ok()?;
        let end = i.checked_add(9)?.checked_add(l)?;
        let body = buf.get(i + 9..end)?;
        match mcap::parse_record(op, body).ok()? {
            Record::Schema { header, .. } => {
                recs.push(Rec::Schema(header.id, header.name, header.encoding))
            }
            Record::Channel(c) => recs.push(Rec::Channel(c.id, c.into())),
            Record::ChunkIndex(ci) => chunks.push((
                ci.message_start_time,
                ci.message_end_time,
                ci.chunk_start_offset,
                ci.chunk_length,
            )),
            _ => {}
        }
        i = end;
    }
    // Comments live in the data section, before the first chunk: a read that starts mid-file
    // (time-range selection) does not see them.
    Some(Summary {
        recs,
        chunks,
        start: summary_start,
    })
}

/// Check every chunk index entry against the file: the chunk lies inside the data section, the
/// record at its offset is a chunk of that length, with the entry's start and end times. Says
/// what is wrong with the first entry that fails.
fn check_chunk_index(f: &mut File, sum: &Summary) -> std::result::Result<(), String> {
    for (k, &(t_start, t_end, offset, length)) in sum.chunks.iter().enumerate() {
        let what = |why: &str| format!("entry {k}: chunk at byte {offset}, {length} bytes: {why}");
        let end = offset
            .checked_add(length)
            .filter(|&e| offset >= 8 && e <= sum.start)
            .ok_or_else(|| what("outside the data section"))?;
        let mut head = [0u8; 25];
        f.seek(SeekFrom::Start(offset))
            .and_then(|_| f.read_exact(&mut head))
            .map_err(|_| what("cannot be read"))?;
        let body_len = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
        let (start, stop) = (
            u64::from_le_bytes(head[9..17].try_into().unwrap_or_default()),
            u64::from_le_bytes(head[17..25].try_into().unwrap_or_default()),
        );
        if head[0] != mcap::records::op::CHUNK
            || body_len.checked_add(9) != Some(length)
            || end > sum.start
        {
            return Err(what("no chunk record of that length there"));
        }
        if (start, stop) != (t_start, t_end) {
            return Err(what("the chunk there has other message times"));
        }
    }
    Ok(())
}

/// File offset of the first chunk whose messages can reach `from_ns` (by the chunk index).
fn first_chunk_at(chunks: &[ChunkSpan], from_ns: i64) -> Option<u64> {
    let mut chunks = chunks.to_vec();
    chunks.sort_by_key(|c| c.2);
    let from = from_ns.max(0) as u64;
    // Blocks are stamped with their first sample: a chunk ending before `from` may still hold
    // the block that contains it, so start one chunk earlier.
    let idx = chunks.iter().position(|c| c.1 >= from)?;
    Some(chunks[idx.saturating_sub(1)].2)
}

impl BlockSource for McapSource {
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
        self.decoder.offset
    }

    fn describe(&self) -> Vec<String> {
        self.aligner.report.warnings()
    }

    /// The messages of the channels not kept are checked and counted, not decoded: the
    /// aligner places them by their sample counts, so the blocks' times and lengths stay those
    /// of the whole file.
    fn select(&mut self, keep: &[bool]) -> bool {
        if !keep.contains(&true) {
            return true;
        }
        let dec = &mut self.decoder;
        self.counted = (0..self.header.channels.len())
            .map(|c| keep.get(c) != Some(&true))
            .collect();
        dec.count_only = (self.order.iter())
            .filter(|&(_, &c)| self.counted.get(c) == Some(&true))
            .map(|(&id, _)| id)
            .collect();
        true
    }

    /// With `threads` of 2 or more, the chunks of a regular file (opened by path, with or
    /// without a time range) are checked and decompressed (most of a read's work) on `threads`
    /// workers of the source's own; the caller's thread reads the records and decodes and
    /// aligns the messages. A stream ([`McapSource::from_reader`]) is read on the caller's
    /// thread alone, so that no record waits for the chunks after it.
    fn set_decode_threads(&mut self, threads: usize) {
        if threads >= 2 && self.regular {
            self.decoder.chunk_threads = threads;
        }
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        let b = self.next_aligned();
        self.note_silence();
        if self.aligner.late_samples > 0 && self.done {
            let n = std::mem::take(&mut self.aligner.late_samples);
            self.aligner.report.notes.push(format!(
                "{n} samples came after their time had been delivered (as dropouts, or from a channel whose messages are out of time order), dropped"
            ));
        }
        b
    }
}

impl McapSource {
    fn next_aligned(&mut self) -> Result<Option<Block>> {
        if self.done {
            return Ok(None);
        }
        loop {
            if let Some(b) = self.aligner.pop(self.block_len, false) {
                return Ok(Some(b));
            }
            if let Some(m) = self.pending.pop_front() {
                if let Err(e) = self.feed(m) {
                    self.error = Some(e);
                    self.eof = true;
                }
                continue;
            }
            if self.error.is_none() && !self.eof {
                match self.next_msg() {
                    Ok(Some(m)) => {
                        if self.to_ns.is_some_and(|to| m.t0_ns > to) {
                            self.eof = true;
                            continue;
                        }
                        if let Err(e) = self.feed(m) {
                            self.error = Some(e);
                            self.eof = true;
                        }
                        continue;
                    }
                    Ok(None) => {}
                    Err(e) => self.error = Some(e),
                }
            }
            // End of the readable file. At a clean end, channels that stop early are filled
            // with NaN; after an error (a cut or damaged file) only samples every channel has
            // come out: the complete prefix.
            if let Some(b) = self.aligner.pop(self.block_len, self.error.is_none()) {
                return Ok(Some(b));
            }
            self.done = true;
            // The end of the file, an error, or the end of a time range: nothing more is read.
            self.decoder.stop();
            return match self.error.take() {
                Some(e) => Err(e),
                None => Ok(None),
            };
        }
    }
}
