//! `wip analyze` end to end: determinism across threads and formats, goldens, the
//! piece split against the whole-array analysis, errors and exit codes.

use std::path::{Path, PathBuf};

use std::process::Command;

use wip_telemetry::table::CsvTable;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn wip() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wip"));
    c.current_dir(root());
    c
}

const OUTPUTS: [&str; 5] = [
    "strikes.csv",
    "strikes.parquet",
    "summary.json",
    "summary.csv",
    "summary.md",
];

fn analyze(args: &[&str], out: &Path) -> std::process::Output {
    wip()
        .arg("analyze")
        .args(args)
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap()
}

#[test]
fn threads_1_and_2_give_byte_identical_outputs() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("t1"), d.path().join("t2"));
    for (dir, n) in [(&a, "1"), (&b, "2")] {
        let o = analyze(
            &["--manifest", "testdata/campaign.toml", "--threads", n],
            dir,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in OUTPUTS {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(!x.is_empty());
        assert!(x == y, "{f} differs between --threads 1 and 2");
    }
}

/// The strike table without its `file` column.
fn strikes_without_file(dir: &Path) -> Vec<Vec<String>> {
    let t = CsvTable::read(&dir.join("strikes.csv")).unwrap();
    std::iter::once(t.columns)
        .chain(t.rows)
        .map(|mut c| {
            c.remove(1);
            c
        })
        .collect()
}

#[test]
fn csv_and_mcap_twins_give_identical_strike_tables() {
    let d = tempfile::tempdir().unwrap();
    for name in ["rock1k", "lc50k"] {
        let (a, b) = (
            d.path().join(format!("{name}c")),
            d.path().join(format!("{name}m")),
        );
        let csv = format!("testdata/{name}.csv");
        let mcap = format!("testdata/{name}.mcap");
        assert!(analyze(&[&csv, "--run-id", name], &a).status.success());
        assert!(analyze(&[&mcap, "--run-id", name], &b).status.success());
        let (x, y) = (strikes_without_file(&a), strikes_without_file(&b));
        assert!(x.len() > 6, "{name}: {} rows", x.len());
        assert_eq!(x, y, "{name}");
    }
}

/// The committed golden outputs of the campaign: `testdata/golden` with the paper's method,
/// `testdata/golden-default` with the default options. A change in any number fails this test;
/// to regenerate (a deliberate step, see testdata/README.md) run it with `WIP_REGEN_GOLDENS=1`.
#[test]
fn golden_outputs_of_the_campaign() {
    for (dir, args) in [
        ("testdata/golden", &["--method", "paper"][..]),
        ("testdata/golden-default", &[][..]),
    ] {
        let d = tempfile::tempdir().unwrap();
        let mut all = vec!["--manifest", "testdata/campaign.toml"];
        all.extend_from_slice(args);
        let o = analyze(&all, d.path());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let golden = root().join(dir);
        let regen = std::env::var_os("WIP_REGEN_GOLDENS").is_some();
        if regen {
            std::fs::create_dir_all(&golden).unwrap();
        }
        // The Parquet file is checked against the CSV instead (`parquet_matches_csv`): its bytes
        // follow the polars writer, not our numbers.
        for f in ["strikes.csv", "summary.json", "summary.csv", "summary.md"] {
            let got = std::fs::read_to_string(d.path().join(f)).unwrap();
            if regen {
                std::fs::write(golden.join(f), &got).unwrap();
                continue;
            }
            let want = std::fs::read_to_string(golden.join(f))
                .unwrap_or_else(|e| panic!("{dir}/{f}: {e}"));
            if got != want {
                let line = got
                    .lines()
                    .zip(want.lines())
                    .position(|(a, b)| a != b)
                    .unwrap_or(got.lines().count().min(want.lines().count()));
                panic!(
                    "{dir}/{f} differs from this build's output at line {}:\n  golden: {:?}\n  now:    {:?}\n(regenerate deliberately: WIP_REGEN_GOLDENS=1 cargo test -p wip-cli --test test_analyze golden)",
                    line + 1,
                    want.lines().nth(line),
                    got.lines().nth(line)
                );
            }
        }
    }
}

#[test]
fn parquet_matches_csv() {
    use polars::prelude::{ParquetReader, SerReader};
    let d = tempfile::tempdir().unwrap();
    assert!(analyze(&["--manifest", "testdata/campaign.toml"], d.path())
        .status
        .success());
    let f = std::fs::File::open(d.path().join("strikes.parquet")).unwrap();
    let df = ParquetReader::new(f).finish().unwrap();
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let CsvTable {
        columns: header,
        rows,
        ..
    } = CsvTable::read(&d.path().join("strikes.csv")).unwrap();
    assert_eq!(names, header);
    assert_eq!(df.height(), rows.len());
    let e = df.column("e_lint_j").unwrap().f64().unwrap();
    let class = df.column("class").unwrap().str().unwrap();
    for (i, r) in rows.iter().enumerate() {
        let want: Option<f64> = r[16].parse().ok();
        assert_eq!(e.get(i), want, "row {i}");
        assert_eq!(class.get(i), Some(r[11].as_str()));
    }
}

/// Read a wip CSV log through the library's conditioning: sample period, vent and hammer.
fn read_log(path: &Path) -> (f64, Vec<f64>, Vec<f64>) {
    let l = wip_analyze::condition::Log::read(path, &Default::default()).unwrap();
    (l.dt_s, l.pv_psig, l.ph_psig)
}

/// A log long enough for several pieces (1 kHz, 500 cycles, about 290 s = 3 pieces): the
/// parallel piece split gives exactly the whole-array library result.
#[test]
fn pieces_equal_the_whole_array_analysis() {
    use wip_analyze::config::AnalysisConfig;
    use wip_analyze::record::analyze_log;
    let d = tempfile::tempdir().unwrap();
    let log = d.path().join("long.csv");
    let o = wip()
        .args([
            "simulate",
            "--scenario",
            "rock",
            "--strikes",
            "500",
            "--seed",
            "5",
        ])
        .args(["--channels", "spec", "--out", log.to_str().unwrap()])
        .args(["--truth", d.path().join("truth.csv").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = d.path().join("out");
    let o = analyze(
        &[log.to_str().unwrap(), "--threads", "2", "--method", "paper"],
        &out,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The default (tracking, self-calibrated): two threads give what one gives.
    let (one, two) = (d.path().join("one"), d.path().join("two"));
    for (dir, threads) in [(&one, "1"), (&two, "2")] {
        let o = analyze(&[log.to_str().unwrap(), "--threads", threads], dir);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["strikes.csv", "summary.csv"] {
        assert_eq!(
            std::fs::read_to_string(one.join(f)).unwrap(),
            std::fs::read_to_string(two.join(f)).unwrap(),
            "{f}"
        );
    }
    let (dt, pv, ph) = read_log(&log);
    assert!(
        pv.len() > 2 * 131_072,
        "{} samples: not several pieces",
        pv.len()
    );
    let hammer = {
        let mut p = wip_model::Preset::Calibrated(wip_model::LcCase::A1).params();
        p.c2_kg_s = 1.75;
        wip_analyze::shoot::Hammer::from_params(&p).unwrap()
    };
    let (recs, totals) =
        analyze_log(&pv, &ph, None, dt, 0.0, &hammer, &AnalysisConfig::default()).unwrap();
    let rows = CsvTable::read(&out.join("strikes.csv")).unwrap().rows;
    assert_eq!(rows.len(), recs.len());
    assert!(recs.len() > 450, "{} strikes", recs.len());
    let opt = |s: &str| s.parse::<f64>().ok();
    for (r, row) in recs.iter().zip(&rows) {
        // t0 on the log's clock: the file's first sample is t = 0.
        assert_eq!(
            row[3].parse::<f64>().unwrap(),
            r.t0_s,
            "strike {}",
            r.strike
        );
        assert_eq!(opt(&row[15]), r.e_p_j, "strike {}", r.strike);
        assert_eq!(opt(&row[16]), r.e_lint_j, "strike {}", r.strike);
        assert_eq!(opt(&row[17]), r.e_lmax_j, "strike {}", r.strike);
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["runs"][0]["sum_all_lint_j"].as_f64().unwrap(),
        totals.sum_all_lint_j
    );
}

#[test]
fn a_bad_file_is_skipped_and_the_rest_is_complete() {
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("bad.csv");
    std::fs::write(
        &bad,
        "t_s,p_vent_psig,p_hammer_psig\n0.0,1,2\n0.001,abc,2\n",
    )
    .unwrap();
    let (good_dir, mixed_dir) = (d.path().join("good"), d.path().join("mixed"));
    let good = analyze(&["testdata/rock1k.csv", "--run-id", "r"], &good_dir);
    assert!(good.status.success());
    let mixed = analyze(
        &[
            "testdata/rock1k.csv",
            bad.to_str().unwrap(),
            "--run-id",
            "r",
        ],
        &mixed_dir,
    );
    assert_eq!(mixed.status.code(), Some(1));
    let err = String::from_utf8_lossy(&mixed.stderr);
    assert!(
        err.contains("bad.csv:3: column `p_vent_psig`: `abc` is not a number")
            && err.contains("file skipped"),
        "{err}"
    );
    for f in ["strikes.csv", "summary.csv", "summary.md"] {
        assert_eq!(
            std::fs::read(good_dir.join(f)).unwrap(),
            std::fs::read(mixed_dir.join(f)).unwrap(),
            "{f}: the good file's results are complete and unchanged"
        );
    }
    // summary.json's provenance lists the inputs, the bad file too; its runs are unchanged.
    let runs = |d: &Path| {
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap();
        v["runs"].clone()
    };
    assert_eq!(runs(&good_dir), runs(&mixed_dir));
    // A manifest glob that matches nothing: that run reports it, the other runs are complete.
    let m = d.path().join("m.toml");
    let rock = root().join("testdata/rock1k.csv");
    std::fs::write(
        &m,
        format!(
            "[[run]]\nid = \"gone\"\nfiles = [\"nothing_*.mcap\"]\n\n[[run]]\nid = \"r\"\nfiles = [{:?}]\n",
            rock.display().to_string()
        ),
    )
    .unwrap();
    let o = analyze(&["--manifest", m.to_str().unwrap()], &d.path().join("m"));
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("run `gone`: no file matches"));
    let s = std::fs::read_to_string(d.path().join("m/summary.csv")).unwrap();
    assert!(s.lines().nth(2).unwrap().starts_with("r,"), "{s}");
}

#[test]
fn usage_errors_exit_2() {
    let d = tempfile::tempdir().unwrap();
    for args in [
        vec![],
        vec![
            "testdata/rock1k.csv",
            "--manifest",
            "testdata/campaign.toml",
        ],
        vec!["testdata/rock1k.csv", "--norm", "window:soon"],
        vec!["testdata/rock1k.csv", "--threads", "0"],
    ] {
        let o = analyze(&args, d.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}");
    }
    let o = wip().args(["analyze", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    for opt in [
        "--manifest",
        "--out",
        "--run-id",
        "--bit-od",
        "--depth",
        "--po",
        "--threads",
        "--norm",
        "--quiet",
        "Examples:",
    ] {
        assert!(help.contains(opt), "help lacks {opt}");
    }
}

#[test]
fn without_bit_and_depth_energies_still_come_and_mse_is_explained() {
    let d = tempfile::tempdir().unwrap();
    let o = analyze(&["testdata/lc50k.mcap"], d.path());
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("MSE needs the bit OD and the drilled depth")
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("summary.json")).unwrap())
            .unwrap();
    let r = &v["runs"][0];
    assert_eq!(r["run_id"], "lc50k");
    assert!(r["mse_lint_mj_m3"].is_null() && r["sum_norm_j"].as_f64().unwrap() > 50.0);
    // With them, MSE = sum / (pi/4 OD^2 H_d).
    let o = analyze(
        &[
            "testdata/lc50k.mcap",
            "--bit-od",
            "1.41in",
            "--depth",
            "10mm",
            "--po",
            "100",
        ],
        &d.path().join("b"),
    );
    assert!(o.status.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("b/summary.json")).unwrap())
            .unwrap();
    let r = &v["runs"][0];
    let area = std::f64::consts::PI / 4.0 * (1.41f64 * 0.0254).powi(2);
    let want = r["sum_all_lint_j"].as_f64().unwrap() / (area * 0.010) * 1e-6;
    assert!((r["mse_lint_mj_m3"].as_f64().unwrap() - want).abs() < 1e-9 * want);
    assert_eq!(r["target_po_psig"].as_f64(), Some(100.0));
}

#[test]
fn calibrate_fits_c2_on_the_load_cell_log() {
    let o = wip()
        .args(["calibrate", "testdata/lc50k.mcap", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // With p_e = p_atm the fit reads the model's exhaust back-pressure as friction: 2.28 kg/s
    // against the generating 1.75 (docs/fidelity.md); the table's rows exist.
    let c2 = v["c2_kg_s"].as_f64().unwrap();
    assert!(c2 > 1.75 && c2 < 2.8, "{c2}");
    assert_eq!(v["n_fit"], 6);
    assert!(v["delta_t_h_s"]["max"].as_f64().unwrap().abs() < 1e-4);
    assert!(v["delta_ydot_mps"]["mean"].as_f64().unwrap().abs() < 1e-6);
    let d = tempfile::tempdir().unwrap();
    let no_lc = d.path().join("no_lc.csv");
    let rows: String = (0..100)
        .map(|i| format!("{},90.0,0.5\n", i as f64 * 1e-3))
        .collect();
    std::fs::write(&no_lc, format!("t_s,p_vent_psig,p_hammer_psig\n{rows}")).unwrap();
    let o = wip()
        .args(["calibrate", no_lc.to_str().unwrap(), "--from", "load-cell"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no load-cell channel"));
    // Without a load cell, the returns; a tenth of a second has none to fit: said, exit 1.
    let o = wip()
        .args(["calibrate", no_lc.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no fit"));
}

/// On a 1 kHz rock log the load cell cannot constrain c2 (the fit runs to its bound: exit 1, with
/// the reason), and the default fits c2 and the hammer gauge from the returns, as `wip analyze`
/// does.
#[test]
fn calibrate_fits_c2_from_the_returns_of_a_rock_log() {
    let o = wip()
        .args(["calibrate", "testdata/rock1k.csv", "--from", "load-cell"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("a bound, not a fit") && err.contains("--from returns"),
        "{err}"
    );
    let o = wip()
        .args(["calibrate", "testdata/rock1k.csv", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["from"], "returns");
    let fit = &v["files"][0]["fit"];
    // The log was generated with c2 = 1.75 kg/s and exact gauges.
    let c2 = fit["c2_kg_s"]["value"].as_f64().unwrap();
    assert!((c2 - 1.75).abs() < 0.15 * 1.75, "{c2}");
    assert!(fit["hammer_zero_psi"]["value"].as_f64().unwrap().abs() < 0.05);
    let d = tempfile::tempdir().unwrap();
    let a = analyze(&["testdata/rock1k.csv"], d.path());
    assert!(a.status.success());
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("summary.json")).unwrap()).unwrap();
    // The run's c2 is its files' (one here), averaged: equal to rounding.
    let run_c2 = s["runs"][0]["c2_kg_s"].as_f64().unwrap();
    assert!(
        (run_c2 - c2).abs() < 1e-12,
        "{run_c2} {c2}: the fit wip analyze applies"
    );
}

/// The trailing-window normalisation through the CLI's pieces: thread-independent, and on the
/// rock log the same strikes as the global one (as the library's test finds on whole arrays).
#[test]
fn trailing_window_normalisation() {
    let d = tempfile::tempdir().unwrap();
    let mut tables = Vec::new();
    for (n, norm) in [("1", "window:30s"), ("2", "window:30s"), ("2", "global")] {
        let out = d.path().join(format!("{n}{norm}").replace(':', "_"));
        let o = analyze(
            &["testdata/rock1k.csv", "--threads", n, "--norm", norm],
            &out,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        tables.push(std::fs::read_to_string(out.join("strikes.csv")).unwrap());
    }
    assert_eq!(tables[0], tables[1]);
    assert_eq!(tables[1], tables[2]);
}

/// The same file twice in a run (on the command line, or through two globs and a second path
/// to it) is analysed once, with a warning: the run's totals are those of the file alone.
#[test]
fn a_file_listed_twice_counts_once() {
    let d = tempfile::tempdir().unwrap();
    let once = d.path().join("once");
    assert!(analyze(&["testdata/rock1k.csv"], &once).status.success());
    let twice = d.path().join("twice");
    let o = analyze(
        &[
            "testdata/rock1k.csv",
            "testdata/../testdata/rock1k.csv",
            "testdata/rock1k.csv",
        ],
        &twice,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("wip: warning: run `rock1k`: `testdata/../testdata/rock1k.csv` is the same file as `testdata/rock1k.csv`; it is analysed once"),
        "{err}"
    );
    let n = |dir: &Path| {
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
        (
            v["runs"][0]["n_total"].as_u64(),
            v["runs"][0]["sum_all_lint_j"].as_f64(),
        )
    };
    assert_eq!(n(&once), n(&twice));
    assert_eq!(n(&once).0, Some(100));
    // A hard link and a symbolic link are the same file too (made beside a copy, so that the
    // hard link is on the copy's file system).
    #[cfg(unix)]
    {
        let copy = d.path().join("rock.csv");
        std::fs::copy(root().join("testdata/rock1k.csv"), &copy).unwrap();
        let hard = d.path().join("hard.csv");
        let soft = d.path().join("soft.csv");
        std::fs::hard_link(&copy, &hard).unwrap();
        std::os::unix::fs::symlink(&copy, &soft).unwrap();
        let links = d.path().join("links");
        let o = analyze(
            &[
                copy.to_str().unwrap(),
                hard.to_str().unwrap(),
                soft.to_str().unwrap(),
            ],
            &links,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let err = String::from_utf8_lossy(&o.stderr);
        let same = format!("is the same file as `{}`", copy.display());
        assert_eq!(err.matches(&same).count(), 2, "{err}");
        assert_eq!(n(&once), n(&links));
    }
}

/// `--method tracking`: recorded in the provenance, the same strikes from the CSV and MCAP twins
/// and for any thread count, and on the committed rock log every nominal cycle of the generator
/// a normal strike (the paper's method calls 11 of them abnormal).
#[test]
fn method_tracking_is_selectable_recorded_and_deterministic() {
    let d = tempfile::tempdir().unwrap();
    let mut tables = vec![];
    for (i, (file, threads)) in [("testdata/rock1k.csv", "1"), ("testdata/rock1k.mcap", "2")]
        .into_iter()
        .enumerate()
    {
        let out = d.path().join(format!("o{i}"));
        let o = analyze(
            &[
                file,
                "--method",
                "tracking",
                "--run-id",
                "rock1k",
                "--threads",
                threads,
            ],
            &out,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["provenance"]["settings"]["method"], "tracking");
        tables.push(strikes_without_file(&out));
    }
    assert_eq!(tables[0], tables[1]);
    let out = d.path().join("o0");
    let t = CsvTable::read(&out.join("strikes.csv")).unwrap();
    let class = t.strs("class").unwrap();
    let t0 = t.f64s("t0_s").unwrap();
    let truth = CsvTable::read(&root().join("testdata/rock1k_truth.csv")).unwrap();
    let (tt0, abn) = (truth.f64s("t0_s").unwrap(), truth.strs("abnormal").unwrap());
    let nominal: Vec<f64> = tt0
        .iter()
        .zip(&abn)
        .filter(|(_, a)| **a == "false")
        .map(|(t, _)| t.unwrap())
        .collect();
    let normal_nominal = nominal
        .iter()
        .filter(|&&tn| {
            t0.iter()
                .zip(&class)
                .any(|(t, c)| (t.unwrap() - tn).abs() <= 15e-3 && *c == "normal")
        })
        .count();
    assert_eq!(
        normal_nominal,
        nominal.len(),
        "of {} nominal",
        nominal.len()
    );
}
