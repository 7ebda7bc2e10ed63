//! Mutation fuzzing of the telemetry readers, the analysis and the manifest parser: a test-only
//! crate (`publish = false`), not part of the `wip` binary.
//!
//! Each [`Target`] starts from the committed corpus (`fuzz/corpus/<target>/`) and mutates it:
//! bit flips, random bytes, deleted, duplicated and inserted ranges, truncation, splices of two
//! inputs, and, for text, hostile tokens (`1e309`, `nan`, `-`, a lone comma, a huge line). An
//! input whose outcome (the first words of its error, or the sample count's order of magnitude)
//! has not been seen joins the pool, a crude stand-in for coverage feedback. Every input is
//! read to the end through the same code `wip analyze` uses.
//!
//! Checks: no panic (a panicking input is saved under `target/fuzz-crashes/` and the test
//! fails); no hang (a watchdog aborts, naming the input file, if one input takes over 30 s);
//! bounded memory (the readers' caps; a runaway allocation aborts the test).
//!
//! The tests (`tests/fuzz.rs`) run each target with [`Target::fuzz`]. `WIP_FUZZ_SECONDS` sets
//! the time per target (default 3 s, what CI runs); `WIP_FUZZ_SEED` picks the generator seed.
//! The `cargo-fuzz` targets in `fuzz/` run the same [`Target::run`] on libFuzzer's inputs
//! through [`BytesInput`] (`docs/reliability.md`).

mod engine;
mod out_case;
mod reads;

use std::path::{Path, PathBuf};

use wip_analyze::config::AnalysisConfig;
use wip_analyze::driver::Exec;
use wip_analyze::file::analyze_file_with_first_pass;
use wip_analyze::shoot::Hammer;
use wip_cli::cmd::progress::Progress;
use wip_telemetry::Channels;

pub use engine::{fuzz_with, PATH_TOKENS, TOKENS};

use reads::{csv_paths_agree, mcap_read_on, read_all, signature};

/// The targets, by the name of their corpus folder.
pub const TARGETS: [&str; 6] = ["csv", "mcap", "tdms", "lvm", "manifest", "manifest_out"];

/// A fuzz target: what one input goes through, with the state kept between inputs.
pub enum Target {
    /// The CSV reader, and for inputs it reads, the whole `wip analyze` file path (the single
    /// pass, the pieces, the detector on whatever samples come out), checked against the
    /// analysis with a first pass.
    Csv(Box<CsvAnalysis>),
    /// The MCAP reader, with chunk workers (2 threads) checked against 1 thread on the full
    /// read and on a range.
    Mcap,
    /// The TDMS reader.
    Tdms,
    /// The LVM reader.
    Lvm,
    /// The manifest parser.
    Manifest,
    /// Hostile manifests, `--out` paths and run ids (`../`, `/`, `|`, newlines, NUL, absolute
    /// paths, very long names) through the whole `wip analyze` path on a tiny log: no panic, a
    /// clear error or success, and nothing written outside `--out`.
    ManifestOut(OutRoot),
}

/// What the CSV target analyses with: one analysis thread, the default configuration, the
/// hammer of `wip analyze` at c2 = 1.75 kg/s, a quiet progress display.
pub struct CsvAnalysis {
    pool: rayon::ThreadPool,
    hammer: Hammer,
    cfg: AnalysisConfig,
    progress: Progress,
}

/// The folder the manifest and output-path target's cases run in (removed when dropped), and
/// the tiny log they analyse.
pub struct OutRoot {
    root: PathBuf,
    log: Vec<u8>,
}

impl Drop for OutRoot {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// The repository's `target/` folder, where the inputs are written and the crashes kept.
pub(crate) fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target")
}

impl Target {
    /// The target named `name` (one of [`TARGETS`]).
    pub fn new(name: &str) -> Option<Self> {
        Some(match name {
            "csv" => {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .expect("a one-thread pool");
                let hammer = wip_cli::cmd::options::analysis_hammer(1.75).expect("the hammer");
                Target::Csv(Box::new(CsvAnalysis {
                    pool,
                    hammer,
                    cfg: AnalysisConfig::default(),
                    progress: Progress::new(0, 1, true),
                }))
            }
            "mcap" => Target::Mcap,
            "tdms" => Target::Tdms,
            "lvm" => Target::Lvm,
            "manifest" => Target::Manifest,
            "manifest_out" => {
                let log = std::fs::read(
                    Path::new(env!("CARGO_MANIFEST_DIR"))
                        .join("../../fuzz/corpus/csv/rock_head.csv"),
                )
                .expect("the corpus's rock_head.csv");
                let root = target_dir()
                    .join("fuzz-work")
                    .join(format!("manifest_out-{}", std::process::id()));
                std::fs::create_dir_all(&root).expect("the work folder");
                let root = root.canonicalize().expect("the work folder");
                Target::ManifestOut(OutRoot { root, log })
            }
            _ => return None,
        })
    }

