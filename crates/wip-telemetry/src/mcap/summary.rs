//! The summary section of an MCAP file, read from its footer: the schemas and channels it
//! defines and the chunk index, which a time-range read seeks by once it is checked against the
//! file.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

use mcap::records::Record;

use super::decoder::ChannelRec;
use super::profile::RECORD_LIMIT;

pub(super) enum Rec {
    /// Id, name, encoding and what is wrong with a protobuf descriptor.
    Schema(u16, String, String, Option<String>),
    Channel(u16, ChannelRec),
}

/// A chunk index entry: first and last message time, file offset and length of the chunk.
pub(super) type ChunkSpan = (u64, u64, u64, u64);

/// What the summary section holds that the reader uses.
pub(super) struct Summary {
    pub(super) recs: Vec<Rec>,
    pub(super) chunks: Vec<ChunkSpan>,
    /// Where the summary section starts (the data section ends before it).
    start: u64,
}

/// Parse the footer and summary section: definitions and chunk indexes. Lengths from the file
/// are checked before they are used; `None` for a file without a readable summary.
pub(super) fn read_summary(f: &mut File) -> Option<Summary> {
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
            Record::Schema { header, data } => {
                let problem = super::decoder::schema_problem(&header.name, &header.encoding, &data);
                recs.push(Rec::Schema(
                    header.id,
                    header.name,
                    header.encoding,
                    problem,
                ))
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
pub(super) fn check_chunk_index(f: &mut File, sum: &Summary) -> std::result::Result<(), String> {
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
pub(super) fn first_chunk_at(chunks: &[ChunkSpan], from_ns: i64) -> Option<u64> {
    let mut chunks = chunks.to_vec();
    chunks.sort_by_key(|c| c.2);
    let from = from_ns.max(0) as u64;
    // Blocks are stamped with their first sample: a chunk ending before `from` may still hold
    // the block that contains it, so start one chunk earlier.
    let idx = chunks.iter().position(|c| c.1 >= from)?;
    Some(chunks[idx.saturating_sub(1)].2)
}
