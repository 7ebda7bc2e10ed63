//! Hostile and broken input: one test per row of the bad-input table (docs/reliability.md), each
//! asserting the exact behaviour (error text, exit code, recovered strike count).

use std::path::{Path, PathBuf};

mod common;

use std::process::Command;

use common::{analyze_in, analyze_lines, n, rock_lines, root, Outcome};

/// A strike row without `run_id`, `file` and `e_lint_j` (an abnormal strike's `E|L_int` uses the
/// mean `L_int` of the whole run, which a prefix changes).
fn same_cols(r: &[String]) -> Vec<String> {
    r.iter()
        .enumerate()
        .filter(|(k, _)| *k >= 2 && *k != 16)
        .map(|(_, c)| c.clone())
        .collect()
}

/// The self-calibration fits each file's first 120 s, so a log cut or damaged within them is
/// calibrated from fewer strikes than the whole log: the comparisons of a damaged log's strikes
/// with the intact log's are made without it.
const FIXED: &[&str] = &["--self-calibration", "off"];

/// The full rock log's strikes, for comparisons.
fn reference() -> Outcome {
    analyze_lines("rock.csv", &rock_lines(), FIXED)
}

/// The strikes of `o` are exactly the reference's strikes that end before `t_end_s`, and
/// perhaps one more, cut by the end.
fn prefix_of_reference(o: &Outcome, t_end_s: f64) {
    let r = reference();
    let before: Vec<&Vec<String>> = r
        .strikes
        .iter()
        .filter(|s| s[4].parse::<f64>().unwrap() < t_end_s)
        .collect();
    assert!(!before.is_empty());
    assert!(o.strikes.len() >= before.len() && o.strikes.len() <= before.len() + 1);
    for (a, b) in o.strikes.iter().zip(before) {
        assert_eq!(
            same_cols(a),
            same_cols(b),
            "strike rows of the prefix are the full log's"
        );
    }
}

#[test]
fn empty_file() {
    let o = analyze_lines("empty.csv", &[], &[]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr.contains(
            "empty.csv: no header row (the file is empty or has only comments) (file skipped)"
        ),
        "{}",
        o.stderr
    );
    // No file could be analysed: nothing is written.
    assert!(o.summary.is_null(), "{}", o.summary);
    assert!(o.stderr.contains("are left as they were"), "{}", o.stderr);
}

#[test]
fn header_only() {
    let o = analyze_lines("h.csv", &["t_s,p_vent_psig,p_hammer_psig".into()], &[]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr
            .contains("h.csv: header only, no samples (file skipped)"),
        "{}",
        o.stderr
    );
}

#[test]
fn missing_or_renamed_channel() {
    let mut l = rock_lines();
    l[0] = l[0].replace("p_hammer_psig", "p_ham_psig");
    let o = analyze_lines("r.csv", &l, &[]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("r.csv: missing hammer-pressure channel: no column `p_hammer_psig` or topic `/wip/hammer_pressure` (the file has p_vent_psig, p_ham_psig, f_load_n); did you mean `p_ham_psig`? (a channel's name goes in `--hammer NAME`, or `hammer = \"NAME\"` under a manifest run's [run.channels]) (file skipped)"), "{}", o.stderr);
    // Mapped by name, the renamed channel analyses like the original.
    let m = analyze_lines("r.csv", &l, &["--hammer", "p_ham_psig"]);
    assert_eq!(m.code, Some(0));
    assert_eq!(m.strikes.len(), reference().strikes.len());
}

#[test]
fn unknown_unit() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("r.csv"), rock_lines().join("\n")).unwrap();
    std::fs::write(
        d.path().join("m.toml"),
        "[[run]]\nid = \"u\"\nfiles = [\"r.csv\"]\n[run.channels]\nvent = { name = \"p_vent_psig\", unit = \"furlongs\" }\n",
    )
    .unwrap();
    let o = analyze_in(d.path(), &["--manifest", "m.toml"]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("r.csv: vent-pressure channel `p_vent_psig`: unknown unit `furlongs` (pressure: psig, psia, psi, kPa, bar, Pa; force: N, lbf) (file skipped)"), "{}", o.stderr);
}

