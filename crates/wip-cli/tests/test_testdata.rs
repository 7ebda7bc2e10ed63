//! The committed synthetic logs are exactly what the current code makes (their provenance in
//! testdata/generate.sh), and the CSV and MCAP twins hold the same samples.

use std::path::{Path, PathBuf};

use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata")
}

#[test]
fn testdata_regenerates_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(root().join("generate.sh"), dir.path().join("generate.sh")).unwrap();
    let wip = std::path::PathBuf::from(env!("CARGO_BIN_EXE_wip"));
    let out = std::process::Command::new("bash")
        .arg(dir.path().join("generate.sh"))
        .env("WIP", &wip)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "lc50k.csv",
        "lc50k.csv.meta",
        "lc50k.mcap",
        "lc50k_truth.csv",
        "lc50k_truth.csv.meta",
        "rock1k.csv",
        "rock1k.csv.meta",
        "rock1k.mcap",
        "rock1k_truth.csv",
        "rock1k_truth.csv.meta",
    ] {
        let committed = std::fs::read(root().join(f)).unwrap();
        let fresh = std::fs::read(dir.path().join(f)).unwrap();
        assert!(committed == fresh, "testdata/{f} differs from what the code now makes: regenerate deliberately (testdata/README.md)");
        assert!(
            committed.len() < 5_000_000,
            "{f} is {} bytes",
            committed.len()
        );
    }
}

#[test]
fn csv_and_mcap_twins_hold_the_same_samples() {
    let dir = tempfile::tempdir().unwrap();
    for run in ["lc50k", "rock1k"] {
        let a = dir.path().join(format!("{run}_from_mcap.csv"));
        let out = Command::new(env!("CARGO_BIN_EXE_wip"))
            .args(["convert", "--quiet"])
            .arg(root().join(format!("{run}.mcap")))
            .arg(&a)
            .output()
            .unwrap();
        assert!(out.status.success());
        let data = |p: &Path| {
            std::fs::read_to_string(p)
                .unwrap()
                .lines()
                .filter(|l| !l.starts_with('#'))
                .map(String::from)
                .collect::<Vec<_>>()
        };
        assert_eq!(data(&a), data(&root().join(format!("{run}.csv"))), "{run}");
    }
}

#[test]
fn truth_tables_match_their_scenarios() {
    let read = |f: &str| -> Vec<Vec<String>> {
        std::fs::read_to_string(root().join(f))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .collect()
    };
    let lc = read("lc50k_truth.csv");
    assert_eq!(lc.len(), 6);
    assert!(lc
        .iter()
        .all(|r| r[8] == "false" && r[2].parse::<f64>().unwrap() > 0.0));
    let rock = read("rock1k_truth.csv");
    assert_eq!(rock.len(), 100);
    let abn = rock.iter().filter(|r| r[8] == "true").count();
    // 30 % abnormal per cycle: 100 draws give 30 ± 14 at 3 sigma.
    assert!((16..=44).contains(&abn), "{abn} abnormal");
}
