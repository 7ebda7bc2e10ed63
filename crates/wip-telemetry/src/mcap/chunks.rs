//! Opening MCAP chunks: decompressing a chunk record, checking its CRC and cutting it into the
//! records it holds, on the caller's thread or on workers of the reader's own.
//!
//! A whole zstd chunk with a CRC is decompressed in one call; any other chunk, and one that
//! fails a check on the way, is opened by a [`LinearReader`] of its own given exactly the
//! chunk's record: the code, options and errors of a reader of the whole file that reads into
//! its chunks ([`Opener::open`] names the two cases where `wip` refuses more). What a chunk
//! gives does not depend on where it was opened. The file's reader (`Decoder`) emits
//! chunk records whole and puts what their openings give back in file order.

use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use zstd::zstd_safe::{DCtx, ResetDirective};

use super::profile::RECORD_LIMIT;

/// The records of a chunk, in order, and the error that ended it early, if any (a bad CRC
/// comes before any record: the chunk is checked whole before it is cut).
#[derive(Default)]
pub(super) struct Opened {
    /// The records' bytes (with their opcode and length in front, or not).
    data: Vec<u8>,
    /// Opcode, start and end in `data` of each record's body.
    records: Vec<(u8, usize, usize)>,
    error: Option<McapError>,
}

impl Opened {
    /// Its buffer, for another chunk.
    pub(super) fn into_data(self) -> Vec<u8> {
        self.data
    }

    pub(super) fn record_count(&self) -> usize {
        self.records.len()
    }

    /// The `k`-th record, as (opcode, body).
    pub(super) fn record(&self, k: usize) -> (u8, &[u8]) {
        let (op, start, end) = self.records[k];
        (op, &self.data[start..end])
    }

    pub(super) fn take_error(&mut self) -> Option<McapError> {
        self.error.take()
    }
}

/// Buffers handed back for reuse between the reading thread and the chunk workers: chunk
/// records (read by the one, done with once opened) and opened chunks' data (filled by the
/// others, done with once their records are taken). A read in its steady state allocates no
/// chunk-sized buffer.
#[derive(Default)]
pub(super) struct Spares {
    records: Mutex<Vec<Vec<u8>>>,
    data: Mutex<Vec<Vec<u8>>>,
}

/// At most this many buffers of each kind are kept (more than the chunks ever in flight).
const SPARES_KEPT: usize = 32;

impl Spares {
    fn take(list: &Mutex<Vec<Vec<u8>>>) -> Vec<u8> {
        list.lock()
            .ok()
            .and_then(|mut l| l.pop())
            .unwrap_or_default()
    }

    fn give(list: &Mutex<Vec<Vec<u8>>>, mut buf: Vec<u8>) {
        buf.clear();
        if let Ok(mut l) = list.lock() {
            if l.len() < SPARES_KEPT && buf.capacity() > 0 {
                l.push(buf);
            }
        }
    }

    /// An empty buffer for a chunk's record.
    pub(super) fn record(&self) -> Vec<u8> {
        Self::take(&self.records)
    }

    pub(super) fn give_record(&self, buf: Vec<u8>) {
        Self::give(&self.records, buf);
    }

    pub(super) fn give_data(&self, buf: Vec<u8>) {
        Self::give(&self.data, buf);
    }

    /// Free every buffer kept (the read is over).
    pub(super) fn clear(&self) {
        for list in [&self.records, &self.data] {
            if let Ok(mut l) = list.lock() {
                *l = Vec::new();
            }
        }
    }
}

/// Opens chunks, keeping a zstd context from one chunk to the next.
pub(super) struct Opener {
    zstd: Option<DCtx<'static>>,
    spares: Arc<Spares>,
}

