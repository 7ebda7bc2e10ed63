//! Telemetry I/O through `wip convert`: bit-exact round trips, located errors, damaged files.

use std::path::{Path, PathBuf};

mod common;

use std::process::Command;

fn wip() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wip"))
}

struct Run {
    code: i32,
    stderr: String,
}

fn run(args: &[&str]) -> Run {
    let out = wip().args(args).output().unwrap();
    Run {
        code: out.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// A parsed CSV: comments, header, rows as bit patterns (NaN for empty cells).
struct Csv {
    comments: Vec<String>,
    header: Vec<String>,
    rows: Vec<Vec<u64>>,
}

/// A CSV and its sidecar (`NAME.csv.meta`, read first, as wip reads it).
fn read_csv(path: &Path) -> Csv {
    let mut side = path.as_os_str().to_owned();
    side.push(".meta");
    let text = std::fs::read_to_string(&side).unwrap_or_default()
        + &std::fs::read_to_string(path).unwrap();
    let mut comments = vec![];
    let mut lines = text.lines();
    let header = loop {
        let l = lines.next().unwrap();
        if let Some(c) = l.strip_prefix("# ") {
            comments.push(c.to_string());
        } else {
            break l.split(',').map(String::from).collect();
        }
    };
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| {
                    if c.is_empty() {
                        f64::NAN.to_bits()
                    } else {
                        c.parse::<f64>().unwrap().to_bits()
                    }
                })
                .collect()
        })
        .collect();
    Csv {
        comments,
        header,
        rows,
    }
}

fn temp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// A hand-written log: free comments, a kPa channel, awkward floats, a dropout, and a gap.
fn awkward_csv(dir: &Path) -> PathBuf {
    let path = dir.join("awkward.csv");
    let mut s = String::from("# rig: bench 2, hole 7\n# operator note: gauge swapped at 10:42\n# wip.channel: p_vent_kpa; unit=kPa; sensor=Omega PX309\n");
    s.push_str("t_s,p_vent_kpa,p_hammer_psig,f_load_n\n");
    let vals = [
        1.0 / 3.0,
        -0.0,
        1e-300,
        6894.757293168361,
        2.1105768643641093e-15,
        123456789.123,
    ];
    for i in 0..40u32 {
        // A gap of 10 samples after sample 24.
        let n = if i < 25 { i } else { i + 10 };
        let t = n as f64 / 1000.0;
        let v = vals[i as usize % vals.len()] * (i as f64 + 1.0);
        let hammer = if i == 7 {
            String::new()
        } else {
            format!("{:?}", v * 0.5)
        };
        s.push_str(&format!("{t:?},{v:?},{hammer},{:?}\n", 37.0 - v));
    }
    std::fs::write(&path, s).unwrap();
    path
}

