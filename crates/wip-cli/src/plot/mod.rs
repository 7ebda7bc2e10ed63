//! Figures with plotters, laid out like the paper's. Every figure is drawn
//! once per backend, as PNG and as SVG, 1200 × 800, with the same colours for the same signal
//! everywhere ([`VENT`], [`HAMMER`], [`LOAD`], ...). Text uses DejaVu Sans, embedded (see
//! `assets/fonts/DejaVu-LICENSE.txt`), so figures look the same on every machine and no system
//! font library is needed. Files are written to a temporary name and renamed into place.

pub mod analysis;
pub mod model;

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Figure size, pixels.
pub const SIZE: (u32, u32) = (1200, 800);

pub const VENT: RGBColor = RGBColor(31, 119, 180);
pub const HAMMER: RGBColor = RGBColor(214, 39, 40);
pub const LOAD: RGBColor = RGBColor(44, 160, 44);
pub const EXHAUST: RGBColor = RGBColor(148, 103, 189);
pub const NORMAL: RGBColor = RGBColor(31, 119, 180);
pub const ALL: RGBColor = RGBColor(255, 127, 14);
pub const BOUND_LINT: RGBColor = RGBColor(44, 160, 44);
pub const BOUND_LMAX: RGBColor = RGBColor(214, 39, 40);
pub const GREY: RGBColor = RGBColor(120, 120, 120);

pub const FONT: &str = "sans-serif";

static FONT_ONCE: Once = Once::new();

fn register_font() {
    FONT_ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");
        // The font is embedded at build time; a bad one would be a build defect.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, bytes);
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, bytes);
    });
}

/// A figure that can draw itself on any backend.
pub trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Plotters errors carry the backend's error type; text is all we need.
pub fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e:?}")
}

/// Draw `fig` to `stem.png` and `stem.svg`; returns the two paths.
pub fn save(fig: &impl Figure, stem: &Path) -> Result<[PathBuf; 2]> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let tmp = |p: &Path, ext: &str| {
        p.with_file_name(format!(
            ".{}.tmp-{}.{ext}",
            p.file_stem()
                .map(|s| s.to_string_lossy())
                .unwrap_or_default(),
            std::process::id()
        ))
    };
    let (tp, ts) = (tmp(&png, "png"), tmp(&svg, "svg"));
    let drawn = (|| -> Result<()> {
        {
            let root = BitMapBackend::new(&tp, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(pe)?;
            fig.draw(&root)?;
            root.present().map_err(pe)?;
        }
        let root = SVGBackend::new(&ts, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        fig.draw(&root)?;
        root.present().map_err(pe)
    })();
    // Messages name the figure, never its temporary file, and leave none behind.
    if let Err(e) = drawn {
        for t in [&tp, &ts] {
            let _ = std::fs::remove_file(t);
        }
        return Err(e.context(format!("{}: cannot draw the figure", png.display())));
    }
    for (t, p) in [(&tp, &png), (&ts, &svg)] {
        std::fs::rename(t, p)
            .with_context(|| format!("{}: cannot rename into place", p.display()))?;
    }
    Ok([png, svg])
}

/// A range around finite values with a margin; a default when there are none.
pub fn span(v: impl IntoIterator<Item = f64>, margin: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.into_iter().filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * hi.abs().max(1.0) {
        let d = hi.abs().max(1.0) * 0.05;
        return (lo - d, hi + d);
    }
    let m = (hi - lo) * margin;
    (lo - m, hi + m)
}

/// Every `k`-th point, so that at most `max` are drawn (drawing only; never the analysis).
pub fn decimate<T: Copy>(v: &[T], max: usize) -> Vec<T> {
    let k = v.len().div_ceil(max.max(1)).max(1);
    v.iter().step_by(k).copied().collect()
}

/// Histogram bins of `v` over `[lo, hi]`: (left, right, count).
pub fn bins(v: &[f64], lo: f64, hi: f64, n: usize) -> Vec<(f64, f64, f64)> {
    let w = (hi - lo) / n as f64;
    let mut c = vec![0.0; n];
    for &x in v.iter().filter(|x| x.is_finite()) {
        let k = (((x - lo) / w).floor() as isize).clamp(0, n as isize - 1) as usize;
        c[k] += 1.0;
    }
    (0..n)
        .map(|k| (lo + k as f64 * w, lo + (k + 1) as f64 * w, c[k]))
        .collect()
}

/// The axes: mesh, labels and their descriptions, in the figures' fonts.
pub fn mesh<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x_desc: impl Into<String>,
    y_desc: impl Into<String>,
) -> Result<()> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(pe)
}

/// The series legend, boxed, at `pos`.
pub fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    pos: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 16))
        .position(pos)
        .draw()
        .map_err(pe)
}

/// Draw a histogram of `v` on a prepared chart area, with a caption and axis labels.
pub fn histogram<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    series: &[(&str, &[f64], RGBColor)],
    lines: &[(&str, f64, RGBColor)],
) -> Result<()> {
    let all: Vec<f64> = series.iter().flat_map(|s| s.1.iter().copied()).collect();
    let (lo, hi) = span(all.iter().copied().chain(lines.iter().map(|l| l.1)), 0.05);
    let n = 20;
    let binned: Vec<Vec<(f64, f64, f64)>> = series.iter().map(|s| bins(s.1, lo, hi, n)).collect();
    let top = binned
        .iter()
        .flat_map(|b| b.iter().map(|x| x.2))
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, 0.0..top * 1.15)
        .map_err(pe)?;
    mesh(&mut chart, x_desc, "strikes")?;
    for ((name, _, colour), b) in series.iter().zip(&binned) {
        let c = *colour;
        chart
            .draw_series(
                b.iter()
                    .map(|&(x0, x1, k)| Rectangle::new([(x0, 0.0), (x1, k)], c.mix(0.45).filled())),
            )
            .map_err(pe)?
            .label(format!("{name} ({})", b.iter().map(|x| x.2).sum::<f64>()))
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.mix(0.45).filled())
            });
    }
    for &(name, x, colour) in lines {
        chart
            .draw_series(LineSeries::new(
                [(x, 0.0), (x, top * 1.1)],
                colour.stroke_width(3),
            ))
            .map_err(pe)?
            .label(format!("{name} = {x:.3}"))
            .legend(move |(a, b)| PathElement::new([(a, b), (a + 16, b)], colour.stroke_width(3)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers() {
        assert_eq!(span([1.0, f64::NAN, 3.0], 0.0), (1.0, 3.0));
        assert_eq!(span([], 0.1), (0.0, 1.0));
        assert_eq!(decimate(&[1, 2, 3, 4, 5], 2), vec![1, 4]);
        let b = bins(&[0.0, 0.5, 1.0, 9.9, f64::NAN], 0.0, 10.0, 10);
        // Bins of width 1: 0.0 and 0.5 in the first, 1.0 in the second, 9.9 in the last.
        assert_eq!((b[0].2, b[1].2, b[9].2), (2.0, 1.0, 1.0));
        assert_eq!(
            b.iter().map(|x| x.2).sum::<f64>(),
            4.0,
            "NaN is not counted"
        );
    }
}
