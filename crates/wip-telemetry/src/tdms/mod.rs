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
//! * A channel selection ([`BlockSource::select`]) is not native: every channel is decoded, and
//!   [`select`](crate::core::block::select) drops the others from the blocks.
//!
//! The parts: [`file`] reads the segments ([`segment`]: lead-in and layout; [`objects`] and
//! [`meta`]: the metadata) and decodes their raw data ([`types`]); [`channels`] makes the
//! channels and the clock of the first segment with data; this file aligns the channels' values
//! into blocks.

mod channels;
mod file;
mod meta;
mod objects;
mod segment;
mod types;

use std::path::{Path, PathBuf};

use crate::core::block::{block_len, Aligner, Block, BlockSource, Header, ReadReport};
use crate::core::error::{ErrorKind, Position, Result, TdmsKind, TelemetryError};
use crate::core::range::TimeRange;

use channels::{FileChannels, Slot};
use file::TdmsFile;
use segment::SegPlan;
use types::type_name;

pub use file::PIECE_BYTES;
pub use segment::METADATA_LIMIT;
pub use types::DataType;

/// Most samples one channel may run ahead of another before the file is refused.
pub const LAG_LIMIT: u64 = 1 << 22;

/// Decoded values of one piece: per object with data, where they go and the values.
type Runs = Vec<(Slot, Vec<f64>)>;

/// Streaming TDMS reader.
pub struct TdmsSource {
    path: PathBuf,
    file: TdmsFile,
    /// The channels, their scales, types and clock (the header's period is the clock's once
    /// it is found).
    ch: FileChannels,
    /// Per channel: values delivered so far.
    cursor: Vec<u64>,
    /// The segment being read.
    cur: Option<SegPlan>,
    /// Runs read while opening (to find the period from a time channel), fed first.
    staged: Runs,
    aligner: Aligner,
    /// The block length asked for ([`BlockSource::set_block_len`]); else the profile's.
    len_asked: Option<usize>,
    lag_limit: u64,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    error: Option<TelemetryError>,
    eof: bool,
    done: bool,
}

impl TdmsSource {
    /// Open a file; `range` keeps only samples with `from <= t <= to` (seconds from the first
    /// sample).
    pub fn open(path: &Path, range: TimeRange) -> Result<Self> {
        let (from_ns, to_ns) = range.ns(path)?;
        let mut file = TdmsFile::open(path)?;
        // Metadata-only segments, up to the first segment with data.
        let plan = loop {
            match file.read_segment()? {
                None => return Err(TelemetryError::new(path, Position::File, TdmsKind::NoData)),
                Some(p) if p.chans.is_empty() => continue,
                Some(p) => break p,
            }
        };
        let ch = channels::build(&file.objects, &plan).map_err(|k| file.err_at(plan.start, k))?;
        let n = ch.header.channels.len();
        let mut src = Self {
            path: path.to_path_buf(),
            file,
            ch,
            cursor: vec![0; n],
            cur: Some(plan),
            staged: vec![],
            aligner: Aligner::new(0, 1),
            len_asked: None,
            lag_limit: LAG_LIMIT,
            from_ns,
            to_ns,
            error: None,
            eof: false,
            done: false,
        };
        if src.ch.header.period_ns > 0 {
            src.start_aligner();
        }
        src.aligner.report.notes.append(&mut src.ch.notes);
        if src.ch.time.is_some() {
            src.find_clock()?;
        }
        Ok(src)
    }

    /// Limit how far one channel may run ahead of another (tests).
    #[doc(hidden)]
    pub fn set_lag_limit(&mut self, samples: u64) {
        self.lag_limit = samples;
    }

