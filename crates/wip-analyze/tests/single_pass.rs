//! `analyze_file` reads a file once under the global normalisation (each piece normalised by
//! the largest magnitudes seen so far, checked at the end), and its result is exactly the one
//! with a first pass (`analyze_file_with_first_pass`): on the committed logs, on a hostile one,
//! serially and on pools; and where the single pass cannot settle (a late vent spike larger
//! than everything before it), the file is read again with the first pass, to the same result.

mod common;

use wip_analyze::analyze_file;
use wip_analyze::condition::Conditioner;
use wip_analyze::config::{AnalysisConfig, Norm};
use wip_analyze::driver::{Driver, Exec, Pass};
use wip_analyze::file::analyze_file_with_first_pass;
use wip_analyze::run::FilePartial;
use wip_analyze::shoot::Hammer;
use wip_telemetry::{Channels, ReadReport};

fn hammer() -> Hammer {
    Hammer::paper(1.75).unwrap()
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

/// Everything of a file's result but how often it was read (and in how many blocks: a pool
/// reads longer ones).
fn same(a: &FilePartial, b: &FilePartial, what: &str) {
    assert_eq!(a.strikes, b.strikes, "{what}");
    assert_eq!(a.samples, b.samples, "{what}");
    assert_eq!(a.span_s.to_bits(), b.span_s.to_bits(), "{what}");
    let read = |p: &FilePartial| ReadReport {
        blocks: 0,
        ..p.read.clone()
    };
    assert_eq!(read(a), read(b), "{what}");
    assert_eq!(a.conditioning, b.conditioning, "{what}");
    assert_eq!(
        a.error.as_ref().map(ToString::to_string),
        b.error.as_ref().map(ToString::to_string),
        "{what}"
    );
}

#[test]
fn one_read_gives_the_result_of_two() {
    let d = tempfile::tempdir().unwrap();
    // Dropouts, implausible values, a filled gap, a 12 s gap (a new segment) and, a third of
    // the way in, a bad hammer cell that ends the read.
    let hostile = common::edited_rock1k(d.path(), "hostile.csv", 1, |i, c| {
        match i {
            2000 | 2001 | 7000..=7004 => c[1].clear(),
            3000 | 9000..=9002 => c[2].clear(),
            4000 => c[1] = "1e9".into(),
            6000 => c[3].clear(),
            40_000 => c[2] = "x".into(),
            _ => {}
        }
        !(8000..8003).contains(&i) && !(20_000..32_000).contains(&i)
    });
    let ch = Channels::default();
    let cfg = AnalysisConfig::default();
    assert_eq!(cfg.norm, Norm::Global);
    let (p1, p2, p3) = (pool(1), pool(2), pool(3));
    let mut reads = Vec::new();
    for path in [
        common::testdata().join("rock1k.csv"),
        common::testdata().join("rock1k.mcap"),
        common::testdata().join("lc50k.mcap"),
        hostile,
    ] {
        let reference =
            analyze_file_with_first_pass(&path, &ch, &cfg, &hammer(), Exec::Serial, &()).unwrap();
        // Two reads, or four for the hostile file, whose vent-only first pass reads past the
        // bad hammer cell.
        assert!(reference.reads == 2 || reference.reads == 4);
        assert!(reference.strikes.records.len() >= 6, "{}", path.display());
        for (exec, name) in [
            (Exec::Serial, "serial"),
            (Exec::Pool(&p1), "pool of 1"),
            (Exec::Pool(&p2), "pool of 2"),
            (Exec::Pool(&p3), "pool of 3"),
        ] {
            let what = format!("{}, {name}", path.display());
            let once = analyze_file(&path, &ch, &cfg, &hammer(), exec, &()).unwrap();
            eprintln!("{what}: read {} time(s)", once.reads);
            reads.push(once.reads);
            same(&once, &reference, &what);
        }
    }
    // Every one settles in one read.
    assert_eq!(reads, [1; 16]);
}

#[test]
fn a_late_larger_vent_drop_removes_earlier_detections_at_the_end() {
    let d = tempfile::tempdir().unwrap();
    // Six copies of rock1k (330 s, three pool pieces at 1 kHz) and near the end 10 ms of vent
    // pressure at 3000 psig (longer than a glitch the conditioning removes): its derivatives are
    // far larger than the strikes', so under the whole log's magnitudes the earlier pieces lose
    // their vent peaks, and their strikes, which the pieces normalised by the magnitudes seen so
    // far had found.
    let spiked = common::edited_rock1k(d.path(), "spiked.csv", 6, |i, c| {
        if (300_000..300_010).contains(&i) {
            c[1] = "3000".into();
        }
        true
    });
    let ch = Channels::default();
    let cfg = AnalysisConfig::default();
    let reference =
        analyze_file_with_first_pass(&spiked, &ch, &cfg, &hammer(), Exec::Serial, &()).unwrap();
    let plain = analyze_file(
        &common::edited_rock1k(d.path(), "plain.csv", 6, |_, _| true),
        &ch,
        &cfg,
        &hammer(),
        Exec::Serial,
        &(),
    )
    .unwrap();
    assert!(
        reference.strikes.records.len() * 2 < plain.strikes.records.len(),
        "the spike removes detections: {} against {}",
        reference.strikes.records.len(),
        plain.strikes.records.len()
    );
    let p2 = pool(2);
    for exec in [Exec::Serial, Exec::Pool(&p2)] {
        let once = analyze_file(&spiked, &ch, &cfg, &hammer(), exec, &()).unwrap();
        assert_eq!(once.reads, 1);
        same(&once, &reference, "spiked");
    }
    // The bare driver, fed by hand: nothing is accepted before the end.
    let mut c = Conditioner::open(&spiked, &ch).unwrap();
    let lc = c.has_load_cell();
    let mut drv = Driver::new(c.dt_s(), &cfg, &hammer(), lc, Exec::Serial, None).unwrap();
    while let Some(item) = c.next().unwrap() {
        drv.push(item).unwrap();
    }
    assert!(drv.records().is_empty(), "accepted only at the end");
    assert_eq!(drv.finish().unwrap(), Pass::Settled(reference.strikes));
}

/// The trailing normalisation on a pool keeps its first pass; serially it reads once.
#[test]
fn the_trailing_window_on_a_pool_reads_twice() {
    let cfg = AnalysisConfig {
        norm: Norm::Trailing { window_s: 30.0 },
        ..AnalysisConfig::default()
    };
    let path = common::testdata().join("rock1k.csv");
    let ch = Channels::default();
    let p2 = pool(2);
    let serial = analyze_file(&path, &ch, &cfg, &hammer(), Exec::Serial, &()).unwrap();
    let pooled = analyze_file(&path, &ch, &cfg, &hammer(), Exec::Pool(&p2), &()).unwrap();
    assert_eq!((serial.reads, pooled.reads), (1, 2));
    same(&serial, &pooled, "trailing");
}

/// A pool of one analyses on the caller's thread, first pass included: with the pool's only
/// worker held busy until the analysis returns, the file is still analysed (on a pool it would
/// wait for that worker), to the serial result; under the global normalisation (one read) and
/// the trailing window (a first pass on a pool).
#[test]
fn a_pool_of_one_analyses_on_the_callers_thread() {
    let trailing = AnalysisConfig {
        norm: Norm::Trailing { window_s: 30.0 },
        ..AnalysisConfig::default()
    };
    for (file, cfg, reads) in [
        ("lc50k.mcap", AnalysisConfig::default(), 1),
        ("rock1k.csv", trailing, 2),
    ] {
        let path = common::testdata().join(file);
        let ch = Channels::default();
        let reference = analyze_file(&path, &ch, &cfg, &hammer(), Exec::Serial, &()).unwrap();
        let p1 = pool(1);
        let (release, held) = std::sync::mpsc::channel::<()>();
        let (busy, started) = std::sync::mpsc::channel();
        p1.spawn(move || {
            busy.send(()).unwrap();
            let _ = held.recv();
        });
        started.recv().unwrap();
        let (done, result) = std::sync::mpsc::channel();
        std::thread::scope(|s| {
            s.spawn(|| {
                let r = analyze_file(&path, &ch, &cfg, &hammer(), Exec::Pool(&p1), &());
                let _ = done.send(r);
            });
            // Generous: the analysis takes well under a second; a wait for the held worker
            // would never end.
            let r = result.recv_timeout(std::time::Duration::from_secs(120));
            release.send(()).unwrap();
            let once = r
                .expect("the analysis waited for the pool's worker")
                .unwrap();
            assert_eq!(once.reads, reads, "{file}");
            same(&once, &reference, file);
        });
    }
}
