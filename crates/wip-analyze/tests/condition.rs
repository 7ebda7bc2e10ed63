//! The conditioning stage on files made to show each step: units, implausible values, gap fill,
//! segments, bridging, saturation and the rate-change error, with their counts.

use std::path::Path;

use wip_analyze::condition::{Conditioned, Conditioner};
use wip_analyze::FileError;
use wip_telemetry::{ChannelMap, Channels};

/// A 1 kHz CSV log: `rows` of (t_s, vent, hammer) as text.
fn write(dir: &Path, name: &str, header: &str, rows: &[(f64, &str, &str)]) -> std::path::PathBuf {
    let mut text = format!("{header}\n");
    for (t, v, h) in rows {
        text += &format!("{t:?},{v},{h}\n");
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn drain(c: &mut Conditioner) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut starts, mut pv, mut ph) = (Vec::new(), Vec::new(), Vec::new());
    while let Some(item) = c.next().unwrap() {
        match item {
            Conditioned::Segment { t_start_s } => starts.push(t_start_s),
            Conditioned::Samples {
                pv_psig, ph_psig, ..
            } => {
                pv.extend(pv_psig);
                ph.extend(ph_psig);
            }
        }
    }
    (starts, pv, ph)
}

#[test]
fn each_step_in_order_with_its_count() {
    let d = tempfile::tempdir().unwrap();
    let mut rows: Vec<(f64, String, String)> = (0..100)
        .map(|i| (i as f64 * 1e-3, format!("{}", 10 + i), "1".to_string()))
        .collect();
    rows[10].1 = "1e308".into(); // implausible -> dropout, then bridged (one sample)
    rows[20].1 = String::new(); // two dropouts in a row: bridged
    rows[21].1 = String::new();
    rows[30].1 = String::new(); // three in a row: stay dropouts
    rows[31].1 = String::new();
    rows[32].1 = String::new();
    // A 5 ms gap (4 samples missing) after sample 59, a 20 s gap (a new segment) after 79.
    for (i, r) in rows.iter_mut().enumerate() {
        if i >= 60 {
            r.0 += 0.004;
        }
        if i >= 80 {
            r.0 += 20.0;
        }
    }
    let text: Vec<(f64, &str, &str)> = rows
        .iter()
        .map(|(t, v, h)| (*t, v.as_str(), h.as_str()))
        .collect();
    // Hammer pressure in kPa, mapped explicitly: converted to psig.
    let p = write(d.path(), "log.csv", "t_s,p_vent_psig,ph", &text);
    let ch = Channels {
        hammer: Some(ChannelMap {
            name: Some("ph".into()),
            unit: Some("kPa".into()),
        }),
        ..Default::default()
    };
    let mut c = Conditioner::open(&p, &ch).unwrap();
    assert_eq!(c.rate_hz(), 1000.0);
    assert!(!c.has_load_cell());
    let mut c2 = Conditioner::open(&p, &ch).unwrap();
    let (starts, pv, ph) = drain(&mut c);
    assert_eq!(starts.len(), 2, "{starts:?}");
    assert!((starts[1] - 20.084).abs() < 1e-9, "{starts:?}");
    assert_eq!(pv.len(), 100 + 4, "the 4 missing samples are filled");
    assert_eq!(pv[10], 20.0, "bridged between 19 and 21");
    assert_eq!((pv[20], pv[21]), (29.0 + 1.0, 31.0), "two bridged linearly");
    assert!(pv[30..33].iter().all(|x| x.is_nan()), "three stay dropouts");
    assert!(pv[60..64].iter().all(|x| x.is_nan()), "gap fill");
    assert!(
        (ph[0] - 1e3 / wip_telemetry::units::PA_PER_PSI).abs() < 1e-15,
        "kPa to psig"
    );
    while c2.next().unwrap().is_some() {}
    let r = c2.report();
    assert_eq!((r.implausible, r.bridged, r.gap_fill), (1, 3, 4));
    assert!(!r.saturated());
    let w = r.warnings(&p);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w[0].ends_with("log.csv: 3 isolated dropouts (runs of at most 2 samples) bridged by linear interpolation"), "{w:?}");
    assert!(
        w[1].ends_with("log.csv: 1 values beyond ±1e7 (psig or N) read as dropouts"),
        "{w:?}"
    );
}

#[test]
fn saturation_rate_change_and_bad_channels() {
    let d = tempfile::tempdir().unwrap();
    // Flat tops at the maximum in 3 places: saturated.
    let rows: Vec<(f64, &str, &str)> = (0..60)
        .map(|i| (i as f64 * 1e-3, "5", if i % 20 < 4 { "30" } else { "2" }))
        .collect();
    let p = write(d.path(), "sat.csv", "t_s,p_vent_psig,p_hammer_psig", &rows);
    let mut c = Conditioner::open(&p, &Channels::default()).unwrap();
    while c.next().unwrap().is_some() {}
    let r = c.report();
    assert!(
        r.saturated() && r.ph_max_psig == 30.0 && r.ph_flat_tops == 3,
        "{r:?}"
    );
    // Every other row missing, again and again: a rate change.
    let rows: Vec<(f64, &str, &str)> = (0..40)
        .map(|i| {
            (
                (if i < 20 { i } else { 20 + 3 * (i - 20) }) as f64 * 1e-3,
                "1",
                "1",
            )
        })
        .collect();
    let p = write(d.path(), "rate.csv", "t_s,p_vent_psig,p_hammer_psig", &rows);
    let mut c = Conditioner::open(&p, &Channels::default()).unwrap();
    let e = first_error(&mut c);
    assert!(matches!(e, FileError::RateChange { .. }), "{e}");
    // A missing channel and a force where a pressure belongs.
    let p = write(
        d.path(),
        "ch.csv",
        "t_s,p_vent_psig,f_n",
        &[(0.0, "1", "1"), (0.001, "1", "1")],
    );
    let e = Conditioner::open(&p, &Channels::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.ends_with("ch.csv: missing hammer-pressure channel: no column `p_hammer_psig` or topic `/wip/hammer_pressure` (the file has p_vent_psig, f_n) (a channel's name goes in `--hammer NAME`, or `hammer = \"NAME\"` under a manifest run's [run.channels])"), "{e}");
    let ch = Channels {
        hammer: Some(ChannelMap {
            name: Some("f_n".into()),
            unit: None,
        }),
        ..Default::default()
    };
    let e = Conditioner::open(&p, &ch).err().unwrap().to_string();
    assert!(
        e.ends_with("ch.csv: hammer-pressure channel `f_n` has unit `N`, not a pressure"),
        "{e}"
    );
}

