//! The run reduction is a merge of per-file partial results: analysing a run's files
//! separately (serially, on pools of any size, in any grouping) and merging them gives exactly
//! the run of one analysis of all its files.

mod common;

use std::path::{Path, PathBuf};

use wip_analyze::analyze_file;
use wip_analyze::config::AnalysisConfig;
use wip_analyze::driver::Exec;
use wip_analyze::run::{FilePartial, Run, RunInfo, RunPartial};
use wip_analyze::shoot::Hammer;
use wip_telemetry::{ChannelMap, Channels};

fn hammer() -> Hammer {
    Hammer::paper(1.75).unwrap()
}

fn file(path: &Path, ch: &Channels, exec: Exec<'_>) -> FilePartial {
    let f = analyze_file(path, ch, &AnalysisConfig::default(), &hammer(), exec, &()).unwrap();
    assert!(f.error.is_none(), "{}: {:?}", path.display(), f.error);
    f
}

/// The run of `paths` in one go, serially.
fn at_once(info: &RunInfo, paths: &[PathBuf], ch: &Channels) -> Run {
    let mut run = RunPartial::default();
    for p in paths {
        run = run.merge(file(p, ch, Exec::Serial).into());
    }
    run.finish(info, &hammer()).unwrap()
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

/// The three files analysed separately, each its own way, merged as `(a + b) + c` and as
/// `a + (b + c)`.
fn check_three(info: &RunInfo, paths: &[PathBuf; 3], ch: &Channels) {
    let whole = at_once(info, paths, ch);
    assert!(whole.summary.n_total > 0);
    let (p1, p2) = (pool(1), pool(2));
    let parts = || {
        [
            file(&paths[0], ch, Exec::Pool(&p2)),
            file(&paths[1], ch, Exec::Serial),
            file(&paths[2], ch, Exec::Pool(&p1)),
        ]
    };
    let [a, b, c] = parts();
    let left = RunPartial::from(a).merge(b.into()).merge(c.into());
    let [a, b, c] = parts();
    let right = RunPartial::from(a).merge(RunPartial::from(b).merge(c.into()));
    let [a, b, c] = parts();
    let on_pool = RunPartial::from(a)
        .merge(b.into())
        .merge(c.into())
        .finish_on(info, &hammer(), &p2)
        .unwrap();
    assert_eq!(on_pool, whole, "the E|L_int bounds on a pool");
    for merged in [left, right] {
        let run = merged.finish(info, &hammer()).unwrap();
        assert_eq!(run, whole);
    }
}

/// A 3-file run: the rock log cut into three CSV files (the abnormal strikes of each file are
/// bounded with the whole run's mean `L_int`, so the files cannot be finished separately).
#[test]
fn three_files_of_one_run() {
    let text = std::fs::read_to_string(common::testdata().join("rock1k.csv")).unwrap();
    let (head, rows): (Vec<&str>, Vec<&str>) = {
        let lines: Vec<&str> = text.lines().collect();
        let h = lines.iter().position(|l| l.starts_with("t_s")).unwrap();
        (lines[..=h].to_vec(), lines[h + 1..].to_vec())
    };
    let d = tempfile::tempdir().unwrap();
    let third = rows.len() / 3;
    let paths: [PathBuf; 3] = std::array::from_fn(|k| {
        let end = if k == 2 { rows.len() } else { (k + 1) * third };
        let p = d.path().join(format!("part{k}.csv"));
        let mut body = head.join("\n");
        body.push('\n');
        body.push_str(&rows[k * third..end].join("\n"));
        body.push('\n');
        std::fs::write(&p, body).unwrap();
        p
    });
    let info = RunInfo {
        bit_od_m: Some(0.035814),
        depth_m: Some(0.0583),
        ..RunInfo::named("rock-in-three")
    };
    check_three(&info, &paths, &Channels::default());
    // Numbering restarts with each file; the run has every strike of the three.
    let run = at_once(&info, &paths, &Channels::default());
    assert_eq!(run.files.len(), 3);
    assert!(run.records.iter().any(|(f, r)| *f == 2 && r.strike == 0));
}

/// The committed campaign's runs, each from its CSV and MCAP twins and itself once more.
#[test]
fn campaign_runs_from_their_files() {
    let td = common::testdata();
    let lc = Channels {
        load: Some(ChannelMap {
            name: Some("f_load_n".into()),
            unit: None,
        }),
        ..Default::default()
    };
    for (name, ch) in [("lc50k", lc), ("rock1k", Channels::default())] {
        let paths = [
            td.join(format!("{name}.mcap")),
            td.join(format!("{name}.csv")),
            td.join(format!("{name}.mcap")),
        ];
        check_three(&RunInfo::named(name), &paths, &ch);
    }
}
