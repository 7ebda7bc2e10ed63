//! Channel selection ([`BlockSource::select`]): a reader delivers the kept channels only, with
//! the blocks (times, lengths, values) of the whole read.

use std::path::{Path, PathBuf};

use wip_telemetry::mcap::Encoding;
use wip_telemetry::{open, proto, select, Block, BlockSource, Role, Sink, TimeRange};

fn testdata(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(name)
}

/// Every block of a source, and the message of the error that ended it, if any.
fn read(mut src: Box<dyn BlockSource>) -> (Vec<Block>, Option<String>) {
    let mut out = Vec::new();
    loop {
        match src.next_block() {
            Ok(Some(b)) => out.push(b),
            Ok(None) => return (out, None),
            Err(e) => return (out, Some(e.to_string())),
        }
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The selected read of `path` keeping the channels of `roles` against its full read.
fn check(path: &Path, roles: &[Role]) {
    let (full, full_end) = read(open(path, TimeRange::ALL).unwrap());
    let src = open(path, TimeRange::ALL).unwrap();
    let n = src.header().channels.len();
    let kept: Vec<usize> = roles
        .iter()
        .map(|&r| src.header().role_index(r, None).unwrap())
        .collect();
    let keep: Vec<bool> = (0..n).map(|c| kept.contains(&c)).collect();
    let mut kept_in_order = kept.clone();
    kept_in_order.sort_unstable();
    let src = select(src, &keep);
    assert_eq!(
        src.header().channels.len(),
        n,
        "the header keeps every channel"
    );
    let (sel, sel_end) = read(src);
    assert_eq!(sel_end, full_end);
    assert_eq!(sel.len(), full.len(), "{}", path.display());
    assert!(full.iter().map(Block::len).sum::<usize>() > 1000);
    for (s, f) in sel.iter().zip(&full) {
        assert_eq!((s.t0_ns, s.len()), (f.t0_ns, f.len()));
        assert_eq!(s.values.len(), kept.len());
        for (v, &c) in s.values.iter().zip(&kept_in_order) {
            assert_eq!(
                bits(v),
                bits(&f.values[c]),
                "{} channel {c}",
                path.display()
            );
        }
    }
}

#[test]
fn csv_and_mcap_selections_are_the_full_reads_kept_channels() {
    let d = tempfile::tempdir().unwrap();
    // The 50 kHz log with a load cell, also as JSON messages.
    let json = d.path().join("lc50k_json.mcap");
    let (blocks, _) = read(open(&testdata("lc50k.mcap"), TimeRange::ALL).unwrap());
    let header = open(&testdata("lc50k.mcap"), TimeRange::ALL)
        .unwrap()
        .header()
        .clone();
    let mut sink = Sink::create_with(&json, &header, Encoding::Json).unwrap();
    for b in &blocks {
        sink.write_block(b).unwrap();
    }
    sink.finish().unwrap();
    for path in [
        testdata("rock1k.csv"),
        testdata("rock1k.mcap"),
        testdata("lc50k.csv"),
        testdata("lc50k.mcap"),
        json,
    ] {
        check(&path, &[Role::Vent]);
        check(&path, &[Role::Hammer, Role::Vent]);
    }
    check(&testdata("lc50k.mcap"), &[Role::Load]);
}

#[test]
fn a_bad_cell_in_a_column_not_kept_is_not_met() {
    assert_eq!(wip_telemetry::csv::PERIOD_ROWS, 1000);
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("bad_hammer.csv");
    let mut text = String::from("t_s,p_vent_psig,p_hammer_psig\n");
    // Past the rows read at the open (to find the period), which are parsed whole.
    for i in 0..1200 {
        let ph = if i == 1100 {
            "x".to_string()
        } else {
            format!("{i}.5")
        };
        text += &format!("{:?},{}.25,{ph}\n", i as f64 * 1e-3, 90 + i);
    }
    std::fs::write(&p, text).unwrap();
    let (full, err) = read(open(&p, TimeRange::ALL).unwrap());
    assert_eq!(full.iter().map(Block::len).sum::<usize>(), 1100);
    assert_eq!(
        err.as_deref(),
        Some(
            format!(
                "{}:1102: column `p_hammer_psig`: `x` is not a number",
                p.display()
            )
            .as_str()
        )
    );
    let (sel, err) = read(select(open(&p, TimeRange::ALL).unwrap(), &[true, false]));
    assert_eq!(err, None);
    let vent: Vec<f64> = sel.iter().flat_map(|b| b.values[0].clone()).collect();
    let want: Vec<f64> = (0..1200).map(|i| (90 + i) as f64 + 0.25).collect();
    assert_eq!(vent, want);
}

#[test]
fn counting_a_protobuf_message_checks_it_as_decoding_does() {
    let mut m = Vec::new();
    proto::encode(
        &mut m,
        3_000_000_123,
        20_000,
        &[1.0, f64::NAN, 3.5, 4.0, 5.0],
    );
    let full = proto::decode(&m, 100).unwrap();
    let (counted, n) = proto::decode_count(&m, 100).unwrap();
    assert_eq!(n, 5);
    assert_eq!(full.values.len(), 5);
    assert!(counted.values.is_empty());
    assert_eq!(
        (counted.seconds, counted.nanos, counted.sample_period_ns),
        (3, 123, 20_000)
    );
    assert_eq!(
        (full.seconds, full.nanos, full.sample_period_ns),
        (3, 123, 20_000)
    );
    for bad in [&m[..m.len() - 3], &m[..]] {
        let limit = if bad.len() == m.len() { 4 } else { 100 };
        let a = proto::decode(bad, limit).map(|_| ()).unwrap_err();
        let b = proto::decode_count(bad, limit).map(|_| ()).unwrap_err();
        assert_eq!(a, b);
    }
    assert_eq!(
        proto::decode_count(&m, 4).map(|_| ()).unwrap_err(),
        "more than 4 values in one message (5)"
    );
}
