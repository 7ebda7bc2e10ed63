//! `wip compare` and `wip analyze --baseline` end to end: the committed campaign analysed once,
//! copied, and the copy edited (summary.json with serde_json, strikes.csv line by line) to move
//! things within and beyond their tolerances. Exit codes, the table, the Markdown and the JUnit
//! files (parsed with roxmltree and checked against the layout of tests/data/junit.xsd; the
//! schema validation proper is tests/interop/junit_check.py).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn wip() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wip"));
    c.current_dir(root());
    c
}

/// The campaign analysed once per test run.
fn campaign() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("compare-campaign");
        let o = wip()
            .args([
                "analyze",
                "--manifest",
                "testdata/campaign.toml",
                "--method",
                "paper",
                "--quiet",
                "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o.stderr));
        dir
    })
}

/// A copy of the analysed campaign in `d/name`.
fn copy(d: &Path, name: &str) -> PathBuf {
    let to = d.join(name);
    std::fs::create_dir_all(&to).unwrap();
    for f in ["summary.json", "strikes.csv"] {
        std::fs::copy(campaign().join(f), to.join(f)).unwrap();
    }
    to
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Edit the runs of `dir/summary.json`.
fn edit_runs(dir: &Path, f: impl FnOnce(&mut Vec<serde_json::Value>)) {
    let p = dir.join("summary.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(doc["runs"].as_array_mut().unwrap());
    std::fs::write(&p, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
}

/// A number of one run.
fn field(dir: &Path, run: &str, name: &str) -> f64 {
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let runs = doc["runs"].as_array().unwrap();
    let r = runs.iter().find(|r| r["run_id"] == run).unwrap();
    r[name].as_f64().unwrap()
}

/// As the table shows a value between 1e-3 and 1e6: 6 significant digits, no trailing zeros.
fn six(x: f64) -> String {
    let decimals = (5 - x.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn run_mut<'a>(runs: &'a mut [serde_json::Value], id: &str) -> &'a mut serde_json::Value {
    runs.iter_mut().find(|r| r["run_id"] == id).unwrap()
}

/// Scale a number of one run.
fn scale(dir: &Path, run: &str, field: &str, k: f64) {
    edit_runs(dir, |runs| {
        let v = &mut run_mut(runs, run)[field];
        *v = serde_json::json!(v.as_f64().unwrap() * k);
    });
}

/// The strike table as header and rows of cells (our CSV has no quoted cells).
fn strikes(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let t = std::fs::read_to_string(dir.join("strikes.csv")).unwrap();
    assert!(!t.contains('"'));
    let mut lines = t
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect());
    (lines.next().unwrap(), lines.collect())
}

fn write_strikes(dir: &Path, header: &[String], rows: &[Vec<String>]) {
    let mut t = header.join(",") + "\n";
    for r in rows {
        t.push_str(&(r.join(",") + "\n"));
    }
    std::fs::write(dir.join("strikes.csv"), t).unwrap();
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|c| c == name).unwrap()
}

fn compare(base: &Path, new: &Path, extra: &[&str]) -> Output {
    wip()
        .arg("compare")
        .arg(base)
        .arg(new)
        .args(extra)
        .output()
        .unwrap()
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap()
}

/// The JUnit file parsed, checked against the layout of tests/data/junit.xsd (elements,
/// required attributes, counts as integers that agree with the test cases), and its failures
/// as (suite, test case, message).
fn junit_failures(path: &Path) -> Vec<(String, String, String)> {
    let xml = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap_or_else(|e| panic!("{e}\n{xml}"));
    let top = doc.root_element();
    assert_eq!(top.tag_name().name(), "testsuites");
    let int = |n: roxmltree::Node, a: &str| -> usize {
        n.attribute(a)
            .unwrap_or_else(|| panic!("<{}> without {a}", n.tag_name().name()))
            .parse()
            .unwrap()
    };
    let mut out = Vec::new();
    let (mut all_tests, mut all_failed) = (0, 0);
    for suite in top.children().filter(|n| n.is_element()) {
        assert_eq!(suite.tag_name().name(), "testsuite");
        let name = suite.attribute("name").expect("testsuite name");
        assert_eq!(int(suite, "errors"), 0);
        let (mut tests, mut failed) = (0, 0);
        for case in suite.children().filter(|n| n.is_element()) {
            match case.tag_name().name() {
                "properties" => {
                    for p in case.children().filter(|n| n.is_element()) {
                        assert_eq!(p.tag_name().name(), "property");
                        assert!(p.attribute("name").is_some() && p.attribute("value").is_some());
                    }
                    continue;
                }
                "testcase" => {}
                other => panic!("<{other}> in a testsuite"),
            }
            tests += 1;
            let cname = case.attribute("name").expect("testcase name");
            let fails: Vec<_> = case.children().filter(|n| n.is_element()).collect();
            for f in &fails {
                assert_eq!(f.tag_name().name(), "failure");
                let m = f.attribute("message").expect("failure message");
                out.push((name.to_string(), cname.to_string(), m.to_string()));
            }
            failed += usize::from(!fails.is_empty());
        }
        assert_eq!(
            (int(suite, "tests"), int(suite, "failures")),
            (tests, failed)
        );
        all_tests += tests;
        all_failed += failed;
    }
    assert_eq!(
        (int(top, "tests"), int(top, "failures")),
        (all_tests, all_failed)
    );
    out
}

#[test]
fn identical_outputs_exit_0_and_print_nothing() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    let (junit, md) = (d.path().join("junit.xml"), d.path().join("compare.md"));
    let o = compare(
        campaign(),
        &new,
        &[
            "--junit",
            junit.to_str().unwrap(),
            "--markdown",
            md.to_str().unwrap(),
        ],
    );
    assert_eq!(code(&o), 0, "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout), "");
    assert!(text(&o.stderr).contains("all within tolerance"));
    assert!(junit_failures(&junit).is_empty());
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let suites: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("testsuite"))
        .map(|n| n.attribute("name").unwrap())
        .collect();
    assert_eq!(suites, ["lc50k", "rock1k"]);
    let cases = doc
        .descendants()
        .filter(|n| n.has_tag_name("testcase"))
        .count();
    assert_eq!(cases, 18, "9 field groups per run");
    let md = std::fs::read_to_string(&md).unwrap();
    assert!(md.contains("all within tolerance"), "{md}");
    assert!(!md.contains("| run |"), "no table when clean: {md}");
    // The committed goldens are this build's outputs too.
    let o = compare(&root().join("testdata/golden"), campaign(), &["--quiet"]);
    assert_eq!(code(&o), 0, "{}{}", text(&o.stdout), text(&o.stderr));
    assert_eq!(
        (text(&o.stdout), text(&o.stderr)),
        (String::new(), String::new())
    );
}

