//! The grouped bar chart (Anderson 2010 Fig. 4, Day 2024 Fig. 8): one group
//! per activity or load, one bar per model variant, published values as
//! black diamonds, "n/c" where a value was not computed; a plotters chart
//! (axes, grid lines, rotated axis title) with the legend beside it.

use plotters::coord::CoordTranslate;
use plotters::coord::Shift;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    Axis, BarChart, CAPTION_PX, FigureError, HEADER_PX, INK, MUTED, Picture, Rgb, TICK_PX,
    TITLE_PX, drawn, font, label, rgb, step_decimals, text_size, tick_label, title_centre,
};

/// Series colours: Okabe–Ito (colour-blind safe) without black, which is
/// kept for the published-value markers; then a neutral grey.
const PALETTE: [Rgb; 8] = [
    [0xe6, 0x9f, 0x00],
    [0x56, 0xb4, 0xe9],
    [0x00, 0x9e, 0x73],
    [0xf0, 0xe4, 0x42],
    [0x00, 0x72, 0xb2],
    [0xd5, 0x5e, 0x00],
    [0xcc, 0x79, 0xa7],
    [0x99, 0x99, 0x99],
];

/// Colour of series `i`.
pub(super) fn series_color(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

/// A series colour darkened for the bar's outline.
fn edge(c: Rgb) -> RGBColor {
    let d = c.map(|k| (k as f64 * 0.6) as u8);
    rgb(d)
}

const GRID: Rgb = [232, 232, 232];
const PLOT_H: usize = 380;
const REF_LABEL: &str = "published value";

fn check_bars(chart: &BarChart) -> Result<(), FigureError> {
    let shape_ok = |m: &Vec<Vec<Option<f64>>>| {
        m.len() == chart.series.len() && m.iter().all(|r| r.len() == chart.groups.len())
    };
    if !shape_ok(&chart.values) {
        return Err(FigureError::Invalid(format!(
            "values must be [{} series][{} groups]",
            chart.series.len(),
            chart.groups.len()
        )));
    }
    if !chart.reference.is_empty() && !shape_ok(&chart.reference) {
        return Err(FigureError::Invalid(
            "reference must be empty or the same shape as values".into(),
        ));
    }
    Ok(())
}

/// A bar chart with every position worked out.
pub(super) struct BarLayout<'a> {
    chart: &'a BarChart,
    /// The value axis: range (whole tick steps), ticks, their decimals.
    y: (f64, f64),
    ticks: Vec<f64>,
    decimals: usize,
    has_ref: bool,
    width: usize,
    height: usize,
    /// Plot area: left, top, width.
    plot: (usize, usize, usize),
    /// Width of the y-axis label area (tick labels and the axis title).
    y_area: usize,
    x_area: usize,
    legend_x: usize,
    title_w: usize,
}