impl Opener {
    /// Open one chunk: `record` is its record as it stands in the file (opcode, length, body),
    /// or the part of it before the file ends: then the chunk gives what a reader of the whole
    /// file would have given before the end (records, if its compressed data is whole; a
    /// decompression or CRC error if that comes first), and then
    /// [`McapError::UnexpectedEof`].
    ///
    /// A whole zstd chunk with a CRC, no padding and records that fill it exactly (what `wip`
    /// and the mcap libraries write) is decompressed in one call straight into the records'
    /// buffer. Anything else, and any chunk that fails a check on the way, is opened by the
    /// mcap crate's reader, which says what is wrong. Both give the same records for a chunk
    /// the first accepts: it accepts only a chunk whose every check the second passes too
    /// (zstd's one-call decoding has no window-size limit, where the streaming one refuses a
    /// frame that declares a window over 128 MiB: such a chunk, with a correct CRC, is read
    /// here).
    ///
    /// Refused whole, before the mcap reader sees them: a compressed chunk that declares more
    /// than [`RECORD_LIMIT`] bytes decompressed (`ChunkTooLarge`, as the reader says for a
    /// chunk with a CRC; one without a CRC it would cut record by record, and its records are
    /// kept here until taken), and an uncompressed chunk whose records do not end where its
    /// data does (`UnexpectedEoc`; the reader's arithmetic overflows on the record that runs
    /// past the end).
    pub(super) fn open(&mut self, record: &[u8]) -> Opened {
        let head = ChunkHead::parse(record);
        if let Some(error) = head.as_ref().and_then(ChunkHead::refused) {
            return Opened {
                error: Some(error),
                ..Opened::default()
            };
        }
        let mut data = Spares::take(&self.spares.data);
        match head.and_then(|h| self.open_zstd(&h, &mut data)) {
            Some(records) => Opened {
                data,
                records,
                error: None,
            },
            None => {
                data.clear();
                open_linear(record, data)
            }
        }
    }

    pub(super) fn new(spares: Arc<Spares>) -> Self {
        Self { zstd: None, spares }
    }

    /// The records of a whole zstd chunk, decompressed into `data`; `None` if the chunk is
    /// anything else or fails a check.
    fn open_zstd(&mut self, h: &ChunkHead, data: &mut Vec<u8>) -> Option<Vec<(u8, usize, usize)>> {
        let (compressed, crc) = (h.compressed, h.crc);
        let n = usize::try_from(h.uncompressed).ok()?;
        if h.compression != b"zstd" || crc == 0 || !h.whole || h.padding != 0 {
            return None;
        }
        if n > RECORD_LIMIT || compressed.len() > RECORD_LIMIT {
            return None;
        }
        // zstd writes into the spare capacity, and says how much it wrote: no more than `n` is
        // accepted.
        data.reserve_exact(n);
        let dctx = self.zstd.get_or_insert_with(DCtx::create);
        let decompressed = dctx.decompress(data, compressed);
        if decompressed.is_err() {
            // Ready for the next chunk after an error.
            let _ = dctx.reset(ResetDirective::SessionOnly);
        }
        if decompressed.ok()? != n || crc32fast::hash(data) != crc {
            return None;
        }
        tile(data).ok()
    }
}

/// Why records do not tile a chunk's data.
#[derive(Debug, PartialEq)]
enum Untiled {
    /// A record (its opcode and length, or its body) runs past the end.
    RunsPast,
    /// A record is longer than [`RECORD_LIMIT`] (the reader refuses it as it comes to it).
    TooLong,
}

/// The records that tile `data` exactly, as (opcode, body start, body end), each of at most
/// [`RECORD_LIMIT`] bytes, or why they do not (the first record that does not fit).
fn tile(data: &[u8]) -> Result<Vec<(u8, usize, usize)>, Untiled> {
    let mut records = Vec::new();
    let mut at = 0usize;
    while at < data.len() {
        let len = data.get(at + 1..at + 9).ok_or(Untiled::RunsPast)?;
        let len = u64::from_le_bytes(len.try_into().unwrap_or_default());
        if len > RECORD_LIMIT as u64 {
            return Err(Untiled::TooLong);
        }
        let end = at + 9 + len as usize;
        if end > data.len() {
            return Err(Untiled::RunsPast);
        }
        records.push((data[at], at + 9, end));
        at = end;
    }
    Ok(records)
}