#[test]
fn a_field_beyond_tolerance_is_reported_with_both_values() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    let before = field(campaign(), "rock1k", "e_p_j_mean");
    scale(&new, "rock1k", "e_p_j_mean", 1.03);
    let (b, n) = (six(before), six(field(&new, "rock1k", "e_p_j_mean")));
    let (junit, md) = (d.path().join("j.xml"), d.path().join("c.md"));
    let o = compare(
        campaign(),
        &new,
        &[
            "--junit",
            junit.to_str().unwrap(),
            "--markdown",
            md.to_str().unwrap(),
        ],
    );
    assert_eq!(code(&o), 3, "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let row = out
        .lines()
        .find(|l| l.contains("e_p_j_mean"))
        .unwrap_or_else(|| panic!("{out}"));
    for want in [
        "rock1k",
        &format!("{b} J"),
        &format!("{n} J"),
        "+3.00 %",
        "1 %",
    ] {
        assert!(row.contains(want), "{want} in {row}");
    }
    assert_eq!(out.lines().count(), 2, "header and one row: {out}");
    assert!(out.starts_with("run "), "{out}");
    let f = junit_failures(&junit);
    assert_eq!(f.len(), 1, "{f:?}");
    assert_eq!((f[0].0.as_str(), f[0].1.as_str()), ("rock1k", "energies"));
    assert!(f[0]
        .2
        .starts_with(&format!("e_p_j_mean: baseline {b} J, new {n} J")));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains(&format!("{before:?}")),
        "full precision in the failure text"
    );
    let md = std::fs::read_to_string(&md).unwrap();
    assert!(
        md.contains(&format!("| rock1k | `e_p_j_mean` | {b} J | {n} J |")),
        "{md}"
    );
}

