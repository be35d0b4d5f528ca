//! Figures: contact-pressure maps and grouped bar charts, as PNG and SVG.
//!
//! These draw the two kinds of picture that the published comparisons use
//! (Anderson et al. 2010: Fig. 3, pressure maps per model and activity,
//! Fig. 4, grouped bars of peak pressure and contact area; Day et al. 2024:
//! Figs. 7 and 8, the knee's film and FE maps and its contact areas) with
//! `plotters`: its bitmap backend for PNG (encoded with the pure-Rust `png`
//! crate) and its SVG backend, text in the DejaVu Sans font embedded in the
//! binary (plotters' `ab_glyph` feature: no system font library). The
//! output is a function of the input only, so one figure gives
//! byte-identical files on every run, and every file is written atomically.
//! The file name's extension picks the format ([`Format`]).
//!
//! - `maps`: the map grid ([`MapFigure`]) with its colour bar;
//! - `bars`: the grouped bar chart ([`BarChart`]);
//! - `verdicts`: the population verdict grid ([`VerdictGrid`]), one mark
//!   per specimen and trend;
//! - `raster`: the map interiors as pixels, and `text`: the PNG's text
//!   (plotters' bitmap backend with the glyphs placed by this crate), the
//!   two hand-written drawing parts (why, with what was seen and measured,
//!   is in their notes).
//!
//! Colour map: viridis (perceptually uniform, readable in grey scale and by
//! colour-blind readers) rather than the paper's jet-like blue-to-red scale.
//! Pressure at or below [`CONTACT_THRESHOLD`] of the scale maximum is drawn
//! light grey ([`NO_CONTACT`]), so the loaded surface outside the contact
//! patch stays visible.

mod bars;
mod maps;
mod raster;
mod text;
mod verdicts;

pub use verdicts::{Mark, VerdictGrid};

use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};
use std::path::{Path, PathBuf};

/// DejaVu Sans (Bitstream Vera licence, see `assets/fonts/LICENSE`).
static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// An 8-bit sRGB colour.
pub type Rgb = [u8; 3];

/// Colour of surface where the pressure is at or below the contact threshold.
pub const NO_CONTACT: Rgb = [214, 214, 214];

/// Pressures at or below this fraction of the colour-scale maximum count as
/// "no contact" and are drawn in [`NO_CONTACT`] grey.
pub const CONTACT_THRESHOLD: f64 = 0.005;

/// Largest picture side in pixels; larger layouts are refused.
const MAX_SIDE: usize = 16_000;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// File system error while writing the picture.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
    /// Plotters could not draw the figure.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The file name asks for a format other than PNG or SVG.
    #[error("{0}: figures are written as .png or .svg")]
    Format(PathBuf),
    /// The embedded font could not be parsed.
    #[error("embedded font unreadable: {0}")]
    Font(String),
    /// The figure description is inconsistent (shapes, scale, size).
    #[error("invalid figure: {0}")]
    Invalid(String),
}

// ---------------------------------------------------------------- colour map

/// Viridis at nine evenly spaced stops (as in matplotlib / R `viridis(9)`),
/// interpolated linearly in sRGB.
const VIRIDIS: [Rgb; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2d, 0x7b],
    [0x3b, 0x52, 0x8b],
    [0x2c, 0x72, 0x8e],
    [0x21, 0x90, 0x8c],
    [0x27, 0xad, 0x81],
    [0x5d, 0xc8, 0x63],
    [0xaa, 0xdc, 0x32],
    [0xfd, 0xe7, 0x25],
];

/// Viridis colour for `t` in [0, 1] (clamped; non-finite gives the low end).
pub fn viridis(t: f64) -> Rgb {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |k: usize| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8;
    [mix(0), mix(1), mix(2)]
}

/// Colour of a pressure on a 0..`vmax` scale: [`NO_CONTACT`] grey at or
/// below the threshold (or for non-finite input), viridis above it. Shared by
/// the PNG maps and the Foxglove scene so both show the same colours.
pub fn pressure_color(value: f64, vmax: f64) -> Rgb {
    if !(value.is_finite() && vmax.is_finite() && vmax > 0.0) || value <= CONTACT_THRESHOLD * vmax {
        NO_CONTACT
    } else {
        viridis(value / vmax)
    }
}

// ---------------------------------------------------------------- figure data

