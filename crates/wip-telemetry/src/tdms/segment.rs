//! A TDMS segment: its lead-in, where its metadata and raw data lie in the file, and how its
//! raw data is laid out in chunks. Nothing here reads the file: [`super::file`] does, and
//! places the errors.

use crate::core::error::TdmsKind;

use super::objects::Objects;
use super::types::DataType;

/// Longest segment metadata accepted, bytes.
pub const METADATA_LIMIT: u64 = 64 << 20;
/// Bytes of a segment's lead-in.
pub(super) const LEAD_IN: u64 = 28;

const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX: u32 = 1 << 7;

/// A segment's lead-in: its table of contents, version, and the offsets of the next segment
/// and of its raw data (from the end of the lead-in).
#[derive(Debug, Clone, Copy)]
pub(super) struct LeadIn {
    toc: u32,
    pub(super) version: u32,
    next: u64,
    raw_off: u64,
}

impl LeadIn {
    /// The lead-in of segment `segment`: the tag `TDSm`, then little-endian ToC flags, then the
    /// rest in the byte order the flags give.
    pub(super) fn parse(b: &[u8; LEAD_IN as usize], segment: u64) -> Result<Self, TdmsKind> {
        match &b[..4] {
            b"TDSm" => {}
            b"TDSh" => return Err(TdmsKind::IndexFile),
            other => {
                return Err(TdmsKind::BadTag {
                    segment,
                    found: other.escape_ascii().to_string(),
                })
            }
        }
        let toc = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
        let be = toc & TOC_BIG_ENDIAN != 0;
        let u32_at = |i: usize| {
            let x = [b[i], b[i + 1], b[i + 2], b[i + 3]];
            if be {
                u32::from_be_bytes(x)
            } else {
                u32::from_le_bytes(x)
            }
        };
        let u64_at = |i: usize| {
            let mut x = [0u8; 8];
            x.copy_from_slice(&b[i..i + 8]);
            if be {
                u64::from_be_bytes(x)
            } else {
                u64::from_le_bytes(x)
            }
        };
        let version = u32_at(8);
        if version != 4712 && version != 4713 {
            return Err(TdmsKind::Version { segment, version });
        }
        Ok(Self {
            toc,
            version,
            next: u64_at(12),
            raw_off: u64_at(20),
        })
    }

    pub(super) fn big_endian(&self) -> bool {
        self.toc & TOC_BIG_ENDIAN != 0
    }

    pub(super) fn interleaved(&self) -> bool {
        self.toc & TOC_INTERLEAVED != 0
    }

    /// The segment has metadata (else it reuses the previous segment's object list).
    pub(super) fn has_metadata(&self) -> bool {
        self.toc & TOC_META_DATA != 0
    }

    /// Its metadata starts a new object list (else it updates the previous one).
    pub(super) fn new_object_list(&self) -> bool {
        self.toc & TOC_NEW_OBJ_LIST != 0
    }

    /// Bytes of metadata after the lead-in.
    pub(super) fn metadata_len(&self) -> u64 {
        self.raw_off
    }

    /// Where segment `segment`, starting at byte `start`, lies in a file of `file_len` bytes.
    pub(super) fn bounds(
        &self,
        start: u64,
        segment: u64,
        file_len: u64,
    ) -> Result<Bounds, TdmsKind> {
        let (next, raw_off) = (self.next, self.raw_off);
        let bad = |what: String| TdmsKind::BadSegment { segment, what };
        if raw_off > METADATA_LIMIT {
            return Err(TdmsKind::MetadataTooLong {
                segment,
                len: raw_off,
                limit: METADATA_LIMIT,
            });
        }
        let unclosed = next == u64::MAX;
        if !unclosed && raw_off > next {
            return Err(bad(format!(
                "raw data offset {raw_off} is past the next segment offset {next} (a damaged length)"
            )));
        }
        let raw_start = start + LEAD_IN + raw_off;
        let end = if unclosed {
            file_len
        } else {
            (start + LEAD_IN).checked_add(next).ok_or_else(|| {
                bad(format!(
                    "next segment offset {next} is past any file (a damaged length)"
                ))
            })?
        };
        if raw_start > file_len {
            return Err(TdmsKind::Truncated {
                segment,
                end: raw_start,
                len: file_len,
            });
        }
        Ok(Bounds {
            raw_start,
            end,
            unclosed,
        })
    }

    /// The objects of the list with raw data in this segment (segment `segment`), in order,
    /// with their offsets in a chunk (contiguous) or a row (interleaved).
    pub(super) fn raw_channels(
        &self,
        objects: &Objects,
        segment: u64,
    ) -> Result<Vec<SegChan>, TdmsKind> {
        let mut chans = Vec::new();
        if self.toc & TOC_RAW_DATA == 0 {
            return Ok(chans);
        }
        let bad = |what: String| TdmsKind::BadSegment { segment, what };
        if self.toc & TOC_DAQMX != 0 {
            // Named by the first object with data.
            if let Some(&(o, _)) = objects.list.iter().find(|(_, has)| *has) {
                return Err(TdmsKind::Daqmx {
                    channel: objects[o].name.clone(),
                });
            }
        }
        let mut offset = 0u64;
        for &(o, has) in &objects.list {
            if !has {
                continue;
            }
            let Some((code, n)) = objects[o].index else {
                return Err(bad(format!(
                    "object `{}` has raw data but no raw data index",
                    objects[o].name
                )));
            };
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
            offset = match (if self.interleaved() {
                Some(size)
            } else {
                n.checked_mul(size)
            })
            .and_then(|s| offset.checked_add(s))
            {
                Some(o) => o,
                None => {
                    return Err(bad(format!(
                        "{n} values per chunk is past any file (a damaged length)"
                    )))
                }
            };
        }
        Ok(chans)
    }
}

