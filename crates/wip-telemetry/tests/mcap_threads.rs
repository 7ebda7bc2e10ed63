//! The MCAP reader opening chunks on workers of its own
//! ([`BlockSource::set_decode_threads`]): with 1, 2 or 3 threads, the same blocks, the same
//! report, the same read offsets block by block and the same error at the same place, on
//! normal files and on damaged ones.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use wip_telemetry::mcap::{Encoding, McapSource};
use wip_telemetry::{BlockSource, Header, Position, ReadReport, TimeRange};

const PERIOD_NS: u64 = 20_000;
const BLOCK: usize = 1000;

/// A test file: channels (topic, first block, end block), blocks, chunk size, message
/// encoding, and whether the summary (definitions and chunk index) is written.
struct Spec {
    topics: Vec<(&'static str, usize, usize)>,
    blocks: usize,
    chunk_size: u64,
    encoding: Encoding,
    summary: bool,
    /// (channel, block) of a message whose data is not a `wip.SampleBlock`.
    bad_message: Option<(usize, usize)>,
    /// (channel, block) of a message of one value more than a message may hold.
    long_message: Option<(usize, usize)>,
    zstd: bool,
    /// Chunk CRCs written (without, damage inside a chunk reaches the record and message
    /// checks).
    crcs: bool,
}

impl Spec {
    fn new(encoding: Encoding) -> Self {
        Self {
            topics: vec![
                ("/wip/vent_pressure", 0, usize::MAX),
                ("/wip/hammer_pressure", 0, usize::MAX),
                ("/wip/load_cell", 0, usize::MAX),
            ],
            blocks: 120,
            chunk_size: 1 << 16,
            encoding,
            summary: true,
            bad_message: None,
            long_message: None,
            zstd: true,
            crcs: true,
        }
    }
}

/// Sample `i` of channel `c`: a wave, a dropout every 997th sample.
fn value(c: usize, i: usize) -> f64 {
    if (i + c).is_multiple_of(997) {
        f64::NAN
    } else {
        100.0 * (c + 1) as f64 + (i as f64 * 0.003).sin() * 40.0
    }
}

/// How many of the first `n` samples of channels `0..channels` are dropouts.
fn nans(channels: usize, n: usize) -> u64 {
    (0..channels)
        .map(|c| (0..n).filter(|&i| value(c, i).is_nan()).count() as u64)
        .sum()
}

fn write(path: &Path, spec: &Spec) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut opts = mcap::WriteOptions::new()
        .profile("wip.telemetry")
        .compression(spec.zstd.then_some(mcap::Compression::Zstd))
        .chunk_size(Some(spec.chunk_size))
        .calculate_chunk_crcs(spec.crcs);
    if !spec.summary {
        opts = opts
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_chunk_indexes(false)
            .emit_statistics(false)
            .emit_message_indexes(false)
            .repeat_channels(false)
            .repeat_schemas(false);
    }
    let mut w = opts.create(f).unwrap();
    let schema = match spec.encoding {
        Encoding::Protobuf => w.add_schema(
            wip_telemetry::mcap::SCHEMA_NAME,
            "protobuf",
            &wip_telemetry::proto::file_descriptor_set(),
        ),
        Encoding::Json => w.add_schema(
            wip_telemetry::mcap::SCHEMA_NAME,
            "jsonschema",
            wip_telemetry::mcap::SCHEMA_JSON.as_bytes(),
        ),
    }
    .unwrap();
    let meta = BTreeMap::from([("unit".to_string(), "psig".to_string())]);
    // Each channel is defined just before its first message.
    let mut ids = vec![0u16; spec.topics.len()];
    for k in 0..spec.blocks {
        for (c, &(topic, first, end)) in spec.topics.iter().enumerate() {
            if k < first || k >= end {
                continue;
            }
            if k == first {
                ids[c] = (w.add_channel(schema, topic, spec.encoding.as_str(), &meta)).unwrap();
            }
            let n = if spec.long_message == Some((c, k)) {
                wip_telemetry::mcap::MESSAGE_VALUES_LIMIT + 1
            } else {
                BLOCK
            };
            let values: Vec<f64> = (k * BLOCK..k * BLOCK + n).map(|i| value(c, i)).collect();
            let t_ns = (k * BLOCK) as u64 * PERIOD_NS;
            let mut data = Vec::new();
            match spec.encoding {
                Encoding::Protobuf => {
                    wip_telemetry::proto::encode(&mut data, t_ns as i64, PERIOD_NS, &values)
                }
                Encoding::Json => {
                    let text: Vec<String> = (values.iter())
                        .map(|x| {
                            if x.is_nan() {
                                "null".to_string()
                            } else {
                                format!("{x:?}")
                            }
                        })
                        .collect();
                    data = format!(
                        r#"{{"timestamp":{{"sec":{},"nsec":{}}},"sample_period_ns":{PERIOD_NS},"values":[{}]}}"#,
                        t_ns / 1_000_000_000,
                        t_ns % 1_000_000_000,
                        text.join(",")
                    )
                    .into_bytes();
                }
            }
            if spec.bad_message == Some((c, k)) {
                data = b"\xff\xff not a message".to_vec();
            }
            let header = mcap::records::MessageHeader {
                channel_id: ids[c],
                sequence: (k - first) as u32,
                log_time: t_ns,
                publish_time: t_ns,
            };
            w.write_to_known_channel(&header, &data).unwrap();
        }
    }
    w.finish().unwrap();
}

