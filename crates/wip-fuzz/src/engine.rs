//! The mutation engine: a target's committed corpus (`fuzz/corpus/<target>/`) mutated for a
//! set time, every input run through the target, a pool grown by the inputs with new outcomes,
//! a watchdog for hangs, and the panicking inputs kept.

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

pub(crate) fn pick(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n.max(1) as u64) as usize
}

/// Hostile text pieces inserted into the text formats' inputs.
pub const TOKENS: [&[u8]; 12] = [
    b"1e309", b"nan", b"-", b",", b"\n", b"\r\n", b"null", b"-1e308", b"0x10", b"#", b"\"", b"inf",
];

/// Hostile pieces of paths and run ids, for the manifest and output-path target.
pub const PATH_TOKENS: [&[u8]; 12] = [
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

/// Fuzz `target` (its corpus folder) for `WIP_FUZZ_SECONDS` (default 3 s): inputs written
/// with extension `ext`, mutated as text if `text`, with the hostile text pieces `tokens`, each
/// run through `run`. Returns (executions, seconds); panics, naming the saved inputs, if any
/// input panicked.
pub fn fuzz_with(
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
