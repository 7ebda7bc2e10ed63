//! The first pass of `analyze_file_with_first_pass` reads the vent channel alone
//! ([`Conditioner::open_vent`]): its conditioned vent samples are the full read's, bit for bit,
//! and where the full read meets an error the vent read does not, the analysis is the one of two
//! full reads (the prefix before the error), as is `analyze_file`'s single pass.

mod common;

use std::path::Path;

use wip_analyze::analyze_file;
use wip_analyze::condition::{Conditioned, Conditioner};
use wip_analyze::config::{AnalysisConfig, Norm};
use wip_analyze::driver::Exec;
use wip_analyze::file::analyze_file_with_first_pass;
use wip_analyze::shoot::Hammer;
use wip_telemetry::Channels;

/// A conditioned stream: per segment its start and vent samples (as bits), the hammer and
/// load-cell samples seen, and the error that ended it.
#[derive(Debug, PartialEq)]
struct Stream {
    segments: Vec<(u64, Vec<u64>)>,
    ph: usize,
    lc: usize,
    end: Option<String>,
}

fn stream(mut c: Conditioner) -> Stream {
    let mut s = Stream {
        segments: Vec::new(),
        ph: 0,
        lc: 0,
        end: None,
    };
    loop {
        match c.next() {
            Ok(Some(Conditioned::Segment { t_start_s })) => {
                s.segments.push((t_start_s.to_bits(), Vec::new()))
            }
            Ok(Some(Conditioned::Samples {
                pv_psig,
                ph_psig,
                f_lc_n,
            })) => {
                let seg = &mut s.segments.last_mut().expect("a segment first").1;
                seg.extend(pv_psig.iter().map(|x| x.to_bits()));
                s.ph += ph_psig.len();
                s.lc += f_lc_n.map_or(0, |v| v.len());
            }
            Ok(None) => return s,
            Err(e) => {
                s.end = Some(e.to_string());
                return s;
            }
        }
    }
}

#[test]
fn the_vent_alone_is_conditioned_as_in_the_full_read() {
    let d = tempfile::tempdir().unwrap();
    // Dropouts in both pressures (bridged or not), implausible values, a short gap (filled)
    // and a 12 s gap (a new segment).
    let hostile = common::edited_rock1k(d.path(), "hostile.csv", 1, |i, c| {
        match i {
            2000 | 2001 | 7000..=7004 => c[1].clear(),
            3000 | 9000..=9002 => c[2].clear(),
            4000 => c[1] = "1e9".into(),
            5000 => c[2] = "-1e12".into(),
            6000 => c[3].clear(),
            _ => {}
        }
        !(8000..8003).contains(&i) && !(20_000..32_000).contains(&i)
    });
    let ch = Channels::default();
    let mut segments = Vec::new();
    for path in [
        common::testdata().join("rock1k.csv"),
        common::testdata().join("rock1k.mcap"),
        common::testdata().join("lc50k.mcap"),
        hostile.clone(),
    ] {
        let full = Conditioner::open(&path, &ch).unwrap();
        let vent = Conditioner::open_vent(&path, &ch).unwrap();
        assert_eq!(vent.has_load_cell(), full.has_load_cell());
        let (full, vent) = (stream(full), stream(vent));
        assert!(full.ph > 40_000, "{}", path.display());
        assert_eq!((vent.ph, vent.lc), (0, 0), "{}", path.display());
        assert_eq!(vent.segments, full.segments, "{}", path.display());
        assert_eq!((vent.end, full.end), (None, None));
        segments.push(full.segments.len());
    }
    assert_eq!(segments, [1, 1, 1, 2]);
}

#[test]
fn an_error_only_the_full_read_meets_leaves_the_analysis_of_its_prefix() {
    let d = tempfile::tempdir().unwrap();
    // A bad hammer cell a third of the way in, and the log cut just before it. After the bad
    // cell, 10 ms of vent pressure at 3000 psig that the vent read meets (longer than a glitch
    // the conditioning removes): with its magnitude in the scales no strike would be found.
    let bad_row = 18_000;
    let bad = common::edited_rock1k(d.path(), "bad_hammer.csv", 1, |i, c| {
        if i == bad_row {
            c[2] = "x".into();
        }
        if (30_000..30_010).contains(&i) {
            c[1] = "3000".into();
        }
        true
    });
    let cut = common::edited_rock1k(d.path(), "cut.csv", 1, |i, _| i < bad_row);
    // The header is line 1, row 0 line 2.
    let line = 2 + bad_row;
    let vent = Conditioner::open_vent(&bad, &Channels::default()).unwrap();
    assert_eq!(stream(vent).end, None, "the vent read goes to the end");
    let hammer = Hammer::paper(1.75).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let cfg = AnalysisConfig {
        norm: Norm::Global,
        ..AnalysisConfig::default()
    };
    for exec in [Exec::Serial, Exec::Pool(&pool)] {
        let run = |p: &Path| {
            analyze_file_with_first_pass(p, &Channels::default(), &cfg, &hammer, exec, &()).unwrap()
        };
        let (b, c) = (run(&bad), run(&cut));
        // The vent-only first pass went to the end, so the file was read again with a full one.
        assert_eq!((b.reads, c.reads), (4, 2));
        let once = analyze_file(&bad, &Channels::default(), &cfg, &hammer, exec, &()).unwrap();
        assert_eq!(once.reads, 1);
        assert_eq!(once.strikes, b.strikes);
        assert_eq!(
            once.error.map(|e| e.to_string()),
            b.error.as_ref().map(|e| e.to_string())
        );
        assert_eq!(
            b.error.map(|e| e.to_string()),
            Some(format!(
                "{}:{line}: column `p_hammer_psig`: `x` is not a number",
                bad.display()
            ))
        );
        assert!(c.error.is_none());
        assert_eq!(b.samples, bad_row as u64);
        assert_eq!(c.samples, bad_row as u64);
        assert_eq!(c.strikes.records.len(), 33);
        assert_eq!(b.strikes.records.len(), 33);
        assert_eq!(b.strikes, c.strikes);
    }
}