/// The memory a chunk's record and its opening take: the record and its declared decompressed
/// size (at most [`RECORD_LIMIT`]).
pub(super) fn footprint(record: &[u8]) -> usize {
    let opened = ChunkHead::parse(record).map_or(0, |h| h.uncompressed.min(RECORD_LIMIT as u64));
    record.len() + opened as usize
}

/// A chunk record's header as far as the record holds it.
struct ChunkHead<'a> {
    uncompressed: u64,
    crc: u32,
    compression: &'a [u8],
    /// The compressed data (what of it the record holds), and its length.
    compressed: &'a [u8],
    compressed_len: u64,
    /// Bytes after the compressed data (within the record's length).
    padding: u64,
    /// The record holds all of its length.
    whole: bool,
}

impl<'a> ChunkHead<'a> {
    fn parse(record: &'a [u8]) -> Option<Self> {
        let u64_at = |at: usize| -> Option<u64> {
            Some(u64::from_le_bytes(record.get(at..at + 8)?.try_into().ok()?))
        };
        let u32_at = |at: usize| -> Option<u32> {
            Some(u32::from_le_bytes(record.get(at..at + 4)?.try_into().ok()?))
        };
        if *record.first()? != op::CHUNK {
            return None;
        }
        let len = u64_at(1)?;
        // Opcode and length; start and end time, uncompressed size and CRC, compression,
        // compressed size.
        let uncompressed = u64_at(9 + 16)?;
        let crc = u32_at(9 + 24)?;
        let name_len = u32_at(9 + 28)? as usize;
        let name_at = 9usize + 32;
        let compression = record.get(name_at..name_at.checked_add(name_len)?)?;
        let compressed_len = u64_at(name_at + name_len)?;
        let data_at = name_at + name_len + 8;
        let body_end = 9u64.checked_add(len)?;
        let data_end = (data_at as u64).checked_add(compressed_len)?;
        if data_end > body_end {
            return None;
        }
        let held = (record.len() as u64).min(data_end) as usize;
        Some(Self {
            uncompressed,
            crc,
            compression,
            compressed: record.get(data_at..held)?,
            compressed_len,
            padding: body_end - data_end,
            whole: record.len() as u64 == body_end,
        })
    }

    /// Why `wip` refuses the chunk whole, if it does ([`Opener::open`]). Only where the mcap
    /// reader would not stop on an earlier check of its own: a chunk with a CRC it checks
    /// first, and a compression it does not know, a too long header or padding it reports.
    fn refused(&self) -> Option<McapError> {
        if self.padding > RECORD_LIMIT as u64 {
            return None;
        }
        let known = matches!(self.compression, b"zstd" | b"lz4");
        if known && self.crc == 0 && self.uncompressed > RECORD_LIMIT as u64 {
            return Some(McapError::ChunkTooLarge(self.uncompressed));
        }
        let held = self.compressed.len() as u64 == self.compressed_len;
        let checked = || self.crc == 0 || crc32fast::hash(self.compressed) == self.crc;
        let runs_past = || tile(self.compressed).err() == Some(Untiled::RunsPast);
        if self.compression.is_empty() && held && checked() && runs_past() {
            return Some(McapError::UnexpectedEoc);
        }
        None
    }
}