#[test]
fn csv_mcap_csv_is_bit_exact_with_metadata() {
    let d = temp();
    let src = awkward_csv(d.path());
    let mcap = d.path().join("a.mcap");
    let back = d.path().join("back.csv");
    assert_eq!(run(&["convert", p(&src), p(&mcap)]).code, 0);
    let r = run(&["convert", p(&mcap), p(&back)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("40 samples at 1000 Hz")
            && r.stderr.contains("1 gaps")
            && r.stderr.contains("1 dropouts"),
        "{}",
        r.stderr
    );
    let (a, b) = (read_csv(&src), read_csv(&back));
    assert_eq!(a.header, b.header);
    assert_eq!(a.rows, b.rows, "every sample and time bit for bit");
    assert!(b.comments.contains(&"rig: bench 2, hole 7".to_string()));
    assert!(b
        .comments
        .contains(&"operator note: gauge swapped at 10:42".to_string()));
    assert!(
        b.comments
            .iter()
            .any(|c| c.contains("p_vent_kpa; unit=kPa; sensor=Omega PX309")),
        "{:?}",
        b.comments
    );
    // And once more round: the wip-written CSV comes back byte for byte.
    let again = d.path().join("again.csv");
    assert_eq!(
        run(&["convert", p(&back), p(&d.path().join("b.mcap"))]).code,
        0
    );
    assert_eq!(
        run(&["convert", p(&d.path().join("b.mcap")), p(&again)]).code,
        0
    );
    assert_eq!(
        std::fs::read(&back).unwrap(),
        std::fs::read(&again).unwrap()
    );
    let meta = |f: &Path| std::fs::read(d.path().join(format!("{}.meta", f.display()))).unwrap();
    assert_eq!(meta(&back), meta(&again), "the sidecars too");
    // The CSV itself opens with any reader's defaults: its first line is the header.
    let text = std::fs::read_to_string(&back).unwrap();
    assert!(text.starts_with("t_s,p_vent_kpa,"), "{}", &text[..80]);
}

fn simulated_mcap(dir: &Path, rate: &str) -> PathBuf {
    let mcap = dir.join("sim.mcap");
    let truth = dir.join("truth.csv");
    let out = wip()
        .args([
            "simulate",
            "--strikes",
            "3",
            "--rate",
            rate,
            "--truth",
            p(&truth),
            "--out",
            p(&mcap),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    mcap
}

#[test]
fn truncated_mcap_gives_its_prefix_and_a_located_error() {
    let d = temp();
    let mcap = simulated_mcap(d.path(), "20000");
    let full = d.path().join("full.csv");
    assert_eq!(run(&["convert", p(&mcap), p(&full)]).code, 0);
    let bytes = std::fs::read(&mcap).unwrap();
    let full_rows = read_csv(&full).rows;
    for frac in [0.35, 0.6, 0.97] {
        let cut = d.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..(bytes.len() as f64 * frac) as usize]).unwrap();
        let part = d.path().join("part.csv");
        let r = run(&["convert", p(&cut), p(&part)]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(
            r.stderr.contains("truncated") && r.stderr.contains("(byte "),
            "{}",
            r.stderr
        );
        // A cut inside the first chunk leaves no complete prefix (and no output); later cuts
        // give every sample of the complete chunks before it.
        let rows = if part.exists() {
            read_csv(&part).rows
        } else {
            vec![]
        };
        assert!(rows.len() < full_rows.len(), "{frac}: {} rows", rows.len());
        assert_eq!(rows, full_rows[..rows.len()], "the prefix is exact");
        if frac > 0.9 {
            assert!(
                rows.len() > full_rows.len() / 2,
                "{frac}: only {} of {} rows",
                rows.len(),
                full_rows.len()
            );
        }
    }
}

#[test]
fn flipped_byte_is_a_crc_error() {
    let d = temp();
    let mcap = simulated_mcap(d.path(), "1000");
    let mut bytes = std::fs::read(&mcap).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    let bad = d.path().join("flipped.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let r = run(&["convert", p(&bad), p(&d.path().join("x.csv"))]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.to_lowercase().contains("crc")
            || r.stderr.contains("bad record")
            || r.stderr.contains("decompress"),
        "{}",
        r.stderr
    );
    assert!(r.stderr.contains("flipped.mcap (byte "), "{}", r.stderr);
}

#[test]
fn csv_errors_name_file_line_and_column() {
    let d = temp();
    let cases: [(&str, &str); 6] = [
        (
            "t_s,p_vent_psig,p_hammer_psig\n0.0,1,2\n0.001,1,2\n0.002,1,abc\n",
            "bad.csv:4: column `p_hammer_psig`: `abc` is not a number",
        ),
        (
            "# c\nt_s,p_vent_psig\n0.0,1\n0.001,1\n0.0005,1\n",
            "bad.csv:5: time 0.0005 s does not increase (previous 0.001 s)",
        ),
        (
            "t_s,p_vent_psig\n0.0,1\n0.001,1\n0.0015,1\n",
            "bad.csv:4: sample interval 0.0005 s is shorter than the file's 0.001 s",
        ),
        (
            "t_s,p_vent_psig\n0.0,1\n0.001,1,7\n",
            "bad.csv:3: expected 2 fields, found 3",
        ),
        ("# only a comment\n", "no header row"),
        ("t_s,p_vent_psig\n", "header only, no samples"),
    ];
    for (text, needle) in cases {
        let f = d.path().join("bad.csv");
        std::fs::write(&f, text).unwrap();
        let r = run(&["convert", p(&f), p(&d.path().join("o.mcap"))]);
        assert_eq!(r.code, 1, "{text:?}");
        assert!(r.stderr.contains(needle), "{text:?}\n{}", r.stderr);
    }
    let f = d.path().join("notime.csv");
    std::fs::write(&f, "time,p_vent_psig\n0,1\n").unwrap();
    let r = run(&["convert", p(&f), p(&d.path().join("o.mcap"))]);
    assert!(
        r.stderr.contains("notime.csv:1: no `t_s` column"),
        "{}",
        r.stderr
    );
}

#[test]
fn foreign_mcap_is_refused() {
    let d = temp();
    let path = d.path().join("ros.mcap");
    common::one_message_mcap(
        &path,
        "ros2",
        ("std_msgs/Float64", "ros2msg"),
        "cdr",
        &[0u8; 12],
    );
    let r = run(&["convert", p(&path), p(&d.path().join("x.csv"))]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.contains("profile `ros2` is not `wip.telemetry`"),
        "{}",
        r.stderr
    );
}

#[test]
fn time_range_matches_between_formats() {
    let d = temp();
    let mcap = simulated_mcap(d.path(), "1000");
    let csv = d.path().join("all.csv");
    assert_eq!(run(&["convert", p(&mcap), p(&csv)]).code, 0);
    let a = d.path().join("a.csv");
    let b = d.path().join("b.csv");
    assert_eq!(
        run(&["convert", p(&mcap), p(&a), "--from", "0.25", "--to", "0.6"]).code,
        0
    );
    assert_eq!(
        run(&["convert", p(&csv), p(&b), "--from", "0.25", "--to", "0.6"]).code,
        0
    );
    let (ra, rb) = (read_csv(&a).rows, read_csv(&b).rows);
    assert_eq!(ra, rb);
    assert_eq!(ra.len(), 351, "0.250 s to 0.600 s at 1 kHz");
    assert_eq!(f64::from_bits(ra[0][0]), 0.25);
}

/// Time ranges are validated, and both formats agree on what they select: an absurd or empty
/// range is refused (usage, exit 2) or reported (no samples, exit 1, no output file); a valid one
/// gives the same rows from the CSV and from its MCAP twin.
#[test]
fn time_ranges_are_validated_and_formats_agree() {
    let d = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let run = |input: &str, out: &Path, range: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_wip"))
            .current_dir(&root)
            .args(["convert", input])
            .arg(out)
            .args(range)
            .arg("--quiet")
            .output()
            .unwrap()
    };
    for input in ["testdata/rock1k.csv", "testdata/rock1k.mcap"] {
        for (range, code, msg) in [
            (
                &["--from", "1e30"][..],
                2,
                "--from must be a finite time in seconds within ±9e9",
            ),
            (&["--from", "inf"][..], 2, "--from must be a finite time"),
            (&["--from", "9.3e9"][..], 2, "--from must be a finite time"),
            (&["--to=-1e30"][..], 2, "--to must be a finite time"),
            (&["--from", "nan"][..], 2, "--from must be a finite time"),
            (&["--to", "nan"][..], 2, "--to must be a finite time"),
            (
                &["--from", "5", "--to", "2"][..],
                2,
                "--from 5 is after --to 2",
            ),
            (
                &["--from", "1000", "--to", "2000"][..],
                1,
                "no samples between --from and --to",
            ),
        ] {
            let out = d.path().join("x.csv");
            let o = run(input, &out, range);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(code), "{input} {range:?}: {err}");
            assert!(err.contains(msg), "{input} {range:?}: {err}");
            assert!(!out.exists(), "{input} {range:?}: no output");
        }
    }
    let rows = |input: &str| {
        let out = d.path().join(format!("{}.csv", input.replace('/', "_")));
        assert!(run(input, &out, &["--from", "10", "--to", "10.01"])
            .status
            .success());
        std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let (a, b) = (rows("testdata/rock1k.csv"), rows("testdata/rock1k.mcap"));
    assert_eq!(a.len(), 1 + 11, "header and t = 10.000 .. 10.010 s");
    assert_eq!(a, b);
}