    /// The name of the target's corpus folder.
    pub fn name(&self) -> &'static str {
        match self {
            Target::Csv(_) => "csv",
            Target::Mcap => "mcap",
            Target::Tdms => "tdms",
            Target::Lvm => "lvm",
            Target::Manifest => "manifest",
            Target::ManifestOut(_) => "manifest_out",
        }
    }

    /// The extension an input is written with.
    fn ext(&self) -> &'static str {
        match self {
            Target::Csv(_) => "csv",
            Target::Mcap => "mcap",
            Target::Tdms => "tdms",
            Target::Lvm => "lvm",
            Target::Manifest | Target::ManifestOut(_) => "toml",
        }
    }

    /// Whether the inputs are text (and get hostile tokens inserted).
    fn text(&self) -> bool {
        !matches!(self, Target::Mcap | Target::Tdms)
    }

    /// The hostile pieces inserted into a text input.
    fn tokens(&self) -> &'static [&'static [u8]] {
        match self {
            Target::ManifestOut(_) => &PATH_TOKENS,
            _ => &TOKENS,
        }
    }

    /// Run the mutation engine on this target for the configured time; returns (executions,
    /// seconds). Panics, naming the saved inputs, if any input panicked.
    pub fn fuzz(&self) -> (u64, f64) {
        fuzz_with(self.name(), self.ext(), self.text(), self.tokens(), |p| {
            self.run(p)
        })
    }

    /// Run one input, the file `input`, through the target; returns its outcome's signature.
    /// A failed check panics.
    pub fn run(&self, input: &Path) -> String {
        match self {
            Target::Csv(a) => a.run(input),
            Target::Mcap => {
                for range in [(None, None), (Some(0.01), Some(1.0))] {
                    let one = mcap_read_on(input, range, 1);
                    assert_eq!(mcap_read_on(input, range, 2), one, "range {range:?}");
                }
                read_all(input)
            }
            Target::Tdms | Target::Lvm => read_all(input),
            Target::Manifest => match wip_cli::cmd::manifest::read(input) {
                Ok(r) => format!("ok {}", r.len()),
                Err(e) => signature(&e),
            },
            Target::ManifestOut(o) => {
                let data = std::fs::read(input).expect("the input just written");
                out_case::analyze_case(&o.root, &o.log, &data)
            }
        }
    }
}

impl CsvAnalysis {
    fn run(&self, p: &Path) -> String {
        csv_paths_agree(p);
        let sig = read_all(p);
        if sig.starts_with("ok") {
            let (cfg, hammer, pool) = (&self.cfg, &self.hammer, &self.pool);
            let ch = Channels::default();
            let once =
                wip_analyze::analyze_file(p, &ch, cfg, hammer, Exec::Pool(pool), &self.progress);
            let twice = analyze_file_with_first_pass(p, &ch, cfg, hammer, Exec::Pool(pool), &());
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
    }
}

/// A target fed bytes (libFuzzer's inputs): each is written to a file of this process under
/// `target/fuzz-work/` and run through [`Target::run`].
pub struct BytesInput {
    target: Target,
    input: PathBuf,
}

impl BytesInput {
    /// The target named `name` (one of [`TARGETS`]); panics on another name.
    pub fn new(name: &str) -> Self {
        let target = Target::new(name).unwrap_or_else(|| panic!("no fuzz target `{name}`"));
        let work = target_dir().join("fuzz-work");
        std::fs::create_dir_all(&work).expect("the work folder");
        let input = work.join(format!(
            "libfuzzer-{name}-{}.{}",
            std::process::id(),
            target.ext()
        ));
        Self { target, input }
    }

    /// Run `data` through the target; returns its outcome's signature. A failed check panics.
    pub fn run(&self, data: &[u8]) -> String {
        std::fs::write(&self.input, data).expect("the input file");
        self.target.run(&self.input)
    }
}

impl Drop for BytesInput {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.input);
    }
}
