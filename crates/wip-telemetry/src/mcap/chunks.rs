//! Opening MCAP chunks: decompressing a chunk record, checking its CRC and cutting it into the
//! records it holds, on the caller's thread or on workers of the reader's own.
//!
//! A chunk is opened by a [`LinearReader`] of its own, given exactly the chunk's record: the
//! same code, options and errors as a reader of the whole file that reads into its chunks, so
//! what a chunk gives does not depend on where it was opened. The file's reader
//! ([`super::Decoder`]) emits chunk records whole and puts what their openings give back in
//! file order.

use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;

use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use super::RECORD_LIMIT;

/// The records of a chunk, in order, and the error that ended it early, if any (a bad CRC
/// comes before any record: the chunk is checked whole before it is cut).
#[derive(Default)]
pub(super) struct Opened {
    /// The records' bytes, one after the other.
    data: Vec<u8>,
    /// Opcode and end in `data` of each record.
    records: Vec<(u8, usize)>,
    error: Option<McapError>,
}

impl Opened {
    pub(super) fn record_count(&self) -> usize {
        self.records.len()
    }

    /// The `k`-th record, as (opcode, bytes).
    pub(super) fn record(&self, k: usize) -> (u8, &[u8]) {
        let start = if k == 0 { 0 } else { self.records[k - 1].1 };
        let (op, end) = self.records[k];
        (op, &self.data[start..end])
    }

    pub(super) fn take_error(&mut self) -> Option<McapError> {
        self.error.take()
    }
}

/// Open one chunk: `record` is its record as it stands in the file (opcode, length, body), or
/// the part of it before the file ends: then the chunk gives what a reader of the whole file
/// would have given before the end (records, if its compressed data is whole; a decompression
/// or CRC error if that comes first), and then [`McapError::UnexpectedEof`].
pub(super) fn open(record: &[u8]) -> Opened {
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(RECORD_LIMIT);
    let mut reader = LinearReader::new_with_options(opts);
    reader.insert(record.len()).copy_from_slice(record);
    reader.notify_read(record.len());
    let mut out = Opened::default();
    let mut fed_end = false;
    loop {
        match reader.next_event() {
            None => return out,
            Some(Err(e)) => {
                out.error = Some(e);
                return out;
            }
            Some(Ok(LinearReadEvent::Record { data, opcode })) => {
                out.data.extend_from_slice(data);
                out.records.push((opcode, out.data.len()));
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
    pub(super) fn start(threads: usize) -> Option<Self> {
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
            let spawned = std::thread::Builder::new()
                .name(format!("wip-mcap-chunk-{w}"))
                .spawn(move || {
                    for record in job_rx {
                        if res_tx.send(open(&record)).is_err() {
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
            self.jobs.clear();
            self.results.clear();
            for h in self.handles.drain(..) {
                if let Err(panic) = h.join() {
                    std::panic::resume_unwind(panic);
                }
            }
        }
        opened
    }
}

impl Drop for Openers {
    fn drop(&mut self) {
        // The workers end when their jobs end, or at their next result once it has no taker.
        self.jobs.clear();
        self.results.clear();
        for h in self.handles.drain(..) {
            // A panic here is dropped with the reader.
            let _ = h.join();
        }
    }
}
