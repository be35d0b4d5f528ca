//! The map figure (Anderson 2010 Fig. 3, Day 2024 Fig. 7): a grid of
//! pressure-map panels with row and column titles, a caption under each
//! panel, a grey "not computed" box for a missing one, and one colour bar
//! (a plotters chart with its own axis) with the "no contact" swatch.

use plotters::coord::Shift;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::element::BitMapElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::raster::panel_picture;
use super::{
    Axis, CAPTION_PX, FRAME, FigureError, HEADER_PX, INK, MISSING_FILL, MUTED, MapFigure, MapPanel,
    NO_CONTACT, PAPER, Picture, TICK_PX, TITLE_PX, drawn, font, label, pressure_color, rgb,
    step_decimals, text_size, tick_label, title_centre, viridis,
};

/// Map cell side and gap between cells, pixels.
const CELL: usize = 230;
const GAP: usize = 10;
/// Margin inside a cell around the map.
const PAD: usize = 10;
/// Colour bar width and its longest height, pixels.
const BAR_W: usize = 22;
const BAR_MAX_H: usize = 460;
/// Tick mark length on the colour bar.
const TICK_LEN: usize = 5;

/// A map figure with every position worked out.
pub(super) struct MapLayout<'a> {
    fig: &'a MapFigure,
    vmax: f64,
    /// Colour bar ticks, their decimals, whether the last is the added top.
    ticks: Vec<f64>,
    decimals: usize,
    top_tick: bool,
    width: usize,
    height: usize,
    /// Left and top of the panel grid.
    left: usize,
    top: usize,
    grid_w: usize,
    grid_h: usize,
    cell_h: usize,
    caption_h: usize,
    /// Colour bar: left, top, height; width of its tick labels.
    bar: (usize, usize, usize),
    tick_w: usize,
    title_w: usize,
}

/// Top of the colour scale for `fig`: the given `vmax`, or the largest
/// finite value over all panels (1 when there is none above zero).
fn map_scale(fig: &MapFigure) -> Result<f64, FigureError> {
    if let Some(v) = fig.vmax {
        if !(v.is_finite() && v > 0.0) {
            return Err(FigureError::Invalid(format!(
                "vmax must be positive and finite, got {v}"
            )));
        }
        return Ok(v);
    }
    let max = fig
        .panels
        .iter()
        .flatten()
        .flat_map(|p| p.values.iter().flatten())
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    Ok(if max > 0.0 { max } else { 1.0 })
}

fn check_map(fig: &MapFigure) -> Result<(), FigureError> {
    let want = fig.rows.len() * fig.cols.len();
    if fig.panels.len() != want {
        return Err(FigureError::Invalid(format!(
            "{} panels for {} rows × {} columns",
            fig.panels.len(),
            fig.rows.len(),
            fig.cols.len()
        )));
    }
    for (i, p) in fig.panels.iter().enumerate() {
        if let Some(p) = p
            && p.values.len() != p.triangles.len()
        {
            return Err(FigureError::Invalid(format!(
                "panel {i}: {} triangles but {} value triples",
                p.triangles.len(),
                p.values.len()
            )));
        }
    }
    Ok(())
}

/// The colour bar's labelled values on 0..`vmax`: plotters' round key
/// points, their decimals, and whether `vmax` itself was added (when it is
/// not a key point and has room: at least 16 px above the last on a bar
/// `bar_h` high; it is printed with one decimal more).
fn bar_ticks(vmax: f64, bar_h: usize) -> (Vec<f64>, usize, bool) {
    let mut ticks = RangedCoordf64::from(0f64..vmax).key_points(6);
    ticks.retain(|&t| (0.0..=vmax * (1.0 + 1e-12)).contains(&t));
    let step = match ticks.as_slice() {
        [a, b, ..] => b - a,
        _ => vmax,
    };
    let decimals = step_decimals(step);
    let room = ticks
        .last()
        .is_some_and(|&last| (vmax - last) / vmax * bar_h as f64 >= 16.0);
    if room {
        ticks.push(vmax);
    }
    (ticks, decimals, room)
}