#[test]
fn within_tolerance_and_overrides() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    scale(&new, "rock1k", "e_p_j_mean", 1.005);
    scale(&new, "rock1k", "mse_lint_mj_m3", 1.015); // MSE: 2 %
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 0, "{}", text(&o.stdout));
    assert_eq!(text(&o.stdout), "");
    let o = compare(campaign(), &new, &["--tol", "e_p_j_mean=0.1%"]);
    assert_eq!(code(&o), 3);
    assert!(text(&o.stdout).contains("0.1 %"), "{}", text(&o.stdout));
    scale(&new, "rock1k", "e_p_j_mean", 1.03 / 1.005);
    assert_eq!(code(&compare(campaign(), &new, &[])), 3);
    let o = compare(campaign(), &new, &["--tol", "e_p_j_mean=5%"]);
    assert_eq!(code(&o), 0, "{}", text(&o.stdout));
    let o = compare(campaign(), &new, &["--tol", "e_p_j_mean=0.5J"]);
    assert_eq!(code(&o), 0, "absolute, 0.32 J moved: {}", text(&o.stdout));
    let o = compare(campaign(), &new, &["--tol", "e_p_j_mean=ignore"]);
    assert_eq!(code(&o), 0);

    // Times: 1 % of t_hp_s_mean (13.2 ms) is 0.13 ms; +0.2 ms is beyond, unless allowed.
    let new = copy(d.path(), "times");
    edit_runs(&new, |runs| {
        let v = &mut run_mut(runs, "rock1k")["t_hp_s_mean"];
        *v = serde_json::json!(v.as_f64().unwrap() + 0.2e-3);
    });
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 3);
    assert!(text(&o.stdout).contains("t_hp_s_mean"));
    for tol in [
        "t_hp_s_mean=0.3ms",
        "t_hp_s_mean=300us",
        "t_hp_s_mean=0.0003",
        "t_hp_s_mean=2%",
    ] {
        let o = compare(campaign(), &new, &["--tol", tol]);
        assert_eq!(code(&o), 0, "{tol}: {}", text(&o.stdout));
    }
    let o = compare(campaign(), &new, &["--tol", "t_hp_s_mean=0.1ms"]);
    assert_eq!(code(&o), 3);
    assert!(text(&o.stdout).contains("± 0.1 ms"), "{}", text(&o.stdout));
}

#[test]
fn counts_are_exact_and_a_missing_value_is_a_difference() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    edit_runs(&new, |runs| {
        let r = run_mut(runs, "rock1k");
        r["n_abn"] = serde_json::json!(46);
        r["mse_lint_mj_m3"] = serde_json::Value::Null;
        // Missing on both sides is no difference.
        assert!(run_mut(runs, "lc50k")["mse_lint_mj_m3"].is_null());
    });
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 3);
    let out = text(&o.stdout);
    let n_abn = out.lines().find(|l| l.contains("n_abn")).unwrap();
    assert!(n_abn.contains("45") && n_abn.contains("46") && n_abn.contains("exact"));
    let mse = out.lines().find(|l| l.contains("mse_lint_mj_m3")).unwrap();
    assert!(
        mse.contains("missing in new") && mse.contains("rock1k"),
        "{mse}"
    );
    assert!(!out.contains("lc50k"), "{out}");
    let o = compare(campaign(), &new, &["--tol", "n_abn=1"]);
    assert_eq!(text(&o.stdout).lines().count(), 2, "{}", text(&o.stdout));
    // Files are ignored by default (paths differ between machines), compared on request.
    edit_runs(&new, |runs| {
        let r = run_mut(runs, "rock1k");
        r["n_abn"] = serde_json::json!(45);
        r["mse_lint_mj_m3"] = serde_json::json!(14.982061388712157);
        r["files"] = serde_json::json!("/elsewhere/testdata/rock1k.csv");
    });
    assert_eq!(code(&compare(campaign(), &new, &[])), 0);
    let o = compare(campaign(), &new, &["--tol", "files=exact"]);
    assert_eq!(code(&o), 3);
    assert!(text(&o.stdout).contains("/elsewhere/testdata/rock1k.csv"));
}

