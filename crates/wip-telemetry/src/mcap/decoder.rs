//! The reading side of an MCAP file: its records read ahead of the messages taken, its chunks
//! opened (on this thread or on chunk workers), and its messages decoded.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{MessageHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::core::error::{ErrorKind, McapKind, Position, Result, TelemetryError};

use super::chunks::{self, Opened, Opener, Openers, Spares};
use super::json::{Count, SampleBlockMsg, Stamp, Values, TOO_MANY_VALUES};
use super::profile::{
    profile_encoding, Encoding, COMMENTS, MESSAGE_VALUES_LIMIT, PERIOD_RANGE_NS, PROFILE,
    RECORD_LIMIT, SCHEMA_NAME,
};
use super::proto;

#[derive(Clone)]
pub(super) struct ChannelRec {
    pub(super) topic: String,
    pub(super) schema_id: u16,
    pub(super) encoding: String,
    pub(super) metadata: BTreeMap<String, String>,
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
pub(super) struct Msg {
    pub(super) at: u64,
    pub(super) channel: u16,
    pub(super) sequence: u32,
    pub(super) t0_ns: i64,
    pub(super) period_ns: u64,
    pub(super) len: usize,
    pub(super) values: Vec<f64>,
}

/// What the [`Decoder`] found next: a message, or the file's comments.
pub(super) enum Event {
    Msg(Msg),
    /// The file's `wip.comments` metadata record.
    Comments(Vec<String>),
}

/// Reads the records of a file, has its chunks checked and decompressed, and decodes messages:
/// What is wrong with the descriptor of a protobuf `wip.SampleBlock` schema, if anything.
pub(super) fn schema_problem(name: &str, encoding: &str, data: &[u8]) -> Option<String> {
    (name == SCHEMA_NAME && encoding == proto::ENCODING)
        .then(|| proto::check_schema(data).err())
        .flatten()
}

/// the part of [`McapSource`] that reads ahead of the messages taken. Its schemas, channels and
/// read offset are those as of the last record taken, so the source reads them from it.
///
/// The file's records are read with chunks whole; each chunk is opened ([`Opener::open`]:
/// decompressed, checked, cut into records) on the caller's thread or, with chunk workers
/// ([`Decoder::chunk_threads`]), on those, up to [`CHUNKS_AHEAD`] per worker ahead of the one
/// whose records are being taken. Records are taken in file order either way.
pub(super) struct Decoder {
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
    pub(super) chunk_threads: usize,
    openers: Option<Openers>,
    /// Opens chunks on this thread.
    opener: Opener,
    spares: Arc<Spares>,
    /// File offset of the record being taken (of its chunk, for the records in a chunk), and
    /// of its end: where errors are placed and what the reader has read as of that record.
    record_at: u64,
    pub(super) offset: u64,
    /// Name, encoding, and what is wrong with a protobuf schema's descriptor
    /// ([`proto::check_schema`]), by schema id.
    pub(super) schemas: HashMap<u16, (String, String, Option<String>)>,
    pub(super) channels: HashMap<u16, ChannelRec>,
    /// Channel ids whose messages are checked and counted, not decoded
    /// ([`BlockSource::select`]).
    pub(super) count_only: HashSet<u16>,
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

/// The reader's error as the kind of [`TelemetryError`] it is.
fn mcap_kind(e: &mcap::McapError) -> McapKind {
    match e {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => McapKind::Truncated,
        other => McapKind::Library(other.to_string()),
    }
}

impl Decoder {
    /// A decoder of the records of `reader` (named `path` in messages): from a file's start, or
    /// with `skip_magic` from a chunk's ([`Decoder::start_at`]).
    pub(super) fn new(path: &Path, reader: Box<dyn Read + Send>, skip_magic: bool) -> Self {
        let opts = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_record_length_limit(RECORD_LIMIT)
            .with_skip_start_magic(skip_magic);
        let spares = Arc::new(Spares::default());
        Self {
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
        }
    }

    /// The reader was given the file from byte `offset` on (a chunk's start).
    pub(super) fn start_at(&mut self, offset: u64) {
        self.read_at = offset;
        self.reading_at = offset;
        self.offset = offset;
        self.record_at = offset;
    }

    /// End the read here: the chunk workers are joined and what was read ahead, and the buffers
    /// kept for reuse, are freed; what comes after is the end of the file.
    pub(super) fn stop(&mut self) {
        self.eof = true;
        self.openers = None;
        self.open = None;
        self.ahead.clear();
        self.chunks_ahead = 0;
        self.ahead_bytes = 0;
        self.spares.clear();
    }

    /// An error in the record being taken.
    fn err(&self, kind: impl Into<ErrorKind>) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Byte(self.record_at), kind)
    }

    /// Take records until the next message or the file's comments (or the end).
    pub(super) fn next_event(&mut self) -> Result<Option<Event>> {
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
                            let kind = McapKind::Library("a chunk worker stopped".into());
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
            .map_err(|e| self.err(McapKind::BadRecord(e.to_string())))?;
        match rec {
            Record::Header(h) if !h.profile.is_empty() && h.profile != PROFILE => {
                Err(TelemetryError::new(
                    &self.path,
                    Position::File,
                    McapKind::WrongProfile {
                        found: h.profile,
                        expected: PROFILE,
                    },
                ))
            }
            Record::Schema { header, data } => {
                let problem = schema_problem(&header.name, &header.encoding, &data);
                self.schemas
                    .insert(header.id, (header.name, header.encoding, problem));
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
            self.err(McapKind::UndefinedChannel {
                channel_id: h.channel_id,
            })
        })?;
        let (sname, senc, problem) = self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
        if let Some(detail) = problem {
            return Err(self.err(McapKind::SchemaFields {
                topic: ch.topic.clone(),
                schema: sname,
                detail,
            }));
        }
        let Some(encoding) = profile_encoding(&sname, &senc, &ch.encoding) else {
            return Err(self.err(McapKind::WrongSchema {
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
                McapKind::MessageTooLong {
                    topic: ch.topic.clone(),
                    sequence: h.sequence,
                    limit: MESSAGE_VALUES_LIMIT,
                }
            } else {
                McapKind::BadMessage {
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
                    proto::decode_count(data, MESSAGE_VALUES_LIMIT)
                } else {
                    proto::decode(data, MESSAGE_VALUES_LIMIT).map(|p| {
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
                    return Err(self.err(McapKind::BadTimestamp {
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
            return Err(self.err(McapKind::BadTimestamp {
                topic: ch.topic.clone(),
                sequence: h.sequence,
            }));
        }
        if !(PERIOD_RANGE_NS.0..=PERIOD_RANGE_NS.1).contains(&m.sample_period_ns) {
            return Err(self.err(McapKind::PeriodOutOfRange {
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