/// The conditioned samples, segments and counts do not depend on where the reader cuts its
/// blocks: dropout runs of 1 to 4 samples in both channels at every offset, a short gap and a
/// new segment, read in blocks of 1 to 9 samples, of 50 (the 1 kHz profile's) and of 4096.
#[test]
fn conditioning_is_the_same_for_any_block_length() {
    let d = tempfile::tempdir().unwrap();
    let mut rng = wip_model::rng::Rng::new(17);
    let mut rows: Vec<(f64, String, String)> = (0..3000)
        .map(|i| {
            let t = i as f64 * 1e-3
                + if i >= 1500 { 0.004 } else { 0.0 }
                + if i >= 2500 { 30.0 } else { 0.0 };
            (
                t,
                format!("{}", 50 + i % 37),
                format!("{}", (i % 11) as f64 * 0.5),
            )
        })
        .collect();
    let mut i = 0;
    while i < rows.len() {
        let run = 1 + (rng.uniform() * 4.0) as usize;
        let channel = (rng.uniform() * 3.0) as usize;
        for r in rows.iter_mut().skip(i).take(run) {
            if channel != 1 {
                r.1.clear();
            }
            if channel != 0 {
                r.2.clear();
            }
        }
        i += run + 1 + (rng.uniform() * 12.0) as usize;
    }
    let text: Vec<(f64, &str, &str)> = rows
        .iter()
        .map(|(t, v, h)| (*t, v.as_str(), h.as_str()))
        .collect();
    let p = write(
        d.path(),
        "drops.csv",
        "t_s,p_vent_psig,p_hammer_psig",
        &text,
    );
    let read = |len: Option<usize>| {
        let mut c = Conditioner::open(&p, &Channels::default()).unwrap();
        if let Some(len) = len {
            c.set_block_len(len);
        }
        let (starts, pv, ph) = drain(&mut c);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (starts, bits(&pv), bits(&ph), c.report())
    };
    let reference = read(None);
    assert!(reference.3.bridged > 300, "{:?}", reference.3);
    assert_eq!(reference.0.len(), 2, "two segments");
    for len in (1..10).chain([50, 4096]) {
        assert!(read(Some(len)) == reference, "{len}-sample blocks");
    }
}

/// At 20 Hz (where the profile's 50 ms blocks are one sample), eight gaps far apart are gaps,
/// not a rate change, for any block length; a gap after every other sample still is one.
#[test]
fn the_rate_change_rule_counts_stretches_not_blocks() {
    let d = tempfile::tempdir().unwrap();
    let header = "t_s,p_vent_psig,p_hammer_psig";
    // Nine 0.5 s gaps (10 samples each), 200 samples apart.
    let rows: Vec<(f64, &str, &str)> = (0..2000)
        .map(|i| (i as f64 * 0.05 + (i / 200) as f64 * 0.5, "50", "1"))
        .collect();
    let p = write(d.path(), "slow.csv", header, &rows);
    for len in [None, Some(1), Some(3), Some(4096)] {
        let mut c = Conditioner::open(&p, &Channels::default()).unwrap();
        assert_eq!(c.rate_hz(), 20.0);
        if let Some(len) = len {
            c.set_block_len(len);
        }
        let (starts, pv, _) = drain(&mut c);
        assert_eq!(starts.len(), 1, "{len:?}: one segment");
        assert_eq!(pv.len(), 2000 + 9 * 10, "{len:?}: the gaps filled");
    }
    // From sample 100 on, every other sample missing.
    let rows: Vec<(f64, &str, &str)> = (0..400)
        .map(|i| {
            (
                i as f64 * 0.05 * if i >= 100 { 2.0 } else { 1.0 },
                "50",
                "1",
            )
        })
        .collect();
    let p = write(d.path(), "halved.csv", header, &rows);
    for len in [None, Some(3), Some(4096)] {
        let mut c = Conditioner::open(&p, &Channels::default()).unwrap();
        if let Some(len) = len {
            c.set_block_len(len);
        }
        let e = first_error(&mut c);
        assert!(matches!(e, FileError::RateChange { .. }), "{len:?}: {e}");
    }
}

/// The error that ends the conditioned stream (a panic if it ends without one).
fn first_error(c: &mut Conditioner) -> FileError {
    loop {
        match c.next() {
            Ok(Some(_)) => {}
            Ok(None) => panic!("the stream ended without an error"),
            Err(e) => return e,
        }
    }
}