/// The chunk index of a file written with a summary: (first and last message time, offset,
/// length), in file order.
fn chunks(path: &Path) -> Vec<(u64, u64, u64, u64)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut c: Vec<(u64, u64, u64, u64)> = (summary.chunk_indexes.iter())
        .map(|c| {
            let times = (c.message_start_time, c.message_end_time);
            (times.0, times.1, c.chunk_start_offset, c.chunk_length)
        })
        .collect();
    c.sort_by_key(|c| c.2);
    c
}

/// Everything a read gives: the header, each block's first time and values (as bits, so
/// that NaN equals NaN) with the read offset after it, the report, the warnings, and the error
/// that ended it with its position.
#[derive(Debug, PartialEq)]
struct Read {
    header: Header,
    blocks: Vec<(i64, Vec<Vec<u64>>, u64)>,
    report: ReadReport,
    describe: Vec<String>,
    error: Option<(String, Position)>,
    /// The read offset at the end.
    end_offset: u64,
}

impl Read {
    fn samples(&self, c: usize) -> Vec<f64> {
        (self.blocks.iter())
            .flat_map(|b| b.1[c].iter().map(|&x| f64::from_bits(x)))
            .collect()
    }
    fn len(&self) -> usize {
        self.blocks.iter().map(|b| b.1[0].len()).sum()
    }
}

fn read_source(mut src: Box<dyn BlockSource>, threads: usize) -> Read {
    src.set_decode_threads(threads);
    let header = src.header().clone();
    let mut blocks = Vec::new();
    let mut last_offset = 0;
    let error = loop {
        match src.next_block() {
            Ok(Some(b)) => {
                let offset = src.bytes_read();
                assert!(offset >= last_offset, "bytes_read goes back");
                last_offset = offset;
                let values = (b.values.iter())
                    .map(|v| v.iter().map(|x| x.to_bits()).collect())
                    .collect();
                blocks.push((b.t0_ns, values, offset));
            }
            Ok(None) => break None,
            Err(e) => break Some((e.to_string(), e.at)),
        }
    };
    // Past the end the source stays ended.
    assert!(matches!(src.next_block(), Ok(None)));
    Read {
        header,
        blocks,
        report: src.report().clone(),
        describe: src.describe(),
        error,
        end_offset: src.bytes_read(),
    }
}

/// The read of `path` (channels `keep` only, if given) on `threads`.
fn read(path: &Path, range: TimeRange, keep: &[bool], threads: usize) -> Read {
    let src: Box<dyn BlockSource> = Box::new(McapSource::open(path, range).unwrap());
    let src = if keep.is_empty() {
        src
    } else {
        wip_telemetry::select(src, keep)
    };
    read_source(src, threads)
}

/// The read on 1 thread, after checking that 2 and 3 threads give the same.
fn same_on_any_threads(path: &Path, range: TimeRange, keep: &[bool]) -> Read {
    let one = read(path, range, keep, 1);
    for threads in [2, 3] {
        let many = read(path, range, keep, threads);
        assert_eq!(many, one, "{} on {threads} threads", path.display());
    }
    one
}

