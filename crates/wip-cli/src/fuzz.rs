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

/// One mutation of `a` (with `b` for splices).
fn mutate(rng: &mut Rng, a: &[u8], b: &[u8], text: bool) -> Vec<u8> {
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
                let t = TOKENS[pick(rng, TOKENS.len())];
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
    let input = work.join(format!("current-{target}.{ext}"));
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
            mutate(&mut rng, &pool[i], &pool[j], text)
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

/// The outcome of reading a telemetry file to the end, as a short signature.
fn read_all(path: &Path) -> String {
    let src = wip_telemetry::open(path, (None, None));
    let mut src = match src {
        Ok(s) => s,
        Err(e) => return signature(&anyhow::Error::new(e)),
    };
    let mut n = 0u64;
    loop {
        match src.next_block() {
            Ok(Some(b)) => n += b.len() as u64,
            Ok(None) => return format!("ok {}", (n as f64 + 1.0).log2() as u32),
            Err(e) => return signature(&anyhow::Error::new(e)),
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The CSV reader, and for inputs it reads, the whole `wip analyze` file path (both passes,
    /// the pieces, the detector on whatever samples come out).
    #[test]
    fn fuzz_csv_reader_and_analysis() {
        use crate::cmd::analyze::analysis_hammer;
        use wip_analyze::{analyze_file, driver::Exec};
        use wip_telemetry::Channels;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let hammer = analysis_hammer(1.75).unwrap();
        let cfg = wip_analyze::config::AnalysisConfig::default();
        let progress = crate::cmd::analyze::progress::Progress::new(0, true);
        fuzz("csv", "csv", true, |p| {
            let sig = read_all(p);
            if sig.starts_with("ok") {
                let ch = Channels::default();
                match analyze_file(p, &ch, &cfg, &hammer, Exec::Pool(&pool), &progress) {
                    Ok(out) => {
                        let n = out.strikes.records.len();
                        return format!("{sig} strikes {n}");
                    }
                    Err(e) => return format!("{sig} analysis {}", signature(&e.into())),
                }
            }
            sig
        });
    }

    #[test]
    fn fuzz_mcap_reader() {
        fuzz("mcap", "mcap", false, read_all);
    }

    #[test]
    fn fuzz_tdms_reader() {
        fuzz("tdms", "tdms", false, read_all);
    }

    #[test]
    fn fuzz_lvm_reader() {
        fuzz("lvm", "lvm", true, read_all);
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