/// One map panel: a 2-D triangulated surface with a value at each corner.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPanel {
    /// Small caption drawn under the map (may be empty).
    pub title: String,
    /// Triangles in the plane, in any consistent length unit (y up).
    pub triangles: Vec<[[f64; 2]; 3]>,
    /// Values at the three corners of each triangle, in the figure's unit;
    /// interpolated linearly over the triangle (Gouraud).
    pub values: Vec<[f64; 3]>,
}

impl MapPanel {
    /// The panel with every value multiplied by `factor` (e.g. 1e-6 to turn
    /// Pa into MPa before drawing with unit "MPa").
    pub fn scaled(mut self, factor: f64) -> Self {
        for v in &mut self.values {
            for x in v.iter_mut() {
                *x *= factor;
            }
        }
        self
    }
}

/// A grid of map panels sharing one colour scale (Anderson 2010, Fig. 3).
#[derive(Debug, Clone, PartialEq)]
pub struct MapFigure {
    /// Row titles (model variants: "SSM", "Model 1", ...).
    pub rows: Vec<String>,
    /// Column titles (activities: "walking", "stair_down", ...).
    pub cols: Vec<String>,
    /// `rows.len() * cols.len()` panels, row-major; `None` is drawn as a grey
    /// "not computed" box.
    pub panels: Vec<Option<MapPanel>>,
    /// Unit of the values, shown on the colour bar (e.g. "MPa").
    pub unit: String,
    /// Top of the colour scale; `None` takes the maximum over all panels.
    pub vmax: Option<f64>,
    /// Figure title (may be empty).
    pub title: String,
}

/// Grouped bar chart (Anderson 2010, Fig. 4): one group per activity, one
/// bar per model variant, optional published values as black markers.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    /// Chart title (may be empty).
    pub title: String,
    /// Y-axis label with unit, e.g. "Peak pressure (MPa)".
    pub y_label: String,
    /// Group names along the x axis (activities).
    pub groups: Vec<String>,
    /// Series names in the legend (model variants).
    pub series: Vec<String>,
    /// `values[series][group]`; `None` is marked "n/c" (not computed).
    pub values: Vec<Vec<Option<f64>>>,
    /// Published values, same shape as `values`, drawn as black diamonds;
    /// may be empty when there is nothing to compare with.
    pub reference: Vec<Vec<Option<f64>>>,
}

// ---------------------------------------------------------------- projection

