//! `wip mse`: the paper's MSE arithmetic from the command line, units at the edge.

use std::process::Command;

#[test]
fn paper_rows_from_the_command_line() {
    // tab:rockExperiment_results_mean: 2a (L_int) and 3a (L_max).
    for (e, depth, od, want) in [
        ("5560", "58.3mm", "1.41in", 94.7),
        ("13700", "0.038m", "35.814mm", 357.9),
        ("13700", "3.8e-2m", "3.5814e1mm", 357.9),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_wip"))
            .args([
                "mse",
                "--energy-j",
                e,
                "--depth",
                depth,
                "--bit-od",
                od,
                "--json",
            ])
            .output()
            .unwrap();
        assert!(out.status.success());
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let mse = v["mse_mj_m3"].as_f64().unwrap();
        assert!((mse - want).abs() <= 0.1, "{e} J: {mse}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_wip"))
        .args(["mse", "--energy-j", "1", "--depth=-2mm", "--bit-od", "1in"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).lines().next(),
        Some("error: invalid value '-2mm' for '--depth <LENGTH>': `-2mm`: a length must be finite and positive")
    );
}
