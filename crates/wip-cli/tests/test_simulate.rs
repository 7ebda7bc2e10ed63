//! `wip simulate` end to end: JSON contracts, files written, errors and exit codes.

use serde_json::Value;
use std::process::Command;

fn wip() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wip"))
}

fn json_of(args: &[&str]) -> Value {
    let out = wip().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        args,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn single_strike_json_contract() {
    let v = json_of(&["simulate", "--po", "100", "--json"]);
    for key in [
        "preset",
        "po_psig",
        "t_h_s",
        "e_strike_j",
        "v_strike_mps",
        "p_h_peak_psig",
        "rhs_evals",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["preset"], "ideal");
    let t_h = v["t_h_s"].as_f64().unwrap();
    assert!((t_h - 8.8e-3).abs() < 0.03 * 8.8e-3, "t_h {t_h}");
    let e = v["e_strike_j"].as_f64().unwrap();
    let vel = v["v_strike_mps"].as_f64().unwrap();
    assert!((e - 0.5 * 0.143 * vel * vel).abs() < 1e-9);
}

#[test]
fn reproduce_json_all_within() {
    let v = json_of(&["simulate", "--reproduce", "--json"]);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 17);
    for r in rows {
        for key in [
            "case",
            "quantity",
            "po_psig",
            "paper",
            "ours",
            "tolerance_pct",
            "within",
        ] {
            assert!(r.get(key).is_some(), "missing {key}");
        }
        assert_eq!(r["within"], true, "{r}");
    }
    // The readable table says so too and exits 0.
    let out = wip().args(["simulate", "--reproduce"]).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("17 of 17 rows within tolerance"));
}

#[test]
fn sweep_json_and_exponents() {
    let v = json_of(&[
        "simulate",
        "--sweep",
        "p_o_psig=30:100:5",
        "--json",
        "--threads",
        "2",
    ]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 15);
    assert_eq!(rows[0]["p_o_psig"], 30.0);
    let b_t = v["t_h_exponent"].as_f64().unwrap();
    let b_e = v["e_exponent"].as_f64().unwrap();
    assert!(
        (b_t + 0.51).abs() < 0.05 && (b_e - 1.17).abs() < 0.15,
        "{b_t} {b_e}"
    );
    // Same rows whatever the thread count.
    let v1 = json_of(&[
        "simulate",
        "--sweep",
        "p_o_psig=30:100:5",
        "--json",
        "--threads",
        "1",
    ]);
    assert_eq!(v, v1);
    // A grid has no exponents.
    let g = json_of(&[
        "simulate",
        "--sweep",
        "po=60:100:40",
        "--sweep",
        "c2_kg_s=0:1.75:1.75",
        "--json",
    ]);
    assert_eq!(g["rows"].as_array().unwrap().len(), 4);
    assert!(g["t_h_exponent"].is_null());
}

