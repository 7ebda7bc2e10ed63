//! Figures of an analysis: drawn from the runs in memory (`wip analyze --plots`) or read back
//! from an output directory (`strikes.parquet` by column name, `summary.json`), with the strike
//! windows read again from the logs named in them.
//!
//! Per run, in `DIR/plots/`:
//! * `RUN_overview`: the first strikes, normalised `p_v`, `p_h` (and `F_LC`), with each strike's
//!   window `[t0, t_se]` shaded and numbered (`fig:multipleStrikeExample`);
//! * `RUN_strike_normal`, `RUN_strike_abnormal`: the first normal and the first abnormal strike,
//!   `p_v` and `p_h` with events A (valve opens, `t0`), B (`t_pkh`), C (strike, `t_hp`), D (valve
//!   closes, `t_close`) (`fig:singleStrikeExample`, `fig:ExprNormalAbnormalStrikeExample`);
//! * `RUN_energy`: `E_p` of the normal strikes and both bounds over all strikes
//!   (`fig:HistEp_Hole1n2`);
//! * `RUN_parameters`: `L_int`, `t_close`, `p_v(t0)`, `t_hp` (`fig:Hist_Hole12567`);
//! * load-cell runs: `RUN_lc_strike_time` (`t_hLC` against `t_hp`, and the difference) and
//!   `RUN_lc_energy` (`E_LC` against `E_p`) (`fig:CompHistth`, `fig:CompHistE`).
//!
//! For the campaign, when runs have a UCS and an MSE: `mse_vs_ucs` (`fig:MSEvsUCS_all`).
//!
//! Only the windows drawn are read from the logs, so a 1-hour log costs no more than a short
//! one (the CSV reader scans to the window; the MCAP reader seeks by the chunk index). The traces
//! are decimated to at most 4000 points for drawing.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{histogram, legend, mesh, pe, save, span, Figure, FONT};
use super::{ALL, BOUND_LINT, BOUND_LMAX, GREY, HAMMER, LOAD, NORMAL, VENT};
use wip_analyze::condition::Log;
use wip_analyze::record::Class;
use wip_analyze::run::RunSummary;
use wip_analyze::strikes::StrikeRow;
use wip_telemetry::Channels;

use crate::out::table::read_strikes_parquet;

/// A run's strikes and the summary fields the figures use.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub id: String,
    pub strikes: Vec<StrikeRow>,
    /// The channel mapping the run was analysed with.
    pub channels: Channels,
    pub ucs_mpa: Option<f64>,
    pub mse_lint: Option<f64>,
    pub mse_lmax: Option<f64>,
}

/// Longest strike window drawn, s: a `t_se_s` far after `t0_s` (a damaged table) would make a
/// figure read the whole log.
const MAX_WINDOW_S: f64 = 10.0;

/// The strikes a figure can draw: finite times and a window of at most [`MAX_WINDOW_S`]; a
/// value that is not finite is treated as missing.
fn drawable(mut rows: Vec<StrikeRow>) -> Vec<StrikeRow> {
    rows.retain(|s| {
        let r = &s.record;
        [r.t0_s, r.t_se_s, r.pv_t0_psig, r.t_pkh_s, r.t_close_s]
            .iter()
            .all(|x| x.is_finite())
            && r.t_se_s >= r.t0_s
            && r.t_se_s - r.t0_s <= MAX_WINDOW_S
    });
    for s in &mut rows {
        let r = &mut s.record;
        for v in [
            &mut r.t_hp_s,
            &mut r.t_hlc_s,
            &mut r.y0_m,
            &mut r.l_int_m,
            &mut r.e_p_j,
            &mut r.e_lint_j,
            &mut r.e_lmax_j,
            &mut r.e_lc_j,
        ] {
            *v = v.filter(|x| x.is_finite());
        }
    }
    rows
}

/// A run id as part of a file name: letters, digits, `-` and `_` only, so that no id (`../x`,
/// `a/b`) can write outside the plots folder.
pub fn file_stem_of(id: &str) -> String {
    let s: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "run".into()
    } else {
        s
    }
}

impl Run {
    fn new(summary: &RunSummary, strikes: Vec<StrikeRow>, channels: Channels) -> Self {
        Self {
            id: summary.run_id.clone(),
            strikes: drawable(strikes),
            channels,
            ucs_mpa: summary.ucs_mpa,
            mse_lint: summary.mse_lint_mj_m3,
            mse_lmax: summary.mse_lmax_mj_m3,
        }
    }

