//! The comparison: runs matched by `run_id`, every summary field within its tolerance, and the
//! strike tables strike by strike.
//!
//! Strikes of a run are matched file by file (`t0_s` is on each log's own clock): a strike's
//! file is its position in the run's `files` list of the summary, so paths that differ between
//! machines still match. Within a file, both sides' strikes in time order are paired greedily:
//! two strikes whose `t0_s` are within the window are the same strike; otherwise the earlier
//! one has no partner (lost if it is the baseline's, added if it is the new side's). With a
//! window well under the strike period (about 0.5 s here) this is the best pairing.

use std::collections::BTreeMap;
use wip_analyze::record::{Class, StrikeRecord};
use wip_analyze::run::{RunSummary, Value};
use wip_analyze::strikes::StrikeRow;

use super::tol::{Group, Quantity, Tol, Tolerances};

/// One thing beyond its tolerance. The strings are for people; `detail` has the full numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Diff {
    pub run: String,
    pub group: Group,
    pub field: String,
    pub baseline: String,
    pub new: String,
    pub change: String,
    pub tolerance: String,
    /// Full-precision values and, for strikes, every strike concerned.
    pub detail: String,
}

/// A run on both sides or one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presence {
    Both,
    BaselineOnly,
    NewOnly,
}

/// One run's comparison.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub run: String,
    pub presence: Presence,
    /// Fields compared per group (ignored fields left out; strikes: matched strikes).
    pub checked: BTreeMap<Group, usize>,
    pub diffs: Vec<Diff>,
}

/// The whole comparison.
#[derive(Debug, Clone)]
pub struct Report {
    pub runs: Vec<RunReport>,
    pub fields_checked: usize,
    pub strikes_matched: usize,
}

impl Report {
    pub fn diffs(&self) -> impl Iterator<Item = &Diff> {
        self.runs.iter().flat_map(|r| r.diffs.iter())
    }

    pub fn n_diffs(&self) -> usize {
        self.diffs().count()
    }

    pub fn runs_beyond(&self) -> usize {
        self.runs.iter().filter(|r| !r.diffs.is_empty()).count()
    }
}

/// `x` with `digits` significant digits (scientific outside 1e-3 to 1e6).
fn sig(x: f64, digits: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if !(1e-3..1e6).contains(&a) {
        let d = (digits - 1) as usize;
        let s = format!("{x:.d$e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.')
        } else {
            m
        };
        return format!("{m}e{e}");
    }
    let decimals = (digits - 1 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A value for the table: 6 significant digits.
pub fn num(x: f64) -> String {
    sig(x, 6)
}

fn with_unit(x: String, unit: &str) -> String {
    if unit.is_empty() {
        x
    } else {
        format!("{x} {unit}")
    }
}

/// `+0.3795 J (+3.57 %)`: the change with 4 significant digits, and relative to the baseline.
fn change(base: f64, new: f64, unit: &str) -> String {
    let d = new - base;
    let abs = with_unit(
        format!("{}{}", if d >= 0.0 { "+" } else { "" }, sig(d, 4)),
        unit,
    );
    relative(abs, base, d)
}

fn relative(abs: String, base: f64, d: f64) -> String {
    if base == 0.0 {
        abs
    } else {
        format!("{abs} ({:+.2} %)", 100.0 * d / base.abs())
    }
}

fn value_text(v: &Value, unit: &str) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::Num(Some(x)) => with_unit(num(*x), unit),
        Value::Text(Some(t)) => t.clone(),
        Value::Num(None) | Value::Text(None) => "–".into(),
    }
}

fn value_full(v: &Value) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::Num(Some(x)) => format!("{x:?}"),
        Value::Text(Some(t)) => format!("{t:?}"),
        Value::Num(None) | Value::Text(None) => "missing".into(),
    }
}

