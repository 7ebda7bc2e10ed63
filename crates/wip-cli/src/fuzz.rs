//! Mutation fuzzing of the telemetry readers, the analysis and the manifest parser, as tests.
//!
//! Each target starts from the committed corpus (`fuzz/corpus/<target>/`) and mutates it: bit
//! flips, random bytes, deleted, duplicated and inserted ranges, truncation, splices of two
//! inputs, and, for text, hostile tokens (`1e309`, `nan`, `-`, a lone comma, a huge line). An
//! input whose outcome (the first words of its error, or the sample count's order of magnitude)
//! has not been seen joins the pool, a crude stand-in for coverage feedback. Every input is
//! read to the end through the same code `wip analyze` uses.
//!
//! Checks: no panic (a panicking input is saved under `target/fuzz-crashes/` and the test
//! fails); no hang (a watchdog aborts, naming the input file, if one input takes over 30 s);
//! bounded memory (the readers' caps; a runaway allocation aborts the test).
//!
//! `WIP_FUZZ_SECONDS` sets the time per target (default 3 s, what CI runs; the README reports
//! 10-minute runs). `WIP_FUZZ_SEED` picks the generator seed.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wip_model::rng::Rng;

fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.sort();
    files.iter().map(|f| std::fs::read(f).unwrap()).collect()
}

fn pick(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n.max(1) as u64) as usize
}

const TOKENS: [&[u8]; 12] = [
    b"1e309", b"nan", b"-", b",", b"\n", b"\r\n", b"null", b"-1e308", b"0x10", b"#", b"\"", b"inf",
];

/// Hostile pieces of paths and run ids, for the manifest and output-path target.
const PATH_TOKENS: [&[u8]; 12] = [
    b"../",
    b"/",
    b"|",
    b"\n",
    b"\0",
    b"/tmp/wip-fuzz-abs",
    b"..",
    b"\\",
    b"\"",
    b"#!run-id ../../x\n",
    b"#!out ../\n",
    b"#!plots\n",
];

