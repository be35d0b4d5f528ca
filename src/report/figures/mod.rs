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

// ---------------------------------------------------------------- tests

#[cfg(test)]
mod tests {
    use super::*;

    /// Decode a PNG and return (width, height, RGB bytes).
    fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        assert_eq!(info.color_type, png::ColorType::Rgb);
        (info.width, info.height, buf)
    }

    /// A hemisphere cup of radius `r` (mm), triangulated in rings.
    fn hemisphere(r: f64, rings: usize, segs: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let mut pts = vec![[0.0, 0.0, r]];
        for i in 1..=rings {
            let th = std::f64::consts::FRAC_PI_2 * i as f64 / rings as f64;
            for j in 0..segs {
                let ph = std::f64::consts::TAU * j as f64 / segs as f64;
                pts.push([
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    r * th.cos(),
                ]);
            }
        }
        let mut tris = Vec::new();
        for j in 0..segs {
            tris.push([0, 1 + j, 1 + (j + 1) % segs]);
        }
        for i in 1..rings {
            let a = 1 + (i - 1) * segs;
            let b = 1 + i * segs;
            for j in 0..segs {
                let j1 = (j + 1) % segs;
                tris.push([a + j, b + j, b + j1]);
                tris.push([a + j, b + j1, a + j1]);
            }
        }
        (pts, tris)
    }

    /// Hertz-like pressure spot: p0 sqrt(1 - (d/a)²) around `spot`.
    fn hertz(pts: &[[f64; 3]], spot: [f64; 3], a: f64, p0: f64) -> Vec<f64> {
        let n = normalize(spot).unwrap();
        pts.iter()
            .map(|&p| {
                let u = normalize(p).unwrap();
                let d = dot(u, n).clamp(-1.0, 1.0).acos() * dot(p, p).sqrt();
                let q = 1.0 - (d / a).powi(2);
                if q > 0.0 { p0 * q.sqrt() } else { 0.0 }
            })
            .collect()
    }

    fn cup_panel(title: &str, spot: [f64; 3], a: f64, p0: f64) -> MapPanel {
        let (pts, tris) = hemisphere(25.0, 48, 144);
        let vals = hertz(&pts, spot, a, p0);
        let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        MapPanel {
            title: title.into(),
            triangles: tris.iter().map(|t| t.map(|i| uv[i])).collect(),
            values: tris.iter().map(|t| t.map(|i| vals[i])).collect(),
        }
    }

    fn sample_maps() -> MapFigure {
        let rows: Vec<String> = ["SSM", "Model 1", "Model 2", "Model 3", "Model 4", "Model 5"]
            .map(String::from)
            .to_vec();
        let cols: Vec<String> = ["walking", "stair_down", "stair_up"]
            .map(String::from)
            .to_vec();
        let mut panels = Vec::new();
        for (i, _) in rows.iter().enumerate() {
            for (j, _) in cols.iter().enumerate() {
                if i == 4 && j == 2 {
                    panels.push(None);
                    continue;
                }
                let phi = 0.6 + 0.5 * j as f64 + 0.1 * i as f64;
                let spot = [phi.cos() * 0.6, phi.sin() * 0.6, 0.8];
                let p0 = 4.0 + 1.5 * j as f64 + 0.4 * i as f64;
                panels.push(Some(cup_panel(
                    &format!("peak {p0:.1} MPa"),
                    spot,
                    9.0 + i as f64,
                    p0,
                )));
            }
        }
        MapFigure {
            rows,
            cols,
            panels,
            unit: "MPa".into(),
            vmax: None,
            title: "Acetabular contact pressure".into(),
        }
    }

    fn sample_bars() -> BarChart {
        let series: Vec<String> = ["SSM", "Model 1", "Model 2", "Model 3", "Model 4", "Model 5"]
            .map(String::from)
            .to_vec();
        let groups: Vec<String> = ["walking", "stair_down", "stair_up"]
            .map(String::from)
            .to_vec();
        let values = (0..6)
            .map(|s| {
                (0..3)
                    .map(|g| (s != 4 || g != 2).then_some(5.0 + g as f64 * 1.3 + s as f64 * 0.7))
                    .collect()
            })
            .collect();
        let reference = (0..6)
            .map(|s| {
                (0..3)
                    .map(|g| (s < 3).then_some(5.4 + g as f64 * 1.1 + s as f64 * 0.5))
                    .collect()
            })
            .collect();
        BarChart {
            title: "Peak contact pressure".into(),
            y_label: "Peak pressure (MPa)".into(),
            groups,
            series,
            values,
            reference,
        }
    }

    fn sample_sensor() -> MapFigure {
        let (rows, cols) = (26, 22);
        let mut vals = Vec::new();
        for i in 0..rows {
            for j in 0..cols {
                let (x, y) = (j as f64 - 5.5, i as f64 - 13.0);
                let (x2, y2) = (j as f64 - 16.0, i as f64 - 12.0);
                let a = (1.0 - (x * x + y * y) / 20.0).max(0.0).sqrt() * 3.2;
                let b = (1.0 - (x2 * x2 + y2 * y2) / 14.0).max(0.0).sqrt() * 2.4;
                vals.push(a + b);
            }
        }
        MapFigure {
            rows: vec!["knee".into()],
            cols: vec!["tibial plateau".into()],
            panels: vec![Some(grid_panel(
                "26 × 22 sensels, 1.3 mm",
                rows,
                cols,
                1.3,
                &vals,
                [0.0, 0.0],
            ))],
            unit: "MPa".into(),
            vmax: Some(4.0),
            title: "Sensor map".into(),
        }
    }

    #[test]
    fn viridis_ends_and_threshold() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(2.0), VIRIDIS[8]);
        assert_eq!(viridis(f64::NAN), VIRIDIS[0]);
        assert_eq!(pressure_color(0.0, 5.0), NO_CONTACT);
        assert_eq!(pressure_color(0.001, 5.0), NO_CONTACT);
        assert_eq!(pressure_color(5.0, 5.0), VIRIDIS[8]);
        assert_eq!(pressure_color(f64::NAN, 5.0), NO_CONTACT);
        assert_eq!(pressure_color(1.0, 0.0), NO_CONTACT);
    }

    #[test]
    fn tick_labels_and_formats() {
        assert_eq!(step_decimals(2.0), 0);
        assert_eq!(step_decimals(0.25), 2);
        assert_eq!(step_decimals(0.5), 1);
        assert_eq!(tick_label(-0.0, 1), "0.0");
        assert_eq!(tick_label(-1.5, 1), "\u{2212}1.5");
        assert_eq!(tick_label(2.0, 0), "2");
        let axis = Axis::new(0.0, 2.0, vec![0.5, 1.5], vec!["a".into(), "b".into()]);
        assert_eq!(axis.format_ext(&1.5), "b");
        assert_eq!(axis.format_ext(&1.0), "");
        assert_eq!(Format::of(Path::new("x/fig.PNG")).unwrap(), Format::Png);
        assert_eq!(Format::of(Path::new("fig.svg")).unwrap(), Format::Svg);
        assert!(matches!(
            Format::of(Path::new("fig.pdf")),
            Err(FigureError::Format(_))
        ));
        assert!(render_maps(&sample_sensor(), Path::new("/nonexistent/fig.jpg")).is_err());
    }

    /// The SVG holds the text as text, the axes as vectors and each map
    /// interior as one embedded PNG; it is as deterministic as the PNG.
    #[test]
    fn svg_figures_are_text_vectors_and_embedded_maps() {
        let fig = sample_maps();
        let svg = String::from_utf8(encode_maps(&fig, Format::Svg).unwrap()).unwrap();
        assert_eq!(
            svg,
            String::from_utf8(encode_maps(&fig, Format::Svg).unwrap()).unwrap()
        );
        assert!(svg.starts_with("<svg"), "{:.80}", svg);
        assert!(svg.trim_end().ends_with("</svg>"));
        for text in [
            "Acetabular contact pressure",
            "stair_down",
            "Model 3",
            "not computed",
            "no contact",
            "Contact pressure (MPa)",
        ] {
            assert!(svg.contains(&format!("\n{text}\n")), "{text}");
        }
        // 17 drawn panels, one picture each
        assert_eq!(svg.matches("data:image/png;base64,").count(), 17);
        let bars = String::from_utf8(encode_bars(&sample_bars(), Format::Svg).unwrap()).unwrap();
        assert!(bars.contains("\npublished value\n") && bars.contains("\nn/c\n"));
        assert!(!bars.contains("data:image/png"), "bars are vectors only");
    }

    #[test]
    fn project_cup_is_equal_area_lambert() {
        let r = 20.0;
        let pts = [
            [0.0, 0.0, r],  // pole
            [r, 0.0, 0.0],  // rim on the reference direction
            [0.0, r, 0.0],  // rim, 90° around
            [0.0, 0.0, -r], // antipode
            [0.0, 0.0, 0.0],
        ];
        let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9;
        assert!(close(uv[0], [0.0, 0.0]));
        let rim = r * 2f64.sqrt();
        assert!(close(uv[1], [rim, 0.0]));
        // Viewed along +z from the centre: y = x × axis = -y_world.
        assert!(close(uv[2], [0.0, -rim]));
        assert!(close(uv[3], [2.0 * r, 0.0]));
        assert!(close(uv[4], [0.0, 0.0]));
        // Shifted centre, tilted axis, reference not perpendicular.
        let c = [1.0, 2.0, 3.0];
        let uv = project_cup(&[[1.0, 2.0, 3.0 + r]], c, [0.0, 0.0, 2.0], [1.0, 0.0, 5.0]);
        assert!(close(uv[0], [0.0, 0.0]));
        // Degenerate axis/reference do not panic.
        let uv = project_cup(&pts, [0.0; 3], [0.0; 3], [0.0, 0.0, 1.0]);
        assert_eq!(uv.len(), pts.len());
        assert!(uv.iter().flatten().all(|v| v.is_finite()));
    }

    #[test]
    fn project_cup_preserves_area() {
        // The projected hemisphere mesh covers area 2πr² (= disc of √2 r).
        let (pts, tris) = hemisphere(10.0, 40, 160);
        let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let area: f64 = tris
            .iter()
            .map(|t| {
                let (a, b, c) = (uv[t[0]], uv[t[1]], uv[t[2]]);
                ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0
            })
            .sum();
        let want = std::f64::consts::TAU * 100.0;
        assert!((area - want).abs() / want < 0.01, "{area} vs {want}");
    }

    #[test]
    fn grid_panel_two_flat_triangles_per_sensel() {
        let p = grid_panel("g", 2, 3, 0.5, &[1.0, 2.0, 3.0, 4.0, 5.0], [1.0, -1.0]);
        assert_eq!(p.triangles.len(), 12);
        assert_eq!(p.values.len(), 12);
        assert_eq!(p.values[2], [2.0; 3]);
        assert!(p.values[11].iter().all(|v| v.is_nan()));
        // Sensel (1, 2): x in [2.0, 2.5], y in [-0.5, 0.0].
        assert_eq!(p.triangles[10][0], [2.0, -0.5]);
        assert_eq!(p.triangles[10][2], [2.5, 0.0]);
        let empty = grid_panel("e", 0, 0, 1.0, &[], [0.0, 0.0]);
        assert!(empty.triangles.is_empty());
    }

    #[test]
    fn maps_render_deterministically_and_atomically() {
        let fig = sample_maps();
        let a = encode_maps(&fig, Format::Png).unwrap();
        let b = encode_maps(&fig, Format::Png).unwrap();
        assert_eq!(a, b, "same figure must give identical bytes");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/maps.png");
        render_maps(&fig, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), a);
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "no temporary file left: {names:?}");
        let (w, h, px) = decode(&a);
        assert!(w > 3 * 230 && h > 6 * 230);
        // Both the top and the low end of the colour map appear.
        let has = |c: Rgb| px.chunks(3).any(|p| p == c);
        assert!(has(NO_CONTACT));
        assert!(px.chunks(3).any(|p| p[0] > 200 && p[1] > 200 && p[2] < 80));
    }

    #[test]
    fn maps_fixed_vmax_changes_colours() {
        let mut fig = sample_sensor();
        let a = encode_maps(&fig, Format::Png).unwrap();
        fig.vmax = Some(8.0);
        let b = encode_maps(&fig, Format::Png).unwrap();
        assert_ne!(a, b);
        fig.vmax = Some(0.0);
        assert!(matches!(
            encode_maps(&fig, Format::Png),
            Err(FigureError::Invalid(_))
        ));
        fig.vmax = Some(f64::NAN);
        assert!(matches!(
            encode_maps(&fig, Format::Png),
            Err(FigureError::Invalid(_))
        ));
    }

    #[test]
    fn maps_empty_and_bad_shapes() {
        let empty = MapFigure {
            rows: vec![],
            cols: vec![],
            panels: vec![],
            unit: String::new(),
            vmax: None,
            title: String::new(),
        };
        let (w, h, _) = decode(&encode_maps(&empty, Format::Png).unwrap());
        assert!(w > 0 && h > 0);
        // A panel with no triangles, and one with NaN values and coordinates.
        let odd = MapFigure {
            rows: vec!["a".into()],
            cols: vec!["x".into(), "y".into()],
            panels: vec![
                Some(MapPanel {
                    title: String::new(),
                    triangles: vec![],
                    values: vec![],
                }),
                Some(MapPanel {
                    title: "nan".into(),
                    triangles: vec![
                        [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                        [[f64::NAN, 0.0], [1.0, 0.0], [0.0, 1.0]],
                    ],
                    values: vec![[f64::NAN, 1.0, 2.0], [1.0; 3]],
                }),
            ],
            unit: "MPa".into(),
            vmax: None,
            title: "odd".into(),
        };
        encode_maps(&odd, Format::Png).unwrap();
        let mut bad = odd.clone();
        bad.panels.pop();
        assert!(matches!(
            encode_maps(&bad, Format::Png),
            Err(FigureError::Invalid(_))
        ));
        let mut bad = odd;
        if let Some(Some(p)) = bad.panels.get_mut(1) {
            p.values.pop();
        }
        assert!(matches!(
            encode_maps(&bad, Format::Png),
            Err(FigureError::Invalid(_))
        ));
    }

    #[test]
    fn long_titles_are_not_cut_off() {
        let title =
            "a long figure title that is much wider than a single map cell or a small chart";
        font_ready().unwrap();
        let title_w = text_size(title, TITLE_PX).0 as u32;
        let maps = MapFigure {
            rows: vec!["r".into()],
            cols: vec!["c".into()],
            panels: vec![None],
            unit: "MPa".into(),
            vmax: None,
            title: title.into(),
        };
        let bars = BarChart {
            title: title.into(),
            y_label: "y".into(),
            groups: vec!["g".into()],
            series: vec!["s".into()],
            values: vec![vec![Some(1.0)]],
            reference: Vec::new(),
        };
        for png in [
            encode_maps(&maps, Format::Png).unwrap(),
            encode_bars(&bars, Format::Png).unwrap(),
        ] {
            let (w, _, px) = decode(&png);
            assert!(w >= title_w + 32, "{w} px for a {title_w} px title");
            // the title band's outer 12 px columns stay white: nothing is clipped
            let band = text_size(title, TITLE_PX).1 + 16;
            for y in 0..band {
                for x in (0..12).chain(w as usize - 12..w as usize) {
                    let i = 3 * (y * w as usize + x);
                    assert_eq!(&px[i..i + 3], &[255, 255, 255], "ink at ({x}, {y})");
                }
            }
        }
        assert_eq!(title_centre(100, 400, 432), 216.0);
        assert_eq!(title_centre(300, 100, 1000), 300.0);
    }

    #[test]
    fn bars_render_deterministically() {
        let chart = sample_bars();
        let a = encode_bars(&chart, Format::Png).unwrap();
        assert_eq!(a, encode_bars(&chart, Format::Png).unwrap());
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bars.png");
        render_bars(&chart, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), a);
        let (_, _, px) = decode(&a);
        for s in 0..6 {
            let col = bars::series_color(s);
            assert!(px.chunks(3).any(|p| p == col), "series {s} colour missing");
        }
        assert!(px.chunks(3).any(|p| p == [0, 0, 0]), "reference markers");
    }

    #[test]
    fn bars_empty_negative_and_bad_shapes() {
        let empty = BarChart {
            title: String::new(),
            y_label: String::new(),
            groups: vec![],
            series: vec![],
            values: vec![],
            reference: vec![],
        };
        decode(&encode_bars(&empty, Format::Png).unwrap());
        let neg = BarChart {
            title: "change".into(),
            y_label: "Δ area (mm²)".into(),
            groups: vec!["walking".into()],
            series: vec!["a".into(), "b".into()],
            values: vec![vec![Some(-3.0)], vec![Some(f64::NAN)]],
            reference: vec![],
        };
        decode(&encode_bars(&neg, Format::Png).unwrap());
        let mut bad = neg.clone();
        bad.values[1].clear();
        assert!(matches!(
            encode_bars(&bad, Format::Png),
            Err(FigureError::Invalid(_))
        ));
        let mut bad = neg;
        bad.reference = vec![vec![None]];
        assert!(matches!(
            encode_bars(&bad, Format::Png),
            Err(FigureError::Invalid(_))
        ));
    }

    /// Full-size sample pictures; written to `$ARTHRO_FIGURE_SAMPLES` when
    /// set (for looking at them), else to a temporary directory.
    #[test]
    fn sample_pictures() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = std::env::var_os("ARTHRO_FIGURE_SAMPLES")
            .map(PathBuf::from)
            .unwrap_or_else(|| tmp.path().to_path_buf());
        render_maps(&sample_maps(), &dir.join("maps_6x3.png")).unwrap();
        render_bars(&sample_bars(), &dir.join("bars_6x3.png")).unwrap();
        render_maps(&sample_sensor(), &dir.join("sensor_grid.png")).unwrap();
        render_maps(&sample_maps(), &dir.join("maps_6x3.svg")).unwrap();
        render_bars(&sample_bars(), &dir.join("bars_6x3.svg")).unwrap();
        // negative values, a zero line, "n/c" reading upwards in narrow bars
        let change = BarChart {
            title: "Change against intact".into(),
            y_label: "Δ contact area (mm²)".into(),
            groups: vec!["flex0".into(), "flex10".into(), "flex30".into()],
            series: (1..=8).map(|i| format!("case {i}")).collect(),
            values: (0..8)
                .map(|s| {
                    (0..3)
                        .map(|g| (s != 2).then_some(12.0 - 5.0 * s as f64 + g as f64))
                        .collect()
                })
                .collect(),
            reference: Vec::new(),
        };
        render_bars(&change, &dir.join("bars_negative.png")).unwrap();
    }
}