/// Open a chunk with the mcap crate's reader, given exactly the chunk's record; its records
/// go to `data`.
fn open_linear(record: &[u8], data: Vec<u8>) -> Opened {
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(RECORD_LIMIT);
    let mut reader = LinearReader::new_with_options(opts);
    reader.insert(record.len()).copy_from_slice(record);
    reader.notify_read(record.len());
    let mut out = Opened {
        data,
        ..Opened::default()
    };
    let mut fed_end = false;
    loop {
        match reader.next_event() {
            None => return out,
            Some(Err(e)) => {
                out.error = Some(e);
                return out;
            }
            Some(Ok(LinearReadEvent::Record { data, opcode })) => {
                let start = out.data.len();
                out.data.extend_from_slice(data);
                out.records.push((opcode, start, out.data.len()));
            }
            // The reader wants what follows the chunk: tell it the input ends there. It ends
            // cleanly after a whole chunk; a chunk that wants more than its record holds is
            // cut short (`UnexpectedEof`).
            Some(Ok(LinearReadEvent::ReadRequest(_))) if !fed_end => {
                fed_end = true;
                reader.notify_read(0);
            }
            Some(Ok(LinearReadEvent::ReadRequest(_))) => {
                out.error = Some(McapError::UnexpectedEof);
                return out;
            }
        }
    }
}

/// Workers that open chunks, handed out in turn and taken back in the same order.
pub(super) struct Openers {
    jobs: Vec<Sender<Vec<u8>>>,
    results: Vec<Receiver<Opened>>,
    handles: Vec<JoinHandle<()>>,
    next_job: usize,
    next_result: usize,
}

impl Openers {
    /// `threads` workers; `None` if not one thread can be started.
    pub(super) fn start(threads: usize, spares: &Arc<Spares>) -> Option<Self> {
        let mut o = Self {
            jobs: Vec::new(),
            results: Vec::new(),
            handles: Vec::new(),
            next_job: 0,
            next_result: 0,
        };
        for w in 0..threads {
            let (job_tx, job_rx) = mpsc::channel::<Vec<u8>>();
            let (res_tx, res_rx) = mpsc::channel::<Opened>();
            let spares = spares.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("wip-mcap-chunk-{w}"))
                .spawn(move || {
                    let mut opener = Opener::new(spares.clone());
                    for record in job_rx {
                        let opened = opener.open(&record);
                        spares.give_record(record);
                        if res_tx.send(opened).is_err() {
                            return;
                        }
                    }
                });
            match spawned {
                Ok(h) => {
                    o.jobs.push(job_tx);
                    o.results.push(res_rx);
                    o.handles.push(h);
                }
                Err(_) => break,
            }
        }
        (!o.handles.is_empty()).then_some(o)
    }

    /// How many workers were started.
    pub(super) fn workers(&self) -> usize {
        self.jobs.len()
    }

    /// Hand a chunk record to the next worker in turn.
    pub(super) fn send(&mut self, record: Vec<u8>) {
        let w = self.next_job;
        self.next_job = (w + 1) % self.jobs.len();
        // A worker that has gone (it panicked) is found at its result.
        let _ = self.jobs[w].send(record);
    }

    /// The opening of the oldest chunk handed out and not taken back; `None` if its worker
    /// has stopped. A worker that panicked panics here, on the caller's thread, as it would
    /// have there.
    pub(super) fn recv(&mut self) -> Option<Opened> {
        let w = self.next_result;
        self.next_result = (w + 1) % self.results.len();
        let opened = self.results[w].recv().ok();
        if opened.is_none() {
            if let Some(panic) = self.stop() {
                std::panic::resume_unwind(panic);
            }
        }
        opened
    }

    /// Stop every worker and join it; the first panic, if one panicked. The workers end when
    /// their jobs end, or at their next result once it has no taker.
    fn stop(&mut self) -> Option<Box<dyn std::any::Any + Send>> {
        self.jobs.clear();
        self.results.clear();
        let mut panic = None;
        for h in self.handles.drain(..) {
            if let Err(p) = h.join() {
                panic.get_or_insert(p);
            }
        }
        panic
    }
}