impl<'a> BarLayout<'a> {
    pub(super) fn new(chart: &'a BarChart) -> Result<Self, FigureError> {
        check_bars(chart)?;
        super::font_ready()?;
        let (ns, ng) = (chart.series.len(), chart.groups.len());
        let finite = |m: &Vec<Vec<Option<f64>>>| -> Vec<f64> {
            m.iter()
                .flatten()
                .flatten()
                .copied()
                .filter(|v| v.is_finite())
                .collect()
        };
        let (vals, refs) = (finite(&chart.values), finite(&chart.reference));
        let lo = vals.iter().chain(&refs).copied().fold(0.0f64, f64::min);
        let mut hi = vals.iter().chain(&refs).copied().fold(0.0f64, f64::max);
        if hi - lo <= 0.0 {
            hi = lo + 1.0;
        }
        // plotters' round steps over the data, the axis widened to whole steps
        let keys = RangedCoordf64::from(lo..hi).key_points(6);
        let step = match keys.as_slice() {
            [a, b, ..] => b - a,
            _ => hi - lo,
        };
        let k0 = (lo / step + 1e-9).floor() as i64;
        let k1 = (hi / step - 1e-9).ceil() as i64;
        let ticks: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
        let decimals = step_decimals(step);
        let y = (k0 as f64 * step, k1 as f64 * step);

        let title_h = if chart.title.is_empty() {
            0
        } else {
            text_size(&chart.title, TITLE_PX).1 + 16
        };
        let ylab_h = if chart.y_label.is_empty() {
            0
        } else {
            text_size(&chart.y_label, HEADER_PX - 2.0).1 + 10
        };
        let tick_w = ticks
            .iter()
            .map(|&t| text_size(&tick_label(t, decimals), TICK_PX).0)
            .max()
            .unwrap_or(0);
        let has_ref = !refs.is_empty();
        let legend_w = chart
            .series
            .iter()
            .map(|s| text_size(s, TICK_PX).0)
            .chain(has_ref.then(|| text_size(REF_LABEL, TICK_PX).0))
            .max()
            .unwrap_or(0);
        let legend_rows = ns + usize::from(has_ref);
        let y_area = 16 + ylab_h + tick_w + 11;
        let x_area = text_size("Mg", HEADER_PX - 2.0).1 + 12;
        let top = 16 + title_h;
        let slot = (ns.max(1) * 30 + 44).max(120);
        let plot_w = (ng.max(1) * slot).max(420);
        let legend_x = y_area + plot_w + 24;
        let width = legend_x
            + if legend_rows > 0 {
                14 + 8 + legend_w + 16
            } else {
                0
            };
        let title_w = text_size(&chart.title, TITLE_PX).0;
        let width = width.max(title_w + 32);
        let height = (top + PLOT_H + x_area + 14).max(top + legend_rows * 22 + 16);
        Ok(BarLayout {
            chart,
            y,
            ticks,
            decimals,
            has_ref,
            width,
            height,
            plot: (y_area, top, plot_w),
            y_area,
            x_area,
            legend_x,
            title_w,
        })
    }

    /// Left and right of the bar of series `s` in group `g`, in x units
    /// (group `g` spans g..g+1; its bars fill the middle 80 %).
    fn bar_x(&self, g: usize, s: usize) -> (f64, f64) {
        let bw = 0.8 / self.chart.series.len().max(1) as f64;
        let a = g as f64 + 0.1 + s as f64 * bw;
        (a, a + bw)
    }

    fn legend<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let (lx, top) = (self.legend_x as i32, self.plot.1 as i32);
        let style = font(TICK_PX, INK);
        for (s, name) in self.chart.series.iter().enumerate() {
            let y = top + s as i32 * 22;
            let col = series_color(s);
            drawn(root.draw(&Rectangle::new(
                [(lx, y + 2), (lx + 14, y + 16)],
                rgb(col).filled(),
            )))?;
            drawn(root.draw(&Rectangle::new([(lx, y + 2), (lx + 14, y + 16)], edge(col))))?;
            drawn(root.draw(&label(
                name,
                (lx + 22, y + 9),
                &style,
                (HPos::Left, VPos::Center),
            )))?;
        }
        if self.has_ref {
            let y = top + self.chart.series.len() as i32 * 22;
            diamond(root, (lx + 7, y + 9), 5, BLACK)?;
            drawn(root.draw(&label(
                REF_LABEL,
                (lx + 22, y + 9),
                &style,
                (HPos::Left, VPos::Center),
            )))?;
        }
        Ok(())
    }
}

/// Draw a filled diamond of half-diagonal `r` pixels centred at `at`.
fn diamond<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    r: i32,
    color: RGBColor,
) -> Result<(), FigureError> {
    let shape = Polygon::new(vec![(0, -r), (r, 0), (0, r), (-r, 0)], color.filled());
    drawn(area.draw(&(EmptyElement::at(at) + shape)))
}

