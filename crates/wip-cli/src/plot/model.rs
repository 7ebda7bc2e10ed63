//! Figures of the model: one simulated strike (`fig:ModelStrikeExamples`: pressures
//! and `F_LC`; hammer speed and energy) and a one-parameter sweep on log-log axes with its
//! power-law fits (`fig:ModelMultiple30-100`).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use wip_model::trace::Sample;
use wip_model::PA_PER_PSI;

use super::{legend, mesh, pe, span, Figure, FONT};
use super::{ALL, EXHAUST, HAMMER, LOAD, NORMAL, VENT};

/// A simulated strike's trace.
pub struct StrikeTraces {
    pub title: String,
    pub samples: Vec<Sample>,
    pub p_atm_pa: f64,
    pub wob_n: f64,
    pub m_h_kg: f64,
    pub t_h_s: Option<f64>,
}

impl Figure for StrikeTraces {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let panels = root.split_evenly((2, 1));
        let s = super::decimate(&self.samples, 4000);
        let ms: Vec<f64> = s.iter().map(|x| x.t_s * 1e3).collect();
        let (t0, t1) = span(ms.iter().copied(), 0.0);
        let g = |p: f64| (p - self.p_atm_pa) / PA_PER_PSI;
        let pressures: [(&str, Vec<f64>, RGBColor); 3] = [
            ("p_v", s.iter().map(|x| g(x.p_v_pa)).collect(), VENT),
            ("p_h", s.iter().map(|x| g(x.p_h_pa)).collect(), HAMMER),
            ("p_e", s.iter().map(|x| g(x.p_e_pa)).collect(), EXHAUST),
        ];
        let f_lc: Vec<f64> = s.iter().map(|x| self.wob_n - x.f_h_n).collect();
        let (plo, phi) = span(pressures.iter().flat_map(|p| p.1.iter().copied()), 0.05);
        let (flo, fhi) = span(f_lc.iter().copied(), 0.05);
        let mut chart = ChartBuilder::on(&panels[0])
            .caption(
                format!("{}: pressures and load-cell force", self.title),
                (FONT, 24),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .right_y_label_area_size(70)
            .build_cartesian_2d(t0..t1, plo..phi)
            .map_err(pe)?
            .set_secondary_coord(t0..t1, flo..fhi);
        mesh(&mut chart, "t (ms)", "pressure (psig)")?;
        chart
            .configure_secondary_axes()
            .y_desc("F_LC (N)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()
            .map_err(pe)?;
        for (name, v, c) in &pressures {
            let c = *c;
            chart
                .draw_series(LineSeries::new(
                    ms.iter().copied().zip(v.iter().copied()),
                    c.stroke_width(2),
                ))
                .map_err(pe)?
                .label(*name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(3)));
        }
        chart
            .draw_secondary_series(LineSeries::new(
                ms.iter().copied().zip(f_lc.iter().copied()),
                LOAD.stroke_width(2),
            ))
            .map_err(pe)?
            .label("F_LC (right axis)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], LOAD.stroke_width(3)));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        let v: Vec<f64> = s.iter().map(|x| x.ydot_m_s).collect();
        let e: Vec<f64> = v.iter().map(|v| 0.5 * self.m_h_kg * v * v).collect();
        let (vlo, vhi) = span(v.iter().copied(), 0.05);
        let (_, ehi) = span(e.iter().copied().chain([0.0]), 0.05);
        let mut chart = ChartBuilder::on(&panels[1])
            .caption("hammer speed and kinetic energy", (FONT, 24))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .right_y_label_area_size(70)
            .build_cartesian_2d(t0..t1, vlo..vhi)
            .map_err(pe)?
            .set_secondary_coord(t0..t1, 0.0..ehi);
        mesh(&mut chart, "t (ms)", "speed (m/s)")?;
        chart
            .configure_secondary_axes()
            .y_desc("energy (J)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()
            .map_err(pe)?;
        chart
            .draw_series(LineSeries::new(
                ms.iter().copied().zip(v.iter().copied()),
                NORMAL.stroke_width(2),
            ))
            .map_err(pe)?
            .label("ydot")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], NORMAL.stroke_width(3)));
        chart
            .draw_secondary_series(LineSeries::new(
                ms.iter().copied().zip(e.iter().copied()),
                ALL.stroke_width(2),
            ))
            .map_err(pe)?
            .label("M_h ydot^2 / 2 (right axis)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], ALL.stroke_width(3)));
        if let Some(th) = self.t_h_s {
            let x = th * 1e3;
            chart
                .draw_series(LineSeries::new([(x, vlo), (x, vhi)], BLACK.mix(0.6)))
                .map_err(pe)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    "strike t_h",
                    (x, vhi - 0.1 * (vhi - vlo)),
                    (FONT, 18),
                )))
                .map_err(pe)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}

/// A one-parameter sweep: `t_h` and `E` against the parameter, with the fits `y = a x^b`.
pub struct SweepFits {
    pub name: String,
    pub t_h: Vec<(f64, f64)>,
    pub e: Vec<(f64, f64)>,
    /// (b, a) of each fit.
    pub t_fit: Option<(f64, f64)>,
    pub e_fit: Option<(f64, f64)>,
}

/// Log-log axes drawn as linear axes of `ln x`, `ln y`, labelled with the values themselves
/// (plotters' own log axes label only the powers of ten).
fn loglog<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    pts: &[(f64, f64)],
    fit: Option<(f64, f64)>,
    colour: RGBColor,
) -> Result<()> {
    let pos: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    let (x0, x1) = span(pos.iter().map(|p| p.0), 0.05);
    let (y0, y1) = span(pos.iter().map(|p| p.1), 0.1);
    let label = |v: &f64| {
        let x = v.exp();
        if x >= 100.0 {
            format!("{x:.0}")
        } else if x >= 1.0 {
            format!("{x:.1}")
        } else {
            format!("{x:.4}")
        }
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 24))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc(format!("{x_desc} (log scale)"))
        .y_desc(format!("{y_desc} (log scale)"))
        .x_label_formatter(&label)
        .y_label_formatter(&label)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(pe)?;
    chart
        .draw_series(
            pos.iter()
                .map(|&(x, y)| Circle::new((x, y), 5, colour.filled())),
        )
        .map_err(pe)?
        .label("model")
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
    if let Some((b, a)) = fit {
        let line = [(x0, a.ln() + b * x0), (x1, a.ln() + b * x1)];
        chart
            .draw_series(LineSeries::new(line, BLACK.stroke_width(2)))
            .map_err(pe)?
            .label(format!("fit {a:.4} x^{b:.3}"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

impl Figure for SweepFits {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let panels = root.split_evenly((1, 2));
        loglog(
            &panels[0],
            "strike time",
            &self.name,
            "t_h (s)",
            &self.t_h,
            self.t_fit,
            HAMMER,
        )?;
        loglog(
            &panels[1],
            "strike energy",
            &self.name,
            "E (J)",
            &self.e,
            self.e_fit,
            NORMAL,
        )?;
        Ok(())
    }
}