#[test]
fn lost_added_and_reclassified_strikes_are_listed_with_their_times() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    let (h, mut rows) = strikes(&new);
    let (t0, class, run) = (col(&h, "t0_s"), col(&h, "class"), col(&h, "run_id"));
    let rock: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i][run] == "rock1k")
        .collect();
    let normal: Vec<usize> = rock
        .iter()
        .copied()
        .filter(|&i| rows[i][class] == "normal")
        .collect();
    let (n_rock, n_norm) = (rock.len(), normal.len());
    let (flip, drop) = (normal[3], normal[7]);
    let flipped_t0: f64 = rows[flip][t0].parse().unwrap();
    let lost_t0: f64 = rows[drop][t0].parse().unwrap();
    rows[flip][class] = "abnormal".into();
    rows.remove(drop);
    write_strikes(&new, &h, &rows);
    let junit = d.path().join("j.xml");
    let o = compare(campaign(), &new, &["--junit", junit.to_str().unwrap()]);
    assert_eq!(code(&o), 3, "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let lost = out.lines().find(|l| l.contains("strikes lost")).unwrap();
    assert!(
        lost.contains(&format!("1 lost: t0 {lost_t0:.4} s (normal")),
        "{lost}"
    );
    assert!(
        lost.contains(&format!("{n_rock} strikes"))
            && lost.contains(&format!("{} strikes", n_rock - 1)),
        "{lost}"
    );
    let re = out.lines().find(|l| l.contains("re-classified")).unwrap();
    assert!(
        re.contains(&format!("t0 {flipped_t0:.4} s normal → abnormal")),
        "{re}"
    );
    let n_abn = n_rock - n_norm;
    assert!(
        re.contains(&format!("{n_norm} normal, {n_abn} abnormal")),
        "{re}"
    );
    assert!(
        re.contains(&format!("{} normal, {} abnormal", n_norm - 2, n_abn + 1)),
        "{re}"
    );
    assert!(!out.contains("strikes added"), "{out}");
    let f = junit_failures(&junit);
    assert_eq!(f.len(), 2, "{f:?}");
    assert!(f.iter().all(|x| x.0 == "rock1k" && x.1 == "strikes"));

    // A strike back in the new table, 1 ms late: the same strike within 5 ms, not with 0.5 ms.
    let new = copy(d.path(), "late");
    let (h, mut rows) = strikes(&new);
    let late: f64 = rows[rock[5]][t0].parse::<f64>().unwrap() + 1e-3;
    rows[rock[5]][t0] = format!("{late:?}");
    write_strikes(&new, &h, &rows);
    assert_eq!(code(&compare(campaign(), &new, &[])), 0);
    let o = compare(campaign(), &new, &["--tol", "t0_s=0.5ms"]);
    assert_eq!(code(&o), 3);
    let out = text(&o.stdout);
    assert!(out.contains("1 lost:") && out.contains("1 added:"), "{out}");
    assert!(out.contains(&format!("t0 {late:.4} s")), "{out}");
    assert!(out.contains("t0 ± 0.5 ms"), "{out}");
}

