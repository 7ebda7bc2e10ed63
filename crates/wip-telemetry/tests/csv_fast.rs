//! The CSV reader's fast path (plain rows parsed in chunks, on worker threads) gives exactly the
//! row-by-row reader's blocks, report, notes and errors, for any number of threads, on files
//! several chunks long with every kind of line that stops the fast path placed in a late chunk.

use std::fmt::Write as _;
use std::path::Path;

use wip_telemetry::csv::CsvSource;
use wip_telemetry::{Block, BlockSource, ReadReport, TimeRange};

/// Everything a read gives: the blocks (values as bits, so NaN compares), the report, the
/// described dialect and warnings, the error text and the bytes read at the end.
#[derive(Debug, PartialEq)]
struct Read {
    blocks: Vec<(i64, Vec<Vec<u64>>)>,
    report: ReadReport,
    describe: Vec<String>,
    error: Option<String>,
    bytes: u64,
}

fn drain(mut src: CsvSource, keep: Option<&[bool]>) -> Read {
    if let Some(k) = keep {
        assert!(src.select(k));
    }
    let mut blocks = Vec::new();
    let mut error = None;
    let mut last_bytes = 0;
    loop {
        match src.next_block() {
            Ok(Some(Block { t0_ns, values })) => blocks.push((
                t0_ns,
                values
                    .iter()
                    .map(|v| v.iter().map(|x| x.to_bits()).collect())
                    .collect(),
            )),
            Ok(None) => break,
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
        let b = src.bytes_read();
        assert!(b >= last_bytes, "bytes_read went back");
        last_bytes = b;
    }
    Read {
        blocks,
        report: src.report().clone(),
        describe: src.describe(),
        error,
        bytes: last_bytes,
    }
}

/// The file read row by row, and fast on 1, 2 and 3 threads: all the same. Returns the read.
fn same_reads(path: &Path, keep: Option<&[bool]>) -> Read {
    let reference = match CsvSource::open_row_by_row(path, TimeRange::ALL) {
        Ok(src) => drain(src, keep),
        Err(e) => {
            let fast = CsvSource::open_range(path, TimeRange::ALL).map(|_| ());
            assert_eq!(fast.unwrap_err().to_string(), e.to_string());
            return Read {
                blocks: vec![],
                report: ReadReport::default(),
                describe: vec![],
                error: Some(e.to_string()),
                bytes: 0,
            };
        }
    };
    for threads in [1, 2, 3] {
        let mut src = CsvSource::open_range(path, TimeRange::ALL).unwrap();
        src.set_decode_threads(threads);
        let fast = drain(src, keep);
        // Progress counts the header too on the fast path; the rest is exact.
        let Read {
            blocks,
            report,
            describe,
            error,
            ..
        } = &fast;
        assert_eq!(error, &reference.error, "{threads} threads: {path:?}");
        assert_eq!(report, &reference.report, "{threads} threads: {path:?}");
        assert_eq!(describe, &reference.describe, "{threads} threads");
        assert_eq!(blocks.len(), reference.blocks.len(), "{threads} threads");
        assert!(
            blocks == &reference.blocks,
            "{threads} threads: blocks differ"
        );
    }
    // Longer (and shorter) blocks than the profile's: the same stretches of samples, report
    // and error.
    let period_ns = CsvSource::open_range(path, TimeRange::ALL)
        .unwrap()
        .header()
        .period_ns;
    for (threads, len) in [(1, 4096), (2, 4096), (2, 7)] {
        let mut src = CsvSource::open_range(path, TimeRange::ALL).unwrap();
        src.set_decode_threads(threads);
        src.set_block_len(len);
        let read = drain(src, keep);
        assert_eq!(read.error, reference.error, "{len}-sample blocks: {path:?}");
        let blocks = |r: &Read| ReadReport {
            blocks: 0,
            ..r.report.clone()
        };
        assert_eq!(blocks(&read), blocks(&reference), "{len}-sample blocks");
        assert!(read.blocks.iter().all(|b| b.1[0].len() <= len));
        assert!(
            stretches(&read, period_ns) == stretches(&reference, period_ns),
            "{len}-sample blocks: {path:?}"
        );
    }
    reference
}

/// The blocks of `r` joined where one continues the previous on the grid: (start, samples per
/// channel) of each stretch.
fn stretches(r: &Read, period_ns: u64) -> Vec<(i64, Vec<Vec<u64>>)> {
    let mut out: Vec<(i64, Vec<Vec<u64>>)> = Vec::new();
    for (t0, values) in &r.blocks {
        match out.last_mut() {
            Some((s0, v)) if *s0 + (v[0].len() as u64 * period_ns) as i64 == *t0 => {
                for (a, b) in v.iter_mut().zip(values) {
                    a.extend(b);
                }
            }
            _ => out.push((*t0, values.clone())),
        }
    }
    out
}

/// Rows of a 1 kHz log from 0 s, `t_s,p_vent_psig,p_hammer_psig,f_load_n`, about 30 bytes each;
/// `edit(i, line)` may change row `i`.
fn log(rows: usize, crlf: bool, mut edit: impl FnMut(usize, &mut String)) -> String {
    let mut s = String::from(
        "# wip.channel: p_vent_psig; unit=psig\n# wip.channel: p_hammer_psig; unit=psig\n\
         # wip.channel: f_load_n; unit=N\nt_s,p_vent_psig,p_hammer_psig,f_load_n\n",
    );
    for i in 0..rows {
        let mut line = format!(
            "{},{},{},{}",
            i as f64 / 1000.0,
            ((i * 7919) % 10007) as f64 / 100.0,
            ((i * 104729) % 1009) as f64 / 1000.0,
            (i % 97) as f64 * 0.5 - 20.0
        );
        edit(i, &mut line);
        s.push_str(&line);
        s.push_str(if crlf { "\r\n" } else { "\n" });
    }
    s
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A change to row `i` of [`log`].
type Edit = Box<dyn Fn(usize, &mut String)>;

/// Past the first rows and the first 1 MiB chunk: in the third chunk or later.
const LATE: usize = 90_000;
const ROWS: usize = 150_000;

#[test]
fn a_plain_log_reads_the_same_on_every_path() {
    let dir = tempfile::tempdir().unwrap();
    for (name, crlf) in [("lf.csv", false), ("crlf.csv", true)] {
        let p = write(dir.path(), name, &log(ROWS, crlf, |_, _| {}));
        let r = same_reads(&p, None);
        assert_eq!(r.error, None);
        assert_eq!(r.report.samples, ROWS as u64);
        assert!(r.bytes > 3 << 20, "{} bytes: several chunks", r.bytes);
        // Vent only.
        let r = same_reads(&p, Some(&[true, false, false]));
        assert_eq!(r.blocks[0].1.len(), 1);
    }
    // A bad cell in a CRLF file: the same line on every path.
    let bad = |i, l: &mut String| {
        if i == LATE {
            *l = format!("{},97.x,1,1", i as f64 / 1000.0)
        }
    };
    let p = write(dir.path(), "crlf_bad.csv", &log(ROWS, true, bad));
    let e = same_reads(&p, None).error.unwrap();
    assert!(
        e.ends_with("crlf_bad.csv:90005: column `p_vent_psig`: `97.x` is not a number"),
        "{e}"
    );
    // No line end after the last row.
    let mut text = log(ROWS, false, |_, _| {});
    text.pop();
    let p = write(dir.path(), "no_last_newline.csv", &text);
    assert_eq!(same_reads(&p, None).report.samples, ROWS as u64);
}

#[test]
fn lines_that_stop_the_fast_path_read_as_row_by_row() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Edit, Option<&str>)> = vec![
        (
            "comment",
            Box::new(|i, l| {
                if i == LATE {
                    l.insert_str(0, "# operator note\n")
                }
            }),
            None,
        ),
        (
            "blank",
            Box::new(|i, l| {
                if i == LATE {
                    l.push('\n')
                }
            }),
            None,
        ),
        (
            "quoted",
            Box::new(|i, l| {
                if i == LATE {
                    *l = format!("{},\"97.5\",1,1", i as f64 / 1000.0)
                }
            }),
            None,
        ),
        (
            "dropouts",
            Box::new(|i, l| {
                if i % 1000 == 7 {
                    *l = format!("{},nan,NULL,", i as f64 / 1000.0)
                } else if i % 777 == 3 {
                    *l = format!("{},,,", i as f64 / 1000.0)
                }
            }),
            None,
        ),
        (
            "bad cell",
            Box::new(|i, l| {
                if i == LATE {
                    *l = format!("{},97.x,1,1", i as f64 / 1000.0)
                }
            }),
            Some(":90005:"),
        ),
        (
            "short row",
            Box::new(|i, l| {
                if i == LATE {
                    *l = format!("{},97", i as f64 / 1000.0)
                }
            }),
            Some(":90005:"),
        ),
        (
            "gap",
            Box::new(|i, l| {
                if i >= LATE {
                    *l = l.replacen(
                        &format!("{}", i as f64 / 1000.0),
                        &format!("{}", i as f64 / 1000.0 + 2.5),
                        1,
                    )
                }
            }),
            None,
        ),
        (
            "resync",
            Box::new(|i, l| {
                if i >= LATE {
                    let late = if i == LATE { 0.00024 } else { 0.00048 };
                    *l = l.replacen(
                        &format!("{}", i as f64 / 1000.0),
                        &format!("{}", i as f64 / 1000.0 + late),
                        1,
                    )
                }
            }),
            None,
        ),
        (
            "time back",
            Box::new(|i, l| {
                if i == LATE {
                    *l = "1,1,1,1".to_string()
                }
            }),
            Some(":90005:"),
        ),
        (
            "rate change",
            Box::new(|i, l| {
                if i >= LATE {
                    let t = 90.0 + (i - LATE) as f64 * 0.0009;
                    *l = l.replacen(&format!("{}", i as f64 / 1000.0), &format!("{t}"), 1)
                }
            }),
            Some("rate"),
        ),
        (
            "long line",
            Box::new(|i, l| {
                if i == LATE {
                    l.push_str(&" ".repeat(100_000))
                }
            }),
            None,
        ),
        (
            "endless line",
            Box::new(|i, l| {
                if i == LATE {
                    l.push_str(&"9".repeat(1_100_000))
                }
            }),
            Some("line 90005 is longer"),
        ),
        (
            "lone CR",
            Box::new(|i, l| {
                if i == LATE {
                    l.push('\r')
                }
            }),
            None,
        ),
        (
            "exponents",
            Box::new(|i, l| {
                if i % 3 == 0 {
                    *l = format!(
                        "{:e},{:e},{:E},{}",
                        i as f64 / 1000.0,
                        i as f64 * 1.1e-7,
                        -(i as f64) * 3.3e5,
                        "+1.25"
                    )
                }
            }),
            None,
        ),
    ];
    for (name, edit, error) in cases {
        let p = write(
            dir.path(),
            &format!("{}.csv", name.replace(' ', "_")),
            &log(ROWS, false, edit),
        );
        let r = same_reads(&p, None);
        match (error, &r.error) {
            (None, None) => {}
            (Some(want), Some(got)) => assert!(got.contains(want), "{name}: {got}"),
            _ => panic!("{name}: error {:?}", r.error),
        }
        assert!(
            r.report.samples > LATE as u64 / 2,
            "{name}: {} samples",
            r.report.samples
        );
        if name == "gap" {
            assert_eq!(r.report.gaps.len(), 1);
        }
        if name == "resync" {
            assert_eq!(r.report.resyncs, 1);
        }
        let _ = same_reads(&p, Some(&[false, true, false]));
    }
}