#[test]
fn non_numeric_cell_keeps_the_prefix() {
    let mut l = rock_lines();
    let cols: Vec<String> = l[30_000].split(',').map(String::from).collect();
    l[30_000] = format!("{},abc,{},{}", cols[0], cols[2], cols[3]);
    let o = analyze_lines("b.csv", &l, FIXED);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("b.csv:30001: column `p_vent_psig`: `abc` is not a number (the 29999 samples before it are analysed)"), "{}", o.stderr);
    prefix_of_reference(&o, 29.998);
}

#[test]
fn nan_and_null_dropouts() {
    let mut l = rock_lines();
    for (k, row) in l.iter_mut().enumerate().skip(1) {
        let c: Vec<&str> = row.split(',').collect();
        if k % 50 == 0 {
            *row = format!("{},nan,{},{}", c[0], c[2], c[3]);
        } else if k % 77 == 0 {
            *row = format!("{},{},null,{}", c[0], c[1], c[3]);
        }
    }
    let o = analyze_lines("d.csv", &l, &[]);
    assert_eq!(o.code, Some(0));
    assert!(
        o.stderr
            .contains("d.csv: 1803 dropouts, 0 gaps, 0 lost blocks"),
        "{}",
        o.stderr
    );
    // Hammer-pressure dropouts inside a strike window make it a "missed" strike (counted, not
    // tabled); vent dropouts only blur the detection locally.
    // Isolated dropouts (runs of 1 or 2 samples) are bridged, so every strike is still found.
    assert!(o.stderr.contains("d.csv: 1803 isolated dropouts (runs of at most 2 samples) bridged by linear interpolation"), "{}", o.stderr);
    assert_eq!((n(&o, "n_total"), n(&o, "n_missed")), (100, 0));
    // A run of 3 or more stays a dropout: one 5-sample hole in p_h inside a strike window makes
    // that strike "missed" (counted, not tabled).
    let mut l = rock_lines();
    let t0 = reference().strikes[10][3].parse::<f64>().unwrap();
    let row = (t0 * 1000.0).round() as usize + 1 + 100;
    for r in &mut l[row..row + 5] {
        let c: Vec<&str> = r.split(',').collect();
        *r = format!("{},{},,{}", c[0], c[1], c[3]);
    }
    let o = analyze_lines("hole.csv", &l, &[]);
    assert_eq!((n(&o, "n_total"), n(&o, "n_missed")), (99, 1));
}

#[test]
fn duplicated_and_non_monotonic_timestamps_keep_the_prefix() {
    let mut l = rock_lines();
    l.insert(20_001, l[20_000].clone());
    let o = analyze_lines("dup.csv", &l, FIXED);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("dup.csv:20002: time 19.999000000000002 s does not increase (previous 19.999000000000002 s) (the 20000 samples before it are analysed)"), "{}", o.stderr);
    prefix_of_reference(&o, 19.99);
    let mut l = rock_lines();
    let c: Vec<String> = l[20_000].split(',').map(String::from).collect();
    l[20_000] = format!("5.0,{},{},{}", c[1], c[2], c[3]);
    let o = analyze_lines("back.csv", &l, &[]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr
            .contains("back.csv:20001: time 5 s does not increase"),
        "{}",
        o.stderr
    );
}

/// Shift the rows from `from` on by `by_s` seconds.
fn with_jump(from: usize, by_s: f64) -> Vec<String> {
    let mut l = rock_lines();
    for row in l.iter_mut().skip(from) {
        let (t, rest) = row.split_once(',').unwrap();
        *row = format!("{:?},{rest}", t.parse::<f64>().unwrap() + by_s);
    }
    l
}

#[test]
fn a_jump_in_time_is_a_gap_filled_with_dropouts() {
    let o = analyze_lines("j.csv", &with_jump(20_000, 3.0), &[]);
    assert_eq!(o.code, Some(0));
    assert!(
        o.stderr
            .contains("j.csv: 0 dropouts, 1 gaps, 0 lost blocks"),
        "{}",
        o.stderr
    );
    assert_eq!(o.strikes.len(), JUMP_STRIKES);
}
const JUMP_STRIKES: usize = 99;