/// One mutation of `a` (with `b` for splices); `tokens` are the hostile text pieces inserted.
fn mutate(rng: &mut Rng, a: &[u8], b: &[u8], text: bool, tokens: &[&[u8]]) -> Vec<u8> {
    let mut x = a.to_vec();
    let rounds = 1 + pick(rng, 4);
    for _ in 0..rounds {
        let n = x.len();
        match pick(rng, if text { 9 } else { 8 }) {
            0 if n > 0 => {
                let i = pick(rng, n);
                x[i] ^= 1 << pick(rng, 8);
            }
            1 if n > 0 => {
                let i = pick(rng, n);
                x[i] = rng.next_u64() as u8;
            }
            2 if n > 0 => {
                let i = pick(rng, n);
                let len = pick(rng, (n - i).min(256)) + 1;
                x.drain(i..(i + len).min(n));
            }
            3 if n > 0 => {
                let i = pick(rng, n);
                let len = (pick(rng, 512) + 1).min(n - i);
                let copy = x[i..i + len].to_vec();
                let at = pick(rng, n);
                x.splice(at..at, copy);
            }
            4 => {
                let at = pick(rng, n + 1);
                let junk: Vec<u8> = (0..pick(rng, 16) + 1)
                    .map(|_| rng.next_u64() as u8)
                    .collect();
                x.splice(at..at, junk);
            }
            5 if n > 0 => x.truncate(pick(rng, n)),
            6 if !b.is_empty() => {
                let cut = pick(rng, n + 1);
                let from = pick(rng, b.len());
                x.truncate(cut);
                x.extend_from_slice(&b[from..]);
            }
            7 if n >= 8 => {
                // An absurd little-endian length somewhere (MCAP record lengths are u64 LE).
                let i = pick(rng, n - 7);
                let v: u64 = [u64::MAX, 1 << 40, 1 << 31, 0][pick(rng, 4)];
                x[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            8 => {
                let at = pick(rng, n + 1);
                let t = tokens[pick(rng, tokens.len())];
                if pick(rng, 50) == 0 {
                    // A very long line.
                    x.splice(at..at, std::iter::repeat_n(b'7', 3 << 20));
                } else {
                    x.splice(at..at, t.iter().copied());
                }
            }
            _ => {}
        }
    }
    x
}

/// Run `target` for the configured time; returns (executions, seconds).
pub fn fuzz(target: &str, ext: &str, text: bool, run: impl Fn(&Path) -> String) -> (u64, f64) {
    fuzz_with(target, ext, text, &TOKENS, run)
}

/// [`fuzz`] with the hostile text pieces `tokens`.
fn fuzz_with(
    target: &str,
    ext: &str,
    text: bool,
    tokens: &[&[u8]],
    run: impl Fn(&Path) -> String,
) -> (u64, f64) {
    let secs: f64 = std::env::var("WIP_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let seed: u64 = std::env::var("WIP_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let mut rng = Rng::new(seed ^ target.len() as u64);
    let mut pool = corpus(target);
    assert!(!pool.is_empty(), "empty corpus for {target}");
    let work = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-work");
    std::fs::create_dir_all(&work).unwrap();
    // Named by the process too: two runs at once (CI and a long run) must not share an input.
    let input = work.join(format!("current-{target}-{}.{ext}", std::process::id()));
    let crashes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-crashes");
    // Watchdog: abort, naming the input, if one execution takes too long.
    let beat = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicU64::new(0));
    {
        let (beat, done, input) = (beat.clone(), done.clone(), input.clone());
        std::thread::spawn(move || {
            let mut last = (0, Instant::now());
            while done.load(Ordering::Relaxed) == 0 {
                std::thread::sleep(Duration::from_millis(500));
                let b = beat.load(Ordering::Relaxed);
                if b != last.0 {
                    last = (b, Instant::now());
                } else if last.1.elapsed() > Duration::from_secs(30) {
                    eprintln!("fuzz: hang on {} (kept for reproduction)", input.display());
                    std::process::abort();
                }
            }
        });
    }
    let mut seen: HashSet<String> = HashSet::new();
    let (start, mut execs, mut failures) = (Instant::now(), 0u64, Vec::new());
    while start.elapsed().as_secs_f64() < secs {
        let (i, j) = (pick(&mut rng, pool.len()), pick(&mut rng, pool.len()));
        let data = if execs < pool.len() as u64 {
            pool[execs as usize].clone()
        } else {
            mutate(&mut rng, &pool[i], &pool[j], text, tokens)
        };
        std::fs::write(&input, &data).unwrap();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&input)));
        execs += 1;
        beat.store(execs, Ordering::Relaxed);
        match outcome {
            Ok(sig) => {
                if seen.insert(sig) && data.len() < 1 << 20 && pool.len() < 4096 {
                    pool.push(data);
                }
            }
            Err(_) => {
                std::fs::create_dir_all(&crashes).unwrap();
                let f = crashes.join(format!("{target}-{execs}.{ext}"));
                std::fs::write(&f, &data).unwrap();
                failures.push(f);
            }
        }
    }
    done.store(1, Ordering::Relaxed);
    let _ = std::fs::remove_file(&input);
    let t = start.elapsed().as_secs_f64();
    eprintln!(
        "fuzz {target}: {execs} executions in {t:.1} s ({:.0}/s), {} distinct outcomes, pool {}",
        execs as f64 / t,
        seen.len(),
        pool.len()
    );
    assert!(failures.is_empty(), "{target}: panics on {failures:?}");
    (execs, t)
}

/// Most sample times a read keeps for the subset check (the inputs are small; a pathological
/// one that yields more is only read, not compared).
const MAX_CHECKED_SAMPLES: usize = 1 << 22;

/// One read of a telemetry file through [`wip_telemetry::open`].
struct Read {
    /// The sample times in ns, in order, or `None` past [`MAX_CHECKED_SAMPLES`].
    times_ns: Option<Vec<i64>>,
    samples: u64,
    /// The error that ended the read (at the open or later).
    error: Option<anyhow::Error>,
}