fn file(d: &tempfile::TempDir, name: &str, spec: &Spec) -> PathBuf {
    let p = d.path().join(name);
    write(&p, spec);
    p
}

#[test]
fn json_and_protobuf_files_read_the_same_on_1_2_and_3_threads() {
    let d = tempfile::tempdir().unwrap();
    for encoding in [Encoding::Protobuf, Encoding::Json] {
        let p = file(&d, "normal.mcap", &Spec::new(encoding));
        assert!(chunks(&p).len() >= 20, "{}", chunks(&p).len());
        let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
        assert_eq!(r.error, None);
        assert_eq!(r.len(), 120 * BLOCK);
        for c in 0..3 {
            let want: Vec<f64> = (0..120 * BLOCK).map(|i| value(c, i)).collect();
            let got = r.samples(c);
            assert!(
                (got.iter().zip(&want))
                    .all(|(a, b)| a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan()),
                "channel {c}"
            );
        }
        // A dropout every 997th sample of each channel.
        assert_eq!(r.report.dropouts, nans(3, 120 * BLOCK));
        assert_eq!(r.end_offset, std::fs::metadata(&p).unwrap().len());
        // The offsets grow block by block: the read follows the file.
        assert!(r.blocks.first().unwrap().2 < r.blocks.last().unwrap().2 / 2);
    }
}

#[test]
fn a_truncated_last_chunk_ends_the_read_at_that_chunk_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let full = file(&d, "full.mcap", &Spec::new(Encoding::Protobuf));
    let &(t_last, _, offset, length) = chunks(&full).last().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let p = d.path().join("cut.mcap");
    std::fs::write(&p, &bytes[..(offset + length / 2) as usize]).unwrap();
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    assert_eq!(
        r.error,
        Some((
            format!(
                "{} (byte {offset}): the file ends in the middle of a record (truncated)",
                p.display()
            ),
            Position::Byte(offset)
        ))
    );
    // The complete prefix: every sample before the last chunk's first message.
    assert_eq!(r.len() as u64, t_last / PERIOD_NS);
}

/// Where a zstd chunk's compressed data starts: after opcode, record length, start and end
/// time, uncompressed size and CRC, the compression's name (`zstd`) and the compressed size.
const ZSTD_DATA_AT: u64 = 1 + 8 + 8 + 8 + 8 + 4 + (4 + 4) + 8;

/// The chunk record at `offset` (of `length` bytes) in `bytes`, its length claiming 100 bytes
/// more than it holds, followed by 50 bytes and the end of the file.
fn overlong_chunk(bytes: &[u8], offset: u64, length: u64) -> Vec<u8> {
    let mut chunk = bytes[offset as usize..(offset + length) as usize].to_vec();
    let body = u64::from_le_bytes(chunk[1..9].try_into().unwrap());
    chunk[1..9].copy_from_slice(&(body + 100).to_le_bytes());
    chunk.extend_from_slice(&[0; 50]);
    chunk
}

/// The error of a file cut in the record at byte `at`.
fn cut_at(p: &Path, at: u64) -> Option<(String, Position)> {
    let what = "the file ends in the middle of a record (truncated)";
    Some((
        format!("{} (byte {at}): {what}", p.display()),
        Position::Byte(at),
    ))
}

#[test]
fn a_chunk_whose_record_runs_past_the_end_gives_its_messages_then_the_cut() {
    // The last chunk's record claims more than it holds and the file ends inside the claim:
    // its compressed data is whole, so its messages come out, as from a reader that reads
    // into the chunk, before the cut is reported.
    let d = tempfile::tempdir().unwrap();
    let full = file(&d, "full.mcap", &Spec::new(Encoding::Protobuf));
    let &(_, _, offset, length) = chunks(&full).last().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let p = d.path().join("long.mcap");
    let chunk = overlong_chunk(&bytes, offset, length);
    std::fs::write(&p, [&bytes[..offset as usize], &chunk].concat()).unwrap();
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    assert_eq!(r.error, cut_at(&p, offset));
    assert_eq!(r.len(), 120 * BLOCK);
}