/// The fields of one run beyond their tolerances; `checked` counts the fields compared.
fn compare_fields(
    base: &RunSummary,
    new: &RunSummary,
    tols: &Tolerances,
    checked: &mut BTreeMap<Group, usize>,
) -> Vec<Diff> {
    let mut diffs = Vec::new();
    for (((name, bv), (_, nv)), (_, q, tol)) in base
        .fields()
        .into_iter()
        .zip(new.fields())
        .zip(&tols.fields)
    {
        if name == "run_id" || *tol == Tol::Ignore {
            continue;
        }
        let group = q.group();
        *checked.entry(group).or_default() += 1;
        let unit = q.unit();
        let nums = |v: &Value| match v {
            Value::Int(i) => Some(*i as f64),
            Value::Num(x) => *x,
            Value::Text(_) => None,
        };
        let moved = match (&bv, &nv) {
            (Value::Text(a), Value::Text(b)) => a != b,
            _ => match (nums(&bv), nums(&nv)) {
                (None, None) => false,
                (Some(a), Some(b)) => !tol.admits(a, b),
                _ => true,
            },
        };
        if !moved {
            continue;
        }
        let ch = match (&bv, &nv, nums(&bv), nums(&nv), *q) {
            (_, _, _, _, Quantity::Text) => "differs".to_string(),
            (Value::Int(a), Value::Int(b), ..) => {
                let d = *b as i64 - *a as i64;
                relative(format!("{d:+}"), *a as f64, d as f64)
            }
            (_, _, Some(a), Some(b), _) => change(a, b, unit),
            (_, _, None, ..) => "missing in baseline".into(),
            (_, _, _, None, _) => "missing in new".into(),
        };
        diffs.push(Diff {
            run: base.run_id.clone(),
            group,
            field: name.to_string(),
            baseline: value_text(&bv, unit),
            new: value_text(&nv, unit),
            change: ch,
            tolerance: tol.shown().to_string(),
            detail: format!(
                "run {}, field {name} ({}{}): baseline {}, new {}, tolerance {}",
                base.run_id,
                group.name(),
                if unit.is_empty() {
                    String::new()
                } else {
                    format!(", {unit}")
                },
                value_full(&bv),
                value_full(&nv),
                tol.shown()
            ),
        });
    }
    diffs
}

/// A strike's energy: `E_p`, or `E|L_int` for an abnormal strike.
fn strike_energy(r: &StrikeRecord) -> Option<f64> {
    match r.class {
        Class::Normal => r.e_p_j,
        Class::Abnormal => r.e_lint_j,
    }
}

fn base_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

/// A run's strikes, by file and in time order. A strike's file is its position in the run's
/// `files` (by path, else by file name); files not listed there come after, in order of
/// appearance.
fn by_file<'a>(files: &str, rows: &[&'a StrikeRow]) -> BTreeMap<usize, Vec<&'a StrikeRow>> {
    let mut names: Vec<&str> = files.split(';').filter(|f| !f.is_empty()).collect();
    let listed = names.len();
    let mut out: BTreeMap<usize, Vec<&StrikeRow>> = BTreeMap::new();
    for r in rows {
        let by_name = || {
            names[..listed]
                .iter()
                .position(|f| base_name(f) == base_name(&r.file))
        };
        let k = match names.iter().position(|f| *f == r.file).or_else(by_name) {
            Some(k) => k,
            None => {
                names.push(&r.file);
                names.len() - 1
            }
        };
        out.entry(k).or_default().push(r);
    }
    for v in out.values_mut() {
        v.sort_by(|a, b| a.record.t0_s.total_cmp(&b.record.t0_s));
    }
    out
}

/// `t0 12.3456 s` (with the file's name when the run has several files).
fn when(r: &StrikeRow, multi_file: bool) -> String {
    let t = format!("t0 {:.4} s", r.record.t0_s);
    if multi_file {
        format!("{t} in {}", base_name(&r.file))
    } else {
        t
    }
}

/// At most this many strikes are listed in a table cell; the JUnit detail lists them all.
const LISTED: usize = 5;

/// Most strikes a difference's detail (the JUnit failure's text) lists.
const DETAIL_LISTED: usize = 100;

fn listing(items: &[String], total: usize, max: usize) -> String {
    let mut s = items
        .iter()
        .take(max)
        .cloned()
        .collect::<Vec<_>>()
        .join("; ");
    if total > max.min(items.len()) {
        s.push_str(&format!("; … {} more", total - max.min(items.len())));
    }
    s
}

fn class_counts(rows: &[&StrikeRow]) -> String {
    let abn = rows
        .iter()
        .filter(|r| r.record.class == Class::Abnormal)
        .count();
    format!("{} normal, {abn} abnormal", rows.len() - abn)
}

fn energy_text(e: Option<f64>) -> String {
    e.map_or("no energy".into(), |e| format!("{} J", num(e)))
}