fn read_range(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Read {
    let mut r = Read {
        times_ns: Some(Vec::new()),
        samples: 0,
        error: None,
    };
    let mut src = match wip_telemetry::open(path, range_s.into()) {
        Ok(s) => s,
        Err(e) => {
            r.error = Some(e.into());
            return r;
        }
    };
    let period_ns = src.header().period_ns as i64;
    loop {
        match src.next_block() {
            Ok(Some(b)) => {
                r.samples += b.len() as u64;
                if r.samples as usize > MAX_CHECKED_SAMPLES {
                    r.times_ns = None;
                }
                if let Some(t) = r.times_ns.as_mut() {
                    t.extend((0..b.len() as i64).map(|i| b.t0_ns + i * period_ns));
                }
            }
            Ok(None) => return r,
            Err(e) => {
                r.error = Some(e.into());
                return r;
            }
        }
    }
}

/// The furthest time `wip convert --from/--to` lets through, s (its `MAX_TIME_S`).
const CLI_MAX_TIME_S: f64 = 9.0e9;

/// Time ranges to read `data` with, picked from its bytes: around the times the full read saw
/// (first, a middle one, the last, a nanosecond either side) and hostile ones within what the
/// command line admits (±9e9 s, 0, the smallest positive float, negative times, empty ranges,
/// from after to), and bounds beyond it (NaN, infinities, ±1e300, 9.3e9 s, whose nanoseconds
/// overflow `i64`): the readers clamp a bound beyond ±2^62 ns and refuse a NaN one.
fn ranges_for(data: &[u8], times_ns: &[i64]) -> Vec<(Option<f64>, Option<f64>)> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    let mut rng = Rng::new(h);
    let s = |ns: i64| ns as f64 * 1e-9;
    let mut picks: Vec<Option<f64>> = vec![
        None,
        Some(CLI_MAX_TIME_S),
        Some(-CLI_MAX_TIME_S),
        Some(-1.0),
        Some(0.0),
        Some(f64::MIN_POSITIVE),
        Some(f64::NAN),
        Some(f64::INFINITY),
        Some(f64::NEG_INFINITY),
        Some(1e300),
        Some(-1e300),
        Some(9.3e9),
    ];
    if let (Some(&first), Some(&last)) = (times_ns.first(), times_ns.last()) {
        let mid = times_ns[times_ns.len() / 2];
        for t in [first, mid, last] {
            picks.extend([Some(s(t)), Some(s(t) - 1e-9), Some(s(t) + 1e-9)]);
        }
        picks.push(Some(s(first + (last - first) / 3)));
    }
    (0..3)
        .map(|_| {
            (
                picks[pick(&mut rng, picks.len())],
                picks[pick(&mut rng, picks.len())],
            )
        })
        .collect()
}

/// The outcome of reading a telemetry file to the end, as a short signature; then the same file
/// read again through time ranges picked from it ([`ranges_for`]). A range read must not panic,
/// and when the full read went to the end without error, every sample a range read returns is
/// one of the full read's (by time) and, for bounds within ±9e9 s, lies within the range.
fn read_all(path: &Path) -> String {
    let full = read_range(path, (None, None));
    let sig = match &full.error {
        Some(e) => signature(e),
        None => format!("ok {}", (full.samples as f64 + 1.0).log2() as u32),
    };
    let data = std::fs::read(path).unwrap_or_default();
    let times = full.times_ns.as_deref().unwrap_or(&[]);
    let mut ranged = Vec::new();
    for range in ranges_for(&data, times) {
        let r = read_range(path, range);
        ranged.push(if r.error.is_some() { 'e' } else { 'o' });
        let (Some(all), Some(part), None) = (&full.times_ns, &r.times_ns, &full.error) else {
            continue;
        };
        let mut sorted = all.clone();
        sorted.sort_unstable();
        for &t in part {
            assert!(
                sorted.binary_search(&t).is_ok(),
                "range {range:?}: sample at {t} ns is not one of the full read's"
            );
            let t_s = t as f64 * 1e-9;
            let admitted = |b: Option<f64>| b.is_none_or(|x| x.abs() <= CLI_MAX_TIME_S);
            if admitted(range.0) && admitted(range.1) {
                assert!(
                    range.0.is_none_or(|f| t_s >= f - 1e-9)
                        && range.1.is_none_or(|to| t_s <= to + 1e-9),
                    "range {range:?}: sample at {t} ns is outside it"
                );
            }
        }
    }
    format!("{sig} {}", ranged.iter().collect::<String>())
}

