//! The fuzz targets as tests, 3 s each by default (`WIP_FUZZ_SECONDS` sets the time per target,
//! `WIP_FUZZ_SEED` the seed): `cargo test -p wip-fuzz`.

use wip_fuzz::Target;

fn fuzz(name: &str) {
    Target::new(name).expect("a fuzz target").fuzz();
}

/// The CSV reader, and for inputs it reads, the whole `wip analyze` file path (the single pass,
/// the pieces, the detector on whatever samples come out), checked against the analysis with a
/// first pass.
#[test]
fn fuzz_csv_reader_and_analysis() {
    fuzz("csv");
}

/// The MCAP reader, with chunk workers (2 threads) checked against 1 thread on the full read
/// and on a range.
#[test]
fn fuzz_mcap_reader() {
    fuzz("mcap");
}

#[test]
fn fuzz_tdms_reader() {
    fuzz("tdms");
}

#[test]
fn fuzz_lvm_reader() {
    fuzz("lvm");
}

/// Hostile manifests, `--out` paths and run ids (`../`, `/`, `|`, newlines, NUL, absolute
/// paths, very long names) through the whole `wip analyze` path on a tiny log: no panic, a
/// clear error or success, and nothing written outside `--out`.
#[test]
fn fuzz_manifest_out_and_run_ids() {
    fuzz("manifest_out");
}

/// The manifest parser.
#[test]
fn fuzz_manifest_and_analysis() {
    fuzz("manifest");
}

/// Every target has its committed corpus.
#[test]
fn every_target_has_a_corpus() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    for name in wip_fuzz::TARGETS {
        let n = std::fs::read_dir(root.join(name)).map_or(0, |d| d.count());
        assert!(n > 0, "fuzz/corpus/{name} is empty or missing");
    }
}
