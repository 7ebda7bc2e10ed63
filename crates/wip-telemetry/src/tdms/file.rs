//! The bytes of a TDMS file: its segments read one after another (lead-in, metadata, layout)
//! and their raw data decoded a piece at a time.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use crate::core::error::{Position, Result, TdmsKind, TelemetryError};

use super::objects::Objects;
use super::segment::{LeadIn, SegPlan, LEAD_IN};

/// Raw data read at a time, bytes (all channels of a piece together).
pub const PIECE_BYTES: usize = 1 << 20;

/// What the segments read so far were like (for `wip inspect`).
#[derive(Debug, Default)]
pub(super) struct Stats {
    pub(super) segments: u64,
    pub(super) interleaved_segments: u64,
    pub(super) big_endian_segments: u64,
    /// The highest version of a lead-in.
    pub(super) version: u32,
}

/// A TDMS file read segment by segment.
pub(super) struct TdmsFile {
    path: PathBuf,
    file: File,
    len: u64,
    buf: Vec<u8>,
    /// The furthest byte read.
    pub(super) bytes_read: u64,
    /// Next segment's offset; `None` after the last.
    next_offset: Option<u64>,
    pub(super) objects: Objects,
    pub(super) stats: Stats,
}

/// A piece of a segment's raw data: per channel of the segment with values in it, its object
/// and the values.
pub(super) type RawPiece = Vec<(usize, Vec<f64>)>;