#[test]
fn a_long_gap_starts_a_new_segment() {
    let o = analyze_lines("g.csv", &with_jump(20_000, 60.0), &[]);
    assert_eq!(o.code, Some(0));
    let r = reference();
    assert_eq!(o.strikes.len(), GAP_STRIKES);
    // Strikes after the gap keep their times on the log's clock (60 s later).
    let last = o.strikes.last().unwrap()[3].parse::<f64>().unwrap();
    let last_ref = r.strikes.last().unwrap()[3].parse::<f64>().unwrap();
    assert!(
        (last - last_ref - 60.0).abs() < 1e-9,
        "{last} vs {last_ref}"
    );
}
const GAP_STRIKES: usize = 100;

#[test]
fn a_rate_change_mid_file_stops_there() {
    let l: Vec<String> = rock_lines()
        .into_iter()
        .enumerate()
        .filter(|(k, _)| *k < 20_000 || k % 2 == 0)
        .map(|(_, r)| r)
        .collect();
    let o = analyze_lines("rate.csv", &l, FIXED);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("rate.csv: the sample rate changes near t = 20.015 s (from 1000 Hz to about 500 Hz): split the file at the change (the 20014 samples before it are analysed)"), "{}", o.stderr);
    prefix_of_reference(&o, 19.9);
}

#[test]
fn saturated_hammer_gauge_is_flagged() {
    let l: Vec<String> = rock_lines()
        .into_iter()
        .enumerate()
        .map(|(k, r)| {
            let c: Vec<&str> = r.split(',').collect();
            match c[2].parse::<f64>() {
                Ok(p) if k > 0 && p > 30.0 => format!("{},{},30.0,{}", c[0], c[1], c[3]),
                _ => r,
            }
        })
        .collect();
    let o = analyze_lines("sat.csv", &l, FIXED);
    assert_eq!(o.code, Some(0));
    assert!(o.stderr.contains("sat.csv: the hammer pressure is flat at its maximum, 30 psig, in 92 places: the gauge looks saturated, and the strikes there are unreliable"), "{}", o.stderr);
    assert_eq!(o.strikes.len(), SAT_STRIKES);
}
const SAT_STRIKES: usize = 80;

#[test]
fn a_strike_cut_by_the_end_of_the_file() {
    // The file ends 51 ms into the strike that starts at 45.367 s.
    let l: Vec<String> = rock_lines().into_iter().take(45_420).collect();
    let o = analyze_lines("cut.csv", &l, FIXED);
    assert_eq!(o.code, Some(0));
    prefix_of_reference(&o, 45.36);
    let last = o.strikes.last().unwrap();
    assert_eq!(
        (last[3].as_str(), last[4].as_str()),
        ("45.367000000000004", "45.418"),
        "the last window ends with the file: {last:?}"
    );
}

#[test]
fn huge_values_are_dropouts() {
    let mut l = rock_lines();
    let c: Vec<String> = l[3000].split(',').map(String::from).collect();
    l[3000] = format!("{},1e308,1e308,{}", c[0], c[3]);
    let o = analyze_lines("huge.csv", &l, &[]);
    assert_eq!(o.code, Some(0));
    assert!(
        o.stderr
            .contains("huge.csv: 2 values beyond ±1e7 (psig or N) read as dropouts"),
        "{}",
        o.stderr
    );
    assert_eq!(
        o.strikes.len() as i64 + n(&o, "n_missed"),
        reference().strikes.len() as i64
    );
}

#[test]
fn a_line_longer_than_the_cap() {
    let mut l = rock_lines();
    l[500].push_str(&"9".repeat(2 << 20));
    let o = analyze_lines("long.csv", &l, &[]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("long.csv: line 501 is longer than 1048576 bytes (the 499 samples before it are analysed)"), "{}", o.stderr);
}