/// The strike tables of one run: lost, added and re-classified strikes, and the largest
/// per-strike energy change beyond its tolerance. Returns the diffs and the matched count.
fn compare_strikes(
    run: &str,
    base: (&RunSummary, &[&StrikeRow]),
    new: (&RunSummary, &[&StrikeRow]),
    tols: &Tolerances,
) -> (Vec<Diff>, usize) {
    let (a, b) = (by_file(&base.0.files, base.1), by_file(&new.0.files, new.1));
    let multi = a.keys().chain(b.keys()).any(|&k| k > 0);
    let (mut lost, mut added, mut reclass) = (Vec::new(), Vec::new(), Vec::new());
    // (score, base strike, new strike): score = |ΔE| over what the tolerance allows.
    let mut beyond: Vec<(f64, &StrikeRow, &StrikeRow)> = Vec::new();
    let mut matched = 0;
    let empty = Vec::new();
    let files: std::collections::BTreeSet<usize> = a.keys().chain(b.keys()).copied().collect();
    for k in files {
        let (x, y) = (a.get(&k).unwrap_or(&empty), b.get(&k).unwrap_or(&empty));
        let (mut i, mut j) = (0, 0);
        while i < x.len() || j < y.len() {
            match (x.get(i), y.get(j)) {
                (Some(p), Some(q)) if (q.record.t0_s - p.record.t0_s).abs() <= tols.t0_s => {
                    matched += 1;
                    if p.record.class != q.record.class {
                        reclass.push((*p, *q));
                    }
                    let (ea, eb) = (strike_energy(&p.record), strike_energy(&q.record));
                    let score = match (ea, eb) {
                        (Some(ea), Some(eb)) if tols.strike_e.admits(ea, eb) => None,
                        (Some(ea), Some(eb)) => {
                            let allowed = match &tols.strike_e {
                                Tol::Rel { frac, .. } => frac * ea.abs(),
                                Tol::Abs { abs, .. } => *abs,
                                Tol::Ignore => 1.0,
                            };
                            Some((eb - ea).abs() / allowed.max(f64::MIN_POSITIVE))
                        }
                        (None, None) => None,
                        _ if tols.strike_e == Tol::Ignore => None,
                        _ => Some(f64::INFINITY),
                    };
                    if let Some(s) = score {
                        beyond.push((s, *p, *q));
                    }
                    i += 1;
                    j += 1;
                }
                (Some(p), Some(q)) if p.record.t0_s < q.record.t0_s => {
                    lost.push(*p);
                    i += 1;
                }
                (Some(p), None) => {
                    lost.push(*p);
                    i += 1;
                }
                (_, Some(q)) => {
                    added.push(*q);
                    j += 1;
                }
                (None, None) => break,
            }
        }
    }
    let mut diffs = Vec::new();
    let count = |rows: &[&StrikeRow]| format!("{} strikes", rows.len());
    let window = format!("t0 {}", tols.t0_shown);
    let diff = |field: &str, baseline, new, moved, tolerance: &str, detail| Diff {
        run: run.to_string(),
        group: Group::Strikes,
        field: field.to_string(),
        baseline,
        new,
        change: moved,
        tolerance: tolerance.to_string(),
        detail: format!("run {run}, {field}: {detail}"),
    };
    for (field, what, side, rows) in [
        ("strikes lost", "lost", "baseline", &lost),
        ("strikes added", "added", "new", &added),
    ] {
        if rows.is_empty() {
            continue;
        }
        let items: Vec<String> = rows
            .iter()
            .take(DETAIL_LISTED)
            .map(|r| {
                format!(
                    "{} ({}, {})",
                    when(r, multi),
                    r.record.class.as_str(),
                    energy_text(strike_energy(&r.record))
                )
            })
            .collect();
        diffs.push(diff(
            field,
            count(base.1),
            count(new.1),
            format!(
                "{} {what}: {}",
                rows.len(),
                listing(&items, rows.len(), LISTED)
            ),
            &window,
            format!(
                "strikes of the {side} without a partner within {window}: {}: {}",
                rows.len(),
                listing(&items, rows.len(), DETAIL_LISTED)
            ),
        ));
    }
    if !reclass.is_empty() {
        let items: Vec<String> = reclass
            .iter()
            .take(DETAIL_LISTED)
            .map(|(p, q)| {
                format!(
                    "{} {} → {}",
                    when(p, multi),
                    p.record.class.as_str(),
                    q.record.class.as_str()
                )
            })
            .collect();
        diffs.push(diff(
            "strikes re-classified",
            class_counts(base.1),
            class_counts(new.1),
            format!(
                "{} re-classified: {}",
                reclass.len(),
                listing(&items, reclass.len(), LISTED)
            ),
            "exact",
            format!(
                "{} matched strikes changed class: {}",
                reclass.len(),
                listing(&items, reclass.len(), DETAIL_LISTED)
            ),
        ));
    }
    if let Some(&(_, p, q)) = beyond.iter().max_by(|x, y| x.0.total_cmp(&y.0)) {
        let (ea, eb) = (strike_energy(&p.record), strike_energy(&q.record));
        let ch = match (ea, eb) {
            (Some(ea), Some(eb)) => change(ea, eb, "J"),
            (None, _) => "no energy in baseline".into(),
            (_, None) => "no energy in new".into(),
        };
        let full = |e: Option<f64>| e.map_or("none".into(), |e| format!("{e:?} J"));
        diffs.push(diff(
            "strike_e_j",
            energy_text(ea),
            energy_text(eb),
            format!(
                "{ch} at {} (largest; {} of {matched} matched strikes beyond)",
                when(p, multi),
                beyond.len()
            ),
            tols.strike_e.shown(),
            format!(
                "{} of {matched} matched strikes beyond tolerance; the largest change at {}: baseline {} ({}), new {} ({})",
                beyond.len(),
                when(p, multi),
                full(ea),
                p.record.class.as_str(),
                full(eb),
                q.record.class.as_str()
            ),
        ));
    }
    (diffs, matched)
}

