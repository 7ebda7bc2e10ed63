//! `wip watch`: a live source gives the strikes of `wip analyze --norm window:30s` on the
//! finished log, row by row as they happen.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wip_telemetry::table::CsvTable;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn wip() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wip"));
    c.current_dir(root());
    c
}

/// `(t0_s, class, e_p_j)` of each strike of a strike table, read by column name.
fn strikes(table: &CsvTable) -> Vec<(String, String, String)> {
    let (t0, class, ep) = (
        table.column("t0_s").unwrap(),
        table.column("class").unwrap(),
        table.column("e_p_j").unwrap(),
    );
    table
        .rows
        .iter()
        .map(|r| (r[t0].clone(), r[class].clone(), r[ep].clone()))
        .collect()
}

/// The strikes of `wip analyze --norm window:30s` on a finished log.
fn analysed(log: &str) -> (Vec<(String, String, String)>, PathBuf, tempfile::TempDir) {
    let d = tempfile::tempdir().unwrap();
    let o = wip()
        .args(["analyze", log, "--norm", "window:30s", "--quiet", "--out"])
        .arg(d.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = CsvTable::read(&d.path().join("strikes.csv")).unwrap();
    (strikes(&t), d.path().to_path_buf(), d)
}

/// The rows a `wip watch` printed, as a table.
fn printed(stdout: &str, dir: &Path) -> CsvTable {
    let p = dir.join("printed.csv");
    std::fs::write(&p, stdout).unwrap();
    CsvTable::read(&p).unwrap()
}

/// Each committed CSV log piped through `wip watch -` at 10x real time in 10 ms pieces: the same
/// strikes as the finished log's analysis; the `--out` outputs equal `wip analyze`'s (but the
/// run id, the file names and the provenance). The lag of each row behind the feeder, in log
/// time, is printed (it depends on the machine, so it is reported, not asserted; the driver's
/// own bound is asserted in samples by wip-analyze's streaming tests).
#[test]
fn piped_logs_give_the_strikes_of_the_finished_log() {
    for (log, rate) in [
        ("testdata/rock1k.csv", 1000.0),
        ("testdata/lc50k.csv", 50_000.0),
    ] {
        let (want, want_dir, _keep) = analysed(log);
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        let mut child = wip()
            .args(["watch", "-", "--run-id", "live", "--out"])
            .arg(&out)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let text = std::fs::read_to_string(root().join(log)).unwrap();
        let lines: Vec<String> = text.lines().map(|l| format!("{l}\n")).collect();
        let written = Arc::new(AtomicUsize::new(0));
        let mut stdin = child.stdin.take().unwrap();
        let fed = written.clone();
        let feeder = std::thread::spawn(move || {
            // 10 ms of log per piece, written every 1 ms of wall time: 10x real time.
            let per_piece = (rate * 0.01) as usize;
            let start = Instant::now();
            for (k, piece) in lines.chunks(per_piece).enumerate() {
                let due = start + Duration::from_millis(k as u64);
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                stdin.write_all(piece.concat().as_bytes()).unwrap();
                stdin.flush().unwrap();
                fed.fetch_add(piece.len(), Ordering::SeqCst);
            }
        });
        let mut rows = String::new();
        let mut lags = Vec::new();
        let comments = text.lines().take_while(|l| l.starts_with('#')).count() + 1;
        for line in BufReader::new(child.stdout.take().unwrap()).lines() {
            let line = line.unwrap();
            let lines_fed = written.load(Ordering::SeqCst);
            if !rows.is_empty() {
                let t0: f64 = line.split(',').nth(3).unwrap().parse().unwrap();
                let log_fed = lines_fed.saturating_sub(comments) as f64 / rate;
                lags.push(log_fed - t0);
            }
            rows.push_str(&line);
            rows.push('\n');
        }
        feeder.join().unwrap();
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got = strikes(&printed(&rows, d.path()));
        assert_eq!(got, want, "{log}: the printed strikes");
        lags.sort_by(f64::total_cmp);
        if !lags.is_empty() {
            eprintln!(
                "{log}: {} rows, lag behind the feeder median {:.3} s, max {:.3} s of log",
                lags.len(),
                lags[lags.len() / 2],
                lags[lags.len() - 1]
            );
        }
        // The final outputs are those of `wip analyze` with the same normalisation.
        let a = CsvTable::read(&want_dir.join("strikes.csv")).unwrap();
        let b = CsvTable::read(&out.join("strikes.csv")).unwrap();
        let drop_names =
            |t: &CsvTable| -> Vec<Vec<String>> { t.rows.iter().map(|r| r[2..].to_vec()).collect() };
        assert_eq!(drop_names(&a), drop_names(&b), "{log}: --out strike table");
        let runs = |d: &Path| -> serde_json::Value {
            let v: serde_json::Value =
                serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap();
            let mut r = v["runs"][0].clone();
            r["run_id"] = serde_json::Value::Null;
            r["files"] = serde_json::Value::Null;
            // The diagnostics name the file (`<stdin>` for a pipe), then say the same.
            if let Some(d) = r["diagnostics"].as_str() {
                r["diagnostics"] = d.split_once(": ").map_or(d, |(_, rest)| rest).into();
            }
            r
        };
        assert_eq!(runs(&want_dir), runs(&out), "{log}: --out summary");
    }
}

/// The first half of the committed rock log (27 s), as `DIR/rig.csv`: a file that stopped
/// growing.
fn half_rock_log(dir: &Path) -> PathBuf {
    let live = dir.join("rig.csv");
    let text = std::fs::read_to_string(root().join("testdata/rock1k.csv")).unwrap();
    let half = text.len() / 2;
    let cut = text[..half].rfind('\n').unwrap() + 1;
    std::fs::write(&live, &text[..cut]).unwrap();
    live
}

/// A file another process appends to (a CSV row by row, an MCAP byte range by byte range with
/// its summary section last) gives the strikes of the finished file.
#[test]
fn a_growing_file_is_followed() {
    for log in ["testdata/rock1k.csv", "testdata/rock1k.mcap"] {
        let (want, _, _keep) = analysed(log);
        let d = tempfile::tempdir().unwrap();
        let live = d.path().join(Path::new(log).file_name().unwrap());
        let bytes = std::fs::read(root().join(log)).unwrap();
        std::fs::write(&live, &bytes[..4096]).unwrap();
        let child = wip()
            .args(["watch", "--idle", "2"])
            .arg(&live)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let writer = {
            let live = live.clone();
            std::thread::spawn(move || {
                let mut f = std::fs::OpenOptions::new()
                    .append(true)
                    .open(&live)
                    .unwrap();
                for piece in bytes[4096..].chunks(16 * 1024) {
                    f.write_all(piece).unwrap();
                    f.flush().unwrap();
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
        };
        writer.join().unwrap();
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got = strikes(&printed(&String::from_utf8_lossy(&o.stdout), d.path()));
        assert_eq!(got, want, "{log}");
    }
}

/// Ctrl-C while following a file with `--out`: the outputs are complete for what was seen.
#[test]
fn ctrl_c_leaves_complete_outputs_of_what_was_seen() {
    stopped_by_a_signal_leaves_complete_outputs(libc::SIGINT);
}

/// SIGTERM (a service manager stopping it) is handled like Ctrl-C.
#[test]
fn sigterm_leaves_complete_outputs_of_what_was_seen() {
    stopped_by_a_signal_leaves_complete_outputs(libc::SIGTERM);
}

/// `wip watch` following `live` (waiting up to 600 s for growth) without the self-calibration,
/// writing `--out out`; its stdout and stderr piped.
fn watch_with_out(live: &Path, out: &Path) -> std::process::Child {
    wip()
        .args([
            "watch",
            "--idle",
            "600",
            "--self-calibration",
            "off",
            "--out",
        ])
        .arg(out)
        .arg(live)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Standard output closing (`wip watch … | head`) stops it like Ctrl-C: the outputs of what was
/// read are written, exit 0.
#[test]
fn a_closed_stdout_leaves_complete_outputs() {
    let d = tempfile::tempdir().unwrap();
    let live = half_rock_log(d.path());
    let out = d.path().join("out");
    let mut child = watch_with_out(&live, &out);
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("wip watch: standard output closed: stopping, as on Ctrl-C"),
        "{err}"
    );
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(v["runs"][0]["n_total"].as_u64().unwrap() > 0, "{v}");
}

fn stopped_by_a_signal_leaves_complete_outputs(signal: libc::c_int) {
    let d = tempfile::tempdir().unwrap();
    let live = half_rock_log(d.path());
    let out = d.path().join("out");
    // Without the self-calibration, which holds the first 120 s of log before the first row
    // (the next test interrupts that hold).
    let mut child = watch_with_out(&live, &out);
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let header = lines.next().unwrap().unwrap();
    assert!(header.starts_with("run_id,file,strike,t0_s"), "{header}");
    for _ in 0..10 {
        lines.next().unwrap().unwrap();
    }
    // SAFETY: kill(2) with a valid pid and signal number.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
    let rest: Vec<String> = lines.map(Result::unwrap).collect();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed_rows = 10 + rest.len();
    let table = CsvTable::read(&out.join("strikes.csv")).unwrap();
    assert_eq!(table.rows.len(), printed_rows);
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["runs"][0]["n_total"].as_u64(), Some(printed_rows as u64));
    assert_eq!(v["provenance"]["command"], "watch");
}

/// Ctrl-C while the self-calibration holds the first 120 s of a file that stopped growing: the
/// fit is made on what was read, and its strikes are printed and written, as `wip analyze` finds
/// them in the same stretch.
#[test]
fn ctrl_c_during_the_calibration_hold_analyses_what_was_read() {
    let d = tempfile::tempdir().unwrap();
    let live = half_rock_log(d.path());
    let out = d.path().join("out");
    let child = wip()
        .args(["watch", "--idle", "600", "--out"])
        .arg(&out)
        .arg(&live)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: kill(2) with a valid pid and signal number.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("analysed with the hammer gauge zero"), "{err}");
    let printed = CsvTable::read(&{
        let p = d.path().join("printed.csv");
        std::fs::write(&p, &o.stdout).unwrap();
        p
    })
    .unwrap();
    let (want, _, _keep) = analysed(live.to_str().unwrap());
    assert_eq!(strikes(&printed), want, "the strikes of the stretch read");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["runs"][0]["n_total"].as_u64(), Some(want.len() as u64));
    assert!(
        v["runs"][0]["hammer_gain_sd"].as_f64().unwrap() > 0.0,
        "fitted"
    );
}

#[test]
fn global_normalisation_is_a_usage_error() {
    let o = wip()
        .args(["watch", "-", "--norm", "global"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("use --norm window:DUR"));
}

/// A LabVIEW file is recognised as for `wip analyze` and refused live, not read as CSV.
#[test]
fn tdms_and_lvm_are_not_followed() {
    for (file, format) in [
        ("fuzz/corpus/tdms/rock_segments.tdms", "TDMS"),
        ("fuzz/corpus/lvm/rock.lvm", "LVM"),
    ] {
        let o = wip().args(["watch", "--idle", "1", file]).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{file}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("a {format} file cannot be followed live")),
            "{file}: {err}"
        );
    }
}