/// A multi-chunk MCAP (the 1 kHz log of 300 cycles, about 1.4 MB, 2 chunks) made by `wip`.
fn big_mcap(dir: &Path) -> PathBuf {
    let csv = dir.join("big.csv");
    let mcap = dir.join("big.mcap");
    let wip = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_wip"))
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let truth = dir.join("t.csv");
    wip(&[
        "simulate",
        "--scenario",
        "rock",
        "--strikes",
        "300",
        "--seed",
        "3",
        "--channels",
        "spec",
        "--truth",
        truth.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    wip(&[
        "convert",
        csv.to_str().unwrap(),
        mcap.to_str().unwrap(),
        "--quiet",
    ]);
    mcap
}

#[test]
fn truncated_and_damaged_mcap() {
    let d = tempfile::tempdir().unwrap();
    let big = big_mcap(d.path());
    let bytes = std::fs::read(&big).unwrap();
    let full = analyze_in(d.path(), &["big.mcap", FIXED[0], FIXED[1]]);
    assert_eq!(full.code, Some(0));
    let cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "cut_chunk.mcap",
            bytes[..bytes.len() * 8 / 10].to_vec(),
            "the file ends in the middle of a record (truncated)",
        ),
        (
            "cut_summary.mcap",
            bytes[..bytes.len() - 60].to_vec(),
            "the file ends in the middle of a record (truncated)",
        ),
        (
            "flip.mcap",
            {
                let mut b = bytes.clone();
                let k = b.len() * 7 / 10;
                b[k] ^= 0x40;
                b
            },
            "byte",
        ),
        (
            "absurd.mcap",
            {
                let mut b = bytes.clone();
                b[9..17].copy_from_slice(&(i64::MAX as u64).to_le_bytes());
                b
            },
            "length exceeds limit",
        ),
    ];
    for (name, data, text) in cases {
        std::fs::write(d.path().join(name), data).unwrap();
        let o = analyze_in(d.path(), &[name, FIXED[0], FIXED[1]]);
        assert_eq!(o.code, Some(1), "{name}");
        assert!(
            o.stderr.contains(name) && o.stderr.contains(text),
            "{name}: {}",
            o.stderr
        );
        // Whatever was read before the damage is analysed, and equals the intact file's strikes
        // (the last one's window may be cut by the damage).
        let k = o.strikes.len().saturating_sub(1);
        for (a, b) in o.strikes[..k].iter().zip(&full.strikes) {
            assert_eq!(same_cols(a), same_cols(b), "{name}");
        }
        eprintln!(
            "{name}: {} of {} strikes recovered",
            o.strikes.len(),
            full.strikes.len()
        );
    }
}

#[test]
fn foreign_or_empty_mcap() {
    let d = tempfile::tempdir().unwrap();
    // A channel in another encoding.
    common::one_message_mcap(
        &d.path().join("cdr.mcap"),
        "wip.telemetry",
        ("wip.SampleBlock", "jsonschema"),
        "cdr",
        b"\x00\x01",
    );
    let o = analyze_in(d.path(), &["cdr.mcap"]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("channel `/wip/vent_pressure` has schema `wip.SampleBlock` (jsonschema) and encoding `cdr`; the `wip.telemetry` profile needs schema `wip.SampleBlock` with protobuf messages (schema encoding protobuf) or json messages (schema encoding jsonschema)"), "{}", o.stderr);
    // No messages at all.
    let f = std::io::BufWriter::new(std::fs::File::create(d.path().join("none.mcap")).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("wip.telemetry")
        .create(f)
        .unwrap();
    w.finish().unwrap();
    let o = analyze_in(d.path(), &["none.mcap"]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr.contains("none.mcap: no messages (file skipped)"),
        "{}",
        o.stderr
    );
}

#[test]
fn a_manifest_pointing_at_missing_files() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("m.toml"),
        "[[run]]\nid = \"a\"\nfiles = [\"logs/missing.csv\"]\n",
    )
    .unwrap();
    let o = analyze_in(d.path(), &["--manifest", "m.toml"]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr
            .contains("run `a`: no file matches `logs/missing.csv`"),
        "{}",
        o.stderr
    );
    let o = analyze_in(d.path(), &["nowhere.csv"]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr.contains("nowhere.csv: cannot open"),
        "{}",
        o.stderr
    );
}