/// Compare the runs of both sides, run by run, baseline order first: a baseline run with the
/// new run `pairs` names for it, or else with the new run of its id. A run reported under two
/// ids is named `BASE=NEW`.
pub fn compare(
    base: &[RunSummary],
    base_strikes: &[StrikeRow],
    new: &[RunSummary],
    new_strikes: &[StrikeRow],
    tols: &Tolerances,
    pairs: &[(String, String)],
) -> Report {
    let partner = |b: &'_ str| partner_of(pairs, b).map(str::to_string);
    let paired_new = |n: &str| {
        base.iter()
            .any(|b| partner(&b.run_id).as_deref() == Some(n))
    };
    let mut runs = Vec::new();
    let (mut fields_checked, mut strikes_matched) = (0, 0);
    for b in base {
        let mut checked = BTreeMap::new();
        let Some(n) = partner(&b.run_id).and_then(|id| new.iter().find(|n| n.run_id == id)) else {
            runs.push(one_side(&b.run_id, Presence::BaselineOnly));
            continue;
        };
        let label = if n.run_id == b.run_id {
            b.run_id.clone()
        } else {
            format!("{}={}", b.run_id, n.run_id)
        };
        let mut diffs = compare_fields(b, n, tols, &mut checked);
        let (sd, matched) = compare_strikes(
            &label,
            (b, &rows_of(base_strikes, &b.run_id)),
            (n, &rows_of(new_strikes, &n.run_id)),
            tols,
        );
        diffs.extend(sd);
        for d in &mut diffs {
            d.run.clone_from(&label);
        }
        fields_checked += checked.values().sum::<usize>();
        strikes_matched += matched;
        checked.insert(Group::Strikes, matched);
        runs.push(RunReport {
            run: label,
            presence: Presence::Both,
            checked,
            diffs,
        });
    }
    for n in new {
        if !paired_new(&n.run_id) {
            runs.push(one_side(&n.run_id, Presence::NewOnly));
        }
    }
    Report {
        runs,
        fields_checked,
        strikes_matched,
    }
}

/// The new run a baseline run `b` is compared with: the one `pairs` names, or else the one of
/// its id (unless that id is paired explicitly with another baseline run).
fn partner_of<'a>(pairs: &'a [(String, String)], b: &'a str) -> Option<&'a str> {
    match pairs.iter().find(|(pb, _)| pb == b) {
        Some((_, n)) => Some(n.as_str()),
        None => (!pairs.iter().any(|(_, pn)| pn == b)).then_some(b),
    }
}

fn rows_of<'a>(rows: &'a [StrikeRow], id: &str) -> Vec<&'a StrikeRow> {
    rows.iter().filter(|r| r.run_id == id).collect()
}

fn one_side(run: &str, p: Presence) -> RunReport {
    let (b, n, where_) = match p {
        Presence::BaselineOnly => ("present", "missing", "in the baseline only"),
        _ => ("missing", "present", "in the new outputs only"),
    };
    RunReport {
        run: run.to_string(),
        presence: p,
        checked: BTreeMap::new(),
        diffs: vec![Diff {
            run: run.to_string(),
            group: Group::Presence,
            field: "run".into(),
            baseline: b.into(),
            new: n.into(),
            change: where_.into(),
            tolerance: "exact".into(),
            detail: format!("run {run} is {where_}"),
        }],
    }
}