/// A digest of everything an MCAP read on `threads` gives: the header, each block's time,
/// length, values (FNV-1a of their bits, running) and the read offset after it, the error that
/// ended the read with its position, the report, the warnings and the final read offset.
fn mcap_read_on(path: &Path, range_s: (Option<f64>, Option<f64>), threads: usize) -> String {
    use std::fmt::Write as _;
    use wip_telemetry::BlockSource as _;
    let mut src = match wip_telemetry::mcap::McapSource::open(path, range_s.into()) {
        Ok(s) => s,
        Err(e) => return format!("open: {e} {:?}", e.at),
    };
    src.set_decode_threads(threads);
    let mut out = format!("{:?}\n", src.header());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let end = loop {
        match src.next_block() {
            Ok(Some(b)) => {
                for x in b.values.iter().flatten() {
                    h = (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3);
                }
                let _ = writeln!(out, "{} {} {h:x} {}", b.t0_ns, b.len(), src.bytes_read());
            }
            Ok(None) => break "end".to_string(),
            Err(e) => break format!("{e} {:?}", e.at),
        }
    };
    let _ = writeln!(
        out,
        "{end}\n{:?}\n{:?} {}",
        src.report(),
        src.describe(),
        src.bytes_read()
    );
    out
}

/// A CSV file read by the fast path (on 1 and 2 threads, in 1 MiB and in 61-byte chunks, so
/// that a small input crosses many chunk boundaries) gives exactly the row-by-row reader's
/// blocks, report and error.
fn csv_paths_agree(path: &Path) {
    use wip_telemetry::csv::CsvSource;
    use wip_telemetry::BlockSource;
    type Read = (
        Vec<(i64, Vec<Vec<u64>>)>,
        wip_telemetry::ReadReport,
        Option<String>,
    );
    let drain = |src: std::result::Result<CsvSource, wip_telemetry::TelemetryError>,
                 setup: &dyn Fn(&mut CsvSource)|
     -> std::result::Result<Read, String> {
        let mut src = src.map_err(|e| e.to_string())?;
        setup(&mut src);
        let mut blocks = Vec::new();
        let error = loop {
            match src.next_block() {
                Ok(Some(b)) => blocks.push((
                    b.t0_ns,
                    b.values
                        .iter()
                        .map(|v| v.iter().map(|x| x.to_bits()).collect())
                        .collect(),
                )),
                Ok(None) => break None,
                Err(e) => break Some(e.to_string()),
            }
        };
        Ok((blocks, src.report().clone(), error))
    };
    let reference = drain(
        CsvSource::open_row_by_row(path, wip_telemetry::TimeRange::ALL),
        &|_| {},
    );
    for (threads, chunk) in [(1, None), (2, Some(61))] {
        let fast = drain(
            CsvSource::open_range(path, wip_telemetry::TimeRange::ALL),
            &|s| {
                s.set_decode_threads(threads);
                if let Some(c) = chunk {
                    s.set_chunk_bytes(c);
                }
            },
        );
        assert!(
            fast == reference,
            "the fast path ({threads} threads, chunks {chunk:?}) and the row-by-row reader differ"
        );
    }
}

/// The first words of an error without numbers and paths, so that outcomes group by kind.
fn signature(e: &anyhow::Error) -> String {
    let s = format!("{e:#}");
    let s = s.split_once(": ").map_or(s.as_str(), |(_, r)| r);
    s.split_whitespace()
        .take(6)
        .filter(|w| !w.chars().any(|c| c.is_ascii_digit()))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Every entry under `dir` (recursively, symbolic links not followed) with its kind and, for a
/// file, its length and modification time.
fn snapshot(dir: &Path) -> std::collections::BTreeMap<PathBuf, String> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let Ok(m) = std::fs::symlink_metadata(&p) else {
                continue;
            };
            let what = if m.is_dir() {
                stack.push(p.clone());
                "dir".to_string()
            } else {
                format!("file {} {:?}", m.len(), m.modified().ok())
            };
            out.insert(p, what);
        }
    }
    out
}

/// `p` with `.` and `..` resolved by spelling, never above `floor` (a `..` there is dropped).
fn lexical(floor: &Path, p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = floor.to_path_buf();
    let rel = p.strip_prefix(floor).unwrap_or(p);
    for c in rel.components() {
        match c {
            Component::ParentDir if out != floor => {
                out.pop();
            }
            Component::Normal(n) => out.push(n),
            _ => {}
        }
    }
    out
}