impl<'a> MapLayout<'a> {
    pub(super) fn new(fig: &'a MapFigure) -> Result<Self, FigureError> {
        check_map(fig)?;
        super::font_ready()?;
        let vmax = map_scale(fig)?;
        let (nr, nc) = (fig.rows.len(), fig.cols.len());
        let title_h = if fig.title.is_empty() {
            0
        } else {
            text_size(&fig.title, TITLE_PX).1 + 12
        };
        let header_h = text_size("Mg", HEADER_PX).1;
        let row_w = fig
            .rows
            .iter()
            .map(|r| text_size(r, HEADER_PX).0)
            .max()
            .unwrap_or(0);
        let captions = fig.panels.iter().flatten().any(|p| !p.title.is_empty());
        let caption_h = if captions {
            text_size("Mg", CAPTION_PX).1 + 6
        } else {
            0
        };
        let cell_h = CELL + caption_h;
        let left = 16 + if row_w > 0 { row_w + 14 } else { 0 };
        let top = 14 + title_h + header_h + 10;
        let grid_w = nc.max(1) * CELL + nc.saturating_sub(1) * GAP;
        let grid_h = nr.max(1) * cell_h + nr.saturating_sub(1) * GAP;

        let bar_h = grid_h.clamp(120.min(grid_h), BAR_MAX_H);
        let (ticks, decimals, top_tick) = bar_ticks(vmax, bar_h);
        let tick_w = ticks
            .iter()
            .map(|&t| text_size(&tick_label(t, decimals + 1), TICK_PX).0)
            .max()
            .unwrap_or(0);
        let nc_w = text_size("no contact", CAPTION_PX).0;
        let label_h = text_size("Mg", TICK_PX).1;
        let bar_x = left + grid_w + 28;
        let bar_y = top + grid_h.saturating_sub(bar_h + 40) / 2;
        let right = 28
            + BAR_W
            + (TICK_LEN + 4 + tick_w).max(nc_w.saturating_sub(BAR_W) + 4)
            + 12
            + label_h
            + 16;
        let title_w = text_size(&fig.title, TITLE_PX).0;
        let width = (left + grid_w + right).max(title_w + 32);
        let height = top + grid_h.max(bar_h + 40) + 16;
        Ok(MapLayout {
            fig,
            vmax,
            ticks,
            decimals,
            top_tick,
            width,
            height,
            left,
            top,
            grid_w,
            grid_h,
            cell_h,
            caption_h,
            bar: (bar_x, bar_y, bar_h),
            tick_w,
            title_w,
        })
    }

    fn bar_label(&self) -> String {
        if self.fig.unit.is_empty() {
            "Contact pressure".to_string()
        } else {
            format!("Contact pressure ({})", self.fig.unit)
        }
    }