/// Where a segment lies: its raw data's first byte, and its end (the next segment's start, or
/// the end of the file for a segment left unclosed by its writer).
#[derive(Debug, Clone, Copy)]
pub(super) struct Bounds {
    pub(super) raw_start: u64,
    pub(super) end: u64,
    pub(super) unclosed: bool,
}

/// One object's raw data in a segment.
#[derive(Debug, Clone)]
pub(super) struct SegChan {
    pub(super) obj: usize,
    /// Its data type code, as the file gives it.
    pub(super) code: u32,
    /// Values per chunk.
    pub(super) n: u64,
    /// Contiguous: byte offset of its values in a chunk; interleaved: within a row.
    pub(super) offset: u64,
}

/// The chunks of a segment whose channels all have data types `wip` reads.
#[derive(Debug)]
pub(super) struct Raw {
    /// Per channel of the segment.
    pub(super) types: Vec<DataType>,
    pub(super) chunk_size: u64,
    /// Bytes of one value of every channel.
    pub(super) row_bytes: u64,
    /// Complete chunks in the file.
    pub(super) full_chunks: u64,
    /// Bytes of a last, partial chunk (a cut file or a damaged segment).
    pub(super) partial: u64,
}

/// A segment being read.
#[derive(Debug)]
pub(super) struct SegPlan {
    pub(super) index: u64,
    pub(super) start: u64,
    pub(super) raw_start: u64,
    pub(super) interleaved: bool,
    pub(super) be: bool,
    pub(super) chans: Vec<SegChan>,
    /// The layout of its raw data; `None` without values to read, or when a channel's data
    /// type is not read (refused, naming it, when the channels are checked).
    pub(super) raw: Option<Raw>,
    /// What is wrong after this segment's readable data.
    pub(super) fault: Option<TdmsKind>,
    /// Reading position: chunk, and value index within it.
    pub(super) chunk: u64,
    pub(super) pos: u64,
}

impl SegPlan {
    /// The plan of segment `index` at byte `start` with lead-in `lead`, bounds `bounds` and
    /// raw data channels `chans`, in a file of `file_len` bytes.
    pub(super) fn new(
        (index, start): (u64, u64),
        lead: &LeadIn,
        bounds: &Bounds,
        chans: Vec<SegChan>,
        objects: &Objects,
        file_len: u64,
    ) -> Result<Self, TdmsKind> {
        let interleaved = lead.interleaved();
        let mut plan = SegPlan {
            index,
            start,
            raw_start: bounds.raw_start,
            interleaved,
            be: lead.big_endian(),
            chans,
            raw: None,
            fault: None,
            chunk: 0,
            pos: 0,
        };
        if plan.chans.is_empty() {
            return Ok(plan);
        }
        // Unsupported types: named when the header is built or the plan checked.
        let Some(types) = plan
            .chans
            .iter()
            .map(|c| DataType::of_code(c.code))
            .collect::<Option<Vec<_>>>()
        else {
            return Ok(plan);
        };
        let bad = |what: String| TdmsKind::BadSegment {
            segment: index,
            what,
        };
        let row_bytes: u64 = types.iter().map(|t| t.size() as u64).sum();
        let chunk_size = if interleaved {
            let n0 = plan.chans[0].n;
            if plan.chans.iter().any(|c| c.n != n0) {
                let detail = plan
                    .chans
                    .iter()
                    .map(|c| format!("`{}` {}", objects[c.obj].name, c.n))
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(bad(format!(
                    "interleaved channels have different lengths ({detail})"
                )));
            }
            row_bytes.checked_mul(n0).ok_or_else(|| {
                bad(format!(
                    "{n0} values per chunk is past any file (a damaged length)"
                ))
            })?
        } else {
            // The offsets were added up with checks: the last channel ends the chunk.
            plan.chans
                .iter()
                .zip(&types)
                .next_back()
                .map_or(0, |(c, t)| c.offset + c.n * t.size() as u64)
        };
        let (raw_start, end) = (bounds.raw_start, bounds.end);
        let declared = end.saturating_sub(raw_start);
        let avail = end.min(file_len).saturating_sub(raw_start);
        if chunk_size == 0 {
            if declared > 0 {
                return Err(bad(format!(
                    "{declared} bytes of raw data but its channels hold no values"
                )));
            }
            plan.chans.clear();
            return Ok(plan);
        }
        let (full_chunks, partial) = (avail / chunk_size, avail % chunk_size);
        let truncated = |end: u64| TdmsKind::Truncated {
            segment: index,
            end,
            len: file_len,
        };
        if end > file_len {
            plan.fault = Some(truncated(end));
        } else if partial > 0 {
            plan.fault = Some(if bounds.unclosed {
                truncated(raw_start + (full_chunks + 1) * chunk_size)
            } else {
                bad(format!(
                    "raw data of {declared} bytes is not a whole number of {chunk_size}-byte chunks"
                ))
            });
        }
        plan.raw = Some(Raw {
            types,
            chunk_size,
            row_bytes,
            full_chunks,
            partial,
        });
        Ok(plan)
    }
}