    /// A run analysed in this process with `channels`.
    pub fn of(run: &wip_analyze::run::Run, channels: Channels) -> Self {
        let rows = run
            .records
            .iter()
            .map(|(f, r)| StrikeRow {
                run_id: run.info.id.clone(),
                file: run.files[*f].clone(),
                record: r.clone(),
            })
            .collect();
        Self::new(&run.summary, rows, channels)
    }
}

/// Read an analysis output directory: `strikes.parquet` by column name, `summary.json` into
/// typed summaries. The channel mappings come from the provenance, and the logs' relative names
/// are taken from the folder it records (the one `wip analyze` ran in), so that the figures can
/// be drawn from any folder.
pub fn read_outputs(dir: &Path) -> Result<Vec<Run>> {
    let parquet = dir.join("strikes.parquet");
    let mut strikes = read_strikes_parquet(&parquet)?;
    let prov = crate::out::table::read_parquet_provenance(&parquet)?.unwrap_or_default();
    if let Some(folder) = prov["folder"].as_str() {
        for s in &mut strikes {
            if Path::new(&s.file).is_relative() {
                s.file = Path::new(folder).join(&s.file).display().to_string();
            }
        }
    }
    let recorded = |id: &str| -> Channels {
        prov["runs"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|r| r["run_id"] == id)
            .and_then(|r| serde_json::from_value(r["channels"].clone()).ok())
            .unwrap_or_default()
    };
    let runs = crate::out::summary::read_runs(&dir.join("summary.json"))?;
    Ok(runs
        .iter()
        .map(|r| {
            let rows = strikes
                .iter()
                .filter(|s| s.run_id == r.run_id)
                .cloned()
                .collect();
            Run::new(r, rows, recorded(&r.run_id))
        })
        .collect())
}

/// A stretch of signals for drawing, times on the log's clock.
struct Trace {
    t: Vec<f64>,
    pv: Vec<f64>,
    ph: Vec<f64>,
    lc: Option<Vec<f64>>,
}

fn trace(file: &str, ch: &Channels, from: f64, to: f64) -> Result<Trace> {
    let log = Log::read_window(Path::new(file), ch, from, to)?;
    let t = (0..log.pv_psig.len())
        .map(|i| log.t_start_s + i as f64 * log.dt_s)
        .collect();
    Ok(Trace {
        t,
        pv: log.pv_psig,
        ph: log.ph_psig,
        lc: log.f_lc_n,
    })
}

const MAX_POINTS: usize = 4000;

fn series(t: &[f64], v: &[f64], scale: f64, t_off: f64) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(v)
        .filter(|(_, v)| v.is_finite())
        .map(|(t, v)| (t - t_off, v * scale))
        .collect();
    super::decimate(&pts, MAX_POINTS)
}

fn norm(v: &[f64]) -> f64 {
    let m = v
        .iter()
        .filter(|x| x.is_finite())
        .fold(0.0f64, |a, x| a.max(x.abs()));
    if m > 0.0 {
        1.0 / m
    } else {
        1.0
    }
}

struct Overview<'a> {
    run: &'a str,
    strikes: Vec<&'a StrikeRow>,
    tr: Trace,
}

impl Figure for Overview<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (t0, t1) = (
            self.tr.t.first().copied().unwrap_or(0.0),
            self.tr.t.last().copied().unwrap_or(1.0),
        );
        let tr = &self.tr;
        let mut lines = vec![("p_v / max", &tr.pv, VENT), ("p_h / max", &tr.ph, HAMMER)];
        if let Some(lc) = &tr.lc {
            lines.push(("F_LC / max", lc, LOAD));
        }
        let (ylo, _) = span(
            lines
                .iter()
                .flat_map(|(_, v, _)| {
                    let k = norm(v);
                    v.iter().map(move |x| x * k)
                })
                .chain([0.0]),
            0.05,
        );
        let (ylo, yhi) = (ylo.min(-0.1), 1.15);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{}: strikes with detected start and end (normalised signals)",
                    self.run
                ),
                (FONT, 26),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, ylo..yhi)
            .map_err(pe)?;
        mesh(&mut chart, "t (s)", "signal / max |signal|")?;
        for s in &self.strikes {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(s.record.t0_s, ylo), (s.record.t_se_s, yhi)],
                    GREY.mix(0.12).filled(),
                )))
                .map_err(pe)?;
            for (x, c) in [(s.record.t0_s, LOAD), (s.record.t_se_s, HAMMER)] {
                chart
                    .draw_series(LineSeries::new([(x, ylo), (x, yhi)], c.stroke_width(2)))
                    .map_err(pe)?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", s.record.strike),
                    (s.record.t0_s + 0.01 * (t1 - t0), 1.1),
                    (FONT, 20),
                )))
                .map_err(pe)?;
        }
        for (name, v, c) in lines {
            chart
                .draw_series(LineSeries::new(
                    series(&tr.t, v, norm(v), 0.0),
                    c.stroke_width(2),
                ))
                .map_err(pe)?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(3)));
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}