/// A file that does not exist yet is waited for (with a message), then followed.
#[test]
fn a_file_that_does_not_exist_yet_is_waited_for() {
    let d = tempfile::tempdir().unwrap();
    let late = d.path().join("late.csv");
    let child = wip()
        .args(["watch", "--idle", "3", "--self-calibration", "off"])
        .arg(&late)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let staged = d.path().join("staged.csv");
    std::fs::copy(root().join("testdata/rock1k.csv"), &staged).unwrap();
    std::fs::rename(&staged, &late).unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("does not exist yet: waiting for it"), "{err}");
    let rows = String::from_utf8_lossy(&o.stdout).lines().count();
    assert_eq!(rows, 1 + 100, "the header and the log's strikes");
}

/// A followed file truncated under the reader and written on (logrotate's `copytruncate`, with
/// a writer that appends and with one that writes at its old offset, leaving the file sparse):
/// said, and read on from its start: every strike of the log is printed.
#[test]
fn a_truncated_file_is_read_on_from_its_start() {
    for appends in [true, false] {
        let d = tempfile::tempdir().unwrap();
        let live = d.path().join("rig.csv");
        let text = std::fs::read_to_string(root().join("testdata/rock1k.csv")).unwrap();
        let cut = text[..text.len() / 2].rfind('\n').unwrap() + 1;
        std::fs::write(&live, &text[..cut]).unwrap();
        let mut f = std::fs::OpenOptions::new()
            .write(!appends)
            .append(appends)
            .open(&live)
            .unwrap();
        if !appends {
            use std::io::Seek;
            f.seek(std::io::SeekFrom::End(0)).unwrap();
        }
        let child = wip()
            .args(["watch", "--idle", "2", "--self-calibration", "off"])
            .arg(&live)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        // The copy is taken elsewhere; the file is emptied and the writer goes on.
        std::fs::OpenOptions::new()
            .write(true)
            .open(&live)
            .unwrap()
            .set_len(0)
            .unwrap();
        // The writer goes on at its pace (the reader looks every 20 ms; a file refilled beyond
        // what was read before it looks is not seen to be truncated).
        std::thread::sleep(Duration::from_millis(300));
        for piece in text.as_bytes()[cut..].chunks(64 * 1024) {
            f.write_all(piece).unwrap();
            f.flush().unwrap();
            std::thread::sleep(Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("rig.csv was truncated under the reader (logrotate's copytruncate?): reading on from its start"),
            "{err}"
        );
        let rows = String::from_utf8_lossy(&o.stdout).lines().count() - 1;
        assert_eq!(
            rows, 100,
            "appends {appends}: every strike of the log\n{err}"
        );
    }
}

/// A CSV on standard input cut within its last record: the cut line is left out, with a
/// warning, wherever the cut falls (it was an error, or a shorter number read silently).
#[test]
fn a_record_cut_at_the_end_of_stdin_is_left_out() {
    let text = std::fs::read(root().join("testdata/rock1k.csv")).unwrap();
    // Cut after a line end, in a number, and after a number's first digits.
    for (cut, samples, warned) in [
        (300_000, 14102, false),
        (300_003, 14102, true),
        (299_990, 14101, true),
    ] {
        let mut child = wip()
            .args(["watch", "-", "--self-calibration", "off"])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(&text[..cut]).unwrap();
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{cut}: {err}");
        assert!(
            err.contains(&format!("wip watch: {samples} samples")),
            "{cut}: {err}"
        );
        assert_eq!(
            err.contains("<stdin>: the input ends within a line (its last record cut): that line is left out"),
            warned,
            "{cut}: {err}"
        );
    }
}
