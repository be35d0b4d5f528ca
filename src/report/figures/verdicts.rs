//! The population verdict grid: one row per published trend, one column per
//! specimen, one mark per trend and specimen (a filled green disc where the
//! trend holds, a vermilion cross where it fails, an open grey ring where
//! the specimen's cases give no numbers), and "k of N" at each row's end.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::{
    CAPTION_PX, FigureError, HEADER_PX, INK, MUTED, Picture, Rgb, TICK_PX, TITLE_PX, drawn, font,
    label, rgb, text_size, title_centre,
};

/// One specimen's outcome on one trend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// The trend holds.
    Holds,
    /// A check failed.
    Fails,
    /// No numbers (the specimen's cases failed, ...).
    NotComputable,
}

/// A verdict grid: `marks[row][col]` for `rows` trends and `cols`
/// specimens, with a note at the end of each row (`8 of 14`).
#[derive(Debug, Clone, PartialEq)]
pub struct VerdictGrid {
    /// Title (may be empty).
    pub title: String,
    /// Trend names.
    pub rows: Vec<String>,
    /// Specimen names.
    pub cols: Vec<String>,
    /// `rows.len()` rows of `cols.len()` marks.
    pub marks: Vec<Vec<Mark>>,
    /// One note per row, drawn after its marks.
    pub notes: Vec<String>,
}

const HOLDS: Rgb = [0x00, 0x9e, 0x73];
const FAILS: Rgb = [0xd5, 0x5e, 0x00];
const NONE: Rgb = [0x99, 0x99, 0x99];
const CELL: usize = 34;
const PAD: usize = 16;

/// A verdict grid with its positions worked out.
pub(super) struct GridLayout<'a> {
    grid: &'a VerdictGrid,
    width: usize,
    height: usize,
    /// Left of the first column, top of the first row.
    origin: (usize, usize),
    title_w: usize,
}

impl<'a> GridLayout<'a> {
    pub(super) fn new(grid: &'a VerdictGrid) -> Result<Self, FigureError> {
        let (nr, nc) = (grid.rows.len(), grid.cols.len());
        if grid.marks.len() != nr || grid.marks.iter().any(|r| r.len() != nc) {
            return Err(FigureError::Invalid(format!(
                "marks must be [{nr} rows][{nc} columns]"
            )));
        }
        if grid.notes.len() != nr {
            return Err(FigureError::Invalid(format!(
                "notes must be {nr}, one per row"
            )));
        }
        super::font_ready()?;
        let widest =
            |v: &[String], px: f64| v.iter().map(|s| text_size(s, px).0).max().unwrap_or(0);
        let row_w = widest(&grid.rows, TICK_PX);
        let note_w = widest(&grid.notes, TICK_PX);
        let title_w = text_size(&grid.title, TITLE_PX).0;
        let title_h = if grid.title.is_empty() {
            0
        } else {
            text_size(&grid.title, TITLE_PX).1 + 16
        };
        let header_h = text_size("Mg", HEADER_PX).1 + 10;
        let origin = (PAD + row_w + 12, PAD + title_h + header_h);
        let legend_h = text_size("Mg", CAPTION_PX).1 + 24;
        let width = (origin.0 + nc * CELL + 12 + note_w + PAD).max(title_w + 32);
        let height = origin.1 + nr.max(1) * CELL + legend_h + PAD;
        Ok(GridLayout {
            grid,
            width,
            height,
            origin,
            title_w,
        })
    }
}

/// Draw `m` centred at `(x, y)`.
fn mark<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: Mark,
    (x, y): (i32, i32),
) -> Result<(), FigureError> {
    let r = (CELL as i32) / 4;
    match m {
        Mark::Holds => drawn(root.draw(&Circle::new((x, y), r, rgb(HOLDS).filled()))),
        Mark::Fails => {
            let style = rgb(FAILS).stroke_width(3);
            drawn(root.draw(&PathElement::new(
                vec![(x - r, y - r), (x + r, y + r)],
                style,
            )))?;
            drawn(root.draw(&PathElement::new(
                vec![(x - r, y + r), (x + r, y - r)],
                style,
            )))
        }
        Mark::NotComputable => drawn(root.draw(&Circle::new((x, y), r, rgb(NONE).stroke_width(2)))),
    }
}

impl Picture for GridLayout<'_> {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let g = self.grid;
        let (x0, y0) = self.origin;
        let nc = g.cols.len();
        if !g.title.is_empty() {
            let x = title_centre(x0 + nc * CELL / 2, self.title_w, self.width);
            drawn(root.draw(&label(
                &g.title,
                (x as i32, PAD as i32),
                &font(TITLE_PX, INK),
                (HPos::Center, VPos::Top),
            )))?;
        }
        let cx = |j: usize| (x0 + j * CELL + CELL / 2) as i32;
        let cy = |i: usize| (y0 + i * CELL + CELL / 2) as i32;
        for (j, name) in g.cols.iter().enumerate() {
            drawn(root.draw(&label(
                name,
                (cx(j), y0 as i32 - 4),
                &font(TICK_PX, INK),
                (HPos::Center, VPos::Bottom),
            )))?;
        }
        for (i, name) in g.rows.iter().enumerate() {
            if i % 2 == 1 {
                drawn(root.draw(&Rectangle::new(
                    [
                        (PAD as i32, (y0 + i * CELL) as i32),
                        ((self.width - PAD) as i32, (y0 + (i + 1) * CELL) as i32),
                    ],
                    RGBColor(246, 246, 246).filled(),
                )))?;
            }
            drawn(root.draw(&label(
                name,
                (x0 as i32 - 12, cy(i)),
                &font(TICK_PX, INK),
                (HPos::Right, VPos::Center),
            )))?;
            for (j, m) in g.marks[i].iter().enumerate() {
                mark(root, *m, (cx(j), cy(i)))?;
            }
            drawn(root.draw(&label(
                &g.notes[i],
                ((x0 + nc * CELL + 12) as i32, cy(i)),
                &font(TICK_PX, MUTED),
                (HPos::Left, VPos::Center),
            )))?;
        }
        // legend
        let ly = (y0 + g.rows.len().max(1) * CELL + 18) as i32;
        let mut lx = PAD as i32 + CELL as i32 / 2;
        for (m, words) in [
            (Mark::Holds, "holds"),
            (Mark::Fails, "fails"),
            (Mark::NotComputable, "no result (case failed)"),
        ] {
            mark(root, m, (lx, ly))?;
            let style = font(CAPTION_PX, MUTED);
            drawn(root.draw(&label(
                words,
                (lx + CELL as i32 / 2, ly),
                &style,
                (HPos::Left, VPos::Center),
            )))?;
            lx += CELL as i32 + text_size(words, CAPTION_PX).0 as i32 + 16;
        }
        Ok(())
    }
}