struct Single<'a> {
    run: &'a str,
    s: &'a StrikeRow,
    tr: Trace,
}

impl Figure for Single<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let s = self.s;
        let tr = &self.tr;
        let ms = |t: f64| (t - s.record.t0_s) * 1e3;
        let (x0, x1) = (ms(tr.t[0]), ms(*tr.t.last().unwrap_or(&s.record.t_se_s)));
        let (lo, hi) = span(tr.pv.iter().chain(&tr.ph).copied(), 0.08);
        let class = s.record.class.as_str();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{}: strike {} ({class}), events A-D",
                    self.run, s.record.strike
                ),
                (FONT, 26),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, lo..hi)
            .map_err(pe)?;
        mesh(&mut chart, "t - t0 (ms)", "pressure (psig)")?;
        for (name, v, c) in [("p_v", &tr.pv, VENT), ("p_h", &tr.ph, HAMMER)] {
            chart
                .draw_series(LineSeries::new(
                    series(&tr.t, v, 1.0, s.record.t0_s)
                        .into_iter()
                        .map(|(t, y)| (t * 1e3, y)),
                    c.stroke_width(2),
                ))
                .map_err(pe)?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(3)));
        }
        let events = [
            ("A valve opens", Some(0.0)),
            ("B p_h peak", Some(s.record.t_pkh_s)),
            ("C strike", s.record.t_hp_s),
            ("D valve closes", Some(s.record.t_close_s)),
        ];
        for (k, (name, t)) in events.iter().enumerate() {
            let Some(t) = t else { continue };
            let x = t * 1e3;
            chart
                .draw_series(LineSeries::new(
                    [(x, lo), (x, hi)],
                    BLACK.mix(0.6).stroke_width(1),
                ))
                .map_err(pe)?;
            let y = hi - (hi - lo) * (0.05 + 0.06 * k as f64);
            chart
                .draw_series(std::iter::once(Text::new(
                    name.to_string(),
                    (x + 0.3, y),
                    (FONT, 18),
                )))
                .map_err(pe)?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}

struct Energy<'a> {
    run: &'a Run,
}

impl Figure for Energy<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let s = &self.run.strikes;
        let ep: Vec<f64> = s.iter().filter_map(|x| x.record.e_p_j).collect();
        let lint: Vec<f64> = s.iter().filter_map(|x| x.record.e_lint_j).collect();
        let lmax: Vec<f64> = s.iter().filter_map(|x| x.record.e_lmax_j).collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        histogram(
            root,
            &format!(
                "{}: strike energy, normal strikes and all strikes under both bounds",
                self.run.id
            ),
            "E (J)",
            &[
                ("E|L_max, all", &lmax, BOUND_LMAX),
                ("E|L_int, all", &lint, BOUND_LINT),
                ("E_p, normal", &ep, NORMAL),
            ],
            &[("mean E_p", mean(&ep), ALL)],
        )
    }
}

struct Parameters<'a> {
    run: &'a Run,
}

impl Figure for Parameters<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let s = &self.run.strikes;
        let normal: Vec<&StrikeRow> = s
            .iter()
            .filter(|x| x.record.class == Class::Normal)
            .collect();
        let l_int: Vec<f64> = normal
            .iter()
            .filter_map(|x| x.record.l_int_m.map(|v| v * 1e3))
            .collect();
        let t_close: Vec<f64> = s.iter().map(|x| x.record.t_close_s * 1e3).collect();
        let pv: Vec<f64> = s.iter().map(|x| x.record.pv_t0_psig).collect();
        let t_hp: Vec<f64> = normal
            .iter()
            .filter_map(|x| x.record.t_hp_s.map(|v| v * 1e3))
            .collect();
        let panels = root.split_evenly((2, 2));
        let id = &self.run.id;
        histogram(
            &panels[0],
            &format!("{id}: L_int, normal"),
            "L_int (mm)",
            &[("normal", &l_int, NORMAL)],
            &[],
        )?;
        histogram(
            &panels[1],
            &format!("{id}: t_close, all"),
            "t_close (ms)",
            &[("all", &t_close, ALL)],
            &[],
        )?;
        histogram(
            &panels[2],
            &format!("{id}: p_v(t0), all"),
            "p_v(t0) (psig)",
            &[("all", &pv, VENT)],
            &[],
        )?;
        histogram(
            &panels[3],
            &format!("{id}: t_hp, normal"),
            "t_hp (ms)",
            &[("normal", &t_hp, HAMMER)],
            &[],
        )?;
        Ok(())
    }
}