/// One hostile file in a batch: every other run's rows and summary are exactly those of a batch
/// without it.
#[test]
fn a_hostile_file_leaves_the_rest_of_the_batch_identical() {
    let d = tempfile::tempdir().unwrap();
    let t = root().join("testdata");
    let mut flipped = std::fs::read(t.join("lc50k.mcap")).unwrap();
    let k = flipped.len() / 2;
    flipped[k] ^= 0xff;
    std::fs::write(d.path().join("bad.mcap"), flipped).unwrap();
    let run = |id: &str, f: &str| format!("[[run]]\nid = \"{id}\"\nfiles = [{f:?}]\n\n");
    let (rock, lc) = (t.join("rock1k.csv"), t.join("lc50k.mcap"));
    let (rock, lc) = (rock.to_str().unwrap(), lc.to_str().unwrap());
    std::fs::write(
        d.path().join("with.toml"),
        run("rock", rock) + &run("bad", "bad.mcap") + &run("lc", lc),
    )
    .unwrap();
    std::fs::write(
        d.path().join("without.toml"),
        run("rock", rock) + &run("lc", lc),
    )
    .unwrap();
    let with = analyze_in(d.path(), &["--manifest", "with.toml"]);
    let without = analyze_in(d.path(), &["--manifest", "without.toml"]);
    assert_eq!((with.code, without.code), (Some(1), Some(0)));
    let good = |o: &Outcome| -> Vec<Vec<String>> {
        o.strikes
            .iter()
            .filter(|r| r[0] != "bad")
            .cloned()
            .collect()
    };
    assert_eq!(good(&with), good(&without));
    let runs = |o: &Outcome| -> Vec<serde_json::Value> {
        o.summary["runs"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["run_id"] != "bad")
            .cloned()
            .collect()
    };
    assert_eq!(runs(&with), runs(&without));
}

/// Interruption: a kill (SIGKILL or Ctrl-C's SIGINT) at any moment of `wip analyze` leaves each
/// output file either as the previous run wrote it or complete from the new run, never partial;
/// the next run removes the temporary files a kill left.
#[test]
fn interruption_leaves_previous_or_complete_outputs() {
    let d = tempfile::tempdir().unwrap();
    let big = big_mcap(d.path());
    let out = d.path().join("out");
    let run = |args: &[&str], out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_wip"))
            .arg("analyze")
            .args(args)
            .args(["--out", out.to_str().unwrap(), "--quiet", "--threads", "1"])
            .output()
            .unwrap()
    };
    let rock = root().join("testdata/rock1k.csv");
    let names = [
        "strikes.csv",
        "strikes.parquet",
        "summary.json",
        "summary.csv",
        "summary.md",
    ];
    let read = |dir: &Path| -> Vec<Option<Vec<u8>>> {
        names
            .iter()
            .map(|n| std::fs::read(dir.join(n)).ok())
            .collect()
    };
    // The complete new outputs, for reference.
    let new_dir = d.path().join("new");
    let started = std::time::Instant::now();
    assert!(run(&[big.to_str().unwrap()], &new_dir).status.success());
    let full_ms = started.elapsed().as_millis() as u64;
    let new = read(&new_dir);
    let bin = std::path::PathBuf::from(env!("CARGO_BIN_EXE_wip"));
    let mut outcomes = (0, 0);
    // Kills spread over the run's duration, the last ones near its end (the writing).
    let fractions = [0.1, 0.3, 0.5, 0.7, 0.8, 0.85, 0.9, 0.95, 1.0, 1.05];
    for (k, delay_ms) in fractions
        .map(|f| (f * full_ms as f64) as u64)
        .into_iter()
        .enumerate()
    {
        assert!(run(&[rock.to_str().unwrap()], &out).status.success());
        let old = read(&out);
        let mut child = std::process::Command::new(&bin)
            .args([
                "analyze",
                big.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
                "--threads",
                "1",
            ])
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let sig = if k % 2 == 0 {
            libc::SIGKILL
        } else {
            libc::SIGINT
        };
        unsafe {
            libc::kill(child.id() as i32, sig);
        }
        let _ = child.wait();
        let now = read(&out);
        for (i, f) in now.iter().enumerate() {
            assert!(
                *f == old[i] || *f == new[i],
                "{} after a kill at {delay_ms} ms is neither the previous nor the new file",
                names[i]
            );
        }
        if now == new {
            outcomes.1 += 1;
        } else {
            outcomes.0 += 1;
        }
    }
    eprintln!(
        "kills: {} left the previous outputs, {} came after the new ones were complete",
        outcomes.0, outcomes.1
    );
    // A later run cleans up whatever temporary files the kills left.
    assert!(run(&[rock.to_str().unwrap()], &out).status.success());
    let stray: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}