    fn err_at(&self, at: u64, kind: impl Into<ErrorKind>) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Byte(at), kind)
    }

    fn start_aligner(&mut self) {
        let p = self.ch.header.period_ns;
        self.aligner = Aligner::new(self.ch.header.channels.len(), p);
    }

    /// What is wrong with the time channel's clock.
    fn clock_error(&self, what: String) -> TelemetryError {
        let channel = self
            .ch
            .time
            .as_ref()
            .map_or_else(String::new, |t| t.name.clone());
        TelemetryError::new(
            &self.path,
            Position::File,
            TdmsKind::Timing { channel, what },
        )
    }

    /// With a time channel: read until it has two values, for the period and the first time.
    fn find_clock(&mut self) -> Result<()> {
        loop {
            let Some(runs) = self.read_piece()? else {
                return Err(self.clock_error("fewer than two times: no sample period".to_string()));
            };
            self.staged.extend(runs);
            let staged: usize = self.staged.iter().map(|(_, v)| v.len()).sum();
            if staged as u64 > self.lag_limit {
                return Err(
                    self.clock_error(format!("fewer than two times in the first {staged} values"))
                );
            }
            let times: Vec<f64> = self
                .staged
                .iter()
                .filter(|(s, _)| *s == Slot::Time)
                .flat_map(|(_, v)| v.iter().copied())
                .take(2)
                .collect();
            let [x0, x1] = times[..] else {
                continue;
            };
            let factor = self.ch.time.as_ref().map_or(1e9, |t| t.factor);
            let a = (x0 * factor).round();
            let b = (x1 * factor).round();
            if !(a.is_finite() && b.is_finite() && b > a && a.abs() < 9e18 && b.abs() < 9e18) {
                return Err(
                    self.clock_error(format!("times {x0} and {x1} do not give a sample period"))
                );
            }
            if let Some(t) = self.ch.time.as_mut() {
                t.t0_ns = Some(a as i64);
            }
            self.ch.header.period_ns = (b - a) as u64;
            let t0 = a as i64;
            self.ch.start_ns.iter_mut().for_each(|s| *s = t0);
            self.start_aligner();
            return Ok(());
        }
    }

    /// Decode the next piece of raw data: runs of values per slot, scaled, or `None` at the end
    /// of the file. A fault found on the way is returned after the data before it.
    fn read_piece(&mut self) -> Result<Option<Runs>> {
        loop {
            if self.cur.is_none() {
                match self.file.read_segment()? {
                    None => return Ok(None),
                    Some(p) => {
                        self.check_plan(&p)?;
                        self.cur = Some(p);
                    }
                }
            }
            let Some(plan) = self.cur.as_mut() else {
                continue;
            };
            let segment = plan.index;
            let Some(piece) = self.file.read_piece(plan)? else {
                if let Some(SegPlan {
                    start,
                    fault: Some(kind),
                    ..
                }) = self.cur.take()
                {
                    return Err(self.err_at(start, kind));
                }
                continue;
            };
            let mut runs = Vec::with_capacity(piece.len());
            for (obj, mut v) in piece {
                let (slot, scale) = match self.ch.slots.get(&obj) {
                    Some(&Slot::Channel(i)) => (Slot::Channel(i), &self.ch.scales[i][..]),
                    Some(&Slot::Time) => (
                        Slot::Time,
                        self.ch.time.as_ref().map_or(&[][..], |t| &t.scale[..]),
                    ),
                    None => {
                        let channel = self.file.objects[obj].name.clone();
                        let at = self.cur.as_ref().map_or(0, |p| p.start);
                        return Err(self.err_at(at, TdmsKind::LateChannel { channel, segment }));
                    }
                };
                for &(a, b) in scale {
                    v.iter_mut().for_each(|x| *x = *x * a + b);
                }
                runs.push((slot, v));
            }
            return Ok(Some(runs));
        }
    }

    /// A later segment's channels must be the file's, with their data types.
    fn check_plan(&self, plan: &SegPlan) -> Result<()> {
        for c in &plan.chans {
            let Some(slot) = self.ch.slots.get(&c.obj) else {
                return Err(self.err_at(
                    plan.start,
                    TdmsKind::LateChannel {
                        channel: self.file.objects[c.obj].name.clone(),
                        segment: plan.index,
                    },
                ));
            };
            let code = match slot {
                Slot::Channel(i) => self.ch.types[*i],
                Slot::Time => self.ch.time.as_ref().map_or(c.code, |t| t.code),
            };
            if code != c.code {
                return Err(self.err_at(
                    plan.start,
                    TdmsKind::TypeChange {
                        channel: self.file.objects[c.obj].name.clone(),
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
        let p = self.ch.header.period_ns as i64;
        let at = self.cur.as_ref().map_or(self.file.bytes_read, |c| c.start);
        // The time channel first: a sample off its clock ends the data there.
        runs.sort_by_key(|(s, _)| *s != Slot::Time);
        let mut fault = None;
        let mut limit = u64::MAX;
        for (slot, vals) in runs {
            let c = match slot {
                Slot::Time => {
                    let Some(t) = self.ch.time.as_mut() else {
                        continue;
                    };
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
                                TdmsKind::Timing { channel, what },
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
            let mut t0 = self.ch.start_ns[c] + self.cursor[c] as i64 * p;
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
                            topic: self.ch.header.channels[c].topic.clone(),
                            error,
                        },
                    ));
                }
            }
        }
        if let Some(e) = fault {
            return Err(e);
        }
        let lo = (0..self.cursor.len()).min_by_key(|&i| self.cursor[i]);
        let hi = (0..self.cursor.len()).max_by_key(|&i| self.cursor[i]);
        if let (Some(lo), Some(hi)) = (lo, hi) {
            let behind = self.cursor[hi] - self.cursor[lo];
            if behind > self.lag_limit {
                return Err(self.err_at(
                    at,
                    TdmsKind::Lag {
                        channel: self.ch.header.channels[lo].name.clone(),
                        ahead: self.ch.header.channels[hi].name.clone(),
                        behind,
                        limit: self.lag_limit,
                    },
                ));
            }
        }
        if let Some(to) = self.to_ns {
            let past = (0..self.cursor.len())
                .all(|c| self.ch.start_ns[c] + self.cursor[c] as i64 * p > to);
            if past {
                self.eof = true;
            }
        }
        Ok(())
    }
}

impl BlockSource for TdmsSource {
    fn header(&self) -> &Header {
        &self.ch.header
    }

    fn report(&self) -> &ReadReport {
        &self.aligner.report
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn bytes_read(&self) -> u64 {
        self.file.bytes_read
    }

    fn describe(&self) -> Vec<String> {
        let mut v = vec![format!(
            "TDMS version {}: {} segments read ({} interleaved, {} big-endian); rate {} Hz from {}",
            self.file.stats.version,
            self.file.stats.segments,
            self.file.stats.interleaved_segments,
            self.file.stats.big_endian_segments,
            self.ch.header.rate_hz(),
            match &self.ch.time {
                Some(t) => format!("time channel `{}`", t.name),
                None => "wf_increment".to_string(),
            }
        )];
        v.extend(self.ch.describe.iter().cloned());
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
            .unwrap_or_else(|| block_len(self.ch.header.period_ns));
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