impl Report {
    /// The runs of one side that paired with none of the other's.
    pub fn unpaired(&self, side: Presence) -> Vec<&str> {
        self.runs
            .iter()
            .filter(|r| r.presence == side)
            .map(|r| r.run.as_str())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strike(file: &str, t0_s: f64, class: Class, e: f64) -> StrikeRow {
        StrikeRow {
            run_id: "r".into(),
            file: file.into(),
            record: StrikeRecord {
                strike: 0,
                t0_s,
                t_se_s: t0_s + 0.18,
                pv_t0_psig: 100.0,
                t_pkh_s: 0.01,
                ph_peak_psig: 60.0,
                t_hp_s: Some(0.013),
                t_close_s: 0.02,
                t_hlc_s: None,
                class,
                reason: None,
                y0_m: None,
                l_int_m: None,
                e_p_j: (class == Class::Normal).then_some(e),
                e_lint_j: Some(e),
                e_lmax_j: Some(e),
                e_lc_j: None,
                shoot_iters: None,
                e_p_sd_j: None,
            },
        }
    }

    /// Each file has its own clock: strikes at the same `t0_s` in two files are two strikes,
    /// matched within their file, found by path or, across machines, by file name.
    #[test]
    fn strikes_match_within_their_file() {
        let base = [
            strike("logs/a.csv", 1.0, Class::Normal, 10.0),
            strike("logs/a.csv", 2.0, Class::Normal, 10.0),
            strike("logs/b.csv", 1.0, Class::Normal, 10.0),
            strike("logs/b.csv", 2.0, Class::Abnormal, 5.0),
        ];
        let new = [
            strike("/ci/logs/a.csv", 1.002, Class::Normal, 10.2),
            strike("/ci/logs/a.csv", 2.0, Class::Normal, 10.0),
            strike("/ci/logs/b.csv", 2.001, Class::Normal, 5.6),
            strike("/ci/logs/b.csv", 3.0, Class::Normal, 9.0),
        ];
        let tols = Tolerances::new(&[]);
        let summary = |files: &str| -> RunSummary {
            serde_json::from_str(&format!(
                r#"{{"run_id": "r", "files": "{files}", "duration_s": 1, "samples": 1,
                "n_total": 4, "n_norm": 3, "n_abn": 1, "n_missed": 0, "sum_norm_j": 1,
                "sum_all_lint_j": 1, "sum_all_lmax_j": 1}}"#
            ))
            .unwrap()
        };
        let (sb, sn) = (
            summary("logs/a.csv;logs/b.csv"),
            summary("/ci/logs/a.csv;/ci/logs/b.csv"),
        );
        let (rb, rn): (Vec<_>, Vec<_>) = (base.iter().collect(), new.iter().collect());
        let (d, matched) = compare_strikes("r", (&sb, &rb), (&sn, &rn), &tols);
        assert_eq!(matched, 3);
        let field = |f: &str| d.iter().find(|x| x.field == f).unwrap();
        assert!(field("strikes lost")
            .change
            .contains("1 lost: t0 1.0000 s in b.csv"));
        assert!(field("strikes added")
            .change
            .contains("1 added: t0 3.0000 s in b.csv"));
        let re = field("strikes re-classified");
        assert!(
            re.change.contains("t0 2.0000 s in b.csv abnormal → normal"),
            "{re:?}"
        );
        // 5 J -> 5.6 J (+12 %) is the largest; 10 -> 10.2 (+2 %) is within 5 %.
        let e = field("strike_e_j");
        assert!(
            e.change
                .starts_with("+0.6 J (+12.00 %) at t0 2.0000 s in b.csv"),
            "{e:?}"
        );
        assert!(e.change.contains("1 of 3 matched strikes beyond"), "{e:?}");
        assert_eq!(d.len(), 4);
    }

    #[test]
    fn numbers_keep_six_digits() {
        assert_eq!(num(10.620549251227308), "10.6205");
        assert_eq!(num(0.013330080345383086), "0.0133301");
        assert_eq!(num(2.346875667607168e-4), "2.34688e-4");
        assert_eq!(num(186903.0), "186903");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(3.0), "3");
        assert_eq!(num(1.5e-4), "1.5e-4");
        assert_eq!(change(100.0, 103.0, "J"), "+3 J (+3.00 %)");
        assert_eq!(change(0.0, -1e-4, "s"), "-1e-4 s");
        assert_eq!(change(10.620549, 10.939166, "J"), "+0.3186 J (+3.00 %)");
    }
}
