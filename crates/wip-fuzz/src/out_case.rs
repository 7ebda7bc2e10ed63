//! The manifest and output-path target's cases: `wip analyze` run in-process on a hostile
//! manifest, `--out` path or run id, and everything it wrote checked to lie under `--out`.

use std::path::{Path, PathBuf};

use crate::reads::signature;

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
pub(crate) fn analyze_case(root: &Path, log: &[u8], data: &[u8]) -> String {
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
    let sig = match <wip_cli::Cli as clap::Parser>::try_parse_from(&args) {
        Err(e) => format!("usage {:?}", e.kind()),
        Ok(cli) => match wip_cli::run(cli) {
            Ok(code) => format!("exit {code:?}"),
            Err(e) => {
                let text = wip_cli::cmd::error_text(&e);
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
