//! Hostile use of the live and CI commands: options that would panic, compare a folder with
//! itself, overwrite an input, or mix two runs' outputs are refused or made safe.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn wip(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wip"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_idle_beyond_a_year_is_a_usage_error() {
    let rock = root().join("testdata/rock1k.csv");
    let o = wip(
        &["watch", rock.to_str().unwrap(), "--idle", "1e20"],
        &root(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(
            "wip watch: --idle must be a positive number of seconds, at most 3.2e7 (a year)"
        ),
        "{}",
        stderr(&o)
    );
}

/// `--baseline` naming the `--out` folder, even one that does not exist yet (the outputs would
/// be compared with themselves and pass), is a usage error.
#[test]
fn a_baseline_that_is_the_output_folder_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let rock = root().join("testdata/rock1k.csv");
    let o = wip(
        &[
            "analyze",
            rock.to_str().unwrap(),
            "--out",
            "fresh",
            "--baseline",
            "./fresh/",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--baseline is the --out directory: the analysis would overwrite it and compare its outputs with themselves"),
        "{}",
        stderr(&o)
    );
    assert!(!d.path().join("fresh").exists());
}

/// A report file that is one of the compared folders' files, or both reports in one file, is a
/// usage error and nothing is touched.
#[test]
fn a_report_may_not_overwrite_an_input_or_an_output() {
    let d = tempfile::tempdir().unwrap();
    let base = d.path().join("base");
    std::fs::create_dir_all(&base).unwrap();
    for f in ["summary.json", "strikes.csv"] {
        std::fs::copy(root().join("testdata/golden").join(f), base.join(f)).unwrap();
    }
    let before = std::fs::read(base.join("strikes.csv")).unwrap();
    let o = wip(
        &["compare", "base", "base", "--junit", "base/strikes.csv"],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--junit base/strikes.csv is the strikes.csv of base: the report would overwrite it (write it elsewhere)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(base.join("strikes.csv")).unwrap(), before);
    let o = wip(
        &[
            "compare",
            "base",
            "base",
            "--junit",
            "r.xml",
            "--markdown",
            "./r.xml",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--junit and --markdown both name r.xml: give two files"),
        "{}",
        stderr(&o)
    );
    let rock = root().join("testdata/rock1k.csv");
    let o = wip(
        &[
            "analyze",
            rock.to_str().unwrap(),
            "--out",
            "res",
            "--baseline",
            "base",
            "--markdown",
            "res/summary.md",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--markdown res/summary.md is the summary.md of res"),
        "{}",
        stderr(&o)
    );
}

/// The renames that put a run's outputs in place wait while another run holds the folder's
/// lock, so that two runs into one folder leave the five files of one of them, never a mix.
#[test]
fn the_outputs_are_committed_under_the_folders_lock() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join(".wip-outputs.lock"))
        .unwrap();
    lock.lock().unwrap();
    let rock = root().join("testdata/rock1k.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_wip"))
        .args(["analyze", "--quiet", "--method", "paper", "--out"])
        .arg(&out)
        .arg(&rock)
        .spawn()
        .unwrap();
    // Long enough for the analysis of a 55 s log; it then waits at the commit.
    std::thread::sleep(std::time::Duration::from_secs(5));
    assert!(child.try_wait().unwrap().is_none(), "it waits for the lock");
    assert!(!out.join("summary.json").exists(), "nothing renamed yet");
    drop(lock);
    assert!(child.wait().unwrap().success());
    for f in [
        "strikes.csv",
        "strikes.parquet",
        "summary.json",
        "summary.csv",
        "summary.md",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
}