#[test]
fn a_cut_chunk_right_after_the_magic_gives_its_messages_too() {
    // The file's magic, then the first chunk (no header record), cut as above.
    let d = tempfile::tempdir().unwrap();
    let full = file(&d, "full.mcap", &Spec::new(Encoding::Protobuf));
    let c = chunks(&full);
    let (_, _, offset, length) = c[0];
    let bytes = std::fs::read(&full).unwrap();
    let p = d.path().join("first.mcap");
    let chunk = overlong_chunk(&bytes, offset, length);
    std::fs::write(&p, [mcap::MAGIC, &chunk].concat()).unwrap();
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    // The first record's position is the file's start, its magic included.
    assert_eq!(r.error, cut_at(&p, 0));
    assert_eq!(r.len() as u64, c[1].0 / PERIOD_NS);
}

#[test]
fn a_damaged_chunk_cut_short_is_reported_as_damaged_on_any_thread_count() {
    // The last chunk's zstd frame is damaged at its start and the file ends in the middle of
    // it: the damage is what is reported, as a reader that decompresses what it has finds it.
    let d = tempfile::tempdir().unwrap();
    let full = file(&d, "full.mcap", &Spec::new(Encoding::Protobuf));
    let &(t_last, _, offset, length) = chunks(&full).last().unwrap();
    let mut bytes = std::fs::read(&full).unwrap();
    let frame = (offset + ZSTD_DATA_AT) as usize;
    assert_eq!(
        bytes[frame..frame + 4],
        [0x28, 0xb5, 0x2f, 0xfd],
        "a zstd frame"
    );
    bytes[frame..frame + 4].copy_from_slice(b"JUNK");
    bytes.truncate((offset + length / 2) as usize);
    let p = d.path().join("cut.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    let (error, at) = r.error.clone().unwrap();
    assert_eq!(at, Position::Byte(offset));
    assert!(error.contains("Error during decompression"), "{error}");
    assert_eq!(r.len() as u64, t_last / PERIOD_NS);
}

#[test]
fn a_chunk_with_a_bad_crc_in_the_middle_ends_the_read_there_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let p = file(&d, "crc.mcap", &Spec::new(Encoding::Json));
    let c = chunks(&p);
    let (t_bad, _, offset, _) = c[c.len() / 2];
    let mut bytes = std::fs::read(&p).unwrap();
    // The chunk's uncompressed CRC: after opcode, length, start and end time and size.
    let crc_at = offset as usize + 1 + 8 + 8 + 8 + 8;
    bytes[crc_at] ^= 0x5a;
    std::fs::write(&p, &bytes).unwrap();
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    let written = u32::from_le_bytes(bytes[crc_at..crc_at + 4].try_into().unwrap());
    let computed = written ^ 0x5a;
    assert_eq!(
        r.error,
        Some((
            format!(
                "{} (byte {offset}): Chunk CRC failed (expected {written:08X}, got {computed:08X})",
                p.display()
            ),
            Position::Byte(offset)
        ))
    );
    assert_eq!(r.len() as u64, t_bad / PERIOD_NS);
}

#[test]
fn a_message_that_fails_to_decode_in_the_middle_ends_the_read_there_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    for (encoding, long) in [
        (Encoding::Protobuf, false),
        (Encoding::Json, false),
        (Encoding::Protobuf, true),
        (Encoding::Json, true),
    ] {
        let mut spec = Spec::new(encoding);
        if long {
            spec.long_message = Some((1, 70));
        } else {
            spec.bad_message = Some((1, 70));
        }
        let p = file(&d, "bad.mcap", &spec);
        let t_bad = (70 * BLOCK) as u64 * PERIOD_NS;
        // The first chunk with messages at the bad one's time holds it (channel 1 comes
        // before channel 2 there).
        let &(_, _, offset, _) = (chunks(&p).iter())
            .find(|c| c.0 <= t_bad && t_bad <= c.1)
            .unwrap();
        let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
        let detail = match (encoding, long) {
            (_, true) => "more than 1048576 values (the profile's blocks hold about 1000): write shorter blocks",
            (Encoding::Protobuf, false) => "not a wip.SampleBlock: wire type 7 (groups are not supported) at byte 3",
            (Encoding::Json, false) => "not a wip.SampleBlock: expected value at line 1 column 1",
        };
        assert_eq!(
            r.error,
            Some((
                format!(
                    "{} (byte {offset}): channel `/wip/hammer_pressure` message 70: {detail}",
                    p.display()
                ),
                Position::Byte(offset)
            ))
        );
        // The prefix every channel has: up to the bad message's block.
        assert_eq!(r.len(), 70 * BLOCK);
    }
}