impl TdmsFile {
    pub(super) fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let len = file
            .metadata()
            .map_err(|e| TelemetryError::io(path, "cannot read", e))?
            .len();
        Ok(Self {
            path: path.to_path_buf(),
            file,
            len,
            buf: Vec::new(),
            bytes_read: 0,
            next_offset: Some(0),
            objects: Objects::default(),
            stats: Stats::default(),
        })
    }

    pub(super) fn err_at(&self, at: u64, kind: TdmsKind) -> TelemetryError {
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

    /// Read the next segment's lead-in and metadata; `None` at the end of the file. Every
    /// error is placed at the segment's start, but for one in its metadata, placed where it is.
    pub(super) fn read_segment(&mut self) -> Result<Option<SegPlan>> {
        let Some(start) = self.next_offset else {
            return Ok(None);
        };
        if start >= self.len {
            self.next_offset = None;
            return Ok(None);
        }
        let seg = self.stats.segments;
        let lead = self.read_lead_in(start, seg)?;
        self.stats.version = self.stats.version.max(lead.version);
        let bounds = lead
            .bounds(start, seg, self.len)
            .map_err(|k| self.err_at(start, k))?;
        self.stats.segments += 1;
        self.stats.interleaved_segments += u64::from(lead.interleaved());
        self.stats.big_endian_segments += u64::from(lead.big_endian());
        self.read_object_list(start, seg, &lead)?;
        // A segment left unclosed by its writer runs to the end of the file; a segment after
        // it (a write that went on after the interruption) would be read as its samples.
        if bounds.unclosed {
            if let Some(at) = self.find_lead_in(bounds.raw_start)? {
                return Err(self.err_at(
                    start,
                    TdmsKind::BadSegment {
                        segment: seg,
                        what: format!(
                            "it is marked unclosed (its length unknown, as an interrupted write leaves it), but another segment starts at byte {at}: re-export the file to read past it"
                        ),
                    },
                ));
            }
        }
        // The next segment, unless this one runs to (or past) the end of the file.
        self.next_offset = (!bounds.unclosed && bounds.end < self.len).then_some(bounds.end);
        let chans = lead
            .raw_channels(&self.objects, seg)
            .map_err(|k| self.err_at(start, k))?;
        SegPlan::new((seg, start), &lead, &bounds, chans, &self.objects, self.len)
            .map(Some)
            .map_err(|k| self.err_at(start, k))
    }

    /// The first lead-in (`TDSm` and a TDMS version, 4712 or 4713) at or after byte `from`, read
    /// 1 MiB at a time.
    fn find_lead_in(&mut self, from: u64) -> Result<Option<u64>> {
        const STEP: u64 = 1 << 20;
        let mut at = from;
        while at + LEAD_IN <= self.len {
            let n = (self.len - at).min(STEP + LEAD_IN) as usize;
            self.read_at(at, n)?;
            for i in 0..n.saturating_sub(LEAD_IN as usize - 1) {
                let b = &self.buf[i..];
                if b.starts_with(b"TDSm") {
                    let v = [b[8], b[9], b[10], b[11]];
                    let version = |x: u32| x == 4712 || x == 4713;
                    if version(u32::from_le_bytes(v)) || version(u32::from_be_bytes(v)) {
                        return Ok(Some(at + i as u64));
                    }
                }
            }
            at += STEP;
        }
        Ok(None)
    }

    /// The lead-in of segment `seg` at byte `start`.
    fn read_lead_in(&mut self, start: u64, seg: u64) -> Result<LeadIn> {
        if self.len - start < LEAD_IN {
            return Err(self.err_at(
                start,
                TdmsKind::Truncated {
                    segment: seg,
                    end: start + LEAD_IN,
                    len: self.len,
                },
            ));
        }
        self.read_at(start, LEAD_IN as usize)?;
        let mut b = [0u8; LEAD_IN as usize];
        b.copy_from_slice(&self.buf[..LEAD_IN as usize]);
        LeadIn::parse(&b, seg).map_err(|k| self.err_at(start, k))
    }

    /// The object list of segment `seg` at byte `start`: its metadata read into the objects, or
    /// the previous segment's list kept.
    fn read_object_list(&mut self, start: u64, seg: u64, lead: &LeadIn) -> Result<()> {
        if lead.has_metadata() {
            self.read_at(start + LEAD_IN, lead.metadata_len() as usize)?;
            let new_list = lead.new_object_list() || seg == 0;
            let parsed = self
                .objects
                .parse_metadata(&self.buf, lead.big_endian(), new_list, seg);
            if let Err(e) = parsed {
                let (pos, kind) = *e;
                return Err(self.err_at(start + LEAD_IN + pos as u64, kind));
            }
        } else if seg == 0 {
            let what = "the first segment has no metadata".to_string();
            return Err(self.err_at(start, TdmsKind::BadSegment { segment: seg, what }));
        }
        Ok(())
    }

    /// Decode the next piece of `plan`'s raw data (at most [`PIECE_BYTES`] of it); `None` when
    /// its readable data has been read.
    pub(super) fn read_piece(&mut self, plan: &mut SegPlan) -> Result<Option<RawPiece>> {
        let SegPlan {
            raw: Some(raw),
            chans,
            chunk,
            pos,
            raw_start,
            interleaved,
            be,
            ..
        } = plan
        else {
            return Ok(None);
        };
        loop {
            let partial = *chunk == raw.full_chunks;
            if chans.is_empty() || *chunk > raw.full_chunks || (partial && raw.partial == 0) {
                return Ok(None);
            }
            let chunk_start = *raw_start + *chunk * raw.chunk_size;
            let row_bytes = raw.row_bytes;
            // Values per channel in this chunk (fewer in a partial chunk).
            let counts: Vec<u64> = chans
                .iter()
                .zip(&raw.types)
                .map(|(c, t)| {
                    if !partial {
                        c.n
                    } else if *interleaved {
                        raw.partial / row_bytes
                    } else {
                        (raw.partial.saturating_sub(c.offset) / t.size() as u64).min(c.n)
                    }
                })
                .collect();
            let max_n = counts.iter().copied().max().unwrap_or(0);
            if *pos >= max_n {
                *chunk += 1;
                *pos = 0;
                continue;
            }
            let j = *pos;
            let mut runs = Vec::with_capacity(chans.len());
            let k = (PIECE_BYTES as u64 / row_bytes).max(1);
            if *interleaved {
                let k = k.min(max_n - j);
                *pos += k;
                self.read_at(chunk_start + j * row_bytes, (k * row_bytes) as usize)?;
                for (c, t) in chans.iter().zip(&raw.types) {
                    let mut v = Vec::with_capacity(k as usize);
                    t.decode(
                        &self.buf[c.offset as usize..],
                        row_bytes as usize,
                        k as usize,
                        *be,
                        &mut v,
                    );
                    runs.push((c.obj, v));
                }
            } else {
                *pos += k;
                for ((c, t), &n) in chans.iter().zip(&raw.types).zip(&counts) {
                    if j >= n {
                        continue;
                    }
                    let size = t.size() as u64;
                    let count = k.min(n - j);
                    self.read_at(chunk_start + c.offset + j * size, (count * size) as usize)?;
                    let mut v = Vec::with_capacity(count as usize);
                    t.decode(&self.buf, size as usize, count as usize, *be, &mut v);
                    runs.push((c.obj, v));
                }
            }
            return Ok(Some(runs));
        }
    }
}
