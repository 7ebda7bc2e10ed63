//! The telemetry reads the reader targets check: a file read whole and through time ranges
//! picked from it, the MCAP reader on one and two threads, the CSV fast path against the
//! row-by-row reader.

use std::path::Path;

use wip_model::rng::Rng;

use crate::engine::pick;

/// Most sample times a read keeps for the subset check (the inputs are small; a pathological
/// one that yields more is only read, not compared).
const MAX_CHECKED_SAMPLES: usize = 1 << 22;

/// One read of a telemetry file through [`wip_telemetry::open`].
struct Read {
    /// The sample times in ns, in order, or `None` past [`MAX_CHECKED_SAMPLES`].
    times_ns: Option<Vec<i64>>,
    samples: u64,
    /// The error that ended the read (at the open or later).
    error: Option<anyhow::Error>,
}

fn read_range(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Read {
    let mut r = Read {
        times_ns: Some(Vec::new()),
        samples: 0,
        error: None,
    };
    let mut src = match wip_telemetry::open(path, range_s.into()) {
        Ok(s) => s,
        Err(e) => {
            r.error = Some(e.into());
            return r;
        }
    };
    let period_ns = src.header().period_ns as i64;
    loop {
        match src.next_block() {
            Ok(Some(b)) => {
                r.samples += b.len() as u64;
                if r.samples as usize > MAX_CHECKED_SAMPLES {
                    r.times_ns = None;
                }
                if let Some(t) = r.times_ns.as_mut() {
                    t.extend((0..b.len() as i64).map(|i| b.t0_ns + i * period_ns));
                }
            }
            Ok(None) => return r,
            Err(e) => {
                r.error = Some(e.into());
                return r;
            }
        }
    }
}

/// The furthest time `wip convert --from/--to` lets through, s (its `MAX_TIME_S`).
const CLI_MAX_TIME_S: f64 = 9.0e9;

/// Time ranges to read `data` with, picked from its bytes: around the times the full read saw
/// (first, a middle one, the last, a nanosecond either side) and hostile ones within what the
/// command line admits (±9e9 s, 0, the smallest positive float, negative times, empty ranges,
/// from after to), and bounds beyond it (NaN, infinities, ±1e300, 9.3e9 s, whose nanoseconds
/// overflow `i64`): the readers clamp a bound beyond ±2^62 ns and refuse a NaN one.
fn ranges_for(data: &[u8], times_ns: &[i64]) -> Vec<(Option<f64>, Option<f64>)> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    let mut rng = Rng::new(h);
    let s = |ns: i64| ns as f64 * 1e-9;
    let mut picks: Vec<Option<f64>> = vec![
        None,
        Some(CLI_MAX_TIME_S),
        Some(-CLI_MAX_TIME_S),
        Some(-1.0),
        Some(0.0),
        Some(f64::MIN_POSITIVE),
        Some(f64::NAN),
        Some(f64::INFINITY),
        Some(f64::NEG_INFINITY),
        Some(1e300),
        Some(-1e300),
        Some(9.3e9),
    ];
    if let (Some(&first), Some(&last)) = (times_ns.first(), times_ns.last()) {
        let mid = times_ns[times_ns.len() / 2];
        for t in [first, mid, last] {
            picks.extend([Some(s(t)), Some(s(t) - 1e-9), Some(s(t) + 1e-9)]);
        }
        picks.push(Some(s(first + (last - first) / 3)));
    }
    (0..3)
        .map(|_| {
            (
                picks[pick(&mut rng, picks.len())],
                picks[pick(&mut rng, picks.len())],
            )
        })
        .collect()
}

/// The outcome of reading a telemetry file to the end, as a short signature; then the same file
/// read again through time ranges picked from it ([`ranges_for`]). A range read must not panic,
/// and when the full read went to the end without error, every sample a range read returns is
/// one of the full read's (by time) and, for bounds within ±9e9 s, lies within the range.
pub(crate) fn read_all(path: &Path) -> String {
    let full = read_range(path, (None, None));
    let sig = match &full.error {
        Some(e) => signature(e),
        None => format!("ok {}", (full.samples as f64 + 1.0).log2() as u32),
    };
    let data = std::fs::read(path).unwrap_or_default();
    let times = full.times_ns.as_deref().unwrap_or(&[]);
    let mut ranged = Vec::new();
    for range in ranges_for(&data, times) {
        let r = read_range(path, range);
        ranged.push(if r.error.is_some() { 'e' } else { 'o' });
        let (Some(all), Some(part), None) = (&full.times_ns, &r.times_ns, &full.error) else {
            continue;
        };
        let mut sorted = all.clone();
        sorted.sort_unstable();
        for &t in part {
            assert!(
                sorted.binary_search(&t).is_ok(),
                "range {range:?}: sample at {t} ns is not one of the full read's"
            );
            let t_s = t as f64 * 1e-9;
            let admitted = |b: Option<f64>| b.is_none_or(|x| x.abs() <= CLI_MAX_TIME_S);
            if admitted(range.0) && admitted(range.1) {
                assert!(
                    range.0.is_none_or(|f| t_s >= f - 1e-9)
                        && range.1.is_none_or(|to| t_s <= to + 1e-9),
                    "range {range:?}: sample at {t} ns is outside it"
                );
            }
        }
    }
    format!("{sig} {}", ranged.iter().collect::<String>())
}