/// Lambert azimuthal equal-area projection of points on a roughly spherical
/// cup (an acetabulum, a femoral head), seen along `axis`.
///
/// `centre` is the sphere centre and `axis` points from it to the pole of the
/// cup (the dome); the viewer stands at the centre and looks along `axis`, at
/// the concave articular side. `reference` fixes the image x direction: its
/// part perpendicular to `axis` points right, and image y is `x × axis`
/// (up on the picture as that viewer sees it).
///
/// A point at distance `r` from the centre and angle `θ` from the pole maps
/// to radius `2 r sin(θ/2)` in the direction of its tangential component:
/// areas on the sphere are preserved, the pole maps to the origin and a
/// hemisphere to a disc of radius `√2 r`. Output is in the input's length
/// unit. Degenerate input is tolerated: a zero `axis` is taken as +z, a
/// `reference` parallel to `axis` is replaced by any perpendicular, a point
/// at the centre maps to the origin and the antipode to radius `2 r` on +x.
pub fn project_cup(
    points: &[[f64; 3]],
    centre: [f64; 3],
    axis: [f64; 3],
    reference: [f64; 3],
) -> Vec<[f64; 2]> {
    let a = normalize(axis).unwrap_or([0.0, 0.0, 1.0]);
    let ra = dot(reference, a);
    let e1 = normalize(sub(reference, scale3(a, ra)))
        .or_else(|| {
            // Any vector perpendicular to a: cross with the least aligned basis axis.
            let basis = if a[0].abs() <= a[1].abs() && a[0].abs() <= a[2].abs() {
                [1.0, 0.0, 0.0]
            } else if a[1].abs() <= a[2].abs() {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            normalize(cross(a, basis))
        })
        .unwrap_or([1.0, 0.0, 0.0]);
    let e2 = cross(e1, a);
    points
        .iter()
        .map(|&p| {
            let d = sub(p, centre);
            let r = dot(d, d).sqrt();
            if !(r.is_finite() && r > 0.0) {
                return [0.0, 0.0];
            }
            let u = scale3(d, 1.0 / r);
            let c = dot(u, a).clamp(-1.0, 1.0);
            let (x, y) = (dot(u, e1), dot(u, e2));
            let t = (x * x + y * y).sqrt();
            // |projected| = 2 r sin(θ/2) = r sqrt(2 (1 - cos θ)).
            let rho = r * (2.0 * (1.0 - c)).max(0.0).sqrt();
            if t < 1e-15 {
                [if c < 0.0 { rho } else { 0.0 }, 0.0]
            } else {
                [rho * x / t, rho * y / t]
            }
        })
        .collect()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale3(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(a, a).sqrt();
    (n.is_finite() && n > 1e-300).then(|| scale3(a, 1.0 / n))
}

/// A map panel for a rectangular sensor (a knee pressure film or sensel
/// array): `rows × cols` square sensels of side `pitch`, values row-major.
///
/// Sensel (i, j) covers x in `origin.x + [j, j+1]·pitch` and y in
/// `origin.y + [i, i+1]·pitch`, so row 0 is at the bottom of the picture, the
/// same layout as the Foxglove grid of [`crate::record::foxglove::grid`].
/// Each sensel is two triangles whose corners all carry the sensel value
/// (flat colour). Missing values (a `values` slice shorter than
/// `rows × cols`) are NaN and drawn as no contact; extra values are ignored.
pub fn grid_panel(
    title: &str,
    rows: usize,
    cols: usize,
    pitch: f64,
    values: &[f64],
    origin: [f64; 2],
) -> MapPanel {
    let n = rows.saturating_mul(cols);
    let mut triangles = Vec::with_capacity(2 * n);
    let mut vals = Vec::with_capacity(2 * n);
    for i in 0..rows {
        for j in 0..cols {
            let v = values.get(i * cols + j).copied().unwrap_or(f64::NAN);
            let x0 = origin[0] + j as f64 * pitch;
            let y0 = origin[1] + i as f64 * pitch;
            let (x1, y1) = (x0 + pitch, y0 + pitch);
            triangles.push([[x0, y0], [x1, y0], [x1, y1]]);
            triangles.push([[x0, y0], [x1, y1], [x0, y1]]);
            vals.push([v; 3]);
            vals.push([v; 3]);
        }
    }
    MapPanel {
        title: title.to_string(),
        triangles,
        values: vals,
    }
}

// ---------------------------------------------------------------- drawing

/// A figure file format, chosen by the file name's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// PNG raster (plotters' bitmap backend, `png` encoder).
    Png,
    /// SVG drawing (plotters' SVG backend): text, axes and bars as vectors,
    /// map interiors embedded as PNG images.
    Svg,
}

impl Format {
    /// Both formats, PNG first.
    pub const ALL: [Format; 2] = [Format::Png, Format::Svg];

    /// The format of `path` by its extension (`.png` or `.svg`, any case).
    pub fn of(path: &Path) -> Result<Format, FigureError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("png") => Ok(Format::Png),
            Some(e) if e.eq_ignore_ascii_case("svg") => Ok(Format::Svg),
            _ => Err(FigureError::Format(path.to_path_buf())),
        }
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// The font family the figures name; the embedded font is registered
/// under it (SVG viewers use their own sans-serif).
const FAMILY: &str = "sans-serif";

/// Register the embedded font with plotters (once per process).
fn font_ready() -> Result<(), FigureError> {
    static READY: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    READY
        .get_or_init(|| {
            register_font(FAMILY, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "DejaVu Sans could not be parsed".to_string())
        })
        .clone()
        .map_err(FigureError::Font)
}

/// The figure font at `px` pixels (the line height) in `color`.
fn font(px: f64, color: Rgb) -> TextStyle<'static> {
    (FAMILY, px).into_font().color(&rgb(color))
}

/// Width and height in pixels of `s` set at `px` (zero for empty text),
/// as the PNG backend sets it.
fn text_size(s: &str, px: f64) -> (usize, usize) {
    if s.is_empty() {
        return (0, 0);
    }
    match text::typeface() {
        Ok(font) => {
            let (w, h) = text::measure(&font, s, px as f32);
            (w.ceil() as usize, h as usize)
        }
        Err(_) => (0, 0),
    }
}

