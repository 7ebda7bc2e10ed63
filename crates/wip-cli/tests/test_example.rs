//! The library is the whole pipeline: its `analyze_file` example (`wip analyze`'s default,
//! `AnalysisConfig::calibrated_tracking()`) prints exactly the strike table that
//! `wip analyze FILE` writes.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The example's binary, built by `cargo test --workspace` (cargo builds every example of the
/// workspace before it runs the tests).
fn example() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let debug = exe.parent().and_then(Path::parent).unwrap();
    let p = debug.join("examples/analyze_file");
    assert!(
        p.exists(),
        "{} is missing: build it with `cargo test --workspace` or `cargo build --example analyze_file`",
        p.display()
    );
    p
}

#[test]
fn example_prints_the_strike_table_of_wip_analyze() {
    for log in ["testdata/rock1k.mcap", "testdata/lc50k.csv"] {
        let ex = Command::new(example())
            .arg(log)
            .current_dir(root())
            .output()
            .unwrap();
        assert!(
            ex.status.success(),
            "{}",
            String::from_utf8_lossy(&ex.stderr)
        );
        let d = tempfile::tempdir().unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_wip"))
            .args(["analyze", log, "--quiet", "--out"])
            .arg(d.path())
            .current_dir(root())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let table = std::fs::read(d.path().join("strikes.csv")).unwrap();
        assert!(table.len() > 1000, "{log}: a real table");
        assert_eq!(
            String::from_utf8_lossy(&ex.stdout),
            String::from_utf8_lossy(&table),
            "{log}"
        );
    }
}