/// One case of the manifest and output-path target, from a fuzz input: a campaign manifest whose
/// lines `#!out PATH` (the `--out` directory, below the case's folder), `#!run-id ID` (then the
/// log is given on the command line with this `--run-id` instead of the manifest) and `#!plots`
/// (draw the figures too) set the command line. `**` is read as `*`, so that no glob walks the
/// whole file system.
struct OutCase {
    manifest: Vec<u8>,
    out: PathBuf,
    run_id: Option<std::ffi::OsString>,
    plots: bool,
}

impl OutCase {
    fn parse(data: &[u8]) -> Self {
        use std::os::unix::ffi::OsStrExt;
        let mut case = OutCase {
            manifest: Vec::new(),
            out: PathBuf::from("out"),
            run_id: None,
            plots: false,
        };
        for line in data.split(|&b| b == b'\n') {
            if let Some(v) = line.strip_prefix(b"#!out ") {
                case.out = PathBuf::from(std::ffi::OsStr::from_bytes(v));
            } else if let Some(v) = line.strip_prefix(b"#!run-id ") {
                case.run_id = Some(std::ffi::OsStr::from_bytes(v).to_os_string());
            } else if line.starts_with(b"#!plots") {
                case.plots = true;
            }
        }
        let mut m = data.to_vec();
        while let Some(i) = m.windows(2).position(|w| w == b"**") {
            m.remove(i);
        }
        case.manifest = m;
        case
    }
}