    /// One cell at (x0, y0): the map fitted with equal aspect and its
    /// caption, or a grey "not computed" box.
    fn panel<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        panel: Option<&MapPanel>,
        (x0, y0): (i32, i32),
    ) -> Result<(), FigureError> {
        let c = CELL as i32;
        let centre = (x0 + c / 2, y0 + c / 2);
        let frame = Rectangle::new([(x0, y0), (x0 + c - 1, y0 + c - 1)], rgb(FRAME));
        let muted = font(HEADER_PX - 2.0, MUTED);
        let Some(p) = panel else {
            let fill = Rectangle::new([(x0, y0), (x0 + c, y0 + c)], rgb(MISSING_FILL).filled());
            drawn(root.draw(&fill))?;
            drawn(root.draw(&frame))?;
            let text = label("not computed", centre, &muted, (HPos::Center, VPos::Center));
            return drawn(root.draw(&text));
        };
        drawn(root.draw(&frame))?;
        if self.caption_h > 0 {
            let caption = label(
                &p.title,
                (centre.0, y0 + c + 4),
                &font(CAPTION_PX, MUTED),
                (HPos::Center, VPos::Top),
            );
            drawn(root.draw(&caption))?;
        }
        let side = CELL - 2 * PAD;
        let shade = |v: f64| pressure_color(v, self.vmax);
        match panel_picture(&p.triangles, &p.values, side, PAPER, &shade) {
            Some(picture) => {
                let pos = (x0 + PAD as i32, y0 + PAD as i32);
                let element = BitMapElement::<(i32, i32)>::with_owned_buffer(
                    pos,
                    (picture.w as u32, picture.h as u32),
                    picture.px,
                )
                .ok_or_else(|| FigureError::Draw("map picture of the wrong size".into()))?;
                drawn(root.draw(&element))
            }
            None => drawn(root.draw(&label(
                "no surface",
                centre,
                &muted,
                (HPos::Center, VPos::Center),
            ))),
        }
    }

    /// The colour bar: a chart of 0..vmax with its axis and title on the
    /// right, the gradient as one rectangle per pixel row, and the "no
    /// contact" swatch under it.
    fn colour_bar<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), FigureError> {
        let (bx, by, bh) = self.bar;
        let label_area = TICK_LEN + 4 + self.tick_w + 12 + text_size("Mg", TICK_PX).1 + 4;
        let area = root.clone().shrink(
            (bx as i32, by as i32),
            ((BAR_W + label_area) as i32, bh as i32),
        );
        let mut chart = drawn(
            ChartBuilder::on(&area)
                .set_label_area_size(LabelAreaPosition::Right, label_area as u32)
                .build_cartesian_2d(0f64..1f64, 0f64..self.vmax),
        )?
        .set_secondary_coord(0f64..1f64, {
            let labels = self
                .ticks
                .iter()
                .enumerate()
                .map(|(i, &t)| {
                    let top = self.top_tick && i + 1 == self.ticks.len();
                    tick_label(t, self.decimals + usize::from(top))
                })
                .collect();
            Axis::new(0.0, self.vmax, self.ticks.clone(), labels)
        });
        let rows = bh.max(1);
        drawn(chart.draw_series((0..rows).map(|i| {
            let (lo, hi) = (i as f64 / rows as f64, (i + 1) as f64 / rows as f64);
            Rectangle::new(
                [(0.0, lo * self.vmax), (1.0, hi * self.vmax)],
                rgb(viridis((lo + hi) / 2.0)).filled(),
            )
        })))?;
        drawn(
            chart
                .configure_secondary_axes()
                .axis_style(rgb(INK))
                .set_tick_mark_size(LabelAreaPosition::Right, TICK_LEN as i32)
                .label_style(font(TICK_PX, INK))
                .draw(),
        )?;
        let (bxi, byi, bhi) = (bx as i32, by as i32, bh as i32);
        let w = BAR_W as i32;
        // The scale's title, reading upwards beside the tick labels.
        let x = bxi + w + (TICK_LEN + 4 + self.tick_w + 12) as i32;
        let title = font(TICK_PX, INK).transform(FontTransform::Rotate270);
        drawn(root.draw(&label(
            &self.bar_label(),
            (x, byi + bhi / 2),
            &title,
            (HPos::Center, VPos::Top),
        )))?;
        drawn(root.draw(&Rectangle::new(
            [(bxi - 1, byi - 1), (bxi + w, byi + bhi)],
            rgb(INK),
        )))?;
        let sy = byi + bhi + 14;
        drawn(root.draw(&Rectangle::new(
            [(bxi, sy), (bxi + w, sy + 14)],
            rgb(NO_CONTACT).filled(),
        )))?;
        drawn(root.draw(&Rectangle::new(
            [(bxi - 1, sy - 1), (bxi + w, sy + 14)],
            rgb(INK),
        )))?;
        drawn(root.draw(&label(
            "no contact",
            (bxi, sy + 19),
            &font(CAPTION_PX, INK),
            (HPos::Left, VPos::Top),
        )))
    }
}

impl Picture for MapLayout<'_> {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let fig = self.fig;
        let (nr, nc) = (fig.rows.len(), fig.cols.len());
        if !fig.title.is_empty() {
            let x = title_centre(self.left + self.grid_w / 2, self.title_w, self.width);
            drawn(root.draw(&label(
                &fig.title,
                (x as i32, 14),
                &font(TITLE_PX, INK),
                (HPos::Center, VPos::Top),
            )))?;
        }
        let header = font(HEADER_PX, INK);
        for (j, name) in fig.cols.iter().enumerate() {
            let cx = self.left + j * (CELL + GAP) + CELL / 2;
            let pos = (cx as i32, self.top as i32 - 8);
            drawn(root.draw(&label(name, pos, &header, (HPos::Center, VPos::Bottom))))?;
        }
        for (i, name) in fig.rows.iter().enumerate() {
            let cy = self.top + i * (self.cell_h + GAP) + CELL / 2;
            let pos = (self.left as i32 - 14, cy as i32);
            drawn(root.draw(&label(name, pos, &header, (HPos::Right, VPos::Center))))?;
        }
        if nr == 0 || nc == 0 {
            let (l, t) = (self.left as i32, self.top as i32);
            let (r, b) = (l + self.grid_w as i32 - 1, t + self.grid_h as i32 - 1);
            drawn(root.draw(&Rectangle::new([(l, t), (r, b)], rgb(FRAME))))?;
            drawn(root.draw(&label(
                "no panels",
                ((l + r) / 2, (t + b) / 2),
                &font(HEADER_PX, MUTED),
                (HPos::Center, VPos::Center),
            )))?;
        }
        for i in 0..nr {
            for j in 0..nc {
                let x0 = self.left + j * (CELL + GAP);
                let y0 = self.top + i * (self.cell_h + GAP);
                self.panel(
                    root,
                    fig.panels[i * nc + j].as_ref(),
                    (x0 as i32, y0 as i32),
                )?;
            }
        }
        self.colour_bar(root)
    }
}