impl Picture for BarLayout<'_> {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let c = self.chart;
        let (ns, ng) = (c.series.len(), c.groups.len());
        let (left, top, plot_w) = self.plot;
        if !c.title.is_empty() {
            let x = title_centre(left + plot_w / 2, self.title_w, self.width);
            drawn(root.draw(&label(
                &c.title,
                (x as i32, 16),
                &font(TITLE_PX, INK),
                (HPos::Center, VPos::Top),
            )))?;
        }
        let area = root.clone().shrink(
            (0, top as i32),
            (
                (self.y_area + plot_w + 1) as i32,
                (PLOT_H + self.x_area) as i32,
            ),
        );
        let centres: Vec<f64> = (0..ng).map(|g| g as f64 + 0.5).collect();
        let values = self
            .ticks
            .iter()
            .map(|&t| tick_label(t, self.decimals))
            .collect();
        let mut chart = drawn(
            ChartBuilder::on(&area)
                .margin_left(12)
                .set_label_area_size(LabelAreaPosition::Left, (self.y_area - 12) as u32)
                .set_label_area_size(LabelAreaPosition::Bottom, self.x_area as u32)
                .build_cartesian_2d(
                    Axis::new(0.0, ng.max(1) as f64, centres, c.groups.clone()),
                    Axis::new(self.y.0, self.y.1, self.ticks.clone(), values),
                ),
        )?;
        drawn(
            chart
                .configure_mesh()
                .disable_x_mesh()
                .bold_line_style(rgb(GRID))
                .light_line_style(TRANSPARENT)
                .axis_style(rgb(INK))
                .set_tick_mark_size(LabelAreaPosition::Left, 5)
                .set_tick_mark_size(LabelAreaPosition::Bottom, 5)
                .x_label_style(font(HEADER_PX - 2.0, INK))
                .y_label_style(font(TICK_PX, INK))
                .axis_desc_style(font(HEADER_PX - 2.0, INK))
                .y_desc(c.y_label.clone())
                .draw(),
        )?;
        // Bars (filled, then a darker outline), and "n/c" where not computed.
        let nc_style = font(CAPTION_PX, MUTED);
        let nc_w = text_size("n/c", CAPTION_PX).0 as f64;
        let px_per_x = plot_w as f64 / ng.max(1) as f64;
        for g in 0..ng {
            for s in 0..ns {
                let (a, b) = self.bar_x(g, s);
                match c.values[s][g].filter(|v| v.is_finite()) {
                    Some(v) => {
                        let col = series_color(s);
                        // one pixel of white between neighbouring bars
                        let inset = 0.5 / px_per_x;
                        let corners = [(a + inset, 0.0), (b - inset, v)];
                        drawn(chart.draw_series([
                            Rectangle::new(corners, rgb(col).filled()),
                            Rectangle::new(corners, edge(col)),
                        ]))?;
                    }
                    None => {
                        // Horizontal when it fits the bar, else reading upwards.
                        let vertical = nc_w > (b - a) * px_per_x - 2.0;
                        let style = if vertical {
                            nc_style.transform(FontTransform::Rotate270)
                        } else {
                            nc_style.clone()
                        };
                        let (h, v) = if vertical {
                            (HPos::Left, VPos::Center)
                        } else {
                            (HPos::Center, VPos::Bottom)
                        };
                        let mark = EmptyElement::at(((a + b) / 2.0, 0.0))
                            + Text::new("n/c", (0, -4), style.pos(Pos::new(h, v)));
                        drawn(chart.draw_series([mark]))?;
                    }
                }
            }
        }
        // The zero line when the axis goes below zero.
        if self.y.0 < 0.0 {
            let zero = [(0.0, 0.0), (ng.max(1) as f64, 0.0)];
            drawn(chart.draw_series([PathElement::new(zero, rgb(INK))]))?;
        }
        if self.has_ref {
            for g in 0..ng {
                for s in 0..ns {
                    if let Some(v) = c.reference[s][g].filter(|v| v.is_finite()) {
                        let (a, b) = self.bar_x(g, s);
                        let at = ((a + b) / 2.0, v);
                        diamond(chart.plotting_area(), at, 7, WHITE)?;
                        diamond(chart.plotting_area(), at, 5, BLACK)?;
                    }
                }
            }
        }
        if ng == 0 || ns == 0 {
            let mid = (
                left as i32 + plot_w as i32 / 2,
                top as i32 + PLOT_H as i32 / 2,
            );
            drawn(root.draw(&label(
                "no data",
                mid,
                &font(HEADER_PX, MUTED),
                (HPos::Center, VPos::Center),
            )))?;
        }
        self.legend(root)
    }
}