/// A `sample_period_ns` near 2^63 or `u64::MAX` (or below 1 µs) is refused with the channel and
/// message named, not read as a 1 GHz log with wrapped times.
#[test]
fn absurd_mcap_sample_periods_are_refused() {
    let d = tempfile::tempdir().unwrap();
    for period in [1u64 << 63, u64::MAX, 10] {
        let p = d.path().join(format!("p{period}.mcap"));
        let data = format!(
            r#"{{"timestamp":{{"sec":0,"nsec":0}},"sample_period_ns":{period},"values":[1.0,2.0,3.0]}}"#
        );
        common::one_message_mcap(
            &p,
            "wip.telemetry",
            ("wip.SampleBlock", "jsonschema"),
            "json",
            data.as_bytes(),
        );
        let o = Command::new(env!("CARGO_BIN_EXE_wip"))
            .arg("inspect")
            .arg(&p)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("channel `/wip/vent_pressure` message 0: sample period {period} ns is outside 1000 ns to 100000000 ns (1 MHz to 10 Hz)")),
            "{err}"
        );
    }
}

/// A header of 520 000 columns (1 MiB of commas) is refused at once, not buffered.
#[test]
fn a_header_with_too_many_columns_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("wide.csv");
    let header = format!("t_s{}", ",x".repeat(520_000));
    std::fs::write(&p, format!("{header}\n0.0{}\n", ",1".repeat(520_000))).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_wip"))
        .arg("inspect")
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("wide.csv:1: the header has 520001 columns; at most 1024 are read (export only the channels you need)"),
        "{err}"
    );
}

