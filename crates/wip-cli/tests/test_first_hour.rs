//! A new user's first mistakes with their own logs: each is said, with what to do, and none
//! destroys an earlier result.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn wip() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wip"));
    c.current_dir(root());
    c
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `n_total` and `sum_all_lint_j` of the first run in `dir`'s summary.
fn totals(dir: &Path) -> (serde_json::Value, serde_json::Value) {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    (
        v["runs"][0]["n_total"].clone(),
        v["runs"][0]["sum_all_lint_j"].clone(),
    )
}

/// The committed rock log's totals, as `wip analyze` finds them with its defaults.
fn reference_totals(dir: &Path) -> (serde_json::Value, serde_json::Value) {
    let o = wip()
        .args(["analyze", "testdata/rock1k.csv", "--quiet", "--out"])
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    totals(dir)
}

/// The committed rock log's samples under another header (its comment lines left out).
fn rock_with_header(path: &Path, header: &str) {
    let rock = std::fs::read_to_string(root().join("testdata/rock1k.csv")).unwrap();
    let plain: Vec<&str> = rock.lines().filter(|l| !l.starts_with('#')).collect();
    assert!(
        plain[0].starts_with("t_s,p_vent_psig,p_hammer_psig,f_load_n"),
        "{}",
        plain[0]
    );
    std::fs::write(path, format!("{header}\n{}\n", plain[1..].join("\n"))).unwrap();
}

/// A misspelt channel skips the only file: the good outputs of the run before stay as they were,
/// the exit code is 1, and the message names the closest channel and where a name goes.
#[test]
fn a_misspelt_channel_leaves_the_earlier_outputs_and_suggests_the_name() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let o = wip()
        .args(["analyze", "testdata/rock1k.csv", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let before = std::fs::read(out.join("strikes.csv")).unwrap();
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    let o = wip()
        .args([
            "analyze",
            "testdata/rock1k.csv",
            "--vent",
            "p_vnet_psig",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains("did you mean `p_vent_psig`?"), "{err}");
    assert!(
        err.contains("`--vent NAME`") && err.contains("[run.channels]"),
        "{err}"
    );
    assert!(err.contains("are left as they were"), "{err}");
    assert_eq!(std::fs::read(out.join("strikes.csv")).unwrap(), before);
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), summary);
}

/// A length without its unit is a usage error (exit 2), on the command line and in a manifest.
#[test]
fn a_length_without_its_unit_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let o = wip()
        .args([
            "analyze",
            "testdata/rock1k.csv",
            "--bit-od",
            "1.41",
            "--out",
        ])
        .arg(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(
        err.contains("`1.41`: a length needs its unit (1.41in, 1.41mm or 1.41m)"),
        "{err}"
    );
    let manifest = d.path().join("m.toml");
    std::fs::write(
        &manifest,
        format!(
            "[[run]]\nid = \"r\"\nfiles = [\"{}\"]\nbit_od = 1.41\n",
            root().join("testdata/rock1k.csv").display()
        ),
    )
    .unwrap();
    let o = wip()
        .args(["analyze", "--manifest"])
        .arg(&manifest)
        .arg("--out")
        .arg(d.path().join("o"))
        .output()
        .unwrap();
    assert_ne!(o.status.code(), Some(0));
    let err = text(&o.stderr);
    assert!(err.contains("a length needs its unit"), "{err}");
    assert!(!d.path().join("o/summary.json").exists());
}

/// Files of one run at different sample rates: said, naming each file's rate.
#[test]
fn a_run_of_files_at_different_rates_is_warned_of() {
    let d = tempfile::tempdir().unwrap();
    let o = wip()
        .args([
            "analyze",
            "testdata/rock1k.csv",
            "testdata/lc50k.csv",
            "--quiet",
            "--out",
        ])
        .arg(d.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("its files have different sample rates (testdata/rock1k.csv at 1000 Hz, testdata/lc50k.csv at 50000 Hz)"),
        "{err}"
    );
    // The provenance gives each file's rate.
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["provenance"]["runs"][0]["rate_hz"],
        serde_json::json!({"testdata/rock1k.csv": 1000.0, "testdata/lc50k.csv": 50000.0})
    );
}