#[test]
fn the_largest_per_strike_energy_change_is_reported() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    let (h, mut rows) = strikes(&new);
    let (t0, class, run) = (col(&h, "t0_s"), col(&h, "class"), col(&h, "run_id"));
    let (ep, elint) = (col(&h, "e_p_j"), col(&h, "e_lint_j"));
    let rock: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i][run] == "rock1k")
        .collect();
    let n = rock
        .iter()
        .copied()
        .find(|&i| rows[i][class] == "normal")
        .unwrap();
    let a = rock
        .iter()
        .copied()
        .find(|&i| rows[i][class] == "abnormal")
        .unwrap();
    let bump =
        |cell: &mut String, k: f64| *cell = format!("{:?}", cell.parse::<f64>().unwrap() * k);
    // A normal strike's E_p by 3 % (within 5 %), an abnormal strike's E|L_int by 8 %.
    bump(&mut rows[n][ep], 1.03);
    bump(&mut rows[a][elint], 1.08);
    let a_t0: f64 = rows[a][t0].parse().unwrap();
    write_strikes(&new, &h, &rows);
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 3);
    let out = text(&o.stdout);
    let row = out.lines().find(|l| l.contains("strike_e_j")).unwrap();
    assert!(row.contains("(+8.00 %)"), "{row}");
    assert!(row.contains(&format!("at t0 {a_t0:.4} s")), "{row}");
    let matched = format!("of {} matched strikes beyond", rock.len());
    assert!(row.contains(&format!("1 {matched}")), "{row}");
    assert_eq!(out.lines().count(), 2, "{out}");
    assert_eq!(
        code(&compare(campaign(), &new, &["--tol", "strike_e_j=10%"])),
        0
    );
    let o = compare(campaign(), &new, &["--tol", "strike_e_j=0.1J"]);
    assert!(text(&o.stdout).contains(&format!("2 {matched}")));
}

#[test]
fn a_run_on_one_side_only_is_a_difference() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    edit_runs(&new, |runs| runs.retain(|r| r["run_id"] != "rock1k"));
    let junit = d.path().join("j.xml");
    let o = compare(campaign(), &new, &["--junit", junit.to_str().unwrap()]);
    assert_eq!(code(&o), 3);
    let out = text(&o.stdout);
    assert!(
        out.contains("rock1k") && out.contains("in the baseline only"),
        "{out}"
    );
    let f = junit_failures(&junit);
    assert_eq!(f.len(), 1);
    assert_eq!((f[0].0.as_str(), f[0].1.as_str()), ("rock1k", "presence"));
    // The other way round.
    let o = compare(&new, campaign(), &[]);
    assert_eq!(code(&o), 3);
    assert!(text(&o.stdout).contains("in the new outputs only"));
}

#[test]
fn junit_escapes_everything() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    let hostile = "<run a=\"1\" & 'b'>]]>\u{1}\n";
    edit_runs(&new, |runs| {
        run_mut(runs, "lc50k")["run_id"] = serde_json::json!(hostile)
    });
    let junit = d.path().join("j.xml");
    let o = compare(campaign(), &new, &["--junit", junit.to_str().unwrap()]);
    assert_eq!(code(&o), 3);
    let f = junit_failures(&junit);
    let names: Vec<&str> = f.iter().map(|x| x.0.as_str()).collect();
    assert_eq!(
        names,
        ["lc50k", "<run a=\"1\" & 'b'>]]>\u{FFFD}\n"],
        "names kept, the control character replaced"
    );
    assert!(f[1].2.contains("in the new outputs only"));
}

#[test]
fn unreadable_inputs_exit_1_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let new = copy(d.path(), "new");
    let json = new.join("summary.json");
    let t = std::fs::read_to_string(&json).unwrap();
    std::fs::write(&json, &t[..t.len() / 2]).unwrap();
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 1);
    assert!(
        text(&o.stderr).contains(json.to_str().unwrap()),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(text(&o.stdout), "");
    // A summary that is JSON but not ours.
    std::fs::write(&json, r#"{"runs": [{"run_id": "x"}]}"#).unwrap();
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 1);
    assert!(text(&o.stderr).contains("summary.json: not a `wip analyze` summary"));

    let new = copy(d.path(), "no_strikes");
    std::fs::remove_file(new.join("strikes.csv")).unwrap();
    let o = compare(&new, campaign(), &[]);
    assert_eq!(code(&o), 1);
    let csv = new.join("strikes.csv");
    assert!(
        text(&o.stderr).contains(csv.to_str().unwrap()),
        "{}",
        text(&o.stderr)
    );

    let new = copy(d.path(), "bad_strikes");
    let (h, mut rows) = strikes(&new);
    rows[3][col(&h, "class")] = "weird".into();
    write_strikes(&new, &h, &rows);
    let o = compare(campaign(), &new, &[]);
    assert_eq!(code(&o), 1);
    assert!(
        text(&o.stderr).contains("strikes.csv:5"),
        "{}",
        text(&o.stderr)
    );

    let o = compare(&d.path().join("nowhere"), campaign(), &[]);
    assert_eq!(code(&o), 1);
    assert!(text(&o.stderr).contains("nowhere/summary.json"));
}