/// A digest of everything an MCAP read on `threads` gives: the header, each block's time,
/// length, values (FNV-1a of their bits, running) and the read offset after it, the error that
/// ended the read with its position, the report, the warnings and the final read offset.
pub(crate) fn mcap_read_on(
    path: &Path,
    range_s: (Option<f64>, Option<f64>),
    threads: usize,
) -> String {
    use std::fmt::Write as _;
    use wip_telemetry::BlockSource as _;
    let mut src = match wip_telemetry::mcap::McapSource::open(path, range_s.into()) {
        Ok(s) => s,
        Err(e) => return format!("open: {e} {:?}", e.at),
    };
    src.set_decode_threads(threads);
    let mut out = format!("{:?}\n", src.header());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let end = loop {
        match src.next_block() {
            Ok(Some(b)) => {
                for x in b.values.iter().flatten() {
                    h = (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3);
                }
                let _ = writeln!(out, "{} {} {h:x} {}", b.t0_ns, b.len(), src.bytes_read());
            }
            Ok(None) => break "end".to_string(),
            Err(e) => break format!("{e} {:?}", e.at),
        }
    };
    let _ = writeln!(
        out,
        "{end}\n{:?}\n{:?} {}",
        src.report(),
        src.describe(),
        src.bytes_read()
    );
    out
}

/// A CSV file read by the fast path (on 1 and 2 threads, in 1 MiB and in 61-byte chunks, so
/// that a small input crosses many chunk boundaries) gives exactly the row-by-row reader's
/// blocks, report and error.
pub(crate) fn csv_paths_agree(path: &Path) {
    use wip_telemetry::csv::CsvSource;
    use wip_telemetry::BlockSource;
    type Read = (
        Vec<(i64, Vec<Vec<u64>>)>,
        wip_telemetry::ReadReport,
        Option<String>,
    );
    let drain = |src: std::result::Result<CsvSource, wip_telemetry::TelemetryError>,
                 setup: &dyn Fn(&mut CsvSource)|
     -> std::result::Result<Read, String> {
        let mut src = src.map_err(|e| e.to_string())?;
        setup(&mut src);
        let mut blocks = Vec::new();
        let error = loop {
            match src.next_block() {
                Ok(Some(b)) => blocks.push((
                    b.t0_ns,
                    b.values
                        .iter()
                        .map(|v| v.iter().map(|x| x.to_bits()).collect())
                        .collect(),
                )),
                Ok(None) => break None,
                Err(e) => break Some(e.to_string()),
            }
        };
        Ok((blocks, src.report().clone(), error))
    };
    let reference = drain(
        CsvSource::open_row_by_row(path, wip_telemetry::TimeRange::ALL),
        &|_| {},
    );
    for (threads, chunk) in [(1, None), (2, Some(61))] {
        let fast = drain(
            CsvSource::open_range(path, wip_telemetry::TimeRange::ALL),
            &|s| {
                s.set_decode_threads(threads);
                if let Some(c) = chunk {
                    s.set_chunk_bytes(c);
                }
            },
        );
        assert!(
            fast == reference,
            "the fast path ({threads} threads, chunks {chunk:?}) and the row-by-row reader differ"
        );
    }
}

/// The first words of an error without numbers and paths, so that outcomes group by kind.
pub(crate) fn signature(e: &anyhow::Error) -> String {
    let s = format!("{e:#}");
    let s = s.split_once(": ").map_or(s.as_str(), |(_, r)| r);
    s.split_whitespace()
        .take(6)
        .filter(|w| !w.chars().any(|c| c.is_ascii_digit()))
        .collect::<Vec<_>>()
        .join(" ")
}