#[test]
fn a_channel_that_starts_late_is_dropouts_or_an_error_alike_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    // 3 s in, past the span the reader looks ahead for channels before it fixes them.
    let mut spec = Spec::new(Encoding::Protobuf);
    spec.topics[2].1 = 150;
    spec.blocks = 200;
    let p = file(&d, "late.mcap", &spec);
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    assert_eq!(r.error, None);
    assert_eq!(r.header.channels.len(), 3);
    assert_eq!(r.len(), 200 * BLOCK);
    assert!(r.samples(2)[..150 * BLOCK].iter().all(|x| x.is_nan()));
    assert_eq!(r.samples(2)[150 * BLOCK + 1], value(2, 150 * BLOCK + 1));
    let late_nans = (150 * BLOCK..200 * BLOCK)
        .filter(|&i| value(2, i).is_nan())
        .count() as u64;
    assert_eq!(
        r.report.dropouts,
        nans(2, 200 * BLOCK) + 150 * BLOCK as u64 + late_nans
    );
    assert_eq!(r.report.notes, Vec::<String>::new());
    // Without a summary nothing names the channel before its first message.
    spec.summary = false;
    let p = file(&d, "late_stream.mcap", &spec);
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    assert_eq!(r.header.channels.len(), 2);
    let (text, at) = r.error.clone().unwrap();
    let Position::Byte(offset) = at else {
        panic!("{at:?}")
    };
    assert!(offset > 0);
    assert_eq!(
        text,
        format!(
            "{} (byte {offset}): channel `/wip/load_cell` first appears after the start of the file, which has no summary naming it (a stream or a cut file): define every channel before the first message",
            p.display()
        )
    );
    // The two channels' messages of block 150 come before the late one's.
    assert_eq!(r.len(), 151 * BLOCK);
}

#[test]
fn a_vent_only_selection_reads_the_same_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    for encoding in [Encoding::Protobuf, Encoding::Json] {
        let mut spec = Spec::new(encoding);
        spec.bad_message = Some((0, 90));
        let p = file(&d, "sel.mcap", &spec);
        let full = read(&p, TimeRange::ALL, &[], 1);
        let vent = same_on_any_threads(&p, TimeRange::ALL, &[true, false, false]);
        assert_eq!(vent.error, full.error);
        assert_eq!(vent.len(), 90 * BLOCK);
        assert_eq!(vent.blocks.len(), full.blocks.len());
        for (v, f) in vent.blocks.iter().zip(&full.blocks) {
            assert_eq!((v.0, &v.1[0], v.2), (f.0, &f.1[0], f.2));
        }
    }
}

#[test]
fn a_time_range_reads_the_same_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let p = file(&d, "range.mcap", &Spec::new(Encoding::Protobuf));
    let r = same_on_any_threads(&p, TimeRange::new(Some(0.5), Some(1.5)), &[]);
    assert_eq!(r.error, None);
    assert_eq!(r.len(), 50_001);
    assert_eq!(r.blocks[0].0, 500_000_000);
}

#[test]
fn a_source_dropped_after_a_few_blocks_stops_its_chunk_workers() {
    let d = tempfile::tempdir().unwrap();
    let p = file(&d, "early.mcap", &Spec::new(Encoding::Protobuf));
    let full = read(&p, TimeRange::ALL, &[], 1);
    for _ in 0..20 {
        let mut src = McapSource::open(&p, TimeRange::ALL).unwrap();
        src.set_decode_threads(2);
        for k in 0..3 {
            let b = src.next_block().unwrap().unwrap();
            let bits: Vec<u64> = b.values[1].iter().map(|x| x.to_bits()).collect();
            assert_eq!((b.t0_ns, &bits), (full.blocks[k].0, &full.blocks[k].1[1]));
        }
        drop(src);
    }
}