/// Run ids become file names only after sanitising: `../../x` and `sub/dir` draw their figures
/// inside `--out`/plots.
#[test]
fn run_ids_cannot_write_outside_out() {
    let d = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (k, id) in ["../../x", "sub/dir", "a|b\nc"].iter().enumerate() {
        let base = d.path().join(format!("case{k}"));
        let out = base.join("deep/out");
        let o = Command::new(env!("CARGO_BIN_EXE_wip"))
            .current_dir(&root)
            .args([
                "analyze",
                "testdata/lc50k.csv",
                "--quiet",
                "--plots",
                "--run-id",
                id,
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{id}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let entries: Vec<String> = std::fs::read_dir(base.join("deep"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(entries, vec!["out".to_string()], "{id}: nothing beside out");
        let plots = std::fs::read_dir(out.join("plots")).unwrap().count();
        assert!(plots >= 8, "{id}: {plots} figures");
        // The Markdown summary keeps its table whatever the id.
        let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
        assert_eq!(
            md.lines().next().unwrap().matches(" | ").count(),
            1,
            "{id}: {md}"
        );
    }
}

fn wip_in(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A sweep's grid is capped on the product of its axes (10^5 points), before anything is
/// built: a usage error naming each axis's count and the product. A range too long for any
/// count (1e600 points) is the same error, not an overflow.
#[test]
fn a_sweep_grid_is_capped_on_the_product_of_its_axes() {
    let d = tempfile::tempdir().unwrap();
    for (args, msg) in [
        (
            &["--sweep", "po=1:7000:1", "--sweep", "c2_kg_s=0:99999:1"][..],
            "--sweep po=1:7000:1 --sweep c2_kg_s=0:99999:1: the grid has 700000000 points (7000 × 100000); a sweep runs at most 100000 points in all",
        ),
        (
            &["--sweep", "po=0:1e300:1e-300"],
            "--sweep po=0:1e300:1e-300: the grid has inf points; a sweep runs at most 100000 points in all",
        ),
    ] {
        let mut all = vec!["simulate"];
        all.extend(args);
        all.extend(["--out", "grid.csv"]);
        let o = wip_in(d.path(), &all);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert_eq!(
            String::from_utf8_lossy(&o.stderr),
            format!("wip simulate: {msg}\nTry `wip simulate --help`.\n")
        );
    }
    assert!(files_in(d.path()).is_empty());
}

/// `--rate` takes what the readers and the analysis accept, 10 Hz to 1 MHz; `--strikes` at
/// most 10^6 cycles; a trace at most 10^8 samples, judged before the run from two trial cycles.
/// Each is a usage error that writes nothing.
#[test]
fn simulate_rates_cycles_and_samples_are_capped() {
    let d = tempfile::tempdir().unwrap();
    for (args, first_line) in [
        (
            &["--rate", "1e9", "--out", "x.csv"][..],
            "error: invalid value '1e9' for '--rate <HZ>': `1e9`: the sample rate must be from 10 Hz to 1000000 Hz (what the readers and the analysis accept)",
        ),
        (
            &["--rate", "5", "--out", "x.csv"],
            "error: invalid value '5' for '--rate <HZ>': `5`: the sample rate must be from 10 Hz to 1000000 Hz (what the readers and the analysis accept)",
        ),
        (
            &["--strikes", "2000000", "--truth", "t.csv"],
            "error: invalid value '2000000' for '--strikes <N>': `2000000`: at most 1000000 cycles in one run",
        ),
        (
            &["--strikes", "5000", "--rate", "1e6", "--truth", "t.csv", "--out", "x.csv"],
            "wip simulate: --strikes 5000 at --rate 1000000 Hz makes about 1.59e9 samples (0.318 s per cycle); one file holds at most 100000000 samples: lower --rate or --strikes",
        ),
    ] {
        let mut all = vec!["simulate"];
        all.extend(args);
        let o = wip_in(d.path(), &all);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().next(), Some(first_line), "{args:?}");
    }
    assert!(files_in(d.path()).is_empty());
}

/// Physical parameters that are not finite, or negative where that is impossible, are refused
/// with the flag or key named.
#[test]
fn impossible_physical_parameters_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let rock = root().join("testdata/rock1k.csv");
    let rock = rock.to_str().unwrap();
    for (args, code, first_line) in [
        (
            &["simulate", "--wob-n", "nan"][..],
            2,
            "error: invalid value 'nan' for '--wob-n <N>': `nan`: the weight on bit must be finite and >= 0 N",
        ),
        (
            &["simulate", "--wob-n=-1e308"],
            2,
            "error: invalid value '-1e308' for '--wob-n <N>': `-1e308`: the weight on bit must be finite and >= 0 N",
        ),
        (
            &["simulate", "--po=-5"],
            1,
            "wip: error: --po -5: parameter `p_o_pa` = -34473.786465841804: must be finite and >= 0",
        ),
        (
            &["simulate", "--po", "nan"],
            1,
            "wip: error: --po NaN: parameter `p_o_pa` = NaN: must be finite and >= 0",
        ),
        (
            &["simulate", "--strikes", "2", "--truth", "t.csv", "--po-scatter-psi", "inf"],
            1,
            "wip: error: --po-scatter-psi inf: a standard deviation must be finite and >= 0",
        ),
        (
            &["analyze", rock, "--out", "o", "--po", "nan"],
            2,
            "error: invalid value 'nan' for '--po <PSIG>': `nan`: the valve opening pressure must be finite and > 0 psig",
        ),
        (
            &["analyze", rock, "--out", "o", "--po=-100"],
            2,
            "error: invalid value '-100' for '--po <PSIG>': `-100`: the valve opening pressure must be finite and > 0 psig",
        ),
        (
            &["mse", "--energy-j", "13700", "--depth", "1e400mm", "--bit-od", "1.41in"],
            2,
            "error: invalid value '1e400mm' for '--depth <LENGTH>': `1e400mm`: a length must be finite and positive",
        ),
    ] {
        let o = wip_in(d.path(), args);
        assert_eq!(o.status.code(), Some(code), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().next(), Some(first_line), "{args:?}");
    }
    assert!(files_in(d.path()).is_empty(), "{:?}", files_in(d.path()));
    // In a manifest, as keys of the run.
    std::fs::write(
        d.path().join("m.toml"),
        "[[run]]\nid = \"a\"\nfiles = [\"x.csv\"]\ntarget_po_psig = nan\n",
    )
    .unwrap();
    let o = wip_in(d.path(), &["analyze", "--manifest", "m.toml", "--out", "o"]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr),
        "wip: error: m.toml: run `a`: `target_po_psig` = NaN: must be finite and > 0\n"
    );
}

/// An error whose message already carries its cause is printed once: the model's integrator
/// failure used to print its step-size underflow twice.
#[test]
fn an_error_is_printed_once() {
    let d = tempfile::tempdir().unwrap();
    let o = wip_in(d.path(), &["simulate", "--rtol", "1e-300"]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr),
        "wip: error: integrator failed in cycle 0 (strike): step size underflow at t = 0 s (h = 4.0960000000000004e-16 s)\n"
    );
    // A cause that adds something is still printed.
    let o = wip_in(d.path(), &["inspect", "nowhere.csv"]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr),
        "wip: error: nowhere.csv: cannot open: No such file or directory (os error 2)\n"
    );
}