#[test]
fn tolerance_usage_errors_exit_2_naming_the_field() {
    let c = campaign();
    for (tol, want) in [
        ("e_p_j_man=1%", "no field `e_p_j_man`"),
        (
            "e_p_j_mean=3ms",
            "`e_p_j_mean` is an energy: the unit `ms` does not fit",
        ),
        ("t_hp_s_mean=1J", "the unit `J` does not fit"),
        ("l_int_m_mean=2psi", "`l_int_m_mean` is a length"),
        ("t0_s=5%", "`t0_s` is the time window"),
        ("simulant=1%", "`simulant` is text"),
        ("e_p_j_mean=lots", "`e_p_j_mean=lots`"),
        ("e_p_j_mean", "FIELD=VALUE"),
    ] {
        let o = compare(c, c, &["--tol", tol]);
        assert_eq!(code(&o), 2, "{tol}");
        assert!(text(&o.stderr).contains(want), "{tol}: {}", text(&o.stderr));
        assert_eq!(text(&o.stdout), "");
    }
    let o = wip().args(["compare", "only-one-dir"]).output().unwrap();
    assert_eq!(code(&o), 2);
}

#[test]
fn analyze_with_a_baseline_exits_with_the_comparison() {
    let d = tempfile::tempdir().unwrap();
    let analyze = |out: &Path, extra: &[&str]| {
        wip()
            .args([
                "analyze",
                "--manifest",
                "testdata/campaign.toml",
                "--method",
                "paper",
                "--quiet",
                "--out",
            ])
            .arg(out)
            .args(extra)
            .output()
            .unwrap()
    };
    let (out, junit) = (d.path().join("results"), d.path().join("results/junit.xml"));
    let md = d.path().join("results/compare.md");
    let o = analyze(
        &out,
        &[
            "--baseline",
            "testdata/golden",
            "--junit",
            junit.to_str().unwrap(),
            "--markdown",
            md.to_str().unwrap(),
        ],
    );
    assert_eq!(code(&o), 0, "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout), "");
    assert!(junit_failures(&junit).is_empty());
    assert!(std::fs::read_to_string(&md)
        .unwrap()
        .contains("all within tolerance"));

    let base = copy(d.path(), "moved");
    scale(&base, "lc50k", "sum_norm_j", 0.9);
    let o = analyze(
        &out,
        &[
            "--baseline",
            base.to_str().unwrap(),
            "--junit",
            junit.to_str().unwrap(),
            "--tol",
            "t0_s=1ms",
        ],
    );
    assert_eq!(code(&o), 3, "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("sum_norm_j"));
    let f = junit_failures(&junit);
    assert_eq!(f.len(), 1);
    assert!(f[0].2.starts_with("sum_norm_j:"));
    // The outputs are written before the comparison.
    assert!(out.join("strikes.parquet").is_file());

    let o = analyze(&d.path().join("x"), &["--tol", "e_p_j_mean=2%"]);
    assert_eq!(code(&o), 2);
    assert!(text(&o.stderr).contains("--baseline"));
    let o = analyze(&out, &["--baseline", out.to_str().unwrap()]);
    assert_eq!(code(&o), 2);
    assert!(text(&o.stderr).contains("overwrite"));
    let o = analyze(
        &out,
        &["--baseline", "testdata/golden", "--tol", "n_abn=1s"],
    );
    assert_eq!(code(&o), 2);
    assert!(text(&o.stderr).contains("`n_abn` is a count"));
}