#[test]
fn a_stream_reads_on_the_callers_thread_alike() {
    let d = tempfile::tempdir().unwrap();
    let p = file(&d, "stream.mcap", &Spec::new(Encoding::Json));
    let bytes = std::fs::read(&p).unwrap();
    let stream = |threads| {
        let src = McapSource::from_reader(Box::new(std::io::Cursor::new(bytes.clone())), &p);
        read_source(Box::new(src.unwrap()), threads)
    };
    let one = stream(1);
    assert_eq!(one.error, None);
    assert_eq!(stream(2), one);
    assert_eq!(read(&p, TimeRange::ALL, &[], 2), one);
}

#[test]
fn a_time_range_in_a_file_whose_chunk_index_is_wrong_reads_the_same_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let p = file(&d, "index.mcap", &Spec::new(Encoding::Protobuf));
    let mut bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ci = &summary.chunk_indexes[2];
    // The chunk index record: opcode, length, start and end time, then the chunk's offset.
    let at = (0..bytes.len() - 33)
        .find(|&i| {
            bytes[i] == 0x08
                && bytes[i + 9..i + 17] == ci.message_start_time.to_le_bytes()
                && bytes[i + 25..i + 33] == ci.chunk_start_offset.to_le_bytes()
        })
        .unwrap()
        + 25;
    let absurd = u64::MAX - 3;
    bytes[at..at + 8].copy_from_slice(&absurd.to_le_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let r = same_on_any_threads(&p, TimeRange::new(Some(0.5), Some(1.5)), &[]);
    assert_eq!(r.error, None);
    assert_eq!(r.len(), 50_001);
    assert_eq!(
        r.report.notes,
        [format!(
            "the chunk index does not match the file (entry 2: chunk at byte {absurd}, {} bytes: outside the data section): read from the start",
            ci.chunk_length
        )]
    );
}

#[test]
fn a_channel_that_stops_is_waited_for_alike_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    // The hammer channel stops at 1.2 s; the file goes on for 8 s, past the wait for it.
    let mut spec = Spec::new(Encoding::Protobuf);
    spec.topics[1].2 = 60;
    spec.blocks = 400;
    let p = file(&d, "stop.mcap", &spec);
    let r = same_on_any_threads(&p, TimeRange::ALL, &[]);
    assert_eq!(r.error, None);
    assert_eq!(r.len(), 400 * BLOCK);
    assert!(r.samples(1)[60 * BLOCK..].iter().all(|x| x.is_nan()));
    assert_eq!(
        r.report.notes,
        [format!(
            "channel `/wip/hammer_pressure` has no data from t = {} s while the others go on: after waiting 5 s of samples for it, its samples are dropouts",
            1_200_000_000.0 * 1e-9
        )]
    );
}

#[test]
fn damaged_files_read_the_same_on_1_and_2_threads() {
    let d = tempfile::tempdir().unwrap();
    let mut rng: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move |n: usize| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng % n as u64) as usize
    };
    let mut errors = std::collections::BTreeSet::new();
    for (encoding, zstd) in [
        (Encoding::Protobuf, true),
        (Encoding::Protobuf, false),
        (Encoding::Json, false),
    ] {
        let mut spec = Spec::new(encoding);
        spec.blocks = 40;
        spec.chunk_size = 1 << 14;
        spec.zstd = zstd;
        spec.crcs = zstd;
        let p = file(&d, "whole.mcap", &spec);
        let whole = std::fs::read(&p).unwrap();
        let q = d.path().join("damaged.mcap");
        for case in 0..80 {
            let mut bytes = whole.clone();
            let at = next(bytes.len());
            match case % 4 {
                0 => bytes[at] ^= 1 << next(8),
                1 => bytes.truncate(at),
                2 => bytes[at..(at + 8).min(whole.len())].fill(0xff),
                _ => drop(bytes.drain(at..(at + 1 + next(64)).min(whole.len()))),
            }
            std::fs::write(&q, &bytes).unwrap();
            let Ok(src) = McapSource::open(&q, TimeRange::ALL) else {
                continue;
            };
            let one = read_source(Box::new(src), 1);
            let two = read(&q, TimeRange::ALL, &[], 2);
            assert_eq!(two, one, "case {case}");
            if let Some((text, _)) = &one.error {
                let kind = text.split(": ").nth(1).unwrap_or("");
                errors.insert(kind.split(' ').take(3).collect::<Vec<_>>().join(" "));
            }
        }
    }
    // The damage reaches the CRC, decompression, record, message and truncation checks.
    assert!(errors.len() >= 6, "{errors:?}");
}