/// Text `s` at pixel `pos`, its box placed by `anchor` relative to it.
fn label(
    s: &str,
    pos: (i32, i32),
    style: &TextStyle<'static>,
    anchor: (HPos, VPos),
) -> Text<'static, (i32, i32), String> {
    Text::new(s.to_string(), pos, style.pos(Pos::new(anchor.0, anchor.1)))
}

/// A linear axis with its own ticks and their labels (plotters'
/// `WithKeyPoints` over an f64 range cannot be labelled).
#[derive(Clone)]
struct Axis {
    range: RangedCoordf64,
    ticks: Vec<f64>,
    labels: Vec<String>,
}

impl Axis {
    /// `lo..hi` with `ticks`, each labelled by `labels` (same order).
    fn new(lo: f64, hi: f64, ticks: Vec<f64>, labels: Vec<String>) -> Self {
        Axis {
            range: (lo..hi).into(),
            ticks,
            labels,
        }
    }
}

impl Ranged for Axis {
    type ValueType = f64;
    type FormatOption = NoDefaultFormatting;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.range.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.range()
    }
}

impl ValueFormatter<f64> for Axis {
    fn format_ext(&self, value: &f64) -> String {
        self.ticks
            .iter()
            .position(|t| t == value)
            .and_then(|i| self.labels.get(i).cloned())
            .unwrap_or_default()
    }
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// A drawing error as a [`FigureError`].
fn drawn<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, FigureError> {
    r.map_err(|e| FigureError::Draw(e.to_string()))
}

/// A figure that can be drawn on any plotters backend.
trait Picture {
    /// Canvas size in pixels.
    fn size(&self) -> (usize, usize);
    /// Draw on `root` (white, of [`Picture::size`]).
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>;
}

/// The file bytes of `picture` in `format`.
fn encode(picture: &impl Picture, format: Format) -> Result<Vec<u8>, FigureError> {
    font_ready()?;
    let (w, h) = picture.size();
    check_size(w, h)?;
    let dims = (w as u32, h as u32);
    match format {
        Format::Png => {
            let mut px = vec![255u8; w * h * 3];
            {
                let root = text::Png::new(&mut px, dims)?.into_drawing_area();
                picture.paint(&root)?;
                drawn(root.present())?;
            }
            encode_png(w, h, &px)
        }
        Format::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, dims).into_drawing_area();
                drawn(root.fill(&WHITE))?;
                picture.paint(&root)?;
                drawn(root.present())?;
            }
            // plotters-svg 0.3.7 labels its embedded pictures `data:png`,
            // not the media type `image/png` that browsers look for.
            Ok(svg
                .replace("href=\"data:png;base64,", "href=\"data:image/png;base64,")
                .into_bytes())
        }
    }
}

fn encode_png(w: usize, h: usize, px: &[u8]) -> Result<Vec<u8>, FigureError> {
    let png_err = |e: png::EncodingError| FigureError::Png(e.to_string());
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Balanced);
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(px).map_err(png_err)?;
        writer.finish().map_err(png_err)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------- numbers

/// Decimals needed to print multiples of `step` exactly.
fn step_decimals(step: f64) -> usize {
    (0..=8)
        .find(|&d| {
            let s = step * 10f64.powi(d as i32);
            (s - s.round()).abs() < 1e-6 * s.abs().max(1.0)
        })
        .unwrap_or(8)
}

/// Tick label: fixed decimals, true minus sign, no "-0".
fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{:.*}", decimals, v);
    let zero = s
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.');
    if zero {
        s.trim_start_matches('-').to_string()
    } else if let Some(rest) = s.strip_prefix('-') {
        format!("\u{2212}{rest}")
    } else {
        s
    }
}

// ---------------------------------------------------------------- writing