impl Drop for Openers {
    fn drop(&mut self) {
        // A worker's panic is dropped with the reader.
        let _ = self.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunk records of a file the mcap crate writes: three channels of protobuf blocks,
    /// in chunks of `compression` (zstd, lz4 or none), with or without CRCs.
    fn chunk_records(compression: Option<mcap::Compression>, crcs: bool) -> Vec<Vec<u8>> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(1 << 15))
            .calculate_chunk_crcs(crcs)
            .create(&mut out)
            .unwrap();
        let schema = w.add_schema("wip.SampleBlock", "protobuf", b"").unwrap();
        let ids: Vec<u16> = (0..3)
            .map(|c| {
                let topic = format!("/wip/{c}");
                w.add_channel(schema, &topic, "protobuf", &Default::default())
                    .unwrap()
            })
            .collect();
        for k in 0..40u64 {
            for (c, &id) in ids.iter().enumerate() {
                let values: Vec<f64> = (0..500)
                    .map(|i| ((k * 500 + i) as f64 * 0.01 + c as f64).sin())
                    .collect();
                let mut data = Vec::new();
                crate::mcap::proto::encode(&mut data, (k * 10_000_000) as i64, 20_000, &values);
                let header = mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: k as u32,
                    log_time: k * 10_000_000,
                    publish_time: k * 10_000_000,
                };
                w.write_to_known_channel(&header, &data).unwrap();
            }
        }
        w.finish().unwrap();
        drop(w);
        let bytes = out.into_inner();
        let mut records = Vec::new();
        let mut at = 8;
        while at + 9 <= bytes.len() {
            let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            if bytes[at] == op::CHUNK {
                records.push(bytes[at..at + 9 + len].to_vec());
            }
            at += 9 + len;
        }
        assert!(records.len() >= 4, "{} chunks", records.len());
        records
    }

    /// What an opening gives, comparable: the records and the error's text.
    fn outcome(o: &Opened) -> (Vec<(u8, Vec<u8>)>, Option<String>) {
        let records = (0..o.record_count())
            .map(|k| (o.record(k).0, o.record(k).1.to_vec()))
            .collect();
        (records, o.error.as_ref().map(|e| e.to_string()))
    }

    fn opener() -> Opener {
        Opener::new(Arc::new(Spares::default()))
    }

    /// The one-call path takes the chunk `r`.
    fn one_call(o: &mut Opener, r: &[u8]) -> bool {
        ChunkHead::parse(r)
            .and_then(|h| o.open_zstd(&h, &mut Vec::new()))
            .is_some()
    }

    #[test]
    fn a_whole_zstd_chunk_is_decompressed_in_one_call_to_the_readers_records() {
        let mut o = opener();
        for record in chunk_records(Some(mcap::Compression::Zstd), true) {
            assert!(
                one_call(&mut o, &record),
                "the one-call path takes a chunk as written"
            );
            let slow = open_linear(&record, Vec::new());
            assert!(slow.error.is_none());
            assert!(slow.record_count() > 0);
            assert_eq!(outcome(&o.open(&record)), outcome(&slow));
        }
    }

    #[test]
    fn other_chunks_are_left_to_the_reader() {
        let mut o = opener();
        for (compression, crcs) in [
            (Some(mcap::Compression::Zstd), false),
            (Some(mcap::Compression::Lz4), true),
            (None, true),
        ] {
            for record in chunk_records(compression, crcs) {
                assert!(!one_call(&mut o, &record));
                let opened = o.open(&record);
                assert!(opened.error.is_none());
                assert_eq!(outcome(&opened), outcome(&open_linear(&record, Vec::new())));
            }
        }
    }

    #[test]
    fn damaged_chunks_open_as_the_reader_opens_them() {
        // Bytes changed, removed and added anywhere in a chunk's record, the record cut short,
        // its lengths and sizes made absurd, padding added; or the chunk as written or with
        // other message times: the opening is the reader's, record for record and error for
        // error, with the same opener (its zstd context) throughout.
        let mut records = chunk_records(Some(mcap::Compression::Zstd), true);
        records.extend(chunk_records(None, true));
        records.extend(chunk_records(Some(mcap::Compression::Zstd), false));
        let mut o = opener();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = |n: usize| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % n.max(1) as u64) as usize
        };
        let (mut fast_taken, mut failed) = (0, 0);
        for _ in 0..3000 {
            let mut r = records[next(records.len())].clone();
            match next(8) {
                0 => {
                    let i = next(r.len());
                    r[i] ^= 1 << next(8);
                }
                1 => {
                    let i = next(r.len());
                    r.truncate(i.max(1));
                }
                2 => {
                    let i = next(r.len());
                    let n = next(64) + 1;
                    r.drain(i..(i + n).min(r.len()));
                }
                3 => {
                    let i = next(r.len());
                    let junk: Vec<u8> = (0..next(16) + 1).map(|_| next(256) as u8).collect();
                    r.splice(i..i, junk);
                }
                4 => {
                    // A length or size field: record length, uncompressed size, compressed
                    // size (after the 4-byte name `zstd`).
                    let at = [1usize, 9 + 16, 9 + 40][next(3)];
                    let v = [u64::MAX, 1 << 40, 0, next(1 << 20) as u64][next(4)];
                    r[at..at + 8].copy_from_slice(&v.to_le_bytes());
                }
                5 => {
                    // Padding after the compressed data, counted in the record's length.
                    let len = u64::from_le_bytes(r[1..9].try_into().unwrap());
                    r[1..9].copy_from_slice(&(len + 7).to_le_bytes());
                    r.extend_from_slice(&[0; 7]);
                }
                // The chunk's message times, which its opening does not look at.
                6 => r[9 + next(16)] ^= 1 << next(8),
                _ => {}
            }
            fast_taken += one_call(&mut o, &r) as u32;
            // The reader's opening, but for the chunks `wip` refuses before it.
            let want = match ChunkHead::parse(&r).and_then(|h| h.refused()) {
                Some(e) => (Vec::new(), Some(e.to_string())),
                None => outcome(&open_linear(&r, Vec::new())),
            };
            failed += want.1.is_some() as u32;
            assert_eq!(outcome(&o.open(&r)), want);
        }
        // Both kinds of outcome were reached.
        assert!(fast_taken > 150 && failed > 1000, "{fast_taken} {failed}");
    }

    #[test]
    fn chunks_the_reader_cannot_bound_are_refused_whole() {
        let mut o = opener();
        // A zstd chunk without a CRC that declares more than a record may hold decompressed.
        let mut r = chunk_records(Some(mcap::Compression::Zstd), false).remove(0);
        r[9 + 16..9 + 24].copy_from_slice(&u64::MAX.to_le_bytes());
        let opened = o.open(&r);
        assert_eq!(opened.record_count(), 0);
        let e = opened.error.map(|e| e.to_string());
        assert_eq!(e, Some(McapError::ChunkTooLarge(u64::MAX).to_string()));
        // An uncompressed chunk whose last record runs 4 bytes into padding (the record's
        // length says 4 more bytes follow the compressed data, and they do).
        let mut r = chunk_records(None, false).remove(0);
        let len = u64::from_le_bytes(r[1..9].try_into().unwrap());
        r[1..9].copy_from_slice(&(len + 4).to_le_bytes());
        r.extend_from_slice(&[0; 4]);
        let data = ChunkHead::parse(&r).unwrap().compressed.len();
        let last = tile(&r[r.len() - 4 - data..r.len() - 4])
            .unwrap()
            .pop()
            .unwrap();
        let at = r.len() - 4 - data + last.1 - 8;
        let body = u64::from_le_bytes(r[at..at + 8].try_into().unwrap());
        r[at..at + 8].copy_from_slice(&(body + 4).to_le_bytes());
        let opened = o.open(&r);
        assert_eq!(opened.record_count(), 0);
        let e = opened.error.map(|e| e.to_string());
        assert_eq!(e, Some(McapError::UnexpectedEoc.to_string()));
    }
}