/// A scatter of (x, y) pairs against the identity line, and the histogram of y - x.
struct Compare<'a> {
    title: String,
    x_desc: &'a str,
    y_desc: &'a str,
    d_desc: &'a str,
    pairs: Vec<(f64, f64)>,
}

impl Figure for Compare<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let panels = root.split_evenly((1, 2));
        let (lo, hi) = span(self.pairs.iter().flat_map(|p| [p.0, p.1]), 0.05);
        let mut chart = ChartBuilder::on(&panels[0])
            .caption(&self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(lo..hi, lo..hi)
            .map_err(pe)?;
        mesh(&mut chart, self.x_desc, self.y_desc)?;
        chart
            .draw_series(LineSeries::new([(lo, lo), (hi, hi)], GREY.stroke_width(2)))
            .map_err(pe)?
            .label("identity")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GREY.stroke_width(2)));
        chart
            .draw_series(
                self.pairs
                    .iter()
                    .map(|&(x, y)| Circle::new((x, y), 4, NORMAL.filled())),
            )
            .map_err(pe)?
            .label(format!("{} strikes", self.pairs.len()))
            .legend(|(x, y)| Circle::new((x + 10, y), 4, NORMAL.filled()));
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        let d: Vec<f64> = self.pairs.iter().map(|p| p.1 - p.0).collect();
        histogram(
            &panels[1],
            "difference",
            self.d_desc,
            &[("strikes", &d, ALL)],
            &[],
        )
    }
}

struct MseUcs<'a> {
    runs: Vec<&'a Run>,
}

impl Figure for MseUcs<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let pts = |f: fn(&Run) -> Option<f64>| -> Vec<(f64, f64, String)> {
            self.runs
                .iter()
                .filter_map(|r| Some((r.ucs_mpa?, f(r)?, r.id.clone())))
                .collect()
        };
        let (a, b) = (pts(|r| r.mse_lint), pts(|r| r.mse_lmax));
        let (x0, x1) = span(a.iter().chain(&b).map(|p| p.0).chain([0.0]), 0.15);
        let (_, y1) = span(a.iter().chain(&b).map(|p| p.1).chain([0.0]), 0.15);
        let mut chart = ChartBuilder::on(root)
            .caption("MSE against the simulant's UCS", (FONT, 26))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0.min(0.0)..x1, 0.0..y1)
            .map_err(pe)?;
        mesh(&mut chart, "UCS (MPa)", "MSE (MJ/m^3)")?;
        for (name, p, c) in [("MSE|L_int", &a, BOUND_LINT), ("MSE|L_max", &b, BOUND_LMAX)] {
            chart
                .draw_series(
                    p.iter()
                        .map(|(x, y, _)| Circle::new((*x, *y), 7, c.filled())),
                )
                .map_err(pe)?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 6, c.filled()));
            chart
                .draw_series(
                    p.iter()
                        .map(|(x, y, id)| Text::new(id.clone(), (*x, *y), (FONT, 16))),
                )
                .map_err(pe)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}

/// Write every figure of the output directory `dir` into `dir/plots/`; `channels` gives each
/// run's channel mapping (by run id). Returns the files written.
/// Draw the figures of the output directory `dir` into `dir/plots/`; `channels` may override a
/// run's recorded channel mapping (by run id).
pub fn plot_dir(dir: &Path, channels: &dyn Fn(&str) -> Option<Channels>) -> Result<Vec<PathBuf>> {
    plot(dir, &read_outputs(dir)?, channels)
}

/// Draw the figures of runs analysed in this process into `dir/plots/`.
pub fn plot_runs(
    dir: &Path,
    runs: &[wip_analyze::run::Run],
    channels: &dyn Fn(&str) -> Channels,
) -> Result<Vec<PathBuf>> {
    let runs: Vec<Run> = runs
        .iter()
        .map(|r| Run::of(r, channels(&r.info.id)))
        .collect();
    plot(dir, &runs, &|_| None)
}

