//! Hostile input to the telemetry readers: columns and channels that are not what they seem,
//! timestamps off the sample grid, MCAP files whose channels, messages or indexes would make
//! a reader lose samples or memory, and pipes. Each test asserts the exact message or the
//! recovered figures.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::{analyze_in, analyze_lines, n, rock_lines, Outcome};

/// The rock log's data rows as (t_s, vent, hammer, load) text fields.
fn rock_rows() -> Vec<Vec<String>> {
    rock_lines()[1..]
        .iter()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

fn wip(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn n_total(o: &Outcome) -> i64 {
    n(o, "n_total")
}

/// A strike row from its `t0_s` on, without `e_lint_j` (which depends on the run's mean) and
/// the file name.
fn strike_cols(r: &[String]) -> Vec<String> {
    r.iter()
        .enumerate()
        .filter(|(k, _)| *k >= 4 && *k != 16)
        .map(|(_, c)| c.clone())
        .collect()
}

fn reference() -> Outcome {
    analyze_lines("rock.csv", &rock_lines(), &[])
}

/// The strikes of `o` are the reference's, field for field.
fn same_strikes_as_reference(o: &Outcome) {
    let r = reference();
    assert_eq!(n_total(&r), 100);
    assert_eq!(o.strikes.len(), r.strikes.len(), "{}", o.stderr);
    for (a, b) in o.strikes.iter().zip(&r.strikes) {
        assert_eq!(strike_cols(a), strike_cols(b));
    }
}

fn inspect(path: &Path) -> String {
    let (code, out, err) = wip(path.parent().unwrap(), &["inspect", path.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    out
}

// --- CSV: text columns --------------------------------------------------------------------

#[test]
fn text_columns_beside_the_data_are_not_read() {
    let mut l = rock_lines();
    l[0] = format!("timestamp,{},notes", l[0]);
    for row in &mut l[1..] {
        *row = format!("2026-12-15T10:00:00Z,{row},ok");
    }
    let o = analyze_lines("text.csv", &l, &[]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    same_strikes_as_reference(&o);
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("text.csv");
    std::fs::write(&p, l.join("\n") + "\n").unwrap();
    let out = inspect(&p);
    assert!(
        out.contains("  column 1 `timestamp` holds text, not numbers: not read\n  column 6 `notes` holds text, not numbers: not read\n"),
        "{out}"
    );
    assert!(!out.contains("channel timestamp"), "{out}");
}

#[test]
fn a_note_far_into_a_column_without_a_unit_is_a_dropout() {
    let mut l = rock_lines();
    l[0] = format!("{},notes", l[0]);
    for (i, row) in l.iter_mut().enumerate().skip(1) {
        let note = if i == 3000 { "bit change" } else { "" };
        *row = format!("{row},{note}");
    }
    let o = analyze_lines("notes.csv", &l, &[]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    same_strikes_as_reference(&o);
    // In a channel with a unit, text is still an error naming the line.
    let mut bad = rock_lines();
    let cells: Vec<String> = bad[3000].split(',').map(String::from).collect();
    bad[3000] = format!("{},abc,{},{}", cells[0], cells[2], cells[3]);
    let e = analyze_lines("b.csv", &bad, &[]);
    assert_eq!(e.code, Some(1));
    assert!(
        e.stderr.contains("b.csv:3001: column `p_vent_psig`: `abc` is not a number (the 2999 samples before it are analysed)"),
        "{}",
        e.stderr
    );
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("notes.csv");
    std::fs::write(&p, l.join("\n") + "\n").unwrap();
    let out = inspect(&p);
    assert!(
        out.contains(
            "  column `notes` (no unit) has cells that are not numbers, read as dropouts\n"
        ),
        "{out}"
    );
}

// --- CSV and MCAP: duplicated channels ---------------------------------------------------

#[test]
fn a_duplicated_column_is_refused_unless_mapped_by_its_place() {
    // The second `p_vent_psig` (column 2) is all zeros; the real one is column 4.
    let mut l = vec!["t_s,p_vent_psig,p_hammer_psig,p_vent_psig,f_load_n".to_string()];
    for r in rock_rows() {
        l.push(format!("{},0,{},{},{}", r[0], r[2], r[1], r[3]));
    }
    let o = analyze_lines("dup.csv", &l, &[]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("wip: error: dup.csv: vent-pressure channel: column `p_vent_psig` or topic `/wip/vent_pressure` is in several places (column 2, column 4): name one of them in the channel mapping (`p_vent_psig (column 2)`, `p_vent_psig (column 4)`) (file skipped)"), "{}", o.stderr);
    assert_eq!(
        n_total(&o),
        -1,
        "nothing written when no file could be analysed"
    );
    let m = analyze_lines("dup.csv", &l, &["--vent", "p_vent_psig (column 4)"]);
    assert_eq!(m.code, Some(0), "{}", m.stderr);
    same_strikes_as_reference(&m);
    // A duplicated column the analysis does not use is read under both places.
    let mut u = vec!["t_s,p_vent_psig,p_hammer_psig,f_load_n,aux,aux".to_string()];
    for r in rock_rows() {
        u.push(format!("{},{},{},{},1,2", r[0], r[1], r[2], r[3]));
    }
    let o = analyze_lines("aux.csv", &u, &[]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    same_strikes_as_reference(&o);
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("aux.csv");
    std::fs::write(&p, u.join("\n") + "\n").unwrap();
    let out = inspect(&p);
    assert!(
        out.contains("  2 columns are named `aux`: read as `aux (column 5)`, `aux (column 6)`\n"),
        "{out}"
    );
    // Two time columns are two clocks.
    let mut t = vec!["t_s,p_vent_psig,p_hammer_psig,t_s".to_string()];
    t.push("0.0,1,2,0.0".into());
    t.push("0.001,1,2,0.001".into());
    let o = analyze_lines("tt.csv", &t, &[]);
    assert!(
        o.stderr
            .contains("tt.csv:1: columns 1 and 4 are both the time column `t_s`: keep one"),
        "{}",
        o.stderr
    );
}

/// One channel of [`write_mcap`]: topic, column, unit, block length, first sample, values.
type ChannelSpec<'a> = (&'a str, &'a str, &'a str, usize, usize, Vec<f64>);

/// A `wip.telemetry` MCAP writer with the JSON schema registered: the writer and the schema id
/// (`chunk_size` `None`: the crate's default).
fn json_mcap_writer(
    path: &Path,
    zstd: bool,
    chunk_size: Option<u64>,
) -> (mcap::Writer<std::io::BufWriter<std::fs::File>>, u16) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut opts = mcap::WriteOptions::new()
        .profile("wip.telemetry")
        .compression(zstd.then_some(mcap::Compression::Zstd));
    if chunk_size.is_some() {
        opts = opts.chunk_size(chunk_size);
    }
    let mut w = opts.create(f).unwrap();
    let s = w
        .add_schema(
            "wip.SampleBlock",
            "jsonschema",
            wip_telemetry::mcap::SCHEMA_JSON.as_bytes(),
        )
        .unwrap();
    (w, s)
}

/// A `wip.telemetry` MCAP file of `chans` at 1 kHz, messages in time order.
fn write_mcap(path: &Path, chans: &[ChannelSpec]) {
    let (mut w, s) = json_mcap_writer(path, true, Some(1 << 18));
    let mut msgs = Vec::new();
    for (topic, column, unit, block, first, values) in chans {
        let meta = BTreeMap::from([
            ("unit".to_string(), unit.to_string()),
            ("column".to_string(), column.to_string()),
        ]);
        let id = w.add_channel(s, topic, "json", &meta).unwrap();
        for (seq, start) in (*first..values.len()).step_by(*block).enumerate() {
            let v = &values[start..(start + block).min(values.len())];
            let t_ns = start as u64 * 1_000_000;
            let text: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            let data = format!(
                r#"{{"timestamp":{{"sec":{},"nsec":{}}},"sample_period_ns":1000000,"values":[{}]}}"#,
                t_ns / 1_000_000_000,
                t_ns % 1_000_000_000,
                text.join(",")
            );
            msgs.push((t_ns, id, seq as u32, data));
        }
    }
    msgs.sort_by_key(|m| (m.0, m.1));
    for (t, id, seq, data) in msgs {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq,
                log_time: t,
                publish_time: t,
            },
            data.as_bytes(),
        )
        .unwrap();
    }
    w.finish().unwrap();
}

fn rock_column(k: usize) -> Vec<f64> {
    rock_rows().iter().map(|r| r[k].parse().unwrap()).collect()
}

#[test]
fn a_duplicated_mcap_topic_is_refused_unless_mapped_by_column() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("dup.mcap");
    let n = rock_column(1).len();
    write_mcap(
        &p,
        &[
            (
                "/wip/vent_pressure",
                "p_vent_zero_psig",
                "psig",
                50,
                0,
                vec![0.0; n],
            ),
            (
                "/wip/hammer_pressure",
                "p_hammer_psig",
                "psig",
                50,
                0,
                rock_column(2),
            ),
            (
                "/wip/vent_pressure",
                "p_vent_psig",
                "psig",
                50,
                0,
                rock_column(1),
            ),
            ("/wip/load_force", "f_load_n", "N", 50, 0, rock_column(3)),
        ],
    );
    let o = analyze_in(d.path(), &["dup.mcap"]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("wip: error: dup.mcap: vent-pressure channel: column `p_vent_psig` or topic `/wip/vent_pressure` is in several places (channel id 1, channel id 3): name one of them in the channel mapping (`p_vent_zero_psig`, `p_vent_psig`) (file skipped)"), "{}", o.stderr);
    let m = analyze_in(d.path(), &["dup.mcap", "--vent", "p_vent_psig"]);
    assert_eq!(m.code, Some(0), "{}", m.stderr);
    same_strikes_as_reference(&m);
    let out = inspect(&p);
    assert!(out.contains("  2 channels have the topic `/wip/vent_pressure`: read as `/wip/vent_pressure (channel id 1)`, `/wip/vent_pressure (channel id 3)`\n"), "{out}");
}

// --- CSV: the sample clock ----------------------------------------------------------------

/// The rock log with its times replaced by `t(k)` for row `k`.
fn retimed(t: impl Fn(usize) -> String) -> Vec<String> {
    let mut l = vec![rock_lines()[0].clone()];
    for (k, r) in rock_rows().iter().enumerate() {
        l.push(format!("{},{},{},{}", t(k), r[1], r[2], r[3]));
    }
    l
}

#[test]
fn a_jittered_second_row_or_epoch_times_keep_the_rate() {
    let mut jit = rock_lines();
    jit[2] = jit[2].replacen("0.001,", "0.0011,", 1);
    let o = analyze_lines("jit.csv", &jit, &[]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    same_strikes_as_reference(&o);
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("jit.csv");
    std::fs::write(&p, jit.join("\n") + "\n").unwrap();
    assert!(inspect(&p).starts_with(&format!(
        "{}: 1201325 bytes, 1000 Hz, 55119 samples over 55.118 s",
        p.display()
    )));
    // Times since the epoch: f64 keeps them to about 2.4e-7 s.
    let epoch = retimed(|k| format!("{:?}", 1.7e9 + k as f64 * 0.001));
    let p = d.path().join("epoch.csv");
    std::fs::write(&p, epoch.join("\n") + "\n").unwrap();
    assert!(inspect(&p).contains(" bytes, 1000 Hz, 55119 samples over 55.118 s"));
    let (code, _, err) = wip(d.path(), &["convert", "epoch.csv", "epoch.mcap"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("  rows placed on the sample grid: moved by at most 0.000000192 s (0.019 % of the period; the tolerance is 25 %)"),
        "{err}"
    );
    let o = analyze_in(d.path(), &["epoch.csv"]);
    assert_eq!(n_total(&o), 100);
    assert_eq!(
        o.summary["runs"][0]["e_p_j_mean"],
        reference().summary["runs"][0]["e_p_j_mean"]
    );
}

#[test]
fn drift_beyond_the_tolerance_is_reported_and_not_moved_into_mcap() {
    // A clock 9 ppm slow: snapped to 1000 Hz, the rows drift a quarter period in 27.8 s.
    let l = retimed(|k| format!("{:.9}", k as f64 * 0.001000009));
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("drift.csv"), l.join("\n") + "\n").unwrap();
    let (code, _, err) = wip(d.path(), &["convert", "drift.csv", "drift.mcap"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("wip: error: drift.csv:27780: the row at t = 27.778250002 s is 0.000250002 s off the sample grid (more than 25 % of the 1000000 ns period): an MCAP file has one sample grid, so converting would move it; nothing was written (convert to CSV, which keeps the time, or fix the time column)"), "{err}");
    assert!(!d.path().join("drift.mcap").exists());
    let (code, _, err) = wip(d.path(), &["convert", "--quiet", "drift.csv", "drift2.csv"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(err, "wip: warning: drift.csv: the time column drifts off the sample grid (period 1000000 ns): rows more than 25 % of a period off their place, where the grid restarts: 1 (the first at line 27780, t = 27.778250002 s, 0.000250002 s off)\n");
    let back = std::fs::read_to_string(d.path().join("drift2.csv")).unwrap();
    assert!(back.contains("\n27.778250002,"), "the row keeps its time");
    let o = analyze_in(d.path(), &["drift.csv"]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert_eq!(n_total(&o), 100);
    assert!(o.stderr.contains("wip: warning: drift.csv: the time column drifts off the sample grid (period 1000000 ns)"), "{}", o.stderr);
}

/// A late first timestamp and one early row a few rows on (every interval within ±15 %): the
/// grid restarts once at the early row, with the warning, and the whole log is analysed; it is
/// not a rate change.
#[test]
fn a_late_first_row_and_an_early_one_are_jitter_not_a_rate_change() {
    let l = retimed(|k| match k {
        0 => "0.00015".to_string(),
        3 => "0.00289".to_string(),
        _ => format!("{:.3}", k as f64 * 0.001),
    });
    let o = analyze_lines("jit.csv", &l, &[]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert_eq!(n_total(&o), 100);
    assert!(o.stderr.contains("wip: warning: jit.csv: the time column drifts off the sample grid (period 1000000 ns): rows more than 25 % of a period off their place, where the grid restarts: 1 (the first at line 5, t = 0.00289 s, -0.00026 s off)"), "{}", o.stderr);
}

#[test]
fn a_rate_step_within_the_interval_band_is_an_error_naming_the_line() {
    // 1000 Hz for 20 s, then a row every 1.1 ms: each interval is within ±25 %.
    let l = retimed(|k| {
        let t = if k <= 20000 {
            k as f64 * 0.001
        } else {
            20.0 + (k - 20000) as f64 * 0.0011
        };
        format!("{t:.7}")
    });
    let o = analyze_lines("step.csv", &l, &[]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("wip: error: step.csv:20008: the rows come about every 0.0011 s since line 20005, not every 0.001 s (this row is 0.0003 s off the sample grid): the sample rate changes; split the file at the change (the 20006 samples before it are analysed)"), "{}", o.stderr);
}

// --- MCAP: channels that start late or stop, oversized messages --------------------------

#[test]
fn mcap_channels_of_different_block_sizes_and_a_late_channel_align_by_time() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("sizes.mcap");
    write_mcap(
        &p,
        &[
            (
                "/wip/vent_pressure",
                "p_vent_psig",
                "psig",
                200,
                0,
                rock_column(1),
            ),
            (
                "/wip/hammer_pressure",
                "p_hammer_psig",
                "psig",
                1000,
                0,
                rock_column(2),
            ),
            // The load cell starts 1 s late.
            ("/wip/load_force", "f_load_n", "N", 50, 1000, rock_column(3)),
        ],
    );
    let o = analyze_in(d.path(), &["sizes.mcap"]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    // The strikes are the reference's; those of the first second have no load-cell energy.
    let r = reference();
    assert_eq!(o.strikes.len(), r.strikes.len());
    for (a, b) in o.strikes.iter().zip(&r.strikes) {
        if a[4].parse::<f64>().unwrap() > 1.1 {
            assert_eq!(strike_cols(a), strike_cols(b));
        } else {
            assert_eq!(a[4..10], b[4..10]);
        }
    }
    assert!(o
        .stderr
        .contains("wip: sizes.mcap: 1000 dropouts, 0 gaps, 0 lost blocks"));
    let out = inspect(&p);
    assert!(
        out.contains(" bytes, 1000 Hz, 55119 samples over 55.118 s in 1103 blocks\n"),
        "{out}"
    );
    // Piped, without the summary: the late channel is found within the first second.
    let bytes = std::fs::read(&p).unwrap();
    let mut src =
        wip_telemetry::mcap::McapSource::from_reader(Box::new(std::io::Cursor::new(bytes)), &p)
            .unwrap();
    use wip_telemetry::BlockSource;
    assert_eq!(src.header().channels.len(), 3);
    while src.next_block().unwrap().is_some() {}
    assert_eq!(src.report().samples, 55119);
    assert_eq!(src.report().dropouts, 1000);
}

/// Three channels at 50 kHz for `seconds`; the hammer channel stops after its first block.
fn write_stopping_mcap(path: &Path, seconds: usize) {
    let (mut w, s) = json_mcap_writer(path, true, None);
    let ids: Vec<u16> = [
        ("/wip/vent_pressure", "psig"),
        ("/wip/hammer_pressure", "psig"),
        ("/wip/load_force", "N"),
    ]
    .iter()
    .map(|(t, u)| {
        let meta = BTreeMap::from([("unit".to_string(), u.to_string())]);
        w.add_channel(s, t, "json", &meta).unwrap()
    })
    .collect();
    let values: Vec<String> = (0..1000)
        .map(|i| format!("{:?}", 100.0 + (i % 7) as f64))
        .collect();
    let values = values.join(",");
    for b in 0..seconds * 50 {
        let t = b as u64 * 20_000_000;
        for (k, &id) in ids.iter().enumerate() {
            if k == 1 && b > 0 {
                continue;
            }
            let data = format!(
                r#"{{"timestamp":{{"sec":{},"nsec":{}}},"sample_period_ns":20000,"values":[{values}]}}"#,
                t / 1_000_000_000,
                t % 1_000_000_000
            );
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: b as u32,
                    log_time: t,
                    publish_time: t,
                },
                data.as_bytes(),
            )
            .unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn an_mcap_channel_that_stops_is_dropouts_in_bounded_memory() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("stop.mcap");
    write_stopping_mcap(&p, 120);
    let (code, out, err) = wip(d.path(), &["inspect", "--json", "stop.mcap"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["samples"], 6_000_000);
    assert_eq!(v["dropouts"], 6_000_000 - 1000);
    assert_eq!(
        v["format"][0],
        "channel `/wip/hammer_pressure` has no data from t = 0.02 s while the others go on: after waiting 5 s of samples for it, its samples are dropouts"
    );
    // Waiting for the silent channel would hold 2 × 6 million samples (96 MB) besides the
    // program; the wait bound keeps a 5 s window (2 × 250 000 samples).
    let rss = v["peak_rss_bytes"].as_u64().unwrap();
    assert!(rss < 60_000_000, "peak RSS {rss} bytes");
}

#[test]
fn an_mcap_message_of_too_many_values_is_refused_before_it_is_held() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("big.mcap");
    let body = vec!["0"; 2_000_000].join(",");
    let data = format!(
        r#"{{"timestamp":{{"sec":0,"nsec":0}},"sample_period_ns":20000,"values":[{body}]}}"#
    );
    let (mut w, s) = json_mcap_writer(&p, true, None);
    for k in 0..20 {
        let meta = BTreeMap::from([("unit".to_string(), "psig".to_string())]);
        let id = w
            .add_channel(s, &format!("/wip/c{k:02}"), "json", &meta)
            .unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time: 0,
                publish_time: 0,
            },
            data.as_bytes(),
        )
        .unwrap();
    }
    w.finish().unwrap();
    let summary = mcap::Summary::read(&std::fs::read(&p).unwrap())
        .unwrap()
        .unwrap();
    let first_chunk = summary.chunk_indexes[0].chunk_start_offset;
    let (code, out, err) = wip(d.path(), &["inspect", "--json", "big.mcap"]);
    assert_eq!(code, Some(1));
    assert!(err.contains(&format!("wip: error: big.mcap (byte {first_chunk}): channel `/wip/c00` message 0: more than 1048576 values (the profile's blocks hold about 1000): write shorter blocks")), "{err}");
    assert!(out.is_empty());
}

#[test]
fn one_channel_of_too_many_values_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("one.mcap");
    let body = vec!["1.5"; 1_048_577].join(",");
    let data = format!(
        r#"{{"timestamp":{{"sec":0,"nsec":0}},"sample_period_ns":20000,"values":[{body}]}}"#
    );
    common::one_message_mcap(
        &p,
        "wip.telemetry",
        ("wip.SampleBlock", "jsonschema"),
        "json",
        data.as_bytes(),
    );
    let (code, _, err) = wip(d.path(), &["inspect", "one.mcap"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("channel `/wip/vent_pressure` message 0: more than 1048576 values (the profile's blocks hold about 1000): write shorter blocks"),
        "{err}"
    );
}

// --- MCAP: indexes and offsets -----------------------------------------------------------

/// The rock log as MCAP (in chunks of 64 KiB) and its summary.
fn rock_mcap(dir: &Path) -> (PathBuf, Vec<u8>, mcap::Summary) {
    let p = dir.join("rock.mcap");
    let n = rock_column(1).len();
    write_mcap(
        &p,
        &[
            (
                "/wip/vent_pressure",
                "p_vent_psig",
                "psig",
                50,
                0,
                rock_column(1),
            ),
            (
                "/wip/hammer_pressure",
                "p_hammer_psig",
                "psig",
                50,
                0,
                rock_column(2),
            ),
            ("/wip/load_force", "f_load_n", "N", 50, 0, rock_column(3)),
        ],
    );
    assert_eq!(n, 55119);
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    (p, bytes, summary)
}

/// Where in `bytes` the chunk index record of the chunk at `offset` keeps that offset.
fn index_field(bytes: &[u8], offset: u64, time_start: u64) -> usize {
    let mut pat = vec![];
    pat.extend_from_slice(&time_start.to_le_bytes());
    let end_pat = offset.to_le_bytes();
    (0..bytes.len() - 33)
        .find(|&i| {
            bytes[i] == 0x08 && bytes[i + 9..i + 17] == pat[..] && bytes[i + 25..i + 33] == end_pat
        })
        .map(|i| i + 25)
        .expect("chunk index record")
}

#[test]
fn a_wrong_chunk_index_falls_back_to_a_linear_read() {
    let d = tempfile::tempdir().unwrap();
    let (p, mut bytes, summary) = rock_mcap(d.path());
    assert!(summary.chunk_indexes.len() > 3);
    let ci = &summary.chunk_indexes[2];
    let at = index_field(&bytes, ci.chunk_start_offset, ci.message_start_time);
    let good = summary.chunk_indexes[0].chunk_start_offset;
    let wrong_why = if summary.chunk_indexes[0].chunk_length == ci.chunk_length {
        "the chunk there has other message times"
    } else {
        "no chunk record of that length there"
    };
    for (name, offset, why) in [
        ("absurd", u64::MAX - 3, "outside the data section"),
        ("wrong", good, wrong_why),
    ] {
        bytes[at..at + 8].copy_from_slice(&offset.to_le_bytes());
        std::fs::write(&p, &bytes).unwrap();
        let out = format!("{name}.csv");
        let (code, _, err) = wip(
            d.path(),
            &["convert", "rock.mcap", &out, "--from", "20", "--to", "30"],
        );
        assert_eq!(code, Some(0), "{err}");
        assert!(err.contains(&format!("wip: warning: rock.mcap: the chunk index does not match the file (entry 2: chunk at byte {offset}, {} bytes: {why}): read from the start\n", ci.chunk_length)), "{err}");
        assert!(
            err.contains("rock.mcap -> ") && err.contains(": 10001 samples at 1000 Hz"),
            "{err}"
        );
    }
}

#[test]
fn an_mcap_error_names_the_offset_of_the_record() {
    let d = tempfile::tempdir().unwrap();
    let (p, bytes, summary) = rock_mcap(d.path());
    // A message record of the fourth chunk whose JSON is cut: stored uncompressed, so that the
    // damage can be made in place.
    let (mut w, s) = json_mcap_writer(&p, false, Some(1 << 16));
    let id = w
        .add_channel(
            s,
            "/wip/vent_pressure",
            "json",
            &BTreeMap::from([("unit".to_string(), "psig".to_string())]),
        )
        .unwrap();
    let vent = rock_column(1);
    for (seq, start) in (0..vent.len()).step_by(50).enumerate() {
        let t = start as u64 * 1_000_000;
        let text: Vec<String> = vent[start..(start + 50).min(vent.len())]
            .iter()
            .map(|x| format!("{x:?}"))
            .collect();
        let mut data = format!(
            r#"{{"timestamp":{{"sec":{},"nsec":{}}},"sample_period_ns":1000000,"values":[{}]}}"#,
            t / 1_000_000_000,
            t % 1_000_000_000,
            text.join(",")
        );
        if seq == 700 {
            data = data.replacen(r#""values":["#, r#""values":[x"#, 1);
        }
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq as u32,
                log_time: t,
                publish_time: t,
            },
            data.as_bytes(),
        )
        .unwrap();
    }
    w.finish().unwrap();
    drop((bytes, summary));
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let t_bad = 700 * 50 * 1_000_000u64;
    let chunk = summary
        .chunk_indexes
        .iter()
        .find(|c| c.message_start_time <= t_bad && t_bad <= c.message_end_time)
        .unwrap();
    assert!(chunk.chunk_start_offset > 0);
    let (code, _, err) = wip(d.path(), &["convert", "rock.mcap", "x.csv"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains(&format!("wip: error: rock.mcap (byte {}): channel `/wip/vent_pressure` message 700: not a wip.SampleBlock: expected value", chunk.chunk_start_offset)),
        "{err}"
    );
}

// --- Pipes ---------------------------------------------------------------------------------

#[test]
fn a_named_pipe_is_refused_without_hanging() {
    let d = tempfile::tempdir().unwrap();
    let fifo = d.path().join("f.csv");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: `c` is a valid NUL-terminated path; mkfifo only creates the file.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let text = rock_lines().join("\n") + "\n";
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            use std::io::Write;
            // Blocks until a reader opens the pipe; the write fails once the reader is gone.
            let mut f = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
            let _ = f.write_all(text.as_bytes());
        })
    };
    let o = analyze_in(d.path(), &["f.csv"]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("wip: error: f.csv: a pipe, not a file: wip reads a log twice; save it to a file first, or stream it with `wip watch -` (file skipped)"), "{}", o.stderr);
    let (code, _, err) = wip(d.path(), &["inspect", "f.csv"]);
    assert_eq!(code, Some(1));
    assert_eq!(err, "wip: error: f.csv: a pipe, not a file: wip reads a log twice; save it to a file first, or stream it with `wip watch -`\n");
    // Release the writer: wip never opened the pipe.
    let r = std::fs::File::open(&fifo).unwrap();
    drop(r);
    writer.join().unwrap();
}

/// An LVM `Delta_X` of 1e10 s: the rate it means, 1e-10 Hz, is named (the period overflowed
/// into "1000000000 Hz").
#[test]
fn an_absurd_lvm_period_is_named_as_its_rate() {
    let d = tempfile::tempdir().unwrap();
    let mut s = String::from(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\n\
         Decimal_Separator\t.\nMulti_Headings\tNo\nX_Columns\tOne\nTime_Pref\tRelative\n\
         ***End_of_Header***\t\n\t\nChannels\t2\t\nSamples\t100\t100\t\n\
         X_Dimension\tTime\tTime\t\nX0\t0.0\t0.0\t\nDelta_X\t1e10\t1e10\t\n\
         ***End_of_Header***\t\nX_Value\tPV\tPH\tComment\n",
    );
    for i in 0..100 {
        s.push_str(&format!("{}\t90.0\t0.5\n", i as f64 * 1e10));
    }
    std::fs::write(d.path().join("dx.lvm"), s).unwrap();
    let (code, _, err) = wip(
        d.path(),
        &[
            "analyze", "dx.lvm", "--out", "o", "--vent", "PV:psig", "--hammer", "PH:psig",
        ],
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("dx.lvm: sample rate 1e-10 Hz is outside what the analysis accepts (10 Hz to 1000000 Hz) (file skipped)"),
        "{err}"
    );
}