/// A kill of `wip simulate` leaves its outputs as they were and its temporary files
/// (`.NAME.tmp-PID`) behind; the next run into the same paths removes them (only those whose
/// process is gone) and writes both files complete.
#[test]
fn a_killed_simulate_leaves_temporary_files_the_next_run_removes() {
    let d = tempfile::tempdir().unwrap();
    let args = |n: &str| {
        [
            "simulate",
            "--strikes",
            n,
            "--rate",
            "50000",
            "--channels",
            "spec",
            "--truth",
            "truth.csv",
            "--out",
            "tele.csv",
        ]
        .map(String::from)
    };
    let read = || {
        ["tele.csv", "tele.csv.meta", "truth.csv", "truth.csv.meta"]
            .map(|f| std::fs::read(d.path().join(f)).unwrap())
    };
    assert!(wip_in(d.path(), &args("2").each_ref().map(String::as_str))
        .status
        .success());
    let old = read();
    let mut child = Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(d.path())
        .args(args("100"))
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    let temps = [
        format!(".tele.csv.tmp-{pid}"),
        format!(".truth.csv.tmp-{pid}"),
    ];
    // Kill it while it writes: once its temporary telemetry file has data.
    let started = std::time::Instant::now();
    while std::fs::metadata(d.path().join(&temps[0])).map_or(true, |m| m.len() < 100_000) {
        assert!(started.elapsed().as_secs() < 60, "{:?}", files_in(d.path()));
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    unsafe {
        libc::kill(pid as i32, libc::SIGKILL);
    }
    let _ = child.wait();
    let outputs = ["tele.csv", "tele.csv.meta", "truth.csv", "truth.csv.meta"];
    let mut left: Vec<String> = outputs.map(String::from).to_vec();
    left.extend(temps.iter().cloned());
    left.sort();
    assert_eq!(
        files_in(d.path()),
        left,
        "the kill leaves its temporary files"
    );
    assert!(read() == old, "the outputs are the previous run's");
    assert!(wip_in(d.path(), &args("2").each_ref().map(String::as_str))
        .status
        .success());
    assert_eq!(files_in(d.path()), outputs);
    assert!(read() == old, "the same run writes the same bytes");
}

/// One-sample glitches of the vent pressure (+200 psi at t = 5 s, +150 psi at 20 s, −150 psi
/// at 30 s) are read as dropouts and named with their times: the strikes are the intact log's,
/// with both methods (one glitch used to set the whole log's normalisation: 0 strikes).
#[test]
fn vent_glitches_do_not_move_strikes_elsewhere() {
    let mut lines = rock_lines();
    for (row, dp) in [(5000, 200.0), (20_000, 150.0), (30_000, -150.0)] {
        let mut c: Vec<String> = lines[row + 1].split(',').map(String::from).collect();
        c[1] = (c[1].parse::<f64>().unwrap() + dp).to_string();
        lines[row + 1] = c.join(",");
    }
    for method in ["paper", "tracking"] {
        let args = ["--method", method];
        let o = analyze_lines("glitch.csv", &lines, &args);
        let r = analyze_lines("rock.csv", &rock_lines(), &args);
        assert!(o.stderr.contains("glitch.csv: 3 glitches of the vent pressure (a step of more than 25 psi out and back within 2 samples, at t = 5.000 s, 20.000 s, 30.000 s) read as dropouts"), "{}", o.stderr);
        assert_eq!(n(&o, "n_total"), 100);
        let strip = |s: &[Vec<String>]| s.iter().map(|r| r[2..].to_vec()).collect::<Vec<_>>();
        assert_eq!(
            strip(&o.strikes),
            strip(&r.strikes),
            "{method}: the intact log's strikes"
        );
    }
}