/// Run `wip analyze` on the case in `root/case` (a fresh folder holding the manifest and the
/// tiny log `tiny.csv`) and check that it wrote nothing in `root` outside its `--out` directory
/// (nor anything but the folders spelled by the `--out` path on the way). Returns the outcome's
/// signature.
fn analyze_case(root: &Path, log: &[u8], data: &[u8]) -> String {
    use std::ffi::OsString;
    let case = OutCase::parse(data);
    let dir = root.join("case");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tiny.csv"), log).unwrap();
    let manifest = dir.join("m.toml");
    std::fs::write(&manifest, &case.manifest).unwrap();
    // `--out` below the case's folder: an absolute path is taken as relative to it; a path whose
    // `..` would climb above `root` is replaced by its spelling resolved there, with the `..`
    // that climb dropped. Otherwise it is passed as spelt, `..` and all.
    let rel: PathBuf = case
        .out
        .components()
        .filter(|c| !matches!(c, std::path::Component::RootDir))
        .collect();
    let raw = dir.join(&rel);
    let mut depth = 0i64;
    let mut climbs = false;
    for c in rel.components() {
        match c {
            std::path::Component::ParentDir => depth -= 1,
            std::path::Component::Normal(_) => depth += 1,
            _ => {}
        }
        // `dir` is one level below `root`.
        climbs |= depth < -1;
    }
    let out = if climbs { lexical(root, &raw) } else { raw };
    // The folders `create_dir_all` makes on the way: every prefix of the path as spelt.
    let mut allowed_dirs = vec![];
    let mut prefix = PathBuf::new();
    for c in out.components() {
        prefix.push(c);
        allowed_dirs.push(lexical(root, &prefix));
    }
    let out_dir = lexical(root, &out);
    let before = snapshot(root);
    let mut args: Vec<OsString> = vec!["wip".into(), "analyze".into()];
    match &case.run_id {
        Some(id) => {
            args.push(dir.join("tiny.csv").into());
            args.push("--run-id".into());
            args.push(id.clone());
        }
        None => {
            args.push("--manifest".into());
            args.push(manifest.into());
        }
    }
    args.extend(["--quiet".into(), "--threads".into(), "1".into()]);
    if case.plots {
        args.push("--plots".into());
    }
    args.push("--out".into());
    args.push(out.clone().into());
    let sig = match <crate::Cli as clap::Parser>::try_parse_from(&args) {
        Err(e) => format!("usage {:?}", e.kind()),
        Ok(cli) => match crate::run(cli) {
            Ok(code) => format!("exit {code:?}"),
            Err(e) => {
                let text = crate::cmd::error_text(&e);
                assert!(!text.trim().is_empty(), "an empty error message");
                format!("error {}", signature(&e))
            }
        },
    };
    let after = snapshot(root);
    for (p, what) in &after {
        let on_the_way = what == "dir" && allowed_dirs.contains(p);
        assert!(
            p.starts_with(&out_dir) || on_the_way || before.get(p) == Some(what),
            "--out {}: {} ({what}) written outside it",
            out.display(),
            p.display()
        );
    }
    for p in before.keys() {
        assert!(
            p.starts_with(&out_dir) || after.contains_key(p),
            "--out {}: {} removed outside it",
            out.display(),
            p.display()
        );
    }
    sig
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CSV reader, and for inputs it reads, the whole `wip analyze` file path (the single
    /// pass, the pieces, the detector on whatever samples come out), checked against the
    /// analysis with a first pass.
    #[test]
    fn fuzz_csv_reader_and_analysis() {
        use crate::cmd::analyze::analysis_hammer;
        use wip_analyze::analyze_file;
        use wip_analyze::driver::{analyze_file_with_first_pass, Exec};
        use wip_telemetry::Channels;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let hammer = analysis_hammer(1.75).unwrap();
        let cfg = wip_analyze::config::AnalysisConfig::default();
        let progress = crate::cmd::analyze::progress::Progress::new(0, 1, true);
        fuzz("csv", "csv", true, |p| {
            csv_paths_agree(p);
            let sig = read_all(p);
            if sig.starts_with("ok") {
                let ch = Channels::default();
                let once = analyze_file(p, &ch, &cfg, &hammer, Exec::Pool(&pool), &progress);
                let twice =
                    analyze_file_with_first_pass(p, &ch, &cfg, &hammer, Exec::Pool(&pool), &());
                match (once, twice) {
                    (Ok(out), Ok(reference)) => {
                        assert_eq!(out.strikes, reference.strikes, "single pass");
                        assert_eq!(
                            out.error.map(|e| e.to_string()),
                            reference.error.map(|e| e.to_string())
                        );
                        let n = out.strikes.records.len();
                        return format!("{sig} strikes {n} reads {}", out.reads);
                    }
                    (Err(e), Err(r)) => {
                        assert_eq!(e.to_string(), r.to_string(), "single pass");
                        return format!("{sig} analysis {}", signature(&e.into()));
                    }
                    (a, b) => panic!(
                        "single pass {:?} against first pass {:?}",
                        a.map(|p| p.reads),
                        b.map(|p| p.reads)
                    ),
                }
            }
            sig
        });
    }

    /// The MCAP reader, with chunk workers (2 threads) checked against 1 thread on the full
    /// read and on a range.
    #[test]
    fn fuzz_mcap_reader() {
        fuzz("mcap", "mcap", false, |p| {
            for range in [(None, None), (Some(0.01), Some(1.0))] {
                let one = mcap_read_on(p, range, 1);
                assert_eq!(mcap_read_on(p, range, 2), one, "range {range:?}");
            }
            read_all(p)
        });
    }

    #[test]
    fn fuzz_tdms_reader() {
        fuzz("tdms", "tdms", false, read_all);
    }

    #[test]
    fn fuzz_lvm_reader() {
        fuzz("lvm", "lvm", true, read_all);
    }

    /// Hostile manifests, `--out` paths and run ids (`../`, `/`, `|`, newlines, NUL, absolute
    /// paths, very long names) through the whole `wip analyze` path on a tiny log: no panic, a
    /// clear error or success, and nothing written outside `--out`.
    #[test]
    fn fuzz_manifest_out_and_run_ids() {
        let log = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/csv/rock_head.csv"),
        )
        .unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../target/fuzz-work")
            .join(format!("manifest_out-{}", std::process::id()));
        std::fs::create_dir_all(&root).unwrap();
        let root = root.canonicalize().unwrap();
        fuzz_with("manifest_out", "toml", true, &PATH_TOKENS, |p| {
            let data = std::fs::read(p).unwrap();
            analyze_case(&root, &log, &data)
        });
        let _ = std::fs::remove_dir_all(&root);
    }

    /// The manifest parser.
    #[test]
    fn fuzz_manifest_and_analysis() {
        fuzz(
            "manifest",
            "toml",
            true,
            |p| match crate::cmd::analyze::manifest::read(p) {
                Ok(r) => format!("ok {}", r.len()),
                Err(e) => signature(&e),
            },
        );
    }
}