/// Write `bytes` to `path` atomically ([`crate::shared_fs::write_atomic`];
/// the file follows the umask).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FigureError> {
    crate::shared_fs::write_atomic(path, bytes).map_err(|source| FigureError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Horizontal centre of a title `title_w` pixels wide on a picture
/// `width` wide: `wanted` (the centre of the plot area), moved just enough
/// to keep 16 px of margin on both sides, so a title longer than the plot
/// area is never cut off (the picture is made at least `title_w + 32`
/// wide for it).
fn title_centre(wanted: usize, title_w: usize, width: usize) -> f64 {
    let half = title_w as f64 / 2.0;
    let lo = half + 16.0;
    let hi = (width as f64 - half - 16.0).max(lo);
    (wanted as f64).clamp(lo, hi)
}

fn check_size(w: usize, h: usize) -> Result<(), FigureError> {
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(FigureError::Invalid(format!(
            "picture would be {w}×{h} pixels (limit {MAX_SIDE} per side)"
        )));
    }
    Ok(())
}

// ---------------------------------------------------------------- style

const INK: Rgb = [20, 20, 20];
const MUTED: Rgb = [110, 110, 110];
const FRAME: Rgb = [222, 222, 222];
const MISSING_FILL: Rgb = [236, 236, 236];
const PAPER: Rgb = [255, 255, 255];

const TITLE_PX: f64 = 22.0;
const HEADER_PX: f64 = 17.0;
const TICK_PX: f64 = 13.0;
const CAPTION_PX: f64 = 12.0;

// ---------------------------------------------------------------- entry points

/// Draw a map figure into `<stem>.png` and `<stem>.svg` (see
/// [`render_maps`]); each file's name with its outcome, PNG first.
pub fn write_maps(fig: &MapFigure, stem: &str) -> Vec<(String, Result<(), FigureError>)> {
    Format::ALL
        .iter()
        .map(|f| {
            let file = format!("{stem}.{}", f.extension());
            let done = render_maps(fig, Path::new(&file));
            (file, done)
        })
        .collect()
}

/// Draw a bar chart into `<stem>.png` and `<stem>.svg` (see
/// [`render_bars`]); each file's name with its outcome, PNG first.
pub fn write_bars(chart: &BarChart, stem: &str) -> Vec<(String, Result<(), FigureError>)> {
    Format::ALL
        .iter()
        .map(|f| {
            let file = format!("{stem}.{}", f.extension());
            let done = render_bars(chart, Path::new(&file));
            (file, done)
        })
        .collect()
}

/// Render a map figure (see [`render_maps`]) to the bytes of a `format` file.
pub fn encode_maps(fig: &MapFigure, format: Format) -> Result<Vec<u8>, FigureError> {
    encode(&maps::MapLayout::new(fig)?, format)
}

/// Draw a map figure (Anderson 2010, Fig. 3 style) and write it to `path`,
/// atomically, as PNG or SVG by the extension. Errors on inconsistent
/// shapes or a bad `vmax`; a figure with no rows or columns still gives a
/// valid picture.
pub fn render_maps(fig: &MapFigure, path: &Path) -> Result<(), FigureError> {
    let bytes = encode_maps(fig, Format::of(path)?)?;
    write_atomic(path, &bytes)
}

/// Render a bar chart (see [`render_bars`]) to the bytes of a `format` file.
pub fn encode_bars(chart: &BarChart, format: Format) -> Result<Vec<u8>, FigureError> {
    encode(&bars::BarLayout::new(chart)?, format)
}

/// Draw a grouped bar chart (Anderson 2010, Fig. 4 style) and write it to
/// `path`, atomically, as PNG or SVG by the extension. Errors on
/// inconsistent shapes; an empty chart still gives a valid picture saying
/// "no data".
pub fn render_bars(chart: &BarChart, path: &Path) -> Result<(), FigureError> {
    let bytes = encode_bars(chart, Format::of(path)?)?;
    write_atomic(path, &bytes)
}

/// Draw a verdict grid into `<stem>.png` and `<stem>.svg`; each file's
/// name with its outcome, PNG first.
pub fn write_verdicts(grid: &VerdictGrid, stem: &str) -> Vec<(String, Result<(), FigureError>)> {
    Format::ALL
        .iter()
        .map(|f| {
            let file = format!("{stem}.{}", f.extension());
            let done = encode_verdicts(grid, *f).and_then(|b| write_atomic(Path::new(&file), &b));
            (file, done)
        })
        .collect()
}

/// Render a verdict grid to the bytes of a `format` file.
pub fn encode_verdicts(grid: &VerdictGrid, format: Format) -> Result<Vec<u8>, FigureError> {
    encode(&verdicts::GridLayout::new(grid)?, format)
}

#[cfg(test)]
mod tests;