fn plot(
    dir: &Path,
    runs: &[Run],
    channels: &dyn Fn(&str) -> Option<Channels>,
) -> Result<Vec<PathBuf>> {
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    let mut files = Vec::new();
    for run in runs {
        let id = &run.id;
        let ch = &channels(id).unwrap_or_else(|| run.channels.clone());
        let safe = file_stem_of(id);
        let stem = |name: &str| out.join(format!("{safe}_{name}"));
        if let Some(first) = run.strikes.first() {
            let shown: Vec<&StrikeRow> = run
                .strikes
                .iter()
                .filter(|s| s.file == first.file)
                .take(7)
                .collect();
            let (a, b) = (
                shown[0].record.t0_s - 0.1,
                shown
                    .last()
                    .map_or(first.record.t_se_s, |s| s.record.t_se_s)
                    + 0.1,
            );
            let tr = trace(&first.file, ch, a, b)?;
            if !tr.t.is_empty() {
                files.extend(save(
                    &Overview {
                        run: id,
                        strikes: shown,
                        tr,
                    },
                    &stem("overview"),
                )?);
            }
        }
        for (normal, name) in [(true, "strike_normal"), (false, "strike_abnormal")] {
            if let Some(s) = run
                .strikes
                .iter()
                .find(|s| (s.record.class == Class::Normal) == normal)
            {
                let tr = trace(&s.file, ch, s.record.t0_s - 0.01, s.record.t_se_s)?;
                if !tr.t.is_empty() {
                    files.extend(save(&Single { run: id, s, tr }, &stem(name))?);
                }
            }
        }
        if !run.strikes.is_empty() {
            files.extend(save(&Energy { run }, &stem("energy"))?);
            files.extend(save(&Parameters { run }, &stem("parameters"))?);
        }
        let lc: Vec<&StrikeRow> = run
            .strikes
            .iter()
            .filter(|s| {
                (s.record.class == Class::Normal)
                    && s.record.t_hlc_s.is_some()
                    && s.record.e_lc_j.is_some()
            })
            .collect();
        if !lc.is_empty() {
            let t = Compare {
                title: format!("{id}: strike time, load cell against pressure"),
                x_desc: "t_hp (ms)",
                y_desc: "t_hLC (ms)",
                d_desc: "t_hLC - t_hp (ms)",
                pairs: lc
                    .iter()
                    .filter_map(|s| Some((s.record.t_hp_s? * 1e3, s.record.t_hlc_s? * 1e3)))
                    .collect(),
            };
            files.extend(save(&t, &stem("lc_strike_time"))?);
            let e = Compare {
                title: format!("{id}: strike energy, load cell against pressure"),
                x_desc: "E_p (J)",
                y_desc: "E_LC (J)",
                d_desc: "E_LC - E_p (J)",
                pairs: lc
                    .iter()
                    .filter_map(|s| Some((s.record.e_p_j?, s.record.e_lc_j?)))
                    .collect(),
            };
            files.extend(save(&e, &stem("lc_energy"))?);
        }
    }
    let with_ucs: Vec<&Run> = runs
        .iter()
        .filter(|r| r.ucs_mpa.is_some() && (r.mse_lint.is_some() || r.mse_lmax.is_some()))
        .collect();
    if !with_ucs.is_empty() {
        files.extend(save(&MseUcs { runs: with_ucs }, &out.join("mse_vs_ucs"))?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use wip_analyze::record::{Class, StrikeRecord};

    fn row(t0: f64, t_se: f64, e: f64) -> StrikeRow {
        StrikeRow {
            run_id: "r".into(),
            file: "f".into(),
            record: StrikeRecord {
                strike: 0,
                t0_s: t0,
                t_se_s: t_se,
                pv_t0_psig: 97.0,
                t_pkh_s: 0.008,
                ph_peak_psig: 50.0,
                t_hp_s: Some(f64::NAN),
                t_close_s: 0.02,
                t_hlc_s: None,
                class: Class::Normal,
                reason: None,
                y0_m: Some(0.01),
                l_int_m: Some(0.06),
                e_p_j: Some(e),
                e_lint_j: Some(e),
                e_lmax_j: Some(f64::INFINITY),
                e_lc_j: None,
                shoot_iters: Some(7),
                e_p_sd_j: None,
            },
        }
    }

    /// A NaN or an absurd window in a table read back never reaches plotters (whose range
    /// assertion would panic) nor makes a figure read a whole log.
    #[test]
    fn only_drawable_strikes_reach_the_figures() {
        let rows = drawable(vec![
            row(1.0, 1.18, 12.0),
            row(f64::NAN, 1.18, 12.0),
            row(2.0, 1e9, 12.0),
            row(3.0, 3.18, f64::NAN),
        ]);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].record.e_p_j, Some(12.0));
        assert_eq!(rows[0].record.t_hp_s, None, "NaN is missing");
        assert_eq!(rows[0].record.e_lmax_j, None, "inf is missing");
        assert_eq!(rows[1].record.e_p_j, None);
        assert_eq!(file_stem_of("../../x"), "______x");
        assert_eq!(file_stem_of(""), "run");
    }
}