#[test]
fn text_columns_dialects_and_ms_times_read_as_row_by_row() {
    let dir = tempfile::tempdir().unwrap();
    // A unitless notes column with text late in the file, and a text column not read.
    let mut s = String::from("time_ms;p_vent_psig;notes;stamp\n");
    for i in 0..ROWS {
        let note = if i == LATE {
            "valve stuck".to_string()
        } else {
            format!("{},5", i % 10)
        };
        writeln!(
            s,
            "{};{},25;{note};2026-12-15T10:00:{:02}",
            i,
            97 + i % 3,
            i % 60
        )
        .unwrap();
    }
    let p = write(dir.path(), "decimal_comma.csv", &s);
    let r = same_reads(&p, None);
    assert_eq!(r.error, None);
    assert!(
        r.report.notes.iter().any(|n| n.contains("holds text")),
        "{:?}",
        r.report.notes
    );
    assert!(
        r.report
            .notes
            .iter()
            .any(|n| n.contains("read as dropouts")),
        "{:?}",
        r.report.notes
    );
    // Tab separated, with a BOM.
    let tabbed = format!("\u{feff}{}", log(ROWS, true, |_, _| {}).replace(',', "\t"));
    let p = write(dir.path(), "tabs.csv", &tabbed);
    assert_eq!(same_reads(&p, None).error, None);
}