/// Every strike abnormal (kPa written into `_psig` columns, the paper's method): the `E|L_int`
/// sum and MSE are null with a note saying why, and no `-0` is written anywhere.
#[test]
fn an_undefined_energy_is_null_with_its_reason_never_minus_zero() {
    let d = tempfile::tempdir().unwrap();
    let log = d.path().join("kpa.csv");
    rock_pressures_through(&log, |_, p| p * 6.894757);
    let out = d.path().join("out");
    let o = wip()
        .arg("analyze")
        .arg(&log)
        .args([
            "--method", "paper", "--bit-od", "1.41in", "--depth", "58.3mm", "--quiet", "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let r = &v["runs"][0];
    assert_eq!(r["n_norm"], 0);
    assert!(
        r["sum_all_lint_j"].is_null() && r["mse_lint_mj_m3"].is_null(),
        "{r}"
    );
    assert!(r["mse_lmax_mj_m3"].as_f64().unwrap() > 0.0);
    let err = text(&o.stderr);
    assert!(
        err.contains("E|L_int and mse_lint_mj_m3 are undefined"),
        "{err}"
    );
    for f in ["summary.json", "summary.csv", "summary.md", "strikes.csv"] {
        let t = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(
            !t.contains("-0,") && !t.contains("| -0 |") && !t.contains(": -0.0"),
            "{f}"
        );
    }
}

/// A plain log with channels PV, PH, LC and no units: `--vent PV:psig` names the channel and its
/// unit on the command line, as a manifest's `{ name, unit }` does; a misspelt unit is a usage
/// error.
#[test]
fn a_channel_and_its_unit_on_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let rig = d.path().join("rig.csv");
    rock_with_header(&rig, "t_s,PV,PH,LC");
    let run = |extra: &[&str], out: &str| {
        wip()
            .arg("analyze")
            .arg(&rig)
            .args(extra)
            .args(["--quiet", "--out"])
            .arg(d.path().join(out))
            .output()
            .unwrap()
    };
    let o = run(
        &["--vent", "PV:psig", "--hammer", "PH:psig", "--load", "LC:N"],
        "a",
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        totals(&d.path().join("a")),
        reference_totals(&d.path().join("b"))
    );
    let o = run(&["--vent", "PV:psgi", "--hammer", "PH:psig"], "c");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("`PV:psgi`: unknown unit `psgi`"),
        "{}",
        text(&o.stderr)
    );
}