/// `wip compare` on a `summary.json` or `strikes.csv` that is no file (`/dev/zero`, a FIFO) or
/// a summary beyond its cap: an error naming it, at once (it used to read 2 GB, or hang).
#[test]
fn compare_refuses_inputs_that_are_not_files_or_too_large() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    for dir in [&a, &b] {
        std::fs::create_dir_all(dir).unwrap();
        for f in ["summary.json", "strikes.csv"] {
            std::fs::copy(root().join("testdata/golden").join(f), dir.join(f)).unwrap();
        }
    }
    let swap = |name: &str, with: &dyn Fn(&Path)| {
        let p = a.join(name);
        std::fs::remove_file(&p).unwrap();
        with(&p);
    };
    swap("summary.json", &|p| {
        std::os::unix::fs::symlink("/dev/zero", p).unwrap()
    });
    let started = std::time::Instant::now();
    let o = wip(&["compare", "a", "b"], d.path());
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("a/summary.json: not a regular file (a summary is one)"),
        "{}",
        stderr(&o)
    );
    swap("summary.json", &|p| {
        assert!(Command::new("mkfifo").arg(p).status().unwrap().success())
    });
    let o = wip(&["compare", "a", "b"], d.path());
    assert!(
        stderr(&o).contains("a/summary.json: not a regular file"),
        "{}",
        stderr(&o)
    );
    swap("summary.json", &|p| {
        let f = std::fs::File::create(p).unwrap();
        f.set_len(65 << 20).unwrap();
    });
    let o = wip(&["compare", "a", "b"], d.path());
    assert!(
        stderr(&o).contains("a/summary.json: larger than 64 MiB: not a `wip analyze` summary"),
        "{}",
        stderr(&o)
    );
    swap("summary.json", &|p| {
        std::fs::copy(root().join("testdata/golden/summary.json"), p).unwrap();
    });
    swap("strikes.csv", &|p| {
        std::os::unix::fs::symlink("/dev/zero", p).unwrap()
    });
    let o = wip(&["compare", "a", "b"], d.path());
    assert!(
        stderr(&o).contains("a/strikes.csv: not a regular file (a strike table is one)"),
        "{}",
        stderr(&o)
    );
    assert!(started.elapsed().as_secs() < 20);
}

/// A manifest's `**` glob over a folder holding earlier outputs leaves wip's own files out (with
/// a warning), and one through two symbolic links back up the tree stops at its cap with an
/// error instead of running without end.
#[test]
fn a_manifest_glob_skips_wips_outputs_and_stops_in_a_symlink_loop() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("logs")).unwrap();
    std::fs::copy(
        root().join("testdata/rock1k.csv"),
        d.path().join("logs/rock1k.csv"),
    )
    .unwrap();
    std::fs::write(
        d.path().join("m.toml"),
        "[[run]]\nid = \"r\"\nfiles = [\"**/*.csv\"]\n",
    )
    .unwrap();
    let analyze = || {
        wip(
            &[
                "analyze",
                "--manifest",
                "m.toml",
                "--out",
                "results",
                "--quiet",
            ],
            d.path(),
        )
    };
    let first = analyze();
    assert!(first.status.success(), "{}", stderr(&first));
    let again = analyze();
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("run `r`: `**/*.csv` matches 2 files that wip writes (results/strikes.csv, results/summary.csv): left out"),
        "{}",
        stderr(&again)
    );
    std::os::unix::fs::symlink(".", d.path().join("logs/a")).unwrap();
    std::os::unix::fs::symlink(".", d.path().join("logs/b")).unwrap();
    let started = std::time::Instant::now();
    let o = analyze();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("run `r`: `**/*.csv` matches more than 100000 files (a symbolic link that points back up the folder tree makes `**` endless): name the files more narrowly"),
        "{}",
        stderr(&o)
    );
    assert!(started.elapsed().as_secs() < 60);
}

/// `wip compare` of a baseline of many strikes against none: the table lists 5 of the lost
/// strikes and the JUnit failure 100, each with the count of the rest (a million lost strikes
/// made a 38 MB JUnit file).
#[test]
fn a_report_lists_a_bounded_number_of_strikes() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let golden = std::fs::read_to_string(root().join("testdata/golden/strikes.csv")).unwrap();
    let mut lines = golden.lines();
    let header = lines.next().unwrap().to_string();
    let rock: Vec<&str> = lines.filter(|l| l.starts_with("rock1k,")).collect();
    let mut big = vec![header.clone()];
    for rep in 0..30 {
        for l in &rock {
            let mut c: Vec<String> = l.split(',').map(String::from).collect();
            c[2] = (big.len() - 1).to_string();
            c[3] = (c[3].parse::<f64>().unwrap() + rep as f64 * 60.0).to_string();
            big.push(c.join(","));
        }
    }
    std::fs::write(a.join("strikes.csv"), big.join("\n") + "\n").unwrap();
    std::fs::write(b.join("strikes.csv"), header + "\n").unwrap();
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("testdata/golden/summary.json")).unwrap(),
    )
    .unwrap();
    let mut one = summary.clone();
    one["runs"] = serde_json::json!([summary["runs"][1]]);
    for dir in [&a, &b] {
        std::fs::write(dir.join("summary.json"), one.to_string()).unwrap();
    }
    let o = wip(&["compare", "a", "b", "--junit", "j.xml"], d.path());
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let n = big.len() - 1;
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains(&format!("{n} lost: ")) && table.contains(&format!("; … {} more", n - 5)),
        "{table}"
    );
    let junit = std::fs::read_to_string(d.path().join("j.xml")).unwrap();
    assert!(
        junit.contains(&format!("; … {} more</failure>", n - 100)),
        "{junit}"
    );
    assert!(junit.len() < 20_000, "{} bytes", junit.len());
}