#[test]
fn strikes_write_telemetry_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.csv");
    let run = dir.path().join("run.csv");
    let v = json_of(&[
        "simulate",
        "--preset",
        "ideal",
        "--strikes",
        "3",
        "--rate",
        "1000",
        "--truth",
        truth.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["strikes"], 3);
    let read = |p: &std::path::Path| -> (Vec<String>, Vec<Vec<String>>) {
        let text = std::fs::read_to_string(p).unwrap();
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let header = lines.next().unwrap().split(',').map(String::from).collect();
        (
            header,
            lines
                .map(|l| l.split(',').map(String::from).collect())
                .collect(),
        )
    };
    let (th, trows) = read(&truth);
    assert_eq!(
        th,
        [
            "strike",
            "t0_s",
            "t_h_s",
            "e_strike_j",
            "y0_m",
            "l_int_m",
            "t_close_s",
            "pv_t0_psig",
            "abnormal"
        ]
    );
    assert_eq!(trows.len(), 3);
    // The first strike is the single strike, to the bit.
    let single = json_of(&["simulate", "--preset", "ideal", "--json"]);
    assert_eq!(
        trows[0][3].parse::<f64>().unwrap(),
        single["e_strike_j"].as_f64().unwrap()
    );
    for r in &trows {
        assert!(r[2].parse::<f64>().unwrap() > 0.0, "t_h after t0");
        assert_eq!(r[8], "false");
    }
    let (rh, rrows) = read(&run);
    assert_eq!(
        &rh[..4],
        ["t_s", "p_vent_psig", "p_hammer_psig", "f_load_n"]
    );
    assert_eq!(&rh[4..8], ["y_m", "ydot_mps", "p_exhaust_psig", "t_h_k"]);
    let t_end = v["t_end_s"].as_f64().unwrap();
    assert_eq!(rrows.len() as f64, (t_end * 1000.0).floor() + 1.0);
    assert_eq!(v["samples"].as_u64().unwrap() as usize, rrows.len());
    // The vent starts at the opening pressure.
    assert!((rrows[0][1].parse::<f64>().unwrap() - 100.0).abs() < 1e-9);
    // Seeded scatter: the same seed reproduces the truth, another seed changes it.
    let again = dir.path().join("again.csv");
    let other = dir.path().join("other.csv");
    for (path, seed) in [(&truth, "5"), (&again, "5"), (&other, "6")] {
        let out = wip()
            .args([
                "simulate",
                "--strikes",
                "3",
                "--po-scatter-psi",
                "4",
                "--seed",
                seed,
                "--truth",
                path.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(out.status.success());
    }
    assert_eq!(
        std::fs::read(&truth).unwrap(),
        std::fs::read(&again).unwrap()
    );
    assert_ne!(read(&truth).1, read(&other).1);
}

#[test]
fn params_file_and_set_compose() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("p.toml");
    std::fs::write(&f, "c2_kg_s = 1.75\n[gas]\ngamma = 1.4\n").unwrap();
    let with_file = json_of(&["simulate", "--params", f.to_str().unwrap(), "--json"]);
    let with_set = json_of(&["simulate", "--set", "c2_kg_s=1.75", "--json"]);
    assert_eq!(with_file["e_strike_j"], with_set["e_strike_j"]);
    let base = json_of(&["simulate", "--json"]);
    assert!(
        with_set["e_strike_j"].as_f64() < base["e_strike_j"].as_f64(),
        "friction costs energy"
    );
    let fl = json_of(&["simulate", "--energy", "first-law", "--json"]);
    assert_eq!(fl["energy"], "first-law");
}

#[test]
fn errors_are_clear_and_exit_codes_distinct() {
    let cases: [(&[&str], &str); 8] = [
        (&["simulate", "--scenario", "rock"], "go with --strikes"),
        (
            &[
                "simulate",
                "--strikes",
                "2",
                "--truth",
                "t.csv",
                "--abnormal",
                "2",
            ],
            "--abnormal 2: a share between 0 and 1",
        ),
        (
            &["simulate", "--set", "bogus=1"],
            "unknown parameter `bogus`",
        ),
        (&["simulate", "--set", "m_h_kg=-1"], "m_h_kg"),
        (&["simulate", "--sweep", "po=1:2"], "START:STOP:STEP"),
        (&["simulate", "--strikes", "2"], "give at least one"),
        (
            &["simulate", "--params", "/nonexistent/p.toml"],
            "/nonexistent/p.toml",
        ),
        (
            &["simulate", "--out", "trace.txt"],
            "unknown output format (use .csv, .mcap or .parquet)",
        ),
    ];
    for (args, needle) in cases {
        let out = wip().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let out = wip().args(["simulate", "--no-such-flag"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "usage errors exit 2");
}

/// clap refuses flags that mix modes, or that the chosen mode would ignore: a usage error
/// (exit 2) that names both flags, before anything runs.
#[test]
fn conflicting_flags_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], [&str; 2]); 8] = [
        (
            &["--reproduce", "--sweep", "p_o_psig=30:100:5"],
            ["--reproduce", "--sweep"],
        ),
        (
            &[
                "--strikes",
                "3",
                "--truth",
                "t.csv",
                "--sweep",
                "po=30:100:5",
            ],
            ["--strikes", "--sweep"],
        ),
        (
            &["--reproduce", "--strikes", "3"],
            ["--reproduce", "--strikes"],
        ),
        (&["--reproduce", "--po", "80"], ["--reproduce", "--po"]),
        (
            &["--sweep", "p_o_psig=30:100:5", "--rate", "1000"],
            ["--sweep", "--rate"],
        ),
        (&["--threads", "2"], ["--threads", "--sweep"]),
        (
            &["--strikes", "3", "--truth", "t.csv", "--plot", "figs"],
            ["--strikes", "--plot"],
        ),
        (
            &["--seed", "5", "--sweep", "p_o_psig=30:100:5"],
            ["--seed", "--sweep"],
        ),
    ];
    for (args, flags) in cases {
        let out = wip()
            .current_dir(dir.path())
            .arg("simulate")
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        for flag in flags {
            assert!(err.contains(flag), "{args:?}: {err}");
        }
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing ran"
    );
}

/// `wip ... | head`: a closed pipe ends `wip` quietly, never with a panic.
#[test]
fn closed_pipe_is_not_a_panic() {
    use std::io::Read;
    use std::process::{Command as Std, Stdio};
    // 200 reports of about 700 bytes: far more than a pipe buffer holds, so the writes after
    // the reader has gone fail with EPIPE.
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/rock1k.mcap");
    let mut child = Std::new(std::path::PathBuf::from(env!("CARGO_BIN_EXE_wip")))
        .arg("inspect")
        .args(std::iter::repeat_n(&file, 200))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut first = [0u8; 16];
    out.read_exact(&mut first).unwrap();
    drop(out);
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
}
