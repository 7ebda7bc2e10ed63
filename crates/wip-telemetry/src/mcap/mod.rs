//! MCAP telemetry, profile `wip.telemetry` (`docs/mcap-profile.md`).
//!
//! * One channel per sensor, schema `wip.SampleBlock`, in one of two message encodings
//!   ([`Encoding`]): `protobuf` (schema encoding `protobuf`, the message of [`proto`],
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
//!
//! The parts: [`profile`] (names, limits, encodings), [`sink`] (writing), [`decoder`] (records
//! read ahead, chunks opened by [`chunks`], messages decoded: protobuf by [`proto`], JSON by
//! [`json`]), [`summary`] (the footer and chunk index); this file discovers the channels and
//! aligns their messages into blocks.

mod chunks;
mod decoder;
mod json;
mod profile;
pub mod proto;
mod sink;
mod summary;

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use crate::core::block::{
    block_len, with_place, Aligner, Block, BlockSource, Channel, Header, ReadReport, Role,
};
use crate::core::error::{ErrorKind, McapKind, Position, Result, TelemetryError};
use crate::core::range::TimeRange;

use decoder::{ChannelRec, Decoder, Event, Msg};
use profile::profile_encoding;
use summary::{check_chunk_index, first_chunk_at, read_summary, Rec};

pub use decoder::{AHEAD_BYTES, CHUNKS_AHEAD, RECORDS_AHEAD};
pub use profile::{
    Encoding, BUFFERED_VALUES_LIMIT, DISCOVER_SPAN_S, MESSAGE_VALUES_LIMIT, PERIOD_RANGE_NS,
    PROFILE, RECORD_LIMIT, SCHEMA_JSON, SCHEMA_NAME, SILENCE_WAIT_S, SILENCE_WAIT_SAMPLES,
};
pub use sink::McapSink;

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
    /// Open a file; `range` keeps only samples with `from <= t <= to`.
    pub fn open(path: &Path, range: TimeRange) -> Result<Self> {
        let open = || File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e));
        let mut f = open()?;
        let mut start = 0u64;
        let (from_ns, to_ns) = range.ns(path)?;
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
            src.decoder.start_at(start);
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
        Self {
            path: path.to_path_buf(),
            decoder: Box::new(Decoder::new(path, reader, skip_magic)),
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

    fn err_at(&self, at: u64, kind: impl Into<ErrorKind>) -> TelemetryError {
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
                McapKind::NoMessages,
            ));
        }
        let wip_schema = |c: &ChannelRec| {
            self.decoder
                .schemas
                .get(&c.schema_id)
                .is_some_and(|(n, e, _)| profile_encoding(n, e, &c.encoding).is_some())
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

    /// The topic of channel id `channel`, `?` for an id the file does not define.
    fn topic_of(&self, channel: u16) -> String {
        self.decoder
            .channels
            .get(&channel)
            .map_or("?", |c| c.topic.as_str())
            .to_string()
    }

    fn too_much_buffered(&self, m: &Msg, buffered: usize) -> TelemetryError {
        self.err_at(
            m.at,
            McapKind::BufferLimit {
                topic: self.topic_of(m.channel),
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
                McapKind::LateChannel {
                    topic: self.topic_of(m.channel),
                },
            ));
        };
        if m.period_ns != self.header.period_ns {
            return Err(self.err_at(
                m.at,
                McapKind::PeriodMismatch {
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
                Rec::Schema(id, name, enc, problem) => {
                    dec.schemas.insert(id, (name, enc, problem));
                }
                Rec::Channel(id, c) => {
                    dec.channels.insert(id, c);
                }
            }
        }
    }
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
