//! Figures: every figure from `testdata/` and from the model is rendered, and each file
//! is checked to be a valid image of the right size with non-trivial content.

use std::path::{Path, PathBuf};

use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A PNG of 1200 x 800 with real content: at least 2 % of its pixels not white and at least
/// 6 distinct colours (axes, text, and the signals' colours).
fn check_png(p: &Path) {
    let dec = png::Decoder::new(std::fs::File::open(p).unwrap());
    let mut r = dec
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1200, 800), "{}", p.display());
    let bpp = info.color_type.samples();
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(bpp).collect();
    let inked = px.iter().filter(|c| c[..3] != [255, 255, 255]).count();
    let colours: std::collections::HashSet<&[u8]> = px.iter().copied().collect();
    assert!(
        inked * 50 > px.len() && colours.len() >= 6,
        "{}: {inked} of {} pixels inked, {} colours",
        p.display(),
        px.len(),
        colours.len()
    );
}

fn check_svg(p: &Path) {
    let s = std::fs::read_to_string(p).unwrap();
    assert!(
        s.contains("<svg") && s.trim_end().ends_with("</svg>"),
        "{}",
        p.display()
    );
    assert!(
        s.contains(r#"width="1200""#) && s.contains(r#"height="800""#),
        "{}",
        p.display()
    );
    let elements =
        s.matches("<polyline").count() + s.matches("<rect").count() + s.matches("<circle").count();
    assert!(
        elements >= 5 && s.matches("<text").count() >= 5,
        "{}: {elements} shapes",
        p.display()
    );
}

fn check_pair(dir: &Path, stem: &str) {
    check_png(&dir.join(format!("{stem}.png")));
    check_svg(&dir.join(format!("{stem}.svg")));
}

#[test]
fn analysis_figures_from_testdata() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(root())
        .args([
            "analyze",
            "--manifest",
            "testdata/campaign.toml",
            // The paper's method: its rock log has abnormal strikes, whose figure is drawn too.
            "--method",
            "paper",
            "--plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plots = out.join("plots");
    let mut expected = vec!["mse_vs_ucs".to_string()];
    for run in ["lc50k", "rock1k"] {
        for f in [
            "overview",
            "strike_normal",
            "energy",
            "parameters",
            "lc_strike_time",
            "lc_energy",
        ] {
            expected.push(format!("{run}_{f}"));
        }
    }
    expected.push("rock1k_strike_abnormal".into());
    for stem in &expected {
        check_pair(&plots, stem);
    }
    let mut found: Vec<String> = std::fs::read_dir(&plots)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    found.sort();
    assert_eq!(found.len(), 2 * expected.len(), "{found:?}");
    // `wip plot DIR` on the same outputs draws the same pictures.
    let before = std::fs::read(plots.join("rock1k_overview.png")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(root())
        .arg("plot")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).lines().count(),
        2 * expected.len()
    );
    assert_eq!(
        std::fs::read(plots.join("rock1k_overview.png")).unwrap(),
        before
    );
}

#[test]
fn model_figures() {
    let d = tempfile::tempdir().unwrap();
    for args in [
        vec!["simulate", "--preset", "calibrated-1a"],
        vec!["simulate", "--sweep", "p_o_psig=30:100:10"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_wip"))
            .args(&args)
            .arg("--plot")
            .arg(d.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    check_pair(d.path(), "strike_traces");
    check_pair(d.path(), "sweep_fits");
    // A two-axis sweep has no log-log figure.
    let o = Command::new(env!("CARGO_BIN_EXE_wip"))
        .args([
            "simulate",
            "--sweep",
            "p_o_psig=50:100:50",
            "--sweep",
            "y0_mm=10:20:10",
            "--plot",
        ])
        .arg(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plot draws one-parameter sweeps"));
}