/// A CSV header with the units in brackets, as LVM and DAQ exports write them: read as the
/// units, as `Time (s)` is.
#[test]
fn units_in_brackets_in_a_csv_header() {
    let d = tempfile::tempdir().unwrap();
    let rig = d.path().join("daq.csv");
    rock_with_header(
        &rig,
        "Time (s),Vent Pressure (psi),Hammer Pressure [psi],Load (N)",
    );
    let o = wip()
        .arg("analyze")
        .arg(&rig)
        .args([
            "--vent",
            "Vent Pressure (psi)",
            "--hammer",
            "Hammer Pressure [psi]",
            "--load",
            "Load (N)",
            "--quiet",
            "--out",
        ])
        .arg(d.path().join("a"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        totals(&d.path().join("a")),
        reference_totals(&d.path().join("b"))
    );
}

/// `wip simulate` telemetry without a truth table, into a folder that does not exist yet.
#[test]
fn simulate_makes_its_folder_and_needs_no_truth() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("new/deeper/rock.csv");
    let o = wip()
        .args(["simulate", "--scenario", "rock", "--strikes", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
}

/// The README's table of the main job is made of rows of the committed golden of the default
/// (what `wip analyze --manifest testdata/campaign.toml` prints).
#[test]
fn the_readme_table_is_the_goldens() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let golden =
        std::fs::read_to_string(root().join("testdata/golden-default/summary.md")).unwrap();
    let main_job =
        &readme[readme.find("## The main job").unwrap()..readme.find("## The tests").unwrap()];
    let rows: Vec<&str> = main_job.lines().filter(|l| l.starts_with("| `")).collect();
    assert!(rows.len() >= 5, "{rows:?}");
    for row in rows {
        assert!(
            golden.lines().any(|g| g == row),
            "README row not in the golden: {row}"
        );
    }
}

/// `wip --help` names every command in its first line, and its command list has every command.
#[test]
fn the_help_names_every_command() {
    let o = wip().arg("--help").output().unwrap();
    let help = text(&o.stdout);
    let first = help.lines().next().unwrap();
    let commands: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert_eq!(commands.len(), 9, "{help}");
    for c in commands {
        assert!(first.contains(c), "`{c}` is not named in: {first}");
    }
    use wip_telemetry::Format;
    let all: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
    assert!(first.contains(&all.join(", ")), "{first}");
    // Each command that reads telemetry names every format it reads, in the help's words; those
    // that write or follow name the formats written.
    let read = format!(
        "{} or {}",
        all[..all.len() - 1].join(", "),
        all[all.len() - 1]
    );
    let written: Vec<&str> = Format::ALL
        .iter()
        .filter(|f| f.is_written())
        .map(|f| f.name())
        .collect();
    let written = written.join(" or ");
    for (cmd, want) in [
        ("analyze", vec![read.clone()]),
        ("inspect", vec![read.clone()]),
        ("calibrate", vec![read.clone()]),
        ("convert", vec![format!("{read}) to {written}")]),
        ("watch", vec![format!("a {written} file being written")]),
    ] {
        let o = wip().args([cmd, "--help"]).output().unwrap();
        let help = text(&o.stdout);
        for w in want {
            assert!(
                help.contains(&w),
                "`wip {cmd} --help` does not say `{w}`:\n{help}"
            );
        }
    }
    let sim = text(&wip().args(["simulate", "--help"]).output().unwrap().stdout);
    let examples = sim.split("Examples:\n").nth(1).unwrap_or_default();
    assert!(examples.starts_with("  wip simulate --po 100 "), "{sim}");
}

/// The committed rock log with its pressure columns (vent, hammer) passed through `f`.
fn rock_pressures_through(path: &Path, f: impl Fn(usize, f64) -> f64) {
    let rock = std::fs::read_to_string(root().join("testdata/rock1k.csv")).unwrap();
    let lines: Vec<String> = rock
        .lines()
        .map(|l| {
            if l.starts_with('#') || l.starts_with("t_s") {
                return l.to_string();
            }
            let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
            for (k, v) in cells.iter_mut().enumerate().skip(1).take(2) {
                *v = f(k, v.parse::<f64>().unwrap()).to_string();
            }
            cells.join(",")
        })
        .collect();
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// Pressures in the wrong unit are named as the likely cause: kPa in `_psig` columns (the
/// hammer gauge's fitted gain at its bound), absolute pressures in them (its zero one
/// atmosphere, which the self-calibration also subtracts).
#[test]
fn pressures_in_the_wrong_unit_are_named() {
    let d = tempfile::tempdir().unwrap();
    let kpa = d.path().join("kpa.csv");
    rock_pressures_through(&kpa, |_, p| p * 6.894757);
    let o = wip()
        .arg("analyze")
        .arg(&kpa)
        .args(["--quiet", "--out"])
        .arg(d.path().join("k"))
        .output()
        .unwrap();
    let err = text(&o.stderr);
    assert!(
        err.contains("likely a unit error") && err.contains("NAME:kPa"),
        "{err}"
    );
    let abs = d.path().join("abs.csv");
    rock_pressures_through(&abs, |k, p| if k == 2 { p + 14.696 } else { p });
    let o = wip()
        .arg("analyze")
        .arg(&abs)
        .args(["--quiet", "--out"])
        .arg(d.path().join("a"))
        .output()
        .unwrap();
    let err = text(&o.stderr);
    assert!(
        err.contains("absolute pressures in a gauge (psig) column?"),
        "{err}"
    );
    assert_eq!(totals(&d.path().join("a")).0, 100);
}

/// `wip plot` from another folder and without the channel options: it finds the log from the
/// folder the analysis ran in and reads it with the channel mapping the analysis recorded.
#[test]
fn plot_works_from_any_folder_with_the_recorded_mapping() {
    let d = tempfile::tempdir().unwrap();
    let (logs, elsewhere) = (d.path().join("logs"), d.path().join("elsewhere"));
    std::fs::create_dir_all(&logs).unwrap();
    std::fs::create_dir_all(&elsewhere).unwrap();
    rock_with_header(&logs.join("rig.csv"), "t_s,PV,PH,LC");
    let o = wip()
        .current_dir(&logs)
        .args([
            "analyze", "rig.csv", "--vent", "PV:psig", "--hammer", "PH:psig",
        ])
        .args(["--load", "LC:N", "--out", "../res", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("res/summary.json")).unwrap()).unwrap();
    let ch = &v["provenance"]["runs"][0]["channels"];
    assert_eq!(
        ch["vent"],
        serde_json::json!({"name": "PV", "unit": "psig"})
    );
    assert_eq!(ch["load"], serde_json::json!({"name": "LC", "unit": "N"}));
    assert_eq!(v["provenance"]["runs"][0]["files"][0], "rig.csv");
    assert!(
        v["provenance"].get("folder").is_none(),
        "summary.json is the same on every machine"
    );
    let o = wip()
        .current_dir(&elsewhere)
        .args(["plot", "../res"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let listed = text(&o.stdout);
    assert!(listed.contains("rig_overview.png"), "{listed}");
    assert!(d.path().join("res/plots/rig_overview.png").is_file());
}

/// The long commands show a progress bar on a terminal (a pseudo-terminal from util-linux's
/// `script`) and none when stderr is a file or a pipe.
#[test]
fn long_commands_show_progress_on_a_terminal() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("SKIPPED long_commands_show_progress_on_a_terminal: no `script` (util-linux) to make a terminal");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_wip");
    let on_terminal = |cmd: String| {
        let o = Command::new("script")
            .current_dir(d.path())
            .args(["-qec", &cmd, "/dev/null"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{cmd}: {}", text(&o.stderr));
        text(&o.stdout)
    };
    let sim = on_terminal(format!(
        "{bin} simulate --scenario rock --strikes 300 --rate 1000 --out t.csv"
    ));
    assert!(sim.contains("/300 cycles, ETA"), "{sim}");
    let conv = on_terminal(format!("{bin} convert t.csv t.mcap"));
    assert!(conv.contains(" MiB, ETA"), "{conv}");
    let cal = on_terminal(format!("{bin} calibrate t.csv"));
    assert!(cal.contains("/1 files, ETA"), "{cal}");
    let plain = Command::new(bin)
        .current_dir(d.path())
        .args(["convert", "t.csv", "u.mcap"])
        .output()
        .unwrap();
    assert!(
        !text(&plain.stderr).contains("ETA"),
        "{}",
        text(&plain.stderr)
    );
}

/// Runs of different ids: `wip compare` names the runs that paired with nothing and the option
/// that pairs them; `--pair BASE=NEW` compares them; a pair naming no run is an error.
#[test]
fn compare_pairs_runs_of_different_ids() {
    let d = tempfile::tempdir().unwrap();
    let new = d.path().join("new");
    std::fs::create_dir_all(&new).unwrap();
    let golden = root().join("testdata/golden");
    let summary = std::fs::read_to_string(golden.join("summary.json")).unwrap();
    std::fs::write(
        new.join("summary.json"),
        summary.replace("\"rock1k\"", "\"rock-run-2\""),
    )
    .unwrap();
    let strikes = std::fs::read_to_string(golden.join("strikes.csv")).unwrap();
    let renamed: Vec<String> = strikes
        .lines()
        .map(|l| match l.strip_prefix("rock1k,") {
            Some(rest) => format!("rock-run-2,{rest}"),
            None => l.to_string(),
        })
        .collect();
    std::fs::write(new.join("strikes.csv"), renamed.join("\n") + "\n").unwrap();
    let compare = |extra: &[&str]| {
        wip()
            .args(["compare", "testdata/golden"])
            .arg(&new)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = compare(&[]);
    assert_eq!(o.status.code(), Some(3));
    assert!(text(&o.stderr).contains("wip compare: runs pair by run_id, and these paired with none: in the baseline rock1k, in the new outputs rock-run-2; --pair rock1k=rock-run-2 compares two runs of different ids"), "{}", text(&o.stderr));
    let o = compare(&["--pair", "rock1k=rock-run-2"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("all within tolerance (2 runs, 116 fields, 106 strikes matched)"),
        "{}",
        text(&o.stderr)
    );
    let o = compare(&["--pair", "rock1k=nope"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("--pair rock1k=nope: the new outputs (")
            && text(&o.stderr).contains(") have no run `nope` (their runs: lc50k, rock-run-2)"),
        "{}",
        text(&o.stderr)
    );
}

/// A write that fails (here a file-size limit, `ulimit -f`, with SIGXFSZ ignored so that the
/// write returns EFBIG) is reported under the output's name, never its hidden temporary file's,
/// and leaves nothing behind.
#[test]
fn a_failed_write_names_the_output_not_its_temporary_file() {
    let d = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_wip");
    let o = Command::new("bash")
        .current_dir(d.path())
        .args(["-c", &format!("trap '' XFSZ; ulimit -f 100; {bin} simulate --scenario rock --strikes 100 --out t.csv --truth truth.csv")])
        .output()
        .unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("wip: error: t.csv: write failed: File too large"),
        "{err}"
    );
    assert!(!err.contains(".tmp-"), "{err}");
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        0,
        "nothing left behind"
    );
}

/// The rock log with its columns rearranged: `cols` gives, for each output column after `t_s`,
/// the source column and a factor.
fn rock_columns(path: &Path, cols: [(usize, f64); 3]) {
    let rock = std::fs::read_to_string(root().join("testdata/rock1k.csv")).unwrap();
    let mut lines = rock.lines();
    let mut out = vec![lines.next().unwrap().to_string()];
    for l in lines {
        let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let row: Vec<String> = std::iter::once(c[0].to_string())
            .chain(cols.iter().map(|&(k, f)| (c[k] * f).to_string()))
            .collect();
        out.push(row.join(","));
    }
    std::fs::write(path, out.join("\n") + "\n").unwrap();
}

/// What the physics makes certain: the vent chamber rests far above the hammer chamber, and the
/// weight on bit presses the load cell. Swapped pressures and an inverted cell are named with
/// the option that fixes them, and `--gain load=-1` restores the load cell's energies.
#[test]
fn swapped_pressures_and_an_inverted_load_cell_are_named() {
    let d = tempfile::tempdir().unwrap();
    let swapped = d.path().join("swapped.csv");
    rock_columns(&swapped, [(2, 1.0), (1, 1.0), (3, 1.0)]);
    let o = wip()
        .args(["analyze", "--quiet", "--out"])
        .arg(d.path().join("a"))
        .arg(&swapped)
        .output()
        .unwrap();
    assert!(text(&o.stderr).contains("swapped.csv: the vent pressure averages 4.8 psig and the hammer pressure 73.2 psig, but the vent chamber rests near the opening pressure and the hammer chamber near 0 psig: the two channels look swapped (name them with --vent and --hammer, or the manifest's [run.channels])"), "{}", text(&o.stderr));
    let inverted = d.path().join("inverted.csv");
    rock_columns(&inverted, [(1, 1.0), (2, 1.0), (3, -1.0)]);
    let run = |extra: &[&str], out: &str| {
        let o = wip()
            .args(["analyze", "--quiet", "--out"])
            .arg(d.path().join(out))
            .arg(&inverted)
            .args(extra)
            .output()
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(
            &std::fs::read(d.path().join(out).join("summary.json")).unwrap(),
        )
        .unwrap();
        let strikes = std::fs::read_to_string(d.path().join(out).join("strikes.csv")).unwrap();
        let e_lc0 = strikes
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .nth(18)
            .unwrap()
            .to_string();
        (text(&o.stderr), v, e_lc0)
    };
    let (err, _, e_lc0) = run(&[], "b");
    assert!(err.contains("inverted.csv: the load cell averages -37.4 N, but the weight on bit presses it (a positive force): its sign looks inverted, and its strike energies are wrong (--gain load=-1 reads it the other way round)"), "{err}");
    assert_ne!(e_lc0, "8.238548951048953");
    let (err, v, e_lc0) = run(&["--gain", "load=-1"], "c");
    assert!(!err.contains("sign looks inverted"), "{err}");
    assert_eq!(e_lc0, "8.238548951048953", "the committed log's first E_LC");
    assert_eq!(v["provenance"]["settings"]["load_gain"], -1.0);
}

/// `wip inspect` and `wip convert` take the channel options too: inspect says whether the
/// mapping finds the channels (with the unit given), and convert writes the unit given into the
/// output, so that the converted file analyses with names alone.
#[test]
fn inspect_and_convert_take_a_channel_and_its_unit() {
    let d = tempfile::tempdir().unwrap();
    let rig = d.path().join("rig.csv");
    rock_with_header(&rig, "t_s,PV,PH,LC");
    let inspect = wip()
        .arg("inspect")
        .arg(&rig)
        .args(["--vent", "PV:kPa", "--hammer", "PH:psig"])
        .output()
        .unwrap();
    let out = text(&inspect.stdout);
    assert!(
        out.contains("vent-pressure: `PV` [kPa]") && out.contains("hammer-pressure: `PH` [psig]"),
        "{out}"
    );
    let conv = d.path().join("conv.csv");
    let o = wip()
        .arg("convert")
        .arg(&rig)
        .arg(&conv)
        .args([
            "--vent", "PV:psig", "--hammer", "PH:psig", "--load", "LC:N", "--quiet",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let meta = std::fs::read_to_string(d.path().join("conv.csv.meta")).unwrap();
    assert!(meta.contains("# wip.channel: PV; unit=psig;"), "{meta}");
    let o = wip()
        .args(["analyze", "--quiet", "--out"])
        .arg(d.path().join("a"))
        .arg(&conv)
        .args(["--vent", "PV", "--hammer", "PH", "--load", "LC"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        totals(&d.path().join("a")),
        reference_totals(&d.path().join("b"))
    );
    let o = wip()
        .arg("convert")
        .arg(&rig)
        .arg(d.path().join("x.csv"))
        .args(["--vent", "Nope:psig"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains(
            "rig.csv: missing vent-pressure channel: no `Nope` (the file has PV, PH, LC)"
        ),
        "{}",
        text(&o.stderr)
    );
}
